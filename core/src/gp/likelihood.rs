//! Log marginal likelihood of the standardised outputs and its gradient in
//! the log-parameters θ = (log ℓ_0, …, log ℓ_{d−1}, log σ², log σ_n²)
//! (Rasmussen & Williams 2006, eqs. 2.30 and 5.9):
//!
//! log p(ỹ | θ) = −½ ỹᵀ K⁻¹ ỹ − ½ log |K| − (n/2) log 2π,
//! ∂/∂θ_p log p = ½ tr((α αᵀ − K⁻¹) ∂K/∂θ_p), α = K⁻¹ ỹ,
//!
//! with K = σ² κ(R) + (σ_n² + jitter) I. Cost: one Cholesky, one in-place
//! triangular inverse and one in-place product for K⁻¹ (≈ n³/2
//! multiply-adds in all), and one exponential per pair: the profile values
//! κ_ij are kept beside the factor and their slopes recovered from them
//! (`KernelKind::slope_from_value`) for the traces, O(n² d).

use super::MAX_DIM;
use super::model::ladder;
use crate::Error;
use crate::kernel::{Kernel, KernelKind};
use crate::linalg::{
    PackedRows, PackedRowsMut, cholesky, dot, gram_transpose_in_place, invert_lower_in_place,
    packed_len, solve_lower, solve_lower_transpose,
};
use crate::plan::Arena;
use crate::slices::{copy, head, rows};

/// Scratch of one evaluation for up to n observations: two packed n × n
/// triangles (the factor, then K⁻¹; the profile values κ_ij), α and a row.
pub(super) struct Scratch<R> {
    pub l: R,
    pub kappa: R,
    pub alpha: R,
    pub temp: R,
}

impl<R> Scratch<R> {
    /// The scratch's regions for n observations, taken from `arena` (one
    /// part of the fit's plan).
    pub(super) fn lay_out<A: Arena<Region = R>>(arena: &mut A, n: usize) -> Result<Self, Error> {
        let triangle = packed_len(n).unwrap_or(usize::MAX);
        Ok(Self {
            l: arena.take(triangle)?,
            kappa: arena.take(triangle)?,
            alpha: arena.take(n)?,
            temp: arena.take(n)?,
        })
    }
}

/// A scratch cut from a buffer.
pub(super) type ScratchIn<'w> = Scratch<&'w mut [f64]>;

/// Inputs of an evaluation: unit-box inputs (n × dim) and standardised
/// outputs.
#[derive(Clone, Copy)]
pub(super) struct Data<'d> {
    pub kind: KernelKind,
    pub x_unit: &'d [f64],
    pub y: &'d [f64],
    pub dim: usize,
    pub n: usize,
    pub base_jitter: f64,
}

/// log p(ỹ | θ) and its gradient into `gradient[..dim + 2]`. Errors:
/// `NotPositiveDefinite` beyond the jitter ladder, `NumericalFailure` for a
/// non-finite result, `DimensionMismatch` for a θ or gradient of wrong length.
pub(super) fn log_likelihood_and_gradient(
    data: &Data<'_>,
    theta: &[f64],
    scratch: &mut ScratchIn<'_>,
    gradient: &mut [f64],
) -> Result<f64, Error> {
    let value = log_likelihood(data, theta, scratch)?;
    log_likelihood_gradient(data, theta, scratch, gradient)?;
    Ok(value)
}

fn check_theta(data: &Data<'_>, theta: &[f64]) -> Result<(), Error> {
    let d = data.dim;
    if theta.len() != d + 2 || d > MAX_DIM {
        return Err(Error::DimensionMismatch {
            expected: d + 2,
            found: theta.len(),
        });
    }
    Ok(())
}

/// What a split past a scratch region's end returns, where the lengths
/// checked before rule that out: an error, not a panic path.
const OUT_OF_LAYOUT: Error = Error::BufferTooSmall {
    required: usize::MAX,
    provided: 0,
};

/// The kernel of θ's first d + 1 entries and σ_n² = exp(θ_{d+1}), after
/// checking θ's length.
fn kernel_and_noise(data: &Data<'_>, theta: &[f64]) -> Result<(Kernel, f64), Error> {
    check_theta(data, theta)?;
    let (&log_noise, kernel_theta) = theta.split_last().ok_or(OUT_OF_LAYOUT)?;
    Ok((
        Kernel::from_log_parameters(data.kind, kernel_theta),
        libm::exp(log_noise),
    ))
}

/// log p(ỹ | θ) alone; leaves κ, the factor and α in `scratch` for
/// [`log_likelihood_gradient`] at the same θ.
pub(super) fn log_likelihood(
    data: &Data<'_>,
    theta: &[f64],
    scratch: &mut ScratchIn<'_>,
) -> Result<f64, Error> {
    let (kernel, noise) = kernel_and_noise(data, theta)?;
    let n = data.n;
    let s2 = kernel.signal_variance;
    let kappa0 = kernel.kind.profile(0.0).0;
    // Profile values of the strict lower triangle, one exponential each.
    let kappa = &mut *scratch.kappa;
    let points = rows(data.x_unit, data.dim);
    for ((i, xi), row) in points
        .clone()
        .enumerate()
        .take(n)
        .zip(PackedRowsMut::new(kappa))
    {
        for (k, xj) in row.iter_mut().take(i).zip(points.clone()) {
            let r2 = kernel.scaled_squared_distance(xi, xj);
            *k = kernel.kind.profile(r2).0;
        }
    }
    // Factor of σ² κ + (σ_n² + jitter) I, along the jitter ladder.
    let kappa = &*kappa;
    let l = &mut *scratch.l;
    ladder(data.base_jitter).climb(|jitter| {
        for (row, kappa_row) in PackedRowsMut::new(l).zip(PackedRows::new(kappa)).take(n) {
            let (diagonal, head) = row.split_last_mut().ok_or(OUT_OF_LAYOUT)?;
            for (lij, kij) in head.iter_mut().zip(kappa_row) {
                *lij = s2 * kij;
            }
            *diagonal = s2 * kappa0 + (noise + jitter);
        }
        cholesky(l, n)
    })?;

    let (Some(alpha), Some(y)) = (scratch.alpha.get_mut(..n), data.y.get(..n)) else {
        return Err(OUT_OF_LAYOUT);
    };
    copy(alpha, y);
    solve_lower(l, n, alpha)?;
    let quadratic = dot(alpha, alpha);
    let log_det_half: f64 = PackedRows::new(l)
        .take(n)
        .map(|row| libm::log(row.last().copied().unwrap_or(f64::NAN)))
        .sum();
    solve_lower_transpose(l, n, alpha)?;
    let value =
        -0.5 * quadratic - log_det_half - 0.5 * n as f64 * libm::log(2.0 * core::f64::consts::PI);
    if !value.is_finite() {
        return Err(Error::NumericalFailure);
    }
    Ok(value)
}

/// The gradient of log p(ỹ | θ) into `gradient[..dim + 2]`, from the state
/// [`log_likelihood`] left in `scratch` for the same θ.
pub(super) fn log_likelihood_gradient(
    data: &Data<'_>,
    theta: &[f64],
    scratch: &mut ScratchIn<'_>,
    gradient: &mut [f64],
) -> Result<(), Error> {
    let (kernel, noise) = kernel_and_noise(data, theta)?;
    let (d, n) = (data.dim.min(MAX_DIM), data.n);
    let found = gradient.len();
    let gradient = gradient.get_mut(..d + 2).ok_or(Error::DimensionMismatch {
        expected: d + 2,
        found,
    })?;
    let s2 = kernel.signal_variance;
    let kappa0 = kernel.kind.profile(0.0).0;
    let l = &mut *scratch.l;
    let kappa = &*scratch.kappa;
    let alpha = &*scratch.alpha;
    // K⁻¹ = L⁻ᵀ L⁻¹, written over L.
    invert_lower_in_place(l, n, scratch.temp)?;
    gram_transpose_in_place(l, n, scratch.temp)?;

    // Q = α αᵀ − K⁻¹; off-diagonal pairs count twice, so no ½ there.
    let mut g_length = [0.0f64; MAX_DIM];
    let (mut g_signal, mut g_noise) = (0.0f64, 0.0f64);
    let inv = head(&kernel.inverse_squared_length_scales, d);
    let mut diff2 = [0.0f64; MAX_DIM];
    let points = rows(data.x_unit, d);
    let triangles = points
        .clone()
        .zip(PackedRows::new(l))
        .zip(PackedRows::new(kappa));
    for (((xi, row), kappa_row), &ai) in triangles.zip(alpha).take(n) {
        let (&lii, head) = row.split_last().ok_or(OUT_OF_LAYOUT)?;
        // Entries j < i: `head` holds exactly i.
        for (((xj, &lij), &kij), &aj) in points.clone().zip(head).zip(kappa_row).zip(alpha) {
            let mut r2 = 0.0;
            for ((dk, (a, b)), w) in diff2.iter_mut().zip(xi.iter().zip(xj)).zip(inv) {
                let t = a - b;
                *dk = t * t;
                r2 += *dk * w;
            }
            let q = ai * aj - lij;
            g_signal += q * kij;
            let qs = q * kernel.kind.slope_from_value(r2, kij);
            for (g, dk) in g_length.iter_mut().zip(&diff2).take(d) {
                *g += qs * dk;
            }
        }
        let q = 0.5 * (ai * ai - lii);
        g_signal += q * kappa0;
        g_noise += q;
    }
    let (g_lengths, tail) = gradient.split_at_mut_checked(d).ok_or(OUT_OF_LAYOUT)?;
    let [g_sig, g_noi] = tail else {
        return Err(OUT_OF_LAYOUT);
    };
    for ((g, w), gl) in g_lengths.iter_mut().zip(inv).zip(&g_length) {
        *g = -2.0 * s2 * w * gl;
    }
    *g_sig = s2 * g_signal;
    *g_noi = noise * g_noise;
    if gradient.iter().any(|g| !g.is_finite()) {
        return Err(Error::NumericalFailure);
    }
    Ok(())
}

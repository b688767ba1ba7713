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
    cholesky, dot, gram_transpose_in_place, invert_lower_in_place, solve_lower,
    solve_lower_transpose,
};

/// Scratch of one evaluation for n observations: two packed n × n
/// triangles (the factor, then K⁻¹; the profile values κ_ij) and two
/// n-vectors.
pub(super) struct Scratch<'w> {
    pub l: &'w mut [f64],
    pub kappa: &'w mut [f64],
    pub alpha: &'w mut [f64],
    pub temp: &'w mut [f64],
}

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
    scratch: &mut Scratch<'_>,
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

/// log p(ỹ | θ) alone; leaves κ, the factor and α in `scratch` for
/// [`log_likelihood_gradient`] at the same θ.
pub(super) fn log_likelihood(
    data: &Data<'_>,
    theta: &[f64],
    scratch: &mut Scratch<'_>,
) -> Result<f64, Error> {
    check_theta(data, theta)?;
    let (d, n) = (data.dim, data.n);
    let kernel = Kernel::from_log_parameters(data.kind, &theta[..=d]);
    let noise = libm::exp(theta[d + 1]);
    let s2 = kernel.signal_variance;
    let kappa0 = kernel.kind.profile(0.0).0;
    // Profile values of the strict lower triangle, one exponential each.
    let kappa = &mut *scratch.kappa;
    for i in 0..n {
        let xi = &data.x_unit[i * d..(i + 1) * d];
        let start = i * (i + 1) / 2;
        for j in 0..i {
            let r2 = kernel.scaled_squared_distance(xi, &data.x_unit[j * d..(j + 1) * d]);
            kappa[start + j] = kernel.kind.profile(r2).0;
        }
    }
    // Factor of σ² κ + (σ_n² + jitter) I, along the jitter ladder.
    let l = &mut *scratch.l;
    ladder(data.base_jitter).climb(|jitter| {
        for i in 0..n {
            let start = i * (i + 1) / 2;
            for j in 0..i {
                l[start + j] = s2 * kappa[start + j];
            }
            l[start + i] = s2 * kappa0 + (noise + jitter);
        }
        cholesky(l, n)
    })?;

    let alpha = &mut scratch.alpha[..n];
    alpha.copy_from_slice(&data.y[..n]);
    solve_lower(l, n, alpha)?;
    let quadratic = dot(alpha, alpha);
    let log_det_half: f64 = (0..n).map(|i| libm::log(l[i * (i + 1) / 2 + i])).sum();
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
    scratch: &mut Scratch<'_>,
    gradient: &mut [f64],
) -> Result<(), Error> {
    check_theta(data, theta)?;
    let (d, n) = (data.dim, data.n);
    if gradient.len() < d + 2 {
        return Err(Error::DimensionMismatch {
            expected: d + 2,
            found: gradient.len(),
        });
    }
    let kernel = Kernel::from_log_parameters(data.kind, &theta[..=d]);
    let noise = libm::exp(theta[d + 1]);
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
    let inv = &kernel.inverse_squared_length_scales;
    let mut diff2 = [0.0f64; MAX_DIM];
    for i in 0..n {
        let xi = &data.x_unit[i * d..(i + 1) * d];
        let start = i * (i + 1) / 2;
        let row = &l[start..start + i + 1];
        for j in 0..i {
            let xj = &data.x_unit[j * d..(j + 1) * d];
            let mut r2 = 0.0;
            for k in 0..d {
                let t = xi[k] - xj[k];
                diff2[k] = t * t;
                r2 += diff2[k] * inv[k];
            }
            let kij = kappa[start + j];
            let q = alpha[i] * alpha[j] - row[j];
            g_signal += q * kij;
            let qs = q * kernel.kind.slope_from_value(r2, kij);
            for k in 0..d {
                g_length[k] += qs * diff2[k];
            }
        }
        let q = 0.5 * (alpha[i] * alpha[i] - row[i]);
        g_signal += q * kappa0;
        g_noise += q;
    }
    for k in 0..d {
        gradient[k] = -2.0 * s2 * inv[k] * g_length[k];
    }
    gradient[d] = s2 * g_signal;
    gradient[d + 1] = noise * g_noise;
    if gradient[..d + 2].iter().any(|g| !g.is_finite()) {
        return Err(Error::NumericalFailure);
    }
    Ok(())
}

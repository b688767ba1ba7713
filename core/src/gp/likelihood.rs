//! Log marginal likelihood of the standardised outputs and its gradient in
//! the log-parameters θ = (log ℓ_0, …, log ℓ_{d−1}, log σ², log σ_n²)
//! (Rasmussen & Williams 2006, eqs. 2.30 and 5.9):
//!
//! log p(ỹ | θ) = −½ ỹᵀ K⁻¹ ỹ − ½ log |K| − (n/2) log 2π,
//! ∂/∂θ_p log p = ½ tr((α αᵀ − K⁻¹) ∂K/∂θ_p), α = K⁻¹ ỹ,
//!
//! with K = σ² κ(R) + (σ_n² + jitter) I. Cost: one Cholesky, one triangular
//! inverse and one product for K⁻¹ (≈ n³/2 multiply-adds in all), then
//! O(n² d) for the traces; the kernel entries are recomputed rather than
//! cached, which costs O(n² d) and saves n²/2 f64 of work space.

use super::MAX_DIM;
use super::model::factorise;
use crate::Error;
use crate::kernel::{Kernel, KernelKind};
use crate::linalg::{dot, invert_lower, lower_gram_transpose, solve_lower, solve_lower_transpose};

/// Scratch of one evaluation for n observations: two packed n × n
/// triangles and α.
pub(super) struct Scratch<'w> {
    pub l: &'w mut [f64],
    pub m: &'w mut [f64],
    pub alpha: &'w mut [f64],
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
    let (d, n) = (data.dim, data.n);
    if theta.len() != d + 2 || gradient.len() < d + 2 || d > MAX_DIM {
        return Err(Error::DimensionMismatch {
            expected: d + 2,
            found: theta.len(),
        });
    }
    let kernel = Kernel::from_log_parameters(data.kind, &theta[..=d]);
    let noise = libm::exp(theta[d + 1]);
    let l = &mut *scratch.l;
    factorise(&kernel, noise, data.x_unit, d, n, l, data.base_jitter)?;

    let alpha = &mut scratch.alpha[..n];
    alpha.copy_from_slice(&data.y[..n]);
    solve_lower(l, n, alpha)?;
    let quadratic = dot(alpha, alpha);
    let log_det_half: f64 = (0..n).map(|i| libm::log(l[i * (i + 1) / 2 + i])).sum();
    solve_lower_transpose(l, n, alpha)?;
    let value =
        -0.5 * quadratic - log_det_half - 0.5 * n as f64 * libm::log(2.0 * core::f64::consts::PI);

    // K⁻¹ = L⁻ᵀ L⁻¹, written over L.
    invert_lower(l, n, scratch.m)?;
    lower_gram_transpose(scratch.m, n, l)?;

    // Q = α αᵀ − K⁻¹; off-diagonal pairs count twice, so no ½ there.
    let mut g_length = [0.0f64; MAX_DIM];
    let (mut g_signal, mut g_noise) = (0.0f64, 0.0f64);
    let inv = &kernel.inverse_squared_length_scales;
    let mut diff2 = [0.0f64; MAX_DIM];
    let kappa0 = kernel.kind.profile(0.0).0;
    for i in 0..n {
        let xi = &data.x_unit[i * d..(i + 1) * d];
        let row = &l[i * (i + 1) / 2..i * (i + 1) / 2 + i + 1];
        for j in 0..i {
            let xj = &data.x_unit[j * d..(j + 1) * d];
            let mut r2 = 0.0;
            for k in 0..d {
                let t = xi[k] - xj[k];
                diff2[k] = t * t;
                r2 += diff2[k] * inv[k];
            }
            let (kappa, slope) = kernel.kind.profile(r2);
            let q = alpha[i] * alpha[j] - row[j];
            g_signal += q * kappa;
            let qs = q * slope;
            for k in 0..d {
                g_length[k] += qs * diff2[k];
            }
        }
        let q = 0.5 * (alpha[i] * alpha[i] - row[i]);
        g_signal += q * kappa0;
        g_noise += q;
    }
    let s2 = kernel.signal_variance;
    for k in 0..d {
        gradient[k] = -2.0 * s2 * inv[k] * g_length[k];
    }
    gradient[d] = s2 * g_signal;
    gradient[d + 1] = noise * g_noise;
    if !value.is_finite() || gradient[..d + 2].iter().any(|g| !g.is_finite()) {
        return Err(Error::NumericalFailure);
    }
    Ok(value)
}

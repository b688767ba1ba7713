//! GP-UCB (Srinivas et al. 2010; Metzen 2015, §II "BO-CPS"):
//! UCB(s, θ) = μ(s, θ) + κ σ(s, θ), with μ and σ² the posterior mean and
//! latent (noise-free) variance in the model's standardised output units.

use crate::{Error, Posterior};

/// Posterior mean μ(x) and latent variance σ²(x) = k(x, x) − w(x)·w(x),
/// clamped at 0 against rounding. `w` is scratch of at least `len()`.
pub fn mean_variance<P: Posterior>(
    posterior: &P,
    x: &[f64],
    w: &mut [f64],
) -> Result<(f64, f64), Error> {
    let mean = posterior.whiten(x, w)?;
    let n = posterior.len();
    let w = w.get(..n).ok_or(Error::BufferTooSmall {
        required: n,
        provided: w.len(),
    })?;
    let ww = crate::linalg::dot(w, w);
    let var = (posterior.prior_covariance(x, x) - ww).max(0.0);
    Ok((mean, var))
}

/// UCB(x) = μ(x) + κ σ(x). `w` is scratch of at least `len()`.
pub fn ucb<P: Posterior>(
    posterior: &P,
    x: &[f64],
    kappa: f64,
    w: &mut [f64],
) -> Result<f64, Error> {
    let (mean, var) = mean_variance(posterior, x, w)?;
    Ok(mean + kappa * libm::sqrt(var))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::acquisition::testgp::DenseGp;

    #[test]
    fn ucb_is_mean_plus_kappa_standard_deviation_of_the_dense_posterior() {
        let gp = DenseGp::toy(3, 12, 1);
        let mut w = [0.0; 12];
        for q in [[0.1, 0.5, 0.9], [0.7, 0.2, 0.3], [2.0, -1.0, 0.5]] {
            let (mean, cov) = gp.joint(&[q.to_vec()]);
            let want = mean[0] + 5.0 * cov[0].sqrt();
            let got = ucb(&gp, &q, 5.0, &mut w).unwrap();
            assert!((got - want).abs() < 1e-12, "{got} vs {want}");
        }
    }

    #[test]
    fn ucb_rejects_a_query_of_the_wrong_length() {
        let gp = DenseGp::toy(3, 4, 1);
        let mut w = [0.0; 4];
        assert!(matches!(
            ucb(&gp, &[0.5, 0.5], 5.0, &mut w),
            Err(Error::DimensionMismatch { .. })
        ));
    }
}

//! GP-UCB (Srinivas et al. 2010; Metzen 2015, §II "BO-CPS"):
//! UCB(s, θ) = μ(s, θ) + κ σ(s, θ), with μ and σ² the posterior mean and
//! latent (noise-free) variance in the model's standardised output units.

use crate::slices::rows_mut;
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
    Ok((mean, latent_variance(posterior, x, w)))
}

/// σ²(x) = k(x, x) − w·w for x's whitened cross-covariance `w` (its first
/// `len()` entries), clamped at 0 against rounding.
fn latent_variance<P: Posterior>(posterior: &P, x: &[f64], w: &[f64]) -> f64 {
    (posterior.prior_covariance(x, x) - crate::linalg::dot(w, w)).max(0.0)
}

/// μ + κ σ.
fn upper_bound(mean: f64, var: f64, kappa: f64) -> f64 {
    mean + kappa * libm::sqrt(var)
}

/// UCB(x) = μ(x) + κ σ(x). `w` is scratch of at least `len()`.
pub fn ucb<P: Posterior>(
    posterior: &P,
    x: &[f64],
    kappa: f64,
    w: &mut [f64],
) -> Result<f64, Error> {
    let (mean, var) = mean_variance(posterior, x, w)?;
    Ok(upper_bound(mean, var, kappa))
}

/// [`ucb`] at four points at once, bit for bit four calls: one
/// [`Posterior::whiten4`] pass over the factor. `w` is scratch of at least
/// 4 `len()`.
pub fn ucb4<P: Posterior>(
    posterior: &P,
    x: [&[f64]; 4],
    kappa: f64,
    w: &mut [f64],
) -> Result<[f64; 4], Error> {
    let n = posterior.len();
    let provided = w.len();
    let mut ws = rows_mut(w, n);
    let (Some(w0), Some(w1), Some(w2), Some(w3)) = (ws.next(), ws.next(), ws.next(), ws.next())
    else {
        if n > 0 {
            return Err(Error::BufferTooSmall {
                required: 4 * n,
                provided,
            });
        }
        // No observation: nothing to whiten, the prior alone.
        let mut out = [0.0; 4];
        for (o, xk) in out.iter_mut().zip(x) {
            *o = ucb(posterior, xk, kappa, &mut [])?;
        }
        return Ok(out);
    };
    let means = posterior.whiten4(x, [&mut *w0, &mut *w1, &mut *w2, &mut *w3])?;
    let mut out = [0.0; 4];
    for (((o, mean), xk), wk) in out
        .iter_mut()
        .zip(means)
        .zip(x)
        .zip([&*w0, &*w1, &*w2, &*w3])
    {
        *o = upper_bound(mean, latent_variance(posterior, xk, wk), kappa);
    }
    Ok(out)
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
    fn ucb4_gives_the_bits_of_four_ucb_calls() {
        let gp = DenseGp::toy(3, 12, 1);
        let q: [[f64; 3]; 4] = [
            [0.1, 0.5, 0.9],
            [0.7, 0.2, 0.3],
            [2.0, -1.0, 0.5],
            [0.5, 0.5, 0.5],
        ];
        let mut w = [0.0; 48];
        let four = ucb4(&gp, q.each_ref().map(|x| &x[..]), 5.0, &mut w).unwrap();
        for (x, v) in q.iter().zip(four) {
            assert_eq!(
                v.to_bits(),
                ucb(&gp, x, 5.0, &mut [0.0; 12]).unwrap().to_bits()
            );
        }
        assert!(matches!(
            ucb4(&gp, q.each_ref().map(|x| &x[..]), 5.0, &mut [0.0; 47]),
            Err(Error::BufferTooSmall { required: 48, .. })
        ));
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

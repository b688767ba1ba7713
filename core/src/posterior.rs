//! The seam between the model and the acquisitions (as BoTorch's
//! `Model.posterior`): an acquisition only sees this trait, never the GP's
//! storage, so it can be tested against a dense reference model.

use crate::slices::{rows, rows_mut};
use crate::{Error, MAX_DIM};

/// The posterior of a Gaussian process over inputs x = (context, parameters).
/// `Sync`, because the contexts of one evaluation may be worked on by
/// several threads at once (`AcesConfig::threads`).
///
/// Inputs are in user units. Outputs are in the model's standardised units:
/// every acquisition here (UCB's argmax, entropy search) is invariant under a
/// positive affine map of the reward.
///
/// With L the Cholesky factor of K + σ_n²I over the n observations X and the
/// whitened cross-covariance w(x) = L⁻¹ k(X, x) (Rasmussen & Williams 2006,
/// Alg. 2.1): the posterior mean is μ(x) = w(x)·(L⁻¹ y) and the posterior
/// covariance of the latent function is cov(a, b) = k(a, b) − w(a)·w(b).
pub trait Posterior: Sync {
    /// Input dimension d.
    fn input_dim(&self) -> usize;
    /// Number of observations n, the length of a whitened vector.
    fn len(&self) -> usize;
    /// Whether there are no observations.
    fn is_empty(&self) -> bool {
        self.len() == 0
    }
    /// Prior covariance k(a, b) of the latent function. `a` and `b` have
    /// length `input_dim()`; the caller guarantees it.
    fn prior_covariance(&self, a: &[f64], b: &[f64]) -> f64;
    /// Observation noise variance σ_n² (not the signal variance σ² of the
    /// kernel).
    fn noise_variance(&self) -> f64;
    /// Writes w(x) into `w[..len()]` and returns μ(x).
    ///
    /// Errors: `x` of the wrong length or not finite, `w` too short.
    fn whiten(&self, x: &[f64], w: &mut [f64]) -> Result<f64, Error>;
    /// [`Posterior::whiten`] of four inputs at once, bit for bit as four
    /// calls (models override it to share their passes over the factor).
    fn whiten4(&self, x: [&[f64]; 4], w: [&mut [f64]; 4]) -> Result<[f64; 4], Error> {
        let [w0, w1, w2, w3] = w;
        Ok([
            self.whiten(x[0], w0)?,
            self.whiten(x[1], w1)?,
            self.whiten(x[2], w2)?,
            self.whiten(x[3], w3)?,
        ])
    }
    /// The input in the model's normalised coordinates (entries past
    /// `input_dim()` are 0), for [`Posterior::prior_covariance_normalised`]:
    /// a caller that evaluates the covariance of one point many times
    /// converts it once. The identity unless the model normalises.
    fn normalise(&self, x: &[f64]) -> [f64; MAX_DIM] {
        let mut u = [0.0; MAX_DIM];
        for (ui, xi) in u.iter_mut().zip(x) {
            *ui = *xi;
        }
        u
    }
    /// k(a, b) for normalised inputs: bit for bit
    /// `prior_covariance(a, b)` when ua = normalise(a) and ub = normalise(b).
    fn prior_covariance_normalised(&self, ua: &[f64], ub: &[f64]) -> f64 {
        let d = self.input_dim();
        self.prior_covariance(&ua[..d.min(ua.len())], &ub[..d.min(ub.len())])
    }
    /// [`Posterior::prior_covariance_normalised`] of `ua` with four inputs,
    /// bit for bit as four calls (a model may compute them side by side).
    fn prior_covariance_normalised4(&self, ua: &[f64], ub: [&[f64]; 4]) -> [f64; 4] {
        ub.map(|b| self.prior_covariance_normalised(ua, b))
    }
    /// Σ ((a_i − b_i) / ℓ_i)² over the first min(|a|, |b|) inputs: the
    /// squared distance in length scales, which no unit of an input changes.
    /// Computed in the model's own normalised coordinates, so that it
    /// neither underflows nor overflows for boxes of any width.
    fn squared_distance_in_length_scales(&self, a: &[f64], b: &[f64]) -> f64;
}

/// Whitens the points of `xs` (rows of `d`) into the rows of `ws` (stride
/// `stride` ≥ `len()`, or 0 when the posterior holds no observation) and
/// writes their means into `means`, four points per
/// [`Posterior::whiten4`] and the rest one by one: the same bits as a
/// `whiten` per point. Stops at the shortest of the three.
pub(crate) fn whiten_rows<P: Posterior + ?Sized>(
    posterior: &P,
    xs: &[f64],
    d: usize,
    ws: &mut [f64],
    stride: usize,
    means: &mut [f64],
) -> Result<(), Error> {
    let d = d.max(1);
    if stride == 0 {
        for (x, m) in rows(xs, d).zip(means.iter_mut()) {
            *m = posterior.whiten(x, &mut [])?;
        }
        return Ok(());
    }
    let mut points = rows(xs, 4 * d);
    let mut quads = rows_mut(ws, 4 * stride);
    let mut fours = rows_mut(means, 4);
    for ((x, w), m) in (&mut points).zip(&mut quads).zip(&mut fours) {
        // x holds 4·d entries and w 4·stride, so every split is in bounds.
        let mut xs = rows(x, d);
        let mut ws = rows_mut(w, stride);
        let (Some(x0), Some(x1), Some(x2), Some(x3)) = (xs.next(), xs.next(), xs.next(), xs.next())
        else {
            continue;
        };
        let (Some(w0), Some(w1), Some(w2), Some(w3)) = (ws.next(), ws.next(), ws.next(), ws.next())
        else {
            continue;
        };
        let means = posterior.whiten4([x0, x1, x2, x3], [w0, w1, w2, w3])?;
        for (mk, v) in m.iter_mut().zip(means) {
            *mk = v;
        }
    }
    let rest = rows(points.remainder(), d);
    let tail = rows_mut(quads.into_remainder(), stride);
    for ((x, w), m) in rest.zip(tail).zip(fours.into_remainder()) {
        *m = posterior.whiten(x, w)?;
    }
    Ok(())
}

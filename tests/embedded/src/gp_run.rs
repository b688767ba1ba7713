//! The GP of the embedded check: 100 trials in 4-D, a hyperparameter fit,
//! then predictions; the digest covers the fitted hyperparameters, the
//! jitter and every predicted mean and variance. Written once for both
//! sides: the bare-metal `gp` program runs it on a Cortex-M4F (under QEMU),
//! the host check runs the same code, and the two must agree bit for bit
//! (f64 arithmetic is IEEE-exact on both: software double precision on the
//! M4F, and libm rather than the platform's maths library).

use crate::digest::Digest;
use aces_core::Error;
use aces_core::gp::{Gp, GpConfig};
use aces_core::random::Rng;

pub const DIM: usize = 4;
pub const TRIALS: usize = 100;
const LOWER: [f64; DIM] = [0.0, -1.0, 0.4, -1.5];
const UPPER: [f64; DIM] = [2.5, 1.0, 2.0, 1.5];

pub fn config() -> Result<GpConfig, Error> {
    GpConfig::new(&LOWER, &UPPER, TRIALS)
}

/// f64 elements of the model's storage and of the fit's scratch.
pub fn required_len() -> Result<(usize, usize), Error> {
    let c = config()?;
    Ok((Gp::required_len(&c)?, Gp::fit_work_len(&c)))
}

fn truth(x: &[f64; DIM]) -> f64 {
    libm::sin(2.0 * x[0]) * libm::cos(x[1]) - 0.5 * (x[2] - 1.2) * (x[2] - 1.2) + 0.3 * x[3]
}

/// The GP of the `TRIALS` observations in `storage`, not yet fitted, and
/// the stream that drew them.
pub fn build(storage: &mut [f64]) -> Result<(Gp<'_>, Rng), Error> {
    let c = config()?;
    let mut gp = Gp::new(&c, storage)?;
    let mut rng = Rng::new(2015, 7);
    let mut x = [0.0; DIM];
    for _ in 0..TRIALS {
        for (i, v) in x.iter_mut().enumerate() {
            *v = rng.uniform_in(LOWER[i], UPPER[i]);
        }
        gp.add(&x, truth(&x) + 0.01 * rng.normal())?;
    }
    Ok((gp, rng))
}

/// The hyperparameter fit of the check.
pub fn fit(gp: &mut Gp<'_>, work: &mut [f64]) -> Result<(), Error> {
    gp.fit(2015, 8, work).map(|_| ())
}

/// Builds, fits and queries the GP in `storage` and `work`.
pub fn run(storage: &mut [f64], work: &mut [f64]) -> Result<Digest, Error> {
    let (mut gp, mut rng) = build(storage)?;
    let mut x = [0.0; DIM];
    fit(&mut gp, work)?;
    let mut digest = Digest::new();
    let h = gp.hyperparameters()?;
    for v in h.length_scales[..DIM]
        .iter()
        .chain([&h.signal_variance, &h.noise_variance])
    {
        digest.add(*v);
    }
    digest.add(gp.jitter());
    for _ in 0..16 {
        for (i, v) in x.iter_mut().enumerate() {
            *v = rng.uniform_in(LOWER[i], UPPER[i]);
        }
        let (mean, var) = gp.predict(&x, work)?;
        digest.add(mean);
        digest.add(var);
    }
    Ok(digest)
}

//! The throw-like task both examples learn, with their configuration and
//! the evaluation of a learned policy.
//!
//! The context s is a target on the floor, s ∈ [1, 2.5] × [−1, 1] m; the
//! parameters θ = (τ, g0) are a throw's duration and bearing,
//! τ ∈ [0.4, 2], g0 ∈ [−π/2, π/2] (the boxes of the paper's COMPI task,
//! Metzen 2015, §IV). The reward, that of the crate's golden tests, is
//! highest at τ*(s) = 2.2 − 0.7 |s| and g0*(s) = atan2(s₂, s₁), where it is
//! −0.3 |s|: farther targets are harder, so rewards of different contexts
//! are not comparable, which is what ACES is built for.

use aces::{Config, Error, Optimizer, Strategy};

pub const TRIALS: usize = 40;

/// ACES_20 on the task's boxes, with the Monte Carlo sizes reduced from
/// the paper's (16 contexts instead of 100, 10 representers, 100 trial
/// points, 256 samples) so that the 40 trials take under 30 s even in a
/// debug build (1.6 s optimised).
pub fn config() -> Result<Config, Error> {
    let h = core::f64::consts::FRAC_PI_2;
    Ok(Config {
        capacity: TRIALS,
        n_contexts: 16,
        n_neighbours: 16,
        n_representers: 10,
        n_trial_points: 100,
        n_samples: 256,
        seed: 1,
        ..Config::paper(
            &[1.0, -1.0],
            &[2.5, 1.0],
            &[0.4, -h],
            &[2.0, h],
            Strategy::Aces,
        )?
    })
}

pub fn reward(s: &[f64], theta: &[f64]) -> f64 {
    let distance = s[0].hypot(s[1]);
    let tau = 2.2 - 0.7 * distance;
    let g0 = s[1].atan2(s[0]);
    -0.3 * distance - 2.0 * (theta[0] - tau).powi(2) - (theta[1] - g0).powi(2)
}

/// The best reward attainable at s (τ* clipped to the box).
pub fn best_reward(s: &[f64]) -> f64 {
    let tau = (2.2 - 0.7 * s[0].hypot(s[1])).max(0.4);
    reward(s, &[tau, s[1].atan2(s[0])])
}

/// Mean reward and mean regret of the policy over a 4 × 4 grid of test
/// targets (the cells' centres); `each` sees the policy's parameters at
/// every target.
pub fn evaluate(
    optimizer: &mut Optimizer<'_>,
    mut each: impl FnMut(&[f64; 2]),
) -> Result<(f64, f64), Error> {
    let (mut total, mut regret) = (0.0, 0.0);
    for i in 0..4 {
        for j in 0..4 {
            let s = [
                1.0 + 1.5 * (i as f64 + 0.5) / 4.0,
                -1.0 + 2.0 * (j as f64 + 0.5) / 4.0,
            ];
            let mut theta = [0.0; 2];
            optimizer.policy(&s, &mut theta)?;
            let r = reward(&s, &theta);
            total += r;
            regret += best_reward(&s) - r;
            each(&theta);
        }
    }
    Ok((total / 16.0, regret / 16.0))
}

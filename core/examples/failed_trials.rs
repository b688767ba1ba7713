//! The learning loop of `learning_loop.rs` on a robot whose trials can
//! fail: a throw with a duration τ > 1.7 s or a bearing |g0| > 1.2 rad
//! trips a (simulated) safety stop and gives no reward. Such trials are
//! told with `tell_failure`: they count against the capacity, and the model
//! is told an imputed reward, the worst successful reward less one standard
//! deviation of the successful rewards, revised as successes arrive (0
//! before the first). The best throw of every target lies outside the
//! forbidden region, so the learner has to find out where the region is
//! and stay away from it.
//!
//! Every 5 trials the loop prints the failures so far and the mean reward
//! and regret of the learned C-REPS policy over a 4 × 4 grid of targets
//! (a policy's parameters in the forbidden region would fail as well; the
//! share of such targets is printed too).
//!
//! The Monte Carlo sizes are reduced from the paper's, as in
//! `learning_loop.rs`, so that the 40 trials take under 30 s even in a
//! debug build (1.6 s optimised):
//!
//! ```sh
//! cargo run --release --example failed_trials -p aces-bo
//! ```

use aces::{Config, Error, Optimizer, Strategy};

const TRIALS: usize = 40;

fn reward(s: &[f64], theta: &[f64]) -> f64 {
    let distance = s[0].hypot(s[1]);
    let tau = 2.2 - 0.7 * distance;
    let g0 = s[1].atan2(s[0]);
    -0.3 * distance - 2.0 * (theta[0] - tau).powi(2) - (theta[1] - g0).powi(2)
}

/// The safety stop: no reward for these parameters.
fn fails(theta: &[f64]) -> bool {
    theta[0] > 1.7 || theta[1].abs() > 1.2
}

/// The best reward attainable at s (τ* clipped to the box; it never fails).
fn best_reward(s: &[f64]) -> f64 {
    let tau = (2.2 - 0.7 * s[0].hypot(s[1])).max(0.4);
    reward(s, &[tau, s[1].atan2(s[0])])
}

/// Mean reward and regret of the policy over a 4 × 4 grid of targets, and
/// the number of targets where its parameters would fail.
fn evaluate(optimizer: &mut Optimizer<'_>) -> Result<(f64, f64, usize), Error> {
    let (mut total, mut regret, mut failing) = (0.0, 0.0, 0);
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
            failing += usize::from(fails(&theta));
        }
    }
    Ok((total / 16.0, regret / 16.0, failing))
}

fn main() -> Result<(), Error> {
    let h = core::f64::consts::FRAC_PI_2;
    let mut config = Config::paper(
        &[1.0, -1.0],
        &[2.5, 1.0],
        &[0.4, -h],
        &[2.0, h],
        Strategy::Aces,
    )?;
    config.capacity = TRIALS;
    config.n_contexts = 16;
    config.n_neighbours = 16;
    config.n_representers = 10;
    config.n_trial_points = 100;
    config.n_samples = 256;
    config.seed = 1;

    let mut buffer = vec![0.0; Optimizer::required_len(&config)?];
    let mut optimizer = Optimizer::new(&config, &mut buffer)?;
    for trial in 1..=TRIALS {
        let (mut s, mut theta) = ([0.0; 2], [0.0; 2]);
        optimizer.select(&mut s, &mut theta)?;
        if fails(&theta) {
            optimizer.tell_failure(&s, &theta)?;
        } else {
            optimizer.tell(&s, &theta, reward(&s, &theta))?;
        }
        if trial % 5 == 0 {
            let (mean, regret, failing) = evaluate(&mut optimizer)?;
            println!(
                "trial {trial:3}  failures {:2}  policy mean reward {mean:8.4}  \
                 mean regret {regret:7.4}  failing targets {failing:2}/16",
                optimizer.failure_count()
            );
        }
    }
    println!(
        "{} of {} trials failed",
        optimizer.failure_count(),
        optimizer.trial_count()
    );
    Ok(())
}

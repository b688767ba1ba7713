//! A complete learning loop: ACES learns a contextual throw-like task.
//!
//! The context s is a target on the floor, s ∈ [1, 2.5] × [−1, 1] m; the
//! parameters θ = (τ, g0) are a throw's duration and bearing,
//! τ ∈ [0.4, 2], g0 ∈ [−π/2, π/2] (the boxes of the paper's COMPI task,
//! Metzen 2015, §IV). The reward, that of the crate's golden tests, is
//! highest at τ*(s) = 2.2 − 0.7 |s| and g0*(s) = atan2(s₂, s₁), where it is
//! −0.3 |s|: farther targets are harder, so rewards of different contexts
//! are not comparable, which is what ACES is built for.
//!
//! Every 5 trials the loop prints the mean reward of the learned C-REPS
//! policy over a 4 × 4 grid of test targets and its mean regret against
//! the best parameters of each target.
//!
//! The Monte Carlo sizes are reduced from the paper's (16 contexts instead
//! of 100, 10 representers, 100 trial points, 256 samples) so that the 40
//! trials take under 30 s even in a debug build (1.6 s optimised):
//!
//! ```sh
//! cargo run --release --example learning_loop -p aces-bo
//! ```

use aces::{Config, Error, Optimizer, Strategy};

const TRIALS: usize = 40;

fn reward(s: &[f64], theta: &[f64]) -> f64 {
    let distance = s[0].hypot(s[1]);
    let tau = 2.2 - 0.7 * distance;
    let g0 = s[1].atan2(s[0]);
    -0.3 * distance - 2.0 * (theta[0] - tau).powi(2) - (theta[1] - g0).powi(2)
}

/// The best reward attainable at s (τ* clipped to the box).
fn best_reward(s: &[f64]) -> f64 {
    let tau = (2.2 - 0.7 * s[0].hypot(s[1])).max(0.4);
    reward(s, &[tau, s[1].atan2(s[0])])
}

/// Mean reward and mean regret of the policy over a 4 × 4 grid of targets.
fn evaluate(optimizer: &mut Optimizer<'_>) -> Result<(f64, f64), Error> {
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
        }
    }
    Ok((total / 16.0, regret / 16.0))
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

    // All storage comes from one buffer, sized once.
    let mut buffer = vec![0.0; Optimizer::required_len(&config)?];
    println!("buffer {} bytes", 8 * buffer.len());
    let mut optimizer = Optimizer::new(&config, &mut buffer)?;
    for trial in 1..=TRIALS {
        let (mut s, mut theta) = ([0.0; 2], [0.0; 2]);
        // ACES chooses the target and the throw.
        optimizer.select(&mut s, &mut theta)?;
        optimizer.tell(&s, &theta, reward(&s, &theta))?;
        if trial % 5 == 0 {
            let (mean, regret) = evaluate(&mut optimizer)?;
            println!("trial {trial:3}  policy mean reward {mean:8.4}  mean regret {regret:7.4}");
        }
    }
    let mut theta = [0.0; 2];
    optimizer.policy(&[2.0, 0.5], &mut theta)?;
    println!(
        "target (2.0, 0.5): tau {:.3} g0 {:.3} (best {:.3}, {:.3})",
        theta[0],
        theta[1],
        2.2 - 0.7 * 2.0f64.hypot(0.5),
        0.5f64.atan2(2.0)
    );
    Ok(())
}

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
//! share of such targets is printed too). The task and its configuration
//! are those of `learning_loop.rs` (`throw_task/mod.rs`); the 40 trials
//! take under 30 s even in a debug build (1.6 s optimised):
//!
//! ```sh
//! cargo run --release --example failed_trials -p aces-bo
//! ```

mod throw_task;

use aces::{Error, Optimizer};
use throw_task::{TRIALS, evaluate, reward};

/// The safety stop: no reward for these parameters (the best throw of
/// every target never trips it).
fn fails(theta: &[f64]) -> bool {
    theta[0] > 1.7 || theta[1].abs() > 1.2
}

fn main() -> Result<(), Error> {
    let config = throw_task::config()?;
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
            let mut failing = 0;
            let (mean, regret) =
                evaluate(&mut optimizer, |theta| failing += usize::from(fails(theta)))?;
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

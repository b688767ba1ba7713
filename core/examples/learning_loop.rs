//! A complete learning loop: ACES learns a contextual throw-like task, the
//! one of `throw_task/mod.rs` (a target on the floor as the context, a
//! throw's duration and bearing as the parameters).
//!
//! Every 5 trials the loop prints the mean reward of the learned C-REPS
//! policy over a 4 × 4 grid of test targets and its mean regret against
//! the best parameters of each target. The 40 trials take under 30 s even
//! in a debug build (1.6 s optimised):
//!
//! ```sh
//! cargo run --release --example learning_loop -p aces-bo
//! ```

mod throw_task;

use aces::{Error, Optimizer};
use throw_task::{TRIALS, evaluate, reward};

fn main() -> Result<(), Error> {
    let config = throw_task::config()?;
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
            let (mean, regret) = evaluate(&mut optimizer, |_| {})?;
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

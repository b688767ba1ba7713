//! Active Contextual Entropy Search (ACES, Metzen 2015) and its baselines over a
//! Gaussian-process model of reward(context, parameters), with the C-REPS
//! upper-level policy.
//!
//! `no_std`, no `alloc`: every buffer is carved from caller-provided storage
//! whose size a `required_*` function computes from the configuration.
//!
//! # A complete learning loop
//!
//! A toy task: in context s ∈ [0, 1] the best parameter is θ*(s) = s/2 + ¼.
//! ACES chooses context and parameters of each trial; after the trials the
//! C-REPS policy maps any context to parameters.
//!
//! ```
//! use aces::{Config, Optimizer, Strategy};
//!
//! let reward = |s: f64, th: f64| -(th - 0.5 * s - 0.25).powi(2);
//! let mut config = Config::paper(&[0.0], &[1.0], &[0.0], &[1.0], Strategy::Aces)?;
//! // Smaller Monte Carlo sizes than the paper's keep the example quick.
//! config.capacity = 20;
//! config.n_contexts = 10;
//! config.n_neighbours = 3;
//! config.n_representers = 8;
//! config.n_trial_points = 60;
//! config.n_samples = 200;
//! config.inner_evaluations = 40;
//!
//! // All storage comes from one buffer, sized once.
//! let mut buffer = vec![0.0; Optimizer::required_len(&config)?];
//! let mut optimizer = Optimizer::new(&config, &mut buffer)?;
//! for _ in 0..20 {
//!     let (mut s, mut th) = ([0.0], [0.0]);
//!     optimizer.select(&mut s, &mut th)?;
//!     optimizer.tell(&s, &th, reward(s[0], th[0]))?;
//! }
//! let mut th = [0.0];
//! optimizer.policy(&[0.5], &mut th)?;
//! assert!((th[0] - 0.5).abs() < 0.1, "policy at s = 0.5: θ = {}", th[0]);
//! let (mean, variance) = optimizer.predict(&[0.5], &[0.5])?;
//! assert!(variance >= 0.0 && mean.is_finite());
//! # Ok::<(), aces::Error>(())
//! ```
#![no_std]
#![forbid(unsafe_code)]
#![warn(clippy::too_many_lines)]

#[cfg(any(test, feature = "std"))]
extern crate std;

pub mod acquisition;
mod bounds;
pub mod checkpoint;
pub mod engine;
pub mod error;
pub mod gp;
pub mod kernel;
pub mod linalg;
pub mod optimise;
mod plan;
pub mod policy;
pub mod posterior;
pub mod random;
mod slices;
pub mod special;

pub use acquisition::es::SamplePrecision;
pub use engine::{
    Config, Hyperprior, MAX_CONTEXT_DIM, MAX_FIT_RESTARTS, MAX_INNER_RESTARTS, MAX_PARAM_DIM,
    Optimizer, RECOMMENDED_INNER_EVALUATIONS, RECOMMENDED_INNER_RESTARTS, Refit, Strategy,
};
pub use error::Error;
pub use gp::{Hyperparameters, KernelKind, MAX_DIM};
pub use policy::PolicyKind;
pub use posterior::Posterior;

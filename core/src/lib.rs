//! Active Contextual Entropy Search (ACES, Metzen 2015) and its baselines over a
//! Gaussian-process model of reward(context, parameters), with the C-REPS
//! upper-level policy.
//!
//! `no_std`, no `alloc`: every buffer is carved from caller-provided storage
//! whose size a `required_*` function computes from the configuration.
#![no_std]
#![forbid(unsafe_code)]

#[cfg(test)]
extern crate std;

pub mod checkpoint;
pub mod error;
pub mod gp;
pub mod kernel;
pub mod linalg;
pub mod optimise;
pub mod policy;
pub mod posterior;
pub mod random;
pub mod special;

pub use error::Error;
pub use gp::MAX_DIM;
pub use posterior::Posterior;

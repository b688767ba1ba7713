//! Acquisition functions over the [`crate::Posterior`] seam: GP-UCB, entropy
//! search for one context, ACES over a context set, and the pieces they
//! share (context set, Thompson-sampled representers).

pub mod aces;
pub mod contexts;
pub mod es;
#[cfg(test)]
mod testgp;
pub mod thompson;
pub mod ucb;

pub use aces::{Aces, AcesConfig};

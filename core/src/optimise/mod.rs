//! Optimisers over a box, for the inner problems of the acquisitions, the
//! policy and the GP's hyperparameter fit. None knows about the model.

pub use crate::bounds::Bounds;

pub mod cmaes;
pub mod direct;
pub mod lbfgs;

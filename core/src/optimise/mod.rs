//! Optimisers over a box, for the inner problems of the acquisitions, the
//! policy and the GP's hyperparameter fit.

pub mod lbfgs;

//! Inner optimisers: each maximises (or minimises) a closure over a box and
//! knows nothing of the model.

pub mod cmaes;
pub mod direct;

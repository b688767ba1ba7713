//! The COMPI ball-throwing environment and the paper's experiment.

pub mod experiment;

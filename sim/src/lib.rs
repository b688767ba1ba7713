//! The COMPI ball-throwing environment and the paper's experiment.
#![deny(unsafe_code)]

pub mod dmp;
pub mod experiment;
pub mod mujoco;
pub mod throw;

pub use throw::{
    Landing, ModelSource, Outcome, ThrowConfig, ThrowEnvironment, ThrowError, VelocityPenalty,
};

//! The paper's experiment (Metzen 2015, section 4): for each method, R
//! independent runs of E episodes, the upper-level policy evaluated offline
//! every 10 episodes at test contexts on a grid; results as CSV, SVG plots and
//! a Markdown summary.
//!
//! The runner sees the task only through [`Environment`] and the method only
//! through [`Learner`], so any environment and any method plug in.

pub mod cli;
pub mod compi;
pub mod engine;
pub mod environment;
pub mod error;
pub mod evaluation;
pub mod learner;
pub mod method;
pub mod optimum;
pub mod output;
pub mod pipeline;
pub mod plot;
pub mod record;
pub mod runner;
pub mod summary;

pub use environment::{Bounds, Environment};
pub use error::{BoxError, ExperimentError};
pub use evaluation::{OptimumLanding, TestSet};
pub use learner::{Learner, LearnerFactory, LearnerSpec};
pub use method::{Method, Readout};
pub use optimum::{Optimum, OptimumSearch};
pub use output::ExperimentInfo;
pub use record::{Evaluation, LandingPoint, RunRecord, Trial};
pub use runner::Protocol;

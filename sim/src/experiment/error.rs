//! The runner's error type: every failure names where it happened, so a
//! long experiment that stops says which run, episode and trial did it.

use std::fmt;
use std::path::PathBuf;

use super::method::Method;

/// An error from any component, boxed so environments can keep their own type.
pub type BoxError = Box<dyn std::error::Error + Send + Sync + 'static>;

/// Why an experiment step failed.
#[derive(Debug)]
pub enum ExperimentError {
    /// The environment failed a trial (a throw that never lands, a blow-up).
    Environment {
        context: Vec<f64>,
        params: Vec<f64>,
        source: BoxError,
    },
    /// The environment could not be created.
    EnvironmentSetup(BoxError),
    /// The method (learner) rejected a call.
    Learner {
        method: Method,
        run: usize,
        episode: usize,
        source: aces::Error,
    },
    /// The method proposed a trial (or its policy parameters) outside the
    /// context or parameter box, or not finite.
    Proposal {
        method: Method,
        run: usize,
        episode: usize,
        context: Vec<f64>,
        params: Vec<f64>,
    },
    /// A run failed; the inner error says how.
    Run {
        method: Method,
        run: usize,
        source: Box<ExperimentError>,
    },
    /// Reading or writing a file failed.
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    /// A CSV file could not be read or written.
    Csv { path: PathBuf, source: csv::Error },
    /// A file's contents do not fit what the runner expects.
    Format { path: PathBuf, message: String },
    /// Drawing a plot failed.
    Plot { path: PathBuf, message: String },
    /// Settings are inconsistent (bounds, run range, merged parts).
    Invalid(String),
}

impl fmt::Display for ExperimentError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ExperimentError::Environment {
                context,
                params,
                source,
            } => write!(
                f,
                "environment failed at context {context:?}, parameters {params:?}: {source}"
            ),
            ExperimentError::EnvironmentSetup(source) => {
                write!(f, "environment could not be created: {source}")
            }
            ExperimentError::Learner {
                method,
                run,
                episode,
                source,
            } => write!(
                f,
                "{} (run {run}, episode {episode}) failed: {source}",
                method.name()
            ),
            ExperimentError::Proposal {
                method,
                run,
                episode,
                context,
                params,
            } => write!(
                f,
                "{} (run {run}, episode {episode}) proposed context {context:?}, parameters \
                 {params:?} outside the boxes",
                method.name()
            ),
            ExperimentError::Run {
                method,
                run,
                source,
            } => write!(f, "{} run {run}: {source}", method.name()),
            ExperimentError::Io { path, source } => write!(f, "{}: {source}", path.display()),
            ExperimentError::Csv { path, source } => write!(f, "{}: {source}", path.display()),
            ExperimentError::Format { path, message } => {
                write!(f, "{}: {message}", path.display())
            }
            ExperimentError::Plot { path, message } => {
                write!(f, "plot {}: {message}", path.display())
            }
            ExperimentError::Invalid(message) => f.write_str(message),
        }
    }
}

impl std::error::Error for ExperimentError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            ExperimentError::Environment { source, .. } => Some(source.as_ref()),
            ExperimentError::EnvironmentSetup(source) => Some(source.as_ref()),
            ExperimentError::Learner { source, .. } => Some(source),
            ExperimentError::Run { source, .. } => Some(source.as_ref()),
            ExperimentError::Io { source, .. } => Some(source),
            ExperimentError::Csv { source, .. } => Some(source),
            _ => None,
        }
    }
}

/// Attaches a path to an I/O error.
pub(crate) fn io_at(path: &std::path::Path) -> impl FnOnce(std::io::Error) -> ExperimentError {
    let path = path.to_path_buf();
    move |source| ExperimentError::Io { path, source }
}

/// Attaches a path to a CSV error.
pub(crate) fn csv_at(path: &std::path::Path) -> impl FnOnce(csv::Error) -> ExperimentError {
    let path = path.to_path_buf();
    move |source| ExperimentError::Csv { path, source }
}

//! The one error type of the crate: every fallible operation returns it and
//! leaves its receiver exactly as it was.

use core::fmt;

/// Why an operation failed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Error {
    /// A configuration field is invalid; the field's name is given.
    InvalidConfig(&'static str),
    /// A caller-provided buffer is shorter than required.
    BufferTooSmall {
        /// Elements needed.
        required: usize,
        /// Elements given.
        provided: usize,
    },
    /// A slice has the wrong length.
    DimensionMismatch {
        /// The length required.
        expected: usize,
        /// The length given.
        found: usize,
    },
    /// An input value is NaN or infinite.
    NonFinite,
    /// An input value lies outside its configured bounds.
    OutOfBounds,
    /// The fixed capacity for observations is exhausted.
    CapacityExhausted,
    /// A covariance matrix stayed indefinite after the largest jitter.
    NotPositiveDefinite,
    /// The operation needs at least one observation.
    NoObservations,
    /// An iterative method produced a non-finite value.
    NumericalFailure,
    /// A checkpoint is shorter than its header says.
    CheckpointTruncated,
    /// A checkpoint's checksum does not match its contents.
    CheckpointCorrupt,
    /// A checkpoint was written by an incompatible format version.
    CheckpointVersion,
    /// A checkpoint was written for a different configuration.
    CheckpointMismatch,
    /// A reward too far from the others to be represented: with fixed
    /// hyperparameters outputs are only centred, so |y − ȳ| must not
    /// exceed f64::MAX, nor must the weights L⁻¹(y − ȳ) (which can when
    /// rewards of order f64::MAX differ at nearby inputs). Fitted
    /// hyperparameters standardise the outputs and accept every finite
    /// reward.
    RewardRange,
}

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Error::InvalidConfig(field) => write!(f, "invalid configuration field `{field}`"),
            Error::BufferTooSmall { required, provided } => {
                write!(f, "buffer too small: {provided} given, {required} required")
            }
            Error::DimensionMismatch { expected, found } => {
                write!(f, "wrong length: {found} given, {expected} expected")
            }
            Error::NonFinite => f.write_str("input is NaN or infinite"),
            Error::OutOfBounds => f.write_str("input outside the configured bounds"),
            Error::CapacityExhausted => f.write_str("observation capacity exhausted"),
            Error::NotPositiveDefinite => {
                f.write_str("covariance not positive definite even with maximal jitter")
            }
            Error::NoObservations => f.write_str("no observations yet"),
            Error::NumericalFailure => f.write_str("numerical failure (non-finite intermediate)"),
            Error::CheckpointTruncated => f.write_str("checkpoint truncated"),
            Error::CheckpointCorrupt => f.write_str("checkpoint checksum mismatch"),
            Error::CheckpointVersion => f.write_str("checkpoint format version not supported"),
            Error::CheckpointMismatch => {
                f.write_str("checkpoint written for another configuration")
            }
            Error::RewardRange => f.write_str("reward too far from the others to be represented"),
        }
    }
}

impl core::error::Error for Error {}

//! Status codes of the C ABI: OK and one code per kind of failure.

use aces_core::Error;

/// The result of every fallible call. `ACES_OK` is zero; every other value
/// names one kind of failure, and the call that returned it changed nothing.
#[repr(C)]
#[allow(non_camel_case_types, clippy::upper_case_acronyms)]
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum aces_status {
    /// Success.
    ACES_OK = 0,
    /// A required pointer argument is null.
    ACES_ERR_NULL_POINTER = 1,
    /// A pointer is not aligned for its type (`mem` of `aces_init`: to
    /// `aces_required_align()`; `double *`: to `alignof(double)`).
    ACES_ERR_MISALIGNED = 2,
    /// A configuration field is invalid (`aces_config_validate` names it).
    ACES_ERR_INVALID_CONFIG = 3,
    /// A caller's buffer is shorter than required.
    ACES_ERR_BUFFER_TOO_SMALL = 4,
    /// An array length differs from the configured dimension.
    ACES_ERR_DIMENSION_MISMATCH = 5,
    /// An input number is NaN or infinite.
    ACES_ERR_NON_FINITE = 6,
    /// An input number lies outside its configured bounds.
    ACES_ERR_OUT_OF_BOUNDS = 7,
    /// The configured trial capacity is used up.
    ACES_ERR_CAPACITY_EXHAUSTED = 8,
    /// A covariance stayed indefinite after the largest jitter.
    ACES_ERR_NOT_POSITIVE_DEFINITE = 9,
    /// The call needs at least one trial.
    ACES_ERR_NO_OBSERVATIONS = 10,
    /// A numerical method produced a non-finite value.
    ACES_ERR_NUMERICAL_FAILURE = 11,
    /// A checkpoint is shorter than its header says.
    ACES_ERR_CHECKPOINT_TRUNCATED = 12,
    /// A checkpoint was altered: its magic or checksum is wrong, or its
    /// contents are impossible for the configuration.
    ACES_ERR_CHECKPOINT_CORRUPT = 13,
    /// A checkpoint was written by another format version.
    ACES_ERR_CHECKPOINT_VERSION = 14,
    /// A checkpoint was written for another configuration.
    ACES_ERR_CHECKPOINT_MISMATCH = 15,
    /// `aces_new` could not allocate (hosted builds only).
    ACES_ERR_OUT_OF_MEMORY = 16,
    /// The library panicked; a bug. Hosted builds catch it at the boundary.
    ACES_ERR_PANIC = 17,
    /// A reward too far from the others to be represented: with
    /// `ACES_REFIT_FIXED` rewards are only centred, and |reward − mean|
    /// must stay below DBL_MAX, as must the model's weights, which can
    /// exceed it when rewards of order DBL_MAX differ at nearby inputs.
    /// Fitted hyperparameters accept every finite reward.
    ACES_ERR_REWARD_RANGE = 18,
}

impl From<Error> for aces_status {
    fn from(e: Error) -> Self {
        match e {
            Error::InvalidConfig(_) => aces_status::ACES_ERR_INVALID_CONFIG,
            Error::BufferTooSmall { .. } => aces_status::ACES_ERR_BUFFER_TOO_SMALL,
            Error::DimensionMismatch { .. } => aces_status::ACES_ERR_DIMENSION_MISMATCH,
            Error::NonFinite => aces_status::ACES_ERR_NON_FINITE,
            Error::OutOfBounds => aces_status::ACES_ERR_OUT_OF_BOUNDS,
            Error::CapacityExhausted => aces_status::ACES_ERR_CAPACITY_EXHAUSTED,
            Error::NotPositiveDefinite => aces_status::ACES_ERR_NOT_POSITIVE_DEFINITE,
            Error::NoObservations => aces_status::ACES_ERR_NO_OBSERVATIONS,
            Error::NumericalFailure => aces_status::ACES_ERR_NUMERICAL_FAILURE,
            Error::CheckpointTruncated => aces_status::ACES_ERR_CHECKPOINT_TRUNCATED,
            Error::CheckpointCorrupt => aces_status::ACES_ERR_CHECKPOINT_CORRUPT,
            Error::CheckpointVersion => aces_status::ACES_ERR_CHECKPOINT_VERSION,
            Error::CheckpointMismatch => aces_status::ACES_ERR_CHECKPOINT_MISMATCH,
            Error::RewardRange => aces_status::ACES_ERR_REWARD_RANGE,
        }
    }
}

/// Every status with its message, in code order; the messages are C strings.
const MESSAGES: [(aces_status, &str); 19] = [
    (aces_status::ACES_OK, "ok\0"),
    (
        aces_status::ACES_ERR_NULL_POINTER,
        "null pointer argument\0",
    ),
    (aces_status::ACES_ERR_MISALIGNED, "misaligned pointer\0"),
    (
        aces_status::ACES_ERR_INVALID_CONFIG,
        "invalid configuration\0",
    ),
    (aces_status::ACES_ERR_BUFFER_TOO_SMALL, "buffer too small\0"),
    (
        aces_status::ACES_ERR_DIMENSION_MISMATCH,
        "array length differs from the configured dimension\0",
    ),
    (
        aces_status::ACES_ERR_NON_FINITE,
        "input is NaN or infinite\0",
    ),
    (
        aces_status::ACES_ERR_OUT_OF_BOUNDS,
        "input outside the configured bounds\0",
    ),
    (
        aces_status::ACES_ERR_CAPACITY_EXHAUSTED,
        "trial capacity exhausted\0",
    ),
    (
        aces_status::ACES_ERR_NOT_POSITIVE_DEFINITE,
        "covariance not positive definite even with maximal jitter\0",
    ),
    (aces_status::ACES_ERR_NO_OBSERVATIONS, "no trials yet\0"),
    (
        aces_status::ACES_ERR_NUMERICAL_FAILURE,
        "numerical failure (non-finite intermediate)\0",
    ),
    (
        aces_status::ACES_ERR_CHECKPOINT_TRUNCATED,
        "checkpoint truncated\0",
    ),
    (
        aces_status::ACES_ERR_CHECKPOINT_CORRUPT,
        "checkpoint corrupt (altered bytes)\0",
    ),
    (
        aces_status::ACES_ERR_CHECKPOINT_VERSION,
        "checkpoint format version not supported\0",
    ),
    (
        aces_status::ACES_ERR_CHECKPOINT_MISMATCH,
        "checkpoint written for another configuration\0",
    ),
    (aces_status::ACES_ERR_OUT_OF_MEMORY, "out of memory\0"),
    (
        aces_status::ACES_ERR_PANIC,
        "internal error (panic caught)\0",
    ),
    (
        aces_status::ACES_ERR_REWARD_RANGE,
        "reward too far from the others to be represented\0",
    ),
];

/// The message of a status code as a C string; any other integer gives
/// "unknown status".
pub(crate) fn message(code: i32) -> &'static str {
    MESSAGES
        .iter()
        .find(|(s, _)| *s as i32 == code)
        .map_or("unknown status\0", |(_, m)| m)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn message_table_lists_every_code_once_in_order() {
        for (i, (s, m)) in MESSAGES.iter().enumerate() {
            assert_eq!(*s as usize, i);
            assert!(m.ends_with('\0') && !m[..m.len() - 1].contains('\0'));
        }
        assert_eq!(message(-1), "unknown status\0");
        assert_eq!(message(MESSAGES.len() as i32), "unknown status\0");
    }

    #[test]
    fn each_error_kind_maps_to_its_own_code() {
        let errors = [
            Error::InvalidConfig("x"),
            Error::BufferTooSmall {
                required: 2,
                provided: 1,
            },
            Error::DimensionMismatch {
                expected: 2,
                found: 1,
            },
            Error::NonFinite,
            Error::OutOfBounds,
            Error::CapacityExhausted,
            Error::NotPositiveDefinite,
            Error::NoObservations,
            Error::NumericalFailure,
            Error::CheckpointTruncated,
            Error::CheckpointCorrupt,
            Error::CheckpointVersion,
            Error::CheckpointMismatch,
            Error::RewardRange,
        ];
        let codes: std::vec::Vec<i32> = errors
            .iter()
            .map(|&e| aces_status::from(e) as i32)
            .collect();
        for (i, c) in codes.iter().enumerate() {
            assert_ne!(*c, 0);
            assert!(!codes[..i].contains(c), "{:?} shares a code", errors[i]);
        }
    }
}

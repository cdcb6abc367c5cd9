//! The crate's one error type.

use thiserror::Error;

/// Calls that cannot be answered at all. A match that merely fails (a poor fit, too few
/// covered points, ...) is not an error: it is a [`crate::Match`] with a rejected
/// [`crate::Verdict`].
#[derive(Debug, Clone, PartialEq, Error)]
pub enum MmError {
    /// A configuration value is out of range (zero spacing, negative thresholds, ...).
    #[error("invalid configuration: {0}")]
    InvalidConfig(String),
    /// A sample pushed into a [`crate::Sequence`] has a NaN or infinite time, position or
    /// feature; it is ignored.
    #[error("non-finite input sample: {0}")]
    NonFiniteInput(&'static str),
    /// A sample pushed into a [`crate::Sequence`] is older than the previous one; it is
    /// ignored.
    #[error("sample time {t_s} s precedes the previous sample at {prev_t_s} s")]
    TimeWentBackwards {
        /// Time of the rejected sample.
        t_s: f64,
        /// Time of the sample before it.
        prev_t_s: f64,
    },
    /// The matcher was given no map levels.
    #[error("no map levels given (need at least the full-resolution map)")]
    NoMapLevels,
    /// Point and feature slices of different lengths.
    #[error("{points} points but {features} features")]
    LengthMismatch {
        /// Number of points.
        points: usize,
        /// Number of features.
        features: usize,
    },
    /// The prior covariance is not finite, not symmetric or not positive semi-definite.
    #[error("invalid prior covariance: {0}")]
    InvalidPrior(&'static str),
}

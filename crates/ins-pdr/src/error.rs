//! The crate's one error type.

use thiserror::Error;

/// Everything that can go wrong in `ins-pdr`.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum InsPdrError {
    /// A sample's time is not after the previous one on the same stream.
    #[error("time not increasing: sample at {t_s} s after {prev_t_s} s")]
    NonMonotonicTime {
        /// Time of the offending sample, s.
        t_s: f64,
        /// Time of the previous sample, s.
        prev_t_s: f64,
    },
    /// A sample, configuration value or measurement that is NaN, infinite or out of range.
    #[error("invalid input: {0}")]
    InvalidInput(String),
    /// The specific force is too small to tell where "down" is (free fall or zeros).
    #[error("cannot align: mean specific force {norm_m_s2} m/s² is too far from gravity")]
    AlignmentFailed {
        /// Norm of the mean specific force, m/s².
        norm_m_s2: f64,
    },
    /// A measurement's innovation covariance is not positive definite.
    #[error("singular innovation covariance in the {0} update")]
    SingularInnovation(&'static str),
    /// The calibration data cannot determine the magnetometer bias.
    #[error("magnetometer calibration undetermined: {0}")]
    CalibrationUndetermined(String),
    /// An operation that needs an aligned navigation state was called before alignment.
    #[error("not aligned yet: the initial alignment window has not been filled")]
    NotAligned,
}

/// `Result` with [`InsPdrError`].
pub type Result<T> = std::result::Result<T, InsPdrError>;

/// Returns `Err(InvalidInput)` unless every value is finite.
pub(crate) fn check_finite(what: &str, values: &[f64]) -> Result<()> {
    if values.iter().all(|v| v.is_finite()) {
        Ok(())
    } else {
        Err(InsPdrError::InvalidInput(format!("{what} is not finite")))
    }
}

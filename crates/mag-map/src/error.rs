//! The crate's one error type.

use thiserror::Error;

/// Everything that can go wrong when building, querying or (de)serialising a [`crate::MagMap`].
#[derive(Debug, Error)]
pub enum MapError {
    /// Grid dimensions that cannot describe a map (zero, too large, or a bad resolution).
    #[error("invalid map geometry: {0}")]
    InvalidGeometry(String),
    /// Input data that cannot be used (NaN coordinates, no samples, ...).
    #[error("invalid input: {0}")]
    InvalidInput(String),
}

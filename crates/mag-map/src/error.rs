//! The crate's one error type.

use thiserror::Error;

/// Everything that can go wrong when building, querying or (de)serialising a [`crate::MagMap`].
#[derive(Debug, Error)]
pub enum MapError {
    /// Grid dimensions that cannot describe a map (zero, too large, or a bad resolution).
    #[error("invalid map geometry: {0}")]
    InvalidGeometry(String),
    /// Input data that cannot be used (NaN coordinates, no samples, bad configuration, ...).
    #[error("invalid input: {0}")]
    InvalidInput(String),
    /// Reading or writing a map file failed.
    #[error("map file I/O")]
    Io(#[from] std::io::Error),
    /// The data does not start with the map file magic bytes: not a map file.
    #[error("not a magloc map file (bad magic bytes)")]
    BadMagic,
    /// A map file of a format version this crate cannot read (usually a newer one).
    #[error(
        "map file format version {found} is not supported (this build reads versions 1 to {supported})"
    )]
    UnsupportedVersion {
        /// Version in the file.
        found: u32,
        /// The newest version this build reads (it reads every version from 1 on).
        supported: u32,
    },
    /// The map file ends before its header or payload does.
    #[error("map file is truncated")]
    Truncated,
    /// The map file's checksum does not match its content.
    #[error("map file checksum mismatch (stored {stored:#018x}, computed {computed:#018x})")]
    ChecksumMismatch {
        /// Checksum stored in the header.
        stored: u64,
        /// Checksum of the bytes read.
        computed: u64,
    },
    /// A map file whose header or payload is inconsistent.
    #[error("corrupt map file: {0}")]
    Corrupt(String),
}

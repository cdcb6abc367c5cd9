//! The crate's one error type.

use std::path::PathBuf;

use crate::Format;

/// Why a log could not be read (or written). Every variant names the file; those about
/// a place in the file also give the 1-based line number.
///
/// Recoverable defects of single lines are not errors: they are skipped and listed in
/// the [`ReadReport`](crate::ReadReport).
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// The operating system refused to open or read the file.
    #[error("{}: {source}", path.display())]
    Io {
        /// File being read.
        path: PathBuf,
        /// What the OS said.
        #[source]
        source: std::io::Error,
    },
    /// A line exceeds the configured limit (1 MiB by default); the reader stops.
    #[error("{}:{line}: line longer than {limit} bytes; refusing it (not a text sensor log?)", path.display())]
    LineTooLong {
        /// File being read.
        path: PathBuf,
        /// Line number.
        line: u64,
        /// The limit, bytes.
        limit: usize,
    },
    /// The file holds no bytes at all (or only blank lines).
    #[error("{}: empty file", path.display())]
    Empty {
        /// File being read.
        path: PathBuf,
    },
    /// The file is not in the format the caller asked for.
    #[error("{}:{line}: not {} log ({reason}){hint}", path.display(), with_article(*format))]
    WrongFormat {
        /// File being read.
        path: PathBuf,
        /// Line where the reader gave up.
        line: u64,
        /// Format asked for.
        format: Format,
        /// Format the first bytes look like, if any.
        detected: Option<Format>,
        /// What did not match.
        reason: String,
        /// `"; this looks like ..., use --format ..."` or empty.
        hint: String,
    },
    /// The file was read to its end but held no accelerometer, gyroscope or
    /// magnetometer record (headers only, waypoints only, or nothing recognisable).
    #[error("{}: no sensor records (accelerometer, gyroscope, magnetometer) in {lines} lines ({positions} position records, {skipped} lines skipped){hint}", path.display())]
    NoSensorRecords {
        /// File being read.
        path: PathBuf,
        /// Lines read.
        lines: u64,
        /// Position records seen.
        positions: u64,
        /// Lines skipped as defective.
        skipped: u64,
        /// Format hint or empty.
        hint: String,
    },
    /// A fatal defect at one line (e.g. a CSV file of an unsupported version).
    #[error("{}:{line}: {reason}", path.display())]
    Invalid {
        /// File being read.
        path: PathBuf,
        /// Line number (0 when not about a line).
        line: u64,
        /// What is wrong.
        reason: String,
    },
    /// A path given as a log or a directory of logs cannot be used.
    #[error("{}: {reason}", path.display())]
    Path {
        /// The path.
        path: PathBuf,
        /// What is wrong with it.
        reason: String,
    },
    /// [`CsvWriter`](crate::CsvWriter) was given something the CSV format cannot hold.
    #[error("CSV writer: {reason}")]
    Unwritable {
        /// What cannot be written.
        reason: String,
    },
}

impl Error {
    /// The file the error is about, if any.
    pub fn path(&self) -> Option<&std::path::Path> {
        match self {
            Error::Io { path, .. }
            | Error::LineTooLong { path, .. }
            | Error::Empty { path }
            | Error::WrongFormat { path, .. }
            | Error::NoSensorRecords { path, .. }
            | Error::Invalid { path, .. }
            | Error::Path { path, .. } => Some(path),
            Error::Unwritable { .. } => None,
        }
    }
}

/// The format's short name for messages, upper case, with its article: "an ILC",
/// "a GSD", "a CSV".
fn with_article(format: Format) -> &'static str {
    match format {
        Format::Ilc => "an ILC",
        Format::Gsd => "a GSD",
        Format::Csv => "a CSV",
    }
}

/// Formats the `"; this looks like ..."` hint for a detected format different from the
/// one asked for.
pub(crate) fn format_hint(asked: Format, detected: Option<Format>) -> String {
    match detected {
        Some(d) if d != asked => {
            format!("; this looks like {}; use --format {}", d.long_name(), d)
        }
        _ => String::new(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wrong_format_names_the_format_with_its_article() {
        let e = |format| {
            Error::WrongFormat {
                path: PathBuf::from("x.txt"),
                line: 3,
                format,
                detected: None,
                reason: "no record".into(),
                hint: String::new(),
            }
            .to_string()
        };
        assert_eq!(e(Format::Ilc), "x.txt:3: not an ILC log (no record)");
        assert_eq!(e(Format::Gsd), "x.txt:3: not a GSD log (no record)");
        assert_eq!(e(Format::Csv), "x.txt:3: not a CSV log (no record)");
    }
}

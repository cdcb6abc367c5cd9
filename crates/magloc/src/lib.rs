//! # magloc: the library behind the `magloc` command line
//!
//! The command line is a thin layer over these modules, so that what it reports can be
//! reproduced (and tested) from code:
//!
//! - [`dataset`]: logs on disk (ILC, GetSensorData, magloc CSV) to paired IMU samples,
//!   magnetometer samples, ground truth and survey marks; magnetometer calibration.
//! - [`pipeline`]: survey logs to a map, test logs through `fusion::run`, the evaluation
//!   report of `shared/docs/architecture.md` and the paper's Table 1.
//! - [`demo`]: the synthetic buildings A, B, C of `fixtures/`.
//! - [`plot`]: SVG heat maps with tracks, and cumulative error curves.
//! - [`progress`]: progress bars for long runs.

pub mod dataset;
pub mod demo;
pub mod pipeline;
pub mod plot;
pub mod progress;

/// An error and its causes on one line, joined with `: ` as `{:#}` does, but without a
/// cause whose text the line already ends with: a reader's error such as
/// `FILE: No such file or directory (os error 2)` keeps the OS error as its source, and
/// `{:#}` would print that reason twice.
pub fn error_line(e: &anyhow::Error) -> String {
    let mut line = String::new();
    for cause in e.chain() {
        let text = cause.to_string();
        if line.is_empty() {
            line = text;
        } else if !line.ends_with(&text) {
            line.push_str(": ");
            line.push_str(&text);
        }
    }
    line
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn error_line_names_a_repeated_cause_once() {
        let io = std::io::Error::new(std::io::ErrorKind::NotFound, "no such file");
        let e = anyhow::Error::new(sensor_log::Error::Io {
            path: "x.txt".into(),
            source: io,
        });
        assert_eq!(format!("{e:#}"), "x.txt: no such file: no such file");
        assert_eq!(error_line(&e), "x.txt: no such file");
        let e = e.context("reading the survey");
        assert_eq!(error_line(&e), "reading the survey: x.txt: no such file");
    }
}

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

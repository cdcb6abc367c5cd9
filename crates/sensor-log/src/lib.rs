//! # sensor-log: readers for smartphone sensor logs
//!
//! Streaming readers for Indoor Location Competition path files ([`Format::Ilc`]),
//! GetSensorData logfiles of the IPIN competitions ([`Format::Gsd`]) and the
//! project's own CSV ([`Format::Csv`], docs/formats.md, with a [`CsvWriter`]). Every
//! reader is an iterator of [`Record`]s over any [`BufRead`](std::io::BufRead), line by
//! line (a 1 GB log needs no more memory than a short one), with the header in
//! [`LogMeta`] and a [`ReadReport`] of what was skipped, recovered or noticed, by line.
//! [`Log`] loads a whole file into per-stream vectors sorted by time; [`list_logs`]
//! turns a directory argument into the sorted list of its log files;
//! [`GeoReference`] puts WGS-84 landmarks into a local East-North frame. Files may be
//! gzip-compressed ([`LogReader::open`] detects it by the magic bytes).
//!
//! | format | fields, time base, defects handled |
//! |---|---|
//! | [`Format::Ilc`] | module [`ilc`] |
//! | [`Format::Gsd`] | module [`gsd`] (with the POSI clock mapping) |
//! | [`Format::Csv`] | module [`csv`], docs/formats.md |
//!
//! Times are seconds as `f64` on one clock per log ([`LogMeta::time_base`] says
//! which); vectors are in the phone's body frame (Android axes); positions in metres in
//! the map frame (x east or plan x, y north or plan y).
//!
//! Bad input never panics: a defective line is skipped and listed in the report; a
//! file that cannot be read as asked (wrong format, binary, empty, headers only, a line
//! over 1 MiB) is an [`Error`] naming the file and line.
//!
//! ```
//! use sensor_log::{Format, Log, ReadOptions, Record};
//!
//! let csv = "# magloc-csv 1\n# phone=midrange-1\nkind,t_s,v1,v2,v3\n\
//!            A,0.00,0.03,0.10,9.81\nG,0.00,0.001,0.0,0.0\nM,0.01,21.3,-5.1,-44.8\n\
//!            W,0.00,12.5,3.0\nA,0.01,0.03,0.11,9.80\nA,bad,1,2,3\n";
//! let log = Log::read(csv.as_bytes(), Format::Csv, ReadOptions::default())?;
//! assert_eq!(log.meta.model.as_deref(), Some("midrange-1"));
//! assert_eq!((log.accel.len(), log.gyro.len(), log.mag.len()), (2, 1, 1));
//! assert_eq!(log.positions[0].x_m, 12.5);
//! // The malformed line is reported with its line number, not fatal.
//! assert_eq!(log.report.warnings[0].line, 9);
//!
//! // Or stream record by record:
//! let reader = sensor_log::LogReader::new(csv.as_bytes(), Format::Csv, ReadOptions::default())?;
//! let n_mag = reader.filter(|r| matches!(r, Ok(Record::Mag(_)))).count();
//! assert_eq!(n_mag, 1);
//! # Ok::<(), sensor_log::Error>(())
//! ```

mod core;
pub mod csv;
mod error;
mod geo;
pub mod gsd;
pub mod ilc;
mod log;
mod record;
mod report;

pub use csv::{CsvReader, CsvWriter, CSV_COLUMNS, CSV_MAGIC};
pub use error::Error;
pub use geo::GeoReference;
pub use gsd::GsdReader;
pub use ilc::IlcReader;
pub use log::{detect_format, list_logs, Log, LogReader};
pub use record::{
    Format, LogMeta, MagCalibration, MagChoice, MagUncalibratedSample, PositionFix, PositionKind,
    ReadOptions, Record, RecordKind,
};
pub use report::{KindCounts, ReadReport, SkipReason, Warning};

pub use ins_pdr::{MagSample, Vec3Sample};

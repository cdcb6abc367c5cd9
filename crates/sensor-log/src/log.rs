//! One reader for any format, whole-log loading, and directories of logs.

use std::fs::File;
use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};

use ins_pdr::{MagSample, Vec3Sample};

use crate::{
    CsvReader, Error, Format, GsdReader, IlcReader, LogMeta, MagUncalibratedSample, PositionFix,
    PositionKind, ReadOptions, ReadReport, Record,
};

/// A streaming reader of any supported format.
#[derive(Debug)]
pub enum LogReader<R> {
    /// ILC path file.
    Ilc(IlcReader<R>),
    /// GetSensorData logfile.
    Gsd(GsdReader<R>),
    /// magloc CSV.
    Csv(CsvReader<R>),
}

impl<R: BufRead> LogReader<R> {
    /// A reader of `format` over `inner`; reads the header.
    pub fn new(inner: R, format: Format, opts: ReadOptions) -> Result<Self, Error> {
        Ok(match format {
            Format::Ilc => LogReader::Ilc(IlcReader::new(inner, opts)?),
            Format::Gsd => LogReader::Gsd(GsdReader::new(inner, opts)?),
            Format::Csv => LogReader::Csv(CsvReader::new(inner, opts)?),
        })
    }

    /// Header information.
    pub fn meta(&self) -> &LogMeta {
        match self {
            LogReader::Ilc(r) => r.meta(),
            LogReader::Gsd(r) => r.meta(),
            LogReader::Csv(r) => r.meta(),
        }
    }

    /// What was read and skipped so far.
    pub fn report(&self) -> &ReadReport {
        match self {
            LogReader::Ilc(r) => r.report(),
            LogReader::Gsd(r) => r.report(),
            LogReader::Csv(r) => r.report(),
        }
    }

    /// Metadata and report, consuming the reader.
    pub fn into_parts(self) -> (LogMeta, ReadReport) {
        match self {
            LogReader::Ilc(r) => r.into_parts(),
            LogReader::Gsd(r) => r.into_parts(),
            LogReader::Csv(r) => r.into_parts(),
        }
    }
}

/// What [`LogReader::open`] reads from: the file, decompressed on the fly when it is
/// gzip-compressed (detected by its magic bytes, whatever its name).
pub type FileSource = Box<dyn BufRead + Send>;

impl LogReader<FileSource> {
    /// Opens a file (plain or gzip-compressed); `opts.path` is set to `path`.
    pub fn open(path: &Path, format: Format, mut opts: ReadOptions) -> Result<Self, Error> {
        let file = File::open(path).map_err(|source| Error::Io {
            path: path.to_owned(),
            source,
        })?;
        if file.metadata().is_ok_and(|m| m.is_dir()) {
            return Err(Error::Path {
                path: path.to_owned(),
                reason: "is a directory, not a log file".into(),
            });
        }
        opts.path = path.to_owned();
        let mut plain = BufReader::with_capacity(1 << 16, file);
        let gzip = plain
            .fill_buf()
            .map_err(|source| Error::Io {
                path: path.to_owned(),
                source,
            })?
            .starts_with(&[0x1f, 0x8b]);
        let source: FileSource = if gzip {
            Box::new(BufReader::with_capacity(
                1 << 16,
                flate2::read::MultiGzDecoder::new(plain),
            ))
        } else {
            Box::new(plain)
        };
        LogReader::new(source, format, opts)
    }
}

impl<R: BufRead> Iterator for LogReader<R> {
    type Item = Result<Record, Error>;

    fn next(&mut self) -> Option<Self::Item> {
        match self {
            LogReader::Ilc(r) => r.next(),
            LogReader::Gsd(r) => r.next(),
            LogReader::Csv(r) => r.next(),
        }
    }
}

/// A whole log in memory, each stream sorted by time, for offline use.
///
/// Loading sorts each stream stably by time (the file order is kept among equal
/// times), drops exact duplicates (same time and values as one of the 8 records kept
/// before it at that time; counted in [`ReadReport::duplicates_dropped`]) and, among waypoints at the same time, keeps the
/// first (counted as `DuplicateWaypoint` / `ConflictingWaypoint` like the readers do).
#[derive(Debug, Clone, PartialEq)]
pub struct Log {
    /// Header information.
    pub meta: LogMeta,
    /// Accelerometer, m/s².
    pub accel: Vec<Vec3Sample>,
    /// Gyroscope, rad/s.
    pub gyro: Vec<Vec3Sample>,
    /// Magnetometer, µT ([`LogMeta::mag_calibration`] tells which kind).
    pub mag: Vec<MagSample>,
    /// Uncalibrated magnetometer with bias (ILC, when asked for).
    pub mag_uncalibrated: Vec<MagUncalibratedSample>,
    /// Waypoints and dense truth, by time.
    pub positions: Vec<PositionFix>,
    /// What the reader did.
    pub report: ReadReport,
}

impl Log {
    /// Reads a whole log from `inner`.
    pub fn read<R: BufRead>(inner: R, format: Format, opts: ReadOptions) -> Result<Log, Error> {
        Self::collect(LogReader::new(inner, format, opts)?)
    }

    /// Reads a whole log file.
    pub fn open(path: &Path, format: Format, opts: ReadOptions) -> Result<Log, Error> {
        Self::collect(LogReader::open(path, format, opts)?)
    }

    fn collect<R: BufRead>(mut reader: LogReader<R>) -> Result<Log, Error> {
        let mut accel = Vec::new();
        let mut gyro = Vec::new();
        let mut mag = Vec::new();
        let mut mag_uncalibrated = Vec::new();
        let mut positions = Vec::new();
        for rec in reader.by_ref() {
            match rec? {
                Record::Accel(s) => accel.push(s),
                Record::Gyro(s) => gyro.push(s),
                Record::Mag(s) => mag.push(s),
                Record::MagUncalibrated(s) => mag_uncalibrated.push(s),
                Record::Position(p) => positions.push(p),
            }
        }
        let (meta, mut report) = reader.into_parts();
        let mut dropped = 0;
        dropped += sort_dedup(&mut accel, |s| s.t_s);
        dropped += sort_dedup(&mut gyro, |s| s.t_s);
        dropped += sort_dedup(&mut mag, |s| s.t_s);
        dropped += sort_dedup(&mut mag_uncalibrated, |s| s.t_s);
        dropped += sort_dedup(&mut positions, |p| p.t_s);
        report.duplicates_dropped += dropped as u64;
        // Same-time waypoints that were not adjacent in the file.
        let mut kept: Vec<PositionFix> = Vec::with_capacity(positions.len());
        let mut last_wp: Option<PositionFix> = None;
        for p in positions {
            if p.kind == PositionKind::Waypoint {
                if let Some(q) = last_wp.filter(|q| q.t_s == p.t_s) {
                    let reason = if q.x_m == p.x_m && q.y_m == p.y_m {
                        crate::SkipReason::DuplicateWaypoint
                    } else {
                        crate::SkipReason::ConflictingWaypoint
                    };
                    let detail = format!("t = {} s ({}, {})", p.t_s, p.x_m, p.y_m);
                    report.skip(0, reason, &detail);
                    continue;
                }
                last_wp = Some(p);
            }
            kept.push(p);
        }
        Ok(Log {
            meta,
            accel,
            gyro,
            mag,
            mag_uncalibrated,
            positions: kept,
            report,
        })
    }

    /// Waypoints only (sparse ground truth), by time.
    pub fn waypoints(&self) -> impl Iterator<Item = &PositionFix> {
        self.positions
            .iter()
            .filter(|p| p.kind == PositionKind::Waypoint)
    }

    /// Time span covered by the sensor streams, s: `(first, last)`.
    pub fn sensor_span_s(&self) -> Option<(f64, f64)> {
        let firsts = [
            self.accel.first().map(|s| s.t_s),
            self.gyro.first().map(|s| s.t_s),
            self.mag.first().map(|s| s.t_s),
        ];
        let lasts = [
            self.accel.last().map(|s| s.t_s),
            self.gyro.last().map(|s| s.t_s),
            self.mag.last().map(|s| s.t_s),
        ];
        let t0 = firsts.iter().flatten().copied().reduce(f64::min)?;
        let t1 = lasts.iter().flatten().copied().reduce(f64::max)?;
        Some((t0, t1))
    }
}

/// Records at the same time compared with each other for exact duplicates: bounded, so
/// that a file of millions of records at one time costs linear time, not quadratic.
const DEDUP_WINDOW: usize = 8;

/// Stable sort by time, then removal of exact duplicates: a record equal to one of the
/// [`DEDUP_WINDOW`] kept records before it at the same time; returns the number removed.
fn sort_dedup<T: PartialEq + Copy>(v: &mut Vec<T>, t: impl Fn(&T) -> f64) -> usize {
    if v.windows(2).any(|w| t(&w[1]) < t(&w[0])) {
        v.sort_by(|a, b| t(a).total_cmp(&t(b)));
    }
    let before = v.len();
    let mut out: Vec<T> = Vec::with_capacity(v.len());
    let mut run_start = 0;
    for x in v.iter() {
        if out.last().is_none_or(|l| t(l) != t(x)) {
            run_start = out.len();
        }
        let from = run_start.max(out.len().saturating_sub(DEDUP_WINDOW));
        if !out[from..].contains(x) {
            out.push(*x);
        }
    }
    *v = out;
    before - v.len()
}

/// The log files a path stands for, sorted by file name: the file itself, or the
/// regular files directly in a directory whose extension is `format`'s (`.txt` for ILC
/// and GSD, `.csv` for CSV; case-insensitive; also with `.gz` after it), hidden files
/// excluded. An ILC floor
/// folder holding no such files but a `path_data_files/` folder stands for that folder.
/// An empty result is an error.
pub fn list_logs(path: &Path, format: Format) -> Result<Vec<PathBuf>, Error> {
    let meta = std::fs::metadata(path).map_err(|source| Error::Io {
        path: path.to_owned(),
        source,
    })?;
    if meta.is_file() {
        return Ok(vec![path.to_owned()]);
    }
    if !meta.is_dir() {
        return Err(Error::Path {
            path: path.to_owned(),
            reason: "neither a file nor a directory".into(),
        });
    }
    let mut files = logs_in(path, format)?;
    if files.is_empty() && format == Format::Ilc {
        let sub = path.join("path_data_files");
        if sub.is_dir() {
            files = logs_in(&sub, format)?;
        }
    }
    if files.is_empty() {
        return Err(Error::Path {
            path: path.to_owned(),
            reason: format!("no *.{} log files in this directory", format.extension()),
        });
    }
    Ok(files)
}

/// Guesses the format of a log from its first 64 KiB (decompressed when it is gzip), by
/// [`Format::detect`]: of the file itself, or, for a directory, of the first of its log
/// files (`*.txt` or `*.csv`, also `.gz`, sorted by name; an ILC floor folder's
/// `path_data_files/`). `Ok(None)` when nothing looks familiar (or the directory holds
/// no log file); an error when the file cannot be read.
pub fn detect_format(path: &Path) -> Result<Option<Format>, Error> {
    let file = if path.is_dir() {
        let mut files = logs_in(path, Format::Ilc)?;
        files.extend(logs_in(path, Format::Csv)?);
        let sub = path.join("path_data_files");
        if files.is_empty() && sub.is_dir() {
            files = logs_in(&sub, Format::Ilc)?;
        }
        files.sort_by(|a, b| a.file_name().cmp(&b.file_name()));
        match files.into_iter().next() {
            Some(f) => f,
            None => return Ok(None),
        }
    } else {
        path.to_owned()
    };
    let io = |source| Error::Io {
        path: file.clone(),
        source,
    };
    let mut plain = BufReader::new(File::open(&file).map_err(io)?);
    let gzip = plain.fill_buf().map_err(io)?.starts_with(&[0x1f, 0x8b]);
    let mut head = Vec::new();
    let limit = 64 << 10;
    let read = if gzip {
        std::io::Read::read_to_end(
            &mut std::io::Read::take(flate2::read::MultiGzDecoder::new(plain), limit),
            &mut head,
        )
    } else {
        std::io::Read::read_to_end(&mut std::io::Read::take(plain, limit), &mut head)
    };
    // A gzip stream cut short still has a head to look at.
    if read.is_err() && head.is_empty() {
        read.map_err(io)?;
    }
    Ok(Format::detect(&head))
}

fn logs_in(dir: &Path, format: Format) -> Result<Vec<PathBuf>, Error> {
    let io = |source| Error::Io {
        path: dir.to_owned(),
        source,
    };
    let mut files = Vec::new();
    for entry in std::fs::read_dir(dir).map_err(io)? {
        let entry = entry.map_err(io)?;
        let p = entry.path();
        let name = entry.file_name();
        let name = name.to_string_lossy();
        // `name.EXT` or `name.EXT.gz`, case-insensitive.
        let lower = name.to_ascii_lowercase();
        let lower = lower.strip_suffix(".gz").unwrap_or(&lower);
        let ext_ok = lower.ends_with(&format!(".{}", format.extension()));
        if name.starts_with('.') || !ext_ok || !p.is_file() {
            continue;
        }
        files.push(p);
    }
    files.sort_by(|a, b| a.file_name().cmp(&b.file_name()));
    Ok(files)
}

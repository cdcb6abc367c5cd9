//! The project's CSV log (`--format csv`, docs/formats.md): reader and writer.
//!
//! Header keys given meaning: `phone` → [`LogMeta::model`], `brand`, `building` →
//! [`LogMeta::site`], `floor`, `start` → [`LogMeta::start_time`]; all keys are kept in
//! [`LogMeta::extra`]. `t_s` is used as written. `M` is the raw (uncalibrated)
//! magnetometer ([`MagCalibration::Uncalibrated`](crate::MagCalibration)).

use std::io::{BufRead, BufWriter, Write};

use ins_pdr::{MagSample, Vec3Sample};

use crate::core::{
    next_record, parse3, parse_f64, read_header, split_into, Core, LineFormat, Next,
};
use crate::report::SkipReason;
use crate::{Error, Format, LogMeta, PositionFix, PositionKind, ReadOptions, ReadReport, Record};

/// First line of every magloc CSV log.
pub const CSV_MAGIC: &str = "# magloc-csv 1";
/// The optional column header line.
pub const CSV_COLUMNS: &str = "kind,t_s,v1,v2,v3";

/// Streaming reader of a magloc CSV log.
#[derive(Debug)]
pub struct CsvReader<R> {
    core: Core<R>,
    meta: LogMeta,
    line_pending: bool,
    last_waypoint: Option<(f64, f64, f64)>,
}

impl<R: BufRead> CsvReader<R> {
    /// Checks the `# magloc-csv 1` line and reads the metadata lines.
    pub fn new(inner: R, opts: ReadOptions) -> Result<Self, Error> {
        let mut r = CsvReader {
            core: Core::new(inner, Format::Csv, opts),
            meta: LogMeta::new(Format::Csv),
            line_pending: false,
            last_waypoint: None,
        };
        r.meta.time_base = "t_s as written".into();
        // Line 1: the format version.
        match r.core.read_line()? {
            Next::Eof => {
                return Err(Error::Empty {
                    path: r.core.opts.path.clone(),
                })
            }
            Next::Skipped => return Err(r.core.wrong_format("line 1 is not text".into())),
            Next::Line => {}
        }
        let first = Core::with_line(&mut r, |r| &mut r.core, |_, t| t.trim_end().to_owned());
        if first != CSV_MAGIC {
            if let Some(v) = first.strip_prefix("# magloc-csv ") {
                return Err(Error::Invalid {
                    path: r.core.opts.path.clone(),
                    line: 1,
                    reason: format!(
                        "magloc-csv version {:?} is not supported (this reader knows version 1)",
                        crate::record::truncate(v, 20)
                    ),
                });
            }
            if first.trim().is_empty()
                && r.core.lines.head().iter().all(|b| b.is_ascii_whitespace())
            {
                return Err(Error::Empty {
                    path: r.core.opts.path.clone(),
                });
            }
            return Err(r.core.wrong_format(format!("line 1 is not `{CSV_MAGIC}`")));
        }
        read_header(&mut r)?;
        Ok(r)
    }

    /// Header information.
    pub fn meta(&self) -> &LogMeta {
        &self.meta
    }

    /// What was read and skipped so far.
    pub fn report(&self) -> &ReadReport {
        &self.core.report
    }

    /// Metadata and report, consuming the reader.
    pub fn into_parts(self) -> (LogMeta, ReadReport) {
        (self.meta, self.core.report)
    }
}

impl<R: BufRead> LineFormat<R> for CsvReader<R> {
    const HEADER_PREFIX: char = '#';

    fn core(&mut self) -> &mut Core<R> {
        &mut self.core
    }

    fn line_pending(&mut self) -> &mut bool {
        &mut self.line_pending
    }

    fn header_line(&mut self, text: &str) {
        let body = text[1..].trim();
        let Some((key, value)) = body.split_once('=') else {
            self.core.skip(SkipReason::BadMetadata, text);
            self.meta.push_extra(body, "");
            return;
        };
        let (key, value) = (key.trim(), value.trim());
        match key {
            "phone" => self.meta.model = Some(value.to_owned()),
            "brand" => self.meta.brand = Some(value.to_owned()),
            "building" => self.meta.site = Some(value.to_owned()),
            "floor" => self.meta.floor = Some(value.to_owned()),
            "start" => self.meta.start_time = Some(value.to_owned()),
            _ => {}
        }
        self.meta.push_extra(key, value);
    }

    fn data_line(&mut self, text: &str) -> bool {
        let mut f = [""; 8];
        let n = split_into(text, ',', &mut f);
        let kind = f[0].trim();
        if kind == "kind" {
            return true; // column header
        }
        let expected: &[usize] = match kind {
            "A" | "G" | "M" => &[5],
            "W" => &[4],
            "T" => &[4, 5],
            _ => {
                self.core.skip(SkipReason::UnknownKind, text);
                return false;
            }
        };
        if !expected.contains(&n) {
            let detail = format!("{kind} with {n} fields");
            self.core.skip(SkipReason::FieldCount, &detail);
            return false;
        }
        let Some(t_s) = parse_f64(f[1]) else {
            self.core.skip(SkipReason::BadNumber, f[1]);
            return false;
        };
        if !t_s.is_finite() {
            self.core.skip(SkipReason::NonFinite, f[1]);
            return false;
        }
        match kind {
            "A" | "G" | "M" => {
                let Some(xyz) = parse3(&f[2..5]) else {
                    self.core.skip(SkipReason::BadNumber, text);
                    return false;
                };
                if !self.core.finite_ok(&xyz) {
                    return false;
                }
                let rec = match kind {
                    "A" => Record::Accel(Vec3Sample { t_s, xyz }),
                    "G" => Record::Gyro(Vec3Sample { t_s, xyz }),
                    _ => Record::Mag(MagSample { t_s, field_ut: xyz }),
                };
                self.core.emit(rec);
            }
            _ => {
                let (Some(x_m), Some(y_m)) = (parse_f64(f[2]), parse_f64(f[3])) else {
                    self.core.skip(SkipReason::BadNumber, text);
                    return false;
                };
                let heading_rad = if n == 5 {
                    match parse_f64(f[4]) {
                        Some(h) => Some(h),
                        None => {
                            self.core.skip(SkipReason::BadNumber, f[4]);
                            return false;
                        }
                    }
                } else {
                    None
                };
                if !x_m.is_finite()
                    || !y_m.is_finite()
                    || heading_rad.is_some_and(|h| !h.is_finite())
                {
                    self.core.skip(SkipReason::NonFinite, text);
                    return false;
                }
                let fix = if kind == "W" {
                    if let Some((pt, px, py)) = self.last_waypoint {
                        if pt == t_s {
                            let reason = if px == x_m && py == y_m {
                                SkipReason::DuplicateWaypoint
                            } else {
                                SkipReason::ConflictingWaypoint
                            };
                            self.core.skip(reason, text);
                            return false;
                        }
                    }
                    self.last_waypoint = Some((t_s, x_m, y_m));
                    PositionFix::waypoint(t_s, x_m, y_m)
                } else {
                    PositionFix::truth(t_s, x_m, y_m, heading_rad)
                };
                self.core.emit(Record::Position(fix));
            }
        }
        true
    }
}

impl<R: BufRead> Iterator for CsvReader<R> {
    type Item = Result<Record, Error>;

    fn next(&mut self) -> Option<Self::Item> {
        next_record(self)
    }
}

/// Writes a magloc CSV log: the version line, `# key=value` metadata, the column
/// header, then one line per [`Record`].
///
/// Numbers are written in Rust's shortest round-trip form, so reading the file back
/// gives bit-identical values. What the format cannot hold:
/// - [`Record::MagUncalibrated`] is written as `M` with its raw values (the `M` of the
///   format is uncalibrated); the phone's bias estimate is dropped;
/// - a position's `floor` is not stored (put a one-floor log's floor in the `floor`
///   metadata key);
/// - a non-finite time, or a non-finite position or heading, is refused with
///   [`Error::Unwritable`] since no reader could use it. Non-finite sensor values are
///   written (`NaN`, `inf`) for fault-injection logs; readers skip them unless
///   [`ReadOptions::allow_non_finite`] is set.
#[derive(Debug)]
pub struct CsvWriter<W: Write> {
    w: BufWriter<W>,
}

impl<W: Write> CsvWriter<W> {
    /// Starts a log with the given metadata pairs (keys without `=`, `#` or line
    /// breaks; values without line breaks).
    pub fn new(inner: W, meta: &[(&str, &str)]) -> Result<Self, Error> {
        let mut w = BufWriter::new(inner);
        let io = |e: std::io::Error| Error::Unwritable {
            reason: e.to_string(),
        };
        writeln!(w, "{CSV_MAGIC}").map_err(io)?;
        for (k, v) in meta {
            let bad_key = k.is_empty() || k.contains(['=', '\n', '\r']) || k.trim() != *k;
            if bad_key || v.contains(['\n', '\r']) {
                return Err(Error::Unwritable {
                    reason: format!("metadata pair {k:?}={v:?} cannot be written"),
                });
            }
            writeln!(w, "# {k}={v}").map_err(io)?;
        }
        writeln!(w, "{CSV_COLUMNS}").map_err(io)?;
        Ok(CsvWriter { w })
    }

    /// Writes one record.
    pub fn write_record(&mut self, r: &Record) -> Result<(), Error> {
        let t = r.t_s();
        if !t.is_finite() {
            return Err(Error::Unwritable {
                reason: format!("non-finite time {t}"),
            });
        }
        let res = match r {
            Record::Accel(s) => writeln!(self.w, "A,{},{},{},{}", t, s.xyz[0], s.xyz[1], s.xyz[2]),
            Record::Gyro(s) => writeln!(self.w, "G,{},{},{},{}", t, s.xyz[0], s.xyz[1], s.xyz[2]),
            Record::Mag(s) => writeln!(
                self.w,
                "M,{},{},{},{}",
                t, s.field_ut[0], s.field_ut[1], s.field_ut[2]
            ),
            Record::MagUncalibrated(s) => writeln!(
                self.w,
                "M,{},{},{},{}",
                t, s.raw_ut[0], s.raw_ut[1], s.raw_ut[2]
            ),
            Record::Position(p) => {
                if !p.x_m.is_finite()
                    || !p.y_m.is_finite()
                    || p.heading_rad.is_some_and(|h| !h.is_finite())
                {
                    return Err(Error::Unwritable {
                        reason: format!("non-finite position at t = {t}"),
                    });
                }
                match (p.kind, p.heading_rad) {
                    (PositionKind::Waypoint, _) => writeln!(self.w, "W,{},{},{}", t, p.x_m, p.y_m),
                    (PositionKind::Truth, None) => writeln!(self.w, "T,{},{},{}", t, p.x_m, p.y_m),
                    (PositionKind::Truth, Some(h)) => {
                        writeln!(self.w, "T,{},{},{},{}", t, p.x_m, p.y_m, h)
                    }
                }
            }
        };
        res.map_err(|e| Error::Unwritable {
            reason: e.to_string(),
        })
    }

    /// Flushes and returns the inner writer.
    pub fn finish(self) -> Result<W, Error> {
        self.w.into_inner().map_err(|e| Error::Unwritable {
            reason: e.error().to_string(),
        })
    }
}

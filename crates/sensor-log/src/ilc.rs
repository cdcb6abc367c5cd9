//! Indoor Location Competition 2.0 path files (`--format ilc`).
//!
//! Tab-separated text. `#` lines are metadata (`#\tstartTime:1574559495255`,
//! `#\tSiteID:...\tSiteName:...\tFloorId:...\tFloorName:F1`, `#\tBrand:...\tModel:...`,
//! sensor descriptions, `#\tendTime:...`). Data lines are
//! `unix_ms\tTYPE_...\tvalues...`:
//!
//! | type | values | becomes |
//! |---|---|---|
//! | `TYPE_ACCELEROMETER` | x y z \[accuracy\], m/s² | [`Record::Accel`] |
//! | `TYPE_GYROSCOPE` | x y z \[accuracy\], rad/s | [`Record::Gyro`] |
//! | `TYPE_MAGNETIC_FIELD` | x y z \[accuracy\], µT, calibrated by Android | [`Record::Mag`] |
//! | `TYPE_MAGNETIC_FIELD_UNCALIBRATED` | raw x y z, bias x y z \[accuracy\], µT | [`Record::MagUncalibrated`] (only with [`MagChoice::Uncalibrated`] or [`MagChoice::Both`]) |
//! | `TYPE_WAYPOINT` | x y, metres on the floor plan | [`Record::Position`] (waypoint) |
//!
//! Every other type (WiFi, beacons, rotation vector, uncalibrated accelerometer and
//! gyroscope, ...) is counted in [`ReadReport::ignored_types`](crate::ReadReport) and
//! skipped.
//!
//! **Time:** `t_s = (unix_ms - startTime) / 1000`, with `startTime` from the header;
//! a file without `startTime` uses its first data line's timestamp instead. Times
//! before `startTime` are negative. The millisecond integers are subtracted exactly
//! before the conversion to `f64`.
//!
//! **Defects of the published data, and what the reader does:**
//! - a line that lost its newline and runs into the next (`...\t3` + `1574559495421\tTYPE_...`
//!   gives a field `31574559495421` followed by a `TYPE_` field): split where a
//!   `TYPE_` field follows a field ending in a timestamp of the width of the line's first
//!   timestamp, both records recovered (counted in `split_lines`, `split_records`); a
//!   recovered timestamp more than an hour from the line's first one is refused;
//! - interleaved timestamps: waypoints are written seconds after their time, among later
//!   sensor lines. Records are delivered in file order; each kind's time going
//!   backwards is counted in `time_backwards`; [`Log`](crate::Log) sorts per kind;
//! - a second waypoint at the same millisecond: dropped, as `DuplicateWaypoint` when
//!   at the same position, `ConflictingWaypoint` otherwise (the first is kept).

use std::io::BufRead;

use ins_pdr::{MagSample, Vec3Sample};

use crate::core::{next_record, parse_f64, read_header, Core, LineFormat};
use crate::report::SkipReason;
use crate::{
    Error, Format, LogMeta, MagChoice, MagUncalibratedSample, PositionFix, ReadOptions, ReadReport,
    Record,
};

/// Most tab-separated fields looked at in one line (a run-together line of two WiFi
/// records has 14, of two beacon records 20); the rest of a longer line is skipped.
const MAX_FIELDS: usize = 32;
/// A timestamp recovered from a run-together line must be this close to the line's
/// first timestamp, ms.
const MAX_SPLIT_JUMP_MS: i64 = 3_600_000;

/// Streaming reader of an ILC path file; yields [`Record`]s in file order.
#[derive(Debug)]
pub struct IlcReader<R> {
    core: Core<R>,
    meta: LogMeta,
    t0_ms: Option<i64>,
    /// Header found `startTime` (so `t0_ms` is not from the first record).
    line_pending: bool,
    last_waypoint: Option<(i64, f64, f64)>,
}

impl<R: BufRead> IlcReader<R> {
    /// Reads the metadata lines at the top; fails on an empty file or one with no data
    /// line.
    pub fn new(inner: R, opts: ReadOptions) -> Result<Self, Error> {
        let mut r = IlcReader {
            core: Core::new(inner, Format::Ilc, opts),
            meta: LogMeta::new(Format::Ilc),
            t0_ms: None,
            line_pending: false,
            last_waypoint: None,
        };
        read_header(&mut r)?;
        r.set_time_base();
        Ok(r)
    }

    /// Header information (complete once the header is read; `endTime` at the end of
    /// the file is added when reached).
    pub fn meta(&self) -> &LogMeta {
        &self.meta
    }

    /// What was read and skipped so far.
    pub fn report(&self) -> &ReadReport {
        &self.core.report
    }

    /// The report, consuming the reader.
    pub fn into_parts(self) -> (LogMeta, ReadReport) {
        (self.meta, self.core.report)
    }

    fn set_time_base(&mut self) {
        self.meta.t0_unix_ms = self.t0_ms;
        self.meta.time_base = match self.t0_ms {
            Some(t0) => format!("ILC unix ms minus startTime {t0}, in seconds"),
            None => "ILC unix ms minus the first data line's timestamp, in seconds".into(),
        };
    }

    /// Turns one record's fields into a [`Record`]; returns whether one was emitted.
    fn record(&mut self, ts: &str, ty: &str, vals: &[&str], nvals: usize) -> bool {
        let choice = self.core.opts.ilc_mag;
        let (needed, optional_accuracy) = match ty {
            "TYPE_ACCELEROMETER" | "TYPE_GYROSCOPE" => (3, true),
            "TYPE_MAGNETIC_FIELD" if choice != MagChoice::Uncalibrated => (3, true),
            "TYPE_MAGNETIC_FIELD_UNCALIBRATED" if choice != MagChoice::Calibrated => (6, true),
            "TYPE_WAYPOINT" => (2, false),
            _ => {
                self.core.report.ignore_type(ty);
                // An ignored type is not a failure of the format.
                return true;
            }
        };
        if nvals != needed && !(optional_accuracy && nvals == needed + 1) {
            let detail = format!("{ty} with {nvals} values");
            self.core.skip(SkipReason::FieldCount, &detail);
            return false;
        }
        let Some(ms) = parse_ms(ts) else {
            self.core.skip(SkipReason::BadNumber, ts);
            return false;
        };
        let t0 = *self.t0_ms.get_or_insert(ms);
        if self.meta.t0_unix_ms.is_none() {
            self.meta.t0_unix_ms = Some(t0);
        }
        let t_s = (ms - t0) as f64 / 1000.0;
        let mut v = [0.0f64; 6];
        for (i, s) in vals[..needed].iter().enumerate() {
            match parse_f64(s) {
                Some(x) => v[i] = x,
                None => {
                    self.core.skip(SkipReason::BadNumber, s);
                    return false;
                }
            }
        }
        if ty == "TYPE_WAYPOINT" {
            if !v[0].is_finite() || !v[1].is_finite() {
                self.core.skip(SkipReason::NonFinite, ts);
                return false;
            }
            if let Some((pms, px, py)) = self.last_waypoint {
                if pms == ms {
                    let reason = if px == v[0] && py == v[1] {
                        SkipReason::DuplicateWaypoint
                    } else {
                        SkipReason::ConflictingWaypoint
                    };
                    let detail = format!("{ms} {} {}", v[0], v[1]);
                    self.core.skip(reason, &detail);
                    return false;
                }
            }
            self.last_waypoint = Some((ms, v[0], v[1]));
            self.core
                .emit(Record::Position(PositionFix::waypoint(t_s, v[0], v[1])));
            return true;
        }
        if !self.core.finite_ok(&v[..needed]) {
            return false;
        }
        let xyz = [v[0], v[1], v[2]];
        let rec = match ty {
            "TYPE_ACCELEROMETER" => Record::Accel(Vec3Sample { t_s, xyz }),
            "TYPE_GYROSCOPE" => Record::Gyro(Vec3Sample { t_s, xyz }),
            "TYPE_MAGNETIC_FIELD" => Record::Mag(MagSample { t_s, field_ut: xyz }),
            _ => Record::MagUncalibrated(MagUncalibratedSample {
                t_s,
                raw_ut: xyz,
                bias_ut: [v[3], v[4], v[5]],
            }),
        };
        self.core.emit(rec);
        true
    }
}

impl<R: BufRead> LineFormat<R> for IlcReader<R> {
    const HEADER_PREFIX: char = '#';

    fn core(&mut self) -> &mut Core<R> {
        &mut self.core
    }

    fn line_pending(&mut self) -> &mut bool {
        &mut self.line_pending
    }

    fn header_line(&mut self, text: &str) {
        for token in text[1..].split('\t') {
            let token = token.trim();
            if token.is_empty() {
                continue;
            }
            let (key, value) = match token.split_once(':') {
                Some((k, v)) => (k.trim(), v.trim()),
                None => (token, ""),
            };
            match key {
                "startTime" => {
                    if self.meta.start_time.is_none() {
                        self.meta.start_time = Some(value.to_owned());
                    }
                    if self.t0_ms.is_none() && self.core.report.records.total() == 0 {
                        // Same syntax as data timestamps, so `ms - t0` cannot overflow.
                        if let Some(t0) = parse_ms(value) {
                            self.t0_ms = Some(t0);
                        }
                    }
                }
                "Brand" => self.meta.brand = Some(value.to_owned()),
                "Model" => self.meta.model = Some(value.to_owned()),
                "SiteName" => self.meta.site = Some(value.to_owned()),
                "SiteID" if self.meta.site.is_none() => self.meta.site = Some(value.to_owned()),
                "FloorName" => self.meta.floor = Some(value.to_owned()),
                _ => {}
            }
            self.meta.push_extra(key, value);
        }
    }

    /// Parses the data line in the buffer; returns whether it produced a record.
    fn data_line(&mut self, text: &str) -> bool {
        let mut fields = [""; MAX_FIELDS];
        let n = crate::core::split_into(text, '\t', &mut fields);
        let stored = n.min(MAX_FIELDS);
        let fields = &fields[..stored];
        // Width of a timestamp, for cutting one off a run-together field.
        let width = if all_digits(fields[0]) {
            fields[0].len()
        } else {
            0
        };
        // Indices of the fields that start a record: field 1, and any later
        // `TYPE_[A-Z0-9_]+` field right after a field ending in a timestamp (so that,
        // say, a WiFi SSID "TYPE_X" is a value, not a record).
        let mut types = [0usize; MAX_FIELDS];
        let mut nt = 0;
        for (i, f) in fields.iter().enumerate().skip(1) {
            let starts_record = if i == 1 {
                f.starts_with("TYPE_")
            } else {
                is_type_token(f) && ends_in_digits(fields[i - 1], width)
            };
            if starts_record {
                types[nt] = i;
                nt += 1;
            }
        }
        let types = &types[..nt];
        if types.first() != Some(&1) {
            self.core.skip(SkipReason::MissingType, text);
            return false;
        }
        if n > MAX_FIELDS {
            self.core.skip(SkipReason::FieldCount, text);
        }
        let first_ms = parse_ms(fields[0]);
        if nt > 1 {
            self.core.report.split_lines += 1;
        }
        let mut produced = false;
        let mut ts: Option<&str> = Some(fields[0]);
        for (k, &p) in types.iter().enumerate() {
            // The values run up to the field holding the next record's timestamp.
            let (vals_end, glued, next_ts): (usize, Option<&str>, Option<&str>) =
                match types.get(k + 1) {
                    None => (fields.len(), None, None),
                    Some(&q) if q - 1 > p => {
                        let f = fields[q - 1];
                        // Record starts are only detected after such a field; the
                        // cut falls before ASCII digits, so on a char boundary.
                        if ends_in_digits(f, width) {
                            let cut = f.len() - width;
                            let glued = if cut > 0 { Some(&f[..cut]) } else { None };
                            (q - 1, glued, Some(&f[cut..]))
                        } else {
                            (q - 1, None, None)
                        }
                    }
                    Some(_) => (p + 1, None, None),
                };
            let mut vals = [""; 8];
            let mut nv = 0;
            for f in fields[p + 1..vals_end].iter().copied().chain(glued) {
                if nv < vals.len() {
                    vals[nv] = f;
                }
                nv += 1;
            }
            let ok = match ts {
                Some(ts_str) => {
                    let plausible = k == 0
                        || match (parse_ms(ts_str), first_ms) {
                            (Some(t), Some(t0)) => (t - t0).abs() <= MAX_SPLIT_JUMP_MS,
                            _ => false,
                        };
                    if plausible {
                        self.record(ts_str, fields[p], &vals[..nv.min(vals.len())], nv)
                    } else {
                        self.core.skip(SkipReason::ImplausibleTimestamp, ts_str);
                        false
                    }
                }
                None => {
                    self.core.skip(SkipReason::ImplausibleTimestamp, fields[p]);
                    false
                }
            };
            if ok && k > 0 {
                self.core.report.split_records += 1;
            }
            if ok && k == 0 && nt > 1 {
                self.core.report.split_records += 1;
            }
            produced |= ok;
            ts = next_ts;
        }
        produced
    }
}

impl<R: BufRead> Iterator for IlcReader<R> {
    type Item = Result<Record, Error>;

    fn next(&mut self) -> Option<Self::Item> {
        next_record(self)
    }
}

/// `TYPE_` followed by at least one of `A-Z`, `0-9`, `_`.
fn is_type_token(s: &str) -> bool {
    s.len() > 5
        && s.starts_with("TYPE_")
        && s.bytes()
            .all(|b| b.is_ascii_uppercase() || b.is_ascii_digit() || b == b'_')
}

/// The last `width` bytes of `s` are ASCII digits (`width > 0`).
fn ends_in_digits(s: &str, width: usize) -> bool {
    width > 0
        && s.len() >= width
        && s.as_bytes()[s.len() - width..]
            .iter()
            .all(u8::is_ascii_digit)
}

fn all_digits(s: &str) -> bool {
    !s.is_empty() && s.bytes().all(|b| b.is_ascii_digit())
}

/// A unix-ms timestamp: digits only, fits `i64`.
fn parse_ms(s: &str) -> Option<i64> {
    if all_digits(s) && s.len() <= 16 {
        s.parse().ok()
    } else {
        None
    }
}

//! GetSensorData logfiles of the IPIN competitions (`--format gsd`).
//!
//! Semicolon-separated text; `%` lines are comments (the header names the phone:
//! `% Manufacturer: \tsamsung`, `% Model: \tSM-A520F`, `% Date of creation: ...`).
//!
//! | line | fields | becomes |
//! |---|---|---|
//! | `ACCE` | AppTimestamp; SensorTimestamp; x; y; z; accuracy (m/s²) | [`Record::Accel`] |
//! | `GYRO` | same, rad/s | [`Record::Gyro`] |
//! | `MAGN` | same, µT | [`Record::Mag`] |
//! | `POSI` | Timestamp; Counter; Latitude; Longitude; floorID; buildingID | [`Record::Position`] (waypoint, with floor) |
//!
//! Other lines (`AHRS`, `PRES`, `WIFI`, `BLE4`, `GNSS`, `LIGH`, `SOUN`, ...) are counted
//! in `ignored_types`. The header documents `MAGN` with a doubled `;;`
//! (`Mag_X(uT);;Mag_Y(uT)`); the data lines of the published logs have single
//! separators (7 fields). Both layouts are accepted.
//!
//! **Time:** sensor records use SensorTimestamp, seconds on the sensor clock as
//! written (the clock `delta_t` of consecutive samples is accurate there; all three
//! sensors share it). `POSI` has only the app clock. Model: a sensor sample captured at
//! sensor time `s` reaches the app at app time `A = s - c + latency`, `latency ≥ 0`, so
//! the clock offset `c` is the upper envelope of `s - A`. Each `POSI` is mapped as
//! `t_s = A_posi + c`, with `c` the 90th percentile of `s - A` over the 128 ACCE/GYRO/MAGN
//! records before and the 128 after the `POSI` line (a local, robust estimate: a few
//! outlying timestamps do not move it, and slow drift of the clocks is followed). The
//! `POSI` record is therefore delivered up to 128 sensor records after its line. The
//! range of offsets used is in [`ReadReport::posi_clock_offset_s`](crate::ReadReport).
//! A log with no sensor record at all keeps the app time (and is an error anyway).
//!
//! **Positions:** latitude/longitude go to East-North metres through
//! [`ReadOptions::geo_reference`]; when it is `None` the file's first `POSI` is the
//! origin, and is put in [`LogMeta::geo_reference`] so the caller can reuse it for the
//! other logs of the same evaluation.

use std::collections::VecDeque;
use std::io::BufRead;

use ins_pdr::{MagSample, Vec3Sample};

use crate::core::{next_record, parse3, parse_f64, read_header, split_into, Core, LineFormat};
use crate::report::SkipReason;
use crate::{Error, Format, GeoReference, LogMeta, PositionFix, ReadOptions, ReadReport, Record};

/// Sensor records on each side of a `POSI` used for its clock offset.
const OFFSET_HALF_WINDOW: usize = 128;
/// Percentile of `sensor_t - app_t` taken as the clock offset.
const OFFSET_PERCENTILE: f64 = 0.9;
/// At most this many `POSI` records wait for their clock offset; beyond, the oldest is
/// resolved early (bounds memory on files made of `POSI` lines).
const MAX_PENDING_POSI: usize = 1024;

#[derive(Debug)]
struct PendingPosi {
    /// `offsets_seen` when the line was read.
    seen_at: u64,
    /// Line number of the `POSI`.
    line: u64,
    fix: PositionFix,
}

/// Streaming reader of a GetSensorData logfile; yields [`Record`]s in file order, a
/// `POSI` delayed by up to 128 sensor records (see the module docs).
#[derive(Debug)]
pub struct GsdReader<R> {
    core: Core<R>,
    meta: LogMeta,
    geo: Option<GeoReference>,
    /// Ring of the last `2 * OFFSET_HALF_WINDOW` values of `sensor_t - app_t`.
    offsets: Box<[f64; 2 * OFFSET_HALF_WINDOW]>,
    offsets_seen: u64,
    pending: VecDeque<PendingPosi>,
    line_pending: bool,
    last_posi: Option<(f64, f64, f64)>,
}

impl<R: BufRead> GsdReader<R> {
    /// Reads the `%` header; fails on an empty file or one with no data line.
    pub fn new(inner: R, opts: ReadOptions) -> Result<Self, Error> {
        let geo = opts.geo_reference;
        let mut r = GsdReader {
            core: Core::new(inner, Format::Gsd, opts),
            meta: LogMeta::new(Format::Gsd),
            geo,
            offsets: Box::new([0.0; 2 * OFFSET_HALF_WINDOW]),
            offsets_seen: 0,
            pending: VecDeque::new(),
            line_pending: false,
            last_posi: None,
        };
        r.meta.geo_reference = geo;
        r.meta.time_base =
            "GSD SensorTimestamp, s; POSI app time + local sensor-app clock offset".into();
        read_header(&mut r)?;
        Ok(r)
    }

    /// Header information; `geo_reference` is set once the first `POSI` is read.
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

    fn sensor(&mut self, tag: &str, f: &[&str; 16], n: usize) -> bool {
        // `tag;app;sensor;x;y;z[;accuracy]`, MAGN maybe with the header's `;;`.
        let vals: [&str; 3] = if tag == "MAGN" && n == 8 && f[4].is_empty() {
            [f[3], f[5], f[6]]
        } else if n == 6 || n == 7 {
            [f[3], f[4], f[5]]
        } else {
            let detail = format!("{tag} with {n} fields");
            self.core.skip(SkipReason::FieldCount, &detail);
            return false;
        };
        let (Some(app_t), Some(sensor_t)) = (parse_f64(f[1]), parse_f64(f[2])) else {
            self.core.skip(SkipReason::BadNumber, f[2]);
            return false;
        };
        if !app_t.is_finite() || !sensor_t.is_finite() {
            self.core.skip(SkipReason::NonFinite, f[2]);
            return false;
        }
        let Some(xyz) = parse3(&vals) else {
            let detail = vals.join(";");
            self.core.skip(SkipReason::BadNumber, &detail);
            return false;
        };
        if !self.core.finite_ok(&xyz) {
            return false;
        }
        let t_s = sensor_t;
        let rec = match tag {
            "ACCE" => Record::Accel(Vec3Sample { t_s, xyz }),
            "GYRO" => Record::Gyro(Vec3Sample { t_s, xyz }),
            _ => Record::Mag(MagSample { t_s, field_ut: xyz }),
        };
        self.core.emit(rec);
        let i = (self.offsets_seen % self.offsets.len() as u64) as usize;
        self.offsets[i] = sensor_t - app_t;
        self.offsets_seen += 1;
        while self
            .pending
            .front()
            .is_some_and(|p| self.offsets_seen >= p.seen_at + OFFSET_HALF_WINDOW as u64)
        {
            self.resolve_front();
        }
        true
    }

    fn posi(&mut self, f: &[&str; 16], n: usize) -> bool {
        // `POSI;t;counter;lat;lon;floor;building`, a trailing `;` tolerated.
        if !(n == 7 || (n == 8 && f[7].trim().is_empty())) {
            let detail = format!("POSI with {n} fields");
            self.core.skip(SkipReason::FieldCount, &detail);
            return false;
        }
        let (Some(app_t), Some(lat), Some(lon)) =
            (parse_f64(f[1]), parse_f64(f[3]), parse_f64(f[4]))
        else {
            let detail = format!("{};{};{}", f[1], f[3], f[4]);
            self.core.skip(SkipReason::BadNumber, &detail);
            return false;
        };
        if !app_t.is_finite() {
            self.core.skip(SkipReason::NonFinite, f[1]);
            return false;
        }
        if !crate::geo::valid_lat_lon(lat, lon) {
            let detail = format!("{lat};{lon}");
            self.core.skip(SkipReason::BadCoordinates, &detail);
            return false;
        }
        let floor = match parse_floor(f[5]) {
            Some(fl) => fl,
            None => {
                self.core.skip(SkipReason::BadNumber, f[5]);
                return false;
            }
        };
        if let Some((pt, plat, plon)) = self.last_posi {
            if pt == app_t {
                let reason = if plat == lat && plon == lon {
                    SkipReason::DuplicateWaypoint
                } else {
                    SkipReason::ConflictingWaypoint
                };
                self.core.skip(reason, f[1]);
                return false;
            }
        }
        self.last_posi = Some((app_t, lat, lon));
        let geo = *self.geo.get_or_insert(GeoReference {
            lat0_deg: lat,
            lon0_deg: lon,
        });
        self.meta.geo_reference = Some(geo);
        let [x_m, y_m] = geo.to_local(lat, lon);
        let mut fix = PositionFix::waypoint(app_t, x_m, y_m);
        fix.floor = Some(floor);
        if self.pending.len() >= MAX_PENDING_POSI {
            self.resolve_front();
        }
        let line = self.core.lines.line_no();
        self.pending.push_back(PendingPosi {
            seen_at: self.offsets_seen,
            line,
            fix,
        });
        true
    }

    /// Clock offset from the offsets in the ring (90th percentile), if any.
    fn offset_estimate(&self) -> Option<f64> {
        let n = (self.offsets_seen as usize).min(self.offsets.len());
        if n == 0 {
            return None;
        }
        let mut w = *self.offsets;
        let w = &mut w[..n];
        let k = (((n - 1) as f64) * OFFSET_PERCENTILE).round() as usize;
        let (_, v, _) = w.select_nth_unstable_by(k, f64::total_cmp);
        Some(*v)
    }

    fn resolve_front(&mut self) {
        let Some(p) = self.pending.pop_front() else {
            return;
        };
        let mut fix = p.fix;
        if let Some(c) = self.offset_estimate() {
            fix.t_s += c;
            if !fix.t_s.is_finite() {
                let detail = format!("POSI time {} s + clock offset {c} s", p.fix.t_s);
                self.core
                    .report
                    .skip(p.line, SkipReason::NonFinite, &detail);
                return;
            }
            let r = self.core.report.posi_clock_offset_s.get_or_insert([c, c]);
            r[0] = r[0].min(c);
            r[1] = r[1].max(c);
        }
        self.core.emit(Record::Position(fix));
    }
}

/// A floor number written as an integer (or an integral float such as `0.0`).
fn parse_floor(s: &str) -> Option<i32> {
    let s = s.trim();
    if let Ok(i) = s.parse::<i32>() {
        return Some(i);
    }
    let x = s.parse::<f64>().ok()?;
    (x.fract() == 0.0 && x.abs() < 1e6).then_some(x as i32)
}

impl<R: BufRead> LineFormat<R> for GsdReader<R> {
    const HEADER_PREFIX: char = '%';

    fn core(&mut self) -> &mut Core<R> {
        &mut self.core
    }

    fn line_pending(&mut self) -> &mut bool {
        &mut self.line_pending
    }

    fn header_line(&mut self, text: &str) {
        let body = text[1..].trim();
        let Some((key, value)) = body.split_once(':') else {
            return;
        };
        let key = key.trim();
        if key.is_empty() || key.len() > 40 || key.contains('\'') {
            return;
        }
        let value = value.trim();
        match key {
            "Manufacturer" => self.meta.brand = Some(value.to_owned()),
            "Model" => self.meta.model = Some(value.to_owned()),
            "Date of creation" => self.meta.start_time = Some(value.to_owned()),
            _ => {}
        }
        self.meta.push_extra(key, value);
    }

    fn data_line(&mut self, text: &str) -> bool {
        let mut f = [""; 16];
        let n = split_into(text, ';', &mut f);
        let tag = f[0];
        match tag {
            "ACCE" | "GYRO" | "MAGN" => self.sensor(tag, &f, n),
            "POSI" => self.posi(&f, n),
            _ => {
                if !tag.is_empty()
                    && tag.len() <= 8
                    && tag.bytes().all(|b| b.is_ascii_alphanumeric())
                    && n > 1
                {
                    self.core.report.ignore_type(tag);
                    true
                } else {
                    self.core.skip(SkipReason::MissingType, text);
                    false
                }
            }
        }
    }

    /// `%` lines after the header are comments, not read (unlike ILC and CSV metadata).
    fn handle_line(&mut self, text: &str) -> Option<bool> {
        if text.trim().is_empty() || text.starts_with(Self::HEADER_PREFIX) {
            None
        } else {
            Some(self.data_line(text))
        }
    }

    fn at_eof(&mut self) {
        while !self.pending.is_empty() {
            self.resolve_front();
        }
    }
}

impl<R: BufRead> Iterator for GsdReader<R> {
    type Item = Result<Record, Error>;

    fn next(&mut self) -> Option<Self::Item> {
        next_record(self)
    }
}

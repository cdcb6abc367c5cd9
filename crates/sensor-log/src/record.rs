//! The streaming record type, log metadata, formats and reading options.

use std::fmt;
use std::path::PathBuf;
use std::str::FromStr;

use ins_pdr::{MagSample, Vec3Sample};
use serde::{Deserialize, Serialize};

use crate::GeoReference;

/// One record of a sensor log, in the order the file gives it.
///
/// Times are seconds on the log's one clock (see [`LogMeta::time_base`]); vectors are in
/// the phone's body frame (Android axes), positions in the local map frame (x east or
/// plan x, y north or plan y, metres).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum Record {
    /// Accelerometer: specific force, m/s².
    Accel(Vec3Sample),
    /// Gyroscope: angular rate, rad/s.
    Gyro(Vec3Sample),
    /// Magnetometer as the log delivers it, µT; whether the phone calibrated it is
    /// told by [`LogMeta::mag_calibration`].
    Mag(MagSample),
    /// Android's uncalibrated magnetometer: raw reading and the phone's hard-iron
    /// estimate (ILC `TYPE_MAGNETIC_FIELD_UNCALIBRATED`, only when asked for).
    MagUncalibrated(MagUncalibratedSample),
    /// A ground-truth position: a surveyor's waypoint / landmark or a dense truth point.
    Position(PositionFix),
}

impl Record {
    /// Time of the record, seconds.
    pub fn t_s(&self) -> f64 {
        match self {
            Record::Accel(s) | Record::Gyro(s) => s.t_s,
            Record::Mag(s) => s.t_s,
            Record::MagUncalibrated(s) => s.t_s,
            Record::Position(p) => p.t_s,
        }
    }

    /// Which stream the record belongs to.
    pub fn kind(&self) -> RecordKind {
        match self {
            Record::Accel(_) => RecordKind::Accel,
            Record::Gyro(_) => RecordKind::Gyro,
            Record::Mag(_) => RecordKind::Mag,
            Record::MagUncalibrated(_) => RecordKind::MagUncalibrated,
            Record::Position(p) => match p.kind {
                PositionKind::Waypoint => RecordKind::Waypoint,
                PositionKind::Truth => RecordKind::Truth,
            },
        }
    }

    /// True for accelerometer, gyroscope and magnetometer records.
    pub fn is_sensor(&self) -> bool {
        !matches!(self, Record::Position(_))
    }
}

/// The streams of a log (one per [`Record`] variant, positions split by kind).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RecordKind {
    /// Accelerometer.
    Accel,
    /// Gyroscope.
    Gyro,
    /// Magnetometer.
    Mag,
    /// Uncalibrated magnetometer with bias.
    MagUncalibrated,
    /// Sparse ground truth (waypoints, landmarks).
    Waypoint,
    /// Dense ground truth.
    Truth,
}

impl RecordKind {
    /// All kinds, in a fixed order (index = `kind as usize`).
    pub const ALL: [RecordKind; 6] = [
        RecordKind::Accel,
        RecordKind::Gyro,
        RecordKind::Mag,
        RecordKind::MagUncalibrated,
        RecordKind::Waypoint,
        RecordKind::Truth,
    ];

    /// Short lower-case name.
    pub fn name(self) -> &'static str {
        match self {
            RecordKind::Accel => "accel",
            RecordKind::Gyro => "gyro",
            RecordKind::Mag => "mag",
            RecordKind::MagUncalibrated => "mag_uncalibrated",
            RecordKind::Waypoint => "waypoint",
            RecordKind::Truth => "truth",
        }
    }
}

/// Android's uncalibrated magnetometer sample: `raw_ut - bias_ut` is what the phone's
/// calibrated magnetometer reports.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct MagUncalibratedSample {
    /// Time, seconds.
    pub t_s: f64,
    /// Raw field including the hard-iron offset, µT, body frame.
    pub raw_ut: [f64; 3],
    /// The phone's estimate of the hard-iron offset, µT.
    pub bias_ut: [f64; 3],
}

/// Sparse or dense ground truth.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PositionKind {
    /// A mark the walker passed at `t_s` (ILC `TYPE_WAYPOINT`, GSD `POSI`, CSV `W`).
    Waypoint,
    /// Dense reference position (CSV `T`, synthetic logs).
    Truth,
}

/// A ground-truth position in the map frame.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PositionFix {
    /// Time, seconds, on the log's clock.
    pub t_s: f64,
    /// East / plan x, metres.
    pub x_m: f64,
    /// North / plan y, metres.
    pub y_m: f64,
    /// Floor number where the log gives one (GSD `floorID`).
    pub floor: Option<i32>,
    /// Waypoint or dense truth.
    pub kind: PositionKind,
    /// Walking direction, rad, counter-clockwise from east (dense truth only).
    pub heading_rad: Option<f64>,
}

impl PositionFix {
    /// A waypoint without floor.
    pub fn waypoint(t_s: f64, x_m: f64, y_m: f64) -> Self {
        PositionFix {
            t_s,
            x_m,
            y_m,
            floor: None,
            kind: PositionKind::Waypoint,
            heading_rad: None,
        }
    }

    /// A dense truth point with optional heading.
    pub fn truth(t_s: f64, x_m: f64, y_m: f64, heading_rad: Option<f64>) -> Self {
        PositionFix {
            t_s,
            x_m,
            y_m,
            floor: None,
            kind: PositionKind::Truth,
            heading_rad,
        }
    }
}

/// Log file formats.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Format {
    /// Indoor Location Competition 2.0 path file (`--format ilc`).
    Ilc,
    /// GetSensorData logfile of the IPIN competitions (`--format gsd`).
    Gsd,
    /// The project's CSV, docs/formats.md (`--format csv`).
    Csv,
}

impl Format {
    /// All formats.
    pub const ALL: [Format; 3] = [Format::Ilc, Format::Gsd, Format::Csv];

    /// The `--format` name.
    pub fn name(self) -> &'static str {
        match self {
            Format::Ilc => "ilc",
            Format::Gsd => "gsd",
            Format::Csv => "csv",
        }
    }

    /// A descriptive name for messages.
    pub fn long_name(self) -> &'static str {
        match self {
            Format::Ilc => "an ILC path file",
            Format::Gsd => "a GetSensorData logfile",
            Format::Csv => "a magloc CSV log",
        }
    }

    /// File name extension of logs in this format (without the dot).
    pub fn extension(self) -> &'static str {
        match self {
            Format::Ilc | Format::Gsd => "txt",
            Format::Csv => "csv",
        }
    }

    /// Guesses the format from the first bytes of a file (a few KiB are plenty).
    /// Returns `None` when nothing looks familiar. Only for messages and defaults: the
    /// readers never switch format on their own.
    pub fn detect(head: &[u8]) -> Option<Format> {
        let head = head.strip_prefix(b"\xEF\xBB\xBF").unwrap_or(head);
        if head.starts_with(b"# magloc-csv") {
            return Some(Format::Csv);
        }
        if head.starts_with(b"% LogFile created by") {
            return Some(Format::Gsd);
        }
        let text = String::from_utf8_lossy(head);
        for line in text.lines().take(200) {
            let line = line.trim_end_matches('\r');
            if line.starts_with("#\tstartTime") || is_ilc_data_line(line) {
                return Some(Format::Ilc);
            }
            if is_gsd_data_line(line) {
                return Some(Format::Gsd);
            }
            if line.starts_with("kind,t_s") || is_csv_data_line(line) {
                return Some(Format::Csv);
            }
        }
        None
    }
}

fn is_ilc_data_line(line: &str) -> bool {
    let mut f = line.split('\t');
    let ts = f.next().unwrap_or("");
    let ty = f.next().unwrap_or("");
    !ts.is_empty() && ts.bytes().all(|b| b.is_ascii_digit()) && ty.starts_with("TYPE_")
}

fn is_gsd_data_line(line: &str) -> bool {
    const TAGS: [&str; 8] = [
        "ACCE;", "GYRO;", "MAGN;", "POSI;", "AHRS;", "PRES;", "WIFI;", "GNSS;",
    ];
    TAGS.iter().any(|t| line.starts_with(t))
}

fn is_csv_data_line(line: &str) -> bool {
    let mut f = line.split(',');
    let k = f.next().unwrap_or("");
    matches!(k, "A" | "G" | "M" | "W" | "T")
        && f.next().is_some_and(|t| t.trim().parse::<f64>().is_ok())
}

impl fmt::Display for Format {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Format {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s.to_ascii_lowercase().as_str() {
            "ilc" => Ok(Format::Ilc),
            "gsd" | "ipin" => Ok(Format::Gsd),
            "csv" => Ok(Format::Csv),
            _ => Err(format!(
                "unknown log format {s:?}; expected ilc, gsd or csv"
            )),
        }
    }
}

/// Whether the magnetometer values of [`Record::Mag`] were calibrated by the phone.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum MagCalibration {
    /// Raw field, hard-iron offset included (magloc CSV `M`, by docs/formats.md).
    Uncalibrated,
    /// Android's calibrated `TYPE_MAGNETIC_FIELD` (ILC; GSD `MAGN`, whose values are
    /// near the local field magnitude).
    PhoneCalibrated,
}

/// What the log's header says about it, plus how its times were made.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LogMeta {
    /// Format the log was read as.
    pub format: Format,
    /// Phone manufacturer (ILC `Brand`, GSD `Manufacturer`).
    pub brand: Option<String>,
    /// Phone model (ILC `Model`, GSD `Model`, CSV `phone`).
    pub model: Option<String>,
    /// Site / building (ILC `SiteName` or `SiteID`, CSV `building`).
    pub site: Option<String>,
    /// Floor name (ILC `FloorName`, CSV `floor`).
    pub floor: Option<String>,
    /// Start of recording as written in the file (ILC `startTime` in unix ms, GSD
    /// `Date of creation`, CSV `start`).
    pub start_time: Option<String>,
    /// Unix time in milliseconds of `t_s = 0` (ILC only).
    pub t0_unix_ms: Option<i64>,
    /// How `t_s` was made from the file's timestamps.
    pub time_base: String,
    /// Meaning of [`Record::Mag`] values.
    pub mag_calibration: MagCalibration,
    /// Reference point of the East-North frame of GSD positions.
    pub geo_reference: Option<GeoReference>,
    /// Every `key`/`value` pair of the header, in file order (capped at 256 pairs of
    /// at most 256 bytes each).
    pub extra: Vec<(String, String)>,
}

impl LogMeta {
    pub(crate) fn new(format: Format) -> Self {
        LogMeta {
            format,
            brand: None,
            model: None,
            site: None,
            floor: None,
            start_time: None,
            t0_unix_ms: None,
            time_base: String::new(),
            mag_calibration: match format {
                Format::Csv => MagCalibration::Uncalibrated,
                Format::Ilc | Format::Gsd => MagCalibration::PhoneCalibrated,
            },
            geo_reference: None,
            extra: Vec::new(),
        }
    }

    /// The value of a header key (first occurrence).
    pub fn get(&self, key: &str) -> Option<&str> {
        self.extra
            .iter()
            .find(|(k, _)| k == key)
            .map(|(_, v)| v.as_str())
    }

    pub(crate) fn push_extra(&mut self, key: &str, value: &str) {
        const MAX_PAIRS: usize = 256;
        const MAX_LEN: usize = 256;
        if self.extra.len() < MAX_PAIRS {
            self.extra.push((
                truncate(key, MAX_LEN).to_owned(),
                truncate(value, MAX_LEN).to_owned(),
            ));
        }
    }
}

/// The longest prefix of `s` of at most `max` bytes that ends on a char boundary.
pub(crate) fn truncate(s: &str, max: usize) -> &str {
    if s.len() <= max {
        return s;
    }
    let mut end = max;
    while !s.is_char_boundary(end) {
        end -= 1;
    }
    &s[..end]
}

/// Which ILC magnetometer stream(s) to emit.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum MagChoice {
    /// `TYPE_MAGNETIC_FIELD` as [`Record::Mag`] (default).
    #[default]
    Calibrated,
    /// `TYPE_MAGNETIC_FIELD_UNCALIBRATED` as [`Record::MagUncalibrated`] only.
    Uncalibrated,
    /// Both.
    Both,
}

/// Options shared by all readers.
#[derive(Debug, Clone, PartialEq)]
pub struct ReadOptions {
    /// Longest accepted line, bytes (default 1 MiB). A longer line is a fatal
    /// [`Error::LineTooLong`](crate::Error::LineTooLong).
    pub max_line_bytes: usize,
    /// How many [`Warning`](crate::Warning)s to keep in the report (default 1000); the
    /// rest are only counted.
    pub max_warnings: usize,
    /// Give up with [`Error::WrongFormat`](crate::Error::WrongFormat) when this many
    /// data lines in a row at the start of the file yield nothing (default 1000).
    pub max_leading_bad_lines: u64,
    /// ILC magnetometer stream(s).
    pub ilc_mag: MagChoice,
    /// Reference point for GSD latitude/longitude; `None`: the file's first `POSI`.
    /// Pass the same reference for every log of one evaluation so they share a frame.
    pub geo_reference: Option<GeoReference>,
    /// Keep records with NaN or infinite sensor values (default false: skip them with
    /// a warning). Times must always be finite.
    pub allow_non_finite: bool,
    /// Label used for the input in errors and reports (set by the `open` functions).
    pub path: PathBuf,
}

impl Default for ReadOptions {
    fn default() -> Self {
        ReadOptions {
            max_line_bytes: 1 << 20,
            max_warnings: 1000,
            max_leading_bad_lines: 1000,
            ilc_mag: MagChoice::Calibrated,
            geo_reference: None,
            allow_non_finite: false,
            path: PathBuf::from("<input>"),
        }
    }
}

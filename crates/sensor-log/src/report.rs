//! What a reader skipped, recovered and noticed.

use std::collections::BTreeMap;
use std::fmt;
use std::fmt::Write as _;
use std::path::PathBuf;

use serde::{Deserialize, Serialize};

use crate::{Format, RecordKind};

/// Why a line (or part of one) was skipped.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SkipReason {
    /// The line is not valid UTF-8.
    InvalidUtf8,
    /// Wrong number of fields for the record type.
    FieldCount,
    /// A field that should be a number is not.
    BadNumber,
    /// A time or (unless allowed) a value is NaN or infinite.
    NonFinite,
    /// No record type where one was expected.
    MissingType,
    /// A record recovered from a run-together line has an implausible timestamp.
    ImplausibleTimestamp,
    /// Same time and same position as the previous waypoint.
    DuplicateWaypoint,
    /// Same time as the previous waypoint but another position (the first is kept).
    ConflictingWaypoint,
    /// Unknown CSV record kind.
    UnknownKind,
    /// A metadata line that is not `key=value` (kept as a key without value).
    BadMetadata,
    /// A GSD position whose latitude/longitude is out of range.
    BadCoordinates,
}

impl SkipReason {
    /// Short description.
    pub fn describe(self) -> &'static str {
        match self {
            SkipReason::InvalidUtf8 => "invalid UTF-8",
            SkipReason::FieldCount => "wrong number of fields",
            SkipReason::BadNumber => "not a number",
            SkipReason::NonFinite => "NaN or infinite value",
            SkipReason::MissingType => "no record type",
            SkipReason::ImplausibleTimestamp => "implausible timestamp in a run-together line",
            SkipReason::DuplicateWaypoint => "duplicate waypoint",
            SkipReason::ConflictingWaypoint => "second waypoint at the same time, other position",
            SkipReason::UnknownKind => "unknown record kind",
            SkipReason::BadMetadata => "metadata line without key=value",
            SkipReason::BadCoordinates => "latitude/longitude out of range",
        }
    }
}

impl fmt::Display for SkipReason {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.describe())
    }
}

/// One skipped line or record.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Warning {
    /// 1-based line number; 0 for what [`Log`](crate::Log) finds after reading (a
    /// second waypoint at the same time that was not adjacent in the file).
    pub line: u64,
    /// Why.
    pub reason: SkipReason,
    /// The offending field or a short excerpt.
    pub detail: String,
}

/// Counts per stream.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct KindCounts(pub [u64; 6]);

impl KindCounts {
    /// Count of one kind.
    pub fn get(&self, k: RecordKind) -> u64 {
        self.0[k as usize]
    }
    pub(crate) fn add(&mut self, k: RecordKind) {
        self.0[k as usize] += 1;
    }
    /// Sum over kinds.
    pub fn total(&self) -> u64 {
        self.0.iter().sum()
    }
    /// Accelerometer + gyroscope + magnetometer records.
    pub fn sensor_total(&self) -> u64 {
        self.0[..4].iter().sum()
    }
}

/// What a reader did with a file: records per stream, lines skipped (with the first
/// [`ReadOptions::max_warnings`](crate::ReadOptions::max_warnings) of them listed by
/// line), lines recovered, and time-order facts.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ReadReport {
    /// File read.
    pub path: PathBuf,
    /// Format read as.
    pub format: Format,
    /// Lines read.
    pub lines: u64,
    /// Records delivered, per kind.
    pub records: KindCounts,
    /// Skipped lines/records, first ones with line numbers.
    pub warnings: Vec<Warning>,
    /// Warnings beyond the kept ones (counted in `skipped_by_reason` all the same).
    pub warnings_not_listed: u64,
    /// Every skip, by reason.
    pub skipped_by_reason: BTreeMap<SkipReason, u64>,
    /// Lines of record types the project does not use (ILC `TYPE_WIFI`, GSD `AHRS`,
    /// ...), by type; not warnings.
    pub ignored_types: BTreeMap<String, u64>,
    /// ILC lines that held more than one record (a missing newline), split.
    pub split_lines: u64,
    /// Records recovered from such lines.
    pub split_records: u64,
    /// Records older than the previous record of the same kind (kept; [`Log`](crate::Log)
    /// sorts them), per kind.
    pub time_backwards: KindCounts,
    /// Records dropped as exact duplicates when loading a whole [`Log`](crate::Log).
    pub duplicates_dropped: u64,
    /// GSD: range of the sensor-minus-app clock offsets applied to `POSI` times, s.
    pub posi_clock_offset_s: Option<[f64; 2]>,
    /// The number of the file's last line when it was skipped and had no line break:
    /// the file was most likely cut off there (a copy or a recording interrupted).
    #[serde(default)]
    pub cut_last_line: Option<u64>,
    /// Most warnings listed (from the reader's options).
    #[serde(skip)]
    max_warnings: usize,
}

impl ReadReport {
    pub(crate) fn new(path: PathBuf, format: Format, max_warnings: usize) -> Self {
        ReadReport {
            path,
            format,
            lines: 0,
            records: KindCounts::default(),
            warnings: Vec::new(),
            warnings_not_listed: 0,
            skipped_by_reason: BTreeMap::new(),
            ignored_types: BTreeMap::new(),
            split_lines: 0,
            split_records: 0,
            time_backwards: KindCounts::default(),
            duplicates_dropped: 0,
            posi_clock_offset_s: None,
            cut_last_line: None,
            max_warnings,
        }
    }

    /// Total skipped lines/records.
    pub fn skipped(&self) -> u64 {
        self.skipped_by_reason.values().sum()
    }

    pub(crate) fn skip(&mut self, line: u64, reason: SkipReason, detail: &str) {
        *self.skipped_by_reason.entry(reason).or_insert(0) += 1;
        if self.warnings.len() < self.max_warnings {
            self.warnings.push(Warning {
                line,
                reason,
                detail: crate::record::truncate(detail, 80).to_owned(),
            });
        } else {
            self.warnings_not_listed += 1;
        }
    }

    pub(crate) fn ignore_type(&mut self, ty: &str) {
        const MAX_TYPES: usize = 64;
        if let Some(n) = self.ignored_types.get_mut(ty) {
            *n += 1;
        } else if self.ignored_types.len() < MAX_TYPES {
            self.ignored_types
                .insert(crate::record::truncate(ty, 64).to_owned(), 1);
        } else {
            *self.ignored_types.entry("(other)".to_owned()).or_insert(0) += 1;
        }
    }

    /// A few lines for people: counts, and per skip reason its count and first lines,
    /// e.g. `"x.txt: 2 skipped: wrong number of fields ×2 (lines 5, 9)"`.
    pub fn summary(&self) -> String {
        let mut s = format!(
            "{}: {} lines, {} accel, {} gyro, {} mag, {} mag_uncal, {} waypoints, {} truth",
            self.path.display(),
            self.lines,
            self.records.get(RecordKind::Accel),
            self.records.get(RecordKind::Gyro),
            self.records.get(RecordKind::Mag),
            self.records.get(RecordKind::MagUncalibrated),
            self.records.get(RecordKind::Waypoint),
            self.records.get(RecordKind::Truth),
        );
        if self.split_lines > 0 {
            let _ = write!(
                s,
                "; {} run-together lines split into {} records",
                self.split_lines, self.split_records
            );
        }
        if self.skipped() > 0 {
            let _ = write!(s, "; {} skipped:", self.skipped());
            for (reason, n) in &self.skipped_by_reason {
                let lines: Vec<String> = self
                    .warnings
                    .iter()
                    .filter(|w| w.reason == *reason)
                    .take(5)
                    .map(|w| w.line.to_string())
                    .collect();
                let _ = write!(
                    s,
                    " {reason} ×{n} (lines {}{})",
                    lines.join(", "),
                    if (*n as usize) > lines.len() {
                        ", ..."
                    } else {
                        ""
                    }
                );
            }
        }
        if let Some(line) = self.cut_last_line {
            let _ = write!(
                s,
                "; the last line ({line}) stops without a line break: the file looks cut off there"
            );
        }
        if self.time_backwards.total() > 0 {
            let _ = write!(
                s,
                "; {} records out of time order",
                self.time_backwards.total()
            );
        }
        if self.duplicates_dropped > 0 {
            let _ = write!(s, "; {} exact duplicates dropped", self.duplicates_dropped);
        }
        s
    }
}

//! Logs on disk to the inputs of the pipeline: paired IMU, magnetometer, truth, marks.

use std::borrow::Cow;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};
use fusion::metrics::TrackPoint;
use ins_pdr::{fit_hard_iron, pair_imu, HardIronConfig, ImuSample, MagSample, Vec3Sample};
use sensor_log::{
    list_logs, Format, GeoReference, Log, LogMeta, MagCalibration, PositionKind, ReadOptions,
};

/// Largest gap between a gyro sample and the accelerometer samples used to pair it, s.
const MAX_PAIR_GAP_S: f64 = 0.1;

/// One walk, ready for the pipeline.
#[derive(Debug, Clone)]
pub struct Walk {
    /// File name without directories.
    pub name: String,
    /// Header information.
    pub meta: LogMeta,
    /// Paired gyro + accelerometer samples.
    pub imu: Vec<ImuSample>,
    /// Magnetometer samples (µT, as the log has them; see `meta.mag_calibration`).
    pub mag: Vec<MagSample>,
    /// Ground truth: dense truth when the log has it, else its waypoints / landmarks.
    pub truth: Vec<TrackPoint>,
    /// Waypoints / landmarks only (survey marks).
    pub marks: Vec<TrackPoint>,
    /// The reader's summary when it skipped or repaired lines (file, lines, reasons).
    pub read_warnings: Option<String>,
    /// Where the log says it was recorded: its site or building and floor (ILC
    /// `SiteName` / `FloorName`, CSV `building=` / `floor=`; GSD: the floor IDs of its
    /// `POSI` landmarks), `None` when it says nothing. See [`Walk::place`].
    pub place: Option<String>,
}

impl Walk {
    /// Phone model, or "unknown".
    pub fn phone(&self) -> &str {
        self.meta.model.as_deref().unwrap_or("unknown")
    }

    /// Where the log was recorded, as a label (`site / floor`, `building A`, `floor 0`):
    /// two walks of different labels are of different floors or buildings, whose fields
    /// one map cannot hold.
    pub fn place(&self) -> Option<&str> {
        self.place.as_deref()
    }

    /// Time span of the truth, seconds.
    pub fn truth_duration_s(&self) -> f64 {
        match (self.truth.first(), self.truth.last()) {
            (Some(a), Some(b)) => b.t_s - a.t_s,
            _ => 0.0,
        }
    }

    /// Length of the truth polyline, metres.
    pub fn truth_distance_m(&self) -> f64 {
        self.truth
            .windows(2)
            .map(|w| (w[1].x_m - w[0].x_m).hypot(w[1].y_m - w[0].y_m))
            .sum()
    }

    /// Removes a hard-iron bias from every magnetometer sample.
    pub fn remove_mag_bias(&mut self, bias_ut: [f64; 3]) {
        for m in &mut self.mag {
            for (v, b) in m.field_ut.iter_mut().zip(bias_ut) {
                *v -= b;
            }
        }
    }
}

/// The first sample of each run of samples at the same time, and the number of the
/// others. The reader sorts each stream by time and drops exact duplicates, but two
/// different readings may share a time stamp (a coarse or jittery clock: 100 Hz samples
/// stamped to 0.1 ms with a few ms of jitter); the pairing refuses a time that does not
/// increase, which would refuse the whole walk. The navigator skips such a sample of a
/// stream it is given (`InputReport::imu_time_not_increasing`); this does the same before
/// the pairing. Borrowed (no copy) when there is none.
fn first_at_each_time(v: &[Vec3Sample]) -> (Cow<'_, [Vec3Sample]>, usize) {
    if v.windows(2).all(|w| w[1].t_s > w[0].t_s) {
        return (Cow::Borrowed(v), 0);
    }
    let mut out: Vec<Vec3Sample> = Vec::with_capacity(v.len());
    for s in v {
        if out.last().is_none_or(|l| s.t_s > l.t_s) {
            out.push(*s);
        }
    }
    let dropped = v.len() - out.len();
    (Cow::Owned(out), dropped)
}

/// The reader's summary when it skipped or repaired lines, and the IMU samples dropped
/// for sharing the time of the sample before ([`first_at_each_time`]).
fn read_warnings(log: &Log, path: &Path, gyro: usize, accel: usize) -> Option<String> {
    let same_time = (gyro + accel > 0).then(|| {
        format!(
            "{}: {gyro} gyroscope and {accel} accelerometer samples at the time of the \
             sample before dropped (the first of each time kept)",
            path.display()
        )
    });
    let reader = (log.report.skipped() > 0).then(|| log.report.summary());
    match (reader, same_time) {
        (Some(a), Some(b)) => Some(format!("{a}; {b}")),
        (a, b) => a.or(b),
    }
}

/// Reads one log file.
pub fn load_walk(path: &Path, format: Format, opts: &ReadOptions) -> Result<Walk> {
    let log = Log::open(path, format, opts.clone())?;
    let (gyro, gyro_same_time) = first_at_each_time(&log.gyro);
    let (accel, accel_same_time) = first_at_each_time(&log.accel);
    let imu = pair_imu(&gyro, &accel, MAX_PAIR_GAP_S)
        .with_context(|| format!("{}: pairing gyroscope and accelerometer", path.display()))?;
    if imu.is_empty() {
        bail!(
            "{}: no gyroscope samples with accelerometer samples beside them",
            path.display()
        );
    }
    let point = |p: &sensor_log::PositionFix| TrackPoint {
        t_s: p.t_s,
        x_m: p.x_m,
        y_m: p.y_m,
    };
    let marks: Vec<TrackPoint> = log
        .positions
        .iter()
        .filter(|p| p.kind == PositionKind::Waypoint)
        .map(point)
        .collect();
    let dense: Vec<TrackPoint> = log
        .positions
        .iter()
        .filter(|p| p.kind == PositionKind::Truth)
        .map(point)
        .collect();
    let truth = if dense.len() >= 2 {
        dense
    } else {
        marks.clone()
    };
    let place = place_of(&log);
    let name = path.file_name().map_or_else(
        || path.display().to_string(),
        |n| n.to_string_lossy().into_owned(),
    );
    Ok(Walk {
        name,
        read_warnings: read_warnings(&log, path, gyro_same_time, accel_same_time),
        meta: log.meta,
        place,
        imu,
        mag: log.mag,
        truth,
        marks,
    })
}

/// [`Walk::place`] of a log: `site / floor` from its header, else the floor numbers of
/// its landmarks (GSD `POSI`), else `None`.
fn place_of(log: &Log) -> Option<String> {
    let meta = &log.meta;
    let header: Vec<String> = [
        meta.site.as_deref().map(|s| match meta.format {
            Format::Csv => format!("building {s}"),
            _ => s.to_string(),
        }),
        meta.floor.as_deref().map(|f| match meta.format {
            Format::Csv => format!("floor {f}"),
            _ => f.to_string(),
        }),
    ]
    .into_iter()
    .flatten()
    .filter(|s| !s.trim().is_empty())
    .collect();
    if !header.is_empty() {
        return Some(header.join(" / "));
    }
    let floors: std::collections::BTreeSet<i32> =
        log.positions.iter().filter_map(|p| p.floor).collect();
    if floors.is_empty() {
        return None;
    }
    let floors: Vec<String> = floors.iter().map(i32::to_string).collect();
    Some(format!("floor {}", floors.join(", ")))
}

/// Expands file and directory arguments into the sorted list of log files.
pub fn expand_logs(args: &[PathBuf], format: Format) -> Result<Vec<PathBuf>> {
    let mut out = Vec::new();
    for a in args {
        out.extend(list_logs(a, format)?);
    }
    Ok(out)
}

/// Hard-iron biases by phone model, from calibration logs (the phone turned through
/// many orientations).
#[derive(Debug, Clone, Default)]
pub struct MagCalibrations {
    by_phone: BTreeMap<String, [f64; 3]>,
}

impl MagCalibrations {
    /// Fits a sphere to each calibration log's magnetometer samples (files or
    /// directories of logs).
    pub fn from_logs(paths: &[PathBuf], format: Format, opts: &ReadOptions) -> Result<Self> {
        let mut by_phone = BTreeMap::new();
        for p in &expand_logs(paths, format)? {
            let log = Log::open(p, format, opts.clone())?;
            let samples: Vec<[f64; 3]> = log.mag.iter().map(|m| m.field_ut).collect();
            let fit = fit_hard_iron(&samples, &HardIronConfig::default())
                .with_context(|| format!("{}: magnetometer calibration", p.display()))?;
            let phone = log.meta.model.clone().unwrap_or_else(|| "unknown".into());
            by_phone.insert(phone, fit.bias_ut);
        }
        Ok(Self { by_phone })
    }

    /// Bias for `walk`'s phone: zero when the phone already calibrated its readings;
    /// else the calibration log's, else a sphere fit on the walk itself when its
    /// orientations allow one. The second value says where it came from.
    pub fn bias_for(&self, walk: &Walk) -> ([f64; 3], &'static str) {
        if walk.meta.mag_calibration == MagCalibration::PhoneCalibrated {
            return ([0.0; 3], "phone");
        }
        if let Some(b) = self.by_phone.get(walk.phone()) {
            return (*b, "calibration log");
        }
        let samples: Vec<[f64; 3]> = walk.mag.iter().map(|m| m.field_ut).collect();
        match fit_hard_iron(&samples, &HardIronConfig::default()) {
            Ok(fit) if fit.coverage >= 0.3 => (fit.bias_ut, "self-fit"),
            _ => ([0.0; 3], "none"),
        }
    }
}

/// Reader options shared by every log of one call: GSD logs share the geo reference of
/// the first survey landmark (`first_log`, usually the first survey log).
pub fn read_options(format: Format, first_log: Option<&Path>) -> Result<ReadOptions> {
    let mut opts = ReadOptions::default();
    if format == Format::Gsd {
        if let Some(p) = first_log {
            opts.geo_reference = GeoReference::from_first_posi(p)?;
        }
    }
    Ok(opts)
}

/// [`read_options`] for a survey (`map build`, `eval`): GSD logs share the geo reference
/// of the first `POSI` of the first of `survey_logs` that has one and can be read that
/// far. A log that cannot is left to be skipped (with its reason) when it is read, rather
/// than failing the whole run.
pub fn survey_read_options(format: Format, survey_logs: &[PathBuf]) -> ReadOptions {
    let mut opts = ReadOptions::default();
    if format == Format::Gsd {
        opts.geo_reference = survey_logs
            .iter()
            .find_map(|p| GeoReference::from_first_posi(p).ok().flatten());
    }
    opts
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A gyro line repeated at its own time stamp with another reading: the walk is read
    /// (not refused by the pairing), the first reading kept, and a warning says so.
    #[test]
    fn imu_samples_at_one_time_keep_the_first() {
        let src = Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../../fixtures/real/ilc-site1-F1/path_data_files/5dd9e7abc5b77e0006b1732d.txt");
        let text = std::fs::read_to_string(&src).unwrap();
        let clean = load_walk(&src, Format::Ilc, &ReadOptions::default()).unwrap();
        assert!(clean.read_warnings.is_none());
        let mut out = String::new();
        let mut done = false;
        for line in text.lines() {
            out.push_str(line);
            out.push('\n');
            if !done && line.contains("\tTYPE_GYROSCOPE\t") {
                let f: Vec<&str> = line.split('\t').collect();
                out.push_str(&format!("{}\tTYPE_GYROSCOPE\t9\t9\t9\t3\n", f[0]));
                done = true;
            }
        }
        let dir = std::env::temp_dir().join(format!("magloc-same-time-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("walk.txt");
        std::fs::write(&path, out).unwrap();
        let walk = load_walk(&path, Format::Ilc, &ReadOptions::default());
        let _ = std::fs::remove_dir_all(&dir);
        let walk = walk.unwrap();
        assert_eq!(walk.imu.len(), clean.imu.len());
        assert_eq!(walk.imu[0].gyro_rad_s, clean.imu[0].gyro_rad_s);
        let w = walk.read_warnings.unwrap();
        assert!(w.contains("1 gyroscope and 0 accelerometer samples"), "{w}");
    }
}

//! `cargo xtask real-faults`: the cross-validated real folds of `cargo xtask cv` (ILC
//! site 1 F1 and F2 in 5 folds, IPIN 2023 floor 0 leave one repetition out) with the
//! **test** logs of every fold perturbed as if they came from another phone or another
//! way of holding it; the survey logs stay as published.
//!
//! Each perturbation rewrites the test logs in their own format, line by line (ILC
//! `TYPE_*` lines, GetSensorData `ACCE`/`GYRO`/`MAGN` records), so that the perturbed
//! copies go through the project's readers and `magloc eval` as the originals do; the
//! truth lines (`TYPE_WAYPOINT`, `POSI`), the header and every other line are kept
//! byte for byte. A line the rewriter does not recognise (e.g. an ILC line that lost its
//! newline and runs into the next) is kept as it is and counted. The copies keep their
//! file names, so per-walk figures pair with the unperturbed run.
//!
//! Every perturbation runs on every fold (`magloc eval`, as `cv` runs it; the first row,
//! `none`, is the unperturbed `cv` row of the same configuration); the tables give per
//! set the INS and MM/INS means against `none` (paired per fold), the false accepts and
//! the closed loop's match success rate. A `magloc eval` that fails is reported in the
//! table (never aborts the run).

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

use anyhow::{bail, Context, Result};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use sensor_log::Format;
use serde::Serialize;
use serde_json::Value;

use crate::cv::{self, FoldFamily};
use crate::eval_shared::magloc_binary;

/// Start of the gaps and the clipping of the default table, percent of the truth's time
/// span (as `xtask faults`).
const GAP_START_PERCENT: u32 = 40;

/// `cargo xtask real-faults` arguments.
#[derive(Debug, clap::Args)]
pub struct RealFaultsArgs {
    /// The shared data folder (relative paths are taken from the workspace root).
    #[arg(long, default_value = cv::DEFAULT_DATA)]
    data: PathBuf,
    /// A configuration file for every `magloc eval --config` (one; default: the
    /// defaults).
    #[arg(long)]
    config: Option<PathBuf>,
    /// Only these perturbations (names as in the table; `none` is always run).
    #[arg(long, value_delimiter = ',')]
    only: Vec<String>,
    /// Write every figure here as JSON.
    #[arg(long)]
    json: Option<PathBuf>,
    /// Which sets to cross-validate.
    #[arg(long, value_enum, value_delimiter = ',', default_values_t = [FoldFamily::Ilc, FoldFamily::Ipin])]
    folds: Vec<FoldFamily>,
    /// Number of evaluations run at once.
    #[arg(long, default_value_t = 1)]
    jobs: usize,
    /// Use this `magloc` binary instead of building `target/release/magloc`.
    #[arg(long, conflicts_with = "in_process")]
    magloc: Option<PathBuf>,
    /// Evaluate through the magloc library in this process instead of `magloc eval`
    /// subprocesses (the same pipeline; for tests and machines without the binary).
    #[arg(long)]
    in_process: bool,
    /// Keep the perturbed logs under target/real-faults/ (default: removed after use).
    #[arg(long)]
    keep: bool,
}

/// What is done to a test log.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub(crate) enum Perturbation {
    /// Nothing: the unperturbed row.
    None,
    /// Added to every magnetometer sample (body frame, µT): a hard-iron offset the phone's
    /// calibration did not remove (ILC's uncalibrated raw too, its bias estimate kept).
    MagOffset([f64; 3]),
    /// Every magnetometer axis multiplied (ILC uncalibrated raw and bias too).
    MagScale([f64; 3]),
    /// Added to every accelerometer sample, m/s².
    AccelOffset([f64; 3]),
    /// Added to every gyroscope sample, rad/s.
    GyroBias([f64; 3]),
    /// Accelerometer and gyroscope thinned to at most this rate, Hz: of the samples in
    /// one period `[k/rate, (k+1)/rate)` of the sensor clock only the first is kept.
    ImuRate(f64),
    /// Every sensor time stamp moved by a uniform draw in ±this, s (GetSensorData: the
    /// app and the sensor time alike; seeded by the file name).
    Jitter(f64),
    /// The phone held turned: every sensor vector (accelerometer, gyroscope,
    /// magnetometer) expressed in a body frame turned by this rotation (`v' = Rᵀ v`),
    /// axis 0/1/2 = x/y/z, degrees.
    Rotate { axis: usize, deg: f64 },
    /// No accelerometer or gyroscope samples for `len_s`, from `start_percent` % of the
    /// truth's time span on: 40 % ([`GAP_START_PERCENT`]) in the default table; 25 % and
    /// 60 % only when named ([`Perturbation::extra`]: a check that a change is not
    /// specific to the 40 % placement, which on IPIN often falls at a turn-around stand).
    ImuGap { len_s: f64, start_percent: u32 },
    /// No sensor samples at all (accelerometer, gyroscope, magnetometer) for this long,
    /// s, from 40 % of the truth's time span on (a paused app).
    SensorGap(f64),
    /// The gyroscope clipped: every axis limited to ±`rad_s` for `len_s`, from 40 % of
    /// the truth's time span on (a fast turn past a low-range gyro's rail).
    GyroClip { rad_s: f64, len_s: f64 },
}

impl Perturbation {
    /// Every perturbation, `none` first, with its name.
    pub(crate) fn all() -> Vec<(String, Perturbation)> {
        let dps = 0.5f64.to_radians();
        [
            Perturbation::None,
            Perturbation::MagOffset([20.0, 0.0, 0.0]),
            Perturbation::MagOffset([0.0, 0.0, 20.0]),
            Perturbation::MagScale([1.05, 1.05, 1.05]),
            Perturbation::MagScale([0.95, 0.95, 0.95]),
            Perturbation::MagScale([1.05, 0.95, 1.0]),
            Perturbation::AccelOffset([0.15, 0.0, 0.0]),
            Perturbation::AccelOffset([0.0, 0.0, 0.15]),
            Perturbation::GyroBias([0.0, 0.0, dps]),
            Perturbation::GyroBias([dps, 0.0, 0.0]),
            Perturbation::ImuRate(50.0),
            Perturbation::ImuRate(25.0),
            Perturbation::Jitter(0.005),
            Perturbation::Rotate { axis: 2, deg: 90.0 },
            Perturbation::Rotate {
                axis: 2,
                deg: 180.0,
            },
            Perturbation::Rotate {
                axis: 2,
                deg: -90.0,
            },
            Perturbation::Rotate { axis: 0, deg: 30.0 },
            Perturbation::Rotate {
                axis: 0,
                deg: -30.0,
            },
            Perturbation::ImuGap {
                len_s: 2.0,
                start_percent: GAP_START_PERCENT,
            },
            Perturbation::SensorGap(2.0),
            Perturbation::GyroClip {
                rad_s: 0.5,
                len_s: 3.0,
            },
        ]
        .into_iter()
        .map(|p| (p.name(), p))
        .collect()
    }

    /// Perturbations `--only` may name that the default table leaves out: the 2 s IMU
    /// gap at 25 % and at 60 % of the truth's span.
    pub(crate) fn extra() -> Vec<(String, Perturbation)> {
        [25, 60]
            .into_iter()
            .map(|start_percent| Perturbation::ImuGap {
                len_s: 2.0,
                start_percent,
            })
            .map(|p| (p.name(), p))
            .collect()
    }

    pub(crate) fn name(&self) -> String {
        let axis = |v: &[f64; 3]| -> String {
            v.iter()
                .zip(["x", "y", "z"])
                .filter(|(x, _)| **x != 0.0)
                .map(|(_, a)| a)
                .collect()
        };
        match self {
            Perturbation::None => "none".into(),
            Perturbation::MagOffset(b) => {
                format!("mag-offset-{}+{}uT", axis(b), b.iter().sum::<f64>())
            }
            Perturbation::MagScale(s) if s[0] == s[1] && s[1] == s[2] => {
                format!("mag-scale{:+}%", ((s[0] - 1.0) * 100.0).round())
            }
            Perturbation::MagScale(s) => format!(
                "mag-scale-x{:+}%-y{:+}%-z{:+}%",
                ((s[0] - 1.0) * 100.0).round(),
                ((s[1] - 1.0) * 100.0).round(),
                ((s[2] - 1.0) * 100.0).round()
            ),
            Perturbation::AccelOffset(b) => {
                format!("accel-offset-{}+{}", axis(b), b.iter().sum::<f64>())
            }
            Perturbation::GyroBias(b) => format!(
                "gyro-bias-{}+{}dps",
                axis(b),
                (b.iter().sum::<f64>().to_degrees() * 100.0).round() / 100.0
            ),
            Perturbation::ImuRate(hz) => format!("imu-{hz}hz"),
            Perturbation::Jitter(s) => format!("jitter-{}ms", s * 1000.0),
            Perturbation::Rotate { axis, deg } => {
                format!("rotate-{}{deg}deg", ["x", "y", "z"][(*axis).min(2)])
            }
            Perturbation::ImuGap {
                len_s,
                start_percent,
            } => match *start_percent {
                GAP_START_PERCENT => format!("imu-gap-{len_s}s"),
                pct => format!("imu-gap-{len_s}s-at{pct}pct"),
            },
            Perturbation::SensorGap(s) => format!("sensor-gap-{s}s"),
            Perturbation::GyroClip { rad_s, len_s } => format!("gyro-clip-{rad_s}rads-{len_s}s"),
        }
    }
}

/// What the rewrite of one log did.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub(crate) struct RewriteCounts {
    /// Sensor lines changed (values or time).
    pub(crate) changed: usize,
    /// Sensor lines dropped.
    pub(crate) dropped: usize,
    /// Lines of a sensor type the rewriter did not recognise (kept as they are).
    pub(crate) unrecognised: usize,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Kind {
    Accel,
    Gyro,
    Mag,
    MagUncal,
}

/// A sensor line split into its fields: kind, the indices of its vector(s), its time
/// (s, the sensor clock) and the clock the truth uses (s).
struct SensorLine<'a> {
    fields: Vec<&'a str>,
    kind: Kind,
    /// Indices of the x, y, z fields (and for ILC's uncalibrated magnetometer, of the
    /// bias x, y, z).
    vec: [usize; 3],
    bias: Option<[usize; 3]>,
    t_sensor: f64,
    t_truth_clock: f64,
}

fn ilc_line(line: &str) -> Option<Result<SensorLine<'_>, ()>> {
    if line.starts_with('#') {
        return None;
    }
    let fields: Vec<&str> = line.split('\t').collect();
    let kind = match *fields.get(1)? {
        "TYPE_ACCELEROMETER" => Kind::Accel,
        "TYPE_GYROSCOPE" => Kind::Gyro,
        "TYPE_MAGNETIC_FIELD" => Kind::Mag,
        "TYPE_MAGNETIC_FIELD_UNCALIBRATED" => Kind::MagUncal,
        _ => return None,
    };
    let ok_len = match kind {
        Kind::MagUncal => fields.len() == 8 || fields.len() == 9,
        _ => fields.len() == 5 || fields.len() == 6,
    };
    let Some(ms) = fields[0].trim().parse::<i64>().ok().filter(|_| ok_len) else {
        return Some(Err(()));
    };
    let t = ms as f64 / 1000.0;
    Some(Ok(SensorLine {
        bias: (kind == Kind::MagUncal).then_some([5, 6, 7]),
        fields,
        kind,
        vec: [2, 3, 4],
        t_sensor: t,
        t_truth_clock: t,
    }))
}

fn gsd_line(line: &str) -> Option<Result<SensorLine<'_>, ()>> {
    let fields: Vec<&str> = line.split(';').collect();
    let kind = match fields[0] {
        "ACCE" => Kind::Accel,
        "GYRO" => Kind::Gyro,
        "MAGN" => Kind::Mag,
        _ => return None,
    };
    let vec = if kind == Kind::Mag && fields.len() == 8 && fields[4].is_empty() {
        [3, 5, 6]
    } else if fields.len() == 6 || fields.len() == 7 {
        [3, 4, 5]
    } else {
        return Some(Err(()));
    };
    let (Ok(app), Ok(sensor)) = (
        fields[1].trim().parse::<f64>(),
        fields[2].trim().parse::<f64>(),
    ) else {
        return Some(Err(()));
    };
    Some(Ok(SensorLine {
        fields,
        kind,
        vec,
        bias: None,
        t_sensor: sensor,
        t_truth_clock: app,
    }))
}

/// The truth's times (s, in the clock [`SensorLine::t_truth_clock`] uses).
fn truth_times(format: Format, text: &str) -> Vec<f64> {
    text.lines()
        .filter_map(|l| match format {
            Format::Ilc => {
                let mut f = l.split('\t');
                let t = f.next()?;
                (f.next()? == "TYPE_WAYPOINT")
                    .then(|| t.trim().parse::<i64>().ok())
                    .flatten()
                    .map(|ms| ms as f64 / 1000.0)
            }
            _ => {
                let mut f = l.split(';');
                (f.next()? == "POSI").then(|| f.next()?.trim().parse().ok())?
            }
        })
        .collect()
}

fn fnv1a(s: &str) -> u64 {
    s.bytes().fold(0xcbf2_9ce4_8422_2325, |h, b| {
        (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3)
    })
}

fn rotation(axis: usize, deg: f64) -> [[f64; 3]; 3] {
    let (s, c) = deg.to_radians().sin_cos();
    // Exact quarter turns stay exact.
    let (s, c) = ((s * 1e12).round() / 1e12, (c * 1e12).round() / 1e12);
    match axis {
        0 => [[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]],
        1 => [[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]],
        _ => [[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]],
    }
}

/// `Rᵀ v`.
fn rotate_t(r: &[[f64; 3]; 3], v: [f64; 3]) -> [f64; 3] {
    std::array::from_fn(|j| (0..3).map(|i| r[i][j] * v[i]).sum())
}

/// The vector transform of `p` for a line of `kind`; `is_bias` for ILC's uncalibrated
/// bias estimate. `None`: the vector is not changed.
fn transform(p: &Perturbation, kind: Kind, is_bias: bool, v: [f64; 3]) -> Option<[f64; 3]> {
    let add = |b: &[f64; 3]| std::array::from_fn(|i| v[i] + b[i]);
    match (p, kind) {
        (Perturbation::MagOffset(b), Kind::Mag) => Some(add(b)),
        (Perturbation::MagOffset(b), Kind::MagUncal) if !is_bias => Some(add(b)),
        (Perturbation::MagScale(s), Kind::Mag | Kind::MagUncal) => {
            Some(std::array::from_fn(|i| v[i] * s[i]))
        }
        (Perturbation::AccelOffset(b), Kind::Accel) => Some(add(b)),
        (Perturbation::GyroBias(b), Kind::Gyro) => Some(add(b)),
        (Perturbation::GyroClip { rad_s, .. }, Kind::Gyro) => {
            Some(v.map(|x| x.clamp(-rad_s, *rad_s)))
        }
        (Perturbation::Rotate { axis, deg }, _) => Some(rotate_t(&rotation(*axis, *deg), v)),
        _ => None,
    }
}

/// Rewrites one log's text under `p` (`name` seeds the jitter). Lines keep their
/// endings; everything but the sensor lines is kept byte for byte.
pub(crate) fn perturb_text(
    format: Format,
    text: &str,
    p: &Perturbation,
    name: &str,
) -> Result<(String, RewriteCounts)> {
    let parse: fn(&str) -> Option<Result<SensorLine<'_>, ()>> = match format {
        Format::Ilc => ilc_line,
        Format::Gsd => gsd_line,
        Format::Csv => bail!("real-faults: only ilc and gsd logs"),
    };
    // The interval of a gap or a clipping (truth clock).
    let gap = match p {
        Perturbation::ImuGap { len_s: len, .. }
        | Perturbation::SensorGap(len)
        | Perturbation::GyroClip { len_s: len, .. } => {
            let start_percent = match p {
                Perturbation::ImuGap { start_percent, .. } => *start_percent,
                _ => GAP_START_PERCENT,
            };
            let start_fraction = f64::from(start_percent) / 100.0;
            let t = truth_times(format, text);
            let (lo, hi) = t
                .iter()
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| {
                    (a.min(x), b.max(x))
                });
            if lo.is_finite() && hi > lo {
                let a = lo + start_fraction * (hi - lo);
                Some((a, a + len))
            } else {
                None
            }
        }
        _ => None,
    };
    let mut rng = ChaCha8Rng::seed_from_u64(fnv1a(name));
    let mut last_kept = [f64::NEG_INFINITY; 2];
    let mut counts = RewriteCounts::default();
    let mut out = String::with_capacity(text.len() + text.len() / 8);
    for raw in text.split_inclusive('\n') {
        let body = raw.trim_end_matches(['\n', '\r']);
        let ending = &raw[body.len()..];
        let line = match parse(body) {
            None => {
                out.push_str(raw);
                continue;
            }
            Some(Err(())) => {
                counts.unrecognised += 1;
                out.push_str(raw);
                continue;
            }
            Some(Ok(l)) => l,
        };
        let imu = matches!(line.kind, Kind::Accel | Kind::Gyro);
        match p {
            Perturbation::None => {
                out.push_str(raw);
                continue;
            }
            Perturbation::ImuGap { .. } | Perturbation::SensorGap(_) => {
                if (imu || matches!(p, Perturbation::SensorGap(_)))
                    && gap.is_some_and(|(a, b)| line.t_truth_clock >= a && line.t_truth_clock < b)
                {
                    counts.dropped += 1;
                } else {
                    out.push_str(raw);
                }
                continue;
            }
            Perturbation::GyroClip { .. } => {
                let clipped = line.kind == Kind::Gyro
                    && gap.is_some_and(|(a, b)| line.t_truth_clock >= a && line.t_truth_clock < b);
                if !clipped {
                    out.push_str(raw);
                    continue;
                }
            }
            Perturbation::ImuRate(hz) => {
                if imu {
                    let k = usize::from(line.kind == Kind::Gyro);
                    let bin = (line.t_sensor * hz).floor();
                    if bin == last_kept[k] {
                        counts.dropped += 1;
                        continue;
                    }
                    last_kept[k] = bin;
                }
                out.push_str(raw);
                continue;
            }
            Perturbation::Jitter(half) => {
                let d: f64 = rng.random_range(-half..=*half);
                let mut f: Vec<String> = line.fields.iter().map(|s| (*s).to_string()).collect();
                match format {
                    Format::Ilc => {
                        // Whole milliseconds, as the format has them.
                        let ms: i64 = f[0].trim().parse().unwrap_or_default();
                        f[0] = (ms + (d * 1000.0).round() as i64).to_string();
                    }
                    _ => {
                        // The app and the sensor time alike (0.1 ms, as the files).
                        let app: f64 = f[1].trim().parse().unwrap_or_default();
                        f[1] = format!("{:.4}", app + d);
                        f[2] = format!("{:.4}", line.t_sensor + d);
                    }
                }
                out.push_str(&f.join(sep(format)));
                out.push_str(ending);
                counts.changed += 1;
                continue;
            }
            _ => {}
        }
        let mut f: Vec<String> = line.fields.iter().map(|s| (*s).to_string()).collect();
        let mut changed = false;
        for (idx, is_bias) in std::iter::once((line.vec, false)).chain(line.bias.map(|b| (b, true)))
        {
            let v: Option<Vec<f64>> = idx.iter().map(|&i| f[i].trim().parse().ok()).collect();
            let Some(v) = v else {
                continue;
            };
            if let Some(w) = transform(p, line.kind, is_bias, [v[0], v[1], v[2]]) {
                for (k, &i) in idx.iter().enumerate() {
                    f[i] = format!("{}", w[k]);
                }
                changed = true;
            }
        }
        if changed {
            counts.changed += 1;
            out.push_str(&f.join(sep(format)));
            out.push_str(ending);
        } else {
            out.push_str(raw);
        }
    }
    Ok((out, counts))
}

fn sep(format: Format) -> &'static str {
    match format {
        Format::Ilc => "\t",
        _ => ";",
    }
}

/// How one evaluation is run.
#[derive(Debug, Clone)]
enum Runner {
    Binary(PathBuf),
    InProcess,
}

/// One `magloc eval`: the report as JSON, or why it failed.
fn evaluate(
    runner: &Runner,
    format: Format,
    survey: &[PathBuf],
    test: &[PathBuf],
    config: Option<&Path>,
    json: &Path,
) -> Result<Value> {
    match runner {
        Runner::Binary(magloc) => {
            let mut cmd = Command::new(magloc);
            cmd.args(["eval", "--quiet", "--format", format.name(), "--survey"])
                .args(survey)
                .arg("--test")
                .args(test);
            if let Some(c) = config {
                cmd.arg("--config").arg(c);
            }
            cv::run_eval_command(cmd, magloc, json)
        }
        Runner::InProcess => in_process(format, survey, test, config),
    }
}

/// `magloc eval` through the library (as `magloc eval` does it, less the warnings).
fn in_process(
    format: Format,
    survey_logs: &[PathBuf],
    test_logs: &[PathBuf],
    config: Option<&Path>,
) -> Result<Value> {
    use magloc::dataset::{load_walk, survey_read_options, MagCalibrations};
    use magloc::pipeline::{build_survey_map, make_report, run_test_on, PipelineConfig, Skipped};
    let config = match config {
        Some(p) => PipelineConfig::from_path(p)?,
        None => PipelineConfig::default(),
    };
    let opts = survey_read_options(format, survey_logs);
    let calibrations = MagCalibrations::default();
    let survey = build_survey_map(
        survey_logs,
        format,
        &opts,
        &calibrations,
        &config,
        &magloc::progress::Progress::new(false),
    )?;
    let nav_map = survey.nav_map(&config);
    let (mut runs, mut skipped) = (Vec::new(), Vec::new());
    for path in test_logs {
        let r = load_walk(path, format, &opts).and_then(|w| {
            let cfg = survey.config_for(&w, &config);
            run_test_on(w, &nav_map, &calibrations, &cfg)
        });
        match r {
            Ok(r) => runs.push(r),
            Err(e) => skipped.push(Skipped {
                log: path.display().to_string(),
                reason: magloc::error_line(&e),
            }),
        }
    }
    if runs.is_empty() {
        bail!(
            "none of the {} test logs could be evaluated",
            test_logs.len()
        );
    }
    let report = make_report(
        format,
        survey_logs.len(),
        test_logs.len(),
        &survey,
        &runs,
        &skipped,
    );
    Ok(serde_json::to_value(&report)?)
}

/// One set under one perturbation.
#[derive(Debug, Clone, Serialize)]
struct Row {
    set: String,
    perturbation: String,
    /// The cv figures of the folds that ran (see `cv`).
    stats: cv::SetStats,
    /// Closed-loop accepted / attempted matches over the folds that ran.
    mm_ins_matches: u64,
    mm_ins_attempted: u64,
    /// Folds whose `magloc eval` failed, with the reason.
    failed: Vec<String>,
    /// Summed over the set's logs.
    rewrite: RewriteCounts,
}

#[derive(Debug, Serialize)]
struct Report {
    data: String,
    config: Option<String>,
    perturbations: Vec<(String, Perturbation)>,
    rows: Vec<Row>,
}

/// Runs the task.
pub fn run(root: &Path, args: RealFaultsArgs) -> Result<()> {
    let Some(data) = cv::data_dir(root, &args.data, "real-faults")? else {
        return Ok(());
    };
    let sets = cv::sets(&data, &args.folds)?;
    if sets.is_empty() {
        println!(
            "real-faults: no shared set under {}; nothing to evaluate (skipped)",
            data.display()
        );
        return Ok(());
    }
    let mut perts = Perturbation::all();
    let known: Vec<String> = perts
        .iter()
        .chain(&Perturbation::extra())
        .map(|p| p.0.clone())
        .collect();
    for o in &args.only {
        if !known.contains(o) {
            bail!(
                "--only {o}: no such perturbation (one of {})",
                known.join(", ")
            );
        }
    }
    if !args.only.is_empty() {
        perts.extend(Perturbation::extra());
        perts.retain(|(n, _)| n == "none" || args.only.contains(n));
    }
    let config = match &args.config {
        Some(c) if !c.is_file() => bail!("{}: no such config file", c.display()),
        Some(c) => Some(std::path::absolute(c)?),
        None => None,
    };
    let runner = if args.in_process {
        Runner::InProcess
    } else {
        Runner::Binary(match &args.magloc {
            Some(m) => m.clone(),
            None => magloc_binary(root)?,
        })
    };
    let work = root
        .join("target/real-faults")
        .join(std::process::id().to_string());
    let start = Instant::now();
    let mut rows = Vec::new();
    for (pname, p) in &perts {
        // The perturbed copies of every set's logs (each log is the test of one fold).
        let mut tests: Vec<Vec<PathBuf>> = Vec::new();
        let mut rewrites = Vec::new();
        for s in &sets {
            let dir = work.join(pname).join(s.name.replace(' ', "-"));
            std::fs::create_dir_all(&dir)
                .with_context(|| format!("{}: cannot create", dir.display()))?;
            let format = format_of(s.format)?;
            let mut total = RewriteCounts::default();
            let mut paths = Vec::new();
            for f in &s.files {
                if *p == Perturbation::None {
                    paths.push(f.clone());
                    continue;
                }
                let name = magloc::pipeline::file_name(f);
                let bytes =
                    std::fs::read(f).with_context(|| format!("{}: cannot read", f.display()))?;
                let text = String::from_utf8_lossy(&bytes);
                let (out, c) = perturb_text(format, &text, p, &name)?;
                total.changed += c.changed;
                total.dropped += c.dropped;
                total.unrecognised += c.unrecognised;
                let dest = dir.join(&name);
                std::fs::write(&dest, out)
                    .with_context(|| format!("{}: cannot write", dest.display()))?;
                paths.push(dest);
            }
            tests.push(paths);
            rewrites.push(total);
        }
        let tasks: Vec<(usize, usize)> = sets
            .iter()
            .enumerate()
            .flat_map(|(si, s)| (0..s.folds.len()).map(move |fi| (si, fi)))
            .collect();
        let done = AtomicUsize::new(0);
        let n = tasks.len();
        let outcomes = crate::pool::run_all(&tasks, args.jobs, |i, &(si, fi)| {
            let (s, fold) = (&sets[si], &sets[si].folds[fi]);
            let survey: Vec<PathBuf> = fold.survey.iter().map(|&k| s.files[k].clone()).collect();
            let test: Vec<PathBuf> = fold.test.iter().map(|&k| tests[si][k].clone()).collect();
            let json = work.join(format!("{pname}-{i}.json"));
            let r = evaluate(
                &runner,
                format_of(s.format)?,
                &survey,
                &test,
                config.as_deref(),
                &json,
            );
            let k = done.fetch_add(1, Ordering::Relaxed) + 1;
            eprintln!(
                "real-faults: {pname} [{k}/{n}] {} fold {}: {} ({:.0} s total)",
                s.name,
                fold.label,
                if r.is_ok() { "ok" } else { "FAILED" },
                start.elapsed().as_secs_f64()
            );
            Ok(r.map_err(|e| format!("{:#}", e)))
        })?;
        for (si, s) in sets.iter().enumerate() {
            let mut folds = Vec::new();
            let (mut matches, mut attempted) = (0, 0);
            let mut failed = Vec::new();
            for ((tsi, fi), o) in tasks.iter().zip(&outcomes) {
                if *tsi != si {
                    continue;
                }
                match o {
                    Ok(rep) => {
                        matches += rep["summary"]["mm_ins"]["matches"].as_u64().unwrap_or(0);
                        attempted += rep["summary"]["mm_ins"]["attempted"].as_u64().unwrap_or(0);
                        folds.push(cv::fold_result(&s.folds[*fi], rep));
                    }
                    Err(e) => failed.push(format!("{}: {e}", s.folds[*fi].label)),
                }
            }
            rows.push(Row {
                set: s.name.to_string(),
                perturbation: pname.clone(),
                stats: cv::set_stats(s.name, pname, folds),
                mm_ins_matches: matches,
                mm_ins_attempted: attempted,
                failed,
                rewrite: rewrites[si],
            });
        }
        if !args.keep {
            let _ = std::fs::remove_dir_all(work.join(pname));
        }
    }
    if !args.keep {
        let _ = std::fs::remove_dir_all(&work);
    }
    let report = Report {
        data: data.display().to_string(),
        config: args.config.as_ref().map(|c| c.display().to_string()),
        perturbations: perts,
        rows,
    };
    crate::pool::finish(
        "real-faults",
        start,
        &markdown(&report),
        &report,
        args.json.as_deref(),
    )
}

fn format_of(name: &str) -> Result<Format> {
    match name {
        "ilc" => Ok(Format::Ilc),
        "gsd" => Ok(Format::Gsd),
        other => bail!("real-faults: format {other} is not perturbed"),
    }
}

fn cell(x: f64, digits: usize) -> String {
    if x.is_finite() {
        format!("{x:.digits$}")
    } else {
        "-".into()
    }
}

/// Mean and standard error of the paired per-fold differences of `f` between `a` and
/// the unperturbed `b` (folds paired by label).
fn paired(a: &cv::SetStats, b: &cv::SetStats, f: fn(&cv::FoldResult) -> Option<f64>) -> (f64, f64) {
    let d: Vec<f64> = a
        .folds
        .iter()
        .filter_map(|x| {
            let y = b.folds.iter().find(|y| y.fold == x.fold)?;
            Some(f(x)? - f(y)?)
        })
        .filter(|x| x.is_finite())
        .collect();
    if d.is_empty() {
        return (f64::NAN, f64::NAN);
    }
    let n = d.len() as f64;
    let m = d.iter().sum::<f64>() / n;
    let se = if d.len() < 2 {
        f64::NAN
    } else {
        (d.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (n - 1.0)).sqrt() / n.sqrt()
    };
    (m, se)
}

fn markdown(r: &Report) -> String {
    let mut md = String::new();
    let mut sets: Vec<&str> = r.rows.iter().map(|x| x.set.as_str()).collect();
    sets.dedup();
    let mut seen = Vec::new();
    for s in sets {
        if seen.contains(&s) {
            continue;
        }
        seen.push(s);
        let rows: Vec<&Row> = r.rows.iter().filter(|x| x.set == s).collect();
        let base = rows.iter().copied().find(|x| x.perturbation == "none");
        let _ = writeln!(
            md,
            "### {s}\n\n\
             Δ = minus the unperturbed (`none`) ± the standard error of the per-fold paired \
             differences; success = accepted / attempted closed-loop matches.\n\n\
             | perturbation | INS mean | Δ INS | MM/INS mean | Δ MM/INS | ÷ INS | MM/INS p75 | worse > 10 % | false acc. | success | lines changed / dropped | failed folds |\n\
             |---|---|---|---|---|---|---|---|---|---|---|---|"
        );
        for row in &rows {
            let st = &row.stats;
            let (di, dis, dm, dms) = match base {
                Some(b) if row.perturbation != "none" => {
                    let (di, dis) = paired(st, &b.stats, |f| f.ins_mean_m);
                    let (dm, dms) = paired(st, &b.stats, |f| f.mm_ins_mean_m);
                    (di, dis, dm, dms)
                }
                _ => (f64::NAN, f64::NAN, f64::NAN, f64::NAN),
            };
            let pm = |d: f64, se: f64| {
                if d.is_finite() {
                    format!("{d:+.2} ± {}", cell(se, 2))
                } else {
                    "-".into()
                }
            };
            let success = if row.mm_ins_attempted > 0 {
                format!(
                    "{:.1} %",
                    100.0 * row.mm_ins_matches as f64 / row.mm_ins_attempted as f64
                )
            } else {
                "-".into()
            };
            let _ = writeln!(
                md,
                "| {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} / {} | {} |",
                row.perturbation,
                cell(st.ins_mean_m, 2),
                pm(di, dis),
                cell(st.mm_ins_mean_m, 2),
                pm(dm, dms),
                cell(st.mm_ins_over_ins, 3),
                cell(st.mm_ins_p75_m, 2),
                st.walks_worse_than_ins,
                st.mm_ins_false_accepts,
                success,
                row.rewrite.changed,
                row.rewrite.dropped,
                if row.failed.is_empty() {
                    "0".to_string()
                } else {
                    format!(
                        "{}: {}",
                        row.failed.len(),
                        row.failed.join("; ").replace('|', "/")
                    )
                }
            );
        }
        let unrec: usize = r
            .rows
            .iter()
            .filter(|x| x.set == s)
            .map(|x| x.rewrite.unrecognised)
            .max()
            .unwrap_or(0);
        if unrec > 0 {
            let _ = writeln!(
                md,
                "\n{unrec} sensor line(s) per perturbation not recognised by the rewriter (kept as they are)."
            );
        }
        let skipped: usize = r
            .rows
            .iter()
            .filter(|x| x.set == s)
            .map(|x| x.stats.skipped_logs)
            .sum();
        if skipped > 0 {
            let _ = writeln!(
                md,
                "\n{skipped} test log(s) skipped by `magloc eval` (over all rows)."
            );
        }
        md.push('\n');
    }
    md
}

#[cfg(test)]
mod tests {
    use super::*;
    use sensor_log::{Log, ReadOptions};

    fn real() -> PathBuf {
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../fixtures/real")
    }

    fn ilc_walk() -> PathBuf {
        real().join("ilc-site1-F1/path_data_files/5dd9e7abc5b77e0006b1732d.txt")
    }

    fn ipin_log() -> PathBuf {
        real().join("ipin2023-floor0/IPIN2023_T3_TrainingTrial01_repetition01_first100s.txt")
    }

    /// The log of `path` as read after `p`.
    fn read_after(path: &Path, format: Format, p: &Perturbation) -> (Log, RewriteCounts) {
        let text = std::fs::read_to_string(path).unwrap();
        let (out, counts) = perturb_text(format, &text, p, "x.txt").unwrap();
        let dir = tempfile::tempdir().unwrap();
        let f = dir.path().join("x.txt");
        std::fs::write(&f, out).unwrap();
        (
            Log::open(&f, format, ReadOptions::default()).unwrap(),
            counts,
        )
    }

    fn close(a: [f64; 3], b: [f64; 3]) -> bool {
        a.iter().zip(&b).all(|(x, y)| (x - y).abs() < 1e-6)
    }

    #[test]
    fn names_are_unique_and_none_is_first() {
        let all = Perturbation::all();
        assert_eq!(all[0].0, "none");
        let mut names: Vec<&String> = all.iter().map(|p| &p.0).collect();
        names.sort();
        names.dedup();
        assert_eq!(names.len(), all.len());
        assert!(all.iter().any(|p| p.0 == "mag-offset-x+20uT"), "{all:?}");
        assert!(all.iter().any(|p| p.0 == "gyro-bias-z+0.5dps"), "{all:?}");
        assert!(all.iter().any(|p| p.0 == "rotate-z90deg"), "{all:?}");
    }

    #[test]
    fn none_keeps_every_byte() {
        for (path, format) in [(ilc_walk(), Format::Ilc), (ipin_log(), Format::Gsd)] {
            let text = std::fs::read_to_string(&path).unwrap();
            let (out, c) = perturb_text(format, &text, &Perturbation::None, "x").unwrap();
            assert_eq!(out, text);
            assert_eq!((c.changed, c.dropped), (0, 0));
        }
    }

    #[test]
    fn value_perturbations_do_what_they_say() {
        for (path, format) in [(ilc_walk(), Format::Ilc), (ipin_log(), Format::Gsd)] {
            let orig = Log::open(&path, format, ReadOptions::default()).unwrap();
            let (off, _) = read_after(&path, format, &Perturbation::MagOffset([20.0, 0.0, 0.0]));
            let (rot, _) = read_after(&path, format, &Perturbation::Rotate { axis: 2, deg: 90.0 });
            let (gb, _) = read_after(&path, format, &Perturbation::GyroBias([0.0, 0.0, 0.01]));
            let (ao, _) = read_after(&path, format, &Perturbation::AccelOffset([0.15, 0.0, 0.0]));
            assert_eq!(off.mag.len(), orig.mag.len());
            for (a, b) in orig.mag.iter().zip(&off.mag) {
                let m = a.field_ut;
                assert!(close(b.field_ut, [m[0] + 20.0, m[1], m[2]]));
                assert_eq!(a.t_s, b.t_s);
            }
            // 90° about z: x' = y, y' = -x for every vector.
            for (a, b) in orig.gyro.iter().zip(&rot.gyro) {
                assert!(close(b.xyz, [a.xyz[1], -a.xyz[0], a.xyz[2]]));
            }
            for (a, b) in orig.mag.iter().zip(&rot.mag) {
                let m = a.field_ut;
                assert!(close(b.field_ut, [m[1], -m[0], m[2]]));
            }
            for (a, b) in orig.gyro.iter().zip(&gb.gyro) {
                assert!(close(b.xyz, [a.xyz[0], a.xyz[1], a.xyz[2] + 0.01]));
            }
            for (a, b) in orig.accel.iter().zip(&ao.accel) {
                assert!(close(b.xyz, [a.xyz[0] + 0.15, a.xyz[1], a.xyz[2]]));
            }
            // The truth is untouched.
            assert_eq!(orig.positions.len(), rot.positions.len());
            for (a, b) in orig.positions.iter().zip(&rot.positions) {
                assert_eq!(format!("{a:?}"), format!("{b:?}"));
            }
        }
    }

    #[test]
    fn time_perturbations_do_what_they_say() {
        for (path, format) in [(ilc_walk(), Format::Ilc), (ipin_log(), Format::Gsd)] {
            let orig = Log::open(&path, format, ReadOptions::default()).unwrap();
            let rate =
                |v: &[ins_pdr::Vec3Sample]| (v.len() - 1) as f64 / (v[v.len() - 1].t_s - v[0].t_s);
            let (slow, c) = read_after(&path, format, &Perturbation::ImuRate(25.0));
            assert!(c.dropped > 0);
            assert!(
                rate(&slow.gyro) < 25.2 && rate(&slow.accel) < 25.2,
                "{}",
                rate(&slow.gyro)
            );
            assert!(rate(&orig.gyro) > 45.0);
            assert_eq!(slow.mag.len(), orig.mag.len());
            let (gap, c) = read_after(
                &path,
                format,
                &Perturbation::ImuGap {
                    len_s: 2.0,
                    start_percent: GAP_START_PERCENT,
                },
            );
            assert!(c.dropped > 0);
            let longest = |v: &[ins_pdr::Vec3Sample]| {
                v.windows(2)
                    .map(|w| w[1].t_s - w[0].t_s)
                    .fold(0.0, f64::max)
            };
            assert!(
                (longest(&gap.gyro) - 2.0).abs() < 0.1,
                "{}",
                longest(&gap.gyro)
            );
            assert!(longest(&orig.gyro) < 0.5);
            // The extra placements: the same gap, earlier and later.
            let start = |v: &[ins_pdr::Vec3Sample]| {
                v.windows(2)
                    .max_by(|a, b| (a[1].t_s - a[0].t_s).total_cmp(&(b[1].t_s - b[0].t_s)))
                    .map_or(f64::NAN, |w| w[0].t_s)
            };
            let mut starts = vec![];
            for (name, p) in Perturbation::extra() {
                let (g, c) = read_after(&path, format, &p);
                assert!(c.dropped > 0, "{name}");
                assert!((longest(&g.gyro) - 2.0).abs() < 0.1, "{name}");
                starts.push(start(&g.gyro));
            }
            assert!(
                starts[0] < start(&gap.gyro) && start(&gap.gyro) < starts[1],
                "{starts:?}"
            );
            let (sgap, c) = read_after(&path, format, &Perturbation::SensorGap(2.0));
            assert!(c.dropped > 0);
            let longest_mag = |v: &[ins_pdr::MagSample]| {
                v.windows(2)
                    .map(|w| w[1].t_s - w[0].t_s)
                    .fold(0.0, f64::max)
            };
            for v in [&sgap.gyro, &sgap.accel] {
                assert!((longest(v) - 2.0).abs() < 0.1, "{}", longest(v));
            }
            assert!((longest_mag(&sgap.mag) - 2.0).abs() < 0.1);
            assert!(longest_mag(&gap.mag) < 0.5);
            let clip = Perturbation::GyroClip {
                rad_s: 0.5,
                len_s: 3.0,
            };
            let (clipped, c) = read_after(&path, format, &clip);
            assert!(c.changed > 0 && c.dropped == 0);
            assert_eq!(clipped.gyro.len(), orig.gyro.len());
            assert_eq!(clipped.accel.len(), orig.accel.len());
            // Only the gyro, only within 3 s, only rates past the rail, set to it; the
            // rail reached (the walker turns or sways faster somewhere in 3 s).
            let mut at_rail = 0;
            let (mut t_lo, mut t_hi) = (f64::INFINITY, f64::NEG_INFINITY);
            for (a, b) in orig.gyro.iter().zip(&clipped.gyro) {
                assert_eq!(a.t_s, b.t_s);
                for k in 0..3 {
                    if a.xyz[k] != b.xyz[k] {
                        assert_eq!(b.xyz[k].abs(), 0.5);
                        assert!(a.xyz[k].abs() > 0.5);
                        at_rail += 1;
                        t_lo = t_lo.min(a.t_s);
                        t_hi = t_hi.max(a.t_s);
                    }
                }
            }
            assert!(at_rail > 0);
            assert!(t_hi - t_lo <= 3.0, "{t_lo} {t_hi}");
            for (a, b) in orig.accel.iter().zip(&clipped.accel) {
                assert_eq!(a.xyz, b.xyz);
            }
            let (jit, c) = read_after(&path, format, &Perturbation::Jitter(0.005));
            assert!(c.changed > 0);
            assert_eq!(jit.gyro.len(), orig.gyro.len());
            let mut moved = 0;
            let mut a: Vec<f64> = orig.gyro.iter().map(|s| s.t_s).collect();
            let mut b: Vec<f64> = jit.gyro.iter().map(|s| s.t_s).collect();
            a.sort_by(f64::total_cmp);
            b.sort_by(f64::total_cmp);
            for (x, y) in a.iter().zip(&b) {
                assert!((x - y).abs() <= 0.0051 + 0.011, "{x} {y}");
                moved += usize::from(x != y);
            }
            assert!(moved > a.len() / 2);
        }
    }

    /// The whole task on the committed ILC walks as a one-floor data tree (6 walks, 5
    /// folds), in process, two perturbations: runs, writes the JSON, leaves nothing behind.
    #[test]
    fn runs_on_the_committed_walks() {
        let root = tempfile::tempdir().unwrap();
        let floor = root.path().join("data/ilc-site1/F1/path_data_files");
        std::fs::create_dir_all(&floor).unwrap();
        let src = real().join("ilc-site1-F1/path_data_files");
        for e in std::fs::read_dir(&src).unwrap() {
            let p = e.unwrap().path();
            std::fs::copy(&p, floor.join(p.file_name().unwrap())).unwrap();
        }
        let json = root.path().join("rf.json");
        let args = RealFaultsArgs {
            data: root.path().join("data"),
            config: None,
            only: vec!["rotate-z90deg".into(), "imu-gap-2s".into()],
            json: Some(json.clone()),
            folds: vec![FoldFamily::Ilc],
            jobs: 2,
            magloc: None,
            in_process: true,
            keep: false,
        };
        run(root.path(), args).unwrap();
        let v = crate::eval_shared::read_json(&json).unwrap();
        let rows = v["rows"].as_array().unwrap();
        let names: Vec<&str> = rows
            .iter()
            .map(|r| r["perturbation"].as_str().unwrap())
            .collect();
        assert_eq!(names, ["none", "rotate-z90deg", "imu-gap-2s"]);
        for r in rows {
            // The 2 s gap leaves fold k=1's only test walk (about 3 s long) 40 IMU samples
            // in its first second: no position, which `magloc` refuses (session 19; before,
            // the walk was counted, scored on nothing), so that fold fails and 5 walks are
            // left.
            let (failed, walks) = if r["perturbation"] == "imu-gap-2s" {
                (1, 5)
            } else {
                (0, 6)
            };
            let f = r["failed"].as_array().unwrap();
            assert_eq!(f.len(), failed, "{r}");
            assert!(
                f.iter().all(|f| f.as_str().unwrap().starts_with("k=1:")),
                "{r}"
            );
            assert_eq!(r["stats"]["walks"].as_u64(), Some(walks), "{r}");
            assert!(r["stats"]["ins_mean_m"].as_f64().unwrap().is_finite());
        }
        assert!(rows[2]["rewrite"]["dropped"].as_u64().unwrap() > 0);
        // The perturbed copies are removed.
        assert!(!root
            .path()
            .join("target/real-faults")
            .join(std::process::id().to_string())
            .exists());
    }
}

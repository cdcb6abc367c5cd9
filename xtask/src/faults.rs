//! `cargo xtask faults`: sensor and map faults injected into the synthetic buildings'
//! test walks, run through the real pipeline (`magloc::pipeline::run_test`, i.e.
//! `fusion::run`), measured against the fault-free run of the same walk.
//!
//! Each test walk of `fixtures/synthetic/{A,B,C}` is read with the project's reader,
//! then the fault is applied to its samples (or to the map) from 40 % of the walk's
//! duration on. Errors are the closed-loop (`mm_ins`) horizontal errors at the dense
//! truth instants: *before* the fault, *during* it, *after* it; *recovery* is the
//! distance walked after the fault until the error is back within [`RECOVERY_TOL_M`] of
//! the fault-free run's error at the same instant and stays there to the end of the
//! walk. A closed-loop match is false when it lands more than `FALSE_ACCEPT_M` (3 m)
//! from the truth; "gated" counts the false matches that the matcher accepted and the
//! EKF's Mahalanobis gate refused.
//!
//! With `--results FILE`, the table replaces the text between `<!-- faults:begin -->` and
//! `<!-- faults:end -->` in FILE (docs/results.md).

use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};
use clap::Args;
use fusion::metrics::{track_position_at, TrackPoint, FALSE_ACCEPT_M};
use fusion::{InputReport, Solution, Trajectory};
use mag_map::{MagMap, SUPPORT_UNCOVERED};
use magloc::dataset::{load_walk, MagCalibrations};
use magloc::pipeline::{build_survey_map, run_test_with, PipelineConfig};
use magloc::progress::Progress;
use sensor_log::{Format, ReadOptions};

/// The error after a fault counts as back to the fault-free level when it is at most
/// this much above the fault-free run's error at the same instant, metres.
pub const RECOVERY_TOL_M: f64 = 1.0;

/// Start of every fault, as a fraction of the walk's truth duration.
const FAULT_START_FRACTION: f64 = 0.4;

/// Options of `cargo xtask faults`.
#[derive(Debug, Args)]
pub struct FaultsArgs {
    /// The synthetic fixtures.
    #[arg(long, default_value = "fixtures/synthetic")]
    fixtures: PathBuf,
    /// Buildings to run.
    #[arg(long, value_delimiter = ',', default_value = "A,B,C")]
    buildings: Vec<String>,
    /// Only these faults (names as in the table).
    #[arg(long, value_delimiter = ',')]
    only: Vec<String>,
    /// Replace the fault table between the markers in this file (docs/results.md).
    #[arg(long)]
    results: Option<PathBuf>,
    /// Write every run's figures as JSON here.
    #[arg(long)]
    json: Option<PathBuf>,
    /// Pipeline configuration (TOML or JSON, as `magloc --config`); default: the
    /// defaults.
    #[arg(long)]
    config: Option<PathBuf>,
    /// Write every faulty run's closed-loop match attempts here, one CSV per fault and
    /// walk (time, outcome, matched and predicted position, truth, filter error), for
    /// diagnosis.
    #[arg(long)]
    events: Option<PathBuf>,
}

/// One fault.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Fault {
    ImuGap(f64),
    MagGap(f64),
    NonFinite { nan: bool },
    DuplicateTimestamps,
    ReversedTimestamps,
    ClockJump(f64),
    SaturatedImu,
    SaturatedMag,
    MagDisturbance { amplitude_ut: f64, width_m: f64 },
    MapHole { length_s: f64, radius_m: f64 },
    WrongMap,
}

/// The faults `--only` names (all of them when it is empty); a name that is not a fault is
/// an error listing the names, rather than a run of the others.
fn select_faults(only: &[String]) -> Result<Vec<Fault>> {
    let all = Fault::all();
    let known: Vec<String> = all.iter().map(Fault::name).collect();
    if let Some(o) = only.iter().find(|o| !known.contains(o)) {
        bail!("--only {o}: no such fault (one of {})", known.join(", "));
    }
    Ok(all
        .into_iter()
        .filter(|f| only.is_empty() || only.contains(&f.name()))
        .collect())
}

impl Fault {
    fn all() -> Vec<Fault> {
        vec![
            Fault::ImuGap(1.0),
            Fault::ImuGap(5.0),
            Fault::MagGap(1.0),
            Fault::MagGap(5.0),
            Fault::NonFinite { nan: true },
            Fault::NonFinite { nan: false },
            Fault::DuplicateTimestamps,
            Fault::ReversedTimestamps,
            Fault::ClockJump(10.0),
            Fault::ClockJump(-2.0),
            Fault::SaturatedImu,
            Fault::SaturatedMag,
            Fault::MagDisturbance {
                amplitude_ut: 5.0,
                width_m: 2.0,
            },
            Fault::MapHole {
                length_s: 15.0,
                radius_m: 2.0,
            },
            Fault::WrongMap,
        ]
    }

    fn name(&self) -> String {
        match self {
            Fault::ImuGap(d) => format!("imu-gap-{d}s"),
            Fault::MagGap(d) => format!("mag-gap-{d}s"),
            Fault::NonFinite { nan: true } => "nan".into(),
            Fault::NonFinite { nan: false } => "inf".into(),
            Fault::DuplicateTimestamps => "duplicate-timestamps".into(),
            Fault::ReversedTimestamps => "reversed-timestamps".into(),
            Fault::ClockJump(j) if *j >= 0.0 => format!("clock-jump+{j}s"),
            Fault::ClockJump(j) => format!("clock-jump{j}s"),
            Fault::SaturatedImu => "saturated-imu".into(),
            Fault::SaturatedMag => "saturated-mag".into(),
            Fault::MagDisturbance { amplitude_ut, .. } => {
                format!("mag-disturbance-{amplitude_ut}uT")
            }
            Fault::MapHole { .. } => "map-hole".into(),
            Fault::WrongMap => "wrong-map".into(),
        }
    }

    fn description(&self) -> String {
        match self {
            Fault::ImuGap(d) => format!("no gyro/accel samples for {d} s"),
            Fault::MagGap(d) => format!("no magnetometer samples for {d} s"),
            Fault::NonFinite { nan: true } => {
                "2 s: every 2nd IMU sample has a NaN gyro x, every 2nd magnetometer sample a NaN z".into()
            }
            Fault::NonFinite { nan: false } => {
                "2 s: every 2nd IMU sample has accel z = +inf, every 2nd magnetometer sample x = -inf".into()
            }
            Fault::DuplicateTimestamps => {
                "2 s: every 2nd sample of both streams repeats the previous sample's time".into()
            }
            Fault::ReversedTimestamps => {
                "2 s: consecutive pairs of samples of both streams arrive swapped (time goes back)".into()
            }
            Fault::ClockJump(j) => format!("from the fault on, every time stamp {j:+} s (both streams)"),
            Fault::SaturatedImu => {
                "3 s: accelerometer clipped at ±1.2 g per axis, gyroscope at ±0.5 rad/s".into()
            }
            Fault::SaturatedMag => "2 s: magnetometer pinned at full scale (±4912 µT per axis)".into(),
            Fault::MagDisturbance {
                amplitude_ut,
                width_m,
            } => format!(
                "a moving metal object: {amplitude_ut} µT raised-cosine bump over {width_m} m of the walk (not in the map)"
            ),
            Fault::MapHole { length_s, radius_m } => format!(
                "map nodes within {radius_m} m of {length_s} s of the walk set uncovered; the fault lasts until the walker last leaves the hole"
            ),
            Fault::WrongMap => {
                "the whole walk on another building's map laid over this one's origin".into()
            }
        }
    }
}

/// Figures of one faulty run of one walk.
#[derive(Debug, Clone, serde::Serialize)]
struct RunFigures {
    fault: String,
    walk: String,
    completed: bool,
    failure: Option<String>,
    fault_start_s: f64,
    fault_end_s: f64,
    inputs: InputReport,
    /// Squared errors summed and counted, (before, during, after), fault run.
    sq: [(f64, usize); 3],
    /// The fault-free run's, same intervals.
    sq_clean: [(f64, usize); 3],
    recovery_m: Option<f64>,
    accepted: usize,
    false_accepts: usize,
    wrong_matcher_accepts: usize,
    wrong_gated: usize,
    /// Closed-loop match outcomes from the fault start on: "accepted", "gate" or the
    /// matcher's rejection.
    outcomes_after_start: std::collections::BTreeMap<String, usize>,
    /// INS-alone RMS error after the fault, m.
    ins_after_m: Option<f64>,
    /// Distance walked after the fault's end, m.
    after_m: f64,
}

/// Runs the task.
pub fn run(root: &Path, args: FaultsArgs) -> Result<()> {
    let fixtures = if args.fixtures.is_relative() {
        root.join(&args.fixtures)
    } else {
        args.fixtures.clone()
    };
    let config = match &args.config {
        Some(p) => PipelineConfig::from_path(p)?,
        None => PipelineConfig::default(),
    };
    let opts = ReadOptions::default();
    let calibrations =
        MagCalibrations::from_logs(&[fixtures.join("calibration")], Format::Csv, &opts)?;
    let faults = select_faults(&args.only)?;
    // Maps first: the wrong-map fault needs another building's.
    let mut maps = Vec::new();
    // The maps of the horizontal field's direction (`field_heading` on only).
    let mut dirs = Vec::new();
    // The surveys, for each test walk's configuration (`SurveyMap::config_for`: the
    // survey's per-phone step settings when an option asks for them).
    let mut surveys = Vec::new();
    for b in &args.buildings {
        let dir = fixtures.join(b);
        let survey = logs(&dir, "survey")?;
        let m = build_survey_map(
            &survey,
            Format::Csv,
            &opts,
            &calibrations,
            &config,
            &Progress::new(false),
        )
        .with_context(|| format!("building {b}: map"))?;
        maps.push(m.map.clone());
        dirs.push(m.direction.clone());
        surveys.push(m);
    }
    let mut figures: Vec<RunFigures> = Vec::new();
    for (bi, b) in args.buildings.iter().enumerate() {
        let dir = fixtures.join(b);
        let map = &maps[bi];
        let other = &maps[(bi + 1) % maps.len()];
        let own_dir = dirs[bi].as_ref();
        // The wrong map's direction map, placed as the wrong map is.
        let other_dir = match (&dirs[(bi + 1) % maps.len()], own_dir) {
            (Some(d), Some(own)) => Some(relocated(d, own)?),
            _ => None,
        };
        for path in logs(&dir, "test")? {
            let walk = load_walk(&path, Format::Csv, &opts)?;
            let name = format!("{b}/{}", walk.name);
            let config = surveys[bi].config_for(&walk, &config);
            let clean = run_test_with(walk.clone(), map, own_dir, &calibrations, &config)
                .with_context(|| format!("{name}: fault-free run"))?;
            let t0 = walk.truth.first().map_or(0.0, |p| p.t_s);
            let t1 = walk.truth.last().map_or(0.0, |p| p.t_s);
            let ta = t0 + FAULT_START_FRACTION * (t1 - t0);
            let clean_err = errors(&clean.trajectory, &walk.truth);
            for fault in &faults {
                eprintln!("{name}: {}", fault.name());
                let mut w = walk.clone();
                let mut fault_map = None;
                let mut time_shift = None;
                let tb = match *fault {
                    Fault::ImuGap(d) => {
                        w.imu.retain(|s| !(s.t_s >= ta && s.t_s < ta + d));
                        ta + d
                    }
                    Fault::MagGap(d) => {
                        w.mag.retain(|s| !(s.t_s >= ta && s.t_s < ta + d));
                        ta + d
                    }
                    Fault::NonFinite { nan } => {
                        let (bad_g, bad_m) = if nan {
                            (f64::NAN, f64::NAN)
                        } else {
                            (f64::INFINITY, f64::NEG_INFINITY)
                        };
                        for (k, s) in in_window(&mut w.imu, |s| s.t_s, ta, ta + 2.0) {
                            if k % 2 == 1 {
                                if nan {
                                    s.gyro_rad_s[0] = bad_g;
                                } else {
                                    s.accel_m_s2[2] = bad_g;
                                }
                            }
                        }
                        for (k, s) in in_window(&mut w.mag, |s| s.t_s, ta, ta + 2.0) {
                            if k % 2 == 1 {
                                s.field_ut[if nan { 2 } else { 0 }] = bad_m;
                            }
                        }
                        ta + 2.0
                    }
                    Fault::DuplicateTimestamps => {
                        duplicate_times(&mut w.imu, |s| &mut s.t_s, ta, ta + 2.0);
                        duplicate_times(&mut w.mag, |s| &mut s.t_s, ta, ta + 2.0);
                        ta + 2.0
                    }
                    Fault::ReversedTimestamps => {
                        swap_pairs(&mut w.imu, |s| s.t_s, ta, ta + 2.0);
                        swap_pairs(&mut w.mag, |s| s.t_s, ta, ta + 2.0);
                        ta + 2.0
                    }
                    Fault::ClockJump(j) => {
                        for s in w.imu.iter_mut().filter(|s| s.t_s >= ta) {
                            s.t_s += j;
                        }
                        for s in w.mag.iter_mut().filter(|s| s.t_s >= ta) {
                            s.t_s += j;
                        }
                        // Forward: the track's times after the jump are mapped back to
                        // true time for the errors. Back: the navigator re-bases the
                        // stream itself (its output times are true times).
                        if j > 0.0 {
                            time_shift = Some((ta, j));
                        }
                        ta + 1.0
                    }
                    Fault::SaturatedImu => {
                        let a_max = 1.2 * 9.80665;
                        for (_, s) in in_window(&mut w.imu, |s| s.t_s, ta, ta + 3.0) {
                            for v in &mut s.accel_m_s2 {
                                *v = v.clamp(-a_max, a_max);
                            }
                            for v in &mut s.gyro_rad_s {
                                *v = v.clamp(-0.5, 0.5);
                            }
                        }
                        ta + 3.0
                    }
                    Fault::SaturatedMag => {
                        for (_, s) in in_window(&mut w.mag, |s| s.t_s, ta, ta + 2.0) {
                            for v in &mut s.field_ut {
                                *v = 4912.0f64.copysign(*v);
                            }
                        }
                        ta + 2.0
                    }
                    Fault::MagDisturbance {
                        amplitude_ut,
                        width_m,
                    } => {
                        // Centred 1 m after the walker reaches the fault start.
                        let s0 = distance_at(&w.truth, ta) + 0.5 * width_m;
                        let mut t_end = ta;
                        let dir = [0.0, 0.6, -0.8];
                        let truth = w.truth.clone();
                        for m in &mut w.mag {
                            let u = (distance_at(&truth, m.t_s) - s0) / width_m;
                            if u.abs() < 0.5 {
                                let bump = amplitude_ut
                                    * 0.5
                                    * (1.0 + (2.0 * std::f64::consts::PI * u).cos());
                                for (v, d) in m.field_ut.iter_mut().zip(dir) {
                                    *v += bump * d;
                                }
                                t_end = t_end.max(m.t_s);
                            }
                        }
                        t_end
                    }
                    Fault::MapHole { length_s, radius_m } => {
                        let mut m = map.clone();
                        let pts: Vec<TrackPoint> = w
                            .truth
                            .iter()
                            .filter(|p| p.t_s >= ta && p.t_s <= ta + length_s)
                            .copied()
                            .collect();
                        punch_hole(&mut m, &pts, radius_m);
                        // The hole is in the map, not in the walk: the fault lasts until
                        // the walker leaves it for the last time (later passes through
                        // the same corridors fall in it again).
                        let last_in_hole_s = w
                            .truth
                            .iter()
                            .filter(|p| {
                                m.sample(p.x_m, p.y_m).is_none()
                                    && map.sample(p.x_m, p.y_m).is_some()
                            })
                            .map(|p| p.t_s)
                            .fold(ta + length_s, f64::max);
                        fault_map = Some(m);
                        last_in_hole_s
                    }
                    Fault::WrongMap => {
                        fault_map = Some(relocated(other, map)?);
                        t1
                    }
                };
                let (ta_f, tb_f) = if *fault == Fault::WrongMap {
                    (t0, t1)
                } else {
                    (ta, tb)
                };
                let use_map = fault_map.as_ref().unwrap_or(map);
                let use_dir = if *fault == Fault::WrongMap {
                    other_dir.as_ref()
                } else {
                    own_dir
                };
                let mut fig = RunFigures {
                    fault: fault.name(),
                    walk: name.clone(),
                    completed: false,
                    failure: None,
                    fault_start_s: ta_f,
                    fault_end_s: tb_f,
                    inputs: InputReport::default(),
                    sq: [(0.0, 0); 3],
                    sq_clean: split(&clean_err, ta_f, tb_f),
                    recovery_m: None,
                    accepted: 0,
                    false_accepts: 0,
                    wrong_matcher_accepts: 0,
                    wrong_gated: 0,
                    outcomes_after_start: Default::default(),
                    ins_after_m: None,
                    after_m: distance_at(&walk.truth, f64::INFINITY)
                        - distance_at(&walk.truth, tb_f),
                };
                match run_test_with(w, use_map, use_dir, &calibrations, &config) {
                    Ok(r) => {
                        let mut traj = r.trajectory;
                        if let Some((at, j)) = time_shift {
                            unshift(&mut traj, at, j);
                        }
                        let err = errors(&traj, &walk.truth);
                        fig.completed = true;
                        fig.inputs = traj.inputs;
                        fig.sq = split(&err, ta_f, tb_f);
                        fig.recovery_m = recovery(&err, &clean_err, &walk.truth, tb_f);
                        count_matches(&traj, &walk.truth, &mut fig);
                        if let Some(dir) = &args.events {
                            write_events(dir, &fig, &traj, &walk.truth)?;
                        }
                        let ins_only = Trajectory {
                            mm_ins: traj.ins.clone(),
                            ..Trajectory::default()
                        };
                        let e = split(&errors(&ins_only, &walk.truth), ta_f, tb_f)[2];
                        fig.ins_after_m = (e.1 > 0).then(|| (e.0 / e.1 as f64).sqrt());
                    }
                    Err(e) => fig.failure = Some(format!("{e:#}")),
                }
                figures.push(fig);
            }
        }
    }
    let table = table(&faults, &figures, config.navigator.sequence.window_length_m);
    print!("{table}");
    if let Some(p) = &args.json {
        std::fs::write(p, serde_json::to_string_pretty(&figures)?)
            .with_context(|| format!("{}: cannot write", p.display()))?;
    }
    if let Some(p) = &args.results {
        let p = if p.is_relative() {
            root.join(p)
        } else {
            p.clone()
        };
        replace_between_markers(&p, &table)?;
        println!("table written to {}", p.display());
    }
    let failed: Vec<String> = figures
        .iter()
        .filter(|f| !f.completed)
        .map(|f| {
            format!(
                "{} {}: {}",
                f.fault,
                f.walk,
                f.failure.as_deref().unwrap_or("")
            )
        })
        .collect();
    if !failed.is_empty() {
        bail!("runs that did not complete:\n{}", failed.join("\n"));
    }
    Ok(())
}

fn logs(dir: &Path, prefix: &str) -> Result<Vec<PathBuf>> {
    let v = magloc::demo::logs_with_prefix(dir, prefix)?;
    if v.is_empty() {
        bail!("{}: no {prefix}-*.csv logs", dir.display());
    }
    Ok(v)
}

/// Samples with time in `[a, b)`, numbered from 0.
fn in_window<T>(
    v: &mut [T],
    t: impl Fn(&T) -> f64,
    a: f64,
    b: f64,
) -> impl Iterator<Item = (usize, &mut T)> {
    v.iter_mut()
        .filter(move |s| t(s) >= a && t(s) < b)
        .enumerate()
}

fn duplicate_times<T>(v: &mut [T], mut t: impl FnMut(&mut T) -> &mut f64, a: f64, b: f64) {
    for k in 1..v.len() {
        let prev = *t(&mut v[k - 1]);
        let cur = t(&mut v[k]);
        if *cur >= a && *cur < b && k % 2 == 1 {
            *cur = prev;
        }
    }
}

fn swap_pairs<T>(v: &mut [T], t: impl Fn(&T) -> f64, a: f64, b: f64) {
    let mut k = 0;
    while k + 1 < v.len() {
        if t(&v[k]) >= a && t(&v[k + 1]) < b {
            v.swap(k, k + 1);
            k += 2;
        } else {
            k += 1;
        }
    }
}

/// Distance along the truth polyline at time `t_s`, metres.
fn distance_at(truth: &[TrackPoint], t_s: f64) -> f64 {
    let mut d = 0.0;
    for w in truth.windows(2) {
        let seg = (w[1].x_m - w[0].x_m).hypot(w[1].y_m - w[0].y_m);
        if t_s >= w[1].t_s {
            d += seg;
        } else {
            if t_s > w[0].t_s {
                d += seg * (t_s - w[0].t_s) / (w[1].t_s - w[0].t_s);
            }
            break;
        }
    }
    d
}

fn punch_hole(map: &mut MagMap, pts: &[TrackPoint], radius_m: f64) {
    let r = map.resolution_m();
    let n = (radius_m / r).ceil() as i64;
    for p in pts {
        let ci = ((p.x_m - map.origin_x_m()) / r).round() as i64;
        let cj = ((p.y_m - map.origin_y_m()) / r).round() as i64;
        for j in (cj - n)..=(cj + n) {
            for i in (ci - n)..=(ci + n) {
                if i < 0 || j < 0 {
                    continue;
                }
                let (x, y) = map.node_position(i as usize, j as usize);
                if (x - p.x_m).hypot(y - p.y_m) <= radius_m {
                    map.set_node(i as usize, j as usize, [f32::NAN; 2], SUPPORT_UNCOVERED);
                }
            }
        }
    }
}

/// `other`'s values laid out from `own`'s origin.
fn relocated(other: &MagMap, own: &MagMap) -> Result<MagMap> {
    Ok(MagMap::from_parts(
        own.origin_x_m(),
        own.origin_y_m(),
        other.resolution_m(),
        other.width(),
        other.height(),
        other.values_ut().to_vec(),
        other.support().to_vec(),
    )?)
}

/// Times of a run whose clock jumped by `j` s at `at` back to true time.
fn unshift(traj: &mut Trajectory, at: f64, j: f64) {
    let fix = |t: &mut f64| {
        if *t > at {
            *t -= j;
        }
    };
    for track in [&mut traj.ins, &mut traj.mm, &mut traj.mm_ins] {
        for p in track.iter_mut() {
            fix(&mut p.t_s);
        }
    }
    for e in &mut traj.events {
        fix(&mut e.t_s);
    }
}

/// Closed-loop errors at the truth instants (first one excluded): (t, error).
fn errors(traj: &Trajectory, truth: &[TrackPoint]) -> Vec<(f64, f64)> {
    truth
        .iter()
        .skip(1)
        .filter_map(|t| {
            let p = track_position_at(&traj.mm_ins, t.t_s)?;
            Some((t.t_s, (p[0] - t.x_m).hypot(p[1] - t.y_m)))
        })
        .collect()
}

fn split(err: &[(f64, f64)], a: f64, b: f64) -> [(f64, usize); 3] {
    let mut out = [(0.0, 0); 3];
    for &(t, e) in err {
        let k = if t < a {
            0
        } else if t <= b {
            1
        } else {
            2
        };
        out[k].0 += e * e;
        out[k].1 += 1;
    }
    out
}

/// Distance walked after `tb` until the error stays within [`RECOVERY_TOL_M`] of the
/// clean run's to the end; `None` if it never does.
fn recovery(
    err: &[(f64, f64)],
    clean: &[(f64, f64)],
    truth: &[TrackPoint],
    tb: f64,
) -> Option<f64> {
    let clean_at = |t: f64| {
        clean
            .binary_search_by(|p| p.0.total_cmp(&t))
            .ok()
            .map(|i| clean[i].1)
    };
    let after: Vec<(f64, bool)> = err
        .iter()
        .filter(|p| p.0 > tb)
        .map(|&(t, e)| (t, clean_at(t).is_some_and(|c| e <= c + RECOVERY_TOL_M)))
        .collect();
    if after.is_empty() {
        return None;
    }
    // The last instant that is not within tolerance; recovered just after it.
    match after.iter().rposition(|p| !p.1) {
        None => Some(0.0),
        Some(i) if i + 1 < after.len() => {
            Some(distance_at(truth, after[i + 1].0) - distance_at(truth, tb))
        }
        Some(_) => None,
    }
}

fn count_matches(traj: &Trajectory, truth: &[TrackPoint], fig: &mut RunFigures) {
    for e in traj.events.iter().filter(|e| e.solution == Solution::MmIns) {
        if e.t_s >= fig.fault_start_s {
            let key = match (e.accepted, e.gated, e.reject) {
                (true, _, _) => "accepted".to_string(),
                (_, true, _) => "gate".to_string(),
                (_, _, Some(r)) => format!("{r:?}"),
                _ => "other".to_string(),
            };
            *fig.outcomes_after_start.entry(key).or_insert(0) += 1;
        }
        let wrong = track_position_at(truth, e.t_s).is_some_and(|t| {
            (e.position_m[0] - t[0]).hypot(e.position_m[1] - t[1]) > FALSE_ACCEPT_M
        });
        if e.accepted {
            fig.accepted += 1;
            if wrong {
                fig.false_accepts += 1;
            }
        }
        if e.reject.is_none() && wrong {
            fig.wrong_matcher_accepts += 1;
            if e.gated {
                fig.wrong_gated += 1;
            }
        }
    }
}

/// One CSV of the closed-loop match attempts of one faulty run (`--events`).
fn write_events(
    dir: &Path,
    fig: &RunFigures,
    traj: &Trajectory,
    truth: &[TrackPoint],
) -> Result<()> {
    use std::fmt::Write as _;
    std::fs::create_dir_all(dir).with_context(|| format!("{}: cannot create", dir.display()))?;
    let mut s = String::from(
        "t_s,outcome,recovered,x_m,y_m,predicted_x_m,predicted_y_m,truth_x_m,truth_y_m,match_error_m,predicted_error_m\n",
    );
    for e in traj.events.iter().filter(|e| e.solution == Solution::MmIns) {
        let outcome = match (e.accepted, e.gated, e.reject) {
            (true, _, _) => "accepted".to_string(),
            (_, true, _) => "gate".to_string(),
            (_, _, Some(r)) => format!("{r:?}"),
            _ => "other".to_string(),
        };
        let t = track_position_at(truth, e.t_s).unwrap_or([f64::NAN; 2]);
        let err = |p: [f64; 2]| (p[0] - t[0]).hypot(p[1] - t[1]);
        let _ = writeln!(
            s,
            "{:.2},{outcome},{},{:.2},{:.2},{:.2},{:.2},{:.2},{:.2},{:.2},{:.2}",
            e.t_s,
            e.recovered,
            e.position_m[0],
            e.position_m[1],
            e.predicted_m[0],
            e.predicted_m[1],
            t[0],
            t[1],
            err(e.position_m),
            err(e.predicted_m)
        );
    }
    let name = format!("{}-{}.csv", fig.fault, fig.walk.replace(['/', '.'], "_"));
    let p = dir.join(name);
    std::fs::write(&p, s).with_context(|| format!("{}: cannot write", p.display()))
}

fn rms(v: (f64, usize)) -> String {
    if v.1 == 0 {
        "-".into()
    } else {
        format!("{:.2}", (v.0 / v.1 as f64).sqrt())
    }
}

fn table(faults: &[Fault], figs: &[RunFigures], window_m: f64) -> String {
    let walks = figs
        .iter()
        .map(|f| f.walk.as_str())
        .collect::<std::collections::BTreeSet<_>>();
    let mut s = format!(
        "Closed-loop (MM/INS) RMS error, m, pooled over {} test walks ({}); fault from 40 % of each walk. \
         \"clean\" = the same instants of the fault-free run. Recovery: distance walked after the fault until \
         the error stays within {RECOVERY_TOL_M} m of the fault-free run's (worst walk; \"never\" = not by the end). \
         False accept: an accepted closed-loop match > {FALSE_ACCEPT_M} m from the truth; gated: false matches \
         the matcher passed and the EKF gate refused.\n\n",
        walks.len(),
        walks.into_iter().collect::<Vec<_>>().join(", ")
    );
    s += "| fault | completed | skipped samples | gaps seen | before (clean) | during (clean) | after (clean) | recovery m | accepted | false accepts | false-accept rate | false matches gated |\n";
    s += "|---|---|---:|---:|---|---|---|---:|---:|---:|---:|---|\n";
    for f in faults {
        let rows: Vec<&RunFigures> = figs.iter().filter(|r| r.fault == f.name()).collect();
        if rows.is_empty() {
            continue;
        }
        let done = rows.iter().filter(|r| r.completed).count();
        let mut sq = [(0.0, 0usize); 3];
        let mut sqc = [(0.0, 0usize); 3];
        for r in &rows {
            for k in 0..3 {
                sq[k].0 += r.sq[k].0;
                sq[k].1 += r.sq[k].1;
                sqc[k].0 += r.sq_clean[k].0;
                sqc[k].1 += r.sq_clean[k].1;
            }
        }
        let skipped: u64 = rows.iter().map(|r| r.inputs.skipped()).sum();
        let gaps: u64 = rows
            .iter()
            .map(|r| r.inputs.imu_gaps + r.inputs.mag_gaps)
            .sum();
        let recovery = if *f == Fault::WrongMap {
            "n/a".to_string()
        } else {
            // A walk that leaves the fault (a map hole) less than one match window
            // before its end has no match to recover with: counted apart.
            let unended = rows
                .iter()
                .filter(|r| r.completed && r.after_m < window_m)
                .count();
            let never = rows
                .iter()
                .filter(|r| r.completed && r.after_m >= window_m && r.recovery_m.is_none())
                .count();
            let m = rows.iter().filter_map(|r| r.recovery_m).fold(0.0, f64::max);
            let mut text = if never > 0 {
                format!("never ({never} walks)")
            } else {
                format!("{m:.1}")
            };
            if unended > 0 {
                text += &format!("; {unended} walks end within {window_m} m of the fault's end");
            }
            text
        };
        let acc: usize = rows.iter().map(|r| r.accepted).sum();
        let fa: usize = rows.iter().map(|r| r.false_accepts).sum();
        let wm: usize = rows.iter().map(|r| r.wrong_matcher_accepts).sum();
        let wg: usize = rows.iter().map(|r| r.wrong_gated).sum();
        let rate = if acc > 0 {
            format!("{:.1} %", 100.0 * fa as f64 / acc as f64)
        } else {
            "-".into()
        };
        s += &format!(
            "| `{}` | {done}/{} | {skipped} | {gaps} | {} ({}) | {} ({}) | {} ({}) | {recovery} | {acc} | {fa} | {rate} | {wg} of {wm} |\n",
            f.name(),
            rows.len(),
            rms(sq[0]),
            rms(sqc[0]),
            rms(sq[1]),
            rms(sqc[1]),
            rms(sq[2]),
            rms(sqc[2]),
        );
    }
    s += "\nFaults:\n\n";
    for f in faults {
        s += &format!("- `{}`: {}\n", f.name(), f.description());
    }
    s
}

fn replace_between_markers(path: &Path, table: &str) -> Result<()> {
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("{}: cannot read", path.display()))?;
    let (b, e) = ("<!-- faults:begin -->", "<!-- faults:end -->");
    let (Some(i), Some(j)) = (text.find(b), text.find(e)) else {
        bail!("{}: no {b} ... {e} markers", path.display());
    };
    if j < i {
        bail!("{}: markers out of order", path.display());
    }
    let out = format!("{}{b}\n{table}{}", &text[..i], &text[j..]);
    std::fs::write(path, out).with_context(|| format!("{}: cannot write", path.display()))
}

#[cfg(test)]
mod tests {
    use super::*;
    use ins_pdr::{ImuSample, MagSample};

    fn imu(t_s: f64) -> ImuSample {
        ImuSample {
            t_s,
            gyro_rad_s: [0.0; 3],
            accel_m_s2: [0.0; 3],
        }
    }

    #[test]
    fn only_refuses_a_name_that_is_no_fault() {
        let err = select_faults(&["imu-gap-2s".to_string()]).unwrap_err();
        assert!(
            err.to_string().contains("--only imu-gap-2s: no such fault"),
            "{err}"
        );
        let some = select_faults(&["mag-gap-5s".to_string(), "saturated-imu".to_string()]).unwrap();
        assert_eq!(some.len(), 2);
        assert_eq!(select_faults(&[]).unwrap().len(), Fault::all().len());
    }

    #[test]
    fn timestamp_faults_do_what_they_say() {
        let mut v: Vec<ImuSample> = (0..10).map(|k| imu(k as f64)).collect();
        swap_pairs(&mut v, |s| s.t_s, 2.0, 6.0);
        let t: Vec<f64> = v.iter().map(|s| s.t_s).collect();
        assert_eq!(t, [0.0, 1.0, 3.0, 2.0, 5.0, 4.0, 6.0, 7.0, 8.0, 9.0]);
        let mut v: Vec<MagSample> = (0..6)
            .map(|k| MagSample {
                t_s: k as f64,
                field_ut: [0.0; 3],
            })
            .collect();
        duplicate_times(&mut v, |s| &mut s.t_s, 1.0, 4.0);
        let t: Vec<f64> = v.iter().map(|s| s.t_s).collect();
        assert_eq!(t, [0.0, 0.0, 2.0, 2.0, 4.0, 5.0]);
    }

    #[test]
    fn recovery_is_the_distance_after_the_last_bad_instant() {
        let truth: Vec<TrackPoint> = (0..10)
            .map(|k| TrackPoint {
                t_s: k as f64,
                x_m: 2.0 * k as f64,
                y_m: 0.0,
            })
            .collect();
        let clean: Vec<(f64, f64)> = (1..10).map(|k| (k as f64, 0.5)).collect();
        let mut bad = clean.clone();
        bad[3].1 = 5.0; // t = 4
        bad[5].1 = 3.0; // t = 6
        assert_eq!(recovery(&bad, &clean, &truth, 2.0), Some(14.0 - 4.0));
        assert_eq!(recovery(&clean, &clean, &truth, 2.0), Some(0.0));
        bad[8].1 = 9.0;
        assert_eq!(recovery(&bad, &clean, &truth, 2.0), None);
        assert!((distance_at(&truth, 2.5) - 5.0).abs() < 1e-12);
    }
}

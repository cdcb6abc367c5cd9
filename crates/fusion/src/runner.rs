//! Offline runs: a whole log through the [`Navigator`], then metrics against the truth.

use std::time::Instant;

use ins_pdr::{ImuSample, MagSample, PdrInit};
use mag_map::MagMap;
use serde::{Deserialize, Serialize};

use crate::metrics::{
    track_errors, track_position_at, ErrorStats, MatchStats, SolutionStats, TrackPoint,
    FALSE_ACCEPT_M,
};
use crate::navigator::{
    AidReport, InputReport, MatchEvent, NavInput, NavMap, Navigator, NavigatorConfig, Solution,
};
use crate::smoother::{smooth_track, SmoothMode, Smoothed};
use crate::FusionError;

/// The three solutions of one run, at every IMU epoch after alignment.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
pub struct Trajectory {
    /// INS alone.
    pub ins: Vec<TrackPoint>,
    /// Open-loop matching.
    pub mm: Vec<TrackPoint>,
    /// Closed-loop INS/MM.
    pub mm_ins: Vec<TrackPoint>,
    /// Closed-loop heading at each `mm_ins` point, rad.
    pub mm_ins_heading_rad: Vec<f64>,
    /// Indices into `mm_ins` of the epochs at which an accepted closed-loop fix first
    /// shows (ascending; [`crate::NavOutput::matched`]), for the offline
    /// [`crate::smoother`]. A [`MatchEvent`]'s `t_s` is its newest sequence point's, up to
    /// 1.5 spacings before the epoch the fix is applied at.
    #[serde(default)]
    pub mm_ins_fix_epochs: Vec<usize>,
    /// Every attempted match.
    pub events: Vec<MatchEvent>,
    /// Wall time of the whole pass (all three solutions, one thread), seconds.
    pub processing_s: f64,
    /// Time spanned by the input samples, seconds.
    pub duration_s: f64,
    /// What the navigator saw of the input and skipped.
    #[serde(default)]
    pub inputs: InputReport,
    /// How often the closed loop used each aid beyond the matches.
    #[serde(default)]
    pub aids: AidReport,
}

impl Trajectory {
    /// The offline smoothed closed-loop track (`mm_ins_smoothed`, see
    /// [`crate::smoother`]): `mm_ins` with each stretch between two accepted fixes warped
    /// to end where the later fix put it. Uses later fixes: not causal.
    pub fn mm_ins_smoothed(&self, mode: SmoothMode) -> Smoothed {
        smooth_track(
            &self.mm_ins,
            &self.mm_ins_heading_rad,
            &self.mm_ins_fix_epochs,
            mode,
        )
    }
}

/// Start of the walk from the ground truth, as `shared/docs/evaluation.md` gives it:
/// position = the first truth point; heading = direction from the first truth point to
/// the first later one at least `min_baseline_m` away (dense truth starts with the walker
/// standing, and surveyed marks may repeat a position). `None` if the truth never moves.
pub fn initial_state(truth: &[TrackPoint], min_baseline_m: f64) -> Option<PdrInit> {
    let first = truth.first()?;
    let second = truth
        .iter()
        .find(|p| (p.x_m - first.x_m).hypot(p.y_m - first.y_m) >= min_baseline_m)?;
    Some(PdrInit {
        pos_n_m: [first.x_m, first.y_m, 0.0],
        heading_rad: (second.y_m - first.y_m).atan2(second.x_m - first.x_m),
        roll_pitch_rad: None,
    })
}

/// Merges time-sorted IMU and magnetometer samples into one time-ordered input stream
/// (an IMU sample goes first on equal times). Collects [`merged_inputs`].
pub fn merge_inputs(imu: &[ImuSample], mag: &[MagSample]) -> Vec<NavInput> {
    merged_inputs(imu, mag).collect()
}

/// The stream of [`merge_inputs`] as an iterator: nothing is copied up front, so a long
/// log's run holds the samples once (an input is 64 bytes: collected, the merged copy of
/// an hour's log at 200 Hz took more memory than the samples themselves).
pub fn merged_inputs<'a>(imu: &'a [ImuSample], mag: &'a [MagSample]) -> MergedInputs<'a> {
    MergedInputs {
        imu,
        mag,
        i: 0,
        j: 0,
        last_t_s: f64::NAN,
    }
}

/// Iterator of [`merged_inputs`].
#[derive(Debug, Clone)]
pub struct MergedInputs<'a> {
    imu: &'a [ImuSample],
    mag: &'a [MagSample],
    i: usize,
    j: usize,
    /// Time of the latest input given out (NaN before the first).
    last_t_s: f64,
}

impl MergedInputs<'_> {
    /// Time from `start_s` (or the first input, if later) to the latest input given out
    /// so far, seconds ([`inputs_duration_s`] once the stream is exhausted); 0 before the
    /// first. A run that walks the stream gets its duration without a second pass.
    pub fn duration_s(&self, start_s: f64) -> f64 {
        if self.i + self.j == 0 {
            return 0.0;
        }
        let first = merged_inputs(self.imu, self.mag).next();
        first.map_or(0.0, |a| self.last_t_s - a.t_s().max(start_s))
    }
}

impl Iterator for MergedInputs<'_> {
    type Item = NavInput;

    fn next(&mut self) -> Option<NavInput> {
        let input = match (self.imu.get(self.i), self.mag.get(self.j)) {
            (Some(a), Some(b)) if a.t_s <= b.t_s => {
                self.i += 1;
                NavInput::Imu(*a)
            }
            (Some(a), None) => {
                self.i += 1;
                NavInput::Imu(*a)
            }
            (_, Some(b)) => {
                self.j += 1;
                NavInput::Mag(*b)
            }
            (None, None) => return None,
        };
        self.last_t_s = input.t_s();
        Some(input)
    }

    fn size_hint(&self) -> (usize, Option<usize>) {
        let left = self.imu.len() - self.i + self.mag.len() - self.j;
        (left, Some(left))
    }
}

impl ExactSizeIterator for MergedInputs<'_> {}

/// Time from `start_s` (or the first sample, if later) to the last sample of the merged
/// stream, seconds: [`Trajectory::duration_s`]. 0 without samples.
pub fn inputs_duration_s(imu: &[ImuSample], mag: &[MagSample], start_s: f64) -> f64 {
    let mut inputs = merged_inputs(imu, mag);
    inputs.by_ref().for_each(drop);
    inputs.duration_s(start_s)
}

/// Runs the navigator over a whole log (samples sorted by time). Samples before
/// `start_s` only align the INS (attitude, biases); at `start_s` the walker is put at
/// `init` and positioning starts.
pub fn run(
    map: &MagMap,
    config: &NavigatorConfig,
    init: PdrInit,
    start_s: f64,
    imu: &[ImuSample],
    mag: &[MagSample],
) -> Result<Trajectory, FusionError> {
    run_observed(map, config, init, start_s, imu, mag, &mut |_| {})
}

/// [`run`], telling `progress` every [`PROGRESS_EVERY`] inputs how many of the
/// `imu.len() + mag.len()` it has pushed (a progress bar for a long log).
pub fn run_observed(
    map: &MagMap,
    config: &NavigatorConfig,
    init: PdrInit,
    start_s: f64,
    imu: &[ImuSample],
    mag: &[MagSample],
    progress: &mut dyn FnMut(usize),
) -> Result<Trajectory, FusionError> {
    let started = Instant::now();
    let nav_map = NavMap::new(map, &config.integration);
    let mut traj = run_on_observed(&nav_map, config, init, start_s, imu, mag, progress)?;
    traj.processing_s = started.elapsed().as_secs_f64();
    Ok(traj)
}

/// How many inputs [`run_observed`] pushes between two calls of its `progress`.
pub const PROGRESS_EVERY: usize = 8192;

/// [`run`] on a prepared map ([`NavMap`], built once for all the walks on one map);
/// [`Trajectory::processing_s`] then leaves its preparation out.
pub fn run_on(
    nav_map: &NavMap,
    config: &NavigatorConfig,
    init: PdrInit,
    start_s: f64,
    imu: &[ImuSample],
    mag: &[MagSample],
) -> Result<Trajectory, FusionError> {
    run_on_observed(nav_map, config, init, start_s, imu, mag, &mut |_| {})
}

/// [`run_on`] with `progress` called as [`run_observed`] calls it.
pub fn run_on_observed(
    nav_map: &NavMap,
    config: &NavigatorConfig,
    init: PdrInit,
    start_s: f64,
    imu: &[ImuSample],
    mag: &[MagSample],
    progress: &mut dyn FnMut(usize),
) -> Result<Trajectory, FusionError> {
    let started = Instant::now();
    let mut nav = Navigator::on(nav_map, config.clone(), init)?;
    // At most one output per IMU sample: reserved once, not regrown along the walk.
    let mut traj = Trajectory {
        ins: Vec::with_capacity(imu.len()),
        mm: Vec::with_capacity(imu.len()),
        mm_ins: Vec::with_capacity(imu.len()),
        mm_ins_heading_rad: Vec::with_capacity(imu.len()),
        ..Trajectory::default()
    };
    let mut positioning = false;
    // Before the start the walker's position is unknown: no matching.
    nav.set_matching(false);
    // Nor a walking direction: no walking-axis votes (`PdrConfig::axis_turn`).
    nav.hold_axis_votes();
    let mut inputs = merged_inputs(imu, mag);
    for (k, input) in inputs.by_ref().enumerate() {
        if k % PROGRESS_EVERY == 0 {
            progress(k);
        }
        if !positioning && input.t_s() >= start_s {
            nav.reset_pose(init.pos_n_m, init.heading_rad)?;
            nav.set_matching(true);
            positioning = true;
        }
        let out = nav.push(&input)?;
        if let (true, Some(out)) = (positioning, out) {
            let t_s = out.t_s;
            let point = |p: [f64; 2]| TrackPoint {
                t_s,
                x_m: p[0],
                y_m: p[1],
            };
            traj.ins.push(point(out.ins_m));
            traj.mm.push(point(out.mm_m));
            traj.mm_ins.push(point(out.mm_ins_m));
            if out.matched {
                traj.mm_ins_fix_epochs.push(traj.mm_ins.len() - 1);
            }
            traj.mm_ins_heading_rad.push(out.heading_rad);
        }
    }
    progress(imu.len() + mag.len());
    traj.processing_s = started.elapsed().as_secs_f64();
    traj.events = nav.events().to_vec();
    traj.inputs = *nav.inputs();
    traj.aids = nav.aids();
    traj.duration_s = inputs.duration_s(start_s);
    Ok(traj)
}

/// Metrics of the three solutions of one run.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct RunMetrics {
    /// INS alone.
    pub ins: SolutionStats,
    /// Open loop.
    pub mm: SolutionStats,
    /// Closed loop.
    pub mm_ins: SolutionStats,
}

/// Per-point errors of one run, kept so that summaries over many runs pool the points.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct RunErrors {
    /// INS errors at the truth instants, metres.
    pub ins_m: Vec<f64>,
    /// Open-loop errors, metres.
    pub mm_m: Vec<f64>,
    /// Closed-loop errors, metres.
    pub mm_ins_m: Vec<f64>,
    /// Open-loop match counts.
    pub mm_matches: MatchStats,
    /// Closed-loop match counts.
    pub mm_ins_matches: MatchStats,
}

impl RunErrors {
    /// Errors of `traj` against `truth`, with match counts and false accepts.
    pub fn of(traj: &Trajectory, truth: &[TrackPoint]) -> Self {
        Self {
            ins_m: track_errors(&traj.ins, truth),
            mm_m: track_errors(&traj.mm, truth),
            mm_ins_m: track_errors(&traj.mm_ins, truth),
            mm_matches: match_stats(&traj.events, Solution::Mm, truth),
            mm_ins_matches: match_stats(&traj.events, Solution::MmIns, truth),
        }
    }

    /// Pools another run's points and counts into this one.
    pub fn extend(&mut self, other: &RunErrors) {
        self.ins_m.extend_from_slice(&other.ins_m);
        self.mm_m.extend_from_slice(&other.mm_m);
        self.mm_ins_m.extend_from_slice(&other.mm_ins_m);
        self.mm_matches.merge(&other.mm_matches);
        self.mm_ins_matches.merge(&other.mm_ins_matches);
    }

    /// Summary statistics of the pooled points.
    pub fn metrics(&self) -> RunMetrics {
        RunMetrics {
            ins: SolutionStats {
                errors: ErrorStats::from_errors(&self.ins_m),
                matching: None,
            },
            mm: SolutionStats {
                errors: ErrorStats::from_errors(&self.mm_m),
                matching: Some(self.mm_matches),
            },
            mm_ins: SolutionStats {
                errors: ErrorStats::from_errors(&self.mm_ins_m),
                matching: Some(self.mm_ins_matches),
            },
        }
    }
}

/// Attempts, acceptances and false accepts (accepted > [`FALSE_ACCEPT_M`] from the truth
/// interpolated at the match time; matches outside the truth's time span are not judged).
pub fn match_stats(events: &[MatchEvent], solution: Solution, truth: &[TrackPoint]) -> MatchStats {
    let mut s = MatchStats::default();
    for e in events.iter().filter(|e| e.solution == solution) {
        s.attempted += 1;
        if e.accepted {
            s.matches += 1;
            if let Some(t) = track_position_at(truth, e.t_s) {
                let err = (e.position_m[0] - t[0]).hypot(e.position_m[1] - t[1]);
                if err > FALSE_ACCEPT_M {
                    s.false_accepts += 1;
                }
            }
        }
    }
    s.update_rate();
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn merge_keeps_time_order() {
        let imu: Vec<ImuSample> = (0..5)
            .map(|k| ImuSample {
                t_s: k as f64 * 0.01,
                gyro_rad_s: [0.0; 3],
                accel_m_s2: [0.0; 3],
            })
            .collect();
        let mag: Vec<MagSample> = (0..3)
            .map(|k| MagSample {
                t_s: k as f64 * 0.02 + 0.005,
                field_ut: [0.0; 3],
            })
            .collect();
        let m = merge_inputs(&imu, &mag);
        assert_eq!(m.len(), 8);
        assert!(m.windows(2).all(|w| w[0].t_s() <= w[1].t_s()));
        // The iterator knows how many are left, and the span is first to last.
        let mut it = merged_inputs(&imu, &mag);
        assert_eq!(it.len(), 8);
        it.next();
        assert_eq!(it.len(), 7);
        let span = |start_s| inputs_duration_s(&imu, &mag, start_s);
        assert!((span(f64::NEG_INFINITY) - 0.045).abs() < 1e-12);
        assert!((span(0.01) - 0.035).abs() < 1e-12);
        assert_eq!(inputs_duration_s(&imu[..1], &[], 0.0), 0.0);
        assert_eq!(inputs_duration_s(&[], &[], 0.0), 0.0);
        // A run's own pass gives the span so far: nothing before the first input, then
        // the first input to the latest, the whole span once exhausted.
        let mut it = merged_inputs(&imu, &mag);
        assert_eq!(it.duration_s(f64::NEG_INFINITY), 0.0);
        it.by_ref().take(3).for_each(drop);
        assert!((it.duration_s(f64::NEG_INFINITY) - 0.01).abs() < 1e-12);
        it.by_ref().for_each(drop);
        assert_eq!(it.duration_s(0.01), span(0.01));
    }

    #[test]
    fn initial_heading_skips_points_that_have_not_moved() {
        let p = |t_s: f64, x_m: f64, y_m: f64| TrackPoint { t_s, x_m, y_m };
        let truth = [p(0.0, 1.0, 1.0), p(1.0, 1.0, 1.0), p(2.0, 1.0, 3.0)];
        let init = initial_state(&truth, 1.0).unwrap();
        assert!((init.heading_rad - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
        assert!(initial_state(&truth[..2], 1.0).is_none());
    }
}

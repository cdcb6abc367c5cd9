//! Offline runners of the baselines, shaped like `fusion::run`: the same inputs (map,
//! PDR settings, initial state at the first truth instant, IMU and magnetometer samples),
//! a track of [`TrackPoint`]s at every IMU epoch after `start_s`, and the wall time of the
//! pass. Each baseline runs its own pass on one thread, so its time is its own.

use std::time::Instant;

use fusion::metrics::{track_errors, ErrorStats, MatchStats, SolutionStats, TrackPoint};
use fusion::{match_stats, merged_inputs, MatchEvent, NavInput, Solution};
use ins_pdr::{ImuSample, MagSample, Pdr, PdrConfig, PdrInit};
use mag_map::MagMap;
use mm_gn::{Sequence, SequenceConfig};
use serde::{Deserialize, Serialize};

use crate::grid::{GridConfig, GridSearch};
use crate::pf::{ParticleFilter, PfConfig};
use crate::{BaselineError, GaitPdr, GaitPdrConfig};

/// Settings of all baselines (plain serde, documented defaults).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct BaselinesConfig {
    /// Particle filter.
    pub pf: PfConfig,
    /// Grid search.
    pub grid: GridConfig,
    /// Gait PDR.
    pub gait: GaitPdrConfig,
}

/// One baseline's output over a log.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct BaselineTrack {
    /// Position at every IMU epoch after the start.
    pub points: Vec<TrackPoint>,
    /// Measurement updates: PF weight updates, grid searches, gait steps.
    pub updates: usize,
    /// Grid search only: every search, as a match event of the open loop (`Solution::Mm`).
    pub events: Vec<MatchEvent>,
    /// Wall time of the whole pass (its PDR included), seconds, one thread.
    pub processing_s: f64,
    /// Time spanned by the input samples from the start, seconds.
    pub duration_s: f64,
}

impl BaselineTrack {
    /// Log duration / processing time (0 if nothing was timed).
    pub fn realtime_factor(&self) -> f64 {
        if self.processing_s > 0.0 {
            self.duration_s / self.processing_s
        } else {
            0.0
        }
    }

    /// Microseconds of processing per measurement update (0 without updates).
    pub fn us_per_update(&self) -> f64 {
        if self.updates > 0 {
            1e6 * self.processing_s / self.updates as f64
        } else {
            0.0
        }
    }
}

/// The three baselines of one log.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct BaselineRun {
    /// Particle filter.
    pub pf: BaselineTrack,
    /// Gait (step-and-heading) PDR.
    pub pdr_gait: BaselineTrack,
    /// Grid search, open loop.
    pub grid: BaselineTrack,
    /// The INS/PDR alone (the track equals `fusion`'s `ins`), timed so that the cost of
    /// each solution beyond its INS can be told apart.
    pub pdr: BaselineTrack,
}

/// Per-point errors of the baselines of one run (pooled over runs like
/// `fusion::RunErrors`).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct BaselineErrors {
    /// PF errors at the truth instants, metres.
    pub pf_m: Vec<f64>,
    /// Gait PDR errors, metres.
    pub pdr_gait_m: Vec<f64>,
    /// Grid-search errors, metres.
    pub grid_m: Vec<f64>,
    /// Grid-search match counts.
    pub grid_matches: MatchStats,
}

impl BaselineErrors {
    /// Errors of `run` against `truth`.
    pub fn of(run: &BaselineRun, truth: &[TrackPoint]) -> Self {
        Self {
            pf_m: track_errors(&run.pf.points, truth),
            pdr_gait_m: track_errors(&run.pdr_gait.points, truth),
            grid_m: track_errors(&run.grid.points, truth),
            grid_matches: match_stats(&run.grid.events, Solution::Mm, truth),
        }
    }

    /// Pools another run's points into this one.
    pub fn extend(&mut self, other: &BaselineErrors) {
        self.pf_m.extend_from_slice(&other.pf_m);
        self.pdr_gait_m.extend_from_slice(&other.pdr_gait_m);
        self.grid_m.extend_from_slice(&other.grid_m);
        self.grid_matches.merge(&other.grid_matches);
    }

    /// `(name, stats)` for `pf`, `pdr_gait`, `grid`.
    pub fn metrics(&self) -> [(&'static str, SolutionStats); 3] {
        let plain = |e: &[f64]| SolutionStats {
            errors: ErrorStats::from_errors(e),
            matching: None,
        };
        [
            ("pf", plain(&self.pf_m)),
            ("pdr_gait", plain(&self.pdr_gait_m)),
            (
                "grid",
                SolutionStats {
                    errors: ErrorStats::from_errors(&self.grid_m),
                    matching: Some(self.grid_matches),
                },
            ),
        ]
    }
}

fn point(t_s: f64, p: [f64; 2]) -> TrackPoint {
    TrackPoint {
        t_s,
        x_m: p[0],
        y_m: p[1],
    }
}

/// The particle filter over a whole log. The PDR aligns on the samples before `start_s`;
/// at `start_s` it and the particles are put at `init` (spread by the configured
/// sigmas). Updates every `cfg.update_every_m` of PDR travel, at the magnetometer sample
/// that completes the distance.
pub fn run_pf(
    map: &MagMap,
    cfg: &PfConfig,
    pdr: &PdrConfig,
    init: PdrInit,
    start_s: f64,
    imu: &[ImuSample],
    mag: &[MagSample],
) -> Result<BaselineTrack, BaselineError> {
    let started = Instant::now();
    let mut ins = Pdr::new(pdr.clone(), init)?;
    let start_xy = [init.pos_n_m[0], init.pos_n_m[1]];
    let mut pf = ParticleFilter::new(*cfg, start_xy)?;
    let mut track = BaselineTrack::default();
    let mut positioning = false;
    // PDR position at the latest PF step, the previous magnetometer position and the
    // travel since the latest step.
    let mut anchor = start_xy;
    let mut prev = start_xy;
    let mut travel_m = 0.0;
    let mut inputs = merged_inputs(imu, mag);
    for input in inputs.by_ref() {
        if !positioning && input.t_s() >= start_s {
            ins.reset_pose(init.pos_n_m, init.heading_rad)?;
            positioning = true;
        }
        match input {
            NavInput::Imu(s) => {
                if let (Some(out), true) = (ins.push_imu(&s)?, positioning) {
                    let p = [out.state.pos_n_m[0], out.state.pos_n_m[1]];
                    let e = pf.carry([p[0] - anchor[0], p[1] - anchor[1]]);
                    track.points.push(point(s.t_s, e));
                }
            }
            NavInput::Mag(m) => {
                let Some(out) = ins.push_mag(&m)? else {
                    continue;
                };
                if !positioning {
                    continue;
                }
                let p = [out.pos_n_m[0], out.pos_n_m[1]];
                travel_m += (p[0] - prev[0]).hypot(p[1] - prev[1]);
                prev = p;
                if travel_m >= cfg.update_every_m {
                    pf.predict([p[0] - anchor[0], p[1] - anchor[1]]);
                    if pf.update(map, out.feature_ut) {
                        track.updates += 1;
                    }
                    anchor = p;
                    travel_m = 0.0;
                }
            }
        }
    }
    track.processing_s = started.elapsed().as_secs_f64();
    track.duration_s = inputs.duration_s(start_s);
    Ok(track)
}

/// The INS/PDR alone over a whole log, timed (the cost every solution here pays once,
/// and the INS/MM navigator twice: its `ins` and `mm_ins` PDRs).
pub fn run_pdr(
    pdr: &PdrConfig,
    init: PdrInit,
    start_s: f64,
    imu: &[ImuSample],
    mag: &[MagSample],
) -> Result<BaselineTrack, BaselineError> {
    let started = Instant::now();
    let mut ins = Pdr::new(pdr.clone(), init)?;
    let mut track = BaselineTrack::default();
    let mut positioning = false;
    let mut inputs = merged_inputs(imu, mag);
    for input in inputs.by_ref() {
        if !positioning && input.t_s() >= start_s {
            ins.reset_pose(init.pos_n_m, init.heading_rad)?;
            positioning = true;
        }
        match input {
            NavInput::Imu(s) => {
                if let (Some(out), true) = (ins.push_imu(&s)?, positioning) {
                    track
                        .points
                        .push(point(s.t_s, [out.state.pos_n_m[0], out.state.pos_n_m[1]]));
                }
            }
            NavInput::Mag(m) => {
                if ins.push_mag(&m)?.is_some() && positioning {
                    track.updates += 1;
                }
            }
        }
    }
    track.processing_s = started.elapsed().as_secs_f64();
    track.duration_s = inputs.duration_s(start_s);
    Ok(track)
}

/// The gait PDR over a whole log (aligned before `start_s`, put at `init` there).
pub fn run_gait(
    cfg: &GaitPdrConfig,
    init: PdrInit,
    start_s: f64,
    imu: &[ImuSample],
) -> Result<BaselineTrack, BaselineError> {
    let started = Instant::now();
    let mut g = GaitPdr::new(*cfg, init)?;
    let mut track = BaselineTrack::default();
    let mut positioning = false;
    for s in imu {
        if !positioning && s.t_s >= start_s {
            g.reset_pose([init.pos_n_m[0], init.pos_n_m[1]], init.heading_rad)?;
            positioning = true;
        }
        if let (Some(out), true) = (g.push_imu(s)?, positioning) {
            track.points.push(point(s.t_s, out.pos_m));
            if out.step_length_m.is_some() {
                track.updates += 1;
            }
        }
    }
    track.processing_s = started.elapsed().as_secs_f64();
    track.duration_s = match (imu.first(), imu.last()) {
        (Some(a), Some(b)) => b.t_s - a.t_s.max(start_s),
        _ => 0.0,
    };
    Ok(track)
}

use mm_gn::Rigid2 as Rigid;

/// The grid search as a solution, open loop like `mm`: the uncorrected INS track placed by
/// the latest accepted grid match; each search is centred on the placement the previous
/// one predicts, and runs whenever the sequence (same settings as the GN matcher's) asks
/// for a match.
#[allow(clippy::too_many_arguments)]
pub fn run_grid(
    map: &MagMap,
    cfg: &GridConfig,
    pdr: &PdrConfig,
    sequence: &SequenceConfig,
    init: PdrInit,
    start_s: f64,
    imu: &[ImuSample],
    mag: &[MagSample],
) -> Result<BaselineTrack, BaselineError> {
    cfg.validate()?;
    let started = Instant::now();
    let mut ins = Pdr::new(pdr.clone(), init)?;
    let mut seq = Sequence::new(*sequence)?;
    let mut search = GridSearch::new();
    let mut placement = Rigid::IDENTITY;
    let cap = (sequence.window_length_m / sequence.spacing_m).ceil() as usize + 2;
    let mut points = Vec::with_capacity(cap);
    let mut feats = Vec::with_capacity(cap);
    let mut track = BaselineTrack::default();
    let mut positioning = false;
    let mut inputs = merged_inputs(imu, mag);
    for input in inputs.by_ref() {
        if !positioning && input.t_s() >= start_s {
            ins.reset_pose(init.pos_n_m, init.heading_rad)?;
            seq.clear();
            positioning = true;
        }
        match input {
            NavInput::Imu(s) => {
                if let (Some(out), true) = (ins.push_imu(&s)?, positioning) {
                    let p = [out.state.pos_n_m[0], out.state.pos_n_m[1]];
                    track.points.push(point(s.t_s, placement.apply(p)));
                }
            }
            NavInput::Mag(m) => {
                let Some(out) = ins.push_mag(&m)? else {
                    continue;
                };
                if !positioning {
                    continue;
                }
                let p = [out.pos_n_m[0], out.pos_n_m[1]];
                let due = seq.push(out.t_s, p, out.feature_ut).unwrap_or(false);
                if !due {
                    continue;
                }
                points.clear();
                feats.clear();
                for q in seq.iter() {
                    points.push(placement.apply(q.position_m));
                    feats.push(q.feature_ut);
                }
                let predicted = points.last().copied().unwrap_or(p);
                let t_s = seq.newest().map_or(out.t_s, |q| q.t_s);
                track.updates += 1;
                let found = search.search(map, cfg, &points, &feats)?;
                let (accepted, position_m, rms) = match found {
                    Some(g) => {
                        if g.accepted {
                            placement = Rigid::about(g.xi, g.centre_m).after(&placement);
                        }
                        (g.accepted, g.position_m, g.rms_residual_ut)
                    }
                    None => (false, predicted, f64::NAN),
                };
                track.events.push(MatchEvent {
                    t_s,
                    solution: Solution::Mm,
                    position_m,
                    predicted_m: predicted,
                    accepted,
                    reject: None,
                    gated: false,
                    recovered: false,
                    iterations: 0,
                    rms_residual_ut: rms,
                });
            }
        }
    }
    track.processing_s = started.elapsed().as_secs_f64();
    track.duration_s = inputs.duration_s(start_s);
    Ok(track)
}

/// All three baselines (and a bare INS/PDR pass for timing) on one log, each its own
/// timed pass.
#[allow(clippy::too_many_arguments)]
pub fn run_baselines(
    map: &MagMap,
    cfg: &BaselinesConfig,
    pdr: &PdrConfig,
    sequence: &SequenceConfig,
    init: PdrInit,
    start_s: f64,
    imu: &[ImuSample],
    mag: &[MagSample],
) -> Result<BaselineRun, BaselineError> {
    Ok(BaselineRun {
        pf: run_pf(map, &cfg.pf, pdr, init, start_s, imu, mag)?,
        pdr_gait: run_gait(&cfg.gait, init, start_s, imu)?,
        grid: run_grid(map, &cfg.grid, pdr, sequence, init, start_s, imu, mag)?,
        pdr: run_pdr(pdr, init, start_s, imu, mag)?,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rigid_about_moves_the_centre_by_the_shift() {
        let r = Rigid::about([0.5, -0.2, 0.3], [4.0, 5.0]);
        let p = r.apply([4.0, 5.0]);
        assert!((p[0] - 4.5).abs() < 1e-12 && (p[1] - 4.8).abs() < 1e-12);
        let a = Rigid::about([1.0, 0.0, -0.1], [0.0, 2.0]);
        let q = [3.0, 7.0];
        let seq = r.apply(a.apply(q));
        let comp = r.after(&a).apply(q);
        assert!((seq[0] - comp[0]).abs() < 1e-12 && (seq[1] - comp[1]).abs() < 1e-12);
    }
}

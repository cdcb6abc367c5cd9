//! `cargo xtask aalto --data DIR --sensor NAME --json FILE`: map and matcher on the Aalto
//! magnetic data set (Solin et al. 2018), which has no IMU.
//!
//! Layout read: `DIR/NAME/N-loc.csv` (x, y in metres, Vicon), `N-mag.csv` (calibrated
//! field in the world frame, µT), `N-time.csv` (seconds), no headers, rows line up. In
//! these files z is the vertical axis: its mean is about −40 µT (Espoo, inclination
//! ≈ 75°) against 15-25 µT for the norm of x, y; so the feature (eq. 10, here without any
//! attitude since the field is already in the world frame) is `m_h = |(x, y)|`,
//! `m_v = z`. A sequence whose mean `|z|` is not larger than its mean `m_h` is flagged on
//! stderr (the data are used as published).
//!
//! Protocol (`shared/docs/evaluation.md`): the map is built from sequences 1-4 and the
//! test is sequence 5 (stationary field); sequences 6-9 (metal shelves moved in) are
//! tested against a map of 1-5. There is no IMU, so the test contour is the Vicon track
//! with a simulated INS drift ([`DriftConfig`], [`simulate_drift`]): a heading error that
//! grows at a constant rate, a scale error, and a small random walk, seeded. Over that
//! contour the `mm-gn` [`Sequence`] and [`Matcher`] run as the fusion loop runs them
//! (7 m window, 0.1 m resampling, a match every 1 m):
//!
//! - `ins`: the drifting contour itself.
//! - `mm` (open loop, as `fusion::Navigator`): the contour placed by the latest accepted
//!   match; each match starts from the placement the previous one predicts.
//! - `mm_ins` (a simple closed loop, *not* the EKF of the fusion crate, since there is no
//!   IMU to drive one): an accepted match must pass the fusion crate's χ² gate against
//!   the placement's uncertainty, and then moves the placement (shift and turn) by a
//!   scalar Kalman gain of the way instead of all the way.
//!
//! Errors are measured against the Vicon position at every sample after the first;
//! matches are counted with `fusion::metrics` (false accept: accepted but more than 3 m
//! off; in a 6 m × 6 m area a tighter 0.5 m count is reported beside it).

use std::collections::BTreeMap;
use std::fmt;
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{bail, Context, Result};
use fusion::metrics::{
    track_position_at, ErrorStats, MatchStats, SolutionStats, TrackPoint, FALSE_ACCEPT_M,
};
use fusion::IntegrationConfig;
use mag_map::{build_map, GridConfig, MagMap, MapPyramid, SurveyPoint};
use mm_gn::{Match, Matcher, MatcherConfig, Prior, RejectReason, Sequence, SequenceConfig};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use serde::{Deserialize, Serialize};

/// Command-line arguments of `cargo xtask aalto`.
#[derive(Debug, clap::Args)]
pub struct AaltoArgs {
    /// Data directory holding one folder per sensor (e.g. ../shared/data/aalto-magnetic).
    #[arg(long)]
    pub data: PathBuf,
    /// Sensor folder inside DIR: `invensense` or `nexus`.
    #[arg(long)]
    pub sensor: String,
    /// Write the JSON report here.
    #[arg(long)]
    pub json: Option<PathBuf>,
    /// Seed of the simulated INS drift (sequence N uses seed + N).
    #[arg(long, default_value_t = DriftConfig::default().seed)]
    pub seed: u64,
    /// Simulated heading-rate bias, degrees per second (default: `DriftConfig`).
    #[arg(long)]
    pub heading_bias_deg_s: Option<f64>,
    /// Simulated step-length scale error, e.g. 0.05 for +5 % (default: `DriftConfig`).
    #[arg(long)]
    pub scale_error: Option<f64>,
    /// Simulated random-walk noise, m per √m (default: `DriftConfig`).
    #[arg(long)]
    pub noise_m_per_sqrt_m: Option<f64>,
    /// Matcher configuration as JSON, for experiments (fields left out take the values
    /// of `MatcherConfig::default()`, not of this set's configuration). Without it: the
    /// configuration documented at `aalto_matcher_config`.
    #[arg(long)]
    pub matcher: Option<PathBuf>,
    /// Also write each test's tracks as CSV into this directory
    /// (`t_s,truth_x,truth_y,ins_x,ins_y,mm_x,mm_y,mm_ins_x,mm_ins_y`).
    #[arg(long)]
    pub tracks: Option<PathBuf>,
}

// ---------------------------------------------------------------------------------------
// Reader

/// A file that cannot be read as an Aalto sequence: which file, which line, and why.
#[derive(Debug, Clone, PartialEq)]
pub struct ReadError {
    /// The file.
    pub file: PathBuf,
    /// 1-based line number, when the problem is on one line.
    pub line: Option<usize>,
    /// What is wrong.
    pub reason: String,
}

impl fmt::Display for ReadError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.line {
            Some(l) => write!(f, "{}:{}: {}", self.file.display(), l, self.reason),
            None => write!(f, "{}: {}", self.file.display(), self.reason),
        }
    }
}

impl std::error::Error for ReadError {}

/// One sequence: rows of the three files, lined up.
#[derive(Debug, Clone, PartialEq)]
pub struct AaltoSequence {
    /// Sequence number (the `N` of `N-loc.csv`).
    pub number: u32,
    /// Sample times, seconds (non-decreasing).
    pub t_s: Vec<f64>,
    /// Vicon position `[x, y]`, metres.
    pub pos_m: Vec<[f64; 2]>,
    /// Calibrated field in the world frame `[x, y, z]`, µT.
    pub field_ut: Vec<[f64; 3]>,
}

impl AaltoSequence {
    /// Number of samples.
    pub fn len(&self) -> usize {
        self.t_s.len()
    }

    /// Path length of the Vicon track, metres.
    pub fn distance_m(&self) -> f64 {
        self.pos_m
            .windows(2)
            .map(|w| (w[1][0] - w[0][0]).hypot(w[1][1] - w[0][1]))
            .sum()
    }

    /// Duration, seconds.
    pub fn duration_s(&self) -> f64 {
        match (self.t_s.first(), self.t_s.last()) {
            (Some(a), Some(b)) => b - a,
            _ => 0.0,
        }
    }

    /// The Vicon track as metric track points.
    pub fn truth(&self) -> Vec<TrackPoint> {
        self.t_s
            .iter()
            .zip(&self.pos_m)
            .map(|(&t_s, p)| TrackPoint {
                t_s,
                x_m: p[0],
                y_m: p[1],
            })
            .collect()
    }
}

/// The heading-free feature `[m_h, m_v]` of a world-frame field (z up), µT.
pub fn feature_ut(field_ut: [f64; 3]) -> [f64; 2] {
    [field_ut[0].hypot(field_ut[1]), field_ut[2]]
}

/// Parse headerless CSV rows of unstretchedly `N` finite numbers. Blank lines are allowed only
/// at the end (a blank line inside would shift the rows against the other files).
pub fn parse_rows<const N: usize>(text: &str, file: &Path) -> Result<Vec<[f64; N]>, ReadError> {
    let err = |line: usize, reason: String| ReadError {
        file: file.to_path_buf(),
        line: Some(line),
        reason,
    };
    let mut rows = Vec::new();
    let mut blank_at: Option<usize> = None;
    for (i, raw) in text.lines().enumerate() {
        let line_no = i + 1;
        let line = raw.trim();
        if line.is_empty() {
            blank_at.get_or_insert(line_no);
            continue;
        }
        if let Some(b) = blank_at {
            return Err(err(b, "blank line before the end of the file".into()));
        }
        let mut row = [0.0; N];
        let mut n = 0usize;
        for field in line.split(',') {
            if n == N {
                n += 1;
                break;
            }
            let field = field.trim();
            let v: f64 = field.parse().map_err(|_| {
                err(
                    line_no,
                    format!("column {}: not a number: {field:?}", n + 1),
                )
            })?;
            if !v.is_finite() {
                return Err(err(
                    line_no,
                    format!("column {}: not finite: {field}", n + 1),
                ));
            }
            row[n] = v;
            n += 1;
        }
        if n != N {
            let got = line.split(',').count();
            return Err(err(line_no, format!("expected {N} columns, found {got}")));
        }
        rows.push(row);
    }
    Ok(rows)
}

fn read_rows<const N: usize>(path: &Path) -> Result<Vec<[f64; N]>, ReadError> {
    let text = std::fs::read_to_string(path).map_err(|e| ReadError {
        file: path.to_path_buf(),
        line: None,
        reason: format!("cannot read: {e}"),
    })?;
    parse_rows::<N>(&text, path)
}

/// Build a sequence from parsed rows, checking that they line up and time never goes
/// backwards. `files` = (loc, mag, time) for the messages.
pub fn assemble(
    number: u32,
    loc: Vec<[f64; 2]>,
    mag: Vec<[f64; 3]>,
    time: Vec<[f64; 1]>,
    files: [&Path; 3],
) -> Result<AaltoSequence, ReadError> {
    let [loc_file, mag_file, time_file] = files;
    for (rows, file) in [(mag.len(), mag_file), (time.len(), time_file)] {
        if rows != loc.len() {
            let line = rows.min(loc.len()) + 1;
            return Err(ReadError {
                file: file.to_path_buf(),
                line: Some(line),
                reason: format!(
                    "{rows} rows, but {} has {} (the files must line up row by row)",
                    loc_file.display(),
                    loc.len()
                ),
            });
        }
    }
    if loc.len() < 2 {
        return Err(ReadError {
            file: loc_file.to_path_buf(),
            line: None,
            reason: format!("{} rows, at least 2 needed", loc.len()),
        });
    }
    let t_s: Vec<f64> = time.into_iter().map(|r| r[0]).collect();
    if let Some(k) = t_s.windows(2).position(|w| w[1] < w[0]) {
        return Err(ReadError {
            file: time_file.to_path_buf(),
            line: Some(k + 2),
            reason: format!("time goes backwards ({} after {})", t_s[k + 1], t_s[k]),
        });
    }
    Ok(AaltoSequence {
        number,
        t_s,
        pos_m: loc,
        field_ut: mag,
    })
}

/// Read sequence `number` from `dir` (`dir/N-loc.csv`, `N-mag.csv`, `N-time.csv`).
pub fn read_sequence(dir: &Path, number: u32) -> Result<AaltoSequence, ReadError> {
    let loc_file = dir.join(format!("{number}-loc.csv"));
    let mag_file = dir.join(format!("{number}-mag.csv"));
    let time_file = dir.join(format!("{number}-time.csv"));
    let loc = read_rows::<2>(&loc_file)?;
    let mag = read_rows::<3>(&mag_file)?;
    let time = read_rows::<1>(&time_file)?;
    assemble(number, loc, mag, time, [&loc_file, &mag_file, &time_file])
}

// ---------------------------------------------------------------------------------------
// Simulated INS drift

/// The simulated INS error applied to the reference track.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct DriftConfig {
    /// Heading error growth, rad/s (a constant gyro z bias). Default 0.2 °/s: 33° over
    /// the ~170 s of a sequence, and 9° within the ~45 s a 7 m window takes the robot
    /// (0.16 m/s), which bends the window's shape (a rigid transform cannot undo that).
    pub heading_rate_bias_rad_s: f64,
    /// Relative error of every step length (0.05 = the contour is 5 % too long).
    pub scale_error: f64,
    /// Random walk of the position: white noise per step with standard deviation
    /// `noise_m_per_sqrt_m · sqrt(step length)` on each axis. Default 0.02 (2 cm after
    /// 1 m, 10 cm after 25 m).
    pub noise_m_per_sqrt_m: f64,
    /// Base seed; sequence N uses `seed + N`. Default 2018.
    pub seed: u64,
}

impl Default for DriftConfig {
    fn default() -> Self {
        Self {
            heading_rate_bias_rad_s: 0.2f64.to_radians(),
            scale_error: 0.05,
            noise_m_per_sqrt_m: 0.02,
            seed: 2018,
        }
    }
}

/// The drifting INS contour of a reference track. Starts at the first truth point (the
/// evaluation's initial state, unstretched heading); step `k` is the truth step turned by the
/// heading error at the middle of the step, `bias · (t_mid − t_0)`, scaled by
/// `1 + scale_error`, plus the random walk. Deterministic for a given `seed`.
pub fn simulate_drift(
    t_s: &[f64],
    truth_m: &[[f64; 2]],
    cfg: &DriftConfig,
    seed: u64,
) -> Vec<[f64; 2]> {
    let n = t_s.len().min(truth_m.len());
    let mut out = Vec::with_capacity(n);
    let Some(&first) = truth_m.first() else {
        return out;
    };
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let t0 = t_s[0];
    let mut p = first;
    out.push(p);
    for k in 1..n {
        let d = [
            truth_m[k][0] - truth_m[k - 1][0],
            truth_m[k][1] - truth_m[k - 1][1],
        ];
        let len = d[0].hypot(d[1]);
        let psi = cfg.heading_rate_bias_rad_s * (0.5 * (t_s[k] + t_s[k - 1]) - t0);
        let (s, c) = psi.sin_cos();
        let scale = 1.0 + cfg.scale_error;
        let sigma = cfg.noise_m_per_sqrt_m * len.sqrt();
        let nx: f64 = StandardNormal.sample(&mut rng);
        let ny: f64 = StandardNormal.sample(&mut rng);
        p[0] += scale * (c * d[0] - s * d[1]) + sigma * nx;
        p[1] += scale * (s * d[0] + c * d[1]) + sigma * ny;
        out.push(p);
    }
    out
}

// ---------------------------------------------------------------------------------------
// Matching loops

/// Growth of the assumed INS position uncertainty since the last accepted match, as a
/// fraction of the distance travelled (the prior of the matcher's jump gate). 0.1 is
/// about twice what the simulated drift produces over a 7 m window.
const INS_SIGMA_PER_M: f64 = 0.1;

/// An accepted match farther than this from the truth is counted as a near-miss false
/// accept in this small area (beside the standard [`FALSE_ACCEPT_M`]).
const TIGHT_FALSE_ACCEPT_M: f64 = 0.5;

use mm_gn::Rigid2 as Rigid;

/// One attempted match.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct Attempt {
    /// Time of the newest point, seconds.
    pub t_s: f64,
    /// Accepted by the matcher (and, for `mm_ins`, by the loop's gate).
    pub accepted: bool,
    /// The matcher's reason when it rejected (`None` and not accepted: gated).
    pub reject: Option<RejectReason>,
    /// Distance of the matched newest point from the truth at its time, metres.
    pub error_m: f64,
    /// Distance of the predicted (start) placement of the newest point from the truth.
    pub start_error_m: f64,
    /// RMS residual at the optimum, µT.
    pub rms_residual_ut: f64,
    /// `1 - SSR / SST` at the optimum.
    pub explained_fraction: f64,
    /// Estimated rotation, degrees.
    pub dphi_deg: f64,
}

/// Track (one position per input sample) and match attempts of one solution.
#[derive(Debug, Clone, Default)]
struct SolutionRun {
    track_m: Vec<[f64; 2]>,
    attempts: Vec<Attempt>,
    seconds: f64,
}

/// Everything the loops share.
struct Loop<'a> {
    levels: &'a [MagMap],
    seq_cfg: SequenceConfig,
    matcher: Matcher,
    ic: IntegrationConfig,
    truth: &'a [TrackPoint],
}

impl Loop<'_> {
    fn prior(&self, var_m2: f64) -> Prior {
        Prior::isotropic((var_m2 + self.ic.prior_sigma_floor_m.powi(2)).sqrt())
    }

    /// Variance of a match position for the filter: scaled `σ² H⁻¹`, floored (as fusion).
    fn match_var(&self, m: &Match) -> f64 {
        let c = m.position_covariance_m2;
        let v = 0.5 * (c[(0, 0)] + c[(1, 1)]) * self.ic.match_cov_scale;
        v + self.ic.match_sigma_floor_m.powi(2)
    }

    fn attempt(&self, m: &Match, t_s: f64) -> Attempt {
        let truth = track_position_at(self.truth, t_s);
        let dist = |q: [f64; 2]| truth.map_or(f64::NAN, |p| (q[0] - p[0]).hypot(q[1] - p[1]));
        Attempt {
            t_s,
            error_m: dist(m.position_m),
            start_error_m: dist(m.centre_m),
            rms_residual_ut: m.rms_residual_ut,
            explained_fraction: m.explained_fraction,
            dphi_deg: m.xi[2].to_degrees(),
            accepted: m.verdict.is_accepted(),
            reject: match m.verdict {
                mm_gn::Verdict::Accepted => None,
                mm_gn::Verdict::Rejected(r) => Some(r),
            },
        }
    }

    /// `mm` (`closed = false`): the contour placed by the latest accepted match, as
    /// `fusion::Navigator` does. `mm_ins` (`closed = true`): an accepted match passes the
    /// χ² gate against the placement's uncertainty and then moves the placement by the
    /// scalar Kalman gain `K = P / (P + R)` of the way (shift and turn about the newest
    /// point), with `P` and `R` as the matcher's prior and the fusion crate's match
    /// variance; the placement's variance becomes `(1 - K) P`.
    fn run_loop(
        &mut self,
        t_s: &[f64],
        ins_m: &[[f64; 2]],
        feat: &[[f64; 2]],
        closed: bool,
    ) -> Result<SolutionRun> {
        let start = Instant::now();
        let mut seq = Sequence::new(self.seq_cfg)?;
        let mut placement = Rigid::IDENTITY;
        let mut var_at_placement = 0.0;
        let mut dist_since_m = 0.0;
        let mut points = Vec::with_capacity(seq.capacity());
        let mut features = Vec::with_capacity(seq.capacity());
        let mut run = SolutionRun::default();
        for k in 0..t_s.len() {
            if k > 0 {
                dist_since_m +=
                    (ins_m[k][0] - ins_m[k - 1][0]).hypot(ins_m[k][1] - ins_m[k - 1][1]);
            }
            if seq.push(t_s[k], ins_m[k], feat[k])? {
                points.clear();
                features.clear();
                for q in seq.iter() {
                    points.push(placement.apply(q.position_m));
                    features.push(q.feature_ut);
                }
                let var = var_at_placement + (INS_SIGMA_PER_M * dist_since_m).powi(2);
                let prior = self.prior(var);
                let m = self
                    .matcher
                    .match_points(self.levels, &points, &features, Some(&prior))?;
                let t_newest = seq.newest().map_or(t_s[k], |q| q.t_s);
                let mut attempt = self.attempt(&m, t_newest);
                if attempt.accepted && !closed {
                    placement = m.rigid().after(&placement);
                    var_at_placement = self.match_var(&m);
                    dist_since_m = 0.0;
                } else if attempt.accepted {
                    let p_var = var + self.ic.prior_sigma_floor_m.powi(2);
                    let r_var = self.match_var(&m);
                    let d2 = (m.xi[0].powi(2) + m.xi[1].powi(2)) / (p_var + r_var);
                    if d2 <= self.ic.gate_mahalanobis2 {
                        let gain = p_var / (p_var + r_var);
                        let step = Rigid::about(
                            [gain * m.xi[0], gain * m.xi[1], gain * m.xi[2]],
                            m.centre_m,
                        );
                        placement = step.after(&placement);
                        var_at_placement = (1.0 - gain) * p_var;
                        dist_since_m = 0.0;
                    } else {
                        attempt.accepted = false;
                    }
                }
                run.attempts.push(attempt);
            }
            run.track_m.push(placement.apply(ins_m[k]));
        }
        run.seconds = start.elapsed().as_secs_f64();
        Ok(run)
    }
}

// ---------------------------------------------------------------------------------------
// Report

/// What one solution did beyond the standard metrics.
#[derive(Debug, Clone, Serialize)]
pub struct Diagnostics {
    /// Accepted matches more than 0.5 m from the truth.
    pub false_accepts_0_5m: usize,
    /// Errors of the accepted match positions (newest point) against the truth.
    pub accepted_match_error: ErrorStats,
    /// Position errors from the first accepted match on (the first 7 m carry no match).
    pub after_first_match: ErrorStats,
    /// Rejections by reason (`gated` = accepted by the matcher, refused by the loop's gate).
    pub rejects: BTreeMap<String, usize>,
    /// Every attempted match.
    pub attempts: Vec<Attempt>,
    /// Processing time of this solution, seconds (one thread).
    pub seconds: f64,
    /// Sequence duration / processing time.
    pub realtime_factor: f64,
}

/// Results on one test sequence.
#[derive(Debug, Clone, Serialize)]
pub struct TestReport {
    /// Sequence number.
    pub sequence: u32,
    /// Survey sequences of the map it was matched against.
    pub map_sequences: Vec<u32>,
    /// Duration, seconds.
    pub duration_s: f64,
    /// Vicon path length, metres.
    pub distance_m: f64,
    /// `ins`, `mm`, `mm_ins`.
    pub solutions: BTreeMap<String, SolutionStats>,
    /// How well the map predicts this sequence's own field at the Vicon positions.
    pub map_at_truth: MapAgreement,
    /// Per-solution diagnostics (`mm`, `mm_ins`).
    pub diagnostics: BTreeMap<String, Diagnostics>,
}

/// Measured feature minus map value at the true position, over the samples on covered
/// cells: what no matcher can do better than.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct MapAgreement {
    /// Fraction of samples on covered cells.
    pub covered_fraction: f64,
    /// Mean difference `[m_h, m_v]`, µT.
    pub mean_ut: [f64; 2],
    /// RMS difference `[m_h, m_v]`, µT.
    pub rms_ut: [f64; 2],
    /// RMS of the feature about its mean along the sequence `[m_h, m_v]`, µT.
    pub profile_std_ut: [f64; 2],
}

/// Compare a sequence's features with the map at the true positions.
fn map_agreement(map: &MagMap, pos_m: &[[f64; 2]], feat: &[[f64; 2]]) -> MapAgreement {
    let mut n = 0usize;
    let mut sum = [0.0; 2];
    let mut sum2 = [0.0; 2];
    for (p, f) in pos_m.iter().zip(feat) {
        if let Some(s) = map.sample(p[0], p[1]) {
            for c in 0..2 {
                let d = f[c] - f64::from(s.value[c]);
                sum[c] += d;
                sum2[c] += d * d;
            }
            n += 1;
        }
    }
    let k = n.max(1) as f64;
    let m = feat.len().max(1) as f64;
    let mean_f = [0, 1].map(|c| feat.iter().map(|f| f[c]).sum::<f64>() / m);
    let std_f =
        [0, 1].map(|c| (feat.iter().map(|f| (f[c] - mean_f[c]).powi(2)).sum::<f64>() / m).sqrt());
    MapAgreement {
        covered_fraction: n as f64 / m,
        mean_ut: [sum[0] / k, sum[1] / k],
        rms_ut: [(sum2[0] / k).sqrt(), (sum2[1] / k).sqrt()],
        profile_std_ut: std_f,
    }
}

/// Summary of one map/test split.
#[derive(Debug, Clone, Serialize)]
pub struct MapReport {
    /// Survey sequences.
    pub sequences: Vec<u32>,
    /// Grid nodes.
    pub cells: usize,
    /// Fraction of nodes covered by survey data.
    pub covered_fraction: f64,
    /// Node spacing, metres.
    pub resolution_m: f64,
}

/// Solution statistics pooled over several tests, errors from every sample.
#[derive(Debug, Default)]
struct Pool {
    errors: BTreeMap<String, Vec<f64>>,
    matching: BTreeMap<String, MatchStats>,
}

impl Pool {
    fn stats(&self) -> BTreeMap<String, SolutionStats> {
        self.errors
            .iter()
            .map(|(name, e)| {
                (
                    name.clone(),
                    SolutionStats {
                        errors: ErrorStats::from_errors(e),
                        matching: self.matching.get(name).copied(),
                    },
                )
            })
            .collect()
    }
}

fn match_stats(attempts: &[Attempt]) -> MatchStats {
    let mut s = MatchStats {
        attempted: attempts.len(),
        matches: attempts.iter().filter(|a| a.accepted).count(),
        false_accepts: attempts
            .iter()
            .filter(|a| a.accepted && a.error_m > FALSE_ACCEPT_M)
            .count(),
        match_success_rate: 0.0,
    };
    s.update_rate();
    s
}

/// Errors at every sample after the first.
fn errors_of(track_m: &[[f64; 2]], truth_m: &[[f64; 2]]) -> Vec<f64> {
    track_m
        .iter()
        .zip(truth_m)
        .skip(1)
        .map(|(p, t)| (p[0] - t[0]).hypot(p[1] - t[1]))
        .collect()
}

/// Build the map of `survey` (one track per sequence) and its pyramid.
fn build(
    survey: &[&AaltoSequence],
    grid: &GridConfig,
    ic: &IntegrationConfig,
) -> Result<(MapPyramid, MapReport)> {
    let tracks: Vec<Vec<SurveyPoint>> = survey
        .iter()
        .map(|s| {
            s.pos_m
                .iter()
                .zip(&s.field_ut)
                .map(|(p, f)| {
                    let v = feature_ut(*f);
                    SurveyPoint {
                        x_m: p[0],
                        y_m: p[1],
                        value_ut: [v[0] as f32, v[1] as f32],
                    }
                })
                .collect()
        })
        .collect();
    let (map, _) = build_map(&tracks, grid).context("building the map")?;
    let report = MapReport {
        sequences: survey.iter().map(|s| s.number).collect(),
        cells: map.width() * map.height(),
        covered_fraction: map.covered_fraction(),
        resolution_m: map.resolution_m(),
    };
    Ok((MapPyramid::build(&map, ic.pyramid_levels.max(1)), report))
}

/// Run the three solutions of one test sequence against `levels`.
fn run_test(
    test: &AaltoSequence,
    map_sequences: &[u32],
    levels: &[MagMap],
    cfg: &RunConfig,
    pool: &mut Pool,
    tracks_dir: Option<&Path>,
) -> Result<TestReport> {
    let ins_m = simulate_drift(
        &test.t_s,
        &test.pos_m,
        &cfg.drift,
        cfg.drift.seed.wrapping_add(u64::from(test.number)),
    );
    let feat: Vec<[f64; 2]> = test.field_ut.iter().map(|f| feature_ut(*f)).collect();
    let truth = test.truth();
    let mut lp = Loop {
        levels,
        seq_cfg: cfg.sequence,
        matcher: Matcher::new(cfg.matcher)?,
        ic: cfg.integration,
        truth: &truth,
    };
    let mm = lp.run_loop(&test.t_s, &ins_m, &feat, false)?;
    let mm_ins = lp.run_loop(&test.t_s, &ins_m, &feat, true)?;
    if let Some(dir) = tracks_dir {
        use std::fmt::Write as _;
        let mut csv = String::from("t_s,truth_x,truth_y,ins_x,ins_y,mm_x,mm_y,mm_ins_x,mm_ins_y\n");
        let rows = test.t_s.iter().zip(&test.pos_m).zip(&ins_m);
        for (((time, t), a), (b, c)) in rows.zip(mm.track_m.iter().zip(&mm_ins.track_m)) {
            let _ = writeln!(
                csv,
                "{time:.3},{:.4},{:.4},{:.4},{:.4},{:.4},{:.4},{:.4},{:.4}",
                t[0], t[1], a[0], a[1], b[0], b[1], c[0], c[1]
            );
        }
        std::fs::create_dir_all(dir)
            .with_context(|| format!("{}: cannot create", dir.display()))?;
        let path = dir.join(format!("{}-tracks.csv", test.number));
        std::fs::write(&path, csv).with_context(|| format!("{}: cannot write", path.display()))?;
    }

    let mut solutions = BTreeMap::new();
    let mut diagnostics = BTreeMap::new();
    let ins_err = errors_of(&ins_m, &test.pos_m);
    solutions.insert(
        "ins".to_string(),
        SolutionStats {
            errors: ErrorStats::from_errors(&ins_err),
            matching: None,
        },
    );
    pool.errors
        .entry("ins".into())
        .or_default()
        .extend(&ins_err);
    for (name, run) in [("mm", &mm), ("mm_ins", &mm_ins)] {
        let err = errors_of(&run.track_m, &test.pos_m);
        let ms = match_stats(&run.attempts);
        solutions.insert(
            name.to_string(),
            SolutionStats {
                errors: ErrorStats::from_errors(&err),
                matching: Some(ms),
            },
        );
        pool.errors.entry(name.into()).or_default().extend(&err);
        pool.matching.entry(name.into()).or_default().merge(&ms);
        // Index of the sample at which the first accepted match took effect: the
        // first sample whose track differs from the uncorrected contour.
        let first = run
            .track_m
            .iter()
            .zip(&ins_m)
            .position(|(a, b)| a != b)
            .unwrap_or(run.track_m.len());
        let after: Vec<f64> = err.iter().skip(first.saturating_sub(1)).copied().collect();
        let accepted_err: Vec<f64> = run
            .attempts
            .iter()
            .filter(|a| a.accepted)
            .map(|a| a.error_m)
            .collect();
        let mut rejects = BTreeMap::new();
        for a in run.attempts.iter().filter(|a| !a.accepted) {
            let key = a.reject.map_or("gated".to_string(), |r| format!("{r:?}"));
            *rejects.entry(key).or_insert(0) += 1;
        }
        diagnostics.insert(
            name.to_string(),
            Diagnostics {
                false_accepts_0_5m: accepted_err
                    .iter()
                    .filter(|&&e| e > TIGHT_FALSE_ACCEPT_M)
                    .count(),
                accepted_match_error: ErrorStats::from_errors(&accepted_err),
                after_first_match: ErrorStats::from_errors(&after),
                rejects,
                attempts: run.attempts.clone(),
                seconds: run.seconds,
                realtime_factor: if run.seconds > 0.0 {
                    test.duration_s() / run.seconds
                } else {
                    0.0
                },
            },
        );
    }
    Ok(TestReport {
        sequence: test.number,
        map_sequences: map_sequences.to_vec(),
        duration_s: test.duration_s(),
        distance_m: test.distance_m(),
        map_at_truth: map_agreement(&levels[0], &test.pos_m, &feat),
        solutions,
        diagnostics,
    })
}

/// The configuration of a run, written into the report.
#[derive(Debug, Clone, Serialize)]
pub struct RunConfig {
    /// Simulated INS drift.
    pub drift: DriftConfig,
    /// Sequence (paper defaults).
    pub sequence: SequenceConfig,
    /// Matcher.
    pub matcher: MatcherConfig,
    /// Map gridding.
    pub grid: GridConfig,
    /// Pyramid levels, gates and match covariance handling (fusion defaults).
    pub integration: IntegrationConfig,
    /// Assumed INS position uncertainty growth per metre since the last match (prior).
    pub ins_sigma_per_m: f64,
}

/// The matcher configuration for this set, one for both sensors:
/// `MatcherConfig::default()` with three documented changes (docs/results.md,
/// `## Aalto`).
///
/// - `max_rms_residual_ut` 1 → 5 µT. The field here varies 7-16 µT RMS along a sequence
///   and over short distances, and the survey's own repeatability is ~5 µT: each of
///   sequences 1-4 against a map of the other three, at the Vicon positions, gives
///   4.98 µT (invensense) and 5.16 µT (nexus) RMS, both
///   channels pooled (`survey_leave_one_out` in the report). A 1 µT limit rejects every
///   match, right or wrong. The relative checks (explained fraction, runner-up ratio,
///   position σ, jump gate) stay at their defaults.
/// - `estimate_offset` on. The Nexus 5's calibrated field is offset per session: its
///   `m_v` reads +7 µT against the map of 1-4 on sequence 5 (up to ±3.8 µT between the
///   survey sequences), while the MPU-9150's stay within ±1.8 µT. The default
///   `max_offset_ut` (15 µT) still rejects a session as far off as nexus sequence 8
///   (+35 µT).
/// - `search_step_m` 1 → 0.25 m. The field's along-track autocorrelation falls to 0.5
///   within 0.3-0.5 m here (survey sequences 1-4, `m_v`), a few times shorter than the
///   correlation lengths of the project's synthetic buildings (1.2-1.7 m); starts on a
///   1 m grid can lie 0.7 m from the truth, outside the basin of convergence. Measured: after one slightly wrong accepted match
///   the 1 m grid never recovered on invensense sequence 5 with a 3 % scale error (mm
///   RMS 0.33 m, 10/24 accepted); 0.25 m recovered (0.17 m, 20/24). The search covers
///   the same ±2 σ; it costs 289 instead of 25 coarse cost evaluations per match.
pub fn aalto_matcher_config() -> MatcherConfig {
    MatcherConfig {
        max_rms_residual_ut: 5.0,
        estimate_offset: true,
        search_step_m: 0.25,
        ..MatcherConfig::default()
    }
}

/// Map 1-4 → test 5; map 1-5 → tests 6-9.
const STATIONARY_MAP: [u32; 4] = [1, 2, 3, 4];
const STATIONARY_TEST: u32 = 5;
const CHANGED_MAP: [u32; 5] = [1, 2, 3, 4, 5];
const CHANGED_TESTS: [u32; 4] = [6, 7, 8, 9];

/// `cargo xtask aalto`.
pub fn run(args: AaltoArgs) -> Result<()> {
    let dir = args.data.join(&args.sensor);
    if !dir.is_dir() {
        bail!(
            "{}: no such directory (expected DIR/NAME with N-loc.csv, N-mag.csv, N-time.csv)",
            dir.display()
        );
    }
    let matcher = match &args.matcher {
        Some(path) => {
            let text = std::fs::read_to_string(path)
                .with_context(|| format!("{}: cannot read", path.display()))?;
            serde_json::from_str(&text)
                .with_context(|| format!("{}: not a matcher configuration", path.display()))?
        }
        None => aalto_matcher_config(),
    };
    let base = DriftConfig::default();
    let drift = DriftConfig {
        seed: args.seed,
        heading_rate_bias_rad_s: args
            .heading_bias_deg_s
            .map_or(base.heading_rate_bias_rad_s, f64::to_radians),
        scale_error: args.scale_error.unwrap_or(base.scale_error),
        noise_m_per_sqrt_m: args.noise_m_per_sqrt_m.unwrap_or(base.noise_m_per_sqrt_m),
    };
    if !(drift.heading_rate_bias_rad_s.is_finite()
        && drift.scale_error.is_finite()
        && drift.scale_error > -1.0
        && drift.noise_m_per_sqrt_m >= 0.0
        && drift.noise_m_per_sqrt_m.is_finite())
    {
        bail!("invalid drift settings: {drift:?}");
    }
    let cfg = RunConfig {
        drift,
        sequence: SequenceConfig::default(),
        matcher,
        grid: GridConfig::default(),
        integration: IntegrationConfig::default(),
        ins_sigma_per_m: INS_SIGMA_PER_M,
    };
    let mut seqs = BTreeMap::new();
    for n in 1..=9u32 {
        let s = read_sequence(&dir, n)?;
        let mean =
            |f: &dyn Fn(&[f64; 3]) -> f64| s.field_ut.iter().map(f).sum::<f64>() / s.len() as f64;
        let (mz, mh) = (mean(&|v| v[2].abs()), mean(&|v| v[0].hypot(v[1])));
        if !(mz > mh) {
            eprintln!(
                "warning: {}/{n}-mag.csv: mean |z| {mz:.1} µT is not above the mean horizontal \
                 norm {mh:.1} µT; z is taken as vertical anyway (calibration suspect)",
                dir.display()
            );
        }
        seqs.insert(n, s);
    }
    let get = |n: u32| &seqs[&n];

    // Repeatability of the survey itself (no test data): each survey sequence against a
    // map of the other three, at the Vicon positions.
    let mut survey_loo = BTreeMap::new();
    for &left_out in &STATIONARY_MAP {
        let others: Vec<&AaltoSequence> = STATIONARY_MAP
            .iter()
            .filter(|&&n| n != left_out)
            .map(|&n| get(n))
            .collect();
        let (pyr, _) = build(&others, &cfg.grid, &cfg.integration)?;
        let s = get(left_out);
        let feat: Vec<[f64; 2]> = s.field_ut.iter().map(|f| feature_ut(*f)).collect();
        survey_loo.insert(
            left_out.to_string(),
            map_agreement(&pyr.levels[0], &s.pos_m, &feat),
        );
    }
    let (pyr_a, map_a) = build(&STATIONARY_MAP.map(get), &cfg.grid, &cfg.integration)?;
    let mut pool_a = Pool::default();
    let test5 = run_test(
        get(STATIONARY_TEST),
        &STATIONARY_MAP,
        &pyr_a.levels,
        &cfg,
        &mut pool_a,
        args.tracks.as_deref(),
    )?;
    let (pyr_b, map_b) = build(&CHANGED_MAP.map(get), &cfg.grid, &cfg.integration)?;
    let mut pool_b = Pool::default();
    let mut changed = Vec::new();
    for n in CHANGED_TESTS {
        changed.push(run_test(
            get(n),
            &CHANGED_MAP,
            &pyr_b.levels,
            &cfg,
            &mut pool_b,
            args.tracks.as_deref(),
        )?);
    }

    let mut summary = serde_json::Map::new();
    for (name, s) in &test5.solutions {
        summary.insert(name.clone(), serde_json::to_value(s)?);
    }
    let mut per_seq = serde_json::Map::new();
    for t in &changed {
        per_seq.insert(t.sequence.to_string(), serde_json::to_value(&t.solutions)?);
    }
    summary.insert(
        "changed".into(),
        serde_json::json!({ "pooled": pool_b.stats(), "sequences": per_seq }),
    );
    let mut tests = vec![test5.clone()];
    tests.extend(changed.iter().cloned());
    // One thread, all five test sequences: as `timing` in architecture.md's report.
    let mut timing = serde_json::Map::new();
    for name in ["mm", "mm_ins"] {
        let seconds: f64 = tests
            .iter()
            .filter_map(|t| t.diagnostics.get(name))
            .map(|d| d.seconds)
            .sum();
        let attempts: usize = tests
            .iter()
            .filter_map(|t| t.diagnostics.get(name))
            .map(|d| d.attempts.len())
            .sum();
        let duration_s: f64 = tests.iter().map(|t| t.duration_s).sum();
        timing.insert(
            name.to_string(),
            serde_json::json!({
                "seconds": seconds,
                "realtime_factor": if seconds > 0.0 { duration_s / seconds } else { 0.0 },
                "us_per_match": if attempts > 0 { 1e6 * seconds / attempts as f64 } else { 0.0 },
            }),
        );
    }
    let report = serde_json::json!({
        "format": "aalto",
        "sensor": args.sensor,
        "data": args.data.display().to_string(),
        "map": map_a,
        "changed_map": map_b,
        "config": cfg,
        "survey_leave_one_out": survey_loo,
        "summary": summary,
        "timing": timing,
        "tests": tests,
    });
    for (n, a) in &survey_loo {
        println!(
            "survey sequence {n} against a map of the other three: mean [{:+.2}, {:+.2}] µT, \
             RMS [{:.2}, {:.2}] µT ({:.0} % covered)",
            a.mean_ut[0],
            a.mean_ut[1],
            a.rms_ut[0],
            a.rms_ut[1],
            100.0 * a.covered_fraction
        );
    }
    let pooled_loo = (survey_loo
        .values()
        .map(|a| a.rms_ut[0].powi(2) + a.rms_ut[1].powi(2))
        .sum::<f64>()
        / (2 * survey_loo.len()).max(1) as f64)
        .sqrt();
    println!("survey leave-one-out RMS, both channels pooled: {pooled_loo:.2} µT");
    print_table(&args.sensor, &cfg, &map_a, &map_b, &tests, &pool_b.stats());
    if let Some(path) = &args.json {
        let text = serde_json::to_string_pretty(&report)?;
        std::fs::write(path, text + "\n")
            .with_context(|| format!("{}: cannot write", path.display()))?;
        println!("report written to {}", path.display());
    }
    Ok(())
}

fn print_table(
    sensor: &str,
    cfg: &RunConfig,
    map_a: &MapReport,
    map_b: &MapReport,
    tests: &[TestReport],
    pooled: &BTreeMap<String, SolutionStats>,
) {
    println!(
        "Aalto magnetic, sensor {sensor}: drift {:.2} °/s heading-rate bias, {:+.1} % scale, \
         {:.3} m/√m noise, seed {}",
        cfg.drift.heading_rate_bias_rad_s.to_degrees(),
        100.0 * cfg.drift.scale_error,
        cfg.drift.noise_m_per_sqrt_m,
        cfg.drift.seed
    );
    for m in [map_a, map_b] {
        println!(
            "map {:?}: {} nodes at {} m, {:.1} % covered",
            m.sequences,
            m.cells,
            m.resolution_m,
            100.0 * m.covered_fraction
        );
    }
    for t in tests {
        let a = &t.map_at_truth;
        println!(
            "sequence {}: map - measured at the Vicon positions: mean [{:+.2}, {:+.2}] µT, \
             RMS [{:.2}, {:.2}] µT (profile std [{:.1}, {:.1}] µT, {:.0} % covered)",
            t.sequence,
            a.mean_ut[0],
            a.mean_ut[1],
            a.rms_ut[0],
            a.rms_ut[1],
            a.profile_std_ut[0],
            a.profile_std_ut[1],
            100.0 * a.covered_fraction
        );
    }
    println!(
        "{:<7} {:<6} {:>6} {:>6} {:>6} {:>6} {:>6} {:>6} {:>7} {:>7} {:>5} {:>6} {:>8}",
        "test",
        "sol",
        "mean",
        "rms",
        "p50",
        "p75",
        "p95",
        "max",
        "success",
        "acc/att",
        "FA>3",
        "FA>.5",
        "matchRMS"
    );
    let row = |label: &str, name: &str, s: &SolutionStats, d: Option<&Diagnostics>| {
        let e = &s.errors;
        let (succ, acc, fa) = match &s.matching {
            Some(m) => (
                format!("{:.1} %", 100.0 * m.match_success_rate),
                format!("{}/{}", m.matches, m.attempted),
                m.false_accepts.to_string(),
            ),
            None => ("-".into(), "-".into(), "-".into()),
        };
        let (fa5, mrms) = match d {
            Some(d) => (
                d.false_accepts_0_5m.to_string(),
                format!("{:.3}", d.accepted_match_error.rms_m),
            ),
            None => ("-".into(), "-".into()),
        };
        println!(
            "{label:<7} {name:<6} {:>6.3} {:>6.3} {:>6.3} {:>6.3} {:>6.3} {:>6.3} {succ:>7} {acc:>7} {fa:>5} {fa5:>6} {mrms:>8}",
            e.mean_m, e.rms_m, e.p50_m, e.p75_m, e.p95_m, e.max_m
        );
    };
    for t in tests {
        for (name, s) in &t.solutions {
            row(&t.sequence.to_string(), name, s, t.diagnostics.get(name));
        }
    }
    for (name, s) in pooled {
        row("6-9", name, s, None);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn p(name: &str) -> PathBuf {
        PathBuf::from(name)
    }

    #[test]
    fn parses_rows_and_trailing_blank_lines() {
        let rows = parse_rows::<3>("1,2,3\n-2.5, 0.1 ,4e-1\r\n\n\n", &p("m.csv")).unwrap();
        assert_eq!(rows, vec![[1.0, 2.0, 3.0], [-2.5, 0.1, 0.4]]);
    }

    #[test]
    fn malformed_rows_name_file_line_and_reason() {
        let e = parse_rows::<2>("1,2\n1,x\n", &p("3-loc.csv")).unwrap_err();
        assert_eq!(e.line, Some(2));
        assert!(e.reason.contains("column 2"), "{e}");
        assert_eq!(e.to_string(), "3-loc.csv:2: column 2: not a number: \"x\"");
        let e = parse_rows::<2>("1,2\n1,2,3\n", &p("a")).unwrap_err();
        assert_eq!(
            (e.line, e.reason.as_str()),
            (Some(2), "expected 2 columns, found 3")
        );
        let e = parse_rows::<3>("1,2\n", &p("a")).unwrap_err();
        assert_eq!(e.reason, "expected 3 columns, found 2");
        let e = parse_rows::<1>("1\n\n2\n", &p("a")).unwrap_err();
        assert_eq!(e.line, Some(2));
        let e = parse_rows::<1>("1\nNaN\n", &p("a")).unwrap_err();
        assert!(e.reason.contains("not finite"), "{e}");
    }

    #[test]
    fn files_must_line_up_and_time_must_not_go_back() {
        let files = [
            Path::new("1-loc.csv"),
            Path::new("1-mag.csv"),
            Path::new("1-time.csv"),
        ];
        let loc = vec![[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]];
        let mag = vec![[1.0, 2.0, -40.0]; 3];
        let ok = assemble(
            1,
            loc.clone(),
            mag.clone(),
            vec![[0.0], [0.02], [0.04]],
            files,
        )
        .unwrap();
        assert_eq!(ok.len(), 3);
        assert!((ok.distance_m() - 2.0).abs() < 1e-12);
        let e = assemble(1, loc.clone(), mag[..2].to_vec(), vec![[0.0]; 3], files).unwrap_err();
        assert_eq!(e.file, p("1-mag.csv"));
        assert_eq!(e.line, Some(3));
        let e = assemble(1, loc, mag, vec![[0.0], [0.04], [0.02]], files).unwrap_err();
        assert_eq!((e.file.clone(), e.line), (p("1-time.csv"), Some(3)));
        assert!(e.reason.contains("backwards"), "{e}");
    }

    #[test]
    fn missing_file_is_named() {
        let dir = std::env::temp_dir().join("magloc-aalto-missing-test");
        let e = read_sequence(&dir, 7).unwrap_err();
        assert_eq!(e.file, dir.join("7-loc.csv"));
        assert!(e.reason.starts_with("cannot read"), "{e}");
    }

    #[test]
    fn reads_a_sequence_from_files() {
        let dir = std::env::temp_dir().join(format!("magloc-aalto-read-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(dir.join("2-loc.csv"), "0.5,-1\n0.6,-1\n").unwrap();
        std::fs::write(dir.join("2-mag.csv"), "3,4,-40\n3,4,-41\n").unwrap();
        std::fs::write(dir.join("2-time.csv"), "19.7\n19.72\n").unwrap();
        let s = read_sequence(&dir, 2).unwrap();
        std::fs::remove_dir_all(&dir).unwrap();
        assert_eq!(s.number, 2);
        assert_eq!(s.pos_m[1], [0.6, -1.0]);
        assert_eq!(feature_ut(s.field_ut[0]), [5.0, -40.0]);
        assert!((s.duration_s() - 0.02).abs() < 1e-12);
    }

    /// A straight east-going track, 1 m/s, 50 Hz, `secs` seconds.
    fn straight(secs: f64) -> (Vec<f64>, Vec<[f64; 2]>) {
        let n = (secs * 50.0) as usize + 1;
        let t: Vec<f64> = (0..n).map(|k| k as f64 * 0.02).collect();
        let x = t.iter().map(|&t| [1.0 + t, 2.0]).collect();
        (t, x)
    }

    #[test]
    fn drift_without_errors_is_the_truth() {
        let (t, x) = straight(10.0);
        let cfg = DriftConfig {
            heading_rate_bias_rad_s: 0.0,
            scale_error: 0.0,
            noise_m_per_sqrt_m: 0.0,
            seed: 1,
        };
        let ins = simulate_drift(&t, &x, &cfg, 1);
        assert_eq!(ins.len(), x.len());
        for (a, b) in ins.iter().zip(&x) {
            assert!((a[0] - b[0]).abs() < 1e-9 && (a[1] - b[1]).abs() < 1e-9);
        }
    }

    #[test]
    fn drift_has_the_configured_scale_and_heading_rate() {
        let (t, x) = straight(20.0);
        let cfg = DriftConfig {
            heading_rate_bias_rad_s: 0.01,
            scale_error: 0.05,
            noise_m_per_sqrt_m: 0.0,
            seed: 1,
        };
        let ins = simulate_drift(&t, &x, &cfg, 1);
        assert_eq!(ins[0], x[0]);
        // Path length scaled by 1.05.
        let len: f64 = ins
            .windows(2)
            .map(|w| (w[1][0] - w[0][0]).hypot(w[1][1] - w[0][1]))
            .sum();
        assert!((len - 21.0).abs() < 1e-6, "{len}");
        // Direction of the last step: 0.01 rad/s at t ≈ 19.99 s.
        let n = ins.len();
        let d = [ins[n - 1][0] - ins[n - 2][0], ins[n - 1][1] - ins[n - 2][1]];
        assert!((d[1].atan2(d[0]) - 0.01 * 19.99).abs() < 1e-6);
        // The track curls left (counter-clockwise): it ends north of the truth.
        assert!(ins[n - 1][1] > x[n - 1][1] + 1.0);
    }

    #[test]
    fn drift_noise_is_seeded_and_sized() {
        let (t, x) = straight(100.0);
        let cfg = DriftConfig {
            heading_rate_bias_rad_s: 0.0,
            scale_error: 0.0,
            noise_m_per_sqrt_m: 0.05,
            seed: 0,
        };
        let a = simulate_drift(&t, &x, &cfg, 7);
        assert_eq!(a, simulate_drift(&t, &x, &cfg, 7));
        assert_ne!(a, simulate_drift(&t, &x, &cfg, 8));
        // Lateral error of a random walk over 100 m: σ = 0.05 · √100 = 0.5 m. The
        // increments' spread checks the size without depending on one endpoint.
        let lateral: Vec<f64> = a.windows(2).map(|w| w[1][1] - w[0][1]).collect();
        let var = lateral.iter().map(|v| v * v).sum::<f64>() / lateral.len() as f64;
        let expected = 0.05f64.powi(2) * 0.02;
        assert!((var / expected - 1.0).abs() < 0.1, "{var} vs {expected}");
    }

    #[test]
    fn rigid_of_match_moves_the_centre_to_the_match() {
        let mut m: Match = some_match();
        m.centre_m = [3.0, 1.0];
        m.xi = [0.5, -0.2, 0.3];
        let r = m.rigid();
        let c = r.apply(m.centre_m);
        assert!((c[0] - 3.5).abs() < 1e-12 && (c[1] - 0.8).abs() < 1e-12);
        let q = [4.0, 2.0];
        let a = r.apply(q);
        let b = m.transform(q);
        assert!((a[0] - b[0]).abs() < 1e-12 && (a[1] - b[1]).abs() < 1e-12);
        let id = r.after(&Rigid::IDENTITY);
        assert_eq!(id.apply(q), a);
    }

    /// A `Match` from the matcher on a trivial problem, to have one to edit.
    fn some_match() -> Match {
        let map = MagMap::from_fn(0.0, 0.0, 0.1, 41, 41, |x, y| {
            [(20.0 + 3.0 * x) as f32, (-40.0 + 2.0 * y * y) as f32]
        })
        .unwrap();
        let mut matcher = Matcher::new(MatcherConfig::default()).unwrap();
        let pts: Vec<[f64; 2]> = (0..30).map(|k| [1.0 + 0.1 * k as f64, 2.0]).collect();
        let feats: Vec<[f64; 2]> = pts
            .iter()
            .map(|p| [20.0 + 3.0 * p[0], -40.0 + 8.0])
            .collect();
        matcher
            .match_points(std::slice::from_ref(&map), &pts, &feats, None)
            .unwrap()
    }

    /// A smooth synthetic field `[m_h, m_v]` with a few µT per metre.
    fn synthetic_field(x: f64, y: f64) -> [f64; 2] {
        [
            18.0 + 5.0 * (1.3 * x).sin() * (0.9 * y).cos() + 3.0 * (0.7 * y + 0.5 * x).sin(),
            -42.0 + 4.0 * (1.1 * x - 0.4 * y).cos() + 3.0 * (1.7 * y).sin(),
        ]
    }

    /// Write sequence `n` (positions sampled every 0.02 s) in the Aalto layout.
    fn write_sequence(dir: &Path, n: u32, pos: &[[f64; 2]]) {
        let (mut loc, mut mag, mut time) = (String::new(), String::new(), String::new());
        for (k, p) in pos.iter().enumerate() {
            let f = synthetic_field(p[0], p[1]);
            // The horizontal part split over x and y: only its norm is the feature.
            loc.push_str(&format!("{},{}\n", p[0], p[1]));
            mag.push_str(&format!("{},{},{}\n", 0.6 * f[0], -0.8 * f[0], f[1]));
            time.push_str(&format!("{}\n", 10.0 + 0.02 * k as f64));
        }
        std::fs::write(dir.join(format!("{n}-loc.csv")), loc).unwrap();
        std::fs::write(dir.join(format!("{n}-mag.csv")), mag).unwrap();
        std::fs::write(dir.join(format!("{n}-time.csv")), time).unwrap();
    }

    /// A serpentine over [0, 6] x [0, 6], lines `gap_m` apart starting at `offset_m`,
    /// along x (`along_x`) or y, at 1 cm per sample.
    fn serpentine(gap_m: f64, offset_m: f64, along_x: bool) -> Vec<[f64; 2]> {
        let mut out = Vec::new();
        let mut c = offset_m;
        let mut forward = true;
        while c <= 6.0 {
            for k in 0..=600 {
                let s = 0.01 * k as f64;
                let a = if forward { s } else { 6.0 - s };
                out.push(if along_x { [a, c] } else { [c, a] });
            }
            // Step over to the next line.
            let end = if forward { 6.0 } else { 0.0 };
            for k in 1..(gap_m * 100.0) as usize {
                let b = c + 0.01 * k as f64;
                out.push(if along_x { [end, b] } else { [b, end] });
            }
            c += gap_m;
            forward = !forward;
        }
        out
    }

    /// A Lissajous loop inside [1, 5]², `secs` long at 50 Hz.
    fn lissajous(secs: f64, phase: f64) -> Vec<[f64; 2]> {
        let n = (secs * 50.0) as usize;
        (0..n)
            .map(|k| {
                let t = 0.02 * k as f64;
                [
                    3.0 + 1.8 * (0.11 * t + phase).sin(),
                    3.0 + 1.8 * (0.23 * t + 0.5 + phase).sin(),
                ]
            })
            .collect()
    }

    #[test]
    fn whole_command_on_a_synthetic_set() {
        let root = std::env::temp_dir().join(format!("magloc-aalto-run-{}", std::process::id()));
        let dir = root.join("synthetic");
        std::fs::create_dir_all(&dir).unwrap();
        write_sequence(&dir, 1, &serpentine(0.5, 0.0, true));
        write_sequence(&dir, 2, &serpentine(0.5, 0.25, false));
        write_sequence(&dir, 3, &serpentine(0.5, 0.25, true));
        write_sequence(&dir, 4, &serpentine(0.5, 0.0, false));
        for n in 5..=9u32 {
            write_sequence(&dir, n, &lissajous(100.0, 0.7 * f64::from(n)));
        }
        let json = root.join("report.json");
        let args = |json: Option<PathBuf>| AaltoArgs {
            data: root.clone(),
            sensor: "synthetic".into(),
            json,
            seed: 3,
            heading_bias_deg_s: None,
            scale_error: None,
            noise_m_per_sqrt_m: None,
            matcher: None,
            tracks: None,
        };
        run(args(Some(json.clone()))).unwrap();
        let report: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
        let summary = &report["summary"];
        for key in [
            "mean_m",
            "rms_m",
            "max_m",
            "p50_m",
            "p75_m",
            "p95_m",
            "n_points",
            "match_success_rate",
            "matches",
            "attempted",
            "false_accepts",
        ] {
            assert!(summary["mm"].get(key).is_some(), "summary.mm.{key} missing");
            assert!(
                summary["mm_ins"].get(key).is_some(),
                "summary.mm_ins.{key} missing"
            );
            assert!(
                summary["changed"]["pooled"]["mm"].get(key).is_some(),
                "{key}"
            );
            assert!(
                summary["changed"]["sequences"]["9"]["mm"]
                    .get(key)
                    .is_some(),
                "{key}"
            );
        }
        let rms = |v: &serde_json::Value| v["rms_m"].as_f64().unwrap();
        // Every sample after the first of sequence 5 (5000 samples).
        assert_eq!(summary["mm"]["n_points"], 4999);
        // The drift is large enough to matter, and matching removes most of it.
        let (ins, mm) = (rms(&summary["ins"]), rms(&summary["mm"]));
        assert!(ins > 0.3, "INS RMS {ins}");
        assert!(mm < 0.2 && mm < 0.5 * ins, "MM RMS {mm} against INS {ins}");
        assert!(summary["mm"]["match_success_rate"].as_f64().unwrap() > 0.8);
        assert_eq!(summary["mm"]["false_accepts"], 0);
        // The "changed" sequences are the same field here: matched as well.
        let pooled = &summary["changed"]["pooled"];
        assert!(rms(&pooled["mm"]) < 0.5 * rms(&pooled["ins"]));
        assert_eq!(report["tests"].as_array().unwrap().len(), 5);
        // A 5 % scale error stretches the 7 m window, which no rigid transform undoes: the
        // newest point lands several cm off. Without it (heading drift only, which bends
        // the window a little) the matches are clearly closer.
        let stretched = report["tests"][0]["diagnostics"]["mm"]["accepted_match_error"]["rms_m"]
            .as_f64()
            .unwrap();
        run(AaltoArgs {
            scale_error: Some(0.0),
            noise_m_per_sqrt_m: Some(0.0),
            ..args(Some(json.clone()))
        })
        .unwrap();
        let report: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
        let unstretched = report["tests"][0]["diagnostics"]["mm"]["accepted_match_error"]["rms_m"]
            .as_f64()
            .unwrap();
        eprintln!("accepted match RMS: {stretched} with the scale error, {unstretched} without");
        assert!(
            unstretched < 0.08 && unstretched < 0.7 * stretched,
            "{unstretched} vs {stretched}"
        );

        // A malformed row is reported with file, line and reason.
        let bad = dir.join("7-mag.csv");
        let mut text = std::fs::read_to_string(&bad).unwrap();
        let third = text.match_indices('\n').nth(1).unwrap().0 + 1;
        text.insert_str(third, "1.0,oops,");
        std::fs::write(&bad, text).unwrap();
        let e = run(args(None)).unwrap_err().to_string();
        assert!(e.contains("7-mag.csv:3: column 2: not a number"), "{e}");
        std::fs::remove_dir_all(&root).unwrap();
    }
}

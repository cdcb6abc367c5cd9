//! Accuracy metrics against ground truth, as `shared/docs/evaluation.md` defines them.
//!
//! Errors are horizontal distances between a solution and the ground truth at each
//! ground-truth instant after the first (the first point is where the solution is
//! initialised). Percentiles interpolate linearly between order statistics (the
//! "linear" method of numpy's `percentile`).

use serde::{Deserialize, Serialize};

/// Summary of a set of horizontal errors, metres.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct ErrorStats {
    /// Mean error.
    pub mean_m: f64,
    /// Root-mean-square error.
    pub rms_m: f64,
    /// Largest error.
    pub max_m: f64,
    /// Median.
    pub p50_m: f64,
    /// 75th percentile (the IPIN competition's score).
    pub p75_m: f64,
    /// 95th percentile.
    pub p95_m: f64,
    /// Number of errors summarised.
    pub n_points: usize,
}

impl ErrorStats {
    /// Statistics of `errors_m` (non-finite values are ignored). All zero when empty.
    pub fn from_errors(errors_m: &[f64]) -> Self {
        let mut e: Vec<f64> = errors_m.iter().copied().filter(|x| x.is_finite()).collect();
        if e.is_empty() {
            return Self::default();
        }
        e.sort_by(f64::total_cmp);
        let n = e.len() as f64;
        let mean = e.iter().sum::<f64>() / n;
        let rms = (e.iter().map(|x| x * x).sum::<f64>() / n).sqrt();
        Self {
            mean_m: mean,
            rms_m: rms,
            max_m: *e.last().unwrap_or(&0.0),
            p50_m: percentile_sorted(&e, 50.0),
            p75_m: percentile_sorted(&e, 75.0),
            p95_m: percentile_sorted(&e, 95.0),
            n_points: e.len(),
        }
    }
}

/// Percentile `p` (0-100) of sorted data, linear interpolation between order statistics.
pub fn percentile_sorted(sorted: &[f64], p: f64) -> f64 {
    match sorted.len() {
        0 => 0.0,
        1 => sorted[0],
        n => {
            let rank = (p.clamp(0.0, 100.0) / 100.0) * (n - 1) as f64;
            let lo = rank.floor() as usize;
            let hi = (lo + 1).min(n - 1);
            let w = rank - lo as f64;
            sorted[lo] * (1.0 - w) + sorted[hi] * w
        }
    }
}

/// Counts of magnetic matches: attempted, accepted, and accepted-but-wrong.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct MatchStats {
    /// Matches attempted (sequence full and trigger distance reached).
    pub attempted: usize,
    /// Matches accepted by the matcher's verdict and the EKF gate.
    pub matches: usize,
    /// Accepted matches whose position was more than [`FALSE_ACCEPT_M`] from the truth.
    pub false_accepts: usize,
    /// `matches / attempted` (the paper's matching success rate); 0 when none attempted.
    pub match_success_rate: f64,
}

/// An accepted match further than this from the truth counts as a false accept, metres.
pub const FALSE_ACCEPT_M: f64 = 3.0;

impl MatchStats {
    /// Adds another set of counts and recomputes the rate.
    pub fn merge(&mut self, other: &MatchStats) {
        self.attempted += other.attempted;
        self.matches += other.matches;
        self.false_accepts += other.false_accepts;
        self.update_rate();
    }

    /// Recomputes `match_success_rate` from the counts.
    pub fn update_rate(&mut self) {
        self.match_success_rate = if self.attempted > 0 {
            self.matches as f64 / self.attempted as f64
        } else {
            0.0
        };
    }
}

/// Error statistics of one solution, with match counts for the matching solutions.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct SolutionStats {
    /// Position errors.
    #[serde(flatten)]
    pub errors: ErrorStats,
    /// Matching counts (`None` for solutions that do not match, such as `ins`).
    #[serde(flatten, skip_serializing_if = "Option::is_none")]
    pub matching: Option<MatchStats>,
}

/// One time-stamped horizontal position of a solution.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TrackPoint {
    /// Time, seconds.
    pub t_s: f64,
    /// Map-frame x, metres.
    pub x_m: f64,
    /// Map-frame y, metres.
    pub y_m: f64,
}

/// Position of a time-ordered track at `t_s`, linear in time between the bracketing points;
/// `None` outside the track's time span or for an empty track.
pub fn track_position_at(track: &[TrackPoint], t_s: f64) -> Option<[f64; 2]> {
    let first = track.first()?;
    let last = track.last()?;
    if !(t_s >= first.t_s && t_s <= last.t_s) {
        return None;
    }
    let i = track.partition_point(|p| p.t_s <= t_s);
    if i == 0 {
        return Some([first.x_m, first.y_m]);
    }
    if i >= track.len() {
        return Some([last.x_m, last.y_m]);
    }
    let (a, b) = (track[i - 1], track[i]);
    let dt = b.t_s - a.t_s;
    let w = if dt > 0.0 { (t_s - a.t_s) / dt } else { 0.0 };
    Some([a.x_m + w * (b.x_m - a.x_m), a.y_m + w * (b.y_m - a.y_m)])
}

/// Horizontal errors of `track` at every truth point after the first (truth points outside
/// the track's time span are skipped).
pub fn track_errors(track: &[TrackPoint], truth: &[TrackPoint]) -> Vec<f64> {
    truth
        .iter()
        .skip(1)
        .filter_map(|t| {
            let p = track_position_at(track, t.t_s)?;
            Some(((p[0] - t.x_m).powi(2) + (p[1] - t.y_m).powi(2)).sqrt())
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stats_of_known_errors() {
        let s = ErrorStats::from_errors(&[1.0, 2.0, 3.0, 4.0, f64::NAN]);
        assert_eq!(s.n_points, 4);
        assert!((s.mean_m - 2.5).abs() < 1e-12);
        assert!((s.rms_m - (7.5f64).sqrt()).abs() < 1e-12);
        assert_eq!(s.max_m, 4.0);
        assert!((s.p50_m - 2.5).abs() < 1e-12);
        assert!((s.p75_m - 3.25).abs() < 1e-12);
        assert_eq!(ErrorStats::from_errors(&[]), ErrorStats::default());
    }

    #[test]
    fn errors_skip_the_first_truth_point_and_interpolate_in_time() {
        let track = [
            TrackPoint {
                t_s: 0.0,
                x_m: 0.0,
                y_m: 0.0,
            },
            TrackPoint {
                t_s: 10.0,
                x_m: 10.0,
                y_m: 0.0,
            },
        ];
        let truth = [
            TrackPoint {
                t_s: 0.0,
                x_m: 5.0,
                y_m: 5.0,
            },
            TrackPoint {
                t_s: 5.0,
                x_m: 5.0,
                y_m: 1.0,
            },
            TrackPoint {
                t_s: 20.0,
                x_m: 0.0,
                y_m: 0.0,
            },
        ];
        let e = track_errors(&track, &truth);
        assert_eq!(e.len(), 1);
        assert!((e[0] - 1.0).abs() < 1e-12);
    }

    #[test]
    fn match_stats_serialise_flat() {
        let mut m = MatchStats {
            attempted: 10,
            matches: 9,
            false_accepts: 1,
            match_success_rate: 0.0,
        };
        m.update_rate();
        let s = SolutionStats {
            errors: ErrorStats::from_errors(&[1.0]),
            matching: Some(m),
        };
        let json = serde_json::to_value(s).unwrap();
        assert_eq!(json["match_success_rate"], 0.9);
        assert_eq!(json["rms_m"], 1.0);
        let ins = SolutionStats {
            errors: ErrorStats::from_errors(&[1.0]),
            matching: None,
        };
        let json = serde_json::to_value(ins).unwrap();
        assert!(json.get("matches").is_none());
    }
}

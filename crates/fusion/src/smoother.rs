//! Offline fixed-interval smoothing of a finished closed-loop track (`mm_ins_smoothed`).
//!
//! The closed loop ([`crate::Navigator`], `mm_ins`) is causal: between two accepted
//! fixes it runs on the INS alone, and the drift it gathers there is only removed when
//! the next fix comes, as a jump. A user post-processing a whole log knows that next
//! fix already. This smoother uses it: between two consecutive accepted closed-loop
//! fixes the forward `mm_ins` track is warped so that the stretch ends where the later
//! fix put it, with a correction that is zero at the stretch's start and grows along it.
//! The track is then continuous at every fix.
//!
//! - A stretch runs from one fix epoch `a` (or the start of the track, where the
//!   walker was put at the given initial state) to the epoch `b` before the next fix.
//!   Its correction is `Δ = p[b] − p[b − 1]`, the jump of the fix: the point after the
//!   fix minus the last one before it (one epoch of walking, a centimetre or two, is
//!   in it too).
//! - [`SmoothMode::Translate`]: `s[k] = p[k] + (d_k / D) Δ` with `d_k` the distance
//!   walked along the forward track from `p[a]` and `D` the stretch's length (a
//!   position error that grows linearly with distance, as a step-length error and a
//!   constant heading error both make it along a straight walk). A stretch walked on the
//!   spot (`D` ≈ 0) uses the time fraction instead.
//! - [`SmoothMode::TranslateSqrt`]: the same with `sqrt(d_k / D)`: the error of the
//!   real sets' forward track grows faster than linearly early in a stretch.
//! - [`SmoothMode::Similarity`]: `s[k] = p[a] + q (p[k] − p[a])` with the rotation and
//!   scale `q` (a complex factor) that takes the stretch's chord `p[b − 1] − p[a]` onto
//!   `p[b] − p[a]`: exactly what a constant heading error and a step-length scale error
//!   since the last fix produce, also on a turning walk. The heading turns by `arg q`.
//!   Short or nearly closed chords determine no rotation: such a stretch, and one whose
//!   fitted turn or scale is implausible, falls back to the translation.
//! - The stretch after the last fix has no later fix and stays as it is; a track with no
//!   fix is returned unchanged.
//!
//! This is NOT the causal `mm_ins` of the paper and of the project's targets: every
//! smoothed point uses fixes that come after it. The output has as many points as the
//! input and one pass over it (memory: the two output vectors).
//!
//! ```
//! use fusion::metrics::TrackPoint;
//! use fusion::smoother::{smooth_track, SmoothMode};
//! // Walking east at 1 m/s, 10 Hz; at epoch 50 a fix moves the walker 1 m north.
//! let mut track: Vec<TrackPoint> = (0..=100)
//!     .map(|k| TrackPoint { t_s: 0.1 * k as f64, x_m: 0.1 * k as f64, y_m: 0.0 })
//!     .collect();
//! for p in &mut track[50..] {
//!     p.y_m = 1.0;
//! }
//! let s = smooth_track(&track, &[], &[50], SmoothMode::Translate);
//! assert!((s.points[25].y_m - 0.5).abs() < 0.02); // half-way: half the fix
//! assert_eq!(s.points[50..], track[50..]); // from the last fix on: unchanged
//! ```
//!
//! The start of the track counts as a fix (the walker was put at the given initial
//! state): the first stretch's correction grows from zero there. With a start that is
//! itself wrong (the robustness runs' ±15°, 2 m) that leaves the first stretch's start
//! error in place.
//!
//! A proper Rauch-Tung-Striebel smoother of the error-state EKF is not done here: it needs
//! the state, its covariance and the transition of every epoch kept for the backward pass
//! (15 states: some 5 kB an epoch, about 300 MB for a 10-minute walk at 100 Hz), or, to
//! keep memory bounded, the transitions composed inside the navigator between the
//! epochs kept; and the navigator's steps outside the EKF (pose resets on re-acquisition,
//! the gate recovery's inflation, the output offset, step-length scaling) have no
//! transition to run backward. This warp needs the output track and the fix epochs only.

use ins_pdr::attitude::wrap_angle;
use serde::{Deserialize, Serialize};

use crate::metrics::TrackPoint;

/// How the correction grows along a stretch between two fixes.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SmoothMode {
    /// A translation growing linearly with the distance walked since the last fix.
    Translate,
    /// A translation growing with the square root of the distance walked since the last
    /// fix: most of the correction early in the stretch (measured better on the real
    /// sets, docs/results.md). The default.
    #[default]
    TranslateSqrt,
    /// A rotation and scale about the stretch's start point (a heading and step-length
    /// error since the last fix), falling back to [`SmoothMode::Translate`] where the
    /// stretch's chord determines no rotation.
    Similarity,
}

/// A similarity needs a chord at least this long, metres.
pub const MIN_CHORD_M: f64 = 3.0;
/// ... and at least this fraction of the distance walked along the stretch.
pub const MIN_CHORD_FRACTION: f64 = 0.3;
/// Largest turn of a similarity, rad (beyond it the fit is not a heading error).
pub const MAX_TURN_RAD: f64 = 0.5;
/// Largest relative change of scale of a similarity.
pub const MAX_SCALE_CHANGE: f64 = 0.3;

/// A smoothed track: positions and headings at the input's epochs.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Smoothed {
    /// Positions, at the input track's instants.
    pub points: Vec<TrackPoint>,
    /// Headings, rad (ENU, counter-clockwise from east); as many as the input had.
    pub heading_rad: Vec<f64>,
}

/// Smooths `points` (a forward closed-loop track) given the indices of the epochs at
/// which an accepted fix first shows (`fixes`, ascending; out-of-range, zero or
/// repeated indices are ignored). `heading_rad` (one per point, or empty) is carried
/// along and turned by the similarity's rotation.
pub fn smooth_track(
    points: &[TrackPoint],
    heading_rad: &[f64],
    fixes: &[usize],
    mode: SmoothMode,
) -> Smoothed {
    let mut out = Smoothed {
        points: points.to_vec(),
        heading_rad: heading_rad.to_vec(),
    };
    let mut a = 0usize;
    for &b in fixes {
        if b <= a || b >= points.len() {
            continue;
        }
        warp_stretch(points, a, b, mode, &mut out);
        a = b;
    }
    out
}

/// Warps `out.points[a..b]` (and the headings) so that the stretch ends at `points[b]`.
fn warp_stretch(points: &[TrackPoint], a: usize, b: usize, mode: SmoothMode, out: &mut Smoothed) {
    let xy = |k: usize| [points[k].x_m, points[k].y_m];
    // Where the forward track was just before the fix (an extrapolation one epoch on at
    // the last velocity was measured worse: the last step of the forward track carries
    // the filter's own small updates).
    let predicted = xy(b - 1);
    let target = xy(b);
    let delta = [target[0] - predicted[0], target[1] - predicted[1]];
    // Distance walked along the stretch.
    let mut walked_m = 0.0;
    for k in a + 1..b {
        walked_m += dist(xy(k - 1), xy(k));
    }
    if mode == SmoothMode::Similarity {
        if let Some(q) = similarity(xy(a), predicted, target, walked_m) {
            let c = xy(a);
            let turn_rad = q[1].atan2(q[0]);
            for (k, (p, s)) in points[a..b].iter().zip(&mut out.points[a..b]).enumerate() {
                let d = [p.x_m - c[0], p.y_m - c[1]];
                s.x_m = c[0] + q[0] * d[0] - q[1] * d[1];
                s.y_m = c[1] + q[1] * d[0] + q[0] * d[1];
                if let Some(h) = out.heading_rad.get_mut(a + k) {
                    *h = wrap_angle(*h + turn_rad);
                }
            }
            return;
        }
    }
    let span_s = points[b].t_s - points[a].t_s;
    let by_time = walked_m <= 1e-6;
    let mut d_m = 0.0;
    for k in a..b {
        if k > a {
            d_m += dist(xy(k - 1), xy(k));
        }
        let w = if by_time {
            if span_s > 0.0 {
                (points[k].t_s - points[a].t_s) / span_s
            } else {
                0.0
            }
        } else if mode == SmoothMode::TranslateSqrt {
            (d_m / walked_m).sqrt()
        } else {
            d_m / walked_m
        };
        out.points[k].x_m = points[k].x_m + w * delta[0];
        out.points[k].y_m = points[k].y_m + w * delta[1];
    }
}

/// The complex factor `q` (as `[re, im]`) with `q (predicted − c) = target − c`, when
/// the chord is long and straight enough to determine it and the turn and scale are
/// plausible.
fn similarity(
    c: [f64; 2],
    predicted: [f64; 2],
    target: [f64; 2],
    walked_m: f64,
) -> Option<[f64; 2]> {
    let u = [predicted[0] - c[0], predicted[1] - c[1]];
    let v = [target[0] - c[0], target[1] - c[1]];
    let chord2 = u[0] * u[0] + u[1] * u[1];
    let chord = chord2.sqrt();
    if !(chord >= MIN_CHORD_M && chord >= MIN_CHORD_FRACTION * walked_m) {
        return None;
    }
    // v / u.
    let q = [
        (v[0] * u[0] + v[1] * u[1]) / chord2,
        (v[1] * u[0] - v[0] * u[1]) / chord2,
    ];
    let scale = q[0].hypot(q[1]);
    let turn = q[1].atan2(q[0]);
    let plausible = turn.abs() <= MAX_TURN_RAD && (scale - 1.0).abs() <= MAX_SCALE_CHANGE;
    plausible.then_some(q)
}

fn dist(p: [f64; 2], q: [f64; 2]) -> f64 {
    (p[0] - q[0]).hypot(p[1] - q[1])
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A walk east then north at 1 m/s, 100 Hz, 60 s; the truth.
    fn truth() -> Vec<TrackPoint> {
        (0..6000)
            .map(|k| {
                let t_s = k as f64 * 0.01;
                let (x_m, y_m) = if t_s < 30.0 {
                    (t_s, 0.0)
                } else {
                    (30.0, t_s - 30.0)
                };
                TrackPoint { t_s, x_m, y_m }
            })
            .collect()
    }

    /// A forward track that drifts from the truth (a heading error of `turn_rad` and a
    /// step scale `scale` since the last fix, about the fix point) and is put back onto
    /// the truth exactly at the fix epochs.
    fn drifting(
        truth: &[TrackPoint],
        fixes: &[usize],
        turn_rad: f64,
        scale: f64,
    ) -> Vec<TrackPoint> {
        let (s, c) = turn_rad.sin_cos();
        let mut out = Vec::with_capacity(truth.len());
        let mut anchor = 0;
        for (k, t) in truth.iter().enumerate() {
            if fixes.contains(&k) {
                anchor = k;
            }
            let o = &truth[anchor];
            let d = [scale * (t.x_m - o.x_m), scale * (t.y_m - o.y_m)];
            out.push(TrackPoint {
                t_s: t.t_s,
                x_m: o.x_m + c * d[0] - s * d[1],
                y_m: o.y_m + s * d[0] + c * d[1],
            });
        }
        out
    }

    fn err(p: &TrackPoint, t: &TrackPoint) -> f64 {
        (p.x_m - t.x_m).hypot(p.y_m - t.y_m)
    }

    fn mean_err(track: &[TrackPoint], truth: &[TrackPoint], range: std::ops::Range<usize>) -> f64 {
        let n = range.len() as f64;
        range.map(|k| err(&track[k], &truth[k])).sum::<f64>() / n
    }

    #[test]
    fn drift_before_exact_fixes_shrinks_and_the_tail_stays() {
        let truth = truth();
        let fixes = [1500, 3000, 4500];
        let fwd = drifting(&truth, &fixes, 0.08, 1.05);
        let heading = vec![0.3; fwd.len()];
        for mode in [
            SmoothMode::Translate,
            SmoothMode::TranslateSqrt,
            SmoothMode::Similarity,
        ] {
            let s = smooth_track(&fwd, &heading, &fixes, mode);
            assert_eq!(s.points.len(), fwd.len());
            for w in [0..1500, 1500..3000, 3000..4500] {
                let before = mean_err(&fwd, &truth, w.clone());
                let after = mean_err(&s.points, &truth, w.clone());
                assert!(before > 0.4, "{mode:?} {w:?}: drift {before}");
                assert!(after < 0.5 * before, "{mode:?} {w:?}: {before} -> {after}");
            }
            // Continuous at the fixes: the point before a fix is next to the fix.
            for &b in &fixes {
                assert!(
                    err(&s.points[b - 1], &s.points[b]) < 0.05,
                    "{mode:?} at {b}"
                );
            }
            // After the last fix: unchanged.
            assert_eq!(&s.points[4500..], &fwd[4500..]);
            assert_eq!(&s.heading_rad[4500..], &heading[4500..]);
        }
        // A rotation about the fix point is what the similarity undoes exactly on the
        // straight stretches (the turn at 30 s lies inside the second stretch, still
        // exact: the error is a similarity of the whole stretch).
        let s = smooth_track(&fwd, &heading, &fixes, SmoothMode::Similarity);
        assert!(mean_err(&s.points, &truth, 0..4500) < 0.05);
        // The heading error is turned back with it.
        assert!(
            (s.heading_rad[10] - (0.3 - 0.08)).abs() < 1e-9,
            "{}",
            s.heading_rad[10]
        );
    }

    #[test]
    fn no_fix_gives_the_same_track() {
        let truth = truth();
        let fwd = drifting(&truth, &[], 0.05, 1.0);
        for mode in [
            SmoothMode::Translate,
            SmoothMode::TranslateSqrt,
            SmoothMode::Similarity,
        ] {
            let s = smooth_track(&fwd, &[], &[], mode);
            assert_eq!(s.points, fwd);
            assert!(s.heading_rad.is_empty());
            // Indices out of range or at 0 are no fixes either.
            let s = smooth_track(&fwd, &[], &[0, fwd.len(), fwd.len() + 5], mode);
            assert_eq!(s.points, fwd);
        }
        assert!(smooth_track(&[], &[], &[3], SmoothMode::Translate)
            .points
            .is_empty());
    }

    #[test]
    fn similarity_falls_back_on_a_closed_stretch() {
        // Out and back along x: the chord is ~0, no rotation is determined.
        let pts: Vec<TrackPoint> = (0..=200)
            .map(|k| {
                let t_s = k as f64 * 0.1;
                let x_m = if k <= 100 { t_s } else { 20.0 - t_s };
                TrackPoint { t_s, x_m, y_m: 0.0 }
            })
            .collect();
        let mut fwd = pts.clone();
        fwd[200].y_m = 2.0; // the fix moves the walker 2 m north
        let a = smooth_track(&fwd, &[], &[200], SmoothMode::Translate);
        let b = smooth_track(&fwd, &[], &[200], SmoothMode::Similarity);
        assert_eq!(a, b);
        // Halfway along the distance walked: half the correction.
        assert!(
            (a.points[100].y_m - 1.0).abs() < 0.02,
            "{}",
            a.points[100].y_m
        );
        assert!(a.points.iter().all(|p| p.y_m.is_finite()));
        // The square-root ramp: a quarter of the way, half the correction.
        let r = smooth_track(&fwd, &[], &[200], SmoothMode::TranslateSqrt);
        assert!(
            (a.points[50].y_m - 0.5).abs() < 0.02,
            "{}",
            a.points[50].y_m
        );
        assert!(
            (r.points[50].y_m - 1.0).abs() < 0.02,
            "{}",
            r.points[50].y_m
        );
        assert_eq!(r.points[200..], fwd[200..]);
    }
}

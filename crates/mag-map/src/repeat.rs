//! How well the survey walks agree with each other where they pass the same place.
//!
//! A map is only as good as its survey's positions: walks whose marks are metres off
//! where the walker was, or whose routes cross open areas loosely, grid into a map that
//! explains neither themselves nor a later walk. [`survey_repeatability`] measures this
//! from the survey alone, before any test walk: every sample (one per
//! [`REPEAT_SPACING_M`] of each track's path) is paired with the nearest sample of each
//! *other* track within a radius, and the pooled correlation of the pairs' field
//! magnitude `|m| = hypot(m_h, m_v)` (each track's own mean removed, so that a constant
//! offset of a phone does not count) is the repeatability. It is near 1 where the walks
//! repeat the field they pass (IPIN 2023 floor 0: 0.9) and near 0 where the labelled
//! positions carry little information at the field's scale (ILC site 1: 0.1-0.3,
//! `docs/results.md`, `## ILC map quality`).

use std::collections::HashMap;

use serde::{Deserialize, Serialize};

use crate::SurveyPoint;

/// Path spacing of the samples [`survey_repeatability`] compares, metres.
pub const REPEAT_SPACING_M: f64 = 0.1;
/// Fewest pairs for which [`survey_repeatability`] gives a correlation.
pub const REPEAT_MIN_PAIRS: usize = 100;
/// At most this many samples are paired ([`survey_repeatability`] takes every k-th of a
/// larger survey), so that a survey of many long walks costs a bounded time.
pub const REPEAT_MAX_QUERIES: usize = 50_000;
/// Candidates one sample is compared with at most (a corridor that hundreds of walks
/// pass is sampled, not scanned whole).
const REPEAT_MAX_CANDIDATES: usize = 4_000;

/// The survey walks' agreement with each other ([`survey_repeatability`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Repeatability {
    /// Pooled correlation of `|m|` between samples of different walks within
    /// [`Repeatability::radius_m`] of each other; `None` with fewer than
    /// [`REPEAT_MIN_PAIRS`] pairs (walks that never meet tell nothing).
    pub r: Option<f64>,
    /// Pairs compared (each sample with the nearest sample of every other walk in range).
    pub pairs: usize,
    /// The pairing radius, metres.
    pub radius_m: f64,
}

/// The survey's [`Repeatability`] at pairing radius `radius_m` (a positive number;
/// 0.3 m in the map build). Non-finite samples are skipped. Of more than
/// [`REPEAT_MAX_QUERIES`] samples every k-th is paired, each with the nearest sample of
/// every other walk among the first few thousand candidates around it: the cost stays
/// bounded (about 10⁸ distance checks) however large the survey.
pub fn survey_repeatability<T: AsRef<[SurveyPoint]>>(tracks: &[T], radius_m: f64) -> Repeatability {
    let none = Repeatability {
        r: None,
        pairs: 0,
        radius_m,
    };
    if !(radius_m.is_finite() && radius_m > 0.0) {
        return none;
    }
    // One sample per REPEAT_SPACING_M of path, |m| about the track's mean.
    let mut pts: Vec<(u32, f64, f64, f64)> = Vec::new();
    for (t, track) in tracks.iter().enumerate() {
        let start = pts.len();
        let mut last: Option<(f64, f64)> = None;
        for s in track.as_ref() {
            let m = f64::from(s.value_ut[0]).hypot(f64::from(s.value_ut[1]));
            if !(s.x_m.is_finite() && s.y_m.is_finite() && m.is_finite()) {
                continue;
            }
            let far = last.is_none_or(|(x, y)| (s.x_m - x).hypot(s.y_m - y) >= REPEAT_SPACING_M);
            if far {
                pts.push((t as u32, s.x_m, s.y_m, m));
                last = Some((s.x_m, s.y_m));
            }
        }
        let n = pts.len() - start;
        if n > 0 {
            let mean = pts[start..].iter().map(|p| p.3).sum::<f64>() / n as f64;
            for p in &mut pts[start..] {
                p.3 -= mean;
            }
        }
    }
    let cell = |x: f64, y: f64| ((x / radius_m).floor() as i64, (y / radius_m).floor() as i64);
    let mut cells: HashMap<(i64, i64), Vec<u32>> = HashMap::new();
    for (i, p) in pts.iter().enumerate() {
        cells.entry(cell(p.1, p.2)).or_default().push(i as u32);
    }
    let r2 = radius_m * radius_m;
    let (mut n, mut sxx, mut sxy, mut sx) = (0usize, 0.0f64, 0.0f64, 0.0f64);
    // Nearest sample of each other track: (track, value, squared distance), and where
    // each track's entry is (`slot[track]` = index + 1, 0 = none yet for this query).
    let mut nearest: Vec<(u32, f64, f64)> = Vec::new();
    let mut slot: Vec<u32> = vec![0; tracks.len()];
    let stride = pts.len().div_ceil(REPEAT_MAX_QUERIES).max(1);
    for p in pts.iter().step_by(stride) {
        for e in nearest.drain(..) {
            slot[e.0 as usize] = 0;
        }
        let (ci, cj) = cell(p.1, p.2);
        let mut scanned = 0usize;
        for di in -1..=1 {
            for dj in -1..=1 {
                let Some(list) = cells.get(&(ci + di, cj + dj)) else {
                    continue;
                };
                let room = REPEAT_MAX_CANDIDATES.saturating_sub(scanned);
                scanned += list.len().min(room);
                for &k in list.iter().take(room) {
                    let q = pts[k as usize];
                    let d2 = (q.1 - p.1).powi(2) + (q.2 - p.2).powi(2);
                    if q.0 == p.0 || d2 > r2 {
                        continue;
                    }
                    match slot[q.0 as usize] {
                        0 => {
                            nearest.push((q.0, q.3, d2));
                            slot[q.0 as usize] = nearest.len() as u32;
                        }
                        i => {
                            let e = &mut nearest[i as usize - 1];
                            if d2 < e.2 {
                                *e = (q.0, q.3, d2);
                            }
                        }
                    }
                }
            }
        }
        for &(_, v, _) in &nearest {
            // Each pair enters in both orders, so the two variances are one.
            n += 1;
            sx += p.3 + v;
            sxx += p.3 * p.3 + v * v;
            sxy += 2.0 * p.3 * v;
        }
    }
    let r = (n >= REPEAT_MIN_PAIRS).then(|| {
        let m = 2.0 * n as f64;
        let mean = sx / m;
        let var = sxx / m - mean * mean;
        let cov = sxy / m - mean * mean;
        if var > 0.0 {
            (cov / var).clamp(-1.0, 1.0)
        } else {
            0.0
        }
    });
    Repeatability {
        r,
        pairs: n,
        ..none
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn line(y: f64, field: impl Fn(f64) -> f64, offset: f64) -> Vec<SurveyPoint> {
        (0..=500)
            .map(|k| {
                let x = k as f64 * 0.02;
                SurveyPoint {
                    x_m: x,
                    y_m: y,
                    value_ut: [(field(x) + offset) as f32, 40.0],
                }
            })
            .collect()
    }

    #[test]
    fn walks_of_one_field_repeat_and_walks_of_unrelated_fields_do_not() {
        let field = |x: f64| 20.0 + 8.0 * (1.3 * x).sin() + 3.0 * (3.1 * x).cos();
        // Three passes 0.1 m apart, one with a 5 µT offset (removed with its mean).
        let same = [
            line(0.0, field, 0.0),
            line(0.1, field, 5.0),
            line(0.2, field, 0.0),
        ];
        let rep = survey_repeatability(&same, 0.3);
        // Each pass keeps a sample every 0.10-0.12 m of its 10 m (84), and each sample
        // meets the two other passes.
        assert!(rep.pairs >= 3 * 80 * 2, "{rep:?}");
        assert!(rep.r.unwrap() > 0.95, "{rep:?}");
        // The same places, but each pass saw another field (as if its labels were off).
        let other = [
            line(0.0, field, 0.0),
            line(0.1, |x| 20.0 + 8.0 * (2.7 * x + 1.0).sin(), 0.0),
            line(0.2, |x| 20.0 + 8.0 * (0.6 * x + 2.0).cos(), 0.0),
        ];
        let rep = survey_repeatability(&other, 0.3);
        assert!(rep.r.unwrap().abs() < 0.3, "{rep:?}");
    }

    #[test]
    fn a_corridor_walked_by_hundreds_is_sampled_not_scanned_whole() {
        let field = |x: f64| 20.0 + 8.0 * (1.3 * x).sin() + 3.0 * (3.1 * x).cos();
        // 800 passes of one 10 m corridor within 0.2 m, 84 samples kept of each: more
        // than REPEAT_MAX_QUERIES, and about 20 000 candidates around each.
        let walks: Vec<Vec<SurveyPoint>> = (0..800)
            .map(|k| line(0.001 * f64::from(k % 200), field, f64::from(k % 7)))
            .collect();
        let rep = survey_repeatability(&walks, 0.3);
        // Every query finds its candidates' nearest per walk, capped: the pairs stay
        // below queries × walks met.
        assert!(rep.pairs > 100_000, "{rep:?}");
        assert!(rep.pairs <= REPEAT_MAX_QUERIES * 800, "{rep:?}");
        assert!(rep.r.unwrap() > 0.95, "{rep:?}");
    }

    #[test]
    fn walks_that_never_meet_give_no_correlation() {
        let field = |x: f64| 20.0 + 8.0 * (1.3 * x).sin();
        let apart = [line(0.0, field, 0.0), line(2.0, field, 0.0)];
        let rep = survey_repeatability(&apart, 0.3);
        assert_eq!(rep.pairs, 0);
        assert_eq!(rep.r, None);
        // One walk alone is compared with nothing, however often it passes.
        let rep = survey_repeatability(&[line(0.0, field, 0.0)], 0.3);
        assert_eq!((rep.pairs, rep.r), (0, None));
    }
}

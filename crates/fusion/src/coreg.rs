//! Co-registration of survey walks: each walk's samples moved between its marks to agree
//! with a map of the other walks.
//!
//! [`crate::survey`] places a survey sample on the straight line between the two marks
//! around it, at its fraction of the walked distance (or time; `"track"` interpolation
//! places it on the PDR track instead, and the displacement below is added to that).
//! Between marks a few metres apart that fraction is off by up to a metre or so
//! (docs/results.md, "Survey positions along the PDR track": leave-one-mark-out errors
//! 0.7-1.3 m where the walk goes straight through the left-out mark). Where walks overlap, the field itself says where a sample
//! was: [`coregister`] splits the walks into [`CoregConfig::groups`] groups, builds the
//! map of all walks outside a group ([`mag_map::build_map`], the pipeline's grid) and, for
//! every mark-to-mark segment of a walk in the group, searches a displacement
//! `d(f) = sin(π f) · (α u + β n)` (`f` the sample's fraction between the marks, `u` along
//! the chord, `n` across it: zero at both marks, largest halfway) that minimizes
//!
//! `J(α, β) = N_eff · c(α, β) / c_ref + (α² + β²) / σ²`,
//!
//! `c` the mean squared residual of the segment's samples against the map with the
//! segment's mean residual removed per channel (so a walk's offset or a heading-dependent
//! hard-iron error does not pull), `c_ref` the median of `c(0, 0)` over the walk's
//! segments, `N_eff` the covered length of the segment in [`CoregConfig::correlation_m`]
//! units (samples a few centimetres apart are not independent), `σ` =
//! [`CoregConfig::prior_sigma_m`]. The search is a grid (step [`CoregConfig::step_m`]) over
//! `|α|, |β| ≤ min(max_shift_m, max_shift_chord · chord)`, first along then across the
//! chord. All groups are corrected against maps of the previous round's positions, for
//! [`CoregConfig::iterations`] rounds; each round searches the total displacement from
//! the original placement, so the prior holds it near the marks' interpolation. A segment
//! moves only when that lowers `J` by [`CoregConfig::min_gain`] against not moving, and a
//! walk only when the others' map explains [`CoregConfig::min_explained`] of its field.
//!
//! ```
//! use fusion::coreg::{coregister, CoregConfig};
//! use fusion::survey::SamplePlacement;
//! use mag_map::{GridConfig, SurveyPoint};
//!
//! // Two walks along the same 10 m line through a field that varies along x.
//! let field = |x: f64| [(x * 1.3).sin() as f32 * 5.0, (x * 0.7).cos() as f32 * 5.0];
//! let walk = |y: f64| {
//!     let mut points = Vec::new();
//!     let mut placements = Vec::new();
//!     for i in 0..=200 {
//!         let frac = i as f64 / 200.0;
//!         let x = 10.0 * frac;
//!         points.push(SurveyPoint { x_m: x, y_m: y, value_ut: field(x) });
//!         placements.push(SamplePlacement {
//!             t_s: frac * 10.0,
//!             segment: 0,
//!             from_m: [0.0, y],
//!             to_m: [10.0, y],
//!             frac,
//!         });
//!     }
//!     (points, placements)
//! };
//! let (a, pa) = walk(0.0);
//! let (b, pb) = walk(0.2);
//! let config = CoregConfig { enabled: true, ..CoregConfig::default() };
//! let (moved, report) =
//!     coregister(&[a.clone(), b], &[pa, pb], &GridConfig::default(), &config).unwrap();
//! // Walks that already agree stay (nearly) where they are.
//! assert_eq!(report.segments, 2);
//! assert!(moved[0].iter().zip(&a).all(|(m, p)| (m.x_m - p.x_m).abs() < 0.2));
//! ```

use mag_map::{build_map, GridConfig, MagMap, SurveyPoint};
use serde::{Deserialize, Serialize};

use crate::survey::SamplePlacement;
use crate::FusionError;

/// Settings of the survey co-registration (`survey.coregistration` in a pipeline config).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CoregConfig {
    /// Whether the survey walks are co-registered before gridding. Default false.
    pub enabled: bool,
    /// Number of groups the walks are split into (walk index modulo this); each group is
    /// corrected against the map of the others. Capped at the number of walks (then
    /// leave-one-walk-out); at least 2. Default 5.
    pub groups: usize,
    /// Rounds of correction (each rebuilds the groups' maps from the previous round's
    /// positions). Default 2.
    pub iterations: usize,
    /// Largest displacement halfway between two marks, along or across the chord,
    /// metres. Default 1.5.
    pub max_shift_m: f64,
    /// Largest displacement as a share of the chord (at most 1/π keeps the samples in
    /// order along it). Default 0.3.
    pub max_shift_chord: f64,
    /// Grid step of the search, metres (at least 1 mm, and at most 10 000 steps either
    /// way). Default 0.1.
    pub step_m: f64,
    /// Prior standard deviation of the displacement halfway between marks, metres.
    /// Default 1.0.
    pub prior_sigma_m: f64,
    /// Length over which survey samples count as one independent measurement, metres.
    /// Default 1.0.
    pub correlation_m: f64,
    /// Whether to search across the chord too (after along it). Default false.
    pub cross_track: bool,
    /// A segment is searched only when at least this share of its samples (and
    /// [`CoregConfig::min_samples`]) lie on covered map. Default 0.6.
    pub min_covered: f64,
    /// Least number of covered samples of a searched segment. Default 10.
    pub min_samples: usize,
    /// A walk is moved only when the map of the others explains at least this share of
    /// its field's variation along its segments at its placement
    /// ([`explained_fraction`]): where the walks disagree at their marks (the map
    /// explains little), the search would fit noise. Default 0.3.
    pub min_explained: f64,
    /// A segment is moved only when the displacement lowers `J` by at least this much
    /// against none (`J` is twice a negative log-likelihood if each correlation length
    /// carries one residual of variance `c_ref`, so 2 is Akaike's penalty for one
    /// parameter; `c` sums both channels, so with independent channels of `c_ref / 2`
    /// each the data term is half of it; with [`CoregConfig::cross_track`] there are two
    /// parameters but the same threshold): keeps walks that already agree where they
    /// are. Default 2.
    pub min_gain: f64,
}

impl Default for CoregConfig {
    fn default() -> Self {
        Self {
            enabled: false,
            groups: 5,
            iterations: 2,
            max_shift_m: 1.5,
            max_shift_chord: 0.3,
            step_m: 0.1,
            prior_sigma_m: 1.0,
            correlation_m: 1.0,
            cross_track: false,
            min_covered: 0.6,
            min_samples: 10,
            min_explained: 0.3,
            min_gain: 2.0,
        }
    }
}

/// The displacement found for one segment of one walk.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct SegmentShift {
    /// Index of the walk in the input.
    pub walk: usize,
    /// Index of the segment's first mark in the walk's marks.
    pub segment: usize,
    /// Chord length, metres.
    pub chord_m: f64,
    /// Displacement halfway between the marks along the chord, metres.
    pub along_m: f64,
    /// Displacement halfway between the marks across the chord (to the left), metres.
    pub cross_m: f64,
    /// `c(α, β) / c(0, 0)` at the chosen displacement (1 = no gain).
    pub cost_ratio: f64,
}

/// What [`coregister`] did.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct CoregReport {
    /// Mark-to-mark segments (different marks) over all walks.
    pub segments: usize,
    /// Segments searched in the last round (enough covered samples).
    pub searched: usize,
    /// Maps built (groups × rounds).
    pub maps_built: usize,
    /// The last round's displacement of every searched segment.
    pub shifts: Vec<SegmentShift>,
}

/// Most grid steps of the search on either side of zero (see [`CoregConfig::step_m`]).
const MAX_GRID_STEPS: usize = 10_000;

/// One mark-to-mark segment of a walk: a range of its samples.
#[derive(Debug, Clone, Copy)]
struct Segment {
    segment: usize,
    start: usize,
    end: usize,
    chord: [f64; 2],
    chord_m: f64,
}

/// The segments with two different marks, in sample order.
fn segments_of(placements: &[SamplePlacement]) -> Vec<Segment> {
    let mut out = Vec::new();
    let mut start = 0;
    while start < placements.len() {
        let p = placements[start];
        let mut end = start + 1;
        while end < placements.len() && placements[end].segment == p.segment {
            end += 1;
        }
        let chord = [p.to_m[0] - p.from_m[0], p.to_m[1] - p.from_m[1]];
        let chord_m = chord[0].hypot(chord[1]);
        if chord_m > 1e-6 && chord_m.is_finite() {
            out.push(Segment {
                segment: p.segment,
                start,
                end,
                chord,
                chord_m,
            });
        }
        start = end;
    }
    out
}

/// Sample `i` of a segment displaced by `(along, cross)` halfway between its marks.
fn displaced(
    seg: &Segment,
    p: &SurveyPoint,
    pl: &SamplePlacement,
    along_m: f64,
    cross_m: f64,
) -> [f64; 2] {
    let (ux, uy) = (seg.chord[0] / seg.chord_m, seg.chord[1] / seg.chord_m);
    let taper = (std::f64::consts::PI * pl.frac.clamp(0.0, 1.0)).sin();
    [
        p.x_m + taper * (along_m * ux - cross_m * uy),
        p.y_m + taper * (along_m * uy + cross_m * ux),
    ]
}

/// Mean squared residual of a segment's samples (displaced) against the map, about the
/// mean residual per channel; the mean squared sample value about its mean per channel
/// (the same samples); and the number of covered samples.
fn segment_cost(
    map: &MagMap,
    seg: &Segment,
    points: &[SurveyPoint],
    placements: &[SamplePlacement],
    along_m: f64,
    cross_m: f64,
) -> (f64, f64, usize) {
    let (mut n, mut s1, mut s2) = (0usize, [0.0f64; 2], 0.0f64);
    let (mut v1, mut v2) = ([0.0f64; 2], 0.0f64);
    for i in seg.start..seg.end {
        let [x, y] = displaced(seg, &points[i], &placements[i], along_m, cross_m);
        if let Some(m) = map.sample(x, y) {
            for c in 0..2 {
                let v = f64::from(points[i].value_ut[c]);
                let r = v - f64::from(m.value[c]);
                s1[c] += r;
                s2 += r * r;
                v1[c] += v;
                v2 += v * v;
            }
            n += 1;
        }
    }
    if n == 0 {
        return (f64::INFINITY, 0.0, 0);
    }
    let nf = n as f64;
    let var = (s2 - (s1[0] * s1[0] + s1[1] * s1[1]) / nf) / nf;
    let value_var = (v2 - (v1[0] * v1[0] + v1[1] * v1[1]) / nf) / nf;
    (var.max(0.0), value_var.max(0.0), n)
}

/// The displacement of every searchable segment of one walk against `map` (a map that
/// does not contain the walk), starting from `start` (per segment of [`segments_of`], the
/// previous round's displacement; zeros at first). Returns per segment `(along, cross,
/// cost ratio)`, `None` where the segment is not searched.
fn walk_shifts(
    map: &MagMap,
    points: &[SurveyPoint],
    placements: &[SamplePlacement],
    segments: &[Segment],
    start: &[[f64; 2]],
    config: &CoregConfig,
) -> Vec<Option<(f64, f64, f64)>> {
    let base: Vec<(f64, usize)> = segments
        .iter()
        .map(|s| {
            let (c, _, n) = segment_cost(map, s, points, placements, 0.0, 0.0);
            (c, n)
        })
        .collect();
    let searchable = |s: &Segment, n: usize| {
        n >= config.min_samples.max(1) && n as f64 >= config.min_covered * (s.end - s.start) as f64
    };
    let mut c0: Vec<f64> = segments
        .iter()
        .zip(&base)
        .filter(|(s, (c, n))| searchable(s, *n) && c.is_finite())
        .map(|(_, (c, _))| *c)
        .collect();
    if c0.is_empty() || walk_explained(map, points, placements, segments) < config.min_explained {
        return vec![None; segments.len()];
    }
    c0.sort_by(f64::total_cmp);
    let c_ref = c0[c0.len() / 2].max(1e-6);
    let sigma2 = config.prior_sigma_m.max(1e-3).powi(2);
    let step = config.step_m.max(1e-3);
    segments
        .iter()
        .zip(&base)
        .zip(start)
        .map(|((seg, &(cost0, n0)), &[_, b0])| {
            if !searchable(seg, n0) || !cost0.is_finite() {
                return None;
            }
            let limit = config
                .max_shift_m
                .min(config.max_shift_chord * seg.chord_m)
                .max(0.0);
            // At most MAX_GRID_STEPS steps either way (a huge `max_shift_m` over a tiny
            // `step_m` would otherwise search for ever).
            let n_steps = (limit / step).floor().min(MAX_GRID_STEPS as f64) as i64;
            let objective = |a: f64, b: f64| {
                let (c, _, n) = segment_cost(map, seg, points, placements, a, b);
                if !searchable(seg, n) {
                    return f64::INFINITY;
                }
                let covered_m = seg.chord_m * n as f64 / (seg.end - seg.start) as f64;
                let n_eff = (covered_m / config.correlation_m.max(1e-3)).max(1.0);
                n_eff * c / c_ref + (a * a + b * b) / sigma2
            };
            let search = |fixed: f64, along: bool| {
                let mut best = (f64::INFINITY, 0.0f64);
                for k in -n_steps..=n_steps {
                    let v = k as f64 * step;
                    let j = if along {
                        objective(v, fixed)
                    } else {
                        objective(fixed, v)
                    };
                    // Ties go to the smaller displacement.
                    if j < best.0 || (j == best.0 && v.abs() < best.1.abs()) {
                        best = (j, v);
                    }
                }
                best
            };
            let b_start = if config.cross_track {
                b0.clamp(-limit, limit)
            } else {
                0.0
            };
            let (j_a, a) = search(b_start, true);
            let (j_ab, b) = if config.cross_track {
                search(a, false)
            } else {
                (j_a, 0.0)
            };
            // A displacement must beat none by `min_gain` (a model-selection penalty).
            let (a, b) = if objective(0.0, 0.0) - j_ab >= config.min_gain {
                (a, b)
            } else {
                (0.0, 0.0)
            };
            let (c, _, _) = segment_cost(map, seg, points, placements, a, b);
            Some((a, b, if cost0 > 0.0 { c / cost0 } else { 1.0 }))
        })
        .collect()
}

/// The share of a walk's along-segment field variation that the map explains at the
/// walk's placement: `1 − Σ residual variance / Σ value variance` over its segments
/// (both about each segment's mean, weighted by covered samples); `−∞` without covered
/// samples.
fn walk_explained(
    map: &MagMap,
    points: &[SurveyPoint],
    placements: &[SamplePlacement],
    segments: &[Segment],
) -> f64 {
    let (mut resid, mut value) = (0.0, 0.0);
    for s in segments {
        let (c, v, n) = segment_cost(map, s, points, placements, 0.0, 0.0);
        if n > 0 {
            resid += c * n as f64;
            value += v * n as f64;
        }
    }
    if value > 0.0 {
        1.0 - resid / value
    } else {
        f64::NEG_INFINITY
    }
}

/// The share of a walk's field variation along its segments that `map` explains at the
/// walk's placement (see [`CoregConfig::min_explained`]); `−∞` without covered samples.
pub fn explained_fraction(
    map: &MagMap,
    points: &[SurveyPoint],
    placements: &[SamplePlacement],
) -> f64 {
    if points.len() != placements.len() {
        return f64::NEG_INFINITY;
    }
    walk_explained(map, points, placements, &segments_of(placements))
}

/// The samples of a walk displaced per segment (`shifts` per segment of
/// [`segments_of`]).
fn apply(
    points: &[SurveyPoint],
    placements: &[SamplePlacement],
    segments: &[Segment],
    shifts: &[[f64; 2]],
) -> Vec<SurveyPoint> {
    let mut out = points.to_vec();
    for (seg, &[a, b]) in segments.iter().zip(shifts) {
        for i in seg.start..seg.end {
            let [x_m, y_m] = displaced(seg, &points[i], &placements[i], a, b);
            out[i].x_m = x_m;
            out[i].y_m = y_m;
        }
    }
    out
}

/// One walk's samples moved to agree with `map` (which must not contain them): the
/// correction [`coregister`] applies to one walk in one round, for callers that build
/// their own maps (e.g. a leave-one-mark-out check). Returns the moved samples and the
/// shift of every searched segment (`walk` 0).
pub fn coregister_walk(
    map: &MagMap,
    points: &[SurveyPoint],
    placements: &[SamplePlacement],
    config: &CoregConfig,
) -> (Vec<SurveyPoint>, Vec<SegmentShift>) {
    if points.len() != placements.len() {
        return (points.to_vec(), Vec::new());
    }
    let segments = segments_of(placements);
    let start = vec![[0.0; 2]; segments.len()];
    let found = walk_shifts(map, points, placements, &segments, &start, config);
    let shifts: Vec<[f64; 2]> = found
        .iter()
        .map(|f| f.map_or([0.0; 2], |(a, b, _)| [a, b]))
        .collect();
    let report = segments
        .iter()
        .zip(&found)
        .filter_map(|(s, f)| {
            f.map(|(a, b, r)| SegmentShift {
                walk: 0,
                segment: s.segment,
                chord_m: s.chord_m,
                along_m: a,
                cross_m: b,
                cost_ratio: r,
            })
        })
        .collect();
    (apply(points, placements, &segments, &shifts), report)
}

/// Co-registers survey walks (`tracks[w]` placed as `placements[w]` says, e.g. from
/// [`crate::survey::survey_points`]' report) against each other; returns the moved
/// samples (same order and values) and what was done. Walks whose placements do not
/// match their samples in number are left as they are (still in the others' maps);
/// walks beyond `placements` too (in every group's map). With [`CoregConfig::enabled`]
/// false, or fewer than two walks, the samples are returned unchanged.
pub fn coregister(
    tracks: &[Vec<SurveyPoint>],
    placements: &[Vec<SamplePlacement>],
    grid: &GridConfig,
    config: &CoregConfig,
) -> Result<(Vec<Vec<SurveyPoint>>, CoregReport), FusionError> {
    let n = tracks.len().min(placements.len());
    let segments: Vec<Vec<Segment>> = (0..n)
        .map(|w| {
            if tracks[w].len() == placements[w].len() {
                segments_of(&placements[w])
            } else {
                Vec::new()
            }
        })
        .collect();
    let mut report = CoregReport {
        segments: segments.iter().map(Vec::len).sum(),
        ..CoregReport::default()
    };
    let mut current: Vec<Vec<SurveyPoint>> = tracks.to_vec();
    let groups = config.groups.clamp(2, n.max(2));
    if !config.enabled || n < 2 {
        return Ok((current, report));
    }
    let mut shifts: Vec<Vec<[f64; 2]>> = segments.iter().map(|s| vec![[0.0; 2]; s.len()]).collect();
    for _ in 0..config.iterations {
        let mut next_shifts = shifts.clone();
        report.shifts.clear();
        report.searched = 0;
        for g in 0..groups {
            let members: Vec<usize> = (0..n).filter(|w| w % groups == g).collect();
            // Walks beyond `placements` are in no group: in every group's map.
            let others: Vec<&[SurveyPoint]> = (0..current.len())
                .filter(|w| *w >= n || w % groups != g)
                .map(|w| current[w].as_slice())
                .filter(|t| !t.is_empty())
                .collect();
            if members.is_empty() || others.is_empty() {
                continue;
            }
            let (map, _) = build_map(&others, grid)?;
            report.maps_built += 1;
            for &w in &members {
                let found = walk_shifts(
                    &map,
                    &tracks[w],
                    &placements[w],
                    &segments[w],
                    &shifts[w],
                    config,
                );
                for (k, f) in found.iter().enumerate() {
                    next_shifts[w][k] = f.map_or([0.0; 2], |(a, b, _)| [a, b]);
                    if let Some((a, b, r)) = f {
                        report.searched += 1;
                        report.shifts.push(SegmentShift {
                            walk: w,
                            segment: segments[w][k].segment,
                            chord_m: segments[w][k].chord_m,
                            along_m: *a,
                            cross_m: *b,
                            cost_ratio: *r,
                        });
                    }
                }
            }
        }
        shifts = next_shifts;
        for w in 0..n {
            current[w] = apply(&tracks[w], &placements[w], &segments[w], &shifts[w]);
        }
    }
    report.shifts.sort_by_key(|s| (s.walk, s.segment));
    Ok((current, report))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A smooth synthetic field with structure at 1-3 m, `[m_h, m_v]` µT.
    fn field(x: f64, y: f64) -> [f32; 2] {
        [
            (20.0 + 5.0 * (1.1 * x).sin() + 3.0 * (0.7 * y + 0.3 * x).cos()) as f32,
            (-30.0 + 4.0 * (0.9 * x + 0.5).cos() + 2.0 * (1.7 * y).sin()) as f32,
        ]
    }

    /// A survey walk along `y = y_m` from `x = 0` to 24 m (or back), marks every 6 m, 20
    /// samples per metre of chord at a constant time step; between two marks the walker's
    /// true fraction of the chord at time fraction `τ` is
    /// `τ + a (sin πτ + 0.3 sin 2πτ) / π` (`a` per segment from `speed`: slowing down or
    /// hurrying), while the samples are placed at `τ` (time interpolation). Returns the
    /// placed samples (values from the true positions), their placements and their true
    /// positions.
    #[allow(clippy::type_complexity)]
    fn walk(
        y_m: f64,
        backwards: bool,
        speed: &mut impl FnMut() -> f64,
    ) -> (Vec<SurveyPoint>, Vec<SamplePlacement>, Vec<[f64; 2]>) {
        let xs: Vec<f64> = (0..5).map(|k| 6.0 * k as f64).collect();
        let xs: Vec<f64> = if backwards {
            xs.into_iter().rev().collect()
        } else {
            xs
        };
        let (mut points, mut placements, mut truth) = (Vec::new(), Vec::new(), Vec::new());
        for (segment, w) in xs.windows(2).enumerate() {
            let a = speed();
            let n = 120;
            for i in 0..n {
                let tau = i as f64 / n as f64;
                let g = tau
                    + a * ((std::f64::consts::PI * tau).sin()
                        + 0.3 * (2.0 * std::f64::consts::PI * tau).sin())
                        / std::f64::consts::PI;
                let x_true = w[0] + g * (w[1] - w[0]);
                let x_placed = w[0] + tau * (w[1] - w[0]);
                points.push(SurveyPoint {
                    x_m: x_placed,
                    y_m,
                    value_ut: field(x_true, y_m),
                });
                placements.push(SamplePlacement {
                    t_s: (segment * n + i) as f64 * 0.05,
                    segment,
                    from_m: [w[0], y_m],
                    to_m: [w[1], y_m],
                    frac: tau,
                });
                truth.push([x_true, y_m]);
            }
        }
        (points, placements, truth)
    }

    fn mean_error(points: &[Vec<SurveyPoint>], truth: &[Vec<[f64; 2]>]) -> f64 {
        let (mut sum, mut n) = (0.0, 0usize);
        for (p, t) in points.iter().zip(truth) {
            for (q, [x, y]) in p.iter().zip(t) {
                sum += (q.x_m - x).hypot(q.y_m - y);
                n += 1;
            }
        }
        sum / n as f64
    }

    /// Ten walks on lines 0.25 m apart, each segment with its own speed profile.
    #[allow(clippy::type_complexity)]
    fn survey() -> (
        Vec<Vec<SurveyPoint>>,
        Vec<Vec<SamplePlacement>>,
        Vec<Vec<[f64; 2]>>,
    ) {
        let mut state = 12345u64;
        let mut speed = move || {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((state >> 11) as f64 / (1u64 << 53) as f64 - 0.5) * 1.4 // −0.7..0.7
        };
        let (mut tracks, mut placements, mut truth) = (Vec::new(), Vec::new(), Vec::new());
        for k in 0..10 {
            let (p, pl, t) = walk(-1.0 + 0.25 * (k % 9) as f64, k % 2 == 1, &mut speed);
            tracks.push(p);
            placements.push(pl);
            truth.push(t);
        }
        (tracks, placements, truth)
    }

    #[test]
    fn coregistration_moves_distorted_walks_towards_the_truth() {
        let (tracks, placements, truth) = survey();
        let before = mean_error(&tracks, &truth);
        assert!(before > 0.2, "the test survey is distorted: {before} m");
        let config = CoregConfig {
            enabled: true,
            ..CoregConfig::default()
        };
        let (moved, report) =
            coregister(&tracks, &placements, &GridConfig::default(), &config).unwrap();
        assert_eq!(report.segments, 40);
        assert_eq!(report.maps_built, 10);
        assert!(report.searched >= 20, "{} searched", report.searched);
        let after = mean_error(&moved, &truth);
        // The found displacements point the right way where the distortion is large.
        let (mut large, mut right_way, mut wrong_way) = (0, 0, 0);
        for s in &report.shifts {
            let k = s.segment * 120 + 60;
            let sign = if s.walk % 2 == 1 { -1.0 } else { 1.0 };
            let true_m = (truth[s.walk][k][0] - tracks[s.walk][k].x_m) * sign;
            if true_m.abs() > 0.5 {
                large += 1;
                right_way += usize::from(s.along_m * true_m > 0.0);
                wrong_way += usize::from(s.along_m * true_m < 0.0);
            }
        }
        assert!(
            large >= 10 && right_way * 10 >= large * 6 && wrong_way * 10 <= large,
            "{right_way} right and {wrong_way} wrong of {large}"
        );
        assert!(after < 0.85 * before, "mean error {before} m → {after} m");
        // Values and order kept; samples stay on their chord (no cross-track search).
        for (m, t) in moved.iter().zip(&tracks) {
            assert_eq!(m.len(), t.len());
            for (a, b) in m.iter().zip(t) {
                assert_eq!(a.value_ut, b.value_ut);
                assert_eq!(a.y_m, b.y_m);
            }
        }
        // Off, or a gate no walk passes: nothing moves.
        for config in [
            CoregConfig::default(),
            CoregConfig {
                enabled: true,
                min_explained: 1.1,
                ..CoregConfig::default()
            },
        ] {
            let (same, _) =
                coregister(&tracks, &placements, &GridConfig::default(), &config).unwrap();
            assert_eq!(same, tracks);
        }
    }

    #[test]
    fn walks_that_agree_stay_put_and_the_shift_is_capped() {
        // The same survey without distortion: the truth is the placement.
        let mut zero = || 0.0;
        let (mut tracks, mut placements) = (Vec::new(), Vec::new());
        for k in 0..6 {
            let (p, pl, _) = walk(-0.5 + 0.25 * k as f64, k % 2 == 0, &mut zero);
            tracks.push(p);
            placements.push(pl);
        }
        let config = CoregConfig {
            enabled: true,
            max_shift_m: 0.4,
            ..CoregConfig::default()
        };
        let (moved, report) =
            coregister(&tracks, &placements, &GridConfig::default(), &config).unwrap();
        assert!(report.searched > 0);
        for s in &report.shifts {
            assert!(s.along_m.abs() <= 0.4 + 1e-9, "{s:?}");
        }
        let shift: f64 = moved
            .iter()
            .zip(&tracks)
            .flat_map(|(m, t)| m.iter().zip(t).map(|(a, b)| (a.x_m - b.x_m).abs()))
            .fold(0.0, f64::max);
        assert!(shift < 0.25, "largest move {shift} m");
    }

    #[test]
    fn walks_without_placements_stay_but_are_in_the_maps() {
        // Walk 0 is distorted; walk 1 lies far away; walk 2 (no placements) runs along
        // walk 0: only its map can correct walk 0.
        let mut k = 0;
        let mut speed = || {
            k += 1;
            if k % 2 == 0 {
                0.6
            } else {
                -0.6
            }
        };
        let (a, pa, _) = walk(0.0, false, &mut speed);
        let (b, pb, _) = walk(50.0, false, &mut speed);
        let (c, _, _) = walk(0.25, true, &mut || 0.0);
        let config = CoregConfig {
            enabled: true,
            ..CoregConfig::default()
        };
        let tracks = [a.clone(), b.clone(), c.clone()];
        let (moved, report) =
            coregister(&tracks, &[pa.clone(), pb], &GridConfig::default(), &config).unwrap();
        assert_eq!(moved[2], c, "a walk without placements is not moved");
        assert_eq!(moved[1], b, "nothing to agree with, nothing moves");
        assert!(
            report
                .shifts
                .iter()
                .any(|s| s.walk == 0 && s.along_m != 0.0),
            "walk 0 not corrected against walk 2: {report:?}"
        );
        // Placements that do not match the samples in number: the walk stays.
        let (moved, _) = coregister(
            &[a.clone(), c.clone()],
            &[pa[1..].to_vec(), Vec::new()],
            &GridConfig::default(),
            &config,
        )
        .unwrap();
        assert_eq!(moved[0], a);
    }

    #[test]
    fn segments_skip_standing_and_follow_sample_order() {
        let pl = |segment: usize, to: [f64; 2]| SamplePlacement {
            segment,
            to_m: to,
            ..SamplePlacement::default()
        };
        let placements = [
            pl(0, [1.0, 0.0]),
            pl(0, [1.0, 0.0]),
            pl(1, [0.0, 0.0]),
            pl(2, [0.0, 2.0]),
        ];
        let s = segments_of(&placements);
        assert_eq!(s.len(), 2);
        assert_eq!((s[0].segment, s[0].start, s[0].end), (0, 0, 2));
        assert_eq!(
            (s[1].segment, s[1].start, s[1].end, s[1].chord_m),
            (2, 3, 4, 2.0)
        );
    }
}

//! Per-track feature offsets, estimated where survey tracks overlap (a crossover
//! adjustment).
//!
//! Survey walks made on different days, phones or magnetometer calibrations disagree by a
//! nearly constant offset per walk and channel. Gridded together, such walks make a
//! patchwork: steps and false gradients wherever one walk's samples meet another's. The
//! model here, over square cells of [`TrackOffsets::cell_m`], is
//!
//! `v(track t, cell c, heading ψ) = f(c) + o_t [+ a_t cos ψ + b_t sin ψ]`
//!
//! per channel, where `ψ` is the track's direction of travel (from its own positions) and
//! the bracketed heading terms are optional ([`TrackOffsets::heading_terms`]). They are
//! the first-order effect of a hard-iron (bias) error of the magnetometer in the phone's
//! frame: held pointing along the walk, the phone turns the bias error with the heading,
//! and `m_h` changes by its projection on the local horizontal field. The entries are the
//! mean of a track's samples per cell (and, with heading terms, per 45° sector of
//! heading); `f` and the track parameters are fitted by alternating least squares (each
//! cell's `f` the mean of its entries' corrected values; each track's parameters a
//! weighted least-squares fit of its entries' values minus `f`, with a small ridge on
//! `a, b` so that a track walked in one direction only gets no heading terms). Only
//! cells that two or more tracks pass through take part
//! ([`TrackOffsets::shared_cells_only`]: a cell holding one track's entries only cannot
//! tell its offset, and for its heading terms compares passes side by side). A track
//! with fewer than
//! [`TrackOffsets::min_shared_cells`] cells shared with *another* track keeps zero
//! parameters: its own passes in other directions do not count, since the two passes of
//! a line walked out and back lie side by side, and across a gradient they differ without
//! any bias (on the synthetic surveys this alone fitted heading terms of up to 2.4 µT).
//! The overall level is not observable: the gauge puts the median `o` of each connected
//! group of tracks at zero, so a typical track keeps its level. Finally
//! ([`TrackOffsets::shrinkage`]) every parameter is shrunk towards zero by what the data
//! support: by `τ² / (τ² + s²)`, `s²` its variance from the track's residuals, `τ²` the
//! spread of the parameters over all tracks beyond their errors; optionally
//! ([`TrackOffsets::gradient_allowance`]) `s²` also counts what the field's gradient
//! inside the cells, times how far each entry lies from its cell's other entries, alone
//! makes of the parameter.

use serde::{Deserialize, Serialize};

/// Settings of the per-track offset estimate of [`build_map`](crate::build_map).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TrackOffsets {
    /// Estimate one offset per track and channel and subtract it before gridding.
    /// Default `true` (with [`heading_terms`](Self::heading_terms) and
    /// [`shrinkage`](Self::shrinkage)): on the 14 folds of `xtask cv` with the session-6
    /// defaults the MM/INS mean goes, off → on, ILC F1 5.64 → 5.34 m, F2 4.62 → 4.62,
    /// IPIN 2.00 → 1.95 (p75 2.88 → 2.78), the false accepts 10 / 21 / 0 → 8 / 9 / 1; the
    /// synthetic maps do not change (their tracks carry no offsets and get none).
    /// `docs/results.md`, `## Track offsets by default` and the cv section's "Session 6".
    pub enabled: bool,
    /// Also estimate heading terms `a cos ψ + b sin ψ` per track and channel (`ψ` the
    /// direction of travel). Default `true` (the map's agreement with the held-out IPIN
    /// walks, `m_h` R² 0.15 → 0.35 with the offsets alone / with heading terms).
    pub heading_terms: bool,
    /// Side of the square cells in which tracks are compared, metres. Default 1.0.
    pub cell_m: f64,
    /// A track needs at least this many cells shared with other tracks to get
    /// parameters. Default 5.
    pub min_shared_cells: usize,
    /// Alternating least-squares sweeps. Default 200.
    pub iterations: usize,
    /// Leave out of the map every track whose RMS residual against the fit (its cell
    /// entries minus the cell field and its own parameters, both channels) exceeds this,
    /// µT. Default `None` (keep all).
    pub max_track_residual_ut: Option<f64>,
    /// Shrink every estimated parameter towards zero by what the data support (an
    /// empirical-Bayes estimate): each track's offset (and, separately, its heading terms)
    /// is multiplied by `τ² / (τ² + s²)`, where `s²` is the parameter's variance from the
    /// track's own fit residuals (corrected for the cell means the track itself takes part
    /// in, and inflated for the residuals' correlation along the track) and `τ²` the
    /// spread of the true parameters, estimated over all tracks as the mean square
    /// estimate minus the mean `s²` (zero when the estimates are no larger than their
    /// errors: then nothing is applied). Default `true`.
    pub shrinkage: bool,
    /// Compare a cell's entries at one point: each entry's value is carried along its own
    /// piece of track (by the slope of its samples) to the point nearest to all the
    /// entries' pieces, and entries passing farther than this from it are left out,
    /// metres (`None`: compare the entries' plain means wherever they lie in the cell).
    /// Without it, two walks side by side through a cell differ by the gradient across
    /// them, which the fit takes for an offset (with 0.25 m the planar-field test of the
    /// gridding passes with offsets on; without, it fails). Default `None`: on the 14 cv
    /// folds 0.25 / 0.5 / 2 m gave an MM/INS Σ of 13.24 / 12.97 / 13.19 m against 12.89 m
    /// without, and more false accepts (ILC F2 26 / 14 / 20 against 10).
    pub max_lateral_m: Option<f64>,
    /// Fit only in cells that two or more (eligible) tracks pass through. With `false`
    /// (the behaviour before session 8) a cell holding one track's entries of two heading
    /// sectors takes part too, though it says nothing of the track's offset (it cancels
    /// against the cell's own mean) and compares, for the heading terms, two passes side
    /// by side; its entries still counted in the parameters' variances `s²`, which came
    /// out far too small, so that the shrinkage kept offsets fitted to the field's
    /// variation across a cell (synthetic building B with the survey placed along the PDR
    /// track: 5.0 and −2.0 µT on walks without any, `s²` 0.04 µT² from ~1000 entries per
    /// walk of which ~70 were shared; with `true` `s²` is 8-17 µT² and both are shrunk to
    /// zero). Default `true` (on the 14 cv folds MM/INS Σ 11.92 → 11.95 m, +0.03 ± 0.02;
    /// false accepts 8 / 9 / 1 → 9 / 7 / 1: `docs/results.md`, `### Track offsets in a
    /// strong gradient`; with the reach-back on, Σ 11.84 → 11.87, `## Session 8 (lead)`).
    pub shared_cells_only: bool,
    /// With [`shrinkage`](Self::shrinkage), add to every parameter's variance `s²` the
    /// square of what the field's variation inside the cells alone makes of it: each
    /// entry differs from its cell's mean by `g · d` without any error (`g` the cell's
    /// gradient from all tracks' samples there, each track about its own mean; `d` from
    /// the cell's mean entry position to the entry's), which the fit turns into
    /// `N⁻¹ Σ w x g · d`. For walks side by side in a strong gradient (test
    /// `walks_side_by_side_in_a_strong_gradient_get_no_offsets`: heading terms 0.65 → 0.20
    /// µT with [`shared_cells_only`](Self::shared_cells_only)). Default `false`: on the
    /// 14 cv folds it loses on IPIN, MM/INS 1.95 → 2.03 m (+0.07 ± 0.02), Σ 11.95 →
    /// 12.00 m, false accepts 9 / 7 / 1 → 13 / 17 / 0 (`docs/results.md`, `### Track
    /// offsets in a strong gradient`); with the reach-back on, IPIN 1.88 → 1.98 m
    /// (+0.10 ± 0.05), Σ 11.87 → 11.95 m (`### Review of session 8's code`).
    pub gradient_allowance: bool,
}

impl Default for TrackOffsets {
    fn default() -> Self {
        Self {
            enabled: true,
            heading_terms: true,
            cell_m: 1.0,
            min_shared_cells: 5,
            iterations: 200,
            max_track_residual_ut: None,
            shrinkage: true,
            max_lateral_m: None,
            shared_cells_only: true,
            gradient_allowance: false,
        }
    }
}

/// Parameters of one track: per channel `[o, a, b]`, µT.
pub(crate) type TrackParams = [[f64; 3]; 2];

/// A usable sample keyed by (cell x, cell y, track, heading sector).
#[derive(Debug, Clone, Copy)]
struct Keyed {
    key: (i64, i64, usize, u8),
    sample: usize,
    x: [f64; 3],
}

/// One entry: the mean of a track's samples in one cell (and heading sector).
#[derive(Debug, Clone, Copy)]
struct Entry {
    cell: usize,
    track: usize,
    /// Index of the entry's first sample (orders a track's entries in time).
    first_sample: usize,
    /// The entry's samples as a line through the cell.
    chord: Chord,
    weight: f64,
    /// Regressors `[1, cos ψ, sin ψ]` (means over the entry's samples).
    x: [f64; 3],
    value: [f64; 2],
}

/// An entry's samples as a straight piece of track: centroid, unit direction (principal
/// axis of the positions), half extent along it, and the values' slope along it per
/// channel (µT/m).
#[derive(Debug, Clone, Copy)]
struct Chord {
    centroid: [f64; 2],
    dir: [f64; 2],
    half_m: f64,
    slope: [f64; 2],
}

fn chord_of(
    samples: impl Iterator<Item = usize> + Clone,
    positions: &[[f64; 2]],
    values: &[[f64; 2]],
    mean: [f64; 2],
) -> Chord {
    let (mut c, mut n) = ([0.0f64; 2], 0.0);
    for k in samples.clone() {
        c[0] += positions[k][0];
        c[1] += positions[k][1];
        n += 1.0;
    }
    c = c.map(|v| v / n);
    let (mut sxx, mut sxy, mut syy) = (0.0, 0.0, 0.0);
    for k in samples.clone() {
        let (dx, dy) = (positions[k][0] - c[0], positions[k][1] - c[1]);
        sxx += dx * dx;
        sxy += dx * dy;
        syy += dy * dy;
    }
    let angle = 0.5 * (2.0 * sxy).atan2(sxx - syy);
    let dir = [angle.cos(), angle.sin()];
    let (mut ss, mut half) = (0.0, 0.0f64);
    let mut sv = [0.0f64; 2];
    for k in samples {
        let s = (positions[k][0] - c[0]) * dir[0] + (positions[k][1] - c[1]) * dir[1];
        ss += s * s;
        half = half.max(s.abs());
        sv[0] += s * (values[k][0] - mean[0]);
        sv[1] += s * (values[k][1] - mean[1]);
    }
    let slope = if ss > 1e-6 {
        sv.map(|v| v / ss)
    } else {
        [0.0; 2]
    };
    Chord {
        centroid: c,
        dir,
        half_m: half,
        slope,
    }
}

/// Brings the entries of every cell to one point (see [`TrackOffsets::max_lateral_m`]):
/// the point nearest to all their chords in the least-squares sense (their centroids'
/// mean when the chords are parallel); each entry's value is moved along its own chord to
/// the foot of that point, by its slope; entries whose chord passes farther than
/// `limit_m` from the point, or whose foot lies more than `limit_m` beyond the chord's
/// ends, are dropped.
fn align_in_cells(entries: &mut Vec<Entry>, limit_m: f64) {
    let mut keep = vec![true; entries.len()];
    let mut lo = 0;
    while lo < entries.len() {
        let mut hi = lo;
        while hi < entries.len() && entries[hi].cell == entries[lo].cell {
            hi += 1;
        }
        // Σ (I − u uᵀ) P = Σ (I − u uᵀ) c.
        let (mut a, mut b) = ([[0.0f64; 2]; 2], [0.0f64; 2]);
        let mut mean = [0.0f64; 2];
        for e in &entries[lo..hi] {
            let (u, c) = (e.chord.dir, e.chord.centroid);
            let m = [
                [1.0 - u[0] * u[0], -u[0] * u[1]],
                [-u[0] * u[1], 1.0 - u[1] * u[1]],
            ];
            for i in 0..2 {
                for j in 0..2 {
                    a[i][j] += m[i][j];
                }
                b[i] += m[i][0] * c[0] + m[i][1] * c[1];
                mean[i] += c[i] / (hi - lo) as f64;
            }
        }
        let det = a[0][0] * a[1][1] - a[0][1] * a[1][0];
        let trace = a[0][0] + a[1][1];
        // Well conditioned: the smaller eigenvalue is a fair share of the trace.
        let p = if det > 0.05 * trace * trace {
            [
                (a[1][1] * b[0] - a[0][1] * b[1]) / det,
                (a[0][0] * b[1] - a[1][0] * b[0]) / det,
            ]
        } else {
            mean
        };
        for (i, e) in entries[lo..hi].iter_mut().enumerate() {
            let (u, c) = (e.chord.dir, e.chord.centroid);
            let (dx, dy) = (p[0] - c[0], p[1] - c[1]);
            let along = dx * u[0] + dy * u[1];
            let lateral = (dx * u[1] - dy * u[0]).abs();
            if lateral > limit_m || along.abs() > e.chord.half_m + limit_m {
                keep[lo + i] = false;
                continue;
            }
            e.value[0] += e.chord.slope[0] * along;
            e.value[1] += e.chord.slope[1] * along;
        }
        lo = hi;
    }
    let mut k = 0;
    entries.retain(|_| {
        k += 1;
        keep[k - 1]
    });
}

/// Direction of travel of every sample of a track, from the points about 0.5 m before and
/// after it along the track (`None` while standing or on a track shorter than that).
pub(crate) fn travel_directions(positions: &[[f64; 2]]) -> Vec<Option<f64>> {
    const HALF_BASE_M: f64 = 0.5;
    let n = positions.len();
    let mut walked = Vec::with_capacity(n);
    let mut d = 0.0;
    for k in 0..n {
        if k > 0 {
            let (p, q) = (positions[k - 1], positions[k]);
            d += (q[0] - p[0]).hypot(q[1] - p[1]);
        }
        walked.push(d);
    }
    let (mut lo, mut hi) = (0usize, 0usize);
    let mut out = Vec::with_capacity(n);
    for k in 0..n {
        while lo < k && walked[lo + 1] <= walked[k] - HALF_BASE_M {
            lo += 1;
        }
        hi = hi.max(k);
        while hi + 1 < n && walked[hi] < walked[k] + HALF_BASE_M {
            hi += 1;
        }
        let (p, q) = (positions[lo], positions[hi]);
        let (dx, dy) = (q[0] - p[0], q[1] - p[1]);
        out.push((dx.hypot(dy) >= HALF_BASE_M).then(|| dy.atan2(dx)));
    }
    out
}

/// Heading regressors of every sample: `[1, cos ψ, sin ψ]`, the last known direction
/// carried over standing samples (`[1, 0, 0]` before any), and whether the direction was
/// measured there.
fn regressors(positions: &[[f64; 2]]) -> Vec<([f64; 3], bool)> {
    let mut last = [1.0, 0.0, 0.0];
    travel_directions(positions)
        .into_iter()
        .map(|d| match d {
            Some(psi) => {
                last = [1.0, psi.cos(), psi.sin()];
                (last, true)
            }
            None => (last, false),
        })
        .collect()
}

/// What [`estimate`] found.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Estimate {
    /// Per track (zero for tracks without enough overlap).
    pub params: Vec<TrackParams>,
    /// Tracks that got parameters.
    pub solved: usize,
    /// Per track: RMS residual of its entries against the fit, µT (`None` when unsolved).
    pub residual_ut: Vec<Option<f64>>,
}

/// Per-track parameters from samples (`positions`, `values`) grouped by track:
/// `tracks[t]` is the index range of track `t`.
pub(crate) fn estimate(
    positions: &[[f64; 2]],
    values: &[[f64; 2]],
    tracks: &[std::ops::Range<usize>],
    config: &TrackOffsets,
) -> Estimate {
    let n_tracks = tracks.len();
    let mut params: Vec<TrackParams> = vec![[[0.0; 3]; 2]; n_tracks];
    let none = |params: Vec<TrackParams>| Estimate {
        params,
        solved: 0,
        residual_ut: vec![None; n_tracks],
    };
    if !config.enabled || n_tracks < 2 || !(config.cell_m > 0.0) {
        return none(params);
    }
    let n_par = if config.heading_terms { 3 } else { 1 };
    // (cell key, track, sector) per usable sample, sorted.
    let cell_of = |v: f64| (v / config.cell_m).floor() as i64;
    let mut keyed: Vec<Keyed> = Vec::new();
    for (t, r) in tracks.iter().enumerate() {
        let regs = regressors(&positions[r.clone()]);
        for (k, (x, measured)) in r.clone().zip(regs) {
            if config.heading_terms && !measured {
                continue;
            }
            let sector = if config.heading_terms {
                let psi = x[2].atan2(x[1]);
                ((psi + std::f64::consts::PI) / std::f64::consts::FRAC_PI_4).floor() as u8 % 8
            } else {
                0
            };
            let p = positions[k];
            keyed.push(Keyed {
                key: (cell_of(p[0]), cell_of(p[1]), t, sector),
                sample: k,
                x,
            });
        }
    }
    keyed.sort_unstable_by_key(|k| (k.key, k.sample));
    let gradients = if config.gradient_allowance {
        cell_gradients(&keyed, positions, values)
    } else {
        Vec::new()
    };
    let mut entries: Vec<Entry> = Vec::new();
    let mut cell = 0usize;
    let mut start = 0;
    while start < keyed.len() {
        let key = keyed[start].key;
        if start > 0 && (keyed[start - 1].key.0, keyed[start - 1].key.1) != (key.0, key.1) {
            cell += 1;
        }
        let mut end = start;
        let (mut v, mut x) = ([0.0f64; 2], [0.0f64; 3]);
        while end < keyed.len() && keyed[end].key == key {
            let s = values[keyed[end].sample];
            v[0] += s[0];
            v[1] += s[1];
            for (xi, ki) in x.iter_mut().zip(keyed[end].x) {
                *xi += ki;
            }
            end += 1;
        }
        let n = (end - start) as f64;
        let value = v.map(|vi| vi / n);
        let chord = chord_of(
            keyed[start..end].iter().map(|k| k.sample),
            positions,
            values,
            value,
        );
        entries.push(Entry {
            cell,
            track: key.2,
            first_sample: keyed[start].sample,
            weight: 1.0,
            x: x.map(|xi| xi / n),
            value,
            chord,
        });
        start = end;
    }
    let n_cells = cell + 1;
    if let Some(limit_m) = config.max_lateral_m {
        align_in_cells(&mut entries, limit_m);
    }

    // Eligible tracks: enough cells shared with another track (a track's own entries of
    // other heading sectors do not count: one walk out and back along a line compares
    // the line's two sides, not two walks); then only cells with two or more eligible
    // tracks (with `shared_cells_only`; else two or more entries of eligible tracks).
    // Entries are sorted by cell, then track: each track counts once per cell.
    let mut tracks_in_cell = vec![0usize; n_cells];
    for (i, e) in entries.iter().enumerate() {
        if first_of_track_in_cell(&entries, i) {
            tracks_in_cell[e.cell] += 1;
        }
    }
    let mut shared = vec![0usize; n_tracks];
    for (i, e) in entries.iter().enumerate() {
        if first_of_track_in_cell(&entries, i) && tracks_in_cell[e.cell] >= 2 {
            shared[e.track] += 1;
        }
    }
    let min_shared = config.min_shared_cells.max(1);
    entries.retain(|e| shared[e.track] >= min_shared);
    // Entries per cell, or with `shared_cells_only` eligible tracks per cell.
    let mut per_cell = vec![0usize; n_cells];
    for (i, e) in entries.iter().enumerate() {
        if !config.shared_cells_only || first_of_track_in_cell(&entries, i) {
            per_cell[e.cell] += 1;
        }
    }
    entries.retain(|e| per_cell[e.cell] >= 2);
    if entries.is_empty() {
        return none(params);
    }
    let mut by_track: Vec<Vec<usize>> = vec![Vec::new(); n_tracks];
    for (i, e) in entries.iter().enumerate() {
        by_track[e.track].push(i);
    }

    // Alternating least squares.
    let mut f = vec![[0.0f64; 2]; n_cells];
    let mut wsum = vec![0.0f64; n_cells];
    for _ in 0..config.iterations.max(1) {
        cell_means(&entries, &params, n_par, &mut f, &mut wsum);
        for (t, idx) in by_track.iter().enumerate() {
            if idx.is_empty() {
                continue;
            }
            let (nm, rhs) =
                normal_equations(&entries, idx, n_par, |e, c| e.value[c] - f[e.cell][c]);
            for c in 0..2 {
                if let Some(sol) = solve(&nm, &rhs[c], n_par) {
                    params[t][c] = sol;
                }
            }
        }
    }

    // Residuals against the final fit (the gauge below changes nothing of them).
    cell_means(&entries, &params, n_par, &mut f, &mut wsum);
    let residual_ut: Vec<Option<f64>> = by_track
        .iter()
        .enumerate()
        .map(|(t, idx)| {
            if idx.is_empty() {
                return None;
            }
            let (mut ss, mut w) = (0.0, 0.0);
            for &i in idx {
                let e = entries[i];
                for (c, fc) in f[e.cell].iter().enumerate() {
                    ss += e.weight * (e.value[c] - fc - model(&params[t], &e.x, c, n_par)).powi(2);
                }
                w += 2.0 * e.weight;
            }
            Some((ss / w).sqrt())
        })
        .collect();

    let variances: Vec<Option<TrackParams>> = if config.shrinkage {
        let centroids = (config.gradient_allowance).then(|| cell_centroids(&entries, n_cells));
        by_track
            .iter()
            .enumerate()
            .map(|(t, idx)| {
                let mut v = param_variances(&entries, idx, &params[t], &f, &wsum, n_par)?;
                if let Some(centroids) = &centroids {
                    let e = explained(&entries, idx, &gradients, centroids, n_par)?;
                    for (vc, ec) in v.iter_mut().zip(e) {
                        for (vj, ej) in vc.iter_mut().zip(ec) {
                            *vj += ej * ej;
                        }
                    }
                }
                Some(v)
            })
            .collect()
    } else {
        vec![None; n_tracks]
    };

    // Gauge: median offset zero within each connected group of tracks.
    let mut parent: Vec<usize> = (0..n_tracks).collect();
    fn root(parent: &mut [usize], mut i: usize) -> usize {
        while parent[i] != i {
            parent[i] = parent[parent[i]];
            i = parent[i];
        }
        i
    }
    let mut first_in_cell = vec![usize::MAX; n_cells];
    for e in &entries {
        let first = first_in_cell[e.cell];
        if first == usize::MAX {
            first_in_cell[e.cell] = e.track;
        } else {
            let (a, b) = (root(&mut parent, first), root(&mut parent, e.track));
            parent[a] = b;
        }
    }
    let solved: Vec<bool> = by_track.iter().map(|v| !v.is_empty()).collect();
    let mut groups: std::collections::BTreeMap<usize, Vec<usize>> = Default::default();
    for t in (0..n_tracks).filter(|&t| solved[t]) {
        groups.entry(root(&mut parent, t)).or_default().push(t);
    }
    for members in groups.values() {
        for c in [0usize, 1] {
            let mut v: Vec<f64> = members.iter().map(|&t| params[t][c][0]).collect();
            v.sort_by(f64::total_cmp);
            let m = v.len();
            let median = if m % 2 == 1 {
                v[m / 2]
            } else {
                0.5 * (v[m / 2 - 1] + v[m / 2])
            };
            for &t in members {
                params[t][c][0] -= median;
            }
        }
    }
    for (p, ok) in params.iter_mut().zip(&solved) {
        if !ok {
            *p = [[0.0; 3]; 2];
        }
    }
    if config.shrinkage {
        shrink(&mut params, &variances, n_par);
    }
    Estimate {
        params,
        solved: solved.iter().filter(|s| **s).count(),
        residual_ut,
    }
}

/// Whether entry `i` is the first of its track in its cell (entries sorted by cell, then
/// track).
fn first_of_track_in_cell(entries: &[Entry], i: usize) -> bool {
    i == 0 || entries[i - 1].cell != entries[i].cell || entries[i - 1].track != entries[i].track
}

/// The normal equations `N θ = r` of one track's weighted least-squares fit over its
/// entries `idx` (per channel `r`, `N` shared), `target(e, c)` the value fitted for entry
/// `e` and channel `c`; with the fit's ridge on the heading terms, 10 % of the track's
/// weight.
fn normal_equations(
    entries: &[Entry],
    idx: &[usize],
    n_par: usize,
    target: impl Fn(&Entry, usize) -> f64,
) -> ([[f64; 3]; 3], [[f64; 3]; 2]) {
    let mut nm = [[0.0f64; 3]; 3];
    let mut rhs = [[0.0f64; 3]; 2];
    let mut wt = 0.0;
    for &i in idx {
        let e = &entries[i];
        wt += e.weight;
        for (a, row) in nm.iter_mut().enumerate().take(n_par) {
            for (b, nab) in row.iter_mut().enumerate().take(n_par) {
                *nab += e.weight * e.x[a] * e.x[b];
            }
            for (c, r) in rhs.iter_mut().enumerate() {
                r[a] += e.weight * e.x[a] * target(e, c);
            }
        }
    }
    for (a, row) in nm.iter_mut().enumerate().take(n_par).skip(1) {
        row[a] += 0.1 * wt;
    }
    (nm, rhs)
}

/// Variances `s²` of one track's parameters `[o, a, b]` per channel, µT² (`None` for a
/// track without entries). From the track's residuals against the fit: each squared
/// residual divided by `1 − w / W` (the share of its cell's mean the entry does not
/// make itself, which the residual lacks), the variance inflated by `(1 + ρ) / (1 − ρ)`
/// for the lag-one correlation `ρ` of the residuals in walking order (neighbouring cells
/// of a walk share its position errors), times the diagonal of the inverse of the
/// normal matrix built with the same `1 − w / W` weights and the fit's ridge.
fn param_variances(
    entries: &[Entry],
    idx: &[usize],
    p: &TrackParams,
    f: &[[f64; 2]],
    wsum: &[f64],
    n_par: usize,
) -> Option<TrackParams> {
    if idx.is_empty() {
        return None;
    }
    let mut order = idx.to_vec();
    order.sort_by_key(|&i| entries[i].first_sample);
    let keep = |e: &Entry| (1.0 - e.weight / wsum[e.cell]).max(0.05);
    let mut nm = [[0.0f64; 3]; 3];
    let mut wt = 0.0;
    for &i in &order {
        let e = &entries[i];
        let k = keep(e);
        wt += e.weight;
        for (a, row) in nm.iter_mut().enumerate().take(n_par) {
            for (b, nab) in row.iter_mut().enumerate().take(n_par) {
                *nab += k * e.weight * e.x[a] * e.x[b];
            }
        }
    }
    for (a, row) in nm.iter_mut().enumerate().take(n_par).skip(1) {
        row[a] += 0.1 * wt;
    }
    let mut inv_diag = [0.0f64; 3];
    for (j, d) in inv_diag.iter_mut().enumerate().take(n_par) {
        let mut unit = [0.0f64; 3];
        unit[j] = 1.0;
        *d = solve(&nm, &unit, n_par)?[j];
    }
    let dof = (order.len() as f64 - n_par as f64).max(1.0);
    let mut out: TrackParams = [[0.0; 3]; 2];
    for (c, row) in out.iter_mut().enumerate() {
        let r: Vec<f64> = order
            .iter()
            .map(|&i| {
                let e = &entries[i];
                e.value[c] - f[e.cell][c] - model(p, &e.x, c, n_par)
            })
            .collect();
        let ss: f64 = r.iter().map(|x| x * x).sum();
        let sigma2 = order
            .iter()
            .zip(&r)
            .map(|(&i, x)| entries[i].weight * x * x / keep(&entries[i]))
            .sum::<f64>()
            / dof;
        let lag1: f64 = r.windows(2).map(|w| w[0] * w[1]).sum();
        let rho = if ss > 0.0 {
            (lag1 / ss).clamp(0.0, 0.95)
        } else {
            0.0
        };
        let inflation = (1.0 + rho) / (1.0 - rho);
        for j in 0..n_par {
            row[j] = sigma2 * inflation * inv_diag[j];
        }
    }
    Some(out)
}

/// Per cell (in the order the entries number them): the field's gradient per channel,
/// `grad[c] = [dM_c/dx, dM_c/dy]`, the least-squares plane through all samples of all
/// tracks in the cell, each track about its own mean (so that the tracks' offsets, which
/// are what is sought, do not tilt it: it comes from how each track's own samples change
/// across the cell, its passes of all headings together). When the samples lie nearly on one line only the gradient along it
/// is taken (the one across is not observed, nor needed: the entries differ little
/// across).
fn cell_gradients(
    keyed: &[Keyed],
    positions: &[[f64; 2]],
    values: &[[f64; 2]],
) -> Vec<[[f64; 2]; 2]> {
    let mut out = Vec::new();
    let mut start = 0;
    while start < keyed.len() {
        let (cx, cy) = (keyed[start].key.0, keyed[start].key.1);
        let (mut cpp, mut cpv) = ([[0.0f64; 2]; 2], [[0.0f64; 2]; 2]);
        // Each track about its own means: a track's offset does not tilt the plane.
        while start < keyed.len() && (keyed[start].key.0, keyed[start].key.1) == (cx, cy) {
            let t = keyed[start].key.2;
            let mut end = start;
            while end < keyed.len()
                && keyed[end].key.0 == cx
                && keyed[end].key.1 == cy
                && keyed[end].key.2 == t
            {
                end += 1;
            }
            let n = (end - start) as f64;
            let (mut mp, mut mv) = ([0.0f64; 2], [0.0f64; 2]);
            for k in &keyed[start..end] {
                let (p, v) = (positions[k.sample], values[k.sample]);
                for i in 0..2 {
                    mp[i] += p[i] / n;
                    mv[i] += v[i] / n;
                }
            }
            for k in &keyed[start..end] {
                let (p, v) = (positions[k.sample], values[k.sample]);
                let d = [p[0] - mp[0], p[1] - mp[1]];
                for i in 0..2 {
                    for j in 0..2 {
                        cpp[i][j] += d[i] * d[j];
                        // cpv[c][j]: channel c against coordinate j.
                        cpv[i][j] += (v[i] - mv[i]) * d[j];
                    }
                }
            }
            start = end;
        }
        let det = cpp[0][0] * cpp[1][1] - cpp[0][1] * cpp[1][0];
        let trace = cpp[0][0] + cpp[1][1];
        let mut grad = [[0.0f64; 2]; 2];
        if trace > 1e-9 {
            if det > 1e-3 * trace * trace {
                for (g, r) in grad.iter_mut().zip(&cpv) {
                    g[0] = (cpp[1][1] * r[0] - cpp[0][1] * r[1]) / det;
                    g[1] = (cpp[0][0] * r[1] - cpp[1][0] * r[0]) / det;
                }
            } else {
                // Along the principal axis u only: g = u (u · r) / λ.
                let angle = 0.5 * (2.0 * cpp[0][1]).atan2(cpp[0][0] - cpp[1][1]);
                let u = [angle.cos(), angle.sin()];
                let lambda = cpp[0][0] * u[0] * u[0]
                    + 2.0 * cpp[0][1] * u[0] * u[1]
                    + cpp[1][1] * u[1] * u[1];
                for (g, r) in grad.iter_mut().zip(&cpv) {
                    let along = (r[0] * u[0] + r[1] * u[1]) / lambda.max(1e-12);
                    *g = [along * u[0], along * u[1]];
                }
            }
        }
        out.push(grad);
    }
    out
}

/// Per cell: the weighted mean of its entries' centroids.
fn cell_centroids(entries: &[Entry], n_cells: usize) -> Vec<[f64; 2]> {
    let mut acc = vec![([0.0f64; 2], 0.0f64); n_cells];
    for e in entries {
        let a = &mut acc[e.cell];
        a.0[0] += e.weight * e.chord.centroid[0];
        a.0[1] += e.weight * e.chord.centroid[1];
        a.1 += e.weight;
    }
    acc.into_iter()
        .map(|(c, w)| c.map(|v| v / w.max(1e-12)))
        .collect()
}

/// What the field's variation inside the cells alone makes of one track's parameters,
/// µT (`None` for a track without entries): an entry whose samples lie, on average, `d`
/// from the mean of its cell's entries differs from the cell's mean by `g · d` (`g` the
/// cell's gradient, [`cell_gradients`]) without any error, and the least-squares fit
/// `θ = N⁻¹ Σ w x (v − f)` turns these differences into `N⁻¹ Σ_e w_e x_e g · d_e`.
fn explained(
    entries: &[Entry],
    idx: &[usize],
    gradients: &[[[f64; 2]; 2]],
    centroids: &[[f64; 2]],
    n_par: usize,
) -> Option<TrackParams> {
    if idx.is_empty() {
        return None;
    }
    let (nm, rhs) = normal_equations(entries, idx, n_par, |e, c| {
        let c0 = centroids[e.cell];
        let d = [e.chord.centroid[0] - c0[0], e.chord.centroid[1] - c0[1]];
        let g = gradients.get(e.cell).map_or([0.0; 2], |g| g[c]);
        g[0] * d[0] + g[1] * d[1]
    });
    let mut out: TrackParams = [[0.0; 3]; 2];
    for (o, r) in out.iter_mut().zip(&rhs) {
        *o = solve(&nm, r, n_par)?;
    }
    Some(out)
}

/// Empirical-Bayes shrinkage of the solved tracks' parameters (see
/// [`TrackOffsets::shrinkage`]): per channel, the offsets and the heading terms
/// separately.
fn shrink(params: &mut [TrackParams], variances: &[Option<TrackParams>], n_par: usize) {
    let solved: Vec<usize> = (0..params.len())
        .filter(|&t| variances[t].is_some())
        .collect();
    if solved.is_empty() {
        return;
    }
    let groups: &[&[usize]] = if n_par > 1 { &[&[0], &[1, 2]] } else { &[&[0]] };
    for c in 0..2 {
        for js in groups {
            // s² of track t for this group: the mean over its parameters.
            let s2 = |t: usize| -> f64 {
                let v = variances[t].map_or(0.0, |v| js.iter().map(|&j| v[c][j]).sum::<f64>());
                v / js.len() as f64
            };
            let n = (solved.len() * js.len()) as f64;
            let mean_sq: f64 = solved
                .iter()
                .map(|&t| js.iter().map(|&j| params[t][c][j].powi(2)).sum::<f64>())
                .sum::<f64>()
                / n;
            let mean_s2: f64 = solved.iter().map(|&t| s2(t)).sum::<f64>() / solved.len() as f64;
            let tau2 = (mean_sq - mean_s2).max(0.0);
            for &t in &solved {
                let s = s2(t);
                let factor = if tau2 + s > 0.0 {
                    tau2 / (tau2 + s)
                } else {
                    1.0
                };
                for &j in js.iter() {
                    params[t][c][j] *= factor;
                }
            }
        }
    }
}

/// Subtracts each track's modelled offset from its samples' values.
pub(crate) fn apply(
    positions: &[[f64; 2]],
    values: &mut [[f64; 2]],
    tracks: &[std::ops::Range<usize>],
    params: &[TrackParams],
) {
    for (r, p) in tracks.iter().zip(params) {
        if *p == [[0.0; 3]; 2] {
            continue;
        }
        let regs = regressors(&positions[r.clone()]);
        for (k, (x, _)) in r.clone().zip(regs) {
            for c in 0..2 {
                values[k][c] -= p[c][0] * x[0] + p[c][1] * x[1] + p[c][2] * x[2];
            }
        }
    }
}

/// The track model `θ · x` of one channel (the first `n_par` regressors).
fn model(p: &TrackParams, x: &[f64; 3], c: usize, n_par: usize) -> f64 {
    (0..n_par).map(|j| p[c][j] * x[j]).sum()
}

/// The field of every cell: the weighted mean over its entries of value minus their
/// track's model (`f`, with the weights summed in `wsum`; both overwritten).
fn cell_means(
    entries: &[Entry],
    params: &[TrackParams],
    n_par: usize,
    f: &mut [[f64; 2]],
    wsum: &mut [f64],
) {
    f.iter_mut().for_each(|v| *v = [0.0; 2]);
    wsum.iter_mut().for_each(|v| *v = 0.0);
    for e in entries {
        let p = &params[e.track];
        for (c, fc) in f[e.cell].iter_mut().enumerate() {
            *fc += e.weight * (e.value[c] - model(p, &e.x, c, n_par));
        }
        wsum[e.cell] += e.weight;
    }
    for (v, w) in f.iter_mut().zip(wsum.iter()) {
        v[0] /= w;
        v[1] /= w;
    }
}

/// Solves the leading `n x n` block of `a x = b` (symmetric, Cholesky); `None` when not
/// positive definite.
fn solve(a: &[[f64; 3]; 3], b: &[f64; 3], n: usize) -> Option<[f64; 3]> {
    let mut l = [[0.0f64; 3]; 3];
    for i in 0..n {
        for j in 0..=i {
            let s: f64 = (0..j).map(|k| l[i][k] * l[j][k]).sum();
            if i == j {
                let d = a[i][i] - s;
                if !(d > 1e-12) {
                    return None;
                }
                l[i][i] = d.sqrt();
            } else {
                l[i][j] = (a[i][j] - s) / l[j][j];
            }
        }
    }
    let mut y = [0.0f64; 3];
    for i in 0..n {
        let s: f64 = (0..i).map(|k| l[i][k] * y[k]).sum();
        y[i] = (b[i] - s) / l[i][i];
    }
    let mut x = [0.0f64; 3];
    for i in (0..n).rev() {
        let s: f64 = (i + 1..n).map(|k| l[k][i] * x[k]).sum();
        x[i] = (y[i] - s) / l[i][i];
    }
    Some(x)
}

#[cfg(test)]
mod tests {
    use super::*;

    type Samples = (Vec<[f64; 2]>, Vec<[f64; 2]>, Vec<std::ops::Range<usize>>);

    fn field(x: f64, y: f64) -> [f64; 2] {
        [
            20.0 + 3.0 * (0.7 * x).sin() + y,
            -30.0 + 2.0 * (0.5 * y).cos(),
        ]
    }

    /// Tracks through a common area, each with its own offset and heading terms (the
    /// `m_h` channel only), walked out and back.
    fn setup(truth: &[TrackParams]) -> Samples {
        let (mut pos, mut val, mut ranges) = (vec![], vec![], vec![]);
        for (t, p) in truth.iter().enumerate() {
            let start = pos.len();
            let angle = t as f64 * 0.7;
            for k in 0..800 {
                // Out along the line, then back 0.2 m beside it.
                let (s, side, dir) = if k < 400 {
                    (-10.0 + k as f64 * 0.05, 0.0, angle)
                } else {
                    (
                        10.0 - (k - 400) as f64 * 0.05,
                        0.2,
                        angle + std::f64::consts::PI,
                    )
                };
                let q = [
                    s * angle.cos() - side * angle.sin(),
                    s * angle.sin() + side * angle.cos() + 0.3 * t as f64,
                ];
                let f = field(q[0], q[1]);
                let x = [1.0, dir.cos(), dir.sin()];
                pos.push(q);
                val.push([
                    f[0] + p[0][0] * x[0] + p[0][1] * x[1] + p[0][2] * x[2],
                    f[1] + p[1][0],
                ]);
            }
            ranges.push(start..pos.len());
        }
        (pos, val, ranges)
    }

    #[test]
    fn disabled_gives_zeros() {
        let truth = [[[1.0, 0.0, 0.0], [2.0, 0.0, 0.0]]; 3];
        let (p, v, r) = setup(&truth);
        let off = TrackOffsets {
            enabled: false,
            ..TrackOffsets::default()
        };
        let est = estimate(&p, &v, &r, &off);
        let (o, n) = (est.params, est.solved);
        assert_eq!(n, 0);
        assert!(o.iter().all(|x| *x == [[0.0; 3]; 2]));
    }

    /// Largest error of the offsets `o` of channel `c` after removing the median.
    fn relative_errors(est: &[TrackParams], truth: &[TrackParams], c: usize) -> f64 {
        let mut d: Vec<f64> = est
            .iter()
            .zip(truth)
            .map(|(e, t)| e[c][0] - t[c][0])
            .collect();
        d.sort_by(f64::total_cmp);
        let median = d[d.len() / 2];
        d.iter().map(|x| (x - median).abs()).fold(0.0, f64::max)
    }

    #[test]
    fn recovers_relative_offsets_of_crossing_lines() {
        let truth: Vec<TrackParams> =
            [[0.0, 0.0], [3.0, -2.0], [-4.0, 1.0], [1.0, 5.0], [0.5, 0.5]]
                .iter()
                .map(|o| [[o[0], 0.0, 0.0], [o[1], 0.0, 0.0]])
                .collect();
        let (p, v, r) = setup(&truth);
        let cfg = TrackOffsets {
            enabled: true,
            cell_m: 0.5,
            min_shared_cells: 1,
            ..TrackOffsets::default()
        };
        let est = estimate(&p, &v, &r, &cfg);
        let (o, n) = (est.params, est.solved);
        assert_eq!(n, truth.len());
        for c in 0..2 {
            let worst = relative_errors(&o, &truth, c);
            assert!(worst < 0.5, "channel {c}: {o:?}");
        }
    }

    #[test]
    fn recovers_heading_terms() {
        let truth: Vec<TrackParams> = (0..6)
            .map(|t| {
                let t = t as f64;
                [
                    [t - 2.0, 4.0 * (t * 1.3).cos(), 4.0 * (t * 1.3).sin()],
                    [1.0 - t, 0.0, 0.0],
                ]
            })
            .collect();
        let (p, v, r) = setup(&truth);
        // Each track's heading terms come from its own out and back passes 0.2 m apart
        // (the field's gradient across them is small here), which `shared_cells_only`
        // leaves out.
        let cfg = TrackOffsets {
            enabled: true,
            heading_terms: true,
            cell_m: 0.5,
            min_shared_cells: 1,
            shared_cells_only: false,
            ..TrackOffsets::default()
        };
        let est = estimate(&p, &v, &r, &cfg);
        let (o, n) = (est.params, est.solved);
        assert_eq!(n, truth.len());
        // Each track walks one line out and back: only the heading term along its line,
        // `a cos θ + b sin θ`, is observable; the ridge shrinks it by about 10 %.
        for (t, (e, p)) in o.iter().zip(&truth).enumerate() {
            let th = t as f64 * 0.7;
            let along = |q: &TrackParams| q[0][1] * th.cos() + q[0][2] * th.sin();
            let (got, want) = (along(e), along(p));
            assert!(
                (got - want).abs() < 0.15 * want.abs() + 0.3,
                "track {t}: heading term {got:.2} µT, injected {want:.2} µT"
            );
        }
        // Without heading terms the constant model cannot absorb them.
        let o1 = estimate(
            &p,
            &v,
            &r,
            &TrackOffsets {
                heading_terms: false,
                ..cfg
            },
        )
        .params;
        assert!(o1.iter().all(|p| p[0][1] == 0.0 && p[0][2] == 0.0));
    }

    #[test]
    fn directions_follow_the_track() {
        let pts: Vec<[f64; 2]> = (0..100).map(|k| [0.05 * k as f64, 0.0]).collect();
        let d = travel_directions(&pts);
        assert!(d.iter().all(|x| x.is_some_and(|a| a.abs() < 1e-9)));
        let back: Vec<[f64; 2]> = pts.iter().rev().copied().collect();
        let d = travel_directions(&back);
        assert!(d[50].is_some_and(|a| (a.abs() - std::f64::consts::PI).abs() < 1e-9));
        let still = vec![[1.0, 1.0]; 20];
        assert!(travel_directions(&still).iter().all(Option::is_none));
    }
}

//! Per-track feature offsets, estimated where survey tracks overlap (a crossover
//! adjustment).
//!
//! Survey walks made on different days, phones or magnetometer calibrations disagree by a
//! nearly constant offset per walk and channel. Gridded together, such walks make a
//! patchwork: steps and false gradients wherever one walk's samples meet another's. The
//! model here is `v(track t, cell c) = f(c) + o_t + noise` over square cells of
//! [`TrackOffsets::cell_m`]: per track and cell the mean of its samples; `f` and `o`
//! by least squares (Gauss-Seidel over the tracks: each track's offset is the weighted
//! mean, over the cells it shares, of its value minus the mean of the *other* tracks
//! there, weight `(n_c - 1) / n_c` for `n_c` tracks in the cell, which is the exact
//! least-squares update). A track sharing fewer than
//! [`TrackOffsets::min_shared_cells`] cells with others keeps offset 0. The overall level
//! is not observable: the gauge puts the median offset of each connected group of
//! tracks at zero, so a typical track is left unchanged.

use serde::{Deserialize, Serialize};

/// Settings of the per-track offset estimate of [`build_map`](crate::build_map).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TrackOffsets {
    /// Estimate one offset per track and channel and subtract it before gridding.
    /// Default `false`.
    pub enabled: bool,
    /// Side of the square cells in which tracks are compared, metres. Default 1.0.
    pub cell_m: f64,
    /// A track needs at least this many cells shared with other tracks to get an offset.
    /// Default 5.
    pub min_shared_cells: usize,
    /// Gauss-Seidel sweeps over the tracks. Default 100.
    pub iterations: usize,
}

impl Default for TrackOffsets {
    fn default() -> Self {
        Self {
            enabled: false,
            cell_m: 1.0,
            min_shared_cells: 5,
            iterations: 100,
        }
    }
}

/// One (cell, track) entry: the mean of the track's samples in the cell.
#[derive(Debug, Clone, Copy)]
struct Entry {
    cell: usize,
    track: usize,
    value: [f64; 2],
}

/// Offsets, one per track (`[0, 0]` for tracks without enough overlap), and the number of
/// tracks that got one, from samples (`positions`, `values`) grouped by track:
/// `tracks[t]` is the index range of track `t`.
pub(crate) fn estimate(
    positions: &[[f64; 2]],
    values: &[[f64; 2]],
    tracks: &[std::ops::Range<usize>],
    config: &TrackOffsets,
) -> (Vec<[f64; 2]>, usize) {
    let n_tracks = tracks.len();
    let mut offsets = vec![[0.0f64; 2]; n_tracks];
    if !config.enabled || n_tracks < 2 || !(config.cell_m > 0.0) {
        return (offsets, 0);
    }
    // (cell key, track) -> mean value, by sorting.
    let cell_of = |v: f64| (v / config.cell_m).floor() as i64;
    let mut keyed: Vec<((i64, i64), usize, usize)> = Vec::new();
    for (t, r) in tracks.iter().enumerate() {
        for k in r.clone() {
            let p = positions[k];
            keyed.push(((cell_of(p[0]), cell_of(p[1])), t, k));
        }
    }
    keyed.sort_unstable();
    let mut entries: Vec<Entry> = Vec::new();
    let mut cell = 0usize;
    let mut start = 0;
    while start < keyed.len() {
        let (key, t, _) = keyed[start];
        let mut end = start;
        let mut acc = [0.0f64; 2];
        while end < keyed.len() && keyed[end].0 == key && keyed[end].1 == t {
            let v = values[keyed[end].2];
            acc[0] += v[0];
            acc[1] += v[1];
            end += 1;
        }
        let n = (end - start) as f64;
        if let Some(last) = keyed.get(start.wrapping_sub(1)) {
            if last.0 != key {
                cell += 1;
            }
        }
        entries.push(Entry {
            cell,
            track: t,
            value: [acc[0] / n, acc[1] / n],
        });
        start = end;
    }
    let n_cells = cell + 1;

    // Eligible tracks: enough cells shared with another track; then only cells that two
    // eligible tracks share.
    let mut tracks_in_cell = vec![0usize; n_cells];
    for e in &entries {
        tracks_in_cell[e.cell] += 1;
    }
    let mut shared = vec![0usize; n_tracks];
    for e in &entries {
        if tracks_in_cell[e.cell] >= 2 {
            shared[e.track] += 1;
        }
    }
    let eligible: Vec<bool> = shared
        .iter()
        .map(|&s| s >= config.min_shared_cells.max(1))
        .collect();
    entries.retain(|e| eligible[e.track]);
    tracks_in_cell.iter_mut().for_each(|n| *n = 0);
    for e in &entries {
        tracks_in_cell[e.cell] += 1;
    }
    entries.retain(|e| tracks_in_cell[e.cell] >= 2);
    if entries.is_empty() {
        return (offsets, 0);
    }

    // Per cell: sum of (value - offset) over its tracks. Per track: its entries.
    let mut sum = vec![[0.0f64; 2]; n_cells];
    for e in &entries {
        sum[e.cell][0] += e.value[0];
        sum[e.cell][1] += e.value[1];
    }
    let mut by_track: Vec<Vec<usize>> = vec![Vec::new(); n_tracks];
    for (i, e) in entries.iter().enumerate() {
        by_track[e.track].push(i);
    }
    for _ in 0..config.iterations {
        for t in 0..n_tracks {
            if by_track[t].is_empty() {
                continue;
            }
            let (mut num, mut den) = ([0.0f64; 2], 0.0f64);
            for &i in &by_track[t] {
                let e = entries[i];
                let n = tracks_in_cell[e.cell] as f64;
                let w = (n - 1.0) / n;
                for c in 0..2 {
                    let own = e.value[c] - offsets[t][c];
                    let others = (sum[e.cell][c] - own) / (n - 1.0);
                    num[c] += w * (e.value[c] - others);
                }
                den += w;
            }
            let new = [num[0] / den, num[1] / den];
            for &i in &by_track[t] {
                let cell = entries[i].cell;
                for c in 0..2 {
                    sum[cell][c] -= new[c] - offsets[t][c];
                }
            }
            offsets[t] = new;
        }
    }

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
        let f = first_in_cell[e.cell];
        if f == usize::MAX {
            first_in_cell[e.cell] = e.track;
        } else {
            let (a, b) = (root(&mut parent, f), root(&mut parent, e.track));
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
            let mut v: Vec<f64> = members.iter().map(|&t| offsets[t][c]).collect();
            v.sort_by(f64::total_cmp);
            let m = v.len();
            let median = if m % 2 == 1 {
                v[m / 2]
            } else {
                0.5 * (v[m / 2 - 1] + v[m / 2])
            };
            for &t in members {
                offsets[t][c] -= median;
            }
        }
    }
    for t in 0..n_tracks {
        if !solved[t] {
            offsets[t] = [0.0; 2];
        }
    }
    (offsets, solved.iter().filter(|s| **s).count())
}

#[cfg(test)]
mod tests {
    use super::*;

    type Samples = (Vec<[f64; 2]>, Vec<[f64; 2]>, Vec<std::ops::Range<usize>>);

    /// Tracks crossing a common area, each with its own offset.
    fn setup(offsets_ut: &[[f64; 2]]) -> Samples {
        let field = |x: f64, y: f64| {
            [
                20.0 + 3.0 * (0.7 * x).sin() + y,
                -30.0 + 2.0 * (0.5 * y).cos(),
            ]
        };
        let (mut pos, mut val, mut ranges) = (vec![], vec![], vec![]);
        for (t, o) in offsets_ut.iter().enumerate() {
            let start = pos.len();
            let angle = t as f64 * 0.7;
            for k in 0..400 {
                let s = -10.0 + k as f64 * 0.05;
                let p = [s * angle.cos(), s * angle.sin() + 0.3 * t as f64];
                let f = field(p[0], p[1]);
                pos.push(p);
                val.push([f[0] + o[0], f[1] + o[1]]);
            }
            ranges.push(start..pos.len());
        }
        (pos, val, ranges)
    }

    #[test]
    fn disabled_gives_zeros() {
        let (p, v, r) = setup(&[[1.0, 2.0], [-1.0, 0.0], [0.0, 0.0]]);
        let (o, n) = estimate(&p, &v, &r, &TrackOffsets::default());
        assert_eq!(n, 0);
        assert!(o.iter().all(|x| *x == [0.0, 0.0]));
    }

    #[test]
    fn recovers_relative_offsets_of_crossing_lines() {
        // Lines through a common centre, 0.3 m apart at each step: cells are shared
        // near the centre only, so the field varies within a cell and the estimate is
        // approximate.
        let truth = [[0.0, 0.0], [3.0, -2.0], [-4.0, 1.0], [1.0, 5.0], [0.5, 0.5]];
        let (p, v, r) = setup(&truth);
        let cfg = TrackOffsets {
            enabled: true,
            cell_m: 0.5,
            min_shared_cells: 1,
            ..TrackOffsets::default()
        };
        let (o, n) = estimate(&p, &v, &r, &cfg);
        assert_eq!(n, truth.len());
        // Relative offsets (gauge removed) within 0.5 µT.
        for c in 0..2 {
            let mut d: Vec<f64> = (0..truth.len()).map(|t| o[t][c] - truth[t][c]).collect();
            d.sort_by(f64::total_cmp);
            let median = d[d.len() / 2];
            for x in d {
                assert!((x - median).abs() < 0.5, "channel {c}: {o:?}");
            }
        }
    }
}

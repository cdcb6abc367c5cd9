//! Gridding of walking-survey samples into a [`MagMap`].
//!
//! A walking survey yields samples that are dense along each walked line (a few cm apart)
//! and sparse across lines (about 1 m apart). [`build_map`] turns them into a grid in
//! five steps:
//!
//! 1. **Along-track low-pass** (per track, optional): a centred moving average over a
//!    window of `lowpass_window_m` metres of *walked distance* (not of sample count, so
//!    standing still or changing pace does not change the filter). At a track's ends the
//!    window is truncated to the samples that exist.
//! 2. **Thinning**: samples falling into the same `thinning_cell_m` square are averaged
//!    (position and value) into one point. This bounds the triangulation's size by the
//!    surveyed area instead of the sampling rate, removes duplicate points, and averages
//!    down sensor noise where lines cross or the surveyor stood still.
//! 3. **Delaunay triangulation** of the thinned points (Bowyer-Watson with exact integer
//!    predicates, O(n log n); see the private `delaunay` module).
//! 4. **Piecewise-linear interpolation**: every node inside a triangle whose longest edge
//!    is at most `max_triangle_edge_m` gets the triangle's linear interpolant. This is
//!    linear interpolation *between* survey lines: across the gap a triangle spans two
//!    neighbouring lines, so values blend linearly from one line to the other. Triangles
//!    with a longer edge bridge gaps that were not surveyed and are dropped.
//! 5. **Edge fill**: nodes near samples but inside no kept triangle (beyond the ends of
//!    lines, beside the outermost lines) take the value of the nearest real sample
//!    (a nearest-neighbour fill: constant across, following the line's profile along it).
//!    It has zero gradient across, so it adds no false structure for the matcher, and it
//!    keeps the map's coverage about `max_extrapolation_m` wide around every sample.
//!
//! In every case a node farther than `max_extrapolation_m` from the nearest real sample
//! stays uncovered. The support byte of every node is its distance to the nearest real
//! (low-passed, unthinned) sample, quantised in units of
//! [`SUPPORT_UNIT_M`](crate::SUPPORT_UNIT_M). Distances come from a two-pass
//! nearest-sample propagation over the grid (8-neighbour sequential Euclidean distance
//! transform that carries the nearest sample's index), which is exact except in rare
//! configurations where it may overestimate by a small fraction of a node spacing.
//!
//! Why a triangulation and not, say, inverse-distance weighting or kriging: it is exactly
//! the paper's "linear interpolation" between lines, it is exact on planar fields, it
//! never overshoots the data (no new extrema), its cost is O(n log n), and dropping long
//! triangles gives a clear, geometric rule for where the data stops.

use serde::{Deserialize, Serialize};

use crate::delaunay;
use crate::gp::{self, GpConfig};
use crate::grid::{MAX_NODES, SUPPORT_UNCOVERED, SUPPORT_UNIT_M};
use crate::offsets::{self, TrackOffsets};
use crate::repeat::{survey_repeatability, Repeatability};
use crate::{MagMap, MapError};

/// One survey sample: map-frame position and the `[m_h, m_v]` feature (eq. 10).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SurveyPoint {
    /// Map-frame x (east / plan x), metres.
    pub x_m: f64,
    /// Map-frame y (north / plan y), metres.
    pub y_m: f64,
    /// `[m_h, m_v]`, µT.
    pub value_ut: [f32; 2],
}

/// Parameters of [`build_map`]. Every field has a default (the paper's 0.1 m grid);
/// in TOML or JSON, fields left out take their default.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct GridConfig {
    /// Node spacing, metres. Default 0.1 (the paper's grid).
    pub resolution_m: f64,
    /// A node farther than this from every real sample stays uncovered, metres.
    /// Default 1.5. At most 12.7 (the support byte's range).
    pub max_extrapolation_m: f64,
    /// Triangles with a longer edge are not used for interpolation, metres. Default 2.5:
    /// bridges survey lines up to about 2.4 m apart, and every point of a kept triangle
    /// is then within 2.5 / √3 ≈ 1.44 m of a vertex, inside the default extrapolation
    /// limit.
    pub max_triangle_edge_m: f64,
    /// Length of the along-track moving-average window, metres of walked distance;
    /// 0 switches the low-pass off. Default 0.2 (attenuates a 2 m wavelength by 1.6 %).
    pub lowpass_window_m: f64,
    /// Side of the squares within which samples are averaged before triangulation,
    /// metres. Default 0.1 (one point per grid cell along a line).
    pub thinning_cell_m: f64,
    /// Extra border around the samples' bounding box, metres. Default 1.5, so that the
    /// extrapolated band around the outermost samples fits on the grid.
    pub margin_m: f64,
    /// Per-track feature offsets estimated where tracks overlap and subtracted before
    /// gridding (on by default, with heading terms and shrinkage; see [`TrackOffsets`]).
    pub track_offsets: TrackOffsets,
    /// Gaussian-process regression of the interpolated nodes' values from the survey
    /// points (see [`GpConfig`]) instead of the triangles' linear interpolation (nodes
    /// filled from their nearest sample keep it); `None` (default) = off. It needs
    /// accurate survey positions: on the synthetic buildings MM/INS RMS 0.27 / 0.27 /
    /// 0.20 → 0.24 / 0.22 / 0.18 m, on the real sets' cv folds +0.5-0.6 m Σ
    /// (`docs/results.md`, "GP maps").
    #[serde(default)]
    pub gp: Option<GpConfig>,
}

impl Default for GridConfig {
    fn default() -> Self {
        Self {
            resolution_m: 0.1,
            max_extrapolation_m: 1.5,
            max_triangle_edge_m: 2.5,
            lowpass_window_m: 0.2,
            thinning_cell_m: 0.1,
            margin_m: 1.5,
            track_offsets: TrackOffsets::default(),
            gp: None,
        }
    }
}

impl GridConfig {
    /// Check every field's range.
    pub fn validate(&self) -> Result<(), MapError> {
        let max_extrapolation = 254.0 * SUPPORT_UNIT_M;
        let checks: [(&str, f64, f64, f64); 7] = [
            ("resolution_m", self.resolution_m, 1e-3, 1e3),
            (
                "max_extrapolation_m",
                self.max_extrapolation_m,
                0.0,
                max_extrapolation,
            ),
            ("max_triangle_edge_m", self.max_triangle_edge_m, 0.0, 1e3),
            ("lowpass_window_m", self.lowpass_window_m, 0.0, 1e3),
            ("thinning_cell_m", self.thinning_cell_m, 1e-3, 1e3),
            ("margin_m", self.margin_m, 0.0, 1e3),
            ("track_offsets.cell_m", self.track_offsets.cell_m, 1e-3, 1e3),
        ];
        let gp_checks: Vec<(&str, f64, f64, f64)> = match &self.gp {
            Some(g) => vec![
                ("gp.length_m", g.length_m, 1e-3, 1e3),
                ("gp.noise_ut", g.noise_ut, 1e-6, 1e3),
                ("gp.tile_m", g.tile_m, 1e-3, 1e3),
                ("gp.halo_m", g.halo_m, 0.0, 1e3),
                ("gp.thin_m", g.thin_m, 1e-3, 1e3),
                ("gp.max_points", g.max_points as f64, 3.0, 2000.0),
            ],
            None => Vec::new(),
        };
        for (name, value, lo, hi) in checks.into_iter().chain(gp_checks) {
            if !(value.is_finite() && value >= lo && value <= hi) {
                return Err(MapError::InvalidInput(format!(
                    "grid config: {name} = {value} is outside [{lo}, {hi}]"
                )));
            }
        }
        Ok(())
    }
}

/// What [`build_map`] did: counts for logs and reports.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BuildReport {
    /// Number of survey tracks given.
    pub tracks: usize,
    /// Samples given, over all tracks.
    pub samples_in: usize,
    /// Samples dropped for a non-finite position or value.
    pub samples_rejected: usize,
    /// Points left after thinning (triangulation vertices).
    pub thinned_points: usize,
    /// Delaunay triangles.
    pub triangles: usize,
    /// Triangles whose edges are all within `max_triangle_edge_m`.
    pub triangles_kept: usize,
    /// Nodes of the grid.
    pub nodes: usize,
    /// Covered nodes (`nodes_interpolated + nodes_nearest`).
    pub nodes_covered: usize,
    /// Covered nodes that lie inside a kept triangle.
    pub nodes_interpolated: usize,
    /// Covered nodes filled from their nearest sample (edge fill).
    pub nodes_nearest: usize,
    /// `nodes_covered / nodes`.
    pub covered_fraction: f64,
    /// The offset `[m_h, m_v]` subtracted from each track, µT, in input order (all zero
    /// when [`GridConfig::track_offsets`] is disabled).
    #[serde(default)]
    pub track_offsets_ut: Vec<[f32; 2]>,
    /// Amplitude `hypot(a, b)` of each track's heading terms `[m_h, m_v]`, µT (all zero
    /// unless [`TrackOffsets::heading_terms`] is on).
    #[serde(default)]
    pub track_heading_amplitude_ut: Vec<[f32; 2]>,
    /// Tracks that shared enough cells with others to get an offset.
    #[serde(default)]
    pub tracks_with_offset: usize,
    /// Each track's RMS residual against the offset fit, µT (`None` where it got none).
    #[serde(default)]
    pub track_residual_ut: Vec<Option<f32>>,
    /// Tracks left out for a residual above [`TrackOffsets::max_track_residual_ut`].
    #[serde(default)]
    pub tracks_dropped: usize,
    /// How well the survey tracks agree where they pass the same place
    /// ([`survey_repeatability`] at [`REPEAT_RADIUS_M`], on the samples as given).
    #[serde(default)]
    pub repeatability: Option<Repeatability>,
}

/// The pairing radius of the map build's [`survey_repeatability`], metres.
pub const REPEAT_RADIUS_M: f64 = 0.3;

/// A working point: position and feature in double precision.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Pt {
    pub(crate) x: f64,
    pub(crate) y: f64,
    pub(crate) v: [f64; 2],
}

const NO_SAMPLE: u32 = u32::MAX;

/// Grid scattered survey samples, one slice per survey track, into a map (see the
/// module documentation for the method). Errors on an invalid `config`, when no sample
/// is usable, or when the samples span an area too large for [`MagMap`]'s node limit.
pub fn build_map<T: AsRef<[SurveyPoint]>>(
    tracks: &[T],
    config: &GridConfig,
) -> Result<(MagMap, BuildReport), MapError> {
    config.validate()?;

    // 1. Finite samples, low-passed per track.
    let mut samples_in = 0usize;
    let mut samples_rejected = 0usize;
    let mut samples: Vec<Pt> = Vec::new();
    let mut track_buf: Vec<Pt> = Vec::new();
    let mut lowpass_buf = LowpassScratch::default();
    let mut ranges = Vec::with_capacity(tracks.len());
    for track in tracks {
        let track = track.as_ref();
        samples_in += track.len();
        track_buf.clear();
        for s in track {
            let ok = s.x_m.is_finite()
                && s.y_m.is_finite()
                && s.value_ut[0].is_finite()
                && s.value_ut[1].is_finite();
            if ok {
                track_buf.push(Pt {
                    x: s.x_m,
                    y: s.y_m,
                    v: [f64::from(s.value_ut[0]), f64::from(s.value_ut[1])],
                });
            } else {
                samples_rejected += 1;
            }
        }
        let start = samples.len();
        lowpass_into(
            &track_buf,
            config.lowpass_window_m,
            &mut lowpass_buf,
            &mut samples,
        );
        ranges.push(start..samples.len());
    }
    let mut tracks_dropped = 0usize;
    let (params, tracks_with_offset, residuals) = if config.track_offsets.enabled {
        let positions: Vec<[f64; 2]> = samples.iter().map(|p| [p.x, p.y]).collect();
        let mut values: Vec<[f64; 2]> = samples.iter().map(|p| p.v).collect();
        let est = offsets::estimate(&positions, &values, &ranges, &config.track_offsets);
        offsets::apply(&positions, &mut values, &ranges, &est.params);
        for (p, v) in samples.iter_mut().zip(values) {
            p.v = v;
        }
        if let Some(limit) = config.track_offsets.max_track_residual_ut {
            let mut kept = Vec::with_capacity(samples.len());
            for (r, res) in ranges.iter().zip(&est.residual_ut) {
                if res.is_some_and(|x| x > limit) {
                    tracks_dropped += 1;
                } else {
                    kept.extend_from_slice(&samples[r.clone()]);
                }
            }
            samples = kept;
        }
        (est.params, est.solved, est.residual_ut)
    } else {
        (
            vec![[[0.0; 3]; 2]; ranges.len()],
            0,
            vec![None; ranges.len()],
        )
    };
    if samples.is_empty() {
        return Err(MapError::InvalidInput(
            "no usable survey samples (empty input or all non-finite)".to_string(),
        ));
    }
    if samples.len() >= NO_SAMPLE as usize {
        return Err(MapError::InvalidInput(format!(
            "{} samples exceed the gridder's limit",
            samples.len()
        )));
    }

    // Grid geometry: bounding box plus margin, origin on a multiple of the resolution.
    let (mut xmin, mut ymin) = (f64::INFINITY, f64::INFINITY);
    let (mut xmax, mut ymax) = (f64::NEG_INFINITY, f64::NEG_INFINITY);
    for p in &samples {
        xmin = xmin.min(p.x);
        xmax = xmax.max(p.x);
        ymin = ymin.min(p.y);
        ymax = ymax.max(p.y);
    }
    let res = config.resolution_m;
    let origin_x_m = ((xmin - config.margin_m) / res).floor() * res;
    let origin_y_m = ((ymin - config.margin_m) / res).floor() * res;
    let width_f = (((xmax + config.margin_m - origin_x_m) / res).floor() + 1.0).max(2.0);
    let height_f = (((ymax + config.margin_m - origin_y_m) / res).floor() + 1.0).max(2.0);
    let nodes_f = width_f * height_f;
    if nodes_f.is_nan() || nodes_f > MAX_NODES as f64 {
        return Err(MapError::InvalidGeometry(format!(
            "samples span {:.1} m x {:.1} m: {width_f} x {height_f} nodes at {res} m exceed \
             the limit of {MAX_NODES}",
            xmax - xmin,
            ymax - ymin
        )));
    }
    let grid = Lattice {
        origin_x_m,
        origin_y_m,
        res,
        width: width_f as usize,
        height: height_f as usize,
    };
    let n_nodes = grid.width * grid.height;

    // Distance from every node to its nearest real sample.
    let (nearest, dist2) = nearest_sample_transform(&samples, &grid);

    // 2. Thinning, then snapping to an exact integer lattice for the triangulation.
    let thinned = thin(&samples, config.thinning_cell_m, xmin, ymin);
    let (verts, ipts) = snap_unique(&thinned, xmin, xmax, ymin, ymax);

    // 3. Delaunay triangulation.
    let tris = delaunay::triangulate(&ipts);

    // 4. Piecewise-linear interpolation inside short-edged triangles.
    let max_d2 = config.max_extrapolation_m * config.max_extrapolation_m;
    let max_e2 = config.max_triangle_edge_m * config.max_triangle_edge_m;
    let mut values: Vec<[f32; 2]> = vec![[f32::NAN; 2]; n_nodes];
    let mut interpolated = vec![false; n_nodes];
    let mut triangles_kept = 0usize;
    for t in &tris {
        let [a, b, c] = [
            verts[t[0] as usize],
            verts[t[1] as usize],
            verts[t[2] as usize],
        ];
        let e2 = |p: Pt, q: Pt| (p.x - q.x).powi(2) + (p.y - q.y).powi(2);
        if e2(a, b) > max_e2 || e2(b, c) > max_e2 || e2(c, a) > max_e2 {
            continue;
        }
        triangles_kept += 1;
        rasterise_triangle(a, b, c, &grid, |k, value| {
            if f64::from(dist2[k]) <= max_d2 {
                values[k] = value;
                interpolated[k] = true;
            }
        });
    }

    // 5. Edge fill from the nearest sample, support bytes.
    let mut support = vec![SUPPORT_UNCOVERED; n_nodes];
    let mut nodes_interpolated = 0usize;
    let mut nodes_nearest = 0usize;
    for k in 0..n_nodes {
        if f64::from(dist2[k]) > max_d2 || nearest[k] == NO_SAMPLE {
            continue;
        }
        if interpolated[k] {
            nodes_interpolated += 1;
        } else {
            let s = samples[nearest[k] as usize];
            values[k] = [s.v[0] as f32, s.v[1] as f32];
            nodes_nearest += 1;
        }
        let units = (f64::from(dist2[k]).sqrt() / SUPPORT_UNIT_M).round();
        support[k] = units.min(f64::from(SUPPORT_UNCOVERED - 1)) as u8;
    }

    // 6. Optionally, the GP posterior mean at every interpolated node.
    if let Some(gp_cfg) = config.gp.as_ref() {
        gp::regress(
            &thin(&samples, gp_cfg.thin_m, xmin, ymin),
            gp_cfg,
            &grid,
            |k| support[k] != SUPPORT_UNCOVERED && interpolated[k],
            &mut values,
        );
    }

    let map = MagMap::from_parts(
        grid.origin_x_m,
        grid.origin_y_m,
        grid.res,
        grid.width,
        grid.height,
        values,
        support,
    )?;
    let nodes_covered = nodes_interpolated + nodes_nearest;
    let report = BuildReport {
        tracks: tracks.len(),
        samples_in,
        samples_rejected,
        thinned_points: verts.len(),
        triangles: tris.len(),
        triangles_kept,
        nodes: n_nodes,
        nodes_covered,
        nodes_interpolated,
        nodes_nearest,
        covered_fraction: nodes_covered as f64 / n_nodes as f64,
        track_offsets_ut: params
            .iter()
            .map(|p| [p[0][0] as f32, p[1][0] as f32])
            .collect(),
        track_heading_amplitude_ut: params
            .iter()
            .map(|p| [p[0][1].hypot(p[0][2]) as f32, p[1][1].hypot(p[1][2]) as f32])
            .collect(),
        tracks_with_offset,
        track_residual_ut: residuals.iter().map(|r| r.map(|x| x as f32)).collect(),
        tracks_dropped,
        repeatability: Some(survey_repeatability(tracks, REPEAT_RADIUS_M)),
    };
    Ok((map, report))
}

/// The node lattice being filled.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Lattice {
    origin_x_m: f64,
    origin_y_m: f64,
    pub(crate) res: f64,
    pub(crate) width: usize,
    pub(crate) height: usize,
}

impl Lattice {
    #[inline]
    pub(crate) fn node(&self, i: usize, j: usize) -> (f64, f64) {
        (
            self.origin_x_m + i as f64 * self.res,
            self.origin_y_m + j as f64 * self.res,
        )
    }
}

#[derive(Debug, Default)]
struct LowpassScratch {
    dist_m: Vec<f64>,
    prefix: Vec<[f64; 2]>,
}

/// Append `track` to `out`, each value replaced by the mean over the samples within
/// `window_m / 2` of walked distance (centred box filter, truncated at the ends).
fn lowpass_into(track: &[Pt], window_m: f64, scratch: &mut LowpassScratch, out: &mut Vec<Pt>) {
    let n = track.len();
    if window_m <= 0.0 || n < 2 {
        out.extend_from_slice(track);
        return;
    }
    let dist = &mut scratch.dist_m;
    let prefix = &mut scratch.prefix;
    dist.clear();
    prefix.clear();
    let mut walked = 0.0;
    dist.push(0.0);
    for k in 1..n {
        walked += (track[k].x - track[k - 1].x).hypot(track[k].y - track[k - 1].y);
        dist.push(walked);
    }
    let mut sum = [0.0f64; 2];
    prefix.push(sum);
    for p in track {
        sum[0] += p.v[0];
        sum[1] += p.v[1];
        prefix.push(sum);
    }
    let half = 0.5 * window_m;
    let (mut lo, mut hi) = (0usize, 0usize);
    for k in 0..n {
        while dist[lo] < dist[k] - half {
            lo += 1;
        }
        while hi < n && dist[hi] <= dist[k] + half {
            hi += 1;
        }
        let count = (hi - lo) as f64;
        out.push(Pt {
            x: track[k].x,
            y: track[k].y,
            v: [
                (prefix[hi][0] - prefix[lo][0]) / count,
                (prefix[hi][1] - prefix[lo][1]) / count,
            ],
        });
    }
}

/// For every node, the index of (approximately) its nearest sample and the squared
/// distance to it (`NO_SAMPLE`, infinity where none reached).
fn nearest_sample_transform(samples: &[Pt], grid: &Lattice) -> (Vec<u32>, Vec<f32>) {
    let (w, h) = (grid.width, grid.height);
    let mut nearest = vec![NO_SAMPLE; w * h];
    let mut dist2 = vec![f32::INFINITY; w * h];
    let d2_to = |k: usize, s: u32| -> f32 {
        let (x, y) = grid.node(k % w, k / w);
        let p = samples[s as usize];
        ((p.x - x).powi(2) + (p.y - y).powi(2)) as f32
    };
    // Seeds: each sample at its nearest node.
    for (s, p) in samples.iter().enumerate() {
        let fi = ((p.x - grid.origin_x_m) / grid.res).round();
        let fj = ((p.y - grid.origin_y_m) / grid.res).round();
        if fi >= 0.0 && fj >= 0.0 && fi < w as f64 && fj < h as f64 {
            let k = fj as usize * w + fi as usize;
            let d2 = d2_to(k, s as u32);
            if d2 < dist2[k] {
                dist2[k] = d2;
                nearest[k] = s as u32;
            }
        }
    }
    let relax = |k: usize, from: usize, nearest: &mut [u32], dist2: &mut [f32]| {
        let s = nearest[from];
        if s != NO_SAMPLE && s != nearest[k] {
            let d2 = d2_to(k, s);
            if d2 < dist2[k] {
                dist2[k] = d2;
                nearest[k] = s;
            }
        }
    };
    // Forward pass: rows upward; each row left-to-right from the row below and the left,
    // then right-to-left from the right.
    for j in 0..h {
        for i in 0..w {
            let k = j * w + i;
            if i > 0 {
                relax(k, k - 1, &mut nearest, &mut dist2);
            }
            if j > 0 {
                relax(k, k - w, &mut nearest, &mut dist2);
                if i > 0 {
                    relax(k, k - w - 1, &mut nearest, &mut dist2);
                }
                if i + 1 < w {
                    relax(k, k - w + 1, &mut nearest, &mut dist2);
                }
            }
        }
        for i in (0..w.saturating_sub(1)).rev() {
            let k = j * w + i;
            relax(k, k + 1, &mut nearest, &mut dist2);
        }
    }
    // Backward pass: the mirror image.
    for j in (0..h).rev() {
        for i in (0..w).rev() {
            let k = j * w + i;
            if i + 1 < w {
                relax(k, k + 1, &mut nearest, &mut dist2);
            }
            if j + 1 < h {
                relax(k, k + w, &mut nearest, &mut dist2);
                if i + 1 < w {
                    relax(k, k + w + 1, &mut nearest, &mut dist2);
                }
                if i > 0 {
                    relax(k, k + w - 1, &mut nearest, &mut dist2);
                }
            }
        }
        for i in 1..w {
            let k = j * w + i;
            relax(k, k - 1, &mut nearest, &mut dist2);
        }
    }
    (nearest, dist2)
}

/// Average the samples in each `cell_m` square (anchored at `(x0, y0)`).
fn thin(samples: &[Pt], cell_m: f64, x0: f64, y0: f64) -> Vec<Pt> {
    let cell_of = |v: f64, v0: f64| ((v - v0) / cell_m).floor().clamp(0.0, u32::MAX as f64) as u64;
    let mut keyed: Vec<(u64, u32)> = samples
        .iter()
        .enumerate()
        .map(|(k, p)| ((cell_of(p.y, y0) << 32) | cell_of(p.x, x0), k as u32))
        .collect();
    keyed.sort_unstable();
    let mut out = Vec::new();
    let mut start = 0;
    while start < keyed.len() {
        let key = keyed[start].0;
        let mut end = start;
        let mut acc = [0.0f64; 4];
        while end < keyed.len() && keyed[end].0 == key {
            let p = samples[keyed[end].1 as usize];
            acc[0] += p.x;
            acc[1] += p.y;
            acc[2] += p.v[0];
            acc[3] += p.v[1];
            end += 1;
        }
        let count = (end - start) as f64;
        out.push(Pt {
            x: acc[0] / count,
            y: acc[1] / count,
            v: [acc[2] / count, acc[3] / count],
        });
        start = end;
    }
    out
}

/// Snap points to an integer lattice (1 mm, or coarser for huge areas) about the box
/// centre for the exact triangulation, merging points that land on the same lattice
/// point (mean position and value). Returns the merged points at their *unsnapped*
/// positions, which interpolation uses (so a planar field stays exact), and their
/// lattice coordinates, which only decide the triangulation's topology.
fn snap_unique(
    points: &[Pt],
    xmin: f64,
    xmax: f64,
    ymin: f64,
    ymax: f64,
) -> (Vec<Pt>, Vec<[i64; 2]>) {
    let cx = 0.5 * (xmin + xmax);
    let cy = 0.5 * (ymin + ymax);
    let half = 0.5 * (xmax - xmin).max(ymax - ymin);
    let quantum = (1.01 * half / delaunay::MAX_COORD as f64).max(1e-3);
    let mut keyed: Vec<([i64; 2], Pt)> = points
        .iter()
        .map(|p| {
            let ix = ((p.x - cx) / quantum).round() as i64;
            let iy = ((p.y - cy) / quantum).round() as i64;
            ([ix, iy], *p)
        })
        .collect();
    keyed.sort_unstable_by_key(|(ip, _)| *ip);
    let mut verts = Vec::with_capacity(keyed.len());
    let mut ipts = Vec::with_capacity(keyed.len());
    let mut start = 0;
    while start < keyed.len() {
        let ip = keyed[start].0;
        let mut end = start;
        let mut acc = [0.0f64; 4];
        while end < keyed.len() && keyed[end].0 == ip {
            let p = keyed[end].1;
            acc[0] += p.x;
            acc[1] += p.y;
            acc[2] += p.v[0];
            acc[3] += p.v[1];
            end += 1;
        }
        let count = (end - start) as f64;
        verts.push(Pt {
            x: acc[0] / count,
            y: acc[1] / count,
            v: [acc[2] / count, acc[3] / count],
        });
        ipts.push(ip);
        start = end;
    }
    (verts, ipts)
}

/// Call `f(node_index, value)` for every node inside or on the triangle `(a, b, c)`
/// with the linear interpolant of the vertex values.
fn rasterise_triangle(a: Pt, b: Pt, c: Pt, grid: &Lattice, mut f: impl FnMut(usize, [f32; 2])) {
    let det = (b.x - a.x) * (c.y - a.y) - (c.x - a.x) * (b.y - a.y);
    if det.is_nan() || det.abs() <= 1e-12 {
        return;
    }
    let inv_det = 1.0 / det;
    let to_i = |x: f64| (x - grid.origin_x_m) / grid.res;
    let to_j = |y: f64| (y - grid.origin_y_m) / grid.res;
    let eps = 1e-9;
    let i0 = (to_i(a.x.min(b.x).min(c.x)) - eps).ceil().max(0.0);
    let i1 = (to_i(a.x.max(b.x).max(c.x)) + eps)
        .floor()
        .min((grid.width - 1) as f64);
    let j0 = (to_j(a.y.min(b.y).min(c.y)) - eps).ceil().max(0.0);
    let j1 = (to_j(a.y.max(b.y).max(c.y)) + eps)
        .floor()
        .min((grid.height - 1) as f64);
    if i0 > i1 || j0 > j1 {
        return;
    }
    let (i0, i1, j0, j1) = (i0 as usize, i1 as usize, j0 as usize, j1 as usize);
    for j in j0..=j1 {
        for i in i0..=i1 {
            let (x, y) = grid.node(i, j);
            // Barycentric coordinates of the node.
            let lb = ((x - a.x) * (c.y - a.y) - (c.x - a.x) * (y - a.y)) * inv_det;
            let lc = ((b.x - a.x) * (y - a.y) - (x - a.x) * (b.y - a.y)) * inv_det;
            let la = 1.0 - lb - lc;
            if la < -eps || lb < -eps || lc < -eps {
                continue;
            }
            let value = [
                (la * a.v[0] + lb * b.v[0] + lc * c.v[0]) as f32,
                (la * a.v[1] + lb * b.v[1] + lc * c.v[1]) as f32,
            ];
            f(j * grid.width + i, value);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pt(x: f64, y: f64) -> Pt {
        Pt { x, y, v: [x, 0.0] }
    }

    #[test]
    fn lowpass_averages_over_distance_not_samples() {
        // Dense samples (1 cm) then sparse (50 cm): the window is 0.2 m of walking.
        let mut track: Vec<Pt> = (0..100).map(|k| pt(k as f64 * 0.01, 0.0)).collect();
        track.extend((1..5).map(|k| pt(0.99 + k as f64 * 0.5, 0.0)));
        let mut out = Vec::new();
        lowpass_into(&track, 0.2, &mut LowpassScratch::default(), &mut out);
        assert_eq!(out.len(), track.len());
        // In the dense part, the mean of x over +-0.1 m is x itself.
        assert!((out[50].v[0] - 0.5).abs() < 1e-9, "{}", out[50].v[0]);
        // A sparse sample has no neighbour within 0.1 m: unchanged.
        assert!((out[102].v[0] - track[102].v[0]).abs() < 1e-12);
        // Window off: unchanged.
        let mut raw = Vec::new();
        lowpass_into(&track, 0.0, &mut LowpassScratch::default(), &mut raw);
        assert!(raw.iter().zip(&track).all(|(a, b)| a.v == b.v));
    }

    #[test]
    fn distance_transform_matches_brute_force() {
        let samples: Vec<Pt> = (0..40)
            .map(|k| {
                let t = k as f64;
                pt(0.37 + (t * 1.7) % 4.9, 0.21 + (t * 2.3) % 3.8)
            })
            .collect();
        let grid = Lattice {
            origin_x_m: 0.0,
            origin_y_m: 0.0,
            res: 0.1,
            width: 55,
            height: 45,
        };
        let (_, dist2) = nearest_sample_transform(&samples, &grid);
        let mut worst = 0.0f64;
        for j in 0..grid.height {
            for i in 0..grid.width {
                let (x, y) = grid.node(i, j);
                let exact = samples
                    .iter()
                    .map(|p| (p.x - x).hypot(p.y - y))
                    .fold(f64::INFINITY, f64::min);
                let got = f64::from(dist2[j * grid.width + i]).sqrt();
                assert!(got >= exact - 1e-5);
                worst = worst.max(got - exact);
            }
        }
        assert!(worst < 0.05, "worst overestimate {worst} m");
    }

    #[test]
    fn thinning_averages_within_cells() {
        let samples = [pt(0.01, 0.01), pt(0.03, 0.05), pt(0.15, 0.01)];
        let thinned = thin(&samples, 0.1, 0.0, 0.0);
        assert_eq!(thinned.len(), 2);
        assert!((thinned[0].x - 0.02).abs() < 1e-12);
        assert!((thinned[0].y - 0.03).abs() < 1e-12);
    }

    #[test]
    fn config_validation_rejects_bad_fields() {
        assert!(GridConfig::default().validate().is_ok());
        let bad = [
            GridConfig {
                resolution_m: 0.0,
                ..GridConfig::default()
            },
            GridConfig {
                max_extrapolation_m: 20.0,
                ..GridConfig::default()
            },
            GridConfig {
                lowpass_window_m: f64::NAN,
                ..GridConfig::default()
            },
        ];
        for c in bad {
            assert!(c.validate().is_err(), "{c:?}");
        }
    }
}

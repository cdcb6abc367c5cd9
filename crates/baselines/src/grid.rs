//! Exhaustive grid search (TERCOM-like) of the matching cost, eq. 17, over shifts
//! `±radius_m` (in steps of `step_m`, default one map cell) and rotations
//! `±angle_range_rad` (steps of `angle_step_rad`) about the INS placement.
//!
//! The search itself rotates about the sequence's centroid (shift and rotation decoupled,
//! so the grid's quantisation of one does not bias the other); the result is reported
//! as in `mm-gn`: `xi = [p_x0, p_y0, dphi]` with the sequence rotated about its
//! **newest point** `c`,
//! `P_k(xi) = R(dphi) (P_k − c) + c + [p_x0, p_y0]`, so `xi` is directly comparable
//! with `mm_gn::Match::xi` and the matched position of the newest point is `c + shift`.
//!
//! `mm-gn` keeps its cost evaluation private (it is fused with the Jacobian), so eq. 17 is
//! evaluated here from [`MagMap::sample`], the one interpolation routine: the sum over the
//! sequence points of `|M(P_k(xi)) − m_k|²`, points on uncovered cells left out, as the
//! GN matcher does. Candidates are ranked by the mean cost per covered point, among those
//! with at least `min_covered_fraction` of the points covered.

use mag_map::MagMap;
use serde::{Deserialize, Serialize};

use crate::BaselineError;

/// Settings of [`grid_search`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct GridConfig {
    /// Half-width of the shift search per axis, metres. Default 2.
    pub radius_m: f64,
    /// Shift step, metres; `None` = the map's cell size. Default `None`.
    pub step_m: Option<f64>,
    /// Half-width of the rotation search, rad. Default 3° (0.0524).
    pub angle_range_rad: f64,
    /// Rotation step, rad. Default 0.5° (0.00873).
    pub angle_step_rad: f64,
    /// Smallest fraction of the points on covered cells for a candidate to count.
    /// Default 0.8 (as the GN matcher's `min_covered_fraction`).
    pub min_covered_fraction: f64,
    /// Largest RMS residual (per channel) of an accepted match, µT. Default 3.0 (as the
    /// navigator's GN matcher: gridded survey maps have 1-2 µT of interpolation error
    /// where the field is steep).
    pub max_rms_residual_ut: f64,
    /// Smallest fraction of the profile's variance the map explains at the optimum,
    /// `1 − (SSR / covered) / (SST / n)`. Default 0.7 (as the GN matcher).
    pub min_explained_fraction: f64,
    /// Refinement levels after the full scan: each divides the shift and rotation steps
    /// by 5 and scans one previous step either side of the best candidate (exhaustive,
    /// 11³ candidates a pass), re-centred while the best is on the window's edge.
    /// Default 1 (0.02 m and 0.1° at the defaults).
    pub refine_levels: usize,
}

impl Default for GridConfig {
    fn default() -> Self {
        Self {
            radius_m: 2.0,
            step_m: None,
            angle_range_rad: 3f64.to_radians(),
            angle_step_rad: 0.5f64.to_radians(),
            min_covered_fraction: 0.8,
            max_rms_residual_ut: 3.0,
            min_explained_fraction: 0.7,
            refine_levels: 1,
        }
    }
}

impl GridConfig {
    /// Checks the settings.
    pub fn validate(&self) -> Result<(), BaselineError> {
        let ok = self.radius_m >= 0.0
            && self.radius_m.is_finite()
            && self.step_m.is_none_or(|s| s > 0.0 && s.is_finite())
            && self.angle_range_rad >= 0.0
            && self.angle_range_rad.is_finite()
            && self.angle_step_rad > 0.0
            && self.angle_step_rad.is_finite()
            && (0.0..=1.0).contains(&self.min_covered_fraction)
            && self.max_rms_residual_ut > 0.0
            && self.min_explained_fraction <= 1.0;
        if ok {
            Ok(())
        } else {
            Err(BaselineError::InvalidConfig(format!(
                "grid search settings out of range: {self:?}"
            )))
        }
    }
}

/// The best candidate of a grid search.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct GridMatch {
    /// `[p_x0, p_y0, dphi]` (m, m, rad), about the newest point (the shift is on the
    /// cell grid about the centroid, so here it is within half a step of a grid value).
    pub xi: [f64; 3],
    /// The rotation centre (the newest point before the match), metres.
    pub centre_m: [f64; 2],
    /// Matched position of the newest point, `centre + shift`, metres.
    pub position_m: [f64; 2],
    /// Eq. 17 over the covered points at the optimum, µT².
    pub cost: f64,
    /// RMS residual per channel at the optimum, µT.
    pub rms_residual_ut: f64,
    /// Fraction of the points on covered cells at the optimum.
    pub covered_fraction: f64,
    /// Candidates evaluated.
    pub candidates: usize,
    /// The optimum lies on the edge of the shift or rotation range (the true minimum may
    /// be outside).
    pub on_edge: bool,
    /// Fraction of the profile's variance explained at the optimum.
    pub explained_fraction: f64,
    /// Covered enough, fits within `max_rms_residual_ut` and `min_explained_fraction`,
    /// not on the edge.
    pub accepted: bool,
}

/// Reusable buffers for [`grid_search`] (nothing is allocated after the first search of
/// a given length).
#[derive(Debug, Clone, Default)]
pub struct GridSearch {
    rotated: Vec<[f64; 2]>,
}

impl GridSearch {
    /// Empty buffers.
    pub fn new() -> Self {
        Self::default()
    }

    /// Searches the transform of `points_m` (INS placement, oldest first) whose
    /// features `features_ut` best fit `map`. `None` if no candidate had enough covered
    /// points. The newest (last) point is the rotation centre.
    pub fn search(
        &mut self,
        map: &MagMap,
        cfg: &GridConfig,
        points_m: &[[f64; 2]],
        features_ut: &[[f64; 2]],
    ) -> Result<Option<GridMatch>, BaselineError> {
        cfg.validate()?;
        if points_m.len() != features_ut.len() {
            return Err(BaselineError::InvalidInput(format!(
                "{} points but {} features",
                points_m.len(),
                features_ut.len()
            )));
        }
        let Some(&centre) = points_m.last() else {
            return Ok(None);
        };
        if !centre.iter().all(|v| v.is_finite()) {
            return Err(BaselineError::InvalidInput(
                "newest point not finite".into(),
            ));
        }
        let n = points_m.len();
        let step = cfg.step_m.unwrap_or(map.resolution_m());
        let n_shift = (cfg.radius_m / step + 1e-9).floor() as i64;
        let n_angle = (cfg.angle_range_rad / cfg.angle_step_rad + 1e-9).floor() as i64;
        let needed = (cfg.min_covered_fraction * n as f64).ceil().max(1.0) as usize;
        // The grid turns the sequence about its centroid `g`: there shift and rotation
        // are decoupled to first order, so the quantisation of one does not bias the
        // other (about the newest point, a shift 0.05 m off would be partly made up by a
        // rotation of ~0.8°). The optimum is then expressed about the newest point.
        let mut g = [0.0; 2];
        let mut n_finite = 0usize;
        for p in points_m
            .iter()
            .filter(|p| p[0].is_finite() && p[1].is_finite())
        {
            g[0] += p[0];
            g[1] += p[1];
            n_finite += 1;
        }
        g = [g[0] / n_finite as f64, g[1] / n_finite as f64];
        self.rotated.resize(n, [0.0; 2]);
        let mut best = None;
        let mut scan = Scan {
            g,
            shift0_m: [0.0; 2],
            step_m: step,
            n_shift,
            phi0_rad: 0.0,
            angle_step_rad: cfg.angle_step_rad,
            n_angle,
        };
        let mut candidates = self.scan(map, points_m, features_ut, needed, &scan, &mut best);
        let Some(coarse) = best else {
            return Ok(None);
        };
        let on_edge = (n_shift > 0
            && (coarse.index[0].abs() == n_shift || coarse.index[1].abs() == n_shift))
            || (n_angle > 0 && coarse.index[2].abs() == n_angle);
        // Refinement: the same exhaustive scan, steps divided by REFINE_FACTOR, over one
        // previous step either side of the best candidate; re-centred and repeated while
        // the best lies on the window's edge (the valley of eq. 17 runs diagonally in
        // shift and rotation, so the coarse optimum may be several steps off).
        for _ in 0..cfg.refine_levels {
            let (step_m, angle_step_rad) = (
                scan.step_m / REFINE_FACTOR as f64,
                scan.angle_step_rad / REFINE_FACTOR as f64,
            );
            for _ in 0..MAX_RECENTRES {
                let Some(b) = best else { break };
                scan = Scan {
                    g,
                    shift0_m: b.shift_m,
                    step_m,
                    n_shift: if n_shift > 0 { REFINE_FACTOR } else { 0 },
                    phi0_rad: b.dphi_rad,
                    angle_step_rad,
                    n_angle: if n_angle > 0 { REFINE_FACTOR } else { 0 },
                };
                candidates += self.scan(map, points_m, features_ut, needed, &scan, &mut best);
                let Some(nb) = best else { break };
                let edge = nb
                    .index
                    .iter()
                    .zip([scan.n_shift, scan.n_shift, scan.n_angle])
                    .any(|(i, n)| n > 0 && i.abs() == n);
                if !edge || nb.mean >= b.mean {
                    break;
                }
            }
        }
        let Some(Best {
            mean,
            shift_m,
            dphi_rad: dphi,
            sum,
            covered,
            ..
        }) = best
        else {
            return Ok(None);
        };
        let (s, c) = dphi.sin_cos();
        let d = [centre[0] - g[0], centre[1] - g[1]];
        let newest = [
            c * d[0] - s * d[1] + g[0] + shift_m[0],
            s * d[0] + c * d[1] + g[1] + shift_m[1],
        ];
        let xi = [newest[0] - centre[0], newest[1] - centre[1], dphi];
        let rms = (mean / 2.0).sqrt();
        // Variance of the measured profile about its mean, per point (both channels).
        let (mut m0, mut m1, mut nf) = (0.0, 0.0, 0usize);
        for f in features_ut
            .iter()
            .filter(|f| f[0].is_finite() && f[1].is_finite())
        {
            m0 += f[0];
            m1 += f[1];
            nf += 1;
        }
        let nf_f = nf.max(1) as f64;
        let (m0, m1) = (m0 / nf_f, m1 / nf_f);
        let sst_mean = features_ut
            .iter()
            .filter(|f| f[0].is_finite() && f[1].is_finite())
            .map(|f| (f[0] - m0).powi(2) + (f[1] - m1).powi(2))
            .sum::<f64>()
            / nf_f;
        let explained = if sst_mean > 0.0 {
            1.0 - mean / sst_mean
        } else {
            0.0
        };
        Ok(Some(GridMatch {
            xi,
            centre_m: centre,
            position_m: [centre[0] + xi[0], centre[1] + xi[1]],
            cost: sum,
            rms_residual_ut: rms,
            covered_fraction: covered as f64 / n as f64,
            candidates,
            on_edge,
            explained_fraction: explained,
            accepted: !on_edge
                && rms <= cfg.max_rms_residual_ut
                && explained >= cfg.min_explained_fraction,
        }))
    }
}

impl GridSearch {
    /// Evaluates eq. 17 at every candidate of `scan`, keeping the lowest mean cost.
    /// Returns the number of candidates.
    fn scan(
        &mut self,
        map: &MagMap,
        points_m: &[[f64; 2]],
        features_ut: &[[f64; 2]],
        needed: usize,
        scan: &Scan,
        best: &mut Option<Best>,
    ) -> usize {
        let g = scan.g;
        let mut candidates = 0;
        for ia in -scan.n_angle..=scan.n_angle {
            let dphi = scan.phi0_rad + ia as f64 * scan.angle_step_rad;
            let (s, c) = dphi.sin_cos();
            for (r, p) in self.rotated.iter_mut().zip(points_m) {
                let d = [p[0] - g[0], p[1] - g[1]];
                *r = [c * d[0] - s * d[1] + g[0], s * d[0] + c * d[1] + g[1]];
            }
            for iy in -scan.n_shift..=scan.n_shift {
                let dy = scan.shift0_m[1] + iy as f64 * scan.step_m;
                for ix in -scan.n_shift..=scan.n_shift {
                    let dx = scan.shift0_m[0] + ix as f64 * scan.step_m;
                    candidates += 1;
                    // Eq. 17: Σ_k |M(P_k(xi)) − m_k|² over the covered points.
                    let mut sum = 0.0;
                    let mut covered = 0usize;
                    for (r, f) in self.rotated.iter().zip(features_ut) {
                        if let Some(m) = map.sample(r[0] + dx, r[1] + dy) {
                            let e0 = f64::from(m.value[0]) - f[0];
                            let e1 = f64::from(m.value[1]) - f[1];
                            let e = e0 * e0 + e1 * e1;
                            if e.is_finite() {
                                sum += e;
                                covered += 1;
                            }
                        }
                    }
                    if covered < needed {
                        continue;
                    }
                    let mean = sum / covered as f64;
                    if best.is_none_or(|b| mean < b.mean) {
                        *best = Some(Best {
                            mean,
                            shift_m: [dx, dy],
                            dphi_rad: dphi,
                            index: [ix, iy, ia],
                            sum,
                            covered,
                        });
                    }
                }
            }
        }
        candidates
    }
}

/// Steps of a refinement pass are the previous pass's divided by this; it scans this
/// many fine steps either side (one previous step).
const REFINE_FACTOR: i64 = 5;

/// Re-centred refinement scans per level, at most.
const MAX_RECENTRES: usize = 20;

/// One exhaustive pass: shifts `shift0 + i step` (|i| ≤ n_shift per axis) about the
/// centroid `g`, rotations `phi0 + j angle_step` (|j| ≤ n_angle).
#[derive(Debug, Clone, Copy)]
struct Scan {
    g: [f64; 2],
    shift0_m: [f64; 2],
    step_m: f64,
    n_shift: i64,
    phi0_rad: f64,
    angle_step_rad: f64,
    n_angle: i64,
}

/// Best candidate so far.
#[derive(Debug, Clone, Copy)]
struct Best {
    mean: f64,
    shift_m: [f64; 2],
    dphi_rad: f64,
    index: [i64; 3],
    sum: f64,
    covered: usize,
}

/// One-off [`GridSearch::search`] (allocates its buffer).
pub fn grid_search(
    map: &MagMap,
    cfg: &GridConfig,
    points_m: &[[f64; 2]],
    features_ut: &[[f64; 2]],
) -> Result<Option<GridMatch>, BaselineError> {
    GridSearch::new().search(map, cfg, points_m, features_ut)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn field(x: f64, y: f64) -> [f64; 2] {
        [
            25.0 + 3.0 * (1.3 * x).sin() * (0.9 * y).cos() + 2.0 * (0.7 * y + 0.5 * x).sin(),
            -43.0 + 2.5 * (1.1 * x - 0.4 * y).cos() + 2.0 * (1.7 * y).sin(),
        ]
    }

    #[test]
    fn finds_a_known_shift_and_rotation() {
        let map = MagMap::from_fn(0.0, 0.0, 0.1, 201, 201, |x, y| {
            let m = field(x, y);
            [m[0] as f32, m[1] as f32]
        })
        .unwrap();
        // Truth: an L of 7 m ending at (12, 11.5); the INS has it rotated by -1° about
        // the end and shifted by (-0.4, +0.3).
        let truth: Vec<[f64; 2]> = (0..=70)
            .map(|k| {
                let s = 0.1 * k as f64;
                if s <= 4.0 {
                    [8.0 + s, 8.5]
                } else {
                    [12.0, 8.5 + (s - 4.0)]
                }
            })
            .collect();
        let c = *truth.last().unwrap();
        let (sn, cs) = (-1f64).to_radians().sin_cos();
        let ins: Vec<[f64; 2]> = truth
            .iter()
            .map(|p| {
                let d = [p[0] - c[0], p[1] - c[1]];
                [
                    cs * d[0] - sn * d[1] + c[0] - 0.4,
                    sn * d[0] + cs * d[1] + c[1] + 0.3,
                ]
            })
            .collect();
        let feats: Vec<[f64; 2]> = truth.iter().map(|p| field(p[0], p[1])).collect();
        let cfg = GridConfig {
            radius_m: 1.0,
            ..GridConfig::default()
        };
        let m = grid_search(&map, &cfg, &ins, &feats).unwrap().unwrap();
        assert!(m.accepted, "{m:?}");
        assert!((m.position_m[0] - 12.0).abs() < 0.03, "{m:?}");
        assert!((m.position_m[1] - 11.5).abs() < 0.03, "{m:?}");
        assert!((m.xi[2].to_degrees() - 1.0).abs() < 0.15, "{m:?}");
        assert!(m.candidates >= 21 * 21 * 13 + 11 * 11 * 11);
        // Mismatched lengths are an error, an empty sequence no answer.
        assert!(grid_search(&map, &cfg, &ins[1..], &feats).is_err());
        assert!(grid_search(&map, &cfg, &[], &[]).unwrap().is_none());
        // Off the map: no candidate is covered.
        let far: Vec<[f64; 2]> = ins.iter().map(|p| [p[0] + 100.0, p[1]]).collect();
        assert!(grid_search(&map, &cfg, &far, &feats).unwrap().is_none());
    }
}

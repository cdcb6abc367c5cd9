//! Gaussian-process regression of the gridded values (an option of [`crate::build_map`],
//! [`crate::GridConfig::gp`]): the map is cut into square tiles; for each tile the survey
//! points within the tile and a halo around it condition a zero-mean GP with a squared
//! exponential kernel about their own mean (per channel), and every node of the tile
//! that the triangles interpolate takes the posterior mean. Between survey lines this
//! follows the field's along-line shape on both lines instead of the three vertices of
//! a triangle.

use serde::{Deserialize, Serialize};

use crate::build::{Lattice, Pt};

/// Settings of the GP regression ([`crate::GridConfig::gp`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct GpConfig {
    /// Length scale of the squared exponential kernel, metres. Default 0.8.
    pub length_m: f64,
    /// Standard deviation of the survey samples' noise, µT. Default 0.5.
    pub noise_ut: f64,
    /// Side of the tiles, metres. Default 2.
    pub tile_m: f64,
    /// Points this far around a tile condition it too, metres. Default 1.5.
    pub halo_m: f64,
    /// Points are first averaged in squares of this side, metres. Default 0.2.
    pub thin_m: f64,
    /// At most this many points per tile (the nearest to its centre). Default 200.
    pub max_points: usize,
}

impl Default for GpConfig {
    fn default() -> Self {
        Self {
            length_m: 0.8,
            noise_ut: 0.5,
            tile_m: 2.0,
            halo_m: 1.5,
            thin_m: 0.2,
            max_points: 200,
        }
    }
}

/// In-place Cholesky factor (lower) of the `n × n` row-major `a`; `false` if not
/// positive definite.
fn cholesky(a: &mut [f64], n: usize) -> bool {
    for j in 0..n {
        let mut d = a[j * n + j];
        for k in 0..j {
            d -= a[j * n + k] * a[j * n + k];
        }
        if !(d > 0.0) {
            return false;
        }
        let d = d.sqrt();
        a[j * n + j] = d;
        for i in j + 1..n {
            let mut s = a[i * n + j];
            for k in 0..j {
                s -= a[i * n + k] * a[j * n + k];
            }
            a[i * n + j] = s / d;
        }
    }
    true
}

/// Solves `L Lᵀ x = b` in place with the factor of [`cholesky`].
fn cholesky_solve(l: &[f64], n: usize, b: &mut [f64]) {
    for i in 0..n {
        let mut s = b[i];
        for k in 0..i {
            s -= l[i * n + k] * b[k];
        }
        b[i] = s / l[i * n + i];
    }
    for i in (0..n).rev() {
        let mut s = b[i];
        for k in i + 1..n {
            s -= l[k * n + i] * b[k];
        }
        b[i] = s / l[i * n + i];
    }
}

/// Replaces the value of every selected node of `grid` by the GP posterior mean of the
/// survey `points`; `selected(k)` says whether node `k = j · width + i` is regressed.
pub(crate) fn regress(
    points: &[Pt],
    cfg: &GpConfig,
    grid: &Lattice,
    selected: impl Fn(usize) -> bool,
    values: &mut [[f32; 2]],
) {
    let (width, height, res) = (grid.width, grid.height, grid.res);
    if points.is_empty() || width == 0 || height == 0 {
        return;
    }
    let (x0, y0) = grid.node(0, 0);
    let tile_nodes = ((cfg.tile_m / res).round() as usize).max(1);
    let tiles_x = width.div_ceil(tile_nodes);
    let tiles_y = height.div_ceil(tile_nodes);
    // Points bucketed by tile.
    let tile_of = |x: f64, y: f64| -> Option<(usize, usize)> {
        let tx = ((x - x0) / (tile_nodes as f64 * res)).floor();
        let ty = ((y - y0) / (tile_nodes as f64 * res)).floor();
        (tx >= 0.0 && ty >= 0.0 && (tx as usize) < tiles_x && (ty as usize) < tiles_y)
            .then_some((tx as usize, ty as usize))
    };
    let mut buckets: Vec<Vec<u32>> = vec![Vec::new(); tiles_x * tiles_y];
    for (k, p) in points.iter().enumerate() {
        if let Some((tx, ty)) = tile_of(p.x, p.y) {
            buckets[ty * tiles_x + tx].push(k as u32);
        }
    }
    let halo_tiles = (cfg.halo_m / (tile_nodes as f64 * res)).ceil() as usize;
    let inv2l2 = 1.0 / (2.0 * cfg.length_m * cfg.length_m);
    let mut near: Vec<(f64, u32)> = Vec::new();
    let mut corr: Vec<f64> = Vec::new();
    let mut kmat: Vec<f64> = Vec::new();
    let mut alpha: [Vec<f64>; 2] = [Vec::new(), Vec::new()];
    for ty in 0..tiles_y {
        for tx in 0..tiles_x {
            let (i0, j0) = (tx * tile_nodes, ty * tile_nodes);
            let (i1, j1) = ((i0 + tile_nodes).min(width), (j0 + tile_nodes).min(height));
            let any = (j0..j1).any(|j| (i0..i1).any(|i| selected(j * width + i)));
            if !any {
                continue;
            }
            let (cx0, cy0) = grid.node(i0, j0);
            let (cx1, cy1) = grid.node(i1 - 1, j1 - 1);
            let (cx, cy) = (0.5 * (cx0 + cx1), 0.5 * (cy0 + cy1));
            near.clear();
            for by in ty.saturating_sub(halo_tiles)..(ty + halo_tiles + 1).min(tiles_y) {
                for bx in tx.saturating_sub(halo_tiles)..(tx + halo_tiles + 1).min(tiles_x) {
                    for &k in &buckets[by * tiles_x + bx] {
                        let p = points[k as usize];
                        let inside = p.x >= cx0 - cfg.halo_m
                            && p.x <= cx1 + cfg.halo_m
                            && p.y >= cy0 - cfg.halo_m
                            && p.y <= cy1 + cfg.halo_m;
                        if inside {
                            near.push(((p.x - cx).powi(2) + (p.y - cy).powi(2), k));
                        }
                    }
                }
            }
            if near.len() < 3 {
                continue;
            }
            if near.len() > cfg.max_points {
                near.select_nth_unstable_by(cfg.max_points, |a, b| a.0.total_cmp(&b.0));
                near.truncate(cfg.max_points);
            }
            let n = near.len();
            // Per-channel mean and variance of the tile's points.
            let mut mean = [0.0f64; 2];
            for &(_, k) in &near {
                let v = points[k as usize].v;
                mean[0] += v[0];
                mean[1] += v[1];
            }
            mean = [mean[0] / n as f64, mean[1] / n as f64];
            let mut var = [0.0f64; 2];
            for &(_, k) in &near {
                let v = points[k as usize].v;
                var[0] += (v[0] - mean[0]).powi(2);
                var[1] += (v[1] - mean[1]).powi(2);
            }
            let noise2 = cfg.noise_ut * cfg.noise_ut;
            let sf2 = [
                (var[0] / n as f64).max(noise2),
                (var[1] / n as f64).max(noise2),
            ];
            // The kernel's correlation part is shared by the channels; each has its own
            // signal variance, so the noise enters as a ratio on the diagonal.
            corr.clear();
            corr.resize(n * n, 0.0);
            for a in 0..n {
                let pa = points[near[a].1 as usize];
                for b in 0..=a {
                    let pb = points[near[b].1 as usize];
                    let d2 = (pa.x - pb.x).powi(2) + (pa.y - pb.y).powi(2);
                    let kv = (-d2 * inv2l2).exp();
                    corr[a * n + b] = kv;
                    corr[b * n + a] = kv;
                }
            }
            for c in 0..2 {
                kmat.clear();
                kmat.extend_from_slice(&corr);
                for a in 0..n {
                    kmat[a * n + a] += noise2 / sf2[c];
                }
                if !cholesky(&mut kmat, n) {
                    alpha[c].clear();
                    continue;
                }
                alpha[c].clear();
                alpha[c].extend(near.iter().map(|&(_, k)| points[k as usize].v[c] - mean[c]));
                cholesky_solve(&kmat, n, &mut alpha[c]);
            }
            if alpha[0].len() != n || alpha[1].len() != n {
                continue;
            }
            for j in j0..j1 {
                for i in i0..i1 {
                    let k = j * width + i;
                    if !selected(k) {
                        continue;
                    }
                    let (x, y) = grid.node(i, j);
                    let mut s = [0.0f64; 2];
                    for (a, &(_, pk)) in near.iter().enumerate() {
                        let p = points[pk as usize];
                        let d2 = (x - p.x).powi(2) + (y - p.y).powi(2);
                        if d2 * inv2l2 > 18.0 {
                            continue;
                        }
                        let kv = (-d2 * inv2l2).exp();
                        s[0] += kv * alpha[0][a];
                        s[1] += kv * alpha[1][a];
                    }
                    values[k] = [(mean[0] + s[0]) as f32, (mean[1] + s[1]) as f32];
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cholesky_solves_a_small_system() {
        let mut a = vec![4.0, 2.0, 2.0, 3.0];
        assert!(cholesky(&mut a, 2));
        let mut b = vec![2.0, 1.0];
        cholesky_solve(&a, 2, &mut b);
        // [4 2; 2 3] x = [2; 1] -> x = [0.5, 0]
        assert!((b[0] - 0.5).abs() < 1e-12 && b[1].abs() < 1e-12, "{b:?}");
        let mut bad = vec![1.0, 2.0, 2.0, 1.0];
        assert!(!cholesky(&mut bad, 2));
    }
}

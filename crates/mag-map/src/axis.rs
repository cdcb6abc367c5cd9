//! The axes of a map's covered area: the directions (modulo 90°) that the edges of the
//! surveyed corridors and rooms follow, for a heading aid in rectilinear buildings
//! (heuristic drift elimination).

use std::f64::consts::FRAC_PI_2;

use crate::MagMap;

/// Side of the cells the coverage mask is averaged over before its gradient is taken,
/// metres: smooths the staircase of the grid's edge so that an edge at any angle gives
/// its own orientation.
const CELL_M: f64 = 0.5;

/// An axis of a map's covered area, from [`MagMap::coverage_axis`] or
/// [`MagMap::coverage_axes`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CoverageAxis {
    /// Direction of the axis, CCW from map +x, rad, in [0, π/2): the building's walls
    /// (and so its corridors) run along `axis_rad + k·π/2`.
    pub axis_rad: f64,
    /// How strongly the edges agree on it, in [0, 1]. From [`MagMap::coverage_axis`]: the
    /// mean resultant length of the edge orientations modulo 90° (1: every edge along the
    /// axis or across it; about 0: no preferred direction). From
    /// [`MagMap::coverage_axes`]: the share of the edge weight within ±10° of the axis.
    pub strength: f64,
}

/// Bins of the edge-orientation histogram over 90°, one per degree.
const BINS: usize = 90;

/// Peaks of [`MagMap::coverage_axes`] closer than this to a stronger one are dropped,
/// degrees.
const MIN_SEPARATION_DEG: f64 = 15.0;

/// A peak of [`MagMap::coverage_axes`] takes the edges within this many degrees of it.
const PEAK_HALF_WIDTH_DEG: usize = 10;

/// The direction modulo 90° whose 4θ unit vector is `(c4, s4)`, rad in [0, π/2).
fn axis_of(c4: f64, s4: f64) -> f64 {
    (s4.atan2(c4) / 4.0).rem_euclid(FRAC_PI_2)
}

/// Edge orientations of the covered area: the exact 4θ sums and a 1° histogram, each
/// weighted by the gradient's magnitude.
struct Edges {
    c4: f64,
    s4: f64,
    total: f64,
    histogram: [f64; BINS],
}

/// The edges of the covered area on the 0.5 m cells: per cell the gradient magnitude `g`
/// of the averaged coverage mask and its orientation as `(cos 4θ, sin 4θ)`.
struct EdgeCells {
    /// Cells across and along, and their side, metres.
    w: usize,
    h: usize,
    cell_m: f64,
    /// `[cos 4θ, sin 4θ, g]` per cell, row-major (zero off the edges).
    cells: Vec<[f64; 3]>,
}

/// Local axes of a map's covered area ([`MagMap::local_axes`]): per 0.5 m cell, the edge
/// orientations modulo 90° within a radius around it.
#[derive(Debug, Clone)]
pub struct LocalAxes {
    origin_x_m: f64,
    origin_y_m: f64,
    cell_m: f64,
    w: usize,
    h: usize,
    /// `[Σ g cos 4θ, Σ g sin 4θ, Σ g]` over the window of each cell.
    sums: Vec<[f64; 3]>,
}

impl LocalAxes {
    /// The local axis at `(x_m, y_m)`: the mean orientation modulo 90° of the covered
    /// area's edges within the radius, with `strength` their mean resultant length (1:
    /// every edge along or across it, as in a corridor or at a right-angled junction);
    /// `None` off the map or without an edge nearby.
    pub fn at(&self, x_m: f64, y_m: f64) -> Option<CoverageAxis> {
        let fi = (x_m - self.origin_x_m) / self.cell_m;
        let fj = (y_m - self.origin_y_m) / self.cell_m;
        if !(fi >= 0.0 && fj >= 0.0) {
            return None;
        }
        let (i, j) = (fi as usize, fj as usize);
        if i >= self.w || j >= self.h {
            return None;
        }
        let [c4, s4, g] = self.sums[j * self.w + i];
        (g > 1e-9).then(|| CoverageAxis {
            axis_rad: axis_of(c4, s4),
            strength: c4.hypot(s4) / g,
        })
    }
}

impl MagMap {
    /// The coverage mask averaged over 0.5 m cells and its Sobel gradient per cell;
    /// `None` when the map is too small for it.
    fn edge_cells(&self) -> Option<EdgeCells> {
        let k = ((CELL_M / self.resolution_m()).round() as usize).max(1);
        let (w, h) = (self.width().div_ceil(k), self.height().div_ceil(k));
        if w < 3 || h < 3 {
            return None;
        }
        let mut frac = vec![0.0f64; w * h];
        for j in 0..self.height() {
            for i in 0..self.width() {
                if self.is_covered(i, j) {
                    frac[(j / k) * w + i / k] += 1.0;
                }
            }
        }
        let per_cell = (k * k) as f64;
        frac.iter_mut().for_each(|f| *f /= per_cell);
        let at = |i: usize, j: usize| frac[j * w + i];
        let mut cells = vec![[0.0; 3]; w * h];
        for j in 1..h - 1 {
            for i in 1..w - 1 {
                let gx = (at(i + 1, j - 1) + 2.0 * at(i + 1, j) + at(i + 1, j + 1))
                    - (at(i - 1, j - 1) + 2.0 * at(i - 1, j) + at(i - 1, j + 1));
                let gy = (at(i - 1, j + 1) + 2.0 * at(i, j + 1) + at(i + 1, j + 1))
                    - (at(i - 1, j - 1) + 2.0 * at(i, j - 1) + at(i + 1, j - 1));
                let g2 = gx * gx + gy * gy;
                if g2 <= 1e-12 {
                    continue;
                }
                // cos 2θ, sin 2θ of the gradient, then cos 4θ, sin 4θ.
                let (c2, s2) = ((gx * gx - gy * gy) / g2, 2.0 * gx * gy / g2);
                let g = g2.sqrt();
                let (c4, s4) = (c2 * c2 - s2 * s2, 2.0 * s2 * c2);
                cells[j * w + i] = [c4, s4, g];
            }
        }
        Some(EdgeCells {
            w,
            h,
            cell_m: k as f64 * self.resolution_m(),
            cells,
        })
    }

    /// The edges of [`MagMap::edge_cells`] as orientations modulo 90°; `None` when the map
    /// has no edge of its covered area.
    fn coverage_edges(&self) -> Option<Edges> {
        let cells = self.edge_cells()?;
        let mut e = Edges {
            c4: 0.0,
            s4: 0.0,
            total: 0.0,
            histogram: [0.0; BINS],
        };
        for &[c4, s4, g] in &cells.cells {
            if g <= 0.0 {
                continue;
            }
            e.c4 += g * c4;
            e.s4 += g * s4;
            e.total += g;
            let deg = axis_of(c4, s4).to_degrees();
            e.histogram[(deg as usize).min(BINS - 1)] += g;
        }
        (e.total > 0.0).then_some(e)
    }

    /// The covered area's axes near every place: for each 0.5 m cell the edges (as in
    /// [`MagMap::coverage_axis`]) within a square window of half-side `radius_m` around
    /// it, summed as 4θ vectors. For buildings whose corridors do not all follow one
    /// or two directions; see [`LocalAxes::at`]. Empty (every query `None`) for a map
    /// too small to have edges.
    pub fn local_axes(&self, radius_m: f64) -> LocalAxes {
        let Some(e) = self.edge_cells() else {
            return LocalAxes {
                origin_x_m: self.origin_x_m(),
                origin_y_m: self.origin_y_m(),
                cell_m: 1.0,
                w: 0,
                h: 0,
                sums: Vec::new(),
            };
        };
        let (w, h) = (e.w, e.h);
        // Summed-area table, one row and column of zeros in front.
        let mut sat = vec![[0.0f64; 3]; (w + 1) * (h + 1)];
        for j in 0..h {
            for i in 0..w {
                let [c4, s4, g] = e.cells[j * w + i];
                let c = [g * c4, g * s4, g];
                let (a, b, d) = (
                    sat[j * (w + 1) + i + 1],
                    sat[(j + 1) * (w + 1) + i],
                    sat[j * (w + 1) + i],
                );
                sat[(j + 1) * (w + 1) + i + 1] = std::array::from_fn(|k| c[k] + a[k] + b[k] - d[k]);
            }
        }
        let r = (radius_m.max(0.0) / e.cell_m).round() as usize;
        let mut sums = vec![[0.0; 3]; w * h];
        for j in 0..h {
            let (j0, j1) = (j.saturating_sub(r), (j + r + 1).min(h));
            for i in 0..w {
                let (i0, i1) = (i.saturating_sub(r), (i + r + 1).min(w));
                let s = |ii: usize, jj: usize| sat[jj * (w + 1) + ii];
                let (p, q, u, v) = (s(i1, j1), s(i0, j1), s(i1, j0), s(i0, j0));
                sums[j * w + i] = std::array::from_fn(|k| p[k] - q[k] - u[k] + v[k]);
            }
        }
        LocalAxes {
            origin_x_m: self.origin_x_m() - 0.5 * self.resolution_m(),
            origin_y_m: self.origin_y_m() - 0.5 * self.resolution_m(),
            cell_m: e.cell_m,
            w,
            h,
            sums,
        }
    }

    /// The dominant axis of the covered area: the coverage mask is averaged over
    /// 0.5 m cells, its gradient taken with a Sobel operator, and the gradient
    /// orientations modulo 90° averaged as unit vectors of four times the angle, each
    /// weighted by the gradient's magnitude. `None` when the map has no edge of its
    /// covered area (nothing or everything covered).
    pub fn coverage_axis(&self) -> Option<CoverageAxis> {
        let e = self.coverage_edges()?;
        Some(CoverageAxis {
            axis_rad: axis_of(e.c4, e.s4),
            strength: e.c4.hypot(e.s4) / e.total,
        })
    }

    /// Every axis of the covered area, strongest first: the peaks of the edges'
    /// orientation histogram modulo 90° (1° bins, smoothed over ±2°) that reach half
    /// the highest one and lie at least 15° from a stronger one, each refined to the 4θ
    /// mean of the edges within ±10° of it, or, when there is only one, to the mean over
    /// all edges ([`MagMap::coverage_axis`]'s direction). A building with wings at two
    /// angles has two. Here `strength` is the share of all edge weight within ±10° of
    /// the peak (about 0.22 for edges in every direction).
    pub fn coverage_axes(&self) -> Vec<CoverageAxis> {
        let Some(e) = self.coverage_edges() else {
            return Vec::new();
        };
        let bin = |i: isize| e.histogram[i.rem_euclid(BINS as isize) as usize];
        let smooth: Vec<f64> = (0..BINS as isize)
            .map(|i| {
                (-2isize..=2)
                    .map(|d| (3 - d.abs()) as f64 * bin(i + d))
                    .sum::<f64>()
                    / 9.0
            })
            .collect();
        let top = smooth.iter().cloned().fold(0.0, f64::max);
        let at = |i: isize| smooth[i.rem_euclid(BINS as isize) as usize];
        let mut peaks: Vec<CoverageAxis> = (0..BINS as isize)
            .filter(|&i| {
                let v = at(i);
                v >= 0.5 * top && v > at(i - 1) && v >= at(i + 1)
            })
            .map(|i| {
                let half = PEAK_HALF_WIDTH_DEG as isize;
                let (mut c4, mut s4, mut mass) = (0.0, 0.0, 0.0);
                for d in -half..=half {
                    let w = bin(i + d);
                    let a = 4.0 * ((i + d) as f64 + 0.5).to_radians();
                    c4 += w * a.cos();
                    s4 += w * a.sin();
                    mass += w;
                }
                CoverageAxis {
                    axis_rad: axis_of(c4, s4),
                    strength: mass / e.total,
                }
            })
            .collect();
        peaks.sort_by(|a, b| b.strength.total_cmp(&a.strength));
        // A peak within MIN_SEPARATION_DEG of a stronger one is the same axis's spread.
        let mut axes: Vec<CoverageAxis> = Vec::with_capacity(peaks.len());
        for a in peaks {
            let apart = |b: &CoverageAxis| {
                let d = (a.axis_rad - b.axis_rad).rem_euclid(FRAC_PI_2);
                d.min(FRAC_PI_2 - d).to_degrees() >= MIN_SEPARATION_DEG
            };
            if axes.iter().all(apart) {
                axes.push(a);
            }
        }
        if let [only] = axes.as_mut_slice() {
            // One wing: the mean over all edges, as `coverage_axis`, which the window's
            // truncation would bias towards the heavier side of an asymmetric peak.
            only.axis_rad = axis_of(e.c4, e.s4);
        }
        axes
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A map whose covered area is a cross of two 3 m wide corridors at `angle_rad` and
    /// `angle_rad + 90°` through the centre of a 60 m square.
    fn corridors(angle_rad: f64) -> MagMap {
        let res = 0.1;
        let n = 600;
        let mut m = MagMap::new(0.0, 0.0, res, n, n).unwrap();
        let (c, s) = (angle_rad.cos(), angle_rad.sin());
        for j in 0..n {
            for i in 0..n {
                let (x, y) = (i as f64 * res - 30.0, j as f64 * res - 30.0);
                let along = x * c + y * s;
                let across = -x * s + y * c;
                if (across.abs() < 1.5 && along.abs() < 25.0)
                    || (along.abs() < 1.5 && across.abs() < 25.0)
                {
                    m.set_node(i, j, [20.0, -30.0], 1);
                }
            }
        }
        m
    }

    /// A 0.1 m map of 60 m × 30 m covered along a 3 m corridor at 0° on the left half
    /// and one at 30° on the right half.
    fn two_corridors() -> MagMap {
        let (res, w, h) = (0.1, 600, 300);
        let mut m = MagMap::new(0.0, 0.0, res, w, h).unwrap();
        let (c, s) = (30f64.to_radians().cos(), 30f64.to_radians().sin());
        for j in 0..h {
            for i in 0..w {
                let (x, y) = (i as f64 * res, j as f64 * res);
                let left = x > 2.0 && x < 26.0 && (y - 15.0).abs() < 1.5;
                let (dx, dy) = (x - 34.0, y - 8.0);
                let (along, across) = (dx * c + dy * s, -dx * s + dy * c);
                let right = x > 30.0 && along > 0.0 && along < 28.0 && across.abs() < 1.5;
                if left || right {
                    m.set_node(i, j, [20.0, -30.0], 1);
                }
            }
        }
        m
    }

    #[test]
    fn local_axes_follow_each_corridor() {
        let m = two_corridors();
        let local = m.local_axes(5.0);
        let deg = |a: CoverageAxis| a.axis_rad.to_degrees();
        let left = local.at(14.0, 15.0).unwrap();
        assert!(deg(left).min(90.0 - deg(left)) < 2.0, "{left:?}");
        assert!(left.strength > 0.8, "{left:?}");
        // Halfway along the 30° corridor.
        let p = (
            34.0 + 14.0 * 30f64.to_radians().cos(),
            8.0 + 14.0 * 30f64.to_radians().sin(),
        );
        let right = local.at(p.0, p.1).unwrap();
        assert!((deg(right) - 30.0).abs() < 3.0, "{right:?}");
        assert!(right.strength > 0.8, "{right:?}");
        // No edge within 5 m, or off the map.
        assert!(local.at(14.0, 3.0).is_none());
        assert!(local.at(-1.0, 15.0).is_none() && local.at(14.0, 40.0).is_none());
        // The global axis sits between the two.
        let global = m.coverage_axis().unwrap();
        assert!(deg(global) > 3.0 && deg(global) < 27.0, "{global:?}");
    }

    #[test]
    fn the_axis_of_a_cross_of_corridors_is_their_direction() {
        for deg in [0.0f64, 10.0, 21.0, 37.0, 44.0, 80.0] {
            let a = corridors(deg.to_radians()).coverage_axis().unwrap();
            let err =
                (a.axis_rad.to_degrees() - deg.rem_euclid(90.0) + 45.0).rem_euclid(90.0) - 45.0;
            assert!(
                err.abs() < 1.0,
                "{deg}°: axis {:.2}°",
                a.axis_rad.to_degrees()
            );
            assert!(a.strength > 0.8, "{deg}°: strength {:.2}", a.strength);
        }
    }

    /// Crosses of corridors at `left_rad` and `right_rad` side by side.
    fn two_wings(left_rad: f64, right_rad: f64) -> MagMap {
        let left = corridors(left_rad);
        let right = corridors(right_rad);
        let (res, n) = (0.1, 600);
        let mut m = MagMap::new(0.0, 0.0, res, 2 * n, n).unwrap();
        for j in 0..n {
            for i in 0..n {
                if left.is_covered(i, j) {
                    m.set_node(i, j, [20.0, -30.0], 1);
                }
                if right.is_covered(i, j) {
                    m.set_node(n + i, j, [20.0, -30.0], 1);
                }
            }
        }
        m
    }

    #[test]
    fn each_wing_of_a_building_is_an_axis() {
        // One cross at 0° in the left half, one at 30° in the right half.
        let m = two_wings(0.0, 30f64.to_radians());
        let axes = m.coverage_axes();
        let mut deg: Vec<f64> = axes.iter().map(|a| a.axis_rad.to_degrees()).collect();
        deg.sort_by(f64::total_cmp);
        assert_eq!(deg.len(), 2, "{deg:?}");
        assert!(deg[0].min(90.0 - deg[0]) < 1.5, "{deg:?}");
        assert!((deg[1] - 30.0).abs() < 1.5, "{deg:?}");
        assert!(axes.iter().all(|a| a.strength > 0.35), "{axes:?}");
        // Wings 8° apart are one axis.
        let close = two_wings(0.0, 8f64.to_radians()).coverage_axes();
        assert_eq!(close.len(), 1, "{close:?}");
        // One cross alone: one peak, at its angle.
        let one = corridors(30f64.to_radians()).coverage_axes();
        assert_eq!(one.len(), 1, "{one:?}");
        assert!((one[0].axis_rad.to_degrees() - 30.0).abs() < 1.0, "{one:?}");
        assert!(one[0].strength > 0.7, "{one:?}");
    }

    #[test]
    fn a_round_covered_area_has_no_strong_axis() {
        let (res, n) = (0.1, 400);
        let mut m = MagMap::new(0.0, 0.0, res, n, n).unwrap();
        for j in 0..n {
            for i in 0..n {
                let (x, y) = (i as f64 * res - 20.0, j as f64 * res - 20.0);
                if x.hypot(y) < 15.0 {
                    m.set_node(i, j, [20.0, -30.0], 1);
                }
            }
        }
        let a = m.coverage_axis().unwrap();
        assert!(a.strength < 0.15, "strength {:.2}", a.strength);
        assert!(
            m.coverage_axes().iter().all(|a| a.strength < 0.3),
            "{:?}",
            m.coverage_axes()
        );
        let empty = MagMap::new(0.0, 0.0, res, n, n).unwrap();
        assert_eq!(empty.coverage_axis(), None);
        assert!(empty.coverage_axes().is_empty());
    }
}

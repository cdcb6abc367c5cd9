//! The dominant axis of a map's covered area: the direction (modulo 90°) that the edges
//! of the surveyed corridors and rooms follow, for a heading aid in rectilinear
//! buildings (heuristic drift elimination).

use std::f64::consts::FRAC_PI_2;

use crate::MagMap;

/// Side of the cells the coverage mask is averaged over before its gradient is taken,
/// metres: smooths the staircase of the grid's edge so that an edge at any angle gives
/// its own orientation.
const CELL_M: f64 = 0.5;

/// The dominant axis of a map's covered area, from [`MagMap::coverage_axis`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CoverageAxis {
    /// Direction of the axis, CCW from map +x, rad, in [0, π/2): the building's walls
    /// (and so its corridors) run along `axis_rad + k·π/2`.
    pub axis_rad: f64,
    /// How strongly the edges agree on it, in [0, 1]: the mean resultant length of the
    /// edge orientations modulo 90° (1: every edge along the axis or across it; about 0:
    /// no preferred direction).
    pub strength: f64,
}

impl MagMap {
    /// The dominant axis of the covered area: the coverage mask is averaged over
    /// 0.5 m cells, its gradient taken with a Sobel operator, and the gradient
    /// orientations modulo 90° averaged as unit vectors of four times the angle, each
    /// weighted by the gradient's magnitude. `None` when the map has no edge of its
    /// covered area (nothing or everything covered).
    pub fn coverage_axis(&self) -> Option<CoverageAxis> {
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
        let (mut c4, mut s4, mut total) = (0.0, 0.0, 0.0);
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
                c4 += g * (c2 * c2 - s2 * s2);
                s4 += g * 2.0 * s2 * c2;
                total += g;
            }
        }
        if total <= 0.0 {
            return None;
        }
        Some(CoverageAxis {
            axis_rad: (s4.atan2(c4) / 4.0).rem_euclid(FRAC_PI_2),
            strength: c4.hypot(s4) / total,
        })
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
        let empty = MagMap::new(0.0, 0.0, res, n, n).unwrap();
        assert_eq!(empty.coverage_axis(), None);
    }
}

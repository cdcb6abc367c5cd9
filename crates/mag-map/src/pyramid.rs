//! Coarse-to-fine map pyramid.
//!
//! Level `k + 1` has twice the node spacing of level `k`. Its node `(i, j)` is the mean of
//! the covered ones among the four level-`k` nodes `(2i + di, 2j + dj)`, `di, dj ∈ {0, 1}`
//! (its *children*), and it sits at their centroid: the coarse origin is shifted by half a
//! fine spacing. So a planar field stays exactly planar on every level where all children
//! are covered, and no level is biased in position.
//!
//! A coarse node is covered when *any* of its children is: coarse levels exist to widen
//! the matcher's basin of convergence, and shrinking coverage level by level would defeat
//! that. Where only some children are covered their mean sits off-centre by at most half
//! a fine spacing, which is within the coarse level's own resolution. The support byte of
//! a coarse node is an upper bound of its distance to the nearest sample: the smallest
//! child support plus the child-to-centroid distance (half a fine diagonal).

use crate::grid::{SUPPORT_UNCOVERED, SUPPORT_UNIT_M};
use crate::MagMap;

/// Maps of one area at decreasing resolution; `levels[0]` is the full-resolution map and
/// each further level has twice the node spacing of the one before.
#[derive(Debug, Clone, PartialEq)]
pub struct MapPyramid {
    /// `levels[k]` has node spacing `levels[0].resolution_m() * 2^k`.
    pub levels: Vec<MagMap>,
}

impl MapPyramid {
    /// A pyramid of at most `max_levels` levels (at least one: the map itself). Stops
    /// early when a further level would have fewer than 2 × 2 nodes.
    pub fn build(map: &MagMap, max_levels: usize) -> Self {
        let mut levels = vec![map.clone()];
        while levels.len() < max_levels {
            let Some(next) = levels.last().and_then(half_resolution) else {
                break;
            };
            levels.push(next);
        }
        Self { levels }
    }

    /// The coarsest level.
    pub fn coarsest(&self) -> &MagMap {
        // `levels` is never empty: `build` always holds the full-resolution map.
        &self.levels[self.levels.len() - 1]
    }
}

/// The next pyramid level of `fine`, or `None` when it would be smaller than 2 × 2.
fn half_resolution(fine: &MagMap) -> Option<MagMap> {
    let (fw, fh) = (fine.width(), fine.height());
    let (w, h) = (fw.div_ceil(2), fh.div_ceil(2));
    if w < 2 || h < 2 {
        return None;
    }
    let res = fine.resolution_m();
    let mut coarse = MagMap::new(
        fine.origin_x_m() + 0.5 * res,
        fine.origin_y_m() + 0.5 * res,
        2.0 * res,
        w,
        h,
    )
    .ok()?;
    let offset_units = 0.5 * res * std::f64::consts::SQRT_2 / SUPPORT_UNIT_M;
    for j in 0..h {
        for i in 0..w {
            let mut sum = [0.0f64; 2];
            let mut count = 0u32;
            let mut min_support = SUPPORT_UNCOVERED;
            for (di, dj) in [(0, 0), (1, 0), (0, 1), (1, 1)] {
                if let Some((value, support)) = fine.node(2 * i + di, 2 * j + dj) {
                    if support != SUPPORT_UNCOVERED {
                        sum[0] += f64::from(value[0]);
                        sum[1] += f64::from(value[1]);
                        count += 1;
                        min_support = min_support.min(support);
                    }
                }
            }
            if count > 0 {
                let n = f64::from(count);
                let support = (f64::from(min_support) + offset_units)
                    .round()
                    .min(f64::from(SUPPORT_UNCOVERED - 1)) as u8;
                coarse.set_node(i, j, [(sum[0] / n) as f32, (sum[1] / n) as f32], support);
            }
        }
    }
    Some(coarse)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn planar_field_stays_planar_and_unbiased() {
        let f = |x: f64, y: f64| [(5.0 + 2.0 * x - 3.0 * y) as f32, (1.0 + 0.5 * x) as f32];
        let map = MagMap::from_fn(-3.0, 2.0, 0.1, 64, 40, f).unwrap();
        let pyr = MapPyramid::build(&map, 4);
        assert_eq!(pyr.levels.len(), 4);
        for (k, level) in pyr.levels.iter().enumerate() {
            assert!((level.resolution_m() - 0.1 * f64::from(1u32 << k)).abs() < 1e-12);
            let (x0, y0, x1, y1) = level.extent_m();
            let (x, y) = (0.3 * x0 + 0.7 * x1, 0.6 * y0 + 0.4 * y1);
            let s = level.sample(x, y).unwrap();
            let want = f(x, y);
            assert!((s.value[0] - want[0]).abs() < 1e-4, "level {k}");
            assert!((s.value[1] - want[1]).abs() < 1e-4, "level {k}");
            assert!((s.grad[0][0] - 2.0).abs() < 1e-3 && (s.grad[0][1] + 3.0).abs() < 1e-3);
        }
    }

    #[test]
    fn coverage_if_any_child_is_covered() {
        let mut map = MagMap::new(0.0, 0.0, 0.1, 8, 8).unwrap();
        map.set_node(3, 5, [1.0, 2.0], 0);
        map.set_node(2, 5, [3.0, 4.0], 10);
        let pyr = MapPyramid::build(&map, 10);
        assert_eq!(pyr.levels.len(), 3, "8 -> 4 -> 2 nodes, then stop");
        let l1 = &pyr.levels[1];
        assert_eq!(l1.width(), 4);
        let (value, support) = l1.node(1, 2).unwrap();
        assert_eq!(value, [2.0, 3.0]);
        assert_eq!(support, 1, "0 + 0.071 m / 0.05 m, rounded");
        let covered = l1
            .support()
            .iter()
            .filter(|&&s| s != SUPPORT_UNCOVERED)
            .count();
        assert_eq!(covered, 1);
        assert!(pyr.coarsest().is_covered(0, 1));
    }

    #[test]
    fn odd_sizes_round_up() {
        let map = MagMap::from_fn(0.0, 0.0, 1.0, 5, 3, |x, _| [x as f32, 0.0]).unwrap();
        let l1 = half_resolution(&map).unwrap();
        assert_eq!((l1.width(), l1.height()), (3, 2));
        // The last column has only the fine column 4 as children.
        assert_eq!(l1.node(2, 0).unwrap().0, [4.0, 0.0]);
    }
}

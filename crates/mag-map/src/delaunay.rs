//! Delaunay triangulation of distinct integer points (Bowyer-Watson, exact predicates).
//!
//! The gridder snaps its thinned survey points to an integer lattice first, so the two
//! geometric predicates are evaluated exactly in `i128`: survey lines are straight and
//! evenly sampled, which makes exactly cocircular point quadruples common, and
//! floating-point predicates would then break the cavity of Bowyer-Watson.
//!
//! Points are inserted in Hilbert-curve order and located by a walk from the last
//! inserted triangle, so each insertion touches O(1) triangles on average and the whole
//! triangulation costs O(n log n) (the sort). A large enclosing triangle starts the
//! process; triangles touching its vertices are dropped at the end. That loses only
//! triangles whose circumcircle reaches the far-away super vertices (slivers along the
//! convex hull), which the gridder would drop anyway for their long edges.

/// "No neighbour".
const NONE: u32 = u32::MAX;

/// Largest |coordinate| accepted; keeps every predicate inside `i128` with room to spare
/// (super vertices sit at most `SUPER_SCALE` times further out).
pub(crate) const MAX_COORD: i64 = 1 << 22;
const SUPER_SCALE: i64 = 256;

#[derive(Debug, Clone, Copy)]
struct Tri {
    /// Vertices, counter-clockwise.
    v: [u32; 3],
    /// `n[k]`: neighbour across the edge opposite `v[k]`, i.e. edge `(v[k+1], v[k+2])`.
    n: [u32; 3],
}

/// Twice the signed area of `(a, b, c)`: positive when counter-clockwise.
#[inline]
fn orient(a: [i64; 2], b: [i64; 2], c: [i64; 2]) -> i128 {
    let abx = (b[0] - a[0]) as i128;
    let aby = (b[1] - a[1]) as i128;
    let acx = (c[0] - a[0]) as i128;
    let acy = (c[1] - a[1]) as i128;
    abx * acy - aby * acx
}

/// Whether `d` is strictly inside the circumcircle of the counter-clockwise `(a, b, c)`.
#[inline]
fn in_circle(a: [i64; 2], b: [i64; 2], c: [i64; 2], d: [i64; 2]) -> bool {
    let adx = (a[0] - d[0]) as i128;
    let ady = (a[1] - d[1]) as i128;
    let bdx = (b[0] - d[0]) as i128;
    let bdy = (b[1] - d[1]) as i128;
    let cdx = (c[0] - d[0]) as i128;
    let cdy = (c[1] - d[1]) as i128;
    let alift = adx * adx + ady * ady;
    let blift = bdx * bdx + bdy * bdy;
    let clift = cdx * cdx + cdy * cdy;
    let det = alift * (bdx * cdy - cdx * bdy)
        + blift * (cdx * ady - adx * cdy)
        + clift * (adx * bdy - bdx * ady);
    det > 0
}

/// Index along a Hilbert curve of order 16 of a point with coordinates in `0..65536`.
fn hilbert_index(x: u32, y: u32) -> u64 {
    let (mut x, mut y) = (x & 0xffff, y & 0xffff);
    let mut d: u64 = 0;
    let mut s: u32 = 1 << 15;
    while s > 0 {
        let rx = u32::from(x & s > 0);
        let ry = u32::from(y & s > 0);
        d += u64::from(s) * u64::from(s) * u64::from((3 * rx) ^ ry);
        if ry == 0 {
            if rx == 1 {
                x = 0xffff - x;
                y = 0xffff - y;
            }
            std::mem::swap(&mut x, &mut y);
        }
        s >>= 1;
    }
    d
}

/// Delaunay triangles (counter-clockwise vertex indices into `points`) of distinct points
/// with `|coordinate| <= MAX_COORD`. Fewer than three points, or all collinear, give no
/// triangles. The caller guarantees distinctness and the coordinate bound.
pub(crate) fn triangulate(points: &[[i64; 2]]) -> Vec<[u32; 3]> {
    let n = points.len();
    if n < 3 || n >= (u32::MAX / 4) as usize {
        return Vec::new();
    }
    debug_assert!(points
        .iter()
        .all(|p| p[0].abs() <= MAX_COORD && p[1].abs() <= MAX_COORD));

    // Insertion order: along a Hilbert curve over the bounding box.
    let (mut min, mut max) = ([i64::MAX; 2], [i64::MIN; 2]);
    for p in points {
        for c in 0..2 {
            min[c] = min[c].min(p[c]);
            max[c] = max[c].max(p[c]);
        }
    }
    let span = (max[0] - min[0]).max(max[1] - min[1]).max(1) as f64;
    let scale = 65535.0 / span;
    let mut order: Vec<(u64, u32)> = points
        .iter()
        .enumerate()
        .map(|(k, p)| {
            let hx = ((p[0] - min[0]) as f64 * scale) as u32;
            let hy = ((p[1] - min[1]) as f64 * scale) as u32;
            (hilbert_index(hx.min(65535), hy.min(65535)), k as u32)
        })
        .collect();
    order.sort_unstable();

    // All points plus the three vertices of an enclosing triangle.
    let k = SUPER_SCALE * MAX_COORD;
    let mut pts = Vec::with_capacity(n + 3);
    pts.extend_from_slice(points);
    pts.push([-k, -k]);
    pts.push([k, -k]);
    pts.push([0, k]);
    let s0 = n as u32;

    let mut tris: Vec<Tri> = Vec::with_capacity(2 * n + 2);
    tris.push(Tri {
        v: [s0, s0 + 1, s0 + 2],
        n: [NONE; 3],
    });
    let mut stamp: Vec<u32> = Vec::with_capacity(2 * n + 2);
    stamp.push(0);
    let mut current_stamp = 0u32;
    let mut last = 0u32;
    let mut walk_state = 0x9e37_79b9u32;

    let mut stack: Vec<u32> = Vec::new();
    let mut bad: Vec<u32> = Vec::new();
    // (a, b, triangle outside the cavity across edge a->b, or NONE)
    let mut boundary: Vec<(u32, u32, u32)> = Vec::new();

    for &(_, pi) in &order {
        let p = pts[pi as usize];
        let Some(t0) = locate(&pts, &tris, last, p, &mut walk_state) else {
            continue;
        };

        // Cavity: triangles whose circumcircle strictly contains p, grown from t0.
        current_stamp += 1;
        stack.clear();
        bad.clear();
        boundary.clear();
        stamp[t0 as usize] = current_stamp;
        bad.push(t0);
        stack.push(t0);
        while let Some(t) = stack.pop() {
            let tri = tris[t as usize];
            for e in 0..3 {
                let nb = tri.n[e];
                let a = tri.v[(e + 1) % 3];
                let b = tri.v[(e + 2) % 3];
                if nb != NONE {
                    if stamp[nb as usize] == current_stamp {
                        continue;
                    }
                    let nt = tris[nb as usize];
                    let (va, vb, vc) = (
                        pts[nt.v[0] as usize],
                        pts[nt.v[1] as usize],
                        pts[nt.v[2] as usize],
                    );
                    if in_circle(va, vb, vc, p) {
                        stamp[nb as usize] = current_stamp;
                        bad.push(nb);
                        stack.push(nb);
                        continue;
                    }
                }
                boundary.push((a, b, nb));
            }
        }

        // Re-triangulate the cavity as a fan around p: the bad slots first, then new ones.
        let first_new = tris.len();
        let slot = |idx: usize, bad: &[u32]| -> u32 {
            if idx < bad.len() {
                bad[idx]
            } else {
                (first_new + idx - bad.len()) as u32
            }
        };
        for _ in bad.len()..boundary.len() {
            tris.push(Tri {
                v: [0; 3],
                n: [NONE; 3],
            });
            stamp.push(0);
        }
        for (idx, &(a, b, out)) in boundary.iter().enumerate() {
            let s = slot(idx, &bad);
            // n[0]: across (b, p), the new triangle starting at b;
            // n[1]: across (p, a), the new triangle ending at a.
            let mut n0 = NONE;
            let mut n1 = NONE;
            for (jdx, &(a2, b2, _)) in boundary.iter().enumerate() {
                if a2 == b {
                    n0 = slot(jdx, &bad);
                }
                if b2 == a {
                    n1 = slot(jdx, &bad);
                }
            }
            tris[s as usize] = Tri {
                v: [a, b, pi],
                n: [n0, n1, out],
            };
            if out != NONE {
                let o = &mut tris[out as usize];
                for e in 0..3 {
                    if o.v[(e + 1) % 3] == b && o.v[(e + 2) % 3] == a {
                        o.n[e] = s;
                    }
                }
            }
        }
        last = slot(0, &bad);
    }

    tris.iter()
        .filter(|t| t.v.iter().all(|&v| v < s0))
        .map(|t| t.v)
        .collect()
}

/// The triangle containing `p` (inside or on its boundary), by a stochastic visibility
/// walk from `start`; falls back to a scan if the walk leaves the triangulation.
fn locate(pts: &[[i64; 2]], tris: &[Tri], start: u32, p: [i64; 2], state: &mut u32) -> Option<u32> {
    let mut t = start;
    let max_steps = 4 * tris.len() + 16;
    'walk: for _ in 0..max_steps {
        let tri = tris[t as usize];
        // xorshift: a random first edge makes the walk terminate on any triangulation.
        *state ^= *state << 13;
        *state ^= *state >> 17;
        *state ^= *state << 5;
        let r = (*state % 3) as usize;
        for kk in 0..3 {
            let e = (r + kk) % 3;
            let a = pts[tri.v[(e + 1) % 3] as usize];
            let b = pts[tri.v[(e + 2) % 3] as usize];
            if orient(a, b, p) < 0 {
                if tri.n[e] == NONE {
                    break 'walk;
                }
                t = tri.n[e];
                continue 'walk;
            }
        }
        return Some(t);
    }
    // Not reached for points inside the enclosing triangle; kept as a safety net.
    tris.iter()
        .position(|tri| {
            (0..3).all(|e| {
                orient(
                    pts[tri.v[(e + 1) % 3] as usize],
                    pts[tri.v[(e + 2) % 3] as usize],
                    p,
                ) >= 0
            })
        })
        .map(|k| k as u32)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn check_delaunay(points: &[[i64; 2]], tris: &[[u32; 3]]) {
        for t in tris {
            let (a, b, c) = (
                points[t[0] as usize],
                points[t[1] as usize],
                points[t[2] as usize],
            );
            assert!(orient(a, b, c) > 0, "triangle {t:?} not counter-clockwise");
            for (k, &d) in points.iter().enumerate() {
                if t.contains(&(k as u32)) {
                    continue;
                }
                assert!(
                    !in_circle(a, b, c, d),
                    "point {k} inside circumcircle of {t:?}"
                );
            }
        }
    }

    #[test]
    fn regular_lattice_is_triangulated_completely() {
        // Exactly cocircular everywhere: the hard case for inexact predicates.
        let mut points = Vec::new();
        for j in 0..12 {
            for i in 0..15 {
                points.push([i * 100, j * 1000]);
            }
        }
        let tris = triangulate(&points);
        check_delaunay(&points, &tris);
        let area2: i128 = tris
            .iter()
            .map(|t| {
                orient(
                    points[t[0] as usize],
                    points[t[1] as usize],
                    points[t[2] as usize],
                )
            })
            .sum();
        assert_eq!(
            area2,
            2 * 1400 * 11_000,
            "triangles must tile the lattice's hull"
        );
        assert_eq!(tris.len(), 2 * 14 * 11);
    }

    #[test]
    fn random_points_satisfy_the_empty_circle_property() {
        let mut state = 12345u64;
        let mut next = || {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((state >> 33) % 5000) as i64 - 2500
        };
        let mut points: Vec<[i64; 2]> = (0..400).map(|_| [next(), next()]).collect();
        points.sort_unstable();
        points.dedup();
        let tris = triangulate(&points);
        check_delaunay(&points, &tris);
        // Euler: a triangulation of n points with h on the hull has 2n - 2 - h triangles;
        // with super-vertex hull losses it can only be fewer, and never by much.
        assert!(
            tris.len() + 40 >= 2 * points.len(),
            "{} triangles",
            tris.len()
        );
    }

    fn hull_area2(points: &[[i64; 2]]) -> i128 {
        // Andrew's monotone chain.
        let mut p = points.to_vec();
        p.sort_unstable();
        let mut hull: Vec<[i64; 2]> = Vec::new();
        for pass in 0..2 {
            let start = hull.len();
            for &q in &p {
                while hull.len() >= start + 2
                    && orient(hull[hull.len() - 2], hull[hull.len() - 1], q) <= 0
                {
                    hull.pop();
                }
                hull.push(q);
            }
            hull.pop();
            if pass == 0 {
                p.reverse();
            }
        }
        (0..hull.len())
            .map(|k| orient([0, 0], hull[k], hull[(k + 1) % hull.len()]))
            .sum()
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig {
            cases: std::env::var("PROPTEST_CASES").ok().and_then(|s| s.parse().ok()).unwrap_or(128),
            failure_persistence: None,
            ..proptest::prelude::ProptestConfig::default()
        })]

        /// Random subsets of a small lattice (collinear and cocircular everywhere): the
        /// result is Delaunay, and its triangles tile the convex hull exactly (at this
        /// scale no hull triangle is lost to the far-away enclosing triangle).
        #[test]
        fn lattice_subsets_are_triangulated(mask in proptest::collection::vec(proptest::bool::ANY, 64)) {
            let points: Vec<[i64; 2]> = mask
                .iter()
                .enumerate()
                .filter(|(_, &keep)| keep)
                .map(|(k, _)| [(k % 8) as i64 * 7, (k / 8) as i64 * 5])
                .collect();
            let tris = triangulate(&points);
            check_delaunay(&points, &tris);
            let area2: i128 = tris
                .iter()
                .map(|t| orient(points[t[0] as usize], points[t[1] as usize], points[t[2] as usize]))
                .sum();
            let hull2 = if points.len() >= 3 { hull_area2(&points) } else { 0 };
            proptest::prop_assert!(area2 <= hull2, "overlap: {} > hull {}", area2, hull2);
            proptest::prop_assert!(area2 == hull2, "tiled {} of hull {}", area2, hull2);
        }
    }

    #[test]
    fn degenerate_inputs_give_no_triangles() {
        assert!(triangulate(&[[0, 0], [1, 1]]).is_empty());
        assert!(triangulate(&[[0, 0], [1, 1], [2, 2], [3, 3]]).is_empty());
    }

    #[test]
    fn hilbert_index_is_a_bijection_on_a_small_grid() {
        let mut seen = std::collections::HashSet::new();
        for x in 0..64u32 {
            for y in 0..64u32 {
                assert!(seen.insert(hilbert_index(x << 10, y << 10)));
            }
        }
    }
}

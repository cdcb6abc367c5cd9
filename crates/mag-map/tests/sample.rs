//! Properties of `MagMap::sample`: exact on planar fields, gradient = finite differences,
//! nodes reproduced, `None` where it must be.

use mag_map::{MagMap, SUPPORT_UNCOVERED};
use proptest::prelude::*;

/// Proptest configuration: `PROPTEST_CASES` cases if set, else `default_cases`.
fn config(default_cases: u32) -> ProptestConfig {
    let cases = std::env::var("PROPTEST_CASES")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(default_cases);
    ProptestConfig {
        cases,
        failure_persistence: None,
        ..ProptestConfig::default()
    }
}

/// Geometry of a random map: origin, resolution, width, height.
fn geometry() -> impl Strategy<Value = (f64, f64, f64, usize, usize)> {
    (
        -100.0..100.0f64,
        -100.0..100.0f64,
        0.05..1.0f64,
        2usize..40,
        2usize..40,
    )
}

proptest! {
    #![proptest_config(config(256))]

    /// On a planar field a + b x + c y (per channel) the bilinear value is exact and the
    /// gradient is (b, c) everywhere on the map.
    #[test]
    fn planar_field_is_exact(
        (ox, oy, res, w, h) in geometry(),
        coef in prop::array::uniform3(-20.0..20.0f64),
        coef_v in prop::array::uniform3(-20.0..20.0f64),
        (fu, fv) in (0.0..=1.0f64, 0.0..=1.0f64),
    ) {
        let plane = |c: [f64; 3], x: f64, y: f64| c[0] + c[1] * x + c[2] * y;
        let map = MagMap::from_fn(ox, oy, res, w, h, |x, y| {
            [plane(coef, x, y) as f32, plane(coef_v, x, y) as f32]
        }).unwrap();
        let (x0, y0, x1, y1) = map.extent_m();
        let x = x0 + fu * (x1 - x0);
        let y = y0 + fv * (y1 - y0);
        let s = map.sample(x, y).expect("inside a fully covered map");
        for (ch, c) in [coef, coef_v].into_iter().enumerate() {
            let scale = c[0].abs() + c[1].abs() * x.abs().max(x1.abs()) + c[2].abs() * y.abs().max(y1.abs()) + 1.0;
            let want = plane(c, x, y);
            let tol_value = 1e-5 * scale;
            let tol_grad = 8.0 * f64::from(f32::EPSILON) * scale / res + 1e-4;
            prop_assert!((f64::from(s.value[ch]) - want).abs() <= tol_value,
                "channel {ch}: value {} want {want}", s.value[ch]);
            prop_assert!((f64::from(s.grad[ch][0]) - c[1]).abs() <= tol_grad,
                "channel {ch}: d/dx {} want {}", s.grad[ch][0], c[1]);
            prop_assert!((f64::from(s.grad[ch][1]) - c[2]).abs() <= tol_grad,
                "channel {ch}: d/dy {} want {}", s.grad[ch][1], c[2]);
        }
    }

    /// Inside a cell, the returned gradient equals central finite differences of the
    /// returned value, for arbitrary node values.
    #[test]
    fn gradient_matches_finite_differences(
        (ox, oy, res, w, h) in geometry(),
        seed in any::<u64>(),
        (ci, cj) in (0.0..1.0f64, 0.0..1.0f64),
        (u, v) in (0.1..0.9f64, 0.1..0.9f64),
    ) {
        let mut state = seed | 1;
        let map = MagMap::from_fn(ox, oy, res, w, h, |_, _| {
            let mut next = || {
                state ^= state << 13;
                state ^= state >> 7;
                state ^= state << 17;
                ((state >> 11) as f64 / (1u64 << 53) as f64 * 100.0 - 50.0) as f32
            };
            [next(), next()]
        }).unwrap();
        let i = (ci * (w - 1) as f64) as usize;
        let j = (cj * (h - 1) as f64) as usize;
        let (nx, ny) = map.node_position(i, j);
        let (x, y) = (nx + u * res, ny + v * res);
        let s = map.sample(x, y).unwrap();
        let step = 0.05 * res;
        let f = |x: f64, y: f64| map.sample(x, y).unwrap().value;
        let (xp, xm, yp, ym) = (f(x + step, y), f(x - step, y), f(x, y + step), f(x, y - step));
        let tol = 8.0 * f64::from(f32::EPSILON) * 50.0 / step + 1e-3;
        for c in 0..2 {
            let dx = (f64::from(xp[c]) - f64::from(xm[c])) / (2.0 * step);
            let dy = (f64::from(yp[c]) - f64::from(ym[c])) / (2.0 * step);
            prop_assert!((f64::from(s.grad[c][0]) - dx).abs() <= tol, "c {c}: {} vs fd {dx}", s.grad[c][0]);
            prop_assert!((f64::from(s.grad[c][1]) - dy).abs() <= tol, "c {c}: {} vs fd {dy}", s.grad[c][1]);
        }
    }

    /// Sampling at a node returns that node's value.
    #[test]
    fn nodes_are_reproduced(
        (ox, oy, res, w, h) in geometry(),
        (ci, cj) in (0.0..=1.0f64, 0.0..=1.0f64),
    ) {
        let field = |x: f64, y: f64| [((3.1 * x).sin() * 40.0) as f32, ((1.7 * y).cos() * 30.0 - x) as f32];
        let map = MagMap::from_fn(ox, oy, res, w, h, field).unwrap();
        let i = ((ci * (w - 1) as f64).round() as usize).min(w - 1);
        let j = ((cj * (h - 1) as f64).round() as usize).min(h - 1);
        let (x, y) = map.node_position(i, j);
        let want = map.node(i, j).unwrap().0;
        let got = map.sample(x, y).unwrap().value;
        for c in 0..2 {
            prop_assert!((got[c] - want[c]).abs() <= 1e-5 * (want[c].abs() + 1.0),
                "node ({i}, {j}) channel {c}: {} vs {}", got[c], want[c]);
        }
    }

    /// `None` exactly when one of the four surrounding nodes is uncovered or NaN, or the
    /// point is outside the lattice.
    #[test]
    fn none_when_a_node_is_missing_or_outside(
        (ox, oy, res, w, h) in geometry(),
        (ki, kj) in (0.0..1.0f64, 0.0..1.0f64),
        nan in any::<bool>(),
        (fu, fv) in (0.0..=1.0f64, 0.0..=1.0f64),
        (out_x, out_y) in (-2.0..3.0f64, -2.0..3.0f64),
    ) {
        let bi = ((ki * w as f64) as usize).min(w - 1);
        let bj = ((kj * h as f64) as usize).min(h - 1);
        let (bx, by) = (ox + bi as f64 * res, oy + bj as f64 * res);
        let mut map = MagMap::from_fn(ox, oy, res, w, h, |x, y| {
            let here = (x - bx).abs() < 0.25 * res && (y - by).abs() < 0.25 * res;
            if here && nan { [f32::NAN, 1.0] } else { [1.0, 2.0] }
        }).unwrap();
        if !nan {
            map.set_node(bi, bj, [5.0, 5.0], SUPPORT_UNCOVERED);
        }
        prop_assert!(!map.is_covered(bi, bj));
        // A point anywhere in the map: None iff its cell touches the missing node.
        let (x0, y0, x1, y1) = map.extent_m();
        let x = x0 + fu * (x1 - x0);
        let y = y0 + fv * (y1 - y0);
        let i = (((x - ox) / res) as usize).min(w - 2);
        let j = (((y - oy) / res) as usize).min(h - 2);
        let touches = (bi == i || bi == i + 1) && (bj == j || bj == j + 1);
        prop_assert_eq!(map.sample(x, y).is_none(), touches, "cell ({}, {}) missing ({}, {})", i, j, bi, bj);
        // Outside the lattice: always None.
        let xo = x0 + out_x * (x1 - x0);
        let yo = y0 + out_y * (y1 - y0);
        let outside = xo < x0 || xo > x1 || yo < y0 || yo > y1;
        if outside {
            prop_assert!(map.sample(xo, yo).is_none());
        }
        prop_assert!(map.sample(f64::NAN, y).is_none());
        prop_assert!(map.sample(x, f64::INFINITY).is_none());
    }
}

#[test]
fn uncovered_map_samples_nothing() {
    let map = MagMap::new(0.0, 0.0, 0.1, 10, 10).unwrap();
    assert!(map.sample(0.45, 0.45).is_none());
    assert_eq!(map.covered_fraction(), 0.0);
}

#[test]
fn serde_deserialisation_validates() {
    let mut map = MagMap::from_fn(0.0, 0.0, 0.5, 3, 2, |x, _| [x as f32, 1.0]).unwrap();
    map.set_node(1, 1, [0.0; 2], SUPPORT_UNCOVERED);
    let json = serde_json::to_string(&map).unwrap();
    let back: MagMap = serde_json::from_str(&json).unwrap();
    assert_eq!(back, map);
    let bad = json.replace("\"width\":3", "\"width\":0");
    assert!(serde_json::from_str::<MagMap>(&bad).is_err());
}

/// `MagMap::nearest_covered`: on a map whose left half (x < 5 m) is uncovered, a point
/// in the covered half is itself, a point in the uncovered half finds the covered node
/// straight across the border, and one farther than the radius finds nothing.
#[test]
fn nearest_covered_finds_the_closest_covered_node_within_the_radius() {
    let mut map = MagMap::from_fn(0.0, 0.0, 0.1, 101, 51, |x, y| [x as f32, y as f32]).unwrap();
    for j in 0..map.height() {
        for i in 0..map.width() {
            if map.node_position(i, j).0 < 5.0 - 1e-9 {
                map.set_node(i, j, [0.0, 0.0], SUPPORT_UNCOVERED);
            }
        }
    }
    assert_eq!(map.nearest_covered(7.23, 2.0, 1.0), Some((7.23, 2.0)));
    let (x, y) = map.nearest_covered(4.0, 2.04, 2.0).unwrap();
    assert!(
        (x - 5.0).abs() < 1e-9 && (y - 2.0).abs() < 1e-9,
        "({x}, {y})"
    );
    assert_eq!(map.nearest_covered(1.0, 2.0, 2.0), None);
    assert_eq!(map.nearest_covered(1.0, 2.0, f64::NAN), None);
}

/// Finite nodes whose interpolation overflows f32 give `None`, in either channel, and the
/// same cells with modest values sample (the result must be finite to be returned).
#[test]
fn an_interpolation_that_overflows_is_none() {
    for ch in 0..2 {
        let map = MagMap::from_fn(0.0, 0.0, 1.0, 3, 3, |x, _| {
            let big = if x < 0.5 { -3.0e38f32 } else { 3.0e38 };
            let mut v = [1.0f32, 2.0];
            v[ch] = big;
            v
        })
        .unwrap();
        // Between the columns the x difference overflows (6e38 > f32::MAX).
        assert_eq!(map.sample(0.5, 0.5), None, "channel {ch}");
        assert!(map.sample(1.5, 0.5).is_some(), "channel {ch}");
    }
}

//! Where the Gauss-Newton matcher converges (accepts), its transform agrees with the
//! exhaustive grid search of the same cost (eq. 17) within one map cell and 0.5°.
//! Random 7 m sequences on a synthetic 0.1 m map, the INS placement displaced by up to
//! ±1 m and ±3°, 0.3 µT of feature noise. Figures:
//! `cargo test -p baselines --test gn_vs_grid -- --nocapture`.

mod common;

use baselines::{grid_search, GridConfig};
use mag_map::MapPyramid;
use mm_gn::{Matcher, MatcherConfig, Prior};
use rand::Rng;
use rand_distr::{Distribution, Normal};

#[test]
fn gn_agrees_with_grid_search_where_it_converges() {
    let size_m = 30.0;
    let field = common::Field::random(5, size_m);
    let map = field.map(size_m, 0.1);
    let levels = MapPyramid::build(&map, 4).levels;
    let mut matcher = Matcher::new(MatcherConfig::default()).unwrap();
    let grid_cfg = GridConfig {
        radius_m: 1.5,
        angle_range_rad: 4f64.to_radians(),
        angle_step_rad: 0.25f64.to_radians(),
        refine_levels: 2,
        ..GridConfig::default()
    };
    let mut rng = common::rng(42);
    let noise = Normal::new(0.0, 0.3).unwrap();
    let cases = std::env::var("GRID_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(24usize);
    let (mut converged, mut agree, mut worst_m, mut worst_deg) = (0, 0, 0.0f64, 0.0f64);
    for case in 0..cases {
        // A smooth random 7 m path (71 points 0.1 m apart) well inside the map.
        let mut p = [rng.random_range(9.0..21.0), rng.random_range(9.0..21.0)];
        let mut psi: f64 = rng.random_range(-3.2..3.2);
        let mut truth = vec![p];
        for _ in 0..70 {
            psi += rng.random_range(-0.08..0.08);
            p = [p[0] + 0.1 * psi.cos(), p[1] + 0.1 * psi.sin()];
            truth.push(p);
        }
        let feats: Vec<[f64; 2]> = truth
            .iter()
            .map(|q| {
                let m = field.eval(q[0], q[1]);
                [m[0] + noise.sample(&mut rng), m[1] + noise.sample(&mut rng)]
            })
            .collect();
        // INS placement: rotate about the newest point and shift.
        let c = *truth.last().unwrap();
        let dphi: f64 = rng.random_range(-3.0f64..3.0).to_radians();
        let shift = [rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0)];
        let (s, co) = dphi.sin_cos();
        let ins: Vec<[f64; 2]> = truth
            .iter()
            .map(|q| {
                let d = [q[0] - c[0], q[1] - c[1]];
                [
                    co * d[0] - s * d[1] + c[0] + shift[0],
                    s * d[0] + co * d[1] + c[1] + shift[1],
                ]
            })
            .collect();
        let gn = matcher
            .match_points(&levels, &ins, &feats, Some(&Prior::isotropic(0.7)))
            .unwrap();
        let grid = grid_search(&map, &grid_cfg, &ins, &feats).unwrap().unwrap();
        // The grid must find the truth (it is exhaustive over a range that holds it; with
        // the noise, a weak gradient along the path leaves a few decimetres).
        assert!(
            (grid.position_m[0] - c[0]).hypot(grid.position_m[1] - c[1]) < 0.5,
            "case {case}: grid {grid:?} truth {c:?}"
        );
        if !gn.verdict.is_accepted() {
            continue;
        }
        converged += 1;
        let d_m = (gn.xi[0] - grid.xi[0])
            .abs()
            .max((gn.xi[1] - grid.xi[1]).abs());
        let d_deg = (gn.xi[2] - grid.xi[2]).abs().to_degrees();
        worst_m = worst_m.max(d_m);
        worst_deg = worst_deg.max(d_deg);
        // The continuous optimum is never worse than the grid's (same cost, eq. 17).
        let (c_gn, c_grid) = (
            cost(&map, &ins, &feats, gn.xi),
            cost(&map, &ins, &feats, grid.xi),
        );
        assert!(
            c_gn <= c_grid * 1.001,
            "case {case}: GN {c_gn} grid {c_grid}"
        );
        if d_m <= map.resolution_m() + 1e-9 && d_deg <= 0.5 {
            agree += 1;
        } else {
            eprintln!("case {case}: GN {:?} grid {:?}", gn.xi, grid.xi);
        }
    }
    eprintln!(
        "GN vs grid: {converged}/{cases} GN matches accepted, {agree} of them within one \
         cell and 0.5° of the grid optimum; worst |Δshift| {worst_m:.3} m, |Δφ| {worst_deg:.3}°"
    );
    assert!(
        converged * 2 >= cases,
        "GN accepted only {converged}/{cases}"
    );
    assert_eq!(agree, converged);
}

/// Mean eq. 17 cost per covered point at `xi` (rotation about the newest point).
fn cost(map: &mag_map::MagMap, pts: &[[f64; 2]], f: &[[f64; 2]], xi: [f64; 3]) -> f64 {
    let c = *pts.last().unwrap();
    let (s, co) = xi[2].sin_cos();
    let mut sum = 0.0;
    let mut n = 0;
    for (p, f) in pts.iter().zip(f) {
        let d = [p[0] - c[0], p[1] - c[1]];
        let q = [
            co * d[0] - s * d[1] + c[0] + xi[0],
            s * d[0] + co * d[1] + c[1] + xi[1],
        ];
        if let Some(m) = map.sample(q[0], q[1]) {
            sum += (f64::from(m.value[0]) - f[0]).powi(2) + (f64::from(m.value[1]) - f[1]).powi(2);
            n += 1;
        }
    }
    sum / n as f64
}

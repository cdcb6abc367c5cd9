//! Gridding walking surveys: accuracy between lines, exactness on planar fields, the
//! extrapolation limit and support bytes, input errors.

use mag_map::{
    build_map, GridConfig, MagMap, MapError, SurveyPoint, TrackOffsets, SUPPORT_UNCOVERED,
    SUPPORT_UNIT_M,
};
use proptest::prelude::*;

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

/// A smooth synthetic field: constant background plus Gaussian anomalies of 1-1.3 m
/// standard deviation and 2-5 µT amplitude (per channel).
fn synthetic_field(x: f64, y: f64) -> [f64; 2] {
    // (x0, y0, sigma, amplitude m_h, amplitude m_v)
    const ANOMALIES: [(f64, f64, f64, f64, f64); 8] = [
        (4.0, 5.5, 1.0, 4.0, -3.0),
        (9.5, 12.0, 1.2, -5.0, 2.0),
        (15.0, 4.0, 1.1, 3.0, 4.5),
        (19.0, 15.5, 1.3, -2.5, -4.0),
        (7.0, 17.0, 1.0, 3.5, 2.5),
        (13.0, 8.5, 1.0, 2.0, -5.0),
        (21.0, 9.0, 1.2, -4.0, 3.0),
        (2.5, 11.5, 1.1, -3.0, -2.0),
    ];
    let mut m = [22.0, -38.0];
    for (x0, y0, s, ah, av) in ANOMALIES {
        let g = (-((x - x0).powi(2) + (y - y0).powi(2)) / (2.0 * s * s)).exp();
        m[0] += ah * g;
        m[1] += av * g;
    }
    m
}

/// Survey lines along x at y = 0, 1, ..., `lines - 1` (boustrophedon), a sample every
/// `step_m` over x in [0, length_m].
fn lines_survey(lines: usize, length_m: f64, step_m: f64) -> Vec<Vec<SurveyPoint>> {
    let n = (length_m / step_m).round() as usize;
    (0..lines)
        .map(|line| {
            let mut track: Vec<SurveyPoint> = (0..=n)
                .map(|k| {
                    let (x_m, y_m) = (k as f64 * step_m, line as f64);
                    let v = synthetic_field(x_m, y_m);
                    SurveyPoint {
                        x_m,
                        y_m,
                        value_ut: [v[0] as f32, v[1] as f32],
                    }
                })
                .collect();
            if line % 2 == 1 {
                track.reverse();
            }
            track
        })
        .collect()
}

#[test]
fn held_out_error_between_lines_1m_apart() {
    let tracks = lines_survey(21, 24.0, 0.02);
    let (map, report) = build_map(&tracks, &GridConfig::default()).unwrap();
    assert_eq!(report.samples_in, 21 * 1201);
    assert_eq!(report.samples_rejected, 0);

    // Held-out points: a regular lattice of points strictly between the lines (y = k +
    // 0.1 .. 0.9), away from the line ends, none of them a survey sample.
    let mut sq = 0.0f64;
    let mut max = 0.0f64;
    let mut n = 0usize;
    let mut field_sq = 0.0f64;
    let mut field_mean = [0.0f64; 2];
    let mut truths = Vec::new();
    for gap in 0..20 {
        for fy in [0.1, 0.25, 0.5, 0.75, 0.9] {
            for kx in 0..=230 {
                let (x, y) = (0.5 + kx as f64 * 0.1 + 0.037, gap as f64 + fy);
                let s = map
                    .sample(x, y)
                    .unwrap_or_else(|| panic!("({x}, {y}) between lines must be covered"));
                let truth = synthetic_field(x, y);
                for c in 0..2 {
                    let e = f64::from(s.value[c]) - truth[c];
                    sq += e * e;
                    max = max.max(e.abs());
                    field_mean[c] += truth[c];
                }
                truths.push(truth);
                n += 1;
            }
        }
    }
    for t in &truths {
        for c in 0..2 {
            field_sq += (t[c] - field_mean[c] / n as f64).powi(2);
        }
    }
    let rms = (sq / (2 * n) as f64).sqrt();
    let field_std = (field_sq / (2 * n) as f64).sqrt();
    let msg = format!(
        "held-out interpolation error between survey lines 1 m apart: RMS {rms:.3} µT, \
         max {max:.3} µT over {n} points x 2 channels (field std {field_std:.2} µT); \
         covered {:.1} % of {} nodes, {} nodes by nearest-sample fill",
        100.0 * report.covered_fraction,
        report.nodes,
        report.nodes_nearest
    );
    println!("{msg}");
    // Linear interpolation across a gap h errs by at most h^2/8 * max|d2M/dy2|; allow
    // 10 % plus 0.05 µT for the 0.1 m grid, thinning and low-pass on top.
    let mut max_curv = 0.0f64;
    for ky in 0..=400 {
        for kx in 0..=480 {
            let (x, y, e) = (kx as f64 * 0.05, ky as f64 * 0.05, 1e-3);
            for c in 0..2 {
                let d2 = (synthetic_field(x, y + e)[c] - 2.0 * synthetic_field(x, y)[c]
                    + synthetic_field(x, y - e)[c])
                    / (e * e);
                max_curv = max_curv.max(d2.abs());
            }
        }
    }
    let bound = 1.1 * max_curv / 8.0 + 0.05;
    println!("error bound for this field (1.1 h^2/8 max|d2M/dy2| + 0.05): {bound:.3} µT");
    assert!(max < bound, "{msg}; bound {bound:.3} µT");
    assert!(rms < 0.1 * field_std, "{msg}");
    assert!(rms < 0.1, "{msg}");
}

#[test]
fn coverage_stops_at_the_extrapolation_limit_and_support_is_the_distance() {
    // Two lines 4 m apart (too far to triangulate across) and a diagonal track.
    let mut tracks = Vec::new();
    for y in [0.0, 4.0] {
        tracks.push(
            (0..=300)
                .map(|k| SurveyPoint {
                    x_m: k as f64 * 0.02,
                    y_m: y,
                    value_ut: [1.0 + y as f32, 2.0],
                })
                .collect::<Vec<_>>(),
        );
    }
    tracks.push(
        (0..=200)
            .map(|k| SurveyPoint {
                x_m: 8.0 + k as f64 * 0.015,
                y_m: -1.0 + k as f64 * 0.02,
                value_ut: [0.5, 0.5],
            })
            .collect(),
    );
    let config = GridConfig::default();
    let (map, report) = build_map(&tracks, &config).unwrap();
    let samples: Vec<(f64, f64)> = tracks.iter().flatten().map(|s| (s.x_m, s.y_m)).collect();
    let mut checked = 0;
    for j in 0..map.height() {
        for i in 0..map.width() {
            let (x, y) = map.node_position(i, j);
            let d = samples
                .iter()
                .map(|&(sx, sy)| (sx - x).hypot(sy - y))
                .fold(f64::INFINITY, f64::min);
            let (_, support) = map.node(i, j).unwrap();
            // Nodes clearly inside / outside the limit (the distance transform may
            // overestimate by a small fraction of a node spacing).
            if d <= config.max_extrapolation_m - 0.02 {
                assert_ne!(support, SUPPORT_UNCOVERED, "node at {d} m must be covered");
                let sd = f64::from(support) * SUPPORT_UNIT_M;
                assert!(
                    (sd - d).abs() <= 0.5 * SUPPORT_UNIT_M + 0.02,
                    "support {sd} m vs {d} m"
                );
                checked += 1;
            } else if d > config.max_extrapolation_m + 1e-6 {
                assert_eq!(
                    support, SUPPORT_UNCOVERED,
                    "node at {d} m must be uncovered"
                );
            }
        }
    }
    assert!(checked > 1000);
    assert_eq!(
        report.nodes_covered,
        map.support()
            .iter()
            .filter(|&&s| s != SUPPORT_UNCOVERED)
            .count()
    );
    // Halfway between the far-apart lines nothing is known.
    assert!(map.sample(3.0, 2.0).is_none());
    // Next to a line, the nearest-sample fill holds the line's value.
    let s = map.sample(3.0, 4.8).unwrap();
    assert!((s.value[0] - 5.0).abs() < 1e-5 && s.grad[0][1].abs() < 1e-4);
}

#[test]
fn lines_within_the_edge_limit_are_interpolated_linearly() {
    // Lines 2 m apart, constant along x: the middle gets the mean, linearly.
    let tracks: Vec<Vec<SurveyPoint>> = [0.0, 2.0]
        .iter()
        .map(|&y| {
            (0..=250)
                .map(|k| SurveyPoint {
                    x_m: k as f64 * 0.02,
                    y_m: y,
                    value_ut: [if y == 0.0 { 10.0 } else { 14.0 }, -3.0],
                })
                .collect()
        })
        .collect();
    let (map, _) = build_map(&tracks, &GridConfig::default()).unwrap();
    for (y, want) in [(0.5, 11.0), (1.0, 12.0), (1.5, 13.0)] {
        let s = map.sample(2.53, y).unwrap();
        assert!((s.value[0] - want).abs() < 1e-4, "{y}: {}", s.value[0]);
        assert!((s.grad[0][1] - 2.0).abs() < 1e-3 && s.grad[0][0].abs() < 1e-3);
    }
}

#[test]
fn bad_input_is_an_error() {
    let empty: Vec<Vec<SurveyPoint>> = vec![vec![]];
    assert!(matches!(
        build_map(&empty, &GridConfig::default()),
        Err(MapError::InvalidInput(_))
    ));
    let nan = vec![vec![SurveyPoint {
        x_m: f64::NAN,
        y_m: 0.0,
        value_ut: [1.0, 1.0],
    }]];
    assert!(matches!(
        build_map(&nan, &GridConfig::default()),
        Err(MapError::InvalidInput(_))
    ));
    // Samples 10 000 km apart: refused before any allocation.
    let far = vec![vec![
        SurveyPoint {
            x_m: 0.0,
            y_m: 0.0,
            value_ut: [1.0, 1.0],
        },
        SurveyPoint {
            x_m: 1e7,
            y_m: 1e7,
            value_ut: [1.0, 1.0],
        },
    ]];
    assert!(matches!(
        build_map(&far, &GridConfig::default()),
        Err(MapError::InvalidGeometry(_))
    ));
    let bad_config = GridConfig {
        resolution_m: -0.1,
        ..GridConfig::default()
    };
    assert!(build_map(&lines_survey(2, 1.0, 0.1), &bad_config).is_err());
    // A single sample is fine: a disc of nearest-sample fill.
    let one = vec![vec![SurveyPoint {
        x_m: 1.0,
        y_m: 1.0,
        value_ut: [3.0, 4.0],
    }]];
    let (map, report) = build_map(&one, &GridConfig::default()).unwrap();
    assert_eq!(report.triangles, 0);
    assert_eq!(map.sample(1.0, 1.0).unwrap().value, [3.0, 4.0]);
    // Non-finite samples are dropped and counted.
    let mut tracks = lines_survey(3, 2.0, 0.05);
    tracks[1][5].value_ut[0] = f32::NAN;
    tracks[2][7].y_m = f64::INFINITY;
    let (_, report) = build_map(&tracks, &GridConfig::default()).unwrap();
    assert_eq!(report.samples_rejected, 2);
}

#[test]
fn config_reads_from_json_with_defaults() {
    let c: GridConfig = serde_json::from_str(r#"{"resolution_m": 0.2}"#).unwrap();
    assert_eq!(
        c,
        GridConfig {
            resolution_m: 0.2,
            ..GridConfig::default()
        }
    );
    assert!(serde_json::from_str::<GridConfig>(r#"{"resolution": 0.2}"#).is_err());
}

/// A wobbly, unevenly spaced survey over a planar field.
#[allow(clippy::type_complexity)]
fn arb_planar_survey(
) -> impl Strategy<Value = (Vec<Vec<SurveyPoint>>, [f64; 3], f64, Vec<f64>, f64)> {
    (
        prop::collection::vec(0.6..1.4f64, 2..6),
        prop::array::uniform3(-10.0..10.0f64),
        -0.1..0.1f64,
        0.005..0.05f64,
        any::<u64>(),
        3.0..8.0f64,
    )
        .prop_map(|(gaps, coef, slope, step, seed, length)| {
            let mut ys = vec![0.0];
            for g in &gaps {
                ys.push(ys[ys.len() - 1] + g);
            }
            let mut state = seed | 1;
            let mut jitter = move || {
                state ^= state << 13;
                state ^= state >> 7;
                state ^= state << 17;
                (state >> 11) as f64 / (1u64 << 53) as f64 - 0.5
            };
            let n = (length / step) as usize;
            let tracks = ys
                .iter()
                .map(|&y0| {
                    (0..=n)
                        .map(|k| {
                            let x = k as f64 * step + 0.3 * step * jitter();
                            let y = y0 + slope * x + 0.03 * (1.3 * x + y0).sin() + 0.005 * jitter();
                            let v = coef[0] + coef[1] * x + coef[2] * y;
                            SurveyPoint {
                                x_m: x,
                                y_m: y,
                                value_ut: [v as f32, (-v) as f32],
                            }
                        })
                        .collect()
                })
                .collect();
            (tracks, coef, length, ys, slope)
        })
}

proptest! {
    #![proptest_config(config(24))]

    /// Inside the surveyed area, the built map reproduces a planar field exactly (up to
    /// f32 rounding) with gradient (b, c): the triangulated interpolant is exact on
    /// planes, whatever the line geometry, sampling or thinning.
    #[test]
    fn planar_field_is_exact_between_wobbly_lines(
        (tracks, coef, length, ys, slope) in arb_planar_survey(),
        (fx, fy) in (0.0..1.0f64, 0.0..1.0f64),
    ) {
        // The interpolant alone: with track offsets (on by default) neighbouring lines of
        // separate tracks through one 1 m cell differ by the gradient across them, which
        // the offset estimate takes for an offset (`TrackOffsets`, docs/results.md).
        let config = GridConfig {
            lowpass_window_m: 0.0,
            track_offsets: TrackOffsets { enabled: false, ..TrackOffsets::default() },
            ..GridConfig::default()
        };
        let (map, _) = build_map(&tracks, &config).unwrap();
        // With offsets compared at one point of each cell (`max_lateral_m`) the lines,
        // 0.6 m or more apart, are never compared and the map is the same.
        let aligned = GridConfig {
            track_offsets: TrackOffsets {
                enabled: true,
                max_lateral_m: Some(0.25),
                ..TrackOffsets::default()
            },
            ..config.clone()
        };
        let (map_aligned, report) = build_map(&tracks, &aligned).unwrap();
        prop_assert_eq!(report.tracks_with_offset, 0);
        prop_assert!(map_aligned == map);
        // A point well inside: 0.4 m from the line ends, 0.25 m inside the outer lines
        // (whose y at x is y0 + slope x, +- 0.035 m of wobble and jitter).
        let x = 0.4 + fx * (length - 0.8);
        let y_lo = ys[0] + slope * x + 0.035 + 0.25;
        let y_hi = ys[ys.len() - 1] + slope * x - 0.035 - 0.25;
        prop_assume!(y_hi > y_lo);
        let y = y_lo + fy * (y_hi - y_lo);
        let s = map.sample(x, y);
        prop_assert!(s.is_some(), "({}, {}) inside the survey must be covered", x, y);
        let s = s.unwrap();
        let want = coef[0] + coef[1] * x + coef[2] * y;
        prop_assert!((f64::from(s.value[0]) - want).abs() < 2e-4 * (want.abs() + 1.0),
            "value {} want {}", s.value[0], want);
        prop_assert!((f64::from(s.value[1]) + want).abs() < 2e-4 * (want.abs() + 1.0));
        prop_assert!((f64::from(s.grad[0][0]) - coef[1]).abs() < 2e-2, "{} vs {}", s.grad[0][0], coef[1]);
        prop_assert!((f64::from(s.grad[0][1]) - coef[2]).abs() < 2e-2, "{} vs {}", s.grad[0][1], coef[2]);
    }
}

#[test]
fn built_map_survives_the_file_round_trip() {
    let (map, _) = build_map(&lines_survey(4, 5.0, 0.03), &GridConfig::default()).unwrap();
    let mut bytes = Vec::new();
    mag_map::file::save(&map, &mut bytes).unwrap();
    let back: MagMap = mag_map::file::load(bytes.as_slice()).unwrap();
    assert_eq!(back, map);
}

/// The survey of the gridding benchmark (benches/sample.rs), to print its report:
/// `cargo test -p mag-map --release --test build -- --ignored --nocapture`.
#[test]
#[ignore = "prints figures for docs/results.md"]
fn benchmark_survey_report() {
    let tracks: Vec<Vec<SurveyPoint>> = (0..=100)
        .map(|line| {
            (0..=2000)
                .map(|k| {
                    let x_m = k as f64 * 0.05;
                    let y_m = line as f64 + 0.05 * (0.3 * x_m).sin();
                    let v = synthetic_field(x_m % 24.0, y_m % 20.0);
                    SurveyPoint {
                        x_m,
                        y_m,
                        value_ut: [v[0] as f32, v[1] as f32],
                    }
                })
                .collect()
        })
        .collect();
    let t0 = std::time::Instant::now();
    let (map, report) = build_map(&tracks, &GridConfig::default()).unwrap();
    let elapsed = t0.elapsed();
    println!(
        "{report:#?}\nbuilt {} x {} nodes in {elapsed:?}",
        map.width(),
        map.height()
    );
}

/// RMS error (both channels) between survey lines `spacing_m` apart, at held-out points
/// strictly between them, of the map gridded with `config`.
fn between_lines_rms(spacing_m: f64, config: &GridConfig) -> f64 {
    let lines = (20.0 / spacing_m).floor() as usize + 1;
    let tracks: Vec<Vec<SurveyPoint>> = lines_survey(lines, 24.0, 0.05)
        .into_iter()
        .map(|t| {
            t.into_iter()
                .map(|p| {
                    let y_m = p.y_m * spacing_m;
                    let v = synthetic_field(p.x_m, y_m);
                    SurveyPoint {
                        y_m,
                        value_ut: [v[0] as f32, v[1] as f32],
                        ..p
                    }
                })
                .collect()
        })
        .collect();
    let (map, _) = build_map(&tracks, config).unwrap();
    let (mut sq, mut n) = (0.0f64, 0usize);
    for gap in 0..lines - 1 {
        for f in [0.25, 0.5, 0.75] {
            for kx in 0..=200 {
                let (x, y) = (2.0 + kx as f64 * 0.1 + 0.037, (gap as f64 + f) * spacing_m);
                let s = map.sample(x, y).expect("covered between the lines");
                let truth = synthetic_field(x, y);
                for (v, t) in s.value.iter().zip(truth) {
                    sq += (f64::from(*v) - t).powi(2);
                    n += 1;
                }
            }
        }
    }
    (sq / n as f64).sqrt()
}

#[test]
fn gp_regression_beats_the_triangles_between_lines() {
    let linear = GridConfig {
        track_offsets: TrackOffsets {
            enabled: false,
            ..TrackOffsets::default()
        },
        ..GridConfig::default()
    };
    let gp = GridConfig {
        gp: Some(mag_map::GpConfig::default()),
        ..linear.clone()
    };
    // With the default 0.8 m length scale; at 2 m line spacing the two are alike.
    for (spacing_m, ratio) in [(1.0, 0.6), (1.5, 0.9)] {
        let (e_lin, e_gp) = (
            between_lines_rms(spacing_m, &linear),
            between_lines_rms(spacing_m, &gp),
        );
        println!("lines {spacing_m} m apart: RMS linear {e_lin:.3} µT, GP {e_gp:.3} µT");
        assert!(
            e_gp < ratio * e_lin,
            "{spacing_m} m: GP {e_gp} vs linear {e_lin}"
        );
    }
}

#[test]
fn gp_settings_out_of_range_are_errors() {
    let tracks = lines_survey(3, 4.0, 0.1);
    let bad = GridConfig {
        gp: Some(mag_map::GpConfig {
            length_m: 0.0,
            ..mag_map::GpConfig::default()
        }),
        ..GridConfig::default()
    };
    match build_map(&tracks, &bad) {
        Err(MapError::InvalidInput(msg)) => assert!(msg.contains("gp.length_m"), "{msg}"),
        other => panic!("expected an input error, got {other:?}"),
    }
}

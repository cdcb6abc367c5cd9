//! Per-track offsets (`GridConfig::track_offsets`): a crossing survey whose tracks carry
//! injected constant offsets, gridded with and without the estimate.

use mag_map::{build_map, GridConfig, MagMap, SurveyPoint, TrackOffsets};

/// Smooth field: background plus Gaussian anomalies of 1.5-2 m and 2-4 µT.
fn field(x: f64, y: f64) -> [f64; 2] {
    const ANOMALIES: [(f64, f64, f64, f64, f64); 6] = [
        (4.0, 5.0, 1.5, 4.0, -3.0),
        (10.0, 12.0, 2.0, -3.0, 2.0),
        (15.0, 4.0, 1.8, 3.0, 4.0),
        (19.0, 15.0, 2.0, -2.5, -3.0),
        (6.0, 16.0, 1.5, 3.5, 2.5),
        (13.0, 8.0, 1.6, 2.0, -4.0),
    ];
    let mut m = [22.0, -38.0];
    for (x0, y0, s, ah, av) in ANOMALIES {
        let g = (-((x - x0).powi(2) + (y - y0).powi(2)) / (2.0 * s * s)).exp();
        m[0] += ah * g;
        m[1] += av * g;
    }
    m
}

/// The gridding without track offsets (they are on by default).
fn without_offsets() -> GridConfig {
    GridConfig {
        track_offsets: TrackOffsets {
            enabled: false,
            ..TrackOffsets::default()
        },
        ..GridConfig::default()
    }
}

/// A deterministic offset in [-3, 3] µT per track and channel.
fn injected(t: usize) -> [f64; 2] {
    let h = |k: usize| ((k as f64 * 0.618_034 + 0.123).fract() - 0.5) * 6.0;
    [h(2 * t), h(2 * t + 1)]
}

/// Lines along x every 1 m and along y every 2 m over 20 m x 20 m, each its own track
/// with its own offset.
fn crossing_survey() -> Vec<Vec<SurveyPoint>> {
    let mut tracks = Vec::new();
    let line = |a: [f64; 2], b: [f64; 2], o: [f64; 2]| -> Vec<SurveyPoint> {
        let n = 1000;
        (0..=n)
            .map(|k| {
                let s = k as f64 / n as f64;
                let (x_m, y_m) = (a[0] + s * (b[0] - a[0]), a[1] + s * (b[1] - a[1]));
                let v = field(x_m, y_m);
                SurveyPoint {
                    x_m,
                    y_m,
                    value_ut: [(v[0] + o[0]) as f32, (v[1] + o[1]) as f32],
                }
            })
            .collect()
    };
    for j in 0..=20 {
        let t = tracks.len();
        tracks.push(line([0.0, j as f64], [20.0, j as f64], injected(t)));
    }
    for i in 0..=10 {
        let t = tracks.len();
        let x = 2.0 * i as f64;
        tracks.push(line([x, 0.0], [x, 20.0], injected(t)));
    }
    tracks
}

/// RMS map error about its mean (the gauge leaves one constant free), µT, both channels,
/// over the nodes of the interior.
fn rms_about_mean(map: &MagMap) -> f64 {
    let mut e = Vec::new();
    for i in 0..=38 {
        for j in 0..=38 {
            let (x, y) = (1.0 + 0.47 * i as f64, 1.0 + 0.47 * j as f64);
            let s = map.sample(x, y).expect("interior is covered");
            let f = field(x, y);
            e.push([f64::from(s.value[0]) - f[0], f64::from(s.value[1]) - f[1]]);
        }
    }
    let n = e.len() as f64;
    let mean = [
        e.iter().map(|d| d[0]).sum::<f64>() / n,
        e.iter().map(|d| d[1]).sum::<f64>() / n,
    ];
    let ss: f64 = e
        .iter()
        .map(|d| (d[0] - mean[0]).powi(2) + (d[1] - mean[1]).powi(2))
        .sum();
    (ss / (2.0 * n)).sqrt()
}

#[test]
fn injected_track_offsets_are_removed() {
    let tracks = crossing_survey();
    let off = without_offsets();
    let on = GridConfig {
        track_offsets: TrackOffsets {
            enabled: true,
            heading_terms: false,
            ..TrackOffsets::default()
        },
        ..GridConfig::default()
    };
    let (map_off, report_off) = build_map(&tracks, &off).unwrap();
    let (map_on, report_on) = build_map(&tracks, &on).unwrap();
    assert_eq!(report_off.tracks_with_offset, 0);
    assert!(report_off.track_offsets_ut.iter().all(|o| *o == [0.0; 2]));
    assert_eq!(report_on.tracks_with_offset, tracks.len());

    // Estimated offsets equal the injected ones up to one constant per channel.
    for c in 0..2 {
        let d: Vec<f64> = report_on
            .track_offsets_ut
            .iter()
            .enumerate()
            .map(|(t, o)| f64::from(o[c]) - injected(t)[c])
            .collect();
        let mean = d.iter().sum::<f64>() / d.len() as f64;
        let worst = d.iter().map(|x| (x - mean).abs()).fold(0.0, f64::max);
        assert!(worst < 0.3, "channel {c}: worst offset error {worst:.3} µT");
    }

    let (e_off, e_on) = (rms_about_mean(&map_off), rms_about_mean(&map_on));
    assert!(
        e_on < 0.25 * e_off && e_on < 0.4,
        "map error about its mean: {e_off:.3} µT without, {e_on:.3} µT with offsets"
    );
}

#[test]
fn consistent_tracks_get_no_offsets() {
    // Without injected offsets the estimate stays near zero: what is left is the
    // estimator's resolution here (two crossing tracks sample different parts of a 1 m
    // cell of a field with gradients up to about 2 µT/m).
    let tracks: Vec<Vec<SurveyPoint>> = crossing_survey()
        .into_iter()
        .enumerate()
        .map(|(t, tr)| {
            let o = injected(t);
            tr.into_iter()
                .map(|p| SurveyPoint {
                    value_ut: [
                        (f64::from(p.value_ut[0]) - o[0]) as f32,
                        (f64::from(p.value_ut[1]) - o[1]) as f32,
                    ],
                    ..p
                })
                .collect()
        })
        .collect();
    let on = GridConfig {
        track_offsets: TrackOffsets {
            enabled: true,
            heading_terms: false,
            ..TrackOffsets::default()
        },
        ..GridConfig::default()
    };
    let (_, report) = build_map(&tracks, &on).unwrap();
    let worst = report
        .track_offsets_ut
        .iter()
        .flat_map(|o| o.iter().map(|v| v.abs()))
        .fold(0.0f32, f32::max);
    assert!(worst < 0.3, "offsets of consistent tracks up to {worst} µT");
}

#[test]
fn old_configs_still_load() {
    // A config without the section takes the defaults (on, with heading terms and
    // shrinkage); one written before `shrinkage` existed loads with it on.
    let cfg: GridConfig = serde_json::from_str(r#"{"resolution_m": 0.2}"#).unwrap();
    assert_eq!(cfg.track_offsets, TrackOffsets::default());
    assert!(cfg.track_offsets.enabled && cfg.track_offsets.heading_terms);
    assert!(cfg.track_offsets.shrinkage);
    let cfg: GridConfig = serde_json::from_str(r#"{"track_offsets": {"enabled": false}}"#).unwrap();
    assert!(!cfg.track_offsets.enabled);
    let cfg: GridConfig =
        serde_json::from_str(r#"{"track_offsets": {"enabled": true, "cell_m": 0.5}}"#).unwrap();
    assert!(cfg.track_offsets.enabled);
    assert_eq!(cfg.track_offsets.min_shared_cells, 5);
    assert!(GridConfig {
        track_offsets: TrackOffsets {
            cell_m: 0.0,
            ..TrackOffsets::default()
        },
        ..GridConfig::default()
    }
    .validate()
    .is_err());
}

#[test]
fn an_inconsistent_track_is_the_one_left_out() {
    // The crossing survey plus one diagonal track whose values follow the field 3 m away
    // (a mislabelled walk).
    let mut tracks = crossing_survey();
    let bad: Vec<SurveyPoint> = (0..=1000)
        .map(|k| {
            let s = 20.0 * k as f64 / 1000.0;
            let v = field(s + 3.0, s - 3.0);
            SurveyPoint {
                x_m: s,
                y_m: s,
                value_ut: [v[0] as f32, v[1] as f32],
            }
        })
        .collect();
    tracks.push(bad);
    let bad_index = tracks.len() - 1;
    let with = |limit: Option<f64>| GridConfig {
        track_offsets: TrackOffsets {
            enabled: true,
            heading_terms: false,
            max_track_residual_ut: limit,
            ..TrackOffsets::default()
        },
        ..GridConfig::default()
    };
    let (_, report) = build_map(&tracks, &with(None)).unwrap();
    assert_eq!(report.tracks_dropped, 0);
    let res: Vec<f32> = report
        .track_residual_ut
        .iter()
        .map(|r| r.expect("every track overlaps"))
        .collect();
    let worst = (0..res.len())
        .max_by(|&a, &b| res[a].total_cmp(&res[b]))
        .unwrap();
    assert_eq!(worst, bad_index, "residuals {res:?}");
    // A limit between the consistent tracks' residuals and the bad one's drops exactly it.
    let second = res
        .iter()
        .enumerate()
        .filter(|(t, _)| *t != bad_index)
        .map(|(_, r)| *r)
        .fold(0.0f32, f32::max);
    assert!(res[bad_index] > 1.5 * second, "residuals {res:?}");
    let limit = f64::from(0.5 * (res[bad_index] + second));
    let (_, report) = build_map(&tracks, &with(Some(limit))).unwrap();
    assert_eq!(report.tracks_dropped, 1);
    assert!(report.samples_in > 0);
}

#[test]
fn heading_dependent_errors_are_removed_with_heading_terms() {
    // Every track walks its line out and back 0.3 m beside it; its m_h carries
    // o + a cos ψ + b sin ψ (a bias turning with the phone), its m_v a constant.
    let mut tracks = Vec::new();
    let mut line = |a: [f64; 2], b: [f64; 2]| {
        let t = tracks.len();
        let o = injected(t);
        let amp = injected(t + 100);
        let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
        let len = dx.hypot(dy);
        let (ux, uy) = (dx / len, dy / len);
        let mut pts = Vec::new();
        for (from, to, side) in [(a, b, 0.0), (b, a, 0.3)] {
            let psi = (to[1] - from[1]).atan2(to[0] - from[0]);
            for k in 0..=1000 {
                let s = k as f64 / 1000.0;
                let x_m = from[0] + s * (to[0] - from[0]) - side * uy;
                let y_m = from[1] + s * (to[1] - from[1]) + side * ux;
                let v = field(x_m, y_m);
                let e_h = o[0] + amp[0] * psi.cos() + amp[1] * psi.sin();
                pts.push(SurveyPoint {
                    x_m,
                    y_m,
                    value_ut: [(v[0] + e_h) as f32, (v[1] + o[1]) as f32],
                });
            }
        }
        tracks.push(pts);
    };
    for j in 0..=20 {
        line([0.0, j as f64], [20.0, j as f64]);
    }
    for i in 0..=10 {
        line([2.0 * i as f64, 0.0], [2.0 * i as f64, 20.0]);
    }
    let cfg = |heading_terms: bool| GridConfig {
        track_offsets: TrackOffsets {
            enabled: true,
            heading_terms,
            ..TrackOffsets::default()
        },
        ..GridConfig::default()
    };
    let (map_const, _) = build_map(&tracks, &cfg(false)).unwrap();
    let (map_heading, report) = build_map(&tracks, &cfg(true)).unwrap();
    let (e_const, e_heading) = (rms_about_mean(&map_const), rms_about_mean(&map_heading));
    assert!(
        e_heading < 0.5 * e_const && e_heading < 0.5,
        "map error about its mean: {e_const:.3} µT with offsets only, {e_heading:.3} µT with heading terms"
    );
    assert!(report.track_heading_amplitude_ut.iter().any(|a| a[0] > 1.0));
}

/// The crossing survey without injected offsets but with an error of about 1 µT that
/// wanders along each track (a slow sinusoid of its own phase and wavelength per track
/// and channel): the fitted offsets are then noise.
fn noisy_consistent_survey() -> Vec<Vec<SurveyPoint>> {
    crossing_survey()
        .into_iter()
        .enumerate()
        .map(|(t, tr)| {
            let o = injected(t);
            let ph = injected(t + 50);
            let n = tr.len() as f64;
            tr.into_iter()
                .enumerate()
                .map(|(k, p)| {
                    let s = k as f64 / n;
                    let e = [
                        (std::f64::consts::TAU * (1.3 + 0.2 * ph[0]) * s + ph[1]).sin(),
                        (std::f64::consts::TAU * (1.7 + 0.2 * ph[1]) * s + ph[0]).cos(),
                    ];
                    SurveyPoint {
                        value_ut: [
                            (f64::from(p.value_ut[0]) - o[0] + e[0]) as f32,
                            (f64::from(p.value_ut[1]) - o[1] + e[1]) as f32,
                        ],
                        ..p
                    }
                })
                .collect()
        })
        .collect()
}

fn worst_offset(report: &mag_map::BuildReport) -> f32 {
    report
        .track_offsets_ut
        .iter()
        .flat_map(|o| o.iter().map(|v| v.abs()))
        .fold(0.0f32, f32::max)
}

#[test]
fn offsets_of_noise_are_shrunk_and_real_ones_kept() {
    // Constant offsets only: on these one-way lines a heading term is collinear with
    // the offset and would take a share of it.
    let cfg = |shrinkage: bool| GridConfig {
        track_offsets: TrackOffsets {
            enabled: true,
            heading_terms: false,
            shrinkage,
            ..TrackOffsets::default()
        },
        ..GridConfig::default()
    };
    let tracks = noisy_consistent_survey();
    let (_, raw) = build_map(&tracks, &cfg(false)).unwrap();
    let (_, shrunk) = build_map(&tracks, &cfg(true)).unwrap();
    let (w_raw, w_shrunk) = (worst_offset(&raw), worst_offset(&shrunk));
    eprintln!("noise: worst |o| {w_raw} µT raw, {w_shrunk} µT shrunk");
    assert!(w_raw > 0.2, "the noise should produce offsets: {w_raw} µT");
    assert!(
        w_shrunk < 0.3 * w_raw,
        "worst offset {w_raw:.3} µT raw, {w_shrunk:.3} µT shrunk"
    );

    // The same noise on top of injected ±3 µT offsets: these are kept (up to the gauge's
    // constant), within about the noise's own effect.
    let with_offsets: Vec<Vec<SurveyPoint>> = tracks
        .into_iter()
        .enumerate()
        .map(|(t, tr)| {
            let o = injected(t);
            tr.into_iter()
                .map(|p| SurveyPoint {
                    value_ut: [
                        (f64::from(p.value_ut[0]) + o[0]) as f32,
                        (f64::from(p.value_ut[1]) + o[1]) as f32,
                    ],
                    ..p
                })
                .collect()
        })
        .collect();
    let (_, report) = build_map(&with_offsets, &cfg(true)).unwrap();
    for c in 0..2 {
        let d: Vec<f64> = report
            .track_offsets_ut
            .iter()
            .enumerate()
            .map(|(t, o)| f64::from(o[c]) - injected(t)[c])
            .collect();
        let mean = d.iter().sum::<f64>() / d.len() as f64;
        let worst = d.iter().map(|x| (x - mean).abs()).fold(0.0, f64::max);
        assert!(worst < 0.8, "channel {c}: worst offset error {worst:.3} µT");
    }
}

#[test]
fn a_track_compared_only_with_itself_gets_no_parameters() {
    // Parallel lines 4 m apart that never meet, each walked out and back 0.6 m beside
    // itself across a strong cross-track gradient, without any error: the two passes of
    // a line differ by the gradient, not by a heading-dependent bias, so nothing may be
    // fitted (before the fix every line got heading terms of about 1 µT).
    let tracks: Vec<Vec<SurveyPoint>> = (0..5)
        .map(|j| {
            let y0 = 4.0 * j as f64;
            let mut pts = Vec::new();
            for (from, to, side) in [(0.0, 20.0, 0.0), (20.0, 0.0, 0.6)] {
                for k in 0..=1000 {
                    let x_m = from + (to - from) * k as f64 / 1000.0;
                    let y_m = y0 + side;
                    let v = field(x_m, y_m);
                    let v = [v[0] + 2.0 * y_m, v[1] - 1.5 * y_m];
                    pts.push(SurveyPoint {
                        x_m,
                        y_m,
                        value_ut: [v[0] as f32, v[1] as f32],
                    });
                }
            }
            pts
        })
        .collect();
    let cfg = GridConfig {
        track_offsets: TrackOffsets {
            enabled: true,
            heading_terms: true,
            shrinkage: false,
            ..TrackOffsets::default()
        },
        ..GridConfig::default()
    };
    let (map_on, report) = build_map(&tracks, &cfg).unwrap();
    let (map_off, _) = build_map(&tracks, &without_offsets()).unwrap();
    assert_eq!(report.tracks_with_offset, 0);
    assert!(report
        .track_heading_amplitude_ut
        .iter()
        .all(|a| *a == [0.0; 2]));
    assert_eq!(map_on, map_off);
}

/// Three survey walks without any error, each a serpentine of 20 m lines along x 0.6 m
/// apart over its own band of the building, the bands overlapping by 2 m (there the lines
/// of two walks run side by side, 0.3 m apart), in a field with a strong gradient across
/// the lines (2.5 and −2 µT/m on top of the anomalies): like synthetic building B, where
/// each walk meets itself in far more cells than it meets the others.
fn serpentine_survey() -> Vec<Vec<SurveyPoint>> {
    (0..3)
        .map(|t| {
            let y0 = 4.0 * t as f64 + 0.3 * (t % 2) as f64;
            let mut pts = Vec::new();
            for line in 0..10 {
                let y_m = y0 + 0.6 * line as f64;
                let (from, to) = if line % 2 == 0 {
                    (0.0, 20.0)
                } else {
                    (20.0, 0.0)
                };
                for k in 0..=1000 {
                    let x_m = from + (to - from) * k as f64 / 1000.0;
                    let v = field(x_m, y_m);
                    pts.push(SurveyPoint {
                        x_m,
                        y_m,
                        value_ut: [(v[0] + 2.5 * y_m) as f32, (v[1] - 2.0 * y_m) as f32],
                    });
                }
            }
            pts
        })
        .collect()
}

#[test]
fn walks_side_by_side_in_a_strong_gradient_get_no_offsets() {
    // Fitted in the shared cells only (the default), the heading terms take the gradient
    // between a walk's out and back lines for a bias (about 0.65 µT here); the gradient
    // allowance counts it against them and the shrinkage removes it.
    let tracks = serpentine_survey();
    let cfg = |gradient_allowance: bool| GridConfig {
        track_offsets: TrackOffsets {
            gradient_allowance,
            ..TrackOffsets::default()
        },
        ..GridConfig::default()
    };
    let worst_heading = |r: &mag_map::BuildReport| {
        r.track_heading_amplitude_ut
            .iter()
            .flat_map(|a| a.iter().copied())
            .fold(0.0f32, f32::max)
    };
    let (_, plain) = build_map(&tracks, &cfg(false)).unwrap();
    let (_, report) = build_map(&tracks, &cfg(true)).unwrap();
    assert!(report.tracks_with_offset >= 2, "the walks overlap");
    eprintln!(
        "side by side: worst |o| {} / {} µT, heading terms {} / {} µT (without / with the allowance)",
        worst_offset(&plain),
        worst_offset(&report),
        worst_heading(&plain),
        worst_heading(&report)
    );
    assert!(
        worst_heading(&plain) > 0.3,
        "the case should fit heading terms"
    );
    assert!(
        worst_offset(&report) < 0.3 && worst_heading(&report) < 0.3,
        "offsets up to {} µT, heading terms up to {} µT",
        worst_offset(&report),
        worst_heading(&report)
    );
}

/// Synthetic building B's three survey walks (no offsets, no heading errors) placed along
/// their PDR tracks (`{"survey":{"interpolation":"track"}}`), every fourth sample: CSV
/// `track,x_m,y_m,m_h_ut,m_v_ut`, dumped from `examples/survey_shape` of `magloc`.
fn building_b_survey() -> Vec<Vec<SurveyPoint>> {
    use std::io::Read;
    let gz = include_bytes!("fixtures/building-b-survey-track.csv.gz");
    let mut text = String::new();
    flate2::read::GzDecoder::new(&gz[..])
        .read_to_string(&mut text)
        .unwrap();
    let mut tracks: Vec<Vec<SurveyPoint>> = Vec::new();
    for line in text.lines() {
        let f: Vec<f64> = line.split(',').map(|v| v.parse().unwrap()).collect();
        let t = f[0] as usize;
        if tracks.len() <= t {
            tracks.resize_with(t + 1, Vec::new);
        }
        tracks[t].push(SurveyPoint {
            x_m: f[1],
            y_m: f[2],
            value_ut: [f[3] as f32, f[4] as f32],
        });
    }
    tracks
}

#[test]
fn building_b_walks_get_no_offsets() {
    // Each walk meets itself in far more cells than the others, in a field that changes
    // by 2-3 µT inside a cell; counting those cells (before `shared_cells_only`) made the
    // offsets' variances tiny and kept offsets of up to 5.4 µT through the shrinkage.
    let tracks = building_b_survey();
    assert_eq!(tracks.len(), 3);
    let cfg = |shared_cells_only: bool| GridConfig {
        track_offsets: TrackOffsets {
            shared_cells_only,
            ..TrackOffsets::default()
        },
        ..GridConfig::default()
    };
    let (_, report) = build_map(&tracks, &cfg(true)).unwrap();
    let (_, old) = build_map(&tracks, &cfg(false)).unwrap();
    eprintln!(
        "building B: worst |o| {} µT, {} µT before",
        worst_offset(&report),
        worst_offset(&old)
    );
    assert!(worst_offset(&old) > 1.0, "the old rule should fail here");
    assert_eq!(report.tracks_with_offset, 3, "the walks overlap");
    assert!(worst_offset(&report) < 0.3, "{:?}", report.track_offsets_ut);
}

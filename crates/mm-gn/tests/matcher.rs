//! Matching on synthetic fields: recovery, rejection, the offset option, degenerate
//! inputs. Case counts scale with `MM_GN_CASES_SCALE` (default 1 = 200 cases per test).

mod common;

use std::sync::OnceLock;

use common::{make_case, Field, Source};
use mag_map::MagMap;
use mm_gn::{Matcher, MatcherConfig, MmError, Prior, RejectReason, Verdict};
use proptest::prelude::*;
use rand::Rng;

/// The four synthetic buildings of the figures (docs/results.md) with their pyramids,
/// built once per test binary.
fn fields() -> &'static [(Field, Vec<MagMap>)] {
    static F: OnceLock<Vec<(Field, Vec<MagMap>)>> = OnceLock::new();
    F.get_or_init(|| {
        (0..4)
            .map(|s| {
                let f = Field::random(1000 + s);
                let map = f.map(0.1);
                let levels = common::pyramid(&map, 5);
                (f, levels)
            })
            .collect()
    })
}

#[derive(Debug, Default)]
struct Tally {
    n: usize,
    accepted: usize,
    /// Accepted with the newest point within `tol_m` of the truth.
    position_ok: usize,
    /// ... and the rotation within 1°.
    both_ok: usize,
    /// Accepted with |dphi error| within 3 reported standard deviations.
    rotation_within_3_sigma: usize,
    /// Sum of squared normalised position errors (for calibration).
    z2_position: f64,
}

#[allow(clippy::too_many_arguments)]
fn tally(
    cfg: MatcherConfig,
    n: usize,
    shift_m: f64,
    phi_deg: f64,
    bias_ut: [f64; 2],
    prior_sigma_m: f64,
    tol_m: f64,
    seed: u64,
    source: impl Fn(&mut rand_chacha::ChaCha8Rng) -> Source,
) -> Tally {
    let mut matcher = Matcher::new(cfg).unwrap();
    let prior = Prior::isotropic(prior_sigma_m);
    let mut rng = common::rng(seed);
    let mut t = Tally::default();
    for i in 0..n {
        let (field, levels) = &fields()[i % fields().len()];
        let src = source(&mut rng);
        let case = make_case(&mut rng, field, shift_m, phi_deg, 0.4, bias_ut, src);
        let m = matcher
            .match_sequence(levels, &case.sequence, Some(&prior))
            .unwrap();
        t.n += 1;
        if !m.verdict.is_accepted() {
            continue;
        }
        t.accepted += 1;
        let truth = case.truth(case.sequence.newest().unwrap().position_m);
        let ex = m.position_m[0] - truth[0];
        let ey = m.position_m[1] - truth[1];
        let dphi = m.xi[2] - case.phi_rad;
        if ex.hypot(ey) < tol_m {
            t.position_ok += 1;
            if dphi.abs() < 1f64.to_radians() {
                t.both_ok += 1;
            }
        }
        if dphi.abs() <= 3.0 * m.covariance[(2, 2)].sqrt() {
            t.rotation_within_3_sigma += 1;
        }
        let c = m.position_covariance_m2;
        let det = c[(0, 0)] * c[(1, 1)] - c[(0, 1)] * c[(1, 0)];
        t.z2_position +=
            (c[(1, 1)] * ex * ex - 2.0 * c[(0, 1)] * ex * ey + c[(0, 0)] * ey * ey) / det;
    }
    eprintln!("{t:?}");
    t
}

fn frac(k: usize, n: usize) -> f64 {
    k as f64 / n as f64
}

#[test]
fn recovers_shifts_of_2_m_and_turns_of_10_deg() {
    let n = common::cases(200);
    let t = tally(
        MatcherConfig::default(),
        n,
        2.0,
        10.0,
        [0.0; 2],
        2.0,
        0.1,
        11,
        |_| Source::Field,
    );
    // Issue target: < 0.1 m and < 1° in >= 99 %. Met since the sequence averages the
    // feature over each 0.1 m (`FeatureFilter::BinMean`): 99.8 % on 2000 cases in
    // docs/results.md (97.0 % with the paper's interpolation, which keeps one sample in
    // four and leaves the rotation of a 7 m profile at 0.4 µT with a median sigma of
    // 0.34° instead of 0.16°). The rotation is also checked against the reported
    // covariance.
    assert!(frac(t.both_ok, t.n) >= 0.99, "{t:?}");
    assert!(frac(t.rotation_within_3_sigma, t.accepted) >= 0.98, "{t:?}");
    // Covariance calibration: mean squared Mahalanobis position error ~ 2 (2 dof).
    let mean_z2 = t.z2_position / t.accepted as f64;
    assert!((0.8..5.0).contains(&mean_z2), "mean z² {mean_z2}, {t:?}");
}

#[test]
fn recovers_shifts_of_5_m_with_pyramid_and_search() {
    let n = common::cases(200);
    let t = tally(
        MatcherConfig::default(),
        n,
        5.0,
        10.0,
        [0.0; 2],
        3.0,
        0.1,
        12,
        |_| Source::Field,
    );
    // Issue target >= 95 % (< 0.1 m and < 1°).
    assert!(frac(t.both_ok, t.n) >= 0.95, "{t:?}");
}

#[test]
fn coarse_to_fine_widens_the_basin_without_search() {
    // The paper's single start (no search): the pyramid alone must beat level 0 alone.
    let n = common::cases(200);
    let single = MatcherConfig {
        search_starts: 1,
        ..MatcherConfig::default()
    };
    let fine = MatcherConfig {
        levels_used: 1,
        ..single
    };
    let c2f = tally(single, n, 5.0, 10.0, [0.0; 2], 3.0, 0.1, 13, |_| {
        Source::Field
    });
    let flat = tally(fine, n, 5.0, 10.0, [0.0; 2], 3.0, 0.1, 13, |_| {
        Source::Field
    });
    assert!(
        c2f.position_ok > flat.position_ok + n / 20,
        "c2f {c2f:?} fine {flat:?}"
    );
}

#[test]
fn rejects_sequences_from_elsewhere_and_noise() {
    let n = common::cases(200);
    // Features from 12-18 m away: their true source is beyond the jump gate (2 m prior:
    // 7.4 m, plus up to 2.8 m of INS displacement), so any accept is false. (From 7-12 m,
    // accepts happen and are at the features' true source: see docs/results.md.)
    let elsewhere = |r: &mut rand_chacha::ChaCha8Rng| {
        let a = r.random_range(0.0..std::f64::consts::TAU);
        let d = r.random_range(12.0..18.0);
        Source::Elsewhere([d * a.cos(), d * a.sin()])
    };
    // Issue target, >= 98 % rejected, at the default config (3 µT residual limit, set
    // for maps gridded from real surveys): the significance test does it.
    let t = tally(
        MatcherConfig::default(),
        n,
        2.0,
        10.0,
        [0.0; 2],
        2.0,
        0.1,
        21,
        elsewhere,
    );
    assert!(frac(t.accepted, t.n) <= 0.02, "elsewhere, default: {t:?}");
    // Without it the 3 µT limit lets several times as many through (6.8 % on 2000
    // cases in docs/results.md), so the check is what meets the target.
    let loose = tally(
        MatcherConfig {
            max_sigma_residual_ut_m: 1e9,
            ..MatcherConfig::default()
        },
        n,
        2.0,
        10.0,
        [0.0; 2],
        2.0,
        0.1,
        21,
        elsewhere,
    );
    assert!(
        loose.accepted >= t.accepted + n / 50,
        "without the significance test: {loose:?}"
    );
    // On an exact map the tight residual limit of 1 µT meets it too.
    let tight = MatcherConfig {
        max_rms_residual_ut: 1.0,
        ..MatcherConfig::default()
    };
    let t = tally(tight, n, 2.0, 10.0, [0.0; 2], 2.0, 0.1, 21, elsewhere);
    assert!(frac(t.accepted, t.n) <= 0.02, "elsewhere, 1 µT: {t:?}");
    for std_ut in [0.5, 3.0] {
        let t = tally(
            MatcherConfig::default(),
            n,
            2.0,
            10.0,
            [0.0; 2],
            2.0,
            0.1,
            22,
            |_| Source::Noise(std_ut),
        );
        assert!(frac(t.accepted, t.n) <= 0.02, "noise {std_ut}: {t:?}");
    }
}

#[test]
fn offset_option_recovers_a_biased_magnetometer() {
    let n = common::cases(200);
    let on = MatcherConfig {
        estimate_offset: true,
        ..MatcherConfig::default()
    };
    let with = tally(on, n, 2.0, 10.0, [5.0, 5.0], 2.0, 0.2, 31, |_| {
        Source::Field
    });
    // Exact map: the tight residual limit (see `rejects_sequences_from_elsewhere...`).
    let without = tally(
        MatcherConfig {
            max_rms_residual_ut: 1.0,
            ..MatcherConfig::default()
        },
        n,
        2.0,
        10.0,
        [5.0, 5.0],
        2.0,
        0.2,
        31,
        |_| Source::Field,
    );
    assert!(
        frac(with.position_ok, with.n) >= 0.9,
        "with offsets: {with:?}"
    );
    // Without the offset the residual stays at ~5 µT: rejected, not silently wrong.
    assert!(
        frac(without.accepted, without.n) <= 0.02,
        "without: {without:?}"
    );
}

#[test]
fn estimated_offset_is_the_bias() {
    let (field, levels) = &fields()[0];
    let mut rng = common::rng(41);
    let mut matcher = Matcher::new(MatcherConfig {
        estimate_offset: true,
        ..MatcherConfig::default()
    })
    .unwrap();
    let mut good = 0;
    for _ in 0..20 {
        let case = make_case(&mut rng, field, 1.0, 5.0, 0.4, [4.0, -3.0], Source::Field);
        let m = matcher
            .match_sequence(levels, &case.sequence, Some(&Prior::isotropic(2.0)))
            .unwrap();
        if m.verdict.is_accepted()
            && (m.offset_ut[0] - 4.0).abs() < 0.3
            && (m.offset_ut[1] + 3.0).abs() < 0.3
        {
            good += 1;
        }
    }
    assert!(good >= 18, "{good} / 20");
}

fn line_points(n: usize, start: [f64; 2], dir: [f64; 2]) -> Vec<[f64; 2]> {
    (0..n)
        .map(|k| {
            [
                start[0] + 0.1 * k as f64 * dir[0],
                start[1] + 0.1 * k as f64 * dir[1],
            ]
        })
        .collect()
}

fn features_on(field: &Field, pts: &[[f64; 2]]) -> Vec<[f64; 2]> {
    pts.iter().map(|p| field.eval(p[0], p[1])).collect()
}

#[test]
fn degenerate_inputs_never_panic() {
    let (field, levels) = &fields()[0];
    let mut m = Matcher::new(MatcherConfig::default()).unwrap();
    let prior = Prior::isotropic(2.0);
    let check = |r: Result<mm_gn::Match, MmError>| {
        if let Ok(mm) = r {
            assert!(mm.xi.iter().all(|v| !v.is_nan()) || !mm.verdict.is_accepted());
        }
    };

    // All points equal: rotation unobservable.
    let pts = vec![[20.0, 20.0]; 71];
    let f = features_on(field, &pts);
    let r = m.match_points(levels, &pts, &f, Some(&prior)).unwrap();
    assert!(!r.verdict.is_accepted(), "{:?}", r.verdict);

    // A straight line: may or may not be usable, but must not panic.
    let pts = line_points(71, [15.0, 20.0], [1.0, 0.0]);
    let f = features_on(field, &pts);
    check(m.match_points(levels, &pts, &f, Some(&prior)));

    // Partly off the map: more than 20 % of the points outside.
    let pts = line_points(71, [-4.0, 20.0], [1.0, 0.0]);
    let f = features_on(field, &pts);
    let r = m.match_points(levels, &pts, &f, Some(&prior)).unwrap();
    assert!(!r.verdict.is_accepted());

    // Entirely off the map.
    let pts = line_points(71, [100.0, 100.0], [1.0, 0.0]);
    let f = features_on(field, &pts);
    let r = m.match_points(levels, &pts, &f, Some(&prior)).unwrap();
    assert_eq!(
        r.verdict,
        Verdict::Rejected(RejectReason::TooFewCoveredPoints)
    );

    // NaN features: those points are left out; all NaN = too few points.
    let pts = line_points(71, [15.0, 20.0], [0.6, 0.8]);
    let mut f = features_on(field, &pts);
    for v in f.iter_mut().step_by(2) {
        v[0] = f64::NAN;
    }
    check(m.match_points(levels, &pts, &f, Some(&prior)));
    let f = vec![[f64::NAN, f64::NAN]; 71];
    let r = m.match_points(levels, &pts, &f, Some(&prior)).unwrap();
    assert_eq!(r.verdict, Verdict::Rejected(RejectReason::TooFewPoints));

    // NaN and infinite positions.
    let mut pts_bad = pts.clone();
    pts_bad[70] = [f64::NAN, 1.0];
    pts_bad[3] = [f64::INFINITY, 1.0];
    let f = features_on(field, &pts);
    check(m.match_points(levels, &pts_bad, &f, Some(&prior)));

    // An all-uncovered map (a single level and a pyramid of them).
    let empty = MagMap::new(0.0, 0.0, 0.1, 401, 401).unwrap();
    let r = m
        .match_points(std::slice::from_ref(&empty), &pts, &f, Some(&prior))
        .unwrap();
    assert!(!r.verdict.is_accepted());
    let empty_levels = common::pyramid(&empty, 4);
    let r = m.match_points(&empty_levels, &pts, &f, None).unwrap();
    assert!(!r.verdict.is_accepted());

    // A constant map: flat profile.
    let flat = MagMap::from_fn(0.0, 0.0, 0.1, 401, 401, |_, _| [25.0, -43.0]).unwrap();
    let fc = vec![[25.0, -43.0]; 71];
    let r = m
        .match_points(std::slice::from_ref(&flat), &pts, &fc, Some(&prior))
        .unwrap();
    assert!(!r.verdict.is_accepted());

    // A tiny 2 x 2 map.
    let tiny = MagMap::from_fn(19.0, 19.0, 0.1, 2, 2, |x, y| [x as f32, y as f32]).unwrap();
    check(m.match_points(std::slice::from_ref(&tiny), &pts, &f, Some(&prior)));

    // Empty and one-point sequences.
    let r = m.match_points(levels, &[], &[], Some(&prior)).unwrap();
    assert_eq!(r.verdict, Verdict::Rejected(RejectReason::TooFewPoints));
    let r = m.match_points(levels, &pts[..1], &f[..1], None).unwrap();
    assert_eq!(r.verdict, Verdict::Rejected(RejectReason::TooFewPoints));

    // Huge prior: the search is capped, no blow-up.
    let wide = Prior::isotropic(1.0e6);
    check(m.match_points(levels, &pts, &f, Some(&wide)));
}

#[test]
fn invalid_calls_are_errors() {
    let (field, levels) = &fields()[0];
    let mut m = Matcher::new(MatcherConfig::default()).unwrap();
    let pts = line_points(71, [15.0, 20.0], [0.6, 0.8]);
    let f = features_on(field, &pts);
    assert_eq!(
        m.match_points(&[], &pts, &f, None),
        Err(MmError::NoMapLevels)
    );
    assert!(matches!(
        m.match_points(levels, &pts, &f[..3], None),
        Err(MmError::LengthMismatch { .. })
    ));
    for bad in [
        Prior::isotropic(f64::NAN),
        Prior {
            position_cov_m2: [[-1.0, 0.0], [0.0, 1.0]],
            heading_sigma_rad: None,
            trials_heading_sigma_rad: None,
        },
        Prior {
            position_cov_m2: [[1.0, 0.5], [0.2, 1.0]],
            heading_sigma_rad: None,
            trials_heading_sigma_rad: None,
        },
        Prior {
            position_cov_m2: [[1.0, 2.0], [2.0, 1.0]],
            heading_sigma_rad: None,
            trials_heading_sigma_rad: None,
        },
    ] {
        assert!(matches!(
            m.match_points(levels, &pts, &f, Some(&bad)),
            Err(MmError::InvalidPrior(_))
        ));
    }
    // A zero prior is valid (an INS that claims to know its position exactly): the match
    // may then only move within its own uncertainty.
    assert!(m
        .match_points(levels, &pts, &f, Some(&Prior::isotropic(0.0)))
        .is_ok());
    for cfg in [
        MatcherConfig {
            levels_used: 0,
            ..Default::default()
        },
        MatcherConfig {
            huber_delta_ut: Some(-1.0),
            ..Default::default()
        },
        MatcherConfig {
            min_covered_fraction: 1.5,
            ..Default::default()
        },
        MatcherConfig {
            search_step_m: 0.0,
            ..Default::default()
        },
    ] {
        assert!(matches!(Matcher::new(cfg), Err(MmError::InvalidConfig(_))));
    }
}

#[test]
fn jump_gate_rejects_shifts_the_prior_does_not_allow() {
    let (field, levels) = &fields()[0];
    let mut rng = common::rng(51);
    let mut m = Matcher::new(MatcherConfig {
        search_starts: 1,
        ..MatcherConfig::default()
    })
    .unwrap();
    let mut gated = 0;
    for _ in 0..10 {
        // A genuine 1.5 m displacement, but the INS claims 0.2 m accuracy.
        let mut case = make_case(&mut rng, field, 0.0, 0.0, 0.3, [0.0; 2], Source::Field);
        case.sequence.shift([1.5, 0.0]);
        let r = m
            .match_sequence(levels, &case.sequence, Some(&Prior::isotropic(0.2)))
            .unwrap();
        if r.verdict == Verdict::Rejected(RejectReason::JumpTooLarge) {
            gated += 1;
        }
        // Without the gate the same match is accepted at the right place.
        let free = m.match_sequence(levels, &case.sequence, None).unwrap();
        if free.verdict.is_accepted() {
            assert!((free.xi[0] + 1.5).abs() < 0.1, "{:?}", free.xi);
        }
    }
    assert!(gated >= 9, "{gated}");
}

#[test]
fn huber_option_survives_outliers() {
    let (field, levels) = &fields()[1];
    let mut rng = common::rng(61);
    let huber = MatcherConfig {
        huber_delta_ut: Some(1.0),
        max_rms_residual_ut: 3.0,
        min_explained_fraction: 0.0,
        ..MatcherConfig::default()
    };
    let mut m = Matcher::new(huber).unwrap();
    let mut ok = 0;
    for _ in 0..20 {
        let case = make_case(&mut rng, field, 1.0, 5.0, 0.3, [0.0; 2], Source::Field);
        // 10 % of the points hit by a 15 µT spike (a passing trolley, a lift motor).
        let pts: Vec<[f64; 2]> = case.sequence.iter().map(|p| p.position_m).collect();
        let mut f: Vec<[f64; 2]> = case.sequence.iter().map(|p| p.feature_ut).collect();
        for v in f.iter_mut().step_by(10) {
            v[0] += 15.0;
        }
        let r = m
            .match_points(levels, &pts, &f, Some(&Prior::isotropic(2.0)))
            .unwrap();
        let truth = case.truth(*pts.last().unwrap());
        if (r.position_m[0] - truth[0]).hypot(r.position_m[1] - truth[1]) < 0.1 {
            ok += 1;
        }
    }
    assert!(ok >= 18, "{ok} / 20");
}

proptest! {
    // A fixed seed (override with `PROPTEST_RNG_SEED`): Gauss-Newton is a local method
    // and about one noise-free case in several thousand ends in a neighbouring minimum
    // that fits well enough to be accepted (e.g. seed 313461, field 1: a 0.55 m,
    // 1.6° displacement accepted 0.81 m off with 98.6 % of the profile explained; 0 of
    // 3994 cases of another seed run). Drawing fresh cases on every CI run made that a
    // 1-2 % flake; `cargo xtask proptest` explores further with its own seed.
    #![proptest_config(ProptestConfig {
        cases: std::env::var("PROPTEST_CASES").ok().and_then(|s| s.parse().ok()).unwrap_or(64),
        rng_seed: std::env::var("PROPTEST_RNG_SEED")
            .ok()
            .and_then(|s| s.parse().ok())
            .map_or(proptest::test_runner::RngSeed::Fixed(20_261_213), proptest::test_runner::RngSeed::Fixed),
        failure_persistence: None,
        ..ProptestConfig::default()
    })]

    /// Noise-free features, small displacement: the transform is recovered closely.
    #[test]
    fn recovers_small_transforms_exactly(seed in 0u64..1_000_000, which in 0usize..4) {
        let (field, levels) = &fields()[which % fields().len()];
        let mut rng = common::rng(seed);
        let case = make_case(&mut rng, field, 0.5, 3.0, 0.0, [0.0; 2], Source::Field);
        let mut m = Matcher::new(MatcherConfig::default()).unwrap();
        let r = m.match_sequence(levels, &case.sequence, None).unwrap();
        let truth = case.truth(case.sequence.newest().unwrap().position_m);
        let err = (r.position_m[0] - truth[0]).hypot(r.position_m[1] - truth[1]);
        // Either a flat-profile rejection or a close fit.
        if r.verdict != Verdict::Rejected(RejectReason::FlatProfile) {
            prop_assert!(err < 0.05, "err {} {:?}", err, r);
            prop_assert!((r.xi[2] - case.phi_rad).abs() < 0.5f64.to_radians());
        }
    }
}

#[test]
fn heading_gate_rejects_turns_the_prior_does_not_allow() {
    let (field, levels) = &fields()[2];
    let mut rng = common::rng(71);
    let mut m = Matcher::new(MatcherConfig::default()).unwrap();
    let tight = Prior {
        position_cov_m2: [[1.0, 0.0], [0.0, 1.0]],
        heading_sigma_rad: Some(1f64.to_radians()),
        trials_heading_sigma_rad: None,
    };
    let loose = Prior {
        heading_sigma_rad: Some(10f64.to_radians()),
        ..tight
    };
    let (mut gated, mut passed) = (0, 0);
    for _ in 0..10 {
        // An 8° turn between the INS placement and the truth.
        let case = make_case(&mut rng, field, 0.0, 0.0, 0.3, [0.0; 2], Source::Field);
        let c = case.sequence.newest().unwrap().position_m;
        let pts: Vec<[f64; 2]> = case
            .sequence
            .iter()
            .map(|p| common::rotate_about(p.position_m, c, -8f64.to_radians()))
            .collect();
        let f: Vec<[f64; 2]> = case.sequence.iter().map(|p| p.feature_ut).collect();
        let r = m.match_points(levels, &pts, &f, Some(&tight)).unwrap();
        if r.verdict == Verdict::Rejected(RejectReason::JumpTooLarge) {
            gated += 1;
        }
        let r = m.match_points(levels, &pts, &f, Some(&loose)).unwrap();
        if r.verdict.is_accepted() && (r.xi[2] - 8f64.to_radians()).abs() < 1f64.to_radians() {
            passed += 1;
        }
    }
    assert!(gated >= 9 && passed >= 9, "gated {gated}, passed {passed}");
}

#[test]
fn config_round_trips_through_json_with_defaults_for_missing_fields() {
    let cfg = MatcherConfig::default();
    let json = serde_json::to_string(&cfg).unwrap();
    let back: MatcherConfig = serde_json::from_str(&json).unwrap();
    assert_eq!(back, cfg);
    let partial: MatcherConfig = serde_json::from_str(r#"{"estimate_offset": true}"#).unwrap();
    assert!(partial.estimate_offset);
    assert_eq!(partial.levels_used, cfg.levels_used);
    let seq: mm_gn::SequenceConfig = serde_json::from_str(r#"{"window_length_m": 5.0}"#).unwrap();
    assert_eq!(seq.spacing_m, 0.1);
}

#[test]
fn tracking_with_a_narrow_prior_uses_level_0_and_recovers() {
    // The common case in the loop: the INS is already corrected, prior 0.3 m.
    let n = common::cases(200);
    let t = tally(
        MatcherConfig::default(),
        n,
        0.6,
        5.0,
        [0.0; 2],
        0.3,
        0.1,
        81,
        |_| Source::Field,
    );
    // Measured 99.3 % on 2000 cases (docs/results.md).
    assert!(frac(t.position_ok, t.n) >= 0.98, "{t:?}");
}

#[test]
fn streaming_walk_matches_at_every_trigger() {
    let (field, levels) = &fields()[3];
    let mut rng = common::rng(91);
    let mut seq = mm_gn::Sequence::new(mm_gn::SequenceConfig::default()).unwrap();
    let mut m = Matcher::new(MatcherConfig::default()).unwrap();
    let track = common::walk(&mut rng, 20.0, 0.025, 12.0, 28.0);
    let ins_error = [0.5, -0.3];
    let noise = rand_distr::Normal::new(0.0, 0.4).unwrap();
    let (mut triggers, mut good) = (0, 0);
    for (k, p) in track.iter().enumerate() {
        let f = field.eval(p[0], p[1]);
        let feat = [
            f[0] + rand_distr::Distribution::sample(&noise, &mut rng),
            f[1] + rand_distr::Distribution::sample(&noise, &mut rng),
        ];
        let ins = [p[0] - ins_error[0], p[1] - ins_error[1]];
        if seq.push(k as f64 * 0.02, ins, feat).unwrap() {
            triggers += 1;
            let r = m
                .match_sequence(levels, &seq, Some(&Prior::isotropic(1.0)))
                .unwrap();
            let newest = seq.newest().unwrap();
            let truth = [
                newest.position_m[0] + ins_error[0],
                newest.position_m[1] + ins_error[1],
            ];
            assert_eq!(r.t_s, Some(newest.t_s));
            if r.verdict.is_accepted()
                && (r.position_m[0] - truth[0]).hypot(r.position_m[1] - truth[1]) < 0.1
            {
                good += 1;
            }
        }
    }
    // Full at 7 m, then every metre up to 20 m.
    assert!((13..=14).contains(&triggers), "{triggers} triggers");
    assert!(good + 1 >= triggers, "{good} good of {triggers}");
}

#[test]
fn contrast_option_reports_the_ratio_and_rejects_on_it() {
    let (field, levels) = &fields()[1];
    let prior = Prior::isotropic(2.0);
    let mut off = Matcher::new(MatcherConfig::default()).unwrap();
    let mut report = Matcher::new(MatcherConfig {
        max_cost_contrast: Some(1e9),
        ..MatcherConfig::default()
    })
    .unwrap();
    let mut strict = Matcher::new(MatcherConfig {
        max_cost_contrast: Some(1e-9),
        ..MatcherConfig::default()
    })
    .unwrap();
    let mut rng = common::rng(61);
    let mut accepted = 0;
    for _ in 0..20 {
        let case = make_case(&mut rng, field, 2.0, 10.0, 0.4, [0.0; 2], Source::Field);
        let a = off
            .match_sequence(levels, &case.sequence, Some(&prior))
            .unwrap();
        let b = report
            .match_sequence(levels, &case.sequence, Some(&prior))
            .unwrap();
        let c = strict
            .match_sequence(levels, &case.sequence, Some(&prior))
            .unwrap();
        // Off by default: not evaluated, nothing else changes.
        assert_eq!(a.cost_contrast, None);
        assert_eq!(a.verdict, b.verdict);
        assert_eq!(a.xi, b.xi);
        if b.verdict.is_accepted() {
            accepted += 1;
            // A true match on an exact map fits far better than 3 m away.
            let ratio = b.cost_contrast.expect("ring covered");
            assert!(ratio > 0.0 && ratio < 0.02, "contrast {ratio}");
            assert_eq!(c.verdict, Verdict::Rejected(RejectReason::LowContrast));
        }
    }
    assert!(accepted >= 18, "accepted {accepted}");
}

//! The significance test's trials factor ([`MatcherConfig::max_sigma_residual_ut_m`]):
//! with [`MatcherConfig::significance_heading`] the prior's width takes the heading
//! prior's spread of the window (`σ_ψ L`), with
//! [`MatcherConfig::significance_prior_exponent`] the limit is divided by a power of it.
//! Each case first measures the product `σ_pos · rms` of an accepted match, then sets the
//! limit between what the default and the option ask for.

mod common;

use common::Field;
use mag_map::MagMap;
use mm_gn::{Match, Matcher, MatcherConfig, Prior, RejectReason, Verdict};
use rand_distr::{Distribution, Normal};

/// A 7 m walk on a random field with 0.4 µT noise, the INS track 0.3 m off: the INS
/// points, the features and the levels.
fn case(seed: u64) -> (Vec<[f64; 2]>, Vec<[f64; 2]>, Vec<MagMap>) {
    let field = Field::random(5000 + seed);
    let levels = common::pyramid(&field.map(0.1), 5);
    let mut rng = common::rng(seed);
    let track = common::walk(&mut rng, 7.0, 0.1, 10.0, common::MAP_SIZE_M - 10.0);
    let noise = Normal::new(0.0, 0.4).unwrap();
    let (mut pts, mut feats) = (Vec::new(), Vec::new());
    for p in &track {
        let m = field.eval(p[0], p[1]);
        feats.push([m[0] + noise.sample(&mut rng), m[1] + noise.sample(&mut rng)]);
        pts.push([p[0] - 0.3, p[1] + 0.2]);
    }
    (pts, feats, levels)
}

fn matched(
    cfg: MatcherConfig,
    case: &(Vec<[f64; 2]>, Vec<[f64; 2]>, Vec<MagMap>),
    prior: &Prior,
) -> Match {
    let (pts, feats, levels) = case;
    Matcher::new(cfg)
        .unwrap()
        .match_points(levels, pts, feats, Some(prior))
        .unwrap()
}

/// The product `σ_pos · rms` of the match (the test's statistic without the trials
/// factor), from a run with the test off.
fn product(m: &Match) -> f64 {
    let c = m.position_covariance_m2;
    let (a, d, b) = (c[(0, 0)], c[(1, 1)], 0.5 * (c[(0, 1)] + c[(1, 0)]));
    let l_max = 0.5 * (a + d) + (0.25 * (a - d) * (a - d) + b * b).sqrt();
    l_max.sqrt() * m.rms_residual_ut
}

/// RMS distance of the points from the newest one.
fn rms_lever(pts: &[[f64; 2]]) -> f64 {
    let q = pts.last().unwrap();
    let ss: f64 = pts
        .iter()
        .map(|p| (p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2))
        .sum();
    (ss / pts.len() as f64).sqrt()
}

const LOW_SIGNIFICANCE: Verdict = Verdict::Rejected(RejectReason::LowSignificance);

#[test]
fn a_heading_prior_asks_for_more_significance_with_the_option() {
    for seed in 0..4 {
        let c = case(seed);
        let off = MatcherConfig {
            max_sigma_residual_ut_m: 1e9,
            ..MatcherConfig::default()
        };
        // A 1 m position prior: the trials factor is 1 without the heading.
        let mut prior = Prior::isotropic(1.0);
        let free = matched(off, &c, &prior);
        assert!(
            free.verdict.is_accepted(),
            "seed {seed}: {:?}",
            free.verdict
        );
        let p = product(&free);
        // A heading prior that spreads the window by 1.5 m RMS: s = √(1 + 1.5²) = 1.80.
        let lever = rms_lever(&c.0);
        prior.trials_heading_sigma_rad = Some(1.5 / lever);
        let limit = 1.4 * p;
        let default = MatcherConfig {
            max_sigma_residual_ut_m: limit,
            ..MatcherConfig::default()
        };
        let m = matched(default, &c, &prior);
        assert!(m.verdict.is_accepted(), "seed {seed}: {:?}", m.verdict);
        let with = MatcherConfig {
            significance_heading: true,
            ..default
        };
        assert_eq!(
            matched(with, &c, &prior).verdict,
            LOW_SIGNIFICANCE,
            "seed {seed}"
        );
        // The lever given explicitly: the window's own RMS lever is what it derives.
        let given = MatcherConfig {
            significance_heading_lever_m: Some(lever),
            ..with
        };
        assert_eq!(
            matched(given, &c, &prior).verdict,
            LOW_SIGNIFICANCE,
            "seed {seed}"
        );
        // A lever too short to matter (σ_ψ L = 0.15 m: s = 1.01 m) leaves it accepted.
        let short = MatcherConfig {
            significance_heading_lever_m: Some(0.1 * lever),
            ..with
        };
        assert!(
            matched(short, &c, &prior).verdict.is_accepted(),
            "seed {seed}"
        );
        // No heading sigma from the caller: as before.
        prior.trials_heading_sigma_rad = None;
        assert!(
            matched(with, &c, &prior).verdict.is_accepted(),
            "seed {seed}"
        );
    }
}

#[test]
fn the_gated_heading_sigma_stands_in_for_the_trials_heading() {
    let c = case(7);
    let off = MatcherConfig {
        max_sigma_residual_ut_m: 1e9,
        ..MatcherConfig::default()
    };
    let lever = rms_lever(&c.0);
    // A loose gate (the turn is near zero) whose sigma spreads the window by 2 m RMS.
    let prior = Prior {
        heading_sigma_rad: Some(2.0 / lever),
        ..Prior::isotropic(1.0)
    };
    let free = matched(off, &c, &prior);
    assert!(free.verdict.is_accepted(), "{:?}", free.verdict);
    let default = MatcherConfig {
        max_sigma_residual_ut_m: 1.5 * product(&free),
        ..MatcherConfig::default()
    };
    assert!(matched(default, &c, &prior).verdict.is_accepted());
    let with = MatcherConfig {
        significance_heading: true,
        ..default
    };
    assert_eq!(matched(with, &c, &prior).verdict, LOW_SIGNIFICANCE);
}

#[test]
fn the_prior_exponent_divides_the_limit_by_the_searched_area() {
    for seed in 0..4 {
        let c = case(seed);
        let off = MatcherConfig {
            max_sigma_residual_ut_m: 1e9,
            ..MatcherConfig::default()
        };
        let prior = Prior::isotropic(1.6);
        let free = matched(off, &c, &prior);
        assert!(
            free.verdict.is_accepted(),
            "seed {seed}: {:?}",
            free.verdict
        );
        // s = 1.6 m: the width (exponent 1, sessions 1-15) asks for p · 1.6 ≤ limit, the
        // area (exponent 2, the default) for p · 2.56 ≤ limit.
        let limit = 2.0 * product(&free);
        let default = MatcherConfig {
            max_sigma_residual_ut_m: limit,
            significance_prior_exponent: 1.0,
            ..MatcherConfig::default()
        };
        assert!(
            matched(default, &c, &prior).verdict.is_accepted(),
            "seed {seed}"
        );
        let area = MatcherConfig {
            significance_prior_exponent: 2.0,
            ..default
        };
        assert_eq!(
            matched(area, &c, &prior).verdict,
            LOW_SIGNIFICANCE,
            "seed {seed}"
        );
        // A prior within 1 m: no trials factor whatever the exponent.
        let near = Prior::isotropic(0.8);
        let m = matched(off, &c, &near);
        let tight = MatcherConfig {
            max_sigma_residual_ut_m: 1.2 * product(&m),
            significance_prior_exponent: 2.0,
            ..MatcherConfig::default()
        };
        assert!(
            matched(tight, &c, &near).verdict.is_accepted(),
            "seed {seed}"
        );
    }
}

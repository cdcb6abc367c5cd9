//! Channel weights ([`MatcherConfig::channel_weights`]): a map whose m_h channel
//! disagrees with the walk is matched closer when m_h weighs less; a zero weight makes
//! the matcher blind to that channel; the weights are relative (normalised to mean 1).

mod common;

use common::Field;
use mag_map::MagMap;
use mm_gn::{Match, Matcher, MatcherConfig, Prior};
use rand::Rng;
use rand_distr::{Distribution, Normal};

/// One case on `field`: a 7 m track, features from the field at the true points with
/// 0.4 µT noise, the INS track shifted by up to 1 m and turned by up to 3° about its
/// newest point. Returns the INS points, the features and the true newest point.
fn case(
    rng: &mut rand_chacha::ChaCha8Rng,
    field: &Field,
) -> (Vec<[f64; 2]>, Vec<[f64; 2]>, [f64; 2]) {
    let track = common::walk(rng, 7.0, 0.1, 10.0, common::MAP_SIZE_M - 10.0);
    let q = *track.last().unwrap();
    let shift = [rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0)];
    let phi = rng.random_range(-3.0f64..3.0).to_radians();
    let noise = Normal::new(0.0, 0.4).unwrap();
    let (mut pts, mut feats) = (Vec::new(), Vec::new());
    for p in &track {
        let m = field.eval(p[0], p[1]);
        feats.push([m[0] + noise.sample(rng), m[1] + noise.sample(rng)]);
        let r = common::rotate_about(*p, q, -phi);
        pts.push([r[0] - shift[0], r[1] - shift[1]]);
    }
    (pts, feats, q)
}

/// Levels of a map of `field` whose m_h carries `error_gain` × an independent random
/// field's variation (a survey whose m_h is not repeatable); m_v exact.
fn disturbed_levels(field: &Field, seed: u64, error_gain: f64) -> Vec<MagMap> {
    let err = Field::random(seed);
    let res = 0.1;
    let n = (common::MAP_SIZE_M / res).round() as usize + 1;
    let map = MagMap::from_fn(0.0, 0.0, res, n, n, |x, y| {
        let m = field.eval(x, y);
        let e = err.eval(x, y);
        [
            (m[0] + error_gain * (e[0] - common::BASE_UT[0])) as f32,
            m[1] as f32,
        ]
    })
    .unwrap();
    common::pyramid(&map, 5)
}

/// Per case: the match by `cfg` and the error of its newest point.
fn run(cfg: MatcherConfig, error_gain: f64, n: usize, seed: u64) -> Vec<(Match, f64)> {
    let fields: Vec<(Field, Vec<MagMap>)> = (0..2)
        .map(|s| {
            let f = Field::random(3000 + s);
            let levels = disturbed_levels(&f, 4000 + s, error_gain);
            (f, levels)
        })
        .collect();
    let mut matcher = Matcher::new(cfg).unwrap();
    let mut rng = common::rng(seed);
    (0..n)
        .map(|i| {
            let (field, levels) = &fields[i % fields.len()];
            let (pts, feats, q) = case(&mut rng, field);
            let m = matcher
                .match_points(levels, &pts, &feats, Some(&Prior::isotropic(1.0)))
                .unwrap();
            let err = (m.position_m[0] - q[0]).hypot(m.position_m[1] - q[1]);
            (m, err)
        })
        .collect()
}

fn weighted(w: [f64; 2]) -> MatcherConfig {
    MatcherConfig {
        channel_weights: w,
        ..MatcherConfig::default()
    }
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

#[test]
fn a_disturbed_m_h_channel_is_matched_closer_with_a_small_weight_on_it() {
    let n = common::cases(60);
    let even = run(MatcherConfig::default(), 1.0, n, 11);
    let light = run(weighted([0.1, 1.0]), 1.0, n, 11);
    let err = |r: &[(Match, f64)]| median(r.iter().map(|x| x.1).collect());
    let near = |r: &[(Match, f64)]| {
        r.iter()
            .filter(|x| x.0.verdict.is_accepted() && x.1 < 0.3)
            .count()
    };
    let expl = |r: &[(Match, f64)]| median(r.iter().map(|x| x.0.explained_fraction).collect());
    let (e1, e2) = (err(&even), err(&light));
    eprintln!(
        "median error {e2:.3} / {e1:.3} m, near {} / {}, explained {:.3} / {:.3}",
        near(&light),
        near(&even),
        expl(&light),
        expl(&even)
    );
    assert!(
        e2 < 0.7 * e1,
        "median error {e2:.3} m weighted vs {e1:.3} m even"
    );
    assert!(
        near(&light) > near(&even),
        "accepted near: {} vs {}",
        near(&light),
        near(&even)
    );
    // The weighted fit statistics see the good channel mostly.
    assert!(
        expl(&light) > expl(&even),
        "explained {} vs {}",
        expl(&light),
        expl(&even)
    );
}

#[test]
fn weights_are_relative_and_default_to_the_unweighted_matcher() {
    let n = common::cases(12);
    let a = run(MatcherConfig::default(), 0.5, n, 5);
    let b = run(weighted([2.5, 2.5]), 0.5, n, 5);
    for ((ma, ea), (mb, eb)) in a.iter().zip(&b) {
        assert_eq!(ma, mb);
        assert_eq!(ea.to_bits(), eb.to_bits());
    }
    // ... and unequal weights do change the result.
    let c = run(weighted([0.5, 1.0]), 0.5, n, 5);
    assert!(a.iter().zip(&c).any(|(x, y)| x.0.cost != y.0.cost));
}

#[test]
fn a_zero_weight_makes_the_match_blind_to_that_channel() {
    let field = Field::random(3100);
    let levels = common::pyramid(&field.map(0.1), 5);
    let mut rng = common::rng(21);
    let mut matcher = Matcher::new(weighted([0.0, 1.0])).unwrap();
    let mut rows = 0;
    for _ in 0..common::cases(10) {
        let (pts, feats, _) = case(&mut rng, &field);
        // The m_h of the walk replaced by something unrelated.
        let garbage: Vec<[f64; 2]> = feats
            .iter()
            .enumerate()
            .map(|(k, f)| [40.0 + 9.0 * (0.37 * k as f64).sin(), f[1]])
            .collect();
        let prior = Prior::isotropic(1.0);
        let m1 = matcher
            .match_points(&levels, &pts, &feats, Some(&prior))
            .unwrap();
        let m2 = matcher
            .match_points(&levels, &pts, &garbage, Some(&prior))
            .unwrap();
        assert_eq!(m1, m2);
        rows += m1.verdict.is_accepted() as usize;
    }
    // m_v alone still matches.
    assert!(rows > 0);
}

#[test]
fn invalid_weights_are_refused() {
    for w in [
        [0.0, 0.0],
        [-1.0, 1.0],
        [f64::NAN, 1.0],
        [f64::INFINITY, 1.0],
    ] {
        assert!(Matcher::new(weighted(w)).is_err(), "{w:?}");
    }
    assert!(Matcher::new(weighted([0.0, 3.0])).is_ok());
}

/// Mean squared Mahalanobis error of the matched newest point under the match's own
/// position covariance, over cases on a map whose m_h carries strong gradients and is
/// measured with 1 µT noise while m_v is weak and measured with 0.1 µT: the pooled `σ²`
/// of both channels understates the noise of the channel that locates the sequence.
fn calibration(sandwich: bool) -> f64 {
    let field = Field::random(3200);
    let res = 0.1;
    let n = (common::MAP_SIZE_M / res).round() as usize + 1;
    let value = |x: f64, y: f64| {
        let m = field.eval(x, y);
        [
            common::BASE_UT[0] + 2.0 * (m[0] - common::BASE_UT[0]),
            common::BASE_UT[1] + 0.3 * (m[1] - common::BASE_UT[1]),
        ]
    };
    let map = MagMap::from_fn(0.0, 0.0, res, n, n, |x, y| {
        let v = value(x, y);
        [v[0] as f32, v[1] as f32]
    })
    .unwrap();
    let levels = common::pyramid(&map, 5);
    let mut matcher = Matcher::new(MatcherConfig {
        channel_sandwich_covariance: sandwich,
        max_rms_residual_ut: 10.0,
        ..MatcherConfig::default()
    })
    .unwrap();
    let mut rng = common::rng(31);
    let noise = [
        Normal::new(0.0, 1.0).unwrap(),
        Normal::new(0.0, 0.1).unwrap(),
    ];
    let (mut sum, mut used) = (0.0, 0usize);
    for _ in 0..common::cases(60) {
        let track = common::walk(&mut rng, 7.0, 0.1, 10.0, common::MAP_SIZE_M - 10.0);
        let q = *track.last().unwrap();
        let shift = [rng.random_range(-0.5..0.5), rng.random_range(-0.5..0.5)];
        let (mut pts, mut feats) = (Vec::new(), Vec::new());
        for p in &track {
            let v = value(p[0], p[1]);
            feats.push([
                v[0] + noise[0].sample(&mut rng),
                v[1] + noise[1].sample(&mut rng),
            ]);
            pts.push([p[0] - shift[0], p[1] - shift[1]]);
        }
        let m = matcher
            .match_points(&levels, &pts, &feats, Some(&Prior::isotropic(1.0)))
            .unwrap();
        let e = nalgebra::Vector2::new(m.position_m[0] - q[0], m.position_m[1] - q[1]);
        let Some(inv) = m.position_covariance_m2.try_inverse() else {
            continue;
        };
        if e.norm() < 0.5 {
            sum += (e.transpose() * inv * e)[(0, 0)];
            used += 1;
        }
    }
    assert!(used > common::cases(60) / 2, "{used} usable cases");
    sum / used as f64
}

#[test]
fn the_sandwich_covariance_follows_each_channels_own_noise() {
    let (pooled, sandwich) = (calibration(false), calibration(true));
    eprintln!("mean squared Mahalanobis error: pooled {pooled:.2}, sandwich {sandwich:.2}");
    // Two position dimensions: a calibrated covariance gives about 2.
    assert!(
        (1.2..3.2).contains(&sandwich),
        "sandwich {sandwich:.2} (pooled {pooled:.2})"
    );
    assert!(
        pooled > 1.4 * sandwich,
        "pooled {pooled:.2}, sandwich {sandwich:.2}"
    );
}

//! The streaming sequence builder: resampling by distance, window, trigger, bad input,
//! and both feature filters.

use mm_gn::{FeatureFilter, MmError, Sequence, SequenceConfig};
use proptest::prelude::*;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

const FILTERS: [FeatureFilter; 2] = [FeatureFilter::Interpolate, FeatureFilter::BinMean];

fn seq_with(feature_filter: FeatureFilter) -> Sequence {
    Sequence::new(SequenceConfig {
        feature_filter,
        ..Default::default()
    })
    .unwrap()
}

/// Points `0.1 k` complete after `distance_m` of travel: a mark is reached when the track
/// passes it (`Interpolate`) or passes the end of its 0.1 m bin, half a spacing later
/// (`BinMean`; the first point, at distance 0, is complete at once).
fn complete_points(filter: FeatureFilter, distance_m: f64) -> usize {
    let lag = match filter {
        FeatureFilter::Interpolate => 0.0,
        FeatureFilter::BinMean => 0.05,
    };
    ((distance_m - lag) / 0.1 + 1e-9).floor().max(0.0) as usize + 1
}

/// A straight walk along x at `speed_m_s`, 50 Hz, with feature `[x, 2 x]`.
fn straight(seq: &mut Sequence, length_m: f64, speed_m_s: f64) -> usize {
    let dt = 0.02;
    let n = (length_m / (speed_m_s * dt) - 1e-9).ceil() as usize;
    let mut triggers = 0;
    for k in 0..=n {
        let t = k as f64 * dt;
        let x = speed_m_s * t;
        if seq.push(t, [x, 1.0], [x, 2.0 * x]).unwrap() {
            triggers += 1;
        }
    }
    triggers
}

#[test]
fn default_is_the_bin_mean() {
    assert_eq!(
        SequenceConfig::default().feature_filter,
        FeatureFilter::BinMean
    );
    // Missing from JSON: the default; the names are snake_case.
    let c: SequenceConfig = serde_json::from_str(r#"{"feature_filter":"interpolate"}"#).unwrap();
    assert_eq!(c.feature_filter, FeatureFilter::Interpolate);
    let c: SequenceConfig = serde_json::from_str("{}").unwrap();
    assert_eq!(c, SequenceConfig::default());
}

#[test]
fn resamples_every_tenth_of_a_metre_with_features_interpolated_by_distance() {
    for filter in FILTERS {
        let mut s = seq_with(filter);
        straight(&mut s, 3.0, 1.3);
        // The walk ends at 116 x 0.026 = 3.016 m.
        assert_eq!(s.len(), complete_points(filter, 3.016), "{filter:?}");
        for (k, p) in s.iter().enumerate() {
            let x = 0.1 * k as f64;
            assert!(
                (p.position_m[0] - x).abs() < 1e-9,
                "point {k} at {:?}",
                p.position_m
            );
            // A linear feature: its mean over a bin centred on the mark is its value
            // at the mark, so both filters give the same.
            assert!((p.feature_ut[0] - x).abs() < 1e-9, "{filter:?} {k} {p:?}");
            assert!((p.feature_ut[1] - 2.0 * x).abs() < 1e-9);
            // Time reached: x / speed.
            assert!((p.t_s - x / 1.3).abs() < 1e-9);
        }
    }
}

#[test]
fn window_holds_seven_metres_and_triggers_every_metre() {
    for (filter, expected_triggers) in [
        // Full at 7 m, then at 8, 9, 10, 11, 12 m.
        (FeatureFilter::Interpolate, 6),
        // The point at 12 m would need 12.05 m of travel.
        (FeatureFilter::BinMean, 5),
    ] {
        let mut s = seq_with(filter);
        assert_eq!(s.capacity(), 71);
        let triggers = straight(&mut s, 12.0, 1.2);
        assert!(s.is_full());
        let span = s.newest().unwrap().position_m[0] - s.oldest().unwrap().position_m[0];
        assert!((span - 7.0).abs() < 1e-9, "span {span}");
        assert_eq!(triggers, expected_triggers, "{filter:?}");
        assert!((s.time_span_s() - 7.0 / 1.2).abs() < 1e-9);
    }
}

#[test]
fn a_history_keeps_a_longer_track_behind_the_same_window_and_trigger() {
    for filter in FILTERS {
        let config = SequenceConfig {
            feature_filter: filter,
            ..Default::default()
        };
        let mut plain = Sequence::new(config).unwrap();
        let mut long = Sequence::with_history(config, 10.5).unwrap();
        assert_eq!(long.capacity(), 71);
        assert_eq!(long.history_capacity(), 106);
        // The same walk, every sample a trigger or not alike.
        let dt = 0.02;
        for k in 0..=350 {
            let t = k as f64 * dt;
            let x = 1.2 * t;
            let (a, b) = (
                plain.push(t, [x, 1.0], [x, 2.0 * x]).unwrap(),
                long.push(t, [x, 1.0], [x, 2.0 * x]).unwrap(),
            );
            assert_eq!(a, b, "{filter:?} trigger at {t} s");
            // The window is the plain sequence's, point for point.
            assert_eq!(long.len(), plain.len());
            assert_eq!(long.is_full(), plain.is_full());
            assert!(long.iter().eq(plain.iter()), "{filter:?} at {t} s");
            assert_eq!(long.newest(), plain.newest());
            assert_eq!(long.oldest(), plain.oldest());
            assert_eq!(long.get(3), plain.get(3));
            // The history ends with the window.
            let n = long.history_len();
            assert!(long.history_iter().skip(n - long.len()).eq(long.iter()));
        }
        // 8.4 m walked: the window holds 7 m, the history all of it (not yet 10.5 m).
        assert!(long.is_full() && !long.history_is_full());
        let first = long.history_iter().next().unwrap().position_m[0];
        assert!(first.abs() < 1e-9, "{first}");
        // Moved and cleared as one.
        long.shift([1.0, 0.0]);
        let first = long.history_iter().next().unwrap().position_m[0];
        assert!((first - 1.0).abs() < 1e-9, "{first}");
        long.clear();
        assert_eq!((long.len(), long.history_len()), (0, 0));
    }
    // After 12 m the history holds its 10.5 m.
    let mut long = Sequence::with_history(SequenceConfig::default(), 10.5).unwrap();
    straight(&mut long, 12.0, 1.2);
    assert!(long.history_is_full());
    let span =
        long.newest().unwrap().position_m[0] - long.history_iter().next().unwrap().position_m[0];
    assert!((span - 10.5).abs() < 1e-9, "span {span}");
    // A history shorter than the window is the window; a non-finite one an error.
    let short = Sequence::with_history(SequenceConfig::default(), 3.0).unwrap();
    assert_eq!(short.history_capacity(), short.capacity());
    assert!(Sequence::with_history(SequenceConfig::default(), f64::NAN).is_err());
}

#[test]
fn standing_still_adds_no_points_and_refreshes_the_bracket() {
    for filter in FILTERS {
        let mut s = seq_with(filter);
        s.push(0.0, [0.0, 0.0], [1.0, 1.0]).unwrap();
        s.push(0.5, [0.05, 0.0], [1.0, 1.0]).unwrap();
        for k in 0..500 {
            // 10 s standing still, feature changing (phone turning in the hand).
            s.push(0.5 + 0.02 * k as f64, [0.05, 0.0], [3.0, 3.0])
                .unwrap();
        }
        assert_eq!(s.len(), 1);
        let t_still_end = 0.5 + 0.02 * 499.0;
        s.push(t_still_end + 0.1, [0.15, 0.0], [5.0, 5.0]).unwrap();
        assert_eq!(s.len(), 2);
        let p = s.newest().unwrap();
        // Bracket: the last stationary sample (0.05 m, 3 µT) and the moving one (0.15 m,
        // 5 µT). The bin of the point at 0.1 m is exactly [0.05, 0.15]: its mean is the
        // interpolated value too, and the stationary samples carry no weight.
        assert!(
            (p.feature_ut[0] - 4.0).abs() < 1e-9,
            "{filter:?} {:?}",
            p.feature_ut
        );
        assert!((p.t_s - (t_still_end + 0.05)).abs() < 1e-9);
    }
}

#[test]
fn bin_mean_integrates_the_feature_over_the_bin() {
    // Samples at 0, 0.05, 0.1, 0.15 m with features 0, 0, 4, 0: the piecewise-linear
    // feature over [0.05, 0.15] is a triangle of height 4, mean 2. Interpolation at
    // 0.1 m gives 4.
    for (filter, expected) in [
        (FeatureFilter::Interpolate, 4.0),
        (FeatureFilter::BinMean, 2.0),
    ] {
        let mut s = seq_with(filter);
        for (k, (x, f)) in [(0.0, 0.0), (0.05, 0.0), (0.1, 4.0)]
            .into_iter()
            .enumerate()
        {
            s.push(k as f64, [x, 0.0], [f, -f]).unwrap();
        }
        // BinMean: the bin of 0.1 m ends at 0.15 m, not reached yet.
        let before = s.len();
        s.push(3.0, [0.15, 0.0], [0.0, 0.0]).unwrap();
        assert_eq!(s.len(), 2, "{filter:?}");
        assert_eq!(
            before,
            if filter == FeatureFilter::BinMean {
                1
            } else {
                2
            }
        );
        let p = s.get(1).unwrap();
        assert!(
            (p.feature_ut[0] - expected).abs() < 1e-9,
            "{filter:?} {p:?}"
        );
        assert!((p.feature_ut[1] + expected).abs() < 1e-9);
        assert!((p.position_m[0] - 0.1).abs() < 1e-12);
        assert!((p.t_s - 2.0).abs() < 1e-12);
    }
}

#[test]
fn bin_mean_averages_the_noise_of_every_sample() {
    // 50 m straight, a sample every 2.5 cm, constant field plus unit white noise. The
    // paper's interpolation lands on one sample per mark (variance 1); the bin mean
    // weights the 5 samples of a bin 1/8, 1/4, 1/4, 1/4, 1/8 (variance 7/32 = 0.22).
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let noise = Normal::new(0.0, 1.0).unwrap();
    let samples: Vec<[f64; 2]> = (0..=2000)
        .map(|_| [noise.sample(&mut rng), noise.sample(&mut rng)])
        .collect();
    let mut var = [0.0; 2];
    for (i, filter) in FILTERS.into_iter().enumerate() {
        let mut s = Sequence::new(SequenceConfig {
            window_length_m: 50.0,
            feature_filter: filter,
            ..Default::default()
        })
        .unwrap();
        for (k, n) in samples.iter().enumerate() {
            let x = 0.025 * k as f64;
            s.push(x, [x, 0.0], [10.0 + n[0], -20.0 + n[1]]).unwrap();
        }
        assert!(s.len() > 490);
        let m = s.len() as f64;
        var[i] = s
            .iter()
            .map(|p| (p.feature_ut[0] - 10.0).powi(2) + (p.feature_ut[1] + 20.0).powi(2))
            .sum::<f64>()
            / (2.0 * m);
    }
    assert!(var[0] > 0.8 && var[0] < 1.2, "interpolate: {var:?}");
    assert!(var[1] > 0.15 && var[1] < 0.3, "bin mean: {var:?}");
}
#[test]
fn bad_samples_are_refused_and_leave_the_sequence_unchanged() {
    for filter in FILTERS {
        let mut s = seq_with(filter);
        s.push(1.0, [0.0, 0.0], [1.0, 1.0]).unwrap();
        assert_eq!(
            s.push(2.0, [f64::NAN, 0.0], [1.0, 1.0]),
            Err(MmError::NonFiniteInput("position"))
        );
        assert_eq!(
            s.push(2.0, [0.5, 0.0], [f64::INFINITY, 1.0]),
            Err(MmError::NonFiniteInput("feature"))
        );
        assert!(matches!(
            s.push(0.5, [0.5, 0.0], [1.0, 1.0]),
            Err(MmError::TimeWentBackwards { .. })
        ));
        assert_eq!(s.len(), 1);
        s.push(2.0, [0.5, 0.0], [1.0, 1.0]).unwrap();
        assert_eq!(s.len(), complete_points(filter, 0.5), "{filter:?}");
    }
}

#[test]
fn a_jump_beyond_max_step_restarts_the_window() {
    for filter in FILTERS {
        let mut s = seq_with(filter);
        straight(&mut s, 2.0, 1.0);
        assert_eq!(s.len(), complete_points(filter, 2.0), "{filter:?}");
        s.push(10.0, [50.0, 1.0], [0.0, 0.0]).unwrap();
        assert_eq!(s.len(), 1);
        assert_eq!(s.newest().unwrap().position_m, [50.0, 1.0]);
        // And the restarted window resamples from there.
        s.push(10.1, [50.2, 1.0], [0.0, 0.0]).unwrap();
        assert_eq!(s.len(), complete_points(filter, 0.2), "{filter:?}");
    }
}

#[test]
fn shift_moves_the_stored_track() {
    for filter in FILTERS {
        let mut s = seq_with(filter);
        straight(&mut s, 1.0, 1.0);
        s.shift([2.0, -1.0]);
        assert!((s.oldest().unwrap().position_m[0] - 2.0).abs() < 1e-12);
        assert!((s.oldest().unwrap().position_m[1] - 0.0).abs() < 1e-12);
        // The next sample continues from the shifted last raw sample: no discontinuity.
        // (BinMean: the point at 1.0 m, recorded before the shift and completed after
        // it, is moved too.)
        s.push(1.05, [3.1, 0.0], [1.0, 1.0]).unwrap();
        assert_eq!(s.len(), complete_points(filter, 1.1), "{filter:?}");
        for (k, p) in s.iter().enumerate() {
            let x = 2.0 + 0.1 * k as f64;
            assert!((p.position_m[0] - x).abs() < 1e-9, "{filter:?} {k} {p:?}");
            assert!((p.position_m[1] - 0.0).abs() < 1e-12);
        }
    }
}

#[test]
fn covariance_is_interpolated_when_given() {
    for filter in FILTERS {
        let mut s = seq_with(filter);
        s.push_with_covariance(0.0, [0.0, 0.0], [0.0; 2], [[1.0, 0.0], [0.0, 1.0]])
            .unwrap();
        s.push_with_covariance(1.0, [0.2, 0.0], [0.0; 2], [[3.0, 0.0], [0.0, 3.0]])
            .unwrap();
        // At the mark, whatever the feature filter.
        let mid = s.get(1).unwrap().position_cov_m2.unwrap();
        assert!((mid[0][0] - 2.0).abs() < 1e-9);
    }
}

#[test]
fn invalid_configs_are_errors() {
    for cfg in [
        SequenceConfig {
            spacing_m: 0.0,
            ..Default::default()
        },
        SequenceConfig {
            window_length_m: f64::NAN,
            ..Default::default()
        },
        SequenceConfig {
            trigger_every_m: -1.0,
            ..Default::default()
        },
    ] {
        assert!(matches!(Sequence::new(cfg), Err(MmError::InvalidConfig(_))));
    }
}

proptest! {
    #![proptest_config(ProptestConfig {
        cases: std::env::var("PROPTEST_CASES").ok().and_then(|s| s.parse().ok()).unwrap_or(64),
        failure_persistence: None,
        ..ProptestConfig::default()
    })]

    /// Whatever the speed profile (including standing still) and sample rate along a
    /// polyline, and for either feature filter: consecutive points are 0.1 m apart along
    /// the path, there are as many as the distance allows, times never decrease, and a
    /// feature linear in travelled distance comes out as its value at the mark.
    #[test]
    fn spacing_is_by_distance(
        speeds in proptest::collection::vec(0.0f64..2.5, 50..400),
        heading_turns in proptest::collection::vec(-0.3f64..0.3, 50..400),
        dt in 0.005f64..0.05,
        bin_mean in any::<bool>(),
    ) {
        let filter = if bin_mean { FeatureFilter::BinMean } else { FeatureFilter::Interpolate };
        let mut s = seq_with(filter);
        let (mut x, mut y, mut h, mut t, mut dist) = (5.0, 5.0, 0.3f64, 0.0, 0.0);
        s.push(t, [x, y], [dist, x]).unwrap();
        for (v, dh) in speeds.iter().zip(heading_turns.iter().cycle()) {
            h += dh;
            t += dt;
            let d = v * dt;
            // Path is straight between samples, so distance along it is exact.
            x += d * h.cos();
            y += d * h.sin();
            dist += d;
            s.push(t, [x, y], [dist, x]).unwrap();
        }
        let expected = complete_points(filter, dist).min(s.capacity());
        prop_assert_eq!(s.len(), expected);
        let pts: Vec<_> = s.iter().copied().collect();
        for w in pts.windows(2) {
            let d = (w[1].position_m[0] - w[0].position_m[0]).hypot(w[1].position_m[1] - w[0].position_m[1]);
            // Chord of at most 0.1 m of path.
            prop_assert!(d <= 0.1 + 1e-9);
            prop_assert!(w[1].t_s >= w[0].t_s);
            // Channel 0 is the travelled distance: exactly 0.1 m more at each point.
            prop_assert!((w[1].feature_ut[0] - w[0].feature_ut[0] - 0.1).abs() < 1e-9);
            if filter == FeatureFilter::Interpolate {
                // Channel 1 is the position itself, interpolated the same way.
                prop_assert!((w[1].feature_ut[1] - w[1].position_m[0]).abs() < 1e-9);
            }
        }
    }
}

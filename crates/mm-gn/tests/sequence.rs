//! The streaming sequence builder: resampling by distance, window, trigger, bad input.

use mm_gn::{MmError, Sequence, SequenceConfig};
use proptest::prelude::*;

fn seq() -> Sequence {
    Sequence::new(SequenceConfig::default()).unwrap()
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
fn resamples_every_tenth_of_a_metre_with_features_interpolated_by_distance() {
    let mut s = seq();
    straight(&mut s, 3.0, 1.3);
    assert_eq!(s.len(), 31);
    for (k, p) in s.iter().enumerate() {
        let x = 0.1 * k as f64;
        assert!(
            (p.position_m[0] - x).abs() < 1e-9,
            "point {k} at {:?}",
            p.position_m
        );
        assert!((p.feature_ut[0] - x).abs() < 1e-9);
        assert!((p.feature_ut[1] - 2.0 * x).abs() < 1e-9);
        // Time reached: x / speed.
        assert!((p.t_s - x / 1.3).abs() < 1e-9);
    }
}

#[test]
fn window_holds_seven_metres_and_triggers_every_metre() {
    let mut s = seq();
    assert_eq!(s.capacity(), 71);
    let triggers = straight(&mut s, 12.0, 1.2);
    assert!(s.is_full());
    let span = s.newest().unwrap().position_m[0] - s.oldest().unwrap().position_m[0];
    assert!((span - 7.0).abs() < 1e-9, "span {span}");
    // Full at 7 m, then at 8, 9, 10, 11, 12 m.
    assert_eq!(triggers, 6);
    assert!((s.time_span_s() - 7.0 / 1.2).abs() < 1e-9);
}

#[test]
fn standing_still_adds_no_points_and_refreshes_the_bracket() {
    let mut s = seq();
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
    // Bracket: the last stationary sample (0.05 m, 3 µT) and the moving one (0.15 m, 5 µT).
    assert!((p.feature_ut[0] - 4.0).abs() < 1e-9, "{:?}", p.feature_ut);
    assert!((p.t_s - (t_still_end + 0.05)).abs() < 1e-9);
}

#[test]
fn bad_samples_are_refused_and_leave_the_sequence_unchanged() {
    let mut s = seq();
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
    assert_eq!(s.len(), 6);
}

#[test]
fn a_jump_beyond_max_step_restarts_the_window() {
    let mut s = seq();
    straight(&mut s, 2.0, 1.0);
    assert_eq!(s.len(), 21);
    s.push(10.0, [50.0, 1.0], [0.0, 0.0]).unwrap();
    assert_eq!(s.len(), 1);
    assert_eq!(s.newest().unwrap().position_m, [50.0, 1.0]);
}

#[test]
fn shift_moves_the_stored_track() {
    let mut s = seq();
    straight(&mut s, 1.0, 1.0);
    s.shift([2.0, -1.0]);
    assert!((s.oldest().unwrap().position_m[0] - 2.0).abs() < 1e-12);
    assert!((s.oldest().unwrap().position_m[1] - 0.0).abs() < 1e-12);
    // The next sample continues from the shifted last raw sample: no discontinuity.
    s.push(1.05, [3.1, 0.0], [1.0, 1.0]).unwrap();
    assert_eq!(s.len(), 12);
}

#[test]
fn covariance_is_interpolated_when_given() {
    let mut s = seq();
    s.push_with_covariance(0.0, [0.0, 0.0], [0.0; 2], [[1.0, 0.0], [0.0, 1.0]])
        .unwrap();
    s.push_with_covariance(1.0, [0.2, 0.0], [0.0; 2], [[3.0, 0.0], [0.0, 3.0]])
        .unwrap();
    let mid = s.get(1).unwrap().position_cov_m2.unwrap();
    assert!((mid[0][0] - 2.0).abs() < 1e-9);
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

    /// Whatever the speed profile and sample rate along a polyline, consecutive points
    /// are 0.1 m apart along the path, there are as many as the distance allows, and
    /// times never decrease.
    #[test]
    fn spacing_is_by_distance(
        speeds in proptest::collection::vec(0.0f64..2.5, 50..400),
        heading_turns in proptest::collection::vec(-0.3f64..0.3, 50..400),
        dt in 0.005f64..0.05,
    ) {
        let mut s = seq();
        let (mut x, mut y, mut h, mut t, mut dist) = (5.0, 5.0, 0.3f64, 0.0, 0.0);
        s.push(t, [x, y], [x, y]).unwrap();
        for (v, dh) in speeds.iter().zip(heading_turns.iter().cycle()) {
            h += dh;
            t += dt;
            let d = v * dt;
            // Path is straight between samples, so distance along it is exact.
            x += d * h.cos();
            y += d * h.sin();
            dist += d;
            s.push(t, [x, y], [x, y]).unwrap();
        }
        let expected = ((dist / 0.1 + 1e-9).floor() as usize + 1).min(s.capacity());
        prop_assert_eq!(s.len(), expected);
        let pts: Vec<_> = s.iter().copied().collect();
        for w in pts.windows(2) {
            let d = (w[1].position_m[0] - w[0].position_m[0]).hypot(w[1].position_m[1] - w[0].position_m[1]);
            // Chord of at most 0.1 m of path.
            prop_assert!(d <= 0.1 + 1e-9);
            prop_assert!(w[1].t_s >= w[0].t_s);
            // The feature here is the position itself, interpolated the same way.
            prop_assert!((w[1].feature_ut[0] - w[1].position_m[0]).abs() < 1e-9);
        }
    }
}

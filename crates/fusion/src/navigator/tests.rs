//! The navigator's unit tests.

use ins_pdr::MagOutput;
use mm_gn::SequenceConfig;

use super::aids::local_hold_axes;
use super::clock::all_finite;
use super::closed_loop::{scale_chain_step, ChainStep};
use super::matching::{
    accepted_before_rejections, corrections_agree, mahalanobis2, prior_growth_m,
    shaped_match_covariance,
};
use super::open_loop::OpenGate;
use super::reacquire::{reacquire_now, suspect_span_deg};
use super::*;

/// A default navigator at the origin, heading east, on a smooth 100 m map.
fn navigator_on_a_sine_map() -> Navigator {
    let map = MagMap::from_fn(-50.0, -50.0, 0.5, 201, 201, |x, y| {
        [
            (20.0 + (0.3 * x).sin()) as f32,
            (-40.0 + (0.2 * y).cos()) as f32,
        ]
    })
    .unwrap();
    let init = PdrInit {
        pos_n_m: [0.0; 3],
        heading_rad: 0.0,
        roll_pitch_rad: Some([0.0, 0.0]),
    };
    Navigator::new(&map, NavigatorConfig::default(), init).unwrap()
}

#[test]
fn bad_samples_are_skipped_and_counted_not_errors() {
    let mut nav = navigator_on_a_sine_map();
    let imu = |t_s: f64, a: f64| {
        NavInput::Imu(ImuSample {
            t_s,
            gyro_rad_s: [0.0; 3],
            accel_m_s2: [0.0, 0.0, a],
        })
    };
    let mag = |t_s: f64, v: f64| {
        NavInput::Mag(MagSample {
            t_s,
            field_ut: [0.0, 20.0, v],
        })
    };
    let g = 9.80665;
    let mut outputs = 0;
    let inputs = [
        imu(0.00, g),
        imu(0.01, g),
        mag(0.01, -40.0),
        imu(0.02, f64::NAN),
        mag(0.015, f64::INFINITY),
        imu(0.02, g),
        imu(0.02, g),
        imu(0.015, g),
        mag(0.012, -40.0),
        mag(0.010, -40.0),
        imu(f64::NAN, g),
        imu(1.03, g),
        mag(1.1, -40.0),
        imu(1.04, g),
    ];
    for i in &inputs {
        if nav.push(i).unwrap().is_some() {
            outputs += 1;
        }
    }
    let r = *nav.inputs();
    assert_eq!((r.imu_samples, r.mag_samples), (9, 5));
    assert_eq!((r.imu_non_finite, r.imu_time_not_increasing), (2, 2));
    assert_eq!((r.mag_non_finite, r.mag_time_not_increasing), (1, 1));
    assert_eq!(r.skipped(), 6);
    assert_eq!((r.imu_gaps, r.mag_gaps), (1, 1));
    assert!((r.longest_imu_gap_s - 1.01).abs() < 1e-9);
    // Samples 0.01, 0.02, 1.03 and 1.04 were used (0.00 starts the INS).
    assert_eq!(outputs, 4);
    assert!(r.summary().contains("2 non-finite"));
}

#[test]
fn all_finite_is_every_value_finite() {
    assert!(all_finite([
        0.0,
        -0.0,
        1.0,
        f64::MAX,
        f64::MIN,
        f64::MIN_POSITIVE
    ]));
    assert!(all_finite::<0>([]));
    for bad in [f64::INFINITY, f64::NEG_INFINITY, f64::NAN] {
        for k in 0..4 {
            let mut v = [f64::MAX, 1.0, -3.0, f64::MIN];
            v[k] = bad;
            assert!(!all_finite(v), "{v:?}");
        }
    }
}

#[test]
fn a_clock_that_jumps_back_is_rebased_not_starved() {
    let map = MagMap::from_fn(-50.0, -50.0, 0.5, 201, 201, |_, _| [20.0, -40.0]).unwrap();
    let init = PdrInit {
        pos_n_m: [0.0; 3],
        heading_rad: 0.0,
        roll_pitch_rad: Some([0.0, 0.0]),
    };
    let mut nav = Navigator::new(&map, NavigatorConfig::default(), init).unwrap();
    let imu = |t_s: f64| {
        NavInput::Imu(ImuSample {
            t_s,
            gyro_rad_s: [0.0; 3],
            accel_m_s2: [0.0, 0.0, 9.80665],
        })
    };
    let mut times = Vec::new();
    // 0.00 .. 1.99, then the clock restarts at 0.00.
    for k in (0..200).chain(0..50) {
        if let Some(out) = nav.push(&imu(k as f64 * 0.01)).unwrap() {
            times.push(out.t_s);
        }
    }
    let r = *nav.inputs();
    assert_eq!(r.imu_clock_jumps_back, 1);
    assert_eq!(r.skipped(), 0);
    assert_eq!(times.len(), 249);
    assert!(times.windows(2).all(|w| w[1] > w[0]));
    assert!(
        (times.last().unwrap() - 2.49).abs() < 1e-6,
        "{:?}",
        times.last()
    );
}

#[test]
fn a_clipped_gyro_is_counted_and_makes_the_heading_suspect() {
    let mut nav = navigator_on_a_sine_map();
    let imu = |t_s: f64, wz: f64| {
        NavInput::Imu(ImuSample {
            t_s,
            gyro_rad_s: [0.0, 0.0, wz],
            accel_m_s2: [0.0, 0.0, 9.80665],
        })
    };
    // A turn whose rate varies is not clipping.
    for k in 0..100 {
        nav.push(&imu(k as f64 * 0.01, 0.5 + 0.001 * k as f64))
            .unwrap();
    }
    assert_eq!(nav.inputs().gyro_clipped_samples, 0);
    assert!(!nav.heading_suspect);
    // The same large rate 30 times in a row is.
    for k in 100..130 {
        nav.push(&imu(k as f64 * 0.01, 0.5)).unwrap();
    }
    assert_eq!(nav.inputs().gyro_clipped_samples, 30);
    assert!(nav.heading_suspect && nav.suspect_pivot_m.is_some());
}

fn open_loop() -> OpenLoop {
    OpenLoop {
        sequence: Sequence::new(SequenceConfig::default()).unwrap(),
        placement: Rigid::IDENTITY,
        placed: true,
        ins_cov_at_placement: [[0.0; 2]; 2],
        match_cov_at_placement: [[0.0; 2]; 2],
        walked_since_placement_m: 0.0,
        last_xy: None,
        gated_placements: Vec::new(),
        gated_points_buf: Vec::new(),
        points_buf: Vec::new(),
        features_buf: Vec::new(),
    }
}

fn shift(x_m: f64, y_m: f64) -> Rigid {
    Rigid {
        angle_rad: 0.0,
        shift_m: [x_m, y_m],
    }
}

#[test]
fn open_gate_refuses_a_jump_until_gated_placements_agree() {
    let ic = IntegrationConfig::default();
    assert_eq!(ic.open_gate_recovery_matches, 2);
    let mut ol = open_loop();
    // Placement sigma 0.3 m, match 0.3 m per axis: 3σ of the move ≈ 1.3 m.
    let s = [[0.18, 0.0], [0.0, 0.18]];
    // The current placement is turned 0.3 rad too far about the origin.
    let placement = Rigid {
        angle_rad: 0.3,
        shift_m: [0.0, 0.0],
    };
    let gate = |ol: &mut OpenLoop, t: Rigid, ins_m: [f64; 2]| {
        ol.gate(t, placement.apply(ins_m), t.apply(ins_m), ins_m, s, &ic)
    };
    let q1 = [10.0, 5.0];
    let near = Rigid {
        angle_rad: 0.32,
        shift_m: [0.1, -0.2],
    };
    assert_eq!(gate(&mut ol, near, q1), OpenGate::Passed);
    // A jump of 3-4 m is refused, and so is a second one to a different place.
    assert_eq!(gate(&mut ol, shift(-4.0, 0.0), q1), OpenGate::Gated);
    assert_eq!(gate(&mut ol, shift(0.0, 4.0), q1), OpenGate::Gated);
    // The same placement again 10 m further on: the move it proposes differs from
    // the previous one's by 2.6 m (the current placement's rotation error grew), but
    // the placements agree on where the walker is: taken.
    let q2 = [20.0, 5.0];
    let moved = |t: Rigid, q: [f64; 2]| {
        let (a, b) = (t.apply(q), placement.apply(q));
        [a[0] - b[0], a[1] - b[1]]
    };
    let (m1, m2) = (moved(shift(0.0, 4.0), q1), moved(shift(0.1, 4.1), q2));
    assert!((m1[0] - m2[0]).hypot(m1[1] - m2[1]) > 2.0);
    assert_eq!(gate(&mut ol, shift(0.1, 4.1), q2), OpenGate::Recovered);
    // Recovery off: refused however often.
    let ic0 = IntegrationConfig {
        open_gate_recovery_matches: 0,
        ..ic
    };
    let mut ol = open_loop();
    for _ in 0..4 {
        let t = shift(-4.0, 0.0);
        assert_eq!(ol.gate(t, q1, t.apply(q1), q1, s, &ic0), OpenGate::Gated);
    }
}

#[test]
fn a_long_reacquisition_searches_every_kth_attempt_and_confirms_at_once() {
    let ic = IntegrationConfig {
        reacquire_every: 4,
        reacquire_every_after: 10,
        ..IntegrationConfig::default()
    };
    let runs: Vec<usize> = (1..=30).filter(|&r| reacquire_now(&ic, r, false)).collect();
    assert_eq!(runs, [1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 14, 18, 22, 26, 30]);
    // A candidate found on a throttled search is confirmed on the very next attempt.
    assert!(reacquire_now(&ic, 15, true) && !reacquire_now(&ic, 15, false));
    // 0 and 1: every attempt.
    for k in [0, 1] {
        let every = IntegrationConfig {
            reacquire_every: k,
            ..ic
        };
        assert!((1..=50).all(|r| reacquire_now(&every, r, false)));
    }
}

#[test]
fn the_walk_offset_is_a_kalman_filter_per_tracked_channel() {
    assert_eq!(WalkOffset::new([0.0, 0.0]), None);
    assert_eq!(WalkOffset::new([f64::NAN, -1.0]), None);
    let mut w = WalkOffset::new([0.0, 2.0]).unwrap();
    // Prior 4 µT², observation 1 µT²: the first gain is 0.8.
    w.observe([3.0, 1.0], 1.0);
    assert!((w.value_ut[1] - 0.8).abs() < 1e-12, "{w:?}");
    assert_eq!(w.value_ut[0], 0.0, "m_h is not tracked");
    // n = 10 observations without a random walk: variance 1 / (1/4 + n) ...
    for _ in 0..9 {
        w.observe([3.0, 1.0], 1.0);
    }
    assert!((w.var_ut2[1] - 1.0 / 10.25).abs() < 1e-12, "{w:?}");
    // ... and the mean of the prior's zero and the observations, weighted.
    assert!((w.value_ut[1] - 10.0 / 10.25).abs() < 1e-12, "{w:?}");
    assert_eq!((w.value_ut[0], w.var_ut2[0]), (0.0, 0.0));
    // The random walk widens it again (tracked channels only); bad input is ignored.
    let before = w;
    w.walk(25.0, 0.2);
    assert!((w.var_ut2[1] - before.var_ut2[1] - 1.0).abs() < 1e-12);
    assert_eq!(w.var_ut2[0], 0.0);
    let widened = w;
    w.observe([0.0, f64::NAN], 1.0);
    w.observe([0.0, 5.0], 0.0);
    w.walk(f64::NAN, 0.2);
    assert_eq!(w, widened);
}

#[test]
fn the_applied_walk_offset_is_shrunk_by_its_dead_zone() {
    let w = WalkOffset {
        value_ut: [-1.0, 1.5],
        var_ut2: [0.25, 0.25],
        on: [true, true],
    };
    // sigma 0.5 µT: 2 sigmas take 1 µT off each channel, towards zero.
    assert_eq!(w.applied_ut(2.0), [0.0, 0.5]);
    assert_eq!(w.applied_ut(1.0), [-0.5, 1.0]);
    assert_eq!(w.applied_ut(0.0), [-1.0, 1.5]);
    assert_eq!(w.applied_ut(-3.0), [-1.0, 1.5]);
}

#[test]
fn tracking_retries_follow_accepted_matches_only() {
    let f = |v: &[bool], n, r| accepted_before_rejections(v.iter().copied(), n, r);
    // Newest first: one rejection after three accepted.
    assert!(f(&[false, true, true, true], 3, 1));
    assert!(f(&[false, true], 1, 1));
    // Too many rejections, or too few accepted before them.
    assert!(!f(&[false, false, true, true, true], 3, 1));
    assert!(f(&[false, false, true, true, true], 3, 2));
    assert!(!f(&[false, true, false, true], 3, 1));
    assert!(!f(&[false, true, true], 3, 1));
    // No rejection: the plain rule decides; nothing accepted yet.
    assert!(!f(&[true, true, true], 3, 1));
    assert!(!f(&[false], 1, 1));
    assert!(!f(&[], 1, 1));
    assert!(!f(&[false, true], 0, 1));
}

#[test]
fn the_prior_growth_is_capped() {
    let ic = IntegrationConfig::default();
    assert_eq!((ic.prior_growth_per_m, ic.prior_growth_max_m), (0.1, 2.0));
    assert!((prior_growth_m(&ic, 5.0) - 0.5).abs() < 1e-12);
    assert_eq!(prior_growth_m(&ic, 80.0), 2.0);
    let uncapped = IntegrationConfig {
        prior_growth_max_m: 0.0,
        ..ic
    };
    assert!((prior_growth_m(&uncapped, 80.0) - 8.0).abs() < 1e-12);
}

#[test]
fn local_axes_pick_the_agreeing_building_axis_or_their_own() {
    let ic = IntegrationConfig::default();
    let global = [0.0, 45f64.to_radians()];
    let axis = |deg: f64, strength: f64| {
        Some(mag_map::CoverageAxis {
            axis_rad: deg.to_radians(),
            strength,
        })
    };
    let deg = |v: Vec<f64>| v.into_iter().map(f64::to_degrees).collect::<Vec<_>>();
    // A corridor along the building: its axis (within 10°, across the 90° seam too).
    assert_eq!(
        deg(local_hold_axes(&ic, &global, axis(4.0, 0.9))),
        vec![0.0]
    );
    assert_eq!(
        deg(local_hold_axes(&ic, &global, axis(87.0, 0.9))),
        vec![0.0]
    );
    assert_eq!(
        deg(local_hold_axes(&ic, &global, axis(50.0, 0.9))),
        vec![45.0]
    );
    // A strong corridor at another angle: its own axis; a weak one: nothing.
    let own = deg(local_hold_axes(&ic, &global, axis(25.0, 0.9)));
    assert!(own.len() == 1 && (own[0] - 25.0).abs() < 1e-9, "{own:?}");
    assert!(local_hold_axes(&ic, &global, axis(25.0, 0.5)).is_empty());
    // No edges nearby, or too few in agreement: nothing.
    assert!(local_hold_axes(&ic, &global, None).is_empty());
    assert!(local_hold_axes(&ic, &global, axis(2.0, 0.2)).is_empty());
}

#[test]
fn mahalanobis2_of_a_2d_move() {
    let d2 = mahalanobis2([2.0, 1.0], [[4.0, 0.0], [0.0, 1.0]]);
    assert!((d2 - 2.0).abs() < 1e-12, "{d2}");
    // Correlated: S = [[2, 1], [1, 2]], d = (1, 1): dᵀS⁻¹d = 2/3.
    let d2 = mahalanobis2([1.0, 1.0], [[2.0, 1.0], [1.0, 2.0]]);
    assert!((d2 - 2.0 / 3.0).abs() < 1e-12, "{d2}");
    assert_eq!(
        mahalanobis2([1.0, 0.0], [[1.0, 1.0], [1.0, 1.0]]),
        f64::INFINITY
    );
    assert_eq!(
        mahalanobis2([1.0, 0.0], [[f64::NAN, 0.0], [0.0, 1.0]]),
        f64::INFINITY
    );
}

#[test]
fn a_hypothesis_turns_about_its_centre() {
    let h = Hypothesis {
        turn_rad: std::f64::consts::FRAC_PI_2,
        centre_m: [1.0, 1.0],
        shift_m: [0.0; 2],
    };
    let p = h.rigid().apply([2.0, 1.0]);
    assert!((p[0] - 1.0).abs() < 1e-12 && (p[1] - 2.0).abs() < 1e-12);
    let h = Hypothesis {
        turn_rad: 1.0,
        centre_m: [3.0, 4.0],
        shift_m: [0.0; 2],
    };
    let c = h.rigid().apply([3.0, 4.0]);
    assert!((c[0] - 3.0).abs() < 1e-12 && (c[1] - 4.0).abs() < 1e-12);
}

#[test]
fn a_held_first_match_is_confirmed_only_from_far_enough_back() {
    let mut nav = navigator_on_a_sine_map();
    nav.config.integration.suspect_confirm_span_m = 7.0;
    nav.odometer_m = 0.0;
    assert!(!nav.held_confirms([3.0, 0.0]));
    // The next window shares most of its data: it does not confirm.
    nav.odometer_m = 1.0;
    assert!(!nav.held_confirms([3.1, 0.0]));
    // A window 7.5 m on agrees with the first.
    nav.odometer_m = 7.5;
    assert!(nav.held_confirms([3.2, 0.2]));
    // Far enough back but disagreeing.
    nav.odometer_m = 9.0;
    assert!(!nav.held_confirms([-2.0, 0.0]));
    // Older than three spans: forgotten.
    nav.odometer_m = 40.0;
    assert!(!nav.held_confirms([3.0, 0.0]));
    assert_eq!(nav.suspect_held.len(), 1);
}

#[test]
fn a_run_of_agreeing_first_matches_confirms_once_it_spans_far_enough() {
    let mut nav = navigator_on_a_sine_map();
    nav.config.integration.suspect_confirm_span_m = 7.0;
    nav.config.integration.suspect_confirm_run = true;
    // Corrections drifting by 0.2 m per metre: the ends 7 m apart differ by 1.4 m,
    // more than the agreement radius (1 m), so the far match alone never confirms.
    let c = |w: f64| [3.0, 0.2 * w];
    for w in 0..7 {
        nav.odometer_m = f64::from(w);
        assert!(!nav.span_confirms(c(f64::from(w))), "{w}");
    }
    nav.odometer_m = 7.0;
    assert!(!nav.held_confirms(c(7.0)));
    assert!(nav.run_confirms(c(7.0)));
    // The same match seen again (held, then gated) counts once.
    assert!(nav.run_confirms(c(7.0)));
    assert_eq!(nav.suspect_run.len(), 8);
    // A correction far from the run's mean starts it afresh.
    nav.odometer_m = 8.0;
    assert!(!nav.run_confirms([-3.0, 0.0]));
    assert_eq!(nav.suspect_run.len(), 1);
    // Without the option, only the far match confirms.
    nav.config.integration.suspect_confirm_run = false;
    nav.suspect_held.clear();
    nav.suspect_run.clear();
    for w in 0..=7 {
        nav.odometer_m = f64::from(w);
        assert!(!nav.span_confirms(c(f64::from(w))), "{w}");
    }
}

/// Three IMU samples at rest: the navigator aligns where it stands.
fn align_at_rest(nav: &mut Navigator) {
    for k in 0..3 {
        let s = ImuSample {
            t_s: 0.01 * f64::from(k),
            gyro_rad_s: [0.0; 3],
            accel_m_s2: [0.0, 0.0, 9.80665],
        };
        nav.push(&NavInput::Imu(s)).unwrap();
    }
}

/// The field of [`navigator_on_a_sine_map`]'s map at `(x, y)`, µT.
fn sine_map_field_ut(x: f64, y: f64) -> [f64; 2] {
    [20.0 + (0.3 * x).sin(), -40.0 + (0.2 * y).cos()]
}

/// A magnetometer output with feature `f` at `(x, y)`, heading 0, time 0.
fn mag_output_at(x: f64, y: f64, f: [f64; 2]) -> MagOutput {
    MagOutput {
        t_s: 0.0,
        field_b_ut: [0.0; 3],
        feature_ut: f,
        pos_n_m: [x, y, 0.0],
        heading_rad: 0.0,
    }
}

#[test]
fn a_post_fault_check_undoes_a_fix_the_later_field_fits_worse_only_with_the_option() {
    // The sine map's field; the walker walks east along y = 0 (A's track) while a fix
    // put the closed loop 5 m north (B).
    let field = sine_map_field_ut;
    let out = mag_output_at;
    for (on, walker_y) in [(false, 0.0), (true, 0.0), (true, 5.0)] {
        let mut nav = navigator_on_a_sine_map();
        // Aligned at rest at the origin (A).
        align_at_rest(&mut nav);
        assert!(nav.closed.pose().is_some());
        nav.config.integration.fault_check_m = if on { 7.0 } else { 0.0 };
        nav.heading_suspect = true;
        nav.accepted_since_gap = 0;
        let saved = nav.fault_check_saved();
        nav.closed.reset_pose([0.0, 5.0, 0.0], 0.0).unwrap();
        nav.heading_suspect = false;
        nav.accepted_since_gap = 1;
        nav.start_fault_check(saved, false);
        for k in 0..80 {
            let x = 0.1 * f64::from(k);
            let f = field(x, walker_y);
            nav.fault_check_point(&out(x, 0.0, f), &out(x, 5.0, f), &[]);
        }
        assert!(nav.fault_check.is_none());
        let y = nav.closed.pose().unwrap().0[1];
        if on && walker_y == 0.0 {
            // A explains the field after the fix: the fix is undone, the fault open.
            assert!(y.abs() < 1e-9, "{y}");
            assert!(nav.heading_suspect);
            assert_eq!(nav.accepted_since_gap, 0);
            assert_eq!(nav.fault_check_counts(), (1, 1));
        } else {
            // Off, or B explains it: the fix stands.
            assert!((y - 5.0).abs() < 1e-9, "{y}");
            assert!(!nav.heading_suspect);
            assert_eq!(nav.fault_check_counts(), (1, 0));
        }
    }
}

#[test]
fn a_post_fault_check_undoes_to_the_faults_pivot_only_with_the_option() {
    // The walker walks east along y = 10; the state before the fix (A) says y = 0,
    // the fix (B) y = 5, and the pivot hypothesis turned +90° about the fault's pivot
    // is the walker's track. A fits worse than B, so only the pivot can undo the fix.
    let field = sine_map_field_ut;
    let out = mag_output_at;
    for on in [false, true] {
        let mut nav = navigator_on_a_sine_map();
        align_at_rest(&mut nav);
        nav.config.integration.fault_check_pivot = on;
        nav.heading_suspect = true;
        nav.accepted_since_gap = 0;
        nav.suspect_pivot_m = Some([-3.0, 0.0]);
        nav.suspect_turn_var_rad2 = 0.0;
        let saved = nav.fault_check_saved();
        nav.closed.reset_pose([0.0, 5.0, 0.0], 0.0).unwrap();
        nav.heading_suspect = false;
        nav.accepted_since_gap = 1;
        nav.start_fault_check(saved, true);
        let fc = nav.fault_check.as_ref().unwrap();
        // ±90° in 15° steps, 0 excluded; the last is +90°.
        assert_eq!(fc.pivots.len(), if on { 12 } else { 0 });
        let pivot_pose = fc.pivots.last().and_then(|p| p.pose());
        if let Some((p, h)) = pivot_pose {
            // A (the origin, heading 0) turned +90° about (-3, 0).
            assert!(
                (p[0] + 3.0).abs() < 1e-9 && (p[1] - 3.0).abs() < 1e-9,
                "{p:?}"
            );
            assert!((h - std::f64::consts::FRAC_PI_2).abs() < 1e-9, "{h}");
        }
        for k in 0..80 {
            let x = 0.1 * f64::from(k);
            let f = field(x, 10.0);
            let mut oc = vec![None; fc_len(&nav)];
            if let Some(last) = oc.last_mut() {
                *last = Some(out(x, 10.0, f));
            }
            nav.fault_check_point(&out(x, 0.0, f), &out(x, 5.0, f), &oc);
        }
        assert!(nav.fault_check.is_none());
        let (p, _) = nav.closed.pose().unwrap();
        if on {
            let (q, _) = pivot_pose.unwrap();
            assert!(
                (p[0] - q[0]).abs() < 1e-9 && (p[1] - q[1]).abs() < 1e-9,
                "{p:?}"
            );
            assert!(nav.heading_suspect);
            assert_eq!(nav.fault_check_counts(), (1, 1));
            assert_eq!(nav.fault_pivot_undos(), 1);
        } else {
            assert!((p[1] - 5.0).abs() < 1e-9, "{p:?}");
            assert_eq!(nav.fault_check_counts(), (1, 0));
            assert_eq!(nav.fault_pivot_undos(), 0);
        }
    }
}

/// The running check's pivot hypotheses, 0 without a check.
fn fc_len(nav: &Navigator) -> usize {
    nav.fault_check.as_ref().map_or(0, |fc| fc.pivots.len())
}

#[test]
fn a_post_fault_check_holds_the_matches_only_after_a_reacquisition_by_default() {
    let mut nav = navigator_on_a_sine_map();
    assert!(!nav.fault_check_holds(), "no check, no hold");
    for (hold, reacquired_only, reacquired, expect) in [
        (true, true, true, true),
        (true, true, false, false),
        (true, false, false, true),
        (false, false, true, false),
    ] {
        nav.config.integration.fault_check_hold = hold;
        nav.config.integration.fault_check_hold_reacquired_only = reacquired_only;
        let fc = FaultCheck::new(nav.fault_check_saved(), nav.closed.clone(), reacquired);
        nav.fault_check = Some(Box::new(fc));
        assert_eq!(
            nav.fault_check_holds(),
            expect,
            "hold {hold}, reacquired only {reacquired_only}, reacquired {reacquired}"
        );
    }
    // The defaults: hold, after a re-acquisition only.
    let d = IntegrationConfig::default();
    assert!(d.fault_check_m > 0.0 && d.fault_check_hold && d.fault_check_hold_reacquired_only);
}

#[test]
fn a_narrow_reacquisition_needs_a_far_search_only_with_the_option() {
    let mut nav = navigator_on_a_sine_map();
    nav.heading_suspect = true;
    nav.suspect_turn_var_rad2 = 0.01;
    let h = Hypothesis {
        turn_rad: 30f64.to_radians(),
        centre_m: [0.0; 2],
        shift_m: [0.0; 2],
    };
    let m = a_match([[1.0, 0.0], [0.0, 1.0]]);
    let span = nav.config.integration.reacquire_span_deg;
    // Default: a search the gap did not widen is confirmed by the consecutive ones.
    nav.odometer_m = 0.0;
    assert!(nav.reacquire_far(&h, &m, [0.0; 2], span));
    nav.config.integration.reacquire_confirm_span_narrow_m = Some(7.0);
    nav.reacquire_found.clear();
    assert!(!nav.reacquire_far(&h, &m, [0.0; 2], span));
    // The next search shares most of the window: not far enough.
    nav.odometer_m = 1.5;
    assert!(!nav.reacquire_far(&h, &m, [0.0; 2], span));
    // 7 m on, the same hypothesis confirms.
    nav.odometer_m = 7.5;
    assert!(nav.reacquire_far(&h, &m, [0.0; 2], span));
    // A turn within the option's turn needs no far search; nor a sound heading.
    nav.config
        .integration
        .reacquire_confirm_span_narrow_turn_deg = 30.0;
    nav.reacquire_found.clear();
    assert!(nav.reacquire_far(&h, &m, [0.0; 2], span));
    nav.config
        .integration
        .reacquire_confirm_span_narrow_turn_deg = 0.0;
    nav.heading_suspect = false;
    assert!(nav.reacquire_far(&h, &m, [0.0; 2], span));
}

#[test]
fn the_gap_span_replaces_the_start_span_after_a_first_fix() {
    let mut nav = navigator_on_a_sine_map();
    nav.config.integration.suspect_confirm_span_m = 7.0;
    nav.config.integration.suspect_confirm_start_only = true;
    nav.matched_since_start = true;
    assert!(!nav.span_applies());
    nav.config.integration.suspect_confirm_span_gap_m = Some(5.0);
    assert_eq!(nav.confirm_span_m(), 5.0);
    nav.matched_since_start = false;
    assert_eq!(nav.confirm_span_m(), 7.0);
}

#[test]
fn the_span_applies_after_a_gap_only_without_start_only() {
    let mut nav = navigator_on_a_sine_map();
    assert!(!nav.span_applies());
    nav.config.integration.suspect_confirm_span_m = 7.0;
    nav.matched_since_start = false;
    assert!(nav.span_applies());
    // After a first fix (a gap's first match), the span applies unless start-only.
    nav.matched_since_start = true;
    assert!(nav.span_applies());
    nav.config.integration.suspect_confirm_start_only = true;
    assert!(!nav.span_applies());
    nav.matched_since_start = false;
    assert!(nav.span_applies());
}

#[test]
fn gate_recovery_needs_agreeing_corrections() {
    assert!(!corrections_agree([].into_iter(), 1.0));
    assert!(corrections_agree(
        [[3.0, 1.0], [3.5, 0.8], [2.9, 1.4]].into_iter(),
        1.0
    ));
    // One correction 2 m away from the others breaks the agreement.
    assert!(!corrections_agree(
        [[3.0, 1.0], [3.5, 0.8], [1.0, 1.0]].into_iter(),
        1.0
    ));
    assert!(!corrections_agree(
        [[0.0, 0.0], [f64::NAN, 0.0]].into_iter(),
        1.0
    ));
}

#[test]
fn psd_part_clamps_negative_eigenvalues_only() {
    let m = [[2.0, 0.5], [0.5, 1.0]];
    assert_eq!(psd_part(m), m);
    assert_eq!(psd_part([[-1.0, 0.0], [0.0, -2.0]]), [[0.0; 2]; 2]);
    // Eigenvalues 3 and -1 along (1, 1) and (1, -1): keeps 3 · v vᵀ.
    let p = psd_part([[1.0, 2.0], [2.0, 1.0]]);
    for (got, want) in p.iter().flatten().zip([1.5, 1.5, 1.5, 1.5]) {
        assert!((got - want).abs() < 1e-12, "{p:?}");
    }
}

/// An accepted match at the origin with the position covariance `c` (m²).
fn a_match(c: [[f64; 2]; 2]) -> Match {
    let pos = nalgebra::Matrix2::new(c[0][0], c[0][1], c[1][0], c[1][1]);
    let mut cov = nalgebra::Matrix3::from_diagonal_element(1e-4);
    cov.fixed_view_mut::<2, 2>(0, 0).copy_from(&pos);
    Match {
        xi: [0.0; 3],
        offset_ut: [0.0; 2],
        scale: 1.0,
        centre_m: [0.0; 2],
        position_m: [0.0; 2],
        t_s: Some(1.0),
        cost: 1.0,
        rms_residual_ut: 1.0,
        iterations: 3,
        evaluations: 4,
        covariance: cov,
        position_covariance_m2: pos,
        covered_fraction: 1.0,
        explained_fraction: 0.9,
        profile_std_ut: 2.0,
        cost_contrast: None,
        runner_up_cost_ratio: None,
        mahalanobis2: None,
        verdict: mm_gn::Verdict::Accepted,
    }
}

/// A covariance with standard deviations `s_major` along `angle_rad` and `s_minor`
/// across it.
fn rotated_cov(s_major: f64, s_minor: f64, angle_rad: f64) -> [[f64; 2]; 2] {
    let (sn, cs) = angle_rad.sin_cos();
    let (a, b) = (s_major * s_major, s_minor * s_minor);
    [
        [a * cs * cs + b * sn * sn, (a - b) * cs * sn],
        [(a - b) * cs * sn, a * sn * sn + b * cs * cs],
    ]
}

/// Eigenvalues (larger first) and the larger one's unit eigenvector of a symmetric
/// 2 x 2 matrix.
fn eigen(m: [[f64; 2]; 2]) -> (f64, f64, [f64; 2]) {
    let (a, b, d) = (m[0][0], m[0][1], m[1][1]);
    let mean = 0.5 * (a + d);
    let r = (0.25 * (a - d) * (a - d) + b * b).sqrt();
    let th = 0.5 * (2.0 * b).atan2(a - d);
    (mean + r, mean - r, [th.cos(), th.sin()])
}

#[test]
fn match_noise_is_isotropically_floored_by_default() {
    let nav = navigator_on_a_sine_map();
    let c = rotated_cov(0.05, 0.02, 0.5);
    let r = nav.closed_match_covariance(&a_match(c));
    let ic = IntegrationConfig::default();
    assert_eq!(ic.match_cov_shape_gamma, 0.0);
    let f = ic.match_sigma_floor_m.powi(2);
    let off = 0.5 * (c[0][1] + c[1][0]) * ic.match_cov_scale;
    let want = [
        [c[0][0] * ic.match_cov_scale + f, off],
        [off, c[1][1] * ic.match_cov_scale + f],
    ];
    assert_eq!(r, want);
}

#[test]
fn shaped_match_noise_is_elongated_along_the_matchers_weak_axis() {
    let mut nav = navigator_on_a_sine_map();
    nav.config.integration.match_cov_shape_gamma = 1.0;
    let ic = nav.config.integration;
    let f = ic.match_sigma_floor_m.powi(2);
    for angle_deg in [0.0f64, 30.0, 90.0, 135.0] {
        let angle_rad = angle_deg.to_radians();
        // The matcher's sigma ratio 2.5: below the cap of 4.
        let c = rotated_cov(0.05, 0.02, angle_rad);
        let r = nav.closed_match_covariance(&a_match(c));
        let (hi, lo, v) = eigen(r);
        let strong = ic.match_cov_scale * 0.02f64.powi(2) + f;
        assert!((lo - strong).abs() < 1e-12, "{angle_deg}: {lo} vs {strong}");
        assert!(
            (hi / lo - 6.25).abs() < 1e-9,
            "{angle_deg}: ratio² {}",
            hi / lo
        );
        let along = v[0] * angle_rad.cos() + v[1] * angle_rad.sin();
        assert!(along.abs() > 1.0 - 1e-9, "{angle_deg}: axis {v:?}");
        // The isotropic form is (nearly) round: this one is not.
        let iso = {
            let mut n = navigator_on_a_sine_map();
            n.config.integration.match_cov_shape_gamma = 0.0;
            eigen(n.closed_match_covariance(&a_match(c)))
        };
        assert!(iso.0 / iso.1 < 1.1 && hi / lo > 6.0);
    }
    // The cap (sigma ratio 4) and the exponent.
    let c = rotated_cov(0.2, 0.01, 0.3);
    let (hi, lo, _) = eigen(nav.closed_match_covariance(&a_match(c)));
    assert!((hi / lo - 16.0).abs() < 1e-9, "{}", hi / lo);
    nav.config.integration.match_cov_shape_gamma = 0.5;
    let c = rotated_cov(0.04, 0.01, 0.3);
    let (hi, lo, _) = eigen(nav.closed_match_covariance(&a_match(c)));
    assert!((hi / lo - 4.0).abs() < 1e-9, "{}", hi / lo);
    // A rank-one covariance is at the cap; a round one stays round.
    let (hi, lo, _) = eigen(nav.closed_match_covariance(&a_match(rotated_cov(0.1, 0.0, 1.0))));
    assert!((hi / lo - 16.0).abs() < 1e-9 && (lo - f).abs() < 1e-12);
    let r = nav.closed_match_covariance(&a_match(rotated_cov(0.03, 0.03, 0.0)));
    assert_eq!(r[0][1], 0.0);
    assert!((r[0][0] - r[1][1]).abs() < 1e-15);
}

#[test]
fn shaped_match_noise_of_a_non_finite_covariance_falls_back() {
    let inf = f64::INFINITY;
    assert_eq!(
        shaped_match_covariance([[inf, 0.0], [0.0, inf]], 4.0, 0.09, 1.0, 4.0),
        None
    );
    assert_eq!(
        shaped_match_covariance([[f64::NAN, 0.0], [0.0, 1.0]], 4.0, 0.09, 1.0, 4.0),
        None
    );
}

fn anchor(propagated_m: [f64; 3], fix_m: [f64; 2], c: [[f64; 2]; 2]) -> ScaleAnchor {
    ScaleAnchor {
        propagated_m,
        fix_m,
        cov_m2: c,
    }
}

#[test]
fn the_scale_chain_takes_the_fixes_displacement_along_the_chord() {
    let ic = IntegrationConfig {
        scale_chain_baseline_m: 8.0,
        ..IntegrationConfig::default()
    };
    let c = [[0.002, 0.0], [0.0, 0.002]];
    let a = anchor([0.0, 0.0, 0.0], [1.0, 2.0], c);
    let var = 0.03f64.powi(2);
    // Too short: the anchor stays.
    let short = anchor([7.0, 0.0, 7.0], [8.2, 2.0], c);
    assert_eq!(scale_chain_step(&ic, var, &a, &short), ChainStep::Wait);
    // 10 m walked east, the fixes 10.3 m apart along it (and 0.4 m across): ratio
    // 1.03, taken with the Kalman gain of the chain's noise.
    let b = anchor([10.0, 0.0, 10.0], [11.3, 2.4], c);
    let ChainStep::Update { factor, var: after } = scale_chain_step(&ic, var, &a, &b) else {
        panic!("not an update");
    };
    let v = var + 0.005f64.powi(2) * 10.0;
    let r = 2.0 * (25.0 * 0.002 + 0.01) / 100.0;
    let k = v / (v + r);
    assert!((factor - (1.0 + k * 0.03)).abs() < 1e-12, "{factor}");
    assert!((after - v * (1.0 - k)).abs() < 1e-15);
    // A fix noisier along the chord counts less.
    let weak = [[0.02, 0.0], [0.0, 0.002]];
    let bw = anchor([10.0, 0.0, 10.0], [11.3, 2.4], weak);
    let ChainStep::Update { factor: fw, .. } = scale_chain_step(&ic, var, &a, &bw) else {
        panic!("not an update");
    };
    assert!(fw > 1.0 && fw < factor);
    // A U-turn's chord, or a ratio 20 % off, restarts the chain.
    let turn = anchor([2.0, 0.0, 10.0], [3.0, 2.0], c);
    assert_eq!(
        scale_chain_step(&ic, var, &a, &turn),
        ChainStep::Skip { var: v }
    );
    let off = anchor([10.0, 0.0, 10.0], [13.0, 2.0], c);
    assert_eq!(
        scale_chain_step(&ic, var, &a, &off),
        ChainStep::Skip { var: v }
    );
}

#[test]
fn rigid_composition_matches_sequential_application() {
    let a = Rigid {
        angle_rad: 0.3,
        shift_m: [1.0, -2.0],
    };
    let b = Rigid {
        angle_rad: -0.1,
        shift_m: [0.5, 4.0],
    };
    let p = [3.0, 7.0];
    let seq = b.apply(a.apply(p));
    let comp = b.after(&a).apply(p);
    assert!((seq[0] - comp[0]).abs() < 1e-12 && (seq[1] - comp[1]).abs() < 1e-12);
}

/// A navigator at rest for 1 s (IMU and magnetometer at 100 Hz, the field fixed in the
/// body frame), then an IMU gap of 2 s (the magnetometer logging through it when
/// `mag_in_gap`), then 0.1 s more of both.
fn navigator_across_a_gap(mag_in_gap: bool, mag_sigmas: f64) -> Navigator {
    let mut nav = navigator_on_a_sine_map();
    nav.config.integration.reacquire_mag_gap_sigmas = mag_sigmas;
    let field = MagSample {
        t_s: 0.0,
        field_ut: [20.0, 0.0, -40.0],
    };
    let imu = |t_s: f64| {
        NavInput::Imu(ImuSample {
            t_s,
            gyro_rad_s: [0.0; 3],
            accel_m_s2: [0.0, 0.0, 9.80665],
        })
    };
    for k in 0..=310 {
        let t = 0.01 * f64::from(k);
        let in_gap = t > 1.0 && t < 3.0;
        if !in_gap || mag_in_gap {
            nav.push(&NavInput::Mag(MagSample { t_s: t, ..field }))
                .unwrap();
        }
        if !in_gap {
            nav.push(&imu(t + 0.005)).unwrap();
        }
    }
    nav
}

#[test]
fn a_gap_whose_turn_the_magnetometer_read_narrows_the_search_only_with_the_option() {
    let span = IntegrationConfig::default().reacquire_span_deg;
    // The magnetometer logged through the gap: its turn was read (sigma about 5°).
    let nav = navigator_across_a_gap(true, 3.0);
    assert_eq!(nav.closed.gaps_bridged(), 1);
    assert_eq!(nav.closed.gap_mag_turns(), 1);
    assert!(nav.heading_suspect && !nav.suspect_turn_unread);
    let narrow = nav.mag_read_span_deg().unwrap();
    let step = nav.config.integration.reacquire_step_deg;
    assert!(narrow >= step && narrow < 30.0, "{narrow}");
    // Off (0): the span of a gap whose turn is unknown.
    let nav = navigator_across_a_gap(true, 0.0);
    assert!(nav.heading_suspect && nav.mag_read_span_deg().is_none());
    assert!(suspect_span_deg(&nav.config.integration, nav.suspect_turn_var_rad2) >= span);
    // A gap the magnetometer was silent over too: its turn is unread, the wide search.
    let nav = navigator_across_a_gap(false, 3.0);
    assert_eq!(nav.closed.gap_mag_turns(), 0);
    assert!(nav.heading_suspect && nav.suspect_turn_unread);
    assert!(nav.mag_read_span_deg().is_none());
}

//! Walking tests on `sim` data with exact truth (issue 3, "Must show"). The printed
//! figures of the same scenarios: `cargo test -p ins-pdr --test figures -- --ignored
//! --nocapture`.

mod common;

use common::*;
use ins_pdr::PdrConfig;
use sim::{GaitParams, Leg};

#[test]
fn static_60_s_velocity_and_gyro_bias() {
    for seed in [1u64, 2, 3] {
        let r = static_60s(seed, PdrConfig::default());
        assert!(r.max_speed_m_s < 0.05, "seed {seed}: {r:?}");
        for k in 0..3 {
            let (e, t) = (r.gyro_bias_est_rad_s[k], r.gyro_bias_true_rad_s[k]);
            assert!((e - t).abs() < 0.2 * t.abs(), "seed {seed} axis {k}: {r:?}");
        }
    }
}

#[test]
fn straight_100_m_step_count_and_distance() {
    let gait = GaitParams::default();
    let k = calibrate_k(&gait, 100.0, 101);
    for seed in [11u64, 12] {
        let r = run_walk(&straight_100m_plan(), &gait, 100.0, seed, config_with_k(k));
        let (n, nt) = (r.steps_detected as f64, r.steps_true as f64);
        assert!((n - nt).abs() <= 0.02 * nt, "seed {seed}: {r:?}");
        assert!((r.distance_m - 100.0).abs() < 3.0, "seed {seed}: {r:?}");
    }
}

#[test]
fn straight_walk_at_50_and_200_hz_with_a_different_gait() {
    // Slower walker, phone pitched 30° and rolled 5°, calibrated at the same rate.
    let gait = GaitParams {
        speed_m_s: 1.0,
        step_freq_hz: 1.7,
        bounce_m: 0.02,
        base_pitch_rad: 30f64.to_radians(),
        base_roll_rad: 5f64.to_radians(),
        ..GaitParams::default()
    };
    for rate in [50.0, 200.0] {
        let k = calibrate_k(&gait, rate, 7);
        let r = run_walk(&straight_100m_plan(), &gait, rate, 31, config_with_k(k));
        let (n, nt) = (r.steps_detected as f64, r.steps_true as f64);
        assert!((n - nt).abs() <= 0.02 * nt, "{rate} Hz: {r:?}");
        assert!((r.distance_m - 100.0).abs() < 3.0, "{rate} Hz: {r:?}");
    }
}

#[test]
fn closed_loop_end_heading() {
    let gait = GaitParams::default();
    for seed in [21u64, 22] {
        let r = run_walk(&loop_plan(), &gait, 100.0, seed, PdrConfig::default());
        assert!(r.end_heading_error_deg.abs() < 5.0, "seed {seed}: {r:?}");
    }
}

#[test]
fn step_count_across_gaits_including_strong_sway() {
    // Slow/short, fast/long, heavy sway and wobble, low bounce; 60 m straight walks.
    let gaits = [
        GaitParams {
            speed_m_s: 0.8,
            step_freq_hz: 1.5,
            bounce_m: 0.018,
            ..GaitParams::default()
        },
        GaitParams {
            speed_m_s: 1.6,
            step_freq_hz: 2.2,
            bounce_m: 0.03,
            ..GaitParams::default()
        },
        GaitParams {
            sway_m: 0.06,
            yaw_wobble_rad: 6f64.to_radians(),
            roll_wobble_rad: 6f64.to_radians(),
            pitch_wobble_rad: 4f64.to_radians(),
            ..GaitParams::default()
        },
        GaitParams {
            bounce_m: 0.012,
            surge_m: 0.03,
            base_pitch_rad: 45f64.to_radians(),
            ..GaitParams::default()
        },
    ];
    let p = plan(
        [0.0, 0.0],
        vec![
            sim::Leg::Stand { duration_s: 3.0 },
            sim::Leg::Walk { to_m: [0.0, 60.0] },
            sim::Leg::Stand { duration_s: 2.0 },
        ],
    );
    for (i, gait) in gaits.iter().enumerate() {
        let r = run_walk(&p, gait, 100.0, 50 + i as u64, PdrConfig::default());
        let (n, nt) = (r.steps_detected as f64, r.steps_true as f64);
        assert!((n - nt).abs() <= (0.02 * nt).max(1.0), "gait {i}: {r:?}");
    }
}

/// End heading error, degrees, of a walk with a stand in the middle on a phone whose
/// vertical gyro bias (0.5 °/s) neither the zero-rate update nor the heading hold may
/// learn (both off): only the stand bias update can.
fn heading_error_after_a_stand(stand_bias_sigma_rad_s: f64) -> f64 {
    let p = plan(
        [0.0, 0.0],
        vec![
            Leg::Stand { duration_s: 3.0 },
            Leg::Walk { to_m: [15.0, 0.0] },
            Leg::Stand { duration_s: 20.0 },
            Leg::Walk { to_m: [30.0, 0.0] },
            Leg::Stand { duration_s: 2.0 },
        ],
    );
    let kin = sim::simulate_walk(&p, &GaitParams::default(), 100.0).unwrap();
    let mut errors = phone(100.0, 41);
    errors.gyro_bias_rad_s = [0.0, 0.0, 0.5f64.to_radians()];
    let imu = imu_samples(&sim::simulate_imu(&kin, &errors, 41).unwrap());
    let cfg = PdrConfig {
        zero_rate_update: false,
        heading_hold_sigma_rad: 10.0,
        stand_bias_sigma_rad_s,
        ..PdrConfig::default()
    };
    let mut pdr = ins_pdr::Pdr::new(cfg, init_from(&kin)).unwrap();
    let out = run(&mut pdr, &imu);
    let last = out.last().unwrap();
    let truth = truth_at(&kin, last.state.t_s);
    wrap(last.state.heading_rad - heading_of(&truth.c_nb)).to_degrees()
}

#[test]
fn the_stand_bias_update_learns_the_vertical_gyro_bias_of_a_stand() {
    let off = heading_error_after_a_stand(0.0);
    let on = heading_error_after_a_stand(0.001);
    eprintln!("stand bias: heading error off {off:.1}°, on {on:.1}°");
    // ~60 s at 0.5 °/s: tens of degrees unless the bias is learnt.
    assert!(off.abs() > 10.0, "off: {off:.1}°");
    assert!(on.abs() < 0.6 * off.abs(), "on {on:.1}° vs off {off:.1}°");
}

//! The walk hard-iron calibration (`IntegrationConfig::walk_calib_sigma_ut`) end to end:
//! a simulated walk over an exact synthetic map whose magnetometer reads the field plus a
//! constant body-frame hard-iron bias (what a phone's own calibration leaves). The
//! estimate finds the bias, the closed loop's features are corrected with it and it
//! accepts more matches than without; with no bias in the data the estimate stays small.

mod common;

use fusion::{IntegrationConfig, Solution};

struct Outcome {
    accepted: usize,
    attempted: usize,
    calib_ut: Option<([f64; 3], [f64; 3])>,
}

/// Three laps of a 14 m x 14 m loop; the magnetometer reads the field plus `bias_b_ut`
/// in the body frame.
fn run(bias_b_ut: [f64; 3], integration: IntegrationConfig) -> Outcome {
    let nav = common::biased_bump_walk(3, 0.0, bias_b_ut, integration);
    let closed = nav
        .events()
        .iter()
        .filter(|e| e.solution == Solution::MmIns);
    Outcome {
        accepted: closed.clone().filter(|e| e.accepted).count(),
        attempted: closed.count(),
        calib_ut: nav.walk_calib_ut(),
    }
}

fn calibrated() -> IntegrationConfig {
    IntegrationConfig {
        walk_calib_sigma_ut: 3.0,
        ..IntegrationConfig::default()
    }
}

#[test]
fn a_body_frame_hard_iron_bias_is_estimated_and_removed() {
    let bias = [2.0, -1.5, 1.0];
    let off = run(bias, IntegrationConfig::default());
    let on = run(bias, calibrated());
    eprintln!(
        "accepted: off {} of {}, on {} of {}; estimate {:?}",
        off.accepted, off.attempted, on.accepted, on.attempted, on.calib_ut
    );
    assert_eq!(off.calib_ut, None);
    let (estimate, applied) = on.calib_ut.expect("estimated");
    for k in 0..3 {
        assert!(
            (estimate[k] - bias[k]).abs() < 0.5,
            "component {k}: estimate {estimate:?}, bias {bias:?}"
        );
    }
    // No dead zone by default, within the clamp: all of it is applied.
    assert_eq!(applied, estimate);
    assert!(
        on.accepted > off.accepted,
        "on {} vs off {}",
        on.accepted,
        off.accepted
    );
}

#[test]
fn without_a_bias_the_estimate_stays_small_and_the_clamp_holds() {
    let on = run([0.0; 3], calibrated());
    let (estimate, _) = on.calib_ut.expect("estimated");
    let norm = estimate.iter().map(|v| v * v).sum::<f64>().sqrt();
    assert!(norm < 0.4, "estimate {estimate:?}");
    assert!(
        on.accepted * 2 > on.attempted,
        "{} of {}",
        on.accepted,
        on.attempted
    );
    // A bias beyond the clamp: the applied one stops at it.
    let clamped = run(
        [4.0, 0.0, 0.0],
        IntegrationConfig {
            walk_calib_max_ut: 1.0,
            ..calibrated()
        },
    );
    let (estimate, applied) = clamped.calib_ut.expect("estimated");
    assert!(
        applied.iter().all(|v| v.abs() <= 1.0),
        "applied {applied:?}"
    );
    assert!(estimate[0] > 1.0, "estimate {estimate:?}");
}

#[test]
fn a_large_bias_is_found_too() {
    // 5.4 µT: without the estimate the closed loop accepts almost nothing.
    let bias = [4.0, -3.0, 2.0];
    let off = run(bias, IntegrationConfig::default());
    let on = run(bias, calibrated());
    eprintln!(
        "accepted: off {} of {}, on {} of {}; estimate {:?}",
        off.accepted, off.attempted, on.accepted, on.attempted, on.calib_ut
    );
    let (estimate, _) = on.calib_ut.expect("estimated");
    for k in 0..3 {
        assert!(
            (estimate[k] - bias[k]).abs() < 0.5,
            "component {k}: estimate {estimate:?}, bias {bias:?}"
        );
    }
    assert!(
        on.accepted >= 4 * off.accepted.max(1),
        "on {} vs off {}",
        on.accepted,
        off.accepted
    );
}

//! The walk offset (`IntegrationConfig::walk_offset_sigma_ut`) end to end: a simulated
//! walk over an exact synthetic map whose magnetometer reads the mapped field plus a
//! constant vertical offset (a phone calibrated differently from the survey's). Tracked,
//! the offset is found and subtracted, and the closed loop accepts more matches than
//! without it; with no offset in the data the tracked value stays near zero.

mod common;

use fusion::{IntegrationConfig, Solution};

struct Outcome {
    accepted: usize,
    attempted: usize,
    offset_ut: Option<[f64; 2]>,
    applied_ut: Option<[f64; 2]>,
}

/// Two laps of a 14 m x 14 m loop; the magnetometer reads the field plus `offset_v_ut`
/// on its vertical (ENU up) component.
fn run(offset_v_ut: f64, integration: IntegrationConfig) -> Outcome {
    let nav = common::biased_bump_walk(2, offset_v_ut, [0.0; 3], integration);
    let closed = nav
        .events()
        .iter()
        .filter(|e| e.solution == Solution::MmIns);
    Outcome {
        accepted: closed.clone().filter(|e| e.accepted).count(),
        attempted: closed.count(),
        offset_ut: nav.walk_offset_ut(),
        applied_ut: nav.applied_walk_offset_ut(),
    }
}

fn tracked() -> IntegrationConfig {
    IntegrationConfig {
        walk_offset_sigma_ut: [0.0, 2.0],
        ..IntegrationConfig::default()
    }
}

#[test]
fn a_vertical_offset_is_tracked_and_subtracted() {
    let offset = 1.5;
    let off = run(offset, IntegrationConfig::default());
    let on = run(offset, tracked());
    eprintln!(
        "accepted: off {} of {}, on {} of {}; offset {:?}",
        off.accepted, off.attempted, on.accepted, on.attempted, on.offset_ut
    );
    assert_eq!(off.offset_ut, None);
    let b = on.offset_ut.expect("tracked");
    assert_eq!(b[0], 0.0, "m_h is not tracked");
    assert!((b[1] - offset).abs() < 0.5, "tracked {b:?}");
    // No dead zone by default: all of it is applied.
    assert_eq!(on.applied_ut, on.offset_ut);
    assert!(
        on.accepted > off.accepted,
        "on {} vs off {}",
        on.accepted,
        off.accepted
    );
}

#[test]
fn without_an_offset_the_tracked_one_stays_small() {
    let on = run(0.0, tracked());
    let b = on.offset_ut.expect("tracked");
    assert!(b[1].abs() < 0.3, "tracked {b:?}");
    // With a dead zone of 2 sigmas none of it is applied.
    let zoned = run(
        0.0,
        IntegrationConfig {
            walk_offset_dead_zone_sigmas: 2.0,
            ..tracked()
        },
    );
    assert_eq!(zoned.applied_ut, Some([0.0, 0.0]), "{:?}", zoned.offset_ut);
    assert!(
        on.accepted * 2 > on.attempted,
        "{} of {}",
        on.accepted,
        on.attempted
    );
}

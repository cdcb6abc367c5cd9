//! Re-acquisition after a long IMU gap (`IntegrationConfig::reacquire_gap_sigmas`,
//! `reacquire_confirm_span_m`): a simulated walk over a bumpy field on its exact map
//! whose 5 s IMU gap hides a U-turn. The bridge coasts on along the old heading, so the
//! closed loop comes out of the gap 180° off; the search of the options off (±90° about
//! the point where the gap began) cannot find the walker, the search widened by the
//! gap's possible turn (3σ of 0.3 rad/s × 5 s, i.e. the full circle; the default) does,
//! and the confirmation by a search 3.5 m (the default) or 7 m back along the walk still
//! lets it through. These run with the PDR's magnetometer turn across the gap
//! (`PdrConfig::gap_mag_turn`, a default since session 15) off, since it takes most of
//! the U-turn from the magnetometer samples logged in the gap: with it on, the options
//! off recover as well (the last test).

mod common;

use fusion::{IntegrationConfig, NavInput, Navigator, Solution};
use ins_pdr::GapMagTurnConfig;

/// The walk, run with `integration` and the magnetometer turn across the gap on or off:
/// the navigator, its closed-loop distance from the truth at the end (m) and the gap's
/// start (s).
fn u_turn_in_a_gap(integration: IntegrationConfig, mag_turn: bool) -> (Navigator, f64, f64) {
    let (map, kin, inputs) = common::bump_walk(&[
        [26.0, 6.0],
        [26.0, 9.0],
        [4.0, 9.0],
        [4.0, 16.0],
        [26.0, 16.0],
        [26.0, 24.0],
        [4.0, 24.0],
    ]);
    // The gap starts as the walker reaches the first U-turn and ends after it.
    let gap_start_s = common::time_reaching_x(&kin, 24.0);
    let inputs: Vec<NavInput> = inputs
        .into_iter()
        .filter(|i| {
            !(matches!(i, NavInput::Imu(_))
                && i.t_s() >= gap_start_s
                && i.t_s() < gap_start_s + 5.0)
        })
        .collect();
    let init = common::BUMP_WALK_INIT;
    let mut config = common::with_integration(integration);
    config.pdr.gap_mag_turn = GapMagTurnConfig {
        enabled: mag_turn,
        ..GapMagTurnConfig::default()
    };
    let mut last = None;
    let nav = common::run_navigator_with(&map, config, init, &inputs, Some(2.0), |out| {
        last = Some((out.t_s, out.mm_ins_m));
    });
    let (t_s, p) = last.unwrap();
    let truth = common::truth_at(&kin, t_s);
    (nav, (p[0] - truth[0]).hypot(p[1] - truth[1]), gap_start_s)
}

fn reacquisitions_after(nav: &Navigator, t_s: f64) -> usize {
    nav.events()
        .iter()
        .filter(|e| e.solution == Solution::MmIns && e.recovered && e.accepted && e.t_s > t_s)
        .count()
}

#[test]
fn a_u_turn_hidden_in_an_imu_gap_is_found_by_the_widened_search() {
    let off = IntegrationConfig {
        reacquire_gap_sigmas: 0.0,
        reacquire_confirm_span_m: 0.0,
        ..IntegrationConfig::default()
    };
    let (nav, end_m, gap_s) = u_turn_in_a_gap(off, false);
    eprintln!(
        "options off: end error {end_m:.2} m, {} re-acquisitions after the gap",
        reacquisitions_after(&nav, gap_s)
    );
    assert!(
        end_m > 3.0,
        "the ±90° search found the walker: {end_m:.2} m"
    );
    let strict = IntegrationConfig {
        reacquire_confirm_span_m: 7.0,
        ..IntegrationConfig::default()
    };
    for (name, integration) in [
        ("defaults", IntegrationConfig::default()),
        ("span 7 m", strict),
    ] {
        let (nav, end_m, gap_s) = u_turn_in_a_gap(integration, false);
        let n = reacquisitions_after(&nav, gap_s);
        eprintln!("{name}: end error {end_m:.2} m, {n} re-acquisitions after the gap");
        assert!(n >= 1, "{name}: no re-acquisition after the gap");
        assert!(
            end_m < 1.0,
            "{name}: not recovered: {end_m:.2} m at the end"
        );
    }
}

#[test]
fn the_magnetometer_turn_across_the_gap_finds_the_walker_without_the_widened_search() {
    let off = IntegrationConfig {
        reacquire_gap_sigmas: 0.0,
        reacquire_confirm_span_m: 0.0,
        ..IntegrationConfig::default()
    };
    for (name, integration) in [
        ("re-acquisition options off", off),
        ("defaults", IntegrationConfig::default()),
    ] {
        let (nav, end_m, _) = u_turn_in_a_gap(integration, true);
        assert_eq!(nav.closed_loop().gap_mag_turns(), 1, "{name}");
        eprintln!("{name}, magnetometer turn: end error {end_m:.2} m");
        assert!(
            end_m < 1.0,
            "{name}: not recovered: {end_m:.2} m at the end"
        );
    }
}

//! A forward clock jump of both streams (`PdrConfig::gap_field_continuity_ut`): every
//! sample from the middle of a simulated walk on is stamped 10 s late. The navigator
//! sees a 10 s gap of the IMU and the magnetometer together and, by default, bridges it
//! at the walker's velocity, so the closed loop comes out of it about 13 m ahead of the
//! walker, beyond the matcher's search. The field on either side of a clock jump is the
//! same (the samples are one interval apart in true time), so with the option the bridge
//! is undone; a real outage of both sensors over which the walker walks on changes the
//! field and is still bridged.

mod common;

use fusion::{NavInput, Navigator, NavigatorConfig};

const JUMP_S: f64 = 10.0;

/// The walk with the samples from the walker's crossing of x = 12 m on delayed by
/// `JUMP_S` (a clock jump) or dropped for `JUMP_S` (an outage), run with `config`: the
/// navigator and the closed loop's distance from the truth 1 s (true time) after the
/// fault's end.
fn walk(config: NavigatorConfig, clock_jump: bool) -> (Navigator, f64) {
    let (map, kin, inputs) =
        common::bump_walk(&[[26.0, 6.0], [26.0, 9.0], [4.0, 9.0], [4.0, 16.0]]);
    let at_s = common::time_reaching_x(&kin, 12.0);
    let inputs: Vec<NavInput> = inputs
        .into_iter()
        .filter_map(|i| match (clock_jump, i) {
            (true, NavInput::Imu(mut s)) if s.t_s >= at_s => {
                s.t_s += JUMP_S;
                Some(NavInput::Imu(s))
            }
            (true, NavInput::Mag(mut m)) if m.t_s >= at_s => {
                m.t_s += JUMP_S;
                Some(NavInput::Mag(m))
            }
            (false, i) if i.t_s() >= at_s && i.t_s() < at_s + JUMP_S => None,
            (_, i) => Some(i),
        })
        .collect();
    let init = common::BUMP_WALK_INIT;
    // Input time and true time 1 s after the fault's end.
    let (probe_s, true_s) = match clock_jump {
        true => (at_s + JUMP_S + 1.0, at_s + 1.0),
        false => (at_s + JUMP_S + 1.0, at_s + JUMP_S + 1.0),
    };
    let mut probe = None;
    let nav = common::run_navigator_with(&map, config, init, &inputs, Some(2.0), |out| {
        if probe.is_none() && out.t_s >= probe_s {
            probe = Some(out.mm_ins_m);
        }
    });
    let p = probe.unwrap();
    let truth = common::truth_at(&kin, true_s);
    (nav, (p[0] - truth[0]).hypot(p[1] - truth[1]))
}

fn with_continuity(tol_ut: Option<f64>) -> NavigatorConfig {
    let mut c = NavigatorConfig::default();
    c.pdr.gap_field_continuity_ut = tol_ut;
    c
}

#[test]
fn a_clock_jump_is_not_walked_when_the_field_is_continuous() {
    let (nav, off_m) = walk(with_continuity(None), true);
    eprintln!("clock jump, option off: {off_m:.2} m off 1 s after it");
    assert_eq!(nav.closed_loop().still_gaps(), 0);
    assert!(off_m > 8.0, "the bridge did not walk on: {off_m:.2} m");
    let (nav, on_m) = walk(with_continuity(Some(3.0)), true);
    eprintln!("clock jump, option on: {on_m:.2} m off 1 s after it");
    assert_eq!(nav.closed_loop().still_gaps(), 1);
    assert!(on_m < 1.0, "the bridge was not undone: {on_m:.2} m");
}

#[test]
fn an_outage_of_both_sensors_while_walking_is_still_bridged() {
    let (_, off_m) = walk(with_continuity(None), false);
    let (nav, on_m) = walk(with_continuity(Some(3.0)), false);
    eprintln!("outage: option off {off_m:.2} m, on {on_m:.2} m off 1 s after it");
    assert_eq!(nav.closed_loop().still_gaps(), 0);
    assert!(
        (on_m - off_m).abs() < 1e-9,
        "the outage changed: {off_m:.2} -> {on_m:.2} m"
    );
}

//! A stand restarts the closed loop's match sequence
//! (`IntegrationConfig::restart_after_stand_s`): a simulated walk of 30 m, a 15 s stand,
//! and 20 m more, on a map whose field is the simulation's. With the restart, the closed
//! loop makes no match attempt until a whole 7 m window has been walked after the stand;
//! without it (0), attempts go on every metre right after the stand, on windows that
//! span it.

mod common;

use fusion::{NavigatorConfig, Solution};
use ins_pdr::PdrInit;
use mag_map::MagMap;
use sim::{Leg, WalkPlan};

const STAND_S: f64 = 15.0;

/// The field of the test, ENU µT: its map features are `[m_h, m_v]` = `[20 + sin(0.3 x),
/// -40 + cos(0.2 y)]`.
fn field_n(p: [f64; 3]) -> [f64; 3] {
    [0.0, 20.0 + (0.3 * p[0]).sin(), -40.0 + (0.2 * p[1]).cos()]
}

/// Closed-loop attempt times, and the instant the walker sets off after the stand.
fn closed_attempts(restart_after_stand_s: f64) -> (Vec<f64>, f64) {
    let plan = WalkPlan {
        start_m: [-40.0, 0.0],
        start_heading_rad: Some(0.0),
        legs: vec![
            Leg::Stand { duration_s: 5.0 },
            Leg::Walk { to_m: [-10.0, 0.0] },
            Leg::Stand {
                duration_s: STAND_S,
            },
            Leg::Walk { to_m: [10.0, 0.0] },
        ],
    };
    let (kin, inputs) = common::simulated_inputs(&plan, &field_n, 3);
    let map = MagMap::from_fn(-60.0, -30.0, 0.1, 901, 601, |x, y| {
        let f = field_n([x, y, 0.0]);
        [f[1] as f32, f[2] as f32]
    })
    .unwrap();
    let mut config = NavigatorConfig::default();
    config.integration.restart_after_stand_s = restart_after_stand_s;
    let init = PdrInit {
        pos_n_m: [-40.0, 0.0, 0.0],
        heading_rad: 0.0,
        roll_pitch_rad: None,
    };
    let nav = common::run_navigator(&map, config, init, &inputs, None);
    // The stand's end: the first instant after it at which the walker moves again.
    let stand_start_s = kin
        .samples
        .iter()
        .find(|s| s.pos_n_m[0] >= -10.0 - 1e-6)
        .map(|s| s.t_s)
        .unwrap();
    let off_s = kin
        .samples
        .iter()
        .find(|s| s.t_s > stand_start_s + 1.0 && s.pos_n_m[0] > -10.0 + 0.05)
        .map(|s| s.t_s)
        .unwrap();
    let attempts = nav
        .events()
        .iter()
        .filter(|e| e.solution == Solution::MmIns)
        .map(|e| e.t_s)
        .collect();
    (attempts, off_s)
}

#[test]
fn a_stand_restarts_the_closed_loop_sequence() {
    let (with, off_s) = closed_attempts(10.0);
    let (without, off_without_s) = closed_attempts(0.0);
    assert_eq!(off_s, off_without_s);
    // Walking speed 1.2-1.4 m/s: 4 s after setting off the walker has done about 5 m,
    // less than one 7 m window.
    let window = |a: &[f64]| a.iter().filter(|&&t| t > off_s && t < off_s + 4.0).count();
    assert!(
        with.iter().any(|&t| t < off_s - STAND_S),
        "the closed loop matched before the stand: {with:?}"
    );
    assert_eq!(
        window(&with),
        0,
        "attempts within 4 s after the stand with the restart: {with:?} (set off at {off_s:.1} s)"
    );
    assert!(
        window(&without) >= 2,
        "without the restart, windows spanning the stand are matched: {without:?} (set off at {off_s:.1} s)"
    );
    assert!(
        with.iter().any(|&t| t > off_s + 4.0),
        "the closed loop matches again after the stand: {with:?}"
    );
}

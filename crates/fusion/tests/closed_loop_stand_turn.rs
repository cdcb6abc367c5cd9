//! The turn-around stand's heading variance in the closed loop only
//! (`IntegrationConfig::closed_loop_stand_turn_sigma_rad`): a simulated walk of 20 m east,
//! a 12 s stand, and 15 m back west. With the option the closed loop's PDR adds the
//! variance at the first step after the stand, while the open-loop PDR (the `ins`
//! solution, and the PDR config the baselines run on) keeps the config's sigma, 0 here.

mod common;

use fusion::NavigatorConfig;
use ins_pdr::PdrInit;
use mag_map::MagMap;
use sim::{Leg, WalkPlan};

fn field_n(p: [f64; 3]) -> [f64; 3] {
    [0.0, 20.0 + (0.3 * p[0]).sin(), -40.0 + (0.2 * p[1]).cos()]
}

/// (closed-loop, open-loop) stand-turn sigmas added, and the open loop's and the closed
/// loop's final INS states.
fn run(closed_sigma_rad: Option<f64>) -> (Vec<f64>, Vec<f64>, [f64; 3], [f64; 3]) {
    let plan = WalkPlan {
        start_m: [-40.0, 0.0],
        start_heading_rad: Some(0.0),
        legs: vec![
            Leg::Stand { duration_s: 5.0 },
            Leg::Walk { to_m: [-20.0, 0.0] },
            Leg::Stand { duration_s: 12.0 },
            Leg::Walk { to_m: [-35.0, 0.0] },
        ],
    };
    let (_, inputs) = common::simulated_inputs(&plan, &field_n, 5);
    let map = MagMap::from_fn(-60.0, -30.0, 0.1, 901, 601, |x, y| {
        let f = field_n([x, y, 0.0]);
        [f[1] as f32, f[2] as f32]
    })
    .unwrap();
    let mut config = NavigatorConfig::default();
    config.pdr.stand_turn_sigma_rad = 0.0;
    config.integration.closed_loop_stand_turn_sigma_rad = closed_sigma_rad;
    let init = PdrInit {
        pos_n_m: [-40.0, 0.0, 0.0],
        heading_rad: 0.0,
        roll_pitch_rad: None,
    };
    let nav = common::run_navigator(&map, config, init, &inputs, None);
    let sigmas = |turns: &[ins_pdr::StandTurn]| turns.iter().map(|t| t.sigma_rad).collect();
    let end = |pdr: &ins_pdr::Pdr| {
        let ins = pdr.ins().unwrap();
        let p = ins.pos_n_m();
        [p[0], p[1], ins.heading_rad()]
    };
    (
        sigmas(nav.closed_loop().stand_turns()),
        sigmas(nav.open_loop().stand_turns()),
        end(nav.open_loop()),
        end(nav.closed_loop()),
    )
}

#[test]
fn the_turn_around_variance_reaches_the_closed_loop_only() {
    let (closed_off, open_off, ins_off, mm_ins_off) = run(None);
    // The turn-around stand is found in both loops, with no variance by default here.
    assert_eq!(closed_off, vec![0.0], "{closed_off:?}");
    assert_eq!(open_off, vec![0.0], "{open_off:?}");
    let (closed_on, open_on, ins_on, mm_ins_on) = run(Some(0.2));
    assert_eq!(closed_on, vec![0.2], "{closed_on:?}");
    assert_eq!(open_on, vec![0.0], "{open_on:?}");
    // The open loop is untouched; the closed loop is not.
    assert_eq!(ins_on, ins_off);
    assert_ne!(mm_ins_on, mm_ins_off);
}

//! The closed loop's gate widened with the distance since the last fix
//! (`IntegrationConfig::gate_growth_per_m`, off by default): one lap of
//! [`common::square_loop`] over [`common::wavy_field_n`] on its exact map, the navigator
//! started 3 m off with a position sigma of 0.2 m and a strict gate (χ² 1), so that the
//! EKF gate refuses the
//! matcher's right matches (gate recovery, refused vote, re-acquisition off) and the
//! start offset stays; with the growth the gate lets a match through once the walker has
//! gone far enough without a fix, and the filter takes it. A cap too small to reach the
//! offset keeps it; with `gate_growth_agree` the first such fix comes later.

mod common;

use fusion::{IntegrationConfig, Navigator, Solution};

/// The walk from 3 m off with `integration`: the navigator and its closed-loop distance
/// from the truth at the end, m.
fn offset_walk(integration: IntegrationConfig) -> (Navigator, f64) {
    let plan = common::square_loop(1);
    let (kin, inputs) = common::simulated_inputs(&plan, &common::wavy_field_n, 7);
    let map = common::map_30m(|x, y| {
        let f = common::wavy_field_n([x, y, 0.0]);
        [f[1], f[2]]
    });
    let mut init = common::square_loop_start(0.0);
    init.pos_n_m[1] += 3.0;
    let nav = common::run_navigator(
        &map,
        common::with_integration(integration),
        init,
        &inputs,
        Some(2.0),
    );
    let end = nav.closed_loop().state().unwrap().pos_n_m;
    let q = common::truth_at(&kin, kin.samples.last().unwrap().t_s);
    (nav, (end[0] - q[0]).hypot(end[1] - q[1]))
}

fn closed_gated(nav: &Navigator) -> usize {
    nav.events()
        .iter()
        .filter(|e| e.solution == Solution::MmIns && e.gated)
        .count()
}

fn first_accepted(nav: &Navigator) -> Option<usize> {
    nav.events()
        .iter()
        .filter(|e| e.solution == Solution::MmIns)
        .position(|e| e.accepted)
}

#[test]
fn the_widened_gate_lets_the_matches_through_only_with_the_option() {
    let base = IntegrationConfig {
        init_position_sigma_m: 0.2,
        gate_mahalanobis2: 1.0,
        gate_recovery_matches: 0,
        refused_vote_matches: 0,
        reacquire_after_rejections: 0,
        coverage_sigma: 0.0,
        axis_hold_sigma_deg: 0.0,
        ..IntegrationConfig::default()
    };
    let (off, err_off) = offset_walk(base);
    let gated = closed_gated(&off);
    assert!(gated > 10, "{gated} gated");
    assert_eq!(common::closed_accepted(&off), 0);
    assert!(err_off > 1.5, "the start offset should stay: {err_off}");

    let grow = IntegrationConfig {
        gate_growth_per_m: 0.3,
        gate_growth_max_m: 4.0,
        ..base
    };
    let (on, err_on) = offset_walk(grow);
    let first = first_accepted(&on).expect("a fix through the widened gate");
    eprintln!(
        "off: {gated} gated, end error {err_off:.2} m; on: {} accepted, first on attempt \
         {first}, {err_on:.2} m",
        common::closed_accepted(&on)
    );
    assert!(err_on < 0.6, "the walker was not found: {err_on}");

    // A cap far below the offset: the gate stays shut.
    let (capped, err_capped) = offset_walk(IntegrationConfig {
        gate_growth_max_m: 0.3,
        ..grow
    });
    assert_eq!(common::closed_accepted(&capped), 0);
    assert!(err_capped > 1.5, "{err_capped}");

    // Three agreeing candidates needed: the first fix comes two attempts later at least.
    let (agree, err_agree) = offset_walk(IntegrationConfig {
        gate_growth_agree: 3,
        ..grow
    });
    let first_agree = first_accepted(&agree).expect("a fix after agreeing candidates");
    assert!(first_agree >= first + 2, "{first_agree} vs {first}");
    assert!(err_agree < 0.6, "{err_agree}");
}

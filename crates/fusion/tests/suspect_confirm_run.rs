//! The run confirmation of a large first match (`IntegrationConfig::suspect_confirm_run`,
//! with `suspect_confirm_span_m`, both off by default): a 26 m straight walk and a turn over
//! [`common::wavy_field_n`] on its exact map, the navigator started 3 m off and 12° off in
//! heading with a wide position sigma, so that the matcher's right first matches are held
//! or gated (correction above `suspect_confirm_m`). The heading error makes their
//! corrections drift by more than `gate_recovery_agree_m` over the span: a single match a
//! span back never confirms, a run of agreeing matches over the span does (a span after
//! the first match), while the defaults take the next window, which shares most of its data.

mod common;

use fusion::{IntegrationConfig, Navigator, Solution};
use sim::{Kinematics, Leg, WalkPlan};

fn offset_walk(integration: IntegrationConfig) -> (Navigator, Kinematics) {
    let plan = WalkPlan {
        start_m: [2.0, 6.0],
        start_heading_rad: None,
        legs: vec![
            Leg::Stand { duration_s: 3.0 },
            Leg::Walk { to_m: [28.0, 6.0] },
            Leg::Walk { to_m: [28.0, 24.0] },
        ],
    };
    let (kin, inputs) = common::simulated_inputs(&plan, &common::wavy_field_n, 7);
    let map = common::map_30m(|x, y| {
        let f = common::wavy_field_n([x, y, 0.0]);
        [f[1], f[2]]
    });
    let mut init = common::square_loop_start(12f64.to_radians());
    init.pos_n_m[0] = 2.0;
    init.pos_n_m[1] += 3.0;
    let nav = common::run_navigator(
        &map,
        common::sessions_1_15(common::with_integration(integration)),
        init,
        &inputs,
        Some(2.0),
    );
    (nav, kin)
}

/// Distance walked along the truth from the start to `t_s`, m.
fn walked_m(kin: &Kinematics, t_s: f64) -> f64 {
    kin.samples
        .windows(2)
        .take_while(|w| w[1].t_s <= t_s)
        .map(|w| (w[1].pos_n_m[0] - w[0].pos_n_m[0]).hypot(w[1].pos_n_m[1] - w[0].pos_n_m[1]))
        .sum()
}

/// Walked distance (m) at the first closed-loop attempt the matcher accepted and at the
/// first fix.
fn first_match_and_fix(nav: &Navigator, kin: &Kinematics) -> (Option<f64>, Option<f64>) {
    let closed = || {
        nav.events()
            .iter()
            .filter(|e| e.solution == Solution::MmIns)
    };
    let first_match = closed()
        .find(|e| e.reject.is_none())
        .map(|e| walked_m(kin, e.t_s));
    let first_fix = closed().find(|e| e.accepted).map(|e| walked_m(kin, e.t_s));
    (first_match, first_fix)
}

#[test]
fn a_run_over_the_span_confirms_a_drifting_first_match() {
    let base = IntegrationConfig {
        init_position_sigma_m: 3.0,
        init_heading_sigma_deg: 15.0,
        coverage_sigma: 0.0,
        axis_hold_sigma_deg: 0.0,
        ..IntegrationConfig::default()
    };
    let span = IntegrationConfig {
        suspect_confirm_span_m: 7.0,
        ..base
    };
    let run = IntegrationConfig {
        suspect_confirm_run: true,
        ..span
    };
    let mut out = Vec::new();
    for (name, ic) in [("defaults", base), ("span", span), ("span + run", run)] {
        let (nav, kin) = offset_walk(ic);
        let (first_match, first_fix) = first_match_and_fix(&nav, &kin);
        let end = nav.closed_loop().state().unwrap().pos_n_m;
        let q = common::truth_at(&kin, kin.samples.last().unwrap().t_s);
        let err = (end[0] - q[0]).hypot(end[1] - q[1]);
        eprintln!("{name}: first match at {first_match:?} m, first fix at {first_fix:?} m walked, end error {err:.2} m");
        out.push((first_match.expect("a first match"), first_fix, err));
    }
    let [(m0, f0, e0), (m1, f1, e1), (m2, f2, e2)] = out[..] else {
        unreachable!()
    };
    // Defaults: the next window confirms.
    let f0 = f0.expect("a first fix by default");
    assert!(
        f0 - m0 < 2.0,
        "default first fix {f0:.1} m, first match {m0:.1} m"
    );
    assert!(e0 < 1.5, "{e0}");
    // The span alone: the drifting corrections never agree across 7 m; no fix before it.
    assert!(f1.is_none_or(|f| f - m1 >= 7.0), "{f1:?}");
    assert!(e1 > 3.0, "the start offset should stay without a fix: {e1}");
    // The run: a fix, a span after the first match, and the offset gone.
    let f2 = f2.expect("a first fix through the run");
    assert!(f2 - m2 >= 7.0, "run fix {f2:.1} m, first match {m2:.1} m");
    assert!(f1.is_none_or(|f| f >= f2), "{f1:?} {f2}");
    assert!(e2 < 1.5, "{e2}");
}

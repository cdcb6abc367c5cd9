//! `IntegrationConfig::match_scale_gain` with `MatcherConfig::estimate_scale`, end to end:
//! a simulated walk over an exact synthetic map with the PDR's step length 6 % short
//! (Weinberg constant × 0.94), and with the right step length. Fed back, the accepted
//! matches' scales lengthen the steps towards the true ones; without the feedback (and
//! without the PDR's own adaptation from fixes) the step scale stays 1.

mod common;

use fusion::{IntegrationConfig, NavigatorConfig, Solution};
use mm_gn::MatcherConfig;

use common::smooth_field as field;

/// The closed loop's step scale at the end of two laps with the Weinberg constant
/// multiplied by `k_factor`, and its accepted matches.
fn run(gain: f64, k_factor: f64) -> (f64, usize) {
    let map = common::map_30m(field);
    let plan = common::square_loop(2);
    let field_n = |p: [f64; 3]| {
        let m = field(p[0], p[1]);
        [0.0, m[0], m[1]]
    };
    let (_, inputs) = common::simulated_inputs(&plan, &field_n, 5);
    let init = common::square_loop_start(0.0);
    let mut config = NavigatorConfig {
        matcher: MatcherConfig {
            estimate_scale: true,
            ..MatcherConfig::default()
        },
        integration: IntegrationConfig {
            match_scale_gain: gain,
            ..IntegrationConfig::default()
        },
        ..NavigatorConfig::default()
    };
    config.pdr.step_scale_gain = 0.0;
    config.pdr.step.weinberg_k *= k_factor;
    let nav = common::run_navigator(&map, config, init, &inputs, Some(2.0));
    let accepted = nav
        .events()
        .iter()
        .filter(|e| e.solution == Solution::MmIns && e.accepted)
        .count();
    (nav.closed_loop().step_scale(), accepted)
}

#[test]
fn matched_scales_lengthen_short_steps() {
    let (off, n_off) = run(0.0, 0.94);
    let (on, n_on) = run(0.3, 0.94);
    assert!(n_off > 20 && n_on > 20, "accepted {n_off} / {n_on}");
    assert_eq!(off, 1.0);
    // The steps were 6 % short: the learnt scale moves most of the way to 1 / 0.94.
    assert!(on > 1.02 && on < 1.12, "step scale {on}");
}

#[test]
fn right_steps_keep_their_scale() {
    let (on, n_on) = run(0.3, 1.0);
    assert!(n_on > 20, "accepted {n_on}");
    assert!((on - 1.0).abs() < 0.02, "step scale {on}");
}

//! Reaching back into the covered area (`IntegrationConfig::reach_back_after`, on by
//! default, 1): a straight 22 m walk east along a corridor (y = 10 m) over
//! [`common::wavy_field_n`], on its exact map covered only within 1 m of the corridor's
//! centre line, the navigator started 4 m north of the truth (beside the corridor). The
//! matcher's coarse search is kept to 2 m, so a sequence placed 4 m off finds no covered
//! placement (`TooFewCoveredPoints`) and the walkable-area constraint and the heading
//! hold are off: without the reach-back nothing is ever matched and the closed loop
//! stays off the corridor; with it, the sequence shifted onto the corridor is matched,
//! confirmed and the walker found. And a walker who really walks 4 m beside the
//! corridor (an unsurveyed parallel one) is not pulled onto it: the corridor's field is
//! not the walk's.

mod common;

use fusion::{IntegrationConfig, Navigator, Solution};
use ins_pdr::PdrInit;
use mag_map::MagMap;
use mm_gn::RejectReason;
use sim::{Leg, WalkPlan};

/// The corridor's centre line, m.
const CORRIDOR_Y_M: f64 = 10.0;

/// The navigator after the walk along `walk_y_m` (the corridor's centre line or beside
/// it), started at `start_y_m`, and the distance of its closed-loop position from the
/// truth at the end, m.
fn walk(reach_back_after: usize, walk_y_m: f64, start_y_m: f64) -> (Navigator, f64) {
    walk_with(reach_back_after, 0.0, walk_y_m, start_y_m)
}

/// [`walk`] with `IntegrationConfig::reach_back_confirm_span_m` `span_m`.
fn walk_with(
    reach_back_after: usize,
    span_m: f64,
    walk_y_m: f64,
    start_y_m: f64,
) -> (Navigator, f64) {
    let plan = WalkPlan {
        start_m: [3.0, walk_y_m],
        start_heading_rad: Some(0.0),
        legs: vec![
            Leg::Stand { duration_s: 3.0 },
            Leg::Walk {
                to_m: [25.0, walk_y_m],
            },
        ],
    };
    let (kin, inputs) = common::simulated_inputs(&plan, &common::wavy_field_n, 3);
    let mut map: MagMap = common::map_30m(|x, y| {
        let f = common::wavy_field_n([x, y, 0.0]);
        [f[1], f[2]]
    });
    for j in 0..map.height() {
        for i in 0..map.width() {
            let (_, y) = map.node_position(i, j);
            if (y - CORRIDOR_Y_M).abs() > 1.0 {
                map.set_node(i, j, [0.0, 0.0], mag_map::SUPPORT_UNCOVERED);
            }
        }
    }
    let mut config = common::with_integration(IntegrationConfig {
        reach_back_after,
        reach_back_confirm_span_m: span_m,
        coverage_sigma: 0.0,
        axis_hold_sigma_deg: 0.0,
        ..IntegrationConfig::default()
    });
    config.matcher.max_search_radius_m = 2.0;
    let init = PdrInit {
        pos_n_m: [3.0, start_y_m, 0.0],
        heading_rad: 0.0,
        roll_pitch_rad: None,
    };
    let nav = common::run_navigator(&map, config, init, &inputs, Some(2.0));
    let end = nav.closed_loop().state().unwrap().pos_n_m;
    let t_end = kin.samples.last().unwrap().t_s;
    let q = common::truth_at(&kin, t_end);
    (nav, (end[0] - q[0]).hypot(end[1] - q[1]))
}

#[test]
fn a_sequence_placed_beside_the_covered_area_is_reached_back_for() {
    let (off, err_off) = walk(0, CORRIDOR_Y_M, CORRIDOR_Y_M + 4.0);
    let closed_off: Vec<_> = off
        .events()
        .iter()
        .filter(|e| e.solution == Solution::MmIns)
        .collect();
    assert!(closed_off.len() > 10, "{} attempts", closed_off.len());
    assert!(
        closed_off.iter().all(|e| !e.accepted),
        "matched off the map"
    );
    assert!(closed_off
        .iter()
        .all(|e| e.reject == Some(RejectReason::TooFewCoveredPoints)));
    assert_eq!(off.aids().reach_back_searches, 0);
    let (on, err_on) = walk(2, CORRIDOR_Y_M, CORRIDOR_Y_M + 4.0);
    let aids = on.aids();
    eprintln!(
        "end error {err_off:.2} m without, {err_on:.2} m with the reach-back ({} searches, {} fixes)",
        aids.reach_back_searches, aids.reach_back_fixes
    );
    assert!(err_off > 3.0, "the start offset should stay: {err_off}");
    assert!(aids.reach_back_searches >= 2);
    assert!(aids.reach_back_fixes >= 1);
    // A fix needs two agreeing searches, after two `TooFewCoveredPoints` in a row.
    let first_fix = on
        .events()
        .iter()
        .filter(|e| e.solution == Solution::MmIns)
        .position(|e| e.accepted)
        .unwrap();
    assert!(first_fix >= 2, "fixed on attempt {first_fix}");
    assert!(err_on < 1.0, "the walker was not found: {err_on}");
}

#[test]
fn a_walker_truly_beside_the_covered_area_is_not_pulled_onto_it() {
    // The same walk 4 m north of the corridor, the navigator started right: every
    // reach-back tries the sequence on the corridor, where the field is another one.
    let (nav, err) = walk(1, CORRIDOR_Y_M + 4.0, CORRIDOR_Y_M + 4.0);
    let aids = nav.aids();
    eprintln!(
        "end error {err:.2} m ({} searches, {} fixes)",
        aids.reach_back_searches, aids.reach_back_fixes
    );
    // Every attempt is `TooFewCoveredPoints`: the first `reacquire_every_after` (5)
    // search, then every `reacquire_every`-th (4).
    let closed = nav
        .events()
        .iter()
        .filter(|e| e.solution == Solution::MmIns)
        .count();
    assert!(closed > 12, "{closed} attempts");
    assert_eq!(
        aids.reach_back_searches as usize,
        5 + (closed - 5) / 4,
        "{aids:?}"
    );
    assert_eq!(aids.reach_back_fixes, 0);
    assert!(nav
        .events()
        .iter()
        .all(|e| !e.accepted || e.solution != Solution::MmIns));
    assert!(err < 1.5, "{err}");
}

#[test]
fn the_far_confirmation_keeps_a_reach_back_the_gate_would_refuse_once_far_enough() {
    // The start 4 m off with the start's covariance: the span's far confirmation (or the
    // gate) still lets the reach-back find the walker along the 22 m corridor.
    let (nav, err) = walk_with(2, 7.0, CORRIDOR_Y_M, CORRIDOR_Y_M + 4.0);
    let aids = nav.aids();
    eprintln!(
        "span 7 m: end error {err:.2} m ({} searches, {} fixes)",
        aids.reach_back_searches, aids.reach_back_fixes
    );
    assert!(aids.reach_back_fixes >= 1);
    assert!(err < 1.0, "the walker was not found: {err}");
}

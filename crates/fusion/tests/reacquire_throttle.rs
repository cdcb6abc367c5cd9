//! The re-acquisition throttle (`IntegrationConfig::reacquire_every`) in the navigator: a
//! simulated straight walk on a map with no gradient, where every closed-loop match is
//! rejected, so the walker is lost from the 11th attempt on. With the search on every
//! attempt it runs on each of them; throttled, on the first `reacquire_every_after` and
//! then on every `reacquire_every`-th.

mod common;

use fusion::{IntegrationConfig, Solution};
use ins_pdr::PdrInit;
use mag_map::MagMap;
use sim::{Leg, WalkPlan};

/// (closed-loop attempts, re-acquisition searches) over a 50 m walk.
fn lost_walk(integration: IntegrationConfig) -> (usize, u64) {
    let field_n = |_: [f64; 3]| [0.0, 20.0, -40.0];
    let plan = WalkPlan {
        start_m: [-25.0, 0.0],
        start_heading_rad: Some(0.0),
        legs: vec![
            Leg::Stand { duration_s: 3.0 },
            Leg::Walk { to_m: [25.0, 0.0] },
        ],
    };
    let map = MagMap::from_fn(-40.0, -20.0, 0.5, 161, 81, |_, _| [20.0, -40.0]).unwrap();
    let init = PdrInit {
        pos_n_m: [-25.0, 0.0, 0.0],
        heading_rad: 0.0,
        roll_pitch_rad: None,
    };
    let config = common::with_integration(integration);
    let (_, inputs) = common::simulated_inputs(&plan, &field_n, 2);
    let nav = common::run_navigator(&map, config, init, &inputs, Some(2.0));
    let closed: Vec<_> = nav
        .events()
        .iter()
        .filter(|e| e.solution == Solution::MmIns)
        .collect();
    assert!(closed.iter().all(|e| !e.accepted), "a flat map matched");
    (closed.len(), nav.reacquire_searches())
}

#[test]
fn a_lost_walker_is_searched_for_on_every_kth_attempt() {
    let every = IntegrationConfig {
        reacquire_every: 1,
        ..IntegrationConfig::default()
    };
    let (attempts, searches) = lost_walk(every);
    assert!(attempts > 30, "{attempts} attempts");
    let after = every.reacquire_after_rejections;
    let due = attempts - after;
    assert_eq!(searches as usize, due);
    let throttled = IntegrationConfig::default();
    assert_eq!(
        (throttled.reacquire_every, throttled.reacquire_every_after),
        (4, 5)
    );
    let (attempts_t, searches_t) = lost_walk(throttled);
    assert_eq!(attempts_t, attempts, "the plain attempts are not throttled");
    eprintln!("{attempts} attempts, {searches} searches, throttled {searches_t}");
    assert_eq!(searches_t as usize, 5 + (due - 5) / 4);
}

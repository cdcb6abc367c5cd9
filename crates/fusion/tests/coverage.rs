//! Survey coverage as a walkable-area constraint (`IntegrationConfig::coverage_sigma`, on by default):
//! two laps of a 14 m square on a map that is covered only within 1 m of the square's
//! sides and carries a flat field (no match can be accepted), started with the heading
//! 15° off. Without the constraint the closed loop wanders off the square; with it, the
//! position is pulled back towards the covered band.

mod common;

use fusion::{IntegrationConfig, Navigator};

/// The navigator after the walk, and the largest distance of its closed-loop position
/// from the square over the second lap.
fn walk(coverage_sigma: f64) -> (Navigator, f64) {
    let field_n = |_: [f64; 3]| [0.0, 20.0, -40.0];
    let plan = common::square_loop(2);
    let (_, inputs) = common::simulated_inputs(&plan, &field_n, 9);
    let map = common::flat_band_map(1.0);
    // The axis hold would also keep this square walk on its sides: off, to see the
    // constraint alone.
    let config = common::with_integration(IntegrationConfig {
        coverage_sigma,
        axis_hold_sigma_deg: 0.0,
        ..IntegrationConfig::default()
    });
    let init = common::square_loop_start(15f64.to_radians());
    let mut nav = Navigator::new(&map, config, init).unwrap();
    let mut worst = 0.0f64;
    let half = inputs.len() / 2;
    for (k, input) in inputs.iter().enumerate() {
        nav.push(input).unwrap();
        if k > half {
            if let Some(s) = nav.closed_loop().state() {
                worst = worst.max(common::off_square_m([s.pos_n_m[0], s.pos_n_m[1]]));
            }
        }
    }
    assert!(
        nav.events().iter().all(|e| !e.accepted),
        "a flat map matched"
    );
    (nav, worst)
}

#[test]
fn the_coverage_constraint_keeps_a_drifting_walker_near_the_surveyed_band() {
    let (off, worst_off) = walk(0.0);
    assert_eq!(off.coverage_updates(), 0);
    let (on, worst_on) = walk(1.0);
    eprintln!(
        "second lap, farthest from the square: {worst_off:.2} m without, {worst_on:.2} m with ({} updates)",
        on.coverage_updates()
    );
    assert!(
        worst_off > 2.5,
        "the 15° heading error should take the walker off: {worst_off}"
    );
    assert!(
        on.coverage_updates() > 5,
        "{} updates",
        on.coverage_updates()
    );
    assert!(worst_on < 0.6 * worst_off, "{worst_on} vs {worst_off}");
}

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

/// The square walk, started on its heading, on a map covered only by a band 3-4.5 m inside
/// the square (a surveyed corridor next to the unsurveyed one walked), with the
/// constraint released after `release_after` updates in a row; the navigator and the
/// mean distance of its closed-loop position from the square over the walk.
fn walk_beside_the_survey(release_after: usize) -> (Navigator, f64) {
    let field_n = |_: [f64; 3]| [0.0, 20.0, -40.0];
    let plan = common::square_loop(1);
    let (_, inputs) = common::simulated_inputs(&plan, &field_n, 9);
    let mut map = common::map_30m(|_, _| [20.0, -40.0]);
    let inside = |x: f64, y: f64| x > 8.0 && x < 22.0 && y > 6.0 && y < 20.0;
    for j in 0..map.height() {
        for i in 0..map.width() {
            let (x, y) = map.node_position(i, j);
            let d = common::off_square_m([x, y]);
            if !(inside(x, y) && (3.0..=4.5).contains(&d)) {
                map.set_node(i, j, [0.0, 0.0], mag_map::SUPPORT_UNCOVERED);
            }
        }
    }
    let config = common::with_integration(IntegrationConfig {
        coverage_release_after: release_after,
        axis_hold_sigma_deg: 0.0,
        ..IntegrationConfig::default()
    });
    let mut nav = Navigator::new(&map, config, common::square_loop_start(0.0)).unwrap();
    let (mut sum, mut n) = (0.0, 0usize);
    for input in &inputs {
        nav.push(input).unwrap();
        if let Some(s) = nav.closed_loop().state() {
            sum += common::off_square_m([s.pos_n_m[0], s.pos_n_m[1]]);
            n += 1;
        }
    }
    (nav, sum / n as f64)
}

#[test]
fn a_walker_who_stays_off_the_covered_area_is_released_by_the_constraint() {
    let (held, off_held) = walk_beside_the_survey(0);
    let (released, off_released) = walk_beside_the_survey(3);
    eprintln!(
        "mean distance from the walked square: {off_held:.2} m held ({} updates), {off_released:.2} m released after 3 ({} updates)",
        held.coverage_updates(),
        released.coverage_updates()
    );
    assert!(
        held.coverage_updates() > 10,
        "{} updates",
        held.coverage_updates()
    );
    assert!(
        off_held > 1.0,
        "held, the track is pulled towards the band: {off_held}"
    );
    // Released after 3 in a row; a later run needs the track back on the band first.
    assert!(
        released.coverage_updates() <= 10,
        "{} updates",
        released.coverage_updates()
    );
    assert!(
        off_released < 0.5 * off_held,
        "{off_released} vs {off_held}"
    );
}

/// One lap of the square started `heading_deg` off, on a flat map covered within 1 m of
/// the square's sides and, with `decoy`, by a band 3.5-5 m outside its first side (y 1-2.5
/// m, never walked), with `coverage_max_jump_m`; the navigator and its closed-loop
/// position at the end.
fn walk_past_a_decoy(heading_deg: f64, decoy: bool, max_jump_m: f64) -> (Navigator, [f64; 2]) {
    let field_n = |_: [f64; 3]| [0.0, 20.0, -40.0];
    let plan = common::square_loop(1);
    let (_, inputs) = common::simulated_inputs(&plan, &field_n, 9);
    let mut map = common::map_30m(|_, _| [20.0, -40.0]);
    for j in 0..map.height() {
        for i in 0..map.width() {
            let (x, y) = map.node_position(i, j);
            let on_decoy = decoy && (6.0..=24.0).contains(&x) && (1.0..=2.5).contains(&y);
            if common::off_square_m([x, y]) > 1.0 && !on_decoy {
                map.set_node(i, j, [0.0, 0.0], mag_map::SUPPORT_UNCOVERED);
            }
        }
    }
    let config = common::with_integration(IntegrationConfig {
        coverage_max_jump_m: max_jump_m,
        axis_hold_sigma_deg: 0.0,
        ..IntegrationConfig::default()
    });
    let init = common::square_loop_start(heading_deg.to_radians());
    let mut nav = Navigator::new(&map, config, init).unwrap();
    for input in &inputs {
        nav.push(input).unwrap();
    }
    let s = nav.closed_loop().state().unwrap();
    (nav, [s.pos_n_m[0], s.pos_n_m[1]])
}

#[test]
fn a_track_drifting_across_a_gap_is_not_pulled_to_its_far_side() {
    // On the band alone the nearest covered node never jumps: the option changes nothing.
    let (a, end_a) = walk_past_a_decoy(-15.0, false, 0.0);
    let (b, end_b) = walk_past_a_decoy(-15.0, false, 2.0);
    assert_eq!(a.coverage_updates(), b.coverage_updates());
    assert_eq!(end_a, end_b);
    // Drifting south off the first side, the track comes nearer the decoy than the band:
    // the nearest node jumps 1.5+ m across the gap, and those updates are skipped.
    let (c, _) = walk_past_a_decoy(-20.0, true, 0.0);
    let (d, _) = walk_past_a_decoy(-20.0, true, 1.0);
    eprintln!(
        "coverage updates: {} / {} on the band alone, {} nearest node / {} with the jump check past the decoy",
        a.coverage_updates(),
        b.coverage_updates(),
        c.coverage_updates(),
        d.coverage_updates()
    );
    assert!(
        d.coverage_updates() < c.coverage_updates(),
        "{} vs {}",
        d.coverage_updates(),
        c.coverage_updates()
    );
}

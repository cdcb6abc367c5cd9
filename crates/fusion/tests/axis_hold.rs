//! Heading hold on the building's dominant axis (`IntegrationConfig::axis_hold_sigma_deg`,
//! on by default; here with the corridor test off, the square's band being narrow anyway): two laps of a 14 m square, axis-aligned, on a map covered only within
//! 1 m of the square's sides (so its coverage axis is 0°) and carrying a flat field (no
//! match is ever accepted), started with the heading 15° off and the walkable-area
//! constraint off. Without the hold the closed loop's track stays turned by the start's
//! error; with it, straight stretches are turned back onto the square's directions.

mod common;

use fusion::{IntegrationConfig, Navigator};

/// The navigator after the walk with `integration` on a map covered within `band_m` of
/// the square's sides (and matching switched off unless `matching`), and the median over the second lap
/// of the closed loop's heading offset from the nearest of the square's directions,
/// degrees (the turns at the corners are a small part of the lap).
fn walk(integration: IntegrationConfig, band_m: f64, matching: bool) -> (Navigator, f64) {
    let field_n = |_: [f64; 3]| [0.0, 20.0, -40.0];
    let plan = common::square_loop(2);
    let (_, inputs) = common::simulated_inputs(&plan, &field_n, 9);
    let map = common::flat_band_map(band_m);
    let axis = map.coverage_axis().unwrap();
    let err_deg = (axis.axis_rad.to_degrees() + 45.0).rem_euclid(90.0) - 45.0;
    assert!(err_deg.abs() < 1.0, "coverage axis {err_deg}°");
    let config = common::with_integration(IntegrationConfig {
        coverage_sigma: 0.0,
        ..integration
    });
    let init = common::square_loop_start(15f64.to_radians());
    let mut nav = Navigator::new(&map, config, init).unwrap();
    nav.set_matching(matching);
    let mut offsets_deg = Vec::new();
    let half = inputs.len() / 2;
    for (k, input) in inputs.iter().enumerate() {
        nav.push(input).unwrap();
        if k > half {
            if let Some(s) = nav.closed_loop().state() {
                let h = s.heading_rad.to_degrees();
                offsets_deg.push(((h + 45.0).rem_euclid(90.0) - 45.0).abs());
            }
        }
    }
    offsets_deg.sort_by(f64::total_cmp);
    let median = offsets_deg[offsets_deg.len() / 2];
    assert!(
        nav.events().iter().all(|e| !e.accepted),
        "a flat map matched"
    );
    (nav, median)
}

/// The hold at its defaults.
fn on() -> IntegrationConfig {
    IntegrationConfig::default()
}

#[test]
fn the_axis_hold_turns_a_drifting_walker_back_onto_the_corridors() {
    let off = IntegrationConfig {
        axis_hold_sigma_deg: 0.0,
        ..IntegrationConfig::default()
    };
    let (nav_off, worst_off) = walk(off, 1.0, true);
    assert_eq!(nav_off.axis_hold_updates(), 0);
    let (nav_on, worst_on) = walk(on(), 1.0, true);
    eprintln!(
        "second lap, median heading offset from the square's directions: {worst_off:.2}° without, {worst_on:.2}° with ({} updates)",
        nav_on.axis_hold_updates()
    );
    assert!(
        worst_off > 10.0,
        "the 15° start error should stay: {worst_off}"
    );
    assert!(
        nav_on.axis_hold_updates() > 10,
        "{} updates",
        nav_on.axis_hold_updates()
    );
    assert!(worst_on < 0.4 * worst_off, "{worst_on}° vs {worst_off}°");
    // On a map covered everywhere the walker is in an open area, not a corridor: no
    // hold (with the building's axis, unless the corridor test is off; with the local
    // axes, which see no edge there, not even then).
    let (open, _) = walk(on(), 30.0, true);
    assert_eq!(open.axis_hold_updates(), 0);
    let anywhere = IntegrationConfig {
        axis_hold_max_width_m: 0.0,
        ..on()
    };
    let (open_local, _) = walk(anywhere, 30.0, true);
    assert_eq!(open_local.axis_hold_updates(), 0);
    let anywhere_global = IntegrationConfig {
        axis_local_radius_m: 0.0,
        ..anywhere
    };
    let (open_anywhere, _) = walk(anywhere_global, 30.0, true);
    assert!(open_anywhere.axis_hold_updates() > 10);
    // The building's axis alone (no local axes) holds the band walk too.
    let global = IntegrationConfig {
        axis_local_radius_m: 0.0,
        ..on()
    };
    let (nav_global, worst_global) = walk(global, 1.0, true);
    assert!(nav_global.axis_hold_updates() > 10);
    assert!(
        worst_global < 0.4 * worst_off,
        "{worst_global}° vs {worst_off}°"
    );
    // Before the start (matching off, as `fusion::run` does until the first truth
    // instant) the pose is not known: no hold.
    let (before_start, _) = walk(on(), 1.0, false);
    assert_eq!(before_start.axis_hold_updates(), 0);
}

#[test]
fn an_axis_outside_the_capture_changes_nothing() {
    // The square's sides are 45° off an axis of 45°: never within the 25° capture (an
    // explicit axis also turns the local axes off).
    let at_45 = IntegrationConfig {
        axis_deg: Some(45.0),
        ..on()
    };
    let (nav, worst) = walk(at_45, 1.0, true);
    assert_eq!(nav.axis_hold_updates(), 0);
    let off = IntegrationConfig {
        axis_hold_sigma_deg: 0.0,
        ..IntegrationConfig::default()
    };
    let (_, worst_off) = walk(off, 1.0, true);
    assert_eq!(worst, worst_off);
}

/// The closed loop's heading sigma, degrees, at every IMU epoch of [`walk`]'s square
/// (matching on, the walkable-area constraint off, a flat map: no fix), and the hold's
/// updates.
fn heading_sigmas(integration: IntegrationConfig) -> (Vec<f64>, u64) {
    let field_n = |_: [f64; 3]| [0.0, 20.0, -40.0];
    let plan = common::square_loop(2);
    let (_, inputs) = common::simulated_inputs(&plan, &field_n, 9);
    let map = common::flat_band_map(1.0);
    let mut config = common::with_integration(IntegrationConfig {
        coverage_sigma: 0.0,
        ..integration
    });
    // The constant step design: with the stride's transition the step updates also
    // observe the gyro bias (`F[ATT,BG]`), and through it a little heading (the sigma
    // then dips to 0.95 of the hold's floor), so the floor would no longer be the
    // hold's alone.
    config.pdr.step_update_transition = false;
    let init = common::square_loop_start(15f64.to_radians());
    let mut nav = Navigator::new(&map, config, init).unwrap();
    nav.set_matching(true);
    let mut sd = Vec::new();
    for input in &inputs {
        nav.push(input).unwrap();
        if let Some(s) = nav.closed_loop().state() {
            sd.push(s.heading_var_rad2.max(0.0).sqrt().to_degrees());
        }
    }
    (sd, nav.axis_hold_updates())
}

#[test]
fn counted_once_the_axis_hold_does_not_shrink_the_heading_sigma_below_its_own() {
    use fusion::AxisHoldCount;
    // A 1° hold: the square's own heading sigma (about 1-4° after the start's stand)
    // is above it for most of the walk.
    let sigma_deg = 1.0;
    let with = |count| IntegrationConfig {
        axis_hold_sigma_deg: sigma_deg,
        axis_hold_count: count,
        ..on()
    };
    let (off, _) = heading_sigmas(IntegrationConfig {
        axis_hold_sigma_deg: 0.0,
        ..on()
    });
    // The lowest ratio of a run's sigma to the bound at the same epoch: the hold's own
    // sigma, or the sigma without the hold where that is lower (the start's stand).
    let worst = |v: &[f64], bound_deg: f64| {
        v.iter()
            .zip(&off)
            .map(|(s, o)| s / o.min(bound_deg))
            .fold(f64::INFINITY, f64::min)
    };
    let (step, n_step) = heading_sigmas(with(AxisHoldCount::Step));
    let (floor, n_floor) = heading_sigmas(with(AxisHoldCount::Floor));
    let (run, n_run) = heading_sigmas(with(AxisHoldCount::Run));
    let (sqrt, n_sqrt) = heading_sigmas(with(AxisHoldCount::Sqrt));
    assert!(
        n_step > 10 && n_floor > 10 && n_run > 10 && n_sqrt > 10,
        "updates {n_step} {n_floor} {n_run} {n_sqrt}"
    );
    assert_eq!(off.len(), step.len());
    // Every step an independent observation: the sigma falls far below the hold's.
    let w_step = worst(&step, sigma_deg);
    assert!(w_step < 0.5, "step: {w_step}");
    // Never below the hold's own sigma (a hundredth for the propagation between the
    // variance read and the update).
    let w_floor = worst(&floor, sigma_deg);
    assert!(w_floor > 0.99, "floor: {w_floor}");
    // One observation per run (8 straight sides on two laps, each at most halving the
    // variance at its start): below the hold's sigma, above the steps' (0.53 against
    // 0.28 of the bound; the floor 0.999).
    let w_run = worst(&run, sigma_deg);
    assert!(
        w_run < 1.0 && w_run > w_step,
        "run: {w_run} vs step {w_step}"
    );
    let w_sqrt = worst(&sqrt, sigma_deg);
    assert!(w_sqrt > w_step, "sqrt: {w_sqrt} vs step {w_step}");
}

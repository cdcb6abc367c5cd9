//! Tracking with the paper's matcher (`IntegrationConfig::tracking_after_accepted`): a
//! simulated walk of two laps of a 14 m square on a map whose field is the simulation's.
//! Off (the default) every closed-loop attempt uses the searching matcher; with 3, exactly
//! the attempts that follow three accepted ones in a row use the paper's matcher, and the
//! track stays as close to the truth as with the search.

mod common;

use fusion::{IntegrationConfig, Navigator, Solution};

/// The navigator after the walk, and the RMS horizontal error of its closed-loop outputs.
fn walk(tracking_after_accepted: usize) -> (Navigator, f64) {
    walk_with(IntegrationConfig {
        tracking_after_accepted,
        ..IntegrationConfig::default()
    })
}

/// [`walk`] with any closed-loop settings.
fn walk_with(ic: IntegrationConfig) -> (Navigator, f64) {
    let plan = common::square_loop(2);
    let (kin, inputs) = common::simulated_inputs(&plan, &common::wavy_field_n, 5);
    let map = common::map_30m(|x, y| {
        let f = common::wavy_field_n([x, y, 0.0]);
        [f[1], f[2]]
    });
    let config = common::with_integration(ic);
    let init = common::square_loop_start(0.0);
    let nav = common::run_navigator(&map, config, init, &inputs, Some(2.0));
    let truth = |t_s: f64| common::truth_at(&kin, t_s);
    let mut sum2 = 0.0;
    let mut n = 0usize;
    for e in nav
        .events()
        .iter()
        .filter(|e| e.solution == Solution::MmIns)
    {
        let q = truth(e.t_s);
        sum2 += (e.predicted_m[0] - q[0]).powi(2) + (e.predicted_m[1] - q[1]).powi(2);
        n += 1;
    }
    assert!(n > 30, "{n} closed-loop attempts");
    (nav, (sum2 / n as f64).sqrt())
}

#[test]
fn the_paper_matcher_runs_after_accepted_runs_only_and_tracks_as_well() {
    let (off, rms_off) = walk(0);
    assert_eq!(off.tracking_attempts(), 0);
    let (on, rms_on) = walk(3);
    let closed: Vec<bool> = on
        .events()
        .iter()
        .filter(|e| e.solution == Solution::MmIns)
        .map(|e| e.accepted)
        .collect();
    // An attempt follows three accepted ones in a row.
    let after_runs = (3..closed.len())
        .filter(|&k| closed[k - 3..k].iter().all(|&a| a))
        .count();
    eprintln!(
        "{} attempts, {} with the paper's matcher; RMS of the predicted newest point {rms_off:.3} m (search) / {rms_on:.3} m (tracking)",
        closed.len(),
        on.tracking_attempts()
    );
    assert!(
        after_runs > closed.len() / 2,
        "{after_runs} of {}",
        closed.len()
    );
    assert_eq!(on.tracking_attempts() as usize, after_runs);
    assert!(rms_on <= 1.25 * rms_off + 0.05, "{rms_on} vs {rms_off}");
}

/// `IntegrationConfig::tracking_max_correction_m`: tracking only while the newest accepted
/// fix corrected the position by at most this. A bound no correction meets leaves every
/// attempt to the search; one every correction meets changes nothing.
#[test]
fn tracking_waits_for_a_fix_within_the_correction_bound() {
    let base = IntegrationConfig {
        tracking_after_accepted: 1,
        ..IntegrationConfig::default()
    };
    let (plain, rms_plain) = walk_with(base);
    assert!(
        plain.tracking_attempts() > 10,
        "{}",
        plain.tracking_attempts()
    );
    let (loose, rms_loose) = walk_with(IntegrationConfig {
        tracking_max_correction_m: 1e6,
        ..base
    });
    assert_eq!(loose.tracking_attempts(), plain.tracking_attempts());
    assert_eq!(rms_loose.to_bits(), rms_plain.to_bits());
    let (tight, _) = walk_with(IntegrationConfig {
        tracking_max_correction_m: 1e-9,
        ..base
    });
    assert_eq!(tight.tracking_attempts(), 0);
}

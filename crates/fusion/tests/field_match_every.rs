//! Fewer match attempts while field-locked (`IntegrationConfig::field_match_every`): a
//! simulated walk of two laps of a 14 m square on a map whose field is the simulation's,
//! with a step length 8 % off the PDR's model. With 3, only every third trigger of a
//! locked run (the last three closed-loop matches accepted) makes an attempt: two
//! triggers are skipped for each locked attempt, the walk's triggers stay the same, and
//! the field updates keep the track about as close to the truth. With a limit on the
//! last accepted match's correction (`field_match_max_correction_m`) fewer are skipped.

mod common;

use fusion::{IntegrationConfig, Navigator, Solution};

/// The field of the test, ENU µT (features `[m_h, m_v]` vary on a 2-5 m scale).
fn field_n(p: [f64; 3]) -> [f64; 3] {
    let (x, y) = (p[0], p[1]);
    [
        0.0,
        22.0 + 4.0 * (0.9 * x).sin() + 3.0 * (0.7 * y + 0.4 * x).cos(),
        -40.0 + 5.0 * (0.6 * y).sin() * (0.5 * x).cos(),
    ]
}

/// The navigator after the walk, and the RMS horizontal error of its closed-loop
/// outputs after the first accepted match, m.
fn walk(field_match_every: usize, field_match_max_correction_m: f64) -> (Navigator, f64) {
    let plan = common::square_loop(2);
    let (kin, inputs) = common::simulated_inputs(&plan, &field_n, 5);
    let map = common::map_30m(|x, y| {
        let f = field_n([x, y, 0.0]);
        [f[1], f[2]]
    });
    let mut config = common::with_integration(IntegrationConfig {
        field_match_every,
        field_match_max_correction_m,
        ..IntegrationConfig::default()
    });
    // The walker's strides are 8 % longer than the PDR's step-length model says.
    config.pdr.step.weinberg_k *= 0.92;
    let init = common::square_loop_start(0.0);
    let truth = |t_s: f64| common::truth_at(&kin, t_s);
    let mut nav = Navigator::new(&map, config, init).unwrap();
    nav.set_matching(false);
    let (mut sum2, mut n, mut started) = (0.0, 0usize, false);
    for input in &inputs {
        if !started && input.t_s() >= 2.0 {
            nav.reset_pose(init.pos_n_m, init.heading_rad).unwrap();
            nav.set_matching(true);
            started = true;
        }
        let out = nav.push(input).unwrap();
        let first_fix = nav
            .events()
            .iter()
            .any(|e| e.solution == Solution::MmIns && e.accepted);
        if let (Some(o), true) = (out, first_fix) {
            let q = truth(o.t_s);
            sum2 += (o.mm_ins_m[0] - q[0]).powi(2) + (o.mm_ins_m[1] - q[1]).powi(2);
            n += 1;
        }
    }
    assert!(n > 1000, "{n} outputs after the first fix");
    (nav, (sum2 / n as f64).sqrt())
}

/// Closed-loop acceptance flags, in order.
fn closed(nav: &Navigator) -> Vec<bool> {
    nav.events()
        .iter()
        .filter(|e| e.solution == Solution::MmIns)
        .map(|e| e.accepted)
        .collect()
}

#[test]
fn locked_runs_attempt_every_third_trigger_and_track_as_well() {
    let (every, rms_every) = walk(1, 0.0);
    assert_eq!(every.field_skipped_attempts(), 0);
    assert_eq!(every.aids().field_skipped_attempts, 0);
    let (third, rms_third) = walk(3, 0.0);
    let (a1, a3) = (closed(&every), closed(&third));
    let after = IntegrationConfig::default().field_after_accepted;
    // Attempts made while locked: those after `after` accepted ones in a row.
    let locked = (after..a3.len())
        .filter(|&k| a3[k - after..k].iter().all(|&a| a))
        .count() as u64;
    let skipped = third.field_skipped_attempts();
    eprintln!(
        "attempts {} (every trigger) / {} (every 3rd while locked: {locked} locked, {skipped} skipped); RMS {rms_every:.3} / {rms_third:.3} m",
        a1.len(),
        a3.len()
    );
    assert_eq!(third.aids().field_skipped_attempts, skipped);
    assert!(locked > 5, "{locked} locked attempts");
    // A locked run ends at an attempt (a rejection), so it skips two triggers per
    // attempt; only the run the walk ends in may have skipped one or two more.
    assert!(
        skipped >= 2 * locked && skipped <= 2 * locked + 2,
        "{skipped} skipped, {locked} locked attempts"
    );
    // The same triggers: the skipped ones are the attempts saved.
    let triggers = a3.len() as u64 + skipped;
    assert!(
        triggers.abs_diff(a1.len() as u64) <= 3,
        "{triggers} triggers vs {} attempts",
        a1.len()
    );
    assert!(
        a3.len() * 2 < a1.len(),
        "{} vs {} attempts",
        a3.len(),
        a1.len()
    );
    assert!(
        rms_third <= 1.25 * rms_every + 0.05,
        "{rms_third:.3} vs {rms_every:.3}"
    );
}

#[test]
fn a_correction_limit_skips_only_after_small_corrections() {
    let (free, _) = walk(3, 0.0);
    let (limited, rms_limited) = walk(3, 0.1);
    let (none, _) = walk(3, 1e-9);
    eprintln!(
        "skipped: no limit {}, 0.1 m {}, 1e-9 m {}; RMS with 0.1 m {rms_limited:.3} m",
        free.field_skipped_attempts(),
        limited.field_skipped_attempts(),
        none.field_skipped_attempts()
    );
    // No accepted match corrects the filter by less than a nanometre.
    assert_eq!(none.field_skipped_attempts(), 0);
    assert!(limited.field_skipped_attempts() > 0);
    assert!(limited.field_skipped_attempts() < free.field_skipped_attempts());
    assert!(rms_limited < 0.5, "{rms_limited:.3}");
}

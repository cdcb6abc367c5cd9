//! Fewer match attempts while field-locked (`IntegrationConfig::field_match_every`): a
//! simulated walk of two laps of a 14 m square on a map whose field is the simulation's,
//! with a step length 8 % off the PDR's model. With 3, only every third trigger of a
//! locked run (the last three closed-loop matches accepted) makes an attempt: two
//! triggers are skipped for each locked attempt, the walk's triggers stay the same, and
//! the field updates keep the track about as close to the truth. With a limit on the
//! last accepted match's correction (`field_match_max_correction_m`) fewer are skipped.

mod common;

use fusion::{IntegrationConfig, Navigator, Solution};

/// The navigator after the walk, and the RMS horizontal error of its closed-loop
/// outputs after the first accepted match, m.
fn walk(field_match_every: usize, field_match_max_correction_m: f64) -> (Navigator, f64) {
    common::strided_square_walk(IntegrationConfig {
        field_match_every,
        field_match_max_correction_m,
        ..IntegrationConfig::default()
    })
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

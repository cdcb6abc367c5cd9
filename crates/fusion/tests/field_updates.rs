//! Field updates while tracking (`IntegrationConfig::field_sigma_ut`): a simulated walk of
//! two laps of a 14 m square on a map whose field is the simulation's, with a step length
//! 8 % off the PDR's model so that the track drifts along between the matches. With the
//! updates on (the default), the closed loop is corrected between its 7 m matches too: its track is
//! closer to the truth, and off they never run.

mod common;

use fusion::{IntegrationConfig, Navigator, Solution};

struct Outcome {
    nav: Navigator,
    /// RMS horizontal error of the closed-loop output after the first accepted match, m.
    rms_m: f64,
    accepted: usize,
}

fn walk(integration: IntegrationConfig) -> Outcome {
    let (nav, rms_m) = common::strided_square_walk(integration);
    let accepted = nav
        .events()
        .iter()
        .filter(|e| e.solution == Solution::MmIns && e.accepted)
        .count();
    Outcome {
        nav,
        rms_m,
        accepted,
    }
}

#[test]
fn field_updates_correct_the_track_between_matches() {
    let off = walk(IntegrationConfig {
        field_sigma_ut: 0.0,
        ..IntegrationConfig::default()
    });
    // On by default; every trigger matched (`field_match_every` 1) so that the
    // accepted matches compare one to one.
    let on = walk(IntegrationConfig {
        field_match_every: 1,
        ..IntegrationConfig::default()
    });
    eprintln!(
        "closed-loop RMS after the first fix: off {:.3} m ({} accepted), on {:.3} m ({} accepted, {} field updates)",
        off.rms_m,
        off.accepted,
        on.rms_m,
        on.accepted,
        on.nav.aids().field_updates
    );
    assert_eq!(off.nav.aids().field_updates, 0);
    // Two laps of 56 m: an update every 0.2 m while locked.
    assert!(
        on.nav.aids().field_updates > 200,
        "{}",
        on.nav.aids().field_updates
    );
    assert!(
        on.rms_m < 0.9 * off.rms_m,
        "on {:.3} vs off {:.3}",
        on.rms_m,
        off.rms_m
    );
    assert!(
        on.accepted + 5 >= off.accepted,
        "{} vs {}",
        on.accepted,
        off.accepted
    );
}

#[test]
fn field_updates_deferred_to_the_pdr_propagation_still_correct_the_track() {
    let off = walk(IntegrationConfig {
        field_sigma_ut: 0.0,
        ..IntegrationConfig::default()
    });
    let now = walk(IntegrationConfig::default());
    let deferred = walk(IntegrationConfig {
        field_update_at_flush: true,
        ..IntegrationConfig::default()
    });
    let (n_now, n_deferred) = (
        now.nav.aids().field_updates,
        deferred.nav.aids().field_updates,
    );
    eprintln!(
        "field updates at once {n_now} (RMS {:.5} m), deferred {n_deferred} (RMS {:.5} m), off RMS {:.3} m",
        now.rms_m, deferred.rms_m, off.rms_m
    );
    // Every due update is applied, at most 0.05 s late.
    assert!(
        n_deferred * 10 >= n_now * 9 && n_deferred * 10 <= n_now * 11,
        "{n_deferred} vs {n_now}"
    );
    assert!(deferred.rms_m < 0.9 * off.rms_m, "{:.3}", deferred.rms_m);
    assert!(
        (deferred.rms_m - now.rms_m).abs() < 0.1 * now.rms_m,
        "deferred {:.3} vs at once {:.3}",
        deferred.rms_m,
        now.rms_m
    );
}

//! The longer window while locked (`IntegrationConfig::locked_window_m`): a simulated
//! walk of three laps over an exact synthetic map, where the closed loop locks on after
//! its first matches. With the option its attempts match the longer window once the last
//! `locked_window_after_accepted` were accepted, and it keeps locked; without it, none
//! does.

mod common;

use common::closed_loop_accepted as accepted;
use fusion::{IntegrationConfig, Navigator};

fn walk(locked_window_m: Option<f64>, after: usize) -> Navigator {
    let integration = IntegrationConfig {
        locked_window_m,
        locked_window_after_accepted: after,
        ..IntegrationConfig::default()
    };
    common::biased_bump_walk(3, 0.0, [0.0; 3], integration)
}

#[test]
fn locked_attempts_match_the_longer_window() {
    let off = walk(None, 3);
    let on = walk(Some(10.5), 3);
    let strict = walk(Some(10.5), 20);
    let (a_off, n_off) = accepted(&off);
    let (a_on, n_on) = accepted(&on);
    let locked = on.aids().locked_window_attempts;
    let locked_strict = strict.aids().locked_window_attempts;
    eprintln!(
        "accepted off {a_off} of {n_off}, on {a_on} of {n_on}; longer window on {locked} \
         attempts (after 20 accepted: {locked_strict})"
    );
    assert_eq!(off.aids().locked_window_attempts, 0);
    assert!(
        a_off * 2 > n_off,
        "the walk should lock on: {a_off} of {n_off}"
    );
    // Most attempts of a locked walk match the longer window, and it stays locked.
    assert!(locked as usize * 2 > n_on, "{locked} of {n_on}");
    assert!(a_on * 10 >= a_off * 9, "{a_on} vs {a_off}");
    // The condition counts: twenty accepted in a row come later than three.
    assert!(locked_strict < locked, "{locked_strict} vs {locked}");
    // A window no longer than the sequence's own is no longer window.
    assert_eq!(walk(Some(7.0), 3).aids().locked_window_attempts, 0);
}

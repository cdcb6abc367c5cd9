//! Vote over refused candidates (`IntegrationConfig::refused_vote_matches`, 4 by
//! default): one lap of [`common::square_loop`] over [`common::wavy_field_n`] on its exact
//! map, the navigator started 2 m off, the matcher's `min_explained_fraction` raised to
//! 1 so that it refuses every closed-loop attempt as `PoorFit` (the candidates
//! themselves are right) and the start offset stays; with the vote, refused candidates
//! over several attempts that agree on the correction give a fix and the walker is found.
//! A voting filter no candidate passes (position sigma) keeps the offset.

mod common;

use fusion::{IntegrationConfig, Solution};

#[test]
fn agreeing_refused_candidates_give_fixes_only_with_the_option() {
    let base = common::strict_square_base();
    let (off, err_off) = common::strict_square_walk(base);
    let poor = common::closed_poor_fits(&off);
    assert!(poor > 10, "{poor} poor fits");
    assert_eq!(common::closed_accepted(&off), 0);
    assert_eq!(off.refused_vote_fixes(), 0);
    assert!(err_off > 1.0, "the start offset should stay: {err_off}");

    let vote = IntegrationConfig {
        refused_vote_matches: 4,
        refused_vote_recovers: 1,
        ..base
    };
    let (on, err_on) = common::strict_square_walk(vote);
    eprintln!(
        "off: {poor} poor fits, end error {err_off:.2} m; on: {} accepted ({} voted), {err_on:.2} m",
        common::closed_accepted(&on),
        on.refused_vote_fixes()
    );
    assert!(on.refused_vote_fixes() >= 1);
    // The first fix needs four agreeing candidates spread over `refused_vote_span`
    // attempts.
    let first = on
        .events()
        .iter()
        .filter(|e| e.solution == Solution::MmIns)
        .position(|e| e.accepted)
        .unwrap();
    assert!(
        first >= vote.refused_vote_span,
        "used on attempt {first}, before the span"
    );
    assert!(err_on < 0.6, "the walker was not found: {err_on}");

    // No candidate is that sharp: no vote.
    let (strict, err_strict) = common::strict_square_walk(IntegrationConfig {
        refused_vote_max_sigma_m: 1e-6,
        ..vote
    });
    assert_eq!(strict.refused_vote_fixes(), 0);
    assert_eq!(common::closed_accepted(&strict), 0);
    assert!(err_strict > 1.0, "{err_strict}");
}

/// `IntegrationConfig::refused_vote_agree_m` sets the vote's agreement radius: far below
/// the candidates' scatter no vote fires (the start offset stays), and a radius as wide
/// as the default's (`gate_recovery_agree_m`) gives the default's walk exactly.
#[test]
fn the_vote_agreement_radius_is_its_own_key() {
    let vote = IntegrationConfig {
        refused_vote_matches: 4,
        ..common::strict_square_base()
    };
    let (shared, err_shared) = common::strict_square_walk(vote);
    assert!(shared.refused_vote_fixes() >= 1);
    let (same, err_same) = common::strict_square_walk(IntegrationConfig {
        refused_vote_agree_m: Some(vote.gate_recovery_agree_m),
        ..vote
    });
    assert_eq!(same.refused_vote_fixes(), shared.refused_vote_fixes());
    assert_eq!(err_same, err_shared);
    let (tight, err_tight) = common::strict_square_walk(IntegrationConfig {
        refused_vote_agree_m: Some(1e-4),
        ..vote
    });
    assert_eq!(tight.refused_vote_fixes(), 0);
    assert!(err_tight > 1.0, "{err_tight}");
}

//! Poor-fit consensus (`IntegrationConfig::poor_fit_consensus`; a default since session 24
//! with the offset re-match of `poor_fit_offset`, here in its session-9 form without it): one lap
//! of [`common::square_loop`] over [`common::wavy_field_n`] on its exact map, the
//! navigator started 2 m off, the matcher's `min_explained_fraction` raised to
//! 1 so that it refuses every closed-loop attempt as `PoorFit` and the
//! start offset stays; with the consensus the re-matches (at the default fraction) that
//! agree on the correction three in a row are used, and the walker is found.

mod common;

use fusion::{IntegrationConfig, Solution};

#[test]
fn agreeing_poor_fit_rematches_are_used_only_with_the_option() {
    let base = common::strict_square_base();
    let (off, err_off) = common::strict_square_walk(base);
    let poor = common::closed_poor_fits(&off);
    let (on, err_on) = common::strict_square_walk(IntegrationConfig {
        poor_fit_consensus: 3,
        poor_fit_min_explained: 0.7,
        poor_fit_consensus_recovers: true,
        poor_fit_offset: false,
        poor_fit_min_covered: None,
        ..base
    });
    eprintln!(
        "off: {} accepted, {poor} poor fits, end error {err_off:.2} m; on: {} accepted, {err_on:.2} m",
        common::closed_accepted(&off),
        common::closed_accepted(&on)
    );
    assert!(poor > 10, "{poor} poor fits");
    assert_eq!(common::closed_accepted(&off), 0);
    assert!(err_off > 1.0, "the start offset should stay: {err_off}");
    assert!(common::closed_accepted(&on) >= 1);
    // The first use needs three poor-fit attempts in a row.
    let first = on
        .events()
        .iter()
        .filter(|e| e.solution == Solution::MmIns)
        .position(|e| e.accepted)
        .unwrap();
    assert!(first >= 2, "used on attempt {first}");
    assert!(err_on < 0.6, "the walker was not found: {err_on}");
}

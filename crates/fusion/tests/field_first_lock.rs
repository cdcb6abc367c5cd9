//! The start's own lock count (`IntegrationConfig::field_first_after_accepted`): on the
//! simulated two-lap square walk, with a later-lock count no run of accepted matches
//! reaches, the field updates happen only through the first lock (one accepted match
//! at the start, held until its first rejection); without the start's count there are
//! none, and with every lock needing one accepted match at least as many.

mod common;

use fusion::{IntegrationConfig, Navigator};

fn walk(field_after_accepted: usize, field_first_after_accepted: usize) -> Navigator {
    common::strided_square_walk(IntegrationConfig {
        field_after_accepted,
        field_first_after_accepted,
        ..IntegrationConfig::default()
    })
    .0
}

#[test]
fn the_first_lock_count_applies_to_the_start_only() {
    let never = walk(10_000, 0).aids().field_updates;
    let first_only = walk(10_000, 1).aids().field_updates;
    let always = walk(1, 0).aids().field_updates;
    eprintln!("field updates: never locked {never}, first lock only {first_only}, every lock after 1: {always}");
    assert_eq!(never, 0);
    assert!(first_only > 0, "{first_only}");
    assert!(first_only <= always, "{first_only} vs {always}");
}

#[test]
fn zero_keeps_the_later_count() {
    let default = walk(3, 0).aids().field_updates;
    let same = walk(3, 3).aids().field_updates;
    assert_eq!(default, same);
    assert!(default > 0);
}

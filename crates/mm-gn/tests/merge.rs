//! The descent merging option ([`MatcherConfig::merge_descents_m`]): the matches of the
//! full search in fewer passes.

mod common;

use common::{make_case, Field, Source};
use mm_gn::{Matcher, MatcherConfig, Prior};

#[test]
fn merged_descents_keep_the_matches_in_fewer_passes() {
    let field = Field::random(1001);
    let levels = common::pyramid(&field.map(0.1), 3);
    let mut rng = common::rng(77);
    let mut full = Matcher::new(MatcherConfig::default()).unwrap();
    let mut merged = Matcher::new(MatcherConfig {
        merge_descents_m: 0.01,
        ..MatcherConfig::default()
    })
    .unwrap();
    // A prior of 1 m: the navigator's usual one, a 5 x 5 search and four descents.
    let prior = Prior::isotropic(1.0);
    let n = 40;
    let (mut passes_full, mut passes_merged, mut same, mut accepted) = (0, 0, 0, 0);
    for _ in 0..n {
        let case = make_case(&mut rng, &field, 1.5, 3.0, 0.4, [0.0; 2], Source::Field);
        let a = full
            .match_sequence(&levels, &case.sequence, Some(&prior))
            .unwrap();
        let b = merged
            .match_sequence(&levels, &case.sequence, Some(&prior))
            .unwrap();
        passes_full += a.evaluations;
        passes_merged += b.evaluations;
        accepted += usize::from(a.verdict.is_accepted());
        let d_m = (a.position_m[0] - b.position_m[0]).hypot(a.position_m[1] - b.position_m[1]);
        if a.verdict == b.verdict && d_m < 0.02 {
            same += 1;
        }
    }
    assert!(accepted >= n * 3 / 4, "only {accepted} of {n} accepted");
    assert!(same >= n - 2, "{same} of {n} matches unchanged");
    assert!(
        (passes_merged as f64) < 0.9 * passes_full as f64,
        "{passes_merged} passes merged against {passes_full}"
    );
}

#[test]
fn merging_is_off_by_default_and_refuses_negative_distances() {
    assert_eq!(MatcherConfig::default().merge_descents_m, 0.0);
    assert!(Matcher::new(MatcherConfig {
        merge_descents_m: -1.0,
        ..MatcherConfig::default()
    })
    .is_err());
}

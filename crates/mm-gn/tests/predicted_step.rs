//! Convergence on the predicted step ([`MatcherConfig::converge_on_predicted_step`]):
//! the same matches, within the step tolerance, in fewer passes.

mod common;

use common::{make_case, Field, Source};
use mm_gn::{Matcher, MatcherConfig, Prior};

/// Matches `n` sequences with both settings; returns (passes without, passes with, the
/// largest position difference of matches with the same verdict, verdicts that differ,
/// accepted without).
fn compare(
    search_starts: usize,
    levels_used: usize,
    prior_m: f64,
) -> (usize, usize, f64, usize, usize) {
    let field = Field::random(1002);
    let levels = common::pyramid(&field.map(0.1), 3);
    let mut rng = common::rng(78);
    let base = MatcherConfig {
        search_starts,
        levels_used,
        ..MatcherConfig::default()
    };
    let mut plain = Matcher::new(base).unwrap();
    let mut predicted = Matcher::new(MatcherConfig {
        converge_on_predicted_step: true,
        ..base
    })
    .unwrap();
    let prior = Prior::isotropic(prior_m);
    let (mut passes_plain, mut passes_predicted, mut worst_m, mut differ, mut accepted) =
        (0, 0, 0.0f64, 0, 0);
    for _ in 0..40 {
        let case = make_case(&mut rng, &field, 0.3, 2.0, 0.4, [0.0; 2], Source::Field);
        let a = plain
            .match_sequence(&levels, &case.sequence, Some(&prior))
            .unwrap();
        let b = predicted
            .match_sequence(&levels, &case.sequence, Some(&prior))
            .unwrap();
        passes_plain += a.evaluations;
        passes_predicted += b.evaluations;
        accepted += usize::from(a.verdict.is_accepted());
        if a.verdict == b.verdict {
            let d_m = (a.position_m[0] - b.position_m[0]).hypot(a.position_m[1] - b.position_m[1]);
            worst_m = worst_m.max(d_m);
        } else {
            differ += 1;
        }
    }
    (passes_plain, passes_predicted, worst_m, differ, accepted)
}

#[test]
fn a_lone_descent_converges_a_pass_earlier_at_the_same_match() {
    // The navigator's tracking matcher: one start, full resolution only.
    let (plain, predicted, worst_m, differ, accepted) = compare(1, 1, 0.3);
    assert!(accepted >= 30, "only {accepted} of 40 accepted");
    assert!(differ <= 1, "{differ} verdicts changed");
    // Each descent saves its last pass, the match moving by less than the 5 mm
    // tolerance.
    assert!(worst_m < 0.01, "matches moved by up to {worst_m} m");
    // 166 -> 120 passes when written.
    assert!(
        (predicted as f64) < 0.8 * plain as f64,
        "{predicted} passes with the predicted step against {plain}"
    );
}

#[test]
fn the_searching_matcher_keeps_its_matches_too() {
    let (plain, predicted, worst_m, differ, accepted) = compare(4, 4, 1.0);
    assert!(accepted >= 30, "only {accepted} of 40 accepted");
    assert!(differ <= 2, "{differ} verdicts changed");
    assert!(worst_m < 0.01, "matches moved by up to {worst_m} m");
    // 2360 -> 1982 passes when written (two passes saved per descent of four).
    assert!(
        (predicted as f64) < 0.9 * plain as f64,
        "{predicted} passes with the predicted step against {plain}"
    );
}

#[test]
fn off_by_default() {
    assert!(!MatcherConfig::default().converge_on_predicted_step);
}

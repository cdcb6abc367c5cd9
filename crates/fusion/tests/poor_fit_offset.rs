//! The poor-fit consensus with an offset (`IntegrationConfig::poor_fit_offset`, off by
//! default): a simulated walk over an exact synthetic map whose magnetometer reads the
//! mapped field plus a constant vertical offset of several µT (a phone calibrated
//! differently from the survey's). The matcher refuses the closed loop's attempts for
//! their fit (`ResidualTooHigh` or `PoorFit`), and so does the consensus's re-match at
//! a lower explained fraction; only a re-match that also estimates the offset passes,
//! and the consensus of two such re-matches gives the closed loop its fixes.

mod common;

use common::closed_loop_accepted as accepted;
use fusion::IntegrationConfig;

fn consensus(offset: bool) -> IntegrationConfig {
    IntegrationConfig {
        poor_fit_consensus: 2,
        poor_fit_min_explained: 0.7,
        poor_fit_offset: offset,
        poor_fit_min_covered: None,
        ..IntegrationConfig::default()
    }
}

#[test]
fn refused_fits_of_an_offset_walk_pass_only_with_the_offset_rematch() {
    let offset_ut = 6.0;
    let plain = common::biased_bump_walk(2, offset_ut, [0.0; 3], consensus(false));
    let with = common::biased_bump_walk(2, offset_ut, [0.0; 3], consensus(true));
    let (a_plain, n_plain) = accepted(&plain);
    let (a_with, n_with) = accepted(&with);
    eprintln!(
        "accepted: plain consensus {a_plain} of {n_plain}, with the offset {a_with} of {n_with}"
    );
    assert!(
        a_plain * 10 < n_plain,
        "the offset should spoil the plain matches"
    );
    assert!(a_with > 3 * a_plain.max(1), "{a_with} vs {a_plain}");
    // Without an offset in the data the option changes little.
    let clean = common::biased_bump_walk(2, 0.0, [0.0; 3], consensus(true));
    let (a_clean, n_clean) = accepted(&clean);
    assert!(a_clean * 2 > n_clean, "{a_clean} of {n_clean}");
}

/// Uncovers a disk of 0.55 m radius every 5 m along the sides of [`common::SQUARE`]: a
/// 7 m window then has up to about a fifth of its 70 points off the covered area, which
/// the matcher's default `min_covered_fraction` (0.8) mostly lets through.
fn punch_patches(map: &mut mag_map::MagMap) {
    for k in 0..4 {
        let (a, b) = (common::SQUARE[k], common::SQUARE[(k + 1) % 4]);
        let len = (b[0] - a[0]).hypot(b[1] - a[1]);
        let mut d = 2.5;
        while d < len {
            let t = d / len;
            let c = [a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])];
            for di in -6i64..=6 {
                for dj in -6i64..=6 {
                    if di * di + dj * dj <= 30 {
                        let i = ((c[0] / 0.1).round() as i64 + di) as usize;
                        let j = ((c[1] / 0.1).round() as i64 + dj) as usize;
                        map.set_node(i, j, [f32::NAN; 2], 0);
                    }
                }
            }
            d += 5.0;
        }
    }
}

#[test]
fn the_rematch_can_be_held_to_fully_covered_windows() {
    let offset_ut = 6.0;
    let loose = common::biased_bump_walk_on(2, offset_ut, [0.0; 3], consensus(true), punch_patches);
    let strict = common::biased_bump_walk_on(
        2,
        offset_ut,
        [0.0; 3],
        IntegrationConfig {
            poor_fit_min_covered: Some(1.0),
            ..consensus(true)
        },
        punch_patches,
    );
    let (a_loose, n_loose) = accepted(&loose);
    let (a_strict, n_strict) = accepted(&strict);
    eprintln!("accepted with patches: re-match at the matcher's coverage {a_loose} of {n_loose}, fully covered only {a_strict} of {n_strict}");
    assert!(a_loose > 3, "{a_loose} of {n_loose}");
    assert!(a_strict * 4 < a_loose * 3, "{a_strict} vs {a_loose}");
}

#[test]
fn the_rematch_waits_for_a_map_whose_survey_repeats_itself() {
    let offset_ut = 6.0;
    let held = IntegrationConfig {
        poor_fit_min_repeatability: Some(0.5),
        ..consensus(true)
    };
    let run = |r: Option<f64>| {
        let nav = common::biased_bump_walk_rated(2, offset_ut, [0.0; 3], held, |_| {}, r);
        accepted(&nav)
    };
    let (a_poor, n_poor) = run(Some(0.2));
    let (a_good, n_good) = run(Some(0.9));
    let (a_unknown, _) = run(None);
    let (a_free, _) = accepted(&common::biased_bump_walk(
        2,
        offset_ut,
        [0.0; 3],
        consensus(true),
    ));
    eprintln!(
        "accepted: survey r 0.2 {a_poor} of {n_poor}, r 0.9 {a_good} of {n_good}, \
         unknown {a_unknown}, no condition {a_free}"
    );
    // Below the condition the walk is back to the plain matcher's few fixes.
    assert!(a_poor * 10 < n_poor, "{a_poor} of {n_poor}");
    assert!(a_good > 3 * a_poor.max(1), "{a_good} vs {a_poor}");
    // A map that repeats, or one without a figure, is not held back.
    assert_eq!(a_good, a_free);
    assert_eq!(a_unknown, a_free);
}

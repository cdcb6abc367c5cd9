//! `IntegrationConfig::short_form_updates`: the closed loop's field updates and accepted
//! matches with the covariance update `P − K S Kᵀ` instead of the Joseph form. On the
//! simulated square walk of `field_updates.rs` the two forms differ by rounding only:
//! the same updates and matches are applied, and the track agrees to micrometres.

mod common;

use fusion::{IntegrationConfig, Solution};

#[test]
fn the_short_form_walks_the_joseph_forms_track() {
    let joseph = IntegrationConfig {
        field_match_every: 1,
        ..IntegrationConfig::default()
    };
    let short = IntegrationConfig {
        short_form_updates: true,
        ..joseph
    };
    let (a, rms_a) = common::strided_square_walk(joseph);
    let (b, rms_b) = common::strided_square_walk(short);
    let field_updates = a.aids().field_updates;
    eprintln!("Joseph RMS {rms_a:.9} m, short {rms_b:.9} m, {field_updates} field updates");
    assert!(field_updates > 200, "{field_updates}");
    assert_eq!(b.aids().field_updates, field_updates);
    let closed = |n: &fusion::Navigator| {
        n.events()
            .iter()
            .filter(|e| e.solution == Solution::MmIns)
            .map(|e| (e.accepted, e.position_m))
            .collect::<Vec<_>>()
    };
    let (ea, eb) = (closed(&a), closed(&b));
    assert!(ea.iter().filter(|e| e.0).count() > 10);
    assert_eq!(ea.len(), eb.len());
    for (x, y) in ea.iter().zip(&eb) {
        assert_eq!(x.0, y.0);
        let d = (x.1[0] - y.1[0]).hypot(x.1[1] - y.1[1]);
        assert!(d < 1e-6, "match positions {:?} vs {:?}", x.1, y.1);
    }
    assert!((rms_a - rms_b).abs() < 1e-6, "{rms_a} vs {rms_b}");
    // Both forms did run: the numbers are not bit-identical.
    assert_ne!(rms_a.to_bits(), rms_b.to_bits());
}

//! Scratch diagnostics (ignored).
mod common;
use common::{make_case, Field, Source};
use mm_gn::{Matcher, MatcherConfig, Prior, Verdict};

#[test]
#[ignore]
fn explore() {
    let f = Field::random(1000);
    let map = f.map(0.1);
    // gradient stats
    let mut g2 = 0.0;
    let mut n = 0.0;
    for j in (0..400).step_by(7) {
        for i in (0..400).step_by(7) {
            let s = map
                .sample(i as f64 * 0.1 + 0.05, j as f64 * 0.1 + 0.05)
                .unwrap();
            g2 += (s.grad[0][0] as f64).powi(2) + (s.grad[0][1] as f64).powi(2);
            n += 1.0;
        }
    }
    println!("rms |grad m_h| = {:.2} uT/m", (g2 / n).sqrt());
    let levels = common::pyramid(&map, 5);
    let cfg: MatcherConfig =
        serde_json::from_str(&std::env::var("CFG").unwrap_or("{}".into())).unwrap();
    let mut m = Matcher::new(cfg).unwrap();
    let mut rng = common::rng(1);
    let shift: f64 = std::env::var("SHIFT")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(2.0);
    for _ in 0..200 {
        let case = make_case(
            &mut rng,
            &f,
            shift,
            std::env::var("PHI")
                .ok()
                .and_then(|s| s.parse().ok())
                .unwrap_or(10.0),
            0.4,
            [0.0; 2],
            Source::Field,
        );
        let r = m
            .match_sequence(&levels, &case.sequence, Some(&Prior::isotropic(3.0)))
            .unwrap();
        let newest = case.sequence.newest().unwrap().position_m;
        let truth = case.truth(newest);
        let err = (r.position_m[0] - truth[0]).hypot(r.position_m[1] - truth[1]);
        let dphi = (r.xi[2] - case.phi_rad).to_degrees();
        if !(err < 0.1 && dphi.abs() < 1.0 && r.verdict == Verdict::Accepted) {
            println!("shift {:5.2} {:5.2} phi {:5.1} | err {:6.3} dphi {:6.2} rms {:5.2} expl {:5.2} prof {:4.2} it {} sphi {:.2} {:?}",
              case.shift_m[0], case.shift_m[1], case.phi_rad.to_degrees(), err, dphi, r.rms_residual_ut, r.explained_fraction, r.profile_std_ut, r.iterations, r.covariance[(2,2)].sqrt().to_degrees(), r.verdict);
        }
    }
}

//! The along-track scale option ([`MatcherConfig::estimate_scale`]): a profile laid
//! along an INS track whose walked distance is off by a few per cent is matched with the
//! scale that undoes it, and an unstretched one with a scale of 1.

mod common;

use common::Field;
use mag_map::MagMap;
use mm_gn::{Matcher, MatcherConfig, Prior};
use rand::Rng;

/// One case: the true 7.25 m track's offsets from its newest point divided by
/// `stretch` (the INS under-reports the walked distance by that factor), the whole
/// shifted by up to 1 m and turned by up to 3° about the newest point; features from the
/// field at the true points with 0.4 µT noise. Returns the INS points, the features and
/// the true newest point.
fn case(
    rng: &mut rand_chacha::ChaCha8Rng,
    field: &Field,
    stretch: f64,
) -> (Vec<[f64; 2]>, Vec<[f64; 2]>, [f64; 2]) {
    let track = common::walk(rng, 7.0, 0.1, 10.0, common::MAP_SIZE_M - 10.0);
    let q = *track.last().unwrap();
    let shift = [rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0)];
    let phi = rng.random_range(-3.0f64..3.0).to_radians();
    let noise = rand_distr::Normal::new(0.0, 0.4).unwrap();
    let (mut pts, mut feats) = (Vec::new(), Vec::new());
    for p in &track {
        let m = field.eval(p[0], p[1]);
        use rand_distr::Distribution;
        feats.push([m[0] + noise.sample(rng), m[1] + noise.sample(rng)]);
        let shrunk = [
            q[0] + (p[0] - q[0]) / stretch,
            q[1] + (p[1] - q[1]) / stretch,
        ];
        let r = common::rotate_about(shrunk, q, -phi);
        pts.push([r[0] - shift[0], r[1] - shift[1]]);
    }
    (pts, feats, q)
}

/// Per case: (accepted, scale, RMS residual, position error) of the matcher `cfg`.
fn run(cfg: MatcherConfig, stretch: f64, n: usize, seed: u64) -> Vec<(bool, f64, f64, f64)> {
    let fields: Vec<(Field, Vec<MagMap>)> = (0..2)
        .map(|s| {
            let f = Field::random(2000 + s);
            let levels = common::pyramid(&f.map(0.1), 5);
            (f, levels)
        })
        .collect();
    let mut matcher = Matcher::new(cfg).unwrap();
    let mut rng = common::rng(seed);
    (0..n)
        .map(|i| {
            let (field, levels) = &fields[i % fields.len()];
            let (pts, feats, q) = case(&mut rng, field, stretch);
            let m = matcher
                .match_points(levels, &pts, &feats, Some(&Prior::isotropic(1.0)))
                .unwrap();
            let err = (m.position_m[0] - q[0]).hypot(m.position_m[1] - q[1]);
            (m.verdict.is_accepted(), m.scale, m.rms_residual_ut, err)
        })
        .collect()
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// The option on, its prior weighed against the cases' 0.4 µT noise (the statistically
/// right weight on an exact map; the default 2 µT stands for a survey map's error).
fn with_scale() -> MatcherConfig {
    MatcherConfig {
        estimate_scale: true,
        scale_prior_residual_ut: 0.4,
        ..MatcherConfig::default()
    }
}

#[test]
fn a_profile_stretched_6_percent_is_matched_with_its_scale() {
    let n = common::cases(40);
    let on = run(with_scale(), 1.06, n, 61);
    let off = run(MatcherConfig::default(), 1.06, n, 61);
    let accepted = on.iter().filter(|r| r.0).count();
    assert!(accepted * 10 >= n * 9, "accepted {accepted} / {n}");
    // The matched scales centre on the stretch (the prior of σ 0.05 on ln s pulls
    // them towards 1 by a fraction of a per cent here), each within about 1 % (a 7 m
    // profile with 0.4 µT noise); a rigid fit has no such parameter.
    let scales: Vec<f64> = on.iter().filter(|r| r.0).map(|r| r.1).collect();
    let med = median(scales.clone());
    assert!((med - 1.06).abs() < 0.005, "median scale {med}");
    let far = scales.iter().filter(|s| (*s - 1.06).abs() > 0.02).count();
    assert!(
        far * 10 <= scales.len(),
        "{far} scales off by > 2 %: {scales:?}"
    );
    assert!(scales.iter().all(|s| (s - 1.06).abs() < 0.04), "{scales:?}");
    // The fit is better than the rigid one on (nearly) every case, and the matched
    // newest point closer to the truth.
    let better = on.iter().zip(&off).filter(|(a, b)| a.2 < b.2).count();
    assert!(better * 10 >= n * 9, "residual smaller in {better} / {n}");
    let r_on = median(on.iter().map(|r| r.2).collect());
    let r_off = median(off.iter().map(|r| r.2).collect());
    assert!(
        r_on < 0.45 && r_on < 0.88 * r_off,
        "RMS residual {r_on} vs {r_off}"
    );
    let err_on = median(on.iter().map(|r| r.3).collect());
    let err_off = median(off.iter().map(|r| r.3).collect());
    assert!(err_on < 0.05 && err_on < err_off, "{err_on} vs {err_off}");
}

#[test]
fn an_unstretched_profile_is_matched_with_a_unit_scale() {
    let n = common::cases(40);
    let on = run(with_scale(), 1.0, n, 62);
    let off = run(MatcherConfig::default(), 1.0, n, 62);
    let scales: Vec<f64> = on.iter().filter(|r| r.0).map(|r| r.1).collect();
    assert!(
        scales.len() * 10 >= n * 9,
        "accepted {} / {n}",
        scales.len()
    );
    assert!((median(scales.clone()) - 1.0).abs() < 0.003);
    assert!(scales.iter().all(|s| (s - 1.0).abs() < 0.03), "{scales:?}");
    // Without the option the scale is exactly 1; the rigid fit is as good (one more
    // parameter lowers the residual by no more than noise would).
    assert!(off.iter().all(|r| r.1 == 1.0));
    let r_on = median(on.iter().map(|r| r.2).collect());
    let r_off = median(off.iter().map(|r| r.2).collect());
    assert!(
        r_on <= r_off + 1e-9 && r_on > 0.95 * r_off,
        "{r_on} vs {r_off}"
    );
}

#[test]
fn the_scale_prior_holds_the_scale_when_tight() {
    // A prior of σ 0.001 on ln s (prior weight 1.6e5 µT², against about 3e3 of the
    // data) leaves a 6 % stretch unexplained: the scale stays
    // within a fraction of a per cent of 1.
    let cfg = MatcherConfig {
        scale_prior_sigma: 0.001,
        ..with_scale()
    };
    let on = run(cfg, 1.06, 10, 63);
    assert!(on.iter().all(|r| (r.1 - 1.0).abs() < 0.01), "{on:?}");
}

#[test]
fn scale_and_offsets_together() {
    let cfg = MatcherConfig {
        estimate_offset: true,
        ..with_scale()
    };
    let on = run(cfg, 1.05, 20, 64);
    let scales: Vec<f64> = on.iter().filter(|r| r.0).map(|r| r.1).collect();
    assert!(scales.len() >= 17, "accepted {} / 20", scales.len());
    assert!((median(scales) - 1.05).abs() < 0.006);
}

#[test]
fn invalid_scale_prior_is_refused() {
    for (sigma, resid) in [(0.0, 2.0), (f64::NAN, 2.0), (0.05, -1.0)] {
        let cfg = MatcherConfig {
            scale_prior_sigma: sigma,
            scale_prior_residual_ut: resid,
            ..with_scale()
        };
        assert!(Matcher::new(cfg).is_err());
    }
}

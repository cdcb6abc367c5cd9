//! The tables of docs/results.md (`## mm-gn`). Ignored by default; run with
//! `cargo test -p mm-gn --release --test figures -- --ignored --nocapture`
//! (`MM_GN_CASES_SCALE=5` for more cases).

mod common;

use std::collections::BTreeMap;

use common::{make_case, Field, Source};
use mag_map::MagMap;
use mm_gn::{Matcher, MatcherConfig, Prior, Verdict};

#[derive(Debug, Default)]
struct Stats {
    n: usize,
    correct: usize,
    position_ok: usize,
    found_source: usize,
    accepted: usize,
    reasons: BTreeMap<String, usize>,
    iterations: usize,
    evaluations: usize,
    rms_accepted: Vec<f64>,
}

impl Stats {
    fn line(&self, label: &str) -> String {
        let pct = |k: usize| 100.0 * k as f64 / self.n as f64;
        let mut reasons: Vec<String> = self
            .reasons
            .iter()
            .map(|(k, v)| format!("{k}:{v}"))
            .collect();
        if self.found_source > 0 {
            reasons.push(format!(
                "(of the accepted: {} at the features' true source)",
                self.found_source
            ));
        }
        format!(
            "| {label} | {} | {:.1} % | {:.1} % | {:.1} % | {:.1} | {:.1} | {} |",
            self.n,
            pct(self.correct),
            pct(self.position_ok),
            pct(self.accepted),
            self.iterations as f64 / self.n as f64,
            self.evaluations as f64 / self.n as f64,
            reasons.join(" ")
        )
    }
}

#[allow(clippy::too_many_arguments)]
fn run(
    fields: &[(Field, Vec<MagMap>)],
    config: MatcherConfig,
    n: usize,
    shift_m: f64,
    phi_deg: f64,
    bias_ut: [f64; 2],
    source: impl Fn(&mut rand_chacha::ChaCha8Rng) -> Source,
    prior_sigma_m: f64,
    seed: u64,
) -> Stats {
    let mut matcher = Matcher::new(config).unwrap();
    let prior = Prior::isotropic(prior_sigma_m);
    let mut st = Stats::default();
    let mut rng = common::rng(seed);
    for i in 0..n {
        let (field, levels) = &fields[i % fields.len()];
        let src = source(&mut rng);
        let case = make_case(&mut rng, field, shift_m, phi_deg, 0.4, bias_ut, src);
        let m = matcher
            .match_sequence(levels, &case.sequence, Some(&prior))
            .unwrap();
        st.n += 1;
        st.iterations += m.iterations;
        st.evaluations += m.evaluations;
        let newest = case.sequence.newest().unwrap().position_m;
        let truth = case.truth(newest);
        let err = (m.position_m[0] - truth[0]).hypot(m.position_m[1] - truth[1]);
        let dphi_err = (m.xi[2] - case.phi_rad).abs().to_degrees();
        match m.verdict {
            Verdict::Accepted => {
                st.accepted += 1;
                st.rms_accepted.push(m.rms_residual_ut);
                if let Source::Elsewhere(o) = src {
                    // Did it find the place the features really come from?
                    let e = (m.position_m[0] - truth[0] - o[0])
                        .hypot(m.position_m[1] - truth[1] - o[1]);
                    if e < 0.3 {
                        st.found_source += 1;
                    }
                }
                if matches!(src, Source::Field) && err < 0.1 {
                    st.position_ok += 1;
                    if dphi_err < 1.0 {
                        st.correct += 1;
                    }
                }
            }
            Verdict::Rejected(r) => *st.reasons.entry(format!("{r:?}")).or_default() += 1,
        }
    }
    st
}

fn fields() -> Vec<(Field, Vec<MagMap>)> {
    (0..4)
        .map(|s| {
            let f = Field::random(1000 + s);
            let map = f.map(0.1);
            let levels = common::pyramid(&map, 5);
            (f, levels)
        })
        .collect()
}

#[test]
#[ignore]
fn print_tables() {
    let fields = fields();
    let n = common::cases(400);
    // MM_GN_CFG: JSON overrides of the default config (for the threshold sweeps).
    let base: MatcherConfig = match std::env::var("MM_GN_CFG") {
        Ok(json) => serde_json::from_str(&json).unwrap(),
        Err(_) => MatcherConfig::default(),
    };
    if std::env::var("MM_GN_SWEEP").is_ok() {
        sweep(&fields, base, n);
        return;
    }
    let fine_only = MatcherConfig {
        levels_used: 1,
        ..base
    };
    println!("| case | n | < 0.1 m and < 1° | < 0.1 m | accepted | iterations | evaluations | rejections |");
    println!("|---|---|---|---|---|---|---|---|");
    for (label, cfg) in [("c2f", base), ("fine", fine_only)] {
        let st = run(
            &fields,
            cfg,
            n,
            0.6,
            5.0,
            [0.0; 2],
            |_| Source::Field,
            0.3,
            9,
        );
        println!(
            "{}",
            st.line(&format!("tracking ±0.6 m ±5° (prior 0.3 m) {label}"))
        );
        let st = run(
            &fields,
            cfg,
            n,
            2.0,
            10.0,
            [0.0; 2],
            |_| Source::Field,
            2.0,
            1,
        );
        println!("{}", st.line(&format!("±2 m ±10° {label}")));
        let st = run(
            &fields,
            cfg,
            n,
            5.0,
            10.0,
            [0.0; 2],
            |_| Source::Field,
            3.0,
            2,
        );
        println!("{}", st.line(&format!("±5 m ±10° {label}")));
    }
    let st = run(&fields, base, n, 2.0, 10.0, [0.0; 2], elsewhere, 2.0, 3);
    println!("{}", st.line("elsewhere 12-18 m (beyond the gate)"));
    let st = run(
        &fields,
        base,
        n,
        2.0,
        10.0,
        [0.0; 2],
        near_elsewhere,
        2.0,
        3,
    );
    println!(
        "{}",
        st.line("elsewhere 7-12 m (source within the gate's reach)")
    );
    let st = run(
        &fields,
        base,
        n,
        2.0,
        10.0,
        [0.0; 2],
        |_| Source::Noise(0.5),
        2.0,
        4,
    );
    println!("{}", st.line("noise 0.5 µT"));
    let st = run(
        &fields,
        base,
        n,
        2.0,
        10.0,
        [0.0; 2],
        |_| Source::Noise(3.0),
        2.0,
        5,
    );
    println!("{}", st.line("noise 3 µT"));
    let off = MatcherConfig {
        estimate_offset: true,
        ..base
    };
    for (label, cfg) in [("offset off", base), ("offset on", off)] {
        let st = run(
            &fields,
            cfg,
            n,
            2.0,
            10.0,
            [5.0, 5.0],
            |_| Source::Field,
            2.0,
            6,
        );
        println!("{}", st.line(&format!("bias +5 µT, {label}")));
        let st = run(
            &fields,
            cfg,
            n,
            2.0,
            10.0,
            [0.0, 0.0],
            |_| Source::Field,
            2.0,
            7,
        );
        println!("{}", st.line(&format!("no bias, {label}")));
        let st = run(&fields, cfg, n, 2.0, 10.0, [0.0; 2], elsewhere, 2.0, 8);
        println!("{}", st.line(&format!("elsewhere, {label}")));
    }
}

/// Features from 12-18 m away: the true source is beyond the jump gate (2 m prior,
/// χ² 13.82 gives 7.4 m, plus up to 2.8 m INS displacement), so any accept is false.
fn elsewhere(r: &mut rand_chacha::ChaCha8Rng) -> Source {
    use rand::Rng;
    let a = r.random_range(0.0..std::f64::consts::TAU);
    let d = r.random_range(12.0..18.0);
    Source::Elsewhere([d * a.cos(), d * a.sin()])
}

/// Features from 7-12 m away: the true source may be within the gate's reach, and an
/// accept there is a correct localisation of the features.
fn near_elsewhere(r: &mut rand_chacha::ChaCha8Rng) -> Source {
    use rand::Rng;
    let a = r.random_range(0.0..std::f64::consts::TAU);
    let d = r.random_range(7.0..12.0);
    Source::Elsewhere([d * a.cos(), d * a.sin()])
}

/// Recovery (±2 m) against false accepts (elsewhere, offsets on and off) for a few
/// residual thresholds.
fn sweep(fields: &[(Field, Vec<MagMap>)], base: MatcherConfig, n: usize) {
    println!("| offset | max_rms_residual_ut | min_explained_fraction | recovered ±2 m (< 0.1 m) | false accepts elsewhere |");
    println!("|---|---|---|---|---|");
    for offset in [false, true] {
        for rms in [0.6, 0.8, 1.0] {
            for expl in [0.7, 0.9] {
                let cfg = MatcherConfig {
                    estimate_offset: offset,
                    max_rms_residual_ut: rms,
                    min_explained_fraction: expl,
                    ..base
                };
                let ok = run(
                    fields,
                    cfg,
                    n,
                    2.0,
                    10.0,
                    [0.0; 2],
                    |_| Source::Field,
                    2.0,
                    1,
                );
                let bad = run(fields, cfg, n, 2.0, 10.0, [0.0; 2], elsewhere, 2.0, 3);
                println!(
                    "| {offset} | {rms} | {expl} | {:.1} % | {:.1} % |",
                    100.0 * ok.position_ok as f64 / ok.n as f64,
                    100.0 * bad.accepted as f64 / bad.n as f64
                );
            }
        }
    }
}

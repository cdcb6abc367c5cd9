//! The tables of docs/results.md (`## mm-gn`). Ignored by default; run with
//! `cargo test -p mm-gn --release --test figures -- --ignored --nocapture`
//! (`MM_GN_CASES_SCALE=5` for 2000 cases per row, `MM_GN_CFG='{"...": ...}'` to override
//! the default config, `MM_GN_SWEEP=1` for the threshold sweep).

mod common;

use std::collections::BTreeMap;

use common::{make_case, Field, Source};
use mag_map::MagMap;
use mm_gn::{Matcher, MatcherConfig, Prior, Verdict};

#[derive(Debug, Default)]
struct Stats {
    n: usize,
    /// Accepted, newest point < 0.1 m (0.2 m with a bias) and rotation < 1° from truth.
    correct: usize,
    /// Accepted, newest point within the tolerance.
    position_ok: usize,
    /// Accepted at the place the features really come from (`Source::Elsewhere`).
    found_source: usize,
    accepted: usize,
    reasons: BTreeMap<String, usize>,
    iterations: usize,
    evaluations: usize,
    /// Accepted: rotation error over its reported standard deviation.
    z_phi: Vec<f64>,
    /// Accepted: reported standard deviation of the rotation, degrees.
    sigma_phi_deg: Vec<f64>,
    /// Accepted: squared Mahalanobis position error against the reported covariance.
    z2_pos: Vec<f64>,
    /// Accepted: `Match::cost_contrast` (infinite when not evaluated).
    contrast: Vec<f64>,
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

struct Row {
    label: &'static str,
    config: MatcherConfig,
    shift_m: f64,
    phi_deg: f64,
    bias_ut: [f64; 2],
    source: fn(&mut rand_chacha::ChaCha8Rng) -> Source,
    prior_sigma_m: f64,
    tol_m: f64,
    seed: u64,
}

fn field(_: &mut rand_chacha::ChaCha8Rng) -> Source {
    Source::Field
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

fn noise_05(_: &mut rand_chacha::ChaCha8Rng) -> Source {
    Source::Noise(0.5)
}

fn noise_3(_: &mut rand_chacha::ChaCha8Rng) -> Source {
    Source::Noise(3.0)
}

fn run(fields: &[(Field, Vec<MagMap>)], row: &Row, n: usize) -> Stats {
    let mut matcher = Matcher::new(row.config).unwrap();
    let prior = Prior::isotropic(row.prior_sigma_m);
    let mut st = Stats::default();
    let mut rng = common::rng(row.seed);
    // MM_GN_DUMP=file.csv: append every match of every row.
    let mut dump = std::env::var_os("MM_GN_DUMP").map(|p| {
        std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(p)
            .unwrap()
    });
    for i in 0..n {
        let (field, levels) = &fields[i % fields.len()];
        let src = (row.source)(&mut rng);
        let case = make_case(
            &mut rng,
            field,
            row.shift_m,
            row.phi_deg,
            0.4,
            row.bias_ut,
            src,
        );
        let m = matcher
            .match_sequence(levels, &case.sequence, Some(&prior))
            .unwrap();
        st.n += 1;
        st.iterations += m.iterations;
        st.evaluations += m.evaluations;
        let truth = case.truth(case.sequence.newest().unwrap().position_m);
        let (ex, ey) = (m.position_m[0] - truth[0], m.position_m[1] - truth[1]);
        let dphi = m.xi[2] - case.phi_rad;
        if let Some(f) = dump.as_mut() {
            use std::io::Write as _;
            let c = m.position_covariance_m2;
            writeln!(
                f,
                "{},{:?},{:?},{:.3},{:.3},{:.4},{:.4},{:.3},{:.3},{:.3},{:.3}",
                row.label.replace(',', ";"),
                src,
                m.verdict,
                ex.hypot(ey),
                m.rms_residual_ut,
                m.explained_fraction,
                m.cost_contrast.unwrap_or(f64::NAN),
                m.runner_up_cost_ratio.unwrap_or(f64::NAN),
                m.mahalanobis2.unwrap_or(f64::NAN),
                c[(0, 0)].max(c[(1, 1)]).sqrt(),
                m.profile_std_ut,
            )
            .unwrap();
        }
        match m.verdict {
            Verdict::Accepted => {
                st.accepted += 1;
                st.contrast.push(m.cost_contrast.unwrap_or(f64::INFINITY));
                if let Source::Elsewhere(o) = src {
                    if (ex - o[0]).hypot(ey - o[1]) < 0.3 {
                        st.found_source += 1;
                    }
                }
                if matches!(src, Source::Field) {
                    if ex.hypot(ey) < row.tol_m {
                        st.position_ok += 1;
                        if dphi.abs() < 1f64.to_radians() {
                            st.correct += 1;
                        }
                    }
                    let s = m.covariance[(2, 2)].sqrt();
                    st.z_phi.push(dphi / s);
                    st.sigma_phi_deg.push(s.to_degrees());
                    let c = m.position_covariance_m2;
                    if let Some(ci) = c.try_inverse() {
                        let e = nalgebra::Vector2::new(ex, ey);
                        st.z2_pos.push((e.transpose() * ci * e)[(0, 0)]);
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

fn percentile(v: &mut [f64], p: f64) -> f64 {
    v.sort_by(|a, b| a.total_cmp(b));
    v[((v.len() - 1) as f64 * p).round() as usize]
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
    if std::env::var("MM_GN_SIG_SWEEP").is_ok() {
        significance_sweep(&fields, base, n);
        return;
    }
    let single = MatcherConfig {
        search_starts: 1,
        ..base
    };
    let fine = MatcherConfig {
        levels_used: 1,
        ..single
    };
    let offset = MatcherConfig {
        estimate_offset: true,
        ..base
    };
    let huber = MatcherConfig {
        huber_delta_ut: Some(1.0),
        ..base
    };
    let row = |label, config, shift_m, phi_deg, source, prior_sigma_m, seed| Row {
        label,
        config,
        shift_m,
        phi_deg,
        bias_ut: [0.0; 2],
        source,
        prior_sigma_m,
        tol_m: 0.1,
        seed,
    };
    let rows = [
        row(
            "tracking ±0.6 m ±5°, prior 0.3 m: default (no search: prior too narrow)",
            base,
            0.6,
            5.0,
            field as fn(&mut _) -> _,
            0.3,
            9,
        ),
        row(
            "tracking ±0.6 m ±5°, prior 0.3 m: level 0 only",
            fine,
            0.6,
            5.0,
            field,
            0.3,
            9,
        ),
        row(
            "±2 m ±10°, prior 2 m: default (pyramid + search)",
            base,
            2.0,
            10.0,
            field,
            2.0,
            1,
        ),
        row(
            "±2 m ±10°, prior 2 m: pyramid, no search",
            single,
            2.0,
            10.0,
            field,
            2.0,
            1,
        ),
        row(
            "±2 m ±10°, prior 2 m: level 0 only, no search",
            fine,
            2.0,
            10.0,
            field,
            2.0,
            1,
        ),
        row(
            "±5 m ±10°, prior 3 m: default (pyramid + search)",
            base,
            5.0,
            10.0,
            field,
            3.0,
            2,
        ),
        row(
            "±5 m ±10°, prior 3 m: pyramid, no search",
            single,
            5.0,
            10.0,
            field,
            3.0,
            2,
        ),
        row(
            "±5 m ±10°, prior 3 m: level 0 only, no search",
            fine,
            5.0,
            10.0,
            field,
            3.0,
            2,
        ),
        row("±2 m ±10°: Huber 1 µT", huber, 2.0, 10.0, field, 2.0, 1),
        row(
            "elsewhere 12-18 m (beyond the gate): default",
            base,
            2.0,
            10.0,
            elsewhere,
            2.0,
            3,
        ),
        row(
            "elsewhere 12-18 m: pyramid, no search",
            single,
            2.0,
            10.0,
            elsewhere,
            2.0,
            3,
        ),
        row(
            "elsewhere 12-18 m: offsets on",
            offset,
            2.0,
            10.0,
            elsewhere,
            2.0,
            3,
        ),
        row(
            "elsewhere 12-18 m: Huber 1 µT",
            huber,
            2.0,
            10.0,
            elsewhere,
            2.0,
            3,
        ),
        row(
            "elsewhere 7-12 m (source may be within the gate)",
            base,
            2.0,
            10.0,
            near_elsewhere,
            2.0,
            4,
        ),
        row("pure noise 0.5 µT", base, 2.0, 10.0, noise_05, 2.0, 5),
        row("pure noise 3 µT", base, 2.0, 10.0, noise_3, 2.0, 6),
        row(
            "pure noise 3 µT: offsets on",
            offset,
            2.0,
            10.0,
            noise_3,
            2.0,
            6,
        ),
    ];
    println!("| case | n | < 0.1 m and < 1° | < 0.1 m | accepted | GN/LM steps | evaluations | rejections |");
    println!("|---|---|---|---|---|---|---|---|");
    for r in &rows {
        let mut st = run(&fields, r, n);
        println!("{}", st.line(r.label));
        if std::env::var("MM_GN_CONTRAST").is_ok() && !st.contrast.is_empty() {
            print_contrast(&mut st.contrast, st.n);
        }
        if r.seed == 1 && r.label.contains("default") {
            let rms_z =
                (st.z_phi.iter().map(|z| z * z).sum::<f64>() / st.z_phi.len() as f64).sqrt();
            let mean_z2 = st.z2_pos.iter().sum::<f64>() / st.z2_pos.len() as f64;
            let within_3 =
                st.z_phi.iter().filter(|z| z.abs() <= 3.0).count() as f64 / st.z_phi.len() as f64;
            println!(
                "|   calibration | | RMS of dphi error / reported sigma: {rms_z:.2} ({:.1} % within 3 sigma); mean squared Mahalanobis position error: {mean_z2:.2} (2 expected); reported sigma of dphi p50 {:.2}°, p90 {:.2}°, p99 {:.2}° | | | | | |",
                100.0 * within_3,
                percentile(&mut st.sigma_phi_deg, 0.5),
                percentile(&mut st.sigma_phi_deg, 0.9),
                percentile(&mut st.sigma_phi_deg, 0.99),
            );
        }
    }
    println!();
    println!("| +5 µT bias on both channels, ±2 m ±10°, tolerance 0.2 m | n | < 0.2 m and < 1° | < 0.2 m | accepted | GN/LM steps | evaluations | rejections |");
    println!("|---|---|---|---|---|---|---|---|");
    for (label, cfg, bias) in [
        ("bias +5 µT, offsets off", base, [5.0, 5.0]),
        ("bias +5 µT, offsets on", offset, [5.0, 5.0]),
        ("no bias, offsets off", base, [0.0, 0.0]),
        ("no bias, offsets on", offset, [0.0, 0.0]),
    ] {
        let r = Row {
            label,
            config: cfg,
            shift_m: 2.0,
            phi_deg: 10.0,
            bias_ut: bias,
            source: field,
            prior_sigma_m: 2.0,
            tol_m: 0.2,
            seed: 7,
        };
        println!("{}", run(&fields, &r, n).line(label));
    }
}

/// `MM_GN_CONTRAST=1`: distribution of `cost_contrast` over the accepted matches of a
/// row, and how many of all `n` cases would stay accepted at a few limits.
fn print_contrast(c: &mut [f64], n: usize) {
    let q = |c: &mut [f64], p| percentile(c, p);
    let counts: Vec<String> = [0.02, 0.05, 0.1, 0.15, 0.2, 0.3, 0.5]
        .iter()
        .map(|&t| {
            let k = c.iter().filter(|&&v| v <= t).count();
            format!("<= {t}: {:.1} %", 100.0 * k as f64 / n as f64)
        })
        .collect();
    println!(
        "|   cost_contrast of the accepted | p1 {:.3} p10 {:.3} p50 {:.3} p90 {:.3} p99 {:.3} max {:.3}; accepted {} |",
        q(c, 0.01),
        q(c, 0.1),
        q(c, 0.5),
        q(c, 0.9),
        q(c, 0.99),
        q(c, 1.0),
        counts.join(", ")
    );
}

/// `MM_GN_SIG_SWEEP=1`: recovery and false accepts against
/// `max_sigma_residual_ut_m` (1e9 = the test off).
fn significance_sweep(fields: &[(Field, Vec<MagMap>)], base: MatcherConfig, n: usize) {
    println!("| `max_sigma_residual_ut_m` | tracking ±0.6 m, prior 0.3 m | ±2 m, prior 2 m | ±5 m, prior 3 m | ±2 m, no search | elsewhere 12-18 m | elsewhere 12-18 m, offsets on | elsewhere 7-12 m (at the source) | bias +5 µT, offsets off |");
    println!("|---|---|---|---|---|---|---|---|---|");
    for k in [0.12, 0.18, 0.24, 0.3, 0.5, 1e9] {
        let config = MatcherConfig {
            max_sigma_residual_ut_m: k,
            ..base
        };
        let mk = |config, shift_m, source, prior_sigma_m, bias_ut, seed| Row {
            label: "",
            config,
            shift_m,
            phi_deg: if shift_m < 1.0 { 5.0 } else { 10.0 },
            bias_ut,
            source,
            prior_sigma_m,
            tol_m: 0.1,
            seed,
        };
        let single = MatcherConfig {
            search_starts: 1,
            ..config
        };
        let offsets = MatcherConfig {
            estimate_offset: true,
            ..config
        };
        let pct = |k: usize, n: usize| format!("{:.1} %", 100.0 * k as f64 / n as f64);
        let track = run(fields, &mk(config, 0.6, field, 0.3, [0.0; 2], 9), n);
        let two = run(fields, &mk(config, 2.0, field, 2.0, [0.0; 2], 1), n);
        let five = run(fields, &mk(config, 5.0, field, 3.0, [0.0; 2], 2), n);
        let two_single = run(fields, &mk(single, 2.0, field, 2.0, [0.0; 2], 1), n);
        let far = run(fields, &mk(config, 2.0, elsewhere, 2.0, [0.0; 2], 3), n);
        let far_off = run(fields, &mk(offsets, 2.0, elsewhere, 2.0, [0.0; 2], 3), n);
        let near = run(
            fields,
            &mk(config, 2.0, near_elsewhere, 2.0, [0.0; 2], 4),
            n,
        );
        let bias = run(fields, &mk(config, 2.0, field, 2.0, [5.0; 2], 7), n);
        println!(
            "| {k} | {} | {} | {} | {} | {} | {} | {} ({}) | {} |",
            pct(track.correct, n),
            pct(two.correct, n),
            pct(five.correct, n),
            pct(two_single.correct, n),
            pct(far.accepted, n),
            pct(far_off.accepted, n),
            pct(near.accepted, n),
            near.found_source,
            pct(bias.accepted, n),
        );
    }
}

/// Recovery (±2 m) against false accepts (features from 12-18 m away) for a few
/// residual thresholds.
fn sweep(fields: &[(Field, Vec<MagMap>)], base: MatcherConfig, n: usize) {
    println!("| offsets | max_rms_residual_ut | min_explained_fraction | recovered ±2 m (< 0.1 m) | false accepts |");
    println!("|---|---|---|---|---|");
    for offset in [false, true] {
        for rms in [0.6, 0.8, 1.0, 1.5] {
            for expl in [0.5, 0.7, 0.9] {
                let config = MatcherConfig {
                    estimate_offset: offset,
                    max_rms_residual_ut: rms,
                    min_explained_fraction: expl,
                    ..base
                };
                let mk = |source, seed| Row {
                    label: "",
                    config,
                    shift_m: 2.0,
                    phi_deg: 10.0,
                    bias_ut: [0.0; 2],
                    source,
                    prior_sigma_m: 2.0,
                    tol_m: 0.1,
                    seed,
                };
                let ok = run(fields, &mk(field, 1), n);
                let bad = run(fields, &mk(elsewhere, 3), n);
                println!(
                    "| {offset} | {rms} | {expl} | {:.1} % | {:.1} % |",
                    100.0 * ok.position_ok as f64 / ok.n as f64,
                    100.0 * bad.accepted as f64 / bad.n as f64
                );
            }
        }
    }
}

/// A 3 m wide corridor: coverage only within 1.5 m of y = 20 m.
#[test]
#[ignore]
fn print_corridor_table() {
    let n = common::cases(400);
    let fields: Vec<(Field, Vec<MagMap>)> = (0..4)
        .map(|s| {
            let f = Field::random(1000 + s);
            let map = common::corridor_map(&f.map(0.1), 20.0, 1.5);
            let levels = common::pyramid(&map, 5);
            (f, levels)
        })
        .collect();
    println!("| corridor 3 m wide, walk along it | n | < 0.1 m and < 1° | < 0.1 m | accepted | GN/LM steps | evaluations | rejections |");
    println!("|---|---|---|---|---|---|---|---|");
    for (label, shift_m, phi_deg, prior_m) in [
        ("±0.5 m ±3°, prior 0.3 m", 0.5, 3.0, 0.3),
        ("±1 m ±5°, prior 1 m", 1.0, 5.0, 1.0),
        ("±2 m ±10°, prior 2 m", 2.0, 10.0, 2.0),
    ] {
        let mut matcher = Matcher::new(MatcherConfig::default()).unwrap();
        let prior = Prior::isotropic(prior_m);
        let mut rng = common::rng(77);
        let mut st = Stats::default();
        for i in 0..n {
            let (field, levels) = &fields[i % fields.len()];
            let case = common::make_corridor_case(&mut rng, field, 20.0, shift_m, phi_deg, 0.4);
            let m = matcher
                .match_sequence(levels, &case.sequence, Some(&prior))
                .unwrap();
            st.n += 1;
            st.iterations += m.iterations;
            st.evaluations += m.evaluations;
            let truth = case.truth(case.sequence.newest().unwrap().position_m);
            let err = (m.position_m[0] - truth[0]).hypot(m.position_m[1] - truth[1]);
            match m.verdict {
                Verdict::Accepted => {
                    st.accepted += 1;
                    if err < 0.1 {
                        st.position_ok += 1;
                        if (m.xi[2] - case.phi_rad).abs() < 1f64.to_radians() {
                            st.correct += 1;
                        }
                    }
                }
                Verdict::Rejected(r) => *st.reasons.entry(format!("{r:?}")).or_default() += 1,
            }
        }
        println!("{}", st.line(label));
    }
}

//! Matching on real fields, independently of the INS (docs/results.md, `## matching on
//! real fields`). Ignored by default: it needs `../shared/data` (skips with a message
//! when absent) and takes minutes. Run with
//!
//! ```text
//! cargo test -p magloc --release --test real_matching -- --ignored --nocapture
//! ```
//!
//! For every split of `shared/docs/evaluation.md` (ILC F1, ILC F2, IPIN floor 0 reps
//! 1-3 → 4, and the cross-phone reps 3, 4, 1 → 2) the map is built by the project's own
//! pipeline (`magloc::pipeline::build_survey_map`). Each test walk is "truth-placed": its
//! samples get features from the PDR attitude and positions interpolated between the
//! walk's own waypoints (`fusion::survey::survey_points`, exactly as a survey walk), and
//! are resampled by `mm_gn::Sequence` into 7 m windows every 1 m. Each window is then
//! displaced as an INS would place it (uniform shift ±`shift` m per axis, rotation
//! ±`rot`° and scale ±`scale` about the newest point, seeded per window) and matched
//! with `Prior::isotropic(prior)` on the navigator's pyramid. A match "recovers" when it
//! is accepted within 1 m of the truth-placed newest point; a false accept is accepted
//! more than 3 m off.
//!
//! Environment: `MAGLOC_SHARED_DATA` (default `../shared/data` of the workspace),
//! `REAL_MM_REPS` (perturbations per window, default 3), `REAL_MM_CFGS` (a JSON object
//! `{"label": {partial MatcherConfig}, ...}` replacing the built-in list of configs),
//! `REAL_MM_SETS` (comma-separated subset of `ilc-f1,ilc-f2,ipin-rep4,ipin-rep2`),
//! `REAL_MM_PIPELINE` (a partial `PipelineConfig`, JSON text or a TOML/JSON file, for the
//! map and the truth placement: e.g. `{"grid":{"track_offsets":{"enabled":true}}}`).

use std::collections::BTreeMap;
use std::io::Write as _;
use std::path::{Path, PathBuf};

use fusion::survey::survey_points;
use mag_map::{MagMap, MapPyramid};
use magloc::dataset::{load_walk, read_options, MagCalibrations};
use magloc::pipeline::{build_survey_map, PipelineConfig};
use magloc::progress::Progress;
use mm_gn::{Matcher, MatcherConfig, Prior, Sequence, Verdict};
use sensor_log::Format;

/// One 7 m window, truth-placed: positions (oldest first) and features.
struct Window {
    points_m: Vec<[f64; 2]>,
    features_ut: Vec<[f64; 2]>,
}

struct Set {
    name: String,
    levels: Vec<MagMap>,
    covered_fraction: f64,
    walks: usize,
    windows: Vec<Window>,
}

/// A seeded perturbation scenario.
#[derive(Clone, Copy)]
struct Scenario {
    label: &'static str,
    shift_m: f64,
    rot_deg: f64,
    scale: f64,
    prior_sigma_m: f64,
}

const SCENARIOS: [Scenario; 2] = [
    Scenario {
        label: "acquire ±2.5 m ±8° ±3 %, prior 1.5 m",
        shift_m: 2.5,
        rot_deg: 8.0,
        scale: 0.03,
        prior_sigma_m: 1.5,
    },
    Scenario {
        label: "track ±1 m ±4° ±2 %, prior 1 m",
        shift_m: 1.0,
        rot_deg: 4.0,
        scale: 0.02,
        prior_sigma_m: 1.0,
    },
];

/// splitmix64: a tiny seeded generator (no extra dev-dependency).
struct Rng(u64);

impl Rng {
    fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    /// Uniform in [-a, a].
    fn sym(&mut self, a: f64) -> f64 {
        let u = (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64;
        a * (2.0 * u - 1.0)
    }
}

fn data_dir() -> PathBuf {
    std::env::var_os("MAGLOC_SHARED_DATA").map_or_else(
        || Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data"),
        PathBuf::from,
    )
}

fn sorted_txt(dir: &Path) -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(dir)
        .map(|rd| {
            rd.filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|p| p.extension().is_some_and(|e| e == "txt"))
                .collect()
        })
        .unwrap_or_default();
    v.sort();
    v
}

/// (name, format, survey, test) of every split present, as in evaluation.md.
fn splits(data: &Path) -> Vec<(String, Format, Vec<PathBuf>, Vec<PathBuf>)> {
    let mut out = Vec::new();
    for floor in ["F1", "F2"] {
        let files = sorted_txt(&data.join("ilc-site1").join(floor).join("path_data_files"));
        if files.is_empty() {
            continue;
        }
        let (test, survey): (Vec<_>, Vec<_>) =
            files.into_iter().enumerate().partition(|(i, _)| i % 5 == 4);
        out.push((
            format!("ilc-{}", floor.to_lowercase()),
            Format::Ilc,
            survey.into_iter().map(|(_, p)| p).collect(),
            test.into_iter().map(|(_, p)| p).collect(),
        ));
    }
    let files = sorted_txt(&data.join("ipin2023-floor0"));
    if !files.is_empty() {
        let pick = |reps: &[u32]| -> Vec<PathBuf> {
            files
                .iter()
                .filter(|p| {
                    reps.iter()
                        .any(|r| p.to_string_lossy().contains(&format!("repetition0{r}")))
                })
                .cloned()
                .collect()
        };
        out.push((
            "ipin-rep4".into(),
            Format::Gsd,
            pick(&[1, 2, 3]),
            pick(&[4]),
        ));
        out.push((
            "ipin-rep2".into(),
            Format::Gsd,
            pick(&[3, 4, 1]),
            pick(&[2]),
        ));
    }
    out
}

fn load_set(
    name: &str,
    format: Format,
    survey: &[PathBuf],
    test: &[PathBuf],
    config: &PipelineConfig,
) -> Set {
    let opts = read_options(format, survey.first().map(|p| p.as_path())).expect("geo reference");
    let calibrations = MagCalibrations::default();
    let map = build_survey_map(
        survey,
        format,
        &opts,
        &calibrations,
        config,
        &Progress::new(false),
    )
    .expect("survey map");
    let levels =
        MapPyramid::build(&map.map, config.navigator.integration.pyramid_levels.max(1)).levels;
    let mut windows = Vec::new();
    let mut walks = 0;
    for path in test {
        let Ok(mut walk) = load_walk(path, format, &opts) else {
            eprintln!("{name}: cannot read {}", path.display());
            continue;
        };
        let (bias, _) = calibrations.bias_for(&walk);
        walk.remove_mag_bias(bias);
        let mut pdr = config.navigator.pdr.clone();
        pdr.mag_bias_ut = [0.0; 3];
        let Ok(Ok((points, _))) =
            survey_points(&walk.imu, &walk.mag, &walk.marks, &pdr, &config.survey)
        else {
            eprintln!("{name}: {} skipped (no truth placement)", walk.name);
            continue;
        };
        walks += 1;
        let mut seq = Sequence::new(config.navigator.sequence).expect("sequence config");
        let mut prev: Option<[f64; 2]> = None;
        for (k, p) in points.iter().enumerate() {
            let pos = [p.x_m, p.y_m];
            // A gap (dropped detour or bad segment): start a new window.
            if prev.is_some_and(|q| (q[0] - pos[0]).hypot(q[1] - pos[1]) > 1.0) {
                seq.clear();
            }
            prev = Some(pos);
            let f = [f64::from(p.value_ut[0]), f64::from(p.value_ut[1])];
            if seq.push(k as f64 * 0.01, pos, f).unwrap_or(false) {
                windows.push(Window {
                    points_m: seq.iter().map(|q| q.position_m).collect(),
                    features_ut: seq.iter().map(|q| q.feature_ut).collect(),
                });
            }
        }
    }
    Set {
        name: name.to_string(),
        covered_fraction: map.map.covered_fraction(),
        levels,
        walks,
        windows,
    }
}

fn quantiles(mut v: Vec<f64>) -> String {
    v.retain(|x| x.is_finite());
    if v.is_empty() {
        return "-".into();
    }
    v.sort_by(f64::total_cmp);
    let q = |p: f64| v[((p * (v.len() - 1) as f64).round() as usize).min(v.len() - 1)];
    format!("{:.2} / {:.2} / {:.2}", q(0.1), q(0.5), q(0.9))
}

/// What the map says at the truth placement: covered fraction, RMS residual, RMS
/// residual about its mean (best constant offset), explained fraction, profile std.
fn truth_diagnostics(set: &Set) -> String {
    let map = &set.levels[0];
    let (mut cov, mut rms, mut rms_off, mut expl, mut prof, mut offs) =
        (vec![], vec![], vec![], vec![], vec![], vec![]);
    for w in &set.windows {
        let mut n = 0usize;
        let (mut sr, mut sr2, mut sm, mut sm2) = ([0.0; 2], 0.0, [0.0; 2], 0.0);
        let (mut am, mut am2) = ([0.0; 2], 0.0);
        for (p, f) in w.points_m.iter().zip(&w.features_ut) {
            for c in 0..2 {
                am[c] += f[c];
                am2 += f[c] * f[c];
            }
            let Some(s) = map.sample(p[0], p[1]) else {
                continue;
            };
            n += 1;
            for c in 0..2 {
                let r = f[c] - f64::from(s.value[c]);
                sr[c] += r;
                sr2 += r * r;
                sm[c] += f[c];
                sm2 += f[c] * f[c];
            }
        }
        let k = w.points_m.len() as f64;
        prof.push(((am2 - (am[0] * am[0] + am[1] * am[1]) / k) / (2.0 * k)).sqrt());
        cov.push(n as f64 / k);
        if n < 10 {
            continue;
        }
        let nf = n as f64;
        let sst = sm2 - (sm[0] * sm[0] + sm[1] * sm[1]) / nf;
        rms.push((sr2 / (2.0 * nf)).sqrt());
        let ssr_off = sr2 - (sr[0] * sr[0] + sr[1] * sr[1]) / nf;
        rms_off.push((ssr_off / (2.0 * nf)).sqrt());
        expl.push(1.0 - sr2 / sst);
        offs.push((sr[0] / nf).hypot(sr[1] / nf));
    }
    format!(
        "| {} | {} | {} | {:.1} % | {} | {} | {} | {} | {} | {} |",
        set.name,
        set.walks,
        set.windows.len(),
        100.0 * set.covered_fraction,
        quantiles(cov),
        quantiles(prof),
        quantiles(rms),
        quantiles(offs),
        quantiles(rms_off),
        quantiles(expl),
    )
}

#[derive(Default)]
struct Tally {
    n: usize,
    accepted: usize,
    recovered: usize,
    false_accepts: usize,
    reasons: BTreeMap<String, usize>,
}

fn run(
    set: &Set,
    sc: &Scenario,
    cfg: &MatcherConfig,
    reps: usize,
    mut dump: Option<(&mut dyn std::io::Write, &str)>,
) -> Tally {
    let mut matcher = Matcher::new(*cfg).expect("matcher config");
    let prior = Prior::isotropic(sc.prior_sigma_m);
    let mut t = Tally::default();
    let mut pts = Vec::new();
    let name_seed = set
        .name
        .bytes()
        .fold(0u64, |h, b| h.wrapping_mul(31) ^ u64::from(b));
    for (wi, w) in set.windows.iter().enumerate() {
        let Some(&c) = w.points_m.last() else {
            continue;
        };
        for rep in 0..reps {
            let mut rng = Rng(name_seed ^ ((wi as u64) << 16) ^ rep as u64);
            let shift = [rng.sym(sc.shift_m), rng.sym(sc.shift_m)];
            let (s, co) = rng.sym(sc.rot_deg).to_radians().sin_cos();
            let k = 1.0 + rng.sym(sc.scale);
            pts.clear();
            pts.extend(w.points_m.iter().map(|p| {
                let (dx, dy) = (p[0] - c[0], p[1] - c[1]);
                [
                    c[0] + shift[0] + k * (co * dx - s * dy),
                    c[1] + shift[1] + k * (s * dx + co * dy),
                ]
            }));
            let m = matcher
                .match_points(&set.levels, &pts, &w.features_ut, Some(&prior))
                .expect("match");
            t.n += 1;
            if let Some((out, label)) = dump.as_mut() {
                let e = (m.position_m[0] - c[0]).hypot(m.position_m[1] - c[1]);
                let sigma = m.position_covariance_m2[(0, 0)]
                    .max(m.position_covariance_m2[(1, 1)])
                    .sqrt();
                let _ = writeln!(
                    out,
                    "{label},{},{},{wi},{rep},{e:.3},{:?},{:.3},{:.4},{:.3},{:.3},{:.4},{:.3},{:.4},{:.3},{:.3}",
                    sc.label.replace(',', ";"),
                    set.name,
                    m.verdict,
                    m.rms_residual_ut,
                    m.explained_fraction,
                    m.profile_std_ut,
                    m.covered_fraction,
                    m.runner_up_cost_ratio.unwrap_or(f64::INFINITY),
                    m.mahalanobis2.unwrap_or(f64::NAN),
                    sigma,
                    m.offset_ut[0],
                    m.offset_ut[1],
                );
            }
            match m.verdict {
                Verdict::Accepted => {
                    t.accepted += 1;
                    let e = (m.position_m[0] - c[0]).hypot(m.position_m[1] - c[1]);
                    if e < 1.0 {
                        t.recovered += 1;
                    } else if e > 3.0 {
                        t.false_accepts += 1;
                    }
                }
                Verdict::Rejected(r) => *t.reasons.entry(format!("{r:?}")).or_insert(0) += 1,
            }
        }
    }
    t
}

/// The configs compared: the matcher defaults before this study (tuned on exact
/// synthetic maps) and the navigator's override of them, the current defaults, and
/// ablations of them.
fn configs() -> Vec<(String, MatcherConfig)> {
    if let Ok(s) = std::env::var("REAL_MM_CFGS") {
        let v: serde_json::Map<String, serde_json::Value> =
            serde_json::from_str(&s).expect("REAL_MM_CFGS: a JSON object of configs");
        return v
            .into_iter()
            .map(|(k, c)| (k, serde_json::from_value(c).expect("a MatcherConfig")))
            .collect();
    }
    let now = MatcherConfig::default();
    let before = MatcherConfig {
        max_rms_residual_ut: 1.0,
        distinct_m: 0.5,
        min_runner_up_ratio: 2.0,
        ..now
    };
    let mut v: Vec<(String, MatcherConfig)> = vec![
        ("before: mm-gn defaults".into(), before),
        (
            "before: navigator (residual 3 µT)".into(),
            MatcherConfig {
                max_rms_residual_ut: 3.0,
                ..before
            },
        ),
        ("after: mm-gn defaults".into(), now),
    ];
    let ablations: [(&str, MatcherConfig); 7] = [
        (
            "after, residual 3 µT (navigator override)",
            MatcherConfig {
                max_rms_residual_ut: 3.0,
                ..now
            },
        ),
        (
            "after, offsets on (≤ 3 µT)",
            MatcherConfig {
                estimate_offset: true,
                max_offset_ut: 3.0,
                ..now
            },
        ),
        (
            "after, Huber 2 µT",
            MatcherConfig {
                huber_delta_ut: Some(2.0),
                ..now
            },
        ),
        (
            "after, min_covered_fraction 0.9",
            MatcherConfig {
                min_covered_fraction: 0.9,
                ..now
            },
        ),
        (
            "after, min_profile_std 2.5 µT",
            MatcherConfig {
                min_profile_std_ut: 2.5,
                ..now
            },
        ),
        (
            "after, min_explained_fraction 0.6",
            MatcherConfig {
                min_explained_fraction: 0.6,
                ..now
            },
        ),
        (
            "solver only (fit checks off)",
            MatcherConfig {
                max_rms_residual_ut: 1e3,
                min_explained_fraction: -1e9,
                min_runner_up_ratio: 0.0,
                max_position_sigma_m: 1e3,
                min_profile_std_ut: 0.0,
                ..now
            },
        ),
    ];
    v.extend(ablations.into_iter().map(|(k, c)| (k.to_string(), c)));
    v
}

/// `REAL_MM_PIPELINE`: a partial `PipelineConfig` as JSON text, or a TOML/JSON file.
fn pipeline_config() -> PipelineConfig {
    match std::env::var("REAL_MM_PIPELINE") {
        Ok(s) if Path::new(&s).is_file() => {
            PipelineConfig::from_path(Path::new(&s)).expect("REAL_MM_PIPELINE file")
        }
        Ok(s) => serde_json::from_str(&s).expect("REAL_MM_PIPELINE: a PipelineConfig as JSON"),
        Err(_) => PipelineConfig::default(),
    }
}

#[test]
#[ignore = "needs ../shared/data; minutes; run with --release -- --ignored --nocapture"]
fn matching_on_real_fields() {
    let data = data_dir();
    if !data.is_dir() {
        println!("real_matching: {} is absent; skipped", data.display());
        return;
    }
    let reps: usize = std::env::var("REAL_MM_REPS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(3);
    let only: Option<Vec<String>> = std::env::var("REAL_MM_SETS")
        .ok()
        .map(|s| s.split(',').map(str::to_string).collect());
    let config = pipeline_config();
    let mut sets = Vec::new();
    for (name, format, survey, test) in splits(&data) {
        if only.as_ref().is_some_and(|o| !o.contains(&name)) {
            continue;
        }
        let t0 = std::time::Instant::now();
        let set = load_set(&name, format, &survey, &test, &config);
        eprintln!(
            "{name}: {} survey, {} test walks, {} windows ({:.0} s)",
            survey.len(),
            set.walks,
            set.windows.len(),
            t0.elapsed().as_secs_f64()
        );
        sets.push(set);
    }
    println!("\nAt the truth placement (p10 / p50 / p90 over windows):\n");
    println!(
        "| set | test walks | windows | map covered | covered fraction | profile std µT | RMS residual µT | mean residual (offset) µT | RMS residual about its mean µT | explained fraction |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|");
    for s in &sets {
        println!("{}", truth_diagnostics(s));
    }
    let mut dump: Option<std::fs::File> = std::env::var_os("REAL_MM_DUMP").map(|p| {
        let mut f = std::fs::File::create(p).expect("REAL_MM_DUMP: cannot create");
        let _ = writeln!(
            f,
            "config,scenario,set,window,rep,error_m,verdict,rms_ut,explained,profile_std_ut,covered,runner_up,mahalanobis2,sigma_m,offset_h_ut,offset_v_ut"
        );
        f
    });
    for sc in &SCENARIOS {
        println!("\n{} ({reps} perturbations per window):\n", sc.label);
        println!(
            "| config | set | n | accepted | recovered < 1 m | accepted 1-3 m | false accepts > 3 m | rejections |"
        );
        println!("|---|---|---|---|---|---|---|---|");
        for (label, cfg) in configs() {
            for s in &sets {
                let d = dump
                    .as_mut()
                    .map(|f| (f as &mut dyn std::io::Write, label.as_str()));
                let t = run(s, sc, &cfg, reps, d);
                let pct = |k: usize| 100.0 * k as f64 / t.n.max(1) as f64;
                let reasons: Vec<String> =
                    t.reasons.iter().map(|(k, v)| format!("{k}:{v}")).collect();
                println!(
                    "| {label} | {} | {} | {:.1} % | {:.1} % | {:.1} % | {:.1} % | {} |",
                    s.name,
                    t.n,
                    pct(t.accepted),
                    pct(t.recovered),
                    pct(t.accepted - t.recovered - t.false_accepts),
                    pct(t.false_accepts),
                    reasons.join(" ")
                );
            }
        }
    }
}

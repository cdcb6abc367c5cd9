//! `cargo xtask synth`: the synthetic buildings judged on many generated test walks.
//!
//! The committed fixtures carry two test walks in A and B and one in C: too few to tell
//! ±0.05 m apart (docs/results.md, `### Building B's gap to the PF on more test walks`).
//! This task generates `--walks N` more per building (`xtask fixtures --extra-tests`,
//! other seeds, the same walker model, the committed survey, so the map is the committed
//! one; reused when already there), runs `magloc demo --fixtures DIR` on them with the
//! defaults and every `--config FILE`, and the particle filter (1000 particles, or
//! `--pf-particles`) once per
//! `--pf-seeds` seed, and prints per building the pooled MM/INS RMS of each config and
//! the per-walk paired differences (against the defaults and against the PF's mean over
//! its seeds) with their standard errors. `--first K` numbers the walks from K, so that
//! `--first 21` gives a set disjoint from the default one (for a hold-out check of a
//! setting chosen on the first). `--field-seed N` does all this in the buildings re-seeded
//! with N (`xtask fixtures --field-seed N`: the same plans and structure, a new steel
//! layout, so a new field, survey and map), walks and survey in
//! `target/synth/fN-xFIRST-xLAST`.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

use anyhow::{bail, Context, Result};
use serde::Serialize;
use serde_json::Value;

use crate::bench::demo_into;
use crate::eval_shared::{magloc_binary, read_json};

/// A walk counts as better / worse than the defaults when its RMS differs by more than
/// this fraction.
const CHANGE_FRACTION: f64 = 0.10;

/// The grid baseline made cheap in the PF runs (its figures are not used): 15 s → 0.1 s
/// a walk, the PF and MM/INS unchanged.
const CHEAP_GRID: &str =
    r#""grid": {"radius_m": 0.1, "step_m": 0.1, "angle_range_rad": 0.0, "refine_levels": 0}"#;

/// `cargo xtask synth` arguments.
#[derive(Debug, clap::Args)]
pub struct SynthArgs {
    /// Generated test walks per building.
    #[arg(long, default_value_t = 20)]
    walks: usize,
    /// Number of the first walk (1-based); `--first 21` with 20 walks is a set disjoint
    /// from the default one.
    #[arg(long, default_value_t = 1)]
    first: usize,
    /// Where the walks are (generated there when absent); default
    /// `target/synth/xFIRST-xLAST` (`target/synth/fN-xFIRST-xLAST` with `--field-seed N`).
    #[arg(long)]
    dir: Option<PathBuf>,
    /// Run the buildings re-seeded with this seed (`xtask fixtures --field-seed`: a new
    /// field on the same plan, its own survey and map); 0, the default, is the committed
    /// buildings and survey.
    #[arg(long, default_value_t = 0)]
    field_seed: u64,
    /// A configuration file for `magloc demo --config` (repeatable); the defaults are
    /// always run too, as the first row.
    #[arg(long)]
    config: Vec<PathBuf>,
    /// Seeds of the particle filter (`baselines.pf.seed`, `--pf-particles` particles, the
    /// defaults' navigator); `none` for no PF.
    #[arg(long, value_delimiter = ',', default_value = "7")]
    pf_seeds: Vec<String>,
    /// Particles of the particle filter (`baselines.pf.particles`): the count needed to
    /// match MM/INS is one of issue 7's figures.
    #[arg(long, default_value_t = 1000)]
    pf_particles: usize,
    /// Buildings to run.
    #[arg(long, value_delimiter = ',', default_value = "A,B,C")]
    buildings: Vec<String>,
    /// Number of `magloc` processes run at once.
    #[arg(long, default_value_t = 1)]
    jobs: usize,
    /// Use this `magloc` binary instead of building `target/release/magloc`.
    #[arg(long)]
    magloc: Option<PathBuf>,
    /// Write every per-walk figure here as JSON.
    #[arg(long)]
    json: Option<PathBuf>,
}

/// One `magloc demo` run: a configuration (index into the configs) or a PF seed, on one
/// building.
#[derive(Debug, Clone)]
enum Run {
    Config(usize),
    PfSeed(u64),
}

#[derive(Debug)]
struct Task {
    building: String,
    run: Run,
}

/// Per-walk figures of one run on one building.
#[derive(Debug, Clone, Serialize)]
struct RunFigures {
    /// Test log names, in the report's order.
    walks: Vec<String>,
    /// Per-walk RMS, m (MM/INS, or the PF for a seed run).
    rms_m: Vec<f64>,
    /// RMS over every truth point of the building's walks, m.
    pooled_rms_m: f64,
    /// Accepted closed-loop matches more than 3 m off (MM/INS runs).
    false_accepts: u64,
    /// Pooled RMS of the INS alone and of MM (the open loop), m.
    ins_rms_m: f64,
    mm_rms_m: f64,
    /// MM/INS match attempts and accepted matches over the building's walks.
    attempted: u64,
    matches: u64,
    /// MM's success rate (accepted / attempted) and false accepts.
    mm_success: f64,
    mm_false_accepts: u64,
}

/// One building's figures.
#[derive(Debug, Serialize)]
struct BuildingFigures {
    building: String,
    /// Per config (defaults first).
    configs: Vec<(String, RunFigures)>,
    /// Per PF seed.
    pf: Vec<(u64, RunFigures)>,
}

#[derive(Debug, Serialize)]
struct SynthReport {
    dir: String,
    field_seed: u64,
    first: usize,
    walks: usize,
    /// Particles of the PF runs.
    pf_particles: usize,
    buildings: Vec<BuildingFigures>,
}

/// The figures of a demo report's building for `solution`.
fn figures(building: &Value, solution: &str) -> Result<RunFigures> {
    let tests = building["tests"]
        .as_array()
        .context("demo report without tests")?;
    let mut walks = Vec::with_capacity(tests.len());
    let mut rms_m = Vec::with_capacity(tests.len());
    for t in tests {
        walks.push(t["log"].as_str().unwrap_or("?").to_string());
        rms_m.push(
            t["solutions"][solution]["rms_m"]
                .as_f64()
                .with_context(|| format!("no {solution} rms_m for {}", t["log"]))?,
        );
    }
    let summary = &building["summary"][solution];
    let all = &building["summary"];
    let nan = |v: &Value| v.as_f64().unwrap_or(f64::NAN);
    Ok(RunFigures {
        walks,
        rms_m,
        pooled_rms_m: nan(&summary["rms_m"]),
        false_accepts: summary["false_accepts"].as_u64().unwrap_or(0),
        ins_rms_m: nan(&all["ins"]["rms_m"]),
        mm_rms_m: nan(&all["mm"]["rms_m"]),
        attempted: all["mm_ins"]["attempted"].as_u64().unwrap_or(0),
        matches: all["mm_ins"]["matches"].as_u64().unwrap_or(0),
        mm_success: nan(&all["mm"]["match_success_rate"]),
        mm_false_accepts: all["mm"]["false_accepts"].as_u64().unwrap_or(0),
    })
}

/// Mean and standard error of the mean.
fn mean_se(xs: &[f64]) -> (f64, f64) {
    let n = xs.len() as f64;
    if xs.is_empty() {
        return (f64::NAN, f64::NAN);
    }
    let mean = xs.iter().sum::<f64>() / n;
    if xs.len() < 2 {
        return (mean, f64::NAN);
    }
    let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0);
    (mean, (var / n).sqrt())
}

/// Per-walk PF RMS averaged over the seeds.
fn pf_mean(pf: &[(u64, RunFigures)]) -> Option<Vec<f64>> {
    let first = &pf.first()?.1;
    Some(
        (0..first.rms_m.len())
            .map(|i| pf.iter().map(|(_, f)| f.rms_m[i]).sum::<f64>() / pf.len() as f64)
            .collect(),
    )
}

fn signed(x: f64, digits: usize) -> String {
    if x.is_finite() {
        format!("{x:+.digits$}")
    } else {
        "–".into()
    }
}

fn cell(x: f64, digits: usize) -> String {
    if x.is_finite() {
        format!("{x:.digits$}")
    } else {
        "–".into()
    }
}

/// The markdown tables.
fn markdown(r: &SynthReport) -> String {
    let mut md = String::new();
    let last = r.first + r.walks - 1;
    let seeded = if r.field_seed == 0 {
        String::new()
    } else {
        format!(", field seed {}", r.field_seed)
    };
    for b in &r.buildings {
        let _ = writeln!(
            md,
            "### Building {}{seeded} ({} generated test walks, x{:02}-x{last:02})\n",
            b.building, r.walks, r.first
        );
        md += "Δ = per-walk RMS minus the defaults' (or the PF's, averaged over its seeds), mean ± SE over the walks; (b/w) = walks more than 10 % better / worse than the defaults; PF better = walks where the PF's mean RMS is lower.\n\n";
        md += "| solution | pooled RMS m | walk RMS mean m | Δ vs defaults ± SE (b/w) | Δ vs PF ± SE | PF better | false acc. |\n";
        md += "|---|---|---|---|---|---|---|\n";
        let pf = pf_mean(&b.pf);
        let base = &b.configs[0].1;
        for (name, f) in &b.configs {
            let (walk_mean, _) = mean_se(&f.rms_m);
            let d: Vec<f64> = f
                .rms_m
                .iter()
                .zip(&base.rms_m)
                .map(|(a, b)| a - b)
                .collect();
            let (dm, dse) = mean_se(&d);
            let better = f
                .rms_m
                .iter()
                .zip(&base.rms_m)
                .filter(|(a, b)| **a < **b * (1.0 - CHANGE_FRACTION))
                .count();
            let worse = f
                .rms_m
                .iter()
                .zip(&base.rms_m)
                .filter(|(a, b)| **a > **b * (1.0 + CHANGE_FRACTION))
                .count();
            let (vs_pf, pf_better) = match &pf {
                Some(p) => {
                    let d: Vec<f64> = f.rms_m.iter().zip(p).map(|(a, b)| a - b).collect();
                    let (m, se) = mean_se(&d);
                    (
                        format!("{} ± {}", signed(m, 3), cell(se, 3)),
                        format!("{} of {}", d.iter().filter(|x| **x > 0.0).count(), d.len()),
                    )
                }
                None => ("–".into(), "–".into()),
            };
            let _ = writeln!(
                md,
                "| {name} | {} | {} | {} ± {} ({better}/{worse}) | {vs_pf} | {pf_better} | {} |",
                cell(f.pooled_rms_m, 3),
                cell(walk_mean, 3),
                signed(dm, 3),
                cell(dse, 3),
                f.false_accepts
            );
        }
        if let Some(p) = &pf {
            let pooled: Vec<f64> = b.pf.iter().map(|(_, f)| f.pooled_rms_m).collect();
            let seeds: Vec<String> = b.pf.iter().map(|(s, _)| s.to_string()).collect();
            let (lo, hi) = pooled
                .iter()
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), &x| {
                    (l.min(x), h.max(x))
                });
            let (walk_mean, _) = mean_se(p);
            let _ = writeln!(
                md,
                "| PF ({}), seeds {} | {} ({}-{}) | {} | | | | |",
                r.pf_particles,
                seeds.join(", "),
                cell(pooled.iter().sum::<f64>() / pooled.len() as f64, 3),
                cell(lo, 3),
                cell(hi, 3),
                cell(walk_mean, 3),
            );
        }
        md += "\nTable 1 (pooled over the walks): INS, MM (open loop) and MM/INS, the closed loop's match attempts and accepted matches.\n\n";
        md += "| solution | INS RMS m | MM success / RMS m / false acc. | MM/INS attempts | accepted | success | false acc. | MM/INS RMS m |\n";
        md += "|---|---|---|---|---|---|---|---|\n";
        for (name, f) in &b.configs {
            let success = if f.attempted > 0 {
                format!("{:.1} %", 100.0 * f.matches as f64 / f.attempted as f64)
            } else {
                "–".into()
            };
            let _ = writeln!(
                md,
                "| {name} | {} | {} % / {} / {} | {} | {} | {success} | {} | {} |",
                cell(f.ins_rms_m, 2),
                cell(100.0 * f.mm_success, 1),
                cell(f.mm_rms_m, 3),
                f.mm_false_accepts,
                f.attempted,
                f.matches,
                f.false_accepts,
                cell(f.pooled_rms_m, 3),
            );
        }
        md += "\n";
    }
    md
}

/// Whether `dir` holds exactly the extra walks `first..first+n` of every building, in the
/// buildings of `field_seed`.
fn has_walks(dir: &Path, buildings: &[String], first: usize, n: usize, field_seed: u64) -> bool {
    let Ok(manifest) = read_json(&dir.join("extra-manifest.json")) else {
        return false;
    };
    if manifest["field_seed"].as_u64().unwrap_or(0) != field_seed {
        return false;
    }
    let files: Vec<&str> = manifest["logs"]
        .as_array()
        .map(|l| l.iter().filter_map(|x| x["file"].as_str()).collect())
        .unwrap_or_default();
    buildings.iter().all(|b| {
        let names: Vec<String> = (first..first + n)
            .map(|k| format!("{b}/test-x{k:02}-"))
            .collect();
        names
            .iter()
            .all(|p| files.iter().any(|f| f.starts_with(p.as_str())))
            && files
                .iter()
                .filter(|f| f.starts_with(&format!("{b}/")))
                .count()
                == n
    })
}

/// Generates the walks when needed, runs every configuration and PF seed, prints the
/// tables.
pub fn run(root: &Path, args: SynthArgs) -> Result<()> {
    if args.walks == 0 || args.first == 0 {
        bail!("--walks and --first must be at least 1");
    }
    let last = args.first + args.walks - 1;
    let seed_prefix = if args.field_seed == 0 {
        String::new()
    } else {
        format!("f{}-", args.field_seed)
    };
    let dir = match &args.dir {
        Some(d) if d.is_relative() => root.join(d),
        Some(d) => d.clone(),
        None => root
            .join("target/synth")
            .join(format!("{seed_prefix}x{:02}-x{last:02}", args.first)),
    };
    let all: Vec<String> = ["A", "B", "C"].iter().map(|s| s.to_string()).collect();
    for b in &args.buildings {
        if !all.contains(b) {
            bail!("--buildings: no building {b:?} (A, B, C)");
        }
    }
    // Bad arguments before the minute of generating walks.
    let (configs, names) = crate::pool::configs_with_defaults(&args.config)?;
    let seeds = crate::pool::parse_seeds(&args.pf_seeds)?;
    if !has_walks(&dir, &all, args.first, args.walks, args.field_seed) {
        eprintln!(
            "synth: generating {} test walks per building into {}",
            args.walks,
            dir.display()
        );
        if dir.exists() {
            std::fs::remove_dir_all(&dir)
                .with_context(|| format!("{}: cannot clear", dir.display()))?;
        }
        crate::fixtures::run_extra(root, &dir, args.first, args.walks, 1.0, args.field_seed)?;
    } else {
        eprintln!("synth: the walks in {} (reused)", dir.display());
    }
    let magloc = match &args.magloc {
        Some(m) => m.clone(),
        None => magloc_binary(root)?,
    };
    let work = root
        .join("target/synth/runs")
        .join(std::process::id().to_string());
    std::fs::create_dir_all(&work).with_context(|| format!("{}: cannot create", work.display()))?;
    for &seed in &seeds {
        let cfg = work.join(format!("pf-seed{seed}.json"));
        std::fs::write(
            &cfg,
            format!(
                "{{\"baselines\": {{\"pf\": {{\"seed\": {seed}, \"particles\": {}}}, {CHEAP_GRID}}}}}",
                args.pf_particles
            ),
        )
        .with_context(|| format!("{}: cannot write", cfg.display()))?;
    }

    let mut tasks = Vec::new();
    for b in &args.buildings {
        // The PF runs first: they are the longest.
        for &seed in &seeds {
            tasks.push(Task {
                building: b.clone(),
                run: Run::PfSeed(seed),
            });
        }
        for ci in 0..configs.len() {
            tasks.push(Task {
                building: b.clone(),
                run: Run::Config(ci),
            });
        }
    }
    let n = tasks.len();
    let done = AtomicUsize::new(0);
    let start = Instant::now();
    eprintln!(
        "synth: {n} runs ({} buildings × ({} configs + {} PF seeds)), {} at once",
        args.buildings.len(),
        configs.len(),
        seeds.len(),
        args.jobs.max(1)
    );
    let results = crate::pool::run_all(&tasks, args.jobs, |i, t| {
        let t0 = Instant::now();
        let out = work.join(format!("run{i}"));
        let (label, r) = match &t.run {
            Run::Config(ci) => (
                format!("config {}", names[*ci]),
                demo_into(
                    &magloc,
                    root,
                    &out,
                    &t.building,
                    configs[*ci].as_deref(),
                    Some(&dir),
                    false,
                )
                .and_then(|v| figures(&v, "mm_ins")),
            ),
            Run::PfSeed(seed) => (
                format!("PF seed {seed}"),
                demo_into(
                    &magloc,
                    root,
                    &out,
                    &t.building,
                    Some(&work.join(format!("pf-seed{seed}.json"))),
                    Some(&dir),
                    true,
                )
                .and_then(|v| figures(&v, "pf")),
            ),
        };
        let _ = std::fs::remove_dir_all(&out);
        let k = done.fetch_add(1, Ordering::Relaxed) + 1;
        eprintln!(
            "synth: [{k}/{n}] building {}, {label}: {} ({:.1} s, {:.0} s total)",
            t.building,
            if r.is_ok() { "ok" } else { "FAILED" },
            t0.elapsed().as_secs_f64(),
            start.elapsed().as_secs_f64()
        );
        r.with_context(|| format!("building {}, {label}", t.building))
    });
    let _ = std::fs::remove_dir_all(&work);
    let results = results?;

    let mut buildings = Vec::new();
    for b in &args.buildings {
        let mut configs_out = Vec::new();
        let mut pf = Vec::new();
        for (t, f) in tasks.iter().zip(&results) {
            if &t.building != b {
                continue;
            }
            match t.run {
                Run::Config(ci) => configs_out.push((names[ci].clone(), f.clone())),
                Run::PfSeed(s) => pf.push((s, f.clone())),
            }
        }
        let walks = &configs_out[0].1.walks;
        if configs_out
            .iter()
            .map(|(_, f)| &f.walks)
            .chain(pf.iter().map(|(_, f)| &f.walks))
            .any(|w| w != walks)
        {
            bail!("building {b}: the runs list different walks");
        }
        buildings.push(BuildingFigures {
            building: b.clone(),
            configs: configs_out,
            pf,
        });
    }
    let report = SynthReport {
        dir: dir.display().to_string(),
        field_seed: args.field_seed,
        first: args.first,
        walks: args.walks,
        pf_particles: args.pf_particles,
        buildings,
    };
    crate::pool::finish(
        "synth",
        start,
        &markdown(&report),
        &report,
        args.json.as_deref(),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    fn figs(rms: &[f64]) -> RunFigures {
        RunFigures {
            walks: (0..rms.len()).map(|i| format!("w{i}")).collect(),
            rms_m: rms.to_vec(),
            pooled_rms_m: rms.iter().sum::<f64>() / rms.len() as f64,
            false_accepts: 0,
            ins_rms_m: 3.0,
            mm_rms_m: 0.5,
            attempted: 200,
            matches: 190,
            mm_success: 0.9,
            mm_false_accepts: 1,
        }
    }

    #[test]
    fn mean_and_standard_error() {
        let (m, se) = mean_se(&[1.0, 2.0, 3.0, 4.0]);
        assert!((m - 2.5).abs() < 1e-12);
        // sd = sqrt(5/3), se = sd / 2
        assert!((se - (5.0f64 / 3.0).sqrt() / 2.0).abs() < 1e-12);
        assert!(mean_se(&[]).0.is_nan());
        assert!(mean_se(&[1.0]).1.is_nan());
    }

    #[test]
    fn tables_pair_walks_against_the_defaults_and_the_pf_mean() {
        let report = SynthReport {
            dir: "d".into(),
            field_seed: 0,
            first: 1,
            walks: 3,
            pf_particles: 1000,
            buildings: vec![BuildingFigures {
                building: "B".into(),
                configs: vec![
                    ("defaults".into(), figs(&[0.30, 0.30, 0.30])),
                    ("x.json".into(), figs(&[0.20, 0.30, 0.40])),
                ],
                pf: vec![
                    (7, figs(&[0.20, 0.20, 0.20])),
                    (1, figs(&[0.30, 0.30, 0.30])),
                ],
            }],
        };
        let md = markdown(&report);
        // The PF's per-walk mean is 0.25: the defaults are +0.05 against it on every walk.
        assert!(
            md.contains(
                "| defaults | 0.300 | 0.300 | +0.000 ± 0.000 (0/0) | +0.050 ± 0.000 | 3 of 3 | 0 |"
            ),
            "{md}"
        );
        // x.json: −0.1, 0, +0.1 against the defaults (one better, one worse by > 10 %).
        assert!(
            md.contains(
                "| x.json | 0.300 | 0.300 | +0.000 ± 0.058 (1/1) | +0.050 ± 0.058 | 2 of 3 |"
            ),
            "{md}"
        );
        assert!(
            md.contains("| PF (1000), seeds 7, 1 | 0.250 (0.200-0.300) | 0.250 |"),
            "{md}"
        );
        assert!(md.contains("x01-x03"));
        assert!(
            md.contains(
                "| defaults | 3.00 | 90.0 % / 0.500 / 1 | 200 | 190 | 95.0 % | 0 | 0.300 |"
            ),
            "{md}"
        );
    }

    #[test]
    fn the_walk_check_wants_exactly_the_range() {
        let dir = tempfile::tempdir().unwrap();
        let bs = vec!["A".to_string()];
        assert!(!has_walks(dir.path(), &bs, 1, 2, 0), "no manifest");
        let mut manifest = serde_json::json!({"logs": [
            {"file": "A/test-x01-midrange-1.csv.gz"}, {"file": "A/test-x02-midrange-2.csv.gz"}]});
        std::fs::write(dir.path().join("extra-manifest.json"), manifest.to_string()).unwrap();
        assert!(has_walks(dir.path(), &bs, 1, 2, 0));
        assert!(!has_walks(dir.path(), &bs, 1, 3, 0), "too few");
        assert!(!has_walks(dir.path(), &bs, 2, 2, 0), "other range");
        assert!(!has_walks(dir.path(), &bs, 1, 1, 0), "more than asked");
        assert!(!has_walks(dir.path(), &bs, 1, 2, 3), "other field seed");
        manifest["field_seed"] = 3.into();
        std::fs::write(dir.path().join("extra-manifest.json"), manifest.to_string()).unwrap();
        assert!(has_walks(dir.path(), &bs, 1, 2, 3));
        assert!(
            !has_walks(dir.path(), &bs, 1, 2, 0),
            "the committed buildings'"
        );
    }
}

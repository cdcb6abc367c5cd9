//! `cargo xtask cv`: cross-validated evaluation of the real shared sets, so that a
//! default can be judged on every fold instead of on the single split of
//! `cargo xtask eval-shared`.
//!
//! - ILC site 1 F1 and F2: the path files sorted by name; fold k = 0..4 tests the files
//!   with index % 5 == k on a map of the others (fold 4 is eval-shared's split).
//! - IPIN 2023 floor 0: leave one repetition out; fold R = 1..4 tests the files
//!   `*repetition0R.txt` on a map of the other three repetitions.
//!
//! Every fold of every set runs through `magloc eval --json` once per configuration (the
//! defaults always first, then every `--config FILE`); `--jobs N` runs N `magloc`
//! processes at once. The tables go to stdout as markdown, progress to stderr, and
//! `--json OUT` writes the same figures machine-readable.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

use anyhow::{bail, Context, Result};
use serde::Serialize;
use serde_json::Value;

use crate::eval_shared::{magloc_binary, read_json, sorted_files};

/// A walk counts as "worse" when its MM/INS mean exceeds its INS mean by more than this
/// fraction.
const WORSE_FRACTION: f64 = 0.10;

/// Number of ILC folds.
const ILC_FOLDS: usize = 5;

/// The set families `--folds` selects.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum FoldFamily {
    /// ILC site 1 F1 and F2, 5 folds each.
    Ilc,
    /// IPIN 2023 floor 0, leave one repetition out (4 folds).
    Ipin,
}

/// `cargo xtask cv` arguments.
#[derive(Debug, clap::Args)]
pub struct CvArgs {
    /// The shared data folder (relative paths are taken from the workspace root).
    #[arg(long, default_value = DEFAULT_DATA)]
    data: PathBuf,
    /// A configuration file for `magloc eval --config` (repeatable); the defaults are
    /// always run too, as the first column.
    #[arg(long)]
    config: Vec<PathBuf>,
    /// Write every figure here as JSON.
    #[arg(long)]
    json: Option<PathBuf>,
    /// Which sets to cross-validate.
    #[arg(long, value_enum, value_delimiter = ',', default_values_t = [FoldFamily::Ilc, FoldFamily::Ipin])]
    folds: Vec<FoldFamily>,
    /// Number of `magloc` processes run at once.
    #[arg(long, default_value_t = 1)]
    jobs: usize,
    /// Use this `magloc` binary instead of building `target/release/magloc`.
    #[arg(long)]
    magloc: Option<PathBuf>,
    /// Also the offline smoothed closed loop (`magloc eval --smooth=MODE`, MODE
    /// `translate-sqrt` (the default), `translate` or `similarity`): a section `mm_ins_smoothed` after the tables, which
    /// stay as they are. It uses later fixes: not the causal `mm_ins`.
    #[arg(long, value_name = "MODE", num_args = 0..=1, require_equals = true, default_missing_value = "translate-sqrt")]
    smooth: Option<String>,
}

/// One fold: indices into the set's sorted file list.
#[derive(Debug, Clone, PartialEq, Eq)]
pub(crate) struct Fold {
    pub(crate) label: String,
    pub(crate) survey: Vec<usize>,
    pub(crate) test: Vec<usize>,
}

/// `k` folds of `n` files: fold `j` tests the files with index % k == j on a map of the
/// others.
pub(crate) fn modulo_folds(n: usize, k: usize) -> Vec<Fold> {
    (0..k)
        .map(|j| {
            let (test, survey): (Vec<usize>, Vec<usize>) = (0..n).partition(|i| i % k == j);
            Fold {
                label: format!("k={j}"),
                survey,
                test,
            }
        })
        .collect()
}

/// The repetition number `R` of an IPIN file name `..._repetition0R.txt`.
pub(crate) fn repetition_of(name: &str) -> Option<u32> {
    let rest = &name[name.rfind("repetition")? + "repetition".len()..];
    let digits: String = rest.chars().take_while(char::is_ascii_digit).collect();
    digits.parse().ok()
}

/// Leave one repetition out: one fold per repetition present (ascending), testing that
/// repetition's files on a map of the other repetitions. Names without a repetition are
/// in no fold.
pub(crate) fn repetition_folds(names: &[String]) -> Vec<Fold> {
    let reps: Vec<Option<u32>> = names.iter().map(|n| repetition_of(n)).collect();
    let mut present: Vec<u32> = reps.iter().flatten().copied().collect();
    present.sort_unstable();
    present.dedup();
    present
        .into_iter()
        .map(|r| {
            let mut fold = Fold {
                label: format!("rep {r}"),
                survey: Vec::new(),
                test: Vec::new(),
            };
            for (i, rep) in reps.iter().enumerate() {
                match rep {
                    Some(x) if *x == r => fold.test.push(i),
                    Some(_) => fold.survey.push(i),
                    None => {}
                }
            }
            fold
        })
        .collect()
}

/// One cross-validated set.
#[derive(Debug)]
pub(crate) struct Set {
    pub(crate) name: &'static str,
    pub(crate) format: &'static str,
    pub(crate) files: Vec<PathBuf>,
    pub(crate) folds: Vec<Fold>,
}

pub(crate) fn sets(data: &Path, families: &[FoldFamily]) -> Result<Vec<Set>> {
    let mut out = Vec::new();
    if families.contains(&FoldFamily::Ilc) {
        for (name, floor) in [("ILC F1", "F1"), ("ILC F2", "F2")] {
            let dir = data.join("ilc-site1").join(floor).join("path_data_files");
            if !dir.is_dir() {
                eprintln!("cv: {name}: {} is absent (skipped)", dir.display());
                continue;
            }
            let files = sorted_files(&dir, "txt")?;
            let folds = modulo_folds(files.len(), ILC_FOLDS);
            out.push(Set {
                name,
                format: "ilc",
                files,
                folds,
            });
        }
    }
    if families.contains(&FoldFamily::Ipin) {
        let dir = data.join("ipin2023-floor0");
        if dir.is_dir() {
            let files = sorted_files(&dir, "txt")?;
            let names: Vec<String> = files
                .iter()
                .map(|p| {
                    p.file_name()
                        .map(|n| n.to_string_lossy().into_owned())
                        .unwrap_or_default()
                })
                .collect();
            let folds = repetition_folds(&names);
            out.push(Set {
                name: "IPIN",
                format: "gsd",
                files,
                folds,
            });
        } else {
            eprintln!("cv: IPIN: {} is absent (skipped)", dir.display());
        }
    }
    // A set with fewer than two folds (or an empty one) cannot be cross-validated.
    out.retain(|s| {
        let ok = s.folds.len() >= 2
            && s.folds
                .iter()
                .all(|f| !f.survey.is_empty() && !f.test.is_empty());
        if !ok {
            eprintln!(
                "cv: {}: {} files do not make at least two non-empty folds (skipped)",
                s.name,
                s.files.len()
            );
        }
        ok
    });
    Ok(out)
}

/// One test walk of one fold.
#[derive(Debug, Clone, Serialize)]
pub(crate) struct Walk {
    log: String,
    distance_m: Option<f64>,
    ins_mean_m: Option<f64>,
    mm_ins_mean_m: Option<f64>,
    mm_ins_false_accepts: u64,
    #[serde(skip_serializing_if = "Option::is_none")]
    mm_ins_smoothed_mean_m: Option<f64>,
}

/// The figures of one `magloc eval` report.
#[derive(Debug, Clone, Serialize)]
pub(crate) struct FoldResult {
    pub(crate) fold: String,
    pub(crate) n_survey: usize,
    pub(crate) n_test: usize,
    pub(crate) ins_mean_m: Option<f64>,
    pub(crate) ins_p75_m: Option<f64>,
    pub(crate) mm_ins_mean_m: Option<f64>,
    pub(crate) mm_ins_p75_m: Option<f64>,
    pub(crate) mm_ins_false_accepts: u64,
    pub(crate) mm_false_accepts: u64,
    pub(crate) skipped_logs: usize,
    pub(crate) walks: Vec<Walk>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub(crate) mm_ins_smoothed_mean_m: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    mm_ins_smoothed_p75_m: Option<f64>,
}

pub(crate) fn fold_result(fold: &Fold, report: &Value) -> FoldResult {
    let sum = &report["summary"];
    let walks = report["tests"]
        .as_array()
        .into_iter()
        .flatten()
        .map(|t| Walk {
            log: t["log"].as_str().unwrap_or("?").to_string(),
            distance_m: t["distance_m"].as_f64(),
            ins_mean_m: t["solutions"]["ins"]["mean_m"].as_f64(),
            mm_ins_mean_m: t["solutions"]["mm_ins"]["mean_m"].as_f64(),
            mm_ins_false_accepts: t["solutions"]["mm_ins"]["false_accepts"]
                .as_u64()
                .unwrap_or(0),
            mm_ins_smoothed_mean_m: t["solutions"]["mm_ins_smoothed"]["mean_m"].as_f64(),
        })
        .collect();
    FoldResult {
        fold: fold.label.clone(),
        n_survey: fold.survey.len(),
        n_test: fold.test.len(),
        ins_mean_m: sum["ins"]["mean_m"].as_f64(),
        ins_p75_m: sum["ins"]["p75_m"].as_f64(),
        mm_ins_mean_m: sum["mm_ins"]["mean_m"].as_f64(),
        mm_ins_p75_m: sum["mm_ins"]["p75_m"].as_f64(),
        mm_ins_false_accepts: sum["mm_ins"]["false_accepts"].as_u64().unwrap_or(0),
        mm_false_accepts: sum["mm"]["false_accepts"].as_u64().unwrap_or(0),
        skipped_logs: report["skipped"].as_array().map_or(0, Vec::len),
        walks,
        mm_ins_smoothed_mean_m: sum["mm_ins_smoothed"]["mean_m"].as_f64(),
        mm_ins_smoothed_p75_m: sum["mm_ins_smoothed"]["p75_m"].as_f64(),
    }
}

/// Mean of the finite values (NaN when there are none).
fn mean(xs: impl IntoIterator<Item = Option<f64>>) -> f64 {
    let (mut s, mut n) = (0.0, 0usize);
    for x in xs.into_iter().flatten().filter(|x| x.is_finite()) {
        s += x;
        n += 1;
    }
    if n == 0 {
        f64::NAN
    } else {
        s / n as f64
    }
}

/// Sample standard deviation of the finite values (NaN with fewer than two).
fn std_dev(xs: &[Option<f64>]) -> f64 {
    let v: Vec<f64> = xs
        .iter()
        .flatten()
        .copied()
        .filter(|x| x.is_finite())
        .collect();
    if v.len() < 2 {
        return f64::NAN;
    }
    let m = v.iter().sum::<f64>() / v.len() as f64;
    (v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (v.len() - 1) as f64).sqrt()
}

/// One set under one configuration, over all its folds.
#[derive(Debug, Clone, Serialize)]
pub(crate) struct SetStats {
    pub(crate) set: String,
    pub(crate) config: String,
    /// Mean over folds of the fold's INS mean error.
    pub(crate) ins_mean_m: f64,
    /// Mean over folds of the fold's MM/INS mean error.
    pub(crate) mm_ins_mean_m: f64,
    /// `mm_ins_mean_m / ins_mean_m`.
    pub(crate) mm_ins_over_ins: f64,
    /// Mean over folds of the fold's MM/INS p75.
    pub(crate) mm_ins_p75_m: f64,
    /// Sample standard deviation of the folds' MM/INS means.
    pub(crate) mm_ins_mean_fold_sd_m: f64,
    /// The folds' MM/INS means, in fold order.
    pub(crate) fold_mm_ins_mean_m: Vec<Option<f64>>,
    /// Test walks over all folds (each walk once).
    pub(crate) walks: usize,
    /// Mean over walks of the per-walk INS mean error.
    pub(crate) pooled_ins_walk_mean_m: f64,
    /// Mean over walks of the per-walk MM/INS mean error.
    pub(crate) pooled_mm_ins_walk_mean_m: f64,
    /// Walks whose MM/INS mean exceeds their INS mean by more than 10 %.
    pub(crate) walks_worse_than_ins: usize,
    pub(crate) mm_ins_false_accepts: u64,
    pub(crate) mm_false_accepts: u64,
    pub(crate) skipped_logs: usize,
    pub(crate) folds: Vec<FoldResult>,
    /// The offline smoothed closed loop (`--smooth`), when its figures are there.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub(crate) smoothed: Option<SmoothedStats>,
}

/// The offline smoothed closed loop of one set under one configuration.
#[derive(Debug, Clone, Serialize)]
pub(crate) struct SmoothedStats {
    /// Mean over folds of the fold's smoothed mean error.
    mean_m: f64,
    /// `mean_m / ins_mean_m`.
    over_ins: f64,
    /// Mean over folds of the fold's smoothed p75.
    p75_m: f64,
    /// The folds' smoothed means, in fold order.
    fold_mean_m: Vec<Option<f64>>,
    /// Mean over folds of (smoothed − MM/INS) mean, and the standard error of those
    /// per-fold differences.
    delta_to_mm_ins_m: f64,
    delta_se_m: f64,
    /// Mean over walks of the per-walk smoothed mean error.
    pooled_walk_mean_m: f64,
    /// Walks whose smoothed mean is more than 10 % better / worse than their MM/INS mean.
    walks_better_than_mm_ins: usize,
    walks_worse_than_mm_ins: usize,
}

fn smoothed_stats(folds: &[FoldResult], ins_mean_m: f64) -> Option<SmoothedStats> {
    if folds.iter().all(|f| f.mm_ins_smoothed_mean_m.is_none()) {
        return None;
    }
    let fold_mean_m: Vec<Option<f64>> = folds.iter().map(|f| f.mm_ins_smoothed_mean_m).collect();
    let mean_m = mean(fold_mean_m.iter().copied());
    let d: Vec<Option<f64>> = folds
        .iter()
        .map(|f| Some(f.mm_ins_smoothed_mean_m? - f.mm_ins_mean_m?))
        .collect();
    let walks: Vec<&Walk> = folds.iter().flat_map(|f| &f.walks).collect();
    let count = |better: bool| {
        walks
            .iter()
            .filter(|w| match (w.mm_ins_smoothed_mean_m, w.mm_ins_mean_m) {
                (Some(s), Some(m)) if better => s < m * (1.0 - WORSE_FRACTION),
                (Some(s), Some(m)) => s > m * (1.0 + WORSE_FRACTION),
                _ => false,
            })
            .count()
    };
    Some(SmoothedStats {
        mean_m,
        over_ins: mean_m / ins_mean_m,
        p75_m: mean(folds.iter().map(|f| f.mm_ins_smoothed_p75_m)),
        delta_to_mm_ins_m: mean(d.iter().copied()),
        delta_se_m: std_dev(&d) / (d.len() as f64).sqrt(),
        fold_mean_m,
        pooled_walk_mean_m: mean(walks.iter().map(|w| w.mm_ins_smoothed_mean_m)),
        walks_better_than_mm_ins: count(true),
        walks_worse_than_mm_ins: count(false),
    })
}

pub(crate) fn set_stats(set: &str, config: &str, folds: Vec<FoldResult>) -> SetStats {
    let fold_mm: Vec<Option<f64>> = folds.iter().map(|f| f.mm_ins_mean_m).collect();
    let ins = mean(folds.iter().map(|f| f.ins_mean_m));
    let mm_ins = mean(fold_mm.iter().copied());
    let walks: Vec<&Walk> = folds.iter().flat_map(|f| &f.walks).collect();
    let worse = walks
        .iter()
        .filter(|w| match (w.ins_mean_m, w.mm_ins_mean_m) {
            (Some(i), Some(m)) => m > i * (1.0 + WORSE_FRACTION),
            _ => false,
        })
        .count();
    SetStats {
        set: set.to_string(),
        config: config.to_string(),
        ins_mean_m: ins,
        mm_ins_mean_m: mm_ins,
        mm_ins_over_ins: mm_ins / ins,
        mm_ins_p75_m: mean(folds.iter().map(|f| f.mm_ins_p75_m)),
        mm_ins_mean_fold_sd_m: std_dev(&fold_mm),
        fold_mm_ins_mean_m: fold_mm,
        walks: walks.len(),
        pooled_ins_walk_mean_m: mean(walks.iter().map(|w| w.ins_mean_m)),
        pooled_mm_ins_walk_mean_m: mean(walks.iter().map(|w| w.mm_ins_mean_m)),
        walks_worse_than_ins: worse,
        mm_ins_false_accepts: folds.iter().map(|f| f.mm_ins_false_accepts).sum(),
        mm_false_accepts: folds.iter().map(|f| f.mm_false_accepts).sum(),
        skipped_logs: folds.iter().map(|f| f.skipped_logs).sum(),
        smoothed: smoothed_stats(&folds, ins),
        folds,
    }
}

/// The per-config line: sum over sets and the difference to the defaults.
#[derive(Debug, Clone, Serialize)]
struct ConfigTotal {
    config: String,
    /// Sum over sets of the cross-validated MM/INS means.
    sum_mm_ins_mean_m: f64,
    /// Per set (same order as `sets`): MM/INS mean minus the defaults'.
    delta_to_defaults_m: Vec<f64>,
    /// Per set: standard error of the per-fold paired differences to the defaults
    /// (SD over folds / sqrt(folds)).
    delta_se_m: Vec<f64>,
    delta_sum_to_defaults_m: f64,
    /// The per-set standard errors combined as independent: sqrt(Σ SE²).
    delta_sum_se_m: f64,
    /// Per set: test walks whose MM/INS mean is more than 10 % better / worse than
    /// under the defaults.
    walks_better_than_defaults: Vec<usize>,
    walks_worse_than_defaults: Vec<usize>,
}

#[derive(Debug, Serialize)]
struct CvReport {
    data: String,
    configs: Vec<String>,
    sets: Vec<String>,
    /// `stats[set][config]`.
    stats: Vec<Vec<SetStats>>,
    totals: Vec<ConfigTotal>,
}

/// Standard error of the per-fold paired differences of `a` to `b` (NaN with fewer
/// than two folds).
fn paired_se(a: &SetStats, b: &SetStats) -> f64 {
    let d: Vec<Option<f64>> = a
        .fold_mm_ins_mean_m
        .iter()
        .zip(&b.fold_mm_ins_mean_m)
        .map(|(x, y)| Some((*x)? - (*y)?))
        .collect();
    std_dev(&d) / (d.len() as f64).sqrt()
}

/// Walks of `a` more than 10 % better and worse than the same walk in `b` (by log name).
fn walk_changes(a: &SetStats, b: &SetStats) -> (usize, usize) {
    let base: std::collections::HashMap<&str, f64> = b
        .folds
        .iter()
        .flat_map(|f| &f.walks)
        .filter_map(|w| Some((w.log.as_str(), w.mm_ins_mean_m?)))
        .collect();
    let (mut better, mut worse) = (0, 0);
    for w in a.folds.iter().flat_map(|f| &f.walks) {
        if let (Some(m), Some(&d)) = (w.mm_ins_mean_m, base.get(w.log.as_str())) {
            if m < d * (1.0 - WORSE_FRACTION) {
                better += 1;
            } else if m > d * (1.0 + WORSE_FRACTION) {
                worse += 1;
            }
        }
    }
    (better, worse)
}

fn totals(sets: &[String], configs: &[String], stats: &[Vec<SetStats>]) -> Vec<ConfigTotal> {
    let sum = |c: usize| stats.iter().map(|s| s[c].mm_ins_mean_m).sum::<f64>();
    configs
        .iter()
        .enumerate()
        .map(|(c, name)| {
            let se: Vec<f64> = (0..sets.len())
                .map(|s| paired_se(&stats[s][c], &stats[s][0]))
                .collect();
            let changes: Vec<(usize, usize)> = (0..sets.len())
                .map(|s| walk_changes(&stats[s][c], &stats[s][0]))
                .collect();
            ConfigTotal {
                config: name.clone(),
                sum_mm_ins_mean_m: sum(c),
                delta_to_defaults_m: (0..sets.len())
                    .map(|s| stats[s][c].mm_ins_mean_m - stats[s][0].mm_ins_mean_m)
                    .collect(),
                delta_sum_to_defaults_m: sum(c) - sum(0),
                delta_sum_se_m: se.iter().map(|x| x * x).sum::<f64>().sqrt(),
                delta_se_m: se,
                walks_better_than_defaults: changes.iter().map(|x| x.0).collect(),
                walks_worse_than_defaults: changes.iter().map(|x| x.1).collect(),
            }
        })
        .collect()
}

fn cell(x: f64, digits: usize) -> String {
    if x.is_finite() {
        format!("{x:.digits$}")
    } else {
        "-".into()
    }
}

fn signed(x: f64) -> String {
    if x.is_finite() {
        format!("{x:+.2}")
    } else {
        "-".into()
    }
}

fn markdown(r: &CvReport) -> String {
    let mut md = String::new();
    for (s, per_config) in r.sets.iter().zip(&r.stats) {
        let folds: Vec<&str> = per_config
            .first()
            .map(|c| c.folds.iter().map(|f| f.fold.as_str()).collect())
            .unwrap_or_default();
        let _ = writeln!(
            md,
            "### {s} ({} folds: {})\n\n\
             | config | INS mean | MM/INS mean | ÷ INS | MM/INS p75 | fold SD | per-fold MM/INS mean | walks | walk-mean INS | walk-mean MM/INS | worse > 10 % | false acc. |\n\
             |---|---|---|---|---|---|---|---|---|---|---|---|",
            folds.len(),
            folds.join(", ")
        );
        for st in per_config {
            let per_fold: Vec<String> = st
                .fold_mm_ins_mean_m
                .iter()
                .map(|x| cell(x.unwrap_or(f64::NAN), 2))
                .collect();
            let _ = writeln!(
                md,
                "| {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |",
                st.config,
                cell(st.ins_mean_m, 2),
                cell(st.mm_ins_mean_m, 2),
                cell(st.mm_ins_over_ins, 3),
                cell(st.mm_ins_p75_m, 2),
                cell(st.mm_ins_mean_fold_sd_m, 2),
                per_fold.join(" / "),
                st.walks,
                cell(st.pooled_ins_walk_mean_m, 2),
                cell(st.pooled_mm_ins_walk_mean_m, 2),
                st.walks_worse_than_ins,
                st.mm_ins_false_accepts,
            );
        }
        let skipped: usize = per_config.iter().map(|c| c.skipped_logs).sum();
        if skipped > 0 {
            let _ = writeln!(
                md,
                "\n{skipped} log(s) skipped by `magloc eval` (summed over configs and folds)."
            );
        }
        md.push('\n');
    }
    let _ = write!(
        md,
        "### Totals\n\nΔ = MM/INS mean minus the defaults' ± the standard error of the per-fold \
         paired differences; (b/w) = walks more than 10 % better / worse than under the defaults.\n\n\
         | config | Σ MM/INS mean |"
    );
    for s in &r.sets {
        let _ = write!(md, " Δ {s} |");
    }
    let _ = write!(md, " Δ Σ |\n|---|---|");
    for _ in &r.sets {
        md += "---|";
    }
    md += "---|\n";
    for t in &r.totals {
        let _ = write!(md, "| {} | {} |", t.config, cell(t.sum_mm_ins_mean_m, 2));
        for (s, d) in t.delta_to_defaults_m.iter().enumerate() {
            let _ = write!(
                md,
                " {} ± {} ({}/{}) |",
                signed(*d),
                cell(t.delta_se_m[s], 2),
                t.walks_better_than_defaults[s],
                t.walks_worse_than_defaults[s]
            );
        }
        let _ = writeln!(
            md,
            " {} ± {} |",
            signed(t.delta_sum_to_defaults_m),
            cell(t.delta_sum_se_m, 2)
        );
    }
    md += &smoothed_markdown(r);
    md
}

/// The section of the offline smoothed closed loop (empty without `--smooth`).
fn smoothed_markdown(r: &CvReport) -> String {
    let rows: Vec<(&String, &SetStats, &SmoothedStats)> = r
        .sets
        .iter()
        .zip(&r.stats)
        .flat_map(|(s, per_config)| {
            per_config
                .iter()
                .filter_map(move |st| Some((s, st, st.smoothed.as_ref()?)))
        })
        .collect();
    if rows.is_empty() {
        return String::new();
    }
    let mut md = String::from(
        "\n### mm_ins_smoothed (offline: uses later fixes, not the causal MM/INS)\n\n\
         Δ = smoothed minus MM/INS mean ± the standard error of the per-fold paired \
         differences; (b/w) = walks more than 10 % better / worse than their MM/INS.\n\n\
         | set | config | INS mean | MM/INS mean | smoothed mean | MM/INS ÷ INS | smoothed ÷ INS | MM/INS p75 | smoothed p75 | Δ (b/w) | per-fold smoothed mean | walk-mean smoothed |\n\
         |---|---|---|---|---|---|---|---|---|---|---|---|\n",
    );
    for (set, st, sm) in rows {
        let per_fold: Vec<String> = sm
            .fold_mean_m
            .iter()
            .map(|x| cell(x.unwrap_or(f64::NAN), 2))
            .collect();
        let _ = writeln!(
            md,
            "| {set} | {} | {} | {} | {} | {} | {} | {} | {} | {} ± {} ({}/{}) | {} | {} |",
            st.config,
            cell(st.ins_mean_m, 2),
            cell(st.mm_ins_mean_m, 2),
            cell(sm.mean_m, 2),
            cell(st.mm_ins_over_ins, 3),
            cell(sm.over_ins, 3),
            cell(st.mm_ins_p75_m, 2),
            cell(sm.p75_m, 2),
            signed(sm.delta_to_mm_ins_m),
            cell(sm.delta_se_m, 2),
            sm.walks_better_than_mm_ins,
            sm.walks_worse_than_mm_ins,
            per_fold.join(" / "),
            cell(sm.pooled_walk_mean_m, 2),
        );
    }
    md
}

/// One `magloc eval` run to do.
#[derive(Debug)]
struct Task {
    set: usize,
    fold: usize,
    config: usize,
}

fn run_one(
    magloc: &Path,
    set: &Set,
    fold: &Fold,
    config: Option<&Path>,
    smooth: Option<&str>,
    json: &Path,
) -> Result<Value> {
    let mut cmd = Command::new(magloc);
    cmd.args(["eval", "--quiet", "--format", set.format, "--survey"])
        .args(fold.survey.iter().map(|&i| &set.files[i]))
        .arg("--test")
        .args(fold.test.iter().map(|&i| &set.files[i]));
    if let Some(c) = config {
        cmd.arg("--config").arg(c);
    }
    if let Some(mode) = smooth {
        cmd.arg(format!("--smooth={mode}"));
    }
    run_eval_command(cmd, magloc, json)
}

/// Runs a `magloc eval` command built up to its options (`--json json` is added) and
/// returns its report, removing the file; the error names the binary and says why.
pub(crate) fn run_eval_command(mut cmd: Command, magloc: &Path, json: &Path) -> Result<Value> {
    cmd.arg("--json").arg(json);
    let out = cmd
        .output()
        .with_context(|| format!("running {}", magloc.display()))?;
    if !out.status.success() {
        bail!(
            "magloc eval failed ({}): {}",
            out.status,
            String::from_utf8_lossy(&out.stderr).trim()
        );
    }
    let report = read_json(json)?;
    let _ = std::fs::remove_file(json);
    Ok(report)
}

/// Where the shared data sets are looked for when `--data` is not given.
pub(crate) const DEFAULT_DATA: &str = "../shared/data";

/// The shared data folder (`data`, relative paths from the workspace root `root`), or
/// `None` after saying that the task `task` is skipped because the default folder
/// ([`DEFAULT_DATA`]) is absent. A folder named with `--data` that is not there is an
/// error: a mistyped path must not pass as a skipped run.
pub(crate) fn data_dir(root: &Path, data: &Path, task: &str) -> Result<Option<PathBuf>> {
    let full = if data.is_relative() {
        root.join(data)
    } else {
        data.to_path_buf()
    };
    if full.is_dir() {
        Ok(Some(full))
    } else if data == Path::new(DEFAULT_DATA) {
        println!(
            "{task}: {} is absent; nothing to evaluate (skipped)",
            full.display()
        );
        Ok(None)
    } else {
        bail!("{task}: --data {}: no such directory", full.display())
    }
}

/// Runs every fold of every set under every configuration; prints the tables.
pub fn run(root: &Path, args: CvArgs) -> Result<()> {
    let Some(data) = data_dir(root, &args.data, "cv")? else {
        return Ok(());
    };
    let sets = sets(&data, &args.folds)?;
    if sets.is_empty() {
        println!(
            "cv: no shared set under {}; nothing to evaluate (skipped)",
            data.display()
        );
        return Ok(());
    }
    let (configs, names) = crate::pool::configs_with_defaults(&args.config)?;
    let magloc = match &args.magloc {
        Some(m) => m.clone(),
        None => magloc_binary(root)?,
    };
    let work = root.join("target/cv").join(std::process::id().to_string());
    std::fs::create_dir_all(&work).with_context(|| format!("{}: cannot create", work.display()))?;

    let mut tasks = Vec::new();
    for (si, s) in sets.iter().enumerate() {
        for fi in 0..s.folds.len() {
            for ci in 0..configs.len() {
                tasks.push(Task {
                    set: si,
                    fold: fi,
                    config: ci,
                });
            }
        }
    }
    let n = tasks.len();
    let done = AtomicUsize::new(0);
    let start = Instant::now();
    eprintln!(
        "cv: {n} runs ({} folds over {} sets, × {} configs), {} at once",
        sets.iter().map(|s| s.folds.len()).sum::<usize>(),
        sets.len(),
        configs.len(),
        args.jobs.max(1)
    );
    let results = crate::pool::run_all(&tasks, args.jobs, |i, t| {
        let (s, fold) = (&sets[t.set], &sets[t.set].folds[t.fold]);
        let json = work.join(format!("{i}.json"));
        let t0 = Instant::now();
        let smooth = args.smooth.as_deref();
        let r = run_one(
            &magloc,
            s,
            fold,
            configs[t.config].as_deref(),
            smooth,
            &json,
        )
        .with_context(|| format!("{} fold {} config {}", s.name, fold.label, names[t.config]));
        let k = done.fetch_add(1, Ordering::Relaxed) + 1;
        eprintln!(
            "cv: [{k}/{n}] {} fold {}/{} ({}), config {}: {} ({:.1} s, {:.0} s total)",
            s.name,
            t.fold + 1,
            s.folds.len(),
            fold.label,
            names[t.config],
            if r.is_ok() { "ok" } else { "FAILED" },
            t0.elapsed().as_secs_f64(),
            start.elapsed().as_secs_f64()
        );
        r
    });
    let _ = std::fs::remove_dir(&work);
    let reports = results?;

    let mut stats = Vec::new();
    for (si, s) in sets.iter().enumerate() {
        let mut per_config = Vec::new();
        for (ci, name) in names.iter().enumerate() {
            let folds: Vec<FoldResult> = tasks
                .iter()
                .zip(&reports)
                .filter(|(t, _)| t.set == si && t.config == ci)
                .map(|(t, r)| fold_result(&s.folds[t.fold], r))
                .collect();
            per_config.push(set_stats(s.name, name, folds));
        }
        stats.push(per_config);
    }
    let set_names: Vec<String> = sets.iter().map(|s| s.name.to_string()).collect();
    let report = CvReport {
        data: data.display().to_string(),
        totals: totals(&set_names, &names, &stats),
        configs: names,
        sets: set_names,
        stats,
    };
    crate::pool::finish(
        "cv",
        start,
        &markdown(&report),
        &report,
        args.json.as_deref(),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every index in 0..n is tested by exactly one fold, and in each fold it is either
    /// a survey or a test file, never both, never neither.
    fn assert_partition(folds: &[Fold], n: usize) {
        let mut tested = vec![0usize; n];
        for f in folds {
            for &i in &f.test {
                tested[i] += 1;
                assert!(!f.survey.contains(&i), "{i} both survey and test");
            }
            let mut all: Vec<usize> = f.survey.iter().chain(&f.test).copied().collect();
            all.sort_unstable();
            assert_eq!(all, (0..n).collect::<Vec<_>>(), "fold {}", f.label);
        }
        assert!(tested.iter().all(|&c| c == 1), "{tested:?}");
    }

    #[test]
    fn modulo_folds_partition_and_match_eval_shared() {
        for n in [5, 7, 21, 106] {
            let folds = modulo_folds(n, 5);
            assert_eq!(folds.len(), 5);
            assert_partition(&folds, n);
            for (k, f) in folds.iter().enumerate() {
                assert!(f.test.iter().all(|i| i % 5 == k));
            }
            // Fold 4 is eval-shared's split: every 5th file, index 4, 9, ...
            let every_5th: Vec<usize> = (0..n).skip(4).step_by(5).collect();
            assert_eq!(folds[4].test, every_5th);
        }
    }

    #[test]
    fn repetition_folds_leave_one_repetition_out() {
        let mut names = Vec::new();
        for trial in 1..=5 {
            for rep in 1..=4 {
                names.push(format!(
                    "IPIN2023_T3_TrainingTrial0{trial}_repetition0{rep}.txt"
                ));
            }
        }
        names.sort();
        let folds = repetition_folds(&names);
        assert_eq!(folds.len(), 4);
        assert_partition(&folds, names.len());
        for (r, f) in (1..=4).zip(&folds) {
            assert_eq!(f.test.len(), 5);
            assert!(f
                .test
                .iter()
                .all(|&i| names[i].ends_with(&format!("repetition0{r}.txt"))));
            assert!(f
                .survey
                .iter()
                .all(|&i| !names[i].ends_with(&format!("repetition0{r}.txt"))));
        }
    }

    #[test]
    fn repetition_parsing() {
        assert_eq!(
            repetition_of("IPIN2023_T3_TrainingTrial01_repetition03.txt"),
            Some(3)
        );
        assert_eq!(repetition_of("x_repetition12.txt"), Some(12));
        assert_eq!(repetition_of("notes.txt"), None);
        // A file without a repetition is in no fold.
        let names = vec![
            "a_repetition01.txt".into(),
            "readme.txt".into(),
            "b_repetition02.txt".into(),
        ];
        let folds = repetition_folds(&names);
        assert_eq!(folds.len(), 2);
        assert!(folds
            .iter()
            .all(|f| !f.test.contains(&1) && !f.survey.contains(&1)));
    }

    /// A data folder with fake (empty) log files: ILC F1 with 7 walks, F2 with 1 (too
    /// few to fold), IPIN with 2 trials × 3 repetitions and a readme.
    #[test]
    fn sets_from_a_data_tree() {
        let root = std::env::temp_dir().join(format!("xtask-cv-test-{}", std::process::id()));
        let f1 = root.join("ilc-site1/F1/path_data_files");
        let f2 = root.join("ilc-site1/F2/path_data_files");
        let ipin = root.join("ipin2023-floor0");
        for d in [&f1, &f2, &ipin] {
            std::fs::create_dir_all(d).unwrap();
        }
        for i in 0..7 {
            std::fs::write(f1.join(format!("w{i}.txt")), "").unwrap();
        }
        std::fs::write(f1.join("notes.md"), "").unwrap();
        std::fs::write(f2.join("w0.txt"), "").unwrap();
        for t in 1..=2 {
            for r in 1..=3 {
                std::fs::write(ipin.join(format!("T{t}_repetition0{r}.txt")), "").unwrap();
            }
        }
        std::fs::write(ipin.join("readme.txt"), "").unwrap();
        let all = sets(&root, &[FoldFamily::Ilc, FoldFamily::Ipin]).unwrap();
        let only_ipin = sets(&root, &[FoldFamily::Ipin]).unwrap();
        let _ = std::fs::remove_dir_all(&root);
        let names: Vec<&str> = all.iter().map(|s| s.name).collect();
        assert_eq!(names, ["ILC F1", "IPIN"]);
        assert_eq!(all[0].files.len(), 7);
        assert_eq!(all[0].folds.len(), 5);
        assert_partition(&all[0].folds, 7);
        assert_eq!(all[1].format, "gsd");
        assert_eq!(all[1].folds.len(), 3);
        for f in &all[1].folds {
            assert_eq!((f.test.len(), f.survey.len()), (2, 4));
        }
        assert_eq!(only_ipin.len(), 1);
    }

    fn cv_args(data: &str) -> CvArgs {
        CvArgs {
            data: PathBuf::from(data),
            config: Vec::new(),
            json: None,
            folds: vec![FoldFamily::Ilc, FoldFamily::Ipin],
            jobs: 1,
            magloc: Some(PathBuf::from("/nonexistent/magloc")),
            smooth: None,
        }
    }

    #[test]
    fn absent_default_data_is_skipped() {
        // The root's ../shared/data does not exist: skipped, not an error.
        let root = Path::new("/nonexistent/magloc-root");
        assert!(run(root, cv_args(DEFAULT_DATA)).is_ok());
    }

    #[test]
    fn a_data_folder_named_but_absent_is_an_error() {
        let err = run(Path::new("."), cv_args("/nonexistent/magloc-shared-data")).unwrap_err();
        assert!(err.to_string().contains("no such directory"), "{err}");
    }

    fn report(walks: &[(f64, f64)], fa: u64) -> Value {
        let tests: Vec<Value> = walks
            .iter()
            .enumerate()
            .map(|(i, (ins, mi))| {
                serde_json::json!({"log": format!("w{i}"), "distance_m": 10.0,
                    "solutions": {"ins": {"mean_m": ins}, "mm_ins": {"mean_m": mi, "false_accepts": i}}})
            })
            .collect();
        let ins = walks.iter().map(|w| w.0).sum::<f64>() / walks.len() as f64;
        let mi = walks.iter().map(|w| w.1).sum::<f64>() / walks.len() as f64;
        serde_json::json!({
            "summary": {"ins": {"mean_m": ins, "p75_m": ins}, "mm_ins": {"mean_m": mi, "p75_m": 2.0 * mi, "false_accepts": fa}, "mm": {"false_accepts": 1}},
            "tests": tests, "skipped": []
        })
    }

    #[test]
    fn stats_pool_walks_and_average_folds() {
        let folds = modulo_folds(3, 2);
        let r0 = report(&[(4.0, 2.0), (2.0, 3.0)], 1);
        let r1 = report(&[(6.0, 6.5)], 2);
        let st = set_stats(
            "S",
            "defaults",
            vec![fold_result(&folds[0], &r0), fold_result(&folds[1], &r1)],
        );
        assert_eq!(st.walks, 3);
        // Fold means 2.5 and 6.5 → 4.5; INS 3 and 6 → 4.5.
        assert!((st.mm_ins_mean_m - 4.5).abs() < 1e-12);
        assert!((st.ins_mean_m - 4.5).abs() < 1e-12);
        assert!((st.mm_ins_p75_m - 9.0).abs() < 1e-12);
        // Walk means: MM/INS (2 + 3 + 6.5) / 3, INS 12 / 3.
        assert!((st.pooled_mm_ins_walk_mean_m - 11.5 / 3.0).abs() < 1e-12);
        assert!((st.pooled_ins_walk_mean_m - 4.0).abs() < 1e-12);
        // 3 > 2.2 is worse; 6.5 < 6.6 is not.
        assert_eq!(st.walks_worse_than_ins, 1);
        assert_eq!(st.mm_ins_false_accepts, 3);
        assert_eq!(st.mm_false_accepts, 2);
        let per_walk: Vec<u64> = st
            .folds
            .iter()
            .flat_map(|f| f.walks.iter().map(|w| w.mm_ins_false_accepts))
            .collect();
        assert_eq!(per_walk, vec![0, 1, 0]);
        let sets = vec!["S".to_string()];
        let configs = vec!["defaults".to_string(), "c".to_string()];
        // The other config: walk 0 10 % better than under the defaults, walk 1 within
        // 10 %, walk 2 worse; fold means 2.3 and 8.0 against 2.5 and 6.5.
        let o0 = report(&[(4.0, 1.5), (2.0, 3.1)], 0);
        let o1 = report(&[(6.0, 8.0)], 0);
        let other = set_stats(
            "S",
            "c",
            vec![fold_result(&folds[0], &o0), fold_result(&folds[1], &o1)],
        );
        let t = totals(&sets, &configs, &[vec![st, other]]);
        assert!((t[1].delta_to_defaults_m[0] - 0.65).abs() < 1e-12);
        assert!((t[1].delta_sum_to_defaults_m - 0.65).abs() < 1e-12);
        // Paired per-fold differences -0.2 and +1.5: SE = |1.7| / 2.
        assert!((t[1].delta_se_m[0] - 0.85).abs() < 1e-12);
        assert_eq!(t[1].walks_better_than_defaults, vec![1]);
        assert_eq!(t[1].walks_worse_than_defaults, vec![1]);
        assert!(t[0].delta_to_defaults_m[0].abs() < 1e-12);
        assert!(t[0].delta_se_m[0].abs() < 1e-12);
        assert_eq!(t[0].walks_worse_than_defaults, vec![0]);
    }

    #[test]
    fn smoothed_figures_only_with_smooth() {
        let folds = modulo_folds(3, 2);
        // Walk means (INS, MM/INS, smoothed).
        let rep = |walks: &[(f64, f64, f64)]| {
            let mut r = report(&walks.iter().map(|w| (w.0, w.1)).collect::<Vec<_>>(), 0);
            let n = walks.len() as f64;
            let sm = walks.iter().map(|w| w.2).sum::<f64>() / n;
            r["summary"]["mm_ins_smoothed"] = serde_json::json!({"mean_m": sm, "p75_m": 2.0 * sm});
            for (t, w) in r["tests"].as_array_mut().unwrap().iter_mut().zip(walks) {
                t["solutions"]["mm_ins_smoothed"] = serde_json::json!({"mean_m": w.2});
            }
            r
        };
        let r0 = rep(&[(4.0, 2.0, 1.0), (2.0, 3.0, 3.0)]);
        let r1 = rep(&[(6.0, 6.0, 7.0)]);
        let st = set_stats(
            "S",
            "defaults",
            vec![fold_result(&folds[0], &r0), fold_result(&folds[1], &r1)],
        );
        let sm = st.smoothed.as_ref().unwrap();
        // Fold means 2 and 7 → 4.5; MM/INS 2.5 and 6 → 4.25; INS 3 and 6 → 4.5.
        assert!((sm.mean_m - 4.5).abs() < 1e-12);
        assert!((sm.over_ins - 1.0).abs() < 1e-12);
        assert!((sm.p75_m - 9.0).abs() < 1e-12);
        // Per-fold differences -0.5 and +1.0.
        assert!((sm.delta_to_mm_ins_m - 0.25).abs() < 1e-12);
        assert!((sm.delta_se_m - 0.75).abs() < 1e-12);
        assert_eq!(
            (sm.walks_better_than_mm_ins, sm.walks_worse_than_mm_ins),
            (1, 1)
        );
        let cv = |stats: Vec<Vec<SetStats>>| CvReport {
            data: String::new(),
            configs: vec!["defaults".into()],
            sets: vec!["S".into()],
            totals: totals(&["S".to_string()], &["defaults".to_string()], &stats),
            stats,
        };
        let with = markdown(&cv(vec![vec![st]]));
        assert!(with.contains("### mm_ins_smoothed"), "{with}");
        // Without the smoothed figures: no section, and the JSON has no smoothed field.
        let plain = set_stats(
            "S",
            "defaults",
            vec![fold_result(&folds[0], &report(&[(4.0, 2.0)], 0))],
        );
        assert!(plain.smoothed.is_none());
        let json = serde_json::to_string(&plain).unwrap();
        assert!(!json.contains("smoothed"), "{json}");
        assert!(!markdown(&cv(vec![vec![plain]])).contains("smoothed"));
    }
}

//! `cargo xtask bench`: every solution side by side, in one run, on the same data with the
//! same INS: `ins`, `mm`, `mm_ins` (the paper's) and the baselines `pf`, `pdr_gait`,
//! `grid`, through the `magloc` command line (`demo --baselines` on the synthetic
//! buildings, `eval --baselines` on each shared real set present under `../shared/data`,
//! split as shared/docs/evaluation.md defines it: ILC F1 and F2, IPIN 2023 floor 0
//! repetitions 1-3 → 4 and the cross-device 3, 4, 1 → 2, the splits of
//! `cargo xtask eval-shared`). One `magloc` process at a time, each
//! single-threaded. Then the particle count the PF needs to match MM/INS (a sweep on
//! buildings A and B). Prints the tables and rewrites the `## baselines and bench`
//! section of docs/results.md.

use std::path::{Path, PathBuf};
use std::process::Command;

use anyhow::{bail, Context, Result};
use clap::Args;
use serde_json::Value;

use crate::eval_shared::{read_json, splits, Split};

/// Arguments of `cargo xtask bench`.
#[derive(Debug, Args)]
pub struct BenchArgs {
    /// The shared data folder (skipped with a message when absent).
    #[arg(long, default_value = "../shared/data")]
    data: PathBuf,
    /// Synthetic buildings to evaluate.
    #[arg(long, value_delimiter = ',', default_value = "A,B,C")]
    buildings: Vec<String>,
    /// Real sets to evaluate, by the split ids of `cargo xtask eval-shared` (a set whose
    /// directory is absent is skipped with a message; `--sets none` for none).
    #[arg(
        long,
        value_delimiter = ',',
        default_value = "ilc-f1,ilc-f2,ipin-rep4,ipin-rep2"
    )]
    sets: Vec<String>,
    /// Particle counts of the sweep.
    #[arg(long, value_delimiter = ',', default_value = "250,1000,4000,16000")]
    particles: Vec<usize>,
    /// Buildings of the sweep.
    #[arg(long, value_delimiter = ',', default_value = "A,B")]
    sweep_buildings: Vec<String>,
    /// Further PF seeds (`baselines.pf.seed`) run at 1000 particles on every synthetic
    /// building beside the default seed, for the PF's spread against the deterministic
    /// MM/INS; `--pf-seeds none` for none.
    #[arg(long, value_delimiter = ',', default_value = "1,2,3,4,5")]
    pf_seeds: Vec<String>,
    /// `integration.tracking_after_accepted` of the tracking variant (the paper's matcher
    /// after this many accepted matches in a row), run on every synthetic building beside
    /// the defaults; 0 = no variant.
    #[arg(long, default_value_t = 3)]
    tracking_after: usize,
    /// Print only; leave docs/results.md alone.
    #[arg(long)]
    no_write: bool,
    /// Use this `magloc` binary instead of building `target/release/magloc`.
    #[arg(long)]
    magloc: Option<PathBuf>,
    /// Write docs/results.md under this workspace root instead of this one.
    #[arg(long)]
    root: Option<PathBuf>,
    /// The commit the `magloc` binary was built from, for the section's first line
    /// (default: `git rev-parse --short HEAD` in the root, marked when the tree has
    /// uncommitted changes).
    #[arg(long)]
    commit: Option<String>,
}

/// `git rev-parse --short HEAD` in `root`, with " + uncommitted changes" when tracked
/// files differ from it; `None` outside a git checkout.
fn git_commit(root: &Path) -> Option<String> {
    let git = |args: &[&str]| {
        Command::new("git")
            .current_dir(root)
            .args(args)
            .output()
            .ok()
            .filter(|o| o.status.success())
            .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string())
    };
    let head = git(&["rev-parse", "--short", "HEAD"])?;
    let dirty =
        git(&["status", "--porcelain", "--untracked-files=no"]).is_some_and(|s| !s.is_empty());
    Some(if dirty {
        format!("{head} + uncommitted changes")
    } else {
        head
    })
}

/// The solutions in table order, with labels.
const SOLUTIONS: [(&str, &str); 6] = [
    ("ins", "INS"),
    ("mm", "MM"),
    ("mm_ins", "MM/INS"),
    ("pf", "PF (1000)"),
    ("pdr_gait", "gait PDR"),
    ("grid", "grid"),
];

fn run_magloc(magloc: &Path, root: &Path, args: &[String]) -> Result<()> {
    let out = Command::new(magloc)
        .current_dir(root)
        .arg("--quiet")
        .args(args)
        .output()
        .with_context(|| format!("running magloc {}", args.join(" ")))?;
    if !out.status.success() {
        bail!(
            "magloc {} failed: {}",
            args.first().map_or("", |s| s.as_str()),
            String::from_utf8_lossy(&out.stderr)
        );
    }
    Ok(())
}

/// `magloc demo --baselines` on one building; its report.
fn demo(magloc: &Path, root: &Path, work: &Path, b: &str, config: Option<&Path>) -> Result<Value> {
    let out = work.join(match config {
        Some(c) => format!(
            "{b}-{}",
            c.file_stem()
                .map_or("cfg".into(), |s| s.to_string_lossy().into_owned())
        ),
        None => b.to_string(),
    });
    demo_into(magloc, root, &out, b, config, None, true)
}

/// `magloc demo [--baselines] --buildings B [--fixtures DIR] [--config C] --out OUT`; the
/// building's part of its report.
pub(crate) fn demo_into(
    magloc: &Path,
    root: &Path,
    out: &Path,
    b: &str,
    config: Option<&Path>,
    fixtures: Option<&Path>,
    baselines: bool,
) -> Result<Value> {
    let mut args = vec!["demo".to_string()];
    if baselines {
        args.push("--baselines".into());
    }
    args.extend([
        "--buildings".into(),
        b.into(),
        "--out".into(),
        out.display().to_string(),
    ]);
    if let Some(f) = fixtures {
        args.push("--fixtures".into());
        args.push(f.display().to_string());
    }
    if let Some(c) = config {
        args.push("--config".into());
        args.push(c.display().to_string());
    }
    run_magloc(magloc, root, &args)?;
    let report = read_json(&out.join("report.json"))?;
    report["buildings"]
        .get(b)
        .cloned()
        .with_context(|| format!("building {b} missing from the demo report"))
}

/// The table's name of a real set (split id of `eval_shared::splits`).
fn set_label(id: &str) -> String {
    match id {
        "ilc-f1" => "ILC F1".into(),
        "ilc-f2" => "ILC F2".into(),
        "ipin-rep4" => "IPIN rep 1-3 → 4".into(),
        "ipin-rep2" => "IPIN rep 3,4,1 → 2".into(),
        other => other.into(),
    }
}

/// `magloc eval --baselines` on one real split; its report and the command for the table.
fn eval_split(magloc: &Path, root: &Path, work: &Path, s: &Split) -> Result<(Value, String)> {
    let json = work.join(format!("{}.json", s.id));
    let mut a = vec!["eval".to_string(), "--format".into(), s.format.into()];
    a.push("--survey".into());
    a.extend(s.survey.iter().map(|p| p.display().to_string()));
    a.push("--test".into());
    a.extend(s.test.iter().map(|p| p.display().to_string()));
    a.extend([
        "--baselines".into(),
        "--json".into(),
        json.display().to_string(),
    ]);
    run_magloc(magloc, root, &a)?;
    let command = format!(
        "magloc eval --format {} --survey <{} survey logs> --test <{} test logs> --baselines",
        s.format,
        s.survey.len(),
        s.test.len()
    );
    Ok((read_json(&json)?, command))
}

fn num(v: &Value) -> f64 {
    v.as_f64().unwrap_or(f64::NAN)
}

fn cell(v: f64, digits: usize) -> String {
    if v.is_finite() {
        format!("{v:.digits$}")
    } else {
        "–".into()
    }
}

/// One data set's rows of the main table, and its cost-ratio row.
fn rows(name: &str, report: &Value, command: &str) -> (String, String) {
    rows_of(name, report, command, &SOLUTIONS)
}

/// [`rows`] for the given solutions of the report.
fn rows_of(
    name: &str,
    report: &Value,
    command: &str,
    solutions: &[(&str, &str)],
) -> (String, String) {
    let mut s = String::new();
    let t = &report["timing"];
    for &(key, label) in solutions {
        let Some(sol) = report["summary"].get(key) else {
            continue;
        };
        // `ins` and `mm` come out of the same navigator pass as `mm_ins`.
        let timing = match key {
            "ins" | "mm" => None,
            k => t.get(k),
        };
        let (secs, rtf, us) = match timing {
            Some(tm) => {
                let secs = num(&tm["seconds"]);
                let updates = num(&tm["updates"]);
                let us = if updates > 0.0 {
                    1e6 * secs / updates
                } else {
                    f64::NAN
                };
                (
                    cell(secs, 3),
                    cell(num(&tm["realtime_factor"]), 0),
                    cell(us, 0),
                )
            }
            None => ("(in MM/INS)".into(), "".into(), "".into()),
        };
        let ok = sol
            .get("match_success_rate")
            .map(|r| format!("{:.0} %", 100.0 * num(r)))
            .unwrap_or_default();
        s += &format!(
            "| {name} | {label} | {} | {} | {} | {ok} | {secs} | {rtf} | {us} |\n",
            cell(num(&sol["mean_m"]), 2),
            cell(num(&sol["rms_m"]), 2),
            cell(num(&sol["p75_m"]), 2),
        );
    }
    let sec = |k: &str| num(&t[k]["seconds"]);
    let (pf, mi, pdr) = (sec("pf"), sec("mm_ins"), sec("pdr"));
    // The closed loop alone (one INS/PDR, as the PF has), when the report has it.
    let only = t
        .get("mm_ins_only")
        .map_or(f64::NAN, |x| num(&x["seconds"]));
    let rms = |k: &str| num(&report["summary"][k]["rms_m"]);
    let ratio = format!(
        "| {name} | {} | {} | {} | {} | {} | {} | {} | {} | {} | `{command}` |\n",
        cell(pf, 3),
        cell(mi, 3),
        cell(only, 3),
        cell(pdr, 3),
        cell(pf / mi, 2),
        cell(pf / only, 2),
        cell((pf - pdr) / (only - pdr), 2),
        cell(rms("pf"), 2),
        cell(rms("mm_ins"), 2),
    );
    (s, ratio)
}

/// Runs the bench (see the module docs).
pub fn run(root: &Path, args: BenchArgs) -> Result<()> {
    let magloc = match &args.magloc {
        Some(m) => m.clone(),
        None => crate::eval_shared::magloc_binary(root)?,
    };
    let root = args.root.as_deref().unwrap_or(root);
    let commit = args
        .commit
        .clone()
        .or_else(|| git_commit(root))
        .unwrap_or_else(|| "unknown commit".into());
    let work = root.join("target/bench");
    std::fs::create_dir_all(&work).with_context(|| format!("{}: cannot create", work.display()))?;
    let mut main_rows = String::new();
    let mut ratio_rows = String::new();
    let mut notes = Vec::new();
    let mut pf1000: Vec<(String, Value)> = Vec::new();
    for b in &args.buildings {
        eprintln!("bench: building {b}");
        let r = demo(&magloc, root, &work, b, None)?;
        let (m, q) = rows(
            &format!("synthetic {b}"),
            &r,
            &format!("magloc demo --baselines --buildings {b}"),
        );
        main_rows += &m;
        ratio_rows += &q;
        pf1000.push((b.clone(), r));
    }
    // The paper's matcher while tracking: same buildings, same PF, one more run each.
    if args.tracking_after > 0 {
        let n = args.tracking_after;
        let cfg = work.join(format!("tracking{n}.json"));
        std::fs::write(
            &cfg,
            format!("{{\"navigator\": {{\"integration\": {{\"tracking_after_accepted\": {n}}}}}}}"),
        )
        .with_context(|| format!("{}: cannot write", cfg.display()))?;
        for b in &args.buildings {
            eprintln!("bench: building {b}, tracking after {n} accepted matches");
            let r = demo(&magloc, root, &work, b, Some(&cfg))?;
            let (m, q) = rows_of(
                &format!("synthetic {b}, tracking {n}"),
                &r,
                &format!("magloc demo --baselines --buildings {b} --config tracking{n}.json"),
                &[("mm_ins", "MM/INS"), ("pf", "PF (1000)")],
            );
            main_rows += &m;
            ratio_rows += &q;
        }
    }
    let data = if args.data.is_relative() {
        root.join(&args.data)
    } else {
        args.data.clone()
    };
    let present = if args.sets.iter().any(|x| x != "none") {
        splits(&data)?
    } else {
        Vec::new()
    };
    for id in args.sets.iter().filter(|x| *x != "none") {
        let Some(split) = present.iter().find(|s| &s.id == id) else {
            let msg = format!("{id}: its data is absent under {}, skipped", data.display());
            eprintln!("bench: {msg}");
            notes.push(msg);
            continue;
        };
        eprintln!(
            "bench: {id} ({} survey, {} test logs)",
            split.survey.len(),
            split.test.len()
        );
        let (r, command) = eval_split(&magloc, root, &work, split)?;
        let (m, q) = rows(&set_label(id), &r, &command);
        main_rows += &m;
        ratio_rows += &q;
    }
    // Particle sweep.
    let mut sweep_rows = String::new();
    for b in &args.sweep_buildings {
        for &n in &args.particles {
            let r = match pf1000.iter().find(|(name, _)| name == b) {
                Some((_, r)) if n == 1000 => r.clone(),
                _ => {
                    eprintln!("bench: building {b}, {n} particles");
                    let cfg = work.join(format!("pf{n}.json"));
                    std::fs::write(
                        &cfg,
                        format!("{{\"baselines\": {{\"pf\": {{\"particles\": {n}}}}}}}"),
                    )
                    .with_context(|| format!("{}: cannot write", cfg.display()))?;
                    demo(&magloc, root, &work, b, Some(&cfg))?
                }
            };
            let pf = &r["summary"]["pf"];
            let mi = &r["summary"]["mm_ins"];
            let t = &r["timing"];
            sweep_rows += &format!(
                "| {b} | {n} | {} | {} | {} | {} | {} | {} | {} |\n",
                cell(num(&pf["mean_m"]), 2),
                cell(num(&pf["rms_m"]), 2),
                cell(num(&pf["p75_m"]), 2),
                cell(num(&mi["rms_m"]), 2),
                cell(num(&t["pf"]["seconds"]), 3),
                cell(num(&t["mm_ins"]["seconds"]), 3),
                cell(num(&t["pf"]["seconds"]) / num(&t["mm_ins"]["seconds"]), 2),
            );
        }
    }
    let seeds = crate::pool::parse_seeds(&args.pf_seeds)?;
    let seed_rows = pf_seed_rows(&magloc, root, &work, &pf1000, &seeds)?;
    let mut md = String::from("## baselines and bench\n\n");
    md += &format!(
        "Figures below: `cargo xtask bench` with `magloc` built from {commit}. The section \
         is rewritten by the command; the discussion is in `## baselines: findings`.\n\n"
    );
    md += "`cargo xtask bench` (one `magloc` process at a time, each single-threaded, on a \
           2-core machine shared with other jobs: times are noisy, ratios within a row are \
           from the same run). Solutions: `ins`, `mm`, `mm_ins` of the paper; `pf` particle \
           filter on single-point likelihood (1000 particles, update every 0.1 m, σ = 2 µT); \
           `pdr_gait` step-and-heading PDR; `grid` exhaustive search of eq. 17 (±2 m, ±3°, \
           0.1 m / 0.5° then refined) placing the INS track open loop like `mm`. Seconds = \
           processing of all test walks; `ins` and `mm` come from the MM/INS pass (the \
           navigator runs both loops, i.e. two INS/PDRs and two matchers); µs/update = \
           seconds per match attempt (MM/INS), per weight update (PF), per grid search, \
           per step (gait PDR). Real sets: the splits of shared/docs/evaluation.md as \
           `cargo xtask eval-shared` builds them (ILC: files sorted, every 5th a test walk; \
           IPIN 2023 floor 0: repetitions 1-3 survey, 4 test, and the cross-device 3, 4, 1 \
           survey, 2 test). Rows `synthetic X, tracking N`: the same building with \
           `{\"navigator\": {\"integration\": {\"tracking_after_accepted\": N}}}` \
           (tracking3.json for N = 3): after N closed-loop matches accepted in a row the \
           paper's matcher (one Gauss-Newton descent from the INS placement on the 0.1 m \
           map, no search, no coarse levels) until a rejection; the PF run again beside \
           it.\n\n";
    md += "| data | solution | mean m | RMS m | p75 m | match ok | seconds | real-time × | µs/update |\n";
    md += "|---|---|---|---|---|---|---|---|---|\n";
    md += &main_rows;
    md += "\nCost pair by pair (same run). `MM/INS s` = the navigator's whole pass (all three \
           solutions: two INS/PDRs, two matchers); `MM/INS only s` = a second pass with the \
           closed loop alone (`integration.open_loop` off: one INS/PDR and its matcher, as \
           the PF has one INS/PDR; timing `mm_ins_only` of the report); `PDR` = a bare \
           INS/PDR pass over the same walks; `above INS` = (PF − PDR) / (MM/INS only − \
           PDR), the cost of the filter against the cost of matching.\n\n";
    md += "| data | PF s | MM/INS s | MM/INS only s | PDR s | PF / MM/INS | PF / MM/INS only | above INS | PF RMS m | MM/INS RMS m | command |\n";
    md += "|---|---|---|---|---|---|---|---|---|---|---|\n";
    md += &ratio_rows;
    md += "\nParticle count sweep (`magloc demo --baselines --buildings A` (and `B`) `--config pfN.json` \
           with `{\"baselines\": {\"pf\": {\"particles\": N}}}`):\n\n";
    md += "| building | particles | PF mean m | PF RMS m | PF p75 m | MM/INS RMS m | PF s | MM/INS s | PF / MM/INS |\n";
    md += "|---|---|---|---|---|---|---|---|---|\n";
    md += &sweep_rows;
    if !seed_rows.is_empty() {
        let list: Vec<String> = seeds.iter().map(u64::to_string).collect();
        md += &format!(
            "\nThe PF's seed (`magloc demo --baselines --buildings X --config seedN.json` with \
             `{{\"baselines\": {{\"pf\": {{\"seed\": N}}}}}}`, 1000 particles; the default seed \
             (`magloc config`: `baselines.pf.seed`) is the main table's): PF RMS m per seed \
             (the default, then {}), their mean and range, against MM/INS (deterministic); \
             `PF better` = seeds whose RMS is below MM/INS's.\n\n",
            list.join(", ")
        );
        md += "| building | PF RMS m, default seed | PF RMS m, other seeds | PF mean m | PF min-max m | MM/INS RMS m | PF better |\n";
        md += "|---|---|---|---|---|---|---|\n";
        md += &seed_rows;
    }
    for n in &notes {
        md += &format!("\n{n}\n");
    }
    println!("{md}");
    if !args.no_write {
        write_section(&root.join("docs/results.md"), &md)?;
        eprintln!("bench: docs/results.md updated");
    }
    Ok(())
}

/// The PF-seed table's rows: per building of `runs` (the default seed's demo reports),
/// the PF at each of `seeds` against MM/INS.
fn pf_seed_rows(
    magloc: &Path,
    root: &Path,
    work: &Path,
    runs: &[(String, Value)],
    seeds: &[u64],
) -> Result<String> {
    let mut rows = String::new();
    if seeds.is_empty() {
        return Ok(rows);
    }
    for (b, r) in runs {
        let mut rms = vec![num(&r["summary"]["pf"]["rms_m"])];
        for &seed in seeds {
            eprintln!("bench: building {b}, PF seed {seed}");
            let cfg = work.join(format!("seed{seed}.json"));
            std::fs::write(
                &cfg,
                format!("{{\"baselines\": {{\"pf\": {{\"seed\": {seed}}}}}}}"),
            )
            .with_context(|| format!("{}: cannot write", cfg.display()))?;
            let s = demo(magloc, root, work, b, Some(&cfg))?;
            rms.push(num(&s["summary"]["pf"]["rms_m"]));
        }
        let mm_ins = num(&r["summary"]["mm_ins"]["rms_m"]);
        let mean = rms.iter().sum::<f64>() / rms.len() as f64;
        let (lo, hi) = rms
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), &x| {
                (l.min(x), h.max(x))
            });
        let others: Vec<String> = rms[1..].iter().map(|&x| cell(x, 3)).collect();
        rows += &format!(
            "| {b} | {} | {} | {} | {}-{} | {} | {} of {} |\n",
            cell(rms[0], 3),
            others.join(" / "),
            cell(mean, 3),
            cell(lo, 3),
            cell(hi, 3),
            cell(mm_ins, 3),
            rms.iter().filter(|&&x| x < mm_ins).count(),
            rms.len()
        );
    }
    Ok(rows)
}

/// Replaces the `## baselines and bench` section of `path` (up to the next `## ` heading)
/// with `md`, or appends it.
fn write_section(path: &Path, md: &str) -> Result<()> {
    let text = std::fs::read_to_string(path).unwrap_or_default();
    let head = "## baselines and bench\n";
    let out = match text.find(head) {
        Some(start) => {
            let rest = &text[start + head.len()..];
            let end = rest
                .find("\n## ")
                .map_or(text.len(), |i| start + head.len() + i + 1);
            format!("{}{}{}", &text[..start], md.trim_end_matches('\n'), {
                let tail = &text[end..];
                if tail.is_empty() {
                    "\n".to_string()
                } else {
                    format!("\n\n{tail}")
                }
            })
        }
        None => {
            let sep = if text.ends_with("\n\n") || text.is_empty() {
                ""
            } else if text.ends_with('\n') {
                "\n"
            } else {
                "\n\n"
            };
            format!("{text}{sep}{}\n", md.trim_end_matches('\n'))
        }
    };
    std::fs::write(path, out).with_context(|| format!("{}: cannot write", path.display()))
}

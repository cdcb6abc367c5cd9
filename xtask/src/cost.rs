//! `cargo xtask cost`: issue 7's cost ratio in instructions, which a shared machine's wall
//! time cannot give to within a few per cent (two `xtask bench` runs of one binary gave
//! 6.46 and 4.97 ×; docs/results.md, session 22).
//!
//! Per synthetic building, one `magloc demo --baselines` under valgrind's callgrind, with
//! the configuration given (the closed loop alone: `integration.open_loop` off; the grid
//! baseline reduced to one cell, it is not compared here). From callgrind's inclusive
//! costs: the PF's run (`baselines::runner::run_pf`), the INS/PDR alone (`run_pdr`) and
//! the navigator's closed-loop pass (`fusion::runner::run_on`, which the demo calls
//! twice; `run_on_observed` where LTO inlined it). The ratio is the PF's instructions
//! above the PDR over the closed loop's above the PDR: what each adds to the INS they
//! share. The same measurement as `xtask/scripts/cgratio.sh`. Needs `valgrind` and
//! `callgrind_annotate`; without them it says so and does nothing.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::Command;

use anyhow::{bail, Context, Result};
use clap::Args;
use serde_json::Value;

/// Arguments of `cargo xtask cost`.
#[derive(Debug, Args)]
pub struct CostArgs {
    /// Synthetic buildings to measure.
    #[arg(long, value_delimiter = ',', default_value = "A,B,C")]
    buildings: Vec<String>,
    /// A configuration file (TOML or JSON, as `magloc --config`), e.g.
    /// docs/configs/cost50.json; default: the defaults.
    #[arg(long)]
    config: Option<PathBuf>,
    /// Use this `magloc` binary instead of building `target/release/magloc`.
    #[arg(long)]
    magloc: Option<PathBuf>,
    /// Callgrind's outputs and the demo reports go here (default: target/cost).
    #[arg(long)]
    out: Option<PathBuf>,
}

/// Runs `cargo xtask cost`.
pub fn run(root: &Path, args: CostArgs) -> Result<()> {
    for tool in ["valgrind", "callgrind_annotate"] {
        // Found when it runs at all (`callgrind_annotate --version` exits 255).
        let found = Command::new(tool).arg("--version").output().is_ok();
        if !found {
            println!("cost: skipped, `{tool}` is not installed (it counts the instructions)");
            return Ok(());
        }
    }
    let magloc = match &args.magloc {
        Some(p) => p.clone(),
        None => crate::eval_shared::magloc_binary(root)?,
    };
    let out = args.out.clone().unwrap_or_else(|| root.join("target/cost"));
    std::fs::create_dir_all(&out)?;
    let config = out.join("cost-config.json");
    std::fs::write(&config, measured_config(&magloc, args.config.as_deref())?)?;
    let mut table = String::from(
        "| building | PDR, M instr. | MM/INS pass, M instr. | PF, M instr. | PF ÷ MM/INS above the INS | MM/INS RMS m | PF RMS m |\n|---|---:|---:|---:|---:|---:|---:|\n",
    );
    for b in &args.buildings {
        eprintln!("cost: building {b} under callgrind");
        let cg = out.join(format!("callgrind-{b}.out"));
        let demo = out.join(format!("demo-{b}"));
        let status = Command::new("valgrind")
            .arg("--tool=callgrind")
            .arg(format!("--callgrind-out-file={}", cg.display()))
            .arg(&magloc)
            .args([
                "demo",
                "--quiet",
                "--baselines",
                "--buildings",
                b,
                "--config",
            ])
            .arg(&config)
            .arg("--out")
            .arg(&demo)
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::null())
            .status()
            .context("running valgrind")?;
        if !status.success() {
            bail!("magloc demo under valgrind failed for building {b} ({status})");
        }
        let annotated = Command::new("callgrind_annotate")
            .arg("--inclusive=yes")
            .arg(&cg)
            .output()
            .context("running callgrind_annotate")?;
        let costs = inclusive_costs(&String::from_utf8_lossy(&annotated.stdout));
        let c = Costs::from_annotated(&costs)
            .with_context(|| format!("building {b}: callgrind's functions"))?;
        let report = crate::eval_shared::read_json(&demo.join("report.json"))?;
        let rms = |key: &str| {
            report["buildings"][b]["summary"][key]["rms_m"]
                .as_f64()
                .unwrap_or(f64::NAN)
        };
        let _ = writeln!(
            table,
            "| {b} | {:.0} | {:.0} | {:.0} | **{:.2} ×** | {:.3} | {:.3} |",
            c.pdr / 1e6,
            c.mm_ins / 1e6,
            c.pf / 1e6,
            c.ratio(),
            rms("mm_ins"),
            rms("pf")
        );
    }
    let what = args
        .config
        .as_ref()
        .map_or("the defaults".to_string(), |p| format!("`{}`", p.display()));
    println!(
        "Instruction counts (valgrind callgrind) of `magloc demo --baselines` with {what}, the closed loop alone:\n\n{table}"
    );
    Ok(())
}

/// The configuration measured: `config` (or the defaults) resolved by `magloc config`,
/// with the open loop off and the grid baseline reduced to one cell.
fn measured_config(magloc: &Path, config: Option<&Path>) -> Result<String> {
    let mut cmd = Command::new(magloc);
    cmd.args(["config", "--json"]);
    if let Some(c) = config {
        cmd.arg("--config").arg(c);
    }
    let out = cmd.output().context("running magloc config")?;
    if !out.status.success() {
        bail!(
            "magloc config failed: {}",
            String::from_utf8_lossy(&out.stderr)
        );
    }
    let mut c: Value = serde_json::from_slice(&out.stdout).context("magloc config's JSON")?;
    c["navigator"]["integration"]["open_loop"] = Value::Bool(false);
    c["baselines"]["grid"]["radius_m"] = Value::from(0.1);
    c["baselines"]["grid"]["angle_range_rad"] = Value::from(0.001);
    Ok(serde_json::to_string_pretty(&c)?)
}

/// The three inclusive costs of one demo run, instructions.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Costs {
    pdr: f64,
    mm_ins: f64,
    pf: f64,
}

impl Costs {
    /// From [`inclusive_costs`]: the closed-loop pass is run twice by the demo.
    fn from_annotated(costs: &BTreeMap<String, u64>) -> Result<Costs> {
        let get = |name: &str| costs.get(name).map(|&v| v as f64);
        let run = get("fusion::runner::run_on")
            .or_else(|| get("fusion::runner::run_on_observed"))
            .context("no fusion::runner::run_on")?;
        Ok(Costs {
            pdr: get("baselines::runner::run_pdr").context("no baselines::runner::run_pdr")?,
            mm_ins: run / 2.0,
            pf: get("baselines::runner::run_pf").context("no baselines::runner::run_pf")?,
        })
    }

    /// PF above the PDR over the closed loop above the PDR.
    fn ratio(&self) -> f64 {
        (self.pf - self.pdr) / (self.mm_ins - self.pdr)
    }
}

/// Inclusive cost per function of `callgrind_annotate --inclusive=yes` output: the first
/// line naming the function (`  1,234 (12.3%)  file.rs:crate::f [binary]`), which is its
/// total; later lines of the same function are inlined parts.
fn inclusive_costs(text: &str) -> BTreeMap<String, u64> {
    let mut out = BTreeMap::new();
    for line in text.lines() {
        let line = line.trim_start();
        let Some((count, rest)) = line.split_once(' ') else {
            continue;
        };
        let Ok(n) = count.replace(',', "").parse::<u64>() else {
            continue;
        };
        // `(12.3%)  path:function [object]`.
        let Some(rest) = rest.trim_start().strip_prefix('(') else {
            continue;
        };
        let Some((_, rest)) = rest.split_once(')') else {
            continue;
        };
        let Some((location, object)) = rest.trim().rsplit_once(" [") else {
            continue;
        };
        if !object.ends_with(']') {
            continue;
        }
        let Some((_, function)) = location.split_once(':') else {
            continue;
        };
        out.entry(function.to_string()).or_insert(n);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn inclusive_costs_take_each_functions_first_line_with_its_object() {
        let text = "\
--------------------------------------------------------------------------------
Ir                      file:function
--------------------------------------------------------------------------------
7,201,700,504 (100.0%)  PROGRAM TOTALS
2,864,000,000 (39.77%)  crates/baselines/src/runner.rs:baselines::runner::run_pf [/x/magloc]
  629,568,719 ( 8.76%)  /work/crates/fusion/src/runner.rs:fusion::runner::run_on [/x/magloc]
  600,000,000 ( 8.00%)  /work/crates/fusion/src/runner.rs:fusion::runner::run_on
  263,000,000 ( 3.65%)  crates/baselines/src/runner.rs:baselines::runner::run_pdr [/x/magloc]
  100,000,000 ( 1.00%)  crates/baselines/src/runner.rs:baselines::runner::run_pdr [/x/magloc]
";
        let c = inclusive_costs(text);
        assert_eq!(c["baselines::runner::run_pf"], 2_864_000_000);
        // The inlined part (no object) does not count; the first line is the total.
        assert_eq!(c["fusion::runner::run_on"], 629_568_719);
        assert_eq!(c["baselines::runner::run_pdr"], 263_000_000);
        assert!(!c.contains_key("PROGRAM TOTALS"));
        let costs = Costs::from_annotated(&c).unwrap();
        assert_eq!(costs.mm_ins, 629_568_719.0 / 2.0);
        let want = (2_864e6 - 263e6) / (629_568_719.0 / 2.0 - 263e6);
        assert!((costs.ratio() - want).abs() < 1e-9);
        // Without the navigator's pass there is nothing to compare.
        let mut partial = c.clone();
        partial.remove("fusion::runner::run_on");
        assert!(Costs::from_annotated(&partial).is_err());
        partial.insert("fusion::runner::run_on_observed".into(), 600);
        assert_eq!(Costs::from_annotated(&partial).unwrap().mm_ins, 300.0);
    }
}

//! `cargo xtask <task>`: project tasks written in Rust.
//!
//! - `cargo xtask fixtures`: generate the synthetic buildings and their logs into
//!   `fixtures/synthetic/` (deterministic); `--check` compares instead of writing;
//!   `--extra-tests N --out DIR`: N more test walks per building (other seeds) beside
//!   copies of the committed survey, for `magloc demo --fixtures DIR`; `--field-seed N
//!   --out DIR`: the whole set for the buildings re-seeded with N (new steel layouts).
//! - `cargo xtask eval-shared [--data DIR]`: every real-data split through `magloc eval`,
//!   tables into docs/results.md.
//! - `cargo xtask aalto --data DIR --sensor NAME [--json FILE]`: map and matcher on the
//!   Aalto magnetic data (simulated INS drift, no IMU in that set).
//! - `cargo xtask bench`: every solution and baseline side by side (accuracy and cost),
//!   tables into docs/results.md.
//! - `cargo xtask proptest [--seed N]`: the whole test suite in release with
//!   `PROPTEST_CASES=4096` and a fresh (printed) or given `PROPTEST_RNG_SEED`.
//! - `cargo xtask fuzz --time S`: every cargo-fuzz target of `fuzz/` for S seconds each.
//! - `cargo xtask faults [--results docs/results.md]`: fault injection on the synthetic
//!   buildings through the real pipeline, the fault table.
//! - `cargo xtask cv [--config FILE]... [--jobs N]`: cross-validated evaluation of the
//!   real shared sets (ILC F1/F2 5 folds, IPIN leave one repetition out), per config.
//! - `cargo xtask real-faults [--only NAME,..] [--config FILE] [--jobs N]`: the cv folds
//!   with their test logs perturbed as from another phone (offsets, scale, bias, rate,
//!   jitter, rotation, gap), against the unperturbed run.
//! - `cargo xtask synth [--walks N] [--first K] [--config FILE]... [--pf-seeds S,..]`: the
//!   synthetic buildings on N generated test walks each (the committed survey's map),
//!   per config and against the PF, with per-walk paired differences and their SE;
//!   `--field-seed N`: in the re-seeded buildings, on their own survey's map.
//! - `cargo xtask config-doc [--check]`: docs/config.md, every configuration key with its
//!   default and meaning, from the code.

mod aalto;
mod bench;
mod config_doc;
mod cost;
mod csvlog;
mod cv;
mod eval_shared;
mod faults;
mod fixtures;
mod fuzz;
mod pool;
mod real_faults;
mod synth;

use std::path::PathBuf;
use std::process::Command;

use anyhow::{bail, Context, Result};
use clap::{Parser, Subcommand};

/// Project tasks.
#[derive(Debug, Parser)]
#[command(name = "xtask", about = "magloc project tasks")]
struct Cli {
    #[command(subcommand)]
    task: Task,
}

#[derive(Debug, Subcommand)]
enum Task {
    /// Generate the synthetic-building fixtures (fixtures/synthetic/).
    Fixtures {
        /// Regenerate in memory and compare byte for byte with the committed files;
        /// exit non-zero on the first difference.
        #[arg(long)]
        check: bool,
        /// Write to (or check) this directory instead of fixtures/synthetic/ (stale files
        /// are removed only from the default directory).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Multiply every test walk length by this (for tuning experiments; the committed
        /// fixtures use 1).
        #[arg(long, default_value_t = 1.0)]
        test_scale: f64,
        /// Instead of the fixtures: N more test walks per building with other seeds (same
        /// walker model, lengths and phones) into `--out DIR` (required), beside byte
        /// copies of the committed survey, building and calibration files, for
        /// `magloc demo --fixtures DIR`.
        #[arg(long)]
        extra_tests: Option<usize>,
        /// With `--extra-tests`: number of the first extra walk (1-based; walk `xNN` is
        /// the same whatever the range, so 21 with 20 walks is disjoint from 1 with 20).
        #[arg(long, default_value_t = 1, requires = "extra_tests")]
        first_extra: usize,
        /// Re-seed the buildings: the same plans and structure specs with the steel laid
        /// out anew from this seed (a new field, new survey and test walks); 0, the
        /// default, is the committed buildings. Needs `--out DIR` (also with
        /// `--extra-tests`, which then writes the re-seeded survey beside the walks).
        #[arg(long, default_value_t = 0)]
        field_seed: u64,
    },
    /// Run every split of shared/docs/evaluation.md on the real data through `magloc
    /// eval` and rewrite the real-data section of docs/results.md (skips when the data
    /// is absent).
    EvalShared {
        /// The shared data folder (skipped with a message when the default is absent;
        /// a folder named here must exist).
        #[arg(long, default_value = cv::DEFAULT_DATA)]
        data: PathBuf,
        /// The markdown file whose real-data section is rewritten.
        #[arg(long, default_value = "docs/results.md")]
        results: PathBuf,
        /// A configuration file for every `magloc eval` run (TOML or JSON, as `magloc
        /// --config`); default: the defaults. Give `--results` another file with it: the
        /// plots go to `figures/eval-shared/` beside that file.
        #[arg(long)]
        config: Option<PathBuf>,
    },
    /// Map from Aalto sequences 1-4, match sequence 5; sequences 6-9 (changed field)
    /// against a map of 1-5; over the Vicon track with a simulated INS drift.
    Aalto(aalto::AaltoArgs),
    /// Run every cargo-fuzz target of fuzz/ for a fixed time each (needs nightly and
    /// cargo-fuzz); a table of executions and crashes at the end.
    Fuzz(fuzz::FuzzArgs),
    /// Inject sensor and map faults into the synthetic test walks, run them through the
    /// pipeline and print the fault table (errors before / during / after, recovery,
    /// false accepts).
    Faults(faults::FaultsArgs),
    /// Every solution (ins, mm, mm_ins) and baseline (pf, pdr_gait, grid) on the
    /// synthetic buildings and the shared real sets present (ILC F1, F2, IPIN 2023 floor
    /// 0 both splits): accuracy and cost in one table, PF particle
    /// sweep; rewrites the `## baselines and bench` section of docs/results.md.
    Bench(bench::BenchArgs),
    /// Issue 7's cost ratio in instructions (valgrind's callgrind): per synthetic
    /// building, the particle filter's instructions above the INS/PDR over the closed
    /// loop's, under a configuration (e.g. docs/configs/cost50.json); skips without
    /// valgrind.
    Cost(cost::CostArgs),
    /// Cross-validated evaluation of the real shared sets: ILC site 1 F1 and F2 in 5
    /// folds, IPIN 2023 floor 0 leave one repetition out; the defaults and every
    /// `--config` on every fold, markdown tables on stdout.
    Cv(cv::CvArgs),
    /// The real cross-validated folds of `cv` with every fold's test logs perturbed as
    /// from another phone (magnetometer offset and scale, accelerometer offset, gyro
    /// bias, a lower IMU rate, time stamp jitter, the phone turned, an IMU gap): per
    /// perturbation INS and MM/INS against the unperturbed run, false accepts, success.
    RealFaults(real_faults::RealFaultsArgs),
    /// The synthetic buildings on many generated test walks (`fixtures --extra-tests`,
    /// the committed survey's map): the defaults and every `--config`, and the PF per
    /// seed, with per-walk paired differences and their standard errors.
    Synth(synth::SynthArgs),
    /// Write docs/config.md: every configuration key with its default and the doc
    /// comment of its field, from the code; `--check` compares instead of writing.
    ConfigDoc {
        /// Compare with the committed page; exit non-zero if it differs.
        #[arg(long)]
        check: bool,
    },
    /// Run `cargo test --workspace --release` with PROPTEST_CASES=4096 and a proptest
    /// seed (`PROPTEST_RNG_SEED`), fresh unless given; `cargo test` alone uses each
    /// test's fixed seed.
    Proptest {
        /// Number of proptest cases.
        #[arg(long, default_value_t = 4096)]
        cases: u32,
        /// Proptest RNG seed; default: drawn from the clock and printed, so that a
        /// failure can be re-run with `--seed`.
        #[arg(long)]
        seed: Option<u64>,
    },
}

/// The workspace root (xtask lives in `<root>/xtask`).
fn workspace_root() -> PathBuf {
    let here = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    here.parent().map(PathBuf::from).unwrap_or(here)
}

fn main() -> Result<()> {
    let cli = Cli::parse();
    let root = workspace_root();
    match cli.task {
        Task::Fixtures {
            check,
            out,
            test_scale,
            extra_tests: Some(n),
            first_extra,
            field_seed,
        } => {
            let Some(out) = out.filter(|_| !check) else {
                bail!("--extra-tests needs --out DIR and no --check");
            };
            fixtures::run_extra(&root, &out, first_extra, n, test_scale, field_seed)
        }
        Task::Fixtures {
            check,
            out,
            test_scale,
            extra_tests: None,
            field_seed,
            ..
        } => fixtures::run(&root, check, out, test_scale, field_seed),
        Task::EvalShared {
            data,
            results,
            config,
        } => {
            let Some(full) = cv::data_dir(&root, &data, "eval-shared")? else {
                return Ok(());
            };
            let results = if results.is_relative() {
                root.join(results)
            } else {
                results
            };
            eval_shared::run(&root, &full, &data, &results, config.as_deref())
        }
        Task::Aalto(args) => aalto::run(args),
        Task::Fuzz(args) => fuzz::run(&root, args),
        Task::Faults(args) => faults::run(&root, args),
        Task::Bench(args) => bench::run(&root, args),
        Task::Cost(args) => cost::run(&root, args),
        Task::Cv(args) => cv::run(&root, args),
        Task::Synth(args) => synth::run(&root, args),
        Task::RealFaults(args) => real_faults::run(&root, args),
        Task::ConfigDoc { check } => config_doc::run(&root, check),
        Task::Proptest { cases, seed } => {
            let seed = seed.unwrap_or_else(|| {
                std::time::SystemTime::now()
                    .duration_since(std::time::UNIX_EPOCH)
                    .map_or(1, |d| d.as_secs())
            });
            eprintln!("proptest: {cases} cases, PROPTEST_RNG_SEED={seed} (re-run: --seed {seed})");
            let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
            let status = Command::new(cargo)
                .current_dir(&root)
                .args(["test", "--workspace", "--release"])
                .env("PROPTEST_CASES", cases.to_string())
                .env("PROPTEST_RNG_SEED", seed.to_string())
                .status()
                .context("running cargo test")?;
            if !status.success() {
                bail!("cargo test failed ({status})");
            }
            Ok(())
        }
    }
}

//! `magloc demo`: the paper's Table 1 on the committed synthetic buildings.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};
use sensor_log::{Format, ReadOptions};
use serde::Serialize;

use crate::dataset::{load_walk, MagCalibrations};
use crate::pipeline::{
    build_survey_map, make_report, run_test_on, PipelineConfig, Report, TestRun,
};
use crate::progress::Progress;

/// `{"buildings": {"A": <report>, ...}}`.
#[derive(Debug, Serialize)]
pub struct DemoReport {
    /// One evaluation report per building.
    pub buildings: BTreeMap<String, Report>,
}

/// Where the synthetic fixtures are: `fixtures/synthetic` under the current directory,
/// else beside this crate's sources (a `cargo run` from anywhere in the workspace).
pub fn default_fixtures() -> PathBuf {
    let here = PathBuf::from("fixtures/synthetic");
    if here.is_dir() {
        return here;
    }
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../fixtures/synthetic")
}

/// The buildings of a fixtures directory (its subdirectories holding survey walks),
/// sorted; `["none"]` when there is none (or the directory cannot be listed).
pub fn buildings_in(fixtures: &Path) -> Vec<String> {
    let mut names: Vec<String> = std::fs::read_dir(fixtures)
        .into_iter()
        .flatten()
        .flatten()
        .filter(|e| logs_with_prefix(&e.path(), "survey").is_ok_and(|l| !l.is_empty()))
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    if names.is_empty() {
        names.push("none".into());
    }
    names
}

/// Files of `dir` whose names start with `prefix` (`"survey"`, `"test"`) and that are
/// magloc CSV logs (plain or gzip), sorted: a synthetic building's walks.
pub fn logs_with_prefix(dir: &Path, prefix: &str) -> Result<Vec<PathBuf>> {
    let mut out: Vec<PathBuf> = std::fs::read_dir(dir)
        .with_context(|| format!("{}: cannot list", dir.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            let name = p
                .file_name()
                .map(|n| n.to_string_lossy().into_owned())
                .unwrap_or_default();
            name.starts_with(prefix) && (name.ends_with(".csv") || name.ends_with(".csv.gz"))
        })
        .collect();
    out.sort();
    Ok(out)
}

/// One building: survey → map → test walks.
#[derive(Debug)]
pub struct BuildingRun {
    /// Its report.
    pub report: Report,
    /// The map.
    pub map: mag_map::MagMap,
    /// The test runs.
    pub runs: Vec<TestRun>,
}

/// Runs one building directory.
pub fn run_building(
    dir: &Path,
    calibrations: &MagCalibrations,
    config: &PipelineConfig,
    progress: &Progress,
) -> Result<BuildingRun> {
    run_building_with(dir, calibrations, config, None, progress)
}

/// [`run_building`], with the offline smoothed closed loop `mm_ins_smoothed` of every
/// test walk when `smooth` is given ([`TestRun::smooth`]).
pub fn run_building_with(
    dir: &Path,
    calibrations: &MagCalibrations,
    config: &PipelineConfig,
    smooth: Option<fusion::smoother::SmoothMode>,
    progress: &Progress,
) -> Result<BuildingRun> {
    let survey = logs_with_prefix(dir, "survey")?;
    let tests = logs_with_prefix(dir, "test")?;
    if survey.is_empty() || tests.is_empty() {
        bail!(
            "{}: no survey-*.csv or test-*.csv logs (run `cargo xtask fixtures`)",
            dir.display()
        );
    }
    let opts = ReadOptions::default();
    let progress = progress.labelled(&crate::pipeline::file_name(dir));
    let map = build_survey_map(&survey, Format::Csv, &opts, calibrations, config, &progress)?;
    let mut runs = Vec::new();
    let mut skipped = Vec::new();
    let nav_map = map.nav_map(config);
    for path in &tests {
        match load_walk(path, Format::Csv, &opts).and_then(|w| {
            let cfg = map.config_for(&w, config);
            let mut r = run_test_on(w, &nav_map, calibrations, &cfg)?;
            if let Some(mode) = smooth {
                r.smooth(mode);
            }
            Ok(r)
        }) {
            Ok(r) => runs.push(r),
            Err(e) => skipped.push(crate::pipeline::Skipped {
                log: path.display().to_string(),
                reason: crate::error_line(&e),
            }),
        }
    }
    if runs.is_empty() {
        bail!("{}: no test walk could be run", dir.display());
    }
    let report = make_report(
        Format::Csv,
        survey.len(),
        tests.len(),
        &map,
        &runs,
        &skipped,
    );
    Ok(BuildingRun {
        report,
        map: map.map,
        runs,
    })
}

/// Calibration logs of the fixtures (`calibration/*.csv[.gz]`).
pub fn calibrations(fixtures: &Path) -> Result<MagCalibrations> {
    let dir = fixtures.join("calibration");
    let logs = if dir.is_dir() {
        logs_with_prefix(&dir, "")?
    } else {
        Vec::new()
    };
    MagCalibrations::from_logs(&logs, Format::Csv, &ReadOptions::default())
}

/// The paper's Table 1: buildings side by side, Max / Mean / RMS per solution. `INS`,
/// `MM` and `MM/INS` always have rows, `-` where a solution was not run
/// (`navigator.integration.open_loop` off); the baselines' when one building has them.
pub fn table(runs: &[(String, Report)]) -> String {
    let mut s = String::from("Position errors (m) of INS, MM and MM/INS, synthetic buildings (layout of the paper's Table 1)\n");
    s += &format!("{:<10}", "");
    for (name, _) in runs {
        s += &format!(" | {:^23}", format!("building {name}"));
    }
    s += &format!("\n{:<10}", "");
    for _ in runs {
        s += &format!(" | {:>7}{:>8}{:>8}", "Max", "Mean", "RMS");
    }
    s += "\n";
    for (key, label) in [
        ("ins", "INS"),
        ("mm", "MM"),
        ("mm_ins", "MM/INS"),
        (crate::pipeline::SMOOTHED_KEY, "smoothed"),
        ("pf", "PF"),
        ("pdr_gait", "gait PDR"),
        ("grid", "grid"),
    ] {
        // The smoothed closed loop (`--smooth`) and the baselines have a row when run.
        let navigator = matches!(key, "ins" | "mm" | "mm_ins");
        if !navigator && !runs.iter().any(|(_, r)| r.summary.contains_key(key)) {
            continue;
        }
        s += &format!("{label:<10}");
        for (_, r) in runs {
            match r.summary.get(key) {
                Some(v) => {
                    let e = v.errors;
                    s += &format!(" | {:>7.2}{:>8.2}{:>8.2}", e.max_m, e.mean_m, e.rms_m);
                }
                None => s += &format!(" | {:>7}{:>8}{:>8}", "-", "-", "-"),
            }
        }
        s += "\n";
    }
    for (key, label) in [("mm", "MM"), ("mm_ins", "MM/INS")] {
        s += &format!("{:<10}", format!("{label} ok"));
        for (_, r) in runs {
            let cell = match r.summary.get(key) {
                Some(v) => {
                    let m = v.matching.unwrap_or_default();
                    format!("{:.1} % of {}", 100.0 * m.match_success_rate, m.attempted)
                }
                None => "-".to_string(),
            };
            s += &format!(" | {cell:>23}");
        }
        s += "\n";
    }
    s += &format!("{:<10}", "false acc.");
    for (_, r) in runs {
        let m = r
            .summary
            .get("mm_ins")
            .and_then(|v| v.matching)
            .unwrap_or_default();
        s += &format!(" | {:>23}", m.false_accepts);
    }
    s += "\n";
    s
}

//! With `navigator.integration.open_loop = false` only `mm_ins` runs: the `ins` and `mm`
//! solutions that were not run are `-` in the printed tables and absent from the JSON
//! report (`summary`, `tests[].solutions`), not zeros. With the default (open loop on)
//! the report keeps its three keys.

mod common;

use std::collections::BTreeSet;

use common::{eval, synthetic_calibration_dir, synthetic_dir, synthetic_walks};
use magloc::demo;
use magloc::pipeline::PipelineConfig;
use magloc::progress::Progress;
use serde_json::Value;

/// `magloc eval` on 3 survey and 1 test walks of building A, with `config` (a TOML
/// text) if given: (stdout, the JSON report). The run must succeed.
fn eval_a(config: Option<&str>) -> (String, Value) {
    let (survey, test) = synthetic_walks("A", 3, 1);
    let dir = tempfile::tempdir().unwrap();
    let json = dir.path().join("report.json");
    let mut cmd = eval("csv")
        .opt("--calibration", synthetic_calibration_dir())
        .opt("--json", &json);
    if let Some(text) = config {
        let file = dir.path().join("config.toml");
        std::fs::write(&file, text).unwrap();
        cmd = cmd.opt("--config", file);
    }
    let out = cmd.opts("--survey", &survey).opts("--test", &test).ok();
    let report = serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    (String::from_utf8(out.stdout).unwrap(), report)
}

/// The cells after the label of the table row starting with `label` (exact first word).
fn row<'a>(table: &'a str, label: &str) -> Vec<&'a str> {
    let line = table
        .lines()
        .find(|l| l.split_whitespace().next() == Some(label))
        .unwrap_or_else(|| panic!("no {label} row in:\n{table}"));
    line.split_whitespace()
        .skip(1)
        .filter(|c| *c != "|")
        .collect()
}

fn keys(v: &Value) -> BTreeSet<&str> {
    v.as_object().unwrap().keys().map(String::as_str).collect()
}

const OPEN_LOOP_OFF: &str = "[navigator.integration]\nopen_loop = false\n";

#[test]
fn eval_without_the_open_loop_shows_dashes_and_leaves_ins_and_mm_out_of_the_report() {
    let (stdout, report) = eval_a(Some(OPEN_LOOP_OFF));
    for label in ["INS", "MM"] {
        let cells = row(&stdout, label);
        assert!(
            !cells.is_empty() && cells.iter().all(|c| *c == "-"),
            "{label} was not run: {cells:?}\n{stdout}"
        );
    }
    let mm_ins = row(&stdout, "MM/INS");
    assert!(
        mm_ins[..4].iter().all(|c| c.parse::<f64>().unwrap() > 0.0),
        "{stdout}"
    );
    assert_eq!(keys(&report["summary"]), BTreeSet::from(["mm_ins"]));
    assert!(report["summary"]["mm_ins"]["n_points"].as_u64().unwrap() > 0);
    for t in report["tests"].as_array().unwrap() {
        assert_eq!(keys(&t["solutions"]), BTreeSet::from(["mm_ins"]), "{t}");
    }
}

#[test]
fn eval_with_the_open_loop_keeps_the_three_solutions() {
    let (stdout, report) = eval_a(None);
    for label in ["INS", "MM", "MM/INS"] {
        let cells = row(&stdout, label);
        assert!(
            cells[..4].iter().all(|c| c.parse::<f64>().unwrap() > 0.0),
            "{label}: {cells:?}\n{stdout}"
        );
    }
    let three = BTreeSet::from(["ins", "mm", "mm_ins"]);
    assert_eq!(keys(&report["summary"]), three);
    for t in report["tests"].as_array().unwrap() {
        assert_eq!(keys(&t["solutions"]), three, "{t}");
    }
    for k in three {
        assert!(
            report["summary"][k]["n_points"].as_u64().unwrap() > 0,
            "{k}"
        );
    }
}

#[test]
fn the_demo_table_shows_dashes_for_solutions_not_run() {
    let fixtures = synthetic_dir();
    let calibrations = demo::calibrations(&fixtures).unwrap();
    let mut config = PipelineConfig::default();
    config.navigator.integration.open_loop = false;
    let run = demo::run_building(
        &fixtures.join("A"),
        &calibrations,
        &config,
        &Progress::new(false),
    )
    .unwrap();
    let table = demo::table(&[("A".to_string(), run.report)]);
    for label in ["INS", "MM"] {
        assert_eq!(row(&table, label), ["-", "-", "-"], "\n{table}");
    }
    let mm_ok = table
        .lines()
        .find(|l| l.starts_with("MM ok"))
        .unwrap_or_else(|| panic!("no MM ok row:\n{table}"));
    assert_eq!(mm_ok.split('|').nth(1).map(str::trim), Some("-"), "{table}");
    assert!(
        row(&table, "MM/INS")
            .iter()
            .all(|c| c.parse::<f64>().unwrap() > 0.0),
        "{table}"
    );
}

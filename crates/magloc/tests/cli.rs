//! The `magloc` command line on a small synthetic fixture: the report has the fixed
//! layout of `shared/docs/architecture.md`, and its numbers are the library's.

mod common;

use std::path::{Path, PathBuf};

use common::{
    cli, eval, ipin_log, locate, map_build, map_file_a, synthetic_calibration_dir, synthetic_walks,
};
use magloc::dataset::{load_walk, MagCalibrations};
use magloc::pipeline::{build_survey_map, run_test, PipelineConfig};
use magloc::progress::Progress;
use sensor_log::{Format, ReadOptions};
use serde_json::Value;

/// `magloc eval --format csv` on building A's synthetic walks (three survey walks and
/// `n_test` test walks, checked by `synthetic_walks`) with the calibration directory and
/// `extra` arguments; it must succeed without panicking (checked by `ok`).
struct SyntheticEval {
    survey: Vec<PathBuf>,
    test: Vec<PathBuf>,
    calibration: PathBuf,
    stdout: String,
    report: Value,
}

fn eval_synthetic_a(n_test: usize, extra: &[&str]) -> SyntheticEval {
    let (survey, test) = synthetic_walks("A", 3, n_test);
    let calibration = synthetic_calibration_dir();
    let dir = tempfile::tempdir().unwrap();
    let json = dir.path().join("report.json");
    let out = eval("csv")
        .opt("--calibration", &calibration)
        .opt("--json", &json)
        .opts("--survey", &survey)
        .opts("--test", &test)
        .args(extra)
        .ok();
    let stdout = String::from_utf8_lossy(&out.stdout).into_owned();
    let report = serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    SyntheticEval {
        survey,
        test,
        calibration,
        stdout,
        report,
    }
}

#[test]
fn eval_report_has_the_fixed_layout_and_matches_a_library_run() {
    let SyntheticEval {
        survey,
        test,
        calibration,
        stdout,
        report,
    } = eval_synthetic_a(1, &[]);
    assert!(stdout.contains("MM/INS"), "no table printed: {stdout}");

    assert_eq!(report["format"], "csv");
    assert_eq!(report["survey_logs"], 3);
    assert_eq!(report["test_logs"], 1);
    for key in ["cells", "covered_fraction", "resolution_m"] {
        assert!(report["map"][key].is_number(), "map.{key}");
    }
    // The synthetic survey lines run along x: one axis, at 0° (or just under 90°).
    let axes = report["map"]["axes"].as_array().unwrap();
    assert_eq!(axes.len(), 1, "{axes:?}");
    let deg = axes[0]["axis_deg"].as_f64().unwrap();
    assert!(deg.min(90.0 - deg) < 2.0, "axis {deg}°");
    assert!(stdout.contains("building axis"), "{stdout}");
    for sol in ["ins", "mm", "mm_ins"] {
        for key in [
            "mean_m", "rms_m", "max_m", "p50_m", "p75_m", "p95_m", "n_points",
        ] {
            assert!(
                report["summary"][sol][key].is_number(),
                "summary.{sol}.{key}"
            );
        }
    }
    for key in ["match_success_rate", "matches"] {
        assert!(report["summary"]["mm"][key].is_number(), "summary.mm.{key}");
    }
    assert!(report["timing"]["mm_ins"]["seconds"].is_number());
    assert!(report["timing"]["mm_ins"]["realtime_factor"].is_number());
    let t0 = &report["tests"][0];
    assert!(t0["log"].as_str().unwrap().starts_with("test"));
    assert!(t0["duration_s"].as_f64().unwrap() > 10.0);
    assert!(t0["distance_m"].as_f64().unwrap() > 10.0);
    assert!(t0["solutions"]["mm_ins"]["rms_m"].is_number());
    for key in [
        "coverage_updates",
        "axis_hold_updates",
        "reacquire_searches",
        "tracking_attempts",
    ] {
        assert!(t0["aids"][key].is_u64(), "tests[0].aids.{key}");
    }

    // The same evaluation through the library.
    let opts = ReadOptions::default();
    let cal = MagCalibrations::from_logs(&[calibration], Format::Csv, &opts).unwrap();
    let config = PipelineConfig::default();
    let map = build_survey_map(
        &survey,
        Format::Csv,
        &opts,
        &cal,
        &config,
        &Progress::new(false),
    )
    .unwrap();
    assert_eq!(report["map"]["cells"], map.map.width() * map.map.height());
    let walk = load_walk(&test[0], Format::Csv, &opts).unwrap();
    // Under what the survey measured of the walk's phone model, as `eval` runs it.
    let walk_config = map.config_for(&walk, &config);
    let run = run_test(walk, &map.map, &cal, &walk_config).unwrap();
    let lib = run.errors.metrics();
    let close = |json: &Value, lib: f64, what: &str| {
        let j = json.as_f64().unwrap();
        assert!(
            (j - lib).abs() <= 1e-9 * lib.abs().max(1.0),
            "{what}: report {j} vs library {lib}"
        );
    };
    close(
        &report["summary"]["ins"]["rms_m"],
        lib.ins.errors.rms_m,
        "ins rms",
    );
    close(
        &report["summary"]["mm"]["mean_m"],
        lib.mm.errors.mean_m,
        "mm mean",
    );
    close(
        &report["summary"]["mm_ins"]["p75_m"],
        lib.mm_ins.errors.p75_m,
        "mm_ins p75",
    );
    close(
        &report["summary"]["mm_ins"]["max_m"],
        lib.mm_ins.errors.max_m,
        "mm_ins max",
    );
    assert_eq!(
        report["summary"]["mm_ins"]["matches"],
        lib.mm_ins.matching.unwrap().matches,
        "accepted matches"
    );
    assert_eq!(
        report["summary"]["ins"]["n_points"],
        lib.ins.errors.n_points
    );
}

#[test]
fn usage_errors_exit_2_and_bad_files_exit_1_without_panicking() {
    let out = eval("nonsense").without_quiet().output();
    assert_eq!(out.status.code(), Some(2));
    let dir = tempfile::tempdir().unwrap();
    let empty = dir.path().join("empty.csv");
    std::fs::write(&empty, b"").unwrap();
    let out = map_build("csv", dir.path().join("m.magmap"))
        .arg(&empty)
        .output();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    assert!(!stderr.contains("panicked"), "{stderr}");
    let out = cli(&["map", "info"]).arg(&empty).without_quiet().output();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    assert!(
        stderr.contains("empty.csv"),
        "the error names the file: {stderr}"
    );
}

#[test]
fn config_prints_every_field_and_reads_back_unchanged() {
    let out = cli(&["config"]).without_quiet().ok();
    let toml_text = String::from_utf8(out.stdout).unwrap();
    let parsed: PipelineConfig = toml::from_str(&toml_text).unwrap();
    assert_eq!(
        parsed,
        PipelineConfig::default(),
        "TOML output is the defaults"
    );
    // A partial file merged over the defaults shows up in the JSON output.
    let dir = tempfile::tempdir().unwrap();
    let partial = dir.path().join("partial.json");
    std::fs::write(
        &partial,
        r#"{"navigator":{"integration":{"restart_after_stand_s":0.0}}}"#,
    )
    .unwrap();
    let json = config_json(&partial);
    let mut expected = PipelineConfig::default();
    expected.navigator.integration.restart_after_stand_s = 0.0;
    assert_eq!(json, expected);
    // A bad file is a runtime error with the file named.
    std::fs::write(&partial, "{").unwrap();
    let out = cli(&["config"])
        .opt("--config", &partial)
        .without_quiet()
        .output();
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stderr).contains("partial.json"));
}

#[test]
fn unknown_or_misplaced_config_keys_are_errors_naming_the_file_and_the_key() {
    let dir = tempfile::tempdir().unwrap();
    // `[integration]` belongs under `[navigator]`: before, it was silently ignored.
    let misplaced = dir.path().join("misplaced.toml");
    std::fs::write(&misplaced, "[integration]\nopen_loop = false\n").unwrap();
    // A misspelled key deep inside a JSON file.
    let misspelled = dir.path().join("misspelled.json");
    std::fs::write(
        &misspelled,
        r#"{"navigator":{"pdr":{"step":{"weinberg":0.5}}}}"#,
    )
    .unwrap();
    let cases = [
        (&misplaced, "misplaced.toml", "`integration`"),
        (&misspelled, "misspelled.json", "`weinberg`"),
    ];
    for (path, file, key) in cases {
        for command in [&["config"][..], &["demo", "--buildings", "A", "--out"][..]] {
            let mut cmd = cli(command);
            if command[0] == "demo" {
                cmd = cmd.arg(dir.path().join("demo-out"));
            }
            let out = cmd.opt("--config", path).output();
            let stderr = String::from_utf8_lossy(&out.stderr);
            assert_eq!(out.status.code(), Some(1), "{command:?} {file}: {stderr}");
            assert!(!stderr.contains("panicked"), "{stderr}");
            assert!(stderr.contains(file), "the error names the file: {stderr}");
            assert!(
                stderr.contains(&format!("unknown field {key}")),
                "the error names the key: {stderr}"
            );
        }
    }
    // The same keys in their right places are accepted.
    let right = dir.path().join("right.toml");
    std::fs::write(&right, "[navigator.integration]\nopen_loop = false\n").unwrap();
    let parsed = config_json(&right);
    let mut expected = PipelineConfig::default();
    expected.navigator.integration.open_loop = false;
    assert_eq!(parsed, expected);
}

/// `magloc config --json --config FILE`: the configuration it prints (the command must
/// succeed).
fn config_json(file: &std::path::Path) -> PipelineConfig {
    let out = cli(&["config", "--json"])
        .opt("--config", file)
        .without_quiet()
        .ok();
    serde_json::from_slice(&out.stdout).unwrap()
}

#[test]
fn locate_warns_that_a_map_file_has_no_direction_map_for_field_heading() {
    let calibration = synthetic_calibration_dir();
    let dir = tempfile::tempdir().unwrap();
    let (map, test) = map_file_a(dir.path());
    let config = dir.path().join("fh.json");
    std::fs::write(
        &config,
        r#"{"navigator":{"integration":{"field_heading":{"sigma_deg":10}}}}"#,
    )
    .unwrap();
    let run = |with_option: bool| {
        let out = dir.path().join("track.csv");
        let mut c = locate("csv", &map, &out).opt("--calibration", &calibration);
        if with_option {
            c = c.opt("--config", &config);
        }
        let o = c.arg(&test).ok();
        (
            String::from_utf8_lossy(&o.stderr).into_owned(),
            std::fs::read_to_string(&out).unwrap(),
        )
    };
    let (plain_err, plain_track) = run(false);
    let (fh_err, fh_track) = run(true);
    assert!(!plain_err.contains("field_heading"), "{plain_err}");
    assert!(
        fh_err.contains("no map of the field's direction"),
        "{fh_err}"
    );
    // Nothing to observe: the track is the plain run's.
    assert_eq!(plain_track, fh_track);
}

/// Circles (`<circle .../>`) inside the SVG group filled with `color`.
fn dots_of_color(svg: &str, color: &str) -> usize {
    let open = format!(r#"<g fill="{color}""#);
    svg.split(&open)
        .skip(1)
        .map(|g| {
            g.split("</g>")
                .next()
                .unwrap_or("")
                .matches("<circle")
                .count()
        })
        .sum()
}

#[test]
fn locate_plot_draws_the_track_the_fixes_and_the_truth_without_changing_the_track() {
    let calibration = synthetic_calibration_dir();
    let dir = tempfile::tempdir().unwrap();
    let (map, test) = map_file_a(dir.path());
    let run = |plot: Option<&Path>| {
        let out = dir.path().join("track.csv");
        let mut c = locate("csv", &map, &out).opt("--calibration", &calibration);
        if let Some(p) = plot {
            c = c.opt("--plot", p);
        }
        let o = c.arg(&test).ok();
        (
            String::from_utf8_lossy(&o.stdout).into_owned(),
            std::fs::read_to_string(&out).unwrap(),
        )
    };
    let svg_path = dir.path().join("track.svg");
    let (plain_out, plain_track) = run(None);
    let (plot_out, plot_track) = run(Some(&svg_path));
    assert_eq!(plain_track, plot_track, "--plot changes the written track");
    assert_eq!(plain_out, plot_out);
    let svg = std::fs::read_to_string(&svg_path).unwrap();
    assert!(svg.starts_with("<svg"), "{}", &svg[..svg.len().min(200)]);
    for label in [">MM/INS<", ">accepted fixes<", ">truth<"] {
        assert!(svg.contains(label), "no legend entry {label}");
    }
    // The synthetic log's 10 Hz truth is dense: drawn as a line, not as waypoint dots.
    assert!(!svg.contains(">waypoints<"));
    assert_eq!(dots_of_color(&svg, "#d62728"), 0);
    // One dot per accepted fix, as many as `locate` reports.
    let accepted: usize = plain_out
        .split(" of ")
        .next()
        .and_then(|s| s.rsplit(' ').next())
        .and_then(|n| n.parse().ok())
        .unwrap_or_else(|| panic!("no accepted count in {plain_out:?}"));
    assert!(accepted > 5, "{plain_out}");
    assert_eq!(dots_of_color(&svg, "#ff7f0e"), accepted);
}

#[test]
fn locate_plot_draws_sparse_landmarks_as_waypoint_dots() {
    let dir = tempfile::tempdir().unwrap();
    let map = dir.path().join("ipin.magmap");
    map_build("gsd", &map).arg(ipin_log()).ok();
    let svg_path = dir.path().join("ipin.svg");
    locate("gsd", &map, dir.path().join("t.csv"))
        .opt("--plot", &svg_path)
        .arg(ipin_log())
        .ok();
    let svg = std::fs::read_to_string(&svg_path).unwrap();
    assert!(svg.contains(">waypoints<"));
    assert!(dots_of_color(&svg, "#d62728") >= 2);
}

/// Every preset under docs/configs loads (no unknown or misspelt key: the loader refuses
/// those) and changes something.
#[test]
fn the_documented_config_presets_load_and_differ_from_the_defaults() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../docs/configs");
    let presets: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "json" || e == "toml"))
        .collect();
    assert!(!presets.is_empty(), "no preset in {}", dir.display());
    for p in presets {
        let cfg = config_json(&p);
        assert_ne!(
            cfg,
            PipelineConfig::default(),
            "{} changes nothing",
            p.display()
        );
    }
    let cost = config_json(&dir.join("cost50.json"));
    assert_eq!(cost.navigator.integration.tracking_after_accepted, 1);
    assert!(cost.navigator.integration.short_form_updates);
}

/// Output piped into a reader that stopped (`magloc config | head -1`) ends quietly with
/// the status of a process killed by SIGPIPE, not as an internal error.
#[cfg(unix)]
#[test]
fn a_closed_output_pipe_is_not_an_internal_error() {
    let (reader, writer) = std::io::pipe().unwrap();
    drop(reader);
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_magloc"))
        .arg("config")
        .stdout(writer)
        .stderr(std::process::Stdio::piped())
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!stderr.contains("internal error"), "{stderr}");
    assert_eq!(out.status.code(), Some(141), "{stderr}");
}

#[test]
fn eval_walks_prints_one_line_per_test_walk_with_the_reports_figures() {
    let SyntheticEval { stdout, report, .. } = eval_synthetic_a(2, &["--walks"]);
    let header = stdout
        .lines()
        .position(|l| l.starts_with("walk "))
        .unwrap_or_else(|| panic!("no walk table: {stdout}"));
    let rows: Vec<&str> = stdout.lines().skip(header + 1).collect();
    let tests = report["tests"].as_array().unwrap();
    assert_eq!(rows.len(), tests.len(), "{stdout}");
    assert_eq!(tests.len(), 2);
    for (row, t) in rows.iter().zip(tests) {
        let cells: Vec<&str> = row.split_whitespace().collect();
        assert_eq!(cells[0], t["log"].as_str().unwrap(), "{row}");
        let closed = &t["solutions"]["mm_ins"];
        let mean = |sol: &str| format!("{:.2}", t["solutions"][sol]["mean_m"].as_f64().unwrap());
        assert_eq!(cells[3], mean("ins"), "{row}");
        assert_eq!(cells[4], mean("mm_ins"), "{row}");
        assert_eq!(cells[2], closed["n_points"].to_string(), "{row}");
        let accepted = format!("{}/{}", closed["matches"], closed["attempted"]);
        assert_eq!(cells[6], accepted, "{row}");
        assert_eq!(cells[7], closed["false_accepts"].to_string(), "{row}");
        // The most frequent refusal comes first.
        let rejections = t["rejections"].as_object().unwrap();
        if let Some(top) = rejections.values().filter_map(Value::as_u64).max() {
            assert_eq!(cells[9].trim_end_matches(','), top.to_string(), "{row}");
        }
    }
    // Without the flag, only the summary table.
    let plain = eval_synthetic_a(2, &[]);
    assert!(!plain.stdout.lines().any(|l| l.starts_with("walk ")));
}

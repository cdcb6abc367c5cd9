//! Option handling of the `magloc` command line: which value wins when an option and the
//! configuration file both give one, and bad option values as usage errors (exit 2).

mod common;

use std::ffi::OsStr;
use std::path::Path;

use common::{ipin_log, locate, map_build, synthetic_dir};

/// `map build` of the IPIN fixture into `out` with extra options; the map's resolution.
fn built_resolution_m(out: &Path, extra: &[&OsStr]) -> f64 {
    map_build("gsd", out).args(extra).arg(ipin_log()).ok();
    mag_map::file::load(std::fs::File::open(out).unwrap())
        .unwrap()
        .resolution_m()
}

#[test]
fn map_build_takes_the_resolution_from_the_config_unless_the_option_is_given() {
    let dir = tempfile::tempdir().unwrap();
    let config = dir.path().join("coarse.toml");
    std::fs::write(&config, "[grid]\nresolution_m = 0.25\n").unwrap();
    let map = dir.path().join("m.magmap");

    assert_eq!(built_resolution_m(&map, &[]), 0.1, "default");
    assert_eq!(
        built_resolution_m(&map, &["--config".as_ref(), config.as_os_str()]),
        0.25,
        "grid.resolution_m of --config"
    );
    assert_eq!(
        built_resolution_m(
            &map,
            &[
                "--config".as_ref(),
                config.as_os_str(),
                "--resolution".as_ref(),
                "0.2".as_ref()
            ]
        ),
        0.2,
        "--resolution wins over the config"
    );
}

#[test]
fn a_bad_init_value_is_a_usage_error_with_the_expected_form() {
    let dir = tempfile::tempdir().unwrap();
    let map = dir.path().join("m.magmap");
    built_resolution_m(&map, &[]);
    let log = ipin_log();
    let out_csv = dir.path().join("t.csv");
    let locate_with_init = |init: &str| {
        locate("gsd", &map, &out_csv)
            .opt("--init", init)
            .arg(&log)
            .output()
    };
    for bad in ["7.7,10.4", "1,2,3,4", "1,x,90", "1,2,inf", "", "nan,0,0"] {
        let out = locate_with_init(bad);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "--init {bad:?}: {stderr}");
        assert!(
            stderr.contains("expected three finite numbers x,y,heading_deg")
                && stderr.contains("--init"),
            "--init {bad:?}: {stderr}"
        );
        assert!(!out_csv.exists(), "--init {bad:?} wrote a track");
    }
    // A good value, negative numbers included, runs.
    let out = locate_with_init("-1.5,-2,90");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = std::fs::read_to_string(&out_csv).unwrap();
    let first: Vec<&str> = text.lines().nth(1).unwrap().split(',').collect();
    let (x_m, y_m): (f64, f64) = (first[1].parse().unwrap(), first[2].parse().unwrap());
    assert!(
        (x_m + 1.5).hypot(y_m + 2.0) < 0.1,
        "starts at ({x_m}, {y_m})"
    );
}

#[test]
fn a_skipped_survey_log_is_named_once_in_its_warning() {
    let dir = tempfile::tempdir().unwrap();
    let empty = dir.path().join("empty.csv");
    std::fs::write(&empty, b"").unwrap();
    let synthetic = synthetic_dir();
    let survey = synthetic.join("A/survey-01.csv.gz");
    let map = dir.path().join("m.magmap");
    // Succeeds (checked by `ok`), with the empty log skipped.
    let out = map_build("csv", &map)
        .opt("--calibration", synthetic.join("calibration"))
        .arg(&empty)
        .arg(&survey)
        .ok();
    let stderr = String::from_utf8_lossy(&out.stderr);
    let line = stderr
        .lines()
        .find(|l| l.starts_with("magloc: warning: skipped "))
        .unwrap_or_else(|| panic!("no skipped warning: {stderr}"));
    let name = empty.display().to_string();
    assert_eq!(line, format!("magloc: warning: skipped {name}: empty file"));
}

//! The command line's warnings on synthetic building A (csv logs, whose magnetometer is
//! uncalibrated): one `uncalibrated magnetometer` line per `eval` / `map build` /
//! `locate` run without `--calibration`, none with it; and with
//! `navigator.integration.open_loop` off, `locate --all-solutions` says that only
//! `mm_ins` is written and the plots hold no `NaN` paths for the solutions not run.

mod common;

use std::ffi::OsStr;
use std::process::Output;

use common::{eval, locate, map_build, synthetic_calibration_dir, synthetic_walks};

fn uncalibrated_lines(out: &Output) -> usize {
    String::from_utf8_lossy(&out.stderr)
        .lines()
        .filter(|l| l.starts_with("magloc: warning:") && l.contains("uncalibrated magnetometer"))
        .count()
}

#[test]
fn runs_without_calibration_warn_once_and_with_it_not_at_all() {
    let (survey, test) = synthetic_walks("A", 3, 1);
    let test = &test[0];
    let dir = tempfile::tempdir().unwrap();
    let cal = synthetic_calibration_dir();
    let map = dir.path().join("A.magmap");
    let traj = dir.path().join("t.csv");
    for calibrated in [false, true] {
        let mut cal_args: Vec<&OsStr> = Vec::new();
        if calibrated {
            cal_args.extend(["--calibration".as_ref(), cal.as_os_str()]);
        }
        let expected = usize::from(!calibrated);
        // map build
        let out = map_build("csv", &map).args(&cal_args).args(&survey).ok();
        assert_eq!(
            uncalibrated_lines(&out),
            expected,
            "map build, calibrated {calibrated}"
        );
        // locate
        let out = locate("csv", &map, &traj).args(&cal_args).arg(test).ok();
        assert_eq!(
            uncalibrated_lines(&out),
            expected,
            "locate, calibrated {calibrated}"
        );
        // eval
        let out = eval("csv")
            .args(&cal_args)
            .opts("--survey", &survey)
            .opt("--test", test)
            .ok();
        assert_eq!(
            uncalibrated_lines(&out),
            expected,
            "eval, calibrated {calibrated}"
        );
    }
}

#[test]
fn with_the_open_loop_off_all_solutions_and_plots_hold_only_mm_ins() {
    let (survey, test) = synthetic_walks("A", 3, 1);
    let test = &test[0];
    let dir = tempfile::tempdir().unwrap();
    let cal = synthetic_calibration_dir();
    let config = dir.path().join("closed.toml");
    std::fs::write(&config, "[navigator.integration]\nopen_loop = false\n").unwrap();
    let map = dir.path().join("A.magmap");
    map_build("csv", &map)
        .opt("--calibration", &cal)
        .args(&survey)
        .ok();
    let traj = dir.path().join("t.csv");
    let out = locate("csv", &map, &traj)
        .opt("--calibration", &cal)
        .opt("--config", &config)
        .arg("--all-solutions")
        .arg(test)
        .ok();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("--all-solutions: navigator.integration.open_loop is off"),
        "{stderr}"
    );
    let csv = std::fs::read_to_string(&traj).unwrap();
    let rows: Vec<&str> = csv.lines().skip(1).collect();
    assert!(!rows.is_empty());
    assert!(rows.iter().all(|r| r.contains(",mm_ins,")), "{}", rows[0]);
    assert!(!csv.contains("NaN"));
    // eval --plots: no curve or path of the solutions not run.
    let plots = dir.path().join("plots");
    eval("csv")
        .opt("--calibration", &cal)
        .opt("--config", &config)
        .opt("--plots", &plots)
        .opts("--survey", &survey)
        .opt("--test", test)
        .ok();
    let mut svgs = 0;
    for entry in std::fs::read_dir(&plots).unwrap() {
        let text = std::fs::read_to_string(entry.unwrap().path()).unwrap();
        assert!(!text.contains("NaN"), "a plot holds NaN");
        assert!(text.contains("MM/INS"));
        svgs += 1;
    }
    assert!(svgs >= 2, "{svgs} plots");
}

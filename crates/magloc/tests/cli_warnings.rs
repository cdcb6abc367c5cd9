//! The command line's warnings on synthetic building A (csv logs, whose magnetometer is
//! uncalibrated): one `uncalibrated magnetometer` line per `eval` / `map build` /
//! `locate` run without `--calibration`, none with it; and with
//! `navigator.integration.open_loop` off, `locate --all-solutions` says that only
//! `mm_ins` is written and the plots hold no `NaN` paths for the solutions not run.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use magloc::demo;

fn fixtures() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../fixtures/synthetic")
}

/// (three survey walks, one test walk) of building A.
fn walks() -> (Vec<PathBuf>, PathBuf) {
    let a = fixtures().join("A");
    let survey = demo::logs_with_prefix(&a, "survey").unwrap();
    let test = demo::logs_with_prefix(&a, "test").unwrap();
    (survey[..3].to_vec(), test[0].clone())
}

fn run(args: &[&std::ffi::OsStr]) -> Output {
    let out = Command::new(env!("CARGO_BIN_EXE_magloc"))
        .arg("--quiet")
        .args(args)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

fn uncalibrated_lines(out: &Output) -> usize {
    String::from_utf8_lossy(&out.stderr)
        .lines()
        .filter(|l| l.starts_with("magloc: warning:") && l.contains("uncalibrated magnetometer"))
        .count()
}

#[test]
fn runs_without_calibration_warn_once_and_with_it_not_at_all() {
    let (survey, test) = walks();
    let dir = tempfile::tempdir().unwrap();
    let cal = fixtures().join("calibration");
    let map = dir.path().join("A.magmap");
    let traj = dir.path().join("t.csv");
    for calibrated in [false, true] {
        let mut cal_args: Vec<&std::ffi::OsStr> = Vec::new();
        if calibrated {
            cal_args.extend(["--calibration".as_ref(), cal.as_os_str()]);
        }
        let expected = usize::from(!calibrated);
        // map build
        let mut a: Vec<&std::ffi::OsStr> = vec!["map".as_ref(), "build".as_ref()];
        a.extend([
            "--format".as_ref(),
            "csv".as_ref(),
            "--out".as_ref(),
            map.as_os_str(),
        ]);
        a.extend(cal_args.iter().copied());
        a.extend(survey.iter().map(|p| p.as_os_str()));
        assert_eq!(
            uncalibrated_lines(&run(&a)),
            expected,
            "map build, calibrated {calibrated}"
        );
        // locate
        let mut a: Vec<&std::ffi::OsStr> =
            vec!["locate".as_ref(), "--format".as_ref(), "csv".as_ref()];
        a.extend([
            "--map".as_ref(),
            map.as_os_str(),
            "--out".as_ref(),
            traj.as_os_str(),
        ]);
        a.extend(cal_args.iter().copied());
        a.push(test.as_os_str());
        assert_eq!(
            uncalibrated_lines(&run(&a)),
            expected,
            "locate, calibrated {calibrated}"
        );
        // eval
        let mut a: Vec<&std::ffi::OsStr> =
            vec!["eval".as_ref(), "--format".as_ref(), "csv".as_ref()];
        a.extend(cal_args.iter().copied());
        a.push("--survey".as_ref());
        a.extend(survey.iter().map(|p| p.as_os_str()));
        a.extend(["--test".as_ref(), test.as_os_str()]);
        assert_eq!(
            uncalibrated_lines(&run(&a)),
            expected,
            "eval, calibrated {calibrated}"
        );
    }
}

#[test]
fn with_the_open_loop_off_all_solutions_and_plots_hold_only_mm_ins() {
    let (survey, test) = walks();
    let dir = tempfile::tempdir().unwrap();
    let cal = fixtures().join("calibration");
    let config = dir.path().join("closed.toml");
    std::fs::write(&config, "[navigator.integration]\nopen_loop = false\n").unwrap();
    let map = dir.path().join("A.magmap");
    let mut a: Vec<&std::ffi::OsStr> = vec!["map".as_ref(), "build".as_ref()];
    a.extend([
        "--format".as_ref(),
        "csv".as_ref(),
        "--out".as_ref(),
        map.as_os_str(),
    ]);
    a.extend(["--calibration".as_ref(), cal.as_os_str()]);
    a.extend(survey.iter().map(|p| p.as_os_str()));
    run(&a);
    let traj = dir.path().join("t.csv");
    let common: Vec<&std::ffi::OsStr> = vec![
        "--format".as_ref(),
        "csv".as_ref(),
        "--calibration".as_ref(),
        cal.as_os_str(),
        "--config".as_ref(),
        config.as_os_str(),
    ];
    let mut a: Vec<&std::ffi::OsStr> = vec!["locate".as_ref()];
    a.extend(common.iter().copied());
    a.extend([
        "--map".as_ref(),
        map.as_os_str(),
        "--out".as_ref(),
        traj.as_os_str(),
    ]);
    a.extend(["--all-solutions".as_ref(), test.as_os_str()]);
    let out = run(&a);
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
    let mut a: Vec<&std::ffi::OsStr> = vec!["eval".as_ref()];
    a.extend(common.iter().copied());
    a.extend(["--plots".as_ref(), plots.as_os_str(), "--survey".as_ref()]);
    a.extend(survey.iter().map(|p| p.as_os_str()));
    a.extend(["--test".as_ref(), test.as_os_str()]);
    run(&a);
    let mut svgs = 0;
    for entry in std::fs::read_dir(&plots).unwrap() {
        let text = std::fs::read_to_string(entry.unwrap().path()).unwrap();
        assert!(!text.contains("NaN"), "a plot holds NaN");
        assert!(text.contains("MM/INS"));
        svgs += 1;
    }
    assert!(svgs >= 2, "{svgs} plots");
}

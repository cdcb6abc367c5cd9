//! Shared by the integration tests of `magloc`: the `magloc` binary run with its argument
//! lists (the [`Cli`] builders [`cli`], [`map_build`], [`locate`], [`eval`], run by
//! [`Cli::output`] or [`Cli::ok`]), the committed fixtures' paths, and, for the
//! fault-recovery tests, a synthetic building's survey map and one of its test walks with
//! an IMU gap cut into it. Each test binary uses a part of it.

#![allow(dead_code)]

use std::ffi::{OsStr, OsString};
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use mag_map::MagMap;
use magloc::dataset::{load_walk, MagCalibrations, Walk};
use magloc::demo::{calibrations, default_fixtures, logs_with_prefix};
use magloc::pipeline::{build_survey_map, PipelineConfig};
use magloc::progress::Progress;
use sensor_log::{Format, ReadOptions};

/// The run's stderr; the run must have exited with `code` and without a panic.
pub fn fails(out: &Output, code: i32) -> String {
    let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
    assert_eq!(out.status.code(), Some(code), "{stderr}");
    assert!(!stderr.contains("panicked"), "{stderr}");
    stderr
}

/// The `magloc: error:` line of a run that failed with exit 1 (there must be exactly one).
pub fn error_line(out: &Output) -> String {
    let stderr = fails(out, 1);
    let errors: Vec<&str> = stderr
        .lines()
        .filter(|l| l.starts_with("magloc: error: "))
        .collect();
    assert_eq!(errors.len(), 1, "{stderr}");
    errors[0].to_string()
}

/// `fixtures/synthetic`: the synthetic buildings `A`, `B`, `C` and `calibration`.
pub fn synthetic_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../fixtures/synthetic")
}

/// `fixtures/synthetic/calibration`: the calibration logs of the synthetic phones.
pub fn synthetic_calibration_dir() -> PathBuf {
    synthetic_dir().join("calibration")
}

/// The IPIN 2023 GetSensorData fixture log (floor 0, first 100 s).
pub fn ipin_log() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(
        "../../fixtures/real/ipin2023-floor0/IPIN2023_T3_TrainingTrial01_repetition01_first100s.txt",
    )
}

/// The ILC fixture's directory of logs (site 1, floor 1).
pub fn ilc_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../fixtures/real/ilc-site1-F1/path_data_files")
}

/// The first `n_survey` survey walks and the first `n_test` test walks of synthetic
/// building `building`, sorted; the building must have at least that many.
pub fn synthetic_walks(
    building: &str,
    n_survey: usize,
    n_test: usize,
) -> (Vec<PathBuf>, Vec<PathBuf>) {
    let dir = synthetic_dir().join(building);
    let mut survey = logs_with_prefix(&dir, "survey").unwrap();
    let mut test = logs_with_prefix(&dir, "test").unwrap();
    assert!(
        survey.len() >= n_survey && test.len() >= n_test,
        "fixtures missing in {}",
        dir.display()
    );
    survey.truncate(n_survey);
    test.truncate(n_test);
    (survey, test)
}

/// `magloc map build` of synthetic building A's first three survey walks into
/// `dir/a.magmap`: the map file and the building's first test walk.
pub fn map_file_a(dir: &Path) -> (PathBuf, PathBuf) {
    // Five of the six survey walks: from three the map is too sparse for the matcher's
    // significance test with the area trials factor (no fix accepted on test-01).
    let (survey, test) = synthetic_walks("A", 5, 1);
    let map = dir.join("a.magmap");
    map_build("csv", &map)
        .opt("--calibration", synthetic_calibration_dir())
        .args(&survey)
        .ok();
    (map, test[0].clone())
}

/// A `magloc` command line, built option by option and run with `--quiet` (unless
/// [`Cli::without_quiet`]).
#[derive(Clone, Debug)]
pub struct Cli {
    args: Vec<OsString>,
    quiet: bool,
}

/// `magloc WORDS...` (the subcommand and its first fixed arguments).
pub fn cli(words: &[&str]) -> Cli {
    Cli {
        args: words.iter().map(OsString::from).collect(),
        quiet: true,
    }
}

/// `magloc map build --format FORMAT --out OUT`; the survey logs come after.
pub fn map_build(format: &str, out: impl AsRef<OsStr>) -> Cli {
    cli(&["map", "build"])
        .opt("--format", format)
        .opt("--out", out)
}

/// `magloc locate --format FORMAT --map MAP --out OUT`; the log comes after.
pub fn locate(format: &str, map: impl AsRef<OsStr>, out: impl AsRef<OsStr>) -> Cli {
    cli(&["locate"])
        .opt("--format", format)
        .opt("--map", map)
        .opt("--out", out)
}

/// `magloc eval --format FORMAT`; `--survey` and `--test` come after.
pub fn eval(format: &str) -> Cli {
    cli(&["eval"]).opt("--format", format)
}

impl Cli {
    /// One more argument.
    pub fn arg(mut self, arg: impl AsRef<OsStr>) -> Self {
        self.args.push(arg.as_ref().to_owned());
        self
    }

    /// More arguments.
    pub fn args<S: AsRef<OsStr>>(mut self, args: impl IntoIterator<Item = S>) -> Self {
        self.args
            .extend(args.into_iter().map(|a| a.as_ref().to_owned()));
        self
    }

    /// `NAME VALUE`.
    pub fn opt(self, name: &str, value: impl AsRef<OsStr>) -> Self {
        self.arg(name).arg(value)
    }

    /// `NAME VALUE...` (an option taking several values: `--survey`, `--test`).
    pub fn opts<S: AsRef<OsStr>>(self, name: &str, values: impl IntoIterator<Item = S>) -> Self {
        self.arg(name).args(values)
    }

    /// Run without the `--quiet` flag.
    pub fn without_quiet(mut self) -> Self {
        self.quiet = false;
        self
    }

    /// Run it: its output, whatever its exit status.
    pub fn output(&self) -> Output {
        let mut cmd = Command::new(env!("CARGO_BIN_EXE_magloc"));
        if self.quiet {
            cmd.arg("--quiet");
        }
        cmd.args(&self.args).output().unwrap()
    }

    /// Run it: it must succeed without panicking (stderr shown if not); its output.
    pub fn ok(&self) -> Output {
        let out = self.output();
        let stderr = String::from_utf8_lossy(&out.stderr);
        let args = &self.args;
        assert!(out.status.success(), "magloc {args:?} failed: {stderr}");
        assert!(!stderr.contains("panicked"), "magloc {args:?}: {stderr}");
        out
    }
}

/// A building's map (from its survey walks), its calibrations, and one test walk.
pub struct Fixture {
    pub map: MagMap,
    pub cal: MagCalibrations,
    pub walk: Walk,
}

/// `building`'s map and its test walk `test_log`, with the default configuration.
pub fn fixture(building: &str, test_log: &str) -> Fixture {
    let fixtures = default_fixtures();
    let dir = fixtures.join(building);
    let cal = calibrations(&fixtures).unwrap();
    let opts = ReadOptions::default();
    let survey = logs_with_prefix(&dir, "survey").unwrap();
    let map = build_survey_map(
        &survey,
        Format::Csv,
        &opts,
        &cal,
        &PipelineConfig::default(),
        &Progress::new(false),
    )
    .unwrap()
    .map;
    let walk = load_walk(&dir.join(test_log), Format::Csv, &opts).unwrap();
    Fixture { map, cal, walk }
}

/// The walk with no gyro/accel samples for `gap_s` from 40 % of its truth span (the
/// IMU-gap faults of `cargo xtask faults`); also returns the gap's start, seconds.
pub fn with_imu_gap(walk: &Walk, gap_s: f64) -> (Walk, f64) {
    let t0 = walk.truth.first().unwrap().t_s;
    let t1 = walk.truth.last().unwrap().t_s;
    let ta = t0 + 0.4 * (t1 - t0);
    let mut faulty = walk.clone();
    faulty.imu.retain(|s| !(s.t_s >= ta && s.t_s < ta + gap_s));
    (faulty, ta)
}

//! What a new user's audit (session 19) found wrong with bad input: configuration values
//! out of range refused only when a walk started (or never), logs whose marks and sensors
//! do not overlap positioned to nothing and scored 0.00 m, a survey log of that kind failing
//! the whole map without its name, survey logs of two buildings gridded into one map without
//! a word, and a few misleading messages. Each case: one `magloc: error:` line naming the
//! file and the reason (exit 1; 2 for a bad option value), or a `magloc: warning:` naming
//! the log, and no panic.

mod common;

use std::io::Read;
use std::path::{Path, PathBuf};

use common::{
    cli, error_line, eval, fails, ipin_log, locate, map_build, map_file_a,
    synthetic_calibration_dir, synthetic_dir,
};

fn gunzip(path: &Path) -> String {
    let mut out = String::new();
    flate2::read::GzDecoder::new(std::fs::File::open(path).unwrap())
        .read_to_string(&mut out)
        .unwrap();
    out
}

/// Building A's first test walk as plain CSV, without its dense truth (`T` rows), its
/// waypoints (`W` rows) moved by `shift_s` on the clock: marks and sensors on two clocks.
fn shifted_marks(dir: &Path, name: &str, shift_s: f64) -> PathBuf {
    let text = gunzip(&synthetic_dir().join("A/test-01-midrange-1.csv.gz"));
    let mut out = String::new();
    for line in text.lines() {
        if line.starts_with("T,") {
            continue;
        }
        if let Some(rest) = line.strip_prefix("W,") {
            let (t, xy) = rest.split_once(',').unwrap();
            let t: f64 = t.parse().unwrap();
            out.push_str(&format!("W,{},{xy}\n", t + shift_s));
        } else {
            out.push_str(line);
            out.push('\n');
        }
    }
    let path = dir.join(name);
    std::fs::write(&path, out).unwrap();
    path
}

/// A value out of range is refused when the file is read, naming the file and the key
/// (before: `window_length_m` -1 or NaN failed each walk as "navigation failed" after the
/// map was built; `init_baseline_m` -1 ran with the heading `atan2(0, 0)`; `grid` values
/// failed after every survey log was read, without the file's name).
#[test]
fn config_values_out_of_range_are_refused_naming_the_file_and_the_key() {
    let dir = tempfile::tempdir().unwrap();
    let cases = [
        (
            "wl.json",
            r#"{"navigator":{"sequence":{"window_length_m":-1}}}"#,
            "navigator.sequence: window_length_m",
        ),
        (
            "wl.toml",
            "[navigator.sequence]\nwindow_length_m = nan\n",
            "navigator.sequence: window_length_m",
        ),
        (
            "rms.json",
            r#"{"navigator":{"matcher":{"max_rms_residual_ut":-3}}}"#,
            "navigator.matcher: ",
        ),
        (
            "zupt.json",
            r#"{"navigator":{"pdr":{"zupt_sigma_m_s":-1}}}"#,
            "navigator.pdr: config zupt_sigma_m_s = -1",
        ),
        (
            "res.json",
            r#"{"grid":{"resolution_m":0}}"#,
            "grid: resolution_m = 0",
        ),
        (
            "base.json",
            r#"{"init_baseline_m":-1}"#,
            "init_baseline_m = -1",
        ),
        (
            "base0.json",
            r#"{"init_baseline_m":0}"#,
            "init_baseline_m = 0",
        ),
        (
            "cov.json",
            r#"{"navigator":{"integration":{"coverage_sigma":-1}}}"#,
            "navigator: integration.coverage_sigma = -1 must be",
        ),
        (
            "fs.toml",
            "[navigator.integration]\nfield_sigma_ut = nan\n",
            "navigator: integration.field_sigma_ut = NaN must be",
        ),
        (
            "wo.json",
            r#"{"navigator":{"integration":{"walk_offset_sigma_ut":[1,-1]}}}"#,
            "navigator: integration.walk_offset_sigma_ut = -1 must be",
        ),
        (
            "same.json",
            r#"{"survey":{"same_place_m":-1}}"#,
            "survey: same_place_m = -1 must be",
        ),
        (
            "share.toml",
            "[survey]\ndistance_share = 1.5\n",
            "survey: distance_share = 1.5 must be",
        ),
        (
            "gait.json",
            r#"{"baselines":{"gait":{"step":{"weinberg_k":-1}}}}"#,
            "baselines.gait: gait.step.weinberg_k must be positive",
        ),
        (
            "fh.json",
            r#"{"navigator":{"integration":{"field_heading":{"gate_sigmas":-3}}}}"#,
            "navigator: integration.field_heading.gate_sigmas = -3 must be",
        ),
    ];
    let (survey, test) = common::synthetic_walks("A", 1, 1);
    for (name, text, key) in cases {
        let file = dir.path().join(name);
        std::fs::write(&file, text).unwrap();
        let line = error_line(&cli(&["config"]).opt("--config", &file).output());
        assert!(
            line.contains(&format!("{name}: invalid configuration: {key}")),
            "{line}"
        );
        // `eval` refuses it before reading a log: a missing survey log is not reached.
        let line = error_line(
            &eval("csv")
                .opt("--config", &file)
                .opts("--survey", [dir.path().join("missing.csv")])
                .opts("--test", &test)
                .output(),
        );
        assert!(line.contains(name) && line.contains(key), "{line}");
        let line = error_line(
            &locate(
                "csv",
                dir.path().join("missing.magmap"),
                dir.path().join("t.csv"),
            )
            .opt("--config", &file)
            .arg(&survey[0])
            .output(),
        );
        assert!(line.contains(name) && line.contains(key), "{line}");
    }
}

/// The validation refuses nothing that runs: the committed configurations pass.
#[test]
fn committed_configs_pass_the_validation() {
    let configs = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../docs/configs");
    let mut n = 0;
    for entry in std::fs::read_dir(&configs).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_some_and(|e| e == "json") {
            cli(&["config"]).opt("--config", &path).ok();
            n += 1;
        }
    }
    assert!(n >= 4, "{n} configurations in {}", configs.display());
}

/// `map build --resolution` out of the gridding's range is a usage error before any log is
/// read (before: exit 1 after reading every survey log; `-1` was clap's "unexpected
/// argument" with a `-- -1` tip).
#[test]
fn map_build_resolution_out_of_range_is_a_usage_error() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("m.magmap");
    for value in ["0", "-1", "nan", "abc"] {
        let stderr = fails(
            &map_build("csv", &out)
                .opt("--resolution", value)
                .arg(dir.path().join("missing.csv"))
                .output(),
            2,
        );
        assert!(stderr.contains("--resolution"), "{stderr}");
        assert!(
            stderr.contains("outside") || stderr.contains("not a number"),
            "{stderr}"
        );
    }
    assert!(!out.exists());
}

/// A test log whose marks are on another clock than its sensors: `locate` refused it with
/// "0 points, 0 of 0 matches accepted" and an empty track (exit 0), `eval` scored it at
/// 0.00 m. Now `locate` fails naming it and the two time spans; `eval` skips it with the
/// reason and evaluates the others.
#[test]
fn a_test_log_positioned_nowhere_is_refused_not_scored_zero() {
    let dir = tempfile::tempdir().unwrap();
    let (map, good) = map_file_a(dir.path());
    let cal = synthetic_calibration_dir();
    let after = shifted_marks(dir.path(), "after.csv", 1000.0);
    let before = shifted_marks(dir.path(), "before.csv", -1000.0);
    let track = dir.path().join("t.csv");
    let line = error_line(
        &locate("csv", &map, &track)
            .opt("--calibration", &cal)
            .arg(&after)
            .output(),
    );
    assert!(line.contains("after.csv: no position computed"), "{line}");
    assert!(line.contains("t = 1010.75 s"), "{line}");
    // Marks before the sensors: a track from the first sample, with a warning.
    let out = locate("csv", &map, &track)
        .opt("--calibration", &cal)
        .arg(&before)
        .ok();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("before.csv: every mark") && stderr.contains("different clocks"),
        "{stderr}"
    );
    let (survey, _) = common::synthetic_walks("A", 5, 0);
    let line = error_line(
        &eval("csv")
            .opt("--calibration", &cal)
            .opts("--survey", &survey)
            .opts("--test", [&after, &before])
            .output(),
    );
    assert!(line.contains("none of the 2 test logs"), "{line}");
    let out = eval("csv")
        .opt("--calibration", &cal)
        .opts("--survey", &survey)
        .opts("--test", [&after, &before, &good])
        .ok();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("skipped") && stderr.contains("after.csv: no position computed"),
        "{stderr}"
    );
    assert!(
        stderr.contains("before.csv: no ground-truth point within the positioned stretch"),
        "{stderr}"
    );
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(stdout.contains("+ 1 test logs"), "{stdout}");
}

/// A survey log whose marks are on another clock than its sensors gives no survey
/// sample: alone it failed the map as "no usable survey samples (empty input or all
/// non-finite)" without a name; beside good ones it is now skipped by name.
#[test]
fn a_survey_log_without_samples_between_its_marks_is_skipped_by_name() {
    let dir = tempfile::tempdir().unwrap();
    let after = shifted_marks(dir.path(), "after.csv", 1000.0);
    let out = dir.path().join("m.magmap");
    let line = error_line(&map_build("csv", &out).arg(&after).output());
    assert!(
        line.contains("after.csv: no survey sample between its marks"),
        "{line}"
    );
    let (survey, _) = common::synthetic_walks("A", 2, 0);
    let run = map_build("csv", &out)
        .opt("--calibration", synthetic_calibration_dir())
        .arg(&after)
        .args(&survey)
        .ok();
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert!(
        stderr.contains("skipped") && stderr.contains("after.csv: no survey sample"),
        "{stderr}"
    );
    let stdout = String::from_utf8_lossy(&run.stdout);
    assert!(stdout.contains("from 2 of 3 survey walks"), "{stdout}");
    // Without a calibration log, the uncalibrated warning counts the 2 walks gridded, not
    // the skipped one.
    let run = map_build("csv", &out).arg(&after).args(&survey).ok();
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert!(
        stderr.contains("2 of 2 walks: uncalibrated magnetometer"),
        "{stderr}"
    );
}

/// Survey logs that say they are of two buildings (or floors) are gridded into one map
/// over each other: a warning now says so, and `eval` warns about a test log of a floor
/// or building the survey does not have. One building: no warning.
#[test]
fn survey_logs_of_two_buildings_warn() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("m.magmap");
    let cal = synthetic_calibration_dir();
    let a = synthetic_dir().join("A/survey-01.csv.gz");
    let b = synthetic_dir().join("B/survey-01.csv.gz");
    let run = map_build("csv", &out)
        .opt("--calibration", &cal)
        .args([&a, &b])
        .ok();
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert!(
        stderr.contains("the survey logs are of 2 floors or buildings (building A: survey-01.csv.gz; building B: survey-01.csv.gz)"),
        "{stderr}"
    );
    let (survey, _) = common::synthetic_walks("A", 2, 0);
    let run = map_build("csv", &out)
        .opt("--calibration", &cal)
        .args(&survey)
        .ok();
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert!(!stderr.contains("floors or buildings"), "{stderr}");
    let test_b = synthetic_dir().join("B/test-01-midrange-1.csv.gz");
    let run = eval("csv")
        .opt("--calibration", &cal)
        .opts("--survey", &survey)
        .opts("--test", [&test_b])
        .ok();
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert!(
        stderr.contains("test-01-midrange-1.csv.gz: the test log is of building B, the survey logs of building A"),
        "{stderr}"
    );
}

/// A GSD log without any `POSI` on a map without a geodetic origin: the warning that the
/// log "is placed with its own first POSI as origin" was printed for a log that has none;
/// now only the error about the missing start.
#[test]
fn a_gsd_log_without_posi_gets_no_warning_about_its_first_posi() {
    let dir = tempfile::tempdir().unwrap();
    let (map, _) = map_file_a(dir.path());
    let text = std::fs::read_to_string(ipin_log()).unwrap();
    let log = dir.path().join("noposi.txt");
    let kept: String = text
        .lines()
        .filter(|l| !l.starts_with("POSI"))
        .map(|l| format!("{l}\n"))
        .collect();
    std::fs::write(&log, kept).unwrap();
    let out = locate("gsd", &map, dir.path().join("t.csv"))
        .arg(&log)
        .output();
    let line = error_line(&out);
    assert!(line.contains("noposi.txt: no --init given"), "{line}");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!stderr.contains("first POSI"), "{stderr}");
}

/// An empty file or a directory given as the map: said as such (before: "map file is
/// truncated", "map file I/O: Is a directory (os error 21)").
#[test]
fn an_empty_file_or_a_directory_as_the_map_says_so() {
    let dir = tempfile::tempdir().unwrap();
    let empty = dir.path().join("empty.magmap");
    std::fs::write(&empty, "").unwrap();
    let sub = dir.path().join("maps");
    std::fs::create_dir(&sub).unwrap();
    let log = common::synthetic_walks("A", 0, 1).1.remove(0);
    for (map, says) in [
        (&empty, "empty.magmap: empty file"),
        (&sub, "maps: is a directory, not a map file"),
    ] {
        let line = error_line(&cli(&["map", "info"]).arg(map).output());
        assert!(line.contains(says), "{line}");
        let line = error_line(
            &locate("csv", map, dir.path().join("t.csv"))
                .arg(&log)
                .output(),
        );
        assert!(line.contains(says), "{line}");
    }
}

/// A key that is not one names the closest key, not the section's hundred-odd keys (before:
/// serde's "expected one of" list of every `navigator.integration` key, some 6 kB on one line).
#[test]
fn an_unknown_key_names_the_closest_one() {
    let dir = tempfile::tempdir().unwrap();
    for (name, text) in [
        (
            "k.json",
            r#"{"navigator":{"integration":{"fault_check_rato":0.5}}}"#,
        ),
        (
            "k.toml",
            "[navigator.integration]\nfault_check_rato = 0.5\n",
        ),
    ] {
        let file = dir.path().join(name);
        std::fs::write(&file, text).unwrap();
        let line = error_line(&cli(&["config"]).opt("--config", &file).output());
        assert!(
            line.contains("unknown field `fault_check_rato`, did you mean `fault_check_ratio`?"),
            "{line}"
        );
        assert!(
            !line.contains("expected one of") && line.len() < 300,
            "{line}"
        );
    }
}

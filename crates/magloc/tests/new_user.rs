//! What a new user's review (session 13) found wrong with bad input and bad options:
//! each case gives one clear `magloc: error:` line naming the file and the reason, exits
//! 1 (2 for a bad option value), and never overwrites an input.

mod common;

use std::path::Path;

use common::{
    cli, error_line, eval, fails, ipin_log, locate, map_build, map_file_a,
    synthetic_calibration_dir,
};

#[test]
fn outputs_never_overwrite_an_input() {
    let dir = tempfile::tempdir().unwrap();
    let (map, test) = map_file_a(dir.path());
    let log = dir.path().join("test.csv.gz");
    std::fs::copy(&test, &log).unwrap();
    let before = std::fs::read(&log).unwrap();
    let map_before = std::fs::read(&map).unwrap();
    let cal = synthetic_calibration_dir();
    // `--out` is the log itself, or the map (spelt another way).
    for out in [log.clone(), dir.path().join(".").join("a.magmap")] {
        let line = error_line(
            &locate("csv", &map, &out)
                .opt("--calibration", &cal)
                .arg(&log)
                .output(),
        );
        assert!(line.contains("--out would overwrite the input"), "{line}");
    }
    // `--geojson` and `--out` the same file.
    let track = dir.path().join("t.csv");
    let line = error_line(
        &locate("csv", &map, &track)
            .opt("--geojson", &track)
            .arg(&log)
            .output(),
    );
    assert!(line.contains("given to both --out and --geojson"), "{line}");
    // `map build --out` a survey log, `eval --json` a test log.
    let line = error_line(&map_build("csv", &log).arg(&log).output());
    assert!(line.contains("--out would overwrite the input"), "{line}");
    let line = error_line(
        &eval("csv")
            .opt("--json", &log)
            .opts("--survey", [&log])
            .opts("--test", [&log])
            .output(),
    );
    assert!(line.contains("--json would overwrite the input"), "{line}");
    assert_eq!(
        std::fs::read(&log).unwrap(),
        before,
        "the log was overwritten"
    );
    assert_eq!(
        std::fs::read(&map).unwrap(),
        map_before,
        "the map was overwritten"
    );
    assert!(!track.exists());
}

#[test]
fn unusable_outputs_are_refused_before_the_run() {
    let dir = tempfile::tempdir().unwrap();
    let (map, test) = map_file_a(dir.path());
    let missing_dir = dir.path().join("no-such-dir").join("t.csv");
    let line = error_line(&locate("csv", &map, &missing_dir).arg(&test).output());
    assert!(line.contains("does not exist"), "{line}");
    let line = error_line(&locate("csv", &map, dir.path()).arg(&test).output());
    assert!(
        line.contains("is a directory (--out takes a file name)"),
        "{line}"
    );
    // `--plots` an existing file: refused before the survey is read (the survey log
    // does not even exist).
    let file = dir.path().join("plots");
    std::fs::write(&file, b"x").unwrap();
    let line = error_line(
        &eval("csv")
            .opt("--plots", &file)
            .opts("--survey", [dir.path().join("missing.csv")])
            .opts("--test", [&test])
            .output(),
    );
    assert!(
        line.contains("is a file, not a directory (--plots"),
        "{line}"
    );
    // `--plot` draws SVG: another extension is a bad option value (exit 2).
    let png = dir.path().join("t.png");
    let stderr = fails(
        &locate("csv", &map, dir.path().join("t.csv"))
            .opt("--plot", &png)
            .arg(&test)
            .output(),
        2,
    );
    assert!(stderr.contains("must end in .svg"), "{stderr}");
    assert!(!png.exists());
}

#[test]
fn a_reader_error_gives_its_reason_once() {
    let dir = tempfile::tempdir().unwrap();
    let (map, _) = map_file_a(dir.path());
    let missing = dir.path().join("missing.csv");
    let line = error_line(
        &locate("csv", &map, dir.path().join("t.csv"))
            .arg(&missing)
            .output(),
    );
    assert_eq!(
        line.matches("No such file or directory").count(),
        1,
        "{line}"
    );
    // A GSD log read as ILC, the only survey log: its name once, then its line number.
    let out = map_build("ilc", dir.path().join("m.magmap"))
        .arg(ipin_log())
        .output();
    let line = error_line(&out);
    let name = ipin_log().display().to_string();
    assert_eq!(line.matches(name.as_str()).count(), 1, "{line}");
    assert!(line.contains(&format!("{name}:")), "{line}");
    assert!(line.contains("use --format gsd"), "{line}");
}

#[test]
fn locate_gsd_on_a_map_without_origin_reports_a_bad_log_alone() {
    let dir = tempfile::tempdir().unwrap();
    let (map, _) = map_file_a(dir.path());
    // A log that does not exist, and a directory: one error line each, no warning about
    // the map's geodetic origin (that is for a log that can be placed).
    let missing = dir.path().join("missing.txt");
    for log in [missing.as_path(), dir.path()] {
        let out = locate("gsd", &map, dir.path().join("t.csv"))
            .arg(log)
            .output();
        let stderr = fails(&out, 1);
        assert_eq!(stderr.lines().count(), 1, "{stderr}");
        assert!(!stderr.contains("geodetic origin"), "{stderr}");
    }
    let out = locate("gsd", &map, dir.path().join("t.csv"))
        .arg(dir.path())
        .output();
    assert!(error_line(&out).contains("is a directory, not a log file"));
    // A usable log still gets the warning.
    let out = locate("gsd", &map, dir.path().join("t.csv"))
        .arg(ipin_log())
        .ok();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("geodetic origin"), "{stderr}");
}

#[test]
fn eval_warns_about_a_test_log_that_is_also_a_survey_log() {
    let out = eval("gsd")
        .opts("--survey", [ipin_log()])
        .opts("--test", [ipin_log()])
        .ok();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("is both a survey and a test log"),
        "{stderr}"
    );
    // A copy of it under the same name elsewhere.
    let dir = tempfile::tempdir().unwrap();
    let copy = dir.path().join(ipin_log().file_name().unwrap());
    std::fs::copy(ipin_log(), &copy).unwrap();
    let out = eval("gsd")
        .opts("--survey", [ipin_log()])
        .opts("--test", [&copy])
        .ok();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("has the file name of survey log"),
        "{stderr}"
    );
}

#[test]
fn demo_names_the_buildings_it_has() {
    let dir = tempfile::tempdir().unwrap();
    let line = error_line(
        &cli(&["demo"])
            .opt("--buildings", "A,Z")
            .opt("--out", dir.path().join("demo"))
            .output(),
    );
    assert!(line.contains(r#"no building "Z""#), "{line}");
    assert!(line.contains("A, B, C"), "{line}");
    assert!(!dir.path().join("demo").exists(), "nothing is written");
}

#[test]
fn config_errors_say_what_is_wrong_with_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let config = |name: &str, text: &str| {
        let p = dir.path().join(name);
        std::fs::write(&p, text).unwrap();
        error_line(&cli(&["config"]).opt("--config", &p).output())
    };
    let line = config("empty.json", "");
    assert!(line.contains("empty.json: empty file"), "{line}");
    let line = config("my.conf", "[navigator.sequence]\nwindow_length_m = 6.0\n");
    assert!(line.contains("this file reads as TOML"), "{line}");
    // An empty TOML file changes nothing: it is valid.
    let p = dir.path().join("empty.toml");
    std::fs::write(&p, "").unwrap();
    cli(&["config"]).opt("--config", &p).ok();
}

#[test]
fn without_format_the_logs_own_format_is_used() {
    let dir = tempfile::tempdir().unwrap();
    let map = dir.path().join("ipin.magmap");
    map_build("gsd", &map).arg(ipin_log()).ok();
    let track = |format: Option<&str>| {
        let out = dir.path().join("t.csv");
        let mut c = cli(&["locate"]).opt("--map", &map).opt("--out", &out);
        if let Some(f) = format {
            c = c.opt("--format", f);
        }
        let o = c.arg(ipin_log()).ok();
        (o.stdout, std::fs::read(&out).unwrap())
    };
    assert_eq!(track(None), track(Some("gsd")));
    // `map build` and `eval` on a directory of synthetic CSV walks.
    let synthetic = common::synthetic_dir().join("A");
    let m2 = dir.path().join("a.magmap");
    cli(&["map", "build"])
        .opt("--out", &m2)
        .opt("--calibration", synthetic_calibration_dir())
        .arg(&synthetic)
        .ok();
    // A file nothing can be told from.
    let garbage = dir.path().join("x.txt");
    std::fs::write(&garbage, [0u8, 159, 146, 150, 7, 1, 2]).unwrap();
    let line = error_line(
        &cli(&["locate"])
            .opt("--map", &map)
            .opt("--out", dir.path().join("g.csv"))
            .arg(&garbage)
            .output(),
    );
    assert!(line.contains("cannot tell the log format"), "{line}");
    assert!(line.contains("x.txt"), "{line}");
}

#[test]
fn a_log_given_as_the_map_is_named_as_a_log() {
    let line = error_line(&cli(&["map", "info"]).arg(ipin_log()).output());
    assert!(line.contains("not a magloc map file"), "{line}");
    assert!(
        line.contains("this looks like a GetSensorData logfile"),
        "{line}"
    );
    assert!(line.contains("magloc map build"), "{line}");
}

#[test]
fn locate_warns_about_a_start_off_the_map() {
    let dir = tempfile::tempdir().unwrap();
    let (map, test) = map_file_a(dir.path());
    let cal = synthetic_calibration_dir();
    let run = |init: Option<&str>| {
        let mut c = locate("csv", &map, dir.path().join("t.csv")).opt("--calibration", &cal);
        if let Some(i) = init {
            c = c.opt("--init", i);
        }
        String::from_utf8_lossy(&c.arg(&test).ok().stderr).into_owned()
    };
    assert!(!run(None).contains("outside the map"));
    let stderr = run(Some("500,500,0"));
    assert!(stderr.contains("starts at (500.0, 500.0) m, "), "{stderr}");
    assert!(stderr.contains("m outside the map"), "{stderr}");
    // A few metres beside the map is a start, not a wrong frame.
    assert!(!run(Some("-5,5,0")).contains("outside the map"));
}

#[test]
fn eval_says_a_test_log_without_marks_has_no_ground_truth() {
    let dir = tempfile::tempdir().unwrap();
    let text = std::fs::read_to_string(ipin_log()).unwrap();
    let no_posi: String = text
        .lines()
        .filter(|l| !l.starts_with("POSI;"))
        .map(|l| format!("{l}\n"))
        .collect();
    let test = dir.path().join("no-posi.txt");
    std::fs::write(&test, no_posi).unwrap();
    let out = eval("gsd")
        .opts("--survey", [ipin_log()])
        .opts("--test", [&test, &ipin_log()])
        .ok();
    let stderr = String::from_utf8_lossy(&out.stderr);
    let skipped = stderr
        .lines()
        .find(|l| l.contains("skipped") && l.contains("no-posi.txt"))
        .unwrap_or_else(|| panic!("{stderr}"));
    assert!(skipped.contains("no ground truth"), "{skipped}");
    assert!(!skipped.contains("never moves"), "{skipped}");
}

#[test]
fn eval_plots_of_test_logs_of_one_name_do_not_overwrite_each_other() {
    let dir = tempfile::tempdir().unwrap();
    let (a, b) = (dir.path().join("a"), dir.path().join("b"));
    let name = ipin_log().file_name().unwrap().to_owned();
    for d in [&a, &b] {
        std::fs::create_dir(d).unwrap();
        std::fs::copy(ipin_log(), d.join(&name)).unwrap();
    }
    // A test log named `cep` would otherwise replace the CEP curves.
    std::fs::copy(ipin_log(), a.join("cep.txt")).unwrap();
    let plots = dir.path().join("plots");
    eval("gsd")
        .opt("--plots", &plots)
        .opts("--survey", [ipin_log()])
        .opts("--test", [a.join(&name), b.join(&name), a.join("cep.txt")])
        .ok();
    let mut files: Vec<String> = std::fs::read_dir(&plots)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    files.sort();
    let stem = Path::new(&name).file_stem().unwrap().to_string_lossy();
    let mut expected = vec![
        "cep-2.svg".to_string(),
        "cep.svg".to_string(),
        format!("{stem}-2.svg"),
        format!("{stem}.svg"),
    ];
    expected.sort();
    assert_eq!(files, expected);
    let cep = std::fs::read_to_string(plots.join("cep.svg")).unwrap();
    assert!(cep.contains("MM/INS"), "cep.svg is the CEP curves");
}

//! `--smooth` (the offline smoothed closed loop `mm_ins_smoothed`) on a synthetic
//! fixture: `eval --smooth` adds the solution with the same keys as `mm_ins` and changes
//! nothing else; without it the report has no trace of it; `locate --smooth` writes the
//! smoothed track in place of `mm_ins`.

mod common;

use common::{eval, locate, map_file_a, synthetic_calibration_dir, synthetic_walks};
use serde_json::Value;

fn keys(v: &Value) -> Vec<String> {
    let mut k: Vec<String> = v.as_object().unwrap().keys().cloned().collect();
    k.sort();
    k
}

/// The report without its timing (wall times differ between runs).
fn untimed(mut v: Value) -> Value {
    v.as_object_mut().unwrap().remove("timing");
    v
}

#[test]
fn eval_smooth_adds_the_solution_and_changes_nothing_else() {
    // Five survey walks: from three the map is too sparse for any fix (`map_file_a`).
    let (survey, test) = synthetic_walks("A", 5, 1);
    let calibration = synthetic_calibration_dir();
    let dir = tempfile::tempdir().unwrap();
    let run = |json: &std::path::Path, smooth: Option<&str>| {
        let mut c = eval("csv")
            .opt("--calibration", &calibration)
            .opt("--json", json)
            .opts("--survey", &survey)
            .opts("--test", &test);
        if let Some(s) = smooth {
            c = c.arg(s);
        }
        let out = c.ok();
        let report: Value = serde_json::from_str(&std::fs::read_to_string(json).unwrap()).unwrap();
        (String::from_utf8_lossy(&out.stdout).into_owned(), report)
    };
    let (plain_out, plain) = run(&dir.path().join("plain.json"), None);
    let (smooth_out, smooth) = run(&dir.path().join("smooth.json"), Some("--smooth"));
    let (sim_out, sim) = run(&dir.path().join("sim.json"), Some("--smooth=similarity"));

    assert!(!plain_out.contains("smoothed"), "{plain_out}");
    assert!(!plain.to_string().contains("mm_ins_smoothed"));
    for (out, report) in [(&smooth_out, &smooth), (&sim_out, &sim)] {
        assert!(out.contains("\nsmoothed "), "{out}");
        let s = &report["summary"]["mm_ins_smoothed"];
        assert_eq!(keys(s), keys(&report["summary"]["mm_ins"]));
        let t = &report["tests"][0]["solutions"];
        assert_eq!(keys(&t["mm_ins_smoothed"]), keys(&t["mm_ins"]));
        // The same truth instants, the same fixes.
        assert_eq!(s["n_points"], report["summary"]["mm_ins"]["n_points"]);
        assert_eq!(s["matches"], report["summary"]["mm_ins"]["matches"]);
        assert!(s["matches"].as_u64().unwrap() > 0);
        // Every other figure is the plain run's.
        let mut rest = report.clone();
        rest["summary"]
            .as_object_mut()
            .unwrap()
            .remove("mm_ins_smoothed");
        rest["tests"][0]["solutions"]
            .as_object_mut()
            .unwrap()
            .remove("mm_ins_smoothed");
        assert_eq!(untimed(rest), untimed(plain.clone()));
        // Table rows other than the smoothed one are the plain run's.
        let without: Vec<&str> = out.lines().filter(|l| !l.starts_with("smoothed")).collect();
        assert_eq!(without, plain_out.lines().collect::<Vec<_>>());
    }
    // With fixes in the walk the smoothed track is not the forward one.
    assert_ne!(
        smooth["summary"]["mm_ins_smoothed"]["mean_m"],
        smooth["summary"]["mm_ins"]["mean_m"]
    );
}

#[test]
fn locate_smooth_writes_the_smoothed_track() {
    let calibration = synthetic_calibration_dir();
    let dir = tempfile::tempdir().unwrap();
    let (map, test) = map_file_a(dir.path());
    let read = |smooth: Option<&str>, all: bool| {
        let out = dir.path().join("track.csv");
        let mut c = locate("csv", &map, &out).opt("--calibration", &calibration);
        if let Some(s) = smooth {
            c = c.arg(s);
        }
        if all {
            c = c.arg("--all-solutions");
        }
        c.arg(&test).ok();
        std::fs::read_to_string(&out).unwrap()
    };
    let rows = |text: &str, solution: &str| -> Vec<Vec<String>> {
        text.lines()
            .skip(1)
            .map(|l| l.split(',').map(str::to_string).collect::<Vec<_>>())
            .filter(|f| f[4] == solution)
            .collect()
    };
    let plain = read(None, false);
    let smooth = read(Some("--smooth"), false);
    assert!(rows(&plain, "mm_ins_smoothed").is_empty());
    assert!(rows(&smooth, "mm_ins").is_empty());
    let (p, s) = (rows(&plain, "mm_ins"), rows(&smooth, "mm_ins_smoothed"));
    assert_eq!(p.len(), s.len());
    assert!(p.len() > 100);
    // Same instants and match flags; positions moved somewhere, not after the last fix.
    assert!(p.iter().zip(&s).all(|(a, b)| a[0] == b[0] && a[5] == b[5]));
    assert!(p.iter().zip(&s).any(|(a, b)| a[1] != b[1] || a[2] != b[2]));
    let (mut last_s, last_p) = (s[s.len() - 1].clone(), &p[p.len() - 1]);
    last_s[4] = "mm_ins".into();
    assert_eq!(&last_s, last_p);
    // With --all-solutions the causal mm_ins is written beside it.
    let all = read(Some("--smooth"), true);
    assert_eq!(rows(&all, "mm_ins").len(), p.len());
    assert_eq!(rows(&all, "mm_ins_smoothed").len(), p.len());
}

#[test]
fn eval_plots_draw_the_smoothed_track_only_with_smooth() {
    let (survey, test) = synthetic_walks("A", 3, 1);
    let calibration = synthetic_calibration_dir();
    let dir = tempfile::tempdir().unwrap();
    let svgs = |plots: &std::path::Path, smooth: bool| -> String {
        let mut c = eval("csv")
            .opt("--calibration", &calibration)
            .opt("--plots", plots)
            .opts("--survey", &survey)
            .opts("--test", &test);
        if smooth {
            c = c.arg("--smooth");
        }
        c.ok();
        let mut all = String::new();
        for e in std::fs::read_dir(plots).unwrap() {
            all += &std::fs::read_to_string(e.unwrap().path()).unwrap();
        }
        all
    };
    let plain = svgs(&dir.path().join("plain"), false);
    let smooth = svgs(&dir.path().join("smooth"), true);
    assert!(plain.contains("MM/INS") && !plain.contains("MM/INS smoothed"));
    // The walk's track and the CEP curve.
    assert!(
        smooth.matches("MM/INS smoothed").count() >= 2,
        "{}",
        smooth.len()
    );
}

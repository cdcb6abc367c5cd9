//! How well a survey's walks repeat each other travels with the map (format version 4):
//! `map build` stores the build's figure, `map info` and `eval`'s report show it, and
//! `locate` gives it to the navigator as `eval` does, where
//! `navigator.integration.poor_fit_min_repeatability` reads it.

mod common;

use common::{cli, eval, locate, map_build, synthetic_calibration_dir, synthetic_walks};

#[test]
fn the_survey_repeatability_reaches_locate_through_the_map_file() {
    let calibration = synthetic_calibration_dir();
    let dir = tempfile::tempdir().unwrap();
    // Building C's survey walks cross each other.
    let (survey, test) = synthetic_walks("C", 9, 1);
    let map = dir.path().join("c.magmap");
    map_build("csv", &map)
        .opt("--calibration", &calibration)
        .args(&survey)
        .ok();
    let info = String::from_utf8_lossy(&cli(&["map", "info"]).arg(&map).ok().stdout).into_owned();
    let line = info
        .lines()
        .find(|l| l.starts_with("survey:     walks repeat each other at r "))
        .unwrap_or_else(|| panic!("{info}"));
    let r_info: f64 = line["survey:     walks repeat each other at r ".len()..]
        .split_whitespace()
        .next()
        .unwrap()
        .parse()
        .unwrap();
    assert!(r_info > 0.5 && r_info <= 1.0, "{line}");
    // `eval` reports the same figure, built the same way.
    let json = dir.path().join("report.json");
    eval("csv")
        .opt("--calibration", &calibration)
        .arg("--survey")
        .args(&survey)
        .arg("--test")
        .args(&test)
        .opt("--json", &json)
        .ok();
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    let r_eval = report["map"]["survey_repeatability"].as_f64().unwrap();
    assert!((r_eval - r_info).abs() <= 0.005, "{r_eval} vs {line}");

    // `locate`: on this walk the poor-fit consensus gives fixes. A condition above the
    // map's figure holds it back (as the consensus switched off does); one below it
    // leaves the defaults' track.
    let write = |name: &str, json: &str| {
        let p = dir.path().join(name);
        std::fs::write(&p, json).unwrap();
        p
    };
    let none = write("none.json", "{}");
    let off = write(
        "off.json",
        r#"{"navigator":{"integration":{"poor_fit_consensus":0}}}"#,
    );
    let above = write(
        "above.json",
        &format!(
            r#"{{"navigator":{{"integration":{{"poor_fit_min_repeatability":{}}}}}}}"#,
            r_info + 0.01
        ),
    );
    let below = write(
        "below.json",
        &format!(
            r#"{{"navigator":{{"integration":{{"poor_fit_min_repeatability":{}}}}}}}"#,
            r_info - 0.01
        ),
    );
    let track = |config: &std::path::Path| {
        let out = dir.path().join("track.csv");
        locate("csv", &map, &out)
            .opt("--calibration", &calibration)
            .opt("--config", config)
            .arg(&test[0])
            .ok();
        std::fs::read_to_string(&out).unwrap()
    };
    let defaults = track(&none);
    let consensus_off = track(&off);
    assert_ne!(
        defaults, consensus_off,
        "the consensus should act on this walk"
    );
    assert_eq!(track(&above), consensus_off);
    assert_eq!(track(&below), defaults);
}

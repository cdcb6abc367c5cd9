//! What a survey measured per phone model travels in the map file (format version 3) to
//! `locate`: `map build` with `step_sigma_from_survey` stores the factors, `map info`
//! shows them, `locate` uses them on a log of that model, and warns when the map holds
//! none for the log's model.

mod common;

use common::{cli, locate, map_build, synthetic_calibration_dir, synthetic_walks};

#[test]
fn the_survey_step_sigmas_reach_locate_through_the_map_file() {
    let calibration = synthetic_calibration_dir();
    let dir = tempfile::tempdir().unwrap();
    let (survey, test) = synthetic_walks("A", 5, 2);
    let write = |name: &str, json: &str| {
        let p = dir.path().join(name);
        std::fs::write(&p, json).unwrap();
        p
    };
    let on = write("on.json", r#"{"step_sigma_from_survey":true}"#);
    let off = write("off.json", r#"{"step_sigma_from_survey":false}"#);
    let build = |name: &str, config: &std::path::Path| {
        let map = dir.path().join(name);
        map_build("csv", &map)
            .opt("--calibration", &calibration)
            .opt("--config", config)
            .args(&survey)
            .ok();
        map
    };
    let map_on = build("on.magmap", &on);
    let map_off = build("off.magmap", &off);
    let info = |map: &std::path::Path| {
        String::from_utf8_lossy(&cli(&["map", "info"]).arg(map).ok().stdout).into_owned()
    };
    // The survey walks are all of model midrange-1.
    let info_on = info(&map_on);
    assert!(
        info_on.contains("phone:      midrange-1, step sigmas x "),
        "{info_on}"
    );
    assert!(!info(&map_off).contains("phone:"));
    let run = |map: &std::path::Path, config: &std::path::Path, log: &std::path::Path| {
        let out = dir.path().join("track.csv");
        let o = locate("csv", map, &out)
            .opt("--calibration", &calibration)
            .opt("--config", config)
            .arg(log)
            .ok();
        (
            String::from_utf8_lossy(&o.stderr).into_owned(),
            std::fs::read_to_string(&out).unwrap(),
        )
    };
    // test-01 is of midrange-1: with the option on and the factors in the map, the
    // track differs from the configured sigmas' and there is no warning.
    let (err_on, track_on) = run(&map_on, &on, &test[0]);
    let (_, track_off) = run(&map_on, &off, &test[0]);
    assert!(!err_on.contains("measured of phone model"), "{err_on}");
    assert_ne!(track_on, track_off);
    // A map without them: the option warns and runs as off.
    let (err, track) = run(&map_off, &on, &test[0]);
    assert!(
        err.contains(
            "nothing its survey measured of phone model midrange-1 for step_sigma_from_survey"
        ),
        "{err}"
    );
    assert_eq!(track, track_off);
    // test-02 is of midrange-2, which the survey does not have.
    let (err, _) = run(&map_on, &on, &test[1]);
    assert!(err.contains("phone model midrange-2"), "{err}");
}

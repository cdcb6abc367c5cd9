//! One warning per run when walks have an uncalibrated magnetometer and no calibration
//! log for their phone model (building A without `--calibration`: MM/INS RMS
//! 0.38 → 1.73 m, silently before); none with the calibration logs, none for logs the
//! phone calibrated.

mod common;

use common::{ilc_dir, synthetic_dir};
use magloc::dataset::{load_walk, MagCalibrations};
use magloc::demo;
use magloc::pipeline::{
    build_survey_map, calibration_warning, run_test, uncalibrated_warning, PipelineConfig,
};
use magloc::progress::Progress;
use sensor_log::{Format, ReadOptions};

/// Building A (csv) through the pipeline with `calibrations`: (survey walks + test walks,
/// the warning).
fn building_a(calibrations: &MagCalibrations) -> (usize, Option<String>) {
    let a = synthetic_dir().join("A");
    let survey = demo::logs_with_prefix(&a, "survey").unwrap();
    let tests = demo::logs_with_prefix(&a, "test").unwrap();
    assert!(
        !survey.is_empty() && !tests.is_empty(),
        "no fixtures in {a:?}"
    );
    let opts = ReadOptions::default();
    let config = PipelineConfig::default();
    let map = build_survey_map(
        &survey,
        Format::Csv,
        &opts,
        calibrations,
        &config,
        &Progress::new(false),
    )
    .unwrap();
    assert!(map.skipped.is_empty(), "{:?}", map.skipped);
    let runs: Vec<_> = tests
        .iter()
        .map(|p| {
            let w = load_walk(p, Format::Csv, &opts).unwrap();
            run_test(w, &map.map, calibrations, &config).unwrap()
        })
        .collect();
    (survey.len() + tests.len(), calibration_warning(&map, &runs))
}

#[test]
fn building_a_without_calibration_logs_warns_once_naming_the_walks_and_the_fallback() {
    let (walks, warning) = building_a(&MagCalibrations::default());
    let warning = warning.expect("uncalibrated walks without a calibration log: a warning");
    assert!(!warning.contains('\n'), "one line: {warning}");
    assert!(
        warning.starts_with(&format!(
            "{walks} of {walks} walks: uncalibrated magnetometer"
        )),
        "{warning}"
    );
    assert!(warning.contains("no --calibration log"), "{warning}");
    // The synthetic walks turn enough for a sphere fit on themselves.
    assert!(
        warning.contains("hard-iron bias fitted on the walk itself (self-fit)"),
        "{warning}"
    );
    // The phone models of the fixtures' calibration logs, which would have matched.
    for phone in ["midrange-1", "midrange-2"] {
        assert!(warning.contains(phone), "{phone}: {warning}");
    }
}

#[test]
fn building_a_with_its_calibration_logs_has_no_warning() {
    let calibrations = demo::calibrations(&synthetic_dir()).unwrap();
    let (_, warning) = building_a(&calibrations);
    assert_eq!(warning, None);
}

#[test]
fn phone_calibrated_walks_have_no_warning_and_the_count_is_of_the_others() {
    assert_eq!(
        uncalibrated_warning([("pixel", "phone"), ("x", "calibration log")]),
        None
    );
    assert_eq!(uncalibrated_warning([]), None);
    let w = uncalibrated_warning([
        ("pixel", "phone"),
        ("a", "self-fit"),
        ("b", "none"),
        ("a", "self-fit"),
    ])
    .unwrap();
    assert!(w.starts_with("3 of 4 walks: "), "{w}");
    assert!(w.contains("(a, b)"), "phone models once each: {w}");
    assert!(w.contains("(self-fit) for 2"), "{w}");
    assert!(w.contains("(none) for 1"), "{w}");
    assert!(!w.contains("pixel"), "{w}");
}

#[test]
fn ilc_logs_carry_the_phones_calibrated_field_and_have_no_warning() {
    let dir = ilc_dir();
    let logs = magloc::dataset::expand_logs(&[dir], Format::Ilc).unwrap();
    assert!(!logs.is_empty());
    let map = build_survey_map(
        &logs,
        Format::Ilc,
        &ReadOptions::default(),
        &MagCalibrations::default(),
        &PipelineConfig::default(),
        &Progress::new(false),
    )
    .unwrap();
    assert_eq!(map.mag_bias.len(), logs.len());
    assert!(
        map.mag_bias.iter().all(|(_, s)| *s == "phone"),
        "{:?}",
        map.mag_bias
    );
    assert_eq!(calibration_warning(&map, &[]), None);
}

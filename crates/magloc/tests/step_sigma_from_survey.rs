//! `PipelineConfig::step_sigma_from_survey`: the step velocity update's noise estimated
//! per phone model on the survey walks and used, fixed, on the test walks of that model.

use magloc::dataset::load_walk;
use magloc::demo::{calibrations, default_fixtures, logs_with_prefix};
use magloc::pipeline::{build_survey_map, make_report, run_test_on, PipelineConfig};
use magloc::progress::Progress;
use sensor_log::{Format, ReadOptions};

#[test]
fn the_survey_walks_set_the_test_walks_step_sigmas_per_phone_model() {
    let fixtures = default_fixtures();
    let dir = fixtures.join("A");
    let cal = calibrations(&fixtures).unwrap();
    let opts = ReadOptions::default();
    let survey = logs_with_prefix(&dir, "survey").unwrap();
    let map_with = |config: &PipelineConfig| {
        build_survey_map(
            &survey,
            Format::Csv,
            &opts,
            &cal,
            config,
            &Progress::new(false),
        )
        .unwrap()
    };
    let same = load_walk(&dir.join("test-01-midrange-1.csv.gz"), Format::Csv, &opts).unwrap();
    let other = load_walk(&dir.join("test-02-midrange-2.csv.gz"), Format::Csv, &opts).unwrap();
    assert_eq!(same.phone(), "midrange-1");
    assert_eq!(other.phone(), "midrange-2");

    // Off: no factors, the test walks keep the configured sigmas.
    let off = PipelineConfig {
        step_sigma_from_survey: false,
        ..PipelineConfig::default()
    };
    let m = map_with(&off);
    assert!(m.step_sigma_by_phone.is_empty());
    assert_eq!(m.config_for(&same, &off), off);

    // On (the default since session 21): the survey walks (all of phone model midrange-1) give a factor. The simulated
    // walker's step velocity is almost exact, so the forward factor is at the lower
    // limit; the lateral sigma is left as configured ([1, 1]).
    let on = PipelineConfig {
        step_sigma_from_survey: true,
        ..PipelineConfig::default()
    };
    let m = map_with(&on);
    let phones: Vec<&str> = m.step_sigma_by_phone.keys().map(String::as_str).collect();
    assert_eq!(phones, ["midrange-1"]);
    let [f, l] = m.step_sigma_by_phone["midrange-1"];
    assert_eq!(f, on.step_sigma_from_survey_limits[0]);
    assert_eq!(l, 1.0);
    let d = off.navigator.pdr.step_sigmas;
    let c = m.config_for(&same, &on);
    assert_eq!(c.navigator.pdr.step_sigmas.forward_m_s, d.forward_m_s * f);
    assert_eq!(c.navigator.pdr.step_sigmas.lateral_m_s, d.lateral_m_s);
    // A model the survey does not have keeps the configured sigmas.
    assert_eq!(m.config_for(&other, &on), on);
    // Wider limits: the factor itself, below the default limit, and the lateral one.
    let wide = PipelineConfig {
        step_sigma_from_survey_limits: [0.01, 10.0],
        step_sigma_from_survey_lateral_limits: [0.01, 10.0],
        ..on.clone()
    };
    let [fw, lw] = map_with(&wide).step_sigma_by_phone["midrange-1"];
    assert!(fw < f && lw < 1.0, "{fw} {lw}");

    // The report names the factors; the test walk runs under them.
    let nav_map = m.nav_map(&on);
    let run = run_test_on(same.clone(), &nav_map, &cal, &m.config_for(&same, &on)).unwrap();
    let report = make_report(Format::Csv, survey.len(), 1, &m, &[run], &[]);
    let json = serde_json::to_value(&report).unwrap();
    assert_eq!(json["map"]["step_sigma_by_phone"]["midrange-1"][0], f);
    let m_off = map_with(&off);
    let run = run_test_on(same, &m_off.nav_map(&off), &cal, &off).unwrap();
    let report = make_report(Format::Csv, survey.len(), 1, &m_off, &[run], &[]);
    let json = serde_json::to_value(&report).unwrap();
    assert!(json["map"].get("step_sigma_by_phone").is_none());
}

#[test]
fn the_survey_step_sigma_settings_are_checked() {
    for (lim, lat) in [
        ([1.5, 2.0], [1.0, 1.0]),
        ([0.5, 0.9], [1.0, 1.0]),
        ([0.0, 2.0], [1.0, 1.0]),
        ([0.5, 2.0], [0.5, f64::NAN]),
    ] {
        let c = PipelineConfig {
            step_sigma_from_survey_limits: lim,
            step_sigma_from_survey_lateral_limits: lat,
            ..PipelineConfig::default()
        };
        let e = c.validate().unwrap_err().to_string();
        assert!(e.contains("step_sigma_from_survey"), "{e}");
    }
    PipelineConfig::default().validate().unwrap();
}

//! Shared set-up of the fault-recovery tests: a synthetic building's survey map and one
//! of its test walks with an IMU gap cut into it.

use mag_map::MagMap;
use magloc::dataset::{load_walk, MagCalibrations, Walk};
use magloc::demo::{calibrations, default_fixtures, logs_with_prefix};
use magloc::pipeline::{build_survey_map, PipelineConfig};
use magloc::progress::Progress;
use sensor_log::{Format, ReadOptions};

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

//! A heading lost in an IMU gap during a walk must not end the closed loop (issue 8):
//! synthetic building B, test walk 1, no gyro/accel samples for 1 s at 40 % of the walk
//! (the `imu-gap-1s` fault of `cargo xtask faults`). Without the navigator's
//! re-acquisition this walk stays lost (5.4 m RMS over its last quarter); with it,
//! the error over the last quarter must come back within 1 m of the fault-free run's.

use fusion::metrics::track_errors;
use magloc::dataset::load_walk;
use magloc::demo::{calibrations, default_fixtures};
use magloc::pipeline::{build_survey_map, run_test, PipelineConfig};
use magloc::progress::Progress;
use sensor_log::{Format, ReadOptions};

fn rms(v: &[f64]) -> f64 {
    (v.iter().map(|e| e * e).sum::<f64>() / v.len().max(1) as f64).sqrt()
}

#[test]
fn the_closed_loop_recovers_after_an_imu_gap() {
    let fixtures = default_fixtures();
    let dir = fixtures.join("B");
    let cal = calibrations(&fixtures).unwrap();
    let opts = ReadOptions::default();
    let config = PipelineConfig::default();
    let mut survey: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| {
            p.file_name()
                .unwrap()
                .to_string_lossy()
                .starts_with("survey")
        })
        .collect();
    survey.sort();
    let map = build_survey_map(
        &survey,
        Format::Csv,
        &opts,
        &cal,
        &config,
        &Progress::new(false),
    )
    .unwrap()
    .map;
    let walk = load_walk(&dir.join("test-01-midrange-1.csv.gz"), Format::Csv, &opts).unwrap();
    let t0 = walk.truth.first().unwrap().t_s;
    let t1 = walk.truth.last().unwrap().t_s;
    let ta = t0 + 0.4 * (t1 - t0);
    let tail_from_s = t0 + 0.75 * (t1 - t0);
    let tail: Vec<_> = walk
        .truth
        .iter()
        .filter(|p| p.t_s >= tail_from_s)
        .copied()
        .collect();
    let clean = run_test(walk.clone(), &map, &cal, &config).unwrap();
    let mut faulty = walk.clone();
    faulty.imu.retain(|s| !(s.t_s >= ta && s.t_s < ta + 1.0));
    let run = run_test(faulty, &map, &cal, &config).unwrap();
    assert_eq!(run.trajectory.inputs.imu_gaps, 1, "the gap is seen");
    let clean_tail = rms(&track_errors(&clean.trajectory.mm_ins, &tail));
    let tail_rms = rms(&track_errors(&run.trajectory.mm_ins, &tail));
    let ins_tail = rms(&track_errors(&run.trajectory.ins, &tail));
    eprintln!(
        "last quarter RMS: MM/INS {tail_rms:.2} m after the gap, {clean_tail:.2} m without; INS {ins_tail:.2} m"
    );
    assert!(
        tail_rms <= clean_tail + 1.0,
        "MM/INS {tail_rms:.2} m over the last quarter after a 1 s IMU gap, {clean_tail:.2} m without it"
    );
}

//! A heading lost in an IMU gap during a walk must not end the closed loop (issue 8):
//! synthetic building A, test walk 2, no gyro/accel samples for 1 s at 40 % of the walk
//! (the `imu-gap-1s` fault of `cargo xtask faults`). Without the navigator's
//! re-acquisition (`reacquire_after_rejections` and `reacquire_after_fault` 0) this walk
//! stays lost (16.0 m RMS over its last quarter, against 0.34 m fault-free); with it, the
//! error over the last quarter must come back within 1 m of the fault-free run's.
//! (Building B's walk 1, used at first, recovers without re-acquisition since the PDR
//! defaults changed, so it no longer tested it.)

mod common;

use fusion::metrics::track_errors;
use magloc::pipeline::{run_test, PipelineConfig};

fn rms(v: &[f64]) -> f64 {
    (v.iter().map(|e| e * e).sum::<f64>() / v.len().max(1) as f64).sqrt()
}

#[test]
fn the_closed_loop_recovers_after_an_imu_gap() {
    let common::Fixture { map, cal, walk } = common::fixture("A", "test-02-midrange-2.csv.gz");
    let config = PipelineConfig::default();
    let t0 = walk.truth.first().unwrap().t_s;
    let t1 = walk.truth.last().unwrap().t_s;
    let tail_from_s = t0 + 0.75 * (t1 - t0);
    let tail: Vec<_> = walk
        .truth
        .iter()
        .filter(|p| p.t_s >= tail_from_s)
        .copied()
        .collect();
    let clean = run_test(walk.clone(), &map, &cal, &config).unwrap();
    let (faulty, _) = common::with_imu_gap(&walk, 1.0);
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

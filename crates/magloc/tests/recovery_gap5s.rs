//! A false match right after a long IMU gap must not be taken (issue 8): synthetic
//! building B, test walk 1, no gyro/accel samples for 5 s at 40 % of the walk (the
//! `imu-gap-5s` fault of `cargo xtask faults`). The covariance bridged over the gap is
//! wide, so the EKF gate passes almost any match then; without the navigator's
//! confirmation of a large first correction after a gap
//! (`IntegrationConfig::suspect_confirm_m`), one match 15.7 m from the truth, 1 s after
//! the gap, was applied and moved the closed loop 12 m off. Every accepted closed-loop
//! match after the gap must lie within `FALSE_ACCEPT_M` (3 m) of the truth. (The walk
//! still does not recover: the INS walks at twice the walker's speed for seconds after
//! the bridge, and no rigid placement fits that track; see docs/results.md.)

mod common;

use fusion::metrics::{track_position_at, FALSE_ACCEPT_M};
use fusion::Solution;
use magloc::pipeline::{run_test, PipelineConfig};

#[test]
fn no_false_match_is_taken_right_after_a_long_imu_gap() {
    let common::Fixture { map, cal, walk } = common::fixture("B", "test-01-midrange-1.csv.gz");
    let config = PipelineConfig::default();
    let (faulty, ta) = common::with_imu_gap(&walk, 5.0);
    let run = run_test(faulty, &map, &cal, &config).unwrap();
    assert_eq!(run.trajectory.inputs.imu_gaps, 1, "the gap is seen");
    let mut accepted = 0;
    let mut false_accepts = Vec::new();
    for e in run
        .trajectory
        .events
        .iter()
        .filter(|e| e.solution == Solution::MmIns && e.accepted && e.t_s >= ta)
    {
        accepted += 1;
        let truth = track_position_at(&walk.truth, e.t_s).unwrap();
        let err_m = (e.position_m[0] - truth[0]).hypot(e.position_m[1] - truth[1]);
        if err_m > FALSE_ACCEPT_M {
            false_accepts.push((e.t_s, err_m));
        }
    }
    eprintln!("{accepted} closed-loop matches accepted after the gap, false: {false_accepts:?}");
    assert!(
        false_accepts.is_empty(),
        "accepted closed-loop matches more than {FALSE_ACCEPT_M} m from the truth after a 5 s IMU gap (t s, error m): {false_accepts:?}"
    );
}

//! `fusion::run_observed`: the run of `fusion::run` with a progress callback. A simulated
//! walk of three laps of a 14 m square: the same trajectory as `run`, and the callback sees
//! the pushed inputs counted up to the last one.

mod common;

use fusion::{NavInput, NavigatorConfig, PROGRESS_EVERY};
use ins_pdr::{ImuSample, MagSample};

#[test]
fn run_observed_reports_progress_and_runs_as_run_does() {
    let plan = common::square_loop(3);
    let (_, inputs) = common::simulated_inputs(&plan, &common::wavy_field_n, 5);
    let (mut imu, mut mag) = (Vec::<ImuSample>::new(), Vec::<MagSample>::new());
    for input in &inputs {
        match input {
            NavInput::Imu(s) => imu.push(*s),
            NavInput::Mag(m) => mag.push(*m),
        }
    }
    let map = common::map_30m(|x, y| {
        let f = common::wavy_field_n([x, y, 0.0]);
        [f[1], f[2]]
    });
    let config = NavigatorConfig::default();
    let init = common::square_loop_start(0.0);
    let start_s = 2.0;
    let plain = fusion::run(&map, &config, init, start_s, &imu, &mag).unwrap();
    let mut seen = Vec::new();
    let observed = fusion::run_observed(&map, &config, init, start_s, &imu, &mag, &mut |n| {
        seen.push(n)
    })
    .unwrap();
    assert_eq!(plain.mm_ins, observed.mm_ins);
    assert_eq!(plain.events.len(), observed.events.len());
    assert!(!plain.mm_ins.is_empty());
    let total = imu.len() + mag.len();
    assert!(total > 2 * PROGRESS_EVERY, "{total} inputs");
    assert_eq!(seen.first(), Some(&0));
    assert_eq!(seen.last(), Some(&total));
    assert!(seen.windows(2).all(|w| w[0] < w[1]));
    assert_eq!(seen.len(), total.div_ceil(PROGRESS_EVERY) + 1);
    // The run's span: from the start to the last sample.
    let last = inputs.last().unwrap().t_s();
    assert!((plain.duration_s - (last - start_s)).abs() < 1e-12);
}

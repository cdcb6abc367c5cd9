//! Shared by the simulated-walk tests of the navigator: a `sim` walk as navigator inputs,
//! and a run that starts matching at a given time.

#![allow(dead_code)]

use fusion::{merge_inputs, NavInput, Navigator, NavigatorConfig};
use ins_pdr::{ImuSample, MagSample, PdrInit};
use mag_map::MagMap;
use sim::{
    simulate_imu, simulate_mag, simulate_walk, GaitParams, ImuErrors, Kinematics, MagErrors,
    WalkPlan,
};

/// `plan` walked at the default gait and sampled at 100 Hz; a midrange IMU (seed `seed`)
/// and a perfect 50 Hz magnetometer reading the ENU field `field_n` (seed `seed + 1`),
/// merged in time order.
pub fn simulated_inputs(
    plan: &WalkPlan,
    field_n: &dyn Fn([f64; 3]) -> [f64; 3],
    seed: u64,
) -> (Kinematics, Vec<NavInput>) {
    let kin = simulate_walk(plan, &GaitParams::default(), 100.0).unwrap();
    let s = simulate_imu(&kin, &ImuErrors::midrange(100.0, seed), seed).unwrap();
    let imu: Vec<ImuSample> = s
        .gyro
        .iter()
        .zip(&s.accel)
        .map(|(g, a)| ImuSample {
            t_s: g.t_s,
            gyro_rad_s: g.xyz,
            accel_m_s2: a.xyz,
        })
        .collect();
    let mag: Vec<MagSample> = simulate_mag(&kin, field_n, &MagErrors::perfect(50.0), seed + 1)
        .unwrap()
        .iter()
        .map(|m| MagSample {
            t_s: m.t_s,
            field_ut: m.field_ut,
        })
        .collect();
    (kin, merge_inputs(&imu, &mag))
}

/// Runs `inputs` through a navigator on `map`; matching starts at `start_s`, from `init`'s
/// pose (before that the PDR aligns), or at once when `start_s` is `None`.
pub fn run_navigator(
    map: &MagMap,
    config: NavigatorConfig,
    init: PdrInit,
    inputs: &[NavInput],
    start_s: Option<f64>,
) -> Navigator {
    let mut nav = Navigator::new(map, config, init).unwrap();
    let mut started = start_s.is_none();
    nav.set_matching(started);
    for input in inputs {
        if !started && start_s.is_some_and(|t| input.t_s() >= t) {
            nav.reset_pose(init.pos_n_m, init.heading_rad).unwrap();
            nav.set_matching(true);
            started = true;
        }
        nav.push(input).unwrap();
    }
    nav
}

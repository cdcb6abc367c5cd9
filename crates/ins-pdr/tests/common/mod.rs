//! Shared helpers of the integration tests: sim streams to `ins-pdr` samples, and a run
//! of [`Pdr`] over a simulated walk.
#![allow(dead_code)]

use ins_pdr::{pair_imu, ImuOutput, ImuSample, Pdr, PdrConfig, PdrInit, Vec3Sample};
use sim::{ImuErrors, Kinematics};

/// Pairs the simulated gyro and accel streams (accel interpolated to gyro times).
pub fn imu_samples(streams: &sim::ImuStreams) -> Vec<ImuSample> {
    let g: Vec<Vec3Sample> = streams
        .gyro
        .iter()
        .map(|r| Vec3Sample {
            t_s: r.t_s,
            xyz: r.xyz,
        })
        .collect();
    let a: Vec<Vec3Sample> = streams
        .accel
        .iter()
        .map(|r| Vec3Sample {
            t_s: r.t_s,
            xyz: r.xyz,
        })
        .collect();
    pair_imu(&g, &a, 0.1).expect("pairing")
}

/// A mid-range phone at `rate_hz` whose accelerometer lags the gyro by a third of a
/// sample (so pairing interpolates).
pub fn phone(rate_hz: f64, seed: u64) -> ImuErrors {
    let mut e = ImuErrors::midrange(rate_hz, seed);
    e.accel_time_offset_s = 0.33 / rate_hz;
    e
}

/// Initial state from the truth's first sample: position and heading known (as the
/// caller of a PDR knows them), roll and pitch aligned from the data.
pub fn init_from(kin: &Kinematics) -> PdrInit {
    let s0 = &kin.samples[0];
    let c = s0.c_nb;
    PdrInit {
        pos_n_m: s0.pos_n_m,
        heading_rad: c[1][1].atan2(c[0][1]),
        roll_pitch_rad: None,
    }
}

/// Runs a PDR over the samples; returns every output.
pub fn run(pdr: &mut Pdr, samples: &[ImuSample]) -> Vec<ImuOutput> {
    let mut out = Vec::with_capacity(samples.len());
    for s in samples {
        if let Some(o) = pdr.push_imu(s).expect("push_imu") {
            out.push(o);
        }
    }
    out
}

/// The truth sample of `kin` nearest to `t_s`.
pub fn truth_at(kin: &Kinematics, t_s: f64) -> &sim::KinSample {
    kin.samples
        .iter()
        .min_by(|a, b| (a.t_s - t_s).abs().total_cmp(&(b.t_s - t_s).abs()))
        .expect("a walk has samples")
}

/// Heading of body +y of a row-major `c_nb`.
pub fn heading_of(c: &[[f64; 3]; 3]) -> f64 {
    c[1][1].atan2(c[0][1])
}

pub fn wrap(a: f64) -> f64 {
    ins_pdr::attitude::wrap_angle(a)
}

/// Default config with the Weinberg K given.
pub fn config_with_k(k: f64) -> PdrConfig {
    let mut c = PdrConfig::default();
    c.step.weinberg_k = k;
    c
}

// ---------------------------------------------------------------------------------------
// Scenarios shared by the assertions (sim_walks.rs) and the printed figures (figures.rs).

use ins_pdr::weinberg_k_from_distance;
use sim::{simulate_imu, simulate_walk, GaitParams, Leg, WalkPlan};

pub fn plan(start: [f64; 2], legs: Vec<Leg>) -> WalkPlan {
    WalkPlan {
        start_m: start,
        start_heading_rad: None,
        legs,
    }
}

/// A straight 60 m walk to the north-east between two stands, at `rate_hz`, and its
/// IMU samples from a mid-range phone of `seed` held normally (the phone-turning tests
/// turn these samples).
pub fn diagonal_60m_walk(rate_hz: f64, seed: u64) -> (Kinematics, Vec<ImuSample>) {
    let p = plan(
        [0.0, 0.0],
        vec![
            Leg::Stand { duration_s: 3.0 },
            Leg::Walk { to_m: [42.0, 42.0] },
            Leg::Stand { duration_s: 2.0 },
        ],
    );
    let kin = simulate_walk(&p, &GaitParams::default(), rate_hz).unwrap();
    let streams = sim::simulate_imu_on(&kin.walk, &phone(rate_hz, seed), seed).unwrap();
    let imu = imu_samples(&streams);
    (kin, imu)
}

/// A walk east 20 m, a stand of `stand_s` at the far end (the walker stops, turns and
/// walks back), the walk back west, at `rate_hz`: the kinematics and the first and last
/// instants of the far stand.
pub fn out_and_back_walk(stand_s: f64, rate_hz: f64) -> (Kinematics, f64, f64) {
    let p = plan(
        [0.0, 0.0],
        vec![
            Leg::Stand { duration_s: 3.0 },
            Leg::Walk { to_m: [20.0, 0.0] },
            Leg::Stand {
                duration_s: stand_s,
            },
            Leg::Walk { to_m: [0.0, 0.0] },
            Leg::Stand { duration_s: 1.0 },
        ],
    );
    let kin = simulate_walk(&p, &GaitParams::default(), rate_hz).unwrap();
    let stand_t: Vec<f64> = kin
        .samples
        .iter()
        .filter(|s| !s.walking && s.pos_n_m[0] > 10.0)
        .map(|s| s.t_s)
        .collect();
    let (s0, s1) = (stand_t[0], stand_t[stand_t.len() - 1]);
    (kin, s0, s1)
}

/// Calibrates the Weinberg K on a separate 30 m walk of the same walker (another path,
/// another phone seed): K = known distance / Σ amplitude^¼.
pub fn calibrate_k(gait: &GaitParams, rate_hz: f64, seed: u64) -> f64 {
    let p = plan(
        [0.0, 0.0],
        vec![
            Leg::Stand { duration_s: 3.0 },
            Leg::Walk { to_m: [0.0, 30.0] },
            Leg::Stand { duration_s: 2.0 },
        ],
    );
    let kin = simulate_walk(&p, gait, rate_hz).unwrap();
    let imu = imu_samples(&simulate_imu(&kin, &phone(rate_hz, seed), seed).unwrap());
    let mut pdr = Pdr::new(PdrConfig::default(), init_from(&kin)).unwrap();
    let out = run(&mut pdr, &imu);
    let amps: Vec<f64> = out
        .iter()
        .filter_map(|o| o.step.map(|s| s.amplitude_m_s2))
        .collect();
    weinberg_k_from_distance(&amps, 30.0).unwrap()
}

#[derive(Debug, Clone, Copy)]
pub struct StaticResult {
    pub max_speed_m_s: f64,
    pub gyro_bias_est_rad_s: [f64; 3],
    pub gyro_bias_true_rad_s: [f64; 3],
}

pub fn static_60s(seed: u64, cfg: PdrConfig) -> StaticResult {
    let p = plan([3.0, 4.0], vec![Leg::Stand { duration_s: 60.0 }]);
    let kin = simulate_walk(&p, &GaitParams::default(), 100.0).unwrap();
    let streams = simulate_imu(&kin, &phone(100.0, seed), seed).unwrap();
    let imu = imu_samples(&streams);
    let mut init = init_from(&kin);
    init.heading_rad = 0.7;
    let mut pdr = Pdr::new(cfg, init).unwrap();
    let out = run(&mut pdr, &imu);
    let max_speed_m_s = out
        .iter()
        .map(|o| {
            let v = o.state.vel_n_m_s;
            (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt()
        })
        .fold(0.0, f64::max);
    StaticResult {
        max_speed_m_s,
        gyro_bias_est_rad_s: out.last().unwrap().state.gyro_bias_rad_s,
        gyro_bias_true_rad_s: *streams.gyro_bias_rad_s.last().unwrap(),
    }
}

#[derive(Debug, Clone, Copy)]
pub struct WalkResult {
    pub steps_detected: usize,
    pub steps_true: usize,
    pub distance_m: f64,
    pub distance_true_m: f64,
    pub end_error_m: f64,
    pub end_heading_error_deg: f64,
}

/// Runs the PDR over a walk and compares with the truth.
pub fn run_walk(
    p: &WalkPlan,
    gait: &GaitParams,
    rate_hz: f64,
    seed: u64,
    cfg: PdrConfig,
) -> WalkResult {
    let kin = simulate_walk(p, gait, rate_hz).unwrap();
    let imu = imu_samples(&simulate_imu(&kin, &phone(rate_hz, seed), seed).unwrap());
    let mut pdr = Pdr::new(cfg, init_from(&kin)).unwrap();
    let out = run(&mut pdr, &imu);
    let last = out.last().unwrap();
    let truth = truth_at(&kin, last.state.t_s);
    let s0 = kin.samples[0].pos_n_m;
    let e = last.state.pos_n_m;
    let t = truth.pos_n_m;
    WalkResult {
        steps_detected: out.iter().filter(|o| o.step.is_some()).count(),
        steps_true: kin.steps.len(),
        distance_m: ((e[0] - s0[0]).powi(2) + (e[1] - s0[1]).powi(2)).sqrt(),
        distance_true_m: ((t[0] - s0[0]).powi(2) + (t[1] - s0[1]).powi(2)).sqrt(),
        end_error_m: ((e[0] - t[0]).powi(2) + (e[1] - t[1]).powi(2)).sqrt(),
        end_heading_error_deg: wrap(last.state.heading_rad - heading_of(&truth.c_nb)).to_degrees(),
    }
}

/// The straight 100 m walk (diagonal, with stands at both ends).
pub fn straight_100m_plan() -> WalkPlan {
    let d = 100.0 / 2f64.sqrt();
    plan(
        [5.0, -2.0],
        vec![
            Leg::Stand { duration_s: 3.0 },
            Leg::Walk {
                to_m: [5.0 + d, -2.0 + d],
            },
            Leg::Stand { duration_s: 3.0 },
        ],
    )
}

/// A closed 20 m x 12 m rectangle with four turns, back to the start and on for 5 m so
/// the walker faces the start direction again.
pub fn loop_plan() -> WalkPlan {
    plan(
        [0.0, 0.0],
        vec![
            Leg::Stand { duration_s: 3.0 },
            Leg::Walk { to_m: [20.0, 0.0] },
            Leg::Walk { to_m: [20.0, 12.0] },
            Leg::Walk { to_m: [0.0, 12.0] },
            Leg::Walk { to_m: [0.0, 0.0] },
            Leg::Walk { to_m: [5.0, 0.0] },
            Leg::Stand { duration_s: 2.0 },
        ],
    )
}

//! The INS speed right after an IMU fault (issue 8): a bridged 5 s gap and a 3 s clipped
//! IMU (accelerometer at ±1.2 g per axis, gyro at ±0.5 rad/s) injected into a simulated
//! walk; after the fault the step velocity must bring the INS back to the walker's
//! speed within a few strides. Set `FAULT_DIAG=1` to print the speed per second.

mod common;

use common::*;
use ins_pdr::{ImuSample, Pdr, PdrConfig};
use sim::{simulate_imu, simulate_walk, GaitParams, Kinematics, Leg};

#[derive(Debug, Clone, Copy)]
enum Fault {
    Gap { t0_s: f64, len_s: f64 },
    Clip { t0_s: f64, len_s: f64 },
}

impl Fault {
    fn end_s(&self) -> f64 {
        match *self {
            Fault::Gap { t0_s, len_s } | Fault::Clip { t0_s, len_s } => t0_s + len_s,
        }
    }

    fn apply(&self, imu: &[ImuSample]) -> Vec<ImuSample> {
        let g = 1.2 * 9.80665;
        let w = 0.5;
        match *self {
            Fault::Gap { t0_s, len_s } => imu
                .iter()
                .filter(|s| s.t_s < t0_s || s.t_s >= t0_s + len_s)
                .copied()
                .collect(),
            Fault::Clip { t0_s, len_s } => imu
                .iter()
                .map(|s| {
                    let mut s = *s;
                    if s.t_s >= t0_s && s.t_s < t0_s + len_s {
                        for v in &mut s.accel_m_s2 {
                            *v = v.clamp(-g, g);
                        }
                        for v in &mut s.gyro_rad_s {
                            *v = v.clamp(-w, w);
                        }
                    }
                    s
                })
                .collect(),
        }
    }
}

/// A rectangle walk (east 40 m, north 12 m, west 40 m) with stands at both ends.
fn walk() -> Kinematics {
    let p = plan(
        [0.0, 0.0],
        vec![
            Leg::Stand { duration_s: 3.0 },
            Leg::Walk { to_m: [40.0, 0.0] },
            Leg::Walk { to_m: [40.0, 12.0] },
            Leg::Walk { to_m: [0.0, 12.0] },
            Leg::Stand { duration_s: 2.0 },
        ],
    );
    simulate_walk(&p, &GaitParams::default(), 100.0).unwrap()
}

/// INS displacement / true displacement over `[t0, t1]` (on a straight leg: the speed
/// ratio, insensitive to the position corrections of the updates, which a track length
/// would count).
fn speed_ratio(kin: &Kinematics, out: &[ins_pdr::ImuOutput], t0: f64, t1: f64) -> f64 {
    let ins = |t: f64| {
        out.iter()
            .find(|o| o.state.t_s >= t)
            .map(|o| o.state.pos_n_m)
    };
    let truth = |t: f64| kin.samples.iter().find(|s| s.t_s >= t).map(|s| s.pos_n_m);
    let (Some(a), Some(b), Some(c), Some(d)) = (ins(t0), ins(t1), truth(t0), truth(t1)) else {
        return f64::NAN;
    };
    (b[0] - a[0]).hypot(b[1] - a[1]) / (d[0] - c[0]).hypot(d[1] - c[1])
}

/// Runs the walk with the fault; returns the INS/truth speed ratio over the 2-8 s after
/// the fault (the first stride after it is the step detector's to find), on a straight
/// leg.
fn after_fault(fault: Fault, seed: u64, cfg: PdrConfig) -> AfterFault {
    let kin = walk();
    let imu = imu_samples(&simulate_imu(&kin, &phone(100.0, seed), seed).unwrap());
    let imu = fault.apply(&imu);
    let mut pdr = Pdr::new(cfg, init_from(&kin)).unwrap();
    let out = run(&mut pdr, &imu);
    let end = fault.end_s();
    if std::env::var_os("FAULT_DIAG").is_some() {
        let t_start = match fault {
            Fault::Gap { t0_s, .. } | Fault::Clip { t0_s, .. } => t0_s,
        };
        for o in out
            .iter()
            .filter(|o| o.state.t_s >= t_start - 1.0 && o.state.t_s <= end + 10.0)
        {
            let tr = kin
                .samples
                .iter()
                .find(|s| s.t_s >= o.state.t_s - 1e-9)
                .unwrap();
            let c = nalgebra::Matrix3::from_fn(|i, j| tr.c_nb[i][j]);
            let (r_t, p_t) = ins_pdr::attitude::roll_pitch_of(&c);
            let v = o.state.vel_n_m_s;
            let vt = tr.vel_n_m_s;
            let k = (o.state.t_s * 100.0).round() as i64;
            if k % 25 != 0
                && o.step
                    .map(|s| s.update_mahalanobis2.is_none())
                    .unwrap_or(true)
            {
                continue;
            }
            println!(
                "seed {seed} t {:6.2} v {:5.2} ({:5.2}) vz {:5.2} dir {:6.1} hdg {:6.1} roll {:5.1} pitch {:5.1} \
                 ba [{:6.3} {:6.3} {:6.3}] err {:5.2} {}",
                o.state.t_s,
                v[0].hypot(v[1]),
                vt[0].hypot(vt[1]),
                v[2],
                wrap(v[1].atan2(v[0]) - vt[1].atan2(vt[0])).to_degrees(),
                wrap(o.state.heading_rad - heading_of(&tr.c_nb)).to_degrees(),
                (o.state.roll_rad - r_t).to_degrees(),
                (o.state.pitch_rad - p_t).to_degrees(),
                o.state.accel_bias_m_s2[0],
                o.state.accel_bias_m_s2[1],
                o.state.accel_bias_m_s2[2],
                (o.state.pos_n_m[0] - tr.pos_n_m[0]).hypot(o.state.pos_n_m[1] - tr.pos_n_m[1]),
                o.step
                    .and_then(|s| s.update_mahalanobis2)
                    .map(|m| format!("STEP d2 {m:.1}"))
                    .unwrap_or_default(),
            );
        }
    }
    let err = |t: f64| {
        let o = out.iter().find(|o| o.state.t_s >= t).unwrap();
        let tr = kin.samples.iter().find(|s| s.t_s >= t).unwrap();
        (o.state.pos_n_m[0] - tr.pos_n_m[0]).hypot(o.state.pos_n_m[1] - tr.pos_n_m[1])
    };
    AfterFault {
        speed_ratio: speed_ratio(&kin, &out, end + 2.0, end + 8.0),
        error_growth_m: err(end + 9.0) - err(end + 1.0),
    }
}

#[derive(Debug, Clone, Copy)]
struct AfterFault {
    /// INS / true speed over the 2-8 s after the fault.
    speed_ratio: f64,
    /// Growth of the position error from 1 s to 9 s after the fault, m.
    error_growth_m: f64,
}

const GAP: Fault = Fault::Gap {
    t0_s: 12.0,
    len_s: 5.0,
};
/// Clipped through the first corner (at about 3 + 40 / 1.2 = 36 s).
const CLIP: Fault = Fault::Clip {
    t0_s: 35.0,
    len_s: 3.0,
};

#[test]
fn the_speed_after_a_bridged_5_s_gap_is_the_walkers() {
    for seed in [1u64, 2, 3] {
        let r = after_fault(GAP, seed, PdrConfig::default());
        // On a straight leg: right speed, and no new drift (before the fix the tilt
        // kept from the gap's start and an immediate zero-velocity update let the first
        // step updates turn the heading towards a wrong velocity: 8 m in 8 s).
        assert!((r.speed_ratio - 1.0).abs() < 0.2, "seed {seed}: {r:?}");
        assert!(r.error_growth_m < 1.5, "seed {seed}: {r:?}");
    }
}

#[test]
fn the_speed_after_a_clipped_imu_is_the_walkers() {
    for seed in [1u64, 2, 3] {
        // The clipped gyro loses ~50° of the corner (so the error grows: the heading is
        // wrong), but the speed must be the walker's (before the fix: 2.1x, the tilt
        // error of the clipped turn leaking gravity into the velocity).
        let r = after_fault(CLIP, seed, PdrConfig::default());
        assert!((r.speed_ratio - 1.0).abs() < 0.2, "seed {seed}: {r:?}");
    }
}

#[test]
fn clipped_samples_are_flagged_and_a_clean_walk_has_none() {
    let kin = walk();
    let imu = imu_samples(&simulate_imu(&kin, &phone(100.0, 5), 5).unwrap());
    let mut pdr = Pdr::new(PdrConfig::default(), init_from(&kin)).unwrap();
    run(&mut pdr, &imu);
    assert_eq!(pdr.clipped_samples(), 0);
    let mut pdr = Pdr::new(PdrConfig::default(), init_from(&kin)).unwrap();
    run(&mut pdr, &CLIP.apply(&imu));
    assert!(pdr.clipped_samples() > 30, "{}", pdr.clipped_samples());
}

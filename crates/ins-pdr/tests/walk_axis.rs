//! The walking direction relative to the phone (`PdrConfig::walk_axis`) on `sim` walks
//! with surge and sway: a phone held at a yaw offset from the walking direction, and a
//! phone turned in the hand at a stand (what the gyro sees as a turn of the walker).
//! `WALK_AXIS_DIAG=1 cargo test -p ins-pdr --test walk_axis -- --nocapture` prints the
//! direction errors.

mod common;

use common::*;
use ins_pdr::{Pdr, PdrConfig, WalkAxisConfig};
use sim::{simulate_imu_on, simulate_walk, GaitParams, KinSample, Leg, Trajectory, Walk};

const RATE_HZ: f64 = 100.0;

/// A walk whose phone is turned about the vertical by `delta_rad` (smoothstep from `t0_s`
/// to `t1_s`) relative to the walker: a re-grip the gyro sees.
struct Regrip<'a> {
    walk: &'a Walk,
    t0_s: f64,
    t1_s: f64,
    delta_rad: f64,
}

impl Trajectory for Regrip<'_> {
    fn duration_s(&self) -> f64 {
        self.walk.duration_s()
    }

    fn state_at(&self, t_s: f64) -> KinSample {
        let mut k = self.walk.state_at(t_s);
        let len = self.t1_s - self.t0_s;
        let u = ((t_s - self.t0_s) / len).clamp(0.0, 1.0);
        let d = self.delta_rad * (3.0 * u * u - 2.0 * u * u * u);
        let d_dot = self.delta_rad * 6.0 * u * (1.0 - u) / len;
        let c = k.c_nb;
        let (s, co) = d.sin_cos();
        // c' = R_z(d) c; ω' = ω + ḋ cᵀ e_z.
        let mut c2 = c;
        for (j, col) in c2[0].iter_mut().enumerate() {
            *col = co * c[0][j] - s * c[1][j];
        }
        for (j, col) in c2[1].iter_mut().enumerate() {
            *col = s * c[0][j] + co * c[1][j];
        }
        for (w, c2j) in k.omega_b_rad_s.iter_mut().zip(c[2]) {
            *w += d_dot * c2j;
        }
        k.c_nb = c2;
        k
    }
}

/// Direction error of the INS track between two instants against the truth, degrees.
fn direction_error_deg(out: &[ins_pdr::ImuOutput], truth: &Walk, t_a_s: f64, t_b_s: f64) -> f64 {
    let at = |t: f64| {
        out.iter()
            .min_by(|a, b| (a.state.t_s - t).abs().total_cmp(&(b.state.t_s - t).abs()))
            .unwrap()
            .state
            .pos_n_m
    };
    let (a, b) = (at(t_a_s), at(t_b_s));
    let (ta, tb) = (truth.state_at(t_a_s).pos_n_m, truth.state_at(t_b_s).pos_n_m);
    let e = (b[1] - a[1]).atan2(b[0] - a[0]);
    let t = (tb[1] - ta[1]).atan2(tb[0] - ta[0]);
    wrap(e - t).to_degrees()
}

fn diag(msg: &str) {
    if std::env::var_os("WALK_AXIS_DIAG").is_some() {
        eprintln!("{msg}");
    }
}

/// Time at which the truth first satisfies `f` after `after_s`.
fn first_time(kin: &sim::Kinematics, after_s: f64, f: impl Fn(&KinSample) -> bool) -> f64 {
    kin.samples
        .iter()
        .find(|s| s.t_s > after_s && f(s))
        .expect("truth instant")
        .t_s
}

/// A 60 m straight walk with the phone held `offset_deg` off the walking direction, the
/// PDR started at the phone's true heading: the track's direction error from 10 m on.
fn offset_walk_error_deg(offset_deg: f64, seed: u64, cfg: PdrConfig) -> f64 {
    let gait = GaitParams {
        yaw_offset_rad: offset_deg.to_radians(),
        ..GaitParams::default()
    };
    let p = plan(
        [0.0, 0.0],
        vec![
            Leg::Stand { duration_s: 3.0 },
            Leg::Walk { to_m: [42.0, 42.0] },
            Leg::Stand { duration_s: 2.0 },
        ],
    );
    let kin = simulate_walk(&p, &gait, RATE_HZ).unwrap();
    let imu = imu_samples(&simulate_imu_on(&kin.walk, &phone(RATE_HZ, seed), seed).unwrap());
    let mut pdr = Pdr::new(cfg, init_from(&kin)).unwrap();
    let out = run(&mut pdr, &imu);
    let r = |s: &KinSample| s.pos_n_m[0].hypot(s.pos_n_m[1]);
    let t_a = first_time(&kin, 0.0, |s| r(s) > 10.0);
    let t_b = first_time(&kin, t_a, |s| r(s) > 58.0);
    direction_error_deg(&out, &kin.walk, t_a, t_b)
}

fn absolute() -> PdrConfig {
    PdrConfig {
        walk_axis: WalkAxisConfig {
            enabled: true,
            relative: false,
            ..WalkAxisConfig::default()
        },
        ..PdrConfig::default()
    }
}

fn relative() -> PdrConfig {
    let mut c = PdrConfig::default();
    c.walk_axis.enabled = true;
    c
}

#[test]
fn a_phone_held_at_a_yaw_offset_walks_along_the_walking_direction() {
    for (offset, seed) in [(15.0, 5u64), (-15.0, 6)] {
        let off = offset_walk_error_deg(offset, seed, PdrConfig::default());
        let on = offset_walk_error_deg(offset, seed, absolute());
        diag(&format!(
            "offset {offset}°: direction error off {off:.2}°, on {on:.2}°"
        ));
        // Off: the track runs along body +y, i.e. off by the offset.
        assert!((off - offset).abs() < 3.0, "off {off} offset {offset}");
        assert!(on.abs() < 3.0, "on {on} offset {offset}");
    }
}

#[test]
fn without_an_offset_the_walk_axis_changes_little() {
    for seed in [7u64, 8] {
        let off = offset_walk_error_deg(0.0, seed, PdrConfig::default());
        let on = offset_walk_error_deg(0.0, seed, absolute());
        diag(&format!(
            "no offset: direction error off {off:.2}°, on {on:.2}°"
        ));
        assert!(on.abs() < 2.0 && off.abs() < 2.0, "off {off} on {on}");
    }
}

/// Out and back along 40 m with a half turn at the end of a 10 s stand, during which the
/// phone is turned `regrip_deg` further in the hand; the PDR starts at the true (walking = phone) heading.
/// Direction errors of the first and second leg, degrees.
fn regrip_walk_errors_deg(regrip_deg: f64, seed: u64, cfg: PdrConfig) -> (f64, f64) {
    let gait = GaitParams::default();
    let p = plan(
        [0.0, 0.0],
        vec![
            Leg::Stand { duration_s: 3.0 },
            Leg::Walk { to_m: [40.0, 0.0] },
            Leg::Stand { duration_s: 10.0 },
            Leg::Walk { to_m: [0.0, 0.0] },
            Leg::Stand { duration_s: 2.0 },
        ],
    );
    let kin = simulate_walk(&p, &gait, RATE_HZ).unwrap();
    let t_arrive = first_time(&kin, 0.0, |s| s.pos_n_m[0] > 39.99);
    // With the half turn in place at the end of the stand (as at the IPIN stands).
    let t_turn = first_time(&kin, t_arrive, |s| wrap(s.heading_rad).abs() > 0.01);
    let traj = Regrip {
        walk: &kin.walk,
        t0_s: t_turn,
        t1_s: t_turn + 2.0,
        delta_rad: regrip_deg.to_radians(),
    };
    let imu = imu_samples(&simulate_imu_on(&traj, &phone(RATE_HZ, seed), seed).unwrap());
    let mut pdr = Pdr::new(cfg, init_from(&kin)).unwrap();
    let out = run(&mut pdr, &imu);
    let t1a = first_time(&kin, 0.0, |s| s.pos_n_m[0] > 8.0);
    let t1b = first_time(&kin, t1a, |s| s.pos_n_m[0] > 38.0);
    let t2a = first_time(&kin, t_turn + 2.0, |s| s.pos_n_m[0] < 32.0);
    let t2b = first_time(&kin, t2a, |s| s.pos_n_m[0] < 2.0);
    (
        direction_error_deg(&out, &kin.walk, t1a, t1b),
        direction_error_deg(&out, &kin.walk, t2a, t2b),
    )
}

#[test]
fn a_phone_turned_in_the_hand_at_a_stand_is_followed() {
    for (regrip, seed) in [(15.0, 9u64), (-15.0, 10)] {
        let (off1, off2) = regrip_walk_errors_deg(regrip, seed, PdrConfig::default());
        let (on1, on2) = regrip_walk_errors_deg(regrip, seed, relative());
        diag(&format!(
            "regrip {regrip}°: legs 1 / 2 direction error off {off1:.2}° / {off2:.2}°, on {on1:.2}° / {on2:.2}°"
        ));
        // Off: the second leg runs along the turned body +y (a little less: the lateral
        // misclosure of the walk's start pulls the heading part of the way).
        assert!(
            off1.abs() < 2.0 && (off2 - regrip).abs() < 5.0,
            "off {off1} {off2}"
        );
        // On: the first leg is the reference (unchanged), the second follows the walker.
        assert!((on1 - off1).abs() < 0.5, "on {on1} off {off1}");
        assert!(on2.abs() < 3.0, "on {on2} regrip {regrip}");
    }
}

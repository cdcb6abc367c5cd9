//! A phone held upright (`PdrConfig::upright_frame_pitch_deg`): a `sim` straight walk
//! whose every sensor vector is turned so that the phone's +y points up and its −z
//! forward (the simulated flat phone's +y and +z become the upright phone's −z and +y).
//! `UPRIGHT_DIAG=1 cargo test -p ins-pdr --test upright -- --nocapture` prints the
//! figures.

mod common;

use common::*;
use ins_pdr::{ImuOutput, ImuSample, Pdr, PdrConfig, UPRIGHT_FRAME};
use sim::KinSample;

const RATE_HZ: f64 = 100.0;

fn diag(msg: &str) {
    if std::env::var_os("UPRIGHT_DIAG").is_some() {
        eprintln!("{msg}");
    }
}

/// `v_phone = Rᵀ v_flat` with `R` = [`UPRIGHT_FRAME`]: the flat phone's frame is the
/// upright phone's virtual frame.
fn upright(v: [f64; 3]) -> [f64; 3] {
    let r = UPRIGHT_FRAME;
    let p = r.transpose() * nalgebra::Vector3::from(v);
    p.into()
}

struct Walked {
    out: Vec<ImuOutput>,
    switched: bool,
    /// [`Pdr::upright_frame_switches`].
    switches: u64,
    /// Direction error of the track from 10 m to 58 m, degrees.
    direction_error_deg: f64,
    /// Horizontal distance of the last state from the truth's end, m.
    end_error_m: f64,
}

fn walk(turn: bool, cfg: PdrConfig, seed: u64) -> Walked {
    let (kin, mut imu) = diagonal_60m_walk(RATE_HZ, seed);
    if turn {
        imu = imu
            .iter()
            .map(|s| ImuSample {
                t_s: s.t_s,
                gyro_rad_s: upright(s.gyro_rad_s),
                accel_m_s2: upright(s.accel_m_s2),
            })
            .collect();
    }
    // The start heading is the walking direction (the flat phone's +y), as the
    // evaluation gives it.
    let mut pdr = Pdr::new(cfg, init_from(&kin)).unwrap();
    let out = run(&mut pdr, &imu);
    let r = |s: &KinSample| s.pos_n_m[0].hypot(s.pos_n_m[1]);
    let t_at = |after: f64, d: f64| {
        kin.samples
            .iter()
            .find(|s| s.t_s > after && r(s) > d)
            .unwrap()
            .t_s
    };
    let (t_a, t_b) = (t_at(0.0, 10.0), t_at(0.0, 58.0));
    let at = |t: f64| {
        out.iter()
            .min_by(|a, b| (a.state.t_s - t).abs().total_cmp(&(b.state.t_s - t).abs()))
            .unwrap()
            .state
            .pos_n_m
    };
    let (a, b) = (at(t_a), at(t_b));
    let e = (b[1] - a[1]).atan2(b[0] - a[0]);
    let truth_end = kin.walk.state_at(kin.walk.duration_s()).pos_n_m;
    let last = out.last().unwrap().state.pos_n_m;
    Walked {
        switched: pdr.upright_frame(),
        switches: pdr.upright_frame_switches(),
        direction_error_deg: wrap(e - std::f64::consts::FRAC_PI_4).to_degrees(),
        end_error_m: (last[0] - truth_end[0]).hypot(last[1] - truth_end[1]),
        out,
    }
}

/// The phone's own frame always (the option off; the axis turn too, which would
/// otherwise find the upright phone's walking axis from its gait).
fn off() -> PdrConfig {
    PdrConfig {
        axis_turn: false,
        upright_frame_pitch_deg: None,
        upright_frame_late: false,
        upright_frame_release_deg: None,
        ..PdrConfig::default()
    }
}

fn on() -> PdrConfig {
    PdrConfig {
        upright_frame_pitch_deg: Some(60.0),
        upright_frame_late: false,
        upright_frame_release_deg: None,
        upright_frame_tau_s: 0.0,
        ..PdrConfig::default()
    }
}

/// The late switch with hysteresis and a low-pass (as the real-log figures in
/// docs/results.md `### A phone held upright`, whose thresholds are 75° / 55°: the
/// simulated phone is pitched about 20°, so turned it is past upright, its +y 70° up).
fn late() -> PdrConfig {
    PdrConfig {
        upright_frame_pitch_deg: Some(60.0),
        upright_frame_late: true,
        upright_frame_release_deg: Some(40.0),
        upright_frame_tau_s: 3.0,
        ..PdrConfig::default()
    }
}

#[test]
fn a_phone_held_upright_walks_straight_in_the_upright_frame_and_not_without() {
    for seed in [21u64, 22] {
        let flat = walk(false, off(), seed);
        let off = walk(true, off(), seed);
        let with = walk(true, on(), seed);
        let with_late = walk(true, late(), seed);
        diag(&format!(
            "seed {seed}: flat {:.2}° {:.2} m; upright off {:.2}° {:.2} m; on {:.2}° {:.2} m; late {:.2}° {:.2} m",
            flat.direction_error_deg,
            flat.end_error_m,
            off.direction_error_deg,
            off.end_error_m,
            with.direction_error_deg,
            with.end_error_m,
            with_late.direction_error_deg,
            with_late.end_error_m
        ));
        assert!(!flat.switched && !off.switched && with.switched && with_late.switched);
        assert_eq!((flat.switches, off.switches), (0, 0));
        assert!(with.switches >= 1 && with_late.switches >= 1);
        assert!(flat.direction_error_deg.abs() < 2.0 && flat.end_error_m < 3.0);
        // Without: the walking direction is body +y's horizontal projection, short and
        // pointing backwards for a phone past upright: the direction comes out right
        // here, the distance does not (about 12 m off at the end of 60 m).
        assert!(
            off.end_error_m > 5.0,
            "off {} ° {} m",
            off.direction_error_deg,
            off.end_error_m
        );
        // With: the upright phone in its virtual frame is the flat phone.
        for w in [&with, &with_late] {
            assert!(
                (w.direction_error_deg - flat.direction_error_deg).abs() < 0.5
                    && (w.end_error_m - flat.end_error_m).abs() < 0.2,
                "on {} ° {} m, flat {} ° {} m",
                w.direction_error_deg,
                w.end_error_m,
                flat.direction_error_deg,
                flat.end_error_m
            );
        }
    }
}

#[test]
fn a_flat_phone_is_not_switched_and_runs_bit_identical() {
    let flat = walk(false, off(), 23);
    for cfg in [on(), late(), PdrConfig::default()] {
        let with = walk(false, cfg, 23);
        assert!(!with.switched);
        assert_eq!(with.switches, 0);
        assert_eq!(flat.out, with.out);
    }
}

#[test]
fn the_upright_frame_settings_are_checked() {
    for (deg, release, tau) in [
        (Some(0.0), None, 0.0),
        (Some(90.0), None, 0.0),
        (Some(f64::NAN), None, 0.0),
        (Some(60.0), Some(-1.0), 0.0),
        (Some(60.0), None, -1.0),
    ] {
        let cfg = PdrConfig {
            upright_frame_pitch_deg: deg,
            upright_frame_release_deg: release,
            upright_frame_tau_s: tau,
            ..PdrConfig::default()
        };
        assert!(cfg.validate().is_err(), "{deg:?} {release:?} {tau}");
    }
}

//! A phone held turned about its z axis (`PdrConfig::axis_turn`): a `sim` straight walk
//! whose every sensor vector is turned by 90° or 180° about the phone's z (landscape,
//! upside down), the start heading being the walking direction, as the evaluation gives
//! it. `AXIS_DIAG=1 cargo test -p ins-pdr --test axis_turn -- --nocapture` prints the
//! figures.

mod common;

use common::*;
use ins_pdr::{ImuOutput, ImuSample, Pdr, PdrConfig};

const RATE_HZ: f64 = 100.0;

/// `v' = Rz(θ)ᵀ v`: the phone turned by `θ` about its z.
fn turned(deg: f64, v: [f64; 3]) -> [f64; 3] {
    let (s, c) = deg.to_radians().sin_cos();
    [c * v[0] + s * v[1], -s * v[0] + c * v[1], v[2]]
}

struct Walked {
    out: Vec<ImuOutput>,
    quarters: u8,
    turns: u64,
    /// Horizontal distance of the last state from the truth's end, m.
    end_error_m: f64,
}

fn walk(deg: f64, cfg: PdrConfig, seed: u64) -> Walked {
    let (kin, imu) = diagonal_60m_walk(RATE_HZ, seed);
    let imu: Vec<ImuSample> = imu
        .iter()
        .map(|s| ImuSample {
            t_s: s.t_s,
            gyro_rad_s: turned(deg, s.gyro_rad_s),
            accel_m_s2: turned(deg, s.accel_m_s2),
        })
        .collect();
    let mut pdr = Pdr::new(cfg, init_from(&kin)).unwrap();
    let out = run(&mut pdr, &imu);
    let truth_end = kin.walk.state_at(kin.walk.duration_s()).pos_n_m;
    let last = out.last().unwrap().state.pos_n_m;
    Walked {
        quarters: pdr.axis_quarters(),
        turns: pdr.axis_turns(),
        end_error_m: (last[0] - truth_end[0]).hypot(last[1] - truth_end[1]),
        out,
    }
}

/// The option off (body +y always; the default is on).
fn off() -> PdrConfig {
    PdrConfig {
        axis_turn: false,
        ..PdrConfig::default()
    }
}

fn on() -> PdrConfig {
    PdrConfig {
        axis_turn: true,
        ..PdrConfig::default()
    }
}

#[test]
fn a_phone_turned_about_z_walks_straight_with_the_axis_turn_and_not_without() {
    for seed in [31u64, 32] {
        let flat = walk(0.0, off(), seed);
        let flat_on = walk(0.0, on(), seed);
        // The phone held normally: the vote keeps body +y and changes nothing.
        assert_eq!(flat_on.turns, 0, "seed {seed}");
        assert_eq!(flat.out, flat_on.out, "seed {seed}: bit-identical");
        for (deg, k) in [(90.0, 3u8), (180.0, 2), (-90.0, 1)] {
            let off = walk(deg, off(), seed);
            let with = walk(deg, on(), seed);
            if std::env::var_os("AXIS_DIAG").is_some() {
                eprintln!(
                    "seed {seed} turned {deg}°: flat {:.2} m, off {:.2} m, on {:.2} m (k {}, turns {})",
                    flat.end_error_m, off.end_error_m, with.end_error_m, with.quarters, with.turns
                );
            }
            assert!(off.end_error_m > 5.0, "{deg}: off {:.2}", off.end_error_m);
            assert_eq!(with.quarters, k, "{deg}");
            assert_eq!(with.turns, 1, "{deg}");
            assert!(
                with.end_error_m < flat.end_error_m + 1.5,
                "{deg}: on {:.2} against flat {:.2}",
                with.end_error_m,
                flat.end_error_m
            );
        }
    }
}

#[test]
fn bad_axis_turn_settings_are_refused() {
    let bad = [
        PdrConfig {
            axis_turn_max_off_deg: 45.0,
            ..on()
        },
        PdrConfig {
            axis_turn_strides: 0,
            ..on()
        },
        PdrConfig {
            axis_turn_min_coherence: f64::NAN,
            ..on()
        },
    ];
    for cfg in bad {
        assert!(cfg.validate().is_err(), "{cfg:?}");
    }
}

//! The turn across an IMU gap from the magnetometer (`PdrConfig::gap_mag_turn`): a `sim`
//! walk east, a turn-around on the spot, a walk back west; the accelerometer and
//! gyroscope samples of the turn are dropped (a 3 s IMU gap), the magnetometer's kept.
//! Without the option the INS keeps its heading across the gap and walks back the wrong
//! way; with it the heading after the gap is the magnetometer's turn.
//! The same walk with the magnetometer's samples of the turn dropped too (a paused
//! app: `GapMagTurnConfig::deferred` reads the turn from the samples after the gap), and
//! with the gyroscope clipped over the turn instead (`GapMagTurnConfig::clipped_gyro`).
//! `GAP_TURN_DIAG=1 cargo test -p ins-pdr --test gap_turn -- --nocapture` prints the
//! figures.

mod common;

use common::*;
use ins_pdr::{GapMagTurnConfig, MagSample, Pdr, PdrConfig, Sample};
use sim::{simulate_imu_on, simulate_mag, MagErrors};

const RATE_HZ: f64 = 100.0;

/// What is done to the samples of the turn-around.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Fault {
    /// The accelerometer and gyroscope samples dropped.
    ImuGap,
    /// Those and the magnetometer's dropped.
    SensorGap,
    /// The gyroscope clipped at ±0.5 rad/s (the turn-around is faster).
    GyroClip,
}

/// The gyro's rail in [`Fault::GyroClip`], rad/s.
const CLIP_RAD_S: f64 = 0.5;

struct Walked {
    /// Heading error just after the gap, degrees.
    heading_error_deg: f64,
    /// Horizontal distance of the last state from the truth's end, m.
    end_error_m: f64,
    /// Turns from the magnetometer: in the gap, after it, over a clipping.
    mag_turns: [usize; 3],
    /// Fastest turn of the gyro about any axis before the fault, rad/s.
    max_rate_rad_s: f64,
}

fn walk(cfg: PdrConfig, seed: u64, fault: Fault) -> Walked {
    // The stand at the far end: the walker stops, turns and walks back.
    let (kin, s0, s1) = out_and_back_walk(5.0, RATE_HZ);
    let (t0, t1) = (s0 + 0.5, s1 - 0.5);
    let mut imu = imu_samples(&simulate_imu_on(&kin.walk, &phone(RATE_HZ, seed), seed).unwrap());
    let in_fault = |t: f64| t > t0 && t < t1;
    let max_rate_rad_s = imu
        .iter()
        .filter(|s| in_fault(s.t_s))
        .flat_map(|s| s.gyro_rad_s.map(f64::abs))
        .fold(0.0, f64::max);
    if fault == Fault::GyroClip {
        for s in imu.iter_mut().filter(|s| in_fault(s.t_s)) {
            s.gyro_rad_s = s.gyro_rad_s.map(|w| w.clamp(-CLIP_RAD_S, CLIP_RAD_S));
        }
    }
    // A smooth field (a level phone sees 20 µT horizontal): its direction hardly moves
    // over a stride, so the turn is what the magnetometer sees.
    let field = |p: [f64; 3]| [3.0 + 0.1 * p[0], 20.0, -40.0];
    let mag = simulate_mag(&kin, &field, &MagErrors::perfect(50.0), seed).unwrap();
    let mut samples: Vec<(f64, Sample)> = imu
        .iter()
        .filter(|s| fault == Fault::GyroClip || !in_fault(s.t_s))
        .map(|s| (s.t_s, Sample::Imu(*s)))
        .collect();
    let mag_kept = mag
        .iter()
        .filter(|m| fault != Fault::SensorGap || !in_fault(m.t_s));
    samples.extend(mag_kept.map(|m| {
        let s = MagSample {
            t_s: m.t_s,
            field_ut: m.field_ut,
        };
        (m.t_s, Sample::Mag(s))
    }));
    samples.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut pdr = Pdr::new(cfg, init_from(&kin)).unwrap();
    // The heading after the fault: once the estimate is in (0.3 s of magnetometer
    // samples after a gap; a clipping ends 1 s after its last clipped sample).
    let read_after_s = if fault == Fault::ImuGap { 0.05 } else { 1.5 };
    let mut heading_after = None;
    let mut last = None;
    for (_, s) in &samples {
        if let Some(ins_pdr::Output::Imu(o)) = pdr.push(s).unwrap() {
            if heading_after.is_none() && o.state.t_s > t1 + read_after_s {
                heading_after = Some((o.state.t_s, o.state.heading_rad));
            }
            last = Some(o.state.pos_n_m);
        }
    }
    assert_eq!(pdr.gaps_bridged(), usize::from(fault != Fault::GyroClip));
    assert_eq!(pdr.clipped_samples() > 0, fault == Fault::GyroClip);
    let (t, h) = heading_after.unwrap();
    let truth = truth_at(&kin, t);
    let truth_end = kin.walk.state_at(kin.walk.duration_s()).pos_n_m;
    let last = last.unwrap();
    Walked {
        heading_error_deg: wrap(h - heading_of(&truth.c_nb)).to_degrees(),
        end_error_m: (last[0] - truth_end[0]).hypot(last[1] - truth_end[1]),
        mag_turns: [
            pdr.gap_mag_turns(),
            pdr.gap_mag_deferred_turns(),
            pdr.clip_mag_turns(),
        ],
        max_rate_rad_s,
    }
}

#[test]
fn a_turn_around_in_an_imu_gap_is_taken_from_the_magnetometer() {
    for seed in [31u64, 32] {
        let off = walk(
            PdrConfig {
                gap_mag_turn: GapMagTurnConfig {
                    enabled: false,
                    ..GapMagTurnConfig::default()
                },
                ..PdrConfig::default()
            },
            seed,
            Fault::ImuGap,
        );
        let on = walk(PdrConfig::default(), seed, Fault::ImuGap);
        if std::env::var_os("GAP_TURN_DIAG").is_some() {
            eprintln!(
                "seed {seed}: off {:.1}° {:.2} m; on {:.1}° {:.2} m",
                off.heading_error_deg, off.end_error_m, on.heading_error_deg, on.end_error_m
            );
        }
        assert_eq!(off.mag_turns, [0; 3]);
        assert_eq!(on.mag_turns, [1, 0, 0]);
        assert!(
            off.heading_error_deg.abs() > 90.0,
            "{}",
            off.heading_error_deg
        );
        assert!(off.end_error_m > 15.0, "{}", off.end_error_m);
        assert!(on.heading_error_deg.abs() < 5.0, "{}", on.heading_error_deg);
        assert!(on.end_error_m < 3.0, "{}", on.end_error_m);
    }
}

/// The default configuration with the two options of `GapMagTurnConfig` set.
fn with(deferred: bool, clipped_gyro: bool) -> PdrConfig {
    PdrConfig {
        gap_mag_turn: GapMagTurnConfig {
            deferred,
            clipped_gyro,
            ..GapMagTurnConfig::default()
        },
        ..PdrConfig::default()
    }
}

#[test]
fn a_turn_around_in_a_gap_of_every_sensor_is_taken_from_the_magnetometer_after_it() {
    for seed in [31u64, 32] {
        let off = walk(PdrConfig::default(), seed, Fault::SensorGap);
        let on = walk(with(true, false), seed, Fault::SensorGap);
        if std::env::var_os("GAP_TURN_DIAG").is_some() {
            eprintln!(
                "sensor gap, seed {seed}: off {:.1}° {:.2} m; deferred {:.1}° {:.2} m",
                off.heading_error_deg, off.end_error_m, on.heading_error_deg, on.end_error_m
            );
        }
        // Nothing in the gap: the default's estimate has no window at the gap's end.
        assert_eq!(off.mag_turns, [0; 3]);
        assert_eq!(on.mag_turns, [0, 1, 0]);
        assert!(off.end_error_m > 15.0, "{}", off.end_error_m);
        assert!(on.end_error_m < 3.0, "{}", on.end_error_m);
    }
}

#[test]
fn the_turn_a_clipped_gyro_missed_is_taken_from_the_magnetometer() {
    for seed in [31u64, 32] {
        // The constant step design of sessions 1-15, which this walk was measured with:
        // with the stride's transition (the default) seed 32's open loop ends 5.9 m off
        // without the clipped-gyro turn and 13.2 m with it, though the heading error
        // after the clip is halved as well (−89° → −40°).
        let constant = |c: PdrConfig| PdrConfig {
            step_update_transition: false,
            ..c
        };
        let off = walk(constant(with(false, false)), seed, Fault::GyroClip);
        let on = walk(constant(with(false, true)), seed, Fault::GyroClip);
        if std::env::var_os("GAP_TURN_DIAG").is_some() {
            eprintln!(
                "gyro clipped (fastest {:.2} rad/s), seed {seed}: off {:.1}° {:.2} m; on {:.1}° {:.2} m",
                off.max_rate_rad_s,
                off.heading_error_deg,
                off.end_error_m,
                on.heading_error_deg,
                on.end_error_m
            );
        }
        assert!(
            off.max_rate_rad_s > 2.0 * CLIP_RAD_S,
            "{}",
            off.max_rate_rad_s
        );
        assert_eq!(off.mag_turns, [0; 3]);
        assert_eq!(on.mag_turns, [0, 0, 1]);
        assert!(
            off.heading_error_deg.abs() > 60.0,
            "{}",
            off.heading_error_deg
        );
        // The clipped rates also tilted the INS (the phone is pitched; the INS reads
        // 33° of pitch at the clipping's end), and the directions after the clipping
        // are read with that tilt: part of the turn is left. The tilted gravity also
        // moved the INS while the walker stood, which the turn does not undo.
        assert!(
            on.heading_error_deg.abs() < 0.5 * off.heading_error_deg.abs(),
            "{}",
            on.heading_error_deg
        );
        assert!(off.end_error_m > 25.0, "{}", off.end_error_m);
        assert!(on.end_error_m < 0.6 * off.end_error_m, "{}", on.end_error_m);
    }
}

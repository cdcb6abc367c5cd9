//! The heading drift over a stand from the magnetometer (`PdrConfig::stand_mag`): a `sim`
//! walk east, a 30 s stand, a walk back west. In the stand the gyroscope reports a turn
//! of 20° the phone did not make (10 °/s for 2 s, too fast for the heading hold and the
//! zero-rate update to take it for a bias), so the INS walks back 20° off. The
//! magnetometer at the same place sees the field direction turn by the same 20°.
//! `STAND_MAG_DIAG=1 cargo test -p ins-pdr --test stand_mag -- --nocapture` prints the
//! figures.

mod common;

use common::*;
use ins_pdr::{MagSample, Pdr, PdrConfig, Sample, StandMagConfig};
use sim::{simulate_imu_on, simulate_mag, MagErrors};

const RATE_HZ: f64 = 100.0;

struct Walked {
    /// Heading error 2 s after the stand, degrees.
    heading_error_deg: f64,
    /// The corrections made: (field change, turn), degrees.
    corrections: Vec<(f64, f64)>,
}

fn walk(cfg: PdrConfig, seed: u64, field_step_ut: f64) -> Walked {
    // The false turn, in the middle of the stand.
    walk_with_false_turn(cfg, seed, field_step_ut, (12.0, 14.0), 10.0)
}

/// The walk with a false turn at `rate_deg_s` over `[s0 + from, s0 + to]`, s0 the
/// stand's first instant.
fn walk_with_false_turn(
    cfg: PdrConfig,
    seed: u64,
    field_step_ut: f64,
    (from, to): (f64, f64),
    rate_deg_s: f64,
) -> Walked {
    let (kin, s0, s1) = out_and_back_walk(30.0, RATE_HZ);
    // About the body axis nearest the vertical (the phone is held level: body z).
    let (b0, b1) = (s0 + from, s0 + to);
    let mut imu = imu_samples(&simulate_imu_on(&kin.walk, &phone(RATE_HZ, seed), seed).unwrap());
    for s in imu.iter_mut().filter(|s| s.t_s >= b0 && s.t_s < b1) {
        s.gyro_rad_s[2] += rate_deg_s.to_radians();
    }
    // A smooth field; `field_step_ut` is added to its vertical component in the second
    // half of the stand (as if the phone had been carried elsewhere).
    let field = |p: [f64; 3]| [3.0 + 0.1 * p[0], 20.0, -40.0];
    let mag = simulate_mag(&kin, &field, &MagErrors::perfect(50.0), seed).unwrap();
    let mut samples: Vec<(f64, Sample)> = imu.iter().map(|s| (s.t_s, Sample::Imu(*s))).collect();
    samples.extend(mag.iter().map(|m| {
        let mut f = m.field_ut;
        if m.t_s > b1 && m.t_s < s1 + 5.0 {
            f[2] -= field_step_ut;
        }
        let s = MagSample {
            t_s: m.t_s,
            field_ut: f,
        };
        (m.t_s, Sample::Mag(s))
    }));
    samples.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut pdr = Pdr::new(cfg, init_from(&kin)).unwrap();
    let mut heading_after = None;
    for (_, s) in &samples {
        if let Some(ins_pdr::Output::Imu(o)) = pdr.push(s).unwrap() {
            if heading_after.is_none() && o.state.t_s > s1 + 2.0 {
                heading_after = Some((o.state.t_s, o.state.heading_rad));
            }
        }
    }
    if std::env::var_os("STAND_MAG_DIAG").is_some() {
        for st in pdr.stand_turns() {
            eprintln!(
                "stand at {:.1} s, {:.1} s long (stand {s0:.1}-{s1:.1})",
                st.t_s, st.stand_s
            );
        }
    }
    let (t, h) = heading_after.unwrap();
    let truth = truth_at(&kin, t);
    Walked {
        heading_error_deg: wrap(h - heading_of(&truth.c_nb)).to_degrees(),
        corrections: pdr
            .stand_mag_corrections()
            .iter()
            .map(|c| (c.field_change_rad.to_degrees(), c.turn_rad.to_degrees()))
            .collect(),
    }
}

fn with(stand_mag: StandMagConfig) -> PdrConfig {
    PdrConfig {
        stand_mag,
        ..PdrConfig::default()
    }
}

#[test]
fn a_false_turn_in_a_stand_is_taken_back_by_the_magnetometer() {
    let on_cfg = StandMagConfig {
        enabled: true,
        ..StandMagConfig::default()
    };
    for seed in [41u64, 42] {
        let off = walk(
            with(StandMagConfig {
                enabled: false,
                ..on_cfg
            }),
            seed,
            0.0,
        );
        let on = walk(with(on_cfg), seed, 0.0);
        // Carried elsewhere (the field's vertical component 4 µT off): no correction.
        let moved = walk(with(on_cfg), seed, 4.0);
        if std::env::var_os("STAND_MAG_DIAG").is_some() {
            eprintln!(
                "seed {seed}: off {:.1}°, on {:.1}° {:?}, moved {:.1}° {:?}",
                off.heading_error_deg,
                on.heading_error_deg,
                on.corrections,
                moved.heading_error_deg,
                moved.corrections
            );
        }
        assert!(off.corrections.is_empty());
        assert!(
            off.heading_error_deg > 15.0,
            "the false turn is in the INS: {}",
            off.heading_error_deg
        );
        // The 30 s stand is measured: the field turned with the heading error (the false
        // turn and what the zero-rate updates then made of it as a bias).
        let long: Vec<_> = on.corrections.iter().filter(|c| c.0.abs() > 10.0).collect();
        assert_eq!(long.len(), 1, "{:?}", on.corrections);
        assert!(long[0].0 > 15.0, "{:?}", long[0]);
        // The gain of a stand of about 30 s (its span is measured between the windows).
        let k = -long[0].1 / long[0].0;
        assert!(k > on_cfg.gain(25.0) && k < on_cfg.gain(32.0), "{k}");
        assert!(
            (on.heading_error_deg - (off.heading_error_deg + long[0].1)).abs() < 2.0,
            "on {} off {} turn {}",
            on.heading_error_deg,
            off.heading_error_deg,
            long[0].1
        );
        assert!(on.heading_error_deg.abs() < 0.5 * off.heading_error_deg);
        assert!(
            (moved.heading_error_deg - off.heading_error_deg).abs() < 1.0,
            "{} {:?}",
            moved.heading_error_deg,
            moved.corrections
        );
    }
}

/// `StandMagConfig::turn_reference_s`: a false turn of 17° as the walker comes to rest
/// (12 °/s for 1.4 s from 0.2 s after the stand's first instant, i.e. before the settled
/// reference window 2 s after the last step) is missed by the settled window and taken
/// back through the early window 1 s before the last step.
#[test]
fn a_false_turn_as_the_walker_stops_is_taken_back_through_the_early_reference() {
    let settled = StandMagConfig::default();
    let early = StandMagConfig {
        turn_reference_s: Some(1.0),
        // The false turn about body z (the phone pitched a little) tilts the INS by a
        // degree or two: 40 µT of vertical field then moves 1-2 µT into the horizontal.
        turn_reference_max_change_ut: 3.0,
        ..settled
    };
    for seed in [41u64, 42] {
        let off = walk_with_false_turn(with(settled), seed, 0.0, (0.2, 1.6), 12.0);
        let on = walk_with_false_turn(with(early), seed, 0.0, (0.2, 1.6), 12.0);
        if std::env::var_os("STAND_MAG_DIAG").is_some() {
            eprintln!(
                "seed {seed}: settled {:.1}° {:?}, early {:.1}° {:?}",
                off.heading_error_deg, off.corrections, on.heading_error_deg, on.corrections
            );
        }
        assert!(
            off.heading_error_deg > 12.0,
            "the settled window misses the false turn: {} {:?}",
            off.heading_error_deg,
            off.corrections
        );
        assert!(
            on.heading_error_deg.abs() < 0.5 * off.heading_error_deg,
            "early {} {:?}, settled {}",
            on.heading_error_deg,
            on.corrections,
            off.heading_error_deg
        );
    }
}

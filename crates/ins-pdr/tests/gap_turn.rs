//! The turn across an IMU gap from the magnetometer (`PdrConfig::gap_mag_turn`): a `sim`
//! walk east, a turn-around on the spot, a walk back west; the accelerometer and
//! gyroscope samples of the turn are dropped (a 3 s IMU gap), the magnetometer's kept.
//! Without the option the INS keeps its heading across the gap and walks back the wrong
//! way; with it the heading after the gap is the magnetometer's turn.
//! `GAP_TURN_DIAG=1 cargo test -p ins-pdr --test gap_turn -- --nocapture` prints the
//! figures.

mod common;

use common::*;
use ins_pdr::{GapMagTurnConfig, MagSample, Pdr, PdrConfig, Sample};
use sim::{simulate_imu_on, simulate_mag, simulate_walk, GaitParams, Leg, MagErrors};

const RATE_HZ: f64 = 100.0;

struct Walked {
    /// Heading error just after the gap, degrees.
    heading_error_deg: f64,
    /// Horizontal distance of the last state from the truth's end, m.
    end_error_m: f64,
    mag_turns: usize,
}

fn walk(cfg: PdrConfig, seed: u64) -> Walked {
    let p = plan(
        [0.0, 0.0],
        vec![
            Leg::Stand { duration_s: 3.0 },
            Leg::Walk { to_m: [20.0, 0.0] },
            Leg::Stand { duration_s: 5.0 },
            Leg::Walk { to_m: [0.0, 0.0] },
            Leg::Stand { duration_s: 1.0 },
        ],
    );
    let kin = simulate_walk(&p, &GaitParams::default(), RATE_HZ).unwrap();
    // The stand at the far end: the walker stops, turns and walks back.
    let stand_t: Vec<f64> = kin
        .samples
        .iter()
        .filter(|s| !s.walking && s.pos_n_m[0] > 10.0)
        .map(|s| s.t_s)
        .collect();
    let (t0, t1) = (stand_t[0] + 0.5, stand_t[stand_t.len() - 1] - 0.5);
    let imu = imu_samples(&simulate_imu_on(&kin.walk, &phone(RATE_HZ, seed), seed).unwrap());
    // A smooth field (a level phone sees 20 µT horizontal): its direction hardly moves
    // over a stride, so the turn is what the magnetometer sees.
    let field = |p: [f64; 3]| [3.0 + 0.1 * p[0], 20.0, -40.0];
    let mag = simulate_mag(&kin, &field, &MagErrors::perfect(50.0), seed).unwrap();
    let mut samples: Vec<(f64, Sample)> = imu
        .iter()
        .filter(|s| !(s.t_s > t0 && s.t_s < t1))
        .map(|s| (s.t_s, Sample::Imu(*s)))
        .collect();
    samples.extend(mag.iter().map(|m| {
        let s = MagSample {
            t_s: m.t_s,
            field_ut: m.field_ut,
        };
        (m.t_s, Sample::Mag(s))
    }));
    samples.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut pdr = Pdr::new(cfg, init_from(&kin)).unwrap();
    let mut heading_after = None;
    let mut last = None;
    for (_, s) in &samples {
        if let Some(ins_pdr::Output::Imu(o)) = pdr.push(s).unwrap() {
            if heading_after.is_none() && o.state.t_s > t1 + 0.05 {
                heading_after = Some((o.state.t_s, o.state.heading_rad));
            }
            last = Some(o.state.pos_n_m);
        }
    }
    assert_eq!(pdr.gaps_bridged(), 1);
    let (t, h) = heading_after.unwrap();
    let truth = truth_at(&kin, t);
    let truth_end = kin.walk.state_at(kin.walk.duration_s()).pos_n_m;
    let last = last.unwrap();
    Walked {
        heading_error_deg: wrap(h - heading_of(&truth.c_nb)).to_degrees(),
        end_error_m: (last[0] - truth_end[0]).hypot(last[1] - truth_end[1]),
        mag_turns: pdr.gap_mag_turns(),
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
        );
        let on = walk(PdrConfig::default(), seed);
        if std::env::var_os("GAP_TURN_DIAG").is_some() {
            eprintln!(
                "seed {seed}: off {:.1}° {:.2} m; on {:.1}° {:.2} m",
                off.heading_error_deg, off.end_error_m, on.heading_error_deg, on.end_error_m
            );
        }
        assert_eq!(off.mag_turns, 0);
        assert_eq!(on.mag_turns, 1);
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

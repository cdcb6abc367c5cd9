//! The runners end to end on a simulated walk over a synthetic field with an exact map:
//! every baseline yields a track at every IMU epoch, the PF and the grid search beat the
//! uncorrected INS/PDR, the PF is reproducible (seeded), and the gait PDR walks about
//! the right distance.

mod common;

use baselines::{run_baselines, BaselineErrors, BaselinesConfig, GridConfig, PfConfig};
use fusion::metrics::{track_errors, ErrorStats, TrackPoint};
use ins_pdr::{pair_imu, MagSample, PdrConfig, PdrInit, Vec3Sample};
use mm_gn::SequenceConfig;
use sim::{
    simulate_imu, simulate_mag, simulate_walk, GaitParams, ImuErrors, Leg, MagErrors, WalkPlan,
};

#[test]
fn baselines_track_a_simulated_walk() {
    let size_m = 30.0;
    let field = common::Field::random(3, size_m);
    let map = field.map(size_m, 0.1);
    let mut legs = vec![Leg::Stand { duration_s: 3.0 }];
    for p in [
        [22.0, 6.0],
        [22.0, 20.0],
        [8.0, 20.0],
        [8.0, 9.0],
        [18.0, 9.0],
    ] {
        legs.push(Leg::Walk { to_m: p });
    }
    let plan = WalkPlan {
        start_m: [6.0, 6.0],
        start_heading_rad: None,
        legs,
    };
    let kin = simulate_walk(&plan, &GaitParams::default(), 100.0).unwrap();
    let s = simulate_imu(&kin, &ImuErrors::midrange(100.0, 4), 4).unwrap();
    let conv = |v: &Vec<sim::Reading3>| -> Vec<Vec3Sample> {
        v.iter()
            .map(|r| Vec3Sample {
                t_s: r.t_s,
                xyz: r.xyz,
            })
            .collect()
    };
    let imu = pair_imu(&conv(&s.gyro), &conv(&s.accel), 0.1).unwrap();
    // ENU field whose [m_h, m_v] feature is the synthetic field (horizontal part north).
    let field_n = |p: [f64; 3]| {
        let m = field.eval(p[0], p[1]);
        [0.0, m[0], m[1]]
    };
    let mag: Vec<MagSample> = simulate_mag(&kin, &field_n, &MagErrors::perfect(50.0), 5)
        .unwrap()
        .iter()
        .map(|r| MagSample {
            t_s: r.t_s,
            field_ut: r.field_ut,
        })
        .collect();
    // Truth once a second; positioning starts at the first truth instant after standing.
    let truth: Vec<TrackPoint> = kin
        .samples
        .iter()
        .step_by(100)
        .filter(|k| k.t_s >= 2.0)
        .map(|k| TrackPoint {
            t_s: k.t_s,
            x_m: k.pos_n_m[0],
            y_m: k.pos_n_m[1],
        })
        .collect();
    // The initial heading is 3° off (the walk starts due east), so the INS drifts away.
    let init = PdrInit {
        pos_n_m: [truth[0].x_m, truth[0].y_m, 0.0],
        heading_rad: 3f64.to_radians(),
        roll_pitch_rad: None,
    };
    let cfg = BaselinesConfig {
        pf: PfConfig {
            particles: 200,
            ..PfConfig::default()
        },
        grid: GridConfig {
            radius_m: 1.0,
            ..GridConfig::default()
        },
        ..BaselinesConfig::default()
    };
    let pdr = PdrConfig::default();
    let seq = SequenceConfig::default();
    let t0 = truth[0].t_s;
    let run = run_baselines(&map, &cfg, &pdr, &seq, init, t0, &imu, &mag).unwrap();
    let n = run.pdr.points.len();
    assert!(n > 1000);
    for t in [&run.pf, &run.grid, &run.pdr_gait] {
        assert_eq!(t.points.len(), n);
        assert!(t.processing_s > 0.0 && t.duration_s > 30.0);
    }
    let e = BaselineErrors::of(&run, &truth);
    let stats = |v: &[f64]| ErrorStats::from_errors(v);
    let ins = stats(&track_errors(&run.pdr.points, &truth));
    let (pf, grid, gait) = (stats(&e.pf_m), stats(&e.grid_m), stats(&e.pdr_gait_m));
    eprintln!(
        "RMS: INS {:.2} PF {:.2} grid {:.2} gait {:.2} m; grid {}/{} accepted; PF {} updates",
        ins.rms_m,
        pf.rms_m,
        grid.rms_m,
        gait.rms_m,
        e.grid_matches.matches,
        e.grid_matches.attempted,
        run.pf.updates
    );
    assert!(
        pf.rms_m < 1.0 && pf.rms_m < ins.rms_m,
        "PF {pf:?} INS {ins:?}"
    );
    assert!(e.grid_matches.matches > 0);
    assert!(grid.rms_m < 1.0, "grid {grid:?}");
    assert!(gait.rms_m < 5.0, "gait {gait:?}");
    // Seeded: the same run gives the same track.
    let again = baselines::run_pf(&map, &cfg.pf, &pdr, init, t0, &imu, &mag).unwrap();
    assert_eq!(again.points, run.pf.points);
}

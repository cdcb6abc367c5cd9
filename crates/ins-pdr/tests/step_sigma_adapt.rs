//! The adaptive step sigmas (`PdrConfig::step_sigma_adapt_strides`) on a simulated walk:
//! off changes nothing, and on, the adapted sigma moves towards the walk's own step
//! velocity noise whether the configured sigma is too small or too large.

mod common;

use common::*;
use ins_pdr::{Pdr, PdrConfig};
use sim::{simulate_imu, simulate_walk, GaitParams};

/// The walk: four laps of the 20 m × 12 m loop.
fn walk() -> (sim::Kinematics, Vec<ins_pdr::ImuSample>) {
    let mut legs = vec![sim::Leg::Stand { duration_s: 3.0 }];
    for _ in 0..4 {
        for to in [[20.0, 0.0], [20.0, 12.0], [0.0, 12.0], [0.0, 0.0]] {
            legs.push(sim::Leg::Walk { to_m: to });
        }
    }
    legs.push(sim::Leg::Stand { duration_s: 2.0 });
    let p = plan([0.0, 0.0], legs);
    let kin = simulate_walk(&p, &GaitParams::default(), 100.0).unwrap();
    let imu = imu_samples(&simulate_imu(&kin, &phone(100.0, 7), 7).unwrap());
    (kin, imu)
}

/// The adapted forward and lateral sigmas (m/s) at the walk's end and the outputs.
fn adapted(
    kin: &sim::Kinematics,
    imu: &[ins_pdr::ImuSample],
    cfg: PdrConfig,
) -> ([f64; 2], [u64; 2], Vec<ins_pdr::ImuOutput>) {
    let sig = [cfg.step_sigmas.forward_m_s, cfg.step_sigmas.lateral_m_s];
    let mut pdr = Pdr::new(cfg, init_from(kin)).unwrap();
    let out = run(&mut pdr, imu);
    let (f, n) = pdr.step_sigma_factors();
    ([f[0] * sig[0], f[1] * sig[1]], n, out)
}

#[test]
fn the_adapted_step_sigmas_move_towards_the_walks_own_noise() {
    let (kin, imu) = walk();
    // Off: the outputs are those of the defaults, the factors 1.
    let (s0, n0, out0) = adapted(&kin, &imu, PdrConfig::default());
    let off = PdrConfig {
        step_sigma_adapt_limits: [0.1, 10.0],
        step_sigma_adapt_lateral_limits: [0.1, 10.0],
        ..PdrConfig::default()
    };
    let (s1, n1, out1) = adapted(&kin, &imu, off);
    assert_eq!(s0, s1);
    assert_eq!(n0, [0, 0]);
    assert_eq!(n1, [0, 0]);
    assert_eq!(format!("{out0:?}"), format!("{out1:?}"));
    // On. The simulated walker's step velocity is almost exact (innovations of
    // 0.03 / 0.015 m/s rms forward / lateral, less than the filter's own share `H P Hᵀ`
    // of 0.05 / 0.04 m/s): from the defaults, from sigmas 3× too large and from sigmas
    // a third of them, the adapted sigmas shrink to the lower limit.
    let with = |scale: f64| {
        let mut c = PdrConfig {
            step_sigma_adapt_strides: 30.0,
            ..PdrConfig::default()
        };
        c.step_sigmas.forward_m_s *= scale;
        c.step_sigmas.lateral_m_s *= scale;
        c
    };
    let d = PdrConfig::default().step_sigmas;
    let lo = PdrConfig::default().step_sigma_adapt_limits[0];
    for scale in [1.0, 3.0, 1.0 / 3.0] {
        let (s, n, out) = adapted(&kin, &imu, with(scale));
        assert_ne!(format!("{out0:?}"), format!("{out:?}"));
        assert!(n[0] > 60 && n[1] > 60, "{n:?}");
        for (k, sig) in [d.forward_m_s, d.lateral_m_s].into_iter().enumerate() {
            let want = lo * sig * scale;
            assert!((s[k] - want).abs() < 1e-12, "scale {scale} axis {k}: {s:?}");
        }
    }
}

/// `Pdr::step_sigma_ratio_sums` (the whole walk's samples, for
/// `step_sigma_from_survey` in the pipeline): with limits of `[1, 1]` the updates are
/// those of the defaults while the samples are summed, and a pose reset restarts the
/// adaptive mean's count but not the walk's sums.
#[test]
fn the_walks_step_sigma_samples_are_summed_without_changing_an_update() {
    let (kin, imu) = walk();
    let mut pdr = Pdr::new(PdrConfig::default(), init_from(&kin)).unwrap();
    let out0 = run(&mut pdr, &imu);
    assert_eq!(pdr.step_sigma_ratio_sums(), ([0.0; 2], [0; 2]));
    let collect = PdrConfig {
        step_sigma_adapt_strides: 1.0,
        step_sigma_adapt_limits: [1.0, 1.0],
        step_sigma_adapt_lateral_limits: [1.0, 1.0],
        ..PdrConfig::default()
    };
    let mut pdr = Pdr::new(collect.clone(), init_from(&kin)).unwrap();
    let out1 = run(&mut pdr, &imu);
    assert_eq!(format!("{out0:?}"), format!("{out1:?}"));
    let (sum, n) = pdr.step_sigma_ratio_sums();
    assert!(n[0] > 60 && n[1] > 60, "{n:?}");
    // The simulated walker's innovations are below the configured noise.
    assert!(sum[0] / (n[0] as f64) < 0.5, "{sum:?} {n:?}");
    // Split by a pose reset (to the pose the PDR has): the sums go on, the adaptive
    // mean's count restarts.
    let half = imu.len() / 2;
    let mut pdr = Pdr::new(collect, init_from(&kin)).unwrap();
    run(&mut pdr, &imu[..half]);
    let (_, before) = pdr.step_sigma_ratio_sums();
    let (pos, heading) = pdr.pose().unwrap();
    pdr.reset_pose(pos, heading).unwrap();
    assert_eq!(pdr.step_sigma_factors().1, [0, 0]);
    run(&mut pdr, &imu[half..]);
    let (_, after) = pdr.step_sigma_ratio_sums();
    assert!(
        after[0] > before[0] && before[0] > 20,
        "{before:?} {after:?}"
    );
    assert!(pdr.step_sigma_factors().1[0] < after[0]);
}

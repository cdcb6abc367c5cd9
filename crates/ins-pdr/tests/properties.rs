//! Property tests (issue 3): the field feature's invariances, the EKF covariance staying
//! symmetric positive semi-definite, the hard-iron fit recovering a random bias. Cases:
//! 128 by default, `PROPTEST_CASES` overrides.

use ins_pdr::attitude::c_nb_from_euler;
use ins_pdr::updates::{self, StepFrame, StepVelocityAccumulator, StepVelocitySigmas};
use ins_pdr::{
    field_feature, fit_hard_iron, ErrorEkf, HardIronConfig, ImuNoise, ImuSample, InitialSigmas, Ins,
};
use nalgebra::{SymmetricEigen, UnitQuaternion, Vector3};
use proptest::prelude::*;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal, UnitSphere};

fn config() -> ProptestConfig {
    let cases = std::env::var("PROPTEST_CASES")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(128);
    ProptestConfig::with_cases(cases)
}

proptest! {
    #![proptest_config(config())]

    /// `[m_h, m_v]` does not change under any rotation about the vertical, and equals
    /// `[|horizontal|, vertical]` of the n-frame field for any roll and pitch (a level
    /// phone included).
    #[test]
    fn feature_is_heading_free(
        mx in -60.0..60.0f64, my in -60.0..60.0f64, mz in -60.0..60.0f64,
        roll in -1.2..1.2f64, pitch in -1.2..1.2f64,
        h1 in -4.0..4.0f64, h2 in -4.0..4.0f64, level in any::<bool>(),
    ) {
        let (roll, pitch) = if level { (0.0, 0.0) } else { (roll, pitch) };
        let m_n = Vector3::new(mx, my, mz);
        let f = |h: f64| {
            let m_b = c_nb_from_euler(roll, pitch, h).transpose() * m_n;
            field_feature(roll, pitch, &m_b.into())
        };
        let (a, b) = (f(h1), f(h2));
        let tol = 1e-9 * (1.0 + m_n.norm());
        prop_assert!((a[0] - b[0]).abs() < 1e-6 && (a[1] - b[1]).abs() < tol, "{a:?} {b:?}");
        let horiz = (mx * mx + my * my).sqrt();
        prop_assert!((a[0] - horiz).abs() < 1e-6, "{a:?} vs {horiz}");
        prop_assert!((a[1] - mz).abs() < tol, "{a:?} vs {mz}");
    }

    /// After any sequence of predicts and updates the covariance is symmetric and
    /// positive semi-definite.
    #[test]
    fn covariance_stays_symmetric_psd(seed in any::<u64>(), n_ops in 1usize..120) {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut ins = Ins::new(0.0, [0.0; 3], [0.5, 0.2, 0.0], 0.1, 0.2, 0.3).unwrap();
        let mut ekf = ErrorEkf::from_sigmas(&InitialSigmas::default(), ImuNoise::default()).unwrap();
        for _ in 0..n_ops {
            match rng.random_range(0..8) {
                0 | 1 => {
                    let c = c_nb_from_euler(rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0), rng.random_range(-3.0..3.0));
                    let f = Vector3::new(rng.random_range(-5.0..5.0), rng.random_range(-5.0..5.0), rng.random_range(5.0..15.0));
                    let steps = rng.random_range(1..200);
                    for _ in 0..steps {
                        ekf.predict(&c, &f, rng.random_range(0.002..0.05));
                    }
                }
                2 => { updates::zupt(&mut ins, &mut ekf, rng.random_range(1e-4..0.5)).unwrap(); }
                3 => { updates::heading_hold(&mut ins, &mut ekf, rng.random_range(-3.0..3.0), rng.random_range(1e-4..0.1)).unwrap(); }
                4 => {
                    let v = Vector3::new(rng.random_range(-2.0..2.0), rng.random_range(-2.0..2.0), rng.random_range(-0.3..0.3));
                    let frame = if rng.random::<bool>() { StepFrame::LevelHeading } else { StepFrame::Body { forward_b: [0.0, 1.0, 0.0] } };
                    // A step of a few epochs of a moving INS.
                    let mut moving = Ins::new(0.0, [0.0; 3], v.into(), 0.1, 0.2, rng.random_range(-3.0..3.0)).unwrap();
                    let mut acc = StepVelocityAccumulator::new(frame);
                    for k in 1..=5 {
                        moving.propagate(&ImuSample { t_s: k as f64 * 0.1, gyro_rad_s: [0.0, 0.0, 0.3], accel_m_s2: [0.2, 0.1, 9.8] }).unwrap();
                        acc.add(&moving, 0.1);
                    }
                    updates::step_velocity(&mut ins, &mut ekf, &acc, rng.random_range(0.0..2.0), &StepVelocitySigmas::default()).unwrap();
                }
                5 => {
                    let w = Vector3::new(rng.random_range(-0.01..0.01), rng.random_range(-0.01..0.01), rng.random_range(-0.01..0.01));
                    updates::zero_rate(&mut ins, &mut ekf, &w, rng.random_range(1e-5..1e-2)).unwrap();
                }
                6 => {
                    let s: f64 = rng.random_range(1e-3..5.0);
                    updates::position3(&mut ins, &mut ekf, [rng.random_range(-50.0..50.0), rng.random_range(-50.0..50.0), rng.random_range(-3.0..3.0)], [[s * s, 0.0, 0.0], [0.0, s * s, 0.0], [0.0, 0.0, 4.0 * s * s]]).unwrap();
                }
                _ => {
                    let s: f64 = rng.random_range(1e-3..5.0);
                    let c = rng.random_range(-0.9..0.9) * s * s;
                    updates::position2(&mut ins, &mut ekf, [rng.random_range(-50.0..50.0), rng.random_range(-50.0..50.0)], [[s * s, c], [c, s * s]]).unwrap();
                }
            }
            let p = ekf.covariance();
            let asym = (p - p.transpose()).abs().max();
            prop_assert!(asym <= 1e-12 * p.abs().max(), "asymmetry {asym}");
            let eig = SymmetricEigen::new(*p);
            let min = eig.eigenvalues.min();
            prop_assert!(min >= -1e-12 * eig.eigenvalues.max(), "min eigenvalue {min}");
        }
    }

    /// The sphere fit recovers a random hard-iron bias within 0.5 µT from 300 noisy
    /// (0.4 µT) samples at random orientations.
    #[test]
    fn hard_iron_fit_recovers_bias(seed in any::<u64>()) {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let bias = Vector3::new(rng.random_range(-60.0..60.0), rng.random_range(-60.0..60.0), rng.random_range(-60.0..60.0));
        let dir: [f64; 3] = UnitSphere.sample(&mut rng);
        let field_n = Vector3::from(dir) * rng.random_range(25.0..65.0);
        let noise = Normal::new(0.0, 0.4).unwrap();
        let samples: Vec<[f64; 3]> = (0..300)
            .map(|_| {
                let axis: [f64; 3] = UnitSphere.sample(&mut rng);
                let q = UnitQuaternion::from_scaled_axis(Vector3::from(axis) * rng.random_range(0.0..std::f64::consts::PI));
                let m = q.inverse() * field_n + bias + Vector3::from_fn(|_, _| noise.sample(&mut rng));
                m.into()
            })
            .collect();
        let fit = fit_hard_iron(&samples, &HardIronConfig::default()).unwrap();
        let err = (Vector3::from(fit.bias_ut) - bias).norm();
        prop_assert!(err < 0.5, "bias error {err} µT, fit {fit:?}");
        prop_assert!((fit.radius_ut - field_n.norm()).abs() < 0.5);
        prop_assert!(fit.rms_residual_ut < 0.8 && fit.coverage > 0.9);
    }
}

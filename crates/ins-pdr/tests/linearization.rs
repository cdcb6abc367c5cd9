//! The transition matrix Φ of the error model matches the mechanization: a small error
//! injected into the state evolves over one short epoch as Φ predicts (checks every sign
//! of F against eq. 1 as implemented).

use ins_pdr::ekf::transition_matrix;
use ins_pdr::{ImuSample, Ins, StateVec, N_STATES};
use nalgebra::{Matrix3, Vector3};

fn error_between(est: &Ins, truth: &Ins) -> StateVec {
    let mut dx = StateVec::zeros();
    dx.fixed_rows_mut::<3>(ins_pdr::POS.start)
        .copy_from(&(est.pos_n_m() - truth.pos_n_m()));
    dx.fixed_rows_mut::<3>(ins_pdr::VEL.start)
        .copy_from(&(est.vel_n_m_s() - truth.vel_n_m_s()));
    // ĉ = (I - ψ×) c  ⇒  ψ× = I - ĉ cᵀ.
    let m: Matrix3<f64> = Matrix3::identity() - est.c_nb() * truth.c_nb().transpose();
    let psi = Vector3::new(
        m[(2, 1)] - m[(1, 2)],
        m[(0, 2)] - m[(2, 0)],
        m[(1, 0)] - m[(0, 1)],
    ) * 0.5;
    dx.fixed_rows_mut::<3>(ins_pdr::ATT.start).copy_from(&psi);
    dx.fixed_rows_mut::<3>(ins_pdr::BG.start)
        .copy_from(&(est.bias_gyro_rad_s() - truth.bias_gyro_rad_s()));
    dx.fixed_rows_mut::<3>(ins_pdr::BA.start)
        .copy_from(&(est.bias_accel_m_s2() - truth.bias_accel_m_s2()));
    dx
}

#[test]
fn phi_matches_finite_differences_of_the_mechanization() {
    let truth0 = Ins::new(0.0, [1.0, 2.0, 0.5], [0.8, -0.3, 0.1], 0.2, -0.3, 1.1)
        .unwrap()
        .with_biases([0.002, -0.001, 0.003], [0.1, -0.2, 0.05]);
    let s = ImuSample {
        t_s: 1e-3,
        gyro_rad_s: [0.3, -0.5, 0.8],
        accel_m_s2: [1.5, -2.0, 9.0],
    };
    let dt = s.t_s;
    let mut truth = truth0;
    truth.propagate(&s).unwrap();
    let phi = transition_matrix(&truth0.c_nb(), &truth.f_n_m_s2(), dt);
    let eps = 1e-6;
    for j in 0..N_STATES {
        let mut dx0 = StateVec::zeros();
        dx0[j] = eps;
        let mut est = truth0;
        est.correct(&(-dx0)); // est = truth + dx0
        let d_before = error_between(&est, &truth0);
        assert!((d_before - dx0).norm() < 1e-12, "state {j}: injection");
        est.propagate(&s).unwrap();
        let d_after = error_between(&est, &truth);
        // Compare the rate of change (d_after - d_before)/dt with (Φ - I)/dt.
        let num = (d_after - d_before) / (eps * dt);
        let ana = (phi.column(j) - dx0 / eps) / dt;
        let scale = 1.0 + ana.norm();
        assert!(
            (num - ana).norm() < 2e-2 * scale,
            "state {j}: numeric {num:?} vs Φ {ana:?}"
        );
    }
}

//! The 15-state error-state extended Kalman filter (eqs. 2-3).
//!
//! State (eq. 2), errors defined as estimate minus truth:
//! `δx = [δr_n (POS), δv_n (VEL), ψ (ATT), δb_g (BG), δb_a (BA)]`, with the attitude error
//! `ψ` in the n-frame such that `ĉ_nb = (I - ψ×) c_nb`.
//!
//! Continuous error model (Earth rotation neglected, as the mechanization):
//! ```text
//! δṙ = δv
//! δv̇ = (f_n×) ψ − c_nb δb_a
//! ψ̇  = c_nb δb_g
//! δḃ_g = w_bg,  δḃ_a = w_ba        (random walks)
//! ```
//! Velocity and attitude are driven by the accelerometer and gyro white noise (velocity
//! and angle random walk). The biases are modelled as **random walks** (not Gauss-Markov):
//! a phone's residual biases are nearly constant over a walk, and a random walk lets the
//! filter follow slow changes without a correlation time to tune.
//!
//! Discretisation: `Φ = I + F Δt` (first order), `Q = diag(0, N_a² Δt I, N_g² Δt I,
//! q_bg² Δt I, q_ba² Δt I)`. [`ErrorEkf::predict`] computes `Φ P Φᵀ + Q` block-sparsely
//! (about 1 500 flops instead of 7 000); [`transition_matrix`] gives the dense `Φ` for
//! checking. Updates use the Joseph form `(I − K H) P (I − K H)ᵀ + K R Kᵀ` and return the
//! error estimate, which the caller injects into the [`crate::Ins`] and thereby resets
//! (the filter itself keeps no error mean: it is zero between updates).

use std::ops::Range;

use nalgebra::{Cholesky, Matrix3, SMatrix, SVector, Vector3};
use serde::{Deserialize, Serialize};

use crate::attitude::skew;
use crate::error::{InsPdrError, Result};

/// Number of error states.
pub const N_STATES: usize = 15;
/// Position error block, n-frame, m.
pub const POS: Range<usize> = 0..3;
/// Velocity error block, n-frame, m/s.
pub const VEL: Range<usize> = 3..6;
/// Attitude error block `ψ`, n-frame, rad.
pub const ATT: Range<usize> = 6..9;
/// Gyro bias error block, body frame, rad/s.
pub const BG: Range<usize> = 9..12;
/// Accelerometer bias error block, body frame, m/s².
pub const BA: Range<usize> = 12..15;

/// Error state vector.
pub type StateVec = SVector<f64, N_STATES>;
/// Error state covariance.
pub type StateCov = SMatrix<f64, N_STATES, N_STATES>;

/// IMU noise model of the filter. Defaults are a mid-range phone IMU with the white
/// noise inflated about 3x over the datasheet to cover what the model leaves out (scale
/// factor, axis misalignment, vibration, sampling jitter).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct ImuNoise {
    /// Gyro angle random walk, rad/s/√Hz. Default 0.03 °/s/√Hz (datasheet ~0.01).
    pub gyro_noise_rad_s_sqrt_hz: f64,
    /// Accelerometer velocity random walk, m/s²/√Hz. Default 600 µg/√Hz (datasheet ~200).
    pub accel_noise_m_s2_sqrt_hz: f64,
    /// Gyro bias random walk, rad/s/√s. Default 2e-5 (≈ 0.07 °/s per hour^½).
    pub gyro_bias_rw_rad_s_sqrt_s: f64,
    /// Accelerometer bias random walk, m/s²/√s. Default 2e-4 m/s²/√s.
    pub accel_bias_rw_m_s2_sqrt_s: f64,
}

impl Default for ImuNoise {
    fn default() -> Self {
        Self {
            gyro_noise_rad_s_sqrt_hz: 0.03f64.to_radians(),
            accel_noise_m_s2_sqrt_hz: 600e-6 * 9.80665,
            gyro_bias_rw_rad_s_sqrt_s: 2e-5,
            accel_bias_rw_m_s2_sqrt_s: 2e-4,
        }
    }
}

/// Initial standard deviations of the error state.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct InitialSigmas {
    /// Horizontal and vertical position, m. Default 0.1.
    pub pos_m: f64,
    /// Velocity, m/s. Default 0.05 (the walk starts at rest).
    pub vel_m_s: f64,
    /// Roll and pitch, rad. Default 1°.
    pub roll_pitch_rad: f64,
    /// Heading, rad. Default 2°.
    pub heading_rad: f64,
    /// Gyro bias, rad/s. Default 0.3 °/s (residual bias of a phone, 0.05-0.2 °/s).
    pub gyro_bias_rad_s: f64,
    /// Accelerometer bias, m/s². Default 30 mg (a phone's ~20 mg).
    pub accel_bias_m_s2: f64,
}

impl Default for InitialSigmas {
    fn default() -> Self {
        Self {
            pos_m: 0.1,
            vel_m_s: 0.05,
            roll_pitch_rad: 1.0f64.to_radians(),
            heading_rad: 2.0f64.to_radians(),
            gyro_bias_rad_s: 0.3f64.to_radians(),
            accel_bias_m_s2: 0.03 * 9.80665,
        }
    }
}

/// Result of one measurement update.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct UpdateOutcome {
    /// Estimated error state to inject (estimate minus truth).
    pub dx: StateVec,
    /// Squared Mahalanobis distance of the innovation, `zᵀ S⁻¹ z`.
    pub mahalanobis2: f64,
}

/// The error-state EKF: covariance, noise model and the generic update.
#[derive(Debug, Clone, PartialEq)]
pub struct ErrorEkf {
    p: StateCov,
    noise: ImuNoise,
}

/// Dense discrete transition matrix `Φ = I + F Δt` for attitude `c_nb` and
/// bias-compensated n-frame specific force `f_n` (see the module docs).
pub fn transition_matrix(c_nb: &Matrix3<f64>, f_n: &Vector3<f64>, dt_s: f64) -> StateCov {
    let mut phi = StateCov::identity();
    phi.fixed_view_mut::<3, 3>(POS.start, VEL.start)
        .copy_from(&(Matrix3::identity() * dt_s));
    phi.fixed_view_mut::<3, 3>(VEL.start, ATT.start)
        .copy_from(&(skew(f_n) * dt_s));
    phi.fixed_view_mut::<3, 3>(VEL.start, BA.start)
        .copy_from(&(-c_nb * dt_s));
    phi.fixed_view_mut::<3, 3>(ATT.start, BG.start)
        .copy_from(&(c_nb * dt_s));
    phi
}

impl ErrorEkf {
    /// A filter with covariance `p0` (symmetrised).
    pub fn new(p0: StateCov, noise: ImuNoise) -> Result<Self> {
        if !p0.iter().all(|v| v.is_finite()) {
            return Err(InsPdrError::InvalidInput(
                "initial covariance not finite".into(),
            ));
        }
        Ok(Self {
            p: 0.5 * (p0 + p0.transpose()),
            noise,
        })
    }

    /// A filter with a diagonal initial covariance from standard deviations. The heading
    /// sigma goes on the vertical attitude error, roll/pitch on the horizontal ones.
    pub fn from_sigmas(s: &InitialSigmas, noise: ImuNoise) -> Result<Self> {
        let mut p = StateCov::zeros();
        let set = |p: &mut StateCov, r: Range<usize>, sig: [f64; 3]| {
            for (i, s) in r.zip(sig) {
                p[(i, i)] = s * s;
            }
        };
        set(&mut p, POS, [s.pos_m; 3]);
        set(&mut p, VEL, [s.vel_m_s; 3]);
        set(
            &mut p,
            ATT,
            [s.roll_pitch_rad, s.roll_pitch_rad, s.heading_rad],
        );
        set(&mut p, BG, [s.gyro_bias_rad_s; 3]);
        set(&mut p, BA, [s.accel_bias_m_s2; 3]);
        Self::new(p, noise)
    }

    /// The covariance.
    pub fn covariance(&self) -> &StateCov {
        &self.p
    }

    /// Replaces the covariance (symmetrised).
    pub fn set_covariance(&mut self, p: StateCov) {
        self.p = 0.5 * (p + p.transpose());
    }

    /// The noise model.
    pub fn noise(&self) -> &ImuNoise {
        &self.noise
    }

    /// Time update `P ← Φ P Φᵀ + Q` over `dt_s` (eq. 3), block-sparse.
    pub fn predict(&mut self, c_nb: &Matrix3<f64>, f_n: &Vector3<f64>, dt_s: f64) {
        let p = &self.p;
        let a = skew(f_n) * dt_s; // Φ[VEL, ATT]
        let cg = c_nb * dt_s; // Φ[ATT, BG]
        let ca = -c_nb * dt_s; // Φ[VEL, BA]
                               // M = Φ P (row blocks).
        let mut m = *p;
        let dr = p.fixed_rows::<3>(VEL.start) * dt_s;
        let dv = a * p.fixed_rows::<3>(ATT.start) + ca * p.fixed_rows::<3>(BA.start);
        let dpsi = cg * p.fixed_rows::<3>(BG.start);
        {
            let mut rows = m.fixed_rows_mut::<3>(POS.start);
            rows += dr;
        }
        {
            let mut rows = m.fixed_rows_mut::<3>(VEL.start);
            rows += dv;
        }
        {
            let mut rows = m.fixed_rows_mut::<3>(ATT.start);
            rows += dpsi;
        }
        // P' = M Φᵀ (column blocks).
        let mut out = m;
        let dr = m.fixed_columns::<3>(VEL.start) * dt_s;
        let dv = m.fixed_columns::<3>(ATT.start) * a.transpose()
            + m.fixed_columns::<3>(BA.start) * ca.transpose();
        let dpsi = m.fixed_columns::<3>(BG.start) * cg.transpose();
        {
            let mut cols = out.fixed_columns_mut::<3>(POS.start);
            cols += dr;
        }
        {
            let mut cols = out.fixed_columns_mut::<3>(VEL.start);
            cols += dv;
        }
        {
            let mut cols = out.fixed_columns_mut::<3>(ATT.start);
            cols += dpsi;
        }
        // + Q.
        let n = &self.noise;
        let q = [
            (VEL, n.accel_noise_m_s2_sqrt_hz.powi(2) * dt_s),
            (ATT, n.gyro_noise_rad_s_sqrt_hz.powi(2) * dt_s),
            (BG, n.gyro_bias_rw_rad_s_sqrt_s.powi(2) * dt_s),
            (BA, n.accel_bias_rw_m_s2_sqrt_s.powi(2) * dt_s),
        ];
        for (r, qv) in q {
            for i in r {
                out[(i, i)] += qv;
            }
        }
        self.p = 0.5 * (out + out.transpose());
    }

    /// Innovation covariance `S = H P Hᵀ + R` and the squared Mahalanobis distance of
    /// `z` (the gate statistic, χ² with `M` degrees of freedom under the model).
    pub fn mahalanobis2<const M: usize>(
        &self,
        z: &SVector<f64, M>,
        h: &SMatrix<f64, M, N_STATES>,
        r: &SMatrix<f64, M, M>,
    ) -> Result<f64> {
        let s = h * self.p * h.transpose() + r;
        let chol = Cholesky::new(s).ok_or(InsPdrError::SingularInnovation("gate"))?;
        Ok(z.dot(&chol.solve(z)))
    }

    /// Measurement update with misclosure `z = h(x̂) − z̃ ≈ H δx + n`, `n ~ N(0, R)`
    /// (eq. 3). Joseph-form covariance update. Returns the error estimate to inject.
    pub fn update<const M: usize>(
        &mut self,
        name: &'static str,
        z: &SVector<f64, M>,
        h: &SMatrix<f64, M, N_STATES>,
        r: &SMatrix<f64, M, M>,
    ) -> Result<UpdateOutcome> {
        if !z
            .iter()
            .chain(h.iter())
            .chain(r.iter())
            .all(|v| v.is_finite())
        {
            return Err(InsPdrError::InvalidInput(format!(
                "{name} update: measurement not finite"
            )));
        }
        let pht = self.p * h.transpose();
        let s = h * pht + r;
        let chol = Cholesky::new(s).ok_or(InsPdrError::SingularInnovation(name))?;
        // K = P Hᵀ S⁻¹  ⇔  S Kᵀ = H P.
        let k = chol.solve(&pht.transpose()).transpose();
        let dx = k * z;
        let mahalanobis2 = z.dot(&chol.solve(z));
        let a = StateCov::identity() - k * h;
        let p = a * self.p * a.transpose() + k * r * k.transpose();
        self.p = 0.5 * (p + p.transpose());
        Ok(UpdateOutcome { dx, mahalanobis2 })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::attitude::c_nb_from_euler;

    #[test]
    fn sparse_predict_equals_dense() {
        let c = c_nb_from_euler(0.1, 0.2, 0.3);
        let f = Vector3::new(0.3, -0.2, 9.9);
        let mut ekf =
            ErrorEkf::from_sigmas(&InitialSigmas::default(), ImuNoise::default()).unwrap();
        // Make P dense first.
        for _ in 0..50 {
            ekf.predict(&c, &f, 0.01);
        }
        let p0 = *ekf.covariance();
        ekf.predict(&c, &f, 0.013);
        let phi = transition_matrix(&c, &f, 0.013);
        let mut dense = phi * p0 * phi.transpose();
        let n = ImuNoise::default();
        for i in VEL {
            dense[(i, i)] += n.accel_noise_m_s2_sqrt_hz.powi(2) * 0.013;
        }
        for i in ATT {
            dense[(i, i)] += n.gyro_noise_rad_s_sqrt_hz.powi(2) * 0.013;
        }
        for i in BG {
            dense[(i, i)] += n.gyro_bias_rw_rad_s_sqrt_s.powi(2) * 0.013;
        }
        for i in BA {
            dense[(i, i)] += n.accel_bias_rw_m_s2_sqrt_s.powi(2) * 0.013;
        }
        let err = (ekf.covariance() - dense).abs().max();
        assert!(err < 1e-15 * dense.abs().max().max(1.0) * 100.0, "{err}");
    }

    #[test]
    fn update_reduces_variance_and_rejects_singular() {
        let mut ekf =
            ErrorEkf::from_sigmas(&InitialSigmas::default(), ImuNoise::default()).unwrap();
        let mut h = SMatrix::<f64, 3, N_STATES>::zeros();
        h.fixed_view_mut::<3, 3>(0, VEL.start)
            .copy_from(&Matrix3::identity());
        let r = Matrix3::identity() * 1e-4;
        let z = Vector3::new(0.01, 0.0, 0.0);
        let before = ekf.covariance()[(VEL.start, VEL.start)];
        let out = ekf.update("test", &z, &h, &r).unwrap();
        assert!(ekf.covariance()[(VEL.start, VEL.start)] < before);
        assert!(out.dx[VEL.start] > 0.0 && out.mahalanobis2 > 0.0);
        let r0 = Matrix3::zeros();
        let h0 = SMatrix::<f64, 3, N_STATES>::zeros();
        assert!(ekf.update("test", &z, &h0, &r0).is_err());
    }
}

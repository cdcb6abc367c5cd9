//! Strapdown mechanization in local ENU (eq. 1).
//!
//! Earth rotation and transport rate are neglected, as in the paper. Each IMU epoch `k`
//! integrates the interval `[t_{k-1}, t_k]` with the bias-compensated increments
//! `Δθ = (ω̄ - b_g) Δt` and `Δv = (f̄ - b_a) Δt`, where `ω̄, f̄` are the means of the
//! samples at `t_{k-1}` and `t_k` (trapezoidal rule; the paper's eq. 1 uses the sample at
//! `t_k` alone). The attitude is a unit quaternion updated by the exact rotation
//! `exp(Δθ)` and renormalised every epoch, so `c_nb` stays orthonormal; the specific force
//! is rotated with the mid-interval attitude; velocity adds gravity `g_n = [0, 0, -g]`;
//! position integrates the mean of the old and new velocity.

use nalgebra::{Matrix3, UnitQuaternion, Vector3};

use crate::attitude::{c_nb_from_euler, heading_of, roll_pitch_of, STANDARD_GRAVITY_M_S2};
use crate::ekf::{StateVec, ATT, BA, BG, POS, VEL};
use crate::error::{check_finite, InsPdrError, Result};
use crate::types::ImuSample;

/// The mechanization state: position, velocity, attitude and the current bias estimates.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ins {
    t_s: f64,
    pos_n_m: Vector3<f64>,
    vel_n_m_s: Vector3<f64>,
    q_nb: UnitQuaternion<f64>,
    bias_gyro_rad_s: Vector3<f64>,
    bias_accel_m_s2: Vector3<f64>,
    gravity_m_s2: f64,
    /// Previous raw sample (gyro, accel) for the trapezoidal increments.
    prev_raw: Option<(Vector3<f64>, Vector3<f64>)>,
    /// Bias-compensated specific force of the last interval, n-frame, m/s².
    f_n_m_s2: Vector3<f64>,
}

impl Ins {
    /// A state at time `t_s` with the given position, velocity and attitude
    /// (see [`crate::attitude`] for the Euler convention), zero biases, standard gravity.
    pub fn new(
        t_s: f64,
        pos_n_m: [f64; 3],
        vel_n_m_s: [f64; 3],
        roll_rad: f64,
        pitch_rad: f64,
        heading_rad: f64,
    ) -> Result<Self> {
        check_finite("initial time", &[t_s])?;
        check_finite("initial position", &pos_n_m)?;
        check_finite("initial velocity", &vel_n_m_s)?;
        check_finite("initial attitude", &[roll_rad, pitch_rad, heading_rad])?;
        let c = c_nb_from_euler(roll_rad, pitch_rad, heading_rad);
        let q_nb = UnitQuaternion::from_matrix(&c);
        Ok(Self {
            t_s,
            pos_n_m: pos_n_m.into(),
            vel_n_m_s: vel_n_m_s.into(),
            q_nb,
            bias_gyro_rad_s: Vector3::zeros(),
            bias_accel_m_s2: Vector3::zeros(),
            gravity_m_s2: STANDARD_GRAVITY_M_S2,
            prev_raw: None,
            f_n_m_s2: Vector3::new(0.0, 0.0, STANDARD_GRAVITY_M_S2),
        })
    }

    /// Sets the gravity magnitude, m/s².
    pub fn with_gravity(mut self, gravity_m_s2: f64) -> Self {
        self.gravity_m_s2 = gravity_m_s2;
        self.f_n_m_s2 = Vector3::new(0.0, 0.0, gravity_m_s2);
        self
    }

    /// Sets the bias estimates (gyro rad/s, accel m/s², body frame).
    pub fn with_biases(mut self, gyro_rad_s: [f64; 3], accel_m_s2: [f64; 3]) -> Self {
        self.bias_gyro_rad_s = gyro_rad_s.into();
        self.bias_accel_m_s2 = accel_m_s2.into();
        self
    }

    /// Changes the body frame to `v_new = r v_old` (`r` a rotation): the attitude becomes
    /// `c_nb rᵀ` and the bias estimates and the previous raw sample turn with the frame;
    /// position, velocity and the n-frame state are unchanged.
    pub fn turn_body(&mut self, r: &Matrix3<f64>) {
        let c = self.c_nb() * r.transpose();
        self.q_nb = UnitQuaternion::from_matrix(&c);
        self.bias_gyro_rad_s = r * self.bias_gyro_rad_s;
        self.bias_accel_m_s2 = r * self.bias_accel_m_s2;
        self.prev_raw = self.prev_raw.map(|(w, f)| (r * w, r * f));
    }

    /// Turns the navigation solution about the n-frame vertical by `angle_rad` (CCW):
    /// attitude, velocity and the last specific force; position and the body-frame
    /// state (biases, previous raw sample) are unchanged.
    pub fn turn_about_vertical(&mut self, angle_rad: f64) {
        let q = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), angle_rad);
        let mut q_nb = q * self.q_nb;
        q_nb.renormalize_fast();
        self.q_nb = q_nb;
        self.vel_n_m_s = q * self.vel_n_m_s;
        self.f_n_m_s2 = q * self.f_n_m_s2;
    }

    /// One mechanization epoch (eq. 1) up to the sample's time. Returns `Δt`, s.
    ///
    /// `Err` when the sample is not finite or not after the current time.
    pub fn propagate(&mut self, s: &ImuSample) -> Result<f64> {
        check_finite("IMU sample", &[s.t_s])?;
        check_finite("gyro sample", &s.gyro_rad_s)?;
        check_finite("accel sample", &s.accel_m_s2)?;
        let dt = s.t_s - self.t_s;
        if dt <= 0.0 {
            return Err(InsPdrError::NonMonotonicTime {
                t_s: s.t_s,
                prev_t_s: self.t_s,
            });
        }
        let w = Vector3::from(s.gyro_rad_s);
        let f = Vector3::from(s.accel_m_s2);
        let (w0, f0) = self.prev_raw.unwrap_or((w, f));
        self.prev_raw = Some((w, f));
        let dtheta = (0.5 * (w0 + w) - self.bias_gyro_rad_s) * dt;
        let f_b = 0.5 * (f0 + f) - self.bias_accel_m_s2;
        // Eq. 1, attitude: C_k = C_{k-1} exp(Ω[Δθ]).
        let q_mid = self.q_nb * UnitQuaternion::from_scaled_axis(0.5 * dtheta);
        let mut q_new = self.q_nb * UnitQuaternion::from_scaled_axis(dtheta);
        q_new.renormalize_fast();
        // Eq. 1, velocity: v_k = v_{k-1} + (C f + g_n) Δt with g_n = [0, 0, -g] (gravity
        // pulls down; the paper's sign of g_n in eq. 1 is a typesetting slip).
        let f_n = q_mid * f_b;
        let v_new = self.vel_n_m_s + (f_n + Vector3::new(0.0, 0.0, -self.gravity_m_s2)) * dt;
        // Eq. 1, position.
        self.pos_n_m += 0.5 * (self.vel_n_m_s + v_new) * dt;
        self.vel_n_m_s = v_new;
        self.q_nb = q_new;
        self.f_n_m_s2 = f_n;
        self.t_s = s.t_s;
        Ok(dt)
    }

    /// Feeds back an estimated error state and thereby resets it to zero. Error
    /// definitions (estimate minus truth): `δr = r̂ - r`, `δv = v̂ - v`,
    /// `ĉ_nb = (I - ψ×) c_nb`, `δb = b̂ - b`.
    pub fn correct(&mut self, dx: &StateVec) {
        self.pos_n_m -= dx.fixed_rows::<3>(POS.start);
        self.vel_n_m_s -= dx.fixed_rows::<3>(VEL.start);
        let psi: Vector3<f64> = dx.fixed_rows::<3>(ATT.start).into_owned();
        let mut q = UnitQuaternion::from_scaled_axis(psi) * self.q_nb;
        q.renormalize_fast();
        self.q_nb = q;
        self.bias_gyro_rad_s -= dx.fixed_rows::<3>(BG.start);
        self.bias_accel_m_s2 -= dx.fixed_rows::<3>(BA.start);
    }

    /// Overwrites the time without integrating (used when a stream restarts).
    pub fn set_time(&mut self, t_s: f64) {
        self.t_s = t_s;
        self.prev_raw = None;
    }

    /// Time of the state, s.
    pub fn t_s(&self) -> f64 {
        self.t_s
    }
    /// Position, ENU m.
    pub fn pos_n_m(&self) -> Vector3<f64> {
        self.pos_n_m
    }
    /// Velocity, ENU m/s.
    pub fn vel_n_m_s(&self) -> Vector3<f64> {
        self.vel_n_m_s
    }
    /// Attitude quaternion (body to n).
    pub fn q_nb(&self) -> UnitQuaternion<f64> {
        self.q_nb
    }
    /// Attitude matrix (body to n).
    pub fn c_nb(&self) -> Matrix3<f64> {
        self.q_nb.to_rotation_matrix().into_inner()
    }
    /// Roll and pitch, rad.
    pub fn roll_pitch_rad(&self) -> (f64, f64) {
        roll_pitch_of(&self.c_nb())
    }
    /// Heading of body +y, rad CCW from east.
    pub fn heading_rad(&self) -> f64 {
        heading_of(&self.c_nb())
    }
    /// Gyro bias estimate, rad/s, body frame.
    pub fn bias_gyro_rad_s(&self) -> Vector3<f64> {
        self.bias_gyro_rad_s
    }
    /// Accelerometer bias estimate, m/s², body frame.
    pub fn bias_accel_m_s2(&self) -> Vector3<f64> {
        self.bias_accel_m_s2
    }
    /// Bias-compensated specific force of the last interval, n-frame, m/s² (what the
    /// EKF's transition matrix needs).
    pub fn f_n_m_s2(&self) -> Vector3<f64> {
        self.f_n_m_s2
    }
    /// Gravity magnitude, m/s².
    pub fn gravity_m_s2(&self) -> f64 {
        self.gravity_m_s2
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::FRAC_PI_2;

    fn imu(t: f64, w: [f64; 3], f: [f64; 3]) -> ImuSample {
        ImuSample {
            t_s: t,
            gyro_rad_s: w,
            accel_m_s2: f,
        }
    }

    #[test]
    fn turning_the_body_frame_mid_run_keeps_the_navigation() {
        // A tumbling, accelerating phone with biases; half way the body frame turns by
        // `r` (−90° about x, then a general rotation) and the samples come turned.
        let r0 = crate::pdr::UPRIGHT_FRAME;
        let r1 = *nalgebra::Rotation3::from_euler_angles(0.3, -0.7, 1.1).matrix();
        for r in [r0, r1] {
            let mut a = Ins::new(0.0, [1.0, 2.0, 0.0], [0.5, 0.0, 0.0], 0.2, 0.9, 0.4)
                .unwrap()
                .with_biases([0.01, -0.02, 0.005], [0.05, 0.0, -0.03]);
            let mut b = a;
            for k in 1..=400 {
                let t = k as f64 * 0.01;
                let w = [0.3 * (t * 2.0).sin(), 0.5 * t.cos(), -0.2];
                let f = [0.4 * t.sin(), 9.0 + 0.3 * (3.0 * t).cos(), 3.0];
                a.propagate(&imu(t, w, f)).unwrap();
                if k > 200 {
                    let rw: [f64; 3] = (r * Vector3::from(w)).into();
                    let rf: [f64; 3] = (r * Vector3::from(f)).into();
                    b.propagate(&imu(t, rw, rf)).unwrap();
                } else {
                    b.propagate(&imu(t, w, f)).unwrap();
                }
                if k == 200 {
                    b.turn_body(&r);
                }
            }
            assert!((a.pos_n_m() - b.pos_n_m()).norm() < 1e-9);
            assert!((a.vel_n_m_s() - b.vel_n_m_s()).norm() < 1e-9);
            assert!((a.c_nb() - b.c_nb() * r).norm() < 1e-9);
            assert!((r * a.bias_gyro_rad_s() - b.bias_gyro_rad_s()).norm() < 1e-12);
        }
    }

    #[test]
    fn static_phone_stays_put() {
        let g = STANDARD_GRAVITY_M_S2;
        let mut ins = Ins::new(0.0, [1.0, 2.0, 0.0], [0.0; 3], 0.0, 0.0, FRAC_PI_2).unwrap();
        for k in 1..=1000 {
            ins.propagate(&imu(k as f64 * 0.01, [0.0; 3], [0.0, 0.0, g]))
                .unwrap();
        }
        assert!(ins.vel_n_m_s().norm() < 1e-12);
        assert!((ins.pos_n_m() - Vector3::new(1.0, 2.0, 0.0)).norm() < 1e-10);
    }

    #[test]
    fn constant_rotation_about_up_integrates_heading_and_stays_orthonormal() {
        let g = STANDARD_GRAVITY_M_S2;
        let rate = 0.5;
        let mut ins = Ins::new(0.0, [0.0; 3], [0.0; 3], 0.0, 0.0, 0.0).unwrap();
        // Jittery intervals.
        let mut t = 0.0;
        let mut k = 0;
        while t < 10.0 {
            k += 1;
            t += 0.01 + 0.004 * ((k * 7919) % 11) as f64 / 11.0;
            ins.propagate(&imu(t, [0.0, 0.0, rate], [0.0, 0.0, g]))
                .unwrap();
        }
        let expect = crate::attitude::wrap_angle(rate * ins.t_s());
        assert!((crate::attitude::wrap_angle(ins.heading_rad() - expect)).abs() < 1e-9);
        let c = ins.c_nb();
        assert!((c.transpose() * c - Matrix3::identity()).norm() < 1e-12);
        assert!(ins.vel_n_m_s().norm() < 1e-9);
    }

    #[test]
    fn accelerating_sled_integrates_exactly() {
        // Pitched phone on a sled accelerating east at 0.5 m/s².
        let g = STANDARD_GRAVITY_M_S2;
        let (roll, pitch, heading) = (0.1, 0.25, 0.3);
        let c = c_nb_from_euler(roll, pitch, heading);
        let f_b = c.transpose() * Vector3::new(0.5, 0.0, g);
        let mut ins = Ins::new(0.0, [0.0; 3], [1.0, 0.0, 0.0], roll, pitch, heading).unwrap();
        for k in 1..=1000 {
            ins.propagate(&imu(k as f64 * 0.01, [0.0; 3], f_b.into()))
                .unwrap();
        }
        let t = 10.0;
        assert!((ins.vel_n_m_s() - Vector3::new(1.0 + 0.5 * t, 0.0, 0.0)).norm() < 1e-9);
        let x = t + 0.25 * t * t;
        assert!((ins.pos_n_m() - Vector3::new(x, 0.0, 0.0)).norm() < 1e-8);
    }

    #[test]
    fn rejects_bad_samples() {
        let mut ins = Ins::new(1.0, [0.0; 3], [0.0; 3], 0.0, 0.0, 0.0).unwrap();
        assert!(ins.propagate(&imu(1.0, [0.0; 3], [0.0, 0.0, 9.8])).is_err());
        assert!(ins
            .propagate(&imu(2.0, [f64::NAN, 0.0, 0.0], [0.0, 0.0, 9.8]))
            .is_err());
        assert!(Ins::new(f64::INFINITY, [0.0; 3], [0.0; 3], 0.0, 0.0, 0.0).is_err());
    }
}

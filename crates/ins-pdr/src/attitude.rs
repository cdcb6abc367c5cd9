//! Attitude conventions and small rotation helpers.
//!
//! Frames: n = local East-North-Up; b = the phone's Android axes (x right, y toward the
//! top, z out of the screen). `c_nb` maps body vectors to the n-frame (`v_n = c_nb v_b`).
//!
//! Euler angles: `c_nb = Rz(heading - π/2) · Rx(pitch) · Ry(roll)`, so that
//! - `heading` is the direction of body +y (the walking direction of a phone held in
//!   front) projected on the horizontal plane, counter-clockwise from east;
//! - `pitch` is the rotation about body x, positive when the top of the phone is raised;
//! - `roll` is the rotation about body y, positive when the right edge goes down.
//!
//! A phone lying flat, face up, top to the north has `c_nb = I`, roll = pitch = 0 and
//! heading = π/2.

use std::f64::consts::{FRAC_PI_2, PI};

use nalgebra::{Matrix3, RowVector3, Vector3};

use crate::error::{check_finite, InsPdrError, Result};

/// Standard gravity, m/s² (the default of every `gravity_m_s2` setting).
pub const STANDARD_GRAVITY_M_S2: f64 = 9.80665;

/// Cross-product matrix: `skew(a) * b == a × b` (the paper's `Ω[·]` / `(a×)`).
pub fn skew(a: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -a.z, a.y, a.z, 0.0, -a.x, -a.y, a.x, 0.0)
}

/// Wraps an angle to `(-π, π]`.
pub fn wrap_angle(a_rad: f64) -> f64 {
    let mut a = a_rad % (2.0 * PI);
    if a > PI {
        a -= 2.0 * PI;
    } else if a <= -PI {
        a += 2.0 * PI;
    }
    a
}

/// `c_nb` from roll, pitch and heading (see the module docs for the convention).
pub fn c_nb_from_euler(roll_rad: f64, pitch_rad: f64, heading_rad: f64) -> Matrix3<f64> {
    let yaw = heading_rad - FRAC_PI_2;
    let (sy, cy) = yaw.sin_cos();
    let (sp, cp) = pitch_rad.sin_cos();
    let (sr, cr) = roll_rad.sin_cos();
    let rz = Matrix3::new(cy, -sy, 0.0, sy, cy, 0.0, 0.0, 0.0, 1.0);
    let rx = Matrix3::new(1.0, 0.0, 0.0, 0.0, cp, -sp, 0.0, sp, cp);
    let ry = Matrix3::new(cr, 0.0, sr, 0.0, 1.0, 0.0, -sr, 0.0, cr);
    rz * rx * ry
}

/// Roll and pitch (rad) of `c_nb`. They depend on its third row only (the body-frame
/// "up" vector), so they are independent of heading.
pub fn roll_pitch_of(c_nb: &Matrix3<f64>) -> (f64, f64) {
    let pitch = c_nb[(2, 1)].clamp(-1.0, 1.0).asin();
    let roll = (-c_nb[(2, 0)]).atan2(c_nb[(2, 2)]);
    (roll, pitch)
}

/// Heading (rad, CCW from east) of body +y projected on the horizontal plane; equal to
/// the Euler heading of [`c_nb_from_euler`]. Undefined (returns `atan2(0, 0) = 0`) for a
/// phone standing upright with its top straight up.
pub fn heading_of(c_nb: &Matrix3<f64>) -> f64 {
    c_nb[(1, 1)].atan2(c_nb[(0, 1)])
}

/// Derivative of [`heading_of`] with respect to the n-frame attitude error `ψ` of the
/// error state, where the computed attitude is `ĉ_nb = (I - ψ×) c_nb`: the heading design
/// row of eq. 6. For a level phone it is `[0, 0, -1]`.
pub fn heading_jacobian(c_nb: &Matrix3<f64>) -> RowVector3<f64> {
    let fwd: Vector3<f64> = c_nb.column(1).into_owned();
    let h2 = fwd.x * fwd.x + fwd.y * fwd.y;
    if h2 < 1e-12 {
        return RowVector3::zeros();
    }
    // ĥ = (I - ψ×) fwd = fwd + fwd × ψ, so dĥ/dψ = skew(fwd).
    let dpsi_dfwd = RowVector3::new(-fwd.y / h2, fwd.x / h2, 0.0);
    dpsi_dfwd * skew(&fwd)
}

/// Initial alignment: roll and pitch (rad) from the mean specific force of a static or
/// quasi-static window, body frame, m/s². A static phone measures `f_b = c_nb^T [0,0,g]`,
/// i.e. `g` times the body-frame up vector `(-cos θ sin φ, sin θ, cos θ cos φ)`.
///
/// `Err(AlignmentFailed)` when the norm is not within 30 % of `gravity_m_s2`.
pub fn roll_pitch_from_specific_force(
    mean_f_b_m_s2: &[f64; 3],
    gravity_m_s2: f64,
) -> Result<(f64, f64)> {
    check_finite("mean specific force", mean_f_b_m_s2)?;
    let f = Vector3::from(*mean_f_b_m_s2);
    let n = f.norm();
    if !(0.7 * gravity_m_s2..=1.3 * gravity_m_s2).contains(&n) {
        return Err(InsPdrError::AlignmentFailed { norm_m_s2: n });
    }
    let pitch = (f.y / n).clamp(-1.0, 1.0).asin();
    let roll = (-f.x).atan2(f.z);
    Ok((roll, pitch))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn euler_round_trip_and_flat_phone() {
        let c = c_nb_from_euler(0.0, 0.0, FRAC_PI_2);
        assert!((c - Matrix3::identity()).norm() < 1e-12);
        for &(r, p, h) in &[(0.1, 0.2, 0.3), (-0.4, 0.3, -2.9), (0.0, -0.5, 3.0)] {
            let c = c_nb_from_euler(r, p, h);
            let (r2, p2) = roll_pitch_of(&c);
            assert!((r - r2).abs() < 1e-12 && (p - p2).abs() < 1e-12);
            assert!(wrap_angle(heading_of(&c) - h).abs() < 1e-12);
            assert!((c.transpose() * c - Matrix3::identity()).norm() < 1e-12);
        }
    }

    #[test]
    fn pitch_raises_the_top() {
        let c = c_nb_from_euler(0.0, 0.3, FRAC_PI_2);
        let top_n = c * Vector3::y();
        assert!(top_n.z > 0.0);
        let c = c_nb_from_euler(0.3, 0.0, FRAC_PI_2);
        let right_n = c * Vector3::x();
        assert!(right_n.z < 0.0);
    }

    #[test]
    fn alignment_recovers_roll_pitch() {
        let g = STANDARD_GRAVITY_M_S2;
        let c = c_nb_from_euler(0.2, -0.35, 1.0);
        let f_b = c.transpose() * Vector3::new(0.0, 0.0, g);
        let (r, p) = roll_pitch_from_specific_force(&[f_b.x, f_b.y, f_b.z], g).unwrap();
        assert!((r - 0.2).abs() < 1e-12 && (p + 0.35).abs() < 1e-12);
        assert!(roll_pitch_from_specific_force(&[0.0, 0.0, 0.1], g).is_err());
        assert!(roll_pitch_from_specific_force(&[f64::NAN, 0.0, 9.8], g).is_err());
    }

    #[test]
    fn heading_jacobian_matches_finite_difference() {
        let c = c_nb_from_euler(0.15, 0.3, 0.7);
        let h = heading_jacobian(&c);
        for i in 0..3 {
            let mut psi = Vector3::zeros();
            psi[i] = 1e-6;
            let c_hat = (Matrix3::identity() - skew(&psi)) * c;
            let d = wrap_angle(heading_of(&c_hat) - heading_of(&c)) / 1e-6;
            assert!((d - h[i]).abs() < 1e-5, "axis {i}: {d} vs {}", h[i]);
        }
        let level = heading_jacobian(&c_nb_from_euler(0.0, 0.0, 0.4));
        assert!((level - RowVector3::new(0.0, 0.0, -1.0)).norm() < 1e-12);
    }
}

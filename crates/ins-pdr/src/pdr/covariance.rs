//! The covariance edits and reads the parts of [`Pdr`](super::Pdr) share: a velocity
//! decorrelated, speed, turn and tilt variances added, the heading variance read and
//! restored.

use nalgebra::{Matrix3, Vector3};

use crate::attitude::heading_jacobian;
use crate::ekf::{ErrorEkf, ATT, POS, VEL};
use crate::mech::Ins;

use super::PdrConfig;

/// Zeroes the velocity's covariances with the other states (after a flush), so that a
/// zero-velocity pseudo-measurement corrects the velocity alone.
pub(super) fn decorrelate_velocity(ekf: &mut ErrorEkf) {
    ekf.modify_each(|p, _| {
        for k in VEL.clone() {
            let d = p[(k, k)];
            p.row_mut(k).fill(0.0);
            p.column_mut(k).fill(0.0);
            p[(k, k)] = d;
        }
    });
}

/// Grows the horizontal position and velocity variances by the walking-speed
/// uncertainty over `len_s` of coasting (`gap_speed_sigma_m_s`).
pub(super) fn grow_speed_variance(p: &mut crate::ekf::StateCov, len_s: f64, cfg: &PdrConfig) {
    let dp = (cfg.gap_speed_sigma_m_s * len_s).powi(2);
    let dv = cfg.gap_speed_sigma_m_s.powi(2);
    for k in 0..2 {
        p[(POS.start + k, POS.start + k)] += dp;
        p[(VEL.start + k, VEL.start + k)] += dv;
    }
}

/// Adds the covariance of an unknown turn about the vertical of sigma `sigma_rad`: the
/// attitude and the velocity `v_n` turn together, `δx = J δ` with `ψ = −δ e_z` (the
/// attitude error convention `ĉ_nb = (I − ψ×) c_nb`) and `δv = δ e_z × v`. A turn the INS
/// missed leaves heading and velocity consistent with each other, so the step velocity
/// (measured in the heading frame) cannot mistake it for a heading error. (The position
/// uncertainty of the coast is [`grow_speed_variance`]'s.)
pub(super) fn add_turn_variance(
    p: &mut crate::ekf::StateCov,
    v_n_m_s: &Vector3<f64>,
    sigma_rad: f64,
) {
    let mut j = crate::ekf::StateVec::zeros();
    j[VEL.start] = -v_n_m_s.y;
    j[VEL.start + 1] = v_n_m_s.x;
    j[ATT.start + 2] = -1.0;
    *p += j * j.transpose() * (sigma_rad * sigma_rad);
}

/// [`add_turn_variance`] of `sigma_rad` to the filter's covariance, unless `cap_rad` > 0 and
/// the heading sigma has reached it ([`PdrConfig::heading_noise_max_sigma_rad`]).
///
/// A shadow covariance ([`PdrConfig::heading_noise_shadow`]) takes the noise only below
/// `shadow_cap_rad` (none when 0).
pub(super) fn add_capped_heading_noise(
    ins: &Ins,
    ekf: &mut ErrorEkf,
    v_n_m_s: &Vector3<f64>,
    sigma_rad: f64,
    cap_rad: f64,
    shadow_cap_rad: f64,
) {
    if !ekf.has_shadow() {
        if cap_rad <= 0.0 || heading_variance(ins, ekf) < cap_rad * cap_rad {
            let mut p = *ekf.covariance();
            add_turn_variance(&mut p, v_n_m_s, sigma_rad);
            ekf.set_covariance(p);
        }
        return;
    }
    let h = heading_jacobian(&ins.c_nb());
    ekf.modify_each(|p, shadow| {
        let cap = if shadow { shadow_cap_rad } else { cap_rad };
        if shadow && cap <= 0.0 {
            return;
        }
        if cap <= 0.0 || heading_variance_of(&h, p) < cap * cap {
            add_turn_variance(p, v_n_m_s, sigma_rad);
        }
    });
}

/// Adds `sigma_rad²` to the roll and pitch (n-frame x, y attitude error) variances.
pub(super) fn add_tilt_variance(p: &mut crate::ekf::StateCov, sigma_rad: f64) {
    for k in ATT.start..ATT.start + 2 {
        p[(k, k)] += sigma_rad * sigma_rad;
    }
}

/// Variance of the heading, rad² (`h_ψ P_ATT h_ψᵀ`).
pub(super) fn heading_variance(ins: &Ins, ekf: &ErrorEkf) -> f64 {
    let h = heading_jacobian(&ins.c_nb());
    let patt: Matrix3<f64> = ekf
        .covariance()
        .fixed_view::<3, 3>(ATT.start, ATT.start)
        .into_owned();
    (h * patt * h.transpose())[(0, 0)]
}

/// The heading hold (eq. 6) compares with a *stored estimate*, whose error is the
/// heading error at the start of the stand. Used as an absolute measurement (as the
/// paper does) it collapses the heading variance to about the hold's sigma; that is
/// what lets the filter read the heading drift of the stand as gyro bias, so it is kept
/// during the stand. But the stand does not tell where the walker faces, so when it
/// ends the heading variance is raised back to its value when the heading was stored,
/// by adding `c v vᵀ` on the attitude block with `v = h_ψᵀ/|h_ψ|²` (a PSD addition that
/// leaves the bias estimate and its variance in place).
pub(super) fn restore_heading_variance(ins: &Ins, ekf: &mut ErrorEkf, var_store_rad2: [f64; 2]) {
    let h = heading_jacobian(&ins.c_nb());
    let n2 = h.norm_squared();
    let missing = var_store_rad2[0] - heading_variance(ins, ekf);
    if !ekf.has_shadow() {
        if n2 <= 0.0 || !(missing > 0.0) {
            return;
        }
        let v = h.transpose() / n2;
        ekf.flush();
        let mut p = *ekf.covariance();
        let add = v * v.transpose() * missing;
        let mut block = p.fixed_view_mut::<3, 3>(ATT.start, ATT.start);
        block += add;
        ekf.set_covariance(p);
        return;
    }
    // Each covariance back to its own stored variance.
    if n2 <= 0.0 {
        return;
    }
    let v = h.transpose() / n2;
    ekf.modify_each(|p, shadow| {
        let missing = var_store_rad2[usize::from(shadow)] - heading_variance_of(&h, p);
        if missing > 0.0 {
            let add = v * v.transpose() * missing;
            let mut block = p.fixed_view_mut::<3, 3>(ATT.start, ATT.start);
            block += add;
        }
    });
}

/// [`heading_variance`] of a covariance `p` with the heading Jacobian `h`.
pub(super) fn heading_variance_of(h: &nalgebra::RowVector3<f64>, p: &crate::ekf::StateCov) -> f64 {
    let patt: Matrix3<f64> = p.fixed_view::<3, 3>(ATT.start, ATT.start).into_owned();
    (h * patt * h.transpose())[(0, 0)]
}

/// The heading variance of the covariance and of its shadow (the covariance's again
/// when there is none), rad².
pub(super) fn heading_variances(ins: &Ins, ekf: &ErrorEkf) -> [f64; 2] {
    let main = heading_variance(ins, ekf);
    let shadow = ekf.shadow().map_or(main, |p| {
        heading_variance_of(&heading_jacobian(&ins.c_nb()), p)
    });
    [main, shadow]
}

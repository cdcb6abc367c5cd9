//! Walk hard-iron calibration ([`IntegrationConfig::walk_calib_sigma_ut`], beyond the
//! paper): an online estimate of the test walk's residual hard-iron bias `b`, a
//! body-frame vector, µT, left over by the phone's own calibration.
//!
//! A bias `b` in the body-frame field `m_b` changes the features of eq. 10 by
//! `G (b_true − b_applied)` to first order, with `G = ∂[m_h, m_v]/∂m_b =
//! [ĥ_bᵀ; up_bᵀ]` (`up_b` the n-frame vertical in the body frame from roll and pitch,
//! `ĥ_b` the unit horizontal field in the body frame). For a phone held level `m_v`
//! sees `b_z` as a constant offset while `m_h` sees the projection of `(b_x, b_y)` on
//! the field's direction, which turns with the walker's heading: the heading-dependent
//! `m_h` error measured on IPIN 2023 (docs/results.md, `### Walk hard-iron
//! calibration`).
//!
//! Every closed-loop magnetometer sample is recorded with its `G` and the bias applied
//! to it. An accepted closed-loop match lays the sequence on the map; each point not yet
//! observed gives `z = f − map + G b_applied = G b + noise`, and a 3-state Kalman
//! filter (a random walk per metre walked) takes them, with the points of
//! [`IntegrationConfig::walk_calib_corr_m`] counted as one observation of
//! [`IntegrationConfig::walk_calib_obs_sigma_ut`]. The estimate, shrunk by a dead zone
//! and clamped to [`IntegrationConfig::walk_calib_max_ut`], is applied to the closed
//! loop's PDR through [`ins_pdr::Pdr::set_mag_bias`] (on top of the configured bias).

use std::collections::VecDeque;

use ins_pdr::MagOutput;
use mag_map::MagMap;
use mm_gn::{Rigid2, Sequence};
use nalgebra::{Matrix3, Vector3};

use crate::IntegrationConfig;

/// Samples kept for the look-up of each sequence point's Jacobian (a 7 m window at
/// 0.5 m/s and 100 Hz is 1400).
const CAPACITY: usize = 4096;

/// Fewest covered points of a sequence for an observation.
const MIN_POINTS: usize = 10;

/// A recorded magnetometer sample.
#[derive(Debug, Clone, Copy)]
struct Record {
    t_s: f64,
    /// `∂[m_h, m_v]/∂m_b` at the sample.
    g: [[f64; 3]; 2],
    /// The bias applied to it by this estimator, µT.
    applied_ut: [f64; 3],
}

/// The estimator: state, covariance and the recorded samples.
#[derive(Debug, Clone)]
pub(crate) struct WalkCalib {
    b_ut: Vector3<f64>,
    p_ut2: Matrix3<f64>,
    applied_ut: [f64; 3],
    records: VecDeque<Record>,
    last_xy: Option<[f64; 2]>,
    /// Sequence points up to this time have been observed.
    observed_until_s: f64,
    observations: u64,
    /// Observations refused by the gate.
    gated: u64,
}

/// `∂[m_h, m_v]/∂m_b` of eq. 10 at the corrected body-frame field `m_b`.
pub(crate) fn feature_jacobian(roll_rad: f64, pitch_rad: f64, m_b: &[f64; 3]) -> [[f64; 3]; 2] {
    let up = ins_pdr::vertical_in_body(roll_rad, pitch_rad);
    let mv = up[0] * m_b[0] + up[1] * m_b[1] + up[2] * m_b[2];
    let h = [0, 1, 2].map(|k| m_b[k] - mv * up[k]);
    let mh = (h[0] * h[0] + h[1] * h[1] + h[2] * h[2]).sqrt();
    if !(mh > 1e-6) {
        return [[0.0; 3], up];
    }
    [h.map(|v| v / mh), up]
}

impl WalkCalib {
    /// Zero with prior `sigma_ut` per component; `None` when off.
    pub(crate) fn new(ic: &IntegrationConfig) -> Option<Self> {
        let s = ic.walk_calib_sigma_ut;
        (s > 0.0 && s.is_finite()).then(|| Self {
            b_ut: Vector3::zeros(),
            p_ut2: Matrix3::identity() * (s * s),
            applied_ut: [0.0; 3],
            records: VecDeque::with_capacity(CAPACITY),
            last_xy: None,
            observed_until_s: f64::NEG_INFINITY,
            observations: 0,
            gated: 0,
        })
    }

    /// Records a closed-loop magnetometer output with the PDR's roll and pitch at it,
    /// and walks the random walk by the distance since the last one.
    pub(crate) fn record(
        &mut self,
        out: &MagOutput,
        roll_rad: f64,
        pitch_rad: f64,
        ic: &IntegrationConfig,
    ) {
        let p = [out.pos_n_m[0], out.pos_n_m[1]];
        if let Some(q) = self.last_xy {
            let q_ut2 = ic.walk_calib_rw_ut_sqrt_m.powi(2) * (p[0] - q[0]).hypot(p[1] - q[1]);
            if q_ut2.is_finite() && q_ut2 > 0.0 {
                self.p_ut2 += Matrix3::identity() * q_ut2;
            }
        }
        self.last_xy = Some(p);
        let finite = out.field_b_ut.iter().all(|v| v.is_finite());
        if !(finite && roll_rad.is_finite() && pitch_rad.is_finite()) {
            return;
        }
        if self.records.len() >= CAPACITY {
            self.records.pop_front();
        }
        self.records.push_back(Record {
            t_s: out.t_s,
            g: feature_jacobian(roll_rad, pitch_rad, &out.field_b_ut),
            applied_ut: self.applied_ut,
        });
    }

    /// The recorded sample nearest in time to `t_s`.
    fn nearest(&self, t_s: f64) -> Option<&Record> {
        let i = self.records.partition_point(|r| r.t_s < t_s);
        match (
            i.checked_sub(1).and_then(|k| self.records.get(k)),
            self.records.get(i),
        ) {
            (Some(a), Some(b)) => Some(if t_s - a.t_s <= b.t_s - t_s { a } else { b }),
            (a, b) => a.or(b),
        }
    }

    /// An accepted match laid `sequence` on `map` by `placement`: the points not yet
    /// observed update the estimate. Returns the bias to apply now (relative to the
    /// configured one), µT, when it changed.
    pub(crate) fn observe(
        &mut self,
        sequence: &Sequence,
        placement: Rigid2,
        map: &MagMap,
        ic: &IntegrationConfig,
        spacing_m: f64,
    ) -> Option<[f64; 3]> {
        let mut h = Matrix3::<f64>::zeros();
        let mut y = Vector3::<f64>::zeros();
        let mut n = 0usize;
        let mut newest_s = self.observed_until_s;
        for q in sequence.iter() {
            if q.t_s <= self.observed_until_s {
                continue;
            }
            newest_s = newest_s.max(q.t_s);
            let p = placement.apply(q.position_m);
            let (Some(s), Some(rec)) = (map.sample(p[0], p[1]), self.nearest(q.t_s)) else {
                continue;
            };
            let a = Vector3::from(rec.applied_ut);
            for c in 0..2 {
                let g = Vector3::from(rec.g[c]);
                // z = f − map + G b_applied = G b (+ noise); innovation z − G b.
                let z = q.feature_ut[c] - f64::from(s.value[c]) + g.dot(&a);
                h += g * g.transpose();
                y += g * (z - g.dot(&self.b_ut));
            }
            n += 1;
        }
        if n < MIN_POINTS {
            return None;
        }
        self.observed_until_s = newest_s;
        // The points of one correlation length count as one observation.
        let per_point = (spacing_m / ic.walk_calib_corr_m.max(spacing_m)).max(0.0);
        let w = per_point / ic.walk_calib_obs_sigma_ut.max(1e-3).powi(2);
        // Score test of the observation against the estimate: y (scaled) has covariance
        // H + H P H about zero when the model holds; a sequence whose residuals the bias
        // does not explain (a wrong placement, a disturbed field) is left out.
        let (hw, yw) = (h * w, y * w);
        if ic.walk_calib_gate_chi2 > 0.0 {
            let s = hw + hw * self.p_ut2 * hw + Matrix3::identity() * 1e-9;
            let d2 = yw.dot(&(s.try_inverse()? * yw));
            if !(d2 <= ic.walk_calib_gate_chi2) {
                self.gated += 1;
                return None;
            }
        }
        let info = self.p_ut2.try_inverse()? + hw;
        let p_new = info.try_inverse()?;
        let b_new = self.b_ut + p_new * yw;
        if !b_new.iter().all(|v| v.is_finite()) {
            return None;
        }
        self.b_ut = b_new;
        self.p_ut2 = 0.5 * (p_new + p_new.transpose());
        self.observations += 1;
        let k = ic.walk_calib_dead_zone_sigmas.max(0.0);
        let max = ic.walk_calib_max_ut.max(0.0);
        let applied = [0, 1, 2].map(|i| {
            let b = self.b_ut[i];
            let zone = k * self.p_ut2[(i, i)].max(0.0).sqrt();
            (b.signum() * (b.abs() - zone).max(0.0)).clamp(-max, max)
        });
        let moved = (0..3).any(|i| (applied[i] - self.applied_ut[i]).abs() > 1e-3);
        self.applied_ut = applied;
        moved.then_some(applied)
    }

    /// The estimate, µT (body frame).
    pub(crate) fn estimate_ut(&self) -> [f64; 3] {
        [self.b_ut[0], self.b_ut[1], self.b_ut[2]]
    }

    /// The bias applied now, µT (relative to the configured one).
    pub(crate) fn applied_ut(&self) -> [f64; 3] {
        self.applied_ut
    }

    /// Observations refused by [`IntegrationConfig::walk_calib_gate_chi2`].
    pub(crate) fn gated(&self) -> u64 {
        self.gated
    }

    /// Accepted matches that updated the estimate.
    pub(crate) fn observations(&self) -> u64 {
        self.observations
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_jacobian_is_the_derivative_of_eq_10() {
        let (roll, pitch) = (0.2, -0.15);
        let m = [12.0, -20.0, -35.0];
        let g = feature_jacobian(roll, pitch, &m);
        for k in 0..3 {
            let mut a = m;
            let mut b = m;
            a[k] += 1e-4;
            b[k] -= 1e-4;
            let fa = ins_pdr::field_feature(roll, pitch, &a);
            let fb = ins_pdr::field_feature(roll, pitch, &b);
            for c in 0..2 {
                let num = (fa[c] - fb[c]) / 2e-4;
                assert!(
                    (num - g[c][k]).abs() < 1e-6,
                    "c {c} k {k}: {num} vs {}",
                    g[c][k]
                );
            }
        }
    }
}

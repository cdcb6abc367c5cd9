//! The magnetic field beyond the matches: point-wise field updates while tracking
//! ([`IntegrationConfig::field_sigma_ut`]), the walk offset ([`WalkOffset`]) and the walk
//! hard-iron calibration.

use ins_pdr::MagOutput;
use mm_gn::{Rigid2 as Rigid, SeqPoint};

use super::closed_loop::horizontal;
use super::matching::mahalanobis2;
use super::Navigator;
use crate::field_update;
use crate::FusionError;

#[cfg(doc)]
use super::IntegrationConfig;

impl Navigator {
    /// Whether the closed loop is field-locked ([`IntegrationConfig::field_sigma_ut`]):
    /// the heading not suspect and the last [`IntegrationConfig::field_after_accepted`]
    /// closed-loop matches accepted ([`IntegrationConfig::field_first_after_accepted`]
    /// until the first lock).
    fn field_locked(&mut self) -> bool {
        let ic = self.config.integration;
        let n = if self.field_first_lock_lost || ic.field_first_after_accepted == 0 {
            ic.field_after_accepted
        } else {
            ic.field_first_after_accepted
        };
        let locked = !self.heading_suspect && self.last_closed_accepted(n.max(1));
        self.field_first_lock_lost |= self.field_ever_locked && !locked;
        self.field_ever_locked |= locked;
        locked
    }

    /// [`IntegrationConfig::field_match_every`]: whether this trigger skips its match
    /// attempt, the closed loop being field-locked and the trigger not the N-th.
    pub(super) fn skip_locked_attempt(&mut self) -> bool {
        let ic = self.config.integration;
        let every = ic.field_match_every.max(1) as u64;
        let small = !(ic.field_match_max_correction_m > 0.0)
            || self.last_correction_m <= ic.field_match_max_correction_m;
        if !(small && self.field_locked()) {
            self.locked_triggers = 0;
            return false;
        }
        self.locked_triggers += 1;
        let skip = self.locked_triggers % every != 0;
        self.field_skipped_attempts += u64::from(skip);
        skip
    }

    /// [`IntegrationConfig::field_sigma_ut`]: the newest sequence point, when it is new,
    /// due and the closed loop locked, as a measurement of the filter's position; the
    /// sequence follows the correction.
    pub(super) fn field_update(&mut self) -> Result<(), FusionError> {
        let ic = self.config.integration;
        if !(ic.field_sigma_ut > 0.0) {
            return Ok(());
        }
        let Some(q) = self.closed_sequence.newest() else {
            return Ok(());
        };
        if self.field_last_t_s == Some(q.t_s) {
            return Ok(());
        }
        let q = *q;
        self.field_last_t_s = Some(q.t_s);
        self.field_points += 1;
        if self.field_points % ic.field_every_points.max(1) as u64 != 0 || !self.field_locked() {
            return Ok(());
        }
        if ic.field_update_at_flush && self.closed.ekf().is_some_and(|e| e.pending_s() > 0.0) {
            self.field_deferred_t_s = Some(q.t_s);
            return Ok(());
        }
        self.field_deferred_t_s = None;
        self.apply_field_update(q)
    }

    /// [`IntegrationConfig::field_update_at_flush`]: the deferred field update, once the
    /// PDR has just propagated its covariance; dropped when its point has left the
    /// sequence (cleared or restarted).
    #[inline]
    pub(super) fn deferred_field_update(&mut self) -> Result<(), FusionError> {
        match self.field_deferred_t_s {
            Some(t_s) => self.deferred_field_update_at(t_s),
            None => Ok(()),
        }
    }

    /// [`Navigator::deferred_field_update`] with an update waiting, of the point at
    /// `t_s` (out of line: the check above runs on every IMU sample).
    #[inline(never)]
    fn deferred_field_update_at(&mut self, t_s: f64) -> Result<(), FusionError> {
        if self.closed.ekf().is_some_and(|e| e.pending_s() > 0.0) {
            return Ok(());
        }
        self.field_deferred_t_s = None;
        let seq = &self.closed_sequence;
        let found = (0..seq.len())
            .rev()
            .filter_map(|k| seq.get(k))
            .find(|q| q.t_s == t_s)
            .copied();
        let Some(q) = found else {
            return Ok(());
        };
        self.apply_field_update(q)
    }

    /// The field update of sequence point `q` (the checks of its turn passed).
    fn apply_field_update(&mut self, q: SeqPoint) -> Result<(), FusionError> {
        let ic = self.config.integration;
        let (Some((pos_before, heading_before)), Some(cov3)) =
            (self.closed.pose(), self.closed.position_covariance())
        else {
            return Ok(());
        };
        let cov = horizontal(&cov3);
        let shadow = match ic.shadow_field {
            true => self
                .closed
                .shadow_position_covariance()
                .map(|c| horizontal(&c)),
            false => None,
        };
        let cov = shadow.unwrap_or(cov);
        if !(cov[0][0] + cov[1][1] <= ic.field_max_sigma_m.powi(2)) {
            return Ok(());
        }
        let Some(lin) = self
            .levels
            .first()
            .and_then(|map| field_update::linearise(map, q.position_m, cov))
        else {
            return Ok(());
        };
        let off = self.applied_walk_offset_ut().unwrap_or([0.0; 2]);
        // δz = h(x̂) − z̃: the map at the estimate minus the measured feature.
        let misclosure = [
            lin.value_ut[0] - (q.feature_ut[0] - off[0]),
            lin.value_ut[1] - (q.feature_ut[1] - off[1]),
        ];
        let var = ic.field_sigma_ut.powi(2);
        let n = lin.nonlinear_var_ut2;
        let r = [[var + n[0][0], n[0][1]], [n[1][0], var + n[1][1]]];
        let mut gate = ic.field_gate_mahalanobis2;
        if shadow.is_some() {
            // The gate against the shadow's position covariance: S = G P Gᵀ + R.
            let g = lin.jacobian;
            let mut s = r;
            for i in 0..2 {
                for j in 0..2 {
                    for a in 0..2 {
                        for b in 0..2 {
                            s[i][j] += g[i][a] * cov[a][b] * g[j][b];
                        }
                    }
                }
            }
            if !(mahalanobis2(misclosure, s) <= gate) {
                return Ok(());
            }
            gate = f64::INFINITY;
        }
        let applied = self.closed.with_shadow_gain(ic.shadow_gain_field, |p| {
            p.update_position_linear_2d_in(ic.covariance_form(), misclosure, lin.jacobian, r, gate)
        })?;
        if applied.is_none() {
            return Ok(());
        }
        self.field_updates += 1;
        self.follow_correction([pos_before[0], pos_before[1]], heading_before);
        Ok(())
    }

    /// Keeps the closed-loop sequence on the corrected track: moves it by the filter's
    /// correction from the pose (`before_m`, `heading_before_rad`) it had before an
    /// update to the pose it has now. Returns that position (none without a pose).
    pub(super) fn follow_correction(
        &mut self,
        before_m: [f64; 2],
        heading_before_rad: f64,
    ) -> Option<[f64; 3]> {
        let (pos_after, heading_after) = self.closed.pose()?;
        self.closed_sequence.transform(
            before_m,
            heading_after - heading_before_rad,
            [pos_after[0] - before_m[0], pos_after[1] - before_m[1]],
        );
        Some(pos_after)
    }

    /// Feeds the mean residual (raw feature − map, per channel, over the covered points)
    /// of the closed-loop sequence laid on the map by `placement` to the walk offset.
    pub(super) fn observe_walk_offset(&mut self, placement: Rigid) {
        self.observe_walk_calib(placement);
        let Some(map) = self.levels.first() else {
            return;
        };
        if self.walk_offset.is_none() {
            return;
        }
        let (mut sum_ut, mut n) = ([0.0; 2], 0usize);
        for q in self.closed_sequence.iter() {
            let p = placement.apply(q.position_m);
            if let Some(s) = map.sample(p[0], p[1]) {
                sum_ut[0] += q.feature_ut[0] - f64::from(s.value[0]);
                sum_ut[1] += q.feature_ut[1] - f64::from(s.value[1]);
                n += 1;
            }
        }
        if n < MIN_OFFSET_POINTS {
            return;
        }
        let mean_ut = [sum_ut[0] / n as f64, sum_ut[1] / n as f64];
        if let Some(w) = self.walk_offset.as_mut() {
            w.observe(mean_ut, self.config.integration.walk_offset_obs_sigma_ut);
        }
    }

    /// The tracked walk offset `[m_h, m_v]`, µT, or `None` when it is not tracked
    /// ([`IntegrationConfig::walk_offset_sigma_ut`] 0).
    pub fn walk_offset_ut(&self) -> Option<[f64; 2]> {
        self.walk_offset.map(|w| w.value_ut)
    }

    /// The offset subtracted from the closed loop's features now, µT: the tracked one
    /// through its dead zone ([`IntegrationConfig::walk_offset_dead_zone_sigmas`]).
    pub fn applied_walk_offset_ut(&self) -> Option<[f64; 2]> {
        let k = self.config.integration.walk_offset_dead_zone_sigmas;
        self.walk_offset.map(|w| w.applied_ut(k))
    }

    /// [`IntegrationConfig::walk_calib_sigma_ut`]: records a closed-loop magnetometer
    /// output with the attitude it was computed with.
    pub(super) fn record_walk_calib(&mut self, out: &MagOutput) {
        let (Some(c), Some(ins)) = (self.walk_calib.as_mut(), self.closed.ins()) else {
            return;
        };
        let (roll, pitch) = ins.roll_pitch_rad();
        c.record(out, roll, pitch, &self.config.integration);
    }

    /// [`IntegrationConfig::walk_calib_sigma_ut`]: an accepted closed-loop match laid the
    /// sequence on the map by `placement`; the updated bias goes to the closed loop's PDR.
    /// Not while the heading is suspect (after an IMU gap or clipping): the matches then
    /// may fit a wrongly turned track, and the attitude itself may be off.
    fn observe_walk_calib(&mut self, placement: Rigid) {
        if self.heading_suspect {
            return;
        }
        let (Some(c), Some(map)) = (self.walk_calib.as_mut(), self.levels.first()) else {
            return;
        };
        let ic = &self.config.integration;
        let spacing_m = self.config.sequence.spacing_m;
        if let Some(b) = c.observe(&self.closed_sequence, placement, map, ic, spacing_m) {
            let base = self.config.pdr.mag_bias_ut;
            self.closed
                .set_mag_bias([base[0] + b[0], base[1] + b[1], base[2] + b[2]]);
        }
    }

    /// The walk hard-iron bias estimate `[b_x, b_y, b_z]`, µT (body frame), and the part
    /// applied to the closed loop now; `None` when off
    /// ([`IntegrationConfig::walk_calib_sigma_ut`] 0).
    pub fn walk_calib_ut(&self) -> Option<([f64; 3], [f64; 3])> {
        self.walk_calib
            .as_ref()
            .map(|c| (c.estimate_ut(), c.applied_ut()))
    }

    /// Accepted closed-loop matches that updated the walk hard-iron bias, and those its
    /// gate left out ([`IntegrationConfig::walk_calib_gate_chi2`]).
    pub fn walk_calib_observations(&self) -> (u64, u64) {
        self.walk_calib
            .as_ref()
            .map_or((0, 0), |c| (c.observations(), c.gated()))
    }
}

/// Fewest covered points of a sequence whose mean residual updates the walk offset.
const MIN_OFFSET_POINTS: usize = 10;

/// The walk offset of [`IntegrationConfig::walk_offset_sigma_ut`]: one scalar Kalman
/// filter per channel; a channel with no prior stays at zero.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct WalkOffset {
    /// Estimate `[b_h, b_v]`, µT.
    pub(super) value_ut: [f64; 2],
    /// Its variance per channel, µT².
    pub(super) var_ut2: [f64; 2],
    /// Which channels are tracked.
    pub(super) on: [bool; 2],
}

impl WalkOffset {
    /// Zero with the prior `sigma_ut` per channel; `None` when neither is positive (off).
    pub(super) fn new(sigma_ut: [f64; 2]) -> Option<Self> {
        let on = sigma_ut.map(|s| s > 0.0 && s.is_finite());
        (on[0] || on[1]).then_some(Self {
            value_ut: [0.0; 2],
            var_ut2: [0, 1].map(|c| {
                if on[c] {
                    sigma_ut[c] * sigma_ut[c]
                } else {
                    0.0
                }
            }),
            on,
        })
    }

    /// The random walk over `walked_m` metres at `rw_ut_sqrt_m` µT/√m.
    pub(super) fn walk(&mut self, walked_m: f64, rw_ut_sqrt_m: f64) {
        let q = rw_ut_sqrt_m * rw_ut_sqrt_m * walked_m;
        if q.is_finite() && q > 0.0 {
            for c in 0..2 {
                if self.on[c] {
                    self.var_ut2[c] += q;
                }
            }
        }
    }

    /// The estimate shrunk towards zero by `dead_zone_sigmas` of its standard deviation
    /// per channel (zero within them).
    pub(super) fn applied_ut(&self, dead_zone_sigmas: f64) -> [f64; 2] {
        let k = dead_zone_sigmas.max(0.0);
        [0, 1].map(|c| {
            let b = self.value_ut[c];
            let zone = k * self.var_ut2[c].max(0.0).sqrt();
            b.signum() * (b.abs() - zone).max(0.0)
        })
    }

    /// One observation `mean_ut` with standard deviation `sigma_ut` per channel.
    pub(super) fn observe(&mut self, mean_ut: [f64; 2], sigma_ut: f64) {
        let r = sigma_ut * sigma_ut;
        if !(mean_ut.iter().all(|v| v.is_finite()) && r > 0.0 && r.is_finite()) {
            return;
        }
        for (c, y) in mean_ut.into_iter().enumerate() {
            if self.on[c] {
                let k = self.var_ut2[c] / (self.var_ut2[c] + r);
                self.value_ut[c] += k * (y - self.value_ut[c]);
                self.var_ut2[c] *= 1.0 - k;
            }
        }
    }
}

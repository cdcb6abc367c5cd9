//! External fixes and pose resets of [`Pdr`]: position and heading updates and their
//! gates, the shadow covariance's gain, [`Pdr::reset_pose`], and the step-length scale
//! the fixes adapt (`ScaleAdapt`).

use nalgebra::Vector3;

use crate::attitude::roll_pitch_from_specific_force;
use crate::ekf::{CovarianceForm, ATT, BA, POS};
use crate::error::{check_finite, InsPdrError, Result};
use crate::mech::Ins;
use crate::updates;

use super::frames::{turn_axis, AxisCollect, TurnParts};
use super::{Pdr, PdrConfig};

#[cfg(doc)]
use super::chi2_99;
#[cfg(doc)]
use crate::ekf::ErrorEkf;

/// The adaptive gain of the step-length scale (`PdrConfig::step_scale_adapt_block_m`):
/// the current block's summed along-track corrections and path, the previous block's
/// relative misclosure, the gain, and counts of blocks judged and restarts.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct ScaleAdapt {
    pub(super) gain: f64,
    along_m: f64,
    dist_m: f64,
    pub(super) prev: Option<f64>,
    /// Mean square of the blocks' misclosures (the spread rule), `None` until set.
    ms: Option<f64>,
    pub(super) blocks: u64,
    pub(super) restarts: u64,
}

impl ScaleAdapt {
    pub(super) fn new(gain: f64) -> Self {
        Self {
            gain,
            along_m: 0.0,
            dist_m: 0.0,
            prev: None,
            ms: None,
            blocks: 0,
            restarts: 0,
        }
    }

    /// Takes one fix's along-track correction `along_m` over `dist_m` walked since the
    /// previous fix and returns the gain for this fix's scale update (the gain before
    /// the block the fix closes is judged, so a fix never sets its own gain).
    pub(super) fn take(&mut self, cfg: &PdrConfig, along_m: f64, dist_m: f64) -> f64 {
        let restart = cfg.step_scale_adapt_restart_m;
        if restart > 0.0 && dist_m > restart {
            self.gain = self.gain.max(cfg.step_scale_gain);
            self.along_m = 0.0;
            self.dist_m = 0.0;
            self.prev = None;
            self.ms = None;
            self.restarts += 1;
        }
        let gain = self.gain;
        self.along_m += along_m;
        self.dist_m += dist_m;
        if self.dist_m >= cfg.step_scale_adapt_block_m {
            let b = self.along_m / self.dist_m;
            let reference = cfg.step_scale_adapt_spread_ref;
            if reference > 0.0 {
                let ms = self.ms.unwrap_or(reference * reference);
                let ms = ms + (b * b - ms) / cfg.step_scale_adapt_spread_blocks.max(1.0);
                self.ms = Some(ms);
                let [lo, hi] = cfg.step_scale_adapt_gain_limits;
                self.gain = (cfg.step_scale_gain * ms.sqrt() / reference).clamp(lo, hi);
            } else if let Some(p) = self.prev {
                let agree = if b * p > 0.0 {
                    1.0
                } else if b * p < 0.0 {
                    -1.0
                } else {
                    0.0
                };
                let [lo, hi] = cfg.step_scale_adapt_gain_limits;
                let f = (cfg.step_scale_adapt_rate * (agree - cfg.step_scale_adapt_bias)).exp();
                self.gain = (self.gain * f).clamp(lo, hi);
            }
            self.prev = Some(b);
            self.blocks += 1;
            self.along_m = 0.0;
            self.dist_m = 0.0;
        }
        gain
    }
}

impl Pdr {
    /// Updates until the next call take their gate and gain from the shadow covariance
    /// (`Some(true)`), from the covariance (`Some(false)`), or as the PDR's own do
    /// (`None`: [`PdrConfig::heading_noise_shadow_gain`]) ([`ErrorEkf::set_shadow_gain`];
    /// nothing without a shadow or before alignment).
    pub fn set_shadow_gain(&mut self, on: Option<bool>) {
        let own = self.cfg.heading_noise_shadow_gain;
        if let Some((_, ekf)) = self.nav.as_mut() {
            ekf.set_shadow_gain(on.unwrap_or(own));
        }
    }

    /// Runs `f` on this PDR with the updates it makes taking their gate and gain from the
    /// shadow covariance (`on`) or from the covariance, then goes back to the PDR's own
    /// choice ([`Pdr::set_shadow_gain`] `Some(on)`, then `None`).
    pub fn with_shadow_gain<T>(&mut self, on: bool, f: impl FnOnce(&mut Self) -> T) -> T {
        self.set_shadow_gain(Some(on));
        let out = f(self);
        self.set_shadow_gain(None);
        out
    }

    /// [`Pdr::position_mahalanobis2_2d`] against the shadow covariance; `Ok(None)`
    /// without a shadow.
    pub fn position_mahalanobis2_2d_shadow(
        &self,
        pos_m: [f64; 2],
        cov_m2: [[f64; 2]; 2],
    ) -> Result<Option<f64>> {
        let (ins, ekf) = self.nav.as_ref().ok_or(InsPdrError::NotAligned)?;
        updates::position2_mahalanobis2_shadow(ins, ekf, pos_m, cov_m2)
    }

    /// Puts the walker at a known position and heading (e.g. the first ground-truth
    /// point after an alignment phase), keeping roll, pitch, the bias estimates and
    /// their covariance. The velocity turns with the heading; the position and heading
    /// blocks of the covariance restart from [`PdrConfig::initial_sigmas`] with their
    /// cross-covariances cleared; a running heading hold restarts at the new heading, and
    /// the adaptive step sigmas ([`PdrConfig::step_sigma_adapt_strides`]) restart at 1
    /// (unless [`PdrConfig::step_sigma_adapt_keep_on_reset`]).
    /// Before alignment, it changes the start instead.
    pub fn reset_pose(&mut self, pos_n_m: [f64; 3], heading_rad: f64) -> Result<()> {
        check_finite("reset position", &pos_n_m)?;
        check_finite("reset heading", &[heading_rad])?;
        // The given heading is the walking direction's, of the phone's +y until a vote
        // says otherwise (`axis_turn`): the walk before says nothing.
        self.axis_heading_given = true;
        // The step sigmas adapt afresh from the reset (`step_sigma_adapt_strides`) unless
        // kept (`step_sigma_adapt_keep_on_reset`).
        self.step_sigma_adapt.reset(&self.cfg);
        self.pose_resets += 1;
        self.axis_collect = Some(AxisCollect::default());
        self.axis_held = false;
        self.axis_anchor_m = [pos_n_m[0], pos_n_m[1]];
        if let Some(a) = self.axis.take() {
            // In the virtual frame: `U Aᵀ Uᵀ` under an upright frame `U`.
            let back = match self.upright {
                Some(u) => u * a.transpose() * u.transpose(),
                None => a.transpose(),
            };
            self.frame = self.upright;
            if let Some((ins, ekf)) = self.nav.as_mut() {
                let _ = turn_axis(
                    TurnParts {
                        ins,
                        ekf,
                        gravity: &mut self.gravity,
                        static_det: &mut self.static_det,
                    },
                    &back,
                    false,
                );
            }
            self.axis_quarters = 0;
            self.step_acc.reset();
            self.walk_axis.clear_stride();
            self.gait.clear_stride();
            self.last_step_peak_s = None;
            self.stride = (0, 0.0, 0.0);
        }

        let Some((ins, ekf)) = self.nav.as_mut() else {
            self.init.pos_n_m = pos_n_m;
            self.init.heading_rad = heading_rad;
            return Ok(());
        };
        let (mut roll, mut pitch) = ins.roll_pitch_rad();
        let relevel = self.cfg.relevel_on_reset
            && self.gravity.t_last_s - self.gravity.t0_s >= 3.0 * self.cfg.tilt_tracker_tau_s;
        if relevel {
            let g = self.gravity.g_b;
            if let Ok((r, p)) =
                roll_pitch_from_specific_force(&[g.x, g.y, g.z], self.cfg.gravity_m_s2)
            {
                (roll, pitch) = (r, p);
            }
        }
        let dpsi = heading_rad - ins.heading_rad();
        let vel = nalgebra::Rotation3::from_axis_angle(&Vector3::z_axis(), dpsi) * ins.vel_n_m_s();
        let (bg, mut ba) = (ins.bias_gyro_rad_s(), ins.bias_accel_m_s2());
        if relevel {
            // Tilt and horizontal accelerometer bias are estimated together (one hides the
            // other); with a fresh tilt, the old bias estimate is meaningless.
            ba = Vector3::zeros();
        }
        *ins = Ins::new(ins.t_s(), pos_n_m, vel.into(), roll, pitch, heading_rad)?
            .with_gravity(self.cfg.gravity_m_s2)
            .with_biases(bg.into(), ba.into());
        let sig = self.cfg.initial_sigmas;
        let heading_index = ATT.start + 2;
        ekf.modify_each(|p, _| {
            for k in POS.clone().chain(std::iter::once(heading_index)) {
                p.row_mut(k).fill(0.0);
                p.column_mut(k).fill(0.0);
            }
            for k in POS.clone() {
                p[(k, k)] = sig.pos_m * sig.pos_m;
            }
            p[(heading_index, heading_index)] = sig.heading_rad * sig.heading_rad;
            if relevel {
                // Fresh tilt: its errors are the tracker's, uncorrelated with the rest.
                for k in ATT.start..heading_index {
                    p.row_mut(k).fill(0.0);
                    p.column_mut(k).fill(0.0);
                    p[(k, k)] = sig.roll_pitch_rad * sig.roll_pitch_rad;
                }
                for k in BA.clone() {
                    p.row_mut(k).fill(0.0);
                    p.column_mut(k).fill(0.0);
                    p[(k, k)] = sig.accel_bias_m_s2 * sig.accel_bias_m_s2;
                }
            }
        });
        // A new heading: the field direction stored at the stand's start no longer fits.
        self.stand = None;
        self.stand_hold = None;
        self.gap_mag.clear();
        self.stand_mag.clear();
        self.gap_mag_deferred = None;
        self.clip_mag_from = None;
        // The given heading is the walking direction: the misalignment starts afresh.
        self.walk_axis.reset();
        self.step_acc.set_walk_angle_rad(0.0);
        if let Some(run) = self.static_run.as_mut() {
            run.heading_store_rad = heading_rad;
            run.heading_var_store_rad2 = [sig.heading_rad * sig.heading_rad; 2];
        }
        // The turns before a given heading do not count for the stand turn
        // (`stand_turn_sigma_rad`; the IPIN walkers turn the phone before the start).
        let t_s = self
            .nav
            .as_ref()
            .map_or(f64::NEG_INFINITY, |(ins, _)| ins.t_s());
        self.step_turns.clear();
        self.step_turns.push_back((t_s, self.cum_turn_rad));
        self.pending_turn = None;
        Ok(())
    }

    /// Raises the horizontal position standard deviation to at least `sigma_m` per axis
    /// by adding to the diagonal of the position block (the covariance stays positive
    /// semi-definite; correlations with the other states are kept). For an integration
    /// layer that has found the filter over-confident, e.g. when several mutually
    /// consistent fixes all fail its gate.
    pub fn inflate_position_sigma(&mut self, sigma_m: f64) -> Result<()> {
        check_finite("position sigma", &[sigma_m])?;
        let (_, ekf) = self.nav.as_mut().ok_or(InsPdrError::NotAligned)?;
        let target = sigma_m * sigma_m;
        ekf.modify_each(|p, _| {
            for k in POS.start..POS.start + 2 {
                let add = target - p[(k, k)];
                if add > 0.0 {
                    p[(k, k)] += add;
                }
            }
        });
        Ok(())
    }

    /// Squared Mahalanobis distance of a horizontal position fix (χ², 2 dof; compare
    /// with [`chi2_99`]`(2)`).
    pub fn position_mahalanobis2_2d(&self, pos_m: [f64; 2], cov_m2: [[f64; 2]; 2]) -> Result<f64> {
        let (ins, ekf) = self.nav.as_ref().ok_or(InsPdrError::NotAligned)?;
        updates::position2_mahalanobis2(ins, ekf, pos_m, cov_m2)
    }

    /// [`Pdr::position_mahalanobis2_2d`] for a gate that an update may follow: the
    /// covariance propagated to now is kept, and a position or other update before the
    /// next IMU sample uses it instead of propagating again (the same numbers).
    pub fn position_mahalanobis2_2d_keeping(
        &mut self,
        pos_m: [f64; 2],
        cov_m2: [[f64; 2]; 2],
    ) -> Result<f64> {
        let (ins, ekf) = self.nav.as_mut().ok_or(InsPdrError::NotAligned)?;
        updates::position2_mahalanobis2_keeping(ins, ekf, pos_m, cov_m2)
    }

    /// Horizontal position update (eqs. 25-27); returns the innovation's Mahalanobis².
    pub fn update_position_2d(&mut self, pos_m: [f64; 2], cov_m2: [[f64; 2]; 2]) -> Result<f64> {
        self.update_position_2d_in(CovarianceForm::Joseph, pos_m, cov_m2)
    }

    /// [`Pdr::update_position_2d`] with the covariance update in `form`
    /// ([`CovarianceForm::Short`]: `P − K S Kᵀ`, equal to the Joseph form up to rounding,
    /// about a quarter of its cost).
    pub fn update_position_2d_in(
        &mut self,
        form: CovarianceForm,
        pos_m: [f64; 2],
        cov_m2: [[f64; 2]; 2],
    ) -> Result<f64> {
        let (ins, ekf) = self.nav.as_mut().ok_or(InsPdrError::NotAligned)?;
        let o = updates::position2_in(form, ins, ekf, pos_m, cov_m2)?;
        self.after_position_fix(&o.dx);
        Ok(o.mahalanobis2)
    }

    /// A measurement linear in the horizontal position error, gated: misclosure
    /// `z = h(x̂) − z̃ ≈ G δr_xy + n` with `g[i] = [∂h_i/∂x, ∂h_i/∂y]` and covariance
    /// `cov` (e.g. a magnetic map's value at the estimated position minus the measured
    /// feature, with the map's gradient). Returns `Ok(Some(d²))` when applied, `Ok(None)`
    /// when the innovation's Mahalanobis² exceeds `max_mahalanobis2`. Like a position fix
    /// it feeds the step-length scale of [`PdrConfig::step_scale_gain`].
    pub fn update_position_linear_2d(
        &mut self,
        misclosure: [f64; 2],
        g: [[f64; 2]; 2],
        cov: [[f64; 2]; 2],
        max_mahalanobis2: f64,
    ) -> Result<Option<f64>> {
        let form = CovarianceForm::Joseph;
        self.update_position_linear_2d_in(form, misclosure, g, cov, max_mahalanobis2)
    }

    /// [`Pdr::update_position_linear_2d`] with the covariance update in `form`.
    pub fn update_position_linear_2d_in(
        &mut self,
        form: CovarianceForm,
        misclosure: [f64; 2],
        g: [[f64; 2]; 2],
        cov: [[f64; 2]; 2],
        max_mahalanobis2: f64,
    ) -> Result<Option<f64>> {
        let (ins, ekf) = self.nav.as_mut().ok_or(InsPdrError::NotAligned)?;
        let Some(o) =
            updates::position2_linear_in(form, ins, ekf, misclosure, g, cov, max_mahalanobis2)?
        else {
            return Ok(None);
        };
        self.after_position_fix(&o.dx);
        Ok(Some(o.mahalanobis2))
    }

    /// Bookkeeping after a position update that injected `dx`: the step accumulator
    /// absorbs it, and the step-length scale of [`PdrConfig::step_scale_gain`] takes its
    /// along-track part over the distance walked since the previous fix.
    fn after_position_fix(&mut self, dx: &crate::ekf::StateVec) {
        self.step_acc.absorb(dx);
        let mut gain = self.cfg.step_scale_gain;
        if let (true, Some((ins, _))) = (gain > 0.0, self.nav.as_ref()) {
            // The correction is −δr (δr = estimate − truth); along the walking direction
            // (body +y, heading CCW from east) it is positive when the track lagged.
            let h = ins.heading_rad() + self.step_acc.walk_angle_rad();
            let along_m = -(dx[POS.start] * h.cos() + dx[POS.start + 1] * h.sin());
            let mut rel = along_m / self.dist_since_fix_m.max(0.5);
            let bound = self.cfg.step_scale_max_rel;
            if bound > 0.0 {
                rel = rel.clamp(-bound, bound);
            }
            if self.cfg.step_scale_adapt_block_m > 0.0 {
                gain = self
                    .scale_adapt
                    .take(&self.cfg, along_m, self.dist_since_fix_m);
            }
            let forget = self.cfg.step_scale_forget_per_m;
            if forget > 0.0 {
                let keep = (-forget * self.dist_since_fix_m).exp();
                self.step_scale = 1.0 + (self.step_scale - 1.0) * keep;
            }
            let [lo, hi] = self.cfg.step_scale_limits;
            self.step_scale = (self.step_scale * (1.0 + gain * rel)).clamp(lo, hi);
        }
        self.dist_since_fix_m = 0.0;
        // The adaptive step sigmas' windows and floors (`step_sigma_adapt_skip_after_fix`,
        // `step_sigma_adapt_floor_after_gap`).
        let window = self.cfg.step_sigma_adapt_skip_after_fix;
        self.step_sigma_adapt.skip_next(window);
        self.step_sigma_adapt.floor_gap = false;
    }

    /// The adaptive scale gain in use (`PdrConfig::step_scale_adapt_block_m`; the fixed
    /// `step_scale_gain` when that is off) and the number of blocks it has taken.
    pub fn step_scale_adapt_gain(&self) -> (f64, u64) {
        if self.cfg.step_scale_adapt_block_m > 0.0 {
            (self.scale_adapt.gain, self.scale_adapt.blocks)
        } else {
            (self.cfg.step_scale_gain, 0)
        }
    }

    /// The scale on the step-velocity speed (1 unless `PdrConfig::step_scale_gain` > 0
    /// or [`Pdr::scale_steps`] changed it).
    pub fn step_scale(&self) -> f64 {
        self.step_scale
    }

    /// Multiply the scale on the step-velocity speed by `factor` (an external estimate
    /// of the walked distance's scale error), clamped to `PdrConfig::step_scale_limits`;
    /// a factor that is not finite and positive is ignored.
    pub fn scale_steps(&mut self, factor: f64) {
        if factor.is_finite() && factor > 0.0 {
            let [lo, hi] = self.cfg.step_scale_limits;
            self.step_scale = (self.step_scale * factor).clamp(lo, hi);
        }
    }

    /// Horizontal position update only if its Mahalanobis² is at most `max_mahalanobis2`;
    /// returns `Ok(Some(d²))` when applied, `Ok(None)` when gated out.
    pub fn update_position_2d_gated(
        &mut self,
        pos_m: [f64; 2],
        cov_m2: [[f64; 2]; 2],
        max_mahalanobis2: f64,
    ) -> Result<Option<f64>> {
        let (ins, ekf) = self.nav.as_mut().ok_or(InsPdrError::NotAligned)?;
        let Some(o) = updates::position2_gated(ins, ekf, pos_m, cov_m2, max_mahalanobis2)? else {
            return Ok(None);
        };
        self.after_position_fix(&o.dx);
        Ok(Some(o.mahalanobis2))
    }

    /// Heading measurement (an external fix of the walking direction, e.g. the rotation
    /// of a magnetic match): the same design row as the heading hold (eq. 6); returns the
    /// innovation's Mahalanobis².
    pub fn update_heading(&mut self, heading_rad: f64, sigma_rad: f64) -> Result<f64> {
        self.update_heading_in(CovarianceForm::Joseph, heading_rad, sigma_rad)
    }

    /// [`Pdr::update_heading`] with the covariance update in `form`.
    pub fn update_heading_in(
        &mut self,
        form: CovarianceForm,
        heading_rad: f64,
        sigma_rad: f64,
    ) -> Result<f64> {
        check_finite("heading fix", &[heading_rad, sigma_rad])?;
        let (ins, ekf) = self.nav.as_mut().ok_or(InsPdrError::NotAligned)?;
        let o = updates::heading_hold_in(form, ins, ekf, heading_rad, sigma_rad.max(1e-6))?;
        self.step_acc.absorb(&o.dx);
        if let Some(run) = self.static_run.as_mut() {
            run.heading_store_rad = ins.heading_rad();
        }
        Ok(o.mahalanobis2)
    }

    /// 3-D position update (eqs. 25-27), `H = [I 0]`; returns the Mahalanobis².
    pub fn update_position_3d(&mut self, pos_m: [f64; 3], cov_m2: [[f64; 3]; 3]) -> Result<f64> {
        let (ins, ekf) = self.nav.as_mut().ok_or(InsPdrError::NotAligned)?;
        let o = updates::position3(ins, ekf, pos_m, cov_m2)?;
        self.step_acc.absorb(&o.dx);
        Ok(o.mahalanobis2)
    }
}

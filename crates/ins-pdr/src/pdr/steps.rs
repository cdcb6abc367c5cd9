//! Steps in [`Pdr`]: suppressed or accepted, summed into strides, and the stride's step
//! velocity update (eqs. 7-9; [`PdrConfig::steps_per_update`] steps a stride).

use crate::detect::DetectedStep;
use crate::error::{InsPdrError, Result};
use crate::updates;

use super::covariance::add_capped_heading_noise;
use super::outputs::StepOutput;
use super::{Pdr, PdrConfig};

/// The adaptive step sigmas' state ([`PdrConfig::step_sigma_adapt_strides`]): per axis
/// (forward, lateral) the running mean of `(ν² − H P Hᵀ) / σ²` (1 at the start) and the
/// updates counted; the stride updates still to leave uncounted after an event
/// ([`PdrConfig::step_sigma_adapt_skip_after_gap`] and its siblings); the last update's
/// sample and filter share per axis, for diagnostics; whether a gap's floor holds
/// ([`PdrConfig::step_sigma_adapt_floor_after_gap`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct StepSigmaAdapt {
    pub(super) ratio: [f64; 2],
    pub(super) counted: [u64; 2],
    pub(super) skip: u32,
    pub(super) floor_gap: bool,
    pub(super) last: StepSigmaSample,
}

/// The last stride update seen by the adaptive step sigmas ([`Pdr::step_sigma_last`]).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct StepSigmaSample {
    /// Per axis (forward, lateral) `(ν² − H P Hᵀ) / σ²` (σ the configured sigma).
    pub sample: [f64; 2],
    /// Per axis the filter's share `H P Hᵀ / σ²`.
    pub filter_share: [f64; 2],
    /// Per axis whether the sample entered the mean.
    pub counted: [bool; 2],
    /// The weight it had (`1 / N` or `min(1, d / M)`).
    pub weight: f64,
}

impl Default for StepSigmaAdapt {
    fn default() -> Self {
        Self {
            ratio: [1.0; 2],
            counted: [0; 2],
            skip: 0,
            floor_gap: false,
            last: StepSigmaSample::default(),
        }
    }
}

/// The adaptive step sigmas' samples `(ν² − H P Hᵀ) / σ²` summed per axis over the whole
/// walk, with their count ([`Pdr::step_sigma_ratio_sums`]).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub(super) struct StepSigmaWalk {
    pub(super) sum: [f64; 2],
    pub(super) counted: [u64; 2],
}

impl PdrConfig {
    /// Whether the adaptive step sigmas run ([`PdrConfig::step_sigma_adapt_strides`] or
    /// [`PdrConfig::step_sigma_adapt_memory_m`] above 0).
    pub fn step_sigma_adapt_on(&self) -> bool {
        self.step_sigma_adapt_strides > 0.0 || self.step_sigma_adapt_memory_m > 0.0
    }
}

impl StepSigmaAdapt {
    /// The factors on the forward and lateral sigmas: the square roots of the variance
    /// ratios within their limits (1 when off).
    pub(super) fn factors(&self, cfg: &PdrConfig) -> [f64; 2] {
        if !cfg.step_sigma_adapt_on() {
            return [1.0; 2];
        }
        let limits = [
            cfg.step_sigma_adapt_limits,
            cfg.step_sigma_adapt_lateral_limits,
        ];
        [0, 1].map(|k| {
            let [lo, hi] = limits[k];
            self.ratio[k].max(0.0).sqrt().clamp(lo, hi)
        })
    }

    /// An event after which the next `strides` stride updates are not counted (a longer
    /// window already running is kept).
    pub(super) fn skip_next(&mut self, strides: u32) {
        self.skip = self.skip.max(strides);
    }

    /// A reset ([`Pdr::reset_pose`]): the estimate restarts at 1 unless
    /// [`PdrConfig::step_sigma_adapt_keep_on_reset`], and the reset's window starts.
    pub(super) fn reset(&mut self, cfg: &PdrConfig) {
        if !cfg.step_sigma_adapt_keep_on_reset {
            *self = Self::default();
        }
        self.skip_next(cfg.step_sigma_adapt_skip_after_reset);
    }

    /// Takes one update's moments (`None`: the update is not counted, a clipped stride or
    /// an outlier): `lateral` whether the lateral axis counts, `stride_m` the stride's
    /// length. Returns the samples counted per axis.
    pub(super) fn take(
        &mut self,
        cfg: &PdrConfig,
        moments: Option<&[updates::StepAxisMoment; 2]>,
        lateral: bool,
        stride_m: f64,
    ) -> [Option<f64>; 2] {
        let in_window = self.skip > 0;
        self.skip = self.skip.saturating_sub(1);
        let Some(moments) = moments else {
            self.last = StepSigmaSample::default();
            return [None; 2];
        };
        let sigma = [cfg.step_sigmas.forward_m_s, cfg.step_sigmas.lateral_m_s];
        let w = if cfg.step_sigma_adapt_memory_m > 0.0 {
            (stride_m.max(0.0) / cfg.step_sigma_adapt_memory_m).min(1.0)
        } else {
            1.0 / cfg.step_sigma_adapt_strides.max(1.0)
        };
        let share_max = cfg.step_sigma_adapt_max_filter_share;
        let mut last = StepSigmaSample {
            weight: w,
            ..Default::default()
        };
        let mut taken = [None; 2];
        for k in 0..2 {
            let m = &moments[k];
            let s2 = sigma[k] * sigma[k];
            let sample = (m.innovation2 - m.filter_var) / s2;
            let share = m.filter_var / s2;
            last.sample[k] = sample;
            last.filter_share[k] = share;
            if (k == 1 && !lateral) || in_window || (share_max > 0.0 && share > share_max) {
                continue;
            }
            if sample.is_finite() {
                self.ratio[k] += w * (sample - self.ratio[k]);
                self.counted[k] += 1;
                last.counted[k] = true;
                taken[k] = Some(sample);
            }
        }
        self.last = last;
        taken
    }
}

impl Pdr {
    /// The adaptive factors on the forward and lateral step sigmas in use and the step
    /// updates counted per axis ([`PdrConfig::step_sigma_adapt_strides`]; `[1, 1]` when
    /// off).
    pub fn step_sigma_factors(&self) -> ([f64; 2], [u64; 2]) {
        (
            self.step_sigma_factors_in_use(),
            self.step_sigma_adapt.counted,
        )
    }

    /// The samples `(ν² − H P Hᵀ) / σ²` of the adaptive step sigmas
    /// ([`PdrConfig::step_sigma_adapt_strides`]) summed per axis (forward, lateral) over
    /// the whole walk, pose resets included, and their count: `sum / count` is the
    /// walk's mean ratio of the innovations' noise to the configured variance (1 when
    /// the configured sigma is right). Zero when the adaptation is off. Limits of `[1, 1]`
    /// on both axes collect them without changing any update.
    pub fn step_sigma_ratio_sums(&self) -> ([f64; 2], [u64; 2]) {
        (self.step_sigma_walk.sum, self.step_sigma_walk.counted)
    }

    /// The factors the next update uses: the adapted ones, at least 1 while a floor holds
    /// ([`PdrConfig::step_sigma_adapt_floor_after_m`],
    /// [`PdrConfig::step_sigma_adapt_floor_after_gap`]).
    fn step_sigma_factors_in_use(&self) -> [f64; 2] {
        let cfg = &self.cfg;
        let f = self.step_sigma_adapt.factors(cfg);
        let far = cfg.step_sigma_adapt_floor_after_m > 0.0
            && self.dist_since_fix_m > cfg.step_sigma_adapt_floor_after_m;
        if far || self.step_sigma_adapt.floor_gap {
            f.map(|x| x.max(1.0))
        } else {
            f
        }
    }

    /// The last stride update as the adaptive step sigmas saw it (samples, filter shares,
    /// whether counted; all zero before the first or after an uncounted one), for
    /// diagnostics.
    pub fn step_sigma_last(&self) -> StepSigmaSample {
        self.step_sigma_adapt.last
    }

    /// Drops every step whose peak falls in `[t0_s, t1_s]` as if the detector had missed
    /// it (the paper's step-detection-failure experiment). May be called any number of
    /// times; intervals accumulate.
    pub fn suppress_steps(&mut self, t0_s: f64, t1_s: f64) {
        self.suppress.push((t0_s, t1_s));
    }

    /// Enables or disables step-velocity updates (steps are still reported).
    pub fn set_step_updates(&mut self, enabled: bool) {
        self.step_updates = enabled;
    }

    /// An accepted step `st` (`clipping`: the stride has clipped samples): the stand it
    /// ends, the stride it adds to and, at the stride's end, its update.
    pub(super) fn accept_step(&mut self, st: &DetectedStep, clipping: bool) -> Result<StepOutput> {
        self.steps_accepted += 1;
        self.stand_hold = None;
        self.end_stand(st)?;
        let cfg = &self.cfg;
        let Some((ins, _)) = self.nav.as_ref() else {
            return Err(InsPdrError::NotAligned);
        };
        let interval = self
            .last_step_peak_s
            .map(|t| st.t_peak_s - t)
            .filter(|dt| *dt > 0.0 && *dt <= cfg.step.max_interval_s);
        let mut d2 = None;
        match interval {
            // First step of a walk (or after a gap): start a new stride.
            None => {
                self.stride = (0, 0.0, 0.0);
                self.step_acc.reset();
                self.walk_axis.clear_stride();
                self.gait.clear_stride();
                self.axis_first_stride = true;
                if cfg.axis_turn {
                    let p = ins.pos_n_m();
                    self.axis_anchor_m = [p.x, p.y];
                }
                self.stride_clipped = self.accel_clip.is_some() || self.gyro_clip.is_some();
            }
            Some(dt_step) => {
                self.stride.0 += 1;
                self.stride.1 += st.length_m;
                self.stride.2 += dt_step;
                if self.stride.0 >= cfg.steps_per_update.max(1) {
                    d2 = self.end_stride(clipping)?;
                }
            }
        }
        self.last_step_peak_s = Some(st.t_peak_s);
        self.last_constraint_s = self.last_constraint_s.max(st.t_peak_s);
        Ok(StepOutput {
            t_s: st.t_peak_s,
            length_m: st.length_m,
            amplitude_m_s2: st.amplitude_m_s2,
            interval_s: interval,
            update_mahalanobis2: d2,
        })
    }

    /// The end of a stride: the walking axis's vote ([`PdrConfig::axis_turn`]), the step
    /// velocity update (eqs. 7-9) and the tilt update after it, a stand turn's delayed
    /// variance ([`PdrConfig::stand_turn_delay_strides`]), and a new stride; returns the
    /// update's Mahalanobis² when one ran.
    fn end_stride(&mut self, clipping: bool) -> Result<Option<f64>> {
        let first_stride = std::mem::take(&mut self.axis_first_stride);
        let mut turned = false;
        if self.step_updates && self.step_acc.duration_s() > 0.0 {
            let speed = self.step_scale * self.stride.1 / self.stride.2;
            self.last_step_speed_m_s = Some(speed);
        }
        if self.cfg.axis_turn {
            turned = self.vote_axis(first_stride, clipping)?;
        }
        let mut d2 = None;
        let in_use = self.step_sigma_factors_in_use();
        let cfg = &self.cfg;
        let Some((ins, ekf)) = self.nav.as_mut() else {
            return Err(InsPdrError::NotAligned);
        };
        if !turned && self.step_updates && self.step_acc.duration_s() > 0.0 {
            let speed = self.step_scale * self.stride.1 / self.stride.2;
            // The stride's walking axis is summed before the update (it is the stride's
            // own), and the update teaches no attitude until the axis is settled after a
            // stand.
            let mut axis_unsettled = false;
            if cfg.walk_axis.enabled && !clipping {
                self.walk_axis.end_stride(self.stride.0);
                self.step_acc
                    .set_walk_angle_rad(self.walk_axis.misalignment_rad());
                axis_unsettled = !self.walk_axis.settled();
            }
            let update = if clipping {
                updates::step_velocity_only
            } else {
                updates::step_velocity_robust
            };
            let mut sigmas = cfg.step_sigmas;
            let adapt = cfg.step_sigma_adapt_on();
            if adapt {
                let [ff, fl] = in_use;
                sigmas.forward_m_s *= ff;
                sigmas.lateral_m_s *= fl;
            }
            if axis_unsettled {
                sigmas.lateral_m_s = sigmas
                    .lateral_m_s
                    .max(cfg.walk_axis.unsettled_lateral_sigma_m_s);
            }
            let steps_gain = cfg.heading_noise_shadow_gain_steps;
            if let Some(g) = steps_gain {
                ekf.set_shadow_gain(g);
            }
            // The innovation's moments before the update, for the next updates' sigmas.
            let moments = if adapt && !clipping {
                Some(updates::step_velocity_axis_moments(
                    ekf,
                    &self.step_acc,
                    speed,
                    &sigmas,
                )?)
            } else {
                None
            };
            let done = update(
                ins,
                ekf,
                &self.step_acc,
                speed,
                &sigmas,
                cfg.step_gate_mahalanobis2,
            );
            if steps_gain.is_some() {
                ekf.set_shadow_gain(cfg.heading_noise_shadow_gain);
            }
            let (_, m2) = done?;
            d2 = Some(m2);
            if adapt {
                let m = moments.filter(|_| m2 <= cfg.step_gate_mahalanobis2);
                let stride_m = self.step_scale * self.stride.1;
                let taken = self
                    .step_sigma_adapt
                    .take(cfg, m.as_ref(), !axis_unsettled, stride_m);
                for (k, sample) in taken.into_iter().enumerate() {
                    if let Some(v) = sample {
                        self.step_sigma_walk.sum[k] += v;
                        self.step_sigma_walk.counted[k] += 1;
                    }
                }
            }
            if !clipping && self.gravity.t_last_s - self.gravity.t0_s >= self.cfg.tilt_tracker_tau_s
            {
                let o = updates::tilt(ins, ekf, &self.gravity.g_b, cfg.tilt_sigma_rad)?;
                self.step_acc.absorb(&o.dx);
            }
        }
        if let Some((sigma, left)) = self.pending_turn {
            if left <= 1 {
                self.pending_turn = None;
                ekf.flush();
                let v = ins.vel_n_m_s();
                add_capped_heading_noise(ins, ekf, &v, sigma, 0.0, -1.0);
            } else {
                self.pending_turn = Some((sigma, left - 1));
            }
        }
        self.stride = (0, 0.0, 0.0);
        self.step_acc.reset();
        self.walk_axis.clear_stride();
        self.gait.clear_stride();
        self.stride_clipped = false;
        if cfg.axis_turn {
            let p = ins.pos_n_m();
            self.axis_anchor_m = [p.x, p.y];
        }
        Ok(d2)
    }
}

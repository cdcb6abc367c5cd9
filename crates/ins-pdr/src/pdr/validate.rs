//! [`PdrConfig::validate`]: the checks of every setting that [`Pdr::new`] runs.

use crate::error::{check_finite, InsPdrError, Result};
use crate::updates::StepFrame;

use super::PdrConfig;

#[cfg(doc)]
use super::Pdr;

impl PdrConfig {
    /// Checks that every sigma, rate, interval and window is finite and positive (the
    /// Weinberg K and gravity too). [`Pdr::new`] calls it.
    pub fn validate(&self) -> Result<()> {
        let n = &self.noise;
        let i = &self.initial_sigmas;
        let st = &self.static_detector;
        let sp = &self.step;
        let ss = &self.step_sigmas;
        let positive = [
            ("noise.gyro_noise_rad_s_sqrt_hz", n.gyro_noise_rad_s_sqrt_hz),
            ("noise.accel_noise_m_s2_sqrt_hz", n.accel_noise_m_s2_sqrt_hz),
            (
                "noise.gyro_bias_rw_rad_s_sqrt_s",
                n.gyro_bias_rw_rad_s_sqrt_s,
            ),
            (
                "noise.accel_bias_rw_m_s2_sqrt_s",
                n.accel_bias_rw_m_s2_sqrt_s,
            ),
            ("initial_sigmas.pos_m", i.pos_m),
            ("initial_sigmas.vel_m_s", i.vel_m_s),
            ("initial_sigmas.roll_pitch_rad", i.roll_pitch_rad),
            ("initial_sigmas.heading_rad", i.heading_rad),
            ("initial_sigmas.gyro_bias_rad_s", i.gyro_bias_rad_s),
            ("initial_sigmas.accel_bias_m_s2", i.accel_bias_m_s2),
            ("static_detector.window_s", st.window_s),
            ("static_detector.gyro_sigma_rad_s", st.gyro_sigma_rad_s),
            ("static_detector.accel_sigma_m_s2", st.accel_sigma_m_s2),
            ("static_detector.threshold", st.threshold),
            ("static_detector.gravity_m_s2", st.gravity_m_s2),
            ("step.lowpass_hz", sp.lowpass_hz),
            ("step.min_interval_s", sp.min_interval_s),
            ("step.max_interval_s", sp.max_interval_s),
            ("step.weinberg_k", sp.weinberg_k),
            ("step.gravity_m_s2", sp.gravity_m_s2),
            ("step_sigmas.forward_m_s", ss.forward_m_s),
            ("step_sigmas.lateral_m_s", ss.lateral_m_s),
            ("step_sigmas.vertical_m_s", ss.vertical_m_s),
            ("zupt_sigma_m_s", self.zupt_sigma_m_s),
            ("heading_hold_sigma_rad", self.heading_hold_sigma_rad),
            (
                "heading_hold_max_rate_rad_s",
                self.heading_hold_max_rate_rad_s,
            ),
            ("zero_rate_sigma_rad_s", self.zero_rate_sigma_rad_s),
            ("gravity_m_s2", self.gravity_m_s2),
            ("step_gate_mahalanobis2", self.step_gate_mahalanobis2),
            ("no_step_timeout_s", self.no_step_timeout_s),
            ("no_step_sigma_m_s", self.no_step_sigma_m_s),
            ("tilt_tracker_tau_s", self.tilt_tracker_tau_s),
            ("tilt_sigma_rad", self.tilt_sigma_rad),
            ("no_step_update_interval_s", self.no_step_update_interval_s),
            ("max_imu_gap_s", self.max_imu_gap_s),
            (
                "mag_heading_hold_interval_s",
                self.mag_heading_hold_interval_s,
            ),
            ("mag_heading_hold_radius_m", self.mag_heading_hold_radius_m),
            ("gap_speed_sigma_m_s", self.gap_speed_sigma_m_s),
            ("gap_turn_rate_sigma_rad_s", self.gap_turn_rate_sigma_rad_s),
            ("gap_mag_turn.window_s", self.gap_mag_turn.window_s),
            ("gap_mag_turn.sigma_rad", self.gap_mag_turn.sigma_rad),
            ("stand_mag.window_s", self.stand_mag.window_s),
            ("stand_mag.sigma_rad", self.stand_mag.sigma_rad),
            (
                "stand_mag.max_correction_rad",
                self.stand_mag.max_correction_rad,
            ),
            (
                "stand_mag.max_field_change_ut",
                self.stand_mag.max_field_change_ut,
            ),
            ("fault_tilt_sigma_rad", self.fault_tilt_sigma_rad),
            ("clip_min_accel_m_s2", self.clip_min_accel_m_s2),
            ("clip_min_gyro_rad_s", self.clip_min_gyro_rad_s),
            ("clip_clear_s", self.clip_clear_s),
            ("gyro_clip_tilt_sigma_rad", self.gyro_clip_tilt_sigma_rad),
            ("turn_zupt_sigma_m_s", self.turn_zupt_sigma_m_s),
            ("axis_turn_max_off_deg", self.axis_turn_max_off_deg),
            ("walk_axis.memory_strides", self.walk_axis.memory_strides),
            (
                "step_scale_adapt_spread_blocks",
                self.step_scale_adapt_spread_blocks,
            ),
            ("walk_axis.min_axis_ratio", self.walk_axis.min_axis_ratio),
            (
                "walk_axis.max_misalignment_rad",
                self.walk_axis.max_misalignment_rad,
            ),
        ];
        for (name, v) in positive {
            if !(v.is_finite() && v > 0.0) {
                return Err(InsPdrError::InvalidInput(format!(
                    "config {name} = {v} must be finite and positive"
                )));
            }
        }
        if let Some(v) = self.zero_rate_gate_mahalanobis2 {
            if !(v.is_finite() && v > 0.0) {
                return Err(InsPdrError::InvalidInput(format!(
                    "config zero_rate_gate_mahalanobis2 = {v} must be finite and positive"
                )));
            }
        }
        for (name, v) in [
            ("gap_field_continuity_ut", self.gap_field_continuity_ut),
            ("gap_accel_continuity_m_s2", self.gap_accel_continuity_m_s2),
        ] {
            if v.is_some_and(|v| !(v.is_finite() && v >= 0.0)) {
                return Err(InsPdrError::InvalidInput(format!(
                    "config {name} = {v:?} must be finite and non-negative"
                )));
            }
        }
        let non_negative = [
            ("gap_continuity_min_s", self.gap_continuity_min_s),
            ("zero_rate_min_run_s", self.zero_rate_min_run_s),
            (
                "zero_rate_early_max_rate_rad_s",
                self.zero_rate_early_max_rate_rad_s,
            ),
            ("step.min_peak_m_s2", sp.min_peak_m_s2),
            ("step.min_amplitude_m_s2", sp.min_amplitude_m_s2),
            ("static_update_interval_s", self.static_update_interval_s),
            ("align_window_s", self.align_window_s),
            ("mag_max_extrapolation_s", self.mag_max_extrapolation_s),
            ("cov_interval_s", self.cov_interval_s),
            ("step_scale_gain", self.step_scale_gain),
            ("turn_zupt_threshold", self.turn_zupt_threshold),
            ("axis_turn_min_lead", self.axis_turn_min_lead),
            ("axis_turn_min_coherence", self.axis_turn_min_coherence),
            ("turn_zupt_after_s", self.turn_zupt_after_s),
            ("step_scale_forget_per_m", self.step_scale_forget_per_m),
            (
                "gap_mag_turn.sigma_rad_per_m",
                self.gap_mag_turn.sigma_rad_per_m,
            ),
            ("stand_mag.settle_s", self.stand_mag.settle_s),
            ("stand_mag.end_guard_s", self.stand_mag.end_guard_s),
            (
                "stand_mag.gyro_sigma_rad_s",
                self.stand_mag.gyro_sigma_rad_s,
            ),
            ("stand_mag.min_stand_s", self.stand_mag.min_stand_s),
            (
                "stand_mag.turn_reference_max_change_ut",
                self.stand_mag.turn_reference_max_change_ut,
            ),
            (
                "stand_mag.turn_reference_s",
                self.stand_mag.turn_reference_s.unwrap_or(0.0),
            ),
            ("step_scale_max_rel", self.step_scale_max_rel),
            ("step_scale_adapt_block_m", self.step_scale_adapt_block_m),
            ("step_scale_adapt_rate", self.step_scale_adapt_rate),
            (
                "step_scale_adapt_restart_m",
                self.step_scale_adapt_restart_m,
            ),
            (
                "step_scale_adapt_spread_ref",
                self.step_scale_adapt_spread_ref,
            ),
            (
                "mag_heading_hold_sigma_rad",
                self.mag_heading_hold_sigma_rad,
            ),
            ("mag_heading_hold_settle_s", self.mag_heading_hold_settle_s),
            (
                "mag_heading_hold_min_horizontal_ut",
                self.mag_heading_hold_min_horizontal_ut,
            ),
            ("pos_noise_m_per_sqrt_m", self.pos_noise_m_per_sqrt_m),
            (
                "heading_noise_rad_per_sqrt_m",
                self.heading_noise_rad_per_sqrt_m,
            ),
            (
                "heading_noise_max_sigma_rad",
                self.heading_noise_max_sigma_rad,
            ),
            (
                "heading_noise_rad_per_sqrt_rad",
                self.heading_noise_rad_per_sqrt_rad,
            ),
            (
                "heading_noise_shadow_max_sigma_rad",
                self.heading_noise_shadow_max_sigma_rad,
            ),
            ("stand_turn_sigma_rad", self.stand_turn_sigma_rad),
            ("stand_turn_sigma_per_rad", self.stand_turn_sigma_per_rad),
            (
                "stand_turn_sigma_per_sqrt_s",
                self.stand_turn_sigma_per_sqrt_s,
            ),
            ("stand_turn_min_s", self.stand_turn_min_s),
            ("stand_turn_min_rad", self.stand_turn_min_rad),
            ("stand_turn_window_s", self.stand_turn_window_s),
            ("stand_bias_sigma_rad_s", self.stand_bias_sigma_rad_s),
            ("stand_hold_turn_rad", self.stand_hold_turn_rad),
            ("stand_bias_min_s", self.stand_bias_min_s),
            ("stand_bias_skip_s", self.stand_bias_skip_s),
            ("stand_bias_max_rate_rad_s", self.stand_bias_max_rate_rad_s),
            ("walk_axis.restart_after_s", self.walk_axis.restart_after_s),
            (
                "walk_axis.unsettled_lateral_sigma_m_s",
                self.walk_axis.unsettled_lateral_sigma_m_s,
            ),
        ];
        for (name, v) in non_negative {
            if !(v.is_finite() && v >= 0.0) {
                return Err(InsPdrError::InvalidInput(format!(
                    "config {name} = {v} must be finite and non-negative"
                )));
            }
        }
        check_finite("config mag_bias_ut", &self.mag_bias_ut)?;
        let [lo, hi] = self.step_scale_limits;
        if !(lo.is_finite() && hi.is_finite() && lo > 0.0 && lo <= 1.0 && hi >= 1.0) {
            return Err(InsPdrError::InvalidInput(format!(
                "config step_scale_limits = [{lo}, {hi}] must bracket 1 and be positive"
            )));
        }
        let [glo, ghi] = self.step_scale_adapt_gain_limits;
        if !(glo.is_finite() && ghi.is_finite() && glo >= 0.0 && glo <= ghi) {
            return Err(InsPdrError::InvalidInput(format!(
                "config step_scale_adapt_gain_limits = [{glo}, {ghi}] must be finite, \
                 non-negative and ordered"
            )));
        }
        let n_adapt = self.step_sigma_adapt_strides;
        if !(n_adapt.is_finite() && (n_adapt == 0.0 || n_adapt >= 1.0)) {
            return Err(InsPdrError::InvalidInput(format!(
                "config step_sigma_adapt_strides = {n_adapt} must be 0 (off) or at least 1"
            )));
        }
        for (name, v) in [
            ("step_sigma_adapt_memory_m", self.step_sigma_adapt_memory_m),
            (
                "step_sigma_adapt_max_filter_share",
                self.step_sigma_adapt_max_filter_share,
            ),
            (
                "step_sigma_adapt_floor_after_m",
                self.step_sigma_adapt_floor_after_m,
            ),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(InsPdrError::InvalidInput(format!(
                    "config {name} = {v} must be finite and non-negative (0 = off)"
                )));
            }
        }
        for (name, [flo, fhi]) in [
            ("step_sigma_adapt_limits", self.step_sigma_adapt_limits),
            (
                "step_sigma_adapt_lateral_limits",
                self.step_sigma_adapt_lateral_limits,
            ),
        ] {
            if !(flo.is_finite() && fhi.is_finite() && flo > 0.0 && flo <= 1.0 && fhi >= 1.0) {
                return Err(InsPdrError::InvalidInput(format!(
                    "config {name} = [{flo}, {fhi}] must be finite, positive and hold 1 \
                     (lower ≤ 1 ≤ upper)"
                )));
            }
        }
        if !self.step_scale_adapt_bias.is_finite() {
            return Err(InsPdrError::InvalidInput(
                "config step_scale_adapt_bias must be finite".into(),
            ));
        }
        if self.axis_turn_strides == 0 {
            return Err(InsPdrError::InvalidInput(
                "config axis_turn_strides must be at least 1".into(),
            ));
        }
        if self.steps_per_update == 0 {
            return Err(InsPdrError::InvalidInput(
                "config steps_per_update must be at least 1".into(),
            ));
        }
        if let StepFrame::Body { forward_b } = self.step_frame {
            check_finite("config step_frame forward axis", &forward_b)?;
            if forward_b.iter().map(|v| v * v).sum::<f64>() < 1e-12 {
                return Err(InsPdrError::InvalidInput(
                    "config step_frame forward axis is zero".into(),
                ));
            }
        }
        for (name, d) in [
            ("upright_frame_pitch_deg", self.upright_frame_pitch_deg),
            ("upright_frame_release_deg", self.upright_frame_release_deg),
        ] {
            if let Some(d) = d {
                if !(d.is_finite() && d > 0.0 && d < 90.0) {
                    return Err(InsPdrError::InvalidInput(format!(
                        "config {name} = {d} must be in (0, 90)"
                    )));
                }
            }
        }
        if self.axis_turn_max_off_deg >= 45.0 {
            return Err(InsPdrError::InvalidInput(format!(
                "config axis_turn_max_off_deg = {} must be below 45",
                self.axis_turn_max_off_deg
            )));
        }
        if !(self.upright_frame_tau_s.is_finite() && self.upright_frame_tau_s >= 0.0) {
            return Err(InsPdrError::InvalidInput(format!(
                "config upright_frame_tau_s = {} must be finite and not negative",
                self.upright_frame_tau_s
            )));
        }
        Ok(())
    }
}

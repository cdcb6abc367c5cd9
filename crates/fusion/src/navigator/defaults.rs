//! The defaults of [`IntegrationConfig`] (the paper's values where it has one) and its
//! range checks ([`IntegrationConfig::validate`]).

use ins_pdr::chi2_99;

use super::{AxisHoldCount, IntegrationConfig};
use crate::FusionError;

#[cfg(doc)]
use super::Navigator;

impl Default for IntegrationConfig {
    fn default() -> Self {
        Self {
            pyramid_levels: 3,
            gate_mahalanobis2: chi2_99(2).unwrap_or(9.21),
            match_sigma_floor_m: 0.3,
            match_cov_scale: 4.0,
            match_cov_shape_gamma: 0.0,
            match_cov_shape_max_ratio: 4.0,
            match_cov_shape_in_gate: false,
            scale_chain_baseline_m: 0.0,
            scale_chain_rw_per_sqrt_m: 0.005,
            scale_chain_init_sigma: 0.03,
            scale_chain_cov_scale: 25.0,
            scale_chain_floor_m: 0.1,
            scale_chain_max_rel: 0.15,
            scale_chain_min_straightness: 0.5,
            prior_sigma_floor_m: 1.0,
            gate_floor_m: 0.0,
            gate_growth_per_m: 0.0,
            gate_growth_max_m: 2.0,
            gate_growth_sharp: false,
            gate_growth_agree: 1,
            heading_updates: true,
            match_scale_gain: 0.0,
            heading_sigma_floor_deg: 5.0,
            output_fix_share: 0.5,
            output_fix_hold_m: 2.0,
            prior_growth_per_m: 0.1,
            prior_growth_max_m: 2.0,
            gate_recovery_matches: 4,
            gate_recovery_agree_m: 1.0,
            reacquire_after_rejections: 10,
            reacquire_step_deg: 15.0,
            reacquire_span_deg: 90.0,
            reacquire_every: 4,
            reacquire_every_after: 5,
            reacquire_ratio: 1.5,
            reacquire_confirmations: 2,
            suspect_confirm_m: 2.0,
            suspect_confirm_span_m: 0.0,
            suspect_confirm_run: false,
            suspect_confirm_start_only: false,
            suspect_confirm_span_gap_m: None,
            reacquire_confirm_span_m: 3.5,
            reacquire_confirm_agree_m: 0.0,
            reacquire_gap_sigmas: 3.0,
            reacquire_mag_gap_sigmas: 3.0,
            reacquire_confirm_span_narrow_m: None,
            reacquire_confirm_span_narrow_turn_deg: 0.0,
            fault_check_m: 7.0,
            fault_check_min_m: 2.0,
            fault_check_ratio: 0.7,
            fault_check_hold: true,
            fault_check_hold_reacquired_only: true,
            fault_check_ban_m: 0.0,
            fault_check_max_mse_ut2: None,
            fault_check_pivot: false,
            reacquire_after_fault: 2,
            init_position_sigma_m: 1.0,
            init_heading_sigma_deg: 10.0,
            open_loop_gate: true,
            open_prior_growth_per_m: 0.1,
            open_gate_recovery_matches: 2,
            walk_offset_sigma_ut: [0.0; 2],
            walk_offset_rw_ut_sqrt_m: 0.2,
            walk_offset_obs_sigma_ut: 1.0,
            walk_offset_dead_zone_sigmas: 0.0,
            walk_calib_sigma_ut: 0.0,
            walk_calib_rw_ut_sqrt_m: 0.05,
            walk_calib_obs_sigma_ut: 1.0,
            walk_calib_corr_m: 1.0,
            walk_calib_max_ut: 5.0,
            walk_calib_dead_zone_sigmas: 0.0,
            walk_calib_gate_chi2: 11.34,
            restart_after_stand_s: 10.0,
            open_loop: true,
            tracking_after_accepted: 0,
            tracking_step_tolerance_m: 0.0,
            tracking_step_tolerance_rad: 0.0,
            coverage_sigma: 1.0,
            coverage_min_m: 0.5,
            coverage_radius_m: 5.0,
            coverage_release_after: 0,
            coverage_max_jump_m: 8.0,
            coverage_jump_follow: false,
            axis_hold_sigma_deg: 5.0,
            axis_hold_capture_deg: 25.0,
            axis_hold_steps: 5,
            axis_hold_straight_deg: 5.0,
            axis_hold_count: AxisHoldCount::Step,
            shadow_prior: false,
            shadow_gate: false,
            shadow_field: false,
            shadow_gain_coverage: false,
            shadow_gain_axis_hold: false,
            shadow_gain_field: false,
            shadow_gain_fix: false,
            axis_hold_after_m: 0.0,
            axis_hold_min_strength: 0.3,
            axis_hold_max_width_m: 6.0,
            axis_hold_gap_m: 0.0,
            axis_hold_min_along_m: 0.0,
            axis_hold_on_cover: false,
            axis_deg: None,
            axis_local_radius_m: 5.0,
            axis_local_agree_deg: 10.0,
            axis_local_own_strength: 0.6,
            field_sigma_ut: 2.0,
            field_after_accepted: 3,
            field_first_after_accepted: 0,
            field_max_sigma_m: 0.5,
            field_every_points: 2,
            field_gate_mahalanobis2: chi2_99(2).unwrap_or(9.21),
            field_match_every: 1,
            field_match_max_correction_m: 0.05,
            field_update_at_flush: false,
            short_form_updates: false,
            tracking_retries_after_rejection: 0,
            tracking_max_correction_m: 0.0,
            reach_back_after: 1,
            reach_back_radius_m: 8.0,
            reach_back_margin_m: 1.0,
            reach_back_span_deg: 30.0,
            reach_back_min_m: 0.0,
            reach_back_confirm_span_m: 7.0,
            closed_loop_stand_turn_sigma_rad: Some(5f64.to_radians()),
            suspect_after_clip_turn: false,
            poor_fit_consensus: 2,
            suspect_significance_exponent: Some(1.0),
            suspect_after_m: None,
            suspect_covered_trials: None,
            poor_fit_min_explained: 0.5,
            poor_fit_consensus_recovers: false,
            poor_fit_offset: true,
            poor_fit_min_covered: Some(1.0),
            poor_fit_min_repeatability: Some(0.5),
            locked_window_m: Some(10.5),
            locked_window_after_accepted: 20,
            refused_vote_matches: 4,
            refused_vote_attempts: 15,
            refused_vote_span: 7,
            refused_vote_max_contrast: None,
            refused_vote_sigma_m: 1.0,
            refused_vote_recovers: 0,
            refused_vote_mean: false,
            refused_vote_agree_m: Some(1.5),
            refused_vote_max_turn_deg: 2.0,
            refused_vote_max_sigma_m: 0.1,
            field_heading: crate::field_heading::FieldHeadingConfig::default(),
        }
    }
}

impl IntegrationConfig {
    /// Checks that every number is finite and every length, sigma, angle, ratio, gain
    /// and threshold is at least 0 (all but `poor_fit_min_explained`, an explained
    /// fraction that may be negative, and `axis_deg`, an angle), and `field_heading`'s
    /// settings ([`crate::field_heading::FieldHeadingConfig::validate`]); [`Navigator::on`]
    /// calls it.
    pub fn validate(&self) -> Result<(), FusionError> {
        fn bad(key: &str, v: f64, what: &str) -> FusionError {
            FusionError::Config(format!("integration.{key} = {v} must be {what}"))
        }
        macro_rules! check {
            (non_negative: $($k:ident),* $(,)?) => {
                $(if !(self.$k.is_finite() && self.$k >= 0.0) {
                    return Err(bad(stringify!($k), self.$k, "a finite number, at least 0"));
                })*
            };
            (finite: $($k:ident),* $(,)?) => {
                $(if !self.$k.is_finite() {
                    return Err(bad(stringify!($k), self.$k, "a finite number"));
                })*
            };
            (non_negative_or_none: $($k:ident),* $(,)?) => {
                $(if let Some(v) = self.$k {
                    if !(v.is_finite() && v >= 0.0) {
                        return Err(bad(stringify!($k), v, "a finite number, at least 0 (or absent)"));
                    }
                })*
            };
            (finite_or_none: $($k:ident),* $(,)?) => {
                $(if let Some(v) = self.$k {
                    if !v.is_finite() {
                        return Err(bad(stringify!($k), v, "a finite number (or absent)"));
                    }
                })*
            };
        }
        check!(non_negative:
            gate_mahalanobis2,
            match_sigma_floor_m,
            match_cov_scale,
            match_cov_shape_gamma,
            match_cov_shape_max_ratio,
            scale_chain_baseline_m,
            scale_chain_rw_per_sqrt_m,
            scale_chain_init_sigma,
            scale_chain_cov_scale,
            scale_chain_floor_m,
            scale_chain_max_rel,
            scale_chain_min_straightness,
            prior_sigma_floor_m,
            gate_floor_m,
            gate_growth_per_m,
            gate_growth_max_m,
            match_scale_gain,
            heading_sigma_floor_deg,
            output_fix_share,
            output_fix_hold_m,
            prior_growth_per_m,
            prior_growth_max_m,
            gate_recovery_agree_m,
            reacquire_step_deg,
            reacquire_span_deg,
            reacquire_ratio,
            suspect_confirm_m,
            suspect_confirm_span_m,
            reacquire_confirm_span_m,
            reacquire_confirm_agree_m,
            reacquire_gap_sigmas,
            reacquire_mag_gap_sigmas,
            reacquire_confirm_span_narrow_turn_deg,
            fault_check_m,
            fault_check_min_m,
            fault_check_ratio,
            fault_check_ban_m,
            init_position_sigma_m,
            init_heading_sigma_deg,
            open_prior_growth_per_m,
            walk_offset_rw_ut_sqrt_m,
            walk_offset_obs_sigma_ut,
            walk_offset_dead_zone_sigmas,
            walk_calib_sigma_ut,
            walk_calib_rw_ut_sqrt_m,
            walk_calib_obs_sigma_ut,
            walk_calib_corr_m,
            walk_calib_max_ut,
            walk_calib_dead_zone_sigmas,
            walk_calib_gate_chi2,
            restart_after_stand_s,
            tracking_step_tolerance_m,
            tracking_step_tolerance_rad,
            coverage_sigma,
            coverage_min_m,
            coverage_radius_m,
            coverage_max_jump_m,
            axis_hold_sigma_deg,
            axis_hold_capture_deg,
            axis_hold_straight_deg,
            axis_hold_after_m,
            axis_hold_max_width_m,
            axis_hold_gap_m,
            axis_hold_min_along_m,
            axis_hold_min_strength,
            axis_local_radius_m,
            axis_local_agree_deg,
            axis_local_own_strength,
            field_sigma_ut,
            field_max_sigma_m,
            field_gate_mahalanobis2,
            field_match_max_correction_m,
            tracking_max_correction_m,
            reach_back_radius_m,
            reach_back_margin_m,
            reach_back_span_deg,
            reach_back_min_m,
            reach_back_confirm_span_m,
            refused_vote_sigma_m,
            refused_vote_max_turn_deg,
            refused_vote_max_sigma_m,
        );
        check!(finite: poor_fit_min_explained);
        check!(non_negative_or_none:
            suspect_confirm_span_gap_m,
            reacquire_confirm_span_narrow_m,
            fault_check_max_mse_ut2,
            closed_loop_stand_turn_sigma_rad,
            suspect_significance_exponent,
            suspect_after_m,
            refused_vote_max_contrast,
            refused_vote_agree_m,
            poor_fit_min_covered,
        );
        check!(finite_or_none: axis_deg, poor_fit_min_repeatability);
        check!(non_negative_or_none: locked_window_m);
        self.field_heading.validate().map_err(|e| match e {
            FusionError::Config(m) => FusionError::Config(format!("integration.{m}")),
            other => other,
        })?;
        for v in self.walk_offset_sigma_ut {
            if !(v.is_finite() && v >= 0.0) {
                return Err(bad(
                    "walk_offset_sigma_ut",
                    v,
                    "two finite numbers, at least 0",
                ));
            }
        }
        Ok(())
    }
}

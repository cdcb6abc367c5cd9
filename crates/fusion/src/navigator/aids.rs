//! The closed loop's aids beyond the matches: the heading hold on the building's axes
//! ([`IntegrationConfig::axis_hold_sigma_deg`]), the walkable-area constraint
//! ([`IntegrationConfig::coverage_sigma`]) and the field-direction heading
//! ([`IntegrationConfig::field_heading`]), with their counts.

use ins_pdr::MagOutput;

use super::config::sigma_to_bound;
use super::{AidReport, AxisHoldCount, IntegrationConfig, Navigator};
use crate::axis_hold::{axis_offset_rad, corridor_along};
use crate::FusionError;

impl Navigator {
    /// [`IntegrationConfig::axis_hold_sigma_deg`] at a closed-loop step.
    pub(super) fn axis_hold_step(&mut self) -> Result<(), FusionError> {
        let ic = self.config.integration;
        let (Some(hold), Some((pos_n_m, heading_rad))) =
            (self.axis_hold.as_mut(), self.closed.pose())
        else {
            return Ok(());
        };
        let target = match (&self.local_axes, self.levels.first()) {
            (Some(local), Some(map)) => hold.on_step_with(heading_rad, &ic, |global_rad| {
                let here = map
                    .nearest_covered(pos_n_m[0], pos_n_m[1], ic.coverage_radius_m)
                    .and_then(|q| local.at(q.0, q.1));
                local_hold_axes(&ic, global_rad, here)
            }),
            _ => hold.on_step(heading_rad, &ic),
        };
        if let Some(target_rad) = target {
            let p = [pos_n_m[0], pos_n_m[1]];
            // Not before the start (matching off): the pose is not known yet.
            if self.matching
                && self.walked_since_match_m >= ic.axis_hold_after_m
                && !self.heading_suspect
                && (ic.axis_hold_max_width_m <= 0.0
                    || self.in_corridor(p, target_rad, ic.axis_hold_max_width_m))
                && (!ic.axis_hold_on_cover
                    || self
                        .levels
                        .first()
                        .is_some_and(|m| m.sample(p[0], p[1]).is_some()))
            {
                let sigma = ic.axis_hold_sigma_deg.to_radians();
                let p = match ic.axis_hold_count {
                    AxisHoldCount::Step => 0.0,
                    _ => self.closed.heading_variance_now().unwrap_or(0.0),
                };
                let (k, bound) = match self.axis_run {
                    Some((k, b)) => (k + 1, b),
                    None => (1, p * sigma * sigma / (p + sigma * sigma)),
                };
                self.axis_run = Some((k, bound));
                let r = match ic.axis_hold_count {
                    AxisHoldCount::Step => Some(sigma),
                    AxisHoldCount::Sqrt => Some(sigma * (k as f64).sqrt()),
                    AxisHoldCount::Floor => sigma_to_bound(p, sigma * sigma),
                    AxisHoldCount::Run if k == 1 => Some(sigma),
                    AxisHoldCount::Run => sigma_to_bound(p, bound),
                };
                if let Some(r) = r {
                    self.closed
                        .with_shadow_gain(ic.shadow_gain_axis_hold, |p| {
                            p.update_heading(target_rad, r)
                        })?;
                    self.axis_hold_updates += 1;
                }
                return Ok(());
            }
        }
        self.axis_run = None;
        Ok(())
    }

    /// Whether `p` is in a corridor of the covered map area running along `dir_rad`: at
    /// `p`, or at the covered node nearest to it (within
    /// [`IntegrationConfig::coverage_radius_m`]) when `p` is off the covered area, the
    /// covered band across `dir_rad` (sampled every 0.25 m) is at most `max_width_m`
    /// wide ([`corridor_along`], with [`IntegrationConfig::axis_hold_gap_m`] and
    /// [`IntegrationConfig::axis_hold_min_along_m`]). An open covered area (a surveyed
    /// lobby) is not a corridor, nor is a position with no covered node near.
    fn in_corridor(&self, p: [f64; 2], dir_rad: f64, max_width_m: f64) -> bool {
        let ic = &self.config.integration;
        let Some(map) = self.levels.first() else {
            return false;
        };
        let Some(q) = map.nearest_covered(p[0], p[1], ic.coverage_radius_m) else {
            return false;
        };
        corridor_along(
            |x, y| map.sample(x, y).is_some(),
            [q.0, q.1],
            dir_rad,
            max_width_m,
            ic.axis_hold_gap_m,
            ic.axis_hold_min_along_m,
        )
    }

    /// [`IntegrationConfig::field_heading`]: one closed-loop magnetometer sample into
    /// the running interval; at its end, the heading observation, gated.
    #[inline]
    pub(super) fn field_heading_sample(&mut self, out: &MagOutput) -> Result<(), FusionError> {
        // Off (the default): nothing per sample, not even a call.
        if self.field_heading.is_none() {
            return Ok(());
        }
        self.field_heading_sample_on(out)
    }

    /// [`Navigator::field_heading_sample`] with the option on.
    #[inline(never)]
    fn field_heading_sample_on(&mut self, out: &MagOutput) -> Result<(), FusionError> {
        let ic = self.config.integration;
        let Some((fh, map)) = self.field_heading.as_mut() else {
            return Ok(());
        };
        let Some(ins) = self.closed.ins() else {
            return Ok(());
        };
        let f = ins.c_nb() * nalgebra::Vector3::from(out.field_b_ut);
        let heading_rad = ins.heading_rad();
        let p = [out.pos_n_m[0], out.pos_n_m[1]];
        let covered = self
            .levels
            .first()
            .is_some_and(|m| m.sample(p[0], p[1]).is_some());
        let Some(error_rad) = fh.push(&ic.field_heading, map, p, [f.x, f.y], covered) else {
            return Ok(());
        };
        // A clipped gyro (or a gap) leaves the attitude, and the field turned with it,
        // suspect.
        if self.heading_suspect
            || self.gyro_clipping
            || self.walked_since_match_m < ic.field_heading.min_walked_since_match_m
        {
            return Ok(());
        }
        let Some(state) = self.closed.state() else {
            return Ok(());
        };
        if state.heading_var_rad2.max(0.0).sqrt()
            < ic.field_heading.min_heading_sigma_deg.to_radians()
        {
            return Ok(());
        }
        if !crate::field_heading::passes_gate(&ic.field_heading, error_rad, state.heading_var_rad2)
        {
            self.field_heading_counts.1 += 1;
            return Ok(());
        }
        self.closed.update_heading_in(
            ic.covariance_form(),
            heading_rad - error_rad,
            ic.field_heading.sigma_deg.to_radians(),
        )?;
        self.field_heading_counts.0 += 1;
        Ok(())
    }

    /// [`IntegrationConfig::field_heading`]: the heading observations applied and gated
    /// out so far.
    pub fn field_heading_counts(&self) -> (u64, u64) {
        self.field_heading_counts
    }

    /// Heading updates of [`IntegrationConfig::axis_hold_sigma_deg`] so far.
    pub fn axis_hold_updates(&self) -> u64 {
        self.axis_hold_updates
    }

    /// Every aid's count so far.
    pub fn aids(&self) -> AidReport {
        AidReport {
            coverage_updates: self.coverage_updates,
            axis_hold_updates: self.axis_hold_updates,
            reacquire_searches: self.reacquire_searches,
            tracking_attempts: self.tracking_attempts,
            locked_window_attempts: self.locked_window_attempts,
            field_updates: self.field_updates,
            field_skipped_attempts: self.field_skipped_attempts,
            reach_back_searches: self.reach_back_searches,
            reach_back_fixes: self.reach_back_fixes,
            upright_frame_switches: self.closed.upright_frame_switches(),
            axis_turns: self.closed.axis_turns(),
        }
    }

    /// [`IntegrationConfig::coverage_sigma`]: pulls the closed loop at `p` towards the
    /// nearest covered map node when it has strayed off the covered area.
    pub(super) fn coverage_constraint(&mut self, p: [f64; 2]) -> Result<(), FusionError> {
        let ic = self.config.integration;
        if !(ic.coverage_sigma > 0.0) || self.heading_suspect {
            return Ok(());
        }
        let Some(q) = self
            .levels
            .first()
            .and_then(|map| map.nearest_covered(p[0], p[1], ic.coverage_radius_m))
        else {
            return Ok(());
        };
        let mut q = [q.0, q.1];
        let mut d = (q[0] - p[0]).hypot(q[1] - p[1]);
        if d <= ic.coverage_min_m {
            self.coverage_run = 0;
            self.coverage_target_m = None;
        } else if ic.coverage_release_after > 0 {
            // Off the covered area for this many triggers in a row, although pulled back
            // at each: the walker is in a part the survey missed, not drifting off it.
            self.coverage_run += 1;
            if self.coverage_run > ic.coverage_release_after {
                return Ok(());
            }
        }
        if d > ic.coverage_min_m && ic.coverage_max_jump_m > 0.0 {
            if let Some((r, rp)) = self.coverage_target_m {
                if (q[0] - r[0]).hypot(q[1] - r[1]) > ic.coverage_max_jump_m {
                    if !ic.coverage_jump_follow {
                        return Ok(());
                    }
                    let moved = [r[0] + p[0] - rp[0], r[1] + p[1] - rp[1]];
                    let Some(f) = self.levels.first().and_then(|map| {
                        map.nearest_covered(moved[0], moved[1], ic.coverage_radius_m)
                    }) else {
                        return Ok(());
                    };
                    q = [f.0, f.1];
                    d = (q[0] - p[0]).hypot(q[1] - p[1]);
                    if d <= ic.coverage_min_m {
                        return Ok(());
                    }
                }
            }
            self.coverage_target_m = Some((q, p));
        }
        if d > ic.coverage_min_m {
            let s2 = (ic.coverage_sigma * d.max(1.0)).powi(2);
            let mut cov = [[s2, 0.0], [0.0, s2]];
            // Across the walking direction only: the corridor says where the walker is
            // across it, not how far along (a walker crossing an uncovered patch keeps
            // going), so the along-track variance is left wide.
            if let Some(st) = self.closed.state() {
                let (vx, vy) = (st.vel_n_m_s[0], st.vel_n_m_s[1]);
                let v = vx.hypot(vy);
                if v > COVERAGE_MIN_SPEED_M_S {
                    let (ux, uy) = (vx / v, vy / v);
                    let along = COVERAGE_ALONG_VAR_M2;
                    cov = [
                        [along * ux * ux + s2 * uy * uy, (along - s2) * ux * uy],
                        [(along - s2) * ux * uy, along * uy * uy + s2 * ux * ux],
                    ];
                }
            }
            self.coverage_updates += 1;
            self.closed
                .with_shadow_gain(ic.shadow_gain_coverage, |p| p.update_position_2d(q, cov))?;
        }
        Ok(())
    }
}

/// The axes the hold may use where the local axis is `here`
/// ([`IntegrationConfig::axis_local_radius_m`]): the building's axes `global_rad` that
/// agree with it, else the local axis itself when it is strong; none without a local
/// axis.
pub(super) fn local_hold_axes(
    ic: &IntegrationConfig,
    global_rad: &[f64],
    here: Option<mag_map::CoverageAxis>,
) -> Vec<f64> {
    let Some(a) = here.filter(|a| a.strength >= ic.axis_hold_min_strength) else {
        return Vec::new();
    };
    let agree = ic.axis_local_agree_deg.to_radians();
    let kept: Vec<f64> = global_rad
        .iter()
        .copied()
        .filter(|&g| axis_offset_rad(a.axis_rad, g).abs() <= agree)
        .collect();
    if kept.is_empty() && a.strength >= ic.axis_local_own_strength {
        vec![a.axis_rad]
    } else {
        kept
    }
}

/// Below this closed-loop speed the walking direction is unknown and the coverage update
/// ([`IntegrationConfig::coverage_sigma`]) is isotropic, m/s.
const COVERAGE_MIN_SPEED_M_S: f64 = 0.2;

/// Along-track variance of the coverage update, m² (in effect no information).
const COVERAGE_ALONG_VAR_M2: f64 = 1e4;

//! The closed loop (`mm_ins`): each magnetometer output into its sequence and, at a
//! trigger, the match attempt, re-acquisition, reach-back and the fix through the EKF gate;
//! the scale chain of [`IntegrationConfig::scale_chain_baseline_m`].

use ins_pdr::ekf::POS;
use ins_pdr::{MagOutput, Pdr};
use mm_gn::{RejectReason, Rigid2 as Rigid};

use super::fault_check::SUSPECT_CLEARED_AFTER;
use super::matching::{agreeing_run, corrections_agree, floored_gate_noise, prior_growth_m};
use super::reacquire::{reacquire_now, suspect_span_deg, Hypothesis};
use super::{IntegrationConfig, MatchEvent, Navigator, Solution};
use crate::FusionError;

impl Navigator {
    /// Whether the walker stands at `t_s`: no step of the closed loop's PDR for
    /// [`IntegrationConfig::restart_after_stand_s`].
    fn standing(&self, t_s: f64) -> bool {
        let limit_s = self.config.integration.restart_after_stand_s;
        limit_s > 0.0 && self.last_step_s.is_some_and(|t0| t_s - t0 > limit_s)
    }

    pub(super) fn closed_loop_mag(&mut self, out: &MagOutput) -> Result<(), FusionError> {
        // The full state (`Pdr::state`) is needed only when a match is due; every other
        // sample only needs to know that the sequence would take its covariance.
        let Some(cov_finite) = position_covariance_finite(&self.closed) else {
            return Ok(());
        };
        let p = [out.pos_n_m[0], out.pos_n_m[1]];
        if let Some(q) = self.last_closed_xy {
            // Per magnetometer sample: `sqrt` of the squares, not `hypot` (a libm call
            // of ~50 instructions; metre-scale steps cannot overflow).
            let (dx, dy) = (p[0] - q[0], p[1] - q[1]);
            let step_m = (dx * dx + dy * dy).sqrt();
            self.walked_since_match_m += step_m;
            self.odometer_m += step_m;
            if let Some(w) = self.walk_offset.as_mut() {
                w.walk(step_m, self.config.integration.walk_offset_rw_ut_sqrt_m);
            }
        }
        self.last_closed_xy = Some(p);
        if self.standing(out.t_s) {
            // The walker stands: the sequence starts afresh at the next step.
            self.closed_sequence.clear();
            return Ok(());
        }
        // A sample the sequence cannot take (a non-finite feature or position covariance)
        // is skipped. The points' covariances are not used, so none is stored.
        if !cov_finite {
            return Ok(());
        }
        let trigger = match self.closed_sequence.push(out.t_s, p, out.feature_ut) {
            Ok(t) => t,
            Err(_) => return Ok(()),
        };
        self.field_update()?;
        if !trigger {
            return Ok(());
        }
        self.closed_loop_attempt(out, p)
    }

    /// The match attempt of [`Navigator::closed_loop_mag`] at a trigger, `out` the
    /// magnetometer output that completed the sequence and `p` its horizontal position.
    /// Kept out of line: the attempt's frame holds whole PDRs (the state a post-fault
    /// check saves), and inlined into the per-sample path it made every sample probe
    /// 40 KiB of stack.
    #[inline(never)]
    fn closed_loop_attempt(&mut self, out: &MagOutput, p: [f64; 2]) -> Result<(), FusionError> {
        // Only a field update has changed the PDR since the sample (and then the
        // sequence followed it): the state of that instant.
        let Some(state) = self.closed.state() else {
            return Ok(());
        };
        let cov = horizontal(&state.pos_cov_m2);
        let cov = match self.config.integration.shadow_prior {
            true => self
                .closed
                .shadow_position_covariance()
                .map_or(cov, |c| horizontal(&c)),
            false => cov,
        };
        self.coverage_constraint(p)?;
        if self.skip_locked_attempt() {
            return Ok(());
        }
        let grown = prior_growth_m(&self.config.integration, self.walked_since_match_m).powi(2);
        let mut prior = self.prior_from([
            [cov[0][0] + grown, cov[0][1]],
            [cov[1][0], cov[1][1] + grown],
        ]);
        if self.config.matcher.significance_heading {
            // The heading the window may be turned by, for the matcher's trials factor
            // (not gated: `heading_sigma_rad` stays `None`).
            let var = match self.config.integration.shadow_prior {
                true => self
                    .closed
                    .shadow_heading_variance()
                    .unwrap_or(state.heading_var_rad2),
                false => state.heading_var_rad2,
            };
            prior.trials_heading_sigma_rad = Some(var.max(0.0).sqrt());
        }
        let mut m = self.match_closed(&prior)?;
        self.last_closed_candidate = Some((m, [state.pos_n_m[0], state.pos_n_m[1]]));
        self.attempts_since_match += 1;
        self.closed_attempts += 1;
        let ic = self.config.integration;
        let consensus =
            match self.poor_fit_consensus(&m, &prior, [state.pos_n_m[0], state.pos_n_m[1]])? {
                Some(lm) => {
                    m = lm;
                    true
                }
                None => false,
            };
        // A vote of refused candidates stands for an accepted match of the newest.
        let vote = if consensus {
            None
        } else {
            self.refused_vote(&m, [state.pos_n_m[0], state.pos_n_m[1]])
        };
        let voted = vote.is_some();
        if let Some(d) = vote {
            m.verdict = mm_gn::Verdict::Accepted;
            m.xi[0] += d[0];
            m.xi[1] += d[1];
            m.position_m = [m.position_m[0] + d[0], m.position_m[1] + d[1]];
        }
        let off_cover = m.verdict == mm_gn::Verdict::Rejected(RejectReason::TooFewCoveredPoints)
            || (ic.reach_back_after > 0
                && ic.reach_back_min_m > 0.0
                && !m.verdict.is_accepted()
                && self
                    .coverage_offset()
                    .is_some_and(|d| d[0].hypot(d[1]) >= ic.reach_back_min_m));
        self.off_cover_run = if off_cover { self.off_cover_run + 1 } else { 0 };
        // The hypothesis the sequence was matched under (re-acquisition).
        let mut reacquired_by: Option<Hypothesis> = None;
        if self.heading_suspect {
            self.attempts_since_suspect += 1;
        }
        let after_fault = self.heading_suspect
            && ic.reacquire_after_fault > 0
            && self.attempts_since_suspect >= ic.reacquire_after_fault;
        let due = !m.verdict.is_accepted()
            && ic.reacquire_after_rejections > 0
            && (self.attempts_since_match > ic.reacquire_after_rejections || after_fault);
        if due {
            self.reacquire_run += 1;
        }
        // After a gap or clipping (the faults re-acquisition is for) every attempt searches.
        let searching = self.heading_suspect
            || reacquire_now(&ic, self.reacquire_run, !self.reacquire_pending.is_empty());
        if due && searching {
            self.reacquire_searches += 1;
            let heading_var = match ic.shadow_prior {
                true => self
                    .closed
                    .shadow_heading_variance()
                    .unwrap_or(state.heading_var_rad2),
                false => state.heading_var_rad2,
            };
            let span_deg = if self.heading_suspect {
                match self.mag_read_span_deg() {
                    Some(span) => span,
                    None => suspect_span_deg(&ic, self.suspect_turn_var_rad2),
                }
            } else {
                ic.reacquire_span_deg
                    .min(3.0 * heading_var.max(0.0).sqrt().to_degrees())
            };
            // After a gap or clipping the heading went wrong where it happened: the
            // track since is turned about that point.
            let pivot = if self.heading_suspect {
                self.suspect_pivot_m
            } else {
                None
            };
            match self.reacquire(&prior, span_deg, pivot)? {
                Some((h, hm)) => {
                    let now = [state.pos_n_m[0], state.pos_n_m[1]];
                    let z = hm.transform(h.rigid().apply(now));
                    let need = ic.reacquire_confirmations.max(1);
                    if self.reacquire_pending.len() >= need {
                        self.reacquire_pending.remove(0);
                    }
                    self.reacquire_pending
                        .push((h, [z[0] - now[0], z[1] - now[1]]));
                    let far = self.reacquire_far(&h, &hm, now, span_deg);
                    let step_rad = ic.reacquire_step_deg.to_radians() + 1e-9;
                    let agree = self
                        .reacquire_pending
                        .iter()
                        .all(|(g, _)| (g.turn_rad - h.turn_rad).abs() <= step_rad);
                    let corrections = self.reacquire_pending.iter().map(|(_, c)| *c);
                    if self.reacquire_pending.len() >= need
                        && agree
                        && corrections_agree(corrections, ic.gate_recovery_agree_m)
                        && far
                    {
                        reacquired_by = Some(h);
                        m = hm;
                    }
                }
                None => self.reacquire_pending.clear(),
            }
        }
        // Throttled as a long re-acquisition is: the walker lost off the coverage for long
        // (ILC) would otherwise search on every attempt.
        let reach_due = reacquired_by.is_none()
            && !m.verdict.is_accepted()
            && ic.reach_back_after > 0
            && self.off_cover_run >= ic.reach_back_after
            && reacquire_now(
                &ic,
                self.off_cover_run + 1 - ic.reach_back_after,
                !self.reach_pending.is_empty(),
            );
        if reach_due {
            self.reach_back_searches += 1;
            match self.reach_back(&prior)? {
                Some((h, hm)) => {
                    let now = [state.pos_n_m[0], state.pos_n_m[1]];
                    let z = hm.transform(h.rigid().apply(now));
                    let correction = [z[0] - now[0], z[1] - now[1]];
                    // A shift the gate of a filter with no fault to blame refuses needs
                    // a far confirmation.
                    let far = !(ic.reach_back_confirm_span_m > 0.0) || self.heading_suspect || {
                        let far = self.reach_found_far(&h, &hm, now);
                        far || {
                            let r_gate = self.gate_noise(&hm);
                            let d2 = self.closed.position_mahalanobis2_2d_keeping(z, r_gate)?;
                            d2 <= ic.gate_mahalanobis2
                        }
                    };
                    if self.reach_confirmed(h, correction) && far {
                        self.reach_back_fixes += 1;
                        reacquired_by = Some(h);
                        m = hm;
                    }
                }
                None => self.reach_pending.clear(),
            }
        } else if !off_cover {
            self.reach_pending.clear();
        }
        let predicted = self.closed_sequence.newest().map_or(p, |q| q.position_m);
        let mut event =
            MatchEvent::attempt(m.t_s.unwrap_or(out.t_s), Solution::MmIns, &m, predicted);
        if m.verdict.is_accepted() {
            // The measurement for the current epoch: the current INS position carried by
            // the matched transform (the newest point is at most 1.5 spacings behind).
            let now = [state.pos_n_m[0], state.pos_n_m[1]];
            let reacquired = reacquired_by.is_some();
            let z = match reacquired_by {
                Some(h) => m.transform(h.rigid().apply(now)),
                None => m.transform(now),
            };
            // A voted fix's noise is the vote's own.
            let vote_r = voted.then(|| {
                let v = ic.refused_vote_sigma_m.powi(2);
                [[v, 0.0], [0.0, v]]
            });
            let r_gate = match vote_r {
                Some(r) => floored_gate_noise(r, ic.gate_floor_m),
                None => self.gate_noise(&m),
            };
            let before = now;
            let d2 = self.closed.position_mahalanobis2_2d_keeping(z, r_gate)?;
            let d2 = match ic.shadow_gate {
                true => self
                    .closed
                    .position_mahalanobis2_2d_shadow(z, r_gate)?
                    .unwrap_or(d2),
                false => d2,
            };
            let mut passed = d2 <= self.config.integration.gate_mahalanobis2;
            let correction = [z[0] - now[0], z[1] - now[1]];
            // A fix onto a hypothesis a post-fault check undid, or any while a check holds
            // the matches (`IntegrationConfig::fault_check_m`), is recorded, not applied.
            if self.fault_banned_near(z) || self.fault_check_holds() {
                event.gated = true;
                self.events.push(event);
                return Ok(());
            }
            let large = correction[0].hypot(correction[1]) >= ic.fault_check_min_m;
            let check_saved = (ic.fault_check_m > 0.0
                && self.fault_armed > 0
                && self.fault_check.is_none()
                && large)
                .then(|| self.fault_check_saved());
            // A large fix while a check runs moves the filter off B by itself: the check
            // ends without a verdict.
            let ends_check = large && self.fault_check.is_some();
            // The gate widened with the distance walked since the last fix.
            let widened = !passed
                && !reacquired
                && ic.gate_growth_per_m > 0.0
                && self.walked_since_match_m > 0.0
                && {
                    let g = (ic.gate_growth_per_m * self.walked_since_match_m)
                        .min(ic.gate_growth_max_m.max(0.0))
                        .powi(2);
                    let r_wide = [
                        [r_gate[0][0] + g, r_gate[0][1]],
                        [r_gate[1][0], r_gate[1][1] + g],
                    ];
                    let d2 = self.closed.position_mahalanobis2_2d_keeping(z, r_wide)?;
                    let d2 = match ic.shadow_gate {
                        true => self
                            .closed
                            .position_mahalanobis2_2d_shadow(z, r_wide)?
                            .unwrap_or(d2),
                        false => d2,
                    };
                    d2 <= self.config.integration.gate_mahalanobis2
                };
            let widened = widened
                && (!ic.gate_growth_sharp
                    || (m.xi[2].abs().to_degrees() <= ic.refused_vote_max_turn_deg
                        && m.axis_sigma_max_m() <= ic.refused_vote_max_sigma_m))
                && (ic.gate_growth_agree <= 1
                    || agreeing_run(
                        &mut self.gate_growth_run,
                        ic.gate_growth_agree,
                        correction,
                        ic.gate_recovery_agree_m,
                    ));
            if widened {
                passed = true;
            }
            // The same for the first match after the start: the start's covariance is
            // wide too (measured: the one false accept of the `wrong-map` fault).
            let unconfirmed =
                (self.heading_suspect && self.accepted_since_gap == 0) || !self.matched_since_start;
            if passed
                && !reacquired
                && unconfirmed
                && ic.suspect_confirm_m > 0.0
                && correction[0].hypot(correction[1]) > ic.suspect_confirm_m
            {
                // The first match after a gap or clipping passes the gate easily (the
                // bridged covariance is wide), so a large correction waits for a
                // second match that agrees with it.
                let confirmed = if self.span_applies() {
                    self.span_confirms(correction)
                } else {
                    self.suspect_pending.is_some_and(|c| {
                        (c[0] - correction[0]).hypot(c[1] - correction[1])
                            <= ic.gate_recovery_agree_m
                    })
                };
                if !confirmed {
                    self.suspect_pending = Some(correction);
                    passed = false;
                }
            }
            // A poor-fit consensus is a run of agreeing matches as the gate recovery's is;
            // one of re-matches with the offset free goes through the gate only.
            let offset_consensus = consensus && ic.poor_fit_offset;
            let recovered = !passed
                && !reacquired
                && !offset_consensus
                && ((consensus && ic.poor_fit_consensus_recovers)
                    || (voted && self.vote_recovery(correction))
                    || (!voted && self.gate_recovery(correction)));
            // Before the first fix, a recovery needs a match far enough back as well.
            let recovered = if !passed && !reacquired && unconfirmed && self.span_applies() {
                let far = self.span_confirms(correction);
                recovered && far
            } else {
                recovered
            };
            if reacquired {
                // Lost: start again from the re-acquired pose.
                let turned = reacquired_by.map_or(Rigid::IDENTITY, |h| h.rigid());
                self.observe_walk_offset(m.rigid().after(&turned));
                let turn_rad = reacquired_by.map_or(0.0, |h| h.turn_rad);
                let heading = state.heading_rad + turn_rad + m.xi[2];
                self.closed
                    .reset_pose([z[0], z[1], state.pos_n_m[2]], heading)?;
                self.scale_anchor = None;
                self.output_offset_m = [0.0; 2];
                event.recovered = true;
                event.accepted = true;
                self.matched_since_start = true;
                self.matched_since_output = true;
                self.walked_since_match_m = 0.0;
                self.forget_match_runs();
                self.off_cover_run = 0;
                self.reach_pending.clear();
                self.heading_suspect = false;
                self.last_fix_reacquired = true;
                self.follow_correction(now, state.heading_rad);
                self.fault_check_after_fix(ends_check, check_saved, true);
                self.events.push(event);
                return Ok(());
            }
            if recovered || (widened && passed) {
                // The filter was over-confident: let it take the correction.
                let size = correction[0].hypot(correction[1]);
                self.closed.inflate_position_sigma(size)?;
                event.recovered = recovered;
            }
            if passed || recovered {
                self.last_correction_m = correction[0].hypot(correction[1]);
                self.last_fix_reacquired = false;
                self.observe_walk_offset(m.rigid());
                self.walked_since_match_m = 0.0;
                self.forget_match_runs();
                // Matches right after a gap may be false ones that fit the wrongly
                // turned track locally: the heading stays suspect for a few.
                self.accepted_since_gap += 1;
                if self.accepted_since_gap >= SUSPECT_CLEARED_AFTER {
                    self.heading_suspect = false;
                }
                let heading_before = state.heading_rad;
                let form = self.config.integration.covariance_form();
                // The update's noise may keep the match's shape (the gate's did not).
                let r = vote_r.unwrap_or_else(|| self.closed_match_covariance(&m));
                self.closed.with_shadow_gain(ic.shadow_gain_fix, |p| {
                    p.update_position_2d_in(form, z, r)
                })?;
                if self.config.integration.scale_chain_baseline_m > 0.0 {
                    if voted || recovered || self.heading_suspect {
                        self.scale_anchor = None;
                    } else {
                        let c = m.position_covariance_m2;
                        let off = 0.5 * (c[(0, 1)] + c[(1, 0)]);
                        self.scale_chain_fix(z, [[c[(0, 0)], off], [off, c[(1, 1)]]])?;
                    }
                }
                let gain = self.config.integration.match_scale_gain;
                if gain > 0.0 && m.scale != 1.0 {
                    self.closed.scale_steps(m.scale.powf(gain));
                }
                // The match's rotation as a heading fix (beyond the paper, which feeds
                // back the position only): a phone pointing a few degrees off the walking
                // direction otherwise keeps bending the track between fixes.
                let ic = self.config.integration;
                if ic.heading_updates && !voted {
                    let sigma = (m.covariance[(2, 2)].max(0.0) * ic.match_cov_scale)
                        .sqrt()
                        .max(ic.heading_sigma_floor_deg.to_radians());
                    self.closed.with_shadow_gain(ic.shadow_gain_fix, |p| {
                        p.update_heading_in(ic.covariance_form(), heading_before + m.xi[2], sigma)
                    })?;
                }
                event.accepted = true;
                self.refused_vote_fixes += u64::from(voted);
                self.matched_since_start = true;
                self.matched_since_output = true;
                if let Some(pos_after) = self.follow_correction(before, heading_before) {
                    // The output takes more of the fix than the filter did.
                    let share = self.config.integration.output_fix_share;
                    self.output_offset_m =
                        [share * (z[0] - pos_after[0]), share * (z[1] - pos_after[1])];
                }
                self.fault_check_after_fix(ends_check, check_saved, false);
            } else {
                event.gated = true;
            }
        } else {
            // A refused attempt ends the run of agreeing first matches.
            self.suspect_run.clear();
        }
        self.events.push(event);
        Ok(())
    }

    /// [`IntegrationConfig::scale_chain_baseline_m`]: an accepted closed-loop fix `z`
    /// (matcher covariance `c`) ends the chain's baseline once it is long enough, and
    /// starts the next.
    fn scale_chain_fix(&mut self, z: [f64; 2], c: [[f64; 2]; 2]) -> Result<(), FusionError> {
        let ic = self.config.integration;
        let now = self.closed.propagated_m();
        let here = ScaleAnchor {
            propagated_m: now,
            fix_m: z,
            cov_m2: c,
        };
        let Some(a) = self.scale_anchor else {
            self.scale_anchor = Some(here);
            return Ok(());
        };
        match scale_chain_step(&ic, self.scale_var, &a, &here) {
            ChainStep::Wait => {}
            ChainStep::Skip { var } => {
                self.scale_anchor = Some(here);
                self.scale_var = var;
                self.scale_chain_counts.1 += 1;
            }
            ChainStep::Update { factor, var } => {
                self.scale_anchor = Some(here);
                self.scale_var = var;
                self.closed.scale_steps(factor);
                self.scale_chain_counts.0 += 1;
            }
        }
        Ok(())
    }

    /// Baselines taken / skipped by [`IntegrationConfig::scale_chain_baseline_m`].
    pub fn scale_chain_counts(&self) -> (u64, u64) {
        self.scale_chain_counts
    }
}

/// An anchor of [`IntegrationConfig::scale_chain_baseline_m`]'s chain: an accepted fix
/// and the PDR's propagated motion at its epoch.
#[derive(Debug, Clone, Copy)]
pub(super) struct ScaleAnchor {
    /// `Pdr::propagated_m` then: displacement east, north and path, m.
    pub(super) propagated_m: [f64; 3],
    /// The fix, m.
    pub(super) fix_m: [f64; 2],
    /// The matcher's covariance of the fix, m².
    pub(super) cov_m2: [[f64; 2]; 2],
}

/// What an accepted fix does to [`IntegrationConfig::scale_chain_baseline_m`]'s chain.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) enum ChainStep {
    /// The baseline is too short yet: the anchor stays.
    Wait,
    /// The baseline is refused (too curved, its ratio too far off 1 or not finite): the
    /// chain restarts here, with the scale's variance `var` (grown by the walk).
    Skip { var: f64 },
    /// Multiply the step scale by `factor`; the scale's variance is `var`.
    Update { factor: f64, var: f64 },
}

/// One baseline of the scale chain from anchor `a` to the fix `b`, with the scale's
/// variance `var` before it.
pub(super) fn scale_chain_step(
    ic: &IntegrationConfig,
    var: f64,
    a: &ScaleAnchor,
    b: &ScaleAnchor,
) -> ChainStep {
    let path = b.propagated_m[2] - a.propagated_m[2];
    if !(path >= ic.scale_chain_baseline_m) {
        return ChainStep::Wait;
    }
    let var = var + ic.scale_chain_rw_per_sqrt_m.powi(2) * path;
    let d = [
        b.propagated_m[0] - a.propagated_m[0],
        b.propagated_m[1] - a.propagated_m[1],
    ];
    let chord = d[0].hypot(d[1]);
    if !(chord >= ic.scale_chain_min_straightness * path && chord > 0.0) {
        return ChainStep::Skip { var };
    }
    let u = [d[0] / chord, d[1] / chord];
    let dz = [b.fix_m[0] - a.fix_m[0], b.fix_m[1] - a.fix_m[1]];
    let ratio = (dz[0] * u[0] + dz[1] * u[1]) / chord;
    let along = |c: [[f64; 2]; 2]| {
        let v = u[0] * (c[0][0] * u[0] + c[0][1] * u[1]) + u[1] * (c[1][0] * u[0] + c[1][1] * u[1]);
        ic.scale_chain_cov_scale * v.max(0.0) + ic.scale_chain_floor_m.powi(2)
    };
    let r = (along(a.cov_m2) + along(b.cov_m2)) / chord.powi(2);
    if !ratio.is_finite() || !r.is_finite() || (ratio - 1.0).abs() > ic.scale_chain_max_rel {
        return ChainStep::Skip { var };
    }
    let k = var / (var + r);
    ChainStep::Update {
        factor: 1.0 + k * (ratio - 1.0),
        var: var * (1.0 - k),
    }
}

/// Whether the horizontal position covariance of [`Pdr::state`] is finite (what a
/// sequence point's covariance must be), mostly without forming the state; `None` before
/// alignment. The state reports `(P + Pᵀ) / 2 + jitter · I`, `jitter = 1e-9 · max(diag, 0)`,
/// of the filter's 3 x 3 position block `P`: finite whenever every entry of `P` is at most
/// 1e300 in magnitude. Beyond that (never in practice) the state itself is checked.
#[inline]
fn position_covariance_finite(pdr: &Pdr) -> Option<bool> {
    let p = pdr.ekf()?.covariance();
    // Every entry tested (no early exit): the nine compares combine without branches.
    let bounded = POS.fold(true, |ok, i| {
        POS.fold(ok, |ok, j| ok & (p[(i, j)].abs() <= 1e300))
    });
    if bounded {
        return Some(true);
    }
    let state = pdr.state()?;
    Some(
        horizontal(&state.pos_cov_m2)
            .iter()
            .flatten()
            .all(|v| v.is_finite()),
    )
}

/// The horizontal block of a 3-D position covariance.
pub(super) fn horizontal(c: &[[f64; 3]; 3]) -> [[f64; 2]; 2] {
    [[c[0][0], c[0][1]], [c[1][0], c[1][1]]]
}

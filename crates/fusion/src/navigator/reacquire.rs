//! Re-acquisition of a lost or suspect closed loop: the turned (and, for the reach-back,
//! shifted) [`Hypothesis`] searches, their confirmations ([`FarCheck`]) and the
//! confirmation of large first matches after a fault.

use mm_gn::{Match, Prior, Rigid2 as Rigid};

use super::matching::corrections_agree;
use super::{IntegrationConfig, Navigator};
use crate::FusionError;

impl Navigator {
    /// The closed loop's heading may be wrong by more than its covariance says (a gap
    /// or clipping): re-acquisition may turn the track about where it happened.
    /// The heading is suspect, or the closed loop has walked
    /// [`IntegrationConfig::suspect_after_m`] since its last accepted match: the
    /// suspect matcher's turn.
    pub(super) fn suspect_or_lost(&self) -> bool {
        self.heading_suspect
            || self
                .config
                .integration
                .suspect_after_m
                .is_some_and(|d| self.walked_since_match_m >= d)
    }

    /// The re-acquisition search of [`IntegrationConfig::reacquire_after_rejections`]:
    /// the closed-loop sequence turned about `pivot_m` (the newest point if `None`) by
    /// each hypothesis angle (0 excluded: the plain match just failed), matched with
    /// `prior`. Returns the unambiguous best accepted hypothesis and its match.
    pub(super) fn reacquire(
        &mut self,
        prior: &Prior,
        span_deg: f64,
        pivot_m: Option<[f64; 2]>,
    ) -> Result<Option<(Hypothesis, Match)>, FusionError> {
        let ic = self.config.integration;
        if !(ic.reacquire_step_deg > 0.0) || !(span_deg >= ic.reacquire_step_deg) {
            return Ok(None);
        }
        self.search_hypotheses(prior, span_deg, pivot_m, [0.0; 2])
    }

    /// The reach-back search of [`IntegrationConfig::reach_back_after`]: the closed-loop
    /// sequence shifted onto the covered area ([`Navigator::reach_back_shift`]) and turned
    /// about its newest point by each hypothesis angle, 0 included. `None` when the
    /// sequence has no uncovered point with a covered node in reach, or no unambiguous
    /// hypothesis was accepted.
    pub(super) fn reach_back(
        &mut self,
        prior: &Prior,
    ) -> Result<Option<(Hypothesis, Match)>, FusionError> {
        let Some(shift_m) = self.reach_back_shift() else {
            return Ok(None);
        };
        let span_deg = self.config.integration.reach_back_span_deg.max(0.0);
        self.search_hypotheses(prior, span_deg, None, shift_m)
    }

    /// [`IntegrationConfig::reach_back_after`]: [`Navigator::coverage_offset`]
    /// lengthened by the margin.
    fn reach_back_shift(&self) -> Option<[f64; 2]> {
        let d = self.coverage_offset()?;
        let len = d[0].hypot(d[1]);
        let scale = (len + self.config.integration.reach_back_margin_m.max(0.0)) / len;
        Some([d[0] * scale, d[1] * scale])
    }

    /// The mean offset from the closed-loop sequence's uncovered points (every
    /// [`REACH_BACK_STRIDE`]-th, and the newest) to their nearest covered nodes (within
    /// [`IntegrationConfig::reach_back_radius_m`]); `None` when none of them is uncovered
    /// with a covered node that close.
    pub(super) fn coverage_offset(&self) -> Option<[f64; 2]> {
        let ic = &self.config.integration;
        let map = self.levels.first()?;
        let n = self.closed_sequence.len();
        let (mut sum, mut k) = ([0.0f64; 2], 0usize);
        for (i, q) in self.closed_sequence.iter().enumerate() {
            if i % REACH_BACK_STRIDE != 0 && i + 1 != n {
                continue;
            }
            let p = q.position_m;
            if map.sample(p[0], p[1]).is_some() {
                continue;
            }
            if let Some((x, y)) = map.nearest_covered(p[0], p[1], ic.reach_back_radius_m) {
                sum[0] += x - p[0];
                sum[1] += y - p[1];
                k += 1;
            }
        }
        if k == 0 {
            return None;
        }
        let d = [sum[0] / k as f64, sum[1] / k as f64];
        (d[0].hypot(d[1]) > 1e-6).then_some(d)
    }

    /// The closed-loop sequence turned about `pivot_m` (the newest point if `None`) by
    /// each multiple of [`IntegrationConfig::reacquire_step_deg`] out to `span_deg`, then
    /// shifted by `shift_m`, matched with `prior`; the unturned hypothesis only with a
    /// shift (unshifted, it is the plain match that just failed). Returns the unambiguous
    /// best accepted hypothesis and its match.
    fn search_hypotheses(
        &mut self,
        prior: &Prior,
        span_deg: f64,
        pivot_m: Option<[f64; 2]>,
        shift_m: [f64; 2],
    ) -> Result<Option<(Hypothesis, Match)>, FusionError> {
        let ic = self.config.integration;
        let Some(newest) = self.closed_sequence.newest().map(|q| q.position_m) else {
            return Ok(None);
        };
        let shifted = shift_m != [0.0; 2];
        let centre_m = pivot_m.unwrap_or(newest);
        let off = self.applied_walk_offset_ut().unwrap_or([0.0; 2]);
        let n = if ic.reacquire_step_deg > 0.0 {
            (span_deg.min(180.0) / ic.reacquire_step_deg).floor() as i64
        } else {
            0
        };
        let mut best: Option<(Hypothesis, Match)> = None;
        self.hyp_found.clear();
        for k in (-n..=n).filter(|&k| k != 0 || shifted) {
            let turn_rad = (k as f64 * ic.reacquire_step_deg).to_radians();
            if k == n && k != 0 && turn_rad >= std::f64::consts::PI - 1e-9 {
                // +180° is the -180° hypothesis again.
                continue;
            }
            let h = Hypothesis {
                turn_rad,
                centre_m,
                shift_m,
            };
            let turn = h.rigid();
            self.hyp_points.clear();
            self.hyp_features.clear();
            for q in self.closed_sequence.iter() {
                self.hyp_points.push(turn.apply(q.position_m));
                self.hyp_features
                    .push([q.feature_ut[0] - off[0], q.feature_ut[1] - off[1]]);
            }
            let suspect = self.suspect_or_lost();
            let matcher = match self.suspect_matcher.as_mut() {
                Some(s) if suspect => s,
                _ => &mut self.matcher,
            };
            let m = matcher.match_points(
                &self.levels,
                &self.hyp_points,
                &self.hyp_features,
                Some(prior),
            )?;
            if !m.verdict.is_accepted() {
                continue;
            }
            self.hyp_found.push((m.cost, m.position_m));
            if best.as_ref().is_none_or(|(_, b)| m.cost < b.cost) {
                best = Some((h, m));
            }
        }
        let Some((h, m)) = best else {
            return Ok(None);
        };
        let rival = self.hyp_found.iter().any(|(cost, p)| {
            (p[0] - m.position_m[0]).hypot(p[1] - m.position_m[1]) > 2.0
                && *cost < ic.reacquire_ratio * m.cost
        });
        Ok(if rival { None } else { Some((h, m)) })
    }

    /// Records a reach-back candidate ([`IntegrationConfig::reach_back_after`]); true when
    /// the last [`IntegrationConfig::reacquire_confirmations`] candidates agree: turns
    /// within one step, corrections (match minus filter position) within
    /// [`IntegrationConfig::gate_recovery_agree_m`] of their mean.
    pub(super) fn reach_confirmed(&mut self, h: Hypothesis, correction_m: [f64; 2]) -> bool {
        let ic = self.config.integration;
        let need = ic.reacquire_confirmations.max(1);
        if self.reach_pending.len() >= need {
            self.reach_pending.remove(0);
        }
        self.reach_pending.push((h, correction_m));
        let step_rad = ic.reacquire_step_deg.max(0.0).to_radians() + 1e-9;
        let agree = self
            .reach_pending
            .iter()
            .all(|(g, _)| (g.turn_rad - h.turn_rad).abs() <= step_rad);
        self.reach_pending.len() >= need
            && agree
            && corrections_agree(
                self.reach_pending.iter().map(|(_, c)| *c),
                ic.gate_recovery_agree_m,
            )
    }

    /// Whether a confirmed re-acquisition hypothesis `h` (matched as `hm`, the INS
    /// now at `now_m`, searched over ±`span_deg`) also has the far confirmation it
    /// needs: none while the heading is not suspect; while suspect,
    /// [`IntegrationConfig::reacquire_confirm_span_m`] when the gap widened the search
    /// ([`IntegrationConfig::reacquire_gap_sigmas`]), else
    /// [`IntegrationConfig::reacquire_confirm_span_narrow_m`] (for turns beyond
    /// [`IntegrationConfig::reacquire_confirm_span_narrow_turn_deg`]).
    pub(super) fn reacquire_far(
        &mut self,
        h: &Hypothesis,
        hm: &Match,
        now_m: [f64; 2],
        span_deg: f64,
    ) -> bool {
        let ic = self.config.integration;
        if !self.heading_suspect {
            return true;
        }
        let narrow = ic.reacquire_gap_sigmas > 0.0 && !(span_deg > ic.reacquire_span_deg);
        if !narrow {
            return !(ic.reacquire_confirm_span_m > 0.0)
                || self.reacquire_found_far(h, hm, now_m, ic.reacquire_confirm_span_m);
        }
        match ic.reacquire_confirm_span_narrow_m {
            // After a bridged gap (not a clipped gyro: no turn variance).
            Some(span_m)
                if self.suspect_turn_var_rad2 > 0.0
                    && h.turn_rad.abs()
                        > ic.reacquire_confirm_span_narrow_turn_deg.to_radians() + 1e-9 =>
            {
                self.reacquire_found_far(h, hm, now_m, span_m)
            }
            _ => true,
        }
    }

    /// [`IntegrationConfig::reacquire_confirm_span_m`]: records the hypothesis `h` a
    /// search found (matched as `hm`, the INS position now `now_m`); true when one found
    /// at least the span walked back agrees with it (turn within one step, the current
    /// INS position mapped within [`IntegrationConfig::reacquire_confirm_agree_m`]).
    fn reacquire_found_far(
        &mut self,
        h: &Hypothesis,
        hm: &Match,
        now_m: [f64; 2],
        span_m: f64,
    ) -> bool {
        let ic = self.config.integration;
        let agree_m = if ic.reacquire_confirm_agree_m > 0.0 {
            ic.reacquire_confirm_agree_m
        } else {
            ic.gate_recovery_agree_m
        };
        FarCheck {
            odo_m: self.odometer_m,
            span_m,
            agree_m,
            step_rad: ic.reacquire_step_deg.max(0.0).to_radians() + 1e-9,
        }
        .found_far(&mut self.reacquire_found, h, hm, now_m)
    }

    /// The confirmation of [`IntegrationConfig::reach_back_confirm_span_m`], as
    /// [`Navigator::reacquire_found_far`] for the reach-back's hypotheses.
    pub(super) fn reach_found_far(&mut self, h: &Hypothesis, hm: &Match, now_m: [f64; 2]) -> bool {
        let ic = self.config.integration;
        FarCheck {
            odo_m: self.odometer_m,
            span_m: ic.reach_back_confirm_span_m,
            agree_m: ic.gate_recovery_agree_m,
            step_rad: ic.reacquire_step_deg.max(0.0).to_radians() + 1e-9,
        }
        .found_far(&mut self.reach_found, h, hm, now_m)
    }

    /// [`IntegrationConfig::suspect_confirm_span_m`]: records the correction of a held or
    /// gated first match; true when an earlier one at least `suspect_confirm_span_m`
    /// walked back agrees with it within [`IntegrationConfig::gate_recovery_agree_m`].
    pub(super) fn held_confirms(&mut self, correction_m: [f64; 2]) -> bool {
        let ic = self.config.integration;
        let now = self.odometer_m;
        // Entries far older than the span would confirm across a long stretch of drift.
        let span_m = self.confirm_span_m();
        let keep_m = 3.0 * span_m;
        self.suspect_held.retain(|(w, _)| now - w <= keep_m);
        let confirmed = self.suspect_held.iter().any(|(w, c)| {
            now - w >= span_m
                && (c[0] - correction_m[0]).hypot(c[1] - correction_m[1])
                    <= ic.gate_recovery_agree_m
        });
        self.suspect_held.push((now, correction_m));
        confirmed
    }

    /// [`IntegrationConfig::suspect_confirm_run`]: extends the run of held or gated first
    /// matches by `correction_m` (dropping its oldest members until all agree with their
    /// mean; the same match seen twice, held then gated, counts once); true when the run
    /// spans at least `suspect_confirm_span_m` walked.
    pub(super) fn run_confirms(&mut self, correction_m: [f64; 2]) -> bool {
        let ic = self.config.integration;
        let span_m = self.confirm_span_m();
        let now = self.odometer_m;
        let seen = self
            .suspect_run
            .last()
            .is_some_and(|(w, c)| *w == now && *c == correction_m);
        if !seen {
            self.suspect_run.push((now, correction_m));
        }
        while !corrections_agree(
            self.suspect_run.iter().map(|(_, c)| *c),
            ic.gate_recovery_agree_m,
        ) {
            self.suspect_run.remove(0);
        }
        self.suspect_run.len() >= 2
            && self
                .suspect_run
                .first()
                .is_some_and(|(w, _)| now - w >= span_m)
    }

    /// Whether a held or gated first match needs [`IntegrationConfig::suspect_confirm_span_m`]
    /// (with [`IntegrationConfig::suspect_confirm_start_only`], only before the first fix).
    pub(super) fn span_applies(&self) -> bool {
        self.confirm_span_m() > 0.0
    }

    /// The span a held or gated first match needs now (0 = none): after the walk's first
    /// fix [`IntegrationConfig::suspect_confirm_span_gap_m`] when set, else
    /// [`IntegrationConfig::suspect_confirm_span_m`] (with
    /// [`IntegrationConfig::suspect_confirm_start_only`], only before the first fix).
    pub(super) fn confirm_span_m(&self) -> f64 {
        let ic = self.config.integration;
        if self.matched_since_start {
            if let Some(span_m) = ic.suspect_confirm_span_gap_m {
                return span_m;
            }
            if ic.suspect_confirm_start_only {
                return 0.0;
            }
        }
        ic.suspect_confirm_span_m
    }

    /// [`IntegrationConfig::suspect_confirm_span_m`]: whether an earlier held or gated
    /// first match confirms this one ([`Navigator::held_confirms`], and with
    /// [`IntegrationConfig::suspect_confirm_run`] also [`Navigator::run_confirms`]).
    pub(super) fn span_confirms(&mut self, correction_m: [f64; 2]) -> bool {
        let far = self.held_confirms(correction_m);
        let run = self.config.integration.suspect_confirm_run && self.run_confirms(correction_m);
        far || run
    }
}

/// A re-acquisition hypothesis: the track turned by `turn_rad` about `centre_m`, then
/// shifted by `shift_m` (zero but for a reach-back, [`IntegrationConfig::reach_back_after`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Hypothesis {
    pub(super) turn_rad: f64,
    pub(super) centre_m: [f64; 2],
    pub(super) shift_m: [f64; 2],
}

impl Hypothesis {
    /// The turn and shift as a rigid transform (eq. 18).
    pub(super) fn rigid(&self) -> Rigid {
        Rigid::about(
            [self.shift_m[0], self.shift_m[1], self.turn_rad],
            self.centre_m,
        )
    }
}

/// Whether the re-acquisition search runs on the `run`-th attempt in a row on which it
/// is due ([`IntegrationConfig::reacquire_every`]); `pending`: the previous search found
/// a candidate that waits for confirmation.
pub(super) fn reacquire_now(ic: &IntegrationConfig, run: usize, pending: bool) -> bool {
    let k = ic.reacquire_every.max(1);
    pending || run <= ic.reacquire_every_after || (run - ic.reacquire_every_after) % k == 0
}

/// Every how many sequence points the reach-back shift of
/// [`IntegrationConfig::reach_back_after`] looks for the nearest covered node (at the
/// default 0.1 m `sequence.spacing_m`: one per metre, about 7 of a 7 m sequence, and the
/// newest; a coarser spacing samples fewer metres' worth).
const REACH_BACK_STRIDE: usize = 10;

/// The re-acquisition span while the heading is suspect, degrees:
/// [`IntegrationConfig::reacquire_span_deg`], widened by
/// [`IntegrationConfig::reacquire_gap_sigmas`] standard deviations of the turn the IMU
/// gaps may hide (variance `gap_turn_var_rad2`), at most 180°.
pub(super) fn suspect_span_deg(ic: &IntegrationConfig, gap_turn_var_rad2: f64) -> f64 {
    if !(ic.reacquire_gap_sigmas > 0.0) {
        return ic.reacquire_span_deg;
    }
    let wide = ic.reacquire_gap_sigmas * gap_turn_var_rad2.max(0.0).sqrt().to_degrees();
    ic.reacquire_span_deg.max(wide).min(180.0)
}

impl Navigator {
    /// [`IntegrationConfig::reacquire_mag_gap_sigmas`]: the re-acquisition span while the
    /// heading is suspect only through gaps whose turns the magnetometer read, degrees;
    /// `None` when off or another fault made it suspect.
    pub(super) fn mag_read_span_deg(&self) -> Option<f64> {
        let ic = &self.config.integration;
        if !(ic.reacquire_mag_gap_sigmas > 0.0)
            || self.suspect_turn_unread
            || !(self.suspect_turn_var_rad2 > 0.0)
        {
            return None;
        }
        let span = ic.reacquire_mag_gap_sigmas * self.suspect_turn_var_rad2.sqrt().to_degrees();
        Some(span.max(ic.reacquire_step_deg).min(ic.reacquire_span_deg))
    }
}

/// How a hypothesis found far back confirms one found now
/// ([`Navigator::reacquire_found_far`], [`Navigator::reach_found_far`]).
#[derive(Debug, Clone, Copy)]
struct FarCheck {
    /// The odometer now, m.
    odo_m: f64,
    /// How far back the confirming hypothesis must have been found at least, m.
    span_m: f64,
    /// How near the two must map the current INS position, m.
    agree_m: f64,
    /// How near their turns must be, rad.
    step_rad: f64,
}

impl FarCheck {
    /// Records the hypothesis `h` a search found (matched as `hm`, the INS position now
    /// `now_m`, at odometer `odo_m`) in `found`; true when one found at least `span_m`
    /// walked back agrees with it (turn within `step_rad`, the current INS position mapped
    /// within `agree_m`). Entries older than three spans are dropped.
    fn found_far(
        &self,
        found: &mut Vec<(f64, f64, Rigid)>,
        h: &Hypothesis,
        hm: &Match,
        now_m: [f64; 2],
    ) -> bool {
        let FarCheck {
            odo_m,
            span_m,
            agree_m,
            step_rad,
        } = *self;
        let t = hm.rigid().after(&h.rigid());
        let z = t.apply(now_m);
        found.retain(|(w, _, _)| odo_m - w <= 3.0 * span_m);
        let confirmed = found.iter().any(|(w, turn, old)| {
            let q = old.apply(now_m);
            odo_m - w >= span_m
                && (turn - h.turn_rad).abs() <= step_rad
                && (q[0] - z[0]).hypot(q[1] - z[1]) <= agree_m
        });
        found.push((odo_m, h.turn_rad, t));
        confirmed
    }
}

//! Faults of the closed loop: the heading made suspect (an IMU gap, a clipped gyro) and the
//! post-fault hypothesis check of [`IntegrationConfig::fault_check_m`] ([`FaultCheck`],
//! [`BeforeFix`]), which may undo a fix the later field fits worse.

use ins_pdr::{MagOutput, MagSample, Pdr};

use super::reacquire::{suspect_span_deg, Hypothesis};
use super::Navigator;
use crate::FusionError;

#[cfg(doc)]
use super::IntegrationConfig;

/// The running post-fault hypothesis check of [`IntegrationConfig::fault_check_m`].
#[derive(Debug, Clone)]
pub(super) struct FaultCheck {
    /// The navigator before the fix, its closed loop (A) PDR alone since.
    pub(super) before: BeforeFix,
    /// The closed loop right after the fix (B), PDR alone since.
    pub(super) after: Pdr,
    /// Metres walked by B since the fix, and B's position at the last counted point.
    walked_m: f64,
    last_xy: Option<[f64; 2]>,
    /// Sums of squared residuals (A, B) over the points covered for both, and their count;
    /// points counted in all.
    ssr: [f64; 2],
    n: usize,
    points: usize,
    /// Points covered for A, for B, and the sum of B's squared residuals over its own.
    covered: [usize; 2],
    ssr_b: f64,
    /// Whether a re-acquisition (or reach-back) started the check.
    reacquired: bool,
    /// [`IntegrationConfig::fault_check_pivot`]: the pivot hypotheses (A turned about the
    /// fault's pivot), PDR alone since, and per hypothesis the sums of squared residuals
    /// (it, B) over the points covered for both and their count.
    pub(super) pivots: Vec<Pdr>,
    pivot_ssr: Vec<([f64; 2], usize)>,
}

impl FaultCheck {
    /// A check starting now: `before` the state saved before the fix, `after` the closed
    /// loop right after it.
    pub(super) fn new(before: BeforeFix, after: Pdr, reacquired: bool) -> Self {
        FaultCheck {
            before,
            after,
            walked_m: 0.0,
            last_xy: None,
            ssr: [0.0; 2],
            n: 0,
            points: 0,
            covered: [0; 2],
            ssr_b: 0.0,
            reacquired,
            pivots: Vec::new(),
            pivot_ssr: Vec::new(),
        }
    }
}

/// The navigator's state a post-fault check saves before a fix
/// ([`IntegrationConfig::fault_check_m`]), restored when the fix is undone.
#[derive(Debug, Clone)]
pub(super) struct BeforeFix {
    /// The closed loop (A).
    pub(super) closed: Pdr,
    walked_since_match_m: f64,
    heading_suspect: bool,
    accepted_since_gap: usize,
    suspect_pivot_m: Option<[f64; 2]>,
    suspect_turn_var_rad2: f64,
    suspect_turn_unread: bool,
    matched_since_start: bool,
}

impl Navigator {
    /// [`IntegrationConfig::fault_check_m`]: checks and undone fixes so far.
    pub fn fault_check_counts(&self) -> (u64, u64) {
        self.fault_check_counts
    }

    /// [`IntegrationConfig::fault_check_pivot`]: of the undone fixes, those undone to a
    /// pivot hypothesis (not A).
    pub fn fault_pivot_undos(&self) -> u64 {
        self.fault_pivot_undos
    }

    /// [`IntegrationConfig::fault_check_m`]: a fault (an IMU or magnetometer gap): the
    /// next fixes may start a check, and a check or ban running does not span it.
    pub(super) fn fault_seen(&mut self) {
        self.fault_armed = SUSPECT_CLEARED_AFTER;
        self.fault_check = None;
        self.fault_banned = None;
    }

    /// [`IntegrationConfig::fault_check_m`]: after a fix is applied, one fewer may start a
    /// check; a large one ends the running check (`ends_check`), and `saved` (the state
    /// before it, when it may start one) starts a check, `reacquired` whether a
    /// re-acquisition or reach-back made the fix.
    pub(super) fn fault_check_after_fix(
        &mut self,
        ends_check: bool,
        saved: Option<BeforeFix>,
        reacquired: bool,
    ) {
        self.fault_armed = self.fault_armed.saturating_sub(1);
        if ends_check {
            self.fault_check = None;
        }
        if let Some(saved) = saved {
            self.start_fault_check(saved, reacquired);
        }
    }

    /// [`IntegrationConfig::fault_check_m`]: starts a check of the fix just applied, `saved`
    /// the closed loop and the navigator's state before it, `reacquired` whether a
    /// re-acquisition (or reach-back) made the fix.
    pub(super) fn start_fault_check(&mut self, saved: BeforeFix, reacquired: bool) {
        self.fault_check_counts.0 += 1;
        self.fault_banned = None;
        let mut fc = FaultCheck::new(saved, self.closed.clone(), reacquired);
        fc.pivots = self.fault_pivots(&fc.before);
        fc.pivot_ssr = vec![([0.0; 2], 0); fc.pivots.len()];
        self.fault_check = Some(Box::new(fc));
    }

    /// [`IntegrationConfig::fault_check_pivot`]: the closed loop before the fix turned
    /// about the fault's pivot by each turn the re-acquisition searches there (0
    /// excluded: that is A); none when off or the heading was not suspect.
    fn fault_pivots(&self, before: &BeforeFix) -> Vec<Pdr> {
        let ic = self.config.integration;
        let (true, true, Some(centre), Some((pos, heading))) = (
            ic.fault_check_pivot,
            before.heading_suspect,
            before.suspect_pivot_m,
            before.closed.pose(),
        ) else {
            return Vec::new();
        };
        if !(ic.reacquire_step_deg > 0.0) {
            return Vec::new();
        }
        let span_deg = suspect_span_deg(&ic, before.suspect_turn_var_rad2);
        let n = (span_deg.min(180.0) / ic.reacquire_step_deg).floor() as i64;
        let mut out = Vec::new();
        for k in (-n..=n).filter(|&k| k != 0) {
            let turn_rad = (k as f64 * ic.reacquire_step_deg).to_radians();
            if k == n && turn_rad >= std::f64::consts::PI - 1e-9 {
                continue;
            }
            let h = Hypothesis {
                turn_rad,
                centre_m: centre,
                shift_m: [0.0; 2],
            };
            let p = h.rigid().apply([pos[0], pos[1]]);
            let mut c = before.closed.clone();
            if c.reset_pose([p[0], p[1], pos[2]], heading + turn_rad)
                .is_ok()
            {
                out.push(c);
            }
        }
        out
    }

    /// [`IntegrationConfig::fault_check_hold`]: whether the running check (if any) holds
    /// the closed loop's matches.
    pub(super) fn fault_check_holds(&self) -> bool {
        let ic = &self.config.integration;
        ic.fault_check_hold
            && self
                .fault_check
                .as_ref()
                .is_some_and(|fc| fc.reacquired || !ic.fault_check_hold_reacquired_only)
    }

    /// The state a check saves before a fix (B, the closed loop after it, taken by
    /// `start_fault_check`).
    pub(super) fn fault_check_saved(&self) -> BeforeFix {
        BeforeFix {
            closed: self.closed.clone(),
            walked_since_match_m: self.walked_since_match_m,
            heading_suspect: self.heading_suspect,
            accepted_since_gap: self.accepted_since_gap,
            suspect_pivot_m: self.suspect_pivot_m,
            suspect_turn_var_rad2: self.suspect_turn_var_rad2,
            suspect_turn_unread: self.suspect_turn_unread,
            matched_since_start: self.matched_since_start,
        }
    }

    /// [`IntegrationConfig::fault_check_m`]: feeds magnetometer sample `m` to the check's
    /// two PDRs (and the banned one), scores the point, and decides at the span's end.
    pub(super) fn fault_check_mag(&mut self, m: &MagSample) -> Result<(), FusionError> {
        if self.fault_banned.is_none() && self.fault_check.is_none() {
            return Ok(());
        }
        self.fault_check_mag_running(m)
    }

    /// [`Navigator::fault_check_mag`] while a check or a ban runs. Kept out of line: an
    /// undone fix moves whole PDRs, and inlined into [`Navigator::push`] that made every
    /// sample probe 76 KiB of stack.
    #[inline(never)]
    fn fault_check_mag_running(&mut self, m: &MagSample) -> Result<(), FusionError> {
        let check_m = self.config.integration.fault_check_m;
        if let Some((bp, walked, last)) = self.fault_banned.as_mut() {
            if let Some(o) = bp.push_mag(m)? {
                let p = [o.pos_n_m[0], o.pos_n_m[1]];
                if let Some(q) = *last {
                    *walked += (p[0] - q[0]).hypot(p[1] - q[1]);
                }
                *last = Some(p);
            }
            if *walked >= check_m {
                self.fault_banned = None;
            }
        }
        let Some(fc) = self.fault_check.as_mut() else {
            return Ok(());
        };
        let oa = fc.before.closed.push_mag(m)?;
        let ob = fc.after.push_mag(m)?;
        let mut oc = Vec::with_capacity(fc.pivots.len());
        for p in fc.pivots.iter_mut() {
            oc.push(p.push_mag(m)?);
        }
        if let (Some(oa), Some(ob)) = (oa, ob) {
            self.fault_check_point(&oa, &ob, &oc);
        }
        Ok(())
    }

    /// [`IntegrationConfig::fault_check_m`]: scores the point of A's output `oa` and B's
    /// `ob` (one every 0.1 m B walks) and, at the span's end, undoes the fix if A explains
    /// the field better (or, with [`IntegrationConfig::fault_check_pivot`], to the best of
    /// A and the pivot hypotheses, whose outputs are `oc`).
    pub(super) fn fault_check_point(
        &mut self,
        oa: &MagOutput,
        ob: &MagOutput,
        oc: &[Option<MagOutput>],
    ) {
        let ic = self.config.integration;
        if !(ic.fault_check_m > 0.0) {
            self.fault_check = None;
            return;
        }
        let off = self.applied_walk_offset_ut().unwrap_or([0.0; 2]);
        let (Some(fc), Some(map)) = (self.fault_check.as_mut(), self.levels.first()) else {
            return;
        };
        let pb = [ob.pos_n_m[0], ob.pos_n_m[1]];
        if let Some(q) = fc.last_xy {
            let step_m = (pb[0] - q[0]).hypot(pb[1] - q[1]);
            if step_m < 0.1 {
                return;
            }
            fc.walked_m += step_m;
        }
        fc.last_xy = Some(pb);
        fc.points += 1;
        // The squared residual of `[m_h, m_v]` against the map (`None` off the coverage).
        let residual2 = |o: &MagOutput| {
            map.sample(o.pos_n_m[0], o.pos_n_m[1]).map(|s| {
                let r0 = f64::from(s.value[0]) - (o.feature_ut[0] - off[0]);
                let r1 = f64::from(s.value[1]) - (o.feature_ut[1] - off[1]);
                r0 * r0 + r1 * r1
            })
        };
        let (ra, rb) = (residual2(oa), residual2(ob));
        fc.covered[0] += usize::from(ra.is_some());
        fc.covered[1] += usize::from(rb.is_some());
        fc.ssr_b += rb.unwrap_or(0.0);
        if let (Some(ra), Some(rb)) = (ra, rb) {
            fc.ssr[0] += ra;
            fc.ssr[1] += rb;
            fc.n += 1;
        }
        if let Some(rb) = rb {
            for (s, o) in fc.pivot_ssr.iter_mut().zip(oc) {
                if let Some(rc) = o.as_ref().and_then(&residual2) {
                    s.0[0] += rc;
                    s.0[1] += rb;
                    s.1 += 1;
                }
            }
        }
        if fc.walked_m < ic.fault_check_m {
            return;
        }
        let Some(mut fc) = self.fault_check.take() else {
            return;
        };
        // A verdict against A needs half the span's points covered for both.
        let mse_b = fc.ssr_b / fc.covered[1].max(1) as f64;
        let a_wins =
            2 * fc.n >= fc.points && fc.n > 0 && fc.ssr[0] < ic.fault_check_ratio * fc.ssr[1];
        // The pivot hypotheses beating B by the ratio, the best by its ratio to B (A's
        // ratio as the one to beat when A wins).
        let ratio = |(s, n): ([f64; 2], usize)| {
            (2 * n >= fc.points && n > 0 && s[0] < ic.fault_check_ratio * s[1])
                .then(|| s[0] / s[1].max(1e-12))
        };
        let mut best: Option<(usize, f64)> = None;
        for (i, s) in fc.pivot_ssr.iter().enumerate() {
            if let Some(r) = ratio(*s) {
                if best.is_none_or(|(_, b)| r < b) {
                    best = Some((i, r));
                }
            }
        }
        let a_ratio = a_wins.then(|| fc.ssr[0] / fc.ssr[1].max(1e-12));
        if let Some((i, r)) = best {
            if a_ratio.is_none_or(|a| r < a) {
                // The pivot hypothesis takes A's place.
                fc.before.closed = fc.pivots.swap_remove(i);
                self.fault_pivot_undos += 1;
                self.undo_fix(*fc);
                return;
            }
        }
        let undo = a_wins
            || ic
                .fault_check_max_mse_ut2
                .is_some_and(|x| 2 * fc.covered[1] >= fc.points && mse_b > x);
        if undo {
            self.undo_fix(*fc);
        }
    }

    /// [`IntegrationConfig::fault_check_m`]: the check found the fix worse than the state
    /// before it: the closed loop becomes that state as the PDR propagated it.
    fn undo_fix(&mut self, fc: FaultCheck) {
        self.fault_check_counts.1 += 1;
        let before = fc.before;
        self.closed = before.closed;
        if self.config.integration.fault_check_ban_m > 0.0 {
            let last = fc.after.pose().map(|(p, _)| [p[0], p[1]]);
            self.fault_banned = Some((Box::new(fc.after), 0.0, last));
        }
        self.closed_sequence.clear();
        self.last_closed_xy = None;
        self.walked_since_match_m = before.walked_since_match_m + fc.walked_m;
        self.heading_suspect = before.heading_suspect;
        self.accepted_since_gap = before.accepted_since_gap;
        self.suspect_pivot_m = before.suspect_pivot_m;
        self.suspect_turn_var_rad2 = before.suspect_turn_var_rad2;
        self.suspect_turn_unread = before.suspect_turn_unread;
        self.matched_since_start = before.matched_since_start;
        self.fault_armed = SUSPECT_CLEARED_AFTER;
        self.scale_anchor = None;
        self.output_offset_m = [0.0; 2];
        self.matched_since_output = true;
        self.forget_match_runs();
        self.reacquire_found.clear();
        self.reach_pending.clear();
        self.reach_found.clear();
        self.suspect_pending = None;
        self.suspect_held.clear();
        self.suspect_run.clear();
        self.off_cover_run = 0;
        self.field_deferred_t_s = None;
        self.last_fix_reacquired = false;
    }

    /// [`IntegrationConfig::fault_check_ban_m`]: whether fix `z` puts the walker near the
    /// undone hypothesis.
    pub(super) fn fault_banned_near(&self, z: [f64; 2]) -> bool {
        let r = self.config.integration.fault_check_ban_m;
        self.fault_banned.as_ref().is_some_and(|(bp, _, _)| {
            bp.pose()
                .is_some_and(|(p, _)| (p[0] - z[0]).hypot(p[1] - z[1]) <= r)
        })
    }

    pub(super) fn mark_heading_suspect(&mut self) {
        if !self.heading_suspect {
            self.suspect_pivot_m = self.closed.state().map(|s| [s.pos_n_m[0], s.pos_n_m[1]]);
            self.suspect_turn_var_rad2 = 0.0;
            self.suspect_turn_unread = false;
        }
        self.heading_suspect = true;
        self.accepted_since_gap = 0;
        self.fault_armed = SUSPECT_CLEARED_AFTER;
        self.suspect_pending = None;
        self.suspect_held.clear();
        self.suspect_run.clear();
        self.reacquire_found.clear();
        self.attempts_since_suspect = 0;
        self.reacquire_run = 0;
    }

    /// Counts the gyro samples the closed loop's PDR flags clipped; the start of a run
    /// makes the heading suspect.
    pub(super) fn watch_gyro_clipping(&mut self) {
        let clipped = self.closed.gyro_clipped();
        if clipped && !self.gyro_clipping {
            // The run's first samples count too.
            self.inputs.gyro_clipped_samples += self.config.pdr.clip_run as u64;
            self.mark_heading_suspect();
            self.suspect_turn_unread = true;
        } else if clipped {
            self.inputs.gyro_clipped_samples += 1;
        }
        self.gyro_clipping = clipped;
    }
}

/// Accepted closed-loop matches after a bridged IMU gap before its heading is trusted
/// again (re-acquisition then searches only within the filter's heading sigma).
pub(super) const SUSPECT_CLEARED_AFTER: usize = 5;

//! The open loop (`mm`): the INS track placed on the map by its accepted matches
//! ([`OpenLoop`]), and the placement's gate with its recovery ([`OpenGate`],
//! [`IntegrationConfig::open_loop_gate`]).

use ins_pdr::MagOutput;
use mm_gn::{RejectReason, Rigid2 as Rigid, Sequence};

use super::closed_loop::horizontal;
use super::matching::{corrections_agree, mahalanobis2, psd_part};
use super::{IntegrationConfig, MatchEvent, Navigator, Solution};
use crate::FusionError;

/// Open-loop (`mm`) bookkeeping.
#[derive(Debug, Clone)]
pub(super) struct OpenLoop {
    pub(super) sequence: Sequence,
    /// Latest accepted placement of the INS track.
    pub(super) placement: Rigid,
    /// Whether any match was accepted yet.
    pub(super) placed: bool,
    /// INS horizontal position covariance when the placement was last updated, and the
    /// match covariance then: the placement's uncertainty grows by the INS's since then.
    pub(super) ins_cov_at_placement: [[f64; 2]; 2],
    pub(super) match_cov_at_placement: [[f64; 2]; 2],
    /// INS distance walked since the placement last moved, metres, and the INS position
    /// it was last measured from.
    pub(super) walked_since_placement_m: f64,
    pub(super) last_xy: Option<[f64; 2]>,
    /// Placements proposed by the gated matches since the placement last moved, newest
    /// last, and a buffer for where they put the newest point.
    pub(super) gated_placements: Vec<Rigid>,
    pub(super) gated_points_buf: Vec<[f64; 2]>,
    pub(super) points_buf: Vec<[f64; 2]>,
    pub(super) features_buf: Vec<[f64; 2]>,
}

impl Navigator {
    pub(super) fn open_loop_mag(&mut self, out: &MagOutput) -> Result<(), FusionError> {
        if self.ins.ekf().is_none() {
            return Ok(());
        }
        let p = [out.pos_n_m[0], out.pos_n_m[1]];
        // A rigid placement keeps distances: the INS track's is the placed one's.
        if let Some(q) = self.open.last_xy {
            self.open.walked_since_placement_m += (p[0] - q[0]).hypot(p[1] - q[1]);
        }
        self.open.last_xy = Some(p);
        let trigger = match self.open.sequence.push(out.t_s, p, out.feature_ut) {
            Ok(t) => t,
            Err(_) => return Ok(()),
        };
        if !trigger {
            return Ok(());
        }
        // The full state only when a match is due (the sequence does not touch the INS).
        let Some(state) = self.ins.state() else {
            return Ok(());
        };
        // Place the raw INS sequence by the latest accepted transform, then match.
        let placement = self.open.placement;
        self.open.points_buf.clear();
        self.open.features_buf.clear();
        for q in self.open.sequence.iter() {
            self.open.points_buf.push(placement.apply(q.position_m));
            self.open.features_buf.push(q.feature_ut);
        }
        // Uncertainty of the placement now: the match's then plus the INS growth since
        // (before the first match: the INS's own).
        let c = horizontal(&state.pos_cov_m2);
        let cov = if self.open.placed {
            let c0 = self.open.ins_cov_at_placement;
            let r = self.open.match_cov_at_placement;
            // The growth since the placement: a difference of two covariances, PSD only
            // if the INS covariance grew in every direction (after a bridged IMU gap a
            // step update can shrink one direction below its old value).
            let growth = psd_part([0, 1].map(|i| [0, 1].map(|j| c[i][j] - c0[i][j])));
            [0, 1].map(|i| [0, 1].map(|j| growth[i][j] + r[i][j]))
        } else {
            c
        };
        let ic = self.config.integration;
        let prior = if ic.open_loop_gate {
            let grown = (ic.open_prior_growth_per_m * self.open.walked_since_placement_m).powi(2);
            self.prior_from([
                [cov[0][0] + grown, cov[0][1]],
                [cov[1][0], cov[1][1] + grown],
            ])
        } else {
            self.prior_from(cov)
        };
        let m = self.matcher.match_points(
            &self.levels,
            &self.open.points_buf,
            &self.open.features_buf,
            Some(&prior),
        )?;
        let predicted = self.open.points_buf.last().copied().unwrap_or(p);
        let t_s = self.open.sequence.newest().map_or(out.t_s, |q| q.t_s);
        let mut event = MatchEvent::attempt(t_s, Solution::Mm, &m, predicted);
        // The matcher's own jump gate is the last of its checks: a match it refused only
        // for the jump is, for the open loop's gate, a gated match like any other.
        let jumped = m.verdict == mm_gn::Verdict::Rejected(RejectReason::JumpTooLarge);
        if m.verdict.is_accepted() || (ic.open_loop_gate && jumped) {
            let r = self.match_covariance(&m);
            let proposed = m.rigid().after(&placement);
            let verdict = if ic.open_loop_gate {
                let newest = self.open.sequence.newest().map_or(p, |q| q.position_m);
                let s = psd_part(cov);
                let s = [0, 1].map(|i| [0, 1].map(|j| s[i][j] + r[i][j]));
                self.open
                    .gate(proposed, predicted, m.position_m, newest, s, &ic)
            } else {
                OpenGate::Passed
            };
            match verdict {
                OpenGate::Passed | OpenGate::Recovered => {
                    self.open.placement = proposed;
                    self.open.placed = true;
                    self.open.ins_cov_at_placement = c;
                    self.open.match_cov_at_placement = r;
                    self.open.walked_since_placement_m = 0.0;
                    self.open.gated_placements.clear();
                    event.accepted = true;
                    event.reject = None;
                    event.recovered = verdict == OpenGate::Recovered;
                }
                OpenGate::Gated => event.gated = true,
            }
        }
        self.events.push(event);
        Ok(())
    }
}

/// What the open loop's gate made of a match the matcher accepted.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum OpenGate {
    /// Inside the gate: the placement moves.
    Passed,
    /// Outside, but it and the gated matches before it agree: the placement moves.
    Recovered,
    /// Outside: the placement stays.
    Gated,
}

impl OpenLoop {
    /// The gate of [`IntegrationConfig::open_loop_gate`]: `proposed` is the placement
    /// the match implies, which moves the newest point from `predicted_m` to
    /// `matched_m`; `s_m2` is the covariance of that move (placement's plus match's);
    /// `newest_ins_m` the newest point on the INS track, where the recovery compares
    /// the gated placements. Records a gated placement for the recovery.
    pub(super) fn gate(
        &mut self,
        proposed: Rigid,
        predicted_m: [f64; 2],
        matched_m: [f64; 2],
        newest_ins_m: [f64; 2],
        s_m2: [[f64; 2]; 2],
        ic: &IntegrationConfig,
    ) -> OpenGate {
        let moved = [matched_m[0] - predicted_m[0], matched_m[1] - predicted_m[1]];
        if mahalanobis2(moved, s_m2) <= ic.gate_mahalanobis2 {
            return OpenGate::Passed;
        }
        let n = ic.open_gate_recovery_matches;
        if n == 0 {
            return OpenGate::Gated;
        }
        if self.gated_placements.len() >= n {
            self.gated_placements.remove(0);
        }
        self.gated_placements.push(proposed);
        if self.gated_placements.len() < n {
            return OpenGate::Gated;
        }
        self.gated_points_buf.clear();
        self.gated_points_buf
            .extend(self.gated_placements.iter().map(|t| t.apply(newest_ins_m)));
        if corrections_agree(
            self.gated_points_buf.iter().copied(),
            ic.gate_recovery_agree_m,
        ) {
            OpenGate::Recovered
        } else {
            OpenGate::Gated
        }
    }
}

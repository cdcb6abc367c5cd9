//! The closed loop's match attempts and what decides on their fixes: the prior, the match
//! noise and the gate's, the gate recoveries, the poor-fit consensus, the vote of refused
//! candidates, and the 2 x 2 helpers they share.

use mm_gn::{Match, Prior, RejectReason, SeqPoint};

use super::{IntegrationConfig, Navigator, Solution};
use crate::FusionError;

impl Navigator {
    /// A prior for the matcher's jump gate from a horizontal covariance, floored.
    pub(super) fn prior_from(&self, cov_m2: [[f64; 2]; 2]) -> Prior {
        let f = self.config.integration.prior_sigma_floor_m.powi(2);
        // The EKF's covariance can lose positive semi-definiteness by rounding after
        // many updates; the matcher refuses such a prior.
        let cov_m2 = psd_part(cov_m2);
        let off = 0.5 * (cov_m2[0][1] + cov_m2[1][0]);
        Prior {
            position_cov_m2: [[cov_m2[0][0] + f, off], [off, cov_m2[1][1] + f]],
            heading_sigma_rad: None,
            trials_heading_sigma_rad: None,
        }
    }

    /// R for the EKF from a match: scaled `σ² H⁻¹`, floored.
    pub(super) fn match_covariance(&self, m: &Match) -> [[f64; 2]; 2] {
        let ic = &self.config.integration;
        let c = m.position_covariance_m2;
        let f = ic.match_sigma_floor_m.powi(2);
        let off = 0.5 * (c[(0, 1)] + c[(1, 0)]) * ic.match_cov_scale;
        [
            [c[(0, 0)] * ic.match_cov_scale + f, off],
            [off, c[(1, 1)] * ic.match_cov_scale + f],
        ]
    }

    /// R for the closed loop's EKF from a match: [`Navigator::match_covariance`], or
    /// with [`IntegrationConfig::match_cov_shape_gamma`] floored with its shape kept (the
    /// open loop's placement gate keeps the isotropic form).
    pub(super) fn closed_match_covariance(&self, m: &Match) -> [[f64; 2]; 2] {
        let ic = &self.config.integration;
        if ic.match_cov_shape_gamma > 0.0 {
            let c = m.position_covariance_m2;
            let shaped = shaped_match_covariance(
                [[c[(0, 0)], c[(0, 1)]], [c[(1, 0)], c[(1, 1)]]],
                ic.match_cov_scale,
                ic.match_sigma_floor_m.powi(2),
                ic.match_cov_shape_gamma,
                ic.match_cov_shape_max_ratio,
            );
            if let Some(r) = shaped {
                return r;
            }
        }
        self.match_covariance(m)
    }

    /// The closed loop's gate noise of a match's position: its R (the shaped one with
    /// [`IntegrationConfig::match_cov_shape_in_gate`]) plus the gate's floor
    /// [`IntegrationConfig::gate_floor_m`].
    pub(super) fn gate_noise(&self, m: &Match) -> [[f64; 2]; 2] {
        let ic = &self.config.integration;
        let r = if ic.match_cov_shape_in_gate {
            self.closed_match_covariance(m)
        } else {
            self.match_covariance(m)
        };
        floored_gate_noise(r, ic.gate_floor_m)
    }

    /// Records the correction of a match the EKF gate refused; true when the last
    /// [`IntegrationConfig::gate_recovery_matches`] such corrections (with no accepted
    /// match between them) all lie within [`IntegrationConfig::gate_recovery_agree_m`]
    /// of their mean.
    pub(super) fn gate_recovery(&mut self, correction_m: [f64; 2]) -> bool {
        let ic = self.config.integration;
        agreeing_run(
            &mut self.gated_corrections,
            ic.gate_recovery_matches,
            correction_m,
            ic.gate_recovery_agree_m,
        )
    }

    /// [`IntegrationConfig::refused_vote_recovers`]: records the correction of a voted fix
    /// the EKF gate refused; whether it and the gated voted fixes right before it are
    /// enough and agree.
    pub(super) fn vote_recovery(&mut self, correction_m: [f64; 2]) -> bool {
        let ic = self.config.integration;
        agreeing_run(
            &mut self.vote_gated,
            ic.refused_vote_recovers,
            correction_m,
            ic.gate_recovery_agree_m,
        )
    }

    /// Whether the closed loop's attempt matches the longer window
    /// ([`IntegrationConfig::locked_window_m`]): it is full, the heading is not suspect and
    /// the last [`IntegrationConfig::locked_window_after_accepted`] attempts were accepted.
    fn locked_window(&self) -> bool {
        let after = self.config.integration.locked_window_after_accepted;
        let seq = &self.closed_sequence;
        seq.history_capacity() > seq.capacity()
            && seq.history_is_full()
            && !self.heading_suspect
            && self.last_closed_accepted(after)
    }

    /// Whether the last `n` closed-loop attempts were all accepted.
    pub(super) fn last_closed_accepted(&self, n: usize) -> bool {
        let mut recent = self
            .events
            .iter()
            .rev()
            .filter(|e| e.solution == Solution::MmIns)
            .take(n);
        recent.clone().count() == n && recent.all(|e| e.accepted)
    }

    /// [`IntegrationConfig::poor_fit_consensus`]: for a closed-loop attempt `m` refused
    /// for its fit, the re-match, when it and the poor-fit attempts right before it agree
    /// on the correction of the filter position `now`.
    pub(super) fn poor_fit_consensus(
        &mut self,
        m: &Match,
        prior: &Prior,
        now: [f64; 2],
    ) -> Result<Option<Match>, FusionError> {
        let need = self.config.integration.poor_fit_consensus;
        let refused_for_fit = match m.verdict {
            mm_gn::Verdict::Rejected(RejectReason::PoorFit) => true,
            mm_gn::Verdict::Rejected(RejectReason::ResidualTooHigh) => {
                self.config.integration.poor_fit_offset
            }
            _ => false,
        };
        if need == 0 || self.lenient_matcher.is_none() || !refused_for_fit {
            self.poor_fit_pending.clear();
            return Ok(None);
        }
        let lm = self.match_closed_with(prior, true)?;
        if !lm.verdict.is_accepted() {
            self.poor_fit_pending.clear();
            return Ok(None);
        }
        let z = lm.transform(now);
        if self.poor_fit_pending.len() >= need {
            self.poor_fit_pending.remove(0);
        }
        self.poor_fit_pending.push([z[0] - now[0], z[1] - now[1]]);
        let agree_m = self.config.integration.gate_recovery_agree_m;
        if self.poor_fit_pending.len() >= need
            && corrections_agree(self.poor_fit_pending.iter().copied(), agree_m)
        {
            self.poor_fit_pending.clear();
            return Ok(Some(lm));
        }
        Ok(None)
    }

    /// [`IntegrationConfig::refused_vote_matches`]: when the refused candidate `m` of
    /// this attempt, with the voting candidates before it, carries a fix for the filter
    /// position `now`, the shift to add to `m`'s own
    /// ([`IntegrationConfig::refused_vote_mean`]; zero without).
    pub(super) fn refused_vote(&mut self, m: &Match, now: [f64; 2]) -> Option<[f64; 2]> {
        let ic = self.config.integration;
        let need = ic.refused_vote_matches;
        if need == 0 {
            return None;
        }
        let attempt = self.closed_attempts;
        let window = ic.refused_vote_attempts.max(1) as u64;
        self.vote_pending.retain(|(k, _)| attempt - k < window);
        // (A `FlatProfile` refusal has no covariance yet: it could never be sharp.)
        let fit_reason = matches!(
            m.verdict,
            mm_gn::Verdict::Rejected(RejectReason::PoorFit | RejectReason::NotConverged)
        );
        if !fit_reason || self.heading_suspect || !m.position_m.iter().all(|v| v.is_finite()) {
            return None;
        }
        // A sharp candidate that needs little turn: cheap checks before the contrast.
        let sigma_m = m.axis_sigma_max_m();
        if !(m.xi[2].abs().to_degrees() <= ic.refused_vote_max_turn_deg
            && sigma_m <= ic.refused_vote_max_sigma_m)
        {
            return None;
        }
        if let Some(max_contrast) = ic.refused_vote_max_contrast {
            let map0 = self.levels.first()?;
            let off = self.applied_walk_offset_ut().unwrap_or([0.0; 2]);
            offset_points_into(
                self.closed_sequence.iter(),
                off,
                &mut self.offset_points,
                &mut self.offset_features,
            );
            let contrast =
                self.matcher
                    .contrast_of(map0, &self.offset_points, &self.offset_features, m);
            if !contrast.is_some_and(|c| c <= max_contrast) {
                return None;
            }
        }
        let z = m.transform(now);
        let c = [z[0] - now[0], z[1] - now[1]];
        self.vote_pending.push((attempt, c));
        let agree_m = ic.refused_vote_agree_m.unwrap_or(ic.gate_recovery_agree_m);
        // The candidates within `agree_m` of the newest one's correction, then the check
        // on their mean.
        let near = || {
            self.vote_pending
                .iter()
                .filter(move |(_, d)| (d[0] - c[0]).hypot(d[1] - c[1]) <= agree_m)
        };
        let count = near().count();
        let oldest = near().map(|(k, _)| *k).min().unwrap_or(attempt);
        let fires = count >= need
            && attempt - oldest >= ic.refused_vote_span as u64
            && corrections_agree(near().map(|(_, d)| *d), agree_m);
        if !fires {
            return None;
        }
        if !ic.refused_vote_mean {
            return Some([0.0; 2]);
        }
        let k = count as f64;
        let mean = near().fold([0.0; 2], |a, (_, d)| [a[0] + d[0] / k, a[1] + d[1] / k]);
        Some([mean[0] - c[0], mean[1] - c[1]])
    }

    /// The closed-loop sequence matched with `prior`, its features less the walk offset
    /// ([`IntegrationConfig::walk_offset_sigma_ut`]) when that is tracked.
    pub(super) fn match_closed(&mut self, prior: &Prior) -> Result<Match, FusionError> {
        self.match_closed_with(prior, false)
    }

    /// [`Self::match_closed`], with the re-matcher of
    /// [`IntegrationConfig::poor_fit_consensus`] when `lenient` (and it exists).
    fn match_closed_with(&mut self, prior: &Prior, lenient: bool) -> Result<Match, FusionError> {
        let after = self.config.integration.tracking_after_accepted;
        let retries = self.config.integration.tracking_retries_after_rejection;
        let max_correction_m = self.config.integration.tracking_max_correction_m;
        let tracking = after > 0
            && !self.heading_suspect
            && (max_correction_m <= 0.0
                || (!self.last_fix_reacquired && self.last_correction_m <= max_correction_m))
            && (self.last_closed_accepted(after)
                || (retries > 0
                    && accepted_before_rejections(
                        self.events
                            .iter()
                            .rev()
                            .filter(|e| e.solution == Solution::MmIns)
                            .map(|e| e.accepted),
                        after,
                        retries,
                    )));
        let offset = self.applied_walk_offset_ut();
        self.tracking_attempts += u64::from(tracking);
        let suspect = self.suspect_or_lost();
        let locked = !lenient && self.locked_window();
        self.locked_window_attempts += u64::from(locked);
        let matcher = match (lenient, self.lenient_matcher.as_mut()) {
            (true, Some(l)) => l,
            _ if tracking => &mut self.tracking_matcher,
            _ => match self.suspect_matcher.as_mut() {
                Some(s) if suspect => s,
                _ => &mut self.matcher,
            },
        };
        let seq = &self.closed_sequence;
        let Some(off) = offset else {
            return Ok(match locked {
                true => matcher.match_history(&self.levels, seq, Some(prior))?,
                false => matcher.match_sequence(&self.levels, seq, Some(prior))?,
            });
        };
        let (points, features) = (&mut self.offset_points, &mut self.offset_features);
        match locked {
            true => offset_points_into(seq.history_iter(), off, points, features),
            false => offset_points_into(seq.iter(), off, points, features),
        }
        let mut m = matcher.match_points(
            &self.levels,
            &self.offset_points,
            &self.offset_features,
            Some(prior),
        )?;
        m.t_s = seq.newest().map(|q| q.t_s);
        Ok(m)
    }
}

/// `dᵀ S⁻¹ d` for a symmetric 2 x 2 `s`; infinite when `s` is not positive definite.
pub(super) fn mahalanobis2(d: [f64; 2], s: [[f64; 2]; 2]) -> f64 {
    let off = 0.5 * (s[0][1] + s[1][0]);
    let det = s[0][0] * s[1][1] - off * off;
    if !(det > 0.0 && s[0][0] > 0.0) {
        return f64::INFINITY;
    }
    (s[1][1] * d[0] * d[0] - 2.0 * off * d[0] * d[1] + s[0][0] * d[1] * d[1]) / det
}

/// Keeps the last `n` corrections in `run` (`correction_m` the newest); true when there
/// are `n` and they all lie within `agree_m` of their mean. `n` = 0: never (and `run`
/// untouched).
pub(super) fn agreeing_run(
    run: &mut Vec<[f64; 2]>,
    n: usize,
    correction_m: [f64; 2],
    agree_m: f64,
) -> bool {
    if n == 0 {
        return false;
    }
    if run.len() >= n {
        run.remove(0);
    }
    run.push(correction_m);
    run.len() >= n && corrections_agree(run.iter().copied(), agree_m)
}

/// Whether every correction lies within `agree_m` of their mean (false when empty).
pub(super) fn corrections_agree<I>(corrections_m: I, agree_m: f64) -> bool
where
    I: Iterator<Item = [f64; 2]> + Clone,
{
    let n = corrections_m.clone().count();
    if n == 0 {
        return false;
    }
    let k = n as f64;
    let mean = corrections_m
        .clone()
        .fold([0.0, 0.0], |a, c| [a[0] + c[0] / k, a[1] + c[1] / k]);
    corrections_m
        .into_iter()
        .all(|c| (c[0] - mean[0]).hypot(c[1] - mean[1]) <= agree_m)
}

/// [`IntegrationConfig::tracking_retries_after_rejection`]: whether the attempts'
/// verdicts `accepted_newest_first` begin with 1 to `retries` rejections followed by `n`
/// accepted ones.
pub(super) fn accepted_before_rejections<I>(
    accepted_newest_first: I,
    n: usize,
    retries: usize,
) -> bool
where
    I: IntoIterator<Item = bool>,
{
    let mut rejected = 0;
    let mut accepted = 0;
    for ok in accepted_newest_first {
        if ok {
            accepted += 1;
            if accepted == n {
                break;
            }
        } else if accepted > 0 {
            return false;
        } else {
            rejected += 1;
            if rejected > retries {
                return false;
            }
        }
    }
    n > 0 && rejected > 0 && accepted == n
}

/// The closed loop's prior growth after `walked_m` metres without an accepted match
/// ([`IntegrationConfig::prior_growth_per_m`], capped at
/// [`IntegrationConfig::prior_growth_max_m`]), metres.
pub(super) fn prior_growth_m(ic: &IntegrationConfig, walked_m: f64) -> f64 {
    let grown_m = ic.prior_growth_per_m * walked_m;
    if ic.prior_growth_max_m > 0.0 {
        grown_m.min(ic.prior_growth_max_m)
    } else {
        grown_m
    }
}

/// A match's R plus the gate's floor `floor_m` on the diagonal.
pub(super) fn floored_gate_noise(r: [[f64; 2]; 2], floor_m: f64) -> [[f64; 2]; 2] {
    let f = floor_m.powi(2);
    [[r[0][0] + f, r[0][1]], [r[1][0], r[1][1] + f]]
}

/// The positive semi-definite part of a symmetric 2 x 2 matrix (negative eigenvalues set
/// to zero).
pub(crate) fn psd_part(m: [[f64; 2]; 2]) -> [[f64; 2]; 2] {
    let (a, d) = (m[0][0], m[1][1]);
    let b = 0.5 * (m[0][1] + m[1][0]);
    let mean = 0.5 * (a + d);
    let r = (0.25 * (a - d) * (a - d) + b * b).sqrt();
    let (hi, lo) = (mean + r, mean - r);
    if !(lo < 0.0) {
        return [[a, b], [b, d]];
    }
    if !(hi > 0.0) {
        return [[0.0; 2]; 2];
    }
    // M − lo·I = (hi − lo) v vᵀ, so hi v vᵀ = hi / (hi − lo) (M − lo·I).
    let k = hi / (hi - lo);
    [[k * (a - lo), k * b], [k * b, k * (d - lo)]]
}

/// [`IntegrationConfig::match_cov_shape_gamma`]: the match noise with the axes of the
/// matcher's covariance `c`, its strong axis at `scale · λ_min + floor2` and its weak axis
/// at that times `min((λ_max / λ_min)^γ, max_ratio²)` (variances). `None` for a
/// non-finite `c` or result (the caller then uses the isotropic form).
pub(crate) fn shaped_match_covariance(
    c: [[f64; 2]; 2],
    scale: f64,
    floor2: f64,
    gamma: f64,
    max_ratio: f64,
) -> Option<[[f64; 2]; 2]> {
    if !c.iter().flatten().all(|v| v.is_finite()) {
        return None;
    }
    let c = psd_part(c);
    let (a, d, b) = (c[0][0], c[1][1], 0.5 * (c[0][1] + c[1][0]));
    let mean = 0.5 * (a + d);
    let r = (0.25 * (a - d) * (a - d) + b * b).sqrt();
    let (hi, lo) = (mean + r, (mean - r).max(0.0));
    let strong = scale * lo + floor2;
    if !(r > 0.0) {
        // Isotropic: no axis to keep.
        return strong.is_finite().then_some([[strong, 0.0], [0.0, strong]]);
    }
    let cap2 = max_ratio.max(1.0).powi(2);
    // (λ_max / λ_min)^γ, with λ_min = 0 (a rank-one covariance) at the cap.
    let k2 = if lo > 0.0 {
        (hi / lo).powf(gamma).min(cap2)
    } else {
        cap2
    };
    let w = strong * k2 - strong;
    // The major eigenvector's projector v vᵀ = I/2 + [[a − d, 2b], [2b, d − a]] / (4r).
    let (p, q) = ((a - d) / (4.0 * r), b / (2.0 * r));
    let out = [
        [strong + w * (0.5 + p), w * q],
        [w * q, strong + w * (0.5 - p)],
    ];
    out.iter().flatten().all(|v| v.is_finite()).then_some(out)
}

/// The points' positions and features less the walk offset `off_ut`, into the reused
/// buffers `points` / `features`.
fn offset_points_into<'a>(
    seq: impl Iterator<Item = &'a SeqPoint>,
    off_ut: [f64; 2],
    points: &mut Vec<[f64; 2]>,
    features: &mut Vec<[f64; 2]>,
) {
    points.clear();
    features.clear();
    for q in seq {
        points.push(q.position_m);
        features.push([q.feature_ut[0] - off_ut[0], q.feature_ut[1] - off_ut[1]]);
    }
}

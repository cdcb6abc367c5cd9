//! Gauss-Newton / Levenberg-Marquardt matching of a sequence against a map (eqs. 16-24).

use mag_map::{MagMap, Sample};
use nalgebra::{Matrix2, Matrix3, SMatrix, SVector};
use serde::{Deserialize, Serialize};

use crate::{MmError, SeqPoint, Sequence};

/// Settings of a [`Matcher`], with defaults chosen by the measurements in
/// `docs/results.md`: section `mm-gn` (synthetic fields with 0.4 µT noise) and, for the
/// residual limit and the distinctiveness check, section `matching on real fields`
/// (maps gridded from real walking surveys, ILC and IPIN).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MatcherConfig {
    /// How many map levels to run coarse-to-fine, starting at level
    /// `levels_used - 1` and ending at level 0 (full resolution); 1 = full resolution
    /// only. Capped by the number of levels passed in. Default 4 (0.8 m down to 0.1 m
    /// on a 0.1 m map).
    pub levels_used: usize,
    /// With a prior, the descent starts on the coarsest level whose cell is at most this
    /// many prior standard deviations (largest axis), so that a well-known position is
    /// not re-searched on coarse levels; after a coarse search the search step's half
    /// stands in for the prior. Without a prior all `levels_used` levels run.
    /// Default 0.5 (measured: with a 0.3 m prior, level 0 alone matched as often as four
    /// levels with 40 % of the evaluations).
    pub coarse_cell_per_prior_sigma: f64,
    /// Iteration limit (GN/LM trial steps) on each coarse level. Default 8.
    pub max_iterations_coarse: usize,
    /// Iteration limit on the full-resolution level; not converging within it rejects
    /// the match as [`RejectReason::NotConverged`]. Default 30.
    pub max_iterations_fine: usize,
    /// Estimate the rotation on the coarse levels too. When `false` (default) the coarse
    /// levels only shift the sequence and `dphi` is estimated on level 0 alone: a
    /// smoothed map says little about rotation, and letting it turn there was measured
    /// to send many starts into wrong minima.
    pub rotate_on_coarse: bool,
    /// Coarse search before the descent: with a prior, the cost of pure shifts is
    /// evaluated on a grid out to `search_sigmas` prior standard deviations (at most
    /// `max_search_radius_m`) on the coarsest level, and the descent runs from the
    /// `search_starts` cheapest cells (at most 8); the best result wins. 1 = no search,
    /// start at the INS placement only (the paper's method). Default 4.
    pub search_starts: usize,
    /// Half-width of the search in prior standard deviations per axis. Default 2.
    pub search_sigmas: f64,
    /// Grid spacing of the search, metres. Default 1.0.
    pub search_step_m: f64,
    /// Largest search half-width, metres. Default 8.
    pub max_search_radius_m: f64,
    /// Two descents ending farther apart than this (metres) are distinct solutions.
    /// Default 2.0 (was 0.5): on maps gridded from real surveys, neighbouring minima
    /// 0.5-2 m apart along a corridor are the rule (median runner-up cost ratio 1.2 on
    /// the ILC and IPIN sets), and counting them as rivals rejected nearly every
    /// correct match; a rival within 2 m cannot make a match more than about 2 m wrong.
    /// Measured in `docs/results.md` (`matching on real fields`): IPIN recovery 4-6 %
    /// -> 14-17 % with no false accepts; the synthetic buildings unchanged or better.
    pub distinct_m: f64,
    /// Distinctiveness: when the search found a distinct solution, its mean cost must
    /// be at least this multiple of the best one's, otherwise the match is
    /// [`RejectReason::Ambiguous`]. Default 2.
    pub min_runner_up_ratio: f64,
    /// Merging of descents: a descent whose coarse levels end within this distance
    /// (metres, and the same turn within [`MatcherConfig::step_tolerance_rad`]) of where
    /// an earlier descent's coarse levels ended skips level 0 and counts as that descent
    /// (the same minimum: it can be neither the best nor a distinct runner-up). Only
    /// with the coarse search and coarse levels. `0` = off (default): every start
    /// descends to the end. Measured on synthetic A's closed loop: 966 of 1468 descents
    /// end their coarse levels within 1 cm of an earlier one, all but 4 of those then
    /// end within 1 cm of it, and their level-0 passes are 36 % of all descent passes.
    pub merge_descents_m: f64,
    /// Convergence on the predicted step: a level also ends, converged, when the
    /// undamped Gauss-Newton step computed from the sums at the current parameters is
    /// within the step tolerances, without evaluating it (the optimum is then within
    /// the tolerance of the current parameters). Saves the last pass of each level;
    /// the result moves by about the tolerances (under 1 cm with the default 5 mm in
    /// `tests/predicted_step.rs`). Default `false` (every step is
    /// evaluated, and the level converges on an accepted step within the tolerances).
    pub converge_on_predicted_step: bool,
    /// Converged when a step moves the newest point by less than this, metres.
    /// Default 5e-3, well below the statistical uncertainty of a match (a few cm):
    /// measured against 1e-3, the same recovery with 5.1 instead of 6.7 evaluations.
    pub step_tolerance_m: f64,
    /// ... and turns by less than this, radians. Default 5e-4 (0.03°, against a typical
    /// rotation uncertainty of 0.3°).
    pub step_tolerance_rad: f64,
    /// Largest shift one step may make, in cells of the level being matched; longer
    /// steps are scaled down (a GN step from a nearly flat patch can otherwise leave the
    /// map). Default 10.
    pub max_step_cells: f64,
    /// Huber threshold on each channel's residual, µT; `None` = plain least squares
    /// (eq. 17). Default `None`.
    pub huber_delta_ut: Option<f64>,
    /// Estimate an additive offset per channel jointly with the transform (`xi` gets
    /// five parameters), so that a magnetometer reading a few µT off still matches.
    /// Default `false`.
    pub estimate_offset: bool,
    /// Estimate an along-track scale of the sequence about its newest point jointly
    /// with the transform: each point's offset from the newest point is multiplied by
    /// `s = exp(u)` before the rotation, `P_k(ξ) = R(dphi) s (P_k - c) + c + [p_x0,
    /// p_y0]`, for a PDR whose walked distance is a few per cent off over the window.
    /// `u = ln s` is one more parameter (after the offsets when both are on), held by a
    /// Gaussian prior of [`MatcherConfig::scale_prior_sigma`]; the coarse levels keep
    /// `s` fixed, as they keep `dphi` (unless [`MatcherConfig::rotate_on_coarse`]).
    /// The matched scale is [`Match::scale`]; [`Match::rigid`] stays the rigid part
    /// (the newest point does not move with `s`). Default `false`.
    pub estimate_scale: bool,
    /// With [`MatcherConfig::estimate_scale`]: standard deviation of the prior on
    /// `ln s`. Default 0.05.
    pub scale_prior_sigma: f64,
    /// With [`MatcherConfig::estimate_scale`]: the residual level (µT per channel) the
    /// prior on `ln s` is weighed against, i.e. the prior adds
    /// `(scale_prior_residual_ut / scale_prior_sigma)² (ln s)²` to eq. 17. Default 2.0
    /// (the RMS residual at the true placement on the IPIN survey maps is 1.5-3.5 µT).
    pub scale_prior_residual_ut: f64,
    /// Relative weights `[w_h, w_v]` of the two feature channels. Normalised to mean 1
    /// (`w_c' = 2 w_c / (w_h + w_v)`), they weigh each channel's squared residual in
    /// eq. 17 and everything derived from it: `H` and the gradient (eqs. 22-23), the
    /// coarse search's and the runner-up's mean costs, the contrast ring, `SSR = Σ w_c'
    /// r_c²` and `SST = Σ_c w_c' SST_c` of the explained fraction, the RMS residual
    /// `√(SSR / 2n)` (still µT: a weighted RMS), `σ² = SSR / (2n - P)` of the
    /// covariance (weighted least squares: right when `w_c ∝ 1/σ_c²`), hence the
    /// significance test, and the profile's RMS variation
    /// ([`MatcherConfig::min_profile_std_ut`]). With Huber the threshold applies to the
    /// raw residual and the loss is weighted. For a map whose m_h is less repeatable
    /// than its m_v, `w_h < w_v`. Default `[1, 1]`: every channel alike (bit for bit
    /// the unweighted matcher).
    pub channel_weights: [f64; 2],
    /// Covariance from each channel's own residual variance: the sandwich
    /// `A⁻¹ B A⁻¹` with `A = H = Σ_c w_c' H_c` and `B = Σ_c w_c'² s_c² H_c` (`H_c` the
    /// channel's part of eq. 23 without its weight, `s_c² = 2 SSR_c / (2n - P)` its
    /// residual variance; the scale prior's part of `H` enters `B` times the pooled
    /// `σ²`), instead of `σ² H⁻¹` with one pooled `σ²`. Right whatever the weights (the
    /// pooled form is only when `w_c ∝ 1/σ_c²`), and the same as the pooled form when
    /// both channels fit equally well. Affects [`Match::covariance`] and everything
    /// built on it (the `Uncertain`, significance and jump tests). Default `false`.
    pub channel_sandwich_covariance: bool,
    /// Fewest usable (finite) points to attempt a match. Default 20.
    pub min_points: usize,
    /// Smallest fraction of the usable points that must fall on covered map cells at
    /// the optimum. Default 0.8.
    pub min_covered_fraction: f64,
    /// Smallest RMS variation of the measured features about their mean along the
    /// sequence, µT (both channels pooled); a flatter profile cannot locate anything.
    /// Default 1.0.
    pub min_profile_std_ut: f64,
    /// Largest RMS residual at the optimum, µT. Default 3.0 (was 1.0, chosen on exact
    /// maps with 0.4 µT noise): against maps gridded from real walking surveys the RMS
    /// residual at the *true* placement is 1.5-3.5 µT (IPIN, p10-p90) and 3-12 µT (ILC),
    /// so 1 µT rejects every real match; with 3 µT the relative test
    /// ([`MatcherConfig::min_explained_fraction`]) does most of the rejecting
    /// (`docs/results.md`, `matching on real fields`). On exact maps 1.0 alone rejects
    /// 99.9 % of sequences from elsewhere, 3.0 alone about 93 %; with
    /// [`MatcherConfig::max_sigma_residual_ut_m`] the default rejects 99 % (`## mm-gn`).
    pub max_rms_residual_ut: f64,
    /// Smallest fraction of the profile's variance (about its mean) that the map
    /// explains at the optimum: `1 - SSR / SST`. Default 0.7.
    pub min_explained_fraction: f64,
    /// Optional contrast against the neighbourhood: largest ratio of the mean cost per
    /// point at the optimum to the median mean cost of the same sequence (same rotation,
    /// level 0) shifted by [`MatcherConfig::contrast_radius_m`] in 16 directions; above
    /// it the match is [`RejectReason::LowContrast`]. Ring cells with under
    /// `min_covered_fraction` covered points are left out; with fewer than 3 left the
    /// check is skipped. `None` (default): not evaluated ([`Match::cost_contrast`]
    /// `None`, no extra cost). Measured in `docs/results.md` (`## mm-gn`): on exact
    /// maps sequences from elsewhere reach ratios of 0.01-0.19, true matches on the IPIN
    /// survey maps 0.05-0.2 as well, so it separates less than
    /// [`MatcherConfig::max_sigma_residual_ut_m`].
    pub max_cost_contrast: Option<f64>,
    /// Radius of the ring of shifts for [`MatcherConfig::max_cost_contrast`], metres.
    /// Default 3 (beyond the correlation length of the synthetic and survey fields).
    pub contrast_radius_m: f64,
    /// Largest standard deviation of the matched position (largest eigenvalue of the
    /// position block of `σ² H⁻¹`), metres. Default 0.3.
    pub max_position_sigma_m: f64,
    /// Significance of the fit: largest product of that position standard deviation
    /// (m) and the RMS residual (µT) with a prior of at most 1 m (or none); with a
    /// wider prior (largest axis `s` metres) the limit is divided by `s`. Above it the
    /// match is [`RejectReason::LowSignificance`]. Since
    /// `σ ≈ residual / (map gradient · √n)`, the product is
    /// `residual² / (gradient · √n)`: the higher the residual, the sharper the fit must
    /// locate the sequence to be believed, whatever µT level the map's own error has;
    /// and the wider the prior, the more placements the search tries, so the better a
    /// chance fit gets and the more significant a fit must be (trials factor). A
    /// sequence from elsewhere fits best where the field is smooth, with a residual of a
    /// few µT (product 0.03-0.8 on the exact synthetic maps, median 0.2); a true match
    /// is either close (exact maps, weak fields: small residual) or sharp (survey maps:
    /// 1-3 µT on strong gradients, median 0.04 on IPIN). Default 0.24, measured in
    /// `docs/results.md` (`## mm-gn`, significance test): sequences from 12-18 m away
    /// accepted 6.8 % -> 1.0 % on the exact maps with no recovery lost; IPIN recovery
    /// -0.1 to -0.6 points, ILC false accepts down by a quarter to a half; the
    /// navigator's MM/INS unchanged, but its open-loop MM on the weak-field synthetic
    /// buildings loses matches (wide priors after rejections). `1e9`: off.
    pub max_sigma_residual_ut_m: f64,
    /// The significance test's trials factor with the heading prior as well: the
    /// prior's width `s` of [`MatcherConfig::max_sigma_residual_ut_m`] becomes the RMS
    /// displacement of the sequence's points under the prior,
    /// `s = √(λ_max(P_pos) + (σ_ψ L)²)` (floored at 1 m as before), with `σ_ψ`
    /// [`Prior::trials_heading_sigma_rad`] (else [`Prior::heading_sigma_rad`]; neither:
    /// `s` unchanged) and `L` [`MatcherConfig::significance_heading_lever_m`]. A turn
    /// `δψ` about the newest point moves point `k` by `δψ |r_k|`, so over the window by
    /// `δψ L` RMS with `L = √(mean |r_k|²)`: a heading prior of `σ_ψ` spreads the
    /// placements a chance fit can take as a position prior of `σ_ψ L` does. Default
    /// `false` (measured in `docs/results.md`, `### A heading term in the significance
    /// test's trials factor`).
    pub significance_heading: bool,
    /// With [`MatcherConfig::significance_heading`]: the lever arm `L` of the heading
    /// prior, metres; `None` (default): the sequence's own RMS distance of its usable
    /// points from the newest point (3.5-4 m for a 7 m window).
    pub significance_heading_lever_m: Option<f64>,
    /// Exponent `a` of the trials factor: the significance limit is divided by `s^a`
    /// (`s` the prior's width of [`MatcherConfig::max_sigma_residual_ut_m`], at least 1
    /// m). 2 (default since session 16): by the searched area (the coarse search tries
    /// `(2 search_sigmas s / search_step_m + 1)²` cells); 1: by its width, as in sessions
    /// 1-15 (measured in `docs/results.md`, `### A heading term in the significance
    /// test's trials factor`: with the step update's transition the area factor takes the
    /// real folds' false accepts 13 / 21 / 0 → 5 / 4 / 0).
    pub significance_prior_exponent: f64,
    /// The significance test's trials factor from the placements the map covers: `Some`
    /// replaces the prior's width `s^a` of [`MatcherConfig::max_sigma_residual_ut_m`] by
    /// `max(1, A / A_1)^(a/2)` ([`MatcherConfig::significance_prior_exponent`] `a`), with
    /// `A` the covered part of the prior's search region: the number of placements (pure
    /// shifts of the sequence, a grid of [`CoveredTrials::cell_m`] cells) within
    /// `search_sigmas` prior standard deviations per axis (at most
    /// `max_search_radius_m` with [`CoveredTrials::clip_to_search`]) at which at least
    /// `min_covered_fraction` of the points fall on covered level-0 cells, times the
    /// cell's area; `A_1 = (2 search_sigmas · 1 m)²` the region of the 1 m reference
    /// prior. On a map covering the whole region `A / A_1 = σ_x σ_y / (1 m)²` (`s²` for
    /// an isotropic prior: the area factor), along a corridor about `s` times the
    /// corridor's width over `2 search_sigmas` m, and on a sparse map as many cells as
    /// it has near the placement: a chance fit can only be accepted where the map
    /// covers the sequence. Counted only for fits that pass every earlier check
    /// (`significance_heading` is not used with it). `None` (default): `s^a`. Measured
    /// in `docs/results.md` (`### A trials factor from the covered placements`): the
    /// sparse map's fixes come back, but on the ILC corridors the count is about `s`
    /// (the factor of sessions 1-15) and their false accepts return (5 / 4 → 13 / 33),
    /// so off.
    pub significance_covered_trials: Option<CoveredTrials>,
    /// Smallest reciprocal condition number of the diagonally scaled `H`. Default 1e-6.
    pub min_rcond: f64,
    /// Mahalanobis gate on the shift against the prior: squared distance
    /// `t' (P_prior + Σ_t)⁻¹ t` above this rejects with [`RejectReason::JumpTooLarge`].
    /// Default 13.82 (χ² with 2 degrees of freedom, 99.9 %).
    pub gate_chi2: f64,
    /// With [`MatcherConfig::estimate_offset`]: largest accepted offset magnitude per
    /// channel, µT. Default 15.
    pub max_offset_ut: f64,
}

impl Default for MatcherConfig {
    fn default() -> Self {
        Self {
            levels_used: 4,
            coarse_cell_per_prior_sigma: 0.5,
            max_iterations_coarse: 8,
            max_iterations_fine: 30,
            rotate_on_coarse: false,
            search_starts: 4,
            search_sigmas: 2.0,
            search_step_m: 1.0,
            max_search_radius_m: 8.0,
            distinct_m: 2.0,
            min_runner_up_ratio: 2.0,
            merge_descents_m: 0.0,
            converge_on_predicted_step: false,
            step_tolerance_m: 5e-3,
            step_tolerance_rad: 5e-4,
            max_step_cells: 10.0,
            huber_delta_ut: None,
            estimate_offset: false,
            estimate_scale: false,
            scale_prior_sigma: 0.05,
            scale_prior_residual_ut: 2.0,
            channel_weights: [1.0, 1.0],
            channel_sandwich_covariance: false,
            min_points: 20,
            min_covered_fraction: 0.8,
            min_profile_std_ut: 1.0,
            max_rms_residual_ut: 3.0,
            min_explained_fraction: 0.7,
            max_cost_contrast: None,
            contrast_radius_m: 3.0,
            max_sigma_residual_ut_m: 0.24,
            significance_heading: false,
            significance_heading_lever_m: None,
            significance_prior_exponent: 2.0,
            significance_covered_trials: None,
            max_position_sigma_m: 0.3,
            min_rcond: 1e-6,
            gate_chi2: 13.82,
            max_offset_ut: 15.0,
        }
    }
}

/// Settings of [`MatcherConfig::significance_covered_trials`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CoveredTrials {
    /// Spacing of the counted placements, metres (coarsened so that at most
    /// 2 · 64 cells lie across the region on either axis). Default 1.0 (the search's
    /// step, about the correlation length of the survey fields).
    pub cell_m: f64,
    /// Count only the searched region (each half-width at most
    /// [`MatcherConfig::max_search_radius_m`]); `false` (default): the prior's whole
    /// `search_sigmas` region, as `s^a` does.
    pub clip_to_search: bool,
}

impl Default for CoveredTrials {
    fn default() -> Self {
        Self {
            cell_m: 1.0,
            clip_to_search: false,
        }
    }
}

impl MatcherConfig {
    fn validate(&self) -> Result<(), MmError> {
        let positive = |v: f64| v.is_finite() && v > 0.0;
        let bad = |what: &str| Err(MmError::InvalidConfig(what.to_string()));
        if self.levels_used == 0 {
            return bad("levels_used must be at least 1");
        }
        if self.max_iterations_fine == 0 {
            return bad("max_iterations_fine must be at least 1");
        }
        if !positive(self.step_tolerance_m) || !positive(self.step_tolerance_rad) {
            return bad("step tolerances must be positive");
        }
        if !(self.coarse_cell_per_prior_sigma >= 0.0) {
            return bad("coarse_cell_per_prior_sigma must be non-negative");
        }
        if self.search_starts == 0 {
            return bad("search_starts must be at least 1");
        }
        if !(self.search_sigmas >= 0.0)
            || !positive(self.search_step_m)
            || !(self.max_search_radius_m >= 0.0)
            || !(self.distinct_m >= 0.0)
            || !(self.min_runner_up_ratio >= 0.0)
            || !(self.merge_descents_m >= 0.0)
        {
            return bad("search settings must be non-negative (search_step_m positive)");
        }
        if !positive(self.max_step_cells) {
            return bad("max_step_cells must be positive");
        }
        if let Some(d) = self.huber_delta_ut {
            if !positive(d) {
                return bad("huber_delta_ut must be positive");
            }
        }
        if !(0.0..=1.0).contains(&self.min_covered_fraction) {
            return bad("min_covered_fraction must be in [0, 1]");
        }
        let [wh, wv] = self.channel_weights;
        if !(wh >= 0.0 && wv >= 0.0 && (wh + wv).is_finite() && wh + wv > 0.0) {
            return bad("channel_weights must be finite, non-negative and not both zero");
        }
        if !(self.min_explained_fraction <= 1.0) {
            return bad("min_explained_fraction must be at most 1");
        }
        if !(self.min_profile_std_ut >= 0.0)
            || !positive(self.max_rms_residual_ut)
            || !positive(self.max_position_sigma_m)
            || !(self.min_rcond >= 0.0)
            || !positive(self.gate_chi2)
            || !positive(self.max_offset_ut)
            || !self.max_cost_contrast.is_none_or(positive)
            || !positive(self.contrast_radius_m)
            || !positive(self.max_sigma_residual_ut_m)
            || !self
                .significance_heading_lever_m
                .is_none_or(|l| l.is_finite() && l >= 0.0)
            || !(self.significance_prior_exponent.is_finite()
                && self.significance_prior_exponent >= 0.0)
            || !positive(self.scale_prior_sigma)
            || !positive(self.scale_prior_residual_ut)
            || !self
                .significance_covered_trials
                .is_none_or(|c| positive(c.cell_m) && positive(self.search_sigmas))
        {
            return bad("thresholds must be finite and non-negative (limits positive)");
        }
        Ok(())
    }
}

/// What the caller knows about the INS's own placement, for the jump gate.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Prior {
    /// Covariance of the INS horizontal position at the newest point, m² (symmetric,
    /// positive semi-definite; zero is allowed).
    pub position_cov_m2: [[f64; 2]; 2],
    /// Standard deviation of the INS heading error, radians; `None` = no gate on `dphi`.
    pub heading_sigma_rad: Option<f64>,
    /// Standard deviation of the INS heading error for the significance test's trials
    /// factor only ([`MatcherConfig::significance_heading`]), radians, without gating
    /// `dphi`; `None`: [`Prior::heading_sigma_rad`] stands in.
    #[serde(default)]
    pub trials_heading_sigma_rad: Option<f64>,
}

impl Prior {
    /// An isotropic prior of `sigma_m` on each axis, no heading gate.
    pub fn isotropic(sigma_m: f64) -> Self {
        Self {
            position_cov_m2: [[sigma_m * sigma_m, 0.0], [0.0, sigma_m * sigma_m]],
            heading_sigma_rad: None,
            trials_heading_sigma_rad: None,
        }
    }

    fn validate(&self) -> Result<Matrix2<f64>, MmError> {
        let c = self.position_cov_m2;
        if !c.iter().flatten().all(|v| v.is_finite()) {
            return Err(MmError::InvalidPrior("position covariance not finite"));
        }
        let scale = c[0][0].abs().max(c[1][1].abs()).max(f64::MIN_POSITIVE);
        if (c[0][1] - c[1][0]).abs() > 1e-9 * scale {
            return Err(MmError::InvalidPrior("position covariance not symmetric"));
        }
        // Positive semi-definite is enough: the gate inverts prior + match covariance.
        if !(c[0][0] >= 0.0
            && c[1][1] >= 0.0
            && c[0][0] * c[1][1] - c[0][1] * c[1][0] >= -1e-12 * scale * scale)
        {
            return Err(MmError::InvalidPrior(
                "position covariance not positive semi-definite",
            ));
        }
        if let Some(s) = self.heading_sigma_rad {
            if !(s.is_finite() && s > 0.0) {
                return Err(MmError::InvalidPrior("heading sigma not positive"));
            }
        }
        if let Some(s) = self.trials_heading_sigma_rad {
            if !(s.is_finite() && s >= 0.0) {
                return Err(MmError::InvalidPrior("trials heading sigma not finite"));
            }
        }
        Ok(Matrix2::new(c[0][0], c[0][1], c[1][0], c[1][1]))
    }
}

/// Why a match was rejected.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum RejectReason {
    /// Fewer than [`MatcherConfig::min_points`] finite points.
    TooFewPoints,
    /// Too small a fraction of the points on covered map cells.
    TooFewCoveredPoints,
    /// The measured profile hardly varies along the sequence: nothing to match.
    FlatProfile,
    /// Gauss-Newton did not meet its step tolerance within the iteration limit.
    NotConverged,
    /// `H` is singular or nearly so.
    IllConditioned,
    /// RMS residual at the optimum above [`MatcherConfig::max_rms_residual_ut`].
    ResidualTooHigh,
    /// The map explains too little of the profile's variation.
    PoorFit,
    /// The optimum fits hardly better than the same sequence shifted a few metres
    /// ([`MatcherConfig::max_cost_contrast`]).
    LowContrast,
    /// The search found another distinct solution almost as good as the best.
    Ambiguous,
    /// The matched position is too uncertain (`σ² H⁻¹`).
    Uncertain,
    /// Position standard deviation times RMS residual above
    /// [`MatcherConfig::max_sigma_residual_ut_m`]: a fit too loose for its residual.
    LowSignificance,
    /// The estimated per-channel offset exceeds [`MatcherConfig::max_offset_ut`].
    OffsetTooLarge,
    /// The shift (or turn) is beyond what the INS uncertainty allows.
    JumpTooLarge,
}

/// Outcome of a match.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Verdict {
    /// Good enough to feed to the filter.
    Accepted,
    /// Not to be used, and why (the first failed check).
    Rejected(RejectReason),
}

impl Verdict {
    /// Whether the match was accepted.
    pub fn is_accepted(&self) -> bool {
        matches!(self, Verdict::Accepted)
    }
}

/// Result of one match. Always filled in, also when rejected (then describing the last
/// state of the solver).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Match {
    /// `[p_x0, p_y0, dphi]` (m, m, rad), eq. 16: the sequence is turned by `dphi` about
    /// [`Match::centre_m`] (its newest point), then shifted by `[p_x0, p_y0]`.
    pub xi: [f64; 3],
    /// Estimated additive offset `[b_h, b_v]` of the measured features, µT (zero unless
    /// [`MatcherConfig::estimate_offset`]). The model is `M_k = M(P_k(ξ)) + b`.
    pub offset_ut: [f64; 2],
    /// Estimated along-track scale `s` of the sequence about its newest point (1 unless
    /// [`MatcherConfig::estimate_scale`]): the matched placement of point `P_k` is
    /// `R(dphi) s (P_k - c) + c + [p_x0, p_y0]`.
    #[serde(default = "unit_scale")]
    pub scale: f64,
    /// Rotation centre: the newest INS point of the sequence, metres.
    pub centre_m: [f64; 2],
    /// The matched position of the newest point, `centre_m + [p_x0, p_y0]`, metres.
    pub position_m: [f64; 2],
    /// Time of the newest point, seconds (from [`Matcher::match_sequence`]; `None` from
    /// [`Matcher::match_points`]).
    pub t_s: Option<f64>,
    /// Eq. 17 at the optimum (Huber-weighted when enabled) over the covered points, µT²
    /// (plus the prior term of [`MatcherConfig::estimate_scale`] when it is on).
    pub cost: f64,
    /// RMS of the per-channel residuals at the optimum, µT (weighted by the normalised
    /// [`MatcherConfig::channel_weights`]).
    pub rms_residual_ut: f64,
    /// Accepted GN/LM steps, all levels together.
    pub iterations: usize,
    /// Passes over the sequence (cost evaluations, including refused LM trials).
    pub evaluations: usize,
    /// Covariance of `xi`, `σ² H⁻¹` with `σ²` from the residual (marginal over the
    /// offsets and the scale when they are estimated; `H` then holds the scale prior;
    /// the sandwich of [`MatcherConfig::channel_sandwich_covariance`] when that is on).
    /// Units m², m·rad, rad².
    pub covariance: Matrix3<f64>,
    /// Covariance of [`Match::position_m`], m² (the shift block of `covariance`).
    pub position_covariance_m2: Matrix2<f64>,
    /// Fraction of the usable points on covered cells at the optimum.
    pub covered_fraction: f64,
    /// `1 - SSR / SST` at the optimum (both sums channel-weighted,
    /// [`MatcherConfig::channel_weights`]).
    pub explained_fraction: f64,
    /// RMS variation of the measured profile about its mean, µT.
    pub profile_std_ut: f64,
    /// Mean cost per point at the optimum over the median of the ring of shifted
    /// placements ([`MatcherConfig::max_cost_contrast`]); `None` when that check is off,
    /// was not reached (an earlier check failed) or too little of the ring is covered.
    pub cost_contrast: Option<f64>,
    /// Mean cost of the best distinct runner-up solution over the best one's, when the
    /// coarse search ran (infinite if every other start ended at the same place).
    pub runner_up_cost_ratio: Option<f64>,
    /// Squared Mahalanobis distance of the shift against the prior, when one was given.
    pub mahalanobis2: Option<f64>,
    /// Accepted, or rejected with the first failed check.
    pub verdict: Verdict,
}

fn unit_scale() -> f64 {
    1.0
}

impl Match {
    /// The matched transform (eq. 18 about [`Match::centre_m`]).
    pub fn rigid(&self) -> crate::Rigid2 {
        crate::Rigid2::about(self.xi, self.centre_m)
    }

    /// Apply the matched transform (eq. 18 about [`Match::centre_m`]) to an INS point.
    pub fn transform(&self, p_m: [f64; 2]) -> [f64; 2] {
        self.rigid().apply(p_m)
    }

    /// The larger of the two axis standard deviations of the matched position (the root
    /// of the larger diagonal element of [`Match::position_covariance_m2`]), metres;
    /// infinite before a covariance is computed. (The matcher's own
    /// [`MatcherConfig::max_position_sigma_m`] check uses the larger eigenvalue.)
    pub fn axis_sigma_max_m(&self) -> f64 {
        let c = self.position_covariance_m2;
        c[(0, 0)].max(c[(1, 1)]).sqrt()
    }
}

/// Sums over the sequence at one parameter vector.
#[derive(Debug, Clone, Copy)]
struct Eval<const P: usize> {
    h: SMatrix<f64, P, P>,
    g: SVector<f64, P>,
    /// Eq. 17 (robust when Huber), plus the scale prior, µT².
    cost: f64,
    /// Plain sum of squared residuals, µT² (only from a full [`Matcher::evaluate`] with
    /// Huber).
    ssr: f64,
    /// Sum of squared deviations of the used measured features from their mean, µT²
    /// (only from a full [`Matcher::evaluate`]).
    sst: f64,
    n_used: usize,
}

/// Per channel: plain sum of squared residuals and the channel's part of `H` without its
/// weight ([`MatcherConfig::channel_sandwich_covariance`]).
#[derive(Debug, Clone, Copy)]
struct ChannelSums<const P: usize> {
    ssr: [f64; 2],
    h: [SMatrix<f64, P, P>; 2],
}

impl<const P: usize> ChannelSums<P> {
    fn zeros() -> Self {
        Self {
            ssr: [0.0; 2],
            h: [SMatrix::<f64, P, P>::zeros(); 2],
        }
    }
}

impl<const P: usize> Eval<P> {
    fn mean_cost(&self) -> f64 {
        if self.n_used == 0 {
            f64::INFINITY
        } else {
            self.cost / self.n_used as f64
        }
    }
}

/// Whether a `P`-parameter vector carries the two channel offsets (`xi[3]`, `xi[4]`).
const fn has_offset(p: usize) -> bool {
    p == 5 || p == 6
}

/// Index of `u = ln s` ([`MatcherConfig::estimate_scale`]) in a `P`-parameter vector:
/// after the transform and, when estimated, the offsets.
const fn scale_index(p: usize) -> Option<usize> {
    match p {
        4 => Some(3),
        6 => Some(5),
        _ => None,
    }
}

/// Points sampled ahead of the sums in [`Matcher::evaluate`] (a stack buffer): the
/// default 71-point sequence in one chunk (32 measured 1 M instructions more per
/// closed-loop pass on building A, 16 about the same as 32).
const EVAL_CHUNK: usize = 72;

/// Step (in cells of the level) below which a coarse level counts as converged.
const COARSE_TOLERANCE_CELLS: f64 = 0.05;

/// Most search cells on either side of the INS placement, per axis.
const MAX_SEARCH_HALF_CELLS: i64 = 32;

/// Most counted cells on either side of the INS placement, per axis, for
/// [`MatcherConfig::significance_covered_trials`] (the cell grows beyond).
const COVERED_TRIALS_HALF_CELLS: f64 = 64.0;

/// Most starting points tried by the coarse search.
const MAX_STARTS: usize = 8;

/// Directions of the ring of shifted placements for the contrast check.
const CONTRAST_DIRECTIONS: usize = 16;

/// Fewest covered ring cells for the contrast check to apply.
const CONTRAST_MIN_CELLS: usize = 3;

/// Result of one coarse-to-fine descent.
#[derive(Debug, Clone, Copy)]
struct Descent<const P: usize> {
    xi: SVector<f64, P>,
    /// Sums at `xi` on level 0.
    eval: Option<Eval<P>>,
    converged: bool,
    iterations: usize,
    evaluations: usize,
    /// Where the coarse levels ended (`None` without coarse levels).
    coarse_end: Option<[f64; 3]>,
    /// The earlier descent this one merged with ([`MatcherConfig::merge_descents_m`]).
    merged_with: Option<usize>,
}

impl<const P: usize> Descent<P> {
    /// Mean cost on level 0, infinite when too few points are covered.
    fn final_mean_cost(&self, needed: usize) -> f64 {
        match &self.eval {
            Some(e) if e.n_used >= needed => e.mean_cost(),
            _ => f64::INFINITY,
        }
    }
}

/// Gauss-Newton matcher with reusable buffers: after the first call with a given
/// sequence length, matching allocates nothing.
#[derive(Debug, Clone)]
pub struct Matcher {
    config: MatcherConfig,
    /// Usable points relative to the rotation centre, metres.
    rel_m: Vec<[f64; 2]>,
    /// Their features, µT.
    feat_ut: Vec<[f64; 2]>,
    /// [`MatcherConfig::channel_weights`] normalised to mean 1.
    weights: [f64; 2],
    /// Whether the weights or the per-channel sums are needed at all (otherwise the
    /// sums are compiled without them: the unweighted matcher's code and cost).
    weighted: bool,
}

impl Matcher {
    /// A matcher; fails on an invalid configuration.
    pub fn new(config: MatcherConfig) -> Result<Self, MmError> {
        config.validate()?;
        let [wh, wv] = config.channel_weights;
        let norm = 2.0 / (wh + wv);
        Ok(Self {
            config,
            rel_m: Vec::new(),
            feat_ut: Vec::new(),
            weights: [wh * norm, wv * norm],
            weighted: wh * norm != 1.0 || wv * norm != 1.0,
        })
    }

    /// The configuration.
    pub fn config(&self) -> &MatcherConfig {
        &self.config
    }

    /// Match a [`Sequence`] against `levels` (level 0 = full resolution, each next level
    /// half the resolution; a single full-resolution map is `std::slice::from_ref(&map)`).
    /// `prior`: the INS position uncertainty for the jump gate.
    pub fn match_sequence(
        &mut self,
        levels: &[MagMap],
        sequence: &Sequence,
        prior: Option<&Prior>,
    ) -> Result<Match, MmError> {
        self.match_seq_points(levels, sequence.newest(), sequence.iter(), prior)
    }

    /// [`Matcher::match_sequence`] on the sequence's whole history
    /// ([`Sequence::with_history`]) instead of its window.
    pub fn match_history(
        &mut self,
        levels: &[MagMap],
        sequence: &Sequence,
        prior: Option<&Prior>,
    ) -> Result<Match, MmError> {
        self.match_seq_points(levels, sequence.newest(), sequence.history_iter(), prior)
    }

    /// `points` (oldest first, `newest` their last) matched as a sequence.
    fn match_seq_points<'a>(
        &mut self,
        levels: &[MagMap],
        newest: Option<&SeqPoint>,
        points: impl ExactSizeIterator<Item = &'a SeqPoint>,
        prior: Option<&Prior>,
    ) -> Result<Match, MmError> {
        let centre = newest.map_or([0.0; 2], |p| p.position_m);
        self.rel_m.clear();
        self.feat_ut.clear();
        self.rel_m.reserve(points.len());
        self.feat_ut.reserve(points.len());
        for p in points {
            self.push_point(centre, p.position_m, p.feature_ut);
        }
        let mut m = self.run(levels, centre, prior)?;
        m.t_s = newest.map(|p| p.t_s);
        Ok(m)
    }

    /// Match raw points (INS positions, metres, oldest first) and their features (µT).
    /// The last point is the rotation centre. Non-finite points are left out.
    pub fn match_points(
        &mut self,
        levels: &[MagMap],
        points_m: &[[f64; 2]],
        features_ut: &[[f64; 2]],
        prior: Option<&Prior>,
    ) -> Result<Match, MmError> {
        if points_m.len() != features_ut.len() {
            return Err(MmError::LengthMismatch {
                points: points_m.len(),
                features: features_ut.len(),
            });
        }
        let centre = points_m
            .iter()
            .rev()
            .find(|p| p[0].is_finite() && p[1].is_finite())
            .copied()
            .unwrap_or([0.0; 2]);
        self.rel_m.clear();
        self.feat_ut.clear();
        self.rel_m.reserve(points_m.len());
        self.feat_ut.reserve(points_m.len());
        for (p, f) in points_m.iter().zip(features_ut) {
            self.push_point(centre, *p, *f);
        }
        self.run(levels, centre, prior)
    }

    /// The cost contrast of the placement `m` (a result of this matcher on these points:
    /// its [`Match::centre_m`] is their newest finite point) on `map`, whatever its
    /// verdict: the mean cost per covered point (plain eq. 17, every point) at `m`'s
    /// transform over the median mean cost of the same points shifted by
    /// [`MatcherConfig::contrast_radius_m`] in 16 directions (same turn), the ring cells
    /// under [`MatcherConfig::min_covered_fraction`] left out, as
    /// [`MatcherConfig::max_cost_contrast`] evaluates it. `None` with too few covered
    /// ring cells, when the placement itself is too little covered, or on a length
    /// mismatch.
    pub fn contrast_of(
        &mut self,
        map: &MagMap,
        points_m: &[[f64; 2]],
        features_ut: &[[f64; 2]],
        m: &Match,
    ) -> Option<f64> {
        if points_m.len() != features_ut.len() {
            return None;
        }
        let centre = m.centre_m;
        self.rel_m.clear();
        self.feat_ut.clear();
        for (p, f) in points_m.iter().zip(features_ut) {
            self.push_point(centre, *p, *f);
        }
        let shift = [m.xi[0], m.xi[1]];
        let (best, covered, _) =
            self.mean_cost_at(map, centre, shift, m.xi[2], m.scale, 1, f64::INFINITY);
        if !(covered >= self.config.min_covered_fraction && best.is_finite()) {
            return None;
        }
        self.cost_contrast(map, centre, m.xi, m.scale, best)
    }

    fn push_point(&mut self, centre: [f64; 2], p: [f64; 2], f: [f64; 2]) {
        let rel = [p[0] - centre[0], p[1] - centre[1]];
        if rel.iter().chain(f.iter()).all(|v| v.is_finite()) {
            self.rel_m.push(rel);
            self.feat_ut.push(f);
        }
    }

    fn run(
        &self,
        levels: &[MagMap],
        centre: [f64; 2],
        prior: Option<&Prior>,
    ) -> Result<Match, MmError> {
        if levels.is_empty() {
            return Err(MmError::NoMapLevels);
        }
        let turn = prior.and_then(|p| p.trials_heading_sigma_rad.or(p.heading_sigma_rad));
        let prior = match prior {
            Some(p) => Some((p.validate()?, p.heading_sigma_rad)),
            None => None,
        };
        Ok(
            match (self.config.estimate_offset, self.config.estimate_scale) {
                (false, false) => self.run_p::<3>(levels, centre, prior, turn),
                (false, true) => self.run_p::<4>(levels, centre, prior, turn),
                (true, false) => self.run_p::<5>(levels, centre, prior, turn),
                (true, true) => self.run_p::<6>(levels, centre, prior, turn),
            },
        )
    }

    /// Coarse-to-fine GN/LM with `P` parameters (3: transform; 4: transform + ln scale;
    /// 5: transform + offsets; 6: transform + offsets + ln scale).
    fn run_p<const P: usize>(
        &self,
        levels: &[MagMap],
        centre: [f64; 2],
        prior: Option<(Matrix2<f64>, Option<f64>)>,
        trials_heading: Option<f64>,
    ) -> Match {
        let cfg = &self.config;
        let n = self.rel_m.len();
        let mut out = Match {
            xi: [0.0; 3],
            offset_ut: [0.0; 2],
            scale: 1.0,
            centre_m: centre,
            position_m: centre,
            t_s: None,
            cost: f64::NAN,
            rms_residual_ut: f64::NAN,
            iterations: 0,
            evaluations: 0,
            covariance: Matrix3::from_diagonal_element(f64::INFINITY),
            position_covariance_m2: Matrix2::from_diagonal_element(f64::INFINITY),
            covered_fraction: 0.0,
            explained_fraction: 0.0,
            profile_std_ut: self.profile_std_ut(),
            runner_up_cost_ratio: None,
            cost_contrast: None,
            mahalanobis2: None,
            verdict: Verdict::Rejected(RejectReason::TooFewPoints),
        };
        if n < cfg.min_points.max(P) {
            return out;
        }
        let needed = ((cfg.min_covered_fraction * n as f64).ceil() as usize).max(P);
        let top = cfg.levels_used.min(levels.len()) - 1;
        // Starting shifts: the INS placement, or the best cells of a prior-sized search
        // (on the coarsest level, whose smoothing suits a coarse grid).
        let mut starts = [([0.0f64; 2], f64::INFINITY); MAX_STARTS];
        let n_starts = self.search_starts(&levels[top], centre, prior, &mut starts, &mut out);
        // The descent starts as coarse as the remaining uncertainty needs.
        let top = match prior {
            Some((p_cov, _)) => {
                let sigma_m = if n_starts > 1 {
                    0.5 * cfg.search_step_m
                } else {
                    p_cov[(0, 0)].max(p_cov[(1, 1)]).sqrt()
                };
                let max_cell_m = cfg.coarse_cell_per_prior_sigma * sigma_m;
                (1..=top)
                    .rev()
                    .find(|&l| levels[l].resolution_m() <= max_cell_m)
                    .unwrap_or(0)
            }
            None => top,
        };
        let mut best: Option<Descent<P>> = None;
        // End shift and final mean cost of every descent, for the distinctiveness check.
        let mut ends = [([0.0f64; 2], f64::INFINITY); MAX_STARTS];
        // Where the coarse levels of the descents so far ended (merging).
        let mut coarse_ends = [[f64::NAN; 3]; MAX_STARTS];
        for (k, &(shift, _)) in starts[..n_starts].iter().enumerate() {
            let mut xi0 = SVector::<f64, P>::zeros();
            xi0[0] = shift[0];
            xi0[1] = shift[1];
            if has_offset(P) {
                // Start the offsets at the mean residual (their least-squares value).
                let (_, _, b) =
                    self.mean_cost_at(&levels[top], centre, shift, 0.0, 1.0, 1, f64::INFINITY);
                xi0[3] = b[0];
                xi0[4] = b[1];
                out.evaluations += 1;
            }
            // A lone descent is the winner: its passes carry the fit statistics.
            let full = n_starts == 1;
            let d = self.descend::<P>(levels, top, centre, xi0, needed, &coarse_ends[..k], full);
            out.iterations += d.iterations;
            out.evaluations += d.evaluations;
            if let Some(c) = d.coarse_end {
                coarse_ends[k] = c;
            }
            if let Some(j) = d.merged_with {
                // The same minimum as descent j: neither better than it nor distinct.
                ends[k] = ends[j];
                continue;
            }
            let cost = d.final_mean_cost(needed);
            ends[k] = ([d.xi[0], d.xi[1]], cost);
            if best
                .as_ref()
                .is_none_or(|b| cost < b.final_mean_cost(needed))
            {
                best = Some(d);
            }
        }
        // The cheapest descent that ended away from the best one.
        let runner_up_cost = best.as_ref().map_or(f64::INFINITY, |b| {
            ends[..n_starts]
                .iter()
                .filter(|(t, _)| (t[0] - b.xi[0]).hypot(t[1] - b.xi[1]) > cfg.distinct_m)
                .map(|&(_, c)| c)
                .fold(f64::INFINITY, f64::min)
        });
        let Some(Descent {
            xi,
            eval: Some(last),
            converged,
            ..
        }) = best
        else {
            // Level 0 is always evaluated, so this cannot happen; reject defensively.
            out.verdict = Verdict::Rejected(RejectReason::TooFewCoveredPoints);
            return out;
        };
        // Of several descents, the winner's sums again with the fit statistics (the same
        // points at the same parameters on the same level: the same numbers), not
        // counted as an evaluation.
        let fin = if n_starts == 1 {
            last
        } else {
            self.evaluate::<P, true>(&levels[0], centre, &xi)
        };
        out.runner_up_cost_ratio = if n_starts > 1 {
            Some(runner_up_cost / fin.mean_cost())
        } else {
            None
        };
        self.fill_result(
            &mut out,
            &levels[0],
            &xi,
            &fin,
            n,
            converged,
            prior,
            trials_heading,
        );
        out
    }

    /// Coarse-to-fine GN/LM from `xi` (levels `top` down to 0); its passes with the fit
    /// statistics when `full`.
    #[allow(clippy::too_many_arguments)]
    fn descend<const P: usize>(
        &self,
        levels: &[MagMap],
        top: usize,
        centre: [f64; 2],
        mut xi: SVector<f64, P>,
        needed: usize,
        earlier_coarse_ends: &[[f64; 3]],
        full: bool,
    ) -> Descent<P> {
        let cfg = &self.config;
        let mut out = Descent {
            xi,
            eval: None,
            converged: false,
            iterations: 0,
            evaluations: 0,
            coarse_end: None,
            merged_with: None,
        };
        for level in (0..=top).rev() {
            if level == 0 && top > 0 {
                out.coarse_end = Some([xi[0], xi[1], xi[2]]);
                let merge_m = cfg.merge_descents_m;
                if merge_m > 0.0 {
                    out.merged_with = earlier_coarse_ends.iter().position(|e| {
                        (e[0] - xi[0]).hypot(e[1] - xi[1]) <= merge_m
                            && (e[2] - xi[2]).abs() <= cfg.step_tolerance_rad
                    });
                    if out.merged_with.is_some() {
                        out.xi = xi;
                        return out;
                    }
                }
            }
            let map = &levels[level];
            let max_step_m = cfg.max_step_cells * map.resolution_m();
            let mut cur = self.evaluate_full::<P>(map, centre, &xi, full);
            out.evaluations += 1;
            if cur.n_used < needed {
                if level == 0 {
                    out.eval = Some(cur);
                }
                continue; // too little coverage on this level: go finer
            }
            let max_it = if level == 0 {
                cfg.max_iterations_fine
            } else {
                cfg.max_iterations_coarse
            };
            // Coarse levels only need to bring the shift within a fraction of their cell;
            // the final tolerance applies on level 0.
            let tol_m = if level == 0 {
                cfg.step_tolerance_m
            } else {
                cfg.step_tolerance_m
                    .max(COARSE_TOLERANCE_CELLS * map.resolution_m())
            };
            // A change of ln s moves the far end of the window about as a turn does.
            let within = |step: &SVector<f64, P>| {
                step[0].hypot(step[1]) < tol_m
                    && (level > 0 || step[2].abs() < cfg.step_tolerance_rad)
                    && scale_index(P)
                        .is_none_or(|k| level > 0 || step[k].abs() < cfg.step_tolerance_rad)
            };
            let mut lambda = 0.0f64;
            let mut level_converged = false;
            for _ in 0..max_it {
                // Eq. 22 with Levenberg-Marquardt damping on the diagonal (Marquardt
                // scaling keeps it independent of the units of the parameters).
                let mut a = cur.h;
                let mut g = cur.g;
                for i in 0..P {
                    a[(i, i)] += lambda * cur.h[(i, i)].max(1e-12);
                }
                if level > 0 && !cfg.rotate_on_coarse {
                    // Freeze dphi (and the scale): decouple its row and column.
                    for k in std::iter::once(2).chain(scale_index(P)) {
                        for i in 0..P {
                            a[(k, i)] = 0.0;
                            a[(i, k)] = 0.0;
                        }
                        a[(k, k)] = 1.0;
                        g[k] = 0.0;
                    }
                }
                let Some(chol) = a.cholesky() else {
                    break;
                };
                let mut step = chol.solve(&g);
                let shift = step[0].hypot(step[1]);
                if !shift.is_finite()
                    || !step[2].is_finite()
                    || scale_index(P).is_some_and(|k| !step[k].is_finite())
                {
                    break;
                }
                if cfg.converge_on_predicted_step && lambda == 0.0 && within(&step) {
                    level_converged = true;
                    break;
                }
                if shift > max_step_m {
                    step *= max_step_m / shift;
                }
                let cand = xi + step;
                let next = self.evaluate_full::<P>(map, centre, &cand, full);
                out.evaluations += 1;
                if next.n_used >= needed && next.mean_cost() <= cur.mean_cost() {
                    xi = cand;
                    cur = next;
                    out.iterations += 1;
                    lambda = if lambda < 1e-6 { 0.0 } else { lambda * 0.1 };
                    if within(&step) {
                        level_converged = true;
                        break;
                    }
                } else {
                    // The GN step increased the cost: damp and retry from the same xi.
                    lambda = if lambda == 0.0 { 1e-3 } else { lambda * 10.0 };
                    if lambda > 1e6 {
                        // No descent even for a tiny gradient step: a (kinked) minimum.
                        level_converged = true;
                        break;
                    }
                }
            }
            if level == 0 {
                out.converged = level_converged;
                out.eval = Some(cur);
            }
        }
        out.xi = xi;
        out
    }

    /// Fill `starts` with the starting shifts and return how many. Without a search (no
    /// prior, or a prior narrower than one search step) the only start is the INS
    /// placement. Otherwise the cost (translation only) is evaluated on a square grid of
    /// shifts spaced [`MatcherConfig::search_step_m`] out to
    /// [`MatcherConfig::search_sigmas`] prior standard deviations on the coarsest level,
    /// and the [`MatcherConfig::search_starts`] cheapest cells are kept.
    fn search_starts(
        &self,
        coarse: &MagMap,
        centre: [f64; 2],
        prior: Option<(Matrix2<f64>, Option<f64>)>,
        starts: &mut [([f64; 2], f64); MAX_STARTS],
        out: &mut Match,
    ) -> usize {
        let cfg = &self.config;
        starts[0] = ([0.0; 2], f64::INFINITY);
        let Some((p_cov, _)) = prior else {
            return 1;
        };
        let k = cfg.search_starts.clamp(1, MAX_STARTS);
        if k < 2 {
            return 1;
        }
        let half_x = (cfg.search_sigmas * p_cov[(0, 0)].sqrt()).min(cfg.max_search_radius_m);
        let half_y = (cfg.search_sigmas * p_cov[(1, 1)].sqrt()).min(cfg.max_search_radius_m);
        // At most 2 * 32 + 1 cells per axis, whatever the configuration.
        let nx = ((half_x / cfg.search_step_m).floor() as i64).min(MAX_SEARCH_HALF_CELLS);
        let ny = ((half_y / cfg.search_step_m).floor() as i64).min(MAX_SEARCH_HALF_CELLS);
        if nx < 1 && ny < 1 {
            return 1;
        }
        let mut kept = 0usize;
        for iy in -ny..=ny {
            for ix in -nx..=nx {
                let shift = [ix as f64 * cfg.search_step_m, iy as f64 * cfg.search_step_m];
                // Every other point: the coarse level is far smoother than the 0.1 m
                // spacing of the points, and the grid only ranks starts.
                // Once the list is full, a cell that cannot get below its last entry is
                // abandoned early (the cost it would have had would be refused below).
                let give_up = if kept == k {
                    starts[k - 1].1
                } else {
                    f64::INFINITY
                };
                let (cost, covered, _) =
                    self.mean_cost_at(coarse, centre, shift, 0.0, 1.0, 2, give_up);
                out.evaluations += 1;
                if covered < cfg.min_covered_fraction || !cost.is_finite() {
                    continue;
                }
                // Insertion into the short sorted list of the cheapest cells.
                if kept < k {
                    kept += 1;
                } else if cost >= starts[k - 1].1 {
                    continue;
                }
                let mut pos = kept - 1;
                while pos > 0 && starts[pos - 1].1 > cost {
                    starts[pos] = starts[pos - 1];
                    pos -= 1;
                }
                starts[pos] = (shift, cost);
            }
        }
        kept.max(1)
    }

    /// Mean plain eq. 17 cost per covered point (both channels) at a shift, a turn
    /// `phi_rad` and a scale `scale` ([`MatcherConfig::estimate_scale`]) about the centre, over every `stride`-th point, the covered fraction of
    /// those points and the mean residual per channel. With
    /// [`MatcherConfig::estimate_offset`] the cost is taken about the mean residual (the
    /// best offset for that placement), so that a biased magnetometer does not mislead
    /// the search. Without the offset, the pass stops early with an infinite cost once
    /// the mean cost is bound to be at least `give_up_at` (the partial sum over all the
    /// points visited already reaches it: the sum only grows, the count of covered
    /// points cannot exceed the visited ones, and rounding is monotone).
    #[allow(clippy::too_many_arguments)]
    fn mean_cost_at(
        &self,
        map: &MagMap,
        centre: [f64; 2],
        shift: [f64; 2],
        phi_rad: f64,
        scale: f64,
        stride: usize,
        give_up_at: f64,
    ) -> (f64, f64, [f64; 2]) {
        let (ox, oy) = (centre[0] + shift[0], centre[1] + shift[1]);
        let (sin, cos) = if phi_rad == 0.0 {
            (0.0, 1.0)
        } else {
            phi_rad.sin_cos()
        };
        let mut sum_r = [0.0f64; 2];
        let mut sum_r2 = 0.0;
        let mut used = 0usize;
        let mut visited = 0usize;
        let stride = stride.max(1);
        let to_visit = self.rel_m.len().div_ceil(stride) as f64;
        let can_give_up = !self.config.estimate_offset && give_up_at < f64::INFINITY;
        let w = self.weights;
        for (m, s) in self.placed_samples(map, [ox, oy], (sin, cos), scale, stride) {
            if can_give_up && visited % 8 == 0 && sum_r2 / to_visit >= give_up_at {
                return (f64::INFINITY, 0.0, [0.0; 2]);
            }
            visited += 1;
            if let Some(s) = s {
                let r0 = m[0] - f64::from(s.value[0]);
                let r1 = m[1] - f64::from(s.value[1]);
                sum_r[0] += r0;
                sum_r[1] += r1;
                // Channel weights (`1.0 * x == x` exactly with the default).
                sum_r2 += w[0] * (r0 * r0) + w[1] * (r1 * r1);
                used += 1;
            }
        }
        if used == 0 {
            return (f64::INFINITY, 0.0, [0.0; 2]);
        }
        let k = used as f64;
        let mean_r = [sum_r[0] / k, sum_r[1] / k];
        let cost = if self.config.estimate_offset {
            sum_r2 - k * (w[0] * (mean_r[0] * mean_r[0]) + w[1] * (mean_r[1] * mean_r[1]))
        } else {
            sum_r2
        };
        (cost.max(0.0) / k, k / visited as f64, mean_r)
    }

    /// Every `stride`-th usable point placed by eq. 18 about the centre (scaled by
    /// `scale`, turned by the angle of `(sin, cos)`, the centre moved to `o`), with its
    /// feature and the map's sample there (`None` off the covered cells). The one
    /// placement of [`Matcher::mean_cost_at`] and [`Matcher::covered_trials_ratio`]; a
    /// unit scale and no turn place a point at exactly `o + rel`.
    fn placed_samples<'a>(
        &'a self,
        map: &'a MagMap,
        o: [f64; 2],
        (sin, cos): (f64, f64),
        scale: f64,
        stride: usize,
    ) -> impl Iterator<Item = (&'a [f64; 2], Option<Sample>)> + 'a {
        let [ox, oy] = o;
        self.rel_m
            .iter()
            .zip(&self.feat_ut)
            .step_by(stride)
            .map(move |(rel, m)| {
                // `scale * x == x` exactly for a unit scale.
                let (ux, uy) = (scale * rel[0], scale * rel[1]);
                let qx = cos * ux - sin * uy + ox;
                let qy = sin * ux + cos * uy + oy;
                (m, map.sample(qx, qy))
            })
    }

    /// Mean cost per point at `xi` over the median mean cost of the ring of placements
    /// shifted by [`MatcherConfig::contrast_radius_m`] (same turn), on `map`; `None`
    /// with fewer than [`CONTRAST_MIN_CELLS`] sufficiently covered ring cells.
    fn cost_contrast(
        &self,
        map: &MagMap,
        centre: [f64; 2],
        xi: [f64; 3],
        scale: f64,
        best: f64,
    ) -> Option<f64> {
        let cfg = &self.config;
        let mut costs = [0.0f64; CONTRAST_DIRECTIONS];
        let mut kept = 0usize;
        for k in 0..CONTRAST_DIRECTIONS {
            let a = std::f64::consts::TAU * k as f64 / CONTRAST_DIRECTIONS as f64;
            let shift = [
                xi[0] + cfg.contrast_radius_m * a.cos(),
                xi[1] + cfg.contrast_radius_m * a.sin(),
            ];
            let (cost, covered, _) =
                self.mean_cost_at(map, centre, shift, xi[2], scale, 2, f64::INFINITY);
            if covered >= cfg.min_covered_fraction && cost.is_finite() {
                costs[kept] = cost;
                kept += 1;
            }
        }
        if kept < CONTRAST_MIN_CELLS {
            return None;
        }
        let costs = &mut costs[..kept];
        costs.sort_unstable_by(f64::total_cmp);
        let median = if kept % 2 == 1 {
            costs[kept / 2]
        } else {
            0.5 * (costs[kept / 2 - 1] + costs[kept / 2])
        };
        if median > 0.0 {
            Some(best / median)
        } else {
            Some(f64::INFINITY)
        }
    }

    #[allow(clippy::too_many_arguments)]
    fn fill_result<const P: usize>(
        &self,
        out: &mut Match,
        map0: &MagMap,
        xi: &SVector<f64, P>,
        fin: &Eval<P>,
        n: usize,
        converged: bool,
        prior: Option<(Matrix2<f64>, Option<f64>)>,
        trials_heading: Option<f64>,
    ) {
        let cfg = &self.config;
        out.xi = [xi[0], xi[1], xi[2]];
        if has_offset(P) {
            out.offset_ut = [xi[3], xi[4]];
        }
        if let Some(k) = scale_index(P) {
            out.scale = xi[k].exp();
        }
        out.position_m = [out.centre_m[0] + xi[0], out.centre_m[1] + xi[1]];
        out.covered_fraction = fin.n_used as f64 / n as f64;
        out.cost = fin.cost;
        let n_res = 2 * fin.n_used;
        if fin.n_used > 0 {
            out.rms_residual_ut = (fin.ssr / n_res as f64).sqrt();
            out.explained_fraction = if fin.sst > 0.0 {
                1.0 - fin.ssr / fin.sst
            } else {
                0.0
            };
        }
        let reject = |out: &mut Match, r| out.verdict = Verdict::Rejected(r);
        if fin.n_used < ((cfg.min_covered_fraction * n as f64).ceil() as usize).max(P) {
            return reject(out, RejectReason::TooFewCoveredPoints);
        }
        if out.profile_std_ut < cfg.min_profile_std_ut {
            return reject(out, RejectReason::FlatProfile);
        }
        // Conditioning of H, scaled to unit diagonal.
        let mut scaled = fin.h;
        let mut d = SVector::<f64, P>::zeros();
        for i in 0..P {
            let hii = fin.h[(i, i)];
            if !(hii > 0.0 && hii.is_finite()) {
                return reject(out, RejectReason::IllConditioned);
            }
            d[i] = 1.0 / hii.sqrt();
        }
        for i in 0..P {
            for j in 0..P {
                scaled[(i, j)] *= d[i] * d[j];
            }
        }
        // Reciprocal condition number in the 1-norm, 1 / (|A|_1 |A^-1|_1).
        let Some(scaled_inv) = scaled.cholesky().map(|c| c.inverse()) else {
            return reject(out, RejectReason::IllConditioned);
        };
        let norm1 = |m: &SMatrix<f64, P, P>| {
            m.column_iter()
                .map(|c| c.iter().map(|v| v.abs()).sum::<f64>())
                .fold(0.0f64, f64::max)
        };
        let rcond = 1.0 / (norm1(&scaled) * norm1(&scaled_inv));
        if !(rcond >= cfg.min_rcond) {
            return reject(out, RejectReason::IllConditioned);
        }
        let Some(h_inv) = fin.h.try_inverse() else {
            return reject(out, RejectReason::IllConditioned);
        };
        // σ² from the residual (plain SSR, also with Huber: conservative).
        let dof = n_res.saturating_sub(P).max(1);
        let sigma2 = fin.ssr / dof as f64;
        let cov = if cfg.channel_sandwich_covariance {
            // A⁻¹ B A⁻¹ with per-channel residual variances (eq. 23 split by channel).
            let w = self.weights;
            let cs = self.channel_sums::<P>(map0, out.centre_m, xi);
            let s2 = |c: usize| 2.0 * cs.ssr[c] / dof as f64;
            let data = cs.h[0] * w[0] + cs.h[1] * w[1];
            let b = cs.h[0] * (w[0] * w[0] * s2(0))
                + cs.h[1] * (w[1] * w[1] * s2(1))
                + (fin.h - data) * sigma2;
            h_inv * b * h_inv
        } else {
            h_inv * sigma2
        };
        out.covariance = Matrix3::from_fn(|i, j| cov[(i, j)]);
        out.position_covariance_m2 = Matrix2::from_fn(|i, j| cov[(i, j)]);
        if !converged {
            return reject(out, RejectReason::NotConverged);
        }
        if out.rms_residual_ut > cfg.max_rms_residual_ut {
            return reject(out, RejectReason::ResidualTooHigh);
        }
        if out.explained_fraction < cfg.min_explained_fraction {
            return reject(out, RejectReason::PoorFit);
        }
        if let Some(max_contrast) = cfg.max_cost_contrast {
            out.evaluations += CONTRAST_DIRECTIONS;
            let best = fin.ssr / fin.n_used as f64;
            out.cost_contrast = self.cost_contrast(map0, out.centre_m, out.xi, out.scale, best);
            if out.cost_contrast.is_some_and(|c| !(c <= max_contrast)) {
                return reject(out, RejectReason::LowContrast);
            }
        }
        if let Some(ratio) = out.runner_up_cost_ratio {
            if !(ratio >= cfg.min_runner_up_ratio) {
                return reject(out, RejectReason::Ambiguous);
            }
        }
        let pos_sigma_m = max_eigenvalue_2x2(&out.position_covariance_m2).sqrt();
        if !(pos_sigma_m <= cfg.max_position_sigma_m) {
            return reject(out, RejectReason::Uncertain);
        }
        // Trials factor: a prior wider than 1 m lets the search try more placements.
        let trials = match (cfg.significance_covered_trials, prior) {
            (Some(ct), Some((p_cov, _))) => {
                let ratio = self.covered_trials_ratio(map0, out.centre_m, &p_cov, &ct);
                if cfg.significance_prior_exponent == 2.0 {
                    ratio
                } else {
                    ratio.powf(0.5 * cfg.significance_prior_exponent)
                }
            }
            _ => self.prior_width_trials(prior, trials_heading),
        };
        if !(pos_sigma_m * out.rms_residual_ut * trials <= cfg.max_sigma_residual_ut_m) {
            return reject(out, RejectReason::LowSignificance);
        }
        if has_offset(P) && (xi[3].abs() > cfg.max_offset_ut || xi[4].abs() > cfg.max_offset_ut) {
            return reject(out, RejectReason::OffsetTooLarge);
        }
        if let Some((p_cov, heading_sigma)) = prior {
            let s = p_cov + out.position_covariance_m2;
            let t = nalgebra::Vector2::new(xi[0], xi[1]);
            let d2 = s
                .try_inverse()
                .map_or(f64::INFINITY, |s_inv| (t.transpose() * s_inv * t)[(0, 0)]);
            out.mahalanobis2 = Some(d2);
            if !(d2 <= cfg.gate_chi2) {
                return reject(out, RejectReason::JumpTooLarge);
            }
            if let Some(sh) = heading_sigma {
                let var = sh * sh + out.covariance[(2, 2)];
                if xi[2] * xi[2] / var > 9.0 {
                    return reject(out, RejectReason::JumpTooLarge);
                }
            }
        }
        out.verdict = Verdict::Accepted;
    }

    /// The trials factor `s^a` from the prior's width ([`MatcherConfig::max_sigma_residual_ut_m`]).
    fn prior_width_trials(
        &self,
        prior: Option<(Matrix2<f64>, Option<f64>)>,
        trials_heading: Option<f64>,
    ) -> f64 {
        let cfg = &self.config;
        let prior_sigma_m = prior.map_or(1.0, |(p_cov, _)| {
            let var = max_eigenvalue_2x2(&p_cov).max(0.0);
            let turn = match trials_heading {
                Some(sh) if cfg.significance_heading => {
                    let lever = cfg
                        .significance_heading_lever_m
                        .unwrap_or_else(|| self.rms_lever_m());
                    (sh * lever).powi(2)
                }
                _ => 0.0,
            };
            (var + turn).sqrt().max(1.0)
        });
        if cfg.significance_prior_exponent == 1.0 {
            prior_sigma_m
        } else {
            prior_sigma_m.powf(cfg.significance_prior_exponent)
        }
    }

    /// `max(1, A / A_1)` of [`MatcherConfig::significance_covered_trials`]: the covered
    /// area of the prior's search region (placements of the sequence about `centre` on
    /// a midpoint grid of cells, each counted when at least `min_covered_fraction` of
    /// every other point falls on covered cells of `map`) over the region of the 1 m
    /// reference prior.
    fn covered_trials_ratio(
        &self,
        map: &MagMap,
        centre: [f64; 2],
        p_cov: &Matrix2<f64>,
        ct: &CoveredTrials,
    ) -> f64 {
        let cfg = &self.config;
        let k = cfg.search_sigmas;
        let half = |var: f64| {
            let h = k * var.max(0.0).sqrt();
            if ct.clip_to_search {
                h.min(cfg.max_search_radius_m)
            } else {
                h
            }
        };
        let (hx, hy) = (half(p_cov[(0, 0)]), half(p_cov[(1, 1)]));
        let cell = ct
            .cell_m
            .max(hx / COVERED_TRIALS_HALF_CELLS)
            .max(hy / COVERED_TRIALS_HALF_CELLS);
        // Midpoint grid: cell centres at (i + 1/2) cell within the half-widths, so that
        // the count times the cell's area is the region's area to within a cell.
        let cells = |h: f64| (h / cell + 0.5).floor() as i64;
        let (nx, ny) = (cells(hx), cells(hy));
        // Every other point, as the coarse search samples them.
        let n = self.rel_m.len().div_ceil(2);
        let need = (cfg.min_covered_fraction * n as f64).ceil() as usize;
        let allowed_misses = n - need.min(n);
        let mut covered_cells = 0usize;
        for iy in -ny..ny {
            for ix in -nx..nx {
                let ox = centre[0] + (ix as f64 + 0.5) * cell;
                let oy = centre[1] + (iy as f64 + 0.5) * cell;
                let (mut hits, mut misses) = (0usize, 0usize);
                for (_, s) in self.placed_samples(map, [ox, oy], (0.0, 1.0), 1.0, 2) {
                    if s.is_some() {
                        hits += 1;
                        if hits >= need {
                            break;
                        }
                    } else {
                        misses += 1;
                        if misses > allowed_misses {
                            break;
                        }
                    }
                }
                if hits >= need && misses <= allowed_misses {
                    covered_cells += 1;
                }
            }
        }
        let area = covered_cells as f64 * cell * cell;
        (area / (2.0 * k).powi(2)).max(1.0)
    }

    /// RMS distance of the usable points from the newest point (the centre of the
    /// turn), metres: the lever arm of [`MatcherConfig::significance_heading`].
    fn rms_lever_m(&self) -> f64 {
        let n = self.rel_m.len();
        if n == 0 {
            return 0.0;
        }
        let ss: f64 = self.rel_m.iter().map(|r| r[0] * r[0] + r[1] * r[1]).sum();
        (ss / n as f64).sqrt()
    }

    /// RMS deviation of all usable features from their mean, both channels pooled, µT.
    fn profile_std_ut(&self) -> f64 {
        let n = self.feat_ut.len();
        if n == 0 {
            return 0.0;
        }
        let mut mean = [0.0; 2];
        for f in &self.feat_ut {
            mean[0] += f[0];
            mean[1] += f[1];
        }
        mean[0] /= n as f64;
        mean[1] /= n as f64;
        let ss: f64 = self
            .feat_ut
            .iter()
            .map(|f| {
                self.weights[0] * (f[0] - mean[0]).powi(2)
                    + self.weights[1] * (f[1] - mean[1]).powi(2)
            })
            .sum();
        (ss / (2 * n) as f64).sqrt()
    }

    /// Residuals, `H` (eq. 23) and the right-hand side of eq. 22 at `xi`, over the points
    /// on covered cells. Only with `FULL` the fit statistics `ssr` (without Huber it is
    /// the cost, the same sum) and `sst`, which only the final result needs: a descent's
    /// steps go without their sums.
    fn evaluate<const P: usize, const FULL: bool>(
        &self,
        map: &MagMap,
        centre: [f64; 2],
        xi: &SVector<f64, P>,
    ) -> Eval<P> {
        // Plain least squares compiled on its own: no per-residual branch, and the unit
        // weight multiplies vanish (`1.0 * x == x` exactly: the same sums).
        let mut none = ChannelSums::zeros();
        let n = &mut none;
        match (self.config.huber_delta_ut.is_some(), self.weighted) {
            (true, true) => self.evaluate_loss::<P, true, FULL, true, false>(map, centre, xi, n),
            (true, false) => self.evaluate_loss::<P, true, FULL, false, false>(map, centre, xi, n),
            (false, true) => self.evaluate_loss::<P, false, FULL, true, false>(map, centre, xi, n),
            (false, false) => {
                self.evaluate_loss::<P, false, FULL, false, false>(map, centre, xi, n)
            }
        }
    }

    /// The per-channel sums at `xi` on `map` (one more pass, only for
    /// [`MatcherConfig::channel_sandwich_covariance`]).
    fn channel_sums<const P: usize>(
        &self,
        map: &MagMap,
        centre: [f64; 2],
        xi: &SVector<f64, P>,
    ) -> ChannelSums<P> {
        let mut cs = ChannelSums::zeros();
        if self.config.huber_delta_ut.is_some() {
            self.evaluate_loss::<P, true, false, true, true>(map, centre, xi, &mut cs);
        } else {
            self.evaluate_loss::<P, false, false, true, true>(map, centre, xi, &mut cs);
        }
        cs
    }

    /// [`Matcher::evaluate`], with the fit statistics when `full`.
    fn evaluate_full<const P: usize>(
        &self,
        map: &MagMap,
        centre: [f64; 2],
        xi: &SVector<f64, P>,
        full: bool,
    ) -> Eval<P> {
        if full {
            self.evaluate::<P, true>(map, centre, xi)
        } else {
            self.evaluate::<P, false>(map, centre, xi)
        }
    }

    /// [`Matcher::evaluate`] with (`HUBER`) or without the Huber loss, with (`WEIGHTED`) or
    /// without the channel weights and per-channel sums.
    #[allow(clippy::too_many_arguments)]
    fn evaluate_loss<
        const P: usize,
        const HUBER: bool,
        const FULL: bool,
        const WEIGHTED: bool,
        const SPLIT: bool,
    >(
        &self,
        map: &MagMap,
        centre: [f64; 2],
        xi: &SVector<f64, P>,
        split: &mut ChannelSums<P>,
    ) -> Eval<P> {
        let (sin, cos) = xi[2].sin_cos();
        // The scale of the offsets from the centre (`1.0 * x == x` exactly without it).
        let es = scale_index(P).map_or(1.0, |k| xi[k].exp());
        // Shift plus centre: the transformed point in the map frame.
        let cx = xi[0] + centre[0];
        let cy = xi[1] + centre[1];
        let huber = self.config.huber_delta_ut;
        // Unit weights compiled away without `WEIGHTED` (`1.0 * x == x` exactly).
        let cw = if WEIGHTED { self.weights } else { [1.0; 2] };
        let mut e = Eval {
            h: SMatrix::<f64, P, P>::zeros(),
            g: SVector::<f64, P>::zeros(),
            cost: 0.0,
            ssr: 0.0,
            sst: 0.0,
            n_used: 0,
        };
        let mut sum_m = [0.0; 2];
        let mut sum_m2 = [0.0; 2];
        let mut j = SVector::<f64, P>::zeros();
        // Two passes per chunk of points: the map samples first, then the sums. The sums
        // are the same, in the same order, as in one pass; but no accumulator has to
        // survive a call to `MagMap::sample` (which the compiler does not inline), so
        // they stay in registers instead of being spilled and reloaded at every point.
        let mut samples = [None::<Sample>; EVAL_CHUNK];
        for (rels, feats) in self
            .rel_m
            .chunks(EVAL_CHUNK)
            .zip(self.feat_ut.chunks(EVAL_CHUNK))
        {
            for (rel, slot) in rels.iter().zip(samples.iter_mut()) {
                // Eq. 18 about the centre (rel = P_k - centre), scaled by `es`.
                let (ux, uy) = (es * rel[0], es * rel[1]);
                let qx = cos * ux - sin * uy + cx;
                let qy = sin * ux + cos * uy + cy;
                *slot = map.sample(qx, qy);
            }
            for ((rel, m), s) in rels.iter().zip(feats).zip(&samples) {
                let Some(s) = s else {
                    continue;
                };
                // Eq. 24: dP/d(dphi) of the rotated relative point; dP/du (u = ln s) is
                // the rotated scaled relative point itself.
                let (ux, uy) = (es * rel[0], es * rel[1]);
                let dpx_dphi = -sin * ux - cos * uy;
                let dpy_dphi = cos * ux - sin * uy;
                for ch in 0..2 {
                    let gx = f64::from(s.grad[ch][0]);
                    let gy = f64::from(s.grad[ch][1]);
                    let offset = if has_offset(P) { xi[3 + ch] } else { 0.0 };
                    // Residual of eq. 17 (with the optional offset in the model).
                    let r = m[ch] - offset - f64::from(s.value[ch]);
                    // Row of ∇M_i · ∂P_k/∂ξ (eqs. 20-24), plus ∂/∂b_i = 1.
                    j[0] = gx;
                    j[1] = gy;
                    j[2] = gx * dpx_dphi + gy * dpy_dphi;
                    if has_offset(P) {
                        j[3] = if ch == 0 { 1.0 } else { 0.0 };
                        j[4] = if ch == 1 { 1.0 } else { 0.0 };
                    }
                    if let Some(k) = scale_index(P) {
                        j[k] = gx * dpy_dphi - gy * dpx_dphi;
                    }
                    let (w, rho) = match huber {
                        Some(delta) if HUBER && r.abs() > delta => {
                            (delta / r.abs(), 2.0 * delta * r.abs() - delta * delta)
                        }
                        _ => (1.0, r * r),
                    };
                    // The channel's weight (exact no-op at the default 1).
                    let wc = cw[ch];
                    let w_huber = w;
                    let w = wc * w;
                    // Eq. 23 and the sum of eq. 22 (IRLS weight w for Huber).
                    for a in 0..P {
                        let wja = w * j[a];
                        for b in 0..=a {
                            e.h[(a, b)] += wja * j[b];
                        }
                        e.g[a] += wja * r;
                    }
                    if SPLIT {
                        for a in 0..P {
                            let wja = w_huber * j[a];
                            for b in 0..=a {
                                split.h[ch][(a, b)] += wja * j[b];
                            }
                        }
                        split.ssr[ch] += r * r;
                    }
                    e.cost += wc * rho;
                    if FULL && HUBER {
                        e.ssr += wc * (r * r);
                    }
                    if FULL {
                        sum_m[ch] += m[ch];
                        sum_m2[ch] += m[ch] * m[ch];
                    }
                }
                e.n_used += 1;
            }
        }
        e.h.fill_upper_triangle_with_lower_triangle();
        if SPLIT {
            for h in &mut split.h {
                h.fill_upper_triangle_with_lower_triangle();
            }
        }
        if !HUBER {
            // r * r summed in the same order as the cost's rho = r * r.
            e.ssr = e.cost;
        }
        if let Some(k) = scale_index(P) {
            // The Gaussian prior on u = ln s as one more residual, 0 - √w u (w in µT²):
            // in the cost and H, not in the fit statistics.
            let w = (self.config.scale_prior_residual_ut / self.config.scale_prior_sigma).powi(2);
            let u = xi[k];
            e.h[(k, k)] += w;
            e.g[k] -= w * u;
            e.cost += w * u * u;
        }
        if FULL && e.n_used > 0 {
            let k = e.n_used as f64;
            for ch in 0..2 {
                e.sst += cw[ch] * (sum_m2[ch] - sum_m[ch] * sum_m[ch] / k).max(0.0);
            }
        }
        e
    }
}

/// Largest eigenvalue of a symmetric 2x2 matrix.
fn max_eigenvalue_2x2(m: &Matrix2<f64>) -> f64 {
    let a = m[(0, 0)];
    let b = 0.5 * (m[(0, 1)] + m[(1, 0)]);
    let d = m[(1, 1)];
    0.5 * (a + d) + (0.25 * (a - d) * (a - d) + b * b).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A smooth two-channel field with a few µT of structure per metre.
    fn field_map() -> MagMap {
        MagMap::from_fn(0.0, 0.0, 0.4, 60, 60, |x, y| {
            [
                (20.0 + 6.0 * (0.9 * x).sin() * (0.7 * y).cos()) as f32,
                (-35.0 + 4.0 * (0.5 * x + 0.8 * y).sin()) as f32,
            ]
        })
        .unwrap()
    }

    #[test]
    fn early_exit_of_the_search_pass_only_drops_costs_at_or_above_the_bound() {
        let map = field_map();
        let mut matcher = Matcher::new(MatcherConfig::default()).unwrap();
        // A 7 m curved track through the middle of the map, features from the field.
        let centre = [12.0, 12.0];
        for k in 0..71 {
            let t = k as f64 * 0.1;
            let p = [5.0 + t, 9.0 + 0.3 * t + 0.05 * t * t];
            let f = map.sample(p[0], p[1]).unwrap().value;
            matcher.push_point(centre, p, [f64::from(f[0]), f64::from(f[1])]);
        }
        let (mut dropped, mut kept) = (0, 0);
        for iy in -6..=6 {
            for ix in -6..=6 {
                let shift = [0.5 * ix as f64 - 6.0, 0.5 * iy as f64 - 2.0];
                let (full, covered, _) =
                    matcher.mean_cost_at(&map, centre, shift, 0.0, 1.0, 2, f64::INFINITY);
                for bound in [0.0, 1.0, 5.0, 20.0, 80.0] {
                    let (early, c, _) =
                        matcher.mean_cost_at(&map, centre, shift, 0.0, 1.0, 2, bound);
                    if early.is_finite() {
                        assert_eq!(early.to_bits(), full.to_bits());
                        assert_eq!(c.to_bits(), covered.to_bits());
                        kept += 1;
                    } else {
                        assert!(!(full < bound), "{full} < {bound} dropped at {shift:?}");
                        dropped += 1;
                    }
                }
            }
        }
        // Both branches were exercised.
        assert!(dropped > 50 && kept > 50, "dropped {dropped}, kept {kept}");
    }

    /// The field of [`field_map`] on a 40 m square, covered only on the strip
    /// `18 m <= y <= 21 m` (a corridor) when `corridor`.
    fn square_map(corridor: bool) -> MagMap {
        MagMap::from_fn(0.0, 0.0, 0.2, 201, 201, |x, y| {
            if !corridor || (18.0..=21.0).contains(&y) {
                [
                    (20.0 + 6.0 * (0.9 * x).sin() * (0.7 * y).cos()) as f32,
                    (-35.0 + 4.0 * (0.5 * x + 0.8 * y).sin()) as f32,
                ]
            } else {
                [f32::NAN; 2]
            }
        })
        .unwrap()
    }

    #[test]
    fn covered_trials_count_a_corridor_as_a_line_and_accept_what_the_area_factor_refuses() {
        let map = square_map(true);
        // A 7 m walk along the corridor, with a deterministic 0.5 µT disturbance.
        let points: Vec<[f64; 2]> = (0..71).map(|k| [16.0 + 0.1 * k as f64, 19.5]).collect();
        let features: Vec<[f64; 2]> = points
            .iter()
            .enumerate()
            .map(|(k, p)| {
                let v = map.sample(p[0], p[1]).unwrap().value;
                let e = 0.5 * (1.7 * k as f64).sin();
                [f64::from(v[0]) + e, f64::from(v[1]) - e]
            })
            .collect();
        let prior = Prior::isotropic(3.0);
        let levels = std::slice::from_ref(&map);
        let off = MatcherConfig {
            max_sigma_residual_ut_m: 1e9,
            ..MatcherConfig::default()
        };
        let m = Matcher::new(off)
            .unwrap()
            .match_points(levels, &points, &features, Some(&prior))
            .unwrap();
        assert!(m.verdict.is_accepted(), "{:?}", m.verdict);
        let product = max_eigenvalue_2x2(&m.position_covariance_m2).sqrt() * m.rms_residual_ut;
        assert!(product > 0.0);
        // The covered placements: 12 m along the corridor, about 3 m across it, over the
        // 4 m x 4 m region of the 1 m prior (2.25), against the area factor's 9.
        let covered = MatcherConfig {
            significance_covered_trials: Some(CoveredTrials::default()),
            ..off
        };
        let mut matcher = Matcher::new(covered).unwrap();
        matcher
            .match_points(levels, &points, &features, Some(&prior))
            .unwrap();
        let p_cov = Matrix2::new(9.0, 0.0, 0.0, 9.0);
        let ratio = matcher.covered_trials_ratio(
            &map,
            *points.last().unwrap(),
            &p_cov,
            &CoveredTrials::default(),
        );
        assert!((1.5..=4.5).contains(&ratio), "covered ratio {ratio}");
        // A limit between the two factors: the area factor refuses, the count accepts.
        let limit = 6.0 * product;
        let area = Matcher::new(MatcherConfig {
            max_sigma_residual_ut_m: limit,
            ..MatcherConfig::default()
        })
        .unwrap()
        .match_points(levels, &points, &features, Some(&prior))
        .unwrap();
        assert_eq!(
            area.verdict,
            Verdict::Rejected(RejectReason::LowSignificance)
        );
        let count = Matcher::new(MatcherConfig {
            max_sigma_residual_ut_m: limit,
            ..covered
        })
        .unwrap()
        .match_points(levels, &points, &features, Some(&prior))
        .unwrap();
        assert!(count.verdict.is_accepted(), "{:?}", count.verdict);
        assert_eq!(count.xi, m.xi);
        // The whole region covered (the uncut field): the count is the area again.
        let open = square_map(false);
        let mut on_open = Matcher::new(covered).unwrap();
        on_open
            .match_points(
                std::slice::from_ref(&open),
                &points,
                &features,
                Some(&prior),
            )
            .unwrap();
        let full = on_open.covered_trials_ratio(
            &open,
            *points.last().unwrap(),
            &p_cov,
            &CoveredTrials::default(),
        );
        assert!((full - 9.0).abs() < 1e-9, "full-map ratio {full}");
        // And an invalid cell is refused.
        let bad = MatcherConfig {
            significance_covered_trials: Some(CoveredTrials {
                cell_m: 0.0,
                ..CoveredTrials::default()
            }),
            ..MatcherConfig::default()
        };
        assert!(Matcher::new(bad).is_err());
    }
}

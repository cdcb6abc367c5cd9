//! The navigator's settings: [`IntegrationConfig`] (how matches enter the filter, and the
//! aids beyond the paper, each a field), [`AxisHoldCount`] and [`NavigatorConfig`]. Their
//! defaults and range checks are in `defaults.rs`.

use ins_pdr::{CovarianceForm, PdrConfig};
use mag_map::MagMap;
use mm_gn::{MatcherConfig, SequenceConfig};
use serde::{Deserialize, Serialize};

#[cfg(doc)]
use super::NavMap;

/// How the heading updates of [`IntegrationConfig::axis_hold_sigma_deg`] within one
/// straight run count (`docs/results.md`, `### The axis hold counted once per run
/// (session 13)`). A run is the consecutive steps that are held; it ends at a step that
/// is not (a turn, a step off a corridor) or at a pose reset.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum AxisHoldCount {
    /// Every held step is an independent observation of sigma `σ` (the default): a run
    /// of `n` steps shrinks the heading variance towards `σ²/n`.
    #[default]
    Step,
    /// The heading variance is never taken below `σ²` by the hold: at each held step
    /// with heading variance `P > σ²` the update's sigma is `σ·√(P/(P−σ²))`, which
    /// leaves exactly `σ²`; with `P ≤ σ²` no update. An error shared by every
    /// observation of the run cannot be averaged below its own variance.
    Floor,
    /// The run counts as one observation of sigma `σ`: with `P₀` the heading variance
    /// before the run's first update, no update of the run takes the variance below
    /// `B = P₀σ²/(P₀+σ²)` (the first one is the plain update, which leaves `B`; later
    /// ones with `P > B` use the sigma that leaves `B`, the others none).
    Run,
    /// The `k`-th update of a run has sigma `σ·√k` (the information of a run grows as
    /// `ln n` instead of `n`).
    Sqrt,
}

/// The sigma of a heading update that takes a variance `p` to `bound` (`None` when `p`
/// is not above it): `p·r²/(p+r²) = bound`.
pub(crate) fn sigma_to_bound(p: f64, bound: f64) -> Option<f64> {
    (p > bound && bound > 0.0).then(|| (p * bound / (p - bound)).sqrt())
}

/// Settings of the INS/MM integration itself (the PDR, sequence and matcher have theirs).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct IntegrationConfig {
    /// Number of map pyramid levels used for coarse-to-fine matching (1 = full
    /// resolution only). Default 3 (0.1, 0.2, 0.4 m).
    pub pyramid_levels: usize,
    /// Gate on the squared Mahalanobis distance of a match against the EKF's predicted
    /// position (χ², 2 dof). Default: the 99 % point, 9.21.
    pub gate_mahalanobis2: f64,
    /// Lower bound on the standard deviation of a match position fed to the EKF, metres:
    /// `σ² H⁻¹` is optimistic when residuals are correlated along the sequence. Default 0.3.
    pub match_sigma_floor_m: f64,
    /// Factor on the match covariance before it enters the EKF. Default 4.0 (the
    /// 70 resampled points of a 7 m sequence are far from independent).
    pub match_cov_scale: f64,
    /// Shape of the match position noise given to the EKF. 0 = off (default): the
    /// isotropic floor, `match_cov_scale · C + match_sigma_floor_m² · I` with `C` the
    /// matcher's `σ² H⁻¹`, whose floor dominates (0.3 m against the matcher's 0.03-0.05
    /// m), so the filter takes every match as equally good in all directions. γ > 0:
    /// the noise keeps the matcher's axes; along its strong axis the variance is as
    /// with the isotropic form (`match_cov_scale · λ_min + floor²`), along its weak
    /// axis that standard deviation times `min((λ_max / λ_min)^(γ/2),`
    /// [`IntegrationConfig::match_cov_shape_max_ratio`]`)`, i.e. the matcher's axis
    /// ratio to the power γ, capped (accepted matches' errors along the weak / strong
    /// axis on synthetic building B: ratio 1.3 at a matcher ratio of 1-1.5, 2.0 at 2-2.5,
    /// 3.4 at ≥ 4). Only the closed loop's EKF update (and with
    /// [`IntegrationConfig::match_cov_shape_in_gate`] its gate); the heading fix and the
    /// open loop's placement gate keep their forms.
    pub match_cov_shape_gamma: f64,
    /// Cap on the axis ratio of that shaped noise (weak over strong standard deviation;
    /// values below 1 count as 1). Default 4.
    pub match_cov_shape_max_ratio: f64,
    /// Also gate the closed loop's matches with that shaped noise (a gate wider along
    /// the matcher's weak axis). Default false: only the EKF update takes the shape.
    pub match_cov_shape_in_gate: bool,
    /// Step-length scale from fix-to-fix displacements, 0 = off (default): the closed
    /// loop's accepted matches are chained into baselines of at least this many metres
    /// walked (the PDR's dead-reckoned path, [`ins_pdr::Pdr::propagated_m`]), and on each
    /// the ratio of the two fixes' displacement along the PDR's chord to that chord's
    /// length is a measurement of the step-length scale's remaining error, taken by a
    /// scalar Kalman filter (its variance grows by
    /// [`IntegrationConfig::scale_chain_rw_per_sqrt_m`]² per metre) whose correction
    /// multiplies the PDR's step-velocity scale (`Pdr::scale_steps`). The fixes' noise
    /// along the chord is `scale_chain_cov_scale · uᵀCu + scale_chain_floor_m²` (`C` the
    /// matcher's covariance, `u` the chord's direction), so a baseline along the field's
    /// weak direction counts less. Windows 7 m apart share no data, unlike consecutive
    /// fixes, whose correlated errors the per-fix integrator (`PdrConfig::step_scale_gain`)
    /// takes.
    pub scale_chain_baseline_m: f64,
    /// Random walk of that scale per √m walked. Default 0.005 (the PF's).
    pub scale_chain_rw_per_sqrt_m: f64,
    /// Initial standard deviation of that scale. Default 0.03 (the PF's).
    pub scale_chain_init_sigma: f64,
    /// Factor on the matcher's covariance in a fix's noise along the chord. Default 25
    /// (the matcher's σ is 4-6× smaller than the accepted matches' errors on building B).
    pub scale_chain_cov_scale: f64,
    /// Floor of a fix's standard deviation along the chord, m. Default 0.1.
    pub scale_chain_floor_m: f64,
    /// A baseline whose ratio is off 1 by more than this is skipped (the chain restarts
    /// at its newest fix). Default 0.15.
    pub scale_chain_max_rel: f64,
    /// The chord must be at least this share of the baseline's path (a U-turn's chord
    /// says little). Default 0.5.
    pub scale_chain_min_straightness: f64,
    /// Lower bound on the prior position sigma given to the matcher's jump gate, metres.
    /// Default 1.0.
    pub prior_sigma_floor_m: f64,
    /// Extra standard deviation added (in quadrature, per axis) to the innovation
    /// covariance for the gate only, metres: the EKF's position covariance shrinks to a
    /// few centimetres after a run of matches, while single matches on a gridded map
    /// scatter by a few decimetres with longer tails (accepted matches on synthetic
    /// building A: p95 0.6 m), so a pure χ² gate can refuse good matches. Default 0:
    /// with the robustness start of evaluation.md (2 m, 15° off) 0.5 m let false
    /// matches through on building B.
    pub gate_floor_m: f64,
    /// Growth of the closed loop's EKF gate with the distance walked since the last
    /// accepted closed-loop fix, metres per metre: `min(gate_growth_per_m · walked,
    /// gate_growth_max_m)` is added in quadrature (per axis) to the gate's innovation
    /// covariance, as [`IntegrationConfig::prior_growth_per_m`] widens the matcher's
    /// prior, and a fix that passes only thanks to it first raises the filter's position
    /// sigma to the size of its correction (as the gate recovery does), so that the
    /// filter takes it. On IPIN the filter drifts 3-6 m off in long stretches without a
    /// fix while its covariance stays near 1 m, and the gate refuses the few matches
    /// (and refused-vote fixes) there, nearly all within 1.5 m of the truth
    /// (`docs/results.md`, `### The IPIN tails without a fix`). 0 = off (default).
    pub gate_growth_per_m: f64,
    /// Cap on that growth, metres. Default 2.
    pub gate_growth_max_m: f64,
    /// With [`IntegrationConfig::gate_growth_per_m`]: only a sharp candidate that needs
    /// little turn passes the widened gate, by the refused vote's checks
    /// ([`IntegrationConfig::refused_vote_max_turn_deg`],
    /// [`IntegrationConfig::refused_vote_max_sigma_m`]). Default off.
    pub gate_growth_sharp: bool,
    /// With [`IntegrationConfig::gate_growth_per_m`]: a fix passes the widened gate only
    /// when it and the candidates the narrow gate refused right before it that the wide
    /// one would pass, this many (the newest included, no accepted fix between them),
    /// agree on the correction ([`IntegrationConfig::gate_recovery_agree_m`]). 0 and 1:
    /// the newest alone. Default 1.
    pub gate_growth_agree: usize,
    /// Feed the rotation of each accepted match to the EKF as a heading fix. Default on.
    pub heading_updates: bool,
    /// With `MatcherConfig::estimate_scale`: the step-length scale of the closed loop's
    /// PDR is multiplied by `s^gain` after each accepted closed-loop match of scale `s`
    /// (`Pdr::scale_steps`, within `PdrConfig::step_scale_limits`), so that a walked
    /// distance the matches find a few per cent off is corrected for the next steps.
    /// Consecutive windows overlap by 6 of their 7 m, so one scale error is seen by
    /// about seven matches. 0 = off (default).
    pub match_scale_gain: f64,
    /// Lower bound on the standard deviation of such a heading fix, degrees. Default 5
    /// (measured: 2° is best on the synthetic buildings, but on IPIN 2023 floor 0 a
    /// few accepted matches with a distorted INS contour then turned the track wrongly;
    /// 5° keeps the synthetic MM/INS RMS within 0.05 m of that and gives the best IPIN
    /// p75).
    pub heading_sigma_floor_deg: f64,
    /// Share of the closed-loop fix's remaining correction added to the `mm_ins`
    /// output (not to the filter): after an accepted fix the EKF has moved only part of
    /// the way to it (about half, by the gain), and its track at the match epochs is
    /// 10-45 % further from the truth than the matches themselves (synthetic
    /// buildings); taking more in the filter was tried and is worse (the next matches
    /// start from the filter's track, and a larger gain follows their correlated
    /// errors). The output is the filter's position plus this share of (fix − filter
    /// after the update), held until the next fix or for
    /// [`IntegrationConfig::output_fix_hold_m`] walked. The filter, the matches and
    /// their gating do not change. 0 = off (the output is the filter's position).
    /// Default 0.5 (measured in `docs/results.md`, "Where the MM/INS error comes
    /// from": synthetic MM/INS RMS 2-3 % and median 5-7 % lower, IPIN 2023, ILC and
    /// `cargo xtask faults` unchanged).
    pub output_fix_share: f64,
    /// How far that output offset is held after its fix, metres walked. Default 2.
    pub output_fix_hold_m: f64,
    /// Growth of the matcher's prior position sigma with the distance walked since the
    /// last accepted closed-loop match, metres per metre (added in quadrature to the
    /// EKF's own covariance). The EKF's covariance grows with its process noise, which
    /// real phones' heading and step-length errors outrun (on IPIN 2023 the INS drifts
    /// 0.2-0.3 m per metre walked after a turn), so after a run of rejections the
    /// search would stay too narrow to find the walker again. Default 0.1.
    pub prior_growth_per_m: f64,
    /// Cap on that growth, metres (0 = none). Default 2: a lost closed loop's prior
    /// otherwise grows until the matcher's coarse search covers its whole
    /// `max_search_radius_m` (17 x 17 cells) on every attempt; measured
    /// (`docs/results.md`, "Re-acquisition throttle"): ILC F1 a quarter fewer matcher
    /// passes, ILC F2 better, `map-hole` recovered sooner, IPIN and the synthetic
    /// buildings unchanged; 1 m cost the cross-device IPIN split 0.2 m.
    pub prior_growth_max_m: f64,
    /// Gate recovery: when this many matches in a row were accepted by the matcher but
    /// refused by the EKF gate, and they agree on the correction (see
    /// `gate_recovery_agree_m`), the filter is taken to be over-confident: its position
    /// sigma is raised to the size of the correction and the newest match is applied.
    /// 0 = never. Default 4 (3 until session 6: with the local axes it let three
    /// consecutive matches 3.6-3.9 m off, which share most of their 7 m of data, override
    /// a filter 0.7 m from the truth in the `map-hole` fault; 4 changes no fault's
    /// recovery and no synthetic figure, and costs IPIN 0.08 ± 0.04 m over the folds).
    pub gate_recovery_matches: usize,
    /// How far the corrections (match minus filter position) of those gated matches may
    /// lie from their mean, metres. Default 1.0.
    pub gate_recovery_agree_m: f64,
    /// Re-acquisition: after this many closed-loop match attempts in a row without an
    /// accepted one, each attempt that fails also tries the sequence turned about its
    /// newest point by multiples of `reacquire_step_deg` out to
    /// `reacquire_span_deg` (a heading lost in an IMU gap during a turn, or a gyro that
    /// clipped, leaves a track of the right shape pointing the wrong way, which the
    /// Gauss-Newton basin of about ±10° cannot reach). The best accepted hypothesis is
    /// used only if no other hypothesis placing the walker more than 2 m away comes
    /// within `reacquire_ratio` of its cost; it then resets the closed loop's position
    /// and heading (with the initial sigmas). Turns are tried only within 3 standard
    /// deviations of the filter's own heading uncertainty, or out to the full span after
    /// a bridged IMU gap (whose turn is lost, while the filter's heading sigma does not
    /// show it for long): a filter that has reason to trust its heading is not searched
    /// beyond it, since every extra hypothesis is a chance of a false match (measured:
    /// the full span always gave false re-acquisitions on the `map-hole` and `wrong-map`
    /// faults of `cargo xtask faults`). 0 = never. Default 10.
    pub reacquire_after_rejections: usize,
    /// Angle step of the re-acquisition hypotheses, degrees. Default 15.
    pub reacquire_step_deg: f64,
    /// Largest turn tried by re-acquisition, degrees (at most 180). Default 90.
    pub reacquire_span_deg: f64,
    /// Throttle of a long re-acquisition: once the search has been due on
    /// [`IntegrationConfig::reacquire_every_after`] attempts in a row without a match,
    /// it runs only on every `reacquire_every`-th further attempt, and on the attempt
    /// right after one that found a candidate (its confirmation, see
    /// [`IntegrationConfig::reacquire_confirmations`], needs consecutive attempts). Not
    /// while the heading is suspect after a bridged IMU gap or a clipped gyro: that is
    /// the search's fault case, where every attempt searches. Where matching barely
    /// works (ILC) the walker is lost most of the walk and each search costs up to 12
    /// matches besides the plain one. 0 or 1 = every attempt.
    pub reacquire_every: usize,
    /// Attempts on which the search was due before [`IntegrationConfig::reacquire_every`]
    /// applies. Defaults 4 and 5, by measurement (`docs/results.md`, "Re-acquisition
    /// throttle"): on ILC F1 a third fewer matcher passes, no figure changed on the
    /// synthetic buildings, IPIN, ILC or `cargo xtask faults`.
    pub reacquire_every_after: usize,
    /// Required cost ratio of the runner-up hypothesis over the best one. Default 1.5.
    pub reacquire_ratio: f64,
    /// A re-acquisition is used only when this many consecutive attempts found the same
    /// hypothesis: turns within one step and corrections (match minus filter position)
    /// within `gate_recovery_agree_m` of their mean. Default 2.
    pub reacquire_confirmations: usize,
    /// The first match the EKF gate passes after a bridged IMU gap or a clipped gyro is
    /// applied at once only when its correction (match minus filter position) is at most
    /// this, metres; a larger one waits for a second match agreeing with it within
    /// [`IntegrationConfig::gate_recovery_agree_m`]: the covariance bridged over a gap is
    /// wide, so the gate passes almost anything then (measured: a single false match 1 s
    /// after a 5 s gap moved synthetic building B's test-01 12 m off, for good). The
    /// same holds for the first match after the start (the given start's covariance is
    /// wide as well: the one false accept of the `wrong-map` fault was such a first
    /// match, 4 m off). 0 = off. Default 2.
    pub suspect_confirm_m: f64,
    /// See [`IntegrationConfig::suspect_confirm_m`], metres walked: > 0, a large first
    /// match (after the start, a bridged IMU gap or a clipped gyro) is confirmed only by
    /// an agreeing held or gated match whose attempt lies at least this far back along
    /// the walk, i.e. by a window sharing little of its data (consecutive windows share
    /// most of their 7 m, so two false matches of the same wrong place agree as readily
    /// as two right ones); and until that first match, a gate recovery also needs such
    /// an agreeing match this far back. 0 = off (the previous match confirms). Default 0
    /// (measured in `docs/results.md`, `### Wrong-map false accepts on 60 walks
    /// (session 13)`: all the `wrong-map` false accepts of the 60 generated walks start
    /// at such a first match).
    pub suspect_confirm_span_m: f64,
    /// With [`IntegrationConfig::suspect_confirm_span_m`] > 0: a held or gated first
    /// match is also confirmed by a run of consecutive match attempts, none refused by the
    /// matcher, whose corrections all lie within
    /// [`IntegrationConfig::gate_recovery_agree_m`] of their mean and whose first lies at
    /// least `suspect_confirm_span_m` walked back (the two ends of the run share no data,
    /// as with the far match alone, while the run follows a correction that drifts with
    /// the INS's heading error: two right matches 7 m apart on a real walk differ by more
    /// than the agreement radius when the heading is 9° off). Default false.
    pub suspect_confirm_run: bool,
    /// With [`IntegrationConfig::suspect_confirm_span_m`] > 0: the span applies only
    /// before the walk's first accepted match (the given start), not after a bridged IMU
    /// gap or a clipped gyro, where the previous match confirms as without the span
    /// (measured: every `wrong-map` false accept of the 60 generated walks starts at the
    /// walk's first match, while the span delays the recovery after a clock jump).
    /// Default false.
    pub suspect_confirm_start_only: bool,
    /// Metres walked: the span of [`IntegrationConfig::suspect_confirm_span_m`] for a
    /// large first match after a bridged IMU gap or a clipped gyro (once the walk has
    /// had a fix), in place of `suspect_confirm_span_m` and
    /// [`IntegrationConfig::suspect_confirm_start_only`]; 0 = none there. `None`
    /// (default) = as those say. Measured in `docs/results.md`, `### The ILC false
    /// accepts after an IMU gap (session 17, branch gap17)`.
    pub suspect_confirm_span_gap_m: Option<f64>,
    /// Metres walked: > 0, a re-acquisition while the heading is suspect (after a
    /// bridged IMU gap or a clipped gyro) is used only when, besides the
    /// [`IntegrationConfig::reacquire_confirmations`] consecutive agreeing searches, an
    /// earlier search at least this far back along the walk found the same hypothesis:
    /// a turn within one [`IntegrationConfig::reacquire_step_deg`] and a map pose that
    /// puts the current INS position within
    /// [`IntegrationConfig::reacquire_confirm_agree_m`] of the new one's (consecutive
    /// windows share most of their 7 m of data, so two false hypotheses of the same
    /// wrong place agree as readily as two right ones).
    /// Found hypotheses are kept across failed searches, for at most three times this
    /// span. With [`IntegrationConfig::reacquire_gap_sigmas`] on, only while that
    /// widens the search (after a gap long enough to hide a turn beyond
    /// [`IntegrationConfig::reacquire_span_deg`]: the heading is unknown, the position
    /// sigma about 7 m after 5 s, so the search tries many places and turns). 0 = off.
    /// Default 3.5 m (session 14; half the window: with `reacquire_gap_sigmas` 3 it
    /// takes the `imu-gap-5s` and `clock-jump+10s` false accepts of the 60 generated
    /// walks to 0 and changes nothing on the real logs, which have no IMU gap; 7 m does
    /// the same with a slower recovery). Measured in `docs/results.md`, `### IMU-gap
    /// false accepts on 60 walks (session 14, branch gap14)`.
    pub reacquire_confirm_span_m: f64,
    /// See [`IntegrationConfig::reacquire_confirm_span_m`], metres (the INS drifts
    /// between the two searches); 0 = [`IntegrationConfig::gate_recovery_agree_m`].
    /// Default 0.
    pub reacquire_confirm_agree_m: f64,
    /// Positive: after a bridged IMU gap, re-acquisition searches turns out to this many
    /// standard deviations of the turn the gap may hide
    /// ([`PdrConfig::gap_turn_rate_sigma_rad_s`] times the gap, in quadrature over the
    /// gaps since the heading became suspect), at least
    /// [`IntegrationConfig::reacquire_span_deg`] and at most 180°: a 5 s gap may hide a
    /// U-turn (σ 86°), which a ±90° search cannot find. 0 = off (`reacquire_span_deg`
    /// after any gap). Default 3 (session 14: a 1 s gap keeps the ±90° search, a 5 s
    /// gap searches the full circle). Measured with
    /// [`IntegrationConfig::reacquire_confirm_span_m`] (`docs/results.md`, same section).
    pub reacquire_gap_sigmas: f64,
    /// Positive: while the heading is suspect only through bridged IMU gaps whose turns
    /// the magnetometer read ([`PdrConfig::gap_mag_turn`]; no gap without that estimate
    /// and no clipped gyro since the heading became suspect), re-acquisition searches
    /// turns out to this many standard deviations of those estimates (in quadrature over
    /// the gaps, at least one [`IntegrationConfig::reacquire_step_deg`], at most
    /// [`IntegrationConfig::reacquire_span_deg`]) instead of the ±`reacquire_span_deg`
    /// (or wider, [`IntegrationConfig::reacquire_gap_sigmas`]) of a gap whose turn is
    /// unknown: the search then tries the turns the estimate leaves open, as for a sound
    /// heading (3 of the filter's own sigmas), not a ±90° it has reason to exclude (each
    /// extra hypothesis is a chance of a false re-acquisition; a standing walker's gap
    /// has a sigma of about 6°). 0 = off. Default 3 (session 24, branch gap24: the real
    /// IPIN logs with a 2 s IMU gap 2.52 → 2.38 m, no false accept; every run without a
    /// gap is unchanged; `docs/results.md`, `### The 2 s IMU gap on IPIN`).
    pub reacquire_mag_gap_sigmas: f64,
    /// Metres walked: with [`IntegrationConfig::reacquire_gap_sigmas`] on, a
    /// re-acquisition while the heading is suspect after a bridged IMU gap (not a clipped
    /// gyro) whose search the gap did not widen (a short gap:
    /// ±[`IntegrationConfig::reacquire_span_deg`]) also needs an earlier
    /// search at least this far back along the walk that found the same hypothesis, as
    /// [`IntegrationConfig::reacquire_confirm_span_m`] asks of a widened one (without it
    /// two consecutive searches, whose windows share most of their data, confirm).
    /// `None` (default) = the consecutive searches confirm. Measured in
    /// `docs/results.md`, `### The ILC false accepts after an IMU gap (session 17, branch
    /// gap17)`.
    pub reacquire_confirm_span_narrow_m: Option<f64>,
    /// With [`IntegrationConfig::reacquire_confirm_span_narrow_m`]: only hypotheses that
    /// turn the track by more than this, degrees, need the far search. Default 0 (all).
    pub reacquire_confirm_span_narrow_turn_deg: f64,
    /// Metres: after a fault (a bridged IMU gap, a clipped gyro, a magnetometer gap longer
    /// than `PdrConfig::max_imu_gap_s`), a fix among the next five whose correction is at
    /// least [`IntegrationConfig::fault_check_min_m`] starts a post-fault hypothesis check
    /// (branch chain18): the closed loop before the fix (hypothesis A) and right after it
    /// (B) are both propagated by the PDR alone (no fix, field update or hold) for this
    /// many metres, and the field along each track is compared with the map (mean squared
    /// residual of `[m_h, m_v]` over the points covered for both, one every 0.1 m). When
    /// A's mean square is below [`IntegrationConfig::fault_check_ratio`] times B's, the
    /// fix is undone: the closed loop becomes A (as propagated), its suspect state as it
    /// was before the fix. The tracks are the PDR's own, so the matches that followed the
    /// fix (which fit B by construction) do not vote. 0 = off. Default 7 (with
    /// `fault_check_ratio` 0.7, `fault_check_hold` and `fault_check_hold_reacquired_only`;
    /// session 18): on the real test logs with a 2 s IMU gap ILC F1 / F2's false accepts 12
    /// / 39 → 11 / 14 with IPIN and every unperturbed judge identical. Measured in
    /// `docs/results.md`, `### A post-fault hypothesis check (session 18, branch chain18)`
    /// and `## Session 18 (lead)`.
    pub fault_check_m: f64,
    /// See [`IntegrationConfig::fault_check_m`]: smallest correction of the fix that
    /// starts a check, metres. Default 2.
    pub fault_check_min_m: f64,
    /// See [`IntegrationConfig::fault_check_m`]: A's mean squared residual must be below
    /// this times B's for the fix to be undone. Default 0.7 (both false fixes of the 60
    /// faulted walks fit A better by 0.61).
    pub fault_check_ratio: f64,
    /// See [`IntegrationConfig::fault_check_m`]: while a check runs, the closed loop's
    /// matches are held (attempted and recorded, not applied), so a wrong fix's
    /// follow-ups cannot chain before it is judged. Default true (with
    /// `fault_check_hold_reacquired_only`).
    pub fault_check_hold: bool,
    /// See [`IntegrationConfig::fault_check_hold`]: hold only in checks a re-acquisition
    /// or a reach-back started (the chains' first fixes on ILC; most of IPIN's right first
    /// fixes after a gap are plain matches, and IPIN's walks stay identical with it).
    /// Default true.
    pub fault_check_hold_reacquired_only: bool,
    /// See [`IntegrationConfig::fault_check_m`]: after an undone fix, B goes on being
    /// propagated for another check span and a fix that puts the walker within this many
    /// metres of it is refused (the same wrong placement found again). 0 (default) = no
    /// such refusal.
    pub fault_check_ban_m: f64,
    /// See [`IntegrationConfig::fault_check_m`]: the fix is also undone when B's own mean
    /// squared residual over the span (its covered points, at least half the span's) is
    /// above this, µT², whatever A's (after a long stretch without a fix A is usually off
    /// the covered map). `None` (default) = only the comparison with A.
    pub fault_check_max_mse_ut2: Option<f64>,
    /// See [`IntegrationConfig::fault_check_m`]: when the heading was suspect before the
    /// fix (a bridged IMU gap or a clipped gyro), the check also keeps the fault's pivot
    /// hypotheses (session 19, branch pivot19): the state before the fix (A) turned about
    /// the point where the heading became suspect by each multiple of
    /// [`IntegrationConfig::reacquire_step_deg`] the re-acquisition searches there
    /// (±[`IntegrationConfig::reacquire_span_deg`], widened by
    /// [`IntegrationConfig::reacquire_gap_sigmas`]), each propagated by the PDR alone as
    /// A is. At the span's end the fix is undone to the best of A and these (lowest mean
    /// square against B's over their common covered points) when it is below
    /// `fault_check_ratio` times B's. false (default) = A alone.
    pub fault_check_pivot: bool,
    /// After a bridged IMU gap or a clipped gyro, re-acquisition starts after this many
    /// failed attempts since the fault instead of
    /// [`IntegrationConfig::reacquire_after_rejections`] (the INS drifts fastest then,
    /// so waiting lets the error outgrow the search). 0 = the same as without a fault.
    /// Default 2.
    pub reacquire_after_fault: usize,
    /// Standard deviation of the initial position given from elsewhere (the first
    /// landmark), metres; replaces the PDR's own initial position sigma. Default 1.0.
    pub init_position_sigma_m: f64,
    /// Standard deviation of the initial heading given from elsewhere, degrees. Default
    /// 10 (evaluation.md's robustness run perturbs it by 15°).
    pub init_heading_sigma_deg: f64,
    /// Gate the open loop (`mm`) like the closed loop (no EKF: the placement's
    /// covariance stands in for the filter's). A match the matcher accepted moves the
    /// placement only if the move of the newest point passes
    /// [`IntegrationConfig::gate_mahalanobis2`] against the placement's covariance (the
    /// previous match's plus the INS's growth since) plus the new match's; a refused
    /// match, or one the matcher refused only for its own jump gate, counts towards a
    /// gate recovery ([`IntegrationConfig::open_gate_recovery_matches`]).
    /// Without it the matcher's own jump gate, behind the 1 m floor of
    /// [`IntegrationConfig::prior_sigma_floor_m`], let one false match move the placement
    /// 4 m onto a wrong place where the next matches agreed with it, and the placement
    /// never came back (synthetic building B, test-02). Default on; off is the open loop
    /// of the paper.
    pub open_loop_gate: bool,
    /// Growth of the open loop's prior position sigma with the distance walked since
    /// its placement last moved, metres per metre (in quadrature, per axis), as
    /// [`IntegrationConfig::prior_growth_per_m`] for the closed loop: it widens the
    /// matcher's search after a run of refused matches, not the gate (measured in
    /// `docs/results.md`, `## magloc demo`: in the gate too it let a false match through
    /// on building A with the robustness start). With `open_loop_gate` only. Default
    /// 0.1.
    pub open_prior_growth_per_m: f64,
    /// Open-loop gate recovery: when this many matches in a row (rejections between
    /// them allowed, no moved placement) were refused by the open loop's gate and the
    /// placements they propose put the newest INS point within
    /// [`IntegrationConfig::gate_recovery_agree_m`] of their mean, the newest is taken.
    /// Placements are compared rather than moves: the INS drifts on between the gated
    /// matches, and with it the move each proposes. 0 = never. Default 2 (3 was a little
    /// worse on the synthetic buildings, and the false match of building B had no
    /// agreeing successor).
    pub open_gate_recovery_matches: usize,
    /// Walk offset: prior standard deviation, µT, of an additive offset of
    /// the walk's magnetic features against the map (a real phone's magnetometer and
    /// Android's running calibration differ from the survey phones' by a few µT).
    /// Tracked per channel (`m_h`, `m_v`) by a scalar Kalman filter from the mean
    /// residual (feature − map) of every accepted closed-loop match, and subtracted from
    /// the features the closed loop matches. Unlike the matcher's own per-window offset
    /// (`MatcherConfig::estimate_offset`, two free parameters per 7 m window) it is
    /// one slowly varying offset of the whole walk. Per channel `[m_h, m_v]`; 0 = that
    /// channel not tracked. Default `[0, 0]` (off: measured in `docs/results.md`, "Walk
    /// offset", it did not improve IPIN 2023 or ILC and cost synthetic building B a
    /// little).
    pub walk_offset_sigma_ut: [f64; 2],
    /// Random walk of the walk offset, µT/√m walked (the offset's variance grows by its
    /// square per metre). Default 0.2.
    pub walk_offset_rw_ut_sqrt_m: f64,
    /// Standard deviation of one match's mean residual about the walk offset, µT.
    /// Default 1.0.
    pub walk_offset_obs_sigma_ut: f64,
    /// Dead zone of the walk offset, in standard deviations of its estimate: the
    /// features are corrected by the estimate shrunk towards zero by this many sigmas
    /// (none while it is within them), so that an offset the matches do not show
    /// clearly changes nothing. Default 0 (measured: 2 left every real and synthetic
    /// figure as without the tracker, since the accepted matches see a damped offset).
    pub walk_offset_dead_zone_sigmas: f64,
    /// Walk hard-iron calibration (beyond the paper; `crate::walk_calib`): prior
    /// standard deviation, µT, of each body-frame component of a residual hard-iron bias
    /// of the walk's magnetometer (what the phone's own calibration left, which turns
    /// with the phone and so makes `m_h`'s error heading-dependent). Estimated by a
    /// 3-state Kalman filter from the residuals (feature − map, through the Jacobian of
    /// eq. 10 at each sample's attitude and field) of the accepted closed-loop matches
    /// and removed from the closed loop's magnetometer (`Pdr::set_mag_bias`, on top of
    /// the PDR's configured bias). 0 = off (default).
    pub walk_calib_sigma_ut: f64,
    /// Random walk of that bias, µT/√m walked, per component. Default 0.05.
    pub walk_calib_rw_ut_sqrt_m: f64,
    /// Standard deviation of the residual of one correlation length of a matched
    /// sequence ([`IntegrationConfig::walk_calib_corr_m`]) about the bias model, µT.
    /// Default 1.0.
    pub walk_calib_obs_sigma_ut: f64,
    /// The sequence points within this length, metres, count as one observation (the
    /// map-vs-walk residual is correlated along the walk). Default 1.0.
    pub walk_calib_corr_m: f64,
    /// Largest bias applied per component, µT (the estimate is clamped). Default 5.
    pub walk_calib_max_ut: f64,
    /// Dead zone of the applied bias, in standard deviations of its estimate per
    /// component (as [`IntegrationConfig::walk_offset_dead_zone_sigmas`]). Default 0.
    pub walk_calib_dead_zone_sigmas: f64,
    /// Gate on an accepted match's observation of the bias: the χ² (3 dof) of its score
    /// against the estimate; larger is left out. 0 = no gate. Default 11.34 (99 %).
    pub walk_calib_gate_chi2: f64,
    /// A stand (no step for longer than this, s) restarts the closed loop's match
    /// sequence, and the sequence takes no sample until the next step. The INS heading jumps across a stand (a hand-held phone fidgets and
    /// turns while the walker waits; measured on IPIN 2023: median −9.5°, up to −38°),
    /// so a window spanning it is bent where no rigid transform can follow, and its
    /// matches fail the fit checks for the 7 m after it. 0 = off. Default 10 s
    /// (`magloc eval` on IPIN 2023 reps 1-3 → 4: MM/INS p75 3.76 → 3.10 m; no change on
    /// the synthetic buildings, whose stands are shorter, nor on ILC). The open loop keeps
    /// its sequence: restarting it too made `mm` worse there (mean 4.23 → 4.57 m).
    pub restart_after_stand_s: f64,
    /// Run the `ins` / `mm` solutions (a second INS/PDR and the open-loop matcher) beside
    /// `mm_ins`. Off, only the closed loop runs and the outputs' `ins_m` and `mm_m` are
    /// NaN: for timing MM/INS alone against the baselines (each of which runs one
    /// INS/PDR). Default on.
    pub open_loop: bool,
    /// Tracking with the paper's matcher: after this many closed-loop matches accepted
    /// in a row, the next attempts run Gauss-Newton from the INS placement alone, on the
    /// full-resolution map only (no search, no coarse levels: [`MatcherConfig`]
    /// `search_starts` 1, `levels_used` 1, every fit check unchanged), as the filter then
    /// knows where the walker is; the first rejection (or a suspect heading) brings the
    /// search and the pyramid back. 0 = off (default). Measured with 3
    /// (`docs/results.md`, "Tracking with the paper's matcher"): on the synthetic
    /// buildings the same accuracy at about a third of the matching cost; on IPIN
    /// rep 1-3 → 4 MM/INS mean 2.68 → 2.87 m at 88b27fb (the search finds what the single start
    /// misses), so it stays off.
    pub tracking_after_accepted: usize,
    /// Step tolerance of the tracking matcher ([`IntegrationConfig::tracking_after_accepted`]),
    /// metres, in place of [`MatcherConfig::step_tolerance_m`]; 0 (default) = the same.
    pub tracking_step_tolerance_m: f64,
    /// The same for the turn, radians ([`MatcherConfig::step_tolerance_rad`]); 0
    /// (default) = the same.
    pub tracking_step_tolerance_rad: f64,
    /// Survey coverage as a walkable-area constraint (beyond the paper): at each
    /// closed-loop match trigger, a position on an uncovered map cell more than
    /// [`IntegrationConfig::coverage_min_m`] from the nearest covered node (searched within
    /// [`IntegrationConfig::coverage_radius_m`]) gets a position update towards that node,
    /// across the walking direction only, with standard deviation
    /// `coverage_sigma · max(1 m, distance)`; not while the heading is suspect (after an
    /// IMU gap or clipping, where it would fight the re-acquisition). It takes the survey's
    /// coverage for the walkable area: a walker in a map hole or an unsurveyed room is
    /// pulled towards the nearest covered cells, weakly the farther they are. Default 1,
    /// measured in `docs/results.md` ("Survey coverage as a walkable-area constraint":
    /// IPIN rep 1-3 → 4 MM/INS mean 2.68 → 2.28 m, ILC 1.03 / 0.98 → 0.85 / 0.93 × INS,
    /// the synthetic buildings unchanged, the `map-hole` fault slower to recover but
    /// without false accepts). 0 = off.
    pub coverage_sigma: f64,
    /// See [`IntegrationConfig::coverage_sigma`], metres. Default 0.5.
    pub coverage_min_m: f64,
    /// See [`IntegrationConfig::coverage_sigma`], metres. Default 5.
    pub coverage_radius_m: f64,
    /// See [`IntegrationConfig::coverage_sigma`]: > 0, after this many updates in a row
    /// (the closed loop off the covered area at that many consecutive sequence triggers,
    /// about one per metre walked, although pulled back at each) the constraint pauses
    /// until the closed loop is back on the covered area: a walker who stays off it is in
    /// a room or corridor the survey missed, where pulling the track back onto the
    /// covered area holds it at the door (session 10, branch ilcaid: `docs/results.md`,
    /// "ILC walks the aids make worse"). 0 (default) = never.
    pub coverage_release_after: usize,
    /// See [`IntegrationConfig::coverage_sigma`], metres: > 0, the walkable-area
    /// constraint keeps pulling towards the part of the covered area the track left:
    /// while the track stays off the covered area (farther than
    /// [`IntegrationConfig::coverage_min_m`] at consecutive triggers), an update whose
    /// nearest covered node is more than this from the previous update's is skipped (the
    /// nearest node jumped across an uncovered gap to another part of the map: a track
    /// drifting across the gap would be captured by the far side), until the track is back
    /// on the covered area. 0 = the nearest node, always. Default 8 (session 13, branch
    /// ilc13: `docs/results.md`, "ILC F1's loss, session 13": every value from 2 to 12 m
    /// lowers the 14 cv folds' sum, by 0.04-0.16 m, with the same false accepts; the
    /// synthetic buildings and the faults are unchanged).
    pub coverage_max_jump_m: f64,
    /// See [`IntegrationConfig::coverage_max_jump_m`]: true, such an update is not
    /// skipped but pulls towards the covered node nearest to the previous update's node
    /// moved by the track's displacement since (the side of the gap the track left).
    /// Default false.
    pub coverage_jump_follow: bool,
    /// Heading hold on the building's axes (beyond the paper; heuristic drift
    /// elimination, Borenstein et al. 2009): at a closed-loop step, when the last
    /// [`IntegrationConfig::axis_hold_steps`] steps were straight (within
    /// [`IntegrationConfig::axis_hold_straight_deg`] of their mean) and that mean lies
    /// within [`IntegrationConfig::axis_hold_capture_deg`] of `axis + k·90°` for the
    /// nearest axis, a heading update (eq. 6 form) with this standard deviation, degrees,
    /// pulls the heading onto that direction, once the closed loop has walked
    /// [`IntegrationConfig::axis_hold_after_m`] since its last accepted match. The axes
    /// are [`IntegrationConfig::axis_deg`], or the map's
    /// [`mag_map::MagMap::coverage_axes`] (one per wing of the building) of at least
    /// [`IntegrationConfig::axis_hold_min_strength`]; the hold acts only in a corridor of the
    /// covered area ([`IntegrationConfig::axis_hold_max_width_m`]) and not while the
    /// heading is suspect (after an IMU gap or clipping, where re-acquisition turns it).
    /// Default 5; 0 = off. Measured in `docs/results.md` ("Heading hold on the
    /// building's axis"): over every fold of `cargo xtask cv` MM/INS mean ILC F1 6.60 →
    /// 6.07, F2 6.52 → 5.20, IPIN 2.53 → 2.07 m; the synthetic buildings unchanged,
    /// `xtask faults` still without false accepts (`map-hole` recovers sooner). It
    /// assumes corridors along the building's walls.
    pub axis_hold_sigma_deg: f64,
    /// See [`IntegrationConfig::axis_hold_sigma_deg`], degrees. Default 25 (35 was worse
    /// on the real sets; it must stay below 45).
    pub axis_hold_capture_deg: f64,
    /// See [`IntegrationConfig::axis_hold_sigma_deg`]. Default 5.
    pub axis_hold_steps: usize,
    /// See [`IntegrationConfig::axis_hold_sigma_deg`], degrees. Default 5.
    pub axis_hold_straight_deg: f64,
    /// How the axis hold's updates within one straight run (the consecutive steps that
    /// are held) count ([`AxisHoldCount`]). The hold's error (the walker's offset from
    /// the corridor's direction, the phone's pointing offset) is the same at every step
    /// of a run; [`AxisHoldCount::Step`] (default) counts each update as independent.
    pub axis_hold_count: AxisHoldCount,
    /// The matcher's prior (its search window and jump gate, and with it the
    /// re-acquisition's, the reach-back's and the refused vote's candidates) and the
    /// re-acquisition's turn span from the PDR's shadow covariance
    /// ([`ins_pdr::PdrConfig::heading_noise_shadow`], turned on by any `shadow_*` key):
    /// the covariance without the heading noise of `heading_noise_rad_per_sqrt_m` /
    /// `heading_noise_rad_per_sqrt_rad` (or with it capped at
    /// `heading_noise_shadow_max_sigma_rad`), so that the noise makes the filter's heading
    /// honest without widening what the matcher looks at. Off (default).
    pub shadow_prior: bool,
    /// The closed loop's match gate (its Mahalanobis distance, and so what the gate
    /// recovery, the vote's and the suspect confirmation see as refused) from the shadow
    /// covariance ([`IntegrationConfig::shadow_prior`]). Off (default).
    pub shadow_gate: bool,
    /// The field updates' position-sigma limit, linearisation and gate
    /// ([`IntegrationConfig::field_sigma_ut`]) from the shadow covariance
    /// ([`IntegrationConfig::shadow_prior`]). Off (default).
    pub shadow_field: bool,
    /// The walkable-area constraint's updates ([`IntegrationConfig::coverage_sigma`])
    /// with the gain of the shadow covariance ([`ins_pdr::ErrorEkf::set_shadow_gain`];
    /// [`IntegrationConfig::shadow_prior`]): the constraint pulls the heading as much as
    /// without the heading noise. Off (default).
    pub shadow_gain_coverage: bool,
    /// The axis hold's updates with the shadow's gain (as
    /// [`IntegrationConfig::shadow_gain_coverage`]). Off (default).
    pub shadow_gain_axis_hold: bool,
    /// The field updates with the shadow's gain (as
    /// [`IntegrationConfig::shadow_gain_coverage`]). Off (default).
    pub shadow_gain_field: bool,
    /// The match fixes (position and heading) with the shadow's gain (as
    /// [`IntegrationConfig::shadow_gain_coverage`]). Off (default).
    pub shadow_gain_fix: bool,
    /// See [`IntegrationConfig::axis_hold_sigma_deg`], metres. Default 0 (before the
    /// corridor test, 7 m, one sequence, kept the synthetic lobby B, whose test walkers
    /// cross open areas, from losing 0.1 m RMS; with it, 0 is as good there and better
    /// on the real sets).
    pub axis_hold_after_m: f64,
    /// Only in a corridor of the covered area: the covered band across the held
    /// direction, at the position or at the covered node nearest to it, is at most this
    /// wide, metres; 0 = anywhere. Default 6 (a corridor of 3 m plus the map's 1.5 m
    /// extrapolation on each side). Without it (0) the synthetic test walks, which
    /// cross open covered areas, got false accepts in `xtask faults`; 4-7 m all keep
    /// them out, and 5-7 m keep the real sets' gain (`docs/results.md`).
    pub axis_hold_max_width_m: f64,
    /// See [`IntegrationConfig::axis_hold_max_width_m`], metres: uncovered runs of at most
    /// this length inside the covered band (unsurveyed spots of a survey map) do not end
    /// it. 0 (default): the band ends at its first uncovered sample, so a single
    /// unsurveyed node in a wide hall makes it look like a corridor (session 10, branch
    /// ilcaid: `docs/results.md`, "ILC walks the aids make worse").
    pub axis_hold_gap_m: f64,
    /// See [`IntegrationConfig::axis_hold_max_width_m`], metres: > 0, a corridor must also
    /// run along the held direction: the covered line along it through the position (or
    /// the covered node nearest to it), with the gaps of
    /// [`IntegrationConfig::axis_hold_gap_m`], is at least this long. Off the covered
    /// area the band is measured at its edge, where a walker heading across the edge
    /// sees a band of one sample. 0 (default) = no such test.
    pub axis_hold_min_along_m: f64,
    /// See [`IntegrationConfig::axis_hold_sigma_deg`]: true, no hold while the closed
    /// loop's position is off the covered area. Default false.
    pub axis_hold_on_cover: bool,
    /// See [`IntegrationConfig::axis_hold_sigma_deg`]: the smallest share of the covered
    /// area's edges within ±10° of an axis ([`mag_map::CoverageAxis::strength`] of
    /// [`mag_map::MagMap::coverage_axes`]). Default 0.3 (edges in every direction give
    /// about 0.22; the eval-shared maps 0.51-0.62, the synthetic ones 0.7).
    pub axis_hold_min_strength: f64,
    /// The building's axis, degrees CCW from map +x (any of its four directions); `None`
    /// (default): the map's coverage axes.
    pub axis_deg: Option<f64>,
    /// Local axes for the hold of [`IntegrationConfig::axis_hold_sigma_deg`]: > 0, the
    /// covered area's own axis near the walker decides which axis is held (the edges
    /// within this many metres of the covered node nearest to the position,
    /// [`mag_map::MagMap::local_axes`], when their strength reaches
    /// [`IntegrationConfig::axis_hold_min_strength`]; else nothing is held): a building
    /// axis ([`IntegrationConfig::held_axes_rad`]) only where the local one agrees with it
    /// within [`IntegrationConfig::axis_local_agree_deg`], and where none does, the local
    /// axis itself if its strength reaches [`IntegrationConfig::axis_local_own_strength`]
    /// (a corridor that does not follow the building's axes). 0 = the building's axes
    /// everywhere (as with an explicit [`IntegrationConfig::axis_deg`]). Default 5
    /// (`docs/results.md`, "Local axes" and the cv section's "Session 6": switched off,
    /// with `gate_recovery_matches` 3, the 14 cv folds' MM/INS mean Σ 11.92 → 12.89 m).
    pub axis_local_radius_m: f64,
    /// See [`IntegrationConfig::axis_local_radius_m`], degrees. Default 10.
    pub axis_local_agree_deg: f64,
    /// See [`IntegrationConfig::axis_local_radius_m`]. Default 0.6 (the mean resultant
    /// length of the edge orientations modulo 90°: about 1 in a corridor or at a
    /// right-angled junction).
    pub axis_local_own_strength: f64,
    /// Field updates while tracking (beyond the paper; `fusion::field_update`): once the
    /// closed loop is locked (its last [`IntegrationConfig::field_after_accepted`]
    /// matches accepted, the heading not suspect, the position sigma at most
    /// [`IntegrationConfig::field_max_sigma_m`]), new points of its sequence are also
    /// EKF measurements: the map's `[m_h, m_v]` at the filter's position against the
    /// point's feature (less the walk offset), linearised over the position covariance
    /// by sigma points. This is the standard deviation of one point's feature about the
    /// map, µT (the nonlinearity's share is added to it); 0 = off. Default 2 (measured in
    /// `docs/results.md`, "Field updates while tracking": synthetic MM/INS RMS A / B / C
    /// 0.39 / 0.27 / 0.23 m off → 0.27 / 0.27 / 0.20 m, the real sets unchanged within their
    /// noise, no false accept in the faults; 1-1.5 µT or every point make the filter
    /// over-confident, and building B worse).
    pub field_sigma_ut: f64,
    /// See [`IntegrationConfig::field_sigma_ut`]: accepted closed-loop matches in a row
    /// that lock the closed loop. Default 3 (2 gave one false accept in the `map-hole`
    /// fault, through a gate recovery).
    pub field_after_accepted: usize,
    /// See [`IntegrationConfig::field_sigma_ut`]: at the walk's start, until the closed
    /// loop has been field-locked once, this many accepted closed-loop matches in a row
    /// lock it instead of [`IntegrationConfig::field_after_accepted`] (the start's
    /// position error then shrinks by the field from the first fix on, as the particle
    /// filter's does from the first metre); once that first lock is lost, every later
    /// lock needs [`IntegrationConfig::field_after_accepted`]. 0 = the same count
    /// (default). Measured in `docs/results.md`, "The start's gap to the PF on building
    /// A": 1 changes nothing beyond noise on the generated walks, adds false accepts on
    /// the real folds.
    pub field_first_after_accepted: usize,
    /// See [`IntegrationConfig::field_sigma_ut`]: largest horizontal position sigma
    /// (root of the trace of its covariance) for an update, metres. Default 0.5.
    pub field_max_sigma_m: f64,
    /// See [`IntegrationConfig::field_sigma_ut`]: one update every this many new
    /// sequence points (0.1 m apart). Default 2.
    pub field_every_points: usize,
    /// See [`IntegrationConfig::field_sigma_ut`]: gate of one update's innovation
    /// (Mahalanobis², 2 dof). Default χ²₂ 99 %.
    pub field_gate_mahalanobis2: f64,
    /// While the closed loop is field-locked (the condition of the field updates of
    /// [`IntegrationConfig::field_sigma_ut`]: the heading not suspect, the last
    /// [`IntegrationConfig::field_after_accepted`] closed-loop matches accepted), only
    /// every this many-th trigger runs a match attempt; the others only apply the
    /// walkable-area constraint ([`IntegrationConfig::coverage_sigma`]). The count
    /// starts afresh whenever the lock is lost. Saves matching work while the field
    /// updates keep the track; with them off the closed loop simply gets fewer fixes.
    /// 1 = every trigger (default). 3 with
    /// [`IntegrationConfig::field_match_max_correction_m`] 0.05 m (measured in
    /// `docs/results.md`, "Fewer matches while field-locked": synthetic closed-loop
    /// matching work 13-19 % less (instructions), MM/INS RMS A / B / C 0.272 / 0.271 /
    /// 0.204 → 0.269 / 0.269 / 0.206 m, `xtask faults` unchanged, the 14 cv folds within
    /// noise (IPIN +0.02 ± 0.02 m) but the IPIN rep 4 split's p75 2.84 → 3.07 m, hence
    /// not the default; 0.1 m saves 28-35 % but costs B 0.01 m and one fault's recovery;
    /// without the correction limit B loses 0.16 m at 3 and 0.02 m at 2).
    pub field_match_every: usize,
    /// See [`IntegrationConfig::field_match_every`]: attempts are skipped only while the
    /// last accepted closed-loop match corrected the filter's position by at most this
    /// much, metres (the field updates kept the track between the matches); 0 = no
    /// limit. Default 0.05.
    pub field_match_max_correction_m: f64,
    /// [`IntegrationConfig::field_sigma_ut`]: a due field update waits, when the PDR has
    /// covariance propagation pending, for the PDR's own next propagation
    /// ([`PdrConfig::cov_interval_s`], at most 0.05 s later) and is applied right after
    /// it, so that it forces no propagation of its own (≈ 45 % of an update's cost). The
    /// point's feature and sequence position are those it was recorded with (the
    /// position as the sequence carries it by then); the error state it corrects is that
    /// of the later instant. Off (default) = applied at once. Measured (`docs/results.md`,
    /// "Field-update and search cost options", instruction counts with the `t1p2`
    /// tracking options): a field update 15.2 k → 10.2 k instructions, but the PDR's
    /// periodic propagations then run where the forced ones had reset their clock, so
    /// the cost ratio to the PF above the INS only gains 2-4 % (A / B / C 27.3 / 28.7 /
    /// 26.8 → 27.8 / 29.9 / 28.0 ×), MM/INS RMS 0.278 / 0.277 / 0.208 → 0.279 / 0.274 /
    /// 0.206 m.
    pub field_update_at_flush: bool,
    /// The closed loop's own EKF updates (the field updates of
    /// [`IntegrationConfig::field_sigma_ut`] and an accepted match's position and heading
    /// fixes) with the covariance in the short form `P − K S Kᵀ`
    /// ([`ins_pdr::ErrorEkf::update_gated_short`], [`IntegrationConfig::covariance_form`]) instead of the Joseph form: equal up
    /// to rounding (so not bit-identical), about a third of an update's cost. The PDR's
    /// own updates (ZUPT, ...) keep the Joseph form. Off (default) = the Joseph form.
    pub short_form_updates: bool,
    /// With [`IntegrationConfig::tracking_after_accepted`]: after a tracking attempt is
    /// rejected, this many further attempts in a row still track (one descent from the
    /// INS placement) before the search and the pyramid come back, provided the
    /// rejections follow `tracking_after_accepted` accepted matches and the heading is
    /// not suspect. 0 (default) = the first rejection brings the search back. Measured
    /// (`docs/results.md`, "Field-update and search cost options", with the `t1p2`
    /// tracking options): 1 → cost ratio to the PF above the INS A / B / C 27.3 / 28.7 /
    /// 26.8 → 28.9 / 30.1 / 28.4 ×, MM/INS RMS 0.278 / 0.277 / 0.208 → 0.280 / 0.273 /
    /// 0.210 m; 2 → A 30.3 × at 0.288 m.
    pub tracking_retries_after_rejection: usize,
    /// With [`IntegrationConfig::tracking_after_accepted`]: tracking only while the newest
    /// accepted closed-loop fix moved the filter's position by at most this (metres); after
    /// a larger correction or a re-acquisition the next attempt searches as the defaults
    /// do, until a fix within it. A large correction is a fix not yet confirmed by the
    /// filter, and tracking (one descent from the INS placement, no runner-up check)
    /// would accept the consecutive matches of a wrong lock. 0 (default) = off.
    /// Measured in `docs/results.md`, "A cheap default? (session 13)".
    pub tracking_max_correction_m: f64,
    /// Reaching back into the covered area (beyond the paper): after this many
    /// closed-loop attempts in a row whose plain match was refused for
    /// `TooFewCoveredPoints` (the sequence the filter placed lies mostly off the survey's
    /// coverage, where the matcher's coarse search around it finds no covered placement),
    /// each such attempt also matches the sequence shifted onto the covered area: by the
    /// mean offset of its uncovered points to their nearest covered map node (searched
    /// within [`IntegrationConfig::reach_back_radius_m`]), lengthened by
    /// [`IntegrationConfig::reach_back_margin_m`], and turned about its newest point by
    /// multiples of [`IntegrationConfig::reacquire_step_deg`] out to
    /// [`IntegrationConfig::reach_back_span_deg`]. The prior (the filter's), every fit
    /// check, the runner-up test of re-acquisition and its confirmation
    /// ([`IntegrationConfig::reacquire_confirmations`] consecutive agreeing hypotheses)
    /// apply as for re-acquisition; a confirmed one resets the closed loop's pose as a
    /// re-acquisition does (the EKF gate is not asked: the filter that placed the walker
    /// off the covered area is the one that is wrong). A long run of such attempts is
    /// searched as a long re-acquisition is ([`IntegrationConfig::reacquire_every`]).
    /// 0 = off. Default 1, with
    /// [`IntegrationConfig::reach_back_span_deg`] 30 (measured in `docs/results.md`,
    /// "Reaching back into the covered area": over the 14 folds of `xtask cv` the one walk
    /// it changes, IPIN rep 4 Trial04, MM/INS mean 2.80 → 1.26 m, Σ 11.92 → 11.84 m with
    /// session 7's other defaults, 11.95 → 11.87 m with session 8's; no other walk and no
    /// false accept changed; the synthetic buildings unchanged; `xtask faults` without
    /// false accepts).
    pub reach_back_after: usize,
    /// See [`IntegrationConfig::reach_back_after`], metres: the half-width of the square
    /// searched for each point's nearest covered node ([`mag_map::MagMap::nearest_covered`]).
    /// Default 8 (the matcher's largest search half-width).
    pub reach_back_radius_m: f64,
    /// See [`IntegrationConfig::reach_back_after`], metres: how far past the nearest
    /// covered node the sequence is moved (the covered area's edge is the survey tracks'
    /// extrapolation; its middle lies further in). Default 1.
    pub reach_back_margin_m: f64,
    /// See [`IntegrationConfig::reach_back_after`], degrees; 0 = the shift alone.
    /// Default 30 (0: that walk 1.65 m, 15°: 1.55 m; with 45° no reach-back was
    /// confirmed there).
    pub reach_back_span_deg: f64,
    /// See [`IntegrationConfig::reach_back_after`], metres: > 0, a rejected plain match
    /// (for any reason) also counts towards the run when the mean of the offsets from the
    /// sequence's uncovered points to their nearest covered nodes is at least this long
    /// (offsets on opposite sides, a sequence across a narrow covered band, cancel). 0 = only
    /// `TooFewCoveredPoints` counts (default).
    pub reach_back_min_m: f64,
    /// See [`IntegrationConfig::reach_back_after`], metres walked: > 0, a confirmed
    /// reach-back whose correction the EKF gate refuses while the heading is not suspect
    /// (the filter's own covariance says the walker is not where the reach-back puts it,
    /// and no gap or clipping since its last fixes says the filter may be wrong; after
    /// one the reach-back is taken as by default) is used only when a
    /// reach-back search at least this far back along the walk found the same hypothesis
    /// (turn within one [`IntegrationConfig::reacquire_step_deg`], the current INS
    /// position mapped within [`IntegrationConfig::gate_recovery_agree_m`]), i.e. a
    /// window sharing no data with it when the span is the window's length: a walker in
    /// a hole of the map is off the covered area while the filter is right, and the
    /// consecutive windows of the few attempts it takes to cross it confirm a wrong
    /// shift onto the coverage as readily as a right one. Found hypotheses are kept for
    /// three times the span. Default 7 m (since session 17: the window's length); 0 = off
    /// (sessions 1-16). Measured in `docs/results.md`, `### Session 16's fault
    /// regressions (session 17, branch robust17)`.
    pub reach_back_confirm_span_m: f64,
    /// The closed loop's PDR takes this [`PdrConfig::stand_turn_sigma_rad`] (the heading
    /// variance at the first step after a turn-around stand) instead of the PDR
    /// config's; the open-loop `ins` solution, and the baselines that run on the PDR
    /// config, keep that one. The variance helps where fixes observe the heading (the
    /// IPIN walkers' heading error jumps by 10-14° RMS across their turn-around stands,
    /// while the filter's sigma stays 1°), but in the open loop it only lets the step
    /// updates turn a heading that nothing observes: on the synthetic buildings the
    /// open-loop INS and the particle filter on it lose (docs/results.md, `## Session 17
    /// (lead)`). Default 5° (since session 17, with the PDR's `stand_turn_delay_strides`
    /// 2: the IPIN folds 1.53 → 1.39 m, the particle filter and the INS unchanged);
    /// `None`: the PDR config's (sessions 1-16).
    pub closed_loop_stand_turn_sigma_rad: Option<f64>,
    /// The heading is marked suspect again when the PDR turns it by a clipped gyro's
    /// missed turn at the clipping's end ([`ins_pdr::GapMagTurnConfig::clipped_gyro`]):
    /// the matches accepted during the clipping were of the old heading, so the first one
    /// after the turn counts as the first after the fault (a large correction waits for
    /// an agreeing match, [`IntegrationConfig::suspect_confirm_m`]). Default false
    /// (measured in `docs/results.md`, `### Session 16's fault regressions (session 17,
    /// branch robust17)`: `saturated-imu` false accepts 4 → 2 on the 60 faulted walks but
    /// 4 → 5 on the hold-out walks; not recommended).
    pub suspect_after_clip_turn: bool,
    /// Poor-fit consensus (session 9, branch `acc`; off = 0): when the closed loop's
    /// matcher refuses an attempt only for its fit (`PoorFit`: the map explains under
    /// `min_explained_fraction` of the profile's variance), the sequence is matched again
    /// with that fraction lowered to `poor_fit_min_explained` (every later check of the
    /// matcher still applies); when this many attempts in a row pass that way and agree on
    /// the correction (`gate_recovery_agree_m`), the newest is used as an accepted match
    /// (through the EKF gate). On IPIN the matcher refuses long runs of candidates within
    /// 1 m of the truth while the filter is 2-5 m off (`docs/results.md`, "Why more
    /// correct matches don't help the closed loop"). 0 = off. Default 2 (session 24,
    /// with [`IntegrationConfig::poor_fit_offset`] and
    /// [`IntegrationConfig::poor_fit_min_covered`] 1: the real folds' IPIN MM/INS 1.36 →
    /// 0.97 m, p75 1.82 → 1.30 m, ILC within ±0.02 m; `docs/results.md`, `## Session 24
    /// (lead)`; alone, without the offset, it changes nothing there).
    pub poor_fit_consensus: usize,
    /// The matcher's trials-factor exponent
    /// ([`mm_gn::MatcherConfig::significance_prior_exponent`]) while the closed loop's
    /// heading is suspect (after an IMU gap, a clock jump or clipping, until a few
    /// matches are accepted): the closed-loop attempts and the re-acquisition's use a
    /// matcher with this exponent instead. Default `Some(1.0)` (session 16, with the
    /// matcher's exponent 2); `None`: the matcher's own exponent throughout. Measured in
    /// `docs/results.md` (`### A heading term in the significance test's trials
    /// factor`): with an exponent of 2, `Some(1.0)` keeps the recovery after the faults,
    /// whose priors are 5-10 m wide.
    pub suspect_significance_exponent: Option<f64>,
    /// With [`IntegrationConfig::suspect_significance_exponent`]: the closed loop also
    /// uses that exponent once it has walked this far since its last accepted match,
    /// metres (lost: its prior has grown, and the area factor would refuse every match
    /// of a sparse map). `None`: only while the heading is suspect.
    pub suspect_after_m: Option<f64>,
    /// The suspect matcher (while the heading is suspect, or lost by
    /// [`IntegrationConfig::suspect_after_m`]) counts its trials factor from the covered
    /// placements ([`mm_gn::MatcherConfig::significance_covered_trials`] set to this),
    /// with [`IntegrationConfig::suspect_significance_exponent`] (else the matcher's
    /// exponent) as its `a`; the other matchers keep the matcher's own factor. `None`
    /// (default): the matcher's own setting throughout. Measured in `docs/results.md`
    /// (`### A trials factor from the covered placements`): with `a` 2 clock-jump+10s
    /// never recovers on 27 of the 60 faulted walks, with 1 it recovers but takes 12
    /// false accepts; the real folds unchanged.
    pub suspect_covered_trials: Option<mm_gn::CoveredTrials>,
    /// See [`IntegrationConfig::poor_fit_consensus`]: the explained fraction of the
    /// re-match. Default 0.5.
    pub poor_fit_min_explained: f64,
    /// See [`IntegrationConfig::poor_fit_consensus`]: a consensus match the EKF gate
    /// refuses is taken as the gate recovery's is (the position sigma raised to the
    /// correction's size, then applied). Default false.
    pub poor_fit_consensus_recovers: bool,
    /// See [`IntegrationConfig::poor_fit_consensus`]: the re-match also estimates an
    /// additive offset per feature channel ([`mm_gn::MatcherConfig::estimate_offset`],
    /// bounded by its `max_offset_ut`), and it is tried for a `ResidualTooHigh` refusal
    /// as well as a `PoorFit` one: a walk whose field level differs from the map's by a
    /// few µT over the window (a phone's residual calibration, a changed floor) is
    /// refused by both tests; only a consensus of such re-matches is used, and only
    /// through the EKF gate (a gated one never counts towards the gate recovery, even
    /// with `poor_fit_consensus_recovers`). Default true (session 24).
    pub poor_fit_offset: bool,
    /// See [`IntegrationConfig::poor_fit_consensus`]: the re-match's smallest fraction
    /// of points on covered cells ([`mm_gn::MatcherConfig::min_covered_fraction`]);
    /// `None`: the matcher's (0.8). Default `Some(1.0)` (session 24: a window partly off
    /// the covered area, where the walker or the filter has left the surveyed routes,
    /// fits wrong places more readily with the offset free; at the matcher's 0.8 the
    /// IPIN folds gain half as much and the map-hole fault gets 5 false accepts on the 60
    /// generated walks instead of 2).
    pub poor_fit_min_covered: Option<f64>,
    /// See [`IntegrationConfig::poor_fit_consensus`]: the consensus runs only on a map
    /// whose survey walks repeat each other at least this well
    /// ([`crate::NavMap::survey_repeatability`], the pooled correlation of `|m|` between
    /// samples of different survey walks within 0.3 m, [`mag_map::survey_repeatability`]).
    /// The re-match frees the field's level and accepts half the explained variance, so
    /// it needs a map that a walk can be matched to at all: on a survey whose labelled
    /// positions carry little of the field (ILC site 1: 0.13-0.23, against IPIN's 0.92)
    /// its fixes are mostly wrong. A map with no such figure (walks that never meet, or a
    /// map not built from walks or read from a file older than format version 4) is not
    /// held back. `None`: no condition. Default `Some(0.5)` (session 25: on the real
    /// folds ILC's false accepts 2 / 2 → 1 / 0 and under the real-log perturbations
    /// 69 / 133 → 36 / 74, the session-23 level, at ±0.02 m; IPIN (0.92) and the synthetic
    /// buildings (C 0.82; A and B's survey lines never meet) are not touched;
    /// `docs/results.md`, `## Session 25 (lead)`).
    pub poor_fit_min_repeatability: Option<f64>,
    /// A longer window while locked (session 25; `None`: off): once the last
    /// [`IntegrationConfig::locked_window_after_accepted`] closed-loop attempts were all
    /// accepted (and the heading is not suspect), the closed loop matches the last this
    /// many metres of its track instead of `sequence.window_length_m`, metres (used when
    /// longer than that). Acquisition, re-acquisition and the poor-fit re-match keep the
    /// window; the closed loop's sequence keeps the longer track behind its window
    /// (`mm_gn::Sequence::with_history`). A longer window holds more of the field, and
    /// while locked its track has been corrected all along, so it bends little. Default
    /// `Some(10.5)` with
    /// `locked_window_after_accepted` 20 (session 25): on 20 generated walks a building
    /// MM/INS A −0.003 ± 0.005, B −0.024 ± 0.004, C −0.007 ± 0.003 m (the hold-out walks
    /// x21-x40 +0.006 ± 0.004 / −0.014 ± 0.003 / −0.005 ± 0.002, field seed 3 −0.004 /
    /// −0.026 / −0.007); the real folds identical (their walks seldom get twenty accepted
    /// matches in a row; after 3 or 6 IPIN loses 0.04 ± 0.02 m, after 10 a perturbed run
    /// holds a wrong lock longer). It costs: `cost50` keeps it off. `docs/results.md`,
    /// `## Session 25 (lead)`.
    pub locked_window_m: Option<f64>,
    /// See [`IntegrationConfig::locked_window_m`]: accepted attempts in a row before the
    /// longer window is used. Default 20.
    pub locked_window_after_accepted: usize,
    /// Vote over refused candidates (session 10, branch `disc`; 0 = off; default 4): the closed
    /// loop's own candidates that its matcher refused for their fit statistics
    /// (`PoorFit`, `NotConverged`; a `FlatProfile` refusal comes before the covariance, so
    /// it is never sharp) but that are sharp (position sigma at
    /// most `refused_vote_max_sigma_m`) and need little turn (`|dphi|` at most
    /// `refused_vote_max_turn_deg`), and, when `refused_vote_max_contrast` is set, whose
    /// cost contrast ([`mm_gn::Matcher::contrast_of`]) is at most that, are kept with the
    /// correction (candidate minus filter position) they imply over the last
    /// `refused_vote_attempts` attempts (failures of any kind in between). When this many
    /// of them, the newest included, lie within `refused_vote_agree_m` of the newest
    /// one's correction (and of their mean) and the oldest is at least
    /// `refused_vote_span` attempts back (windows that share little data), the newest is
    /// used as a match with an isotropic `refused_vote_sigma_m` (through the EKF gate; no
    /// heading fix). Not while the heading is suspect; any fix clears the votes. On IPIN
    /// the matcher refuses long runs of candidates within 1.5 m of the truth while the
    /// filter drifts 2-5 m off; their corrections stay put, and the wrong candidates
    /// that agree as well turn the track or fit loosely (`docs/results.md`, "A
    /// discriminator for refused matches": 4 gives IPIN −0.13 ± 0.04 m over the 14 cv
    /// folds, ILC and the synthetic buildings unchanged). The 2° and 0.1 m limits were
    /// chosen from the refused candidates of those same folds (all sets), before any
    /// closed-loop run with them.
    pub refused_vote_matches: usize,
    /// See [`IntegrationConfig::refused_vote_matches`]: how many attempts back a refused
    /// candidate may vote. Default 15.
    pub refused_vote_attempts: usize,
    /// See [`IntegrationConfig::refused_vote_matches`]: fewest attempts between the oldest
    /// and the newest agreeing candidate. Default 7 (about a window length: an attempt
    /// every metre, 7 m windows).
    pub refused_vote_span: usize,
    /// See [`IntegrationConfig::refused_vote_matches`]: largest cost contrast of a voting
    /// candidate; `None` (default): not evaluated.
    pub refused_vote_max_contrast: Option<f64>,
    /// See [`IntegrationConfig::refused_vote_matches`]: standard deviation of the voted
    /// fix on each axis, metres. Default 1.0.
    pub refused_vote_sigma_m: f64,
    /// See [`IntegrationConfig::refused_vote_matches`]: when this many voted fixes in a
    /// row were refused by the EKF gate and agree on the correction
    /// (`gate_recovery_agree_m`), the newest is taken as the gate recovery's is (the
    /// position sigma raised to the correction's size, then applied). 0 (default): never.
    pub refused_vote_recovers: usize,
    /// See [`IntegrationConfig::refused_vote_matches`]: the voted fix carries the mean
    /// correction of the agreeing candidates instead of the newest one's. Default false.
    pub refused_vote_mean: bool,
    /// See [`IntegrationConfig::refused_vote_matches`]: how close the voting candidates'
    /// corrections must lie to the newest one's (and to their mean), metres; `None`:
    /// [`IntegrationConfig::gate_recovery_agree_m`] (1 m, the default before session 12).
    /// Default 1.5: in the IPIN stretches without a fix, runs of sharp candidates all
    /// within 1.5 m of the truth hop between neighbouring minima about 1 m apart along the
    /// corridor, and their corrections disagree by 1-2 m (`docs/results.md`, `### The IPIN
    /// tails without a fix`); over the 14 cv folds 1.25 / 1.5 / 1.75 m give IPIN −0.13 /
    /// −0.17 / −0.16 m (SE 0.09-0.11), ILC and the faults unchanged.
    pub refused_vote_agree_m: Option<f64>,
    /// See [`IntegrationConfig::refused_vote_matches`]: largest turn (`|dphi|`) of a
    /// voting candidate, degrees. Default 2.
    pub refused_vote_max_turn_deg: f64,
    /// See [`IntegrationConfig::refused_vote_matches`]: largest position standard
    /// deviation (larger diagonal element of the matcher's position covariance) of a
    /// voting candidate, metres. Default 0.1.
    pub refused_vote_max_sigma_m: f64,
    /// Heading observations from a map of the world-frame horizontal field vector
    /// (`crate::field_heading`), built from the survey walks beside the feature map and
    /// given to the navigator with [`NavMap::with_direction`]; off by default
    /// (`sigma_deg` 0). Not a default: docs/results.md, `### A map of the horizontal
    /// field's direction`.
    pub field_heading: crate::field_heading::FieldHeadingConfig,
}

impl IntegrationConfig {
    /// The axes the heading hold of [`IntegrationConfig::axis_hold_sigma_deg`] uses on
    /// `map`, rad: [`IntegrationConfig::axis_deg`], else the map's coverage axes of at
    /// least [`IntegrationConfig::axis_hold_min_strength`]; none when the hold is off.
    pub fn held_axes_rad(&self, map: &MagMap) -> Vec<f64> {
        if !(self.axis_hold_sigma_deg > 0.0) {
            return Vec::new();
        }
        match self.axis_deg {
            Some(deg) => vec![deg.to_radians()],
            None => map
                .coverage_axes()
                .iter()
                .filter(|a| a.strength >= self.axis_hold_min_strength)
                .map(|a| a.axis_rad)
                .collect(),
        }
    }

    /// The covariance form of the closed loop's own updates
    /// ([`IntegrationConfig::short_form_updates`]).
    pub fn covariance_form(&self) -> CovarianceForm {
        if self.short_form_updates {
            CovarianceForm::Short
        } else {
            CovarianceForm::Joseph
        }
    }
}

/// Everything the navigator needs to know, with the paper's defaults.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct NavigatorConfig {
    /// The INS-based PDR.
    pub pdr: PdrConfig,
    /// The magnetic field sequence (0.1 m spacing, 7 m, a match every 1 m).
    pub sequence: SequenceConfig,
    /// The Gauss-Newton matcher.
    pub matcher: MatcherConfig,
    /// How matches enter the filter.
    pub integration: IntegrationConfig,
}

impl NavigatorConfig {
    /// The settings of the navigator's INS-only PDR: `pdr` with the initial sigmas of
    /// `integration` and the heading-noise shadow that any `integration.shadow_*` option
    /// needs.
    pub fn ins_pdr_config(&self) -> PdrConfig {
        let ic = &self.integration;
        let mut pdr = self.pdr.clone();
        pdr.heading_noise_shadow |= ic.shadow_prior
            || ic.shadow_gate
            || ic.shadow_field
            || ic.shadow_gain_coverage
            || ic.shadow_gain_axis_hold
            || ic.shadow_gain_field
            || ic.shadow_gain_fix;
        pdr.initial_sigmas.pos_m = ic.init_position_sigma_m;
        pdr.initial_sigmas.heading_rad = ic.init_heading_sigma_deg.to_radians();
        pdr
    }

    /// The settings of the closed loop's PDR: [`NavigatorConfig::ins_pdr_config`] with
    /// `integration.closed_loop_stand_turn_sigma_rad` when set (what a survey pass that
    /// stands in for a test walk's closed loop runs under, too).
    pub fn closed_loop_pdr_config(&self) -> PdrConfig {
        let mut pdr = self.ins_pdr_config();
        if let Some(sigma_rad) = self.integration.closed_loop_stand_turn_sigma_rad {
            pdr.stand_turn_sigma_rad = sigma_rad;
        }
        pdr
    }
}

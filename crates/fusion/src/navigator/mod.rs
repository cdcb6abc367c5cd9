//! The streaming INS/MM navigator: the paper's three solutions in one causal pass.
//!
//! - `ins`: the INS-based PDR alone, never corrected by the map.
//! - `mm` (open loop): the same uncorrected INS track, placed on the map by the latest
//!   accepted match. Each new match starts from the placement the previous one predicts
//!   (the INS track carried by the last accepted transform), so drift between matches is
//!   all the matcher has to absorb. Beyond the paper, a match moves the placement only
//!   through a χ² gate against the placement's own covariance, with a recovery when
//!   gated matches agree on a placement (`IntegrationConfig::open_loop_gate`); there is
//!   no filter: the track is the INS's, placed.
//! - `mm_ins` (closed loop, section 2.4): a second PDR whose EKF takes every accepted match
//!   as a horizontal position measurement (eqs. 25-27) with the match covariance, behind a
//!   Mahalanobis gate; its corrected track is the contour of the next sequence and,
//!   with a share of each fix's remaining correction added
//!   ([`IntegrationConfig::output_fix_share`]), the output.

use std::sync::Arc;

use ins_pdr::ekf::POS;
use ins_pdr::{ImuSample, MagOutput, MagSample, Pdr, PdrInit};
use mag_map::{LocalAxes, MagMap};
use mm_gn::{
    Match, Matcher, MatcherConfig, Prior, RejectReason, Rigid2 as Rigid, SeqPoint, Sequence,
};

use crate::axis_hold::{axis_offset_rad, corridor_along, AxisHold};
use crate::field_update;
use crate::walk_calib::WalkCalib;
use crate::FusionError;

mod clock;
mod config;
mod defaults;
mod nav_map;
mod report;

use clock::StreamClock;
pub(crate) use config::sigma_to_bound;
pub use config::{AxisHoldCount, IntegrationConfig, NavigatorConfig};
pub use nav_map::NavMap;
pub use report::{
    AidReport, InputReport, MatchEvent, NavInput, NavOutput, Solution, CLOCK_JUMP_BACK_S,
    REPORTED_GAP_S,
};

/// An anchor of [`IntegrationConfig::scale_chain_baseline_m`]'s chain: an accepted fix
/// and the PDR's propagated motion at its epoch.
#[derive(Debug, Clone, Copy)]
struct ScaleAnchor {
    /// `Pdr::propagated_m` then: displacement east, north and path, m.
    propagated_m: [f64; 3],
    /// The fix, m.
    fix_m: [f64; 2],
    /// The matcher's covariance of the fix, m².
    cov_m2: [[f64; 2]; 2],
}

/// Open-loop (`mm`) bookkeeping.
#[derive(Debug, Clone)]
struct OpenLoop {
    sequence: Sequence,
    /// Latest accepted placement of the INS track.
    placement: Rigid,
    /// Whether any match was accepted yet.
    placed: bool,
    /// INS horizontal position covariance when the placement was last updated, and the
    /// match covariance then: the placement's uncertainty grows by the INS's since then.
    ins_cov_at_placement: [[f64; 2]; 2],
    match_cov_at_placement: [[f64; 2]; 2],
    /// INS distance walked since the placement last moved, metres, and the INS position
    /// it was last measured from.
    walked_since_placement_m: f64,
    last_xy: Option<[f64; 2]>,
    /// Placements proposed by the gated matches since the placement last moved, newest
    /// last, and a buffer for where they put the newest point.
    gated_placements: Vec<Rigid>,
    gated_points_buf: Vec<[f64; 2]>,
    points_buf: Vec<[f64; 2]>,
    features_buf: Vec<[f64; 2]>,
}

/// The streaming INS/MM navigator. See the module documentation.
#[derive(Debug, Clone)]
pub struct Navigator {
    config: NavigatorConfig,
    levels: Arc<[MagMap]>,
    ins: Pdr,
    closed: Pdr,
    closed_sequence: Sequence,
    open: OpenLoop,
    matcher: Matcher,
    /// The paper's matcher, for tracking ([`IntegrationConfig::tracking_after_accepted`]).
    tracking_matcher: Matcher,
    /// Closed-loop attempts made with `tracking_matcher`.
    tracking_attempts: u64,
    /// Position updates of [`IntegrationConfig::coverage_sigma`].
    coverage_updates: u64,
    events: Vec<MatchEvent>,
    matched_since_output: bool,
    /// Whether matches are attempted (off during an alignment phase before the start).
    matching: bool,
    /// Distance walked (closed loop) since its last accepted match, metres, and the
    /// position it was last measured from.
    walked_since_match_m: f64,
    /// [`IntegrationConfig::scale_chain_baseline_m`]: the chain's newest anchor (the
    /// PDR's propagated displacement and path then, the fix, its noise along no
    /// direction yet: the matcher's covariance) and the scale's variance.
    scale_anchor: Option<ScaleAnchor>,
    scale_var: f64,
    /// Baselines taken by that scale filter, and skipped.
    scale_chain_counts: (u64, u64),
    last_closed_xy: Option<[f64; 2]>,
    /// Corrections (match minus filter position, metres) of the gated matches since the
    /// last accepted one, newest last.
    gated_corrections: Vec<[f64; 2]>,
    /// [`IntegrationConfig::gate_growth_agree`]: corrections of the candidates the widened
    /// gate would pass since the last fix.
    gate_growth_run: Vec<[f64; 2]>,
    /// The re-matcher of [`IntegrationConfig::poor_fit_consensus`] (when on).
    lenient_matcher: Option<Matcher>,
    /// The matcher while the heading is suspect
    /// ([`IntegrationConfig::suspect_significance_exponent`], when set).
    suspect_matcher: Option<Matcher>,
    /// Corrections of the consecutive poor-fit attempts the re-matcher accepted.
    poor_fit_pending: Vec<[f64; 2]>,
    /// The newest closed-loop attempt's own candidate and the filter position it was
    /// matched from (diagnostics, [`Navigator::last_closed_candidate`]).
    last_closed_candidate: Option<(Match, [f64; 2])>,
    /// [`IntegrationConfig::refused_vote_matches`]: the voting candidates (attempt number,
    /// correction), oldest first, since the last fix.
    vote_pending: Vec<(u64, [f64; 2])>,
    /// Closed-loop attempts so far.
    closed_attempts: u64,
    /// Voted fixes applied ([`IntegrationConfig::refused_vote_matches`]).
    refused_vote_fixes: u64,
    /// Corrections of the voted fixes the EKF gate refused since the last fix
    /// ([`IntegrationConfig::refused_vote_recovers`]).
    vote_gated: Vec<[f64; 2]>,
    /// Closed-loop match attempts since the last accepted one.
    attempts_since_match: usize,
    /// Offset of the `mm_ins` output from the filter's position
    /// ([`IntegrationConfig::output_fix_share`]), metres.
    output_offset_m: [f64; 2],
    /// Attempts in a row on which re-acquisition was due (searched or throttled), since
    /// the last accepted match or the last fault.
    reacquire_run: usize,
    /// Re-acquisition searches run so far.
    reacquire_searches: u64,
    /// Whether the closed loop's heading is suspect beyond what its covariance says: an
    /// IMU gap was bridged since its last accepted match (the turn during the gap is
    /// lost).
    heading_suspect: bool,
    /// Whether the heading was suspect before the last IMU gap (restored when the gap
    /// turns out still, `PdrConfig::gap_field_continuity_ut`).
    suspect_before_gap: bool,
    /// Accepted closed-loop matches since the last bridged IMU gap.
    accepted_since_gap: usize,
    /// Closed-loop position where the heading became suspect.
    suspect_pivot_m: Option<[f64; 2]>,
    /// Whether the closed loop's PDR flagged the last IMU sample as a clipped gyro one.
    gyro_clipping: bool,
    /// Unconfirmed re-acquisitions of the last attempts (turn rad, correction m).
    reacquire_pending: Vec<(Hypothesis, [f64; 2])>,
    /// Closed-loop match attempts since the heading became suspect.
    attempts_since_suspect: usize,
    /// Correction (m) of a large first match after a gap or clipping, waiting for a
    /// second one to confirm it ([`IntegrationConfig::suspect_confirm_m`]).
    suspect_pending: Option<[f64; 2]>,
    /// [`IntegrationConfig::suspect_confirm_span_m`]: held and gated first matches
    /// (odometer m, correction m), oldest first.
    suspect_held: Vec<(f64, [f64; 2])>,
    /// [`IntegrationConfig::suspect_confirm_run`]: the current run of agreeing held or
    /// gated first matches (odometer m, correction m), oldest first.
    suspect_run: Vec<(f64, [f64; 2])>,
    /// [`IntegrationConfig::reacquire_confirm_span_m`]: the hypotheses the searches found
    /// while the heading is suspect (odometer m, turn rad, INS-to-map transform), oldest
    /// first.
    reacquire_found: Vec<(f64, f64, Rigid)>,
    /// [`IntegrationConfig::reach_back_confirm_span_m`]: the reach-back hypotheses found
    /// (odometer, turn, transform), as `reacquire_found`.
    reach_found: Vec<(f64, f64, Rigid)>,
    /// [`IntegrationConfig::reacquire_gap_sigmas`]: variance of the turn the IMU gaps
    /// since the heading became suspect may hide, rad².
    suspect_turn_var_rad2: f64,
    /// Distance walked by the closed loop since its start, m.
    odometer_m: f64,
    /// Whether the closed loop accepted a match since the start (or the last pose reset
    /// from outside): until then the filter's position is only the given start's.
    matched_since_start: bool,
    /// Last step of the closed loop's PDR, s ([`IntegrationConfig::restart_after_stand_s`]).
    last_step_s: Option<f64>,
    /// The walk offset of [`IntegrationConfig::walk_offset_sigma_ut`] (`None` when off)
    /// and a buffer of offset-corrected features for the plain closed-loop match.
    walk_offset: Option<WalkOffset>,
    /// The walk hard-iron calibration of [`IntegrationConfig::walk_calib_sigma_ut`]
    /// (`None` when off).
    walk_calib: Option<WalkCalib>,
    offset_features: Vec<[f64; 2]>,
    offset_points: Vec<[f64; 2]>,
    /// Buffers of the re-acquisition hypotheses.
    hyp_points: Vec<[f64; 2]>,
    hyp_features: Vec<[f64; 2]>,
    /// Cost and newest position of each accepted hypothesis of one search.
    hyp_found: Vec<(f64, [f64; 2])>,
    inputs: InputReport,
    imu_clock: StreamClock,
    mag_clock: StreamClock,
    /// [`IntegrationConfig::axis_hold_sigma_deg`] (`None` when off or the map has no
    /// axis) and its updates so far.
    axis_hold: Option<AxisHold>,
    /// [`IntegrationConfig::axis_local_radius_m`]: the map's local axes.
    local_axes: Option<Arc<LocalAxes>>,
    axis_hold_updates: u64,
    /// [`IntegrationConfig::axis_hold_count`]: the held steps of the current run so
    /// far and the run's variance bound, rad² (`None` between runs).
    axis_run: Option<(u64, f64)>,
    /// [`IntegrationConfig::field_heading`]: the running interval and the direction map.
    field_heading: Option<(crate::field_heading::FieldHeading, Arc<MagMap>)>,
    /// Field-direction heading observations applied and gated out.
    field_heading_counts: (u64, u64),
    /// [`IntegrationConfig::field_sigma_ut`]: time of the newest sequence point seen,
    /// points seen, and updates applied.
    field_last_t_s: Option<f64>,
    field_points: u64,
    /// [`IntegrationConfig::field_update_at_flush`]: time of the sequence point whose
    /// field update waits for the PDR's next covariance propagation.
    field_deferred_t_s: Option<f64>,
    field_updates: u64,
    /// [`IntegrationConfig::field_match_every`]: triggers since the closed loop became
    /// field-locked, and the triggers that skipped their attempt.
    locked_triggers: u64,
    field_skipped_attempts: u64,
    /// [`IntegrationConfig::field_first_after_accepted`]: whether the closed loop has
    /// been field-locked at least once, and whether that first lock has been lost.
    field_ever_locked: bool,
    field_first_lock_lost: bool,
    /// Size of the last accepted closed-loop match's position correction, m.
    last_correction_m: f64,
    /// Whether the last accepted closed-loop fix was a re-acquisition
    /// ([`IntegrationConfig::tracking_max_correction_m`]).
    last_fix_reacquired: bool,
    /// [`IntegrationConfig::reach_back_after`]: closed-loop attempts in a row whose plain
    /// match was `TooFewCoveredPoints`, unconfirmed reach-backs of the last attempts,
    /// searches run and confirmed fixes.
    off_cover_run: usize,
    /// [`IntegrationConfig::coverage_release_after`]: the walkable-area constraint's
    /// updates in a row (the closed loop off the covered area at consecutive triggers).
    coverage_run: usize,
    /// [`IntegrationConfig::coverage_max_jump_m`]: the covered node the constraint last
    /// pulled towards in the current run off the covered area, and the track's position
    /// then.
    coverage_target_m: Option<([f64; 2], [f64; 2])>,
    reach_pending: Vec<(Hypothesis, [f64; 2])>,
    reach_back_searches: u64,
    reach_back_fixes: u64,
    /// [`IntegrationConfig::fault_check_m`]: accepted fixes left that may start a check
    /// (5 after a fault), the running check, the undone hypothesis while it bans
    /// (its PDR, metres walked since it was undone, last position), and the counts of
    /// checks started and fixes undone.
    fault_armed: usize,
    fault_check: Option<Box<FaultCheck>>,
    fault_banned: Option<(Box<Pdr>, f64, Option<[f64; 2]>)>,
    fault_check_counts: (u64, u64),
    /// [`IntegrationConfig::fault_check_pivot`]: fixes undone to a pivot hypothesis.
    fault_pivot_undos: u64,
}

/// The running post-fault hypothesis check of [`IntegrationConfig::fault_check_m`].
#[derive(Debug, Clone)]
struct FaultCheck {
    /// The navigator before the fix, its closed loop (A) PDR alone since.
    before: BeforeFix,
    /// The closed loop right after the fix (B), PDR alone since.
    after: Pdr,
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
    pivots: Vec<Pdr>,
    pivot_ssr: Vec<([f64; 2], usize)>,
}

impl FaultCheck {
    /// A check starting now: `before` the state saved before the fix, `after` the closed
    /// loop right after it.
    fn new(before: BeforeFix, after: Pdr, reacquired: bool) -> Self {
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
struct BeforeFix {
    /// The closed loop (A).
    closed: Pdr,
    walked_since_match_m: f64,
    heading_suspect: bool,
    accepted_since_gap: usize,
    suspect_pivot_m: Option<[f64; 2]>,
    suspect_turn_var_rad2: f64,
    matched_since_start: bool,
}

impl Navigator {
    /// A navigator on `map`, starting at `init` (builds the map's [`NavMap`]; for many
    /// walks on one map, build it once and use [`Navigator::on`]).
    pub fn new(map: &MagMap, config: NavigatorConfig, init: PdrInit) -> Result<Self, FusionError> {
        let nav_map = NavMap::new(map, &config.integration);
        Self::on(&nav_map, config, init)
    }

    /// A navigator on a prepared map, starting at `init`. A `nav_map` built under other
    /// map-shaping settings than `config`'s ([`NavMap::fits`]) is rebuilt from its full
    /// resolution level.
    pub fn on(
        nav_map: &NavMap,
        config: NavigatorConfig,
        init: PdrInit,
    ) -> Result<Self, FusionError> {
        config.integration.validate()?;
        if !nav_map.fits(&config.integration) {
            let mut rebuilt = NavMap::new(nav_map.map(), &config.integration);
            rebuilt.direction = nav_map.direction.clone();
            return Self::on(&rebuilt, config, init);
        }
        let levels = Arc::clone(&nav_map.levels);
        let mut pdr_cfg = config.pdr.clone();
        let ic0 = &config.integration;
        pdr_cfg.heading_noise_shadow |= ic0.shadow_prior
            || ic0.shadow_gate
            || ic0.shadow_field
            || ic0.shadow_gain_coverage
            || ic0.shadow_gain_axis_hold
            || ic0.shadow_gain_field
            || ic0.shadow_gain_fix;
        pdr_cfg.initial_sigmas.pos_m = config.integration.init_position_sigma_m;
        pdr_cfg.initial_sigmas.heading_rad = config.integration.init_heading_sigma_deg.to_radians();
        let ins = Pdr::new(pdr_cfg.clone(), init)?;
        if let Some(sigma_rad) = config.integration.closed_loop_stand_turn_sigma_rad {
            pdr_cfg.stand_turn_sigma_rad = sigma_rad;
        }
        let closed = Pdr::new(pdr_cfg, init)?;
        let matcher = Matcher::new(config.matcher)?;
        let ic = &config.integration;
        let or = |v: f64, default: f64| if v == 0.0 { default } else { v };
        let tracking_matcher = Matcher::new(MatcherConfig {
            search_starts: 1,
            levels_used: 1,
            step_tolerance_m: or(
                ic.tracking_step_tolerance_m,
                config.matcher.step_tolerance_m,
            ),
            step_tolerance_rad: or(
                ic.tracking_step_tolerance_rad,
                config.matcher.step_tolerance_rad,
            ),
            ..config.matcher
        })?;
        let suspect_matcher =
            if ic.suspect_significance_exponent.is_some() || ic.suspect_covered_trials.is_some() {
                Some(Matcher::new(MatcherConfig {
                    significance_prior_exponent: ic
                        .suspect_significance_exponent
                        .unwrap_or(config.matcher.significance_prior_exponent),
                    significance_covered_trials: ic
                        .suspect_covered_trials
                        .or(config.matcher.significance_covered_trials),
                    ..config.matcher
                })?)
            } else {
                None
            };
        let lenient_matcher = if ic.poor_fit_consensus > 0 {
            Some(Matcher::new(MatcherConfig {
                min_explained_fraction: ic.poor_fit_min_explained,
                ..config.matcher
            })?)
        } else {
            None
        };
        let capacity =
            (config.sequence.window_length_m / config.sequence.spacing_m).ceil() as usize + 2;
        let open_recovery = config.integration.open_gate_recovery_matches;
        let walk_offset = WalkOffset::new(config.integration.walk_offset_sigma_ut);
        let walk_calib = WalkCalib::new(&config.integration);
        let global_axes_rad = nav_map.held_axes_rad.clone();
        let (axis_hold, local_axes) = match &nav_map.local_axes {
            Some(local) => (
                Some(AxisHold::local(global_axes_rad)),
                Some(Arc::clone(local)),
            ),
            None => (AxisHold::new(global_axes_rad), None),
        };
        let field_heading = config
            .integration
            .field_heading
            .enabled()
            .then(|| nav_map.direction.clone())
            .flatten()
            .map(|m| (crate::field_heading::FieldHeading::new(), m));
        let scale_var0 = config.integration.scale_chain_init_sigma.powi(2);
        Ok(Self {
            closed_sequence: Sequence::new(config.sequence)?,
            open: OpenLoop {
                sequence: Sequence::new(config.sequence)?,
                placement: Rigid::IDENTITY,
                placed: false,
                ins_cov_at_placement: [[0.0; 2]; 2],
                match_cov_at_placement: [[0.0; 2]; 2],
                walked_since_placement_m: 0.0,
                last_xy: None,
                gated_placements: Vec::with_capacity(open_recovery),
                gated_points_buf: Vec::with_capacity(open_recovery),
                points_buf: Vec::with_capacity(capacity),
                features_buf: Vec::with_capacity(capacity),
            },
            config,
            levels,
            ins,
            closed,
            matcher,
            tracking_matcher,
            tracking_attempts: 0,
            coverage_updates: 0,
            events: Vec::new(),
            matched_since_output: false,
            matching: true,
            walked_since_match_m: 0.0,
            scale_anchor: None,
            scale_var: scale_var0,
            scale_chain_counts: (0, 0),
            last_closed_xy: None,
            gated_corrections: Vec::new(),
            gate_growth_run: Vec::new(),
            lenient_matcher,
            suspect_matcher,
            poor_fit_pending: Vec::new(),
            last_closed_candidate: None,
            vote_pending: Vec::new(),
            closed_attempts: 0,
            refused_vote_fixes: 0,
            vote_gated: Vec::new(),
            output_offset_m: [0.0; 2],
            attempts_since_match: 0,
            reacquire_run: 0,
            reacquire_searches: 0,
            reacquire_pending: Vec::new(),
            attempts_since_suspect: 0,
            suspect_pending: None,
            suspect_held: Vec::new(),
            suspect_run: Vec::new(),
            reacquire_found: Vec::new(),
            reach_found: Vec::new(),
            suspect_turn_var_rad2: 0.0,
            odometer_m: 0.0,
            matched_since_start: false,
            last_step_s: None,
            heading_suspect: false,
            suspect_before_gap: false,
            accepted_since_gap: 0,
            suspect_pivot_m: None,
            gyro_clipping: false,
            walk_offset,
            walk_calib,
            offset_features: Vec::with_capacity(capacity),
            offset_points: Vec::with_capacity(capacity),
            hyp_points: Vec::with_capacity(capacity),
            hyp_features: Vec::with_capacity(capacity),
            // ±180° in the default 15° steps; grows once for finer steps.
            hyp_found: Vec::with_capacity(24),
            inputs: InputReport::default(),
            imu_clock: StreamClock::default(),
            mag_clock: StreamClock::default(),
            axis_hold,
            local_axes,
            axis_hold_updates: 0,
            axis_run: None,
            field_heading,
            field_heading_counts: (0, 0),
            field_last_t_s: None,
            field_points: 0,
            field_deferred_t_s: None,
            field_updates: 0,
            locked_triggers: 0,
            field_skipped_attempts: 0,
            field_ever_locked: false,
            field_first_lock_lost: false,
            last_correction_m: 0.0,
            last_fix_reacquired: false,
            off_cover_run: 0,
            coverage_run: 0,
            coverage_target_m: None,
            reach_pending: Vec::new(),
            reach_back_searches: 0,
            reach_back_fixes: 0,
            fault_armed: 0,
            fault_check: None,
            fault_banned: None,
            fault_check_counts: (0, 0),
            fault_pivot_undos: 0,
        })
    }

    /// The configuration in use.
    pub fn config(&self) -> &NavigatorConfig {
        &self.config
    }

    /// What was seen of the input so far, and what was skipped.
    pub fn inputs(&self) -> &InputReport {
        &self.inputs
    }

    /// Every match attempted so far, both loops, in time order.
    pub fn events(&self) -> &[MatchEvent] {
        &self.events
    }

    /// The closed loop's magnetic field sequence as it stands (for diagnostics: after an
    /// attempt it is the sequence just matched, moved by the correction if accepted).
    pub fn closed_sequence(&self) -> &Sequence {
        &self.closed_sequence
    }

    /// The newest closed-loop attempt's candidate as the matcher returned it (before any
    /// re-match, re-acquisition or reach-back replaced it) and the filter position it was
    /// matched from, metres (for diagnostics; `None` before the first attempt).
    pub fn last_closed_candidate(&self) -> Option<(&Match, [f64; 2])> {
        self.last_closed_candidate.as_ref().map(|(m, p)| (m, *p))
    }

    /// Fixes the closed loop took from a vote of refused candidates
    /// ([`IntegrationConfig::refused_vote_matches`]).
    pub fn refused_vote_fixes(&self) -> u64 {
        self.refused_vote_fixes
    }

    /// Re-acquisition searches run so far by the closed loop (each tries the turned
    /// hypotheses of [`IntegrationConfig::reacquire_after_rejections`]).
    pub fn reacquire_searches(&self) -> u64 {
        self.reacquire_searches
    }

    /// Closed-loop attempts made with the paper's matcher so far
    /// ([`IntegrationConfig::tracking_after_accepted`]).
    pub fn tracking_attempts(&self) -> u64 {
        self.tracking_attempts
    }

    /// Closed-loop triggers that skipped their match attempt while field-locked
    /// ([`IntegrationConfig::field_match_every`]).
    pub fn field_skipped_attempts(&self) -> u64 {
        self.field_skipped_attempts
    }

    /// Walkable-area position updates made so far ([`IntegrationConfig::coverage_sigma`]).
    pub fn coverage_updates(&self) -> u64 {
        self.coverage_updates
    }

    /// The closed-loop PDR (for its state and covariance).
    pub fn closed_loop(&self) -> &Pdr {
        &self.closed
    }

    /// The open-loop PDR of the INS solution (for its state and covariance).
    pub fn open_loop(&self) -> &Pdr {
        &self.ins
    }

    /// Puts all solutions at a known position and heading (e.g. the first ground-truth
    /// point after alignment): both PDRs are reset (keeping attitude and biases), the
    /// sequences restart and the open-loop placement is forgotten.
    pub fn reset_pose(&mut self, pos_n_m: [f64; 3], heading_rad: f64) -> Result<(), FusionError> {
        if let Some((fh, _)) = self.field_heading.as_mut() {
            fh.reset();
        }
        self.ins.reset_pose(pos_n_m, heading_rad)?;
        self.closed.reset_pose(pos_n_m, heading_rad)?;
        self.closed_sequence.clear();
        self.open.sequence.clear();
        self.open.placement = Rigid::IDENTITY;
        self.open.placed = false;
        self.open.walked_since_placement_m = 0.0;
        self.open.last_xy = None;
        self.open.gated_placements.clear();
        self.walked_since_match_m = 0.0;
        self.scale_anchor = None;
        self.last_closed_xy = None;
        self.gated_corrections.clear();
        self.gate_growth_run.clear();
        self.vote_pending.clear();
        self.vote_gated.clear();
        self.output_offset_m = [0.0; 2];
        self.attempts_since_match = 0;
        self.locked_triggers = 0;
        self.reacquire_run = 0;
        self.reacquire_pending.clear();
        self.off_cover_run = 0;
        self.coverage_run = 0;
        self.coverage_target_m = None;
        self.reach_pending.clear();
        self.suspect_pending = None;
        self.suspect_held.clear();
        self.suspect_run.clear();
        self.matched_since_start = false;
        self.heading_suspect = false;
        if let Some(hold) = self.axis_hold.as_mut() {
            hold.clear();
        }
        self.axis_run = None;
        Ok(())
    }

    /// No walking-axis votes (`PdrConfig::axis_turn`) in either PDR until the next
    /// [`Navigator::reset_pose`] ([`Pdr::hold_axis_votes`]).
    pub fn hold_axis_votes(&mut self) {
        self.ins.hold_axis_votes();
        self.closed.hold_axis_votes();
    }

    /// Switches matching on or off (on by default). Off, the magnetometer only feeds the
    /// PDRs (e.g. during an alignment phase before the walker's start is known, when a
    /// match would place a track that is about to be reset); no match is attempted and
    /// the sequences restart when it is switched on again.
    pub fn set_matching(&mut self, on: bool) {
        if on && !self.matching {
            self.closed_sequence.clear();
            self.open.sequence.clear();
        }
        self.matching = on;
    }

    /// Takes one sample (time order). Returns the three solutions at each IMU epoch once
    /// the PDR is aligned; `None` for magnetometer samples and during alignment. Samples
    /// with NaN or infinite values, or not after the previous one of their stream, are
    /// skipped and counted in [`Navigator::inputs`] (`Ok(None)`), not errors.
    pub fn push(&mut self, input: &NavInput) -> Result<Option<NavOutput>, FusionError> {
        let prev_imu_s = self.imu_clock.last_s;
        let prev_mag_s = self.mag_clock.last_s;
        let Some(t_s) = self.admit(input) else {
            return Ok(None);
        };
        match input {
            NavInput::Imu(raw) => {
                let s = &ImuSample { t_s, ..*raw };
                let mut gap_s = None;
                if let Some(t0) = prev_imu_s {
                    if s.t_s - t0 > self.config.pdr.max_imu_gap_s {
                        // The PDR bridges the gap at constant velocity: the track across
                        // it has no reliable shape, so both sequences start afresh after it.
                        self.closed_sequence.clear();
                        self.open.sequence.clear();
                        self.suspect_before_gap = self.heading_suspect;
                        self.mark_heading_suspect();
                        self.fault_seen();
                        gap_s = Some(s.t_s - t0);
                        // A gap is not a stand: the stand clock starts again at the next
                        // step.
                        self.last_step_s = None;
                    }
                }
                let open_loop = self.config.integration.open_loop;
                let a = if open_loop {
                    self.ins.push_imu(s)?
                } else {
                    None
                };
                let bridged_before = self.closed.gaps_bridged();
                let still_before = self.closed.still_gaps();
                let clip_turns_before = self.closed.clip_mag_turns();
                let b = self.closed.push_imu(s)?;
                if let Some(fc) = self.fault_check.as_mut() {
                    fc.before.closed.push_imu(s)?;
                    fc.after.push_imu(s)?;
                    for p in fc.pivots.iter_mut() {
                        p.push_imu(s)?;
                    }
                }
                if let Some((bp, _, _)) = self.fault_banned.as_mut() {
                    bp.push_imu(s)?;
                }
                if self.config.integration.suspect_after_clip_turn
                    && self.closed.clip_mag_turns() > clip_turns_before
                {
                    self.mark_heading_suspect();
                }
                if self.closed.still_gaps() > still_before {
                    // The field was continuous across a gap of both sensors: a clock
                    // jump, no walk and no turn hidden (`PdrConfig::gap_field_continuity_ut`).
                    self.heading_suspect = self.suspect_before_gap;
                } else if let Some(gap_s) = gap_s {
                    // The turn the gap may hide, as the PDR bridged it (the gap's turn
                    // rate times its length, or the magnetometer's turn across it).
                    let turn_sigma_rad = if self.closed.gaps_bridged() > bridged_before {
                        self.closed.last_gap_turn_sigma_rad()
                    } else {
                        self.config.pdr.gap_turn_rate_sigma_rad_s * gap_s
                    };
                    self.suspect_turn_var_rad2 += turn_sigma_rad * turn_sigma_rad;
                }
                if self.matching {
                    self.deferred_field_update()?;
                }
                self.watch_gyro_clipping();
                if b.as_ref().is_some_and(|b| b.step.is_some()) {
                    self.last_step_s = Some(s.t_s);
                    self.axis_hold_step()?;
                }
                let Some(b) = b else {
                    return Ok(None);
                };
                let (ins_m, mm_m) = match a {
                    Some(a) => {
                        let ins_m = [a.state.pos_n_m[0], a.state.pos_n_m[1]];
                        let mm_m = if self.open.placed {
                            self.open.placement.apply(ins_m)
                        } else {
                            ins_m
                        };
                        (ins_m, mm_m)
                    }
                    // The open loop is aligning (same samples: same instant as the
                    // closed loop) or switched off.
                    None if open_loop => return Ok(None),
                    None => ([f64::NAN; 2], [f64::NAN; 2]),
                };
                let matched = std::mem::take(&mut self.matched_since_output);
                let ic = &self.config.integration;
                let offset = if self.walked_since_match_m <= ic.output_fix_hold_m {
                    self.output_offset_m
                } else {
                    [0.0; 2]
                };
                Ok(Some(NavOutput {
                    t_s: s.t_s,
                    ins_m,
                    mm_m,
                    mm_ins_m: [
                        b.state.pos_n_m[0] + offset[0],
                        b.state.pos_n_m[1] + offset[1],
                    ],
                    heading_rad: b.state.heading_rad,
                    matched,
                }))
            }
            NavInput::Mag(raw) => {
                let m = &MagSample { t_s, ..*raw };
                if self.config.integration.open_loop {
                    if let Some(out) = self.ins.push_mag(m)? {
                        if self.matching {
                            self.open_loop_mag(&out)?;
                        }
                    }
                }
                if self.config.integration.fault_check_m > 0.0
                    && prev_mag_s.is_some_and(|t0| m.t_s - t0 > self.config.pdr.max_imu_gap_s)
                {
                    // A magnetometer gap: the fixes after it are checked as after an IMU
                    // gap's (`IntegrationConfig::fault_check_m`).
                    self.fault_seen();
                }
                let still_before = self.closed.still_gaps();
                let out = self.closed.push_mag(m)?;
                self.fault_check_mag(m)?;
                if self.closed.still_gaps() > still_before {
                    // As above, the magnetometer's sample after the gap came second.
                    self.heading_suspect = self.suspect_before_gap;
                }
                if let Some(out) = out {
                    self.record_walk_calib(&out);
                    if self.matching {
                        self.field_heading_sample(&out)?;
                        self.closed_loop_mag(&out)?;
                    }
                }
                Ok(None)
            }
        }
    }

    /// A prior for the matcher's jump gate from a horizontal covariance, floored.
    fn prior_from(&self, cov_m2: [[f64; 2]; 2]) -> Prior {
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
    fn match_covariance(&self, m: &Match) -> [[f64; 2]; 2] {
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
    fn closed_match_covariance(&self, m: &Match) -> [[f64; 2]; 2] {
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
    fn gate_noise(&self, m: &Match) -> [[f64; 2]; 2] {
        let ic = &self.config.integration;
        let r = if ic.match_cov_shape_in_gate {
            self.closed_match_covariance(m)
        } else {
            self.match_covariance(m)
        };
        floored_gate_noise(r, ic.gate_floor_m)
    }

    /// [`IntegrationConfig::axis_hold_sigma_deg`] at a closed-loop step.
    fn axis_hold_step(&mut self) -> Result<(), FusionError> {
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
    fn field_heading_sample(&mut self, out: &MagOutput) -> Result<(), FusionError> {
        // Off (the default): nothing per sample, not even the config copy.
        if self.field_heading.is_none() {
            return Ok(());
        }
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
            field_updates: self.field_updates,
            field_skipped_attempts: self.field_skipped_attempts,
            reach_back_searches: self.reach_back_searches,
            reach_back_fixes: self.reach_back_fixes,
            upright_frame_switches: self.closed.upright_frame_switches(),
            axis_turns: self.closed.axis_turns(),
        }
    }

    /// Whether the walker stands at `t_s`: no step of the closed loop's PDR for
    /// [`IntegrationConfig::restart_after_stand_s`].
    fn standing(&self, t_s: f64) -> bool {
        let limit_s = self.config.integration.restart_after_stand_s;
        limit_s > 0.0 && self.last_step_s.is_some_and(|t0| t_s - t0 > limit_s)
    }

    /// [`IntegrationConfig::coverage_sigma`]: pulls the closed loop at `p` towards the
    /// nearest covered map node when it has strayed off the covered area.
    fn coverage_constraint(&mut self, p: [f64; 2]) -> Result<(), FusionError> {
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

    /// The closed loop's heading may be wrong by more than its covariance says (a gap
    /// or clipping): re-acquisition may turn the track about where it happened.
    /// The heading is suspect, or the closed loop has walked
    /// [`IntegrationConfig::suspect_after_m`] since its last accepted match: the
    /// suspect matcher's turn.
    fn suspect_or_lost(&self) -> bool {
        self.heading_suspect
            || self
                .config
                .integration
                .suspect_after_m
                .is_some_and(|d| self.walked_since_match_m >= d)
    }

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
    fn fault_seen(&mut self) {
        self.fault_armed = SUSPECT_CLEARED_AFTER;
        self.fault_check = None;
        self.fault_banned = None;
    }

    /// [`IntegrationConfig::fault_check_m`]: after a fix is applied, one fewer may start a
    /// check; a large one ends the running check (`ends_check`), and `saved` (the state
    /// before it, when it may start one) starts a check, `reacquired` whether a
    /// re-acquisition or reach-back made the fix.
    fn fault_check_after_fix(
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
    fn start_fault_check(&mut self, saved: BeforeFix, reacquired: bool) {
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
    fn fault_check_holds(&self) -> bool {
        let ic = &self.config.integration;
        ic.fault_check_hold
            && self
                .fault_check
                .as_ref()
                .is_some_and(|fc| fc.reacquired || !ic.fault_check_hold_reacquired_only)
    }

    /// The state a check saves before a fix (B, the closed loop after it, taken by
    /// `start_fault_check`).
    fn fault_check_saved(&self) -> BeforeFix {
        BeforeFix {
            closed: self.closed.clone(),
            walked_since_match_m: self.walked_since_match_m,
            heading_suspect: self.heading_suspect,
            accepted_since_gap: self.accepted_since_gap,
            suspect_pivot_m: self.suspect_pivot_m,
            suspect_turn_var_rad2: self.suspect_turn_var_rad2,
            matched_since_start: self.matched_since_start,
        }
    }

    /// [`IntegrationConfig::fault_check_m`]: feeds magnetometer sample `m` to the check's
    /// two PDRs (and the banned one), scores the point, and decides at the span's end.
    fn fault_check_mag(&mut self, m: &MagSample) -> Result<(), FusionError> {
        let ic = self.config.integration;
        if let Some((bp, walked, last)) = self.fault_banned.as_mut() {
            if let Some(o) = bp.push_mag(m)? {
                let p = [o.pos_n_m[0], o.pos_n_m[1]];
                if let Some(q) = *last {
                    *walked += (p[0] - q[0]).hypot(p[1] - q[1]);
                }
                *last = Some(p);
            }
            if *walked >= ic.fault_check_m {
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
    fn fault_check_point(&mut self, oa: &MagOutput, ob: &MagOutput, oc: &[Option<MagOutput>]) {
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
        self.matched_since_start = before.matched_since_start;
        self.fault_armed = SUSPECT_CLEARED_AFTER;
        self.scale_anchor = None;
        self.output_offset_m = [0.0; 2];
        self.matched_since_output = true;
        self.gated_corrections.clear();
        self.gate_growth_run.clear();
        self.vote_pending.clear();
        self.vote_gated.clear();
        self.reacquire_pending.clear();
        self.reacquire_found.clear();
        self.reach_pending.clear();
        self.reach_found.clear();
        self.suspect_pending = None;
        self.suspect_held.clear();
        self.suspect_run.clear();
        self.attempts_since_match = 0;
        self.reacquire_run = 0;
        self.off_cover_run = 0;
        self.coverage_target_m = None;
        self.field_deferred_t_s = None;
        self.last_fix_reacquired = false;
    }

    /// [`IntegrationConfig::fault_check_ban_m`]: whether fix `z` puts the walker near the
    /// undone hypothesis.
    fn fault_banned_near(&self, z: [f64; 2]) -> bool {
        let r = self.config.integration.fault_check_ban_m;
        self.fault_banned.as_ref().is_some_and(|(bp, _, _)| {
            bp.pose()
                .is_some_and(|(p, _)| (p[0] - z[0]).hypot(p[1] - z[1]) <= r)
        })
    }

    fn mark_heading_suspect(&mut self) {
        if !self.heading_suspect {
            self.suspect_pivot_m = self.closed.state().map(|s| [s.pos_n_m[0], s.pos_n_m[1]]);
            self.suspect_turn_var_rad2 = 0.0;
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
    fn watch_gyro_clipping(&mut self) {
        let clipped = self.closed.gyro_clipped();
        if clipped && !self.gyro_clipping {
            // The run's first samples count too.
            self.inputs.gyro_clipped_samples += self.config.pdr.clip_run as u64;
            self.mark_heading_suspect();
        } else if clipped {
            self.inputs.gyro_clipped_samples += 1;
        }
        self.gyro_clipping = clipped;
    }

    /// The re-acquisition search of [`IntegrationConfig::reacquire_after_rejections`]:
    /// the closed-loop sequence turned about `pivot_m` (the newest point if `None`) by
    /// each hypothesis angle (0 excluded: the plain match just failed), matched with
    /// `prior`. Returns the unambiguous best accepted hypothesis and its match.
    fn reacquire(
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
    fn reach_back(&mut self, prior: &Prior) -> Result<Option<(Hypothesis, Match)>, FusionError> {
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
    fn coverage_offset(&self) -> Option<[f64; 2]> {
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
    fn reach_confirmed(&mut self, h: Hypothesis, correction_m: [f64; 2]) -> bool {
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
    fn reacquire_far(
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

    /// [`IntegrationConfig::reach_back_confirm_span_m`]: as
    /// [`Navigator::reacquire_found_far`] for the reach-back's hypotheses.
    fn reach_found_far(&mut self, h: &Hypothesis, hm: &Match, now_m: [f64; 2]) -> bool {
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
    fn held_confirms(&mut self, correction_m: [f64; 2]) -> bool {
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
    fn run_confirms(&mut self, correction_m: [f64; 2]) -> bool {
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
    fn span_applies(&self) -> bool {
        self.confirm_span_m() > 0.0
    }

    /// The span a held or gated first match needs now (0 = none): after the walk's first
    /// fix [`IntegrationConfig::suspect_confirm_span_gap_m`] when set, else
    /// [`IntegrationConfig::suspect_confirm_span_m`] (with
    /// [`IntegrationConfig::suspect_confirm_start_only`], only before the first fix).
    fn confirm_span_m(&self) -> f64 {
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
    fn span_confirms(&mut self, correction_m: [f64; 2]) -> bool {
        let far = self.held_confirms(correction_m);
        let run = self.config.integration.suspect_confirm_run && self.run_confirms(correction_m);
        far || run
    }

    /// Records the correction of a match the EKF gate refused; true when the last
    /// [`IntegrationConfig::gate_recovery_matches`] such corrections (with no accepted
    /// match between them) all lie within [`IntegrationConfig::gate_recovery_agree_m`]
    /// of their mean.
    fn gate_recovery(&mut self, correction_m: [f64; 2]) -> bool {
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
    fn vote_recovery(&mut self, correction_m: [f64; 2]) -> bool {
        let ic = self.config.integration;
        agreeing_run(
            &mut self.vote_gated,
            ic.refused_vote_recovers,
            correction_m,
            ic.gate_recovery_agree_m,
        )
    }

    /// Whether the closed loop is field-locked ([`IntegrationConfig::field_sigma_ut`]):
    /// the heading not suspect and the last [`IntegrationConfig::field_after_accepted`]
    /// closed-loop matches accepted ([`IntegrationConfig::field_first_after_accepted`]
    /// until the first lock).
    fn field_locked(&mut self) -> bool {
        let ic = self.config.integration;
        let n = if self.field_first_lock_lost || ic.field_first_after_accepted == 0 {
            ic.field_after_accepted
        } else {
            ic.field_first_after_accepted
        };
        let locked = !self.heading_suspect && self.last_closed_accepted(n.max(1));
        self.field_first_lock_lost |= self.field_ever_locked && !locked;
        self.field_ever_locked |= locked;
        locked
    }

    /// [`IntegrationConfig::field_match_every`]: whether this trigger skips its match
    /// attempt, the closed loop being field-locked and the trigger not the N-th.
    fn skip_locked_attempt(&mut self) -> bool {
        let ic = self.config.integration;
        let every = ic.field_match_every.max(1) as u64;
        let small = !(ic.field_match_max_correction_m > 0.0)
            || self.last_correction_m <= ic.field_match_max_correction_m;
        if !(small && self.field_locked()) {
            self.locked_triggers = 0;
            return false;
        }
        self.locked_triggers += 1;
        let skip = self.locked_triggers % every != 0;
        self.field_skipped_attempts += u64::from(skip);
        skip
    }

    /// Whether the last `n` closed-loop attempts were all accepted.
    fn last_closed_accepted(&self, n: usize) -> bool {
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
    fn poor_fit_consensus(
        &mut self,
        m: &Match,
        prior: &Prior,
        now: [f64; 2],
    ) -> Result<Option<Match>, FusionError> {
        let need = self.config.integration.poor_fit_consensus;
        if need == 0 || m.verdict != mm_gn::Verdict::Rejected(RejectReason::PoorFit) {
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
    fn refused_vote(&mut self, m: &Match, now: [f64; 2]) -> Option<[f64; 2]> {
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
            self.offset_points.clear();
            self.offset_features.clear();
            for q in self.closed_sequence.iter() {
                self.offset_points.push(q.position_m);
                self.offset_features
                    .push([q.feature_ut[0] - off[0], q.feature_ut[1] - off[1]]);
            }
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
    fn match_closed(&mut self, prior: &Prior) -> Result<Match, FusionError> {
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
        let matcher = match (lenient, self.lenient_matcher.as_mut()) {
            (true, Some(l)) => l,
            _ if tracking => &mut self.tracking_matcher,
            _ => match self.suspect_matcher.as_mut() {
                Some(s) if suspect => s,
                _ => &mut self.matcher,
            },
        };
        let Some(off) = offset else {
            return Ok(matcher.match_sequence(&self.levels, &self.closed_sequence, Some(prior))?);
        };
        self.offset_points.clear();
        self.offset_features.clear();
        for q in self.closed_sequence.iter() {
            self.offset_points.push(q.position_m);
            self.offset_features
                .push([q.feature_ut[0] - off[0], q.feature_ut[1] - off[1]]);
        }
        let mut m = matcher.match_points(
            &self.levels,
            &self.offset_points,
            &self.offset_features,
            Some(prior),
        )?;
        m.t_s = self.closed_sequence.newest().map(|q| q.t_s);
        Ok(m)
    }

    /// [`IntegrationConfig::field_sigma_ut`]: the newest sequence point, when it is new,
    /// due and the closed loop locked, as a measurement of the filter's position; the
    /// sequence follows the correction.
    fn field_update(&mut self) -> Result<(), FusionError> {
        let ic = self.config.integration;
        if !(ic.field_sigma_ut > 0.0) {
            return Ok(());
        }
        let Some(q) = self.closed_sequence.newest() else {
            return Ok(());
        };
        if self.field_last_t_s == Some(q.t_s) {
            return Ok(());
        }
        let q = *q;
        self.field_last_t_s = Some(q.t_s);
        self.field_points += 1;
        if self.field_points % ic.field_every_points.max(1) as u64 != 0 || !self.field_locked() {
            return Ok(());
        }
        if ic.field_update_at_flush && self.closed.ekf().is_some_and(|e| e.pending_s() > 0.0) {
            self.field_deferred_t_s = Some(q.t_s);
            return Ok(());
        }
        self.field_deferred_t_s = None;
        self.apply_field_update(q)
    }

    /// [`IntegrationConfig::field_update_at_flush`]: the deferred field update, once the
    /// PDR has just propagated its covariance; dropped when its point has left the
    /// sequence (cleared or restarted).
    fn deferred_field_update(&mut self) -> Result<(), FusionError> {
        let Some(t_s) = self.field_deferred_t_s else {
            return Ok(());
        };
        if self.closed.ekf().is_some_and(|e| e.pending_s() > 0.0) {
            return Ok(());
        }
        self.field_deferred_t_s = None;
        let seq = &self.closed_sequence;
        let found = (0..seq.len())
            .rev()
            .filter_map(|k| seq.get(k))
            .find(|q| q.t_s == t_s)
            .copied();
        let Some(q) = found else {
            return Ok(());
        };
        self.apply_field_update(q)
    }

    /// The field update of sequence point `q` (the checks of its turn passed).
    fn apply_field_update(&mut self, q: SeqPoint) -> Result<(), FusionError> {
        let ic = self.config.integration;
        let (Some((pos_before, heading_before)), Some(cov3)) =
            (self.closed.pose(), self.closed.position_covariance())
        else {
            return Ok(());
        };
        let cov = horizontal(&cov3);
        let shadow = match ic.shadow_field {
            true => self
                .closed
                .shadow_position_covariance()
                .map(|c| horizontal(&c)),
            false => None,
        };
        let cov = shadow.unwrap_or(cov);
        if !(cov[0][0] + cov[1][1] <= ic.field_max_sigma_m.powi(2)) {
            return Ok(());
        }
        let Some(lin) = self
            .levels
            .first()
            .and_then(|map| field_update::linearise(map, q.position_m, cov))
        else {
            return Ok(());
        };
        let off = self.applied_walk_offset_ut().unwrap_or([0.0; 2]);
        // δz = h(x̂) − z̃: the map at the estimate minus the measured feature.
        let misclosure = [
            lin.value_ut[0] - (q.feature_ut[0] - off[0]),
            lin.value_ut[1] - (q.feature_ut[1] - off[1]),
        ];
        let var = ic.field_sigma_ut.powi(2);
        let n = lin.nonlinear_var_ut2;
        let r = [[var + n[0][0], n[0][1]], [n[1][0], var + n[1][1]]];
        let mut gate = ic.field_gate_mahalanobis2;
        if shadow.is_some() {
            // The gate against the shadow's position covariance: S = G P Gᵀ + R.
            let g = lin.jacobian;
            let mut s = r;
            for i in 0..2 {
                for j in 0..2 {
                    for a in 0..2 {
                        for b in 0..2 {
                            s[i][j] += g[i][a] * cov[a][b] * g[j][b];
                        }
                    }
                }
            }
            if !(mahalanobis2(misclosure, s) <= gate) {
                return Ok(());
            }
            gate = f64::INFINITY;
        }
        let applied = self.closed.with_shadow_gain(ic.shadow_gain_field, |p| {
            p.update_position_linear_2d_in(ic.covariance_form(), misclosure, lin.jacobian, r, gate)
        })?;
        if applied.is_none() {
            return Ok(());
        }
        self.field_updates += 1;
        self.follow_correction([pos_before[0], pos_before[1]], heading_before);
        Ok(())
    }

    /// Keeps the closed-loop sequence on the corrected track: moves it by the filter's
    /// correction from the pose (`before_m`, `heading_before_rad`) it had before an
    /// update to the pose it has now. Returns that position (none without a pose).
    fn follow_correction(
        &mut self,
        before_m: [f64; 2],
        heading_before_rad: f64,
    ) -> Option<[f64; 3]> {
        let (pos_after, heading_after) = self.closed.pose()?;
        self.closed_sequence.transform(
            before_m,
            heading_after - heading_before_rad,
            [pos_after[0] - before_m[0], pos_after[1] - before_m[1]],
        );
        Some(pos_after)
    }

    /// Feeds the mean residual (raw feature − map, per channel, over the covered points)
    /// of the closed-loop sequence laid on the map by `placement` to the walk offset.
    fn observe_walk_offset(&mut self, placement: Rigid) {
        self.observe_walk_calib(placement);
        let Some(map) = self.levels.first() else {
            return;
        };
        if self.walk_offset.is_none() {
            return;
        }
        let (mut sum_ut, mut n) = ([0.0; 2], 0usize);
        for q in self.closed_sequence.iter() {
            let p = placement.apply(q.position_m);
            if let Some(s) = map.sample(p[0], p[1]) {
                sum_ut[0] += q.feature_ut[0] - f64::from(s.value[0]);
                sum_ut[1] += q.feature_ut[1] - f64::from(s.value[1]);
                n += 1;
            }
        }
        if n < MIN_OFFSET_POINTS {
            return;
        }
        let mean_ut = [sum_ut[0] / n as f64, sum_ut[1] / n as f64];
        if let Some(w) = self.walk_offset.as_mut() {
            w.observe(mean_ut, self.config.integration.walk_offset_obs_sigma_ut);
        }
    }

    /// The tracked walk offset `[m_h, m_v]`, µT, or `None` when it is not tracked
    /// ([`IntegrationConfig::walk_offset_sigma_ut`] 0).
    pub fn walk_offset_ut(&self) -> Option<[f64; 2]> {
        self.walk_offset.map(|w| w.value_ut)
    }

    /// The offset subtracted from the closed loop's features now, µT: the tracked one
    /// through its dead zone ([`IntegrationConfig::walk_offset_dead_zone_sigmas`]).
    pub fn applied_walk_offset_ut(&self) -> Option<[f64; 2]> {
        let k = self.config.integration.walk_offset_dead_zone_sigmas;
        self.walk_offset.map(|w| w.applied_ut(k))
    }

    /// [`IntegrationConfig::walk_calib_sigma_ut`]: records a closed-loop magnetometer
    /// output with the attitude it was computed with.
    fn record_walk_calib(&mut self, out: &MagOutput) {
        let (Some(c), Some(ins)) = (self.walk_calib.as_mut(), self.closed.ins()) else {
            return;
        };
        let (roll, pitch) = ins.roll_pitch_rad();
        c.record(out, roll, pitch, &self.config.integration);
    }

    /// [`IntegrationConfig::walk_calib_sigma_ut`]: an accepted closed-loop match laid the
    /// sequence on the map by `placement`; the updated bias goes to the closed loop's PDR.
    /// Not while the heading is suspect (after an IMU gap or clipping): the matches then
    /// may fit a wrongly turned track, and the attitude itself may be off.
    fn observe_walk_calib(&mut self, placement: Rigid) {
        if self.heading_suspect {
            return;
        }
        let (Some(c), Some(map)) = (self.walk_calib.as_mut(), self.levels.first()) else {
            return;
        };
        let ic = &self.config.integration;
        let spacing_m = self.config.sequence.spacing_m;
        if let Some(b) = c.observe(&self.closed_sequence, placement, map, ic, spacing_m) {
            let base = self.config.pdr.mag_bias_ut;
            self.closed
                .set_mag_bias([base[0] + b[0], base[1] + b[1], base[2] + b[2]]);
        }
    }

    /// The walk hard-iron bias estimate `[b_x, b_y, b_z]`, µT (body frame), and the part
    /// applied to the closed loop now; `None` when off
    /// ([`IntegrationConfig::walk_calib_sigma_ut`] 0).
    pub fn walk_calib_ut(&self) -> Option<([f64; 3], [f64; 3])> {
        self.walk_calib
            .as_ref()
            .map(|c| (c.estimate_ut(), c.applied_ut()))
    }

    /// Accepted closed-loop matches that updated the walk hard-iron bias, and those its
    /// gate left out ([`IntegrationConfig::walk_calib_gate_chi2`]).
    pub fn walk_calib_observations(&self) -> (u64, u64) {
        self.walk_calib
            .as_ref()
            .map_or((0, 0), |c| (c.observations(), c.gated()))
    }

    fn closed_loop_mag(&mut self, out: &MagOutput) -> Result<(), FusionError> {
        // The full state (`Pdr::state`) is needed only when a match is due; every other
        // sample only needs to know that the sequence would take its covariance.
        let Some(cov_finite) = position_covariance_finite(&self.closed) else {
            return Ok(());
        };
        let p = [out.pos_n_m[0], out.pos_n_m[1]];
        if let Some(q) = self.last_closed_xy {
            let step_m = (p[0] - q[0]).hypot(p[1] - q[1]);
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
                suspect_span_deg(&ic, self.suspect_turn_var_rad2)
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
            // A poor-fit consensus is a run of agreeing matches as the gate recovery's is.
            let recovered = !passed
                && !reacquired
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
                self.gated_corrections.clear();
                self.gate_growth_run.clear();
                self.vote_pending.clear();
                self.vote_gated.clear();
                self.walked_since_match_m = 0.0;
                self.coverage_target_m = None;
                self.attempts_since_match = 0;
                self.reacquire_run = 0;
                self.reacquire_pending.clear();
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
                self.gated_corrections.clear();
                self.gate_growth_run.clear();
                self.vote_pending.clear();
                self.vote_gated.clear();
                self.walked_since_match_m = 0.0;
                self.coverage_target_m = None;
                self.attempts_since_match = 0;
                self.reacquire_run = 0;
                self.reacquire_pending.clear();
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

    fn open_loop_mag(&mut self, out: &MagOutput) -> Result<(), FusionError> {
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
enum OpenGate {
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
    fn gate(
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

/// Fewest covered points of a sequence whose mean residual updates the walk offset.
const MIN_OFFSET_POINTS: usize = 10;

/// The walk offset of [`IntegrationConfig::walk_offset_sigma_ut`]: one scalar Kalman
/// filter per channel; a channel with no prior stays at zero.
#[derive(Debug, Clone, Copy, PartialEq)]
struct WalkOffset {
    /// Estimate `[b_h, b_v]`, µT.
    value_ut: [f64; 2],
    /// Its variance per channel, µT².
    var_ut2: [f64; 2],
    /// Which channels are tracked.
    on: [bool; 2],
}

impl WalkOffset {
    /// Zero with the prior `sigma_ut` per channel; `None` when neither is positive (off).
    fn new(sigma_ut: [f64; 2]) -> Option<Self> {
        let on = sigma_ut.map(|s| s > 0.0 && s.is_finite());
        (on[0] || on[1]).then_some(Self {
            value_ut: [0.0; 2],
            var_ut2: [0, 1].map(|c| {
                if on[c] {
                    sigma_ut[c] * sigma_ut[c]
                } else {
                    0.0
                }
            }),
            on,
        })
    }

    /// The random walk over `walked_m` metres at `rw_ut_sqrt_m` µT/√m.
    fn walk(&mut self, walked_m: f64, rw_ut_sqrt_m: f64) {
        let q = rw_ut_sqrt_m * rw_ut_sqrt_m * walked_m;
        if q.is_finite() && q > 0.0 {
            for c in 0..2 {
                if self.on[c] {
                    self.var_ut2[c] += q;
                }
            }
        }
    }

    /// The estimate shrunk towards zero by `dead_zone_sigmas` of its standard deviation
    /// per channel (zero within them).
    fn applied_ut(&self, dead_zone_sigmas: f64) -> [f64; 2] {
        let k = dead_zone_sigmas.max(0.0);
        [0, 1].map(|c| {
            let b = self.value_ut[c];
            let zone = k * self.var_ut2[c].max(0.0).sqrt();
            b.signum() * (b.abs() - zone).max(0.0)
        })
    }

    /// One observation `mean_ut` with standard deviation `sigma_ut` per channel.
    fn observe(&mut self, mean_ut: [f64; 2], sigma_ut: f64) {
        let r = sigma_ut * sigma_ut;
        if !(mean_ut.iter().all(|v| v.is_finite()) && r > 0.0 && r.is_finite()) {
            return;
        }
        for (c, y) in mean_ut.into_iter().enumerate() {
            if self.on[c] {
                let k = self.var_ut2[c] / (self.var_ut2[c] + r);
                self.value_ut[c] += k * (y - self.value_ut[c]);
                self.var_ut2[c] *= 1.0 - k;
            }
        }
    }
}

/// A re-acquisition hypothesis: the track turned by `turn_rad` about `centre_m`, then
/// shifted by `shift_m` (zero but for a reach-back, [`IntegrationConfig::reach_back_after`]).
#[derive(Debug, Clone, Copy, PartialEq)]
struct Hypothesis {
    turn_rad: f64,
    centre_m: [f64; 2],
    shift_m: [f64; 2],
}

impl Hypothesis {
    /// The turn and shift as a rigid transform (eq. 18).
    fn rigid(&self) -> Rigid {
        Rigid::about(
            [self.shift_m[0], self.shift_m[1], self.turn_rad],
            self.centre_m,
        )
    }
}

/// The axes the hold may use where the local axis is `here`
/// ([`IntegrationConfig::axis_local_radius_m`]): the building's axes `global_rad` that
/// agree with it, else the local axis itself when it is strong; none without a local
/// axis.
fn local_hold_axes(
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

/// `dᵀ S⁻¹ d` for a symmetric 2 x 2 `s`; infinite when `s` is not positive definite.
fn mahalanobis2(d: [f64; 2], s: [[f64; 2]; 2]) -> f64 {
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
fn agreeing_run(run: &mut Vec<[f64; 2]>, n: usize, correction_m: [f64; 2], agree_m: f64) -> bool {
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
fn corrections_agree<I>(corrections_m: I, agree_m: f64) -> bool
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
fn accepted_before_rejections<I>(accepted_newest_first: I, n: usize, retries: usize) -> bool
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
fn prior_growth_m(ic: &IntegrationConfig, walked_m: f64) -> f64 {
    let grown_m = ic.prior_growth_per_m * walked_m;
    if ic.prior_growth_max_m > 0.0 {
        grown_m.min(ic.prior_growth_max_m)
    } else {
        grown_m
    }
}

/// Whether the re-acquisition search runs on the `run`-th attempt in a row on which it
/// is due ([`IntegrationConfig::reacquire_every`]); `pending`: the previous search found
/// a candidate that waits for confirmation.
fn reacquire_now(ic: &IntegrationConfig, run: usize, pending: bool) -> bool {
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
fn suspect_span_deg(ic: &IntegrationConfig, gap_turn_var_rad2: f64) -> f64 {
    if !(ic.reacquire_gap_sigmas > 0.0) {
        return ic.reacquire_span_deg;
    }
    let wide = ic.reacquire_gap_sigmas * gap_turn_var_rad2.max(0.0).sqrt().to_degrees();
    ic.reacquire_span_deg.max(wide).min(180.0)
}

/// Accepted closed-loop matches after a bridged IMU gap before its heading is trusted
/// again (re-acquisition then searches only within the filter's heading sigma).
const SUSPECT_CLEARED_AFTER: usize = 5;

/// A match's R plus the gate's floor `floor_m` on the diagonal.
fn floored_gate_noise(r: [[f64; 2]; 2], floor_m: f64) -> [[f64; 2]; 2] {
    let f = floor_m.powi(2);
    [[r[0][0] + f, r[0][1]], [r[1][0], r[1][1] + f]]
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

/// What an accepted fix does to [`IntegrationConfig::scale_chain_baseline_m`]'s chain.
#[derive(Debug, Clone, Copy, PartialEq)]
enum ChainStep {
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
fn scale_chain_step(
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

/// Whether the horizontal position covariance of [`Pdr::state`] is finite (what a
/// sequence point's covariance must be), mostly without forming the state; `None` before
/// alignment. The state reports `(P + Pᵀ) / 2 + jitter · I`, `jitter = 1e-9 · max(diag, 0)`,
/// of the filter's 3 x 3 position block `P`: finite whenever every entry of `P` is at most
/// 1e300 in magnitude. Beyond that (never in practice) the state itself is checked.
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
fn horizontal(c: &[[f64; 3]; 3]) -> [[f64; 2]; 2] {
    [[c[0][0], c[0][1]], [c[1][0], c[1][1]]]
}

/// Below this closed-loop speed the walking direction is unknown and the coverage update
/// ([`IntegrationConfig::coverage_sigma`]) is isotropic, m/s.
const COVERAGE_MIN_SPEED_M_S: f64 = 0.2;
/// Along-track variance of the coverage update, m² (in effect no information).
const COVERAGE_ALONG_VAR_M2: f64 = 1e4;

#[cfg(test)]
mod tests;

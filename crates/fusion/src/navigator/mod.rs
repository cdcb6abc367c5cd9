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

use ins_pdr::{ImuSample, MagSample, Pdr, PdrInit};
use mag_map::{LocalAxes, MagMap};
use mm_gn::{Match, Matcher, MatcherConfig, Rigid2 as Rigid, Sequence};

use crate::axis_hold::AxisHold;
use crate::walk_calib::WalkCalib;
use crate::FusionError;

mod aids;
mod clock;
mod closed_loop;
mod config;
mod defaults;
mod fault_check;
mod field;
mod matching;
mod nav_map;
mod open_loop;
mod reacquire;
mod report;

use clock::StreamClock;
use closed_loop::ScaleAnchor;
pub use config::{AxisHoldCount, IntegrationConfig, NavigatorConfig};
use fault_check::FaultCheck;
use field::WalkOffset;
pub(crate) use matching::psd_part;
pub use nav_map::NavMap;
use open_loop::OpenLoop;
use reacquire::Hypothesis;
pub use report::{
    AidReport, InputReport, MatchEvent, NavInput, NavOutput, Solution, CLOCK_JUMP_BACK_S,
    REPORTED_GAP_S,
};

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
    /// [`AidReport::locked_window_attempts`].
    locked_window_attempts: u64,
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
    /// [`IntegrationConfig::reacquire_mag_gap_sigmas`]: whether a gap whose turn the
    /// magnetometer did not read, or a clipped gyro, made the heading suspect since it
    /// became so.
    suspect_turn_unread: bool,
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
            rebuilt.survey_repeatability = nav_map.survey_repeatability;
            return Self::on(&rebuilt, config, init);
        }
        let levels = Arc::clone(&nav_map.levels);
        let ins = Pdr::new(config.ins_pdr_config(), init)?;
        let closed = Pdr::new(config.closed_loop_pdr_config(), init)?;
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
        let repeats = match (ic.poor_fit_min_repeatability, nav_map.survey_repeatability) {
            (Some(min), Some(r)) => r >= min,
            _ => true,
        };
        let lenient_matcher = if ic.poor_fit_consensus > 0 && repeats {
            Some(Matcher::new(MatcherConfig {
                min_explained_fraction: ic.poor_fit_min_explained,
                estimate_offset: config.matcher.estimate_offset || ic.poor_fit_offset,
                min_covered_fraction: ic
                    .poor_fit_min_covered
                    .unwrap_or(config.matcher.min_covered_fraction),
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
        // The locked window ([`IntegrationConfig::locked_window_m`]) is the closed loop
        // sequence's history.
        let closed_sequence = match config.integration.locked_window_m {
            Some(len) if len > config.sequence.window_length_m => {
                Sequence::with_history(config.sequence, len)?
            }
            _ => Sequence::new(config.sequence)?,
        };
        Ok(Self {
            closed_sequence,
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
            locked_window_attempts: 0,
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
            suspect_turn_unread: false,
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
        self.forget_match_runs();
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
        self.output_offset_m = [0.0; 2];
        self.locked_triggers = 0;
        self.off_cover_run = 0;
        self.coverage_run = 0;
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

    /// Forgets the runs that count towards the next fix (gated corrections and their
    /// growth, the refused vote, the re-acquisition's run and candidates, the attempts
    /// since the last match and the coverage target): after an accepted fix, an undone
    /// one and a pose reset.
    fn forget_match_runs(&mut self) {
        self.gated_corrections.clear();
        self.gate_growth_run.clear();
        self.vote_pending.clear();
        self.vote_gated.clear();
        self.attempts_since_match = 0;
        self.reacquire_run = 0;
        self.reacquire_pending.clear();
        self.coverage_target_m = None;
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
                let mag_turns_before = self.closed.gap_mag_turns();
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
                    let bridged = self.closed.gaps_bridged() > bridged_before;
                    let turn_sigma_rad = if bridged {
                        self.closed.last_gap_turn_sigma_rad()
                    } else {
                        self.config.pdr.gap_turn_rate_sigma_rad_s * gap_s
                    };
                    if !(bridged && self.closed.gap_mag_turns() > mag_turns_before) {
                        self.suspect_turn_unread = true;
                    }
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
}

#[cfg(test)]
mod tests;

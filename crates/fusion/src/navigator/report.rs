//! What goes into the navigator and what comes out: [`NavInput`], [`NavOutput`],
//! [`Solution`], [`MatchEvent`], and the counts of [`AidReport`] and [`InputReport`] (with
//! the thresholds the latter counts by, [`CLOCK_JUMP_BACK_S`] and [`REPORTED_GAP_S`]).

use ins_pdr::{ImuSample, MagSample};
use mm_gn::{Match, RejectReason};
use serde::{Deserialize, Serialize};

#[cfg(doc)]
use super::IntegrationConfig;

/// One input sample, in time order.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum NavInput {
    /// Paired gyro and accelerometer.
    Imu(ImuSample),
    /// Magnetometer (calibrated or not: the PDR config's hard-iron bias is removed).
    Mag(MagSample),
}

impl NavInput {
    /// Time of the sample, seconds.
    pub fn t_s(&self) -> f64 {
        match self {
            NavInput::Imu(s) => s.t_s,
            NavInput::Mag(s) => s.t_s,
        }
    }
}

/// Which solution a match belongs to.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Solution {
    /// INS alone.
    Ins,
    /// Open-loop matching.
    Mm,
    /// Closed-loop INS/MM.
    MmIns,
}

/// What became of one attempted match.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct MatchEvent {
    /// Time of the newest sequence point, seconds.
    pub t_s: f64,
    /// Solution whose sequence was matched (`Mm` or `MmIns`).
    pub solution: Solution,
    /// Matched position of the newest point, metres.
    pub position_m: [f64; 2],
    /// Where the solution had the newest point before the match, metres.
    pub predicted_m: [f64; 2],
    /// Whether the match was used.
    pub accepted: bool,
    /// The matcher's rejection, if any.
    pub reject: Option<RejectReason>,
    /// Rejected by the EKF gate (closed loop) or the placement gate (open loop, see
    /// [`IntegrationConfig::open_loop_gate`]; there also a match the matcher refused
    /// only for its jump, `reject` then `JumpTooLarge`) although the matcher accepted it.
    pub gated: bool,
    /// Accepted by the gate recovery: it failed the gate, but it and the gated matches
    /// before it agreed on the correction (closed loop) or on the placement (open loop).
    #[serde(default)]
    pub recovered: bool,
    /// Gauss-Newton iterations.
    pub iterations: usize,
    /// RMS residual, µT.
    pub rms_residual_ut: f64,
}

impl MatchEvent {
    /// The attempt of `solution` that ended in `m`, not (yet) used: accepted, gated and
    /// recovered are set by the loop that decides.
    pub(super) fn attempt(t_s: f64, solution: Solution, m: &Match, predicted_m: [f64; 2]) -> Self {
        Self {
            t_s,
            solution,
            position_m: m.position_m,
            predicted_m,
            accepted: false,
            reject: match m.verdict {
                mm_gn::Verdict::Accepted => None,
                mm_gn::Verdict::Rejected(r) => Some(r),
            },
            gated: false,
            recovered: false,
            iterations: m.iterations,
            rms_residual_ut: m.rms_residual_ut,
        }
    }
}

/// A sample more than this before the previous accepted one of its stream means the
/// clock jumped back (a reset or resynchronisation), seconds: the stream continues one
/// sample interval after the previous time instead of losing every sample until the
/// clock catches up. Smaller steps back are skipped as out of order.
pub const CLOCK_JUMP_BACK_S: f64 = 1.0;

/// Intervals between two accepted samples of one stream longer than this are counted as
/// gaps in [`InputReport`], seconds.
pub const REPORTED_GAP_S: f64 = 0.5;

/// How often the closed loop used each aid beyond the paper's matches.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(default)]
pub struct AidReport {
    /// Position updates of the walkable-area constraint
    /// ([`IntegrationConfig::coverage_sigma`]).
    pub coverage_updates: u64,
    /// Heading updates of the axis hold ([`IntegrationConfig::axis_hold_sigma_deg`]).
    pub axis_hold_updates: u64,
    /// Re-acquisition searches.
    pub reacquire_searches: u64,
    /// Attempts with the tracking matcher
    /// ([`IntegrationConfig::tracking_after_accepted`]).
    pub tracking_attempts: u64,
    /// Closed-loop attempts that matched the longer window
    /// ([`IntegrationConfig::locked_window_m`]).
    pub locked_window_attempts: u64,
    /// Field updates while tracking ([`IntegrationConfig::field_sigma_ut`]).
    pub field_updates: u64,
    /// Closed-loop triggers without a match attempt while field-locked
    /// ([`IntegrationConfig::field_match_every`]).
    pub field_skipped_attempts: u64,
    /// Reach-back searches ([`IntegrationConfig::reach_back_after`]).
    pub reach_back_searches: u64,
    /// Confirmed reach-backs that reset the closed loop's pose.
    pub reach_back_fixes: u64,
    /// Times the closed loop's PDR entered its virtual upright frame (a phone held
    /// steeper than `PdrConfig::upright_frame_pitch_deg`).
    pub upright_frame_switches: u64,
    /// Times the closed loop's PDR turned its walking axis by a multiple of 90° about
    /// the phone's z (`PdrConfig::axis_turn`: a phone held in landscape or upside down).
    pub axis_turns: u64,
}

/// What the navigator saw of its input and what it skipped. A sample with a NaN or
/// infinite time or value, or whose time is not after the previous accepted sample of
/// its stream (duplicated or reversed), is skipped and counted; the run goes on. Gaps
/// are counted, not skipped; backward clock jumps are counted and re-based.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct InputReport {
    /// IMU samples given.
    pub imu_samples: u64,
    /// Magnetometer samples given.
    pub mag_samples: u64,
    /// IMU samples skipped: NaN or infinite time, gyro or accelerometer value.
    pub imu_non_finite: u64,
    /// IMU samples skipped: time not after the previous accepted IMU sample.
    pub imu_time_not_increasing: u64,
    /// Magnetometer samples skipped: NaN or infinite time or value.
    pub mag_non_finite: u64,
    /// Magnetometer samples skipped: time not after the previous accepted one.
    pub mag_time_not_increasing: u64,
    /// IMU intervals longer than [`REPORTED_GAP_S`].
    pub imu_gaps: u64,
    /// Longest IMU interval, seconds.
    pub longest_imu_gap_s: f64,
    /// Magnetometer intervals longer than [`REPORTED_GAP_S`].
    pub mag_gaps: u64,
    /// Longest magnetometer interval, seconds.
    pub longest_mag_gap_s: f64,
    /// Backward IMU clock jumps (more than [`CLOCK_JUMP_BACK_S`]): the stream's later
    /// times are shifted to continue from the last one.
    pub imu_clock_jumps_back: u64,
    /// Backward magnetometer clock jumps.
    pub mag_clock_jumps_back: u64,
    /// IMU samples in runs of a gyro axis repeating exactly the same large rate (the
    /// closed loop's PDR flags them: `PdrConfig::clip_min_gyro_rad_s` for
    /// `PdrConfig::clip_run` samples; the run's first samples count too): a clipped gyro.
    /// The samples are used (the clipped rate is the best there is), but the turn is
    /// under-measured, so the closed loop's heading is treated as suspect (as after an
    /// IMU gap) until matches confirm it.
    pub gyro_clipped_samples: u64,
}

impl InputReport {
    /// Samples skipped, both streams.
    pub fn skipped(&self) -> u64 {
        self.imu_non_finite
            + self.imu_time_not_increasing
            + self.mag_non_finite
            + self.mag_time_not_increasing
    }

    /// One line: what was seen, skipped and which gaps there were.
    pub fn summary(&self) -> String {
        format!(
            "IMU {} samples ({} non-finite, {} out of time order skipped; {} gaps > {} s, \
             longest {:.2} s; {} clock jumps back; {} clipped gyro), magnetometer {} samples \
             ({} non-finite, {} out of time order skipped; {} gaps, longest {:.2} s; {} clock \
             jumps back)",
            self.imu_samples,
            self.imu_non_finite,
            self.imu_time_not_increasing,
            self.imu_gaps,
            REPORTED_GAP_S,
            self.longest_imu_gap_s,
            self.imu_clock_jumps_back,
            self.gyro_clipped_samples,
            self.mag_samples,
            self.mag_non_finite,
            self.mag_time_not_increasing,
            self.mag_gaps,
            self.longest_mag_gap_s,
            self.mag_clock_jumps_back
        )
    }
}

/// The three solutions at one IMU epoch.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct NavOutput {
    /// Time, seconds.
    pub t_s: f64,
    /// INS-only position, metres.
    pub ins_m: [f64; 2],
    /// Open-loop matched position, metres (equals `ins_m` before the first accepted match).
    pub mm_m: [f64; 2],
    /// Closed-loop position, metres: the filter's, plus
    /// [`IntegrationConfig::output_fix_share`] of the last fix's remaining correction.
    pub mm_ins_m: [f64; 2],
    /// Closed-loop heading, rad (ENU, counter-clockwise from east).
    pub heading_rad: f64,
    /// Whether a match was accepted into the closed loop at this epoch.
    pub matched: bool,
}

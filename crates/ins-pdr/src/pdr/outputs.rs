//! What a [`Pdr`] gives back: the start ([`PdrInit`]), the per-sample outputs, the
//! records of its stands, [`chi2_99`], and the read accessors of its state and counters.

use nalgebra::Matrix3;
use serde::{Deserialize, Serialize};

use crate::attitude::heading_jacobian;
use crate::ekf::{ErrorEkf, ATT, POS};
use crate::mech::Ins;
use crate::types::{ImuSample, MagSample};
use crate::walk_axis::WalkAxis;

use super::covariance::{heading_variance, heading_variance_of};
use super::{Pdr, PdrConfig};

#[cfg(doc)]
use crate::gap_turn::GapMagTurnConfig;

/// Where and how the walk starts.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PdrInit {
    /// Start position, ENU m.
    pub pos_n_m: [f64; 3],
    /// Start heading (of body +y, CCW from east), rad.
    pub heading_rad: f64,
    /// Start roll and pitch, rad; `None` = align from the mean specific force of the
    /// first `align_window_s` seconds (the phone should be still or nearly so).
    pub roll_pitch_rad: Option<[f64; 2]>,
}

/// The navigation state at one IMU epoch.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct NavState {
    /// Time, s.
    pub t_s: f64,
    /// Position, ENU m.
    pub pos_n_m: [f64; 3],
    /// Velocity, ENU m/s.
    pub vel_n_m_s: [f64; 3],
    /// Roll, rad.
    pub roll_rad: f64,
    /// Pitch, rad.
    pub pitch_rad: f64,
    /// Heading of body +y, CCW from east, rad.
    pub heading_rad: f64,
    /// Position covariance, m², as of the last covariance propagation (at most
    /// [`PdrConfig::cov_interval_s`] old).
    pub pos_cov_m2: [[f64; 3]; 3],
    /// Heading variance, rad², as of the last covariance propagation.
    pub heading_var_rad2: f64,
    /// Gyro bias estimate, rad/s.
    pub gyro_bias_rad_s: [f64; 3],
    /// Accelerometer bias estimate, m/s².
    pub accel_bias_m_s2: [f64; 3],
}

/// A step the PDR accepted.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct StepOutput {
    /// Time of the step's acceleration peak, s.
    pub t_s: f64,
    /// Weinberg step length, m.
    pub length_m: f64,
    /// Peak-to-valley amplitude, m/s².
    pub amplitude_m_s2: f64,
    /// Time since the previous accepted step, s (`None` for the first step of a walk).
    pub interval_s: Option<f64>,
    /// Mahalanobis² of the step velocity update that ran at this step (`None` when none
    /// ran: first step of a walk, or mid-stride with `steps_per_update` > 1).
    pub update_mahalanobis2: Option<f64>,
}

/// A finished static interval.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct StaticInterval {
    /// First static epoch, s.
    pub start_s: f64,
    /// First non-static epoch after it, s.
    pub end_s: f64,
}

/// What [`Pdr::push_imu`] emits at each IMU epoch after alignment.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ImuOutput {
    /// The state after all updates of this epoch.
    pub state: NavState,
    /// Whether the epoch is static.
    pub is_static: bool,
    /// A step accepted at this epoch.
    pub step: Option<StepOutput>,
    /// A static interval that ended at this epoch.
    pub static_interval: Option<StaticInterval>,
}

/// What [`Pdr::push_mag`] emits for a magnetometer sample.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct MagOutput {
    /// Time, s.
    pub t_s: f64,
    /// Hard-iron-corrected field, µT, body frame.
    pub field_b_ut: [f64; 3],
    /// Feature `[m_h, m_v]`, µT (eq. 10).
    pub feature_ut: [f64; 2],
    /// INS position at the sample's instant, ENU m.
    pub pos_n_m: [f64; 3],
    /// Heading at the sample's instant, rad.
    pub heading_rad: f64,
}

/// One sample of either kind, for [`Pdr::push`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum Sample {
    /// Paired gyro and accelerometer.
    Imu(ImuSample),
    /// Magnetometer.
    Mag(MagSample),
}

/// What [`Pdr::push`] emits (both variants are plain `Copy` data, no allocation).
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum Output {
    /// From an IMU sample.
    Imu(ImuOutput),
    /// From a magnetometer sample.
    Mag(MagOutput),
}

/// χ² thresholds at 99 % for 1, 2 and 3 degrees of freedom: a gate for
/// [`Pdr::position_mahalanobis2_2d`] and friends. `None` for other dof.
pub fn chi2_99(dof: usize) -> Option<f64> {
    match dof {
        1 => Some(6.635),
        2 => Some(9.210),
        3 => Some(11.345),
        _ => None,
    }
}

/// A stand measured by [`PdrConfig::stand_mag`] ([`Pdr::stand_mag_corrections`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StandMagCorrection {
    /// The first accepted step after the stand, s.
    pub t_s: f64,
    /// Time since the last accepted step before it, s.
    pub stand_s: f64,
    /// The field direction's change over the stand, rad.
    pub field_change_rad: f64,
    /// The change of the field's horizontal magnitude or vertical component, µT.
    pub field_change_ut: f64,
    /// The heading turn applied, rad (0 when the change or the field's magnitude change
    /// exceeded its limit).
    pub turn_rad: f64,
}

/// A stand ended by an accepted step ([`Pdr::stand_turns`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StandTurn {
    /// The step that ended it, s.
    pub t_s: f64,
    /// Time since the last accepted step before it, s.
    pub stand_s: f64,
    /// The INS's heading change from [`PdrConfig::stand_turn_window_s`] before that step
    /// to this one, rad (signed, integrated).
    pub turn_rad: f64,
    /// The heading sigma added ([`PdrConfig::stand_turn_sigma_rad`]), rad; 0 if none.
    pub sigma_rad: f64,
}

impl Pdr {
    /// Whether the PDR runs in the virtual upright frame
    /// ([`PdrConfig::upright_frame_pitch_deg`]; decided at the alignment).
    pub fn upright_frame(&self) -> bool {
        self.upright.is_some()
    }

    /// The walking axis's quarter turns `k` ([`PdrConfig::axis_turn`]): the PDR walks
    /// along body +y turned by `k · 90°` CCW about body z (0 = body +y).
    pub fn axis_quarters(&self) -> u8 {
        self.axis_quarters
    }

    /// How many times [`PdrConfig::axis_turn`] turned the walking axis.
    pub fn axis_turns(&self) -> u64 {
        self.axis_turns
    }

    /// The votes of [`PdrConfig::axis_turn`] so far, per quarter relative to the axis of
    /// the moment (index 0: kept).
    pub fn axis_votes(&self) -> [u64; 4] {
        self.axis_votes
    }

    /// Every stand measured by [`PdrConfig::stand_mag`] and the turn it made.
    pub fn stand_mag_corrections(&self) -> &[StandMagCorrection] {
        &self.stand_mag_corrections
    }

    /// Every stand of at least [`PdrConfig::stand_turn_min_s`] ended by an accepted step
    /// (whether or not [`PdrConfig::stand_turn_sigma_rad`] is on), in order.
    pub fn stand_turns(&self) -> &[StandTurn] {
        &self.stand_turns
    }

    /// How many times the PDR has entered the virtual upright frame
    /// ([`PdrConfig::upright_frame_pitch_deg`], at the alignment or later).
    pub fn upright_frame_switches(&self) -> u64 {
        self.upright_switches
    }

    /// The virtual frame's rotation `v_virtual = R v_phone` (rows: the virtual axes in
    /// phone coordinates), when [`Pdr::upright_frame`].
    pub fn upright_frame_rotation(&self) -> Option<[[f64; 3]; 3]> {
        self.frame.map(|r| {
            [
                [r[(0, 0)], r[(0, 1)], r[(0, 2)]],
                [r[(1, 0)], r[(1, 1)], r[(1, 2)]],
                [r[(2, 0)], r[(2, 1)], r[(2, 2)]],
            ]
        })
    }

    /// Number of steps accepted and suppressed so far.
    pub fn step_counts(&self) -> (usize, usize) {
        (self.steps_accepted, self.steps_suppressed)
    }

    /// Number of [`Pdr::reset_pose`] calls so far (the start of a walk, re-acquisitions).
    pub fn pose_resets(&self) -> u64 {
        self.pose_resets
    }

    /// Number of IMU gaps (intervals over [`PdrConfig::max_imu_gap_s`]) bridged so far.
    pub fn gaps_bridged(&self) -> usize {
        self.gaps_bridged
    }

    /// Number of bridged gaps whose turn came from the magnetometer
    /// ([`PdrConfig::gap_mag_turn`]).
    pub fn gap_mag_turns(&self) -> usize {
        self.gap_mag_turns
    }

    /// Number of gaps whose turn came from the magnetometer samples after them
    /// ([`GapMagTurnConfig::deferred`]).
    pub fn gap_mag_deferred_turns(&self) -> usize {
        self.gap_mag_deferred_turns
    }

    /// Gaps of the IMU and magnetometer together across which the field was continuous
    /// and whose bridge was undone ([`PdrConfig::gap_field_continuity_ut`]).
    pub fn still_gaps(&self) -> usize {
        self.still_gaps.count
    }

    /// Number of gyro clippings whose missed turn came from the magnetometer
    /// ([`GapMagTurnConfig::clipped_gyro`]).
    pub fn clip_mag_turns(&self) -> usize {
        self.clip_mag_turns
    }

    /// Standard deviation of the turn the last bridged gap may hide after the bridge,
    /// rad: `gap_turn_rate_sigma_rad_s` times the gap, or the magnetometer turn's
    /// sigma where that was used; 0 before any gap.
    pub fn last_gap_turn_sigma_rad(&self) -> f64 {
        self.last_gap_turn_sigma_rad
    }

    /// Number of IMU samples found clipped so far (see [`PdrConfig::clip_run`]).
    pub fn clipped_samples(&self) -> usize {
        self.clipped_samples
    }

    /// Whether the last IMU sample was flagged as a clipped gyro sample: an axis has
    /// repeated the same rate of at least [`PdrConfig::clip_min_gyro_rad_s`] for
    /// [`PdrConfig::clip_run`] samples (while aligning too).
    pub fn gyro_clipped(&self) -> bool {
        self.last_clipped.gyro
    }

    /// The walking-axis estimate (`PdrConfig::walk_axis`; nothing is summed while off).
    pub fn walk_axis(&self) -> &WalkAxis {
        &self.walk_axis
    }

    /// The settings.
    pub fn config(&self) -> &PdrConfig {
        &self.cfg
    }

    /// The mechanization state (`None` before alignment).
    pub fn ins(&self) -> Option<&Ins> {
        self.nav.as_ref().map(|(i, _)| i)
    }

    /// The filter (`None` before alignment).
    pub fn ekf(&self) -> Option<&ErrorEkf> {
        self.nav.as_ref().map(|(_, e)| e)
    }

    /// The current navigation state (`None` before alignment).
    pub fn state(&self) -> Option<NavState> {
        self.nav.as_ref().map(|(ins, ekf)| nav_state(ins, ekf))
    }

    /// The heading variance, rad², with the pending covariance propagation applied
    /// first (as an update would); `None` before alignment. [`NavState::heading_var_rad2`]
    /// of [`Pdr::state`] may lag it by the epochs since the last update.
    pub fn heading_variance_now(&mut self) -> Option<f64> {
        self.nav.as_mut().map(|(ins, ekf)| {
            ekf.flush();
            heading_variance(ins, ekf)
        })
    }

    /// Position covariance, m² (`None` before alignment): [`NavState::pos_cov_m2`]
    /// without the rest of the state.
    pub fn position_covariance(&self) -> Option<[[f64; 3]; 3]> {
        self.nav
            .as_ref()
            .map(|(_, ekf)| position_covariance_of(ekf))
    }

    /// The position covariance of the shadow ([`PdrConfig::heading_noise_shadow`]) as
    /// [`Pdr::position_covariance`] gives the filter's (as of the last propagation);
    /// `None` before alignment or without a shadow.
    pub fn shadow_position_covariance(&self) -> Option<[[f64; 3]; 3]> {
        let (_, ekf) = self.nav.as_ref()?;
        ekf.shadow().map(position_covariance_of_p)
    }

    /// The shadow's heading variance, rad², with the pending propagation applied (as
    /// [`Pdr::heading_variance_now`]); `None` before alignment or without a shadow.
    pub fn shadow_heading_variance(&self) -> Option<f64> {
        let (ins, ekf) = self.nav.as_ref()?;
        let p = ekf.shadow_covariance()?;
        Some(heading_variance_of(&heading_jacobian(&ins.c_nb()), &p))
    }

    /// Position (ENU m) and heading (rad): [`NavState::pos_n_m`] and
    /// [`NavState::heading_rad`] without the rest of the state (`None` before alignment).
    pub fn pose(&self) -> Option<([f64; 3], f64)> {
        self.nav
            .as_ref()
            .map(|(ins, _)| (ins.pos_n_m().into(), ins.heading_rad()))
    }

    /// The horizontal displacement `[east, north]` and the path length integrated from
    /// the velocity since the PDR was made, m: the dead-reckoned motion alone (position
    /// fixes and pose resets move the position, not these), so that the difference
    /// between two instants is what the PDR walked in between.
    pub fn propagated_m(&self) -> [f64; 3] {
        self.propagated_m
    }
}

/// The position block of the filter's covariance as [`NavState::pos_cov_m2`] reports it.
fn position_covariance_of(ekf: &ErrorEkf) -> [[f64; 3]; 3] {
    position_covariance_of_p(ekf.covariance())
}

/// [`position_covariance_of`] of a covariance.
fn position_covariance_of_p(p: &crate::ekf::StateCov) -> [[f64; 3]; 3] {
    let pp: Matrix3<f64> = p.fixed_view::<3, 3>(POS.start, POS.start).into_owned();
    // Reported symmetric and with a relative 1e-9 diagonal jitter, so that a nearly
    // singular block (position error almost all along-track) is PSD after round-off.
    let jitter = 1e-9 * pp.diagonal().max().max(0.0);
    let pp = 0.5 * (pp + pp.transpose()) + Matrix3::identity() * jitter;
    [
        [pp[(0, 0)], pp[(0, 1)], pp[(0, 2)]],
        [pp[(1, 0)], pp[(1, 1)], pp[(1, 2)]],
        [pp[(2, 0)], pp[(2, 1)], pp[(2, 2)]],
    ]
}

pub(super) fn nav_state(ins: &Ins, ekf: &ErrorEkf) -> NavState {
    let p = ekf.covariance();
    let c = ins.c_nb();
    let h = heading_jacobian(&c);
    let patt: Matrix3<f64> = p.fixed_view::<3, 3>(ATT.start, ATT.start).into_owned();
    let (roll, pitch) = ins.roll_pitch_rad();
    NavState {
        t_s: ins.t_s(),
        pos_n_m: ins.pos_n_m().into(),
        vel_n_m_s: ins.vel_n_m_s().into(),
        roll_rad: roll,
        pitch_rad: pitch,
        heading_rad: ins.heading_rad(),
        pos_cov_m2: position_covariance_of(ekf),
        heading_var_rad2: (h * patt * h.transpose())[(0, 0)],
        gyro_bias_rad_s: ins.bias_gyro_rad_s().into(),
        accel_bias_m_s2: ins.bias_accel_m_s2().into(),
    }
}

//! [`Pdr`]: the INS-based PDR over a sample stream (the paper's Figure 1, left half).
//!
//! Per IMU sample: mechanization (eq. 1) → EKF predict → static? ZUPT (eq. 5) + ZARU
//! heading hold (eq. 6) : step? step-velocity update (eqs. 7-9; by default once per
//! stride of two steps, see [`PdrConfig::steps_per_update`]). Per magnetometer sample:
//! the feature `[m_h, m_v]` (eq. 10) at the current roll and pitch, with the INS position
//! at that instant. External position fixes (magnetic matching, eqs. 25-27) come in
//! through [`Pdr::update_position_2d`] / [`Pdr::update_position_3d`], with
//! [`Pdr::position_mahalanobis2_2d`] and [`chi2_99`] as the gate.
//!
//! Input: IMU samples at 50-200 Hz with jittery intervals (each epoch integrates its own
//! `Δt`); pair separate gyro/accel streams first with [`crate::pair_imu`] /
//! [`crate::ImuPairer`]. Gaps longer than [`PdrConfig::max_imu_gap_s`] are bridged at
//! constant horizontal velocity with grown variances (not integrated). Magnetometer
//! samples are interleaved in time order.

// The parts of `Pdr` by role; each file's `//!` line says what it holds.
mod clipping; // clipped samples: runs, episodes, the repair at an episode's end
mod config; // `PdrConfig`, its defaults, `UprightFrameMode`
mod covariance; // the covariance edits and reads the parts share
mod fixes; // position and heading fixes, `reset_pose`, the step-length scale
mod frames; // the upright frame and the walking axis's frame
mod gaps; // IMU gaps: the bridge and its undo (`StillGaps`)
mod outputs; // the output types, `chi2_99`, the read accessors
mod push; // `push_imu` and `push_mag`, the gravity tracker
mod stands; // static run, turn ZUPT, no-step update, stand holds, bias and turns
mod steps; // steps, strides and the step velocity update
#[cfg(test)]
mod tests;
mod validate; // `PdrConfig::validate`

pub use config::{PdrConfig, UprightFrameMode};
pub use frames::{quarter_turn, UPRIGHT_FRAME};
pub use outputs::{
    chi2_99, ImuOutput, MagOutput, NavState, Output, PdrInit, Sample, StandMagCorrection,
    StandTurn, StaticInterval, StepOutput,
};
pub use steps::StepSigmaSample;

use nalgebra::{Matrix3, Vector3};

use crate::detect::{StaticDetector, StepDetector};
use crate::ekf::ErrorEkf;
use crate::error::{check_finite, Result};
use crate::gait_axis::GaitAxis;
use crate::gap_turn::{DeferredTurn, GapMagTurn};
use crate::mech::Ins;
use crate::stand_mag::StandMag;
use crate::updates::StepVelocityAccumulator;
use crate::walk_axis::WalkAxis;

use clipping::{ClipEpisode, ClipWatch, Clipped};
use fixes::ScaleAdapt;
use frames::AxisCollect;
use gaps::StillGaps;
use push::Aligning;
use stands::{Stand, StandBias, StandHold, StaticRun};
use steps::{StepSigmaAdapt, StepSigmaWalk};

/// The INS-based PDR: an [`Ins`], an [`ErrorEkf`], a [`StaticDetector`] and a
/// [`StepDetector`] run over time-ordered samples. Allocation-free per sample.
#[derive(Debug, Clone)]
pub struct Pdr {
    cfg: PdrConfig,
    init: PdrInit,
    aligning: Option<Aligning>,
    nav: Option<(Ins, ErrorEkf)>,
    static_det: StaticDetector,
    step_det: StepDetector,
    static_run: Option<StaticRun>,
    last_step_peak_s: Option<f64>,
    /// INS velocity over the current step, in the step-constraint frame.
    step_acc: StepVelocityAccumulator,
    /// Walking direction relative to the phone (`PdrConfig::walk_axis`).
    walk_axis: WalkAxis,
    /// The gait's lead vectors (`PdrConfig::axis_turn`).
    gait: GaitAxis,
    /// Steps, summed length (m) and summed interval (s) of the current stride.
    stride: (usize, f64, f64),
    suppress: Vec<(f64, f64)>,
    step_updates: bool,
    steps_accepted: usize,
    steps_suppressed: usize,
    /// IMU gaps bridged (intervals over `max_imu_gap_s`).
    gaps_bridged: usize,
    /// Recent field directions for the turn across a gap (`PdrConfig::gap_mag_turn`).
    gap_mag: GapMagTurn,
    /// Gaps whose turn came from the magnetometer.
    gap_mag_turns: usize,
    /// Field directions of the current stand (`PdrConfig::stand_mag`).
    stand_mag: StandMag,
    /// The corrections `stand_mag` made.
    stand_mag_corrections: Vec<StandMagCorrection>,
    /// A gap's turn still to be read after it (`GapMagTurnConfig::deferred`).
    gap_mag_deferred: Option<DeferredTurn>,
    /// Deferred turns applied.
    gap_mag_deferred_turns: usize,
    /// [`PdrConfig::gap_field_continuity_ut`]: the gaps' ends seen and the gaps found
    /// still.
    still_gaps: StillGaps,
    /// The last IMU sample's specific force (virtual frame), m/s².
    last_accel_m_s2: [f64; 3],
    /// The gyro clipping in progress for `GapMagTurnConfig::clipped_gyro`: its first
    /// clipped sample, s, and `propagated_m[2]` then.
    clip_mag_from: Option<(f64, f64)>,
    /// Gyro clippings whose missed turn came from the magnetometer.
    clip_mag_turns: usize,
    /// Standard deviation of the turn the last bridged gap may hide, rad
    /// ([`Pdr::last_gap_turn_sigma_rad`]).
    last_gap_turn_sigma_rad: f64,
    clip_watch: ClipWatch,
    /// Which sensors of the last IMU sample were flagged clipped.
    last_clipped: Clipped,
    accel_clip: Option<ClipEpisode>,
    gyro_clip: Option<ClipEpisode>,
    /// Whether the stride in progress has clipped samples.
    stride_clipped: bool,
    /// Speed of the last step velocity update, m/s, while walking (`None` once the
    /// walker stands).
    last_step_speed_m_s: Option<f64>,
    /// IMU samples found clipped (accelerometer or gyro).
    clipped_samples: usize,
    last_imu_t_s: Option<f64>,
    /// Last static epoch or accepted step peak, s.
    last_constraint_s: f64,
    /// Last no-step pseudo-measurement, s.
    last_no_step_update_s: f64,
    /// Last turn-on-the-spot ZUPT (`PdrConfig::turn_zupt_threshold`), s.
    last_turn_zupt_s: f64,
    /// End of the last bridged IMU gap, s: the turn ZUPT waits `turn_zupt_after_s` from
    /// it as from a step (the static detector's window restarts at the gap, and a
    /// window of a few samples has almost no spread).
    last_gap_end_s: f64,
    /// Scale on the step-velocity speed (see `PdrConfig::step_scale_gain`).
    step_scale: f64,
    /// The adaptive scale gain's state (`PdrConfig::step_scale_adapt_block_m`).
    scale_adapt: ScaleAdapt,
    /// The adaptive step sigmas' state (`PdrConfig::step_sigma_adapt_strides`).
    step_sigma_adapt: StepSigmaAdapt,
    /// The same samples summed over the whole walk, not restarted by a pose reset
    /// ([`Pdr::step_sigma_ratio_sums`]).
    step_sigma_walk: StepSigmaWalk,

    /// [`Pdr::reset_pose`] calls so far.
    pose_resets: u64,
    /// Horizontal distance travelled since the last position fix, m.
    dist_since_fix_m: f64,
    /// Horizontal distance travelled since the last covariance propagation, m.
    dist_since_flush_m: f64,
    /// Horizontal displacement and path length integrated from the velocity since the
    /// start (position fixes and pose resets excluded), m ([`Pdr::propagated_m`]).
    propagated_m: [f64; 3],
    /// Heading change integrated since the last covariance propagation, rad (absolute).
    turn_since_flush_rad: f64,
    /// Gravity direction tracker (always running).
    gravity: Aligning,
    /// The stand in progress, for the magnetic heading hold.
    stand: Option<Stand>,
    /// Sums of the stand without steps in progress, for the stand bias update.
    stand_bias: Option<StandBias>,
    /// Last accepted step, s (any walk).
    last_step_any_s: f64,
    /// The INS's heading change integrated since the start, rad (signed, unwrapped).
    cum_turn_rad: f64,
    /// `(t, cum_turn_rad)` at the accepted steps of the last `stand_turn_window_s` (and
    /// the one before).
    step_turns: std::collections::VecDeque<(f64, f64)>,
    /// Every stand ended by a step ([`Pdr::stand_turns`]).
    stand_turns: Vec<StandTurn>,
    /// A stand turn's sigma (rad) waiting for its stride updates
    /// ([`PdrConfig::stand_turn_delay_strides`]).
    pending_turn: Option<(f64, u32)>,
    /// The stand heading hold in progress.
    stand_hold: Option<StandHold>,
    /// The virtual frame's rotation `v_virtual = R v_phone`: the upright frame's
    /// (`upright`) after the walking axis's (`axis`); `None` = the phone's frame.
    frame: Option<Matrix3<f64>>,
    /// The upright frame's rotation from the walking axis's frame
    /// ([`PdrConfig::upright_frame_pitch_deg`]; `None` = off).
    upright: Option<Matrix3<f64>>,
    /// The walking axis's frame from the phone's ([`PdrConfig::axis_turn`]; `None` = the
    /// phone's), and its quarter turns `k` (virtual +y = body +y turned by `k · 90°`).
    axis: Option<Matrix3<f64>>,
    axis_quarters: u8,
    /// [`Pdr::axis_turns`].
    axis_turns: u64,
    /// Votes so far per quarter ([`Pdr::axis_votes`]).
    axis_votes: [u64; 4],
    /// Whether the heading is still the one given for the walking direction (start or
    /// [`Pdr::reset_pose`]) with no axis vote since.
    axis_heading_given: bool,
    /// The stride in progress is the first of a walk.
    axis_first_stride: bool,
    /// The strides summed for the next vote (from the start or a [`Pdr::reset_pose`],
    /// and from the first stride of a walk unless `axis_turn_once`).
    axis_collect: Option<AxisCollect>,
    /// No votes until the next [`Pdr::reset_pose`] ([`Pdr::hold_axis_votes`]).
    axis_held: bool,
    /// Horizontal position at the start of the stride or at the last reset, if later, m.
    axis_anchor_m: [f64; 2],
    /// Low-passed up-component of the phone's +y and its time (`upright_frame_tau_s`).
    upright_lp: Option<(f64, f64)>,
    /// [`Pdr::upright_frame_switches`].
    upright_switches: u64,
}

impl Pdr {
    /// A PDR with the given settings and start.
    pub fn new(cfg: PdrConfig, init: PdrInit) -> Result<Self> {
        cfg.validate()?;
        check_finite("start position", &init.pos_n_m)?;
        check_finite("start heading", &[init.heading_rad])?;
        let mut step_acc = StepVelocityAccumulator::new(cfg.step_frame);
        step_acc.set_transition(cfg.step_update_transition);
        step_acc.set_transition_biases(cfg.step_update_transition_biases);
        step_acc.set_transition_attitude(cfg.step_update_transition_attitude);
        step_acc.set_transition_second_order(cfg.step_update_transition_second_order);
        let walk_axis = WalkAxis::new(cfg.walk_axis);
        let scale_adapt = ScaleAdapt::new(cfg.step_scale_gain);
        let mut pdr = Self {
            static_det: StaticDetector::new(cfg.static_detector),
            step_det: StepDetector::new(cfg.step),
            cfg,
            init,
            aligning: None,
            nav: None,
            static_run: None,
            last_step_peak_s: None,
            step_acc,
            walk_axis,
            gait: GaitAxis::new(),
            stride: (0, 0.0, 0.0),
            suppress: Vec::new(),
            step_updates: true,
            steps_accepted: 0,
            steps_suppressed: 0,
            gaps_bridged: 0,
            gap_mag: GapMagTurn::default(),
            stand_mag: StandMag::default(),
            stand_mag_corrections: Vec::new(),
            gap_mag_turns: 0,
            gap_mag_deferred: None,
            gap_mag_deferred_turns: 0,
            still_gaps: StillGaps::default(),
            last_accel_m_s2: [f64::NAN; 3],
            clip_mag_from: None,
            clip_mag_turns: 0,
            last_gap_turn_sigma_rad: 0.0,
            clip_watch: ClipWatch::default(),
            last_clipped: Clipped::default(),
            accel_clip: None,
            gyro_clip: None,
            stride_clipped: false,
            last_step_speed_m_s: None,
            clipped_samples: 0,
            last_imu_t_s: None,
            last_constraint_s: f64::NEG_INFINITY,
            last_no_step_update_s: f64::NEG_INFINITY,
            last_turn_zupt_s: f64::NEG_INFINITY,
            last_gap_end_s: f64::NEG_INFINITY,
            step_scale: 1.0,
            scale_adapt,
            step_sigma_adapt: StepSigmaAdapt::default(),
            step_sigma_walk: StepSigmaWalk::default(),

            pose_resets: 0,
            dist_since_fix_m: 0.0,
            dist_since_flush_m: 0.0,
            propagated_m: [0.0; 3],
            turn_since_flush_rad: 0.0,
            gravity: Aligning {
                g_b: Vector3::zeros(),
                t0_s: f64::NAN,
                t_last_s: f64::NAN,
                n: 0,
            },
            stand: None,
            stand_hold: None,
            stand_bias: None,
            last_step_any_s: f64::NEG_INFINITY,
            cum_turn_rad: 0.0,
            step_turns: std::collections::VecDeque::new(),
            stand_turns: Vec::new(),
            pending_turn: None,
            frame: None,
            upright: None,
            axis: None,
            axis_quarters: 0,
            axis_turns: 0,
            axis_votes: [0; 4],
            axis_heading_given: true,
            axis_first_stride: false,
            axis_collect: Some(AxisCollect::default()),
            axis_held: false,
            axis_anchor_m: [init.pos_n_m[0], init.pos_n_m[1]],
            upright_switches: 0,
            upright_lp: None,
        };
        if let Some([r, p]) = init.roll_pitch_rad {
            check_finite("start roll/pitch", &[r, p])?;
            pdr.aligning = None;
        } else {
            pdr.aligning = Some(Aligning {
                g_b: Vector3::zeros(),
                t0_s: f64::NAN,
                t_last_s: f64::NAN,
                n: 0,
            });
        }
        Ok(pdr)
    }
}

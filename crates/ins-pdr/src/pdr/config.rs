//! [`PdrConfig`]: the settings of [`Pdr`], their documented defaults and
//! [`UprightFrameMode`]; the checks are in `validate.rs`.

use serde::{Deserialize, Serialize};

use crate::attitude::STANDARD_GRAVITY_M_S2;
use crate::detect::{StaticConfig, StepConfig};
use crate::ekf::{ImuNoise, InitialSigmas};
use crate::gap_turn::GapMagTurnConfig;
use crate::stand_mag::StandMagConfig;
use crate::updates::{StepFrame, StepVelocitySigmas};
use crate::walk_axis::WalkAxisConfig;

#[cfg(doc)]
use super::{MagOutput, NavState, Pdr};
#[cfg(doc)]
use crate::ekf::ErrorEkf;
#[cfg(doc)]
use crate::mech::Ins;
#[cfg(doc)]
use crate::updates::{self, StepVelocityAccumulator};

/// Settings of [`Pdr`]; every field has a documented default (`PdrConfig::default()`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PdrConfig {
    /// IMU noise model of the EKF.
    pub noise: ImuNoise,
    /// Initial error-state standard deviations.
    pub initial_sigmas: InitialSigmas,
    /// Static detector (eq. 4).
    pub static_detector: StaticConfig,
    /// Step detector and Weinberg step length.
    pub step: StepConfig,
    /// Frame of the step-velocity constraint. Default: the level heading frame.
    pub step_frame: StepFrame,
    /// Step-velocity measurement sigmas.
    pub step_sigmas: StepVelocitySigmas,
    /// Steps per step-velocity update. Default 2 (one stride, left + right): sway and
    /// yaw wobble of the phone run at half the step frequency, so their mean over one
    /// step alternates in sign from step to step while their mean over a stride is ~0;
    /// fed once per step they act as correlated lateral noise that the heading/position
    /// correlation turns into position jumps. 1 = every step, as in the paper.
    pub steps_per_update: usize,
    /// ZUPT velocity sigma, m/s. Default 0.02.
    pub zupt_sigma_m_s: f64,
    /// Gate of the static run's zero-rate update, Mahalanobis² (3 dof): a window-mean
    /// rate this far from the filter's gyro bias, given the bias covariance and
    /// `zero_rate_sigma_rad_s`, is a phone turning slowly in a still hand (eq. 4 passes
    /// a steady 5 °/s), not a bias, and teaches none. `None` (the default) = only
    /// `zero_rate_max_rate_rad_s`. On ILC F1's walk 5dd9e7bf the zero-rate updates of
    /// one stop took the vertical bias to 2.9 °/s against its 0.3 °/s prior
    /// (docs/results.md, session 22).
    pub zero_rate_gate_mahalanobis2: Option<f64>,
    /// While the static run is younger than this, s, the zero-rate update takes only
    /// windows whose bias-compensated rate is at most `zero_rate_early_max_rate_rad_s`
    /// (0: the run's first window is as any other). A walker's short stop between two
    /// steps may be a hand turning the phone slowly (eq. 4 passes a few degrees per
    /// second), which the update would learn as gyro bias: on ILC F1's walk 5dd9e7bf a
    /// 0.4 s stop turning at 4-5 °/s set a 2.4 °/s bias that turned the rest of the
    /// walk. Default 0.5 (the static detector's window: the phone has then been still
    /// for a second); docs/results.md, `## Session 23 (lead)`.
    pub zero_rate_min_run_s: f64,
    /// Largest bias-compensated rate of the zero-rate update in a static run younger than
    /// `zero_rate_min_run_s`, rad/s. Default 2.5 °/s (half `zero_rate_max_rate_rad_s`;
    /// 0: no update in a young run).
    pub zero_rate_early_max_rate_rad_s: f64,
    /// ZARU heading-hold sigma, rad. Default 0.2°.
    pub heading_hold_sigma_rad: f64,
    /// The static run's heading hold corrects neither position nor velocity (a Schmidt
    /// "consider" update, [`crate::ErrorEkf::update_consider`]). The hold relates the
    /// heading now to the one stored at the run's start; the optimal gain also moves the
    /// position by its correlation with the heading error from before the store (the
    /// distance walked since the last fix times the heading change): on the IPIN logs'
    /// turn-around stands the open-loop INS moved 0.6-6 m while the walker stood
    /// (docs/results.md, `### The heading across the turn-arounds (session 17, branch
    /// turn17)`). Default false.
    pub heading_hold_keeps_position: bool,
    /// The static run's zero-rate update corrects neither position nor velocity (as
    /// `heading_hold_keeps_position`): the gyro bias a hand-held phone's still moments
    /// teach moves the position by its correlation with the bias over the walk. Default
    /// false.
    pub zero_rate_keeps_position: bool,
    /// The heading hold runs only while the static window's mean bias-compensated rate
    /// is below this, rad/s; otherwise the stored heading follows the gyro. Default
    /// 2 °/s: a standing walker's hand tremor (4-7 °/s rms, zero mean) averages to
    /// ≲ 1 °/s over the window, a slow turn on the spot does not.
    pub heading_hold_max_rate_rad_s: f64,
    /// Also apply a zero-angular-rate update on the gyro bias while static (not in the
    /// paper). Default true: the heading hold is skipped while a hand-held phone's
    /// window rate exceeds `heading_hold_max_rate_rad_s`, so the stands of a walker
    /// holding the phone would teach no gyro bias at all (IPIN 2023 floor 0, 20 logs:
    /// mean over the logs of the per-log mean INS error at the landmarks, 21.7 m
    /// without, 10.2 m with).
    pub zero_rate_update: bool,
    /// Zero-rate update sigma of the window-mean gyro, rad/s. Default 0.005 (0.3 °/s:
    /// the window mean of a standing walker's hand tremor; 0.002 and 0.0175 were worse on
    /// the real logs).
    pub zero_rate_sigma_rad_s: f64,
    /// The zero-rate update runs only while the window's mean bias-compensated rate is
    /// below this, rad/s (larger is a turn, not a bias). Default 5 °/s.
    pub zero_rate_max_rate_rad_s: f64,
    /// Stand heading hold (not in the paper; default false: see docs/results.md
    /// `## ins-pdr on real logs`). From the first static epoch after a walk to the next
    /// accepted step, static or not, whenever the window's bias-compensated vertical rate
    /// is below `heading_hold_max_rate_rad_s` (calm), the heading is set back to the one
    /// stored at that first epoch (every `static_update_interval_s`), unless it is more
    /// than `stand_hold_turn_rad` away: then the walker has turned on the spot and the
    /// new heading is stored. A direct reset of the heading, no covariance change, so it
    /// teaches no bias. Unlike the gyro heading hold, whose store is re-taken whenever
    /// the static test drops out or the window rate is high, the store survives a
    /// hand-held phone's fidgets: their quick part fails the static test and was
    /// integrated, their slow return was held.
    pub stand_hold: bool,
    /// See `stand_hold`. Default 20°.
    pub stand_hold_turn_rad: f64,
    /// Magnetic heading hold at stands, sigma per update, rad; 0 = off (the default:
    /// not better on the real logs, see docs/results.md `## ins-pdr on real logs`). At a
    /// fixed position the field is fixed in the n-frame, so the change of the direction
    /// of the horizontal field `atan2(f_n,y, f_n,x)` (the body field rotated with the
    /// INS attitude) since the stand began is the change of the heading error over the
    /// stand, whatever the phone does in the hand; the gyro alone cannot tell a slow
    /// turn of the hand from a bias. A stand runs from a static epoch until the INS has
    /// moved `mag_heading_hold_radius_m` away; every `mag_heading_hold_interval_s` a
    /// heading hold (eq. 6 form) pulls the heading by that change. Hard-iron residuals
    /// (the field is corrected with `mag_bias_ut` or upstream), soft iron and tilt
    /// changes limit it.
    pub mag_heading_hold_sigma_rad: f64,
    /// Interval of those updates, s. Default 0.5.
    pub mag_heading_hold_interval_s: f64,
    /// The reference field direction is taken this long after the stand's first static
    /// epoch, s (the ZUPTs re-level the tilt in the first moments of a stand, and a tilt
    /// change moves the computed field direction). Default 1.
    pub mag_heading_hold_settle_s: f64,
    /// The stand ends when the INS position is this far from where it began, m.
    /// Default 1.
    pub mag_heading_hold_radius_m: f64,
    /// Smallest horizontal field for a direction, µT. Default 5.
    pub mag_heading_hold_min_horizontal_ut: f64,
    /// Stand bias update, sigma of the stand's mean vertical rate, rad/s; 0 = off (the
    /// default). A stand is an interval without steps; when the walk resumes after one of
    /// at least `stand_bias_min_s` (counted from `stand_bias_skip_s` after the last step
    /// to `stand_bias_skip_s` before the new one, so the turn on arrival and the start
    /// are left out), the mean raw gyro rate about the vertical over ALL its epochs (still
    /// or fidgeting) is taken as the vertical gyro bias ([`updates::stand_vertical_rate`]):
    /// the zero-rate updates see only the still windows, which a hand-held phone's
    /// fidgets bias (docs/results.md, `### The INS heading at the IPIN stands`).
    pub stand_bias_sigma_rad_s: f64,
    /// See `stand_bias_sigma_rad_s`, s. Default 10.
    pub stand_bias_min_s: f64,
    /// See `stand_bias_sigma_rad_s`, s. Default 3.
    pub stand_bias_skip_s: f64,
    /// A stand whose mean vertical rate differs from the filter's by more than this is a
    /// turn, not a bias, and is not used, rad/s. Default 1 °/s.
    pub stand_bias_max_rate_rad_s: f64,
    /// Interval between static updates (ZUPT, heading hold) while static, s. Default
    /// 0.1: consecutive samples of a still phone are not independent measurements.
    pub static_update_interval_s: f64,
    /// Initial alignment time, s (when the caller gives no roll and pitch): the gravity
    /// direction is tracked by a gyro-stabilised low-pass of the specific force with
    /// time constant `align_window_s / 3` and the INS starts `align_window_s` after the
    /// first sample. Default 1 (a start after a short stand leaves the rest of the stand
    /// to the static updates). The gyro keeps the estimate right while the phone turns,
    /// and walking accelerations are damped; what remains is corrected by the tilt
    /// updates (see `tilt_sigma_rad`) and, after an alignment phase, by the re-levelling
    /// in [`Pdr::reset_pose`].
    pub align_window_s: f64,
    /// Gate of the step velocity update, Mahalanobis² (3 dof). Above it the filter's
    /// velocity is taken to be worse than its covariance says and `P_vel` is inflated
    /// before the update (see [`updates::step_velocity_robust`]). Default 16.3 (χ² 99.9 %).
    pub step_gate_mahalanobis2: f64,
    /// Adaptive step-update noise: the memory, in stride updates, of a running estimate
    /// of the step velocity's noise per axis (forward, lateral) from the updates' own
    /// innovations (covariance matching): per axis the mean of `(ν² − H P Hᵀ) / σ²`
    /// (`ν` the innovation along the axis, `H P Hᵀ` the filter's share of its variance,
    /// `σ` the configured [`PdrConfig::step_sigmas`] sigma; expectation 1 when the sigma
    /// is right) is kept as an exponentially weighted mean with weight `1 / N` per
    /// update, started at 1 at the start and at every [`Pdr::reset_pose`], and the
    /// axis's sigma of the next updates is the configured one times its square root
    /// within [`PdrConfig::step_sigma_adapt_limits`] (forward) or
    /// [`PdrConfig::step_sigma_adapt_lateral_limits`] (lateral). Counted: the full (not the clipped
    /// velocity-only) updates whose Mahalanobis² is within
    /// [`PdrConfig::step_gate_mahalanobis2`] (outliers inflate `P_vel` and are not
    /// counted), the lateral axis only once the walking axis is settled. The vertical
    /// sigma is not adapted. 0 = off (default: the configured sigmas throughout) unless
    /// [`PdrConfig::step_sigma_adapt_memory_m`] sets the memory in metres instead.
    pub step_sigma_adapt_strides: f64,
    /// The adaptive step noise's memory in metres walked instead of stride updates
    /// ([`PdrConfig::step_sigma_adapt_strides`]): each counted update weighs
    /// `min(1, d / M)`, `d` the stride's length (its step-velocity speed times its
    /// duration), so a walker with short strides takes as many metres as one with long
    /// ones to move the estimate. Turns the adaptation on by itself. 0 = off (default:
    /// the memory is `step_sigma_adapt_strides` updates).
    pub step_sigma_adapt_memory_m: f64,
    /// Whether the adaptive step noise's estimate ([`PdrConfig::step_sigma_adapt_strides`])
    /// is carried across [`Pdr::reset_pose`] (e.g. the closed loop's re-acquisition) instead
    /// of restarting at 1: the walker and the phone are the same after a reset. Default
    /// false (restart at 1).
    pub step_sigma_adapt_keep_on_reset: bool,
    /// The number of stride updates after an IMU gap bridged over
    /// [`PdrConfig::max_imu_gap_s`] whose innovations the adaptive step noise
    /// ([`PdrConfig::step_sigma_adapt_strides`]) does not count (the bridge's velocity
    /// error, not the walker's step noise, fills them); the updates still run with the
    /// adapted sigmas. 0 = off (default: every update counts).
    pub step_sigma_adapt_skip_after_gap: u32,
    /// The same window after a [`Pdr::reset_pose`] (the start of a walk, a
    /// re-acquisition). 0 = off (default).
    pub step_sigma_adapt_skip_after_reset: u32,
    /// The same window after a horizontal position fix (a closed loop's match, a
    /// coverage update: every update that feeds [`PdrConfig::step_scale_gain`]).
    /// 0 = off (default).
    pub step_sigma_adapt_skip_after_fix: u32,
    /// The adaptive step noise ([`PdrConfig::step_sigma_adapt_strides`]) counts an
    /// axis's innovation only when the filter's share of its variance `H P Hᵀ` is at
    /// most this many times the axis's configured `σ²`: after a gap, a reset or a
    /// turn the filter's share dominates `ν²` and `ν² − H P Hᵀ` says little about the
    /// step noise, whatever the event was. 0 = off (default: every update counts).
    pub step_sigma_adapt_max_filter_share: f64,
    /// Once the walker has gone this far, m, since the last horizontal position fix (a
    /// match, a coverage update), the adaptive step noise's factors
    /// ([`PdrConfig::step_sigma_adapt_strides`]) in use are at least 1: the sigma may
    /// grow above the configured one but not shrink below it while the track is dead
    /// reckoned, so that its covariance still covers what a long stretch without fixes
    /// gathers (a closed loop's gate and re-acquisition read it). The estimate itself
    /// goes on. 0 = off (default).
    pub step_sigma_adapt_floor_after_m: f64,
    /// From a bridged IMU gap ([`PdrConfig::max_imu_gap_s`]) to the next horizontal
    /// position fix, the adaptive step noise's factors in use are at least 1 (as
    /// [`PdrConfig::step_sigma_adapt_floor_after_m`]). Default false.
    pub step_sigma_adapt_floor_after_gap: bool,
    /// Bounds of the adaptive factor on the forward step sigma
    /// ([`PdrConfig::step_sigma_adapt_strides`]), dimensionless (on the sigma, not the
    /// variance); each must hold 1 (lower ≤ 1 ≤ upper). Default [0.5, 2].
    pub step_sigma_adapt_limits: [f64; 2],
    /// The same bounds for the lateral step sigma; [1, 1] adapts the forward sigma alone.
    /// Default [0.5, 2].
    pub step_sigma_adapt_lateral_limits: [f64; 2],
    /// When the phone is neither static nor stepping for this long, s, the walker is
    /// taken to stand or shuffle and a zero-velocity pseudo-measurement with sigma
    /// `no_step_sigma_m_s` is applied every `no_step_update_interval_s`, so that the
    /// unaided INS cannot run away (the INS bridges a few missed steps, not a minute of a
    /// calibration twirl or of hand-held fidgeting the static detector rejects). Default
    /// 4 s: longer than five missed steps at 1.5 steps/s.
    pub no_step_timeout_s: f64,
    /// Time constant of the gyro-stabilised gravity tracker that aids the tilt, s.
    /// Default 1.5: attenuates the walking accelerations at ~2 Hz twenty-fold.
    pub tilt_tracker_tau_s: f64,
    /// Sigma of the tilt update from that tracker, applied with every step velocity
    /// update and when the pose is reset, rad. Default 3°. A phone in the hand has gyro
    /// scale errors of ~1 %: a calibration twirl (tens of radians) or a minute of turning
    /// would otherwise leave a tilt error of several degrees, which the step velocity
    /// observes only weakly and which leaks `g·sin(error)` into the velocity.
    pub tilt_sigma_rad: f64,
    /// Re-level roll and pitch from the tracker in [`Pdr::reset_pose`]. Default true.
    pub relevel_on_reset: bool,
    /// Sigma of that pseudo-measurement, m/s. Default 0.3.
    pub no_step_sigma_m_s: f64,
    /// Interval between those pseudo-measurements, s. Default 0.5.
    pub no_step_update_interval_s: f64,
    /// Gravity magnitude, m/s². Default 9.80665.
    pub gravity_m_s2: f64,
    /// Hard-iron bias subtracted from magnetometer samples, µT. Default zero.
    pub mag_bias_ut: [f64; 3],
    /// Largest time a magnetometer sample may be ahead of or behind the last IMU epoch
    /// for its position to be extrapolated with the INS velocity, s. Default 0.1.
    pub mag_max_extrapolation_s: f64,
    /// IMU intervals longer than this are gaps, s (default 0.5): the accelerations of
    /// two samples that far apart say nothing about the motion between them, so the
    /// state coasts at its horizontal velocity over the gap instead of integrating them,
    /// and the position, velocity and heading variances grow by
    /// `gap_speed_sigma_m_s` and `gap_turn_rate_sigma_rad_s` times the gap.
    pub max_imu_gap_s: f64,
    /// Walking-speed uncertainty over an IMU gap, m/s. Default 1.0.
    pub gap_speed_sigma_m_s: f64,
    /// Turn-rate uncertainty over an IMU gap, rad/s. Default 0.3.
    pub gap_turn_rate_sigma_rad_s: f64,
    /// The turn across an IMU gap from the magnetometer samples logged in it
    /// ([`crate::gap_turn`]): the bridge turns the attitude and velocity by it, and the
    /// heading variance grows by its sigma instead of `gap_turn_rate_sigma_rad_s` times
    /// the gap when that is smaller. On by default (session 15). Its `deferred` (off by
    /// default) takes the turn from the samples after a gap the magnetometer was silent
    /// over too, its `clipped_gyro` (on since session 16) the turn a clipped gyro missed.
    pub gap_mag_turn: GapMagTurnConfig,
    /// A gap of the IMU and the magnetometer together (both clocks jumping forward, or
    /// both sensors silent) across which the field is continuous: when the first
    /// magnetometer sample after it (bias removed, body frame) differs from the last one
    /// before it by at most this vector difference, µT, the walker is taken not to have
    /// moved over it, and the bridge's coasting displacement and the variances it added
    /// are undone (a clock jump hides no walking: the samples on either side are one
    /// interval apart in true time, while a walk of metres across a real outage changes
    /// the field by several µT). The two gaps must start and end within `max_imu_gap_s`
    /// of each other; an IMU gap the magnetometer logged through is bridged as before.
    /// Default 3 µT (since session 17; a clock jump changes the field by 0.2-2.1 µT on the
    /// 60 generated walks, a 10 s outage while walking by 4.9-73 µT); `None`: every gap is
    /// bridged at the old velocity (sessions 1-16). Measured in `docs/results.md`, `###
    /// Session 16's fault regressions (session 17, branch robust17)`.
    pub gap_field_continuity_ut: Option<f64>,
    /// With [`PdrConfig::gap_field_continuity_ut`]: the accelerometer's first sample
    /// after the gap must also differ from its last one before by at most this vector
    /// difference, m/s² (the gait's waveform runs on across a clock jump, while across a
    /// real outage the two samples fall at unrelated phases of the stride: a flat field,
    /// as on IPIN, is continuous across metres of walking). Default 0.8 m/s² (a clock
    /// jump: 0.03-0.56, a real outage: 1.1-7.7 on the 60 generated walks); `None`: not
    /// checked.
    pub gap_accel_continuity_m_s2: Option<f64>,
    /// With [`PdrConfig::gap_field_continuity_ut`]: only gaps at least this long, s
    /// (default 5; 0: any). A short bridge's error lies within the matcher's search, which
    /// finds the walker either way, while a real short outage is continuous more often
    /// (measured on the real logs with 2 s of both sensors dropped: 6 of 20 IPIN walks and
    /// 4 of 106 ILC F1 walks pass both checks).
    pub gap_continuity_min_s: f64,
    /// The heading drift over a stand from the magnetometer ([`crate::stand_mag`]): at
    /// the first accepted step after a stand the heading (attitude and velocity) turns
    /// back by the gain-weighted change of the field direction since the stand began.
    /// On by default since session 16 (docs/results.md, `## Session 16 (lead)`).
    pub stand_mag: StandMagConfig,
    /// Clipping detection: an accelerometer axis at `|a| ≥ clip_min_accel_m_s2` or a gyro
    /// axis at `|ω| ≥ clip_min_gyro_rad_s` repeating exactly the same value for this
    /// many consecutive samples is at its rail (a real signal that large varies from
    /// sample to sample). 0 = off. Default 10 (as the navigator's gyro clipping; 5 already
    /// kept the synthetic fault-free runs unchanged, 3 did not: 0.01 m/s² quantization
    /// repeats at the peaks of the steps). Clipped samples are integrated as they are
    /// (the rail is the best value there is), but the gravity tracker holds its pull
    /// towards a clipped specific force and its rotation over a clipped gyro (a turn
    /// about the vertical leaves the body-frame gravity unchanged); while clipping, the
    /// step velocity updates correct the velocity alone ([`updates::step_velocity_only`]:
    /// no attitude or bias learns from clipped samples) and no tilt update runs; when it
    /// ends (`clip_clear_s` without a clipped sample) the covariance grows as after a gap
    /// of its length (speed for a clipped accelerometer, turn for a clipped gyro, tilt
    /// for both) and the tilt is re-levelled from the tracker.
    pub clip_run: usize,
    /// See `clip_run`, m/s². Default 1.1 g (a rail below that would clip a still phone).
    pub clip_min_accel_m_s2: f64,
    /// See `clip_run`, rad/s. Default 0.3.
    pub clip_min_gyro_rad_s: f64,
    /// Roll and pitch sigma added when a gyro clipping ends, rad (the tilt update from
    /// the gravity tracker then re-levels the INS). Default 10°: a phone pitched 15°
    /// whose gyro missed 50° of a turn about the vertical is 12° off in roll.
    pub gyro_clip_tilt_sigma_rad: f64,
    /// Clipping ends after this long without a clipped sample, s. Default 1 (an
    /// accelerometer clipped at the peak of every step is one clipping).
    pub clip_clear_s: f64,
    /// Roll and pitch sigma added after a bridged IMU gap or a clipped IMU, rad: the
    /// INS kept the tilt of the fault's first instant (or integrated a clipped gyro),
    /// the gait's wobble moved on. The tilt update from the gravity tracker (held over
    /// the fault) then re-levels it at once. Default 3°.
    pub fault_tilt_sigma_rad: f64,
    /// Longest interval over which the EKF covariance is propagated in one go, s: the
    /// epoch transitions are multiplied together ([`ErrorEkf::accumulate`]) and the
    /// covariance is propagated when they span this much time, and always before a
    /// measurement update, a gate, a covariance change or a pose reset, so that these
    /// see the current covariance. The mechanization runs at every epoch regardless.
    /// 0 = every epoch. Default 0.05 (5 epochs at 100 Hz; see docs/results.md,
    /// `## ins-pdr`, for the cost and the unchanged accuracy). The covariance reported in
    /// [`NavState`] is the one of the last propagation, at most this old.
    pub cov_interval_s: f64,
    /// Gain of the step-length scale adaptation from external position fixes
    /// ([`Pdr::update_position_2d`]), 0 = off. Default 0.03 (with
    /// `pos_noise_m_per_sqrt_m` 0.2: synthetic MM/INS RMS 0.42 / 0.35 / 0.30 →
    /// 0.39 / 0.28 / 0.24 m, the real sets within ±5 %; docs/results.md
    /// `## baselines: findings`). Without fixes (the INS alone) it does nothing. After
    /// each fix the scale on the
    /// step-velocity speed is multiplied by `1 + gain · c / d`, with `c` the fix's
    /// correction along the walking direction and `d` the distance walked since the
    /// previous fix (at least 0.5 m), and clamped to `step_scale_limits`: an integrator
    /// that drives the mean along-track correction to zero, where a step-length model a
    /// few % off would otherwise leave the track lagging behind the fixes.
    pub step_scale_gain: f64,
    /// Bounds of that scale. Default [0.8, 1.25].
    pub step_scale_limits: [f64; 2],
    /// Forgetting of that scale per metre walked: at each fix, before its update, the
    /// scale's offset from 1 is multiplied by `exp(−rate · d)` (`d` as in
    /// `step_scale_gain`), so an offset learnt from correlated fixes fades. 0 = off
    /// (default).
    pub step_scale_forget_per_m: f64,
    /// Bound on a fix's relative along-track correction `c / d` in the scale's update
    /// (`step_scale_gain`), so that one large correction (a recovery) cannot move the
    /// scale by more than `gain · bound`. 0 = off (default).
    pub step_scale_max_rel: f64,
    /// Adaptive gain of the step-length scale (`step_scale_gain`), estimated online from
    /// the fixes' own misclosures: the along-track corrections are summed over blocks of
    /// at least this much path walked (m), `b = Σ c / Σ d` per block (the scale error
    /// left over that block, plus the fixes' noise), and at each block's end the gain is
    /// multiplied by `exp(rate · (sign(b · b_prev) − bias))`
    /// (`step_scale_adapt_rate`, `step_scale_adapt_bias`) within
    /// `step_scale_adapt_gain_limits`, starting from `step_scale_gain`: misclosures
    /// that keep their sign from one block to the next (a scale still wrong or
    /// drifting) make it faster, misclosures that change sign or do not persist (a
    /// steady scale, only the fixes' noise left) make it slower (Kesten's rule). Blocks
    /// should not share match windows (≥ the profile's 7 m). Needs `step_scale_gain` >
    /// 0. 0 = off (default: the fixed gain).
    pub step_scale_adapt_block_m: f64,
    /// Log-rate of that adaptation per block. Default 0.25.
    pub step_scale_adapt_rate: f64,
    /// The sign agreement of successive blocks' misclosures (−1..1) at which the gain
    /// holds; below it the gain decays, so uncorrelated misclosures slow the scale down.
    /// Default 0.3.
    pub step_scale_adapt_bias: f64,
    /// Bounds of the adaptive gain. Default [0.005, 0.06].
    pub step_scale_adapt_gain_limits: [f64; 2],
    /// A fix after more than this much path without one (a map hole, a refused
    /// stretch) restarts the adaptation: the gain back up to `step_scale_gain` if below
    /// it, the block and the previous block's misclosure dropped (as a scale filter's
    /// variance grows over a stretch without measurements). 0 = never. Default 5 m
    /// (the fixes come every 0.2-1 m while tracking).
    pub step_scale_adapt_restart_m: f64,
    /// With the adaptive gain, set it from the misclosures' spread instead of their sign
    /// agreement: `gain = step_scale_gain · rms(b) / ref` within
    /// `step_scale_adapt_gain_limits`, `rms(b)` the blocks' relative misclosures
    /// averaged (mean square) over about `step_scale_adapt_spread_blocks` blocks and
    /// started at `ref` (a scale filter's gain growing with the square root of the
    /// process noise that covariance matching estimates from the innovations). 0 = off
    /// (default: the sign rule).
    pub step_scale_adapt_spread_ref: f64,
    /// Memory of that mean square, blocks. Default 5.
    pub step_scale_adapt_spread_blocks: f64,
    /// Horizontal position random walk per distance walked, m/√m: `σ² · d` is added to
    /// each horizontal position variance for a distance `d` travelled (at every
    /// covariance propagation), for the PDR errors the INS model leaves out (step length
    /// and walking direction), so that a long run of position fixes cannot shrink the
    /// position covariance to centimetres and the filter keeps listening to them. 0 =
    /// off. Default 0.2 (see `step_scale_gain`).
    pub pos_noise_m_per_sqrt_m: f64,
    /// Heading random walk per distance walked, rad/√m: a turn of variance `σ² · d` the
    /// INS did not see (heading and velocity turned together, as over an IMU gap) is
    /// added for a distance `d` travelled (at every covariance propagation), for the
    /// walking-direction errors the gyro model leaves out (the hand's rotations, the
    /// stands' turns). Without it the heading holds, the axis hold and the zero-rate
    /// updates leave the filter's heading sigma near 1° while the IPIN closed loop's
    /// track runs 5-15° off between fixes, so the fixes hardly turn it
    /// (docs/results.md, `### IPIN drift between fixes (session 13)`). 0 = off
    /// (default).
    pub heading_noise_rad_per_sqrt_m: f64,
    /// With `heading_noise_rad_per_sqrt_m`: the noise is added only while the heading
    /// sigma is below this, rad (a floor kept by the noise rather than a growth without
    /// bound). 0 = no cap (default).
    pub heading_noise_max_sigma_rad: f64,
    /// Heading random walk per angle turned, rad/√rad: a turn of variance `σ² · |Δψ|` is
    /// added for the heading change `Δψ` the INS integrated (at every covariance
    /// propagation; with `heading_noise_max_sigma_rad` capped as that), for the gyro's
    /// scale-factor and the hand's errors in turns, which the 15-state model leaves out:
    /// the IPIN heading error enters at the stands' turn-arounds (docs/results.md,
    /// `### The axis hold counted once per run (session 13)`). 0.05 gives 5° for a 180°
    /// turn. 0 = off (default).
    pub heading_noise_rad_per_sqrt_rad: f64,
    /// Keep a shadow covariance ([`crate::ErrorEkf::shadow_covariance`]): the same
    /// propagations and updates, but the heading noise of `heading_noise_rad_per_sqrt_m`
    /// and `heading_noise_rad_per_sqrt_rad` only up to `heading_noise_shadow_max_sigma_rad`
    /// (0: none), so that an integration layer can gate with the covariance as it would be
    /// without (or with less of) that noise ([`Pdr::shadow_position_covariance`],
    /// [`Pdr::shadow_heading_variance`]). Off by default; the filter itself is unchanged.
    pub heading_noise_shadow: bool,
    /// See [`PdrConfig::heading_noise_shadow`], rad. Default 0 (the shadow takes none of
    /// the heading noise).
    pub heading_noise_shadow_max_sigma_rad: f64,
    /// With [`PdrConfig::heading_noise_shadow`]: the PDR's own updates (step velocity,
    /// ZUPT, the stands' holds, zero rate, …) and every update an integration layer makes
    /// without saying otherwise ([`Pdr::set_shadow_gain`]) take the shadow's gain
    /// ([`ErrorEkf::set_shadow_gain`]), so that the heading noise acts only through the
    /// updates the integration layer lets see it. Off (default).
    pub heading_noise_shadow_gain: bool,
    /// With [`PdrConfig::heading_noise_shadow`]: the step velocity updates take the
    /// shadow's gain (`Some(true)`) or the covariance's (`Some(false)`) whatever
    /// [`PdrConfig::heading_noise_shadow_gain`] says; `None` (default): as it says.
    pub heading_noise_shadow_gain_steps: Option<bool>,
    /// Heading variance added at the first step after a stand (no accepted step for at
    /// least `stand_turn_min_s`) around which the phone turned by at least
    /// `stand_turn_min_rad` (the INS's heading change integrated, so a 360° twirl counts,
    /// from `stand_turn_window_s` before the last step before the stand to this step: the
    /// IPIN walkers mostly turn round in their last steps before the stand): a turn of
    /// sigma
    /// `stand_turn_sigma_rad + stand_turn_sigma_per_rad · |turn| +` (in quadrature)
    /// `stand_turn_sigma_per_sqrt_s · √stand` the INS did not see (heading and velocity
    /// turned together, as over an IMU gap). The IPIN heading error enters at the walks'
    /// one turn-around stand (−12° mean, 18° RMS) while the filter's heading sigma stays
    /// 1-1.5° (docs/results.md, `### The heading variance of the turn-around stands
    /// (session 15, branch stand15)`). With [`PdrConfig::heading_noise_shadow`] the shadow
    /// covariance does not get it. Every stand is counted ([`Pdr::stand_turns`]). 0 = off
    /// (default), as are the two others.
    pub stand_turn_sigma_rad: f64,
    /// See [`PdrConfig::stand_turn_sigma_rad`], rad of sigma per rad turned. Default 0.
    pub stand_turn_sigma_per_rad: f64,
    /// See [`PdrConfig::stand_turn_sigma_rad`], rad/√s of stand. Default 0.
    pub stand_turn_sigma_per_sqrt_s: f64,
    /// See [`PdrConfig::stand_turn_sigma_rad`]: the shortest stand, s (time between the
    /// two accepted steps). Default 3 (the ILC walks' stands are at most 12 s, the IPIN
    /// turn-around stands 24-40 s).
    pub stand_turn_min_s: f64,
    /// See [`PdrConfig::stand_turn_sigma_rad`]: the walking before the stand whose turn
    /// counts, s. Default 5.
    pub stand_turn_window_s: f64,
    /// See [`PdrConfig::stand_turn_sigma_rad`]: the smallest turn, rad. Default π/2.
    pub stand_turn_min_rad: f64,
    /// With [`PdrConfig::stand_turn_sigma_rad`]: the variance is added after this many
    /// stride updates after the stand instead of at its first step (with the walking
    /// velocity turned with the heading, so that the steps at a steady pace cannot read
    /// it as a heading error). At the first step the first stride update, which starts
    /// from rest, takes a 20° sigma back to about 0.6° (and the tilt update after it what
    /// is left, with the stride's velocity alone): the stride-mean body velocity's
    /// linearisation reads the heading as observed while the walker accelerates
    /// (docs/results.md, same section). Default 2 (since session 17, with the closed
    /// loop's `closed_loop_stand_turn_sigma_rad` in `fusion`: at the first step the
    /// strides from rest turn the heading the variance frees; docs/results.md, `## Session
    /// 17 (lead)`); 0: at the first step.
    pub stand_turn_delay_strides: u32,
    /// Walking direction relative to the phone from the accelerometer's surge axis,
    /// used to turn the step velocity of eq. 9 ([`crate::walk_axis`]). Off by default.
    pub walk_axis: WalkAxisConfig,
    /// Turn-on-the-spot zero-velocity update: threshold on the accelerometer's spread
    /// about its window mean in the static detector's window and σ_f units
    /// ([`crate::StaticDetector::last_accel_spread`]; with `turn_zupt_spread_only`
    /// false, eq. 4's accelerometer term alone,
    /// [`crate::StaticDetector::last_accel_statistic`]); 0 = off. Default 5.
    /// A walker who stops and turns round rotates the phone at ~90 °/s, so the full
    /// statistic (gyro term) never passes, no step is detected and the unaided INS
    /// coasts with the velocity error of the walk's end (synthetic building A, walk x15:
    /// 1.1 m in a 2.1 s turn; docs/results.md `### Turns on the spot`). While not static,
    /// no step has been accepted for `turn_zupt_after_s` (nor an IMU gap bridged) and the
    /// accelerometer window is quiet (below this threshold), a ZUPT (eq. 5) with
    /// `turn_zupt_sigma_m_s` runs every `static_update_interval_s`; no heading hold or
    /// zero-rate update (the phone turns). A rotation about the vertical leaves gravity's
    /// body-frame components unchanged, so a phone turned without translating keeps its
    /// specific force constant: 5 means an RMS spread below √5 · 0.05 ≈ 0.11 m/s²,
    /// below what a hand-held phone shows even when its walker stands still (ILC and
    /// IPIN 2023, three phones: 11-29 at the median of the static detector's static
    /// epochs; real turns on the spot, whose lever arm and shuffling feet move the
    /// phone, 95-126 at their 5th percentile; never below 10.4 where no step came for
    /// 0.7 s and eq. 4 did not fire), so on real hand-held logs it does not fire and
    /// changes nothing (the 14 cv folds identical); it fires in the simulator's turns
    /// on the spot (spread ≈ 0.5): synthetic MM/INS A 0.360 → 0.222 m RMS over 20
    /// walks (docs/results.md `### Turn ZUPT as a default (session 13)`).
    pub turn_zupt_threshold: f64,
    /// See `turn_zupt_threshold`, s. Default 0.7 (longer than a step interval).
    pub turn_zupt_after_s: f64,
    /// See `turn_zupt_threshold`, m/s. Default 0.1 (0.05: equal on the synthetic walks,
    /// single false accepts in `xtask faults`; 0.2: 0.01 m worse on building A).
    pub turn_zupt_sigma_m_s: f64,
    /// Decorrelate the velocity before each turn ZUPT (as the no-step update), so that
    /// it corrects the velocity alone and teaches no attitude, bias or position.
    /// Default false.
    pub turn_zupt_velocity_only: bool,
    /// Test the accelerometer's spread about its window mean
    /// ([`crate::StaticDetector::last_accel_spread`]) against `turn_zupt_threshold`;
    /// false: eq. 4's accelerometer term, which also holds `(|f̄| − g)² / σ_f²`, set by
    /// the phone's accelerometer offset, not by motion (1.4-3.6 on the ILC and IPIN
    /// phones; a phone whose |f̄| is 0.11 m/s² off g never passes 5: synthetic walks
    /// with 0.15 m/s² more offset lose the option's whole gain, A 0.83 against 0.25 m).
    /// Default true.
    pub turn_zupt_spread_only: bool,
    /// A virtual body frame for a phone held steeply or upright, deg; `None` = off (the
    /// default). The walking direction of [`StepFrame::LevelHeading`] is the horizontal
    /// projection of body +y ([`crate::attitude::heading_of`]), which vanishes for a
    /// phone held upright and points backwards past it. With `Some(θ)`, when the
    /// alignment's gravity (or the given start tilt) has an up-component of body +y above
    /// `sin θ`, every later gyro, accelerometer and magnetometer sample is turned into a
    /// virtual frame (`upright_frame_mode`; by default `(x, y, z)_v = (x, −z, y)_phone`,
    /// the phone laid flat: virtual +y is the phone's −z, out of its back, virtual +z its
    /// top; a signed permutation, exact), as are the alignment's gravity, the tilt
    /// tracker and the static window (clipping is watched on the phone's axes). The
    /// state, [`MagOutput::field_b_ut`] and the step frames are then of the virtual
    /// frame, and the start heading is that of virtual +y (for a phone pitched below 90°
    /// both point forward). The magnetic features `[m_h, m_v]` are frame-free; the
    /// survey's PDR never switches (`fusion::survey`). `PdrConfig::mag_bias_ut` stays in
    /// the phone frame. [`Pdr::upright_frame`] tells whether the frame is virtual now.
    /// Real-log figures: docs/results.md `### A phone held upright (session 14, branch
    /// fwd14)` (75 with `upright_frame_late`, release 55, τ 3 s: the cv folds, demo and
    /// synthetic walks bit-identical; IPIN turned 30° towards upright 27.68 → 1.63 m).
    /// Default `Some(75.0)` (session 14); `None` = never.
    pub upright_frame_pitch_deg: Option<f64>,
    /// With `upright_frame_pitch_deg`: which virtual frame. Default
    /// [`UprightFrameMode::Quarter`].
    pub upright_frame_mode: UprightFrameMode,
    /// With `upright_frame_pitch_deg`: also switch later in the walk (a phone raised
    /// after the alignment), at the first epoch, once the tilt tracker has run
    /// `tilt_tracker_tau_s`, at which the low-passed (`upright_frame_tau_s`) up-component
    /// of the tracker's body +y exceeds `sin θ`: the INS attitude, its bias estimates and
    /// their covariance turn with the frame ([`Ins::turn_body`]), the stride, heading
    /// holds and stand in progress are dropped. Default true (session 14; false: the
    /// alignment alone decides, which cannot tell the IPIN walkers, who raise the phone
    /// after the start, from upright phones).
    pub upright_frame_late: bool,
    /// With `upright_frame_late`: back to the phone's frame (the same way) when the
    /// low-passed up-component falls below `sin` of this, deg (hysteresis below
    /// `upright_frame_pitch_deg`). `None`: the switch is for good. Default `Some(55.0)`.
    pub upright_frame_release_deg: Option<f64>,
    /// With `upright_frame_late`: time constant of the low-pass of the tracker's body +y
    /// up-component that the late switches test, s; 0 = none (the IPIN phones' tracker
    /// swings 80° → 60° in under a second, and switches then flicker). Default 3.
    pub upright_frame_tau_s: f64,
    /// A phone held turned about its z axis (landscape, upside down): the walking axis
    /// in the phone frame as a multiple of 90° about body z, with its sign, from the
    /// gait; false = body +y always. Default true since session 15 (the cv folds
    /// +0.01 ± 0.06 m, 5 of 208 ILC walks turned; IPIN, the demo, the synthetic walks
    /// and the faults identical; IPIN test logs turned 90° / 180° / −90° 4.26 / 5.21 /
    /// 3.32 → 1.80 / 1.84 / 1.87 m). The step velocity update assumes the
    /// walker walks along body +y's horizontal projection; a phone turned by 90° or 180°
    /// in the hand walks along ±x or −y, and the step updates then fight the mechanised
    /// accelerations and turn the attitude. At the step frequency the forward
    /// acceleration leads the vertical one by a quarter cycle ([`crate::gait_axis`]; the
    /// level frame of the INS attitude, `axis_turn_ins_level`), so a stride's lead vector
    /// points along the walking direction, sign included. At the first stride after the
    /// start or a [`Pdr::reset_pose`] (and, unless `axis_turn_once`, at the first stride
    /// of every walk), before its step update, a lead vector of at least
    /// `axis_turn_min_lead`, coherence `axis_turn_min_coherence` and within
    /// `axis_turn_max_off_deg` of a quarter `k · 90°` (CCW from body +y) is a vote
    /// (`axis_turn_strides` agreeing strides); for `k ≠ 0` the PDR turns into a virtual
    /// frame turned by `−k · 90°` about body z (an exact signed permutation of the
    /// samples, as the upright frame's; the upright frame, when on, applies on top of it,
    /// its test then on the walking axis), so that virtual +y is the walking axis, and
    /// drops that stride's update. The first vote after the start or a reset keeps the
    /// heading the walking direction had (the start heading is the direction of travel:
    /// the INS attitude, velocity and their covariance turn about the vertical so that
    /// the new +y has the old +y's heading; with `axis_turn_move_track` the vote's
    /// strides' displacement too); later ones (a re-grip at a stand) keep the phone's
    /// attitude, which the gyro tracked. A reset turns back to the phone's frame, and
    /// [`Pdr::hold_axis_votes`] stops the votes until the next reset (the evaluation's
    /// samples before the start: a calibration says nothing of the walking axis). No
    /// vote while the upright frame is on or for a clipped stride. Real-log figures:
    /// docs/results.md `### A phone turned about z (session 15, branch axis15)`.
    /// [`Pdr::axis_quarters`], [`Pdr::axis_turns`], [`Pdr::axis_votes`].
    pub axis_turn: bool,
    /// See `axis_turn`, deg (below 45). Default 30.
    pub axis_turn_max_off_deg: f64,
    /// See `axis_turn`, (m/s²)²: the mean lead vector. Default 0.05.
    pub axis_turn_min_lead: f64,
    /// With `axis_turn`: consecutive strides that must vote for the same quarter `k ≠ 0`
    /// before the frame turns (a vote for `k = 0`, none or another quarter ends it, and
    /// nothing turns); the step updates of the strides before the last are skipped (they
    /// would turn the attitude in a frame said to be wrong). Default 1 (2: worse on the
    /// turned IPIN walks, docs/results.md `### A phone turned about z`).
    pub axis_turn_strides: usize,
    /// With `axis_turn`: smallest coherence of a stride's lead vector for a vote, its
    /// length over its bound `|A_h| |A_v| / T²` (1: the forward acceleration leads the
    /// vertical one by a quarter cycle, 0: no phase relation). Default 0.6.
    pub axis_turn_min_coherence: f64,
    /// With `axis_turn`: vote only at the first stride after the start or a reset.
    /// Default true (the first strides of later walks vote wrong too often: the
    /// unperturbed IPIN folds, 5 of 46).
    pub axis_turn_once: bool,
    /// With `axis_turn`: at the first vote after the start or a reset, also turn the
    /// displacement of the vote's strides (from the reset, if later) about their start,
    /// so that it runs along the walking direction's heading as the rest of the track.
    /// Default true (false: turned IPIN walks 1.80 → 2.21 m MM/INS, an earlier variant).
    pub axis_turn_move_track: bool,
    /// With `axis_turn`: the lead vector's level frame from the INS attitude (true, the
    /// default: re-levelled at the reset, and the vote comes before any update in the
    /// wrong frame) or from the gravity tracker (false: turned IPIN walks 1.80 / 1.84 /
    /// 1.87 → 2.11 / 1.92 / 1.94 m MM/INS, 5 → 6 unperturbed ILC walks turned wrongly).
    pub axis_turn_ins_level: bool,
    /// The step velocity update's design mapped to the error state at the update time
    /// through the error model's transition over the stride
    /// ([`StepVelocityAccumulator::set_transition`]) instead of taking the velocity and
    /// attitude errors constant over it: a stride that accelerates (from a stand) then
    /// teaches no heading. Default true since session 16 (with the matcher's area trials
    /// factor and the stand's magnetometer heading; docs/results.md, `## Session 16
    /// (lead)`): the real folds' ILC INS 7.35 / 7.05 → 5.76 / 6.10 m; false gives the
    /// constant design of sessions 1-15.
    pub step_update_transition: bool,
    /// With `step_update_transition`: also the bias blocks of the transition
    /// (`F[VEL,BA]`, `F[ATT,BG]`: the step update then teaches accelerometer and gyro
    /// biases); false maps the attitude alone (`F[VEL,ATT]`). Default true.
    pub step_update_transition_biases: bool,
    /// With `step_update_transition`: the attitude columns mapped through `F[VEL,ATT]`;
    /// false keeps them constant over the stride (with `_biases` the bias columns
    /// alone: a diagnostic). Default true.
    pub step_update_transition_attitude: bool,
    /// With `step_update_transition` (and its attitude and bias columns): the gyro-bias
    /// columns also take the transition's second-order term, the gyro bias turning the
    /// attitude that turns the velocity (`δb_g → ψ → δv`,
    /// [`StepVelocityAccumulator::set_transition_second_order`]). Default false.
    pub step_update_transition_second_order: bool,
}

/// The virtual frame of [`PdrConfig::upright_frame_pitch_deg`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum UprightFrameMode {
    /// `(x, y, z) → (x, −z, y)`: −90° about x, the phone laid flat (exact).
    #[default]
    Quarter,
    /// −45° about x: virtual +y = (y − z)/√2, forward from −45° to 135° of pitch.
    Half,
    /// About x by minus the alignment's pitch (`atan2(g_y, g_z)`): the phone levelled
    /// in pitch at the alignment, its roll kept.
    Pitch,
    /// Levelled at the alignment: virtual +z up, virtual +y along the horizontal part of
    /// body `y − z`, virtual x = y × z.
    Level,
}

impl Default for PdrConfig {
    fn default() -> Self {
        Self {
            noise: ImuNoise::default(),
            initial_sigmas: InitialSigmas::default(),
            static_detector: StaticConfig::default(),
            step: StepConfig::default(),
            step_frame: StepFrame::LevelHeading,
            step_sigmas: StepVelocitySigmas::default(),
            steps_per_update: 2,
            zupt_sigma_m_s: 0.02,
            zero_rate_gate_mahalanobis2: None,
            zero_rate_min_run_s: 0.5,
            zero_rate_early_max_rate_rad_s: 2.5f64.to_radians(),
            heading_hold_sigma_rad: 0.2f64.to_radians(),
            heading_hold_keeps_position: false,
            zero_rate_keeps_position: false,
            heading_hold_max_rate_rad_s: 2.0f64.to_radians(),
            zero_rate_update: true,
            zero_rate_sigma_rad_s: 0.005,
            zero_rate_max_rate_rad_s: 5.0f64.to_radians(),
            stand_hold: false,
            stand_hold_turn_rad: 20.0f64.to_radians(),
            mag_heading_hold_sigma_rad: 0.0,
            mag_heading_hold_interval_s: 0.5,
            mag_heading_hold_settle_s: 1.0,
            mag_heading_hold_radius_m: 1.0,
            mag_heading_hold_min_horizontal_ut: 5.0,
            static_update_interval_s: 0.1,
            stand_bias_sigma_rad_s: 0.0,
            stand_bias_min_s: 10.0,
            stand_bias_skip_s: 3.0,
            stand_bias_max_rate_rad_s: 1.0f64.to_radians(),
            align_window_s: 1.0,
            step_gate_mahalanobis2: 16.27,
            step_sigma_adapt_strides: 0.0,
            step_sigma_adapt_memory_m: 0.0,
            step_sigma_adapt_keep_on_reset: false,
            step_sigma_adapt_skip_after_gap: 0,
            step_sigma_adapt_skip_after_reset: 0,
            step_sigma_adapt_skip_after_fix: 0,
            step_sigma_adapt_max_filter_share: 0.0,
            step_sigma_adapt_floor_after_m: 0.0,
            step_sigma_adapt_floor_after_gap: false,
            step_sigma_adapt_limits: [0.5, 2.0],
            step_sigma_adapt_lateral_limits: [0.5, 2.0],
            no_step_timeout_s: 4.0,
            no_step_sigma_m_s: 0.3,
            tilt_tracker_tau_s: 1.5,
            tilt_sigma_rad: 3.0f64.to_radians(),
            relevel_on_reset: true,
            no_step_update_interval_s: 0.5,
            gravity_m_s2: STANDARD_GRAVITY_M_S2,
            mag_bias_ut: [0.0; 3],
            mag_max_extrapolation_s: 0.1,
            max_imu_gap_s: 0.5,
            gap_speed_sigma_m_s: 1.0,
            gap_turn_rate_sigma_rad_s: 0.3,
            gap_mag_turn: GapMagTurnConfig::default(),
            gap_field_continuity_ut: Some(3.0),
            gap_accel_continuity_m_s2: Some(0.8),
            gap_continuity_min_s: 5.0,
            stand_mag: StandMagConfig::default(),
            fault_tilt_sigma_rad: 3.0f64.to_radians(),
            clip_run: 10,
            clip_min_accel_m_s2: 1.1 * STANDARD_GRAVITY_M_S2,
            clip_min_gyro_rad_s: 0.3,
            clip_clear_s: 1.0,
            gyro_clip_tilt_sigma_rad: 10.0f64.to_radians(),
            cov_interval_s: 0.05,
            step_scale_gain: 0.03,
            step_scale_limits: [0.8, 1.25],
            step_scale_forget_per_m: 0.0,
            step_scale_max_rel: 0.0,
            step_scale_adapt_block_m: 0.0,
            step_scale_adapt_rate: 0.25,
            step_scale_adapt_bias: 0.3,
            step_scale_adapt_gain_limits: [0.005, 0.06],
            step_scale_adapt_restart_m: 5.0,
            step_scale_adapt_spread_ref: 0.0,
            step_scale_adapt_spread_blocks: 5.0,
            pos_noise_m_per_sqrt_m: 0.2,
            heading_noise_rad_per_sqrt_m: 0.0,
            heading_noise_max_sigma_rad: 0.0,
            heading_noise_rad_per_sqrt_rad: 0.0,
            heading_noise_shadow: false,
            heading_noise_shadow_max_sigma_rad: 0.0,
            heading_noise_shadow_gain: false,
            heading_noise_shadow_gain_steps: None,
            stand_turn_sigma_rad: 0.0,
            stand_turn_sigma_per_rad: 0.0,
            stand_turn_sigma_per_sqrt_s: 0.0,
            stand_turn_min_s: 3.0,
            stand_turn_window_s: 5.0,
            stand_turn_min_rad: std::f64::consts::FRAC_PI_2,
            stand_turn_delay_strides: 2,
            walk_axis: WalkAxisConfig::default(),
            turn_zupt_threshold: 5.0,
            turn_zupt_after_s: 0.7,
            turn_zupt_sigma_m_s: 0.1,
            turn_zupt_velocity_only: false,
            turn_zupt_spread_only: true,
            upright_frame_pitch_deg: Some(75.0),
            upright_frame_mode: UprightFrameMode::Quarter,
            upright_frame_late: true,
            upright_frame_release_deg: Some(55.0),
            upright_frame_tau_s: 3.0,
            axis_turn: true,
            axis_turn_max_off_deg: 30.0,
            axis_turn_min_lead: 0.05,
            axis_turn_strides: 1,
            axis_turn_min_coherence: 0.6,
            axis_turn_once: true,
            axis_turn_move_track: true,
            axis_turn_ins_level: true,
            step_update_transition: true,
            step_update_transition_biases: true,
            step_update_transition_attitude: true,
            step_update_transition_second_order: false,
        }
    }
}

impl PdrConfig {
    /// The defaults with a gyro noise density of 0.003 rad/s/√Hz instead of 0.03 °/s/√Hz
    /// (5.2e-4 rad/s/√Hz): a phone held in the hand has gyro scale and g-sensitivity
    /// errors and tremor that the sensor's white noise does not describe; with the
    /// tight default the filter trusts its attitude too much and the tilt and step
    /// updates cannot pull a drifting roll back (IPIN trial 2 rep 2: roll +14° against
    /// ~0°, the velocity 30° off the heading). On the real logs (`magloc eval`, INS,
    /// `{"navigator":{"pdr":{"noise":{"gyro_noise_rad_s_sqrt_hz":0.003}}}}`): ILC F1 mean
    /// 6.08 → 5.05 m, F2 7.13 → 5.90 m, IPIN mean 4.55 m on the 15 of 20 logs that run.
    /// Not the default because the synthetic buildings, whose gyro is exactly white, get
    /// slightly worse (see docs/results.md).
    pub fn handheld_phone() -> Self {
        let mut c = Self::default();
        c.noise.gyro_noise_rad_s_sqrt_hz = 0.003;
        c
    }
}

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

use nalgebra::{Matrix3, Vector3};
use serde::{Deserialize, Serialize};

use crate::attitude::{
    c_nb_from_euler, heading_jacobian, roll_pitch_from_specific_force, wrap_angle,
    STANDARD_GRAVITY_M_S2,
};
use crate::detect::{StaticConfig, StaticDetector, StepConfig, StepDetector};
use crate::ekf::{CovarianceForm, ErrorEkf, ImuNoise, InitialSigmas, ATT, BA, BG, POS, VEL};
use crate::error::{check_finite, InsPdrError, Result};
use crate::gait_axis::GaitAxis;
use crate::gap_turn::{turn_between, DeferredTurn, GapMagTurn, GapMagTurnConfig};
use crate::mag::field_feature;
use crate::mech::Ins;
use crate::stand_mag::{StandMag, StandMagConfig};
use crate::types::{ImuSample, MagSample};
use crate::updates::{self, StepFrame, StepVelocityAccumulator, StepVelocitySigmas};
use crate::walk_axis::{WalkAxis, WalkAxisConfig};

/// The adaptive gain of the step-length scale (`PdrConfig::step_scale_adapt_block_m`):
/// the current block's summed along-track corrections and path, the previous block's
/// relative misclosure, the gain, and counts of blocks judged and restarts.
#[derive(Debug, Clone, Copy, PartialEq)]
struct ScaleAdapt {
    gain: f64,
    along_m: f64,
    dist_m: f64,
    prev: Option<f64>,
    /// Mean square of the blocks' misclosures (the spread rule), `None` until set.
    ms: Option<f64>,
    blocks: u64,
    restarts: u64,
}

impl ScaleAdapt {
    fn new(gain: f64) -> Self {
        Self {
            gain,
            along_m: 0.0,
            dist_m: 0.0,
            prev: None,
            ms: None,
            blocks: 0,
            restarts: 0,
        }
    }

    /// Takes one fix's along-track correction `along_m` over `dist_m` walked since the
    /// previous fix and returns the gain for this fix's scale update (the gain before
    /// the block the fix closes is judged, so a fix never sets its own gain).
    fn take(&mut self, cfg: &PdrConfig, along_m: f64, dist_m: f64) -> f64 {
        let restart = cfg.step_scale_adapt_restart_m;
        if restart > 0.0 && dist_m > restart {
            self.gain = self.gain.max(cfg.step_scale_gain);
            self.along_m = 0.0;
            self.dist_m = 0.0;
            self.prev = None;
            self.ms = None;
            self.restarts += 1;
        }
        let gain = self.gain;
        self.along_m += along_m;
        self.dist_m += dist_m;
        if self.dist_m >= cfg.step_scale_adapt_block_m {
            let b = self.along_m / self.dist_m;
            let reference = cfg.step_scale_adapt_spread_ref;
            if reference > 0.0 {
                let ms = self.ms.unwrap_or(reference * reference);
                let ms = ms + (b * b - ms) / cfg.step_scale_adapt_spread_blocks.max(1.0);
                self.ms = Some(ms);
                let [lo, hi] = cfg.step_scale_adapt_gain_limits;
                self.gain = (cfg.step_scale_gain * ms.sqrt() / reference).clamp(lo, hi);
            } else if let Some(p) = self.prev {
                let agree = if b * p > 0.0 {
                    1.0
                } else if b * p < 0.0 {
                    -1.0
                } else {
                    0.0
                };
                let [lo, hi] = cfg.step_scale_adapt_gain_limits;
                let f = (cfg.step_scale_adapt_rate * (agree - cfg.step_scale_adapt_bias)).exp();
                self.gain = (self.gain * f).clamp(lo, hi);
            }
            self.prev = Some(b);
            self.blocks += 1;
            self.along_m = 0.0;
            self.dist_m = 0.0;
        }
        gain
    }
}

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

    /// Checks that every sigma, rate, interval and window is finite and positive (the
    /// Weinberg K and gravity too). [`Pdr::new`] calls it.
    pub fn validate(&self) -> Result<()> {
        let n = &self.noise;
        let i = &self.initial_sigmas;
        let st = &self.static_detector;
        let sp = &self.step;
        let ss = &self.step_sigmas;
        let positive = [
            ("noise.gyro_noise_rad_s_sqrt_hz", n.gyro_noise_rad_s_sqrt_hz),
            ("noise.accel_noise_m_s2_sqrt_hz", n.accel_noise_m_s2_sqrt_hz),
            (
                "noise.gyro_bias_rw_rad_s_sqrt_s",
                n.gyro_bias_rw_rad_s_sqrt_s,
            ),
            (
                "noise.accel_bias_rw_m_s2_sqrt_s",
                n.accel_bias_rw_m_s2_sqrt_s,
            ),
            ("initial_sigmas.pos_m", i.pos_m),
            ("initial_sigmas.vel_m_s", i.vel_m_s),
            ("initial_sigmas.roll_pitch_rad", i.roll_pitch_rad),
            ("initial_sigmas.heading_rad", i.heading_rad),
            ("initial_sigmas.gyro_bias_rad_s", i.gyro_bias_rad_s),
            ("initial_sigmas.accel_bias_m_s2", i.accel_bias_m_s2),
            ("static_detector.window_s", st.window_s),
            ("static_detector.gyro_sigma_rad_s", st.gyro_sigma_rad_s),
            ("static_detector.accel_sigma_m_s2", st.accel_sigma_m_s2),
            ("static_detector.threshold", st.threshold),
            ("static_detector.gravity_m_s2", st.gravity_m_s2),
            ("step.lowpass_hz", sp.lowpass_hz),
            ("step.min_interval_s", sp.min_interval_s),
            ("step.max_interval_s", sp.max_interval_s),
            ("step.weinberg_k", sp.weinberg_k),
            ("step.gravity_m_s2", sp.gravity_m_s2),
            ("step_sigmas.forward_m_s", ss.forward_m_s),
            ("step_sigmas.lateral_m_s", ss.lateral_m_s),
            ("step_sigmas.vertical_m_s", ss.vertical_m_s),
            ("zupt_sigma_m_s", self.zupt_sigma_m_s),
            ("heading_hold_sigma_rad", self.heading_hold_sigma_rad),
            (
                "heading_hold_max_rate_rad_s",
                self.heading_hold_max_rate_rad_s,
            ),
            ("zero_rate_sigma_rad_s", self.zero_rate_sigma_rad_s),
            ("gravity_m_s2", self.gravity_m_s2),
            ("step_gate_mahalanobis2", self.step_gate_mahalanobis2),
            ("no_step_timeout_s", self.no_step_timeout_s),
            ("no_step_sigma_m_s", self.no_step_sigma_m_s),
            ("tilt_tracker_tau_s", self.tilt_tracker_tau_s),
            ("tilt_sigma_rad", self.tilt_sigma_rad),
            ("no_step_update_interval_s", self.no_step_update_interval_s),
            ("max_imu_gap_s", self.max_imu_gap_s),
            (
                "mag_heading_hold_interval_s",
                self.mag_heading_hold_interval_s,
            ),
            ("mag_heading_hold_radius_m", self.mag_heading_hold_radius_m),
            ("gap_speed_sigma_m_s", self.gap_speed_sigma_m_s),
            ("gap_turn_rate_sigma_rad_s", self.gap_turn_rate_sigma_rad_s),
            ("gap_mag_turn.window_s", self.gap_mag_turn.window_s),
            ("gap_mag_turn.sigma_rad", self.gap_mag_turn.sigma_rad),
            ("stand_mag.window_s", self.stand_mag.window_s),
            ("stand_mag.sigma_rad", self.stand_mag.sigma_rad),
            (
                "stand_mag.max_correction_rad",
                self.stand_mag.max_correction_rad,
            ),
            (
                "stand_mag.max_field_change_ut",
                self.stand_mag.max_field_change_ut,
            ),
            ("fault_tilt_sigma_rad", self.fault_tilt_sigma_rad),
            ("clip_min_accel_m_s2", self.clip_min_accel_m_s2),
            ("clip_min_gyro_rad_s", self.clip_min_gyro_rad_s),
            ("clip_clear_s", self.clip_clear_s),
            ("gyro_clip_tilt_sigma_rad", self.gyro_clip_tilt_sigma_rad),
            ("turn_zupt_sigma_m_s", self.turn_zupt_sigma_m_s),
            ("axis_turn_max_off_deg", self.axis_turn_max_off_deg),
            ("walk_axis.memory_strides", self.walk_axis.memory_strides),
            (
                "step_scale_adapt_spread_blocks",
                self.step_scale_adapt_spread_blocks,
            ),
            ("walk_axis.min_axis_ratio", self.walk_axis.min_axis_ratio),
            (
                "walk_axis.max_misalignment_rad",
                self.walk_axis.max_misalignment_rad,
            ),
        ];
        for (name, v) in positive {
            if !(v.is_finite() && v > 0.0) {
                return Err(InsPdrError::InvalidInput(format!(
                    "config {name} = {v} must be finite and positive"
                )));
            }
        }
        for (name, v) in [
            ("gap_field_continuity_ut", self.gap_field_continuity_ut),
            ("gap_accel_continuity_m_s2", self.gap_accel_continuity_m_s2),
        ] {
            if v.is_some_and(|v| !(v.is_finite() && v >= 0.0)) {
                return Err(InsPdrError::InvalidInput(format!(
                    "config {name} = {v:?} must be finite and non-negative"
                )));
            }
        }
        let non_negative = [
            ("gap_continuity_min_s", self.gap_continuity_min_s),
            ("step.min_peak_m_s2", sp.min_peak_m_s2),
            ("step.min_amplitude_m_s2", sp.min_amplitude_m_s2),
            ("static_update_interval_s", self.static_update_interval_s),
            ("align_window_s", self.align_window_s),
            ("mag_max_extrapolation_s", self.mag_max_extrapolation_s),
            ("cov_interval_s", self.cov_interval_s),
            ("step_scale_gain", self.step_scale_gain),
            ("turn_zupt_threshold", self.turn_zupt_threshold),
            ("axis_turn_min_lead", self.axis_turn_min_lead),
            ("axis_turn_min_coherence", self.axis_turn_min_coherence),
            ("turn_zupt_after_s", self.turn_zupt_after_s),
            ("step_scale_forget_per_m", self.step_scale_forget_per_m),
            (
                "gap_mag_turn.sigma_rad_per_m",
                self.gap_mag_turn.sigma_rad_per_m,
            ),
            ("stand_mag.settle_s", self.stand_mag.settle_s),
            ("stand_mag.end_guard_s", self.stand_mag.end_guard_s),
            (
                "stand_mag.gyro_sigma_rad_s",
                self.stand_mag.gyro_sigma_rad_s,
            ),
            ("stand_mag.min_stand_s", self.stand_mag.min_stand_s),
            (
                "stand_mag.turn_reference_max_change_ut",
                self.stand_mag.turn_reference_max_change_ut,
            ),
            (
                "stand_mag.turn_reference_s",
                self.stand_mag.turn_reference_s.unwrap_or(0.0),
            ),
            ("step_scale_max_rel", self.step_scale_max_rel),
            ("step_scale_adapt_block_m", self.step_scale_adapt_block_m),
            ("step_scale_adapt_rate", self.step_scale_adapt_rate),
            (
                "step_scale_adapt_restart_m",
                self.step_scale_adapt_restart_m,
            ),
            (
                "step_scale_adapt_spread_ref",
                self.step_scale_adapt_spread_ref,
            ),
            (
                "mag_heading_hold_sigma_rad",
                self.mag_heading_hold_sigma_rad,
            ),
            ("mag_heading_hold_settle_s", self.mag_heading_hold_settle_s),
            (
                "mag_heading_hold_min_horizontal_ut",
                self.mag_heading_hold_min_horizontal_ut,
            ),
            ("pos_noise_m_per_sqrt_m", self.pos_noise_m_per_sqrt_m),
            (
                "heading_noise_rad_per_sqrt_m",
                self.heading_noise_rad_per_sqrt_m,
            ),
            (
                "heading_noise_max_sigma_rad",
                self.heading_noise_max_sigma_rad,
            ),
            (
                "heading_noise_rad_per_sqrt_rad",
                self.heading_noise_rad_per_sqrt_rad,
            ),
            (
                "heading_noise_shadow_max_sigma_rad",
                self.heading_noise_shadow_max_sigma_rad,
            ),
            ("stand_turn_sigma_rad", self.stand_turn_sigma_rad),
            ("stand_turn_sigma_per_rad", self.stand_turn_sigma_per_rad),
            (
                "stand_turn_sigma_per_sqrt_s",
                self.stand_turn_sigma_per_sqrt_s,
            ),
            ("stand_turn_min_s", self.stand_turn_min_s),
            ("stand_turn_min_rad", self.stand_turn_min_rad),
            ("stand_turn_window_s", self.stand_turn_window_s),
            ("stand_bias_sigma_rad_s", self.stand_bias_sigma_rad_s),
            ("stand_hold_turn_rad", self.stand_hold_turn_rad),
            ("stand_bias_min_s", self.stand_bias_min_s),
            ("stand_bias_skip_s", self.stand_bias_skip_s),
            ("stand_bias_max_rate_rad_s", self.stand_bias_max_rate_rad_s),
            ("walk_axis.restart_after_s", self.walk_axis.restart_after_s),
            (
                "walk_axis.unsettled_lateral_sigma_m_s",
                self.walk_axis.unsettled_lateral_sigma_m_s,
            ),
        ];
        for (name, v) in non_negative {
            if !(v.is_finite() && v >= 0.0) {
                return Err(InsPdrError::InvalidInput(format!(
                    "config {name} = {v} must be finite and non-negative"
                )));
            }
        }
        check_finite("config mag_bias_ut", &self.mag_bias_ut)?;
        let [lo, hi] = self.step_scale_limits;
        if !(lo.is_finite() && hi.is_finite() && lo > 0.0 && lo <= 1.0 && hi >= 1.0) {
            return Err(InsPdrError::InvalidInput(format!(
                "config step_scale_limits = [{lo}, {hi}] must bracket 1 and be positive"
            )));
        }
        let [glo, ghi] = self.step_scale_adapt_gain_limits;
        if !(glo.is_finite() && ghi.is_finite() && glo >= 0.0 && glo <= ghi) {
            return Err(InsPdrError::InvalidInput(format!(
                "config step_scale_adapt_gain_limits = [{glo}, {ghi}] must be finite, \
                 non-negative and ordered"
            )));
        }
        if !self.step_scale_adapt_bias.is_finite() {
            return Err(InsPdrError::InvalidInput(
                "config step_scale_adapt_bias must be finite".into(),
            ));
        }
        if self.axis_turn_strides == 0 {
            return Err(InsPdrError::InvalidInput(
                "config axis_turn_strides must be at least 1".into(),
            ));
        }
        if self.steps_per_update == 0 {
            return Err(InsPdrError::InvalidInput(
                "config steps_per_update must be at least 1".into(),
            ));
        }
        if let StepFrame::Body { forward_b } = self.step_frame {
            check_finite("config step_frame forward axis", &forward_b)?;
            if forward_b.iter().map(|v| v * v).sum::<f64>() < 1e-12 {
                return Err(InsPdrError::InvalidInput(
                    "config step_frame forward axis is zero".into(),
                ));
            }
        }
        for (name, d) in [
            ("upright_frame_pitch_deg", self.upright_frame_pitch_deg),
            ("upright_frame_release_deg", self.upright_frame_release_deg),
        ] {
            if let Some(d) = d {
                if !(d.is_finite() && d > 0.0 && d < 90.0) {
                    return Err(InsPdrError::InvalidInput(format!(
                        "config {name} = {d} must be in (0, 90)"
                    )));
                }
            }
        }
        if self.axis_turn_max_off_deg >= 45.0 {
            return Err(InsPdrError::InvalidInput(format!(
                "config axis_turn_max_off_deg = {} must be below 45",
                self.axis_turn_max_off_deg
            )));
        }
        if !(self.upright_frame_tau_s.is_finite() && self.upright_frame_tau_s >= 0.0) {
            return Err(InsPdrError::InvalidInput(format!(
                "config upright_frame_tau_s = {} must be finite and not negative",
                self.upright_frame_tau_s
            )));
        }
        Ok(())
    }
}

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

/// Gyro-stabilised gravity tracker of the initial alignment.
#[derive(Debug, Clone, Copy)]
struct Aligning {
    /// Low-passed specific force in the current body frame, m/s² (zero before the first
    /// sample).
    g_b: Vector3<f64>,
    /// Time of the first and of the last sample, s.
    t0_s: f64,
    t_last_s: f64,
    n: usize,
}

impl Aligning {
    /// Adds a sample: rotates the estimate with the body (`ġ_b = −ω × g_b`), then pulls
    /// it towards the measured specific force with time constant `tau_s`. Over an
    /// interval longer than `max_gap_s` the gyro says nothing about the rotation: the
    /// estimate is held (like the INS attitude over a bridged gap).
    fn push(&mut self, s: &ImuSample, tau_s: f64, max_gap_s: f64) {
        self.push_holding(s, tau_s, max_gap_s, Clipped::default());
    }

    /// [`Aligning::push`] that holds the rotation over a clipped gyro sample and the pull
    /// towards the specific force over a clipped accelerometer sample.
    fn push_holding(&mut self, s: &ImuSample, tau_s: f64, max_gap_s: f64, clipped: Clipped) {
        let f = Vector3::from(s.accel_m_s2);
        if self.n == 0 {
            self.t0_s = s.t_s;
            self.g_b = f;
        } else {
            let dt = (s.t_s - self.t_last_s).max(0.0);
            let dt = if dt > max_gap_s { 0.0 } else { dt };
            if !clipped.gyro {
                let w = Vector3::from(s.gyro_rad_s);
                let rot = nalgebra::Rotation3::from_scaled_axis(-w * dt);
                self.g_b = rot * self.g_b;
            }
            if !clipped.accel {
                let alpha = dt / (tau_s + dt);
                self.g_b += alpha * (f - self.g_b);
            }
        }
        self.t_last_s = s.t_s;
        self.n += 1;
    }
}

/// Which sensors of a sample are clipped.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
struct Clipped {
    accel: bool,
    gyro: bool,
}

/// Runs of identical large values per axis (see [`PdrConfig::clip_run`]).
#[derive(Debug, Clone, Copy, Default)]
struct ClipWatch {
    last: [f64; 6],
    run: [usize; 6],
    /// Time of each run's first sample, s.
    run_start_s: [f64; 6],
}

impl ClipWatch {
    fn push(&mut self, s: &ImuSample, cfg: &PdrConfig) -> Clipped {
        let mut out = Clipped::default();
        if cfg.clip_run == 0 {
            return out;
        }
        for k in 0..6 {
            let (v, min) = if k < 3 {
                (s.accel_m_s2[k], cfg.clip_min_accel_m_s2)
            } else {
                (s.gyro_rad_s[k - 3], cfg.clip_min_gyro_rad_s)
            };
            self.run[k] = if v.abs() >= min && v == self.last[k] {
                self.run[k] + 1
            } else {
                self.run_start_s[k] = s.t_s;
                1
            };
            self.last[k] = v;
            if self.run[k] >= cfg.clip_run {
                if k < 3 {
                    out.accel = true;
                } else {
                    out.gyro = true;
                }
            }
        }
        out
    }

    /// First sample of the earliest gyro run long enough to be clipping, s (infinite
    /// without one).
    fn gyro_run_start_s(&self, cfg: &PdrConfig) -> f64 {
        (3..6)
            .filter(|&k| self.run[k] >= cfg.clip_run)
            .map(|k| self.run_start_s[k])
            .fold(f64::INFINITY, f64::min)
    }
}

/// A clipping episode of one sensor in progress.
#[derive(Debug, Clone, Copy)]
struct ClipEpisode {
    start_s: f64,
    last_clipped_s: f64,
}

impl ClipEpisode {
    /// Records a sample of the sensor (clipped or not) into the episode slot; returns
    /// the episode's length, s, when it ends at this sample.
    fn track(slot: &mut Option<Self>, clipped: bool, t_s: f64, clear_s: f64) -> Option<f64> {
        if clipped {
            let ep = slot.get_or_insert(ClipEpisode {
                start_s: t_s,
                last_clipped_s: t_s,
            });
            ep.last_clipped_s = t_s;
            return None;
        }
        let ep = (*slot)?;
        if t_s - ep.last_clipped_s < clear_s {
            return None;
        }
        *slot = None;
        Some(ep.last_clipped_s - ep.start_s + clear_s)
    }
}

/// Zeroes the velocity's covariances with the other states (after a flush), so that a
/// zero-velocity pseudo-measurement corrects the velocity alone.
fn decorrelate_velocity(ekf: &mut ErrorEkf) {
    ekf.modify_each(|p, _| {
        for k in VEL.clone() {
            let d = p[(k, k)];
            p.row_mut(k).fill(0.0);
            p.column_mut(k).fill(0.0);
            p[(k, k)] = d;
        }
    });
}

/// The stand heading hold in progress (`PdrConfig::stand_hold`).
#[derive(Debug, Clone, Copy)]
struct StandHold {
    heading_store_rad: f64,
    last_update_s: f64,
}

#[derive(Debug, Clone, Copy)]
struct StaticRun {
    start_s: f64,
    heading_store_rad: f64,
    /// Heading variance when the heading was stored, rad² (and the shadow's).
    heading_var_store_rad2: [f64; 2],
    last_update_s: f64,
}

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

/// The virtual upright frame of [`PdrConfig::upright_frame_pitch_deg`] (not levelled):
/// `(x, y, z) → (x, −z, y)`, a rotation of −90° about x. Multiplying by it is exact (a
/// signed permutation).
pub const UPRIGHT_FRAME: Matrix3<f64> = Matrix3::new(1.0, 0.0, 0.0, 0.0, 0.0, -1.0, 0.0, 1.0, 0.0);

fn turn3(r: &Option<Matrix3<f64>>, v: [f64; 3]) -> [f64; 3] {
    match r {
        Some(r) => (r * Vector3::from(v)).into(),
        None => v,
    }
}

/// The turn of the walking axis's frame ([`PdrConfig::axis_turn`]): `v_v = Rz(−k·90°) v`,
/// so that body +y turned by `k · 90°` about z becomes virtual +y. A signed permutation.
pub fn quarter_turn(k: u8) -> Matrix3<f64> {
    match k % 4 {
        0 => Matrix3::identity(),
        1 => Matrix3::new(0.0, 1.0, 0.0, -1.0, 0.0, 0.0, 0.0, 0.0, 1.0),
        2 => Matrix3::new(-1.0, 0.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, 1.0),
        _ => Matrix3::new(0.0, -1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0),
    }
}

/// `a · b` of optional rotations (`None` = identity).
fn compose(a: &Option<Matrix3<f64>>, b: &Option<Matrix3<f64>>) -> Option<Matrix3<f64>> {
    match (a, b) {
        (Some(a), Some(b)) => Some(a * b),
        (Some(r), None) | (None, Some(r)) => Some(*r),
        (None, None) => None,
    }
}

/// The body frame of the navigation turns by `r` (`v_new = r v_old`): the INS attitude,
/// its bias estimates and their covariance blocks ([`Ins::turn_body`]). With
/// `keep_heading`, the solution then turns about the vertical so that the new body +y
/// has the old one's heading: attitude, velocity and their error blocks turn with it.
/// Returns that turn, rad (0 without).
fn turn_nav(ins: &mut Ins, ekf: &mut ErrorEkf, r: &Matrix3<f64>, keep_heading: bool) -> f64 {
    let mut turn = 0.0;
    let heading_before = ins.heading_rad();
    ins.turn_body(r);
    let mut t = crate::ekf::StateCov::identity();
    t.fixed_view_mut::<3, 3>(BG.start, BG.start).copy_from(r);
    t.fixed_view_mut::<3, 3>(BA.start, BA.start).copy_from(r);
    if keep_heading {
        let d = wrap_angle(heading_before - ins.heading_rad());
        turn = d;
        ins.turn_about_vertical(d);
        let rz = *nalgebra::Rotation3::from_axis_angle(&Vector3::z_axis(), d).matrix();
        t.fixed_view_mut::<3, 3>(VEL.start, VEL.start)
            .copy_from(&rz);
        t.fixed_view_mut::<3, 3>(ATT.start, ATT.start)
            .copy_from(&rz);
    }
    ekf.modify_each(|p, _| *p = t * *p * t.transpose());
    turn
}

/// The quarter `k` ([`PdrConfig::axis_turn`]) that a stride's gait lead vector
/// `[right, forward]` ([`GaitAxis::end_stride`]) points along, CCW from forward, when it
/// is at least `min_lead` long and within `max_off_rad` of it.
fn axis_vote(lead: [f64; 2], min_lead: f64, max_off_rad: f64) -> Option<u8> {
    let [r, f] = lead;
    if !(r.hypot(f) >= min_lead) {
        return None;
    }
    let alpha = (-r).atan2(f);
    let q = (alpha / std::f64::consts::FRAC_PI_2).round();
    if (alpha - q * std::f64::consts::FRAC_PI_2).abs() > max_off_rad {
        return None;
    }
    Some((q as i64).rem_euclid(4) as u8)
}

/// A vote of [`PdrConfig::axis_turn`] in progress.
#[derive(Debug, Clone, Copy, Default)]
struct AxisCollect {
    /// The quarter the strides so far voted for, and how many.
    k: u8,
    n: usize,
    /// Horizontal position at the start of the first stride (or the reset, if later), m.
    anchor_m: [f64; 2],
}

/// The parts of a [`Pdr`] that a turn of the body frame changes.
struct TurnParts<'a> {
    ins: &'a mut Ins,
    ekf: &'a mut ErrorEkf,
    gravity: &'a mut Aligning,
    static_det: &'a mut StaticDetector,
}

/// Turns the running PDR's body frame by `r` ([`turn_nav`]), with the gravity tracker
/// and the static window.
/// Returns the turn about the vertical, rad (0 without `keep_heading`).
fn turn_axis(p: TurnParts<'_>, r: &Matrix3<f64>, keep_heading: bool) -> f64 {
    let d = turn_nav(p.ins, p.ekf, r, keep_heading);
    p.gravity.g_b = r * p.gravity.g_b;
    p.static_det.turn_frame(|v| r * v);
    d
}

/// The IMU sample `s` with its gyro and accelerometer vectors turned by `r`.
fn turn_imu(r: &Matrix3<f64>, s: &ImuSample) -> ImuSample {
    ImuSample {
        t_s: s.t_s,
        gyro_rad_s: (r * Vector3::from(s.gyro_rad_s)).into(),
        accel_m_s2: (r * Vector3::from(s.accel_m_s2)).into(),
    }
}

/// Sums over the epochs of a stand without steps, for the stand bias update: time, body
/// up direction and raw vertical rate, with a snapshot `stand_bias_skip_s` old.
#[derive(Debug, Clone, Copy, Default)]
struct StandSums {
    t_s: f64,
    up_b: Vector3<f64>,
    rate_rad_s: f64,
    n: usize,
    /// Summed epoch durations, s.
    dur_s: f64,
}

#[derive(Debug, Clone, Copy, Default)]
struct StandBias {
    now: StandSums,
    /// Snapshots of `now`, the older at least `stand_bias_skip_s` old.
    older: StandSums,
    newer: StandSums,
    /// Time of the first epoch summed, s.
    start_s: f64,
}

/// A stand, for the magnetic heading hold.
#[derive(Debug, Clone, Copy)]
struct Stand {
    /// First static epoch of the stand, s.
    start_s: f64,
    /// Horizontal INS position at the stand's start, m.
    pos_m: [f64; 2],
    /// Direction of the horizontal n-frame field of reference, rad (`None` until the
    /// first magnetometer sample after `mag_heading_hold_settle_s`).
    field_dir_rad: Option<f64>,
    /// Heading variance at the stand's start, rad² (restored at its end), and the
    /// shadow's.
    heading_var_rad2: [f64; 2],
    last_update_s: f64,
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

    /// [`PdrConfig::upright_frame_pitch_deg`]: given the specific force at rest `g_b`
    /// (phone frame), switches to the virtual upright frame when the up-component of
    /// body +y is above the threshold, turning the body-frame state kept so far; returns
    /// `g_b` in the chosen frame.
    fn choose_frame(&mut self, g_b: Vector3<f64>) -> Vector3<f64> {
        let Some(deg) = self.cfg.upright_frame_pitch_deg else {
            return g_b;
        };
        let n = g_b.norm();
        if self.upright.is_some() || !(n > 0.0) || g_b.y / n <= deg.to_radians().sin() {
            return g_b;
        }
        self.enter_frame(g_b)
    }

    /// Switches to the virtual frame of `upright_frame_mode` for the specific force at
    /// rest `g_b` (the walking axis's frame, i.e. the phone's unless
    /// [`PdrConfig::axis_turn`] turned it), turning the tracker and the static window;
    /// returns `g_b` in the new frame (unchanged if the frame is undefined).
    fn enter_frame(&mut self, g_b: Vector3<f64>) -> Vector3<f64> {
        let n = g_b.norm();
        // The phone turned about x by −a: v_v = (x, c y − s z, s y + c z), (c, s) =
        // (cos a, sin a); a = 90° is `UPRIGHT_FRAME`.
        let about_x = |a: f64| {
            let (s, c) = a.sin_cos();
            Matrix3::new(1.0, 0.0, 0.0, 0.0, c, -s, 0.0, s, c)
        };
        let r = match self.cfg.upright_frame_mode {
            UprightFrameMode::Quarter => UPRIGHT_FRAME,
            UprightFrameMode::Half => about_x(std::f64::consts::FRAC_PI_4),
            UprightFrameMode::Pitch => about_x(g_b.y.atan2(g_b.z)),
            UprightFrameMode::Level => {
                // z_v up, y_v along the horizontal part of y_b − z_b (forward from flat
                // to past upright), x_v = y_v × z_v; rows of R in phone coordinates.
                let up = g_b / n;
                let d = Vector3::new(0.0, 1.0, -1.0);
                let h = d - up * up.dot(&d);
                if !(h.norm() > 1e-6) {
                    return g_b;
                }
                let y = h.normalize();
                let x = y.cross(&up);
                Matrix3::from_rows(&[x.transpose(), y.transpose(), up.transpose()])
            }
        };
        self.upright = Some(r);
        self.frame = compose(&self.upright, &self.axis);
        self.upright_switches += 1;
        self.gravity.g_b = r * self.gravity.g_b;
        self.static_det.turn_frame(|v| r * v);
        r * g_b
    }

    /// [`PdrConfig::upright_frame_late`]: switches the frame in or out at this epoch
    /// when the low-passed up-component of the phone's +y crosses the thresholds: the
    /// INS attitude, biases and their covariance turn with it, and the stride, heading
    /// holds and stand in progress are dropped. Returns this epoch's sample (`s`, in the
    /// frame before) in the new frame when it switched.
    fn turn_late(&mut self, s: &ImuSample) -> Option<ImuSample> {
        if !self.cfg.upright_frame_late
            || self.gravity.t_last_s - self.gravity.t0_s < self.cfg.tilt_tracker_tau_s
        {
            return None;
        }
        // The up-component of the phone's +y (the walking axis's, with `axis_turn`),
        // low-passed (`upright_frame_tau_s`).
        let g_phone = match self.upright {
            Some(f) => f.transpose() * self.gravity.g_b,
            None => self.gravity.g_b,
        };
        let n = g_phone.norm();
        if !(n > 0.0) {
            return None;
        }
        let y_up = g_phone.y / n;
        let (lp, t_prev) = self.upright_lp.get_or_insert((y_up, s.t_s));
        let dt = (s.t_s - *t_prev).clamp(0.0, self.cfg.max_imu_gap_s);
        *lp += dt / (self.cfg.upright_frame_tau_s + dt).max(1e-9) * (y_up - *lp);
        *t_prev = s.t_s;
        let lp = *lp;
        let r = match self.upright {
            None => {
                let on = self.cfg.upright_frame_pitch_deg?.to_radians().sin();
                if lp <= on {
                    return None;
                }
                // Turns the tracker and the static window.
                self.enter_frame(g_phone);
                self.upright?
            }
            Some(f) => {
                let off = self.cfg.upright_frame_release_deg?;
                let back = f.transpose();
                let g = g_phone;
                if lp >= off.to_radians().sin() {
                    return None;
                }
                self.upright = None;
                self.frame = self.axis;
                self.gravity.g_b = g;
                self.static_det.turn_frame(|v| back * v);
                back
            }
        };
        if let Some((ins, ekf)) = self.nav.as_mut() {
            turn_nav(ins, ekf, &r, false);
        }
        self.step_acc.reset();
        self.walk_axis.clear_stride();
        self.gait.clear_stride();
        self.last_step_peak_s = None;
        self.stride = (0, 0.0, 0.0);
        self.static_run = None;
        self.stand = None;
        self.stand_hold = None;
        self.stand_bias = None;
        Some(turn_imu(&r, s))
    }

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

    /// No [`PdrConfig::axis_turn`] votes until the next [`Pdr::reset_pose`]: for samples
    /// before the walk's start (an alignment phase, a calibration), whose walking
    /// direction nobody gives.
    pub fn hold_axis_votes(&mut self) {
        self.axis_held = true;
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

    fn start_nav(&mut self, t_s: f64, roll: f64, pitch: f64) -> Result<()> {
        let ins = Ins::new(
            t_s,
            self.init.pos_n_m,
            [0.0; 3],
            roll,
            pitch,
            self.init.heading_rad,
        )?
        .with_gravity(self.cfg.gravity_m_s2);
        let mut ekf = ErrorEkf::from_sigmas(&self.cfg.initial_sigmas, self.cfg.noise)?;
        if self.cfg.heading_noise_shadow {
            ekf.enable_shadow();
            ekf.set_shadow_gain(self.cfg.heading_noise_shadow_gain);
        }
        self.nav = Some((ins, ekf));
        self.last_constraint_s = t_s;
        Ok(())
    }

    /// Drops every step whose peak falls in `[t0_s, t1_s]` as if the detector had missed
    /// it (the paper's step-detection-failure experiment). May be called any number of
    /// times; intervals accumulate.
    pub fn suppress_steps(&mut self, t0_s: f64, t1_s: f64) {
        self.suppress.push((t0_s, t1_s));
    }

    /// Enables or disables step-velocity updates (steps are still reported).
    pub fn set_step_updates(&mut self, enabled: bool) {
        self.step_updates = enabled;
    }

    /// Number of steps accepted and suppressed so far.
    pub fn step_counts(&self) -> (usize, usize) {
        (self.steps_accepted, self.steps_suppressed)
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

    /// Sets the magnetometer hard-iron bias, µT.
    pub fn set_mag_bias(&mut self, bias_ut: [f64; 3]) {
        self.cfg.mag_bias_ut = bias_ut;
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

    /// Updates until the next call take their gate and gain from the shadow covariance
    /// (`Some(true)`), from the covariance (`Some(false)`), or as the PDR's own do
    /// (`None`: [`PdrConfig::heading_noise_shadow_gain`]) ([`ErrorEkf::set_shadow_gain`];
    /// nothing without a shadow or before alignment).
    pub fn set_shadow_gain(&mut self, on: Option<bool>) {
        let own = self.cfg.heading_noise_shadow_gain;
        if let Some((_, ekf)) = self.nav.as_mut() {
            ekf.set_shadow_gain(on.unwrap_or(own));
        }
    }

    /// Runs `f` on this PDR with the updates it makes taking their gate and gain from the
    /// shadow covariance (`on`) or from the covariance, then goes back to the PDR's own
    /// choice ([`Pdr::set_shadow_gain`] `Some(on)`, then `None`).
    pub fn with_shadow_gain<T>(&mut self, on: bool, f: impl FnOnce(&mut Self) -> T) -> T {
        self.set_shadow_gain(Some(on));
        let out = f(self);
        self.set_shadow_gain(None);
        out
    }

    /// [`Pdr::position_mahalanobis2_2d`] against the shadow covariance; `Ok(None)`
    /// without a shadow.
    pub fn position_mahalanobis2_2d_shadow(
        &self,
        pos_m: [f64; 2],
        cov_m2: [[f64; 2]; 2],
    ) -> Result<Option<f64>> {
        let (ins, ekf) = self.nav.as_ref().ok_or(InsPdrError::NotAligned)?;
        updates::position2_mahalanobis2_shadow(ins, ekf, pos_m, cov_m2)
    }

    /// Position (ENU m) and heading (rad): [`NavState::pos_n_m`] and
    /// [`NavState::heading_rad`] without the rest of the state (`None` before alignment).
    pub fn pose(&self) -> Option<([f64; 3], f64)> {
        self.nav
            .as_ref()
            .map(|(ins, _)| (ins.pos_n_m().into(), ins.heading_rad()))
    }

    /// Adds a sample of either kind.
    pub fn push(&mut self, s: &Sample) -> Result<Option<Output>> {
        Ok(match s {
            Sample::Imu(i) => self.push_imu(i)?.map(Output::Imu),
            Sample::Mag(m) => self.push_mag(m)?.map(Output::Mag),
        })
    }

    /// Adds an IMU sample; returns the state after this epoch (`None` while aligning).
    pub fn push_imu(&mut self, s: &ImuSample) -> Result<Option<ImuOutput>> {
        if let Some(t0) = self.last_imu_t_s {
            if !(s.t_s > t0) {
                return Err(InsPdrError::NonMonotonicTime {
                    t_s: s.t_s,
                    prev_t_s: t0,
                });
            }
        }
        check_finite("IMU sample", &[s.t_s])?;
        check_finite("IMU sample", &s.gyro_rad_s)?;
        check_finite("IMU sample", &s.accel_m_s2)?;
        self.last_imu_t_s = Some(s.t_s);
        // Clipping is per axis of the phone: watched before the virtual frame.
        let clipped = self.clip_watch.push(s, &self.cfg);
        let turned;
        let s = match &self.frame {
            Some(r) => {
                turned = turn_imu(r, s);
                &turned
            }
            None => s,
        };
        let accel_before_m_s2 = std::mem::replace(&mut self.last_accel_m_s2, s.accel_m_s2);
        let is_static = self.static_det.push(s);
        let step = self.step_det.push(s.t_s, &s.accel_m_s2);
        self.last_clipped = clipped;
        self.gravity.push_holding(
            s,
            self.cfg.tilt_tracker_tau_s,
            self.cfg.max_imu_gap_s,
            clipped,
        );

        if self.nav.is_none() {
            match (self.aligning.as_mut(), self.init.roll_pitch_rad) {
                (_, Some([r, p])) => {
                    let (r, p) = if self.cfg.upright_frame_pitch_deg.is_some() {
                        let c = c_nb_from_euler(r, p, self.init.heading_rad);
                        let up_b = c.row(2).transpose() * self.cfg.gravity_m_s2;
                        let g = self.choose_frame(up_b);
                        roll_pitch_from_specific_force(&[g.x, g.y, g.z], self.cfg.gravity_m_s2)?
                    } else {
                        (r, p)
                    };
                    self.start_nav(s.t_s, r, p)?;
                    return Ok(None);
                }
                (Some(a), None) => {
                    a.push(s, self.cfg.align_window_s / 3.0, self.cfg.max_imu_gap_s);
                    if s.t_s - a.t0_s >= self.cfg.align_window_s {
                        let g = a.g_b;
                        let g = self.choose_frame(g);
                        let (r, p) = roll_pitch_from_specific_force(
                            &[g.x, g.y, g.z],
                            self.cfg.gravity_m_s2,
                        )?;
                        self.aligning = None;
                        self.start_nav(s.t_s, r, p)?;
                    }
                    return Ok(None);
                }
                (None, None) => return Err(InsPdrError::NotAligned),
            }
        }
        let turned_late;
        let s = match self.turn_late(s) {
            Some(t) => {
                turned_late = t;
                &turned_late
            }
            None => s,
        };
        let cfg = &self.cfg;
        let Some((ins, ekf)) = self.nav.as_mut() else {
            return Err(InsPdrError::NotAligned);
        };
        let gap_s = s.t_s - ins.t_s();
        if gap_s > cfg.max_imu_gap_s {
            let gap_t0_s = ins.t_s();
            let mut turn_sigma_rad = cfg.gap_turn_rate_sigma_rad_s * gap_s;
            let mut mag_turn = None;
            if cfg.gap_mag_turn.enabled {
                if let Some(turn) = self.gap_mag.turn_rad(ins.t_s(), s.t_s, &cfg.gap_mag_turn) {
                    let v = ins.vel_n_m_s();
                    let sigma = cfg.gap_mag_turn.sigma_after_rad(v.x.hypot(v.y) * gap_s);
                    if sigma < turn_sigma_rad {
                        mag_turn = Some(turn);
                        turn_sigma_rad = sigma;
                        self.gap_mag_turns += 1;
                    }
                }
            }
            self.gap_mag_deferred = None;
            if cfg.gap_mag_turn.deferred && mag_turn.is_none() {
                let v = ins.vel_n_m_s();
                let sigma_rad = cfg.gap_mag_turn.sigma_after_rad(v.x.hypot(v.y) * gap_s);
                if sigma_rad < turn_sigma_rad {
                    self.gap_mag_deferred =
                        self.gap_mag
                            .dir_rad(ins.t_s(), &cfg.gap_mag_turn)
                            .map(|before_rad| DeferredTurn {
                                t1_s: s.t_s,
                                before_rad,
                                sigma_rad,
                            });
                }
            }
            self.gap_mag.clear();
            self.stand_mag.clear();
            self.last_gap_turn_sigma_rad = turn_sigma_rad;
            let bridged = bridge_gap(ins, ekf, gap_s, mag_turn, turn_sigma_rad, cfg);
            let accel_jump_m_s2 =
                (Vector3::from(s.accel_m_s2) - Vector3::from(accel_before_m_s2)).norm();
            let accel_continuous = cfg
                .gap_accel_continuity_m_s2
                .is_none_or(|tol| accel_jump_m_s2 <= tol);
            if cfg.gap_field_continuity_ut.is_some()
                && accel_continuous
                && gap_s >= cfg.gap_continuity_min_s
            {
                let undo = BridgeUndo {
                    t0_s: gap_t0_s,
                    t1_s: s.t_s,
                    ..bridged
                };
                if self.still_gaps.imu_gap(ins, ekf, undo, cfg) {
                    self.gap_mag_deferred = None;
                }
            }
            let tracker_ready = self.gravity.t_last_s - self.gravity.t0_s >= cfg.tilt_tracker_tau_s;
            if tracker_ready {
                // The INS kept the tilt of the gap's first instant, the tracker the mean
                // tilt before the gap: nearer to the tilt at its end (the gait's wobble).
                updates::tilt(ins, ekf, &self.gravity.g_b, cfg.tilt_sigma_rad)?;
            }
            self.gaps_bridged += 1;
            // The stride in progress is lost: the next step starts a new one.
            self.last_step_peak_s = None;
            self.stride = (0, 0.0, 0.0);
            self.step_acc.reset();
            self.walk_axis.clear_stride();
            self.gait.clear_stride();
            self.stand = None;
            self.stand_hold = None;
            // The walker is taken to walk on through the gap (that is the bridge), so the
            // no-step timeout counts from its end.
            self.last_constraint_s = s.t_s;
            self.last_gap_end_s = s.t_s;
        }
        if clipped.accel || clipped.gyro {
            self.clipped_samples += 1;
        }
        if cfg.gap_mag_turn.clipped_gyro && clipped.gyro && self.clip_mag_from.is_none() {
            let t0 = self.clip_watch.gyro_run_start_s(cfg).min(s.t_s);
            self.clip_mag_from = Some((t0, self.propagated_m[2]));
        }
        // The heading turned in the epoch: for the turn noise and the stands' turns.
        let heading_before = ins.heading_rad();
        let dt = ins.propagate(s)?;
        let turned_rad = wrap_angle(ins.heading_rad() - heading_before);
        if cfg.heading_noise_rad_per_sqrt_rad > 0.0 {
            self.turn_since_flush_rad += turned_rad.abs();
        }
        self.cum_turn_rad += turned_rad;
        ekf.accumulate(&ins.c_nb(), &ins.f_n_m_s2(), dt);
        let v = ins.vel_n_m_s();
        let moved_m = v.x.hypot(v.y) * dt;
        self.dist_since_fix_m += moved_m;
        self.dist_since_flush_m += moved_m;
        self.propagated_m[0] += v.x * dt;
        self.propagated_m[1] += v.y * dt;
        self.propagated_m[2] += moved_m;
        // Relative slack so that N epochs of dt reach an interval of N dt.
        if ekf.pending_s() >= cfg.cov_interval_s * (1.0 - 1e-6) {
            ekf.flush();
            if cfg.pos_noise_m_per_sqrt_m > 0.0 {
                let var = cfg.pos_noise_m_per_sqrt_m.powi(2) * self.dist_since_flush_m;
                ekf.add_horizontal_position_variance(var);
            }
            let cap = cfg.heading_noise_max_sigma_rad;
            let shadow_cap = cfg.heading_noise_shadow_max_sigma_rad;
            if cfg.heading_noise_rad_per_sqrt_m > 0.0 && self.dist_since_flush_m > 0.0 {
                let sigma = cfg.heading_noise_rad_per_sqrt_m * self.dist_since_flush_m.sqrt();
                add_capped_heading_noise(ins, ekf, &v, sigma, cap, shadow_cap);
            }
            if cfg.heading_noise_rad_per_sqrt_rad > 0.0 && self.turn_since_flush_rad > 0.0 {
                let sigma = cfg.heading_noise_rad_per_sqrt_rad * self.turn_since_flush_rad.sqrt();
                add_capped_heading_noise(ins, ekf, &v, sigma, cap, shadow_cap);
            }
            self.dist_since_flush_m = 0.0;
            self.turn_since_flush_rad = 0.0;
        }
        self.step_acc.add(ins, dt);
        if cfg.walk_axis.enabled {
            self.walk_axis
                .add(s.t_s, dt, ins.heading_rad(), &ins.f_n_m_s2());
        }
        if cfg.axis_turn {
            let up_b = if cfg.axis_turn_ins_level {
                ins.c_nb().row(2).transpose()
            } else {
                self.gravity.g_b
            };
            self.gait
                .add(s.t_s, dt, &Vector3::from(s.accel_m_s2), &up_b);
        }
        let accel_end =
            ClipEpisode::track(&mut self.accel_clip, clipped.accel, s.t_s, cfg.clip_clear_s);
        let gyro_end =
            ClipEpisode::track(&mut self.gyro_clip, clipped.gyro, s.t_s, cfg.clip_clear_s);
        if accel_end.is_some() || gyro_end.is_some() {
            ekf.flush();
            // The turn the clipped gyro missed, from the magnetometer: turned before the
            // velocity is re-aligned with the heading. (Read here, with the tilt the
            // clipped rates left, rather than after the tilt update below re-levels the
            // INS: that wait lost on the 60 generated walks and on IPIN, docs/results.md
            // `### The turn a clipped gyro missed, from the magnetometer (session 16,
            // branch gapturn16)`.)
            let mut clip_turn_sigma_rad = None;
            let clip_from = gyro_end.and_then(|_| self.clip_mag_from.take());
            if let (Some(len_s), Some((t0, d0))) = (gyro_end, clip_from) {
                if let Some(turn) = self.gap_mag.turn_rad(t0, s.t_s, &cfg.gap_mag_turn) {
                    let sigma_rad = cfg.gap_mag_turn.sigma_after_rad(self.propagated_m[2] - d0);
                    if sigma_rad < cfg.gap_turn_rate_sigma_rad_s * len_s {
                        ins.turn_about_vertical(turn);
                        clip_turn_sigma_rad = Some(sigma_rad);
                        self.clip_mag_turns += 1;
                    }
                }
            }
            let walking = self.last_step_speed_m_s.is_some();
            if let Some(speed) = self.last_step_speed_m_s {
                // The velocity integrated through the clipping is not to be trusted, the
                // steps are: the walker walks along the heading at the steps' speed.
                let h = ins.heading_rad() + self.step_acc.walk_angle_rad();
                let v = ins.vel_n_m_s();
                let mut dx = crate::ekf::StateVec::zeros();
                dx[VEL.start] = v.x - speed * h.cos();
                dx[VEL.start + 1] = v.y - speed * h.sin();
                dx[VEL.start + 2] = v.z;
                ins.correct(&dx);
                // The stride's velocities so far are not; the next update compares the
                // velocity since now.
                self.step_acc.reset();
                self.walk_axis.clear_stride();
                self.gait.clear_stride();
            }
            let v_now = ins.vel_n_m_s();
            ekf.modify_each(|p, _| {
                if walking {
                    // A velocity from the steps alone: uncorrelated with the rest, as
                    // uncertain as the walking speed.
                    for k in VEL.clone() {
                        let d = p[(k, k)];
                        p.row_mut(k).fill(0.0);
                        p.column_mut(k).fill(0.0);
                        p[(k, k)] = if k < VEL.start + 2 {
                            cfg.gap_speed_sigma_m_s.powi(2)
                        } else {
                            d
                        };
                    }
                }
                if let Some(len_s) = accel_end {
                    grow_speed_variance(p, len_s, cfg);
                    add_tilt_variance(p, cfg.fault_tilt_sigma_rad);
                }
                if let Some(len_s) = gyro_end {
                    let sigma_rad =
                        clip_turn_sigma_rad.unwrap_or(cfg.gap_turn_rate_sigma_rad_s * len_s);
                    add_turn_variance(p, &v_now, sigma_rad);
                    // The clipped rates turned the INS about a wrong axis: its tilt may be
                    // off by a fraction of the missed turn.
                    add_tilt_variance(p, cfg.gyro_clip_tilt_sigma_rad);
                }
            });
            if self.gravity.t_last_s - self.gravity.t0_s >= cfg.tilt_tracker_tau_s {
                let o = updates::tilt(ins, ekf, &self.gravity.g_b, cfg.tilt_sigma_rad)?;
                self.step_acc.absorb(&o.dx);
            }
            self.stand = None;
            self.stand_hold = None;
        }
        // A stride with clipped samples is fed to the velocity alone.
        self.stride_clipped |= self.accel_clip.is_some() || self.gyro_clip.is_some();
        let clipping = self.stride_clipped;

        // The stand ends when the INS has moved away from where it began.
        if let Some(stand) = self.stand {
            let p = ins.pos_n_m();
            if (p.x - stand.pos_m[0]).hypot(p.y - stand.pos_m[1]) > cfg.mag_heading_hold_radius_m {
                self.stand = None;
                ekf.flush();
                restore_heading_variance(ins, ekf, stand.heading_var_rad2);
            }
        }
        let mut static_interval = None;
        if is_static {
            if self.static_run.is_none() {
                ekf.flush();
            }
            if self.stand.is_none() && cfg.mag_heading_hold_sigma_rad > 0.0 {
                let p = ins.pos_n_m();
                self.stand = Some(Stand {
                    start_s: s.t_s,
                    pos_m: [p.x, p.y],
                    field_dir_rad: None,
                    heading_var_rad2: heading_variances(ins, ekf),
                    last_update_s: f64::NEG_INFINITY,
                });
            }
            let run = self.static_run.get_or_insert_with(|| StaticRun {
                start_s: s.t_s,
                heading_store_rad: ins.heading_rad(),
                heading_var_store_rad2: heading_variances(ins, ekf),
                last_update_s: f64::NEG_INFINITY,
            });
            if s.t_s - run.last_update_s >= cfg.static_update_interval_s {
                run.last_update_s = s.t_s;
                let store = run.heading_store_rad;
                let o = updates::zupt(ins, ekf, cfg.zupt_sigma_m_s)?;
                self.step_acc.absorb(&o.dx);
                // The hold only while the window's mean rate is small: a hand-held phone
                // at a stand passes the static test through its tremor, but may turn.
                let w = self.static_det.mean_gyro_rad_s() - ins.bias_gyro_rad_s();
                if w.norm() <= cfg.heading_hold_max_rate_rad_s {
                    let o = if cfg.heading_hold_keeps_position {
                        updates::heading_hold_consider(
                            ins,
                            ekf,
                            store,
                            cfg.heading_hold_sigma_rad,
                            &[POS, VEL],
                        )?
                    } else {
                        updates::heading_hold(ins, ekf, store, cfg.heading_hold_sigma_rad)?
                    };
                    self.step_acc.absorb(&o.dx);
                } else {
                    run.heading_store_rad = ins.heading_rad();
                }
                let w = self.static_det.mean_gyro_rad_s();
                if cfg.zero_rate_update
                    && (w - ins.bias_gyro_rad_s()).norm() <= cfg.zero_rate_max_rate_rad_s
                {
                    let o = if cfg.zero_rate_keeps_position {
                        updates::zero_rate_consider(
                            ins,
                            ekf,
                            &w,
                            cfg.zero_rate_sigma_rad_s,
                            &[POS, VEL],
                        )?
                    } else {
                        updates::zero_rate(ins, ekf, &w, cfg.zero_rate_sigma_rad_s)?
                    };
                    self.step_acc.absorb(&o.dx);
                }
            }
            // Standing: the next step starts a new walk.
            self.last_step_peak_s = None;
            self.last_step_speed_m_s = None;
            self.last_constraint_s = s.t_s;
        } else if let Some(run) = self.static_run.take() {
            ekf.flush();
            restore_heading_variance(ins, ekf, run.heading_var_store_rad2);
            static_interval = Some(StaticInterval {
                start_s: run.start_s,
                end_s: s.t_s,
            });
        }

        if cfg.stand_hold {
            if is_static && self.stand_hold.is_none() {
                self.stand_hold = Some(StandHold {
                    heading_store_rad: ins.heading_rad(),
                    last_update_s: f64::NEG_INFINITY,
                });
            }
            let w = self.static_det.mean_gyro_rad_s() - ins.bias_gyro_rad_s();
            let calm = (ins.c_nb() * w).z.abs() <= cfg.heading_hold_max_rate_rad_s;
            if let Some(sh) = self.stand_hold.as_mut().filter(|_| calm) {
                let off_rad = wrap_angle(ins.heading_rad() - sh.heading_store_rad);
                if off_rad.abs() > cfg.stand_hold_turn_rad {
                    // A turn on the spot: hold the new heading.
                    sh.heading_store_rad = ins.heading_rad();
                } else if s.t_s - sh.last_update_s >= cfg.static_update_interval_s {
                    sh.last_update_s = s.t_s;
                    // A rotation about the vertical by the heading's offset.
                    let mut dx = crate::ekf::StateVec::zeros();
                    dx[ATT.start + 2] = -off_rad;
                    ins.correct(&dx);
                    // The gyro heading hold keeps its own innovation (it teaches the
                    // bias): its store turns with the heading.
                    if let Some(run) = self.static_run.as_mut() {
                        run.heading_store_rad = wrap_angle(run.heading_store_rad - off_rad);
                    }
                }
            }
        }
        if cfg.stand_bias_sigma_rad_s > 0.0 && s.t_s - self.last_step_any_s >= cfg.stand_bias_skip_s
        {
            let up_b = ins.c_nb().transpose() * Vector3::z();
            let sb = self.stand_bias.get_or_insert(StandBias {
                start_s: s.t_s,
                ..StandBias::default()
            });
            sb.now.t_s = s.t_s;
            // Time-weighted (phones deliver bursts).
            sb.now.up_b += up_b * dt;
            sb.now.rate_rad_s += up_b.dot(&Vector3::from(s.gyro_rad_s)) * dt;
            sb.now.n += 1;
            sb.now.dur_s += dt;
            if s.t_s - sb.newer.t_s >= cfg.stand_bias_skip_s {
                sb.older = sb.newer;
                sb.newer = sb.now;
            }
        }
        let mut step_out = None;
        if let Some(st) = step.filter(|_| !is_static) {
            let suppressed = self
                .suppress
                .iter()
                .any(|&(a, b)| st.t_peak_s >= a && st.t_peak_s <= b);
            if suppressed {
                self.steps_suppressed += 1;
            } else {
                self.steps_accepted += 1;
                self.stand_hold = None;
                let stand_s = st.t_peak_s - self.last_step_any_s;
                if cfg.stand_mag.enabled {
                    let c =
                        self.stand_mag
                            .at_step(st.t_peak_s, self.last_step_any_s, &cfg.stand_mag);
                    if let Some(c) = c {
                        let gain = cfg.stand_mag.gain(c.span_s);
                        let applied = c.delta_rad.abs() <= cfg.stand_mag.max_correction_rad
                            && c.field_change_ut <= cfg.stand_mag.max_field_change_ut;
                        // A heading error turns the computed field by the same angle.
                        let turn_rad = if applied { -gain * c.delta_rad } else { 0.0 };
                        if turn_rad != 0.0 {
                            ekf.flush();
                            ins.turn_about_vertical(turn_rad);
                            if let Some(run) = self.static_run.as_mut() {
                                run.heading_store_rad =
                                    wrap_angle(run.heading_store_rad + turn_rad);
                            }
                        }
                        self.stand_mag_corrections.push(StandMagCorrection {
                            t_s: st.t_peak_s,
                            stand_s,
                            field_change_rad: c.delta_rad,
                            field_change_ut: c.field_change_ut,
                            turn_rad,
                        });
                    }
                }
                let cum = self.cum_turn_rad;
                if stand_s.is_finite() && stand_s >= cfg.stand_turn_min_s {
                    let t_from = self.last_step_any_s - cfg.stand_turn_window_s;
                    let base = self
                        .step_turns
                        .iter()
                        .rev()
                        .find(|(t, _)| *t <= t_from)
                        .or(self.step_turns.front())
                        .map_or(cum, |&(_, c)| c);
                    let turn = cum - base;
                    let mut sigma = 0.0;
                    if turn.abs() >= cfg.stand_turn_min_rad {
                        sigma = (cfg.stand_turn_sigma_rad
                            + cfg.stand_turn_sigma_per_rad * turn.abs())
                        .hypot(cfg.stand_turn_sigma_per_sqrt_s * stand_s.sqrt());
                    }
                    if sigma > 0.0 && cfg.stand_turn_delay_strides > 0 {
                        self.pending_turn = Some((sigma, cfg.stand_turn_delay_strides));
                    } else if sigma > 0.0 {
                        ekf.flush();
                        let v = ins.vel_n_m_s();
                        // The shadow (`heading_noise_shadow`) does not get it.
                        add_capped_heading_noise(ins, ekf, &v, sigma, 0.0, -1.0);
                    }
                    self.stand_turns.push(StandTurn {
                        t_s: st.t_peak_s,
                        stand_s,
                        turn_rad: turn,
                        sigma_rad: sigma,
                    });
                }
                self.step_turns.push_back((st.t_peak_s, cum));
                let keep_from = st.t_peak_s - cfg.stand_turn_window_s;
                while self.step_turns.get(1).is_some_and(|&(t, _)| t <= keep_from) {
                    self.step_turns.pop_front();
                }
                if st.t_peak_s - self.last_step_any_s >= cfg.walk_axis.restart_after_s {
                    // A pause: the phone may have been turned in the hand.
                    self.walk_axis.restart();
                }
                self.last_step_any_s = st.t_peak_s;
                if let Some(sb) = self.stand_bias.take() {
                    // `older` ends between one and two skips before now.
                    let o = sb.older;
                    if o.dur_s > 0.0 && o.t_s - sb.start_s >= cfg.stand_bias_min_s {
                        let up = o.up_b / o.dur_s;
                        let rate = o.rate_rad_s / o.dur_s;
                        if (up.dot(&ins.bias_gyro_rad_s()) - rate).abs()
                            <= cfg.stand_bias_max_rate_rad_s
                        {
                            let o = updates::stand_vertical_rate(
                                ins,
                                ekf,
                                &up,
                                rate,
                                cfg.stand_bias_sigma_rad_s,
                            )?;
                            self.step_acc.absorb(&o.dx);
                        }
                    }
                }
                let interval = self
                    .last_step_peak_s
                    .map(|t| st.t_peak_s - t)
                    .filter(|dt| *dt > 0.0 && *dt <= cfg.step.max_interval_s);
                let mut d2 = None;
                match interval {
                    // First step of a walk (or after a gap): start a new stride.
                    None => {
                        self.stride = (0, 0.0, 0.0);
                        self.step_acc.reset();
                        self.walk_axis.clear_stride();
                        self.gait.clear_stride();
                        self.axis_first_stride = true;
                        if cfg.axis_turn {
                            let p = ins.pos_n_m();
                            self.axis_anchor_m = [p.x, p.y];
                        }
                        self.stride_clipped = self.accel_clip.is_some() || self.gyro_clip.is_some();
                    }
                    Some(dt_step) => {
                        self.stride.0 += 1;
                        self.stride.1 += st.length_m;
                        self.stride.2 += dt_step;
                        if self.stride.0 >= cfg.steps_per_update.max(1) {
                            let first_stride = std::mem::take(&mut self.axis_first_stride);
                            let mut turned = false;
                            if self.step_updates && self.step_acc.duration_s() > 0.0 {
                                let speed = self.step_scale * self.stride.1 / self.stride.2;
                                self.last_step_speed_m_s = Some(speed);
                            }
                            if cfg.axis_turn {
                                // The walking axis from the gait of the first strides after
                                // a reset or of a walk (`axis_turn`).
                                let lead = self.gait.end_stride(self.stride.0);
                                if first_stride
                                    && !cfg.axis_turn_once
                                    && self.axis_collect.is_none()
                                {
                                    self.axis_collect = Some(AxisCollect::default());
                                }
                                let usable = !self.axis_held
                                    && !clipping
                                    && self.upright.is_none()
                                    && self.step_updates
                                    && cfg.step_frame == StepFrame::LevelHeading;
                                let mut vote = None;
                                if let Some(mut c) = self.axis_collect.take() {
                                    let v = lead.filter(|_| usable).and_then(|(l, bound)| {
                                        (l[0].hypot(l[1]) >= cfg.axis_turn_min_coherence * bound)
                                            .then(|| {
                                                axis_vote(
                                                    l,
                                                    cfg.axis_turn_min_lead,
                                                    cfg.axis_turn_max_off_deg.to_radians(),
                                                )
                                            })
                                            .flatten()
                                    });
                                    if c.n == 0 {
                                        c.anchor_m = self.axis_anchor_m;
                                    }
                                    match v {
                                        // No vote, or one against the strides before.
                                        None => {}
                                        Some(k) if c.n > 0 && k != c.k => {}
                                        Some(0) => vote = Some((0, c.anchor_m)),
                                        Some(k) if c.n + 1 >= cfg.axis_turn_strides => {
                                            vote = Some((k, c.anchor_m))
                                        }
                                        Some(k) => {
                                            // A turn to be confirmed: this stride's update,
                                            // in a frame it says is wrong, is skipped.
                                            c.k = k;
                                            c.n += 1;
                                            self.axis_collect = Some(c);
                                            turned = true;
                                        }
                                    }
                                }
                                if let Some((k, _)) = vote {
                                    self.axis_votes[k as usize] += 1;
                                }
                                let keep_heading = self.axis_heading_given;
                                self.axis_heading_given &= vote.is_none();
                                if let Some((k, anchor_m)) = vote.filter(|v| v.0 != 0) {
                                    // Into the walking axis's frame; this stride, in the
                                    // frame before, is dropped.
                                    let r = quarter_turn(k);
                                    let d = turn_axis(
                                        TurnParts {
                                            ins,
                                            ekf,
                                            gravity: &mut self.gravity,
                                            static_det: &mut self.static_det,
                                        },
                                        &r,
                                        keep_heading,
                                    );
                                    if keep_heading && cfg.axis_turn_move_track {
                                        // The strides of the vote (no step update) walked
                                        // along the walking axis, which the old frame put
                                        // off the heading given.
                                        let (sn, c) = d.sin_cos();
                                        let p = ins.pos_n_m();
                                        let (x, y) = (p.x - anchor_m[0], p.y - anchor_m[1]);
                                        let mut dx = crate::ekf::StateVec::zeros();
                                        dx[POS.start] = x - (c * x - sn * y);
                                        dx[POS.start + 1] = y - (sn * x + c * y);
                                        ins.correct(&dx);
                                    }
                                    self.axis = compose(&Some(r), &self.axis);
                                    self.frame = compose(&self.upright, &self.axis);
                                    self.stand = None;
                                    self.stand_hold = None;
                                    self.stand_bias = None;
                                    // The heading kept, the attitude turned: the field
                                    // directions kept for a gap's turn no longer fit.
                                    self.gap_mag.clear();
                                    self.stand_mag.clear();
                                    self.gap_mag_deferred = None;
                                    self.clip_mag_from = None;
                                    self.axis_quarters = (self.axis_quarters + k) % 4;
                                    self.axis_turns += 1;
                                    turned = true;
                                }
                            }
                            if !turned && self.step_updates && self.step_acc.duration_s() > 0.0 {
                                let speed = self.step_scale * self.stride.1 / self.stride.2;
                                // The stride's walking axis is summed before the update
                                // (it is the stride's own), and the update teaches no
                                // attitude until the axis is settled after a stand.
                                let mut axis_unsettled = false;
                                if cfg.walk_axis.enabled && !clipping {
                                    self.walk_axis.end_stride(self.stride.0);
                                    self.step_acc
                                        .set_walk_angle_rad(self.walk_axis.misalignment_rad());
                                    axis_unsettled = !self.walk_axis.settled();
                                }
                                let update = if clipping {
                                    updates::step_velocity_only
                                } else {
                                    updates::step_velocity_robust
                                };
                                let mut sigmas = cfg.step_sigmas;
                                if axis_unsettled {
                                    sigmas.lateral_m_s = sigmas
                                        .lateral_m_s
                                        .max(cfg.walk_axis.unsettled_lateral_sigma_m_s);
                                }
                                let steps_gain = cfg.heading_noise_shadow_gain_steps;
                                if let Some(g) = steps_gain {
                                    ekf.set_shadow_gain(g);
                                }
                                let done = update(
                                    ins,
                                    ekf,
                                    &self.step_acc,
                                    speed,
                                    &sigmas,
                                    cfg.step_gate_mahalanobis2,
                                );
                                if steps_gain.is_some() {
                                    ekf.set_shadow_gain(cfg.heading_noise_shadow_gain);
                                }
                                let (_, m2) = done?;
                                d2 = Some(m2);
                                if !clipping
                                    && self.gravity.t_last_s - self.gravity.t0_s
                                        >= self.cfg.tilt_tracker_tau_s
                                {
                                    let o = updates::tilt(
                                        ins,
                                        ekf,
                                        &self.gravity.g_b,
                                        cfg.tilt_sigma_rad,
                                    )?;
                                    self.step_acc.absorb(&o.dx);
                                }
                            }
                            if let Some((sigma, left)) = self.pending_turn {
                                if left <= 1 {
                                    self.pending_turn = None;
                                    ekf.flush();
                                    let v = ins.vel_n_m_s();
                                    add_capped_heading_noise(ins, ekf, &v, sigma, 0.0, -1.0);
                                } else {
                                    self.pending_turn = Some((sigma, left - 1));
                                }
                            }
                            self.stride = (0, 0.0, 0.0);
                            self.step_acc.reset();
                            self.walk_axis.clear_stride();
                            self.gait.clear_stride();
                            self.stride_clipped = false;
                            if cfg.axis_turn {
                                let p = ins.pos_n_m();
                                self.axis_anchor_m = [p.x, p.y];
                            }
                        }
                    }
                }
                self.last_step_peak_s = Some(st.t_peak_s);
                self.last_constraint_s = self.last_constraint_s.max(st.t_peak_s);
                step_out = Some(StepOutput {
                    t_s: st.t_peak_s,
                    length_m: st.length_m,
                    amplitude_m_s2: st.amplitude_m_s2,
                    interval_s: interval,
                    update_mahalanobis2: d2,
                });
            }
        }
        if cfg.turn_zupt_threshold > 0.0
            && !is_static
            && s.t_s - self.last_step_any_s.max(self.last_gap_end_s) >= cfg.turn_zupt_after_s
            && (if cfg.turn_zupt_spread_only {
                self.static_det.last_accel_spread()
            } else {
                self.static_det.last_accel_statistic()
            }) < cfg.turn_zupt_threshold
            && s.t_s - self.last_turn_zupt_s >= cfg.static_update_interval_s
        {
            // Standing and turning: eq. 5 without the heading hold and the zero rate.
            self.last_turn_zupt_s = s.t_s;
            if cfg.turn_zupt_velocity_only {
                decorrelate_velocity(ekf);
            }
            let o = updates::zupt(ins, ekf, cfg.turn_zupt_sigma_m_s)?;
            self.step_acc.absorb(&o.dx);
            self.last_step_peak_s = None;
            self.last_step_speed_m_s = None;
            self.last_constraint_s = s.t_s;
        }
        if !is_static
            && s.t_s - self.last_constraint_s >= cfg.no_step_timeout_s
            && s.t_s - self.last_no_step_update_s >= cfg.no_step_update_interval_s
        {
            self.last_no_step_update_s = s.t_s;
            self.last_step_speed_m_s = None;
            // A pseudo-measurement, not an observation: it may slow the velocity down but
            // must not teach attitude or biases (during a twirl or fidgeting they would
            // absorb the hand's accelerations), so the velocity is decorrelated first and
            // only the velocity is corrected.
            decorrelate_velocity(ekf);
            let o = updates::zupt(ins, ekf, cfg.no_step_sigma_m_s)?;
            self.step_acc.absorb(&o.dx);
        }
        Ok(Some(ImuOutput {
            state: nav_state(ins, ekf),
            is_static,
            step: step_out,
            static_interval,
        }))
    }

    /// Adds a magnetometer sample; returns its feature and the INS position at its
    /// instant (`None` before alignment). The position is the last IMU epoch's,
    /// extrapolated with the INS velocity by at most `mag_max_extrapolation_s`.
    pub fn push_mag(&mut self, m: &MagSample) -> Result<Option<MagOutput>> {
        check_finite("magnetometer sample", &[m.t_s])?;
        check_finite("magnetometer sample", &m.field_ut)?;
        let Some((ins, ekf)) = self.nav.as_mut() else {
            return Ok(None);
        };
        let b = self.cfg.mag_bias_ut;
        let field = [
            m.field_ut[0] - b[0],
            m.field_ut[1] - b[1],
            m.field_ut[2] - b[2],
        ];
        let field = turn3(&self.frame, field);
        if self.cfg.gap_field_continuity_ut.is_some()
            && self.still_gaps.mag(ins, ekf, m.t_s, field, &self.cfg)
        {
            self.gap_mag_deferred = None;
        }
        let gm = self.cfg.gap_mag_turn;
        let min_h_ut = self.cfg.mag_heading_hold_min_horizontal_ut;
        // The field in the navigation frame with the INS attitude, for the gap and clip
        // turns, the stand's field and the magnetic heading hold.
        let mut f_n = ins.c_nb() * Vector3::from(field);
        if gm.wants_directions() && f_n.x.hypot(f_n.y) >= min_h_ut {
            // Over a gyro clipping, from its first clipped sample on; watching for
            // one, from a second earlier (the run that flags it is `clip_run`
            // samples long).
            let keep_from_s = match self.clip_mag_from {
                Some((t0, _)) => t0.min(ins.t_s()),
                None if gm.clipped_gyro => ins.t_s() - 1.0,
                None => ins.t_s(),
            };
            self.gap_mag
                .push(m.t_s, f_n.y.atan2(f_n.x), keep_from_s, gm.window_s);
        }
        if let Some(d) = self.gap_mag_deferred {
            if m.t_s >= d.t1_s + gm.window_s {
                self.gap_mag_deferred = None;
                if let Some(after) = self.gap_mag.dir_rad(m.t_s, &gm) {
                    ins.turn_about_vertical(turn_between(d.before_rad, after));
                    let h = ins.heading_rad();
                    let o = updates::heading_hold(ins, ekf, h, d.sigma_rad)?;
                    self.step_acc.absorb(&o.dx);
                    // The stride so far and a stand's stored heading are of the old
                    // heading.
                    self.step_acc.reset();
                    self.walk_axis.clear_stride();
                    self.gait.clear_stride();
                    self.stand = None;
                    self.stand_hold = None;
                    if let Some(run) = self.static_run.as_mut() {
                        run.heading_store_rad = ins.heading_rad();
                    }
                    self.gap_mag_deferred_turns += 1;
                    f_n = ins.c_nb() * Vector3::from(field);
                }
            }
        }
        if self.cfg.stand_mag.enabled && f_n.x.hypot(f_n.y) >= min_h_ut {
            let cfg = &self.cfg.stand_mag;
            self.stand_mag
                .push(m.t_s, f_n.into(), self.last_step_any_s, cfg);
        }
        if let Some(stand) = self.stand.as_mut() {
            if f_n.x.hypot(f_n.y) >= min_h_ut {
                let dir = f_n.y.atan2(f_n.x);
                match stand.field_dir_rad {
                    None if m.t_s - stand.start_s >= self.cfg.mag_heading_hold_settle_s => {
                        stand.field_dir_rad = Some(dir);
                        stand.last_update_s = m.t_s;
                    }
                    Some(dir0)
                        if m.t_s - stand.last_update_s >= self.cfg.mag_heading_hold_interval_s =>
                    {
                        stand.last_update_s = m.t_s;
                        // A heading error rotates the computed field by the same angle:
                        // the direction moved by the change of the heading error.
                        let d = wrap_angle(dir - dir0);
                        let target = ins.heading_rad() - d;
                        let o = updates::heading_hold(
                            ins,
                            ekf,
                            target,
                            self.cfg.mag_heading_hold_sigma_rad,
                        )?;
                        self.step_acc.absorb(&o.dx);
                    }
                    _ => {}
                }
            }
        }
        let (roll, pitch) = ins.roll_pitch_rad();
        let lim = self.cfg.mag_max_extrapolation_s;
        let dt = (m.t_s - ins.t_s()).clamp(-lim, lim);
        let p = ins.pos_n_m() + ins.vel_n_m_s() * dt;
        Ok(Some(MagOutput {
            t_s: m.t_s,
            field_b_ut: field,
            feature_ut: field_feature(roll, pitch, &field),
            pos_n_m: p.into(),
            heading_rad: ins.heading_rad(),
        }))
    }

    /// Puts the walker at a known position and heading (e.g. the first ground-truth
    /// point after an alignment phase), keeping roll, pitch, the bias estimates and
    /// their covariance. The velocity turns with the heading; the position and heading
    /// blocks of the covariance restart from [`PdrConfig::initial_sigmas`] with their
    /// cross-covariances cleared; a running heading hold restarts at the new heading.
    /// Before alignment, it changes the start instead.
    pub fn reset_pose(&mut self, pos_n_m: [f64; 3], heading_rad: f64) -> Result<()> {
        check_finite("reset position", &pos_n_m)?;
        check_finite("reset heading", &[heading_rad])?;
        // The given heading is the walking direction's, of the phone's +y until a vote
        // says otherwise (`axis_turn`): the walk before says nothing.
        self.axis_heading_given = true;
        self.axis_collect = Some(AxisCollect::default());
        self.axis_held = false;
        self.axis_anchor_m = [pos_n_m[0], pos_n_m[1]];
        if let Some(a) = self.axis.take() {
            // In the virtual frame: `U Aᵀ Uᵀ` under an upright frame `U`.
            let back = match self.upright {
                Some(u) => u * a.transpose() * u.transpose(),
                None => a.transpose(),
            };
            self.frame = self.upright;
            if let Some((ins, ekf)) = self.nav.as_mut() {
                let _ = turn_axis(
                    TurnParts {
                        ins,
                        ekf,
                        gravity: &mut self.gravity,
                        static_det: &mut self.static_det,
                    },
                    &back,
                    false,
                );
            }
            self.axis_quarters = 0;
            self.step_acc.reset();
            self.walk_axis.clear_stride();
            self.gait.clear_stride();
            self.last_step_peak_s = None;
            self.stride = (0, 0.0, 0.0);
        }

        let Some((ins, ekf)) = self.nav.as_mut() else {
            self.init.pos_n_m = pos_n_m;
            self.init.heading_rad = heading_rad;
            return Ok(());
        };
        let (mut roll, mut pitch) = ins.roll_pitch_rad();
        let relevel = self.cfg.relevel_on_reset
            && self.gravity.t_last_s - self.gravity.t0_s >= 3.0 * self.cfg.tilt_tracker_tau_s;
        if relevel {
            let g = self.gravity.g_b;
            if let Ok((r, p)) =
                roll_pitch_from_specific_force(&[g.x, g.y, g.z], self.cfg.gravity_m_s2)
            {
                (roll, pitch) = (r, p);
            }
        }
        let dpsi = heading_rad - ins.heading_rad();
        let vel = nalgebra::Rotation3::from_axis_angle(&Vector3::z_axis(), dpsi) * ins.vel_n_m_s();
        let (bg, mut ba) = (ins.bias_gyro_rad_s(), ins.bias_accel_m_s2());
        if relevel {
            // Tilt and horizontal accelerometer bias are estimated together (one hides the
            // other); with a fresh tilt, the old bias estimate is meaningless.
            ba = Vector3::zeros();
        }
        *ins = Ins::new(ins.t_s(), pos_n_m, vel.into(), roll, pitch, heading_rad)?
            .with_gravity(self.cfg.gravity_m_s2)
            .with_biases(bg.into(), ba.into());
        let sig = self.cfg.initial_sigmas;
        let heading_index = ATT.start + 2;
        ekf.modify_each(|p, _| {
            for k in POS.clone().chain(std::iter::once(heading_index)) {
                p.row_mut(k).fill(0.0);
                p.column_mut(k).fill(0.0);
            }
            for k in POS.clone() {
                p[(k, k)] = sig.pos_m * sig.pos_m;
            }
            p[(heading_index, heading_index)] = sig.heading_rad * sig.heading_rad;
            if relevel {
                // Fresh tilt: its errors are the tracker's, uncorrelated with the rest.
                for k in ATT.start..heading_index {
                    p.row_mut(k).fill(0.0);
                    p.column_mut(k).fill(0.0);
                    p[(k, k)] = sig.roll_pitch_rad * sig.roll_pitch_rad;
                }
                for k in BA.clone() {
                    p.row_mut(k).fill(0.0);
                    p.column_mut(k).fill(0.0);
                    p[(k, k)] = sig.accel_bias_m_s2 * sig.accel_bias_m_s2;
                }
            }
        });
        // A new heading: the field direction stored at the stand's start no longer fits.
        self.stand = None;
        self.stand_hold = None;
        self.gap_mag.clear();
        self.stand_mag.clear();
        self.gap_mag_deferred = None;
        self.clip_mag_from = None;
        // The given heading is the walking direction: the misalignment starts afresh.
        self.walk_axis.reset();
        self.step_acc.set_walk_angle_rad(0.0);
        if let Some(run) = self.static_run.as_mut() {
            run.heading_store_rad = heading_rad;
            run.heading_var_store_rad2 = [sig.heading_rad * sig.heading_rad; 2];
        }
        // The turns before a given heading do not count for the stand turn
        // (`stand_turn_sigma_rad`; the IPIN walkers turn the phone before the start).
        let t_s = self
            .nav
            .as_ref()
            .map_or(f64::NEG_INFINITY, |(ins, _)| ins.t_s());
        self.step_turns.clear();
        self.step_turns.push_back((t_s, self.cum_turn_rad));
        self.pending_turn = None;
        Ok(())
    }

    /// Raises the horizontal position standard deviation to at least `sigma_m` per axis
    /// by adding to the diagonal of the position block (the covariance stays positive
    /// semi-definite; correlations with the other states are kept). For an integration
    /// layer that has found the filter over-confident, e.g. when several mutually
    /// consistent fixes all fail its gate.
    pub fn inflate_position_sigma(&mut self, sigma_m: f64) -> Result<()> {
        check_finite("position sigma", &[sigma_m])?;
        let (_, ekf) = self.nav.as_mut().ok_or(InsPdrError::NotAligned)?;
        let target = sigma_m * sigma_m;
        ekf.modify_each(|p, _| {
            for k in POS.start..POS.start + 2 {
                let add = target - p[(k, k)];
                if add > 0.0 {
                    p[(k, k)] += add;
                }
            }
        });
        Ok(())
    }

    /// Squared Mahalanobis distance of a horizontal position fix (χ², 2 dof; compare
    /// with [`chi2_99`]`(2)`).
    pub fn position_mahalanobis2_2d(&self, pos_m: [f64; 2], cov_m2: [[f64; 2]; 2]) -> Result<f64> {
        let (ins, ekf) = self.nav.as_ref().ok_or(InsPdrError::NotAligned)?;
        updates::position2_mahalanobis2(ins, ekf, pos_m, cov_m2)
    }

    /// [`Pdr::position_mahalanobis2_2d`] for a gate that an update may follow: the
    /// covariance propagated to now is kept, and a position or other update before the
    /// next IMU sample uses it instead of propagating again (the same numbers).
    pub fn position_mahalanobis2_2d_keeping(
        &mut self,
        pos_m: [f64; 2],
        cov_m2: [[f64; 2]; 2],
    ) -> Result<f64> {
        let (ins, ekf) = self.nav.as_mut().ok_or(InsPdrError::NotAligned)?;
        updates::position2_mahalanobis2_keeping(ins, ekf, pos_m, cov_m2)
    }

    /// Horizontal position update (eqs. 25-27); returns the innovation's Mahalanobis².
    pub fn update_position_2d(&mut self, pos_m: [f64; 2], cov_m2: [[f64; 2]; 2]) -> Result<f64> {
        self.update_position_2d_in(CovarianceForm::Joseph, pos_m, cov_m2)
    }

    /// [`Pdr::update_position_2d`] with the covariance update in `form`
    /// ([`CovarianceForm::Short`]: `P − K S Kᵀ`, equal to the Joseph form up to rounding,
    /// about a quarter of its cost).
    pub fn update_position_2d_in(
        &mut self,
        form: CovarianceForm,
        pos_m: [f64; 2],
        cov_m2: [[f64; 2]; 2],
    ) -> Result<f64> {
        let (ins, ekf) = self.nav.as_mut().ok_or(InsPdrError::NotAligned)?;
        let o = updates::position2_in(form, ins, ekf, pos_m, cov_m2)?;
        self.after_position_fix(&o.dx);
        Ok(o.mahalanobis2)
    }

    /// A measurement linear in the horizontal position error, gated: misclosure
    /// `z = h(x̂) − z̃ ≈ G δr_xy + n` with `g[i] = [∂h_i/∂x, ∂h_i/∂y]` and covariance
    /// `cov` (e.g. a magnetic map's value at the estimated position minus the measured
    /// feature, with the map's gradient). Returns `Ok(Some(d²))` when applied, `Ok(None)`
    /// when the innovation's Mahalanobis² exceeds `max_mahalanobis2`. Like a position fix
    /// it feeds the step-length scale of [`PdrConfig::step_scale_gain`].
    pub fn update_position_linear_2d(
        &mut self,
        misclosure: [f64; 2],
        g: [[f64; 2]; 2],
        cov: [[f64; 2]; 2],
        max_mahalanobis2: f64,
    ) -> Result<Option<f64>> {
        let form = CovarianceForm::Joseph;
        self.update_position_linear_2d_in(form, misclosure, g, cov, max_mahalanobis2)
    }

    /// [`Pdr::update_position_linear_2d`] with the covariance update in `form`.
    pub fn update_position_linear_2d_in(
        &mut self,
        form: CovarianceForm,
        misclosure: [f64; 2],
        g: [[f64; 2]; 2],
        cov: [[f64; 2]; 2],
        max_mahalanobis2: f64,
    ) -> Result<Option<f64>> {
        let (ins, ekf) = self.nav.as_mut().ok_or(InsPdrError::NotAligned)?;
        let Some(o) =
            updates::position2_linear_in(form, ins, ekf, misclosure, g, cov, max_mahalanobis2)?
        else {
            return Ok(None);
        };
        self.after_position_fix(&o.dx);
        Ok(Some(o.mahalanobis2))
    }

    /// Bookkeeping after a position update that injected `dx`: the step accumulator
    /// absorbs it, and the step-length scale of [`PdrConfig::step_scale_gain`] takes its
    /// along-track part over the distance walked since the previous fix.
    fn after_position_fix(&mut self, dx: &crate::ekf::StateVec) {
        self.step_acc.absorb(dx);
        let mut gain = self.cfg.step_scale_gain;
        if let (true, Some((ins, _))) = (gain > 0.0, self.nav.as_ref()) {
            // The correction is −δr (δr = estimate − truth); along the walking direction
            // (body +y, heading CCW from east) it is positive when the track lagged.
            let h = ins.heading_rad() + self.step_acc.walk_angle_rad();
            let along_m = -(dx[POS.start] * h.cos() + dx[POS.start + 1] * h.sin());
            let mut rel = along_m / self.dist_since_fix_m.max(0.5);
            let bound = self.cfg.step_scale_max_rel;
            if bound > 0.0 {
                rel = rel.clamp(-bound, bound);
            }
            if self.cfg.step_scale_adapt_block_m > 0.0 {
                gain = self
                    .scale_adapt
                    .take(&self.cfg, along_m, self.dist_since_fix_m);
            }
            let forget = self.cfg.step_scale_forget_per_m;
            if forget > 0.0 {
                let keep = (-forget * self.dist_since_fix_m).exp();
                self.step_scale = 1.0 + (self.step_scale - 1.0) * keep;
            }
            let [lo, hi] = self.cfg.step_scale_limits;
            self.step_scale = (self.step_scale * (1.0 + gain * rel)).clamp(lo, hi);
        }
        self.dist_since_fix_m = 0.0;
    }

    /// The horizontal displacement `[east, north]` and the path length integrated from
    /// the velocity since the PDR was made, m: the dead-reckoned motion alone (position
    /// fixes and pose resets move the position, not these), so that the difference
    /// between two instants is what the PDR walked in between.
    pub fn propagated_m(&self) -> [f64; 3] {
        self.propagated_m
    }

    /// The adaptive scale gain in use (`PdrConfig::step_scale_adapt_block_m`; the fixed
    /// `step_scale_gain` when that is off) and the number of blocks it has taken.
    pub fn step_scale_adapt_gain(&self) -> (f64, u64) {
        if self.cfg.step_scale_adapt_block_m > 0.0 {
            (self.scale_adapt.gain, self.scale_adapt.blocks)
        } else {
            (self.cfg.step_scale_gain, 0)
        }
    }

    /// The scale on the step-velocity speed (1 unless `PdrConfig::step_scale_gain` > 0
    /// or [`Pdr::scale_steps`] changed it).
    pub fn step_scale(&self) -> f64 {
        self.step_scale
    }

    /// Multiply the scale on the step-velocity speed by `factor` (an external estimate
    /// of the walked distance's scale error), clamped to `PdrConfig::step_scale_limits`;
    /// a factor that is not finite and positive is ignored.
    pub fn scale_steps(&mut self, factor: f64) {
        if factor.is_finite() && factor > 0.0 {
            let [lo, hi] = self.cfg.step_scale_limits;
            self.step_scale = (self.step_scale * factor).clamp(lo, hi);
        }
    }

    /// Horizontal position update only if its Mahalanobis² is at most `max_mahalanobis2`;
    /// returns `Ok(Some(d²))` when applied, `Ok(None)` when gated out.
    pub fn update_position_2d_gated(
        &mut self,
        pos_m: [f64; 2],
        cov_m2: [[f64; 2]; 2],
        max_mahalanobis2: f64,
    ) -> Result<Option<f64>> {
        let (ins, ekf) = self.nav.as_mut().ok_or(InsPdrError::NotAligned)?;
        let Some(o) = updates::position2_gated(ins, ekf, pos_m, cov_m2, max_mahalanobis2)? else {
            return Ok(None);
        };
        self.after_position_fix(&o.dx);
        Ok(Some(o.mahalanobis2))
    }

    /// Heading measurement (an external fix of the walking direction, e.g. the rotation
    /// of a magnetic match): the same design row as the heading hold (eq. 6); returns the
    /// innovation's Mahalanobis².
    pub fn update_heading(&mut self, heading_rad: f64, sigma_rad: f64) -> Result<f64> {
        self.update_heading_in(CovarianceForm::Joseph, heading_rad, sigma_rad)
    }

    /// [`Pdr::update_heading`] with the covariance update in `form`.
    pub fn update_heading_in(
        &mut self,
        form: CovarianceForm,
        heading_rad: f64,
        sigma_rad: f64,
    ) -> Result<f64> {
        check_finite("heading fix", &[heading_rad, sigma_rad])?;
        let (ins, ekf) = self.nav.as_mut().ok_or(InsPdrError::NotAligned)?;
        let o = updates::heading_hold_in(form, ins, ekf, heading_rad, sigma_rad.max(1e-6))?;
        self.step_acc.absorb(&o.dx);
        if let Some(run) = self.static_run.as_mut() {
            run.heading_store_rad = ins.heading_rad();
        }
        Ok(o.mahalanobis2)
    }

    /// 3-D position update (eqs. 25-27), `H = [I 0]`; returns the Mahalanobis².
    pub fn update_position_3d(&mut self, pos_m: [f64; 3], cov_m2: [[f64; 3]; 3]) -> Result<f64> {
        let (ins, ekf) = self.nav.as_mut().ok_or(InsPdrError::NotAligned)?;
        let o = updates::position3(ins, ekf, pos_m, cov_m2)?;
        self.step_acc.absorb(&o.dx);
        Ok(o.mahalanobis2)
    }
}

/// Integration time of the first epoch after a bridged gap, s.
const GAP_EPOCH_S: f64 = 0.01;

/// Coasts over an IMU gap of `gap_s` (> `max_imu_gap_s`): the position advances with the
/// horizontal velocity up to `GAP_EPOCH_S` before the new sample, whose own epoch is then
/// integrated normally (from that sample alone); vertical velocity is zeroed, attitude
/// kept (turning it by the mean of the two bracketing gyro samples was tried and is
/// worse: the sway of two single samples, times seconds, is a large heading error) or,
/// with `mag_turn_rad` ([`PdrConfig::gap_mag_turn`]), turned with the velocity by that
/// angle (the position then coasts with the mean of the two velocities). Horizontal
/// position and velocity variances grow by the walking-speed uncertainty over the gap,
/// the heading's by `turn_sigma_rad`.
fn bridge_gap(
    ins: &mut Ins,
    ekf: &mut ErrorEkf,
    gap_s: f64,
    mag_turn_rad: Option<f64>,
    turn_sigma_rad: f64,
    cfg: &PdrConfig,
) -> BridgeUndo {
    let coast_s = gap_s - GAP_EPOCH_S;
    let v0 = ins.vel_n_m_s();
    if let Some(a) = mag_turn_rad {
        ins.turn_about_vertical(a);
    }
    let v1 = ins.vel_n_m_s();
    let v_coast = (v0 + v1) * 0.5;
    let mut dx = crate::ekf::StateVec::zeros();
    // `correct` subtracts the error: minus the displacement moves the state forward.
    dx[POS.start] = -v_coast.x * coast_s;
    dx[POS.start + 1] = -v_coast.y * coast_s;
    dx[VEL.start + 2] = v1.z;
    ins.correct(&dx);
    ins.set_time(ins.t_s() + coast_s);
    ekf.flush();
    let v = ins.vel_n_m_s();
    let before = *ekf.covariance();
    let mut p = before;
    grow_speed_variance(&mut p, gap_s, cfg);
    add_turn_variance(&mut p, &v, turn_sigma_rad);
    add_tilt_variance(&mut p, cfg.fault_tilt_sigma_rad);
    ekf.set_covariance(p);
    BridgeUndo {
        t0_s: f64::NAN,
        t1_s: f64::NAN,
        moved_m: [v_coast.x * coast_s, v_coast.y * coast_s],
        cov_before: before,
    }
}

/// A bridged gap ([`PdrConfig::gap_field_continuity_ut`]): its ends on the IMU clock,
/// the coasting displacement and the covariance before the variances it added.
#[derive(Debug, Clone, Copy)]
struct BridgeUndo {
    t0_s: f64,
    t1_s: f64,
    moved_m: [f64; 2],
    cov_before: crate::ekf::StateCov,
}

/// A magnetometer gap ([`PdrConfig::gap_field_continuity_ut`]): the samples before and
/// after it (time, field without bias in the body frame).
#[derive(Debug, Clone, Copy)]
struct MagGapEnds {
    t0_s: f64,
    f0_ut: [f64; 3],
    t1_s: f64,
    f1_ut: [f64; 3],
}

/// [`PdrConfig::gap_field_continuity_ut`]: the ends of a gap of both sensors, met from
/// whichever comes second (the IMU's bridge or the magnetometer's first sample after it).
#[derive(Debug, Clone, Default)]
struct StillGaps {
    /// The last magnetometer sample (time, field without bias in the body frame).
    last_mag: Option<(f64, [f64; 3])>,
    /// A magnetometer gap whose IMU gap has not been seen yet.
    mag_gap: Option<MagGapEnds>,
    /// The last bridge while its first magnetometer sample is awaited.
    bridge_undo: Option<BridgeUndo>,
    /// The gaps found still (their bridges undone).
    count: usize,
}

impl StillGaps {
    /// A bridged IMU gap: undone (`true`) if its magnetometer gap came first and the field
    /// was continuous across it; else kept for the magnetometer's sample after it.
    fn imu_gap(
        &mut self,
        ins: &mut Ins,
        ekf: &mut ErrorEkf,
        undo: BridgeUndo,
        cfg: &PdrConfig,
    ) -> bool {
        // The magnetometer's first sample after the gap may have come first.
        let met = self
            .mag_gap
            .take()
            .and_then(|g| self.meet(ins, ekf, &g, &undo, cfg));
        if met.is_none() {
            self.bridge_undo = Some(undo);
        }
        met == Some(true)
    }

    /// A magnetometer sample (time, field without bias in the body frame): `true` if it
    /// ends a gap whose bridge came first and was undone.
    fn mag(
        &mut self,
        ins: &mut Ins,
        ekf: &mut ErrorEkf,
        t_s: f64,
        field_ut: [f64; 3],
        cfg: &PdrConfig,
    ) -> bool {
        let mut undone = false;
        match self.last_mag {
            Some((t0, f0)) if t_s - t0 > cfg.max_imu_gap_s => {
                let g = MagGapEnds {
                    t0_s: t0,
                    f0_ut: f0,
                    t1_s: t_s,
                    f1_ut: field_ut,
                };
                match self
                    .bridge_undo
                    .take()
                    .and_then(|u| self.meet(ins, ekf, &g, &u, cfg))
                {
                    Some(still) => undone = still,
                    // The IMU's gap may follow.
                    None => self.mag_gap = Some(g),
                }
            }
            // The magnetometer logged through the IMU's gap.
            _ if self.bridge_undo.is_some_and(|u| t_s >= u.t1_s) => {
                self.bridge_undo = None;
            }
            _ => {}
        }
        self.last_mag = Some((t_s, field_ut));
        undone
    }

    /// The two ends of one gap: `None` if `g` and `u` are of different gaps, else whether
    /// the field was continuous across it and the bridge undone.
    fn meet(
        &mut self,
        ins: &mut Ins,
        ekf: &mut ErrorEkf,
        g: &MagGapEnds,
        u: &BridgeUndo,
        cfg: &PdrConfig,
    ) -> Option<bool> {
        if !g.matches(u, cfg.max_imu_gap_s) {
            return None;
        }
        let still = g.continuous(cfg.gap_field_continuity_ut);
        if still {
            undo_bridge(ins, ekf, u);
            self.count += 1;
        }
        Some(still)
    }
}

impl MagGapEnds {
    /// Whether this gap is the bridged IMU gap's: both ends within `tol_s`.
    fn matches(&self, b: &BridgeUndo, tol_s: f64) -> bool {
        (self.t0_s - b.t0_s).abs() <= tol_s && (self.t1_s - b.t1_s).abs() <= tol_s
    }

    /// Whether the field on either side differs by at most `tol_ut` (vector difference).
    fn continuous(&self, tol_ut: Option<f64>) -> bool {
        let d = (Vector3::from(self.f1_ut) - Vector3::from(self.f0_ut)).norm();
        tol_ut.is_some_and(|t| d <= t)
    }
}

/// Undoes a bridge ([`PdrConfig::gap_field_continuity_ut`]): the position back by the
/// coasting displacement, the covariance as before the gap (dropping the few
/// milliseconds of propagation since, which a gap of no time does not have).
fn undo_bridge(ins: &mut Ins, ekf: &mut ErrorEkf, b: &BridgeUndo) {
    let mut dx = crate::ekf::StateVec::zeros();
    // `correct` subtracts the error: plus the displacement moves the state back.
    dx[POS.start] = b.moved_m[0];
    dx[POS.start + 1] = b.moved_m[1];
    ins.correct(&dx);
    ekf.flush();
    ekf.set_covariance(b.cov_before);
}

/// Grows the horizontal position and velocity variances by the walking-speed
/// uncertainty over `len_s` of coasting (`gap_speed_sigma_m_s`).
fn grow_speed_variance(p: &mut crate::ekf::StateCov, len_s: f64, cfg: &PdrConfig) {
    let dp = (cfg.gap_speed_sigma_m_s * len_s).powi(2);
    let dv = cfg.gap_speed_sigma_m_s.powi(2);
    for k in 0..2 {
        p[(POS.start + k, POS.start + k)] += dp;
        p[(VEL.start + k, VEL.start + k)] += dv;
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

/// Adds the covariance of an unknown turn about the vertical of sigma `sigma_rad`: the
/// attitude and the velocity `v_n` turn together, `δx = J δ` with `ψ = −δ e_z` (the
/// attitude error convention `ĉ_nb = (I − ψ×) c_nb`) and `δv = δ e_z × v`. A turn the INS
/// missed leaves heading and velocity consistent with each other, so the step velocity
/// (measured in the heading frame) cannot mistake it for a heading error. (The position
/// uncertainty of the coast is [`grow_speed_variance`]'s.)
fn add_turn_variance(p: &mut crate::ekf::StateCov, v_n_m_s: &Vector3<f64>, sigma_rad: f64) {
    let mut j = crate::ekf::StateVec::zeros();
    j[VEL.start] = -v_n_m_s.y;
    j[VEL.start + 1] = v_n_m_s.x;
    j[ATT.start + 2] = -1.0;
    *p += j * j.transpose() * (sigma_rad * sigma_rad);
}

/// [`add_turn_variance`] of `sigma_rad` to the filter's covariance, unless `cap_rad` > 0 and
/// the heading sigma has reached it ([`PdrConfig::heading_noise_max_sigma_rad`]).
///
/// A shadow covariance ([`PdrConfig::heading_noise_shadow`]) takes the noise only below
/// `shadow_cap_rad` (none when 0).
fn add_capped_heading_noise(
    ins: &Ins,
    ekf: &mut ErrorEkf,
    v_n_m_s: &Vector3<f64>,
    sigma_rad: f64,
    cap_rad: f64,
    shadow_cap_rad: f64,
) {
    if !ekf.has_shadow() {
        if cap_rad <= 0.0 || heading_variance(ins, ekf) < cap_rad * cap_rad {
            let mut p = *ekf.covariance();
            add_turn_variance(&mut p, v_n_m_s, sigma_rad);
            ekf.set_covariance(p);
        }
        return;
    }
    let h = heading_jacobian(&ins.c_nb());
    ekf.modify_each(|p, shadow| {
        let cap = if shadow { shadow_cap_rad } else { cap_rad };
        if shadow && cap <= 0.0 {
            return;
        }
        if cap <= 0.0 || heading_variance_of(&h, p) < cap * cap {
            add_turn_variance(p, v_n_m_s, sigma_rad);
        }
    });
}

/// Adds `sigma_rad²` to the roll and pitch (n-frame x, y attitude error) variances.
fn add_tilt_variance(p: &mut crate::ekf::StateCov, sigma_rad: f64) {
    for k in ATT.start..ATT.start + 2 {
        p[(k, k)] += sigma_rad * sigma_rad;
    }
}

/// Variance of the heading, rad² (`h_ψ P_ATT h_ψᵀ`).
fn heading_variance(ins: &Ins, ekf: &ErrorEkf) -> f64 {
    let h = heading_jacobian(&ins.c_nb());
    let patt: Matrix3<f64> = ekf
        .covariance()
        .fixed_view::<3, 3>(ATT.start, ATT.start)
        .into_owned();
    (h * patt * h.transpose())[(0, 0)]
}

/// The heading hold (eq. 6) compares with a *stored estimate*, whose error is the
/// heading error at the start of the stand. Used as an absolute measurement (as the
/// paper does) it collapses the heading variance to about the hold's sigma; that is
/// what lets the filter read the heading drift of the stand as gyro bias, so it is kept
/// during the stand. But the stand does not tell where the walker faces, so when it
/// ends the heading variance is raised back to its value when the heading was stored,
/// by adding `c v vᵀ` on the attitude block with `v = h_ψᵀ/|h_ψ|²` (a PSD addition that
/// leaves the bias estimate and its variance in place).
fn restore_heading_variance(ins: &Ins, ekf: &mut ErrorEkf, var_store_rad2: [f64; 2]) {
    let h = heading_jacobian(&ins.c_nb());
    let n2 = h.norm_squared();
    let missing = var_store_rad2[0] - heading_variance(ins, ekf);
    if !ekf.has_shadow() {
        if n2 <= 0.0 || !(missing > 0.0) {
            return;
        }
        let v = h.transpose() / n2;
        ekf.flush();
        let mut p = *ekf.covariance();
        let add = v * v.transpose() * missing;
        let mut block = p.fixed_view_mut::<3, 3>(ATT.start, ATT.start);
        block += add;
        ekf.set_covariance(p);
        return;
    }
    // Each covariance back to its own stored variance.
    if n2 <= 0.0 {
        return;
    }
    let v = h.transpose() / n2;
    ekf.modify_each(|p, shadow| {
        let missing = var_store_rad2[usize::from(shadow)] - heading_variance_of(&h, p);
        if missing > 0.0 {
            let add = v * v.transpose() * missing;
            let mut block = p.fixed_view_mut::<3, 3>(ATT.start, ATT.start);
            block += add;
        }
    });
}

/// [`heading_variance`] of a covariance `p` with the heading Jacobian `h`.
fn heading_variance_of(h: &nalgebra::RowVector3<f64>, p: &crate::ekf::StateCov) -> f64 {
    let patt: Matrix3<f64> = p.fixed_view::<3, 3>(ATT.start, ATT.start).into_owned();
    (h * patt * h.transpose())[(0, 0)]
}

/// The heading variance of the covariance and of its shadow (the covariance's again
/// when there is none), rad².
fn heading_variances(ins: &Ins, ekf: &ErrorEkf) -> [f64; 2] {
    let main = heading_variance(ins, ekf);
    let shadow = ekf.shadow().map_or(main, |p| {
        heading_variance_of(&heading_jacobian(&ins.c_nb()), p)
    });
    [main, shadow]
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

fn nav_state(ins: &Ins, ekf: &ErrorEkf) -> NavState {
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

#[cfg(test)]
mod tests {
    use super::*;

    /// A level PDR at the origin, heading `heading_rad`, with `cfg`.
    fn level_pdr(cfg: PdrConfig, heading_rad: f64) -> Pdr {
        let init = PdrInit {
            pos_n_m: [0.0; 3],
            heading_rad,
            roll_pitch_rad: Some([0.0, 0.0]),
        };
        Pdr::new(cfg, init).unwrap()
    }

    /// The adaptive scale gain: fixes whose along-track corrections change sign from one
    /// block to the next slow it to its lower bound, corrections of one sign speed it to
    /// its upper bound, a fix returns the gain from before the block it closes, and
    /// blocks are summed over the fixes in them.
    #[test]
    fn the_adaptive_scale_gain_follows_the_misclosures_sign_agreement() {
        let cfg = PdrConfig {
            step_scale_adapt_block_m: 8.0,
            ..PdrConfig::default()
        };
        let [lo, hi] = cfg.step_scale_adapt_gain_limits;
        let mut a = ScaleAdapt::new(cfg.step_scale_gain);
        // Blocks of 8 fixes 1 m apart, alternating sign: the gain decays.
        for blk in 0..40 {
            let sign = if blk % 2 == 0 { 1.0 } else { -1.0 };
            for _ in 0..8 {
                let g = a.take(&cfg, sign * 0.05, 1.0);
                assert!(g >= lo && g <= hi);
            }
        }
        assert_eq!(a.blocks, 40);
        assert!((a.gain - lo).abs() < 1e-12, "gain {}", a.gain);
        // One sign throughout: it climbs; the first fix of the next block still gets the
        // gain from before the last block was judged.
        for _ in 0..40 * 8 {
            a.take(&cfg, 0.05, 1.0);
        }
        assert!((a.gain - hi).abs() < 1e-12, "gain {}", a.gain);
        // Uncorrelated signs with the default bias decay on the whole (a fixed pattern
        // agreeing half the time).
        let mut b = ScaleAdapt::new(cfg.step_scale_gain);
        for blk in 0..40 {
            let sign = if (blk / 2) % 2 == 0 { 1.0 } else { -1.0 };
            for _ in 0..8 {
                b.take(&cfg, sign * 0.05, 1.0);
            }
        }
        assert!(b.gain < 0.5 * cfg.step_scale_gain, "gain {}", b.gain);
        assert_eq!(b.restarts, 0);
        // A fix after more than `step_scale_adapt_restart_m` without one restarts it.
        let g = b.take(&cfg, 0.5, cfg.step_scale_adapt_restart_m + 1.0);
        assert_eq!((g, b.restarts, b.prev), (cfg.step_scale_gain, 1, None));
    }

    #[test]
    fn scale_steps_multiplies_within_the_limits_and_ignores_bad_factors() {
        let mut pdr = level_pdr(PdrConfig::default(), 0.0);
        assert_eq!(pdr.step_scale(), 1.0);
        pdr.scale_steps(1.05);
        pdr.scale_steps(1.02);
        assert!((pdr.step_scale() - 1.05 * 1.02).abs() < 1e-12);
        for bad in [f64::NAN, f64::INFINITY, 0.0, -1.0] {
            pdr.scale_steps(bad);
            assert!((pdr.step_scale() - 1.05 * 1.02).abs() < 1e-12);
        }
        let [lo, hi] = PdrConfig::default().step_scale_limits;
        pdr.scale_steps(10.0);
        assert_eq!(pdr.step_scale(), hi);
        pdr.scale_steps(1e-3);
        assert_eq!(pdr.step_scale(), lo);
    }

    #[test]
    fn a_position_fix_moves_the_position_not_the_propagated_motion() {
        let mut pdr = level_pdr(PdrConfig::default(), 0.0);
        // Pushed, then turning on the spot, as in `distance_in_turn_on_the_spot`: the
        // INS moves.
        for k in 0..250 {
            let t_s = k as f64 * 0.01;
            pdr.push_imu(&pushed_then_turning(t_s)).unwrap();
        }
        let before = pdr.propagated_m();
        assert!(before[2] > 0.1, "{before:?}");
        assert!(before[0].hypot(before[1]) <= before[2] + 1e-12);
        pdr.update_position_2d([5.0, 5.0], [[0.01, 0.0], [0.0, 0.01]])
            .unwrap();
        assert_eq!(pdr.propagated_m(), before);
        assert!(pdr.state().unwrap().pos_n_m[0] > 1.0);
    }

    /// A level phone pushed east for 0.5 s from 0.5 s, then turning on the spot at
    /// 90 °/s from 1 s: its IMU sample at `t_s`.
    fn pushed_then_turning(t_s: f64) -> ImuSample {
        let mut s = still(t_s, 0.0);
        if (0.5..1.0).contains(&t_s) {
            s.accel_m_s2[0] = 4.0 * (t_s - 0.5);
        } else if t_s >= 1.0 {
            s.gyro_rad_s[2] = 90f64.to_radians();
        }
        s
    }

    fn still(t_s: f64, accel_x_m_s2: f64) -> ImuSample {
        ImuSample {
            t_s,
            gyro_rad_s: [0.0; 3],
            accel_m_s2: [accel_x_m_s2, 0.0, STANDARD_GRAVITY_M_S2],
        }
    }

    /// A still, level phone whose gyro has a z bias the filter does not know (no
    /// zero-rate update, no gyro heading hold): the heading drifts unless the magnetic
    /// heading hold sees that the field has not turned.
    fn heading_error_after_biased_stand(mag_sigma_rad: f64) -> f64 {
        let heading0 = 0.3;
        let cfg = PdrConfig {
            zero_rate_update: false,
            heading_hold_sigma_rad: 100.0,
            mag_heading_hold_sigma_rad: mag_sigma_rad,
            ..PdrConfig::default()
        };
        let mut pdr = level_pdr(cfg, heading0);
        let c_nb = crate::attitude::c_nb_from_euler(0.0, 0.0, heading0);
        let field_b: [f64; 3] = (c_nb.transpose() * Vector3::new(20.0, 5.0, -40.0)).into();
        let bias_z_rad_s = 0.5f64.to_radians();
        for k in 0..3000 {
            let t_s = k as f64 * 0.01;
            let mut s = still(t_s, 0.0);
            s.gyro_rad_s[2] = bias_z_rad_s;
            pdr.push_imu(&s).unwrap();
            if k % 2 == 1 {
                pdr.push_mag(&MagSample {
                    t_s: t_s + 0.005,
                    field_ut: field_b,
                })
                .unwrap();
            }
        }
        wrap_angle(pdr.state().unwrap().heading_rad - heading0).abs()
    }

    /// A level phone that is pushed east (the INS gains a velocity the step updates
    /// never see), then stands and turns on the spot at 90 °/s for 2.5 s: the distance
    /// the INS moves during the turn, m.
    fn distance_in_turn_on_the_spot(cfg: PdrConfig) -> f64 {
        let mut pdr = level_pdr(cfg, 0.0);
        let mut start = None;
        for k in 0..350 {
            let t_s = k as f64 * 0.01;
            pdr.push_imu(&pushed_then_turning(t_s)).unwrap();
            if t_s >= 1.0 && start.is_none() {
                start = pdr.state().map(|st| st.pos_n_m);
            }
        }
        let (a, b) = (start.unwrap(), pdr.state().unwrap().pos_n_m);
        (b[0] - a[0]).hypot(b[1] - a[1])
    }

    #[test]
    fn the_turn_zupt_holds_a_walker_who_turns_on_the_spot() {
        let off = distance_in_turn_on_the_spot(PdrConfig {
            turn_zupt_threshold: 0.0,
            ..PdrConfig::default()
        });
        // The defaults (sigma 0.1): 0.54 m off, 0.19 m on.
        let on = distance_in_turn_on_the_spot(PdrConfig::default());
        assert!(off > 0.4 && on < 0.4 * off, "off {off} m, on {on} m");
        for velocity_only in [false, true] {
            let on = distance_in_turn_on_the_spot(PdrConfig {
                turn_zupt_sigma_m_s: 0.05,
                turn_zupt_velocity_only: velocity_only,
                ..PdrConfig::default()
            });
            assert!(on < 0.25 * off, "off {off} m, on {on} m");
        }
    }

    #[test]
    fn pose_and_position_covariance_are_the_states_fields() {
        let mut pdr = level_pdr(PdrConfig::default(), 0.7);
        for k in 0..500 {
            let t_s = k as f64 * 0.01;
            let mut s = still(t_s, 0.3 * (0.2 * k as f64).sin());
            s.gyro_rad_s = [0.01, -0.02, 0.05];
            pdr.push_imu(&s).unwrap();
            // A fix now and then makes the position block less trivial.
            if k % 97 == 96 {
                pdr.update_position_2d([0.1, -0.2], [[0.04, 0.01], [0.01, 0.09]])
                    .unwrap();
            }
            let st = pdr.state().unwrap();
            let (pos, heading) = pdr.pose().unwrap();
            let cov = pdr.position_covariance().unwrap();
            assert_eq!(pos.map(f64::to_bits), st.pos_n_m.map(f64::to_bits));
            assert_eq!(heading.to_bits(), st.heading_rad.to_bits());
            assert_eq!(
                cov.map(|r| r.map(f64::to_bits)),
                st.pos_cov_m2.map(|r| r.map(f64::to_bits))
            );
        }
    }

    #[test]
    fn the_magnetic_heading_hold_keeps_the_heading_of_a_stand() {
        let off = heading_error_after_biased_stand(0.0);
        let on = heading_error_after_biased_stand(0.05);
        // 0.5 °/s for 30 s: ~15° without the hold.
        assert!(off > 10f64.to_radians(), "without: {}°", off.to_degrees());
        assert!(on < 1f64.to_radians(), "with: {}°", on.to_degrees());
    }

    /// A still, level phone in a hand that fidgets three times: a quick turn of −10°
    /// in 0.5 s, then a slow return at 1.25 °/s over 8 s. The phone ends where it
    /// began; returns the INS heading error at the end.
    fn heading_error_after_fidgety_stand(stand_hold: bool) -> f64 {
        let heading0 = 0.3;
        let cfg = PdrConfig {
            stand_hold,
            ..PdrConfig::default()
        };
        let mut pdr = level_pdr(cfg, heading0);
        let quick_rad_s = -20f64.to_radians();
        let slow_rad_s = 1.25f64.to_radians();
        let dt_s = 0.01;
        let mut t_s = 0.0;
        let mut push = |rate_rad_s: f64, dur_s: f64, t_s: &mut f64| {
            for _ in 0..(dur_s / dt_s).round() as usize {
                let mut s = still(*t_s, 0.0);
                s.gyro_rad_s[2] = rate_rad_s;
                pdr.push_imu(&s).unwrap();
                *t_s += dt_s;
            }
        };
        push(0.0, 5.0, &mut t_s);
        for _ in 0..3 {
            push(quick_rad_s, 0.5, &mut t_s);
            push(slow_rad_s, 8.0, &mut t_s);
            push(0.0, 3.0, &mut t_s);
        }
        wrap_angle(pdr.state().unwrap().heading_rad - heading0)
    }

    #[test]
    fn the_stand_hold_keeps_the_heading_through_the_fidgets_of_a_stand() {
        let off = heading_error_after_fidgety_stand(false);
        let on = heading_error_after_fidgety_stand(true);
        assert!(
            off.abs() > 10f64.to_radians(),
            "without: {}°",
            off.to_degrees()
        );
        assert!(on.abs() < 1f64.to_radians(), "with: {}°", on.to_degrees());
    }

    #[test]
    fn an_imu_gap_is_bridged_not_integrated() {
        let mut pdr = level_pdr(PdrConfig::default(), 0.0);
        for k in 0..200 {
            pdr.push_imu(&still(k as f64 * 0.01, 0.0)).unwrap();
        }
        let before = pdr.state().unwrap();
        // 3 s without samples, then one with a large acceleration: integrated as one
        // epoch it would carry the walker ~11 m.
        let out = pdr.push_imu(&still(1.99 + 3.0, 5.0)).unwrap().unwrap();
        assert_eq!(pdr.gaps_bridged(), 1);
        let moved = (out.state.pos_n_m[0] - before.pos_n_m[0]).hypot(out.state.pos_n_m[1]);
        assert!(moved < 0.05, "moved {moved} m over the gap");
        let grown = out.state.pos_cov_m2[0][0] - before.pos_cov_m2[0][0];
        assert!(grown >= 0.9 * 9.0, "position variance grew by {grown} m²");
        assert!(out.state.heading_var_rad2 > before.heading_var_rad2 + 0.5);
        // Normal intervals are not gaps.
        pdr.push_imu(&still(5.0, 0.0)).unwrap();
        assert_eq!(pdr.gaps_bridged(), 1);
    }

    #[test]
    fn inflating_the_position_sigma_raises_only_smaller_variances() {
        let mut pdr = level_pdr(PdrConfig::default(), 0.0);
        assert!(pdr.inflate_position_sigma(1.0).is_err(), "not aligned yet");
        for k in 0..200 {
            pdr.push_imu(&still(k as f64 * 0.01, 0.0)).unwrap();
        }
        let before = pdr.state().unwrap().pos_cov_m2;
        pdr.inflate_position_sigma(2.0).unwrap();
        let after = pdr.state().unwrap().pos_cov_m2;
        assert!((after[0][0] - 4.0).abs() < 1e-6 && (after[1][1] - 4.0).abs() < 1e-6);
        assert!(
            (after[2][2] - before[2][2]).abs() < 1e-6,
            "vertical untouched"
        );
        // A smaller target changes nothing.
        pdr.inflate_position_sigma(0.5).unwrap();
        let again = pdr.state().unwrap().pos_cov_m2;
        assert!((again[0][0] - after[0][0]).abs() < 1e-6);
        assert!(pdr.inflate_position_sigma(f64::NAN).is_err());
    }
}

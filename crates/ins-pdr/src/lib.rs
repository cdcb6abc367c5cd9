//! # ins-pdr: INS-based pedestrian dead reckoning for smartphones
//!
//! Turns a phone's gyroscope, accelerometer and magnetometer samples (Android body axes:
//! x right, y toward the top, z out of the screen) into a navigation state in a local
//! East-North-Up frame and a heading-free magnetic feature `[m_h, m_v]` (the paper's
//! sections 2.1-2.2 and eq. 10). Pure library: no files, no printing, no allocation per
//! sample.
//!
//! The split follows KF-GINS: [`mech`] (strapdown mechanization, eq. 1), [`ekf`] (the
//! 15-state error-state filter with named blocks [`POS`], [`VEL`], [`ATT`], [`BG`],
//! [`BA`], eqs. 2-3), [`updates`] (ZUPT, ZARU heading hold, step velocity, position; one
//! small function each), [`detect`] (static detector eq. 4, step detector, Weinberg step
//! length), [`mag`] (hard-iron sphere fit, optional soft-iron ellipsoid fit, field
//! feature) and [`pairing`] (gyro/accel
//! streams to IMU epochs). [`Pdr`] runs them all over a sample stream; two optional
//! parts have their own modules: [`walk_axis`] (the walking direction relative to the
//! phone) and [`gap_turn`] (the turn across an IMU gap from the magnetometer).
//!
//! Conventions: heading is the direction of body +y (the walking direction of a phone
//! held in front), counter-clockwise from east; gravity is `[0, 0, -g]`; see
//! [`attitude`] for the Euler angles.
//!
//! ```
//! use ins_pdr::{ImuSample, MagSample, Pdr, PdrConfig, PdrInit};
//!
//! let init = PdrInit { pos_n_m: [0.0; 3], heading_rad: 0.0, roll_pitch_rad: None };
//! let mut pdr = Pdr::new(PdrConfig::default(), init).unwrap();
//! // A phone lying still on a table, 100 Hz, for 3 s: aligns, then ZUPT holds it.
//! for k in 0..300 {
//!     let s = ImuSample { t_s: k as f64 * 0.01, gyro_rad_s: [0.0; 3], accel_m_s2: [0.0, 0.0, 9.80665] };
//!     pdr.push_imu(&s).unwrap();
//! }
//! let state = pdr.state().unwrap();
//! assert!(state.pos_n_m[0].abs() < 1e-6 && state.vel_n_m_s[1].abs() < 1e-6);
//! // The field feature at that instant: a level phone sees [|horizontal|, vertical].
//! let m = pdr.push_mag(&MagSample { t_s: 3.0, field_ut: [0.0, 30.0, -40.0] }).unwrap().unwrap();
//! assert!((m.feature_ut[0] - 30.0).abs() < 1e-6 && (m.feature_ut[1] + 40.0).abs() < 1e-6);
//! ```

pub mod attitude;
pub mod detect;
pub mod ekf;
mod error;
pub mod gait_axis;
pub mod gap_turn;
pub mod mag;
pub mod mech;
pub mod pairing;
mod pdr;
pub mod stand_mag;
mod stride_harmonic;
mod types;
pub mod updates;
pub mod walk_axis;

pub use detect::{
    weinberg_k_from_distance, weinberg_k_from_walks, weinberg_step_length, CalibrationWalk,
    DetectedStep, StaticConfig, StaticDetector, StepConfig, StepDetector,
};
pub use ekf::{
    CovarianceForm, ErrorEkf, ImuNoise, InitialSigmas, StateCov, StateVec, ATT, BA, BG, N_STATES,
    POS, VEL,
};
pub use error::{InsPdrError, Result};
pub use gap_turn::{GapMagTurn, GapMagTurnConfig};
pub use mag::{
    field_feature, fit_hard_iron, fit_soft_iron, vertical_in_body, HardIronConfig, HardIronFit,
    SoftIronFit,
};
pub use mech::Ins;
pub use pairing::{pair_imu, ImuPairer};
pub use pdr::{
    chi2_99, quarter_turn, ImuOutput, MagOutput, NavState, Output, Pdr, PdrConfig, PdrInit, Sample,
    StandMagCorrection, StandTurn, StaticInterval, StepOutput, StepSigmaSample, UprightFrameMode,
    UPRIGHT_FRAME,
};
pub use stand_mag::{StandMag, StandMagConfig};
pub use types::{ImuSample, MagSample, Vec3Sample};
pub use updates::{StepFrame, StepVelocityAccumulator, StepVelocitySigmas};
pub use walk_axis::{WalkAxis, WalkAxisConfig};

//! # sim: synthetic pedestrian walks with exact truth
//!
//! A [`WalkPlan`] (walk to this point, stand for that long, ...) walked with a
//! [`GaitParams`] becomes a continuous [`Walk`]: the phone's exact position, velocity,
//! acceleration, attitude and angular rate at any instant, including the vertical bounce,
//! forward surge and lateral sway of a gait and the wobble of a hand-held phone. On top of
//! it, [`simulate_imu`] and [`simulate_mag`] produce smartphone-grade gyroscope,
//! accelerometer and magnetometer streams (biases, random walks, noise, scale errors,
//! jitter, hard iron, quantisation), all seeded and deterministic.
//!
//! Frames as in the rest of magloc: navigation frame ENU (z up, gravity `[0, 0, -g]`);
//! body frame = Android axes (x right, y to the top of the phone, z out of the screen);
//! the phone's top points in the walking direction.
//!
//! Used by the tests of `ins-pdr`, `mm-gn` and `fusion` and by `cargo xtask fixtures`.
//!
//! ```
//! use sim::{simulate_imu, simulate_walk, GaitParams, ImuErrors, Leg, WalkPlan};
//!
//! let plan = WalkPlan {
//!     start_m: [0.0, 0.0],
//!     start_heading_rad: None,
//!     legs: vec![Leg::Stand { duration_s: 2.0 }, Leg::Walk { to_m: [10.0, 0.0] }],
//! };
//! let kin = simulate_walk(&plan, &GaitParams::default(), 100.0).unwrap();
//! let imu = simulate_imu(&kin, &ImuErrors::midrange(100.0, 1), 1).unwrap();
//! assert_eq!(imu.gyro.len(), kin.samples.len());
//! assert!((kin.walk.distance_m() - 10.0).abs() < 1e-9);
//! ```

pub mod building;
mod path;
mod sensors;
mod walk;

pub use building::{field_stats, Building, EarthField, FieldModel, FieldStats};
pub use path::wrap;
pub use sensors::{
    simulate_imu, simulate_imu_on, simulate_mag, simulate_mag_on, simulate_walk, specific_force_b,
    ImuErrors, ImuStreams, Kinematics, MagErrors, MagReading, Reading3, Trajectory, GRAVITY_M_S2,
};
pub use walk::{c_nb_from_euler, GaitParams, KinSample, Leg, StepEvent, Walk, WalkPlan};

use thiserror::Error;

/// Why a simulation could not be set up.
#[derive(Debug, Error)]
pub enum SimError {
    /// The walk plan has non-finite coordinates, negative durations or nothing to do.
    #[error("invalid walk plan: {0}")]
    InvalidPlan(String),
    /// Gait parameters out of range.
    #[error("invalid gait: {0}")]
    InvalidGait(String),
    /// Sensor parameters out of range.
    #[error("invalid sensor model: {0}")]
    InvalidSensor(String),
}

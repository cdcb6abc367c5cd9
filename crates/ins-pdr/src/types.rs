//! Sensor sample types, in the phone's body frame (Android axes: x right, y up the
//! screen, z out of the screen). Time in seconds as `f64` on one clock.

use serde::{Deserialize, Serialize};

/// One reading of a three-axis sensor on its own (accelerometer or gyroscope alone), as a
/// log delivers it before gyro and accel are paired into an [`ImuSample`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Vec3Sample {
    /// Time, seconds.
    pub t_s: f64,
    /// The three axes, in the sensor's unit.
    pub xyz: [f64; 3],
}

/// Paired gyroscope and accelerometer sample at one instant.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ImuSample {
    /// Time, seconds.
    pub t_s: f64,
    /// Angular rate, rad/s, body frame.
    pub gyro_rad_s: [f64; 3],
    /// Specific force, m/s², body frame.
    pub accel_m_s2: [f64; 3],
}

/// Magnetometer sample.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct MagSample {
    /// Time, seconds.
    pub t_s: f64,
    /// Magnetic field, µT, body frame.
    pub field_ut: [f64; 3],
}

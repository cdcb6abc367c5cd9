//! Smartphone sensor simulation on top of an exact [`Walk`].

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use serde::{Deserialize, Serialize};

use crate::walk::{mat_vec, transpose, KinSample, StepEvent, Walk};
use crate::SimError;

/// Standard gravity used by the simulator, m/s² (gravity vector `[0, 0, -G]` in ENU).
pub const GRAVITY_M_S2: f64 = 9.80665;

/// A walk sampled at a fixed rate: exact truth for tests and fixtures.
#[derive(Debug, Clone)]
pub struct Kinematics {
    /// The continuous walk the samples come from.
    pub walk: Walk,
    /// Truth at `rate_hz`, from t = 0 to the end of the walk.
    pub samples: Vec<KinSample>,
    /// Steps by construction.
    pub steps: Vec<StepEvent>,
}

/// Builds a walk and samples its truth at `rate_hz`.
pub fn simulate_walk(
    plan: &crate::WalkPlan,
    gait: &crate::GaitParams,
    rate_hz: f64,
) -> Result<Kinematics, SimError> {
    if !(rate_hz.is_finite() && rate_hz > 0.0) {
        return Err(SimError::InvalidSensor(format!("rate {rate_hz} Hz")));
    }
    let walk = crate::Walk::new(plan, gait)?;
    let n = (walk.duration_s() * rate_hz).floor() as usize + 1;
    let samples = (0..n).map(|k| walk.state_at(k as f64 / rate_hz)).collect();
    let steps = walk.steps().to_vec();
    Ok(Kinematics {
        walk,
        samples,
        steps,
    })
}

/// Error model of a smartphone IMU. Biases are the values at t = 0 (the caller draws them,
/// e.g. with [`ImuErrors::midrange`]); they then random-walk.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ImuErrors {
    /// Sample rate, Hz.
    pub rate_hz: f64,
    /// Standard deviation of the sample-time jitter, seconds (times stay increasing).
    pub jitter_s: f64,
    /// Accelerometer samples lag the gyroscope's by this much, seconds.
    pub accel_time_offset_s: f64,
    /// Gyro bias at t = 0, rad/s.
    pub gyro_bias_rad_s: [f64; 3],
    /// Gyro white noise density, rad/s/√Hz.
    pub gyro_noise_rad_s_sqrt_hz: f64,
    /// Gyro bias random walk, rad/s/√s.
    pub gyro_bias_rw_rad_s_sqrt_s: f64,
    /// Gyro scale-factor error (fraction, per axis).
    pub gyro_scale: [f64; 3],
    /// Accelerometer bias at t = 0, m/s².
    pub accel_bias_m_s2: [f64; 3],
    /// Accelerometer white noise density, m/s²/√Hz.
    pub accel_noise_m_s2_sqrt_hz: f64,
    /// Accelerometer bias random walk, m/s²/√s.
    pub accel_bias_rw_m_s2_sqrt_s: f64,
    /// Accelerometer scale-factor error (fraction, per axis).
    pub accel_scale: [f64; 3],
}

impl ImuErrors {
    /// No errors at all at `rate_hz`: the exact kinematic truth.
    pub fn perfect(rate_hz: f64) -> Self {
        Self {
            rate_hz,
            jitter_s: 0.0,
            accel_time_offset_s: 0.0,
            gyro_bias_rad_s: [0.0; 3],
            gyro_noise_rad_s_sqrt_hz: 0.0,
            gyro_bias_rw_rad_s_sqrt_s: 0.0,
            gyro_scale: [0.0; 3],
            accel_bias_m_s2: [0.0; 3],
            accel_noise_m_s2_sqrt_hz: 0.0,
            accel_bias_rw_m_s2_sqrt_s: 0.0,
            accel_scale: [0.0; 3],
        }
    }

    /// A mid-range phone: gyro noise 0.01 °/s/√Hz and a residual bias of 0.05-0.2 °/s per
    /// axis (random sign), accel noise 200 µg/√Hz and bias up to 20 mg per axis, 0.3 %
    /// scale errors, 1 ms jitter. Biases are drawn from `seed`.
    pub fn midrange(rate_hz: f64, seed: u64) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let deg = std::f64::consts::PI / 180.0;
        let mg = GRAVITY_M_S2 * 1e-3;
        let mut signed = |lo: f64, hi: f64| -> f64 {
            let m = rng.random_range(lo..hi);
            if rng.random::<bool>() {
                m
            } else {
                -m
            }
        };
        let gyro_bias_rad_s = [0; 3].map(|_| signed(0.05, 0.2) * deg);
        let accel_bias_m_s2 = [0; 3].map(|_| signed(2.0, 20.0) * mg);
        let gyro_scale = [0; 3].map(|_| signed(0.0, 0.003));
        let accel_scale = [0; 3].map(|_| signed(0.0, 0.003));
        Self {
            rate_hz,
            jitter_s: 1e-3,
            accel_time_offset_s: 0.0,
            gyro_bias_rad_s,
            gyro_noise_rad_s_sqrt_hz: 0.01 * deg,
            gyro_bias_rw_rad_s_sqrt_s: 0.0005 * deg,
            gyro_scale,
            accel_bias_m_s2,
            accel_noise_m_s2_sqrt_hz: 200e-6 * GRAVITY_M_S2,
            accel_bias_rw_m_s2_sqrt_s: 1e-5 * GRAVITY_M_S2,
            accel_scale,
        }
    }
}

/// One gyroscope or accelerometer reading.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Reading3 {
    /// Time, seconds.
    pub t_s: f64,
    /// Axes x, y, z (rad/s or m/s²), body frame.
    pub xyz: [f64; 3],
}

/// Simulated IMU streams plus the true biases along the way.
#[derive(Debug, Clone)]
pub struct ImuStreams {
    /// Gyroscope readings, rad/s.
    pub gyro: Vec<Reading3>,
    /// Accelerometer readings (specific force), m/s².
    pub accel: Vec<Reading3>,
    /// True gyro bias at each gyro reading, rad/s.
    pub gyro_bias_rad_s: Vec<[f64; 3]>,
    /// True accel bias at each accel reading, m/s².
    pub accel_bias_m_s2: Vec<[f64; 3]>,
}

impl ImuStreams {
    /// Gyro and accel paired by index `(t_s, gyro, accel)`; meaningful when the accel time
    /// offset is zero (then both streams share their sample times).
    pub fn paired(&self) -> impl Iterator<Item = (f64, [f64; 3], [f64; 3])> + '_ {
        self.gyro
            .iter()
            .zip(&self.accel)
            .map(|(g, a)| (g.t_s, g.xyz, a.xyz))
    }
}

/// Anything that knows the phone's exact state at every instant of `[0, duration_s]`:
/// a [`Walk`], or a motion of the phone in the hand (e.g. a calibration twirl).
pub trait Trajectory {
    /// Duration, seconds (the trajectory runs from t = 0).
    fn duration_s(&self) -> f64;
    /// Exact state at `t_s`.
    fn state_at(&self, t_s: f64) -> KinSample;
}

impl Trajectory for Walk {
    fn duration_s(&self) -> f64 {
        Walk::duration_s(self)
    }
    fn state_at(&self, t_s: f64) -> KinSample {
        Walk::state_at(self, t_s)
    }
}

/// Simulates the gyroscope and accelerometer of a phone carried along `kin.walk`.
pub fn simulate_imu(
    kin: &Kinematics,
    errors: &ImuErrors,
    seed: u64,
) -> Result<ImuStreams, SimError> {
    simulate_imu_on(&kin.walk, errors, seed)
}

/// Simulates the gyroscope and accelerometer of a phone moving along any [`Trajectory`].
pub fn simulate_imu_on(
    walk: &dyn Trajectory,
    errors: &ImuErrors,
    seed: u64,
) -> Result<ImuStreams, SimError> {
    let rate = errors.rate_hz;
    if !(rate.is_finite() && rate > 0.0) {
        return Err(SimError::InvalidSensor(format!("IMU rate {rate} Hz")));
    }
    let dt = 1.0 / rate;
    let n = (walk.duration_s() * rate).floor() as usize + 1;
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let unit = Normal::new(0.0, 1.0).map_err(|e| SimError::InvalidSensor(e.to_string()))?;
    let times = jittered_times(n, dt, errors.jitter_s, &mut rng, &unit);
    let mut out = ImuStreams {
        gyro: Vec::with_capacity(n),
        accel: Vec::with_capacity(n),
        gyro_bias_rad_s: Vec::with_capacity(n),
        accel_bias_m_s2: Vec::with_capacity(n),
    };
    let mut bg = errors.gyro_bias_rad_s;
    let mut ba = errors.accel_bias_m_s2;
    let sg = errors.gyro_noise_rad_s_sqrt_hz * rate.sqrt();
    let sa = errors.accel_noise_m_s2_sqrt_hz * rate.sqrt();
    let rwg = errors.gyro_bias_rw_rad_s_sqrt_s * dt.sqrt();
    let rwa = errors.accel_bias_rw_m_s2_sqrt_s * dt.sqrt();
    for &t in &times {
        let s = walk.state_at(t);
        let mut w = s.omega_b_rad_s;
        for k in 0..3 {
            w[k] = w[k] * (1.0 + errors.gyro_scale[k]) + bg[k] + sg * unit.sample(&mut rng);
            bg[k] += rwg * unit.sample(&mut rng);
        }
        out.gyro.push(Reading3 { t_s: t, xyz: w });
        out.gyro_bias_rad_s.push(bg);

        let ta = t + errors.accel_time_offset_s;
        let sa_state = if errors.accel_time_offset_s == 0.0 {
            s
        } else {
            walk.state_at(ta)
        };
        let mut f = specific_force_b(&sa_state);
        for k in 0..3 {
            f[k] = f[k] * (1.0 + errors.accel_scale[k]) + ba[k] + sa * unit.sample(&mut rng);
            ba[k] += rwa * unit.sample(&mut rng);
        }
        out.accel.push(Reading3 { t_s: ta, xyz: f });
        out.accel_bias_m_s2.push(ba);
    }
    Ok(out)
}

/// Specific force in the body frame: `f_b = c_bn (a_n - g_n)`, `g_n = [0, 0, -g]`.
pub fn specific_force_b(s: &KinSample) -> [f64; 3] {
    let a = s.acc_n_m_s2;
    let f_n = [a[0], a[1], a[2] + GRAVITY_M_S2];
    mat_vec(&transpose(&s.c_nb), &f_n)
}

/// Error model of a smartphone magnetometer.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct MagErrors {
    /// Sample rate, Hz.
    pub rate_hz: f64,
    /// Sample-time jitter, seconds.
    pub jitter_s: f64,
    /// Hard-iron offset added in the body frame, µT.
    pub hard_iron_ut: [f64; 3],
    /// Soft-iron matrix (`m = S * field + hard_iron`), row-major; identity = none.
    pub soft_iron: [[f64; 3]; 3],
    /// White noise per sample and axis, µT (1 σ).
    pub noise_ut: f64,
    /// Output quantisation step, µT (0 = none).
    pub resolution_ut: f64,
}

impl MagErrors {
    /// A phone magnetometer at `rate_hz`: 0.4 µT noise, 0.15 µT resolution, no soft iron,
    /// and a hard-iron offset of 10-40 µT in a random direction drawn from `seed`.
    pub fn midrange(rate_hz: f64, seed: u64) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x6d61_676c_6f63);
        let unit = Normal::new(0.0, 1.0).expect("valid normal");
        let dir: [f64; 3] = [0; 3].map(|_| unit.sample(&mut rng));
        let norm = (dir[0] * dir[0] + dir[1] * dir[1] + dir[2] * dir[2])
            .sqrt()
            .max(1e-9);
        let mag = rng.random_range(10.0..40.0);
        Self {
            rate_hz,
            jitter_s: 1e-3,
            hard_iron_ut: dir.map(|d| d / norm * mag),
            soft_iron: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
            noise_ut: 0.4,
            resolution_ut: 0.15,
        }
    }

    /// An exact magnetometer (no offset, noise or quantisation).
    pub fn perfect(rate_hz: f64) -> Self {
        Self {
            rate_hz,
            jitter_s: 0.0,
            hard_iron_ut: [0.0; 3],
            soft_iron: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
            noise_ut: 0.0,
            resolution_ut: 0.0,
        }
    }
}

/// One magnetometer reading.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct MagReading {
    /// Time, seconds.
    pub t_s: f64,
    /// Measured field, µT, body frame.
    pub field_ut: [f64; 3],
}

/// Simulates the magnetometer along `kin.walk`; `field_n(pos_n_m)` is the true field in
/// ENU (µT) at a point.
pub fn simulate_mag(
    kin: &Kinematics,
    field_n: &dyn Fn([f64; 3]) -> [f64; 3],
    errors: &MagErrors,
    seed: u64,
) -> Result<Vec<MagReading>, SimError> {
    simulate_mag_on(&kin.walk, field_n, errors, seed)
}

/// Simulates the magnetometer of a phone moving along any [`Trajectory`].
pub fn simulate_mag_on(
    walk: &dyn Trajectory,
    field_n: &dyn Fn([f64; 3]) -> [f64; 3],
    errors: &MagErrors,
    seed: u64,
) -> Result<Vec<MagReading>, SimError> {
    let rate = errors.rate_hz;
    if !(rate.is_finite() && rate > 0.0) {
        return Err(SimError::InvalidSensor(format!(
            "magnetometer rate {rate} Hz"
        )));
    }
    let n = (walk.duration_s() * rate).floor() as usize + 1;
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let unit = Normal::new(0.0, 1.0).map_err(|e| SimError::InvalidSensor(e.to_string()))?;
    let times = jittered_times(n, 1.0 / rate, errors.jitter_s, &mut rng, &unit);
    let mut out = Vec::with_capacity(n);
    for &t in &times {
        let s = walk.state_at(t);
        let b_n = field_n(s.pos_n_m);
        let b_b = mat_vec(&transpose(&s.c_nb), &b_n);
        let mut m = mat_vec(&errors.soft_iron, &b_b);
        for (mk, hk) in m.iter_mut().zip(errors.hard_iron_ut) {
            *mk += hk + errors.noise_ut * unit.sample(&mut rng);
            if errors.resolution_ut > 0.0 {
                *mk = (*mk / errors.resolution_ut).round() * errors.resolution_ut;
            }
        }
        out.push(MagReading {
            t_s: t,
            field_ut: m,
        });
    }
    Ok(out)
}

/// `n` increasing sample times `k * dt` plus Gaussian jitter clipped to ±dt/3.
fn jittered_times(
    n: usize,
    dt: f64,
    jitter_s: f64,
    rng: &mut ChaCha8Rng,
    unit: &Normal<f64>,
) -> Vec<f64> {
    (0..n)
        .map(|k| {
            let j = if jitter_s > 0.0 {
                (jitter_s * unit.sample(rng)).clamp(-dt / 3.0, dt / 3.0)
            } else {
                0.0
            };
            (k as f64 * dt + j).max(0.0)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{GaitParams, Leg, WalkPlan};

    fn line() -> Kinematics {
        let plan = WalkPlan {
            start_m: [0.0, 0.0],
            start_heading_rad: None,
            legs: vec![
                Leg::Stand { duration_s: 1.0 },
                Leg::Walk { to_m: [0.0, 20.0] },
                Leg::Stand { duration_s: 1.0 },
            ],
        };
        simulate_walk(&plan, &GaitParams::default(), 100.0).unwrap()
    }

    #[test]
    fn static_phone_measures_gravity_and_earth_field() {
        let kin = line();
        let imu = simulate_imu(&kin, &ImuErrors::perfect(100.0), 1).unwrap();
        let f = imu.accel[10].xyz;
        let norm = (f[0] * f[0] + f[1] * f[1] + f[2] * f[2]).sqrt();
        assert!((norm - GRAVITY_M_S2).abs() < 1e-6, "{norm}");
        // Pitched up by 15° about body x: gravity reaction has a +y component.
        let pitch = f[1].atan2(f[2]);
        assert!((pitch - 15f64.to_radians()).abs() < 1e-6, "{pitch}");
        let field = |_p: [f64; 3]| [0.0, 25.0, -43.3];
        let mag = simulate_mag(&kin, &field, &MagErrors::perfect(50.0), 2).unwrap();
        let m = mag[5].field_ut;
        let norm_m = (m[0] * m[0] + m[1] * m[1] + m[2] * m[2]).sqrt();
        assert!((norm_m - (25.0f64.powi(2) + 43.3f64.powi(2)).sqrt()).abs() < 1e-9);
    }

    #[test]
    fn midrange_errors_are_within_the_stated_ranges_and_deterministic() {
        let e = ImuErrors::midrange(100.0, 7);
        assert_eq!(e, ImuErrors::midrange(100.0, 7));
        for b in e.gyro_bias_rad_s {
            let d = b.abs().to_degrees();
            assert!((0.05..0.2).contains(&d), "{d}");
        }
        let m = MagErrors::midrange(50.0, 7);
        let h = m.hard_iron_ut;
        let n = (h[0] * h[0] + h[1] * h[1] + h[2] * h[2]).sqrt();
        assert!((10.0..40.0).contains(&n));
        let kin = line();
        let a = simulate_imu(&kin, &e, 3).unwrap();
        let b = simulate_imu(&kin, &e, 3).unwrap();
        assert_eq!(a.gyro, b.gyro);
        assert!(a.gyro.windows(2).all(|w| w[1].t_s > w[0].t_s));
    }
}

//! Motion-state detection: the static detector (eq. 4) and the step detector with the
//! Weinberg step length.

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use crate::attitude::STANDARD_GRAVITY_M_S2;
use crate::types::ImuSample;

/// Capacity of the static detector's window, samples (2.5 s at 200 Hz).
pub const STATIC_WINDOW_CAPACITY: usize = 512;

/// Static detector settings (eq. 4).
///
/// The sigmas are the *per-sample* standard deviations of a still phone: sensor white
/// noise at the sample rate plus the residual gyro bias, which the detector sees as
/// rotation. For a mid-range phone at 100 Hz (gyro 0.01 °/s/√Hz → 0.1 °/s; residual bias
/// up to 0.2 °/s; accel 200 µg/√Hz → 0.02 m/s²) the sigmas would be 0.5 °/s and
/// 0.05 m/s². But a phone held in the hand by a walker who stands is only
/// quasi-static: in the IPIN 2023 floor-0 logs (two Samsung phones) a standing walker's
/// phone shows a gyro rms of 0.07-0.12 rad/s (4-7 °/s of tremor) and an accelerometer
/// norm sd of 0.05-0.2 m/s², walking 0.3-1 rad/s and 0.8-1.3 m/s² (ILC walks: up to
/// 2 rad/s and 7 m/s²). With the default gyro sigma 1.5 °/s and accel sigma 0.05 m/s²,
/// standing gives T ≈ 10-30, walking T > 300, and the threshold 80 sits between (at
/// 0.5 °/s the tremor alone gives T > 100 and the stands were missed, so no ZUPT ran).
/// Lower the threshold (e.g. 25) for phones on a table or a tripod.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct StaticConfig {
    /// Window length W, seconds. Default 0.5.
    pub window_s: f64,
    /// Gyro sigma σ_ω, rad/s. Default 1.5 °/s (hand tremor, see above; a turn on the
    /// spot at 17 °/s still gives T > 100).
    pub gyro_sigma_rad_s: f64,
    /// Accelerometer sigma σ_f, m/s². Default 0.05.
    pub accel_sigma_m_s2: f64,
    /// Threshold ε. Default 80.
    pub threshold: f64,
    /// Gravity magnitude, m/s². Default 9.80665.
    pub gravity_m_s2: f64,
}

impl Default for StaticConfig {
    fn default() -> Self {
        Self {
            window_s: 0.5,
            gyro_sigma_rad_s: 1.5f64.to_radians(),
            accel_sigma_m_s2: 0.05,
            threshold: 80.0,
            gravity_m_s2: STANDARD_GRAVITY_M_S2,
        }
    }
}

/// The static (stance) detector of eq. 4 over a sliding time window.
///
/// `T = (1/W) Σ_k ( |ω_k|² / σ_ω² + |f_k − g f̄/|f̄||² / σ_f² ) < ε`; the accelerometer term
/// is squared (the generalised-likelihood-ratio form; the paper's typesetting drops the
/// square). The window holds the samples of the last `window_s` seconds (at most
/// [`STATIC_WINDOW_CAPACITY`]); it is not static until the window is full.
#[derive(Debug, Clone)]
pub struct StaticDetector {
    cfg: StaticConfig,
    t: [f64; STATIC_WINDOW_CAPACITY],
    w: [Vector3<f64>; STATIC_WINDOW_CAPACITY],
    f: [Vector3<f64>; STATIC_WINDOW_CAPACITY],
    head: usize,
    len: usize,
    first_t_s: Option<f64>,
    last_statistic: f64,
    last_accel_statistic: f64,
    last_accel_spread: f64,
    /// Running sums over the window: `Σ f`, `Σ ω`, `Σ |f|²`, `Σ |ω|²` (recomputed from
    /// the window every `STATIC_WINDOW_CAPACITY` samples, so round-off cannot build up).
    sum_f: Vector3<f64>,
    sum_w: Vector3<f64>,
    sum_f2: f64,
    sum_w2: f64,
    pushes: usize,
}

impl StaticDetector {
    /// A detector with the given settings.
    pub fn new(cfg: StaticConfig) -> Self {
        Self {
            cfg,
            t: [0.0; STATIC_WINDOW_CAPACITY],
            w: [Vector3::zeros(); STATIC_WINDOW_CAPACITY],
            f: [Vector3::zeros(); STATIC_WINDOW_CAPACITY],
            head: 0,
            len: 0,
            first_t_s: None,
            last_statistic: f64::INFINITY,
            last_accel_statistic: f64::INFINITY,
            last_accel_spread: f64::INFINITY,
            sum_f: Vector3::zeros(),
            sum_w: Vector3::zeros(),
            sum_f2: 0.0,
            sum_w2: 0.0,
            pushes: 0,
        }
    }

    fn drop_oldest(&mut self) {
        let i = self.head;
        self.sum_f -= self.f[i];
        self.sum_w -= self.w[i];
        self.sum_f2 -= self.f[i].norm_squared();
        self.sum_w2 -= self.w[i].norm_squared();
        self.head = (self.head + 1) % STATIC_WINDOW_CAPACITY;
        self.len -= 1;
    }

    fn resum(&mut self) {
        let cap = STATIC_WINDOW_CAPACITY;
        self.sum_f = Vector3::zeros();
        self.sum_w = Vector3::zeros();
        self.sum_f2 = 0.0;
        self.sum_w2 = 0.0;
        for k in 0..self.len {
            let i = (self.head + k) % cap;
            self.sum_f += self.f[i];
            self.sum_w += self.w[i];
            self.sum_f2 += self.f[i].norm_squared();
            self.sum_w2 += self.w[i].norm_squared();
        }
    }

    /// Turns every vector of the window (and the running sums) by `rot`, a rotation of
    /// the body frame (e.g. [`crate::PdrConfig::upright_frame_pitch_deg`]'s): the window
    /// then holds the samples as if they had come in the new frame.
    pub fn turn_frame(&mut self, rot: impl Fn(Vector3<f64>) -> Vector3<f64>) {
        for v in self.w.iter_mut().chain(self.f.iter_mut()) {
            *v = rot(*v);
        }
        self.sum_f = rot(self.sum_f);
        self.sum_w = rot(self.sum_w);
    }

    /// Adds a sample; returns whether the window ending at it is static.
    pub fn push(&mut self, s: &ImuSample) -> bool {
        let cap = STATIC_WINDOW_CAPACITY;
        if self.len == cap {
            self.drop_oldest();
        }
        let i = (self.head + self.len) % cap;
        self.t[i] = s.t_s;
        self.w[i] = Vector3::from(s.gyro_rad_s);
        self.f[i] = Vector3::from(s.accel_m_s2);
        self.len += 1;
        self.sum_f += self.f[i];
        self.sum_w += self.w[i];
        self.sum_f2 += self.f[i].norm_squared();
        self.sum_w2 += self.w[i].norm_squared();
        let first = *self.first_t_s.get_or_insert(s.t_s);
        // Drop samples older than the window.
        while self.len > 1 && s.t_s - self.t[(self.head + 1) % cap] >= self.cfg.window_s {
            self.drop_oldest();
        }
        self.pushes += 1;
        if self.pushes % cap == 0 {
            self.resum();
        }
        if s.t_s - first < self.cfg.window_s {
            self.last_statistic = f64::INFINITY;
            self.last_accel_statistic = f64::INFINITY;
            self.last_accel_spread = f64::INFINITY;
            return false;
        }
        (
            self.last_statistic,
            self.last_accel_statistic,
            self.last_accel_spread,
        ) = self.statistics();
        self.last_statistic < self.cfg.threshold
    }

    /// Eq. 4 from the running sums, and its accelerometer term alone: with
    /// `g_b = g Σf / |Σf|`, `Σ |f_k − g_b|² = Σ |f_k|² − 2 g |Σf| + n g²` (O(1) per sample
    /// instead of two passes over the window).
    /// The third value is the accelerometer's spread about the window mean alone,
    /// `Σ |f_k − f̄|² / (n σ_f²)` = the second less `n (|f̄| − g)² / (n σ_f²)`.
    fn statistics(&self) -> (f64, f64, f64) {
        let nf = self.sum_f.norm();
        if nf <= 0.0 {
            return (f64::INFINITY, f64::INFINITY, f64::INFINITY);
        }
        let g = self.cfg.gravity_m_s2;
        let n = self.len as f64;
        let sum_f2 = (self.sum_f2 - 2.0 * g * nf + n * g * g).max(0.0);
        let sum_w2 = self.sum_w2.max(0.0);
        let accel = sum_f2 / self.cfg.accel_sigma_m_s2.powi(2);
        let spread = (self.sum_f2 - nf * nf / n).max(0.0) / self.cfg.accel_sigma_m_s2.powi(2);
        // Eq. 4.
        (
            (sum_w2 / self.cfg.gyro_sigma_rad_s.powi(2) + accel) / n,
            accel / n,
            spread / n,
        )
    }

    /// The accelerometer term of eq. 4 of the last sample (∞ until the window is full):
    /// small for a phone that turns about the vertical without moving.
    pub fn last_accel_statistic(&self) -> f64 {
        self.last_accel_statistic
    }

    /// The accelerometer's spread about its window mean of the last sample,
    /// `Σ |f_k − f̄|² / (n σ_f²)` (∞ until the window is full): the accelerometer term
    /// without its `(|f̄| − g)²` part, which a phone's accelerometer offset or scale
    /// error sets (0.06-0.1 m/s² on the ILC and IPIN phones, i.e. 1.4-3.6 in σ_f² units)
    /// and which motion barely moves (a steady horizontal acceleration `a` changes |f̄|
    /// by `a²/2g` only).
    pub fn last_accel_spread(&self) -> f64 {
        self.last_accel_spread
    }

    /// The statistic `T` of the last sample (∞ until the window is full).
    pub fn last_statistic(&self) -> f64 {
        self.last_statistic
    }

    /// Mean raw gyro over the current window, rad/s.
    pub fn mean_gyro_rad_s(&self) -> Vector3<f64> {
        self.sum_w / self.len.max(1) as f64
    }

    /// Number of samples in the window.
    pub fn window_len(&self) -> usize {
        self.len
    }
}

/// Step detector and step-length settings.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct StepConfig {
    /// Cut-off of the low-pass filter on `|f| − g` (two cascaded first-order stages), Hz.
    /// Default 4 Hz: keeps the step frequency (1.4-2.4 Hz), removes impact spikes.
    pub lowpass_hz: f64,
    /// The filtered signal must exceed this to arm a peak, m/s². Default 0.6.
    pub min_peak_m_s2: f64,
    /// Minimum peak-to-valley amplitude of a step, m/s². Default 1.0.
    pub min_amplitude_m_s2: f64,
    /// Minimum time between steps, s. Default 0.3 (at most 3.3 steps/s).
    pub min_interval_s: f64,
    /// Longest step: a step later than this after the previous one starts a new walk
    /// (no step velocity from it), s. Default 1.5.
    pub max_interval_s: f64,
    /// Weinberg constant K of `SL = K (a_max − a_min)^¼`, m/(m/s²)^¼. Default 0.45
    /// (calibrate per walker with [`weinberg_k_from_distance`]).
    pub weinberg_k: f64,
    /// Gravity magnitude, m/s².
    pub gravity_m_s2: f64,
}

impl Default for StepConfig {
    fn default() -> Self {
        Self {
            lowpass_hz: 4.0,
            min_peak_m_s2: 0.6,
            min_amplitude_m_s2: 1.0,
            min_interval_s: 0.3,
            max_interval_s: 1.5,
            weinberg_k: 0.45,
            gravity_m_s2: STANDARD_GRAVITY_M_S2,
        }
    }
}

/// A detected step.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct DetectedStep {
    /// Time of the acceleration peak, s.
    pub t_peak_s: f64,
    /// Time the peak was confirmed (the current sample), s.
    pub t_detect_s: f64,
    /// Peak-to-valley amplitude `a_max − a_min` of the filtered norm, m/s².
    pub amplitude_m_s2: f64,
    /// Weinberg step length, m.
    pub length_m: f64,
    /// Time since the previous step's peak, s (`None` for the first step of a walk).
    pub interval_s: Option<f64>,
}

/// Weinberg step length `SL = K (a_max − a_min)^¼`.
pub fn weinberg_step_length(k: f64, amplitude_m_s2: f64) -> f64 {
    k * amplitude_m_s2.max(0.0).powf(0.25)
}

/// Calibrates the Weinberg K from the amplitudes of the steps of a walk of known length:
/// `K = D / Σ amplitude^¼`. `None` when there are no usable steps.
pub fn weinberg_k_from_distance(amplitudes_m_s2: &[f64], distance_m: f64) -> Option<f64> {
    let s: f64 = amplitudes_m_s2.iter().map(|a| a.max(0.0).powf(0.25)).sum();
    (s > 0.0 && distance_m.is_finite() && distance_m > 0.0).then(|| distance_m / s)
}

/// One survey walk for [`weinberg_k_from_walks`]: its IMU samples (time order) and its
/// ground-truth marks `(t_s, [x_m, y_m])` (time order, e.g. waypoints or landmarks).
#[derive(Debug, Clone, Copy)]
pub struct CalibrationWalk<'a> {
    /// IMU samples, time order.
    pub imu: &'a [ImuSample],
    /// Ground-truth marks, time order.
    pub marks: &'a [(f64, [f64; 2])],
}

/// Weinberg K fitted on survey walks with ground-truth marks (legitimate for a test
/// walk of the same phone and walker; never use the test walk's own truth): the steps
/// the detector finds between each walk's first and last mark against the length of the
/// polyline through the marks, pooled over the walks, `K = Σ D / Σ amplitude^¼`. The
/// polyline is shorter than the walked path where the walker cuts no corners but
/// detours between marks, so K is a lower bound there. `None` when no walk has both
/// steps and a non-zero distance.
pub fn weinberg_k_from_walks(walks: &[CalibrationWalk<'_>], cfg: &StepConfig) -> Option<f64> {
    let (mut dist_m, mut sum_q) = (0.0, 0.0);
    for w in walks {
        let (Some(first), Some(last)) = (w.marks.first(), w.marks.last()) else {
            continue;
        };
        let d: f64 = w
            .marks
            .windows(2)
            .map(|p| (p[1].1[0] - p[0].1[0]).hypot(p[1].1[1] - p[0].1[1]))
            .filter(|d| d.is_finite())
            .sum();
        let mut det = StepDetector::new(*cfg);
        let mut q = 0.0;
        for s in w.imu {
            if let Some(st) = det.push(s.t_s, &s.accel_m_s2) {
                if st.t_peak_s >= first.0 && st.t_peak_s <= last.0 {
                    q += st.amplitude_m_s2.max(0.0).powf(0.25);
                }
            }
        }
        if d > 0.0 && q > 0.0 {
            dist_m += d;
            sum_q += q;
        }
    }
    (sum_q > 0.0).then(|| dist_m / sum_q)
}

/// Peak detection on the acceleration norm.
///
/// The norm `|f| − g` is independent of how the phone is held and almost blind to lateral
/// sway (a horizontal acceleration `a` changes the norm by only `a²/2g`). It is low-pass
/// filtered; a peak arms when the signal exceeds `min_peak_m_s2`, its maximum is tracked
/// while the signal stays above zero, and it is confirmed when the signal falls back
/// below zero, if the peak-to-valley amplitude (valley = minimum since the previous
/// peak) reaches `min_amplitude_m_s2` and the previous step is at least
/// `min_interval_s` earlier. Double humps of one step therefore give one step.
#[derive(Debug, Clone)]
pub struct StepDetector {
    cfg: StepConfig,
    lp1: f64,
    lp2: f64,
    last_t_s: Option<f64>,
    armed: bool,
    peak: f64,
    peak_t_s: f64,
    valley: f64,
    last_step_t_s: Option<f64>,
    last_filtered: f64,
}

impl StepDetector {
    /// A detector with the given settings.
    pub fn new(cfg: StepConfig) -> Self {
        Self {
            cfg,
            lp1: 0.0,
            lp2: 0.0,
            last_t_s: None,
            armed: false,
            peak: f64::NEG_INFINITY,
            peak_t_s: 0.0,
            valley: 0.0,
            last_step_t_s: None,
            last_filtered: 0.0,
        }
    }

    /// The settings.
    pub fn config(&self) -> &StepConfig {
        &self.cfg
    }

    /// The filtered `|f| − g` of the last sample, m/s².
    pub fn last_filtered_m_s2(&self) -> f64 {
        self.last_filtered
    }

    /// Adds an accelerometer sample (body frame, m/s²) at `t_s`; returns a step when
    /// one is confirmed at this sample.
    pub fn push(&mut self, t_s: f64, accel_m_s2: &[f64; 3]) -> Option<DetectedStep> {
        let a = Vector3::from(*accel_m_s2).norm() - self.cfg.gravity_m_s2;
        if !a.is_finite() {
            return None;
        }
        let x = match self.last_t_s {
            None => {
                self.lp1 = a;
                self.lp2 = a;
                a
            }
            Some(t0) => {
                let dt = (t_s - t0).max(0.0);
                let tau = 1.0 / (2.0 * std::f64::consts::PI * self.cfg.lowpass_hz);
                let alpha = dt / (tau + dt);
                self.lp1 += alpha * (a - self.lp1);
                self.lp2 += alpha * (self.lp1 - self.lp2);
                self.lp2
            }
        };
        self.last_t_s = Some(t_s);
        self.last_filtered = x;
        let mut out = None;
        if self.armed {
            if x > self.peak {
                self.peak = x;
                self.peak_t_s = t_s;
            }
            if x < 0.0 {
                self.armed = false;
                let amplitude = self.peak - self.valley;
                let interval = self.last_step_t_s.map(|t| self.peak_t_s - t);
                let spaced = interval.is_none_or(|dt| dt >= self.cfg.min_interval_s);
                if amplitude >= self.cfg.min_amplitude_m_s2 && spaced {
                    let interval_s = interval.filter(|dt| *dt <= self.cfg.max_interval_s);
                    out = Some(DetectedStep {
                        t_peak_s: self.peak_t_s,
                        t_detect_s: t_s,
                        amplitude_m_s2: amplitude,
                        length_m: weinberg_step_length(self.cfg.weinberg_k, amplitude),
                        interval_s,
                    });
                    self.last_step_t_s = Some(self.peak_t_s);
                    self.valley = x;
                }
                // Otherwise the peak was too small, or too soon after the last step
                // (part of the same step): keep the valley and look for the next one.
            }
        } else {
            self.valley = self.valley.min(x);
            if x > self.cfg.min_peak_m_s2 {
                self.armed = true;
                self.peak = x;
                self.peak_t_s = t_s;
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Eq. 4 over the window by two passes, as written in the paper.
    fn two_pass_statistic(d: &StaticDetector) -> f64 {
        let idx = |k: usize| (d.head + k) % STATIC_WINDOW_CAPACITY;
        let sum_f: Vector3<f64> = (0..d.len).map(|k| d.f[idx(k)]).sum();
        let g_b = sum_f * (d.cfg.gravity_m_s2 / sum_f.norm());
        let (mut sw, mut sf) = (0.0, 0.0);
        for k in 0..d.len {
            sw += d.w[idx(k)].norm_squared();
            sf += (d.f[idx(k)] - g_b).norm_squared();
        }
        (sw / d.cfg.gyro_sigma_rad_s.powi(2) + sf / d.cfg.accel_sigma_m_s2.powi(2)) / d.len as f64
    }

    #[test]
    fn running_sums_match_the_two_pass_statistic() {
        // Jittery 200 Hz so the window length varies; long enough to wrap the ring
        // and the re-summation many times; still and moving stretches alternate.
        let g = STANDARD_GRAVITY_M_S2;
        let mut d = StaticDetector::new(StaticConfig::default());
        let mut t = 0.0;
        for k in 0..5000 {
            t += 0.005 * (1.0 + 0.3 * (k as f64 * 0.77).sin());
            let moving = (k / 700) % 2 == 1;
            let a = if moving { 2.0 } else { 0.02 };
            let s = ImuSample {
                t_s: t,
                gyro_rad_s: [
                    0.01 * (k as f64 * 0.3).sin(),
                    a * 0.1 * (k as f64 * 0.11).cos(),
                    0.002,
                ],
                accel_m_s2: [
                    a * (k as f64 * 0.21).sin(),
                    0.1,
                    g + a * (k as f64 * 0.13).cos(),
                ],
            };
            d.push(&s);
            if t >= d.cfg.window_s + 0.01 {
                let two = two_pass_statistic(&d);
                let run = d.last_statistic();
                assert!(
                    (run - two).abs() <= 1e-9 * two.max(1.0),
                    "sample {k}: running {run} vs two-pass {two}"
                );
            }
        }
    }

    #[test]
    fn still_phone_is_static_and_rotation_is_not() {
        let g = STANDARD_GRAVITY_M_S2;
        let mut d = StaticDetector::new(StaticConfig::default());
        let mut any = false;
        for k in 0..200 {
            let s = ImuSample {
                t_s: k as f64 * 0.01,
                gyro_rad_s: [1e-3, -1e-3, 5e-4],
                accel_m_s2: [0.01, 0.0, g],
            };
            any |= d.push(&s);
        }
        assert!(any && d.last_statistic() < 25.0);
        let mut d = StaticDetector::new(StaticConfig::default());
        for k in 0..200 {
            let s = ImuSample {
                t_s: k as f64 * 0.01,
                gyro_rad_s: [0.0, 0.0, 0.3],
                accel_m_s2: [0.0, 0.0, g],
            };
            assert!(!d.push(&s));
        }
    }

    #[test]
    fn the_spread_ignores_an_accelerometer_offset_and_sees_motion() {
        // A turning phone that does not translate, its accelerometer 0.15 m/s² off g:
        // eq. 4's accelerometer term is (0.15 / 0.05)² = 9, its spread about the mean ~0.
        let g = STANDARD_GRAVITY_M_S2;
        let mut d = StaticDetector::new(StaticConfig::default());
        for k in 0..200 {
            d.push(&ImuSample {
                t_s: k as f64 * 0.01,
                gyro_rad_s: [0.0, 0.0, 1.5],
                accel_m_s2: [0.0, 0.0, g + 0.15],
            });
        }
        assert!((d.last_accel_statistic() - 9.0).abs() < 1e-6);
        assert!(d.last_accel_spread() < 1e-6);
        // A 0.5 m/s² sway: spread (0.5² / 2) / 0.05² = 50, the term as much more.
        let mut d = StaticDetector::new(StaticConfig::default());
        for k in 0..200 {
            let t_s = k as f64 * 0.01;
            d.push(&ImuSample {
                t_s,
                gyro_rad_s: [0.0, 0.0, 1.5],
                accel_m_s2: [0.5 * (std::f64::consts::TAU * 2.0 * t_s).sin(), 0.0, g],
            });
        }
        let (term, spread) = (d.last_accel_statistic(), d.last_accel_spread());
        assert!(
            (spread - 50.0).abs() < 5.0 && term >= spread - 1e-9,
            "{term} {spread}"
        );
    }

    #[test]
    fn counts_sinusoidal_steps_and_ignores_sway() {
        let g = STANDARD_GRAVITY_M_S2;
        let mut d = StepDetector::new(StepConfig::default());
        let (f_step, n_steps) = (1.8, 50);
        let mut count = 0;
        let dur = n_steps as f64 / f_step;
        let mut k = 0;
        loop {
            let t = k as f64 * 0.01;
            if t > dur + 1.0 {
                break;
            }
            k += 1;
            let w = 2.0 * std::f64::consts::PI * f_step;
            let vert = if t < dur {
                2.5 * (w * t - 1.0).sin()
            } else {
                0.0
            };
            // Strong lateral sway at half the step frequency.
            let lat = 1.5 * (0.5 * w * t).sin();
            if d.push(t, &[lat, 0.3 * (w * t).cos(), g + vert]).is_some() {
                count += 1;
            }
        }
        assert!((count as i64 - n_steps as i64).abs() <= 1, "{count}");
    }

    #[test]
    fn weinberg_k_from_walks_recovers_the_k_of_a_sinusoidal_walk() {
        let g = STANDARD_GRAVITY_M_S2;
        let (f_step, n_steps, amp) = (1.8, 40, 2.5);
        let dur = n_steps as f64 / f_step;
        let imu: Vec<ImuSample> = (0..((dur + 2.0) * 100.0) as usize)
            .map(|k| {
                let t = k as f64 * 0.01;
                let w = 2.0 * std::f64::consts::PI * f_step;
                let vert = if t > 0.5 && t < dur + 0.5 {
                    amp * (w * (t - 0.5)).sin()
                } else {
                    0.0
                };
                ImuSample {
                    t_s: t,
                    gyro_rad_s: [0.0; 3],
                    accel_m_s2: [0.0, 0.0, g + vert],
                }
            })
            .collect();
        let cfg = StepConfig::default();
        // The detected amplitudes, to know what K the marks imply.
        let mut det = StepDetector::new(cfg);
        let q: f64 = imu
            .iter()
            .filter_map(|s| det.push(s.t_s, &s.accel_m_s2))
            .map(|st| st.amplitude_m_s2.powf(0.25))
            .sum();
        let k_true = 0.5;
        let d = k_true * q;
        // An L-shaped walk of length d, marks spanning all steps.
        let marks = [
            (0.0, [0.0, 0.0]),
            (dur * 0.5, [0.6 * d, 0.0]),
            (dur + 2.0, [0.6 * d, 0.4 * d]),
        ];
        let walks = [CalibrationWalk {
            imu: &imu,
            marks: &marks,
        }];
        let k = weinberg_k_from_walks(&walks, &cfg).unwrap();
        assert!((k - k_true).abs() < 1e-9, "{k}");
        assert!(weinberg_k_from_walks(
            &[CalibrationWalk {
                imu: &imu,
                marks: &[]
            }],
            &cfg
        )
        .is_none());
    }

    #[test]
    fn weinberg_calibration_round_trip() {
        let amps = [3.0, 4.0, 5.0];
        let k = weinberg_k_from_distance(&amps, 2.0).unwrap();
        let d: f64 = amps.iter().map(|a| weinberg_step_length(k, *a)).sum();
        assert!((d - 2.0).abs() < 1e-12);
        assert!(weinberg_k_from_distance(&[], 2.0).is_none());
    }
}

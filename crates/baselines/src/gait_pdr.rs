//! Gait (step-and-heading) PDR: the classic alternative to the INS-based PDR.
//!
//! Position moves only at steps: `p += SL · [cos ψ̄, sin ψ̄]`, with the step detector and
//! Weinberg step length of `ins-pdr` ([`StepDetector`]) and the heading `ψ̄` of body +y
//! averaged over the step. The attitude comes from an attitude-only filter: the gyro
//! integrated as a quaternion, with a gyro bias taken from the mean gyro of the initial
//! alignment window (the phone is assumed still there), and roll and pitch pulled toward
//! the accelerometer's gravity direction by a complementary (Mahony-type proportional)
//! correction while the specific force is close to `g`. The correction axis is horizontal,
//! so heading is the integrated gyro alone, as for the INS-based PDR between ZARUs.
//!
//! A step the detector misses is distance lost for good, which is what the paper's
//! step-detection-failure experiment (section 3.1) shows.

use ins_pdr::attitude::{c_nb_from_euler, heading_of, roll_pitch_from_specific_force};
use ins_pdr::{ImuSample, InsPdrError, PdrInit, StepConfig, StepDetector};
use nalgebra::{UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

use crate::BaselineError;

/// Settings of [`GaitPdr`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct GaitPdrConfig {
    /// Step detector and Weinberg K (same defaults as `ins-pdr`).
    pub step: StepConfig,
    /// Alignment window at the start (roll, pitch, gyro bias), s. Default 1.
    pub align_window_s: f64,
    /// Gain of the tilt correction toward the measured gravity, 1/s. Default 0.5.
    pub tilt_gain_per_s: f64,
    /// The tilt correction runs only while `||f| − g|` is below this, m/s². Default 1.5.
    pub tilt_gate_m_s2: f64,
    /// Gravity magnitude, m/s².
    pub gravity_m_s2: f64,
}

impl Default for GaitPdrConfig {
    fn default() -> Self {
        Self {
            step: StepConfig::default(),
            align_window_s: 1.0,
            tilt_gain_per_s: 0.5,
            tilt_gate_m_s2: 1.5,
            gravity_m_s2: ins_pdr::attitude::STANDARD_GRAVITY_M_S2,
        }
    }
}

impl GaitPdrConfig {
    /// Checks the settings: the step detector's rates, intervals, Weinberg K, gravity and
    /// the alignment window finite and positive, its thresholds and the tilt gain and
    /// gate finite and not negative. The pipeline calls it when a configuration is read.
    pub fn validate(&self) -> Result<(), BaselineError> {
        let s = &self.step;
        crate::check_settings(
            "gait",
            &[
                ("step.lowpass_hz", s.lowpass_hz),
                ("step.min_interval_s", s.min_interval_s),
                ("step.max_interval_s", s.max_interval_s),
                ("step.weinberg_k", s.weinberg_k),
                ("step.gravity_m_s2", s.gravity_m_s2),
                ("align_window_s", self.align_window_s),
                ("gravity_m_s2", self.gravity_m_s2),
            ],
            &[
                ("step.min_peak_m_s2", s.min_peak_m_s2),
                ("step.min_amplitude_m_s2", s.min_amplitude_m_s2),
                ("tilt_gain_per_s", self.tilt_gain_per_s),
                ("tilt_gate_m_s2", self.tilt_gate_m_s2),
            ],
        )?;
        if s.max_interval_s < s.min_interval_s {
            return Err(BaselineError::InvalidConfig(format!(
                "gait.step.max_interval_s ({}) must be at least min_interval_s ({})",
                s.max_interval_s, s.min_interval_s
            )));
        }
        Ok(())
    }
}

/// State of the gait PDR after one IMU sample.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct GaitOutput {
    /// Time, s.
    pub t_s: f64,
    /// Horizontal position, m.
    pub pos_m: [f64; 2],
    /// Heading of body +y, rad CCW from east.
    pub heading_rad: f64,
    /// Length of a step taken at this sample, m.
    pub step_length_m: Option<f64>,
}

#[derive(Debug, Clone, Copy)]
struct Align {
    sum_f: Vector3<f64>,
    sum_w: Vector3<f64>,
    n: usize,
    t0_s: f64,
}

/// The gait PDR (see the module docs). Allocation-free per sample.
#[derive(Debug, Clone)]
pub struct GaitPdr {
    cfg: GaitPdrConfig,
    init: PdrInit,
    align: Align,
    q_nb: Option<UnitQuaternion<f64>>,
    bias_gyro_rad_s: Vector3<f64>,
    prev: Option<(f64, Vector3<f64>)>,
    step_det: StepDetector,
    pos_m: [f64; 2],
    heading_sum: [f64; 2],
    suppress: Vec<(f64, f64)>,
    steps: (usize, usize),
}

impl GaitPdr {
    /// A gait PDR starting at `init` (position and heading; roll/pitch or alignment).
    pub fn new(cfg: GaitPdrConfig, init: PdrInit) -> ins_pdr::Result<Self> {
        if !(init.pos_n_m.iter().all(|v| v.is_finite()) && init.heading_rad.is_finite()) {
            return Err(InsPdrError::InvalidInput("start not finite".into()));
        }
        let q_nb = init
            .roll_pitch_rad
            .map(|[r, p]| UnitQuaternion::from_matrix(&c_nb_from_euler(r, p, init.heading_rad)));
        Ok(Self {
            step_det: StepDetector::new(cfg.step),
            cfg,
            init,
            align: Align {
                sum_f: Vector3::zeros(),
                sum_w: Vector3::zeros(),
                n: 0,
                t0_s: f64::NAN,
            },
            q_nb,
            bias_gyro_rad_s: Vector3::zeros(),
            prev: None,
            pos_m: [init.pos_n_m[0], init.pos_n_m[1]],
            heading_sum: [0.0; 2],
            suppress: Vec::new(),
            steps: (0, 0),
        })
    }

    /// Drops every step whose peak falls in `[t0_s, t1_s]` (step-detection failure).
    pub fn suppress_steps(&mut self, t0_s: f64, t1_s: f64) {
        self.suppress.push((t0_s, t1_s));
    }

    /// Puts the walker at `pos_m` with heading `heading_rad` (e.g. the first ground-truth
    /// point after alignment), keeping roll, pitch and the gyro bias. Before alignment
    /// only the position and the initial heading change.
    pub fn reset_pose(&mut self, pos_m: [f64; 2], heading_rad: f64) -> ins_pdr::Result<()> {
        if !(pos_m.iter().all(|v| v.is_finite()) && heading_rad.is_finite()) {
            return Err(InsPdrError::InvalidInput("reset pose not finite".into()));
        }
        self.pos_m = pos_m;
        self.heading_sum = [0.0; 2];
        self.init.heading_rad = heading_rad;
        if let Some(q) = self.q_nb {
            let c = q.to_rotation_matrix().into_inner();
            let turn = heading_rad - heading_of(&c);
            self.q_nb = Some(UnitQuaternion::from_axis_angle(&Vector3::z_axis(), turn) * q);
        }
        Ok(())
    }

    /// Steps accepted and suppressed so far.
    pub fn step_counts(&self) -> (usize, usize) {
        self.steps
    }

    /// Current horizontal position, m.
    pub fn pos_m(&self) -> [f64; 2] {
        self.pos_m
    }

    /// Adds an IMU sample; `None` while aligning.
    pub fn push_imu(&mut self, s: &ImuSample) -> ins_pdr::Result<Option<GaitOutput>> {
        let vals = s
            .gyro_rad_s
            .iter()
            .chain(&s.accel_m_s2)
            .chain(std::iter::once(&s.t_s));
        if !vals.into_iter().all(|v| v.is_finite()) {
            return Err(InsPdrError::InvalidInput("IMU sample not finite".into()));
        }
        if let Some((t0, _)) = self.prev {
            if s.t_s <= t0 {
                return Err(InsPdrError::NonMonotonicTime {
                    t_s: s.t_s,
                    prev_t_s: t0,
                });
            }
        }
        let w = Vector3::from(s.gyro_rad_s);
        let f = Vector3::from(s.accel_m_s2);
        let step = self.step_det.push(s.t_s, &s.accel_m_s2);
        let Some(q) = self.q_nb else {
            let a = &mut self.align;
            if a.n == 0 {
                a.t0_s = s.t_s;
            }
            a.sum_f += f;
            a.sum_w += w;
            a.n += 1;
            if s.t_s - a.t0_s >= self.cfg.align_window_s {
                let mf = a.sum_f / a.n as f64;
                let (r, p) =
                    roll_pitch_from_specific_force(&[mf.x, mf.y, mf.z], self.cfg.gravity_m_s2)?;
                self.bias_gyro_rad_s = a.sum_w / a.n as f64;
                self.q_nb = Some(UnitQuaternion::from_matrix(&c_nb_from_euler(
                    r,
                    p,
                    self.init.heading_rad,
                )));
            }
            self.prev = Some((s.t_s, w));
            return Ok(None);
        };
        let (t0, w0) = self.prev.unwrap_or((s.t_s, w));
        self.prev = Some((s.t_s, w));
        let dt = s.t_s - t0;
        let mut rate = 0.5 * (w0 + w) - self.bias_gyro_rad_s;
        // Tilt correction toward the measured gravity direction (body frame).
        let fn_ = f.norm();
        if (fn_ - self.cfg.gravity_m_s2).abs() < self.cfg.tilt_gate_m_s2 && fn_ > 0.0 {
            let up_b = q.inverse() * Vector3::z();
            rate += (f / fn_).cross(&up_b) * self.cfg.tilt_gain_per_s;
        }
        let mut q = q * UnitQuaternion::from_scaled_axis(rate * dt);
        q.renormalize_fast();
        self.q_nb = Some(q);
        let c = q.to_rotation_matrix().into_inner();
        let heading = heading_of(&c);
        self.heading_sum[0] += heading.cos();
        self.heading_sum[1] += heading.sin();
        let mut step_length_m = None;
        if let Some(st) = step {
            let suppressed = self
                .suppress
                .iter()
                .any(|&(a, b)| st.t_peak_s >= a && st.t_peak_s <= b);
            if suppressed {
                self.steps.1 += 1;
            } else {
                self.steps.0 += 1;
                let psi = self.heading_sum[1].atan2(self.heading_sum[0]);
                self.pos_m[0] += st.length_m * psi.cos();
                self.pos_m[1] += st.length_m * psi.sin();
                self.heading_sum = [0.0; 2];
                step_length_m = Some(st.length_m);
            }
        }
        Ok(Some(GaitOutput {
            t_s: s.t_s,
            pos_m: self.pos_m,
            heading_rad: heading,
            step_length_m,
        }))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_default_settings_pass_and_bad_ones_are_refused_by_name() {
        GaitPdrConfig::default().validate().unwrap();
        let mut c = GaitPdrConfig::default();
        c.step.weinberg_k = -0.45;
        let e = c.validate().unwrap_err().to_string();
        assert!(e.contains("gait.step.weinberg_k must be positive"), "{e}");
        let c = GaitPdrConfig {
            tilt_gate_m_s2: f64::NAN,
            ..GaitPdrConfig::default()
        };
        let e = c.validate().unwrap_err().to_string();
        assert!(
            e.contains("gait.tilt_gate_m_s2 must be non-negative"),
            "{e}"
        );
        let mut c = GaitPdrConfig::default();
        c.step.max_interval_s = 0.2;
        assert!(c.validate().is_err());
    }

    #[test]
    fn still_phone_does_not_move_and_rejects_bad_time() {
        let init = PdrInit {
            pos_n_m: [1.0, 2.0, 0.0],
            heading_rad: 0.5,
            roll_pitch_rad: None,
        };
        let mut g = GaitPdr::new(GaitPdrConfig::default(), init).unwrap();
        let mut last = None;
        for k in 0..500 {
            let s = ImuSample {
                t_s: k as f64 * 0.01,
                gyro_rad_s: [0.001, -0.002, 0.003],
                accel_m_s2: [0.0, 0.0, 9.80665],
            };
            last = g.push_imu(&s).unwrap().or(last);
        }
        let o = last.unwrap();
        assert_eq!(o.pos_m, [1.0, 2.0]);
        assert!((o.heading_rad - 0.5).abs() < 1e-9);
        let s = ImuSample {
            t_s: 1.0,
            gyro_rad_s: [0.0; 3],
            accel_m_s2: [0.0, 0.0, 9.8],
        };
        assert!(g.push_imu(&s).is_err());
    }
}

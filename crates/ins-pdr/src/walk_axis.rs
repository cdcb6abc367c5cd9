//! The walking direction relative to the phone, from the accelerometer (not in the
//! paper). The step velocity update (eqs. 7-9) assumes the walker walks along body +y;
//! a phone held a few degrees off that, or turned in the hand at a stand, puts the track
//! off by that angle, and the gyro cannot tell (it sees the phone turn, not the walker).
//!
//! The gait shows the walking axis: the forward surge of the body repeats at the step
//! frequency, the lateral sway at half of it. Over each stride (the step velocity
//! update's window, `n` steps), the horizontal specific force in the level heading frame
//! (`[right, forward]` of body +y) is projected on the `n`-th harmonic of the stride,
//! `A = Σ a_h(t) e^{−i 2π n (t − t₀)/T} Δt` (complex 2-vector; the sway's half-frequency
//! and the mean, e.g. a tilt error's gravity leak, are orthogonal to it over whole
//! strides). `M = Re A Re Aᵀ + Im A Im Aᵀ` is summed over the last strides with a
//! forgetting factor; its principal axis is the walking axis (up to ±180°, resolved as the
//! one nearer body +y, since |misalignment| < 90°).

use nalgebra::{Matrix2, Vector3};
use serde::{Deserialize, Serialize};

use crate::stride_harmonic::StrideHarmonic;

/// Settings of the walking-axis estimate ([`crate::PdrConfig::walk_axis`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct WalkAxisConfig {
    /// Use the estimate in the step velocity update. Default false.
    pub enabled: bool,
    /// Memory of the estimate, strides (forgetting factor `exp(−1/memory)` per stride).
    /// Default 8.
    pub memory_strides: f64,
    /// Strides summed before an estimate is used (also after a restart). Default 3.
    pub min_strides: usize,
    /// Smallest ratio of the principal to the minor eigenvalue for an estimate (how
    /// clearly the surge has one axis). Default 2.
    pub min_axis_ratio: f64,
    /// Largest misalignment believed, rad; estimates beyond are dropped. Default 45°.
    pub max_misalignment_rad: f64,
    /// Relative to the walk after the start: the start heading (e.g. from the first two
    /// truth points) is taken as the walking direction, so the misalignment of the first
    /// walk (until the first restart) is the reference and only changes of it are
    /// applied. Default true. False: the start heading is that of body +y and the
    /// estimate is applied as it is.
    pub relative: bool,
    /// A pause of this long without steps restarts the estimate (a re-grip of the phone at
    /// a stand), s. Until `min_strides` new strides the previous value is kept. Default 2.
    pub restart_after_s: f64,
    /// Lateral sigma of the step velocity while the axis is not settled
    /// ([`WalkAxis::settled`]), m/s: the walking direction is unknown then, and a tight
    /// lateral constraint would turn the heading towards the one assumed. Default 0.5.
    pub unsettled_lateral_sigma_m_s: f64,
}

impl Default for WalkAxisConfig {
    fn default() -> Self {
        Self {
            enabled: false,
            memory_strides: 8.0,
            min_strides: 3,
            min_axis_ratio: 2.0,
            max_misalignment_rad: 45f64.to_radians(),
            relative: true,
            restart_after_s: 2.0,
            unsettled_lateral_sigma_m_s: 0.5,
        }
    }
}

/// The running estimate (see the module doc). Allocates its stride buffer once.
#[derive(Debug, Clone)]
pub struct WalkAxis {
    cfg: WalkAxisConfig,
    /// `[right, forward]` horizontal specific force of the current stride.
    stride: StrideHarmonic<2>,
    sum: Matrix2<f64>,
    strides: usize,
    /// Latest misalignment estimate (walking direction minus heading of body +y, CCW), rad.
    estimate_rad: Option<f64>,
    /// Reference of the relative mode; `None` while the first walk is still on.
    reference_rad: Option<f64>,
}

impl WalkAxis {
    /// A fresh estimate.
    pub fn new(cfg: WalkAxisConfig) -> Self {
        Self {
            cfg,
            stride: StrideHarmonic::new(),
            sum: Matrix2::zeros(),
            strides: 0,
            estimate_rad: None,
            reference_rad: None,
        }
    }

    /// Adds an epoch: its time, length, the INS heading of body +y and the n-frame
    /// specific force.
    pub fn add(&mut self, t_s: f64, dt_s: f64, heading_rad: f64, f_n_m_s2: &Vector3<f64>) {
        let (s, c) = heading_rad.sin_cos();
        let right = s * f_n_m_s2.x - c * f_n_m_s2.y;
        let forward = c * f_n_m_s2.x + s * f_n_m_s2.y;
        self.stride.push(t_s, dt_s, [right, forward]);
    }

    /// Drops the stride in progress.
    pub fn clear_stride(&mut self) {
        self.stride.clear();
    }

    /// Ends the stride in progress, of `steps` steps, adds it to the estimate and starts
    /// the next.
    pub fn end_stride(&mut self, steps: usize) {
        if let Some(([[rr, ri], [fr, fi]], period)) = self.stride.harmonic(steps) {
            let n = 1.0 / (period * period);
            let m = Matrix2::new(
                (rr * rr + ri * ri) * n,
                (rr * fr + ri * fi) * n,
                (rr * fr + ri * fi) * n,
                (fr * fr + fi * fi) * n,
            );
            let lambda = (-1.0 / self.cfg.memory_strides.max(1e-3)).exp();
            self.sum = self.sum * lambda + m;
            self.strides += 1;
            if self.strides >= self.cfg.min_strides.max(1) {
                if let Some(a) = self.axis() {
                    self.estimate_rad = Some(a);
                }
            }
        }
        self.clear_stride();
    }

    /// Misalignment of the principal axis of the summed matrix, rad, if clear enough.
    fn axis(&self) -> Option<f64> {
        let s = &self.sum;
        let (srr, srf, sff) = (s[(0, 0)], s[(0, 1)], s[(1, 1)]);
        let half_diff = 0.5 * (sff - srr);
        let root = (half_diff * half_diff + srf * srf).sqrt();
        let mean = 0.5 * (sff + srr);
        let (l1, l2) = (mean + root, mean - root);
        if !(l1 > 0.0) || l2 * self.cfg.min_axis_ratio > l1 {
            return None;
        }
        // Angle of the principal axis from forward towards right, in (−90°, 90°].
        let beta = 0.5 * (2.0 * srf).atan2(sff - srr);
        // Walking direction [right, forward] = [sin β, cos β] = [−sin α, cos α].
        let alpha = -beta;
        (alpha.abs() <= self.cfg.max_misalignment_rad).then_some(alpha)
    }

    /// A pause without steps: the phone may have been turned in the hand. The first one
    /// fixes the reference of the relative mode; the estimate restarts (its last value
    /// is kept until the new one has `min_strides`).
    pub fn restart(&mut self) {
        if self.cfg.relative && self.reference_rad.is_none() {
            self.reference_rad = self.estimate_rad;
        }
        self.sum = Matrix2::zeros();
        self.strides = 0;
        self.clear_stride();
    }

    /// A new start (the caller gives the walking direction again): everything restarts,
    /// the reference too.
    pub fn reset(&mut self) {
        self.restart();
        self.estimate_rad = None;
        self.reference_rad = None;
    }

    /// The misalignment to apply in the step velocity update, rad (walking direction
    /// minus the heading of body +y, CCW): 0 without an estimate and, in the relative
    /// mode, during the first walk.
    pub fn misalignment_rad(&self) -> f64 {
        let Some(e) = self.estimate_rad else {
            return 0.0;
        };
        if self.cfg.relative {
            match self.reference_rad {
                Some(r) => crate::attitude::wrap_angle(e - r),
                None => 0.0,
            }
        } else {
            e
        }
    }

    /// Whether the value of [`WalkAxis::misalignment_rad`] is current: false after a
    /// restart (and at the start in the absolute mode) until `min_strides` strides have
    /// been summed. Until then the walking direction is unknown, and the step velocity's
    /// lateral constraint is loosened (`unsettled_lateral_sigma_m_s`): the filter would
    /// turn the heading towards the walking direction it assumes (and the track would
    /// keep that error once the estimate is applied).
    pub fn settled(&self) -> bool {
        (self.cfg.relative && self.reference_rad.is_none())
            || self.strides >= self.cfg.min_strides.max(1)
    }

    /// The latest raw estimate, rad (`None` before `min_strides`).
    pub fn estimate_rad(&self) -> Option<f64> {
        self.estimate_rad
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A walker at 1.8 steps/s whose surge (1.9 m/s²) runs along `alpha` from body +y
    /// and whose sway (0.6 m/s², half frequency) across it, sampled at 100 Hz.
    fn walk(axis: &mut WalkAxis, alpha_rad: f64, strides: usize, t0: f64) -> f64 {
        let (f_step, dt) = (1.8_f64, 0.01_f64);
        let heading = 0.3_f64;
        let dir = heading + alpha_rad;
        let (u, r) = (
            Vector3::new(dir.cos(), dir.sin(), 0.0),
            Vector3::new(dir.sin(), -dir.cos(), 0.0),
        );
        let stride_s = 2.0 / f_step;
        let mut t = t0;
        for _ in 0..strides {
            let n = (stride_s / dt).round() as usize;
            for _ in 0..n {
                t += dt;
                let ph = std::f64::consts::TAU * f_step * t;
                let f = u * 1.9 * ph.sin()
                    + r * 0.6 * (0.5 * ph + 0.4).sin()
                    + Vector3::new(0.2, -0.1, 9.8);
                axis.add(t, dt, heading, &f);
            }
            axis.end_stride(2);
        }
        t
    }

    #[test]
    fn the_axis_of_the_surge_gives_the_misalignment() {
        let cfg = WalkAxisConfig {
            enabled: true,
            relative: false,
            ..WalkAxisConfig::default()
        };
        for a_deg in [-30.0_f64, -10.0, 0.0, 15.0, 40.0] {
            let mut axis = WalkAxis::new(cfg);
            walk(&mut axis, a_deg.to_radians(), 6, 0.0);
            let e = axis.misalignment_rad().to_degrees();
            assert!((e - a_deg).abs() < 1.0, "{a_deg}: {e}");
        }
    }

    #[test]
    fn the_relative_mode_applies_only_the_change_after_a_restart() {
        let mut axis = WalkAxis::new(WalkAxisConfig {
            enabled: true,
            ..WalkAxisConfig::default()
        });
        let t = walk(&mut axis, 10f64.to_radians(), 6, 0.0);
        assert_eq!(axis.misalignment_rad(), 0.0);
        axis.restart();
        assert_eq!(axis.misalignment_rad(), 0.0);
        walk(&mut axis, -5f64.to_radians(), 6, t + 5.0);
        let e = axis.misalignment_rad().to_degrees();
        assert!((e + 15.0).abs() < 1.0, "{e}");
        axis.reset();
        assert_eq!(axis.misalignment_rad(), 0.0);
    }
}

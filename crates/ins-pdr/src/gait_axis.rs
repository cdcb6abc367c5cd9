//! The walking direction's sign from the gait phase ([`crate::PdrConfig::axis_turn`]; not
//! in the paper). Walking vaults the body over the stance leg: its vertical
//! acceleration peaks at the double support, when the forward velocity is largest, and
//! the forward acceleration turns from propulsion to braking there. At the step
//! frequency the forward acceleration therefore leads the vertical one by a quarter
//! cycle, and a horizontal axis pointing backwards lags it. Over each stride (`n`
//! steps, from step peak to step peak) the horizontal specific force in the level
//! heading frame of body +y (`[right, forward]`) and the vertical one are projected on
//! the `n`-th harmonic, `A = Σ a(t) e^{−i 2π n (t − t₀)/T} Δt`; the lead vector
//! `L = Im(A_h conj(A_v)) / T²` points along the walking direction (a constant tilt
//! error's gravity leak, the mean, and the sway at half the step frequency are
//! orthogonal to that harmonic over whole strides).

use nalgebra::Vector3;

use crate::stride_harmonic::StrideHarmonic;

/// The lead vectors of the strides (see the module doc). Allocates its buffer once.
#[derive(Debug, Clone)]
pub struct GaitAxis {
    /// `[right, forward, vertical]` of the current stride.
    stride: StrideHarmonic<3>,
}

impl Default for GaitAxis {
    fn default() -> Self {
        Self::new()
    }
}

impl GaitAxis {
    /// An empty one.
    pub fn new() -> Self {
        Self {
            stride: StrideHarmonic::new(),
        }
    }

    /// Adds an epoch: its time, length, the body-frame specific force and the up
    /// direction in the body frame (the INS attitude's, or the gravity tracker's specific
    /// force at rest; any length), which gives the level frame of body +y. Nothing is
    /// added while body +y is within 1° of the vertical.
    pub fn add(&mut self, t_s: f64, dt_s: f64, f_b: &Vector3<f64>, up_b: &Vector3<f64>) {
        if !self.stride.has_room() {
            return;
        }
        let n = up_b.norm();
        if !(n > 0.0) {
            return;
        }
        let up = up_b / n;
        let fwd = Vector3::y() - up * up.y;
        let m = fwd.norm();
        if !(m > 0.0175) {
            return;
        }
        let fwd = fwd / m;
        let right = fwd.cross(&up);
        self.stride
            .push(t_s, dt_s, [f_b.dot(&right), f_b.dot(&fwd), f_b.dot(&up)]);
    }

    /// Drops the stride in progress.
    pub fn clear_stride(&mut self) {
        self.stride.clear();
    }

    /// Ends the stride in progress, of `steps` steps: its lead vector `[right, forward]`
    /// and the bound of its length, `|A_h| |A_v| / T²` (for a coherence), (m/s²)²
    /// (`None` for a stride too short or too long), and starts the next.
    pub fn end_stride(&mut self, steps: usize) -> Option<([f64; 2], f64)> {
        let out = self.stride.harmonic(steps).map(|(a, period)| {
            // Im(A_h conj(A_v)) = Im A_h Re A_v − Re A_h Im A_v.
            let lead = |h: [f64; 2]| (h[1] * a[2][0] - h[0] * a[2][1]) / (period * period);
            let m = |h: [f64; 2]| h[0].hypot(h[1]) / period;
            let bound = m(a[0]).hypot(m(a[1])) * m(a[2]);
            ([lead(a[0]), lead(a[1])], bound)
        });
        self.clear_stride();
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A walker at 1.8 steps/s whose forward acceleration (1.5 m/s²) leads the vertical
    /// one (2 m/s²) by a quarter cycle, walking along `alpha` from body +y (a level
    /// phone), with a sway at half the step frequency and a tilt leak: the lead vector
    /// points along `alpha`.
    #[test]
    fn the_lead_vector_points_along_the_walk() {
        let (f_step, dt) = (1.8_f64, 0.01_f64);
        for a_deg in [0.0_f64, 90.0, 180.0, -90.0, 20.0] {
            // Body frame: +y forward-ish, z up; the walk along +y turned by alpha CCW.
            let dir = std::f64::consts::FRAC_PI_2 + a_deg.to_radians();
            let u = Vector3::new(dir.cos(), dir.sin(), 0.0);
            let r = Vector3::new(dir.sin(), -dir.cos(), 0.0);
            let mut g = GaitAxis::new();
            let n = (2.0 / f_step / dt).round() as usize;
            let mut t = 0.0;
            for _ in 0..n {
                t += dt;
                let ph = std::f64::consts::TAU * f_step * t;
                let f = u * 1.5 * (ph + std::f64::consts::FRAC_PI_2).cos()
                    + r * 0.6 * (0.5 * ph + 0.4).sin()
                    + Vector3::new(0.2, -0.1, 9.8 + 2.0 * ph.cos());
                g.add(t, dt, &f, &Vector3::new(0.0, 0.0, 9.8));
            }
            let ([lr, lf], bound) = g.end_stride(2).unwrap();
            assert!(lr.hypot(lf) > 0.9 * bound, "{a_deg}: coherent");
            let alpha = (-lr).atan2(lf).to_degrees();
            let d = (alpha - a_deg + 540.0).rem_euclid(360.0) - 180.0;
            assert!(d.abs() < 3.0, "{a_deg}: {alpha}");
        }
    }
}

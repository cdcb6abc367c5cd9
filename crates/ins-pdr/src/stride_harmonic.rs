//! The step-frequency harmonic of one stride's samples, shared by the walking-axis
//! estimates [`crate::walk_axis`] and [`crate::gait_axis`]: over a stride of `n` steps
//! (step peak to step peak, period `T`) each channel `x` is projected on the `n`-th
//! harmonic, `A = Σ x(t) e^{−i 2π n (t − t₀)/T} Δt` at the epochs' mid-times.

/// Largest number of epochs in one stride's buffer (2 s at 2 kHz); a longer stride is
/// not used.
const STRIDE_CAPACITY: usize = 4096;

/// The current stride's epochs, `N` channels each. Allocates its buffer once.
#[derive(Debug, Clone)]
pub(crate) struct StrideHarmonic<const N: usize> {
    /// `(t_s, dt_s, channels)` of the epochs so far (`t_s` the epoch's end).
    buf: Vec<(f64, f64, [f64; N])>,
    overflow: bool,
}

impl<const N: usize> StrideHarmonic<N> {
    pub(crate) fn new() -> Self {
        Self {
            buf: Vec::with_capacity(STRIDE_CAPACITY),
            overflow: false,
        }
    }

    /// Whether another epoch fits; when not, the stride is lost (no harmonic).
    pub(crate) fn has_room(&mut self) -> bool {
        if self.buf.len() >= STRIDE_CAPACITY {
            self.overflow = true;
            return false;
        }
        true
    }

    /// Adds an epoch ending at `t_s`, of length `dt_s`.
    pub(crate) fn push(&mut self, t_s: f64, dt_s: f64, x: [f64; N]) {
        if self.has_room() {
            self.buf.push((t_s, dt_s, x));
        }
    }

    /// Drops the stride in progress.
    pub(crate) fn clear(&mut self) {
        self.buf.clear();
        self.overflow = false;
    }

    /// The harmonic of the stride so far, taken as `steps` steps: `[Re A, Im A]` per
    /// channel and the period `T`, s; `None` for an empty, lost or too short stride
    /// (fewer than 8 epochs). Keeps the stride.
    pub(crate) fn harmonic(&self, steps: usize) -> Option<([[f64; 2]; N], f64)> {
        if self.overflow || steps == 0 || self.buf.len() < 8 {
            return None;
        }
        let t0 = self.buf[0].0 - self.buf[0].1;
        let t1 = self.buf[self.buf.len() - 1].0;
        let period = t1 - t0;
        if !(period > 0.0) {
            return None;
        }
        let w = std::f64::consts::TAU * steps as f64 / period;
        let mut a = [[0.0f64; 2]; N];
        for (t, dt, x) in &self.buf {
            // Mid-epoch phase.
            let (s, c) = (w * (t - 0.5 * dt - t0)).sin_cos();
            for (ak, xk) in a.iter_mut().zip(x) {
                ak[0] += xk * c * dt;
                ak[1] -= xk * s * dt;
            }
        }
        Some((a, period))
    }
}

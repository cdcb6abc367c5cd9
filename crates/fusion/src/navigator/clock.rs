//! The input streams' clocks: [`StreamClock`] per stream (rebased after a backward jump,
//! gaps measured) and the admission of each sample ([`Navigator::admit`]: skipped and
//! counted when non-finite or out of time order).

use super::{NavInput, Navigator, CLOCK_JUMP_BACK_S, REPORTED_GAP_S};

/// Time bookkeeping of one input stream.
#[derive(Debug, Clone, Copy, Default)]
pub(super) struct StreamClock {
    /// Last accepted time, navigator clock, seconds.
    pub(super) last_s: Option<f64>,
    /// Added to the stream's times after backward clock jumps, seconds.
    offset_s: f64,
    /// Last interval that was not a gap, seconds.
    last_interval_s: f64,
}

/// What [`StreamClock::step`] did with one sample's time.
#[derive(Debug, Clone, Copy)]
struct ClockStep {
    /// The time on the navigator's clock; `None` when not after the last one (skipped).
    t_s: Option<f64>,
    /// Whether the clock jumped back and was rebased ([`CLOCK_JUMP_BACK_S`]).
    jumped_back: bool,
    /// Interval since the last accepted time, seconds (`-∞` when none or skipped; a
    /// maximum ignores it).
    gap_s: f64,
    /// Whether that interval is longer than [`REPORTED_GAP_S`].
    reported_gap: bool,
}

impl StreamClock {
    /// One sample's raw time `t_raw` on this stream's clock: rebased after a backward
    /// jump, refused when not after the last accepted time, else accepted.
    fn step(&mut self, t_raw: f64) -> ClockStep {
        let mut out = ClockStep {
            t_s: None,
            jumped_back: false,
            gap_s: f64::NEG_INFINITY,
            reported_gap: false,
        };
        let mut t_s = t_raw + self.offset_s;
        if let Some(t0) = self.last_s {
            if t_s < t0 - CLOCK_JUMP_BACK_S {
                // The clock jumped back: continue from the last time, one interval on.
                self.offset_s += t0 + self.last_interval_s - t_s;
                t_s = t_raw + self.offset_s;
                out.jumped_back = true;
            }
            if !(t_s > t0) {
                return out;
            }
            let gap = t_s - t0;
            if gap > REPORTED_GAP_S {
                out.reported_gap = true;
            } else {
                self.last_interval_s = gap;
            }
            out.gap_s = gap;
        }
        self.last_s = Some(t_s);
        out.t_s = Some(t_s);
        out
    }
}

/// Whether every value is finite: `v − v` is 0 for a finite `v` and NaN otherwise, and
/// a sum of zeros cannot overflow.
#[allow(clippy::eq_op)] // `v - v` is the test, not a mistake.
pub(super) fn all_finite<const N: usize>(values: [f64; N]) -> bool {
    values.iter().fold(0.0, |acc, v| acc + (v - v)) == 0.0
}

impl Navigator {
    /// Counts the sample; `None` when it is to be skipped, else the sample's time on the
    /// navigator's clock (equal to the sample's unless the clock jumped back).
    pub(super) fn admit(&mut self, input: &NavInput) -> Option<f64> {
        let r = &mut self.inputs;
        match input {
            NavInput::Imu(s) => {
                r.imu_samples += 1;
                let [g0, g1, g2] = s.gyro_rad_s;
                let [a0, a1, a2] = s.accel_m_s2;
                if !all_finite([s.t_s, g0, g1, g2, a0, a1, a2]) {
                    r.imu_non_finite += 1;
                    return None;
                }
                let step = self.imu_clock.step(s.t_s);
                r.imu_clock_jumps_back += u64::from(step.jumped_back);
                r.imu_time_not_increasing += u64::from(step.t_s.is_none());
                r.imu_gaps += u64::from(step.reported_gap);
                r.longest_imu_gap_s = r.longest_imu_gap_s.max(step.gap_s);
                step.t_s
            }
            NavInput::Mag(m) => {
                r.mag_samples += 1;
                let [f0, f1, f2] = m.field_ut;
                if !all_finite([m.t_s, f0, f1, f2]) {
                    r.mag_non_finite += 1;
                    return None;
                }
                let step = self.mag_clock.step(m.t_s);
                r.mag_clock_jumps_back += u64::from(step.jumped_back);
                r.mag_time_not_increasing += u64::from(step.t_s.is_none());
                r.mag_gaps += u64::from(step.reported_gap);
                r.longest_mag_gap_s = r.longest_mag_gap_s.max(step.gap_s);
                step.t_s
            }
        }
    }
}

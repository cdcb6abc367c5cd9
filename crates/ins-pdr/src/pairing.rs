//! Pairing of separate gyroscope and accelerometer streams into [`ImuSample`]s.
//!
//! Phones deliver gyro and accel readings at different, jittery instants. Each **gyro
//! sample** becomes one IMU epoch, and the accelerometer is **linearly interpolated to
//! the gyro sample's time** from the two accel samples around it. A gyro sample waits
//! until an accel sample at or after its time arrives; gyro samples before the first
//! accel sample are dropped, and nothing is extrapolated. If the two accel samples
//! around a gyro time are more than `max_gap_s` apart the gyro sample is dropped too
//! (a hole in the accel stream is not bridged by a straight line).

use std::collections::VecDeque;

use crate::error::{check_finite, InsPdrError, Result};
use crate::types::{ImuSample, Vec3Sample};

/// Online pairer (see the module docs). Push both streams in their own time order, in
/// any interleaving that is at most a few hundred samples apart, then drain with
/// [`ImuPairer::pop`].
#[derive(Debug, Clone)]
pub struct ImuPairer {
    max_gap_s: f64,
    accel_prev: Option<Vec3Sample>,
    accel_last: Option<Vec3Sample>,
    last_gyro_t_s: Option<f64>,
    pending_gyro: VecDeque<Vec3Sample>,
    ready: VecDeque<ImuSample>,
    dropped: usize,
}

impl ImuPairer {
    /// A pairer that bridges accel gaps up to `max_gap_s` (0.1 s is a good value for
    /// 50-200 Hz streams).
    pub fn new(max_gap_s: f64) -> Self {
        Self {
            max_gap_s,
            accel_prev: None,
            accel_last: None,
            last_gyro_t_s: None,
            pending_gyro: VecDeque::with_capacity(64),
            ready: VecDeque::with_capacity(64),
            dropped: 0,
        }
    }

    /// Adds a gyro sample (rad/s).
    pub fn push_gyro(&mut self, g: Vec3Sample) -> Result<()> {
        check_finite("gyro sample", &[g.t_s])?;
        check_finite("gyro sample", &g.xyz)?;
        if let Some(t0) = self.last_gyro_t_s {
            if g.t_s <= t0 {
                return Err(InsPdrError::NonMonotonicTime {
                    t_s: g.t_s,
                    prev_t_s: t0,
                });
            }
        }
        self.last_gyro_t_s = Some(g.t_s);
        self.pending_gyro.push_back(g);
        self.drain();
        Ok(())
    }

    /// Adds an accelerometer sample (m/s²).
    pub fn push_accel(&mut self, a: Vec3Sample) -> Result<()> {
        check_finite("accel sample", &[a.t_s])?;
        check_finite("accel sample", &a.xyz)?;
        if let Some(last) = self.accel_last {
            if a.t_s <= last.t_s {
                return Err(InsPdrError::NonMonotonicTime {
                    t_s: a.t_s,
                    prev_t_s: last.t_s,
                });
            }
        }
        self.accel_prev = self.accel_last;
        self.accel_last = Some(a);
        self.drain();
        Ok(())
    }

    fn drain(&mut self) {
        let Some(a1) = self.accel_last else {
            return;
        };
        while let Some(g) = self.pending_gyro.front().copied() {
            if g.t_s > a1.t_s {
                break;
            }
            self.pending_gyro.pop_front();
            let a0 = match self.accel_prev {
                Some(a0) if a0.t_s <= g.t_s => a0,
                // Exactly at the first accel sample, or earlier than any accel pair.
                _ if g.t_s == a1.t_s => a1,
                _ => {
                    self.dropped += 1;
                    continue;
                }
            };
            let span = a1.t_s - a0.t_s;
            if span > self.max_gap_s {
                self.dropped += 1;
                continue;
            }
            let w = if span > 0.0 {
                (g.t_s - a0.t_s) / span
            } else {
                0.0
            };
            let mut acc = [0.0; 3];
            for (i, v) in acc.iter_mut().enumerate() {
                *v = a0.xyz[i] + w * (a1.xyz[i] - a0.xyz[i]);
            }
            self.ready.push_back(ImuSample {
                t_s: g.t_s,
                gyro_rad_s: g.xyz,
                accel_m_s2: acc,
            });
        }
    }

    /// Next paired sample, in time order.
    pub fn pop(&mut self) -> Option<ImuSample> {
        self.ready.pop_front()
    }

    /// Number of gyro samples dropped (before the first accel pair, or in an accel gap).
    pub fn dropped(&self) -> usize {
        self.dropped
    }
}

/// Offline pairing of two complete, time-ordered streams (same rule as [`ImuPairer`]).
pub fn pair_imu(
    gyro: &[Vec3Sample],
    accel: &[Vec3Sample],
    max_gap_s: f64,
) -> Result<Vec<ImuSample>> {
    let mut p = ImuPairer::new(max_gap_s);
    let mut out = Vec::with_capacity(gyro.len());
    let mut ai = 0;
    for g in gyro {
        // Feed accel up to and including the first sample at or after this gyro time.
        while ai < accel.len() && p.accel_last.is_none_or(|a| a.t_s < g.t_s) {
            p.push_accel(accel[ai])?;
            ai += 1;
        }
        p.push_gyro(*g)?;
        while let Some(s) = p.pop() {
            out.push(s);
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn interpolates_accel_to_gyro_times() {
        // Accel linear in time: a(t) = [t, 2t, 9.8]; gyro at other instants.
        let accel: Vec<Vec3Sample> = (0..100)
            .map(|k| {
                let t = k as f64 * 0.01 + 0.003 * ((k * 13) % 5) as f64 / 5.0;
                Vec3Sample {
                    t_s: t,
                    xyz: [t, 2.0 * t, 9.8],
                }
            })
            .collect();
        let gyro: Vec<Vec3Sample> = (0..95)
            .map(|k| Vec3Sample {
                t_s: 0.005 + k as f64 * 0.0101,
                xyz: [0.1, 0.0, 0.0],
            })
            .collect();
        let out = pair_imu(&gyro, &accel, 0.1).unwrap();
        assert!(out.len() >= 90);
        for s in &out {
            assert!((s.accel_m_s2[0] - s.t_s).abs() < 1e-12);
            assert!((s.accel_m_s2[1] - 2.0 * s.t_s).abs() < 1e-12);
        }
        assert!(out.windows(2).all(|w| w[1].t_s > w[0].t_s));
    }

    #[test]
    fn drops_across_gaps_and_rejects_disorder() {
        let mut p = ImuPairer::new(0.05);
        p.push_accel(Vec3Sample {
            t_s: 0.0,
            xyz: [0.0; 3],
        })
        .unwrap();
        p.push_gyro(Vec3Sample {
            t_s: 0.1,
            xyz: [0.0; 3],
        })
        .unwrap();
        p.push_accel(Vec3Sample {
            t_s: 0.2,
            xyz: [0.0; 3],
        })
        .unwrap();
        assert!(p.pop().is_none());
        assert_eq!(p.dropped(), 1);
        assert!(p
            .push_accel(Vec3Sample {
                t_s: 0.2,
                xyz: [0.0; 3]
            })
            .is_err());
        assert!(p
            .push_gyro(Vec3Sample {
                t_s: 0.05,
                xyz: [0.0; 3]
            })
            .is_err());
    }
}

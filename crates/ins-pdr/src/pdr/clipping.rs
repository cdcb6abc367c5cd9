//! Clipped IMU samples in [`Pdr`]: runs of identical large values per axis
//! ([`PdrConfig::clip_run`]), clipping episodes, and what an episode's end repairs.

use crate::ekf::VEL;
use crate::error::{InsPdrError, Result};
use crate::types::ImuSample;
use crate::updates;

use super::covariance::{add_tilt_variance, add_turn_variance, grow_speed_variance};
use super::{Pdr, PdrConfig};

#[cfg(doc)]
use crate::gap_turn::GapMagTurnConfig;

/// Which sensors of a sample are clipped.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub(super) struct Clipped {
    pub(super) accel: bool,
    pub(super) gyro: bool,
}

/// Runs of identical large values per axis (see [`PdrConfig::clip_run`]).
#[derive(Debug, Clone, Copy, Default)]
pub(super) struct ClipWatch {
    last: [f64; 6],
    run: [usize; 6],
    /// Time of each run's first sample, s.
    run_start_s: [f64; 6],
}

impl ClipWatch {
    pub(super) fn push(&mut self, s: &ImuSample, cfg: &PdrConfig) -> Clipped {
        let mut out = Clipped::default();
        if cfg.clip_run == 0 {
            return out;
        }
        for k in 0..6 {
            let (v, min) = if k < 3 {
                (s.accel_m_s2[k], cfg.clip_min_accel_m_s2)
            } else {
                (s.gyro_rad_s[k - 3], cfg.clip_min_gyro_rad_s)
            };
            self.run[k] = if v.abs() >= min && v == self.last[k] {
                self.run[k] + 1
            } else {
                self.run_start_s[k] = s.t_s;
                1
            };
            self.last[k] = v;
            if self.run[k] >= cfg.clip_run {
                if k < 3 {
                    out.accel = true;
                } else {
                    out.gyro = true;
                }
            }
        }
        out
    }

    /// First sample of the earliest gyro run long enough to be clipping, s (infinite
    /// without one).
    pub(super) fn gyro_run_start_s(&self, cfg: &PdrConfig) -> f64 {
        (3..6)
            .filter(|&k| self.run[k] >= cfg.clip_run)
            .map(|k| self.run_start_s[k])
            .fold(f64::INFINITY, f64::min)
    }
}

/// A clipping episode of one sensor in progress.
#[derive(Debug, Clone, Copy)]
pub(super) struct ClipEpisode {
    start_s: f64,
    last_clipped_s: f64,
}

impl ClipEpisode {
    /// Records a sample of the sensor (clipped or not) into the episode slot; returns
    /// the episode's length, s, when it ends at this sample.
    fn track(slot: &mut Option<Self>, clipped: bool, t_s: f64, clear_s: f64) -> Option<f64> {
        if clipped {
            let ep = slot.get_or_insert(ClipEpisode {
                start_s: t_s,
                last_clipped_s: t_s,
            });
            ep.last_clipped_s = t_s;
            return None;
        }
        let ep = (*slot)?;
        if t_s - ep.last_clipped_s < clear_s {
            return None;
        }
        *slot = None;
        Some(ep.last_clipped_s - ep.start_s + clear_s)
    }
}

impl Pdr {
    /// The clipping episodes that end at this epoch (`clipped`: the sample's flags,
    /// [`PdrConfig::clip_run`]): the turn a clipped gyro missed from the magnetometer
    /// ([`GapMagTurnConfig::clipped_gyro`]), the velocity from the steps while walking,
    /// grown variances and a tilt update from the tracker; the stands in progress end.
    pub(super) fn end_clip_episodes(&mut self, s: &ImuSample, clipped: Clipped) -> Result<()> {
        let cfg = &self.cfg;
        let Some((ins, ekf)) = self.nav.as_mut() else {
            return Err(InsPdrError::NotAligned);
        };
        let accel_end =
            ClipEpisode::track(&mut self.accel_clip, clipped.accel, s.t_s, cfg.clip_clear_s);
        let gyro_end =
            ClipEpisode::track(&mut self.gyro_clip, clipped.gyro, s.t_s, cfg.clip_clear_s);
        if accel_end.is_some() || gyro_end.is_some() {
            ekf.flush();
            // The turn the clipped gyro missed, from the magnetometer: turned before the
            // velocity is re-aligned with the heading. (Read here, with the tilt the
            // clipped rates left, rather than after the tilt update below re-levels the
            // INS: that wait lost on the 60 generated walks and on IPIN, docs/results.md
            // `### The turn a clipped gyro missed, from the magnetometer (session 16,
            // branch gapturn16)`.)
            let mut clip_turn_sigma_rad = None;
            let clip_from = gyro_end.and_then(|_| self.clip_mag_from.take());
            if let (Some(len_s), Some((t0, d0))) = (gyro_end, clip_from) {
                if let Some(turn) = self.gap_mag.turn_rad(t0, s.t_s, &cfg.gap_mag_turn) {
                    let sigma_rad = cfg.gap_mag_turn.sigma_after_rad(self.propagated_m[2] - d0);
                    if sigma_rad < cfg.gap_turn_rate_sigma_rad_s * len_s {
                        ins.turn_about_vertical(turn);
                        clip_turn_sigma_rad = Some(sigma_rad);
                        self.clip_mag_turns += 1;
                    }
                }
            }
            let walking = self.last_step_speed_m_s.is_some();
            if let Some(speed) = self.last_step_speed_m_s {
                // The velocity integrated through the clipping is not to be trusted, the
                // steps are: the walker walks along the heading at the steps' speed.
                let h = ins.heading_rad() + self.step_acc.walk_angle_rad();
                let v = ins.vel_n_m_s();
                let mut dx = crate::ekf::StateVec::zeros();
                dx[VEL.start] = v.x - speed * h.cos();
                dx[VEL.start + 1] = v.y - speed * h.sin();
                dx[VEL.start + 2] = v.z;
                ins.correct(&dx);
                // The stride's velocities so far are not; the next update compares the
                // velocity since now.
                self.step_acc.reset();
                self.walk_axis.clear_stride();
                self.gait.clear_stride();
            }
            let v_now = ins.vel_n_m_s();
            ekf.modify_each(|p, _| {
                if walking {
                    // A velocity from the steps alone: uncorrelated with the rest, as
                    // uncertain as the walking speed.
                    for k in VEL.clone() {
                        let d = p[(k, k)];
                        p.row_mut(k).fill(0.0);
                        p.column_mut(k).fill(0.0);
                        p[(k, k)] = if k < VEL.start + 2 {
                            cfg.gap_speed_sigma_m_s.powi(2)
                        } else {
                            d
                        };
                    }
                }
                if let Some(len_s) = accel_end {
                    grow_speed_variance(p, len_s, cfg);
                    add_tilt_variance(p, cfg.fault_tilt_sigma_rad);
                }
                if let Some(len_s) = gyro_end {
                    let sigma_rad =
                        clip_turn_sigma_rad.unwrap_or(cfg.gap_turn_rate_sigma_rad_s * len_s);
                    add_turn_variance(p, &v_now, sigma_rad);
                    // The clipped rates turned the INS about a wrong axis: its tilt may be
                    // off by a fraction of the missed turn.
                    add_tilt_variance(p, cfg.gyro_clip_tilt_sigma_rad);
                }
            });
            if self.gravity.t_last_s - self.gravity.t0_s >= cfg.tilt_tracker_tau_s {
                let o = updates::tilt(ins, ekf, &self.gravity.g_b, cfg.tilt_sigma_rad)?;
                self.step_acc.absorb(&o.dx);
            }
            self.stand = None;
            self.stand_hold = None;
        }
        Ok(())
    }
}

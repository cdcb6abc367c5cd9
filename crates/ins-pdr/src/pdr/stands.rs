//! Standing in [`Pdr`]: the static run's ZUPT, heading hold and zero-rate update
//! (eqs. 5-6), the turn ZUPT and the no-step update, the stand heading hold, the
//! magnetic heading hold's stand, the stand bias update and the stand's turn at its end.

use nalgebra::Vector3;

use crate::attitude::wrap_angle;
use crate::detect::DetectedStep;
use crate::ekf::{ATT, POS, VEL};
use crate::error::{InsPdrError, Result};
use crate::types::ImuSample;
use crate::updates;

use super::covariance::{
    add_capped_heading_noise, decorrelate_velocity, heading_variances, restore_heading_variance,
};
use super::outputs::{StandMagCorrection, StandTurn, StaticInterval};
use super::Pdr;

#[cfg(doc)]
use super::PdrConfig;

/// The stand heading hold in progress (`PdrConfig::stand_hold`).
#[derive(Debug, Clone, Copy)]
pub(super) struct StandHold {
    heading_store_rad: f64,
    last_update_s: f64,
}

#[derive(Debug, Clone, Copy)]
pub(super) struct StaticRun {
    start_s: f64,
    pub(super) heading_store_rad: f64,
    /// Heading variance when the heading was stored, rad² (and the shadow's).
    pub(super) heading_var_store_rad2: [f64; 2],
    last_update_s: f64,
}

/// Sums over the epochs of a stand without steps, for the stand bias update: time, body
/// up direction and raw vertical rate, with a snapshot `stand_bias_skip_s` old.
#[derive(Debug, Clone, Copy, Default)]
struct StandSums {
    t_s: f64,
    up_b: Vector3<f64>,
    rate_rad_s: f64,
    n: usize,
    /// Summed epoch durations, s.
    dur_s: f64,
}

#[derive(Debug, Clone, Copy, Default)]
pub(super) struct StandBias {
    now: StandSums,
    /// Snapshots of `now`, the older at least `stand_bias_skip_s` old.
    older: StandSums,
    newer: StandSums,
    /// Time of the first epoch summed, s.
    start_s: f64,
}

/// A stand, for the magnetic heading hold.
#[derive(Debug, Clone, Copy)]
pub(super) struct Stand {
    /// First static epoch of the stand, s.
    pub(super) start_s: f64,
    /// Horizontal INS position at the stand's start, m.
    pos_m: [f64; 2],
    /// Direction of the horizontal n-frame field of reference, rad (`None` until the
    /// first magnetometer sample after `mag_heading_hold_settle_s`).
    pub(super) field_dir_rad: Option<f64>,
    /// Heading variance at the stand's start, rad² (restored at its end), and the
    /// shadow's.
    heading_var_rad2: [f64; 2],
    pub(super) last_update_s: f64,
}

impl Pdr {
    /// The stand of the magnetic heading hold ends once the INS has moved
    /// [`PdrConfig::mag_heading_hold_radius_m`] from where it began: its heading variance
    /// is restored.
    pub(super) fn leave_stand(&mut self) -> Result<()> {
        let cfg = &self.cfg;
        let Some((ins, ekf)) = self.nav.as_mut() else {
            return Err(InsPdrError::NotAligned);
        };
        // The stand ends when the INS has moved away from where it began.
        if let Some(stand) = self.stand {
            let p = ins.pos_n_m();
            if (p.x - stand.pos_m[0]).hypot(p.y - stand.pos_m[1]) > cfg.mag_heading_hold_radius_m {
                self.stand = None;
                ekf.flush();
                restore_heading_variance(ins, ekf, stand.heading_var_rad2);
            }
        }
        Ok(())
    }

    /// The static run at this epoch (`is_static`): the ZUPT (eq. 5), heading hold (eq. 6)
    /// and zero-rate update every [`PdrConfig::static_update_interval_s`], and the stand
    /// of the magnetic heading hold begun; at the first epoch after the run, its heading
    /// variance restored and the interval returned.
    pub(super) fn static_updates(
        &mut self,
        s: &ImuSample,
        is_static: bool,
    ) -> Result<Option<StaticInterval>> {
        let cfg = &self.cfg;
        let Some((ins, ekf)) = self.nav.as_mut() else {
            return Err(InsPdrError::NotAligned);
        };
        let mut static_interval = None;
        if is_static {
            if self.static_run.is_none() {
                ekf.flush();
            }
            if self.stand.is_none() && cfg.mag_heading_hold_sigma_rad > 0.0 {
                let p = ins.pos_n_m();
                self.stand = Some(Stand {
                    start_s: s.t_s,
                    pos_m: [p.x, p.y],
                    field_dir_rad: None,
                    heading_var_rad2: heading_variances(ins, ekf),
                    last_update_s: f64::NEG_INFINITY,
                });
            }
            let run = self.static_run.get_or_insert_with(|| StaticRun {
                start_s: s.t_s,
                heading_store_rad: ins.heading_rad(),
                heading_var_store_rad2: heading_variances(ins, ekf),
                last_update_s: f64::NEG_INFINITY,
            });
            if s.t_s - run.last_update_s >= cfg.static_update_interval_s {
                run.last_update_s = s.t_s;
                let store = run.heading_store_rad;
                let o = updates::zupt(ins, ekf, cfg.zupt_sigma_m_s)?;
                self.step_acc.absorb(&o.dx);
                // The hold only while the window's mean rate is small: a hand-held phone
                // at a stand passes the static test through its tremor, but may turn.
                let w = self.static_det.mean_gyro_rad_s() - ins.bias_gyro_rad_s();
                if w.norm() <= cfg.heading_hold_max_rate_rad_s {
                    let o = if cfg.heading_hold_keeps_position {
                        updates::heading_hold_consider(
                            ins,
                            ekf,
                            store,
                            cfg.heading_hold_sigma_rad,
                            &[POS, VEL],
                        )?
                    } else {
                        updates::heading_hold(ins, ekf, store, cfg.heading_hold_sigma_rad)?
                    };
                    self.step_acc.absorb(&o.dx);
                } else {
                    run.heading_store_rad = ins.heading_rad();
                }
                let w = self.static_det.mean_gyro_rad_s();
                // A young run takes only the slower rates (`zero_rate_min_run_s`).
                let max_rate_rad_s = if s.t_s - run.start_s >= cfg.zero_rate_min_run_s {
                    cfg.zero_rate_max_rate_rad_s
                } else {
                    cfg.zero_rate_early_max_rate_rad_s
                };
                let mut zero_rate =
                    cfg.zero_rate_update && (w - ins.bias_gyro_rad_s()).norm() <= max_rate_rad_s;
                if let (true, Some(gate)) = (zero_rate, cfg.zero_rate_gate_mahalanobis2) {
                    let d2 =
                        updates::zero_rate_mahalanobis2(ins, ekf, &w, cfg.zero_rate_sigma_rad_s)?;
                    zero_rate = d2 <= gate;
                }
                if zero_rate {
                    let o = if cfg.zero_rate_keeps_position {
                        updates::zero_rate_consider(
                            ins,
                            ekf,
                            &w,
                            cfg.zero_rate_sigma_rad_s,
                            &[POS, VEL],
                        )?
                    } else {
                        updates::zero_rate(ins, ekf, &w, cfg.zero_rate_sigma_rad_s)?
                    };
                    self.step_acc.absorb(&o.dx);
                }
            }
            // Standing: the next step starts a new walk.
            self.last_step_peak_s = None;
            self.last_step_speed_m_s = None;
            self.last_constraint_s = s.t_s;
        } else if let Some(run) = self.static_run.take() {
            ekf.flush();
            restore_heading_variance(ins, ekf, run.heading_var_store_rad2);
            static_interval = Some(StaticInterval {
                start_s: run.start_s,
                end_s: s.t_s,
            });
        }
        Ok(static_interval)
    }

    /// The stand heading hold ([`PdrConfig::stand_hold`]) at this epoch.
    pub(super) fn hold_stand(&mut self, s: &ImuSample, is_static: bool) -> Result<()> {
        let cfg = &self.cfg;
        let Some((ins, _)) = self.nav.as_mut() else {
            return Err(InsPdrError::NotAligned);
        };
        if cfg.stand_hold {
            if is_static && self.stand_hold.is_none() {
                self.stand_hold = Some(StandHold {
                    heading_store_rad: ins.heading_rad(),
                    last_update_s: f64::NEG_INFINITY,
                });
            }
            let w = self.static_det.mean_gyro_rad_s() - ins.bias_gyro_rad_s();
            let calm = (ins.c_nb() * w).z.abs() <= cfg.heading_hold_max_rate_rad_s;
            if let Some(sh) = self.stand_hold.as_mut().filter(|_| calm) {
                let off_rad = wrap_angle(ins.heading_rad() - sh.heading_store_rad);
                if off_rad.abs() > cfg.stand_hold_turn_rad {
                    // A turn on the spot: hold the new heading.
                    sh.heading_store_rad = ins.heading_rad();
                } else if s.t_s - sh.last_update_s >= cfg.static_update_interval_s {
                    sh.last_update_s = s.t_s;
                    // A rotation about the vertical by the heading's offset.
                    let mut dx = crate::ekf::StateVec::zeros();
                    dx[ATT.start + 2] = -off_rad;
                    ins.correct(&dx);
                    // The gyro heading hold keeps its own innovation (it teaches the
                    // bias): its store turns with the heading.
                    if let Some(run) = self.static_run.as_mut() {
                        run.heading_store_rad = wrap_angle(run.heading_store_rad - off_rad);
                    }
                }
            }
        }
        Ok(())
    }

    /// This epoch (`dt`, s) summed into the stand without steps of the stand bias update
    /// ([`PdrConfig::stand_bias_sigma_rad_s`]).
    pub(super) fn sum_stand_bias(&mut self, s: &ImuSample, dt: f64) -> Result<()> {
        let cfg = &self.cfg;
        let Some((ins, _)) = self.nav.as_ref() else {
            return Err(InsPdrError::NotAligned);
        };
        if cfg.stand_bias_sigma_rad_s > 0.0 && s.t_s - self.last_step_any_s >= cfg.stand_bias_skip_s
        {
            let up_b = ins.c_nb().transpose() * Vector3::z();
            let sb = self.stand_bias.get_or_insert(StandBias {
                start_s: s.t_s,
                ..StandBias::default()
            });
            sb.now.t_s = s.t_s;
            // Time-weighted (phones deliver bursts).
            sb.now.up_b += up_b * dt;
            sb.now.rate_rad_s += up_b.dot(&Vector3::from(s.gyro_rad_s)) * dt;
            sb.now.n += 1;
            sb.now.dur_s += dt;
            if s.t_s - sb.newer.t_s >= cfg.stand_bias_skip_s {
                sb.older = sb.newer;
                sb.newer = sb.now;
            }
        }
        Ok(())
    }

    /// The stand that the accepted step `st` ends: the magnetometer's turn over it
    /// ([`PdrConfig::stand_mag`]), its turn and heading sigma
    /// ([`PdrConfig::stand_turn_sigma_rad`]), the walking axis restarted after a pause,
    /// and the stand bias update ([`PdrConfig::stand_bias_sigma_rad_s`]).
    pub(super) fn end_stand(&mut self, st: &DetectedStep) -> Result<()> {
        let cfg = &self.cfg;
        let Some((ins, ekf)) = self.nav.as_mut() else {
            return Err(InsPdrError::NotAligned);
        };
        let stand_s = st.t_peak_s - self.last_step_any_s;
        if cfg.stand_mag.enabled {
            let c = self
                .stand_mag
                .at_step(st.t_peak_s, self.last_step_any_s, &cfg.stand_mag);
            if let Some(c) = c {
                let gain = cfg.stand_mag.gain(c.span_s);
                let applied = c.delta_rad.abs() <= cfg.stand_mag.max_correction_rad
                    && c.field_change_ut <= cfg.stand_mag.max_field_change_ut;
                // A heading error turns the computed field by the same angle.
                let turn_rad = if applied { -gain * c.delta_rad } else { 0.0 };
                if turn_rad != 0.0 {
                    ekf.flush();
                    ins.turn_about_vertical(turn_rad);
                    if let Some(run) = self.static_run.as_mut() {
                        run.heading_store_rad = wrap_angle(run.heading_store_rad + turn_rad);
                    }
                }
                self.stand_mag_corrections.push(StandMagCorrection {
                    t_s: st.t_peak_s,
                    stand_s,
                    field_change_rad: c.delta_rad,
                    field_change_ut: c.field_change_ut,
                    turn_rad,
                });
            }
        }
        let cum = self.cum_turn_rad;
        if stand_s.is_finite() && stand_s >= cfg.stand_turn_min_s {
            let t_from = self.last_step_any_s - cfg.stand_turn_window_s;
            let base = self
                .step_turns
                .iter()
                .rev()
                .find(|(t, _)| *t <= t_from)
                .or(self.step_turns.front())
                .map_or(cum, |&(_, c)| c);
            let turn = cum - base;
            let mut sigma = 0.0;
            if turn.abs() >= cfg.stand_turn_min_rad {
                sigma = (cfg.stand_turn_sigma_rad + cfg.stand_turn_sigma_per_rad * turn.abs())
                    .hypot(cfg.stand_turn_sigma_per_sqrt_s * stand_s.sqrt());
            }
            if sigma > 0.0 && cfg.stand_turn_delay_strides > 0 {
                self.pending_turn = Some((sigma, cfg.stand_turn_delay_strides));
            } else if sigma > 0.0 {
                ekf.flush();
                let v = ins.vel_n_m_s();
                // The shadow (`heading_noise_shadow`) does not get it.
                add_capped_heading_noise(ins, ekf, &v, sigma, 0.0, -1.0);
            }
            self.stand_turns.push(StandTurn {
                t_s: st.t_peak_s,
                stand_s,
                turn_rad: turn,
                sigma_rad: sigma,
            });
        }
        self.step_turns.push_back((st.t_peak_s, cum));
        let keep_from = st.t_peak_s - cfg.stand_turn_window_s;
        while self.step_turns.get(1).is_some_and(|&(t, _)| t <= keep_from) {
            self.step_turns.pop_front();
        }
        if st.t_peak_s - self.last_step_any_s >= cfg.walk_axis.restart_after_s {
            // A pause: the phone may have been turned in the hand.
            self.walk_axis.restart();
        }
        self.last_step_any_s = st.t_peak_s;
        if let Some(sb) = self.stand_bias.take() {
            // `older` ends between one and two skips before now.
            let o = sb.older;
            if o.dur_s > 0.0 && o.t_s - sb.start_s >= cfg.stand_bias_min_s {
                let up = o.up_b / o.dur_s;
                let rate = o.rate_rad_s / o.dur_s;
                if (up.dot(&ins.bias_gyro_rad_s()) - rate).abs() <= cfg.stand_bias_max_rate_rad_s {
                    let o = updates::stand_vertical_rate(
                        ins,
                        ekf,
                        &up,
                        rate,
                        cfg.stand_bias_sigma_rad_s,
                    )?;
                    self.step_acc.absorb(&o.dx);
                }
            }
        }
        Ok(())
    }

    /// The turn-on-the-spot ZUPT ([`PdrConfig::turn_zupt_threshold`]) at this epoch.
    pub(super) fn turn_zupt(&mut self, s: &ImuSample, is_static: bool) -> Result<()> {
        let cfg = &self.cfg;
        let Some((ins, ekf)) = self.nav.as_mut() else {
            return Err(InsPdrError::NotAligned);
        };
        if cfg.turn_zupt_threshold > 0.0
            && !is_static
            && s.t_s - self.last_step_any_s.max(self.last_gap_end_s) >= cfg.turn_zupt_after_s
            && (if cfg.turn_zupt_spread_only {
                self.static_det.last_accel_spread()
            } else {
                self.static_det.last_accel_statistic()
            }) < cfg.turn_zupt_threshold
            && s.t_s - self.last_turn_zupt_s >= cfg.static_update_interval_s
        {
            // Standing and turning: eq. 5 without the heading hold and the zero rate.
            self.last_turn_zupt_s = s.t_s;
            if cfg.turn_zupt_velocity_only {
                decorrelate_velocity(ekf);
            }
            let o = updates::zupt(ins, ekf, cfg.turn_zupt_sigma_m_s)?;
            self.step_acc.absorb(&o.dx);
            self.last_step_peak_s = None;
            self.last_step_speed_m_s = None;
            self.last_constraint_s = s.t_s;
        }
        Ok(())
    }

    /// The no-step zero-velocity pseudo-measurement ([`PdrConfig::no_step_timeout_s`]) at
    /// this epoch.
    pub(super) fn no_step_update(&mut self, s: &ImuSample, is_static: bool) -> Result<()> {
        let cfg = &self.cfg;
        let Some((ins, ekf)) = self.nav.as_mut() else {
            return Err(InsPdrError::NotAligned);
        };
        if !is_static
            && s.t_s - self.last_constraint_s >= cfg.no_step_timeout_s
            && s.t_s - self.last_no_step_update_s >= cfg.no_step_update_interval_s
        {
            self.last_no_step_update_s = s.t_s;
            self.last_step_speed_m_s = None;
            // A pseudo-measurement, not an observation: it may slow the velocity down but
            // must not teach attitude or biases (during a twirl or fidgeting they would
            // absorb the hand's accelerations), so the velocity is decorrelated first and
            // only the velocity is corrected.
            decorrelate_velocity(ekf);
            let o = updates::zupt(ins, ekf, cfg.no_step_sigma_m_s)?;
            self.step_acc.absorb(&o.dx);
        }
        Ok(())
    }
}

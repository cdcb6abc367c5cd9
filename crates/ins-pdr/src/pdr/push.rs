//! The sample push paths of [`Pdr`]: [`Pdr::push_imu`] (time checks, the virtual frame,
//! the alignment, the propagation, then each part's updates in order) and
//! [`Pdr::push_mag`], with the gravity tracker (`Aligning`).

use nalgebra::Vector3;

use crate::attitude::{c_nb_from_euler, roll_pitch_from_specific_force, wrap_angle};
use crate::ekf::ErrorEkf;
use crate::error::{check_finite, InsPdrError, Result};
use crate::gap_turn::turn_between;
use crate::mag::field_feature;
use crate::mech::Ins;
use crate::types::{ImuSample, MagSample};
use crate::updates;

use super::clipping::Clipped;
use super::covariance::add_capped_heading_noise;
use super::frames::{turn3, turn_imu};
use super::outputs::{nav_state, ImuOutput, MagOutput, Output, Sample};
use super::Pdr;

/// Gyro-stabilised gravity tracker of the initial alignment.
#[derive(Debug, Clone, Copy)]
pub(super) struct Aligning {
    /// Low-passed specific force in the current body frame, m/s² (zero before the first
    /// sample).
    pub(super) g_b: Vector3<f64>,
    /// Time of the first and of the last sample, s.
    pub(super) t0_s: f64,
    pub(super) t_last_s: f64,
    pub(super) n: usize,
}

impl Aligning {
    /// Adds a sample: rotates the estimate with the body (`ġ_b = −ω × g_b`), then pulls
    /// it towards the measured specific force with time constant `tau_s`. Over an
    /// interval longer than `max_gap_s` the gyro says nothing about the rotation: the
    /// estimate is held (like the INS attitude over a bridged gap).
    fn push(&mut self, s: &ImuSample, tau_s: f64, max_gap_s: f64) {
        self.push_holding(s, tau_s, max_gap_s, Clipped::default());
    }

    /// [`Aligning::push`] that holds the rotation over a clipped gyro sample and the pull
    /// towards the specific force over a clipped accelerometer sample.
    fn push_holding(&mut self, s: &ImuSample, tau_s: f64, max_gap_s: f64, clipped: Clipped) {
        let f = Vector3::from(s.accel_m_s2);
        if self.n == 0 {
            self.t0_s = s.t_s;
            self.g_b = f;
        } else {
            let dt = (s.t_s - self.t_last_s).max(0.0);
            let dt = if dt > max_gap_s { 0.0 } else { dt };
            if !clipped.gyro {
                let w = Vector3::from(s.gyro_rad_s);
                let rot = nalgebra::Rotation3::from_scaled_axis(-w * dt);
                self.g_b = rot * self.g_b;
            }
            if !clipped.accel {
                let alpha = dt / (tau_s + dt);
                self.g_b += alpha * (f - self.g_b);
            }
        }
        self.t_last_s = s.t_s;
        self.n += 1;
    }
}

impl Pdr {
    fn start_nav(&mut self, t_s: f64, roll: f64, pitch: f64) -> Result<()> {
        let ins = Ins::new(
            t_s,
            self.init.pos_n_m,
            [0.0; 3],
            roll,
            pitch,
            self.init.heading_rad,
        )?
        .with_gravity(self.cfg.gravity_m_s2);
        let mut ekf = ErrorEkf::from_sigmas(&self.cfg.initial_sigmas, self.cfg.noise)?;
        if self.cfg.heading_noise_shadow {
            ekf.enable_shadow();
            ekf.set_shadow_gain(self.cfg.heading_noise_shadow_gain);
        }
        self.nav = Some((ins, ekf));
        self.last_constraint_s = t_s;
        Ok(())
    }

    /// Sets the magnetometer hard-iron bias, µT.
    pub fn set_mag_bias(&mut self, bias_ut: [f64; 3]) {
        self.cfg.mag_bias_ut = bias_ut;
    }

    /// Adds a sample of either kind.
    pub fn push(&mut self, s: &Sample) -> Result<Option<Output>> {
        Ok(match s {
            Sample::Imu(i) => self.push_imu(i)?.map(Output::Imu),
            Sample::Mag(m) => self.push_mag(m)?.map(Output::Mag),
        })
    }

    /// Adds an IMU sample; returns the state after this epoch (`None` while aligning).
    pub fn push_imu(&mut self, s: &ImuSample) -> Result<Option<ImuOutput>> {
        if let Some(t0) = self.last_imu_t_s {
            if !(s.t_s > t0) {
                return Err(InsPdrError::NonMonotonicTime {
                    t_s: s.t_s,
                    prev_t_s: t0,
                });
            }
        }
        check_finite("IMU sample", &[s.t_s])?;
        check_finite("IMU sample", &s.gyro_rad_s)?;
        check_finite("IMU sample", &s.accel_m_s2)?;
        self.last_imu_t_s = Some(s.t_s);
        // Clipping is per axis of the phone: watched before the virtual frame.
        let clipped = self.clip_watch.push(s, &self.cfg);
        let turned;
        let s = match &self.frame {
            Some(r) => {
                turned = turn_imu(r, s);
                &turned
            }
            None => s,
        };
        let accel_before_m_s2 = std::mem::replace(&mut self.last_accel_m_s2, s.accel_m_s2);
        let is_static = self.static_det.push(s);
        let step = self.step_det.push(s.t_s, &s.accel_m_s2);
        self.last_clipped = clipped;
        self.gravity.push_holding(
            s,
            self.cfg.tilt_tracker_tau_s,
            self.cfg.max_imu_gap_s,
            clipped,
        );

        if self.nav.is_none() {
            match (self.aligning.as_mut(), self.init.roll_pitch_rad) {
                (_, Some([r, p])) => {
                    let (r, p) = if self.cfg.upright_frame_pitch_deg.is_some() {
                        let c = c_nb_from_euler(r, p, self.init.heading_rad);
                        let up_b = c.row(2).transpose() * self.cfg.gravity_m_s2;
                        let g = self.choose_frame(up_b);
                        roll_pitch_from_specific_force(&[g.x, g.y, g.z], self.cfg.gravity_m_s2)?
                    } else {
                        (r, p)
                    };
                    self.start_nav(s.t_s, r, p)?;
                    return Ok(None);
                }
                (Some(a), None) => {
                    a.push(s, self.cfg.align_window_s / 3.0, self.cfg.max_imu_gap_s);
                    if s.t_s - a.t0_s >= self.cfg.align_window_s {
                        let g = a.g_b;
                        let g = self.choose_frame(g);
                        let (r, p) = roll_pitch_from_specific_force(
                            &[g.x, g.y, g.z],
                            self.cfg.gravity_m_s2,
                        )?;
                        self.aligning = None;
                        self.start_nav(s.t_s, r, p)?;
                    }
                    return Ok(None);
                }
                (None, None) => return Err(InsPdrError::NotAligned),
            }
        }
        let turned_late;
        let s = match self.turn_late(s) {
            Some(t) => {
                turned_late = t;
                &turned_late
            }
            None => s,
        };
        self.bridge_imu_gap(s, accel_before_m_s2)?;
        let cfg = &self.cfg;
        if clipped.accel || clipped.gyro {
            self.clipped_samples += 1;
        }
        if cfg.gap_mag_turn.clipped_gyro && clipped.gyro && self.clip_mag_from.is_none() {
            let t0 = self.clip_watch.gyro_run_start_s(cfg).min(s.t_s);
            self.clip_mag_from = Some((t0, self.propagated_m[2]));
        }
        let dt = self.propagate_epoch(s)?;
        self.end_clip_episodes(s, clipped)?;
        // A stride with clipped samples is fed to the velocity alone.
        self.stride_clipped |= self.accel_clip.is_some() || self.gyro_clip.is_some();
        let clipping = self.stride_clipped;

        self.leave_stand()?;
        let static_interval = self.static_updates(s, is_static)?;
        self.hold_stand(s, is_static)?;
        self.sum_stand_bias(s, dt)?;
        let mut step_out = None;
        if let Some(st) = step.filter(|_| !is_static) {
            let suppressed = self
                .suppress
                .iter()
                .any(|&(a, b)| st.t_peak_s >= a && st.t_peak_s <= b);
            if suppressed {
                self.steps_suppressed += 1;
            } else {
                step_out = Some(self.accept_step(&st, clipping)?);
            }
        }
        self.turn_zupt(s, is_static)?;
        self.no_step_update(s, is_static)?;
        let Some((ins, ekf)) = self.nav.as_ref() else {
            return Err(InsPdrError::NotAligned);
        };
        Ok(Some(ImuOutput {
            state: nav_state(ins, ekf),
            is_static,
            step: step_out,
            static_interval,
        }))
    }

    /// Propagates the INS and the covariance over this epoch's sample `s`: the distance
    /// and the turn it adds, the covariance flush with the process noise along the path
    /// and the turn, and the stride's sums; returns the epoch's `Δt`, s.
    fn propagate_epoch(&mut self, s: &ImuSample) -> Result<f64> {
        let cfg = &self.cfg;
        let Some((ins, ekf)) = self.nav.as_mut() else {
            return Err(InsPdrError::NotAligned);
        };
        // The heading turned in the epoch: for the turn noise and the stands' turns.
        let heading_before = ins.heading_rad();
        let dt = ins.propagate(s)?;
        let turned_rad = wrap_angle(ins.heading_rad() - heading_before);
        if cfg.heading_noise_rad_per_sqrt_rad > 0.0 {
            self.turn_since_flush_rad += turned_rad.abs();
        }
        self.cum_turn_rad += turned_rad;
        ekf.accumulate(&ins.c_nb(), &ins.f_n_m_s2(), dt);
        let v = ins.vel_n_m_s();
        let moved_m = v.x.hypot(v.y) * dt;
        self.dist_since_fix_m += moved_m;
        self.dist_since_flush_m += moved_m;
        self.propagated_m[0] += v.x * dt;
        self.propagated_m[1] += v.y * dt;
        self.propagated_m[2] += moved_m;
        // Relative slack so that N epochs of dt reach an interval of N dt.
        if ekf.pending_s() >= cfg.cov_interval_s * (1.0 - 1e-6) {
            ekf.flush();
            if cfg.pos_noise_m_per_sqrt_m > 0.0 {
                let var = cfg.pos_noise_m_per_sqrt_m.powi(2) * self.dist_since_flush_m;
                ekf.add_horizontal_position_variance(var);
            }
            let cap = cfg.heading_noise_max_sigma_rad;
            let shadow_cap = cfg.heading_noise_shadow_max_sigma_rad;
            if cfg.heading_noise_rad_per_sqrt_m > 0.0 && self.dist_since_flush_m > 0.0 {
                let sigma = cfg.heading_noise_rad_per_sqrt_m * self.dist_since_flush_m.sqrt();
                add_capped_heading_noise(ins, ekf, &v, sigma, cap, shadow_cap);
            }
            if cfg.heading_noise_rad_per_sqrt_rad > 0.0 && self.turn_since_flush_rad > 0.0 {
                let sigma = cfg.heading_noise_rad_per_sqrt_rad * self.turn_since_flush_rad.sqrt();
                add_capped_heading_noise(ins, ekf, &v, sigma, cap, shadow_cap);
            }
            self.dist_since_flush_m = 0.0;
            self.turn_since_flush_rad = 0.0;
        }
        self.step_acc.add(ins, dt);
        if cfg.walk_axis.enabled {
            self.walk_axis
                .add(s.t_s, dt, ins.heading_rad(), &ins.f_n_m_s2());
        }
        if cfg.axis_turn {
            let up_b = if cfg.axis_turn_ins_level {
                ins.c_nb().row(2).transpose()
            } else {
                self.gravity.g_b
            };
            self.gait
                .add(s.t_s, dt, &Vector3::from(s.accel_m_s2), &up_b);
        }
        Ok(dt)
    }

    /// Adds a magnetometer sample; returns its feature and the INS position at its
    /// instant (`None` before alignment). The position is the last IMU epoch's,
    /// extrapolated with the INS velocity by at most `mag_max_extrapolation_s`.
    pub fn push_mag(&mut self, m: &MagSample) -> Result<Option<MagOutput>> {
        check_finite("magnetometer sample", &[m.t_s])?;
        check_finite("magnetometer sample", &m.field_ut)?;
        let Some((ins, ekf)) = self.nav.as_mut() else {
            return Ok(None);
        };
        let b = self.cfg.mag_bias_ut;
        let field = [
            m.field_ut[0] - b[0],
            m.field_ut[1] - b[1],
            m.field_ut[2] - b[2],
        ];
        let field = turn3(&self.frame, field);
        if self.cfg.gap_field_continuity_ut.is_some()
            && self.still_gaps.mag(ins, ekf, m.t_s, field, &self.cfg)
        {
            self.gap_mag_deferred = None;
        }
        let gm = self.cfg.gap_mag_turn;
        let min_h_ut = self.cfg.mag_heading_hold_min_horizontal_ut;
        // The field in the navigation frame with the INS attitude, for the gap and clip
        // turns, the stand's field and the magnetic heading hold.
        let mut f_n = ins.c_nb() * Vector3::from(field);
        if gm.wants_directions() && f_n.x.hypot(f_n.y) >= min_h_ut {
            // Over a gyro clipping, from its first clipped sample on; watching for
            // one, from a second earlier (the run that flags it is `clip_run`
            // samples long).
            let keep_from_s = match self.clip_mag_from {
                Some((t0, _)) => t0.min(ins.t_s()),
                None if gm.clipped_gyro => ins.t_s() - 1.0,
                None => ins.t_s(),
            };
            self.gap_mag
                .push(m.t_s, f_n.y.atan2(f_n.x), keep_from_s, gm.window_s);
        }
        if let Some(d) = self.gap_mag_deferred {
            if m.t_s >= d.t1_s + gm.window_s {
                self.gap_mag_deferred = None;
                if let Some(after) = self.gap_mag.dir_rad(m.t_s, &gm) {
                    ins.turn_about_vertical(turn_between(d.before_rad, after));
                    let h = ins.heading_rad();
                    let o = updates::heading_hold(ins, ekf, h, d.sigma_rad)?;
                    self.step_acc.absorb(&o.dx);
                    // The stride so far and a stand's stored heading are of the old
                    // heading.
                    self.step_acc.reset();
                    self.walk_axis.clear_stride();
                    self.gait.clear_stride();
                    self.stand = None;
                    self.stand_hold = None;
                    if let Some(run) = self.static_run.as_mut() {
                        run.heading_store_rad = ins.heading_rad();
                    }
                    self.gap_mag_deferred_turns += 1;
                    f_n = ins.c_nb() * Vector3::from(field);
                }
            }
        }
        if self.cfg.stand_mag.enabled && f_n.x.hypot(f_n.y) >= min_h_ut {
            let cfg = &self.cfg.stand_mag;
            self.stand_mag
                .push(m.t_s, f_n.into(), self.last_step_any_s, cfg);
        }
        if let Some(stand) = self.stand.as_mut() {
            if f_n.x.hypot(f_n.y) >= min_h_ut {
                let dir = f_n.y.atan2(f_n.x);
                match stand.field_dir_rad {
                    None if m.t_s - stand.start_s >= self.cfg.mag_heading_hold_settle_s => {
                        stand.field_dir_rad = Some(dir);
                        stand.last_update_s = m.t_s;
                    }
                    Some(dir0)
                        if m.t_s - stand.last_update_s >= self.cfg.mag_heading_hold_interval_s =>
                    {
                        stand.last_update_s = m.t_s;
                        // A heading error rotates the computed field by the same angle:
                        // the direction moved by the change of the heading error.
                        let d = wrap_angle(dir - dir0);
                        let target = ins.heading_rad() - d;
                        let o = updates::heading_hold(
                            ins,
                            ekf,
                            target,
                            self.cfg.mag_heading_hold_sigma_rad,
                        )?;
                        self.step_acc.absorb(&o.dx);
                    }
                    _ => {}
                }
            }
        }
        let (roll, pitch) = ins.roll_pitch_rad();
        let lim = self.cfg.mag_max_extrapolation_s;
        let dt = (m.t_s - ins.t_s()).clamp(-lim, lim);
        let p = ins.pos_n_m() + ins.vel_n_m_s() * dt;
        Ok(Some(MagOutput {
            t_s: m.t_s,
            field_b_ut: field,
            feature_ut: field_feature(roll, pitch, &field),
            pos_n_m: p.into(),
            heading_rad: ins.heading_rad(),
        }))
    }
}

//! The virtual body frames of [`Pdr`]: the upright frame of a phone held steeply
//! ([`PdrConfig::upright_frame_pitch_deg`], at the alignment or later) and the walking
//! axis of a phone turned about z ([`PdrConfig::axis_turn`], from the gait's votes).

use nalgebra::{Matrix3, Vector3};

use crate::attitude::wrap_angle;
use crate::detect::StaticDetector;
use crate::ekf::{ErrorEkf, ATT, BA, BG, POS, VEL};
use crate::error::{InsPdrError, Result};
use crate::mech::Ins;
use crate::types::ImuSample;
use crate::updates::StepFrame;

use super::push::Aligning;
use super::{Pdr, UprightFrameMode};

#[cfg(doc)]
use super::PdrConfig;
#[cfg(doc)]
use crate::gait_axis::GaitAxis;

/// The virtual upright frame of [`PdrConfig::upright_frame_pitch_deg`] (not levelled):
/// `(x, y, z) → (x, −z, y)`, a rotation of −90° about x. Multiplying by it is exact (a
/// signed permutation).
pub const UPRIGHT_FRAME: Matrix3<f64> = Matrix3::new(1.0, 0.0, 0.0, 0.0, 0.0, -1.0, 0.0, 1.0, 0.0);

pub(super) fn turn3(r: &Option<Matrix3<f64>>, v: [f64; 3]) -> [f64; 3] {
    match r {
        Some(r) => (r * Vector3::from(v)).into(),
        None => v,
    }
}

/// The turn of the walking axis's frame ([`PdrConfig::axis_turn`]): `v_v = Rz(−k·90°) v`,
/// so that body +y turned by `k · 90°` about z becomes virtual +y. A signed permutation.
pub fn quarter_turn(k: u8) -> Matrix3<f64> {
    match k % 4 {
        0 => Matrix3::identity(),
        1 => Matrix3::new(0.0, 1.0, 0.0, -1.0, 0.0, 0.0, 0.0, 0.0, 1.0),
        2 => Matrix3::new(-1.0, 0.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, 1.0),
        _ => Matrix3::new(0.0, -1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0),
    }
}

/// `a · b` of optional rotations (`None` = identity).
fn compose(a: &Option<Matrix3<f64>>, b: &Option<Matrix3<f64>>) -> Option<Matrix3<f64>> {
    match (a, b) {
        (Some(a), Some(b)) => Some(a * b),
        (Some(r), None) | (None, Some(r)) => Some(*r),
        (None, None) => None,
    }
}

/// The body frame of the navigation turns by `r` (`v_new = r v_old`): the INS attitude,
/// its bias estimates and their covariance blocks ([`Ins::turn_body`]). With
/// `keep_heading`, the solution then turns about the vertical so that the new body +y
/// has the old one's heading: attitude, velocity and their error blocks turn with it.
/// Returns that turn, rad (0 without).
fn turn_nav(ins: &mut Ins, ekf: &mut ErrorEkf, r: &Matrix3<f64>, keep_heading: bool) -> f64 {
    let mut turn = 0.0;
    let heading_before = ins.heading_rad();
    ins.turn_body(r);
    let mut t = crate::ekf::StateCov::identity();
    t.fixed_view_mut::<3, 3>(BG.start, BG.start).copy_from(r);
    t.fixed_view_mut::<3, 3>(BA.start, BA.start).copy_from(r);
    if keep_heading {
        let d = wrap_angle(heading_before - ins.heading_rad());
        turn = d;
        ins.turn_about_vertical(d);
        let rz = *nalgebra::Rotation3::from_axis_angle(&Vector3::z_axis(), d).matrix();
        t.fixed_view_mut::<3, 3>(VEL.start, VEL.start)
            .copy_from(&rz);
        t.fixed_view_mut::<3, 3>(ATT.start, ATT.start)
            .copy_from(&rz);
    }
    ekf.modify_each(|p, _| *p = t * *p * t.transpose());
    turn
}

/// The quarter `k` ([`PdrConfig::axis_turn`]) that a stride's gait lead vector
/// `[right, forward]` ([`GaitAxis::end_stride`]) points along, CCW from forward, when it
/// is at least `min_lead` long and within `max_off_rad` of it.
fn axis_vote(lead: [f64; 2], min_lead: f64, max_off_rad: f64) -> Option<u8> {
    let [r, f] = lead;
    if !(r.hypot(f) >= min_lead) {
        return None;
    }
    let alpha = (-r).atan2(f);
    let q = (alpha / std::f64::consts::FRAC_PI_2).round();
    if (alpha - q * std::f64::consts::FRAC_PI_2).abs() > max_off_rad {
        return None;
    }
    Some((q as i64).rem_euclid(4) as u8)
}

/// A vote of [`PdrConfig::axis_turn`] in progress.
#[derive(Debug, Clone, Copy, Default)]
pub(super) struct AxisCollect {
    /// The quarter the strides so far voted for, and how many.
    k: u8,
    n: usize,
    /// Horizontal position at the start of the first stride (or the reset, if later), m.
    anchor_m: [f64; 2],
}

/// The parts of a [`Pdr`] that a turn of the body frame changes.
pub(super) struct TurnParts<'a> {
    pub(super) ins: &'a mut Ins,
    pub(super) ekf: &'a mut ErrorEkf,
    pub(super) gravity: &'a mut Aligning,
    pub(super) static_det: &'a mut StaticDetector,
}

/// Turns the running PDR's body frame by `r` ([`turn_nav`]), with the gravity tracker
/// and the static window.
/// Returns the turn about the vertical, rad (0 without `keep_heading`).
pub(super) fn turn_axis(p: TurnParts<'_>, r: &Matrix3<f64>, keep_heading: bool) -> f64 {
    let d = turn_nav(p.ins, p.ekf, r, keep_heading);
    p.gravity.g_b = r * p.gravity.g_b;
    p.static_det.turn_frame(|v| r * v);
    d
}

/// The IMU sample `s` with its gyro and accelerometer vectors turned by `r`.
pub(super) fn turn_imu(r: &Matrix3<f64>, s: &ImuSample) -> ImuSample {
    ImuSample {
        t_s: s.t_s,
        gyro_rad_s: (r * Vector3::from(s.gyro_rad_s)).into(),
        accel_m_s2: (r * Vector3::from(s.accel_m_s2)).into(),
    }
}

impl Pdr {
    /// [`PdrConfig::upright_frame_pitch_deg`]: given the specific force at rest `g_b`
    /// (phone frame), switches to the virtual upright frame when the up-component of
    /// body +y is above the threshold, turning the body-frame state kept so far; returns
    /// `g_b` in the chosen frame.
    pub(super) fn choose_frame(&mut self, g_b: Vector3<f64>) -> Vector3<f64> {
        let Some(deg) = self.cfg.upright_frame_pitch_deg else {
            return g_b;
        };
        let n = g_b.norm();
        if self.upright.is_some() || !(n > 0.0) || g_b.y / n <= deg.to_radians().sin() {
            return g_b;
        }
        self.enter_frame(g_b)
    }

    /// Switches to the virtual frame of `upright_frame_mode` for the specific force at
    /// rest `g_b` (the walking axis's frame, i.e. the phone's unless
    /// [`PdrConfig::axis_turn`] turned it), turning the tracker and the static window;
    /// returns `g_b` in the new frame (unchanged if the frame is undefined).
    fn enter_frame(&mut self, g_b: Vector3<f64>) -> Vector3<f64> {
        let n = g_b.norm();
        // The phone turned about x by −a: v_v = (x, c y − s z, s y + c z), (c, s) =
        // (cos a, sin a); a = 90° is `UPRIGHT_FRAME`.
        let about_x = |a: f64| {
            let (s, c) = a.sin_cos();
            Matrix3::new(1.0, 0.0, 0.0, 0.0, c, -s, 0.0, s, c)
        };
        let r = match self.cfg.upright_frame_mode {
            UprightFrameMode::Quarter => UPRIGHT_FRAME,
            UprightFrameMode::Half => about_x(std::f64::consts::FRAC_PI_4),
            UprightFrameMode::Pitch => about_x(g_b.y.atan2(g_b.z)),
            UprightFrameMode::Level => {
                // z_v up, y_v along the horizontal part of y_b − z_b (forward from flat
                // to past upright), x_v = y_v × z_v; rows of R in phone coordinates.
                let up = g_b / n;
                let d = Vector3::new(0.0, 1.0, -1.0);
                let h = d - up * up.dot(&d);
                if !(h.norm() > 1e-6) {
                    return g_b;
                }
                let y = h.normalize();
                let x = y.cross(&up);
                Matrix3::from_rows(&[x.transpose(), y.transpose(), up.transpose()])
            }
        };
        self.upright = Some(r);
        self.frame = compose(&self.upright, &self.axis);
        self.upright_switches += 1;
        self.gravity.g_b = r * self.gravity.g_b;
        self.static_det.turn_frame(|v| r * v);
        r * g_b
    }

    /// [`PdrConfig::upright_frame_late`]: switches the frame in or out at this epoch
    /// when the low-passed up-component of the phone's +y crosses the thresholds: the
    /// INS attitude, biases and their covariance turn with it, and the stride, heading
    /// holds and stand in progress are dropped. Returns this epoch's sample (`s`, in the
    /// frame before) in the new frame when it switched.
    pub(super) fn turn_late(&mut self, s: &ImuSample) -> Option<ImuSample> {
        if !self.cfg.upright_frame_late
            || self.gravity.t_last_s - self.gravity.t0_s < self.cfg.tilt_tracker_tau_s
        {
            return None;
        }
        // The up-component of the phone's +y (the walking axis's, with `axis_turn`),
        // low-passed (`upright_frame_tau_s`).
        let g_phone = match self.upright {
            Some(f) => f.transpose() * self.gravity.g_b,
            None => self.gravity.g_b,
        };
        let n = g_phone.norm();
        if !(n > 0.0) {
            return None;
        }
        let y_up = g_phone.y / n;
        let (lp, t_prev) = self.upright_lp.get_or_insert((y_up, s.t_s));
        let dt = (s.t_s - *t_prev).clamp(0.0, self.cfg.max_imu_gap_s);
        *lp += dt / (self.cfg.upright_frame_tau_s + dt).max(1e-9) * (y_up - *lp);
        *t_prev = s.t_s;
        let lp = *lp;
        let r = match self.upright {
            None => {
                let on = self.cfg.upright_frame_pitch_deg?.to_radians().sin();
                if lp <= on {
                    return None;
                }
                // Turns the tracker and the static window.
                self.enter_frame(g_phone);
                self.upright?
            }
            Some(f) => {
                let off = self.cfg.upright_frame_release_deg?;
                let back = f.transpose();
                let g = g_phone;
                if lp >= off.to_radians().sin() {
                    return None;
                }
                self.upright = None;
                self.frame = self.axis;
                self.gravity.g_b = g;
                self.static_det.turn_frame(|v| back * v);
                back
            }
        };
        if let Some((ins, ekf)) = self.nav.as_mut() {
            turn_nav(ins, ekf, &r, false);
        }
        self.step_acc.reset();
        self.walk_axis.clear_stride();
        self.gait.clear_stride();
        self.last_step_peak_s = None;
        self.stride = (0, 0.0, 0.0);
        self.static_run = None;
        self.stand = None;
        self.stand_hold = None;
        self.stand_bias = None;
        Some(turn_imu(&r, s))
    }

    /// No [`PdrConfig::axis_turn`] votes until the next [`Pdr::reset_pose`]: for samples
    /// before the walk's start (an alignment phase, a calibration), whose walking
    /// direction nobody gives.
    pub fn hold_axis_votes(&mut self) {
        self.axis_held = true;
    }

    /// [`PdrConfig::axis_turn`] at the end of a stride (`first_stride`: the first of a
    /// walk; `clipping`: the stride has clipped samples): the gait's lead vector votes,
    /// and a vote for a quarter `k ≠ 0` turns the frame. Returns whether the stride's
    /// step update is skipped (a turn to be confirmed, or the frame turned).
    pub(super) fn vote_axis(&mut self, first_stride: bool, clipping: bool) -> Result<bool> {
        let cfg = &self.cfg;
        let Some((ins, ekf)) = self.nav.as_mut() else {
            return Err(InsPdrError::NotAligned);
        };
        let mut turned = false;
        // The walking axis from the gait of the first strides after a reset or of a walk
        // (`axis_turn`).
        let lead = self.gait.end_stride(self.stride.0);
        if first_stride && !cfg.axis_turn_once && self.axis_collect.is_none() {
            self.axis_collect = Some(AxisCollect::default());
        }
        let usable = !self.axis_held
            && !clipping
            && self.upright.is_none()
            && self.step_updates
            && cfg.step_frame == StepFrame::LevelHeading;
        let mut vote = None;
        if let Some(mut c) = self.axis_collect.take() {
            let v = lead.filter(|_| usable).and_then(|(l, bound)| {
                (l[0].hypot(l[1]) >= cfg.axis_turn_min_coherence * bound)
                    .then(|| {
                        axis_vote(
                            l,
                            cfg.axis_turn_min_lead,
                            cfg.axis_turn_max_off_deg.to_radians(),
                        )
                    })
                    .flatten()
            });
            if c.n == 0 {
                c.anchor_m = self.axis_anchor_m;
            }
            match v {
                // No vote, or one against the strides before.
                None => {}
                Some(k) if c.n > 0 && k != c.k => {}
                Some(0) => vote = Some((0, c.anchor_m)),
                Some(k) if c.n + 1 >= cfg.axis_turn_strides => vote = Some((k, c.anchor_m)),
                Some(k) => {
                    // A turn to be confirmed: this stride's update, in a frame it says is
                    // wrong, is skipped.
                    c.k = k;
                    c.n += 1;
                    self.axis_collect = Some(c);
                    turned = true;
                }
            }
        }
        if let Some((k, _)) = vote {
            self.axis_votes[k as usize] += 1;
        }
        let keep_heading = self.axis_heading_given;
        self.axis_heading_given &= vote.is_none();
        if let Some((k, anchor_m)) = vote.filter(|v| v.0 != 0) {
            // Into the walking axis's frame; this stride, in the frame before, is dropped.
            let r = quarter_turn(k);
            let d = turn_axis(
                TurnParts {
                    ins,
                    ekf,
                    gravity: &mut self.gravity,
                    static_det: &mut self.static_det,
                },
                &r,
                keep_heading,
            );
            if keep_heading && cfg.axis_turn_move_track {
                // The strides of the vote (no step update) walked along the walking axis,
                // which the old frame put off the heading given.
                let (sn, c) = d.sin_cos();
                let p = ins.pos_n_m();
                let (x, y) = (p.x - anchor_m[0], p.y - anchor_m[1]);
                let mut dx = crate::ekf::StateVec::zeros();
                dx[POS.start] = x - (c * x - sn * y);
                dx[POS.start + 1] = y - (sn * x + c * y);
                ins.correct(&dx);
            }
            self.axis = compose(&Some(r), &self.axis);
            self.frame = compose(&self.upright, &self.axis);
            self.stand = None;
            self.stand_hold = None;
            self.stand_bias = None;
            // The heading kept, the attitude turned: the field directions kept for a gap's
            // turn no longer fit.
            self.gap_mag.clear();
            self.stand_mag.clear();
            self.gap_mag_deferred = None;
            self.clip_mag_from = None;
            self.axis_quarters = (self.axis_quarters + k) % 4;
            self.axis_turns += 1;
            turned = true;
        }
        Ok(turned)
    }
}

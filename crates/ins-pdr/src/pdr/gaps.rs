//! IMU gaps in [`Pdr`]: the bridge at constant horizontal velocity, and the undo of a
//! bridge across a gap of both sensors with a continuous field (`StillGaps`,
//! [`PdrConfig::gap_field_continuity_ut`]).

use nalgebra::Vector3;

use crate::ekf::{ErrorEkf, POS, VEL};
use crate::error::{InsPdrError, Result};
use crate::gap_turn::DeferredTurn;
use crate::mech::Ins;
use crate::types::ImuSample;
use crate::updates;

use super::covariance::{add_tilt_variance, add_turn_variance, grow_speed_variance};
use super::{Pdr, PdrConfig};

impl Pdr {
    /// An IMU gap over [`PdrConfig::max_imu_gap_s`] before this epoch's sample `s` (in
    /// the frame the PDR runs in): bridged ([`bridge_gap`]), with the magnetometer's turn
    /// across it or one deferred, the undo kept for [`StillGaps`], the tilt from the
    /// tracker, and the stride and stands in progress dropped. `accel_before_m_s2` is the
    /// specific force of the sample before the gap.
    pub(super) fn bridge_imu_gap(
        &mut self,
        s: &ImuSample,
        accel_before_m_s2: [f64; 3],
    ) -> Result<()> {
        let cfg = &self.cfg;
        let Some((ins, ekf)) = self.nav.as_mut() else {
            return Err(InsPdrError::NotAligned);
        };
        let gap_s = s.t_s - ins.t_s();
        if gap_s > cfg.max_imu_gap_s {
            let gap_t0_s = ins.t_s();
            let mut turn_sigma_rad = cfg.gap_turn_rate_sigma_rad_s * gap_s;
            let mut mag_turn = None;
            if cfg.gap_mag_turn.enabled {
                if let Some(turn) = self.gap_mag.turn_rad(ins.t_s(), s.t_s, &cfg.gap_mag_turn) {
                    let v = ins.vel_n_m_s();
                    let sigma = cfg.gap_mag_turn.sigma_after_rad(v.x.hypot(v.y) * gap_s);
                    if sigma < turn_sigma_rad {
                        mag_turn = Some(turn);
                        turn_sigma_rad = sigma;
                        self.gap_mag_turns += 1;
                    }
                }
            }
            self.gap_mag_deferred = None;
            if cfg.gap_mag_turn.deferred && mag_turn.is_none() {
                let v = ins.vel_n_m_s();
                let sigma_rad = cfg.gap_mag_turn.sigma_after_rad(v.x.hypot(v.y) * gap_s);
                if sigma_rad < turn_sigma_rad {
                    self.gap_mag_deferred =
                        self.gap_mag
                            .dir_rad(ins.t_s(), &cfg.gap_mag_turn)
                            .map(|before_rad| DeferredTurn {
                                t1_s: s.t_s,
                                before_rad,
                                sigma_rad,
                            });
                }
            }
            self.gap_mag.clear();
            self.stand_mag.clear();
            self.last_gap_turn_sigma_rad = turn_sigma_rad;
            let bridged = bridge_gap(ins, ekf, gap_s, mag_turn, turn_sigma_rad, cfg);
            let accel_jump_m_s2 =
                (Vector3::from(s.accel_m_s2) - Vector3::from(accel_before_m_s2)).norm();
            let accel_continuous = cfg
                .gap_accel_continuity_m_s2
                .is_none_or(|tol| accel_jump_m_s2 <= tol);
            if cfg.gap_field_continuity_ut.is_some()
                && accel_continuous
                && gap_s >= cfg.gap_continuity_min_s
            {
                let undo = BridgeUndo {
                    t0_s: gap_t0_s,
                    t1_s: s.t_s,
                    ..bridged
                };
                if self.still_gaps.imu_gap(ins, ekf, undo, cfg) {
                    self.gap_mag_deferred = None;
                }
            }
            let tracker_ready = self.gravity.t_last_s - self.gravity.t0_s >= cfg.tilt_tracker_tau_s;
            if tracker_ready {
                // The INS kept the tilt of the gap's first instant, the tracker the mean
                // tilt before the gap: nearer to the tilt at its end (the gait's wobble).
                updates::tilt(ins, ekf, &self.gravity.g_b, cfg.tilt_sigma_rad)?;
            }
            self.gaps_bridged += 1;
            let window = cfg.step_sigma_adapt_skip_after_gap;
            self.step_sigma_adapt.skip_next(window);
            self.step_sigma_adapt.floor_gap |= cfg.step_sigma_adapt_floor_after_gap;
            // The stride in progress is lost: the next step starts a new one.
            self.last_step_peak_s = None;
            self.stride = (0, 0.0, 0.0);
            self.step_acc.reset();
            self.walk_axis.clear_stride();
            self.gait.clear_stride();
            self.stand = None;
            self.stand_hold = None;
            // The walker is taken to walk on through the gap (that is the bridge), so the
            // no-step timeout counts from its end.
            self.last_constraint_s = s.t_s;
            self.last_gap_end_s = s.t_s;
        }
        Ok(())
    }
}

/// Integration time of the first epoch after a bridged gap, s.
const GAP_EPOCH_S: f64 = 0.01;

/// Coasts over an IMU gap of `gap_s` (> `max_imu_gap_s`): the position advances with the
/// horizontal velocity up to `GAP_EPOCH_S` before the new sample, whose own epoch is then
/// integrated normally (from that sample alone); vertical velocity is zeroed, attitude
/// kept (turning it by the mean of the two bracketing gyro samples was tried and is
/// worse: the sway of two single samples, times seconds, is a large heading error) or,
/// with `mag_turn_rad` ([`PdrConfig::gap_mag_turn`]), turned with the velocity by that
/// angle (the position then coasts with the mean of the two velocities). Horizontal
/// position and velocity variances grow by the walking-speed uncertainty over the gap,
/// the heading's by `turn_sigma_rad`.
fn bridge_gap(
    ins: &mut Ins,
    ekf: &mut ErrorEkf,
    gap_s: f64,
    mag_turn_rad: Option<f64>,
    turn_sigma_rad: f64,
    cfg: &PdrConfig,
) -> BridgeUndo {
    let coast_s = gap_s - GAP_EPOCH_S;
    let v0 = ins.vel_n_m_s();
    if let Some(a) = mag_turn_rad {
        ins.turn_about_vertical(a);
    }
    let v1 = ins.vel_n_m_s();
    let v_coast = (v0 + v1) * 0.5;
    let mut dx = crate::ekf::StateVec::zeros();
    // `correct` subtracts the error: minus the displacement moves the state forward.
    dx[POS.start] = -v_coast.x * coast_s;
    dx[POS.start + 1] = -v_coast.y * coast_s;
    dx[VEL.start + 2] = v1.z;
    ins.correct(&dx);
    ins.set_time(ins.t_s() + coast_s);
    ekf.flush();
    let v = ins.vel_n_m_s();
    let before = *ekf.covariance();
    let mut p = before;
    grow_speed_variance(&mut p, gap_s, cfg);
    add_turn_variance(&mut p, &v, turn_sigma_rad);
    add_tilt_variance(&mut p, cfg.fault_tilt_sigma_rad);
    ekf.set_covariance(p);
    BridgeUndo {
        t0_s: f64::NAN,
        t1_s: f64::NAN,
        moved_m: [v_coast.x * coast_s, v_coast.y * coast_s],
        cov_before: before,
    }
}

/// A bridged gap ([`PdrConfig::gap_field_continuity_ut`]): its ends on the IMU clock,
/// the coasting displacement and the covariance before the variances it added.
#[derive(Debug, Clone, Copy)]
struct BridgeUndo {
    t0_s: f64,
    t1_s: f64,
    moved_m: [f64; 2],
    cov_before: crate::ekf::StateCov,
}

/// A magnetometer gap ([`PdrConfig::gap_field_continuity_ut`]): the samples before and
/// after it (time, field without bias in the body frame).
#[derive(Debug, Clone, Copy)]
struct MagGapEnds {
    t0_s: f64,
    f0_ut: [f64; 3],
    t1_s: f64,
    f1_ut: [f64; 3],
}

/// [`PdrConfig::gap_field_continuity_ut`]: the ends of a gap of both sensors, met from
/// whichever comes second (the IMU's bridge or the magnetometer's first sample after it).
#[derive(Debug, Clone, Default)]
pub(super) struct StillGaps {
    /// The last magnetometer sample (time, field without bias in the body frame).
    last_mag: Option<(f64, [f64; 3])>,
    /// A magnetometer gap whose IMU gap has not been seen yet.
    mag_gap: Option<MagGapEnds>,
    /// The last bridge while its first magnetometer sample is awaited.
    bridge_undo: Option<BridgeUndo>,
    /// The gaps found still (their bridges undone).
    pub(super) count: usize,
}

impl StillGaps {
    /// A bridged IMU gap: undone (`true`) if its magnetometer gap came first and the field
    /// was continuous across it; else kept for the magnetometer's sample after it.
    fn imu_gap(
        &mut self,
        ins: &mut Ins,
        ekf: &mut ErrorEkf,
        undo: BridgeUndo,
        cfg: &PdrConfig,
    ) -> bool {
        // The magnetometer's first sample after the gap may have come first.
        let met = self
            .mag_gap
            .take()
            .and_then(|g| self.meet(ins, ekf, &g, &undo, cfg));
        if met.is_none() {
            self.bridge_undo = Some(undo);
        }
        met == Some(true)
    }

    /// A magnetometer sample (time, field without bias in the body frame): `true` if it
    /// ends a gap whose bridge came first and was undone.
    pub(super) fn mag(
        &mut self,
        ins: &mut Ins,
        ekf: &mut ErrorEkf,
        t_s: f64,
        field_ut: [f64; 3],
        cfg: &PdrConfig,
    ) -> bool {
        let mut undone = false;
        match self.last_mag {
            Some((t0, f0)) if t_s - t0 > cfg.max_imu_gap_s => {
                let g = MagGapEnds {
                    t0_s: t0,
                    f0_ut: f0,
                    t1_s: t_s,
                    f1_ut: field_ut,
                };
                match self
                    .bridge_undo
                    .take()
                    .and_then(|u| self.meet(ins, ekf, &g, &u, cfg))
                {
                    Some(still) => undone = still,
                    // The IMU's gap may follow.
                    None => self.mag_gap = Some(g),
                }
            }
            // The magnetometer logged through the IMU's gap.
            _ if self.bridge_undo.is_some_and(|u| t_s >= u.t1_s) => {
                self.bridge_undo = None;
            }
            _ => {}
        }
        self.last_mag = Some((t_s, field_ut));
        undone
    }

    /// The two ends of one gap: `None` if `g` and `u` are of different gaps, else whether
    /// the field was continuous across it and the bridge undone.
    fn meet(
        &mut self,
        ins: &mut Ins,
        ekf: &mut ErrorEkf,
        g: &MagGapEnds,
        u: &BridgeUndo,
        cfg: &PdrConfig,
    ) -> Option<bool> {
        if !g.matches(u, cfg.max_imu_gap_s) {
            return None;
        }
        let still = g.continuous(cfg.gap_field_continuity_ut);
        if still {
            undo_bridge(ins, ekf, u);
            self.count += 1;
        }
        Some(still)
    }
}

impl MagGapEnds {
    /// Whether this gap is the bridged IMU gap's: both ends within `tol_s`.
    fn matches(&self, b: &BridgeUndo, tol_s: f64) -> bool {
        (self.t0_s - b.t0_s).abs() <= tol_s && (self.t1_s - b.t1_s).abs() <= tol_s
    }

    /// Whether the field on either side differs by at most `tol_ut` (vector difference).
    fn continuous(&self, tol_ut: Option<f64>) -> bool {
        let d = (Vector3::from(self.f1_ut) - Vector3::from(self.f0_ut)).norm();
        tol_ut.is_some_and(|t| d <= t)
    }
}

/// Undoes a bridge ([`PdrConfig::gap_field_continuity_ut`]): the position back by the
/// coasting displacement, the covariance as before the gap (dropping the few
/// milliseconds of propagation since, which a gap of no time does not have).
fn undo_bridge(ins: &mut Ins, ekf: &mut ErrorEkf, b: &BridgeUndo) {
    let mut dx = crate::ekf::StateVec::zeros();
    // `correct` subtracts the error: plus the displacement moves the state back.
    dx[POS.start] = b.moved_m[0];
    dx[POS.start + 1] = b.moved_m[1];
    ins.correct(&dx);
    ekf.flush();
    ekf.set_covariance(b.cov_before);
}

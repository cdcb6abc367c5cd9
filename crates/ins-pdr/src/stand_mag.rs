//! The heading drift over a stand from the magnetometer (not in the paper).
//!
//! A walker who stands still keeps the phone at one place, where the field is fixed in
//! the navigation frame; so the direction of the horizontal field computed with the INS
//! attitude (`atan2(f_n,y, f_n,x)`) moves by exactly the change of the INS heading error
//! over the stand, whatever the phone does in the hand. The gyro cannot tell a slow turn
//! of the hand from a bias, and the zero-rate updates of a hand-held phone learn from its
//! still moments only (docs/results.md, `## ins-pdr on real logs`): on the IPIN 2023 logs
//! the INS heading error changes by −22..+3° over the 22-36 s turn-around stands, and the
//! field direction sees that change (`### The heading drift over a stand from the
//! magnetometer (session 16, lead)`).
//!
//! [`StandMag`] keeps the field direction at the start of each stand (the circular mean
//! over `window_s`, `settle_s` after the last accepted step, when the walker has come to
//! rest) and reads it again just before the first step after the stand (`end_guard_s`
//! before that step's peak, when the walker has not set off yet). Their difference `Δ` is
//! the heading error's change; the PDR corrects the heading by `−k Δ`, with the gain
//! `k = q / (q + σ²)` of the gyro's drift over the stand (`q = (gyro_sigma_rad_s · T)²`)
//! against the field direction's own error `σ` (hard-iron residual, the hand's motion in
//! the field's gradient): a short stand is left to the gyro, a long one to the field.
//! Unlike the stand's magnetic heading hold ([`crate::PdrConfig::mag_heading_hold_sigma_rad`],
//! repeated updates against one reference), it is one correction per stand.

use std::collections::VecDeque;

use serde::{Deserialize, Serialize};

use crate::attitude::wrap_angle;

/// Settings of the magnetometer's heading correction over a stand
/// ([`crate::PdrConfig::stand_mag`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct StandMagConfig {
    /// Correct the heading at the end of each stand. Default true (session 16).
    pub enabled: bool,
    /// The reference window starts this long after the last accepted step before the
    /// stand, s (the last step's swing and the walker coming to rest). Default 2.
    pub settle_s: f64,
    /// Length of the reference window and of the end window, s. Default 1.
    pub window_s: f64,
    /// The end window ends this long before the peak of the first step after the stand,
    /// s (a step's peak comes a few tenths of a second after the walker sets off).
    /// Default 0.5.
    pub end_guard_s: f64,
    /// Shortest stand corrected, s from step peak to step peak (at least
    /// `settle_s + 2 window_s + end_guard_s`). Default 10: the gain of a shorter stand is
    /// below 0.1 anyway, and the turn-around stands of the IPIN walks are 22-40 s (the
    /// ILC walks' stands at most 12 s).
    pub min_stand_s: f64,
    /// Fewest field directions in each window. Default 5.
    pub min_samples: usize,
    /// Standard deviation of the field direction's change at a fixed place, rad (the
    /// hard-iron residual against the horizontal field as the phone turns in the hand,
    /// the hand's motion in the field's gradient). Default 10° (5° was no better on the
    /// IPIN folds; docs/results.md).
    pub sigma_rad: f64,
    /// Standard deviation of the gyro's heading drift over a stand, rad/s of stand
    /// (the vertical bias a hand-held phone's zero-rate updates get wrong). Default
    /// 0.5°/s.
    pub gyro_sigma_rad_s: f64,
    /// Largest correction, rad: a larger change is taken as the walker having moved
    /// (the field is not the same there). Default 45°.
    pub max_correction_rad: f64,
    /// Largest change of the horizontal field's magnitude or of its vertical component
    /// between the two windows, µT: the phone was not at the same place (a walker turning
    /// on the spot carries a hand-held phone around a circle of a few tenths of a metre,
    /// across the field's gradient). Neither depends on the heading. Default 3 (1.5
    /// refused corrections the truth's track directions confirm on the IPIN logs).
    pub max_field_change_ut: f64,
    /// Reach back across the turn on arrival: a second reference window that starts this
    /// long before the last accepted step's peak, s (`None`, the default: the settled
    /// window only). On the IPIN logs the walker turns around on the spot in the last
    /// 2-3 s of steps (half the turn done 1.3-2.4 s before the last step's peak), and the
    /// field direction moves from the turn's end to the settled window by about as much
    /// as the track's heading error jumps beyond the stand's own drift (docs/results.md,
    /// `### The heading across the turn-arounds (session 17, branch turn17)`). It is used
    /// instead of the settled window when its horizontal magnitude and vertical component
    /// agree with the settled window's within `turn_reference_max_change_ut` (the phone
    /// is at the stand's place already).
    pub turn_reference_s: Option<f64>,
    /// Largest change of the horizontal magnitude or the vertical component between the
    /// early and the settled reference window, µT (see `turn_reference_s`). Default 1.5.
    pub turn_reference_max_change_ut: f64,
}

impl Default for StandMagConfig {
    fn default() -> Self {
        Self {
            enabled: true,
            settle_s: 2.0,
            window_s: 1.0,
            end_guard_s: 0.5,
            min_stand_s: 10.0,
            min_samples: 5,
            sigma_rad: 10f64.to_radians(),
            gyro_sigma_rad_s: 0.5f64.to_radians(),
            max_correction_rad: 45f64.to_radians(),
            max_field_change_ut: 3.0,
            turn_reference_s: None,
            turn_reference_max_change_ut: 1.5,
        }
    }
}

impl StandMagConfig {
    /// The gain of a field direction change over a stand of `span_s` (see the module
    /// doc).
    pub fn gain(&self, span_s: f64) -> f64 {
        let q = (self.gyro_sigma_rad_s * span_s).powi(2);
        let r = self.sigma_rad * self.sigma_rad;
        if q + r > 0.0 {
            q / (q + r)
        } else {
            0.0
        }
    }

    /// The shortest stand measured, s (from step peak to step peak).
    pub fn shortest_stand_s(&self) -> f64 {
        self.min_stand_s
            .max(self.settle_s + 2.0 * self.window_s + self.end_guard_s)
    }
}

/// A field sample in the navigation frame: `[east, north, up]`, µT.
pub type FieldN = [f64; 3];

/// Window accumulator: the circular mean of the horizontal direction, the mean
/// horizontal magnitude and the mean vertical component.
#[derive(Debug, Clone, Copy, Default)]
struct Window {
    c: f64,
    s: f64,
    h: f64,
    v: f64,
    n: usize,
}

/// A window's means: direction (rad), horizontal magnitude and vertical component (µT).
#[derive(Debug, Clone, Copy)]
struct Means {
    dir_rad: f64,
    h_ut: f64,
    v_ut: f64,
}

impl Means {
    /// The larger change of the horizontal magnitude and of the vertical component from
    /// `other`, µT (neither depends on the heading).
    fn change_ut(&self, other: &Means) -> f64 {
        (self.h_ut - other.h_ut)
            .abs()
            .max((self.v_ut - other.v_ut).abs())
    }
}

impl Window {
    fn add(&mut self, f: &FieldN) {
        let h = f[0].hypot(f[1]);
        if !(h > 0.0) {
            return;
        }
        self.c += f[0] / h;
        self.s += f[1] / h;
        self.h += h;
        self.v += f[2];
        self.n += 1;
    }

    fn means(&self, min_samples: usize) -> Option<Means> {
        (self.n >= min_samples.max(1) && self.c.hypot(self.s) > 0.0).then(|| {
            let n = self.n as f64;
            Means {
                dir_rad: self.s.atan2(self.c),
                h_ut: self.h / n,
                v_ut: self.v / n,
            }
        })
    }
}

/// The measured change of the heading error over a stand ([`StandMag::at_step`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StandFieldChange {
    /// Change of the field direction from the reference window to the end window, rad
    /// (the change of the INS heading error).
    pub delta_rad: f64,
    /// Time between the two windows' middles, s.
    pub span_s: f64,
    /// The larger of the changes of the horizontal magnitude and of the vertical
    /// component between the windows, µT.
    pub field_change_ut: f64,
}

/// A stand's reference window.
#[derive(Debug, Clone, Copy)]
struct Reference {
    /// Its start, s.
    from_s: f64,
    /// Its means (`None`: too few samples).
    means: Option<Means>,
    /// The early window's start and means (`StandMagConfig::turn_reference_s`).
    early: Option<(f64, Means)>,
}

/// How long the field samples are kept, s: the reference window may be read only when
/// the step detector has confirmed the last step, which can be seconds after its peak.
const HISTORY_S: f64 = 12.0;

/// The field directions of the current stand (see the module doc).
#[derive(Debug, Clone, Default)]
pub struct StandMag {
    /// The last accepted step the reference belongs to, s.
    stand_from_s: Option<f64>,
    /// The reference window, once it is complete.
    reference: Option<Reference>,
    /// `(t_s, field)` of the last [`HISTORY_S`], oldest first.
    recent: VecDeque<(f64, FieldN)>,
}

impl StandMag {
    /// Adds the field `f_n` rotated into the navigation frame with the INS attitude at
    /// `t_s`; `last_step_s` is the last accepted step's peak.
    pub fn push(&mut self, t_s: f64, f_n: FieldN, last_step_s: f64, cfg: &StandMagConfig) {
        if !last_step_s.is_finite() {
            return;
        }
        if self.stand_from_s != Some(last_step_s) {
            // A step the detector confirms late (its peak seconds ago, e.g. the last one
            // before a stand, confirmed by the first movement after it) keeps a reference
            // taken well after its peak.
            let keep = self
                .reference
                .is_some_and(|r| r.from_s >= last_step_s + 0.5 * cfg.settle_s);
            if !keep {
                self.reference = None;
            }
            self.stand_from_s = Some(last_step_s);
        }
        let keep =
            HISTORY_S.max(cfg.settle_s + cfg.window_s + 2.0 + cfg.turn_reference_s.unwrap_or(0.0));
        while self.recent.front().is_some_and(|&(t, _)| t < t_s - keep) {
            self.recent.pop_front();
        }
        self.recent.push_back((t_s, f_n));
        let a0 = last_step_s + cfg.settle_s;
        if self.reference.is_none() && t_s > a0 + cfg.window_s {
            let means = self.window_means(a0, a0 + cfg.window_s, cfg.min_samples);
            let early = cfg.turn_reference_s.and_then(|x| {
                let b0 = last_step_s - x;
                let b = self.window_means(b0, b0 + cfg.window_s, cfg.min_samples)?;
                let m = means?;
                (b.change_ut(&m) <= cfg.turn_reference_max_change_ut).then_some((b0, b))
            });
            self.reference = Some(Reference {
                from_s: a0,
                means,
                early,
            });
        }
    }

    /// At an accepted step at `t_step_s` after the one at `last_step_s`: the field
    /// direction's change over the stand between them, or `None` when the stand is too
    /// short or a window lacks samples.
    pub fn at_step(
        &self,
        t_step_s: f64,
        last_step_s: f64,
        cfg: &StandMagConfig,
    ) -> Option<StandFieldChange> {
        if self.stand_from_s != Some(last_step_s) || t_step_s - last_step_s < cfg.shortest_stand_s()
        {
            return None;
        }
        let e1 = t_step_s - cfg.end_guard_s;
        let e0 = e1 - cfg.window_s;
        let r = self.reference?;
        if r.from_s + cfg.window_s > e0 {
            return None;
        }
        let (from_s, reference) = match r.early {
            Some((b0, b)) => (b0, b),
            None => (r.from_s, r.means?),
        };
        let end = self.window_means(e0, e1, cfg.min_samples)?;
        let a_mid = from_s + 0.5 * cfg.window_s;
        Some(StandFieldChange {
            delta_rad: wrap_angle(end.dir_rad - reference.dir_rad),
            span_s: 0.5 * (e0 + e1) - a_mid,
            field_change_ut: end.change_ut(&reference),
        })
    }

    /// The means of the kept samples in `[t0_s, t1_s]`.
    fn window_means(&self, t0_s: f64, t1_s: f64, min_samples: usize) -> Option<Means> {
        let mut w = Window::default();
        for (_, f) in self.recent.iter().filter(|(t, _)| *t >= t0_s && *t <= t1_s) {
            w.add(f);
        }
        w.means(min_samples)
    }

    /// Forgets the stand (after a pose reset or a frame switch).
    pub fn clear(&mut self) {
        self.stand_from_s = None;
        self.reference = None;
        self.recent.clear();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A field of 20 µT horizontal in direction `d`, 40 µT down.
    fn field(d: f64) -> FieldN {
        [20.0 * d.cos(), 20.0 * d.sin(), -40.0]
    }

    fn run(dirs: impl Fn(f64) -> f64, last_step: f64, next_step: f64) -> Option<StandFieldChange> {
        let cfg = StandMagConfig::default();
        let mut m = StandMag::default();
        let mut t = last_step;
        while t < next_step {
            m.push(t, field(dirs(t)), last_step, &cfg);
            t += 0.02;
        }
        m.at_step(next_step, last_step, &cfg)
    }

    #[test]
    fn the_change_is_read_between_the_settled_start_and_the_end() {
        // 20 s stand; the direction drifts −1°/s from the start (through the wrap).
        let c = run(|t| (179.0 - (t - 10.0)).to_radians(), 10.0, 30.0).unwrap();
        // Reference mid 12.5 s, end mid 29.0 s.
        assert!((c.span_s - 16.5).abs() < 1e-9, "{}", c.span_s);
        assert!(
            (c.delta_rad.to_degrees() + 16.5).abs() < 0.1,
            "{}",
            c.delta_rad.to_degrees()
        );
        assert!(c.field_change_ut < 1e-9);
    }

    #[test]
    fn a_phone_carried_across_the_field_shows_in_its_magnitude() {
        let cfg = StandMagConfig::default();
        let mut m = StandMag::default();
        for k in 0..1000 {
            let t = 10.0 + k as f64 * 0.02;
            let v = if t < 20.0 { -40.0 } else { -43.0 };
            m.push(t, [20.0, 0.0, v], 10.0, &cfg);
        }
        let c = m.at_step(30.0, 10.0, &cfg).unwrap();
        assert!((c.field_change_ut - 3.0).abs() < 1e-9);
        assert!(c.delta_rad.abs() < 1e-12);
    }

    #[test]
    fn a_short_stand_or_a_stale_reference_gives_nothing() {
        assert!(run(|_| 0.0, 10.0, 19.0).is_none());
        assert!(run(|_| 0.0, 10.0, 21.0).is_some());
        let cfg = StandMagConfig::default();
        let mut m = StandMag::default();
        for k in 0..1000 {
            let t = 10.0 + k as f64 * 0.02;
            m.push(t, field(0.3), 10.0, &cfg);
        }
        // The step at 30 s follows another step than the reference's.
        assert!(m.at_step(30.0, 12.0, &cfg).is_none());
        assert!(m.at_step(30.0, 10.0, &cfg).is_some());
        m.clear();
        assert!(m.at_step(30.0, 10.0, &cfg).is_none());
    }

    #[test]
    fn the_gain_leaves_short_stands_to_the_gyro() {
        let cfg = StandMagConfig::default();
        assert!(cfg.gain(2.0) < 0.1);
        assert!(cfg.gain(30.0) > 0.6);
        assert!(cfg.gain(10.0) > cfg.gain(5.0));
    }
}

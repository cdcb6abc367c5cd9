//! The turn across an IMU gap from the magnetometer (not in the paper).
//!
//! Over an IMU gap the INS keeps its attitude ([`crate::Pdr`] bridges the gap at constant
//! velocity), so a turn the walker made in it is lost: the heading after the gap is
//! wrong by the whole turn, and the filter only knows its variance
//! ([`crate::PdrConfig::gap_turn_rate_sigma_rad_s`] times the gap: 34° for 2 s, 86° for
//! 5 s). The magnetometer often keeps logging through such a gap (the accelerometer
//! and gyroscope are batched together on many phones). Its samples in the gap are
//! levelled with the attitude frozen at the gap's start, so the horizontal field's
//! direction in the navigation frame, computed with that attitude, moves by minus the
//! turn the phone made: the turn is `−(dir_after − dir_before)`, from the circular means
//! of the directions over a short window before the gap and just before its end.
//!
//! The field's own direction changes with position (indoors by tens of degrees over a
//! few metres), so the estimate is exact only for a walker who stands through the gap,
//! e.g. at a turn-around: its standard deviation is taken as
//! `σ₀ ⊕ k · d` with `d` the distance the bridge coasts, and it is used only when that is
//! smaller than the gap's own turn sigma.
//!
//! Two options off by default read the same directions for other faults:
//! [`GapMagTurnConfig::deferred`], for a gap the magnetometer was silent over too (the
//! direction "after" from the samples after the gap, applied once they are in), and
//! [`GapMagTurnConfig::clipped_gyro`], for a gyro clipped at its rail (the INS turned
//! too little, so the direction moved by minus the turn it missed).

use std::collections::VecDeque;

use serde::{Deserialize, Serialize};

use crate::attitude::wrap_angle;

/// Settings of the magnetometer turn across an IMU gap ([`crate::PdrConfig::gap_mag_turn`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct GapMagTurnConfig {
    /// Use the estimate when bridging a gap. Default true.
    pub enabled: bool,
    /// Length of the windows before the gap and before its end whose field directions
    /// are averaged, s. Default 0.3.
    pub window_s: f64,
    /// Fewest magnetometer samples in each window. Default 3.
    pub min_samples: usize,
    /// Standard deviation of the estimate for a walker standing through the gap, rad
    /// (the residual hard-iron bias against the horizontal field). Default 5°.
    pub sigma_rad: f64,
    /// Growth of that standard deviation per metre coasted over the gap, rad/m (the
    /// field's direction changes along the walk). Default 5°/m (10°/m and 20°/m lose on
    /// the ILC folds with a 2 s gap; 2.5°/m is as good in the mean there but had 20 false
    /// accepts on F1: docs/results.md, `### The turn across an IMU gap from the
    /// magnetometer (session 15, lead)`).
    pub sigma_rad_per_m: f64,
    /// When the magnetometer is silent over the gap too (a forward clock jump moves
    /// both streams' time stamps; a paused app stops both), or `enabled` is false,
    /// take the direction "after" from the first `window_s` of samples after the gap
    /// instead, once they are in
    /// (the INS attitude then propagates again, so their direction holds the turn the
    /// bridge missed as well), and correct the heading then: turned by the estimate,
    /// then a heading update of sigma [`Self::sigma_after_rad`] of the distance coasted
    /// (only when that is below the bridge's turn sigma). Default false.
    pub deferred: bool,
    /// Over a clipped gyroscope ([`crate::PdrConfig::clip_run`]), the turn the clipped
    /// rates missed: the INS turned too little, so the field direction computed with
    /// its attitude moved by minus the missed turn between the window before the first
    /// clipped sample and the window before the clipping's end (`clip_clear_s` after
    /// the last clipped sample). When the clipping ends the INS turns by it and the
    /// heading variance grows by [`Self::sigma_after_rad`] of the distance walked since
    /// the first clipped sample instead of `gap_turn_rate_sigma_rad_s` times the
    /// clipping, when that is smaller. Default true (session 16; on its defaults the 60
    /// generated walks' `saturated-imu` after-fault RMS 2.55 → 0.92 m, the committed
    /// walks' 1.02 → 0.52 m, the real IPIN logs' 3 s gyro clip 2.95 → 2.29 m; nothing
    /// changes where no gyro clips).
    pub clipped_gyro: bool,
}

impl Default for GapMagTurnConfig {
    fn default() -> Self {
        Self {
            enabled: true,
            window_s: 0.3,
            min_samples: 3,
            sigma_rad: 5f64.to_radians(),
            sigma_rad_per_m: 5f64.to_radians(),
            deferred: false,
            clipped_gyro: true,
        }
    }
}

impl GapMagTurnConfig {
    /// Whether any of the estimates needs the field directions.
    pub fn wants_directions(&self) -> bool {
        self.enabled || self.deferred || self.clipped_gyro
    }

    /// Standard deviation of the estimate after coasting `coast_m`, rad.
    pub fn sigma_after_rad(&self, coast_m: f64) -> f64 {
        self.sigma_rad.hypot(self.sigma_rad_per_m * coast_m)
    }
}

/// The turn the INS missed between two field directions read with its attitude,
/// `before_rad` then `after_rad`: minus the change of the direction.
pub fn turn_between(before_rad: f64, after_rad: f64) -> f64 {
    -wrap_angle(after_rad - before_rad)
}

/// A turn across a gap still to be read from the directions after it
/// ([`GapMagTurnConfig::deferred`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DeferredTurn {
    /// The gap's end (the first IMU epoch after it), s.
    pub t1_s: f64,
    /// The direction before the gap, rad.
    pub before_rad: f64,
    /// Standard deviation of the estimate, rad ([`GapMagTurnConfig::sigma_after_rad`]).
    pub sigma_rad: f64,
}

/// Largest number of field directions kept (minutes of a 100 Hz magnetometer): an IMU
/// gap longer than that loses its "before" window and gets no estimate.
const CAPACITY: usize = 16384;

/// The recent horizontal field directions in the navigation frame (see the module doc).
#[derive(Debug, Clone, Default)]
pub struct GapMagTurn {
    /// `(t_s, direction_rad)`, oldest first.
    dirs: VecDeque<(f64, f64)>,
}

impl GapMagTurn {
    /// Adds the direction `dir_rad` of the horizontal field computed with the INS
    /// attitude at `t_s`, dropping what is older than `window_s` before the last IMU
    /// epoch `imu_t_s` (during a gap that epoch is the gap's start, so the gap's
    /// samples are kept; over a gyro clipping the caller passes the clipping's first
    /// sample instead).
    pub fn push(&mut self, t_s: f64, dir_rad: f64, imu_t_s: f64, window_s: f64) {
        while self
            .dirs
            .front()
            .is_some_and(|&(t, _)| t < imu_t_s - window_s)
        {
            self.dirs.pop_front();
        }
        if self.dirs.len() == CAPACITY {
            self.dirs.pop_front();
        }
        self.dirs.push_back((t_s, dir_rad));
    }

    /// The turn over the gap `(t0_s, t1_s)` (the heading change the INS missed, in the
    /// heading's sense), or `None` without `min_samples` directions in either window.
    pub fn turn_rad(&self, t0_s: f64, t1_s: f64, cfg: &GapMagTurnConfig) -> Option<f64> {
        let before = self.dir_rad(t0_s, cfg)?;
        let after = self.dir_rad(t1_s, cfg)?;
        Some(turn_between(before, after))
    }

    /// The direction at `t_s` from the `cfg.window_s` of directions before it (see
    /// [`Self::turn_rad`]), or `None` without `cfg.min_samples` of them.
    pub fn dir_rad(&self, t_s: f64, cfg: &GapMagTurnConfig) -> Option<f64> {
        self.dir_at(t_s, cfg.window_s, cfg.min_samples)
    }

    /// The direction at `t_s` from those of the `window_s` before it: a straight line
    /// through the unwrapped directions, by least squares (a window's mean would lag a
    /// turn still going on when the IMU comes back).
    fn dir_at(&self, t_s: f64, window_s: f64, min_samples: usize) -> Option<f64> {
        let mut prev: Option<f64> = None;
        let (mut n, mut st, mut sd, mut stt, mut std) = (0.0, 0.0, 0.0, 0.0, 0.0);
        for &(t, d) in self
            .dirs
            .iter()
            .filter(|(t, _)| *t >= t_s - window_s && *t <= t_s)
        {
            let d = match prev {
                Some(p) => p + wrap_angle(d - p),
                None => d,
            };
            prev = Some(d);
            let x = t - t_s;
            n += 1.0;
            st += x;
            sd += d;
            stt += x * x;
            std += x * d;
        }
        if n < min_samples.max(2) as f64 {
            return None;
        }
        let var = stt - st * st / n;
        // A window whose samples share one instant has no slope: its mean.
        let slope = if var > 1e-12 {
            (std - st * sd / n) / var
        } else {
            0.0
        };
        let at_t = sd / n - slope * st / n;
        Some(wrap_angle(at_t))
    }

    /// Forgets every direction (after a pose reset or a frame switch).
    pub fn clear(&mut self) {
        self.dirs.clear();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_turn_is_minus_the_direction_change_and_needs_both_windows() {
        let cfg = GapMagTurnConfig::default();
        let mut g = GapMagTurn::default();
        // 100 Hz; the last IMU epoch at 10 s; the field direction 170° before, −150°
        // (i.e. +40° through the wrap) at the gap's end.
        for k in 0..1000 {
            let t = k as f64 * 0.01;
            g.push(t, 170f64.to_radians(), t, cfg.window_s);
        }
        for k in 1..=200 {
            let t = 10.0 + k as f64 * 0.01;
            g.push(t, (-150f64).to_radians(), 10.0, cfg.window_s);
        }
        let turn = g.turn_rad(10.0, 12.0, &cfg).unwrap();
        assert!(
            (turn - (-40f64).to_radians()).abs() < 1e-9,
            "{}",
            turn.to_degrees()
        );
        // Only what the "before" window needs was kept.
        assert!(g.dirs.len() < 240, "{}", g.dirs.len());
        // No samples before the gap: no estimate.
        assert!(g.turn_rad(100.0, 102.0, &cfg).is_none());
    }

    #[test]
    fn a_turn_still_going_on_at_the_gaps_end_is_read_at_its_end() {
        let cfg = GapMagTurnConfig::default();
        let mut g = GapMagTurn::default();
        for k in 0..=100 {
            let t = 9.0 + k as f64 * 0.01;
            g.push(t, 0.0, t, cfg.window_s);
        }
        // Frozen attitude in the gap: the direction turns at −90°/s through the wrap.
        for k in 1..=200 {
            let t = 10.0 + k as f64 * 0.01;
            let d = wrap_angle((-90f64).to_radians() * (t - 10.0));
            g.push(t, d, 10.0, cfg.window_s);
        }
        let turn = g.turn_rad(10.0, 12.0, &cfg).unwrap();
        assert!(
            (turn - 180f64.to_radians()).abs() < 1e-6 || (turn + 180f64.to_radians()).abs() < 1e-6
        );
    }

    #[test]
    fn the_sigma_grows_with_the_distance_coasted() {
        let cfg = GapMagTurnConfig::default();
        assert!((cfg.sigma_after_rad(0.0) - cfg.sigma_rad).abs() < 1e-12);
        assert!(cfg.sigma_after_rad(2.0) > cfg.sigma_after_rad(1.0));
    }
}

//! Heading observations from a map of the world-frame horizontal field `[b_E, b_N]`
//! (an option, off by default: [`FieldHeadingConfig::sigma_deg`]; docs/results.md,
//! `### A map of the horizontal field's direction`).
//!
//! The feature map holds the heading-free `[m_h, m_v]` (eq. 10). This module builds a
//! second 2-channel map, of the horizontal field vector in the map frame, from the same
//! survey walks: every placed survey sample's body field is turned into the n-frame with
//! the survey PDR's attitude (roll, pitch and heading), and its horizontal part by the
//! walk's heading correction at that instant, the rotation taking the PDR displacement
//! onto the marks' chord on each segment ([`crate::survey::SegmentShape::rotation_rad`]),
//! linear in time between the segments' middles. On a test walk, a heading error `ε` of
//! the INS turns the field it computes in the n-frame by `ε`: the angle between the
//! measured horizontal field and the map's at the INS position is a heading observation.
//! [`FieldHeading`] averages both vectors over [`FieldHeadingConfig::interval_m`] of
//! walking where the map is strong and its direction changes slowly, and gives the
//! heading error of that stretch.
//!
//! ```
//! use fusion::field_heading::{direction_error_rad, FieldHeadingConfig};
//! // The INS sees the field 0.1 rad counter-clockwise of the map's: its heading is 0.1
//! // rad too far counter-clockwise.
//! let (s, c) = 0.1f64.sin_cos();
//! let e = direction_error_rad([20.0 * c, 20.0 * s], [20.0, 0.0]).unwrap();
//! assert!((e - 0.1).abs() < 1e-12);
//! assert_eq!(FieldHeadingConfig::default().sigma_deg, 0.0); // off
//! ```

use ins_pdr::attitude::{c_nb_from_euler, wrap_angle};
use ins_pdr::{ImuSample, MagSample, Pdr, PdrConfig};
use mag_map::{build_map, GridConfig, MagMap, SurveyPoint};
use serde::{Deserialize, Serialize};

use crate::metrics::TrackPoint;
use crate::survey::{survey_start, SurveyReport};
use crate::{merged_inputs, FusionError, NavInput};

/// Settings of the closed loop's heading observations from the direction map.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct FieldHeadingConfig {
    /// Standard deviation of one heading observation, degrees; 0 (default) = off (no
    /// direction map is built either).
    pub sigma_deg: f64,
    /// Walked distance over which the measured and the map vectors are averaged into
    /// one observation, metres. Default 1.
    pub interval_m: f64,
    /// Least map horizontal field strength at every sample of the interval, µT.
    /// Default 10.
    pub min_strength_ut: f64,
    /// Largest spatial rate of the map's field direction at any sample of the
    /// interval, degrees per metre (where the direction turns fast, the INS position
    /// error becomes a heading error). Default 20.
    pub max_rate_deg_m: f64,
    /// An observation whose innovation exceeds this many standard deviations
    /// (`sqrt(P_ψ + σ²)`) is not applied. Default 3.
    pub gate_sigmas: f64,
    /// Nor one whose innovation exceeds this, degrees. Default 30.
    pub max_innovation_deg: f64,
    /// Nor one whose mean measured horizontal strength differs from the map's by more
    /// than this factor (either way): a tilt error of the INS mixes the vertical field
    /// into the horizontal, a disturbance adds to it. 0 = no check. Default 1.3.
    pub max_strength_ratio: f64,
    /// When > 0, the walk's mean heading error over its observations so far (a phone
    /// held off the walking direction, which the map sees and the track does not) is
    /// subtracted from each new one, and none is applied before this many were seen.
    /// Default 0 (off).
    pub debias_after: usize,
    /// Observations are applied only while the INS heading standard deviation is at
    /// least this, degrees (the observation then matters most). Default 0 (always).
    pub min_heading_sigma_deg: f64,
    /// Observations are applied only once the closed loop has walked this far since its
    /// last accepted match, metres (the heading drifts between fixes). Default 0.
    pub min_walked_since_match_m: f64,
}

impl FieldHeadingConfig {
    /// Checks that every number is finite and not negative, the interval positive.
    /// [`crate::IntegrationConfig::validate`] calls it.
    pub fn validate(&self) -> Result<(), crate::FusionError> {
        crate::check_settings(
            &[("field_heading.interval_m", self.interval_m)],
            |v| v.is_finite() && v > 0.0,
            "a positive length, metres",
        )?;
        crate::check_settings(
            &[
                ("field_heading.sigma_deg", self.sigma_deg),
                ("field_heading.min_strength_ut", self.min_strength_ut),
                ("field_heading.max_rate_deg_m", self.max_rate_deg_m),
                ("field_heading.gate_sigmas", self.gate_sigmas),
                ("field_heading.max_innovation_deg", self.max_innovation_deg),
                ("field_heading.max_strength_ratio", self.max_strength_ratio),
                (
                    "field_heading.min_heading_sigma_deg",
                    self.min_heading_sigma_deg,
                ),
                (
                    "field_heading.min_walked_since_match_m",
                    self.min_walked_since_match_m,
                ),
            ],
            crate::non_negative,
            "a finite number, at least 0",
        )
    }
}

impl Default for FieldHeadingConfig {
    fn default() -> Self {
        Self {
            sigma_deg: 0.0,
            interval_m: 1.0,
            min_strength_ut: 10.0,
            max_rate_deg_m: 20.0,
            gate_sigmas: 3.0,
            max_innovation_deg: 30.0,
            max_strength_ratio: 1.3,
            debias_after: 0,
            min_heading_sigma_deg: 0.0,
            min_walked_since_match_m: 0.0,
        }
    }
}

impl FieldHeadingConfig {
    /// Whether the observations are on.
    pub fn enabled(&self) -> bool {
        self.sigma_deg > 0.0
    }
}

/// The angle from the map's horizontal field `map_ut` to the measured `measured_ut`
/// (both `[east, north]`, µT), rad in −π..π: the INS heading error the measurement
/// implies. `None` when either vector is zero or not finite.
pub fn direction_error_rad(measured_ut: [f64; 2], map_ut: [f64; 2]) -> Option<f64> {
    let cross = map_ut[0] * measured_ut[1] - map_ut[1] * measured_ut[0];
    let dot = map_ut[0] * measured_ut[0] + map_ut[1] * measured_ut[1];
    let e = cross.atan2(dot);
    (e.is_finite() && (cross != 0.0 || dot != 0.0)).then_some(e)
}

/// The map's horizontal field at `(x_m, y_m)`: `[b_E, b_N]` µT, its strength µT and
/// its direction's spatial rate rad/m; `None` off the map.
pub fn map_direction(map: &MagMap, x_m: f64, y_m: f64) -> Option<([f64; 2], f64, f64)> {
    let s = map.sample(x_m, y_m)?;
    let (e, n) = (f64::from(s.value[0]), f64::from(s.value[1]));
    let b2 = e * e + n * n;
    if !(b2 > 0.0) {
        return None;
    }
    // dθ/dx_k of θ = atan2(b_N, b_E).
    let rate = |k: usize| (e * f64::from(s.grad[1][k]) - n * f64::from(s.grad[0][k])) / b2;
    Some(([e, n], b2.sqrt(), rate(0).hypot(rate(1))))
}

/// One survey walk's direction samples ([`direction_points`]).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct DirectionTrack {
    /// `[b_E, b_N]` µT at the placed positions.
    pub points: Vec<SurveyPoint>,
    /// Per point: its time, s, and the heading correction applied, rad (minus the survey
    /// PDR's heading error).
    pub corrections: Vec<(f64, f64)>,
}

/// The survey PDR's heading corrections on one walk: per interpolated segment whose PDR
/// displacement is at least 1 m and within 2× of its chord, `(start s, end s, rotation
/// rad)` taking the PDR displacement onto the marks' direction
/// ([`crate::survey::SegmentShape::rotation_rad`]), unwrapped along the walk.
pub fn segment_rotations(report: &SurveyReport) -> Vec<(f64, f64, f64)> {
    let mut rot: Vec<(f64, f64, f64)> = Vec::new();
    for s in &report.segments {
        let ratio = s.pdr_displacement_m / s.chord_m;
        if s.pdr_displacement_m < 1.0 || !(0.5..=2.0).contains(&ratio) {
            continue;
        }
        let r = match rot.last() {
            Some(p) => p.2 + wrap_angle(s.rotation_rad - p.2),
            None => s.rotation_rad,
        };
        rot.push((s.t_s, s.t_s + s.duration_s, r));
    }
    rot
}

/// The truth-corrected world-frame horizontal field `[b_E, b_N]` at the placed samples
/// of one survey walk: `points` and `report` from [`crate::survey::survey_points`] on
/// the same `imu`, `mag`, `marks` and `pdr_config`. Samples without a heading correction
/// (no segment with a PDR displacement of at least 1 m within 2× of its chord) are left
/// out.
pub fn direction_points(
    imu: &[ImuSample],
    mag: &[MagSample],
    marks: &[TrackPoint],
    points: &[SurveyPoint],
    report: &SurveyReport,
    pdr_config: &PdrConfig,
) -> Result<DirectionTrack, FusionError> {
    let rot = segment_rotations(report);
    let (Some(init), false) = (survey_start(marks), rot.is_empty()) else {
        return Ok(DirectionTrack::default());
    };
    // The survey PDR again, for the attitude at every magnetometer sample.
    let mut pdr = Pdr::new(pdr_config.clone(), init)?;
    let mut roll_pitch = (0.0, 0.0);
    let mut field_n: Vec<(f64, [f64; 2])> = Vec::with_capacity(mag.len());
    for input in merged_inputs(imu, mag) {
        match input {
            NavInput::Imu(s) => {
                if let Some(o) = pdr.push_imu(&s)? {
                    roll_pitch = (o.state.roll_rad, o.state.pitch_rad);
                }
            }
            NavInput::Mag(m) => {
                if let Some(o) = pdr.push_mag(&m)? {
                    let c = c_nb_from_euler(roll_pitch.0, roll_pitch.1, o.heading_rad);
                    let f = c * nalgebra::Vector3::from(o.field_b_ut);
                    field_n.push((o.t_s, [f.x, f.y]));
                }
            }
        }
    }
    let mid = |r: &(f64, f64, f64)| 0.5 * (r.0 + r.1);
    let rotation_at = |t_s: f64| {
        let i = rot.partition_point(|r| mid(r) <= t_s);
        match (i.checked_sub(1).map(|k| rot[k]), rot.get(i)) {
            (Some(a), Some(b)) => {
                let u = (t_s - mid(&a)) / (mid(b) - mid(&a)).max(1e-9);
                a.2 + u * (b.2 - a.2)
            }
            (Some(a), None) => a.2,
            (_, Some(b)) => b.2,
            (None, None) => 0.0, // not reached: rot is not empty
        }
    };
    let mut out = Vec::with_capacity(points.len());
    let mut corrections = Vec::with_capacity(points.len());
    for (p, pl) in points.iter().zip(&report.placements) {
        let i = field_n.partition_point(|f| f.0 < pl.t_s);
        let Some(&(t, f)) = field_n.get(i) else {
            continue;
        };
        if t != pl.t_s {
            continue;
        }
        let r = rotation_at(t);
        let (s, c) = r.sin_cos();
        let v = [c * f[0] - s * f[1], s * f[0] + c * f[1]];
        if !(v[0].is_finite() && v[1].is_finite()) {
            continue;
        }
        out.push(SurveyPoint {
            x_m: p.x_m,
            y_m: p.y_m,
            value_ut: [v[0] as f32, v[1] as f32],
        });
        corrections.push((t, r));
    }
    Ok(DirectionTrack {
        points: out,
        corrections,
    })
}

/// Grids the survey walks' direction samples ([`direction_points`]) with `grid`, the
/// per-track offsets off (they model offsets of `[m_h, m_v]`, not of a direction).
pub fn build_direction_map<T: AsRef<[SurveyPoint]>>(
    tracks: &[T],
    grid: &GridConfig,
) -> Result<MagMap, FusionError> {
    let mut grid = grid.clone();
    grid.track_offsets.enabled = false;
    Ok(build_map(tracks, &grid)?.0)
}

/// The running average of the measured and the map's horizontal field over the walked
/// interval of [`FieldHeadingConfig::interval_m`].
#[derive(Debug, Clone, Default)]
pub struct FieldHeading {
    sum_measured_ut: [f64; 2],
    sum_map_ut: [f64; 2],
    samples: usize,
    walked_m: f64,
    usable: bool,
    last_xy: Option<[f64; 2]>,
    /// Sum and count of this walk's observed heading errors ([`FieldHeadingConfig::debias_after`]).
    bias_sum_rad: f64,
    bias_n: usize,
}

impl FieldHeading {
    /// A fresh average.
    pub fn new() -> Self {
        Self {
            usable: true,
            ..Self::default()
        }
    }

    /// Starts the interval afresh (and forgets the last position).
    pub fn reset(&mut self) {
        *self = Self::new();
    }

    /// Adds the measured n-frame horizontal field `measured_ut` at the INS position
    /// `p_m`; `covered`: whether the feature map covers `p_m` too (an interval with a
    /// sample off it is not used: the two maps are of the same walks, so a position
    /// off one is off the survey). Once the interval is walked, returns the heading error of its mean
    /// vectors ([`direction_error_rad`]) when every sample was on the map, strong and
    /// slowly turning enough (less the walk's mean error under
    /// [`FieldHeadingConfig::debias_after`]), and starts the next interval.
    pub fn push(
        &mut self,
        cfg: &FieldHeadingConfig,
        map: &MagMap,
        p_m: [f64; 2],
        measured_ut: [f64; 2],
        covered: bool,
    ) -> Option<f64> {
        if let Some(q) = self.last_xy {
            self.walked_m += (p_m[0] - q[0]).hypot(p_m[1] - q[1]);
        }
        self.last_xy = Some(p_m);
        match map_direction(map, p_m[0], p_m[1]) {
            Some((v, strength, rate))
                if covered
                    && strength >= cfg.min_strength_ut
                    && rate <= cfg.max_rate_deg_m.to_radians()
                    && measured_ut.iter().all(|x| x.is_finite()) =>
            {
                for k in 0..2 {
                    self.sum_map_ut[k] += v[k];
                    self.sum_measured_ut[k] += measured_ut[k];
                }
                self.samples += 1;
            }
            _ => self.usable = false,
        }
        if self.walked_m < cfg.interval_m {
            return None;
        }
        let ratio = self.sum_measured_ut[0].hypot(self.sum_measured_ut[1])
            / self.sum_map_ut[0].hypot(self.sum_map_ut[1]);
        let strength_ok = cfg.max_strength_ratio <= 0.0
            || (ratio <= cfg.max_strength_ratio && ratio * cfg.max_strength_ratio >= 1.0);
        let raw = (self.usable && self.samples >= 3 && strength_ok)
            .then(|| direction_error_rad(self.sum_measured_ut, self.sum_map_ut))
            .flatten();
        let mut out = raw;
        if cfg.debias_after > 0 {
            if let Some(e) = raw {
                out = (self.bias_n >= cfg.debias_after)
                    .then(|| wrap_angle(e - self.bias_sum_rad / self.bias_n as f64));
                self.bias_sum_rad += e;
                self.bias_n += 1;
            }
        }
        let (last, bias_sum_rad, bias_n) = (self.last_xy, self.bias_sum_rad, self.bias_n);
        self.reset();
        self.last_xy = last;
        self.bias_sum_rad = bias_sum_rad;
        self.bias_n = bias_n;
        out
    }
}

/// Whether a heading observation implying the INS heading error `error_rad` passes the
/// gates of `cfg`, with the INS heading variance `heading_var_rad2`.
pub fn passes_gate(cfg: &FieldHeadingConfig, error_rad: f64, heading_var_rad2: f64) -> bool {
    let s2 = heading_var_rad2.max(0.0) + cfg.sigma_deg.to_radians().powi(2);
    error_rad.abs() <= cfg.max_innovation_deg.to_radians()
        && error_rad * error_rad <= cfg.gate_sigmas * cfg.gate_sigmas * s2
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_defaults_pass_and_a_bad_setting_is_refused_by_name() {
        FieldHeadingConfig::default().validate().unwrap();
        let c = FieldHeadingConfig {
            interval_m: 0.0,
            ..FieldHeadingConfig::default()
        };
        assert!(c
            .validate()
            .unwrap_err()
            .to_string()
            .contains("interval_m = 0"));
        let c = FieldHeadingConfig {
            max_innovation_deg: f64::NAN,
            ..FieldHeadingConfig::default()
        };
        let e = c.validate().unwrap_err().to_string();
        assert!(e.contains("max_innovation_deg = NaN must be"), "{e}");
    }

    #[test]
    fn direction_error_is_the_angle_from_map_to_measured() {
        for deg in [-170.0f64, -30.0, 0.0, 5.0, 90.0, 179.0] {
            let a = deg.to_radians();
            let map = [12.0 * 0.3f64.cos(), 12.0 * 0.3f64.sin()];
            let m = [30.0 * (0.3 + a).cos(), 30.0 * (0.3 + a).sin()];
            let e = direction_error_rad(m, map).unwrap();
            assert!((e - a).abs() < 1e-9, "{deg}: {e}");
        }
        assert!(direction_error_rad([0.0, 0.0], [1.0, 0.0]).is_none());
        assert!(direction_error_rad([f64::NAN, 0.0], [1.0, 0.0]).is_none());
    }

    /// A map of a field pointing along `dir(x)`, 20 µT, over 0..20 × 0..4 m.
    fn field_map(dir: impl Fn(f64) -> f64) -> MagMap {
        let mut pts = Vec::new();
        for i in 0..=200 {
            for j in 0..=8 {
                let (x, y) = (i as f64 * 0.1, j as f64 * 0.5);
                let d = dir(x);
                pts.push(SurveyPoint {
                    x_m: x,
                    y_m: y,
                    value_ut: [(20.0 * d.cos()) as f32, (20.0 * d.sin()) as f32],
                });
            }
        }
        build_direction_map(&[pts], &GridConfig::default()).unwrap()
    }

    #[test]
    fn field_heading_averages_over_the_interval_and_keeps_to_the_gates() {
        let cfg = FieldHeadingConfig {
            sigma_deg: 5.0,
            ..FieldHeadingConfig::default()
        };
        // A uniform field 0.4 rad from east; the INS 0.1 rad off: measured 0.5 rad.
        let map = field_map(|_| 0.4);
        let mut fh = FieldHeading::new();
        let meas = [20.0 * 0.5f64.cos(), 20.0 * 0.5f64.sin()];
        let mut got = Vec::new();
        for k in 0..60 {
            if let Some(e) = fh.push(&cfg, &map, [2.0 + 0.05 * k as f64, 2.0], meas, true) {
                got.push(e);
            }
        }
        // 2.95 m walked: two complete 1 m intervals (20 samples each).
        assert_eq!(got.len(), 2, "{got:?}");
        for e in &got {
            assert!((e - 0.1).abs() < 1e-4, "{e}");
        }
        // Leaving the map (covered to 21.5 m: 1.5 m of extrapolation): nothing.
        let mut fh = FieldHeading::new();
        let n = (0..40)
            .filter_map(|k| fh.push(&cfg, &map, [20.8 + 0.05 * k as f64, 2.0], meas, true))
            .count();
        assert_eq!(n, 0);
        // A direction turning at 1 rad/m (57°/m) is over the 20°/m limit.
        let turning = field_map(|x| x);
        let mut fh = FieldHeading::new();
        let n = (0..60)
            .filter_map(|k| fh.push(&cfg, &turning, [2.0 + 0.05 * k as f64, 2.0], meas, true))
            .count();
        assert_eq!(n, 0);
        // Off the feature map's cover: nothing.
        let mut fh = FieldHeading::new();
        let n = (0..60)
            .filter_map(|k| fh.push(&cfg, &map, [2.0 + 0.05 * k as f64, 2.0], meas, false))
            .count();
        assert_eq!(n, 0);
        // A measured field 1.5x the map's (a tilt error, a disturbance): nothing.
        let mut fh = FieldHeading::new();
        let strong = [1.5 * meas[0], 1.5 * meas[1]];
        let n = (0..60)
            .filter_map(|k| fh.push(&cfg, &map, [2.0 + 0.05 * k as f64, 2.0], strong, true))
            .count();
        assert_eq!(n, 0);
        // Debiased: nothing before 2 observations, then the change from their mean.
        let debias = FieldHeadingConfig {
            debias_after: 2,
            ..cfg
        };
        let mut fh = FieldHeading::new();
        let mut got = Vec::new();
        for k in 0..100 {
            let a = if k < 70 { 0.5 } else { 0.7 };
            let m = [20.0 * f64::cos(a), 20.0 * f64::sin(a)];
            if let Some(e) = fh.push(&debias, &map, [2.0 + 0.05 * k as f64, 2.0], m, true) {
                got.push(e);
            }
        }
        // Four 1 m intervals: the first two make the bias (0.1 rad), the third is 0 after
        // it, the fourth has the 0.2 rad turn of the measured field from sample 70 on.
        assert_eq!(got.len(), 2, "{got:?}");
        assert!(got[0].abs() < 1e-4, "{got:?}");
        assert!(got[1] > 0.1, "{got:?}");
        // Gates: 3 σ of sqrt(P + σ²) and the absolute cap.
        let s = (0.05f64.powi(2) + 5f64.to_radians().powi(2)).sqrt();
        assert!(passes_gate(&cfg, 2.9 * s, 0.05f64.powi(2)));
        assert!(!passes_gate(&cfg, -3.1 * s, 0.05f64.powi(2)));
        assert!(!passes_gate(&cfg, 0.6, 1.0));
        assert!(passes_gate(&cfg, 0.5, 1.0));
    }
}

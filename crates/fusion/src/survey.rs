//! Survey walks to map samples: the offline training phase (section 2.3.1).
//!
//! A surveyor walks between marked waypoints (landmarks) and marks the instant each one is
//! passed. Every magnetometer sample gets
//! - its feature `[m_h, m_v]` from the INS attitude at that instant (eq. 10, via the
//!   [`ins_pdr::Pdr`] run over the survey log), and
//! - its position by interpolation between the two marks around it:
//!   [`Interpolation::Time`] is the paper's eq. 11 (constant walking speed between
//!   marks); [`Interpolation::Distance`] uses the fraction of the PDR-measured walked
//!   distance instead, which follows a surveyor who slows down, stops or turns between
//!   marks (the INS's own drift does not matter here: only the fraction of the
//!   distance walked between two marks, a few seconds apart, is used).
//!
//! Two consecutive marks at the same place mean the surveyor stood there (samples kept at
//! that place) or made an unmarked detour (the PDR walked more than
//! [`SurveyConfig::detour_min_m`]: samples dropped, their position is unknown). A segment
//! whose implied speed is implausible is dropped too. Samples before the first and after
//! the last mark are dropped.
//!
//! (`shared/docs/architecture.md` puts waypoint interpolation in `sensor-log`; it lives here
//! because it needs the PDR, and `sensor-log` only reads files.)

use ins_pdr::{ImuSample, MagSample, Pdr, PdrConfig, PdrInit};
use mag_map::SurveyPoint;
use serde::{Deserialize, Serialize};

use crate::metrics::TrackPoint;
use crate::{merge_inputs, FusionError, NavInput};

/// How survey sample positions are interpolated between two marks.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Interpolation {
    /// Linear in time (eq. 11).
    Time,
    /// Linear in the PDR-measured walked distance.
    Distance,
}

/// Settings of the survey pipeline.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SurveyConfig {
    /// Position interpolation between marks. Default: by distance (chosen by
    /// measurement; see docs/results.md).
    pub interpolation: Interpolation,
    /// Two marks closer than this are "the same place", metres. Default 0.3.
    pub same_place_m: f64,
    /// Between two marks at the same place, a PDR walk longer than this is an unmarked
    /// detour, metres. Default 1.5.
    pub detour_min_m: f64,
    /// A segment whose mark-to-mark speed exceeds this is a bad mark, m/s. Default 3.0.
    pub max_speed_m_s: f64,
    /// Under [`Interpolation::Distance`], a segment whose PDR distance differs from the
    /// straight mark-to-mark distance by more than this factor (either way) falls back to
    /// time interpolation. Default 2.0.
    pub max_distance_ratio: f64,
    /// Under [`Interpolation::Distance`], the share `w` (0..=1) of a sample's position
    /// between its two marks taken from the PDR-walked distance; the rest is from time
    /// (eq. 11): `frac = w · frac_distance + (1 − w) · frac_time`. Default 1 (distance
    /// alone). Measured in `docs/results.md` ("Survey interpolation between time and
    /// distance"): 0.45-0.6 gain 0.1-0.3 m Σ over the 14 cv folds, within 1-1.5
    /// standard errors and the best of a sweep of 8 values, so the default stays 1.
    pub distance_share: f64,
}

impl Default for SurveyConfig {
    fn default() -> Self {
        Self {
            interpolation: Interpolation::Distance,
            same_place_m: 0.3,
            detour_min_m: 1.5,
            max_speed_m_s: 3.0,
            max_distance_ratio: 2.0,
            distance_share: 1.0,
        }
    }
}

/// What happened to a survey walk's samples.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct SurveyReport {
    /// Magnetometer samples with a feature.
    pub samples: usize,
    /// Samples placed on the map.
    pub placed: usize,
    /// Samples before the first or after the last mark.
    pub outside_marks: usize,
    /// Samples dropped inside unmarked detours.
    pub in_detours: usize,
    /// Samples dropped in segments with implausible speed.
    pub bad_segments: usize,
    /// Segments that fell back from distance to time interpolation.
    pub distance_fallbacks: usize,
    /// Segments where the surveyor stood at one place.
    pub standing_segments: usize,
}

/// Why a survey walk cannot be used at all.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum SurveySkip {
    /// Fewer than two marks.
    TooFewMarks(usize),
    /// Mark times go backwards at this index.
    TimeBackwards(usize),
    /// The PDR never aligned (too few IMU samples).
    NoAttitude,
}

impl std::fmt::Display for SurveySkip {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            SurveySkip::TooFewMarks(n) => write!(f, "{n} waypoint(s); at least 2 needed"),
            SurveySkip::TimeBackwards(i) => {
                write!(f, "waypoint {i} is earlier than the one before")
            }
            SurveySkip::NoAttitude => write!(f, "too few IMU samples to align the INS"),
        }
    }
}

/// A feature with the PDR's state at one magnetometer sample.
#[derive(Debug, Clone, Copy)]
struct FeatureSample {
    t_s: f64,
    feature_ut: [f32; 2],
    /// PDR travelled horizontal distance at this instant, metres.
    distance_m: f64,
}

/// Map samples of one survey walk, or why the walk was skipped.
pub fn survey_points(
    imu: &[ImuSample],
    mag: &[MagSample],
    marks: &[TrackPoint],
    pdr_config: &PdrConfig,
    config: &SurveyConfig,
) -> Result<Result<(Vec<SurveyPoint>, SurveyReport), SurveySkip>, FusionError> {
    if marks.len() < 2 {
        return Ok(Err(SurveySkip::TooFewMarks(marks.len())));
    }
    if let Some(i) = marks.windows(2).position(|w| !(w[1].t_s >= w[0].t_s)) {
        return Ok(Err(SurveySkip::TimeBackwards(i + 1)));
    }
    let features = features_along(imu, mag, marks, pdr_config)?;
    if features.is_empty() {
        return Ok(Err(SurveySkip::NoAttitude));
    }
    let mut report = SurveyReport {
        samples: features.len(),
        ..SurveyReport::default()
    };
    let mut out = Vec::with_capacity(features.len());
    let distance_at = |t: f64| -> f64 { interp_distance(&features, t) };
    let mut k = 0;
    // Skip samples before the first mark.
    while k < features.len() && features[k].t_s < marks[0].t_s {
        k += 1;
    }
    report.outside_marks += k;
    for w in marks.windows(2) {
        let (a, b) = (w[0], w[1]);
        let start = k;
        while k < features.len() && features[k].t_s <= b.t_s {
            k += 1;
        }
        let seg = &features[start..k];
        if seg.is_empty() {
            continue;
        }
        let dt = b.t_s - a.t_s;
        let chord = (b.x_m - a.x_m).hypot(b.y_m - a.y_m);
        let (da, db) = (distance_at(a.t_s), distance_at(b.t_s));
        let walked = db - da;
        if chord < config.same_place_m {
            if walked > config.detour_min_m {
                report.in_detours += seg.len();
            } else {
                report.standing_segments += 1;
                out.extend(seg.iter().map(|f| SurveyPoint {
                    x_m: a.x_m,
                    y_m: a.y_m,
                    value_ut: f.feature_ut,
                }));
                report.placed += seg.len();
            }
            continue;
        }
        if !(dt > 0.0) || chord / dt > config.max_speed_m_s {
            report.bad_segments += seg.len();
            continue;
        }
        let use_distance = match config.interpolation {
            Interpolation::Time => false,
            Interpolation::Distance => {
                let ratio = walked / chord;
                let ok = ratio.is_finite()
                    && ratio <= config.max_distance_ratio
                    && ratio >= 1.0 / config.max_distance_ratio;
                if !ok {
                    report.distance_fallbacks += 1;
                }
                ok
            }
        };
        for f in seg {
            let frac = segment_fraction(
                (f.t_s - a.t_s) / dt,
                use_distance.then(|| (f.distance_m - da) / walked),
                config.distance_share,
            );
            out.push(SurveyPoint {
                x_m: a.x_m + frac * (b.x_m - a.x_m),
                y_m: a.y_m + frac * (b.y_m - a.y_m),
                value_ut: f.feature_ut,
            });
        }
        report.placed += seg.len();
    }
    report.outside_marks += features.len() - k;
    Ok(Ok((out, report)))
}

/// Where a sample lies between its two marks, 0 at the first and 1 at the second:
/// `frac_time` from time (eq. 11), `frac_distance` from the PDR-walked distance (when
/// distance interpolation applies to the segment), mixed by
/// [`SurveyConfig::distance_share`], clamped to the segment.
fn segment_fraction(frac_time: f64, frac_distance: Option<f64>, distance_share: f64) -> f64 {
    match frac_distance {
        Some(fd) => distance_share * fd + (1.0 - distance_share) * frac_time,
        None => frac_time,
    }
    .clamp(0.0, 1.0)
}

/// The start of a survey walk's PDR: at the first mark, heading towards the first mark
/// elsewhere (only attitude and walked distance matter to the survey); `None` without
/// marks.
pub fn survey_start(marks: &[TrackPoint]) -> Option<PdrInit> {
    let first = marks.first()?;
    let heading = marks
        .iter()
        .find(|m| (m.x_m - first.x_m).hypot(m.y_m - first.y_m) > 0.5)
        .map_or(0.0, |m| (m.y_m - first.y_m).atan2(m.x_m - first.x_m));
    Some(PdrInit {
        pos_n_m: [first.x_m, first.y_m, 0.0],
        heading_rad: heading,
        roll_pitch_rad: None,
    })
}

/// Runs a PDR over the survey walk and returns the feature and walked distance at every
/// magnetometer sample once aligned.
fn features_along(
    imu: &[ImuSample],
    mag: &[MagSample],
    marks: &[TrackPoint],
    pdr_config: &PdrConfig,
) -> Result<Vec<FeatureSample>, FusionError> {
    let Some(init) = survey_start(marks) else {
        return Ok(Vec::new());
    };
    let mut pdr = Pdr::new(pdr_config.clone(), init)?;
    let mut out = Vec::with_capacity(mag.len());
    let mut last_pos: Option<[f64; 2]> = None;
    let mut distance = 0.0;
    for input in merge_inputs(imu, mag) {
        match input {
            NavInput::Imu(s) => {
                if let Some(o) = pdr.push_imu(&s)? {
                    let p = [o.state.pos_n_m[0], o.state.pos_n_m[1]];
                    if let Some(q) = last_pos {
                        distance += (p[0] - q[0]).hypot(p[1] - q[1]);
                    }
                    last_pos = Some(p);
                }
            }
            NavInput::Mag(m) => {
                if let Some(o) = pdr.push_mag(&m)? {
                    if o.feature_ut.iter().all(|v| v.is_finite()) {
                        out.push(FeatureSample {
                            t_s: o.t_s,
                            feature_ut: [o.feature_ut[0] as f32, o.feature_ut[1] as f32],
                            distance_m: distance,
                        });
                    }
                }
            }
        }
    }
    Ok(out)
}

/// Walked distance at `t_s`, linear between the feature samples around it.
fn interp_distance(f: &[FeatureSample], t_s: f64) -> f64 {
    let i = f.partition_point(|s| s.t_s <= t_s);
    match (i.checked_sub(1).and_then(|k| f.get(k)), f.get(i)) {
        (Some(a), Some(b)) if b.t_s > a.t_s => {
            a.distance_m + (t_s - a.t_s) / (b.t_s - a.t_s) * (b.distance_m - a.distance_m)
        }
        (Some(a), _) => a.distance_m,
        (None, Some(b)) => b.distance_m,
        (None, None) => 0.0,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn segment_fraction_mixes_time_and_distance() {
        // A walker who stopped for the first half of the time: distance says 0.2, time 0.6.
        assert_eq!(segment_fraction(0.6, Some(0.2), 1.0), 0.2);
        assert_eq!(segment_fraction(0.6, Some(0.2), 0.0), 0.6);
        assert!((segment_fraction(0.6, Some(0.2), 0.5) - 0.4).abs() < 1e-12);
        // Without distance (time interpolation, or a fallback segment) time alone.
        assert_eq!(segment_fraction(0.6, None, 0.5), 0.6);
        assert_eq!(segment_fraction(1.3, Some(1.1), 0.5), 1.0);
    }
}

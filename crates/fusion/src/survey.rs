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
//!   distance walked between two marks, a few seconds apart, is used);
//!   [`Interpolation::Track`] follows the PDR's own horizontal track between the marks,
//!   mapped onto them by the 2-D similarity (rotation, uniform scale, translation) that
//!   sends its positions at the two mark instants onto the two marks, so a surveyor who
//!   rounds a corner or weaves between two marks stays on a curve, not on the chord
//!   (over a few seconds the INS's shape error is small; the marks fix where it is).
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
use crate::{check_settings, merged_inputs, non_negative, FusionError, NavInput};

/// How survey sample positions are interpolated between two marks.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Interpolation {
    /// Linear in time (eq. 11).
    Time,
    /// Linear in the PDR-measured walked distance.
    Distance,
    /// Along the PDR's horizontal track, mapped onto the two marks by a 2-D similarity
    /// (rotation + uniform scale + translation); segments where that is not plausible
    /// ([`SurveyConfig::track_min_m`], [`SurveyConfig::max_distance_ratio`],
    /// [`SurveyConfig::track_max_off_chord`]) use the [`Interpolation::Distance`] rules.
    /// Not the default: on the 14 `xtask cv` folds (session 7's defaults otherwise) the
    /// MM/INS mean goes ILC F1 5.34 → 6.35 m, F2 4.62 → 6.24, IPIN 1.95 → 1.94 (the PDR's
    /// shape between two ILC marks is less right than the chord; docs/results.md, "Survey
    /// positions along the PDR track").
    Track,
}

/// What measures the walked distance whose fraction places a sample between two marks
/// under [`Interpolation::Distance`] (and the distance rules of [`Interpolation::Track`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum DistanceSource {
    /// The length of the PDR's horizontal path (every epoch's position increment, the
    /// body's sway and the INS's noise included). The default.
    #[default]
    Path,
    /// The count of the PDR's accepted steps (a surveyor keeps the length of the step
    /// better than the speed or the PDR's per-step length), each step spread over the
    /// time before its acceleration peak (its interval, at most
    /// [`STEP_SPREAD_MAX_S`]).
    Steps,
    /// The sum of the accepted steps' Weinberg lengths, spread as [`DistanceSource::Steps`].
    StepLengths,
}

/// [`DistanceSource::Steps`]: a step's share of the distance is spread over at most this
/// long before its acceleration peak, seconds (a first step, or one after a stand, does
/// not spread over the stand).
pub const STEP_SPREAD_MAX_S: f64 = 0.7;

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
    /// time interpolation. Under [`Interpolation::Track`], a segment whose PDR
    /// displacement (start to end) differs from the mark-to-mark distance by more than
    /// this factor falls back to the distance rules. Default 2.0.
    pub max_distance_ratio: f64,
    /// Under [`Interpolation::Distance`], the share `w` (0..=1) of a sample's position
    /// between its two marks taken from the PDR-walked distance; the rest is from time
    /// (eq. 11): `frac = w · frac_distance + (1 − w) · frac_time`. Default 1 (distance
    /// alone). Measured in `docs/results.md` ("Survey interpolation between time and
    /// distance"): 0.45-0.6 gain 0.1-0.3 m Σ over the 14 cv folds, within 1-1.5
    /// standard errors and the best of a sweep of 8 values, so the default stays 1.
    pub distance_share: f64,
    /// What the distance of [`Interpolation::Distance`] is measured by: `"path"` (the
    /// default: the PDR's path length), `"steps"` (the count of accepted steps) or
    /// `"step_lengths"` (their Weinberg lengths). The plausibility checks
    /// ([`SurveyConfig::max_distance_ratio`], [`SurveyConfig::detour_min_m`]) keep the path
    /// length. Measured in docs/results.md (`### An error budget of the IPIN folds
    /// (session 18, branch ipin18)`); off (`"path"`) by default.
    pub distance_source: DistanceSource,
    /// Under [`Interpolation::Track`], a segment whose PDR displacement between the two
    /// mark instants is shorter than this falls back to the distance rules (the track's
    /// direction is not known), metres. Default 0.5.
    pub track_min_m: f64,
    /// Under [`Interpolation::Track`], the share `w` (0..=1) of a sample's position taken
    /// from the mapped PDR track; the rest is the straight-line position of the distance
    /// rules: `p = w · p_track + (1 − w) · p_line`. Default 1 (the track alone).
    pub track_share: f64,
    /// Under [`Interpolation::Track`], a segment whose mapped track strays further from
    /// the line through the two marks (sideways only: an overshoot along it does not
    /// count) than this share of the chord's length falls back to the distance rules (a
    /// turn inside the segment more likely means a mistimed mark than a real detour).
    /// Default 1.
    pub track_max_off_chord: f64,
    /// Co-registration of the survey walks against each other's map after placement
    /// ([`crate::coreg`]); off by default.
    pub coregistration: crate::coreg::CoregConfig,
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
            distance_source: DistanceSource::Path,
            track_min_m: 0.5,
            track_share: 1.0,
            track_max_off_chord: 1.0,
            coregistration: crate::coreg::CoregConfig::default(),
        }
    }
}

impl SurveyConfig {
    /// Checks every number against its range: lengths, shares and the speed finite and
    /// not negative (the speed positive), shares at most 1, `max_distance_ratio` at
    /// least 1 (a factor either way), and the co-registration's lengths and thresholds
    /// finite (its prior and correlation lengths positive). The pipeline calls it when a
    /// configuration file is read, so that a bad value fails before any log is.
    pub fn validate(&self) -> Result<(), FusionError> {
        let c = &self.coregistration;
        check_settings(
            &[
                ("same_place_m", self.same_place_m),
                ("detour_min_m", self.detour_min_m),
                ("track_min_m", self.track_min_m),
                ("track_max_off_chord", self.track_max_off_chord),
                ("coregistration.max_shift_m", c.max_shift_m),
                ("coregistration.max_shift_chord", c.max_shift_chord),
                ("coregistration.step_m", c.step_m),
                ("coregistration.min_covered", c.min_covered),
                ("coregistration.min_explained", c.min_explained),
            ],
            non_negative,
            "a finite number, at least 0",
        )?;
        check_settings(
            &[
                ("distance_share", self.distance_share),
                ("track_share", self.track_share),
            ],
            |v| (0.0..=1.0).contains(&v),
            "a share from 0 to 1",
        )?;
        check_settings(
            &[
                ("max_speed_m_s", self.max_speed_m_s),
                ("coregistration.prior_sigma_m", c.prior_sigma_m),
                ("coregistration.correlation_m", c.correlation_m),
            ],
            |v| v.is_finite() && v > 0.0,
            "a finite number above 0",
        )?;
        check_settings(
            &[("max_distance_ratio", self.max_distance_ratio)],
            |v| v.is_finite() && v >= 1.0,
            "a finite factor of at least 1",
        )?;
        check_settings(
            &[("coregistration.min_gain", c.min_gain)],
            f64::is_finite,
            "a finite number",
        )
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
    /// Segments that fell back from track to the distance rules.
    pub track_fallbacks: usize,
    /// Segments where the surveyor stood at one place.
    pub standing_segments: usize,
    /// The PDR track's shape on every interpolated segment (whatever the interpolation),
    /// a diagnostic of how far the track strays from the marks' chord.
    pub segments: Vec<SegmentShape>,
    /// Where each placed sample lies between its two marks, in the order of the placed
    /// samples (what [`crate::coreg`] needs to move them along or across the chord).
    pub placements: Vec<SamplePlacement>,
}

/// How one placed survey sample was placed: its instant, the two marks of its segment
/// and its fraction between them.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct SamplePlacement {
    /// Sample time, s.
    pub t_s: f64,
    /// Index of the segment's first mark in the walk's marks.
    pub segment: usize,
    /// The segment's first mark, map metres.
    pub from_m: [f64; 2],
    /// The segment's second mark, map metres (equal to `from_m` where the surveyor stood).
    pub to_m: [f64; 2],
    /// The sample's fraction between the marks, 0..=1 (time or distance, as placed; 0
    /// where the surveyor stood). With [`Interpolation::Track`] the sample lies on the
    /// turned PDR track, not at this fraction of the chord.
    pub frac: f64,
}

/// The PDR track against the marks on one interpolated segment (two marks at different
/// places, plausible speed).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct SegmentShape {
    /// Time of the first mark, s.
    pub t_s: f64,
    /// Duration, s.
    pub duration_s: f64,
    /// Mark-to-mark distance, metres.
    pub chord_m: f64,
    /// PDR displacement between the two mark instants, metres.
    pub pdr_displacement_m: f64,
    /// PDR walked distance between the two mark instants, metres.
    pub pdr_walked_m: f64,
    /// Rotation taking the PDR displacement onto the marks' direction, rad (−π..π).
    pub rotation_rad: f64,
    /// Largest distance of the PDR track, mapped onto the marks by the similarity of
    /// [`Interpolation::Track`] (whether or not it is plausible), from the line through
    /// the two marks, metres; 0 without a PDR displacement.
    pub max_off_chord_m: f64,
    /// Largest distance between that mapped track and the straight-line placement of the
    /// same samples (the distance rules under [`Interpolation::Distance`] and
    /// [`Interpolation::Track`], time under [`Interpolation::Time`]), metres; 0 without a
    /// PDR displacement.
    pub max_track_vs_distance_m: f64,
    /// Whether [`Interpolation::Track`] would use the mapped track here (scale,
    /// [`SurveyConfig::track_min_m`], [`SurveyConfig::track_max_off_chord`]).
    pub track_plausible: bool,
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
            SurveySkip::TooFewMarks(n) => write!(
                f,
                "{n} ground-truth mark(s) (waypoints or landmarks); at least 2 needed"
            ),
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
    /// The distance of [`SurveyConfig::distance_source`] at this instant (metres, or
    /// steps): `distance_m` for [`DistanceSource::Path`].
    progress: f64,
    /// PDR horizontal position at this instant (ENU x, y), metres.
    pos_m: [f64; 2],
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
    let features = features_along(imu, mag, marks, pdr_config, config.distance_source)?;
    if features.is_empty() {
        return Ok(Err(SurveySkip::NoAttitude));
    }
    Ok(Ok(place_samples(&features, marks, config)))
}

/// A check of the interpolation against marks it did not see: for every interior mark
/// `i` of a usable walk, the samples between marks `i − 1` and `i + 1` are placed as
/// [`survey_points`] would place them without mark `i` (same rules and fallbacks), and
/// the placed sample nearest in time to mark `i` is compared with it. Returns, per such
/// mark, its index and the distance in metres; marks whose leave-one-out segment places
/// no sample (same place, implausible speed) are left out; an unusable walk gives none.
pub fn held_out_mark_errors(
    imu: &[ImuSample],
    mag: &[MagSample],
    marks: &[TrackPoint],
    pdr_config: &PdrConfig,
    config: &SurveyConfig,
) -> Result<Vec<(usize, f64)>, FusionError> {
    if marks.len() < 3 || marks.windows(2).any(|w| !(w[1].t_s >= w[0].t_s)) {
        return Ok(Vec::new());
    }
    let features = features_along(imu, mag, marks, pdr_config, config.distance_source)?;
    Ok(held_out_errors(&features, marks, config))
}

/// [`held_out_mark_errors`] on the PDR's feature samples (marks: at least three, in time
/// order).
fn held_out_errors(
    features: &[FeatureSample],
    marks: &[TrackPoint],
    config: &SurveyConfig,
) -> Vec<(usize, f64)> {
    let mut out = Vec::new();
    for i in 1..marks.len().saturating_sub(1) {
        let (a, m, b) = (marks[i - 1], marks[i], marks[i + 1]);
        if (b.x_m - a.x_m).hypot(b.y_m - a.y_m) < config.same_place_m {
            continue;
        }
        let lo = features.partition_point(|f| f.t_s < a.t_s);
        let hi = features.partition_point(|f| f.t_s <= b.t_s);
        // One sample either side so the PDR state at the two mark instants interpolates
        // as in the full walk.
        let seg = &features[lo.saturating_sub(1)..(hi + 1).min(features.len())];
        let placed_times: Vec<f64> = seg
            .iter()
            .filter(|f| f.t_s >= a.t_s && f.t_s <= b.t_s)
            .map(|f| f.t_s)
            .collect();
        let (points, _) = place_samples(seg, &[a, b], config);
        if points.len() != placed_times.len() {
            continue; // standing, detour or implausible speed: nothing placed
        }
        let nearest = placed_times
            .iter()
            .enumerate()
            .min_by(|x, y| (x.1 - m.t_s).abs().total_cmp(&(y.1 - m.t_s).abs()))
            .map(|(k, _)| k);
        if let Some(k) = nearest {
            let p = points[k];
            out.push((i, (p.x_m - m.x_m).hypot(p.y_m - m.y_m)));
        }
    }
    out
}

/// Positions of the feature samples between the marks (valid marks: at least two, in
/// time order).
fn place_samples(
    features: &[FeatureSample],
    marks: &[TrackPoint],
    config: &SurveyConfig,
) -> (Vec<SurveyPoint>, SurveyReport) {
    let mut report = SurveyReport {
        samples: features.len(),
        ..SurveyReport::default()
    };
    let mut out = Vec::with_capacity(features.len());
    let mut k = 0;
    // Skip samples before the first mark.
    while k < features.len() && features[k].t_s < marks[0].t_s {
        k += 1;
    }
    report.outside_marks += k;
    for (segment, w) in marks.windows(2).enumerate() {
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
        let ((da, ga, pa), (db, gb, pb)) = (track_at(features, a.t_s), track_at(features, b.t_s));
        let walked = db - da;
        let progressed = gb - ga;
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
                report
                    .placements
                    .extend(seg.iter().map(|f| SamplePlacement {
                        t_s: f.t_s,
                        segment,
                        from_m: [a.x_m, a.y_m],
                        to_m: [a.x_m, a.y_m],
                        frac: 0.0,
                    }));
                report.placed += seg.len();
            }
            continue;
        }
        if !(dt > 0.0) || chord / dt > config.max_speed_m_s {
            report.bad_segments += seg.len();
            continue;
        }
        let similarity = Similarity::onto(pa, pb, [a.x_m, a.y_m], [b.x_m, b.y_m]);
        let (ux, uy) = ((b.x_m - a.x_m) / chord, (b.y_m - a.y_m) / chord);
        // Largest distance of the mapped track from the line through the marks.
        let max_off_chord_m = similarity.map_or(0.0, |s| {
            seg.iter()
                .map(|f| {
                    let p = s.apply(f.pos_m);
                    ((p[0] - a.x_m) * uy - (p[1] - a.y_m) * ux).abs()
                })
                .fold(0.0, f64::max)
        });
        let plausible = similarity.is_some_and(|s| s.plausible(config))
            && max_off_chord_m <= config.track_max_off_chord * chord;
        let track = match config.interpolation {
            Interpolation::Track => {
                if !plausible {
                    report.track_fallbacks += 1;
                }
                similarity.filter(|_| plausible)
            }
            Interpolation::Time | Interpolation::Distance => None,
        };
        let mut shape = SegmentShape {
            t_s: a.t_s,
            duration_s: dt,
            chord_m: chord,
            pdr_displacement_m: (pb[0] - pa[0]).hypot(pb[1] - pa[1]),
            pdr_walked_m: walked,
            rotation_rad: similarity.map_or(0.0, |s| s.k[1].atan2(s.k[0])),
            track_plausible: plausible,
            max_off_chord_m,
            ..SegmentShape::default()
        };
        let track_share = config.track_share.clamp(0.0, 1.0);
        // The straight-line position is needed unless the track alone places the samples.
        let line_used = track.is_none() || track_share < 1.0;
        let use_distance = match config.interpolation {
            Interpolation::Time => false,
            Interpolation::Distance | Interpolation::Track => {
                let ok =
                    ratio_plausible(walked, chord, config.max_distance_ratio) && progressed > 0.0;
                if !ok && line_used {
                    report.distance_fallbacks += 1;
                }
                ok
            }
        };
        for f in seg {
            let frac = segment_fraction(
                (f.t_s - a.t_s) / dt,
                use_distance.then(|| (f.progress - ga) / progressed),
                config.distance_share,
            );
            let line = [
                a.x_m + frac * (b.x_m - a.x_m),
                a.y_m + frac * (b.y_m - a.y_m),
            ];
            if let Some(s) = &similarity {
                let p = s.apply(f.pos_m);
                shape.max_track_vs_distance_m = shape
                    .max_track_vs_distance_m
                    .max((p[0] - line[0]).hypot(p[1] - line[1]));
            }
            let [x_m, y_m] = match &track {
                Some(s) => {
                    let p = s.apply(f.pos_m);
                    [
                        track_share * p[0] + (1.0 - track_share) * line[0],
                        track_share * p[1] + (1.0 - track_share) * line[1],
                    ]
                }
                None => line,
            };
            out.push(SurveyPoint {
                x_m,
                y_m,
                value_ut: f.feature_ut,
            });
            report.placements.push(SamplePlacement {
                t_s: f.t_s,
                segment,
                from_m: [a.x_m, a.y_m],
                to_m: [b.x_m, b.y_m],
                frac,
            });
        }
        report.placed += seg.len();
        report.segments.push(shape);
    }
    report.outside_marks += features.len() - k;
    (out, report)
}

/// Whether a PDR length and the mark-to-mark distance agree within `max_ratio` (either
/// way).
fn ratio_plausible(pdr_m: f64, chord_m: f64, max_ratio: f64) -> bool {
    let ratio = pdr_m / chord_m;
    ratio.is_finite() && ratio <= max_ratio && ratio >= 1.0 / max_ratio
}

/// The 2-D similarity `z ↦ a + k · (z − p)` (complex numbers: `k` rotates and scales) that
/// sends the PDR positions `p`, `q` at two mark instants onto the marks `a`, `b`.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Similarity {
    p: [f64; 2],
    a: [f64; 2],
    /// `k = (b − a) / (q − p)`, real and imaginary parts.
    k: [f64; 2],
    /// `|b − a|`, metres.
    chord_m: f64,
}

impl Similarity {
    /// Whether the similarity is plausible for a segment: the PDR displacement `q − p` is
    /// at least [`SurveyConfig::track_min_m`] and its length agrees with `|b − a|` within
    /// [`SurveyConfig::max_distance_ratio`].
    fn plausible(&self, config: &SurveyConfig) -> bool {
        let scale = self.k[0].hypot(self.k[1]);
        let d_len = self.chord_m / scale;
        d_len >= config.track_min_m
            && ratio_plausible(d_len, self.chord_m, config.max_distance_ratio)
    }

    /// The similarity for one segment; `None` when the PDR did not move (`q = p`).
    fn onto(p: [f64; 2], q: [f64; 2], a: [f64; 2], b: [f64; 2]) -> Option<Self> {
        let d = [q[0] - p[0], q[1] - p[1]];
        let e = [b[0] - a[0], b[1] - a[1]];
        let d2 = d[0] * d[0] + d[1] * d[1];
        if !(d2 > 0.0) || !d2.is_finite() {
            return None;
        }
        let k = [
            (e[0] * d[0] + e[1] * d[1]) / d2,
            (e[1] * d[0] - e[0] * d[1]) / d2,
        ];
        Some(Self {
            p,
            a,
            k,
            chord_m: e[0].hypot(e[1]),
        })
    }

    /// The image of a PDR position.
    fn apply(&self, z: [f64; 2]) -> [f64; 2] {
        let (zx, zy) = (z[0] - self.p[0], z[1] - self.p[1]);
        [
            self.a[0] + self.k[0] * zx - self.k[1] * zy,
            self.a[1] + self.k[1] * zx + self.k[0] * zy,
        ]
    }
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

/// The step velocity update's noise seen on one survey walk: a PDR under `pdr_config`
/// (the test walks' closed loop's settings) from [`survey_start`] over the whole log,
/// started as a test walk is (axis votes held until the first mark, a pose reset
/// there), with the
/// adaptive step sigmas' samples collected and no update changed
/// ([`ins_pdr::Pdr::step_sigma_ratio_sums`]: `step_sigma_adapt_strides` 1, both limits
/// `[1, 1]`), returning their sums and counts per axis (forward, lateral). With
/// `mark_sigma_m` > 0 every mark is a position fix of that sigma at the first IMU
/// sample at or after it (as the closed loop's matches aid a test walk); 0 leaves the
/// PDR unaided. A walk without marks gives zeros.
pub fn step_noise_ratio_sums(
    imu: &[ImuSample],
    mag: &[MagSample],
    marks: &[TrackPoint],
    pdr_config: &PdrConfig,
    mark_sigma_m: f64,
) -> Result<([f64; 2], [u64; 2]), FusionError> {
    let Some(init) = survey_start(marks) else {
        return Ok(([0.0; 2], [0; 2]));
    };
    let mut cfg = pdr_config.clone();
    cfg.step_sigma_adapt_strides = 1.0;
    cfg.step_sigma_adapt_limits = [1.0, 1.0];
    cfg.step_sigma_adapt_lateral_limits = [1.0, 1.0];
    let mut pdr = Pdr::new(cfg, init)?;
    // Started as the navigator starts a test walk (`crate::run_on`): no walking-axis
    // votes before the start, and there a pose reset (which re-levels the attitude).
    pdr.hold_axis_votes();
    let mut started = false;
    let var = mark_sigma_m * mark_sigma_m;
    let mut next_mark = 0;
    for input in merged_inputs(imu, mag) {
        if !started && input.t_s() >= marks[0].t_s {
            pdr.reset_pose(init.pos_n_m, init.heading_rad)?;
            started = true;
        }
        match input {
            NavInput::Imu(s) => {
                pdr.push_imu(&s)?;
                while next_mark < marks.len() && marks[next_mark].t_s <= s.t_s {
                    let m = marks[next_mark];
                    next_mark += 1;
                    if var > 0.0 && pdr.pose().is_some() {
                        pdr.update_position_2d([m.x_m, m.y_m], [[var, 0.0], [0.0, var]])?;
                    }
                }
            }
            NavInput::Mag(m) => {
                pdr.push_mag(&m)?;
            }
        }
    }
    Ok(pdr.step_sigma_ratio_sums())
}

/// Runs a PDR over the survey walk and returns the feature and walked distance at every
/// magnetometer sample once aligned.
fn features_along(
    imu: &[ImuSample],
    mag: &[MagSample],
    marks: &[TrackPoint],
    pdr_config: &PdrConfig,
    source: DistanceSource,
) -> Result<Vec<FeatureSample>, FusionError> {
    let Some(init) = survey_start(marks) else {
        return Ok(Vec::new());
    };
    // The survey takes positions from its marks and only attitude and distance from the
    // PDR: the upright frame and the axis turn, which are about the walking direction,
    // are not for it (and switching the survey phones moves the maps: IPIN
    // `rotate-x-30deg`, whose test phones (about 20-25° pitch) hardly reach 45°, 1.65 →
    // 1.66-1.89 m MM/INS at 45°, docs/results.md `### A phone held upright`).
    let mut cfg = pdr_config.clone();
    cfg.upright_frame_pitch_deg = None;
    cfg.axis_turn = false;
    let mut pdr = Pdr::new(cfg, init)?;
    let mut out = Vec::with_capacity(mag.len());
    let mut last_pos: Option<[f64; 2]> = None;
    let mut distance = 0.0;
    // Accepted steps: (time of the peak, what it adds to the distance of `source`).
    let mut steps: Vec<(f64, f64)> = Vec::new();
    for input in merged_inputs(imu, mag) {
        match input {
            NavInput::Imu(s) => {
                if let Some(o) = pdr.push_imu(&s)? {
                    if let Some(st) = o.step {
                        let add = match source {
                            DistanceSource::StepLengths => st.length_m,
                            _ => 1.0,
                        };
                        steps.push((st.t_s, add));
                    }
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
                            progress: distance,
                            pos_m: [o.pos_n_m[0], o.pos_n_m[1]],
                        });
                    }
                }
            }
        }
    }
    if source != DistanceSource::Path {
        set_step_progress(&mut out, &steps);
    }
    Ok(out)
}

/// [`DistanceSource::Steps`] / [`DistanceSource::StepLengths`]: each sample's `progress`
/// from the accepted steps (time-ordered `(peak time, amount)`), each step's amount
/// spread linearly over the time before its peak (its interval since the previous step,
/// at most [`STEP_SPREAD_MAX_S`]).
fn set_step_progress(samples: &mut [FeatureSample], steps: &[(f64, f64)]) {
    let mut j = 0; // steps[..j] have their peak at or before the sample
    let mut done = 0.0; // their summed amounts
    for f in samples.iter_mut() {
        while j < steps.len() && steps[j].0 <= f.t_s {
            done += steps[j].1;
            j += 1;
        }
        let mut p = done;
        if let Some(&(t_next, add)) = steps.get(j) {
            let prev = if j > 0 {
                steps[j - 1].0
            } else {
                f64::NEG_INFINITY
            };
            let spread = (t_next - prev).min(STEP_SPREAD_MAX_S);
            if spread > 0.0 {
                p += add * ((f.t_s - (t_next - spread)) / spread).clamp(0.0, 1.0);
            }
        }
        f.progress = p;
    }
}

/// Walked distance, [`FeatureSample::progress`] and horizontal PDR position at `t_s`,
/// linear between the feature samples around it.
fn track_at(f: &[FeatureSample], t_s: f64) -> (f64, f64, [f64; 2]) {
    let i = f.partition_point(|s| s.t_s <= t_s);
    match (i.checked_sub(1).and_then(|k| f.get(k)), f.get(i)) {
        (Some(a), Some(b)) if b.t_s > a.t_s => {
            let u = (t_s - a.t_s) / (b.t_s - a.t_s);
            (
                a.distance_m + u * (b.distance_m - a.distance_m),
                a.progress + u * (b.progress - a.progress),
                [
                    a.pos_m[0] + u * (b.pos_m[0] - a.pos_m[0]),
                    a.pos_m[1] + u * (b.pos_m[1] - a.pos_m[1]),
                ],
            )
        }
        (Some(a), _) => (a.distance_m, a.progress, a.pos_m),
        (None, Some(b)) => (b.distance_m, b.progress, b.pos_m),
        (None, None) => (0.0, 0.0, [0.0; 2]),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// [`FeatureSample::progress`] at `t_s` ([`track_at`]).
    fn progress_at(f: &[FeatureSample], t_s: f64) -> f64 {
        track_at(f, t_s).1
    }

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

    /// A mark at time `t_s`.
    fn mark(t_s: f64, [x_m, y_m]: [f64; 2]) -> TrackPoint {
        TrackPoint { t_s, x_m, y_m }
    }

    /// The PDR's view of a walk: the true positions `truth(t)` seen through a rotation by
    /// 0.3 rad, a scale of 1.15 and a shift (a PDR whose heading, step length and start
    /// are off), sampled at 50 Hz over `[0, t_end_s]`, with the walked distance summed
    /// along the PDR positions. The feature carries the sample index.
    fn pdr_view(truth: impl Fn(f64) -> [f64; 2], t_end_s: f64) -> Vec<FeatureSample> {
        let (c, s, scale) = (0.3f64.cos(), 0.3f64.sin(), 1.15);
        let n = (t_end_s * 50.0).round() as usize;
        let mut out: Vec<FeatureSample> = Vec::with_capacity(n + 1);
        for i in 0..=n {
            let t_s = i as f64 / 50.0;
            let [x, y] = truth(t_s);
            let pos_m = [
                7.0 + scale * (c * x - s * y),
                -4.0 + scale * (s * x + c * y),
            ];
            let distance_m = out.last().map_or(0.0, |q| {
                q.distance_m + (pos_m[0] - q.pos_m[0]).hypot(pos_m[1] - q.pos_m[1])
            });
            out.push(FeatureSample {
                t_s,
                feature_ut: [i as f32, 0.0],
                distance_m,
                progress: distance_m,
                pos_m,
            });
        }
        out
    }

    fn config(interpolation: Interpolation) -> SurveyConfig {
        SurveyConfig {
            interpolation,
            ..SurveyConfig::default()
        }
    }

    /// Largest distance between placed samples and the truth at their instants.
    fn max_error_m(
        points: &[SurveyPoint],
        f: &[FeatureSample],
        truth: impl Fn(f64) -> [f64; 2],
    ) -> f64 {
        points
            .iter()
            .map(|p| {
                let [x, y] = truth(f[p.value_ut[0] as usize].t_s);
                (p.x_m - x).hypot(p.y_m - y)
            })
            .fold(0.0, f64::max)
    }

    /// A walker rounding a corner on a quarter circle of radius 4 m in 6 s, slowing down
    /// on the way (angle ∝ t²).
    fn arc(t_s: f64) -> [f64; 2] {
        let phi = std::f64::consts::FRAC_PI_2 * (t_s / 6.0).powi(2);
        [4.0 * phi.sin(), 4.0 * (1.0 - phi.cos())]
    }

    #[test]
    fn track_recovers_a_curved_segment_and_distance_does_not() {
        let f = pdr_view(arc, 6.0);
        let marks = [mark(0.0, arc(0.0)), mark(6.0, arc(6.0))];
        let (track, report) = place_samples(&f, &marks, &config(Interpolation::Track));
        assert_eq!(track.len(), f.len());
        assert_eq!(report.track_fallbacks, 0);
        // The diagnostic sees the 0.3 rad PDR rotation and the arc's 1.17 m bulge.
        let shape = report.segments[0];
        assert!((shape.rotation_rad + 0.3).abs() < 1e-9, "{shape:?}");
        assert!((shape.max_off_chord_m - 4.0 * (1.0 - 0.5f64.sqrt())).abs() < 0.01);
        assert!(shape.track_plausible);
        let e_track = max_error_m(&track, &f, arc);
        assert!(e_track < 1e-9, "track error {e_track} m");
        let (line, _) = place_samples(&f, &marks, &config(Interpolation::Distance));
        let e_line = max_error_m(&line, &f, arc);
        // The chord is 4 (1 - cos 45°) = 1.17 m from the arc's middle.
        assert!(e_line > 1.0, "distance error {e_line} m");
        // Half and half: halfway between the two placements.
        let half = SurveyConfig {
            track_share: 0.5,
            ..config(Interpolation::Track)
        };
        let (mixed, _) = place_samples(&f, &marks, &half);
        for ((m, t), l) in mixed.iter().zip(&track).zip(&line) {
            assert!((m.x_m - 0.5 * (t.x_m + l.x_m)).abs() < 1e-9);
            assert!((m.y_m - 0.5 * (t.y_m + l.y_m)).abs() < 1e-9);
        }
    }

    #[test]
    fn a_mark_left_out_on_the_arc_is_found_by_track_not_by_distance() {
        let f = pdr_view(arc, 6.0);
        let marks = [
            mark(0.0, arc(0.0)),
            mark(3.0, arc(3.0)),
            mark(6.0, arc(6.0)),
        ];
        let track = held_out_errors(&f, &marks, &config(Interpolation::Track));
        let line = held_out_errors(&f, &marks, &config(Interpolation::Distance));
        assert_eq!(track.len(), 1);
        assert_eq!(track[0].0, 1);
        assert!(track[0].1 < 1e-9, "{track:?}");
        assert!(line[0].1 > 0.5, "{line:?}");
    }

    /// A walker on a straight line at 1 m/s for 10 s with steps of 0.5 m every 0.5 s,
    /// whose PDR sways sideways (0.3 m at 2 Hz) in the second half only: the PDR's path
    /// is longer there, the step count is not.
    #[test]
    fn step_count_places_a_held_out_mark_the_swaying_path_misplaces() {
        let line = |t_s: f64| [t_s, 0.0];
        let mut f = pdr_view(line, 10.0);
        for k in 1..f.len() {
            let t = f[k].t_s;
            if t > 5.0 {
                f[k].pos_m[1] += 0.3 * (2.0 * std::f64::consts::TAU * t).sin();
            }
            let d = (f[k].pos_m[0] - f[k - 1].pos_m[0]).hypot(f[k].pos_m[1] - f[k - 1].pos_m[1]);
            f[k].distance_m = f[k - 1].distance_m + d;
            f[k].progress = f[k].distance_m;
        }
        let marks = [
            mark(0.0, line(0.0)),
            mark(5.0, line(5.0)),
            mark(10.0, line(10.0)),
        ];
        let path = held_out_errors(&f, &marks, &config(Interpolation::Distance));
        assert_eq!(path.len(), 1);
        assert!(path[0].1 > 0.5, "{path:?}");
        let steps: Vec<(f64, f64)> = (0..=20).map(|k| (k as f64 * 0.5, 1.0)).collect();
        set_step_progress(&mut f, &steps);
        let by_steps = SurveyConfig {
            distance_source: DistanceSource::Steps,
            ..config(Interpolation::Distance)
        };
        let counted = held_out_errors(&f, &marks, &by_steps);
        assert_eq!(counted.len(), 1);
        assert!(counted[0].1 < 0.05, "{counted:?}");
        // A step's share is spread over its interval before the peak, at most 0.7 s.
        assert!((progress_at(&f, 0.25) - 1.5).abs() < 1e-9);
        assert!((progress_at(&f, 5.0) - 11.0).abs() < 1e-9);
        let mut g = pdr_view(line, 4.0);
        set_step_progress(&mut g, &[(3.0, 1.0)]);
        assert_eq!(progress_at(&g, 2.0), 0.0);
        assert!((progress_at(&g, 2.65) - 0.5).abs() < 1e-9);
        assert_eq!(progress_at(&g, 3.5), 1.0);
    }

    #[test]
    fn held_out_errors_without_an_interior_mark_are_empty() {
        let f = pdr_view(arc, 6.0);
        let marks = [mark(0.0, arc(0.0)), mark(6.0, arc(6.0))];
        for n in 0..=2 {
            assert!(held_out_errors(&f, &marks[..n], &config(Interpolation::Track)).is_empty());
        }
    }

    #[test]
    fn track_on_a_straight_segment_is_distance_interpolation() {
        // 6 m north-east in 5 s, standing still in the middle second.
        let straight = |t_s: f64| {
            let s_m = if t_s < 2.0 {
                1.5 * t_s
            } else if t_s < 3.0 {
                3.0
            } else {
                3.0 + 1.5 * (t_s - 3.0)
            };
            [s_m * 0.6, s_m * 0.8]
        };
        let f = pdr_view(straight, 5.0);
        let marks = [mark(0.0, straight(0.0)), mark(5.0, straight(5.0))];
        let (track, _) = place_samples(&f, &marks, &config(Interpolation::Track));
        let (line, _) = place_samples(&f, &marks, &config(Interpolation::Distance));
        assert_eq!(track.len(), line.len());
        for (t, l) in track.iter().zip(&line) {
            assert!((t.x_m - l.x_m).abs() < 1e-9 && (t.y_m - l.y_m).abs() < 1e-9);
        }
        // Both are exact here; time interpolation is not (the stand).
        assert!(max_error_m(&track, &f, straight) < 1e-9);
        let (time, _) = place_samples(&f, &marks, &config(Interpolation::Time));
        assert!(max_error_m(&time, &f, straight) > 0.5);
    }

    #[test]
    fn implausible_tracks_fall_back_to_the_distance_rules() {
        let f = pdr_view(arc, 6.0);
        let track_cfg = config(Interpolation::Track);
        // Marks 14 m apart, 2.15x the PDR displacement (scale beyond 2): distance rules.
        let far = [mark(0.0, [0.0, 0.0]), mark(6.0, [14.0, 0.0])];
        // The PDR displacement between t = 0 and 1 s is 0.20 m, under 0.5 m: distance
        // rules, even with any scale allowed.
        let short = [mark(0.0, [0.0, 0.0]), mark(1.0, [1.0, 0.0])];
        let any_scale = |interpolation| SurveyConfig {
            max_distance_ratio: 1e3,
            ..config(interpolation)
        };
        for (marks, track_cfg, line_cfg) in [
            (&far[..], track_cfg.clone(), config(Interpolation::Distance)),
            (
                &short[..],
                any_scale(Interpolation::Track),
                any_scale(Interpolation::Distance),
            ),
        ] {
            let (track, report) = place_samples(&f, marks, &track_cfg);
            let (line, _) = place_samples(&f, marks, &line_cfg);
            assert_eq!(report.track_fallbacks, 1);
            assert!(!track.is_empty());
            assert_eq!(track, line);
        }
        // Allowed, the short one is mapped (5x scale).
        let (short_track, report) = place_samples(
            &f,
            &short,
            &SurveyConfig {
                track_min_m: 0.1,
                ..any_scale(Interpolation::Track)
            },
        );
        assert_eq!(report.track_fallbacks, 0);
        assert!(short_track.iter().any(|p| p.y_m.abs() > 1e-3));
        // The arc bulges 0.21 chords off its chord: over a cap of 0.2 it is not mapped.
        let arc_marks = [mark(0.0, arc(0.0)), mark(6.0, arc(6.0))];
        for (cap, fallbacks) in [(0.2, 1), (0.22, 0)] {
            let capped = SurveyConfig {
                track_max_off_chord: cap,
                ..config(Interpolation::Track)
            };
            let (_, report) = place_samples(&f, &arc_marks, &capped);
            assert_eq!(report.track_fallbacks, fallbacks, "cap {cap}");
        }
        // Standing at a mark and an unmarked detour are handled as before.
        let stand = [
            mark(0.0, [1.0, 1.0]),
            mark(0.3, [1.0, 1.0]),
            mark(6.0, arc(6.0)),
        ];
        let detour = [mark(0.0, [1.0, 1.0]), mark(6.0, [1.0, 1.0])];
        for marks in [&stand[..], &detour[..]] {
            let (track, report_track) = place_samples(&f, marks, &track_cfg);
            let (line, report_line) = place_samples(&f, marks, &config(Interpolation::Distance));
            assert_eq!(
                report_track.standing_segments,
                report_line.standing_segments
            );
            assert_eq!(report_track.in_detours, report_line.in_detours);
            let n_stand = f.iter().filter(|s| s.t_s <= 0.3).count();
            assert_eq!(
                track[..n_stand.min(track.len())],
                line[..n_stand.min(line.len())]
            );
        }
    }

    #[test]
    fn placements_follow_the_placed_samples() {
        // Walk along x, stand, then walk along y; samples before the first mark; a
        // detour (same mark, a long walk) that places nothing.
        let truth = |t: f64| {
            if t < 4.0 {
                [t, 0.0]
            } else if t < 6.0 {
                [4.0, 0.0]
            } else if t < 10.0 {
                [4.0, t - 6.0]
            } else {
                [
                    4.0 + 2.0 * (std::f64::consts::PI * (t - 10.0) / 4.0).sin(),
                    4.0,
                ]
            }
        };
        let f = pdr_view(truth, 14.0);
        let marks = [
            mark(0.5, truth(0.5)),
            mark(4.0, truth(4.0)),
            mark(6.0, truth(6.0)),
            mark(10.0, truth(10.0)),
            mark(14.0, truth(14.0)),
        ];
        for interpolation in [
            Interpolation::Time,
            Interpolation::Distance,
            Interpolation::Track,
        ] {
            let cfg = config(interpolation);
            let (points, report) = place_samples(&f, &marks, &cfg);
            assert_eq!(report.standing_segments, 1);
            assert!(report.in_detours > 0 && report.outside_marks > 0);
            assert_eq!(report.placements.len(), points.len());
            assert_eq!(points.len(), report.placed);
            for (p, pl) in points.iter().zip(&report.placements) {
                // The sample's own instant and its segment's marks.
                assert_eq!(f[p.value_ut[0] as usize].t_s, pl.t_s);
                let (a, b) = (marks[pl.segment], marks[pl.segment + 1]);
                assert!(a.t_s <= pl.t_s && pl.t_s <= b.t_s, "{pl:?}");
                assert_eq!((pl.from_m, pl.to_m), ([a.x_m, a.y_m], [b.x_m, b.y_m]));
                assert!((0.0..=1.0).contains(&pl.frac));
                if pl.segment == 1 {
                    assert_eq!(pl.frac, 0.0);
                }
                if interpolation != Interpolation::Track {
                    // On the chord at the recorded fraction.
                    let x = pl.from_m[0] + pl.frac * (pl.to_m[0] - pl.from_m[0]);
                    let y = pl.from_m[1] + pl.frac * (pl.to_m[1] - pl.from_m[1]);
                    assert!((p.x_m - x).hypot(p.y_m - y) < 1e-9, "{p:?} {pl:?}");
                }
            }
            assert!(report.placements.iter().all(|pl| pl.segment < 3));
        }
    }
}

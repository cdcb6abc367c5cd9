//! The magnetic field sequence (MFS, eq. 12): INS positions and features resampled every
//! 0.1 m of travelled distance, in a fixed-capacity sliding window.
//!
//! The paper interpolates the feature between the two samples that bracket each 0.1 m
//! mark. A magnetometer at 50-100 Hz carried at walking speed gives 4-8 samples per
//! 0.1 m, so that throws most of them away and leaves each point with the full
//! per-sample noise. [`FeatureFilter::BinMean`] (the default, by measurement in
//! docs/results.md, `## mm-gn`) instead averages the feature over the 0.1 m of path
//! around each mark, which keeps the point at the mark and uses every sample.

use serde::{Deserialize, Serialize};

use crate::MmError;

/// How the feature of a resampled point is formed from the magnetometer samples around
/// its distance mark.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FeatureFilter {
    /// The paper's: the feature at the mark, interpolated linearly in distance between
    /// the two bracketing samples. Samples between marks are not used.
    Interpolate,
    /// A box filter over distance (anti-aliasing before the resampling): the mean of
    /// the feature, taken as piecewise linear in distance between samples, over the
    /// `spacing_m` of path centred on the mark. Every sample contributes, weighted by
    /// the distance it covers; with `n` evenly spaced samples per spacing the noise
    /// variance of a point drops to about `1 / n` of a sample's. Position, time and
    /// covariance stay those at the exact mark. Each point is ready half a spacing of
    /// travel after its mark; the first point of a window (distance 0) has nothing
    /// before it and keeps the first sample's feature.
    #[default]
    BinMean,
}

/// Settings of a [`Sequence`]. Defaults are the paper's 0.1 m resampling, 7 m window and
/// a match every 1 m, with the feature averaged over each 0.1 m ([`FeatureFilter::BinMean`];
/// the paper's interpolation is [`FeatureFilter::Interpolate`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SequenceConfig {
    /// Distance between resampled points along the travelled path, metres (default 0.1).
    pub spacing_m: f64,
    /// Travelled distance from the oldest to the newest point of a full window, metres
    /// (default 7.0, the paper's sequence length). The window holds
    /// `round(window_length_m / spacing_m) + 1` points.
    pub window_length_m: f64,
    /// Once the window is full, signal a trigger every this many metres (default 1.0).
    pub trigger_every_m: f64,
    /// A single step between two consecutive samples longer than this (metres) is taken
    /// as a discontinuity of the INS track (a reset or an external correction that the
    /// caller did not report with [`Sequence::shift`]): the window is cleared and restarts
    /// at the new sample (default 2.0 m, far beyond a walking step between two
    /// magnetometer samples).
    pub max_step_m: f64,
    /// How each point's feature is formed from the samples (default
    /// [`FeatureFilter::BinMean`]).
    pub feature_filter: FeatureFilter,
}

impl Default for SequenceConfig {
    fn default() -> Self {
        Self {
            spacing_m: 0.1,
            window_length_m: 7.0,
            trigger_every_m: 1.0,
            max_step_m: 2.0,
            feature_filter: FeatureFilter::BinMean,
        }
    }
}

impl SequenceConfig {
    /// Check ranges; returns the window capacity in points and the trigger period in
    /// points.
    fn validate(&self) -> Result<(usize, usize), MmError> {
        let positive = |v: f64| v.is_finite() && v > 0.0;
        if !positive(self.spacing_m) {
            return Err(MmError::InvalidConfig(format!(
                "spacing_m must be positive, got {}",
                self.spacing_m
            )));
        }
        if !positive(self.window_length_m) || self.window_length_m < self.spacing_m {
            return Err(MmError::InvalidConfig(format!(
                "window_length_m must be at least spacing_m, got {}",
                self.window_length_m
            )));
        }
        if !positive(self.trigger_every_m) {
            return Err(MmError::InvalidConfig(format!(
                "trigger_every_m must be positive, got {}",
                self.trigger_every_m
            )));
        }
        if !(self.max_step_m > 0.0) {
            return Err(MmError::InvalidConfig(format!(
                "max_step_m must be positive, got {}",
                self.max_step_m
            )));
        }
        let intervals = (self.window_length_m / self.spacing_m).round();
        if intervals > 1.0e6 {
            return Err(MmError::InvalidConfig(
                "window_length_m / spacing_m exceeds one million points".to_string(),
            ));
        }
        let capacity = intervals as usize + 1;
        let trigger = ((self.trigger_every_m / self.spacing_m).round() as usize).max(1);
        Ok((capacity, trigger))
    }
}

/// One resampled point of a sequence.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SeqPoint {
    /// Time the INS reached this point, seconds (interpolated by distance between the two
    /// bracketing samples).
    pub t_s: f64,
    /// INS position `[x, y]` in the map frame, metres (`P_k`).
    pub position_m: [f64; 2],
    /// Feature `[m_h, m_v]`, µT (`M_k`): interpolated at the mark or averaged over the
    /// spacing around it (see [`FeatureFilter`]).
    pub feature_ut: [f64; 2],
    /// INS horizontal position covariance at this point, m² (`[[xx, xy], [xy, yy]]`), when
    /// the caller supplied it with [`Sequence::push_with_covariance`].
    pub position_cov_m2: Option<[[f64; 2]; 2]>,
}

/// The last raw sample, kept to interpolate the next resampled point.
#[derive(Debug, Clone, Copy)]
struct RawSample {
    t_s: f64,
    position_m: [f64; 2],
    feature_ut: [f64; 2],
    cov: Option<[[f64; 2]; 2]>,
    /// Travelled distance at this sample since the window (re)started, metres.
    distance_m: f64,
}

/// [`FeatureFilter::BinMean`]: the running integral of the feature over the bin of the
/// next point, `[(k - 1/2) spacing, (k + 1/2) spacing]` for point `k`.
#[derive(Debug, Clone, Copy)]
struct Bin {
    /// Integral of the feature over the part of the bin travelled so far, µT·m.
    integral_ut_m: [f64; 2],
    /// Length of that part, metres.
    length_m: f64,
    /// The point at the bin's mark (feature interpolated there) once the track has
    /// passed the mark.
    pending: Option<SeqPoint>,
}

impl Bin {
    const EMPTY: Self = Self {
        integral_ut_m: [0.0; 2],
        length_m: 0.0,
        pending: None,
    };
}

/// A streaming magnetic field sequence builder (the paper's MFS, eq. 12).
///
/// Feed it every magnetometer sample with the INS position of that instant. It keeps
/// points every [`SequenceConfig::spacing_m`] of *travelled distance* (position and time
/// interpolated linearly in distance between the two bracketing samples, the feature
/// averaged over the spacing around the mark or interpolated, see [`FeatureFilter`]), so
/// standing still adds nothing. Storage is a ring buffer allocated once in
/// [`Sequence::new`]; pushing never allocates.
///
/// [`Sequence::push`] returns `true` when a match should run: the first time the window is
/// full, then every [`SequenceConfig::trigger_every_m`].
///
/// A sequence made with [`Sequence::with_history`] keeps a longer track than its window
/// ([`Sequence::history_iter`]); the window ([`Sequence::iter`], [`Sequence::len`],
/// [`Sequence::get`], ...) and the trigger are those of its configuration all the same.
#[derive(Debug, Clone)]
pub struct Sequence {
    config: SequenceConfig,
    /// The ring of the history (the window when there is none).
    points: Vec<SeqPoint>,
    /// Points of a full window (at most `points.len()`).
    window: usize,
    /// Index of the oldest point in `points`.
    head: usize,
    /// Points held in the ring (the history), at most `points.len()`.
    len: usize,
    trigger_period: usize,
    /// Points added since the last trigger (or since the window filled).
    since_trigger: usize,
    triggered_once: bool,
    last: Option<RawSample>,
    /// Index of the next resampled point since the window (re)started; its travelled
    /// distance is `next_index * spacing_m` (no accumulated rounding).
    next_index: u64,
    /// [`FeatureFilter::BinMean`]: the bin of point `next_index`.
    bin: Bin,
}

impl Sequence {
    /// An empty sequence; fails on an invalid configuration.
    pub fn new(config: SequenceConfig) -> Result<Self, MmError> {
        Self::with_history(config, config.window_length_m)
    }

    /// An empty sequence that also keeps the last `history_length_m` of travelled
    /// distance ([`Sequence::history_iter`]; at least the window). Fails on an invalid
    /// configuration or a history that is not finite.
    pub fn with_history(config: SequenceConfig, history_length_m: f64) -> Result<Self, MmError> {
        let (window, trigger_period) = config.validate()?;
        if !history_length_m.is_finite() {
            return Err(MmError::InvalidConfig(format!(
                "history length must be finite, got {history_length_m}"
            )));
        }
        let long = SequenceConfig {
            window_length_m: history_length_m.max(config.window_length_m),
            ..config
        };
        let (capacity, _) = long.validate()?;
        let empty = SeqPoint {
            t_s: 0.0,
            position_m: [0.0; 2],
            feature_ut: [0.0; 2],
            position_cov_m2: None,
        };
        Ok(Self {
            config,
            points: vec![empty; capacity],
            window,
            head: 0,
            len: 0,
            trigger_period,
            since_trigger: 0,
            triggered_once: false,
            last: None,
            next_index: 0,
            bin: Bin::EMPTY,
        })
    }

    /// The configuration this sequence was built with.
    pub fn config(&self) -> &SequenceConfig {
        &self.config
    }

    /// Number of points a full window holds.
    pub fn capacity(&self) -> usize {
        self.window
    }

    /// Number of points in the window now.
    pub fn len(&self) -> usize {
        self.len.min(self.window)
    }

    /// Whether no point is held.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Whether the window holds its full length.
    pub fn is_full(&self) -> bool {
        self.len >= self.window
    }

    /// Point `k` of the window, counted from the oldest (0) to the newest (`len() - 1`).
    pub fn get(&self, k: usize) -> Option<&SeqPoint> {
        let n = self.len();
        if k < n {
            Some(&self.points[(self.head + (self.len - n) + k) % self.points.len()])
        } else {
            None
        }
    }

    /// Number of points a full history holds ([`Sequence::with_history`]; the window's
    /// without one).
    pub fn history_capacity(&self) -> usize {
        self.points.len()
    }

    /// Number of points in the history now.
    pub fn history_len(&self) -> usize {
        self.len
    }

    /// Whether the history holds its full length.
    pub fn history_is_full(&self) -> bool {
        self.len == self.points.len()
    }

    /// The history's points from the oldest to the newest (the window's last).
    pub fn history_iter(&self) -> impl ExactSizeIterator<Item = &SeqPoint> + '_ {
        (0..self.len).map(move |k| &self.points[(self.head + k) % self.points.len()])
    }

    /// The newest point.
    pub fn newest(&self) -> Option<&SeqPoint> {
        self.len().checked_sub(1).and_then(|k| self.get(k))
    }

    /// The oldest point.
    pub fn oldest(&self) -> Option<&SeqPoint> {
        self.get(0)
    }

    /// The window's points from the oldest to the newest.
    pub fn iter(&self) -> impl ExactSizeIterator<Item = &SeqPoint> + '_ {
        let skip = self.len - self.len();
        (skip..self.len).map(move |k| &self.points[(self.head + k) % self.points.len()])
    }

    /// Time from the oldest to the newest point, seconds (0 when fewer than two points).
    /// The INS drift accumulated over this span bounds how far the shape can be trusted.
    pub fn time_span_s(&self) -> f64 {
        match (self.oldest(), self.newest()) {
            (Some(a), Some(b)) => b.t_s - a.t_s,
            _ => 0.0,
        }
    }

    /// Forget every point and the last raw sample.
    pub fn clear(&mut self) {
        self.head = 0;
        self.len = 0;
        self.since_trigger = 0;
        self.triggered_once = false;
        self.last = None;
        self.next_index = 0;
        self.bin = Bin::EMPTY;
    }

    /// Move every stored point (and the last raw sample) by `delta_m`: call this when the
    /// INS position is corrected by an external update, so that the shape of the window
    /// stays continuous with the corrected track.
    pub fn shift(&mut self, delta_m: [f64; 2]) {
        if !(delta_m[0].is_finite() && delta_m[1].is_finite()) {
            return;
        }
        for p in self.points.iter_mut() {
            p.position_m[0] += delta_m[0];
            p.position_m[1] += delta_m[1];
        }
        if let Some(raw) = self.last.as_mut() {
            raw.position_m[0] += delta_m[0];
            raw.position_m[1] += delta_m[1];
        }
        if let Some(p) = self.bin.pending.as_mut() {
            p.position_m[0] += delta_m[0];
            p.position_m[1] += delta_m[1];
        }
    }

    /// Turn every stored point by `angle_rad` about `centre_m`, then move it by
    /// `shift_m`: keeps the sequence on the track after an external correction of both
    /// position and heading (see [`Sequence::shift`]).
    pub fn transform(&mut self, centre_m: [f64; 2], angle_rad: f64, shift_m: [f64; 2]) {
        let all = [centre_m[0], centre_m[1], angle_rad, shift_m[0], shift_m[1]];
        if !all.iter().all(|v| v.is_finite()) {
            return;
        }
        let (s, c) = angle_rad.sin_cos();
        let apply = |p: [f64; 2]| {
            let (rx, ry) = (p[0] - centre_m[0], p[1] - centre_m[1]);
            [
                centre_m[0] + c * rx - s * ry + shift_m[0],
                centre_m[1] + s * rx + c * ry + shift_m[1],
            ]
        };
        for p in self.points.iter_mut() {
            p.position_m = apply(p.position_m);
        }
        if let Some(raw) = self.last.as_mut() {
            raw.position_m = apply(raw.position_m);
        }
        if let Some(p) = self.bin.pending.as_mut() {
            p.position_m = apply(p.position_m);
        }
    }

    /// Add one magnetometer sample: time `t_s`, INS position `position_m` at that instant,
    /// feature `[m_h, m_v]` in µT. Returns `Ok(true)` when a match should run now.
    ///
    /// Non-finite values and times earlier than the previous sample are refused with an
    /// `Err` and leave the sequence unchanged.
    pub fn push(
        &mut self,
        t_s: f64,
        position_m: [f64; 2],
        feature_ut: [f64; 2],
    ) -> Result<bool, MmError> {
        self.push_inner(t_s, position_m, feature_ut, None)
    }

    /// As [`Sequence::push`], with the INS horizontal position covariance (m²) at that
    /// instant, interpolated onto the resampled points like the feature.
    pub fn push_with_covariance(
        &mut self,
        t_s: f64,
        position_m: [f64; 2],
        feature_ut: [f64; 2],
        position_cov_m2: [[f64; 2]; 2],
    ) -> Result<bool, MmError> {
        if !position_cov_m2.iter().flatten().all(|v| v.is_finite()) {
            return Err(MmError::NonFiniteInput("position covariance"));
        }
        self.push_inner(t_s, position_m, feature_ut, Some(position_cov_m2))
    }

    fn push_inner(
        &mut self,
        t_s: f64,
        position_m: [f64; 2],
        feature_ut: [f64; 2],
        cov: Option<[[f64; 2]; 2]>,
    ) -> Result<bool, MmError> {
        if !t_s.is_finite() {
            return Err(MmError::NonFiniteInput("time"));
        }
        if !(position_m[0].is_finite() && position_m[1].is_finite()) {
            return Err(MmError::NonFiniteInput("position"));
        }
        if !(feature_ut[0].is_finite() && feature_ut[1].is_finite()) {
            return Err(MmError::NonFiniteInput("feature"));
        }
        let Some(prev) = self.last else {
            self.start_at(t_s, position_m, feature_ut, cov);
            return Ok(false);
        };
        if t_s < prev.t_s {
            return Err(MmError::TimeWentBackwards {
                t_s,
                prev_t_s: prev.t_s,
            });
        }
        let dx = position_m[0] - prev.position_m[0];
        let dy = position_m[1] - prev.position_m[1];
        // `sqrt` of the squares, not `hypot` (a libm call of ~50 instructions per sample;
        // metre-scale steps cannot overflow).
        let step_m = (dx * dx + dy * dy).sqrt();
        if step_m > self.config.max_step_m {
            self.clear();
            self.start_at(t_s, position_m, feature_ut, cov);
            return Ok(false);
        }
        let end_distance_m = prev.distance_m + step_m;
        // Standing still (step 0) adds nothing to either filter.
        let trigger = if !(step_m > 0.0) {
            false
        } else {
            let seg = Segment {
                prev: &prev,
                t_s,
                position_m,
                feature_ut,
                cov,
                step_m,
            };
            match self.config.feature_filter {
                FeatureFilter::Interpolate => self.interpolate_segment(&seg),
                FeatureFilter::BinMean => self.bin_mean_segment(&seg),
            }
        };
        // Standing still (step 0) only refreshes the bracketing sample: the next point is
        // then interpolated from the latest stationary sample, not an old one.
        self.last = Some(RawSample {
            t_s,
            position_m,
            feature_ut,
            cov,
            distance_m: end_distance_m,
        });
        Ok(trigger)
    }

    /// Resample the segment from `seg.prev` to the new sample at the paper's points:
    /// every point whose travelled distance falls in `(prev.distance_m, end]`, feature
    /// interpolated at the mark.
    fn interpolate_segment(&mut self, seg: &Segment<'_>) -> bool {
        let spacing_m = self.config.spacing_m;
        let end_distance_m = seg.prev.distance_m + seg.step_m;
        let mut trigger = false;
        while self.next_index as f64 * spacing_m <= end_distance_m + DISTANCE_EPS_M {
            let point = seg.point_at(self.next_index as f64 * spacing_m);
            trigger |= self.add_point(point);
            self.next_index += 1;
        }
        trigger
    }

    /// [`FeatureFilter::BinMean`] over the segment from `seg.prev` to the new sample:
    /// integrate the (linear) feature into the current bin, record the bin's point when
    /// the segment passes its mark, and emit the point with the bin's mean feature when
    /// the segment reaches the bin's end (possibly several bins on a long segment).
    #[inline(always)]
    fn bin_mean_segment(&mut self, seg: &Segment<'_>) -> bool {
        let spacing_m = self.config.spacing_m;
        let end_distance_m = seg.prev.distance_m + seg.step_m;
        let mut done_m = seg.prev.distance_m;
        let mut trigger = false;
        loop {
            let mark_m = self.next_index as f64 * spacing_m;
            if self.bin.pending.is_none() && mark_m <= end_distance_m + DISTANCE_EPS_M {
                self.bin.pending = Some(seg.point_at(mark_m));
            }
            let from_m = done_m.max(mark_m - 0.5 * spacing_m);
            let bin_end_m = mark_m + 0.5 * spacing_m;
            let to_m = bin_end_m.min(end_distance_m);
            if to_m > from_m {
                // Trapezoid = exact integral of the linear feature over [from, to].
                let (fa, fb) = (seg.feature_at(from_m), seg.feature_at(to_m));
                let w = 0.5 * (to_m - from_m);
                self.bin.integral_ut_m[0] += w * (fa[0] + fb[0]);
                self.bin.integral_ut_m[1] += w * (fa[1] + fb[1]);
                self.bin.length_m += to_m - from_m;
                done_m = to_m;
            }
            if bin_end_m > end_distance_m + DISTANCE_EPS_M {
                break;
            }
            // The bin is complete (its mark lies before its end, so `pending` is set).
            if let Some(mut point) = self.bin.pending.take() {
                if self.bin.length_m > 0.0 {
                    point.feature_ut = [
                        self.bin.integral_ut_m[0] / self.bin.length_m,
                        self.bin.integral_ut_m[1] / self.bin.length_m,
                    ];
                }
                trigger |= self.add_point(point);
            }
            self.bin = Bin::EMPTY;
            self.next_index += 1;
        }
        trigger
    }

    fn start_at(
        &mut self,
        t_s: f64,
        position_m: [f64; 2],
        feature_ut: [f64; 2],
        cov: Option<[[f64; 2]; 2]>,
    ) {
        self.last = Some(RawSample {
            t_s,
            position_m,
            feature_ut,
            cov,
            distance_m: 0.0,
        });
        // The first sample is the first point (distance 0).
        let point = SeqPoint {
            t_s,
            position_m,
            feature_ut,
            position_cov_m2: cov,
        };
        let _ = self.add_point(point);
        self.next_index = 1;
        self.bin = Bin::EMPTY;
    }

    /// Append to the ring; returns whether this point fires the trigger.
    fn add_point(&mut self, point: SeqPoint) -> bool {
        let cap = self.points.len();
        if self.len < cap {
            self.points[(self.head + self.len) % cap] = point;
            self.len += 1;
        } else {
            self.points[self.head] = point;
            self.head = (self.head + 1) % cap;
        }
        if self.len < self.window {
            return false;
        }
        if !self.triggered_once {
            self.triggered_once = true;
            self.since_trigger = 0;
            return true;
        }
        self.since_trigger += 1;
        if self.since_trigger >= self.trigger_period {
            self.since_trigger = 0;
            true
        } else {
            false
        }
    }
}

/// Slack on distance comparisons, metres: a mark reached up to rounding is reached.
const DISTANCE_EPS_M: f64 = 1e-9;

/// One step of the INS track between two consecutive samples, along which position,
/// time, feature and covariance are linear in travelled distance.
struct Segment<'a> {
    prev: &'a RawSample,
    t_s: f64,
    position_m: [f64; 2],
    feature_ut: [f64; 2],
    cov: Option<[[f64; 2]; 2]>,
    /// Length of the step, metres (positive).
    step_m: f64,
}

impl Segment<'_> {
    /// Fraction of the way along the segment at travelled distance `distance_m`.
    fn fraction(&self, distance_m: f64) -> f64 {
        ((distance_m - self.prev.distance_m) / self.step_m).clamp(0.0, 1.0)
    }

    fn feature_at(&self, distance_m: f64) -> [f64; 2] {
        let a = self.fraction(distance_m);
        let (f0, f1) = (self.prev.feature_ut, self.feature_ut);
        [f0[0] + a * (f1[0] - f0[0]), f0[1] + a * (f1[1] - f0[1])]
    }

    /// The point at travelled distance `distance_m`, everything interpolated there.
    fn point_at(&self, distance_m: f64) -> SeqPoint {
        let a = self.fraction(distance_m);
        let lerp = |u: f64, v: f64| u + a * (v - u);
        let prev = self.prev;
        SeqPoint {
            t_s: lerp(prev.t_s, self.t_s),
            position_m: [
                lerp(prev.position_m[0], self.position_m[0]),
                lerp(prev.position_m[1], self.position_m[1]),
            ],
            feature_ut: self.feature_at(distance_m),
            position_cov_m2: match (prev.cov, self.cov) {
                (Some(c0), Some(c1)) => Some([
                    [lerp(c0[0][0], c1[0][0]), lerp(c0[0][1], c1[0][1])],
                    [lerp(c0[1][0], c1[1][0]), lerp(c0[1][1], c1[1][1])],
                ]),
                _ => None,
            },
        }
    }
}

//! Survey logs to a map, test logs through the navigator, metrics into a report.

use std::collections::BTreeMap;
use std::path::PathBuf;

use anyhow::{Context, Result};
use fusion::metrics::SolutionStats;
use fusion::smoother::{SmoothMode, Smoothed};
use fusion::survey::{survey_points, SurveyConfig};
use fusion::{initial_state, run_on, NavMap, NavigatorConfig, RunErrors, Trajectory};
use mag_map::file::PhoneCalibration;
use mag_map::{build_map, BuildReport, GridConfig, MagMap};
use sensor_log::{Format, ReadOptions};
use serde::{Deserialize, Serialize};

use crate::dataset::{load_walk, MagCalibrations, Walk};
use crate::progress::Progress;

/// Everything configurable about one evaluation, loadable from TOML or JSON
/// (`--config`); every field has a default.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PipelineConfig {
    /// The navigator (PDR, sequence, matcher, integration).
    pub navigator: NavigatorConfig,
    /// Gridding of the survey samples.
    pub grid: GridConfig,
    /// Survey sample positions.
    pub survey: SurveyConfig,
    /// Initial heading: from the first truth point to the first one at least this far,
    /// metres.
    pub init_baseline_m: f64,
    /// Also run the baselines (`pf`, `pdr_gait`, `grid`) on every test walk
    /// (`--baselines`). Default `false`.
    pub run_baselines: bool,
    /// Settings of the baselines.
    pub baselines: baselines::BaselinesConfig,
    /// Error added to the initial state given by the truth, for the robustness run of
    /// `shared/docs/evaluation.md` (±15° and 2 m there). Default none.
    pub init_error: InitError,
    /// Fit the Weinberg step-length constant per phone model on the survey walks (their
    /// steps against the distance between their marks, `ins_pdr::weinberg_k_from_walks`)
    /// and use it for test walks of the same model; walks of a model the survey does not
    /// have keep `navigator.pdr.step.weinberg_k`. Default off (see docs/results.md).
    pub step_k_from_survey: bool,
    /// Estimate the step velocity update's noise per phone model on the survey walks and
    /// use it, fixed, on test walks of the same model: each survey walk's PDR (unaided,
    /// under the test walks' closed-loop settings, with the survey's Weinberg K when
    /// `step_k_from_survey` is on) collects the adaptive step sigmas' samples
    /// `(ν² − H P Hᵀ) / σ²` of its stride updates without changing them
    /// (`fusion::survey::step_noise_ratio_sums`); per phone model the samples of all its
    /// survey walks are pooled, and the square root of their mean, clamped to
    /// `step_sigma_from_survey_limits` (forward) and
    /// `step_sigma_from_survey_lateral_limits` (lateral), multiplies
    /// `navigator.pdr.step_sigmas` for that model's test walks. A model with fewer than
    /// 20 counted strides ([`STEP_SIGMA_MIN_STRIDES`]), or not in the survey, keeps the
    /// configured sigmas. The report's `map.step_sigma_by_phone` gives the factors, and
    /// `magloc map build` stores them in the map file for `locate`. Default on since
    /// session 21 (docs/results.md, `### Step sigma from the survey walks` and `## Session
    /// 21 (lead)`: the real folds' Σ 9.38 → 8.79 m, their false accepts 9 → 1).
    pub step_sigma_from_survey: bool,
    /// Bounds of the survey's factor on the forward step sigma
    /// (`step_sigma_from_survey`), dimensionless (on the sigma); lower ≤ 1 ≤ upper.
    /// Default [0.5, 2].
    pub step_sigma_from_survey_limits: [f64; 2],
    /// The same bounds for the lateral step sigma; [1, 1] (the default) leaves the lateral
    /// sigma as configured.
    pub step_sigma_from_survey_lateral_limits: [f64; 2],
}

/// [`PipelineConfig::step_sigma_from_survey`]: a phone model needs at least this many
/// counted stride updates on its survey walks for its own factor.
pub const STEP_SIGMA_MIN_STRIDES: u64 = 20;

/// A deliberate error on the initial position and heading.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct InitError {
    /// Added to the initial position, metres (map frame).
    pub position_m: [f64; 2],
    /// Added to the initial heading, degrees (counter-clockwise).
    pub heading_deg: f64,
}

impl Default for PipelineConfig {
    fn default() -> Self {
        Self {
            navigator: NavigatorConfig::default(),
            grid: GridConfig::default(),
            survey: SurveyConfig::default(),
            init_baseline_m: 1.0,
            run_baselines: false,
            baselines: baselines::BaselinesConfig::default(),
            init_error: InitError::default(),
            step_k_from_survey: false,
            step_sigma_from_survey: true,
            step_sigma_from_survey_limits: [0.5, 2.0],
            step_sigma_from_survey_lateral_limits: [1.0, 1.0],
        }
    }
}

impl PipelineConfig {
    /// Checks the values before anything runs: what the run would refuse later (the
    /// INS/PDR's, the sequence's and the matcher's ranges, the navigator's own, the
    /// gridding's and the baselines'), with the section it is in, and the fields of this
    /// struct (`init_baseline_m` a positive length, `init_error` finite). A configuration
    /// the run accepts is accepted here; a run would fail on one refused, or (for
    /// `init_baseline_m` ≤ 0, whose start heading would be `atan2(0, 0)`) be nonsense.
    pub fn validate(&self) -> Result<()> {
        // `SECTION: reason`, without the inner errors' own prefixes, which the caller's
        // line already says.
        fn anyhow(section: &str, e: impl std::fmt::Display) -> anyhow::Error {
            anyhow::anyhow!("{section}: {}", setting_error_reason(&e))
        }
        if !(self.init_baseline_m.is_finite() && self.init_baseline_m > 0.0) {
            anyhow::bail!(
                "init_baseline_m = {} must be a positive length in metres",
                self.init_baseline_m
            );
        }
        for (name, [lo, hi]) in [
            (
                "step_sigma_from_survey_limits",
                self.step_sigma_from_survey_limits,
            ),
            (
                "step_sigma_from_survey_lateral_limits",
                self.step_sigma_from_survey_lateral_limits,
            ),
        ] {
            if !(lo.is_finite() && hi.is_finite() && lo > 0.0 && lo <= 1.0 && hi >= 1.0) {
                anyhow::bail!(
                    "{name} = [{lo}, {hi}] must be finite factors with 0 < lower <= 1 <= upper"
                );
            }
        }
        let e = &self.init_error;
        if !(e.position_m.iter().all(|v| v.is_finite()) && e.heading_deg.is_finite()) {
            anyhow::bail!("init_error: position_m and heading_deg must be finite numbers");
        }
        let nav = &self.navigator;
        nav.pdr.validate().map_err(|e| anyhow("navigator.pdr", e))?;
        mm_gn::Sequence::new(nav.sequence).map_err(|e| anyhow("navigator.sequence", e))?;
        mm_gn::Matcher::new(nav.matcher).map_err(|e| anyhow("navigator.matcher", e))?;
        self.grid.validate().map_err(|e| anyhow("grid", e))?;
        self.survey.validate().map_err(|e| anyhow("survey", e))?;
        self.baselines
            .pf
            .validate()
            .map_err(|e| anyhow("baselines.pf", e))?;
        self.baselines
            .grid
            .validate()
            .map_err(|e| anyhow("baselines.grid", e))?;
        self.baselines
            .gait
            .validate()
            .map_err(|e| anyhow("baselines.gait", e))?;
        // The rest of what the navigator checks when a walk starts (its matchers and
        // PDRs under the integration's settings): start one on a small map.
        let map = MagMap::from_fn(0.0, 0.0, 1.0, 4, 4, |_, _| [20.0, -40.0])
            .map_err(|e| anyhow("a map to check the navigator's settings on", e))?;
        let init = ins_pdr::PdrInit {
            pos_n_m: [1.5, 1.5, 0.0],
            heading_rad: 0.0,
            roll_pitch_rad: None,
        };
        fusion::Navigator::new(&map, nav.clone(), init).map_err(|e| anyhow("navigator", e))?;
        Ok(())
    }

    /// Reads a TOML (`.toml`) or JSON (anything else) configuration file, and checks its
    /// values ([`PipelineConfig::validate`]): a value out of range is an error naming the
    /// file and the key.
    pub fn from_path(path: &std::path::Path) -> Result<Self> {
        let config = Self::parse_path(path)?;
        config
            .validate()
            .map_err(|e| anyhow::anyhow!("{}: invalid configuration: {e}", path.display()))?;
        Ok(config)
    }

    /// Reads a TOML (`.toml`) or JSON (anything else) configuration file.
    fn parse_path(path: &std::path::Path) -> Result<Self> {
        let text = std::fs::read_to_string(path)
            .with_context(|| format!("{}: cannot read the configuration", path.display()))?;
        let is_toml = path
            .extension()
            .is_some_and(|e| e.eq_ignore_ascii_case("toml"));
        if is_toml {
            // One line, as every `magloc: error:` is: the toml crate's own Display is a
            // multi-line snippet with the offending line underlined.
            toml::from_str(&text).map_err(|e| {
                anyhow::anyhow!(
                    "{}: bad TOML configuration: {}",
                    path.display(),
                    shorten_unknown_field(&toml_error_line(&e, &text))
                )
            })
        } else if text.trim().is_empty() {
            // serde_json's "EOF while parsing a value at line 1 column 0" says less.
            anyhow::bail!(
                "{}: empty file (a JSON configuration with nothing to change is `{{}}`)",
                path.display()
            )
        } else {
            serde_json::from_str(&text).map_err(|e| {
                // A TOML file under another name is read as JSON: say so.
                let hint = if toml::from_str::<toml::Table>(&text).is_ok() {
                    " (this file reads as TOML: files not named *.toml are read as JSON)"
                } else {
                    ""
                };
                anyhow::anyhow!(
                    "{}: bad JSON configuration: {}{hint}",
                    path.display(),
                    shorten_unknown_field(&e.to_string())
                )
            })
        }
    }
}

/// `line L, column C: MESSAGE` for a TOML error in `text` (1-based, columns in
/// characters; a message over several lines joined with `; `).
fn toml_error_line(e: &toml::de::Error, text: &str) -> String {
    let message = e
        .message()
        .lines()
        .map(str::trim)
        .filter(|l| !l.is_empty())
        .collect::<Vec<_>>()
        .join("; ");
    let Some(span) = e.span() else {
        return message;
    };
    // The span is a byte offset; step back to a character boundary if need be.
    let mut start = span.start.min(text.len());
    while !text.is_char_boundary(start) {
        start -= 1;
    }
    let before = &text[..start];
    let line = before.matches('\n').count() + 1;
    let line_start = before.rfind('\n').map_or(0, |i| i + 1);
    let column = before[line_start..].chars().count() + 1;
    format!("line {line}, column {column}: {message}")
}

/// A walk that could not be used, and why.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Skipped {
    /// Log file.
    pub log: String,
    /// One-line reason.
    pub reason: String,
}

impl Skipped {
    /// `LOG: reason`, naming the log once: a reader's error already starts with it
    /// (`LOG: empty file`, or `LOG:LINE: reason` with the line number), and is then
    /// the line as it is.
    pub fn line(&self) -> String {
        match self.reason.strip_prefix(self.log.as_str()) {
            Some(rest) if rest.starts_with(':') => self.reason.clone(),
            _ => format!("{}: {}", self.log, self.reason),
        }
    }
}

/// The map built from survey walks, and what went into it.
#[derive(Debug, Clone)]
pub struct SurveyMap {
    /// The grid map.
    pub map: MagMap,
    /// Gridding report.
    pub build: BuildReport,
    /// Survey walks used.
    pub used: usize,
    /// Survey walks skipped.
    pub skipped: Vec<Skipped>,
    /// Weinberg K fitted per phone model on the survey walks (models with steps and a
    /// marked distance only).
    pub step_k_by_phone: BTreeMap<String, f64>,
    /// The factors (forward, lateral) on `navigator.pdr.step_sigmas` estimated per phone
    /// model on the survey walks ([`PipelineConfig::step_sigma_from_survey`]; models with
    /// enough counted strides only).
    pub step_sigma_by_phone: BTreeMap<String, [f64; 2]>,
    /// Where each gridded survey walk's hard-iron bias came from (a skipped walk is not
    /// counted), with its phone model:
    /// `(phone, source)`, the source as [`MagCalibrations::bias_for`] names it. See
    /// [`calibration_warning`].
    pub mag_bias: Vec<(String, &'static str)>,
    /// The map of the world-frame horizontal field `[b_E, b_N]` of the same walks
    /// (`fusion::field_heading`), built only when
    /// `navigator.integration.field_heading` is on.
    pub direction: Option<MagMap>,
    /// The survey walks gridded, by where their logs say they were recorded
    /// ([`Walk::place`]; walks whose logs say nothing are left out): more than one
    /// place is a map of several floors or buildings laid over each other
    /// ([`SurveyMap::places_warning`]).
    pub places: BTreeMap<String, Vec<String>>,
}

impl SurveyMap {
    /// A warning when the survey walks are of more than one floor or building (their
    /// logs' [`Walk::place`]): one map frame cannot hold several floors' fields.
    pub fn places_warning(&self) -> Option<String> {
        if self.places.len() < 2 {
            return None;
        }
        let parts: Vec<String> = self
            .places
            .iter()
            .map(|(place, logs)| format!("{place}: {}", logs.join(", ")))
            .collect();
        Some(format!(
            "the survey logs are of {} floors or buildings ({}), gridded into one map over \
             each other; build one map per floor",
            self.places.len(),
            parts.join("; ")
        ))
    }

    /// [`repeatability_warning`] of this survey.
    pub fn repeatability_warning(&self, config: &PipelineConfig) -> Option<String> {
        repeatability_warning(self.repeatability(), config)
    }

    /// A warning when `walk` (a test walk) is of another floor or building than every
    /// survey walk (both logs say where they were recorded).
    pub fn place_warning(&self, walk: &Walk) -> Option<String> {
        let place = walk.place()?;
        if self.places.is_empty() || self.places.contains_key(place) {
            return None;
        }
        let survey: Vec<&str> = self.places.keys().map(String::as_str).collect();
        Some(format!(
            "{}: the test log is of {place}, the survey logs of {}: positioned on a map of \
             another floor or building",
            walk.name,
            survey.join(", ")
        ))
    }

    /// The configuration for a test walk: `config`, with the survey's Weinberg K for the
    /// walk's phone model when [`PipelineConfig::step_k_from_survey`] is on, and its step
    /// sigmas scaled by the survey's factors when
    /// [`PipelineConfig::step_sigma_from_survey`] is.
    pub fn config_for(&self, walk: &Walk, config: &PipelineConfig) -> PipelineConfig {
        with_phone_calibration(config, &self.phone_calibration(walk.phone()))
    }

    /// What the survey measured of phone model `phone` (nothing for a model it has no
    /// walks of, or with the options off): what a map file keeps for `locate`.
    pub fn phone_calibration(&self, phone: &str) -> PhoneCalibration {
        PhoneCalibration {
            step_k: self.step_k_by_phone.get(phone).copied(),
            step_sigma_factors: self.step_sigma_by_phone.get(phone).copied(),
        }
    }

    /// [`SurveyMap::phone_calibration`] of every model the survey measured.
    pub fn phone_calibrations(&self) -> BTreeMap<String, PhoneCalibration> {
        self.step_k_by_phone
            .keys()
            .chain(self.step_sigma_by_phone.keys())
            .map(|phone| (phone.clone(), self.phone_calibration(phone)))
            .collect()
    }

    /// The navigator's [`NavMap`] of the map under `config`, with the direction map when
    /// there is one and the survey's [`SurveyMap::repeatability`].
    pub fn nav_map(&self, config: &PipelineConfig) -> NavMap {
        nav_map_with(&self.map, self.direction.as_ref(), config)
            .with_survey_repeatability(self.repeatability())
    }

    /// How well the survey walks repeat each other where they meet
    /// ([`mag_map::Repeatability::r`] of the build); `None` when they never meet.
    pub fn repeatability(&self) -> Option<f64> {
        self.build.repeatability.and_then(|r| r.r)
    }
}

/// A warning when the survey walks agree with each other where they meet (`r`,
/// [`SurveyMap::repeatability`]) less than `config`'s
/// `navigator.integration.poor_fit_min_repeatability` asks for (its default's level when
/// that is off):
/// the labelled positions carry little of the field, so the map will explain little of a
/// later walk (and the re-match of refused windows is held back).
pub fn repeatability_warning(r: Option<f64>, config: &PipelineConfig) -> Option<String> {
    let r = r?;
    let min = config
        .navigator
        .integration
        .poor_fit_min_repeatability
        // With the rule off, the level its default would hold the re-match back at.
        .or(fusion::IntegrationConfig::default().poor_fit_min_repeatability)?;
    (r < min).then(|| {
        format!(
            "the survey walks repeat each other at r {r:.2} where they meet (|m| of samples \
             within {} m; below {min}): their marks place the field poorly, so the map will \
             explain little of a later walk and few matches will be accepted \
             (docs/results.md, `## ILC map quality`)",
            mag_map::REPEAT_RADIUS_M
        )
    })
}

/// `config` for a walk of a phone of which the survey measured `c`
/// ([`SurveyMap::config_for`], and `locate` from a map file's
/// [`mag_map::file::MapFile::phones`]): its Weinberg K with
/// [`PipelineConfig::step_k_from_survey`], its step sigmas scaled with
/// [`PipelineConfig::step_sigma_from_survey`]; what `c` lacks keeps the configured value.
pub fn with_phone_calibration(config: &PipelineConfig, c: &PhoneCalibration) -> PipelineConfig {
    let mut out = config.clone();
    if let (true, Some(k)) = (config.step_k_from_survey, c.step_k) {
        out.navigator.pdr.step.weinberg_k = k;
    }
    if let (true, Some([f, l])) = (config.step_sigma_from_survey, c.step_sigma_factors) {
        out.navigator.pdr.step_sigmas.forward_m_s *= f;
        out.navigator.pdr.step_sigmas.lateral_m_s *= l;
    }
    out
}

/// [`NavMap::new`] on `map`, with `direction` (the map of the horizontal field's
/// direction) when given.
pub fn nav_map_with(map: &MagMap, direction: Option<&MagMap>, config: &PipelineConfig) -> NavMap {
    let nav_map = NavMap::new(map, &config.navigator.integration);
    match direction {
        Some(d) => nav_map.with_direction(d.clone()),
        None => nav_map,
    }
}

/// IMU samples and marks `(t_s, [x_m, y_m])` of one survey walk.
type StepWalk = (Vec<ins_pdr::ImuSample>, Vec<(f64, [f64; 2])>);

/// IMU and magnetometer samples (bias removed) and marks of one survey walk, kept for
/// [`PipelineConfig::step_sigma_from_survey`] when its PDR needs the model's Weinberg K
/// (`step_k_from_survey`), which is fitted on all the model's walks first.
type SigmaWalk = (
    Vec<ins_pdr::ImuSample>,
    Vec<ins_pdr::MagSample>,
    Vec<fusion::metrics::TrackPoint>,
);

/// Per phone model, the survey walks' step-noise samples summed per axis (forward,
/// lateral) and their counts ([`fusion::survey::step_noise_ratio_sums`]).
type NoiseSums = BTreeMap<String, ([f64; 2], [u64; 2])>;

/// The PDR settings of [`PipelineConfig::step_sigma_from_survey`]'s survey pass: the
/// closed loop's, with the model's Weinberg K `step_k` when given.
fn step_noise_pdr(config: &PipelineConfig, step_k: Option<f64>) -> ins_pdr::PdrConfig {
    // The samples' bias is already removed.
    let mut pdr = config.navigator.closed_loop_pdr_config();
    pdr.mag_bias_ut = [0.0; 3];
    if let Some(k) = step_k {
        pdr.step.weinberg_k = k;
    }
    pdr
}

/// Adds one survey walk's step-noise samples to its phone model's sums, its PDR unaided
/// under `pdr` (the marks as position fixes change the forward factor by at most 0.05:
/// docs/results.md, `### Step sigma from the survey walks`).
fn add_step_noise(
    sums: &mut NoiseSums,
    phone: &str,
    (imu, mag, marks): (
        &[ins_pdr::ImuSample],
        &[ins_pdr::MagSample],
        &[fusion::metrics::TrackPoint],
    ),
    pdr: &ins_pdr::PdrConfig,
) -> Result<()> {
    let (s, n) = fusion::survey::step_noise_ratio_sums(imu, mag, marks, pdr, 0.0)
        .with_context(|| format!("{phone}: the survey walks' step noise"))?;
    let (sum, counted) = sums.entry(phone.to_string()).or_default();
    for k in 0..2 {
        sum[k] += s[k];
        counted[k] += n[k];
    }
    Ok(())
}

/// [`PipelineConfig::step_sigma_from_survey`]'s factors (forward, lateral) per phone model
/// from its summed samples: the square root of their mean within the limits, for models
/// with [`STEP_SIGMA_MIN_STRIDES`] counted forward samples (an axis with fewer: 1).
fn step_sigma_factors(sums: &NoiseSums, config: &PipelineConfig) -> BTreeMap<String, [f64; 2]> {
    let limits = [
        config.step_sigma_from_survey_limits,
        config.step_sigma_from_survey_lateral_limits,
    ];
    sums.iter()
        .filter(|(_, (_, counted))| counted[0] >= STEP_SIGMA_MIN_STRIDES)
        .map(|(phone, (sum, counted))| {
            let factors = [0, 1].map(|k| {
                let [lo, hi] = limits[k];
                if counted[k] < STEP_SIGMA_MIN_STRIDES {
                    return 1.0;
                }
                (sum[k] / counted[k] as f64).max(0.0).sqrt().clamp(lo, hi)
            });
            (phone.clone(), factors)
        })
        .collect()
}

/// Reads survey logs and grids them into a map.
pub fn build_survey_map(
    paths: &[PathBuf],
    format: Format,
    opts: &ReadOptions,
    calibrations: &MagCalibrations,
    config: &PipelineConfig,
    progress: &Progress,
) -> Result<SurveyMap> {
    let bar = progress.bar(paths.len() as u64, "survey");
    let mut tracks = Vec::new();
    let mut placements = Vec::new();
    let mut skipped = Vec::new();
    // Per phone model: (IMU samples, marks) of the survey walks, for the step constant.
    let mut step_walks: BTreeMap<String, Vec<StepWalk>> = BTreeMap::new();
    // Per phone model: the step sigmas' samples, and the survey walks kept for them when
    // the model's Weinberg K comes first.
    let mut noise_sums = NoiseSums::new();
    let mut sigma_walks: BTreeMap<String, Vec<SigmaWalk>> = BTreeMap::new();
    let noise_pdr = step_noise_pdr(config, None);
    let mut mag_bias = Vec::new();
    let with_direction = config.navigator.integration.field_heading.enabled();
    let mut direction_tracks = Vec::new();
    let mut places: BTreeMap<String, Vec<String>> = BTreeMap::new();
    for path in paths {
        bar.set_message(file_name(path));
        let walk = match load_walk(path, format, opts) {
            Ok(w) => w,
            Err(e) => {
                skipped.push(Skipped {
                    log: path.display().to_string(),
                    reason: crate::error_line(&e),
                });
                bar.inc(1);
                continue;
            }
        };
        let mut walk = walk;
        let (bias, source) = calibrations.bias_for(&walk);
        walk.remove_mag_bias(bias);
        let mut pdr_cfg = config.navigator.pdr.clone();
        pdr_cfg.mag_bias_ut = [0.0; 3];
        match survey_points(&walk.imu, &walk.mag, &walk.marks, &pdr_cfg, &config.survey)? {
            // Gridded with the others, its nothing would fail the whole map as "no usable
            // survey samples" without naming it.
            Ok((points, _)) if points.is_empty() => {
                let (a, b) = time_span(walk.marks.iter().map(|p| p.t_s));
                let (c, d) = time_span(walk.mag.iter().map(|m| m.t_s));
                skipped.push(Skipped {
                    log: path.display().to_string(),
                    reason: format!(
                        "no survey sample between its marks (marks at {a:.2} .. {b:.2} s, \
                         {} magnetometer samples at {c:.2} .. {d:.2} s): marks and sensors \
                         on different clocks?",
                        walk.mag.len()
                    ),
                });
            }
            Ok((points, report)) => {
                mag_bias.push((walk.phone().to_string(), source));
                if let Some(place) = walk.place() {
                    places
                        .entry(place.to_string())
                        .or_default()
                        .push(walk.name.clone());
                }
                if with_direction {
                    let d = fusion::field_heading::direction_points(
                        &walk.imu,
                        &walk.mag,
                        &walk.marks,
                        &points,
                        &report,
                        &pdr_cfg,
                    )?;
                    direction_tracks.push(d.points);
                }
                tracks.push(points);
                if config.survey.coregistration.enabled {
                    placements.push(report.placements);
                }
                if config.step_sigma_from_survey && config.step_k_from_survey {
                    sigma_walks
                        .entry(walk.phone().to_string())
                        .or_default()
                        .push((walk.imu.clone(), walk.mag.clone(), walk.marks.clone()));
                } else if config.step_sigma_from_survey {
                    let samples = (&walk.imu[..], &walk.mag[..], &walk.marks[..]);
                    add_step_noise(&mut noise_sums, walk.phone(), samples, &noise_pdr)?;
                }
                if config.step_k_from_survey {
                    let marks = walk.marks.iter().map(|m| (m.t_s, [m.x_m, m.y_m])).collect();
                    step_walks
                        .entry(walk.phone().to_string())
                        .or_default()
                        .push((std::mem::take(&mut walk.imu), marks));
                }
            }
            Err(skip) => skipped.push(Skipped {
                log: path.display().to_string(),
                reason: skip.to_string(),
            }),
        }
        bar.inc(1);
    }
    bar.finish_and_clear();
    if tracks.is_empty() {
        // One line that names every log and why it was not used.
        let why: Vec<String> = skipped.iter().map(Skipped::line).collect();
        anyhow::bail!(
            "none of the {} survey logs could be used ({})",
            paths.len(),
            why.join("; ")
        );
    }
    if config.survey.coregistration.enabled {
        let (moved, _) = fusion::coreg::coregister(
            &tracks,
            &placements,
            &config.grid,
            &config.survey.coregistration,
        )
        .context("co-registering the survey walks")?;
        tracks = moved;
    }
    drop(placements);
    let (map, build) =
        build_map(&tracks, &config.grid).context("building the map from the survey walks")?;
    let step_k_by_phone: BTreeMap<String, f64> = step_walks
        .iter()
        .filter_map(|(phone, walks)| {
            let cw: Vec<ins_pdr::CalibrationWalk<'_>> = walks
                .iter()
                .map(|(imu, marks)| ins_pdr::CalibrationWalk { imu, marks })
                .collect();
            ins_pdr::weinberg_k_from_walks(&cw, &config.navigator.pdr.step)
                .filter(|k| k.is_finite() && *k > 0.0)
                .map(|k| (phone.clone(), k))
        })
        .collect();
    for (phone, walks) in sigma_walks {
        let pdr = step_noise_pdr(config, step_k_by_phone.get(&phone).copied());
        for (imu, mag, marks) in &walks {
            add_step_noise(&mut noise_sums, &phone, (imu, mag, marks), &pdr)?;
        }
    }
    let step_sigma_by_phone = step_sigma_factors(&noise_sums, config);
    let direction = if with_direction {
        Some(
            fusion::field_heading::build_direction_map(&direction_tracks, &config.grid)
                .context("building the direction map from the survey walks")?,
        )
    } else {
        None
    };
    Ok(SurveyMap {
        places,
        direction,
        map,
        build,
        used: tracks.len(),
        skipped,
        step_k_by_phone,
        step_sigma_by_phone,
        mag_bias,
    })
}

/// One evaluated test walk.
#[derive(Debug, Clone)]
pub struct TestRun {
    /// The walk (samples and truth).
    pub walk: Walk,
    /// The three solutions.
    pub trajectory: Trajectory,
    /// Where the walk's hard-iron bias came from, as [`MagCalibrations::bias_for`] names
    /// it (`"phone"`, `"calibration log"`, `"self-fit"`, `"none"`).
    pub mag_bias_source: &'static str,
    /// Whether `ins` and `mm` were run beside `mm_ins` (`navigator.integration.open_loop`);
    /// when not, their tracks are NaN and the report leaves them out.
    pub open_loop: bool,
    /// Its errors.
    pub errors: RunErrors,
    /// The baselines and their errors, when run.
    pub baselines: Option<(baselines::BaselineRun, baselines::BaselineErrors)>,
    /// With the baselines: a second pass with the closed loop alone
    /// (`integration.open_loop` off: one INS/PDR and its matcher, as each baseline has
    /// one INS/PDR), for the cost comparison; its trajectory's errors are not used.
    pub mm_ins_only: Option<fusion::Trajectory>,
    /// The offline smoothed closed-loop track and its errors (`eval --smooth`, see
    /// [`TestRun::smooth`]); `None` unless asked for.
    pub smoothed: Option<SmoothedRun>,
}

/// The offline smoothed closed loop of one test walk (`mm_ins_smoothed`).
#[derive(Debug, Clone)]
pub struct SmoothedRun {
    /// How the stretches between fixes were warped.
    pub mode: SmoothMode,
    /// The smoothed track.
    pub track: Smoothed,
    /// Its errors at the truth instants, metres (as [`RunErrors::mm_ins_m`]).
    pub errors_m: Vec<f64>,
}

/// The report's key of the offline smoothed closed loop.
pub const SMOOTHED_KEY: &str = "mm_ins_smoothed";

impl TestRun {
    /// Adds the offline smoothed closed loop ([`fusion::smoother`]) and its errors: the
    /// report then has an `mm_ins_smoothed` solution. It uses the later fixes of the walk
    /// and is not the causal `mm_ins`.
    pub fn smooth(&mut self, mode: SmoothMode) {
        let track = self.trajectory.mm_ins_smoothed(mode);
        let errors_m = fusion::metrics::track_errors(&track.points, &self.walk.truth);
        self.smoothed = Some(SmoothedRun {
            mode,
            track,
            errors_m,
        });
    }
}

/// First and last of some times (NaN, NaN for none).
fn time_span(t: impl Iterator<Item = f64>) -> (f64, f64) {
    t.fold((f64::NAN, f64::NAN), |(a, b), t| (a.min(t), b.max(t)))
}

/// Why `trajectory`, started at `t0_s` (the first mark, or the log's start with
/// `locate --init`), holds no position at all, or `None` when it holds some: a log whose
/// IMU samples end before the start (its marks on another clock than its sensors, or the
/// log cut short) or that has too few of them. Written out, such a run is an empty track
/// and "0 of 0 matches accepted"; evaluated, errors of 0.00 m.
pub fn no_positions(walk: &Walk, trajectory: &Trajectory, t0_s: f64) -> Option<String> {
    if !trajectory.mm_ins.is_empty() {
        return None;
    }
    let (a, b) = time_span(walk.imu.iter().map(|s| s.t_s));
    let start = if t0_s.is_finite() {
        format!("positioning starts at the first mark, t = {t0_s:.2} s, and ")
    } else {
        String::new()
    };
    Some(format!(
        "{}: no position computed: {start}the {} IMU samples run {a:.2} .. {b:.2} s \
         (marks and sensors on different clocks, or the log cut short?)",
        walk.name,
        walk.imu.len()
    ))
}

/// Runs one test walk on `map` under `config` as given: what a survey measured of the
/// walk's phone model is not applied here (`magloc eval` runs each walk under
/// [`SurveyMap::config_for`]).
pub fn run_test(
    walk: Walk,
    map: &MagMap,
    calibrations: &MagCalibrations,
    config: &PipelineConfig,
) -> Result<TestRun> {
    run_test_with(walk, map, None, calibrations, config)
}

/// [`run_test`] with the map of the horizontal field's direction
/// ([`SurveyMap::direction`]) when given.
pub fn run_test_with(
    walk: Walk,
    map: &MagMap,
    direction: Option<&MagMap>,
    calibrations: &MagCalibrations,
    config: &PipelineConfig,
) -> Result<TestRun> {
    let nav_map = nav_map_with(map, direction, config);
    run_test_on(walk, &nav_map, calibrations, config)
}

/// [`run_test`] on the navigator's [`NavMap`] of the map, prepared once for all the
/// walks on it (the pyramid and the heading hold's axes; on a large map their
/// preparation costs more than a short walk's matching). The trajectories'
/// `processing_s` leave the preparation out.
pub fn run_test_on(
    mut walk: Walk,
    nav_map: &NavMap,
    calibrations: &MagCalibrations,
    config: &PipelineConfig,
) -> Result<TestRun> {
    let map = nav_map.map();
    let (bias, mag_bias_source) = calibrations.bias_for(&walk);
    walk.remove_mag_bias(bias);
    if walk.truth.is_empty() {
        // Said as it is: no truth at all is not "a truth that never moves".
        anyhow::bail!(
            "{}: no ground truth (waypoints, landmarks or truth rows) to start from and to \
             compare with",
            walk.name
        );
    }
    let mut init = initial_state(&walk.truth, config.init_baseline_m).with_context(|| {
        format!(
            "{}: the ground truth never moves {} m from its first point; no initial heading",
            walk.name, config.init_baseline_m
        )
    })?;
    init.pos_n_m[0] += config.init_error.position_m[0];
    init.pos_n_m[1] += config.init_error.position_m[1];
    init.heading_rad += config.init_error.heading_deg.to_radians();
    let mut nav_cfg = config.navigator.clone();
    nav_cfg.pdr.mag_bias_ut = [0.0; 3];
    // Positioning starts at the first ground-truth instant; what comes before aligns.
    let t0 = walk.truth[0].t_s;
    let trajectory = run_on(nav_map, &nav_cfg, init, t0, &walk.imu, &walk.mag)
        .with_context(|| format!("{}: navigation failed", walk.name))?;
    if let Some(why) = no_positions(&walk, &trajectory, t0) {
        anyhow::bail!("{why}");
    }
    let errors = RunErrors::of(&trajectory, &walk.truth);
    if errors.mm_ins_m.is_empty() {
        // Scored on nothing, the walk would show errors of 0.00 m.
        let (a, b) = time_span(trajectory.mm_ins.iter().map(|p| p.t_s));
        let (c, d) = time_span(walk.truth.iter().map(|p| p.t_s));
        anyhow::bail!(
            "{}: no ground-truth point within the positioned stretch ({a:.2} .. {b:.2} s; \
             the truth runs {c:.2} .. {d:.2} s): nothing to compare with",
            walk.name
        );
    }
    let baselines = if config.run_baselines {
        let b = baselines::run_baselines(
            map,
            &config.baselines,
            &nav_cfg.pdr,
            &nav_cfg.sequence,
            init,
            t0,
            &walk.imu,
            &walk.mag,
        )
        .with_context(|| format!("{}: baselines failed", walk.name))?;
        let e = baselines::BaselineErrors::of(&b, &walk.truth);
        Some((b, e))
    } else {
        None
    };
    let mm_ins_only = if config.run_baselines {
        let mut cfg = nav_cfg.clone();
        cfg.integration.open_loop = false;
        Some(
            run_on(nav_map, &cfg, init, t0, &walk.imu, &walk.mag)
                .with_context(|| format!("{}: closed-loop-only pass failed", walk.name))?,
        )
    } else {
        None
    };
    Ok(TestRun {
        walk,
        trajectory,
        mag_bias_source,
        open_loop: nav_cfg.integration.open_loop,
        errors,
        baselines,
        mm_ins_only,
        smoothed: None,
    })
}

/// The one warning of a run (`eval`, `map build`) whose survey or test walks have an
/// uncalibrated magnetometer and no calibration log for their phone model, so that the
/// hard-iron bias was fitted on the walk itself or not removed at all; `None` when every
/// walk was calibrated (by the phone, or by a `--calibration` log). `runs` are the test
/// walks (none for `map build`).
pub fn calibration_warning(survey: &SurveyMap, runs: &[TestRun]) -> Option<String> {
    let walks = survey
        .mag_bias
        .iter()
        .map(|(phone, source)| (phone.as_str(), *source))
        .chain(runs.iter().map(|r| (r.walk.phone(), r.mag_bias_source)));
    uncalibrated_warning(walks)
}

/// [`calibration_warning`] for any walks, given as `(phone model, bias source)` with the
/// source as [`MagCalibrations::bias_for`] names it (`locate`: one walk).
pub fn uncalibrated_warning<'a>(
    walks: impl IntoIterator<Item = (&'a str, &'static str)>,
) -> Option<String> {
    let mut total = 0;
    let mut phones = std::collections::BTreeSet::new();
    // Walks per source of the bias used instead.
    let mut by_source: BTreeMap<&'static str, usize> = BTreeMap::new();
    for (phone, source) in walks {
        total += 1;
        if !matches!(source, "phone" | "calibration log") {
            phones.insert(phone);
            *by_source.entry(source).or_default() += 1;
        }
    }
    let uncalibrated: usize = by_source.values().sum();
    if uncalibrated == 0 {
        return None;
    }
    let instead: Vec<String> = by_source
        .iter()
        .map(|(&source, n)| {
            let what = match source {
                "self-fit" => "hard-iron bias fitted on the walk itself",
                "none" => "no hard-iron bias removed as the walk's orientations allow no fit",
                other => other,
            };
            format!("{what} ({source}) for {n}")
        })
        .collect();
    let phones: Vec<&str> = phones.into_iter().collect();
    Some(format!(
        "{uncalibrated} of {total} walks: uncalibrated magnetometer and no --calibration log \
         for their phone model ({}): {}; positioning can be much worse than with \
         --calibration",
        phones.join(", "),
        instead.join(", ")
    ))
}

/// Map part of the report.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct MapSummary {
    /// Nodes of the grid.
    pub cells: usize,
    /// Covered fraction of the nodes.
    pub covered_fraction: f64,
    /// Node spacing, metres.
    pub resolution_m: f64,
    /// Weinberg K fitted per phone model on the survey walks, when
    /// `step_k_from_survey` is on (absent otherwise).
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub step_k_by_phone: BTreeMap<String, f64>,
    /// The factors (forward, lateral) on `navigator.pdr.step_sigmas` estimated per phone
    /// model on the survey walks, when `step_sigma_from_survey` is on (absent otherwise).
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub step_sigma_by_phone: BTreeMap<String, [f64; 2]>,
    /// The covered area's axes ([`mag_map::MagMap::coverage_axes`]), strongest first
    /// (added to the fixed format).
    #[serde(default)]
    pub axes: Vec<MapAxis>,
    /// How well the survey walks repeat each other where they meet
    /// ([`SurveyMap::repeatability`]; absent when they never meet; added to the fixed
    /// format).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub survey_repeatability: Option<f64>,
}

/// One axis of the covered area in the report.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct MapAxis {
    /// Direction, degrees CCW from map +x, in [0, 90) (walls along it and across it).
    pub axis_deg: f64,
    /// Share of the covered area's edges within ±10° of it.
    pub edge_share: f64,
}

/// Wall time of one solution.
#[derive(Debug, Clone, Copy, Serialize, Deserialize)]
pub struct Timing {
    /// Processing time, seconds, one thread.
    pub seconds: f64,
    /// Log duration / processing time.
    pub realtime_factor: f64,
    /// Measurement updates in that time (match attempts of both loops; PF weight
    /// updates; grid searches; gait steps).
    #[serde(default)]
    pub updates: usize,
}

/// One test walk in the report.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct TestReport {
    /// Log name.
    pub log: String,
    /// Duration of the truth, seconds.
    pub duration_s: f64,
    /// Length of the truth path, metres.
    pub distance_m: f64,
    /// Metrics per solution (solutions not run are absent: `ins` and `mm` with
    /// `navigator.integration.open_loop` off).
    pub solutions: BTreeMap<String, SolutionStats>,
    /// Closed-loop matches rejected, by reason (`gate` = refused by the EKF gate).
    pub rejections: BTreeMap<String, usize>,
    /// Errors of the accepted closed-loop match positions against the truth at the
    /// match instants (what the filter was told), metres.
    pub accepted_match_errors: fusion::metrics::ErrorStats,
    /// Samples the navigator saw and skipped (non-finite, out of time order), gaps and
    /// clock jumps (added to the fixed format).
    #[serde(default)]
    pub inputs: fusion::InputReport,
    /// How often the closed loop used each aid beyond the matches: the walkable-area
    /// constraint, the axis hold, re-acquisition searches, tracking attempts (added to
    /// the fixed format).
    #[serde(default)]
    pub aids: fusion::AidReport,
}

/// The evaluation report of `shared/docs/architecture.md`.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Report {
    /// Log format.
    pub format: String,
    /// Survey logs given.
    pub survey_logs: usize,
    /// Test logs given.
    pub test_logs: usize,
    /// The map.
    pub map: MapSummary,
    /// Pooled metrics per solution over all test walks (solutions not run are absent:
    /// `ins` and `mm` with `navigator.integration.open_loop` off).
    pub summary: BTreeMap<String, SolutionStats>,
    /// Processing time per solution: `mm_ins` is the navigator's whole pass (all three
    /// solutions); with the baselines also `mm_ins_only` (the closed loop alone), `pf`,
    /// `pdr_gait`, `grid` and `pdr` (a bare INS/PDR pass).
    pub timing: BTreeMap<String, Timing>,
    /// Per test walk.
    pub tests: Vec<TestReport>,
    /// Logs that could not be used (added to the fixed format).
    pub skipped: Vec<Skipped>,
}

/// Builds the report from the runs.
pub fn make_report(
    format: Format,
    survey_logs: usize,
    test_logs: usize,
    map: &SurveyMap,
    runs: &[TestRun],
    skipped_tests: &[Skipped],
) -> Report {
    let mut pooled = RunErrors::default();
    let open_loop = runs.iter().any(|r| r.open_loop);
    let mut pooled_baselines: Option<baselines::BaselineErrors> = None;
    // (seconds, duration, updates) per timed solution.
    let mut times: BTreeMap<String, (f64, f64, usize)> = BTreeMap::new();
    let mut tests = Vec::new();
    // The smoothed closed loop's errors, pooled over the walks that have it.
    let mut pooled_smoothed: Option<Vec<f64>> = None;
    for r in runs {
        pooled.extend(&r.errors);
        let t = times.entry("mm_ins".to_string()).or_default();
        t.0 += r.trajectory.processing_s;
        t.1 += r.trajectory.duration_s;
        t.2 += r.trajectory.events.len();
        let mut sol = solutions(&r.errors, r.open_loop);
        if let Some(sm) = &r.smoothed {
            pooled_smoothed
                .get_or_insert_with(Vec::new)
                .extend_from_slice(&sm.errors_m);
            sol.insert(
                SMOOTHED_KEY.to_string(),
                smoothed_stats(&sm.errors_m, r.errors.mm_ins_matches),
            );
        }
        if let Some(only) = &r.mm_ins_only {
            let t = times.entry("mm_ins_only".to_string()).or_default();
            t.0 += only.processing_s;
            t.1 += only.duration_s;
            t.2 += only.events.len();
        }
        if let Some((b, e)) = &r.baselines {
            pooled_baselines
                .get_or_insert_with(Default::default)
                .extend(e);
            sol.extend(e.metrics().map(|(k, v)| (k.to_string(), v)));
            let tracks = [
                ("pf", &b.pf),
                ("pdr_gait", &b.pdr_gait),
                ("grid", &b.grid),
                ("pdr", &b.pdr),
            ];
            for (k, track) in tracks {
                let t = times.entry(k.to_string()).or_default();
                t.0 += track.processing_s;
                t.1 += track.duration_s;
                t.2 += track.updates;
            }
        }
        tests.push(TestReport {
            log: r.walk.name.clone(),
            duration_s: r.walk.truth_duration_s(),
            distance_m: r.walk.truth_distance_m(),
            solutions: sol,
            rejections: rejections(&r.trajectory),
            accepted_match_errors: accepted_match_errors(&r.trajectory, &r.walk.truth),
            inputs: r.trajectory.inputs,
            aids: r.trajectory.aids,
        });
    }
    let timing = times
        .into_iter()
        .map(|(k, (seconds, duration, updates))| {
            let realtime_factor = if seconds > 0.0 {
                duration / seconds
            } else {
                0.0
            };
            (
                k,
                Timing {
                    seconds,
                    realtime_factor,
                    updates,
                },
            )
        })
        .collect();
    let mut summary = solutions(&pooled, open_loop);
    if let Some(e) = &pooled_smoothed {
        summary.insert(
            SMOOTHED_KEY.to_string(),
            smoothed_stats(e, pooled.mm_ins_matches),
        );
    }
    if let Some(e) = &pooled_baselines {
        summary.extend(e.metrics().map(|(k, v)| (k.to_string(), v)));
    }
    let mut skipped = map.skipped.clone();
    skipped.extend_from_slice(skipped_tests);
    Report {
        format: format.name().to_string(),
        survey_logs,
        test_logs,
        map: MapSummary {
            cells: map.map.width() * map.map.height(),
            covered_fraction: map.map.covered_fraction(),
            resolution_m: map.map.resolution_m(),
            step_k_by_phone: map.step_k_by_phone.clone(),
            step_sigma_by_phone: map.step_sigma_by_phone.clone(),
            axes: map
                .map
                .coverage_axes()
                .iter()
                .map(|a| MapAxis {
                    axis_deg: a.axis_rad.to_degrees(),
                    edge_share: a.strength,
                })
                .collect(),
            survey_repeatability: map.repeatability(),
        },
        summary,
        timing,
        tests,
        skipped,
    }
}

fn accepted_match_errors(
    t: &Trajectory,
    truth: &[fusion::metrics::TrackPoint],
) -> fusion::metrics::ErrorStats {
    let errors: Vec<f64> = t
        .events
        .iter()
        .filter(|e| e.accepted && e.solution == fusion::Solution::MmIns)
        .filter_map(|e| {
            let p = fusion::metrics::track_position_at(truth, e.t_s)?;
            Some((e.position_m[0] - p[0]).hypot(e.position_m[1] - p[1]))
        })
        .collect();
    fusion::metrics::ErrorStats::from_errors(&errors)
}

fn rejections(t: &Trajectory) -> BTreeMap<String, usize> {
    let mut out = BTreeMap::new();
    for e in t
        .events
        .iter()
        .filter(|e| e.solution == fusion::Solution::MmIns)
    {
        let key = match (e.reject, e.gated) {
            (Some(r), _) => format!("{r:?}"),
            (None, true) => "gate".to_string(),
            (None, false) => continue,
        };
        *out.entry(key).or_insert(0) += 1;
    }
    out
}

/// The smoothed closed loop's statistics: its errors, and the matches of the closed
/// loop it smoothed (the same fixes).
fn smoothed_stats(errors_m: &[f64], matches: fusion::metrics::MatchStats) -> SolutionStats {
    SolutionStats {
        errors: fusion::metrics::ErrorStats::from_errors(errors_m),
        matching: Some(matches),
    }
}

/// `mm_ins`, and `ins` and `mm` when the open loop ran.
fn solutions(e: &RunErrors, open_loop: bool) -> BTreeMap<String, SolutionStats> {
    let m = e.metrics();
    let mut out = BTreeMap::from([("mm_ins".to_string(), m.mm_ins)]);
    if open_loop {
        out.insert("ins".to_string(), m.ins);
        out.insert("mm".to_string(), m.mm);
    }
    out
}

/// The paper's Table 1 layout: Max / Mean / RMS per solution, plus p75 and matching.
/// `INS`, `MM` and `MM/INS` always have a row, all `-` for a solution not run; the
/// offline smoothed closed loop's (`smoothed`, `eval --smooth`) and the baselines' rows
/// are there when they were run.
pub fn table(title: &str, summary: &BTreeMap<String, SolutionStats>) -> String {
    let mut s = format!(
        "{title}\n{:<8} {:>7} {:>7} {:>7} {:>7} {:>9} {:>8}\n",
        "", "Max", "Mean", "RMS", "p75", "success", "false+"
    );
    for key in [
        "ins",
        "mm",
        "mm_ins",
        SMOOTHED_KEY,
        "pf",
        "pdr_gait",
        "grid",
    ] {
        let Some(v) = summary.get(key) else {
            if matches!(key, "ins" | "mm" | "mm_ins") {
                s += &format!(
                    "{:<8} {:>7} {:>7} {:>7} {:>7} {:>9} {:>8}\n",
                    label(key),
                    "-",
                    "-",
                    "-",
                    "-",
                    "-",
                    "-"
                );
            }
            continue;
        };
        let e = &v.errors;
        let (succ, fa) = match &v.matching {
            Some(m) => (
                format!("{:.1} %", 100.0 * m.match_success_rate),
                format!("{}", m.false_accepts),
            ),
            None => (String::from("-"), String::from("-")),
        };
        s += &format!(
            "{:<8} {:>7.2} {:>7.2} {:>7.2} {:>7.2} {:>9} {:>8}\n",
            label(key),
            e.max_m,
            e.mean_m,
            e.rms_m,
            e.p75_m,
            succ,
            fa
        );
    }
    s
}

/// One line per test walk of `report` (`magloc eval --walks`): its length, marks, INS and
/// MM/INS mean errors and their ratio, the closed loop's accepted / attempted matches and
/// false accepts, and its most frequent refusals: which walks hold a set's figures, and
/// why (docs/results.md found ILC F1's long walks and IPIN's split each held by one walk).
pub fn walk_table(report: &Report) -> String {
    let width = report
        .tests
        .iter()
        .map(|t| t.log.chars().count())
        .max()
        .unwrap_or(0)
        .max(4);
    let mut s = format!(
        "{:<width$} {:>7} {:>5} {:>7} {:>7} {:>6} {:>10} {:>6}  refusals (most frequent)\n",
        "walk", "m", "marks", "INS", "MM/INS", "ratio", "accepted", "false+"
    );
    for t in &report.tests {
        let mean = |key: &str| t.solutions.get(key).map(|v| v.errors.mean_m);
        let (ins, mm_ins) = (mean("ins"), mean("mm_ins"));
        let cell = |v: Option<f64>, digits: usize| match v {
            Some(x) if x.is_finite() => format!("{x:.digits$}"),
            _ => String::from("-"),
        };
        let ratio = match (ins, mm_ins) {
            (Some(i), Some(m)) if i > 0.0 => Some(m / i),
            _ => None,
        };
        let closed = t.solutions.get("mm_ins");
        let matching = closed.and_then(|v| v.matching);
        let accepted = matching.map_or_else(
            || String::from("-"),
            |m| format!("{}/{}", m.matches, m.attempted),
        );
        let false_accepts =
            matching.map_or_else(|| String::from("-"), |m| m.false_accepts.to_string());
        let mut refusals: Vec<(&String, &usize)> = t.rejections.iter().collect();
        // Most frequent first; equal counts by name (the map's order).
        refusals.sort_by(|a, b| b.1.cmp(a.1));
        let refusals: Vec<String> = refusals
            .iter()
            .take(3)
            .map(|(reason, n)| format!("{reason} {n}"))
            .collect();
        let row = format!(
            "{:<width$} {:>7.0} {:>5} {:>7} {:>7} {:>6} {:>10} {:>6}  {}",
            t.log,
            t.distance_m,
            closed.map_or(0, |v| v.errors.n_points),
            cell(ins, 2),
            cell(mm_ins, 2),
            cell(ratio, 2),
            accepted,
            false_accepts,
            refusals.join(", ")
        );
        // No refusals: no trailing blanks.
        s += row.trim_end();
        s.push('\n');
    }
    s
}

fn label(key: &str) -> &str {
    match key {
        "ins" => "INS",
        "mm" => "MM",
        "mm_ins" => "MM/INS",
        SMOOTHED_KEY => "smoothed",
        "pf" => "PF",
        "pdr_gait" => "PDR",
        "grid" => "grid",
        other => other,
    }
}

/// File name of a path, for messages.
pub fn file_name(p: &std::path::Path) -> String {
    p.file_name().map_or_else(
        || p.display().to_string(),
        |n| n.to_string_lossy().into_owned(),
    )
}

/// A settings check's error without its own "invalid configuration: " / "invalid input: "
/// / "grid config: " prefixes (the line it goes into says which setting and file).
pub fn setting_error_reason(e: &impl std::fmt::Display) -> String {
    let text = e.to_string();
    let mut reason = text.as_str();
    for prefix in [
        "invalid configuration: ",
        "invalid input: ",
        "grid config: ",
    ] {
        reason = reason.strip_prefix(prefix).unwrap_or(reason);
    }
    reason.to_string()
}

/// serde's "unknown field `x`, expected one of `a`, `b`, ..." lists every key of the
/// section (over a hundred in `navigator.integration`): past 12 keys, keep the line to one
/// screen by naming the closest key instead (`magloc config` prints them all).
fn shorten_unknown_field(message: &str) -> String {
    let Some(start) = message.find("expected one of ") else {
        return message.to_string();
    };
    let (head, rest) = message.split_at(start);
    let list = &rest["expected one of ".len()..];
    // The list is `a`, `b`, ..., `z` followed by what serde or the parser appends.
    let mut keys = Vec::new();
    let mut tail = list;
    while let Some(r) = tail.strip_prefix('`') {
        let Some(end) = r.find('`') else { break };
        keys.push(&r[..end]);
        tail = &r[end + 1..];
        match tail.strip_prefix(", ") {
            Some(t) => tail = t,
            None => break,
        }
    }
    if keys.len() <= 12 {
        return message.to_string();
    }
    let unknown = head.split('`').nth(1).unwrap_or_default();
    let Some(best) = keys.iter().min_by_key(|k| edit_distance(unknown, k)) else {
        return message.to_string();
    };
    format!(
        "{head}did you mean `{best}`? (`magloc config` lists every key){tail}",
        tail = if tail.is_empty() {
            String::new()
        } else {
            format!(";{tail}")
        }
    )
}

/// Levenshtein distance of two keys.
fn edit_distance(a: &str, b: &str) -> usize {
    let b: Vec<char> = b.chars().collect();
    let mut row: Vec<usize> = (0..=b.len()).collect();
    for (i, ca) in a.chars().enumerate() {
        let mut prev = row[0];
        row[0] = i + 1;
        for (j, cb) in b.iter().enumerate() {
            let cur = row[j + 1];
            row[j + 1] = (prev + usize::from(ca != *cb)).min(row[j] + 1).min(cur + 1);
            prev = cur;
        }
    }
    row[b.len()]
}

#[cfg(test)]
mod skipped_tests {
    use super::Skipped;

    #[test]
    fn a_skipped_log_is_named_once_also_with_a_line_number() {
        let s = |reason: &str| {
            Skipped {
                log: "a/x.txt".into(),
                reason: reason.into(),
            }
            .line()
        };
        assert_eq!(s("a/x.txt: empty file"), "a/x.txt: empty file");
        assert_eq!(
            s("a/x.txt:1001: not an ILC log"),
            "a/x.txt:1001: not an ILC log"
        );
        assert_eq!(s("1 waypoint(s)"), "a/x.txt: 1 waypoint(s)");
    }
}

#[cfg(test)]
mod repeatability_tests {
    use super::{repeatability_warning, PipelineConfig};

    #[test]
    fn a_survey_that_does_not_repeat_itself_is_named() {
        let config = PipelineConfig::default();
        let w = repeatability_warning(Some(0.13), &config).unwrap();
        assert!(w.contains("repeat each other at r 0.13"), "{w}");
        assert!(w.contains("below 0.5"), "{w}");
        assert_eq!(repeatability_warning(Some(0.92), &config), None);
        // Walks that never meet tell nothing, so nothing is said.
        assert_eq!(repeatability_warning(None, &config), None);
        // The warning follows the configured condition.
        let mut strict = config.clone();
        strict.navigator.integration.poor_fit_min_repeatability = Some(0.95);
        assert!(repeatability_warning(Some(0.92), &strict).is_some());
        // With the rule off, the default's level still names a poor survey.
        let mut off = config.clone();
        off.navigator.integration.poor_fit_min_repeatability = None;
        assert!(repeatability_warning(Some(0.13), &off).is_some());
        assert_eq!(repeatability_warning(Some(0.92), &off), None);
    }
}

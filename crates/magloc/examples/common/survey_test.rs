//! The command line and setup shared by the diagnostic examples that map survey logs and
//! run test logs on that map: `FORMAT OUT --survey LOG.. --test LOG.. [--config FILE]
//! [--calibration LOG..]`.

use std::path::{Path, PathBuf};

use anyhow::Result;
use fusion::{initial_state, NavMap, Navigator};
use ins_pdr::PdrInit;
use magloc::dataset::{expand_logs, load_walk, read_options, MagCalibrations, Walk};
use magloc::pipeline::{build_survey_map, PipelineConfig, SurveyMap};
use magloc::progress::Progress;
use sensor_log::{Format, ReadOptions};

/// A survey map and the test logs to run on it (not every example reads every field).
#[allow(dead_code)]
pub struct SurveyTest {
    pub format: Format,
    /// The example's output path (its second argument).
    pub out: PathBuf,
    pub config: PipelineConfig,
    pub opts: ReadOptions,
    pub calibrations: MagCalibrations,
    pub map: SurveyMap,
    /// The survey logs, in the map's track order.
    pub survey: Vec<PathBuf>,
    pub test: Vec<PathBuf>,
}

/// Parses the arguments (`usage` names the example's own), reads the survey logs and
/// builds their map in one local frame, as `magloc eval` does.
pub fn survey_test(usage: &str) -> Result<SurveyTest> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    if args.len() < 2 {
        anyhow::bail!("usage: {usage}");
    }
    let format: Format = args[0].parse().map_err(|e| anyhow::anyhow!("{e}"))?;
    let out = PathBuf::from(&args[1]);
    let (mut survey, mut test, mut cfg_path, mut cal_paths) =
        (Vec::new(), Vec::new(), None, Vec::new());
    let mut mode = "";
    for a in &args[2..] {
        match a.as_str() {
            "--survey" | "--test" | "--config" | "--calibration" => mode = a,
            _ => match mode {
                "--survey" => survey.push(PathBuf::from(a)),
                "--test" => test.push(PathBuf::from(a)),
                "--calibration" => cal_paths.push(PathBuf::from(a)),
                _ => cfg_path = Some(PathBuf::from(a)),
            },
        }
    }
    let config = match cfg_path {
        Some(p) => PipelineConfig::from_path(&p)?,
        None => PipelineConfig::default(),
    };
    let survey = expand_logs(&survey, format)?;
    let opts = read_options(format, survey.first().map(|p| p.as_path()))?;
    let test = expand_logs(&test, format)?;
    let calibrations = MagCalibrations::from_logs(&cal_paths, format, &opts)?;
    let map = build_survey_map(
        &survey,
        format,
        &opts,
        &calibrations,
        &config,
        &Progress::new(false),
    )?;
    Ok(SurveyTest {
        format,
        out,
        config,
        opts,
        calibrations,
        map,
        survey,
        test,
    })
}

/// A test log as the diagnostics run it (as `magloc eval`): read, its magnetometer bias
/// removed with the calibrations, and a navigator on `nav_map` from the truth's initial
/// state with matching off (the caller resets the pose, and switches matching on, at the
/// first truth instant); `None` when the truth gives no initial state.
#[allow(dead_code)]
pub fn test_navigator(
    path: &Path,
    format: Format,
    opts: &ReadOptions,
    cal: &MagCalibrations,
    config: &PipelineConfig,
    nav_map: &NavMap,
) -> Result<Option<(Walk, PdrInit, Navigator)>> {
    let mut walk = load_walk(path, format, opts)?;
    let (bias, _) = cal.bias_for(&walk);
    walk.remove_mag_bias(bias);
    let Some(init) = initial_state(&walk.truth, config.init_baseline_m) else {
        return Ok(None);
    };
    let mut nav_cfg = config.navigator.clone();
    nav_cfg.pdr.mag_bias_ut = [0.0; 3];
    let mut nav = Navigator::on(nav_map, nav_cfg, init)?;
    nav.set_matching(false);
    Ok(Some((walk, init, nav)))
}

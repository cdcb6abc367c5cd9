//! The command line and setup shared by the diagnostic examples that map survey logs and
//! run test logs on that map: `FORMAT OUT --survey LOG.. --test LOG.. [--config FILE]
//! [--calibration LOG..]`.

use std::path::PathBuf;

use anyhow::Result;
use magloc::dataset::{expand_logs, read_options, MagCalibrations};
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

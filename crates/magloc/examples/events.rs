//! Diagnostic: every attempted match of every test walk, with the truth at its time.
//!
//! `cargo run --release -p magloc --example events -- FORMAT OUT.csv --survey A B .. --test C D ..`
//! (optional `--config FILE`, `--calibration LOG..`). Columns: log, solution, t_s, accepted, gated, reason,
//! residual, iterations, error of the predicted and of the matched newest point against
//! the truth interpolated at `t_s` (NaN outside the truth's time span).

use std::io::Write;
use std::path::PathBuf;

use anyhow::{Context, Result};
use fusion::metrics::track_position_at;
use magloc::dataset::{expand_logs, load_walk, read_options, MagCalibrations};
use magloc::pipeline::{build_survey_map, run_test, PipelineConfig};
use magloc::progress::Progress;
use sensor_log::Format;

fn main() -> Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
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
    // One local frame for the whole run, as `magloc eval` does.
    let opts = read_options(format, survey.first().map(|p| p.as_path()))?;
    let test = expand_logs(&test, format)?;
    let cal = MagCalibrations::from_logs(&cal_paths, format, &opts)?;
    let map = build_survey_map(&survey, format, &opts, &cal, &config, &Progress::new(false))?;
    let mut f = std::fs::File::create(&out).context("output")?;
    writeln!(f, "log,solution,t_s,accepted,gated,reason,residual_ut,iterations,pred_err_m,match_err_m,dx_m,dy_m")?;
    for path in &test {
        let walk = load_walk(path, format, &opts)?;
        let name = walk.name.clone();
        let run = run_test(walk, &map.map, &cal, &config)?;
        let truth = &run.walk.truth;
        for e in &run.trajectory.events {
            let (pe, me, dx, dy) = match track_position_at(truth, e.t_s) {
                Some(t) => (
                    (e.predicted_m[0] - t[0]).hypot(e.predicted_m[1] - t[1]),
                    (e.position_m[0] - t[0]).hypot(e.position_m[1] - t[1]),
                    e.position_m[0] - e.predicted_m[0],
                    e.position_m[1] - e.predicted_m[1],
                ),
                None => (f64::NAN, f64::NAN, f64::NAN, f64::NAN),
            };
            writeln!(
                f,
                "{name},{:?},{:.2},{},{},{},{:.2},{},{:.2},{:.2},{:.2},{:.2}",
                e.solution,
                e.t_s,
                e.accepted as u8,
                e.gated as u8,
                e.reject.map_or("-".to_string(), |r| format!("{r:?}")),
                e.rms_residual_ut,
                e.iterations,
                pe,
                me,
                dx,
                dy
            )?;
        }
    }
    Ok(())
}

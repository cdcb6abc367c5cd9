//! Diagnostic: every attempted match of every test walk, with the truth at its time.
//!
//! `cargo run --release -p magloc --example events -- FORMAT OUT.csv --survey A B .. --test C D ..`
//! (optional `--config FILE`, `--calibration LOG..`). Columns: log, solution, t_s, accepted, gated, reason,
//! residual, iterations, error of the predicted and of the matched newest point against
//! the truth interpolated at `t_s` (NaN outside the truth's time span).

use std::io::Write;

use anyhow::{Context, Result};
use fusion::metrics::track_position_at;
use magloc::dataset::load_walk;
use magloc::pipeline::run_test;

#[path = "common/survey_test.rs"]
mod survey_test;
use survey_test::{survey_test, SurveyTest};

fn main() -> Result<()> {
    let SurveyTest {
        format,
        out,
        config,
        opts,
        calibrations: cal,
        map,
        test,
        ..
    } = survey_test(
        "events FORMAT OUT.csv --survey LOG.. --test LOG.. [--config FILE] [--calibration LOG..]",
    )?;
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

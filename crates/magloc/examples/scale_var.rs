//! The walkers' step-length scale along test walks (`docs/results.md`, `### An adaptive
//! step-length scale (session 15)`): the PDR alone (matching off, so no fix changes its
//! scale or velocity), every `DRIFT_DIAG_EVERY_S` (default 0.25 s) the path length
//! integrated from its velocity (`Pdr::propagated_m`) and the truth interpolated at that
//! time; `scale_var.py` cuts both into baselines of truth path and takes their ratios.
//!
//! `cargo run --release -p magloc --example scale_var -- FORMAT OUT --survey A B .. --test
//! C D .. [--config FILE]` writes `OUT.csv`: log, t_s, pdr_path_m, tx, ty, mark (1 = a truth mark's own position, at the first epoch
//! past it).
use std::io::Write;

use anyhow::Result;
use fusion::metrics::track_position_at;
use fusion::{merge_inputs, NavMap};

#[path = "common/survey_test.rs"]
mod survey_test;
use survey_test::{survey_test, test_navigator, SurveyTest};
#[path = "common/env.rs"]
mod env;
use env::env_f64;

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
    } = survey_test("scale_var FORMAT OUT --survey LOG.. --test LOG.. [--config FILE]")?;
    let every = env_f64("DRIFT_DIAG_EVERY_S", 0.25);
    let nav_map = NavMap::new(&map.map, &config.navigator.integration);
    let mut f = std::fs::File::create(out.with_extension("csv"))?;
    writeln!(f, "log,t_s,pdr_path_m,tx,ty,mark")?;
    for path in &test {
        let Some((walk, init, mut nav)) =
            test_navigator(path, format, &opts, &cal, &config, &nav_map)?
        else {
            continue;
        };
        let t0 = walk.truth[0].t_s;
        let t_end = walk.truth.last().map_or(t0, |p| p.t_s);
        let mut positioning = false;
        let mut next = t0;
        let mut mark = 0usize;
        let sparse = walk.truth.len() > 1 && (t_end - t0) / (walk.truth.len() - 1) as f64 >= 1.0;
        for input in merge_inputs(&walk.imu, &walk.mag) {
            if !positioning && input.t_s() >= t0 {
                nav.reset_pose(init.pos_n_m, init.heading_rad)?;
                positioning = true;
            }
            nav.push(&input)?;
            // A row at the first epoch past each truth mark (flag 1, the mark's own
            // position: no interpolation) and every `every` s (flag 0).
            // Dense truth (the synthetic walks, marks < 1 s apart) gets no mark rows.
            let at_mark = positioning
                && sparse
                && mark < walk.truth.len()
                && input.t_s() >= walk.truth[mark].t_s;
            if !at_mark && (!positioning || input.t_s() < next || input.t_s() > t_end) {
                continue;
            }
            let pdr = nav.closed_loop();
            let Some(s) = pdr.state() else { continue };
            let tr = if at_mark {
                let m = &walk.truth[mark];
                while mark < walk.truth.len() && walk.truth[mark].t_s <= input.t_s() {
                    mark += 1;
                }
                [m.x_m, m.y_m]
            } else {
                next += every;
                let Some(tr) = track_position_at(&walk.truth, s.t_s) else {
                    continue;
                };
                tr
            };
            writeln!(
                f,
                "{},{:.2},{:.3},{:.3},{:.3},{}",
                walk.name,
                s.t_s,
                pdr.propagated_m()[2],
                tr[0],
                tr[1],
                u8::from(at_mark)
            )?;
        }
    }
    Ok(())
}

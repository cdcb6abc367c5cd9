//! The closed loop's PDR state along test walks: how the fixes calibrate it and what it
//! carries into the stretches without one (`docs/results.md`, `### IPIN drift between
//! fixes (session 13)`).
//!
//! `cargo run --release -p magloc --example drift_diag -- FORMAT OUT --survey A B .. --test
//! C D .. [--config FILE]` runs every test walk through the navigator (as `magloc eval`)
//! and writes `OUT.csv`: every `DRIFT_DIAG_EVERY_S` (default 0.25 s) of the closed loop,
//! the log, time, the filter's position and heading (deg), its heading sigma (deg),
//! position sigma (m, the larger axis), the vertical gyro bias (deg/s, body z), the
//! step-length scale (`Pdr::step_scale`), the truth interpolated at that time, the
//! count of accepted closed-loop fixes (matches, gate recoveries and refused-vote fixes)
//! and of axis-hold heading updates so far, and the step-length scale's gain
//! (`Pdr::step_scale_adapt_gain`: `step_scale_gain` unless `step_scale_adapt_block_m`).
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
    } = survey_test("drift_diag FORMAT OUT --survey LOG.. --test LOG.. [--config FILE]")?;
    let every = env_f64("DRIFT_DIAG_EVERY_S", 0.25);
    let nav_map = NavMap::new(&map.map, &config.navigator.integration);
    let mut f = std::fs::File::create(out.with_extension("csv"))?;
    writeln!(
        f,
        "log,t_s,x,y,hdg_deg,hdg_sd_deg,pos_sd_m,bgz_deg_s,scale,tx,ty,fixes,axis_holds,scale_gain"
    )?;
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
        let mut fixes = 0u64;
        let mut seen = 0usize;
        let mut votes = 0u64;
        for input in merge_inputs(&walk.imu, &walk.mag) {
            if !positioning && input.t_s() >= t0 {
                nav.reset_pose(init.pos_n_m, init.heading_rad)?;
                nav.set_matching(true);
                positioning = true;
            }
            nav.push(&input)?;
            let ev = nav.events();
            for e in &ev[seen..] {
                if e.solution == fusion::Solution::MmIns && e.accepted {
                    fixes += 1;
                }
            }
            seen = ev.len();
            if nav.refused_vote_fixes() > votes {
                fixes += nav.refused_vote_fixes() - votes;
                votes = nav.refused_vote_fixes();
            }
            if !positioning || input.t_s() < next || input.t_s() > t_end {
                continue;
            }
            next += every;
            let pdr = nav.closed_loop();
            let Some(s) = pdr.state() else { continue };
            let Some(tr) = track_position_at(&walk.truth, s.t_s) else {
                continue;
            };
            let c = s.pos_cov_m2;
            let (a, b, d) = (c[0][0], c[0][1], c[1][1]);
            let lmax = 0.5 * (a + d) + (0.25 * (a - d) * (a - d) + b * b).sqrt();
            writeln!(
                f,
                "{},{:.2},{:.3},{:.3},{:.2},{:.3},{:.3},{:.4},{:.4},{:.3},{:.3},{},{},{:.4}",
                walk.name,
                s.t_s,
                s.pos_n_m[0],
                s.pos_n_m[1],
                s.heading_rad.to_degrees(),
                s.heading_var_rad2.max(0.0).sqrt().to_degrees(),
                lmax.max(0.0).sqrt(),
                s.gyro_bias_rad_s[2].to_degrees(),
                pdr.step_scale(),
                tr[0],
                tr[1],
                fixes,
                nav.aids().axis_hold_updates,
                pdr.step_scale_adapt_gain().0
            )?;
        }
    }
    Ok(())
}

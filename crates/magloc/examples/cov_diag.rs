//! Is the EKF's covariance consistent with its errors? Per test walk, the state and the
//! horizontal position covariance and heading variance of the closed loop at every
//! closed-loop match attempt (as before the input that made it), and of the closed and
//! open (INS) loops at every truth instant (at most one per `COV_DIAG_EVERY_S`, default
//! 1 s), with the truth there (`docs/results.md`, `### The EKF's covariance with the
//! step update's transition (session 16, branch cov16)`; `cov_diag.py` computes the NEES).
//!
//! `cargo run --release -p magloc --example cov_diag -- FORMAT OUT --survey A B .. --test
//! C D .. [--config FILE] [--calibration LOG..]` writes `OUT.csv`: `kind` (`attempt`,
//! `closed`, `open`), the log, time, position, covariance `cxx, cxy, cyy` (m²), heading
//! and its variance (rad, rad²), the body-z gyro bias estimate (rad/s), the truth position, and for attempts whether the match
//! was accepted, gated, its rejection and the matched position.
use std::io::Write;

use anyhow::Result;
use fusion::metrics::track_position_at;
use fusion::{merge_inputs, NavMap, Solution};
use ins_pdr::NavState;

#[path = "common/survey_test.rs"]
mod survey_test;
use survey_test::{survey_test, test_navigator, SurveyTest};
#[path = "common/env.rs"]
mod env;
use env::env_f64;

fn row(f: &mut impl Write, kind: &str, log: &str, s: &NavState, tr: [f64; 2]) -> Result<()> {
    let c = s.pos_cov_m2;
    write!(
        f,
        "{kind},{log},{:.3},{:.4},{:.4},{:.6e},{:.6e},{:.6e},{:.6},{:.6e},{:.6e},{:.4},{:.4}",
        s.t_s,
        s.pos_n_m[0],
        s.pos_n_m[1],
        c[0][0],
        0.5 * (c[0][1] + c[1][0]),
        c[1][1],
        s.heading_rad,
        s.heading_var_rad2,
        s.gyro_bias_rad_s[2],
        tr[0],
        tr[1]
    )?;
    Ok(())
}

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
    } = survey_test("cov_diag FORMAT OUT --survey LOG.. --test LOG.. [--config FILE]")?;
    let every = env_f64("COV_DIAG_EVERY_S", 1.0);
    let nav_map = NavMap::new(&map.map, &config.navigator.integration);
    let mut f = std::io::BufWriter::new(std::fs::File::create(out.with_extension("csv"))?);
    writeln!(
        f,
        "kind,log,t_s,x,y,cxx,cxy,cyy,hdg,hvar,bgz,tx,ty,accepted,gated,reject,mx,my"
    )?;
    for path in &test {
        let Some((walk, init, mut nav)) =
            test_navigator(path, format, &opts, &cal, &config, &nav_map)?
        else {
            continue;
        };
        let t0 = walk.truth[0].t_s;
        let mut positioning = false;
        let mut seen = 0usize;
        let mut next_truth = 0usize;
        let mut last_sample = f64::NEG_INFINITY;
        for input in merge_inputs(&walk.imu, &walk.mag) {
            if !positioning && input.t_s() >= t0 {
                nav.reset_pose(init.pos_n_m, init.heading_rad)?;
                nav.set_matching(true);
                positioning = true;
            }
            let before = if positioning {
                nav.closed_loop().state()
            } else {
                None
            };
            nav.push(&input)?;
            let events = nav.events();
            if events.len() > seen {
                let new = &events[seen..];
                seen = events.len();
                if let (Some(e), Some(s)) = (
                    new.iter().rev().find(|e| e.solution == Solution::MmIns),
                    before.as_ref(),
                ) {
                    if let Some(tr) = track_position_at(&walk.truth, s.t_s) {
                        row(&mut f, "attempt", &walk.name, s, tr)?;
                        writeln!(
                            f,
                            ",{},{},{},{:.4},{:.4}",
                            u8::from(e.accepted),
                            u8::from(e.gated),
                            e.reject.map_or("-".to_string(), |r| format!("{r:?}")),
                            e.position_m[0],
                            e.position_m[1]
                        )?;
                    }
                }
            }
            if !positioning {
                continue;
            }
            // The truth instants passed by this input (at most one row per `every`).
            let mut due = None;
            while next_truth < walk.truth.len() && walk.truth[next_truth].t_s <= input.t_s() {
                due = Some(next_truth);
                next_truth += 1;
            }
            let Some(k) = due else { continue };
            if walk.truth[k].t_s < last_sample + every {
                continue;
            }
            last_sample = walk.truth[k].t_s;
            let tp = &walk.truth[k];
            for (kind, pdr) in [("closed", nav.closed_loop()), ("open", nav.open_loop())] {
                if let Some(s) = pdr.state() {
                    // The truth at the state's own time (within one sample of the mark).
                    let tr = track_position_at(&walk.truth, s.t_s).unwrap_or([tp.x_m, tp.y_m]);
                    row(&mut f, kind, &walk.name, &s, tr)?;
                    writeln!(f, ",,,,,")?;
                }
            }
        }
    }
    Ok(())
}

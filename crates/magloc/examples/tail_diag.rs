//! Why the closed loop gets no fix in long stretches (`docs/results.md`, `### The IPIN
//! tails without a fix`): at every closed-loop attempt the window the navigator matched
//! is matched again
//! - at the truth (`truth_*`): shifted so that its newest point lies on the truth, the
//!   filter's own turn kept, isotropic prior of 1 m there (the navigator's floor): would
//!   the map take the window if the filter were right? With its explained fraction,
//!   profile SD and RMS residual, µT;
//! - at the truth turned onto it (`truth_rot_*`): the same, with the rotation of the
//!   window's least-squares fit onto the truth;
//! - by a wide search from the filter's placement (`wide_*`): turned about its newest
//!   point by every multiple of `TAIL_DIAG_STEP_DEG` (5) out to `TAIL_DIAG_SPAN_DEG`
//!   (20), each matched with an isotropic prior of `TAIL_DIAG_PRIOR_M` (3 m, so the
//!   matcher's coarse search covers ±6 m): how many hypotheses the matcher accepted, the
//!   best accepted one's truth error and turn, and the cost ratio of the nearest rival
//!   (an accepted hypothesis more than 2 m from it).
//!
//! `cargo run --release -p magloc --example tail_diag -- FORMAT OUT --survey A B ..
//! --test C D .. [--config FILE]` writes `OUT.csv`, one row per attempt (key: log, t_s as
//! `disc_diag`'s rows); `crates/fusion/diagnostics/tail.py` joins them.
use std::io::Write;

use anyhow::Result;
use fusion::NavMap;
use mm_gn::{Matcher, Prior};

#[path = "common/survey_test.rs"]
mod survey_test;
use survey_test::{survey_test, SurveyTest};
#[path = "common/attempts.rs"]
#[allow(dead_code)]
mod attempts;
use attempts::{for_each_attempt, verdict_name};
#[path = "common/env.rs"]
mod env;
use env::env_f64;

/// `pts` turned by `phi_rad` about `c`.
fn turned(pts: &[[f64; 2]], c: [f64; 2], phi_rad: f64) -> Vec<[f64; 2]> {
    let (s, k) = phi_rad.sin_cos();
    pts.iter()
        .map(|p| {
            let (x, y) = (p[0] - c[0], p[1] - c[1]);
            [c[0] + k * x - s * y, c[1] + s * x + k * y]
        })
        .collect()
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
    } = survey_test("tail_diag FORMAT OUT --survey LOG.. --test LOG.. [--config FILE]")?;
    let step_deg = env_f64("TAIL_DIAG_STEP_DEG", 5.0);
    let span_deg = env_f64("TAIL_DIAG_SPAN_DEG", 20.0);
    let wide_m = env_f64("TAIL_DIAG_PRIOR_M", 3.0);
    let nav_map = NavMap::new(&map.map, &config.navigator.integration);
    let levels = nav_map.levels();
    let mut matcher = Matcher::new(config.navigator.matcher)?;
    let mut f = std::fs::File::create(out.with_extension("csv"))?;
    writeln!(
        f,
        "log,t_s,filt_err,truth_reason,truth_err,truth_expl,truth_pstd,truth_rms,truth_rot_reason,\
         truth_rot_err,wide_accepted,wide_err,wide_turn_deg,wide_rival_ratio,wide_any_err"
    )?;
    let n_turn = if step_deg > 0.0 {
        (span_deg / step_deg).floor() as i64
    } else {
        0
    };
    for path in &test {
        for_each_attempt(path, format, &opts, &cal, &config, &nav_map, |a| {
            let (c, tc) = a.newest();
            let err = |p: [f64; 2]| (p[0] - tc[0]).hypot(p[1] - tc[1]);
            let shift = [tc[0] - c[0], tc[1] - c[1]];
            let at_truth: Vec<[f64; 2]> = a
                .pts
                .iter()
                .map(|p| [p[0] + shift[0], p[1] + shift[1]])
                .collect();
            let tight = Prior::isotropic(1.0);
            let mt = matcher.match_points(levels, &at_truth, &a.feat, Some(&tight))?;
            let (_, phi) = a.similarity_to_truth();
            let rot = a.placed_on_truth(1.0, phi);
            let mr = matcher.match_points(levels, &rot, &a.feat, Some(&tight))?;
            let wide = Prior::isotropic(wide_m);
            // (cost, position, turn) of the accepted hypotheses; the best of any verdict.
            let mut found: Vec<(f64, [f64; 2], f64)> = Vec::new();
            let mut any: Option<(f64, [f64; 2])> = None;
            for k in -n_turn..=n_turn {
                let phi_h = (k as f64 * step_deg).to_radians();
                let pts = turned(&a.pts, c, phi_h);
                let m = matcher.match_points(levels, &pts, &a.feat, Some(&wide))?;
                if m.cost.is_finite() && any.is_none_or(|(b, _)| m.cost < b) {
                    any = Some((m.cost, m.position_m));
                }
                if m.verdict.is_accepted() {
                    found.push((m.cost, m.position_m, phi_h + m.xi[2]));
                }
            }
            found.sort_by(|x, y| x.0.total_cmp(&y.0));
            let (w_err, w_turn, w_rival) = match found.first() {
                Some(&(cost, p, turn)) => {
                    let rival = found
                        .iter()
                        .filter(|(_, q, _)| (q[0] - p[0]).hypot(q[1] - p[1]) > 2.0)
                        .map(|(c2, _, _)| c2 / cost)
                        .next()
                        .unwrap_or(f64::INFINITY);
                    (err(p), turn.to_degrees(), rival)
                }
                None => (f64::NAN, f64::NAN, f64::NAN),
            };
            writeln!(
                f,
                "{},{:.2},{:.2},{},{:.2},{:.3},{:.3},{:.3},{},{:.2},{},{:.2},{:.2},{:.3},{:.2}",
                a.walk_name,
                a.event.t_s,
                err(c),
                verdict_name(&mt),
                err(mt.position_m),
                mt.explained_fraction,
                mt.profile_std_ut,
                mt.rms_residual_ut,
                verdict_name(&mr),
                err(mr.position_m),
                found.len(),
                w_err,
                w_turn,
                w_rival,
                any.map_or(f64::NAN, |(_, p)| err(p)),
            )?;
            Ok(())
        })?;
    }
    Ok(())
}

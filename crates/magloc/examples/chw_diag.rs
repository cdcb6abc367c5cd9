//! Per-channel fit of the closed loop's sequences (`docs/results.md`, `### Channel
//! weights in the matcher`).
//!
//! `cargo run --release -p magloc --example chw_diag -- FORMAT OUT --survey A B ..
//! --test C D .. [--config FILE]` runs every test walk through the navigator (closed
//! loop, as `magloc eval`) and, at every closed-loop attempt, takes the sequence just
//! matched and
//! - places it at the truth (newest point on the truth, the rotation of the least-squares
//!   similarity fit onto the truth, no scale): explained fraction `1 - SSR_c/SST_c` and
//!   RMS residual of each channel alone;
//! - matches it (isotropic prior `CHW_DIAG_PRIOR_M`, default 1.5 m, at the filter's
//!   placement) with `MatcherConfig::channel_weights` [1,1], [0.5,1], [0.25,1], [0,1],
//!   [1,0.5], [1,0]: verdict, error of the newest point, explained fraction; and the
//!   per-channel explained fractions at the [1,1] match.
//!
//! Writes `OUT.csv` (one row per attempt) and prints the distributions.
use std::io::Write;

use anyhow::Result;
use fusion::NavMap;
use mag_map::MagMap;
use mm_gn::{Matcher, Prior, Verdict};

#[path = "common/survey_test.rs"]
mod survey_test;
use survey_test::{survey_test, SurveyTest};
#[path = "common/attempts.rs"]
mod attempts;
use attempts::{for_each_attempt, pct, verdict_name};
#[path = "common/env.rs"]
mod env;
use env::env_f64;

/// Per channel: `1 - SSR_c / SST_c` and the RMS residual (µT) of `feat` against the map
/// at `pts` (covered points only).
fn per_channel(map: &MagMap, pts: &[[f64; 2]], feat: &[[f64; 2]]) -> ([f64; 2], [f64; 2]) {
    let (mut ssr, mut s1, mut s2, mut n) = ([0.0f64; 2], [0.0f64; 2], [0.0f64; 2], 0usize);
    for (p, f) in pts.iter().zip(feat) {
        if let Some(s) = map.sample(p[0], p[1]) {
            for c in 0..2 {
                let r = f[c] - f64::from(s.value[c]);
                ssr[c] += r * r;
                s1[c] += f[c];
                s2[c] += f[c] * f[c];
            }
            n += 1;
        }
    }
    if n == 0 {
        return ([f64::NAN; 2], [f64::NAN; 2]);
    }
    let k = n as f64;
    let r2 = |c: usize| 1.0 - ssr[c] / (s2[c] - s1[c] * s1[c] / k);
    let rms = |c: usize| (ssr[c] / k).sqrt();
    ([r2(0), r2(1)], [rms(0), rms(1)])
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
    } = survey_test("chw_diag FORMAT OUT --survey LOG.. --test LOG.. [--config FILE]")?;
    let prior_m = env_f64("CHW_DIAG_PRIOR_M", 1.5);
    let nav_map = NavMap::new(&map.map, &config.navigator.integration);
    let levels = nav_map.levels();
    let weights: [[f64; 2]; 6] = [
        [1.0, 1.0],
        [0.5, 1.0],
        [0.25, 1.0],
        [0.0, 1.0],
        [1.0, 0.5],
        [1.0, 0.0],
    ];
    let mut matchers = weights
        .iter()
        .map(|&w| {
            Matcher::new(mm_gn::MatcherConfig {
                channel_weights: w,
                ..config.navigator.matcher
            })
        })
        .collect::<Result<Vec<_>, _>>()?;
    let prior = Prior::isotropic(prior_m);
    let mut f = std::fs::File::create(out.with_extension("csv"))?;
    writeln!(
        f,
        "log,t_s,r2_h_true,r2_v_true,rms_h_true,rms_v_true,r2_h_match,r2_v_match{}",
        weights
            .iter()
            .map(|w| format!(
                ",ok_{0}_{1},err_{0}_{1},expl_{0}_{1},reason_{0}_{1}",
                w[0], w[1]
            ))
            .collect::<String>()
    )?;
    let mut n_att = 0usize;
    let (mut d_r2t, mut d_rmst, mut d_r2m) = ([vec![], vec![]], [vec![], vec![]], [vec![], vec![]]);
    let mut ok = vec![0usize; weights.len()];
    let mut ok_near = vec![0usize; weights.len()];
    let mut poor = vec![0usize; weights.len()];
    let mut d_expl = vec![vec![]; weights.len()];
    let mut d_err_ok = vec![vec![]; weights.len()];
    for path in &test {
        for_each_attempt(path, format, &opts, &cal, &config, &nav_map, |a| {
            let (pts, feat) = (&a.pts, &a.feat);
            let (_, tc) = a.newest();
            n_att += 1;
            let (_, phi) = a.similarity_to_truth();
            let placed = a.placed_on_truth(1.0, phi);
            let (r2t, rmst) = per_channel(&map.map, &placed, feat);
            let mut row = String::new();
            let mut r2m = [f64::NAN; 2];
            for (i, m) in matchers.iter_mut().enumerate() {
                let r = m.match_points(levels, pts, feat, Some(&prior))?;
                let err = (r.position_m[0] - tc[0]).hypot(r.position_m[1] - tc[1]);
                if i == 0 {
                    let moved: Vec<[f64; 2]> = pts.iter().map(|p| r.transform(*p)).collect();
                    r2m = per_channel(&map.map, &moved, feat).0;
                }
                let acc = r.verdict.is_accepted();
                ok[i] += acc as usize;
                ok_near[i] += (acc && err < 1.5) as usize;
                poor[i] += (r.verdict == Verdict::Rejected(mm_gn::RejectReason::PoorFit)) as usize;
                d_expl[i].push(r.explained_fraction);
                if acc {
                    d_err_ok[i].push(err);
                }
                let reason = verdict_name(&r);
                row += &format!(
                    ",{},{:.2},{:.3},{}",
                    acc as u8, err, r.explained_fraction, reason
                );
            }
            writeln!(
                f,
                "{},{:.2},{:.3},{:.3},{:.3},{:.3},{:.3},{:.3}{}",
                a.walk_name, a.event.t_s, r2t[0], r2t[1], rmst[0], rmst[1], r2m[0], r2m[1], row
            )?;
            for c in 0..2 {
                d_r2t[c].push(r2t[c]);
                d_rmst[c].push(rmst[c]);
                d_r2m[c].push(r2m[c]);
            }
            Ok(())
        })?;
    }
    let row = |name: &str, v: &[f64]| {
        let mut w = v.to_vec();
        println!(
            "{name:<28} p10 {:7.3}  p25 {:7.3}  p50 {:7.3}  p75 {:7.3}  p90 {:7.3}",
            pct(&mut w, 0.1),
            pct(&mut w, 0.25),
            pct(&mut w, 0.5),
            pct(&mut w, 0.75),
            pct(&mut w, 0.9)
        );
    };
    println!("{n_att} closed-loop attempts with truth");
    row("R2 m_h at truth", &d_r2t[0]);
    row("R2 m_v at truth", &d_r2t[1]);
    row("RMS m_h at truth (uT)", &d_rmst[0]);
    row("RMS m_v at truth (uT)", &d_rmst[1]);
    row("R2 m_h at the [1,1] match", &d_r2m[0]);
    row("R2 m_v at the [1,1] match", &d_r2m[1]);
    for (i, w) in weights.iter().enumerate() {
        let mut e = d_err_ok[i].clone();
        println!(
            "w {:?}: accepted {} ({} within 1.5 m), PoorFit {}, error of accepted p50 {:.2} m",
            w,
            ok[i],
            ok_near[i],
            poor[i],
            pct(&mut e, 0.5)
        );
        row("  explained", &d_expl[i]);
    }
    Ok(())
}

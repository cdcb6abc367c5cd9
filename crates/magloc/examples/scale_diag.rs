//! Does an along-track scale of the field profile about its newest point make true
//! placements fit better? (`docs/results.md`, `### Scale in the matcher`.)
//!
//! `cargo run --release -p magloc --example scale_diag -- FORMAT OUT --survey A B ..
//! --test C D .. [--config FILE]` runs every test walk through the navigator (closed
//! loop, as `magloc eval`) and, at every closed-loop attempt, takes the sequence just
//! matched and
//! - compares it with the truth (interpolated between the marks at each point's time):
//!   `s_chord`, the truth's oldest-to-newest distance over the sequence's; `s_fit`, the
//!   least-squares similarity (rotation + scale about the newest point, anchored at the
//!   newest truth point) of the sequence onto the truth;
//! - evaluates the explained fraction `1 - SSR/SST` at the truth placement, rigid (the
//!   rotation of the similarity fit, no scale) and with the fitted scale;
//! - matches it (the navigator's matcher settings, an isotropic prior of
//!   `SCALE_DIAG_PRIOR_M`, default 1.5 m) at the filter's placement, with the profile
//!   scaled about its newest point by `s` in 0.85..1.15 (step 0.025): the `s = 1` result
//!   and the cheapest over `s`, each with its explained fraction, verdict and error of
//!   the matched newest point against the truth;
//! - matches it once more with `MatcherConfig::estimate_scale` on (its prior as
//!   configured): explained fraction, verdict, error and the matched scale.
//!
//! Writes `OUT.csv` (one row per attempt) and prints the distributions.
use std::io::Write;

use anyhow::Result;
use fusion::NavMap;
use mag_map::MagMap;
use mm_gn::{Matcher, Prior};

#[path = "common/survey_test.rs"]
mod survey_test;
use survey_test::{survey_test, SurveyTest};
#[path = "common/attempts.rs"]
mod attempts;
use attempts::{for_each_attempt, pct, verdict_name};
#[path = "common/env.rs"]
mod env;
use env::env_f64;

/// `1 - SSR / SST` of `feat` against the map at `pts` (covered points only) and the
/// covered share.
fn explained(map: &MagMap, pts: &[[f64; 2]], feat: &[[f64; 2]]) -> (f64, f64) {
    let (mut ssr, mut s1, mut s2, mut n) = (0.0, [0.0f64; 2], [0.0f64; 2], 0usize);
    for (p, f) in pts.iter().zip(feat) {
        if let Some(s) = map.sample(p[0], p[1]) {
            for c in 0..2 {
                let r = f[c] - f64::from(s.value[c]);
                ssr += r * r;
                s1[c] += f[c];
                s2[c] += f[c] * f[c];
            }
            n += 1;
        }
    }
    if n == 0 {
        return (f64::NAN, 0.0);
    }
    let k = n as f64;
    let sst: f64 = (0..2).map(|c| s2[c] - s1[c] * s1[c] / k).sum();
    (1.0 - ssr / sst, k / pts.len() as f64)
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
    } = survey_test("scale_diag FORMAT OUT --survey LOG.. --test LOG.. [--config FILE]")?;
    let prior_m = env_f64("SCALE_DIAG_PRIOR_M", 1.5);
    let nav_map = NavMap::new(&map.map, &config.navigator.integration);
    let levels = nav_map.levels();
    let mut matcher = Matcher::new(config.navigator.matcher)?;
    let mut scaled_matcher = Matcher::new(mm_gn::MatcherConfig {
        estimate_scale: true,
        ..config.navigator.matcher
    })?;
    let prior = Prior::isotropic(prior_m);
    let scales: Vec<f64> = (0..=12).map(|k| 0.85 + 0.025 * k as f64).collect();
    let mut f = std::fs::File::create(out.with_extension("csv"))?;
    writeln!(
        f,
        "log,t_s,nav_reason,s_chord,s_fit,expl_true_rigid,expl_true_scaled,expl_s1,ok_s1,err_s1,best_s,expl_best,ok_best,err_best,reason_s1,reason_best,expl_est,ok_est,err_est,s_est,reason_est"
    )?;
    // Distributions.
    let (mut d_chord, mut d_fit, mut d_tr, mut d_ts) = (vec![], vec![], vec![], vec![]);
    let (mut d_e1, mut d_eb, mut d_err1, mut d_errb, mut d_bs) =
        (vec![], vec![], vec![], vec![], vec![]);
    let (mut n_att, mut ok1, mut okb, mut ok1_near, mut okb_near) = (0, 0, 0, 0, 0);
    let (mut d_ee, mut d_erre, mut d_se, mut oke, mut oke_near) = (vec![], vec![], vec![], 0, 0);
    for path in &test {
        for_each_attempt(path, format, &opts, &cal, &config, &nav_map, |a| {
            let (pts, feat) = (&a.pts, &a.feat);
            let (c, tc) = a.newest();
            n_att += 1;
            // Chord ratio, and the similarity fit about the newest point.
            let (dx, dy) = (pts[0][0] - c[0], pts[0][1] - c[1]);
            let (tx, ty) = (a.truth[0][0] - tc[0], a.truth[0][1] - tc[1]);
            let s_chord = tx.hypot(ty) / dx.hypot(dy);
            let (s_fit, phi) = a.similarity_to_truth();
            let place = |s: f64| a.placed_on_truth(s, phi);
            let (e_tr, _) = explained(&map.map, &place(1.0), feat);
            let (e_ts, _) = explained(&map.map, &place(s_fit), feat);
            // Matches at the filter's placement, scaled about the newest point.
            let mut res = Vec::with_capacity(scales.len());
            for &s in &scales {
                let sp: Vec<[f64; 2]> = pts
                    .iter()
                    .map(|p| [c[0] + s * (p[0] - c[0]), c[1] + s * (p[1] - c[1])])
                    .collect();
                let m = matcher.match_points(levels, &sp, feat, Some(&prior))?;
                let err = (m.position_m[0] - tc[0]).hypot(m.position_m[1] - tc[1]);
                res.push((s, m, err));
            }
            let me = scaled_matcher.match_points(levels, pts, feat, Some(&prior))?;
            let err_e = (me.position_m[0] - tc[0]).hypot(me.position_m[1] - tc[1]);
            let r1 = &res[6];
            let rb = res
                .iter()
                .filter(|r| r.1.cost.is_finite() && r.1.covered_fraction > 0.0)
                .min_by(|a, b| {
                    let ca = a.1.cost / (a.1.covered_fraction);
                    let cb = b.1.cost / (b.1.covered_fraction);
                    ca.total_cmp(&cb)
                })
                .unwrap_or(r1);
            let ok = |m: &mm_gn::Match| m.verdict.is_accepted() as u8;
            writeln!(
                f,
                "{},{:.2},{},{:.4},{:.4},{:.3},{:.3},{:.3},{},{:.2},{:.3},{:.3},{},{:.2},{},{},{:.3},{},{:.2},{:.4},{}",
                a.walk_name,
                a.event.t_s,
                a.event.reject.map_or("-".to_string(), |r| format!("{r:?}")),
                s_chord,
                s_fit,
                e_tr,
                e_ts,
                r1.1.explained_fraction,
                ok(&r1.1),
                r1.2,
                rb.0,
                rb.1.explained_fraction,
                ok(&rb.1),
                rb.2,
                verdict_name(&r1.1),
                verdict_name(&rb.1),
                me.explained_fraction,
                ok(&me),
                err_e,
                me.scale,
                verdict_name(&me)
            )?;
            d_ee.push(me.explained_fraction);
            d_erre.push(err_e);
            d_se.push(me.scale);
            oke += ok(&me) as usize;
            oke_near += (me.verdict.is_accepted() && err_e < 1.5) as usize;
            d_chord.push(s_chord);
            d_fit.push(s_fit);
            d_tr.push(e_tr);
            d_ts.push(e_ts);
            d_e1.push(r1.1.explained_fraction);
            d_eb.push(rb.1.explained_fraction);
            d_err1.push(r1.2);
            d_errb.push(rb.2);
            d_bs.push(rb.0);
            ok1 += ok(&r1.1) as usize;
            okb += ok(&rb.1) as usize;
            ok1_near += (r1.1.verdict.is_accepted() && r1.2 < 1.5) as usize;
            okb_near += (rb.1.verdict.is_accepted() && rb.2 < 1.5) as usize;
            Ok(())
        })?;
    }
    let row = |name: &str, v: &mut Vec<f64>| {
        let mut w = v.clone();
        println!(
            "{name:<22} p10 {:7.3}  p25 {:7.3}  p50 {:7.3}  p75 {:7.3}  p90 {:7.3}",
            pct(&mut w, 0.1),
            pct(&mut w, 0.25),
            pct(&mut w, 0.5),
            pct(&mut w, 0.75),
            pct(&mut w, 0.9)
        );
    };
    println!("{n_att} closed-loop attempts with truth");
    row("s_chord (truth/seq)", &mut d_chord);
    row("s_fit (similarity)", &mut d_fit);
    row("expl true rigid", &mut d_tr);
    row("expl true scaled", &mut d_ts);
    row("expl match s=1", &mut d_e1);
    row("expl match best s", &mut d_eb);
    row("best s", &mut d_bs);
    row("err match s=1 (m)", &mut d_err1);
    row("err match best s (m)", &mut d_errb);
    row("expl estimate_scale", &mut d_ee);
    row("scale estimate_scale", &mut d_se);
    row("err estimate_scale (m)", &mut d_erre);
    let gain: Vec<f64> = d_ts.iter().zip(&d_tr).map(|(a, b)| a - b).collect();
    row("expl true: scaled-rigid", &mut gain.clone());
    let gainm: Vec<f64> = d_eb.iter().zip(&d_e1).map(|(a, b)| a - b).collect();
    row("expl match: best-s1", &mut gainm.clone());
    println!(
        "accepted: s=1 {ok1} ({ok1_near} within 1.5 m of truth), best s {okb} ({okb_near} within 1.5 m), estimate_scale {oke} ({oke_near} within 1.5 m)"
    );
    println!(
        "expl >= 0.7: true rigid {}, true scaled {}, match s=1 {}, match best s {}, estimate_scale {}",
        d_tr.iter().filter(|&&e| e >= 0.7).count(),
        d_ts.iter().filter(|&&e| e >= 0.7).count(),
        d_e1.iter().filter(|&&e| e >= 0.7).count(),
        d_eb.iter().filter(|&&e| e >= 0.7).count(),
        d_ee.iter().filter(|&&e| e >= 0.7).count()
    );
    Ok(())
}

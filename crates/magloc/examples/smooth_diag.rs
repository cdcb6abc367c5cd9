//! Diagnostic of the offline smoother (`fusion::smoother`): per ground-truth instant of
//! each test walk, the closed-loop error forward (`mm_ins`) and smoothed (translate,
//! similarity), with where the instant lies (in a stretch before a fix, or after the
//! last fix) and how far / long since the stretch's start; per stretch, the jump of its
//! fix against the full correction of the match (`position_m − predicted_m`).
//!
//! `cargo run --release -p magloc --example smooth_diag -- FORMAT OUT.csv --survey LOG..
//! --test LOG.. [--config FILE]`; OUT.csv gets the per-instant rows, stdout a summary.

#[path = "common/survey_test.rs"]
mod survey_test;

use std::io::Write;

use anyhow::Result;
use fusion::metrics::track_position_at;
use fusion::smoother::SmoothMode;
use fusion::Solution;
use magloc::dataset::load_walk;
use magloc::pipeline::run_test_on;

fn main() -> Result<()> {
    let st = survey_test::survey_test("smooth_diag FORMAT OUT.csv --survey LOG.. --test LOG..")?;
    let nav_map = fusion::NavMap::new(&st.map.map, &st.config.navigator.integration);
    let mut out = std::io::BufWriter::new(std::fs::File::create(&st.out)?);
    writeln!(
        out,
        "log,t_s,where,since_fix_s,since_fix_m,err_fwd_m,err_translate_m,err_similarity_m,err_toward_m"
    )?;
    let (mut jumps, mut full) = (0.0, 0.0);
    let mut n_stretch = 0usize;
    let mut n_sim = 0usize;
    for p in &st.test {
        let walk = load_walk(p, st.format, &st.opts)?;
        let cfg = st.map.config_for(&walk, &st.config);
        let run = run_test_on(walk, &nav_map, &st.calibrations, &cfg)?;
        let t = &run.trajectory;
        let tr = t.mm_ins_smoothed(SmoothMode::Translate);
        let sim = t.mm_ins_smoothed(SmoothMode::Similarity);
        let fixes = &t.mm_ins_fix_epochs;
        let accepted: Vec<&fusion::MatchEvent> = t
            .events
            .iter()
            .filter(|e| e.accepted && e.solution == Solution::MmIns)
            .collect();
        // Per stretch: the fix's jump against the match's full correction.
        let mut a = 0;
        for &b in fixes {
            if b == 0 || b <= a {
                continue;
            }
            n_stretch += 1;
            let jump = (t.mm_ins[b].x_m - t.mm_ins[b - 1].x_m)
                .hypot(t.mm_ins[b].y_m - t.mm_ins[b - 1].y_m);
            if let Some(e) = accepted.iter().rev().find(|e| e.t_s <= t.mm_ins[b].t_s) {
                jumps += jump;
                full +=
                    (e.position_m[0] - e.predicted_m[0]).hypot(e.position_m[1] - e.predicted_m[1]);
            }
            if (a..b).any(|k| tr.points[k] != sim.points[k]) {
                n_sim += 1;
            }
            a = b;
        }
        // Cumulative distance along the forward track.
        let mut cum = vec![0.0; t.mm_ins.len()];
        for k in 1..t.mm_ins.len() {
            cum[k] = cum[k - 1]
                + (t.mm_ins[k].x_m - t.mm_ins[k - 1].x_m)
                    .hypot(t.mm_ins[k].y_m - t.mm_ins[k - 1].y_m);
        }
        // The smoothed (translate) track moved further toward the matches: at each fix by
        // BETA of what the output left of the match's full correction, blended linearly
        // (in distance) between fixes and held after the last one.
        let beta: f64 = std::env::var("SMOOTH_DIAG_BETA")
            .ok()
            .and_then(|v| v.parse().ok())
            .unwrap_or(0.0);
        let mut toward = tr.points.clone();
        let mut cum_f = vec![0.0; t.mm_ins.len()];
        for k in 1..t.mm_ins.len() {
            cum_f[k] = cum_f[k - 1]
                + (t.mm_ins[k].x_m - t.mm_ins[k - 1].x_m)
                    .hypot(t.mm_ins[k].y_m - t.mm_ins[k - 1].y_m);
        }
        let residual = |b: usize| -> [f64; 2] {
            let jump = [
                t.mm_ins[b].x_m - t.mm_ins[b - 1].x_m,
                t.mm_ins[b].y_m - t.mm_ins[b - 1].y_m,
            ];
            match accepted.iter().rev().find(|e| e.t_s <= t.mm_ins[b].t_s) {
                Some(e) => [
                    beta * (e.position_m[0] - e.predicted_m[0] - jump[0]),
                    beta * (e.position_m[1] - e.predicted_m[1] - jump[1]),
                ],
                None => [0.0; 2],
            }
        };
        let (mut a, mut ra) = (0usize, [0.0; 2]);
        for &b in fixes.iter().filter(|&&b| b > 0) {
            if b <= a {
                continue;
            }
            let rb = residual(b);
            let len = (cum_f[b - 1] - cum_f[a]).max(1e-9);
            for k in a..b {
                let w = (cum_f[k] - cum_f[a]) / len;
                toward[k].x_m += (1.0 - w) * ra[0] + w * rb[0];
                toward[k].y_m += (1.0 - w) * ra[1] + w * rb[1];
            }
            a = b;
            ra = rb;
        }
        for p in &mut toward[a..] {
            p.x_m += ra[0];
            p.y_m += ra[1];
        }
        for q in run.walk.truth.iter().skip(1) {
            let Some(k) = t.mm_ins.iter().position(|p| p.t_s >= q.t_s) else {
                continue;
            };
            let last_fix = fixes.iter().rev().find(|&&f| f <= k).copied().unwrap_or(0);
            let tail = fixes.last().is_none_or(|&f| k >= f);
            let err = |track: &[fusion::metrics::TrackPoint]| {
                track_position_at(track, q.t_s)
                    .map_or(f64::NAN, |p| (p[0] - q.x_m).hypot(p[1] - q.y_m))
            };
            writeln!(
                out,
                "{},{:.3},{},{:.2},{:.2},{:.3},{:.3},{:.3},{:.3}",
                run.walk.name,
                q.t_s,
                if tail { "tail" } else { "stretch" },
                q.t_s - t.mm_ins[last_fix].t_s,
                cum[k] - cum[last_fix],
                err(&t.mm_ins),
                err(&tr.points),
                err(&sim.points),
                err(&toward)
            )?;
        }
    }
    println!(
        "{n_stretch} stretches, {n_sim} warped by a similarity; fix jumps sum {jumps:.1} m vs the matches' full corrections {full:.1} m"
    );
    Ok(())
}

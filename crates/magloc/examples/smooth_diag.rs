//! Diagnostic of the offline smoother (`fusion::smoother`): per ground-truth instant of
//! each test walk, the closed-loop error forward (`mm_ins`) and smoothed (translate,
//! similarity), with where the instant lies (in a stretch before a fix, or after the
//! last fix) and how far / long since the stretch's start; per stretch, the jump of its
//! fix against the full correction of the match (`position_m − predicted_m`).
//!
//! `cargo run --release -p magloc --example smooth_diag -- FORMAT OUT.csv --survey LOG..
//! --test LOG.. [--config FILE]`; OUT.csv gets the per-instant rows, stdout a summary.
//!
//! Three variants measured beside the library's modes, each with its parameter from the
//! environment: `err_toward_m` (`SMOOTH_DIAG_BETA`, default 0: the translate track moved
//! further toward the matches), `err_power_m` (`SMOOTH_DIAG_POWER`, default 1: the
//! translation with weights `(d / D)^POWER`), `err_chain_m` (`SMOOTH_DIAG_L` metres,
//! default 0: a least-squares smoother over the fix epochs with noisy fixes).

#[path = "common/env.rs"]
mod env;
#[path = "common/survey_test.rs"]
mod survey_test;
use env::env_f64;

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
        "log,t_s,where,since_fix_s,since_fix_m,err_fwd_m,err_translate_m,err_similarity_m,err_toward_m,err_power_m,err_chain_m"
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
        let beta = env_f64("SMOOTH_DIAG_BETA", 0.0);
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
        // The translation with weights (d / D)^POWER instead of d / D (the fix's jump
        // taken as p[b] − p[b − 1]).
        let power = env_f64("SMOOTH_DIAG_POWER", 1.0);
        let mut powered = t.mm_ins.clone();
        let mut a = 0usize;
        for &b in fixes.iter().filter(|&&b| b > 0) {
            if b <= a {
                continue;
            }
            let jump = [
                t.mm_ins[b].x_m - t.mm_ins[b - 1].x_m,
                t.mm_ins[b].y_m - t.mm_ins[b - 1].y_m,
            ];
            let len = (cum_f[b - 1] - cum_f[a]).max(1e-9);
            for k in a..b {
                let w = ((cum_f[k] - cum_f[a]) / len).powf(power);
                powered[k].x_m += w * jump[0];
                powered[k].y_m += w * jump[1];
            }
            a = b;
        }
        let chain = chain_smooth(&t.mm_ins, fixes, &cum_f);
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
                "{},{:.3},{},{:.2},{:.2},{:.3},{:.3},{:.3},{:.3},{:.3},{:.3}",
                run.walk.name,
                q.t_s,
                if tail { "tail" } else { "stretch" },
                q.t_s - t.mm_ins[last_fix].t_s,
                cum[k] - cum[last_fix],
                err(&t.mm_ins),
                err(&tr.points),
                err(&sim.points),
                err(&toward),
                err(&powered),
                err(&chain)
            )?;
        }
    }
    println!(
        "{n_stretch} stretches, {n_sim} warped by a similarity; fix jumps sum {jumps:.1} m vs the matches' full corrections {full:.1} m"
    );
    Ok(())
}

/// A smoother over the fix epochs: the smoothed positions `q_i` at the fixes minimise
/// `Σ |q_i − q_{i−1} − u_i|² / D_i + Σ |q_i − m_i|² / L` (`u_i` the forward stretch's
/// displacement, `D_i` its length, `m_i` the output after fix `i`, `L` =
/// `SMOOTH_DIAG_L` metres: the fix's variance over the drift's per metre; the start
/// fixed), a tridiagonal system per axis; between the fixes the correction is blended
/// linearly in distance, after the last fix held.
#[allow(clippy::needless_range_loop)] // index arithmetic over the fixes
fn chain_smooth(
    p: &[fusion::metrics::TrackPoint],
    fixes: &[usize],
    cum: &[f64],
) -> Vec<fusion::metrics::TrackPoint> {
    let l = env_f64("SMOOTH_DIAG_L", 0.0);
    let f: Vec<usize> = fixes.iter().copied().filter(|&b| b > 0).collect();
    let n = f.len();
    let mut out = p.to_vec();
    if n == 0 {
        return out;
    }
    let starts: Vec<usize> = std::iter::once(0).chain(f.iter().copied()).collect();
    let mut q = vec![[0.0f64; 2]; n + 1];
    q[0] = [p[0].x_m, p[0].y_m];
    for axis in 0..2 {
        let get = |k: usize| if axis == 0 { p[k].x_m } else { p[k].y_m };
        // Stretch i (1..=n): from starts[i-1] to f[i-1] - 1.
        let a: Vec<f64> = (1..=n)
            .map(|i| l / (cum[f[i - 1] - 1] - cum[starts[i - 1]]).max(0.1))
            .collect();
        let u: Vec<f64> = (1..=n)
            .map(|i| get(f[i - 1] - 1) - get(starts[i - 1]))
            .collect();
        let m: Vec<f64> = (1..=n).map(|i| get(f[i - 1])).collect();
        // Unknowns q_1..q_n (index j = i - 1).
        let (mut lo, mut di, mut up, mut rhs) =
            (vec![0.0; n], vec![0.0; n], vec![0.0; n], vec![0.0; n]);
        for j in 0..n {
            let ai = a[j];
            let an = if j + 1 < n { a[j + 1] } else { 0.0 };
            di[j] = ai + an + 1.0;
            rhs[j] = ai * u[j] - if j + 1 < n { an * u[j + 1] } else { 0.0 } + m[j];
            if j == 0 {
                rhs[j] += ai * q[0][axis];
            } else {
                lo[j] = -ai;
            }
            if j + 1 < n {
                up[j] = -an;
            }
        }
        // Thomas.
        for j in 1..n {
            let w = lo[j] / di[j - 1];
            di[j] -= w * up[j - 1];
            rhs[j] -= w * rhs[j - 1];
        }
        let mut x = vec![0.0; n];
        x[n - 1] = rhs[n - 1] / di[n - 1];
        for j in (0..n - 1).rev() {
            x[j] = (rhs[j] - up[j] * x[j + 1]) / di[j];
        }
        for j in 0..n {
            q[j + 1][axis] = x[j];
        }
    }
    for i in 1..=n {
        let (s, b) = (starts[i - 1], f[i - 1]);
        let c0 = [q[i - 1][0] - p[s].x_m, q[i - 1][1] - p[s].y_m];
        let c1 = [q[i][0] - p[b - 1].x_m, q[i][1] - p[b - 1].y_m];
        let len = (cum[b - 1] - cum[s]).max(1e-9);
        for k in s..b {
            let w = if b - 1 > s {
                (cum[k] - cum[s]) / len
            } else {
                1.0
            };
            out[k].x_m += (1.0 - w) * c0[0] + w * c1[0];
            out[k].y_m += (1.0 - w) * c0[1] + w * c1[1];
        }
    }
    let last = f[n - 1];
    let c = [q[n][0] - p[last].x_m, q[n][1] - p[last].y_m];
    for o in &mut out[last..] {
        o.x_m += c[0];
        o.y_m += c[1];
    }
    out
}

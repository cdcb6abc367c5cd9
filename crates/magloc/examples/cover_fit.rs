//! Diagnostic for issue 6: can the survey's coverage (the walkable area) tell the
//! rotation and scale of an ILC test walk's track about its start point, without the
//! truth? `docs/results.md` "What the ILC INS error is made of" fitted them on the truth
//! (an oracle: INS 0.68 × rotation, 0.49 × rotation + scale); here they are fitted on the
//! map alone.
//!
//! `cargo run --release -p magloc --example cover_fit -- DATA_DIR OUT.csv [CONFIG]`
//!
//! Folds as `cargo xtask cv` (ILC site 1 F1 and F2, path files sorted by name, fold k
//! tests the files with index % 5 == k on a map of the others). Per test walk and track
//! (INS, MM/INS as run), a grid of rotations θ and scales s about the start point (the
//! first truth point) is scored by
//!
//! `J(θ, s) = n_eff / σ² · mean_i min(d_i, cap)² + (θ / σ_θ)² + ((s − 1) / σ_s)²`,
//!
//! `d_i` the distance of the transformed track point `i` (one per `COVER_STEP_M` of
//! track) to the nearest covered map node (a chamfer distance transform of the map's
//! support), `n_eff` = track length / `COVER_CORR_M`. Non-causal: one fit on the whole
//! track; causal: the transform used at each truth instant is fitted on the track before
//! it. The oracle is the best (θ, s) on the truth (mean error at the truth instants).
//! Knobs (environment): `COVER_SIGMA_M` (1), `COVER_CAP_M` (3), `COVER_CORR_M` (5),
//! `COVER_STEP_M` (1), `COVER_PRIOR_DEG` (15), `COVER_PRIOR_SCALE` (0.1),
//! `COVER_SCALE` (1: fit the scale; 0: rotation only), `COVER_MAX_M` (∞: the fit frozen
//! after this much track), `COVER_GATE` (0: the fit is used only when its score `J` is
//! this much below the identity's).
//!
//! As a control, the truth itself turned and scaled about its start by the inverse of the
//! INS's oracle transform (all of its error rigid) is fitted the same way.
//!
//! Prints per floor, for all walks and walks ≥ 50 m of truth path, the mean over walks of
//! the per-walk mean error and its ratio to the INS's; writes one CSV line per walk.

use std::io::Write as _;
use std::path::PathBuf;

use anyhow::{Context, Result};
use fusion::metrics::{track_position_at, TrackPoint};
use mag_map::MagMap;
use magloc::dataset::{expand_logs, load_walk, survey_read_options, MagCalibrations};
use magloc::pipeline::{build_survey_map, run_test, PipelineConfig};
use magloc::progress::Progress;
use sensor_log::Format;
#[path = "common/env.rs"]
mod env;
use env::env_f64;

const FOLDS: usize = 5;
const LONG_M: f64 = 50.0;

/// Distance of every map node to the nearest covered node, metres (two-pass chamfer with
/// 1 / √2 steps: within 8 % of Euclidean).
struct DistField {
    ox: f64,
    oy: f64,
    res: f64,
    w: usize,
    h: usize,
    d: Vec<f64>,
}

impl DistField {
    fn new(map: &MagMap) -> Self {
        let (w, h) = (map.width(), map.height());
        let mut d = vec![f64::INFINITY; w * h];
        for j in 0..h {
            for i in 0..w {
                if map.is_covered(i, j) {
                    d[j * w + i] = 0.0;
                }
            }
        }
        let r2 = std::f64::consts::SQRT_2;
        let fwd = [(-1i64, 0i64, 1.0), (0, -1, 1.0), (-1, -1, r2), (1, -1, r2)];
        let relax = |d: &mut Vec<f64>, i: usize, j: usize, steps: &[(i64, i64, f64)]| {
            for &(di, dj, c) in steps {
                let (a, b) = (i as i64 + di, j as i64 + dj);
                if a >= 0 && b >= 0 && (a as usize) < w && (b as usize) < h {
                    let v = d[b as usize * w + a as usize] + c;
                    if v < d[j * w + i] {
                        d[j * w + i] = v;
                    }
                }
            }
        };
        for j in 0..h {
            for i in 0..w {
                relax(&mut d, i, j, &fwd);
            }
        }
        let bwd: Vec<(i64, i64, f64)> = fwd.iter().map(|&(a, b, c)| (-a, -b, c)).collect();
        for j in (0..h).rev() {
            for i in (0..w).rev() {
                relax(&mut d, i, j, &bwd);
            }
        }
        let res = map.resolution_m();
        d.iter_mut().for_each(|v| *v *= res);
        Self {
            ox: map.origin_x_m(),
            oy: map.origin_y_m(),
            res,
            w,
            h,
            d,
        }
    }

    /// Distance at `(x, y)`: the nearest node's, plus the distance outside the lattice.
    fn at(&self, x: f64, y: f64) -> f64 {
        let fi = (x - self.ox) / self.res;
        let fj = (y - self.oy) / self.res;
        let ci = fi.round().clamp(0.0, (self.w - 1) as f64);
        let cj = fj.round().clamp(0.0, (self.h - 1) as f64);
        let out = (fi - ci).abs().max(0.5) - 0.5;
        let out_y = (fj - cj).abs().max(0.5) - 0.5;
        self.d[cj as usize * self.w + ci as usize] + self.res * out.hypot(out_y)
    }
}

/// The (θ, s) grid and the fit's constants.
struct Fit {
    thetas: Vec<f64>,
    scales: Vec<f64>,
    sigma_m: f64,
    cap_m: f64,
    corr_m: f64,
    step_m: f64,
    prior_rad: f64,
    prior_scale: f64,
    /// Track length after which no more points are scored (the fit frozen), metres.
    max_m: f64,
    /// The fit is used only when it scores this much below the identity.
    gate: f64,
}

impl Fit {
    fn from_env() -> Self {
        let thetas = (-45..=45).map(|k| (k as f64).to_radians()).collect();
        let scales = if env_f64("COVER_SCALE", 1.0) > 0.0 {
            (0..=30).map(|k| 0.7 + 0.02 * k as f64).collect()
        } else {
            vec![1.0]
        };
        Self {
            thetas,
            scales,
            sigma_m: env_f64("COVER_SIGMA_M", 1.0),
            cap_m: env_f64("COVER_CAP_M", 3.0),
            corr_m: env_f64("COVER_CORR_M", 5.0),
            step_m: env_f64("COVER_STEP_M", 1.0),
            prior_rad: env_f64("COVER_PRIOR_DEG", 15.0).to_radians(),
            prior_scale: env_f64("COVER_PRIOR_SCALE", 0.1),
            max_m: env_f64("COVER_MAX_M", f64::INFINITY),
            gate: env_f64("COVER_GATE", 0.0),
        }
    }

    fn n(&self) -> usize {
        self.thetas.len() * self.scales.len()
    }

    fn params(&self, k: usize) -> (f64, f64) {
        (
            self.thetas[k / self.scales.len()],
            self.scales[k % self.scales.len()],
        )
    }
}

/// Causal accumulator of the coverage score of one track over the (θ, s) grid.
struct Acc {
    sum: Vec<f64>,
    n: usize,
    arc_m: f64,
    last: Option<[f64; 2]>,
    /// The points scored, relative to the start.
    pts: Vec<[f64; 2]>,
}

impl Acc {
    fn new(fit: &Fit) -> Self {
        Self {
            sum: vec![0.0; fit.n()],
            n: 0,
            arc_m: 0.0,
            last: None,
            pts: Vec::new(),
        }
    }

    /// Adds track point `p` (relative to the start) when it is `step_m` from the last.
    fn push(&mut self, fit: &Fit, df: &DistField, start: [f64; 2], p: [f64; 2]) {
        if let Some(q) = self.last {
            let d = (p[0] - q[0]).hypot(p[1] - q[1]);
            if d < fit.step_m || self.arc_m + d > fit.max_m {
                return;
            }
            self.arc_m += d;
        }
        self.last = Some(p);
        self.pts.push(p);
        self.n += 1;
        for k in 0..fit.n() {
            let (th, s) = fit.params(k);
            let (c, sn) = (th.cos() * s, th.sin() * s);
            let x = start[0] + c * p[0] - sn * p[1];
            let y = start[1] + sn * p[0] + c * p[1];
            self.sum[k] += df.at(x, y).min(fit.cap_m).powi(2);
        }
    }

    /// The best (θ, s) so far, and the mean capped squared distance there and at (0, 1).
    fn best(&self, fit: &Fit) -> (f64, f64) {
        if self.n == 0 {
            return (0.0, 1.0);
        }
        let n_eff = (self.arc_m / fit.corr_m).max(0.0);
        let mut best = (f64::INFINITY, 0.0, 1.0);
        let mut j_identity = f64::INFINITY;
        for k in 0..fit.n() {
            let (th, s) = fit.params(k);
            let j = n_eff / fit.sigma_m.powi(2) * self.sum[k] / self.n as f64
                + (th / fit.prior_rad).powi(2)
                + ((s - 1.0) / fit.prior_scale).powi(2);
            if th.abs() < 1e-9 && (s - 1.0).abs() < 1e-6 {
                j_identity = j;
            }
            if j < best.0 {
                best = (j, th, s);
            }
        }
        if j_identity - best.0 < fit.gate {
            return (0.0, 1.0);
        }
        (best.1, best.2)
    }
}

fn transform(start: [f64; 2], p: [f64; 2], th: f64, s: f64) -> [f64; 2] {
    let (dx, dy) = (p[0] - start[0], p[1] - start[1]);
    let (c, sn) = (th.cos() * s, th.sin() * s);
    [start[0] + c * dx - sn * dy, start[1] + sn * dx + c * dy]
}

fn dist(a: [f64; 2], t: &TrackPoint) -> f64 {
    (a[0] - t.x_m).hypot(a[1] - t.y_m)
}

/// Per-walk results of one track: mean errors as run / fitted whole / causal / oracle,
/// and the fitted and oracle parameters.
struct TrackResult {
    run: f64,
    whole: f64,
    causal: f64,
    oracle: f64,
    whole_ts: (f64, f64),
    oracle_ts: (f64, f64),
    inside_run: f64,
    inside_whole: f64,
    inside_oracle: f64,
    /// Mean capped squared coverage distance of the scored points as run / fitted /
    /// oracle-transformed, m².
    cov: [f64; 3],
}

fn analyse(
    track: &[TrackPoint],
    truth: &[TrackPoint],
    df: &DistField,
    fit: &Fit,
) -> Option<TrackResult> {
    let start = [truth.first()?.x_m, truth[0].y_m];
    let at: Vec<(usize, [f64; 2])> = truth
        .iter()
        .enumerate()
        .skip(1)
        .filter_map(|(i, t)| Some((i, track_position_at(track, t.t_s)?)))
        .collect();
    if at.is_empty() {
        return None;
    }
    let mean_err = |th: f64, s: f64| {
        at.iter()
            .map(|&(i, p)| dist(transform(start, p, th, s), &truth[i]))
            .sum::<f64>()
            / at.len() as f64
    };
    // Causal: walk the track, fit at each truth instant on what came before it.
    let mut acc = Acc::new(fit);
    let mut causal_sum = 0.0;
    let mut ti = 0;
    for p in track {
        while ti < at.len() && truth[at[ti].0].t_s <= p.t_s {
            let (th, s) = acc.best(fit);
            causal_sum += dist(transform(start, at[ti].1, th, s), &truth[at[ti].0]);
            ti += 1;
        }
        acc.push(fit, df, start, [p.x_m - start[0], p.y_m - start[1]]);
    }
    let whole_ts = acc.best(fit);
    while ti < at.len() {
        causal_sum += dist(
            transform(start, at[ti].1, whole_ts.0, whole_ts.1),
            &truth[at[ti].0],
        );
        ti += 1;
    }
    // Oracle: grid then the same grid 10× finer about its best.
    let mut oracle = (f64::INFINITY, 0.0, 1.0);
    for kt in -90..=90 {
        for ks in 0..=50 {
            let (th, s) = ((kt as f64).to_radians(), 0.5 + 0.02 * ks as f64);
            let e = mean_err(th, s);
            if e < oracle.0 {
                oracle = (e, th, s);
            }
        }
    }
    let (_, th0, s0) = oracle;
    for kt in -10..=10 {
        for ks in -10..=10 {
            let (th, s) = (th0 + (kt as f64 * 0.1).to_radians(), s0 + 0.002 * ks as f64);
            let e = mean_err(th, s);
            if e < oracle.0 {
                oracle = (e, th, s);
            }
        }
    }
    let inside = |th: f64, s: f64| {
        let pts: Vec<f64> = track
            .iter()
            .step_by(10)
            .map(|p| {
                let q = transform(start, [p.x_m, p.y_m], th, s);
                df.at(q[0], q[1])
            })
            .collect();
        pts.iter().filter(|&&d| d < 0.5 * df.res).count() as f64 / pts.len().max(1) as f64
    };
    Some(TrackResult {
        run: mean_err(0.0, 1.0),
        whole: mean_err(whole_ts.0, whole_ts.1),
        causal: causal_sum / at.len() as f64,
        oracle: oracle.0,
        whole_ts,
        oracle_ts: (oracle.1, oracle.2),
        inside_run: inside(0.0, 1.0),
        inside_whole: inside(whole_ts.0, whole_ts.1),
        inside_oracle: inside(oracle.1, oracle.2),
        cov: [(0.0, 1.0), whole_ts, (oracle.1, oracle.2)].map(|(th, s)| {
            let (c, sn) = (th.cos() * s, th.sin() * s);
            acc.pts
                .iter()
                .map(|p| {
                    let x = start[0] + c * p[0] - sn * p[1];
                    let y = start[1] + sn * p[0] + c * p[1];
                    df.at(x, y).min(fit.cap_m).powi(2)
                })
                .sum::<f64>()
                / acc.pts.len().max(1) as f64
        }),
    })
}

struct Row {
    floor: &'static str,
    dist_m: f64,
    n: usize,
    ins: TrackResult,
    mm: TrackResult,
    /// The truth with the INS's rigid error ([`main`]).
    rigid: TrackResult,
    /// Truth polyline (every 0.5 m) on a covered node, fraction; its mean capped squared
    /// coverage distance, m².
    truth_cov: (f64, f64),
}

fn main() -> Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let data = PathBuf::from(args.first().context("DATA_DIR")?);
    let out_path = PathBuf::from(args.get(1).context("OUT.csv")?);
    let config = match args.get(2) {
        Some(p) => PipelineConfig::from_path(p.as_ref())?,
        None => PipelineConfig::default(),
    };
    let fit = Fit::from_env();
    let format = Format::Ilc;
    let mut out = std::io::BufWriter::new(std::fs::File::create(&out_path)?);
    writeln!(
        out,
        "floor,fold,log,dist_m,n,ins_run,ins_whole,ins_causal,ins_oracle,ins_fit_deg,ins_fit_s,ins_or_deg,ins_or_s,\
         ins_in_run,ins_in_whole,ins_in_oracle,mm_run,mm_whole,mm_causal,mm_oracle,mm_fit_deg,mm_fit_s,mm_or_deg,mm_or_s,\
         mm_in_run,mm_in_whole,mm_in_oracle"
    )?;
    let progress = Progress::new(false);
    let calibrations = MagCalibrations::default();
    let mut rows = Vec::new();
    for floor in ["F1", "F2"] {
        let dir = data.join("ilc-site1").join(floor).join("path_data_files");
        let files = expand_logs(&[dir], format)?;
        for k in 0..FOLDS {
            let (test, survey): (Vec<_>, Vec<_>) =
                files.iter().enumerate().partition(|(i, _)| i % FOLDS == k);
            let survey: Vec<PathBuf> = survey.into_iter().map(|(_, p)| p.clone()).collect();
            let opts = survey_read_options(format, &survey);
            let map = build_survey_map(&survey, format, &opts, &calibrations, &config, &progress)?;
            let df = DistField::new(&map.map);
            let (x0, y0, x1, y1) = map.map.extent_m();
            eprintln!(
                "{floor} fold {k}: map {} x {} at {} m ({:.0} x {:.0} m), covered {:.3}",
                map.map.width(),
                map.map.height(),
                map.map.resolution_m(),
                x1 - x0,
                y1 - y0,
                map.map.covered_fraction()
            );
            for (_, path) in test {
                let Ok(w) = load_walk(path, format, &opts) else {
                    continue;
                };
                let cfg = map.config_for(&w, &config);
                let Ok(run) = run_test(w, &map.map, &calibrations, &cfg) else {
                    continue;
                };
                let truth = &run.walk.truth;
                let tr = &run.trajectory;
                let dist_m: f64 = truth
                    .windows(2)
                    .map(|p| (p[1].x_m - p[0].x_m).hypot(p[1].y_m - p[0].y_m))
                    .sum();
                let (Some(ins), Some(mm)) = (
                    analyse(&tr.ins, truth, &df, &fit),
                    analyse(&tr.mm_ins, truth, &df, &fit),
                ) else {
                    continue;
                };
                // The truth itself, turned and scaled by the inverse of the INS's oracle
                // transform at the INS track's and the truth's instants: a track whose error is all
                // rigid.
                let start = [truth[0].x_m, truth[0].y_m];
                let (th_o, s_o) = ins.oracle_ts;
                let mut instants: Vec<f64> = tr.ins.iter().map(|p| p.t_s).collect();
                instants.extend(truth.iter().map(|p| p.t_s));
                instants.sort_by(f64::total_cmp);
                instants.dedup();
                let rigid: Vec<TrackPoint> = instants
                    .iter()
                    .filter_map(|&t_s| {
                        let q = track_position_at(truth, t_s)?;
                        let q = transform(start, q, -th_o, 1.0 / s_o);
                        Some(TrackPoint {
                            t_s,
                            x_m: q[0],
                            y_m: q[1],
                        })
                    })
                    .collect();
                let Some(rigid) = analyse(&rigid, truth, &df, &fit) else {
                    continue;
                };
                let n = truth.len() - 1;
                let f = |r: &TrackResult| {
                    format!(
                        "{:.3},{:.3},{:.3},{:.3},{:.1},{:.3},{:.1},{:.3},{:.3},{:.3},{:.3}",
                        r.run,
                        r.whole,
                        r.causal,
                        r.oracle,
                        r.whole_ts.0.to_degrees(),
                        r.whole_ts.1,
                        r.oracle_ts.0.to_degrees(),
                        r.oracle_ts.1,
                        r.inside_run,
                        r.inside_whole,
                        r.inside_oracle
                    )
                };
                writeln!(
                    out,
                    "{floor},{k},{},{dist_m:.1},{n},{},{}",
                    run.walk.name,
                    f(&ins),
                    f(&mm)
                )?;
                rows.push(Row {
                    floor,
                    dist_m,
                    n,
                    ins,
                    mm,
                    rigid,
                    truth_cov: truth_coverage(truth, &df, &fit),
                });
            }
        }
    }
    out.flush()?;
    summary(&rows);
    Ok(())
}

/// Coverage of the truth polyline sampled every 0.5 m: fraction on a covered node, mean
/// capped squared distance.
fn truth_coverage(truth: &[TrackPoint], df: &DistField, fit: &Fit) -> (f64, f64) {
    let mut d = Vec::new();
    for w in truth.windows(2) {
        let len = (w[1].x_m - w[0].x_m).hypot(w[1].y_m - w[0].y_m);
        let n = (len / 0.5).ceil().max(1.0) as usize;
        for k in 0..n {
            let a = k as f64 / n as f64;
            d.push(df.at(
                w[0].x_m + a * (w[1].x_m - w[0].x_m),
                w[0].y_m + a * (w[1].y_m - w[0].y_m),
            ));
        }
    }
    let n = d.len().max(1) as f64;
    (
        d.iter().filter(|&&v| v < 0.5 * df.res).count() as f64 / n,
        d.iter().map(|v| v.min(fit.cap_m).powi(2)).sum::<f64>() / n,
    )
}

/// A per-walk figure of a [`Row`].
type Col = dyn Fn(&Row) -> f64;

fn summary(rows: &[Row]) {
    println!(
        "walk means, m (÷ INS as run); point-weighted in brackets\n\
         set | walks | INS run | INS fit whole | INS fit causal | INS oracle | MM/INS run | MM fit whole | MM fit causal | MM oracle"
    );
    for floor in ["F1", "F2", "all"] {
        for long in [false, true] {
            let sel: Vec<&Row> = rows
                .iter()
                .filter(|r| (floor == "all" || r.floor == floor) && (!long || r.dist_m >= LONG_M))
                .collect();
            if sel.is_empty() {
                continue;
            }
            let m =
                |g: &dyn Fn(&Row) -> f64| sel.iter().map(|r| g(r)).sum::<f64>() / sel.len() as f64;
            let pw = |g: &dyn Fn(&Row) -> f64| {
                sel.iter().map(|r| g(r) * r.n as f64).sum::<f64>()
                    / sel.iter().map(|r| r.n as f64).sum::<f64>()
            };
            let base = m(&|r| r.ins.run);
            let base_pw = pw(&|r| r.ins.run);
            let cols: [&dyn Fn(&Row) -> f64; 8] = [
                &|r| r.ins.run,
                &|r| r.ins.whole,
                &|r| r.ins.causal,
                &|r| r.ins.oracle,
                &|r| r.mm.run,
                &|r| r.mm.whole,
                &|r| r.mm.causal,
                &|r| r.mm.oracle,
            ];
            let cells: Vec<String> = cols
                .iter()
                .map(|g| {
                    format!(
                        "{:.2} ({:.3}) [{:.3}]",
                        m(*g),
                        m(*g) / base,
                        pw(*g) / base_pw
                    )
                })
                .collect();
            println!(
                "{floor}{} | {} | {}",
                if long { " ≥ 50 m" } else { "" },
                sel.len(),
                cells.join(" | ")
            );
        }
    }
    let inside: [(&str, &Col); 6] = [
        ("INS run", &|r| r.ins.inside_run),
        ("INS fit", &|r| r.ins.inside_whole),
        ("INS oracle", &|r| r.ins.inside_oracle),
        ("MM run", &|r| r.mm.inside_run),
        ("MM fit", &|r| r.mm.inside_whole),
        ("MM oracle", &|r| r.mm.inside_oracle),
    ];
    let s: Vec<String> = inside
        .iter()
        .map(|(n, g)| {
            format!(
                "{n} {:.3}",
                rows.iter().map(g).sum::<f64>() / rows.len() as f64
            )
        })
        .collect();
    println!(
        "fraction of track points on a covered node (walk mean): {}",
        s.join(", ")
    );
    let wm = |g: &Col| rows.iter().map(g).sum::<f64>() / rows.len() as f64;
    for floor in ["F1", "F2"] {
        let sel: Vec<&Row> = rows.iter().filter(|r| r.floor == floor).collect();
        let m = |g: &Col| sel.iter().map(|r| g(r)).sum::<f64>() / sel.len() as f64;
        println!(
            "{floor}: truth turned / scaled by the INS's rigid error: as made {:.2} m, fit whole {:.2}, causal {:.2}; \
             on a covered node as made / fit / true {:.3} / {:.3} / {:.3}",
            m(&|r| r.rigid.run),
            m(&|r| r.rigid.whole),
            m(&|r| r.rigid.causal),
            m(&|r| r.rigid.inside_run),
            m(&|r| r.rigid.inside_whole),
            m(&|r| r.rigid.inside_oracle),
        );
    }
    println!(
        "truth on a covered node {:.3}; mean capped sq. coverage distance, m²: truth {:.2}, \
         INS run / fit / oracle {:.2} / {:.2} / {:.2}, MM/INS {:.2} / {:.2} / {:.2}",
        wm(&|r| r.truth_cov.0),
        wm(&|r| r.truth_cov.1),
        wm(&|r| r.ins.cov[0]),
        wm(&|r| r.ins.cov[1]),
        wm(&|r| r.ins.cov[2]),
        wm(&|r| r.mm.cov[0]),
        wm(&|r| r.mm.cov[1]),
        wm(&|r| r.mm.cov[2]),
    );
    println!(
        "walks whose oracle transform scores worse on coverage than the fitted one: INS {:.2}, MM/INS {:.2}",
        wm(&|r| f64::from(u8::from(r.ins.cov[2] > r.ins.cov[1]))),
        wm(&|r| f64::from(u8::from(r.mm.cov[2] > r.mm.cov[1]))),
    );
    let mut dth: Vec<f64> = rows
        .iter()
        .map(|r| (r.ins.whole_ts.0 - r.ins.oracle_ts.0).to_degrees().abs())
        .collect();
    dth.sort_by(f64::total_cmp);
    let mut or: Vec<f64> = rows
        .iter()
        .map(|r| r.ins.oracle_ts.0.to_degrees().abs())
        .collect();
    or.sort_by(f64::total_cmp);
    let p = |v: &[f64], q: f64| v[((v.len() - 1) as f64 * q).round() as usize];
    println!(
        "INS |fit θ − oracle θ| p25/p50/p75 {:.1}/{:.1}/{:.1}°, |oracle θ| {:.1}/{:.1}/{:.1}°",
        p(&dth, 0.25),
        p(&dth, 0.5),
        p(&dth, 0.75),
        p(&or, 0.25),
        p(&or, 0.5),
        p(&or, 0.75)
    );
}

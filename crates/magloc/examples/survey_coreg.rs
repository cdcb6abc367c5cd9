//! Diagnostic: does a survey walk agree better with the map of the other walks when its
//! samples are moved between marks, and does that move them towards the truth?
//! (docs/results.md, `### Survey co-registration`.)
//!
//! `cargo run --release -p magloc --example survey_coreg -- FORMAT LOG... [--config FILE]
//! [--test PATTERN]`
//!
//! With `--test PATTERN` only the held-out check runs: the walks whose name contains
//! `PATTERN` are compared with the map of the others built with and without
//! co-registration.
//!
//! Every log is placed as `magloc eval` places survey samples
//! (`fusion::survey::survey_points`, same calibration), the walks are split into the
//! config's `survey.coregistration.groups` groups (index modulo), and each group is
//! compared with the map of the others (`mag_map::build_map`, the config's grid).
//! Printed (without `--test`):
//! - the segment search of `fusion::coreg::coregister_walk` (p10 / p50 / p90 / p99 of the
//!   along / cross displacement and of the cost ratio);
//! - a leave-one-mark-out check with the marks as truth: each interior mark left out, the
//!   walk placed without it, the merged segment co-registered against the others' map,
//!   and the distance between the mark and the walk's sample nearest to its instant
//!   before and after (mean, p50, p90; by the turn at the mark);
//! - a per-walk mark time lag: the walk's samples placed with every mark moved by τ s
//!   (−2..2, steps 0.25), the mean squared residual against the others' map about each
//!   segment's mean, relative to τ = 0; the best τ per walk and its gain;
//! - the time of the full `fusion::coreg::coregister` on all walks, and of one map build.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::Result;
use fusion::coreg::{coregister, coregister_walk, explained_fraction};
use fusion::metrics::TrackPoint;
use fusion::survey::{survey_points, SamplePlacement};
use mag_map::{build_map, MagMap, SurveyPoint};
use magloc::dataset::{expand_logs, read_options, MagCalibrations, Walk};
use magloc::pipeline::PipelineConfig;
use sensor_log::Format;

#[path = "common/marks.rs"]
mod marks;
use marks::{load_calibrated, turn_deg};

/// Per left-out mark: the turn at it (degrees) and three errors, metres.
type MarkErrors = (f64, f64, f64, f64);

fn quantiles(mut v: Vec<f64>) -> String {
    v.retain(|x| x.is_finite());
    if v.is_empty() {
        return "-".into();
    }
    v.sort_by(f64::total_cmp);
    let q = |p: f64| v[((v.len() - 1) as f64 * p).round() as usize];
    let mean = v.iter().sum::<f64>() / v.len() as f64;
    format!(
        "{:.2} / {:.2} / {:.2} / {:.2} (mean {mean:.2}, n {})",
        q(0.1),
        q(0.5),
        q(0.9),
        q(0.99),
        v.len()
    )
}

/// Mean squared residual against the map about each segment's mean residual, and the
/// number of covered samples.
fn demeaned_cost(map: &MagMap, points: &[SurveyPoint], pl: &[SamplePlacement]) -> (f64, usize) {
    let (mut total, mut n_all) = (0.0, 0usize);
    let mut i = 0;
    while i < points.len() {
        let mut j = i;
        let (mut n, mut s1, mut s2) = (0usize, [0.0f64; 2], 0.0);
        while j < points.len() && pl[j].segment == pl[i].segment {
            if let Some(m) = map.sample(points[j].x_m, points[j].y_m) {
                for (c, s) in s1.iter_mut().enumerate() {
                    let r = f64::from(points[j].value_ut[c]) - f64::from(m.value[c]);
                    *s += r;
                    s2 += r * r;
                }
                n += 1;
            }
            j += 1;
        }
        if n > 0 {
            total += s2 - (s1[0] * s1[0] + s1[1] * s1[1]) / n as f64;
            n_all += n;
        }
        i = j;
    }
    (total / n_all.max(1) as f64, n_all)
}

struct Placed {
    walk: Walk,
    points: Vec<SurveyPoint>,
    placements: Vec<SamplePlacement>,
}

fn main() -> Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let Some(format) = args.first() else {
        anyhow::bail!("usage: survey_coreg FORMAT LOG... [--config FILE]");
    };
    let format: Format = format.parse().map_err(|e| anyhow::anyhow!("{e}"))?;
    let mut logs = Vec::new();
    let mut config = PipelineConfig::default();
    let mut test_pattern: Option<String> = None;
    let mut it = args[1..].iter();
    while let Some(a) = it.next() {
        if a == "--test" {
            test_pattern = it.next().cloned();
        } else if a == "--config" {
            let Some(p) = it.next() else {
                anyhow::bail!("--config needs a file");
            };
            config = PipelineConfig::from_path(std::path::Path::new(p))?;
        } else {
            logs.push(PathBuf::from(a));
        }
    }
    let mut coreg = config.survey.coregistration.clone();
    coreg.enabled = true;
    let logs = expand_logs(&logs, format)?;
    let opts = read_options(format, logs.first().map(|p| p.as_path()))?;
    let calibrations = MagCalibrations::default();
    let mut pdr = config.navigator.pdr.clone();
    pdr.mag_bias_ut = [0.0; 3];
    let place_with = |walk: &Walk,
                      marks: &[TrackPoint],
                      survey: &fusion::survey::SurveyConfig|
     -> Result<Option<(Vec<SurveyPoint>, Vec<SamplePlacement>)>> {
        Ok(
            match survey_points(&walk.imu, &walk.mag, marks, &pdr, survey)? {
                Ok((p, r)) => Some((p, r.placements)),
                Err(_) => None,
            },
        )
    };
    let place = |walk: &Walk, marks: &[TrackPoint]| place_with(walk, marks, &config.survey);
    let mut track_survey = config.survey.clone();
    track_survey.interpolation = fusion::survey::Interpolation::Track;
    // Leave-one-mark-out, distance against track placement of the merged segment, and
    // the one of the two the others' map prefers: (turn, distance, track, picked).
    let mut lomo_pick: Vec<MarkErrors> = Vec::new();
    let mut walks: Vec<Placed> = Vec::new();
    for path in &logs {
        let Some(walk) = load_calibrated(path, format, &opts, &calibrations) else {
            continue;
        };
        if let Some((points, placements)) = place(&walk, &walk.marks)? {
            walks.push(Placed {
                walk,
                points,
                placements,
            });
        }
    }
    if let Some(pattern) = &test_pattern {
        return held_out_check(&walks, pattern, &config, &coreg);
    }
    let n = walks.len();
    let groups = coreg.groups.clamp(2, n.max(2));
    println!("{n} walks, {groups} groups");
    let (mut along, mut cross, mut ratio) = (Vec::new(), Vec::new(), Vec::new());
    // Leave-one-mark-out: (turn deg, error before, error after, error after along only).
    let mut lomo: Vec<MarkErrors> = Vec::new();
    let lags: Vec<f64> = (-8..=8).map(|k| k as f64 * 0.25).collect();
    let mut lag_curves: Vec<Vec<f64>> = Vec::new();
    let mut along_only = coreg.clone();
    along_only.cross_track = false;
    let mut with_cross = coreg.clone();
    with_cross.cross_track = true;
    let mut build_s = Vec::new();
    let mut explained = Vec::new();
    for g in 0..groups {
        let others: Vec<&[SurveyPoint]> = (0..n)
            .filter(|w| w % groups != g)
            .map(|w| walks[w].points.as_slice())
            .collect();
        let t0 = Instant::now();
        let (map, _) = build_map(&others, &config.grid)?;
        build_s.push(t0.elapsed().as_secs_f64());
        for w in (0..n).filter(|w| w % groups == g) {
            let p = &walks[w];
            explained.push(explained_fraction(&map, &p.points, &p.placements));
            let (_, shifts) = coregister_walk(&map, &p.points, &p.placements, &coreg);
            for s in &shifts {
                along.push(s.along_m);
                cross.push(s.cross_m);
                ratio.push(s.cost_ratio);
            }
            let marks = &p.walk.marks;
            for i in 1..marks.len().saturating_sub(1) {
                let (a, m, b) = (marks[i - 1], marks[i], marks[i + 1]);
                if (b.x_m - a.x_m).hypot(b.y_m - a.y_m) < 0.3
                    || (m.x_m - a.x_m).hypot(m.y_m - a.y_m) < 0.3
                    || (b.x_m - m.x_m).hypot(b.y_m - m.y_m) < 0.3
                {
                    continue;
                }
                let mut without: Vec<TrackPoint> = marks.clone();
                without.remove(i);
                let Some((pts, pl)) = place(&p.walk, &without)? else {
                    continue;
                };
                let Some(k) =
                    (0..pts.len())
                        .filter(|&k| pl[k].segment == i - 1)
                        .min_by(|&x, &y| {
                            (pl[x].t_s - m.t_s)
                                .abs()
                                .total_cmp(&(pl[y].t_s - m.t_s).abs())
                        })
                else {
                    continue;
                };
                if (pl[k].t_s - m.t_s).abs() > 0.1 {
                    continue;
                }
                let err = |q: &SurveyPoint| (q.x_m - m.x_m).hypot(q.y_m - m.y_m);
                let (moved, _) = coregister_walk(&map, &pts, &pl, &with_cross);
                let (moved_along, _) = coregister_walk(&map, &pts, &pl, &along_only);
                let turn = turn_deg(&a, &m, &b);
                lomo.push((turn, err(&pts[k]), err(&moved[k]), err(&moved_along[k])));
                if let Some((tp, tpl)) = place_with(&p.walk, &without, &track_survey)? {
                    if tp.len() == pts.len() {
                        let seg_cost = |q: &[SurveyPoint]| {
                            let (qs, ps): (Vec<SurveyPoint>, Vec<SamplePlacement>) = q
                                .iter()
                                .zip(&tpl)
                                .filter(|(_, l)| l.segment == i - 1)
                                .map(|(a, l)| (*a, *l))
                                .unzip();
                            demeaned_cost(&map, &qs, &ps).0
                        };
                        let (cd, ct) = (seg_cost(&pts), seg_cost(&tp));
                        let (ed, et) = (err(&pts[k]), err(&tp[k]));
                        lomo_pick.push((turn, ed, et, if ct < cd { et } else { ed }));
                    }
                }
            }
            // Mark time lag.
            let mut curve = Vec::new();
            for &tau in &lags {
                let shifted: Vec<TrackPoint> = marks
                    .iter()
                    .map(|m| TrackPoint {
                        t_s: m.t_s + tau,
                        ..*m
                    })
                    .collect();
                let c = match place(&p.walk, &shifted)? {
                    Some((pts, pl)) => {
                        let (c, nc) = demeaned_cost(&map, &pts, &pl);
                        if nc >= 50 {
                            c
                        } else {
                            f64::NAN
                        }
                    }
                    None => f64::NAN,
                };
                curve.push(c);
            }
            lag_curves.push(curve);
        }
    }
    println!("map build s (one group's map): {}", quantiles(build_s));
    println!("explained fraction per walk: {}", quantiles(explained));
    println!("segment search, p10 / p50 / p90 / p99:");
    println!("  along m:     {}", quantiles(along.clone()));
    println!(
        "  |along| m:   {}",
        quantiles(along.iter().map(|v| v.abs()).collect())
    );
    println!("  cross m:     {}", quantiles(cross.clone()));
    println!(
        "  |cross| m:   {}",
        quantiles(cross.iter().map(|v| v.abs()).collect())
    );
    println!("  cost ratio:  {}", quantiles(ratio));
    for (label, lo, hi) in [
        ("all marks", 0.0, 181.0),
        ("straight through (turn < 20°)", 0.0, 20.0),
        ("turning (≥ 45°)", 45.0, 181.0),
    ] {
        let sel: Vec<&MarkErrors> = lomo.iter().filter(|e| e.0 >= lo && e.0 < hi).collect();
        println!("leave-one-mark-out, {label}:");
        println!(
            "  placed:        {}",
            quantiles(sel.iter().map(|e| e.1).collect())
        );
        println!(
            "  along + cross: {}",
            quantiles(sel.iter().map(|e| e.2).collect())
        );
        println!(
            "  along only:    {}",
            quantiles(sel.iter().map(|e| e.3).collect())
        );
        let better = sel.iter().filter(|e| e.3 < e.1 - 0.1).count();
        let worse = sel.iter().filter(|e| e.3 > e.1 + 0.1).count();
        println!("  along only better by > 0.1 m: {better}, worse: {worse}");
    }
    for (label, lo, hi) in [
        ("straight through (turn < 20°)", 0.0, 20.0),
        ("turning (≥ 45°)", 45.0, 181.0),
    ] {
        let sel: Vec<&MarkErrors> = lomo_pick.iter().filter(|e| e.0 >= lo && e.0 < hi).collect();
        let mean = |f: &dyn Fn(&MarkErrors) -> f64| {
            sel.iter().map(|e| f(e)).sum::<f64>() / sel.len().max(1) as f64
        };
        println!(
            "leave-one-mark-out, {label}, {} marks: mean error distance {:.2}, track {:.2}, \
             the one the others' map prefers {:.2}, the better of the two {:.2}",
            sel.len(),
            mean(&|e| e.1),
            mean(&|e| e.2),
            mean(&|e| e.3),
            mean(&|e| e.1.min(e.2))
        );
    }
    // Lag: cost relative to τ = 0, pooled (median over walks) and per-walk best.
    let zero = lags.iter().position(|&t| t == 0.0).unwrap_or(0);
    let mut rel_by_lag: Vec<Vec<f64>> = vec![Vec::new(); lags.len()];
    let (mut best_tau, mut best_gain) = (Vec::new(), Vec::new());
    for c in &lag_curves {
        if !c[zero].is_finite() || c[zero] <= 0.0 {
            continue;
        }
        for (k, v) in c.iter().enumerate() {
            rel_by_lag[k].push(v / c[zero]);
        }
        if let Some((k, v)) = c
            .iter()
            .enumerate()
            .filter(|(_, v)| v.is_finite())
            .min_by(|x, y| x.1.total_cmp(y.1))
        {
            best_tau.push(lags[k]);
            best_gain.push(v / c[zero]);
        }
    }
    println!("mark time lag τ s: median over walks of cost(τ) / cost(0):");
    for (t, v) in lags.iter().zip(&rel_by_lag) {
        let mut v: Vec<f64> = v.iter().copied().filter(|x| x.is_finite()).collect();
        v.sort_by(f64::total_cmp);
        let med = v.get(v.len() / 2).copied().unwrap_or(f64::NAN);
        println!("  {t:+.2}: {med:.3} ({} walks)", v.len());
    }
    println!("  best τ per walk s: {}", quantiles(best_tau));
    println!("  its cost ratio:    {}", quantiles(best_gain));
    let t0 = Instant::now();
    let tracks: Vec<Vec<SurveyPoint>> = walks.iter().map(|p| p.points.clone()).collect();
    let placements: Vec<Vec<SamplePlacement>> =
        walks.iter().map(|p| p.placements.clone()).collect();
    let (moved, report) = coregister(&tracks, &placements, &config.grid, &coreg)?;
    println!(
        "coregister: {:.2} s, {} maps, {} of {} segments searched",
        t0.elapsed().as_secs_f64(),
        report.maps_built,
        report.searched,
        report.segments
    );
    // Synthetic logs carry dense truth: the samples' position error before and after.
    let (mut before, mut after) = (Vec::new(), Vec::new());
    for (w, p) in walks.iter().enumerate() {
        let truth = &p.walk.truth;
        if truth.len() < 5 * p.walk.marks.len().max(2) {
            continue;
        }
        for (k, pl) in p.placements.iter().enumerate() {
            let i = truth.partition_point(|t| t.t_s <= pl.t_s);
            let (Some(a), Some(b)) = (i.checked_sub(1).and_then(|j| truth.get(j)), truth.get(i))
            else {
                continue;
            };
            let u = if b.t_s > a.t_s {
                (pl.t_s - a.t_s) / (b.t_s - a.t_s)
            } else {
                0.0
            };
            let (x, y) = (a.x_m + u * (b.x_m - a.x_m), a.y_m + u * (b.y_m - a.y_m));
            before.push((p.points[k].x_m - x).hypot(p.points[k].y_m - y));
            after.push((moved[w][k].x_m - x).hypot(moved[w][k].y_m - y));
        }
    }
    if !before.is_empty() {
        println!(
            "dense truth: sample position error m, placed:        {}",
            quantiles(before)
        );
        println!(
            "dense truth: sample position error m, co-registered: {}",
            quantiles(after)
        );
    }
    Ok(())
}

/// `--test PATTERN`: the walks whose name contains `PATTERN` are held out; the map of the
/// others is built with and without co-registration, and the held-out walks (placed by
/// the survey rules, so with their own placement error) are compared with both maps
/// (`fusion::coreg::explained_fraction`, and the segment-demeaned mean squared residual).
fn held_out_check(
    walks: &[Placed],
    pattern: &str,
    config: &PipelineConfig,
    coreg: &fusion::coreg::CoregConfig,
) -> Result<()> {
    let (test, survey): (Vec<&Placed>, Vec<&Placed>) =
        walks.iter().partition(|p| p.walk.name.contains(pattern));
    let tracks: Vec<Vec<SurveyPoint>> = survey.iter().map(|p| p.points.clone()).collect();
    let placements: Vec<Vec<SamplePlacement>> =
        survey.iter().map(|p| p.placements.clone()).collect();
    let t0 = Instant::now();
    let (moved, report) = coregister(&tracks, &placements, &config.grid, coreg)?;
    let coreg_s = t0.elapsed().as_secs_f64();
    let (plain, _) = build_map(&tracks, &config.grid)?;
    let (better, _) = build_map(&moved, &config.grid)?;
    let (mut e0, mut e1, mut c_ratio) = (Vec::new(), Vec::new(), Vec::new());
    for p in &test {
        let a = explained_fraction(&plain, &p.points, &p.placements);
        let b = explained_fraction(&better, &p.points, &p.placements);
        let (c0, _) = demeaned_cost(&plain, &p.points, &p.placements);
        let (c1, _) = demeaned_cost(&better, &p.points, &p.placements);
        e0.push(a);
        e1.push(b);
        c_ratio.push(c1 / c0);
    }
    let moved_m: Vec<f64> = report.shifts.iter().map(|s| s.along_m.abs()).collect();
    println!(
        "{} survey walks, {} held out ({pattern}); co-registration {coreg_s:.2} s, {} maps, \
         {} of {} segments searched, |along| m {}",
        survey.len(),
        test.len(),
        report.maps_built,
        report.searched,
        report.segments,
        quantiles(moved_m)
    );
    println!(
        "  held-out explained, placed map:        {}",
        quantiles(e0.clone())
    );
    println!(
        "  held-out explained, co-registered map: {}",
        quantiles(e1.clone())
    );
    println!(
        "  per walk difference:                   {}",
        quantiles(e1.iter().zip(&e0).map(|(b, a)| b - a).collect())
    );
    println!(
        "  residual ratio co-registered / placed: {}",
        quantiles(c_ratio)
    );
    Ok(())
}

//! The field's direction as a check of the closed loop's match candidates
//! (`docs/results.md`, `### The field's direction as a check of match candidates`).
//!
//! `cargo run --release -p magloc --example dir_disc -- FORMAT OUT --survey A B ..
//! --test C D .. --config FILE` (the config must switch the direction map on:
//! `navigator.integration.field_heading.sigma_deg` > 0; the navigator itself runs with
//! it off, as the defaults) runs every test walk through the navigator (closed loop, as
//! `magloc eval`) and writes `OUT.csv`, one row per closed-loop attempt with a candidate
//! (`Navigator::last_closed_candidate`): verdict, truth error of the candidate (as
//! `disc_diag`), its turn and position σ, and the direction residual of the window under
//! three placements:
//! - `cand_*`: the candidate's transform: each point's measured horizontal n-frame field
//!   (closed-loop INS attitude, 1 s mean about the point's instant, turned by every
//!   correction the navigator has since applied to the window) turned by the candidate's
//!   `dphi`, against the direction map at the placed point;
//! - `filt_*`: the window where the filter has it (no turn);
//! - `truth_*`: at the truth positions, the field turned by the window's best rotation
//!   onto the truth (what a right candidate could at best show).
//!
//! Two oracle columns (the truth known): `cand_omed`, the candidate's median |d| less
//! the window's own mean d at the truth (`truth_mean`: what a perfect per-window debias
//! would leave), and `ideal_med`, the candidate's residual without measurement noise
//! (the map's direction at the truth against the map's at the placed points, with the
//! candidate's turn against the window's rotation to the truth, `truth_turn_deg`).
//!
//! Each gives `n` (points on the direction map), `cov` (their share), `med` (median
//! |d|, °), `wmean` (mean |d| weighted by the map's strength, °), `mean` (the
//! strength-weighted circular mean of d, °) and `spread` (median |d − mean|, °).
//! Refused candidates are placed on the window as it is after the attempt (exact); an
//! accepted one on the window as it was before the input (without its newest point),
//! with the fields as they were then.
use std::io::Write;

use anyhow::Result;
use fusion::field_heading::{direction_error_rad, map_direction};
use fusion::metrics::track_position_at;
use fusion::{initial_state, merge_inputs, NavInput, NavMap, Navigator, Solution};
use mag_map::MagMap;
use magloc::dataset::load_walk;

#[path = "common/attempts.rs"]
#[allow(dead_code)]
mod attempts;
use attempts::verdict_name;

#[path = "common/survey_test.rs"]
mod survey_test;
use survey_test::{survey_test, SurveyTest};

/// Half the averaging span of the measured field about a point's instant, s.
const HALF_SPAN_S: f64 = 0.5;

/// Direction residual statistics of one placement.
struct Stats {
    n: usize,
    cov: f64,
    med: f64,
    wmean: f64,
    mean: f64,
    spread: f64,
}

impl Stats {
    fn nan() -> Self {
        Stats {
            n: 0,
            cov: 0.0,
            med: f64::NAN,
            wmean: f64::NAN,
            mean: f64::NAN,
            spread: f64::NAN,
        }
    }

    fn row(&self) -> String {
        format!(
            "{},{:.3},{:.2},{:.2},{:.2},{:.2}",
            self.n, self.cov, self.med, self.wmean, self.mean, self.spread
        )
    }
}

fn median(v: &mut [f64]) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

fn rotate(v: [f64; 2], a_rad: f64) -> [f64; 2] {
    let (s, c) = a_rad.sin_cos();
    [c * v[0] - s * v[1], s * v[0] + c * v[1]]
}

/// The mean of the stored n-frame fields `(t_s, [b_E, b_N])` (sorted by time) within
/// [`HALF_SPAN_S`] of `t_s`.
fn field_at(store: &[(f64, [f64; 2])], t_s: f64) -> Option<[f64; 2]> {
    let lo = store.partition_point(|(t, _)| *t < t_s - HALF_SPAN_S);
    let (mut s, mut n) = ([0.0f64; 2], 0usize);
    for (t, f) in &store[lo..] {
        if *t > t_s + HALF_SPAN_S {
            break;
        }
        s[0] += f[0];
        s[1] += f[1];
        n += 1;
    }
    (n > 0).then(|| [s[0] / n as f64, s[1] / n as f64])
}

/// The residual statistics of fields `fields` (already turned) at `pts` on `dir`.
fn stats(dir: &MagMap, pts: &[[f64; 2]], fields: &[Option<[f64; 2]>]) -> Stats {
    let mut d = Vec::new();
    for (p, f) in pts.iter().zip(fields) {
        let Some(f) = f else { continue };
        let Some((m, strength, _)) = map_direction(dir, p[0], p[1]) else {
            continue;
        };
        if let Some(e) = direction_error_rad(*f, m) {
            d.push((e, strength));
        }
    }
    if d.is_empty() {
        return Stats::nan();
    }
    let w: f64 = d.iter().map(|x| x.1).sum();
    let wmean = d.iter().map(|x| x.0.abs() * x.1).sum::<f64>() / w;
    let (sn, cs) = d.iter().fold((0.0, 0.0), |(a, b), x| {
        (a + x.1 * x.0.sin(), b + x.1 * x.0.cos())
    });
    let mean = sn.atan2(cs);
    let mut abs: Vec<f64> = d.iter().map(|x| x.0.abs()).collect();
    let mut dev: Vec<f64> = d
        .iter()
        .map(|x| {
            let e = x.0 - mean;
            e.sin().atan2(e.cos()).abs()
        })
        .collect();
    Stats {
        n: d.len(),
        cov: d.len() as f64 / pts.len() as f64,
        med: median(&mut abs).to_degrees(),
        wmean: wmean.to_degrees(),
        mean: mean.to_degrees(),
        spread: median(&mut dev).to_degrees(),
    }
}

/// The median |d − `offset_deg`| (°) of the fields `fields` at `pts` on `dir`: the
/// residual with the window's own mean at the truth removed (an oracle debias).
fn debiased_median(
    dir: &MagMap,
    pts: &[[f64; 2]],
    fields: &[Option<[f64; 2]>],
    offset_deg: f64,
) -> f64 {
    let off = offset_deg.to_radians();
    let mut d: Vec<f64> = pts
        .iter()
        .zip(fields)
        .filter_map(|(p, f)| {
            let (m, _, _) = map_direction(dir, p[0], p[1])?;
            let e = direction_error_rad((*f)?, m)? - off;
            Some(e.sin().atan2(e.cos()).abs())
        })
        .collect();
    median(&mut d).to_degrees()
}

/// The noise-free residual of a placement: the median over the points of
/// |θ_map(truth) − θ_map(placed) + `dphi_rad` − `a_truth_rad`| (°), what the candidate's
/// residual would be if the measured field were the map's at the truth turned by the
/// window's rotation to the truth.
fn ideal_median(
    dir: &MagMap,
    placed: &[[f64; 2]],
    truth: &[[f64; 2]],
    dphi_rad: f64,
    a_truth_rad: f64,
) -> f64 {
    let angle = |p: &[f64; 2]| map_direction(dir, p[0], p[1]).map(|(m, _, _)| m[1].atan2(m[0]));
    let mut d: Vec<f64> = placed
        .iter()
        .zip(truth)
        .filter_map(|(p, t)| {
            let e = angle(t)? - angle(p)? + dphi_rad - a_truth_rad;
            Some(e.sin().atan2(e.cos()).abs())
        })
        .collect();
    median(&mut d).to_degrees()
}

/// The least-squares rotation of `pts` onto `truth` (about their means), rad.
fn rotation_to(pts: &[[f64; 2]], truth: &[[f64; 2]]) -> f64 {
    let n = pts.len() as f64;
    let mean = |v: &[[f64; 2]]| {
        let s = v.iter().fold([0.0, 0.0], |a, p| [a[0] + p[0], a[1] + p[1]]);
        [s[0] / n, s[1] / n]
    };
    let (c, tc) = (mean(pts), mean(truth));
    let (mut re, mut im) = (0.0f64, 0.0f64);
    for (p, t) in pts.iter().zip(truth) {
        let (ux, uy) = (p[0] - c[0], p[1] - c[1]);
        let (vx, vy) = (t[0] - tc[0], t[1] - tc[1]);
        re += ux * vx + uy * vy;
        im += ux * vy - uy * vx;
    }
    im.atan2(re)
}

fn main() -> Result<()> {
    let SurveyTest {
        format,
        out,
        mut config,
        opts,
        calibrations: cal,
        map,
        test,
        ..
    } = survey_test("dir_disc FORMAT OUT --survey LOG.. --test LOG.. --config FILE")?;
    let Some(dir) = map.direction.as_ref() else {
        anyhow::bail!("no direction map: set navigator.integration.field_heading.sigma_deg > 0");
    };
    // The navigator runs as the defaults: no field-heading aid.
    config.navigator.integration.field_heading.sigma_deg = 0.0;
    let nav_map = NavMap::new(&map.map, &config.navigator.integration);
    let mut f = std::fs::File::create(out.with_extension("csv"))?;
    let cols = |p: &str| {
        ["n", "cov", "med", "wmean", "mean", "spread"]
            .iter()
            .map(|c| format!("{p}_{c}"))
            .collect::<Vec<_>>()
            .join(",")
    };
    writeln!(
        f,
        "log,t_s,accepted,reason,expl,sigma_m,cand_err,turn_deg,{},{},{},cand_omed,ideal_med,truth_turn_deg",
        cols("cand"),
        cols("filt"),
        cols("truth")
    )?;
    for path in &test {
        let mut walk = load_walk(path, format, &opts)?;
        let (bias, _) = cal.bias_for(&walk);
        walk.remove_mag_bias(bias);
        let Some(init) = initial_state(&walk.truth, config.init_baseline_m) else {
            continue;
        };
        let mut nav_cfg = config.navigator.clone();
        nav_cfg.pdr.mag_bias_ut = [0.0; 3];
        let mut nav = Navigator::on(&nav_map, nav_cfg, init)?;
        nav.set_matching(false);
        let t0 = walk.truth[0].t_s;
        let mut positioning = false;
        let mut seen = 0usize;
        // The measured horizontal n-frame field of every magnetometer sample, µT, turned
        // by the corrections the navigator applied to the window since.
        let mut store: Vec<(f64, [f64; 2])> = Vec::new();
        for input in merge_inputs(&walk.imu, &walk.mag) {
            if !positioning && input.t_s() >= t0 {
                nav.reset_pose(init.pos_n_m, init.heading_rad)?;
                nav.set_matching(true);
                positioning = true;
                store.clear();
            }
            let before: Vec<(f64, [f64; 2])> = nav
                .closed_sequence()
                .iter()
                .map(|q| (q.t_s, q.position_m))
                .collect();
            if let NavInput::Mag(m) = &input {
                if let Some(ins) = nav.closed_loop().ins() {
                    let c = ins.c_nb();
                    let b = m.field_ut;
                    let row = |r: usize| c[(r, 0)] * b[0] + c[(r, 1)] * b[1] + c[(r, 2)] * b[2];
                    if store.last().is_none_or(|l| l.0 <= m.t_s) {
                        store.push((m.t_s, [row(0), row(1)]));
                    }
                }
            }
            nav.push(&input)?;
            let events = nav.events();
            let new_event = if events.len() > seen {
                let e = events[seen..]
                    .iter()
                    .rev()
                    .find(|e| e.solution == Solution::MmIns)
                    .cloned();
                seen = events.len();
                e
            } else {
                None
            };
            if let (Some(event), Some((m, _filt))) = (new_event, nav.last_closed_candidate()) {
                let tc = m.t_s.and_then(|t| track_position_at(&walk.truth, t));
                if let Some(tc) = tc {
                    let window: Vec<(f64, [f64; 2])> = if event.accepted {
                        before.clone()
                    } else {
                        nav.closed_sequence()
                            .iter()
                            .map(|q| (q.t_s, q.position_m))
                            .collect()
                    };
                    let raw: Vec<[f64; 2]> = window.iter().map(|w| w.1).collect();
                    let fields: Vec<Option<[f64; 2]>> =
                        window.iter().map(|w| field_at(&store, w.0)).collect();
                    let rigid = m.rigid();
                    let dphi = m.xi[2];
                    let placed: Vec<[f64; 2]> = raw.iter().map(|p| rigid.apply(*p)).collect();
                    let turned: Vec<Option<[f64; 2]>> =
                        fields.iter().map(|v| v.map(|v| rotate(v, dphi))).collect();
                    let cand = stats(dir, &placed, &turned);
                    let filt = stats(dir, &raw, &fields);
                    let truth: Option<Vec<[f64; 2]>> = window
                        .iter()
                        .map(|w| track_position_at(&walk.truth, w.0))
                        .collect();
                    let (tr, omed, ideal, a_truth) = match truth {
                        Some(tp) if raw.len() >= 2 => {
                            let a = rotation_to(&raw, &tp);
                            let t_turned: Vec<Option<[f64; 2]>> =
                                fields.iter().map(|v| v.map(|v| rotate(v, a))).collect();
                            let tr = stats(dir, &tp, &t_turned);
                            let omed = debiased_median(dir, &placed, &turned, tr.mean);
                            let ideal = ideal_median(dir, &placed, &tp, dphi, a);
                            (tr, omed, ideal, a)
                        }
                        _ => (Stats::nan(), f64::NAN, f64::NAN, f64::NAN),
                    };
                    let sigma = m.axis_sigma_max_m();
                    let reason = verdict_name(m);
                    writeln!(
                        f,
                        "{},{:.2},{},{},{:.3},{:.3},{:.2},{:.2},{},{},{},{:.2},{:.2},{:.2}",
                        walk.name,
                        event.t_s,
                        event.accepted as u8,
                        reason,
                        m.explained_fraction,
                        sigma,
                        (m.position_m[0] - tc[0]).hypot(m.position_m[1] - tc[1]),
                        dphi.to_degrees(),
                        cand.row(),
                        filt.row(),
                        tr.row(),
                        omed,
                        ideal,
                        a_truth.to_degrees()
                    )?;
                }
            }
            // Any correction the navigator applied to the window this input: turn the
            // stored fields with it (the window's oldest-to-newest chord of the points
            // that were there before).
            let after: Vec<(f64, [f64; 2])> = nav
                .closed_sequence()
                .iter()
                .map(|q| (q.t_s, q.position_m))
                .collect();
            // `after` is `before` less its oldest points plus new ones, unless cleared.
            let common: Vec<([f64; 2], [f64; 2])> = match after.first() {
                Some(a0) => {
                    let i = before.partition_point(|b| b.0 < a0.0);
                    before[i..]
                        .iter()
                        .zip(&after)
                        .take_while(|(b, a)| b.0 == a.0)
                        .map(|(b, a)| (b.1, a.1))
                        .collect()
                }
                None => Vec::new(),
            };
            if common.len() >= 2 {
                let (o0, n0) = common[0];
                let (o1, n1) = common[common.len() - 1];
                let moved = common
                    .iter()
                    .any(|(o, n)| (o[0] - n[0]).abs() + (o[1] - n[1]).abs() > 1e-9);
                if moved {
                    let a_old = (o1[1] - o0[1]).atan2(o1[0] - o0[0]);
                    let a_new = (n1[1] - n0[1]).atan2(n1[0] - n0[0]);
                    let da = a_new - a_old;
                    for s in store.iter_mut() {
                        s.1 = rotate(s.1, da);
                    }
                }
            }
        }
    }
    Ok(())
}

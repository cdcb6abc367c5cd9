//! Discriminators for the closed loop's match candidates (`docs/results.md`, `### A
//! discriminator for refused matches`).
//!
//! `cargo run --release -p magloc --example disc_diag -- FORMAT OUT --survey A B ..
//! --test C D .. [--config FILE]` runs every test walk through the navigator (closed
//! loop, as `magloc eval`) and writes `OUT.csv`, one row per closed-loop attempt: the
//! navigator's own candidate (`Navigator::last_closed_candidate`: verdict, fit
//! statistics, the correction it implies against the filter position), the truth error
//! of the candidate and of the filter, whether the attempt was accepted, and, computed
//! here on the window the navigator matched (exact for refused attempts; an accepted
//! one's window has since followed the filter's correction, its figures are marked by
//! `accepted`):
//! - `cost`: mean cost per covered point (both channels, plain eq. 17) at the candidate;
//! - `contrast_R`: that cost over the median mean cost of the same window shifted by R m
//!   (1.5 and 3 m) in 16 directions (same turn), ring cells under the matcher's
//!   `min_covered_fraction` left out (the matcher's `cost_contrast` at 3 m);
//! - `shape_contrast_3`: the same with each placement's mean residual removed (the
//!   profile's shape only);
//! - `level_ut`: the RMS over channels of the candidate's mean residual;
//! - `filter_ratio`: the candidate's cost over the cost at the filter's own placement.
use std::io::Write;

use anyhow::Result;
use fusion::metrics::track_position_at;
use fusion::NavMap;
use mag_map::MagMap;

#[path = "common/attempts.rs"]
#[allow(dead_code)]
mod attempts;
use attempts::{closed_window, for_each_closed_event, verdict_name};

#[path = "common/survey_test.rs"]
mod survey_test;
use survey_test::{survey_test, SurveyTest};

const DIRECTIONS: usize = 16;

/// Mean cost per covered point, covered fraction and mean residual per channel of
/// `feat` at the points `pts` moved by `shift`.
fn cost_at(
    map: &MagMap,
    pts: &[[f64; 2]],
    feat: &[[f64; 2]],
    shift: [f64; 2],
) -> (f64, f64, [f64; 2]) {
    let (mut s2, mut s1, mut n) = (0.0f64, [0.0f64; 2], 0usize);
    for (p, f) in pts.iter().zip(feat) {
        if let Some(s) = map.sample(p[0] + shift[0], p[1] + shift[1]) {
            let r = [f[0] - f64::from(s.value[0]), f[1] - f64::from(s.value[1])];
            s2 += r[0] * r[0] + r[1] * r[1];
            s1[0] += r[0];
            s1[1] += r[1];
            n += 1;
        }
    }
    if n == 0 {
        return (f64::NAN, 0.0, [f64::NAN; 2]);
    }
    let k = n as f64;
    (s2 / k, k / pts.len() as f64, [s1[0] / k, s1[1] / k])
}

/// The candidate's cost over the median of the ring of radius `r_m` (raw or, with
/// `shape`, less each placement's mean residual).
fn contrast(
    map: &MagMap,
    pts: &[[f64; 2]],
    feat: &[[f64; 2]],
    r_m: f64,
    min_cov: f64,
    shape: bool,
) -> f64 {
    let value = |shift: [f64; 2]| {
        let (c, cov, mr) = cost_at(map, pts, feat, shift);
        if cov < min_cov || !c.is_finite() {
            return None;
        }
        Some(if shape {
            c - mr[0] * mr[0] - mr[1] * mr[1]
        } else {
            c
        })
    };
    let Some(best) = value([0.0; 2]) else {
        return f64::NAN;
    };
    let mut ring: Vec<f64> = (0..DIRECTIONS)
        .filter_map(|k| {
            let a = std::f64::consts::TAU * k as f64 / DIRECTIONS as f64;
            value([r_m * a.cos(), r_m * a.sin()])
        })
        .collect();
    if ring.len() < 3 {
        return f64::NAN;
    }
    ring.sort_by(f64::total_cmp);
    let n = ring.len();
    let median = if n % 2 == 1 {
        ring[n / 2]
    } else {
        0.5 * (ring[n / 2 - 1] + ring[n / 2])
    };
    best / median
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
    } = survey_test("disc_diag FORMAT OUT --survey LOG.. --test LOG.. [--config FILE]")?;
    let nav_map = NavMap::new(&map.map, &config.navigator.integration);
    let map0 = &nav_map.levels()[0];
    let min_cov = config.navigator.matcher.min_covered_fraction;
    let mut f = std::fs::File::create(out.with_extension("csv"))?;
    writeln!(
        f,
        "log,t_s,accepted,gated,recovered,voted,reason,expl,pstd,rms,runner_up,sigma_m,\
         cand_err,filt_err,corr_x,corr_y,turn_deg,cost,contrast_15,contrast_3,\
         shape_contrast_3,level_ut,filter_ratio"
    )?;
    for path in &test {
        let mut votes = 0u64;
        for_each_closed_event(
            path,
            format,
            &opts,
            &cal,
            &config,
            &nav_map,
            |walk, nav, event| {
                let voted = nav.refused_vote_fixes() > votes;
                votes = nav.refused_vote_fixes();
                let Some((m, filt)) = nav.last_closed_candidate() else {
                    return Ok(());
                };
                let Some(seq_t) = m.t_s else {
                    return Ok(());
                };
                let (Some(tc), Some(tf)) = (
                    track_position_at(&walk.truth, seq_t),
                    track_position_at(&walk.truth, event.t_s),
                ) else {
                    return Ok(());
                };
                let (raw, feat) = closed_window(nav);
                if raw.is_empty() {
                    return Ok(());
                }
                let rigid = m.rigid();
                let placed: Vec<[f64; 2]> = raw.iter().map(|p| rigid.apply(*p)).collect();
                let (cost, _, mr) = cost_at(map0, &placed, &feat, [0.0; 2]);
                let (cost_f, _, _) = cost_at(map0, &raw, &feat, [0.0; 2]);
                let c15 = contrast(map0, &placed, &feat, 1.5, min_cov, false);
                let c3 = contrast(map0, &placed, &feat, 3.0, min_cov, false);
                let s3 = contrast(map0, &placed, &feat, 3.0, min_cov, true);
                let z = m.transform(filt);
                let sigma = m.axis_sigma_max_m();
                let reason = verdict_name(m);
                writeln!(
                f,
                "{},{:.2},{},{},{},{},{},{:.3},{:.3},{:.3},{:.3},{:.3},{:.2},{:.2},{:.3},{:.3},{:.2},{:.3},{:.4},{:.4},{:.4},{:.3},{:.4}",
                walk.name,
                event.t_s,
                event.accepted as u8,
                event.gated as u8,
                event.recovered as u8,
                voted as u8,
                reason,
                m.explained_fraction,
                m.profile_std_ut,
                m.rms_residual_ut,
                m.runner_up_cost_ratio.unwrap_or(f64::NAN),
                sigma,
                (m.position_m[0] - tc[0]).hypot(m.position_m[1] - tc[1]),
                (filt[0] - tf[0]).hypot(filt[1] - tf[1]),
                z[0] - filt[0],
                z[1] - filt[1],
                m.xi[2].to_degrees(),
                cost,
                c15,
                c3,
                s3,
                (0.5 * (mr[0] * mr[0] + mr[1] * mr[1])).sqrt(),
                cost / cost_f
            )?;
                Ok(())
            },
        )?;
    }
    Ok(())
}

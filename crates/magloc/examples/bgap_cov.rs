//! Do the closed loop's matches know which way they are weak? Per accepted closed-loop
//! match of the test walks: its newest point's error against the truth in map x and y,
//! against the matcher's own position covariance (`Match::position_covariance_m2`) and
//! the covariance the EKF is given (`match_cov_scale` × that + `match_sigma_floor_m`²).
//!
//! `cargo run --release -p magloc --example bgap_cov -- csv OUT --survey A B .. --test C
//! D .. [--config FILE] [--calibration LOG..]` prints the summary and writes `OUT.csv`
//! (one row per accepted match). Used in `docs/results.md`, `### Building B's gap to
//! the PF on more test walks`.
use std::io::Write;

use anyhow::Result;
use fusion::metrics::track_position_at;
use fusion::NavMap;

#[path = "common/attempts.rs"]
#[allow(dead_code)]
mod attempts;
use attempts::for_each_closed_event;

#[path = "common/survey_test.rs"]
mod survey_test;
use survey_test::{survey_test, SurveyTest};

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
    } = survey_test("bgap_cov FORMAT OUT --survey LOG.. --test LOG.. [--config FILE]")?;
    let nav_map = NavMap::new(&map.map, &config.navigator.integration);
    let ic = &config.navigator.integration;
    let (scale, floor2) = (ic.match_cov_scale, ic.match_sigma_floor_m.powi(2));
    let mut f = std::fs::File::create(out.with_extension("csv"))?;
    writeln!(f, "log,t_s,ex,ey,cxx,cxy,cyy")?;
    // Sums: error² x / y, matcher variance x / y, normalised error² x / y (EKF's view).
    let mut s = [0.0f64; 6];
    let mut n = 0usize;
    for path in &test {
        for_each_closed_event(
            path,
            format,
            &opts,
            &cal,
            &config,
            &nav_map,
            |walk, nav, event| {
                if !event.accepted {
                    return Ok(());
                }
                let Some((m, _)) = nav.last_closed_candidate() else {
                    return Ok(());
                };
                let Some(t) = m.t_s.and_then(|t| track_position_at(&walk.truth, t)) else {
                    return Ok(());
                };
                let (ex, ey) = (m.position_m[0] - t[0], m.position_m[1] - t[1]);
                let c = m.position_covariance_m2;
                writeln!(
                    f,
                    "{},{:.2},{:.3},{:.3},{:.5},{:.5},{:.5}",
                    walk.name,
                    event.t_s,
                    ex,
                    ey,
                    c[(0, 0)],
                    c[(0, 1)],
                    c[(1, 1)]
                )?;
                s[0] += ex * ex;
                s[1] += ey * ey;
                s[2] += c[(0, 0)];
                s[3] += c[(1, 1)];
                s[4] += ex * ex / (scale * c[(0, 0)] + floor2);
                s[5] += ey * ey / (scale * c[(1, 1)] + floor2);
                n += 1;
                Ok(())
            },
        )?;
    }
    let k = n.max(1) as f64;
    println!(
        "{n} accepted closed-loop matches: error RMS x / y {:.3} / {:.3} m; matcher sigma \
         (sqrt of the mean variance) x / y {:.3} / {:.3} m; EKF sigma x / y {:.3} / {:.3} m; \
         normalised error RMS x / y {:.2} / {:.2}",
        (s[0] / k).sqrt(),
        (s[1] / k).sqrt(),
        (s[2] / k).sqrt(),
        (s[3] / k).sqrt(),
        (scale * s[2] / k + floor2).sqrt(),
        (scale * s[3] / k + floor2).sqrt(),
        (s[4] / k).sqrt(),
        (s[5] / k).sqrt()
    );
    Ok(())
}

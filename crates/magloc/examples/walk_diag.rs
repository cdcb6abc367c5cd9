//! Diagnostic of test walks on a survey map: the closed-loop track against the truth,
//! every match attempt, the survey tracks' offsets and the walk's field level against
//! the map.
//!
//! `cargo run --release -p magloc --example walk_diag -- FORMAT OUT --survey A B .. --test
//! C D .. [--config FILE]` writes
//! - `OUT.offsets.csv`: per survey track (input order) its offset `[m_h, m_v]`, heading
//!   amplitude and residual of `mag_map::TrackOffsets` (µT);
//! - `OUT.track.csv`: per `mm_ins` point the position, heading, the truth interpolated
//!   at its time, its error and the INS's, the map at the truth, the INS position and
//!   whether the map covers the `mm_ins` position;
//! - `OUT.events.csv`: every match attempt (accepted, gated, recovered, reason, residual,
//!   errors of the predicted and matched newest point, both positions);
//! - `OUT.level.csv`: per test walk, the walk's own features at positions interpolated
//!   between its marks (as a survey walk's) minus the map there: mean and SD per
//!   channel, µT, and the covered share.
//!
//! Used in `docs/results.md`, `### IPIN rep 4 Trial04 and the track offsets`.
use std::io::Write;

use anyhow::Result;
use fusion::metrics::track_position_at;
use magloc::dataset::load_walk;
use magloc::pipeline::run_test;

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
        survey,
        test,
    } = survey_test("walk_diag FORMAT OUT --survey LOG.. --test LOG.. [--config FILE]")?;
    let mut f = std::fs::File::create(out.with_extension("offsets.csv"))?;
    writeln!(f, "track,o_h,o_v,amp_h,amp_v,resid")?;
    let b = &map.build;
    for t in 0..b.track_offsets_ut.len() {
        let resid = b.track_residual_ut.get(t).copied().flatten();
        writeln!(
            f,
            "{},{:.2},{:.2},{:.2},{:.2},{}",
            survey
                .get(t)
                .map_or("?".into(), |p| p.display().to_string()),
            b.track_offsets_ut[t][0],
            b.track_offsets_ut[t][1],
            b.track_heading_amplitude_ut.get(t).map_or(0.0, |a| a[0]),
            b.track_heading_amplitude_ut.get(t).map_or(0.0, |a| a[1]),
            resid.map_or("-".to_string(), |r| format!("{r:.2}"))
        )?;
    }
    let mut ft = std::fs::File::create(out.with_extension("track.csv"))?;
    writeln!(ft, "log,t_s,x,y,hdg_deg,tx,ty,err,ins_err,mh,mv,ix,iy,cov")?;
    let mut fe = std::fs::File::create(out.with_extension("events.csv"))?;
    writeln!(fe, "log,solution,t_s,accepted,gated,recovered,reason,residual_ut,pred_err_m,match_err_m,px,py,mx,my")?;
    let mut fl = std::fs::File::create(out.with_extension("level.csv"))?;
    writeln!(fl, "log,n,d_h_mean,d_v_mean,d_h_sd,d_v_sd,covered")?;
    for path in &test {
        let mut walk = load_walk(path, format, &opts)?;
        let (bias, _) = cal.bias_for(&walk);
        walk.remove_mag_bias(bias);
        let mut pdr_cfg = config.navigator.pdr.clone();
        pdr_cfg.mag_bias_ut = [0.0; 3];
        if let Ok((pts, _)) = fusion::survey::survey_points(
            &walk.imu,
            &walk.mag,
            &walk.marks,
            &pdr_cfg,
            &config.survey,
        )? {
            let (mut n, mut s1, mut s2) = (0.0f64, [0.0f64; 2], [0.0f64; 2]);
            for q in &pts {
                if let Some(m) = map.map.sample(q.x_m, q.y_m) {
                    for c in 0..2 {
                        let d = f64::from(q.value_ut[c]) - f64::from(m.value[c]);
                        s1[c] += d;
                        s2[c] += d * d;
                    }
                    n += 1.0;
                }
            }
            let mean = [s1[0] / n, s1[1] / n];
            let sd = [
                (s2[0] / n - mean[0] * mean[0]).sqrt(),
                (s2[1] / n - mean[1] * mean[1]).sqrt(),
            ];
            writeln!(
                fl,
                "{},{},{:.2},{:.2},{:.2},{:.2},{:.2}",
                walk.name,
                pts.len(),
                mean[0],
                mean[1],
                sd[0],
                sd[1],
                n / pts.len() as f64
            )?;
        }
    }
    for path in &test {
        let walk = load_walk(path, format, &opts)?;
        let name = walk.name.clone();
        let run = run_test(walk, &map.map, &cal, &config)?;
        let truth = &run.walk.truth;
        let tr = &run.trajectory;
        for (i, p) in tr.mm_ins.iter().enumerate() {
            if let Some(t) = track_position_at(truth, p.t_s) {
                let iq = track_position_at(&tr.ins, p.t_s).unwrap_or([f64::NAN; 2]);
                let ie = (iq[0] - t[0]).hypot(iq[1] - t[1]);
                let s = map.map.sample(t[0], t[1]);
                let (mh, mv) = s.map_or((f32::NAN, f32::NAN), |s| (s.value[0], s.value[1]));
                writeln!(
                    ft,
                    "{name},{:.2},{:.2},{:.2},{:.1},{:.2},{:.2},{:.2},{:.2},{:.2},{:.2},{:.2},{:.2},{}",
                    p.t_s,
                    p.x_m,
                    p.y_m,
                    tr.mm_ins_heading_rad.get(i).map_or(f64::NAN, |h| h.to_degrees()),
                    t[0],
                    t[1],
                    (p.x_m - t[0]).hypot(p.y_m - t[1]),
                    ie,
                    mh,
                    mv,
                    iq[0],
                    iq[1],
                    map.map.sample(p.x_m, p.y_m).is_some() as u8
                )?;
            }
        }
        for e in &tr.events {
            let (pe, me) = match track_position_at(truth, e.t_s) {
                Some(t) => (
                    (e.predicted_m[0] - t[0]).hypot(e.predicted_m[1] - t[1]),
                    (e.position_m[0] - t[0]).hypot(e.position_m[1] - t[1]),
                ),
                None => (f64::NAN, f64::NAN),
            };
            writeln!(
                fe,
                "{name},{:?},{:.2},{},{},{},{},{:.2},{:.2},{:.2},{:.2},{:.2},{:.2},{:.2}",
                e.solution,
                e.t_s,
                e.accepted as u8,
                e.gated as u8,
                e.recovered as u8,
                e.reject.map_or("-".to_string(), |r| format!("{r:?}")),
                e.rms_residual_ut,
                pe,
                me,
                e.predicted_m[0],
                e.predicted_m[1],
                e.position_m[0],
                e.position_m[1]
            )?;
        }
    }
    Ok(())
}

//! MM/INS against the particle filter on a synthetic building's test walks, point by
//! point: the run of `magloc demo --baselines` (same map, same runs), dumped for
//! `bgap_diag.py` (along- / cross-track errors, by distance since the last fix, turns).
//!
//! `cargo run --release -p magloc --example bgap_diag -- FIXTURES BUILDING OUT [CONFIG]`
//! writes
//! - `OUT.track.csv`: per truth instant of every test walk the truth, the `mm_ins`
//!   position, the PF's and the open-loop INS's (interpolated in time, as the reports'
//!   errors are);
//! - `OUT.events.csv`: every closed-loop match attempt (time, accepted, the matched and
//!   the predicted newest point, the truth there).
//!
//! Used in `docs/results.md`, `### Building B's gap to the PF on more test walks`.
use std::io::Write;
use std::path::PathBuf;

use anyhow::{bail, Context, Result};
use fusion::metrics::track_position_at;
use fusion::Solution;
use magloc::demo::{calibrations, run_building_with};
use magloc::pipeline::PipelineConfig;
use magloc::progress::Progress;

fn main() -> Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    if args.len() < 3 {
        bail!("usage: bgap_diag FIXTURES BUILDING OUT [CONFIG]");
    }
    let fixtures = PathBuf::from(&args[0]);
    let out = PathBuf::from(&args[2]);
    let mut config = match args.get(3) {
        Some(p) => PipelineConfig::from_path(std::path::Path::new(p))?,
        None => PipelineConfig::default(),
    };
    config.run_baselines = true;
    let cal = calibrations(&fixtures)?;
    let run = run_building_with(
        &fixtures.join(&args[1]),
        &cal,
        &config,
        None,
        &Progress::new(false),
    )?;
    let mut ft = std::fs::File::create(out.with_extension("track.csv"))?;
    writeln!(ft, "log,t_s,tx,ty,mx,my,px,py,ix,iy")?;
    let mut fe = std::fs::File::create(out.with_extension("events.csv"))?;
    writeln!(fe, "log,t_s,accepted,x,y,px,py,tx,ty")?;
    for r in &run.runs {
        let name = std::path::Path::new(&r.walk.name)
            .file_name()
            .map_or_else(|| r.walk.name.clone(), |n| n.to_string_lossy().into_owned());
        let pf = &r
            .baselines
            .as_ref()
            .context("the baselines were not run")?
            .0
            .pf
            .points;
        for p in &r.walk.truth {
            let (Some(m), Some(q)) = (
                track_position_at(&r.trajectory.mm_ins, p.t_s),
                track_position_at(pf, p.t_s),
            ) else {
                continue;
            };
            // The open-loop INS, where the navigator ran it.
            let i = track_position_at(&r.trajectory.ins, p.t_s).unwrap_or([f64::NAN; 2]);
            writeln!(
                ft,
                "{name},{:.2},{:.3},{:.3},{:.3},{:.3},{:.3},{:.3},{:.3},{:.3}",
                p.t_s, p.x_m, p.y_m, m[0], m[1], q[0], q[1], i[0], i[1]
            )?;
        }
        for e in r
            .trajectory
            .events
            .iter()
            .filter(|e| e.solution == Solution::MmIns)
        {
            let Some(t) = track_position_at(&r.walk.truth, e.t_s) else {
                continue;
            };
            writeln!(
                fe,
                "{name},{:.2},{},{:.3},{:.3},{:.3},{:.3},{:.3},{:.3}",
                e.t_s,
                u8::from(e.accepted),
                e.position_m[0],
                e.position_m[1],
                e.predicted_m[0],
                e.predicted_m[1],
                t[0],
                t[1]
            )?;
        }
    }
    Ok(())
}

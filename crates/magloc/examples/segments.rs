//! Diagnostic: per ground-truth segment (mark to mark) of each test walk, the direction
//! and length of the truth against those of the INS track over the same interval.
//!
//! `cargo run --release -p magloc --example segments -- FORMAT LOG...` (no map needed:
//! the INS runs alone; an empty map of one node is used).

use anyhow::Result;
use fusion::metrics::track_position_at;
use mag_map::MagMap;
use magloc::dataset::{expand_logs, load_walk, read_options, MagCalibrations};
use magloc::pipeline::{run_test, PipelineConfig};
use sensor_log::Format;
use std::path::PathBuf;

fn main() -> Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let format: Format = args[0].parse().map_err(|e| anyhow::anyhow!("{e}"))?;
    let logs = expand_logs(
        &args[1..].iter().map(PathBuf::from).collect::<Vec<_>>(),
        format,
    )?;
    let opts = read_options(format, logs.first().map(|p| p.as_path()))?;
    let map = MagMap::from_fn(-1000.0, -1000.0, 1.0, 3, 3, |_, _| [f32::NAN, f32::NAN])?;
    let cfg = PipelineConfig::default();
    for p in &logs {
        let w = load_walk(p, format, &opts)?;
        let name = w.name.clone();
        let truth = w.truth.clone();
        let run = run_test(w, &map, &MagCalibrations::default(), &cfg)?;
        println!("{name}");
        for s in truth.windows(2) {
            let (a, b) = (s[0], s[1]);
            let (Some(pa), Some(pb)) = (
                track_position_at(&run.trajectory.ins, a.t_s),
                track_position_at(&run.trajectory.ins, b.t_s),
            ) else {
                continue;
            };
            let dt = (b.x_m - a.x_m, b.y_m - a.y_m);
            let di = (pb[0] - pa[0], pb[1] - pa[1]);
            let lt = dt.0.hypot(dt.1);
            let li = di.0.hypot(di.1);
            let dir = if lt > 1.0 && li > 1.0 {
                let d = (di.1.atan2(di.0) - dt.1.atan2(dt.0)).to_degrees();
                (d + 540.0) % 360.0 - 180.0
            } else {
                f64::NAN
            };
            let err = (pb[0] - b.x_m).hypot(pb[1] - b.y_m);
            println!(
                "  t {:7.1}-{:7.1}  truth {:5.1} m  ins {:5.1} m  ratio {:4.2}  dir err {:6.1}°  pos err at end {:5.1} m",
                a.t_s, b.t_s, lt, li, li / lt, dir, err
            );
        }
    }
    Ok(())
}

//! Diagnostic for issue 6: the tracks of every ILC cross-validation test walk, for the
//! analysis of what the INS error is made of (`crates/magloc/examples/ilc_heading.py`).
//!
//! `cargo run --release -p magloc --example ilc_heading -- DATA_DIR OUT.jsonl [CONFIG [OFFSETS.csv]]`
//!
//! With `OFFSETS.csv` (lines `log,degrees`, e.g. the analysis's best rotations), each
//! listed walk starts with its initial heading turned by that many degrees
//! (`init_error.heading_deg`): an oracle of how much a corrected start heading gives.
//!
//! The folds are those of `cargo xtask cv`: ILC site 1 F1 and F2, path files sorted by
//! name, fold k = 0..4 tests the files with index % 5 == k on a map of the others. One
//! JSON line per test walk: floor, fold, log, the initial heading the pipeline used, the
//! truth `[t, x, y]`, the INS and MM/INS positions at every truth instant (`null`
//! outside the track) and both tracks every 0.1 s (`[t, x, y]`, with the closed-loop
//! heading for MM/INS).

use std::io::Write as _;
use std::path::PathBuf;

use anyhow::{Context, Result};
use fusion::metrics::{track_position_at, TrackPoint};
use magloc::dataset::{expand_logs, load_walk, survey_read_options, MagCalibrations};
use magloc::pipeline::{build_survey_map, run_test, PipelineConfig};
use magloc::progress::Progress;
use sensor_log::Format;
use serde_json::json;

const FOLDS: usize = 5;

fn at(track: &[TrackPoint], truth: &[TrackPoint]) -> Vec<Option<[f64; 2]>> {
    truth
        .iter()
        .map(|t| track_position_at(track, t.t_s))
        .collect()
}

fn main() -> Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let data = PathBuf::from(args.first().context("DATA_DIR")?);
    let out_path = PathBuf::from(args.get(1).context("OUT.jsonl")?);
    let config = match args.get(2) {
        Some(p) => PipelineConfig::from_path(p.as_ref())?,
        None => PipelineConfig::default(),
    };
    let mut offsets_deg = std::collections::BTreeMap::new();
    if let Some(p) = args.get(3) {
        for line in std::fs::read_to_string(p)?.lines() {
            if let Some((log, deg)) = line.split_once(',') {
                if let Ok(d) = deg.trim().parse::<f64>() {
                    offsets_deg.insert(log.trim().to_string(), d);
                }
            }
        }
    }
    let format = Format::Ilc;
    let mut out = std::io::BufWriter::new(std::fs::File::create(&out_path)?);
    let progress = Progress::new(false);
    let calibrations = MagCalibrations::default();
    for floor in ["F1", "F2"] {
        let dir = data.join("ilc-site1").join(floor).join("path_data_files");
        let files = expand_logs(&[dir], format)?;
        for k in 0..FOLDS {
            let (test, survey): (Vec<_>, Vec<_>) =
                files.iter().enumerate().partition(|(i, _)| i % FOLDS == k);
            let survey: Vec<PathBuf> = survey.into_iter().map(|(_, p)| p.clone()).collect();
            let opts = survey_read_options(format, &survey);
            let map = build_survey_map(&survey, format, &opts, &calibrations, &config, &progress)?;
            for (_, path) in test {
                let Ok(w) = load_walk(path, format, &opts) else {
                    continue;
                };
                let mut cfg = map.config_for(&w, &config);
                if let Some(d) = offsets_deg.get(&w.name) {
                    cfg.init_error.heading_deg += d;
                }
                let init = fusion::initial_state(&w.truth, cfg.init_baseline_m);
                let Ok(run) = run_test(w, &map.map, &calibrations, &cfg) else {
                    continue;
                };
                let truth = &run.walk.truth;
                let tr = &run.trajectory;
                let dense = |track: &[TrackPoint], heading: Option<&[f64]>| {
                    let mut v = Vec::new();
                    let mut next_t = f64::NEG_INFINITY;
                    for (i, p) in track.iter().enumerate() {
                        if p.t_s >= next_t {
                            let h = heading.and_then(|h| h.get(i)).copied();
                            v.push(json!([p.t_s, p.x_m, p.y_m, h]));
                            next_t = p.t_s + 0.1;
                        }
                    }
                    v
                };
                let line = json!({
                    "floor": floor,
                    "fold": k,
                    "log": run.walk.name,
                    "init_heading_rad": init.map(|i| i.heading_rad),
                    "truth": truth.iter().map(|p| [p.t_s, p.x_m, p.y_m]).collect::<Vec<_>>(),
                    "ins_at_truth": at(&tr.ins, truth),
                    "mm_ins_at_truth": at(&tr.mm_ins, truth),
                    "ins": dense(&tr.ins, None),
                    "mm_ins": dense(&tr.mm_ins, Some(&tr.mm_ins_heading_rad)),
                });
                writeln!(out, "{line}")?;
            }
        }
    }
    Ok(())
}

//! The stands of test walks and the phone's turn across each (docs/results.md, `### The
//! heading variance of the turn-around stands (session 15, branch stand15)`).
//!
//! `cargo run --release -p magloc --example stand_turns -- FORMAT LOG.. [--config FILE]`
//! runs the PDR alone on each walk (its pose reset to the truth's start at the truth's
//! first point, as `magloc eval`'s INS) and
//! prints every stand [`ins_pdr::Pdr::stand_turns`] counts (no accepted step for at least
//! `navigator.pdr.stand_turn_min_s`): the log, the step ending it (s), the stand's length
//! (s), the INS's turn around it (`Pdr::stand_turns`, deg), the sigma added (deg), the truth's turn (direction
//! of its displacement over the `STAND_TURNS_WINDOW_S` (default 5 s) after the stand minus
//! the one before), the jump of the INS's direction error across the stand (deg; the
//! INS's displacement direction minus the truth's, after minus before) and the INS's
//! heading change over the window before the stand and the one after it (deg), and the
//! step's time after the truth's first point (s; the evaluation starts there). Then per walk set
//! the count of stands and of those turning by at least `stand_turn_min_rad`.
use anyhow::Result;
use fusion::metrics::track_position_at;
use fusion::{initial_state, merge_inputs, NavInput};
use ins_pdr::Pdr;
use magloc::dataset::{expand_logs, load_walk, read_options, MagCalibrations};
use magloc::pipeline::PipelineConfig;
use sensor_log::Format;
use std::path::PathBuf;
#[path = "common/env.rs"]
mod env;
use env::env_f64;

fn wrap_deg(a: f64) -> f64 {
    (a + 180.0).rem_euclid(360.0) - 180.0
}

fn main() -> Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    anyhow::ensure!(
        !args.is_empty(),
        "usage: stand_turns FORMAT LOG.. [--config FILE]"
    );
    let format: Format = args[0].parse().map_err(|e| anyhow::anyhow!("{e}"))?;
    let (mut logs, mut cfg_path) = (Vec::new(), None);
    let mut it = args[1..].iter();
    while let Some(a) = it.next() {
        if a == "--config" {
            cfg_path = it.next().map(PathBuf::from);
        } else {
            logs.push(PathBuf::from(a));
        }
    }
    let config = match cfg_path {
        Some(p) => PipelineConfig::from_path(&p)?,
        None => PipelineConfig::default(),
    };
    let window_s = env_f64("STAND_TURNS_WINDOW_S", 5.0);
    let logs = expand_logs(&logs, format)?;
    let opts = read_options(format, logs.first().map(|p| p.as_path()))?;
    let cal = MagCalibrations::default();
    let min_turn_deg = config.navigator.pdr.stand_turn_min_rad.to_degrees();
    let (mut n_stands, mut n_turns, mut n_walks) = (0usize, 0usize, 0usize);
    println!("log,t_s,stand_s,turn_deg,sigma_deg,truth_turn_deg,ins_jump_deg,turn_before_deg,turn_after_deg,from_start_s");
    for path in &logs {
        let mut walk = load_walk(path, format, &opts)?;
        let (bias, _) = cal.bias_for(&walk);
        walk.remove_mag_bias(bias);
        let Some(init) = initial_state(&walk.truth, config.init_baseline_m) else {
            continue;
        };
        n_walks += 1;
        let mut cfg = config.navigator.pdr.clone();
        cfg.mag_bias_ut = [0.0; 3];
        let mut pdr = Pdr::new(cfg, init)?;
        let mut track: Vec<(f64, [f64; 2], f64)> = Vec::new();
        let t0 = walk.truth[0].t_s;
        let mut started = false;
        for input in merge_inputs(&walk.imu, &walk.mag) {
            if !started && input.t_s() >= t0 {
                // As the navigator: the pose is given at the truth's first point.
                pdr.reset_pose(init.pos_n_m, init.heading_rad)?;
                started = true;
            }
            match input {
                NavInput::Imu(s) => {
                    if let Some(o) = pdr.push_imu(&s)? {
                        let p = o.state.pos_n_m;
                        track.push((o.state.t_s, [p[0], p[1]], o.state.heading_rad));
                    }
                }
                NavInput::Mag(m) => {
                    pdr.push_mag(&m)?;
                }
            }
        }
        let ins_at = |t: f64| -> Option<[f64; 2]> {
            let k = track.partition_point(|(ts, _, _)| *ts < t);
            track.get(k).map(|(_, p, _)| *p)
        };
        // The heading change integrated from a to b, deg.
        let turn_between = |a: f64, b: f64| -> f64 {
            let (i, j) = (
                track.partition_point(|(ts, _, _)| *ts < a),
                track.partition_point(|(ts, _, _)| *ts < b),
            );
            let mut sum = 0.0;
            for k in i.max(1)..j.min(track.len()) {
                sum += wrap_deg((track[k].2 - track[k - 1].2).to_degrees());
            }
            sum
        };
        let dir = |a: Option<[f64; 2]>, b: Option<[f64; 2]>| -> Option<f64> {
            let (a, b) = (a?, b?);
            Some((b[1] - a[1]).atan2(b[0] - a[0]).to_degrees())
        };
        for st in pdr.stand_turns() {
            let (t_a, t_b) = (st.t_s - st.stand_s, st.t_s);
            let tr = |t: f64| track_position_at(&walk.truth, t);
            let truth_before = dir(tr(t_a - window_s), tr(t_a));
            let truth_after = dir(tr(t_b), tr(t_b + window_s));
            let ins_before = dir(ins_at(t_a - window_s), ins_at(t_a));
            let ins_after = dir(ins_at(t_b), ins_at(t_b + window_s));
            let truth_turn = match (truth_before, truth_after) {
                (Some(a), Some(b)) => format!("{:.1}", wrap_deg(b - a)),
                _ => String::new(),
            };
            let jump = match (truth_before, truth_after, ins_before, ins_after) {
                (Some(tb), Some(ta), Some(ib), Some(ia)) => {
                    format!("{:.1}", wrap_deg(wrap_deg(ia - ta) - wrap_deg(ib - tb)))
                }
                _ => String::new(),
            };
            n_stands += 1;
            if st.turn_rad.abs().to_degrees() >= min_turn_deg {
                n_turns += 1;
            }
            println!(
                "{},{:.2},{:.1},{:.1},{:.1},{},{},{:.1},{:.1},{:.1}",
                walk.name,
                st.t_s,
                st.stand_s,
                st.turn_rad.to_degrees(),
                st.sigma_rad.to_degrees(),
                truth_turn,
                jump,
                turn_between(t_a - window_s, t_a),
                turn_between(t_b, t_b + window_s),
                t_b - walk.truth[0].t_s
            );
        }
    }
    eprintln!(
        "{n_walks} walks: {n_stands} stands >= {} s, {n_turns} turning >= {min_turn_deg:.0} deg",
        config.navigator.pdr.stand_turn_min_s
    );
    Ok(())
}

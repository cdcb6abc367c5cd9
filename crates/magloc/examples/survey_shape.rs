//! Diagnostic: how curved the PDR track is between consecutive survey marks, and how
//! far [`fusion::survey::Interpolation::Track`] moves the samples from the straight-line
//! (distance) placement (docs/results.md, `### Survey positions along the PDR track`).
//!
//! `cargo run --release -p magloc --example survey_shape -- FORMAT LOG... [--config FILE]`
//!
//! Every log is read and its samples placed as `magloc eval` places survey samples
//! (`fusion::survey::survey_points`, the same magnetometer calibration), and the
//! per-segment [`fusion::survey::SegmentShape`]s are pooled. Printed: p10 / p50 / p90 /
//! p99 over the interpolated segments of the chord, duration, PDR displacement ÷ chord,
//! PDR walked ÷ displacement (1 = a straight PDR track), |rotation| of the similarity,
//! the mapped track's largest distance from the chord and from the distance placement;
//! and the share of segments on which `Track` would use the mapped track. Then the
//! leave-one-mark-out check (`fusion::survey::held_out_mark_errors`): every interior mark
//! predicted from its two neighbours by time, distance and track interpolation (the
//! config's survey settings otherwise), p10 / p50 / p90 / p99 and mean of the error, and
//! how often track beats distance by more than 0.1 m (and loses by more).
//!
//! `SURVEY_SHAPE_BUILD=1` also grids all the walks' samples (`mag_map::build_map` with the
//! config's grid) and prints the track-offset estimator's per-walk offsets, heading
//! amplitudes and residuals (`BuildReport`).

use std::path::PathBuf;

use anyhow::Result;
use fusion::survey::{held_out_mark_errors, survey_points, Interpolation, SegmentShape};
use magloc::dataset::{expand_logs, read_options, MagCalibrations};
use magloc::pipeline::PipelineConfig;
use sensor_log::Format;

#[path = "common/marks.rs"]
mod marks;
use marks::{load_calibrated, turn_deg};

fn quantiles(mut v: Vec<f64>) -> String {
    v.retain(|x| x.is_finite());
    if v.is_empty() {
        return "-".into();
    }
    v.sort_by(f64::total_cmp);
    let q = |p: f64| v[((v.len() - 1) as f64 * p).round() as usize];
    format!(
        "{:.2} / {:.2} / {:.2} / {:.2}",
        q(0.1),
        q(0.5),
        q(0.9),
        q(0.99)
    )
}

fn main() -> Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let Some(format) = args.first() else {
        anyhow::bail!("usage: survey_shape FORMAT LOG... [--config FILE]");
    };
    let format: Format = format.parse().map_err(|e| anyhow::anyhow!("{e}"))?;
    let mut logs = Vec::new();
    let mut config = PipelineConfig::default();
    let mut it = args[1..].iter();
    while let Some(a) = it.next() {
        if a == "--config" {
            let Some(p) = it.next() else {
                anyhow::bail!("--config needs a file");
            };
            config = PipelineConfig::from_path(std::path::Path::new(p))?;
        } else {
            logs.push(PathBuf::from(a));
        }
    }
    let logs = expand_logs(&logs, format)?;
    let opts = read_options(format, logs.first().map(|p| p.as_path()))?;
    let calibrations = MagCalibrations::default();
    let mut segments: Vec<SegmentShape> = Vec::new();
    let (mut walks, mut fallbacks) = (0, 0);
    let modes = [
        ("time", Interpolation::Time),
        ("distance", Interpolation::Distance),
        ("track", Interpolation::Track),
    ];
    // Per mark of every walk: error by time, distance, track, and the turn at the mark
    // (degrees, 0 = the three marks on a straight line).
    let mut held_out: Vec<([f64; 3], f64)> = Vec::new();
    let mut tracks = Vec::new();
    for path in &logs {
        let Some(walk) = load_calibrated(path, format, &opts, &calibrations) else {
            continue;
        };
        let mut pdr = config.navigator.pdr.clone();
        pdr.mag_bias_ut = [0.0; 3];
        match survey_points(&walk.imu, &walk.mag, &walk.marks, &pdr, &config.survey)? {
            Ok((points, report)) => {
                tracks.push(points);
                walks += 1;
                fallbacks += report.track_fallbacks;
                segments.extend(report.segments);
            }
            Err(skip) => eprintln!("skipped {}: {skip}", path.display()),
        }
        let mut per_mode = Vec::new();
        for (_, mode) in modes {
            let mut survey = config.survey.clone();
            survey.interpolation = mode;
            per_mode.push(held_out_mark_errors(
                &walk.imu,
                &walk.mag,
                &walk.marks,
                &pdr,
                &survey,
            )?);
        }
        // The same marks are left out whatever the interpolation.
        for ((t, d), k) in per_mode[0].iter().zip(&per_mode[1]).zip(&per_mode[2]) {
            if t.0 == d.0 && d.0 == k.0 {
                let m = &walk.marks;
                let turn = turn_deg(&m[t.0 - 1], &m[t.0], &m[t.0 + 1]);
                held_out.push(([t.1, d.1, k.1], turn));
            }
        }
    }
    if std::env::var_os("SURVEY_SHAPE_BUILD").is_some() {
        let (_, build) = mag_map::build_map(&tracks, &config.grid)?;
        println!("track offsets µT [m_h, m_v]: {:?}", build.track_offsets_ut);
        println!(
            "track heading amplitudes µT: {:?}",
            build.track_heading_amplitude_ut
        );
        println!("track residuals µT: {:?}", build.track_residual_ut);
        println!("survey repeatability: {:?}", build.repeatability);
    }
    let col = |f: &dyn Fn(&SegmentShape) -> f64| quantiles(segments.iter().map(f).collect());
    let plausible = segments.iter().filter(|s| s.track_plausible).count();
    println!(
        "{walks} walks, {} interpolated segments, track plausible on {plausible} ({:.1} %), \
         track fallbacks counted {fallbacks}",
        segments.len(),
        100.0 * plausible as f64 / segments.len().max(1) as f64
    );
    println!("p10 / p50 / p90 / p99 over the segments:");
    println!("  chord m:                         {}", col(&|s| s.chord_m));
    println!(
        "  duration s:                      {}",
        col(&|s| s.duration_s)
    );
    println!(
        "  PDR displacement / chord:        {}",
        col(&|s| s.pdr_displacement_m / s.chord_m)
    );
    println!(
        "  PDR walked / displacement:       {}",
        col(&|s| s.pdr_walked_m / s.pdr_displacement_m)
    );
    println!(
        "  |rotation| deg:                  {}",
        col(&|s| s.rotation_rad.abs().to_degrees())
    );
    println!(
        "  mapped track off chord, max m:   {}",
        col(&|s| s.max_off_chord_m)
    );
    println!(
        "  mapped track vs distance, max m: {}",
        col(&|s| s.max_track_vs_distance_m)
    );
    let p: Vec<&SegmentShape> = segments.iter().filter(|s| s.track_plausible).collect();
    println!(
        "  (plausible only) off chord, max m: {}",
        quantiles(p.iter().map(|s| s.max_off_chord_m).collect())
    );
    println!(
        "  (plausible only) off chord / chord: {}",
        quantiles(p.iter().map(|s| s.max_off_chord_m / s.chord_m).collect())
    );
    let classes: [(&str, f64, f64); 3] = [
        ("all marks", 0.0, 181.0),
        ("straight through the mark (turn < 20°)", 0.0, 20.0),
        ("turning at the mark (turn ≥ 45°)", 45.0, 181.0),
    ];
    for (label, lo, hi) in classes {
        let sel: Vec<[f64; 3]> = held_out
            .iter()
            .filter(|(_, turn)| *turn >= lo && *turn < hi)
            .map(|(e, _)| *e)
            .collect();
        println!("leave-one-mark-out error, {label}, {} marks:", sel.len());
        for (c, (name, _)) in modes.iter().enumerate() {
            let v: Vec<f64> = sel.iter().map(|e| e[c]).collect();
            let mean = v.iter().sum::<f64>() / v.len().max(1) as f64;
            println!("  {name:9} m: {} (mean {mean:.2})", quantiles(v));
        }
        let better = sel.iter().filter(|e| e[2] < e[1] - 0.1).count();
        let worse = sel.iter().filter(|e| e[2] > e[1] + 0.1).count();
        println!("  track vs distance: better by > 0.1 m on {better}, worse on {worse}");
    }
    Ok(())
}

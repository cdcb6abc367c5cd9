//! `survey.coregistration` reaches the map build: off (the default, or written out) the
//! map is the plain one; on, the synthetic survey walks are moved between their marks: the
//! map's values change where the walks are, its coverage hardly.

mod common;

use common::synthetic_dir;
use magloc::dataset::MagCalibrations;
use magloc::demo;
use magloc::pipeline::{build_survey_map, PipelineConfig};
use magloc::progress::Progress;
use sensor_log::{Format, ReadOptions};

/// The survey map of building A under `config`, sampled on a 0.5 m lattice over its
/// extent (`None` off the covered map).
fn map_values(config: &PipelineConfig) -> Vec<Option<[f32; 2]>> {
    let a = synthetic_dir().join("A");
    let survey = demo::logs_with_prefix(&a, "survey").unwrap();
    assert!(!survey.is_empty(), "no fixtures in {a:?}");
    let map = build_survey_map(
        &survey,
        Format::Csv,
        &ReadOptions::default(),
        &MagCalibrations::default(),
        config,
        &Progress::new(false),
    )
    .unwrap();
    let mut out = Vec::new();
    for i in 0..200 {
        for j in 0..200 {
            let (x, y) = (-20.0 + 0.5 * i as f64, -20.0 + 0.5 * j as f64);
            out.push(map.map.sample(x, y).map(|s| s.value));
        }
    }
    out
}

fn config(json: &str) -> PipelineConfig {
    let dir = std::env::temp_dir().join(format!("magloc-coreg-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("c.json");
    std::fs::write(&path, json).unwrap();
    PipelineConfig::from_path(&path).unwrap()
}

#[test]
fn coregistration_is_off_by_default_and_changes_the_map_when_on() {
    let plain = map_values(&PipelineConfig::default());
    assert!(plain.iter().filter(|v| v.is_some()).count() > 100);
    let off = map_values(&config(
        r#"{"survey":{"coregistration":{"enabled":false}}}"#,
    ));
    assert_eq!(off, plain);
    let on = map_values(&config(
        r#"{"survey":{"coregistration":{"enabled":true,"groups":3}}}"#,
    ));
    let mut changed = 0usize;
    for (a, b) in plain.iter().zip(&on) {
        if let (Some(a), Some(b)) = (a, b) {
            let d = (f64::from(a[0] - b[0])).hypot(f64::from(a[1] - b[1]));
            changed += usize::from(d > 1e-4);
        }
    }
    assert!(changed > 0, "the option did not reach the map");
    // Samples move along their chords only (at most 0.3 chords halfway): the covered
    // area stays within a few per cent.
    let covered = |v: &[Option<[f32; 2]>]| v.iter().filter(|x| x.is_some()).count() as f64;
    let ratio = covered(&on) / covered(&plain);
    assert!((0.95..=1.05).contains(&ratio), "coverage ratio {ratio}");
}

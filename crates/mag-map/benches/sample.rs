//! Throughput of `MagMap::sample` and of the survey gridder.
//!
//! Run with `cargo bench -p mag-map`.

use std::hint::black_box;
use std::time::Duration;

use criterion::{criterion_group, criterion_main, Criterion, SamplingMode, Throughput};
use mag_map::{build_map, GridConfig, MagMap, SurveyPoint};
use rand::{Rng, SeedableRng};

const N_POINTS: usize = 1 << 17;

fn field(x: f64, y: f64) -> [f32; 2] {
    [
        (20.0 + 3.0 * (0.7 * x).sin() + 2.0 * (0.45 * y).cos()) as f32,
        (-40.0 + 2.5 * (0.3 * x + 0.8 * y).sin()) as f32,
    ]
}

fn bench_sample(c: &mut Criterion) {
    // 1000 x 1000 nodes at 0.1 m: a 100 m x 100 m map, about 9 MB of node data.
    let map = MagMap::from_fn(0.0, 0.0, 0.1, 1000, 1000, field).expect("valid geometry");
    let mut rng = rand::rngs::StdRng::seed_from_u64(7);
    let (_, _, x1, y1) = map.extent_m();
    let points: Vec<(f64, f64)> = (0..N_POINTS)
        .map(|_| (rng.random_range(0.0..x1), rng.random_range(0.0..y1)))
        .filter(|&(x, y)| map.sample(x, y).is_some())
        .collect();
    assert_eq!(points.len(), N_POINTS, "all points must be covered");

    let mut group = c.benchmark_group("sample");
    group.throughput(Throughput::Elements(points.len() as u64));
    group.measurement_time(Duration::from_secs(3));
    group.warm_up_time(Duration::from_secs(1));
    group.bench_function("random_covered_1000x1000", |b| {
        b.iter(|| {
            let mut acc = 0.0f32;
            for &(x, y) in &points {
                if let Some(s) = map.sample(black_box(x), black_box(y)) {
                    acc += s.value[0] + s.grad[1][1];
                }
            }
            acc
        })
    });
    // The matcher's access pattern: 7 m sequences of points 0.1 m apart along a gently
    // curving path, each sequence placed at random on the map.
    let mut track_points = Vec::with_capacity(N_POINTS);
    while track_points.len() < N_POINTS {
        let (mut x, mut y) = (rng.random_range(10.0..90.0), rng.random_range(10.0..90.0));
        let mut heading: f64 = rng.random_range(0.0..std::f64::consts::TAU);
        for _ in 0..70 {
            track_points.push((x, y));
            heading += rng.random_range(-0.05..0.05);
            x += 0.1 * heading.cos();
            y += 0.1 * heading.sin();
        }
    }
    track_points.truncate(N_POINTS);
    group.bench_function("sequences_1000x1000", |b| {
        b.iter(|| {
            let mut acc = 0.0f32;
            for &(x, y) in &track_points {
                if let Some(s) = map.sample(black_box(x), black_box(y)) {
                    acc += s.value[0] + s.grad[1][1];
                }
            }
            acc
        })
    });
    group.finish();
}

/// A 100 m x 100 m walking survey: 101 lines 1 m apart, a sample every 5 cm with a few
/// cm of lateral wobble (about 2e5 samples), gridded at 0.1 m (1e6 nodes).
fn bench_build(c: &mut Criterion) {
    let mut rng = rand::rngs::StdRng::seed_from_u64(11);
    let tracks: Vec<Vec<SurveyPoint>> = (0..=100)
        .map(|line| {
            (0..=2000)
                .map(|k| {
                    let x_m = k as f64 * 0.05;
                    let y_m =
                        line as f64 + 0.05 * (0.3 * x_m).sin() + rng.random_range(-0.01..0.01);
                    let v = field(x_m, y_m);
                    SurveyPoint {
                        x_m,
                        y_m,
                        value_ut: v,
                    }
                })
                .collect()
        })
        .collect();
    let samples: usize = tracks.iter().map(Vec::len).sum();
    let config = GridConfig::default();
    let mut group = c.benchmark_group("build");
    // Flat sampling: ten builds of ~0.3 s, so the whole bench stays well under a minute.
    group.sampling_mode(SamplingMode::Flat);
    group.sample_size(10);
    group.measurement_time(Duration::from_secs(4));
    group.warm_up_time(Duration::from_secs(1));
    group.throughput(Throughput::Elements(samples as u64));
    group.bench_function("survey_100m_x_100m_2e5_samples", |b| {
        b.iter(|| build_map(black_box(&tracks), &config).expect("valid survey"))
    });
    group.finish();
}

criterion_group!(benches, bench_sample, bench_build);
criterion_main!(benches);

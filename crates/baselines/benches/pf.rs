//! One particle-filter step (motion + weight update + resampling when due) at 1000
//! particles, and one default grid search of a 70-point sequence, on a 40 m synthetic
//! map at 0.1 m. `cargo bench -p baselines --bench pf`.

#[path = "../tests/common/mod.rs"]
mod common;

use std::hint::black_box;
use std::time::Duration;

use baselines::{GridConfig, GridSearch, ParticleFilter, PfConfig};
use criterion::{criterion_group, criterion_main, Criterion};

fn bench(c: &mut Criterion) {
    let field = common::Field::random(11, 40.0);
    let map = field.map(40.0, 0.1);
    let mut g = c.benchmark_group("baselines");
    g.measurement_time(Duration::from_secs(5));
    for n in [1000usize, 4000] {
        let cfg = PfConfig {
            particles: n,
            ..PfConfig::default()
        };
        let mut pf = ParticleFilter::new(cfg, [10.0, 20.0]).unwrap();
        // Walk east and back 0.1 m per update so the particles stay on the map.
        let mut k = 0u64;
        g.bench_function(format!("pf_update_{n}"), |b| {
            b.iter(|| {
                k += 1;
                let dir = if (k / 100) % 2 == 0 { 1.0 } else { -1.0 };
                pf.predict([0.1 * dir, 0.0]);
                let e = pf.estimate().pos_m;
                let f = field.eval(e[0], e[1]);
                black_box(pf.update(&map, f))
            })
        });
    }
    let pts: Vec<[f64; 2]> = (0..70).map(|k| [10.0 + 0.1 * k as f64, 20.0]).collect();
    let feats: Vec<[f64; 2]> = pts
        .iter()
        .map(|p| field.eval(p[0] + 0.3, p[1] - 0.2))
        .collect();
    let mut search = GridSearch::new();
    let cfg = GridConfig::default();
    g.sample_size(10);
    g.bench_function("grid_search_default", |b| {
        b.iter(|| black_box(search.search(&map, &cfg, &pts, &feats).unwrap()))
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);

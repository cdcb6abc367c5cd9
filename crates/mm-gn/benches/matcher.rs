//! One match of a 70-point sequence on a 0.1 m map: coarse-to-fine on and off, with and
//! without the prior-sized search; and `Sequence::push` per magnetometer sample with each
//! feature filter. `cargo bench -p mm-gn`.

#[path = "../tests/common/mod.rs"]
mod common;

use std::hint::black_box;
use std::time::Duration;

use common::{make_case, Field, Source};
use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use mm_gn::{FeatureFilter, Matcher, MatcherConfig, Prior, Sequence, SequenceConfig};

fn bench(c: &mut Criterion) {
    let field = Field::random(1000);
    let map = field.map(0.1);
    let levels = common::pyramid(&map, 5);
    let mut rng = common::rng(99);
    // 70 points each (the first 70 of a 7 m window). Tracking: displaced by up to ±1 m
    // and ±5° with a 0.3 m prior (too narrow for the search: one start). Search: ±2 m,
    // ±10° with a 2 m prior (the default search runs).
    let make = |rng: &mut rand_chacha::ChaCha8Rng, shift_m: f64, phi_deg: f64| {
        (0..32)
            .map(|_| {
                let case = make_case(rng, &field, shift_m, phi_deg, 0.4, [0.0; 2], Source::Field);
                let pts: Vec<[f64; 2]> =
                    case.sequence.iter().skip(1).map(|p| p.position_m).collect();
                let f: Vec<[f64; 2]> = case.sequence.iter().skip(1).map(|p| p.feature_ut).collect();
                (pts, f)
            })
            .collect::<Vec<_>>()
    };
    let tracking = make(&mut rng, 1.0, 5.0);
    let searching = make(&mut rng, 2.0, 10.0);
    assert_eq!(tracking[0].0.len(), 70);
    let base = MatcherConfig::default();
    let single = MatcherConfig {
        search_starts: 1,
        ..base
    };
    let fine_only = MatcherConfig {
        levels_used: 1,
        ..single
    };
    // (name, config, cases, prior). Without a prior all `levels_used` levels run, which
    // is how coarse-to-fine on/off is compared on the same cases.
    let variants: [(&str, MatcherConfig, &Vec<_>, Option<Prior>); 4] = [
        (
            "tracking, default (prior 0.3 m: level 0, one start)",
            base,
            &tracking,
            Some(Prior::isotropic(0.3)),
        ),
        (
            "tracking, coarse-to-fine on (4 levels, no prior)",
            single,
            &tracking,
            None,
        ),
        (
            "tracking, coarse-to-fine off (level 0, no prior)",
            fine_only,
            &tracking,
            None,
        ),
        (
            "search, default (prior 2 m: 9 x 9 grid + 4 descents)",
            base,
            &searching,
            Some(Prior::isotropic(2.0)),
        ),
    ];
    let mut group = c.benchmark_group("match_70_points");
    group
        .sample_size(20)
        .warm_up_time(Duration::from_secs(1))
        .measurement_time(Duration::from_secs(4));
    for (name, cfg, cases, prior) in variants {
        let mut matcher = Matcher::new(cfg).unwrap();
        // Iterations and evaluations per match, reported beside the timing. (Accepted
        // counts include the jump gate of the narrow tracking prior.)
        let (mut it, mut ev, mut acc) = (0usize, 0usize, 0usize);
        for (p, f) in cases.iter() {
            let m = matcher.match_points(&levels, p, f, prior.as_ref()).unwrap();
            it += m.iterations;
            ev += m.evaluations;
            acc += usize::from(m.verdict.is_accepted());
        }
        // CPU time of this thread per match (not wall time: on a shared machine the
        // process is descheduled, which criterion's wall clock counts).
        let reps = 4000;
        let cpu0 = thread_cpu_s();
        for r in 0..reps {
            let (p, f) = &cases[r % cases.len()];
            black_box(matcher.match_points(&levels, p, f, prior.as_ref()).unwrap());
        }
        let cpu_us = cpu0
            .zip(thread_cpu_s())
            .map(|(a, b)| (b - a) / reps as f64 * 1e6);
        eprintln!(
            "{name}: {:.1} accepted GN/LM steps, {:.1} evaluations per match, {acc}/{} accepted, thread CPU time {} per match",
            it as f64 / cases.len() as f64,
            ev as f64 / cases.len() as f64,
            cases.len(),
            cpu_us.map_or("n/a".to_string(), |us| format!("{us:.1} µs"))
        );
        let mut k = 0;
        group.bench_function(name, |b| {
            b.iter(|| {
                let (p, f) = &cases[k % cases.len()];
                k += 1;
                black_box(matcher.match_points(&levels, p, f, prior.as_ref()).unwrap())
            })
        });
    }
    group.finish();
}

/// Feeding a 20 m walk (a sample every 2.5 cm, 801 samples) through a 7 m `Sequence`:
/// the cost per magnetometer sample of each feature filter.
fn bench_push(c: &mut Criterion) {
    let field = Field::random(1000);
    let mut rng = common::rng(7);
    let track = common::walk(&mut rng, 20.0, 0.025, 10.0, 30.0);
    let samples: Vec<([f64; 2], [f64; 2])> =
        track.iter().map(|p| (*p, field.eval(p[0], p[1]))).collect();
    let mut group = c.benchmark_group("sequence_push");
    group
        .sample_size(20)
        .warm_up_time(Duration::from_secs(1))
        .measurement_time(Duration::from_secs(2))
        .throughput(Throughput::Elements(samples.len() as u64));
    for (name, feature_filter) in [
        ("interpolate", FeatureFilter::Interpolate),
        ("bin_mean", FeatureFilter::BinMean),
    ] {
        let mut seq = Sequence::new(SequenceConfig {
            feature_filter,
            ..Default::default()
        })
        .unwrap();
        group.bench_function(name, |b| {
            b.iter(|| {
                seq.clear();
                let mut triggers = 0;
                for (k, (p, f)) in samples.iter().enumerate() {
                    triggers += usize::from(seq.push(k as f64 * 0.02, *p, *f).unwrap());
                }
                black_box((triggers, seq.len()))
            })
        });
    }
    group.finish();
}

/// User + system CPU time of the calling thread, seconds (Linux `/proc`, 100 ticks/s).
fn thread_cpu_s() -> Option<f64> {
    let stat = std::fs::read_to_string("/proc/thread-self/stat").ok()?;
    // Fields after the parenthesised command name; utime and stime are fields 14 and 15.
    let rest = &stat[stat.rfind(')')? + 2..];
    let mut fields = rest.split_whitespace().skip(11);
    let utime: f64 = fields.next()?.parse().ok()?;
    let stime: f64 = fields.next()?.parse().ok()?;
    Some((utime + stime) / 100.0)
}

criterion_group!(benches, bench, bench_push);
criterion_main!(benches);

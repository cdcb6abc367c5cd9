//! One gated 2-D measurement update on the horizontal position (a field update's shape:
//! `H` with two non-zero columns, `M = 2`) on a dense covariance: the Joseph form
//! ([`ErrorEkf::update_gated`]) against the short form ([`ErrorEkf::update_gated_short`]).
//! `cargo bench -p ins-pdr --bench update`.

use criterion::{criterion_group, criterion_main, BatchSize, Criterion};
use ins_pdr::attitude::c_nb_from_euler;
use ins_pdr::{ErrorEkf, ImuNoise, InitialSigmas, N_STATES, POS};
use nalgebra::{Matrix2, SMatrix, Vector2, Vector3};

/// A dense covariance after a few hundred turning epochs.
fn dense() -> ErrorEkf {
    let mut ekf =
        ErrorEkf::from_sigmas(&InitialSigmas::default(), ImuNoise::default()).expect("filter");
    for k in 0..300 {
        let c = c_nb_from_euler(0.1, 0.2, 0.01 * k as f64);
        ekf.predict(&c, &Vector3::new(0.3, -0.2, 9.9), 0.01);
    }
    ekf
}

fn bench(c: &mut Criterion) {
    let base = dense();
    let mut h = SMatrix::<f64, 2, N_STATES>::zeros();
    h.fixed_view_mut::<2, 2>(0, POS.start)
        .copy_from(&Matrix2::new(2.0, -3.0, 0.5, 1.5));
    let r = Matrix2::new(0.3, 0.02, 0.02, 0.25);
    let z = Vector2::new(0.4, -0.3);
    let gate = 1e6;
    let mut g = c.benchmark_group("ekf_update_2x15");
    g.bench_function("joseph", |b| {
        b.iter_batched_ref(
            || base.clone(),
            |ekf| std::hint::black_box(ekf.update_gated("bench", &z, &h, &r, gate)),
            BatchSize::SmallInput,
        )
    });
    g.bench_function("short", |b| {
        b.iter_batched_ref(
            || base.clone(),
            |ekf| std::hint::black_box(ekf.update_gated_short("bench", &z, &h, &r, gate)),
            BatchSize::SmallInput,
        )
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);

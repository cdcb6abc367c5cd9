//! Full per-IMU-sample cost of [`Pdr::push_imu`]: mechanization + EKF predict + static
//! detection + step detection + whatever update falls on the sample (ZUPT / heading hold
//! while standing, step velocity at steps). Data: a simulated 100 Hz walk with stands,
//! turns and a mid-range phone. `cargo bench -p ins-pdr --bench per_sample`.

use criterion::{criterion_group, criterion_main, BatchSize, Criterion, Throughput};
use ins_pdr::{ImuSample, Pdr, PdrConfig, PdrInit};
use sim::{simulate_imu, simulate_walk, GaitParams, ImuErrors, Leg, WalkPlan};

fn samples() -> Vec<ImuSample> {
    let plan = WalkPlan {
        start_m: [0.0, 0.0],
        start_heading_rad: None,
        legs: vec![
            Leg::Stand { duration_s: 5.0 },
            Leg::Walk { to_m: [20.0, 0.0] },
            Leg::Walk { to_m: [20.0, 12.0] },
            Leg::Stand { duration_s: 5.0 },
            Leg::Walk { to_m: [0.0, 12.0] },
            Leg::Walk { to_m: [0.0, 0.0] },
            Leg::Stand { duration_s: 5.0 },
        ],
    };
    let kin = simulate_walk(&plan, &GaitParams::default(), 100.0).expect("walk");
    let imu = simulate_imu(&kin, &ImuErrors::midrange(100.0, 5), 5).expect("imu");
    imu.paired()
        .map(|(t_s, g, a)| ImuSample {
            t_s,
            gyro_rad_s: g,
            accel_m_s2: a,
        })
        .collect()
}

/// An aligned PDR (alignment window consumed) and the rest of the walk, to be timed.
fn aligned(data: &[ImuSample], cfg: PdrConfig) -> (Pdr, &[ImuSample]) {
    let init = PdrInit {
        pos_n_m: [0.0; 3],
        heading_rad: 0.0,
        roll_pitch_rad: None,
    };
    let mut pdr = Pdr::new(cfg, init).expect("pdr");
    let mut k = 0;
    while pdr.state().is_none() {
        pdr.push_imu(&data[k]).expect("align");
        k += 1;
    }
    (pdr, &data[k..])
}

fn bench(c: &mut Criterion) {
    let data = samples();
    let mut g = c.benchmark_group("ins_pdr");
    // The default, and the covariance propagated at every epoch
    // (`cov_interval_s = 0`, the code before the covariance interval existed).
    let every_epoch = PdrConfig {
        cov_interval_s: 0.0,
        ..PdrConfig::default()
    };
    for (name, cfg) in [
        ("push_imu_walk_100hz", PdrConfig::default()),
        ("push_imu_walk_100hz_cov_every_epoch", every_epoch),
    ] {
        let (base, rest) = aligned(&data, cfg);
        g.throughput(Throughput::Elements(rest.len() as u64));
        g.bench_function(name, |b| {
            b.iter_batched_ref(
                || base.clone(),
                |pdr| {
                    for s in rest {
                        std::hint::black_box(pdr.push_imu(s).expect("push"));
                    }
                },
                BatchSize::LargeInput,
            )
        });
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);

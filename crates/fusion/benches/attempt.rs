//! One closed-loop match attempt of the navigator, end to end: the magnetometer sample
//! that completes a metre of the 7 m sequence, with everything it triggers (sequence
//! point, walkable-area check, prior, match, EKF position and heading updates, the
//! sequence moved onto the corrected track). Beside it, for scale, the same navigator's
//! INS/PDR alone over the same samples. `cargo bench -p fusion`.
//!
//! The walk: two laps of a 14 m square on a 30 m map of a smooth field, simulated with a
//! midrange IMU (`tests/common`), closed loop only (`open_loop` off, as the PF baseline
//! has one INS/PDR). Attempts measured: one with the paper's matcher
//! (`tracking_after_accepted` 3, after three accepted matches: one Gauss-Newton descent on
//! the 0.1 m map) and one with the default searching matcher (a grid of shifts on the
//! coarse level, four coarse-to-fine descents). Each iteration starts from a clone of the
//! navigator just before the sample (the clone is not timed).

#[path = "../tests/common/mod.rs"]
mod common;

use std::hint::black_box;
use std::time::Duration;

use criterion::{criterion_group, criterion_main, BatchSize, Criterion};
use fusion::{IntegrationConfig, NavInput, Navigator, NavigatorConfig, Solution};

/// The field of the walk, ENU µT (as in `tests/tracking.rs`).
fn field_n(p: [f64; 3]) -> [f64; 3] {
    let (x, y) = (p[0], p[1]);
    [
        0.0,
        22.0 + 4.0 * (0.9 * x).sin() + 3.0 * (0.7 * y + 0.4 * x).cos(),
        -40.0 + 5.0 * (0.6 * y).sin() * (0.5 * x).cos(),
    ]
}

/// Two consecutive closed-loop attempts, the second after at least `after_attempts` of
/// them and after three accepted ones: the navigator just after the first (`after`) and
/// just before the second (`before`), and the index of the second's magnetometer sample.
struct Case {
    after: Navigator,
    before: Navigator,
    first: usize,
    second: usize,
}

fn prepare(
    config: &NavigatorConfig,
    inputs: &[NavInput],
    map: &mag_map::MagMap,
    after_attempts: usize,
) -> Case {
    let init = common::square_loop_start(0.0);
    // Matching starts after 2 s of alignment, as in `tests/tracking.rs`.
    let start_s = 2.0;
    // The navigator before input `end` (or at the end); the attempts' input indices.
    let run_to = |end: usize| -> (Navigator, Vec<usize>) {
        let mut nav = Navigator::new(map, config.clone(), init).unwrap();
        nav.set_matching(false);
        let mut started = false;
        let mut attempts = Vec::new();
        for (k, input) in inputs.iter().enumerate().take(end) {
            if !started && input.t_s() >= start_s {
                nav.reset_pose(init.pos_n_m, init.heading_rad).unwrap();
                nav.set_matching(true);
                started = true;
            }
            let before = nav.events().len();
            nav.push(input).unwrap();
            if nav.events().len() > before {
                attempts.push(k);
            }
        }
        (nav, attempts)
    };
    let (nav, attempts) = run_to(inputs.len());
    let closed: Vec<bool> = nav
        .events()
        .iter()
        .filter(|e| e.solution == Solution::MmIns)
        .map(|e| e.accepted)
        .collect();
    let n = (after_attempts.max(4)..closed.len())
        .find(|&n| closed[n - 3..n].iter().all(|&a| a))
        .expect("no closed-loop attempt after three accepted ones");
    let (first, second) = (attempts[n - 1], attempts[n]);
    Case {
        after: run_to(first + 1).0,
        before: run_to(second).0,
        first,
        second,
    }
}

fn bench(c: &mut Criterion) {
    let plan = common::square_loop(2);
    let (_, inputs) = common::simulated_inputs(&plan, &field_n, 5);
    let map = common::map_30m(|x, y| {
        let f = field_n([x, y, 0.0]);
        [f[1], f[2]]
    });
    let closed_only = IntegrationConfig {
        open_loop: false,
        ..IntegrationConfig::default()
    };
    let variants = [
        (
            "tracking 3 (the paper's matcher)",
            IntegrationConfig {
                tracking_after_accepted: 3,
                ..closed_only
            },
        ),
        ("default (searching matcher)", closed_only),
    ];
    let mut group = c.benchmark_group("navigator_closed_loop");
    group
        .sample_size(30)
        .warm_up_time(Duration::from_secs(1))
        .measurement_time(Duration::from_secs(3));
    for (name, integration) in variants {
        let config = common::with_integration(integration);
        let case = prepare(&config, &inputs, &map, 20);
        // The attempt once, checked.
        let mut nav = case.before.clone();
        let tracking = nav.tracking_attempts();
        nav.push(&inputs[case.second]).unwrap();
        let e = nav.events().last().unwrap();
        assert!(e.t_s > inputs[case.first].t_s(), "{name}: not an attempt");
        eprintln!(
            "{name}: attempt at t = {:.2} s, accepted {}, {} GN/LM steps, paper's matcher {}; \
             {} inputs from the previous attempt",
            e.t_s,
            e.accepted,
            e.iterations,
            nav.tracking_attempts() > tracking,
            case.second - case.first
        );
        let stretch = &inputs[case.first + 1..=case.second];
        group.bench_function(format!("{name}: the attempt's sample"), |b| {
            b.iter_batched(
                || case.before.clone(),
                |mut nav| {
                    black_box(nav.push(&inputs[case.second]).unwrap());
                    nav
                },
                BatchSize::PerIteration,
            )
        });
        // From just after one attempt to the next one included, with matching on and
        // off: the difference is what one attempt costs above the INS/PDR.
        for (what, matching) in [("matching on", true), ("matching off", false)] {
            group.bench_function(format!("{name}: one trigger period, {what}"), |b| {
                b.iter_batched(
                    || {
                        let mut nav = case.after.clone();
                        nav.set_matching(matching);
                        nav
                    },
                    |mut nav| {
                        for input in stretch {
                            black_box(nav.push(input).unwrap());
                        }
                        nav
                    },
                    BatchSize::PerIteration,
                )
            });
        }
        // The same period through the closed loop's INS/PDR alone (what the PF pays too).
        group.bench_function(format!("{name}: one trigger period, bare INS/PDR"), |b| {
            b.iter_batched(
                || case.after.closed_loop().clone(),
                |mut pdr| {
                    for input in stretch {
                        match input {
                            NavInput::Imu(s) => {
                                black_box(pdr.push_imu(s).unwrap());
                            }
                            NavInput::Mag(m) => {
                                black_box(pdr.push_mag(m).unwrap());
                            }
                        }
                    }
                    pdr
                },
                BatchSize::PerIteration,
            )
        });
    }
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);

//! Prints the figures of docs/results.md (`## ins-pdr`):
//! `cargo test -p ins-pdr --test figures -- --ignored --nocapture`.

mod common;

use common::*;
use ins_pdr::PdrConfig;
use sim::GaitParams;

#[test]
#[ignore = "prints figures; run with --ignored --nocapture"]
fn figures() {
    println!("static 60 s, 100 Hz, mid-range phone:");
    println!("seed | max speed m/s | gyro bias est (°/s) | truth (°/s) | worst rel. error");
    for seed in [1u64, 2, 3] {
        let r = static_60s(seed, PdrConfig::default());
        let e = r.gyro_bias_est_rad_s.map(f64::to_degrees);
        let t = r.gyro_bias_true_rad_s.map(f64::to_degrees);
        let rel = (0..3)
            .map(|k| ((e[k] - t[k]) / t[k]).abs())
            .fold(0.0, f64::max);
        println!(
            "{seed} | {:.4} | [{:.4}, {:.4}, {:.4}] | [{:.4}, {:.4}, {:.4}] | {:.1} %",
            r.max_speed_m_s,
            e[0],
            e[1],
            e[2],
            t[0],
            t[1],
            t[2],
            rel * 100.0
        );
    }
    let gait = GaitParams::default();
    let k = calibrate_k(&gait, 100.0, 101);
    println!("\nWeinberg K calibrated on a separate 30 m walk: {k:.4}");
    println!("straight 100 m, 100 Hz:");
    println!("seed | steps (truth) | distance m | end error m");
    for seed in [11u64, 12, 13, 14] {
        let r = run_walk(&straight_100m_plan(), &gait, 100.0, seed, config_with_k(k));
        println!(
            "{seed} | {} ({}) | {:.2} | {:.2}",
            r.steps_detected, r.steps_true, r.distance_m, r.end_error_m
        );
    }
    println!("\nclosed 4-turn loop (20 x 12 m + 5 m), 100 Hz, default K:");
    println!("seed | end heading error ° | end position error m | steps (truth)");
    for seed in [21u64, 22, 23, 24] {
        let r = run_walk(&loop_plan(), &gait, 100.0, seed, PdrConfig::default());
        println!(
            "{seed} | {:.2} | {:.2} | {} ({})",
            r.end_heading_error_deg, r.end_error_m, r.steps_detected, r.steps_true
        );
    }
}

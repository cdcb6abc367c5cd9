//! The step velocity update's noise on survey walks against the test walks' closed loop
//! (docs/results.md, `### Step sigma from the survey walks (session 21, branch seed21)`).
//!
//! `cargo run --release -p magloc --example step_sigma_survey -- FORMAT OUT --survey LOG..
//! --test LOG.. [--config FILE]` prints one line per walk: for a survey walk the mean of
//! the adaptive step sigmas' samples `(ν² − H P Hᵀ) / σ²` over its stride updates
//! (`fusion::survey::step_noise_ratio_sums`) with its PDR unaided and with a position fix
//! at every mark (sigmas 0.5 and 1 m); for a test walk the same mean over its closed
//! loop's updates (`Pdr::step_sigma_ratio_sums`, the whole walk) under the configuration
//! given (the samples are collected without changing any update), and over its open
//! loop's (the navigator's unaided PDR). Each mean is shown as
//! its factor on the sigma, `sqrt(mean)`, with the counted updates, forward and lateral.
//! The last lines pool each kind over the walks per phone model. OUT is not written.

#[path = "common/survey_test.rs"]
mod common;

use std::collections::BTreeMap;

use anyhow::Result;
use magloc::dataset::load_walk;

fn factor(sum: f64, n: u64) -> f64 {
    if n == 0 {
        f64::NAN
    } else {
        (sum / n as f64).max(0.0).sqrt()
    }
}

/// Pooled sums per phone model and kind.
type Pool = BTreeMap<(String, &'static str), ([f64; 2], [u64; 2])>;

fn add(pool: &mut Pool, phone: &str, kind: &'static str, s: [f64; 2], n: [u64; 2]) {
    let e = pool.entry((phone.to_string(), kind)).or_default();
    for k in 0..2 {
        e.0[k] += s[k];
        e.1[k] += n[k];
    }
}

fn line(what: &str, kind: &str, s: [f64; 2], n: [u64; 2]) {
    println!(
        "{what:<50} {kind:<10} fwd {:.3} ({:>4})  lat {:.3} ({:>4})",
        factor(s[0], n[0]),
        n[0],
        factor(s[1], n[1]),
        n[1]
    );
}

fn main() -> Result<()> {
    let st = common::survey_test(
        "step_sigma_survey FORMAT OUT --survey LOG.. --test LOG.. [--config FILE]",
    )?;
    let mut pool = Pool::new();
    // The closed loop's PDR settings; the samples' bias is already removed.
    let mut pdr_cfg = st.config.navigator.closed_loop_pdr_config();
    pdr_cfg.mag_bias_ut = [0.0; 3];
    for path in &st.survey {
        let mut walk = load_walk(path, st.format, &st.opts)?;
        let (bias, _) = st.calibrations.bias_for(&walk);
        walk.remove_mag_bias(bias);
        for (kind, sigma) in [("unaided", 0.0), ("marks0.5", 0.5), ("marks1", 1.0)] {
            let (s, n) = fusion::survey::step_noise_ratio_sums(
                &walk.imu,
                &walk.mag,
                &walk.marks,
                &pdr_cfg,
                sigma,
            )?;
            line(&walk.name, kind, s, n);
            add(&mut pool, walk.phone(), kind, s, n);
        }
    }
    let nav_map = st.map.nav_map(&st.config);
    for path in &st.test {
        let mut config = st.config.clone();
        config.navigator.pdr.step_sigma_adapt_strides = 1.0;
        config.navigator.pdr.step_sigma_adapt_limits = [1.0, 1.0];
        config.navigator.pdr.step_sigma_adapt_lateral_limits = [1.0, 1.0];
        let Some((walk, init, mut nav)) = common::test_navigator(
            path,
            st.format,
            &st.opts,
            &st.calibrations,
            &config,
            &nav_map,
        )?
        else {
            continue;
        };
        let t0 = walk.truth[0].t_s;
        nav.hold_axis_votes();
        let mut positioning = false;
        for input in fusion::merge_inputs(&walk.imu, &walk.mag) {
            if !positioning && input.t_s() >= t0 {
                nav.reset_pose(init.pos_n_m, init.heading_rad)?;
                nav.set_matching(true);
                positioning = true;
            }
            let _: Option<_> = nav.push(&input)?;
        }
        let (s, n) = nav.closed_loop().step_sigma_ratio_sums();
        line(&walk.name, "closed", s, n);
        add(&mut pool, walk.phone(), "closed", s, n);
        // The open loop (`navigator.integration.open_loop`): the same walk's PDR unaided.
        let (s, n) = nav.open_loop().step_sigma_ratio_sums();
        line(&walk.name, "open", s, n);
        add(&mut pool, walk.phone(), "open", s, n);
    }
    println!("pooled per phone model:");
    for ((phone, kind), (s, n)) in &pool {
        line(phone, kind, *s, *n);
    }
    Ok(())
}

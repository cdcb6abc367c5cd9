//! The adaptive step noise along test walks (`docs/results.md`, `### The adaptive step
//! noise across events (session 21, branch adapt21)`): what the closed loop's factor on
//! the forward step sigma does around IMU gaps, re-acquisitions and fixes.
//!
//! `cargo run --release -p magloc --example adapt_diag -- FORMAT OUT --survey A B ..
//! --test C D .. [--config FILE]` runs every test walk as `magloc eval` does
//! (`fusion::runner::run_on`'s loop) and writes `OUT.csv`, one row per closed-loop stride
//! update (and one per closed-loop match attempt: accepted, recovered, gated or
//! rejected): the log, time, the MM/INS output's error against
//! the truth interpolated there (m), the forward factor in use after the update and the
//! forward updates counted (`Pdr::step_sigma_factors`), the update's forward sample
//! `(ν² − H P Hᵀ) / σ²`, its filter share `H P Hᵀ / σ²` and whether it was counted
//! (`Pdr::step_sigma_last`), the IMU gaps bridged and pose resets so far, and the kind of
//! row (`step`, `fix`, `fix-recovered`, `gated`, `reject-REASON`).
use std::io::Write;

use anyhow::Result;
use fusion::metrics::track_position_at;
use fusion::{initial_state, merge_inputs, Navigator};
use magloc::dataset::load_walk;

#[path = "common/survey_test.rs"]
mod survey_test;
use survey_test::{survey_test, SurveyTest};

fn main() -> Result<()> {
    let SurveyTest {
        format,
        out,
        config,
        opts,
        calibrations: cal,
        map,
        test,
        ..
    } = survey_test("adapt_diag FORMAT OUT --survey LOG.. --test LOG.. [--config FILE]")?;
    let nav_map = map.nav_map(&config);
    let mut f = std::fs::File::create(out.with_extension("csv"))?;
    writeln!(
        f,
        "log,t_s,err_m,factor,counted,sample,share,took,gaps,resets,kind"
    )?;
    for path in &test {
        let mut walk = load_walk(path, format, &opts)?;
        let cfg = map.config_for(&walk, &config);
        let (bias, _) = cal.bias_for(&walk);
        walk.remove_mag_bias(bias);
        let Some(mut init) = initial_state(&walk.truth, cfg.init_baseline_m) else {
            continue;
        };
        init.pos_n_m[0] += cfg.init_error.position_m[0];
        init.pos_n_m[1] += cfg.init_error.position_m[1];
        init.heading_rad += cfg.init_error.heading_deg.to_radians();
        let mut nav_cfg = cfg.navigator.clone();
        nav_cfg.pdr.mag_bias_ut = [0.0; 3];
        let mut nav = Navigator::on(&nav_map, nav_cfg, init)?;
        nav.set_matching(false);
        nav.hold_axis_votes();
        let t0 = walk.truth[0].t_s;
        let mut positioning = false;
        let mut seen = 0usize;
        let mut last_key = None;
        let mut err = f64::NAN;
        for input in merge_inputs(&walk.imu, &walk.mag) {
            if !positioning && input.t_s() >= t0 {
                nav.reset_pose(init.pos_n_m, init.heading_rad)?;
                nav.set_matching(true);
                positioning = true;
            }
            let o = nav.push(&input)?;
            if let (true, Some(o)) = (positioning, o) {
                if let Some(tr) = track_position_at(&walk.truth, o.t_s) {
                    err = (o.mm_ins_m[0] - tr[0]).hypot(o.mm_ins_m[1] - tr[1]);
                }
            }
            let pdr = nav.closed_loop();
            let ([ff, _], [n, _]) = pdr.step_sigma_factors();
            let last = pdr.step_sigma_last();
            let (gaps, resets) = (pdr.gaps_bridged(), pdr.pose_resets());
            let t = input.t_s();
            let mut row = |kind: &str| {
                writeln!(
                    f,
                    "{},{:.2},{:.3},{:.4},{},{:.3},{:.3},{},{},{},{}",
                    walk.name,
                    t,
                    err,
                    ff,
                    n,
                    last.sample[0],
                    last.filter_share[0],
                    u8::from(last.counted[0]),
                    gaps,
                    resets,
                    kind
                )
            };
            let key = (last.sample[0].to_bits(), n, resets);
            if last_key != Some(key) {
                last_key = Some(key);
                row("step")?;
            }
            let ev = nav.events();
            for e in &ev[seen..] {
                if e.solution != fusion::Solution::MmIns {
                    continue;
                }
                if e.accepted {
                    row(if e.recovered { "fix-recovered" } else { "fix" })?;
                } else if e.gated {
                    row("gated")?;
                } else if let Some(r) = e.reject {
                    row(&format!("reject-{r:?}"))?;
                }
            }
            seen = ev.len();
        }
    }
    Ok(())
}

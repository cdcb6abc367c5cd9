//! Field updates while tracking (`IntegrationConfig::field_sigma_ut`): a simulated walk of
//! two laps of a 14 m square on a map whose field is the simulation's, with a step length
//! 8 % off the PDR's model so that the track drifts along between the matches. With the
//! updates on (the default), the closed loop is corrected between its 7 m matches too: its track is
//! closer to the truth, and off they never run.

mod common;

use fusion::{IntegrationConfig, NavInput, Navigator, Solution};
use sim::WalkPlan;

/// The field of the test, ENU µT (features `[m_h, m_v]` vary on a 2-5 m scale).
fn field_n(p: [f64; 3]) -> [f64; 3] {
    let (x, y) = (p[0], p[1]);
    [
        0.0,
        22.0 + 4.0 * (0.9 * x).sin() + 3.0 * (0.7 * y + 0.4 * x).cos(),
        -40.0 + 5.0 * (0.6 * y).sin() * (0.5 * x).cos(),
    ]
}

struct Outcome {
    nav: Navigator,
    /// RMS horizontal error of the closed-loop output after the first accepted match, m.
    rms_m: f64,
    accepted: usize,
}

fn walk(integration: IntegrationConfig) -> Outcome {
    let plan: WalkPlan = common::square_loop(2);
    let (kin, inputs) = common::simulated_inputs(&plan, &field_n, 5);
    let map = common::map_30m(|x, y| {
        let f = field_n([x, y, 0.0]);
        [f[1], f[2]]
    });
    let mut config = common::with_integration(integration);
    // The walker's strides are 8 % longer than the PDR's step-length model says.
    config.pdr.step.weinberg_k *= 0.92;
    let init = common::square_loop_start(0.0);
    let truth = |t_s: f64| common::truth_at(&kin, t_s);
    let mut nav = Navigator::new(&map, config, init).unwrap();
    nav.set_matching(false);
    let (mut sum2, mut n, mut started) = (0.0, 0usize, false);
    for input in &inputs {
        if !started && input.t_s() >= 2.0 {
            nav.reset_pose(init.pos_n_m, init.heading_rad).unwrap();
            nav.set_matching(true);
            started = true;
        }
        let out = nav.push(input).unwrap();
        let first_fix = nav
            .events()
            .iter()
            .any(|e| e.solution == Solution::MmIns && e.accepted);
        if let (Some(o), true, NavInput::Imu(_)) = (out, first_fix, input) {
            let q = truth(o.t_s);
            sum2 += (o.mm_ins_m[0] - q[0]).powi(2) + (o.mm_ins_m[1] - q[1]).powi(2);
            n += 1;
        }
    }
    assert!(n > 1000, "{n} outputs after the first fix");
    let accepted = nav
        .events()
        .iter()
        .filter(|e| e.solution == Solution::MmIns && e.accepted)
        .count();
    Outcome {
        nav,
        rms_m: (sum2 / n as f64).sqrt(),
        accepted,
    }
}

#[test]
fn field_updates_correct_the_track_between_matches() {
    let off = walk(IntegrationConfig {
        field_sigma_ut: 0.0,
        ..IntegrationConfig::default()
    });
    // On by default; every trigger matched (`field_match_every` 1) so that the
    // accepted matches compare one to one.
    let on = walk(IntegrationConfig {
        field_match_every: 1,
        ..IntegrationConfig::default()
    });
    eprintln!(
        "closed-loop RMS after the first fix: off {:.3} m ({} accepted), on {:.3} m ({} accepted, {} field updates)",
        off.rms_m,
        off.accepted,
        on.rms_m,
        on.accepted,
        on.nav.aids().field_updates
    );
    assert_eq!(off.nav.aids().field_updates, 0);
    // Two laps of 56 m: an update every 0.2 m while locked.
    assert!(
        on.nav.aids().field_updates > 200,
        "{}",
        on.nav.aids().field_updates
    );
    assert!(
        on.rms_m < 0.9 * off.rms_m,
        "on {:.3} vs off {:.3}",
        on.rms_m,
        off.rms_m
    );
    assert!(
        on.accepted + 5 >= off.accepted,
        "{} vs {}",
        on.accepted,
        off.accepted
    );
}

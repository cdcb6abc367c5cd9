//! `IntegrationConfig::output_fix_share` (default 0.5) end to end: a simulated walk over an exact
//! synthetic map. The share moves only the `mm_ins` output towards each accepted fix:
//! the closed loop itself (its matches, their verdicts and positions, its heading) is
//! the same as without it, while the output right after each accepted fix is closer to
//! the fix, and further than the hold distance from a fix it is the filter's again.

mod common;

use fusion::{IntegrationConfig, MatchEvent, NavOutput, Solution};

use common::smooth_field as field;

struct Run {
    events: Vec<MatchEvent>,
    outputs: Vec<NavOutput>,
    /// Index into `outputs` of the first output after each accepted closed-loop fix, and
    /// the fix's event.
    after_fix: Vec<(usize, MatchEvent)>,
}

fn run(integration: IntegrationConfig) -> Run {
    let map = common::map_30m(field);
    let plan = common::square_loop(1);
    let field_n = |p: [f64; 3]| {
        let m = field(p[0], p[1]);
        [0.0, m[0], m[1]]
    };
    let (_, inputs) = common::simulated_inputs(&plan, &field_n, 5);
    let init = common::square_loop_start(0.0);
    let config = common::with_integration(integration);
    let mut outputs = Vec::new();
    let mut after_fix = Vec::new();
    let mut pending: Option<MatchEvent> = None;
    let mut seen = 0;
    let nav = common::run_navigator_each(&map, config, init, &inputs, Some(2.0), |nav, out| {
        if let Some(out) = out {
            if let Some(e) = pending.take() {
                after_fix.push((outputs.len(), e));
            }
            outputs.push(*out);
        }
        let events = nav.events();
        for e in &events[seen..] {
            if e.solution == Solution::MmIns && e.accepted {
                pending = Some(*e);
            }
        }
        seen = events.len();
    });
    Run {
        events: nav.events().to_vec(),
        outputs,
        after_fix,
    }
}

fn off() -> IntegrationConfig {
    IntegrationConfig {
        output_fix_share: 0.0,
        ..IntegrationConfig::default()
    }
}

fn dist(a: [f64; 2], b: [f64; 2]) -> f64 {
    (a[0] - b[0]).hypot(a[1] - b[1])
}

#[test]
fn the_share_moves_the_output_towards_each_fix_and_leaves_the_filter_alone() {
    let off = run(off());
    let on = run(IntegrationConfig {
        output_fix_share: 1.0,
        ..IntegrationConfig::default()
    });
    // The loop is the same: every match, its verdict and position, and the heading.
    assert_eq!(off.events, on.events);
    assert_eq!(off.outputs.len(), on.outputs.len());
    for (a, b) in off.outputs.iter().zip(&on.outputs) {
        assert_eq!(a.heading_rad, b.heading_rad);
    }
    assert!(on.after_fix.len() >= 10, "{} fixes", on.after_fix.len());
    // Right after a fix the output has moved on from the filter's towards the fix: by
    // the part of the correction the filter did not take, along it and shorter.
    let (mut along, mut checked) = (0, 0);
    for ((i, e), (j, _)) in on.after_fix.iter().zip(&off.after_fix) {
        assert_eq!(i, j);
        let inn = [
            e.position_m[0] - e.predicted_m[0],
            e.position_m[1] - e.predicted_m[1],
        ];
        let n = inn[0].hypot(inn[1]);
        if n < 0.05 {
            continue;
        }
        let a = off.outputs[*j].mm_ins_m;
        let b = on.outputs[*i].mm_ins_m;
        let moved = [b[0] - a[0], b[1] - a[1]];
        checked += 1;
        let cos = (moved[0] * inn[0] + moved[1] * inn[1]) / (moved[0].hypot(moved[1]) * n);
        if cos > 0.7 && moved[0].hypot(moved[1]) < n {
            along += 1;
        }
    }
    assert!(checked >= 5, "{checked} fixes with a correction");
    assert!(
        along * 10 >= checked * 8,
        "{along} of {checked} along the correction"
    );
    // Off, the output is the filter's, and so it is with the share before the first fix.
    let first = on.after_fix[0].0;
    for k in 0..first {
        assert_eq!(off.outputs[k].mm_ins_m, on.outputs[k].mm_ins_m);
    }
}

#[test]
fn the_offset_is_dropped_beyond_the_hold_distance() {
    let off = run(off());
    // A hold of 0 m: the offset shows only while nothing was walked since the fix.
    let on = run(IntegrationConfig {
        output_fix_share: 1.0,
        output_fix_hold_m: 0.0,
        ..IntegrationConfig::default()
    });
    let differ = off
        .outputs
        .iter()
        .zip(&on.outputs)
        .filter(|(a, b)| dist(a.mm_ins_m, b.mm_ins_m) > 1e-9)
        .count();
    assert!(
        differ * 20 < off.outputs.len(),
        "{differ} of {} outputs moved",
        off.outputs.len()
    );
}

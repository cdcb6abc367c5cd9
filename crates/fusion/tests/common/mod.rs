//! Shared by the simulated-walk tests of the navigator: a `sim` walk as navigator inputs,
//! and a run that starts matching at a given time.

#![allow(dead_code)]

use fusion::{
    merge_inputs, IntegrationConfig, NavInput, NavMap, NavOutput, Navigator, NavigatorConfig,
    Solution,
};
use ins_pdr::{ImuSample, MagSample, PdrInit};
use mag_map::MagMap;
use sim::{
    simulate_imu, simulate_mag, simulate_walk, GaitParams, ImuErrors, Kinematics, Leg, MagErrors,
    WalkPlan,
};

/// `laps` of a 14 m x 14 m loop from (8, 6) m after a 3 s stand, inside the 30 m
/// square of [`map_30m`].
pub fn square_loop(laps: usize) -> WalkPlan {
    let mut legs = vec![Leg::Stand { duration_s: 3.0 }];
    for _ in 0..laps {
        for p in [[22.0, 6.0], [22.0, 20.0], [8.0, 20.0], [8.0, 6.0]] {
            legs.push(Leg::Walk { to_m: p });
        }
    }
    WalkPlan {
        start_m: [8.0, 6.0],
        start_heading_rad: None,
        legs,
    }
}

/// The start of [`square_loop`], at `heading_rad` (0 = along its first side, east).
pub fn square_loop_start(heading_rad: f64) -> PdrInit {
    PdrInit {
        pos_n_m: [8.0, 6.0, 0.0],
        heading_rad,
        roll_pitch_rad: None,
    }
}

/// Corners of [`square_loop`]'s square, metres.
pub const SQUARE: [[f64; 2]; 4] = [[8.0, 6.0], [22.0, 6.0], [22.0, 20.0], [8.0, 20.0]];

/// Distance from `p` to the sides of [`SQUARE`], metres.
pub fn off_square_m(p: [f64; 2]) -> f64 {
    (0..4)
        .map(|k| {
            let (a, b) = (SQUARE[k], SQUARE[(k + 1) % 4]);
            let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
            let t =
                (((p[0] - a[0]) * dx + (p[1] - a[1]) * dy) / (dx * dx + dy * dy)).clamp(0.0, 1.0);
            (p[0] - a[0] - t * dx).hypot(p[1] - a[1] - t * dy)
        })
        .fold(f64::INFINITY, f64::min)
}

/// [`map_30m`] with a flat field `[20, -40]` µT (no match can be accepted), covered only
/// within `band_m` of the sides of [`SQUARE`].
pub fn flat_band_map(band_m: f64) -> MagMap {
    let mut map = map_30m(|_, _| [20.0, -40.0]);
    for j in 0..map.height() {
        for i in 0..map.width() {
            let (x, y) = map.node_position(i, j);
            if off_square_m([x, y]) > band_m {
                map.set_node(i, j, [0.0, 0.0], mag_map::SUPPORT_UNCOVERED);
            }
        }
    }
    map
}

/// The default navigator with `integration`.
pub fn with_integration(integration: IntegrationConfig) -> NavigatorConfig {
    NavigatorConfig {
        integration,
        ..NavigatorConfig::default()
    }
}

/// `config` with the design of sessions 1-15 that session 16's defaults replaced: the
/// constant step design (`step_update_transition` false), no stand heading from the
/// magnetometer, the significance test's trials factor by the prior's width (exponent
/// 1, no suspect exponent). The walks of the tests that pin it were measured with that
/// design (their thresholds sit on the matcher's acceptance of the first windows).
pub fn sessions_1_15(mut config: NavigatorConfig) -> NavigatorConfig {
    config.pdr.step_update_transition = false;
    config.pdr.stand_mag.enabled = false;
    config.matcher.significance_prior_exponent = 1.0;
    config.integration.suspect_significance_exponent = None;
    config
}

/// A smooth field `[m_h, m_v]` with structure at 1-4 m over a 30 m square.
pub fn smooth_field(x: f64, y: f64) -> [f64; 2] {
    [
        25.0 + 4.0 * (0.9 * x).sin() * (0.7 * y).cos() + 2.0 * (0.37 * x + 0.53 * y).sin(),
        -43.0 + 3.0 * (0.6 * y).sin() + 2.5 * (1.1 * x - 0.4 * y).cos(),
    ]
}

/// A 0.1 m map of `[m_h, m_v]` = `field(x, y)` over the square (0, 0)-(30, 30) m.
pub fn map_30m(field: impl Fn(f64, f64) -> [f64; 2]) -> MagMap {
    MagMap::from_fn(0.0, 0.0, 0.1, 301, 301, |x, y| {
        let m = field(x, y);
        [m[0] as f32, m[1] as f32]
    })
    .unwrap()
}

/// `plan` walked at the default gait and sampled at 100 Hz; a midrange IMU (seed `seed`)
/// and a perfect 50 Hz magnetometer reading the ENU field `field_n` (seed `seed + 1`),
/// merged in time order.
pub fn simulated_inputs(
    plan: &WalkPlan,
    field_n: &dyn Fn([f64; 3]) -> [f64; 3],
    seed: u64,
) -> (Kinematics, Vec<NavInput>) {
    let kin = simulate_walk(plan, &GaitParams::default(), 100.0).unwrap();
    let s = simulate_imu(&kin, &ImuErrors::midrange(100.0, seed), seed).unwrap();
    let imu: Vec<ImuSample> = s
        .gyro
        .iter()
        .zip(&s.accel)
        .map(|(g, a)| ImuSample {
            t_s: g.t_s,
            gyro_rad_s: g.xyz,
            accel_m_s2: a.xyz,
        })
        .collect();
    let mag: Vec<MagSample> = simulate_mag(&kin, field_n, &MagErrors::perfect(50.0), seed + 1)
        .unwrap()
        .iter()
        .map(|m| MagSample {
            t_s: m.t_s,
            field_ut: m.field_ut,
        })
        .collect();
    (kin, merge_inputs(&imu, &mag))
}

/// Runs `inputs` through a navigator on `map`; matching starts at `start_s`, from `init`'s
/// pose (before that the PDR aligns), or at once when `start_s` is `None`.
pub fn run_navigator(
    map: &MagMap,
    config: NavigatorConfig,
    init: PdrInit,
    inputs: &[NavInput],
    start_s: Option<f64>,
) -> Navigator {
    run_navigator_with(map, config, init, inputs, start_s, |_| {})
}

/// [`run_navigator`], handing every output to `on_output`.
pub fn run_navigator_with(
    map: &MagMap,
    config: NavigatorConfig,
    init: PdrInit,
    inputs: &[NavInput],
    start_s: Option<f64>,
    mut on_output: impl FnMut(&NavOutput),
) -> Navigator {
    run_navigator_each(map, config, init, inputs, start_s, |_, out| {
        if let Some(out) = out {
            on_output(out);
        }
    })
}

/// [`run_navigator`], handing the navigator and its output (if any) to `after_push`
/// after every input.
pub fn run_navigator_each(
    map: &MagMap,
    config: NavigatorConfig,
    init: PdrInit,
    inputs: &[NavInput],
    start_s: Option<f64>,
    after_push: impl FnMut(&Navigator, Option<&NavOutput>),
) -> Navigator {
    let nav_map = NavMap::new(map, &config.integration);
    run_navigator_on_each(&nav_map, config, init, inputs, start_s, after_push)
}

/// [`run_navigator_each`] on a prepared [`NavMap`].
pub fn run_navigator_on_each(
    nav_map: &NavMap,
    config: NavigatorConfig,
    init: PdrInit,
    inputs: &[NavInput],
    start_s: Option<f64>,
    mut after_push: impl FnMut(&Navigator, Option<&NavOutput>),
) -> Navigator {
    let mut nav = Navigator::on(nav_map, config, init).unwrap();
    let mut started = start_s.is_none();
    nav.set_matching(started);
    for input in inputs {
        if !started && start_s.is_some_and(|t| input.t_s() >= t) {
            nav.reset_pose(init.pos_n_m, init.heading_rad).unwrap();
            nav.set_matching(true);
            started = true;
        }
        let out = nav.push(input).unwrap();
        after_push(&nav, out.as_ref());
    }
    nav
}

/// The closed loop's (`mm_ins`) accepted and attempted matches of `nav` so far.
pub fn closed_loop_accepted(nav: &Navigator) -> (usize, usize) {
    let closed = nav
        .events()
        .iter()
        .filter(|e| e.solution == Solution::MmIns);
    (
        closed.clone().filter(|e| e.accepted).count(),
        closed.count(),
    )
}

/// The true position of `kin` at `t_s` (the first truth sample at or after it), metres.
pub fn truth_at(kin: &Kinematics, t_s: f64) -> [f64; 3] {
    let k = kin
        .samples
        .partition_point(|s| s.t_s < t_s)
        .min(kin.samples.len() - 1);
    kin.samples[k].pos_n_m
}

/// splitmix64 (no extra dev-dependency).
struct Rng(u64);

impl Rng {
    fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^= z >> 31;
        lo + (hi - lo) * ((z >> 11) as f64 / (1u64 << 53) as f64)
    }
}

/// A mid-latitude `[m_h, m_v]` plus 400 random Gaussian bumps 0.5-2.5 m wide over a
/// 30 m square (seeded).
pub struct BumpField {
    bumps: Vec<([f64; 2], f64, [f64; 2])>,
}

impl BumpField {
    pub fn new(seed: u64) -> Self {
        let mut rng = Rng(seed);
        let bumps = (0..400)
            .map(|_| {
                let w = rng.uniform(0.5, 2.5);
                let a = 2.0 + 2.0 * w;
                (
                    [rng.uniform(-5.0, 35.0), rng.uniform(-5.0, 35.0)],
                    1.0 / (2.0 * w * w),
                    [a * rng.uniform(-1.0, 1.0), a * rng.uniform(-1.0, 1.0)],
                )
            })
            .collect();
        Self { bumps }
    }

    /// `[m_h, m_v]` at `(x, y)`, µT.
    pub fn eval(&self, x: f64, y: f64) -> [f64; 2] {
        let mut m = [25.0, -43.0];
        for (c, k, a) in &self.bumps {
            let d2 = (x - c[0]).powi(2) + (y - c[1]).powi(2);
            if d2 * k < 12.0 {
                let e = (-d2 * k).exp();
                m[0] += a[0] * e;
                m[1] += a[1] * e;
            }
        }
        m
    }
}

/// A smooth test field, ENU µT (features `[m_h, m_v]` vary on a 2-5 m scale).
pub fn wavy_field_n(p: [f64; 3]) -> [f64; 3] {
    let (x, y) = (p[0], p[1]);
    [
        0.0,
        22.0 + 4.0 * (0.9 * x).sin() + 3.0 * (0.7 * y + 0.4 * x).cos(),
        -40.0 + 5.0 * (0.6 * y).sin() * (0.5 * x).cos(),
    ]
}

/// Two laps of [`square_loop`] over [`wavy_field_n`] on its exact map, the walker's
/// strides 8 % longer than the PDR's step-length model (so that the track drifts along
/// between the matches), matching from 2 s: the navigator after the walk and the RMS
/// horizontal error of its closed-loop output after the first accepted match, m.
pub fn strided_square_walk(integration: IntegrationConfig) -> (Navigator, f64) {
    let plan = square_loop(2);
    let (kin, inputs) = simulated_inputs(&plan, &wavy_field_n, 5);
    let map = map_30m(|x, y| {
        let f = wavy_field_n([x, y, 0.0]);
        [f[1], f[2]]
    });
    let mut config = sessions_1_15(with_integration(integration));
    config.pdr.step.weinberg_k *= 0.92;
    let init = square_loop_start(0.0);
    let (mut sum2, mut n) = (0.0, 0usize);
    // Outputs come at IMU epochs only.
    let nav = run_navigator_each(&map, config, init, &inputs, Some(2.0), |nav, out| {
        let first_fix = || {
            nav.events()
                .iter()
                .any(|e| e.solution == fusion::Solution::MmIns && e.accepted)
        };
        if let Some(o) = out.filter(|_| first_fix()) {
            let q = truth_at(&kin, o.t_s);
            sum2 += (o.mm_ins_m[0] - q[0]).powi(2) + (o.mm_ins_m[1] - q[1]).powi(2);
            n += 1;
        }
    });
    assert!(n > 1000, "{n} outputs after the first fix");
    (nav, (sum2 / n as f64).sqrt())
}

/// The start pose of [`bump_walk`]: (4, 6) m, heading east.
pub const BUMP_WALK_INIT: PdrInit = PdrInit {
    pos_n_m: [4.0, 6.0, 0.0],
    heading_rad: 0.0,
    roll_pitch_rad: None,
};

/// The first truth instant of `kin` at which the walker is at `x_m` or east of it, s.
pub fn time_reaching_x(kin: &Kinematics, x_m: f64) -> f64 {
    kin.samples
        .iter()
        .find(|s| s.pos_n_m[0] >= x_m)
        .map(|s| s.t_s)
        .unwrap()
}

/// A walk over a [`BumpField`] (seed 11) on its exact map: from [`BUMP_WALK_INIT`]
/// after a 3 s stand, through the points `to_m`, simulated with seed 5 and the
/// magnetometer reading the field (horizontal part north). The map, the walk's truth
/// and its inputs.
pub fn bump_walk(to_m: &[[f64; 2]]) -> (MagMap, Kinematics, Vec<NavInput>) {
    let field = BumpField::new(11);
    let map = map_30m(|x, y| field.eval(x, y));
    let field_n = |p: [f64; 3]| {
        let m = field.eval(p[0], p[1]);
        [0.0, m[0], m[1]]
    };
    let mut legs = vec![Leg::Stand { duration_s: 3.0 }];
    legs.extend(to_m.iter().map(|&to_m| Leg::Walk { to_m }));
    let p = BUMP_WALK_INIT.pos_n_m;
    let plan = WalkPlan {
        start_m: [p[0], p[1]],
        start_heading_rad: Some(BUMP_WALK_INIT.heading_rad),
        legs,
    };
    let (kin, inputs) = simulated_inputs(&plan, &field_n, 5);
    (map, kin, inputs)
}

/// `laps` of [`square_loop`] over a [`BumpField`] (seed 11) on its exact map, the
/// magnetometer reading the field plus `up_offset_ut` on its ENU vertical and plus
/// `bias_b_ut` in the body frame, run from 2 s with `integration` and every trigger
/// matched (`field_match_every` 1, so that the accepted matches of two runs compare one
/// to one).
pub fn biased_bump_walk(
    laps: usize,
    up_offset_ut: f64,
    bias_b_ut: [f64; 3],
    integration: IntegrationConfig,
) -> Navigator {
    biased_bump_walk_on(laps, up_offset_ut, bias_b_ut, integration, |_| {})
}

/// [`biased_bump_walk`] on its map as `edit` leaves it (e.g. with nodes uncovered).
pub fn biased_bump_walk_on(
    laps: usize,
    up_offset_ut: f64,
    bias_b_ut: [f64; 3],
    integration: IntegrationConfig,
    edit: impl FnOnce(&mut MagMap),
) -> Navigator {
    biased_bump_walk_rated(laps, up_offset_ut, bias_b_ut, integration, edit, None)
}

/// [`biased_bump_walk_on`] on a map whose survey is said to have repeated itself at
/// `survey_repeatability` ([`NavMap::with_survey_repeatability`]).
pub fn biased_bump_walk_rated(
    laps: usize,
    up_offset_ut: f64,
    bias_b_ut: [f64; 3],
    integration: IntegrationConfig,
    edit: impl FnOnce(&mut MagMap),
    survey_repeatability: Option<f64>,
) -> Navigator {
    let field = BumpField::new(11);
    let mut map = map_30m(|x, y| field.eval(x, y));
    edit(&mut map);
    let plan = square_loop(laps);
    // ENU field whose [m_h, m_v] feature is the map's (horizontal part north).
    let field_n = |p: [f64; 3]| {
        let m = field.eval(p[0], p[1]);
        [0.0, m[0], m[1] + up_offset_ut]
    };
    let (_, mut inputs) = simulated_inputs(&plan, &field_n, 4);
    for input in &mut inputs {
        if let NavInput::Mag(m) = input {
            for (v, b) in m.field_ut.iter_mut().zip(bias_b_ut) {
                *v += b;
            }
        }
    }
    let config = sessions_1_15(with_integration(IntegrationConfig {
        field_match_every: 1,
        ..integration
    }));
    let nav_map =
        NavMap::new(&map, &config.integration).with_survey_repeatability(survey_repeatability);
    let start = square_loop_start(0.0);
    run_navigator_on_each(&nav_map, config, start, &inputs, Some(2.0), |_, _| {})
}

/// One lap of [`square_loop`] over [`wavy_field_n`] on its exact map, the navigator
/// started 2 m off, its matcher's `min_explained_fraction` set to 1 so that every
/// closed-loop attempt is refused as `PoorFit` (the candidates themselves are right):
/// the navigator after the walk and its closed-loop distance from the truth at the end,
/// m. Shared by the tests of the aids that use refused candidates.
pub fn strict_square_walk(integration: IntegrationConfig) -> (Navigator, f64) {
    let plan = square_loop(1);
    let (kin, inputs) = simulated_inputs(&plan, &wavy_field_n, 7);
    let map = map_30m(|x, y| {
        let f = wavy_field_n([x, y, 0.0]);
        [f[1], f[2]]
    });
    let mut init = square_loop_start(0.0);
    init.pos_n_m[1] += 2.0;
    let mut config = with_integration(integration);
    config.matcher.min_explained_fraction = 1.0;
    let nav = run_navigator(&map, config, init, &inputs, Some(2.0));
    let end = nav.closed_loop().state().unwrap().pos_n_m;
    let q = truth_at(&kin, kin.samples.last().unwrap().t_s);
    (nav, (end[0] - q[0]).hypot(end[1] - q[1]))
}

/// The closed loop of [`strict_square_walk`]'s tests before their aid: the vote over
/// refused candidates and the poor-fit consensus (on by default; either would find the
/// walker too), the walkable-area constraint and the heading hold off.
pub fn strict_square_base() -> IntegrationConfig {
    IntegrationConfig {
        refused_vote_matches: 0,
        poor_fit_consensus: 0,
        coverage_sigma: 0.0,
        axis_hold_sigma_deg: 0.0,
        ..IntegrationConfig::default()
    }
}

/// The closed-loop attempts of `nav` the matcher refused as `PoorFit`.
pub fn closed_poor_fits(nav: &Navigator) -> usize {
    nav.events()
        .iter()
        .filter(|e| {
            e.solution == fusion::Solution::MmIns && e.reject == Some(mm_gn::RejectReason::PoorFit)
        })
        .count()
}

/// The closed-loop attempts `nav` accepted.
pub fn closed_accepted(nav: &Navigator) -> usize {
    nav.events()
        .iter()
        .filter(|e| e.solution == fusion::Solution::MmIns && e.accepted)
        .count()
}

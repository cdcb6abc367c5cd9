//! The paper's step-detection-failure experiment (section 3.1): a walk of about 340
//! steps in which the step detector misses 5 consecutive steps 8 times. The gait PDR
//! loses the distance of every missed step; the INS-based PDR keeps integrating the
//! accelerometer through the gaps. Asserts that the INS-based PDR's end error grows far
//! less. Figure: `cargo test -p baselines --test step_failure -- --ignored --nocapture`
//! (prints the table and writes docs/figures/ins_pdr_step_failure.svg).

use baselines::{GaitPdr, GaitPdrConfig};
use ins_pdr::{pair_imu, ImuSample, Pdr, PdrConfig, PdrInit, Vec3Sample};
use sim::{simulate_imu, simulate_walk, GaitParams, ImuErrors, Kinematics, Leg, WalkPlan};

fn plan() -> WalkPlan {
    // A corridor walk that keeps heading east-north-east with four turns (~226 m ≈ 340
    // steps of 0.667 m), so that missed distance accumulates instead of cancelling as it
    // would on a closed loop.
    let mut legs = vec![Leg::Stand { duration_s: 3.0 }];
    for p in [
        [60.0, 0.0],
        [60.0, 16.0],
        [120.0, 16.0],
        [120.0, 32.0],
        [194.0, 32.0],
    ] {
        legs.push(Leg::Walk { to_m: p });
    }
    legs.push(Leg::Stand { duration_s: 2.0 });
    WalkPlan {
        start_m: [0.0, 0.0],
        start_heading_rad: None,
        legs,
    }
}

fn imu(kin: &Kinematics, seed: u64) -> Vec<ImuSample> {
    let mut e = ImuErrors::midrange(100.0, seed);
    e.accel_time_offset_s = 0.003;
    let s = simulate_imu(kin, &e, seed).unwrap();
    let conv = |v: &Vec<sim::Reading3>| -> Vec<Vec3Sample> {
        v.iter()
            .map(|r| Vec3Sample {
                t_s: r.t_s,
                xyz: r.xyz,
            })
            .collect()
    };
    pair_imu(&conv(&s.gyro), &conv(&s.accel), 0.1).unwrap()
}

/// 8 failure windows of 5 consecutive true steps, at random, not overlapping, away from
/// the ends (a simple LCG keeps the test free of extra dependencies).
fn failure_windows(kin: &Kinematics, seed: u64) -> Vec<(f64, f64)> {
    let n = kin.steps.len();
    let mut state = seed
        .wrapping_mul(6364136223846793005)
        .wrapping_add(1442695040888963407);
    let mut starts: Vec<usize> = Vec::new();
    while starts.len() < 8 {
        state = state
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        let i = 10 + (state >> 33) as usize % (n - 25);
        if starts.iter().all(|&s| i.abs_diff(s) > 12) {
            starts.push(i);
        }
    }
    starts.sort();
    let half = 0.45 / GaitParams::default().step_freq_hz;
    starts
        .iter()
        .map(|&i| (kin.steps[i].t_s - half, kin.steps[i + 4].t_s + half))
        .collect()
}

#[derive(Debug, Clone)]
struct Run {
    end_error_m: f64,
    suppressed: usize,
    track: Vec<(f64, [f64; 2])>,
}

impl Run {
    /// Mean horizontal error against the truth over the whole track, m.
    fn mean_error_m(&self, kin: &Kinematics) -> f64 {
        let mut sum = 0.0;
        for (t, p) in &self.track {
            let i = ((t * 100.0).round() as usize).min(kin.samples.len() - 1);
            let q = kin.samples[i].pos_n_m;
            sum += ((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2)).sqrt();
        }
        sum / self.track.len() as f64
    }
}

fn init(kin: &Kinematics) -> PdrInit {
    let c = kin.samples[0].c_nb;
    PdrInit {
        pos_n_m: kin.samples[0].pos_n_m,
        heading_rad: c[1][1].atan2(c[0][1]),
        roll_pitch_rad: None,
    }
}

fn end_error(kin: &Kinematics, p: [f64; 2]) -> f64 {
    let t = kin.samples.last().unwrap().pos_n_m;
    ((p[0] - t[0]).powi(2) + (p[1] - t[1]).powi(2)).sqrt()
}

fn run_ins(kin: &Kinematics, data: &[ImuSample], fail: &[(f64, f64)]) -> Run {
    let mut pdr = Pdr::new(PdrConfig::default(), init(kin)).unwrap();
    for &(a, b) in fail {
        pdr.suppress_steps(a, b);
    }
    let mut track = Vec::new();
    for s in data {
        if let Some(o) = pdr.push_imu(s).unwrap() {
            track.push((o.state.t_s, [o.state.pos_n_m[0], o.state.pos_n_m[1]]));
        }
    }
    Run {
        end_error_m: end_error(kin, track.last().unwrap().1),
        suppressed: pdr.step_counts().1,
        track,
    }
}

fn run_gait(kin: &Kinematics, data: &[ImuSample], fail: &[(f64, f64)]) -> Run {
    let mut g = GaitPdr::new(GaitPdrConfig::default(), init(kin)).unwrap();
    for &(a, b) in fail {
        g.suppress_steps(a, b);
    }
    let mut track = Vec::new();
    for s in data {
        if let Some(o) = g.push_imu(s).unwrap() {
            track.push((o.t_s, o.pos_m));
        }
    }
    Run {
        end_error_m: end_error(kin, g.pos_m()),
        suppressed: g.step_counts().1,
        track,
    }
}

struct Experiment {
    kin: Kinematics,
    ins: [Run; 2],
    gait: [Run; 2],
}

fn experiment(seed: u64) -> Experiment {
    let kin = simulate_walk(&plan(), &GaitParams::default(), 100.0).unwrap();
    let data = imu(&kin, seed);
    let fail = failure_windows(&kin, seed);
    let ins = [run_ins(&kin, &data, &[]), run_ins(&kin, &data, &fail)];
    let gait = [run_gait(&kin, &data, &[]), run_gait(&kin, &data, &fail)];
    Experiment { kin, ins, gait }
}

#[test]
fn ins_pdr_end_error_grows_far_less_than_gait_pdr() {
    for seed in [1u64, 2, 3] {
        let e = experiment(seed);
        let n = e.kin.steps.len();
        assert!((330..=350).contains(&n), "{n} steps");
        assert_eq!(e.ins[1].suppressed, 40, "seed {seed}: INS-PDR missed steps");
        assert_eq!(
            e.gait[1].suppressed, 40,
            "seed {seed}: gait PDR missed steps"
        );
        let g_ins = e.ins[1].end_error_m - e.ins[0].end_error_m;
        let g_gait = e.gait[1].end_error_m - e.gait[0].end_error_m;
        // 40 missed steps of ~0.67 m (26.7 m, partly cancelling across the turns).
        assert!(g_gait > 10.0, "seed {seed}: gait growth {g_gait:.2} m");
        assert!(
            g_ins < 0.25 * g_gait,
            "seed {seed}: INS growth {g_ins:.2} m vs gait {g_gait:.2} m"
        );
    }
}

fn svg(e: &Experiment) -> String {
    let truth: Vec<[f64; 2]> = e
        .kin
        .samples
        .iter()
        .map(|s| [s.pos_n_m[0], s.pos_n_m[1]])
        .collect();
    let (x0, y0, scale, pad) = (-5.0, -10.0, 6.0, 20.0);
    let (w, h) = (205.0 * scale + 2.0 * pad, 50.0 * scale + 2.0 * pad);
    let poly = |pts: &[[f64; 2]], color: &str| {
        let mut s = String::new();
        for p in pts.iter().step_by(10) {
            s += &format!(
                "{:.1},{:.1} ",
                pad + (p[0] - x0) * scale,
                h - pad - (p[1] - y0) * scale
            );
        }
        format!("<polyline fill=\"none\" stroke=\"{color}\" stroke-width=\"2\" points=\"{s}\"/>\n")
    };
    let mut out = format!(
        "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{w}\" height=\"{h}\" font-family=\"sans-serif\" font-size=\"14\">\n<rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n"
    );
    out += &poly(&truth, "black");
    let xy = |r: &Run| r.track.iter().map(|(_, p)| *p).collect::<Vec<_>>();
    out += &poly(&xy(&e.gait[1]), "#d62728");
    out += &poly(&xy(&e.ins[1]), "#1f77b4");
    out += "<text x=\"30\" y=\"30\">black: reference</text>\n";
    out += "<text x=\"30\" y=\"50\" fill=\"#d62728\">red: gait PDR, 8 x 5 steps missed</text>\n";
    out +=
        "<text x=\"30\" y=\"70\" fill=\"#1f77b4\">blue: INS-based PDR, same steps missed</text>\n";
    out += "</svg>\n";
    out
}

#[test]
#[ignore = "prints the figure; run with --ignored --nocapture"]
fn figure() {
    println!("seed | steps | INS-PDR end error clean / failed m | gait PDR end error clean / failed m | end-error growth INS / gait m | ratio | mean track error INS / gait (failed) m");
    for seed in [1u64, 2, 3, 4, 5] {
        let e = experiment(seed);
        let g_ins = e.ins[1].end_error_m - e.ins[0].end_error_m;
        let g_gait = e.gait[1].end_error_m - e.gait[0].end_error_m;
        println!(
            "{seed} | {} | {:.2} / {:.2} | {:.2} / {:.2} | {:.2} / {:.2} | {:.3} | {:.2} / {:.2}",
            e.kin.steps.len(),
            e.ins[0].end_error_m,
            e.ins[1].end_error_m,
            e.gait[0].end_error_m,
            e.gait[1].end_error_m,
            g_ins,
            g_gait,
            g_ins / g_gait,
            e.ins[1].mean_error_m(&e.kin),
            e.gait[1].mean_error_m(&e.kin),
        );
        if seed == 1 {
            let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/../../docs/figures");
            std::fs::create_dir_all(dir).unwrap();
            std::fs::write(format!("{dir}/ins_pdr_step_failure.svg"), svg(&e)).unwrap();
        }
    }
}

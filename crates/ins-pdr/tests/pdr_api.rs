//! The `Pdr` interface: external position updates and their gate, step suppression,
//! magnetometer features with the INS position, static intervals, the body-frame step
//! constraint, bad input.

mod common;

use common::*;
use ins_pdr::{
    chi2_99, ImuSample, InsPdrError, MagSample, Output, Pdr, PdrConfig, PdrInit, Sample, StepFrame,
};
use sim::{simulate_imu, simulate_walk, GaitParams, Leg};

fn walk_kin() -> sim::Kinematics {
    let p = plan(
        [0.0, 0.0],
        vec![
            Leg::Stand { duration_s: 3.0 },
            Leg::Walk { to_m: [30.0, 0.0] },
            Leg::Stand { duration_s: 4.0 },
            Leg::Walk { to_m: [30.0, 20.0] },
            Leg::Stand { duration_s: 2.0 },
        ],
    );
    simulate_walk(&p, &GaitParams::default(), 100.0).unwrap()
}

#[test]
fn position_update_moves_toward_the_fix_and_the_gate_rejects_outliers() {
    let kin = walk_kin();
    let imu = imu_samples(&simulate_imu(&kin, &phone(100.0, 3), 3).unwrap());
    let mut pdr = Pdr::new(PdrConfig::default(), init_from(&kin)).unwrap();
    run(&mut pdr, &imu[..2000]);
    let before = pdr.state().unwrap();
    let cov_before = pdr.position_covariance().unwrap();
    let fix = [before.pos_n_m[0] + 0.5, before.pos_n_m[1] - 0.3];
    let cov = [[0.04, 0.0], [0.0, 0.04]];
    let d2 = pdr.position_mahalanobis2_2d(fix, cov).unwrap();
    assert!(d2 > 0.0 && d2 < chi2_99(2).unwrap());
    let applied = pdr
        .update_position_2d_gated(fix, cov, chi2_99(2).unwrap())
        .unwrap();
    assert_eq!(applied, Some(d2));
    let after = pdr.state().unwrap();
    let moved = [
        after.pos_n_m[0] - before.pos_n_m[0],
        after.pos_n_m[1] - before.pos_n_m[1],
    ];
    assert!(moved[0] > 0.2 && moved[1] < -0.1, "{moved:?}");
    assert!(after.pos_cov_m2[0][0] < cov_before[0][0] && after.pos_cov_m2[1][1] < cov_before[1][1]);
    // A fix 50 m away is gated out and changes nothing.
    let far = [after.pos_n_m[0] + 50.0, after.pos_n_m[1]];
    assert_eq!(
        pdr.update_position_2d_gated(far, cov, chi2_99(2).unwrap())
            .unwrap(),
        None
    );
    assert_eq!(pdr.state().unwrap().pos_n_m, after.pos_n_m);
    // 3-D update and bad covariance.
    pdr.update_position_3d(
        after.pos_n_m,
        [[0.01, 0.0, 0.0], [0.0, 0.01, 0.0], [0.0, 0.0, 0.01]],
    )
    .unwrap();
    assert!(pdr
        .update_position_2d(fix, [[f64::NAN, 0.0], [0.0, 1.0]])
        .is_err());
    assert!(pdr
        .update_position_2d(fix, [[-1.0, 0.0], [0.0, -1.0]])
        .is_err());
    // The run continues normally after the updates.
    run(&mut pdr, &imu[2000..]);
}

#[test]
fn suppressed_steps_are_counted_and_not_reported() {
    let kin = walk_kin();
    let imu = imu_samples(&simulate_imu(&kin, &phone(100.0, 4), 4).unwrap());
    let mut all = Pdr::new(PdrConfig::default(), init_from(&kin)).unwrap();
    let n_all = run(&mut all, &imu)
        .iter()
        .filter(|o| o.step.is_some())
        .count();
    let mut some = Pdr::new(PdrConfig::default(), init_from(&kin)).unwrap();
    some.suppress_steps(8.0, 10.0);
    some.suppress_steps(12.0, 13.0);
    let out = run(&mut some, &imu);
    let n_some = out.iter().filter(|o| o.step.is_some()).count();
    let (acc, sup) = some.step_counts();
    assert_eq!(acc, n_some);
    assert_eq!(acc + sup, n_all);
    assert!((4..=7).contains(&sup), "{sup} suppressed");
    assert!(out
        .iter()
        .filter_map(|o| o.step)
        .all(|s| !(8.0..=10.0).contains(&s.t_s) && !(12.0..=13.0).contains(&s.t_s)));
}

#[test]
fn static_intervals_match_the_stands() {
    let kin = walk_kin();
    let imu = imu_samples(&simulate_imu(&kin, &phone(100.0, 5), 5).unwrap());
    let mut pdr = Pdr::new(PdrConfig::default(), init_from(&kin)).unwrap();
    let out = run(&mut pdr, &imu);
    let ivs: Vec<_> = out.iter().filter_map(|o| o.static_interval).collect();
    // The start stand ends when walking starts; the middle stand (4 s, including the turn
    // in place, which is not static) gives at least one interval inside it.
    let walk_start = kin.samples.iter().find(|s| s.walking).unwrap().t_s;
    assert!(ivs.len() >= 2, "{ivs:?}");
    assert!(
        (ivs[0].end_s - walk_start).abs() < 0.6,
        "{ivs:?} vs {walk_start}"
    );
    let mid: Vec<_> = kin
        .samples
        .windows(2)
        .filter(|w| w[0].walking && !w[1].walking)
        .map(|w| w[1].t_s)
        .collect();
    assert!(
        ivs[1..]
            .iter()
            .any(|iv| iv.start_s >= mid[0] && iv.end_s <= mid[0] + 4.6),
        "{ivs:?} {mid:?}"
    );
}

#[test]
fn magnetometer_feature_and_position_at_its_instant() {
    let kin = walk_kin();
    let imu = imu_samples(&simulate_imu(&kin, &phone(100.0, 6), 6).unwrap());
    let field = |_p: [f64; 3]| [5.0, 22.0, -40.0];
    let mag = sim::simulate_mag(&kin, &field, &sim::MagErrors::perfect(50.0), 6).unwrap();
    let mut pdr = Pdr::new(PdrConfig::default(), init_from(&kin)).unwrap();
    // Merge the streams in time order through `push`.
    let mut samples: Vec<Sample> = imu.iter().map(|s| Sample::Imu(*s)).collect();
    samples.extend(mag.iter().map(|m| {
        Sample::Mag(MagSample {
            t_s: m.t_s,
            field_ut: m.field_ut,
        })
    }));
    samples.sort_by(|a, b| {
        let t = |s: &Sample| match s {
            Sample::Imu(i) => i.t_s,
            Sample::Mag(m) => m.t_s,
        };
        t(a).total_cmp(&t(b))
    });
    let mut n_mag = 0;
    let mut last_imu = None;
    for s in &samples {
        match pdr.push(s).unwrap() {
            Some(Output::Imu(o)) => last_imu = Some(o.state),
            Some(Output::Mag(m)) => {
                // The sample right after alignment comes before the first IMU output.
                let Some(st) = last_imu else { continue };
                n_mag += 1;
                let horiz = (5.0f64 * 5.0 + 22.0 * 22.0).sqrt();
                // Roll/pitch are estimated to within ~1°: the feature to within ~1 µT.
                assert!((m.feature_ut[0] - horiz).abs() < 1.0, "{m:?}");
                assert!((m.feature_ut[1] + 40.0).abs() < 1.0, "{m:?}");
                let dt = m.t_s - st.t_s;
                assert!((0.0..0.02).contains(&dt), "{dt}");
                for k in 0..3 {
                    let expect = st.pos_n_m[k] + st.vel_n_m_s[k] * dt;
                    assert!((m.pos_n_m[k] - expect).abs() < 1e-9);
                }
            }
            None => {}
        }
    }
    assert!(n_mag > 1000);
}

#[test]
fn body_frame_step_constraint_works_for_a_level_phone() {
    let gait = GaitParams {
        base_pitch_rad: 0.0,
        ..GaitParams::default()
    };
    let k = calibrate_k(&gait, 100.0, 9);
    let mut cfg = config_with_k(k);
    cfg.step_frame = StepFrame::Body {
        forward_b: [0.0, 1.0, 0.0],
    };
    let r = run_walk(&straight_100m_plan(), &gait, 100.0, 41, cfg);
    assert!((r.distance_m - 100.0).abs() < 3.0, "{r:?}");
    assert!(r.end_heading_error_deg.abs() < 3.0, "{r:?}");
}

#[test]
fn bad_input_is_an_error_not_a_panic() {
    let init = PdrInit {
        pos_n_m: [0.0; 3],
        heading_rad: 0.0,
        roll_pitch_rad: Some([0.0, 0.0]),
    };
    let mut pdr = Pdr::new(PdrConfig::default(), init).unwrap();
    let s = |t: f64, f: [f64; 3]| ImuSample {
        t_s: t,
        gyro_rad_s: [0.0; 3],
        accel_m_s2: f,
    };
    assert!(pdr.push_imu(&s(0.0, [0.0, 0.0, 9.8])).unwrap().is_none());
    assert!(pdr.push_imu(&s(0.01, [0.0, 0.0, 9.8])).unwrap().is_some());
    assert!(matches!(
        pdr.push_imu(&s(0.01, [0.0, 0.0, 9.8])),
        Err(InsPdrError::NonMonotonicTime { .. })
    ));
    assert!(pdr.push_imu(&s(0.02, [f64::NAN, 0.0, 9.8])).is_err());
    assert!(pdr
        .push_mag(&MagSample {
            t_s: 0.02,
            field_ut: [f64::INFINITY, 0.0, 0.0]
        })
        .is_err());
    // Alignment on a free-falling phone fails cleanly.
    let init = PdrInit {
        roll_pitch_rad: None,
        ..init
    };
    let mut pdr = Pdr::new(PdrConfig::default(), init).unwrap();
    let mut res = Ok(None);
    for k in 0..200 {
        res = pdr.push_imu(&s(k as f64 * 0.01, [0.0, 0.0, 0.0]));
        if res.is_err() {
            break;
        }
    }
    assert!(matches!(res, Err(InsPdrError::AlignmentFailed { .. })));
    assert!(Pdr::new(
        PdrConfig::default(),
        PdrInit {
            pos_n_m: [f64::NAN, 0.0, 0.0],
            heading_rad: 0.0,
            roll_pitch_rad: None
        }
    )
    .is_err());
}

#[test]
fn config_loads_from_json_with_defaults_and_is_validated() {
    let cfg: PdrConfig = serde_json::from_str("{}").unwrap();
    assert_eq!(cfg, PdrConfig::default());
    let cfg: PdrConfig = serde_json::from_str(
        r#"{"step": {"weinberg_k": 0.5}, "step_frame": {"Body": {"forward_b": [0, 1, 0]}}}"#,
    )
    .unwrap();
    assert_eq!(cfg.step.weinberg_k, 0.5);
    assert_eq!(
        cfg.step.min_interval_s,
        PdrConfig::default().step.min_interval_s
    );
    let back: PdrConfig = serde_json::from_str(&serde_json::to_string(&cfg).unwrap()).unwrap();
    assert_eq!(back, cfg);
    let init = PdrInit {
        pos_n_m: [0.0; 3],
        heading_rad: 0.0,
        roll_pitch_rad: None,
    };
    let bad = PdrConfig {
        zupt_sigma_m_s: 0.0,
        ..PdrConfig::default()
    };
    assert!(Pdr::new(bad, init).is_err());
    let bad = PdrConfig {
        step_frame: StepFrame::Body {
            forward_b: [0.0; 3],
        },
        ..PdrConfig::default()
    };
    assert!(Pdr::new(bad, init).is_err());
}

#[test]
fn a_stand_estimates_gyro_bias_but_does_not_make_heading_certain() {
    let kin = walk_kin();
    let imu = imu_samples(&simulate_imu(&kin, &phone(100.0, 8), 8).unwrap());
    let mut pdr = Pdr::new(PdrConfig::default(), init_from(&kin)).unwrap();
    let out = run(&mut pdr, &imu);
    // The middle stand: the last epoch before it, one inside it, the first after it.
    let start = out
        .windows(2)
        .position(|w| w[0].state.t_s > 10.0 && !w[0].is_static && w[1].is_static)
        .unwrap();
    let end = start
        + out[start..]
            .iter()
            .position(|o| o.static_interval.is_some())
            .unwrap();
    let before = out[start].state.heading_var_rad2;
    let during = out[end - 1].state.heading_var_rad2;
    let after = out[end].state.heading_var_rad2;
    assert!(during < 0.1 * before, "{before} {during}");
    assert!(after >= 0.99 * before, "{before} {after}");
}

#[test]
fn reset_pose_moves_and_turns_the_walker_and_keeps_the_covariance_psd() {
    let kin = walk_kin();
    let imu = imu_samples(&simulate_imu(&kin, &phone(100.0, 9), 9).unwrap());
    // Re-levelling off: the reset keeps roll and pitch exactly.
    let cfg = PdrConfig {
        relevel_on_reset: false,
        ..PdrConfig::default()
    };
    // With it on (the default), roll and pitch come from the gravity tracker: close.
    let mut relevelled = Pdr::new(PdrConfig::default(), init_from(&kin)).unwrap();
    run(&mut relevelled, &imu[..1500]);
    let b = relevelled.state().unwrap();
    relevelled.reset_pose([10.0, -4.0, 1.2], 2.0).unwrap();
    let a = relevelled.state().unwrap();
    assert!((a.roll_rad - b.roll_rad).abs() < 2f64.to_radians());
    assert!((a.pitch_rad - b.pitch_rad).abs() < 2f64.to_radians());
    assert_eq!(a.accel_bias_m_s2, [0.0; 3]);
    let mut pdr = Pdr::new(cfg, init_from(&kin)).unwrap();
    run(&mut pdr, &imu[..1500]);
    let before = pdr.state().unwrap();
    let speed = |v: [f64; 3]| (v[0] * v[0] + v[1] * v[1]).sqrt();
    pdr.reset_pose([10.0, -4.0, 1.2], 2.0).unwrap();
    let after = pdr.state().unwrap();
    assert_eq!(after.pos_n_m, [10.0, -4.0, 1.2]);
    assert!(wrap(after.heading_rad - 2.0).abs() < 1e-9);
    assert!((speed(after.vel_n_m_s) - speed(before.vel_n_m_s)).abs() < 1e-9);
    assert!((after.roll_rad - before.roll_rad).abs() < 1e-9);
    let p = *pdr.ekf().unwrap().covariance();
    let eig = nalgebra::SymmetricEigen::new(p);
    assert!(eig.eigenvalues.min() >= -1e-12 * eig.eigenvalues.max());
    let sig = PdrConfig::default().initial_sigmas;
    assert!((after.pos_cov_m2[0][0] - sig.pos_m * sig.pos_m).abs() < 1e-8 * sig.pos_m * sig.pos_m);
    // Walking on from the new pose stays finite and moves.
    let out = run(&mut pdr, &imu[1500..2500]);
    let last = out.last().unwrap().state;
    assert!(last.pos_n_m.iter().all(|v| v.is_finite()));
    assert!(((last.pos_n_m[0] - 10.0).powi(2) + (last.pos_n_m[1] + 4.0).powi(2)).sqrt() > 3.0);
}

/// The step-scale tests' walk: 90 m due east after a 3 s stand, its IMU samples, and a
/// Weinberg K 15 % short of the walker's.
fn east_walk_short_k() -> (sim::Kinematics, Vec<ImuSample>, f64) {
    let p = plan(
        [0.0, 0.0],
        vec![
            Leg::Stand { duration_s: 3.0 },
            Leg::Walk { to_m: [90.0, 0.0] },
        ],
    );
    let gait = GaitParams::default();
    let kin = simulate_walk(&p, &gait, 100.0).unwrap();
    let imu = imu_samples(&simulate_imu(&kin, &phone(100.0, 4), 4).unwrap());
    let k = 0.85 * calibrate_k(&gait, 100.0, 5);
    (kin, imu, k)
}

/// `cfg` over the walk with a truth position fix (σ 0.2 m) every 100 IMU samples after
/// the first 400; `before_fix(i, truth, estimate)` sees each one first. The PDR after it.
fn run_with_truth_fixes(
    cfg: PdrConfig,
    kin: &sim::Kinematics,
    imu: &[ImuSample],
    mut before_fix: impl FnMut(usize, [f64; 3], [f64; 3]),
) -> Pdr {
    let mut pdr = Pdr::new(cfg, init_from(kin)).unwrap();
    for (i, s) in imu.iter().enumerate() {
        pdr.push_imu(s).unwrap();
        if i > 400 && i % 100 == 0 && pdr.state().is_some() {
            let truth = kin.walk.state_at(s.t_s).pos_n_m;
            before_fix(i, truth, pdr.state().unwrap().pos_n_m);
            pdr.update_position_2d([truth[0], truth[1]], [[0.04, 0.0], [0.0, 0.04]])
                .unwrap();
        }
    }
    pdr
}

/// Step-scale adaptation (`PdrConfig::step_scale_gain`): with a Weinberg K 15 % short and
/// truth fixes every ~1.2 m, the scale climbs toward the missing 15 % and the track lags
/// the truth less between fixes; with the gain 0 the scale stays 1.
#[test]
fn step_scale_adapts_to_a_short_step_model_from_position_fixes() {
    let (kin, imu, k) = east_walk_short_k();
    let run_with = |gain: f64| {
        let mut cfg = config_with_k(k);
        cfg.step_scale_gain = gain;
        let mut lag_sum = 0.0;
        let mut n = 0;
        let pdr = run_with_truth_fixes(cfg, &kin, &imu, |i, truth, est| {
            // Along-track lag just before the fix (the walk is due east).
            if i > imu.len() / 2 {
                lag_sum += truth[0] - est[0];
                n += 1;
            }
        });
        (pdr.step_scale(), lag_sum / n as f64)
    };
    let (scale0, lag0) = run_with(0.0);
    let (scale, lag) = run_with(0.1);
    assert_eq!(scale0, 1.0);
    assert!(scale > 1.08 && scale < 1.25, "scale {scale}");
    assert!(
        lag < 0.5 * lag0,
        "mean lag before a fix {lag} m vs {lag0} m without"
    );
}

/// `PdrConfig::step_scale_max_rel` bounds each fix's step of the scale and
/// `step_scale_forget_per_m` pulls it back toward 1: with the short step model of the
/// test above, both leave the scale below the unbounded one, the bound by at most
/// `(1 + gain · bound)` per fix.
#[test]
fn step_scale_bound_and_forgetting_hold_the_scale_back() {
    let (kin, imu, k) = east_walk_short_k();
    let gain = 0.1;
    let run_with = |max_rel: f64, forget: f64| {
        let mut cfg = config_with_k(k);
        cfg.step_scale_gain = gain;
        cfg.step_scale_max_rel = max_rel;
        cfg.step_scale_forget_per_m = forget;
        let mut fixes = 0;
        let pdr = run_with_truth_fixes(cfg, &kin, &imu, |_, _, _| fixes += 1);
        (pdr.step_scale(), fixes)
    };
    let (free, _) = run_with(0.0, 0.0);
    let bound = 0.005;
    let (bounded, fixes) = run_with(bound, 0.0);
    let (forgotten, _) = run_with(0.0, 0.2);
    assert!(free > 1.08, "scale {free}");
    let most = (1.0 + gain * bound).powi(fixes);
    assert!(bounded > 1.0 && bounded <= most + 1e-12 && bounded < free - 0.02);
    assert!(
        forgotten > 1.0 && forgotten < free - 0.02,
        "{forgotten} vs {free}"
    );
}

/// `PdrConfig::step_scale_adapt_block_m`: with the short step model above the fixes'
/// along-track corrections keep their sign from one 8 m block to the next, so the
/// adaptive gain climbs from `step_scale_gain` to its upper bound and the scale gets
/// nearer the missing 15 % than with the fixed gain; off, the gain stays the fixed one.
#[test]
fn an_adaptive_scale_gain_speeds_up_on_persistent_misclosures() {
    let (kin, imu, k) = east_walk_short_k();
    let gain = 0.03;
    let run_with = |block_m: f64| {
        let mut cfg = config_with_k(k);
        cfg.step_scale_gain = gain;
        cfg.step_scale_adapt_block_m = block_m;
        let pdr = run_with_truth_fixes(cfg, &kin, &imu, |_, _, _| {});
        (pdr.step_scale(), pdr.step_scale_adapt_gain())
    };
    let (fixed, (g_off, blocks_off)) = run_with(0.0);
    let (adapted, (g_on, blocks_on)) = run_with(8.0);
    assert_eq!((g_off, blocks_off), (gain, 0));
    let hi = PdrConfig::default().step_scale_adapt_gain_limits[1];
    assert!(blocks_on >= 8, "{blocks_on} blocks");
    assert!((g_on - hi).abs() < 1e-12, "gain {g_on}");
    assert!(
        fixed > 1.0 && adapted > fixed + 0.01 && adapted < 1.0 / 0.85,
        "scale {adapted} vs {fixed} with the fixed gain"
    );
}

/// `PdrConfig::pos_noise_m_per_sqrt_m` adds `σ² d` to each horizontal position variance
/// over a distance `d` walked, and nothing while standing.
#[test]
fn position_noise_grows_the_variance_with_distance_walked() {
    let kin = walk_kin();
    let imu = imu_samples(&simulate_imu(&kin, &phone(100.0, 3), 3).unwrap());
    let sigma = 0.2;
    let run_with = |s: f64| {
        let cfg = PdrConfig {
            pos_noise_m_per_sqrt_m: s,
            ..PdrConfig::default()
        };
        let mut pdr = Pdr::new(cfg, init_from(&kin)).unwrap();
        // Through the first 30 m leg (3 s stand, ~25 s walk) into the 4 s stand, then
        // 2.5 s more of that stand.
        let out = run(&mut pdr, &imu[..2950]);
        let walked = out.last().unwrap().state.pos_n_m[0] - out[0].state.pos_n_m[0];
        let var_walk = pdr.position_covariance().unwrap();
        run(&mut pdr, &imu[2950..3200]);
        (walked, var_walk, pdr.position_covariance().unwrap())
    };
    let (walked, base, _) = run_with(0.0);
    let (_, noisy, noisy_later) = run_with(sigma);
    assert!(walked > 20.0, "walked {walked} m");
    let added = noisy[0][0] - base[0][0];
    // Updates shrink some of it again (step velocity does not see position, ZUPT
    // neither, so most of it stays).
    let expected = sigma * sigma * walked;
    assert!(
        added > 0.5 * expected && added < 1.2 * expected,
        "added {added} vs {expected}"
    );
    assert!(noisy[1][1] - base[1][1] > 0.5 * expected);
    // Standing adds (almost) nothing.
    assert!(noisy_later[0][0] - noisy[0][0] < 0.05 * expected);
}

/// `PdrConfig::heading_noise_rad_per_sqrt_m` makes the heading variance grow with the
/// distance walked (off: the default's run exactly), and standing adds nothing to it.
#[test]
fn heading_noise_grows_the_heading_variance_with_distance_walked() {
    let kin = walk_kin();
    let imu = imu_samples(&simulate_imu(&kin, &phone(100.0, 3), 3).unwrap());
    let run_capped = |s: f64, cap: f64| {
        let cfg = PdrConfig {
            heading_noise_rad_per_sqrt_m: s,
            heading_noise_max_sigma_rad: cap,
            ..PdrConfig::default()
        };
        let mut pdr = Pdr::new(cfg, init_from(&kin)).unwrap();
        // Most of the first leg (3 s stand, then walking), then on into the 4 s stand
        // at its end.
        let out = run(&mut pdr, &imu[..2700]);
        let walked = out.last().unwrap().state.pos_n_m[0] - out[0].state.pos_n_m[0];
        let walk = pdr.state().unwrap();
        run(&mut pdr, &imu[2700..3200]);
        (walked, walk, pdr.state().unwrap())
    };
    let run_with = |s: f64| run_capped(s, 0.0);
    let (walked, base, base_later) = run_with(0.0);
    let (_, off, off_later) = run_with(0.0);
    assert_eq!(base, off);
    assert_eq!(base_later, off_later);
    let sigma = 0.02;
    let (_, noisy, noisy_later) = run_with(sigma);
    assert!(walked > 20.0, "walked {walked} m");
    let expected = sigma * sigma * walked;
    let added = noisy.heading_var_rad2 - base.heading_var_rad2;
    // The step updates take some of it back (heading and velocity turned together, so
    // the step velocity cannot see most of it).
    assert!(
        added > 0.2 * expected && added < 1.2 * expected,
        "added {added} vs {expected}"
    );
    assert!(noisy.pos_cov_m2[1][1] > base.pos_cov_m2[1][1]);
    // The few metres to the stand add a little, the stand's heading hold takes it
    // back: standing adds nothing.
    assert!(noisy_later.heading_var_rad2 <= noisy.heading_var_rad2 * 1.2);
    // `heading_noise_max_sigma_rad`: the noise stops once the heading sigma reaches the
    // cap (the gyro's own noise and bias may take it a little above).
    let cap = 0.5 * noisy.heading_var_rad2.sqrt();
    assert!(cap > base.heading_var_rad2.sqrt(), "cap {cap}");
    let (_, capped, _) = run_capped(sigma, cap);
    assert!(
        capped.heading_var_rad2.sqrt() <= 1.15 * cap,
        "{} vs {}",
        capped.heading_var_rad2.sqrt(),
        cap
    );
    assert!(capped.heading_var_rad2 > base.heading_var_rad2);
}

#[test]
fn turn_noise_grows_the_heading_variance_with_the_angle_turned() {
    // `walk_kin`: east, a stand, a 90° turn to the north.
    let kin = walk_kin();
    let imu = imu_samples(&simulate_imu(&kin, &phone(100.0, 3), 3).unwrap());
    let run_with = |k: f64| {
        let cfg = PdrConfig {
            heading_noise_rad_per_sqrt_rad: k,
            ..PdrConfig::default()
        };
        let mut pdr = Pdr::new(cfg, init_from(&kin)).unwrap();
        let out = run(&mut pdr, &imu);
        // The heading change the INS integrated (the turn and the gait's sway).
        let turned: f64 = out
            .windows(2)
            .map(|w| {
                ins_pdr::attitude::wrap_angle(w[1].state.heading_rad - w[0].state.heading_rad).abs()
            })
            .sum();
        // Walking north, 3.5 s before the end (the last 2 s stand's heading hold
        // would hide the variance until the stand ends).
        (out[out.len() - 350].state, turned)
    };
    let (base, turned) = run_with(0.0);
    let (off, _) = run_with(0.0);
    assert_eq!(base, off);
    let k = 0.05;
    let (noisy, _) = run_with(k);
    let added = noisy.heading_var_rad2 - base.heading_var_rad2;
    assert!(
        turned > 0.9 * std::f64::consts::FRAC_PI_2,
        "turned {turned}"
    );
    // At least a part of the 90° turn's k²·π/2 stays (the step updates and the stands
    // take some back), at most all of it for every radian integrated.
    let turn = k * k * std::f64::consts::FRAC_PI_2;
    assert!(
        added > 0.2 * turn && added < 1.2 * k * k * turned,
        "added {added} vs {turn} ({turned} rad integrated)"
    );
}

/// `PdrConfig::heading_noise_shadow`: the filter is the same as without it (state and
/// covariance), and the shadow covariance is the one of a run without the heading noise
/// (`heading_noise_shadow_max_sigma_rad` 0) or with the noise capped there.
#[test]
#[allow(clippy::needless_range_loop)]
fn the_shadow_covariance_is_the_covariance_without_the_heading_noise() {
    let kin = walk_kin();
    let imu = imu_samples(&simulate_imu(&kin, &phone(100.0, 3), 3).unwrap());
    let k = 0.05;
    let run_with = |k: f64, cap: f64, shadow: bool, shadow_cap: f64| {
        let cfg = PdrConfig {
            heading_noise_rad_per_sqrt_rad: k,
            heading_noise_max_sigma_rad: cap,
            heading_noise_shadow: shadow,
            heading_noise_shadow_max_sigma_rad: shadow_cap,
            ..PdrConfig::default()
        };
        let mut pdr = Pdr::new(cfg, init_from(&kin)).unwrap();
        let out = run(&mut pdr, &imu);
        let at = out[out.len() - 350].state;
        let end = (
            pdr.state().unwrap(),
            pdr.shadow_position_covariance(),
            pdr.shadow_heading_variance(),
            pdr.heading_variance_now().unwrap(),
        );
        (at, end)
    };
    let (plain_at, (plain, no_shadow, no_shadow_h, _)) = run_with(k, 0.0, false, 0.0);
    assert!(no_shadow.is_none() && no_shadow_h.is_none());
    // The shadow does not change the filter.
    let (at, (end, shadow_pos, shadow_h, _)) = run_with(k, 0.0, true, 0.0);
    assert_eq!(at, plain_at);
    assert_eq!(end, plain);
    // It is the covariance of the run without the noise (up to rounding: the same
    // propagations and updates, on other numbers for the gains' inputs).
    let (_, (quiet, _, _, quiet_h)) = run_with(0.0, 0.0, false, 0.0);
    let (shadow_pos, shadow_h) = (shadow_pos.unwrap(), shadow_h.unwrap());
    let (_, (_, _, _, noisy_h)) = run_with(k, 0.0, false, 0.0);
    assert!(noisy_h > 1.5 * quiet_h, "noise {noisy_h} vs {quiet_h}");
    assert!(
        (shadow_h - quiet_h).abs() <= 0.02 * quiet_h,
        "shadow {shadow_h} vs without the noise {quiet_h}"
    );
    for i in 0..2 {
        let q = quiet.pos_cov_m2[i][i];
        assert!(
            (shadow_pos[i][i] - q).abs() <= 0.02 * q,
            "{i}: {} vs {q}",
            shadow_pos[i][i]
        );
        assert!(end.pos_cov_m2[i][i] >= shadow_pos[i][i]);
    }
    // With a shadow cap, the shadow takes the noise up to it: as a capped run.
    let cap = 0.5 * noisy_h.sqrt();
    let (_, (_, _, _, capped_h)) = run_with(k, cap, false, 0.0);
    let (_, (_, _, shadow_capped_h, _)) = run_with(k, 0.0, true, cap);
    let shadow_capped_h = shadow_capped_h.unwrap();
    assert!(
        (shadow_capped_h - capped_h).abs() <= 0.02 * capped_h,
        "{shadow_capped_h} vs {capped_h}"
    );
}

/// `PdrConfig::heading_noise_shadow_gain`: every update takes the shadow's gain, so the
/// heading noise no longer moves the state: the run is the one without the noise (up to
/// rounding), while the covariance still carries the noise. With
/// `heading_noise_shadow_gain_steps` `Some(false)` the step updates see it again.
#[test]
fn with_the_shadow_gain_the_heading_noise_does_not_move_the_state() {
    let kin = walk_kin();
    let imu = imu_samples(&simulate_imu(&kin, &phone(100.0, 3), 3).unwrap());
    let run_with = |k: f64, gain: bool, steps: Option<bool>| {
        let cfg = PdrConfig {
            heading_noise_rad_per_sqrt_rad: k,
            heading_noise_shadow: true,
            heading_noise_shadow_gain: gain,
            heading_noise_shadow_gain_steps: steps,
            ..PdrConfig::default()
        };
        let mut pdr = Pdr::new(cfg, init_from(&kin)).unwrap();
        let out = run(&mut pdr, &imu);
        out[out.len() - 350].state
    };
    let quiet = run_with(0.0, false, None);
    let shadowed = run_with(0.05, true, None);
    let noisy = run_with(0.05, false, None);
    let d = |a: &ins_pdr::NavState, b: &ins_pdr::NavState| {
        (a.pos_n_m[0] - b.pos_n_m[0]).hypot(a.pos_n_m[1] - b.pos_n_m[1])
            + (a.heading_rad - b.heading_rad).abs()
    };
    assert!(d(&shadowed, &quiet) < 1e-6, "{}", d(&shadowed, &quiet));
    assert!(d(&noisy, &quiet) > 1e-4, "{}", d(&noisy, &quiet));
    assert!(shadowed.heading_var_rad2 > 1.5 * quiet.heading_var_rad2);
    let steps_see_it = run_with(0.05, true, Some(false));
    assert!(d(&steps_see_it, &quiet) > 1e-4);
}

/// `PdrConfig::stand_turn_sigma_rad`: `walk_kin`'s 4 s stand before the 90° turn to the
/// north is counted with its turn; with the option the heading variance after it is
/// raised (added at the first step after it or after two stride updates), the shadow
/// does not get it, and
/// a stand shorter than `stand_turn_min_s` or a turn below `stand_turn_min_rad` changes
/// nothing.
#[test]
fn a_turn_around_stand_raises_the_heading_variance() {
    let kin = walk_kin();
    let imu = imu_samples(&simulate_imu(&kin, &phone(100.0, 3), 3).unwrap());
    let run_with = |cfg: PdrConfig| {
        let mut pdr = Pdr::new(cfg, init_from(&kin)).unwrap();
        let out = run(&mut pdr, &imu);
        // Walking north, 3.5 s before the end (as `turn_noise_…`).
        let at = out[out.len() - 350].state;
        let end = (
            pdr.shadow_heading_variance(),
            pdr.heading_variance_now().unwrap(),
        );
        (at, pdr.stand_turns().to_vec(), end)
    };
    let base_cfg = PdrConfig {
        stand_turn_min_rad: std::f64::consts::FRAC_PI_4,
        ..PdrConfig::default()
    };
    let (base, turns, (_, base_end)) = run_with(base_cfg.clone());
    let (def, def_turns, _) = run_with(PdrConfig::default());
    assert_eq!(base, def);
    assert_eq!(turns, def_turns);
    // The 4 s stand (the 3 s one at the start has no step before it), turning north.
    assert_eq!(turns.len(), 1, "{turns:?}");
    let t = turns[0];
    assert!(t.stand_s > 3.5 && t.stand_s < 6.0, "{t:?}");
    assert!(
        (t.turn_rad - std::f64::consts::FRAC_PI_2).abs() < 0.2,
        "{t:?}"
    );
    assert_eq!(t.sigma_rad, 0.0);
    let sigma = 0.3;
    let on = |delay: u32| PdrConfig {
        stand_turn_sigma_rad: sigma,
        stand_turn_delay_strides: delay,
        ..base_cfg.clone()
    };
    let (delayed, turns_on, _) = run_with(on(2));
    assert_eq!(turns_on.len(), 1);
    assert_eq!(turns_on[0].sigma_rad, sigma);
    let added = delayed.heading_var_rad2 - base.heading_var_rad2;
    assert!(added > 0.3 * sigma * sigma, "added {added}");
    // At the first step (on this clean walk the first stride update does not take it
    // back as on the IPIN logs).
    let (at_step, _, _) = run_with(on(0));
    let added = at_step.heading_var_rad2 - base.heading_var_rad2;
    assert!(added > 0.3 * sigma * sigma, "added {added}");
    // The shadow covariance does not get it.
    let (shadowed, _, (shadow_var, _)) = run_with(PdrConfig {
        heading_noise_shadow: true,
        ..on(2)
    });
    assert_eq!(shadowed, delayed);
    let shadow_var = shadow_var.unwrap();
    assert!(
        (shadow_var - base_end).abs() < 0.05 * base_end,
        "{shadow_var} vs {base_end}"
    );
    // Too short a stand or too small a turn: nothing.
    let (short, _, _) = run_with(PdrConfig {
        stand_turn_min_s: 8.0,
        ..on(2)
    });
    assert_eq!(short, base);
    let (small, _, _) = run_with(PdrConfig {
        stand_turn_min_rad: 2.0,
        ..on(2)
    });
    assert_eq!(small, base);
}

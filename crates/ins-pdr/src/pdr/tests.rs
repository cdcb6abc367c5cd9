//! Unit tests of [`Pdr`](super::Pdr).

use nalgebra::Vector3;

use crate::attitude::{wrap_angle, STANDARD_GRAVITY_M_S2};
use crate::types::{ImuSample, MagSample};

use super::fixes::ScaleAdapt;
use super::steps::StepSigmaAdapt;
use super::*;
use crate::updates;

/// A level PDR at the origin, heading `heading_rad`, with `cfg`.
fn level_pdr(cfg: PdrConfig, heading_rad: f64) -> Pdr {
    let init = PdrInit {
        pos_n_m: [0.0; 3],
        heading_rad,
        roll_pitch_rad: Some([0.0, 0.0]),
    };
    Pdr::new(cfg, init).unwrap()
}

/// The adaptive scale gain: fixes whose along-track corrections change sign from one
/// block to the next slow it to its lower bound, corrections of one sign speed it to
/// its upper bound, a fix returns the gain from before the block it closes, and
/// blocks are summed over the fixes in them.
#[test]
fn the_adaptive_scale_gain_follows_the_misclosures_sign_agreement() {
    let cfg = PdrConfig {
        step_scale_adapt_block_m: 8.0,
        ..PdrConfig::default()
    };
    let [lo, hi] = cfg.step_scale_adapt_gain_limits;
    let mut a = ScaleAdapt::new(cfg.step_scale_gain);
    // Blocks of 8 fixes 1 m apart, alternating sign: the gain decays.
    for blk in 0..40 {
        let sign = if blk % 2 == 0 { 1.0 } else { -1.0 };
        for _ in 0..8 {
            let g = a.take(&cfg, sign * 0.05, 1.0);
            assert!(g >= lo && g <= hi);
        }
    }
    assert_eq!(a.blocks, 40);
    assert!((a.gain - lo).abs() < 1e-12, "gain {}", a.gain);
    // One sign throughout: it climbs; the first fix of the next block still gets the
    // gain from before the last block was judged.
    for _ in 0..40 * 8 {
        a.take(&cfg, 0.05, 1.0);
    }
    assert!((a.gain - hi).abs() < 1e-12, "gain {}", a.gain);
    // Uncorrelated signs with the default bias decay on the whole (a fixed pattern
    // agreeing half the time).
    let mut b = ScaleAdapt::new(cfg.step_scale_gain);
    for blk in 0..40 {
        let sign = if (blk / 2) % 2 == 0 { 1.0 } else { -1.0 };
        for _ in 0..8 {
            b.take(&cfg, sign * 0.05, 1.0);
        }
    }
    assert!(b.gain < 0.5 * cfg.step_scale_gain, "gain {}", b.gain);
    assert_eq!(b.restarts, 0);
    // A fix after more than `step_scale_adapt_restart_m` without one restarts it.
    let g = b.take(&cfg, 0.5, cfg.step_scale_adapt_restart_m + 1.0);
    assert_eq!((g, b.restarts, b.prev), (cfg.step_scale_gain, 1, None));
}

#[test]
fn scale_steps_multiplies_within_the_limits_and_ignores_bad_factors() {
    let mut pdr = level_pdr(PdrConfig::default(), 0.0);
    assert_eq!(pdr.step_scale(), 1.0);
    pdr.scale_steps(1.05);
    pdr.scale_steps(1.02);
    assert!((pdr.step_scale() - 1.05 * 1.02).abs() < 1e-12);
    for bad in [f64::NAN, f64::INFINITY, 0.0, -1.0] {
        pdr.scale_steps(bad);
        assert!((pdr.step_scale() - 1.05 * 1.02).abs() < 1e-12);
    }
    let [lo, hi] = PdrConfig::default().step_scale_limits;
    pdr.scale_steps(10.0);
    assert_eq!(pdr.step_scale(), hi);
    pdr.scale_steps(1e-3);
    assert_eq!(pdr.step_scale(), lo);
}

#[test]
fn a_position_fix_moves_the_position_not_the_propagated_motion() {
    let mut pdr = level_pdr(PdrConfig::default(), 0.0);
    // Pushed, then turning on the spot, as in `distance_in_turn_on_the_spot`: the
    // INS moves.
    for k in 0..250 {
        let t_s = k as f64 * 0.01;
        pdr.push_imu(&pushed_then_turning(t_s)).unwrap();
    }
    let before = pdr.propagated_m();
    assert!(before[2] > 0.1, "{before:?}");
    assert!(before[0].hypot(before[1]) <= before[2] + 1e-12);
    pdr.update_position_2d([5.0, 5.0], [[0.01, 0.0], [0.0, 0.01]])
        .unwrap();
    assert_eq!(pdr.propagated_m(), before);
    assert!(pdr.state().unwrap().pos_n_m[0] > 1.0);
}

/// A level phone pushed east for 0.5 s from 0.5 s, then turning on the spot at
/// 90 °/s from 1 s: its IMU sample at `t_s`.
fn pushed_then_turning(t_s: f64) -> ImuSample {
    let mut s = still(t_s, 0.0);
    if (0.5..1.0).contains(&t_s) {
        s.accel_m_s2[0] = 4.0 * (t_s - 0.5);
    } else if t_s >= 1.0 {
        s.gyro_rad_s[2] = 90f64.to_radians();
    }
    s
}

fn still(t_s: f64, accel_x_m_s2: f64) -> ImuSample {
    ImuSample {
        t_s,
        gyro_rad_s: [0.0; 3],
        accel_m_s2: [accel_x_m_s2, 0.0, STANDARD_GRAVITY_M_S2],
    }
}

/// A still, level phone whose gyro has a z bias the filter does not know (no
/// zero-rate update, no gyro heading hold): the heading drifts unless the magnetic
/// heading hold sees that the field has not turned.
fn heading_error_after_biased_stand(mag_sigma_rad: f64) -> f64 {
    let heading0 = 0.3;
    let cfg = PdrConfig {
        zero_rate_update: false,
        heading_hold_sigma_rad: 100.0,
        mag_heading_hold_sigma_rad: mag_sigma_rad,
        ..PdrConfig::default()
    };
    let mut pdr = level_pdr(cfg, heading0);
    let c_nb = crate::attitude::c_nb_from_euler(0.0, 0.0, heading0);
    let field_b: [f64; 3] = (c_nb.transpose() * Vector3::new(20.0, 5.0, -40.0)).into();
    let bias_z_rad_s = 0.5f64.to_radians();
    for k in 0..3000 {
        let t_s = k as f64 * 0.01;
        let mut s = still(t_s, 0.0);
        s.gyro_rad_s[2] = bias_z_rad_s;
        pdr.push_imu(&s).unwrap();
        if k % 2 == 1 {
            pdr.push_mag(&MagSample {
                t_s: t_s + 0.005,
                field_ut: field_b,
            })
            .unwrap();
        }
    }
    wrap_angle(pdr.state().unwrap().heading_rad - heading0).abs()
}

/// A level phone that is pushed east (the INS gains a velocity the step updates
/// never see), then stands and turns on the spot at 90 °/s for 2.5 s: the distance
/// the INS moves during the turn, m.
fn distance_in_turn_on_the_spot(cfg: PdrConfig) -> f64 {
    let mut pdr = level_pdr(cfg, 0.0);
    let mut start = None;
    for k in 0..350 {
        let t_s = k as f64 * 0.01;
        pdr.push_imu(&pushed_then_turning(t_s)).unwrap();
        if t_s >= 1.0 && start.is_none() {
            start = pdr.state().map(|st| st.pos_n_m);
        }
    }
    let (a, b) = (start.unwrap(), pdr.state().unwrap().pos_n_m);
    (b[0] - a[0]).hypot(b[1] - a[1])
}

#[test]
fn the_turn_zupt_holds_a_walker_who_turns_on_the_spot() {
    let off = distance_in_turn_on_the_spot(PdrConfig {
        turn_zupt_threshold: 0.0,
        ..PdrConfig::default()
    });
    // The defaults (sigma 0.1): 0.54 m off, 0.19 m on.
    let on = distance_in_turn_on_the_spot(PdrConfig::default());
    assert!(off > 0.4 && on < 0.4 * off, "off {off} m, on {on} m");
    for velocity_only in [false, true] {
        let on = distance_in_turn_on_the_spot(PdrConfig {
            turn_zupt_sigma_m_s: 0.05,
            turn_zupt_velocity_only: velocity_only,
            ..PdrConfig::default()
        });
        assert!(on < 0.25 * off, "off {off} m, on {on} m");
    }
}

#[test]
fn pose_and_position_covariance_are_the_states_fields() {
    let mut pdr = level_pdr(PdrConfig::default(), 0.7);
    for k in 0..500 {
        let t_s = k as f64 * 0.01;
        let mut s = still(t_s, 0.3 * (0.2 * k as f64).sin());
        s.gyro_rad_s = [0.01, -0.02, 0.05];
        pdr.push_imu(&s).unwrap();
        // A fix now and then makes the position block less trivial.
        if k % 97 == 96 {
            pdr.update_position_2d([0.1, -0.2], [[0.04, 0.01], [0.01, 0.09]])
                .unwrap();
        }
        let st = pdr.state().unwrap();
        let (pos, heading) = pdr.pose().unwrap();
        let cov = pdr.position_covariance().unwrap();
        assert_eq!(pos.map(f64::to_bits), st.pos_n_m.map(f64::to_bits));
        assert_eq!(heading.to_bits(), st.heading_rad.to_bits());
        assert_eq!(
            cov.map(|r| r.map(f64::to_bits)),
            st.pos_cov_m2.map(|r| r.map(f64::to_bits))
        );
    }
}

#[test]
fn the_magnetic_heading_hold_keeps_the_heading_of_a_stand() {
    let off = heading_error_after_biased_stand(0.0);
    let on = heading_error_after_biased_stand(0.05);
    // 0.5 °/s for 30 s: ~15° without the hold.
    assert!(off > 10f64.to_radians(), "without: {}°", off.to_degrees());
    assert!(on < 1f64.to_radians(), "with: {}°", on.to_degrees());
}

/// A still, level phone in a hand that fidgets three times: a quick turn of −10°
/// in 0.5 s, then a slow return at 1.25 °/s over 8 s. The phone ends where it
/// began; returns the INS heading error at the end.
fn heading_error_after_fidgety_stand(stand_hold: bool) -> f64 {
    let heading0 = 0.3;
    let cfg = PdrConfig {
        stand_hold,
        ..PdrConfig::default()
    };
    let mut pdr = level_pdr(cfg, heading0);
    let quick_rad_s = -20f64.to_radians();
    let slow_rad_s = 1.25f64.to_radians();
    let dt_s = 0.01;
    let mut t_s = 0.0;
    let mut push = |rate_rad_s: f64, dur_s: f64, t_s: &mut f64| {
        for _ in 0..(dur_s / dt_s).round() as usize {
            let mut s = still(*t_s, 0.0);
            s.gyro_rad_s[2] = rate_rad_s;
            pdr.push_imu(&s).unwrap();
            *t_s += dt_s;
        }
    };
    push(0.0, 5.0, &mut t_s);
    for _ in 0..3 {
        push(quick_rad_s, 0.5, &mut t_s);
        push(slow_rad_s, 8.0, &mut t_s);
        push(0.0, 3.0, &mut t_s);
    }
    wrap_angle(pdr.state().unwrap().heading_rad - heading0)
}

#[test]
fn the_stand_hold_keeps_the_heading_through_the_fidgets_of_a_stand() {
    let off = heading_error_after_fidgety_stand(false);
    let on = heading_error_after_fidgety_stand(true);
    assert!(
        off.abs() > 10f64.to_radians(),
        "without: {}°",
        off.to_degrees()
    );
    assert!(on.abs() < 1f64.to_radians(), "with: {}°", on.to_degrees());
}

#[test]
fn an_imu_gap_is_bridged_not_integrated() {
    let mut pdr = level_pdr(PdrConfig::default(), 0.0);
    for k in 0..200 {
        pdr.push_imu(&still(k as f64 * 0.01, 0.0)).unwrap();
    }
    let before = pdr.state().unwrap();
    // 3 s without samples, then one with a large acceleration: integrated as one
    // epoch it would carry the walker ~11 m.
    let out = pdr.push_imu(&still(1.99 + 3.0, 5.0)).unwrap().unwrap();
    assert_eq!(pdr.gaps_bridged(), 1);
    let moved = (out.state.pos_n_m[0] - before.pos_n_m[0]).hypot(out.state.pos_n_m[1]);
    assert!(moved < 0.05, "moved {moved} m over the gap");
    let grown = out.state.pos_cov_m2[0][0] - before.pos_cov_m2[0][0];
    assert!(grown >= 0.9 * 9.0, "position variance grew by {grown} m²");
    assert!(out.state.heading_var_rad2 > before.heading_var_rad2 + 0.5);
    // Normal intervals are not gaps.
    pdr.push_imu(&still(5.0, 0.0)).unwrap();
    assert_eq!(pdr.gaps_bridged(), 1);
}

#[test]
fn inflating_the_position_sigma_raises_only_smaller_variances() {
    let mut pdr = level_pdr(PdrConfig::default(), 0.0);
    assert!(pdr.inflate_position_sigma(1.0).is_err(), "not aligned yet");
    for k in 0..200 {
        pdr.push_imu(&still(k as f64 * 0.01, 0.0)).unwrap();
    }
    let before = pdr.state().unwrap().pos_cov_m2;
    pdr.inflate_position_sigma(2.0).unwrap();
    let after = pdr.state().unwrap().pos_cov_m2;
    assert!((after[0][0] - 4.0).abs() < 1e-6 && (after[1][1] - 4.0).abs() < 1e-6);
    assert!(
        (after[2][2] - before[2][2]).abs() < 1e-6,
        "vertical untouched"
    );
    // A smaller target changes nothing.
    pdr.inflate_position_sigma(0.5).unwrap();
    let again = pdr.state().unwrap().pos_cov_m2;
    assert!((again[0][0] - after[0][0]).abs() < 1e-6);
    assert!(pdr.inflate_position_sigma(f64::NAN).is_err());
}

/// The adaptive step sigmas' estimator (`PdrConfig::step_sigma_adapt_strides`): fed
/// innovations whose measurement noise is 3× (or 0.5×) the configured sigma on top of
/// the filter's share, the factors converge to 3 (0.5) within the limits, start at 1,
/// and stay 1 when off.
#[test]
fn the_adaptive_step_sigmas_converge_to_the_innovations_noise() {
    use rand::SeedableRng;
    use rand_distr::{Distribution, Normal};
    let cfg = PdrConfig {
        step_sigma_adapt_strides: 30.0,
        step_sigma_adapt_limits: [0.2, 5.0],
        step_sigma_adapt_lateral_limits: [0.2, 5.0],
        ..PdrConfig::default()
    };
    let sig = [cfg.step_sigmas.forward_m_s, cfg.step_sigmas.lateral_m_s];
    let filter_var = 0.05f64.powi(2);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(20);
    for (truth, tol) in [(3.0, 0.5), (0.5, 0.12), (1.0, 0.2)] {
        let mut a = StepSigmaAdapt::default();
        assert_eq!(a.factors(&cfg), [1.0, 1.0]);
        let mut mean = [0.0; 2];
        let n = 600;
        for i in 0..n {
            let m = [0, 1].map(|k| {
                let s = (filter_var + (truth * sig[k]).powi(2)).sqrt();
                let v: f64 = Normal::new(0.0, s).unwrap().sample(&mut rng);
                updates::StepAxisMoment {
                    innovation2: v * v,
                    filter_var,
                }
            });
            a.take(&cfg, Some(&m), true, 1.0);
            if i >= 100 {
                let f = a.factors(&cfg);
                mean[0] += f[0] / (n - 100) as f64;
                mean[1] += f[1] / (n - 100) as f64;
            }
        }
        for f in mean {
            assert!((f - truth).abs() < tol, "truth {truth}: factors {mean:?}");
        }
        assert_eq!(a.counted, [n as u64; 2]);
        // The default limits clamp the factor on the sigma to [0.5, 2].
        let d = PdrConfig {
            step_sigma_adapt_strides: 30.0,
            ..PdrConfig::default()
        };
        for f in a.factors(&d) {
            assert!((0.5..=2.0).contains(&f));
        }
        // The lateral limits apart: [1, 1] holds the lateral sigma.
        let fwd_only = PdrConfig {
            step_sigma_adapt_lateral_limits: [1.0, 1.0],
            ..cfg
        };
        let f = a.factors(&fwd_only);
        assert_eq!(f[0], a.factors(&cfg)[0]);
        assert_eq!(f[1], 1.0);
        // Off: 1 whatever the state.
        assert_eq!(a.factors(&PdrConfig::default()), [1.0, 1.0]);
    }
    // The lateral axis is skipped while the walking axis is unsettled.
    let mut a = StepSigmaAdapt::default();
    let m = updates::StepAxisMoment {
        innovation2: 1.0,
        filter_var: 0.0,
    };
    a.take(&cfg, Some(&[m, m]), false, 1.0);
    assert_eq!(a.counted, [1, 0]);
    assert_eq!(a.ratio[1], 1.0);
    assert!(a.ratio[0] > 1.0);
}

/// `step_sigma_adapt_strides` is checked: 0 or at least 1, and limits that hold 1.
#[test]
fn the_adaptive_step_sigmas_settings_are_checked() {
    for (n, lim, ok) in [
        (0.0, [0.5, 2.0], true),
        (10.0, [0.5, 2.0], true),
        (1.0, [1.0, 1.0], true),
        (0.5, [0.5, 2.0], false),
        (-1.0, [0.5, 2.0], false),
        (f64::NAN, [0.5, 2.0], false),
        (10.0, [0.0, 2.0], false),
        (10.0, [1.2, 2.0], false),
        (10.0, [0.5, 0.9], false),
        (10.0, [0.5, f64::INFINITY], false),
    ] {
        let cfg = PdrConfig {
            step_sigma_adapt_strides: n,
            step_sigma_adapt_limits: lim,
            ..PdrConfig::default()
        };
        assert_eq!(cfg.validate().is_ok(), ok, "{n} {lim:?}");
        let lat = PdrConfig {
            step_sigma_adapt_lateral_limits: lim,
            ..PdrConfig::default()
        };
        let lim_ok = ok || lim == [0.5, 2.0];
        assert_eq!(lat.validate().is_ok(), lim_ok, "lateral {lim:?}");
    }
}

/// The adaptive step sigmas' options across events: the memory in metres
/// (`step_sigma_adapt_memory_m`: each update weighs its stride's length over the memory),
/// the filter-share gate (`step_sigma_adapt_max_filter_share`), the windows after an IMU
/// gap, a fix and a reset (`step_sigma_adapt_skip_after_*`: the next updates run but are
/// not counted) and the estimate kept across `reset_pose`
/// (`step_sigma_adapt_keep_on_reset`).
#[test]
fn the_adaptive_step_sigmas_options_across_events() {
    let base = PdrConfig {
        step_sigma_adapt_strides: 10.0,
        step_sigma_adapt_limits: [0.2, 5.0],
        ..PdrConfig::default()
    };
    let sig = base.step_sigmas.forward_m_s;
    // One sample of 4 σ² (ratio sample 4) from a ratio of 1.
    let m = updates::StepAxisMoment {
        innovation2: 4.0 * sig * sig,
        filter_var: 0.0,
    };
    let after = |cfg: &PdrConfig, stride_m: f64| {
        let mut a = StepSigmaAdapt::default();
        a.take(cfg, Some(&[m, m]), true, stride_m);
        a.ratio[0]
    };
    // Strides: weight 1/10 whatever the stride's length.
    assert!((after(&base, 2.0) - 1.3).abs() < 1e-12);
    // Metres: a 2 m stride of a 10 m memory weighs 0.2, a 0.5 m one 0.05; on by itself.
    let metres = PdrConfig {
        step_sigma_adapt_strides: 0.0,
        step_sigma_adapt_memory_m: 10.0,
        ..base.clone()
    };
    assert!(metres.step_sigma_adapt_on());
    assert!((after(&metres, 2.0) - 1.6).abs() < 1e-12);
    assert!((after(&metres, 0.5) - 1.15).abs() < 1e-12);
    assert!(
        (after(&metres, 50.0) - 4.0).abs() < 1e-12,
        "weight at most 1"
    );
    // The filter-share gate: a sample whose filter share is over the bound is not
    // counted.
    let gated = PdrConfig {
        step_sigma_adapt_max_filter_share: 2.0,
        ..base.clone()
    };
    let wide = updates::StepAxisMoment {
        innovation2: 10.0 * sig * sig,
        filter_var: 3.0 * sig * sig,
    };
    let mut a = StepSigmaAdapt::default();
    a.take(&gated, Some(&[wide, wide]), true, 1.0);
    assert_eq!((a.ratio[0], a.counted[0]), (1.0, 0));
    assert!(!a.last.counted[0] && (a.last.filter_share[0] - 3.0).abs() < 1e-12);
    a.take(&base, Some(&[wide, wide]), true, 1.0);
    assert_eq!(a.counted[0], 1);
    // The windows, in a PDR: a gap, a fix, a reset each leave the next updates
    // uncounted.
    for (which, cfg) in [
        (
            "gap",
            PdrConfig {
                step_sigma_adapt_skip_after_gap: 3,
                ..base.clone()
            },
        ),
        (
            "fix",
            PdrConfig {
                step_sigma_adapt_skip_after_fix: 3,
                ..base.clone()
            },
        ),
        (
            "reset",
            PdrConfig {
                step_sigma_adapt_skip_after_reset: 3,
                ..base.clone()
            },
        ),
    ] {
        let mut pdr = level_pdr(cfg.clone(), 0.0);
        for k in 0..200 {
            pdr.push_imu(&still(k as f64 * 0.01, 0.0)).unwrap();
        }
        assert_eq!(pdr.step_sigma_adapt.skip, 0, "{which}");
        match which {
            "gap" => {
                pdr.push_imu(&still(1.99 + 3.0, 0.0)).unwrap();
                assert_eq!(pdr.gaps_bridged(), 1);
            }
            "fix" => {
                pdr.update_position_2d([0.5, 0.0], [[0.01, 0.0], [0.0, 0.01]])
                    .unwrap();
            }
            _ => pdr.reset_pose([0.0; 3], 0.0).unwrap(),
        }
        assert_eq!(pdr.step_sigma_adapt.skip, 3, "{which}");
        // Three updates pass uncounted, the fourth counts.
        for k in 0..4 {
            pdr.step_sigma_adapt.take(&cfg, Some(&[m, m]), true, 1.0);
            assert_eq!(
                pdr.step_sigma_adapt.counted[0],
                u64::from(k == 3),
                "{which} {k}"
            );
        }
        // Without the window the first counts.
        let mut off = level_pdr(base.clone(), 0.0);
        for k in 0..200 {
            off.push_imu(&still(k as f64 * 0.01, 0.0)).unwrap();
        }
        off.reset_pose([0.0; 3], 0.0).unwrap();
        off.update_position_2d([0.5, 0.0], [[0.01, 0.0], [0.0, 0.01]])
            .unwrap();
        off.step_sigma_adapt.take(&base, Some(&[m, m]), true, 1.0);
        assert_eq!(off.step_sigma_adapt.counted[0], 1);
    }
    // A reset restarts the estimate at 1 unless it is kept.
    for keep in [false, true] {
        let cfg = PdrConfig {
            step_sigma_adapt_keep_on_reset: keep,
            ..base.clone()
        };
        let mut pdr = level_pdr(cfg.clone(), 0.0);
        pdr.step_sigma_adapt.take(&cfg, Some(&[m, m]), true, 1.0);
        let f = pdr.step_sigma_factors();
        assert!(f.0[0] > 1.1);
        pdr.reset_pose([1.0, 2.0, 0.0], 0.5).unwrap();
        assert_eq!(pdr.pose_resets(), 1);
        let g = pdr.step_sigma_factors();
        if keep {
            assert_eq!(g, f);
        } else {
            assert_eq!(g, ([1.0, 1.0], [0, 0]));
        }
    }
}

/// The new settings of the adaptive step sigmas are checked.
#[test]
fn the_adaptive_step_sigmas_event_settings_are_checked() {
    for v in [-1.0, f64::NAN, f64::INFINITY] {
        let a = PdrConfig {
            step_sigma_adapt_memory_m: v,
            ..PdrConfig::default()
        };
        assert!(a.validate().is_err(), "memory {v}");
        let b = PdrConfig {
            step_sigma_adapt_max_filter_share: v,
            ..PdrConfig::default()
        };
        assert!(b.validate().is_err(), "share {v}");
    }
    for v in [-1.0, f64::NAN] {
        let c = PdrConfig {
            step_sigma_adapt_floor_after_m: v,
            ..PdrConfig::default()
        };
        assert!(c.validate().is_err(), "floor {v}");
    }
    let ok = PdrConfig {
        step_sigma_adapt_floor_after_m: 20.0,
        step_sigma_adapt_memory_m: 150.0,
        step_sigma_adapt_max_filter_share: 4.0,
        ..PdrConfig::default()
    };
    assert!(ok.validate().is_ok());
}

/// The floors on the adaptive step sigmas' factors: from a bridged IMU gap to the next
/// position fix (`step_sigma_adapt_floor_after_gap`) and once the walk has gone
/// `step_sigma_adapt_floor_after_m` since the last fix, the factors in use are at least
/// 1; a factor above 1 is left alone, and the estimate itself is unchanged.
#[test]
fn the_adaptive_step_sigmas_floors_hold_the_configured_sigma_without_fixes() {
    let base = PdrConfig {
        step_sigma_adapt_strides: 10.0,
        step_sigma_adapt_limits: [0.2, 5.0],
        step_sigma_adapt_lateral_limits: [1.0, 1.0],
        ..PdrConfig::default()
    };
    let fix = |p: &mut Pdr| {
        p.update_position_2d([0.0, 0.0], [[0.01, 0.0], [0.0, 0.01]])
            .unwrap();
    };
    // After a gap.
    for on in [false, true] {
        let cfg = PdrConfig {
            step_sigma_adapt_floor_after_gap: on,
            ..base.clone()
        };
        let mut pdr = level_pdr(cfg, 0.0);
        for k in 0..200 {
            pdr.push_imu(&still(k as f64 * 0.01, 0.0)).unwrap();
        }
        pdr.step_sigma_adapt.ratio = [0.25, 1.0];
        assert_eq!(pdr.step_sigma_factors().0, [0.5, 1.0]);
        pdr.push_imu(&still(1.99 + 3.0, 0.0)).unwrap();
        assert_eq!(pdr.gaps_bridged(), 1);
        let expect = if on { 1.0 } else { 0.5 };
        assert_eq!(pdr.step_sigma_factors().0, [expect, 1.0], "gap floor {on}");
        assert_eq!(pdr.step_sigma_adapt.ratio, [0.25, 1.0]);
        fix(&mut pdr);
        assert_eq!(pdr.step_sigma_factors().0, [0.5, 1.0], "after the fix");
    }
    // Far from the last fix.
    for floor_m in [0.0, 15.0] {
        let cfg = PdrConfig {
            step_sigma_adapt_floor_after_m: floor_m,
            ..base.clone()
        };
        let mut pdr = level_pdr(cfg, 0.0);
        for k in 0..200 {
            pdr.push_imu(&still(k as f64 * 0.01, 0.0)).unwrap();
        }
        pdr.step_sigma_adapt.ratio = [0.25, 1.0];
        pdr.dist_since_fix_m = 10.0;
        assert_eq!(pdr.step_sigma_factors().0[0], 0.5);
        pdr.dist_since_fix_m = 20.0;
        let expect = if floor_m > 0.0 { 1.0 } else { 0.5 };
        assert_eq!(pdr.step_sigma_factors().0[0], expect, "floor {floor_m}");
        // A factor over 1 is not lowered.
        pdr.step_sigma_adapt.ratio = [4.0, 1.0];
        assert_eq!(pdr.step_sigma_factors().0[0], 2.0);
        pdr.step_sigma_adapt.ratio = [0.25, 1.0];
        fix(&mut pdr);
        assert_eq!(pdr.step_sigma_factors().0[0], 0.5);
    }
}

/// A still, level phone turned about the vertical at a steady `rate_deg_s` for 4 s (a
/// hand turning it slowly: eq. 4 calls that static); returns the filter's vertical gyro
/// bias at the end, °/s.
fn vertical_bias_after_slow_turn(rate_deg_s: f64, gate: Option<f64>) -> f64 {
    let cfg = PdrConfig {
        zero_rate_gate_mahalanobis2: gate,
        ..PdrConfig::default()
    };
    let mut pdr = level_pdr(cfg, 0.3);
    for k in 0..400 {
        let mut s = still(k as f64 * 0.01, 0.0);
        s.gyro_rad_s = [0.0, 0.0, rate_deg_s.to_radians()];
        let out = pdr.push_imu(&s).unwrap();
        if k > 100 {
            assert!(out.is_some_and(|o| o.is_static), "static at sample {k}");
        }
    }
    pdr.state().unwrap().gyro_bias_rad_s[2].to_degrees()
}

#[test]
fn the_zero_rate_gate_keeps_a_slow_turn_out_of_the_gyro_bias_only_with_the_option() {
    // 4 °/s passes `zero_rate_max_rate_rad_s` (5 °/s): without the gate the zero-rate
    // updates take most of it into the bias (its prior is 0.3 °/s).
    let off = vertical_bias_after_slow_turn(4.0, None);
    let on = vertical_bias_after_slow_turn(4.0, Some(11.34));
    assert!(off > 2.0, "without the gate: {off} °/s");
    assert!(on.abs() < 0.3, "with the gate: {on} °/s");
    // A bias within its prior is still learned through the gate.
    let small = vertical_bias_after_slow_turn(0.3, Some(11.34));
    assert!(small > 0.15, "a 0.3 °/s bias through the gate: {small} °/s");
}

/// A still, level phone reading `rate_deg_s` about the vertical (a hand turning it
/// slowly at a stop) for the first `run_s` of its static run; returns the filter's
/// vertical gyro bias then, °/s.
fn vertical_bias_after_stop(rate_deg_s: f64, run_s: f64, min_run_s: f64, early_deg_s: f64) -> f64 {
    let cfg = PdrConfig {
        zero_rate_min_run_s: min_run_s,
        zero_rate_early_max_rate_rad_s: early_deg_s.to_radians(),
        ..PdrConfig::default()
    };
    let mut pdr = level_pdr(cfg, 0.3);
    let mut run_start_s = None;
    for k in 0..1000 {
        let mut s = still(k as f64 * 0.01, 0.0);
        s.gyro_rad_s = [0.0, 0.0, rate_deg_s.to_radians()];
        let out = pdr.push_imu(&s).unwrap();
        if out.is_some_and(|o| o.is_static) {
            run_start_s.get_or_insert(s.t_s);
        }
        if run_start_s.is_some_and(|t0| s.t_s - t0 >= run_s) {
            return pdr.state().unwrap().gyro_bias_rad_s[2].to_degrees();
        }
    }
    panic!("no static run of {run_s} s");
}

#[test]
fn a_young_static_run_takes_only_slow_rates_into_the_gyro_bias() {
    // A 0.4 s stop turning at 4 °/s: every window is taken without the option, none
    // with it.
    let off = vertical_bias_after_stop(4.0, 0.4, 0.0, 0.0);
    let on = vertical_bias_after_stop(4.0, 0.4, 0.5, 2.5);
    assert!(off > 1.0, "without the option: {off} °/s");
    assert!(on.abs() < 0.05, "with the option: {on} °/s");
    // A bias within the early limit is learned in the young run too.
    let slow = vertical_bias_after_stop(0.3, 0.4, 0.5, 2.5);
    assert!(slow > 0.1, "0.3 °/s in a young run: {slow} °/s");
    // An older run takes the faster rate as before.
    let older = vertical_bias_after_stop(4.0, 1.5, 0.5, 2.5);
    assert!(older > 1.0, "after the young run: {older} °/s");
}

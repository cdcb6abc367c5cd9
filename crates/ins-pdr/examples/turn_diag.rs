//! Diagnostic for the turn-on-the-spot ZUPT (`PdrConfig::turn_zupt_threshold`): runs the
//! PDR (defaults, `PDR_CONFIG=cfg.json` to replace them) over real logs and writes one CSV
//! row per IMU epoch after the first truth mark: the accelerometer term of eq. 4 that the
//! option tests (`StaticDetector::last_accel_statistic`, the detector's own window and
//! sigmas), eq. 4 itself, the static flag, the time since the last accepted step, the
//! vertical rate (n-frame z of the raw gyro), the window's mean |f| − g, and the truth
//! speed of the bracketing truth segment (distance / duration of the two marks around
//! the epoch), and the accelerometer's spread about its window mean alone (the
//! statistic without its `(|f̄| − g)²` part, same σ).
//! `cargo run --release -p ins-pdr --example turn_diag -- OUT.csv gsd|ilc:FILE...`

use std::io::Write;

use ins_pdr::{pair_imu, ImuSample, Pdr, PdrConfig, PdrInit, StaticDetector};

mod common;
use common::{read_gsd, read_ilc};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let cfg: PdrConfig = match std::env::var("PDR_CONFIG") {
        Ok(p) => serde_json::from_str(&std::fs::read_to_string(p).expect("config")).expect("json"),
        Err(_) => PdrConfig::default(),
    };
    let mut out = std::io::BufWriter::new(std::fs::File::create(&args[1]).expect("csv"));
    writeln!(out, "file,t,accel_stat,eq4,static,since_step,wz_deg_s,fnorm_minus_g,truth_speed,truth_seg_s,spread").ok();
    for (fi, arg) in args[2..].iter().enumerate() {
        let (kind, path) = arg.split_once(':').expect("kind:FILE");
        let text = std::fs::read_to_string(path).expect("read log");
        let log = if kind == "gsd" {
            read_gsd(&text)
        } else {
            read_ilc(&text)
        };
        let imu: Vec<ImuSample> = pair_imu(&log.gyro, &log.accel, 0.1).expect("pair");
        if log.truth.len() < 2 {
            continue;
        }
        let (t0, p0) = log.truth[0];
        let Some(p1) = log
            .truth
            .iter()
            .find(|p| (p.1[0] - p0[0]).hypot(p.1[1] - p0[1]) >= 1.0)
            .map(|p| p.1)
        else {
            continue;
        };
        let heading = (p1[1] - p0[1]).atan2(p1[0] - p0[0]);
        let init = PdrInit {
            pos_n_m: [p0[0], p0[1], 0.0],
            heading_rad: heading,
            roll_pitch_rad: None,
        };
        let mut pdr = Pdr::new(cfg.clone(), init).expect("pdr");
        let mut det = StaticDetector::new(cfg.static_detector);
        let mut started = false;
        let mut last_step = f64::NEG_INFINITY;
        let mut fsum: std::collections::VecDeque<(f64, f64, [f64; 3])> = Default::default();
        let t_end = log.truth.last().map_or(f64::INFINITY, |p| p.0);
        for s in &imu {
            if !started && s.t_s >= t0 {
                pdr.reset_pose(init.pos_n_m, heading).expect("reset");
                started = true;
            }
            det.push(s);
            let fnorm = nalgebra::Vector3::from(s.accel_m_s2).norm();
            fsum.push_back((s.t_s, fnorm, s.accel_m_s2));
            while fsum
                .front()
                .is_some_and(|x| s.t_s - x.0 >= cfg.static_detector.window_s)
            {
                fsum.pop_front();
            }
            let Some(o) = pdr.push_imu(s).expect("push") else {
                continue;
            };
            if let Some(st) = o.step {
                last_step = st.t_s;
            }
            if !started || s.t_s > t_end {
                continue;
            }
            let c_nb = pdr.ins().map(|i| i.c_nb()).unwrap_or_default();
            let wz = (c_nb * nalgebra::Vector3::from(s.gyro_rad_s)).z;
            let k = log
                .truth
                .partition_point(|p| p.0 <= s.t_s)
                .clamp(1, log.truth.len() - 1);
            let (a, b) = (log.truth[k - 1], log.truth[k]);
            let seg = b.0 - a.0;
            let speed = (b.1[0] - a.1[0]).hypot(b.1[1] - a.1[1]) / seg.max(1e-3);
            let n = fsum.len() as f64;
            let fmean = fsum.iter().map(|x| x.1).sum::<f64>() / n;
            let fbar = fsum.iter().fold(nalgebra::Vector3::zeros(), |a, x| {
                a + nalgebra::Vector3::from(x.2)
            }) / n;
            let spread = fsum
                .iter()
                .map(|x| (nalgebra::Vector3::from(x.2) - fbar).norm_squared())
                .sum::<f64>()
                / n
                / cfg.static_detector.accel_sigma_m_s2.powi(2);
            writeln!(
                out,
                "{fi},{:.3},{:.3},{:.2},{},{:.3},{:.2},{:.4},{:.3},{:.2},{:.3}",
                s.t_s - t0,
                det.last_accel_statistic(),
                det.last_statistic(),
                o.is_static as u8,
                (s.t_s - last_step).min(999.0),
                wz.to_degrees(),
                fmean - cfg.static_detector.gravity_m_s2,
                speed,
                seg,
                spread
            )
            .ok();
        }
        eprintln!("{fi} {path}");
    }
}

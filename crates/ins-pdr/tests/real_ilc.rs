//! The INS-based PDR alone on the real ILC walks committed in `fixtures/real/ilc-site1-F1`
//! (Android phone held flat in front, 50 Hz, walking from the first sample): the error at
//! the surveyor's waypoints must stay sane. Positioning starts at the first waypoint with
//! the heading towards the first waypoint at least 1 m away, as the evaluation protocol
//! gives it. A minimal ILC reader (the project's reader is in `sensor-log`, which depends on
//! this crate).

use std::path::PathBuf;

use ins_pdr::{pair_imu, Pdr, PdrConfig, PdrInit, Vec3Sample};

fn fixture_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../fixtures/real/ilc-site1-F1/path_data_files")
}

type Waypoints = Vec<(f64, [f64; 2])>;

fn read_ilc(text: &str) -> (Vec<Vec3Sample>, Vec<Vec3Sample>, Waypoints) {
    let (mut gyro, mut accel, mut truth) = (Vec::new(), Vec::new(), Vec::new());
    for line in text.lines().filter(|l| !l.starts_with('#')) {
        let f: Vec<&str> = line.split('\t').collect();
        if f.len() < 4 {
            continue;
        }
        let Ok(ms) = f[0].parse::<f64>() else {
            continue;
        };
        let t = ms * 1e-3;
        let v: Vec<f64> = f[2..].iter().filter_map(|s| s.parse().ok()).collect();
        let push = |dst: &mut Vec<Vec3Sample>| {
            if v.len() >= 3 && dst.last().is_none_or(|p: &Vec3Sample| p.t_s < t) {
                dst.push(Vec3Sample {
                    t_s: t,
                    xyz: [v[0], v[1], v[2]],
                });
            }
        };
        match f[1] {
            "TYPE_ACCELEROMETER" => push(&mut accel),
            "TYPE_GYROSCOPE" => push(&mut gyro),
            "TYPE_WAYPOINT" if v.len() >= 2 && truth.last().is_none_or(|p: &(f64, _)| p.0 < t) => {
                truth.push((t, [v[0], v[1]]));
            }
            _ => {}
        }
    }
    (gyro, accel, truth)
}

/// Horizontal errors at the waypoints after the first.
fn ins_errors(text: &str) -> Vec<f64> {
    let (gyro, accel, truth) = read_ilc(text);
    let imu = pair_imu(&gyro, &accel, 0.1).unwrap();
    let (t0, p0) = truth[0];
    let p1 = truth
        .iter()
        .find(|p| (p.1[0] - p0[0]).hypot(p.1[1] - p0[1]) >= 1.0)
        .unwrap()
        .1;
    let heading = (p1[1] - p0[1]).atan2(p1[0] - p0[0]);
    let init = PdrInit {
        pos_n_m: [p0[0], p0[1], 0.0],
        heading_rad: heading,
        roll_pitch_rad: None,
    };
    let mut pdr = Pdr::new(PdrConfig::default(), init).unwrap();
    let (mut started, mut next, mut errs) = (false, 1, Vec::new());
    for s in &imu {
        if !started && s.t_s >= t0 {
            pdr.reset_pose(init.pos_n_m, heading).unwrap();
            started = true;
        }
        let Some(o) = pdr.push_imu(s).unwrap() else {
            continue;
        };
        while started && next < truth.len() && truth[next].0 <= o.state.t_s {
            let p = truth[next].1;
            errs.push((o.state.pos_n_m[0] - p[0]).hypot(o.state.pos_n_m[1] - p[1]));
            next += 1;
        }
    }
    errs
}

#[test]
fn ins_alone_stays_within_a_few_metres_on_real_ilc_walks() {
    let mut files: Vec<PathBuf> = std::fs::read_dir(fixture_dir())
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "txt"))
        .collect();
    files.sort();
    assert!(files.len() >= 5, "{} fixture walks", files.len());
    let mut all = Vec::new();
    for f in &files {
        let errs = ins_errors(&std::fs::read_to_string(f).unwrap());
        assert!(
            !errs.is_empty(),
            "{}: no waypoints after the first",
            f.display()
        );
        let max = errs.iter().cloned().fold(0.0, f64::max);
        // Walks of 10-40 m: a diverging INS (velocity blow-up, wrong tilt) is off by tens
        // of metres within seconds.
        assert!(max < 8.0, "{}: max error {max:.2} m", f.display());
        all.extend(errs);
    }
    let rms = (all.iter().map(|e| e * e).sum::<f64>() / all.len() as f64).sqrt();
    assert!(
        rms < 5.0,
        "pooled RMS {rms:.2} m over {} waypoints",
        all.len()
    );
}

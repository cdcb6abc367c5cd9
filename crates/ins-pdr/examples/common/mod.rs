//! Shared by the diagnostics examples `real_diag` and `turn_diag`: minimal readers of the
//! real logs (GetSensorData and ILC), since the project's readers live in `sensor-log`,
//! which depends on this crate.

use ins_pdr::Vec3Sample;

pub struct Log {
    pub gyro: Vec<Vec3Sample>,
    pub accel: Vec<Vec3Sample>,
    /// Magnetometer (GSD only; uncalibrated), µT.
    pub mag: Vec<Vec3Sample>,
    pub truth: Vec<(f64, [f64; 2])>,
}

pub fn read_gsd(text: &str) -> Log {
    let mut log = Log {
        gyro: vec![],
        accel: vec![],
        mag: vec![],
        truth: vec![],
    };
    let mut offsets: Vec<(f64, f64)> = vec![];
    let mut posi: Vec<(f64, f64, f64)> = vec![];
    for line in text.lines() {
        let f: Vec<&str> = line.split(';').collect();
        match f[0] {
            "MAGN" if f.len() >= 6 => {
                let v: Vec<f64> = f[1..6].iter().filter_map(|s| s.parse().ok()).collect();
                if v.len() == 5 && log.mag.last().is_none_or(|p| p.t_s < v[1]) {
                    log.mag.push(Vec3Sample {
                        t_s: v[1],
                        xyz: [v[2], v[3], v[4]],
                    });
                }
            }
            "ACCE" | "GYRO" if f.len() >= 6 => {
                let v: Vec<f64> = f[1..6].iter().filter_map(|s| s.parse().ok()).collect();
                if v.len() < 5 {
                    continue;
                }
                offsets.push((v[0], v[1] - v[0]));
                let s = Vec3Sample {
                    t_s: v[1],
                    xyz: [v[2], v[3], v[4]],
                };
                let dst = if f[0] == "ACCE" {
                    &mut log.accel
                } else {
                    &mut log.gyro
                };
                if dst.last().is_none_or(|p| p.t_s < s.t_s) {
                    dst.push(s);
                }
            }
            "POSI" if f.len() >= 5 => {
                let t: f64 = f[1].parse().unwrap_or(f64::NAN);
                let lat: f64 = f[3].parse().unwrap_or(f64::NAN);
                let lon: f64 = f[4].parse().unwrap_or(f64::NAN);
                posi.push((t, lat, lon));
            }
            _ => {}
        }
    }
    let (lat0, lon0) = (posi[0].1, posi[0].2);
    for (t, lat, lon) in posi {
        // Clock offset: 90th percentile of sensor - app over the nearby records.
        let i = offsets.partition_point(|o| o.0 < t);
        let lo = i.saturating_sub(128);
        let hi = (i + 128).min(offsets.len());
        let mut w: Vec<f64> = offsets[lo..hi].iter().map(|o| o.1).collect();
        w.sort_by(f64::total_cmp);
        let c = w[(w.len() * 9 / 10).min(w.len() - 1)];
        let r = 6_371_000.0;
        let x = (lon - lon0).to_radians() * r * lat0.to_radians().cos();
        let y = (lat - lat0).to_radians() * r;
        log.truth.push((t + c, [x, y]));
    }
    log
}

pub fn read_ilc(text: &str) -> Log {
    let mut log = Log {
        gyro: vec![],
        accel: vec![],
        mag: vec![],
        truth: vec![],
    };
    for line in text.lines() {
        if line.starts_with('#') {
            continue;
        }
        let f: Vec<&str> = line.split('\t').collect();
        if f.len() < 4 {
            continue;
        }
        let Ok(ms) = f[0].parse::<f64>() else {
            continue;
        };
        let t = ms * 1e-3;
        let v: Vec<f64> = f[2..].iter().filter_map(|s| s.parse().ok()).collect();
        match f[1] {
            "TYPE_ACCELEROMETER" | "TYPE_GYROSCOPE" | "TYPE_MAGNETIC_FIELD" if v.len() >= 3 => {
                let s = Vec3Sample {
                    t_s: t,
                    xyz: [v[0], v[1], v[2]],
                };
                let dst = match f[1] {
                    "TYPE_ACCELEROMETER" => &mut log.accel,
                    "TYPE_GYROSCOPE" => &mut log.gyro,
                    // The phone's calibrated field (the ILC logs' hard iron is removed).
                    _ => &mut log.mag,
                };
                if dst.last().is_none_or(|p| p.t_s < s.t_s) {
                    dst.push(s);
                }
            }
            "TYPE_WAYPOINT" if v.len() >= 2 && log.truth.last().is_none_or(|p| p.0 < t) => {
                log.truth.push((t, [v[0], v[1]]));
            }
            _ => {}
        }
    }
    log
}

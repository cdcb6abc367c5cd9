//! Diagnostic: runs the INS-based PDR alone over a real log and prints the error at each
//! ground-truth point. `cargo run --release -p ins-pdr --example real_diag -- gsd|ilc FILE [CSV_OUT]`;
//! `WALK_AXIS_TRACE=1` prints the walking-axis estimate at every step update (AXIS lines).
//! `MAG_FIRST=1` (with `FEED_MAG=1`) feeds each magnetometer sample before the IMU sample after it, as
//! `fusion` does (the samples logged in an IMU gap then reach `gap_mag_turn`).
//! `PDR_CONFIG=cfg.json` replaces `PdrConfig::default()` (JSON, every field optional).
//! Minimal readers (the project's readers are in `sensor-log`, which depends on this
//! crate); positioning starts at the first truth point, heading towards the first truth
//! point at least 1 m away, as in `fusion::run`.

use std::io::Write;

use ins_pdr::{pair_imu, ImuSample, Pdr, PdrConfig, PdrInit};

mod common;
use common::{read_gsd, read_ilc};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let text = std::fs::read_to_string(&args[2]).expect("read log");
    let log = if args[1] == "gsd" {
        read_gsd(&text)
    } else {
        read_ilc(&text)
    };
    let cfg: PdrConfig = match std::env::var("PDR_CONFIG") {
        Ok(p) => serde_json::from_str(&std::fs::read_to_string(p).expect("config")).expect("json"),
        Err(_) => PdrConfig::default(),
    };
    let imu: Vec<ImuSample> = pair_imu(&log.gyro, &log.accel, 0.1).expect("pair");
    let k_fit = ins_pdr::weinberg_k_from_walks(
        &[ins_pdr::CalibrationWalk {
            imu: &imu,
            marks: &log.truth,
        }],
        &cfg.step,
    );
    let (t0, p0) = log.truth[0];
    let p1 = log
        .truth
        .iter()
        .find(|p| (p.1[0] - p0[0]).hypot(p.1[1] - p0[1]) >= 1.0)
        .expect("moving truth")
        .1;
    let heading = (p1[1] - p0[1]).atan2(p1[0] - p0[0]);
    let init = PdrInit {
        pos_n_m: [p0[0], p0[1], 0.0],
        heading_rad: heading,
        roll_pitch_rad: None,
    };
    // Hard iron from the magnetometer before the first truth point (the calibration
    // twirl of the IPIN logs), for the FIELDPASS lines.
    let pre: Vec<[f64; 3]> = log
        .mag
        .iter()
        .filter(|m| m.t_s < t0)
        .map(|m| m.xyz)
        .collect();
    let fit = ins_pdr::fit_hard_iron(&pre, &ins_pdr::HardIronConfig::default()).ok();
    let hard_iron = fit.map_or([0.0; 3], |f| f.bias_ut);
    eprintln!(
        "hard iron {hard_iron:.1?} µT, radius {:.1} µT, rms residual {:.2} µT, from {} samples",
        fit.map_or(f64::NAN, |f| f.radius_ut),
        fit.map_or(f64::NAN, |f| f.rms_residual_ut),
        pre.len()
    );
    let mut pdr = Pdr::new(cfg, init).expect("pdr");
    // `FEED_MAG=1`: the magnetometer samples (hard iron removed) go into the PDR too.
    let feed_mag = std::env::var("FEED_MAG").is_ok();
    if feed_mag {
        pdr.set_mag_bias(hard_iron);
    }
    let mut out = args
        .get(3)
        .map(|p| std::io::BufWriter::new(std::fs::File::create(p).expect("csv")));
    if let Some(o) = out.as_mut() {
        writeln!(
            o,
            "t,x,y,vx,vy,vz,heading,roll,pitch,static,step,sl,d2,bgz,wz_raw_n,wz_comp_n,hsd"
        )
        .ok();
    }
    let mut started = false;
    let mut ti = 1;
    let mut errs = vec![];
    // INS position at each truth mark after the first: (mark index, [x, y]).
    let mut ins_at_marks: Vec<(usize, [f64; 2])> = vec![];
    // Unwrapped INS heading (rad) at each mark.
    let mut heading_at_marks: Vec<(usize, f64)> = vec![];
    let mut heading_unwrapped = 0.0f64;
    let mut heading_last: Option<f64> = None;
    let mut prev: Option<(f64, [f64; 3])> = None;
    // Stands: consecutive truth marks < 0.5 m apart and > 10 s apart, from 5 s after
    // the first mark (past a turn on the spot) to 2 s before the second. Per stand:
    // [static s, total s, ∫ raw vertical rate over static epochs, ∫ over all epochs,
    // ∫ filter vertical bias].
    let stands: Vec<(f64, f64)> = log
        .truth
        .windows(2)
        .filter(|w| {
            (w[1].1[0] - w[0].1[0]).hypot(w[1].1[1] - w[0].1[1]) < 0.5 && w[1].0 - w[0].0 > 10.0
        })
        .map(|w| (w[0].0 + 5.0, w[1].0 - 2.0))
        .collect();
    let mut stand_sums = vec![[0.0f64; 5]; stands.len()];
    // Unwrapped INS heading at the first and last epoch of each stand window, rad.
    let mut stand_heading: Vec<Option<(f64, f64)>> = vec![None; stands.len()];
    // The same stands from 3 s before the first mark (the turn on arrival included) to
    // 1 s after the second: [INS heading change (unwrapped), ∫ bias-compensated vertical
    // rate where |rate| > 10 °/s (the turn), ∫ where slower] in rad.
    let turn_windows: Vec<(f64, f64)> = log
        .truth
        .windows(2)
        .filter(|w| {
            (w[1].1[0] - w[0].1[0]).hypot(w[1].1[1] - w[0].1[1]) < 0.5 && w[1].0 - w[0].0 > 10.0
        })
        .map(|w| (w[0].0 - 3.0, w[1].0 + 1.0))
        .collect();
    let mut turn_sums = vec![[0.0f64; 3]; turn_windows.len()];
    let mut turn_last_heading: Option<f64> = None;
    // Per stand: n-frame horizontal field direction (rad, unwrapped) at its first and
    // last magnetometer sample.
    let mut stand_field: Vec<Option<(f64, f64)>> = vec![None; stands.len()];
    let mut mi = 0;
    let mut last_t: Option<f64> = None;
    // Per step update: time, raw walking-axis estimate and the misalignment applied, rad.
    let mut axis_trace: Vec<(f64, Option<f64>, f64)> = Vec::new();
    // Per magnetometer sample after the start: time and the direction of the
    // hard-iron-corrected horizontal field in the n-frame (INS attitude), rad.
    let mut mag_dirs: Vec<(f64, f64)> = Vec::new();
    let mag_trace = std::env::var_os("MAG_TRACE").is_some();
    let mag_first = std::env::var_os("MAG_FIRST").is_some();
    // Magnetometer samples already fed before their IMU epoch (`MAG_FIRST`).
    let mut mf = 0;
    for s in &imu {
        if !started && s.t_s >= t0 {
            pdr.reset_pose(init.pos_n_m, heading).expect("reset");
            started = true;
            if let Some(st) = pdr.state() {
                eprintln!(
                    "at start: bg {:?} ba {:?} v {:?} roll {:.1} pitch {:.1}",
                    st.gyro_bias_rad_s,
                    st.accel_bias_m_s2,
                    st.vel_n_m_s,
                    st.roll_rad.to_degrees(),
                    st.pitch_rad.to_degrees()
                );
            }
        }
        // `MAG_FIRST=1` (with `FEED_MAG=1`): the magnetometer samples logged before this
        // IMU sample go into the PDR first, in time order as `fusion` merges them (so a
        // bridged IMU gap sees the samples logged in it, for `gap_mag_turn`).
        if feed_mag && mag_first && started {
            while mf < log.mag.len() && log.mag[mf].t_s < s.t_s {
                let m = log.mag[mf];
                mf += 1;
                if m.t_s >= t0 {
                    push_mag(&mut pdr, m);
                }
            }
        }
        let Some(o) = pdr.push_imu(s).expect("push") else {
            continue;
        };
        if !started {
            continue;
        }
        let st = o.state;
        if o.step.and_then(|s| s.update_mahalanobis2).is_some() {
            let w = pdr.walk_axis();
            axis_trace.push((st.t_s, w.estimate_rad(), w.misalignment_rad()));
        }
        if let (Some(tp), Some(ins)) = (last_t, pdr.ins()) {
            let dt = st.t_s - tp;
            let c_nb = ins.c_nb();
            let w = nalgebra::Vector3::from(s.gyro_rad_s);
            let bg = nalgebra::Vector3::from(st.gyro_bias_rad_s);
            let wz_comp = (c_nb * (w - bg)).z;
            for (k, &(a, b)) in turn_windows.iter().enumerate() {
                if st.t_s >= a && st.t_s <= b {
                    let acc = &mut turn_sums[k];
                    if let Some(h0) = turn_last_heading {
                        acc[0] += (st.heading_rad - h0 + std::f64::consts::PI)
                            .rem_euclid(std::f64::consts::TAU)
                            - std::f64::consts::PI;
                    }
                    if wz_comp.abs() > 10f64.to_radians() {
                        acc[1] += wz_comp * dt;
                    } else {
                        acc[2] += wz_comp * dt;
                    }
                }
            }
            turn_last_heading = Some(st.heading_rad);
            for (k, &(a, b)) in stands.iter().enumerate() {
                if st.t_s >= a && st.t_s <= b {
                    let acc = &mut stand_sums[k];
                    acc[1] += dt;
                    acc[3] += (c_nb * w).z * dt;
                    acc[4] += (c_nb * bg).z * dt;
                    if o.is_static {
                        acc[0] += dt;
                        acc[2] += (c_nb * w).z * dt;
                    }
                }
            }
        }
        last_t = Some(st.t_s);
        while mi < log.mag.len() && log.mag[mi].t_s <= st.t_s {
            let m = log.mag[mi];
            mi += 1;
            // (Samples before the start arrive in one go at the first epoch after it.)
            if feed_mag && m.t_s >= t0 && mi > mf {
                push_mag(&mut pdr, m);
            }
            let Some(ins) = pdr.ins() else { continue };
            let f_n = ins.c_nb() * nalgebra::Vector3::from(m.xyz);
            let dir = f_n.y.atan2(f_n.x);
            let fc =
                ins.c_nb() * (nalgebra::Vector3::from(m.xyz) - nalgebra::Vector3::from(hard_iron));
            if fc.x.hypot(fc.y) >= 5.0 {
                mag_dirs.push((m.t_s, fc.y.atan2(fc.x)));
            }
            if mag_trace {
                // `MAG_TRACE=1`: every sample's n-frame field (hard iron removed, INS
                // attitude): direction, horizontal magnitude, vertical component.
                println!(
                    "MAGN t {:.3} dir {:.2} h {:.2} v {:.2}",
                    m.t_s,
                    fc.y.atan2(fc.x).to_degrees(),
                    fc.x.hypot(fc.y),
                    fc.z
                );
            }
            for (k, &(a, b)) in stands.iter().enumerate() {
                if m.t_s >= a && m.t_s <= b {
                    stand_field[k] = Some(match stand_field[k] {
                        None => (dir, dir),
                        Some((d0, d1)) => {
                            let step = (dir - d1 + std::f64::consts::PI)
                                .rem_euclid(std::f64::consts::TAU)
                                - std::f64::consts::PI;
                            (d0, d1 + step)
                        }
                    });
                }
            }
        }
        if let Some(h0) = heading_last {
            heading_unwrapped += (st.heading_rad - h0 + std::f64::consts::PI)
                .rem_euclid(std::f64::consts::TAU)
                - std::f64::consts::PI;
        }
        heading_last = Some(st.heading_rad);
        for (k, &(a, b)) in stands.iter().enumerate() {
            if st.t_s >= a && st.t_s <= b {
                let h = &mut stand_heading[k];
                *h = Some((h.map_or(heading_unwrapped, |x| x.0), heading_unwrapped));
            }
        }
        while ti < log.truth.len() && log.truth[ti].0 <= st.t_s {
            let (tt, pt) = log.truth[ti];
            let p = match prev {
                Some((tp, pp)) if st.t_s > tp => {
                    let a = (tt - tp) / (st.t_s - tp);
                    [
                        pp[0] + a * (st.pos_n_m[0] - pp[0]),
                        pp[1] + a * (st.pos_n_m[1] - pp[1]),
                    ]
                }
                _ => [st.pos_n_m[0], st.pos_n_m[1]],
            };
            let e = (p[0] - pt[0]).hypot(p[1] - pt[1]);
            println!(
                "truth {ti:3} t {tt:8.2} ({:6.1} s) truth [{:7.2},{:7.2}] ins [{:7.2},{:7.2}] err {e:6.2}",
                tt - t0,
                pt[0],
                pt[1],
                p[0],
                p[1]
            );
            errs.push(e);
            ins_at_marks.push((ti, p));
            heading_at_marks.push((ti, heading_unwrapped));
            ti += 1;
        }
        prev = Some((st.t_s, st.pos_n_m));
        if let Some(o2) = out.as_mut() {
            let (sf, sl, d2) = match o.step {
                Some(x) => (1, x.length_m, x.update_mahalanobis2.unwrap_or(-1.0)),
                None => (0, 0.0, 0.0),
            };
            // Vertical (n-frame z) component of the raw and of the bias-compensated rate.
            let c_nb = pdr.ins().map(|i| i.c_nb()).unwrap_or_default();
            let w = nalgebra::Vector3::from(s.gyro_rad_s);
            let bg = nalgebra::Vector3::from(st.gyro_bias_rad_s);
            let wz_raw = (c_nb * w).z;
            let wz_comp = (c_nb * (w - bg)).z;
            writeln!(
                o2,
                "{:.4},{:.3},{:.3},{:.3},{:.3},{:.3},{:.4},{:.4},{:.4},{},{},{:.3},{:.2},{:.6},{:.5},{:.5},{:.5}",
                st.t_s,
                st.pos_n_m[0],
                st.pos_n_m[1],
                st.vel_n_m_s[0],
                st.vel_n_m_s[1],
                st.vel_n_m_s[2],
                st.heading_rad,
                st.roll_rad,
                st.pitch_rad,
                o.is_static as u8,
                sf,
                sl,
                d2,
                st.gyro_bias_rad_s[2],
                wz_raw,
                wz_comp,
                st.heading_var_rad2.sqrt()
            )
            .ok();
        }
    }
    for (((&(a, _), acc), fd), hd) in stands
        .iter()
        .zip(&stand_sums)
        .zip(&stand_field)
        .zip(&stand_heading)
    {
        let [ts, tt, is, ia, ib] = *acc;
        let field_deg = fd.map_or(f64::NAN, |(d0, d1)| (d1 - d0).to_degrees());
        let heading_deg = hd.map_or(f64::NAN, |(h0, h1)| (h1 - h0).to_degrees());
        println!(
            "STAND t {a:9.1} {tt:5.1} s static {:4.2} vertical rate °/s: all epochs {:6.2} static epochs {:6.2} filter bias {:6.2} INS heading change {heading_deg:6.1}° field direction change {:6.1}°",
            ts / tt.max(1e-9),
            (ia / tt.max(1e-9)).to_degrees(),
            (is / ts.max(1e-9)).to_degrees(),
            (ib / tt.max(1e-9)).to_degrees(),
            field_deg
        );
    }
    // Direction error of the INS track over the truth segment before and after each
    // stand (marks i-1 → i, stand i → i+1, i+1 → i+2); the jump is the change across the
    // stand.
    let ins_at = |i: usize| {
        if i == 0 {
            Some(log.truth[0].1)
        } else {
            ins_at_marks.iter().find(|m| m.0 == i).map(|m| m.1)
        }
    };
    let seg_err = |i: usize| -> Option<f64> {
        let (a, b) = (log.truth.get(i)?.1, log.truth.get(i + 1)?.1);
        let (pa, pb) = (ins_at(i)?, ins_at(i + 1)?);
        if (b[0] - a[0]).hypot(b[1] - a[1]) < 2.0 {
            return None;
        }
        let d = (pb[1] - pa[1]).atan2(pb[0] - pa[0]) - (b[1] - a[1]).atan2(b[0] - a[0]);
        Some((d + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI)
    };
    let seg_dir = |i: usize| -> Option<f64> {
        let (a, b) = (log.truth.get(i)?.1, log.truth.get(i + 1)?.1);
        Some((b[1] - a[1]).atan2(b[0] - a[0]))
    };
    // Median walking-axis estimate (degrees) over the step updates in [t0, t1].
    let median_axis = |t0: f64, t1: f64| {
        let mut v: Vec<f64> = axis_trace
            .iter()
            .filter(|x| x.0 >= t0 && x.0 <= t1)
            .filter_map(|x| x.1)
            .collect();
        v.sort_by(f64::total_cmp);
        v.get(v.len() / 2).map_or(f64::NAN, |x| x.to_degrees())
    };
    // Corners: consecutive segments turning by more than 30°: the change of the direction
    // error against the truth's turn (a gyro scale error makes it proportional).
    for i in 1..log.truth.len().saturating_sub(1) {
        if let (Some(d0), Some(d1), Some(e0), Some(e1)) =
            (seg_dir(i - 1), seg_dir(i), seg_err(i - 1), seg_err(i))
        {
            let turn = (d1 - d0 + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU)
                - std::f64::consts::PI;
            let (a, b) = (log.truth[i - 1].1, log.truth[i].1);
            if turn.abs() > 30f64.to_radians()
                && turn.abs() < 150f64.to_radians()
                && (b[0] - a[0]).hypot(b[1] - a[1]) >= 2.0
            {
                let axis_change = median_axis(log.truth[i].0, log.truth[i + 1].0)
                    - median_axis(log.truth[i - 1].0, log.truth[i].0);
                println!(
                    "CORNER t {:9.1} truth turn {:7.1}° axis change {axis_change:6.1}° jump {:6.1}°",
                    log.truth[i].0,
                    turn.to_degrees(),
                    (e1 - e0).to_degrees()
                );
            }
        }
    }
    for i in 1..log.truth.len().saturating_sub(2) {
        let (a, b) = (log.truth[i], log.truth[i + 1]);
        if (b.1[0] - a.1[0]).hypot(b.1[1] - a.1[1]) < 0.5 && b.0 - a.0 > 10.0 {
            if let (Some(e0), Some(e1)) = (seg_err(i - 1), seg_err(i + 1)) {
                let turn = match (seg_dir(i - 1), seg_dir(i + 1)) {
                    (Some(d0), Some(d1)) => ((d1 - d0 + std::f64::consts::PI)
                        .rem_euclid(std::f64::consts::TAU)
                        - std::f64::consts::PI)
                        .to_degrees(),
                    _ => f64::NAN,
                };
                let ins_turn = match (
                    heading_at_marks.iter().find(|m| m.0 == i),
                    heading_at_marks.iter().find(|m| m.0 == i + 1),
                ) {
                    (Some(h0), Some(h1)) => (h1.1 - h0.1).to_degrees(),
                    _ => f64::NAN,
                };
                let ax0 = median_axis(log.truth[i - 1].0, a.0);
                let ax1 = median_axis(b.0, log.truth.get(i + 2).map_or(f64::INFINITY, |x| x.0));
                println!(
                    "JUMP t {:9.1} INS turn over the stand {ins_turn:7.1}° truth turn {turn:7.1}° direction error before {:6.1}° after {:6.1}° axis before {ax0:6.1}° after {ax1:6.1}° change {:6.1}° jump {:6.1}°",
                    a.0,
                    e0.to_degrees(),
                    e1.to_degrees(),
                    ax1 - ax0,
                    (e1 - e0).to_degrees()
                );
                // The walk back passes the same points: at a fixed point the field is
                // fixed in the n-frame, so the change of the computed field direction
                // between the passes (1 m bins of the distance from the stand, from
                // 1.5 m, truth positions interpolated in time) is the change of the INS
                // heading error across the stand.
                if let Some(&c) = log.truth.get(i + 2) {
                    let pre_seg = (log.truth[i - 1], a);
                    let post_seg = (b, c);
                    let bins = 40usize;
                    let mut sums = vec![[0.0f64; 4]; bins];
                    for &(t, dir) in &mag_dirs {
                        for (k, seg) in [pre_seg, post_seg].iter().enumerate() {
                            let ((ta, pa), (tb, pb)) = *seg;
                            if t > ta && t < tb {
                                let u = (t - ta) / (tb - ta);
                                let p = [pa[0] + u * (pb[0] - pa[0]), pa[1] + u * (pb[1] - pa[1])];
                                let d = (p[0] - a.1[0]).hypot(p[1] - a.1[1]);
                                let bin = d.floor() as usize;
                                if d >= 1.5 && bin < bins {
                                    sums[bin][2 * k] += dir.cos();
                                    sums[bin][2 * k + 1] += dir.sin();
                                }
                            }
                        }
                    }
                    let mut deltas: Vec<f64> = sums
                        .iter()
                        .filter(|v| v[0].hypot(v[1]) > 0.0 && v[2].hypot(v[3]) > 0.0)
                        .map(|v| {
                            let d = v[3].atan2(v[2]) - v[1].atan2(v[0]);
                            (d + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU)
                                - std::f64::consts::PI
                        })
                        .collect();
                    deltas.sort_by(f64::total_cmp);
                    if let Some(&m) = deltas.get(deltas.len() / 2) {
                        println!(
                            "FIELDPASS t {:9.1} bins {} field direction change (walk back - walk in, same points) median {:6.1}° jump {:6.1}°",
                            a.0,
                            deltas.len(),
                            m.to_degrees(),
                            (e1 - e0).to_degrees()
                        );
                    }
                }
            }
        }
    }
    for (&(a, _), acc) in turn_windows.iter().zip(&turn_sums) {
        let [h, fast, slow] = acc.map(f64::to_degrees);
        // The turn on the spot is a half turn (the truth segments are antiparallel).
        let dev = h - 180f64.copysign(h);
        println!(
            "STANDTURN t {:9.1} INS heading change {h:7.1}° (off a half turn by {dev:6.1}°) = gyro in the turn {fast:7.1}° + slow gyro {slow:6.1}° + updates {:6.1}°",
            a + 3.0,
            h - fast - slow
        );
    }
    if std::env::var_os("WALK_AXIS_TRACE").is_some() {
        for (t, e, a) in &axis_trace {
            println!(
                "AXIS t {t:9.1} estimate {:6.1}° applied {:6.1}°",
                e.map_or(f64::NAN, f64::to_degrees),
                a.to_degrees()
            );
        }
    }
    for c in pdr.stand_mag_corrections() {
        println!(
            "STANDMAG t {:9.1} stand {:5.1} s field change {:6.1}° {:4.1} µT turn {:6.1}°",
            c.t_s,
            c.stand_s,
            c.field_change_rad.to_degrees(),
            c.field_change_ut,
            c.turn_rad.to_degrees()
        );
    }
    let n = errs.len().max(1) as f64;
    let mean = errs.iter().sum::<f64>() / n;
    let rms = (errs.iter().map(|e| e * e).sum::<f64>() / n).sqrt();
    let (acc, sup) = pdr.step_counts();
    println!(
        "SUMMARY n {} mean {mean:.2} rms {rms:.2} max {:.2} steps {acc} (+{sup}) k_fit {:.3}",
        errs.len(),
        errs.iter().cloned().fold(0.0, f64::max),
        k_fit.unwrap_or(f64::NAN)
    );
}

/// One magnetometer sample of the log into the PDR.
fn push_mag(pdr: &mut Pdr, m: ins_pdr::Vec3Sample) {
    let ms = ins_pdr::MagSample {
        t_s: m.t_s,
        field_ut: m.xyz,
    };
    pdr.push_mag(&ms).expect("mag");
}

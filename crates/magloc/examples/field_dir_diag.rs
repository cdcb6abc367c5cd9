//! Diagnostic: could a map of the world-frame horizontal field vector `[b_E, b_N]` give
//! the INS an absolute heading observation? (issue 6; docs/results.md, `### A map of the
//! horizontal field's direction`.)
//!
//! `cargo run --release -p magloc --example field_dir_diag -- FORMAT OUT.csv --survey
//! LOG.. --test LOG.. [--config FILE] [--calibration LOG..]`
//!
//! Every walk (survey and test) runs the survey PDR as `fusion::survey` does (same start,
//! same magnetometer calibration). At each magnetometer sample the body-frame field is
//! turned into the n-frame with the INS attitude (roll, pitch and heading), and its
//! horizontal part is turned once more by the walk's heading correction at that instant:
//! the rotation taking the PDR displacement onto the marks' chord on each interpolated
//! segment (`SegmentShape::rotation_rad`), linear in time between the segments' middles
//! (`FIELD_DIR_ROT=segment`: the segment's own rotation, constant). That is the
//! "truth-corrected" world-frame horizontal field `[b_E, b_N]`.
//!
//! The survey walks' vectors, at the positions `fusion::survey::survey_points` gives
//! their samples, are gridded by `mag_map::build_map` (the config's grid, track offsets
//! off) into a second 2-channel map. For every test sample the angle between its vector
//! and the map's at the truth position (`MagMap::sample`) is the residual `d`. Printed:
//! median / p75 / p90 of `|d|` for all covered samples and for classes of the map's
//! `|b_h|` and of the map direction's spatial rate `|∇θ|`; the same for 1 s means (vector
//! sums); per walk the circular mean and SD of `d`; and the INS heading error of the
//! test walks (minus their heading correction) by time since the first mark, the error a
//! map heading fix would have to beat. `OUT.csv` gets one row per test sample (with its
//! truth-corrected heading, for fits of the residual against the heading).

use std::io::Write as _;

use anyhow::Result;
use fusion::metrics::{track_position_at, TrackPoint};
use fusion::survey::{survey_points, SurveyConfig};
use fusion::{merge_inputs, NavInput};
use ins_pdr::attitude::{c_nb_from_euler, wrap_angle};
use ins_pdr::{Pdr, PdrConfig};
use mag_map::{build_map, GridConfig, MagMap, SurveyPoint};
use magloc::dataset::Walk;

#[path = "common/attempts.rs"]
#[allow(dead_code)]
mod attempts;
#[path = "common/marks.rs"]
#[allow(dead_code)]
mod marks;
#[path = "common/survey_test.rs"]
mod survey_test;
use attempts::pct;
use marks::load_calibrated;

/// One placed magnetometer sample with its truth-corrected horizontal field.
#[derive(Debug, Clone, Copy)]
struct DirSample {
    t_s: f64,
    /// Placed position (survey interpolation between the marks), m.
    pos_m: [f64; 2],
    /// Truth-corrected world-frame horizontal field `[b_E, b_N]`, µT.
    b_h_ut: [f64; 2],
    /// INS heading error (INS minus corrected), rad.
    heading_err_rad: f64,
    /// Truth-corrected heading (the survey PDR's plus the correction), rad.
    heading_rad: f64,
}

/// The marks a walk's heading is corrected on: its marks, or (without two of them) its
/// truth every 2 s.
fn marks_of(walk: &Walk) -> Vec<TrackPoint> {
    if walk.marks.len() >= 2 {
        return walk.marks.clone();
    }
    let mut out: Vec<TrackPoint> = Vec::new();
    for p in &walk.truth {
        if out.last().is_none_or(|q| p.t_s - q.t_s >= 2.0) {
            out.push(*p);
        }
    }
    out
}

/// The heading correction at `t_s` from the segments' `(middle time, rotation)`
/// (rotations unwrapped along the walk): linear between middles, constant outside;
/// `segment_wise` takes the rotation of the segment containing `t_s` (nearest middle).
fn rotation_at(rot: &[(f64, f64, f64)], t_s: f64, segment_wise: bool) -> Option<f64> {
    if rot.is_empty() {
        return None;
    }
    if segment_wise {
        // (start, end, rotation): the segment containing t, else the nearest in time.
        return rot
            .iter()
            .min_by(|a, b| {
                let da = if t_s < a.0 {
                    a.0 - t_s
                } else {
                    (t_s - a.1).max(0.0)
                };
                let db = if t_s < b.0 {
                    b.0 - t_s
                } else {
                    (t_s - b.1).max(0.0)
                };
                da.total_cmp(&db)
            })
            .map(|r| r.2);
    }
    let mid = |r: &(f64, f64, f64)| 0.5 * (r.0 + r.1);
    let i = rot.partition_point(|r| mid(r) <= t_s);
    Some(match (i.checked_sub(1).map(|k| rot[k]), rot.get(i)) {
        (Some(a), Some(b)) => {
            let u = (t_s - mid(&a)) / (mid(b) - mid(&a)).max(1e-9);
            a.2 + u * (b.2 - a.2)
        }
        (Some(a), None) => a.2,
        (None, Some(b)) => b.2,
        (None, None) => return None,
    })
}

/// The walk's placed samples with their truth-corrected horizontal field; empty when the
/// walk is unusable.
fn directions(
    walk: &Walk,
    pdr_cfg: &PdrConfig,
    survey_cfg: &SurveyConfig,
    segment_wise: bool,
) -> Result<Vec<DirSample>> {
    let marks = marks_of(walk);
    let Ok((points, report)) = survey_points(&walk.imu, &walk.mag, &marks, pdr_cfg, survey_cfg)?
    else {
        return Ok(Vec::new());
    };
    // Segment rotations, unwrapped along the walk.
    let rot = fusion::field_heading::segment_rotations(&report);
    // The same PDR run again for the attitude at every magnetometer sample.
    let Some(init) = fusion::survey::survey_start(&marks) else {
        return Ok(Vec::new());
    };
    let mut pdr = Pdr::new(pdr_cfg.clone(), init)?;
    let mut rp = (0.0, 0.0);
    // (t, n-frame horizontal field)
    let mut field_n: Vec<(f64, [f64; 2], f64)> = Vec::with_capacity(walk.mag.len());
    for input in merge_inputs(&walk.imu, &walk.mag) {
        match input {
            NavInput::Imu(s) => {
                if let Some(o) = pdr.push_imu(&s)? {
                    rp = (o.state.roll_rad, o.state.pitch_rad);
                }
            }
            NavInput::Mag(m) => {
                if let Some(o) = pdr.push_mag(&m)? {
                    let c = c_nb_from_euler(rp.0, rp.1, o.heading_rad);
                    let b = o.field_b_ut;
                    let row = |k: usize| c[(k, 0)] * b[0] + c[(k, 1)] * b[1] + c[(k, 2)] * b[2];
                    field_n.push((o.t_s, [row(0), row(1)], o.heading_rad));
                }
            }
        }
    }
    let mut out = Vec::with_capacity(points.len());
    for (p, pl) in points.iter().zip(&report.placements) {
        let i = field_n.partition_point(|f| f.0 < pl.t_s);
        let Some(&(t, f, h)) = field_n.get(i) else {
            continue;
        };
        if t != pl.t_s {
            continue;
        }
        let Some(r) = rotation_at(&rot, t, segment_wise) else {
            continue;
        };
        let (s, c) = r.sin_cos();
        let pos_m = match track_position_at(&walk.truth, t) {
            Some(q) if walk.truth.len() > walk.marks.len() => q,
            _ => [p.x_m, p.y_m],
        };
        out.push(DirSample {
            t_s: t,
            pos_m,
            b_h_ut: [c * f[0] - s * f[1], s * f[0] + c * f[1]],
            heading_err_rad: -r,
            heading_rad: h + r,
        });
    }
    Ok(out)
}

/// `(t_s, heading_rad, position_m)` at every closed-loop output, and the accepted fixes' times.
type ClosedLoopHeadings = (Vec<(f64, f64, [f64; 2])>, Vec<f64>, (u64, u64));

/// The closed loop's heading at every output and the times of its accepted fixes, the
/// walk run as `magloc eval` runs it (initial state from the truth, positioning from the
/// first truth instant) on the feature map.
fn closed_loop_headings(
    walk: &Walk,
    config: &magloc::pipeline::PipelineConfig,
    nav_map: &fusion::NavMap,
) -> Result<ClosedLoopHeadings> {
    let Some(init) = fusion::initial_state(&walk.truth, config.init_baseline_m) else {
        return Ok((Vec::new(), Vec::new(), (0, 0)));
    };
    let mut nav_cfg = config.navigator.clone();
    nav_cfg.pdr.mag_bias_ut = [0.0; 3];
    let mut nav = fusion::Navigator::on(nav_map, nav_cfg, init)?;
    nav.set_matching(false);
    let t0 = walk.truth[0].t_s;
    let mut positioning = false;
    let mut out = Vec::new();
    for input in merge_inputs(&walk.imu, &walk.mag) {
        if !positioning && input.t_s() >= t0 {
            nav.reset_pose(init.pos_n_m, init.heading_rad)?;
            nav.set_matching(true);
            positioning = true;
        }
        if let Some(o) = nav.push(&input)? {
            if positioning {
                out.push((o.t_s, o.heading_rad, o.mm_ins_m));
            }
        }
    }
    let fixes = nav
        .events()
        .iter()
        .filter(|e| e.accepted && e.solution == fusion::Solution::MmIns)
        .map(|e| e.t_s)
        .collect();
    Ok((out, fixes, nav.field_heading_counts()))
}

/// The map's direction, strength and direction rate (rad/m) at `p`.
fn map_dir(map: &MagMap, p: [f64; 2]) -> Option<(f64, f64, f64)> {
    let s = map.sample(p[0], p[1])?;
    let (e, n) = (f64::from(s.value[0]), f64::from(s.value[1]));
    let b2 = e * e + n * n;
    if !(b2 > 0.0) {
        return None;
    }
    let g = |k: usize| {
        (e * f64::from(s.grad[1][k]) - n * f64::from(s.grad[0][k])) / b2 // dθ/dx_k
    };
    Some((n.atan2(e), b2.sqrt(), g(0).hypot(g(1))))
}

fn q3(mut v: Vec<f64>) -> String {
    let n = v.len();
    format!(
        "{:5.1} / {:5.1} / {:5.1}  (n {n})",
        pct(&mut v, 0.5),
        pct(&mut v, 0.75),
        pct(&mut v, 0.9)
    )
}

/// Circular mean and SD (degrees) of angles (rad).
fn circ(v: &[f64]) -> (f64, f64) {
    let (s, c) = v
        .iter()
        .fold((0.0, 0.0), |(s, c), a| (s + a.sin(), c + a.cos()));
    let n = v.len().max(1) as f64;
    let r = (s.hypot(c) / n).clamp(1e-12, 1.0);
    (s.atan2(c).to_degrees(), (-2.0 * r.ln()).sqrt().to_degrees())
}

fn main() -> Result<()> {
    let st = survey_test::survey_test(
        "field_dir_diag FORMAT OUT.csv --survey LOG.. --test LOG.. [--config FILE] \
         [--calibration LOG..]",
    )?;
    let segment_wise = std::env::var("FIELD_DIR_ROT").is_ok_and(|v| v == "segment");
    let mut pdr_cfg = st.config.navigator.pdr.clone();
    pdr_cfg.mag_bias_ut = [0.0; 3];
    let mut tracks: Vec<Vec<SurveyPoint>> = Vec::new();
    for path in &st.survey {
        let Some(walk) = load_calibrated(path, st.format, &st.opts, &st.calibrations) else {
            continue;
        };
        let d = directions(&walk, &pdr_cfg, &st.config.survey, segment_wise)?;
        tracks.push(
            d.iter()
                .map(|s| SurveyPoint {
                    x_m: s.pos_m[0],
                    y_m: s.pos_m[1],
                    value_ut: [s.b_h_ut[0] as f32, s.b_h_ut[1] as f32],
                })
                .collect(),
        );
    }
    let mut grid: GridConfig = st.config.grid.clone();
    grid.track_offsets.enabled = false;
    let (map, _) = build_map(&tracks, &grid)?;
    println!(
        "direction map from {} survey walks ({} samples), rotation {}",
        tracks.len(),
        tracks.iter().map(Vec::len).sum::<usize>(),
        if segment_wise {
            "per segment"
        } else {
            "interpolated"
        }
    );
    let mut csv = std::io::BufWriter::new(std::fs::File::create(&st.out)?);
    writeln!(
        csv,
        "walk,t_s,x_m,y_m,b_e_ut,b_n_ut,map_b_ut,map_rate_deg_m,d_deg,ins_err_deg,heading_deg"
    )?;
    // Per sample: (|d|, |b_map|, rate deg/m, walk, d)
    let mut rows: Vec<(f64, f64, f64, usize, f64)> = Vec::new();
    // 1 s means: (|d|, |b_map|)
    let mut means: Vec<(f64, f64)> = Vec::new();
    // INS heading error by time since the first sample: (t, |err|)
    let mut ins_err: Vec<(f64, f64)> = Vec::new();
    // Closed-loop heading error: (time since the last accepted fix, |err| deg)
    let mut cl_err: Vec<(f64, f64)> = Vec::new();
    // 1 Hz: (|d| at the closed-loop position, |d| at the truth, position error m)
    let mut at_cl: Vec<(f64, f64, f64)> = Vec::new();
    let nav_map = st.map.nav_map(&st.config);
    let mut fh_counts = (0, 0);
    let mut names = Vec::new();
    let (mut samples, mut covered) = (0usize, 0usize);
    for path in &st.test {
        let Some(walk) = load_calibrated(path, st.format, &st.opts, &st.calibrations) else {
            continue;
        };
        let d = directions(&walk, &pdr_cfg, &st.config.survey, segment_wise)?;
        let w = names.len();
        names.push(walk.name.clone());
        let t0 = d.first().map_or(0.0, |s| s.t_s);
        let (cl, fixes, counts) = closed_loop_headings(&walk, &st.config, &nav_map)?;
        fh_counts.0 += counts.0;
        fh_counts.1 += counts.1;
        let mut chunk: Option<(f64, [f64; 4])> = None;
        let mut last_err_t = f64::NEG_INFINITY;
        for s in &d {
            samples += 1;
            if s.t_s - last_err_t >= 1.0 {
                last_err_t = s.t_s;
                ins_err.push((s.t_s - t0, wrap_angle(s.heading_err_rad).abs().to_degrees()));
                let i = cl.partition_point(|c| c.0 < s.t_s);
                if let Some(&(tc, hc, pc)) = cl.get(i) {
                    if tc - s.t_s < 0.05 {
                        // The truth-corrected vector against the map at the closed
                        // loop's position (where the navigator looks it up) and at the
                        // truth.
                        if let (Some(a), Some(b)) = (map_dir(&map, pc), map_dir(&map, s.pos_m)) {
                            let meas = s.b_h_ut[1].atan2(s.b_h_ut[0]);
                            at_cl.push((
                                wrap_angle(meas - a.0).abs().to_degrees(),
                                wrap_angle(meas - b.0).abs().to_degrees(),
                                (pc[0] - s.pos_m[0]).hypot(pc[1] - s.pos_m[1]),
                            ));
                        }
                        let k = fixes.partition_point(|&f| f <= s.t_s);
                        let since = k
                            .checked_sub(1)
                            .map_or(s.t_s - cl[0].0, |k| s.t_s - fixes[k]);
                        cl_err.push((since, wrap_angle(hc - s.heading_rad).abs().to_degrees()));
                    }
                }
            }
            let Some((theta, b_map, rate)) = map_dir(&map, s.pos_m) else {
                continue;
            };
            covered += 1;
            let dd = wrap_angle(s.b_h_ut[1].atan2(s.b_h_ut[0]) - theta);
            rows.push((dd.abs().to_degrees(), b_map, rate.to_degrees(), w, dd));
            writeln!(
                csv,
                "{},{:.3},{:.2},{:.2},{:.2},{:.2},{:.2},{:.1},{:.2},{:.2},{:.1}",
                walk.name,
                s.t_s,
                s.pos_m[0],
                s.pos_m[1],
                s.b_h_ut[0],
                s.b_h_ut[1],
                b_map,
                rate.to_degrees(),
                dd.to_degrees(),
                s.heading_err_rad.to_degrees(),
                s.heading_rad.to_degrees()
            )?;
            // The map vector at the sample, to sum over the second.
            let m = [b_map * theta.cos(), b_map * theta.sin()];
            let c = chunk.get_or_insert((s.t_s, [0.0; 4]));
            if s.t_s - c.0 >= 1.0 {
                let [ve, vn, me, mn] = c.1;
                let dd1 = wrap_angle(vn.atan2(ve) - mn.atan2(me));
                means.push((dd1.abs().to_degrees(), me.hypot(mn)));
                *c = (s.t_s, [0.0; 4]);
            }
            c.1[0] += s.b_h_ut[0];
            c.1[1] += s.b_h_ut[1];
            c.1[2] += m[0];
            c.1[3] += m[1];
        }
    }
    println!(
        "{} test walks, {samples} samples, {covered} on the direction map ({:.0} %)",
        names.len(),
        100.0 * covered as f64 / samples.max(1) as f64
    );
    println!("|d| deg, median / p75 / p90:");
    println!(
        "  all covered:            {}",
        q3(rows.iter().map(|r| r.0).collect())
    );
    for lo in [10.0, 20.0, 30.0] {
        println!(
            "  map |b_h| >= {lo:2.0} µT:      {}",
            q3(rows.iter().filter(|r| r.1 >= lo).map(|r| r.0).collect())
        );
    }
    for hi in [10.0, 30.0] {
        println!(
            "  |b_h| >= 10, rate < {hi:2.0}°/m: {}",
            q3(rows
                .iter()
                .filter(|r| r.1 >= 10.0 && r.2 < hi)
                .map(|r| r.0)
                .collect())
        );
    }
    // 1 s chunk means: strength is a sum over ~50 samples; compare with the median.
    let med_sum = {
        let mut v: Vec<f64> = means.iter().map(|m| m.1).collect();
        pct(&mut v, 0.5)
    };
    println!(
        "  1 s means, all:         {}",
        q3(means.iter().map(|m| m.0).collect())
    );
    println!(
        "  1 s means, strongest half: {}",
        q3(means
            .iter()
            .filter(|m| m.1 >= med_sum)
            .map(|m| m.0)
            .collect())
    );
    println!("INS heading error |e| deg by time since the first placed sample (1 Hz):");
    for (lo, hi) in [
        (0.0, 10.0),
        (10.0, 20.0),
        (20.0, 30.0),
        (30.0, 60.0),
        (60.0, 120.0),
        (120.0, f64::INFINITY),
    ] {
        println!(
            "  {lo:4.0}-{hi:<4.0} s:  {}",
            q3(ins_err
                .iter()
                .filter(|e| e.0 >= lo && e.0 < hi)
                .map(|e| e.1)
                .collect())
        );
    }
    println!(
        "closed-loop (MM/INS) heading error |e| deg by time since its last accepted fix \
         (or its start), 1 Hz:"
    );
    for (lo, hi) in [
        (0.0, 10.0),
        (10.0, 20.0),
        (20.0, 30.0),
        (30.0, 60.0),
        (60.0, f64::INFINITY),
    ] {
        println!(
            "  {lo:4.0}-{hi:<4.0} s:  {}",
            q3(cl_err
                .iter()
                .filter(|e| e.0 >= lo && e.0 < hi)
                .map(|e| e.1)
                .collect())
        );
    }
    println!(
        "  all:          {}",
        q3(cl_err.iter().map(|e| e.1).collect())
    );
    println!("|d| deg at the closed loop's position / at the truth, 1 Hz, both on the map:");
    for (lo, hi) in [(0.0, 1.0), (1.0, 2.0), (2.0, 4.0), (4.0, f64::INFINITY)] {
        let sel: Vec<&(f64, f64, f64)> = at_cl.iter().filter(|r| r.2 >= lo && r.2 < hi).collect();
        println!(
            "  position error {lo:.0}-{hi:.0} m: {}  |  {}",
            q3(sel.iter().map(|r| r.0).collect()),
            q3(sel.iter().map(|r| r.1).collect())
        );
    }
    println!(
        "  all:            {}  |  {}",
        q3(at_cl.iter().map(|r| r.0).collect()),
        q3(at_cl.iter().map(|r| r.1).collect())
    );
    println!(
        "  (field_heading observations applied / gated out: {} / {})",
        fh_counts.0, fh_counts.1
    );
    println!("per walk (map |b_h| >= 10 µT): mean d / SD deg, n, median |d|");
    let mut walk_means = Vec::new();
    for (w, name) in names.iter().enumerate() {
        let sel: Vec<&(f64, f64, f64, usize, f64)> =
            rows.iter().filter(|r| r.3 == w && r.1 >= 10.0).collect();
        if sel.is_empty() {
            println!("  {name}: no covered samples");
            continue;
        }
        let d: Vec<f64> = sel.iter().map(|r| r.4).collect();
        let (m, sd) = circ(&d);
        walk_means.push(m);
        println!(
            "  {name}: {m:6.1} / {sd:5.1}, n {}, median |d| {:.1}",
            d.len(),
            pct(&mut sel.iter().map(|r| r.0).collect(), 0.5)
        );
    }
    let abs_means: Vec<f64> = walk_means.iter().map(|m| m.abs()).collect();
    println!(
        "per-walk |mean d| deg, median / p75 / p90: {}",
        q3(abs_means)
    );
    csv.flush()?;
    Ok(())
}

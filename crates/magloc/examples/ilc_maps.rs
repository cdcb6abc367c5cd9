//! ILC map quality: how well a map built from the survey walks agrees with the held-out
//! test walks at their true positions (docs/results.md, `## ILC map quality`).
//!
//! ```text
//! cargo run --release -p magloc --example ilc_maps
//! ```
//!
//! For each ILC site-1 floor (split of `shared/docs/evaluation.md`: files sorted by name,
//! every 5th from index 4 is a test walk) every walk is turned into map samples by
//! `fusion::survey::survey_points` (features from the PDR attitude, eq. 10, positions
//! interpolated between the walk's own waypoints), exactly as `magloc eval` builds its
//! survey map. The samples of each walk are cached under `ILC_CACHE` (default
//! `/tmp/ilc_maps_cache`), keyed by the PDR and survey settings. For every gridding
//! variant the map of the survey walks is built and the test walks, cut into the
//! navigator's 7 m windows every 1 m (`mm_gn::Sequence`), are compared with it at their
//! truth placement, per channel `m_h`, `m_v` and for the total intensity
//! `|m| = hypot(m_h, m_v)` (attitude-free; its map is gridded from the same samples).
//!
//! Environment:
//! - `MAGLOC_SHARED_DATA` (default `../shared/data` of the workspace);
//! - `ILC_FLOORS` (default `F1,F2`; `ipin-rep4` adds the IPIN 2023 floor-0 split of
//!   repetitions 1-3 / 4 for comparison);
//! - `ILC_CONFIG`: a `PipelineConfig` file (TOML or JSON) for the PDR, the survey
//!   interpolation and the base grid;
//! - `ILC_GRIDS`: a JSON object `{"label": {partial GridConfig}, ...}` of gridding
//!   variants (default: the config's grid, and the same with `track_offsets` on);
//! - `ILC_MARK_SHIFT_S`: add this many seconds to every waypoint time (a check of the
//!   waypoints' timing; default 0);
//! - `ILC_MAG`: `android` (default: `TYPE_MAGNETIC_FIELD` as calibrated by the phone,
//!   walk by walk) or `median` (the raw field minus one hard-iron bias for all walks of
//!   the floor, the median of the phone's estimates over the survey walks);
//! - `ILC_PLACEMENT=shape`: place the samples along the PDR track's shape between marks
//!   instead of `survey_points`' straight lines (a prototype, see `shape_points`);
//! - `ILC_OFFSETS_OUT`: a file to write every survey walk's estimated offsets (and the
//!   phone's own hard-iron estimate) to (CSV);
//! - `ILC_PAIRS=1`: also the repeatability without gridding: pairs of samples at most
//!   0.3 / 1 m apart (same walk on a later pass / other walks, by direction of travel) and
//!   pairs of visits of identical waypoint coordinates;
//! - `ILC_SHIFT_SEARCH=1`: a brute-force translation search of the |m| windows on the
//!   |m| map, against windows placed at another window's place (chance);
//! - `ILC_EVAL_ON=survey`: compare the survey walks themselves (in-sample; a check of the
//!   gridding, not of repeatability).
//!
//! Printed per floor and variant (p10 / p50 / p90 over the windows with at least 10
//! covered points): `|offset|`, the window's mean residual; `resid`, the RMS residual
//! about that mean; `std`, the window profile's own standard deviation; `r`, the
//! correlation of the window's profile with the map's along it; `R2`, `1 - SSR/SST` with
//! the offset removed; and, for `[m_h, m_v]` pooled as the matcher computes it, the
//! explained fraction without an offset (`expl`).

use std::collections::hash_map::DefaultHasher;
use std::hash::{Hash, Hasher};
use std::io::Write as _;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use fusion::survey::survey_points;
use mag_map::{build_map, GridConfig, MagMap, SurveyPoint};
use magloc::dataset::{load_walk, MagCalibrations};
use magloc::pipeline::PipelineConfig;
use mm_gn::Sequence;
use sensor_log::{Format, Log, MagChoice, ReadOptions};
use serde::{Deserialize, Serialize};

#[derive(Serialize, Deserialize)]
struct WalkPoints {
    name: String,
    test: bool,
    points: Vec<SurveyPoint>,
    /// The phone's hard-iron estimate (ILC `TYPE_MAGNETIC_FIELD_UNCALIBRATED`), µT.
    android_bias_ut: Option<[f64; 3]>,
    /// The field at each waypoint instant.
    visits: Vec<Visit>,
    /// Length (m) and duration (s) of every mark-to-mark segment.
    segments: Vec<[f64; 2]>,
}

/// |m| at a waypoint: mean over ±0.5 s of the waypoint's time, and the direction of
/// travel (towards the next waypoint at least 1 m away, else from the previous one).
#[derive(Clone, Copy, Serialize, Deserialize)]
struct Visit {
    x_m: f64,
    y_m: f64,
    norm_ut: f64,
    dir_rad: f64,
}

fn visits_of(walk: &magloc::dataset::Walk) -> Vec<Visit> {
    let marks = &walk.marks;
    let mut out = Vec::new();
    for (i, m) in marks.iter().enumerate() {
        let away = |j: usize| {
            let (dx, dy) = (marks[j].x_m - m.x_m, marks[j].y_m - m.y_m);
            (dx.hypot(dy) > 1.0).then_some((dx, dy))
        };
        let dir = (i + 1..marks.len())
            .find_map(away)
            .map(|(dx, dy)| dy.atan2(dx))
            .or_else(|| (0..i).rev().find_map(away).map(|(dx, dy)| (-dy).atan2(-dx)));
        let Some(dir_rad) = dir else { continue };
        let a = walk.mag.partition_point(|s| s.t_s < m.t_s - 0.5);
        let b = walk.mag.partition_point(|s| s.t_s <= m.t_s + 0.5);
        if b < a + 10 {
            continue;
        }
        let norm_ut = walk.mag[a..b]
            .iter()
            .map(|s| s.field_ut.iter().map(|v| v * v).sum::<f64>().sqrt())
            .sum::<f64>()
            / (b - a) as f64;
        out.push(Visit {
            x_m: m.x_m,
            y_m: m.y_m,
            norm_ut,
            dir_rad,
        });
    }
    out
}

/// Pairs of waypoint visits at identical coordinates, by walk (same / other) and by the
/// difference of their directions: count, median and p90 of the |m| difference, µT.
fn waypoint_pairs(walks: &[WalkPoints], floor: &str) -> Vec<String> {
    let mut by_place: std::collections::BTreeMap<(i64, i64), Vec<(usize, Visit)>> =
        Default::default();
    for (t, w) in walks.iter().enumerate() {
        for v in &w.visits {
            let key = ((v.x_m * 1e3).round() as i64, (v.y_m * 1e3).round() as i64);
            by_place.entry(key).or_default().push((t, *v));
        }
    }
    let mut bins: std::collections::BTreeMap<(&str, &str), Vec<f64>> = Default::default();
    for vs in by_place.values() {
        for (i, (ta, a)) in vs.iter().enumerate() {
            for (tb, b) in &vs[i + 1..] {
                let dd = ((a.dir_rad - b.dir_rad + std::f64::consts::PI)
                    .rem_euclid(std::f64::consts::TAU)
                    - std::f64::consts::PI)
                    .abs()
                    .to_degrees();
                let walk = if ta == tb { "same walk" } else { "other walks" };
                let dir = match dd {
                    d if d < 45.0 => "same direction (< 45°)",
                    d if d > 135.0 => "opposite (> 135°)",
                    _ => "crossing",
                };
                bins.entry((walk, dir))
                    .or_default()
                    .push((a.norm_ut - b.norm_ut).abs());
            }
        }
    }
    bins.into_iter()
        .map(|((walk, dir), mut v)| {
            v.sort_by(f64::total_cmp);
            let q = |p: f64| v[((p * (v.len() - 1) as f64).round() as usize).min(v.len() - 1)];
            format!(
                "| waypoint visits, {walk}, {dir} | {floor} | |m| | pairs {} | median {:.1} | p90 {:.1} | | |",
                v.len(),
                q(0.5),
                q(0.9)
            )
        })
        .collect()
}

fn data_dir() -> PathBuf {
    std::env::var_os("MAGLOC_SHARED_DATA").map_or_else(
        || Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data"),
        PathBuf::from,
    )
}

fn sorted_txt(dir: &Path) -> Result<Vec<PathBuf>> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(dir)
        .with_context(|| format!("{}", dir.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|e| e == "txt"))
        .collect();
    v.sort();
    Ok(v)
}

/// Map samples of every walk of a floor, from the cache or computed.
fn floor_points(floor: &str, config: &PipelineConfig) -> Result<Vec<WalkPoints>> {
    let shift_s: f64 = match std::env::var("ILC_MARK_SHIFT_S") {
        Ok(s) => s.parse().context("ILC_MARK_SHIFT_S: seconds")?,
        Err(_) => 0.0,
    };
    let mag_mode = std::env::var("ILC_MAG").unwrap_or_else(|_| "android".into());
    let placement = std::env::var("ILC_PLACEMENT").unwrap_or_else(|_| "survey".into());
    let mut h = DefaultHasher::new();
    serde_json::to_string(&(
        &config.navigator.pdr,
        &config.survey,
        shift_s,
        &mag_mode,
        &placement,
        3,
    ))?
    .hash(&mut h);
    let cache_dir = std::env::var_os("ILC_CACHE")
        .map_or_else(|| PathBuf::from("/tmp/ilc_maps_cache"), PathBuf::from);
    std::fs::create_dir_all(&cache_dir)?;
    let cache = cache_dir.join(format!("{floor}-{:016x}.json", h.finish()));
    if let Ok(text) = std::fs::read_to_string(&cache) {
        return Ok(serde_json::from_str(&text)?);
    }
    // "ipin-rep4": the IPIN 2023 floor-0 split reps 1-3 survey / rep 4 test, for
    // comparison with a set on which matching works.
    let ipin = floor == "ipin-rep4";
    let (files, format) = if ipin {
        (
            sorted_txt(&data_dir().join("ipin2023-floor0"))?,
            Format::Gsd,
        )
    } else {
        let dir = data_dir()
            .join("ilc-site1")
            .join(floor)
            .join("path_data_files");
        (sorted_txt(&dir)?, Format::Ilc)
    };
    let is_test = |i: usize, p: &Path| {
        if ipin {
            p.to_string_lossy().contains("repetition04")
        } else {
            i % 5 == 4
        }
    };
    let mut opts = ReadOptions::default();
    if ipin {
        let first = files.first().context("no IPIN logs")?;
        opts.geo_reference = sensor_log::GeoReference::from_first_posi(first)?;
    }
    let calibrations = MagCalibrations::default();
    // Android's hard-iron estimate of every walk (constant within a walk on these
    // sets), and their median over the survey walks.
    let android_bias: Vec<Option<[f64; 3]>> = files
        .iter()
        .map(|p| {
            let o = ReadOptions {
                ilc_mag: MagChoice::Both,
                ..ReadOptions::default()
            };
            if ipin {
                return None;
            }
            Log::open(p, Format::Ilc, o)
                .ok()
                .and_then(|l| l.mag_uncalibrated.first().map(|s| s.bias_ut))
        })
        .collect();
    let mut median_bias = [0.0; 3];
    for (c, m) in median_bias.iter_mut().enumerate() {
        let mut v: Vec<f64> = android_bias
            .iter()
            .enumerate()
            .filter(|(i, _)| i % 5 != 4)
            .filter_map(|(_, b)| b.map(|b| b[c]))
            .collect();
        v.sort_by(f64::total_cmp);
        *m = v.get(v.len() / 2).copied().unwrap_or(0.0);
    }
    eprintln!("{floor}: median Android bias of the survey walks {median_bias:.1?} µT");
    let mut out = Vec::new();
    for (i, path) in files.iter().enumerate() {
        let mut walk = match load_walk(path, format, &opts) {
            Ok(w) => w,
            Err(e) => {
                eprintln!("{floor}: {e:#}");
                continue;
            }
        };
        let (bias, _) = calibrations.bias_for(&walk);
        walk.remove_mag_bias(bias);
        for m in &mut walk.marks {
            m.t_s += shift_s;
        }
        // ILC_MAG=median: replace the walk's own Android calibration by the median one.
        if let (true, Some(b)) = (mag_mode == "median", android_bias[i]) {
            let d = [
                b[0] - median_bias[0],
                b[1] - median_bias[1],
                b[2] - median_bias[2],
            ];
            walk.remove_mag_bias([-d[0], -d[1], -d[2]]);
        }
        let mut pdr = config.navigator.pdr.clone();
        pdr.mag_bias_ut = [0.0; 3];
        let placed = if placement == "shape" {
            shape_points(&walk, &pdr)?
        } else {
            survey_points(&walk.imu, &walk.mag, &walk.marks, &pdr, &config.survey)?
                .map(|(p, _)| p)
                .map_err(|e| e.to_string())
        };
        match placed {
            Ok(points) => out.push(WalkPoints {
                android_bias_ut: android_bias[i],
                visits: visits_of(&walk),
                segments: walk
                    .marks
                    .windows(2)
                    .map(|w| {
                        let l = (w[1].x_m - w[0].x_m).hypot(w[1].y_m - w[0].y_m);
                        [l, w[1].t_s - w[0].t_s]
                    })
                    .collect(),
                name: walk.name.clone(),
                test: is_test(i, path),
                points,
            }),
            Err(skip) => eprintln!("{floor}: {} skipped: {skip}", walk.name),
        }
    }
    std::fs::write(&cache, serde_json::to_string(&out)?)?;
    Ok(out)
}

/// Placement following the PDR track's *shape* between marks (`ILC_PLACEMENT=shape`): the
/// PDR positions of each mark-to-mark segment mapped onto the segment by the similarity
/// transform that takes the PDR positions at the two mark instants onto the two marks
/// (rotation and scale about them; a curved or wandering walk stays curved). Segments
/// between marks at the same place keep the samples there; a segment whose PDR chord is
/// under 0.3 m or whose scale is outside [0.5, 2] falls back to time interpolation;
/// faster than 3 m/s is dropped. A prototype for `fusion::survey`.
fn shape_points(
    walk: &magloc::dataset::Walk,
    pdr_cfg: &ins_pdr::PdrConfig,
) -> Result<Result<Vec<SurveyPoint>, String>> {
    let marks = &walk.marks;
    if marks.len() < 2 {
        return Ok(Err(format!("{} marks", marks.len())));
    }
    let first = marks[0];
    let heading = marks
        .iter()
        .find(|m| (m.x_m - first.x_m).hypot(m.y_m - first.y_m) > 0.5)
        .map_or(0.0, |m| (m.y_m - first.y_m).atan2(m.x_m - first.x_m));
    let init = ins_pdr::PdrInit {
        pos_n_m: [first.x_m, first.y_m, 0.0],
        heading_rad: heading,
        roll_pitch_rad: None,
    };
    let mut pdr = ins_pdr::Pdr::new(pdr_cfg.clone(), init)?;
    // (t, PDR position, feature) at every magnetometer sample.
    let mut samples: Vec<(f64, [f64; 2], [f32; 2])> = Vec::new();
    for input in fusion::merge_inputs(&walk.imu, &walk.mag) {
        match input {
            fusion::NavInput::Imu(s) => {
                pdr.push_imu(&s)?;
            }
            fusion::NavInput::Mag(m) => {
                if let Some(o) = pdr.push_mag(&m)? {
                    if o.feature_ut.iter().all(|v| v.is_finite()) {
                        samples.push((
                            o.t_s,
                            [o.pos_n_m[0], o.pos_n_m[1]],
                            [o.feature_ut[0] as f32, o.feature_ut[1] as f32],
                        ));
                    }
                }
            }
        }
    }
    if samples.is_empty() {
        return Ok(Err("no attitude".into()));
    }
    let pos_at = |t: f64| -> [f64; 2] {
        let i = samples.partition_point(|s| s.0 <= t);
        match (i.checked_sub(1).map(|k| samples[k]), samples.get(i)) {
            (Some(a), Some(b)) if b.0 > a.0 => {
                let u = (t - a.0) / (b.0 - a.0);
                [
                    a.1[0] + u * (b.1[0] - a.1[0]),
                    a.1[1] + u * (b.1[1] - a.1[1]),
                ]
            }
            (Some(a), _) => a.1,
            (None, Some(b)) => b.1,
            (None, None) => [0.0; 2],
        }
    };
    let mut out = Vec::new();
    for w in marks.windows(2) {
        let (a, b) = (w[0], w[1]);
        let dt = b.t_s - a.t_s;
        if !(dt > 0.0) {
            continue;
        }
        let lo = samples.partition_point(|s| s.0 < a.t_s);
        let hi = samples.partition_point(|s| s.0 <= b.t_s);
        let seg = &samples[lo..hi];
        let chord = (b.x_m - a.x_m).hypot(b.y_m - a.y_m);
        if chord < 0.3 {
            out.extend(seg.iter().map(|s| SurveyPoint {
                x_m: a.x_m,
                y_m: a.y_m,
                value_ut: s.2,
            }));
            continue;
        }
        if chord / dt > 3.0 {
            continue;
        }
        let (pa, pb) = (pos_at(a.t_s), pos_at(b.t_s));
        // Complex numbers: z -> A + (z - Pa) * (B - A) / (Pb - Pa).
        let (dpx, dpy) = (pb[0] - pa[0], pb[1] - pa[1]);
        let d2 = dpx * dpx + dpy * dpy;
        let (bx, by) = (b.x_m - a.x_m, b.y_m - a.y_m);
        let scale = chord / d2.sqrt();
        let shaped = d2.sqrt() >= 0.3 && (0.5..=2.0).contains(&scale);
        let (kr, ki) = ((bx * dpx + by * dpy) / d2, (by * dpx - bx * dpy) / d2);
        for s in seg {
            let (x_m, y_m) = if shaped {
                let (zx, zy) = (s.1[0] - pa[0], s.1[1] - pa[1]);
                (a.x_m + kr * zx - ki * zy, a.y_m + ki * zx + kr * zy)
            } else {
                let u = (s.0 - a.t_s) / dt;
                (a.x_m + u * bx, a.y_m + u * by)
            };
            out.push(SurveyPoint {
                x_m,
                y_m,
                value_ut: s.2,
            });
        }
    }
    Ok(Ok(out))
}

/// A window's truth-placed positions and features.
struct Window {
    points_m: Vec<[f64; 2]>,
    features_ut: Vec<[f64; 2]>,
}

fn windows_of(walks: &[&WalkPoints], config: &PipelineConfig) -> Result<Vec<Window>> {
    let mut windows = Vec::new();
    for w in walks {
        let mut seq = Sequence::new(config.navigator.sequence)?;
        let mut prev: Option<[f64; 2]> = None;
        for (k, p) in w.points.iter().enumerate() {
            let pos = [p.x_m, p.y_m];
            if prev.is_some_and(|q| (q[0] - pos[0]).hypot(q[1] - pos[1]) > 1.0) {
                seq.clear();
            }
            prev = Some(pos);
            let f = [f64::from(p.value_ut[0]), f64::from(p.value_ut[1])];
            if seq.push(k as f64 * 0.01, pos, f)? {
                windows.push(Window {
                    points_m: seq.iter().map(|q| q.position_m).collect(),
                    features_ut: seq.iter().map(|q| q.feature_ut).collect(),
                });
            }
        }
    }
    Ok(windows)
}

fn norm_tracks(tracks: &[Vec<SurveyPoint>]) -> Vec<Vec<SurveyPoint>> {
    tracks
        .iter()
        .map(|t| {
            t.iter()
                .map(|p| SurveyPoint {
                    value_ut: [p.value_ut[0].hypot(p.value_ut[1]), 0.0],
                    ..*p
                })
                .collect()
        })
        .collect()
}

fn q3(mut v: Vec<f64>) -> String {
    v.retain(|x| x.is_finite());
    if v.is_empty() {
        return "-".into();
    }
    v.sort_by(f64::total_cmp);
    let q = |p: f64| v[((p * (v.len() - 1) as f64).round() as usize).min(v.len() - 1)];
    format!("{:.2} / {:.2} / {:.2}", q(0.1), q(0.5), q(0.9))
}

/// Statistics of one channel over the windows.
#[derive(Default)]
struct Chan {
    offset: Vec<f64>,
    resid: Vec<f64>,
    std: Vec<f64>,
    r: Vec<f64>,
    r2: Vec<f64>,
}

impl Chan {
    fn push(&mut self, f: &[f64], m: &[f64]) {
        let n = f.len() as f64;
        let mf = f.iter().sum::<f64>() / n;
        let mm = m.iter().sum::<f64>() / n;
        let (mut sff, mut smm, mut sfm, mut srr) = (0.0, 0.0, 0.0, 0.0);
        let off = mf - mm;
        for (a, b) in f.iter().zip(m) {
            let (da, db) = (a - mf, b - mm);
            sff += da * da;
            smm += db * db;
            sfm += da * db;
            srr += (a - b - off).powi(2);
        }
        self.offset.push(off.abs());
        self.resid.push((srr / n).sqrt());
        self.std.push((sff / n).sqrt());
        self.r.push(sfm / (sff * smm).sqrt());
        self.r2.push(1.0 - srr / sff);
    }
    fn row(&self, label: &str, floor: &str, chan: &str) -> String {
        format!(
            "| {label} | {floor} | {chan} | {} | {} | {} | {} | {} |",
            q3(self.offset.clone()),
            q3(self.resid.clone()),
            q3(self.std.clone()),
            q3(self.r.clone()),
            q3(self.r2.clone()),
        )
    }
}

/// Compares the windows with the `[m_h, m_v]` map and the `|m|` map.
fn compare(windows: &[Window], map: &MagMap, norm_map: &MagMap) -> ([Chan; 3], Vec<f64>, usize) {
    let mut chans: [Chan; 3] = Default::default();
    let mut expl = Vec::new();
    let mut used = 0;
    let (mut f0, mut f1, mut fn_, mut m0, mut m1, mut mn) =
        (vec![], vec![], vec![], vec![], vec![], vec![]);
    for w in windows {
        for v in [&mut f0, &mut f1, &mut fn_, &mut m0, &mut m1, &mut mn] {
            v.clear();
        }
        for (p, f) in w.points_m.iter().zip(&w.features_ut) {
            let (Some(s), Some(sn)) = (map.sample(p[0], p[1]), norm_map.sample(p[0], p[1])) else {
                continue;
            };
            f0.push(f[0]);
            f1.push(f[1]);
            fn_.push(f[0].hypot(f[1]));
            m0.push(f64::from(s.value[0]));
            m1.push(f64::from(s.value[1]));
            mn.push(f64::from(sn.value[0]));
        }
        if f0.len() < 10 {
            continue;
        }
        used += 1;
        chans[0].push(&f0, &m0);
        chans[1].push(&f1, &m1);
        chans[2].push(&fn_, &mn);
        // The matcher's explained fraction: both channels pooled, no offset.
        let n = f0.len() as f64;
        let (mut s2, mut ssr) = (0.0, 0.0);
        for k in 0..f0.len() {
            s2 += f0[k] * f0[k] + f1[k] * f1[k];
            ssr += (f0[k] - m0[k]).powi(2) + (f1[k] - m1[k]).powi(2);
        }
        let m_sum0: f64 = f0.iter().sum();
        let m_sum1: f64 = f1.iter().sum();
        let sst = s2 - (m_sum0 * m_sum0 + m_sum1 * m_sum1) / n;
        expl.push(1.0 - ssr / sst);
    }
    (chans, expl, used)
}

/// Survey samples hashed by 0.25 m cells, for nearest-neighbour look-ups.
struct Nn {
    cells: NnCells,
}

/// Cell -> (track, position, |m|).
type NnCells = std::collections::HashMap<(i64, i64), Vec<(usize, [f64; 2], f64)>>;

const NN_CELL_M: f64 = 0.25;

impl Nn {
    fn new(tracks: &[Vec<SurveyPoint>]) -> Self {
        let mut cells = NnCells::new();
        for (t, tr) in tracks.iter().enumerate() {
            for p in tr.iter().step_by(5) {
                let key = (
                    (p.x_m / NN_CELL_M).floor() as i64,
                    (p.y_m / NN_CELL_M).floor() as i64,
                );
                cells.entry(key).or_default().push((
                    t,
                    [p.x_m, p.y_m],
                    f64::from(p.value_ut[0].hypot(p.value_ut[1])),
                ));
            }
        }
        Self { cells }
    }
    /// |m| of the nearest survey sample within `r_m`, and its distance.
    fn nearest(&self, q: [f64; 2], r_m: f64) -> Option<(f64, f64)> {
        let k = (r_m / NN_CELL_M).ceil() as i64;
        let (ci, cj) = (
            (q[0] / NN_CELL_M).floor() as i64,
            (q[1] / NN_CELL_M).floor() as i64,
        );
        let mut best: Option<(f64, f64)> = None;
        for i in ci - k..=ci + k {
            for j in cj - k..=cj + k {
                for (_, p, v) in self.cells.get(&(i, j)).into_iter().flatten() {
                    let d = (p[0] - q[0]).hypot(p[1] - q[1]);
                    if d <= r_m && best.is_none_or(|b| d < b.1) {
                        best = Some((*v, d));
                    }
                }
            }
        }
        best
    }
}

/// Per window: correlation of the test walk's |m| with the nearest survey sample's,
/// over the points whose nearest survey sample is within `r_m`.
fn nn_correlation(windows: &[Window], nn: &Nn, r_m: f64) -> (Vec<f64>, Vec<f64>) {
    let (mut rs, mut dists) = (Vec::new(), Vec::new());
    for w in windows {
        let (mut f, mut g) = (Vec::new(), Vec::new());
        for (p, x) in w.points_m.iter().zip(&w.features_ut) {
            if let Some((v, d)) = nn.nearest(*p, r_m) {
                f.push(x[0].hypot(x[1]));
                g.push(v);
                dists.push(d);
            }
        }
        if f.len() < 20 {
            continue;
        }
        let mut c = Chan::default();
        c.push(&f, &g);
        rs.push(c.r[0]);
    }
    (rs, dists)
}

/// Brute-force translation search of each window's |m| profile on the |m| map over
/// ±`half_m` (0.2 m steps, at least 80 % of the points covered): the best correlation,
/// its shift, and the correlation at zero shift. With `null`, every window's features
/// are placed at the positions of the window half the list away (a place it was not
/// measured at): what the search finds by chance.
fn shift_search(
    windows: &[Window],
    norm_map: &MagMap,
    half_m: f64,
    null: bool,
) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let (mut best_r, mut best_d, mut zero_r) = (Vec::new(), Vec::new(), Vec::new());
    let steps = (half_m / 0.2).round() as i64;
    let n_w = windows.len();
    for (wi, w) in windows.iter().enumerate().step_by(3) {
        let pos = if null {
            &windows[(wi + n_w / 2) % n_w].points_m
        } else {
            &w.points_m
        };
        let f: Vec<f64> = w.features_ut.iter().map(|x| x[0].hypot(x[1])).collect();
        let n = f.len().min(pos.len());
        let mut best = (f64::NEG_INFINITY, 0.0);
        let (mut ff, mut gg) = (Vec::with_capacity(n), Vec::with_capacity(n));
        for i in -steps..=steps {
            for j in -steps..=steps {
                let (dx, dy) = (i as f64 * 0.2, j as f64 * 0.2);
                ff.clear();
                gg.clear();
                for k in 0..n {
                    if let Some(s) = norm_map.sample(pos[k][0] + dx, pos[k][1] + dy) {
                        ff.push(f[k]);
                        gg.push(f64::from(s.value[0]));
                    }
                }
                if (ff.len() as f64) < 0.8 * n as f64 {
                    continue;
                }
                let mut c = Chan::default();
                c.push(&ff, &gg);
                let r = c.r[0];
                if i == 0 && j == 0 {
                    zero_r.push(r);
                }
                if r > best.0 {
                    best = (r, dx.hypot(dy));
                }
            }
        }
        if best.0.is_finite() {
            best_r.push(best.0);
            best_d.push(best.1);
        }
    }
    (best_r, best_d, zero_r)
}

/// Direction of travel at sample `k` (from the samples 10 before to 10 after), rad.
fn direction(points: &[SurveyPoint], k: usize) -> Option<f64> {
    let a = points[k.saturating_sub(10)];
    let b = points[(k + 10).min(points.len() - 1)];
    let (dx, dy) = (b.x_m - a.x_m, b.y_m - a.y_m);
    (dx.hypot(dy) > 0.2).then(|| dy.atan2(dx))
}

/// Pairs of samples at most `r_m` apart: within one walk (more than `min_gap` samples
/// apart, i.e. a later pass) and across walks, each split by the directions of travel
/// (within 45° / more than 135° apart). Returns per kind (same walk same direction, same
/// walk opposite, other walk same, other walk opposite) the pooled correlation of |m|
/// (each walk's mean removed), the RMS difference, µT, and the pair count.
fn pair_repeatability(walks: &[WalkPoints], r_m: f64, min_gap: usize) -> [(f64, f64, usize); 4] {
    let mut cells: std::collections::HashMap<(i64, i64), Vec<(usize, usize)>> =
        std::collections::HashMap::new();
    let means: Vec<f64> = walks
        .iter()
        .map(|w| {
            w.points
                .iter()
                .map(|p| f64::from(p.value_ut[0].hypot(p.value_ut[1])))
                .sum::<f64>()
                / w.points.len().max(1) as f64
        })
        .collect();
    let key = |x: f64, y: f64| ((x / r_m).floor() as i64, (y / r_m).floor() as i64);
    for (t, w) in walks.iter().enumerate() {
        for (k, p) in w.points.iter().enumerate().step_by(5) {
            cells.entry(key(p.x_m, p.y_m)).or_default().push((t, k));
        }
    }
    let val = |t: usize, k: usize| {
        let p = walks[t].points[k];
        f64::from(p.value_ut[0].hypot(p.value_ut[1])) - means[t]
    };
    let mut acc = [[0.0f64; 6]; 4]; // sa, sb, saa, sbb, sab, n
    for (t, w) in walks.iter().enumerate() {
        for (k, p) in w.points.iter().enumerate().step_by(25) {
            let Some(dir) = direction(&w.points, k) else {
                continue;
            };
            let (ci, cj) = key(p.x_m, p.y_m);
            // Nearest partner of each kind.
            let mut best: [Option<(f64, usize, usize)>; 2] = [None, None];
            for i in ci - 1..=ci + 1 {
                for j in cj - 1..=cj + 1 {
                    for &(u, l) in cells.get(&(i, j)).into_iter().flatten() {
                        let kind = if u == t {
                            if l.abs_diff(k) <= min_gap {
                                continue;
                            }
                            0
                        } else {
                            1
                        };
                        let q = walks[u].points[l];
                        let d = (q.x_m - p.x_m).hypot(q.y_m - p.y_m);
                        if d <= r_m && best[kind].is_none_or(|b| d < b.0) {
                            best[kind] = Some((d, u, l));
                        }
                    }
                }
            }
            for (kind, b) in best.iter().enumerate() {
                if let Some((_, u, l)) = *b {
                    let Some(dir2) = direction(&walks[u].points, l) else {
                        continue;
                    };
                    let dd = (dir2 - dir + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU)
                        - std::f64::consts::PI;
                    let kind = match dd.abs().to_degrees() {
                        a if a < 45.0 => 2 * kind,
                        a if a > 135.0 => 2 * kind + 1,
                        _ => continue,
                    };
                    let (a, b) = (val(t, k), val(u, l));
                    let s = &mut acc[kind];
                    s[0] += a;
                    s[1] += b;
                    s[2] += a * a;
                    s[3] += b * b;
                    s[4] += a * b;
                    s[5] += 1.0;
                }
            }
        }
    }
    acc.map(|s| {
        let n = s[5].max(1.0);
        let (ma, mb) = (s[0] / n, s[1] / n);
        let cov = s[4] / n - ma * mb;
        let va = s[2] / n - ma * ma;
        let vb = s[3] / n - mb * mb;
        let msd = (s[2] + s[3] - 2.0 * s[4]) / n;
        (cov / (va * vb).sqrt(), msd.sqrt(), s[5] as usize)
    })
}

fn grids(base: &GridConfig) -> Result<Vec<(String, GridConfig)>> {
    let base_json = serde_json::to_value(base)?;
    let variants: serde_json::Map<String, serde_json::Value> = match std::env::var("ILC_GRIDS") {
        Ok(s) => serde_json::from_str(&s).context("ILC_GRIDS: a JSON object")?,
        Err(_) => serde_json::from_str(r#"{"config grid": {}}"#)?,
    };
    let mut out = Vec::new();
    for (label, partial) in variants {
        let mut v = base_json.clone();
        if let (Some(o), Some(p)) = (v.as_object_mut(), partial.as_object()) {
            for (k, x) in p {
                o.insert(k.clone(), x.clone());
            }
        }
        out.push((
            label,
            serde_json::from_value(v).context("ILC_GRIDS: a GridConfig")?,
        ));
    }
    Ok(out)
}

fn main() -> Result<()> {
    let config = match std::env::var_os("ILC_CONFIG") {
        Some(p) => PipelineConfig::from_path(Path::new(&p))?,
        None => PipelineConfig::default(),
    };
    let floors = std::env::var("ILC_FLOORS").unwrap_or_else(|_| "F1,F2".into());
    let mut offsets_out = match std::env::var_os("ILC_OFFSETS_OUT") {
        Some(p) => {
            let mut f = std::fs::File::create(p)?;
            writeln!(
                f,
                "variant,floor,walk,offset_h_ut,offset_v_ut,heading_amp_h_ut,heading_amp_v_ut,residual_ut,android_bias_ut"
            )?;
            Some(f)
        }
        None => None,
    };
    let variants = grids(&config.grid)?;
    let mut rows = Vec::new();
    for floor in floors.split(',') {
        let t0 = std::time::Instant::now();
        let walks = floor_points(floor, &config)?;
        let survey: Vec<&WalkPoints> = walks.iter().filter(|w| !w.test).collect();
        let test: Vec<&WalkPoints> = walks.iter().filter(|w| w.test).collect();
        let tracks: Vec<Vec<SurveyPoint>> = survey.iter().map(|w| w.points.clone()).collect();
        let ntracks = norm_tracks(&tracks);
        // ILC_EVAL_ON=survey: the survey walks themselves (in-sample; a check of the
        // gridding, not of repeatability).
        let in_sample = std::env::var("ILC_EVAL_ON").is_ok_and(|v| v == "survey");
        let windows = windows_of(if in_sample { &survey } else { &test }, &config)?;
        eprintln!(
            "{floor}: {} survey, {} test walks, {} windows ({:.0} s)",
            survey.len(),
            test.len(),
            windows.len(),
            t0.elapsed().as_secs_f64()
        );
        if std::env::var("ILC_PAIRS").is_ok() {
            let seg: Vec<[f64; 2]> = walks
                .iter()
                .flat_map(|w| w.segments.iter().copied())
                .filter(|s| s[1] > 0.0)
                .collect();
            rows.push(format!(
                "| mark-to-mark segments: length m / duration s / speed m/s | {floor} | | {} | {} | {} | {} | |",
                q3(seg.iter().map(|s| s[0]).collect()),
                q3(seg.iter().map(|s| s[1]).collect()),
                q3(seg.iter().map(|s| s[0] / s[1]).collect()),
                seg.len()
            ));
            rows.extend(waypoint_pairs(&walks, floor));
            for r_m in [0.3, 1.0] {
                let kinds = pair_repeatability(&walks, r_m, 1000);
                let names = [
                    "same walk (> 1000 samples apart), same direction",
                    "same walk (> 1000 samples apart), opposite direction",
                    "different walks, same direction",
                    "different walks, opposite direction",
                ];
                for (k, name) in kinds.iter().zip(names) {
                    rows.push(format!(
                        "| pairs ≤ {r_m} m, {name} | {floor} | |m| | pooled r {:.2} | RMS diff {:.2} | pairs {} | | |",
                        k.0, k.1, k.2
                    ));
                }
            }
        }
        let nn = Nn::new(&tracks);
        for r_m in [0.25, 0.5, 1.0, 2.0] {
            let (rs, _) = nn_correlation(&windows, &nn, r_m);
            rows.push(format!(
                "| nearest survey sample ≤ {r_m} m | {floor} | |m| | | | | {} | windows {} |",
                q3(rs.clone()),
                rs.len()
            ));
        }
        for (label, grid) in &variants {
            let (map, report) = build_map(&tracks, grid)?;
            let (norm_map, _) = build_map(&ntracks, grid)?;
            if let Some(f) = offsets_out.as_mut() {
                for (((w, o), a), res) in survey
                    .iter()
                    .zip(&report.track_offsets_ut)
                    .zip(&report.track_heading_amplitude_ut)
                    .zip(&report.track_residual_ut)
                {
                    let res = res.map_or_else(String::new, |x| format!("{x:.3}"));
                    let b = w.android_bias_ut.map_or_else(String::new, |b| {
                        format!("{:.1} {:.1} {:.1}", b[0], b[1], b[2])
                    });
                    writeln!(
                        f,
                        "{label},{floor},{},{:.3},{:.3},{:.3},{:.3},{res},{b}",
                        w.name, o[0], o[1], a[0], a[1]
                    )?;
                }
            }
            if std::env::var("ILC_SHIFT_SEARCH").is_ok() {
                for null in [false, true] {
                    let (br, bd, zr) = shift_search(&windows, &norm_map, 4.0, null);
                    rows.push(format!(
                        "| {label}: shift search ±4 m{} | {floor} | |m| | best shift {} m | r at 0: {} | | best r {} | windows {} |",
                        if null { " (null: features at another window's place)" } else { "" },
                        q3(bd), q3(zr), q3(br.clone()), br.len()
                    ));
                }
            }
            let (chans, expl, used) = compare(&windows, &map, &norm_map);
            for (c, name) in chans.iter().zip(["m_h", "m_v", "|m|"]) {
                rows.push(c.row(label, floor, name));
            }
            rows.push(format!(
                "| {label} | {floor} | [m_h, m_v] expl | {} | windows {used} | covered {:.1} % | | |",
                q3(expl),
                100.0 * report.covered_fraction
            ));
            eprintln!(
                "{floor} {label}: done ({:.0} s)",
                t0.elapsed().as_secs_f64()
            );
        }
    }
    println!("| variant | floor | channel | abs offset µT | resid about mean µT | profile std µT | r | R2 (offset removed) |");
    println!("|---|---|---|---|---|---|---|---|");
    for r in rows {
        println!("{r}");
    }
    Ok(())
}

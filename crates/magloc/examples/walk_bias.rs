//! A residual hard-iron bias of the test walk (docs/results.md, `### Walk hard-iron
//! calibration`): is the heading-dependent `m_h` error of the IPIN 2023 test walks a
//! body-frame bias `b` left over by Android's calibration, and would an estimate of it
//! from the first part of a walk help the rest?
//!
//! ```text
//! cargo run --release -p magloc --example walk_bias
//! ```
//!
//! For each IPIN 2023 floor-0 split of `shared/docs/evaluation.md` (reps 1-3 → 4 and the
//! cross-device reps 3, 4, 1 → 2) the survey map is built as `magloc eval` builds it
//! (`magloc::pipeline::build_survey_map`, default `PipelineConfig`). Each test walk is
//! placed at its truth by `fusion::survey::survey_points` (landmark interpolation), and
//! its magnetometer samples are matched to those points by their features (the PDR run
//! here is the same as survey_points' and gives bit-identical features), so each placed
//! sample has its body-frame field `m_b` and the PDR's roll and pitch. Features are
//! recomputed from `m_b − b` (eq. 10) for a bias `b` fitted by Gauss-Newton on the
//! residual against the map. Windows: the samples resampled every 0.1 m of the placed
//! track, 70 points (7 m) every 1 m, as the navigator's sequence.
//!
//! Printed per split: the windows' explained fraction (the matcher's `1 − SSR/SST`, both
//! channels pooled, no offset; p10 / p50 / p90 and the share ≥ 0.7, i.e. passing
//! `PoorFit`) and RMS residual, for the raw features, `b` fitted on the whole walk
//! (in-sample), `b` fitted on the first half of the placed track and tested on the
//! windows of the second half (out of sample, what an online estimate could get), the
//! same with only the two horizontal components of `b`, for comparison a constant
//! `[m_h, m_v]` offset fitted on the first half, and causal fits: `b` from the 15, 30 or
//! 60 m of placed track before each window (against the raw features of the same
//! windows). Per walk: the three `b` fits.
//!
//! Environment: `MAGLOC_SHARED_DATA` (default `../shared/data` of the workspace),
//! `WALK_BIAS_PRIOR_UT` (prior sigma of each component of `b`, µT; default 10).

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use fusion::survey::{survey_points, survey_start};
use fusion::{merge_inputs, NavInput};
use ins_pdr::{field_feature, Pdr};
use mag_map::MagMap;
use magloc::dataset::{load_walk, survey_read_options, MagCalibrations};
use magloc::pipeline::{build_survey_map, PipelineConfig};
use magloc::progress::Progress;
use sensor_log::Format;

/// One placed magnetometer sample.
#[derive(Clone, Copy)]
struct Placed {
    pos_m: [f64; 2],
    field_b_ut: [f64; 3],
    roll_rad: f64,
    pitch_rad: f64,
}

impl Placed {
    fn feature(&self, b: &[f64; 3]) -> [f64; 2] {
        let m = [
            self.field_b_ut[0] - b[0],
            self.field_b_ut[1] - b[1],
            self.field_b_ut[2] - b[2],
        ];
        field_feature(self.roll_rad, self.pitch_rad, &m)
    }

    /// d[m_h, m_v]/db at `b`.
    fn jacobian(&self, b: &[f64; 3]) -> [[f64; 3]; 2] {
        let m = [
            self.field_b_ut[0] - b[0],
            self.field_b_ut[1] - b[1],
            self.field_b_ut[2] - b[2],
        ];
        let (sp, cp) = self.pitch_rad.sin_cos();
        let (sr, cr) = self.roll_rad.sin_cos();
        let up = [-cp * sr, sp, cp * cr];
        let mv = up[0] * m[0] + up[1] * m[1] + up[2] * m[2];
        let h = [m[0] - mv * up[0], m[1] - mv * up[1], m[2] - mv * up[2]];
        let mh = (h[0] * h[0] + h[1] * h[1] + h[2] * h[2]).sqrt().max(1e-6);
        [
            [-h[0] / mh, -h[1] / mh, -h[2] / mh],
            [-up[0], -up[1], -up[2]],
        ]
    }
}

fn data_dir() -> PathBuf {
    std::env::var_os("MAGLOC_SHARED_DATA").map_or_else(
        || Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data"),
        PathBuf::from,
    )
}

/// The test walk's placed samples, resampled every 0.1 m of the placed track; `None`
/// where the track jumps (a new piece starts).
fn placed_walk(
    path: &Path,
    opts: &sensor_log::ReadOptions,
    config: &PipelineConfig,
) -> Result<Vec<Option<Placed>>> {
    let mut walk = load_walk(path, Format::Gsd, opts)?;
    let (bias, _) = MagCalibrations::default().bias_for(&walk);
    walk.remove_mag_bias(bias);
    let mut pdr_cfg = config.navigator.pdr.clone();
    pdr_cfg.mag_bias_ut = [0.0; 3];
    let points = match survey_points(&walk.imu, &walk.mag, &walk.marks, &pdr_cfg, &config.survey)? {
        Ok((p, _)) => p,
        Err(skip) => anyhow::bail!("{}: {skip}", walk.name),
    };
    // The same PDR run as survey_points' (same start), keeping field and attitude.
    let init = survey_start(&walk.marks).context("no marks")?;
    let mut pdr = Pdr::new(pdr_cfg, init)?;
    let mut samples = Vec::new();
    for input in merge_inputs(&walk.imu, &walk.mag) {
        match input {
            NavInput::Imu(s) => {
                pdr.push_imu(&s)?;
            }
            NavInput::Mag(m) => {
                if let Some(o) = pdr.push_mag(&m)? {
                    if o.feature_ut.iter().all(|v| v.is_finite()) {
                        let (roll, pitch) = pdr.ins().context("aligned")?.roll_pitch_rad();
                        samples.push((o.feature_ut, o.field_b_ut, roll, pitch));
                    }
                }
            }
        }
    }
    // survey_points keeps a subsequence of these samples, in order.
    let mut out = Vec::new();
    let mut j = 0;
    let mut last: Option<[f64; 2]> = None;
    let mut along_m = 0.0;
    let mut next_m = 0.0;
    for p in &points {
        while j < samples.len()
            && !(samples[j].0[0] as f32 == p.value_ut[0] && samples[j].0[1] as f32 == p.value_ut[1])
        {
            j += 1;
        }
        let Some(&(_, field_b_ut, roll_rad, pitch_rad)) = samples.get(j) else {
            anyhow::bail!("{}: placed sample without a PDR sample", walk.name);
        };
        j += 1;
        let pos_m = [p.x_m, p.y_m];
        if let Some(q) = last {
            let d = (pos_m[0] - q[0]).hypot(pos_m[1] - q[1]);
            if d > 1.0 {
                out.push(None);
                next_m = along_m + d;
            }
            along_m += d;
        }
        last = Some(pos_m);
        if along_m >= next_m {
            next_m += 0.1;
            out.push(Some(Placed {
                pos_m,
                field_b_ut,
                roll_rad,
                pitch_rad,
            }));
        }
    }
    Ok(out)
}

/// Residual `feature(b) − map` of each covered sample.
fn residuals<'a>(
    s: impl Iterator<Item = &'a Placed>,
    map: &MagMap,
    b: &[f64; 3],
) -> Vec<([f64; 2], [f64; 2])> {
    s.filter_map(|p| {
        let m = map.sample(p.pos_m[0], p.pos_m[1])?;
        Some((p.feature(b), [f64::from(m.value[0]), f64::from(m.value[1])]))
    })
    .collect()
}

/// Solves the 3x3 system `h x = g` (Cramer's rule); `None` when singular.
fn solve3(h: &[[f64; 3]; 3], g: &[f64; 3]) -> Option<[f64; 3]> {
    let det = |m: &[[f64; 3]; 3]| {
        m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1])
            - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
            + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0])
    };
    let d = det(h);
    if !(d.abs() > 1e-12) {
        return None;
    }
    Some([0, 1, 2].map(|k| {
        let mut m = *h;
        for (row, gv) in m.iter_mut().zip(g) {
            row[k] = *gv;
        }
        det(&m) / d
    }))
}

/// Gauss-Newton on `b` (components `mask`), with a prior sigma per component.
fn fit_bias(s: &[&Placed], map: &MagMap, mask: [bool; 3], prior_ut: f64) -> [f64; 3] {
    let mut b = [0.0; 3];
    for _ in 0..10 {
        let mut h = [[0.0; 3]; 3];
        let mut g = [0.0; 3];
        for p in s {
            let Some(m) = map.sample(p.pos_m[0], p.pos_m[1]) else {
                continue;
            };
            let f = p.feature(&b);
            let j = p.jacobian(&b);
            for c in 0..2 {
                let r = f[c] - f64::from(m.value[c]);
                for k in 0..3 {
                    g[k] += j[c][k] * r;
                    for l in 0..3 {
                        h[k][l] += j[c][k] * j[c][l];
                    }
                }
            }
        }
        let w = 1.0 / (prior_ut * prior_ut);
        for k in 0..3 {
            h[k][k] += w;
            g[k] += b[k] * w;
            if !mask[k] {
                h[k] = [0.0; 3];
                for row in h.iter_mut() {
                    row[k] = 0.0;
                }
                h[k][k] = 1.0;
                g[k] = 0.0;
            }
        }
        let Some(d) = solve3(&h, &g) else {
            break;
        };
        for k in 0..3 {
            b[k] -= d[k];
        }
        if d.iter().map(|v| v * v).sum::<f64>().sqrt() < 1e-4 {
            break;
        }
    }
    b
}

/// Per-window statistics: explained fraction and RMS residual.
#[derive(Default)]
struct Stats {
    expl: Vec<f64>,
    rms: Vec<f64>,
}

impl Stats {
    fn push(&mut self, r: &[([f64; 2], [f64; 2])], offset: [f64; 2]) {
        if r.len() < 10 {
            return;
        }
        let n = r.len() as f64;
        let (mut s2, mut ssr, mut sum) = (0.0, 0.0, [0.0; 2]);
        for (f, m) in r {
            let f = [f[0] - offset[0], f[1] - offset[1]];
            s2 += f[0] * f[0] + f[1] * f[1];
            ssr += (f[0] - m[0]).powi(2) + (f[1] - m[1]).powi(2);
            sum[0] += f[0];
            sum[1] += f[1];
        }
        let sst = s2 - (sum[0] * sum[0] + sum[1] * sum[1]) / n;
        self.expl.push(1.0 - ssr / sst);
        self.rms.push((ssr / (2.0 * n)).sqrt());
    }

    fn row(&self, label: &str) -> String {
        let pass = self.expl.iter().filter(|&&e| e >= 0.7).count();
        format!(
            "| {label} | {} | {} | {:.1} % | {} |",
            self.expl.len(),
            q3(&self.expl),
            100.0 * pass as f64 / self.expl.len().max(1) as f64,
            q3(&self.rms)
        )
    }
}

fn q3(v: &[f64]) -> String {
    let mut v: Vec<f64> = v.iter().copied().filter(|x| x.is_finite()).collect();
    if v.is_empty() {
        return "-".into();
    }
    v.sort_by(f64::total_cmp);
    let q = |p: f64| v[((p * (v.len() - 1) as f64).round() as usize).min(v.len() - 1)];
    format!("{:.2} / {:.2} / {:.2}", q(0.1), q(0.5), q(0.9))
}

/// The 70-point windows every 10 points of a resampled walk (pieces split at `None`),
/// with the index of their newest point.
fn windows(walk: &[Option<Placed>]) -> Vec<(usize, Vec<Placed>)> {
    let mut out = Vec::new();
    let mut piece: Vec<Placed> = Vec::new();
    let mut since = 0;
    for (k, s) in walk.iter().enumerate() {
        match s {
            None => {
                piece.clear();
                since = 0;
            }
            Some(p) => {
                piece.push(*p);
                since += 1;
                if piece.len() >= 70 && since >= 10 {
                    since = 0;
                    out.push((k, piece[piece.len() - 70..].to_vec()));
                }
            }
        }
    }
    out
}

fn main() -> Result<()> {
    let prior_ut: f64 = match std::env::var("WALK_BIAS_PRIOR_UT") {
        Ok(s) => s.parse().context("WALK_BIAS_PRIOR_UT: µT")?,
        Err(_) => 10.0,
    };
    let config = PipelineConfig::default();
    let dir = data_dir().join("ipin2023-floor0");
    let rep = |r: u32| -> Result<Vec<PathBuf>> {
        let mut v: Vec<PathBuf> = std::fs::read_dir(&dir)
            .with_context(|| format!("{}", dir.display()))?
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.to_string_lossy().contains(&format!("repetition0{r}")))
            .collect();
        v.sort();
        Ok(v)
    };
    for (label, survey_reps, test_rep) in [("ipin-rep4", [1, 2, 3], 4), ("ipin-rep2", [3, 4, 1], 2)]
    {
        let mut survey = Vec::new();
        for r in survey_reps {
            survey.extend(rep(r)?);
        }
        let opts = survey_read_options(Format::Gsd, &survey);
        let sm = build_survey_map(
            &survey,
            Format::Gsd,
            &opts,
            &MagCalibrations::default(),
            &config,
            &Progress::new(false),
        )?;
        let map = &sm.map;
        let mut st: [Stats; 7] = Default::default();
        // Causal: b fitted on the L metres before each window (none in the first L).
        let lengths_m = [15usize, 30, 60];
        let mut causal: [[Stats; 2]; 3] = Default::default();
        let names = [
            "raw, whole walk",
            "b (3-D) fitted on the whole walk, in-sample",
            "raw, second half",
            "b (3-D) fitted on the first half, second half",
            "b (horizontal) fitted on the first half, second half",
            "offset [m_h, m_v] fitted on the first half, second half",
            "b (3-D) fitted on the second half, in-sample",
        ];
        println!("\n{label}: map of reps {survey_reps:?}, test rep {test_rep}\n");
        println!(
            "| walk | b whole µT | b first half µT | b second half µT | |b_first − b_second| µT |"
        );
        println!("|---|---|---|---|---|");
        for path in rep(test_rep)? {
            let walk = placed_walk(&path, &opts, &config)?;
            let all: Vec<&Placed> = walk.iter().flatten().collect();
            let half = walk.len() / 2;
            let first: Vec<&Placed> = walk[..half].iter().flatten().collect();
            let second: Vec<&Placed> = walk[half..].iter().flatten().collect();
            let b_all = fit_bias(&all, map, [true; 3], prior_ut);
            let b_first = fit_bias(&first, map, [true; 3], prior_ut);
            let b_second = fit_bias(&second, map, [true; 3], prior_ut);
            let b_first_h = fit_bias(&first, map, [true, true, false], prior_ut);
            let r0 = residuals(first.iter().copied(), map, &[0.0; 3]);
            let n0 = r0.len().max(1) as f64;
            let off = [0, 1].map(|c| r0.iter().map(|(f, m)| f[c] - m[c]).sum::<f64>() / n0);
            let d = (0..3)
                .map(|k| (b_first[k] - b_second[k]).powi(2))
                .sum::<f64>()
                .sqrt();
            println!(
                "| {} | {:.1?} | {:.1?} | {:.1?} | {:.1} |",
                magloc::pipeline::file_name(&path),
                b_all,
                b_first,
                b_second,
                d
            );
            for (k, w) in windows(&walk) {
                let r = |b: &[f64; 3]| residuals(w.iter(), map, b);
                for (l, st) in lengths_m.iter().zip(causal.iter_mut()) {
                    let end = k + 1 - 70;
                    if end >= l * 10 {
                        let past: Vec<&Placed> = walk[end - l * 10..end].iter().flatten().collect();
                        let b = fit_bias(&past, map, [true; 3], prior_ut);
                        st[0].push(&r(&[0.0; 3]), [0.0; 2]);
                        st[1].push(&r(&b), [0.0; 2]);
                    }
                }
                st[0].push(&r(&[0.0; 3]), [0.0; 2]);
                st[1].push(&r(&b_all), [0.0; 2]);
                // Windows wholly in the second half.
                if k >= half + 70 {
                    st[2].push(&r(&[0.0; 3]), [0.0; 2]);
                    st[3].push(&r(&b_first), [0.0; 2]);
                    st[4].push(&r(&b_first_h), [0.0; 2]);
                    st[5].push(&r(&[0.0; 3]), off);
                    st[6].push(&r(&b_second), [0.0; 2]);
                }
            }
        }
        println!("\n| {label}: features | windows | explained fraction p10 / p50 / p90 | ≥ 0.7 | RMS residual µT p10 / p50 / p90 |");
        println!("|---|---|---|---|---|");
        for (s, n) in st.iter().zip(names) {
            println!("{}", s.row(n));
        }
        for (l, s) in lengths_m.iter().zip(&causal) {
            println!(
                "{}",
                s[0].row(&format!("raw, windows after the first {l} m"))
            );
            println!(
                "{}",
                s[1].row(&format!("b (3-D) fitted on the {l} m before each window"))
            );
        }
    }
    Ok(())
}

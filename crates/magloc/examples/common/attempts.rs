//! The closed-loop match attempts of a test walk, each with the window the navigator
//! matched and the truth at its points: shared by the diagnostic examples that re-match
//! those windows (`scale_diag`, `chw_diag`; `disc_diag` uses the walk loop; `dir_disc`
//! the verdict column).

use std::path::Path;

use anyhow::Result;
use fusion::metrics::track_position_at;
use fusion::{initial_state, merge_inputs, MatchEvent, NavMap, Navigator, Solution};
use magloc::dataset::{load_walk, MagCalibrations, Walk};
use magloc::pipeline::PipelineConfig;
use sensor_log::{Format, ReadOptions};

/// One closed-loop attempt: its event and the window it matched.
pub struct Attempt<'a> {
    /// The test log's name.
    pub walk_name: &'a str,
    /// The navigator's event of the attempt.
    pub event: &'a MatchEvent,
    /// The window's points as the closed loop placed them, map frame, m.
    pub pts: Vec<[f64; 2]>,
    /// Their features `[m_h, m_v]` less the walk offset the closed loop applied, µT.
    pub feat: Vec<[f64; 2]>,
    /// The truth at each point's instant (interpolated between the marks), m.
    pub truth: Vec<[f64; 2]>,
}

impl Attempt<'_> {
    /// The newest point as placed, and the truth there.
    pub fn newest(&self) -> ([f64; 2], [f64; 2]) {
        (
            self.pts[self.pts.len() - 1],
            self.truth[self.truth.len() - 1],
        )
    }

    /// The least-squares similarity of the window onto the truth about the newest
    /// points (complex least squares: `z_true − t_c ≈ s e^{iφ} (z_seq − c)`): `(s, φ)`.
    pub fn similarity_to_truth(&self) -> (f64, f64) {
        let (c, tc) = self.newest();
        let (mut re, mut im, mut nn) = (0.0f64, 0.0f64, 0.0f64);
        for (p, t) in self.pts.iter().zip(&self.truth) {
            let (ux, uy) = (p[0] - c[0], p[1] - c[1]);
            let (vx, vy) = (t[0] - tc[0], t[1] - tc[1]);
            re += ux * vx + uy * vy;
            im += ux * vy - uy * vx;
            nn += ux * ux + uy * uy;
        }
        (re.hypot(im) / nn, im.atan2(re))
    }

    /// The window turned by `phi_rad` and scaled by `s` about its newest point, then laid
    /// with that point on the truth.
    pub fn placed_on_truth(&self, s: f64, phi_rad: f64) -> Vec<[f64; 2]> {
        let (c, tc) = self.newest();
        let (sn, cs) = phi_rad.sin_cos();
        self.pts
            .iter()
            .map(|p| {
                let (ux, uy) = (s * (p[0] - c[0]), s * (p[1] - c[1]));
                [cs * ux - sn * uy + tc[0], sn * ux + cs * uy + tc[1]]
            })
            .collect()
    }
}

/// Runs one test log through the navigator as `magloc eval` does (calibration, initial
/// state from the truth, positioning from the first truth instant) and calls `each` after
/// every input that made a closed-loop attempt, with the walk, the navigator and the
/// attempt's event (the newest closed-loop one of that input).
#[allow(clippy::too_many_arguments)]
pub fn for_each_closed_event(
    path: &Path,
    format: Format,
    opts: &ReadOptions,
    cal: &MagCalibrations,
    config: &PipelineConfig,
    nav_map: &NavMap,
    mut each: impl FnMut(&Walk, &Navigator, &MatchEvent) -> Result<()>,
) -> Result<()> {
    let mut walk = load_walk(path, format, opts)?;
    let (bias, _) = cal.bias_for(&walk);
    walk.remove_mag_bias(bias);
    let Some(init) = initial_state(&walk.truth, config.init_baseline_m) else {
        return Ok(());
    };
    let mut nav_cfg = config.navigator.clone();
    nav_cfg.pdr.mag_bias_ut = [0.0; 3];
    let mut nav = Navigator::on(nav_map, nav_cfg, init)?;
    nav.set_matching(false);
    let t0 = walk.truth[0].t_s;
    let mut positioning = false;
    let mut seen = 0usize;
    for input in merge_inputs(&walk.imu, &walk.mag) {
        if !positioning && input.t_s() >= t0 {
            nav.reset_pose(init.pos_n_m, init.heading_rad)?;
            nav.set_matching(true);
            positioning = true;
        }
        nav.push(&input)?;
        let events = nav.events();
        if events.len() == seen {
            continue;
        }
        let new = &events[seen..];
        seen = events.len();
        if let Some(event) = new.iter().rev().find(|e| e.solution == Solution::MmIns) {
            each(&walk, &nav, event)?;
        }
    }
    Ok(())
}

/// The closed-loop window `nav` matched last: its points as placed, map frame, m, and
/// their features `[m_h, m_v]` less the walk offset the closed loop applied, µT.
pub fn closed_window(nav: &Navigator) -> (Vec<[f64; 2]>, Vec<[f64; 2]>) {
    let off = nav.applied_walk_offset_ut().unwrap_or([0.0; 2]);
    let seq = nav.closed_sequence();
    let pts = seq.iter().map(|q| q.position_m).collect();
    let feat = seq
        .iter()
        .map(|q| [q.feature_ut[0] - off[0], q.feature_ut[1] - off[1]])
        .collect();
    (pts, feat)
}

/// [`for_each_closed_event`], calling `each` at every closed-loop attempt whose window
/// has the truth at all its points.
#[allow(clippy::too_many_arguments)]
pub fn for_each_attempt(
    path: &Path,
    format: Format,
    opts: &ReadOptions,
    cal: &MagCalibrations,
    config: &PipelineConfig,
    nav_map: &NavMap,
    mut each: impl FnMut(&Attempt) -> Result<()>,
) -> Result<()> {
    for_each_closed_event(
        path,
        format,
        opts,
        cal,
        config,
        nav_map,
        |walk, nav, event| {
            let (pts, feat) = closed_window(nav);
            let truth: Option<Vec<[f64; 2]>> = nav
                .closed_sequence()
                .iter()
                .map(|q| track_position_at(&walk.truth, q.t_s))
                .collect();
            let Some(truth) = truth else {
                return Ok(());
            };
            if pts.is_empty() {
                return Ok(());
            }
            each(&Attempt {
                walk_name: &walk.name,
                event,
                pts,
                feat,
                truth,
            })
        },
    )
}

/// The `q` quantile (0-1, nearest rank) of the finite values of `v` (sorted in place);
/// NaN when there are none.
pub fn pct(v: &mut Vec<f64>, q: f64) -> f64 {
    v.retain(|x| x.is_finite());
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    v[((v.len() - 1) as f64 * q).round() as usize]
}

/// A match's verdict for a CSV column: `-` when accepted, else the refusal's name.
pub fn verdict_name(m: &mm_gn::Match) -> String {
    match m.verdict {
        mm_gn::Verdict::Accepted => "-".to_string(),
        mm_gn::Verdict::Rejected(r) => format!("{r:?}"),
    }
}

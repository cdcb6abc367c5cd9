//! # fusion: the INS/MM integrated navigator
//!
//! Joins `ins-pdr` and `mm-gn` into the paper's integrated solution (section 2.4): the
//! INS-based PDR gives the contour of the last 7 m walked, the Gauss-Newton matcher lays
//! its magnetic profile onto the map, and accepted matches enter the INS error EKF as
//! horizontal position measurements (eqs. 25-27) with the match covariance, behind a
//! Mahalanobis gate.
//!
//! - [`Navigator`]: causal and streaming; `push` IMU and magnetometer samples in time
//!   order, get the three solutions of the paper (`ins`, `mm`, `mm_ins`) at every IMU
//!   epoch.
//! - [`run`]: a whole log offline, into a [`Trajectory`]; [`RunErrors`] measures it
//!   against ground truth with [`metrics`] (mean, RMS, max, p50/p75/p95, matching
//!   success rate, false accepts).
//! - [`NavMap`]: what the navigator derives from its map (the pyramid, the heading
//!   hold's axes), prepared once for many walks on one map ([`Navigator::on`],
//!   [`run_on`]).
//! - [`smoother`]: an offline fixed-interval smoother of a finished closed-loop track
//!   ([`Trajectory::mm_ins_smoothed`]): each stretch between two accepted fixes is warped
//!   to end where the later fix put it. Not causal: it uses later fixes.
//! - [`survey`]: survey walks to map samples (eq. 10 features, eq. 11 or distance
//!   interpolation between marks), for `mag_map::build_map`; [`coreg`]: those samples
//!   moved between their marks to agree with the map of the other survey walks (an
//!   option, off by default).
//! - [`field_heading`]: a second map, of the world-frame horizontal field `[b_E, b_N]`,
//!   from the same survey walks, and heading observations from it in the closed loop
//!   (`IntegrationConfig::field_heading`, an option, off by default).
//! - [`NavigatorConfig`]: plain serde structs with the paper's defaults.
//! - Beyond the paper, aids of the closed loop, each a field of [`IntegrationConfig`]:
//!   heading fixes from the matches' rotation, the walkable-area constraint
//!   (`coverage_sigma`), a heading hold on the building's axes (`axis_hold_*`), and
//!   point-wise field updates while tracking (`field_sigma_ut`), and a vote over the
//!   candidates the matcher refused for their fit (`refused_vote_*`).
//!
//! ```no_run
//! use fusion::{run, NavigatorConfig};
//! use ins_pdr::{ImuSample, MagSample, PdrInit};
//! # fn get() -> (mag_map::MagMap, Vec<ImuSample>, Vec<MagSample>) { unimplemented!() }
//! let (map, imu, mag) = get();
//! let init = PdrInit { pos_n_m: [2.0, 3.0, 0.0], heading_rad: 0.0, roll_pitch_rad: None };
//! let traj = run(&map, &NavigatorConfig::default(), init, 0.0, &imu, &mag).unwrap();
//! println!("{} closed-loop points, {} matches", traj.mm_ins.len(), traj.events.len());
//! ```

mod axis_hold;
pub mod coreg;
pub mod field_heading;
mod field_update;
pub mod metrics;
mod navigator;
mod runner;
pub mod smoother;
pub mod survey;
mod walk_calib;

pub use navigator::{
    AidReport, AxisHoldCount, InputReport, IntegrationConfig, MatchEvent, NavInput, NavMap,
    NavOutput, Navigator, NavigatorConfig, Solution, CLOCK_JUMP_BACK_S, REPORTED_GAP_S,
};
pub use runner::{
    initial_state, inputs_duration_s, match_stats, merge_inputs, merged_inputs, run, run_observed,
    run_on, run_on_observed, MergedInputs, RunErrors, RunMetrics, Trajectory, PROGRESS_EVERY,
};

use thiserror::Error;

/// The first of `values` (key, value) outside `ok`, as a configuration error
/// `KEY = V must be WHAT`: the settings checks of the survey and the field heading.
pub(crate) fn check_settings(
    values: &[(&str, f64)],
    ok: impl Fn(f64) -> bool,
    what: &str,
) -> Result<(), FusionError> {
    match values.iter().find(|(_, v)| !ok(*v)) {
        Some((key, v)) => Err(FusionError::Config(format!("{key} = {v} must be {what}"))),
        None => Ok(()),
    }
}

/// `v` is finite and at least 0.
pub(crate) fn non_negative(v: f64) -> bool {
    v.is_finite() && v >= 0.0
}

/// Why the navigator stopped.
#[derive(Debug, Error)]
pub enum FusionError {
    /// From the INS/PDR.
    #[error("INS/PDR: {0}")]
    Pdr(#[from] ins_pdr::InsPdrError),
    /// From the matcher or sequence.
    #[error("matching: {0}")]
    Matching(#[from] mm_gn::MmError),
    /// From gridding a map (survey co-registration).
    #[error("map: {0}")]
    Map(#[from] mag_map::MapError),
    /// A setting out of its range.
    #[error("invalid configuration: {0}")]
    Config(String),
}

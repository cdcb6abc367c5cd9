//! # baselines: what a user would pick instead
//!
//! Peers of the paper's INS/MM solution, run on the same data with the same INS, so that
//! its claims (better accuracy than the alternatives, far less computation than a
//! particle filter) can be checked side by side:
//!
//! - [`pf`]: a particle filter on single-point magnetic likelihood (Solin et al. 2016,
//!   Xie et al. 2016), state `(x, y, heading offset, distance scale)`, moved by the
//!   INS/PDR's increments, weighted by `[m_h, m_v]` against [`mag_map::MagMap::sample`],
//!   systematic resampling on low effective sample size.
//! - [`gait_pdr`]: the classic step-and-heading PDR, the simplest peer of the INS-based
//!   PDR.
//! - [`grid`]: exhaustive (TERCOM-like) search of the matching cost, eq. 17, over shifts
//!   and rotations about the INS placement: the brute-force reference the Gauss-Newton
//!   matcher should agree with where it converges, and an open-loop solution.
//! - [`runner`]: offline runners shaped like `fusion::run`, giving tracks of
//!   `fusion::metrics::TrackPoint` that `fusion::metrics` evaluates like `ins`, `mm` and
//!   `mm_ins` (this crate depends on `fusion` for those types and metrics, and on `mm-gn`
//!   for the magnetic field sequence the grid search matches).
//!
//! ```
//! use baselines::pf::{ParticleFilter, PfConfig};
//! use mag_map::MagMap;
//!
//! // A map whose m_h rises 2 µT/m east and m_v 2 µT/m north.
//! let map = MagMap::from_fn(0.0, 0.0, 0.1, 101, 101, |x, y| {
//!     [(20.0 + 2.0 * x) as f32, (-40.0 + 2.0 * y) as f32]
//! })
//! .unwrap();
//! let cfg = PfConfig { particles: 500, init_pos_sigma_m: 1.0, ..PfConfig::default() };
//! let mut pf = ParticleFilter::new(cfg, [5.0, 5.0]).unwrap();
//! // The PDR says 1 m east; the field says (6.2, 5.3).
//! pf.predict([1.0, 0.0]);
//! for _ in 0..3 {
//!     pf.update(&map, [20.0 + 2.0 * 6.2, -40.0 + 2.0 * 5.3]);
//!     pf.predict([0.0, 0.0]);
//! }
//! let e = pf.estimate().pos_m;
//! assert!((e[0] - 6.2).hypot(e[1] - 5.3) < 0.3, "{e:?}");
//! ```

pub mod gait_pdr;
pub mod grid;
pub mod pf;
pub mod runner;

pub use gait_pdr::{GaitOutput, GaitPdr, GaitPdrConfig};
pub use grid::{grid_search, GridConfig, GridMatch, GridSearch};
pub use pf::{Particle, ParticleFilter, PfConfig, PfEstimate};
pub use runner::{
    run_baselines, run_gait, run_grid, run_pdr, run_pf, BaselineErrors, BaselineRun, BaselineTrack,
    BaselinesConfig,
};

use thiserror::Error;

/// The settings checks of the baselines: every `(name, value)` of `positive` finite and
/// above 0, of `non_negative` finite and at least 0, else `SECTION.NAME must be positive
/// (non-negative), got V`.
pub(crate) fn check_settings(
    section: &str,
    positive: &[(&str, f64)],
    non_negative: &[(&str, f64)],
) -> Result<(), BaselineError> {
    let bad = |name: &str, v: f64, what: &str| {
        Err(BaselineError::InvalidConfig(format!(
            "{section}.{name} must be {what}, got {v}"
        )))
    };
    for &(name, v) in positive {
        if !(v > 0.0 && v.is_finite()) {
            return bad(name, v, "positive");
        }
    }
    for &(name, v) in non_negative {
        if !(v >= 0.0 && v.is_finite()) {
            return bad(name, v, "non-negative");
        }
    }
    Ok(())
}

/// Why a baseline could not run.
#[derive(Debug, Error)]
pub enum BaselineError {
    /// From the INS/PDR.
    #[error("INS/PDR: {0}")]
    Pdr(#[from] ins_pdr::InsPdrError),
    /// From the magnetic field sequence.
    #[error("sequence: {0}")]
    Sequence(#[from] mm_gn::MmError),
    /// A setting out of range.
    #[error("invalid configuration: {0}")]
    InvalidConfig(String),
    /// Input that cannot be used.
    #[error("invalid input: {0}")]
    InvalidInput(String),
}

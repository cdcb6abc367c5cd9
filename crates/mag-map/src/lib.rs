//! # mag-map: the grid magnetic field map
//!
//! A [`MagMap`] stores the heading-free magnetic feature `[m_h, m_v]` (µT, the paper's
//! eq. 10) on a regular grid of nodes in the map frame (x east / plan x, y north / plan y,
//! metres), together with a per-node *support* byte that says whether the node is covered
//! by real survey data and how far the nearest real sample is (units of
//! [`SUPPORT_UNIT_M`]; [`SUPPORT_UNCOVERED`] = no data).
//!
//! - [`MagMap::sample`] is the one interpolation routine of the whole project: it returns
//!   the bilinear value (eq. 13) and its gradient (eqs. 14-15) from the four surrounding
//!   nodes in one call, or `None` when the point is outside the map or any of the four
//!   nodes is uncovered. The matcher (`mm-gn`) and every baseline call it.
//! - [`build_map`] grids scattered walking-survey samples ([`SurveyPoint`], one slice per
//!   track) into a map: along-track low-pass, piecewise-linear interpolation over a
//!   Delaunay triangulation between survey lines, and nothing farther than
//!   [`GridConfig::max_extrapolation_m`] from real samples.
//! - [`survey_repeatability`] measures how well the survey walks agree with each other
//!   where they pass the same place (the build reports it, a map file keeps it): a map
//!   is only as trustworthy as its survey's positions.
//! - [`MapPyramid`] holds the map at halved resolutions for coarse-to-fine matching.
//! - [`mod@file`] reads and writes map files (magic, version, header, checksum).
//!
//! ```
//! use mag_map::{build_map, file, GridConfig, MagMap, MapPyramid, SurveyPoint};
//!
//! // A planar field m_h = 20 + 3 x, m_v = -40 + 2 y sampled on the nodes of a 2 m x 1 m map.
//! let field = |x: f64, y: f64| [(20.0 + 3.0 * x) as f32, (-40.0 + 2.0 * y) as f32];
//! let map = MagMap::from_fn(0.0, 0.0, 0.1, 21, 11, field).unwrap();
//! let s = map.sample(1.23, 0.57).unwrap();
//! assert!((s.value[0] - (20.0 + 3.0 * 1.23)).abs() < 1e-4);
//! assert!((s.grad[0][0] - 3.0).abs() < 1e-3); // d m_h / dx, µT/m
//! assert!((s.grad[1][1] - 2.0).abs() < 1e-3); // d m_v / dy
//! assert!(map.sample(5.0, 0.5).is_none()); // outside
//!
//! // The same field as a survey: five lines along x, 1 m apart, a sample every 2 cm.
//! let tracks: Vec<Vec<SurveyPoint>> = (0..5)
//!     .map(|line| {
//!         (0..=250)
//!             .map(|k| {
//!                 let (x_m, y_m) = (k as f64 * 0.02, line as f64);
//!                 SurveyPoint { x_m, y_m, value_ut: field(x_m, y_m) }
//!             })
//!             .collect()
//!     })
//!     .collect();
//! let (built, report) = build_map(&tracks, &GridConfig::default()).unwrap();
//! assert_eq!(report.samples_in, 5 * 251);
//! let s = built.sample(2.5, 1.5).unwrap(); // between two lines
//! assert!((s.value[1] - (-40.0 + 2.0 * 1.5)).abs() < 1e-3);
//! assert!(built.sample(2.5, 9.0).is_none()); // 5 m from the nearest line
//!
//! // Coarse-to-fine levels at 0.1, 0.2 and 0.4 m.
//! let pyramid = MapPyramid::build(&built, 3);
//! assert!((pyramid.coarsest().resolution_m() - 0.4).abs() < 1e-12);
//!
//! // Save and load.
//! let mut bytes = Vec::new();
//! file::save(&built, &mut bytes).unwrap();
//! assert_eq!(file::load(bytes.as_slice()).unwrap(), built);
//! ```

mod axis;
mod build;
mod delaunay;
mod error;
pub mod file;
mod gp;
mod grid;
mod offsets;
mod pyramid;
mod repeat;

pub use axis::{CoverageAxis, LocalAxes};
pub use build::{build_map, BuildReport, GridConfig, SurveyPoint, REPEAT_RADIUS_M};
pub use error::MapError;
pub use gp::GpConfig;
pub use grid::{MagMap, Sample, MAX_NODES, SUPPORT_UNCOVERED, SUPPORT_UNIT_M};
pub use offsets::TrackOffsets;
pub use pyramid::MapPyramid;
pub use repeat::{survey_repeatability, Repeatability, REPEAT_MIN_PAIRS, REPEAT_SPACING_M};

/// Number of feature channels stored per node: `m_h` and `m_v`.
pub const CHANNELS: usize = 2;

//! # mag-map: the grid magnetic field map
//!
//! A [`MagMap`] stores the heading-free magnetic feature `[m_h, m_v]` (µT, the paper's
//! eq. 10) on a regular grid of nodes in the map frame (x east / plan x, y north / plan y,
//! metres), together with a per-node *support* byte that says whether the node is covered
//! by real survey data and how far the nearest real sample is.
//!
//! [`MagMap::sample`] is the one interpolation routine of the whole project: it returns the
//! bilinear value (eq. 13) and its gradient (eqs. 14-15) from the four surrounding nodes in
//! one call, or `None` when the point is outside the map or any of the four nodes is
//! uncovered. The matcher (`mm-gn`) and every baseline call it.
//!
//! ```
//! use mag_map::MagMap;
//!
//! // A 2 m x 1 m map at 0.1 m with a planar field m_h = 20 + 3 x, m_v = -40 + 2 y.
//! let map = MagMap::from_fn(0.0, 0.0, 0.1, 21, 11, |x, y| [20.0 + 3.0 * x, -40.0 + 2.0 * y])
//!     .unwrap();
//! let s = map.sample(1.23, 0.57).unwrap();
//! assert!((s.value[0] - (20.0 + 3.0 * 1.23)).abs() < 1e-4);
//! assert!((s.grad[0][0] - 3.0).abs() < 1e-3); // d m_h / dx
//! assert!((s.grad[1][1] - 2.0).abs() < 1e-3); // d m_v / dy
//! assert!(map.sample(5.0, 0.5).is_none()); // outside
//! ```

mod error;
mod grid;

pub use error::MapError;
pub use grid::{MagMap, Sample, SUPPORT_UNCOVERED, SUPPORT_UNIT_M};

/// Number of feature channels stored per node: `m_h` and `m_v`.
pub const CHANNELS: usize = 2;

//! The grid itself and its one interpolation routine.

use serde::{Deserialize, Serialize};

use crate::MapError;

/// Support byte of a node that has no real data near it: `sample` refuses to use it.
pub const SUPPORT_UNCOVERED: u8 = u8::MAX;

/// Unit of the support byte: support `s < 255` means the nearest real survey sample is
/// about `s * SUPPORT_UNIT_M` metres from the node (254 = that far or further).
pub const SUPPORT_UNIT_M: f64 = 0.05;

/// Largest number of nodes a map may have (about 2.1 GB of node data); guards against
/// absurd sizes from corrupted headers or wrong units.
pub const MAX_NODES: usize = 1 << 28;

/// Value and gradient of the map at a point, from bilinear interpolation (eqs. 13-15).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample {
    /// `[m_h, m_v]` in µT.
    pub value: [f32; 2],
    /// `grad[c] = [∂M_c/∂x, ∂M_c/∂y]` for channel `c` (0 = `m_h`, 1 = `m_v`), in µT/m.
    pub grad: [[f32; 2]; 2],
}

/// A regular grid of `[m_h, m_v]` nodes with per-node support.
///
/// Node `(i, j)` sits at `(origin_x_m + i * resolution_m, origin_y_m + j * resolution_m)`;
/// nodes are stored row by row (`index = j * width + i`). Memory: 8 bytes of value plus
/// one support byte per node.
///
/// Invariant kept by every constructor and by [`MagMap::set_node`]: a node is *covered*
/// exactly when its support byte is not [`SUPPORT_UNCOVERED`], and then both of its values
/// are finite; an uncovered node stores `NaN` in both channels. (Giving a node a non-finite
/// value makes it uncovered.) [`MagMap::sample`] relies on this to look at the values only.
///
/// Equality compares geometry, support and the *bits* of the values, so two maps are equal
/// exactly when they would be saved to identical files.
///
/// The serde implementations are field by field, with uncovered nodes' values written as
/// `0.0` (formats like JSON have no NaN); deserialising goes through
/// [`MagMap::from_parts`], so it checks sizes and restores the invariant. The map file
/// format is in [`crate::file`].
#[derive(Debug, Clone, Deserialize)]
#[serde(try_from = "MagMapFields")]
pub struct MagMap {
    origin_x_m: f64,
    origin_y_m: f64,
    resolution_m: f64,
    width: usize,
    height: usize,
    values_ut: Vec<[f32; 2]>,
    support: Vec<u8>,
}

/// What serde reads before [`MagMap::from_parts`] validates it.
#[derive(Deserialize)]
struct MagMapFields {
    origin_x_m: f64,
    origin_y_m: f64,
    resolution_m: f64,
    width: usize,
    height: usize,
    values_ut: Vec<[f32; 2]>,
    support: Vec<u8>,
}

impl TryFrom<MagMapFields> for MagMap {
    type Error = MapError;
    fn try_from(f: MagMapFields) -> Result<Self, MapError> {
        MagMap::from_parts(
            f.origin_x_m,
            f.origin_y_m,
            f.resolution_m,
            f.width,
            f.height,
            f.values_ut,
            f.support,
        )
    }
}

impl Serialize for MagMap {
    fn serialize<S: serde::Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        use serde::ser::SerializeStruct;

        /// Node values with uncovered nodes (NaN) written as zeros.
        struct Values<'a>(&'a [[f32; 2]], &'a [u8]);
        impl Serialize for Values<'_> {
            fn serialize<S: serde::Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
                serializer.collect_seq(self.0.iter().zip(self.1).map(|(v, &s)| {
                    if s == SUPPORT_UNCOVERED {
                        [0.0f32; 2]
                    } else {
                        *v
                    }
                }))
            }
        }

        let mut st = serializer.serialize_struct("MagMap", 7)?;
        st.serialize_field("origin_x_m", &self.origin_x_m)?;
        st.serialize_field("origin_y_m", &self.origin_y_m)?;
        st.serialize_field("resolution_m", &self.resolution_m)?;
        st.serialize_field("width", &self.width)?;
        st.serialize_field("height", &self.height)?;
        st.serialize_field("values_ut", &Values(&self.values_ut, &self.support))?;
        st.serialize_field("support", &self.support)?;
        st.end()
    }
}

/// How far outside the lattice, in cells, a point may be and still sample the edge.
const EDGE_TOLERANCE: f64 = 1e-9;

/// Value stored in both channels of an uncovered node.
const UNCOVERED_VALUE: [f32; 2] = [f32::NAN; 2];

impl PartialEq for MagMap {
    fn eq(&self, other: &Self) -> bool {
        self.origin_x_m.to_bits() == other.origin_x_m.to_bits()
            && self.origin_y_m.to_bits() == other.origin_y_m.to_bits()
            && self.resolution_m.to_bits() == other.resolution_m.to_bits()
            && self.width == other.width
            && self.height == other.height
            && self.support == other.support
            && self.values_ut.len() == other.values_ut.len()
            && self
                .values_ut
                .iter()
                .zip(&other.values_ut)
                .all(|(a, b)| a[0].to_bits() == b[0].to_bits() && a[1].to_bits() == b[1].to_bits())
    }
}

/// Whether a node with this value and support byte counts as covered.
#[inline]
fn is_valid_covered(value_ut: [f32; 2], support: u8) -> bool {
    support != SUPPORT_UNCOVERED && value_ut[0].is_finite() && value_ut[1].is_finite()
}

impl MagMap {
    /// An all-uncovered map of `width × height` nodes. `width` and `height` must be at
    /// least 2 (a bilinear cell needs four nodes) and the resolution positive and finite.
    pub fn new(
        origin_x_m: f64,
        origin_y_m: f64,
        resolution_m: f64,
        width: usize,
        height: usize,
    ) -> Result<Self, MapError> {
        check_geometry(origin_x_m, origin_y_m, resolution_m, width, height)?;
        let n = width * height;
        Ok(Self {
            origin_x_m,
            origin_y_m,
            resolution_m,
            width,
            height,
            values_ut: vec![UNCOVERED_VALUE; n],
            support: vec![SUPPORT_UNCOVERED; n],
        })
    }

    /// A fully covered map whose node values come from `field(x_m, y_m)`; support is 0
    /// (a real sample at every node). Nodes where `field` is not finite stay uncovered.
    /// Useful for analytic fields and tests.
    pub fn from_fn(
        origin_x_m: f64,
        origin_y_m: f64,
        resolution_m: f64,
        width: usize,
        height: usize,
        mut field: impl FnMut(f64, f64) -> [f32; 2],
    ) -> Result<Self, MapError> {
        let mut map = Self::new(origin_x_m, origin_y_m, resolution_m, width, height)?;
        for j in 0..height {
            for i in 0..width {
                let (x, y) = map.node_position(i, j);
                map.set_node(i, j, field(x, y), 0);
            }
        }
        Ok(map)
    }

    /// Rebuild a map from its parts (used by the file loader); checks that sizes agree.
    /// Nodes with a non-finite value or support [`SUPPORT_UNCOVERED`] become uncovered
    /// (value `NaN`, support [`SUPPORT_UNCOVERED`]).
    pub fn from_parts(
        origin_x_m: f64,
        origin_y_m: f64,
        resolution_m: f64,
        width: usize,
        height: usize,
        values_ut: Vec<[f32; 2]>,
        support: Vec<u8>,
    ) -> Result<Self, MapError> {
        check_geometry(origin_x_m, origin_y_m, resolution_m, width, height)?;
        let n = width * height;
        if values_ut.len() != n || support.len() != n {
            return Err(MapError::InvalidGeometry(format!(
                "{width} x {height} nodes need {n} values and support bytes, got {} and {}",
                values_ut.len(),
                support.len()
            )));
        }
        let mut values_ut = values_ut;
        let mut support = support;
        for (value, s) in values_ut.iter_mut().zip(support.iter_mut()) {
            if !is_valid_covered(*value, *s) {
                *value = UNCOVERED_VALUE;
                *s = SUPPORT_UNCOVERED;
            }
        }
        Ok(Self {
            origin_x_m,
            origin_y_m,
            resolution_m,
            width,
            height,
            values_ut,
            support,
        })
    }

    /// x of node column 0, metres.
    pub fn origin_x_m(&self) -> f64 {
        self.origin_x_m
    }
    /// y of node row 0, metres.
    pub fn origin_y_m(&self) -> f64 {
        self.origin_y_m
    }
    /// Node spacing, metres.
    pub fn resolution_m(&self) -> f64 {
        self.resolution_m
    }
    /// Number of node columns (along x).
    pub fn width(&self) -> usize {
        self.width
    }
    /// Number of node rows (along y).
    pub fn height(&self) -> usize {
        self.height
    }
    /// All node values, row by row (`NaN` at uncovered nodes).
    pub fn values_ut(&self) -> &[[f32; 2]] {
        &self.values_ut
    }
    /// All support bytes, row by row.
    pub fn support(&self) -> &[u8] {
        &self.support
    }

    /// Map-frame position of node `(i, j)`.
    #[inline]
    pub fn node_position(&self, i: usize, j: usize) -> (f64, f64) {
        (
            self.origin_x_m + i as f64 * self.resolution_m,
            self.origin_y_m + j as f64 * self.resolution_m,
        )
    }

    /// Value and support byte of node `(i, j)`, or `None` outside the grid.
    #[inline]
    pub fn node(&self, i: usize, j: usize) -> Option<([f32; 2], u8)> {
        if i < self.width && j < self.height {
            let k = j * self.width + i;
            Some((self.values_ut[k], self.support[k]))
        } else {
            None
        }
    }

    /// Whether node `(i, j)` exists and is covered.
    #[inline]
    pub fn is_covered(&self, i: usize, j: usize) -> bool {
        matches!(self.node(i, j), Some((_, s)) if s != SUPPORT_UNCOVERED)
    }

    /// Set node `(i, j)`; out-of-grid indices are ignored. Support
    /// [`SUPPORT_UNCOVERED`] or a non-finite value makes the node uncovered.
    #[inline]
    pub fn set_node(&mut self, i: usize, j: usize, value_ut: [f32; 2], support: u8) {
        if i < self.width && j < self.height {
            let k = j * self.width + i;
            if is_valid_covered(value_ut, support) {
                self.values_ut[k] = value_ut;
                self.support[k] = support;
            } else {
                self.values_ut[k] = UNCOVERED_VALUE;
                self.support[k] = SUPPORT_UNCOVERED;
            }
        }
    }

    /// Fraction of nodes that are covered.
    pub fn covered_fraction(&self) -> f64 {
        let covered = self
            .support
            .iter()
            .filter(|&&s| s != SUPPORT_UNCOVERED)
            .count();
        covered as f64 / self.support.len() as f64
    }

    /// The covered node nearest to `(x_m, y_m)` within the square of half-width
    /// `radius_m` about it (at most 1000 cells; a node in its corners can be up to
    /// √2 · `radius_m` away), as its map-frame position; the point itself when
    /// [`MagMap::sample`] has a value there; `None` when the square holds no covered
    /// node. Searches square rings of nodes outwards from the nearest node and stops once
    /// no farther ring can hold a closer one. (Clipping to the circle instead changes 33
    /// of the 228 walks of the `xtask cv` folds through the walkable-area constraint,
    /// with the same sum of MM/INS means, 11.87 m: measured in session 8, not adopted.)
    pub fn nearest_covered(&self, x_m: f64, y_m: f64, radius_m: f64) -> Option<(f64, f64)> {
        if self.sample(x_m, y_m).is_some() {
            return Some((x_m, y_m));
        }
        let res = self.resolution_m;
        let ci = ((x_m - self.origin_x_m) / res).round() as i64;
        let cj = ((y_m - self.origin_y_m) / res).round() as i64;
        let rings = (radius_m / res).ceil().clamp(0.0, 1000.0) as i64;
        let mut best: Option<((f64, f64), f64)> = None;
        for ring in 1..=rings {
            // Every node of this ring is at least (ring - 1) cells away.
            if best.is_some_and(|(_, d)| d <= (ring - 1) as f64 * res) {
                break;
            }
            for dj in -ring..=ring {
                // The ring's border only: its top and bottom rows whole, its sides' ends.
                let step = if dj.abs() == ring { 1 } else { 2 * ring };
                let mut di = -ring;
                while di <= ring {
                    let (i, j) = (ci + di, cj + dj);
                    if i >= 0 && j >= 0 && self.is_covered(i as usize, j as usize) {
                        let (x, y) = self.node_position(i as usize, j as usize);
                        let d = (x - x_m).hypot(y - y_m);
                        if best.is_none_or(|(_, b)| d < b) {
                            best = Some(((x, y), d));
                        }
                    }
                    di += step;
                }
            }
        }
        best.map(|(q, _)| q)
    }

    /// Map-frame extent `(x_min, y_min, x_max, y_max)` of the node lattice, metres.
    pub fn extent_m(&self) -> (f64, f64, f64, f64) {
        let (x1, y1) = self.node_position(self.width - 1, self.height - 1);
        (self.origin_x_m, self.origin_y_m, x1, y1)
    }

    /// Bilinear value (eq. 13) and gradient (eqs. 14-15) at `(x_m, y_m)` from the four
    /// surrounding nodes, or `None` if the point is outside the lattice, not finite, or
    /// any of the four nodes is uncovered. Points on the lattice's edges and corners are
    /// inside; a point on an interior node line belongs to the cell above / to the right
    /// (so its gradient is that cell's).
    ///
    /// This is the project's only interpolation routine.
    #[inline]
    pub fn sample(&self, x_m: f64, y_m: f64) -> Option<Sample> {
        let inv_res = 1.0 / self.resolution_m;
        let fx = (x_m - self.origin_x_m) * inv_res;
        let fy = (y_m - self.origin_y_m) * inv_res;
        // Sizes are below 2^28 (MAX_NODES): exact through i64, whose conversion to f64 is
        // one instruction (usize's is not).
        let max_x = (self.width as i64 - 1) as f64;
        let max_y = (self.height as i64 - 1) as f64;
        // Also rejects NaN: every comparison with NaN is false. A point within
        // EDGE_TOLERANCE cells of the lattice's edge is inside (so the position of an edge
        // node, computed in floating point, always samples).
        if !(fx >= -EDGE_TOLERANCE
            && fy >= -EDGE_TOLERANCE
            && fx <= max_x + EDGE_TOLERANCE
            && fy <= max_y + EDGE_TOLERANCE)
        {
            return None;
        }
        // Cell indices; a tiny negative truncates to 0, and a point on the last node line
        // uses the last cell. (u32, which holds every index below MAX_NODES: its
        // saturating conversion from the range-checked f64 is shorter than i64's.)
        let i = (fx as u32).min(self.width as u32 - 2);
        let j = (fy as u32).min(self.height as u32 - 2);
        // u, v: position inside the cell in [0, 1] (x - x0)/(x1 - x0), (y - y0)/(y1 - y0).
        let u = (fx - i as f64) as f32;
        let v = (fy - j as f64) as f32;
        let w = self.width;
        let k00 = j as usize * w + i as usize;
        // The cell's two value rows. Uncovered nodes hold NaN (see the type's invariant),
        // so only values are read: NaN in any of the four nodes makes the result NaN,
        // checked below.
        let (row0, row1) = self.values_ut.get(k00..)?.split_at_checked(w)?;
        let (&[m00, m10, ..], &[m01, m11, ..]) = (row0, row1) else {
            return None;
        };
        let inv_res = inv_res as f32;
        let mut value = [0.0f32; 2];
        let mut grad = [[0.0f32; 2]; 2];
        for c in 0..2 {
            let dx0 = m10[c] - m00[c]; // along y = y0
            let dx1 = m11[c] - m01[c]; // along y = y1
            let bottom = m00[c] + u * dx0;
            let top = m01[c] + u * dx1;
            let dy = top - bottom; // = (1 - u)(m01 - m00) + u (m11 - m10)
            value[c] = bottom + v * dy; // eq. 13
            grad[c][0] = (dx0 + v * (dx1 - dx0)) * inv_res; // eq. 14
            grad[c][1] = dy * inv_res; // eq. 15
        }
        // Both finite exactly when both differences are zero (inf - inf and NaN give NaN);
        // shorter than two `is_finite` tests.
        #[allow(clippy::eq_op)]
        let finite = (value[0] - value[0]) + (value[1] - value[1]) == 0.0;
        if !finite {
            return None;
        }
        Some(Sample { value, grad })
    }
}

pub(crate) fn check_geometry(
    origin_x_m: f64,
    origin_y_m: f64,
    resolution_m: f64,
    width: usize,
    height: usize,
) -> Result<(), MapError> {
    if !(resolution_m.is_finite() && resolution_m > 0.0) {
        return Err(MapError::InvalidGeometry(format!(
            "resolution must be positive and finite, got {resolution_m}"
        )));
    }
    if !(origin_x_m.is_finite() && origin_y_m.is_finite()) {
        return Err(MapError::InvalidGeometry(
            "origin must be finite".to_string(),
        ));
    }
    if width < 2 || height < 2 {
        return Err(MapError::InvalidGeometry(format!(
            "a map needs at least 2 x 2 nodes, got {width} x {height}"
        )));
    }
    match width.checked_mul(height) {
        Some(n) if n <= MAX_NODES => Ok(()),
        _ => Err(MapError::InvalidGeometry(format!(
            "{width} x {height} nodes exceed the limit of {MAX_NODES}"
        ))),
    }
}

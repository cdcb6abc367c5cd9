//! Synthetic buildings: an analytic magnetic field (the Earth's field plus the anomalies of
//! steel structure), a walkable floor plan, survey and test walk plans inside it, and a
//! hand-held calibration motion of the phone.
//!
//! The field is a sum of point dipoles and uniformly, axially magnetised rods, so it is
//! exact at any 3D point: steel columns on a grid (a rod along the axis for the induced
//! and remanent axial magnetisation, plus a chain of transverse dipoles), beams along the
//! grid lines under the floor slab and under the ceiling (the same construction), the
//! slab's reinforcement as a jittered grid of dipoles just below the floor, and a few
//! stronger random dipoles (machines, pipes) under the floor and above the ceiling.
//! Everything is seeded and deterministic.
//!
//! Three buildings in the spirit of Kuang et al. (2018): [`Building::office_a`] (a narrow
//! corridor with rooms, ~300 m² walkable, steep gradients), [`Building::lobby_b`]
//! (~800 m², gentler) and [`Building::mall_c`] (~3800 m² floor, gentlest).

use std::f64::consts::PI;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use serde::{Deserialize, Serialize};

use crate::path::{dist, wrap};
use crate::sensors::{ImuErrors, MagErrors, Trajectory};
use crate::walk::{c_nb_from_euler, mat_mul, so3_log, transpose, GaitParams, KinSample, Leg};
use crate::walk::{Walk, WalkPlan};
use crate::SimError;

/// µ0 / 4π in µT·m/A: the field of a dipole of `m` A·m² at `r` metres is
/// `MU0_4PI_UT * (3 (m·r̂) r̂ - m) / r³` µT.
pub const MU0_4PI_UT: f64 = 0.1;

/// The Earth's (main, regional) field at the building.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct EarthField {
    /// Total intensity, µT.
    pub total_ut: f64,
    /// Inclination (dip below the horizontal), degrees.
    pub inclination_deg: f64,
    /// Declination of magnetic north from the map's +y axis, degrees, positive toward +x
    /// (east).
    pub declination_deg: f64,
}

impl EarthField {
    /// 50 µT at 60° inclination, magnetic north along the map's +y.
    pub fn standard() -> Self {
        Self {
            total_ut: 50.0,
            inclination_deg: 60.0,
            declination_deg: 0.0,
        }
    }

    /// The field vector in ENU (map) axes, µT: `[0, 25, -43.3]` for [`EarthField::standard`].
    pub fn enu_ut(&self) -> [f64; 3] {
        let inc = self.inclination_deg.to_radians();
        let dec = self.declination_deg.to_radians();
        let h = self.total_ut * inc.cos();
        [h * dec.sin(), h * dec.cos(), -self.total_ut * inc.sin()]
    }
}

/// A point magnetic dipole.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Dipole {
    /// Position, map metres (z above the floor).
    pub pos_m: [f64; 3],
    /// Moment, A·m², ENU axes.
    pub moment_am2: [f64; 3],
}

/// A straight rod uniformly magnetised along its axis: equivalent to two magnetic charges
/// `±moment_per_m_a` at its ends (`+` at `to_m`: the moment points from `from_m` to `to_m`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Rod {
    /// One end, map metres.
    pub from_m: [f64; 3],
    /// Other end, map metres.
    pub to_m: [f64; 3],
    /// Magnetic moment per unit length along `from -> to`, A·m²/m (= A).
    pub moment_per_m_a: f64,
}

/// The true field of a building: Earth's field plus dipoles and rods.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FieldModel {
    /// Earth's field.
    pub earth: EarthField,
    /// Point dipoles.
    pub dipoles: Vec<Dipole>,
    /// Axially magnetised rods.
    pub rods: Vec<Rod>,
}

impl FieldModel {
    /// Anomaly (field minus the Earth's field) at `p_m`, ENU µT.
    pub fn anomaly_enu_ut(&self, p_m: [f64; 3]) -> [f64; 3] {
        let mut b = [0.0f64; 3];
        for d in &self.dipoles {
            let r = [
                p_m[0] - d.pos_m[0],
                p_m[1] - d.pos_m[1],
                p_m[2] - d.pos_m[2],
            ];
            let r2 = (r[0] * r[0] + r[1] * r[1] + r[2] * r[2]).max(1e-6);
            let inv_r = 1.0 / r2.sqrt();
            let inv_r3 = inv_r * inv_r * inv_r;
            let m = d.moment_am2;
            let mr = (m[0] * r[0] + m[1] * r[1] + m[2] * r[2]) * 3.0 * inv_r3 / r2;
            for k in 0..3 {
                b[k] += mr * r[k] - m[k] * inv_r3;
            }
        }
        for rod in &self.rods {
            let q = rod.moment_per_m_a;
            for (end, sign) in [(rod.to_m, 1.0), (rod.from_m, -1.0)] {
                let r = [p_m[0] - end[0], p_m[1] - end[1], p_m[2] - end[2]];
                let r2 = (r[0] * r[0] + r[1] * r[1] + r[2] * r[2]).max(1e-6);
                let s = sign * q / (r2 * r2.sqrt());
                for k in 0..3 {
                    b[k] += s * r[k];
                }
            }
        }
        b.map(|x| x * MU0_4PI_UT)
    }

    /// Total field at `p_m`, ENU µT.
    pub fn field_enu_ut(&self, p_m: [f64; 3]) -> [f64; 3] {
        let e = self.earth.enu_ut();
        let a = self.anomaly_enu_ut(p_m);
        [e[0] + a[0], e[1] + a[1], e[2] + a[2]]
    }
}

/// The features of a field vector: `[|B|, m_h, m_v]` with `m_h` the horizontal magnitude
/// and `m_v` the vertical (up) component, µT.
pub fn field_features(b_enu_ut: [f64; 3]) -> [f64; 3] {
    let h = (b_enu_ut[0] * b_enu_ut[0] + b_enu_ut[1] * b_enu_ut[1]).sqrt();
    [(h * h + b_enu_ut[2] * b_enu_ut[2]).sqrt(), h, b_enu_ut[2]]
}

/// An axis-aligned rectangle, map metres.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Rect {
    /// Lower-left corner.
    pub min_m: [f64; 2],
    /// Upper-right corner.
    pub max_m: [f64; 2],
}

impl Rect {
    /// A rectangle from its corner coordinates.
    pub const fn new(x0: f64, y0: f64, x1: f64, y1: f64) -> Self {
        Self {
            min_m: [x0, y0],
            max_m: [x1, y1],
        }
    }

    /// Whether `p` lies inside (boundary included).
    pub fn contains(&self, p: [f64; 2]) -> bool {
        p[0] >= self.min_m[0]
            && p[0] <= self.max_m[0]
            && p[1] >= self.min_m[1]
            && p[1] <= self.max_m[1]
    }

    /// Width (x) and height (y), metres.
    pub fn size_m(&self) -> [f64; 2] {
        [self.max_m[0] - self.min_m[0], self.max_m[1] - self.min_m[1]]
    }
}

/// A circular obstacle (a column standing in an open area).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Hole {
    /// Centre, map metres.
    pub center_m: [f64; 2],
    /// Radius, metres.
    pub radius_m: f64,
}

/// Where a person can walk: a union of rectangles (rooms, corridors, doors) minus holes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct WalkableArea {
    /// The rectangles; survey lines are laid per rectangle, those narrower than 1 m
    /// (doors) get none.
    pub rects: Vec<Rect>,
    /// Obstacles inside the rectangles.
    pub holes: Vec<Hole>,
}

impl WalkableArea {
    /// Whether `p` is walkable.
    pub fn contains(&self, p: [f64; 2]) -> bool {
        self.rects.iter().any(|r| r.contains(p))
            && !self.holes.iter().any(|h| dist(h.center_m, p) < h.radius_m)
    }

    /// Whether `p` and the 8 points around it at `margin_m` are walkable (a person's
    /// body at `p` clears every wall by about `margin_m`).
    pub fn contains_with_margin(&self, p: [f64; 2], margin_m: f64) -> bool {
        if !self.contains(p) {
            return false;
        }
        (0..8).all(|k| {
            let a = k as f64 * PI / 4.0;
            self.contains([p[0] + margin_m * a.cos(), p[1] + margin_m * a.sin()])
        })
    }

    /// Whether the straight segment `a -> b` stays walkable with `margin_m` (checked
    /// every 0.1 m).
    pub fn segment_clear(&self, a: [f64; 2], b: [f64; 2], margin_m: f64) -> bool {
        let n = (dist(a, b) / 0.1).ceil().max(1.0) as usize;
        (0..=n).all(|k| {
            let u = k as f64 / n as f64;
            self.contains_with_margin(
                [a[0] + u * (b[0] - a[0]), a[1] + u * (b[1] - a[1])],
                margin_m,
            )
        })
    }

    /// Bounding box of the rectangles.
    pub fn bounds(&self) -> Rect {
        let mut b = Rect::new(
            f64::INFINITY,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::NEG_INFINITY,
        );
        for r in &self.rects {
            b.min_m[0] = b.min_m[0].min(r.min_m[0]);
            b.min_m[1] = b.min_m[1].min(r.min_m[1]);
            b.max_m[0] = b.max_m[0].max(r.max_m[0]);
            b.max_m[1] = b.max_m[1].max(r.max_m[1]);
        }
        b
    }

    /// Walkable points on a regular grid of `step_m` (cell centres), row by row.
    pub fn grid_points(&self, step_m: f64) -> Vec<[f64; 2]> {
        let b = self.bounds();
        let nx = (b.size_m()[0] / step_m).floor() as usize;
        let ny = (b.size_m()[1] / step_m).floor() as usize;
        let mut out = Vec::new();
        for j in 0..ny {
            for i in 0..nx {
                let p = [
                    b.min_m[0] + (i as f64 + 0.5) * step_m,
                    b.min_m[1] + (j as f64 + 0.5) * step_m,
                ];
                if self.contains(p) {
                    out.push(p);
                }
            }
        }
        out
    }

    /// Walkable area, m² (counted on a 0.1 m grid).
    pub fn area_m2(&self) -> f64 {
        self.grid_points(0.1).len() as f64 * 0.01
    }
}

/// The steel structure and other magnetic sources of a building, as parameters.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StructureSpec {
    /// x of the column lines, metres; a column stands at every (x, y) of the two grids.
    pub grid_x_m: Vec<f64>,
    /// y of the column lines, metres.
    pub grid_y_m: Vec<f64>,
    /// Columns run from this depth (foundation) ...
    pub column_bottom_z_m: f64,
    /// ... to this height (they continue through the storey above).
    pub column_top_z_m: f64,
    /// Induced axial moment per metre of a column in the Earth's field (scaled by the
    /// cosine between the axis and the field), A.
    pub column_axial_a: f64,
    /// Standard deviation of a column's remanent axial moment per metre, A.
    pub column_remanent_a: f64,
    /// Standard deviation of the transverse dipoles along a column (per element), A·m².
    pub column_transverse_am2: f64,
    /// Beams along the grid lines at these heights (under the slab, under the ceiling).
    pub beam_z_m: Vec<f64>,
    /// Induced axial moment per metre of a beam (scaled by the cosine), A.
    pub beam_axial_a: f64,
    /// Remanent axial moment per metre (σ, per bay), A.
    pub beam_remanent_a: f64,
    /// Transverse dipoles along a beam (σ, per element), A·m².
    pub beam_transverse_am2: f64,
    /// Spacing of the transverse dipoles along columns and beams, metres.
    pub member_dipole_spacing_m: f64,
    /// Secondary beams (joists) along x under the slab, this far apart in y, metres;
    /// 0 = none. Their transverse magnetisation is coherent along 3 m pieces, so they give
    /// elongated east-west anomalies.
    pub joist_spacing_m: f64,
    /// Joists along y instead of x.
    pub joists_along_y: bool,
    /// Height of the joists, metres (negative: under the floor).
    pub joist_z_m: f64,
    /// Coherent transverse moment per metre of a joist bay (σ per axis in the y-z plane),
    /// A·m²/m.
    pub joist_transverse_am2_m: f64,
    /// Slab reinforcement: grid spacing of its dipoles, metres (jittered by ±40 %).
    pub slab_spacing_m: f64,
    /// Depth range of the slab dipoles, metres (z below the floor, negative).
    pub slab_z_m: [f64; 2],
    /// Induced moment of a slab dipole along the Earth's field, A·m².
    pub slab_induced_am2: f64,
    /// Remanent moment of a slab dipole (σ per axis), A·m².
    pub slab_remanent_am2: f64,
    /// Number of extra random dipoles (machines, pipes).
    pub extra_count: usize,
    /// Their moment range, A·m².
    pub extra_moment_am2: [f64; 2],
    /// Their depth range below the floor, metres (negative).
    pub extra_below_z_m: [f64; 2],
    /// Their height range above the ceiling level, metres.
    pub extra_above_z_m: [f64; 2],
    /// Sources are laid over the map extent grown by this margin, metres.
    pub border_m: f64,
    /// Radius kept clear around a column standing in a walkable area, metres.
    pub column_clearance_m: f64,
    /// Every moment above is multiplied by this (the calibration knob of the anomaly's
    /// strength).
    pub moment_scale: f64,
}

/// Field statistics measured at phone height over the walkable area.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct FieldStats {
    /// Height of the measurement, metres.
    pub height_m: f64,
    /// Spatial standard deviation of `[|B|, m_h, m_v]`, µT.
    pub std_ut: [f64; 3],
    /// Mean of `[|B|, m_h, m_v]`, µT.
    pub mean_ut: [f64; 3],
    /// Correlation length of `[|B|, m_h, m_v]`: lag at which the autocorrelation along
    /// straight lines falls to 1/e, metres.
    pub corr_length_m: [f64; 3],
    /// RMS of the along-line derivative of `[|B|, m_h, m_v]`, µT/m.
    pub grad_rms_ut_m: [f64; 3],
    /// Largest anomaly magnitude seen, µT.
    pub max_anomaly_ut: f64,
    /// Grid points used for std and mean.
    pub n_points: usize,
    /// Random lines used for the correlation length.
    pub n_lines: usize,
}

/// A synthetic building.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Building {
    /// Short name (`A`, `B`, `C`).
    pub name: String,
    /// What it is.
    pub description: String,
    /// Seed of the random parts.
    pub seed: u64,
    /// Map extent (the floor plate), metres.
    pub extent: Rect,
    /// Ceiling height, metres.
    pub ceiling_z_m: f64,
    /// Where people walk.
    pub walkable: WalkableArea,
    /// Both sides of every door, in pairs `(2k, 2k + 1)`: test walks aim at them now and
    /// then and, standing at one, usually go through to the other.
    pub portals_m: Vec<[f64; 2]>,
    /// Survey line spacing, metres.
    pub survey_spacing_m: f64,
    /// The structure the sources were made from.
    pub structure: StructureSpec,
    /// The exact field.
    pub field: FieldModel,
}

/// The seed of a building whose committed seed is `base`, re-seeded with `field_seed`:
/// `base` itself for field seed 0, else `base` with `field_seed` in the upper 32 bits (a
/// different seed for every field seed below 2³², none of them another building's).
pub fn reseeded(base: u64, field_seed: u64) -> u64 {
    base ^ (field_seed << 32)
}

/// Clearance from walls kept by walks, metres.
pub const WALL_MARGIN_M: f64 = 0.3;

/// Survey lines end this far before the end of their zone, metres.
pub const LINE_END_M: f64 = 0.5;

fn round_to(x: f64, step: f64) -> f64 {
    (x / step).round() * step
}

fn round3(p: [f64; 3], step: f64) -> [f64; 3] {
    p.map(|x| round_to(x, step))
}

impl Building {
    /// Builds a building from its plan and structure: lays out the sources (seeded) and
    /// adds a hole around every column that stands in a walkable area.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        name: &str,
        description: &str,
        seed: u64,
        extent: Rect,
        ceiling_z_m: f64,
        mut walkable: WalkableArea,
        portals_m: Vec<[f64; 2]>,
        earth: EarthField,
        structure: StructureSpec,
    ) -> Self {
        let field = lay_sources(seed, &extent, ceiling_z_m, earth, &structure);
        for &x in &structure.grid_x_m {
            for &y in &structure.grid_y_m {
                if walkable.rects.iter().any(|r| r.contains([x, y])) {
                    walkable.holes.push(Hole {
                        center_m: [x, y],
                        radius_m: structure.column_clearance_m,
                    });
                }
            }
        }
        Self {
            name: name.into(),
            description: description.into(),
            seed,
            extent,
            ceiling_z_m,
            walkable,
            portals_m,
            survey_spacing_m: 1.0,
            structure,
            field,
        }
    }

    /// Building A: an office floor of 30 m x 12 m, a 2 m corridor along its length (plan x
    /// = magnetic north) with five rooms off it; columns in the corridor walls; shallow
    /// slab steel and joists across the corridor every 1.2 m. Steep gradients (anomaly
    /// std ~8-10 µT).
    pub fn office_a() -> Self {
        Self::office_a_with_field_seed(0)
    }

    /// Building A with another layout of its steel: the same plan and structure spec,
    /// the seed [`reseeded`]`(0xA, field_seed)` (field seed 0 is the committed building).
    pub fn office_a_with_field_seed(field_seed: u64) -> Self {
        let rects = vec![
            Rect::new(0.0, 5.0, 30.0, 7.0), // corridor
            Rect::new(0.3, 0.3, 9.8, 4.8),
            Rect::new(10.2, 0.3, 19.8, 4.8),
            Rect::new(20.2, 0.3, 29.7, 4.8),
            Rect::new(0.3, 7.2, 14.8, 11.7),
            Rect::new(15.2, 7.2, 29.7, 11.7),
            // doors
            Rect::new(2.5, 4.7, 3.5, 5.1),
            Rect::new(12.5, 4.7, 13.5, 5.1),
            Rect::new(25.5, 4.7, 26.5, 5.1),
            Rect::new(3.5, 6.9, 4.5, 7.3),
            Rect::new(18.5, 6.9, 19.5, 7.3),
        ];
        // Both sides of every door, in pairs.
        let portals = vec![
            [3.0, 5.6],
            [3.0, 4.2],
            [13.0, 5.6],
            [13.0, 4.2],
            [26.0, 5.6],
            [26.0, 4.2],
            [4.0, 6.4],
            [4.0, 7.8],
            [19.0, 6.4],
            [19.0, 7.8],
        ];
        let structure = StructureSpec {
            grid_x_m: vec![0.0, 7.5, 15.0, 22.5, 30.0],
            grid_y_m: vec![0.1, 4.9, 7.1, 11.9],
            column_bottom_z_m: -0.6,
            column_top_z_m: 6.0,
            column_axial_a: 30.0,
            column_remanent_a: 15.0,
            column_transverse_am2: 1.5,
            beam_z_m: vec![-0.35, 3.0],
            beam_axial_a: 12.0,
            beam_remanent_a: 8.0,
            beam_transverse_am2: 3.0,
            member_dipole_spacing_m: 0.5,
            joist_spacing_m: 1.2,
            joists_along_y: true,
            joist_z_m: -0.3,
            joist_transverse_am2_m: 8.0,
            slab_spacing_m: 0.8,
            slab_z_m: [-0.3, -0.05],
            slab_induced_am2: 1.0,
            slab_remanent_am2: 1.5,
            extra_count: 8,
            extra_moment_am2: [10.0, 40.0],
            extra_below_z_m: [-1.0, -0.4],
            extra_above_z_m: [0.2, 0.6],
            border_m: 3.0,
            column_clearance_m: 0.6,
            moment_scale: 8.8,
        };
        Self::new(
            "A",
            "office: 30 m x 12 m floor, 2 m corridor with five rooms, columns in the corridor walls",
            reseeded(0xA, field_seed),
            Rect::new(0.0, 0.0, 30.0, 12.0),
            3.0,
            WalkableArea {
                rects,
                holes: vec![],
            },
            portals,
            EarthField { declination_deg: 90.0, ..EarthField::standard() },
            structure,
        )
    }

    /// Building B: a 40 m x 20 m lobby, one open hall with three free-standing columns,
    /// east-west joists every 1.5 m under the slab; gentler field (anomaly std ~5-6 µT).
    pub fn lobby_b() -> Self {
        Self::lobby_b_with_field_seed(0)
    }

    /// Building B with another layout of its steel: the same plan and structure spec,
    /// the seed [`reseeded`]`(0xB, field_seed)` (field seed 0 is the committed building).
    pub fn lobby_b_with_field_seed(field_seed: u64) -> Self {
        let structure = StructureSpec {
            grid_x_m: vec![0.0, 10.0, 20.0, 30.0, 40.0],
            grid_y_m: vec![0.0, 10.0, 20.0],
            column_bottom_z_m: -1.0,
            column_top_z_m: 9.0,
            column_axial_a: 30.0,
            column_remanent_a: 15.0,
            column_transverse_am2: 5.0,
            beam_z_m: vec![-0.6, 4.5],
            beam_axial_a: 12.0,
            beam_remanent_a: 8.0,
            beam_transverse_am2: 4.0,
            member_dipole_spacing_m: 0.5,
            joist_spacing_m: 1.5,
            joists_along_y: false,
            joist_z_m: -0.35,
            joist_transverse_am2_m: 7.0,
            slab_spacing_m: 1.0,
            slab_z_m: [-0.45, -0.15],
            slab_induced_am2: 1.0,
            slab_remanent_am2: 1.0,
            extra_count: 10,
            extra_moment_am2: [10.0, 50.0],
            extra_below_z_m: [-1.5, -0.6],
            extra_above_z_m: [0.2, 0.8],
            border_m: 3.0,
            column_clearance_m: 0.6,
            moment_scale: 8.15,
        };
        Self::new(
            "B",
            "lobby: 40 m x 20 m open hall, three free-standing columns",
            reseeded(0xB, field_seed),
            Rect::new(0.0, 0.0, 40.0, 20.0),
            4.5,
            WalkableArea {
                rects: vec![Rect::new(0.5, 0.5, 39.5, 19.5)],
                holes: vec![],
            },
            vec![],
            EarthField {
                declination_deg: 12.0,
                ..EarthField::standard()
            },
            structure,
        )
    }

    /// Building C: a 76 m x 50 m shopping mall (3800 m²): an 8 m east-west concourse, two
    /// 6 m north-south concourses and a central atrium between shops; deep slab steel,
    /// gentlest field (anomaly std ~3-4 µT).
    pub fn mall_c() -> Self {
        Self::mall_c_with_field_seed(0)
    }

    /// Building C with another layout of its steel: the same plan and structure spec,
    /// the seed [`reseeded`]`(0xC, field_seed)` (field seed 0 is the committed building).
    pub fn mall_c_with_field_seed(field_seed: u64) -> Self {
        let rects = vec![
            Rect::new(0.5, 21.0, 75.5, 29.0), // east-west concourse
            Rect::new(12.0, 0.5, 18.0, 21.0),
            Rect::new(12.0, 29.0, 18.0, 49.5),
            Rect::new(58.0, 0.5, 64.0, 21.0),
            Rect::new(58.0, 29.0, 64.0, 49.5),
            Rect::new(28.0, 14.0, 48.0, 21.0), // atrium
            Rect::new(28.0, 29.0, 48.0, 36.0),
        ];
        let structure = StructureSpec {
            grid_x_m: vec![
                0.0, 8.0, 15.0, 23.0, 30.5, 38.0, 45.5, 53.0, 61.0, 68.0, 76.0,
            ],
            grid_y_m: vec![0.0, 8.5, 17.0, 25.0, 33.0, 41.5, 50.0],
            column_bottom_z_m: -1.5,
            column_top_z_m: 12.0,
            column_axial_a: 25.0,
            column_remanent_a: 12.0,
            column_transverse_am2: 5.0,
            beam_z_m: vec![-0.9, 5.0],
            beam_axial_a: 10.0,
            beam_remanent_a: 6.0,
            beam_transverse_am2: 4.0,
            member_dipole_spacing_m: 0.6,
            joist_spacing_m: 0.0,
            joists_along_y: false,
            joist_z_m: 0.0,
            joist_transverse_am2_m: 0.0,
            slab_spacing_m: 1.2,
            slab_z_m: [-0.7, -0.3],
            slab_induced_am2: 1.0,
            slab_remanent_am2: 4.0,
            extra_count: 25,
            extra_moment_am2: [10.0, 60.0],
            extra_below_z_m: [-2.0, -0.9],
            extra_above_z_m: [0.3, 1.0],
            border_m: 3.0,
            column_clearance_m: 0.6,
            moment_scale: 11.8,
        };
        Self::new(
            "C",
            "shopping mall: 76 m x 50 m floor, 8 m concourse, two 6 m cross concourses, central atrium",
            reseeded(0xC, field_seed),
            Rect::new(0.0, 0.0, 76.0, 50.0),
            5.0,
            WalkableArea {
                rects,
                holes: vec![],
            },
            vec![],
            EarthField {
                declination_deg: -25.0,
                ..EarthField::standard()
            },
            structure,
        )
    }

    /// The three buildings, A, B, C.
    pub fn all() -> Vec<Building> {
        Self::all_with_field_seed(0)
    }

    /// The three buildings re-seeded with `field_seed` (0: [`Building::all`]): new steel
    /// layouts, hence new fields, on the same plans and structure specs (the calibrated
    /// `moment_scale` included).
    pub fn all_with_field_seed(field_seed: u64) -> Vec<Building> {
        vec![
            Self::office_a_with_field_seed(field_seed),
            Self::lobby_b_with_field_seed(field_seed),
            Self::mall_c_with_field_seed(field_seed),
        ]
    }

    /// True field at `p_m`, ENU µT.
    pub fn field_enu_ut(&self, p_m: [f64; 3]) -> [f64; 3] {
        self.field.field_enu_ut(p_m)
    }
}

/// Lays out the sources of `s` over `extent`.
fn lay_sources(
    seed: u64,
    extent: &Rect,
    ceiling_z_m: f64,
    earth: EarthField,
    s: &StructureSpec,
) -> FieldModel {
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x5eed_b01d);
    let unit = Normal::new(0.0, 1.0).expect("unit normal");
    let e = earth.enu_ut();
    let e_norm = (e[0] * e[0] + e[1] * e[1] + e[2] * e[2]).sqrt().max(1e-9);
    let e_hat = e.map(|x| x / e_norm);
    let ms = s.moment_scale;
    let mut dipoles = Vec::new();
    let mut rods = Vec::new();
    const POS_STEP: f64 = 1e-3;
    const MOM_STEP: f64 = 1e-3;

    // A member (column or beam) from a to b: axial rod + transverse dipole chain.
    let member = |a: [f64; 3],
                  b: [f64; 3],
                  axial_a: f64,
                  remanent_a: f64,
                  transverse_am2: f64,
                  rng: &mut ChaCha8Rng,
                  dipoles: &mut Vec<Dipole>,
                  rods: &mut Vec<Rod>| {
        let d = [b[0] - a[0], b[1] - a[1], b[2] - a[2]];
        let len = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
        if len < 1e-9 {
            return;
        }
        let t = d.map(|x| x / len);
        let cos = t[0] * e_hat[0] + t[1] * e_hat[1] + t[2] * e_hat[2];
        let q = ms * (axial_a * cos + remanent_a * unit.sample(rng));
        rods.push(Rod {
            from_m: round3(a, POS_STEP),
            to_m: round3(b, POS_STEP),
            moment_per_m_a: round_to(q, MOM_STEP),
        });
        let n = (len / s.member_dipole_spacing_m).round().max(1.0) as usize;
        let seg = len / n as f64;
        for k in 0..n {
            let u = (k as f64 + 0.5) / n as f64;
            let p = [a[0] + u * d[0], a[1] + u * d[1], a[2] + u * d[2]];
            // Random moment with its axial part removed (that is in the rod).
            let mut m = [0; 3].map(|_| ms * transverse_am2 * seg * unit.sample(rng));
            let ma = m[0] * t[0] + m[1] * t[1] + m[2] * t[2];
            for k in 0..3 {
                m[k] -= ma * t[k];
            }
            dipoles.push(Dipole {
                pos_m: round3(p, POS_STEP),
                moment_am2: round3(m, MOM_STEP),
            });
        }
    };

    for &x in &s.grid_x_m {
        for &y in &s.grid_y_m {
            member(
                [x, y, s.column_bottom_z_m],
                [x, y, s.column_top_z_m],
                s.column_axial_a,
                s.column_remanent_a,
                s.column_transverse_am2,
                &mut rng,
                &mut dipoles,
                &mut rods,
            );
        }
    }
    for &z in &s.beam_z_m {
        for &y in &s.grid_y_m {
            for w in s.grid_x_m.windows(2) {
                member(
                    [w[0], y, z],
                    [w[1], y, z],
                    s.beam_axial_a,
                    s.beam_remanent_a,
                    s.beam_transverse_am2,
                    &mut rng,
                    &mut dipoles,
                    &mut rods,
                );
            }
        }
        for &x in &s.grid_x_m {
            for w in s.grid_y_m.windows(2) {
                member(
                    [x, w[0], z],
                    [x, w[1], z],
                    s.beam_axial_a,
                    s.beam_remanent_a,
                    s.beam_transverse_am2,
                    &mut rng,
                    &mut dipoles,
                    &mut rods,
                );
            }
        }
    }
    let (x0, y0) = (extent.min_m[0] - s.border_m, extent.min_m[1] - s.border_m);
    let (x1, y1) = (extent.max_m[0] + s.border_m, extent.max_m[1] + s.border_m);
    // Joists (own random stream, so that the other sources do not depend on them).
    if s.joist_spacing_m > 0.0 {
        let mut jr = ChaCha8Rng::seed_from_u64(seed ^ 0x0001_5715);
        // Pieces of JOIST_PIECE_M, each with its own coherent moment, staggered per row.
        const JOIST_PIECE_M: f64 = 4.5;
        // Laid out along x; `swap` turns the layout by 90° (joists along y).
        let swap = s.joists_along_y;
        let (u0, u1, v0, v1) = if swap {
            (y0, y1, x0, x1)
        } else {
            (x0, x1, y0, y1)
        };
        let n_j = ((v1 - v0) / s.joist_spacing_m).floor() as usize;
        for j in 0..=n_j {
            let y = v0 + j as f64 * s.joist_spacing_m;
            let mut xs: Vec<f64> = vec![u0];
            let mut x = u0 + JOIST_PIECE_M * jr.random_range(0.3..1.0);
            while x < u1 {
                xs.push(x);
                x += JOIST_PIECE_M;
            }
            xs.push(u1);
            for w in xs.windows(2) {
                let len = w[1] - w[0];
                let m_t = [0.0, 1.0, 2.0].map(|k| {
                    if k == 0.0 {
                        0.0
                    } else {
                        ms * s.joist_transverse_am2_m * unit.sample(&mut jr)
                    }
                });
                let n = (len / s.member_dipole_spacing_m).round().max(1.0) as usize;
                let seg = len / n as f64;
                for k in 0..n {
                    let x = w[0] + (k as f64 + 0.5) * seg;
                    // 20 % element-to-element variation on the coherent moment.
                    let mut m = m_t.map(|c| c * seg * (1.0 + 0.2 * unit.sample(&mut jr)));
                    let mut pos = [x, y, s.joist_z_m];
                    if swap {
                        pos.swap(0, 1);
                        m.swap(0, 1);
                    }
                    dipoles.push(Dipole {
                        pos_m: round3(pos, POS_STEP),
                        moment_am2: round3(m, MOM_STEP),
                    });
                }
            }
        }
    }
    // Slab reinforcement.
    let sp = s.slab_spacing_m;
    let nx = ((x1 - x0) / sp).round() as usize;
    let ny = ((y1 - y0) / sp).round() as usize;
    for j in 0..=ny {
        for i in 0..=nx {
            let p = [
                x0 + i as f64 * sp + 0.4 * sp * rng.random_range(-1.0..1.0),
                y0 + j as f64 * sp + 0.4 * sp * rng.random_range(-1.0..1.0),
                rng.random_range(s.slab_z_m[0]..s.slab_z_m[1]),
            ];
            let m = [0, 1, 2].map(|k| {
                ms * (s.slab_induced_am2 * e_hat[k] + s.slab_remanent_am2 * unit.sample(&mut rng))
            });
            dipoles.push(Dipole {
                pos_m: round3(p, POS_STEP),
                moment_am2: round3(m, MOM_STEP),
            });
        }
    }
    // Machines and pipes, below the floor and above the ceiling.
    for k in 0..s.extra_count {
        let z = if k % 2 == 0 {
            rng.random_range(s.extra_below_z_m[0]..s.extra_below_z_m[1])
        } else {
            ceiling_z_m + rng.random_range(s.extra_above_z_m[0]..s.extra_above_z_m[1])
        };
        let p = [
            rng.random_range(extent.min_m[0]..extent.max_m[0]),
            rng.random_range(extent.min_m[1]..extent.max_m[1]),
            z,
        ];
        let dir = [0; 3].map(|_| unit.sample(&mut rng));
        let n = (dir[0] * dir[0] + dir[1] * dir[1] + dir[2] * dir[2])
            .sqrt()
            .max(1e-9);
        let mag = ms * rng.random_range(s.extra_moment_am2[0]..s.extra_moment_am2[1]);
        dipoles.push(Dipole {
            pos_m: round3(p, POS_STEP),
            moment_am2: round3(dir.map(|d| d / n * mag), MOM_STEP),
        });
    }
    FieldModel {
        earth,
        dipoles,
        rods,
    }
}

/// Measures the field statistics of `b` at `height_m` over the part of the walkable area
/// a phone can reach (at least [`WALL_MARGIN_M`] from walls and columns): mean and std of
/// `[|B|, m_h, m_v]` on a `grid_step_m` grid, and the correlation length from the
/// autocorrelation along `n_lines` random straight lines (seeded) through it.
pub fn field_stats(
    b: &Building,
    height_m: f64,
    grid_step_m: f64,
    n_lines: usize,
    seed: u64,
) -> FieldStats {
    let reach = |p: [f64; 2]| b.walkable.contains_with_margin(p, WALL_MARGIN_M);
    let pts: Vec<[f64; 2]> = b
        .walkable
        .grid_points(grid_step_m)
        .into_iter()
        .filter(|p| reach(*p))
        .collect();
    let mut sum = [0.0f64; 3];
    let mut sum2 = [0.0f64; 3];
    let mut max_anomaly = 0.0f64;
    for p in &pts {
        let q = [p[0], p[1], height_m];
        let a = b.field.anomaly_enu_ut(q);
        max_anomaly = max_anomaly.max((a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt());
        let f = field_features(b.field.field_enu_ut(q));
        for k in 0..3 {
            sum[k] += f[k];
            sum2[k] += f[k] * f[k];
        }
    }
    let n = pts.len().max(1) as f64;
    let mean = [0, 1, 2].map(|k| sum[k] / n);
    let var = [0, 1, 2].map(|k| (sum2[k] / n - mean[k] * mean[k]).max(0.0));

    // Random lines.
    const STEP_M: f64 = 0.05;
    const MAX_LAG: usize = 100; // 5 m
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut acf = vec![[0.0f64; 3]; MAX_LAG + 1];
    let mut acf_n = vec![0usize; MAX_LAG + 1];
    let mut grad2 = [0.0f64; 3];
    let mut grad_n = 0usize;
    let mut lines = 0usize;
    let bounds = b.walkable.bounds();
    let mut attempts = 0usize;
    while lines < n_lines && attempts < n_lines * 50 {
        attempts += 1;
        let p0 = [
            rng.random_range(bounds.min_m[0]..bounds.max_m[0]),
            rng.random_range(bounds.min_m[1]..bounds.max_m[1]),
        ];
        if !reach(p0) {
            continue;
        }
        let a = rng.random_range(0.0..PI);
        let d = [a.cos(), a.sin()];
        // Extend both ways while walkable, up to 10 m each way.
        let reach = |sign: f64| -> f64 {
            let mut s = 0.0;
            while s < 10.0
                && reach([
                    p0[0] + sign * (s + STEP_M) * d[0],
                    p0[1] + sign * (s + STEP_M) * d[1],
                ])
            {
                s += STEP_M;
            }
            s
        };
        let (back, fwd) = (reach(-1.0), reach(1.0));
        let len = back + fwd;
        if len < 2.0 {
            continue;
        }
        lines += 1;
        let m = (len / STEP_M).floor() as usize + 1;
        let vals: Vec<[f64; 3]> = (0..m)
            .map(|i| {
                let s = -back + i as f64 * STEP_M;
                let f = field_features(b.field.field_enu_ut([
                    p0[0] + s * d[0],
                    p0[1] + s * d[1],
                    height_m,
                ]));
                [f[0] - mean[0], f[1] - mean[1], f[2] - mean[2]]
            })
            .collect();
        for lag in 0..=MAX_LAG.min(m - 1) {
            for i in 0..m - lag {
                for k in 0..3 {
                    acf[lag][k] += vals[i][k] * vals[i + lag][k];
                }
            }
            acf_n[lag] += m - lag;
        }
        for w in vals.windows(2) {
            for k in 0..3 {
                let g = (w[1][k] - w[0][k]) / STEP_M;
                grad2[k] += g * g;
            }
            grad_n += 1;
        }
    }
    let mut corr = [f64::NAN; 3];
    for (k, c) in corr.iter_mut().enumerate() {
        let r = |lag: usize| acf[lag][k] / acf_n[lag].max(1) as f64 / var[k].max(1e-12);
        let target = (-1.0f64).exp();
        let usable = acf_n.iter().take_while(|&&n| n > 0).count();
        for lag in 1..usable {
            let (r0, r1) = (r(lag - 1), r(lag));
            if r1 < target {
                let u = if r0 > r1 {
                    (r0 - target) / (r0 - r1)
                } else {
                    0.0
                };
                *c = ((lag - 1) as f64 + u) * STEP_M;
                break;
            }
        }
    }
    FieldStats {
        height_m,
        std_ut: var.map(f64::sqrt),
        mean_ut: mean,
        corr_length_m: corr,
        grad_rms_ut_m: grad2.map(|g| (g / grad_n.max(1) as f64).sqrt()),
        max_anomaly_ut: max_anomaly,
        n_points: pts.len(),
        n_lines: lines,
    }
}

/// What a surveyor's mark records.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum MarkKind {
    /// Walked past the mark (the instant the body crosses the line through it
    /// perpendicular to `dir`).
    Pass {
        /// Walking direction at the mark (unit vector).
        dir: [f64; 2],
    },
    /// Stopped on the mark (the instant the walker stands still).
    Arrive,
    /// Left the mark (the instant the walker starts walking again).
    Depart,
}

/// A survey mark: a known floor point and how the surveyor met it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Mark {
    /// Mark position, map metres.
    pub pos_m: [f64; 2],
    /// How it was met.
    pub kind: MarkKind,
}

/// One survey walk: lines of one zone of the floor plan, walked in a serpentine.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SurveyPlan {
    /// Index of the zone (walkable rectangle) it covers.
    pub zone: usize,
    /// The plan.
    pub plan: WalkPlan,
    /// The marks, in the order they are met.
    pub marks: Vec<Mark>,
    /// Length of the survey lines in it, metres.
    pub line_length_m: f64,
}

/// A test walk and the instant it starts moving (ground truth starts there; the stand
/// before is for alignment).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TestPlan {
    /// The plan.
    pub plan: WalkPlan,
    /// Time the walker starts walking, seconds.
    pub walk_start_s: f64,
}

/// The surveyor's gait: a steady 1.1 m/s.
pub fn survey_gait() -> GaitParams {
    GaitParams {
        speed_m_s: 1.1,
        step_freq_hz: 1.75,
        ..GaitParams::default()
    }
}

fn unit2(d: [f64; 2]) -> [f64; 2] {
    let n = (d[0] * d[0] + d[1] * d[1]).sqrt().max(1e-12);
    [d[0] / n, d[1] / n]
}

/// Marks every at most `spacing_m` along the polyline (vertices included), all `Pass`
/// except none at the ends (the caller adds `Arrive`/`Depart` there).
fn pass_marks(poly: &[[f64; 2]], spacing_m: f64) -> Vec<Mark> {
    let mut out = Vec::new();
    for (i, w) in poly.windows(2).enumerate() {
        let d = unit2([w[1][0] - w[0][0], w[1][1] - w[0][1]]);
        let n = (dist(w[0], w[1]) / spacing_m).ceil().max(1.0) as usize;
        for k in 1..=n {
            let u = k as f64 / n as f64;
            let p = [
                w[0][0] + u * (w[1][0] - w[0][0]),
                w[0][1] + u * (w[1][1] - w[0][1]),
            ];
            if i + 2 == poly.len() && k == n {
                break; // line end
            }
            // At a vertex, the direction that bisects the corner.
            let dir = if k == n {
                let nx = poly[i + 2];
                let d2 = unit2([nx[0] - w[1][0], nx[1] - w[1][1]]);
                unit2([d[0] + d2[0], d[1] + d2[1]])
            } else {
                d
            };
            out.push(Mark {
                pos_m: p,
                kind: MarkKind::Pass { dir },
            });
        }
    }
    out
}

impl Building {
    /// Survey lines of zone `z` (a walkable rectangle): parallel to its long side,
    /// `survey_spacing_m` apart and centred across it, ending [`LINE_END_M`] before
    /// its ends, with a diamond detour round every column in the way. Zones
    /// narrower than 1 m (doors) have none.
    pub fn survey_lines(&self, z: usize) -> Result<Vec<Vec<[f64; 2]>>, SimError> {
        let r = self.walkable.rects[z];
        let [w, h] = r.size_m();
        if w.min(h) < 1.0 {
            return Ok(Vec::new());
        }
        let along_x = w >= h;
        let across = if along_x { h } else { w };
        let sp = self.survey_spacing_m;
        let n = (across / sp).round().max(1.0) as usize;
        let first = (across - (n - 1) as f64 * sp) / 2.0;
        let mut lines = Vec::new();
        for k in 0..n {
            let off = first + k as f64 * sp;
            let (a, b) = if along_x {
                (
                    [r.min_m[0] + LINE_END_M, r.min_m[1] + off],
                    [r.max_m[0] - LINE_END_M, r.min_m[1] + off],
                )
            } else {
                (
                    [r.min_m[0] + off, r.min_m[1] + LINE_END_M],
                    [r.min_m[0] + off, r.max_m[1] - LINE_END_M],
                )
            };
            lines.push(self.detour_line(a, b)?);
        }
        Ok(lines)
    }

    fn detour_line(&self, a: [f64; 2], b: [f64; 2]) -> Result<Vec<[f64; 2]>, SimError> {
        let d = unit2([b[0] - a[0], b[1] - a[1]]);
        let nrm = [-d[1], d[0]];
        let len = dist(a, b);
        const REACH_M: f64 = 1.5;
        let mut hits: Vec<(f64, f64, f64)> = Vec::new(); // (along, signed offset, radius)
        for hole in &self.walkable.holes {
            let c = [hole.center_m[0] - a[0], hole.center_m[1] - a[1]];
            let along = c[0] * d[0] + c[1] * d[1];
            let off = c[0] * nrm[0] + c[1] * nrm[1];
            if off.abs() < hole.radius_m + 0.35 && along > -REACH_M && along < len + REACH_M {
                hits.push((along, off, hole.radius_m));
            }
        }
        hits.sort_by(|x, y| x.0.total_cmp(&y.0));
        let mut poly = vec![a];
        for (along, off, _) in hits {
            if along - REACH_M < 0.5 || along + REACH_M > len - 0.5 {
                return Err(SimError::InvalidPlan(format!(
                    "building {}: a column is too close to the end of a survey line",
                    self.name
                )));
            }
            let at = |s: f64, o: f64| [a[0] + s * d[0] + o * nrm[0], a[1] + s * d[1] + o * nrm[1]];
            let side = if off > 0.0 { -1.0 } else { 1.0 };
            let mut ok = false;
            for sgn in [side, -side] {
                let p0 = at(along - REACH_M, 0.0);
                let p1 = at(along, sgn * REACH_M);
                let p2 = at(along + REACH_M, 0.0);
                if self.walkable.segment_clear(p0, p1, WALL_MARGIN_M)
                    && self.walkable.segment_clear(p1, p2, WALL_MARGIN_M)
                {
                    poly.extend([p0, p1, p2]);
                    ok = true;
                    break;
                }
            }
            if !ok {
                return Err(SimError::InvalidPlan(format!(
                    "building {}: no room to walk round a column on a survey line",
                    self.name
                )));
            }
        }
        poly.push(b);
        Ok(poly)
    }

    /// The survey walks: zone by zone, the zone's lines walked in a serpentine, split into
    /// walks of at most about `max_length_m` of line each. A walk starts with a 5 s stand on
    /// its first mark (alignment), stops 1 s on every line end, steps over to the next
    /// line, stops 0.5 s, and walks it back; marks every at most 3 m and at the line ends.
    pub fn survey_plans(&self, max_length_m: f64) -> Result<Vec<SurveyPlan>, SimError> {
        let mut out = Vec::new();
        for z in 0..self.walkable.rects.len() {
            let lines = self.survey_lines(z)?;
            if lines.is_empty() {
                continue;
            }
            let poly_len = |p: &Vec<[f64; 2]>| p.windows(2).map(|w| dist(w[0], w[1])).sum::<f64>();
            let total: f64 = lines.iter().map(poly_len).sum();
            let n_walks = (total / max_length_m).ceil().max(1.0) as usize;
            let per = lines.len().div_ceil(n_walks);
            for chunk in lines.chunks(per) {
                let mut legs = vec![Leg::Stand { duration_s: 5.0 }];
                let mut marks = Vec::new();
                let mut line_len = 0.0;
                let start = chunk[0][0];
                for (i, line) in chunk.iter().enumerate() {
                    let mut poly = line.clone();
                    if i % 2 == 1 {
                        poly.reverse();
                    }
                    line_len += poly_len(&poly);
                    if i > 0 {
                        // Step over from the previous line's end to this line's start.
                        legs.push(Leg::Walk { to_m: poly[0] });
                        marks.push(Mark {
                            pos_m: poly[0],
                            kind: MarkKind::Arrive,
                        });
                        legs.push(Leg::Stand { duration_s: 0.5 });
                    } else {
                        marks.push(Mark {
                            pos_m: poly[0],
                            kind: MarkKind::Arrive,
                        });
                    }
                    marks.push(Mark {
                        pos_m: poly[0],
                        kind: MarkKind::Depart,
                    });
                    marks.extend(pass_marks(&poly, 3.0));
                    for p in &poly[1..] {
                        legs.push(Leg::Walk { to_m: *p });
                    }
                    let end = *poly.last().expect("a line has two ends");
                    marks.push(Mark {
                        pos_m: end,
                        kind: MarkKind::Arrive,
                    });
                    let last = i + 1 == chunk.len();
                    legs.push(Leg::Stand {
                        duration_s: if last { 2.0 } else { 1.0 },
                    });
                    if !last {
                        marks.push(Mark {
                            pos_m: end,
                            kind: MarkKind::Depart,
                        });
                    }
                }
                out.push(SurveyPlan {
                    zone: z,
                    plan: WalkPlan {
                        start_m: start,
                        start_heading_rad: None,
                        legs,
                    },
                    marks,
                    line_length_m: line_len,
                });
            }
        }
        Ok(out)
    }

    /// A test walk of about `length_m` that wanders freely through the walkable area:
    /// straight legs of 2.5-25 m between random points (and now and then through a door),
    /// turning at each, stopping 2-6 s now and then, sometimes turning right round. It
    /// starts with an 8-12 s stand (alignment) and a first leg of at least 6 m, and ends
    /// with a 3 s stand. Seeded; the rounded corners are checked to stay clear of walls.
    pub fn test_plan(
        &self,
        length_m: f64,
        gait: &GaitParams,
        seed: u64,
    ) -> Result<TestPlan, SimError> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let bounds = self.walkable.bounds();
        let wa = &self.walkable;
        for _attempt in 0..200 {
            let random_point = |rng: &mut ChaCha8Rng, margin: f64| -> Option<[f64; 2]> {
                for _ in 0..1000 {
                    let p = [
                        rng.random_range(bounds.min_m[0]..bounds.max_m[0]),
                        rng.random_range(bounds.min_m[1]..bounds.max_m[1]),
                    ];
                    if wa.contains_with_margin(p, margin) {
                        return Some(p);
                    }
                }
                None
            };
            let Some(start) = random_point(&mut rng, 0.6) else {
                break;
            };
            let stand0 = rng.random_range(8.0..12.0);
            let mut legs = vec![Leg::Stand { duration_s: stand0 }];
            let mut pos = start;
            let mut prev_dir: Option<f64> = None;
            let mut walked = 0.0;
            let mut at_door: Option<[f64; 2]> = None; // the other side, if standing in a doorway
            while walked < length_m {
                let mut next = None;
                for _ in 0..300 {
                    let q = if let (Some(other), true) = (at_door, rng.random_bool(0.7)) {
                        other
                    } else if !self.portals_m.is_empty() && rng.random_bool(0.2) {
                        self.portals_m[rng.random_range(0..self.portals_m.len())]
                    } else {
                        match random_point(&mut rng, 0.5) {
                            Some(q) => q,
                            None => continue,
                        }
                    };
                    let d = dist(pos, q);
                    let min_len = if prev_dir.is_none() { 6.0 } else { 2.5 };
                    if d < min_len || d > 25.0 {
                        continue;
                    }
                    let dir = (q[1] - pos[1]).atan2(q[0] - pos[0]);
                    if let Some(pd) = prev_dir {
                        if wrap(dir - pd).abs() > 150f64.to_radians() && !rng.random_bool(0.15) {
                            continue;
                        }
                    }
                    if !wa.segment_clear(pos, q, 0.4) {
                        continue;
                    }
                    next = Some((q, dir, d));
                    break;
                }
                let Some((q, dir, d)) = next else {
                    break;
                };
                legs.push(Leg::Walk { to_m: q });
                at_door = self.door_partner(q);
                pos = q;
                prev_dir = Some(dir);
                walked += d;
                if rng.random_bool(0.12) {
                    legs.push(Leg::Stand {
                        duration_s: rng.random_range(2.0..6.0),
                    });
                }
            }
            if walked < 0.9 * length_m {
                continue;
            }
            legs.push(Leg::Stand { duration_s: 3.0 });
            let plan = WalkPlan {
                start_m: start,
                start_heading_rad: None,
                legs,
            };
            let walk = Walk::new(&plan, gait)?;
            let n = (walk.duration_s() * 10.0) as usize;
            let inside = (0..=n).all(|k| {
                let p = walk.state_at(k as f64 * 0.1).pos_n_m;
                wa.contains_with_margin([p[0], p[1]], 0.15)
            });
            if inside {
                return Ok(TestPlan {
                    plan,
                    walk_start_s: stand0,
                });
            }
        }
        Err(SimError::InvalidPlan(format!(
            "building {}: no test walk of {length_m} m found",
            self.name
        )))
    }

    /// If `p` is one side of a door (a portal pair), the other side.
    fn door_partner(&self, p: [f64; 2]) -> Option<[f64; 2]> {
        let k = self.portals_m.iter().position(|q| dist(*q, p) < 1e-9)?;
        // Portals come in pairs: (0, 1), (2, 3), ...
        self.portals_m
            .get(k ^ 1)
            .copied()
            .filter(|_| self.portals_m.len() % 2 == 0)
    }
}

/// The times at which the marks are met on `walk` (in order), found on the exact
/// trajectory to 1e-6 s.
pub fn mark_times(walk: &Walk, marks: &[Mark]) -> Result<Vec<f64>, SimError> {
    const DT: f64 = 0.02;
    let end = walk.duration_s();
    let mut t = 0.0f64;
    let mut out = Vec::with_capacity(marks.len());
    for (i, m) in marks.iter().enumerate() {
        let cond = |s: &KinSample| -> bool {
            let p = [s.pos_n_m[0], s.pos_n_m[1]];
            match m.kind {
                MarkKind::Pass { dir } => {
                    dist(p, m.pos_m) < 1.0
                        && (p[0] - m.pos_m[0]) * dir[0] + (p[1] - m.pos_m[1]) * dir[1] >= 0.0
                }
                MarkKind::Arrive => !s.walking && dist(p, m.pos_m) < 1e-3,
                MarkKind::Depart => s.walking && dist(p, m.pos_m) < 0.2,
            }
        };
        let mut found = None;
        if cond(&walk.state_at(t)) {
            found = Some(t);
        } else {
            let mut s = t;
            while s < end {
                let s1 = (s + DT).min(end);
                if cond(&walk.state_at(s1)) {
                    let (mut lo, mut hi) = (s, s1);
                    for _ in 0..40 {
                        let mid = 0.5 * (lo + hi);
                        if cond(&walk.state_at(mid)) {
                            hi = mid;
                        } else {
                            lo = mid;
                        }
                    }
                    found = Some(hi);
                    break;
                }
                s = s1;
            }
        }
        let Some(tm) = found else {
            return Err(SimError::InvalidPlan(format!(
                "mark {i} at {:?} is never reached",
                m.pos_m
            )));
        };
        out.push(tm);
        t = tm;
    }
    Ok(out)
}

/// The phone turned through many orientations in the hand while its user stands still:
/// a still start and end, then three full turns of yaw with pitch swinging ±75° and roll
/// ±150°, plus a few centimetres of hand motion. For magnetometer (hard-iron)
/// calibration logs.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CalibrationMotion {
    /// Mean phone position, map metres.
    pub pos_m: [f64; 3],
    /// Total duration, seconds.
    pub duration_s: f64,
    /// Still time at the start and at the end, seconds.
    pub still_s: f64,
    /// Initial yaw (ENU angle of the phone's top), rad.
    pub yaw0_rad: f64,
}

impl CalibrationMotion {
    /// 60 s with 5 s still at each end, at 1.2 m height.
    pub fn standard() -> Self {
        Self {
            pos_m: [0.0, 0.0, 1.2],
            duration_s: 60.0,
            still_s: 5.0,
            yaw0_rad: PI / 2.0,
        }
    }

    fn pose(&self, t: f64) -> ([f64; 3], [[f64; 3]; 3]) {
        let active = (self.duration_s - 2.0 * self.still_s).max(1e-6);
        let u = ((t - self.still_s) / active).clamp(0.0, 1.0);
        let env = (PI * u).sin().powi(2);
        let yaw = self.yaw0_rad + 3.0 * 2.0 * PI * (u - (2.0 * PI * u).sin() / (2.0 * PI));
        let pitch = 0.2 * env + 75f64.to_radians() * env * (2.0 * PI * 5.0 * u).sin();
        let roll = 150f64.to_radians() * env * (2.0 * PI * 3.5 * u + 0.4).sin();
        let p = [
            self.pos_m[0] + 0.05 * env * (2.0 * PI * 4.0 * u).sin(),
            self.pos_m[1] + 0.04 * env * (2.0 * PI * 3.0 * u).cos() - 0.04 * env,
            self.pos_m[2] + 0.06 * env * (2.0 * PI * 2.5 * u).sin(),
        ];
        (p, c_nb_from_euler(yaw, pitch, roll))
    }
}

impl Trajectory for CalibrationMotion {
    fn duration_s(&self) -> f64 {
        self.duration_s
    }

    fn state_at(&self, t_s: f64) -> KinSample {
        let h = 1e-3;
        let (p0, c0) = self.pose(t_s);
        let (pm, cm) = self.pose(t_s - h);
        let (pp, cp) = self.pose(t_s + h);
        let mut vel = [0.0; 3];
        let mut acc = [0.0; 3];
        for k in 0..3 {
            vel[k] = (pp[k] - pm[k]) / (2.0 * h);
            acc[k] = (pp[k] - 2.0 * p0[k] + pm[k]) / (h * h);
        }
        let omega = so3_log(&mat_mul(&transpose(&cm), &cp)).map(|w| w / (2.0 * h));
        // Heading of the phone's top (body +y) projected on the floor.
        let heading = c0[1][1].atan2(c0[0][1]);
        KinSample {
            t_s,
            pos_n_m: p0,
            vel_n_m_s: vel,
            acc_n_m_s2: acc,
            c_nb: c0,
            omega_b_rad_s: omega,
            heading_rad: heading,
            walking: false,
        }
    }
}

/// A phone: its name and sensor error models.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PhoneProfile {
    /// Name, e.g. `midrange-1`.
    pub name: String,
    /// Gyroscope and accelerometer errors.
    pub imu: ImuErrors,
    /// Magnetometer errors.
    pub mag: MagErrors,
}

impl PhoneProfile {
    /// The two phones of the synthetic fixtures: `midrange-1` ([`ImuErrors::midrange`]
    /// and [`MagErrors::midrange`] as they are) and `midrange-2` (other biases and hard
    /// iron, 30 % more gyro and accelerometer noise, 0.5 µT magnetometer noise). IMU at
    /// 100 Hz, magnetometer at 50 Hz.
    pub fn fixtures() -> Vec<PhoneProfile> {
        let p1 = PhoneProfile {
            name: "midrange-1".into(),
            imu: ImuErrors::midrange(100.0, 101),
            mag: MagErrors::midrange(50.0, 201),
        };
        let mut imu2 = ImuErrors::midrange(100.0, 102);
        imu2.gyro_noise_rad_s_sqrt_hz *= 1.3;
        imu2.accel_noise_m_s2_sqrt_hz *= 1.3;
        let mut mag2 = MagErrors::midrange(50.0, 202);
        mag2.noise_ut = 0.5;
        let p2 = PhoneProfile {
            name: "midrange-2".into(),
            imu: imu2,
            mag: mag2,
        };
        vec![p1, p2]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn earth_field_is_50_ut_at_60_degrees() {
        let e = EarthField::standard().enu_ut();
        assert!(
            (e[0]).abs() < 1e-12 && (e[1] - 25.0).abs() < 1e-9 && (e[2] + 43.30127).abs() < 1e-4
        );
    }

    #[test]
    fn dipole_and_rod_fields_match_closed_forms() {
        // A dipole along z, seen on its axis: B = 2 k m / r³.
        let f = FieldModel {
            earth: EarthField::standard(),
            dipoles: vec![Dipole {
                pos_m: [0.0, 0.0, 0.0],
                moment_am2: [0.0, 0.0, 10.0],
            }],
            rods: vec![],
        };
        let b = f.anomaly_enu_ut([0.0, 0.0, 2.0]);
        assert!((b[2] - 2.0 * MU0_4PI_UT * 10.0 / 8.0).abs() < 1e-12 && b[0].abs() < 1e-15);
        // A long rod looks like a dipole of moment q L from far away.
        let rod = FieldModel {
            earth: EarthField::standard(),
            dipoles: vec![],
            rods: vec![Rod {
                from_m: [0.0, 0.0, -0.005],
                to_m: [0.0, 0.0, 0.005],
                moment_per_m_a: 1000.0,
            }],
        };
        let br = rod.anomaly_enu_ut([0.0, 0.0, 2.0]);
        assert!((br[2] - b[2]).abs() / b[2] < 1e-4, "{br:?} vs {b:?}");
        // Off-axis too: compare at a generic point.
        let p = [0.7, -1.1, 1.3];
        let (x, y) = (f.anomaly_enu_ut(p), rod.anomaly_enu_ut(p));
        for k in 0..3 {
            assert!(
                (x[k] - y[k]).abs() < 1e-4 * x[2].abs().max(1e-3),
                "{x:?} vs {y:?}"
            );
        }
    }

    /// The calibration bands of the synthetic buildings: spatial std of `|B|` at phone
    /// height within the target band (A 8-10, B 5-6, C 3-4 µT) and of `m_h`, `m_v` within
    /// 10 % of it, correlation lengths within 0.5-2 m.
    #[test]
    fn buildings_have_the_target_field_statistics() {
        let bands = [("A", 8.0, 10.0), ("B", 5.0, 6.0), ("C", 3.0, 4.0)];
        for (b, (name, lo, hi)) in Building::all().iter().zip(bands) {
            assert_eq!(b.name, name);
            let s = field_stats(b, 1.2, 0.5, 100, 99);
            assert!(s.n_points > 500 && s.n_lines == 100, "{s:?}");
            assert!(
                (lo..=hi).contains(&s.std_ut[0]),
                "{name}: |B| std {:?}",
                s.std_ut
            );
            for k in 1..3 {
                assert!(
                    (0.9 * lo..=1.1 * hi).contains(&s.std_ut[k]),
                    "{name}: std {:?}",
                    s.std_ut
                );
            }
            for c in s.corr_length_m {
                assert!(
                    (0.5..=2.0).contains(&c),
                    "{name}: correlation lengths {:?}",
                    s.corr_length_m
                );
            }
        }
    }

    /// Field seed 0 is the committed building; another field seed keeps the plan, the
    /// structure spec and (within 2 %) the source counts and lays the sources out anew (another field),
    /// and two field seeds give two fields.
    #[test]
    fn a_field_seed_relays_the_sources_on_the_same_plan() {
        assert_eq!(Building::all_with_field_seed(0), Building::all());
        assert_eq!(Building::lobby_b_with_field_seed(0), Building::lobby_b());
        assert_eq!(reseeded(0xB, 0), 0xB);
        for (b0, b1) in Building::all().iter().zip(Building::all_with_field_seed(1)) {
            let b2 = Building::all_with_field_seed(2)
                .into_iter()
                .find(|b| b.name == b0.name)
                .unwrap();
            assert_eq!(b1.name, b0.name);
            assert_ne!(b1.seed, b0.seed);
            assert_eq!(
                (&b1.walkable, &b1.structure, &b1.portals_m, b1.extent),
                (&b0.walkable, &b0.structure, &b0.portals_m, b0.extent)
            );
            assert_eq!(b1.field.earth, b0.field.earth);
            // The same structure: about as many sources (the slab grid's jitter and the
            // members' random dipole chains move a few in or out).
            let near = |a: usize, b: usize| (a as f64 - b as f64).abs() <= 0.02 * b as f64;
            assert!(near(b1.field.dipoles.len(), b0.field.dipoles.len()));
            assert!(near(b1.field.rods.len(), b0.field.rods.len()));
            // Another field at phone height: the anomalies differ by several µT.
            let diff = |x: &Building, y: &Building| {
                let pts = x.walkable.grid_points(2.0);
                let d2: f64 = pts
                    .iter()
                    .map(|p| {
                        let (fa, fb) = (
                            x.field_enu_ut([p[0], p[1], 1.2]),
                            y.field_enu_ut([p[0], p[1], 1.2]),
                        );
                        (0..3).map(|k| (fa[k] - fb[k]).powi(2)).sum::<f64>()
                    })
                    .sum();
                (d2 / pts.len() as f64).sqrt()
            };
            assert!(diff(b0, &b1) > 2.0, "{}: {}", b0.name, diff(b0, &b1));
            assert!(diff(&b1, &b2) > 2.0, "{}: {}", b0.name, diff(&b1, &b2));
        }
    }

    #[test]
    fn survey_lines_cover_the_zones_and_avoid_columns() {
        let b = Building::lobby_b();
        let plans = b.survey_plans(300.0).unwrap();
        let total: f64 = plans.iter().map(|p| p.line_length_m).sum();
        assert!(
            total > 0.9 * b.walkable.area_m2() / b.survey_spacing_m,
            "{total}"
        );
        let p = &plans[1];
        let walk = Walk::new(&p.plan, &survey_gait()).unwrap();
        let times = mark_times(&walk, &p.marks).unwrap();
        assert!(times.windows(2).all(|w| w[1] >= w[0]));
        for (m, t) in p.marks.iter().zip(&times) {
            let s = walk.state_at(*t).pos_n_m;
            assert!(
                dist([s[0], s[1]], m.pos_m) < 0.35,
                "mark {m:?} at {t}: {s:?}"
            );
        }
        let n = (walk.duration_s() * 10.0) as usize;
        for k in 0..=n {
            let s = walk.state_at(k as f64 * 0.1).pos_n_m;
            assert!(b.walkable.contains_with_margin([s[0], s[1]], 0.15), "{s:?}");
        }
    }

    #[test]
    fn test_walks_stay_inside_and_have_the_asked_length() {
        let b = Building::office_a();
        let gait = GaitParams::default();
        let t = b.test_plan(120.0, &gait, 5).unwrap();
        let walk = Walk::new(&t.plan, &gait).unwrap();
        assert!(
            (walk.distance_m() - 120.0).abs() < 30.0,
            "{}",
            walk.distance_m()
        );
        assert!(!walk.state_at(t.walk_start_s - 0.01).walking);
        assert!(walk.state_at(t.walk_start_s + 0.5).walking);
        assert_eq!(t, b.test_plan(120.0, &gait, 5).unwrap());
    }

    #[test]
    fn calibration_motion_turns_the_phone_everywhere() {
        let c = CalibrationMotion::standard();
        // The body z axis (out of the screen) should point into most octants.
        let mut seen = [false; 8];
        for k in 0..600 {
            let s = c.state_at(k as f64 * 0.1);
            let z = [s.c_nb[0][2], s.c_nb[1][2], s.c_nb[2][2]];
            let o =
                (z[0] > 0.0) as usize | ((z[1] > 0.0) as usize) << 1 | ((z[2] > 0.0) as usize) << 2;
            seen[o] = true;
        }
        assert!(seen.iter().all(|&x| x), "{seen:?}");
        assert!(c.state_at(1.0).omega_b_rad_s.iter().all(|w| w.abs() < 1e-9));
    }
}

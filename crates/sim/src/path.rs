//! Planar paths made of straight lines and circular arcs, looked up by distance.

use std::f64::consts::PI;

/// One primitive of a path.
#[derive(Debug, Clone, Copy)]
enum Piece {
    Line {
        start: [f64; 2],
        heading_rad: f64,
    },
    /// A corner whose curvature rises and falls smoothly (`kappa(u) ∝ 1 - cos(2 pi u / L)`),
    /// so that heading rate is continuous: no jumps in the phone's velocity from gait
    /// offsets that turn with the heading.
    Corner {
        start: [f64; 2],
        start_heading_rad: f64,
        turn_rad: f64,
        length_m: f64,
    },
}

impl Piece {
    fn heading_at(&self, ds: f64) -> f64 {
        match *self {
            Piece::Line { heading_rad, .. } => heading_rad,
            Piece::Corner {
                start_heading_rad,
                turn_rad,
                length_m,
                ..
            } => {
                let x = ds / length_m;
                start_heading_rad + turn_rad * (x - (2.0 * PI * x).sin() / (2.0 * PI))
            }
        }
    }

    fn position_at(&self, ds: f64) -> [f64; 2] {
        match *self {
            Piece::Line { start, heading_rad } => [
                start[0] + heading_rad.cos() * ds,
                start[1] + heading_rad.sin() * ds,
            ],
            Piece::Corner { start, .. } => {
                // Gauss-Legendre quadrature of the unit tangent over [0, ds].
                let (mut x, mut y) = (0.0, 0.0);
                for (node, weight) in GAUSS_LEGENDRE_16 {
                    let u = 0.5 * ds * (1.0 + node);
                    let h = self.heading_at(u);
                    x += weight * h.cos();
                    y += weight * h.sin();
                }
                [start[0] + 0.5 * ds * x, start[1] + 0.5 * ds * y]
            }
        }
    }
}

/// 16-point Gauss-Legendre nodes and weights on [-1, 1].
const GAUSS_LEGENDRE_16: [(f64, f64); 16] = [
    (-0.989_400_934_991_649_9, 0.027_152_459_411_754_1),
    (-0.944_575_023_073_232_6, 0.062_253_523_938_647_9),
    (-0.865_631_202_387_831_7, 0.095_158_511_682_492_8),
    (-0.755_404_408_355_003, 0.124_628_971_255_533_9),
    (-0.617_876_244_402_643_7, 0.149_595_988_816_576_7),
    (-0.458_016_777_657_227_4, 0.169_156_519_395_002_5),
    (-0.281_603_550_779_258_9, 0.182_603_415_044_923_6),
    (-0.095_012_509_837_637_4, 0.189_450_610_455_068_5),
    (0.095_012_509_837_637_4, 0.189_450_610_455_068_5),
    (0.281_603_550_779_258_9, 0.182_603_415_044_923_6),
    (0.458_016_777_657_227_4, 0.169_156_519_395_002_5),
    (0.617_876_244_402_643_7, 0.149_595_988_816_576_7),
    (0.755_404_408_355_003, 0.124_628_971_255_533_9),
    (0.865_631_202_387_831_7, 0.095_158_511_682_492_8),
    (0.944_575_023_073_232_6, 0.062_253_523_938_647_9),
    (0.989_400_934_991_649_9, 0.027_152_459_411_754_1),
];

/// Turns sharper than this are not rounded: the walk stops and turns in place.
pub(crate) const MAX_ROUNDED_TURN_RAD: f64 = 150.0 * PI / 180.0;

/// Position and heading at a distance along a path.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct PathPoint {
    pub pos_m: [f64; 2],
    pub heading_rad: f64,
}

/// A polyline with smoothly rounded corners, parameterised by arc length.
#[derive(Debug, Clone)]
pub(crate) struct Path {
    pieces: Vec<(f64, f64, Piece)>, // (s_start, length, piece)
    length_m: f64,
}

impl Path {
    /// Rounds every interior corner of `points` with a smooth corner whose peak curvature
    /// is `1 / corner_radius_m`, made tighter where the adjacent segments are too short.
    /// Consecutive duplicate points are dropped. Turns must not exceed
    /// [`MAX_ROUNDED_TURN_RAD`] (the caller splits the walk there).
    pub(crate) fn rounded(points: &[[f64; 2]], corner_radius_m: f64) -> Path {
        let mut pts: Vec<[f64; 2]> = Vec::with_capacity(points.len());
        for p in points {
            if pts.last().is_none_or(|q| dist(*q, *p) > 1e-9) {
                pts.push(*p);
            }
        }
        let mut pieces = Vec::new();
        let mut s = 0.0;
        if pts.len() < 2 {
            return Path {
                pieces,
                length_m: 0.0,
            };
        }
        let seg_len: Vec<f64> = pts.windows(2).map(|w| dist(w[0], w[1])).collect();
        // Segment directions, unwrapped so that heading is continuous along the path.
        let mut seg_dir: Vec<f64> = Vec::with_capacity(pts.len() - 1);
        for w in pts.windows(2) {
            let raw = (w[1][1] - w[0][1]).atan2(w[1][0] - w[0][0]);
            let dir = match seg_dir.last() {
                Some(&prev) => prev + wrap(raw - prev),
                None => raw,
            };
            seg_dir.push(dir);
        }
        // Tangent distance cut from each end of every segment by the corners.
        let n_seg = seg_len.len();
        let mut cut_start = vec![0.0; n_seg];
        let mut cut_end = vec![0.0; n_seg];
        let mut corners: Vec<Option<(f64, f64)>> = vec![None; n_seg]; // (turn, length) after k
        for k in 0..n_seg.saturating_sub(1) {
            let turn =
                (seg_dir[k + 1] - seg_dir[k]).clamp(-MAX_ROUNDED_TURN_RAD, MAX_ROUNDED_TURN_RAD);
            if turn.abs() < 1e-9 {
                continue;
            }
            // Chord of a corner of unit length; by symmetry it bisects the two directions
            // and equals 2 c cos(turn / 2) for a tangent cut c.
            let unit = Piece::Corner {
                start: [0.0, 0.0],
                start_heading_rad: 0.0,
                turn_rad: turn,
                length_m: 1.0,
            };
            let chord = {
                let e = unit.position_at(1.0);
                (e[0] * e[0] + e[1] * e[1]).sqrt()
            };
            let cut_per_length = chord / (2.0 * (turn / 2.0).cos());
            // Peak curvature 2 |turn| / L = 1 / radius.
            let mut length = 2.0 * turn.abs() * corner_radius_m.max(1e-3);
            let max_cut = 0.45 * seg_len[k].min(seg_len[k + 1]);
            if length * cut_per_length > max_cut {
                length = max_cut / cut_per_length;
            }
            let cut = length * cut_per_length;
            cut_end[k] = cut;
            cut_start[k + 1] = cut;
            corners[k] = Some((turn, length));
        }
        for k in 0..n_seg {
            let dir = seg_dir[k];
            let a = pts[k];
            let start = [
                a[0] + dir.cos() * cut_start[k],
                a[1] + dir.sin() * cut_start[k],
            ];
            let len = (seg_len[k] - cut_start[k] - cut_end[k]).max(0.0);
            let line = Piece::Line {
                start,
                heading_rad: dir,
            };
            if len > 0.0 {
                pieces.push((s, len, line));
                s += len;
            }
            if let Some((turn, length)) = corners[k] {
                pieces.push((
                    s,
                    length,
                    Piece::Corner {
                        start: line.position_at(len),
                        start_heading_rad: dir,
                        turn_rad: turn,
                        length_m: length,
                    },
                ));
                s += length;
            }
        }
        Path {
            pieces,
            length_m: s,
        }
    }

    pub(crate) fn length_m(&self) -> f64 {
        self.length_m
    }

    /// Point at arc length `s` (clamped to the path).
    pub(crate) fn at(&self, s: f64) -> PathPoint {
        let s = s.clamp(0.0, self.length_m);
        let idx = self
            .pieces
            .partition_point(|(s0, _, _)| *s0 <= s)
            .saturating_sub(1);
        let (s0, len, piece) = self.pieces[idx];
        let ds = (s - s0).clamp(0.0, len);
        PathPoint {
            pos_m: piece.position_at(ds),
            heading_rad: piece.heading_at(ds),
        }
    }

    /// Heading at the start and at the end of the path.
    pub(crate) fn end_headings(&self) -> Option<(f64, f64)> {
        if self.pieces.is_empty() {
            return None;
        }
        Some((self.at(0.0).heading_rad, self.at(self.length_m).heading_rad))
    }
}

pub(crate) fn dist(a: [f64; 2], b: [f64; 2]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt()
}

/// Wraps an angle to (-pi, pi].
pub fn wrap(a: f64) -> f64 {
    let mut a = a % (2.0 * PI);
    if a > PI {
        a -= 2.0 * PI;
    } else if a <= -PI {
        a += 2.0 * PI;
    }
    a
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn square_is_continuous_and_shorter_than_polyline() {
        let pts = [
            [0.0, 0.0],
            [10.0, 0.0],
            [10.0, 10.0],
            [0.0, 10.0],
            [0.0, 0.0],
        ];
        let p = Path::rounded(&pts, 0.5);
        assert!(p.length_m() < 40.0 && p.length_m() > 39.0);
        let mut prev = p.at(0.0);
        let n = 40_000;
        for k in 1..=n {
            let q = p.at(p.length_m() * k as f64 / n as f64);
            let step = dist(prev.pos_m, q.pos_m);
            let ds = p.length_m() / n as f64;
            assert!((step - ds).abs() < 1e-7, "jump of {step} m at {k}");
            assert!(wrap(q.heading_rad - prev.heading_rad).abs() < 0.01);
            prev = q;
        }
        let end = p.at(p.length_m());
        assert!(dist(end.pos_m, [0.0, 0.0]) < 1e-9);
        let turned = end.heading_rad - p.at(0.0).heading_rad;
        assert!((turned - 1.5 * PI).abs() < 1e-9, "turned {turned}");
    }
}

//! Planar rigid transforms, the kind of correction a match is (eq. 18).

use serde::{Deserialize, Serialize};

/// A rigid 2-D transform `p ↦ R(angle_rad) p + shift_m`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Rigid2 {
    /// Rotation, radians, counter-clockwise.
    pub angle_rad: f64,
    /// Translation after the rotation, metres.
    pub shift_m: [f64; 2],
}

impl Rigid2 {
    /// No change.
    pub const IDENTITY: Rigid2 = Rigid2 {
        angle_rad: 0.0,
        shift_m: [0.0, 0.0],
    };

    /// Eq. 18 about a centre: turn by `xi[2]` about `centre_m`, then shift by
    /// `[xi[0], xi[1]]` (the convention of [`crate::Match::xi`]).
    pub fn about(xi: [f64; 3], centre_m: [f64; 2]) -> Rigid2 {
        let (s, c) = xi[2].sin_cos();
        let [cx, cy] = centre_m;
        Rigid2 {
            angle_rad: xi[2],
            shift_m: [
                cx + xi[0] - (c * cx - s * cy),
                cy + xi[1] - (s * cx + c * cy),
            ],
        }
    }

    /// The transformed point.
    pub fn apply(&self, p_m: [f64; 2]) -> [f64; 2] {
        let (s, c) = self.angle_rad.sin_cos();
        [
            c * p_m[0] - s * p_m[1] + self.shift_m[0],
            s * p_m[0] + c * p_m[1] + self.shift_m[1],
        ]
    }

    /// `self ∘ first`: apply `first`, then `self`.
    pub fn after(&self, first: &Rigid2) -> Rigid2 {
        Rigid2 {
            angle_rad: self.angle_rad + first.angle_rad,
            shift_m: self.apply(first.shift_m),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn composition_and_centre() {
        let a = Rigid2::about([1.0, -2.0, 0.3], [4.0, 5.0]);
        let b = Rigid2::about([0.5, 4.0, -0.1], [0.0, 2.0]);
        let p = [3.0, 7.0];
        let (seq, comp) = (b.apply(a.apply(p)), b.after(&a).apply(p));
        assert!((seq[0] - comp[0]).abs() < 1e-12 && (seq[1] - comp[1]).abs() < 1e-12);
        // The centre moves by the shift only.
        let c = a.apply([4.0, 5.0]);
        assert!((c[0] - 5.0).abs() < 1e-12 && (c[1] - 3.0).abs() < 1e-12);
        assert_eq!(Rigid2::IDENTITY.apply(p), p);
    }
}

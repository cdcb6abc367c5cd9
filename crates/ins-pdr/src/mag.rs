//! Magnetometer: hard-iron calibration (section 2.1) and the heading-free field feature
//! (eq. 10).

use nalgebra::{Matrix3, Matrix4, SymmetricEigen, Vector3, Vector4};
use serde::{Deserialize, Serialize};

use crate::error::{InsPdrError, Result};

/// The heading-free field feature of eq. 10, `[m_h, m_v]`, µT.
///
/// `m_v` is the vertical component of the body-frame field `m_b` rotated to the n-frame
/// with roll and pitch only: `m_v = up_b · m_b` where
/// `up_b = (−cos θ sin φ, sin θ, cos θ cos φ)` is the third row of `c_nb` in this crate's
/// Euler convention (Android axes; the paper's eq. 10,
/// `m_v = −sin θ m_x + sin φ cos θ m_y + cos φ cos θ m_z`, is the same expression for
/// its x-forward body axes). `m_h = sqrt(|m|² − m_v²)`.
pub fn field_feature(roll_rad: f64, pitch_rad: f64, field_b_ut: &[f64; 3]) -> [f64; 2] {
    let up = vertical_in_body(roll_rad, pitch_rad);
    let [mx, my, mz] = *field_b_ut;
    // Eq. 10 (Android axes).
    let m_v = up[0] * mx + up[1] * my + up[2] * mz;
    let m2 = mx * mx + my * my + mz * mz;
    let m_h = (m2 - m_v * m_v).max(0.0).sqrt();
    [m_h, m_v]
}

/// The n-frame vertical (up) in the body frame from roll and pitch, `up_b = (−cos θ sin φ,
/// sin θ, cos θ cos φ)`: the third row of `c_nb` (see [`field_feature`]).
pub fn vertical_in_body(roll_rad: f64, pitch_rad: f64) -> [f64; 3] {
    let (sp, cp) = pitch_rad.sin_cos();
    let (sr, cr) = roll_rad.sin_cos();
    [-cp * sr, sp, cp * cr]
}

/// Settings of the hard-iron fit.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct HardIronConfig {
    /// Fewest samples accepted. Default 20.
    pub min_samples: usize,
    /// Smallest accepted `sqrt(λ_min / λ_max)` of the scatter of the samples about their
    /// mean: below it the samples lie (nearly) in a plane, i.e. the phone was turned about
    /// one axis only, and the sphere's centre is not determined along the plane's normal.
    /// Default 0.1.
    pub min_spread_ratio: f64,
}

impl Default for HardIronConfig {
    fn default() -> Self {
        Self {
            min_samples: 20,
            min_spread_ratio: 0.1,
        }
    }
}

/// Result of a hard-iron (sphere) fit.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct HardIronFit {
    /// Hard-iron bias to subtract from raw readings, µT, body frame.
    pub bias_ut: [f64; 3],
    /// Radius of the fitted sphere (the local field strength), µT.
    pub radius_ut: f64,
    /// RMS of `|m − b| − r` over the samples, µT.
    pub rms_residual_ut: f64,
    /// Orientation coverage in `[0, 1]`: the fraction of 26 directions (cube faces, edges
    /// and corners) that some calibrated sample points at within 35°. A figure-eight
    /// calibration reaches 0.6-1.0; turning flat on a table ~0.3.
    pub coverage: f64,
    /// `sqrt(λ_min / λ_max)` of the sample scatter (see [`HardIronConfig`]).
    pub spread_ratio: f64,
    /// Number of samples used.
    pub n_samples: usize,
}

impl HardIronFit {
    /// Subtracts the bias from a raw reading.
    pub fn apply(&self, raw_ut: &[f64; 3]) -> [f64; 3] {
        [
            raw_ut[0] - self.bias_ut[0],
            raw_ut[1] - self.bias_ut[1],
            raw_ut[2] - self.bias_ut[2],
        ]
    }
}

/// Least-squares sphere fit `|m − b|² = r²` of raw magnetometer readings (µT, body
/// frame) taken while the phone is turned through many orientations.
///
/// Linear in `(b, c = r² − |b|²)`: `|m|² = 2 bᵀ m + c`, solved by normal equations on
/// centred and scaled data. `Err(CalibrationUndetermined)` when there are too few
/// samples, any is not finite, the samples are (nearly) planar, or the fit is singular.
pub fn fit_hard_iron(samples_ut: &[[f64; 3]], cfg: &HardIronConfig) -> Result<HardIronFit> {
    let n = samples_ut.len();
    if n < cfg.min_samples.max(4) {
        return Err(InsPdrError::CalibrationUndetermined(format!(
            "{n} samples, need at least {}",
            cfg.min_samples.max(4)
        )));
    }
    if !samples_ut.iter().flatten().all(|v| v.is_finite()) {
        return Err(InsPdrError::CalibrationUndetermined(
            "a sample is not finite".into(),
        ));
    }
    let mean: Vector3<f64> = samples_ut
        .iter()
        .map(|m| Vector3::from(*m))
        .sum::<Vector3<f64>>()
        / n as f64;
    let mut scatter = Matrix3::zeros();
    for m in samples_ut {
        let d = Vector3::from(*m) - mean;
        scatter += d * d.transpose();
    }
    scatter /= n as f64;
    let eig = SymmetricEigen::new(scatter);
    let lmax = eig.eigenvalues.max();
    let lmin = eig.eigenvalues.min();
    if lmax <= 0.0 {
        return Err(InsPdrError::CalibrationUndetermined(
            "all samples are equal".into(),
        ));
    }
    let spread_ratio = (lmin.max(0.0) / lmax).sqrt();
    if spread_ratio < cfg.min_spread_ratio {
        return Err(InsPdrError::CalibrationUndetermined(format!(
            "samples nearly planar (spread ratio {spread_ratio:.3} < {:.3}): turn the phone \
             about more than one axis",
            cfg.min_spread_ratio
        )));
    }
    let scale = lmax.sqrt();
    let mut ata = Matrix4::zeros();
    let mut aty = Vector4::zeros();
    for m in samples_ut {
        let d = (Vector3::from(*m) - mean) / scale;
        let row = Vector4::new(2.0 * d.x, 2.0 * d.y, 2.0 * d.z, 1.0);
        ata += row * row.transpose();
        aty += row * d.norm_squared();
    }
    let sol = ata
        .cholesky()
        .map(|c| c.solve(&aty))
        .ok_or_else(|| InsPdrError::CalibrationUndetermined("singular sphere fit".into()))?;
    let b_s = Vector3::new(sol[0], sol[1], sol[2]);
    let r2_s = sol[3] + b_s.norm_squared();
    if !(r2_s > 0.0) {
        return Err(InsPdrError::CalibrationUndetermined(
            "fit gives no real sphere".into(),
        ));
    }
    let bias = mean + b_s * scale;
    let radius = r2_s.sqrt() * scale;
    let mut ss = 0.0;
    let mut hit = [false; 26];
    let dirs = directions26();
    let cos35 = 35f64.to_radians().cos();
    for m in samples_ut {
        let d = Vector3::from(*m) - bias;
        let norm = d.norm();
        ss += (norm - radius).powi(2);
        if norm > 0.0 {
            let u = d / norm;
            for (h, dir) in hit.iter_mut().zip(dirs.iter()) {
                if u.dot(dir) >= cos35 {
                    *h = true;
                }
            }
        }
    }
    Ok(HardIronFit {
        bias_ut: bias.into(),
        radius_ut: radius,
        rms_residual_ut: (ss / n as f64).sqrt(),
        coverage: hit.iter().filter(|h| **h).count() as f64 / 26.0,
        spread_ratio,
        n_samples: n,
    })
}

/// Result of an ellipsoid (hard + soft iron) fit.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SoftIronFit {
    /// Hard-iron bias (ellipsoid centre), µT.
    pub bias_ut: [f64; 3],
    /// Symmetric soft-iron correction, row-major: `m_cal = W (m_raw − b)` lies on a
    /// sphere of radius `radius_ut` (W is scaled to unit determinant, so it changes the
    /// shape and not the mean strength).
    pub correction: [[f64; 3]; 3],
    /// Radius of the corrected sphere, µT.
    pub radius_ut: f64,
    /// RMS of `|m_cal| − r`, µT.
    pub rms_residual_ut: f64,
    /// Orientation coverage as in [`HardIronFit::coverage`].
    pub coverage: f64,
    /// Number of samples used.
    pub n_samples: usize,
}

impl SoftIronFit {
    /// Corrects a raw reading.
    pub fn apply(&self, raw_ut: &[f64; 3]) -> [f64; 3] {
        let w = Matrix3::from_fn(|i, j| self.correction[i][j]);
        (w * (Vector3::from(*raw_ut) - Vector3::from(self.bias_ut))).into()
    }
}

/// Least-squares ellipsoid fit (hard and soft iron, the optional model of section 2.1):
/// the general quadric `(m − b)ᵀ A (m − b) = 1` through the linear form
/// `a x² + b y² + c z² + 2d xy + 2e xz + 2f yz + 2g x + 2h y + 2i z = 1` on centred and
/// scaled data. Needs far better orientation coverage than the sphere fit (9 unknowns);
/// `Err(CalibrationUndetermined)` for the same reasons as [`fit_hard_iron`] and when the
/// quadric is not an ellipsoid.
pub fn fit_soft_iron(samples_ut: &[[f64; 3]], cfg: &HardIronConfig) -> Result<SoftIronFit> {
    // The sphere fit validates the data (count, finiteness, planarity) and gives the
    // centring and scale.
    let sphere = fit_hard_iron(samples_ut, cfg)?;
    let n = samples_ut.len();
    if n < 12 {
        return Err(InsPdrError::CalibrationUndetermined(format!(
            "{n} samples, need at least 12 for an ellipsoid"
        )));
    }
    let c0 = Vector3::from(sphere.bias_ut);
    let scale = sphere.radius_ut;
    let mut ata = nalgebra::SMatrix::<f64, 9, 9>::zeros();
    let mut aty = nalgebra::SVector::<f64, 9>::zeros();
    for m in samples_ut {
        let d = (Vector3::from(*m) - c0) / scale;
        let row = nalgebra::SVector::<f64, 9>::from_column_slice(&[
            d.x * d.x,
            d.y * d.y,
            d.z * d.z,
            2.0 * d.x * d.y,
            2.0 * d.x * d.z,
            2.0 * d.y * d.z,
            2.0 * d.x,
            2.0 * d.y,
            2.0 * d.z,
        ]);
        ata += row * row.transpose();
        aty += row;
    }
    let eig = SymmetricEigen::new(ata);
    if eig.eigenvalues.min() <= 1e-10 * eig.eigenvalues.max() {
        return Err(InsPdrError::CalibrationUndetermined(
            "ellipsoid fit singular: too few orientations".into(),
        ));
    }
    let p = ata
        .cholesky()
        .map(|c| c.solve(&aty))
        .ok_or_else(|| InsPdrError::CalibrationUndetermined("singular ellipsoid fit".into()))?;
    let a = Matrix3::new(p[0], p[3], p[4], p[3], p[1], p[5], p[4], p[5], p[2]);
    let g = Vector3::new(p[6], p[7], p[8]);
    let a_inv = a
        .try_inverse()
        .ok_or_else(|| InsPdrError::CalibrationUndetermined("degenerate quadric".into()))?;
    let centre = -(a_inv * g);
    let k = 1.0 + centre.dot(&(a * centre));
    let a_n = a / k;
    let ea = SymmetricEigen::new(a_n);
    if !(k > 0.0) || ea.eigenvalues.min() <= 0.0 {
        return Err(InsPdrError::CalibrationUndetermined(
            "fitted quadric is not an ellipsoid".into(),
        ));
    }
    // W = A^½ / det(A)^⅙ (unit determinant), radius = det(A)^(-⅙) in scaled units.
    let sqrt_diag = Matrix3::from_diagonal(&ea.eigenvalues.map(f64::sqrt));
    let sqrt_a = ea.eigenvectors * sqrt_diag * ea.eigenvectors.transpose();
    let det6 = ea.eigenvalues.product().powf(1.0 / 6.0);
    let w = sqrt_a / det6;
    let radius = scale / det6;
    let bias = c0 + centre * scale;
    let mut ss = 0.0;
    let mut cal = Vec::with_capacity(n);
    for m in samples_ut {
        let v = w * (Vector3::from(*m) - bias);
        ss += (v.norm() - radius).powi(2);
        cal.push(v);
    }
    let dirs = directions26();
    let cos35 = 35f64.to_radians().cos();
    let mut hit = [false; 26];
    for v in &cal {
        let nv = v.norm();
        if nv > 0.0 {
            for (h, dir) in hit.iter_mut().zip(dirs.iter()) {
                *h |= (v / nv).dot(dir) >= cos35;
            }
        }
    }
    Ok(SoftIronFit {
        bias_ut: bias.into(),
        correction: [
            [w[(0, 0)], w[(0, 1)], w[(0, 2)]],
            [w[(1, 0)], w[(1, 1)], w[(1, 2)]],
            [w[(2, 0)], w[(2, 1)], w[(2, 2)]],
        ],
        radius_ut: radius,
        rms_residual_ut: (ss / n as f64).sqrt(),
        coverage: hit.iter().filter(|h| **h).count() as f64 / 26.0,
        n_samples: n,
    })
}

fn directions26() -> [Vector3<f64>; 26] {
    let mut out = [Vector3::zeros(); 26];
    let mut k = 0;
    for x in -1..=1 {
        for y in -1..=1 {
            for z in -1..=1 {
                if (x, y, z) != (0, 0, 0) {
                    out[k] = Vector3::new(x as f64, y as f64, z as f64).normalize();
                    k += 1;
                }
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::attitude::c_nb_from_euler;

    #[test]
    fn level_phone_feature_is_horizontal_and_vertical() {
        let m_n = Vector3::new(10.0, 20.0, -40.0);
        let c = c_nb_from_euler(0.0, 0.0, 1.1);
        let m_b = c.transpose() * m_n;
        let [mh, mv] = field_feature(0.0, 0.0, &m_b.into());
        assert!((mh - (500f64).sqrt()).abs() < 1e-9 && (mv + 40.0).abs() < 1e-9);
    }

    #[test]
    fn ellipsoid_fit_recovers_bias_and_shape() {
        // Soft iron S (symmetric, near identity) and hard iron b; samples at many
        // orientations of a 45 µT field, noise-free.
        let s_m = Matrix3::new(1.08, 0.04, -0.02, 0.04, 0.95, 0.03, -0.02, 0.03, 1.01);
        let b = Vector3::new(12.0, -25.0, 7.0);
        let f = Vector3::new(0.0, 20.0, -40.0);
        let mut samples = Vec::new();
        for i in 0..12 {
            for j in 0..12 {
                let c = c_nb_from_euler(i as f64 * 0.52, j as f64 * 0.55 - 3.0, i as f64 * 1.3);
                samples.push((s_m * (c.transpose() * f) + b).into());
            }
        }
        let fit = fit_soft_iron(&samples, &HardIronConfig::default()).unwrap();
        assert!((Vector3::from(fit.bias_ut) - b).norm() < 1e-6, "{fit:?}");
        assert!(fit.rms_residual_ut < 1e-6, "{fit:?}");
        // W S is a rotation times a scalar: corrected magnitudes are all equal.
        let mags: Vec<f64> = samples
            .iter()
            .map(|m| Vector3::from(fit.apply(m)).norm())
            .collect();
        let spread = mags.iter().cloned().fold(f64::NEG_INFINITY, f64::max)
            - mags.iter().cloned().fold(f64::INFINITY, f64::min);
        assert!(spread < 1e-6, "{spread}");
        // The sphere fit on the same data leaves a visible residual.
        let sphere = fit_hard_iron(&samples, &HardIronConfig::default()).unwrap();
        assert!(sphere.rms_residual_ut > 0.5, "{sphere:?}");
    }

    #[test]
    fn planar_data_is_rejected() {
        // Phone turned flat on a table: samples on a circle.
        let s: Vec<[f64; 3]> = (0..100)
            .map(|k| {
                let a = k as f64 * 0.1;
                [5.0 + 30.0 * a.cos(), -3.0 + 30.0 * a.sin(), 40.0]
            })
            .collect();
        assert!(matches!(
            fit_hard_iron(&s, &HardIronConfig::default()),
            Err(InsPdrError::CalibrationUndetermined(_))
        ));
        assert!(fit_hard_iron(&s[..5], &HardIronConfig::default()).is_err());
    }
}

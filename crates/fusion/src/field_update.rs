//! Point-wise magnetic field updates while the closed loop tracks
//! ([`crate::IntegrationConfig::field_sigma_ut`]).
//!
//! Once the closed loop is locked, every new point of its sequence (one per 0.1 m walked,
//! or every `field_every_points`-th) is also a measurement of the EKF: the map's
//! `[m_h, m_v]` at the filter's position against the point's feature. This is the
//! particle filter's single-point likelihood with one Gaussian instead of a cloud, and it
//! feeds the filter between the 7 m matches, which share 6 of their 7 m of data.
//!
//! The map is far from linear over the filter's position uncertainty (the features change
//! by several µT over 0.3 m), so the update is linearised statistically rather than with
//! the gradient at the estimate: the map is sampled at the five sigma points of the
//! horizontal position covariance (the unscented transform, κ = 1), the Jacobian is the
//! regression of those values on the points, and what the regression leaves unexplained
//! is added to the measurement covariance. With the point gradient alone the filter
//! diverged on the synthetic buildings whenever the updates were frequent
//! (docs/results.md, "Field updates").

use mag_map::MagMap;

/// The map at a position known to a covariance, linearised over it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct FieldLinearisation {
    /// Mean of the map over the sigma points, µT (`[m_h, m_v]`).
    pub value_ut: [f64; 2],
    /// Regression Jacobian, `jacobian[c] = [∂M_c/∂x, ∂M_c/∂y]`, µT/m.
    pub jacobian: [[f64; 2]; 2],
    /// Spread of the map over the sigma points that the Jacobian does not explain, µT².
    pub nonlinear_var_ut2: [[f64; 2]; 2],
}

/// Weight of the centre point: κ / (n + κ) with n = 2, κ = 1.
const KAPPA: f64 = 1.0;

/// The map around `p_m` linearised over the position covariance `cov_m2` (sigma points of
/// the unscented transform); `None` when a sigma point is off the covered map or the
/// covariance is not positive definite.
pub(crate) fn linearise(
    map: &MagMap,
    p_m: [f64; 2],
    cov_m2: [[f64; 2]; 2],
) -> Option<FieldLinearisation> {
    let c = cov_m2;
    let det = c[0][0] * c[1][1] - c[0][1] * c[1][0];
    if !(c[0][0] > 0.0 && det > 0.0) {
        return None;
    }
    // Cholesky factor L (lower): its columns, scaled, are the sigma point offsets.
    let l00 = c[0][0].sqrt();
    let l10 = c[0][1] / l00;
    let l11 = (c[1][1] - l10 * l10).max(0.0).sqrt();
    let spread = (2.0 + KAPPA).sqrt();
    let cols = [[l00 * spread, l10 * spread], [0.0, l11 * spread]];
    let w0 = KAPPA / (2.0 + KAPPA);
    let wi = 0.5 / (2.0 + KAPPA);
    let at = |dx: [f64; 2]| {
        map.sample(p_m[0] + dx[0], p_m[1] + dx[1])
            .map(|s| [f64::from(s.value[0]), f64::from(s.value[1])])
    };
    let y0 = at([0.0; 2])?;
    let mut dxs = [[0.0; 2]; 4];
    let mut ys = [[0.0; 2]; 4];
    for (j, col) in cols.iter().enumerate() {
        for (k, sign) in [1.0, -1.0].into_iter().enumerate() {
            let dx = [sign * col[0], sign * col[1]];
            dxs[2 * j + k] = dx;
            ys[2 * j + k] = at(dx)?;
        }
    }
    let mut mean = [w0 * y0[0], w0 * y0[1]];
    for y in &ys {
        mean[0] += wi * y[0];
        mean[1] += wi * y[1];
    }
    // Cross covariance pxy[i][c] (position i, channel c) and the values' covariance.
    let mut pxy = [[0.0; 2]; 2];
    let mut pyy = [[0.0; 2]; 2];
    for a in 0..2 {
        for b in 0..2 {
            pyy[a][b] = w0 * (y0[a] - mean[a]) * (y0[b] - mean[b]);
        }
    }
    for (y, dx) in ys.iter().zip(&dxs) {
        for a in 0..2 {
            for b in 0..2 {
                pxy[a][b] += wi * dx[a] * (y[b] - mean[b]);
                pyy[a][b] += wi * (y[a] - mean[a]) * (y[b] - mean[b]);
            }
        }
    }
    // H = Pxyᵀ Pxx⁻¹ (the sigma points reproduce Pxx = cov exactly).
    let inv = [
        [c[1][1] / det, -c[0][1] / det],
        [-c[1][0] / det, c[0][0] / det],
    ];
    let mut jacobian = [[0.0; 2]; 2];
    for (ch, row) in jacobian.iter_mut().enumerate() {
        for (j, h) in row.iter_mut().enumerate() {
            *h = pxy[0][ch] * inv[0][j] + pxy[1][ch] * inv[1][j];
        }
    }
    // Pyy − H Pxx Hᵀ = Pyy − H Pxy.
    let mut nonlinear_var_ut2 = [[0.0; 2]; 2];
    for a in 0..2 {
        for b in 0..2 {
            nonlinear_var_ut2[a][b] =
                pyy[a][b] - (jacobian[a][0] * pxy[0][b] + jacobian[a][1] * pxy[1][b]);
        }
    }
    Some(FieldLinearisation {
        value_ut: mean,
        jacobian,
        nonlinear_var_ut2: crate::navigator::psd_part(nonlinear_var_ut2),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn map(field: impl Fn(f64, f64) -> [f64; 2]) -> MagMap {
        MagMap::from_fn(0.0, 0.0, 0.1, 101, 101, |x, y| {
            let m = field(x, y);
            [m[0] as f32, m[1] as f32]
        })
        .unwrap()
    }

    const COV: [[f64; 2]; 2] = [[0.09, 0.03], [0.03, 0.04]];

    #[test]
    fn a_linear_field_gives_its_gradient_and_no_extra_variance() {
        let m = map(|x, y| [20.0 + 2.0 * x - 3.0 * y, -40.0 + 0.5 * x + 1.5 * y]);
        let l = linearise(&m, [4.03, 5.07], COV).unwrap();
        let close = |a: f64, b: f64| (a - b).abs() < 1e-3;
        assert!(
            close(l.jacobian[0][0], 2.0) && close(l.jacobian[0][1], -3.0),
            "{l:?}"
        );
        assert!(
            close(l.jacobian[1][0], 0.5) && close(l.jacobian[1][1], 1.5),
            "{l:?}"
        );
        assert!(
            close(l.value_ut[0], 20.0 + 2.0 * 4.03 - 3.0 * 5.07),
            "{l:?}"
        );
        assert!(
            l.nonlinear_var_ut2.iter().flatten().all(|v| v.abs() < 1e-3),
            "{l:?}"
        );
    }

    #[test]
    fn a_curved_field_adds_variance_and_flattens_the_slope_at_a_peak() {
        // A ridge along y: at its crest the point gradient across it is 0, and so is the
        // regression's; the sigma points see the curvature as unexplained spread.
        let m = map(|x, _| [20.0 + 8.0 * (-(x - 5.0).powi(2)).exp(), -40.0]);
        let l = linearise(&m, [5.0, 5.0], [[0.09, 0.0], [0.0, 0.09]]).unwrap();
        assert!(l.jacobian[0][0].abs() < 0.05, "{l:?}");
        assert!(l.nonlinear_var_ut2[0][0] > 0.05, "{l:?}");
        // The mean over the cloud is below the crest.
        assert!(l.value_ut[0] < 28.0 - 0.1, "{l:?}");
    }

    #[test]
    fn off_the_map_or_degenerate_is_none() {
        let m = map(|x, y| [x, y]);
        assert!(
            linearise(&m, [0.1, 5.0], COV).is_none(),
            "sigma point off the lattice"
        );
        assert!(linearise(&m, [5.0, 5.0], [[0.0, 0.0], [0.0, 0.04]]).is_none());
        assert!(linearise(&m, [5.0, 5.0], [[0.04, 0.05], [0.05, 0.04]]).is_none());
    }
}

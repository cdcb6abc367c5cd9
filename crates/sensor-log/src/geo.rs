//! WGS-84 latitude/longitude to a local East-North frame.

use serde::{Deserialize, Serialize};

use crate::Error;

/// WGS-84 semi-major axis, m.
const A_M: f64 = 6_378_137.0;
/// WGS-84 flattening.
const F: f64 = 1.0 / 298.257_223_563;

/// The reference point of a local East-North frame: `(lat0, lon0)` on the WGS-84
/// ellipsoid is the origin, x points east, y north.
///
/// The conversion is exact geometry, not a flat-earth approximation: a point on the
/// ellipsoid goes to Earth-centred Earth-fixed coordinates and is projected onto the
/// tangent plane at the reference (local tangent plane / ENU). Horizontal distances in
/// that plane differ from distances along the ellipsoid by `d³ / 6R²`: 4 µm at 1 km.
/// Heights are taken as 0 (the logs give none), which is right for one floor.
///
/// Every log of one evaluation must use the same reference so that survey and test
/// positions share a frame: by convention the first landmark (`POSI`) of the first
/// survey log in name order ([`GeoReference::from_first_posi`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct GeoReference {
    /// Latitude of the origin, degrees.
    pub lat0_deg: f64,
    /// Longitude of the origin, degrees.
    pub lon0_deg: f64,
}

impl GeoReference {
    /// A reference point; latitude in [-90, 90], longitude in [-180, 180].
    pub fn new(lat0_deg: f64, lon0_deg: f64) -> Result<Self, Error> {
        if !valid_lat_lon(lat0_deg, lon0_deg) {
            return Err(Error::Invalid {
                path: "<geo reference>".into(),
                line: 0,
                reason: format!(
                    "reference latitude/longitude out of range: {lat0_deg}, {lon0_deg}"
                ),
            });
        }
        Ok(GeoReference { lat0_deg, lon0_deg })
    }

    /// East and north of `(lat, lon)` from the reference, metres.
    pub fn to_local(&self, lat_deg: f64, lon_deg: f64) -> [f64; 2] {
        let p = ecef(lat_deg, lon_deg);
        let o = ecef(self.lat0_deg, self.lon0_deg);
        let d = [p[0] - o[0], p[1] - o[1], p[2] - o[2]];
        let (sl, cl) = self.lat0_deg.to_radians().sin_cos();
        let (so, co) = self.lon0_deg.to_radians().sin_cos();
        let east = -so * d[0] + co * d[1];
        let north = -sl * co * d[0] - sl * so * d[1] + cl * d[2];
        [east, north]
    }

    /// Latitude and longitude, degrees, of the ellipsoid point whose tangent-plane
    /// projection is `(east_m, north_m)`: the inverse of [`GeoReference::to_local`].
    pub fn to_geodetic(&self, east_m: f64, north_m: f64) -> (f64, f64) {
        // Newton iteration on to_local; its Jacobian is the identity to 1e-7 near the
        // origin, so a few steps reach rounding level.
        let (mut lat, mut lon) = (self.lat0_deg, self.lon0_deg);
        let m_per_deg_lat = 111_132.954;
        for _ in 0..8 {
            let [e, n] = self.to_local(lat, lon);
            let m_per_deg_lon = (m_per_deg_lat * lat.to_radians().cos()).max(1e-3);
            lat += (north_m - n) / m_per_deg_lat;
            lon += (east_m - e) / m_per_deg_lon;
        }
        (lat, lon)
    }

    /// The first `POSI` line of a GetSensorData log, as a reference.
    pub fn from_first_posi(path: &std::path::Path) -> Result<Option<Self>, Error> {
        let file = std::fs::File::open(path).map_err(|source| Error::Io {
            path: path.to_owned(),
            source,
        })?;
        let opts = crate::ReadOptions {
            path: path.to_owned(),
            ..Default::default()
        };
        let mut r = crate::GsdReader::new(std::io::BufReader::new(file), opts)?;
        while let Some(rec) = r.next() {
            rec?;
            if let Some(g) = r.meta().geo_reference {
                return Ok(Some(g));
            }
        }
        Ok(r.meta().geo_reference)
    }
}

pub(crate) fn valid_lat_lon(lat: f64, lon: f64) -> bool {
    (-90.0..=90.0).contains(&lat) && (-180.0..=180.0).contains(&lon)
}

/// Earth-centred Earth-fixed coordinates of a point on the ellipsoid (height 0), m.
fn ecef(lat_deg: f64, lon_deg: f64) -> [f64; 3] {
    let e2 = F * (2.0 - F);
    let (sl, cl) = lat_deg.to_radians().sin_cos();
    let (so, co) = lon_deg.to_radians().sin_cos();
    let n = A_M / (1.0 - e2 * sl * sl).sqrt();
    [n * cl * co, n * cl * so, n * (1.0 - e2) * sl]
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Meridian arc length from lat0 to lat1 by Simpson's rule on M(φ), m.
    fn meridian_arc(lat0_deg: f64, lat1_deg: f64) -> f64 {
        let e2 = F * (2.0 - F);
        let m = |phi: f64| A_M * (1.0 - e2) / (1.0 - e2 * phi.sin().powi(2)).powf(1.5);
        let (a, b) = (lat0_deg.to_radians(), lat1_deg.to_radians());
        let n = 1000;
        let h = (b - a) / n as f64;
        let mut s = m(a) + m(b);
        for i in 1..n {
            let w = if i % 2 == 1 { 4.0 } else { 2.0 };
            s += w * m(a + i as f64 * h);
        }
        s * h / 3.0
    }

    #[test]
    fn north_matches_meridian_arc_to_a_millimetre_over_a_kilometre() {
        let g = GeoReference::new(49.4613, 11.1110).unwrap();
        // About 1 km north.
        let dlat = 0.009;
        let [e, n] = g.to_local(g.lat0_deg + dlat, g.lon0_deg);
        let arc = meridian_arc(g.lat0_deg, g.lat0_deg + dlat);
        assert!(e.abs() < 1e-6, "east {e}");
        assert!((arc - 1000.0).abs() < 10.0, "arc {arc}");
        assert!((n - arc).abs() < 1e-3, "north {n} vs arc {arc}");
    }

    #[test]
    fn east_matches_parallel_arc() {
        let g = GeoReference::new(49.4613, 11.1110).unwrap();
        let e2 = F * (2.0 - F);
        let phi = g.lat0_deg.to_radians();
        let radius = A_M / (1.0 - e2 * phi.sin().powi(2)).sqrt() * phi.cos();
        let dlon: f64 = 0.0138; // ≈ 1 km at this latitude
        let arc = radius * dlon.to_radians();
        let [e, _] = g.to_local(g.lat0_deg, g.lon0_deg + dlon);
        assert!((arc - 1000.0).abs() < 20.0, "arc {arc}");
        assert!((e - arc).abs() < 1e-3, "east {e} vs arc {arc}");
    }

    #[test]
    fn round_trip_to_geodetic() {
        let g = GeoReference::new(30.28, 120.02).unwrap();
        for &(e, n) in &[(0.0, 0.0), (123.4, -567.8), (-900.0, 950.0)] {
            let (lat, lon) = g.to_geodetic(e, n);
            let [e2, n2] = g.to_local(lat, lon);
            assert!(
                (e2 - e).abs() < 1e-6 && (n2 - n).abs() < 1e-6,
                "{e},{n} -> {e2},{n2}"
            );
        }
    }

    #[test]
    fn rejects_out_of_range_reference() {
        assert!(GeoReference::new(91.0, 0.0).is_err());
        assert!(GeoReference::new(0.0, f64::NAN).is_err());
    }
}

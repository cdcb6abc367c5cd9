//! Helpers shared by the survey diagnostics that read every log of a set and look at
//! its marks (`survey_shape`, `survey_coreg`).

use std::path::Path;

use fusion::metrics::TrackPoint;
use magloc::dataset::{load_walk, MagCalibrations, Walk};
use sensor_log::{Format, ReadOptions};

/// A log read as a walk with its magnetometer calibration removed, as `magloc eval`
/// does; `None`, reported on stderr, when the log cannot be read.
pub fn load_calibrated(
    path: &Path,
    format: Format,
    opts: &ReadOptions,
    calibrations: &MagCalibrations,
) -> Option<Walk> {
    let mut walk = match load_walk(path, format, opts) {
        Ok(w) => w,
        Err(e) => {
            eprintln!("skipped {}: {e:#}", path.display());
            return None;
        }
    };
    let (bias, _) = calibrations.bias_for(&walk);
    walk.remove_mag_bias(bias);
    Some(walk)
}

/// The turn at mark `m` between the chords `a → m` and `m → b`, degrees, absolute
/// (0 = the three marks on a straight line).
pub fn turn_deg(a: &TrackPoint, m: &TrackPoint, b: &TrackPoint) -> f64 {
    let turn =
        ((b.y_m - m.y_m).atan2(b.x_m - m.x_m) - (m.y_m - a.y_m).atan2(m.x_m - a.x_m)).to_degrees();
    ((turn + 180.0).rem_euclid(360.0) - 180.0).abs()
}

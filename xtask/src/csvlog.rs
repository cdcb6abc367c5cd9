//! Fixture logs in the project's CSV log format (docs/formats.md), written by
//! `sensor_log::CsvWriter` from values rounded to a fixed number of decimals per
//! quantity, so that the files are compact and byte-for-byte reproducible.

use anyhow::{bail, Result};
use sensor_log::{CsvWriter, MagSample, PositionFix, PositionKind, Record, Vec3Sample};

/// Decimals of the time column (0.1 ms).
pub const T_DECIMALS: usize = 4;
/// Accelerometer decimals (0.01 m/s² = 1 mg: half the 100 Hz noise σ of 0.02 m/s², so
/// the rounding adds ~2 % to the noise variance and no bias).
pub const ACCEL_DECIMALS: usize = 2;
/// Gyroscope decimals (1e-3 rad/s: a phone gyro's LSB at ±2000 °/s, below the 100 Hz
/// noise σ of 1.7e-3 rad/s).
pub const GYRO_DECIMALS: usize = 3;
/// Magnetometer decimals (the simulated values lie on a 0.15 µT grid).
pub const MAG_DECIMALS: usize = 2;
/// Position decimals (1 mm).
pub const POS_DECIMALS: usize = 3;
/// Heading decimals (1e-4 rad).
pub const HEADING_DECIMALS: usize = 4;

/// One data row before formatting.
#[derive(Debug, Clone, Copy)]
pub struct Row {
    /// `A`, `G`, `M`, `W` or `T`.
    pub kind: char,
    pub t_s: f64,
    pub values: [f64; 3],
    /// How many of `values` are written (2 or 3).
    pub n: usize,
    /// Decimals of each value.
    pub decimals: [usize; 3],
}

/// `x` rounded to `decimals` decimals (written by `CsvWriter` in its shortest form, e.g.
/// `9.8` for 9.80); `-0` becomes `0`.
fn round_to(x: f64, decimals: usize) -> f64 {
    let scale = 10f64.powi(decimals as i32);
    let r = (x * scale).round() / scale;
    if r == 0.0 {
        0.0
    } else {
        r
    }
}

fn record(r: &Row) -> Result<Record> {
    let t_s = round_to(r.t_s, T_DECIMALS);
    let v = [0, 1, 2].map(|k| round_to(r.values[k], r.decimals[k]));
    let position = |kind: PositionKind, heading_rad: Option<f64>| {
        Record::Position(PositionFix {
            t_s,
            x_m: v[0],
            y_m: v[1],
            floor: None,
            kind,
            heading_rad,
        })
    };
    Ok(match r.kind {
        'A' => Record::Accel(Vec3Sample { t_s, xyz: v }),
        'G' => Record::Gyro(Vec3Sample { t_s, xyz: v }),
        'M' => Record::Mag(MagSample { t_s, field_ut: v }),
        'W' => position(PositionKind::Waypoint, None),
        'T' => position(PositionKind::Truth, (r.n == 3).then_some(v[2])),
        k => bail!("unknown row kind {k:?}"),
    })
}

/// A whole log through `sensor_log::CsvWriter`: metadata header, column header, then
/// `streams` merged by time (ties in stream order), each stream already in time order.
pub fn write_log(meta: &[(String, String)], streams: &[Vec<Row>]) -> Result<Vec<u8>> {
    let rows: usize = streams.iter().map(Vec::len).sum();
    let pairs: Vec<(&str, &str)> = meta.iter().map(|(k, v)| (k.as_str(), v.as_str())).collect();
    let mut w = CsvWriter::new(Vec::with_capacity(rows * 32 + 1024), &pairs)?;
    let mut idx = vec![0usize; streams.len()];
    loop {
        let mut best: Option<(usize, f64)> = None;
        for (s, stream) in streams.iter().enumerate() {
            if let Some(r) = stream.get(idx[s]) {
                if best.is_none_or(|(_, t)| r.t_s < t) {
                    best = Some((s, r.t_s));
                }
            }
        }
        let Some((s, _)) = best else { break };
        let r = &streams[s][idx[s]];
        idx[s] += 1;
        w.write_record(&record(r)?)?;
    }
    Ok(w.finish()?)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn merges_by_time_rounds_and_reads_back() {
        let a = vec![
            Row {
                kind: 'A',
                t_s: 0.0,
                values: [0.03124, -0.00001, 9.8],
                n: 3,
                decimals: [4; 3],
            },
            Row {
                kind: 'A',
                t_s: 0.01,
                values: [1.0, 2.0, 3.04],
                n: 3,
                decimals: [4, 4, 1],
            },
        ];
        let w = vec![Row {
            kind: 'W',
            t_s: 0.005,
            values: [12.5, 3.0, 0.0],
            n: 2,
            decimals: [3; 3],
        }];
        let t = vec![Row {
            kind: 'T',
            t_s: 0.02,
            values: [12.5, 3.0, 1.23456],
            n: 3,
            decimals: [3, 3, 4],
        }];
        let bytes = write_log(&[("building".into(), "A".into())], &[a, w, t]).unwrap();
        let s = String::from_utf8(bytes.clone()).unwrap();
        let data: Vec<&str> = s
            .lines()
            .filter(|l| !l.starts_with('#') && !l.starts_with("kind"))
            .collect();
        assert_eq!(
            data,
            [
                "A,0,0.0312,0,9.8",
                "W,0.005,12.5,3",
                "A,0.01,1,2,3",
                "T,0.02,12.5,3,1.2346"
            ]
        );
        let log = sensor_log::Log::read(
            bytes.as_slice(),
            sensor_log::Format::Csv,
            sensor_log::ReadOptions::default(),
        )
        .unwrap();
        assert_eq!(log.accel.len(), 2);
        assert_eq!(log.positions.len(), 2);
    }
}

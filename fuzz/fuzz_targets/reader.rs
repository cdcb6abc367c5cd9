//! The check shared by the reader fuzz targets (`ilc`, `gsd`, `csv`): a reader on
//! arbitrary bytes must return records or an error, never panic, and keep its report
//! consistent.

use sensor_log::{Format, Log, LogReader, MagChoice, ReadOptions};

/// Reads `data` as `format`, whole and streaming, and checks the report's invariants.
pub fn check(data: &[u8], format: Format) {
    let _ = Format::detect(data);
    // Small limits so that the limit paths are reached by short inputs too.
    let opts = ReadOptions {
        max_line_bytes: 4096,
        max_warnings: 16,
        max_leading_bad_lines: 64,
        ilc_mag: MagChoice::Both,
        ..ReadOptions::default()
    };
    if let Ok(log) = Log::read(data, format, opts.clone()) {
        let r = &log.report;
        assert!(r.warnings.len() <= 16);
        assert_eq!(r.skipped(), r.warnings.len() as u64 + r.warnings_not_listed);
        assert!(log.accel.windows(2).all(|w| w[1].t_s >= w[0].t_s));
        assert!(log.positions.windows(2).all(|w| w[1].t_s >= w[0].t_s));
        let _ = r.summary();
    }
    // Streaming: stops after the first error.
    if let Ok(reader) = LogReader::new(data, format, opts) {
        let mut errors = 0;
        for rec in reader {
            if rec.is_err() {
                errors += 1;
            }
        }
        assert!(errors <= 1);
    }
}

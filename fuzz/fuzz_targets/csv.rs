//! Fuzz target: the csv reader on arbitrary bytes must return records or an error,
//! never panic, and keep its report consistent.
#![no_main]

use libfuzzer_sys::fuzz_target;
use sensor_log::{Format, Log, LogReader, MagChoice, ReadOptions};

fuzz_target!(|data: &[u8]| {
    let _ = Format::detect(data);
    // Small limits so that the limit paths are reached by short inputs too.
    let opts = ReadOptions {
        max_line_bytes: 4096,
        max_warnings: 16,
        max_leading_bad_lines: 64,
        ilc_mag: MagChoice::Both,
        ..ReadOptions::default()
    };
    if let Ok(log) = Log::read(data, Format::Csv, opts.clone()) {
        let r = &log.report;
        assert!(r.warnings.len() <= 16);
        assert_eq!(r.skipped(), r.warnings.len() as u64 + r.warnings_not_listed);
        assert!(log.accel.windows(2).all(|w| w[1].t_s >= w[0].t_s));
        assert!(log.positions.windows(2).all(|w| w[1].t_s >= w[0].t_s));
        let _ = r.summary();
    }
    // Streaming: stops after the first error.
    if let Ok(reader) = LogReader::new(data, Format::Csv, opts) {
        let mut errors = 0;
        for rec in reader {
            if rec.is_err() {
                errors += 1;
            }
        }
        assert!(errors <= 1);
    }
});

//! Readers on the committed real excerpts in `fixtures/real` (ILC site 1 F1 walks, the
//! first 100 s of an IPIN 2023 log); see fixtures/real/NOTICE.md.

use std::path::PathBuf;

use sensor_log::{
    list_logs, Format, GeoReference, Log, MagChoice, ReadOptions, Record, RecordKind,
};

fn fixtures() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../fixtures/real")
}

fn assert_sorted(t: impl Iterator<Item = f64>) {
    let v: Vec<f64> = t.collect();
    assert!(v.windows(2).all(|w| w[1] >= w[0]));
}

#[test]
fn ilc_walks() {
    let files = list_logs(&fixtures().join("ilc-site1-F1"), Format::Ilc).unwrap();
    assert_eq!(files.len(), 6);
    let mut waypoints = Vec::new();
    for f in &files {
        let opts = ReadOptions {
            ilc_mag: MagChoice::Both,
            ..Default::default()
        };
        let log = Log::open(f, Format::Ilc, opts).unwrap();
        let r = &log.report;
        assert_eq!(r.skipped(), 0, "{}", r.summary());
        assert_eq!(r.split_lines, 0);
        assert_eq!(r.duplicates_dropped, 0);
        // These files keep only the five positioning types.
        assert_eq!(r.ignored_types.len(), 0, "{:?}", r.ignored_types);
        // ILC phones log the four sensor streams in lockstep at 50 Hz.
        let n = log.accel.len();
        assert!(n > 50, "{n}");
        assert_eq!(
            (log.gyro.len(), log.mag.len(), log.mag_uncalibrated.len()),
            (n, n, n)
        );
        let (t0, t1) = log.sensor_span_s().unwrap();
        let rate = (n - 1) as f64 / (t1 - t0);
        assert!((rate - 50.0).abs() < 2.0, "{}: {rate} Hz", f.display());
        assert_sorted(log.accel.iter().map(|s| s.t_s));
        assert_sorted(log.positions.iter().map(|p| p.t_s));
        // Waypoints are written after later sensor lines: out of the file's overall
        // order but in order among themselves.
        assert_eq!(r.time_backwards.total(), 0);
        // Calibrated = raw - bias to the printed precision for most samples (not all:
        // over all of F1 and F2 2.2 % differ by more than 0.01 µT on some axis; cause
        // unknown, perhaps the logger samples the two streams separately).
        let mut same = 0;
        for (m, u) in log.mag.iter().zip(&log.mag_uncalibrated) {
            assert_eq!(m.t_s, u.t_s);
            same += (0..3).all(|i| (m.field_ut[i] - (u.raw_ut[i] - u.bias_ut[i])).abs() < 1e-3)
                as usize;
        }
        assert!(
            same as f64 > 0.9 * n as f64,
            "{}: {same} of {n}",
            f.display()
        );
        assert_eq!(log.meta.floor.as_deref(), Some("F1"));
        assert!(log.meta.model.is_some());
        // Waypoints lie on the floor plan (239.8 m × 176.4 m).
        for p in log.waypoints() {
            assert!((0.0..240.0).contains(&p.x_m) && (0.0..177.0).contains(&p.y_m));
        }
        waypoints.push(log.waypoints().count());
    }
    assert_eq!(waypoints, [7, 2, 4, 3, 4, 4]);
}

/// The complete published file and its filtered copy give the same records: the other
/// types are skipped, nothing else is lost.
#[test]
fn ilc_original_equals_filtered() {
    let name = "5dd9e7abc5b77e0006b1732d.txt";
    let base = fixtures().join("ilc-site1-F1");
    let opts = || ReadOptions {
        ilc_mag: MagChoice::Both,
        ..Default::default()
    };
    let orig = Log::open(&base.join("original").join(name), Format::Ilc, opts()).unwrap();
    let filt = Log::open(
        &base.join("path_data_files").join(name),
        Format::Ilc,
        opts(),
    )
    .unwrap();
    assert_eq!(orig.accel, filt.accel);
    assert_eq!(orig.gyro, filt.gyro);
    assert_eq!(orig.mag, filt.mag);
    assert_eq!(orig.mag_uncalibrated, filt.mag_uncalibrated);
    assert_eq!(orig.positions, filt.positions);
    let ig = &orig.report.ignored_types;
    for t in [
        "TYPE_WIFI",
        "TYPE_BEACON",
        "TYPE_ROTATION_VECTOR",
        "TYPE_GYROSCOPE_UNCALIBRATED",
    ] {
        assert!(ig.get(t).is_some_and(|&n| n > 0), "{t}: {ig:?}");
    }
    assert_eq!(orig.report.skipped(), 0, "{}", orig.report.summary());
}

#[test]
fn ipin_excerpt() {
    let files = list_logs(&fixtures().join("ipin2023-floor0"), Format::Gsd).unwrap();
    assert_eq!(files.len(), 1);
    let f = &files[0];
    let log = Log::open(f, Format::Gsd, ReadOptions::default()).unwrap();
    let r = &log.report;
    assert_eq!(r.skipped(), 0, "{}", r.summary());
    assert_eq!(log.meta.model.as_deref(), Some("SM-A520F"));
    assert_eq!(log.meta.brand.as_deref(), Some("samsung"));
    // SM-A520F: gyroscope at 100 Hz, accelerometer and magnetometer at 50 Hz.
    let rate = |t: &[f64]| (t.len() - 1) as f64 / (t[t.len() - 1] - t[0]);
    let acc: Vec<f64> = log.accel.iter().map(|s| s.t_s).collect();
    let gyr: Vec<f64> = log.gyro.iter().map(|s| s.t_s).collect();
    assert!((rate(&acc) - 50.0).abs() < 1.5, "{}", rate(&acc));
    assert!((rate(&gyr) - 100.0).abs() < 2.0, "{}", rate(&gyr));
    assert_eq!(r.time_backwards.total(), 0);
    // Four landmarks in the first 100 s, floor 0, first one the origin.
    let wps: Vec<_> = log.waypoints().collect();
    assert_eq!(wps.len(), 4);
    assert!(wps.iter().all(|p| p.floor == Some(0)));
    assert_eq!((wps[0].x_m, wps[0].y_m), (0.0, 0.0));
    // Mapped onto the sensor clock (~65093.55 s + app time).
    let [a, b] = r.posi_clock_offset_s.unwrap();
    assert!(b - a < 0.01 && (a - 65093.55).abs() < 0.01, "{a} {b}");
    let c0 = wps[0].t_s - 61.4235;
    assert!(c0 >= a - 1e-9 && c0 <= b + 1e-9, "{c0}");
    // Consecutive landmarks are metres apart, not kilometres.
    for w in wps.windows(2) {
        let d = (w[1].x_m - w[0].x_m).hypot(w[1].y_m - w[0].y_m);
        assert!(d > 1.0 && d < 30.0, "{d}");
    }
    let g = GeoReference::from_first_posi(f).unwrap().unwrap();
    assert_eq!(Some(g), log.meta.geo_reference);
    assert_eq!(r.records.get(RecordKind::Waypoint), 4);
    assert!(r.ignored_types.contains_key("AHRS") && r.ignored_types.contains_key("WIFI"));
}

#[test]
fn streaming_reader_delivers_the_same_records() {
    let f = fixtures().join("ilc-site1-F1/path_data_files/5dd9e7cf9191710006b5706f.txt");
    let reader = sensor_log::LogReader::open(&f, Format::Ilc, ReadOptions::default()).unwrap();
    let recs: Vec<Record> = reader.collect::<Result<_, _>>().unwrap();
    let log = Log::open(&f, Format::Ilc, ReadOptions::default()).unwrap();
    let n_acc = recs
        .iter()
        .filter(|r| matches!(r, Record::Accel(_)))
        .count();
    assert_eq!(n_acc, log.accel.len());
    assert_eq!(
        recs.len(),
        log.accel.len() + log.gyro.len() + log.mag.len() + log.positions.len()
    );
}

/// Lines split across tiny read buffers (and `\r\n` split between two reads) give the
/// same log as one big buffer.
#[test]
fn tiny_read_buffers_give_the_same_log() {
    let f = fixtures().join("ilc-site1-F1/path_data_files/5dd9e7c59191710006b57065.txt");
    let bytes = std::fs::read(&f).unwrap();
    let crlf: Vec<u8> = bytes
        .iter()
        .flat_map(|&b| {
            if b == b'\n' {
                vec![b'\r', b'\n']
            } else {
                vec![b]
            }
        })
        .collect();
    let whole = Log::read(&bytes[..], Format::Ilc, ReadOptions::default()).unwrap();
    for cap in [1, 2, 3, 7, 64] {
        for input in [&bytes, &crlf] {
            let r = std::io::BufReader::with_capacity(cap, &input[..]);
            let log = Log::read(r, Format::Ilc, ReadOptions::default()).unwrap();
            assert_eq!(log.accel, whole.accel, "capacity {cap}");
            assert_eq!(log.positions, whole.positions);
            assert_eq!(log.report.lines, whole.report.lines);
            assert_eq!(log.report.skipped(), 0);
        }
    }
}

#[test]
fn detect_format_reads_files_gzip_and_directories() {
    use sensor_log::detect_format;
    let synthetic = fixtures().join("../synthetic");
    let cases = [
        (fixtures().join("ilc-site1-F1"), Format::Ilc),
        (
            fixtures().join("ilc-site1-F1/path_data_files/5dd9e7abc5b77e0006b1732d.txt"),
            Format::Ilc,
        ),
        (
            fixtures()
                .join("ipin2023-floor0/IPIN2023_T3_TrainingTrial01_repetition01_first100s.txt"),
            Format::Gsd,
        ),
        (fixtures().join("ipin2023-floor0"), Format::Gsd),
        (synthetic.join("A/survey-01.csv.gz"), Format::Csv),
        (synthetic.join("A"), Format::Csv),
    ];
    for (path, format) in cases {
        assert_eq!(
            detect_format(&path).unwrap(),
            Some(format),
            "{}",
            path.display()
        );
    }
    let dir = std::env::temp_dir().join(format!("sensor-log-detect-{}", std::process::id()));
    let empty = dir.join("empty");
    std::fs::create_dir_all(&empty).unwrap();
    let garbage = dir.join("x.txt");
    std::fs::write(&garbage, [0u8, 159, 146, 150, 7, 1, 2]).unwrap();
    assert_eq!(detect_format(&garbage).unwrap(), None);
    assert!(detect_format(&dir.join("missing.txt")).is_err());
    assert_eq!(detect_format(&empty).unwrap(), None);
    std::fs::remove_dir_all(&dir).unwrap();
}

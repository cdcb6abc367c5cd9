//! Whole-log loading, directories, format detection.

use std::path::PathBuf;

use sensor_log::{list_logs, Error, Format, Log, ReadOptions, SkipReason};

#[test]
fn log_sorts_each_stream_stably_and_drops_exact_duplicates() {
    let text =
        "# magloc-csv 1\nA,0.02,1,0,0\nA,0.01,2,0,0\nA,0.02,1,0,0\nA,0.02,3,0,0\nG,0.5,0,0,0\n\
W,5,1,1\nW,3,2,2\nW,5,9,9\nT,1,0,0\n";
    let log = Log::read(text.as_bytes(), Format::Csv, ReadOptions::default()).unwrap();
    let a: Vec<(f64, f64)> = log.accel.iter().map(|s| (s.t_s, s.xyz[0])).collect();
    // Sorted by time, file order among equal times, the exact duplicate dropped.
    assert_eq!(a, [(0.01, 2.0), (0.02, 1.0), (0.02, 3.0)]);
    assert_eq!(log.report.duplicates_dropped, 1);
    assert_eq!(
        log.report.time_backwards.get(sensor_log::RecordKind::Accel),
        1
    );
    // Waypoints at t = 5 were not adjacent in the file: the second is dropped here.
    let w: Vec<(f64, f64)> = log.waypoints().map(|p| (p.t_s, p.x_m)).collect();
    assert_eq!(w, [(3.0, 2.0), (5.0, 1.0)]);
    assert_eq!(
        log.report.skipped_by_reason[&SkipReason::ConflictingWaypoint],
        1
    );
    assert_eq!(log.positions.len(), 3);
    assert_eq!(log.sensor_span_s(), Some((0.01, 0.5)));
}

#[test]
fn many_records_at_one_time_cost_linear_time() {
    // 100 000 distinct samples at t = 0 (a quadratic duplicate search would not finish),
    // each followed by an exact duplicate.
    let mut text = String::from("# magloc-csv 1\n");
    for i in 0..100_000 {
        let line = format!("G,0,{i},0,0\n");
        text.push_str(&line);
        text.push_str(&line);
    }
    let log = Log::read(text.as_bytes(), Format::Csv, ReadOptions::default()).unwrap();
    assert_eq!(log.gyro.len(), 100_000);
    assert_eq!(log.report.duplicates_dropped, 100_000);
    assert_eq!(log.gyro[99_999].xyz[0], 99_999.0);
}

#[test]
fn log_level_warnings_respect_the_listing_limit() {
    // Found by the fuzzer: same-time waypoints found after sorting were listed beyond
    // `max_warnings`.
    let mut text = String::from("# magloc-csv 1\nA,0,1,2,3\n");
    for i in 0..40 {
        text.push_str(&format!("W,{i},1,1\n"));
    }
    for i in 0..40 {
        text.push_str(&format!("W,{i},2,2\n"));
    }
    let opts = ReadOptions {
        max_warnings: 5,
        ..Default::default()
    };
    let log = Log::read(text.as_bytes(), Format::Csv, opts).unwrap();
    assert_eq!(log.report.warnings.len(), 5);
    assert_eq!(log.report.skipped(), 40);
    assert_eq!(log.report.warnings_not_listed, 35);
    assert_eq!(log.positions.len(), 40);
}

#[test]
fn format_detection() {
    assert_eq!(
        Format::detect(b"# magloc-csv 1\nA,0,1,2,3\n"),
        Some(Format::Csv)
    );
    assert_eq!(
        Format::detect(b"% LogFile created by the 'GetSensorData' App"),
        Some(Format::Gsd)
    );
    assert_eq!(
        Format::detect(b"\n\nACCE;0.1;5.1;1;2;3;3\n"),
        Some(Format::Gsd)
    );
    assert_eq!(
        Format::detect(b"#\tstartTime:1574559495255\n"),
        Some(Format::Ilc)
    );
    assert_eq!(
        Format::detect(b"1574559495401\tTYPE_ACCELEROMETER\t1\t2\t3\n"),
        Some(Format::Ilc)
    );
    assert_eq!(Format::detect(b"A,0.1,1,2,3\n"), Some(Format::Csv));
    assert_eq!(Format::detect(b"\x00\x01\x02binary"), None);
    assert_eq!(Format::detect(b""), None);
    assert_eq!("GSD".parse::<Format>(), Ok(Format::Gsd));
    assert!("xml".parse::<Format>().is_err());
    assert_eq!(Format::Ilc.to_string(), "ilc");
}

fn temp_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("sensor-log-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

#[test]
fn list_logs_sorts_by_name_and_filters_by_extension() {
    let d = temp_dir("list");
    for n in [
        "b.txt",
        "a.txt",
        "c.TXT",
        ".hidden.txt",
        "notes.md",
        "x.csv",
    ] {
        std::fs::write(d.join(n), "x").unwrap();
    }
    std::fs::create_dir(d.join("sub.txt")).unwrap();
    let names = |v: Vec<PathBuf>| -> Vec<String> {
        v.iter()
            .map(|p| p.file_name().unwrap().to_string_lossy().into_owned())
            .collect()
    };
    assert_eq!(
        names(list_logs(&d, Format::Ilc).unwrap()),
        ["a.txt", "b.txt", "c.TXT"]
    );
    assert_eq!(names(list_logs(&d, Format::Csv).unwrap()), ["x.csv"]);
    assert_eq!(
        names(list_logs(&d.join("b.txt"), Format::Csv).unwrap()),
        ["b.txt"]
    );
    assert!(matches!(
        list_logs(&d.join("missing"), Format::Csv),
        Err(Error::Io { .. })
    ));
    // An ILC floor folder stands for its path_data_files/.
    let floor = temp_dir("floor");
    std::fs::create_dir(floor.join("path_data_files")).unwrap();
    std::fs::write(floor.join("path_data_files").join("w1.txt"), "x").unwrap();
    assert_eq!(names(list_logs(&floor, Format::Ilc).unwrap()), ["w1.txt"]);
    let empty = temp_dir("empty");
    let e = list_logs(&empty, Format::Gsd).unwrap_err();
    assert!(e.to_string().contains("no *.txt log files"), "{e}");
    // Opening a directory as a log is an error, not a panic.
    let e = Log::open(&d, Format::Csv, ReadOptions::default()).unwrap_err();
    assert!(e.path().is_some(), "{e}");
    for p in [d, floor, empty] {
        let _ = std::fs::remove_dir_all(p);
    }
}

#[test]
fn gzip_compressed_logs_are_opened_and_listed() {
    use std::io::Write;
    let d = temp_dir("gz");
    let text = "# magloc-csv 1\nA,0,1,2,3\nW,0,1,1\n";
    let mut enc = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::default());
    enc.write_all(text.as_bytes()).unwrap();
    std::fs::write(d.join("walk.csv.gz"), enc.finish().unwrap()).unwrap();
    std::fs::write(d.join("plain.csv"), text).unwrap();
    let files = list_logs(&d, Format::Csv).unwrap();
    assert_eq!(files.len(), 2);
    for f in &files {
        let log = Log::open(f, Format::Csv, ReadOptions::default()).unwrap();
        assert_eq!(
            (log.accel.len(), log.positions.len()),
            (1, 1),
            "{}",
            f.display()
        );
    }
    // A truncated gzip stream is an error, not a panic.
    let mut enc = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::default());
    enc.write_all(text.repeat(100).as_bytes()).unwrap();
    let gz = enc.finish().unwrap();
    std::fs::write(d.join("cut.csv.gz"), &gz[..gz.len() / 2]).unwrap();
    assert!(Log::open(&d.join("cut.csv.gz"), Format::Csv, ReadOptions::default()).is_err());
    let _ = std::fs::remove_dir_all(d);
}

//! magloc CSV reader and writer.

use proptest::prelude::*;
use sensor_log::{
    CsvWriter, Error, Format, Log, LogReader, MagCalibration, MagSample, MagUncalibratedSample,
    PositionFix, ReadOptions, Record, SkipReason, Vec3Sample,
};

const EXAMPLE: &str =
    "# magloc-csv 1\n# building=A\n# role=survey\n# phone=midrange-1\n# imu_rate_hz=100\n\
kind,t_s,v1,v2,v3\nA,0.000000,0.0312,0.1021,9.8123\nG,0.000000,0.00121,-0.00042,0.00010\n\
M,0.004000,21.33,-5.10,-44.82\nW,0.000000,12.500,3.000\nT,0.010000,12.501,3.000,1.5708\n";

#[test]
#[allow(clippy::approx_constant)] // 1.5708 is the heading in docs/formats.md's example
fn reads_the_formats_md_example() {
    let log = Log::read(EXAMPLE.as_bytes(), Format::Csv, ReadOptions::default()).unwrap();
    assert_eq!(log.meta.site.as_deref(), Some("A"));
    assert_eq!(log.meta.model.as_deref(), Some("midrange-1"));
    assert_eq!(log.meta.get("role"), Some("survey"));
    assert_eq!(log.meta.get("imu_rate_hz"), Some("100"));
    assert_eq!(log.meta.mag_calibration, MagCalibration::Uncalibrated);
    assert_eq!(log.accel[0].xyz, [0.0312, 0.1021, 9.8123]);
    assert_eq!(log.gyro[0].xyz, [0.00121, -0.00042, 0.00010]);
    assert_eq!(log.mag[0].t_s, 0.004);
    assert_eq!(log.positions.len(), 2);
    assert_eq!(log.positions[0], PositionFix::waypoint(0.0, 12.5, 3.0));
    assert_eq!(
        log.positions[1],
        PositionFix::truth(0.01, 12.501, 3.0, Some(1.5708))
    );
    assert_eq!(log.report.skipped(), 0);
}

#[test]
fn crlf_blank_lines_and_truth_without_heading() {
    let text = "# magloc-csv 1\r\n\r\nA,0,1,2,3\r\nT,0.5,1,2\r\n\r\n";
    let log = Log::read(text.as_bytes(), Format::Csv, ReadOptions::default()).unwrap();
    assert_eq!(log.accel.len(), 1);
    assert_eq!(log.positions[0].heading_rad, None);
}

#[test]
fn malformed_lines_are_reported_with_line_numbers() {
    let text = "# magloc-csv 1\n# no equals sign\nA,0,1,2,3\nX,0,1,2,3\nA,0,1,2\nG,zero,1,2,3\nM,1,NaN,2,3\nW,2,1,2\nW,2,1,3\nT,inf,1,2\n";
    let log = Log::read(text.as_bytes(), Format::Csv, ReadOptions::default()).unwrap();
    let got: Vec<(u64, SkipReason)> = log
        .report
        .warnings
        .iter()
        .map(|w| (w.line, w.reason))
        .collect();
    assert_eq!(
        got,
        [
            (2, SkipReason::BadMetadata),
            (4, SkipReason::UnknownKind),
            (5, SkipReason::FieldCount),
            (6, SkipReason::BadNumber),
            (7, SkipReason::NonFinite),
            (9, SkipReason::ConflictingWaypoint),
            (10, SkipReason::NonFinite),
        ]
    );
}

/// A file cut off mid-line (a copy or a recording interrupted): its last line is
/// skipped as any malformed line, and the report says that the file looks cut off there
/// (session 19: before, only "wrong number of fields ×1 (lines 5)"). A last line without
/// a line break that parses, or a malformed last line with one, is no cut.
#[test]
fn a_file_cut_off_mid_line_is_reported_as_such() {
    let head = "# magloc-csv 1\nA,0,1,2,3\nG,0,1,2,3\nM,0,20,0,-40\n";
    let read =
        |text: String| Log::read(text.as_bytes(), Format::Csv, ReadOptions::default()).unwrap();
    let cut = read(format!("{head}A,0.01,1,2"));
    assert_eq!(cut.report.cut_last_line, Some(5));
    assert_eq!(cut.report.skipped(), 1);
    let summary = cut.report.summary();
    assert!(
        summary
            .contains("the last line (5) stops without a line break: the file looks cut off there"),
        "{summary}"
    );
    for whole in [
        format!("{head}A,0.01,1,2,3"),
        format!("{head}A,0.01,1,2\n"),
        head.to_string(),
    ] {
        let log = read(whole);
        assert_eq!(log.report.cut_last_line, None);
        assert!(!log.report.summary().contains("cut off"));
    }
}

#[test]
fn header_errors() {
    let e = Log::read(&b""[..], Format::Csv, ReadOptions::default()).unwrap_err();
    assert!(matches!(e, Error::Empty { .. }), "{e}");
    let e = Log::read(
        &b"# magloc-csv 2\nA,0,1,2,3\n"[..],
        Format::Csv,
        ReadOptions::default(),
    )
    .unwrap_err();
    assert!(
        e.to_string().contains("version \"2\" is not supported"),
        "{e}"
    );
    let e = Log::read(&b"A,0,1,2,3\n"[..], Format::Csv, ReadOptions::default()).unwrap_err();
    assert!(matches!(e, Error::WrongFormat { line: 1, .. }), "{e}");
    let ilc = "#\tstartTime:1574559495255\n1574559495401\tTYPE_ACCELEROMETER\t1\t2\t3\t3\n";
    let e = Log::read(ilc.as_bytes(), Format::Csv, ReadOptions::default()).unwrap_err();
    assert!(e.to_string().contains("use --format ilc"), "{e}");
    let e = Log::read(
        &b"# magloc-csv 1\n# phone=x\nkind,t_s,v1,v2,v3\n"[..],
        Format::Csv,
        ReadOptions::default(),
    )
    .unwrap_err();
    assert!(matches!(e, Error::NoSensorRecords { .. }), "{e}");
}

#[test]
fn writer_refuses_what_the_format_cannot_hold() {
    assert!(CsvWriter::new(Vec::new(), &[("a=b", "c")]).is_err());
    assert!(CsvWriter::new(Vec::new(), &[("a", "line\nbreak")]).is_err());
    let mut w = CsvWriter::new(Vec::new(), &[]).unwrap();
    let bad_t = Record::Accel(Vec3Sample {
        t_s: f64::NAN,
        xyz: [0.0; 3],
    });
    assert!(matches!(
        w.write_record(&bad_t),
        Err(Error::Unwritable { .. })
    ));
    let bad_p = Record::Position(PositionFix::waypoint(1.0, f64::INFINITY, 0.0));
    assert!(w.write_record(&bad_p).is_err());
}

#[test]
fn uncalibrated_magnetometer_is_written_as_raw_m() {
    let mut w = CsvWriter::new(Vec::new(), &[("phone", "p")]).unwrap();
    let r = Record::MagUncalibrated(MagUncalibratedSample {
        t_s: 1.0,
        raw_ut: [1.0, 2.0, 3.0],
        bias_ut: [9.0; 3],
    });
    w.write_record(&r).unwrap();
    let bytes = w.finish().unwrap();
    let text = String::from_utf8(bytes).unwrap();
    assert_eq!(
        text,
        "# magloc-csv 1\n# phone=p\nkind,t_s,v1,v2,v3\nM,1,1,2,3\n"
    );
}

#[test]
fn non_finite_sensor_values_round_trip_when_allowed() {
    let mut w = CsvWriter::new(Vec::new(), &[]).unwrap();
    w.write_record(&Record::Gyro(Vec3Sample {
        t_s: 0.5,
        xyz: [f64::NAN, f64::INFINITY, -f64::INFINITY],
    }))
    .unwrap();
    let bytes = w.finish().unwrap();
    let opts = ReadOptions {
        allow_non_finite: true,
        ..Default::default()
    };
    let log = Log::read(&bytes[..], Format::Csv, opts).unwrap();
    let g = log.gyro[0].xyz;
    assert!(g[0].is_nan() && g[1] == f64::INFINITY && g[2] == f64::NEG_INFINITY);
    assert!(Log::read(&bytes[..], Format::Csv, ReadOptions::default()).is_err());
}

fn finite() -> impl Strategy<Value = f64> + Clone {
    prop_oneof![
        -1e3f64..1e3,
        any::<f64>().prop_filter("finite", |x| x.is_finite()),
        Just(0.0),
        Just(-0.0),
        Just(1e-300),
    ]
}

fn record() -> impl Strategy<Value = Record> {
    let t = 0.0f64..1e5;
    let v3 = || [finite(), finite(), finite()];
    prop_oneof![
        (t.clone(), v3()).prop_map(|(t_s, xyz)| Record::Accel(Vec3Sample { t_s, xyz })),
        (t.clone(), v3()).prop_map(|(t_s, xyz)| Record::Gyro(Vec3Sample { t_s, xyz })),
        (t.clone(), v3()).prop_map(|(t_s, field_ut)| Record::Mag(MagSample { t_s, field_ut })),
        (t.clone(), finite(), finite())
            .prop_map(|(t, x, y)| Record::Position(PositionFix::waypoint(t, x, y))),
        (t, finite(), finite(), proptest::option::of(-4.0f64..4.0))
            .prop_map(|(t, x, y, h)| Record::Position(PositionFix::truth(t, x, y, h))),
    ]
}

proptest! {
    #![proptest_config(ProptestConfig { cases: std::env::var("PROPTEST_CASES").ok().and_then(|s| s.parse().ok()).unwrap_or(128), ..ProptestConfig::default() })]

    /// Writing then reading gives the same records, bit for bit, in the same order.
    #[test]
    fn round_trip(recs in proptest::collection::vec(record(), 1..60), phone in "[a-z0-9 -]{0,12}") {
        let mut w = CsvWriter::new(Vec::new(), &[("phone", phone.as_str()), ("role", "test")]).unwrap();
        // The reader drops a second waypoint at the same time; keep waypoint times unique.
        let mut recs = recs;
        let mut seen = std::collections::HashSet::new();
        recs.retain(|r| match r { Record::Position(p) if p.kind == sensor_log::PositionKind::Waypoint => seen.insert(p.t_s.to_bits()), _ => true });
        // A log needs one sensor record.
        recs.push(Record::Accel(Vec3Sample { t_s: 1.0, xyz: [0.1, 0.2, 9.8] }));
        for r in &recs {
            w.write_record(r).unwrap();
        }
        let bytes = w.finish().unwrap();
        let reader = LogReader::new(&bytes[..], Format::Csv, ReadOptions::default()).unwrap();
        prop_assert_eq!(reader.meta().model.as_deref(), Some(phone.trim()));
        let back: Vec<Record> = reader.collect::<Result<_, _>>().unwrap();
        prop_assert_eq!(back.len(), recs.len());
        for (a, b) in recs.iter().zip(&back) {
            prop_assert_eq!(a, b);
        }
    }
}

//! ILC path-file reader on small inline snippets, one per feature and defect.

use sensor_log::{
    Error, Format, IlcReader, Log, LogReader, MagChoice, ReadOptions, Record, RecordKind,
    SkipReason,
};

const HEADER: &str = "#\tstartTime:1574559495255\n\
#\tSiteID:5dd3d7732a57a34356595932\tSiteName:Mall\tFloorId:x\tFloorName:F1\n\
#\tBrand:OPPO\tModel:PBCM10\tAndroidName:8.1.0\tAPILevel:27\t\n";

fn read(text: &str) -> Log {
    Log::read(text.as_bytes(), Format::Ilc, ReadOptions::default()).unwrap()
}

fn read_err(text: &str) -> Error {
    Log::read(text.as_bytes(), Format::Ilc, ReadOptions::default()).unwrap_err()
}

#[test]
fn reads_header_and_records_relative_to_start_time() {
    let text = format!(
        "{HEADER}1574559495263\tTYPE_WAYPOINT\t81.317215\t93.31349\n\
1574559495401\tTYPE_ACCELEROMETER\t-0.85562134\t1.8243561\t9.826508\t2\n\
1574559495401\tTYPE_MAGNETIC_FIELD\t29.78363\t6.427002\t-30.062866\t3\n\
1574559495401\tTYPE_GYROSCOPE\t-0.3919525\t-0.07966614\t0.09211731\t3\n\
1574559495401\tTYPE_MAGNETIC_FIELD_UNCALIBRATED\t-18.0\t-74.9\t-322.4\t-47.8\t-81.3\t-292.3\t3\n\
#\tendTime:1574559526762\n"
    );
    let log = read(&text);
    assert_eq!(log.meta.brand.as_deref(), Some("OPPO"));
    assert_eq!(log.meta.model.as_deref(), Some("PBCM10"));
    assert_eq!(log.meta.site.as_deref(), Some("Mall"));
    assert_eq!(log.meta.floor.as_deref(), Some("F1"));
    assert_eq!(log.meta.t0_unix_ms, Some(1574559495255));
    assert_eq!(log.meta.get("endTime"), Some("1574559526762"));
    assert_eq!(log.accel.len(), 1);
    assert_eq!(log.accel[0].t_s, 0.146);
    assert_eq!(log.accel[0].xyz, [-0.85562134, 1.8243561, 9.826508]);
    assert_eq!(log.gyro[0].xyz[2], 0.09211731);
    assert_eq!(log.mag[0].field_ut, [29.78363, 6.427002, -30.062866]);
    // Uncalibrated magnetometer only when asked for.
    assert!(log.mag_uncalibrated.is_empty());
    assert_eq!(log.positions.len(), 1);
    assert_eq!(
        (log.positions[0].x_m, log.positions[0].y_m),
        (81.317215, 93.31349)
    );
    assert_eq!(log.positions[0].t_s, 0.008);
    assert_eq!(log.report.skipped(), 0);
    assert_eq!(
        log.report
            .ignored_types
            .get("TYPE_MAGNETIC_FIELD_UNCALIBRATED"),
        Some(&1)
    );
}

#[test]
fn uncalibrated_magnetometer_on_request() {
    let text = format!(
        "{HEADER}1574559495401\tTYPE_MAGNETIC_FIELD\t29.7\t6.4\t-30.0\t3\n\
1574559495401\tTYPE_MAGNETIC_FIELD_UNCALIBRATED\t-18.0\t-74.9\t-322.4\t-47.8\t-81.3\t-292.3\t3\n\
1574559495411\tTYPE_ACCELEROMETER\t0\t0\t9.8\t3\n"
    );
    let only = ReadOptions {
        ilc_mag: MagChoice::Uncalibrated,
        ..Default::default()
    };
    let log = Log::read(text.as_bytes(), Format::Ilc, only).unwrap();
    assert!(log.mag.is_empty());
    assert_eq!(log.mag_uncalibrated[0].raw_ut, [-18.0, -74.9, -322.4]);
    assert_eq!(log.mag_uncalibrated[0].bias_ut, [-47.8, -81.3, -292.3]);
    let both = ReadOptions {
        ilc_mag: MagChoice::Both,
        ..Default::default()
    };
    let log = Log::read(text.as_bytes(), Format::Ilc, both).unwrap();
    assert_eq!((log.mag.len(), log.mag_uncalibrated.len()), (1, 1));
}

#[test]
fn without_start_time_the_first_record_is_time_zero() {
    let text = "1000000002000\tTYPE_ACCELEROMETER\t0\t0\t9.8\t3\n1000000002020\tTYPE_GYROSCOPE\t0\t0\t0.1\n";
    let log = read(text);
    assert_eq!(log.accel[0].t_s, 0.0);
    assert_eq!(log.gyro[0].t_s, 0.02);
    assert_eq!(log.meta.t0_unix_ms, Some(1000000002000));
}

#[test]
fn an_absurd_start_time_is_ignored() {
    // An i64-extreme startTime would overflow `ms - t0`; it is not a timestamp.
    let text =
        "#\tstartTime:-9223372036854775808\n1000000002000\tTYPE_ACCELEROMETER\t0\t0\t9.8\t3\n";
    let log = read(text);
    assert_eq!(log.accel[0].t_s, 0.0);
    assert_eq!(log.meta.t0_unix_ms, Some(1000000002000));
}

#[test]
fn other_types_are_skipped_and_counted() {
    let text = format!(
        "{HEADER}1574559497191\tTYPE_WIFI\tFMI\ta8:0c:ca:03:9d:d7\t-49\t2422\t1574559495450\n\
1574559496436\tTYPE_BEACON\t9195B3AD\t0\t0\t-56\t-93\t45.03\tE0:78:A3:3D:B5:D6\t1574559496436\n\
1574559495323\tTYPE_SENSOR_MAGNETIC_FIELD_ACCURACY_CHANGED\t3\n\
1574559495401\tTYPE_ROTATION_VECTOR\t0.1\t0.2\t0.3\t0\n\
1574559495401\tTYPE_ACCELEROMETER\t0\t0\t9.8\t3\n"
    );
    let log = read(&text);
    assert_eq!(log.accel.len(), 1);
    assert_eq!(log.report.skipped(), 0);
    assert_eq!(log.report.ignored_types.len(), 4);
    assert_eq!(log.report.ignored_types["TYPE_WIFI"], 1);
}

#[test]
fn a_line_run_into_the_next_is_split_and_both_records_recovered() {
    // The accuracy `3` of the accelerometer line is followed directly by the next
    // line's timestamp: `31574559495421`.
    let text = format!(
        "{HEADER}1574559495401\tTYPE_ACCELEROMETER\t-0.85\t1.82\t9.82\t31574559495421\tTYPE_GYROSCOPE\t-0.51\t-0.21\t0.08\t3\n\
1574559495441\tTYPE_ACCELEROMETER\t1\t2\t3\t3\n"
    );
    let log = read(&text);
    assert_eq!(log.report.split_lines, 1);
    assert_eq!(log.report.split_records, 2);
    assert_eq!(log.report.skipped(), 0, "{}", log.report.summary());
    assert_eq!(log.accel.len(), 2);
    assert_eq!(log.accel[0].xyz, [-0.85, 1.82, 9.82]);
    assert_eq!(log.gyro.len(), 1);
    assert_eq!(log.gyro[0].t_s, 0.166);
    assert_eq!(log.gyro[0].xyz, [-0.51, -0.21, 0.08]);
}

#[test]
fn a_float_glued_to_the_next_timestamp_is_split() {
    // A record without accuracy field loses its newline: `9.8123` + `1574559495421`.
    let text = format!(
        "{HEADER}1574559495401\tTYPE_WAYPOINT\t12.5\t9.81231574559495421\tTYPE_MAGNETIC_FIELD\t21.3\t-5.1\t-44.8\t3\
1574559495441\tTYPE_ACCELEROMETER\t1\t2\t3\n"
    );
    let log = read(&text);
    assert_eq!(log.report.split_lines, 1);
    assert_eq!(log.report.split_records, 3);
    assert_eq!((log.positions[0].x_m, log.positions[0].y_m), (12.5, 9.8123));
    assert_eq!(log.mag[0].field_ut, [21.3, -5.1, -44.8]);
    assert_eq!(log.mag[0].t_s, 0.166);
    assert_eq!(log.accel[0].t_s, 0.186);
}

#[test]
fn non_ascii_before_a_type_field_does_not_split_inside_a_char() {
    // Found by fuzzing: a field ending in a multi-byte char before a `TYPE_` field.
    let text = format!(
        "{HEADER}1574559495401\tTYPE_ACCELEROMETER\t1\t2\t3\t3\n\
1574559495402\tTYPE_ACCELEROMETER\t1\t2\t3\t杭州西溪银泰城\tTYPE_GYROSCOPE\t1\t2\t3\n\
杭州\tTYPE_GYROSCOPE\t1\t2\t3\n"
    );
    let log = read(&text);
    // Not a record start (no timestamp before it): the accelerometer line has too many
    // fields.
    assert_eq!(log.accel.len(), 1);
    assert!(log.gyro.is_empty());
    assert_eq!(log.report.skipped_by_reason[&SkipReason::FieldCount], 1);
    assert_eq!(log.report.skipped_by_reason[&SkipReason::BadNumber], 1);
}

#[test]
fn a_value_that_looks_like_a_type_is_not_a_record_start() {
    // A WiFi network named `TYPE_X`, and a run-together line whose second half starts
    // with a field `TYPE_...` not preceded by a timestamp.
    let text = format!(
        "{HEADER}1574559497191\tTYPE_WIFI\tTYPE_X\ta8:0c:ca:03:9d:d7\t-49\t2422\t1574559495450\n\
1574559495401\tTYPE_ACCELEROMETER\t1\t2\t3\t3\n"
    );
    let log = read(&text);
    assert_eq!(log.report.skipped(), 0, "{}", log.report.summary());
    assert_eq!(log.report.split_lines, 0);
    assert_eq!(log.report.ignored_types["TYPE_WIFI"], 1);
}

#[test]
fn an_implausible_recovered_timestamp_is_refused() {
    // The glued field ends in digits that are not a time near the line's own.
    let text = format!(
        "{HEADER}1574559495401\tTYPE_ACCELEROMETER\t1\t2\t3\t39999999999999\tTYPE_GYROSCOPE\t1\t2\t3\n\
1574559495441\tTYPE_ACCELEROMETER\t1\t2\t3\t3\n"
    );
    let log = read(&text);
    assert_eq!(log.accel.len(), 2);
    assert!(log.gyro.is_empty());
    assert_eq!(
        log.report.skipped_by_reason[&SkipReason::ImplausibleTimestamp],
        1
    );
    assert_eq!(log.report.warnings[0].line, 4);
}

#[test]
fn interleaved_waypoints_are_delivered_in_file_order_and_sorted_by_log() {
    let text = format!(
        "{HEADER}1574559495401\tTYPE_ACCELEROMETER\t1\t2\t3\t3\n\
1574559499000\tTYPE_WAYPOINT\t2\t2\n\
1574559495421\tTYPE_ACCELEROMETER\t1\t2\t3\t3\n\
1574559497000\tTYPE_WAYPOINT\t1\t1\n\
1574559495441\tTYPE_ACCELEROMETER\t1\t2\t3\t3\n"
    );
    let recs: Vec<Record> = IlcReader::new(text.as_bytes(), ReadOptions::default())
        .unwrap()
        .collect::<Result<_, _>>()
        .unwrap();
    assert_eq!(recs.len(), 5);
    assert!(matches!(recs[1], Record::Position(p) if p.x_m == 2.0));
    let log = read(&text);
    assert_eq!(log.report.time_backwards.get(RecordKind::Waypoint), 1);
    assert_eq!(log.report.time_backwards.get(RecordKind::Accel), 0);
    assert_eq!(log.positions[0].x_m, 1.0);
    assert_eq!(log.positions[1].x_m, 2.0);
}

#[test]
fn a_second_waypoint_at_the_same_time_is_dropped_and_counted() {
    let text = format!(
        "{HEADER}1574559495401\tTYPE_ACCELEROMETER\t1\t2\t3\t3\n\
1574559496000\tTYPE_WAYPOINT\t5\t6\n\
1574559496000\tTYPE_WAYPOINT\t5\t6\n\
1574559496000\tTYPE_WAYPOINT\t5.5\t6\n\
1574559497000\tTYPE_WAYPOINT\t7\t8\n"
    );
    let log = read(&text);
    assert_eq!(log.positions.len(), 2);
    assert_eq!(log.positions[0].x_m, 5.0);
    assert_eq!(
        log.report.skipped_by_reason[&SkipReason::DuplicateWaypoint],
        1
    );
    assert_eq!(
        log.report.skipped_by_reason[&SkipReason::ConflictingWaypoint],
        1
    );
    let lines: Vec<u64> = log.report.warnings.iter().map(|w| w.line).collect();
    assert_eq!(lines, [6, 7]);
}

#[test]
fn malformed_lines_are_skipped_with_line_numbers() {
    let text = format!(
        "{HEADER}1574559495401\tTYPE_ACCELEROMETER\t1\t2\t3\t3\n\
1574559495421\tTYPE_ACCELEROMETER\t1\t2\n\
1574559495441\tTYPE_GYROSCOPE\t1\tx\t3\n\
1574559495461\tTYPE_MAGNETIC_FIELD\tNaN\t1\t2\n\
garbage line\n\
\n\
1574559495481\tTYPE_ACCELEROMETER\t1\t2\t3\t3\r\n"
    );
    let log = read(&text);
    assert_eq!(log.accel.len(), 2, "CRLF line accepted");
    let got: Vec<(u64, SkipReason)> = log
        .report
        .warnings
        .iter()
        .map(|w| (w.line, w.reason))
        .collect();
    assert_eq!(
        got,
        [
            (5, SkipReason::FieldCount),
            (6, SkipReason::BadNumber),
            (7, SkipReason::NonFinite),
            (8, SkipReason::MissingType)
        ]
    );
    assert!(
        log.report
            .summary()
            .contains("wrong number of fields ×1 (lines 5)"),
        "{}",
        log.report.summary()
    );
    // NaN kept when asked.
    let opts = ReadOptions {
        allow_non_finite: true,
        ..Default::default()
    };
    let log = Log::read(text.as_bytes(), Format::Ilc, opts).unwrap();
    assert!(log.mag[0].field_ut[0].is_nan());
}

#[test]
fn invalid_utf8_line_is_skipped() {
    let mut bytes = format!("{HEADER}1574559495401\tTYPE_ACCELEROMETER\t1\t2\t3\t3\n").into_bytes();
    bytes.extend_from_slice(b"15745594\xff\xfe95421\tTYPE_GYROSCOPE\t1\t2\t3\n");
    let log = Log::read(&bytes[..], Format::Ilc, ReadOptions::default()).unwrap();
    assert_eq!(log.report.skipped_by_reason[&SkipReason::InvalidUtf8], 1);
    assert_eq!(log.report.warnings[0].line, 5);
}

#[test]
fn unreadable_inputs_are_clear_errors() {
    assert!(matches!(read_err(""), Error::Empty { .. }));
    assert!(matches!(read_err("\n\n  \n"), Error::Empty { .. }));
    let e = read_err(HEADER);
    assert!(matches!(e, Error::NoSensorRecords { .. }), "{e}");
    let e = read_err(&format!(
        "{HEADER}1574559496000\tTYPE_WAYPOINT\t5\t6\n1574559497000\tTYPE_WAYPOINT\t7\t6\n"
    ));
    assert!(e.to_string().contains("2 position records"), "{e}");
    // A GetSensorData file given as ILC.
    let gsd = "% LogFile created by the 'GetSensorData' App for Android.\n%\nACCE;0.1;5.1;1;2;3;3\nPOSI;1.0;1;49.46;11.11;0;100\n";
    let e = read_err(gsd);
    assert!(e.to_string().contains("use --format gsd"), "{e}");
    // Binary garbage with newlines.
    let junk: Vec<u8> = (0..200_000u32)
        .map(|i| (i.wrapping_mul(2654435761) >> 13) as u8)
        .collect();
    let e = Log::read(&junk[..], Format::Ilc, ReadOptions::default()).unwrap_err();
    assert!(
        matches!(
            e,
            Error::WrongFormat { .. } | Error::LineTooLong { .. } | Error::NoSensorRecords { .. }
        ),
        "{e}"
    );
}

#[test]
fn long_lines_are_refused() {
    let opts = ReadOptions {
        max_line_bytes: 100,
        ..Default::default()
    };
    let text = format!(
        "{HEADER}1574559495401\tTYPE_ACCELEROMETER\t1\t2\t3\t3\n1574559495401\tTYPE_WIFI\t{}\n",
        "x".repeat(500)
    );
    let e = LogReader::new(text.as_bytes(), Format::Ilc, opts.clone());
    // The header lines are shorter than 100 bytes except the site line.
    let e = match e {
        Err(e) => e,
        Ok(r) => r.collect::<Result<Vec<_>, _>>().unwrap_err(),
    };
    assert!(matches!(e, Error::LineTooLong { limit: 100, .. }), "{e}");
    assert!(e.to_string().contains("longer than 100 bytes"));
    // A reader never reads past a too-long line even without any newline.
    let one_line = vec![b'7'; 10_000];
    let e = Log::read(&one_line[..], Format::Ilc, opts).unwrap_err();
    assert!(matches!(e, Error::LineTooLong { line: 1, .. }), "{e}");
}

#[test]
fn many_warnings_are_counted_but_not_all_listed() {
    let mut text = format!("{HEADER}1574559495401\tTYPE_ACCELEROMETER\t1\t2\t3\t3\n");
    for _ in 0..50 {
        text.push_str("1574559495401\tTYPE_ACCELEROMETER\t1\t2\n");
    }
    let opts = ReadOptions {
        max_warnings: 10,
        ..Default::default()
    };
    let log = Log::read(text.as_bytes(), Format::Ilc, opts).unwrap();
    assert_eq!(log.report.warnings.len(), 10);
    assert_eq!(log.report.warnings_not_listed, 40);
    assert_eq!(log.report.skipped(), 50);
}

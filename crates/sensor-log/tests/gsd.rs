//! GetSensorData reader on small inline snippets.

use sensor_log::{Error, Format, GeoReference, GsdReader, Log, ReadOptions, Record, SkipReason};

const HEADER: &str = "% LogFile created by the 'GetSensorData' App for Android.\n\
% Date of creation: Wed Jun 14 10:00:58 GMT+02:00 2023\n\
% Phone used for this logfile:\n\
% Manufacturer:            \tsamsung\n\
% Model:                   \tSM-A520F\n\
% Magnetometer data:  \t'MAGN;AppTimestamp(s);SensorTimestamp(s);Mag_X(uT);;Mag_Y(uT);Mag_Z(uT);Accuracy(integer)'\n\
% POSI Reference:    \t\t'POSI;Timestamp(s);Counter;Latitude(degrees); Longitude(degrees);floor ID(0,1,2..4);Building ID(0,1,2..3);'\n\
%\n";

/// Sensor lines from app time `t0` for `n` samples at 50 Hz with sensor clock
/// `app + offset - latency`, latency cycling 0..9 ms.
fn sensor_lines(t0: f64, n: usize, offset: f64) -> String {
    let mut s = String::new();
    for i in 0..n {
        let app = t0 + i as f64 * 0.02;
        let latency = (i % 10) as f64 * 0.001;
        let sensor = app + offset - latency;
        let tag = ["ACCE", "GYRO", "MAGN"][i % 3];
        s.push_str(&format!("{tag};{app:.4};{sensor:.4};0.1;0.2;9.8;3\n"));
        if i % 7 == 0 {
            s.push_str(&format!(
                "AHRS;{app:.4};{sensor:.4};49.9;11.5;-16.5;0.42;0.03;-0.08;3\n"
            ));
        }
    }
    s
}

fn read(text: &str, opts: ReadOptions) -> Log {
    Log::read(text.as_bytes(), Format::Gsd, opts).unwrap()
}

#[test]
fn reads_header_sensors_and_positions() {
    let text = format!(
        "{HEADER}{}POSI;2.0000;1;49.461316433032;11.110964442580;0;100\n{}POSI;9.0000;2;49.461275602490;11.110988346746;0;100\n{}",
        sensor_lines(0.0, 200, 65093.5),
        sensor_lines(4.0, 300, 65093.5),
        sensor_lines(10.0, 200, 65093.5)
    );
    let log = read(&text, ReadOptions::default());
    assert_eq!(log.meta.brand.as_deref(), Some("samsung"));
    assert_eq!(log.meta.model.as_deref(), Some("SM-A520F"));
    assert!(log.meta.start_time.as_deref().unwrap().contains("Jun 14"));
    assert_eq!(log.accel.len() + log.gyro.len() + log.mag.len(), 700);
    assert!(log.report.ignored_types["AHRS"] > 0);
    assert_eq!(log.report.skipped(), 0, "{}", log.report.summary());
    // Sensor times are the SensorTimestamp as written.
    assert!((log.accel[0].t_s - 65093.5).abs() < 1e-9);
    // POSI: app time + the upper envelope of sensor - app (latency 0..9 ms → within 1 ms).
    assert_eq!(log.positions.len(), 2);
    let p = &log.positions[0];
    assert!((p.t_s - (2.0 + 65093.5)).abs() < 0.0015, "{}", p.t_s);
    assert_eq!(p.floor, Some(0));
    // The first landmark is the origin unless a reference is given.
    assert_eq!((p.x_m, p.y_m), (0.0, 0.0));
    let g = log.meta.geo_reference.unwrap();
    assert_eq!(g.lat0_deg, 49.461316433032);
    let q = &log.positions[1];
    let d = (q.x_m.powi(2) + q.y_m.powi(2)).sqrt();
    // 0.0000408° of latitude ≈ 4.54 m, 0.0000239° of longitude ≈ 1.73 m here.
    assert!(
        (q.y_m + 4.54).abs() < 0.01 && (q.x_m - 1.73).abs() < 0.01,
        "{q:?} {d}"
    );
    let [a, b] = log.report.posi_clock_offset_s.unwrap();
    assert!((a - 65093.5).abs() < 0.0015 && (b - 65093.5).abs() < 0.0015);
}

#[test]
fn a_given_reference_is_used_and_kept() {
    let g = GeoReference::new(49.4613, 11.1109).unwrap();
    let text = format!(
        "{HEADER}{}POSI;2.0;1;49.461316433032;11.110964442580;0;100\n{}",
        sensor_lines(0.0, 50, 10.0),
        sensor_lines(2.1, 50, 10.0)
    );
    let log = read(
        &text,
        ReadOptions {
            geo_reference: Some(g),
            ..Default::default()
        },
    );
    assert_eq!(log.meta.geo_reference, Some(g));
    let [x, y] = g.to_local(49.461316433032, 11.110964442580);
    assert_eq!((log.positions[0].x_m, log.positions[0].y_m), (x, y));
    assert!(x > 4.0 && y > 1.0);
}

#[test]
fn posi_before_the_first_sensor_record_and_at_the_end_are_mapped() {
    let text = format!(
        "{HEADER}POSI;0.0100;1;49.46;11.11;1;100\n{}POSI;1.5;2;49.4601;11.11;1;100\n",
        sensor_lines(0.02, 60, 100.0)
    );
    let recs: Vec<Record> = GsdReader::new(text.as_bytes(), ReadOptions::default())
        .unwrap()
        .collect::<Result<_, _>>()
        .unwrap();
    let posi: Vec<f64> = recs
        .iter()
        .filter_map(|r| match r {
            Record::Position(p) => Some(p.t_s),
            _ => None,
        })
        .collect();
    assert_eq!(posi.len(), 2);
    assert!((posi[0] - 100.01).abs() < 0.0015, "{posi:?}");
    assert!((posi[1] - 101.5).abs() < 0.0015, "{posi:?}");
}

#[test]
fn a_posi_time_that_overflows_on_mapping_is_skipped() {
    let text = format!(
        "{HEADER}ACCE;-1e308;1e308;1;2;3;3\nPOSI;1e308;1;49.46;11.11;0;100\nACCE;0.2;5.2;1;2;3;3\n"
    );
    let log = read(&text, ReadOptions::default());
    assert!(log.positions.is_empty());
    assert_eq!(log.report.skipped_by_reason[&SkipReason::NonFinite], 1);
    assert_eq!(
        log.report.warnings[0].line,
        HEADER.lines().count() as u64 + 2
    );
}

#[test]
fn magn_with_the_headers_doubled_separator_is_accepted() {
    let text = format!(
        "{HEADER}MAGN;0.05;65093.54;-2.1;;-34.14;-45.42;0\nMAGN;0.07;65093.56;-2.2;-34.1;-45.4;0\n"
    );
    let log = read(&text, ReadOptions::default());
    assert_eq!(log.mag.len(), 2);
    assert_eq!(log.mag[0].field_ut, [-2.1, -34.14, -45.42]);
}

#[test]
fn defective_lines_are_reported() {
    let text = format!(
        "{HEADER}ACCE;0.1;5.1;1;2;3;3\nACCE;0.2;5.2;1;2\nGYRO;0.3;x;1;2;3;3\nPOSI;0.4;1;95.0;11.1;0;100\n\
POSI;0.5;2;49.46;11.11;zero;100\n@@@\nPOSI;0.6;3;49.46;11.11;0;100\nPOSI;0.6;3;49.46;11.11;0;100\nACCE;0.7;5.7;1;2;3;3\n"
    );
    let log = read(&text, ReadOptions::default());
    let got: Vec<(u64, SkipReason)> = log
        .report
        .warnings
        .iter()
        .map(|w| (w.line, w.reason))
        .collect();
    let h = HEADER.lines().count() as u64;
    assert_eq!(
        got,
        [
            (h + 2, SkipReason::FieldCount),
            (h + 3, SkipReason::BadNumber),
            (h + 4, SkipReason::BadCoordinates),
            (h + 5, SkipReason::BadNumber),
            (h + 6, SkipReason::MissingType),
            (h + 8, SkipReason::DuplicateWaypoint),
        ]
    );
    assert_eq!((log.accel.len(), log.positions.len()), (2, 1));
}

#[test]
fn unreadable_inputs_are_clear_errors() {
    let e = Log::read(&b""[..], Format::Gsd, ReadOptions::default()).unwrap_err();
    assert!(matches!(e, Error::Empty { .. }), "{e}");
    let e = Log::read(HEADER.as_bytes(), Format::Gsd, ReadOptions::default()).unwrap_err();
    assert!(matches!(e, Error::NoSensorRecords { .. }), "{e}");
    let posi_only = format!("{HEADER}POSI;0.6;3;49.46;11.11;0;100\n");
    let e = Log::read(posi_only.as_bytes(), Format::Gsd, ReadOptions::default()).unwrap_err();
    assert!(e.to_string().contains("1 position records"), "{e}");
    let ilc = "#\tstartTime:1574559495255\n1574559495401\tTYPE_ACCELEROMETER\t1\t2\t3\t3\n";
    let e = Log::read(ilc.as_bytes(), Format::Gsd, ReadOptions::default()).unwrap_err();
    assert!(e.to_string().contains("use --format ilc"), "{e}");
}

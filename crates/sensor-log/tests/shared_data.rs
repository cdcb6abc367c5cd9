//! Reads every real log of `../shared/data` (ILC F1 and F2, IPIN 2023 floor 0) when
//! that folder exists, and checks that nothing fails and the counts are sane. Ignored by
//! default (it reads ~190 MB); run with
//! `cargo test -p sensor-log --release --test shared_data -- --ignored --nocapture`.
//! `MAGLOC_SHARED_DATA` overrides the folder.

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::time::Instant;

use sensor_log::{list_logs, Format, Log, MagChoice, ReadOptions, RecordKind};

fn data_dir() -> Option<PathBuf> {
    let dir = std::env::var_os("MAGLOC_SHARED_DATA")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data"));
    dir.is_dir().then_some(dir)
}

#[derive(Default)]
struct Tally {
    files: usize,
    bytes: u64,
    records: [u64; 6],
    skipped: BTreeMap<String, u64>,
    split_lines: u64,
    backwards: [u64; 6],
    duplicates: u64,
    seconds: f64,
    ignored: BTreeMap<String, u64>,
    /// Per phone model: files, and summed accel/gyro/mag rates in Hz.
    rates: BTreeMap<String, (usize, [f64; 3])>,
}

impl Tally {
    fn add(&mut self, path: &std::path::Path, log: &Log, dt: f64) {
        self.files += 1;
        self.bytes += std::fs::metadata(path).map(|m| m.len()).unwrap_or(0);
        for k in RecordKind::ALL {
            self.records[k as usize] += log.report.records.get(k);
            self.backwards[k as usize] += log.report.time_backwards.get(k);
        }
        for (r, n) in &log.report.skipped_by_reason {
            *self.skipped.entry(r.to_string()).or_insert(0) += n;
        }
        self.split_lines += log.report.split_lines;
        for (t, n) in &log.report.ignored_types {
            *self.ignored.entry(t.clone()).or_insert(0) += n;
        }
        let rate = |t: Vec<f64>| {
            if t.len() > 1 {
                (t.len() - 1) as f64 / (t[t.len() - 1] - t[0])
            } else {
                0.0
            }
        };
        let model = format!(
            "{} {}",
            log.meta.brand.as_deref().unwrap_or("?"),
            log.meta.model.as_deref().unwrap_or("?")
        );
        let e = self.rates.entry(model).or_insert((0, [0.0; 3]));
        e.0 += 1;
        e.1[0] += rate(log.accel.iter().map(|s| s.t_s).collect());
        e.1[1] += rate(log.gyro.iter().map(|s| s.t_s).collect());
        e.1[2] += rate(log.mag.iter().map(|s| s.t_s).collect());
        self.duplicates += log.report.duplicates_dropped;
        self.seconds += dt;
    }

    fn print(&self, name: &str) {
        println!(
            "{name}: {} files, {:.1} MB, records accel {} gyro {} mag {} mag_uncal {} waypoints {}, \
             skipped {:?}, split lines {}, out-of-order {:?}, duplicates dropped {}, {:.2} s, {:.0} MB/s",
            self.files,
            self.bytes as f64 / 1e6,
            self.records[0],
            self.records[1],
            self.records[2],
            self.records[3],
            self.records[4],
            self.skipped,
            self.split_lines,
            self.backwards,
            self.duplicates,
            self.seconds,
            self.bytes as f64 / 1e6 / self.seconds.max(1e-9),
        );
        if !self.ignored.is_empty() {
            println!("  ignored types: {:?}", self.ignored);
        }
        for (m, (n, r)) in &self.rates {
            let k = *n as f64;
            println!(
                "  {m}: {n} files, mean rates accel {:.1} Hz, gyro {:.1} Hz, mag {:.1} Hz",
                r[0] / k,
                r[1] / k,
                r[2] / k
            );
        }
    }
}

fn check_log(log: &Log, path: &std::path::Path) {
    let r = &log.report;
    assert!(r.records.get(RecordKind::Accel) > 100, "{}", r.summary());
    assert!(r.records.get(RecordKind::Gyro) > 100, "{}", r.summary());
    assert!(r.records.get(RecordKind::Mag) > 100, "{}", r.summary());
    assert!(
        log.waypoints().count() >= 2,
        "{}: {}",
        path.display(),
        r.summary()
    );
    for w in log.accel.windows(2) {
        assert!(w[1].t_s >= w[0].t_s);
    }
    for w in log.positions.windows(2) {
        assert!(w[1].t_s >= w[0].t_s);
    }
    // Ground truth lies within the sensor time span (small margin for the last mark).
    let (t0, t1) = log.sensor_span_s().unwrap();
    for p in &log.positions {
        assert!(
            p.t_s >= t0 - 1.0 && p.t_s <= t1 + 1.0,
            "{}: waypoint at {} outside [{t0}, {t1}]",
            path.display(),
            p.t_s
        );
    }
}

#[test]
#[ignore = "reads all of ../shared/data; run with --ignored"]
fn read_all_shared_data() {
    let Some(dir) = data_dir() else {
        println!("no shared data folder; skipped");
        return;
    };
    for floor in ["F1", "F2"] {
        let files = list_logs(&dir.join("ilc-site1").join(floor), Format::Ilc).unwrap();
        let mut tally = Tally::default();
        for f in &files {
            let start = Instant::now();
            let opts = ReadOptions {
                ilc_mag: MagChoice::Both,
                ..Default::default()
            };
            let log = Log::open(f, Format::Ilc, opts).unwrap_or_else(|e| panic!("{e}"));
            tally.add(f, &log, start.elapsed().as_secs_f64());
            check_log(&log, f);
            assert_eq!(log.meta.floor.as_deref(), Some(floor));
            assert!(log.meta.t0_unix_ms.is_some());
        }
        tally.print(&format!("ILC {floor}"));
        // How late waypoints are written: the newest sensor time already in the file
        // when a waypoint line comes, minus the waypoint's own time.
        let mut lags = Vec::new();
        for f in &files {
            let mut newest = f64::NEG_INFINITY;
            for rec in sensor_log::LogReader::open(f, Format::Ilc, ReadOptions::default()).unwrap()
            {
                match rec.unwrap() {
                    sensor_log::Record::Position(p) => lags.push(newest - p.t_s),
                    r => newest = newest.max(r.t_s()),
                }
            }
        }
        lags.sort_by(f64::total_cmp);
        let q = |p: f64| lags[((lags.len() - 1) as f64 * p) as usize];
        println!("  waypoint written after newer sensor lines: lag median {:.2} s, p90 {:.2} s, max {:.2} s", q(0.5), q(0.9), q(1.0));
    }
    // The complete published files: the other types are skipped without a warning.
    let originals = list_logs(&dir.join("ilc-site1/F1/original"), Format::Ilc).unwrap();
    let mut tally = Tally::default();
    for f in &originals {
        let start = Instant::now();
        let log =
            Log::open(f, Format::Ilc, ReadOptions::default()).unwrap_or_else(|e| panic!("{e}"));
        tally.add(f, &log, start.elapsed().as_secs_f64());
        check_log(&log, f);
        assert_eq!(log.report.skipped(), 0, "{}", log.report.summary());
    }
    tally.print("ILC F1 original (complete files)");
    let files = list_logs(&dir.join("ipin2023-floor0"), Format::Gsd).unwrap();
    let geo = sensor_log::GeoReference::from_first_posi(&files[0])
        .unwrap()
        .unwrap();
    let mut tally = Tally::default();
    let mut offsets = Vec::new();
    let mut extent = [
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
    ];
    for f in &files {
        let start = Instant::now();
        let opts = ReadOptions {
            geo_reference: Some(geo),
            ..Default::default()
        };
        let log = Log::open(f, Format::Gsd, opts).unwrap_or_else(|e| panic!("{e}"));
        tally.add(f, &log, start.elapsed().as_secs_f64());
        check_log(&log, f);
        assert!(log.positions.iter().all(|p| p.floor == Some(0)));
        for p in &log.positions {
            extent[0] = extent[0].min(p.x_m);
            extent[1] = extent[1].max(p.x_m);
            extent[2] = extent[2].min(p.y_m);
            extent[3] = extent[3].max(p.y_m);
        }
        let [a, b] = log.report.posi_clock_offset_s.unwrap();
        assert!(b - a < 0.05, "{}: offsets {a}..{b}", f.display());
        offsets.push((f.file_name().unwrap().to_string_lossy().into_owned(), a, b));
    }
    tally.print("IPIN 2023 floor 0");
    println!(
        "IPIN landmark extent x {:.1}..{:.1} m, y {:.1}..{:.1} m",
        extent[0], extent[1], extent[2], extent[3]
    );
    // The museum floor is a few tens of metres across.
    assert!(extent[1] - extent[0] < 300.0 && extent[3] - extent[2] < 300.0);
    for (n, a, b) in offsets {
        println!("  {n}: POSI clock offset {a:.4}..{b:.4} s");
    }
}

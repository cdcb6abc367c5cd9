//! Read throughput of the three readers on the committed real excerpts, from memory.
//! `cargo bench -p sensor-log`.

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use sensor_log::{CsvWriter, Format, Log, MagChoice, ReadOptions};

fn fixture(rel: &str) -> Vec<u8> {
    let p = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../fixtures/real")
        .join(rel);
    std::fs::read(p).expect("fixture")
}

fn bench(c: &mut Criterion) {
    let ilc = fixture("ilc-site1-F1/original/5dd9e7abc5b77e0006b1732d.txt");
    let gsd = fixture("ipin2023-floor0/IPIN2023_T3_TrainingTrial01_repetition01_first100s.txt");
    // The ILC walk rewritten as magloc CSV.
    let log = Log::read(&ilc[..], Format::Ilc, ReadOptions::default()).expect("ilc");
    let mut w = CsvWriter::new(Vec::new(), &[("phone", "bench")]).expect("writer");
    for s in &log.accel {
        w.write_record(&sensor_log::Record::Accel(*s))
            .expect("write");
    }
    for s in &log.gyro {
        w.write_record(&sensor_log::Record::Gyro(*s))
            .expect("write");
    }
    for s in &log.mag {
        w.write_record(&sensor_log::Record::Mag(*s)).expect("write");
    }
    let csv = w.finish().expect("finish");

    let mut g = c.benchmark_group("read");
    for (name, format, bytes) in [
        ("ilc_original", Format::Ilc, &ilc),
        ("gsd_100s", Format::Gsd, &gsd),
        ("csv", Format::Csv, &csv),
    ] {
        g.throughput(Throughput::Bytes(bytes.len() as u64));
        g.bench_function(name, |b| {
            b.iter(|| {
                let opts = ReadOptions {
                    ilc_mag: MagChoice::Both,
                    ..Default::default()
                };
                Log::read(&bytes[..], format, opts)
                    .expect("read")
                    .accel
                    .len()
            })
        });
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);

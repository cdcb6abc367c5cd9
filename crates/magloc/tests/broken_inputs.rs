//! Deliberately broken inputs through `magloc eval`, `magloc locate` and `magloc map
//! info`: every one exits non-zero with a one-line reason naming the file, or is skipped
//! with a warning naming it, and nothing prints `panicked at`. The broken files are made
//! in a temporary directory from the committed synthetic fixtures. Input limits (a line
//! that never ends, absurd header sizes, empty files) are checked on the readers directly
//! with generated streams, so that nothing large is written to disk.

mod common;

use std::io::{BufReader, Read, Write};
use std::path::{Path, PathBuf};
use std::process::Output;

use common::{cli, eval, locate, map_build, synthetic_dir};
use sensor_log::{Format, Log, ReadOptions};

fn fixture(rel: &str) -> PathBuf {
    synthetic_dir().join(rel)
}

fn gunzip(path: &Path) -> Vec<u8> {
    let mut out = Vec::new();
    flate2::read::GzDecoder::new(std::fs::File::open(path).unwrap())
        .read_to_end(&mut out)
        .unwrap();
    out
}

/// No panic message, and the error line (if any) is one line naming `name`.
fn check_refused(out: &Output, name: &str, what: &str) {
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!stderr.contains("panicked at"), "{what}: {stderr}");
    assert_eq!(out.status.code(), Some(1), "{what}: {stderr}");
    let errors: Vec<&str> = stderr
        .lines()
        .filter(|l| l.starts_with("magloc: error:"))
        .collect();
    assert_eq!(errors.len(), 1, "{what}: one error line expected: {stderr}");
    let named = stderr
        .lines()
        .filter(|l| l.starts_with("magloc: "))
        .any(|l| l.contains(name));
    assert!(named, "{what}: no message names {name}: {stderr}");
}

/// The broken logs: (file name, bytes).
fn broken_logs() -> Vec<(&'static str, Vec<u8>)> {
    let text = gunzip(&fixture("A/test-01-midrange-1.csv.gz"));
    let gz = std::fs::read(fixture("A/test-01-midrange-1.csv.gz")).unwrap();
    let header_end = text
        .windows(6)
        .position(|w| w == b"\nkind,")
        .map_or(200, |p| p + 1);
    let headers_only = text[..header_end].to_vec();
    let mut waypoints_only = headers_only.clone();
    for line in text.split(|&b| b == b'\n') {
        if line.starts_with(b"W,") {
            waypoints_only.extend_from_slice(line);
            waypoints_only.push(b'\n');
        }
    }
    // xorshift bytes: binary garbage, deterministic.
    let mut x: u64 = 0x9e37_79b9_7f4a_7c15;
    let garbage: Vec<u8> = (0..8192)
        .map(|_| {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            (x >> 24) as u8
        })
        .collect();
    // Cut in the middle of a line, 2 % into the walk: before the first waypoint pair
    // that gives an initial heading.
    let cut = header_end + (text.len() - header_end) / 50 + 7;
    vec![
        ("empty.csv", Vec::new()),
        ("garbage.csv", garbage),
        ("headers-only.csv", headers_only),
        ("waypoints-only.csv", waypoints_only),
        ("truncated.csv", text[..cut].to_vec()),
        ("truncated-gzip.csv.gz", gz[..gz.len() / 3].to_vec()),
        (
            "wrong-version.csv",
            [b"# magloc-csv 9\n".as_slice(), &text[15..4000]].concat(),
        ),
    ]
}

fn write_all(dir: &Path, files: &[(&str, Vec<u8>)]) -> Vec<PathBuf> {
    std::fs::create_dir_all(dir).unwrap();
    files
        .iter()
        .map(|(name, bytes)| {
            let p = dir.join(name);
            std::fs::File::create(&p).unwrap().write_all(bytes).unwrap();
            p
        })
        .collect()
}

#[test]
fn broken_logs_are_refused_or_skipped_by_name_never_panicking() {
    let tmp = tempfile::tempdir().unwrap();
    let files = broken_logs();
    let broken_dir = tmp.path().join("broken");
    let broken = write_all(&broken_dir, &files);
    let survey = fixture("A/survey-01.csv.gz");
    let good_test = fixture("A/test-01-midrange-1.csv.gz");
    let calibration = fixture("calibration");

    // A map to locate on.
    let map = tmp.path().join("a.magmap");
    map_build("csv", &map)
        .opt("--calibration", &calibration)
        .arg(&survey)
        .ok();

    // locate: every broken log is refused, naming it.
    for (p, (name, _)) in broken.iter().zip(&files) {
        let out = locate("csv", &map, tmp.path().join("t.csv"))
            .arg(p)
            .output();
        check_refused(&out, name, &format!("locate {name}"));
    }

    // map info: a broken log is no map; nor is a truncated map or a map of a newer
    // format version.
    let good_map = std::fs::read(&map).unwrap();
    let newer_version = mag_map::file::FORMAT_VERSION + 1;
    let mut newer = good_map.clone();
    newer[8..12].copy_from_slice(&newer_version.to_le_bytes());
    let maps = write_all(
        &tmp.path().join("maps"),
        &[
            ("truncated.magmap", good_map[..good_map.len() / 2].to_vec()),
            ("newer.magmap", newer),
            ("empty.magmap", Vec::new()),
        ],
    );
    for p in broken.iter().chain(&maps) {
        let name = p.file_name().unwrap().to_string_lossy().into_owned();
        let out = cli(&["map", "info"]).arg(p).output();
        check_refused(&out, &name, &format!("map info {name}"));
        if name == "newer.magmap" {
            let stderr = String::from_utf8_lossy(&out.stderr);
            assert!(
                stderr.contains(&format!("version {newer_version} is not supported")),
                "says it is newer: {stderr}"
            );
        }
    }
    // locate on a broken map names the map.
    let out = locate("csv", &maps[0], tmp.path().join("t.csv"))
        .arg(&good_test)
        .output();
    check_refused(&out, "truncated.magmap", "locate on a truncated map");

    // eval: a directory of broken test logs beside a good one: each broken one is
    // skipped with a warning naming it, the good one is evaluated.
    let mixed = tmp.path().join("mixed");
    write_all(&mixed, &files);
    std::fs::copy(&good_test, mixed.join("good.csv.gz")).unwrap();
    let out = eval("csv")
        .opt("--calibration", &calibration)
        .opt("--survey", &survey)
        .opt("--test", &mixed)
        .output();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!stderr.contains("panicked at"), "{stderr}");
    assert!(
        out.status.success(),
        "eval with one good test log: {stderr}"
    );
    for (name, _) in &files {
        let warned = stderr
            .lines()
            .any(|l| l.starts_with("magloc: warning: skipped") && l.contains(name));
        assert!(warned, "no skip warning for {name}: {stderr}");
    }

    // eval with only broken test logs, or only broken survey logs: exit 1, each named.
    for (role, other, dir_role) in [
        ("--test", survey.as_os_str(), "--survey"),
        ("--survey", good_test.as_os_str(), "--test"),
    ] {
        let out = eval("csv")
            .opt(dir_role, other)
            .opt(role, &broken_dir)
            .output();
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(!stderr.contains("panicked at"), "{stderr}");
        assert_eq!(out.status.code(), Some(1), "broken {role}: {stderr}");
        for (name, _) in &files {
            assert!(
                stderr.contains(name),
                "broken {role}: {name} not named: {stderr}"
            );
        }
    }

    // A wrong format flag: CSV logs read as GetSensorData or ILC.
    for format in ["gsd", "ilc"] {
        let out = locate(format, &map, tmp.path().join("t.csv"))
            .opt("--init", "1,1,0")
            .arg(&good_test)
            .output();
        check_refused(
            &out,
            "test-01-midrange-1.csv.gz",
            &format!("--format {format}"),
        );
    }
}

/// A reader that yields `prefix`, then `fill` forever: a line that never ends.
fn endless(prefix: &'static [u8], fill: u8) -> impl Read {
    prefix.chain(std::io::repeat(fill))
}

#[test]
fn input_limits_are_errors_not_out_of_memory() {
    let opts = ReadOptions::default();
    // A data line that never ends, and a header line that never ends: refused at the
    // reader's line limit (the stream is endless, so only a limit can stop it).
    for (prefix, what) in [
        (
            &b"# magloc-csv 1\nkind,t_s,v1,v2,v3\nA,0.0,1"[..],
            "data line",
        ),
        (&b"# magloc-csv 1\n# phone="[..], "header line"),
        (&b""[..], "first line"),
    ] {
        let r = Log::read(
            BufReader::new(endless(prefix, b'7')),
            Format::Csv,
            opts.clone(),
        );
        assert!(r.is_err(), "{what}: an endless line was accepted");
    }
    for format in [Format::Gsd, Format::Ilc] {
        let r = Log::read(BufReader::new(endless(b"", b'x')), format, opts.clone());
        assert!(r.is_err(), "{format:?}: an endless line was accepted");
    }
    // Empty input.
    for format in [Format::Csv, Format::Gsd, Format::Ilc] {
        assert!(
            Log::read(&b""[..], format, opts.clone()).is_err(),
            "{format:?}"
        );
    }
    // Map headers claiming absurd sizes, followed by an endless stream of zeros: refused
    // from the header alone (nothing is read past it).
    let mut bytes = Vec::new();
    let small = mag_map::MagMap::from_fn(0.0, 0.0, 0.5, 3, 3, |_, _| [1.0, 2.0]).unwrap();
    mag_map::file::save(&small, &mut bytes).unwrap();
    let header = bytes[..64].to_vec();
    let mut huge_dims = header.clone();
    huge_dims[40..48].copy_from_slice(&[0xff; 8]);
    let mut huge_payload = header.clone();
    huge_payload[48..56].copy_from_slice(&u64::MAX.to_le_bytes());
    let mut zero_res = header;
    zero_res[32..40].copy_from_slice(&0f64.to_le_bytes());
    for h in [huge_dims, huge_payload, zero_res] {
        let r = mag_map::file::load(std::io::Cursor::new(h).chain(std::io::repeat(0)));
        assert!(
            matches!(r, Err(mag_map::MapError::Corrupt(_))),
            "{:?}",
            r.err()
        );
    }
    assert!(matches!(
        mag_map::file::load(&b""[..]),
        Err(mag_map::MapError::Truncated)
    ));
}

#[test]
fn help_documents_the_exit_codes() {
    let out = cli(&["--help"]).without_quiet().output();
    assert_eq!(out.status.code(), Some(0));
    let help = String::from_utf8_lossy(&out.stdout);
    for needle in [
        "Exit codes:",
        "0  success",
        "1  runtime error",
        "2  usage error",
    ] {
        assert!(help.contains(needle), "--help lacks {needle:?}: {help}");
    }
}

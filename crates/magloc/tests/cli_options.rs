//! Option handling of the `magloc` command line: which value wins when an option and the
//! configuration file both give one, and bad option values as usage errors (exit 2).

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn ipin_log() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(
        "../../fixtures/real/ipin2023-floor0/IPIN2023_T3_TrainingTrial01_repetition01_first100s.txt",
    )
}

fn magloc(args: &[&std::ffi::OsStr]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_magloc"))
        .arg("--quiet")
        .args(args)
        .output()
        .unwrap()
}

/// `map build` of the IPIN fixture into `out` with extra options; the map's resolution.
fn built_resolution_m(out: &Path, extra: &[&std::ffi::OsStr]) -> f64 {
    let log = ipin_log();
    let mut args: Vec<&std::ffi::OsStr> = vec![
        "map".as_ref(),
        "build".as_ref(),
        "--format".as_ref(),
        "gsd".as_ref(),
        "--out".as_ref(),
        out.as_os_str(),
    ];
    args.extend_from_slice(extra);
    args.push(log.as_os_str());
    let run = magloc(&args);
    assert!(
        run.status.success(),
        "map build {extra:?}: {}",
        String::from_utf8_lossy(&run.stderr)
    );
    mag_map::file::load(std::fs::File::open(out).unwrap())
        .unwrap()
        .resolution_m()
}

#[test]
fn map_build_takes_the_resolution_from_the_config_unless_the_option_is_given() {
    let dir = tempfile::tempdir().unwrap();
    let config = dir.path().join("coarse.toml");
    std::fs::write(&config, "[grid]\nresolution_m = 0.25\n").unwrap();
    let map = dir.path().join("m.magmap");

    assert_eq!(built_resolution_m(&map, &[]), 0.1, "default");
    assert_eq!(
        built_resolution_m(&map, &["--config".as_ref(), config.as_os_str()]),
        0.25,
        "grid.resolution_m of --config"
    );
    assert_eq!(
        built_resolution_m(
            &map,
            &[
                "--config".as_ref(),
                config.as_os_str(),
                "--resolution".as_ref(),
                "0.2".as_ref()
            ]
        ),
        0.2,
        "--resolution wins over the config"
    );
}

//! `cargo xtask fuzz`: every cargo-fuzz target of `fuzz/` for a fixed time each.
//!
//! Each target runs as `cargo +nightly fuzz run T target/fuzz-corpus/T fuzz/corpus/T --
//! -max_total_time=S -print_final_stats=1` from the workspace root: new inputs go to the
//! scratch corpus under `target/`, the committed seeds in `fuzz/corpus/T` are only read.
//! The table at the end gives executions, corpus size and crashes per target; any crash
//! (libFuzzer exits non-zero and writes `fuzz/artifacts/T/crash-*`) fails the task.
//!
//! `--write-map-seeds` regenerates the committed seed corpus of the `map` target: a few
//! small saved maps and truncated / corrupted variants of them.

use std::path::{Path, PathBuf};
use std::process::Command;

use anyhow::{bail, Context, Result};
use clap::Args;
use mag_map::file::{save_with_metadata, MapMetadata, FORMAT_VERSION};
use mag_map::{MagMap, SUPPORT_UNCOVERED};

/// The fuzz targets of `fuzz/Cargo.toml`.
pub const TARGETS: [&str; 4] = ["ilc", "gsd", "csv", "map"];

/// Options of `cargo xtask fuzz`.
#[derive(Debug, Args)]
pub struct FuzzArgs {
    /// Seconds per target.
    #[arg(long, default_value_t = 60)]
    time: u64,
    /// Targets to run (default: all).
    #[arg(long, value_delimiter = ',')]
    targets: Vec<String>,
    /// Also stop each target after this many executions (`-runs=N`).
    #[arg(long)]
    runs: Option<u64>,
    /// Run the targets at the same time (one process each) instead of one after the
    /// other.
    #[arg(long)]
    parallel: bool,
    /// Write the seed corpus of the `map` target into fuzz/corpus/map and exit.
    #[arg(long)]
    write_map_seeds: bool,
}

/// What one target run reported.
#[derive(Debug, Clone, Default)]
struct Outcome {
    target: String,
    executions: u64,
    seconds: u64,
    corpus: Option<u64>,
    crashed: bool,
}

/// Runs the task.
pub fn run(root: &Path, args: FuzzArgs) -> Result<()> {
    if args.write_map_seeds {
        let dir = root.join("fuzz/corpus/map");
        let n = write_map_seeds(&dir)?;
        println!("{n} seeds in {}", dir.display());
        return Ok(());
    }
    let nightly = Command::new("cargo")
        .args(["+nightly", "fuzz", "--version"])
        .output();
    match nightly {
        Ok(o) if o.status.success() => {}
        _ => bail!(
            "cargo-fuzz needs a nightly toolchain and cargo-fuzz: \
             `rustup toolchain install nightly` and `cargo install cargo-fuzz`"
        ),
    }
    let targets: Vec<String> = if args.targets.is_empty() {
        TARGETS.iter().map(|s| s.to_string()).collect()
    } else {
        args.targets.clone()
    };
    for t in &targets {
        if !TARGETS.contains(&t.as_str()) {
            bail!("unknown fuzz target {t:?} (have {})", TARGETS.join(", "));
        }
    }
    let mut outcomes = Vec::new();
    if args.parallel {
        // Each child writes to its own log file: a pipe read only after the previous
        // child ended would fill up and stall the child writing to it.
        let logs = root.join("target/fuzz-logs");
        std::fs::create_dir_all(&logs)
            .with_context(|| format!("{}: cannot create", logs.display()))?;
        let mut children = Vec::new();
        for t in &targets {
            let log = logs.join(format!("{t}.log"));
            let file = std::fs::File::create(&log)
                .with_context(|| format!("{}: cannot create", log.display()))?;
            let mut cmd = command(root, t, args.time, args.runs)?;
            cmd.stdout(std::process::Stdio::null()).stderr(file);
            children.push((t.clone(), log, cmd.spawn()?));
        }
        for (t, log, mut child) in children {
            let status = child
                .wait()
                .with_context(|| format!("waiting for cargo fuzz run {t}"))?;
            let stderr = std::fs::read(&log).unwrap_or_default();
            let out = std::process::Output {
                status,
                stdout: Vec::new(),
                stderr,
            };
            outcomes.push(outcome(&t, args.time, &out));
        }
    } else {
        for t in &targets {
            let out = command(root, t, args.time, args.runs)?
                .output()
                .with_context(|| format!("running cargo fuzz run {t}"))?;
            outcomes.push(outcome(t, args.time, &out));
        }
    }
    println!("\n| target | time limit s | executions | corpus | crashes |");
    println!("|---|---:|---:|---:|---:|");
    for o in &outcomes {
        println!(
            "| `{}` | {} | {} | {} | {} |",
            o.target,
            o.seconds,
            o.executions,
            o.corpus.map_or_else(|| "-".to_string(), |c| c.to_string()),
            if o.crashed { "CRASH" } else { "0" }
        );
    }
    let crashed: Vec<&str> = outcomes
        .iter()
        .filter(|o| o.crashed)
        .map(|o| o.target.as_str())
        .collect();
    if !crashed.is_empty() {
        bail!(
            "crashes in {} (inputs in fuzz/artifacts/)",
            crashed.join(", ")
        );
    }
    Ok(())
}

/// `cargo +nightly fuzz run T` with the scratch and seed corpora, output captured.
fn command(root: &Path, target: &str, seconds: u64, runs: Option<u64>) -> Result<Command> {
    let scratch: PathBuf = root.join("target/fuzz-corpus").join(target);
    std::fs::create_dir_all(&scratch)
        .with_context(|| format!("{}: cannot create", scratch.display()))?;
    let seeds = root.join("fuzz/corpus").join(target);
    let mut cmd = Command::new("cargo");
    cmd.current_dir(root)
        .args(["+nightly", "fuzz", "run", target])
        .arg(&scratch)
        .arg(&seeds)
        .arg("--")
        .arg(format!("-max_total_time={seconds}"))
        .arg("-print_final_stats=1")
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped());
    if let Some(n) = runs {
        cmd.arg(format!("-runs={n}"));
    }
    eprintln!("fuzz {target}: up to {seconds} s");
    Ok(cmd)
}

/// Executions, corpus size and crash of one finished run, from libFuzzer's output.
fn outcome(target: &str, seconds: u64, out: &std::process::Output) -> Outcome {
    let stderr = String::from_utf8_lossy(&out.stderr);
    let mut o = Outcome {
        target: target.to_string(),
        seconds,
        crashed: !out.status.success(),
        ..Outcome::default()
    };
    for line in stderr.lines() {
        if let Some(v) = stat(line, "stat::number_of_executed_units:") {
            o.executions += v;
        }
        // `#123 DONE cov: .. corp: 45/6789b ..`: the last such line has the corpus size.
        if let Some(rest) = line.split("corp: ").nth(1) {
            let n: String = rest.chars().take_while(|c| c.is_ascii_digit()).collect();
            if let Ok(n) = n.parse() {
                o.corpus = Some(n);
            }
        }
    }
    if o.crashed {
        let tail: Vec<&str> = stderr.lines().rev().take(30).collect();
        eprintln!("fuzz {target}: crashed");
        for l in tail.into_iter().rev() {
            eprintln!("  {l}");
        }
    }
    o
}

fn stat(line: &str, key: &str) -> Option<u64> {
    line.trim().strip_prefix(key)?.trim().parse().ok()
}

/// Writes small valid map files and broken variants into `dir`; returns how many.
pub fn write_map_seeds(dir: &Path) -> Result<usize> {
    std::fs::create_dir_all(dir).with_context(|| format!("{}: cannot create", dir.display()))?;
    let mut small = MagMap::from_fn(1.5, -2.0, 0.1, 7, 5, |x, y| {
        [(20.0 + x) as f32, (-35.0 + 2.0 * y) as f32]
    })?;
    small.set_node(3, 2, [0.0, 0.0], SUPPORT_UNCOVERED);
    small.set_node(4, 2, [7.0, 8.0], 17);
    let tiny = MagMap::from_fn(0.0, 0.0, 0.5, 2, 2, |x, y| [x as f32, y as f32])?;
    let uncovered = MagMap::new(-10.0, 4.0, 0.2, 3, 4)?;
    let meta = MapMetadata {
        name: "seed".into(),
        description: "fuzz seed".into(),
        source: "xtask fuzz --write-map-seeds".into(),
        created_unix_s: Some(1_700_000_000),
    };
    let encode = |map: &MagMap, meta: &MapMetadata| -> Result<Vec<u8>> {
        let mut v = Vec::new();
        save_with_metadata(map, meta, &mut v)?;
        Ok(v)
    };
    let small_bytes = encode(&small, &meta)?;
    let mut seeds: Vec<(&str, Vec<u8>)> = vec![
        ("small-7x5-meta.magmap", small_bytes.clone()),
        ("tiny-2x2.magmap", encode(&tiny, &MapMetadata::default())?),
        (
            "uncovered-3x4.magmap",
            encode(&uncovered, &MapMetadata::default())?,
        ),
        ("truncated-6.magmap", small_bytes[..6].to_vec()),
        ("truncated-header.magmap", small_bytes[..40].to_vec()),
        ("truncated-payload.magmap", small_bytes[..80].to_vec()),
        (
            "truncated-last-byte.magmap",
            small_bytes[..small_bytes.len() - 1].to_vec(),
        ),
        ("empty.magmap", Vec::new()),
    ];
    let mut v = small_bytes.clone();
    let last = v.len() - 1;
    v[last] ^= 0x40;
    seeds.push(("bad-checksum.magmap", v));
    let mut v = small_bytes.clone();
    v[8..12].copy_from_slice(&(FORMAT_VERSION + 1).to_le_bytes());
    seeds.push(("newer-version.magmap", v));
    let mut v = small_bytes.clone();
    v[40..48].copy_from_slice(&[0xff, 0xff, 0, 0, 0xff, 0xff, 0, 0]);
    seeds.push(("huge-geometry.magmap", v));
    let mut v = small_bytes.clone();
    v.push(0);
    seeds.push(("trailing-byte.magmap", v));
    let mut v = small_bytes;
    v[0] = b'X';
    seeds.push(("bad-magic.magmap", v));
    for (name, bytes) in &seeds {
        let p = dir.join(name);
        std::fs::write(&p, bytes).with_context(|| format!("{}: cannot write", p.display()))?;
    }
    Ok(seeds.len())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn map_seeds_are_valid_and_broken_as_named() {
        let dir = std::env::temp_dir().join(format!("xtask-map-seeds-{}", std::process::id()));
        let n = write_map_seeds(&dir).unwrap();
        assert!(n >= 10);
        let load =
            |name: &str| mag_map::file::load(std::fs::read(dir.join(name)).unwrap().as_slice());
        assert!(load("small-7x5-meta.magmap").is_ok());
        assert!(load("tiny-2x2.magmap").is_ok());
        assert!(load("uncovered-3x4.magmap").is_ok());
        for broken in [
            "truncated-6.magmap",
            "truncated-header.magmap",
            "truncated-payload.magmap",
            "bad-checksum.magmap",
            "newer-version.magmap",
            "huge-geometry.magmap",
            "trailing-byte.magmap",
            "bad-magic.magmap",
            "empty.magmap",
        ] {
            assert!(load(broken).is_err(), "{broken} loads");
        }
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn stats_lines_parse() {
        assert_eq!(
            stat(
                "stat::number_of_executed_units: 1234567",
                "stat::number_of_executed_units:"
            ),
            Some(1_234_567)
        );
        assert_eq!(
            stat("stat::peak_rss_mb: 40", "stat::number_of_executed_units:"),
            None
        );
    }
}

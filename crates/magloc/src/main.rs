//! `magloc`: indoor positioning from a smartphone's own sensors.
//!
//! Exit codes: 0 success, 1 runtime error (bad file, failed run), 2 usage error.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::{bail, Context, Result};
use clap::{Args, Parser, Subcommand, ValueEnum};
use sensor_log::{Format, GeoReference, ReadOptions};

use magloc::dataset::{expand_logs, load_walk, read_options, survey_read_options, MagCalibrations};
use magloc::pipeline::{
    self, build_survey_map, make_report, run_test_on, table, PipelineConfig, Skipped,
};
use magloc::progress::Progress;
use magloc::{demo, plot};

/// The exit codes, as `--help` shows them (docs/cli.md has the same table).
const EXIT_CODES: &str = "Exit codes:
  0  success
  1  runtime error: a file that cannot be read or used, a run that failed; one line
     `magloc: error: ...` names the file and the reason (logs skipped by `eval` or
     `map build` are named in `magloc: warning: skipped ...` lines)
  2  usage error: unknown command or option, bad option value";

/// Indoor positioning from a smartphone's own sensors: an INS-based pedestrian dead
/// reckoning whose drift is removed by matching the magnetic field against a map
/// (Gauss-Newton matching of a 7 m field profile, after Kuang et al., Sensors 2018).
#[derive(Debug, Parser)]
#[command(name = "magloc", version, about, long_about = None, after_help = EXIT_CODES)]
struct Cli {
    /// No progress bars.
    #[arg(long, global = true)]
    quiet: bool,
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Reproduce the paper's Table 1 on the synthetic buildings A, B and C of
    /// `fixtures/`: build each map from its survey walks, run its test walks, print the
    /// table, write `report.json` and SVG plots.
    Demo(DemoArgs),
    /// Build, inspect or draw magnetic maps.
    #[command(subcommand)]
    Map(MapCommand),
    /// Position one log on a map; writes the track as CSV (and GeoJSON).
    Locate(LocateArgs),
    /// Build a map from survey logs, position test logs on it, report errors against
    /// their ground truth (the paper's Table 1).
    Eval(EvalArgs),
    /// Print the configuration every command runs with (all fields, defaults filled in),
    /// as TOML or JSON: a starting point for `--config FILE`.
    ///
    /// What every key means, with its unit and default: docs/config.md of the source
    /// repository (generated from the code by `cargo xtask config-doc`).
    Config(ConfigArgs),
}

#[derive(Debug, Args)]
struct ConfigArgs {
    /// Configuration file to merge over the defaults (TOML or JSON, any subset of fields).
    #[arg(long, value_name = "FILE")]
    config: Option<PathBuf>,
    /// Print JSON instead of TOML.
    #[arg(long)]
    json: bool,
}

#[derive(Debug, Subcommand)]
enum MapCommand {
    /// Grid survey walks (logs with waypoints) into a map file.
    Build(MapBuildArgs),
    /// Describe a map file.
    Info {
        /// The map file.
        map: PathBuf,
    },
    /// Draw a map file as a heat map of the field magnitude (SVG or PNG by extension).
    Render {
        /// The map file.
        map: PathBuf,
        /// Output image, `.svg` or `.png`.
        #[arg(long, value_name = "FILE")]
        out: PathBuf,
    },
}

/// Log formats.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum FormatArg {
    /// Indoor Location Competition path files.
    Ilc,
    /// GetSensorData logfiles (IPIN competitions).
    Gsd,
    /// The magloc CSV (docs/formats.md).
    Csv,
}

impl From<FormatArg> for Format {
    fn from(f: FormatArg) -> Format {
        match f {
            FormatArg::Ilc => Format::Ilc,
            FormatArg::Gsd => Format::Gsd,
            FormatArg::Csv => Format::Csv,
        }
    }
}

/// How `--smooth` warps the closed-loop track between two fixes
/// (`fusion::smoother::SmoothMode`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum SmoothArg {
    /// A translation growing with the distance walked since the last fix.
    Translate,
    /// A translation growing with the square root of that distance.
    TranslateSqrt,
    /// A rotation and scale about the last fix (a heading and step-length error),
    /// falling back to the translation on short or closed stretches.
    Similarity,
}

impl From<SmoothArg> for fusion::smoother::SmoothMode {
    fn from(a: SmoothArg) -> Self {
        match a {
            SmoothArg::Translate => Self::Translate,
            SmoothArg::TranslateSqrt => Self::TranslateSqrt,
            SmoothArg::Similarity => Self::Similarity,
        }
    }
}

#[derive(Debug, Args)]
struct CommonLogArgs {
    /// Format of the logs [default: told from the first log's content].
    #[arg(long, value_enum)]
    format: Option<FormatArg>,
    /// Magnetometer calibration logs (the phone turned through many orientations),
    /// matched to logs by phone model; only needed for uncalibrated magnetometers.
    #[arg(long, value_name = "LOG")]
    calibration: Vec<PathBuf>,
    /// Configuration file (TOML or JSON); every field has a default.
    #[arg(long, value_name = "FILE")]
    config: Option<PathBuf>,
}

impl CommonLogArgs {
    /// `--format`, else the format of `first` (the first log argument, a file or a
    /// directory of logs) told from its content.
    fn format(&self, first: &Path) -> Result<Format> {
        if let Some(f) = self.format {
            return Ok(f.into());
        }
        match sensor_log::detect_format(first)? {
            Some(f) => Ok(f),
            None => bail!(
                "{}: cannot tell the log format from its content; give --format ilc, gsd or csv",
                first.display()
            ),
        }
    }
}

#[derive(Debug, Args)]
struct MapBuildArgs {
    #[command(flatten)]
    common: CommonLogArgs,
    /// Grid resolution, metres [default: `grid.resolution_m` of --config, else 0.1].
    #[arg(long, value_name = "M", allow_hyphen_values = true, value_parser = parse_resolution)]
    resolution: Option<f64>,
    /// Output map file.
    #[arg(long, value_name = "MAP")]
    out: PathBuf,
    /// Survey logs (files or directories).
    #[arg(required = true, value_name = "LOG")]
    logs: Vec<PathBuf>,
}

#[derive(Debug, Args)]
struct LocateArgs {
    #[command(flatten)]
    common: CommonLogArgs,
    /// The map file.
    #[arg(long, value_name = "MAP")]
    map: PathBuf,
    /// Start as `x,y,heading_deg` (map frame, heading counter-clockwise from x); default:
    /// from the log's own first waypoints.
    #[arg(long, value_name = "X,Y,HEADING_DEG", allow_hyphen_values = true, value_parser = parse_init)]
    init: Option<ins_pdr::PdrInit>,
    /// Output CSV: t_s, x_m, y_m, heading_deg, solution, matched.
    #[arg(long, value_name = "TRAJ.csv")]
    out: PathBuf,
    /// Also write the closed-loop track as a GeoJSON LineString (map-frame metres, or
    /// longitude/latitude for GetSensorData logs).
    #[arg(long, value_name = "FILE")]
    geojson: Option<PathBuf>,
    /// Write all three solutions (ins, mm, mm_ins), not only mm_ins.
    #[arg(long)]
    all_solutions: bool,
    /// Write the offline smoothed closed loop (solution `mm_ins_smoothed`) instead of
    /// `mm_ins` (with --all-solutions: besides it), also to --geojson: each stretch
    /// between two accepted fixes warped to end where the later fix put it. It uses later
    /// fixes, so it is NOT the causal `mm_ins`. MODE as for `eval --smooth`.
    #[arg(long, value_enum, value_name = "MODE", num_args = 0..=1, require_equals = true, default_missing_value = "translate-sqrt")]
    smooth: Option<SmoothArg>,
    /// Also draw the written track over the map as an SVG (the name must end in .svg),
    /// zoomed to it: the solution(s) written to --out, the accepted closed-loop fixes as
    /// dots, and the log's own marks in red when it has any (waypoints and landmarks as
    /// dots, a dense truth as a line).
    #[arg(long, value_name = "FILE.svg", value_parser = parse_svg_path)]
    plot: Option<PathBuf>,
    /// The log to position.
    #[arg(value_name = "LOG")]
    log: PathBuf,
}

#[derive(Debug, Args)]
struct DemoArgs {
    /// Output directory for report.json and the plots.
    #[arg(long, value_name = "DIR", default_value = "out/demo")]
    out: PathBuf,
    /// The synthetic fixtures (default: fixtures/synthetic of this workspace).
    #[arg(long, value_name = "DIR")]
    fixtures: Option<PathBuf>,
    /// Buildings to run.
    #[arg(long, value_delimiter = ',', default_value = "A,B,C")]
    buildings: Vec<String>,
    /// Configuration file (TOML or JSON); every field has a default.
    #[arg(long, value_name = "FILE")]
    config: Option<PathBuf>,
    /// Also run the baselines (particle filter, gait PDR, grid search).
    #[arg(long)]
    baselines: bool,
    /// Also the offline smoothed closed loop `mm_ins_smoothed` (a row `smoothed` in the
    /// table, a solution in the report): each stretch between two accepted fixes warped
    /// to end where the later fix put it. It uses later fixes, so it is NOT the causal
    /// `mm_ins`. MODE: `translate-sqrt` (the default: a translation growing with the
    /// square root of the distance walked since the last fix), `translate` (linearly),
    /// `similarity` (a rotation and scale).
    #[arg(long, value_enum, value_name = "MODE", num_args = 0..=1, require_equals = true, default_missing_value = "translate-sqrt")]
    smooth: Option<SmoothArg>,
}

#[derive(Debug, Args)]
struct EvalArgs {
    #[command(flatten)]
    common: CommonLogArgs,
    /// Survey logs (files or directories).
    #[arg(long, required = true, num_args = 1.., value_name = "LOG")]
    survey: Vec<PathBuf>,
    /// Test logs (files or directories).
    #[arg(long, required = true, num_args = 1.., value_name = "LOG")]
    test: Vec<PathBuf>,
    /// Write the JSON report here.
    #[arg(long, value_name = "REPORT")]
    json: Option<PathBuf>,
    /// Write plots here (SVG): one per test walk (its tracks over the map) and
    /// `cep.svg` (the cumulative error curves); the directory is created if needed.
    #[arg(long, value_name = "DIR")]
    plots: Option<PathBuf>,
    /// Also run the baselines (particle filter, gait PDR, grid search).
    #[arg(long)]
    baselines: bool,
    /// Also the offline smoothed closed loop `mm_ins_smoothed` (a row `smoothed` in the
    /// table, a solution in the report): each stretch between two accepted fixes warped
    /// to end where the later fix put it. It uses later fixes, so it is NOT the causal
    /// `mm_ins`. MODE: `translate-sqrt` (the default: a translation growing with the
    /// square root of the distance walked since the last fix), `translate` (linearly),
    /// `similarity` (a rotation and scale).
    #[arg(long, value_enum, value_name = "MODE", num_args = 0..=1, require_equals = true, default_missing_value = "translate-sqrt")]
    smooth: Option<SmoothArg>,
    /// Also one line per test walk after the table: its length, INS and MM/INS mean
    /// errors, accepted / attempted matches, false accepts and most frequent refusals.
    #[arg(long)]
    walks: bool,
}

fn main() -> ExitCode {
    let cli = match Cli::try_parse() {
        Ok(c) => c,
        Err(e) => {
            // Help and version go to stdout with exit 0; usage errors exit 2.
            let _ = e.print();
            return ExitCode::from(if e.use_stderr() { 2 } else { 0 });
        }
    };
    // Safety net only: every error path returns a `Result`.
    std::panic::set_hook(Box::new(|info| {
        // Output piped into a reader that stopped (`magloc demo | head`): print's
        // panic, not a bug; leave quietly with the status of a process killed by SIGPIPE.
        let message = info
            .payload()
            .downcast_ref::<String>()
            .map(String::as_str)
            .or_else(|| info.payload().downcast_ref::<&str>().copied())
            .unwrap_or("");
        if message.starts_with("failed printing to stdout") && message.contains("Broken pipe") {
            std::process::exit(141);
        }
        eprintln!("magloc: internal error: {info}");
    }));
    let progress = Progress::new(!cli.quiet);
    match std::panic::catch_unwind(|| dispatch(cli.command, progress)) {
        Ok(Ok(())) => ExitCode::SUCCESS,
        Ok(Err(e)) => {
            eprintln!("magloc: error: {}", magloc::error_line(&e));
            ExitCode::from(1)
        }
        Err(_) => ExitCode::from(1),
    }
}

fn dispatch(command: Command, progress: Progress) -> Result<()> {
    match command {
        Command::Demo(a) => run_demo(a, progress),
        Command::Map(MapCommand::Build(a)) => map_build(a, progress),
        Command::Map(MapCommand::Info { map }) => map_info(&map),
        Command::Map(MapCommand::Render { map, out }) => map_render(&map, &out),
        Command::Locate(a) => locate(a, progress),
        Command::Eval(a) => eval(a, progress),
        Command::Config(a) => print_config(a),
    }
}

fn print_config(a: ConfigArgs) -> Result<()> {
    let config = load_config(&a.config)?;
    let text = if a.json {
        serde_json::to_string_pretty(&config)?
    } else {
        toml::to_string(&config).context("the configuration cannot be written as TOML")?
    };
    println!("{text}");
    Ok(())
}

fn load_config(path: &Option<PathBuf>) -> Result<PipelineConfig> {
    match path {
        Some(p) => PipelineConfig::from_path(p),
        None => Ok(PipelineConfig::default()),
    }
}

fn map_build(a: MapBuildArgs, progress: Progress) -> Result<()> {
    let format = a.common.format(&a.logs[0])?;
    let mut config = load_config(&a.common.config)?;
    // Given, --resolution wins over the configuration's `grid.resolution_m`.
    if let Some(r) = a.resolution {
        config.grid.resolution_m = r;
    }
    let logs = expand_logs(&a.logs, format)?;
    let mut inputs: Vec<&Path> = logs.iter().map(PathBuf::as_path).collect();
    inputs.extend(a.common.calibration.iter().map(PathBuf::as_path));
    inputs.extend(a.common.config.as_deref());
    check_outputs(&[("--out", &a.out)], &inputs)?;
    let opts = survey_read_options(format, &logs);
    let calibrations = MagCalibrations::from_logs(&a.common.calibration, format, &opts)?;
    let survey = build_survey_map(&logs, format, &opts, &calibrations, &config, &progress)?;
    warn_skipped(&survey.skipped);
    warn(survey.places_warning());
    warn(survey.repeatability_warning(&config));
    warn(pipeline::calibration_warning(&survey, &[]));
    let metadata = mag_map::file::MapMetadata {
        name: a
            .out
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default(),
        description: format!(
            "{} survey walks ({} format), {} samples",
            survey.used,
            format.name(),
            survey.build.samples_in
        ),
        source: logs
            .iter()
            .map(|p| pipeline::file_name(p))
            .collect::<Vec<_>>()
            .join(" "),
        created_unix_s: std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .ok()
            .map(|d| d.as_secs()),
    };
    let used = survey.used;
    // What the survey measured per phone model (with `step_k_from_survey` /
    // `step_sigma_from_survey`), for `locate` to use on logs of the same model.
    let phones = survey.phone_calibrations();
    let survey_repeatability = survey.repeatability();
    // The frame the survey was placed in (GSD: the first survey log's first POSI), so
    // that `locate` can put its log in the same frame.
    let file = mag_map::file::MapFile {
        map: survey.map,
        metadata,
        geo_origin: opts.geo_reference.map(geo_origin),
        phones,
        survey_repeatability,
    };
    file.save_to_path(&a.out)
        .with_context(|| format!("{}: cannot write the map", a.out.display()))?;
    let map = &file.map;
    println!(
        "{}: {} x {} nodes at {} m, {:.1} % covered, from {} of {} survey walks",
        a.out.display(),
        map.width(),
        map.height(),
        map.resolution_m(),
        100.0 * map.covered_fraction(),
        used,
        logs.len()
    );
    Ok(())
}

/// The warning of `locate` when an option asks for what the map's survey measured of
/// the log's phone model and the map file does not hold it (no survey walk of that
/// model, or a map written before format version 3).
fn phone_calibration_warning(
    config: &PipelineConfig,
    phone: &mag_map::file::PhoneCalibration,
    model: &str,
    map: &Path,
) -> Option<String> {
    let missing: Vec<&str> = [
        (config.step_k_from_survey && phone.step_k.is_none()).then_some("step_k_from_survey"),
        (config.step_sigma_from_survey && phone.step_sigma_factors.is_none())
            .then_some("step_sigma_from_survey"),
    ]
    .into_iter()
    .flatten()
    .collect();
    (!missing.is_empty()).then(|| {
        format!(
            "{}: the map holds nothing its survey measured of phone model {model} for {} \
             (no survey walk of that model, or a map built before format version 3): the \
             configured values are used",
            map.display(),
            missing.join(" and ")
        )
    })
}

/// Reads a map file; a file that is not a map but a log says so (`map build` makes a
/// map from logs).
fn load_map(path: &Path) -> Result<mag_map::file::MapFile> {
    // Said as the log readers say it, rather than "map file I/O: Is a directory" and
    // "map file is truncated" (of a file with no byte at all).
    if path.is_dir() {
        bail!("{}: is a directory, not a map file", path.display());
    }
    if std::fs::metadata(path).is_ok_and(|m| m.len() == 0) {
        bail!(
            "{}: empty file, not a map (`magloc map build` writes one)",
            path.display()
        );
    }
    mag_map::file::MapFile::load_from_path(path).map_err(|e| {
        let context = format!("{}: cannot read the map", path.display());
        match (&e, sensor_log::detect_format(path)) {
            (mag_map::MapError::BadMagic, Ok(Some(f))) => anyhow::anyhow!(
                "{context}: {e}; this looks like {}: `magloc map build` makes a map from \
                 survey logs",
                f.long_name()
            ),
            _ => anyhow::Error::new(e).context(context),
        }
    })
}

/// The map file's form of a log reader's geodetic reference.
fn geo_origin(g: GeoReference) -> mag_map::file::GeoOrigin {
    mag_map::file::GeoOrigin {
        lat_deg: g.lat0_deg,
        lon_deg: g.lon0_deg,
    }
}

/// An axis direction in [0, 90) degrees, also after rounding to 0.1° (89.97° is 0.0°).
fn axis_display_deg(deg: f64) -> f64 {
    if deg >= 89.95 {
        (deg - 90.0).max(0.0)
    } else {
        deg
    }
}

fn map_info(path: &Path) -> Result<()> {
    let file = load_map(path)?;
    let (map, meta) = (&file.map, &file.metadata);
    let (x0, y0, x1, y1) = map.extent_m();
    println!("map:        {}", path.display());
    println!("name:       {}", meta.name);
    if !meta.description.is_empty() {
        println!("about:      {}", meta.description);
    }
    println!(
        "nodes:      {} x {} at {} m",
        map.width(),
        map.height(),
        map.resolution_m()
    );
    println!("extent:     x {x0:.2} .. {x1:.2} m, y {y0:.2} .. {y1:.2} m");
    println!("covered:    {:.1} %", 100.0 * map.covered_fraction());
    match map.coverage_axis() {
        Some(a) => println!(
            "axis:       {:.1}° (+ k·90°, CCW from +x; strength {:.2}) of the covered area's edges",
            axis_display_deg(a.axis_rad.to_degrees()),
            a.strength
        ),
        None => println!("axis:       none (no edge of the covered area)"),
    }
    let axes: Vec<String> = map
        .coverage_axes()
        .iter()
        .map(|a| {
            format!(
                "{:.1}° ({:.0} % of the edges within ±10°)",
                axis_display_deg(a.axis_rad.to_degrees()),
                100.0 * a.strength
            )
        })
        .collect();
    if !axes.is_empty() {
        println!("axes:       {}", axes.join(", "));
    }
    match &file.geo_origin {
        Some(g) => println!(
            "geo origin: lat {:.9}°, lon {:.9}° (WGS-84; x east, y north of it)",
            g.lat_deg, g.lon_deg
        ),
        None => println!("geo origin: none (map coordinates)"),
    }
    match file.survey_repeatability {
        Some(r) => println!(
            "survey:     walks repeat each other at r {r:.2} (|m| of samples ≤ {} m apart)",
            mag_map::REPEAT_RADIUS_M
        ),
        None => println!("survey:     no repeatability (walks that never meet, or an older file)"),
    }
    for (model, c) in &file.phones {
        let k = c.step_k.map(|k| format!(", Weinberg K {k:.3}"));
        let sigmas = c
            .step_sigma_factors
            .map(|[f, l]| format!(", step sigmas x {f:.2} forward, x {l:.2} lateral"));
        println!(
            "phone:      {model}{}{} (from its survey walks)",
            k.unwrap_or_default(),
            sigmas.unwrap_or_default()
        );
    }
    let covered: Vec<[f32; 2]> = map
        .values_ut()
        .iter()
        .zip(map.support())
        .filter(|(_, &s)| s != mag_map::SUPPORT_UNCOVERED)
        .map(|(v, _)| *v)
        .collect();
    for (c, name) in ["m_h", "m_v"].iter().enumerate() {
        let vals: Vec<f64> = covered.iter().map(|v| f64::from(v[c])).collect();
        if vals.is_empty() {
            continue;
        }
        let mean = vals.iter().sum::<f64>() / vals.len() as f64;
        let std = (vals.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / vals.len() as f64).sqrt();
        let (lo, hi) = vals
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| {
                (a.min(v), b.max(v))
            });
        println!("{name}:        mean {mean:.2} µT, std {std:.2} µT, range {lo:.2} .. {hi:.2} µT");
    }
    Ok(())
}

fn map_render(path: &Path, out: &Path) -> Result<()> {
    check_outputs(&[("--out", out)], &[path])?;
    let file = load_map(path)?;
    let (map, meta) = (file.map, file.metadata);
    let ext = out
        .extension()
        .map(|e| e.to_string_lossy().to_ascii_lowercase())
        .unwrap_or_default();
    match ext.as_str() {
        "png" => plot::map_png(&map, out)?,
        "svg" => plot::map_svg(&map, &[], &meta.name, false, out)?,
        _ => bail!("{}: the output must end in .svg or .png", out.display()),
    }
    println!("{}", out.display());
    Ok(())
}

/// `--plot FILE.svg`, as a clap value parser: the track plot is an SVG, and a file
/// named otherwise (`.png`) would hold SVG text under a misleading name.
fn parse_svg_path(s: &str) -> std::result::Result<PathBuf, String> {
    let p = PathBuf::from(s);
    if p.extension().is_some_and(|e| e.eq_ignore_ascii_case("svg")) {
        Ok(p)
    } else {
        Err("the track plot is SVG only: the file name must end in .svg".into())
    }
}

/// The same file, when both exist (hard links and `./` spellings included).
fn same_file(a: &Path, b: &Path) -> bool {
    match (a.canonicalize(), b.canonicalize()) {
        (Ok(a), Ok(b)) => a == b,
        _ => false,
    }
}

/// Checks the files a command will write before it runs, so that a long run does not
/// end in an error it could have given at once, and so that no input is overwritten:
/// each `(option, path)` of `outputs` must not be an existing directory, its directory
/// must exist, and it must not be one of `inputs` (a log, the map, a configuration) or
/// another output.
fn check_outputs(outputs: &[(&str, &Path)], inputs: &[&Path]) -> Result<()> {
    for (k, (option, out)) in outputs.iter().enumerate() {
        if out.is_dir() {
            bail!(
                "{}: is a directory ({option} takes a file name)",
                out.display()
            );
        }
        let parent = out.parent().filter(|p| !p.as_os_str().is_empty());
        if let Some(dir) = parent {
            if !dir.is_dir() {
                bail!(
                    "{}: cannot create it ({option}): the directory {} does not exist",
                    out.display(),
                    dir.display()
                );
            }
        }
        if let Some(input) = inputs.iter().find(|i| same_file(out, i)) {
            bail!(
                "{}: {option} would overwrite the input {}; give another file name",
                out.display(),
                input.display()
            );
        }
        if let Some((other, _)) = outputs[..k]
            .iter()
            .find(|(_, o)| o == out || same_file(out, o))
        {
            bail!(
                "{}: given to both {other} and {option}; give each its own file",
                out.display()
            );
        }
    }
    Ok(())
}

/// Checks a directory a command will write into (`--plots`, `demo --out`): it must not
/// be an existing file.
fn check_output_dir(option: &str, dir: &Path) -> Result<()> {
    if dir.exists() && !dir.is_dir() {
        bail!(
            "{}: is a file, not a directory ({option} takes a directory)",
            dir.display()
        );
    }
    Ok(())
}

/// `--resolution M`, as a clap value parser: a value the gridding refuses
/// (`mag_map::GridConfig::validate`: not a number, zero, negative, out of its range) is a
/// usage error, before any log is read.
fn parse_resolution(s: &str) -> std::result::Result<f64, String> {
    let r: f64 = s
        .trim()
        .parse()
        .map_err(|_| format!("expected a grid node spacing in metres ({s:?} is not a number)"))?;
    let grid = mag_map::GridConfig {
        resolution_m: r,
        ..mag_map::GridConfig::default()
    };
    grid.validate()
        .map(|()| r)
        .map_err(|e| pipeline::setting_error_reason(&e))
}

/// `--init x,y,heading_deg`, as a clap value parser: a bad value is a usage error.
fn parse_init(s: &str) -> std::result::Result<ins_pdr::PdrInit, String> {
    const EXPECTED: &str = "expected three finite numbers x,y,heading_deg";
    let nums = s
        .split(',')
        .map(|p| {
            let p = p.trim();
            p.parse::<f64>()
                .map_err(|_| format!("{EXPECTED} ({p:?} is not a number)"))
        })
        .collect::<std::result::Result<Vec<f64>, String>>()?;
    match nums[..] {
        [x, y, h] if nums.iter().all(|v| v.is_finite()) => Ok(ins_pdr::PdrInit {
            pos_n_m: [x, y, 0.0],
            heading_rad: h.to_radians(),
            roll_pitch_rad: None,
        }),
        _ => Err(EXPECTED.to_string()),
    }
}

fn locate(a: LocateArgs, progress: Progress) -> Result<()> {
    let format = a.common.format(&a.log)?;
    let config = load_config(&a.common.config)?;
    let mut inputs: Vec<&Path> = vec![&a.log, &a.map];
    inputs.extend(a.common.calibration.iter().map(PathBuf::as_path));
    inputs.extend(a.common.config.as_deref());
    let mut outputs = vec![("--out", a.out.as_path())];
    outputs.extend(a.geojson.as_deref().map(|p| ("--geojson", p)));
    outputs.extend(a.plot.as_deref().map(|p| ("--plot", p)));
    check_outputs(&outputs, &inputs)?;
    let file = load_map(&a.map)?;
    let map = file.map;
    let survey_repeatability = file.survey_repeatability;
    // GSD logs go into the frame the map's survey was placed in; a map without one
    // (format version 1, or built from ILC/CSV logs) leaves the log's own first POSI.
    let opts = match (format, &file.geo_origin) {
        (Format::Gsd, Some(g)) => ReadOptions {
            geo_reference: Some(
                GeoReference::new(g.lat_deg, g.lon_deg)
                    .with_context(|| format!("{}: geodetic origin", a.map.display()))?,
            ),
            ..ReadOptions::default()
        },
        // The log's own first POSI; a log that cannot be read that far is refused with
        // its reason by `load_walk` below, and the warning comes only for a usable log.
        (Format::Gsd, None) => ReadOptions {
            geo_reference: GeoReference::from_first_posi(&a.log).ok().flatten(),
            ..ReadOptions::default()
        },
        _ => read_options(format, Some(&a.log))?,
    };
    let calibrations = MagCalibrations::from_logs(&a.common.calibration, format, &opts)?;
    let reading = progress.spinner("read");
    reading.set_message(a.log.display().to_string());
    let walk = load_walk(&a.log, format, &opts);
    reading.finish_and_clear();
    let mut walk = walk?;
    // A log without any POSI has nothing to place: no warning about placing it.
    if format == Format::Gsd && file.geo_origin.is_none() && opts.geo_reference.is_some() {
        eprintln!(
            "magloc: warning: {}: the map has no geodetic origin (built before format \
             version 2, or from non-GSD logs); {} is placed with its own first POSI as \
             origin, which is right only if the survey started at the same point",
            a.map.display(),
            a.log.display()
        );
    }
    if let Some(w) = &walk.read_warnings {
        eprintln!("magloc: warning: {w}");
    }
    let (bias, source) = calibrations.bias_for(&walk);
    warn(pipeline::uncalibrated_warning([(walk.phone(), source)]));
    walk.remove_mag_bias(bias);
    let init = match a.init {
        Some(init) => init,
        None => fusion::initial_state(&walk.truth, config.init_baseline_m).with_context(|| {
            format!(
                "{}: no --init given and the log has no waypoints to start from (give the \
                 start as --init x,y,heading_deg)",
                a.log.display()
            )
        })?,
    };
    // Marks that all come before the sensor samples (another clock): the start is taken
    // from them all the same.
    if let (None, Some(last), Some(first_imu)) = (&a.init, walk.truth.last(), walk.imu.first()) {
        if last.t_s < first_imu.t_s {
            eprintln!(
                "magloc: warning: {}: every mark (t = {:.2} .. {:.2} s) is before the first IMU \
                 sample (t = {:.2} s): the start is taken from marks of another time (marks and \
                 sensors on different clocks?)",
                a.log.display(),
                walk.truth[0].t_s,
                last.t_s,
                first_imu.t_s
            );
        }
    }
    // A start far off the map (a walk may start a little beside the survey) is almost
    // always a log of another building or frame.
    const OFF_MAP_M: f64 = 10.0;
    let (x0, y0, x1, y1) = map.extent_m();
    let [sx, sy, _] = init.pos_n_m;
    let off = (x0 - sx).max(sx - x1).max(y0 - sy).max(sy - y1);
    if off > OFF_MAP_M {
        eprintln!(
            "magloc: warning: {}: the walk starts at ({sx:.1}, {sy:.1}) m, {off:.0} m outside \
             the map {} (x {x0:.1} .. {x1:.1}, y {y0:.1} .. {y1:.1} m): a log of another \
             building or frame, or a wrong --init? No match can be accepted off the map",
            a.log.display(),
            a.map.display()
        );
    }
    // What the map's survey measured of this phone model, as `eval` uses it.
    let phone = file.phones.get(walk.phone()).copied().unwrap_or_default();
    if let Some(w) = phone_calibration_warning(&config, &phone, walk.phone(), &a.map) {
        eprintln!("magloc: warning: {w}");
    }
    let mut nav_cfg = pipeline::with_phone_calibration(&config, &phone).navigator;
    nav_cfg.pdr.mag_bias_ut = [0.0; 3];
    if nav_cfg.integration.field_heading.enabled() {
        eprintln!(
            "magloc: warning: {}: a map file holds no map of the field's direction, so \
             navigator.integration.field_heading has nothing to observe in `locate` (`eval` \
             builds it from the survey walks)",
            a.map.display()
        );
    }
    // With --init the walk starts with the log; else at its first waypoint.
    let start_s = match (&a.init, walk.truth.first()) {
        (None, Some(p)) => p.t_s,
        _ => f64::NEG_INFINITY,
    };
    let bar = progress.bar((walk.imu.len() + walk.mag.len()) as u64, "locate");
    bar.set_message("samples");
    let nav_map = fusion::NavMap::new(&map, &nav_cfg.integration)
        .with_survey_repeatability(survey_repeatability);
    let traj = fusion::run_on_observed(
        &nav_map,
        &nav_cfg,
        init,
        start_s,
        &walk.imu,
        &walk.mag,
        &mut |n| bar.set_position(n as u64),
    );
    bar.finish_and_clear();
    let traj = traj.with_context(|| format!("{}: navigation failed", a.log.display()))?;
    if let Some(why) = pipeline::no_positions(&walk, &traj, start_s) {
        bail!("{why}");
    }
    warn_inputs(&walk.name, &traj.inputs);
    let smoothed = a.smooth.map(|m| traj.mm_ins_smoothed(m.into()));
    // The main track: the smoothed one with --smooth, else the causal closed loop.
    let (main_name, main_points, main_heading) = match &smoothed {
        Some(s) => ("mm_ins_smoothed", &s.points, &s.heading_rad),
        None => ("mm_ins", &traj.mm_ins, &traj.mm_ins_heading_rad),
    };
    let file = std::fs::File::create(&a.out)
        .with_context(|| format!("{}: cannot create", a.out.display()))?;
    let mut w = std::io::BufWriter::new(file);
    writeln!(w, "t_s,x_m,y_m,heading_deg,solution,matched")?;
    // The accepted closed-loop fixes: the `matched` column, and the dots of `--plot`.
    let fixes: Vec<fusion::metrics::TrackPoint> = traj
        .events
        .iter()
        .filter(|e| e.accepted && e.solution == fusion::Solution::MmIns)
        .map(|e| fusion::metrics::TrackPoint {
            t_s: e.t_s,
            x_m: e.position_m[0],
            y_m: e.position_m[1],
        })
        .collect();
    let mut next_match = 0;
    for (k, p) in main_points.iter().enumerate() {
        let mut matched = false;
        while next_match < fixes.len() && fixes[next_match].t_s <= p.t_s {
            matched = true;
            next_match += 1;
        }
        let h = main_heading
            .get(k)
            .copied()
            .unwrap_or(f64::NAN)
            .to_degrees();
        writeln!(
            w,
            "{:.3},{:.3},{:.3},{:.2},{main_name},{}",
            p.t_s,
            p.x_m,
            p.y_m,
            h,
            u8::from(matched)
        )?;
    }
    if a.all_solutions && smoothed.is_some() {
        for (k, p) in traj.mm_ins.iter().enumerate() {
            let h = traj.mm_ins_heading_rad[k].to_degrees();
            writeln!(w, "{:.3},{:.3},{:.3},{h:.2},mm_ins,0", p.t_s, p.x_m, p.y_m)?;
        }
    }
    if a.all_solutions && !nav_cfg.integration.open_loop {
        eprintln!(
            "magloc: warning: --all-solutions: navigator.integration.open_loop is off, so only mm_ins is written"
        );
    } else if a.all_solutions {
        for (name, track) in [("ins", &traj.ins), ("mm", &traj.mm)] {
            for p in track.iter() {
                writeln!(w, "{:.3},{:.3},{:.3},,{name},0", p.t_s, p.x_m, p.y_m)?;
            }
        }
    }
    w.flush()?;
    if let Some(path) = &a.geojson {
        let coords: Vec<[f64; 2]> = main_points
            .iter()
            .map(|p| match &walk.meta.geo_reference {
                Some(g) => {
                    let (lat, lon) = g.to_geodetic(p.x_m, p.y_m);
                    [lon, lat]
                }
                None => [p.x_m, p.y_m],
            })
            .collect();
        let gj = serde_json::json!({
            "type": "Feature",
            "properties": {"solution": main_name, "log": walk.name,
                           "frame": if walk.meta.geo_reference.is_some() { "WGS-84" } else { "map metres" }},
            "geometry": {"type": "LineString", "coordinates": coords},
        });
        std::fs::write(path, serde_json::to_string(&gj)?)
            .with_context(|| format!("{}: cannot write", path.display()))?;
    }
    if let Some(path) = &a.plot {
        // INS and MM are written (and drawn) with --all-solutions when the open loop ran.
        let ins_mm = a.all_solutions && nav_cfg.integration.open_loop;
        let main_label = if smoothed.is_some() {
            "MM/INS smoothed"
        } else {
            "MM/INS"
        };
        let main_color = if smoothed.is_some() {
            plot::MM_INS_SMOOTHED
        } else {
            plot::MM_INS
        };
        // Sparse marks (ILC waypoints, GSD landmarks) as dots, a dense truth (the CSV's
        // 10 Hz `T` rows) as a line.
        let truth_len_m: f64 = walk
            .truth
            .windows(2)
            .map(|w| (w[1].x_m - w[0].x_m).hypot(w[1].y_m - w[0].y_m))
            .sum();
        let sparse_truth = truth_len_m > walk.truth.len() as f64;
        let truth_label = if sparse_truth { "waypoints" } else { "truth" };
        let series: Vec<plot::Series> = [
            (
                truth_label,
                plot::TRUTH,
                &walk.truth[..],
                sparse_truth,
                true,
            ),
            ("INS", plot::INS, &traj.ins[..], false, ins_mm),
            ("MM", plot::MM, &traj.mm[..], false, ins_mm),
            (
                "MM/INS",
                plot::MM_INS,
                &traj.mm_ins[..],
                false,
                a.all_solutions && smoothed.is_some(),
            ),
            (main_label, main_color, &main_points[..], false, true),
            ("accepted fixes", plot::FIX, &fixes[..], true, true),
        ]
        .into_iter()
        .filter(|s| s.4 && !s.2.is_empty())
        .map(|(label, color, points, dots, _)| plot::Series {
            label,
            color,
            points,
            dots,
        })
        .collect();
        plot::map_svg(&map, &series, &walk.name, true, path)?;
    }
    let accepted = fixes.len();
    let attempted = traj
        .events
        .iter()
        .filter(|e| e.solution == fusion::Solution::MmIns)
        .count();
    println!(
        "{}: {} points, {accepted} of {attempted} matches accepted -> {}",
        walk.name,
        traj.mm_ins.len(),
        a.out.display()
    );
    Ok(())
}

/// A warning when the navigator skipped samples or saw gaps.
fn warn_inputs(log: &str, inputs: &fusion::InputReport) {
    let jumps = inputs.imu_clock_jumps_back + inputs.mag_clock_jumps_back;
    if inputs.skipped() > 0
        || inputs.imu_gaps + inputs.mag_gaps > 0
        || jumps > 0
        || inputs.gyro_clipped_samples > 0
    {
        eprintln!("magloc: warning: {log}: {}", inputs.summary());
    }
}

/// One `skipped LOG: reason` warning per log. The readers' errors already start with
/// the file name (`LOG: empty file`), which is not repeated.
/// Prints a warning, if any, as one `magloc: warning:` line.
fn warn(message: Option<String>) {
    if let Some(m) = message {
        eprintln!("magloc: warning: {m}");
    }
}

fn warn_skipped(skipped: &[Skipped]) {
    for s in skipped {
        eprintln!("magloc: warning: skipped {}", s.line());
    }
}

fn eval(a: EvalArgs, progress: Progress) -> Result<()> {
    let format = a.common.format(&a.survey[0])?;
    let mut config = load_config(&a.common.config)?;
    config.run_baselines |= a.baselines;
    if let Some(dir) = &a.plots {
        check_output_dir("--plots", dir)?;
    }
    let survey_logs = expand_logs(&a.survey, format)?;
    let test_logs = expand_logs(&a.test, format)?;
    let mut inputs: Vec<&Path> = survey_logs
        .iter()
        .chain(&test_logs)
        .map(PathBuf::as_path)
        .collect();
    inputs.extend(a.common.calibration.iter().map(PathBuf::as_path));
    inputs.extend(a.common.config.as_deref());
    if let Some(json) = &a.json {
        check_outputs(&[("--json", json)], &inputs)?;
    }
    let opts = survey_read_options(format, &survey_logs);
    let calibrations = MagCalibrations::from_logs(&a.common.calibration, format, &opts)?;
    let survey = build_survey_map(
        &survey_logs,
        format,
        &opts,
        &calibrations,
        &config,
        &progress,
    )?;
    warn_skipped(&survey.skipped);
    warn(survey.places_warning());
    warn(survey.repeatability_warning(&config));
    // A test walk in the survey: the same file, or (a copy elsewhere, e.g. ILC's
    // `original/` beside `path_data_files/`) a survey log of the same file name.
    for t in &test_logs {
        if survey_logs.iter().any(|s| same_file(s, t)) {
            eprintln!(
                "magloc: warning: {} is both a survey and a test log: its own field is in \
                 the map, so its errors are optimistic",
                t.display()
            );
        } else if let Some(s) = survey_logs
            .iter()
            .find(|s| s.file_name().is_some() && s.file_name() == t.file_name())
        {
            eprintln!(
                "magloc: warning: test log {} has the file name of survey log {}: if it is \
                 the same walk, its own field is in the map and its errors are optimistic",
                t.display(),
                s.display()
            );
        }
    }
    let bar = progress.bar(test_logs.len() as u64, "test");
    let mut runs = Vec::new();
    let mut skipped = Vec::new();
    let nav_map = survey.nav_map(&config);
    for path in &test_logs {
        bar.set_message(pipeline::file_name(path));
        let result = load_walk(path, format, &opts).and_then(|w| {
            if let Some(w) = &w.read_warnings {
                bar.suspend(|| eprintln!("magloc: warning: {w}"));
            }
            bar.suspend(|| warn(survey.place_warning(&w)));
            let cfg = survey.config_for(&w, &config);
            let mut r = run_test_on(w, &nav_map, &calibrations, &cfg)?;
            if let Some(mode) = a.smooth {
                r.smooth(mode.into());
            }
            Ok(r)
        });
        if let Ok(r) = &result {
            bar.suspend(|| warn_inputs(&r.walk.name, &r.trajectory.inputs));
        }
        match result {
            Ok(r) => runs.push(r),
            Err(e) => skipped.push(Skipped {
                log: path.display().to_string(),
                reason: magloc::error_line(&e),
            }),
        }
        bar.inc(1);
    }
    bar.finish_and_clear();
    warn_skipped(&skipped);
    if runs.is_empty() {
        bail!(
            "none of the {} test logs could be evaluated",
            test_logs.len()
        );
    }
    warn(pipeline::calibration_warning(&survey, &runs));
    let report = make_report(
        format,
        survey_logs.len(),
        test_logs.len(),
        &survey,
        &runs,
        &skipped,
    );
    let held: Vec<String> = config
        .navigator
        .integration
        .held_axes_rad(&survey.map)
        .iter()
        .map(|a| format!("{:.1}°", axis_display_deg(a.to_degrees())))
        .collect();
    let title = format!(
        "{} survey + {} test logs ({}), map {:.1} % covered{}",
        survey.used,
        runs.len(),
        format.name(),
        100.0 * report.map.covered_fraction,
        if held.is_empty() {
            String::new()
        } else {
            format!(", building axis {}", held.join(", "))
        }
    );
    print!("{}", table(&title, &report.summary));
    if a.walks {
        print!("\n{}", pipeline::walk_table(&report));
    }
    if let Some(path) = &a.json {
        std::fs::write(path, serde_json::to_string_pretty(&report)?)
            .with_context(|| format!("{}: cannot write the report", path.display()))?;
    }
    if let Some(dir) = &a.plots {
        write_plots(dir, &survey.map, &runs, &title, "")?;
    }
    Ok(())
}

fn run_demo(a: DemoArgs, progress: Progress) -> Result<()> {
    let fixtures = a.fixtures.clone().unwrap_or_else(demo::default_fixtures);
    let mut config = load_config(&a.config)?;
    config.run_baselines |= a.baselines;
    for b in &a.buildings {
        if !fixtures.join(b).is_dir() {
            bail!(
                "{}: no building {b:?} here (--buildings names directories of --fixtures: {})",
                fixtures.display(),
                demo::buildings_in(&fixtures).join(", ")
            );
        }
    }
    check_output_dir("--out", &a.out)?;
    let calibrations = demo::calibrations(&fixtures)?;
    std::fs::create_dir_all(&a.out)
        .with_context(|| format!("{}: cannot create", a.out.display()))?;
    let mut reports = Vec::new();
    for b in &a.buildings {
        let dir = fixtures.join(b);
        let smooth = a.smooth.map(Into::into);
        let run = demo::run_building_with(&dir, &calibrations, &config, smooth, &progress)?;
        let title = format!("building {b}: {} test walks", run.runs.len());
        write_plots(&a.out, &run.map, &run.runs, &title, &format!("{b}-"))?;
        reports.push((b.clone(), run.report));
    }
    print!("{}", demo::table(&reports));
    let report = demo::DemoReport {
        buildings: reports.into_iter().collect(),
    };
    let path = a.out.join("report.json");
    std::fs::write(&path, serde_json::to_string_pretty(&report)?)
        .with_context(|| format!("{}: cannot write", path.display()))?;
    println!("report and plots: {}", a.out.display());
    Ok(())
}

/// Per-walk track plots over the map and the pooled CEP curves, file names prefixed.
fn write_plots(
    dir: &Path,
    map: &mag_map::MagMap,
    runs: &[pipeline::TestRun],
    title: &str,
    prefix: &str,
) -> Result<()> {
    std::fs::create_dir_all(dir).with_context(|| format!("{}: cannot create", dir.display()))?;
    // One file per walk: a stem seen before (logs of one name from two directories), or
    // `cep`'s, gets `-2`, `-3`, ... so that no plot overwrites another.
    let mut used: std::collections::HashSet<String> = ["cep".to_string()].into();
    for r in runs {
        let t = &r.trajectory;
        // The offline smoothed closed loop (`--smooth`) is drawn when it was run.
        let smoothed = r.smoothed.as_ref().map(|s| &s.track.points);
        let series: Vec<plot::Series> = [
            ("truth", plot::TRUTH, Some(&r.walk.truth), true),
            ("INS", plot::INS, Some(&t.ins), r.open_loop),
            ("MM", plot::MM, Some(&t.mm), r.open_loop),
            ("MM/INS", plot::MM_INS, Some(&t.mm_ins), true),
            ("MM/INS smoothed", plot::MM_INS_SMOOTHED, smoothed, true),
        ]
        .into_iter()
        .filter(|s| s.3)
        .filter_map(|(label, color, points, _)| {
            points.map(|points| plot::Series {
                label,
                color,
                points,
                dots: false,
            })
        })
        .collect();
        let stem = Path::new(&r.walk.name)
            .file_stem()
            .map_or_else(|| r.walk.name.clone(), |s| s.to_string_lossy().into_owned());
        let stem = (1..)
            .map(|k| {
                if k == 1 {
                    stem.clone()
                } else {
                    format!("{stem}-{k}")
                }
            })
            .find(|s| !used.contains(s))
            .unwrap_or(stem);
        used.insert(stem.clone());
        plot::map_svg(
            map,
            &series,
            &r.walk.name,
            true,
            &dir.join(format!("{prefix}{stem}.svg")),
        )?;
    }
    let mut pooled = fusion::RunErrors::default();
    let mut pooled_smoothed: Vec<f64> = Vec::new();
    for r in runs {
        pooled.extend(&r.errors);
        if let Some(s) = &r.smoothed {
            pooled_smoothed.extend_from_slice(&s.errors_m);
        }
    }
    // Solutions that were not run (`open_loop` off, no `--smooth`) have no curve.
    let open_loop = runs.iter().all(|r| r.open_loop);
    let smoothed = !runs.is_empty() && runs.iter().all(|r| r.smoothed.is_some());
    let curves: Vec<_> = [
        ("INS", plot::INS, &pooled.ins_m, open_loop),
        ("MM", plot::MM, &pooled.mm_m, open_loop),
        ("MM/INS", plot::MM_INS, &pooled.mm_ins_m, true),
        (
            "MM/INS smoothed",
            plot::MM_INS_SMOOTHED,
            &pooled_smoothed,
            smoothed,
        ),
    ]
    .into_iter()
    .filter(|c| c.3)
    .map(|(label, color, errors, _)| (label, color, errors.as_slice()))
    .collect();
    plot::cep_svg(&curves, title, &dir.join(format!("{prefix}cep.svg")))
}

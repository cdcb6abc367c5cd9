//! `cargo xtask fixtures`: the synthetic buildings, their survey, test and calibration
//! logs, written to `fixtures/synthetic/` (or compared with what is there).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};
use indicatif::{ProgressBar, ProgressStyle};
use serde::Serialize;
use sim::building::{
    mark_times, survey_gait, Building, CalibrationMotion, FieldStats, PhoneProfile, TestPlan,
    WALL_MARGIN_M,
};
use sim::{
    simulate_imu, simulate_imu_on, simulate_mag, simulate_mag_on, simulate_walk, GaitParams,
    ImuStreams, MagReading, Walk, WalkPlan,
};

use crate::csvlog::{self, Row};

/// Version of the generator, written into every file; bump when the output changes.
pub const GENERATOR: &str = "magloc-xtask-fixtures 3";
/// Where the fixtures live, relative to the workspace root.
pub const FIXTURE_DIR: &str = "fixtures/synthetic";
/// Dense truth rate, Hz.
const TRUTH_RATE_HZ: f64 = 10.0;
/// Phone height over the floor for the field statistics, metres.
const PHONE_HEIGHT_M: f64 = 1.2;
/// Longest survey file, metres of survey line.
const SURVEY_FILE_MAX_M: f64 = 260.0;

/// IMU rate of the survey logs, Hz (a survey app logging at the phone's 50 Hz "game"
/// rate; test and calibration logs use the phone's full 100 Hz).
const SURVEY_IMU_RATE_HZ: f64 = 50.0;

/// The test walks of each building: (length in metres, phone index). Sized so that all
/// fixtures stay under the 8 MB the repository allows.
fn test_walks(building: &str) -> Vec<(f64, usize)> {
    match building {
        "A" => vec![(200.0, 0), (200.0, 1)],
        "B" => vec![(250.0, 0), (250.0, 1)],
        _ => vec![(700.0, 0)],
    }
}

/// splitmix64: independent seeds from a few integers.
fn seed_of(parts: &[u64]) -> u64 {
    let mut x = 0x6d61_676c_6f63_u64;
    for &p in parts {
        x ^= p.wrapping_add(0x9e37_79b9_7f4a_7c15);
        x = x.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = x;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        x = z ^ (z >> 31);
    }
    x
}

/// One generated file.
#[derive(Debug)]
pub struct OutFile {
    pub rel_path: PathBuf,
    pub bytes: Vec<u8>,
}

/// What a log is, for the manifest.
#[derive(Debug, Clone, Serialize)]
struct LogInfo {
    file: String,
    building: String,
    role: String,
    phone: String,
    seed: u64,
    duration_s: f64,
    distance_m: f64,
    truth_start_s: f64,
    imu_samples: usize,
    mag_samples: usize,
    waypoints: usize,
}

/// `building.json`: everything about a building but the long list of sources (those are
/// in `field.json.gz`, and `sim::Building::{office_a, lobby_b, mall_c}` rebuilds them).
#[derive(Debug, Serialize)]
struct BuildingJson<'a> {
    generator: &'a str,
    name: &'a str,
    description: &'a str,
    seed: u64,
    /// `--field-seed` (absent for the committed buildings, field seed 0).
    #[serde(skip_serializing_if = "is_zero")]
    field_seed: u64,
    extent: sim::building::Rect,
    extent_area_m2: f64,
    walkable: &'a sim::building::WalkableArea,
    walkable_area_m2: f64,
    portals_m: &'a [[f64; 2]],
    ceiling_z_m: f64,
    survey_spacing_m: f64,
    earth_field: sim::EarthField,
    earth_field_enu_ut: [f64; 3],
    structure: &'a sim::building::StructureSpec,
    sources: SourceCounts,
    field_file: &'a str,
    field_model: &'a str,
    phone_height_m: f64,
    wall_margin_m: f64,
    stats: FieldStats,
}

fn is_zero(x: &u64) -> bool {
    *x == 0
}

#[derive(Debug, Serialize)]
struct SourceCounts {
    dipoles: usize,
    rods: usize,
}

const FIELD_MODEL_DOC: &str = "B(p) = earth_field_enu_ut + sum over dipoles of 0.1 * (3 (m.r) r / |r|^5 - m / |r|^3) \
+ sum over rods of 0.1 * q * ((p - to) / |p - to|^3 - (p - from) / |p - from|^3), with r = p - pos, \
m in A m^2, q = moment_per_m_a in A, positions in map metres (z up from the floor), B in uT (ENU)";

#[derive(Debug, Serialize)]
struct Manifest<'a> {
    generator: &'a str,
    /// `--field-seed` (absent for the committed fixtures, field seed 0).
    #[serde(skip_serializing_if = "is_zero")]
    field_seed: u64,
    truth_rate_hz: f64,
    phones: &'a [PhoneProfile],
    buildings: BTreeMap<String, BuildingSummary>,
    logs: Vec<LogInfo>,
}

#[derive(Debug, Clone, Serialize)]
struct BuildingSummary {
    walkable_area_m2: f64,
    extent_area_m2: f64,
    stats: FieldStats,
    survey_files: usize,
    survey_line_m: f64,
    survey_duration_s: f64,
    test_files: usize,
    test_distance_m: Vec<f64>,
    test_duration_s: Vec<f64>,
}

/// Everything the generator produces, in memory, plus a printable summary.
pub struct Generated {
    pub files: Vec<OutFile>,
    pub summary: String,
}

fn r3(kind: char, t_s: f64, v: [f64; 3], decimals: usize) -> Row {
    Row {
        kind,
        t_s,
        values: v,
        n: 3,
        decimals: [decimals; 3],
    }
}

/// The accelerometer, gyro and magnetometer rows of a simulated log.
fn sensor_rows(imu: &ImuStreams, mag: &[MagReading]) -> [Vec<Row>; 3] {
    [
        imu.accel
            .iter()
            .map(|r| r3('A', r.t_s, r.xyz, csvlog::ACCEL_DECIMALS))
            .collect(),
        imu.gyro
            .iter()
            .map(|r| r3('G', r.t_s, r.xyz, csvlog::GYRO_DECIMALS))
            .collect(),
        mag.iter()
            .map(|r| r3('M', r.t_s, r.field_ut, csvlog::MAG_DECIMALS))
            .collect(),
    ]
}

/// Gzips `bytes` (deterministic: no file name or time in the header).
fn gzip(bytes: &[u8]) -> Result<Vec<u8>> {
    use std::io::Write as _;
    let mut enc = flate2::GzBuilder::new()
        .mtime(0)
        .write(Vec::new(), flate2::Compression::best());
    enc.write_all(bytes)?;
    Ok(enc.finish()?)
}

fn vec3(v: [f64; 3], decimals: usize) -> String {
    v.map(|x| format!("{x:.decimals$}")).join(",")
}

/// Simulates one walk with one phone and formats its log.
#[allow(clippy::too_many_arguments)]
fn walk_log(
    building: &Building,
    walk_name: &str,
    role: &str,
    plan: &WalkPlan,
    gait: &GaitParams,
    phone: &PhoneProfile,
    seed: u64,
    truth_start_s: f64,
    waypoints: Vec<(f64, [f64; 2])>,
) -> Result<(Vec<u8>, LogInfo)> {
    let mut phone = phone.clone();
    if role == "survey" {
        phone.imu.rate_hz = SURVEY_IMU_RATE_HZ;
    }
    let phone = &phone;
    let kin = simulate_walk(plan, gait, TRUTH_RATE_HZ).context("walk")?;
    let imu = simulate_imu(&kin, &phone.imu, seed_of(&[seed, 1])).context("imu")?;
    let field = |p: [f64; 3]| building.field_enu_ut(p);
    let mag =
        simulate_mag(&kin, &field, &phone.mag, seed_of(&[seed, 2])).context("magnetometer")?;
    let walk = &kin.walk;
    let n_truth = ((walk.duration_s() - truth_start_s) * TRUTH_RATE_HZ).floor() as usize + 1;
    let truth: Vec<Row> = (0..n_truth)
        .map(|k| {
            let t = truth_start_s + k as f64 / TRUTH_RATE_HZ;
            let s = walk.state_at(t);
            Row {
                kind: 'T',
                t_s: t,
                values: [s.pos_n_m[0], s.pos_n_m[1], sim::wrap(s.heading_rad)],
                n: 3,
                decimals: [
                    csvlog::POS_DECIMALS,
                    csvlog::POS_DECIMALS,
                    csvlog::HEADING_DECIMALS,
                ],
            }
        })
        .collect();
    let info = LogInfo {
        file: String::new(),
        building: building.name.clone(),
        role: role.into(),
        phone: phone.name.clone(),
        seed,
        duration_s: walk.duration_s(),
        distance_m: walk.distance_m(),
        truth_start_s,
        imu_samples: imu.gyro.len(),
        mag_samples: mag.len(),
        waypoints: waypoints.len(),
    };
    let meta = metadata(
        building.name.as_str(),
        walk_name,
        role,
        phone,
        seed,
        &info,
        gait,
    );
    let [accel, gyro, magr] = sensor_rows(&imu, &mag);
    let wps = waypoints
        .iter()
        .map(|(t, p)| Row {
            kind: 'W',
            t_s: *t,
            values: [p[0], p[1], 0.0],
            n: 2,
            decimals: [csvlog::POS_DECIMALS; 3],
        })
        .collect();
    let text = csvlog::write_log(&meta, &[accel, gyro, magr, wps, truth])?;
    Ok((text, info))
}

fn metadata(
    building: &str,
    walk_name: &str,
    role: &str,
    phone: &PhoneProfile,
    seed: u64,
    info: &LogInfo,
    gait: &GaitParams,
) -> Vec<(String, String)> {
    let kv = |k: &str, v: String| (k.to_string(), v);
    vec![
        kv("building", building.into()),
        kv("role", role.into()),
        kv("walk", walk_name.into()),
        kv("phone", phone.name.clone()),
        kv("imu_rate_hz", format!("{}", phone.imu.rate_hz)),
        kv("mag_rate_hz", format!("{}", phone.mag.rate_hz)),
        kv("truth_rate_hz", format!("{TRUTH_RATE_HZ}")),
        kv("seed", seed.to_string()),
        kv("generator", GENERATOR.into()),
        kv(
            "source",
            "synthetic (sim crate): exact truth, simulated sensors".into(),
        ),
        kv("duration_s", format!("{:.3}", info.duration_s)),
        kv("distance_m", format!("{:.3}", info.distance_m)),
        kv("truth_start_s", format!("{:.4}", info.truth_start_s)),
        kv("phone_height_m", format!("{:.3}", gait.phone_height_m)),
        kv("walk_speed_m_s", format!("{:.3}", gait.speed_m_s)),
        kv("truth_hard_iron_ut", vec3(phone.mag.hard_iron_ut, 3)),
        kv("truth_gyro_bias_rad_s", vec3(phone.imu.gyro_bias_rad_s, 6)),
        kv("truth_accel_bias_m_s2", vec3(phone.imu.accel_bias_m_s2, 5)),
    ]
}

/// A test walker: speed 1.1-1.35 m/s, step frequency to match, phone pitched 10-25°;
/// as real walkers, not the surveyor: a vertical bounce 0.8-1.25 times the default (the
/// step-length model's K, calibrated on someone else, is then 5 % off either way), and
/// the phone pointing 1-5° off the walking direction (either side), wandering by ±3°
/// over 60-150 s (the paper keeps it under 10°).
fn test_gait(seed: u64) -> GaitParams {
    let u = |k: u64| (seed_of(&[seed, k]) >> 11) as f64 / (1u64 << 53) as f64;
    let speed = 1.1 + 0.25 * u(10);
    let side = if u(14) < 0.5 { -1.0 } else { 1.0 };
    GaitParams {
        speed_m_s: speed,
        step_freq_hz: 1.8 * (speed / 1.2).sqrt(),
        base_pitch_rad: (10.0 + 15.0 * u(11)).to_radians(),
        bounce_m: GaitParams::default().bounce_m * (0.8 + 0.45 * u(12)),
        yaw_offset_rad: side * (1.0 + 4.0 * u(13)).to_radians(),
        yaw_offset_wander_rad: 3.0f64.to_radians(),
        yaw_offset_period_s: 60.0 + 90.0 * u(15),
        ..GaitParams::default()
    }
}

/// Sparse landmarks of a test walk: the truth at the walk start, then every 5-10 s.
fn landmarks(walk: &Walk, t0: f64, seed: u64) -> Vec<(f64, [f64; 2])> {
    let mut out = Vec::new();
    let mut t = t0;
    let mut k = 0u64;
    let end = walk.duration_s();
    while t <= end {
        let p = walk.state_at(t).pos_n_m;
        out.push((t, [p[0], p[1]]));
        let u = (seed_of(&[seed, 100 + k]) >> 11) as f64 / (1u64 << 53) as f64;
        t += 5.0 + 5.0 * u;
        k += 1;
    }
    out
}

fn json<T: Serialize>(v: &T) -> Result<Vec<u8>> {
    let mut s = serde_json::to_string_pretty(v)?;
    s.push('\n');
    Ok(s.into_bytes())
}

/// Generates every fixture in memory, test walks `test_scale` times their nominal length,
/// for the buildings re-seeded with `field_seed` (0: the committed buildings and
/// fixtures; another seed: a new steel layout, so a new field, and, since every walk's
/// seed derives from the building's, new sensor noise on the same survey lines and new
/// test walks).
pub fn generate(progress: bool, test_scale: f64, field_seed: u64) -> Result<Generated> {
    let buildings = Building::all_with_field_seed(field_seed);
    let phones = PhoneProfile::fixtures();
    let mut files = Vec::new();
    let mut logs = Vec::new();
    let mut summaries = BTreeMap::new();
    let mut summary = String::new();

    // Plan everything first so the progress bar knows the total.
    struct Job<'a> {
        building: &'a Building,
        name: String,
        role: &'static str,
        plan: WalkPlan,
        gait: GaitParams,
        phone: usize,
        seed: u64,
        truth_start_s: f64,
        marks: Option<Vec<sim::building::Mark>>,
    }
    let mut jobs = Vec::new();
    for b in &buildings {
        let surveys = b.survey_plans(SURVEY_FILE_MAX_M)?;
        for (i, s) in surveys.into_iter().enumerate() {
            jobs.push(Job {
                building: b,
                name: format!("survey-{:02}", i + 1),
                role: "survey",
                plan: s.plan,
                gait: survey_gait(),
                phone: 0,
                seed: seed_of(&[b.seed, 1, i as u64]),
                truth_start_s: 0.0,
                marks: Some(s.marks),
            });
        }
        for (i, (len, phone)) in test_walks(&b.name).into_iter().enumerate() {
            let seed = seed_of(&[b.seed, 2, i as u64]);
            let gait = test_gait(seed);
            let TestPlan { plan, walk_start_s } = b.test_plan(len * test_scale, &gait, seed)?;
            jobs.push(Job {
                building: b,
                name: format!("test-{:02}", i + 1),
                role: "test",
                plan,
                gait,
                phone,
                seed,
                truth_start_s: walk_start_s,
                marks: None,
            });
        }
    }
    let bar = if progress {
        ProgressBar::new(jobs.len() as u64 + 2)
    } else {
        ProgressBar::hidden()
    };
    bar.set_style(
        ProgressStyle::with_template("{spinner} [{elapsed_precise}] {bar:30} {pos}/{len} {msg}")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    for job in &jobs {
        let b = job.building;
        let phone = &phones[job.phone];
        bar.set_message(format!("{} {} ({})", b.name, job.name, phone.name));
        let walk = Walk::new(&job.plan, &job.gait)?;
        let waypoints = match &job.marks {
            Some(marks) => {
                let times = mark_times(&walk, marks)?;
                times
                    .into_iter()
                    .zip(marks)
                    .map(|(t, m)| (t, m.pos_m))
                    .collect()
            }
            None => landmarks(&walk, job.truth_start_s, job.seed),
        };
        if job.role == "survey" {
            let n = (walk.duration_s() * 10.0) as usize;
            for k in 0..=n {
                let p = walk.state_at(k as f64 * 0.1).pos_n_m;
                if !b.walkable.contains_with_margin([p[0], p[1]], 0.15) {
                    bail!(
                        "{} {}: survey walk leaves the walkable area at {p:?}",
                        b.name,
                        job.name
                    );
                }
            }
        }
        let file_name = if job.role == "test" {
            format!("{}-{}.csv.gz", job.name, phone.name)
        } else {
            format!("{}.csv.gz", job.name)
        };
        let (text, mut info) = walk_log(
            b,
            &job.name,
            job.role,
            &job.plan,
            &job.gait,
            phone,
            job.seed,
            job.truth_start_s,
            waypoints,
        )?;
        let rel = PathBuf::from(&b.name).join(&file_name);
        info.file = rel.to_string_lossy().replace('\\', "/");
        logs.push(info);
        files.push(OutFile {
            rel_path: rel,
            bytes: gzip(&text)?,
        });
        bar.inc(1);
    }

    // Calibration logs: one per phone, Earth's field only (outdoors, away from steel).
    bar.set_message("calibration logs");
    for (i, phone) in phones.iter().enumerate() {
        let motion = CalibrationMotion::standard();
        let seed = seed_of(&[0xCA11, i as u64]);
        let imu = simulate_imu_on(&motion, &phone.imu, seed_of(&[seed, 1]))?;
        let earth = sim::EarthField::standard().enu_ut();
        let mag = simulate_mag_on(&motion, &|_| earth, &phone.mag, seed_of(&[seed, 2]))?;
        let info = LogInfo {
            file: format!("calibration/{}.csv.gz", phone.name),
            building: "none".into(),
            role: "calibration".into(),
            phone: phone.name.clone(),
            seed,
            duration_s: motion.duration_s,
            distance_m: 0.0,
            truth_start_s: 0.0,
            imu_samples: imu.gyro.len(),
            mag_samples: mag.len(),
            waypoints: 2,
        };
        let mut meta = metadata(
            "none",
            "calibration",
            "calibration",
            phone,
            seed,
            &info,
            &GaitParams::default(),
        );
        meta.push((
            "field".into(),
            format!("Earth field only, ENU {} uT", vec3(earth, 3)),
        ));
        meta.push((
            "motion".into(),
            "standing; phone turned through many orientations in the hand".into(),
        ));
        let [accel, gyro, magr] = sensor_rows(&imu, &mag);
        let p = motion.pos_m;
        let wps = [0.0, motion.duration_s]
            .map(|t| Row {
                kind: 'W',
                t_s: t,
                values: [p[0], p[1], 0.0],
                n: 2,
                decimals: [csvlog::POS_DECIMALS; 3],
            })
            .to_vec();
        let text = csvlog::write_log(&meta, &[accel, gyro, magr, wps])?;
        files.push(OutFile {
            rel_path: PathBuf::from(&info.file),
            bytes: gzip(&text)?,
        });
        logs.push(info);
    }
    bar.inc(1);

    bar.set_message("field statistics");
    for b in &buildings {
        let stats = sim::field_stats(b, PHONE_HEIGHT_M, 0.25, 200, seed_of(&[b.seed, 3]));
        let extent = b.extent.size_m()[0] * b.extent.size_m()[1];
        let walkable = b.walkable.area_m2();
        files.push(OutFile {
            rel_path: PathBuf::from(&b.name).join("building.json"),
            bytes: json(&BuildingJson {
                generator: GENERATOR,
                name: &b.name,
                description: &b.description,
                seed: b.seed,
                field_seed,
                extent: b.extent,
                extent_area_m2: extent,
                walkable: &b.walkable,
                walkable_area_m2: walkable,
                portals_m: &b.portals_m,
                ceiling_z_m: b.ceiling_z_m,
                survey_spacing_m: b.survey_spacing_m,
                earth_field: b.field.earth,
                earth_field_enu_ut: b.field.earth.enu_ut(),
                structure: &b.structure,
                sources: SourceCounts {
                    dipoles: b.field.dipoles.len(),
                    rods: b.field.rods.len(),
                },
                field_file: "field.json.gz",
                field_model: FIELD_MODEL_DOC,
                phone_height_m: PHONE_HEIGHT_M,
                wall_margin_m: WALL_MARGIN_M,
                stats,
            })?,
        });
        let mut field = serde_json::to_string(&b.field)?;
        field.push('\n');
        files.push(OutFile {
            rel_path: PathBuf::from(&b.name).join("field.json.gz"),
            bytes: gzip(field.as_bytes())?,
        });
        let mine: Vec<&LogInfo> = logs.iter().filter(|l| l.building == b.name).collect();
        let surveys: Vec<&&LogInfo> = mine.iter().filter(|l| l.role == "survey").collect();
        let tests: Vec<&&LogInfo> = mine.iter().filter(|l| l.role == "test").collect();
        summaries.insert(
            b.name.clone(),
            BuildingSummary {
                walkable_area_m2: walkable,
                extent_area_m2: extent,
                stats,
                survey_files: surveys.len(),
                survey_line_m: surveys.iter().map(|l| l.distance_m).sum(),
                survey_duration_s: surveys.iter().map(|l| l.duration_s).sum(),
                test_files: tests.len(),
                test_distance_m: tests.iter().map(|l| l.distance_m).collect(),
                test_duration_s: tests.iter().map(|l| l.duration_s).collect(),
            },
        );
    }
    bar.inc(1);
    bar.finish_and_clear();

    summary.push_str(
        "building | extent m² | walkable m² | std |B| / m_h / m_v µT | corr length |B| / m_h / m_v m | grad rms |B| µT/m | survey m (s) | test walks m (s)\n",
    );
    for (name, s) in &summaries {
        let st = &s.stats;
        let tests: Vec<String> = s
            .test_distance_m
            .iter()
            .zip(&s.test_duration_s)
            .map(|(d, t)| format!("{d:.0} ({t:.0})"))
            .collect();
        summary.push_str(&format!(
            "{name} | {:.0} | {:.0} | {:.2} / {:.2} / {:.2} | {:.2} / {:.2} / {:.2} | {:.1} | {:.0} ({:.0}) in {} files | {}\n",
            s.extent_area_m2,
            s.walkable_area_m2,
            st.std_ut[0],
            st.std_ut[1],
            st.std_ut[2],
            st.corr_length_m[0],
            st.corr_length_m[1],
            st.corr_length_m[2],
            st.grad_rms_ut_m[0],
            s.survey_line_m,
            s.survey_duration_s,
            s.survey_files,
            tests.join(", "),
        ));
    }
    files.push(OutFile {
        rel_path: PathBuf::from("manifest.json"),
        bytes: json(&Manifest {
            generator: GENERATOR,
            field_seed,
            truth_rate_hz: TRUTH_RATE_HZ,
            phones: &phones,
            buildings: summaries,
            logs,
        })?,
    });
    files.sort_by(|a, b| a.rel_path.cmp(&b.rel_path));
    Ok(Generated { files, summary })
}

/// Seed tag of the extra test walks (`--extra-tests`): the committed fixtures use 1
/// (survey), 2 (test walks) and 3 (field statistics).
const EXTRA_TEST_TAG: u64 = 5;

/// `--extra-tests N`: `n` more test walks per building with other seeds, the same walker
/// model as the committed test walks (`test_gait`, `Building::test_plan`, `landmarks`, the
/// committed walks' lengths and phones in turn) and no survey of their own: they are to be
/// run on the committed survey. Files `<building>/test-xNN-<phone>.csv.gz`, and a
/// manifest `extra-manifest.json` of their seeds and lengths. The walks are numbered from
/// `first` (1-based): walk `xNN` is the same whatever the range it is generated in, so
/// `first` 21, `n` 20 gives a set disjoint from `first` 1, `n` 20.
pub fn generate_extra(
    first: usize,
    n: usize,
    test_scale: f64,
    progress: bool,
    field_seed: u64,
) -> Result<Generated> {
    let buildings = Building::all_with_field_seed(field_seed);
    let phones = PhoneProfile::fixtures();
    let bar = if progress {
        ProgressBar::new((n * buildings.len()) as u64)
    } else {
        ProgressBar::hidden()
    };
    let mut files = Vec::new();
    let mut logs = Vec::new();
    let mut gaits = Vec::new();
    let mut summary = String::from("building | walk | phone | seed | m | s\n");
    for b in &buildings {
        let pattern = test_walks(&b.name);
        for k in first.max(1) - 1..first.max(1) - 1 + n {
            let (len, phone_ix) = pattern[k % pattern.len()];
            let phone = &phones[phone_ix];
            let seed = seed_of(&[b.seed, EXTRA_TEST_TAG, k as u64]);
            let gait = test_gait(seed);
            let TestPlan { plan, walk_start_s } = b.test_plan(len * test_scale, &gait, seed)?;
            let name = format!("test-x{:02}", k + 1);
            bar.set_message(format!("{} {name} ({})", b.name, phone.name));
            let walk = Walk::new(&plan, &gait)?;
            let waypoints = landmarks(&walk, walk_start_s, seed);
            let (text, mut info) = walk_log(
                b,
                &name,
                "test",
                &plan,
                &gait,
                phone,
                seed,
                walk_start_s,
                waypoints,
            )?;
            let rel = PathBuf::from(&b.name).join(format!("{name}-{}.csv.gz", phone.name));
            info.file = rel.to_string_lossy().replace('\\', "/");
            gaits.push(serde_json::json!({"file": info.file, "gait": gait}));
            summary.push_str(&format!(
                "{} | {name} | {} | {seed} | {:.0} | {:.0}\n",
                b.name, phone.name, info.distance_m, info.duration_s
            ));
            logs.push(info);
            files.push(OutFile {
                rel_path: rel,
                bytes: gzip(&text)?,
            });
            bar.inc(1);
        }
    }
    bar.finish_and_clear();
    let mut manifest = serde_json::json!({
        "generator": GENERATOR,
        "note": "extra test walks (`cargo xtask fixtures --extra-tests N --out DIR`); \
                 survey, calibration and building files are copies of the committed fixtures",
        "logs": logs,
        "gaits": gaits,
    });
    if field_seed != 0 {
        manifest["field_seed"] = field_seed.into();
        manifest["note"] = format!(
            "extra test walks (`cargo xtask fixtures --extra-tests N --field-seed {field_seed} \
             --out DIR`) in the buildings re-seeded with field seed {field_seed}; survey, \
             calibration and building files are those of `cargo xtask fixtures --field-seed \
             {field_seed}`"
        )
        .into();
    }
    files.push(OutFile {
        rel_path: PathBuf::from("extra-manifest.json"),
        bytes: json(&manifest)?,
    });
    Ok(Generated { files, summary })
}

/// Writes `n` extra test walks per building, numbered from `first`, into `out` and copies the committed
/// fixtures' survey walks, building files and calibration logs beside them (byte copies:
/// the map is the committed survey's), so that `magloc demo --fixtures OUT` runs them.
/// With a `field_seed` other than 0 the buildings are re-seeded ([`generate`]) and the
/// survey, building and calibration files beside the walks are generated for them.
pub fn run_extra(
    root: &Path,
    out: &Path,
    first: usize,
    n: usize,
    test_scale: f64,
    field_seed: u64,
) -> Result<()> {
    let committed = root.join(FIXTURE_DIR);
    if !(test_scale.is_finite() && test_scale > 0.0) {
        bail!("--test-scale must be positive, not {test_scale}");
    }
    if out.exists() && out.canonicalize()? == committed.canonicalize()? {
        bail!("--extra-tests writes elsewhere than the committed fixtures (give --out DIR)");
    }
    let start = std::time::Instant::now();
    let gen = generate_extra(first, n, test_scale, true, field_seed)?;
    let beside = |rel: &Path| {
        let name = rel
            .file_name()
            .map(|f| f.to_string_lossy().into_owned())
            .unwrap_or_default();
        let in_building = rel.components().count() == 2 && !name.starts_with("test-");
        in_building || rel.starts_with("calibration")
    };
    if field_seed == 0 {
        for rel in files_under(&committed)?.into_iter().filter(|r| beside(r)) {
            let dst = out.join(&rel);
            if let Some(parent) = dst.parent() {
                std::fs::create_dir_all(parent)?;
            }
            std::fs::copy(committed.join(&rel), &dst)
                .with_context(|| format!("copying {}", rel.display()))?;
        }
    } else {
        eprintln!("the survey of the buildings re-seeded with field seed {field_seed}");
        let base = generate(true, 1.0, field_seed)?;
        write_files(out, base.files.iter().filter(|f| beside(&f.rel_path)))?;
    }
    write_files(out, &gen.files)?;
    println!("{}", gen.summary);
    let survey = if field_seed == 0 {
        "the committed survey".to_string()
    } else {
        format!("the survey of field seed {field_seed}")
    };
    println!(
        "{} extra test walks per building into {} (with {survey}), {:.1} s",
        n,
        out.display(),
        start.elapsed().as_secs_f64()
    );
    Ok(())
}

/// Writes `files` under `dir`, making their folders.
fn write_files<'a>(dir: &Path, files: impl IntoIterator<Item = &'a OutFile>) -> Result<()> {
    for f in files {
        let path = dir.join(&f.rel_path);
        if let Some(parent) = path.parent() {
            std::fs::create_dir_all(parent)?;
        }
        std::fs::write(&path, &f.bytes).with_context(|| format!("writing {}", path.display()))?;
    }
    Ok(())
}

/// All files currently under `dir`, relative paths, sorted.
fn files_under(dir: &Path) -> Result<Vec<PathBuf>> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        let Ok(rd) = std::fs::read_dir(&d) else {
            continue;
        };
        for e in rd {
            let p = e?.path();
            if p.is_dir() {
                stack.push(p);
            } else if let Ok(rel) = p.strip_prefix(dir) {
                out.push(rel.to_path_buf());
            }
        }
    }
    out.sort();
    Ok(out)
}

/// `cargo xtask fixtures [--check] [--out DIR] [--test-scale F] [--field-seed N]`.
pub fn run(
    root: &Path,
    check: bool,
    out: Option<PathBuf>,
    test_scale: f64,
    field_seed: u64,
) -> Result<()> {
    if !(test_scale.is_finite() && test_scale > 0.0) {
        bail!("--test-scale must be positive, not {test_scale}");
    }
    if field_seed != 0 && out.is_none() {
        bail!("--field-seed {field_seed} writes elsewhere than the committed fixtures (give --out DIR)");
    }
    let start = std::time::Instant::now();
    let gen = generate(true, test_scale, field_seed)?;
    let default_dir = out.is_none();
    let dir = out.unwrap_or_else(|| root.join(FIXTURE_DIR));
    let total: usize = gen.files.iter().map(|f| f.bytes.len()).sum();
    if check {
        for f in &gen.files {
            let path = dir.join(&f.rel_path);
            let on_disk =
                std::fs::read(&path).with_context(|| format!("{} is missing", path.display()))?;
            if on_disk != f.bytes {
                bail!(
                    "{} differs from what the generator makes (run `cargo xtask fixtures`)",
                    path.display()
                );
            }
        }
        let made: Vec<&PathBuf> = gen.files.iter().map(|f| &f.rel_path).collect();
        for p in files_under(&dir)? {
            if !made.contains(&&p) {
                bail!("{} is not made by the generator", dir.join(p).display());
            }
        }
        println!(
            "fixtures up to date: {} files, {:.2} MB, checked in {:.1} s",
            gen.files.len(),
            total as f64 / 1e6,
            start.elapsed().as_secs_f64()
        );
        return Ok(());
    }
    for p in files_under(&dir)?.into_iter().filter(|_| default_dir) {
        if !gen.files.iter().any(|f| f.rel_path == p) {
            std::fs::remove_file(dir.join(&p))?;
            println!("removed {}", dir.join(p).display());
        }
    }
    for f in &gen.files {
        let path = dir.join(&f.rel_path);
        if let Some(parent) = path.parent() {
            std::fs::create_dir_all(parent)?;
        }
        std::fs::write(&path, &f.bytes).with_context(|| format!("writing {}", path.display()))?;
        println!(
            "wrote {} ({:.1} kB)",
            path.strip_prefix(root).unwrap_or(&path).display(),
            f.bytes.len() as f64 / 1e3
        );
    }
    println!("\n{}", gen.summary);
    println!(
        "{} files, {:.2} MB in {:.1} s",
        gen.files.len(),
        total as f64 / 1e6,
        start.elapsed().as_secs_f64()
    );
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A generated CSV log (`bytes`, gzipped) read back through a temporary file named
    /// `xtask-PID-name` (removed again).
    fn open_generated_log(bytes: &[u8], name: &str) -> sensor_log::Log {
        let path = std::env::temp_dir().join(format!("xtask-{}-{name}", std::process::id()));
        std::fs::write(&path, bytes).unwrap();
        let log = sensor_log::Log::open(
            &path,
            sensor_log::Format::Csv,
            sensor_log::ReadOptions::default(),
        )
        .unwrap();
        std::fs::remove_file(&path).unwrap();
        log
    }

    /// The committed logs of building A and the calibration logs read back cleanly with
    /// `sensor-log`: no warnings, the streams the format promises, truth starting at
    /// `truth_start_s`, waypoints on the floor plan.
    #[test]
    fn committed_logs_read_back_cleanly() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("..")
            .join(FIXTURE_DIR);
        let building = Building::office_a();
        let mut paths: Vec<PathBuf> = files_under(&dir.join("A"))
            .unwrap()
            .into_iter()
            .filter(|p| p.to_string_lossy().ends_with(".csv.gz"))
            .map(|p| dir.join("A").join(p))
            .collect();
        paths.extend(
            files_under(&dir.join("calibration"))
                .unwrap()
                .into_iter()
                .map(|p| dir.join("calibration").join(p)),
        );
        assert!(paths.len() >= 10, "{paths:?}");
        for path in paths {
            let log = sensor_log::Log::open(
                &path,
                sensor_log::Format::Csv,
                sensor_log::ReadOptions::default(),
            )
            .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
            assert!(
                log.report.warnings.is_empty(),
                "{}: {:?}",
                path.display(),
                log.report.warnings
            );
            let role = log.meta.get("role").unwrap_or_default().to_string();
            assert!(
                log.accel.len() > 1000 && log.gyro.len() == log.accel.len() && log.mag.len() > 500
            );
            assert_eq!(log.meta.get("generator"), Some(GENERATOR));
            if role == "calibration" {
                continue;
            }
            let t0: f64 = log.meta.get("truth_start_s").unwrap().parse().unwrap();
            let truth: Vec<_> = log
                .positions
                .iter()
                .filter(|p| p.kind == sensor_log::PositionKind::Truth)
                .collect();
            assert!((truth[0].t_s - t0).abs() < 1e-3, "{}", path.display());
            for w in log.waypoints() {
                assert!(
                    building.walkable.contains([w.x_m, w.y_m]),
                    "{}: {w:?}",
                    path.display()
                );
            }
            assert!(log.waypoints().count() > 10);
        }
    }

    /// Walk x02 is the same generated alone (`first` 2) as after x01.
    #[test]
    fn an_extra_walk_does_not_depend_on_the_range_it_is_generated_in() {
        let pair = generate_extra(1, 2, 0.05, false, 0).unwrap();
        let alone = generate_extra(2, 1, 0.05, false, 0).unwrap();
        let logs = |g: &Generated| -> Vec<(String, Vec<u8>)> {
            g.files
                .iter()
                .filter(|f| f.rel_path.to_string_lossy().contains("test-x02"))
                .map(|f| (f.rel_path.to_string_lossy().into_owned(), f.bytes.clone()))
                .collect()
        };
        assert_eq!(logs(&alone).len(), Building::all().len());
        assert_eq!(logs(&pair), logs(&alone));
        assert!(!alone
            .files
            .iter()
            .any(|f| f.rel_path.to_string_lossy().contains("test-x01")));
    }

    /// `--extra-tests`: one short walk per building, seeds other than the committed test
    /// walks', the committed phone of the first test walk, landmarks on the floor plan,
    /// and no survey or building file of its own (those are copied from the fixtures).
    #[test]
    fn extra_walks_are_new_test_walks_only() {
        let gen = generate_extra(1, 1, 0.05, false, 0).unwrap();
        let logs: Vec<&OutFile> = gen
            .files
            .iter()
            .filter(|f| f.rel_path.to_string_lossy().ends_with(".csv.gz"))
            .collect();
        assert_eq!(logs.len(), Building::all().len());
        for b in Building::all() {
            let f = logs
                .iter()
                .find(|f| f.rel_path.starts_with(&b.name))
                .unwrap();
            let name = f.rel_path.file_name().unwrap().to_string_lossy();
            assert_eq!(name, "test-x01-midrange-1.csv.gz");
            let log = open_generated_log(&f.bytes, &format!("extra-{}-{name}", b.name));
            assert!(log.report.warnings.is_empty(), "{:?}", log.report.warnings);
            assert_eq!(log.meta.get("role"), Some("test"));
            let seed: u64 = log.meta.get("seed").unwrap().parse().unwrap();
            for i in 0..test_walks(&b.name).len() {
                assert_ne!(seed, seed_of(&[b.seed, 2, i as u64]));
            }
            for w in log.waypoints() {
                assert!(b.walkable.contains([w.x_m, w.y_m]), "{}: {w:?}", b.name);
            }
        }
    }

    /// RMS of `| m - hard_iron |` (the header's hard iron) against `|B|` of `building`'s
    /// field model at the truth position (linearly interpolated `T`, z = phone height),
    /// the number of samples, and the spread of `|B|` over the walk.
    fn mag_against_model(log: &sensor_log::Log, building: &Building) -> (f64, usize, f64) {
        let hi: Vec<f64> = log
            .meta
            .get("truth_hard_iron_ut")
            .unwrap()
            .split(',')
            .map(|x| x.parse().unwrap())
            .collect();
        let truth: Vec<_> = log
            .positions
            .iter()
            .filter(|p| p.kind == sensor_log::PositionKind::Truth)
            .collect();
        let (mut sum2, mut n, mut spread) = (0.0, 0usize, 0.0f64);
        let mut k = 0;
        for m in &log.mag {
            while k + 1 < truth.len() && truth[k + 1].t_s <= m.t_s {
                k += 1;
            }
            if k + 1 >= truth.len() || m.t_s < truth[k].t_s {
                continue;
            }
            let (a, b) = (truth[k], truth[k + 1]);
            let u = (m.t_s - a.t_s) / (b.t_s - a.t_s);
            let p = [
                a.x_m + u * (b.x_m - a.x_m),
                a.y_m + u * (b.y_m - a.y_m),
                PHONE_HEIGHT_M,
            ];
            let f = building.field_enu_ut(p);
            let model = (f[0] * f[0] + f[1] * f[1] + f[2] * f[2]).sqrt();
            let v = [0, 1, 2].map(|i| m.field_ut[i] - hi[i]);
            let measured = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
            sum2 += (measured - model).powi(2);
            spread = spread.max((model - 43.8).abs());
            n += 1;
        }
        ((sum2 / n.max(1) as f64).sqrt(), n, spread)
    }

    /// The magnetometer in the committed logs is the true field of the building at the
    /// true position plus the header's hard iron: `| m - hard_iron |` against `|B|` of
    /// the field model at the truth position (linearly interpolated `T`, z = phone
    /// height) differs only by noise, quantisation and the gait's few centimetres.
    #[test]
    fn committed_magnetometer_matches_the_field_model() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("..")
            .join(FIXTURE_DIR)
            .join("A");
        let building = Building::office_a();
        for name in ["survey-01.csv.gz", "test-02-midrange-2.csv.gz"] {
            let log = sensor_log::Log::open(
                &dir.join(name),
                sensor_log::Format::Csv,
                sensor_log::ReadOptions::default(),
            )
            .unwrap();
            let (rms, n, spread) = mag_against_model(&log, &building);
            assert!(
                n > 1000 && spread > 10.0,
                "{name}: {n} samples, spread {spread}"
            );
            assert!(rms < 0.8, "{name}: |m| - |B| RMS {rms} uT over {n} samples");
        }
    }

    /// `--field-seed`: field seed 0 is the committed field (`field.json.gz` of every
    /// building, byte for byte) and the committed extra walks; another field seed gives
    /// another field file, other walk seeds, a manifest that says so, and walks whose
    /// magnetometer follows the re-seeded building's field, not the committed one.
    #[test]
    fn a_field_seed_gives_another_field_and_zero_the_committed_one() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("..")
            .join(FIXTURE_DIR);
        for (b0, b1) in Building::all_with_field_seed(0)
            .iter()
            .zip(Building::all_with_field_seed(1))
        {
            let committed = std::fs::read(dir.join(&b0.name).join("field.json.gz")).unwrap();
            let field = |b: &Building| {
                let mut f = serde_json::to_string(&b.field).unwrap();
                f.push('\n');
                gzip(f.as_bytes()).unwrap()
            };
            assert_eq!(field(b0), committed, "{}", b0.name);
            assert_ne!(field(&b1), committed, "{}", b0.name);
        }
        let zero = generate_extra(1, 1, 0.05, false, 0).unwrap();
        let one = generate_extra(1, 1, 0.05, false, 1).unwrap();
        let manifest = |g: &Generated| -> serde_json::Value {
            let f = g
                .files
                .iter()
                .find(|f| f.rel_path == Path::new("extra-manifest.json"))
                .unwrap();
            serde_json::from_slice(&f.bytes).unwrap()
        };
        assert!(manifest(&zero).get("field_seed").is_none());
        assert_eq!(manifest(&one)["field_seed"], 1);
        let reseeded = Building::all_with_field_seed(1);
        for (b0, b1) in Building::all().iter().zip(&reseeded) {
            let log_of = |g: &Generated| {
                let f = g
                    .files
                    .iter()
                    .find(|f| {
                        f.rel_path.starts_with(&b0.name)
                            && f.rel_path.to_string_lossy().ends_with(".csv.gz")
                    })
                    .unwrap();
                open_generated_log(&f.bytes, &format!("fieldseed-{}.csv.gz", b0.name))
            };
            let (l0, l1) = (log_of(&zero), log_of(&one));
            assert_ne!(l0.meta.get("seed"), l1.meta.get("seed"), "{}", b0.name);
            let (own, n, _) = mag_against_model(&l1, b1);
            let (other, _, _) = mag_against_model(&l1, b0);
            assert!(n > 200, "{}: {n} samples", b0.name);
            assert!(
                own < 0.8,
                "{}: |m| - |B| RMS {own} uT, re-seeded field",
                b0.name
            );
            assert!(
                other > 1.5,
                "{}: |m| - |B| RMS {other} uT, committed field",
                b0.name
            );
        }
    }
}

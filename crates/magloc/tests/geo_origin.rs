//! GetSensorData logs give latitude/longitude; `magloc map build` stores the geodetic
//! origin of the frame its survey was placed in, and `magloc locate` puts its log in
//! that frame, also when the log's own first landmark is elsewhere (a trial starting at
//! another point than the survey).

mod common;

use std::path::{Path, PathBuf};

use common::{cli, ipin_log, locate, map_build};
use magloc::dataset::{load_walk, read_options};
use sensor_log::Format;

/// The fixture log without its first `POSI` line: its first landmark is the survey's
/// second one, metres from the survey's first.
fn write_log_without_first_posi(dir: &Path) -> PathBuf {
    let text = std::fs::read_to_string(ipin_log()).unwrap();
    let first_posi = text
        .lines()
        .position(|l| l.starts_with("POSI;"))
        .expect("fixture has POSI lines");
    let kept: Vec<&str> = text
        .lines()
        .enumerate()
        .filter(|&(k, _)| k != first_posi)
        .map(|(_, l)| l)
        .collect();
    let path = dir.join("trial_without_first_posi.txt");
    std::fs::write(&path, kept.join("\n") + "\n").unwrap();
    path
}

/// (t_s, x_m, y_m) of the first data row of a `locate` CSV.
fn first_row(csv: &Path) -> (f64, f64, f64) {
    let text = std::fs::read_to_string(csv).unwrap();
    let row = text.lines().nth(1).expect("a data row");
    let f: Vec<&str> = row.split(',').collect();
    (
        f[0].parse().unwrap(),
        f[1].parse().unwrap(),
        f[2].parse().unwrap(),
    )
}

fn first_geojson_point(path: &Path) -> [f64; 2] {
    let gj: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    assert_eq!(gj["properties"]["frame"], "WGS-84");
    let c = &gj["geometry"]["coordinates"][0];
    [c[0].as_f64().unwrap(), c[1].as_f64().unwrap()]
}

/// The `POSI` lines of a log as (lat, lon).
fn posi_lat_lon(path: &Path) -> Vec<(f64, f64)> {
    std::fs::read_to_string(path)
        .unwrap()
        .lines()
        .filter(|l| l.starts_with("POSI;"))
        .map(|l| {
            let f: Vec<&str> = l.split(';').collect();
            (f[3].parse().unwrap(), f[4].parse().unwrap())
        })
        .collect()
}

#[test]
fn locate_puts_a_gsd_log_in_the_frame_of_the_maps_survey() {
    let dir = tempfile::tempdir().unwrap();
    let map = dir.path().join("survey.magmap");
    let survey = ipin_log();
    map_build("gsd", &map).arg(&survey).ok();
    let posi = posi_lat_lon(&survey);

    // `map info` shows the survey's first POSI as the origin.
    let info = cli(&["map", "info"]).arg(&map).ok();
    let info = String::from_utf8_lossy(&info.stdout);
    let line = info
        .lines()
        .find(|l| l.starts_with("geo origin:"))
        .unwrap_or_else(|| panic!("no geo origin line in {info}"));
    assert!(
        line.contains(&format!("lat {:.9}", posi[0].0))
            && line.contains(&format!("lon {:.9}", posi[0].1)),
        "{line} vs first POSI {:?}",
        posi[0]
    );

    let trial = write_log_without_first_posi(dir.path());
    // Where `eval` puts the trial: read with the survey's reference.
    let opts = read_options(Format::Gsd, Some(&survey)).unwrap();
    let walk = load_walk(&trial, Format::Gsd, &opts).unwrap();
    let start = walk.truth[0];
    assert!(
        start.x_m.hypot(start.y_m) > 1.0,
        "the trial must start away from the survey's origin for this test to mean \
         anything: {start:?}"
    );

    let csv = dir.path().join("track.csv");
    let geojson = dir.path().join("track.geojson");
    let out = locate("gsd", &map, &csv)
        .opt("--geojson", &geojson)
        .arg(&trial)
        .ok();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!stderr.contains("geodetic origin"), "{stderr}");
    let (t_s, x_m, y_m) = first_row(&csv);
    // The first row is one IMU step after the start.
    assert!(t_s - start.t_s < 0.05, "{t_s} vs {}", start.t_s);
    let off_m = (x_m - start.x_m).hypot(y_m - start.y_m);
    assert!(
        off_m < 0.05,
        "located track starts at ({x_m}, {y_m}), eval puts the trial at ({}, {}): {off_m:.2} m off",
        start.x_m,
        start.y_m
    );
    // The GeoJSON goes back to WGS-84 with the same origin: the trial's first POSI.
    let [lon, lat] = first_geojson_point(&geojson);
    let m_per_deg = 111_000.0;
    let err_m = ((lat - posi[1].0) * m_per_deg)
        .hypot((lon - posi[1].1) * m_per_deg * posi[1].0.to_radians().cos());
    assert!(
        err_m < 0.05,
        "GeoJSON starts at {lat}, {lon}, the trial at {:?}",
        posi[1]
    );
}

#[test]
fn a_map_without_geo_origin_places_the_log_by_its_own_first_posi_with_a_warning() {
    let dir = tempfile::tempdir().unwrap();
    let map = dir.path().join("survey.magmap");
    let survey = ipin_log();
    map_build("gsd", &map).arg(&survey).ok();
    // The same map without the origin, as older files and ILC/CSV surveys have it.
    let (grid, meta) = mag_map::file::load_from_path(&map).unwrap();
    let plain = dir.path().join("plain.magmap");
    mag_map::file::save_to_path(&grid, &meta, &plain).unwrap();
    let info = cli(&["map", "info"]).arg(&plain).ok();
    assert!(String::from_utf8_lossy(&info.stdout).contains("geo origin: none"));

    let trial = write_log_without_first_posi(dir.path());
    let csv = dir.path().join("track.csv");
    let out = locate("gsd", &plain, &csv).arg(&trial).ok();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("magloc: warning:") && stderr.contains("own first POSI"),
        "{stderr}"
    );
    let (_, x_m, y_m) = first_row(&csv);
    assert!(x_m.hypot(y_m) < 0.05, "({x_m}, {y_m})");
}

#[test]
fn an_unreadable_first_gsd_survey_log_is_skipped_and_the_next_one_gives_the_origin() {
    let dir = tempfile::tempdir().unwrap();
    let empty = dir.path().join("empty.txt");
    std::fs::write(&empty, b"").unwrap();
    let survey = ipin_log();
    let map = dir.path().join("survey.magmap");
    // Succeeds (checked by `ok`), with the empty log skipped.
    let out = map_build("gsd", &map).arg(&empty).arg(&survey).ok();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains(&format!("skipped {}: empty file", empty.display())),
        "{stderr}"
    );
    let file = mag_map::file::MapFile::load_from_path(&map).unwrap();
    let g = file.geo_origin.expect("a geodetic origin");
    assert_eq!((g.lat_deg, g.lon_deg), posi_lat_lon(&survey)[0]);
}

//! Map files: bit-for-bit round trips, and every kind of byte-level damage is an `Err`.

use std::collections::BTreeMap;

use mag_map::file::{self, GeoOrigin, MapFile, MapMetadata, PhoneCalibration};
use mag_map::{MagMap, MapError, SUPPORT_UNCOVERED};
use proptest::prelude::*;

fn config(default_cases: u32) -> ProptestConfig {
    let cases = std::env::var("PROPTEST_CASES")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(default_cases);
    ProptestConfig {
        cases,
        failure_persistence: None,
        ..ProptestConfig::default()
    }
}

/// A random map: random geometry, values, support; some nodes uncovered.
fn arb_map() -> impl Strategy<Value = MagMap> {
    (
        -1e4..1e4f64,
        -1e4..1e4f64,
        0.01..2.0f64,
        2usize..24,
        2usize..24,
        any::<u64>(),
    )
        .prop_map(|(ox, oy, res, w, h, seed)| {
            let mut state = seed | 1;
            let mut next = move || {
                state ^= state << 13;
                state ^= state >> 7;
                state ^= state << 17;
                state
            };
            let n = w * h;
            let mut values = Vec::with_capacity(n);
            let mut support = Vec::with_capacity(n);
            for _ in 0..n {
                let r = next();
                values.push([
                    f32::from_bits((r as u32 & 0x007f_ffff) | 0x4200_0000),
                    -(((r >> 32) as u32 % 100_000) as f32) * 1e-3,
                ]);
                support.push(if r % 5 == 0 {
                    SUPPORT_UNCOVERED
                } else {
                    ((r >> 40) % 255) as u8
                });
            }
            MagMap::from_parts(ox, oy, res, w, h, values, support).unwrap()
        })
}

fn arb_metadata() -> impl Strategy<Value = MapMetadata> {
    (
        ".{0,20}",
        ".{0,40}",
        ".{0,20}",
        proptest::option::of(any::<u64>()),
    )
        .prop_map(|(name, description, source, created_unix_s)| MapMetadata {
            name,
            description,
            source,
            created_unix_s,
        })
}

fn arb_geo_origin() -> impl Strategy<Value = Option<GeoOrigin>> {
    proptest::option::of(
        (-90.0f64..=90.0, -180.0f64..=180.0)
            .prop_map(|(lat_deg, lon_deg)| GeoOrigin::new(lat_deg, lon_deg).unwrap()),
    )
}

fn arb_phones() -> impl Strategy<Value = BTreeMap<String, PhoneCalibration>> {
    let factor = 0.01f64..100.0;
    let calibration = (
        proptest::option::of(factor.clone()),
        proptest::option::of((factor.clone(), factor)),
    )
        .prop_map(|(step_k, f)| PhoneCalibration {
            step_k,
            step_sigma_factors: f.map(|(a, b)| [a, b]),
        });
    prop::collection::btree_map("[ -~]{0,12}", calibration, 0..4)
}

fn saved_file(file: &MapFile) -> Vec<u8> {
    let mut bytes = Vec::new();
    file.save(&mut bytes).unwrap();
    bytes
}

fn saved(map: &MagMap, meta: &MapMetadata) -> Vec<u8> {
    let mut bytes = Vec::new();
    file::save_with_metadata(map, meta, &mut bytes).unwrap();
    bytes
}

/// One kind of damage at a position given as a fraction of the file length.
#[derive(Debug, Clone)]
enum Damage {
    FlipBit { at: f64, bit: u8 },
    SetByte { at: f64, value: u8 },
    Truncate { at: f64 },
    Insert { at: f64, value: u8 },
    Remove { at: f64 },
}

fn arb_damage() -> impl Strategy<Value = Damage> {
    let at = 0.0..1.0f64;
    prop_oneof![
        (at.clone(), 0u8..8).prop_map(|(at, bit)| Damage::FlipBit { at, bit }),
        (at.clone(), any::<u8>()).prop_map(|(at, value)| Damage::SetByte { at, value }),
        at.clone().prop_map(|at| Damage::Truncate { at }),
        (0.0..=1.0f64, any::<u8>()).prop_map(|(at, value)| Damage::Insert { at, value }),
        at.prop_map(|at| Damage::Remove { at }),
    ]
}

fn apply(bytes: &[u8], damage: &Damage) -> Option<Vec<u8>> {
    let mut out = bytes.to_vec();
    if out.is_empty() && !matches!(damage, Damage::Insert { .. }) {
        return None;
    }
    let pos = |at: f64, len: usize| ((at * len as f64) as usize).min(len);
    match *damage {
        Damage::FlipBit { at, bit } => {
            let k = pos(at, out.len() - 1);
            out[k] ^= 1 << bit;
        }
        Damage::SetByte { at, value } => {
            let k = pos(at, out.len() - 1);
            if out[k] == value {
                return None; // not damage
            }
            out[k] = value;
        }
        Damage::Truncate { at } => out.truncate(pos(at, out.len() - 1)),
        Damage::Insert { at, value } => {
            let k = pos(at, out.len());
            out.insert(k, value);
        }
        Damage::Remove { at } => {
            let k = pos(at, out.len() - 1);
            out.remove(k);
        }
    }
    Some(out)
}

proptest! {
    #![proptest_config(config(128))]

    /// save -> load gives an equal map and metadata, and saving the loaded map gives the
    /// same bytes.
    #[test]
    fn round_trip_is_bit_for_bit(map in arb_map(), meta in arb_metadata()) {
        let bytes = saved(&map, &meta);
        let (back, meta_back) = file::load_with_metadata(bytes.as_slice()).unwrap();
        prop_assert_eq!(&back, &map);
        prop_assert_eq!(&meta_back, &meta);
        prop_assert_eq!(saved(&back, &meta_back), bytes);
        // Every node value, NaN or not, survives bit for bit.
        for (a, b) in back.values_ut().iter().zip(map.values_ut()) {
            prop_assert_eq!(a[0].to_bits(), b[0].to_bits());
            prop_assert_eq!(a[1].to_bits(), b[1].to_bits());
        }
    }

    /// The same with a geodetic origin (format version 2), phone calibrations
    /// (version 3) and a survey repeatability (version 4): they come back bit for bit.
    #[test]
    fn geo_origin_round_trips_bit_for_bit(
        map in arb_map(),
        meta in arb_metadata(),
        geo_origin in arb_geo_origin(),
        phones in arb_phones(),
        survey_repeatability in prop::option::of(-1.0f64..=1.0),
    ) {
        let file = MapFile { map, metadata: meta, geo_origin, phones, survey_repeatability };
        let bytes = saved_file(&file);
        let back = MapFile::load(bytes.as_slice()).unwrap();
        prop_assert_eq!(&back.metadata, &file.metadata);
        prop_assert_eq!(back.geo_origin, file.geo_origin);
        prop_assert_eq!(&back.phones, &file.phones);
        prop_assert_eq!(back.survey_repeatability, file.survey_repeatability);
        prop_assert_eq!(saved_file(&back), bytes);
    }

    /// Any single damage (bit flip, byte overwrite, truncation, insertion, removal) at
    /// any position makes loading fail with an error; it never panics or succeeds.
    #[test]
    fn damaged_files_are_rejected(
        map in arb_map(),
        meta in arb_metadata(),
        geo_origin in arb_geo_origin(),
        phones in arb_phones(),
        survey_repeatability in prop::option::of(-1.0f64..=1.0),
        damages in prop::collection::vec(arb_damage(), 1..4),
    ) {
        let file = MapFile { map, metadata: meta, geo_origin, phones, survey_repeatability };
        let original = saved_file(&file);
        let mut bytes = original.clone();
        for d in &damages {
            if let Some(b) = apply(&bytes, d) {
                bytes = b;
            }
        }
        // Damages can cancel (insert a byte, then remove an equal neighbour).
        prop_assume!(bytes != original);
        let result = file::load(bytes.as_slice());
        prop_assert!(result.is_err(), "damage {:?} was accepted", damages);
    }

    /// Arbitrary bytes, with or without a valid-looking header start, are rejected.
    #[test]
    fn garbage_is_rejected(mut bytes in prop::collection::vec(any::<u8>(), 0..300), magic in any::<bool>()) {
        if magic && bytes.len() >= 12 {
            bytes[..8].copy_from_slice(b"MAGLOCMP");
            bytes[8..12].copy_from_slice(&1u32.to_le_bytes());
        }
        prop_assert!(file::load(bytes.as_slice()).is_err());
    }
}

#[test]
fn error_kinds_for_typical_failures() {
    let map = MagMap::from_fn(0.0, 0.0, 0.1, 4, 3, |x, y| [x as f32, y as f32]).unwrap();
    let bytes = saved(&map, &MapMetadata::default());
    assert!(matches!(
        file::load(&b"{\"not\": \"a map\"}"[..]),
        Err(MapError::BadMagic)
    ));
    assert!(matches!(
        file::load(&bytes[..bytes.len() / 2]),
        Err(MapError::Truncated)
    ));
    let mut newer = bytes.clone();
    newer[8] = 7;
    assert!(matches!(
        file::load(newer.as_slice()),
        Err(MapError::UnsupportedVersion { found: 7, .. })
    ));
    let mut corrupted = bytes.clone();
    let mid = bytes.len() - 5;
    corrupted[mid] ^= 1;
    assert!(matches!(
        file::load(corrupted.as_slice()),
        Err(MapError::ChecksumMismatch { .. })
    ));
}

#[test]
fn path_helpers_round_trip() {
    let dir = std::env::temp_dir().join(format!("mag-map-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("m.magmap");
    let map = MagMap::from_fn(2.0, 3.0, 0.5, 6, 7, |x, y| [(x * y) as f32, 1.0]).unwrap();
    let meta = MapMetadata {
        name: "test".into(),
        ..MapMetadata::default()
    };
    file::save_to_path(&map, &meta, &path).unwrap();
    let (back, meta_back) = file::load_from_path(&path).unwrap();
    assert_eq!(back, map);
    assert_eq!(meta_back, meta);
    assert!(matches!(
        file::load_from_path(dir.join("missing.magmap")),
        Err(MapError::Io(_))
    ));
    std::fs::remove_dir_all(&dir).unwrap();
}

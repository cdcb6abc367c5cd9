//! Fuzz target: the map-file loader on arbitrary bytes must return a map or a typed
//! error, never panic or allocate what the input only claims.
//!
//! Each input is loaded twice: as given (so the magic, version, length and checksum
//! checks are exercised) and "repaired" (magic, version 1, flags 0, payload length and
//! checksum made consistent with the bytes), so that mutations reach the geometry
//! checks and the payload decoder behind the checksum. The repair is made for every
//! format version the crate reads (1: no geodetic origin; 2: with it).
#![no_main]

use libfuzzer_sys::fuzz_target;
use mag_map::file::{MapFile, FORMAT_VERSION, HEADER_LEN, MAGIC, OLDEST_FORMAT_VERSION};

/// FNV-1a 64, as the file format defines its checksum (bytes 0..56, then the payload).
fn fnv1a64(parts: &[&[u8]]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for part in parts {
        for &b in *part {
            h ^= u64::from(b);
            h = h.wrapping_mul(0x0000_0100_0000_01b3);
        }
    }
    h
}

fn check(data: &[u8]) {
    let Ok(file) = MapFile::load(data) else {
        return;
    };
    let map = &file.map;
    // A loaded map is usable: sampling anywhere returns a value or None, and it
    // round-trips through the writer.
    let (x0, y0, x1, y1) = map.extent_m();
    for (x, y) in [(x0, y0), (x1, y1), (0.5 * (x0 + x1), 0.5 * (y0 + y1)), (f64::NAN, 0.0)] {
        if let Some(s) = map.sample(x, y) {
            assert!(s.value.iter().all(|v| v.is_finite()));
        }
    }
    assert!((0.0..=1.0).contains(&map.covered_fraction()));
    let mut out = Vec::new();
    file.save(&mut out).expect("a loaded map can be saved");
    let back = MapFile::load(out.as_slice()).expect("and loaded again");
    assert!(back == file);
}

fuzz_target!(|data: &[u8]| {
    check(data);
    if data.len() >= HEADER_LEN {
        for version in OLDEST_FORMAT_VERSION..=FORMAT_VERSION {
            let mut fixed = data.to_vec();
            fixed[0..8].copy_from_slice(&MAGIC);
            fixed[8..12].copy_from_slice(&version.to_le_bytes());
            fixed[12..16].copy_from_slice(&0u32.to_le_bytes());
            let payload_len = (data.len() - HEADER_LEN) as u64;
            fixed[48..56].copy_from_slice(&payload_len.to_le_bytes());
            let sum = fnv1a64(&[&fixed[0..56], &fixed[HEADER_LEN..]]);
            fixed[56..64].copy_from_slice(&sum.to_le_bytes());
            check(&fixed);
        }
    }
});

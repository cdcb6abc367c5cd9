//! The map file format.
//!
//! A fixed 64-byte little-endian header, then a bincode 2 payload:
//!
//! | offset | size | field |
//! |-------:|-----:|-------|
//! | 0  | 8 | magic `b"MAGLOCMP"` |
//! | 8  | 4 | format version, `u32` ([`FORMAT_VERSION`]; versions 1 to 3 are still read) |
//! | 12 | 4 | flags, `u32`, must be 0 (reserved) |
//! | 16 | 8 | `origin_x_m`, `f64` |
//! | 24 | 8 | `origin_y_m`, `f64` |
//! | 32 | 8 | `resolution_m`, `f64` |
//! | 40 | 4 | width (nodes), `u32` |
//! | 44 | 4 | height (nodes), `u32` |
//! | 48 | 8 | payload length in bytes, `u64` |
//! | 56 | 8 | FNV-1a 64 checksum of bytes 0..56 followed by the payload |
//! | 64 | payload length | bincode 2 (standard configuration) of metadata, geodetic origin (version 2 on), phone calibrations (version 3 on), survey repeatability (version 4 on), node values, support bytes |
//!
//! Version 2 added the optional [`GeoOrigin`]: the latitude/longitude of the origin of
//! the local East-North frame the survey was placed in (surveys recorded in WGS-84, such
//! as GetSensorData logs), so that logs located on the map later can be put in the same
//! frame. Version 1 files have no such field and load with `geo_origin: None`.
//! Version 3 added [`MapFile::phones`]: what the survey measured of each phone model
//! that recorded it ([`PhoneCalibration`]), for later logs of the same model. Files of
//! versions 1 and 2 load with no phones.
//! Version 4 added [`MapFile::survey_repeatability`]: how well the survey walks repeated
//! each other ([`crate::Repeatability::r`]), which tells a later walk how far the map can
//! be trusted. Older files load with `None`.
//!
//! The file ends with the payload; trailing bytes are an error. Loading validates, in
//! order: magic, version, flags, geometry (against [`crate::MAX_NODES`]),
//! payload length (against what that geometry can need), then reads the payload without
//! trusting the claimed length for allocation, checks the checksum and only then decodes
//! (with a byte limit). Every failure is a typed [`MapError`]; nothing panics.
//!
//! bincode is used only inside this module.
//!
//! ```
//! use mag_map::file::{GeoOrigin, MapFile};
//! use mag_map::MagMap;
//!
//! let map = MagMap::from_fn(0.0, 0.0, 0.5, 4, 3, |x, y| [x as f32, y as f32]).unwrap();
//! let mut file = MapFile::new(map);
//! file.geo_origin = Some(GeoOrigin::new(49.4613, 11.1110).unwrap());
//! let mut bytes = Vec::new();
//! file.save(&mut bytes).unwrap();
//! assert_eq!(MapFile::load(bytes.as_slice()).unwrap(), file);
//! ```

use std::collections::BTreeMap;
use std::io::{self, Read, Write};
use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::grid::{check_geometry, MAX_NODES};
use crate::{MagMap, MapError};

/// First eight bytes of every map file.
pub const MAGIC: [u8; 8] = *b"MAGLOCMP";
/// The format version this crate writes. It reads this one and every one back to
/// [`OLDEST_FORMAT_VERSION`].
pub const FORMAT_VERSION: u32 = 4;
/// The oldest format version this crate reads (version 1: no [`GeoOrigin`]).
pub const OLDEST_FORMAT_VERSION: u32 = 1;
/// Size of the fixed header, bytes.
pub const HEADER_LEN: usize = 64;
/// Largest encoded metadata accepted, bytes.
pub const MAX_METADATA_BYTES: usize = 64 * 1024;

/// Largest encoded [`GeoOrigin`] field: the `Option` tag and two `f64`.
const MAX_GEO_ORIGIN_BYTES: usize = 1 + 2 * 8;
/// Largest encoded [`MapFile::survey_repeatability`]: the `Option` tag and an `f64`.
const MAX_REPEATABILITY_BYTES: usize = 1 + 8;
/// Largest encoded [`MapFile::phones`], bytes.
pub const MAX_PHONES_BYTES: usize = 64 * 1024;

/// Bytes a payload can have beyond 9 per node: metadata, geodetic origin, and the two
/// arrays' length prefixes (and slack).
const MAX_PAYLOAD_EXTRA_BYTES: usize =
    MAX_METADATA_BYTES + MAX_GEO_ORIGIN_BYTES + MAX_PHONES_BYTES + MAX_REPEATABILITY_BYTES + 64;

/// Largest payload any valid file can have: values and support of `MAX_NODES` nodes,
/// metadata, geodetic origin and the length prefixes.
const MAX_PAYLOAD_BYTES: usize = 9 * MAX_NODES + MAX_PAYLOAD_EXTRA_BYTES;

/// Optional descriptive data stored with a map.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct MapMetadata {
    /// Short name of the map (building, floor, ...).
    pub name: String,
    /// Free text: what the map covers, how it was surveyed.
    pub description: String,
    /// Where the data came from (log names, survey id, ...).
    pub source: String,
    /// Creation time, seconds since the Unix epoch, if the writer recorded it.
    pub created_unix_s: Option<u64>,
}

/// The WGS-84 latitude and longitude of the origin of the local East-North frame a
/// map's survey was placed in (x east, y north, metres, on the tangent plane at this
/// point). Maps built from surveys given in map coordinates have none.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct GeoOrigin {
    /// Latitude, degrees, in [-90, 90].
    pub lat_deg: f64,
    /// Longitude, degrees, in [-180, 180].
    pub lon_deg: f64,
}

impl GeoOrigin {
    /// An origin; [`MapError::InvalidInput`] unless the latitude is in [-90, 90] and the
    /// longitude in [-180, 180].
    pub fn new(lat_deg: f64, lon_deg: f64) -> Result<Self, MapError> {
        let g = GeoOrigin { lat_deg, lon_deg };
        g.check().map_err(MapError::InvalidInput)?;
        Ok(g)
    }

    fn check(&self) -> Result<(), String> {
        if (-90.0..=90.0).contains(&self.lat_deg) && (-180.0..=180.0).contains(&self.lon_deg) {
            Ok(())
        } else {
            Err(format!(
                "geodetic origin out of range: latitude {}, longitude {}",
                self.lat_deg, self.lon_deg
            ))
        }
    }
}

/// What a map's survey measured of one phone model (and its walkers), for logs of the
/// same model positioned on the map later (`magloc locate`), as `magloc eval` uses it for
/// its test walks. This crate only stores the numbers (each, when present, finite and
/// positive); the PDR gives them their meaning (docs/config.md: `step_k_from_survey`,
/// `step_sigma_from_survey`).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct PhoneCalibration {
    /// Weinberg step-length constant fitted on the model's survey walks.
    pub step_k: Option<f64>,
    /// Factors `[forward, lateral]` on the step velocity update's sigmas, from the
    /// model's survey walks' innovations.
    pub step_sigma_factors: Option<[f64; 2]>,
}

impl PhoneCalibration {
    fn check(&self, model: &str) -> Result<(), String> {
        let mut values = self
            .step_k
            .into_iter()
            .chain(self.step_sigma_factors.into_iter().flatten());
        match values.find(|v| !(v.is_finite() && *v > 0.0)) {
            Some(v) => Err(format!(
                "phone calibration of {model:?}: {v} is not a finite positive number"
            )),
            None => Ok(()),
        }
    }
}

/// Everything a map file holds: the map, its metadata and, for surveys placed from
/// latitude/longitude, the geodetic origin of the map frame.
#[derive(Debug, Clone, PartialEq)]
pub struct MapFile {
    /// The grid map.
    pub map: MagMap,
    /// Descriptive data.
    pub metadata: MapMetadata,
    /// Origin of the map frame on the WGS-84 ellipsoid, when the survey had one.
    pub geo_origin: Option<GeoOrigin>,
    /// Per phone model (as the logs name it), what the survey measured of it; empty
    /// for files before version 3 and when nothing was measured.
    pub phones: BTreeMap<String, PhoneCalibration>,
    /// The survey walks' repeatability ([`crate::Repeatability::r`] of the build), in
    /// [-1, 1]; `None` for files before version 4, maps not built from walks, and
    /// surveys whose walks never meet.
    pub survey_repeatability: Option<f64>,
}

impl MapFile {
    /// `map` with empty metadata and no geodetic origin.
    pub fn new(map: MagMap) -> Self {
        MapFile {
            map,
            metadata: MapMetadata::default(),
            geo_origin: None,
            phones: BTreeMap::new(),
            survey_repeatability: None,
        }
    }

    /// Writes the file (format [`FORMAT_VERSION`]). Fails with
    /// [`MapError::InvalidInput`] if the metadata encodes to more than
    /// [`MAX_METADATA_BYTES`], the phones to more than [`MAX_PHONES_BYTES`], the
    /// geodetic origin is out of range or a phone's number is not finite and positive,
    /// and with [`MapError::Io`] on write errors.
    pub fn save(&self, writer: impl Write) -> Result<(), MapError> {
        write_file(
            &self.map,
            &self.metadata,
            self.geo_origin.as_ref(),
            &self.phones,
            self.survey_repeatability,
            writer,
        )
    }

    /// Reads a file of any supported version; the reader must end where the file ends.
    pub fn load(reader: impl Read) -> Result<Self, MapError> {
        read_file(reader)
    }

    /// [`MapFile::save`] to a file at `path` (created or truncated).
    pub fn save_to_path(&self, path: impl AsRef<Path>) -> Result<(), MapError> {
        let file = std::fs::File::create(path)?;
        self.save(io::BufWriter::new(file))
    }

    /// [`MapFile::load`] from the file at `path`.
    pub fn load_from_path(path: impl AsRef<Path>) -> Result<Self, MapError> {
        let file = std::fs::File::open(path)?;
        Self::load(io::BufReader::new(file))
    }
}

/// The version 4 payload, as written (bincode writes a struct as its fields in order).
#[derive(Serialize)]
struct PayloadRef<'a> {
    metadata: &'a MapMetadata,
    geo_origin: Option<&'a GeoOrigin>,
    phones: &'a BTreeMap<String, PhoneCalibration>,
    survey_repeatability: Option<f64>,
    values_ut: &'a [[f32; 2]],
    support: &'a [u8],
}

/// What the payload decodes to (field by field, see `decode_payload`).
struct Payload {
    metadata: MapMetadata,
    geo_origin: Option<GeoOrigin>,
    phones: BTreeMap<String, PhoneCalibration>,
    survey_repeatability: Option<f64>,
    values_ut: Vec<[f32; 2]>,
    support: Vec<u8>,
}

fn bincode_config() -> impl bincode::config::Config {
    bincode::config::standard().with_limit::<MAX_PAYLOAD_BYTES>()
}

/// FNV-1a, 64 bit. Every single-byte change of the input changes the hash (each step is
/// a bijection of the state), and length changes are caught by the header.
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

/// Write `map` with empty metadata.
pub fn save(map: &MagMap, writer: impl Write) -> Result<(), MapError> {
    save_with_metadata(map, &MapMetadata::default(), writer)
}

/// Write `map` and `metadata`, without a geodetic origin ([`MapFile::save`] writes
/// one). Fails with [`MapError::InvalidInput`] if the metadata encodes to more than
/// [`MAX_METADATA_BYTES`], and with [`MapError::Io`] on write errors.
pub fn save_with_metadata(
    map: &MagMap,
    metadata: &MapMetadata,
    writer: impl Write,
) -> Result<(), MapError> {
    write_file(map, metadata, None, &BTreeMap::new(), None, writer)
}

fn write_file(
    map: &MagMap,
    metadata: &MapMetadata,
    geo_origin: Option<&GeoOrigin>,
    phones: &BTreeMap<String, PhoneCalibration>,
    survey_repeatability: Option<f64>,
    mut writer: impl Write,
) -> Result<(), MapError> {
    if let Some(g) = geo_origin {
        g.check().map_err(MapError::InvalidInput)?;
    }
    check_repeatability(survey_repeatability).map_err(MapError::InvalidInput)?;
    for (model, c) in phones {
        c.check(model).map_err(MapError::InvalidInput)?;
    }
    let encode_err =
        |e: bincode::error::EncodeError| MapError::InvalidInput(format!("cannot encode map: {e}"));
    let meta_len = bincode::serde::encode_to_vec(metadata, bincode_config())
        .map_err(encode_err)?
        .len();
    if meta_len > MAX_METADATA_BYTES {
        return Err(MapError::InvalidInput(format!(
            "metadata encodes to {meta_len} bytes, more than {MAX_METADATA_BYTES}"
        )));
    }
    let phones_len = bincode::serde::encode_to_vec(phones, bincode_config())
        .map_err(encode_err)?
        .len();
    if phones_len > MAX_PHONES_BYTES {
        return Err(MapError::InvalidInput(format!(
            "phone calibrations encode to {phones_len} bytes, more than {MAX_PHONES_BYTES}"
        )));
    }
    let payload = bincode::serde::encode_to_vec(
        PayloadRef {
            metadata,
            geo_origin,
            phones,
            survey_repeatability,
            values_ut: map.values_ut(),
            support: map.support(),
        },
        bincode_config(),
    )
    .map_err(encode_err)?;
    let (width, height) = match (u32::try_from(map.width()), u32::try_from(map.height())) {
        (Ok(w), Ok(h)) => (w, h),
        _ => {
            return Err(MapError::InvalidGeometry(format!(
                "{} x {} nodes do not fit the file header",
                map.width(),
                map.height()
            )))
        }
    };
    let mut header = [0u8; HEADER_LEN];
    header[0..8].copy_from_slice(&MAGIC);
    header[8..12].copy_from_slice(&FORMAT_VERSION.to_le_bytes());
    header[12..16].copy_from_slice(&0u32.to_le_bytes());
    header[16..24].copy_from_slice(&map.origin_x_m().to_le_bytes());
    header[24..32].copy_from_slice(&map.origin_y_m().to_le_bytes());
    header[32..40].copy_from_slice(&map.resolution_m().to_le_bytes());
    header[40..44].copy_from_slice(&width.to_le_bytes());
    header[44..48].copy_from_slice(&height.to_le_bytes());
    header[48..56].copy_from_slice(&(payload.len() as u64).to_le_bytes());
    let checksum = fnv1a64(&[&header[0..56], &payload]);
    header[56..64].copy_from_slice(&checksum.to_le_bytes());
    writer.write_all(&header)?;
    writer.write_all(&payload)?;
    writer.flush()?;
    Ok(())
}

/// Read a map, discarding its metadata and geodetic origin.
pub fn load(reader: impl Read) -> Result<MagMap, MapError> {
    read_file(reader).map(|f| f.map)
}

/// Read a map and its metadata, discarding its geodetic origin ([`MapFile::load`] keeps
/// it). The reader must end where the file ends.
pub fn load_with_metadata(reader: impl Read) -> Result<(MagMap, MapMetadata), MapError> {
    read_file(reader).map(|f| (f.map, f.metadata))
}

fn read_file(mut reader: impl Read) -> Result<MapFile, MapError> {
    let mut header = [0u8; HEADER_LEN];
    let got = read_full(&mut reader, &mut header)?;
    if got < MAGIC.len() {
        return Err(if header[..got] == MAGIC[..got] {
            MapError::Truncated
        } else {
            MapError::BadMagic
        });
    }
    if header[0..8] != MAGIC {
        return Err(MapError::BadMagic);
    }
    if got < HEADER_LEN {
        return Err(MapError::Truncated);
    }
    let u32_at =
        |o: usize| u32::from_le_bytes([header[o], header[o + 1], header[o + 2], header[o + 3]]);
    let u64_at = |o: usize| {
        let mut b = [0u8; 8];
        b.copy_from_slice(&header[o..o + 8]);
        u64::from_le_bytes(b)
    };
    let version = u32_at(8);
    if !(OLDEST_FORMAT_VERSION..=FORMAT_VERSION).contains(&version) {
        return Err(MapError::UnsupportedVersion {
            found: version,
            supported: FORMAT_VERSION,
        });
    }
    let flags = u32_at(12);
    if flags != 0 {
        return Err(MapError::Corrupt(format!("unknown flags {flags:#x}")));
    }
    let origin_x_m = f64::from_bits(u64_at(16));
    let origin_y_m = f64::from_bits(u64_at(24));
    let resolution_m = f64::from_bits(u64_at(32));
    let width = u32_at(40) as usize;
    let height = u32_at(44) as usize;
    check_geometry(origin_x_m, origin_y_m, resolution_m, width, height)
        .map_err(|e| MapError::Corrupt(format!("header: {e}")))?;
    let nodes = width * height;
    let payload_len = u64_at(48);
    let min_len = 9 * nodes as u64;
    let max_len = min_len + MAX_PAYLOAD_EXTRA_BYTES as u64;
    if payload_len < min_len || payload_len > max_len {
        return Err(MapError::Corrupt(format!(
            "payload length {payload_len} impossible for {width} x {height} nodes"
        )));
    }
    let stored_checksum = u64_at(56);

    // Read without trusting the claimed length for the allocation: the buffer grows
    // only as bytes actually arrive.
    let mut payload = Vec::with_capacity((payload_len as usize).min(1 << 20));
    (&mut reader).take(payload_len).read_to_end(&mut payload)?;
    if (payload.len() as u64) < payload_len {
        return Err(MapError::Truncated);
    }
    let mut extra = [0u8; 1];
    if read_full(&mut reader, &mut extra)? != 0 {
        return Err(MapError::Corrupt(
            "trailing bytes after the payload".to_string(),
        ));
    }
    let computed = fnv1a64(&[&header[0..56], &payload]);
    if computed != stored_checksum {
        return Err(MapError::ChecksumMismatch {
            stored: stored_checksum,
            computed,
        });
    }

    let decoded = decode_payload(&payload, nodes, version)?;
    let map = MagMap::from_parts(
        origin_x_m,
        origin_y_m,
        resolution_m,
        width,
        height,
        decoded.values_ut,
        decoded.support,
    )
    .map_err(|e| MapError::Corrupt(format!("payload: {e}")))?;
    Ok(MapFile {
        map,
        metadata: decoded.metadata,
        geo_origin: decoded.geo_origin,
        phones: decoded.phones,
        survey_repeatability: decoded.survey_repeatability,
    })
}

/// A repeatability is a correlation: finite, in [-1, 1].
fn check_repeatability(r: Option<f64>) -> Result<(), String> {
    match r {
        Some(v) if !(v.is_finite() && (-1.0..=1.0).contains(&v)) => Err(format!(
            "survey repeatability {v} is not a correlation in [-1, 1]"
        )),
        _ => Ok(()),
    }
}

/// Decodes the payload field by field (bincode writes a struct as its fields in order),
/// so that no length claimed inside it can make the decoder allocate more than the bytes
/// that are there: the metadata is decoded with a [`MAX_METADATA_BYTES`] limit, and each
/// array's length prefix must equal the header's node count before the array is decoded
/// (the payload length check guarantees the bytes for that many nodes were read).
/// Version 1 payloads have no geodetic origin field, versions 1 and 2 no phones,
/// versions 1 to 3 no survey repeatability.
fn decode_payload(payload: &[u8], nodes: usize, version: u32) -> Result<Payload, MapError> {
    let corrupt = |what: &str, e: bincode::error::DecodeError| {
        MapError::Corrupt(format!("payload {what}: {e}"))
    };
    let meta_config = bincode::config::standard().with_limit::<MAX_METADATA_BYTES>();
    let (metadata, mut at): (MapMetadata, usize) =
        bincode::serde::decode_from_slice(payload, meta_config)
            .map_err(|e| corrupt("metadata", e))?;
    let geo_origin = if version >= 2 {
        let geo_config = bincode::config::standard().with_limit::<MAX_GEO_ORIGIN_BYTES>();
        let (geo, used): (Option<GeoOrigin>, usize) =
            bincode::serde::decode_from_slice(&payload[at..], geo_config)
                .map_err(|e| corrupt("geodetic origin", e))?;
        if let Some(g) = &geo {
            g.check()
                .map_err(|e| MapError::Corrupt(format!("payload: {e}")))?;
        }
        at += used;
        geo
    } else {
        None
    };
    let phones = if version >= 3 {
        let phones_config = bincode::config::standard().with_limit::<MAX_PHONES_BYTES>();
        let (phones, used): (BTreeMap<String, PhoneCalibration>, usize) =
            bincode::serde::decode_from_slice(&payload[at..], phones_config)
                .map_err(|e| corrupt("phone calibrations", e))?;
        for (model, c) in &phones {
            c.check(model)
                .map_err(|e| MapError::Corrupt(format!("payload: {e}")))?;
        }
        at += used;
        phones
    } else {
        BTreeMap::new()
    };
    let survey_repeatability = if version >= 4 {
        let config = bincode::config::standard().with_limit::<MAX_REPEATABILITY_BYTES>();
        let (r, used): (Option<f64>, usize) =
            bincode::serde::decode_from_slice(&payload[at..], config)
                .map_err(|e| corrupt("survey repeatability", e))?;
        check_repeatability(r).map_err(|e| MapError::Corrupt(format!("payload: {e}")))?;
        at += used;
        r
    } else {
        None
    };
    let array_len = |at: usize, what: &str| -> Result<(), MapError> {
        let (len, _): (u64, usize) =
            bincode::serde::decode_from_slice(&payload[at..], bincode_config())
                .map_err(|e| corrupt(what, e))?;
        if len != nodes as u64 {
            return Err(MapError::Corrupt(format!(
                "payload has {len} {what} for {nodes} nodes"
            )));
        }
        Ok(())
    };
    array_len(at, "values")?;
    let (values_ut, used): (Vec<[f32; 2]>, usize) =
        bincode::serde::decode_from_slice(&payload[at..], bincode_config())
            .map_err(|e| corrupt("values", e))?;
    at += used;
    array_len(at, "support bytes")?;
    let (support, used): (Vec<u8>, usize) =
        bincode::serde::decode_from_slice(&payload[at..], bincode_config())
            .map_err(|e| corrupt("support bytes", e))?;
    at += used;
    if at != payload.len() {
        return Err(MapError::Corrupt(format!(
            "payload has {} unused bytes",
            payload.len() - at
        )));
    }
    Ok(Payload {
        metadata,
        geo_origin,
        phones,
        survey_repeatability,
        values_ut,
        support,
    })
}

/// [`save_with_metadata`] to a file at `path` (created or truncated); see
/// [`MapFile::save_to_path`] for a file with a geodetic origin.
pub fn save_to_path(
    map: &MagMap,
    metadata: &MapMetadata,
    path: impl AsRef<Path>,
) -> Result<(), MapError> {
    let file = std::fs::File::create(path)?;
    save_with_metadata(map, metadata, io::BufWriter::new(file))
}

/// [`load_with_metadata`] from the file at `path`; see [`MapFile::load_from_path`] to
/// keep the geodetic origin.
pub fn load_from_path(path: impl AsRef<Path>) -> Result<(MagMap, MapMetadata), MapError> {
    MapFile::load_from_path(path).map(|f| (f.map, f.metadata))
}

/// Fill `buf` as far as the reader allows; returns the number of bytes read (less than
/// `buf.len()` only at end of input).
fn read_full(reader: &mut impl Read, buf: &mut [u8]) -> Result<usize, MapError> {
    let mut got = 0;
    while got < buf.len() {
        match reader.read(&mut buf[got..]) {
            Ok(0) => break,
            Ok(n) => got += n,
            Err(e) if e.kind() == io::ErrorKind::Interrupted => {}
            Err(e) => return Err(MapError::Io(e)),
        }
    }
    Ok(got)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn small_map() -> MagMap {
        let mut map =
            MagMap::from_fn(1.5, -2.0, 0.1, 7, 5, |x, y| [x as f32, (y * 2.0) as f32]).unwrap();
        map.set_node(3, 2, [0.0, 0.0], crate::SUPPORT_UNCOVERED);
        map.set_node(4, 2, [7.0, 8.0], 17);
        map
    }

    #[test]
    fn round_trip_with_metadata() {
        let map = small_map();
        let meta = MapMetadata {
            name: "lab".into(),
            description: "synthetic".into(),
            source: "unit test".into(),
            created_unix_s: Some(1_700_000_000),
        };
        let mut bytes = Vec::new();
        save_with_metadata(&map, &meta, &mut bytes).unwrap();
        assert_eq!(&bytes[..8], b"MAGLOCMP");
        let (back, meta_back) = load_with_metadata(bytes.as_slice()).unwrap();
        assert_eq!(back, map);
        assert_eq!(meta_back, meta);
    }

    #[test]
    fn typed_errors() {
        let mut bytes = Vec::new();
        save(&small_map(), &mut bytes).unwrap();

        let mut foreign = bytes.clone();
        foreign[0] = b'X';
        assert!(matches!(load(foreign.as_slice()), Err(MapError::BadMagic)));
        assert!(matches!(load(&b"PK\x03"[..]), Err(MapError::BadMagic)));
        assert!(matches!(load(&b"MAGL"[..]), Err(MapError::Truncated)));
        assert!(matches!(load(&bytes[..40]), Err(MapError::Truncated)));
        assert!(matches!(
            load(&bytes[..bytes.len() - 1]),
            Err(MapError::Truncated)
        ));

        for bad_version in [0u32, FORMAT_VERSION + 1] {
            let mut other = bytes.clone();
            other[8..12].copy_from_slice(&bad_version.to_le_bytes());
            assert!(matches!(
                load(other.as_slice()),
                Err(MapError::UnsupportedVersion {
                    found,
                    supported: FORMAT_VERSION
                }) if found == bad_version
            ));
        }

        let mut flipped = bytes.clone();
        let last = flipped.len() - 1;
        flipped[last] ^= 0x40;
        assert!(matches!(
            load(flipped.as_slice()),
            Err(MapError::ChecksumMismatch { .. })
        ));

        let mut trailing = bytes.clone();
        trailing.push(0);
        assert!(matches!(
            load(trailing.as_slice()),
            Err(MapError::Corrupt(_))
        ));
    }

    #[test]
    fn absurd_header_sizes_are_rejected_before_allocating() {
        let mut bytes = Vec::new();
        save(&small_map(), &mut bytes).unwrap();
        // 65535 x 65535 nodes: over MAX_NODES.
        let mut huge = bytes.clone();
        huge[40..48].copy_from_slice(&[0xff, 0xff, 0, 0, 0xff, 0xff, 0, 0]);
        assert!(matches!(load(huge.as_slice()), Err(MapError::Corrupt(_))));
        // Plausible dims but a payload length of 2^60 bytes.
        let mut long = bytes.clone();
        long[48..56].copy_from_slice(&(1u64 << 60).to_le_bytes());
        assert!(matches!(load(long.as_slice()), Err(MapError::Corrupt(_))));
        // Largest legal geometry, a matching payload length, but no payload: the reader
        // must report truncation without reserving gigabytes.
        let mut big = bytes.clone();
        big[40..44].copy_from_slice(&(1u32 << 14).to_le_bytes());
        big[44..48].copy_from_slice(&(1u32 << 14).to_le_bytes());
        big[48..56].copy_from_slice(&(9u64 << 28).to_le_bytes());
        assert!(matches!(load(big.as_slice()), Err(MapError::Truncated)));
    }

    /// A payload whose metadata claims a 2 GB string, with a valid checksum (found by the
    /// `map` fuzz target as an out-of-memory: the claim was within the whole-payload
    /// decode limit and was allocated before the decoder ran out of bytes): refused by
    /// the metadata limit. This test only sees the typed error; the allocation is what
    /// the fuzz target's RSS limit checks.
    #[test]
    fn lengths_claimed_inside_the_payload_are_not_trusted() {
        let mut bytes = Vec::new();
        let meta = MapMetadata {
            name: "seed".into(),
            description: "x".into(),
            ..MapMetadata::default()
        };
        save_with_metadata(&small_map(), &meta, &mut bytes).unwrap();
        let fix_checksum = |b: &mut Vec<u8>| {
            let sum = fnv1a64(&[&b[0..56], &b[HEADER_LEN..]]);
            b[56..64].copy_from_slice(&sum.to_le_bytes());
        };
        // Payload: name (len 4, "seed"), description (len 1, "x"), ... Replace the
        // description's one-byte length by bincode's u32 marker and 0x85858a99, keeping
        // the file length (the header's payload length stays right).
        let desc_len_at = HEADER_LEN + 1 + 4;
        assert_eq!(bytes[desc_len_at], 1);
        let mut huge = bytes.clone();
        huge.splice(
            desc_len_at..desc_len_at + 2,
            [252u8, 0x99, 0x8a, 0x85, 0x85],
        );
        huge.truncate(bytes.len());
        fix_checksum(&mut huge);
        assert!(matches!(load(huge.as_slice()), Err(MapError::Corrupt(_))));
        // A values array claiming more nodes than the header has.
        let mut more = bytes.clone();
        // name (5 bytes), description (2), source (1), created (1: None), geodetic
        // origin (1: None), phones (1: none), repeatability (1: None).
        let values_len_at = HEADER_LEN + 5 + 2 + 1 + 1 + 1 + 1 + 1;
        assert_eq!(usize::from(more[values_len_at]), 7 * 5);
        more[values_len_at] = 7 * 5 + 1;
        fix_checksum(&mut more);
        assert!(matches!(load(more.as_slice()), Err(MapError::Corrupt(_))));
    }

    fn fix_checksum(b: &mut [u8]) {
        let sum = fnv1a64(&[&b[0..56], &b[HEADER_LEN..]]);
        b[56..64].copy_from_slice(&sum.to_le_bytes());
    }

    #[test]
    fn geo_origin_round_trips_and_old_entry_points_ignore_it() {
        let file = MapFile {
            map: small_map(),
            metadata: MapMetadata {
                name: "ipin".into(),
                ..MapMetadata::default()
            },
            geo_origin: Some(GeoOrigin::new(49.461_316_433_032, 11.110_964_442_58).unwrap()),
            phones: BTreeMap::new(),
            survey_repeatability: None,
        };
        let mut bytes = Vec::new();
        file.save(&mut bytes).unwrap();
        assert_eq!(
            u32::from_le_bytes(bytes[8..12].try_into().unwrap()),
            FORMAT_VERSION
        );
        let back = MapFile::load(bytes.as_slice()).unwrap();
        assert_eq!(back, file);
        // Bit-exact: the frame origin must not move through a save.
        let g = back.geo_origin.unwrap();
        assert_eq!(g.lat_deg.to_bits(), 49.461_316_433_032f64.to_bits());
        let (map, meta) = load_with_metadata(bytes.as_slice()).unwrap();
        assert_eq!((map, meta), (file.map.clone(), file.metadata.clone()));
        // The metadata-only writer stores no origin.
        let mut plain = Vec::new();
        save_with_metadata(&file.map, &file.metadata, &mut plain).unwrap();
        assert_eq!(MapFile::load(plain.as_slice()).unwrap().geo_origin, None);
    }

    #[test]
    fn geo_origins_out_of_range_are_refused_on_save_and_on_load() {
        assert!(matches!(
            GeoOrigin::new(90.5, 0.0),
            Err(MapError::InvalidInput(_))
        ));
        assert!(matches!(
            GeoOrigin::new(0.0, f64::NAN),
            Err(MapError::InvalidInput(_))
        ));
        let mut file = MapFile::new(small_map());
        file.geo_origin = Some(GeoOrigin {
            lat_deg: 0.0,
            lon_deg: 181.0,
        });
        assert!(matches!(
            file.save(&mut Vec::new()),
            Err(MapError::InvalidInput(_))
        ));
        // A stored latitude of 100 degrees, with a valid checksum.
        file.geo_origin = Some(GeoOrigin::new(10.0, 20.0).unwrap());
        let mut bytes = Vec::new();
        file.save(&mut bytes).unwrap();
        // Empty metadata: 4 bytes (three empty strings, created None), then the origin.
        let geo_at = HEADER_LEN + 4;
        assert_eq!(bytes[geo_at], 1, "Some tag");
        assert_eq!(&bytes[geo_at + 1..geo_at + 9], &10.0f64.to_le_bytes());
        bytes[geo_at + 1..geo_at + 9].copy_from_slice(&100.0f64.to_le_bytes());
        fix_checksum(&mut bytes);
        assert!(matches!(
            MapFile::load(bytes.as_slice()),
            Err(MapError::Corrupt(_))
        ));
    }

    /// `tests/data/v1-small.magmap` was written by the format version 1 writer (before
    /// the geodetic origin existed) from `small_map()` and the metadata below.
    const V1_FILE: &[u8] = include_bytes!("../tests/data/v1-small.magmap");

    #[test]
    fn version_1_files_are_still_read_and_checked() {
        assert_eq!(u32::from_le_bytes(V1_FILE[8..12].try_into().unwrap()), 1);
        let file = MapFile::load(V1_FILE).unwrap();
        assert_eq!(file.map, small_map());
        assert_eq!(
            file.metadata,
            MapMetadata {
                name: "v1".into(),
                description: "written by format version 1".into(),
                source: "mag-map 0.1 file.rs".into(),
                created_unix_s: Some(1_700_000_000),
            }
        );
        assert_eq!(file.geo_origin, None);
        assert_eq!(load(V1_FILE).unwrap(), small_map());

        // The checks apply to version 1 files as well.
        let mut flipped = V1_FILE.to_vec();
        let last = flipped.len() - 1;
        flipped[last] ^= 0x01;
        assert!(matches!(
            load(flipped.as_slice()),
            Err(MapError::ChecksumMismatch { .. })
        ));
        assert!(matches!(
            load(&V1_FILE[..V1_FILE.len() - 3]),
            Err(MapError::Truncated)
        ));
        let mut trailing = V1_FILE.to_vec();
        trailing.push(0);
        assert!(matches!(
            load(trailing.as_slice()),
            Err(MapError::Corrupt(_))
        ));

        // One byte each: origin None, no phones, repeatability None.
        resaves_as_current(&file, V1_FILE, 3);
    }

    /// `file`, read from `old` (a file of an older version), saved again: a current file
    /// `extra` bytes longer (the fields that version lacks, each empty) with the same
    /// content; and the current payload under `old`'s version header is corrupt, not
    /// misread.
    fn resaves_as_current(file: &MapFile, old: &[u8], extra: usize) {
        let mut bytes = Vec::new();
        file.save(&mut bytes).unwrap();
        assert_eq!(
            u32::from_le_bytes(bytes[8..12].try_into().unwrap()),
            FORMAT_VERSION
        );
        assert_eq!(bytes.len(), old.len() + extra);
        assert_eq!(&MapFile::load(bytes.as_slice()).unwrap(), file);
        let mut relabelled = bytes;
        relabelled[8..12].copy_from_slice(&old[8..12]);
        fix_checksum(&mut relabelled);
        assert!(matches!(
            load(relabelled.as_slice()),
            Err(MapError::Corrupt(_))
        ));
    }

    /// `tests/data/v2-ipin.magmap` was written by the format version 2 writer (`magloc
    /// map build --resolution 1.0` of session 20 on `fixtures/real/ipin2023-floor0`): a
    /// geodetic origin, no phones.
    const V2_FILE: &[u8] = include_bytes!("../tests/data/v2-ipin.magmap");

    #[test]
    fn version_2_files_are_still_read_with_no_phones() {
        assert_eq!(u32::from_le_bytes(V2_FILE[8..12].try_into().unwrap()), 2);
        let file = MapFile::load(V2_FILE).unwrap();
        assert_eq!((file.map.width(), file.map.height()), (17, 18));
        assert_eq!(file.metadata.name, "v2-ipin");
        let g = file.geo_origin.unwrap();
        assert!((g.lat_deg - 49.461_316_433).abs() < 1e-9, "{g:?}");
        assert!(file.phones.is_empty());
        // No phones, repeatability None.
        resaves_as_current(&file, V2_FILE, 2);
    }

    /// `tests/data/v3-ipin.magmap` was written by the format version 3 writer (`magloc
    /// map build --resolution 1.0` of session 24 on `fixtures/real/ipin2023-floor0`): a
    /// geodetic origin, no phones, no survey repeatability.
    const V3_FILE: &[u8] = include_bytes!("../tests/data/v3-ipin.magmap");

    #[test]
    fn version_3_files_are_still_read_with_no_repeatability() {
        assert_eq!(u32::from_le_bytes(V3_FILE[8..12].try_into().unwrap()), 3);
        let file = MapFile::load(V3_FILE).unwrap();
        assert_eq!((file.map.width(), file.map.height()), (17, 18));
        assert_eq!(file.metadata.name, "v3-ipin");
        assert!(file.geo_origin.is_some());
        assert_eq!(file.survey_repeatability, None);
        // Repeatability None.
        resaves_as_current(&file, V3_FILE, 1);
    }

    #[test]
    fn survey_repeatability_round_trips_and_is_checked() {
        let mut file = MapFile::new(small_map());
        file.survey_repeatability = Some(0.917);
        let mut bytes = Vec::new();
        file.save(&mut bytes).unwrap();
        assert_eq!(MapFile::load(bytes.as_slice()).unwrap(), file);
        // Refused on save: not a correlation.
        for bad in [1.5, -1.01, f64::NAN] {
            let mut f = file.clone();
            f.survey_repeatability = Some(bad);
            assert!(
                matches!(f.save(&mut Vec::new()), Err(MapError::InvalidInput(_))),
                "{bad}"
            );
        }
        // And on load, with a valid checksum: 0.917 stored as 1.917.
        assert_corrupt_when_stored_as(bytes, 0.917, 1.917);
    }

    /// `bytes` (a saved file holding the `f64` `good`) with `good` replaced by `bad` and
    /// the checksum fixed: loading finds it corrupt.
    fn assert_corrupt_when_stored_as(mut bytes: Vec<u8>, good: f64, bad: f64) {
        let at = bytes
            .windows(8)
            .position(|w| w == good.to_le_bytes())
            .unwrap();
        bytes[at..at + 8].copy_from_slice(&bad.to_le_bytes());
        fix_checksum(&mut bytes);
        assert!(matches!(
            MapFile::load(bytes.as_slice()),
            Err(MapError::Corrupt(_))
        ));
    }

    #[test]
    fn phone_calibrations_round_trip_and_are_checked() {
        let mut file = MapFile::new(small_map());
        file.phones.insert(
            "SM-G930F".into(),
            PhoneCalibration {
                step_k: Some(0.48),
                step_sigma_factors: Some([0.87, 1.0]),
            },
        );
        file.phones
            .insert("midrange-1".into(), PhoneCalibration::default());
        let mut bytes = Vec::new();
        file.save(&mut bytes).unwrap();
        let back = MapFile::load(bytes.as_slice()).unwrap();
        assert_eq!(back, file);
        assert_eq!(
            back.phones["SM-G930F"].step_sigma_factors.unwrap()[0].to_bits(),
            0.87f64.to_bits()
        );
        // Refused on save: a factor that is not finite and positive.
        for bad in [0.0, -1.0, f64::NAN, f64::INFINITY] {
            let mut f = file.clone();
            f.phones.get_mut("SM-G930F").unwrap().step_sigma_factors = Some([1.0, bad]);
            assert!(
                matches!(f.save(&mut Vec::new()), Err(MapError::InvalidInput(_))),
                "{bad}"
            );
        }
        // And on load, with a valid checksum: the step K 0.48 stored as -0.48.
        assert_corrupt_when_stored_as(bytes, 0.48, -0.48);
    }

    #[test]
    fn checksum_sees_every_single_byte_change() {
        let data = [1u8, 2, 3, 4, 5, 6, 7, 8];
        let h = fnv1a64(&[&data]);
        for k in 0..data.len() {
            for bit in 0..8 {
                let mut d = data;
                d[k] ^= 1 << bit;
                assert_ne!(fnv1a64(&[&d]), h);
            }
        }
    }
}

//! Synthetic fields, maps, walks and sequences shared by the tests, the bench and the
//! figures.
#![allow(dead_code)]

use mag_map::MagMap;
use mm_gn::{Sequence, SequenceConfig};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

/// Mean feature of the synthetic building, µT (a mid-latitude `[m_h, m_v]`).
pub const BASE_UT: [f64; 2] = [25.0, -43.0];

/// Side of the square synthetic map, metres.
pub const MAP_SIZE_M: f64 = 40.0;

#[derive(Debug, Clone, Copy)]
struct Bump {
    x: f64,
    y: f64,
    inv_two_s2: f64,
    reach2: f64,
    amp_ut: [f64; 2],
}

/// A smooth random field: `BASE_UT` plus Gaussian bumps of 0.4-3 m width (steel columns,
/// radiators, wiring), giving a few µT of variation over 1 m.
#[derive(Debug, Clone)]
pub struct Field {
    bumps: Vec<Bump>,
}

impl Field {
    pub fn random(seed: u64) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let margin = 8.0;
        let area = (MAP_SIZE_M + 2.0 * margin).powi(2);
        let count = (area * 0.25) as usize;
        let amp = Normal::new(0.0, 1.0).unwrap();
        let bumps = (0..count)
            .map(|_| {
                // Log-uniform width 0.4..3 m; amplitude grows with width so that the
                // gradients of all scales are comparable (a few µT/m).
                let s: f64 = (0.4f64.ln() + rng.random::<f64>() * (3.0f64 / 0.4).ln()).exp();
                let a = 2.5 + 2.5 * s;
                Bump {
                    x: rng.random_range(-margin..MAP_SIZE_M + margin),
                    y: rng.random_range(-margin..MAP_SIZE_M + margin),
                    inv_two_s2: 1.0 / (2.0 * s * s),
                    reach2: (4.0 * s) * (4.0 * s),
                    amp_ut: [a * amp.sample(&mut rng), a * amp.sample(&mut rng)],
                }
            })
            .collect();
        Self { bumps }
    }

    /// `[m_h, m_v]` at `(x, y)`, µT.
    pub fn eval(&self, x: f64, y: f64) -> [f64; 2] {
        let mut m = BASE_UT;
        for b in &self.bumps {
            let d2 = (x - b.x).powi(2) + (y - b.y).powi(2);
            if d2 < b.reach2 {
                let e = (-d2 * b.inv_two_s2).exp();
                m[0] += b.amp_ut[0] * e;
                m[1] += b.amp_ut[1] * e;
            }
        }
        m
    }

    /// The field on a `MAP_SIZE_M` square map at `res_m`.
    pub fn map(&self, res_m: f64) -> MagMap {
        let n = (MAP_SIZE_M / res_m).round() as usize + 1;
        MagMap::from_fn(0.0, 0.0, res_m, n, n, |x, y| {
            let m = self.eval(x, y);
            [m[0] as f32, m[1] as f32]
        })
        .unwrap()
    }
}

/// Coarse-to-fine levels of `map` (level 0 = `map`), from `mag_map::MapPyramid`.
pub fn pyramid(map: &MagMap, levels: usize) -> Vec<MagMap> {
    mag_map::MapPyramid::build(map, levels).levels
}

/// A walking-like track: `length_m` of smooth curve with occasional turns, one sample
/// every `ds_m`, starting inside `[lo, hi]²`. Returns true positions.
pub fn walk(rng: &mut ChaCha8Rng, length_m: f64, ds_m: f64, lo: f64, hi: f64) -> Vec<[f64; 2]> {
    let mut p = [rng.random_range(lo..hi), rng.random_range(lo..hi)];
    let mut heading = rng.random_range(-std::f64::consts::PI..std::f64::consts::PI);
    let mut curvature = 0.0f64; // rad/m
    let mut turn_left_m = 0.0f64;
    let mut turn_rate = 0.0f64;
    let n = (length_m / ds_m).ceil() as usize + 1;
    let mut out = Vec::with_capacity(n);
    out.push(p);
    let wander = Normal::new(0.0, 0.6).unwrap();
    for _ in 1..n {
        if turn_left_m <= 0.0 && rng.random::<f64>() < 0.12 * ds_m {
            // A corridor corner or a doorway: about 90° over about 1 m.
            turn_left_m = rng.random_range(0.6..1.4);
            let angle = rng.random_range(0.8..1.8) * if rng.random::<bool>() { 1.0 } else { -1.0 };
            turn_rate = angle / turn_left_m;
        }
        curvature += -curvature * ds_m + wander.sample(rng) * ds_m.sqrt() * 0.5;
        let rate = if turn_left_m > 0.0 {
            turn_left_m -= ds_m;
            turn_rate
        } else {
            curvature
        };
        heading += rate * ds_m;
        p = [p[0] + ds_m * heading.cos(), p[1] + ds_m * heading.sin()];
        out.push(p);
    }
    out
}

/// Rotate `p` about `c` by `phi`.
pub fn rotate_about(p: [f64; 2], c: [f64; 2], phi: f64) -> [f64; 2] {
    let (s, co) = phi.sin_cos();
    let rx = p[0] - c[0];
    let ry = p[1] - c[1];
    [c[0] + co * rx - s * ry, c[1] + s * rx + co * ry]
}

/// A test case: the INS placement of a walked sequence and the transform that maps it
/// onto the truth (`true = R(phi) (ins - centre) + centre + shift`).
#[derive(Debug, Clone)]
pub struct Case {
    pub sequence: Sequence,
    pub shift_m: [f64; 2],
    pub phi_rad: f64,
    pub centre_m: [f64; 2],
}

impl Case {
    /// True map position of an INS point.
    pub fn truth(&self, ins: [f64; 2]) -> [f64; 2] {
        let r = rotate_about(ins, self.centre_m, self.phi_rad);
        [r[0] + self.shift_m[0], r[1] + self.shift_m[1]]
    }
}

/// Where the measured features of a case come from.
#[derive(Debug, Clone, Copy)]
pub enum Source {
    /// The field along the true track.
    Field,
    /// The field along the true track moved by this offset (another part of the map).
    Elsewhere([f64; 2]),
    /// White noise of this standard deviation (µT) about `BASE_UT`, no field at all.
    Noise(f64),
}

/// Walk 7 m on `field`, measure with `noise_ut` white noise plus `bias_ut`, and place
/// the track as an INS would: displaced by `-shift` and turned by `-phi` about its newest
/// point. `source` chooses where the features come from.
pub fn make_case(
    rng: &mut ChaCha8Rng,
    field: &Field,
    max_shift_m: f64,
    max_phi_deg: f64,
    noise_ut: f64,
    bias_ut: [f64; 2],
    source: Source,
) -> Case {
    let lo = 10.0;
    let hi = MAP_SIZE_M - 10.0;
    let track = walk(rng, 7.25, 0.025, lo, hi);
    let noise = Normal::new(0.0, noise_ut.max(1e-12)).unwrap();
    let shift_m = [
        rng.random_range(-max_shift_m..=max_shift_m),
        rng.random_range(-max_shift_m..=max_shift_m),
    ];
    let phi_rad = rng.random_range(-max_phi_deg..=max_phi_deg).to_radians();
    let q = *track.last().unwrap();
    let centre_m = [q[0] - shift_m[0], q[1] - shift_m[1]];
    let mut sequence = Sequence::new(sequence_config()).unwrap();
    for (k, p) in track.iter().enumerate() {
        let m = match source {
            Source::Field => field.eval(p[0], p[1]),
            Source::Elsewhere(o) => field.eval(p[0] + o[0], p[1] + o[1]),
            Source::Noise(std_ut) => {
                let n = Normal::new(0.0, std_ut).unwrap();
                [BASE_UT[0] + n.sample(rng), BASE_UT[1] + n.sample(rng)]
            }
        };
        let feat = [
            m[0] + bias_ut[0] + noise.sample(rng),
            m[1] + bias_ut[1] + noise.sample(rng),
        ];
        // INS = R(-phi)(true - q) + q - shift.
        let r = rotate_about(*p, q, -phi_rad);
        let ins = [r[0] - shift_m[0], r[1] - shift_m[1]];
        sequence.push(k as f64 * 0.02, ins, feat).unwrap();
    }
    Case {
        sequence,
        shift_m,
        phi_rad,
        centre_m,
    }
}

/// The sequence settings of every generated case: the defaults, or the JSON overrides
/// in `MM_GN_SEQ` (e.g. `{"feature_filter":"interpolate"}`, for the figures).
pub fn sequence_config() -> SequenceConfig {
    match std::env::var("MM_GN_SEQ") {
        Ok(json) => serde_json::from_str(&json).expect("MM_GN_SEQ: a SequenceConfig in JSON"),
        Err(_) => SequenceConfig::default(),
    }
}

/// Number of cases for a statistical test: `base`, scaled by `MM_GN_CASES_SCALE`.
pub fn cases(base: usize) -> usize {
    let scale: f64 = std::env::var("MM_GN_CASES_SCALE")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(1.0);
    ((base as f64 * scale).round() as usize).max(1)
}

pub fn rng(seed: u64) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(seed)
}

/// `map` with only the nodes within `half_width_m` of the line `y = y_m` covered: a
/// corridor, as a real survey leaves it.
pub fn corridor_map(map: &MagMap, y_m: f64, half_width_m: f64) -> MagMap {
    let mut out = map.clone();
    for j in 0..map.height() {
        for i in 0..map.width() {
            let (_, y) = map.node_position(i, j);
            if (y - y_m).abs() > half_width_m {
                let (v, _) = map.node(i, j).unwrap();
                out.set_node(i, j, v, mag_map::SUPPORT_UNCOVERED);
            }
        }
    }
    out
}

/// A 7.25 m walk along a corridor at `y_m` (lateral wobble of ±0.3 m), placed as an INS
/// would (see [`make_case`]).
pub fn make_corridor_case(
    rng: &mut ChaCha8Rng,
    field: &Field,
    y_m: f64,
    max_shift_m: f64,
    max_phi_deg: f64,
    noise_ut: f64,
) -> Case {
    let x0 = rng.random_range(8.0..MAP_SIZE_M - 16.0);
    let dir = if rng.random::<bool>() { 1.0 } else { -1.0 };
    let x0 = if dir > 0.0 { x0 } else { x0 + 7.25 };
    let phase = rng.random_range(0.0..std::f64::consts::TAU);
    let wobble = rng.random_range(0.0..0.3);
    let n = (7.25f64 / 0.025).ceil() as usize + 1;
    // Parameterised by x; the step along the path is close enough to 2.5 cm.
    let track: Vec<[f64; 2]> = (0..n)
        .map(|k| {
            let s = k as f64 * 0.025;
            [x0 + dir * s, y_m + wobble * (0.9 * s + phase).sin()]
        })
        .collect();
    let noise = Normal::new(0.0, noise_ut.max(1e-12)).unwrap();
    let shift_m = [
        rng.random_range(-max_shift_m..=max_shift_m),
        rng.random_range(-max_shift_m..=max_shift_m),
    ];
    let phi_rad = rng.random_range(-max_phi_deg..=max_phi_deg).to_radians();
    let q = *track.last().unwrap();
    let centre_m = [q[0] - shift_m[0], q[1] - shift_m[1]];
    let mut sequence = Sequence::new(sequence_config()).unwrap();
    for (k, p) in track.iter().enumerate() {
        let m = field.eval(p[0], p[1]);
        let feat = [m[0] + noise.sample(rng), m[1] + noise.sample(rng)];
        let r = rotate_about(*p, q, -phi_rad);
        sequence
            .push(
                k as f64 * 0.02,
                [r[0] - shift_m[0], r[1] - shift_m[1]],
                feat,
            )
            .unwrap();
    }
    Case {
        sequence,
        shift_m,
        phi_rad,
        centre_m,
    }
}

//! A smooth random synthetic field and its map, shared by the tests and the benches.
#![allow(dead_code)]

use mag_map::MagMap;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// A mid-latitude `[m_h, m_v]` plus Gaussian bumps 0.5-2.5 m wide (a few µT/m).
#[derive(Debug, Clone)]
pub struct Field {
    bumps: Vec<([f64; 2], f64, [f64; 2])>,
}

impl Field {
    /// Bumps over a `size_m` square (plus a margin).
    pub fn random(seed: u64, size_m: f64) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let count = ((size_m + 10.0).powi(2) * 0.25) as usize;
        let bumps = (0..count)
            .map(|_| {
                let w: f64 = rng.random_range(0.5..2.5);
                let a = 2.0 + 2.0 * w;
                (
                    [
                        rng.random_range(-5.0..size_m + 5.0),
                        rng.random_range(-5.0..size_m + 5.0),
                    ],
                    1.0 / (2.0 * w * w),
                    [
                        a * rng.random_range(-1.0..1.0),
                        a * rng.random_range(-1.0..1.0),
                    ],
                )
            })
            .collect();
        Self { bumps }
    }

    /// `[m_h, m_v]` at `(x, y)`, µT.
    pub fn eval(&self, x: f64, y: f64) -> [f64; 2] {
        let mut m = [25.0, -43.0];
        for (c, k, a) in &self.bumps {
            let d2 = (x - c[0]).powi(2) + (y - c[1]).powi(2);
            if d2 * k < 12.0 {
                let e = (-d2 * k).exp();
                m[0] += a[0] * e;
                m[1] += a[1] * e;
            }
        }
        m
    }

    /// The field on a `size_m` square map at `res_m`.
    pub fn map(&self, size_m: f64, res_m: f64) -> MagMap {
        let n = (size_m / res_m).round() as usize + 1;
        MagMap::from_fn(0.0, 0.0, res_m, n, n, |x, y| {
            let m = self.eval(x, y);
            [m[0] as f32, m[1] as f32]
        })
        .unwrap()
    }
}

/// Seeded generator.
pub fn rng(seed: u64) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(seed)
}

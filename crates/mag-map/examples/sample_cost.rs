//! Load-independent cost of `MagMap::sample`: run under an instruction counter, e.g.
//!
//! ```text
//! cargo build --release -p mag-map --example sample_cost
//! valgrind --tool=cachegrind --cache-sim=yes target/release/examples/sample_cost 0
//! valgrind --tool=cachegrind --cache-sim=yes target/release/examples/sample_cost 10
//! ```
//!
//! The difference of the two totals divided by `10 * 131072` is the cost per sample
//! (same map and points as `benches/sample.rs`, random covered points).

use std::hint::black_box;

use mag_map::MagMap;

const N_POINTS: usize = 1 << 17;

fn field(x: f64, y: f64) -> [f32; 2] {
    [
        (20.0 + 3.0 * (0.7 * x).sin() + 2.0 * (0.45 * y).cos()) as f32,
        (-40.0 + 2.5 * (0.3 * x + 0.8 * y).sin()) as f32,
    ]
}

#[inline(never)]
fn pass(map: &MagMap, points: &[(f64, f64)]) -> f32 {
    let mut acc = 0.0f32;
    for &(x, y) in points {
        if let Some(s) = map.sample(black_box(x), black_box(y)) {
            acc += s.value[0] + s.grad[1][1];
        }
    }
    acc
}

fn main() {
    let passes: usize = std::env::args()
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or(10);
    let map = match MagMap::from_fn(0.0, 0.0, 0.1, 1000, 1000, field) {
        Ok(m) => m,
        Err(e) => {
            eprintln!("{e}");
            std::process::exit(1);
        }
    };
    // xorshift points in [0, 99.9) x [0, 99.9)
    let mut state = 0x2545_f491_4f6c_dd1du64;
    let mut next = move || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        (state >> 11) as f64 / (1u64 << 53) as f64 * 99.9
    };
    let points: Vec<(f64, f64)> = (0..N_POINTS).map(|_| (next(), next())).collect();
    let mut total = 0.0f32;
    for _ in 0..passes {
        total += pass(&map, &points);
    }
    println!("{passes} passes x {N_POINTS} samples, checksum {total}");
}

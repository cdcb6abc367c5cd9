//! Field statistics of the re-seeded buildings (session 19, branch bldg19): for field
//! seeds FROM..=TO (default 0..=10), `sim::field_stats` at phone height 1.2 m on a 0.25 m
//! grid and 200 lines, as `cargo xtask fixtures` computes it for `building.json`, against
//! the bands of docs/synthetic-buildings.md (|B| std 8-10 / 5-6 / 3-4 µT, m_h and m_v
//! within 10 % of the band, correlation lengths 0.5-2 m).
//!
//! `cargo run --release -p sim --example reseeded_stats [FROM TO]`

use sim::building::{field_stats, Building};

fn main() {
    let args: Vec<u64> = std::env::args()
        .skip(1)
        .map(|a| a.parse().expect("field seeds are integers"))
        .collect();
    let (from, to) = match args.as_slice() {
        [a, b] => (*a, *b),
        _ => (0, 10),
    };
    let bands = [("A", 8.0, 10.0), ("B", 5.0, 6.0), ("C", 3.0, 4.0)];
    println!("| building | field seed | std |B| / m_h / m_v µT | corr length |B| / m_h / m_v m | grad RMS |B| µT/m | max |anomaly| µT | in band |");
    println!("|---|---|---|---|---|---|---|");
    for (name, lo, hi) in bands {
        for fs in from..=to {
            let b = Building::all_with_field_seed(fs)
                .into_iter()
                .find(|b| b.name == name)
                .expect("building");
            let s = field_stats(&b, 1.2, 0.25, 200, 99);
            let mut out = Vec::new();
            if !(lo..=hi).contains(&s.std_ut[0]) {
                out.push("|B| std");
            }
            if !(1..3).all(|k| (0.9 * lo..=1.1 * hi).contains(&s.std_ut[k])) {
                out.push("m_h/m_v std");
            }
            if !s.corr_length_m.iter().all(|c| (0.5..=2.0).contains(c)) {
                out.push("corr length");
            }
            println!(
                "| {name} | {fs} | {:.2} / {:.2} / {:.2} | {:.2} / {:.2} / {:.2} | {:.1} | {:.1} | {} |",
                s.std_ut[0],
                s.std_ut[1],
                s.std_ut[2],
                s.corr_length_m[0],
                s.corr_length_m[1],
                s.corr_length_m[2],
                s.grad_rms_ut_m[0],
                s.max_anomaly_ut,
                if out.is_empty() {
                    "yes".to_string()
                } else {
                    format!("no: {}", out.join(", "))
                }
            );
        }
    }
}

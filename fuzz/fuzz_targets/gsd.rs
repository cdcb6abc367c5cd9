//! Fuzz target: the gsd reader on arbitrary bytes must return records or an error,
//! never panic, and keep its report consistent (the check is in `reader.rs`).
#![no_main]

use libfuzzer_sys::fuzz_target;
use sensor_log::Format;

#[path = "reader.rs"]
mod reader;

fuzz_target!(|data: &[u8]| reader::check(data, Format::Gsd));

//! `cargo fuzz run sketch_strokes_json`: the body is [`harness::sketch_strokes_json`], shared with the replay.
#![no_main]

#[allow(dead_code)]
#[path = "../harness.rs"]
mod harness;

libfuzzer_sys::fuzz_target!(|data: &[u8]| harness::sketch_strokes_json(data));

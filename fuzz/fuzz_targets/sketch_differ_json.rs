//! `cargo fuzz run sketch_differ_json`: the body is [`harness::sketch_differ_json`], shared with the replay.
#![no_main]

#[allow(dead_code)]
#[path = "../harness.rs"]
mod harness;

libfuzzer_sys::fuzz_target!(|data: &[u8]| harness::sketch_differ_json(data));

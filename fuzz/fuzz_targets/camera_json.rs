//! `cargo fuzz run camera_json`: the body is [`harness::camera_json`], shared with the replay.
#![no_main]

#[allow(dead_code)]
#[path = "../harness.rs"]
mod harness;

libfuzzer_sys::fuzz_target!(|data: &[u8]| harness::camera_json(data));

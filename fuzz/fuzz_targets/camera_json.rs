//! `cargo fuzz run camera_json`: its body is [`harness::camera_json`], which the regression replay shares.
#![no_main]

#[allow(dead_code)]
#[path = "../harness.rs"]
mod harness;

libfuzzer_sys::fuzz_target!(|data: &[u8]| harness::camera_json(data));

//! `cargo fuzz run hpm`: the body is [`harness::hpm`], shared with the replay.
#![no_main]

#[allow(dead_code)]
#[path = "../harness.rs"]
mod harness;

libfuzzer_sys::fuzz_target!(|data: &[u8]| harness::hpm(data));

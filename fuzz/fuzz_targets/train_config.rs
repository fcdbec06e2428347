//! `cargo fuzz run train_config`: the body is [`harness::train_config`], shared with the replay.
#![no_main]

#[allow(dead_code)]
#[path = "../harness.rs"]
mod harness;

libfuzzer_sys::fuzz_target!(|data: &[u8]| harness::train_config(data));

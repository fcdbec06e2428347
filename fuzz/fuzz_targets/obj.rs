//! `cargo fuzz run obj`: the body is [`harness::obj`], shared with the replay.
#![no_main]

#[allow(dead_code)]
#[path = "../harness.rs"]
mod harness;

libfuzzer_sys::fuzz_target!(|data: &[u8]| harness::obj(data));

//! `cargo fuzz run hpm`: its body is [`harness::hpm`], which the regression replay shares.
#![no_main]

#[allow(dead_code)]
#[path = "../harness.rs"]
mod harness;

libfuzzer_sys::fuzz_target!(|data: &[u8]| harness::hpm(data));

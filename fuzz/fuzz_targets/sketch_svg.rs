//! `cargo fuzz run sketch_svg`: its body is [`harness::sketch_svg`], which the regression replay shares.
#![no_main]

#[allow(dead_code)]
#[path = "../harness.rs"]
mod harness;

libfuzzer_sys::fuzz_target!(|data: &[u8]| harness::sketch_svg(data));

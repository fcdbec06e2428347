//! `cargo fuzz run sketch_raster`: the body is [`harness::sketch_raster`], shared with the replay.
#![no_main]

#[allow(dead_code)]
#[path = "../harness.rs"]
mod harness;

libfuzzer_sys::fuzz_target!(|data: &[u8]| harness::sketch_raster(data));

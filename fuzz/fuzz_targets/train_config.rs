//! `cargo fuzz run train_config`: its body is [`harness::train_config`], which the regression replay shares.
#![no_main]

#[allow(dead_code)]
#[path = "../harness.rs"]
mod harness;

libfuzzer_sys::fuzz_target!(|data: &[u8]| harness::train_config(data));

//! The library's and the binary's integration tests, one module per area, in one test
//! binary: every test binary links libtorch, and one link instead of eleven cuts a clean
//! `cargo test --release --no-run` of these tests from ~102 s to ~71–87 s (test crates'
//! build time 60–66 s → 18–23 s; measured on the 2-core dev machine under load). The
//! service's tests are one binary of their own, `tests/service/` (they start the server).
//!
//! Run one area with a filter: `cargo test --release --test integration learning::`.

#[path = "../common/mod.rs"]
mod common;
#[path = "../common/hostile.rs"]
mod hostile;
#[path = "../common/raster.rs"]
mod pictures;

mod budgets;
mod camera_io;
mod cli;
mod contours;
mod examples;
mod fitting;
mod fuzz_regressions;
mod learning;
mod matching;
mod mesh_io;
mod placement;
mod raster;
mod regularize;
mod resample;
mod sketch_io;
mod torch;
mod training_budget;

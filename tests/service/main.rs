//! The service's black-box tests: the real server binary started on a free loopback port
//! and driven over HTTP (and, in `studio_browser`, through a real browser). One test binary
//! with a module per suite, as the library's tests are in `tests/integration/`: each test
//! binary links libtorch, so fifteen of them cost fifteen links.
//!
//! `cargo test --release --test service` runs them on SQLite; `scripts/test.sh` runs them
//! once more on PostgreSQL (`--skip scale_out::`: that suite starts its own cluster).

mod common;
#[path = "../common/hostile.rs"]
mod hostile;
#[path = "../common/raster.rs"]
mod raster;

mod api;
mod budgets;
mod camera_fits;
mod concurrency;
mod contract;
mod hostile_input;
mod http_hardening;
mod integrator;
mod isolation;
mod model_hardening;
mod recovery;
mod runtime;
mod scale_out;
mod studio;
mod studio_browser;

//! Calibrates `learning::cost` (the training cost estimate the service budgets jobs with):
//! trains spot (512², the service tests' synthetic sketch) with configurations that stress
//! each driver — width, layers, iterations, smoothness and depth pairs, augmentation — on
//! one libtorch thread, and prints the measured wall time and peak memory growth (VmHWM,
//! reset through `/proc/self/clear_refs` before each run) beside the estimate. The
//! constants in `src/learning/cost.rs` come from its output on the development machine.
//!
//! `cargo run --release --example training_cost`

#[path = "../tests/service/common/mod.rs"]
mod service_common;

use std::time::Instant;

use human_perspective::api::{self, train_model};
use human_perspective::cancel::CancelFlag;
use human_perspective::geometry::surface::{Surface, SurfaceParams};
use human_perspective::io::camera::Camera;
use human_perspective::io::mesh::{MeshLimits, parse_obj};
use human_perspective::io::sketch::{SketchLimits, parse_sketch_sniffed};
use human_perspective::learning::pipeline::TrainConfig;

fn status_kib(field: &str) -> f64 {
    let status = std::fs::read_to_string("/proc/self/status").unwrap_or_default();
    status
        .lines()
        .find(|l| l.starts_with(field))
        .and_then(|l| l.split_whitespace().nth(1))
        .and_then(|kb| kb.parse::<f64>().ok())
        .unwrap_or(f64::NAN)
}

fn main() {
    let inputs = service_common::spot_inputs();
    let camera = Camera::from_json_str(&inputs.camera).unwrap();
    let surface = Surface::new(
        parse_obj(&inputs.obj, &MeshLimits::default()).unwrap(),
        SurfaceParams::default(),
    );
    let sketch = parse_sketch_sniffed(
        inputs.sketch.as_bytes(),
        &SketchLimits::default(),
        &CancelFlag::never(),
    )
    .and_then(|s| s.fit_to_image(camera.image, false))
    .unwrap();
    let configs = [
        (
            "default, no augmentation, 300 it",
            r#"{"initial": {"iterations": 300},
                "augmentation": {"enabled": false}}"#,
        ),
        (
            "width 512 x 4, 20 it",
            r#"{"mlp": {"width": 512, "hidden_layers": 4}, "initial": {"iterations": 20},
                "augmentation": {"enabled": false}}"#,
        ),
        (
            "width 1024 x 3, 5 it",
            r#"{"mlp": {"width": 1024, "hidden_layers": 3}, "initial": {"iterations": 5},
                "augmentation": {"enabled": false}}"#,
        ),
        (
            "width 64 x 12, 100 it",
            r#"{"mlp": {"width": 64, "hidden_layers": 12}, "initial": {"iterations": 100},
                "augmentation": {"enabled": false}}"#,
        ),
        (
            "smoothness 20 000 pairs, 40 it",
            r#"{"initial": {"iterations": 40, "smoothness_pairs": 20000},
                "augmentation": {"enabled": false}}"#,
        ),
        (
            "depth 100 000 pairs, 100 it",
            r#"{"initial": {"iterations": 100, "depth_pairs": 100000},
                "augmentation": {"enabled": false}}"#,
        ),
        (
            "default augmentation, 100 + 2 x 50 it",
            r#"{"initial": {"iterations": 100}, "augmentation": {"rounds": [
                {"range_deg": 5, "optim": {"iterations": 50}},
                {"range_deg": 10, "optim": {"iterations": 50}}]}}"#,
        ),
        ("the default configuration", "{}"),
    ];
    println!(
        "| configuration | samples | measured s | estimated s | ratio | measured peak MiB | estimated MiB |"
    );
    println!("| --- | --- | --- | --- | --- | --- | --- |");
    for (name, json) in configs {
        let mut config: TrainConfig = api::parse_train_config(json.as_bytes()).unwrap();
        config.threads = 1;
        let cost = api::training_cost(&surface, &camera, 1, false, &config).unwrap();
        // "5" resets the peak RSS to the current RSS (proc(5)).
        let _ = std::fs::write("/proc/self/clear_refs", "5");
        let before = status_kib("VmRSS:");
        let started = Instant::now();
        let views = [api::TrainingView { camera: &camera, sketch: &sketch, fit: None }];
        let trained = train_model(&inputs.obj, &surface, &views, &config, &mut |_| {
            std::ops::ControlFlow::Continue(())
        });
        let seconds = started.elapsed().as_secs_f64();
        let peak = (status_kib("VmHWM:") - before) / 1024.0;
        assert!(trained.is_ok(), "{name}: training failed");
        println!(
            "| {name} | {} | {seconds:.2} | {:.2} | {:.2} | {peak:.0} | {:.0} |",
            cost.training_samples,
            cost.seconds,
            cost.seconds / seconds,
            cost.peak_memory_bytes / (1024.0 * 1024.0)
        );
    }
}

//! Render time with a loaded model (SPEC §13: spot, one view, p50 ≤ 25 ms): analytic
//! contours of the view plus the deviation of every sample. Run:
//! `source scripts/env.sh && cargo bench --bench render`.
//! Training time is reported per run by `cargo run --release --example learning_report`.

use std::ops::ControlFlow;

// The integration tests' loaders of the real meshes.
#[path = "../tests/common/mod.rs"]
mod common;

use criterion::{Criterion, criterion_group, criterion_main};
use glam::DVec3;
use human_perspective::geometry::contours::extract_default_contours;
use human_perspective::learning::mlp::MlpConfig;
use human_perspective::learning::pipeline::{
    AugmentationConfig, TrainConfig, no_regularization, train_from_sketch,
};
use human_perspective::learning::train::OptimConfig;
use human_perspective::synth::{DeviationField, SynthParams, synthesize};

fn bench(c: &mut Criterion) {
    let surface = common::surface("spot");
    let camera = common::framed(&surface.mesh, common::SQUARE_1024, DVec3::new(0.6, 0.4, 1.0));
    let norm = surface.mesh.normalization;
    let contours = extract_default_contours(&surface, &camera).unwrap();
    let sketch = synthesize(
        &contours,
        &camera,
        &norm,
        &DeviationField::preset("mixed").expect("preset"),
        &SynthParams::default(),
        1,
    )
    .sketch;
    // Render time does not depend on how well the model is trained; the residual's fade
    // (issue 29, on by default) measures each sample's distance to the support, so the
    // model without it is measured too.
    let train = |mlp: MlpConfig| {
        let config = TrainConfig {
            mlp,
            initial: OptimConfig { iterations: 10, ..OptimConfig::default() },
            augmentation: AugmentationConfig { enabled: false, ..AugmentationConfig::default() },
            ..TrainConfig::default()
        };
        train_from_sketch(
            &surface,
            "bench",
            &camera,
            &sketch,
            &config,
            &no_regularization,
            &mut |_| ControlFlow::Continue(()),
        )
        .expect("training a benchmark model")
        .model
    };
    let view = camera.with_view_offset(20.0, 0.0, norm.center(), DVec3::Y);
    for (name, mlp) in [
        ("render/spot/1024", MlpConfig::default()),
        ("render/spot/1024/no-fade", MlpConfig::default().without_extrapolation()),
    ] {
        let model = train(mlp);
        c.bench_function(name, |b| {
            b.iter(|| {
                let contours = extract_default_contours(&surface, &view).unwrap();
                model.deviate(&contours, &view, &norm)
            })
        });
    }
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(50).measurement_time(std::time::Duration::from_secs(3));
    targets = bench
}
criterion_main!(benches);

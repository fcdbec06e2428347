//! Learning a deviation from a synthetic sketch with a known field (issue 4, in progress):
//! training moves the drawing toward the artist's in the training view and in novel views,
//! is deterministic for a seed, reports progress and can be cancelled.

mod common;

use std::ops::ControlFlow;

use common::*;
use glam::DVec3;
use human_perspective::geometry::contours::{ContourParams, Contours, extract_contours};
use human_perspective::geometry::metrics::chamfer;
use human_perspective::geometry::surface::Surface;
use human_perspective::io::camera::Camera;
use human_perspective::learning::model::{read_model, sha256_hex, write_model};
use human_perspective::learning::pipeline::{AugmentationConfig, AugmentationRound, PairInput, TrainConfig, TrainedModel, train_from_pairs, train_from_sketch};
use human_perspective::learning::train::{OptimConfig, TrainError};
use human_perspective::render::regularize::regularize_with_kept_ranges;
use human_perspective::synth::{DeviationField, SynthParams, synthesize};

fn setup() -> (Surface, Camera, DeviationField) {
    let surface = surface("spot");
    let camera = framed(&surface.mesh, SQUARE_1024, DVec3::new(0.6, 0.4, 1.0));
    (surface, camera, DeviationField::preset("height-scale").unwrap())
}

/// Short stages so CI stays quick: the full schedule is measured by the learning report.
fn quick() -> TrainConfig {
    TrainConfig {
        initial: OptimConfig { iterations: 300, ..OptimConfig::default() },
        augmentation: tiny_augmentation(2.0, 40),
        threads: 2,
        ..TrainConfig::default()
    }
}

fn tiny_augmentation(range_deg: f64, iterations: usize) -> AugmentationConfig {
    AugmentationConfig { enabled: true, rounds: vec![AugmentationRound { range_deg, step_deg: 1.0, optim: OptimConfig { iterations, ..OptimConfig::default() } }] }
}

fn train(surface: &Surface, camera: &Camera, field: &DeviationField, config: &TrainConfig) -> TrainedModel {
    let contours = extract_contours(surface, camera, &ContourParams::default());
    let synthetic = synthesize(&contours, camera, &surface.mesh.normalization, field, &SynthParams::default(), 101);
    train_from_sketch(surface, "test", camera, &synthetic.sketch, config, &regularize_with_kept_ranges, &mut |_| ControlFlow::Continue(())).unwrap()
}

/// chamfer(model's render, true-field render) / chamfer(analytic, true-field render).
fn ratio_to_truth(trained: &TrainedModel, surface: &Surface, camera: &Camera, field: &DeviationField) -> f64 {
    let norm = surface.mesh.normalization;
    let c: Contours = extract_contours(surface, camera, &ContourParams::default());
    let truth = field.drawing(&c, camera, &norm);
    let analytic = c.polylines();
    let render = trained.model.deviate(&c, camera, &norm);
    let (l, d) = (c.spacing_px, camera.diag_px());
    chamfer(&render, &truth, l, d).unwrap() / chamfer(&analytic, &truth, l, d).unwrap()
}

#[test]
fn training_carries_the_deviation_to_the_training_view_and_novel_views() {
    let (surface, camera, field) = setup();
    let trained = train(&surface, &camera, &field, &quick());
    let m = trained.metrics;
    println!("alignment ratio {:.3}, smoothness ratio {:.2}", m.alignment_ratio, m.smoothness_ratio);
    assert!(m.alignment_ratio < 0.6, "training view: chamfer to the sketch only fell to {:.3} of the analytic", m.alignment_ratio);
    assert!(m.smoothness_ratio < 1.5, "the deviated drawing is rougher than the analytic one ({:.2})", m.smoothness_ratio);
    for az in [-15.0, 15.0] {
        let view = camera.with_view_offset(az, 0.0, surface.mesh.normalization.center());
        let r = ratio_to_truth(&trained, &surface, &view, &field);
        println!("azimuth {az}: ratio to the true field {r:.3}");
        assert!(r < 0.6, "azimuth {az}: ratio {r:.3}");
    }
}

#[test]
fn training_is_deterministic_for_a_seed_and_cancellable() {
    let (surface, camera, field) = setup();
    let config = TrainConfig { initial: OptimConfig { iterations: 40, ..OptimConfig::default() }, augmentation: tiny_augmentation(1.0, 5), threads: 1, ..TrainConfig::default() };
    let contours = extract_contours(&surface, &camera, &ContourParams::default());
    let a = train(&surface, &camera, &field, &config).model.deviate(&contours, &camera, &surface.mesh.normalization);
    let b = train(&surface, &camera, &field, &config).model.deviate(&contours, &camera, &surface.mesh.normalization);
    assert_eq!(a, b, "same seed, same model");
    let other = TrainConfig { seed: 2, ..config.clone() };
    let c = train(&surface, &camera, &field, &other).model.deviate(&contours, &camera, &surface.mesh.normalization);
    assert_ne!(a, c, "another seed, another model");

    let synthetic = synthesize(&contours, &camera, &surface.mesh.normalization, &field, &SynthParams::default(), 101);
    let mut seen = Vec::new();
    let result = train_from_sketch(&surface, "test", &camera, &synthetic.sketch, &config, &regularize_with_kept_ranges, &mut |p| {
        seen.push((p.stage.to_string(), p.iteration, p.loss.total));
        if p.iteration == 5 { ControlFlow::Break(()) } else { ControlFlow::Continue(()) }
    });
    assert!(matches!(result, Err(TrainError::Cancelled)));
    assert_eq!(seen.iter().map(|s| s.1).collect::<Vec<_>>(), vec![1, 2, 3, 4, 5]);
    // Uncancelled, progress covers the initial stage and the augmentation round.
    let mut stages = Vec::new();
    train_from_sketch(&surface, "test", &camera, &synthetic.sketch, &config, &regularize_with_kept_ranges, &mut |p| {
        if p.iteration == p.iterations {
            stages.push(p.stage.to_string());
        }
        ControlFlow::Continue(())
    })
    .unwrap();
    assert_eq!(stages, ["initial", "augment-1"]);
    assert!(seen.iter().all(|s| s.0 == "initial" && s.2.is_finite()));
}

#[test]
fn a_trained_model_survives_its_file_with_metrics() {
    let (surface, camera, field) = setup();
    let config = TrainConfig { initial: OptimConfig { iterations: 30, ..OptimConfig::default() }, augmentation: AugmentationConfig { enabled: false, ..AugmentationConfig::default() }, ..TrainConfig::default() };
    let trained = train(&surface, &camera, &field, &config);
    let bytes = write_model(&trained.model, &trained.metadata, Some(b"o mesh")).unwrap();
    let file = read_model(&bytes).unwrap();
    assert_eq!(file.metadata.metrics["training_view"]["alignment_ratio"].as_f64(), Some(trained.metrics.alignment_ratio));
    assert_eq!(file.metadata.normalization, surface.mesh.normalization);
    assert_eq!(Camera::from_json(&file.metadata.training_camera).unwrap().matrix(), camera.matrix());
    let contours = extract_contours(&surface, &camera, &ContourParams::default());
    let n = surface.mesh.normalization;
    assert_eq!(file.model.deviate(&contours, &camera, &n), trained.model.deviate(&contours, &camera, &n));
    assert_eq!(sha256_hex(b"abc"), "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad");
}

/// Two views of one mesh train one model; metrics are reported for each pair.
#[test]
fn several_pairs_train_one_model() {
    let (surface, camera, field) = setup();
    let second = camera.with_view_offset(40.0, 0.0, surface.mesh.normalization.center());
    let sketch_of = |cam: &Camera| {
        let c = extract_contours(&surface, cam, &ContourParams::default());
        synthesize(&c, cam, &surface.mesh.normalization, &field, &SynthParams::default(), 101).sketch
    };
    let (a, b) = (sketch_of(&camera), sketch_of(&second));
    let inputs = [
        PairInput { surface: &surface, mesh_sha256: "m", camera: &camera, sketch: &a },
        PairInput { surface: &surface, mesh_sha256: "m", camera: &second, sketch: &b },
    ];
    let config = TrainConfig { augmentation: AugmentationConfig { enabled: false, ..AugmentationConfig::default() }, ..quick() };
    let trained = train_from_pairs(&inputs, &config, &regularize_with_kept_ranges, &mut |_| ControlFlow::Continue(())).unwrap();
    let pairs = trained.metadata.metrics["pairs"].as_array().unwrap();
    assert_eq!(pairs.len(), 2);
    for p in pairs {
        let ratio = p["alignment_ratio"].as_f64().unwrap();
        assert!(ratio < 0.7, "each pair's drawing moves toward its sketch ({ratio:.3})");
    }
}

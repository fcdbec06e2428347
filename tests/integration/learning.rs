//! Learning a deviation from a synthetic sketch with a known field (issue 4): training
//! meets the acceptance bounds in the training view, novel views and on another shape, is
//! deterministic for a seed, reports progress and can be cancelled.

use crate::common;

use std::ops::ControlFlow;

use common::*;
use glam::DVec3;
use human_perspective::cancel::CancelFlag;
use human_perspective::geometry::contours::{Contours, extract_default_contours};
use human_perspective::geometry::surface::Surface;
use human_perspective::io::camera::Camera;
use human_perspective::learning::camera_refinement::CameraFreedom;
use human_perspective::learning::mlp::{MlpConfig, ModelKind};
use human_perspective::learning::model_file::{read_model, sha256_hex, write_model};
use human_perspective::learning::pipeline::{
    AugmentationConfig, AugmentationRound, PairInput, TrainConfig, TrainedModel, train_from_pairs,
    train_from_sketch,
};
use human_perspective::learning::train::{OptimConfig, Progress, TrainError};
use human_perspective::render::regularize::{
    RegularizeParams, count_held_junctions, curves_only, find_junctions,
    regularize_with_kept_ranges, render_deviated,
};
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

/// One round of `iterations` on the views within `range_deg`, run whatever it measures.
fn tiny_augmentation(range_deg: f64, iterations: usize) -> AugmentationConfig {
    AugmentationConfig {
        enabled: true,
        rounds: vec![AugmentationRound {
            range_deg,
            step_deg: 1.0,
            optim: OptimConfig { iterations, ..OptimConfig::default() },
            ..AugmentationRound::default()
        }],
        skip_below_norm: 0.0,
    }
}

fn train(
    surface: &Surface,
    camera: &Camera,
    field: &DeviationField,
    config: &TrainConfig,
) -> TrainedModel {
    let contours = extract_default_contours(surface, camera).unwrap();
    let synthetic = synthesize(
        &contours,
        camera,
        &surface.mesh.normalization,
        field,
        &SynthParams::default(),
        101,
    );
    train_from_sketch(
        surface,
        "test",
        camera,
        &synthetic.sketch,
        config,
        &regularize_with_kept_ranges,
        &mut |_| ControlFlow::Continue(()),
    )
    .unwrap()
}

/// [`common::ratio_to_truth`] of `surface` seen by `camera`.
fn ratio_to_truth(
    trained: &TrainedModel,
    surface: &Surface,
    camera: &Camera,
    field: &DeviationField,
) -> f64 {
    let c: Contours = extract_default_contours(surface, camera).unwrap();
    common::ratio_to_truth(&trained.model, field, &c, camera, &surface.mesh.normalization).0
}

/// Spot drawn by the synthetic artist with `field` at the paper's deviation strength
/// (report seed 101), and a model trained on it with a shortened schedule (300 initial
/// iterations, one ±5° augmentation round; the full schedule is the report's).
fn acceptance_case(
    field: &str,
    kind: ModelKind,
) -> (Surface, Camera, DeviationField, TrainedModel) {
    acceptance_case_with(field, kind, tiny_augmentation(5.0, 60))
}

fn acceptance_case_with(
    field: &str,
    kind: ModelKind,
    augmentation: AugmentationConfig,
) -> (Surface, Camera, DeviationField, TrainedModel) {
    let spot = surface("spot");
    let camera = framed(&spot.mesh, SQUARE_1024, DVec3::new(0.6, 0.4, 1.0));
    let contours = extract_default_contours(&spot, &camera).unwrap();
    let field = DeviationField::preset(field).unwrap().calibrated(
        &contours,
        &camera,
        &spot.mesh.normalization,
        DeviationField::PAPER_DEVIATION_NORM,
    );
    let config =
        TrainConfig { augmentation, mlp: MlpConfig { kind, ..MlpConfig::default() }, ..quick() };
    let trained = train(&spot, &camera, &field, &config);
    (spot, camera, field, trained)
}

/// Mean ratio to the true field at azimuths ±`range_deg`.
fn novel_view_ratio(
    trained: &TrainedModel,
    surface: &Surface,
    camera: &Camera,
    field: &DeviationField,
    range_deg: f64,
) -> f64 {
    let center = surface.mesh.normalization.center();
    [-range_deg, range_deg]
        .iter()
        .map(|&az| {
            ratio_to_truth(
                trained,
                surface,
                &camera.with_view_offset(az, 0.0, center, DVec3::Y),
                field,
            )
        })
        .sum::<f64>()
        / 2.0
}

/// Issue 4's bounds in the training view and novel views, on one case small enough for CI
/// (the full table over meshes, fields and seeds is `examples/learning_report.rs`).
#[test]
fn acceptance_training_view_and_novel_views() {
    let (spot, camera, field, trained) = acceptance_case("mixed", ModelKind::Deviation3d);
    let m = trained.metrics;
    println!(
        "training view: alignment ratio {:.3}, smoothness ratio {:.2}",
        m.alignment_ratio, m.smoothness_ratio
    );
    assert!(
        m.alignment_ratio <= 0.40,
        "training view: chamfer to the sketch only fell to {:.3} of the analytic",
        m.alignment_ratio
    );
    assert!(
        m.smoothness_ratio <= 1.5,
        "the deviated drawing is rougher than the analytic one ({:.2})",
        m.smoothness_ratio
    );
    let contours = extract_default_contours(&spot, &camera).unwrap();
    let junctions =
        find_junctions(&contours, &RegularizeParams::default(), &CancelFlag::never()).unwrap();
    let deviated =
        curves_only(render_deviated(&trained.model, &contours, &camera, &spot.mesh.normalization));
    let held = count_held_junctions(
        &junctions,
        &deviated,
        RegularizeParams::default().junction_tolerance_px(&contours),
    );
    assert_eq!(held, junctions.len(), "T-junctions of the analytic drawing are kept");
    for (range, bound) in [(15.0, 0.5), (30.0, 0.6)] {
        let r = novel_view_ratio(&trained, &spot, &camera, &field, range);
        println!("±{range}°: ratio to the true field {r:.3}");
        assert!(r <= bound, "±{range}°: ratio {r:.3} > {bound}");
    }
}

/// Cross-shape: spot's model draws the cow (turned to face like spot) close to the same
/// artist's true drawing of it.
#[test]
fn acceptance_cross_shape() {
    let (_, _, field, trained) = acceptance_case("height-scale", ModelKind::Deviation3d);
    let cow = Surface::new(turned_mesh("cow", COW_TO_SPOT_YAW_DEG), Default::default());
    let view = framed(&cow.mesh, SQUARE_1024, DVec3::new(0.6, 0.4, 1.0));
    let r = ratio_to_truth(&trained, &cow, &view, &field);
    println!("spot's model on the cow: ratio to the true field {r:.3}");
    assert!(r <= 0.6, "cross-shape ratio {r:.3} > 0.6");
}

/// The paper's 2D ablation: where the artist's deviation depends on depth, a 2D offset
/// field learned in one view is wrong 30° away; the 3D deviation is not.
#[test]
fn the_3d_model_beats_the_2d_baseline_at_30_degrees() {
    let (spot, camera, field, model_3d) = acceptance_case("foreshortening", ModelKind::Deviation3d);
    let (_, _, _, model_2d) = acceptance_case("foreshortening", ModelKind::Offset2d);
    let (r3, r2) = (
        novel_view_ratio(&model_3d, &spot, &camera, &field, 30.0),
        novel_view_ratio(&model_2d, &spot, &camera, &field, 30.0),
    );
    println!("±30°: 3D {r3:.3}, 2D {r2:.3}");
    assert!(r3 < r2, "the 3D model ({r3:.3}) should beat the 2D baseline ({r2:.3}) at ±30°");
}

/// Self-augmentation retrains on the model's own regularized renders 1–5° around, with the
/// sketch keeping half the data term: the model must stay where the sketch put it, in the
/// training view and 30° away. Rendering the augmented views with the wrong camera moves
/// it. (It does not improve them on synthetic sketches
/// either — docs/learning-quality.md.)
#[test]
fn self_augmentation_keeps_what_the_sketch_taught() {
    let (spot, camera, field, with) = acceptance_case("mixed", ModelKind::Deviation3d);
    let (_, _, _, without) = acceptance_case_with(
        "mixed",
        ModelKind::Deviation3d,
        AugmentationConfig { enabled: false, ..AugmentationConfig::default() },
    );
    let (a, b) = (with.metrics.alignment_ratio, without.metrics.alignment_ratio);
    let (a30, b30) = (
        novel_view_ratio(&with, &spot, &camera, &field, 30.0),
        novel_view_ratio(&without, &spot, &camera, &field, 30.0),
    );
    println!(
        "with / without augmentation: training view {a:.3} / {b:.3}, ±30° {a30:.3} / {b30:.3}"
    );
    // Measured: 0.001 and 0.003 apart; deviating the augmented views with the training
    // camera instead of theirs moves ±30° by 0.014.
    assert!((a - b).abs() <= 0.01, "augmentation moved the training view: {a:.3} vs {b:.3}");
    assert!((a30 - b30).abs() <= 0.008, "augmentation moved the ±30° views: {a30:.3} vs {b30:.3}");
}

/// A round whose views agree with the model's renders closer than `skip_below_norm` is
/// skipped, recorded as such with what it measured, and leaves the model as training
/// without augmentation would; one that runs is recorded with the same measurement.
#[test]
fn a_round_whose_views_agree_is_skipped_and_recorded() {
    let (surface, camera, field) = setup();
    let quick = |augmentation| TrainConfig {
        initial: OptimConfig { iterations: 40, ..OptimConfig::default() },
        augmentation,
        threads: 1,
        ..TrainConfig::default()
    };
    let ran = train(&surface, &camera, &field, &quick(tiny_augmentation(2.0, 10)));
    let [record] = ran.augmentation.as_slice() else { panic!("{:?}", ran.augmentation) };
    assert!(record.trained && record.views == 4, "{record:?}");
    // Regularization moves a trained model's drawing a little, never by a whole sample.
    assert!(record.disagreement_norm > 0.0 && record.disagreement_norm < 1e-3, "{record:?}");
    let skipping = AugmentationConfig {
        skip_below_norm: 2.0 * record.disagreement_norm,
        ..tiny_augmentation(2.0, 10)
    };
    let skipped = train(&surface, &camera, &field, &quick(skipping));
    let [skip] = skipped.augmentation.as_slice() else { panic!("{:?}", skipped.augmentation) };
    assert!(!skip.trained, "{skip:?}");
    assert_eq!(skip.disagreement_norm, record.disagreement_norm, "measured before training");
    let none = train(
        &surface,
        &camera,
        &field,
        &quick(AugmentationConfig { enabled: false, ..AugmentationConfig::default() }),
    );
    let contours = extract_default_contours(&surface, &camera).unwrap();
    let draw = |t: &TrainedModel| t.model.deviate(&contours, &camera, &surface.mesh.normalization);
    assert_eq!(draw(&skipped), draw(&none), "a skipped round changes nothing");
    assert_ne!(draw(&ran), draw(&none), "a round that runs trains");
    let metrics = &skipped.metadata.metrics["augmentation"][0];
    assert_eq!(metrics["trained"], false, "{metrics}");
    assert_eq!(metrics["stage"], "augmentation.rounds[0]", "{metrics}");
}

#[test]
fn training_is_deterministic_for_a_seed_and_cancellable() {
    let (surface, camera, field) = setup();
    let config = TrainConfig {
        initial: OptimConfig { iterations: 40, ..OptimConfig::default() },
        augmentation: tiny_augmentation(1.0, 5),
        threads: 1,
        ..TrainConfig::default()
    };
    let contours = extract_default_contours(&surface, &camera).unwrap();
    let a = train(&surface, &camera, &field, &config).model.deviate(
        &contours,
        &camera,
        &surface.mesh.normalization,
    );
    let b = train(&surface, &camera, &field, &config).model.deviate(
        &contours,
        &camera,
        &surface.mesh.normalization,
    );
    assert_eq!(a, b, "same seed, same model");
    let other = TrainConfig { seed: 2, ..config.clone() };
    let c = train(&surface, &camera, &field, &other).model.deviate(
        &contours,
        &camera,
        &surface.mesh.normalization,
    );
    assert_ne!(a, c, "another seed, another model");

    let synthetic = synthesize(
        &contours,
        &camera,
        &surface.mesh.normalization,
        &field,
        &SynthParams::default(),
        101,
    );
    let train = |progress: &mut dyn FnMut(&Progress) -> ControlFlow<()>| {
        let sketch = &synthetic.sketch;
        train_from_sketch(
            &surface,
            "test",
            &camera,
            sketch,
            &config,
            &regularize_with_kept_ranges,
            progress,
        )
    };
    let mut seen = Vec::new();
    let result = train(&mut |p| {
        seen.push((p.stage.to_string(), p.iteration, p.loss.total));
        if p.iteration == 5 { ControlFlow::Break(()) } else { ControlFlow::Continue(()) }
    });
    assert!(matches!(result, Err(TrainError::Cancelled)));
    assert_eq!(seen.iter().map(|s| s.1).collect::<Vec<_>>(), vec![1, 2, 3, 4, 5]);
    // Uncancelled, progress covers the initial stage and the augmentation round.
    let mut stages = Vec::new();
    train(&mut |p| {
        if p.iteration == p.iterations {
            stages.push(p.stage.to_string());
        }
        ControlFlow::Continue(())
    })
    .unwrap();
    assert_eq!(stages, ["initial", "augmentation.rounds[0]"]);
    assert!(seen.iter().all(|s| s.0 == "initial" && s.2.is_finite()));
}

#[test]
fn a_trained_model_survives_its_file_with_metrics() {
    let (surface, camera, field) = setup();
    let config = TrainConfig {
        initial: OptimConfig { iterations: 30, ..OptimConfig::default() },
        augmentation: AugmentationConfig { enabled: false, ..AugmentationConfig::default() },
        ..TrainConfig::default()
    };
    let trained = train(&surface, &camera, &field, &config);
    let bytes = write_model(&trained.model, &trained.metadata, Some(b"o mesh"), None).unwrap();
    let file = read_model(&bytes).unwrap();
    assert_eq!(
        file.metadata.metrics["training_view"]["alignment_ratio"].as_f64(),
        Some(trained.metrics.alignment_ratio)
    );
    assert_eq!(file.metadata.normalization, surface.mesh.normalization);
    assert_eq!(
        Camera::from_json(&file.metadata.training_camera).unwrap().matrix(),
        camera.matrix()
    );
    let contours = extract_default_contours(&surface, &camera).unwrap();
    let n = surface.mesh.normalization;
    assert_eq!(
        file.model.deviate(&contours, &camera, &n),
        trained.model.deviate(&contours, &camera, &n)
    );
    assert_eq!(
        sha256_hex(b"abc"),
        "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad"
    );
}

/// Two views of one mesh train one model; metrics are reported for each pair.
#[test]
fn several_pairs_train_one_model() {
    let (surface, camera, field) = setup();
    let second = camera.with_view_offset(40.0, 0.0, surface.mesh.normalization.center(), DVec3::Y);
    let sketch_of = |cam: &Camera| {
        let c = extract_default_contours(&surface, cam).unwrap();
        synthesize(&c, cam, &surface.mesh.normalization, &field, &SynthParams::default(), 101)
            .sketch
    };
    let (a, b) = (sketch_of(&camera), sketch_of(&second));
    let inputs = [
        PairInput {
            surface: &surface,
            mesh_id: "m",
            camera: &camera,
            sketch: &a,
            camera_freedom: CameraFreedom::Given,
        },
        PairInput {
            surface: &surface,
            mesh_id: "m",
            camera: &second,
            sketch: &b,
            camera_freedom: CameraFreedom::Given,
        },
    ];
    let config = TrainConfig {
        augmentation: AugmentationConfig { enabled: false, ..AugmentationConfig::default() },
        ..quick()
    };
    let trained = train_from_pairs(&inputs, &config, &regularize_with_kept_ranges, &mut |_| {
        ControlFlow::Continue(())
    })
    .unwrap();
    let pairs = trained.metadata.metrics["pairs"].as_array().unwrap();
    assert_eq!(pairs.len(), 2);
    for p in pairs {
        let ratio = p["alignment_ratio"].as_f64().unwrap();
        assert!(ratio < 0.7, "each pair's drawing moves toward its sketch ({ratio:.3})");
    }
}

/// The synthetic artist's fields are calibrated per mesh, so that one preset deviates
/// equally on a flat teapot and a tall cow (the learning report relies on this).
#[test]
fn calibrated_fields_deviate_by_the_asked_fraction_of_the_diagonal() {
    for name in ["spot", "teapot"] {
        let surface = surface(name);
        let camera = framed(&surface.mesh, SQUARE_1024, DVec3::new(0.6, 0.4, 1.0));
        let n = surface.mesh.normalization;
        let contours = extract_default_contours(&surface, &camera).unwrap();
        for preset in ["height-scale", "twist", "mixed"] {
            let field = DeviationField::preset(preset).unwrap();
            let target = DeviationField::PAPER_DEVIATION_NORM;
            let calibrated = field.calibrated(&contours, &camera, &n, target);
            let reached = calibrated.deviation_norm(&contours, &camera, &n);
            assert!(
                (reached - target).abs() < 0.03 * target,
                "{name}/{preset}: {reached:.5} instead of {target}"
            );
            // The same field, only stronger or weaker: every family scaled alike.
            let k = calibrated.twist_deg.max(calibrated.height_scale)
                / field.twist_deg.max(field.height_scale);
            assert!(
                (calibrated.scaled(1.0 / k).height_scale - field.height_scale).abs() < 1e-12
                    && (calibrated.lean - field.lean * k).abs() < 1e-12,
                "{name}/{preset}"
            );
        }
        let identity = DeviationField::preset("identity").unwrap();
        assert_eq!(identity.calibrated(&contours, &camera, &n, 0.01), identity, "nothing to scale");
    }
}

/// Issue 25's refinement tests: the setup's mesh and camera, a sketch drawn in that camera
/// without deviation (so the camera it was drawn in explains it best, with `D = I`), and
/// `fitted` (a fitted camera off the truth) trained with `camera_freedom` and `config`
/// (the quick schedule without augmentation). Returns the truth and the trained model.
fn train_on_identity_sketch(
    fitted: impl Fn(&Surface, &Camera) -> Camera,
    camera_freedom: CameraFreedom,
    config: TrainConfig,
) -> (Camera, Camera, TrainedModel) {
    let (surface, truth, _) = setup();
    let norm = surface.mesh.normalization;
    let contours = extract_default_contours(&surface, &truth).unwrap();
    let identity = DeviationField::preset("identity").unwrap();
    let sketch = synthesize(&contours, &truth, &norm, &identity, &SynthParams::default(), 7).sketch;
    let off = fitted(&surface, &truth);
    let config = TrainConfig {
        augmentation: AugmentationConfig { enabled: false, ..AugmentationConfig::default() },
        ..config
    };
    let input = PairInput {
        surface: &surface,
        mesh_id: "m",
        camera: &off,
        sketch: &sketch,
        camera_freedom,
    };
    let trained = train_from_pairs(&[input], &config, &regularize_with_kept_ranges, &mut |_| {
        ControlFlow::Continue(())
    })
    .unwrap();
    (truth, off, trained)
}

/// Issue 25: a fitted camera is refined by the training objective. Drawn without deviation
/// in the true camera, a sketch given with that camera turned by 5° (as a fit that absorbed
/// part of a deviation leaves it) is explained best by the true camera and `D = I`: the
/// refinement brings the camera back most of the way; the same camera given (not fitted)
/// does not move.
#[test]
fn a_fitted_camera_is_refined_toward_the_one_the_sketch_was_drawn_in() {
    use human_perspective::learning::camera_refinement::rotation_between_deg;
    let turned = |surface: &Surface, truth: &Camera| {
        truth.with_view_offset(4.0, 3.0, surface.mesh.normalization.center(), DVec3::Y)
    };
    let (truth, off, refined) = train_on_identity_sketch(turned, CameraFreedom::Pose, quick());
    let before = rotation_between_deg(&truth, &off);
    assert!(before > 4.5, "{before}");
    let camera = Camera::from_json(&refined.metadata.training_camera).unwrap();
    let after = rotation_between_deg(&truth, &camera);
    assert!(
        after < 0.5 * before,
        "the refined camera is {after:.2}° from the truth (was {before:.2}°)"
    );
    assert_eq!(camera.projection, off.projection, "the pose alone moves (CameraFreedom::Pose)");
    let moved = refined.metadata.metrics["camera_refinement"][0]["rotation_deg"].as_f64().unwrap();
    assert!((moved - rotation_between_deg(&off, &camera)).abs() < 1e-6, "{moved}");
    let (_, _, given) = train_on_identity_sketch(turned, CameraFreedom::Given, quick());
    let kept = Camera::from_json(&given.metadata.training_camera).unwrap();
    assert_eq!(kept.view, off.view, "a given camera stays");
    assert!(given.metadata.metrics["camera_refinement"].as_array().unwrap().is_empty());
}

/// Issue 25: a field of view fitted free is refined too. Drawn without deviation in the true
/// camera, a sketch given with a dolly-zoomed camera (a narrower lens from farther away,
/// the object's image the same size: what one sketch cannot tell apart) is explained best by
/// the true lens: with [`CameraFreedom::PoseAndFov`] the refinement moves the field of view
/// toward it (without deviation only the regularizers tell the lenses apart, so in these
/// short stages it goes part of the way). That the pose alone moves with
/// [`CameraFreedom::Pose`] is checked above.
#[test]
fn a_field_of_view_fitted_free_is_refined_toward_the_drawing_camera() {
    use human_perspective::geometry::fitting::pose::{Lens, Pose, Subject};
    use human_perspective::learning::pipeline::CameraRefinementConfig;
    let narrower = |surface: &Surface, truth: &Camera| {
        let subject = Subject { center: surface.mesh.normalization.center(), radius: 1.0 };
        let pose = Pose::of_camera(truth, &subject).unwrap();
        let fov_y_deg = 0.6 * truth.fov_y_deg().unwrap();
        Pose { lens: Lens::Perspective { fov_y_deg }, ..pose }
            .camera(truth.image, &subject)
            .unwrap()
    };
    let refinement = CameraRefinementConfig { fov: true, ..CameraRefinementConfig::default() };
    let config = TrainConfig { camera_refinement: refinement, ..quick() };
    // The fit's whole search range: what a sketch that tells nothing about the lens allows.
    let interval_deg = human_perspective::geometry::fitting::FitParams::default().fov_range_deg;
    let freedom = CameraFreedom::PoseAndFov { interval_deg };
    let (truth, off, trained) = train_on_identity_sketch(narrower, freedom, config);
    let refined = Camera::from_json(&trained.metadata.training_camera).unwrap();
    let true_fov = truth.fov_y_deg().unwrap();
    let before = (off.fov_y_deg().unwrap() - true_fov).abs();
    let after = (refined.fov_y_deg().unwrap() - true_fov).abs();
    assert!(after < 0.8 * before, "the field of view is {after:.2}° off (was {before:.2}°)");
}

/// Issue 29: away from the samples the sketch matched, the network's residual fades, so a
/// model draws there as the analytic projection instead of inventing a deviation; on its
/// samples it draws as the network does. Checked on the matrices of a trained model.
#[test]
fn a_trained_model_falls_back_to_the_analytic_projection_far_from_its_data() {
    let (spot, camera, _, trained) = acceptance_case("bumps", ModelKind::Deviation3d);
    let model = &trained.model;
    assert!(model.config.has_support(), "the default model fades its residual");
    let points = |ps: &[DVec3]| {
        let flat: Vec<f32> = ps.iter().flat_map(|p| p.to_array().map(|x| x as f32)).collect();
        tch::Tensor::from_slice(&flat).view([ps.len() as i64, 3])
    };
    let eye = tch::Tensor::eye(4, (tch::Kind::Float, tch::Device::Cpu));
    // Far outside the normalized box: nothing of the network is left.
    let far = model.matrices(&points(&[DVec3::splat(6.0), DVec3::new(-6.0, 4.0, 0.0)]));
    let far_delta = (far - &eye).abs().max().double_value(&[]);
    assert!(far_delta < 1e-6, "far from the data Δ is {far_delta:e}, not 0");
    // On the training contour's samples, the drawing is the network's (no fade there).
    let contours = extract_default_contours(&spot, &camera).unwrap();
    let norm = spot.mesh.normalization;
    let on: Vec<DVec3> =
        contours.curves.iter().flat_map(|c| &c.points3d).map(|p| norm.to_normalized(*p)).collect();
    let on = points(&on);
    let drawn = model.matrices(&on);
    let trained_as = tch::no_grad(|| model.mlp.matrices(&on));
    let delta = (&trained_as - &eye).abs().max().double_value(&[]);
    let faded_by = (drawn - trained_as).abs().max().double_value(&[]) / delta;
    println!(
        "on the training samples: |Δ| up to {delta:.4}, the fade changes it by {faded_by:.3} of that"
    );
    assert!(delta > 1e-3, "the model learned a deviation ({delta:e})");
    assert!(faded_by < 0.05, "the fade changed the training samples' Δ by {faded_by:.3} of it");
}

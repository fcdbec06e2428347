//! Camera fitting (issue 12): a sketch drawn in a hidden camera gives that camera back, the
//! search is deterministic for a seed, a guess restricts it, it stops when cancelled, and the
//! CLI's `fit-camera` and `train --camera auto` work end to end.

use std::process::Command;

use glam::DVec3;
use human_perspective::cancel::CancelFlag;
use human_perspective::geometry::contours::extract_default_contours;
use human_perspective::geometry::fitting::pose::{Pose, Subject, rotation_angle_deg};
use human_perspective::geometry::fitting::{
    CameraFit, FitError, FitParams, InitialView, fit_camera, residual,
};
use human_perspective::geometry::surface::Surface;
use human_perspective::io::camera::{Camera, ImageSize, ProjectionKind};
use human_perspective::io::sketch::Sketch;
use human_perspective::learning::model_file::read_model;
use human_perspective::synth::{DeviationField, SynthParams, synthesize};
use serde_json::json;

use crate::common;

const BIN: &str = env!("CARGO_BIN_EXE_human-perspective");
const IMAGE: ImageSize = ImageSize { width: 768, height: 768 };

/// Spot seen from `from` (not along an axis) with a 40° lens, 30° of roll, off centre.
fn hidden_camera(surface: &Surface, from: DVec3, kind: ProjectionKind) -> Camera {
    let (center, radius) = surface.mesh.bounding_sphere();
    let from = from.normalize();
    let up = DVec3::new(0.3, 1.0, 0.1);
    let projection = match kind {
        ProjectionKind::Perspective => {
            json!({"type": "perspective", "fov_y_deg": 40.0, "near": 0.1 * radius, "far": 10.0 * radius})
        }
        ProjectionKind::Orthographic => json!({"type": "orthographic", "half_height": 1.4 * radius,
            "near": 0.5 * radius, "far": 8.0 * radius}),
    };
    Camera::from_json(&json!({
        "image": {"width": IMAGE.width, "height": IMAGE.height},
        "view": {"eye": (center + from * 3.2 * radius).to_array(),
                 "target": (center + DVec3::new(0.05, 0.08, 0.0) * radius).to_array(),
                 "up": up.to_array()},
        "projection": projection,
    }))
    .unwrap()
}

/// A synthetic artist's sketch of `surface` in `camera` (degradations on: wobble, pieces,
/// over-sketching, left-out curves, extra strokes), with no deviation: the camera is then
/// the best one there is.
fn sketch_in(surface: &Surface, camera: &Camera, seed: u64) -> Sketch {
    let contours = extract_default_contours(surface, camera).unwrap();
    let field = DeviationField::preset("identity").unwrap();
    synthesize(
        &contours,
        camera,
        &surface.mesh.normalization,
        &field,
        &SynthParams::default(),
        seed,
    )
    .sketch
}

fn rotation(camera: &Camera, surface: &Surface) -> glam::DQuat {
    let subject = Subject { center: surface.mesh.normalization.center(), radius: 1.0 };
    Pose::of_camera(camera, &subject).unwrap().rotation
}

fn fov_deg(camera: &Camera) -> f64 {
    (2.0 * (1.0 / camera.projection.y_axis.y).atan()).to_degrees()
}

fn fit(surface: &Surface, sketch: &Sketch, params: &FitParams) -> Result<CameraFit, FitError> {
    fit_camera(surface, sketch, IMAGE, params, &mut |_| {}, &CancelFlag::never())
}

#[test]
fn a_sketch_drawn_in_a_hidden_camera_gives_that_camera_back_deterministically() {
    let surface = common::surface("spot");
    let truth = hidden_camera(&surface, DVec3::new(0.8, 0.45, 0.6), ProjectionKind::Perspective);
    let sketch = sketch_in(&surface, &truth, 5);
    let params = FitParams { seed: 3, ..FitParams::default() };
    let mut fractions = Vec::new();
    let found = fit_camera(
        &surface,
        &sketch,
        IMAGE,
        &params,
        &mut |f| fractions.push(f),
        &CancelFlag::never(),
    )
    .unwrap();
    let error = rotation_angle_deg(rotation(&found.camera, &surface), rotation(&truth, &surface));
    assert!(error <= 3.0, "rotation error {error}°");
    let fov_error = (fov_deg(&found.camera) / 40.0 - 1.0).abs();
    assert!(fov_error <= 0.15, "field of view {}°", fov_deg(&found.camera));
    let true_residual = residual(&surface, &sketch, &truth, &params, &CancelFlag::never()).unwrap();
    assert!(
        found.residual <= 1.1 * true_residual,
        "{} vs the truth's {true_residual}",
        found.residual
    );
    assert!(found.confidence > 0.3 && found.confidence <= 1.0, "confidence {}", found.confidence);
    assert!(fractions.windows(2).all(|w| w[0] <= w[1]), "progress goes forward: {fractions:?}");
    assert_eq!(fractions.last(), Some(&1.0));
    // The same seed, the same camera.
    let again = fit(&surface, &sketch, &params).unwrap();
    assert_eq!(again.camera.to_json(), found.camera.to_json());
    // The camera JSON is the SPEC §3 schema: it parses back to the same camera.
    let reparsed = Camera::from_json(&found.camera.to_json()).unwrap();
    assert!(reparsed.matrix().abs_diff_eq(found.camera.matrix(), 1e-9));
}

#[test]
fn an_orthographic_sketch_is_fitted_with_an_orthographic_camera() {
    let surface = common::surface("fandisk");
    let truth = hidden_camera(&surface, DVec3::new(-0.5, 0.7, 0.9), ProjectionKind::Orthographic);
    let sketch = sketch_in(&surface, &truth, 11);
    let params = FitParams { projection: ProjectionKind::Orthographic, ..FitParams::default() };
    let found = fit(&surface, &sketch, &params).unwrap();
    assert_eq!(found.camera.kind, ProjectionKind::Orthographic);
    let error = rotation_angle_deg(rotation(&found.camera, &surface), rotation(&truth, &surface));
    assert!(error <= 3.0, "rotation error {error}°");
}

#[test]
fn a_guess_keeps_the_search_near_it() {
    // Guessing the view from behind: the search stays there, and fits worse than when free.
    let surface = common::surface("spot");
    let from = DVec3::new(0.8, 0.45, 0.6);
    let truth = hidden_camera(&surface, from, ProjectionKind::Perspective);
    let sketch = sketch_in(&surface, &truth, 5);
    let behind = FitParams { initial: Some(InitialView::Direction(-from)), ..FitParams::default() };
    let found = fit(&surface, &sketch, &behind).unwrap();
    let (up, right) = found.camera.up_right();
    let eye_direction = right.cross(up).normalize();
    let off_deg = eye_direction.angle_between(-from.normalize()).to_degrees();
    assert!(off_deg <= 35.0 + 20.0, "the fit left the cone of the guess: {off_deg}° from it");
    let true_residual = residual(&surface, &sketch, &truth, &behind, &CancelFlag::never()).unwrap();
    assert!(found.residual > true_residual, "{} vs {true_residual}", found.residual);
}

#[test]
fn a_raised_flag_stops_the_fit_and_bad_parameters_are_named() {
    let surface = common::surface("spot");
    let truth = hidden_camera(&surface, DVec3::new(0.8, 0.45, 0.6), ProjectionKind::Perspective);
    let sketch = sketch_in(&surface, &truth, 5);
    let flag = CancelFlag::new();
    flag.cancel();
    let started = std::time::Instant::now();
    let result = fit_camera(&surface, &sketch, IMAGE, &FitParams::default(), &mut |_| {}, &flag);
    assert!(matches!(result, Err(FitError::Cancelled(_))), "{result:?}");
    assert!(started.elapsed().as_secs_f64() < 1.0);
    for (params, field) in [
        (FitParams { fov_range_deg: [50.0, 20.0], ..FitParams::default() }, "fov_range_deg"),
        (FitParams { max_seconds: f64::NAN, ..FitParams::default() }, "max_seconds"),
        (
            FitParams {
                initial: Some(InitialView::Direction(DVec3::ZERO)),
                ..FitParams::default()
            },
            "initial",
        ),
    ] {
        let err = fit(&surface, &sketch, &params).unwrap_err();
        assert!(matches!(err, FitError::Param { field: f, .. } if f == field), "{err}");
        assert!(err.to_string().contains(field), "{err}");
    }
}

#[test]
fn fit_camera_and_train_camera_auto_through_the_cli() {
    let dir = tempfile::tempdir().unwrap();
    let surface = common::surface("spot");
    let truth = hidden_camera(&surface, DVec3::new(0.8, 0.45, 0.6), ProjectionKind::Perspective);
    let sketch = sketch_in(&surface, &truth, 5);
    let sketch_path = dir.path().join("sketch.json");
    std::fs::write(&sketch_path, sketch.to_json().to_string()).unwrap();
    let mesh = common::mesh_path("spot");
    let out = dir.path().join("cam.json");
    let report = dir.path().join("fit.json");
    let run = Command::new(BIN)
        .args(["fit-camera", "--mesh", &mesh, "--direction", "0.8,0.45,0.6", "--sketch"])
        .arg(&sketch_path)
        .arg("--out")
        .arg(&out)
        .arg("--report")
        .arg(&report)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert_eq!(run.status.code(), Some(0), "{stderr}");
    assert!(stderr.contains("residual") && stderr.contains("confidence"), "{stderr}");
    let camera = Camera::from_json_str(&std::fs::read_to_string(&out).unwrap()).unwrap();
    let error = rotation_angle_deg(rotation(&camera, &surface), rotation(&truth, &surface));
    assert!(error <= 3.0, "rotation error {error}°");
    let fit: serde_json::Value = serde_json::from_slice(&std::fs::read(&report).unwrap()).unwrap();
    for key in ["camera", "residual", "confidence", "alternatives", "seconds"] {
        assert!(fit.get(key).is_some(), "{key} missing from {fit}");
    }

    // A sketch without an image size needs --image: exit 2 naming it.
    let differ = dir.path().join("differ.json");
    let strokes: Vec<_> = sketch
        .strokes
        .iter()
        .map(|s| json!({"path": s.points_px.iter().map(|p| [p.x, p.y]).collect::<Vec<_>>()}))
        .collect();
    std::fs::write(&differ, json!({"strokes": strokes}).to_string()).unwrap();
    let run = Command::new(BIN)
        .args(["fit-camera", "--mesh", &mesh, "--sketch"])
        .arg(&differ)
        .arg("--out")
        .arg(dir.path().join("x.json"))
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert_eq!(run.status.code(), Some(2), "{stderr}");
    assert!(stderr.contains("--image"), "{stderr}");

    // train --camera auto: the fitted camera is printed and kept in the model file.
    let config = dir.path().join("config.json");
    std::fs::write(
        &config,
        r#"{"initial": {"iterations": 40}, "threads": 1, "augmentation": {"enabled": false}}"#,
    )
    .unwrap();
    let model = dir.path().join("model.hpm");
    let run = Command::new(BIN)
        .args(["train", "--mesh", &mesh, "--camera", "auto", "--sketch"])
        .arg(&sketch_path)
        .arg("--config")
        .arg(&config)
        .arg("--out")
        .arg(&model)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert_eq!(run.status.code(), Some(0), "{stderr}");
    assert!(stderr.contains("train: fitted camera {"), "{stderr}");
    let file = read_model(&std::fs::read(&model).unwrap()).unwrap();
    let stored = Camera::from_json(&file.metadata.training_camera).unwrap();
    let error = rotation_angle_deg(rotation(&stored, &surface), rotation(&truth, &surface));
    assert!(error <= 3.0, "train --camera auto: rotation error {error}°");
    let camera_fit = file.metadata.camera_fit.expect("the fit is kept in the model file");
    assert!(camera_fit["residual"].as_f64().is_some_and(|r| r > 0.0), "{camera_fit}");
}

/// Issue 25: a field of view given to the fit is kept exactly (only the pose is fitted, and
/// no interval is reported: it was not in question); one left to the fit comes with the
/// interval that fits as well, which holds the truth for a sketch without deviation.
#[test]
fn a_given_field_of_view_is_kept_and_a_fitted_one_comes_with_its_interval() {
    let surface = common::surface("spot");
    let truth = hidden_camera(&surface, DVec3::new(0.8, 0.45, 0.6), ProjectionKind::Perspective);
    let sketch = sketch_in(&surface, &truth, 5);
    let fixed = fit(&surface, &sketch, &FitParams::default().with_fixed_fov(40.0)).unwrap();
    assert!((fov_deg(&fixed.camera) - 40.0).abs() < 1e-9, "{}", fov_deg(&fixed.camera));
    assert!(fixed.fov.is_none());
    let error = rotation_angle_deg(rotation(&fixed.camera, &surface), rotation(&truth, &surface));
    assert!(error <= 3.0, "rotation error {error}°");
    let free = fit(&surface, &sketch, &FitParams::default()).unwrap();
    let fov = free.fov.as_ref().expect("a fitted field of view is measured");
    let [lo, hi] = fov.interval_deg;
    assert!(lo <= fov_deg(&free.camera) && fov_deg(&free.camera) <= hi, "{lo}–{hi}");
    assert!(lo <= 40.0 && 40.0 <= hi, "the truth is in {lo}–{hi}°");
    assert_eq!(fov.profile.len(), FitParams::default().fov_profile_points);
    assert!(fov.profile.windows(2).all(|w| w[0][0] < w[1][0]), "by field of view");
    // Orthographic has no field of view to measure.
    let ortho = FitParams { projection: ProjectionKind::Orthographic, ..FitParams::default() };
    assert!(fit(&surface, &sketch, &ortho).unwrap().fov.is_none());
}

/// Two sketches of one object from views 40° apart, fitted together: one field of view
/// for both, near the truth, each pose near its own true camera.
#[test]
fn two_sketches_are_fitted_with_one_field_of_view() {
    let surface = common::surface("spot");
    let first = hidden_camera(&surface, DVec3::new(0.8, 0.45, 0.6), ProjectionKind::Perspective);
    let center = surface.mesh.normalization.center();
    let second = first.with_view_offset(40.0, 0.0, center, DVec3::Y);
    let sketches = [sketch_in(&surface, &first, 5), sketch_in(&surface, &second, 6)];
    let refs: Vec<(&Sketch, ImageSize)> = sketches.iter().map(|s| (s, IMAGE)).collect();
    let joint = human_perspective::geometry::fitting::fit_cameras_jointly(
        &surface,
        &refs,
        &FitParams::default(),
        &mut |_| {},
        &CancelFlag::never(),
    )
    .unwrap();
    assert_eq!(joint.fits.len(), 2);
    let shared = joint.fov_y_deg.unwrap();
    for (fit, truth) in joint.fits.iter().zip([&first, &second]) {
        assert!((fov_deg(&fit.camera) - shared).abs() < 1e-9, "one field of view");
        let error = rotation_angle_deg(rotation(&fit.camera, &surface), rotation(truth, &surface));
        assert!(error <= 3.0, "rotation error {error}°");
    }
    assert!((shared / 40.0 - 1.0).abs() <= 0.15, "shared field of view {shared}°");
    let [lo, hi] = joint.fov.as_ref().unwrap().interval_deg;
    assert!(lo <= shared && shared <= hi, "{lo}–{hi}");
}

/// A sketch of one mesh fitted to another mesh is delivered with a warning: the fit's
/// confidence is low (issue 25: say when the fit or the mesh is not to be trusted), and a
/// minimum confidence refuses it.
#[test]
fn a_sketch_of_another_mesh_is_fitted_with_a_warning_or_refused() {
    let spot = common::surface("spot");
    let truth = hidden_camera(&spot, DVec3::new(0.8, 0.45, 0.6), ProjectionKind::Perspective);
    let sketch = sketch_in(&spot, &truth, 5);
    let fandisk = common::surface("fandisk");
    let found = fit(&fandisk, &sketch, &FitParams::default()).unwrap();
    let codes: Vec<&str> = found.warnings.iter().map(|w| w.code.as_str()).collect();
    assert!(codes.contains(&"low_fit_confidence"), "{codes:?}, confidence {}", found.confidence);
    let minimum = 0.5;
    let refused = human_perspective::api::check_fit_confidence(&[found], minimum).unwrap_err();
    assert!(
        refused.kind().is_bad_input() && refused.to_string().contains("below the minimum"),
        "{refused}"
    );
    // The right mesh passes the same minimum.
    let right = fit(&spot, &sketch, &FitParams::default()).unwrap();
    assert!(right.warnings.iter().all(|w| w.code != "low_fit_confidence"), "{:?}", right.warnings);
    human_perspective::api::check_fit_confidence(&[right], minimum).unwrap();
}

/// Issue 25 through the CLI: `fit-camera --fov` keeps the field of view, prints the
/// interval otherwise; `train` learns from two sketches, one with its camera given and one
/// `auto` (fitted with the given camera's field of view), and keeps both views and the
/// mesh's up axis in the model; a bad `--fov`, `--up` or camera count is exit 2.
#[test]
fn several_sketches_a_given_field_of_view_and_an_up_axis_through_the_cli() {
    let dir = tempfile::tempdir().unwrap();
    let surface = common::surface("spot");
    let first = hidden_camera(&surface, DVec3::new(0.8, 0.45, 0.6), ProjectionKind::Perspective);
    let center = surface.mesh.normalization.center();
    let second = first.with_view_offset(40.0, 0.0, center, DVec3::Y);
    let write = |name: &str, text: String| {
        let path = dir.path().join(name);
        std::fs::write(&path, text).unwrap();
        path
    };
    let sketch_a = write("a.json", sketch_in(&surface, &first, 5).to_json().to_string());
    let sketch_b = write("b.json", sketch_in(&surface, &second, 6).to_json().to_string());
    let camera_a = write("a-camera.json", first.to_json().to_string());
    let mesh = common::mesh_path("spot");
    let run = |args: &[&std::ffi::OsStr]| {
        let out = Command::new(BIN).args(args).output().unwrap();
        (out.status.code(), String::from_utf8_lossy(&out.stderr).to_string())
    };
    let os = |s: &str| std::ffi::OsString::from(s);
    let out = dir.path().join("fixed.json");
    let (code, stderr) = run(&[
        &os("fit-camera"),
        &os("--mesh"),
        &os(&mesh),
        &os("--fov"),
        &os("40"),
        &os("--sketch"),
        sketch_a.as_os_str(),
        &os("--out"),
        out.as_os_str(),
    ]);
    assert_eq!(code, Some(0), "{stderr}");
    let fixed = Camera::from_json_str(&std::fs::read_to_string(&out).unwrap()).unwrap();
    assert!((fov_deg(&fixed) - 40.0).abs() < 1e-9);
    let (code, stderr) = run(&[
        &os("fit-camera"),
        &os("--mesh"),
        &os(&mesh),
        &os("--sketch"),
        sketch_a.as_os_str(),
        &os("--out"),
        out.as_os_str(),
    ]);
    assert_eq!(code, Some(0), "{stderr}");
    assert!(stderr.contains("fits as well from"), "the interval is printed: {stderr}");
    for (flag, value) in [("--fov", "0"), ("--fov", "nan"), ("--min-fit-confidence", "2")] {
        let (code, stderr) = run(&[
            &os("fit-camera"),
            &os("--mesh"),
            &os(&mesh),
            &os(flag),
            &os(value),
            &os("--sketch"),
            sketch_a.as_os_str(),
            &os("--out"),
            out.as_os_str(),
        ]);
        assert_eq!(code, Some(2), "{flag} {value}: {stderr}");
        assert!(stderr.contains(flag), "{stderr}");
    }

    let config = write(
        "config.json",
        r#"{"initial": {"iterations": 40}, "threads": 1, "augmentation": {"enabled": false}}"#
            .into(),
    );
    let model = dir.path().join("model.hpm");
    let train = |cameras: &[&std::ffi::OsStr], up: &str| {
        let mut args = vec![os("train"), os("--mesh"), os(&mesh), os("--up"), os(up)];
        for sketch in [&sketch_a, &sketch_b] {
            args.extend([os("--sketch"), sketch.as_os_str().into()]);
        }
        for camera in cameras {
            args.extend([os("--camera"), (*camera).into()]);
        }
        args.extend([os("--config"), config.as_os_str().into(), os("--out"), model.clone().into()]);
        let refs: Vec<&std::ffi::OsStr> = args.iter().map(|a| a.as_os_str()).collect();
        run(&refs)
    };
    let (code, stderr) = train(&[camera_a.as_os_str(), &os("auto")], "0,1,0");
    assert_eq!(code, Some(0), "{stderr}");
    assert!(stderr.contains("fitted camera"), "{stderr}");
    let file = read_model(&std::fs::read(&model).unwrap()).unwrap();
    assert_eq!(file.metadata.up_axis.name(), "+y");
    assert_eq!(file.metadata.other_views.len(), 1);
    let other = Camera::from_json(&file.metadata.other_views[0]["camera"]).unwrap();
    assert!((fov_deg(&other) - 40.0).abs() < 1e-9, "the given camera's field of view");
    let error = rotation_angle_deg(rotation(&other, &surface), rotation(&second, &surface));
    assert!(error <= 3.0, "rotation error {error}°");
    let pairs = file.metadata.metrics["pairs"].as_array().unwrap();
    assert_eq!(pairs.len(), 2, "both sketches were learned from");
    // One camera for two sketches that is not `auto`, and a bad up axis: exit 2.
    let (code, stderr) = train(&[camera_a.as_os_str()], "+y");
    assert_eq!(code, Some(2), "{stderr}");
    assert!(stderr.contains("--camera"), "{stderr}");
    let (code, stderr) = train(&[camera_a.as_os_str(), &os("auto")], "+w");
    assert_eq!(code, Some(2), "{stderr}");
    assert!(stderr.contains("--up"), "{stderr}");
}

/// A dense mesh (the bunny, 69k faces) is searched on a simplified proxy (issue 25: dense
/// meshes fit as fast as light ones) and refined on itself: the hidden camera comes back.
#[test]
fn a_dense_mesh_is_fitted_through_its_proxy() {
    let surface = common::surface("stanford-bunny");
    assert!(surface.mesh.triangles.len() > 20_000, "the bunny is dense");
    let truth = hidden_camera(&surface, DVec3::new(0.7, 0.4, 0.8), ProjectionKind::Perspective);
    let sketch = sketch_in(&surface, &truth, 9);
    let found = fit(&surface, &sketch, &FitParams::default()).unwrap();
    let error = rotation_angle_deg(rotation(&found.camera, &surface), rotation(&truth, &surface));
    assert!(error <= 3.0, "rotation error {error}°");
    let true_residual =
        residual(&surface, &sketch, &truth, &FitParams::default(), &CancelFlag::never()).unwrap();
    assert!(found.residual <= 1.1 * true_residual, "{} vs {true_residual}", found.residual);
}

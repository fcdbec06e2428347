//! Work budgets (issue 11): small inputs that used to make the library do unbounded work
//! (quadratic mesh preparation, a stack overflow, tens of GB of samples) now give a clear
//! error or a bounded result, through the library and through the binary (exit code 2).
//! The assertions are on the work (samples, faces, points) or the error, not on wall time.

use std::process::{Command, Output};
use std::time::{Duration, Instant};

use glam::{DVec2, DVec3};
use human_perspective::cancel::{CancelFlag, Cancelled};
use human_perspective::geometry::contours::{
    ContourError, ContourParams, MAX_CONTOUR_SAMPLES, extract_contours, extract_default_contours,
};
use human_perspective::geometry::resample::{sample_count, sample_positions};
use human_perspective::geometry::surface::{Surface, SurfaceParams};
use human_perspective::io::camera::{Camera, CameraError, ImageSize};
use human_perspective::io::mesh::{MeshLimits, parse_obj, write_obj};
use human_perspective::io::sketch::{
    Sketch, SketchError, SketchFormat, SketchLimits, Stroke, parse_sketch,
};
use serde_json::{Value, json};

use crate::common;
use crate::hostile::*;

const BIN: &str = env!("CARGO_BIN_EXE_human-perspective");

/// The drawing is a bounded success or the sample budget's error.
fn bounded(result: Result<human_perspective::geometry::contours::Contours, ContourError>) {
    match result {
        Ok(contours) => assert!(contours.sample_count() <= MAX_CONTOUR_SAMPLES),
        Err(ContourError::TooManySamples { estimated, budget }) => {
            assert!(estimated > budget as u64)
        }
        Err(e) => panic!("{e}"),
    }
}

/// A perspective camera at 512² framing the unit cube from (2.5, 1.5, 3.5), `fov_y_deg`.
pub fn camera_json(fov_y_deg: f64) -> Value {
    json!({
        "image": { "width": 512, "height": 512 },
        "view": { "eye": [2.5, 1.5, 3.5], "target": [0.0, 0.0, 0.0], "up": [0.0, 1.0, 0.0] },
        "projection": { "type": "perspective", "fov_y_deg": fov_y_deg, "near": 0.01, "far": 100.0 }
    })
}

/// An orthographic camera looking at spot's centre with a `half_height` window.
fn orthographic_on(center: DVec3, half_height: f64) -> Value {
    let eye = center + DVec3::new(0.0, 0.3, 3.0);
    json!({
        "image": { "width": 512, "height": 512 },
        "view": { "eye": eye.to_array(), "target": center.to_array(), "up": [0.0, 1.0, 0.0] },
        "projection": { "type": "orthographic", "half_height": half_height, "near": 0.0, "far": 10.0 }
    })
}

fn run(args: &[&str]) -> Output {
    Command::new(BIN).args(args).output().expect("run the binary")
}

fn stderr(out: &Output) -> String {
    String::from_utf8_lossy(&out.stderr).to_string()
}

fn limits() -> SketchLimits {
    SketchLimits::default()
}

// ---- meshes ----

#[test]
fn duplicate_faces_are_removed_by_hashing() {
    let mesh = parse_obj(duplicate_faces_obj(30_000).as_bytes(), &MeshLimits::default()).unwrap();
    assert_eq!(mesh.triangles.len(), 1);
    assert_eq!(mesh.report.duplicate_faces, 29_999);
    // The same corners in another order and orientation are the same face.
    let obj = "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 2 3\nf 3 2 1\nf 2 3 1\nf 1 2 4\n";
    let mesh = parse_obj(obj.as_bytes(), &MeshLimits::default()).unwrap();
    assert_eq!(mesh.triangles.len(), 2, "{:?}", mesh.report);
    assert_eq!(mesh.report.duplicate_faces, 2);
    // Prepared and drawn: one triangle's boundary.
    let surface = Surface::new(
        parse_obj(duplicate_faces_obj(30_000).as_bytes(), &MeshLimits::default()).unwrap(),
        SurfaceParams::default(),
    );
    let camera = Camera::from_json(&camera_json(40.0)).unwrap();
    let contours = extract_default_contours(&surface, &camera).unwrap();
    assert!(contours.sample_count() > 0 && contours.sample_count() < 10_000);
}

#[test]
fn a_fan_of_distinct_faces_on_one_edge_prepares_and_draws() {
    let faces = 30_000;
    let mesh = parse_obj(fan_obj(faces).as_bytes(), &MeshLimits::default()).unwrap();
    assert_eq!(mesh.triangles.len(), faces, "distinct faces are kept");
    let surface = Surface::new(mesh, SurfaceParams::default());
    assert_eq!(surface.triangles.len(), faces);
    let shared = surface.edges.iter().find(|e| e.face_count as usize == faces);
    assert!(shared.is_some(), "the shared edge has every face");
    let camera = Camera::from_json(&camera_json(40.0)).unwrap();
    bounded(extract_default_contours(&surface, &camera));
}

#[test]
fn nearly_identical_faces_prepare_and_draw() {
    let faces = 30_000;
    let mesh = parse_obj(near_duplicates_obj(faces).as_bytes(), &MeshLimits::default()).unwrap();
    assert_eq!(mesh.triangles.len(), faces, "{:?}", mesh.report);
    let started = Instant::now();
    let surface = Surface::new(mesh, SurfaceParams::default());
    eprintln!("near duplicates prepared in {:?}", started.elapsed());
    let camera = Camera::from_json(&camera_json(40.0)).unwrap();
    bounded(extract_default_contours(&surface, &camera));
}

#[test]
fn distinct_faces_with_one_centroid_prepare_and_draw() {
    let faces = 30_000;
    let mesh = parse_obj(same_centroid_obj(faces).as_bytes(), &MeshLimits::default()).unwrap();
    assert_eq!(mesh.triangles.len(), faces, "{:?}", mesh.report);
    let surface = Surface::new(mesh, SurfaceParams::default());
    let camera = Camera::from_json(&camera_json(40.0)).unwrap();
    bounded(extract_default_contours(&surface, &camera));
}

#[test]
fn a_raised_flag_stops_mesh_preparation() {
    let flag = CancelFlag::new();
    flag.cancel();
    let prepared = Surface::prepare(common::load_mesh("spot"), SurfaceParams::default(), &flag);
    assert!(matches!(prepared, Err(Cancelled)));
}

// ---- cameras and contour samples ----

#[test]
fn a_field_of_view_below_the_minimum_is_rejected_naming_it() {
    for fov in [0.01, 0.0001, 0.5] {
        match Camera::from_json(&camera_json(fov)) {
            Err(CameraError::Field { field, reason }) => {
                assert_eq!(field, "projection.fov_y_deg", "{reason}");
                assert!(reason.contains("[1, 180)"), "{reason}");
            }
            other => panic!("fov {fov}: {other:?}"),
        }
    }
    assert!(Camera::from_json(&camera_json(1.0)).is_ok());
}

#[test]
fn a_zoomed_orthographic_view_is_over_the_sample_budget() {
    let surface = common::surface("spot");
    let center = surface.mesh.normalization.center();
    let camera = Camera::from_json(&orthographic_on(center, 1e-5)).unwrap();
    match extract_default_contours(&surface, &camera) {
        Err(ContourError::TooManySamples { estimated, budget }) => {
            assert_eq!(budget, MAX_CONTOUR_SAMPLES);
            assert!(estimated > budget as u64);
        }
        other => panic!("expected the sample budget, got {:?}", other.map(|c| c.sample_count())),
    }
    // A normal window on the same mesh is well within it.
    let camera = Camera::from_json(&orthographic_on(center, 1.0)).unwrap();
    let contours = extract_default_contours(&surface, &camera).unwrap();
    assert!(contours.sample_count() > 100 && contours.sample_count() < MAX_CONTOUR_SAMPLES / 10);
}

#[test]
fn the_budget_is_the_parameter_and_counts_before_sampling() {
    let surface = common::surface("spot");
    let (center, radius) = surface.mesh.bounding_sphere();
    let image = ImageSize { width: 512, height: 512 };
    let camera = Camera::framing(image, center, radius, DVec3::new(0.6, 0.4, 1.0), 35.0).unwrap();
    let full = extract_default_contours(&surface, &camera).unwrap();
    let tight = ContourParams { max_samples: full.sample_count() / 2, ..ContourParams::default() };
    assert!(matches!(
        extract_contours(&surface, &camera, &tight, &CancelFlag::never()),
        Err(ContourError::TooManySamples { budget, .. }) if budget == tight.max_samples
    ));
}

#[test]
fn a_huge_triangle_in_front_of_the_eye_is_bounded() {
    let surface = Surface::new(
        parse_obj(HUGE_TRIANGLE_OBJ.as_bytes(), &MeshLimits::default()).unwrap(),
        SurfaceParams::default(),
    );
    // The spot-like training camera of a model: the triangle passes through and behind it.
    let camera = Camera::from_json(&camera_json(35.0)).unwrap();
    bounded(extract_default_contours(&surface, &camera));
}

#[test]
fn a_raised_flag_stops_contour_extraction_on_the_bunny_promptly() {
    let surface = common::surface("stanford-bunny");
    let (center, radius) = surface.mesh.bounding_sphere();
    let image = ImageSize { width: 1024, height: 1024 };
    let camera = Camera::framing(image, center, radius, DVec3::new(0.6, 0.4, 1.0), 35.0).unwrap();
    // A fine spacing makes the extraction take far longer than the wait below.
    let params = ContourParams { sample_spacing_norm: 5e-5, ..ContourParams::default() };
    let flag = CancelFlag::new();
    flag.cancel();
    assert!(matches!(
        extract_contours(&surface, &camera, &params, &flag),
        Err(ContourError::Cancelled(_))
    ));
    let flag = CancelFlag::new();
    let raised = std::sync::Arc::new(std::sync::Mutex::new(None::<Instant>));
    let raiser = {
        let (flag, raised) = (flag.clone(), raised.clone());
        std::thread::spawn(move || {
            std::thread::sleep(Duration::from_millis(30));
            *raised.lock().unwrap() = Some(Instant::now());
            flag.cancel();
        })
    };
    let result = extract_contours(&surface, &camera, &params, &flag);
    let stopped = Instant::now();
    raiser.join().unwrap();
    assert!(matches!(result, Err(ContourError::Cancelled(_))), "the extraction ran to its end");
    let raised = raised.lock().unwrap().expect("raised");
    // Generous for a shared 2-core machine: the checks come every 256 samples.
    assert!(stopped - raised < Duration::from_millis(500), "{:?}", stopped - raised);
}

#[test]
fn sample_counts_are_known_before_any_sample_is_listed() {
    for (total, spacing) in [(10.0, 1.0), (10.4, 1.0), (10.6, 1.0), (0.3, 1.0), (7.0, 0.7)] {
        assert_eq!(sample_count(total, spacing), sample_positions(total, spacing).len() as u64);
    }
    assert_eq!(sample_count(f64::INFINITY, 1.0), u64::MAX);
    assert_eq!(sample_count(1e300, 1e-300), u64::MAX);
    assert_eq!(sample_count(f64::NAN, 1.0), 0);
    assert_eq!(sample_count(1.0, 0.0), 0);
}

// ---- sketches ----

#[test]
fn far_curves_in_svg_are_rejected_naming_the_element_and_stroke() {
    for svg in [far_cubics_svg(5_000), FAR_QUAD_SVG.to_string()] {
        match parse_sketch(svg.as_bytes(), SketchFormat::Svg, &limits()) {
            Err(SketchError::SvgElement { element, reason }) => {
                assert!(element.contains("path"), "{element}");
                assert!(
                    reason.contains("stroke 0") && reason.contains("max_outside_images"),
                    "{reason}"
                );
            }
            other => panic!("expected an element error, got {other:?}"),
        }
    }
}

#[test]
fn unsized_svg_keeps_the_absolute_coordinate_bound() {
    let svg = r#"<svg xmlns="http://www.w3.org/2000/svg"><path id="far" d="M 0 0 L 1e9 5" stroke="black"/></svg>"#;
    match parse_sketch(svg.as_bytes(), SketchFormat::Svg, &limits()) {
        Err(e @ SketchError::SvgElement { .. }) => {
            assert!(e.to_string().contains("far") && e.to_string().contains("farther than"), "{e}")
        }
        other => panic!("{other:?}"),
    }
}

#[test]
fn far_points_in_stroke_json_are_rejected_naming_the_stroke() {
    match parse_sketch(far_points_json().as_bytes(), SketchFormat::StrokesJson, &limits()) {
        Err(e @ SketchError::OutsideImage { stroke: 1, .. }) => {
            assert!(e.to_string().contains("max_outside_images"), "{e}");
        }
        other => panic!("{other:?}"),
    }
    // A pen running a little past the edge is fine.
    let near = r#"{"image": {"width": 512, "height": 512},
                   "strokes": [{"points": [[-30, 10], [540, 600]]}]}"#;
    assert!(parse_sketch(near.as_bytes(), SketchFormat::StrokesJson, &limits()).is_ok());
}

#[test]
fn unsized_sketches_are_checked_against_the_image_they_adopt() {
    let far = Sketch {
        image: None,
        strokes: vec![Stroke { points_px: vec![DVec2::ZERO, DVec2::new(5e6, 0.0)] }],
    };
    let image = ImageSize { width: 512, height: 512 };
    assert!(matches!(far.fit_to_image(image, false), Err(SketchError::OutsideImage { .. })));
}

#[test]
fn stroke_length_and_points_per_stroke_are_budgeted() {
    // Zigzags across the image: each point inside it, the whole far too long.
    let zigzag: Vec<[f64; 2]> =
        (0..2_000).map(|k| if k % 2 == 0 { [0.0, 0.0] } else { [512.0, 512.0] }).collect();
    let text =
        json!({ "image": { "width": 512, "height": 512 }, "strokes": [{ "points": zigzag }] })
            .to_string();
    match parse_sketch(text.as_bytes(), SketchFormat::StrokesJson, &limits()) {
        Err(e @ SketchError::TooLong { .. }) => assert!(e.to_string().contains("max_length_diag")),
        other => panic!("{other:?}"),
    }
    let few = SketchLimits { max_stroke_points: 100, ..limits() };
    match parse_sketch(text.as_bytes(), SketchFormat::StrokesJson, &few) {
        Err(SketchError::TooManyStrokePoints { stroke: 0, limit: 100 }) => {}
        other => panic!("{other:?}"),
    }
}

#[test]
fn the_real_sketches_are_within_every_budget() {
    for name in [
        "opensketch-prof5-bottle.svg",
        "opensketch-designer2-trash-bin.svg",
        "differsketching-P021_8_1_SAH_210.json",
        "differsketching-P004_0_0_GCN_Armor_cat.json",
    ] {
        let path = format!("{}/../shared/data/sketches/{name}", env!("CARGO_MANIFEST_DIR"));
        let sketch = human_perspective::io::sketch::load_sketch(path.as_ref(), &limits())
            .unwrap_or_else(|e| panic!("{name}: {e}"));
        let image = sketch.image.unwrap_or(ImageSize { width: 800, height: 800 });
        sketch.fit_to_image(image, false).unwrap_or_else(|e| panic!("{name}: {e}"));
    }
}

// ---- the binary ----

struct Files {
    dir: tempfile::TempDir,
}

impl Files {
    fn new() -> Self {
        Self { dir: tempfile::tempdir().unwrap() }
    }

    fn write(&self, name: &str, contents: impl AsRef<[u8]>) -> String {
        let path = self.dir.path().join(name);
        std::fs::write(&path, contents).unwrap();
        path.display().to_string()
    }
}

/// A small closed mesh (an icosphere) around the origin, as OBJ.
fn sphere_obj() -> String {
    let sphere = human_perspective::geometry::procedural::icosphere(DVec3::ZERO, 1.0, 2);
    let mut obj = Vec::new();
    write_obj(&sphere.positions, &sphere.triangles, &mut obj).unwrap();
    String::from_utf8(obj).unwrap()
}

#[test]
fn the_binary_draws_hostile_meshes_within_bounds() {
    let files = Files::new();
    let camera = files.write("camera.json", camera_json(40.0).to_string());
    for (name, obj) in [
        ("duplicates.obj", duplicate_faces_obj(30_000)),
        ("fan.obj", fan_obj(30_000)),
        ("huge.obj", HUGE_TRIANGLE_OBJ.to_string()),
    ] {
        let mesh = files.write(name, obj);
        let out_path = files.write("out.json", "");
        let out = run(&["contours", "--mesh", &mesh, "--camera", &camera, "--out", &out_path]);
        match out.status.code() {
            Some(0) => {
                let drawing: Value =
                    serde_json::from_str(&std::fs::read_to_string(&out_path).unwrap()).unwrap();
                let samples: usize = drawing["curves"]
                    .as_array()
                    .unwrap()
                    .iter()
                    .map(|c| c["points"].as_array().unwrap().len())
                    .sum();
                assert!(samples <= MAX_CONTOUR_SAMPLES, "{name}: {samples}");
            }
            Some(2) => assert!(stderr(&out).contains("max_samples"), "{name}: {}", stderr(&out)),
            other => panic!("{name}: exit {other:?}: {}", stderr(&out)),
        }
    }
}

#[test]
fn the_binary_rejects_zoomed_cameras_with_exit_code_2() {
    let files = Files::new();
    let mesh = files.write("sphere.obj", sphere_obj());
    let out_path = files.write("out.svg", "");
    let narrow = files.write("narrow.json", camera_json(0.01).to_string());
    let out = run(&["contours", "--mesh", &mesh, "--camera", &narrow, "--out", &out_path]);
    assert_eq!(out.status.code(), Some(2), "{}", stderr(&out));
    assert!(stderr(&out).contains("projection.fov_y_deg"), "{}", stderr(&out));
    let zoomed = files.write("zoomed.json", orthographic_on(DVec3::ZERO, 1e-5).to_string());
    let out = run(&["contours", "--mesh", &mesh, "--camera", &zoomed, "--out", &out_path]);
    assert_eq!(out.status.code(), Some(2), "{}", stderr(&out));
    assert!(stderr(&out).contains("max_samples"), "{}", stderr(&out));
}

#[test]
fn the_binary_rejects_far_sketches_with_exit_code_2() {
    let files = Files::new();
    let mesh = files.write("sphere.obj", sphere_obj());
    let camera = files.write("camera.json", camera_json(40.0).to_string());
    let out_path = files.write("out.svg", "");
    for (name, sketch, what) in [
        ("cubics.svg", far_cubics_svg(5_000), "max_outside_images"),
        ("quad.svg", FAR_QUAD_SVG.to_string(), "max_outside_images"),
        ("far.json", far_points_json(), "max_outside_images"),
    ] {
        let sketch = files.write(name, sketch);
        let out = run(&[
            "match", "--mesh", &mesh, "--camera", &camera, "--sketch", &sketch, "--out", &out_path,
        ]);
        assert_eq!(out.status.code(), Some(2), "{name}: {}", stderr(&out));
        assert!(stderr(&out).contains(what), "{name}: {}", stderr(&out));
    }
}

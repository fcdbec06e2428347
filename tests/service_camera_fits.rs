//! `POST /v1/camera-fits` (issue 12) through the running server: a sketch drawn in a hidden
//! camera gives that camera back (uploaded mesh or `mesh_id`), and bad fields are 422s
//! naming them.

mod service_common;

use human_perspective::cancel::CancelFlag;
use human_perspective::geometry::contours::extract_default_contours;
use human_perspective::geometry::fitting::pose::{Pose, Subject, rotation_angle_deg};
use human_perspective::geometry::fitting::{FitParams, residual};
use human_perspective::geometry::surface::{Surface, SurfaceParams};
use human_perspective::io::camera::{Camera, ImageSize};
use human_perspective::io::mesh::{MeshLimits, parse_obj};
use human_perspective::synth::{DeviationField, SynthParams, synthesize};
use reqwest::blocking::multipart::Form;
use service_common::*;

#[test]
fn a_camera_fit_finds_the_hidden_camera_and_bad_fields_are_named() {
    let dir = temp_dir("camera-fits");
    let server = Server::start(dir.path(), &[]);
    let obj = mesh_bytes("spot");
    let truth = camera_for(&obj, ImageSize { width: 640, height: 640 });
    let surface =
        Surface::new(parse_obj(&obj, &MeshLimits::default()).unwrap(), SurfaceParams::default());
    let contours = extract_default_contours(&surface, &truth).unwrap();
    let identity = DeviationField::preset("identity").unwrap();
    let sketch = synthesize(
        &contours,
        &truth,
        &surface.mesh.normalization,
        &identity,
        &SynthParams::default(),
        3,
    )
    .sketch;
    let sketch_json = sketch.to_json().to_string();
    let subject = Subject { center: surface.mesh.normalization.center(), radius: 1.0 };
    let rotation = |c: &Camera| Pose::of_camera(c, &subject).unwrap().rotation;

    let fit =
        |form: Form| client().post(server.url("/v1/camera-fits")).multipart(form).send().unwrap();
    let uploaded = json(fit(Form::new()
        .part("mesh", part(obj.clone(), "spot.obj"))
        .part("sketch", part(sketch_json.clone(), "sketch.json"))));
    let camera = Camera::from_json(&uploaded["camera"]).unwrap();
    let error = rotation_angle_deg(rotation(&camera), rotation(&truth));
    assert!(error <= 3.0, "rotation error {error}°: {uploaded}");
    let found = uploaded["residual"].as_f64().unwrap();
    let true_residual =
        residual(&surface, &sketch, &truth, &FitParams::default(), &CancelFlag::never()).unwrap();
    assert!(found <= 1.1 * true_residual, "{found} vs the truth's {true_residual}");
    assert!(uploaded["confidence"].as_f64().is_some_and(|c| (0.0..=1.0).contains(&c)));
    assert!(uploaded["alternatives"].is_array() && uploaded["seconds"].as_f64().is_some());

    // The same fit from a stored mesh, and from a guessed direction.
    let mesh = json(
        client()
            .post(server.url("/v1/meshes"))
            .multipart(Form::new().part("mesh", part(obj.clone(), "spot.obj")))
            .send()
            .unwrap(),
    );
    let mesh_id = mesh["id"].as_str().unwrap().to_string();
    let stored = json(fit(Form::new()
        .text("mesh_id", mesh_id.clone())
        .text("view_direction", "0.6,0.4,1")
        .part("sketch", part(sketch_json.clone(), "sketch.json"))));
    let camera = Camera::from_json(&stored["camera"]).unwrap();
    assert!(rotation_angle_deg(rotation(&camera), rotation(&truth)) <= 3.0, "{stored}");

    // Bad fields: 422 naming them; the server stays healthy.
    let strokes: Vec<_> = sketch
        .strokes
        .iter()
        .map(|s| serde_json::json!({"path": s.points_px.iter().map(|p| [p.x, p.y]).collect::<Vec<_>>()}))
        .collect();
    let differ = serde_json::json!({"strokes": strokes}).to_string();
    for (what, form, mentions) in [
        (
            "an unknown projection",
            Form::new().text("mesh_id", mesh_id.clone()).text("projection", "fisheye"),
            "projection",
        ),
        (
            "a bad image size",
            Form::new().text("mesh_id", mesh_id.clone()).text("image", "12x"),
            "image",
        ),
        (
            "a zero view direction",
            Form::new().text("mesh_id", mesh_id.clone()).text("view_direction", "0,0,0"),
            "view_direction",
        ),
        ("an unknown mesh", Form::new().text("mesh_id", "0".repeat(64)), "mesh_id"),
    ] {
        let form = form.part("sketch", part(sketch_json.clone(), "sketch.json"));
        let detail = assert_problem(fit(form), 422, what);
        assert!(detail.contains(mentions), "{what}: {detail}");
    }
    let no_size =
        Form::new().text("mesh_id", mesh_id.clone()).part("sketch", part(differ.clone(), "d.json"));
    let detail = assert_problem(fit(no_size), 422, "a sketch without a size");
    assert!(detail.contains("image"), "{detail}");
    let sized = json(fit(Form::new()
        .text("mesh_id", mesh_id)
        .text("image", "640x640")
        .part("sketch", part(differ, "d.json"))));
    assert!(sized["residual"].as_f64().is_some(), "{sized}");
    server.assert_healthy("camera fits");
}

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
use human_perspective::io::sketch::Sketch;
use human_perspective::synth::{DeviationField, SynthParams, synthesize};
use reqwest::blocking::multipart::Form;
use service_common::*;

/// Spot, a camera framing it in a `side`² image, and the synthetic artist's sketch of it
/// there with no deviation (degradations on): the camera is the best one there is.
struct Drawn {
    obj: Vec<u8>,
    surface: Surface,
    truth: Camera,
    sketch: Sketch,
}

fn drawn_spot(side: u32, seed: u64) -> Drawn {
    let obj = mesh_bytes("spot");
    let truth = camera_for(&obj, ImageSize { width: side, height: side });
    let surface =
        Surface::new(parse_obj(&obj, &MeshLimits::default()).unwrap(), SurfaceParams::default());
    let contours = extract_default_contours(&surface, &truth).unwrap();
    let identity = DeviationField::preset("identity").unwrap();
    let norm = surface.mesh.normalization;
    let sketch =
        synthesize(&contours, &truth, &norm, &identity, &SynthParams::default(), seed).sketch;
    Drawn { obj, surface, truth, sketch }
}

/// The sketch as DifferSketching JSON: no image size.
fn without_size(sketch: &Sketch) -> String {
    let strokes: Vec<_> = sketch
        .strokes
        .iter()
        .map(|s| serde_json::json!({"path": s.points_px.iter().map(|p| [p.x, p.y]).collect::<Vec<_>>()}))
        .collect();
    serde_json::json!({"strokes": strokes}).to_string()
}

#[test]
fn a_camera_fit_finds_the_hidden_camera_and_bad_fields_are_named() {
    let dir = temp_dir("camera-fits");
    let server = Server::start(dir.path(), &[]);
    let Drawn { obj, surface, truth, sketch } = drawn_spot(640, 3);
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
    let differ = without_size(&sketch);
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

#[test]
fn a_training_job_without_a_camera_fits_one_first_and_keeps_the_fit() {
    let dir = temp_dir("auto-camera-job");
    let server = Server::start(dir.path(), &["--torch-threads", "1"]);
    let Drawn { obj, surface, truth, sketch } = drawn_spot(512, 9);
    let post =
        |form: Form| client().post(server.url("/v1/training-jobs")).multipart(form).send().unwrap();
    let job = json(post(
        Form::new()
            .part("mesh", part(obj.clone(), "spot.obj"))
            .part("sketch", part(sketch.to_json().to_string(), "sketch.json"))
            .text("config", QUICK_CONFIG),
    ));
    let id = job["id"].as_str().unwrap().to_string();
    let stages = std::cell::RefCell::new(Vec::<String>::new());
    let done = wait_job(&server, &id, std::time::Duration::from_secs(240), |job| {
        let mut stages = stages.borrow_mut();
        if let Some(stage) = job["stage"].as_str()
            && stages.last().is_none_or(|s| s != stage)
        {
            stages.push(stage.to_string());
        }
        finished(job)
    });
    let stages = stages.into_inner();
    assert_eq!(done["status"], "succeeded", "{done}\n{}", server.log());
    assert!(stages.iter().any(|s| s == "fitting_camera"), "stages seen: {stages:?}");
    let model = get_json(&server, &format!("/v1/models/{}", done["model_id"].as_str().unwrap()));
    let fit = &model["camera_fit"];
    assert!(fit["residual"].as_f64().is_some_and(|r| r > 0.0), "{model}");
    assert_eq!(fit["camera"], model["training_camera"], "the fit's camera is the training camera");
    let camera = Camera::from_json(&model["training_camera"]).unwrap();
    let subject = Subject { center: surface.mesh.normalization.center(), radius: 1.0 };
    let rotation = |c: &Camera| Pose::of_camera(c, &subject).unwrap().rotation;
    assert!(rotation_angle_deg(rotation(&camera), rotation(&truth)) <= 3.0, "{model}");

    // A given camera has no fit; `image` next to a given camera is refused.
    let given = json(post_job(&server, &spot_inputs(), None, QUICK_CONFIG));
    let done = wait_job(
        &server,
        given["id"].as_str().unwrap(),
        std::time::Duration::from_secs(240),
        finished,
    );
    let model = get_json(&server, &format!("/v1/models/{}", done["model_id"].as_str().unwrap()));
    assert!(model["camera_fit"].is_null(), "{model}");
    let inputs = spot_inputs();
    let refused = post(
        Form::new()
            .part("mesh", part(inputs.obj.clone(), "spot.obj"))
            .part("sketch", part(inputs.sketch.clone(), "sketch.svg"))
            .text("camera", inputs.camera.clone())
            .text("image", "512x512"),
    );
    let detail = assert_problem(refused, 400, "image with a given camera");
    assert!(detail.contains("image"), "{detail}");
    // A sketch without a size and no `image`: 422 at submission.
    let refused = post(
        Form::new()
            .part("mesh", part(obj, "spot.obj"))
            .part("sketch", part(without_size(&sketch), "d.json")),
    );
    let detail = assert_problem(refused, 422, "no image size");
    assert!(detail.contains("image"), "{detail}");
    server.assert_healthy("automatic-camera jobs");
}

#[test]
fn a_png_sketch_fits_its_camera_and_trains_a_model() {
    let dir = temp_dir("raster-sketch");
    let server = Server::start(dir.path(), &["--torch-threads", "1"]);
    let Drawn { obj, surface, truth, sketch } = drawn_spot(640, 3);
    let png = sketch.to_png(1.5).unwrap();
    let fitted = json(
        client()
            .post(server.url("/v1/camera-fits"))
            .multipart(
                Form::new()
                    .part("mesh", part(obj.clone(), "spot.obj"))
                    .part("sketch", part(png.clone(), "sketch.png")),
            )
            .send()
            .unwrap(),
    );
    let camera = Camera::from_json(&fitted["camera"]).unwrap();
    let subject = Subject { center: surface.mesh.normalization.center(), radius: 1.0 };
    let rotation = |c: &Camera| Pose::of_camera(c, &subject).unwrap().rotation;
    let error = rotation_angle_deg(rotation(&camera), rotation(&truth));
    assert!(error <= 3.0, "rotation error {error}° from the PNG: {fitted}");

    let job = json(
        client()
            .post(server.url("/v1/training-jobs"))
            .multipart(
                Form::new()
                    .part("mesh", part(obj, "spot.obj"))
                    .part("sketch", part(png, "sketch.png"))
                    .text("camera", truth.to_json().to_string())
                    .text("config", QUICK_CONFIG),
            )
            .send()
            .unwrap(),
    );
    let id = job["id"].as_str().unwrap_or_else(|| panic!("{job}")).to_string();
    let done = wait_job(&server, &id, std::time::Duration::from_secs(240), finished);
    assert_eq!(done["status"], "succeeded", "{done}\n{}", server.log());
    server.assert_healthy("raster sketches");
}

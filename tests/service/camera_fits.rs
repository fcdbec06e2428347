//! `POST /v1/camera-fits` (issue 12) through the running server: a sketch drawn in a hidden
//! camera gives that camera back (uploaded mesh or `mesh_id`), and bad fields are 4xx
//! naming them.

use crate::common::*;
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

    // Bad fields named: a parameter is a 400, a document (the mesh) a 422; the server stays
    // healthy.
    let differ = without_size(&sketch);
    for (what, form, status, mentions) in [
        (
            "an unknown projection",
            Form::new().text("mesh_id", mesh_id.clone()).text("projection", "fisheye"),
            400,
            "projection",
        ),
        (
            "a bad image size",
            Form::new().text("mesh_id", mesh_id.clone()).text("image", "12x"),
            400,
            "image",
        ),
        (
            "a zero view direction",
            Form::new().text("mesh_id", mesh_id.clone()).text("view_direction", "0,0,0"),
            400,
            "view_direction",
        ),
        ("an unknown mesh", Form::new().text("mesh_id", "0".repeat(64)), 422, "mesh_id"),
    ] {
        let form = form.part("sketch", part(sketch_json.clone(), "sketch.json"));
        let detail = assert_problem(fit(form), status, what);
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
    // The training camera is the fit's, refined by the training objective (issue 25).
    let camera = Camera::from_json(&model["training_camera"]).unwrap();
    let fitted = Camera::from_json(&fit["camera"]).unwrap();
    let turned = model["metrics"]["camera_refinement"][0]["rotation_deg"].as_f64().unwrap();
    let between =
        human_perspective::learning::camera_refinement::rotation_between_deg(&fitted, &camera);
    assert!((turned - between).abs() < 1e-6, "{turned} {between}");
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

/// Issue 25 through the server: a mesh keeps the up axis of its upload (another one for
/// the same bytes is a 409; a bad one a 422), a job's model carries it with its `warnings`,
/// a camera fit returns the field of view's interval and its warnings, and a fit with the
/// field of view given keeps it.
#[test]
fn up_axes_fields_of_view_and_warnings_through_the_server() {
    let dir = temp_dir("up-axes");
    let server = Server::start(dir.path(), &[]);
    let Drawn { obj, sketch, .. } = drawn_spot(512, 4);
    let upload = |up: Option<&str>| {
        let mut form = Form::new().part("mesh", part(obj.clone(), "spot.obj"));
        if let Some(up) = up {
            form = form.text("up", up.to_string());
        }
        client().post(server.url("/v1/meshes")).multipart(form).send().unwrap()
    };
    let first = upload(Some("+z"));
    assert_eq!(first.status(), 201);
    let mesh = json(first);
    assert_eq!(mesh["up_axis"], "+z", "{mesh}");
    let id = mesh["id"].as_str().unwrap().to_string();
    // The same bytes: as they are without `up` or with the same one, 409 with another.
    assert_eq!(json(upload(None))["up_axis"], "+z");
    assert_eq!(upload(Some("0,0,1")).status(), 200);
    let detail = assert_problem(upload(Some("+y")), 409, "another up axis");
    assert!(detail.contains("+z") && detail.contains("first upload"), "{detail}");
    let detail = assert_problem(upload(Some("sideways")), 400, "a bad up axis");
    assert!(detail.contains("up") && detail.contains("sideways"), "{detail}");

    // A camera fit: the interval and the warnings; with a given field of view, kept.
    let sketch_json = sketch.to_json().to_string();
    let fit = |extra: &[(&str, &str)]| {
        let mut form = Form::new()
            .text("mesh_id", id.clone())
            .part("sketch", part(sketch_json.clone(), "sketch.json"));
        for (k, v) in extra {
            form = form.text(k.to_string(), v.to_string());
        }
        client().post(server.url("/v1/camera-fits")).multipart(form).send().unwrap()
    };
    let free = json(fit(&[]));
    let [lo, hi] = [0, 1].map(|i| free["fov_interval_deg"][i].as_f64().unwrap());
    assert!(lo <= hi && lo >= 10.0 && hi <= 80.0, "{free}");
    assert!(free["warnings"].is_array() && free["fov_profile"].is_array(), "{free}");
    let fixed = json(fit(&[("fov_y_deg", "33")]));
    let camera = Camera::from_json(&fixed["camera"]).unwrap();
    assert!((camera.fov_y_deg().unwrap() - 33.0).abs() < 1e-9, "{fixed}");
    assert!(fixed.get("fov_interval_deg").is_none(), "{fixed}");
    assert_problem(fit(&[("fov_y_deg", "200")]), 400, "a field of view out of range");
    assert_problem(
        fit(&[("fov_y_deg", "30"), ("projection", "orthographic")]),
        400,
        "a field of view for an orthographic camera",
    );

    // A job on the stored mesh: `up` belongs to an upload; the model keeps the mesh's.
    let inputs = spot_inputs();
    let config = r#"{"initial": {"iterations": 30}, "augmentation": {"enabled": false}}"#;
    let with_up = Form::new()
        .text("mesh_id", id.clone())
        .text("up", "+y")
        .part("sketch", part(inputs.sketch.clone(), "sketch.svg"))
        .text("camera", inputs.camera.clone());
    let response =
        client().post(server.url("/v1/training-jobs")).multipart(with_up).send().unwrap();
    assert_problem(response, 400, "up with mesh_id");
    let job = json(post_job(&server, &inputs, Some(&id), config));
    let job_id = job["id"].as_str().unwrap();
    let done = wait_job(&server, job_id, std::time::Duration::from_secs(120), finished);
    assert_eq!(done["status"], "succeeded", "{done}");
    let model = get_json(&server, &format!("/v1/models/{}", done["model_id"].as_str().unwrap()));
    assert_eq!(model["up_axis"], "+z", "{model}");
    assert!(model["warnings"].is_array(), "{model}");
}

/// Issue 25: a job learns from several sketches of its mesh (the same artist, other views),
/// each with its camera or `auto`; the automatic ones are fitted with the given perspective
/// camera's field of view. Bad mixes of sketches and cameras are 400s naming them.
#[test]
fn a_job_learns_from_several_sketches_with_given_and_fitted_cameras() {
    let dir = temp_dir("several-sketches");
    let server = Server::start(dir.path(), &[]);
    let Drawn { obj, surface, truth, sketch } = drawn_spot(512, 5);
    let norm = surface.mesh.normalization;
    let turned = truth.with_view_offset(40.0, 0.0, norm.center(), surface.mesh.up.vector());
    let contours = extract_default_contours(&surface, &turned).unwrap();
    let identity = DeviationField::preset("identity").unwrap();
    let second =
        synthesize(&contours, &turned, &norm, &identity, &SynthParams::default(), 6).sketch;
    let (first, second) = (sketch.to_json().to_string(), second.to_json().to_string());
    let camera = truth.to_json().to_string();
    let config = r#"{"initial": {"iterations": 30}, "augmentation": {"enabled": false}}"#;
    let post = |sketches: &[&String], cameras: &[&str], extra: &[(&str, &str)]| {
        let mut form = Form::new().part("mesh", part(obj.clone(), "spot.obj"));
        for (i, s) in sketches.iter().enumerate() {
            form = form.part("sketch", part(s.to_string(), &format!("sketch-{i}.json")));
        }
        for c in cameras {
            form = form.text("camera", c.to_string());
        }
        for (k, v) in extra {
            form = form.text(k.to_string(), v.to_string());
        }
        form = form.text("config", config);
        client().post(server.url("/v1/training-jobs")).multipart(form).send().unwrap()
    };
    let detail = assert_problem(post(&[&first, &second], &[&camera], &[]), 400, "one camera");
    assert!(detail.contains("one camera per sketch"), "{detail}");
    let five = [&first; 5];
    let detail = assert_problem(post(&five, &[], &[]), 400, "five sketches");
    assert!(detail.contains("`sketch`") && detail.contains("4"), "{detail}");
    let both = [camera.as_str(), camera.as_str()];
    let detail =
        assert_problem(post(&[&first, &second], &both, &[("fov_y_deg", "30")]), 400, "fit field");
    assert!(detail.contains("fov_y_deg"), "{detail}");
    let detail = assert_problem(post(&[&first, &second], &[&camera, "{}"], &[]), 422, "bad camera");
    assert!(detail.contains("camera"), "{detail}");

    let job = json(post(&[&first, &second], &[&camera, "auto"], &[]));
    let job_id = job["id"].as_str().unwrap();
    let done = wait_job(&server, job_id, std::time::Duration::from_secs(180), finished);
    assert_eq!(done["status"], "succeeded", "{done}");
    let model = get_json(&server, &format!("/v1/models/{}", done["model_id"].as_str().unwrap()));
    let metrics = &model["metrics"];
    assert_eq!(metrics["pairs"].as_array().map(Vec::len), Some(2), "{metrics}");
    // The model's training camera is the given one; the second was fitted at its lens
    // (and refined by the training, which moves the pose only).
    let training = Camera::from_json(&model["training_camera"]).unwrap();
    assert!((training.fov_y_deg().unwrap() - truth.fov_y_deg().unwrap()).abs() < 1e-9);
    let file = format!("/v1/models/{}/file", done["model_id"].as_str().unwrap());
    let bytes = client().get(server.url(&file)).send().unwrap().bytes().unwrap();
    let loaded = human_perspective::api::load_model(&bytes, &MeshLimits::default()).unwrap();
    let other = &loaded.metadata.other_views;
    assert_eq!(other.len(), 1, "{other:?}");
    let fitted = Camera::from_json(&other[0]["camera"]).unwrap();
    assert!((fitted.fov_y_deg().unwrap() - truth.fov_y_deg().unwrap()).abs() < 1e-6, "{fitted:?}");
    let subject = Subject { center: norm.center(), radius: 1.0 };
    let rotation = |c: &Camera| Pose::of_camera(c, &subject).unwrap().rotation;
    let error = rotation_angle_deg(rotation(&turned), rotation(&fitted));
    assert!(error <= 3.0, "the second sketch's camera is {error:.2}° from its truth");
}

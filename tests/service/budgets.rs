//! Work budgets through the running server (issue 11): each small hostile input gets a clear
//! 4xx or a bounded success, the server answers `/healthz` after each, and its peak resident
//! memory stays bounded. The inputs are the ones the issue measured (30 000 duplicate faces,
//! far SVG curves, a 0.01° camera, a ±1e6 triangle); the bounds are on status and memory.

use crate::hostile;

use std::time::Duration;

use crate::common::*;
use hostile::*;
use human_perspective::io::camera::ImageSize;
use reqwest::blocking::multipart;
use serde_json::{Value, json};

fn upload_mesh(server: &Server, obj: &str) -> Value {
    let form = multipart::Form::new().part("mesh", part(obj.as_bytes().to_vec(), "m.obj"));
    let response = client().post(server.url("/v1/meshes")).multipart(form).send().unwrap();
    assert!(response.status().is_success(), "upload: {}", response.status());
    json(response)
}

#[test]
fn hostile_small_inputs_get_a_4xx_or_a_bounded_answer_and_the_server_stays_up() {
    let dir = temp_dir("budgets");
    let server = Server::start(dir.path(), &[]);
    let http = client();
    let inputs = spot_inputs();

    // A model to render with: quick training on spot.
    let job = json(post_job(&server, &inputs, None, QUICK_CONFIG));
    let job_id = job["id"].as_str().unwrap().to_string();
    let job = wait_job(&server, &job_id, Duration::from_secs(180), finished);
    assert_eq!(job["status"], "succeeded", "{job}\n{}", server.log());
    let model_id = job["model_id"].as_str().unwrap().to_string();

    // Meshes rendered via mesh_id in the model's training camera.
    for (name, obj) in [
        ("30 000 duplicate faces", duplicate_faces_obj(30_000)),
        ("a fan of 30 000 faces on one edge", fan_obj(30_000)),
        ("30 000 faces with one centroid", same_centroid_obj(30_000)),
        ("a ±1e6 triangle", "v -1e6 -1e6 0\nv 1e6 -1e6 0\nv 0 1e6 1e6\nf 1 2 3\n".to_string()),
    ] {
        let mesh = upload_mesh(&server, &obj);
        let mesh_id = mesh["id"].as_str().unwrap();
        let response = http
            .get(server.url(&format!("/v1/models/{model_id}/render?mesh_id={mesh_id}")))
            .send()
            .unwrap();
        let status = response.status().as_u16();
        match status {
            200 => {
                let svg = response.text().unwrap();
                assert!(svg.contains("<svg"), "{name}");
            }
            422 => {
                let detail = assert_problem(response, 422, name);
                assert!(detail.contains("max_samples"), "{name}: {detail}");
            }
            other => panic!("{name}: status {other}: {}", response.text().unwrap_or_default()),
        }
        server.assert_healthy(name);
    }

    // Cameras that zoom in without bound.
    let camera: Value = serde_json::from_str(&inputs.camera).unwrap();
    let render_with = |camera: Value| {
        http.post(server.url(&format!("/v1/models/{model_id}/render")))
            .json(&json!({ "camera": camera }))
            .send()
            .unwrap()
    };
    for fov in [0.01, 0.0001] {
        let mut narrow = camera.clone();
        narrow["projection"]["fov_y_deg"] = json!(fov);
        let detail = assert_problem(render_with(narrow), 422, "narrow field of view");
        assert!(detail.contains("projection.fov_y_deg"), "{detail}");
        server.assert_healthy("a narrow field of view");
    }
    let mut zoomed = camera.clone();
    zoomed["projection"] =
        json!({ "type": "orthographic", "half_height": 1e-5, "near": 0.0, "far": 100.0 });
    let detail = assert_problem(render_with(zoomed), 422, "tiny orthographic window");
    assert!(detail.contains("max_samples"), "{detail}");
    server.assert_healthy("a tiny orthographic window");

    // Sketches whose curves or points lie far outside the image, as training jobs.
    for (name, sketch, file) in [
        ("far cubics", far_cubics_svg(5_000), "s.svg"),
        ("a far quadratic", FAR_QUAD_SVG.to_string(), "s.svg"),
        ("far stroke JSON points", far_points_json(), "s.json"),
    ] {
        let form = multipart::Form::new()
            .part("sketch", part(sketch, file))
            .part("mesh", part(inputs.obj.clone(), "mesh.obj"))
            .text("camera", inputs.camera.clone())
            .text("config", QUICK_CONFIG.to_string());
        let response = http.post(server.url("/v1/training-jobs")).multipart(form).send().unwrap();
        let detail = assert_problem(response, 422, name);
        assert!(detail.contains("max_outside_images"), "{name}: {detail}");
        server.assert_healthy(name);
    }

    eprintln!("server peak RSS: {:.0} MiB", server.peak_rss_mib());
}

/// Issue 27: the prepared-mesh cache was bounded by a count, so fourteen 1M-face meshes kept
/// ~270 MB each resident. It is bounded by bytes now: meshes drawn one after another stay
/// within `--mesh-cache-bytes`, the least recently used going first, and a mesh larger than
/// the whole bound is drawn without being kept.
#[test]
fn the_mesh_cache_is_bounded_by_bytes() {
    let dir = temp_dir("mesh-cache-bytes");
    let bound = 6_000_000.0;
    let server = Server::start(dir.path(), &["--mesh-cache-bytes", "6000000"]);
    let draw = |name: &str| {
        let obj = mesh_bytes(name);
        let camera = camera_for(&obj, ImageSize { width: 800, height: 600 }).to_json();
        let form = multipart::Form::new().part("mesh", part(obj, "mesh.obj"));
        let mesh = json(client().post(server.url("/v1/meshes")).multipart(form).send().unwrap());
        let body = serde_json::json!({"mesh_id": mesh["id"], "camera": camera});
        let response = client().post(server.url("/v1/contours")).json(&body).send().unwrap();
        assert_eq!(response.status(), 200, "{name}: {}", response.text().unwrap_or_default());
        (metric(&server, "hp_mesh_cache_bytes"), metric(&server, "hp_cached_meshes"))
    };
    let mut peak: f64 = 0.0;
    let mut kept = Vec::new();
    for name in ["spot", "teapot", "cow", "fandisk", "suzanne", "spot"] {
        let (bytes, meshes) = draw(name);
        assert!(bytes <= bound, "{name}: {bytes} cached bytes over the bound of {bound}");
        peak = peak.max(bytes);
        kept.push(meshes);
    }
    println!("mesh cache: peak {peak} bytes, meshes kept after each: {kept:?}");
    assert!(peak > bound / 3.0, "the bound was reached for: peak {peak}");
    assert!(kept.iter().any(|&n| n < 5.0), "meshes were evicted: {kept:?}");
    // The bunny (69k faces, ~20 MB prepared) is larger than the whole bound: drawn, not kept.
    let before = metric(&server, "hp_mesh_cache_bytes");
    let (after, _) = draw("stanford-bunny");
    assert_eq!(after, before, "a mesh larger than the bound is not cached");
    server.assert_healthy("meshes drawn past the cache's bound");
}

//! Work budgets through the running server (issue 11): each small hostile input gets a clear
//! 4xx or a bounded success, the server answers `/healthz` after each, and its peak resident
//! memory stays bounded. The inputs are the ones the issue measured (30 000 duplicate faces,
//! far SVG curves, a 0.01° camera, a ±1e6 triangle); the bounds are on status and memory.

mod service_common;

use std::time::Duration;

use reqwest::blocking::multipart;
use serde_json::{Value, json};
use service_common::*;

/// Peak resident memory of `pid` (VmHWM), bytes.
fn peak_rss_bytes(pid: u32) -> u64 {
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).unwrap();
    let line = status.lines().find(|l| l.starts_with("VmHWM:")).expect("VmHWM in status");
    let kb: u64 = line.split_whitespace().nth(1).unwrap().parse().unwrap();
    kb * 1024
}

fn assert_healthy(server: &Server, after: &str) {
    let response = client().get(server.url("/healthz")).send();
    let ok = response.as_ref().is_ok_and(|r| r.status() == 200);
    assert!(ok, "/healthz after {after}: {response:?}\n{}", server.log());
}

fn upload_mesh(server: &Server, obj: &str) -> Value {
    let form = multipart::Form::new().part("mesh", part(obj.as_bytes().to_vec(), "m.obj"));
    let response = client().post(server.url("/v1/meshes")).multipart(form).send().unwrap();
    assert!(response.status().is_success(), "upload: {}", response.status());
    json(response)
}

/// 3 vertices and `copies` copies of `f 1 2 3`.
fn duplicate_faces_obj(copies: usize) -> String {
    let mut obj = String::from("v 0 0 0\nv 1 0 0\nv 0 1 0\n");
    obj.push_str(&"f 1 2 3\n".repeat(copies));
    obj
}

/// `count` distinct triangles sharing one edge.
fn fan_obj(count: usize) -> String {
    let mut obj = String::from("v 0 0 0\nv 0 0 1\n");
    for k in 0..count {
        let a = k as f64 * std::f64::consts::TAU / count as f64;
        obj.push_str(&format!("v {} {} 0.5\n", a.cos(), a.sin()));
    }
    for k in 0..count {
        obj.push_str(&format!("f 1 2 {}\n", k + 3));
    }
    obj
}

/// `count` distinct triangles with one centroid: `(p, z − p, −z)`.
fn same_centroid_obj(count: usize) -> String {
    let mut obj = String::from("v 0 0 -1\n");
    for k in 0..count {
        let a = k as f64 * std::f64::consts::TAU / count as f64;
        let (x, y) = (a.cos(), a.sin());
        obj.push_str(&format!("v {x} {y} 0\nv {} {} 1\n", -x, -y));
    }
    for k in 0..count {
        obj.push_str(&format!("f {} {} 1\n", 2 * k + 2, 2 * k + 3));
    }
    obj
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
        assert_healthy(&server, name);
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
        assert_healthy(&server, "a narrow field of view");
    }
    let mut zoomed = camera.clone();
    zoomed["projection"] =
        json!({ "type": "orthographic", "half_height": 1e-5, "near": 0.0, "far": 100.0 });
    let detail = assert_problem(render_with(zoomed), 422, "tiny orthographic window");
    assert!(detail.contains("max_samples"), "{detail}");
    assert_healthy(&server, "a tiny orthographic window");

    // Sketches whose curves or points lie far outside the image, as training jobs.
    let far_cubics = format!(
        concat!(
            r#"<svg xmlns="http://www.w3.org/2000/svg" width="512" height="512">"#,
            r#"<path d="M 0 0 {}" stroke="black" fill="none"/></svg>"#
        ),
        "c 1e6 1e6 -1e6 -1e6 1 1 ".repeat(5_000)
    );
    let far_quad = concat!(
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="512" height="512">"#,
        r#"<path d="M 0 0 Q 9e6 9e6 0 0 T 1 1 T 2 2" stroke="black" fill="none"/></svg>"#
    );
    let far_json = json!({
        "image": { "width": 512, "height": 512 },
        "strokes": [{ "points": [[10, 10], [9e6, 9e6], [20, 20]] }]
    })
    .to_string();
    for (name, sketch, file) in [
        ("far cubics", far_cubics, "s.svg"),
        ("a far quadratic", far_quad.to_string(), "s.svg"),
        ("far stroke JSON points", far_json, "s.json"),
    ] {
        let form = multipart::Form::new()
            .part("sketch", part(sketch, file))
            .part("mesh", part(inputs.obj.clone(), "mesh.obj"))
            .text("camera", inputs.camera.clone())
            .text("config", QUICK_CONFIG.to_string());
        let response = http.post(server.url("/v1/training-jobs")).multipart(form).send().unwrap();
        let detail = assert_problem(response, 422, name);
        assert!(detail.contains("max_outside_images"), "{name}: {detail}");
        assert_healthy(&server, name);
    }

    let peak = peak_rss_bytes(server.child.id());
    assert!(peak < 1_500_000_000, "peak RSS {} MB", peak / 1_000_000);
    eprintln!("server peak RSS: {} MB", peak / 1_000_000);
}

//! Hostile and broken input: each a clean 4xx problem+json with a precise detail, nothing
//! stored, and the server healthy afterwards. Also bearer-token auth.

mod service_common;

use reqwest::blocking::multipart::Form;
use service_common::*;

#[test]
fn bad_input_is_a_clean_4xx() {
    let dir = temp_dir("hostile");
    let server = Server::start(dir.path(), &["--max-body-bytes", "2000000", "--max-mesh-bytes", "1000000", "--max-sketch-bytes", "200000"]);
    let http = client();
    let inputs = spot_inputs();
    let mesh_form = |bytes: Vec<u8>| Form::new().part("mesh", part(bytes, "m.obj"));
    let post_mesh = |form: Form| http.post(server.url("/v1/meshes")).multipart(form).send().unwrap();

    // Meshes.
    let d = assert_problem(post_mesh(mesh_form(b"v 0 0 0\nv 1 0 0\nf 1 2 3\n".to_vec())), 422, "face index out of range");
    assert!(d.contains("vertex 3") || d.contains("refers to vertex"), "{d}");
    let truncated = inputs.obj[..inputs.obj.len() / 2].to_vec();
    let cut = String::from_utf8_lossy(&truncated).rfind('\n').unwrap();
    let mut truncated = truncated[..cut].to_vec();
    truncated.extend_from_slice(b"\nf 1 2");
    assert_problem(post_mesh(mesh_form(truncated)), 422, "truncated OBJ");
    let d = assert_problem(post_mesh(mesh_form(vec![0xff, 0xfe, 0, 1, 2, 3])), 422, "binary mesh");
    assert!(d.contains("not OBJ text"), "{d}");
    assert_problem(post_mesh(mesh_form(b"v 1e999 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n".to_vec())), 422, "non-finite vertex");
    let big_mesh: Vec<u8> = b"v 0 0 0\n".iter().copied().cycle().take(1_500_000).collect();
    let d = assert_problem(post_mesh(mesh_form(big_mesh)), 413, "mesh over the mesh limit");
    assert!(d.contains("limit"), "{d}");
    let huge: Vec<u8> = vec![b'#'; 3_000_000];
    assert_problem(post_mesh(mesh_form(huge)), 413, "body over the body limit");
    assert_problem(post_mesh(Form::new().text("other", "x")), 400, "unknown field");
    assert_problem(post_mesh(Form::new()), 400, "missing field");
    assert_problem(http.post(server.url("/v1/meshes")).header("content-type", "application/json").body("{}").send().unwrap(), 415, "JSON instead of multipart");
    let raw = "--X\r\nContent-Disposition: form-data; name=\"mesh\"; filename=\"m.obj\"\r\n\r\nv 0 0 0\n";
    let d = assert_problem(http.post(server.url("/v1/meshes")).header("content-type", "multipart/form-data; boundary=X").body(raw).send().unwrap(), 400, "truncated multipart");
    assert!(d.contains("multipart"), "{d}");

    // Training jobs.
    let job = |f: &dyn Fn(Form) -> Form| {
        let form = Form::new()
            .part("mesh", part(inputs.obj.clone(), "m.obj"))
            .part("sketch", part(inputs.sketch.clone(), "s.svg"))
            .text("camera", inputs.camera.clone());
        http.post(server.url("/v1/training-jobs")).multipart(f(form)).send().unwrap()
    };
    let with = |name: &'static str, value: &'static str| move |form: Form| form.text(name, value);
    let form_without = |skip: &'static str| {
        move |_: Form| {
            let mut form = Form::new();
            if skip != "mesh" {
                form = form.part("mesh", part(inputs.obj.clone(), "m.obj"));
            }
            if skip != "sketch" {
                form = form.part("sketch", part(inputs.sketch.clone(), "s.svg"));
            }
            if skip != "camera" {
                form = form.text("camera", inputs.camera.clone());
            }
            form
        }
    };
    for skip in ["mesh", "sketch", "camera"] {
        let d = assert_problem(job(&form_without(skip)), 400, skip);
        assert!(d.contains(skip), "{skip}: {d}");
    }
    let bad_svg = |_: Form| Form::new().part("mesh", part(inputs.obj.clone(), "m.obj")).part("sketch", part("<svg><path d=\"M 0 0 L", "s.svg")).text("camera", inputs.camera.clone());
    let d = assert_problem(job(&bad_svg), 422, "malformed SVG");
    assert!(d.starts_with("sketch"), "{d}");
    let d = assert_problem(job(&|f: Form| f.text("config", r#"{"initial": {"iterations": 1000000000}}"#)), 422, "absurd iterations");
    assert!(d.contains("iterations"), "{d}");
    let d = assert_problem(job(&with("config", r#"{"learning_speed": 3}"#)), 422, "unknown config field");
    assert!(d.contains("learning_speed"), "{d}");
    assert_problem(job(&with("config", "{not json")), 422, "config not JSON");
    assert_problem(job(&with("mesh_id", "0000000000000000000000000000000000000000000000000000000000000000")), 400, "mesh and mesh_id");
    let camera_form = |camera: &'static str| {
        move |_: Form| Form::new().part("mesh", part(inputs.obj.clone(), "m.obj")).part("sketch", part(inputs.sketch.clone(), "s.svg")).text("camera", camera)
    };
    let d = assert_problem(job(&camera_form("{\"image\": ")), 422, "camera JSON truncated");
    assert!(d.contains("camera"), "{d}");
    let d = assert_problem(job(&camera_form(r#"{"image": {"width": -5, "height": 10}, "view": {}, "projection": {}}"#)), 422, "camera with bad fields");
    assert!(d.contains("camera"), "{d}");
    let sketch_only = |_: Form| Form::new().text("mesh_id", "../../etc/passwd").part("sketch", part(inputs.sketch.clone(), "s.svg")).text("camera", inputs.camera.clone());
    assert_problem(job(&sketch_only), 422, "path-like mesh_id");
    let big_sketch = |_: Form| {
        Form::new().part("mesh", part(inputs.obj.clone(), "m.obj")).part("sketch", part(vec![b' '; 300_000], "s.svg")).text("camera", inputs.camera.clone())
    };
    assert_problem(job(&big_sketch), 413, "sketch over the sketch limit");

    // Lists and ids.
    for (path, status) in [
        ("/v1/training-jobs?limit=-1", 400),
        ("/v1/training-jobs?limit=100000", 400),
        ("/v1/training-jobs?status=exploded", 400),
        ("/v1/training-jobs?cursor=abc", 400),
        ("/v1/meshes?limit=ten", 400),
        ("/v1/meshes?colour=red", 400),
        ("/v1/models/..%2F..%2Fetc%2Fpasswd", 404),
        ("/v1/meshes/%2e%2e%2fx", 404),
        ("/v1/training-jobs/not-a-uuid", 404),
        ("/v1/models/00000000-0000-0000-0000-000000000000", 404),
        ("/v1/models/00000000-0000-0000-0000-000000000000/file", 404),
        ("/v1/nothing-here", 404),
    ] {
        assert_problem(http.get(server.url(path)).send().unwrap(), status, path);
    }
    assert_problem(http.put(server.url("/v1/meshes")).body("x").send().unwrap(), 405, "PUT");

    // Models: import garbage and truncated files.
    let import = |bytes: Vec<u8>| http.post(server.url("/v1/models")).multipart(Form::new().part("model", part(bytes, "m.hpm"))).send().unwrap();
    let d = assert_problem(import(b"definitely not a model".to_vec()), 422, "not a model");
    assert!(d.contains("HPM1"), "{d}");
    let d = assert_problem(import(b"HPM1\n\x05\x00".to_vec()), 422, "truncated model");
    assert!(d.contains("truncated"), "{d}");

    // Renders with absurd parameters (a real model is needed to get past the id).
    let done = wait_job(&server, json(job(&|f: Form| f.text("config", QUICK_CONFIG)))["id"].as_str().unwrap(), std::time::Duration::from_secs(180), finished);
    assert_eq!(done["status"], "succeeded", "{done}");
    let model = done["model_id"].as_str().unwrap();
    for (query, status) in [
        ("azimuth_deg=1e308", 400),
        ("azimuth_deg=NaN", 400),
        ("azimuth_deg=inf", 400),
        ("elevation_deg=-361", 400),
        ("azimuth_deg=north", 400),
        ("format=png", 400),
        ("layers=shadows", 400),
        ("layers=", 400),
        ("mesh_id=..%2Fx", 404),
        ("mesh_id=1111111111111111111111111111111111111111111111111111111111111111", 404),
        ("zoom=3", 400),
    ] {
        let d = assert_problem(http.get(server.url(&format!("/v1/models/{model}/render?{query}"))).send().unwrap(), status, query);
        assert!(!d.is_empty());
    }
    let render_post = |content_type: &str, body: &str| http.post(server.url(&format!("/v1/models/{model}/render"))).header("content-type", content_type).body(body.to_string()).send().unwrap();
    assert_problem(render_post("text/plain", "{}"), 415, "render POST as text");
    assert_problem(render_post("application/json", "{\"camera\": "), 400, "render POST truncated JSON");
    assert_problem(render_post("application/json", "{}"), 422, "render POST without a camera");
    assert_problem(render_post("application/json", r#"{"camera": {"image": 3}}"#), 422, "render POST bad camera");
    assert_problem(render_post("application/json", r#"{"camera": {}, "azimuth_deg": "left"}"#), 422, "render POST wrong type");

    // Healthy, and nothing from the bad requests was stored.
    assert_eq!(get_json(&server, "/healthz")["status"], "ok");
    let meshes = get_json(&server, "/v1/meshes");
    assert_eq!(meshes["items"].as_array().unwrap().len(), 1, "only the good upload's mesh: {meshes}");
    assert_eq!(get_json(&server, "/v1/training-jobs")["items"].as_array().unwrap().len(), 1);
    assert_eq!(get_json(&server, "/v1/models")["items"].as_array().unwrap().len(), 1);
}

#[test]
fn bearer_token_guards_every_v1_route() {
    let dir = temp_dir("auth");
    let server = Server::start(dir.path(), &["--api-token", "s3cret"]);
    let http = client();
    for path in ["/v1/meshes", "/v1/models", "/v1/training-jobs", "/v1/models/00000000-0000-0000-0000-000000000000/render"] {
        let response = http.get(server.url(path)).send().unwrap();
        assert_eq!(response.headers().get("www-authenticate").map(|v| v.to_str().unwrap().starts_with("Bearer")), Some(true), "{path}");
        assert_problem(response, 401, path);
        assert_problem(http.get(server.url(path)).bearer_auth("wrong").send().unwrap(), 401, path);
    }
    assert_eq!(http.get(server.url("/v1/meshes")).bearer_auth("s3cret").send().unwrap().status(), 200);
    assert_eq!(http.get(server.url("/healthz")).send().unwrap().status(), 200, "health needs no token");
}

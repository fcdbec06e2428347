//! Hostile and broken input: each a clean 4xx problem+json with a precise detail, nothing
//! stored, and the server healthy afterwards. Also bearer-token auth.

use crate::raster;

use crate::common::*;
use reqwest::blocking::multipart::Form;

/// Posts a multipart body of `bytes` over a raw socket, reading the answer while it writes:
/// the server answers 413 and closes before the client has sent everything, which HTTP
/// client libraries report as a send error instead of the response.
fn oversized_post(server: &Server, path: &str, bytes: usize) -> String {
    use std::io::{Read, Write};
    let addr = server.base.trim_start_matches("http://").to_string();
    let mut stream = std::net::TcpStream::connect(&addr).unwrap();
    let mut reader = stream.try_clone().unwrap();
    let reading = std::thread::spawn(move || {
        let mut got = Vec::new();
        let mut buf = [0u8; 4096];
        while let Ok(n) = reader.read(&mut buf) {
            if n == 0 {
                break;
            }
            got.extend_from_slice(&buf[..n]);
        }
        String::from_utf8_lossy(&got).to_string()
    });
    let head = "--B\r\nContent-Disposition: form-data; name=\"mesh\"; filename=\"m.obj\"\r\n\r\n";
    let tail = "\r\n--B--\r\n";
    let length = head.len() + bytes + tail.len();
    let _ = write!(
        stream,
        "POST {path} HTTP/1.1\r\nHost: {addr}\r\n\
         Content-Type: multipart/form-data; boundary=B\r\n\
         Content-Length: {length}\r\nConnection: close\r\n\r\n{head}"
    );
    let chunk = vec![b'#'; 64 * 1024];
    let mut sent = 0;
    while sent < bytes {
        let n = chunk.len().min(bytes - sent);
        if stream.write_all(&chunk[..n]).is_err() {
            break;
        }
        sent += n;
    }
    let _ = stream.write_all(tail.as_bytes());
    let _ = stream.shutdown(std::net::Shutdown::Write);
    reading.join().unwrap()
}

#[test]
fn bad_input_is_a_clean_4xx() {
    let dir = temp_dir("hostile");
    let server = Server::start(
        dir.path(),
        &[
            "--max-body-bytes",
            "2000000",
            "--max-mesh-bytes",
            "1000000",
            "--max-sketch-bytes",
            "200000",
        ],
    );
    let http = client();
    let inputs = spot_inputs();
    let mesh_form = |bytes: Vec<u8>| Form::new().part("mesh", part(bytes, "m.obj"));
    let post_mesh =
        |form: Form| http.post(server.url("/v1/meshes")).multipart(form).send().unwrap();

    // Meshes.
    let d = assert_problem(
        post_mesh(mesh_form(b"v 0 0 0\nv 1 0 0\nf 1 2 3\n".to_vec())),
        422,
        "face index out of range",
    );
    assert!(d.contains("index 3 is out of range"), "{d}");
    let truncated = inputs.obj[..inputs.obj.len() / 2].to_vec();
    let cut = String::from_utf8_lossy(&truncated).rfind('\n').unwrap();
    let mut truncated = truncated[..cut].to_vec();
    truncated.extend_from_slice(b"\nf 1 2");
    assert_problem(post_mesh(mesh_form(truncated)), 422, "truncated OBJ");
    let d = assert_problem(post_mesh(mesh_form(vec![0xff, 0xfe, 0, 1, 2, 3])), 422, "binary mesh");
    assert!(d.contains("not OBJ text"), "{d}");
    assert_problem(
        post_mesh(mesh_form(b"v 1e999 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n".to_vec())),
        422,
        "non-finite vertex",
    );
    let big_mesh: Vec<u8> = b"v 0 0 0\n".iter().copied().cycle().take(1_500_000).collect();
    let d = assert_problem(post_mesh(mesh_form(big_mesh)), 413, "mesh over the mesh limit");
    assert!(d.contains("limit"), "{d}");
    let answer = oversized_post(&server, "/v1/meshes", 3_000_000);
    assert!(
        answer.starts_with("HTTP/1.1 413")
            && answer.contains("application/problem+json")
            && answer.contains("limit"),
        "body over the body limit: {answer}"
    );
    assert_problem(post_mesh(Form::new().text("other", "x")), 400, "unknown field");
    assert_problem(post_mesh(Form::new()), 400, "missing field");
    assert_problem(
        http.post(server.url("/v1/meshes"))
            .header("content-type", "application/json")
            .body("{}")
            .send()
            .unwrap(),
        415,
        "JSON instead of multipart",
    );
    let raw =
        "--X\r\nContent-Disposition: form-data; name=\"mesh\"; filename=\"m.obj\"\r\n\r\nv 0 0 0\n";
    let d = assert_problem(
        http.post(server.url("/v1/meshes"))
            .header("content-type", "multipart/form-data; boundary=X")
            .body(raw)
            .send()
            .unwrap(),
        400,
        "truncated multipart",
    );
    assert!(d.contains("multipart"), "{d}");

    // Training jobs: a form from the good inputs with parts left out, replaced or added.
    let job = |skip: &[&str], replace: &[(&str, Vec<u8>)], add: &[(&str, &str)]| {
        let mut form = Form::new();
        for (name, good) in [
            ("mesh", inputs.obj.clone()),
            ("sketch", inputs.sketch.clone().into_bytes()),
            ("camera", inputs.camera.clone().into_bytes()),
        ] {
            if skip.contains(&name) {
                continue;
            }
            let bytes =
                replace.iter().find(|(n, _)| *n == name).map(|(_, b)| b.clone()).unwrap_or(good);
            form = form.part(name, part(bytes, name));
        }
        for (name, value) in add {
            form = form.text(name.to_string(), value.to_string());
        }
        http.post(server.url("/v1/training-jobs")).multipart(form).send().unwrap()
    };
    // (Without a camera the job fits one first: `camera_fits`.)
    for skip in ["mesh", "sketch"] {
        let d = assert_problem(job(&[skip], &[], &[]), 400, skip);
        assert!(d.contains(skip), "{skip}: {d}");
    }
    let d = assert_problem(
        job(&["camera"], &[], &[("projection", "fisheye")]),
        400,
        "an automatic camera's unknown projection",
    );
    assert!(d.contains("projection"), "{d}");
    let d = assert_problem(
        job(&[], &[("sketch", b"<svg><path d=\"M 0 0 L".to_vec())], &[]),
        422,
        "malformed SVG",
    );
    assert!(d.starts_with("sketch"), "{d}");
    let d = assert_problem(
        job(&[], &[("sketch", b"{\"strokes\": [{\"points\": [[0, \"x\"]]}]}".to_vec())], &[]),
        422,
        "malformed stroke JSON",
    );
    assert!(d.contains("strokes[0]"), "{d}");
    let d = assert_problem(
        job(&[], &[], &[("config", r#"{"initial": {"iterations": 1000000000}}"#)]),
        422,
        "absurd iterations",
    );
    assert!(d.contains("iterations"), "{d}");
    let d = assert_problem(
        job(&[], &[], &[("config", r#"{"learning_speed": 3}"#)]),
        422,
        "unknown config field",
    );
    assert!(d.contains("learning_speed"), "{d}");
    assert_problem(job(&[], &[], &[("config", "{not json")]), 422, "config not JSON");
    let d = assert_problem(
        job(
            &[],
            &[],
            &[(
                "config",
                r#"{"augmentation": {"rounds": [{"range_deg": 1e300, "step_deg": 1e-300}]}}"#,
            )],
        ),
        422,
        "billions of augmented views",
    );
    assert!(d.contains("augmented views"), "{d}");
    let d = assert_problem(
        job(&[], &[], &[("config", r#"{"augmentation": {"rounds": [{"original_share": 1.0}]}}"#)]),
        422,
        "original pairs outweighing everything",
    );
    assert!(d.contains("rounds[0].original_share"), "{d}");
    let d = assert_problem(
        job(
            &[],
            &[],
            &[("config", r#"{"augmentation": {"rounds": [{}, {"target_confidence": 0}]}}"#)],
        ),
        422,
        "augmented targets without confidence",
    );
    assert!(d.contains("rounds[1].target_confidence"), "{d}");
    let d = assert_problem(
        job(
            &[],
            &[],
            &[("config", r#"{"augmentation": {"rounds": [{"views_per_iteration": 0}]}}"#)],
        ),
        422,
        "a round training on no view",
    );
    assert!(d.contains("rounds[0].views_per_iteration"), "{d}");
    let d = assert_problem(
        job(&[], &[], &[("config", r#"{"augmentation": {"skip_below_norm": -1}}"#)]),
        422,
        "a negative skip threshold",
    );
    assert!(d.contains("augmentation.skip_below_norm"), "{d}");
    let d = assert_problem(
        job(&[], &[], &[("config", r#"{"contours": {"sample_spacing_norm": 1e-12}}"#)]),
        422,
        "absurd sample spacing",
    );
    assert!(d.contains("sample_spacing_norm"), "{d}");
    let d = assert_problem(
        job(&[], &[], &[("config", r#"{"camera_refinement": {"rounds": 1000000000000}}"#)]),
        422,
        "endless camera refinement",
    );
    assert!(d.contains("camera_refinement.rounds"), "{d}");
    let d = assert_problem(
        job(&[], &[], &[("config", r#"{"camera_refinement": {"fov_learning_rate": 1e9}}"#)]),
        422,
        "a field of view that would fly off",
    );
    assert!(d.contains("camera_refinement.fov_learning_rate"), "{d}");
    assert_problem(
        job(&[], &[], &[("config", r#"{"mlp": {"width": 100000000}}"#)]),
        422,
        "absurd MLP",
    );
    assert_problem(
        job(
            &[],
            &[],
            &[("mesh_id", "0000000000000000000000000000000000000000000000000000000000000000")],
        ),
        400,
        "mesh and mesh_id",
    );
    assert_problem(job(&[], &[], &[("colour", "red")]), 400, "unknown form field");
    let d = assert_problem(
        job(&[], &[("camera", b"{\"image\": ".to_vec())], &[]),
        422,
        "camera JSON truncated",
    );
    assert!(d.contains("camera"), "{d}");
    let bad_camera =
        br#"{"image": {"width": -5, "height": 10}, "view": {}, "projection": {}}"#.to_vec();
    let d = assert_problem(job(&[], &[("camera", bad_camera)], &[]), 422, "camera with bad fields");
    assert!(d.contains("camera"), "{d}");
    assert_problem(
        job(&["mesh"], &[], &[("mesh_id", "../../etc/passwd")]),
        422,
        "path-like mesh_id",
    );
    assert_problem(
        job(&[], &[("sketch", vec![b' '; 300_000])], &[]),
        413,
        "sketch over the sketch limit",
    );
    // Hostile pictures: a bomb refused from its header, truncated and garbage files named.
    let d = assert_problem(
        job(&[], &[("sketch", raster::png_declaring(100_000, 100_000))], &[]),
        413,
        "PNG declaring 100000x100000 pixels",
    );
    assert!(d.contains("PNG") && d.contains("100000x100000"), "{d}");
    let png = raster::flat_png(300, 200, 255);
    let d = assert_problem(
        job(&[], &[("sketch", png[..png.len() - 20].to_vec())], &[]),
        422,
        "cut PNG",
    );
    assert!(d.contains("PNG cannot be decoded"), "{d}");
    let d = assert_problem(job(&[], &[("sketch", png)], &[]), 422, "blank PNG");
    assert!(d.contains("no strokes found"), "{d}");
    let jpeg = raster::encode(
        &image::GrayImage::from_pixel(64, 64, image::Luma([200])),
        &raster::Degradation::standard(1.0),
    );
    let garbage = raster::jpeg_with_garbage_scan(&jpeg, 5000, 1, false);
    let d = assert_problem(job(&[], &[("sketch", garbage)], &[]), 422, "JPEG with a garbage scan");
    assert!(d.contains("JPEG cannot be decoded"), "{d}");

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
        ("/v1/models/%FF", 400),
        ("/v1/models/00000000-0000-0000-0000-000000000000", 404),
        ("/v1/models/00000000-0000-0000-0000-000000000000/file", 404),
        ("/v1/nothing-here", 404),
        ("/v1/meshes/", 404),
    ] {
        assert_problem(http.get(server.url(path)).send().unwrap(), status, path);
    }
    assert_problem(http.put(server.url("/v1/meshes")).body("x").send().unwrap(), 405, "PUT");

    // Models: import garbage and truncated files.
    let import = |bytes: Vec<u8>| {
        http.post(server.url("/v1/models"))
            .multipart(Form::new().part("model", part(bytes, "m.hpm")))
            .send()
            .unwrap()
    };
    let d = assert_problem(import(b"definitely not a model".to_vec()), 422, "not a model");
    assert!(d.contains("HPM1"), "{d}");
    let d = assert_problem(import(b"HPM1\n\x05\x00".to_vec()), 422, "truncated model");
    assert!(d.contains("truncated"), "{d}");

    // Renders with absurd parameters (a real model is needed to get past the id).
    let done = wait_job(
        &server,
        json(job(&[], &[], &[("config", QUICK_CONFIG)]))["id"].as_str().unwrap(),
        std::time::Duration::from_secs(180),
        finished,
    );
    assert_eq!(done["status"], "succeeded", "{done}");
    let model = done["model_id"].as_str().unwrap();
    for (query, status) in [
        ("azimuth_deg=1e308", 400),
        ("azimuth_deg=NaN", 400),
        ("azimuth_deg=inf", 400),
        ("elevation_deg=-361", 400),
        ("azimuth_deg=north", 400),
        ("format=gif", 400),
        ("format=png&scale=0", 400),
        ("format=png&scale=-1", 400),
        ("format=png&scale=1e308", 400),
        ("layers=shadows", 400),
        ("layers=", 400),
        ("mesh_id=..%2Fx", 404),
        ("mesh_id=1111111111111111111111111111111111111111111111111111111111111111", 404),
        ("zoom=3", 400),
    ] {
        let d = assert_problem(
            http.get(server.url(&format!("/v1/models/{model}/render?{query}"))).send().unwrap(),
            status,
            query,
        );
        assert!(!d.is_empty());
    }
    let render_post = |content_type: &str, body: &str| {
        http.post(server.url(&format!("/v1/models/{model}/render")))
            .header("content-type", content_type)
            .body(body.to_string())
            .send()
            .unwrap()
    };
    assert_problem(render_post("text/plain", "{}"), 415, "render POST as text");
    assert_problem(
        render_post("application/json", "{\"camera\": "),
        400,
        "render POST truncated JSON",
    );
    assert_problem(render_post("application/json", "{}"), 400, "render POST without a camera");
    assert_problem(
        render_post("application/json", r#"{"camera": {"image": 3}}"#),
        422,
        "render POST bad camera",
    );
    assert_problem(
        render_post("application/json", r#"{"camera": {}, "azimuth_deg": "left"}"#),
        400,
        "render POST wrong type",
    );

    // Healthy, and nothing from the bad requests was stored.
    assert_eq!(get_json(&server, "/healthz")["status"], "ok");
    let meshes = get_json(&server, "/v1/meshes");
    assert_eq!(
        meshes["items"].as_array().unwrap().len(),
        1,
        "only the good upload's mesh: {meshes}"
    );
    assert_eq!(get_json(&server, "/v1/training-jobs")["items"].as_array().unwrap().len(), 1);
    assert_eq!(get_json(&server, "/v1/models")["items"].as_array().unwrap().len(), 1);
}

#[test]
fn bearer_token_guards_every_v1_route() {
    let dir = temp_dir("auth");
    let server = Server::start(
        dir.path(),
        &["--api-token", "s3cret", "--cors-origins", "https://app.example"],
    );
    let http = client();
    for path in [
        "/v1/meshes",
        "/v1/models",
        "/v1/training-jobs",
        "/v1/models/00000000-0000-0000-0000-000000000000/render",
    ] {
        let response = http.get(server.url(path)).send().unwrap();
        assert_eq!(
            response
                .headers()
                .get("www-authenticate")
                .map(|v| v.to_str().unwrap().starts_with("Bearer")),
            Some(true),
            "{path}"
        );
        assert_problem(response, 401, path);
        assert_problem(http.get(server.url(path)).bearer_auth("wrong").send().unwrap(), 401, path);
    }
    assert_eq!(
        http.get(server.url("/v1/meshes")).bearer_auth("s3cret").send().unwrap().status(),
        200
    );
    assert_eq!(
        http.get(server.url("/healthz")).send().unwrap().status(),
        200,
        "health needs no token"
    );
    // CORS: the configured origin is allowed (preflight needs no token), others are not.
    let preflight = |origin: &str| {
        http.request(reqwest::Method::OPTIONS, server.url("/v1/models"))
            .header("origin", origin)
            .header("access-control-request-method", "GET")
            .header("access-control-request-headers", "authorization")
            .send()
            .unwrap()
    };
    let allowed = preflight("https://app.example");
    assert_eq!(
        allowed
            .headers()
            .get("access-control-allow-origin")
            .map(|v| v.to_str().unwrap().to_string()),
        Some("https://app.example".to_string())
    );
    assert!(
        preflight("https://evil.example").headers().get("access-control-allow-origin").is_none()
    );
}

//! The HTTP layer against hostile clients (issue 11): stalled request headers neither starve
//! `/healthz` nor stay open, metrics labels cannot be invented by clients, `/metrics` is
//! behind a token, the `Bearer` scheme is case-insensitive, a timed-out render frees its
//! slot, SIGTERM stops promptly while renders run, `Idempotency-Key` makes the creating
//! POSTs safe to retry, and a model outlives the mesh it was trained on.

use std::io::{Read, Write};
use std::net::TcpStream;
use std::time::{Duration, Instant};

use crate::common::*;
use reqwest::blocking::multipart::Form;

/// Waits until `/metrics` shows no render slot held; panics after `timeout`.
fn wait_renders_idle(server: &Server, timeout: Duration) -> Duration {
    let started = Instant::now();
    while metric(server, "hp_renders_in_progress") != 0.0 {
        assert!(started.elapsed() < timeout, "render slots still held after {timeout:?}");
        std::thread::sleep(Duration::from_millis(50));
    }
    started.elapsed()
}

fn upload_mesh(server: &Server, obj: Vec<u8>, key: Option<&str>) -> reqwest::blocking::Response {
    let mut request = client()
        .post(server.url("/v1/meshes"))
        .multipart(Form::new().part("mesh", part(obj, "mesh.obj")));
    if let Some(key) = key {
        request = request.header("idempotency-key", key);
    }
    request.send().unwrap()
}

#[test]
fn stalled_headers_neither_starve_healthz_nor_stay_open() {
    let dir = temp_dir("slowloris");
    // 256 open files: without a cap fitted to them, 300 stalled connections exhaust the
    // descriptors and `accept` fails for everyone.
    let server = Server::start_limited(dir.path(), &["--header-read-timeout-secs", "2"], Some(256));
    let addr = server.base.trim_start_matches("http://").to_string();
    let mut stalled = Vec::new();
    for k in 0..300 {
        let mut stream = TcpStream::connect(&addr).unwrap();
        // A request head that never ends.
        let _ = stream.write_all(format!("GET /healthz HTTP/1.1\r\nhost: x\r\nx-{k}: ").as_bytes());
        stalled.push((stream, Instant::now()));
    }
    let http =
        reqwest::blocking::Client::builder().timeout(Duration::from_secs(1)).build().unwrap();
    for _ in 0..3 {
        let response = http.get(server.url("/healthz")).send().expect("/healthz within a second");
        assert_eq!(response.status(), 200);
    }
    // Every stalled connection is closed: the oldest to make room, the rest at the timeout.
    let mut closed_after = Vec::new();
    for (mut stream, opened) in stalled {
        stream.set_read_timeout(Some(Duration::from_secs(10))).unwrap();
        let mut buf = [0u8; 1024];
        loop {
            match stream.read(&mut buf) {
                Ok(0) => break,
                Ok(_) => continue,
                Err(e) if e.kind() == std::io::ErrorKind::ConnectionReset => break,
                Err(e) => panic!("a stalled connection stayed open: {e}"),
            }
        }
        closed_after.push(opened.elapsed());
    }
    // The newest were not evicted: the header-read timeout closed them, not sooner.
    let newest = *closed_after.last().unwrap();
    assert!(
        newest >= Duration::from_millis(1500) && newest < Duration::from_secs(8),
        "the newest stalled connection closed after {newest:?} (timeout 2 s)"
    );
    assert_eq!(client().get(server.url("/healthz")).send().unwrap().status(), 200);
}

#[test]
fn metrics_labels_come_only_from_known_methods_and_routes() {
    let dir = temp_dir("metrics-labels");
    let server = Server::start(dir.path(), &[]);
    let addr = server.base.trim_start_matches("http://").to_string();
    for k in 0..200 {
        let method = format!("{}{k}", "X".repeat(4096));
        let path = if k % 2 == 0 { format!("/v1/meshes?k={k}") } else { format!("/invented/{k}") };
        let mut stream = TcpStream::connect(&addr).unwrap();
        stream
            .write_all(
                format!("{method} {path} HTTP/1.1\r\nhost: x\r\nconnection: close\r\n\r\n")
                    .as_bytes(),
            )
            .unwrap();
        let mut answer = String::new();
        let _ = stream.read_to_string(&mut answer);
        assert!(answer.starts_with("HTTP/1.1 4"), "an invented method is refused: {answer}");
    }
    for k in 0..50 {
        let response = client().get(server.url(&format!("/no/such/path/{k}"))).send().unwrap();
        assert_eq!(response.status(), 404);
    }
    let text = client().get(server.url("/metrics")).send().unwrap().text().unwrap();
    assert!(text.len() < 64 * 1024, "/metrics is {} bytes", text.len());
    assert!(!text.contains("XXXX") && !text.contains("/invented/") && !text.contains("/no/such"));
    let requests: Vec<&str> =
        text.lines().filter(|l| l.starts_with("hp_http_requests_total{")).collect();
    assert!(requests.iter().any(|l| l.contains(r#"method="other",route="/v1/meshes""#)), "{text}");
    assert!(requests.iter().any(|l| l.contains(r#"method="GET",route="other",status="404""#)));
    assert!(requests.len() < 20, "{} request series:\n{text}", requests.len());
}

#[test]
fn metrics_need_the_token_and_the_bearer_scheme_is_case_insensitive() {
    let dir = temp_dir("metrics-token");
    let server = Server::start(dir.path(), &["--api-token", "s3cret"]);
    let http = client();
    let get = |path: &str, auth: Option<&str>| {
        let mut request = http.get(server.url(path));
        if let Some(auth) = auth {
            request = request.header("authorization", auth);
        }
        request.send().unwrap()
    };
    assert_problem(get("/metrics", None), 401, "/metrics without the token");
    assert_problem(get("/metrics", Some("Bearer wrong")), 401, "/metrics, a wrong token");
    assert_eq!(get("/healthz", None).status(), 200, "liveness needs no token");
    for scheme in ["Bearer", "bearer", "BEARER", "bEaRer"] {
        let auth = format!("{scheme} s3cret");
        for path in ["/metrics", "/v1/meshes", "/v1/models", "/v1/training-jobs"] {
            assert_eq!(get(path, Some(&auth)).status(), 200, "{path} with `{auth}`");
        }
    }
    assert_problem(get("/v1/meshes", Some("Basic s3cret")), 401, "another scheme");
    drop(server);

    // A separate metrics token: the scraper's token opens /metrics only.
    let dir = temp_dir("metrics-own-token");
    let server = Server::start(dir.path(), &["--api-token", "s3cret", "--metrics-token", "scrape"]);
    let get =
        |path: &str, token: &str| http.get(server.url(path)).bearer_auth(token).send().unwrap();
    assert_eq!(get("/metrics", "scrape").status(), 200);
    assert_problem(get("/metrics", "s3cret"), 401, "the API token is not the metrics token");
    assert_problem(get("/v1/meshes", "scrape"), 401, "the metrics token opens no /v1 route");
}

/// A UV sphere of `2 n²` triangles as OBJ: a mesh whose preparation alone takes seconds.
fn dense_sphere_obj(n: usize) -> Vec<u8> {
    use std::fmt::Write as _;
    let mut obj = String::new();
    for i in 0..=n {
        let theta = std::f64::consts::PI * i as f64 / n as f64;
        for j in 0..n {
            let phi = std::f64::consts::TAU * j as f64 / n as f64;
            let (x, y, z) = (theta.sin() * phi.cos(), theta.cos(), theta.sin() * phi.sin());
            writeln!(obj, "v {x:.6} {y:.6} {z:.6}").unwrap();
        }
    }
    let index = |i: usize, j: usize| i * n + j % n + 1;
    for i in 0..n {
        for j in 0..n {
            let (a, b, c, d) = (index(i, j), index(i, j + 1), index(i + 1, j), index(i + 1, j + 1));
            writeln!(obj, "f {a} {c} {b}\nf {b} {c} {d}").unwrap();
        }
    }
    obj.into_bytes()
}

#[test]
fn a_timed_out_render_frees_its_slot_and_the_next_render_succeeds() {
    let dir = temp_dir("render-timeout");
    // Train and upload with the default timeout, then restart with a 1 s one: the new process
    // has nothing cached, so the render prepares the 500 000-face mesh under its timeout, then
    // draws it 73 times (a turntable; one view is well under a second since issue 16).
    let server = Server::start(dir.path(), &["--workers", "1"]);
    let (model_id, _) = trained_model(&server);
    let sphere = json(upload_mesh(&server, dense_sphere_obj(500), None));
    assert!(server.terminate().success());
    let server = Server::start(
        dir.path(),
        &["--request-timeout-secs", "1", "--render-concurrency", "1", "--workers", "1"],
    );
    let render = format!("/v1/models/{model_id}/render");
    let slow = format!(
        "/v1/models/{model_id}/turntable?mesh_id={}&azimuth_from_deg=-180&azimuth_to_deg=180\
         &azimuth_step_deg=5",
        sphere["id"].as_str().unwrap()
    );
    let response = client().get(server.url(&slow)).send().unwrap();
    assert_problem(response, 408, "a render past the request timeout");
    wait_renders_idle(&server, Duration::from_secs(60));
    // The slot is free: a small render (the model's own mesh and camera) gets it at once.
    let response = client().get(server.url(&render)).send().unwrap();
    assert_eq!(response.status(), 200, "{}", response.text().unwrap());
    assert_eq!(metric(&server, "hp_renders_in_progress"), 0.0);
}

#[test]
fn sigterm_stops_the_server_promptly_while_renders_run() {
    let dir = temp_dir("render-shutdown");
    // Train and upload, then restart: the new process has nothing cached, so each render
    // first prepares the 500 000-face mesh (seconds), in one slot. Renders of an already
    // prepared mesh take milliseconds, too quick to be caught running.
    let server = Server::start(dir.path(), &["--workers", "1"]);
    let (model_id, _) = trained_model(&server);
    let sphere = json(upload_mesh(&server, dense_sphere_obj(500), None));
    assert!(server.terminate().success());
    let server = Server::start(dir.path(), &["--render-concurrency", "1", "--workers", "1"]);
    let url = server
        .url(&format!("/v1/models/{model_id}/render?mesh_id={}", sphere["id"].as_str().unwrap()));
    let renders: Vec<_> = (0..20)
        .map(|k| {
            let url = format!("{url}&azimuth_deg={}", 5 * k);
            std::thread::spawn(move || client().get(url).send().map(|r| r.status()))
        })
        .collect();
    let started = Instant::now();
    while metric(&server, "hp_renders_in_progress") < 1.0 {
        assert!(started.elapsed() < Duration::from_secs(30), "no render started");
        std::thread::sleep(Duration::from_millis(20));
    }
    let stopping = Instant::now();
    let status = server.terminate();
    let took = stopping.elapsed();
    assert!(status.success(), "clean exit: {status:?}");
    // Well under the old shutdown grace (5 s), which the bound failed at: the renders were
    // cancelled, not waited for (the book says under a second; 3 s leaves a loaded
    // machine room).
    assert!(took < Duration::from_secs(3), "SIGTERM took {took:?} with renders running");
    let answered: Vec<u16> =
        renders.into_iter().filter_map(|r| r.join().unwrap().ok()).map(|s| s.as_u16()).collect();
    // Renders waiting for the slot are refused with 503 at the signal; the running one
    // answers 503 if its mesh preparation stops within the grace (half a second: parsing
    // 500 000 faces does not stop), else its connection closes; one may have finished
    // before the signal; a request not yet accepted when the listener closed gets no answer.
    assert!(answered.iter().all(|s| [200, 503].contains(s)), "{answered:?}");
    assert!(answered.contains(&503), "the waiting renders were refused: {answered:?}");
}

#[test]
fn idempotency_keys_make_creating_posts_safe_to_retry() {
    let dir = temp_dir("idempotency");
    let server = Server::start(dir.path(), &["--workers", "1"]);
    let http = client();

    // Meshes: the retry gets the first answer (201, same id), not "stored already" (200).
    let spot = mesh_bytes("spot");
    let first = upload_mesh(&server, spot.clone(), Some("mesh-upload-1"));
    assert_eq!(first.status(), 201);
    assert!(first.headers().get("idempotent-replayed").is_none());
    let location = first.headers()["location"].to_str().unwrap().to_string();
    let first = json(first);
    let again = upload_mesh(&server, spot.clone(), Some("mesh-upload-1"));
    assert_eq!(again.status(), 201, "the first response's status");
    assert_eq!(again.headers()["idempotent-replayed"], "true");
    assert_eq!(again.headers()["location"].to_str().unwrap(), location);
    assert_eq!(json(again), first);
    assert_eq!(upload_mesh(&server, spot.clone(), None).status(), 200, "without a key: exists");
    // The same key with another body names the header.
    let detail = assert_problem(
        upload_mesh(&server, mesh_bytes("suzanne"), Some("mesh-upload-1")),
        422,
        "a key reused for another mesh",
    );
    assert!(detail.contains("Idempotency-Key"), "{detail}");
    // Keys are bounded in length and characters.
    for bad in ["k".repeat(256), "has space".into(), "semi;colon".into()] {
        let detail =
            assert_problem(upload_mesh(&server, spot.clone(), Some(&bad)), 400, "a malformed key");
        assert!(detail.contains("Idempotency-Key"), "{detail}");
    }

    // A replay never names a deleted resource: the retry creates it again.
    let cow = json(upload_mesh(&server, mesh_bytes("cow"), Some("deleted-in-between")));
    let mesh = server.url(&format!("/v1/meshes/{}", cow["id"].as_str().unwrap()));
    assert_eq!(http.delete(&mesh).send().unwrap().status(), 204);
    let again = upload_mesh(&server, mesh_bytes("cow"), Some("deleted-in-between"));
    assert_eq!(again.status(), 201);
    assert!(again.headers().get("idempotent-replayed").is_none());
    assert_eq!(http.get(&mesh).send().unwrap().status(), 200);

    // Training jobs: a retried submission returns the first job instead of queueing another.
    let inputs = spot_inputs();
    let submit = |key: &str| {
        let form = Form::new()
            .part("sketch", part(inputs.sketch.clone(), "sketch.svg"))
            .text("camera", inputs.camera.clone())
            .text("config", QUICK_CONFIG.to_string())
            .part("mesh", part(inputs.obj.clone(), "mesh.obj"));
        http.post(server.url("/v1/training-jobs"))
            .header("idempotency-key", key)
            .multipart(form)
            .send()
            .unwrap()
    };
    let job = submit("0f8fad5b-d9cb-469f-a165-70867728950e");
    assert_eq!(job.status(), 202);
    let job = json(job);
    let retried = submit("0f8fad5b-d9cb-469f-a165-70867728950e");
    assert_eq!(retried.status(), 202);
    assert_eq!(json(retried)["id"], job["id"]);
    let jobs = get_json(&server, "/v1/training-jobs");
    assert_eq!(jobs["items"].as_array().unwrap().len(), 1, "one job queued: {jobs}");

    // Model imports, the third creating POST.
    let job = wait_job(&server, job["id"].as_str().unwrap(), Duration::from_secs(180), finished);
    assert_eq!(job["status"], "succeeded", "{job}");
    let file = format!("/v1/models/{}/file", job["model_id"].as_str().unwrap());
    let hpm = http.get(server.url(&file)).send().unwrap().bytes().unwrap().to_vec();
    let import = |key: &str| {
        http.post(server.url("/v1/models"))
            .header("idempotency-key", key)
            .multipart(Form::new().part("model", part(hpm.clone(), "m.hpm")))
            .send()
            .unwrap()
    };
    let imported = json(import("import-1"));
    let retried = import("import-1");
    assert_eq!(retried.status(), 201);
    assert_eq!(json(retried)["id"], imported["id"]);
    let models = get_json(&server, "/v1/models");
    assert_eq!(models["items"].as_array().unwrap().len(), 2, "trained + one import: {models}");
    // A key is per route: the mesh's key on another route is a new request there.
    assert_problem(
        http.post(server.url("/v1/models"))
            .header("idempotency-key", "mesh-upload-1")
            .multipart(Form::new().part("model", part(b"not a model".to_vec(), "m.hpm")))
            .send()
            .unwrap(),
        422,
        "another route's key, a bad file",
    );
    // A failed request keeps nothing: the key is free for a corrected retry.
    assert_eq!(import("mesh-upload-1").status(), 201);
}

#[test]
fn idempotency_keys_expire() {
    let dir = temp_dir("idempotency-ttl");
    let server = Server::start(dir.path(), &["--idempotency-ttl-secs", "2"]);
    let spot = mesh_bytes("spot");
    assert_eq!(upload_mesh(&server, spot.clone(), Some("short-lived")).status(), 201);
    let replayed = upload_mesh(&server, spot.clone(), Some("short-lived"));
    assert_eq!(replayed.headers()["idempotent-replayed"], "true");
    // Expiries are whole seconds: 2 s from the first request are over after 3.
    std::thread::sleep(Duration::from_millis(3100));
    // Expired: the request runs again (the mesh exists now: 200), and another body is fine.
    let again = upload_mesh(&server, spot, Some("short-lived"));
    assert_eq!(again.status(), 200);
    assert!(again.headers().get("idempotent-replayed").is_none());
}

#[test]
fn a_model_renders_after_its_training_mesh_is_deleted() {
    let dir = temp_dir("mesh-delete");
    let server = Server::start(dir.path(), &["--workers", "1"]);
    let (model_id, job) = trained_model(&server);
    let mesh_id = job["mesh_id"].as_str().unwrap().to_string();
    let model = get_json(&server, &format!("/v1/models/{model_id}"));
    assert_eq!(model["mesh_id"], mesh_id.as_str());
    let deleted = client().delete(server.url(&format!("/v1/meshes/{mesh_id}"))).send().unwrap();
    assert_eq!(deleted.status(), 204, "no unfinished job uses it");
    assert_problem(
        client().get(server.url(&format!("/v1/meshes/{mesh_id}"))).send().unwrap(),
        404,
        "the deleted mesh",
    );
    // The model embeds its mesh: it still renders, and still names the mesh it was trained on.
    let render = client().get(server.url(&format!("/v1/models/{model_id}/render"))).send().unwrap();
    assert_eq!(render.status(), 200, "{}", render.text().unwrap());
    assert!(render.text().unwrap().contains("<svg"));
    let model = get_json(&server, &format!("/v1/models/{model_id}"));
    assert_eq!(model["mesh_id"], mesh_id.as_str(), "a dangling id, documented as such");
    // Content-addressed: uploading the same OBJ again makes the id resolve again.
    assert_eq!(upload_mesh(&server, mesh_bytes("spot"), None).status(), 201);
    assert_eq!(get_json(&server, &format!("/v1/meshes/{mesh_id}"))["id"], mesh_id.as_str());
}

#[test]
fn a_full_queue_refuses_jobs_and_every_response_says_what_it_is() {
    let dir = temp_dir("queue-cap");
    // An API replica: no worker takes the jobs, so they stay queued.
    let server = Server::start(dir.path(), &["--role", "api", "--max-queued-jobs", "2"]);
    let inputs = spot_inputs();
    for k in 0..2 {
        let response = post_job(&server, &inputs, None, QUICK_CONFIG);
        assert_eq!(response.status(), 202, "job {k} of 2");
        assert_eq!(response.headers()["x-content-type-options"], "nosniff");
    }
    let refused = post_job(&server, &inputs, None, QUICK_CONFIG);
    assert_eq!(refused.headers()["retry-after"], "30", "{:?}", refused.headers());
    assert_eq!(refused.headers()["x-content-type-options"], "nosniff");
    let detail = assert_problem(refused, 429, "a third job on a queue of 2");
    assert!(detail.contains("--max-queued-jobs 2"), "{detail}");
    let jobs = get_json(&server, "/v1/training-jobs");
    assert_eq!(jobs["items"].as_array().map(Vec::len), Some(2), "nothing stored: {jobs}");
    for path in ["/healthz", "/openapi.yaml", "/v1/models", "/v1/no-such-route", "/"] {
        let response = client().get(server.url(path)).send().unwrap();
        assert_eq!(response.headers()["x-content-type-options"], "nosniff", "{path}");
    }
    let page = client().get(server.url("/")).send().unwrap();
    assert_eq!(page.headers()["x-frame-options"], "DENY");
}

#[test]
fn event_streams_leave_room_for_every_other_request() {
    let dir = temp_dir("stream-cap");
    // An API replica (the jobs stay queued, their streams open) with 60 connections: at most
    // 30 streams, 8 per job.
    let server = Server::start(dir.path(), &["--role", "api", "--max-connections", "60"]);
    let inputs = spot_inputs();
    let jobs: Vec<String> = (0..4)
        .map(|_| {
            json(post_job(&server, &inputs, None, QUICK_CONFIG))["id"].as_str().unwrap().into()
        })
        .collect();
    let stream = |job: &str| {
        client().get(server.url(&format!("/v1/training-jobs/{job}/events"))).send().unwrap()
    };
    let mut held = Vec::new();
    for k in 0..8 {
        let response = stream(&jobs[0]);
        assert_eq!(response.status(), 200, "stream {k} of the first job");
        held.push(response);
    }
    let detail = assert_problem(stream(&jobs[0]), 429, "a ninth stream of one job");
    assert!(detail.contains("8 event streams"), "{detail}");
    for k in 8..30 {
        let response = stream(&jobs[1 + (k - 8) % 3]);
        assert_eq!(response.status(), 200, "stream {k}");
        held.push(response);
    }
    let refused = stream(&jobs[3]);
    assert_eq!(refused.headers()["retry-after"], "5");
    let detail = assert_problem(refused, 429, "a stream past the server's 30");
    assert!(detail.contains("30 event streams"), "{detail}");
    // With 30 streams held, ordinary requests and probes are served.
    for k in 0..20 {
        for path in ["/healthz", "/v1/models", &format!("/v1/training-jobs/{}", jobs[0])] {
            let response = client().get(server.url(path)).send().unwrap();
            assert_eq!(response.status(), 200, "{path}, round {k}, 30 streams open");
        }
    }
    // Closing streams gives their places back.
    held.truncate(20);
    std::thread::sleep(Duration::from_millis(500));
    let again = stream(&jobs[3]);
    assert_eq!(again.status(), 200, "a stream once others closed");
}

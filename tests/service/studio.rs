//! The routes the web studio (issue 14) needs, for every client: a training job's live events
//! (Server-Sent Events), the analytic contours of a stored mesh, PNG renders, turntables and
//! model names — each against the real server over HTTP, failures included — and the
//! JavaScript client (issue 30) at its stable path.

use std::io::{BufRead, BufReader};
use std::time::{Duration, Instant};

use crate::common::*;
use serde_json::Value;

/// One Server-Sent Event: its name, id and data.
#[derive(Debug, Clone)]
struct Sse {
    event: String,
    id: Option<u64>,
    data: String,
}

/// Reads a `text/event-stream` body event by event (comment lines skipped).
struct SseReader {
    lines: std::io::Lines<BufReader<reqwest::blocking::Response>>,
}

impl SseReader {
    fn new(response: reqwest::blocking::Response) -> Self {
        SseReader { lines: BufReader::new(response).lines() }
    }

    /// The next event; None at the end of the stream.
    fn next_event(&mut self) -> Option<Sse> {
        let (mut event, mut id, mut data) = (String::new(), None, Vec::new());
        loop {
            let line = match self.lines.next() {
                Some(Ok(line)) => line,
                _ => return None,
            };
            if line.is_empty() {
                if event.is_empty() && data.is_empty() {
                    continue; // a keep-alive comment's end
                }
                return Some(Sse { event, id, data: data.join("\n") });
            }
            if line.starts_with(':') {
                continue;
            }
            let (field, value) = line.split_once(':').unwrap_or((&line, ""));
            let value = value.strip_prefix(' ').unwrap_or(value);
            match field {
                "event" => event = value.to_string(),
                "id" => id = value.parse().ok(),
                "data" => data.push(value.to_string()),
                _ => {}
            }
        }
    }
}

/// Opens a job's event stream; asserts the response is one.
fn open_events(server: &Server, job_id: &str) -> SseReader {
    let response = client().get(server.url(&format!("/v1/training-jobs/{job_id}/events"))).send();
    let response = response.unwrap();
    assert_eq!(response.status(), 200);
    assert_eq!(response.headers()["content-type"], "text/event-stream");
    SseReader::new(response)
}

fn data_json(event: &Sse) -> Value {
    serde_json::from_str(&event.data).unwrap_or_else(|e| {
        panic!("{} event's data is not JSON ({e}): {}", event.event, event.data)
    })
}

/// A job that runs a few seconds on spot (longer than the 2 s request timeout below).
const SECONDS_CONFIG: &str =
    r#"{"initial": {"iterations": 500}, "augmentation": {"enabled": false}}"#;

/// The stream of a real job, read to its end under a request timeout shorter than the
/// training: progress monotone, loss terms numbers, ids increasing, then `end` with the job.
#[test]
fn a_jobs_event_stream_follows_it_to_its_end() {
    let dir = temp_dir("studio-events");
    let server = Server::start(
        dir.path(),
        &["--request-timeout-secs", "2", "--header-read-timeout-secs", "1"],
    );
    let job = json(post_job(&server, &spot_inputs(), None, SECONDS_CONFIG));
    let job_id = job["id"].as_str().unwrap().to_string();
    let started = Instant::now();
    let mut stream = open_events(&server, &job_id);
    let mut progress = Vec::new();
    let mut last_id = 0;
    let end = loop {
        let event = stream.next_event().expect("the stream goes on until `end`");
        let id = event.id.expect("every event has an id");
        assert!(id > last_id, "ids increase: {id} after {last_id}");
        last_id = id;
        match event.event.as_str() {
            "progress" => progress.push(data_json(&event)),
            "end" => break data_json(&event),
            other => panic!("unexpected event `{other}`: {}", event.data),
        }
    };
    let lasted = started.elapsed();
    assert!(stream.next_event().is_none(), "the stream closes after `end`");
    assert!(
        lasted > Duration::from_secs(2),
        "the stream outlived the 2 s request timeout ({lasted:?})"
    );
    assert_eq!(end["status"], "succeeded", "{end}");
    assert_eq!(end["id"], job_id.as_str());
    assert!(end["model_id"].is_string(), "`end` is the whole job: {end}");

    assert!(progress.len() >= 3, "several progress events: {progress:?}");
    let first = &progress[0];
    assert!(
        first["status"] == "queued" || first["status"] == "running",
        "the job as it was: {first}"
    );
    let mut fraction = 0.0;
    for p in &progress {
        let f = p["progress"].as_f64().unwrap();
        assert!((fraction..=1.0).contains(&f), "progress is monotone: {f} after {fraction}");
        fraction = f;
    }
    for pair in progress.windows(2) {
        assert_ne!(pair[0], pair[1], "only changes are sent");
    }
    let training: Vec<&Value> = progress.iter().filter(|p| p["status"] == "running").collect();
    assert!(training.len() >= 2, "progress while it trains: {progress:?}");
    for p in training.iter().filter(|p| p["iteration"].is_u64()) {
        let (i, n) = (p["iteration"].as_u64().unwrap(), p["iterations"].as_u64().unwrap());
        assert!(i >= 1 && i <= n && n == 500, "{p}");
        assert!(p["loss"].as_f64().is_some_and(f64::is_finite), "{p}");
        for term in ["data", "shape", "slope", "smoothness", "depth"] {
            let value = p["loss_terms"][term].as_f64();
            assert!(value.is_some_and(|v| v.is_finite() && v >= 0.0), "loss term {term}: {p}");
        }
    }
    assert!(
        training.iter().filter(|p| p["iteration"].is_u64()).count() >= 2,
        "iterations reported: {progress:?}"
    );
    assert_eq!(progress.last().unwrap()["status"], "succeeded", "the last progress is the end's");

    // The job's view carries the same detail; an ended job's stream is one progress and its
    // end, at once.
    let got = get_json(&server, &format!("/v1/training-jobs/{job_id}"));
    assert!(got["loss_terms"]["data"].is_f64() && got["iterations"] == 500, "{got}");
    let started = Instant::now();
    let response = client()
        .get(server.url(&format!("/v1/training-jobs/{job_id}/events")))
        .header("accept-encoding", "gzip, br")
        .send()
        .unwrap();
    assert!(response.headers().get("content-encoding").is_none(), "events are never compressed");
    let mut again = SseReader::new(response);
    let names: Vec<String> = std::iter::from_fn(|| again.next_event()).map(|e| e.event).collect();
    assert_eq!(names, ["progress", "end"]);
    assert!(started.elapsed() < Duration::from_secs(2), "{:?}", started.elapsed());

    for bad in ["00000000-0000-4000-8000-000000000000", "not-a-job", "..%2F..%2Fetc"] {
        let response =
            client().get(server.url(&format!("/v1/training-jobs/{bad}/events"))).send().unwrap();
        assert_problem(response, 404, bad);
    }
    server.assert_healthy("event streams");
}

/// `/metrics`' count of open event streams.
fn open_streams(server: &Server) -> i64 {
    let metrics = client().get(server.url("/metrics")).send().unwrap().text().unwrap();
    metrics
        .lines()
        .find_map(|l| l.strip_prefix("hp_event_streams_open "))
        .and_then(|v| v.parse().ok())
        .unwrap_or_else(|| panic!("no hp_event_streams_open in {metrics}"))
}

/// A stream is bounded (`timeout` after `--max-event-stream-secs`) and ends when its client
/// goes away; the token applies to it like any `/v1` route.
#[test]
fn event_streams_are_bounded_and_end_with_their_client() {
    let dir = temp_dir("studio-event-bounds");
    let server = Server::start(dir.path(), &["--max-event-stream-secs", "2"]);
    let job = json(post_job(&server, &spot_inputs(), None, LONG_CONFIG));
    let job_id = job["id"].as_str().unwrap().to_string();

    let started = Instant::now();
    let mut stream = open_events(&server, &job_id);
    let last = std::iter::from_fn(|| stream.next_event()).last().expect("events");
    let lasted = started.elapsed();
    assert_eq!(last.event, "timeout", "{last:?}");
    assert!(data_json(&last)["detail"].as_str().is_some_and(|d| d.contains("reconnect")));
    assert!(
        lasted >= Duration::from_millis(1900) && lasted < Duration::from_secs(6),
        "closed at its bound: {lasted:?}"
    );

    let mut stream = open_events(&server, &job_id);
    assert_eq!(stream.next_event().unwrap().event, "progress");
    assert_eq!(open_streams(&server), 1, "the stream is counted while open");
    drop(stream);
    let dropped = Instant::now();
    while open_streams(&server) != 0 {
        assert!(
            dropped.elapsed() < Duration::from_secs(5),
            "the stream of a client that went away ended"
        );
        std::thread::sleep(Duration::from_millis(100));
    }
    let _ = client().post(server.url(&format!("/v1/training-jobs/{job_id}/cancel"))).send();
    server.assert_healthy("bounded event streams");
    drop(server);

    let dir = temp_dir("studio-event-auth");
    let server = Server::start(dir.path(), &["--api-token", "s3cret"]);
    let url = server.url("/v1/training-jobs/00000000-0000-4000-8000-000000000000/events");
    assert_problem(client().get(&url).send().unwrap(), 401, "no token");
    let with_token = client().get(&url).bearer_auth("s3cret").send().unwrap();
    assert_problem(with_token, 404, "with the token, an unknown job");
}

/// A quick model of spot trained on the server (512² training camera); its id.
fn quick_model(server: &Server) -> String {
    let job = json(post_job(server, &spot_inputs(), None, QUICK_CONFIG));
    let job = wait_job(server, job["id"].as_str().unwrap(), Duration::from_secs(180), finished);
    assert_eq!(job["status"], "succeeded", "{job}");
    job["model_id"].as_str().unwrap().to_string()
}

/// Decodes a PNG body; its size and how many pixels are inked (the drawing's lines, thin and
/// antialiased: darker than light grey).
fn decode_png(bytes: &[u8]) -> (u32, u32, usize) {
    let picture = image::load_from_memory_with_format(bytes, image::ImageFormat::Png)
        .expect("the body is a PNG")
        .to_rgb8();
    let grey = |p: &image::Rgb<u8>| p.0.iter().map(|&c| c as u32).sum::<u32>() / 3;
    let inked = picture.pixels().filter(|p| grey(p) < 224).count();
    let corner = picture.get_pixel(0, 0).0;
    assert_eq!(corner, [255, 255, 255], "on white");
    (picture.width(), picture.height(), inked)
}

/// `format=png` on both render routes: a picture of the drawing, its size the camera's times
/// `scale`, with its own validator; bad scales and formats are 4xx.
#[test]
fn png_renders() {
    let dir = temp_dir("studio-png");
    let server = Server::start(dir.path(), &[]);
    let http = client();
    let model = quick_model(&server);
    let render = |query: &str| {
        http.get(server.url(&format!("/v1/models/{model}/render?{query}"))).send().unwrap()
    };
    let png = render("azimuth_deg=20&format=png");
    assert_eq!(png.status(), 200);
    assert_eq!(png.headers()["content-type"], "image/png");
    let png_tag = png.headers()["etag"].to_str().unwrap().to_string();
    let bytes = png.bytes().unwrap();
    let (w, h, inked) = decode_png(&bytes);
    assert_eq!((w, h), (512, 512), "the training camera's image");
    let picture = image::load_from_memory(&bytes).unwrap().to_luma8();
    let dark = picture.pixels().filter(|p| p.0[0] < 128).count();
    assert!(dark > 100, "some pixels are dark (black lines 0.7 px wide): {dark}");
    assert!(inked > 500, "the drawing's lines are dark: {inked} pixels");
    let svg = render("azimuth_deg=20");
    assert_ne!(svg.headers()["etag"].to_str().unwrap(), png_tag, "each format its own validator");
    let again = http
        .get(server.url(&format!("/v1/models/{model}/render?azimuth_deg=20&format=png")))
        .header("if-none-match", &png_tag)
        .send()
        .unwrap();
    assert_eq!(again.status(), 304);
    assert_eq!(again.headers()["cache-control"], "private, max-age=3600");

    let small = render("azimuth_deg=20&format=png&scale=0.25");
    let (w, h, inked_small) = decode_png(&small.bytes().unwrap());
    assert_eq!((w, h), (128, 128));
    assert!(inked_small > 50 && inked_small < inked, "{inked_small} of {inked}");
    let large = render("format=png&scale=2&layers=analytic,deviated");
    assert_eq!(large.status(), 200);
    let (w, h, _) = decode_png(&large.bytes().unwrap());
    assert_eq!((w, h), (1024, 1024));

    let camera = camera_for(
        &mesh_bytes("spot"),
        human_perspective::io::camera::ImageSize { width: 300, height: 200 },
    );
    let posted = http
        .post(server.url(&format!("/v1/models/{model}/render")))
        .json(&serde_json::json!({"camera": camera.to_json(), "format": "png", "scale": 1.5}))
        .send()
        .unwrap();
    assert_eq!(posted.status(), 200);
    assert_eq!(posted.headers()["content-type"], "image/png");
    let (w, h, _) = decode_png(&posted.bytes().unwrap());
    assert_eq!((w, h), (450, 300), "the request's camera's image, times 1.5");

    for (query, status) in [
        ("format=png&scale=0.1", 400),
        ("format=png&scale=4.5", 400),
        ("format=png&scale=NaN", 400),
        ("format=png&scale=big", 400),
        ("format=gif", 400),
    ] {
        let detail = assert_problem(render(query), status, query);
        assert!(detail.contains("scale") || detail.contains("format"), "{query}: {detail}");
    }
    let huge = human_perspective::io::camera::ImageSize { width: 4096, height: 4096 };
    let camera = camera_for(&mesh_bytes("spot"), huge);
    let too_large = http
        .post(server.url(&format!("/v1/models/{model}/render")))
        .json(&serde_json::json!({"camera": camera.to_json(), "format": "png", "scale": 2}))
        .send()
        .unwrap();
    let detail = assert_problem(too_large, 400, "an 8192² picture");
    assert!(detail.contains("scale 2") && detail.contains("8192"), "{detail}");
    server.assert_healthy("PNG renders");
}

/// A turntable: the single render's views at each azimuth, in one request; its bounds.
#[test]
fn turntables() {
    let dir = temp_dir("studio-turntable");
    let server = Server::start(dir.path(), &[]);
    let http = client();
    let model = quick_model(&server);
    let turntable = |query: &str| {
        http.get(server.url(&format!("/v1/models/{model}/turntable?{query}"))).send().unwrap()
    };
    let response = turntable("");
    assert_eq!(response.status(), 200);
    assert_eq!(response.headers()["content-type"], "application/json");
    let tag = response.headers()["etag"].to_str().unwrap().to_string();
    let views = json(response)["views"].as_array().unwrap().clone();
    let azimuths: Vec<f64> = views.iter().map(|v| v["azimuth_deg"].as_f64().unwrap()).collect();
    assert_eq!(azimuths, [-60.0, -45.0, -30.0, -15.0, 0.0, 15.0, 30.0, 45.0, 60.0]);
    for v in &views {
        assert_eq!(v["elevation_deg"], 0.0);
        let svg = v["svg"].as_str().unwrap();
        assert!(svg.starts_with("<svg") && svg.contains(r#"id="deviated""#), "{v}");
    }
    let single = http
        .get(server.url(&format!("/v1/models/{model}/render?azimuth_deg=15&elevation_deg=0")))
        .send()
        .unwrap()
        .text()
        .unwrap();
    assert_eq!(views[5]["svg"], single.as_str(), "a view is the single render's");
    let cached = http
        .get(server.url(&format!("/v1/models/{model}/turntable")))
        .header("if-none-match", &tag);
    assert_eq!(cached.send().unwrap().status(), 304);

    let some = json(turntable(
        "azimuth_from_deg=10&azimuth_to_deg=20&azimuth_step_deg=4&elevation_deg=15\
         &layers=analytic,deviated",
    ));
    let views = some["views"].as_array().unwrap();
    assert_eq!(views.len(), 3, "10, 14, 18: {some}");
    assert_eq!(views[2]["azimuth_deg"], 18.0);
    assert_eq!(views[0]["elevation_deg"], 15.0);
    assert!(views[0]["svg"].as_str().unwrap().contains(r#"id="analytic""#));
    let all_around = json(turntable("azimuth_from_deg=-180&azimuth_to_deg=180&azimuth_step_deg=1"));
    assert_eq!(all_around["views"].as_array().unwrap().len(), 361, "361 views are allowed");

    let detail = assert_problem(
        turntable("azimuth_from_deg=-180&azimuth_to_deg=180&azimuth_step_deg=0.9"),
        400,
        "401 views",
    );
    assert!(detail.contains("401") && detail.contains("361"), "{detail}");
    for query in [
        "azimuth_step_deg=0",
        "azimuth_step_deg=-5",
        "azimuth_from_deg=30&azimuth_to_deg=10",
        "azimuth_from_deg=1e308",
        "elevation_deg=400",
        "layers=sketchy",
        "format=svg",
        "placement=file&turn_deg=90",
    ] {
        assert_problem(turntable(query), 400, query);
    }
    let unknown_mesh = format!("mesh_id={}", "ab".repeat(32));
    assert_problem(turntable(&unknown_mesh), 404, "unknown mesh");
    let unknown = server.url("/v1/models/00000000-0000-4000-8000-000000000000/turntable");
    assert_problem(http.get(unknown).send().unwrap(), 404, "unknown model");
    server.assert_healthy("turntables");
}

/// Model names: PATCH sets, trims, clears and refuses them; lists show them.
#[test]
fn model_names() {
    let dir = temp_dir("studio-names");
    let server = Server::start(dir.path(), &[]);
    let http = client();
    let model = quick_model(&server);
    let url = server.url(&format!("/v1/models/{model}"));
    let patch = |body: Value| http.patch(&url).json(&body).send().unwrap();
    assert!(get_json(&server, &format!("/v1/models/{model}"))["name"].is_null(), "none at first");

    let named = patch(serde_json::json!({"name": "  Spot, height-scale  "}));
    assert_eq!(named.status(), 200);
    let named = json(named);
    assert_eq!(named["name"], "Spot, height-scale", "stored trimmed");
    assert_eq!(named["id"], model.as_str());
    assert_eq!(get_json(&server, &format!("/v1/models/{model}"))["name"], "Spot, height-scale");
    assert_eq!(get_json(&server, "/v1/models")["items"][0]["name"], "Spot, height-scale");
    assert_eq!(json(patch(serde_json::json!({})))["name"], "Spot, height-scale", "{{}} keeps it");
    // Normalized (NFC): an `e` and its combining accent are stored as one `é`.
    let composed = json(patch(serde_json::json!({"name": "Cafe\u{301}"})));
    assert_eq!(composed["name"], "Caf\u{E9}", "{composed}");
    let longest = "é".repeat(120);
    assert_eq!(json(patch(serde_json::json!({ "name": longest })))["name"], longest.as_str());
    assert!(json(patch(serde_json::json!({"name": null})))["name"].is_null(), "null clears");

    for (body, what) in [
        (serde_json::json!({"name": ""}), "empty"),
        (serde_json::json!({"name": "   "}), "blank"),
        (serde_json::json!({"name": "x".repeat(121)}), "121 characters"),
        (serde_json::json!({"name": "two\nlines"}), "a control character"),
        (serde_json::json!({"name": "bell\u{7}"}), "a bell"),
        (serde_json::json!({"name": "evil\u{202E}gpj.exe"}), "a right-to-left override"),
        (serde_json::json!({"name": "\u{200B}\u{200D} \u{FEFF}"}), "only zero-width characters"),
        (serde_json::json!({"name": "a\u{FFFF}"}), "a noncharacter"),
    ] {
        assert_problem(patch(body), 422, what);
    }
    // A field of the wrong type or an unknown one is a malformed request, as in a query.
    for (body, what) in [
        (serde_json::json!({"name": 7}), "a number"),
        (serde_json::json!({"label": "x"}), "an unknown field"),
    ] {
        assert_problem(patch(body), 400, what);
    }
    let detail = assert_problem(patch(serde_json::json!({"name": "x".repeat(121)})), 422, "long");
    assert!(detail.contains("name") && detail.contains("120"), "{detail}");
    let plain = http.patch(&url).header("content-type", "text/plain").body(r#"{"name":"x"}"#);
    assert_problem(plain.send().unwrap(), 415, "not JSON's content type");
    let broken = http.patch(&url).header("content-type", "application/json").body("{name");
    assert_problem(broken.send().unwrap(), 400, "not JSON");
    for id in ["00000000-0000-4000-8000-000000000000", "not-a-model"] {
        let other = server.url(&format!("/v1/models/{id}"));
        let response = http.patch(other).json(&serde_json::json!({"name": "x"})).send().unwrap();
        assert_problem(response, 404, id);
    }
    assert!(get_json(&server, &format!("/v1/models/{model}"))["name"].is_null());

    // Renaming while other requests read and then write (deleting meshes): every answer is
    // an answer, never a 500 of a locked database.
    let base = server.base.clone();
    let deleter = std::thread::spawn(move || {
        let http = client();
        let mut statuses = Vec::new();
        for k in 0..40 {
            let obj = format!("v 0 0 0\nv 1 0 0\nv 0 1 {k}\nf 1 2 3\n");
            let form = reqwest::blocking::multipart::Form::new().part("mesh", part(obj, "t.obj"));
            let mesh = json(http.post(format!("{base}/v1/meshes")).multipart(form).send().unwrap());
            let id = mesh["id"].as_str().unwrap();
            statuses.push(http.delete(format!("{base}/v1/meshes/{id}")).send().unwrap().status());
        }
        statuses
    });
    for k in 0..80 {
        let renamed = patch(serde_json::json!({ "name": format!("take {k}") }));
        assert_eq!(renamed.status(), 200, "{}", renamed.text().unwrap_or_default());
    }
    for status in deleter.join().unwrap() {
        assert_eq!(status, 204, "deleting a mesh while a model is renamed");
    }
    server.assert_healthy("model names");
}

/// `POST /v1/contours`: the CLI's drawing of a stored mesh, the mesh prepared once; its
/// errors.
#[test]
fn contours_of_a_stored_mesh() {
    let dir = temp_dir("studio-contours");
    let server = Server::start(dir.path(), &[]);
    let http = client();
    let obj = mesh_bytes("spot");
    let mesh = http
        .post(server.url("/v1/meshes"))
        .multipart(
            reqwest::blocking::multipart::Form::new().part("mesh", part(obj.clone(), "spot.obj")),
        )
        .send()
        .unwrap();
    let mesh_id = json(mesh)["id"].as_str().unwrap().to_string();
    let image = human_perspective::io::camera::ImageSize { width: 1024, height: 1024 };
    let camera = camera_for(&obj, image).to_json();
    let contours = |body: &Value| {
        let started = Instant::now();
        let response = http.post(server.url("/v1/contours")).json(body).send().unwrap();
        (response, started.elapsed())
    };

    let (first, first_took) = contours(&serde_json::json!({"mesh_id": mesh_id, "camera": camera}));
    assert_eq!(first.status(), 200);
    assert_eq!(first.headers()["content-type"], "image/svg+xml");
    let svg = first.text().unwrap();
    usvg::Tree::from_str(&svg, &usvg::Options::default()).expect("the SVG parses");
    assert!(svg.contains(r#"id="contours""#) && svg.contains("<path"), "{}", &svg[..200]);

    // The CLI's `contours` draws the same file from the same mesh and camera.
    std::fs::write(dir.path().join("spot.obj"), &obj).unwrap();
    std::fs::write(dir.path().join("camera.json"), camera.to_string()).unwrap();
    let cli = std::process::Command::new(env!("CARGO_BIN_EXE_human-perspective"))
        .args(["--quiet", "contours", "--mesh", "spot.obj", "--camera", "camera.json"])
        .args(["--out", "cli.svg"])
        .current_dir(dir.path())
        .status()
        .unwrap();
    assert!(cli.success());
    let from_cli = std::fs::read_to_string(dir.path().join("cli.svg")).unwrap();
    assert_eq!(svg, from_cli, "the service draws what the CLI draws");

    let metrics = http.get(server.url("/metrics")).send().unwrap().text().unwrap();
    assert!(metrics.contains("hp_cached_meshes 1"), "the prepared mesh is cached: {metrics}");
    let mut took = Vec::new();
    for azimuth in [10.0, 20.0, 30.0, 40.0, 50.0] {
        let turned = human_perspective::io::camera::Camera::from_json(&camera)
            .unwrap()
            .with_view_offset(azimuth, 0.0, glam::DVec3::ZERO, glam::DVec3::Y)
            .to_json();
        let (response, t) = contours(&serde_json::json!({"mesh_id": mesh_id, "camera": turned}));
        assert_eq!(response.status(), 200);
        response.bytes().unwrap();
        took.push(t);
    }
    let fastest = took.iter().min().copied().unwrap();
    assert!(
        fastest < Duration::from_millis(100),
        "a view of a cached mesh is quick: {took:?} (the first, preparing it: {first_took:?})"
    );

    let (as_json, _) =
        contours(&serde_json::json!({"mesh_id": mesh_id, "camera": camera, "format": "json"}));
    assert_eq!(as_json.headers()["content-type"], "application/json");
    let drawing = json(as_json);
    assert_eq!(drawing["image"]["width"], 1024);
    assert!(drawing["sample_spacing_px"].as_f64().is_some_and(|l| l > 0.0));
    let curves = drawing["curves"].as_array().unwrap();
    assert!(!curves.is_empty());
    for c in curves {
        let n = c["points"].as_array().unwrap().len();
        assert!(n >= 2 && n == c["points3d"].as_array().unwrap().len(), "{c}");
        assert!(["silhouette", "crease", "boundary"].contains(&c["kind"].as_str().unwrap()));
    }

    let mut wide = camera.clone();
    wide["projection"]["fov_y_deg"] = serde_json::json!(190.0);
    let unknown = "ab".repeat(32);
    for (body, status, names) in [
        (serde_json::json!({"mesh_id": unknown, "camera": camera}), 404, "mesh"),
        (serde_json::json!({"mesh_id": "../etc/passwd", "camera": camera}), 404, "mesh"),
        (serde_json::json!({"mesh_id": mesh_id, "camera": wide}), 422, "projection.fov_y_deg"),
        (serde_json::json!({"mesh_id": mesh_id, "camera": {"image": 3}}), 422, "image"),
        (serde_json::json!({"mesh_id": mesh_id}), 400, "camera"),
        (serde_json::json!({"camera": camera}), 400, "mesh_id"),
        (serde_json::json!({"mesh_id": mesh_id, "camera": camera, "x": 1}), 400, "x"),
        (serde_json::json!({"mesh_id": mesh_id, "camera": camera, "format": "png"}), 400, "format"),
    ] {
        let (response, _) = contours(&body);
        let detail = assert_problem(response, status, names);
        assert!(detail.contains(names), "{names}: {detail}");
    }
    let plain = http.post(server.url("/v1/contours")).body("{}").send().unwrap();
    assert_problem(plain, 415, "no JSON content type");
    server.assert_healthy("contours");
}

/// The JavaScript client is served at its stable path without the token, as JavaScript
/// (nothing sniffed), revalidated by its ETag, with CORS for the origins `--cors-origins`
/// allows (and none for others); it is the file the studio imports, and the API's answers
/// to those origins let them read `Retry-After`, which the client waits for.
#[test]
fn the_javascript_client_is_served_at_its_stable_path() {
    let dir = temp_dir("studio-client-module");
    let server = Server::start(
        dir.path(),
        &["--api-token", "s3cret", "--cors-origins", "https://app.example"],
    );
    let http = client();
    let url = server.url("/client/v1/api.js");
    let response = http.get(&url).send().unwrap();
    assert_eq!(response.status(), 200, "no token needed");
    let headers = response.headers().clone();
    assert_eq!(headers["content-type"], "text/javascript; charset=utf-8");
    assert_eq!(headers["cache-control"], "no-cache");
    assert_eq!(headers["x-content-type-options"], "nosniff");
    assert!(headers.get("access-control-allow-origin").is_none(), "no Origin, no CORS header");
    assert!(headers.get("content-security-policy").is_none(), "a module, not a page");
    let etag = headers["etag"].to_str().unwrap().to_string();
    let module = response.text().unwrap();
    let source = concat!(env!("CARGO_MANIFEST_DIR"), "/src/service/studio/assets/api.js");
    assert_eq!(module, std::fs::read_to_string(source).unwrap(), "the embedded file");
    assert!(module.contains("export class Client") && module.contains("export class ApiError"));

    let again = http.get(&url).header("if-none-match", &etag).send().unwrap();
    assert_eq!(again.status(), 304, "revalidated by its ETag");
    assert_eq!(again.headers()["etag"].to_str().unwrap(), etag);

    let from = |origin: &str| http.get(&url).header("origin", origin).send().unwrap();
    let allowed = from("https://app.example");
    assert_eq!(allowed.status(), 200);
    assert_eq!(allowed.headers()["access-control-allow-origin"], "https://app.example");
    let vary = allowed.headers().get_all("vary").iter().map(|v| v.to_str().unwrap().to_lowercase());
    assert!(vary.collect::<Vec<_>>().join(",").contains("origin"), "caches keep origins apart");
    let other = from("https://elsewhere.example");
    assert_eq!(other.status(), 200);
    assert!(other.headers().get("access-control-allow-origin").is_none(), "origin not allowed");

    // The studio imports this file from this path, and keeps no copy of its own.
    let studio = http.get(server.url("/studio/studio.js")).send().unwrap().text().unwrap();
    assert!(studio.contains(r#"from "/client/v1/api.js""#), "the studio is its first user");
    assert_problem(http.get(server.url("/studio/api.js")).send().unwrap(), 404, "no copy");

    // A refusal's Retry-After is readable from another origin (401 here: the header list).
    let api = http.get(server.url("/v1/models")).header("origin", "https://app.example").send();
    let api = api.unwrap();
    let exposed = api.headers()["access-control-expose-headers"].to_str().unwrap().to_lowercase();
    assert!(exposed.contains("retry-after"), "{exposed}");
    assert_problem(api, 401, "the API still wants the token");
}

/// The `/v1` paths a text names in string or template literals (`"/v1/x"`, `` `/v1/x/${id}` ``),
/// each `${…}` as the document's `{id}`.
fn client_paths(js: &str) -> std::collections::BTreeSet<String> {
    let mut paths = std::collections::BTreeSet::new();
    for line in
        js.lines().filter(|l| !l.trim_start().starts_with("//") && !l.trim_start().starts_with('*'))
    {
        for (at, quote) in line.match_indices(['"', '`']) {
            let rest = &line[at + quote.len()..];
            let Some(literal) = rest.strip_prefix("/v1/").and_then(|r| r.split_once(quote)) else {
                continue;
            };
            let mut path = String::from("/v1/");
            let mut text = literal.0;
            while let Some((head, tail)) = text.split_once("${") {
                path.push_str(head);
                path.push_str("{id}");
                text = tail.split_once('}').map_or("", |(_, t)| t);
            }
            path.push_str(text);
            paths.insert(path);
        }
    }
    paths
}

/// The JavaScript client and `openapi.yaml` name the same `/v1` paths, both ways: the client
/// reaches every resource the document describes and no other (the browser test
/// `another_origins_page_uses_the_javascript_client` calls each method against the server,
/// so a wrong method fails there). The Python client's own check is its `test_drift.py`.
#[test]
fn the_javascript_client_and_the_document_name_the_same_paths() {
    let root = env!("CARGO_MANIFEST_DIR");
    let js = std::fs::read_to_string(format!("{root}/src/service/studio/assets/api.js")).unwrap();
    let document = std::fs::read_to_string(format!("{root}/openapi.yaml")).unwrap();
    let documented: std::collections::BTreeSet<String> = document
        .lines()
        .filter_map(|l| l.strip_prefix("  /v1/")?.strip_suffix(':').map(|p| format!("/v1/{p}")))
        .collect();
    assert!(documented.len() >= 10, "the document's /v1 paths: {documented:?}");
    let called = client_paths(&js);
    assert_eq!(called, documented, "api.js's /v1 paths against openapi.yaml's");
    // The reader itself: a template's parameter, a string, and a comment left out.
    let sample = "// \"/v1/nothing\"\nf(`/v1/models/${id(m)}/render`, \"/v1/meshes\");";
    assert_eq!(
        client_paths(sample).into_iter().collect::<Vec<_>>(),
        ["/v1/meshes", "/v1/models/{id}/render"]
    );
}

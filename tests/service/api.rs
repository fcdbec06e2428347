//! The whole user journey against the real server over HTTP: upload meshes, train from a
//! synthetic sketch, read the model's metrics, render views (SVG and JSON, another mesh, an
//! explicit camera), download and re-import the model, list, delete; metrics and docs. Also
//! the HTTP details: long-polling a job, weak validators, compression, 405 with `Allow`,
//! and the JSON request log.

use std::io::Read;
use std::time::{Duration, Instant};

use crate::common::*;
use human_perspective::learning::model_file::sha256_hex;
use reqwest::blocking::multipart;

#[test]
fn user_journey() {
    let dir = temp_dir("journey");
    let server = Server::start(dir.path(), &[]);
    let http = client();
    assert_eq!(get_json(&server, "/healthz")["status"], "ok");
    let traced =
        http.get(server.url("/v1/meshes")).header("x-request-id", "trace-me-42").send().unwrap();
    assert_eq!(traced.headers()["x-request-id"], "trace-me-42", "request ids are propagated");
    assert!(
        http.get(server.url("/v1/meshes")).send().unwrap().headers().contains_key("x-request-id"),
        "and made when absent"
    );
    assert_eq!(get_json(&server, "/readyz")["status"], "ready");
    let docs = http.get(server.url("/openapi.yaml")).send().unwrap().text().unwrap();
    assert!(
        docs.starts_with("openapi: 3") && docs.contains("/v1/models/{id}/render"),
        "the served contract is the repo's openapi.yaml"
    );

    // Meshes: content-addressed, deduplicated.
    let inputs = spot_inputs();
    let upload = |bytes: &[u8]| {
        http.post(server.url("/v1/meshes"))
            .multipart(multipart::Form::new().part("mesh", part(bytes.to_vec(), "m.obj")))
            .send()
            .unwrap()
    };
    let first = upload(&inputs.obj);
    assert_eq!(first.status(), 201);
    let spot = json(first);
    assert_eq!(spot["id"], sha256_hex(&inputs.obj));
    assert!(spot["faces"].as_u64().unwrap() > 1000);
    let again = upload(&inputs.obj);
    assert_eq!(again.status(), 200, "the same bytes are not stored twice");
    assert_eq!(json(again)["id"], spot["id"]);
    let cow_obj = mesh_bytes("cow");
    let cow = json(upload(&cow_obj));
    let spot_id = spot["id"].as_str().unwrap().to_string();
    let cow_id = cow["id"].as_str().unwrap().to_string();
    let page = get_json(&server, "/v1/meshes?limit=1");
    assert_eq!(page["items"].as_array().unwrap().len(), 1);
    assert_eq!(page["items"][0]["id"], spot_id.as_str());
    let cursor = page["next_cursor"].as_str().expect("a second page");
    let page2 = get_json(&server, &format!("/v1/meshes?limit=1&cursor={cursor}"));
    assert_eq!(page2["items"][0]["id"], cow_id.as_str());
    assert!(page2["next_cursor"].is_null());

    // Training.
    let posted = post_job(&server, &inputs, Some(&spot_id), QUICK_CONFIG);
    assert_eq!(posted.status(), 202);
    let location = posted.headers()["location"].to_str().unwrap().to_string();
    let job = json(posted);
    assert_eq!(job["status"], "queued");
    let job_id = job["id"].as_str().unwrap().to_string();
    assert_eq!(location, format!("/v1/training-jobs/{job_id}"));
    let job = wait_job(&server, &job_id, Duration::from_secs(180), finished);
    assert_eq!(job["status"], "succeeded", "{job}\n{}", server.log());
    assert_eq!(job["progress"], 1.0);
    assert_eq!(job["attempts"], 1);
    assert!(
        job["started_at"].is_string() && job["finished_at"].is_string() && job["error"].is_null()
    );
    let model_id = job["model_id"].as_str().unwrap().to_string();
    let listed = get_json(&server, "/v1/training-jobs?status=succeeded");
    assert_eq!(listed["items"][0]["id"], job_id.as_str());
    assert_eq!(
        get_json(&server, "/v1/training-jobs?status=queued")["items"].as_array().unwrap().len(),
        0
    );

    // The model and its metrics.
    let model = get_json(&server, &format!("/v1/models/{model_id}"));
    assert_eq!(model["mesh_id"], spot_id.as_str());
    assert_eq!(model["job_id"], job_id.as_str());
    let ratio = model["metrics"]["training_view"]["alignment_ratio"]
        .as_f64()
        .expect("metrics.training_view.alignment_ratio");
    assert!(ratio.is_finite() && ratio > 0.0, "{ratio}");
    assert_eq!(model["config"]["initial"]["iterations"], 40);
    assert_eq!(get_json(&server, "/v1/models")["items"][0]["id"], model_id.as_str());

    // Renders: three views, JSON, another mesh, an explicit camera, conditional GET.
    let render = |query: &str| {
        http.get(server.url(&format!("/v1/models/{model_id}/render?{query}"))).send().unwrap()
    };
    let mut views = Vec::new();
    for query in [
        "azimuth_deg=0",
        "azimuth_deg=25&elevation_deg=10",
        "azimuth_deg=-30&layers=analytic,deviated",
    ] {
        let response = render(query);
        assert_eq!(response.status(), 200, "{query}");
        assert_eq!(response.headers()["content-type"], "image/svg+xml");
        assert!(response.headers().contains_key("etag"));
        let svg = response.text().unwrap();
        assert!(
            svg.contains("<svg") && svg.contains(r#"id="deviated""#),
            "{query}: {}",
            &svg[..svg.len().min(300)]
        );
        views.push(svg);
    }
    assert!(views[2].contains(r#"id="analytic""#));
    assert!(views[0] != views[1] && views[1] != views[2], "different views draw differently");
    let sketched = render("layers=sketch,deviated").text().unwrap();
    assert!(
        sketched.contains(r#"id="sketch""#),
        "the training sketch is drawn in the training view"
    );
    let as_json = json(render("azimuth_deg=15&format=json"));
    let curves = as_json["curves"].as_array().unwrap();
    assert!(
        !curves.is_empty()
            && curves.iter().all(|c| c["points"].as_array().unwrap().len()
                == c["points3d"].as_array().unwrap().len())
    );
    let on_cow = render(&format!("mesh_id={cow_id}&azimuth_deg=10"));
    assert_eq!(on_cow.status(), 200);
    let cow_svg = on_cow.text().unwrap();
    assert!(cow_svg.contains(r#"id="deviated""#) && cow_svg != views[0]);
    let first_view = render("azimuth_deg=0");
    let etag = first_view.headers()["etag"].to_str().unwrap().to_string();
    let cached = http
        .get(server.url(&format!("/v1/models/{model_id}/render?azimuth_deg=0")))
        .header("if-none-match", &etag)
        .send()
        .unwrap();
    assert_eq!(cached.status(), 304);
    let camera: serde_json::Value = serde_json::from_str(&inputs.camera).unwrap();
    let posted_render = http
        .post(server.url(&format!("/v1/models/{model_id}/render")))
        .json(&serde_json::json!({ "camera": camera, "azimuth_deg": 25, "elevation_deg": 10 }))
        .send()
        .unwrap();
    assert_eq!(posted_render.status(), 200);
    assert_eq!(
        posted_render.text().unwrap(),
        views[1],
        "POST with the training camera draws what GET draws"
    );

    // Download, re-import: the same drawing under a new id.
    let file = http.get(server.url(&format!("/v1/models/{model_id}/file"))).send().unwrap();
    assert_eq!(file.status(), 200);
    let hpm = file.bytes().unwrap().to_vec();
    assert!(hpm.starts_with(b"HPM1\n"));
    let imported = http
        .post(server.url("/v1/models"))
        .multipart(multipart::Form::new().part("model", part(hpm, "m.hpm")))
        .send()
        .unwrap();
    assert_eq!(imported.status(), 201);
    let imported = json(imported);
    let imported_id = imported["id"].as_str().unwrap().to_string();
    assert_ne!(imported_id, model_id);
    assert_eq!(imported["metrics"], model["metrics"]);
    let again = http
        .get(
            server.url(&format!("/v1/models/{imported_id}/render?azimuth_deg=25&elevation_deg=10")),
        )
        .send()
        .unwrap()
        .text()
        .unwrap();
    assert_eq!(again, views[1], "the imported model draws the same");

    // Deletes.
    assert_eq!(
        http.delete(server.url(&format!("/v1/models/{imported_id}"))).send().unwrap().status(),
        204
    );
    assert_problem(
        http.get(server.url(&format!("/v1/models/{imported_id}"))).send().unwrap(),
        404,
        "deleted model",
    );
    assert_problem(
        http.get(server.url(&format!("/v1/models/{imported_id}/render"))).send().unwrap(),
        404,
        "deleted model's render",
    );
    assert_eq!(
        http.delete(server.url(&format!("/v1/meshes/{cow_id}"))).send().unwrap().status(),
        204
    );
    assert_problem(
        http.get(server.url(&format!("/v1/meshes/{cow_id}"))).send().unwrap(),
        404,
        "deleted mesh",
    );
    assert_eq!(
        get_json(&server, &format!("/v1/models/{model_id}"))["id"],
        model_id.as_str(),
        "the trained model is still there"
    );

    // Metrics.
    let metrics = http.get(server.url("/metrics")).send().unwrap().text().unwrap();
    assert!(
        metrics.contains(
            r#"hp_http_requests_total{method="GET",route="/v1/models/{id}/render",status="200"}"#
        ),
        "{metrics}"
    );
    assert!(metrics.contains("hp_http_request_duration_seconds_bucket"));
    assert!(metrics.contains(r#"hp_jobs{status="succeeded"} 1"#));
    assert!(metrics.contains("hp_queue_depth 0"));
    let trained_seconds = |metrics: &str| {
        metrics
            .lines()
            .find_map(|l| l.strip_prefix("hp_training_seconds_total "))
            .and_then(|v| v.parse::<f64>().ok())
            .unwrap_or(0.0)
    };
    let seconds = trained_seconds(&metrics);
    assert!(seconds > 0.0, "{metrics}");

    // Deleting an ended job removes the job; its model stays, and its training time stays
    // counted (a counter never goes down).
    assert_eq!(
        http.delete(server.url(&format!("/v1/training-jobs/{job_id}"))).send().unwrap().status(),
        204,
        "delete a finished job"
    );
    assert_problem(
        http.get(server.url(&format!("/v1/training-jobs/{job_id}"))).send().unwrap(),
        404,
        "deleted job",
    );
    assert_eq!(
        get_json(&server, &format!("/v1/models/{model_id}"))["id"],
        model_id.as_str(),
        "the trained model outlives its job"
    );
    let metrics = http.get(server.url("/metrics")).send().unwrap().text().unwrap();
    assert!(metrics.contains(r#"hp_jobs{status="succeeded"} 0"#), "{metrics}");
    assert_eq!(trained_seconds(&metrics), seconds, "{metrics}");
}

/// `GET /v1/training-jobs/{id}?wait=S` answers at the bound while the job runs, and as soon
/// as it ends (here: cancelled) when that comes first; out-of-range waits are 400s.
#[test]
fn long_poll_waits_for_the_end_of_a_job() {
    let dir = temp_dir("long-poll");
    let server = Server::start(dir.path(), &[]);
    let http = client();
    let job = json(post_job(&server, &spot_inputs(), None, LONG_CONFIG));
    let id = job["id"].as_str().unwrap().to_string();
    let started = Instant::now();
    let still = get_json(&server, &format!("/v1/training-jobs/{id}?wait=2"));
    let waited = started.elapsed();
    assert!(!finished(&still), "a 3000-iteration job is still going after 2 s: {still}");
    assert!(
        waited >= Duration::from_millis(1900) && waited < Duration::from_secs(6),
        "answered at the bound: {waited:?}"
    );
    wait_job(&server, &id, Duration::from_secs(120), |j| j["status"] == "running");
    let cancel = http.post(server.url(&format!("/v1/training-jobs/{id}/cancel"))).send().unwrap();
    assert_eq!(cancel.status(), 202);
    let started = Instant::now();
    let ended = get_json(&server, &format!("/v1/training-jobs/{id}?wait=25"));
    let waited = started.elapsed();
    assert_eq!(ended["status"], "cancelled", "{ended}");
    assert!(waited < Duration::from_secs(10), "answered when the job ended: {waited:?}");
    let started = Instant::now();
    assert_eq!(
        get_json(&server, &format!("/v1/training-jobs/{id}?wait=25"))["status"],
        "cancelled"
    );
    assert!(started.elapsed() < Duration::from_secs(1), "an ended job answers at once");
    for wait in ["26", "-1", "soon"] {
        let d = assert_problem(
            http.get(server.url(&format!("/v1/training-jobs/{id}?wait={wait}"))).send().unwrap(),
            400,
            wait,
        );
        assert!(d.contains("wait") && d.contains("25"), "{wait}: {d}");
    }
}

/// Conditional renders with weak validators, compressed JSON and SVG, 405 with `Allow`, and
/// the request log's latency as a number.
#[test]
fn http_details() {
    let dir = temp_dir("http-details");
    let server = Server::start(dir.path(), &["--log-format", "json"]);
    let http = client();
    let job = json(post_job(&server, &spot_inputs(), None, QUICK_CONFIG));
    let job =
        get_json(&server, &format!("/v1/training-jobs/{}?wait=25", job["id"].as_str().unwrap()));
    assert_eq!(job["status"], "succeeded", "{job}");
    let render = server
        .url(&format!("/v1/models/{}/render?azimuth_deg=5", job["model_id"].as_str().unwrap()));

    let plain = http.get(&render).send().unwrap();
    assert_eq!(plain.status(), 200);
    assert!(plain.headers().get("content-encoding").is_none(), "not compressed unasked");
    let etag = plain.headers()["etag"].to_str().unwrap().to_string();
    let svg = plain.text().unwrap();
    for validator in
        [etag.clone(), format!("W/{etag}"), format!("\"other\", W/{etag}"), "*".to_string()]
    {
        let cached = http.get(&render).header("if-none-match", &validator).send().unwrap();
        assert_eq!(cached.status(), 304, "If-None-Match: {validator}");
        assert_eq!(cached.headers()["etag"], etag.as_str(), "{validator}");
        assert_eq!(cached.headers()["cache-control"], "private, max-age=3600", "{validator}");
    }
    let other = http.get(&render).header("if-none-match", "W/\"other\"").send().unwrap();
    assert_eq!(other.status(), 200, "another tag does not match");

    for (url, accept) in [
        (render.clone(), "gzip"),
        (render.clone(), "br;q=0.5, gzip"),
        (server.url("/openapi.yaml"), "gzip"),
    ] {
        let identity = http.get(&url).send().unwrap().bytes().unwrap();
        let compressed = http.get(&url).header("accept-encoding", accept).send().unwrap();
        assert_eq!(compressed.headers()["content-encoding"], "gzip", "{url} ({accept})");
        let body = compressed.bytes().unwrap();
        assert!(
            body.len() * 2 < identity.len(),
            "{url}: {} of {} bytes",
            body.len(),
            identity.len()
        );
        let mut decoded = Vec::new();
        flate2::read::GzDecoder::new(&body[..]).read_to_end(&mut decoded).unwrap();
        assert_eq!(decoded, identity, "{url}: gzip decodes to the same body");
    }
    assert_eq!(
        svg.as_bytes(),
        http.get(&render).send().unwrap().bytes().unwrap(),
        "renders repeat"
    );
    let page =
        http.get(server.url("/v1/training-jobs")).header("accept-encoding", "br").send().unwrap();
    assert_eq!(page.headers()["content-encoding"], "br", "JSON in brotli when asked");

    let put = http.put(server.url("/v1/meshes")).body("x").send().unwrap();
    assert_eq!(put.status(), 405);
    let allow = put.headers()["allow"].to_str().unwrap().to_string();
    assert!(allow.contains("GET") && allow.contains("POST") && !allow.contains("PUT"), "{allow}");
    assert_problem(put, 405, "PUT");

    let log = server.log();
    let line = log
        .lines()
        .filter_map(|l| serde_json::from_str::<serde_json::Value>(l).ok())
        .find(|l| l["fields"]["message"] == "finished processing request")
        .unwrap_or_else(|| panic!("a JSON line per request:\n{log}"));
    let latency = &line["fields"]["latency_ms"];
    assert!(latency.as_f64().is_some_and(|ms| ms >= 0.0), "latency_ms is a number: {line}");
    assert!(line["fields"]["status"].is_u64(), "{line}");
}

/// A view asked for again comes from the output cache: the same bytes and validator for SVG,
/// JSON, PNG (per scale), an explicit camera and another mesh, counted in `/metrics` and
/// bounded by `--output-cache-bytes`; what another replica deletes stops rendering at once,
/// although its renders are cached.
#[test]
fn repeated_renders_come_from_the_output_cache() {
    let dir = temp_dir("output-cache");
    let server = Server::start(dir.path(), &[]);
    let http = client();
    let job = json(post_job(&server, &spot_inputs(), None, QUICK_CONFIG));
    let job = wait_job(&server, job["id"].as_str().unwrap(), Duration::from_secs(180), finished);
    assert_eq!(job["status"], "succeeded", "{job}");
    let model_id = job["model_id"].as_str().unwrap().to_string();
    let form = multipart::Form::new().part("mesh", part(mesh_bytes("cow"), "cow.obj"));
    let cow = json(http.post(server.url("/v1/meshes")).multipart(form).send().unwrap());
    let cow_id = cow["id"].as_str().unwrap().to_string();
    // Another replica on the same database, its output cache room for a few SVG views.
    let replica_dir = temp_dir("output-cache-replica");
    let database = database_of(dir.path());
    let bound = 40_000;
    let replica = Server::start(
        replica_dir.path(),
        &["--database", &database, "--role", "api", "--output-cache-bytes", &bound.to_string()],
    );

    let counts = |server: &Server| {
        (
            metric(server, "hp_output_cache_hits_total"),
            metric(server, "hp_output_cache_misses_total"),
        )
    };
    let get = |server: &Server, query: &str, if_none_match: Option<&str>| {
        let mut request = http.get(server.url(&format!("/v1/models/{model_id}/render?{query}")));
        if let Some(tag) = if_none_match {
            request = request.header("if-none-match", tag);
        }
        request.send().unwrap()
    };
    let mut camera: serde_json::Value = serde_json::from_str(&spot_inputs().camera).unwrap();
    let post = |camera: &serde_json::Value| {
        http.post(server.url(&format!("/v1/models/{model_id}/render")))
            .json(&serde_json::json!({ "camera": camera, "azimuth_deg": 5, "format": "json" }))
            .send()
            .unwrap()
    };
    // (etag, content type, body) of a 200.
    let answer = |response: reqwest::blocking::Response| {
        assert_eq!(response.status(), 200);
        assert_eq!(response.headers()["cache-control"], "private, max-age=3600");
        let etag = response.headers()["etag"].to_str().unwrap().to_string();
        let content_type = response.headers()["content-type"].to_str().unwrap().to_string();
        (etag, content_type, response.bytes().unwrap().to_vec())
    };
    let mut drawn = Vec::new();
    for query in [
        "azimuth_deg=5".to_string(),
        "azimuth_deg=5&format=json".to_string(),
        "azimuth_deg=5&format=png&scale=0.5".to_string(),
        "azimuth_deg=5&format=png".to_string(),
        format!("azimuth_deg=5&mesh_id={cow_id}"),
    ] {
        let (hits, misses) = counts(&server);
        let first = answer(get(&server, &query, None));
        assert_eq!(counts(&server), (hits, misses + 1.0), "{query}: drawn");
        let again = answer(get(&server, &query, None));
        assert_eq!(again, first, "{query}: the same bytes, validator and type again");
        assert_eq!(counts(&server), (hits + 1.0, misses + 1.0), "{query}: from the cache");
        let not_modified = get(&server, &query, Some(&format!("W/{}", first.0)));
        assert_eq!(not_modified.status(), 304, "{query}");
        assert_eq!(not_modified.headers()["etag"], first.0.as_str(), "{query}");
        assert_eq!(counts(&server), (hits + 2.0, misses + 1.0), "{query}: a 304 from the cache");
        assert!(drawn.iter().all(|(etag, _, body)| etag != &first.0 && body != &first.2));
        drawn.push(first);
    }
    // Compressed as the client accepts (as the compression layer would), encoded once: the
    // same bytes again; pictures are not compressed.
    let before = metric(&server, "hp_output_cache_bytes");
    for (k, query, accept, coding) in [
        (0, "azimuth_deg=5", "gzip, deflate, br", Some("br")),
        (1, "azimuth_deg=5&format=json", "br;q=0.5, gzip", Some("gzip")),
        (3, "azimuth_deg=5&format=png", "br", None),
    ] {
        let (hits, misses) = counts(&server);
        let coded = || {
            let url = server.url(&format!("/v1/models/{model_id}/render?{query}"));
            let response = http.get(url).header("accept-encoding", accept).send().unwrap();
            assert_eq!(response.status(), 200);
            let encoding = response.headers().get("content-encoding").map(|v| v.to_str().unwrap());
            assert_eq!(encoding, coding, "{query} ({accept})");
            let vary = response.headers().get("vary").map(|v| v.to_str().unwrap().to_string());
            assert_eq!(vary.is_some(), coding.is_some(), "{query}: {vary:?}");
            assert_eq!(response.headers()["etag"], drawn[k].0.as_str());
            response.bytes().unwrap().to_vec()
        };
        let (first, again) = (coded(), coded());
        assert_eq!(first, again, "{query} ({accept}): the same coded bytes");
        let mut plain = Vec::new();
        match coding {
            Some("br") => brotli::BrotliDecompress(&mut &first[..], &mut plain).unwrap(),
            Some(_) => {
                flate2::read::GzDecoder::new(&first[..]).read_to_end(&mut plain).unwrap();
            }
            None => plain = first.clone(),
        }
        assert_eq!(plain, drawn[k].2, "{query} ({accept}) decodes to the body");
        assert!(coding.is_none() || first.len() * 2 < plain.len(), "{query}: compressed");
        assert_eq!(counts(&server), (hits + 2.0, misses), "{query} ({accept}): from the cache");
    }
    assert!(metric(&server, "hp_output_cache_bytes") > before, "the codings are counted");
    let (hits, misses) = counts(&server);
    let posted = answer(post(&camera));
    assert_eq!(posted, answer(post(&camera)), "a POST's camera is part of the key");
    assert_eq!(posted.2, drawn[1].2, "the training camera's view, as the GET drew it");
    camera["projection"]["fov_y_deg"] =
        (camera["projection"]["fov_y_deg"].as_f64().unwrap() + 5.0).into();
    let wider = answer(post(&camera));
    assert!(wider.0 != posted.0 && wider.2 != posted.2, "another camera, another render");
    assert_eq!(counts(&server), (hits + 1.0, misses + 2.0));
    let cached_bytes: usize = drawn.iter().chain([&posted, &wider]).map(|(_, _, b)| b.len()).sum();
    assert_eq!(metric(&server, "hp_cached_outputs"), 7.0);
    assert!(metric(&server, "hp_output_cache_bytes") >= cached_bytes as f64);

    // The replica's bound: the least recently used views go, the newest stay; a render
    // larger than the whole bound is never kept.
    let views = 12;
    for k in 0..views {
        answer(get(&replica, &format!("azimuth_deg={}", 10 * k), None));
        let bytes = metric(&replica, "hp_output_cache_bytes");
        assert!(bytes > 0.0 && bytes <= bound as f64, "{bytes} bytes cached over {bound}");
    }
    assert!(metric(&replica, "hp_cached_outputs") < views as f64, "some views were evicted");
    let (hits, misses) = counts(&replica);
    answer(get(&replica, &format!("azimuth_deg={}", 10 * (views - 1)), None));
    assert_eq!(counts(&replica), (hits + 1.0, misses), "the newest view is kept");
    answer(get(&replica, "azimuth_deg=0", None));
    assert_eq!(counts(&replica), (hits + 1.0, misses + 1.0), "the oldest one was evicted");
    let large = "azimuth_deg=0&format=png&scale=4";
    let png = answer(get(&replica, large, None));
    assert!(png.2.len() > bound, "a {} byte picture", png.2.len());
    assert_eq!(answer(get(&replica, large, None)), png, "drawn again, the same");
    assert_eq!(counts(&replica), (hits + 1.0, misses + 3.0), "too large to keep");

    // Deleted on the replica: the first server stops serving its cached renders.
    let mesh_render = format!("azimuth_deg=5&mesh_id={cow_id}");
    let deleted = http.delete(replica.url(&format!("/v1/meshes/{cow_id}"))).send().unwrap();
    assert_eq!(deleted.status(), 204);
    assert_problem(get(&server, &mesh_render, None), 404, "a cached render of a deleted mesh");
    assert_eq!(metric(&server, "hp_cached_outputs"), 6.0, "its output is forgotten");
    let deleted = http.delete(replica.url(&format!("/v1/models/{model_id}"))).send().unwrap();
    assert_eq!(deleted.status(), 204);
    let (hits, _) = counts(&server);
    assert_problem(get(&server, "azimuth_deg=5", None), 404, "a cached render of a deleted model");
    let tag = drawn[0].0.clone();
    assert_problem(get(&server, "azimuth_deg=5", Some(&tag)), 404, "not a 304 either");
    assert_eq!(counts(&server).0, hits, "no hit counted");
    assert_eq!(metric(&server, "hp_cached_outputs"), 0.0, "the model's outputs are forgotten");
    assert_eq!(metric(&replica, "hp_cached_outputs"), 0.0, "and on the replica that deleted it");
    server.assert_healthy("the output cache");
    replica.assert_healthy("the output cache");
}

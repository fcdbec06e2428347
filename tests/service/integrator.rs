//! What an integrator relies on (issue 28): cancel as its own idempotent call and delete
//! only of ended jobs, names given at creation, mesh file names, lists newest first and
//! without the configuration, one status per kind of error in words without the framework's
//! or Rust's, 415s naming what a route reads, idempotency and token errors that say what was
//! checked, `scale` refused where it means nothing, and turntables as animated PNGs with more
//! than 73 views.

use std::time::Duration;

use crate::common::*;
use reqwest::blocking::multipart::Form;
use serde_json::Value;

/// A multipart form of a training job on spot, `name`d when given.
fn job_form(inputs: &Inputs, config: &str, name: Option<&str>) -> Form {
    let form = Form::new()
        .part("mesh", part(inputs.obj.clone(), "spot.obj"))
        .part("sketch", part(inputs.sketch.clone(), "sketch.svg"))
        .text("camera", inputs.camera.clone())
        .text("config", config.to_string());
    match name {
        Some(name) => form.text("name", name.to_string()),
        None => form,
    }
}

fn post_cancel(server: &Server, id: &str) -> reqwest::blocking::Response {
    client().post(server.url(&format!("/v1/training-jobs/{id}/cancel"))).send().unwrap()
}

fn delete_job(server: &Server, id: &str) -> reqwest::blocking::Response {
    client().delete(server.url(&format!("/v1/training-jobs/{id}"))).send().unwrap()
}

#[test]
fn cancel_is_idempotent_and_delete_removes_only_ended_jobs() {
    let dir = temp_dir("cancel");
    let server = Server::start(dir.path(), &[]);
    let inputs = spot_inputs();
    let running = json(post_job(&server, &inputs, None, LONG_CONFIG));
    let running = running["id"].as_str().unwrap().to_string();
    let queued = json(post_job(&server, &inputs, None, LONG_CONFIG));
    let queued = queued["id"].as_str().unwrap().to_string();
    wait_job(&server, &running, Duration::from_secs(120), |j| j["status"] == "running");

    // Deleting is not cancelling: a job that has not ended stays, and the answer says how.
    for id in [&running, &queued] {
        let detail = assert_problem(delete_job(&server, id), 409, "delete an unfinished job");
        assert!(detail.contains(&format!("/v1/training-jobs/{id}/cancel")), "{detail}");
    }
    assert_eq!(get_json(&server, &format!("/v1/training-jobs/{queued}"))["status"], "queued");

    // A queued job is cancelled at once; again, it is returned as it is.
    for _ in 0..2 {
        let cancelled = post_cancel(&server, &queued);
        assert_eq!(cancelled.status(), 200);
        assert_eq!(json(cancelled)["status"], "cancelled");
    }
    // A running one: 202 while it stops, and a retry changes nothing (202 or, once it has
    // stopped, 200 cancelled).
    assert_eq!(post_cancel(&server, &running).status(), 202);
    let retried = post_cancel(&server, &running);
    assert!(matches!(retried.status().as_u16(), 200 | 202), "{}", retried.status());
    let ended = wait_job(&server, &running, Duration::from_secs(30), finished);
    assert_eq!(ended["status"], "cancelled", "{ended}");
    let after = post_cancel(&server, &running);
    assert_eq!(after.status(), 200);
    assert_eq!(json(after)["status"], "cancelled", "a retried cancel does not erase the job");
    assert_eq!(get_json(&server, &format!("/v1/training-jobs/{running}"))["status"], "cancelled");

    // A succeeded job: a cancel returns it unchanged.
    let (_, done) = trained_model(&server);
    let done_id = done["id"].as_str().unwrap();
    let unchanged = post_cancel(&server, done_id);
    assert_eq!(unchanged.status(), 200);
    assert_eq!(json(unchanged)["status"], "succeeded");

    // Only an explicit DELETE removes an ended job.
    for id in [running.as_str(), queued.as_str(), done_id] {
        assert_eq!(delete_job(&server, id).status(), 204, "{id}");
        assert_problem(delete_job(&server, id), 404, "a deleted job");
        assert_problem(post_cancel(&server, id), 404, "cancel a deleted job");
    }
    server.assert_healthy("cancel and delete");
}

#[test]
fn names_file_names_and_lists_newest_first_without_the_configuration() {
    let dir = temp_dir("names");
    let server = Server::start(dir.path(), &[]);
    let inputs = spot_inputs();
    let http = client();

    // A job's name is given when it is posted, kept while it runs, and its model takes it.
    let posted = http
        .post(server.url("/v1/training-jobs"))
        .multipart(job_form(&inputs, QUICK_CONFIG, Some("  spot, quick  ")))
        .send()
        .unwrap();
    assert_eq!(posted.status(), 202);
    let posted = json(posted);
    assert_eq!(posted["name"], "spot, quick", "trimmed like a model's name");
    let job_id = posted["id"].as_str().unwrap();
    let listed = get_json(&server, "/v1/training-jobs");
    assert_eq!(listed["items"][0]["name"], "spot, quick");
    let job = wait_job(&server, job_id, Duration::from_secs(180), finished);
    assert_eq!(job["status"], "succeeded", "{job}");
    let model = get_json(&server, &format!("/v1/models/{}", job["model_id"].as_str().unwrap()));
    assert_eq!(model["name"], "spot, quick");
    let refused = http
        .post(server.url("/v1/training-jobs"))
        .multipart(job_form(&inputs, QUICK_CONFIG, Some("evil\u{202E}gpj.exe")))
        .send()
        .unwrap();
    let detail = assert_problem(refused, 422, "a name with a bidirectional control");
    assert!(detail.contains("U+202E"), "{detail}");

    // The mesh keeps the file name it was uploaded with (its base name), from its first upload.
    let meshes = get_json(&server, "/v1/meshes");
    assert_eq!(meshes["items"][0]["file_name"], "spot.obj", "{meshes}");
    let cow = http
        .post(server.url("/v1/meshes"))
        .multipart(Form::new().part("mesh", part(mesh_bytes("cow"), "C:\\models\\cow v2.obj")))
        .send()
        .unwrap();
    assert_eq!(json(cow)["file_name"], "cow v2.obj");
    let again = http
        .post(server.url("/v1/meshes"))
        .multipart(Form::new().part("mesh", part(mesh_bytes("cow"), "other.obj")))
        .send()
        .unwrap();
    assert_eq!(again.status(), 200);
    assert_eq!(json(again)["file_name"], "cow v2.obj", "the first upload's name stays");

    // Lists: oldest first by default, newest first with order=desc, paged either way.
    let other = json(post_job(&server, &inputs, None, QUICK_CONFIG));
    wait_job(&server, other["id"].as_str().unwrap(), Duration::from_secs(180), finished);
    let ids = |page: &Value| -> Vec<String> {
        page["items"].as_array().unwrap().iter().map(|m| m["id"].as_str().unwrap().into()).collect()
    };
    for list in ["/v1/models", "/v1/training-jobs", "/v1/meshes"] {
        let oldest = ids(&get_json(&server, list));
        let mut newest = ids(&get_json(&server, &format!("{list}?order=desc")));
        assert!(oldest.len() >= 2, "{list}: {oldest:?}");
        newest.reverse();
        assert_eq!(oldest, newest, "{list}: desc is the reverse order");
        let first = get_json(&server, &format!("{list}?order=desc&limit=1"));
        let cursor = first["next_cursor"].as_str().expect("a second page");
        let second = get_json(&server, &format!("{list}?order=desc&limit=1&cursor={cursor}"));
        assert_eq!(ids(&second)[0], newest[newest.len() - 2], "{list}: the next older one");
        let detail = assert_problem(
            http.get(server.url(&format!("{list}?order=newest"))).send().unwrap(),
            400,
            "a bad order",
        );
        assert!(detail.contains("asc") && detail.contains("desc"), "{detail}");
    }

    // A list item leaves the configuration to the model's own GET.
    let page = get_json(&server, "/v1/models");
    for item in page["items"].as_array().unwrap() {
        assert!(item.get("config").is_none(), "{item}");
        assert!(item["metrics"]["training_view"]["alignment_ratio"].is_number(), "{item}");
        let one = get_json(&server, &format!("/v1/models/{}", item["id"].as_str().unwrap()));
        assert!(one["config"]["initial"]["iterations"].is_number(), "{one}");
    }
    server.assert_healthy("names and lists");
}

#[test]
fn errors_have_one_status_per_kind_and_say_what_to_change() {
    let dir = temp_dir("errors");
    let server = Server::start(dir.path(), &[]);
    let http = client();
    let inputs = spot_inputs();
    let (model, _) = trained_model(&server);
    let render = server.url(&format!("/v1/models/{model}/render"));

    // A value that does not parse is a 400 in a query and in a JSON body alike, in words.
    let in_query = assert_problem(
        http.get(format!("{render}?azimuth_deg=abc")).send().unwrap(),
        400,
        "a bad float in the query",
    );
    let camera: Value = serde_json::from_str(&inputs.camera).unwrap();
    let in_body = assert_problem(
        http.post(&render)
            .json(&serde_json::json!({"camera": camera, "azimuth_deg": "abc"}))
            .send()
            .unwrap(),
        400,
        "a bad float in a JSON body",
    );
    for detail in [&in_query, &in_body] {
        assert!(detail.contains("azimuth_deg") && detail.contains("number"), "{detail}");
        assert!(!detail.contains("f64") && !detail.contains("float literal"), "{detail}");
    }
    let limit = assert_problem(
        http.get(server.url("/v1/models?limit=ten")).send().unwrap(),
        400,
        "a bad integer",
    );
    assert!(limit.contains("not a whole number"), "{limit}");

    // A 415 names the media type the route reads, and what came.
    let form = assert_problem(
        http.post(server.url("/v1/meshes"))
            .header("content-type", "text/plain")
            .body("x")
            .send()
            .unwrap(),
        415,
        "text to a form route",
    );
    assert!(form.contains("multipart/form-data") && form.contains("`text/plain`"), "{form}");
    assert!(!form.contains("boundary` for"), "no framework wording: {form}");
    let body = assert_problem(
        http.post(server.url("/v1/contours"))
            .header("content-type", "text/plain")
            .body("x")
            .send()
            .unwrap(),
        415,
        "text to a JSON route",
    );
    assert!(body.contains("application/json"), "{body}");

    // `scale` sizes a picture only: refused, not ignored, with SVG and JSON.
    for format in ["svg", "json"] {
        let detail = assert_problem(
            http.get(format!("{render}?format={format}&scale=2")).send().unwrap(),
            400,
            "scale without png",
        );
        assert!(detail.contains("format=png"), "{detail}");
    }
    let png = http.get(format!("{render}?format=png&scale=0.5")).send().unwrap();
    assert_eq!(png.status(), 200);

    // The iteration maximum: what counts towards it, and how to reach it.
    let over = assert_problem(
        http.post(server.url("/v1/training-jobs"))
            .multipart(job_form(&inputs, r#"{"initial": {"iterations": 100000}}"#, None))
            .send()
            .unwrap(),
        422,
        "100000 initial iterations with the default rounds",
    );
    assert!(
        over.contains("initial.iterations 100000")
            && over.contains("augmentation.rounds[0].optim.iterations 200")
            && over.contains("augmentation.enabled false"),
        "{over}"
    );
    let reachable = http
        .post(server.url("/v1/training-jobs"))
        .multipart(job_form(
            &inputs,
            r#"{"initial": {"iterations": 100000}, "augmentation": {"enabled": false}}"#,
            None,
        ))
        .send()
        .unwrap();
    // Within the bound; what the server's training budget says of it is another matter.
    let status = reachable.status().as_u16();
    let text = reachable.text().unwrap();
    assert!(
        status == 202 || (status == 422 && !text.contains("in all stages")),
        "{status}: {text}"
    );

    // A sketch drawn for another image names the field (and flag) that rescales it.
    let mut small: Value = serde_json::from_str(&inputs.camera).unwrap();
    small["image"] = serde_json::json!({"width": 256, "height": 256});
    let mismatch = assert_problem(
        http.post(server.url("/v1/training-jobs"))
            .multipart(
                Form::new()
                    .part("mesh", part(inputs.obj.clone(), "spot.obj"))
                    .part("sketch", part(inputs.sketch.clone(), "sketch.svg"))
                    .text("camera", small.to_string()),
            )
            .send()
            .unwrap(),
        422,
        "a sketch for another image",
    );
    assert!(
        mismatch.contains("rescale_sketch=true") && mismatch.contains("--rescale-sketch"),
        "{mismatch}"
    );
    server.assert_healthy("errors");
}

#[test]
fn idempotency_keys_are_per_route_and_tokens_tell_missing_from_wrong() {
    let dir = temp_dir("keys");
    let server = Server::start(dir.path(), &["--api-token", "s3cret"]);
    let http = client();
    let auth = "Bearer s3cret";

    // The same key on another route is a request of its own; on the same route with another
    // body it is refused, and the message says so.
    let mesh = |bytes: Vec<u8>| {
        http.post(server.url("/v1/meshes"))
            .header("authorization", auth)
            .header("idempotency-key", "k-1")
            .multipart(Form::new().part("mesh", part(bytes, "m.obj")))
            .send()
            .unwrap()
    };
    assert_eq!(mesh(mesh_bytes("spot")).status(), 201);
    let detail = assert_problem(mesh(mesh_bytes("cow")), 422, "the key with another body");
    assert!(detail.contains("on this route with another body"), "{detail}");
    let model_import = http
        .post(server.url("/v1/models"))
        .header("authorization", auth)
        .header("idempotency-key", "k-1")
        .multipart(Form::new().part("model", part(b"not a model".to_vec(), "m.hpm")))
        .send()
        .unwrap();
    let other_route = assert_problem(model_import, 422, "the key on another route");
    assert!(
        !other_route.contains("Idempotency-Key"),
        "judged as a request of its own: {other_route}"
    );

    // A missing token and a wrong one are both 401, told apart.
    let missing = http.get(server.url("/v1/models")).send().unwrap();
    assert_eq!(missing.headers()["www-authenticate"], "Bearer realm=\"human-perspective\"");
    let missing = assert_problem(missing, 401, "no token");
    assert!(missing.contains("requires"), "{missing}");
    let wrong =
        http.get(server.url("/v1/models")).header("authorization", "Bearer guess").send().unwrap();
    let challenge = wrong.headers()["www-authenticate"].to_str().unwrap().to_string();
    assert!(challenge.contains("error=\"invalid_token\""), "{challenge}");
    let wrong = assert_problem(wrong, 401, "a wrong token");
    assert!(wrong.contains("not this server's"), "{wrong}");
}

#[test]
fn turntables_come_as_animated_pngs_and_with_more_than_73_views() {
    let dir = temp_dir("turntable");
    let server = Server::start(dir.path(), &[]);
    let http = client();
    let (model, _) = trained_model(&server);
    let turntable = |query: &str| {
        http.get(server.url(&format!("/v1/models/{model}/turntable?{query}"))).send().unwrap()
    };

    // 121 views (1° steps over 120°): more than the old 73.
    let views = json(turntable("azimuth_from_deg=-60&azimuth_to_deg=60&azimuth_step_deg=1"));
    assert_eq!(views["views"].as_array().unwrap().len(), 121);

    // An animated PNG: one frame per view at the scale asked, each shown frame_ms, looping.
    let response = turntable("azimuth_step_deg=30&format=png&scale=0.5&frame_ms=250");
    assert_eq!(response.status(), 200);
    assert_eq!(response.headers()["content-type"], "image/png");
    assert!(response.headers().contains_key("etag"));
    let bytes = response.bytes().unwrap().to_vec();
    let mut reader = png::Decoder::new(std::io::Cursor::new(bytes)).read_info().unwrap();
    let control = reader.info().animation_control().expect("an animation");
    assert_eq!((control.num_frames, control.num_plays), (5, 0), "−60…60 every 30°, looping");
    assert_eq!((reader.info().width, reader.info().height), (256, 256), "spot's 512² at 0.5");
    let mut pixels = vec![0; reader.output_buffer_size().unwrap()];
    let mut frames = Vec::new();
    for _ in 0..5 {
        reader.next_frame(&mut pixels).unwrap();
        let control = reader.info().frame_control().unwrap();
        assert_eq!((control.delay_num, control.delay_den), (250, 1000));
        // Half-pixel lines at scale 0.5 come out grey: any sample off white is ink.
        let ink = pixels.iter().filter(|&&v| v < 240).count();
        assert!(ink > 300, "every frame draws the model: {ink} inked samples");
        frames.push(pixels.clone());
    }
    assert!(frames.windows(2).all(|w| w[0] != w[1]), "each frame is another view");

    // Bounded before anything is drawn, and every parameter where it means something.
    let detail = assert_problem(
        turntable("azimuth_from_deg=-180&azimuth_to_deg=180&azimuth_step_deg=1&format=png&scale=4"),
        400,
        "an animation of too many pixels",
    );
    assert!(detail.contains("azimuth_step_deg") && detail.contains("scale"), "{detail}");
    for (query, names) in [
        ("frame_ms=100", "frame_ms"),
        ("scale=2", "format=png"),
        ("format=svg", "json"),
        ("format=png&frame_ms=5", "frame_ms"),
        ("azimuth_from_deg=-180&azimuth_to_deg=180&azimuth_step_deg=0.5", "361"),
    ] {
        let detail = assert_problem(turntable(query), 400, query);
        assert!(detail.contains(names), "{query}: {detail}");
    }
    server.assert_healthy("turntables");
}

#[test]
fn a_claim_left_by_a_stopped_server_does_not_hold_its_key() {
    let dir = temp_dir("abandoned-key");
    let server = Server::start(dir.path(), &[]);
    // Claims as a request cut by a shutdown leaves them: no response, one made long before
    // (100 s: past the 30 s request timeout), one just now (still running, as far as anyone
    // can tell). Keys live the default 24 h, so a claim made `age` ago expires at now + 86400 - age.
    for (key, age) in [("stale", "100"), ("fresh", "1")] {
        let inserted = execute_sql(
            dir.path(),
            "INSERT INTO idempotency_keys (route, key, fingerprint, expires_at) \
             VALUES ('/v1/meshes', ?1, 'another request', \
             CAST(strftime('%s', 'now') AS INTEGER) + 86400 - ?2)",
            "INSERT INTO idempotency_keys (route, key, fingerprint, expires_at) \
             VALUES ('/v1/meshes', $1, 'another request', \
             CAST(EXTRACT(EPOCH FROM now()) AS BIGINT) + 86400 - CAST($2 AS BIGINT))",
            &[key, age],
        );
        assert_eq!(inserted, 1);
    }
    let upload = |key: &str| {
        client()
            .post(server.url("/v1/meshes"))
            .header("idempotency-key", key)
            .multipart(Form::new().part("mesh", part(mesh_bytes("spot"), "spot.obj")))
            .send()
            .unwrap()
    };
    assert_eq!(upload("stale").status(), 201, "an abandoned claim is taken over");
    let replayed = upload("stale");
    assert_eq!(replayed.status(), 201, "and then replays as any key does");
    assert_eq!(replayed.headers()["idempotent-replayed"], "true");
    // A claim that may still be running holds its key: another request under it is refused.
    let detail = assert_problem(upload("fresh"), 422, "a claim that may still be running");
    assert!(detail.contains("with another body"), "{detail}");
}

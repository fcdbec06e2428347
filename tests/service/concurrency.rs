//! Renders are served while a job trains (they never wait behind it), and a running job
//! is cancelled at its next iteration by DELETE.

use std::time::Duration;

use crate::common::*;

#[test]
fn renders_while_training_and_cancellation() {
    let dir = temp_dir("concurrency");
    let inputs = spot_inputs();
    let server = Server::start(dir.path(), &[]);
    let quick = json(post_job(&server, &inputs, None, QUICK_CONFIG));
    let quick =
        wait_job(&server, quick["id"].as_str().unwrap(), Duration::from_secs(180), finished);
    assert_eq!(quick["status"], "succeeded", "{quick}");
    let model_id = quick["model_id"].as_str().unwrap().to_string();
    let mesh_id = quick["mesh_id"].as_str().unwrap().to_string();

    let long = json(post_job(&server, &inputs, Some(&mesh_id), LONG_CONFIG));
    let long_id = long["id"].as_str().unwrap().to_string();
    wait_job(&server, &long_id, Duration::from_secs(120), |j| j["status"] == "running");

    let base = server.base.clone();
    let threads: Vec<_> = (0..4)
        .map(|t| {
            let (base, model_id) = (base.clone(), model_id.clone());
            std::thread::spawn(move || {
                let http = client();
                (0..8)
                    .map(|k| {
                        let format = if k % 2 == 0 { "svg" } else { "json" };
                        let url = format!(
                            "{base}/v1/models/{model_id}/render?azimuth_deg={}&format={format}",
                            t * 10 + k
                        );
                        let response = http.get(url).send().unwrap();
                        let ok = response.status() == 200;
                        let body = response.bytes().unwrap();
                        ok && !body.is_empty()
                    })
                    .collect::<Vec<bool>>()
            })
        })
        .collect();
    let results: Vec<bool> = threads.into_iter().flat_map(|t| t.join().unwrap()).collect();
    assert_eq!(results.len(), 32);
    assert!(results.iter().all(|ok| *ok), "every render succeeded: {results:?}");
    let still = get_json(&server, &format!("/v1/training-jobs/{long_id}"));
    assert_eq!(still["status"], "running", "the renders ran while the job trained: {still}");

    // Cancel the running job: 202, then cancelled within an iteration.
    let cancel =
        client().post(server.url(&format!("/v1/training-jobs/{long_id}/cancel"))).send().unwrap();
    assert_eq!(cancel.status(), 202);
    let cancelled = wait_job(&server, &long_id, Duration::from_secs(30), finished);
    assert_eq!(cancelled["status"], "cancelled", "{cancelled}");
    assert!(cancelled["model_id"].is_null());

    // A queued job is cancelled at once.
    let a = json(post_job(&server, &inputs, Some(&mesh_id), LONG_CONFIG));
    let b = json(post_job(&server, &inputs, Some(&mesh_id), LONG_CONFIG));
    let b_id = b["id"].as_str().unwrap();
    let cancel_b =
        client().post(server.url(&format!("/v1/training-jobs/{b_id}/cancel"))).send().unwrap();
    assert_eq!(cancel_b.status(), 200, "b waits behind a");
    assert_eq!(json(cancel_b)["status"], "cancelled");
    let a_id = a["id"].as_str().unwrap();
    wait_job(&server, a_id, Duration::from_secs(120), |j| j["status"] == "running");
    assert_eq!(
        client()
            .post(server.url(&format!("/v1/training-jobs/{a_id}/cancel")))
            .send()
            .unwrap()
            .status(),
        202
    );
    wait_job(&server, a_id, Duration::from_secs(30), finished);
    assert_eq!(
        get_json(&server, "/v1/models")["items"].as_array().unwrap().len(),
        1,
        "cancelled jobs leave no model"
    );
}

/// Uploads `obj`; its id.
fn upload(server: &Server, obj: Vec<u8>) -> String {
    let form = reqwest::blocking::multipart::Form::new().part("mesh", part(obj, "mesh.obj"));
    let response = client().post(server.url("/v1/meshes")).multipart(form).send().unwrap();
    json(response)["id"].as_str().unwrap().to_string()
}

/// Issue 27: ten camera fits on the bunny at once held every render slot for up to 27 s and a
/// cheap drawing waited 28.2 s. Fits now take slots of their own (2): the drawings keep
/// theirs, and a fit that would wait past the request timeout is refused at once.
#[test]
fn camera_fits_do_not_starve_renders() {
    let dir = temp_dir("fits-and-renders");
    let server = Server::start(dir.path(), &["--request-timeout-secs", "12"]);
    let inputs = spot_inputs();
    let bunny = upload(&server, mesh_bytes("stanford-bunny"));
    let spot = upload(&server, inputs.obj.clone());
    let camera: serde_json::Value = serde_json::from_str(&inputs.camera).unwrap();
    let drawing = serde_json::json!({"mesh_id": spot, "camera": camera});
    let draw = || {
        let started = std::time::Instant::now();
        let response = client().post(server.url("/v1/contours")).json(&drawing).send().unwrap();
        assert_eq!(response.status(), 200, "{}", response.text().unwrap_or_default());
        started.elapsed()
    };
    draw(); // the mesh prepared and cached

    let fits: Vec<_> = (0..10)
        .map(|_| {
            let (url, bunny, sketch) =
                (server.url("/v1/camera-fits"), bunny.clone(), inputs.sketch.clone());
            std::thread::spawn(move || {
                let form = reqwest::blocking::multipart::Form::new()
                    .text("mesh_id", bunny)
                    .part("sketch", part(sketch, "sketch.svg"));
                let started = std::time::Instant::now();
                let response = client().post(url).multipart(form).send().unwrap();
                let retry = response.headers().get("retry-after").is_some();
                (response.status().as_u16(), retry, started.elapsed().as_secs_f64().round())
            })
        })
        .collect();
    std::thread::sleep(Duration::from_millis(300));
    let mut latencies: Vec<Duration> = (0..30)
        .map(|_| {
            let took = draw();
            std::thread::sleep(Duration::from_millis(100));
            took
        })
        .collect();
    let answers: Vec<(u16, bool, f64)> = fits.into_iter().map(|t| t.join().unwrap()).collect();
    latencies.sort();
    let p99 = latencies[latencies.len() - 1];
    println!(
        "drawings while 10 fits ran: median {:?}, p99 {p99:?}; fits {answers:?}",
        latencies[15]
    );
    assert!(p99 < Duration::from_secs(3), "a drawing waited {p99:?} behind the fits");
    assert!(answers.iter().all(|&(status, ..)| status == 200 || status == 429), "{answers:?}");
    assert!(answers.iter().any(|&(status, ..)| status == 200), "fits run: {answers:?}");
    assert!(
        answers.iter().filter(|a| a.0 == 429).all(|&(_, retry, _)| retry),
        "a refused fit says when to retry: {answers:?}"
    );
}

/// Issue 27: twenty training jobs posted at once with a 4.5 MB 6000² PNG of noise (inside
/// every per-request limit) got `408` at 30 s while both cores stayed busy 20 s more and the
/// process reached 5.1 GB. Pictures are now vectorized under a share of their own (2 at once,
/// each reserving its memory bound from `--raster-memory-bytes`): the rest are refused at
/// once with `Retry-After`, and a picture whose request ended stops being vectorized.
#[test]
fn raster_sketches_are_vectorized_under_a_budget_and_stop_with_their_request() {
    let dir = temp_dir("raster-share");
    let server = Server::start(dir.path(), &["--request-timeout-secs", "2"]);
    let inputs = spot_inputs();
    let spot = upload(&server, inputs.obj.clone());
    let noise = crate::raster::adversarial_png("noise1", 6000, 6000).unwrap();
    assert!(noise.len() > 4_000_000 && noise.len() < 5_000_000, "{} bytes", noise.len());
    let posts: Vec<_> = (0..20)
        .map(|_| {
            let (url, spot, camera, noise) = (
                server.url("/v1/training-jobs"),
                spot.clone(),
                inputs.camera.clone(),
                noise.clone(),
            );
            std::thread::spawn(move || {
                let form = reqwest::blocking::multipart::Form::new()
                    .text("mesh_id", spot)
                    .text("camera", camera)
                    .part("sketch", part(noise, "noise.png"));
                let response = client().post(url).multipart(form).send().unwrap();
                let retry = response.headers().get("retry-after").is_some();
                (response.status().as_u16(), retry, std::time::Instant::now())
            })
        })
        .collect();
    let answers: Vec<(u16, bool, std::time::Instant)> =
        posts.into_iter().map(|t| t.join().unwrap()).collect();
    let last = answers.iter().map(|a| a.2).max().unwrap();
    // The vectorizing of the pictures whose requests timed out stops soon; it would go on for
    // 3.5 s more (5.5 s of work on an idle machine) without the cancellation.
    let stopped = loop {
        if metric(&server, "hp_rasters_in_progress") == 0.0 {
            break last.elapsed();
        }
        assert!(last.elapsed() < Duration::from_secs(10), "the vectorizing never stopped");
        std::thread::sleep(Duration::from_millis(50));
    };
    let statuses: Vec<(u16, bool)> = answers.iter().map(|a| (a.0, a.1)).collect();
    println!(
        "20 noise pictures: {statuses:?}; vectorizing stopped {stopped:?} after the last answer"
    );
    assert!(stopped < Duration::from_millis(2500), "vectorizing went on {stopped:?}");
    assert!(statuses.iter().all(|&(s, _)| s == 408 || s == 429), "{statuses:?}");
    assert!(statuses.iter().any(|&(s, _)| s == 429), "{statuses:?}");
    assert!(statuses.iter().filter(|a| a.0 == 429).all(|&(_, retry)| retry), "{statuses:?}");
    assert_eq!(metric(&server, "hp_raster_reserved_bytes"), 0.0, "the budget is given back");
    // One 6000² picture of noise reserves 546 MiB of the 768 MiB budget: at most one ran at a
    // time, beside twenty 4.5 MB bodies.
    let peak = server.peak_rss_mib();
    assert!(peak < 900.0, "peak RSS {peak:.0} MiB");
    server.assert_healthy("twenty pictures of noise");
    // A picture whose bound alone is over the budget is refused from its header at once.
    let small = temp_dir("raster-share-small");
    let small = Server::start(small.path(), &["--raster-memory-bytes", "100000000"]);
    let form = reqwest::blocking::multipart::Form::new()
        .text("mesh_id", upload(&small, inputs.obj.clone()))
        .text("camera", inputs.camera.clone())
        .part("sketch", part(noise, "noise.png"));
    let response = client().post(small.url("/v1/training-jobs")).multipart(form).send().unwrap();
    let detail = assert_problem(response, 413, "a picture over the raster budget");
    assert!(detail.contains("6000x6000") && detail.contains("max_raster_work_bytes"), "{detail}");
}

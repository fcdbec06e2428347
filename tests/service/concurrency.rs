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
        client().delete(server.url(&format!("/v1/training-jobs/{long_id}"))).send().unwrap();
    assert_eq!(cancel.status(), 202);
    let cancelled = wait_job(&server, &long_id, Duration::from_secs(30), finished);
    assert_eq!(cancelled["status"], "cancelled", "{cancelled}");
    assert!(cancelled["model_id"].is_null());

    // A queued job is cancelled at once.
    let a = json(post_job(&server, &inputs, Some(&mesh_id), LONG_CONFIG));
    let b = json(post_job(&server, &inputs, Some(&mesh_id), LONG_CONFIG));
    let b_id = b["id"].as_str().unwrap();
    let cancel_b =
        client().delete(server.url(&format!("/v1/training-jobs/{b_id}"))).send().unwrap();
    assert_eq!(cancel_b.status(), 200, "b waits behind a");
    assert_eq!(json(cancel_b)["status"], "cancelled");
    let a_id = a["id"].as_str().unwrap();
    wait_job(&server, a_id, Duration::from_secs(120), |j| j["status"] == "running");
    assert_eq!(
        client().delete(server.url(&format!("/v1/training-jobs/{a_id}"))).send().unwrap().status(),
        202
    );
    wait_job(&server, a_id, Duration::from_secs(30), finished);
    assert_eq!(
        get_json(&server, "/v1/models")["items"].as_array().unwrap().len(),
        1,
        "cancelled jobs leave no model"
    );
}

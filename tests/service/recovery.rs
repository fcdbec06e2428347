//! Persistence and recovery: SIGTERM puts the running job back to the queue without
//! counting the attempt; kill -9 mid-training leaves a job running under a lease nobody
//! renews, which the next start on the machine takes over at once (its process is gone: no
//! need to wait for the lease to expire; attempts incremented) and completes; after
//! `--max-attempts` crashes it fails with a reason. The database stays intact throughout.

use std::time::{Duration, Instant};

use crate::common::*;

fn running_with_progress(job: &serde_json::Value) -> bool {
    job["status"] == "running" && job["progress"].as_f64().is_some_and(|p| p > 0.0)
}

#[test]
fn jobs_survive_shutdowns_and_crashes() {
    let dir = temp_dir("recovery");
    let inputs = spot_inputs();
    let server = Server::start(dir.path(), &[]);
    let job = json(post_job(&server, &inputs, None, LONG_CONFIG));
    let id = job["id"].as_str().unwrap().to_string();
    let mesh_id = job["mesh_id"].as_str().unwrap().to_string();
    let running = wait_job(&server, &id, Duration::from_secs(120), running_with_progress);
    assert_eq!(running["attempts"], 1);
    assert!(
        running["stage"] == "initial" && running["loss"].is_number(),
        "progress is visible while it runs: {running}"
    );

    // Graceful shutdown: the job goes back to the queue, this start not counted.
    let status = server.terminate();
    assert!(status.success(), "SIGTERM exits cleanly: {status}");
    assert_eq!(
        inspect_database(dir.path(), &id),
        ("ok".to_string(), "queued".to_string(), 0),
        "back in the queue, the start not counted"
    );
    let server = Server::start(dir.path(), &[]);
    let running = wait_job(&server, &id, Duration::from_secs(120), running_with_progress);
    assert_eq!(running["attempts"], 1, "a graceful shutdown does not use up an attempt: {running}");

    // Crash: kill -9 while it trains. The next start takes it over at once, well within the
    // default lease of 30 s, and it completes.
    server.kill();
    assert_eq!(
        inspect_database(dir.path(), &id),
        ("ok".to_string(), "running".to_string(), 1),
        "the crash left the job running; the database is intact"
    );
    let server = Server::start(dir.path(), &[]);
    let restarted = Instant::now();
    let retried = wait_job(&server, &id, Duration::from_secs(60), |job| job["attempts"] == 2);
    assert!(restarted.elapsed() < Duration::from_secs(10), "taken over only after the lease");
    assert!(server.log().contains("replica that died on this machine"), "{}", server.log());
    let done = wait_job(&server, &id, Duration::from_secs(240), finished);
    assert_eq!(done["status"], "succeeded", "{done}\n{}\n{retried}", server.log());
    assert_eq!(done["attempts"], 2, "the crashed start counts: {done}");
    let history = get_json(&server, &format!("/v1/training-jobs/{id}/attempts"));
    let outcomes: Vec<_> =
        history["items"].as_array().unwrap().iter().map(|a| &a["outcome"]).collect();
    assert_eq!(outcomes, ["requeued", "lease_expired", "succeeded"], "{history}");
    let model_id = done["model_id"].as_str().unwrap();
    let model = get_json(&server, &format!("/v1/models/{model_id}"));
    assert!(model["metrics"]["training_view"]["alignment_ratio"].is_number());
    let render = client()
        .get(server.url(&format!("/v1/models/{model_id}/render?azimuth_deg=20")))
        .send()
        .unwrap();
    assert_eq!(render.status(), 200);
    // Nothing lost, nothing duplicated.
    let jobs = get_json(&server, "/v1/training-jobs");
    assert_eq!(jobs["items"].as_array().unwrap().len(), 1);
    assert_eq!(get_json(&server, "/v1/models")["items"].as_array().unwrap().len(), 1);
    assert_eq!(get_json(&server, &format!("/v1/meshes/{mesh_id}"))["id"], mesh_id.as_str());

    // Bounded attempts: a job whose starts all crash fails with a reason.
    let job = json(post_job(&server, &inputs, Some(&mesh_id), LONG_CONFIG));
    let id = job["id"].as_str().unwrap().to_string();
    wait_job(&server, &id, Duration::from_secs(120), running_with_progress);
    server.kill();
    let server = Server::start(dir.path(), &["--max-attempts", "1"]);
    let failed = wait_job(&server, &id, Duration::from_secs(10), finished);
    assert_eq!(failed["status"], "failed", "{failed}");
    assert!(failed["error"].as_str().unwrap().contains("interrupted"), "{failed}");
    assert_eq!(
        get_json(&server, "/v1/models")["items"].as_array().unwrap().len(),
        1,
        "no half-written model"
    );
    assert_eq!(get_json(&server, "/readyz")["status"], "ready");
}

/// Polls `/readyz` until its status is `want` (or `within` passes); the last status and body.
fn readiness(server: &Server, want: u16, within: Duration) -> (u16, String) {
    let started = Instant::now();
    loop {
        let (status, body) = match client().get(server.url("/readyz")).send() {
            Ok(r) => (r.status().as_u16(), r.text().unwrap_or_default()),
            Err(e) => (0, e.to_string()),
        };
        if status == want || started.elapsed() > within {
            return (status, body);
        }
        std::thread::sleep(Duration::from_millis(200));
    }
}

/// Fills the filesystem under `dir` (as the server sees it) with one file; returns its path.
fn fill(server: &Server, dir: &std::path::Path) -> std::path::PathBuf {
    use std::io::Write;
    let filler = server.own_path(&dir.join("filler"));
    let mut file = std::fs::File::create(&filler).unwrap();
    let chunk = vec![0u8; 1 << 20];
    // Bounded: the tmpfs is 48 MiB.
    for _ in 0..1024 {
        if file.write_all(&chunk).and_then(|()| file.flush()).is_err() {
            return filler;
        }
    }
    panic!("the small disk never filled");
}

#[test]
fn a_full_disk_answers_507_and_the_queue_heals_once_space_is_back() {
    let dir = temp_dir("disk-full");
    let data = dir.path().join("data");
    let url = format!("sqlite://{}/hp.db", data.display());
    let server = Server::start_on_small_disk(&data, &["--database", &url], 48);
    let inputs = spot_inputs();
    let job = json(post_job(&server, &inputs, None, QUICK_CONFIG));
    let first = job["id"].as_str().unwrap().to_string();
    let done = wait_job(&server, &first, Duration::from_secs(120), finished);
    assert_eq!(done["status"], "succeeded", "before the disk fills: {done}");

    let filler = fill(&server, &data);
    // An upload the database has no room for: 507, nothing stored.
    let bunny = mesh_bytes("stanford-bunny");
    let form = reqwest::blocking::multipart::Form::new().part("mesh", part(bunny, "bunny.obj"));
    let response = client().post(server.url("/v1/meshes")).multipart(form).send().unwrap();
    let detail = assert_problem(response, 507, "storage is full");
    assert!(detail.contains("retry"), "{detail}");
    // Room for a job in the database (a stored mesh, the sketch), not for the mesh the worker
    // writes into its run directory: the job waits in the queue, and the server is not ready.
    let full = std::fs::metadata(&filler).unwrap().len();
    std::fs::OpenOptions::new()
        .write(true)
        .open(&filler)
        .unwrap()
        .set_len(full - (256 << 10))
        .unwrap();
    let mesh_id = done["mesh_id"].as_str().unwrap();
    let id = json(post_job(&server, &inputs, Some(mesh_id), QUICK_CONFIG))["id"]
        .as_str()
        .unwrap()
        .to_string();
    let (ready, body) = readiness(&server, 503, Duration::from_secs(20));
    assert_eq!(ready, 503, "/readyz while the worker cannot take jobs: {body}\n{}", server.log());
    assert!(body.contains("training workers"), "{body}");
    let job = get_json(&server, &format!("/v1/training-jobs/{id}"));
    assert_eq!(job["status"], "queued", "{job}");

    // Space is back: ready again, and the queued job trains.
    std::fs::remove_file(&filler).unwrap();
    let (ready, body) = readiness(&server, 200, Duration::from_secs(30));
    assert_eq!(ready, 200, "/readyz once space is back: {body}\n{}", server.log());
    let healed = wait_job(&server, &id, Duration::from_secs(120), finished);
    // Every connection the failed writes used works again (SQLite rolled their transactions
    // back by itself; the driver still counted them open, so each later BEGIN on them failed).
    for k in 0..24 {
        let form = reqwest::blocking::multipart::Form::new()
            .part("mesh", part(mesh_bytes("suzanne"), "suzanne.obj"));
        let response = client().post(server.url("/v1/meshes")).multipart(form).send().unwrap();
        let status = response.status().as_u16();
        assert!(
            status == 201 || status == 200,
            "upload {k} after the disk was full: {status} {}",
            response.text().unwrap_or_default()
        );
    }
    assert_eq!(healed["status"], "succeeded", "{healed}\n{}", server.log());
    assert!(!server.log().contains("non-zero transaction depth"), "{}", server.log());
}

/// Found by the soak (issue 27): a job that trained while the disk filled failed for good
/// ("worker process exited with code 2 … No space left on device") though nothing was wrong
/// with it. Its run now goes back to the queue (outcome `storage_full`, the start counted)
/// and trains again once space is back.
#[test]
fn a_job_that_finds_the_disk_full_for_its_model_runs_again() {
    let dir = temp_dir("disk-full-output");
    let data = dir.path().join("data");
    let url = format!("sqlite://{}/hp.db", data.display());
    let server = Server::start_on_small_disk(&data, &["--database", &url], 48);
    let id = json(post_job(&server, &spot_inputs(), None, LONG_CONFIG))["id"]
        .as_str()
        .unwrap()
        .to_string();
    wait_job(&server, &id, Duration::from_secs(120), running_with_progress);
    let filler = fill(&server, &data);
    // The run ends with no room for its model, and the job is back in the queue.
    let attempts = wait_for_attempts(&server, &id, 1, Duration::from_secs(120));
    let outcome = attempts[0]["outcome"].as_str().unwrap_or_default().to_string();
    assert_eq!(outcome, "storage_full", "{attempts:?}\n{}", server.log());
    let job = get_json(&server, &format!("/v1/training-jobs/{id}"));
    assert_ne!(job["status"], "failed", "{job}");
    std::fs::remove_file(&filler).unwrap();
    let done = wait_job(&server, &id, Duration::from_secs(180), finished);
    assert_eq!(done["status"], "succeeded", "{done}\n{}", server.log());
    assert_eq!(done["attempts"], 2, "{done}");
}

/// The job's ended attempts, once at least `count` have ended.
fn wait_for_attempts(
    server: &Server,
    id: &str,
    count: usize,
    within: Duration,
) -> Vec<serde_json::Value> {
    let since = Instant::now();
    loop {
        let attempts = get_json(server, &format!("/v1/training-jobs/{id}/attempts"));
        let ended: Vec<serde_json::Value> = attempts["items"]
            .as_array()
            .map(|items| items.iter().filter(|a| !a["ended_at"].is_null()).cloned().collect())
            .unwrap_or_default();
        if ended.len() >= count {
            return ended;
        }
        assert!(since.elapsed() < within, "no {count} ended attempts: {attempts}");
        std::thread::sleep(Duration::from_millis(200));
    }
}

/// The pid of the worker process the server's log says started for `job`'s `start`-th run.
fn worker_pid(server: &Server, job: &str, run: usize) -> Option<u32> {
    let log = server.log();
    let started: Vec<&str> =
        log.lines().filter(|l| l.contains("worker process started") && l.contains(job)).collect();
    let line = started.get(run - 1)?;
    line.split("pid=").nth(1)?.split_whitespace().next()?.parse().ok()
}

#[test]
fn a_stopped_worker_process_loses_its_job_and_the_job_runs_again() {
    let dir = temp_dir("silent-worker");
    let args = ["--worker-silence-secs", "3", "--max-attempts", "2"];
    let server = Server::start(dir.path(), &args);
    let job = json(post_job(&server, &spot_inputs(), None, LONG_CONFIG));
    let id = job["id"].as_str().unwrap().to_string();
    for run in 1..=2 {
        wait_job(&server, &id, Duration::from_secs(120), |job| {
            running_with_progress(job) && job["attempts"] == run
        });
        let pid = worker_pid(&server, &id, run as usize).expect("the log names the worker's pid");
        let stop = std::process::Command::new("kill").args(["-STOP", &pid.to_string()]).status();
        assert!(stop.unwrap().success());
        let since = Instant::now();
        // Killed after 3 s of silence and back in the queue (the first time), not held for
        // the job's time limit (an hour).
        let next = wait_job(&server, &id, Duration::from_secs(30), |job| {
            job["status"] != "running" || job["attempts"].as_i64() > Some(run)
        });
        assert!(since.elapsed() < Duration::from_secs(15), "{next}");
        assert!(
            !std::path::Path::new(&format!("/proc/{pid}")).exists(),
            "the stopped process is gone"
        );
    }
    let done = wait_job(&server, &id, Duration::from_secs(30), finished);
    assert_eq!(done["status"], "failed", "two silent runs use up two attempts: {done}");
    let error = done["error"].as_str().unwrap_or_default();
    assert!(error.contains("no progress for 3 s") && error.contains("2 times"), "{error}");
    let history = get_json(&server, &format!("/v1/training-jobs/{id}/attempts"));
    let outcomes: Vec<_> =
        history["items"].as_array().unwrap().iter().map(|a| &a["outcome"]).collect();
    assert_eq!(outcomes, ["silent", "silent"], "{history}");
    server.assert_healthy("two stopped worker processes");
}

//! Scale-out on a real PostgreSQL server (issue 15). One API replica and two worker
//! replicas, three processes on one database, on loopback. Twelve quick jobs; one worker is
//! killed with SIGKILL in the middle of a job: every job still succeeds, none is lost, no
//! two replicas ever run a job at once (its attempt history), and the killed replica's job
//! is taken over by the other once its lease expires. A second API replica then serves the
//! same renders with the same ETags; a DELETE sent to it stops a job another replica trains,
//! and its event stream follows that job from there. A worker paused past its lease loses
//! the job and keeps nothing of its run; what one replica deletes, the others stop serving
//! from their caches; and the roles work on one SQLite file too.
//!
//! The server is `scripts/postgres.sh`'s throw-away cluster (`HP_TEST_POSTGRES_URL` when
//! set, else one this test starts; PostgreSQL is installed when missing — the test fails,
//! never skips, when it cannot be).

use std::io::{BufRead, BufReader};
use std::time::{Duration, Instant};

use crate::common::postgres::{PostgresCluster, admin_url};
use crate::common::*;
use serde_json::Value;

/// Short, so the takeover is quick to see; renewals come every second.
const LEASE_SECS: u64 = 4;

fn attempts(server: &Server, job: &str) -> Vec<Value> {
    get_json(server, &format!("/v1/training-jobs/{job}/attempts"))["items"]
        .as_array()
        .cloned()
        .unwrap_or_default()
}

#[test]
fn replicas_share_the_queue_survive_a_killed_worker_and_render_alike() {
    let (admin, _cluster) = admin_url();
    let database = fresh_database(&admin, "hp_scale_out");
    let lease = LEASE_SECS.to_string();
    let dirs: Vec<_> = (0..4).map(|k| temp_dir(&format!("scale-out-{k}"))).collect();
    let replica = |k: usize, role: &str| {
        Server::start(
            dirs[k].path(),
            &[
                "--database",
                &database,
                "--role",
                role,
                "--job-lease-secs",
                &lease,
                "--torch-threads",
                "1",
            ],
        )
    };
    let api = replica(0, "api");
    let worker_a = replica(1, "worker");
    let worker_b = replica(2, "worker");
    let (pid_a, pid_b) = (worker_a.child.id(), worker_b.child.id());
    let http = client();

    // A worker replica serves probes and metrics, not the API.
    assert_eq!(http.get(worker_a.url("/healthz")).send().unwrap().status(), 200);
    assert_eq!(http.get(worker_a.url("/readyz")).send().unwrap().status(), 200);
    assert_eq!(http.get(worker_a.url("/metrics")).send().unwrap().status(), 200);
    assert_problem(http.get(worker_a.url("/v1/models")).send().unwrap(), 404, "worker: /v1");

    // Twelve quick jobs through the API replica (the mesh uploaded once).
    let inputs = spot_inputs();
    let first = json(post_job(&api, &inputs, None, QUICK_CONFIG));
    let mesh_id = first["mesh_id"].as_str().unwrap().to_string();
    let mut jobs = vec![first["id"].as_str().unwrap().to_string()];
    for _ in 1..12 {
        let job = json(post_job(&api, &inputs, Some(&mesh_id), QUICK_CONFIG));
        jobs.push(job["id"].as_str().unwrap().to_string());
    }

    // Kill worker A in the middle of a job (past its first progress), once it has finished
    // one: both workers take from the queue.
    let started = Instant::now();
    let marker_a = format!(":{pid_a}:");
    let finished_by_a = |jobs: &[String]| {
        jobs.iter().any(|id| {
            let history = attempts(&api, id);
            history.last().is_some_and(|last| {
                last["outcome"] == "succeeded"
                    && last["replica"].as_str().is_some_and(|r| r.contains(&marker_a))
            })
        })
    };
    while !finished_by_a(&jobs) {
        assert!(started.elapsed() < Duration::from_secs(120), "worker A finished no job");
        std::thread::sleep(Duration::from_millis(50));
    }
    let victim = loop {
        assert!(started.elapsed() < Duration::from_secs(120), "worker A ran no second job");
        let running = get_json(&api, "/v1/training-jobs?status=running&limit=100");
        let held_by_a = running["items"].as_array().unwrap().iter().find_map(|job| {
            let id = job["id"].as_str()?;
            let open = attempts(&api, id).into_iter().last()?;
            let mine = open["replica"].as_str()?.contains(&marker_a) && open["ended_at"].is_null();
            (mine && job["progress"].as_f64()? > 0.0).then(|| id.to_string())
        });
        if let Some(id) = held_by_a {
            break id;
        }
        std::thread::sleep(Duration::from_millis(50));
    };
    worker_a.kill();
    let killed = Instant::now();

    // Worker B takes the job over once A's lease expires (A renewed it within the last
    // second), and not before.
    let takeover = loop {
        let history = attempts(&api, &victim);
        if history.len() >= 2 {
            break killed.elapsed();
        }
        assert!(
            killed.elapsed() < Duration::from_secs(LEASE_SECS + 30),
            "nobody took job {victim} over: {history:?}\nB's log:\n{}",
            worker_b.log()
        );
        std::thread::sleep(Duration::from_millis(50));
    };
    println!("takeover after kill -9: {:.2} s (lease {LEASE_SECS} s)", takeover.as_secs_f64());
    assert!(
        takeover >= Duration::from_secs(LEASE_SECS - 1),
        "taken over after {takeover:?}, before the lease of {LEASE_SECS} s could expire"
    );
    assert!(
        takeover <= Duration::from_secs(LEASE_SECS + 4),
        "taken over only after {takeover:?} (lease {LEASE_SECS} s)"
    );

    // Every job ends, succeeded; none trained by two replicas at once.
    for id in &jobs {
        let job = wait_job(&api, id, Duration::from_secs(300), finished);
        assert_eq!(job["status"], "succeeded", "{job}");
        let history = attempts(&api, id);
        assert_eq!(job["attempts"].as_u64(), Some(history.len() as u64), "{id}: {history:?}");
        for (k, attempt) in history.iter().enumerate() {
            assert_eq!(attempt["attempt"].as_u64(), Some(k as u64 + 1), "{history:?}");
            assert!(!attempt["ended_at"].is_null(), "{id}: an attempt left open: {history:?}");
            let replica = attempt["replica"].as_str().unwrap();
            assert!(
                replica.contains(&marker_a) || replica.contains(&format!(":{pid_b}:")),
                "{id}: attempt by an unknown replica {replica}"
            );
        }
        for pair in history.windows(2) {
            // RFC 3339 UTC text with milliseconds: ordered as time is.
            let (ended, next) = (pair[0]["ended_at"].as_str(), pair[1]["started_at"].as_str());
            assert!(ended <= next, "{id}: attempts overlap: {history:?}");
            assert_eq!(pair[0]["outcome"], "lease_expired", "{id}: {history:?}");
        }
        assert_eq!(history.last().unwrap()["outcome"], "succeeded", "{id}: {history:?}");
    }
    let history = attempts(&api, &victim);
    assert_eq!(history.len(), 2, "{history:?}");
    assert!(history[0]["replica"].as_str().unwrap().contains(&marker_a), "{history:?}");
    assert!(history[1]["replica"].as_str().unwrap().contains(&format!(":{pid_b}:")));
    let trained_by = |pid: u32| {
        jobs.iter()
            .filter(|id| {
                let last = attempts(&api, id).pop().unwrap();
                last["replica"].as_str().unwrap().contains(&format!(":{pid}:"))
            })
            .count()
    };
    let (by_a, by_b) = (trained_by(pid_a), trained_by(pid_b));
    println!("jobs finished by worker A (killed): {by_a}, by worker B: {by_b}");
    assert_eq!(by_a + by_b, 12);
    assert!(by_a >= 1 && by_b >= 1, "both workers finished jobs");

    // A second API replica renders the same models alike: same bytes, same ETag, and the
    // first replica's ETag is a match there.
    let api_2 = replica(3, "api");
    let models: Vec<String> = jobs
        .iter()
        .take(3)
        .map(|id| get_json(&api, &format!("/v1/training-jobs/{id}"))["model_id"].to_string())
        .map(|id| id.trim_matches('"').to_string())
        .collect();
    for model in &models {
        let path = format!("/v1/models/{model}/render?azimuth_deg=20&elevation_deg=10");
        let one = http.get(api.url(&path)).send().unwrap();
        assert_eq!(one.status(), 200);
        let etag = one.headers()["etag"].to_str().unwrap().to_string();
        let one = one.bytes().unwrap();
        let two = http.get(api_2.url(&path)).send().unwrap();
        assert_eq!(two.headers()["etag"].to_str().unwrap(), etag, "{model}");
        assert_eq!(two.bytes().unwrap(), one, "{model}: the replicas drew differently");
        let cached = http.get(api_2.url(&path)).header("if-none-match", &etag).send().unwrap();
        assert_eq!(cached.status(), 304, "{model}");
    }

    // A long job trained by worker B: its events stream from the second API replica, and a
    // DELETE sent there stops it.
    let long = json(post_job(&api, &inputs, Some(&mesh_id), LONG_CONFIG));
    let long_id = long["id"].as_str().unwrap().to_string();
    wait_job(&api_2, &long_id, Duration::from_secs(60), |job| {
        job["status"] == "running" && job["progress"].as_f64().unwrap_or(0.0) > 0.0
    });
    let events =
        http.get(api_2.url(&format!("/v1/training-jobs/{long_id}/events"))).send().unwrap();
    assert_eq!(events.status(), 200);
    let mut lines = BufReader::new(events).lines();
    let mut progress_events = 0;
    while progress_events < 2 {
        let line = lines.next().expect("the stream stays open while the job runs").unwrap();
        if line == "event: progress" {
            progress_events += 1;
        }
    }
    drop(lines);
    let asked = Instant::now();
    let cancel =
        http.post(api_2.url(&format!("/v1/training-jobs/{long_id}/cancel"))).send().unwrap();
    assert_eq!(cancel.status(), 202);
    let cancelled = wait_job(&api, &long_id, Duration::from_secs(20), finished);
    assert_eq!(cancelled["status"], "cancelled", "{cancelled}");
    println!("cancelled across replicas in {:.2} s", asked.elapsed().as_secs_f64());
    let history = attempts(&api, &long_id);
    assert_eq!(history.last().unwrap()["outcome"], "cancelled", "{history:?}");
    assert!(history.last().unwrap()["replica"].as_str().unwrap().contains(&format!(":{pid_b}:")));

    // What one replica deletes, another no longer serves from its caches.
    let contours = |server: &Server| {
        let camera: Value = serde_json::from_str(&inputs.camera).unwrap();
        let body = serde_json::json!({"mesh_id": mesh_id, "camera": camera});
        http.post(server.url("/v1/contours")).json(&body).send().unwrap().status()
    };
    assert_eq!(contours(&api_2), 200, "the mesh is now in the second replica's cache");
    let render_path = format!("/v1/models/{}/render?azimuth_deg=20", models[0]);
    assert_eq!(http.get(api_2.url(&render_path)).send().unwrap().status(), 200);
    let deleted = http.delete(api.url(&format!("/v1/models/{}", models[0]))).send().unwrap();
    assert_eq!(deleted.status(), 204);
    assert_problem(http.get(api_2.url(&render_path)).send().unwrap(), 404, "deleted model");
    let deleted = http.delete(api.url(&format!("/v1/meshes/{mesh_id}"))).send().unwrap();
    assert_eq!(deleted.status(), 204);
    assert_eq!(contours(&api_2), 404, "a mesh deleted on another replica");

    for server in [api, api_2, worker_b] {
        server.assert_healthy("the scale-out run");
        assert!(server.terminate().success());
    }
}

/// A worker that stops renewing while alive (here: SIGSTOP, as a long pause or a network
/// partition would) loses its job to another once the lease expires; when it resumes, its
/// next renewal finds the lease lost, it stops the run and keeps nothing of it.
#[test]
fn a_worker_that_lost_its_lease_stops_and_keeps_nothing() {
    let (admin, _cluster) = admin_url();
    let database = fresh_database(&admin, "hp_lease_lost");
    let dirs: Vec<_> = (0..3).map(|k| temp_dir(&format!("lease-lost-{k}"))).collect();
    let replica = |k: usize, role: &str| {
        let args = ["--database", &database, "--role", role, "--job-lease-secs", "3"];
        Server::start(dirs[k].path(), &args)
    };
    let api = replica(0, "api");
    let paused = replica(1, "worker");
    let inputs = spot_inputs();
    let job = json(post_job(&api, &inputs, None, LONG_CONFIG));
    let id = job["id"].as_str().unwrap().to_string();
    wait_job(&api, &id, Duration::from_secs(120), |job| {
        job["status"] == "running" && job["progress"].as_f64().unwrap_or(0.0) > 0.0
    });
    // Only the paused worker's process stops: its training process (a process group of its
    // own) keeps computing, as it would through a partition.
    let signal = |name: &str| {
        let pid = paused.child.id().to_string();
        assert!(std::process::Command::new("kill").args([name, &pid]).status().unwrap().success());
    };
    signal("-STOP");
    let other = replica(2, "worker");
    let other_marker = format!(":{}:", other.child.id());
    let taken = Instant::now();
    loop {
        let history = attempts(&api, &id);
        if history.len() == 2 {
            assert_eq!(history[0]["outcome"], "lease_expired", "{history:?}");
            assert!(history[1]["replica"].as_str().unwrap().contains(&other_marker));
            break;
        }
        assert!(taken.elapsed() < Duration::from_secs(30), "not taken over: {history:?}");
        std::thread::sleep(Duration::from_millis(50));
    }
    signal("-CONT");
    let done = wait_job(&api, &id, Duration::from_secs(300), finished);
    assert_eq!(done["status"], "succeeded", "{done}");
    let history = attempts(&api, &id);
    assert_eq!(history.len(), 2, "{history:?}");
    assert_eq!(history[1]["outcome"], "succeeded", "{history:?}");
    // The paused worker noticed and dropped its run; only the other's model exists.
    let deadline = Instant::now() + Duration::from_secs(20);
    while !paused.log().contains("lost the job's lease") {
        assert!(Instant::now() < deadline, "the paused worker never noticed:\n{}", paused.log());
        std::thread::sleep(Duration::from_millis(100));
    }
    let models = get_json(&api, "/v1/models")["items"].as_array().unwrap().clone();
    assert_eq!(models.len(), 1, "{models:?}");
    assert_eq!(models[0]["id"], done["model_id"]);
    for server in [api, paused, other] {
        assert!(server.terminate().success());
    }
}

/// The roles work on SQLite too, on one machine: an API process and a worker process on one
/// database file share its queue.
#[test]
fn api_and_worker_processes_share_one_sqlite_file() {
    let dir = temp_dir("sqlite-roles");
    let database = format!("sqlite://{}", dir.path().join("shared.db").display());
    let (api_dir, worker_dir) = (dir.path().join("api"), dir.path().join("worker"));
    let api = Server::start(&api_dir, &["--database", &database, "--role", "api"]);
    let worker = Server::start(&worker_dir, &["--database", &database, "--role", "worker"]);
    let job = json(post_job(&api, &spot_inputs(), None, QUICK_CONFIG));
    let id = job["id"].as_str().unwrap();
    let done = wait_job(&api, id, Duration::from_secs(120), finished);
    assert_eq!(done["status"], "succeeded", "{done}");
    let history = attempts(&api, id);
    let replica = history[0]["replica"].as_str().unwrap();
    assert!(replica.contains(&format!(":{}:", worker.child.id())), "{history:?}");
    let model = done["model_id"].as_str().unwrap();
    let render = client().get(api.url(&format!("/v1/models/{model}/render"))).send().unwrap();
    assert_eq!(render.status(), 200);
    for server in [api, worker] {
        assert!(server.terminate().success());
    }
}

/// Issue 27: with PostgreSQL stopped, every request blocked 10 s and got a 500 ("pool timed
/// out"), cached renders included, and `/readyz` took 10 s to say 503. Now an outage is a
/// `503` with `Retry-After` within the pool's 2 s acquire timeout, what the caches hold is
/// still served (the store's last word that the model is stored stands in for a new one),
/// and the server recovers by itself when the database is back.
#[test]
fn a_database_outage_is_a_fast_503_and_the_caches_keep_serving() {
    let cluster = PostgresCluster::start();
    let url = fresh_database(&cluster.url, "hp_outage");
    let dir = temp_dir("outage");
    let server = Server::start(dir.path(), &["--database", &url]);
    let job = json(post_job(&server, &spot_inputs(), None, QUICK_CONFIG));
    let done = wait_job(&server, job["id"].as_str().unwrap(), Duration::from_secs(120), finished);
    assert_eq!(done["status"], "succeeded", "{done}");
    let render = format!("/v1/models/{}/render?azimuth_deg=15", done["model_id"].as_str().unwrap());
    let get = |path: &str| {
        let started = Instant::now();
        let response = client().get(server.url(path)).send().unwrap();
        (response, started.elapsed())
    };
    for _ in 0..2 {
        assert_eq!(get(&render).0.status(), 200, "drawn, then served from the cache");
    }

    cluster.pause();
    let (cached, took) = get(&render);
    assert_eq!(cached.status(), 200, "a cached render through the outage");
    assert!(took < Duration::from_secs(4), "served in {took:?}");
    let (listed, took) = get("/v1/models");
    assert_eq!(listed.headers().get("retry-after").map(|v| v.to_str().unwrap()), Some("5"));
    let detail = assert_problem(listed, 503, "a list during the outage");
    assert!(detail.contains("database does not answer"), "{detail}");
    assert!(took < Duration::from_secs(5), "refused in {took:?}");
    let (ready, took) = get("/readyz");
    assert_eq!(ready.status(), 503);
    assert!(took < Duration::from_secs(4), "/readyz said so in {took:?}");
    // A replica started during the outage (its machine restarted too) waits for the
    // database instead of exiting (found by the soak), and serves once it is back.
    let second_dir = temp_dir("outage-second");
    let starting = {
        let (path, url) = (second_dir.path().to_path_buf(), url.clone());
        std::thread::spawn(move || Server::start(&path, &["--database", &url, "--role", "api"]))
    };
    std::thread::sleep(Duration::from_secs(4));
    assert!(!starting.is_finished(), "the replica started during the outage waits for it");

    cluster.resume();
    let second = starting.join().unwrap();
    let listed = client().get(second.url("/v1/models")).send().unwrap();
    assert_eq!(listed.status(), 200, "the replica started during the outage serves");
    let started = Instant::now();
    while get("/readyz").0.status() != 200 {
        assert!(started.elapsed() < Duration::from_secs(30), "not ready again after the outage");
        std::thread::sleep(Duration::from_millis(250));
    }
    assert_eq!(get("/v1/models").0.status(), 200, "recovered without a restart");
    let again = json(post_job(
        &server,
        &spot_inputs(),
        Some(done["mesh_id"].as_str().unwrap()),
        QUICK_CONFIG,
    ));
    let trained =
        wait_job(&server, again["id"].as_str().unwrap(), Duration::from_secs(120), finished);
    assert_eq!(trained["status"], "succeeded", "a job after the outage: {trained}");
}

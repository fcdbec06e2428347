//! Training jobs run in worker processes, so a job cannot take the server down: a worker
//! killed by a signal, or past its memory or time limit, fails its job with the reason (not
//! retried) while the server keeps serving; SIGTERM stops a running job within seconds and
//! re-queues it; a worker never outlives its server (kill -9). Ended jobs can be deleted,
//! and the retention sweep deletes old ones (their models stay).

use std::path::Path;
use std::process::Command;
use std::time::{Duration, Instant};

use crate::common::*;

fn running_with_progress(job: &serde_json::Value) -> bool {
    job["status"] == "running" && job["progress"].as_f64().is_some_and(|p| p > 0.0)
}

/// The server's worker processes: its children running `work-job`, from /proc.
fn worker_pids(server: &Server) -> Vec<u32> {
    let parent = server.child.id();
    let mut pids = Vec::new();
    for entry in std::fs::read_dir("/proc").unwrap().flatten() {
        let Ok(pid) = entry.file_name().to_string_lossy().parse::<u32>() else { continue };
        let Ok(stat) = std::fs::read_to_string(format!("/proc/{pid}/stat")) else { continue };
        // `pid (comm) state ppid …`: comm may hold spaces, so split after its `)`.
        let ppid = stat.rsplit_once(')').and_then(|(_, rest)| rest.split_whitespace().nth(1));
        let cmdline = std::fs::read(format!("/proc/{pid}/cmdline")).unwrap_or_default();
        let is_worker = String::from_utf8_lossy(&cmdline).split('\0').any(|a| a == "work-job");
        if ppid == Some(&parent.to_string()) && is_worker {
            pids.push(pid);
        }
    }
    pids
}

/// The one worker process of a server running one job (waits for it to appear).
fn the_worker(server: &Server) -> u32 {
    let started = Instant::now();
    loop {
        let pids = worker_pids(server);
        if let [pid] = pids[..] {
            return pid;
        }
        assert!(started.elapsed() < Duration::from_secs(30), "workers: {pids:?}");
        std::thread::sleep(Duration::from_millis(50));
    }
}

/// Whether a process runs (a zombie no longer does).
fn alive(pid: u32) -> bool {
    std::fs::read_to_string(format!("/proc/{pid}/stat")).is_ok_and(|stat| {
        stat.rsplit_once(')').and_then(|(_, rest)| rest.split_whitespace().next()) != Some("Z")
    })
}

fn wait_gone(pid: u32, timeout: Duration) -> bool {
    let started = Instant::now();
    while alive(pid) {
        if started.elapsed() > timeout {
            return false;
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    true
}

fn signal(pid: u32, name: &str) {
    let status = Command::new("kill").arg(format!("-{name}")).arg(pid.to_string()).status();
    assert!(status.unwrap().success(), "kill -{name} {pid}");
}

fn job_id(job: &serde_json::Value) -> String {
    job["id"].as_str().unwrap().to_string()
}

#[test]
fn a_crashed_worker_fails_its_job_and_the_server_keeps_serving() {
    let dir = temp_dir("worker-crash");
    let inputs = spot_inputs();
    let server = Server::start(dir.path(), &[]);
    let job = json(post_job(&server, &inputs, None, LONG_CONFIG));
    let (id, mesh_id) = (job_id(&job), job["mesh_id"].as_str().unwrap().to_string());
    wait_job(&server, &id, Duration::from_secs(120), running_with_progress);
    let worker = the_worker(&server);
    // An abort, as a failed assertion in libtorch would be (a sent SIGSEGV is not: Rust's
    // stack-overflow handler takes the first one).
    signal(worker, "ABRT");
    let failed = wait_job(&server, &id, Duration::from_secs(30), finished);
    assert_eq!(failed["status"], "failed", "{failed}");
    let error = failed["error"].as_str().unwrap();
    assert!(error.contains("killed by signal 6 (SIGABRT)"), "{failed}");
    assert_eq!(failed["attempts"], 1, "{failed}");

    // The server still serves, and its next job trains.
    assert_eq!(get_json(&server, "/readyz")["status"], "ready");
    let next = json(post_job(&server, &inputs, Some(&mesh_id), QUICK_CONFIG));
    let done = wait_job(&server, &job_id(&next), Duration::from_secs(180), finished);
    assert_eq!(done["status"], "succeeded", "{done}");

    // A crashed worker's job is not retried, not even by a restart.
    let status = server.terminate();
    assert!(status.success(), "{status}");
    let server = Server::start(dir.path(), &[]);
    let again = get_json(&server, &format!("/v1/training-jobs/{id}"));
    assert_eq!((&again["status"], &again["attempts"]), (&failed["status"], &failed["attempts"]));
    assert_eq!(again["error"], failed["error"]);
}

#[test]
fn a_worker_past_its_memory_or_time_limit_fails_its_job() {
    let inputs = spot_inputs();
    // libtorch alone keeps more than 100 MiB resident once training starts (164 MiB measured).
    let dir = temp_dir("memory-limit");
    let server = Server::start(dir.path(), &["--job-memory-limit-mb", "100"]);
    let job = json(post_job(&server, &inputs, None, QUICK_CONFIG));
    let failed = wait_job(&server, &job_id(&job), Duration::from_secs(120), finished);
    assert_eq!(failed["status"], "failed", "{failed}");
    assert!(
        failed["error"]
            .as_str()
            .unwrap()
            .starts_with("worker process exceeded its memory limit of 100 MiB"),
        "{failed}"
    );
    assert_eq!(failed["attempts"], 1, "{failed}");
    assert_eq!(get_json(&server, "/readyz")["status"], "ready");
    drop(server);

    let dir = temp_dir("time-limit");
    let server = Server::start(dir.path(), &["--job-time-limit-secs", "2"]);
    let job = json(post_job(&server, &inputs, None, LONG_CONFIG));
    let failed = wait_job(&server, &job_id(&job), Duration::from_secs(60), finished);
    assert_eq!(failed["status"], "failed", "{failed}");
    assert_eq!(failed["error"], "worker process exceeded its time limit of 2 s", "{failed}");
    assert!(failed["training_seconds"].as_f64().is_some_and(|s| (2.0..10.0).contains(&s)));
    assert_eq!(get_json(&server, "/readyz")["status"], "ready");
}

/// SIGTERM: how long the server took to exit (cleanly), and its log's lines that say what
/// the shutdown stopped.
fn terminate_timed(server: Server) -> (Duration, Vec<String>) {
    let log = server.data_dir.join("server.log");
    let started = Instant::now();
    let status = server.terminate();
    let took = started.elapsed();
    assert!(status.success(), "{status}");
    let log = std::fs::read_to_string(log).unwrap();
    let lines = log.lines().filter(|l| l.contains("shutting down") || l.contains("re-queued"));
    (took, lines.map(String::from).collect())
}

/// A plain TCP connection to the server, and the `Host` to send on it.
fn connect(server: &Server) -> (std::net::TcpStream, String) {
    let host = server.base.trim_start_matches("http://").to_string();
    (std::net::TcpStream::connect(&host).unwrap(), host)
}

/// SIGTERM's time with the event stream of a running job open: the stream ends with a
/// `timeout` event, the job's worker process stops (killed half a second after it is asked,
/// at a shutdown), and the log names the job it puts back. The bound is 3 s, well over the
/// the book's "under a second" (0.2–0.3 s measured): it failed at the old 5 s shutdown grace.
#[test]
fn sigterm_with_a_running_job_and_its_event_stream_exits_promptly_saying_what_it_stopped() {
    use std::io::{BufRead, BufReader, Write};
    let dir = temp_dir("shutdown-running");
    let inputs = spot_inputs();
    let server = Server::start(dir.path(), &[]);
    let id = job_id(&json(post_job(&server, &inputs, None, LONG_CONFIG)));
    wait_job(&server, &id, Duration::from_secs(120), running_with_progress);
    let worker = the_worker(&server);
    let (mut stream, host) = connect(&server);
    write!(stream, "GET /v1/training-jobs/{id}/events HTTP/1.1\r\nHost: {host}\r\n\r\n").unwrap();
    stream.set_read_timeout(Some(Duration::from_secs(30))).unwrap();
    let mut events = BufReader::new(stream.try_clone().unwrap());
    let mut line = String::new();
    while !line.starts_with("event: progress") {
        line.clear();
        assert!(events.read_line(&mut line).unwrap() > 0, "the stream ended before its progress");
    }
    let data_dir = server.data_dir.clone();
    let (took, lines) = terminate_timed(server);
    assert!(took < Duration::from_secs(3), "SIGTERM took {took:?} with a job and a stream");
    assert!(!alive(worker), "the worker stopped with the server");
    let rest: Vec<String> = events.lines().map_while(Result::ok).collect();
    assert!(rest.iter().any(|l| l == "event: timeout"), "the stream says it ended: {rest:?}");
    assert!(lines.iter().any(|l| l.contains(&format!("training job {id} stopping"))), "{lines:?}");
    assert!(
        lines
            .iter()
            .any(|l| l.contains("re-queued: the server is shutting down") && l.contains(&id)),
        "{lines:?}"
    );
    assert_eq!(inspect_database(&data_dir, &id).1, "queued", "back in the queue");
}

/// SIGTERM of a server with no job running (one has just succeeded) while clients hold
/// connections in every state: idle after a request, sending a request head, sending a
/// body. It exits within 3 s (the connection mid-head held it for the whole 5 s grace
/// before, the body for all of it still: now half a second), and its log claims no job goes
/// back to the queue.
#[test]
fn sigterm_when_idle_exits_promptly_whatever_clients_hold_and_claims_no_requeue() {
    use std::io::{Read, Write};
    let dir = temp_dir("shutdown-idle");
    let inputs = spot_inputs();
    let server = Server::start(dir.path(), &[]);
    let id = job_id(&json(post_job(&server, &inputs, None, QUICK_CONFIG)));
    let ended = wait_job(&server, &id, Duration::from_secs(120), finished);
    assert_eq!(ended["status"], "succeeded", "{ended}");
    let (mut idle, host) = connect(&server);
    write!(idle, "GET /healthz HTTP/1.1\r\nHost: {host}\r\n\r\n").unwrap();
    let mut answer = [0u8; 12];
    idle.read_exact(&mut answer).unwrap();
    assert_eq!(&answer, b"HTTP/1.1 200");
    let (mut mid_head, _) = connect(&server);
    write!(mid_head, "GET /healthz HTTP/1.1\r\nHost: {host}\r\n").unwrap();
    let (mut mid_body, _) = connect(&server);
    write!(
        mid_body,
        "POST /v1/meshes HTTP/1.1\r\nHost: {host}\r\ncontent-type: multipart/form-data; \
         boundary=B\r\ncontent-length: 100000\r\n\r\n--B\r\n"
    )
    .unwrap();
    std::thread::sleep(Duration::from_millis(300));
    let data_dir = server.data_dir.clone();
    let (took, lines) = terminate_timed(server);
    assert!(
        took < Duration::from_secs(3),
        "SIGTERM took {took:?} with clients holding connections"
    );
    assert!(lines.iter().any(|l| l.contains("no training job running")), "{lines:?}");
    assert!(
        !lines.iter().any(|l| l.contains("queue") || l.contains("re-queued")),
        "no job was running: {lines:?}"
    );
    assert_eq!(inspect_database(&data_dir, &id).1, "succeeded");
}

#[test]
fn sigterm_stops_a_running_job_within_seconds_and_workers_die_with_their_server() {
    let dir = temp_dir("worker-stop");
    let inputs = spot_inputs();
    let server = Server::start(dir.path(), &[]);
    let job = json(post_job(&server, &inputs, None, LONG_CONFIG));
    let id = job_id(&job);
    wait_job(&server, &id, Duration::from_secs(120), running_with_progress);
    let worker = the_worker(&server);
    let (took, _) = terminate_timed(server);
    // The worker is asked to stop, and killed half a second later if it has not.
    assert!(took < Duration::from_secs(3), "SIGTERM took {took:?} with a job running");
    assert!(!alive(worker), "the worker stopped with the server");
    assert_eq!(
        inspect_database(dir.path(), &id),
        ("ok".to_string(), "queued".to_string(), 0),
        "back in the queue, the start not counted"
    );

    // kill -9 of the server: its worker sees its stdin close and exits.
    let server = Server::start(dir.path(), &[]);
    wait_job(&server, &id, Duration::from_secs(120), running_with_progress);
    let worker = the_worker(&server);
    server.kill();
    assert!(wait_gone(worker, Duration::from_secs(10)), "the worker outlived its server");
    assert_eq!(
        inspect_database(dir.path(), &id),
        ("ok".to_string(), "running".to_string(), 1),
        "a server's crash leaves the job running, for the next start to re-queue"
    );
}

/// Sets a job's `finished_at` (the server stopped), as if it ended `days` ago.
fn age_job(data_dir: &Path, job_id: &str, days: u32) {
    let days = days.to_string();
    let changed = execute_sql(
        data_dir,
        "UPDATE jobs SET finished_at = strftime('%Y-%m-%dT%H:%M:%fZ', 'now', '-' || $1 || ' days') \
         WHERE id = $2",
        "UPDATE jobs SET finished_at = now() - CAST($1 AS INTEGER) * INTERVAL '1 day' WHERE id = $2",
        &[&days, job_id],
    );
    assert_eq!(changed, 1);
}

#[test]
fn ended_jobs_can_be_deleted_and_old_ones_are_swept() {
    let dir = temp_dir("job-lifecycle");
    let inputs = spot_inputs();
    let server = Server::start(dir.path(), &[]);
    let http = client();
    let ended: Vec<serde_json::Value> = (0..3)
        .map(|_| {
            let job = json(post_job(&server, &inputs, None, QUICK_CONFIG));
            wait_job(&server, &job_id(&job), Duration::from_secs(180), finished)
        })
        .collect();
    assert!(ended.iter().all(|j| j["status"] == "succeeded"), "{ended:?}");
    let [deleted, old, recent] = [0, 1, 2].map(|k| job_id(&ended[k]));

    // DELETE of an ended job removes it (204); its model stays.
    let response = http.delete(server.url(&format!("/v1/training-jobs/{deleted}"))).send().unwrap();
    assert_eq!(response.status(), 204);
    assert_problem(
        http.get(server.url(&format!("/v1/training-jobs/{deleted}"))).send().unwrap(),
        404,
        "a deleted job",
    );
    assert_problem(
        http.delete(server.url(&format!("/v1/training-jobs/{deleted}"))).send().unwrap(),
        404,
        "a deleted job, again",
    );
    let model = ended[0]["model_id"].as_str().unwrap();
    assert_eq!(get_json(&server, &format!("/v1/models/{model}"))["job_id"], deleted.as_str());

    // Retention: a job that ended 40 days ago is kept with --job-retention-days 0 …
    assert!(server.terminate().success());
    age_job(dir.path(), &old, 40);
    let server = Server::start(dir.path(), &["--job-retention-days", "0"]);
    std::thread::sleep(Duration::from_secs(1));
    assert_eq!(get_json(&server, &format!("/v1/training-jobs/{old}"))["status"], "succeeded");
    assert!(server.terminate().success());

    // … and swept at start with the default 30 days; the recent one stays, as do models.
    let server = Server::start(dir.path(), &[]);
    let started = Instant::now();
    while http.get(server.url(&format!("/v1/training-jobs/{old}"))).send().unwrap().status() != 404
    {
        assert!(started.elapsed() < Duration::from_secs(10), "the old job was not swept");
        std::thread::sleep(Duration::from_millis(100));
    }
    assert_eq!(get_json(&server, &format!("/v1/training-jobs/{recent}"))["status"], "succeeded");
    assert_eq!(get_json(&server, "/v1/models")["items"].as_array().unwrap().len(), 3);
}

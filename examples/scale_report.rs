//! Scale-out measurements on one machine (issue 15), against a throw-away PostgreSQL cluster
//! (`scripts/postgres.sh`; `HP_TEST_POSTGRES_URL` names another server instead):
//!
//! - **job throughput**, 1 vs 2 worker replicas (`--role worker --workers 1 --torch-threads
//!   1` each) behind one API replica: the wall time of `JOBS` short training jobs, from the
//!   first submission to the last end;
//! - **render throughput**, 1 vs 2 API replicas (`--render-concurrency 1 --torch-threads 1`
//!   each, so a replica is one core's worth of renders): `CLIENTS` clients spread over the
//!   replicas render views of a trained model for `SECONDS`;
//! - **lease takeover** after `kill -9` of the worker training a job, with the default lease
//!   (30 s): the time until the other worker claimed it.
//!
//! Prints a Markdown table (docs/scaling.md records it).
//!
//! `cargo build --release && cargo run --release --example scale_report [-- JOBS CLIENTS SECONDS]`

#[path = "../tests/service/common/mod.rs"]
mod service_common;

use std::time::{Duration, Instant};

use service_common::postgres::admin_url;
use service_common::*;

/// Training short enough to be dominated by what replicas share (claiming, the worker
/// process's start, storing the model), long enough to be real work (~2 s).
const SHORT_JOB: &str = r#"{"initial": {"iterations": 60}, "augmentation": {"enabled": false}}"#;

/// Replicas of one deployment: each process gets its own data directory.
struct Deployment {
    database: String,
    dirs: Vec<tempfile::TempDir>,
}

impl Deployment {
    fn new(admin: &str, name: &str) -> Deployment {
        Deployment { database: fresh_database(admin, name), dirs: Vec::new() }
    }

    fn replica(&mut self, role: &str, extra: &[&str]) -> Server {
        let dir = temp_dir(&format!("scale-{role}"));
        let mut args = vec!["--database", &self.database, "--role", role, "--torch-threads", "1"];
        args.extend_from_slice(extra);
        let server = Server::start(dir.path(), &args);
        self.dirs.push(dir);
        server
    }
}

/// Seconds from the first submission of `jobs` short jobs to the last one's end, with
/// `workers` worker replicas.
fn job_wall_time(admin: &str, workers: usize, jobs: usize, inputs: &Inputs) -> f64 {
    let mut deployment = Deployment::new(admin, &format!("hp_scale_jobs_{workers}"));
    let api = deployment.replica("api", &[]);
    let replicas: Vec<Server> =
        (0..workers).map(|_| deployment.replica("worker", &["--workers", "1"])).collect();
    // The mesh first: every job then names it (as a pipeline would).
    let warmup = json(post_job(&api, inputs, None, SHORT_JOB));
    let mesh_id = warmup["mesh_id"].as_str().unwrap().to_string();
    wait_job(&api, warmup["id"].as_str().unwrap(), Duration::from_secs(300), finished);
    let started = Instant::now();
    let ids: Vec<String> = (0..jobs)
        .map(|_| {
            let job = json(post_job(&api, inputs, Some(&mesh_id), SHORT_JOB));
            job["id"].as_str().unwrap().to_string()
        })
        .collect();
    for id in &ids {
        let job = wait_job(&api, id, Duration::from_secs(900), finished);
        assert_eq!(job["status"], "succeeded", "{job}");
    }
    let seconds = started.elapsed().as_secs_f64();
    drop(replicas);
    seconds
}

/// Renders per second of `clients` clients spread round-robin over `replicas` API replicas,
/// and the size of the model file they render (`bytea`, read once per replica).
fn render_rate(
    admin: &str,
    replicas: usize,
    clients: usize,
    seconds: f64,
    inputs: &Inputs,
) -> (f64, u64) {
    let mut deployment = Deployment::new(admin, &format!("hp_scale_renders_{replicas}"));
    let limits = ["--render-concurrency", "1"];
    let apis: Vec<Server> = (0..replicas).map(|_| deployment.replica("api", &limits)).collect();
    let worker = deployment.replica("worker", &[]);
    let job = json(post_job(&apis[0], inputs, None, SHORT_JOB));
    let job = wait_job(&apis[0], job["id"].as_str().unwrap(), Duration::from_secs(300), finished);
    let model = job["model_id"].as_str().unwrap().to_string();
    let model_bytes = get_json(&apis[0], &format!("/v1/models/{model}"))["bytes"].as_u64().unwrap();
    drop(worker);
    // Every replica loads the model and prepares the mesh once before the clock starts.
    for api in &apis {
        let warm = client().get(api.url(&format!("/v1/models/{model}/render"))).send().unwrap();
        assert_eq!(warm.status(), 200);
    }
    let bases: Vec<String> = apis.iter().map(|a| a.base.clone()).collect();
    let started = Instant::now();
    let threads: Vec<_> = (0..clients)
        .map(|c| {
            let base = bases[c % bases.len()].clone();
            let model = model.clone();
            std::thread::spawn(move || {
                let http = client();
                let mut done = 0usize;
                let mut k = 7 * c;
                while started.elapsed().as_secs_f64() < seconds {
                    let azimuth = (k % 36) as f64 * 10.0 - 180.0;
                    let url = format!("{base}/v1/models/{model}/render?azimuth_deg={azimuth}");
                    let response = http.get(url).send().unwrap();
                    assert_eq!(response.status(), 200);
                    let _ = response.bytes().unwrap();
                    done += 1;
                    k += 1;
                }
                done
            })
        })
        .collect();
    let renders: usize = threads.into_iter().map(|t| t.join().unwrap()).sum();
    (renders as f64 / started.elapsed().as_secs_f64(), model_bytes)
}

/// Seconds from `kill -9` of the worker training a job to the other worker's claim of it,
/// with the default lease.
fn takeover_seconds(admin: &str, inputs: &Inputs) -> (f64, u64) {
    let lease = human_perspective::service::defaults::JOB_LEASE.as_secs();
    let mut deployment = Deployment::new(admin, "hp_scale_takeover");
    let api = deployment.replica("api", &[]);
    let first = deployment.replica("worker", &[]);
    let job = json(post_job(&api, inputs, None, LONG_CONFIG));
    let id = job["id"].as_str().unwrap().to_string();
    wait_job(&api, &id, Duration::from_secs(120), |job| {
        job["status"] == "running" && job["progress"].as_f64().unwrap_or(0.0) > 0.0
    });
    // The second worker starts only now, so the first one holds the job.
    let second = deployment.replica("worker", &[]);
    first.kill();
    let killed = Instant::now();
    wait_job(&api, &id, Duration::from_secs(lease + 60), |job| job["attempts"] == 2);
    let seconds = killed.elapsed().as_secs_f64();
    drop(second);
    (seconds, lease)
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let arg = |k: usize, default: f64| args.get(k).and_then(|a| a.parse().ok()).unwrap_or(default);
    let (jobs, clients, seconds) = (arg(0, 12.0) as usize, arg(1, 4.0) as usize, arg(2, 15.0));
    let (admin, _cluster) = admin_url();
    let inputs = spot_inputs();

    let one_worker = job_wall_time(&admin, 1, jobs, &inputs);
    let two_workers = job_wall_time(&admin, 2, jobs, &inputs);
    let (one_api, model_bytes) = render_rate(&admin, 1, clients, seconds, &inputs);
    let (two_apis, _) = render_rate(&admin, 2, clients, seconds, &inputs);
    let (takeover, lease) = takeover_seconds(&admin, &inputs);

    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    println!("Scale-out on one machine ({cores} cores), PostgreSQL, loopback:\n");
    println!("| measure | 1 replica | 2 replicas | ratio |");
    println!("|---|---|---|---|");
    println!(
        "| {jobs} short jobs (60 iterations on spot), wall time | {one_worker:.1} s | \
         {two_workers:.1} s | {:.2}× jobs/s |",
        one_worker / two_workers
    );
    println!(
        "| renders/s, {clients} clients, spot model, `--render-concurrency 1` | {one_api:.1} | \
         {two_apis:.1} | {:.2}× |",
        two_apis / one_api
    );
    println!(
        "\nLease takeover after `kill -9` of the training worker: {takeover:.1} s (lease {lease} s)."
    );
    println!("The rendered model's file: {:.0} KiB.", model_bytes as f64 / 1024.0);
}

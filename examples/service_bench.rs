//! Load generator for the service: starts the release server on a free loopback port,
//! trains a small model of spot, then measures render throughput and p50/p99 latency with
//! several concurrent clients — idle, and while a long training job runs — and the server's
//! idle and peak RSS (VmRSS / VmHWM). The README records its output.
//!
//! `cargo build --release && cargo run --release --example service_bench [-- CLIENTS SECONDS]`

#[path = "../tests/service_common/mod.rs"]
mod service_common;

use std::time::{Duration, Instant};

use service_common::*;

/// VmRSS and VmHWM of a process, MB.
fn rss_mb(pid: u32) -> (f64, f64) {
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).unwrap_or_default();
    let field = |name: &str| {
        status
            .lines()
            .find(|l| l.starts_with(name))
            .and_then(|l| l.split_whitespace().nth(1))
            .and_then(|kb| kb.parse::<f64>().ok())
            .map_or(f64::NAN, |kb| kb / 1024.0)
    };
    (field("VmRSS:"), field("VmHWM:"))
}

struct Load {
    renders: usize,
    failures: usize,
    per_second: f64,
    p50_ms: f64,
    p99_ms: f64,
}

/// `clients` threads render views of `model_id` (36 azimuths, SVG) for `seconds`.
fn load(server: &Server, model_id: &str, clients: usize, seconds: f64) -> Load {
    let started = Instant::now();
    let threads: Vec<_> = (0..clients)
        .map(|c| {
            let (base, model_id) = (server.base.clone(), model_id.to_string());
            std::thread::spawn(move || {
                let http = client();
                let mut latencies = Vec::new();
                let mut failures = 0;
                let mut k = c * 7;
                while started.elapsed().as_secs_f64() < seconds {
                    let url = format!(
                        "{base}/v1/models/{model_id}/render?azimuth_deg={}",
                        (k % 36) as f64 * 10.0 - 180.0
                    );
                    let t = Instant::now();
                    let ok = http
                        .get(url)
                        .send()
                        .ok()
                        .filter(|r| r.status() == 200)
                        .and_then(|r| r.bytes().ok())
                        .is_some();
                    if ok {
                        latencies.push(t.elapsed().as_secs_f64() * 1e3);
                    } else {
                        failures += 1;
                    }
                    k += 1;
                }
                (latencies, failures)
            })
        })
        .collect();
    let mut latencies = Vec::new();
    let mut failures = 0;
    for t in threads {
        let (l, f) = t.join().unwrap();
        latencies.extend(l);
        failures += f;
    }
    let elapsed = started.elapsed().as_secs_f64();
    latencies.sort_by(f64::total_cmp);
    let pct = |p: f64| {
        latencies
            .get(((latencies.len() as f64 * p) as usize).min(latencies.len().saturating_sub(1)))
            .copied()
            .unwrap_or(f64::NAN)
    };
    Load {
        renders: latencies.len(),
        failures,
        per_second: latencies.len() as f64 / elapsed,
        p50_ms: pct(0.5),
        p99_ms: pct(0.99),
    }
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let clients: usize = args.get(1).and_then(|a| a.parse().ok()).unwrap_or(4);
    let seconds: f64 = args.get(2).and_then(|a| a.parse().ok()).unwrap_or(10.0);
    let dir = temp_dir("bench");
    let server = Server::start(dir.path(), &[]);
    let pid = server.child.id();
    std::thread::sleep(Duration::from_millis(500));
    let (idle_rss, _) = rss_mb(pid);

    let inputs = spot_inputs_at(1024);
    let job = json(post_job(&server, &inputs, None, QUICK_CONFIG));
    let job = wait_job(&server, job["id"].as_str().unwrap(), Duration::from_secs(300), finished);
    assert_eq!(job["status"], "succeeded", "{job}");
    let model_id = job["model_id"].as_str().unwrap().to_string();
    let mesh_id = job["mesh_id"].as_str().unwrap().to_string();
    load(&server, &model_id, 1, 1.0); // warm the caches
    let (warm_rss, _) = rss_mb(pid);

    let single = load(&server, &model_id, 1, seconds / 2.0);
    let quiet = load(&server, &model_id, clients, seconds);
    let long = json(post_job(
        &server,
        &inputs,
        Some(&mesh_id),
        r#"{"initial": {"iterations": 100000}, "augmentation": {"enabled": false}}"#,
    ));
    let long_id = long["id"].as_str().unwrap().to_string();
    let before = wait_job(&server, &long_id, Duration::from_secs(60), |j| j["status"] == "running");
    let busy = load(&server, &model_id, clients, seconds);
    let still = get_json(&server, &format!("/v1/training-jobs/{long_id}"));
    assert_eq!(still["status"], "running", "the job trained during the whole measurement");
    let iterations = (still["progress"].as_f64().unwrap_or(0.0)
        - before["progress"].as_f64().unwrap_or(0.0))
        * 100_000.0;
    let _ = client().delete(server.url(&format!("/v1/training-jobs/{long_id}"))).send();
    let (end_rss, peak_rss) = rss_mb(pid);

    println!(
        "service_bench: spot, 1024² training camera, {clients} clients × {seconds} s, \
         SVG renders at 36 azimuths (cached model and mesh)"
    );
    println!("| load | renders | failed | renders/s | p50 ms | p99 ms |");
    println!("| --- | --- | --- | --- | --- | --- |");
    for (name, l) in [
        ("1 client, renders only", &single),
        ("renders only", &quiet),
        ("while a job trains", &busy),
    ] {
        println!(
            "| {name} | {} | {} | {:.0} | {:.1} | {:.1} |",
            l.renders, l.failures, l.per_second, l.p50_ms, l.p99_ms
        );
    }
    println!("the job trained {:.0} iterations/s during the loaded phase", iterations / seconds);
    println!(
        "RSS: idle {idle_rss:.0} MB, after the first model {warm_rss:.0} MB, \
         at the end {end_rss:.0} MB, peak (VmHWM) {peak_rss:.0} MB"
    );
}

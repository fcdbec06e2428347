//! Load generator for the service: starts the release server on a free loopback port,
//! trains a small model of spot, then measures render throughput and p50/p99 latency with
//! several concurrent clients — idle, and while a long training job runs — the analytic
//! contours of the stored spot mesh (`POST /v1/contours`, what the studio asks while a camera
//! is dragged), and the server's idle and peak RSS (VmRSS / VmHWM). The README records its
//! output.
//!
//! `cargo build --release && cargo run --release --example service_bench [-- CLIENTS SECONDS]`

#[path = "../tests/service_common/mod.rs"]
mod service_common;

use std::sync::Arc;
use std::time::{Duration, Instant};

use human_perspective::io::camera::Camera;
use human_perspective::io::mesh::{MeshLimits, parse_obj};
use reqwest::blocking::{Client, RequestBuilder};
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

/// The `k`-th request a client sends.
type MakeRequest = Arc<dyn Fn(&Client, usize) -> RequestBuilder + Send + Sync>;

/// `clients` threads render views of `model_id` (36 azimuths, SVG; `extra` query
/// parameters) for `seconds`.
fn load(server: &Server, model_id: &str, clients: usize, seconds: f64, extra: &str) -> Load {
    let (base, model_id, extra) = (server.base.clone(), model_id.to_string(), extra.to_string());
    let renders: MakeRequest = Arc::new(move |http, k| {
        let azimuth = (k % 36) as f64 * 10.0 - 180.0;
        http.get(format!("{base}/v1/models/{model_id}/render?azimuth_deg={azimuth}{extra}"))
    });
    load_with(renders, clients, seconds)
}

/// `clients` threads send `request(k)` for `seconds` (client `c` starting at `k = 7c`).
fn load_with(request: MakeRequest, clients: usize, seconds: f64) -> Load {
    let started = Instant::now();
    let threads: Vec<_> = (0..clients)
        .map(|c| {
            let request = request.clone();
            std::thread::spawn(move || {
                let http = client();
                let mut latencies = Vec::new();
                let mut failures = 0;
                let mut k = c * 7;
                while started.elapsed().as_secs_f64() < seconds {
                    let t = Instant::now();
                    let ok = request(&http, k)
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
    load(&server, &model_id, 1, 1.0, ""); // warm the caches
    let (warm_rss, _) = rss_mb(pid);

    let single = load(&server, &model_id, 1, seconds / 2.0, "");
    let png = load(&server, &model_id, 1, seconds / 2.0, "&format=png");
    let quiet = load(&server, &model_id, clients, seconds, "");
    let long = json(post_job(
        &server,
        &inputs,
        Some(&mesh_id),
        r#"{"initial": {"iterations": 100000}, "augmentation": {"enabled": false}}"#,
    ));
    let long_id = long["id"].as_str().unwrap().to_string();
    let before = wait_job(&server, &long_id, Duration::from_secs(60), |j| j["status"] == "running");
    let busy = load(&server, &model_id, clients, seconds, "");
    let still = get_json(&server, &format!("/v1/training-jobs/{long_id}"));
    assert_eq!(still["status"], "running", "the job trained during the whole measurement");
    let iterations = (still["progress"].as_f64().unwrap_or(0.0)
        - before["progress"].as_f64().unwrap_or(0.0))
        * 100_000.0;
    let _ = client().delete(server.url(&format!("/v1/training-jobs/{long_id}"))).send();
    wait_job(&server, &long_id, Duration::from_secs(60), finished);

    // The analytic contours of the stored mesh in 36 views of the training camera: the
    // first call prepares the mesh (into the render cache), the others only draw.
    let camera = Camera::from_json_str(&inputs.camera).unwrap();
    let center = parse_obj(&inputs.obj, &MeshLimits::default()).unwrap().normalization.center();
    let bodies: Vec<String> = (0..36)
        .map(|k| {
            let view = camera.with_view_offset(k as f64 * 10.0 - 180.0, 0.0, center);
            serde_json::json!({ "mesh_id": mesh_id, "camera": view.to_json() }).to_string()
        })
        .collect();
    let url = server.url("/v1/contours");
    let contours: MakeRequest = Arc::new(move |http, k| {
        http.post(&url).header("content-type", "application/json").body(bodies[k % 36].clone())
    });
    let t = Instant::now();
    let first = contours(&client(), 0).send().unwrap();
    assert_eq!(first.status(), 200, "{}", first.text().unwrap_or_default());
    let first_ms = t.elapsed().as_secs_f64() * 1e3;
    let contours_single = load_with(contours.clone(), 1, seconds / 2.0);
    let contours_quiet = load_with(contours, clients, seconds);
    let (end_rss, peak_rss) = rss_mb(pid);

    println!(
        "service_bench: spot, 1024² training camera, {clients} clients × {seconds} s, \
         SVG renders at 36 azimuths (cached model and mesh)"
    );
    println!("| load | renders | failed | renders/s | p50 ms | p99 ms |");
    println!("| --- | --- | --- | --- | --- | --- |");
    for (name, l) in [
        ("1 client, renders only", &single),
        ("1 client, PNG renders (1024²)", &png),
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
        "POST /v1/contours, spot's stored mesh, 1024², 36 azimuths (first call, preparing the \
         mesh: {first_ms:.1} ms)"
    );
    println!("| load | drawings | failed | drawings/s | p50 ms | p99 ms |");
    println!("| --- | --- | --- | --- | --- | --- |");
    for (name, l) in [("1 client, contours", &contours_single), ("contours only", &contours_quiet)]
    {
        println!(
            "| {name} | {} | {} | {:.0} | {:.1} | {:.1} |",
            l.renders, l.failures, l.per_second, l.p50_ms, l.p99_ms
        );
    }
    println!(
        "RSS: idle {idle_rss:.0} MB, after the first model {warm_rss:.0} MB, \
         at the end {end_rss:.0} MB, peak (VmHWM) {peak_rss:.0} MB"
    );
}

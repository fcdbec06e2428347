//! Load generator for the service: starts the release server on a free loopback port,
//! trains a small model of spot, then measures render throughput and p50/p99 latency with one
//! and several concurrent clients: SVG, JSON and PNG renders of views asked for before (36
//! azimuths cycling: the output cache answers) and first renders of a view (every request a
//! new azimuth: drawn, model and mesh cached); SVG renders while a long training job runs;
//! the analytic contours of the stored spot mesh (`POST /v1/contours`, what the studio asks
//! while a camera is dragged), and the server's idle and peak RSS (VmRSS / VmHWM). The
//! book records its output (docs/service-benchmark.md).
//!
//! `cargo build --release && cargo run --release --example service_bench [-- CLIENTS SECONDS]`

#[path = "../tests/service/common/mod.rs"]
mod service_common;

use std::sync::Arc;
use std::sync::atomic::{AtomicUsize, Ordering};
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

/// Which views a render load asks for.
#[derive(Clone, Copy)]
enum Views {
    /// 36 azimuths, 10° apart, cycling: after the first round every view is one asked for
    /// before.
    Repeat,
    /// A new azimuth every request (0.001° apart, shared by all clients): every render is the
    /// first of its view.
    Fresh,
}

/// How many [`Views::Fresh`] renders were asked for, in all loads.
static FRESH: AtomicUsize = AtomicUsize::new(0);

/// `clients` threads render views of `model_id` (`extra` query parameters) for `seconds`.
fn load(
    server: &Server,
    model_id: &str,
    views: Views,
    clients: usize,
    seconds: f64,
    extra: &str,
) -> Load {
    let (base, model_id, extra) = (server.base.clone(), model_id.to_string(), extra.to_string());
    let renders: MakeRequest = Arc::new(move |http, k| {
        let azimuth = match views {
            Views::Repeat => (k % 36) as f64 * 10.0 - 180.0,
            // Off the repeated views' 10° grid, and never the same twice (360 000 of them).
            Views::Fresh => -179.9995 + FRESH.fetch_add(1, Ordering::Relaxed) as f64 * 1e-3,
        };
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
    load(&server, &model_id, Views::Fresh, 1, 1.0, ""); // warm the model and mesh caches
    let (warm_rss, _) = rss_mb(pid);

    // Each format: first renders of a view, then the 36 repeated views (one round drawn
    // first, so every measured request is a view asked for before).
    let formats = [("SVG", ""), ("JSON", "&format=json"), ("PNG", "&format=png")];
    let mut rows = Vec::new();
    let mut answered = Vec::new();
    for (name, extra) in formats {
        let first_single = load(&server, &model_id, Views::Fresh, 1, seconds / 2.0, extra);
        let first_many = load(&server, &model_id, Views::Fresh, clients, seconds / 2.0, extra);
        for k in 0..36 {
            let azimuth = k as f64 * 10.0 - 180.0;
            let url =
                server.url(&format!("/v1/models/{model_id}/render?azimuth_deg={azimuth}{extra}"));
            assert_eq!(client().get(url).send().unwrap().status(), 200);
        }
        let hits_before = metric(&server, "hp_output_cache_hits_total");
        let cached_single = load(&server, &model_id, Views::Repeat, 1, seconds / 2.0, extra);
        let cached_many = load(&server, &model_id, Views::Repeat, clients, seconds, extra);
        let hits = metric(&server, "hp_output_cache_hits_total") - hits_before;
        let asked = (cached_single.renders + cached_many.renders) as f64;
        rows.push((name, "cached (repeat view)", "1 client", cached_single));
        rows.push((name, "cached (repeat view)", "", cached_many));
        rows.push((name, "first render of a view", "1 client", first_single));
        rows.push((name, "first render of a view", "", first_many));
        answered.push(format!("{name} {hits:.0} of {asked:.0}"));
    }
    let long = json(post_job(
        &server,
        &inputs,
        Some(&mesh_id),
        r#"{"initial": {"iterations": 100000}, "augmentation": {"enabled": false}}"#,
    ));
    let long_id = long["id"].as_str().unwrap().to_string();
    let before = wait_job(&server, &long_id, Duration::from_secs(60), |j| j["status"] == "running");
    let busy = load(&server, &model_id, Views::Repeat, clients, seconds / 2.0, "");
    let busy_first = load(&server, &model_id, Views::Fresh, clients, seconds / 2.0, "");
    let still = get_json(&server, &format!("/v1/training-jobs/{long_id}"));
    assert_eq!(still["status"], "running", "the job trained during the whole measurement");
    let iterations = (still["progress"].as_f64().unwrap_or(0.0)
        - before["progress"].as_f64().unwrap_or(0.0))
        * 100_000.0;
    let _ = client().post(server.url(&format!("/v1/training-jobs/{long_id}/cancel"))).send();
    wait_job(&server, &long_id, Duration::from_secs(60), finished);

    // The analytic contours of the stored mesh in 36 views of the training camera: the
    // first call prepares the mesh (into the render cache), the others only draw.
    let camera = Camera::from_json_str(&inputs.camera).unwrap();
    let center = parse_obj(&inputs.obj, &MeshLimits::default()).unwrap().normalization.center();
    let bodies: Vec<String> = (0..36)
        .map(|k| {
            let view =
                camera.with_view_offset(k as f64 * 10.0 - 180.0, 0.0, center, glam::DVec3::Y);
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
        "service_bench: spot, 1024² training camera, {clients} clients, {seconds} s per \
         measurement ({} s with one client)",
        seconds / 2.0
    );
    println!("| format | views | clients | renders | failed | renders/s | p50 ms | p99 ms |");
    println!("| --- | --- | --- | --- | --- | --- | --- | --- |");
    let many = format!("{clients} clients");
    let row = |format: &str, views: &str, who: &str, l: &Load| {
        println!(
            "| {format} | {views} | {who} | {} | {} | {:.0} | {:.1} | {:.1} |",
            l.renders, l.failures, l.per_second, l.p50_ms, l.p99_ms
        );
    };
    for (format, views, who, l) in &rows {
        row(format, views, if who.is_empty() { &many } else { who }, l);
    }
    row("SVG", "cached (repeat view), while a job trains", &many, &busy);
    row("SVG", "first render of a view, while a job trains", &many, &busy_first);
    println!("the output cache answered, of the repeated views: {}", answered.join(", "));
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

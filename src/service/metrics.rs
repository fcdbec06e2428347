//! Request counters and latency histograms by route, rendered as Prometheus text together
//! with gauges read from the store at scrape time.

use std::collections::BTreeMap;
use std::fmt::Write;
use std::sync::Mutex;

/// Upper bounds of the latency buckets, seconds.
const BUCKETS: [f64; 12] =
    [0.001, 0.0025, 0.005, 0.01, 0.025, 0.05, 0.1, 0.25, 0.5, 1.0, 2.5, 10.0];

#[derive(Default)]
struct Histogram {
    counts: [u64; BUCKETS.len()],
    count: u64,
    sum: f64,
}

#[derive(Default)]
pub struct Metrics {
    requests: Mutex<BTreeMap<(String, String, u16), u64>>,
    latency: Mutex<BTreeMap<(String, String), Histogram>>,
}

fn lock<T>(m: &Mutex<T>) -> std::sync::MutexGuard<'_, T> {
    // A panic while holding a counter cannot leave it inconsistent enough to matter.
    m.lock().unwrap_or_else(|poisoned| poisoned.into_inner())
}

/// Escapes a label value (Prometheus text format).
fn label(value: &str) -> String {
    value.replace('\\', "\\\\").replace('"', "\\\"").replace('\n', "\\n")
}

impl Metrics {
    pub fn record(&self, method: &str, route: &str, status: u16, seconds: f64) {
        *lock(&self.requests)
            .entry((method.to_string(), route.to_string(), status))
            .or_default() += 1;
        let mut latency = lock(&self.latency);
        let h = latency.entry((method.to_string(), route.to_string())).or_default();
        for (count, bound) in h.counts.iter_mut().zip(BUCKETS) {
            if seconds <= bound {
                *count += 1;
            }
        }
        h.count += 1;
        h.sum += seconds;
    }

    /// The exposition text; `jobs` per status, the training seconds so far, and the number of
    /// models/renders cached come from the caller.
    pub fn render(
        &self,
        jobs: &[(String, i64)],
        training_seconds: f64,
        cached_models: usize,
        cached_meshes: usize,
    ) -> String {
        let mut out = String::new();
        let _ = writeln!(
            out,
            "# HELP hp_http_requests_total HTTP requests by method, route and status."
        );
        let _ = writeln!(out, "# TYPE hp_http_requests_total counter");
        for ((method, route, status), n) in lock(&self.requests).iter() {
            let _ = writeln!(
                out,
                "hp_http_requests_total{{method=\"{}\",route=\"{}\",status=\"{status}\"}} {n}",
                label(method),
                label(route)
            );
        }
        let _ = writeln!(
            out,
            "# HELP hp_http_request_duration_seconds HTTP request latency by method and route."
        );
        let _ = writeln!(out, "# TYPE hp_http_request_duration_seconds histogram");
        for ((method, route), h) in lock(&self.latency).iter() {
            let labels = format!("method=\"{}\",route=\"{}\"", label(method), label(route));
            for (count, bound) in h.counts.iter().zip(BUCKETS) {
                let _ = writeln!(
                    out,
                    "hp_http_request_duration_seconds_bucket{{{labels},le=\"{bound}\"}} {count}"
                );
            }
            let _ = writeln!(
                out,
                "hp_http_request_duration_seconds_bucket{{{labels},le=\"+Inf\"}} {}",
                h.count
            );
            let _ = writeln!(out, "hp_http_request_duration_seconds_sum{{{labels}}} {}", h.sum);
            let _ = writeln!(out, "hp_http_request_duration_seconds_count{{{labels}}} {}", h.count);
        }
        let _ = writeln!(out, "# HELP hp_jobs Training jobs by status.");
        let _ = writeln!(out, "# TYPE hp_jobs gauge");
        for status in ["queued", "running", "succeeded", "failed", "cancelled"] {
            let n = jobs.iter().find(|(s, _)| s == status).map_or(0, |(_, n)| *n);
            let _ = writeln!(out, "hp_jobs{{status=\"{status}\"}} {n}");
        }
        let queued = jobs.iter().find(|(s, _)| s == "queued").map_or(0, |(_, n)| *n);
        let mut single = |name: &str, kind: &str, help: &str, value: String| {
            let _ = writeln!(out, "# HELP {name} {help}");
            let _ = writeln!(out, "# TYPE {name} {kind}");
            let _ = writeln!(out, "{name} {value}");
        };
        single(
            "hp_queue_depth",
            "gauge",
            "Training jobs waiting for a worker.",
            queued.to_string(),
        );
        single(
            "hp_training_seconds_total",
            "counter",
            "Seconds spent training, all jobs.",
            training_seconds.to_string(),
        );
        single(
            "hp_cached_models",
            "gauge",
            "Models loaded in the render cache.",
            cached_models.to_string(),
        );
        single(
            "hp_cached_meshes",
            "gauge",
            "Prepared meshes in the render cache.",
            cached_meshes.to_string(),
        );
        out
    }
}

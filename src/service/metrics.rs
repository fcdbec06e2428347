//! The `/metrics` exposition (Prometheus text format, via the `prometheus` crate): request
//! counters and latency histograms by route, gauges read from the store at scrape time, the
//! process's own `process_*` metrics (CPU, memory, file descriptors, start time; Linux
//! `/proc`) and a build-info metric.

use std::sync::Mutex;

use prometheus::{
    Counter, HistogramOpts, HistogramVec, IntCounter, IntCounterVec, IntGauge, IntGaugeVec, Opts,
    Registry, TextEncoder,
};

/// Upper bounds of the latency buckets, seconds.
const BUCKETS: [f64; 12] =
    [0.001, 0.0025, 0.005, 0.01, 0.025, 0.05, 0.1, 0.25, 0.5, 1.0, 2.5, 10.0];

/// Every job status, so each has a gauge even at 0.
const JOB_STATUSES: [&str; 5] = ["queued", "running", "succeeded", "failed", "cancelled"];

/// The service's metrics; one per server, shared by the request middleware and `/metrics`.
pub struct Metrics {
    registry: Registry,
    requests: IntCounterVec,
    latency: HistogramVec,
    jobs: IntGaugeVec,
    queue_depth: IntGauge,
    training_seconds: Counter,
    cached_models: IntGauge,
    cached_meshes: IntGauge,
    cached_model_bytes: IntGauge,
    cached_mesh_bytes: IntGauge,
    /// Renders answered from the output cache, and those it did not hold (counted by the
    /// render routes: [`Metrics::output_cache_hit`], [`Metrics::output_cache_miss`]).
    output_cache_hits: IntCounter,
    output_cache_misses: IntCounter,
    cached_outputs: IntGauge,
    cached_output_bytes: IntGauge,
    renders: IntGauge,
    rasters: IntGauge,
    raster_reserved_bytes: IntGauge,
    /// Kept up to date by the streams themselves ([`Metrics::event_stream_opened`]).
    event_streams: IntGauge,
    /// Held while the scrape-time values are set and gathered, so two scrapes at once
    /// cannot mix their values.
    scrape: Mutex<()>,
}

/// What the build embedded: the crate version, the git commit when the build was given one
/// (`HP_GIT_COMMIT`, e.g. the container build's argument), the libtorch version `build.rs`
/// found.
fn build_info() -> Opts {
    let mut opts = Opts::new("human_perspective_build_info", "The running build; always 1.")
        .const_label("version", env!("CARGO_PKG_VERSION"));
    for (name, value) in
        [("git_commit", option_env!("HP_GIT_COMMIT")), ("torch", option_env!("HP_TORCH_VERSION"))]
    {
        if let Some(value) = value.filter(|v| !v.is_empty()) {
            opts = opts.const_label(name, value);
        }
    }
    opts
}

impl Metrics {
    /// Registers every metric; fails only if two share a name (a programming error).
    pub fn new() -> prometheus::Result<Self> {
        let registry = Registry::new();
        let requests = IntCounterVec::new(
            Opts::new("hp_http_requests_total", "HTTP requests by method, route and status."),
            &["method", "route", "status"],
        )?;
        let latency = HistogramVec::new(
            HistogramOpts::new(
                "hp_http_request_duration_seconds",
                "HTTP request latency by method and route.",
            )
            .buckets(BUCKETS.to_vec()),
            &["method", "route"],
        )?;
        let jobs = IntGaugeVec::new(Opts::new("hp_jobs", "Training jobs by status."), &["status"])?;
        let queue_depth = IntGauge::new("hp_queue_depth", "Training jobs waiting for a worker.")?;
        let training_seconds =
            Counter::new("hp_training_seconds_total", "Seconds spent training, all jobs.")?;
        let cached_models =
            IntGauge::new("hp_cached_models", "Models loaded in the render cache.")?;
        let cached_meshes =
            IntGauge::new("hp_cached_meshes", "Prepared meshes in the render cache.")?;
        let cached_model_bytes = IntGauge::new(
            "hp_model_cache_bytes",
            "Bytes of the model cache, as counted against --model-cache-bytes.",
        )?;
        let cached_mesh_bytes = IntGauge::new(
            "hp_mesh_cache_bytes",
            "Bytes of the prepared-mesh cache, as counted against --mesh-cache-bytes.",
        )?;
        let output_cache_hits = IntCounter::new(
            "hp_output_cache_hits_total",
            "Renders answered from the rendered-output cache (200 or 304), nothing drawn.",
        )?;
        let output_cache_misses = IntCounter::new(
            "hp_output_cache_misses_total",
            "Renders the rendered-output cache did not hold.",
        )?;
        let cached_outputs =
            IntGauge::new("hp_cached_outputs", "Rendered responses in the output cache.")?;
        let cached_output_bytes = IntGauge::new(
            "hp_output_cache_bytes",
            "Bytes of the output cache, as counted against --output-cache-bytes.",
        )?;
        let renders = IntGauge::new(
            "hp_renders_in_progress",
            "Render slots held: renders preparing a mesh, loading a model or drawing.",
        )?;
        let rasters = IntGauge::new(
            "hp_rasters_in_progress",
            "Raster sketches (PNG, JPEG) being vectorized now.",
        )?;
        let raster_reserved_bytes = IntGauge::new(
            "hp_raster_reserved_bytes",
            "Bytes of --raster-memory-bytes reserved by the raster sketches being vectorized.",
        )?;
        let event_streams = IntGauge::new(
            "hp_event_streams_open",
            "Training jobs' event streams (/v1/training-jobs/{id}/events) open now.",
        )?;
        let build = IntGauge::with_opts(build_info())?;
        build.set(1);
        registry.register(Box::new(requests.clone()))?;
        registry.register(Box::new(latency.clone()))?;
        registry.register(Box::new(jobs.clone()))?;
        registry.register(Box::new(queue_depth.clone()))?;
        registry.register(Box::new(training_seconds.clone()))?;
        registry.register(Box::new(cached_models.clone()))?;
        registry.register(Box::new(cached_meshes.clone()))?;
        registry.register(Box::new(cached_model_bytes.clone()))?;
        registry.register(Box::new(cached_mesh_bytes.clone()))?;
        registry.register(Box::new(output_cache_hits.clone()))?;
        registry.register(Box::new(output_cache_misses.clone()))?;
        registry.register(Box::new(cached_outputs.clone()))?;
        registry.register(Box::new(cached_output_bytes.clone()))?;
        registry.register(Box::new(renders.clone()))?;
        registry.register(Box::new(rasters.clone()))?;
        registry.register(Box::new(raster_reserved_bytes.clone()))?;
        registry.register(Box::new(event_streams.clone()))?;
        registry.register(Box::new(build))?;
        #[cfg(target_os = "linux")]
        registry.register(Box::new(prometheus::process_collector::ProcessCollector::for_self()))?;
        Ok(Self {
            registry,
            requests,
            latency,
            jobs,
            queue_depth,
            training_seconds,
            cached_models,
            cached_meshes,
            cached_model_bytes,
            cached_mesh_bytes,
            output_cache_hits,
            output_cache_misses,
            cached_outputs,
            cached_output_bytes,
            renders,
            rasters,
            raster_reserved_bytes,
            event_streams,
            scrape: Mutex::new(()),
        })
    }

    /// Counts an open event stream until the guard is dropped (the stream ended, or its
    /// client went away and the server dropped it).
    pub fn event_stream_opened(&self) -> OpenGauge {
        self.event_streams.inc();
        OpenGauge(self.event_streams.clone())
    }

    /// Counts a render answered from the output cache.
    pub fn output_cache_hit(&self) {
        self.output_cache_hits.inc();
    }

    /// Counts a render the output cache did not hold.
    pub fn output_cache_miss(&self) {
        self.output_cache_misses.inc();
    }

    /// Counts one answered request and its latency (`seconds`); `route` is the matched
    /// route's pattern, so ids do not multiply the series.
    pub fn record(&self, method: &str, route: &str, status: u16, seconds: f64) {
        self.requests.with_label_values(&[method, route, &status.to_string()]).inc();
        self.latency.with_label_values(&[method, route]).observe(seconds);
    }

    /// The exposition text; `jobs` per status, the training seconds so far, what the caches
    /// hold and the heavy work in progress come from the caller.
    pub fn render(
        &self,
        jobs: &[(String, i64)],
        training_seconds: f64,
        cached: &CacheSizes,
        work: &WorkInProgress,
    ) -> String {
        // A panic while holding the guard leaves no state behind it to repair.
        let _scrape = self.scrape.lock().unwrap_or_else(|poisoned| poisoned.into_inner());
        let count = |status: &str| jobs.iter().find(|(s, _)| s == status).map_or(0, |(_, n)| *n);
        for status in JOB_STATUSES {
            self.jobs.with_label_values(&[status]).set(count(status));
        }
        self.queue_depth.set(count("queued"));
        // The store holds the total; the counter shows it.
        self.training_seconds.reset();
        self.training_seconds.inc_by(training_seconds);
        self.cached_models.set(gauge_value(cached.models));
        self.cached_meshes.set(gauge_value(cached.meshes));
        self.cached_model_bytes.set(gauge_value(cached.model_bytes));
        self.cached_mesh_bytes.set(gauge_value(cached.mesh_bytes));
        self.cached_outputs.set(gauge_value(cached.outputs));
        self.cached_output_bytes.set(gauge_value(cached.output_bytes));
        self.renders.set(gauge_value(work.renders));
        self.rasters.set(gauge_value(work.rasters));
        self.raster_reserved_bytes
            .set(i64::try_from(work.raster_reserved_bytes).unwrap_or(i64::MAX));
        let mut out = String::new();
        if let Err(e) = TextEncoder::new().encode_utf8(&self.registry.gather(), &mut out) {
            tracing::error!(error = %e, "cannot encode the metrics");
        }
        out
    }
}

/// What the render caches hold at a scrape.
pub struct CacheSizes {
    /// Loaded models.
    pub models: usize,
    /// Prepared meshes.
    pub meshes: usize,
    /// The models' bytes, as counted against their bound.
    pub model_bytes: usize,
    /// The meshes' bytes, as counted against their bound.
    pub mesh_bytes: usize,
    /// Rendered outputs.
    pub outputs: usize,
    /// Their bytes, as counted against the bound.
    pub output_bytes: usize,
}

/// The heavy work in progress at a scrape.
pub struct WorkInProgress {
    /// Render slots held.
    pub renders: usize,
    /// Raster sketches being vectorized.
    pub rasters: usize,
    /// The raster budget's bytes they reserved.
    pub raster_reserved_bytes: u64,
}

/// One unit of a gauge of things open, given back when dropped.
pub struct OpenGauge(IntGauge);

impl Drop for OpenGauge {
    fn drop(&mut self) {
        self.0.dec();
    }
}

fn gauge_value(n: usize) -> i64 {
    i64::try_from(n).unwrap_or(i64::MAX)
}

//! The server's configuration and its defaults. [`defaults`] is the one place each default
//! lives: [`ServiceConfig::default`] and the `serve` command's flags (and so its `--help`)
//! both read it.

mod flags;

use std::path::PathBuf;
use std::time::Duration;

pub use self::flags::{LogFormat, ServeArgs};

use crate::api::TrainingBudget;
use crate::io::mesh::MeshLimits;
use crate::io::sketch::SketchLimits;

/// The default of every [`ServiceConfig`] field that has one.
pub mod defaults {
    use std::time::Duration;

    const MIB: usize = 1024 * 1024;

    /// Loopback only: exposing the service is a decision (`--listen 0.0.0.0:8080`).
    pub const LISTEN: &str = "127.0.0.1:8080";
    /// Relative to the working directory.
    pub const DATA_DIR: &str = "data";
    /// One job trains at a time.
    pub const WORKERS: usize = 1;
    /// libtorch intra-op threads per training or render.
    pub const TORCH_THREADS: usize = 1;
    /// Bytes; room for the largest mesh plus a sketch in one multipart request.
    pub const MAX_BODY_BYTES: usize = 64 * MIB;
    /// Bytes of OBJ.
    pub const MAX_MESH_BYTES: u64 = 48 * MIB as u64;
    /// Triangles.
    pub const MAX_MESH_FACES: usize = 1_000_000;
    /// Bytes of SVG or stroke JSON.
    pub const MAX_SKETCH_BYTES: u64 = 16 * MIB as u64;
    /// Whole requests; a render of a large mesh takes a few seconds.
    pub const REQUEST_TIMEOUT: Duration = Duration::from_secs(30);
    /// Renders computed at once; more wait for a slot.
    pub const RENDER_CONCURRENCY: usize = 4;
    /// Long synchronous requests (camera fits: seconds each, on several threads) at once.
    pub const LONG_WORK_CONCURRENCY: usize = 2;
    /// Raster sketches (PNG, JPEG) vectorized at once: the work is one thread each.
    pub const RASTER_CONCURRENCY: usize = 2;
    /// Bytes raster sketches may hold together while they are vectorized: the bound of the
    /// largest picture the limits allow (553 MiB, 40 M pixels of noise) and the caches' 960
    /// MiB stay under the 2 GB peak.
    pub const RASTER_MEMORY_BYTES: u64 = 768 * MIB as u64;
    /// Loaded models kept for renders.
    pub const MODEL_CACHE: usize = 16;
    /// Prepared meshes kept for renders.
    pub const MESH_CACHE: usize = 16;
    /// Bytes of loaded models kept: a model's weights are tens of KiB; its embedded training
    /// mesh, prepared, is most of it (spot: 1.9 MB, the bunny: 21 MB).
    pub const MODEL_CACHE_BYTES: usize = 256 * MIB;
    /// Bytes of prepared meshes kept: about 300 per face, so two meshes of the largest size
    /// allowed (1M faces), or a hundred of the bunny's 69k.
    pub const MESH_CACHE_BYTES: usize = 640 * MIB;
    /// Bytes of rendered responses kept: about 5 000 SVG views of spot (12 KiB each), 300
    /// JSON ones or 800 PNG pictures at 1024².
    pub const OUTPUT_CACHE_BYTES: usize = 64 * MIB;
    /// Starts of a crash-interrupted job before it fails.
    pub const MAX_ATTEMPTS: i64 = 3;
    /// Jobs the queue holds at most: a hundred jobs of the default configuration are hours
    /// of work for one worker, and the queue is one database's, whatever the replicas.
    pub const MAX_QUEUED_JOBS: i64 = 100;
    /// A running job's lease: a replica that stops renewing it (it died) loses the job to
    /// another this long after its last renewal. Renewed every second, so a few missed
    /// renewals (a database hiccup) do not lose it.
    pub const JOB_LEASE: Duration = Duration::from_secs(30);
    /// Connections a replica's PostgreSQL pool opens at most (SQLite: fixed).
    pub const DATABASE_MAX_CONNECTIONS: u32 = 10;
    /// How long a starting server waits for a database that does not answer yet.
    pub const DATABASE_WAIT: Duration = Duration::from_secs(60);

    // Training jobs' worker processes and lifecycle.
    /// MiB a job's worker process may keep resident; a default training of the largest
    /// examples stays well under it.
    pub const JOB_MEMORY_LIMIT_MB: u64 = 2048;
    /// Wall time of one run of a job; the default training takes minutes.
    pub const JOB_TIME_LIMIT: Duration = Duration::from_secs(3600);
    /// How long a job's worker process may go without reporting progress: it reports at
    /// least every tenth of a second while it iterates, and its longest silent stretch
    /// (parsing and preparing the largest mesh allowed, drawing and matching its views) takes
    /// seconds.
    pub const WORKER_SILENCE: Duration = Duration::from_secs(120);
    /// Days an ended job is kept (0: forever).
    pub const JOB_RETENTION_DAYS: u64 = 30;

    // Training jobs' estimated cost.
    /// Estimated seconds of work a training job may cost (`learning::cost`, one libtorch
    /// thread): the default configuration is estimated at about two minutes on spot, the
    /// 100 000-iteration benchmark job at about an hour.
    pub const MAX_TRAINING_SECONDS: f64 = 4.0 * 3600.0;
    /// Estimated peak memory a training job may use, MiB (libtorch's runtime on top).
    pub const MAX_TRAINING_MEMORY_MIB: u64 = 1024;

    // HTTP hardening (connections, metrics, retries).
    /// Open connections at once; lowered to fit the process's file-descriptor limit.
    pub const MAX_CONNECTIONS: usize = 1024;
    /// A client has this long to send a request's headers (the next ones too, on a kept-alive
    /// connection) before its connection is closed.
    pub const HEADER_READ_TIMEOUT: Duration = Duration::from_secs(10);
    /// How long an `Idempotency-Key` is remembered.
    pub const IDEMPOTENCY_TTL: Duration = Duration::from_secs(24 * 3600);
    /// The longest a training job's event stream stays open (then `event: timeout`; the
    /// client reconnects): the default training ends well within it.
    pub const MAX_EVENT_STREAM: Duration = Duration::from_secs(3600);
}

/// What a server process does (`serve --role`): several processes on one PostgreSQL
/// database share the work.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, clap::ValueEnum)]
pub enum Role {
    /// The HTTP API and training workers (one machine).
    #[default]
    All,
    /// The HTTP API only: renders, uploads, the queue's writes; trains nothing.
    Api,
    /// Training workers only; HTTP serves just `/healthz`, `/readyz` and `/metrics`.
    Worker,
}

impl Role {
    /// Whether this process serves the API.
    pub fn serves_api(self) -> bool {
        matches!(self, Role::All | Role::Api)
    }

    /// Whether this process trains jobs.
    pub fn trains(self) -> bool {
        matches!(self, Role::All | Role::Worker)
    }

    /// The role's name, as `--role` takes it.
    pub fn as_str(self) -> &'static str {
        match self {
            Role::All => "all",
            Role::Api => "api",
            Role::Worker => "worker",
        }
    }
}

/// Everything that configures a server (CLI flags / `HP_*` env: [`ServeArgs`], converted by
/// `TryFrom`, which checks it).
#[derive(Debug, Clone)]
pub struct ServiceConfig {
    /// Address to listen on; port 0 picks a free one.
    pub listen: String,
    /// Where the SQLite database lives (created if missing).
    pub data_dir: PathBuf,
    /// sqlx database URL: `sqlite://PATH` or `postgres://…`; default
    /// `sqlite://<data_dir>/hp.db`.
    pub database: Option<String>,
    /// Connections the PostgreSQL pool opens at most.
    pub database_max_connections: u32,
    /// How long a starting server waits for a database that does not answer yet.
    pub database_wait: Duration,
    /// What this process does: API, training, or both.
    pub role: Role,
    /// A running job's lease (renewed every second; see [`defaults::JOB_LEASE`]).
    pub job_lease: Duration,
    /// Training workers, each training one job at a time.
    pub workers: usize,
    /// libtorch intra-op threads of each training and render thread (0: libtorch's default).
    pub torch_threads: usize,
    /// When set, every `/v1` route requires `Authorization: Bearer <token>`.
    pub api_token: Option<String>,
    /// Allowed CORS origins; `*` allows any; empty: no CORS headers.
    pub cors_origins: Vec<String>,
    /// Largest request body, bytes.
    pub max_body_bytes: usize,
    /// Largest mesh (OBJ), bytes.
    pub max_mesh_bytes: u64,
    /// Most triangles in a mesh.
    pub max_mesh_faces: usize,
    /// Largest sketch, bytes.
    pub max_sketch_bytes: u64,
    /// Per-request timeout (`408` after it).
    pub request_timeout: Duration,
    /// Renders computed at the same time.
    pub render_concurrency: usize,
    /// Camera fits, model imports and cost estimates at once, apart from the renders.
    pub long_work_concurrency: usize,
    /// Raster sketches vectorized at once.
    pub raster_concurrency: usize,
    /// Bytes raster sketches may hold together while vectorized; also the most one may
    /// (with the library's own bound, whichever is less).
    pub raster_memory_bytes: u64,
    /// Loaded models kept in the render cache.
    pub model_cache: usize,
    /// Prepared meshes kept in the render cache.
    pub mesh_cache: usize,
    /// Bytes of loaded models kept.
    pub model_cache_bytes: usize,
    /// Bytes of prepared meshes kept.
    pub mesh_cache_bytes: usize,
    /// Bytes of rendered responses kept, by `ETag` (0: none).
    pub output_cache_bytes: usize,
    /// Starts of a crash-interrupted job before it is failed.
    pub max_attempts: i64,
    /// Jobs the queue holds at most; more are refused (429).
    pub max_queued_jobs: i64,

    // Training jobs' worker processes and lifecycle.
    /// MiB of resident memory a job's worker process may use before it is killed and the
    /// job fails (0: no limit); its address space is capped a fixed headroom above it.
    pub job_memory_limit_mb: u64,
    /// Wall time one run of a job may take before it is killed and fails (zero: no limit).
    pub job_time_limit: Duration,
    /// How long a worker process may report no progress before it is killed and its job
    /// re-queued (stopped or hung: the lease is renewed only while it reports).
    pub worker_silence: Duration,
    /// Days ended jobs are kept before the hourly sweep deletes them (0: forever).
    pub job_retention_days: u64,

    // Training jobs' estimated cost.
    /// Training jobs whose estimated work is longer are refused (`422`), seconds.
    pub max_training_seconds: f64,
    /// Training jobs whose estimated peak memory is larger are refused (`422`), MiB.
    pub max_training_memory_mib: u64,

    // HTTP hardening.
    /// Connections open at once (also bounded by the file-descriptor limit); beyond it, the
    /// oldest connection that has not sent a whole request yet is closed, else the new one.
    pub max_connections: usize,
    /// Time a client has to send a request's headers.
    pub header_read_timeout: Duration,
    /// When set, `/metrics` requires `Authorization: Bearer <metrics_token>`; unset, it
    /// requires the `api_token` when there is one.
    pub metrics_token: Option<String>,
    /// How long an `Idempotency-Key` and its first response are kept.
    pub idempotency_ttl: Duration,
    /// The longest a training job's event stream (`/v1/training-jobs/{id}/events`) stays
    /// open; it ends with `event: timeout` then.
    pub max_event_stream: Duration,
}

impl Default for ServiceConfig {
    fn default() -> Self {
        Self {
            listen: defaults::LISTEN.into(),
            data_dir: PathBuf::from(defaults::DATA_DIR),
            database: None,
            database_max_connections: defaults::DATABASE_MAX_CONNECTIONS,
            database_wait: defaults::DATABASE_WAIT,
            role: Role::All,
            job_lease: defaults::JOB_LEASE,
            workers: defaults::WORKERS,
            torch_threads: defaults::TORCH_THREADS,
            api_token: None,
            cors_origins: Vec::new(),
            max_body_bytes: defaults::MAX_BODY_BYTES,
            max_mesh_bytes: defaults::MAX_MESH_BYTES,
            max_mesh_faces: defaults::MAX_MESH_FACES,
            max_sketch_bytes: defaults::MAX_SKETCH_BYTES,
            request_timeout: defaults::REQUEST_TIMEOUT,
            render_concurrency: defaults::RENDER_CONCURRENCY,
            long_work_concurrency: defaults::LONG_WORK_CONCURRENCY,
            raster_concurrency: defaults::RASTER_CONCURRENCY,
            raster_memory_bytes: defaults::RASTER_MEMORY_BYTES,
            model_cache: defaults::MODEL_CACHE,
            mesh_cache: defaults::MESH_CACHE,
            model_cache_bytes: defaults::MODEL_CACHE_BYTES,
            mesh_cache_bytes: defaults::MESH_CACHE_BYTES,
            output_cache_bytes: defaults::OUTPUT_CACHE_BYTES,
            max_attempts: defaults::MAX_ATTEMPTS,
            max_queued_jobs: defaults::MAX_QUEUED_JOBS,

            job_memory_limit_mb: defaults::JOB_MEMORY_LIMIT_MB,
            job_time_limit: defaults::JOB_TIME_LIMIT,
            worker_silence: defaults::WORKER_SILENCE,
            job_retention_days: defaults::JOB_RETENTION_DAYS,
            max_training_seconds: defaults::MAX_TRAINING_SECONDS,
            max_training_memory_mib: defaults::MAX_TRAINING_MEMORY_MIB,
            max_connections: defaults::MAX_CONNECTIONS,
            header_read_timeout: defaults::HEADER_READ_TIMEOUT,
            metrics_token: None,
            idempotency_ttl: defaults::IDEMPOTENCY_TTL,
            max_event_stream: defaults::MAX_EVENT_STREAM,
        }
    }
}

/// The least raster budget: below it, ordinary scans would be refused.
const MIN_RASTER_MEMORY_BYTES: u64 = 64 * 1024 * 1024;

/// A configuration value out of range, named by its flag.
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct ConfigError(String);

impl ServiceConfig {
    /// Every value a server cannot start with, named by its flag: the one place they are
    /// checked (the flags' conversion and `serve` both call it).
    pub fn check(&self) -> Result<(), ConfigError> {
        let bad = |message: String| Err(ConfigError(message));
        if !(self.max_training_seconds > 0.0) {
            return bad(format!(
                "--max-training-seconds {}: must be a positive number",
                self.max_training_seconds
            ));
        }
        if self.max_queued_jobs < 1 {
            return bad(format!("--max-queued-jobs {}: must be at least 1", self.max_queued_jobs));
        }
        if self.max_attempts < 1 {
            return bad(format!("--max-attempts {}: must be at least 1", self.max_attempts));
        }
        if self.workers == 0
            || self.render_concurrency == 0
            || self.long_work_concurrency == 0
            || self.raster_concurrency == 0
            || self.max_connections == 0
        {
            return bad(
                "--workers, --render-concurrency, --long-work-concurrency, --raster-concurrency \
                 and --max-connections must be at least 1"
                    .into(),
            );
        }
        if self.raster_memory_bytes < MIN_RASTER_MEMORY_BYTES {
            return bad(format!(
                "--raster-memory-bytes {}: must be at least {MIN_RASTER_MEMORY_BYTES} (a \
                 1000x1000 picture's bound)",
                self.raster_memory_bytes
            ));
        }
        if self.worker_silence < Duration::from_secs(1) {
            return bad("--worker-silence-secs 0: must be at least 1".to_string());
        }
        if self.job_lease < Duration::from_secs(2) {
            return bad(format!(
                "--job-lease-secs {}: must be at least 2 (the lease is renewed every second)",
                self.job_lease.as_secs()
            ));
        }
        Ok(())
    }

    /// The limits uploaded and stored meshes are parsed with.
    pub fn mesh_limits(&self) -> MeshLimits {
        MeshLimits { max_bytes: self.max_mesh_bytes, max_faces: self.max_mesh_faces }
    }

    /// The limits uploaded and stored sketches are parsed with (stroke and point counts as
    /// the library's defaults); no picture may need more than the whole raster budget.
    pub fn sketch_limits(&self) -> SketchLimits {
        let library = SketchLimits::default();
        SketchLimits {
            max_bytes: self.max_sketch_bytes,
            max_raster_work_bytes: library.max_raster_work_bytes.min(self.raster_memory_bytes),
            ..library
        }
    }

    /// The most a training job may cost ([`Self::max_training_seconds`],
    /// [`Self::max_training_memory_mib`]).
    pub fn training_budget(&self) -> TrainingBudget {
        TrainingBudget {
            max_seconds: self.max_training_seconds,
            max_memory_bytes: self.max_training_memory_mib as f64 * 1024.0 * 1024.0,
        }
    }
}

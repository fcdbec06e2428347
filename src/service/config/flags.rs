//! `serve`'s flags ([`ServeArgs`]: each also read from an `HP_*` environment variable, its
//! default from [`defaults`]) and their one conversion into a [`ServiceConfig`], which checks
//! every value ([`ServiceConfig::check`]).

use std::path::PathBuf;
use std::time::Duration;

use clap::Args;

use super::{ConfigError, Role, ServiceConfig, defaults};

/// `serve`: every flag also reads an `HP_*` environment variable; the defaults are
/// [`defaults`].
#[derive(Args, Debug)]
pub struct ServeArgs {
    /// Address to listen on (port 0: any free port; the chosen address is printed).
    #[arg(long, alias = "addr", env = "HP_LISTEN", default_value = defaults::LISTEN)]
    pub listen: String,
    /// Directory of the server's files, created if missing: the SQLite database `hp.db`
    /// (with its `-wal` and `-shm` files), which holds the meshes, training jobs, models and
    /// their sketches, unless --database names another; and `work/`, each running training
    /// job's inputs for its worker process, removed when the run ends (after a crash, by the
    /// next start).
    #[arg(long, env = "HP_DATA_DIR", default_value = defaults::DATA_DIR)]
    pub data_dir: PathBuf,
    /// Database URL: `sqlite://PATH` (default: `sqlite://<data-dir>/hp.db`) or
    /// `postgres://USER:PASSWORD@HOST:PORT/DATABASE`, which several replicas share.
    #[arg(long, env = "HP_DATABASE")]
    pub database: Option<String>,
    /// Connections to PostgreSQL this process opens at most.
    #[arg(
        long,
        env = "HP_DATABASE_MAX_CONNECTIONS",
        default_value_t = defaults::DATABASE_MAX_CONNECTIONS
    )]
    pub database_max_connections: u32,
    /// Seconds a server starting while its database does not answer (it restarts with the
    /// machine) waits for it, trying again every second, before it gives up.
    #[arg(long, env = "HP_DATABASE_WAIT_SECS", default_value_t = defaults::DATABASE_WAIT.as_secs())]
    pub database_wait_secs: u64,
    /// What this process does: `all` (API and training), `api` (HTTP only), `worker`
    /// (training; HTTP serves /healthz, /readyz and /metrics).
    #[arg(long, env = "HP_ROLE", value_enum, default_value_t = Role::All)]
    pub role: Role,
    /// Seconds a running job's lease lasts unrenewed: after a replica dies, another takes
    /// its job over this long after its last renewal.
    #[arg(long, env = "HP_JOB_LEASE_SECS", default_value_t = defaults::JOB_LEASE.as_secs())]
    pub job_lease_secs: u64,
    /// Training workers (each trains one job at a time).
    #[arg(long, env = "HP_WORKERS", default_value_t = defaults::WORKERS)]
    pub workers: usize,
    /// libtorch intra-op threads (0: libtorch's default).
    #[arg(long, env = "HP_TORCH_THREADS", default_value_t = defaults::TORCH_THREADS)]
    pub torch_threads: usize,
    /// Bearer token every /v1 route requires (none: no auth).
    #[arg(long, env = "HP_API_TOKEN", hide_env_values = true)]
    pub api_token: Option<String>,
    /// Allowed CORS origins, comma-separated (`*`: any; empty: no CORS).
    #[arg(long, env = "HP_CORS_ORIGINS", value_delimiter = ',', default_value = "")]
    pub cors_origins: Vec<String>,
    /// Largest request body, bytes.
    #[arg(long, env = "HP_MAX_BODY_BYTES", default_value_t = defaults::MAX_BODY_BYTES)]
    pub max_body_bytes: usize,
    /// Largest mesh (OBJ), bytes.
    #[arg(long, env = "HP_MAX_MESH_BYTES", default_value_t = defaults::MAX_MESH_BYTES)]
    pub max_mesh_bytes: u64,
    /// Most triangles in a mesh.
    #[arg(long, env = "HP_MAX_MESH_FACES", default_value_t = defaults::MAX_MESH_FACES)]
    pub max_mesh_faces: usize,
    /// Largest sketch, bytes.
    #[arg(long, env = "HP_MAX_SKETCH_BYTES", default_value_t = defaults::MAX_SKETCH_BYTES)]
    pub max_sketch_bytes: u64,
    /// Per-request timeout, seconds.
    #[arg(
        long,
        env = "HP_REQUEST_TIMEOUT_SECS",
        default_value_t = defaults::REQUEST_TIMEOUT.as_secs()
    )]
    pub request_timeout_secs: u64,
    /// Renders computed at the same time (more wait).
    #[arg(long, env = "HP_RENDER_CONCURRENCY", default_value_t = defaults::RENDER_CONCURRENCY)]
    pub render_concurrency: usize,
    /// Camera fits, model imports and training-job cost estimates run at once, in slots of
    /// their own (renders keep theirs); one that would wait past the request timeout is
    /// refused with 429 and `Retry-After`.
    #[arg(
        long,
        env = "HP_LONG_WORK_CONCURRENCY",
        default_value_t = defaults::LONG_WORK_CONCURRENCY
    )]
    pub long_work_concurrency: usize,
    /// Raster sketches (PNG, JPEG) vectorized at once; one that would wait past the request
    /// timeout is refused with 429 and `Retry-After`.
    #[arg(long, env = "HP_RASTER_CONCURRENCY", default_value_t = defaults::RASTER_CONCURRENCY)]
    pub raster_concurrency: usize,
    /// Bytes raster sketches may hold together while vectorized: each reserves its bound
    /// (from its header) first, and one that finds too little free is refused with 429. Also
    /// the most one picture may need (413 beyond).
    #[arg(long, env = "HP_RASTER_MEMORY_BYTES", default_value_t = defaults::RASTER_MEMORY_BYTES)]
    pub raster_memory_bytes: u64,
    /// Loaded models kept for renders.
    #[arg(long, env = "HP_MODEL_CACHE", default_value_t = defaults::MODEL_CACHE)]
    pub model_cache: usize,
    /// Prepared meshes kept for renders.
    #[arg(long, env = "HP_MESH_CACHE", default_value_t = defaults::MESH_CACHE)]
    pub mesh_cache: usize,
    /// Bytes of loaded models kept (weights, embedded mesh prepared, sketch).
    #[arg(long, env = "HP_MODEL_CACHE_BYTES", default_value_t = defaults::MODEL_CACHE_BYTES)]
    pub model_cache_bytes: usize,
    /// Bytes of prepared meshes kept (about 300 per face).
    #[arg(long, env = "HP_MESH_CACHE_BYTES", default_value_t = defaults::MESH_CACHE_BYTES)]
    pub mesh_cache_bytes: usize,
    /// Bytes of rendered responses kept (LRU by ETag), so a repeated view is a lookup (0:
    /// none).
    #[arg(long, env = "HP_OUTPUT_CACHE_BYTES", default_value_t = defaults::OUTPUT_CACHE_BYTES)]
    pub output_cache_bytes: usize,
    /// Jobs the queue holds at most (over every replica of the database); a job submitted to
    /// a full queue is refused with 429 and `Retry-After`.
    #[arg(long, env = "HP_MAX_QUEUED_JOBS", default_value_t = defaults::MAX_QUEUED_JOBS)]
    pub max_queued_jobs: i64,
    /// Starts of a job before one interrupted by crashes is failed.
    #[arg(long, env = "HP_MAX_ATTEMPTS", default_value_t = defaults::MAX_ATTEMPTS)]
    pub max_attempts: i64,
    /// Log format on stderr (filter with RUST_LOG); text is coloured only on a terminal.
    #[arg(long, env = "HP_LOG_FORMAT", value_enum, default_value_t = LogFormat::Text)]
    pub log_format: LogFormat,

    // Training jobs' worker processes and lifecycle.
    /// MiB a job's worker process may keep resident; above it the job fails (0: no limit).
    #[arg(long, env = "HP_JOB_MEMORY_LIMIT_MB", default_value_t = defaults::JOB_MEMORY_LIMIT_MB)]
    pub job_memory_limit_mb: u64,
    /// Seconds one run of a job may take; past it the job fails (0: no limit).
    #[arg(
        long,
        env = "HP_JOB_TIME_LIMIT_SECS",
        default_value_t = defaults::JOB_TIME_LIMIT.as_secs()
    )]
    pub job_time_limit_secs: u64,
    /// Seconds a job's worker process may go without reporting progress (stopped, hung): past
    /// it the process is killed, the lease no longer renewed, and the job goes back to the
    /// queue (the run counts as an attempt).
    #[arg(
        long,
        env = "HP_WORKER_SILENCE_SECS",
        default_value_t = defaults::WORKER_SILENCE.as_secs()
    )]
    pub worker_silence_secs: u64,
    /// Days ended jobs (succeeded, failed, cancelled) are kept; their models stay (0: forever).
    #[arg(long, env = "HP_JOB_RETENTION_DAYS", default_value_t = defaults::JOB_RETENTION_DAYS)]
    pub job_retention_days: u64,

    // Training jobs' estimated cost.
    /// Training jobs whose estimated work (one libtorch thread) is longer are refused with
    /// a 422, seconds.
    #[arg(long, env = "HP_MAX_TRAINING_SECONDS", default_value_t = defaults::MAX_TRAINING_SECONDS)]
    pub max_training_seconds: f64,
    /// Training jobs whose estimated peak memory is larger are refused with a 422, MiB.
    #[arg(
        long,
        env = "HP_MAX_TRAINING_MEMORY_MIB",
        default_value_t = defaults::MAX_TRAINING_MEMORY_MIB
    )]
    pub max_training_memory_mib: u64,

    // HTTP hardening (connections, metrics, retries).
    /// Connections open at once (lowered to fit the file-descriptor limit).
    #[arg(long, env = "HP_MAX_CONNECTIONS", default_value_t = defaults::MAX_CONNECTIONS)]
    pub max_connections: usize,
    /// Seconds a client has to send a request's headers.
    #[arg(
        long,
        env = "HP_HEADER_READ_TIMEOUT_SECS",
        default_value_t = defaults::HEADER_READ_TIMEOUT.as_secs()
    )]
    pub header_read_timeout_secs: u64,
    /// Bearer token /metrics requires (none: the API token, if any).
    #[arg(long, env = "HP_METRICS_TOKEN", hide_env_values = true)]
    pub metrics_token: Option<String>,
    /// Seconds an Idempotency-Key and its first response are remembered.
    #[arg(
        long,
        env = "HP_IDEMPOTENCY_TTL_SECS",
        default_value_t = defaults::IDEMPOTENCY_TTL.as_secs()
    )]
    pub idempotency_ttl_secs: u64,
    /// Seconds a training job's event stream stays open at most (then `event: timeout`).
    #[arg(
        long,
        env = "HP_MAX_EVENT_STREAM_SECS",
        default_value_t = defaults::MAX_EVENT_STREAM.as_secs()
    )]
    pub max_event_stream_secs: u64,
}

/// `serve --log-format`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum LogFormat {
    /// One human-readable line per event.
    Text,
    /// One JSON object per event.
    Json,
}

impl TryFrom<ServeArgs> for ServiceConfig {
    type Error = ConfigError;

    /// The flags as a configuration: durations from their seconds (timeouts at least one
    /// second), empty tokens and origins dropped, then every value checked.
    fn try_from(args: ServeArgs) -> Result<Self, ConfigError> {
        let config = ServiceConfig {
            listen: args.listen,
            data_dir: args.data_dir,
            database: args.database,
            database_max_connections: args.database_max_connections,
            database_wait: Duration::from_secs(args.database_wait_secs),
            role: args.role,
            job_lease: Duration::from_secs(args.job_lease_secs),
            workers: args.workers,
            torch_threads: args.torch_threads,
            api_token: args.api_token.filter(|t| !t.is_empty()),
            cors_origins: args
                .cors_origins
                .into_iter()
                .map(|o| o.trim().to_string())
                .filter(|o| !o.is_empty())
                .collect(),
            max_body_bytes: args.max_body_bytes,
            max_mesh_bytes: args.max_mesh_bytes,
            max_mesh_faces: args.max_mesh_faces,
            max_sketch_bytes: args.max_sketch_bytes,
            request_timeout: Duration::from_secs(args.request_timeout_secs.max(1)),
            render_concurrency: args.render_concurrency,
            long_work_concurrency: args.long_work_concurrency,
            raster_concurrency: args.raster_concurrency,
            raster_memory_bytes: args.raster_memory_bytes,
            model_cache: args.model_cache,
            mesh_cache: args.mesh_cache,
            model_cache_bytes: args.model_cache_bytes,
            mesh_cache_bytes: args.mesh_cache_bytes,
            output_cache_bytes: args.output_cache_bytes,
            max_attempts: args.max_attempts,
            max_queued_jobs: args.max_queued_jobs,
            job_memory_limit_mb: args.job_memory_limit_mb,
            job_time_limit: Duration::from_secs(args.job_time_limit_secs),
            worker_silence: Duration::from_secs(args.worker_silence_secs),
            job_retention_days: args.job_retention_days,
            max_training_seconds: args.max_training_seconds,
            max_training_memory_mib: args.max_training_memory_mib,
            max_connections: args.max_connections,
            header_read_timeout: Duration::from_secs(args.header_read_timeout_secs.max(1)),
            metrics_token: args.metrics_token.filter(|t| !t.is_empty()),
            idempotency_ttl: Duration::from_secs(args.idempotency_ttl_secs.max(1)),
            max_event_stream: Duration::from_secs(args.max_event_stream_secs.max(1)),
        };
        config.check()?;
        Ok(config)
    }
}

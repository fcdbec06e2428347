//! The HTTP service (SPEC §11): a thin shell over the library. Handlers ([`routes`]) parse
//! requests and call [`crate::api`] and the store ([`store`], SQLite via sqlx); training
//! jobs run on dedicated worker threads ([`worker`]), renders on the blocking pool behind a
//! semaphore, so a render never waits behind training. Errors map to problem+json once
//! ([`error`]).

pub mod cache;
pub mod error;
pub mod metrics;
pub mod resources;
pub mod routes;
pub mod store;
pub mod worker;

use std::collections::HashMap;
use std::net::SocketAddr;
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use sqlx::SqlitePool;
use tokio::sync::{Notify, Semaphore};

use crate::io::mesh::MeshLimits;
use crate::io::sketch::SketchLimits;

/// Everything that configures a server (CLI flags / `HP_*` env, see `cli::ServeArgs`).
#[derive(Debug, Clone)]
pub struct ServiceConfig {
    pub listen: String,
    pub data_dir: PathBuf,
    /// sqlx SQLite URL; default `sqlite://<data_dir>/hp.db`.
    pub database: Option<String>,
    pub workers: usize,
    pub torch_threads: usize,
    pub api_token: Option<String>,
    /// Allowed CORS origins; `*` allows any; empty: no CORS headers.
    pub cors_origins: Vec<String>,
    pub max_body_bytes: usize,
    pub max_mesh_bytes: u64,
    pub max_mesh_faces: usize,
    pub max_sketch_bytes: u64,
    pub request_timeout: Duration,
    pub render_concurrency: usize,
    pub model_cache: usize,
    pub mesh_cache: usize,
    pub max_attempts: i64,
}

impl Default for ServiceConfig {
    fn default() -> Self {
        Self {
            listen: "127.0.0.1:8080".into(),
            data_dir: PathBuf::from("data"),
            database: None,
            workers: 1,
            torch_threads: 1,
            api_token: None,
            cors_origins: Vec::new(),
            max_body_bytes: 64 * 1024 * 1024,
            max_mesh_bytes: 48 * 1024 * 1024,
            max_mesh_faces: 1_000_000,
            max_sketch_bytes: 16 * 1024 * 1024,
            request_timeout: Duration::from_secs(30),
            render_concurrency: 4,
            model_cache: 16,
            mesh_cache: 16,
            max_attempts: 3,
        }
    }
}

impl ServiceConfig {
    pub fn mesh_limits(&self) -> MeshLimits {
        MeshLimits { max_bytes: self.max_mesh_bytes, max_faces: self.max_mesh_faces }
    }

    pub fn sketch_limits(&self) -> SketchLimits {
        SketchLimits { max_bytes: self.max_sketch_bytes, ..SketchLimits::default() }
    }
}

#[derive(Debug, thiserror::Error)]
pub enum StartError {
    #[error("data directory {path}: {source}")]
    DataDir { path: String, source: std::io::Error },
    #[error("database {url}: {source}")]
    Database { url: String, source: sqlx::Error },
    #[error("database {url}: migrations: {source}")]
    Migrate { url: String, source: sqlx::migrate::MigrateError },
    #[error("cannot listen on {addr}: {source}")]
    Listen { addr: String, source: std::io::Error },
    #[error("{0}")]
    Config(String),
    #[error("server: {0}")]
    Serve(std::io::Error),
}

/// Shared by handlers and workers.
pub struct AppState {
    pub config: ServiceConfig,
    pub db: SqlitePool,
    pub metrics: metrics::Metrics,
    pub cache: cache::RenderCache,
    pub render_slots: Semaphore,
    /// Wakes idle workers when a job is queued (and on shutdown).
    pub job_added: Notify,
    pub shutting_down: AtomicBool,
    /// Cancellation flags of running jobs, by job id.
    pub running: std::sync::Mutex<HashMap<String, Arc<AtomicBool>>>,
}

impl AppState {
    pub fn is_shutting_down(&self) -> bool {
        self.shutting_down.load(Ordering::SeqCst)
    }
}

/// Starts the server and runs until SIGTERM or Ctrl-C. Prints the address it listens on
/// (and where its API description is) on stdout once it accepts connections.
pub async fn serve(config: ServiceConfig) -> Result<(), StartError> {
    std::fs::create_dir_all(&config.data_dir).map_err(|source| StartError::DataDir {
        path: config.data_dir.display().to_string(),
        source,
    })?;
    let url = config
        .database
        .clone()
        .unwrap_or_else(|| format!("sqlite://{}", config.data_dir.join("hp.db").display()));
    let db = store::open(&url).await.map_err(|e| match e {
        StoreOpenError::Db(source) => StartError::Database { url: url.clone(), source },
        StoreOpenError::Migrate(source) => StartError::Migrate { url: url.clone(), source },
    })?;
    let (requeued, failed) = store::recover_interrupted(&db, config.max_attempts)
        .await
        .map_err(|source| StartError::Database { url: url.clone(), source })?;
    if requeued + failed > 0 {
        tracing::warn!(requeued, failed, "recovered jobs interrupted by a crash");
    }
    if config.torch_threads > 0 {
        // This thread's count; training and render threads set their own (OpenMP's is
        // per thread).
        tch::set_num_threads(config.torch_threads as i32);
    }
    if config.workers == 0 || config.render_concurrency == 0 {
        return Err(StartError::Config(
            "--workers and --render-concurrency must be at least 1".into(),
        ));
    }
    let listener = tokio::net::TcpListener::bind(&config.listen)
        .await
        .map_err(|source| StartError::Listen { addr: config.listen.clone(), source })?;
    let addr: SocketAddr = listener
        .local_addr()
        .map_err(|source| StartError::Listen { addr: config.listen.clone(), source })?;
    let state = Arc::new(AppState {
        cache: cache::RenderCache::new(config.model_cache, config.mesh_cache),
        render_slots: Semaphore::new(config.render_concurrency),
        metrics: metrics::Metrics::default(),
        job_added: Notify::new(),
        shutting_down: AtomicBool::new(false),
        running: std::sync::Mutex::new(HashMap::new()),
        db,
        config,
    });
    let workers: Vec<_> =
        (0..state.config.workers).map(|k| tokio::spawn(worker::run(state.clone(), k))).collect();
    let app = routes::router(state.clone())?;
    tracing::info!(%addr, database = %url, workers = state.config.workers, "listening");
    println!(
        "human-perspective: listening on http://{addr} (API description: http://{addr}/openapi.yaml; database {url})"
    );
    use std::io::Write as _;
    let _ = std::io::stdout().flush();
    let shutdown_state = state.clone();
    axum::serve(listener, app)
        .with_graceful_shutdown(async move {
            shutdown_signal().await;
            tracing::info!(
                "shutting down: no new connections; the running job goes back to the queue"
            );
            shutdown_state.shutting_down.store(true, Ordering::SeqCst);
            shutdown_state.job_added.notify_waiters();
        })
        .await
        .map_err(StartError::Serve)?;
    for w in workers {
        // A worker re-queues its job within one training iteration; don't hang forever.
        let _ = tokio::time::timeout(Duration::from_secs(60), w).await;
    }
    state.db.close().await;
    Ok(())
}

pub use store::OpenError as StoreOpenError;

async fn shutdown_signal() {
    let ctrl_c = async {
        let _ = tokio::signal::ctrl_c().await;
    };
    #[cfg(unix)]
    let term = async {
        match tokio::signal::unix::signal(tokio::signal::unix::SignalKind::terminate()) {
            Ok(mut s) => {
                s.recv().await;
            }
            Err(_) => std::future::pending::<()>().await,
        }
    };
    #[cfg(not(unix))]
    let term = std::future::pending::<()>();
    tokio::select! {
        _ = ctrl_c => {}
        _ = term => {}
    }
}

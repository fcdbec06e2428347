//! The HTTP service (SPEC §11): a thin shell over the library. Handlers ([`routes`]) parse
//! requests and call [`crate::api`] and the store ([`store`]: SQLite, or PostgreSQL shared by
//! several replicas); training jobs run on dedicated worker threads ([`worker`]), renders on
//! the blocking pool behind a semaphore, so a render never waits behind training. A process's
//! [`Role`] says which of the two it does. Errors map to problem+json once ([`error`]).
//! [`ServiceConfig`] and its [`defaults`] configure a server; [`metrics`] is `/metrics`;
//! [`events`] streams a training job's progress (Server-Sent Events, read from the store, so
//! from any replica); [`studio`] is the web page at `/`; [`healthcheck`] is the client the
//! `healthcheck` command (a container's health check) runs against `/healthz`.

pub mod cache;
mod config;
pub mod connections;
pub mod error;
pub mod events;
pub mod healthcheck;
pub mod metrics;
pub mod resources;
pub mod routes;
pub mod share;
pub mod store;
pub mod studio;
pub mod worker;

use std::collections::HashMap;
use std::net::SocketAddr;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::Duration;

use tokio::sync::{Notify, Semaphore};

use crate::cancel::CancelFlag;

pub use config::{ConfigError, LogFormat, Role, ServeArgs, ServiceConfig, defaults};

/// Why a server did not start, or stopped with an error.
#[derive(Debug, thiserror::Error)]
pub enum StartError {
    /// The data directory cannot be created.
    #[error("data directory {path}: {source}")]
    DataDir {
        /// The directory.
        path: String,
        /// The filesystem's error.
        source: std::io::Error,
    },
    /// The database cannot be opened or read.
    #[error("database {url}: {source}")]
    Database {
        /// Its sqlx URL.
        url: String,
        /// sqlx's error.
        source: sqlx::Error,
    },
    /// The database's schema cannot be brought up to date.
    #[error("database {url}: migrations: {source}")]
    Migrate {
        /// Its sqlx URL.
        url: String,
        /// The failed migration's error.
        source: sqlx::migrate::MigrateError,
    },
    /// The address cannot be bound.
    #[error("cannot listen on {addr}: {source}")]
    Listen {
        /// The address asked for.
        addr: String,
        /// The socket's error (address in use, not permitted, not an address).
        source: std::io::Error,
    },
    /// A configuration value is out of range.
    #[error("{0}")]
    Config(String),
    /// The metrics registry refused a metric (a programming error).
    #[error("metrics: {0}")]
    Metrics(#[from] prometheus::Error),
    /// The server failed while running.
    #[error("server: {0}")]
    Serve(std::io::Error),
}

/// Shared by handlers and workers.
pub struct AppState {
    /// The configuration the server started with.
    pub config: ServiceConfig,
    /// The store (SQLite or PostgreSQL).
    pub store: store::Store,
    /// This process's name in job leases and attempts.
    pub replica: worker::ReplicaName,
    /// Request counters and histograms for `/metrics`.
    pub metrics: metrics::Metrics,
    /// Loaded models, prepared meshes and rendered outputs for renders.
    pub cache: cache::RenderCache,
    /// Render permits (`render_concurrency`); renders beyond them wait. A render's work
    /// (mesh preparation, model loading, drawing) holds one until it has stopped.
    pub render_slots: Arc<Semaphore>,
    /// Wakes idle workers when a job is queued (and on shutdown).
    pub job_added: Notify,
    /// Set once by the shutdown signal; see [`AppState::is_shutting_down`].
    pub shutting_down: AtomicBool,
    /// The jobs this process is running (their run directories are not stale).
    pub running: std::sync::Mutex<std::collections::HashSet<String>>,
    /// Cancellation flags of the renders in flight, raised on shutdown.
    pub renders: InFlight,
    /// Whether this process's training workers can take jobs (`/readyz`).
    pub worker_health: worker::WorkerHealth,
    /// The event streams open, bounded below the connection cap.
    pub event_streams: events::StreamSlots,
    /// Slots of the long synchronous work (camera fits, model imports, training-job cost
    /// estimates), apart from the render slots so that it never starves renders.
    pub long_work: share::WorkShare,
    /// Slots and memory of raster sketches being vectorized.
    pub raster_work: share::RasterShare,
}

/// Cancellation flags of work in flight (renders), so a shutdown can stop them all.
#[derive(Default)]
pub struct InFlight {
    next_id: AtomicU64,
    flags: std::sync::Mutex<HashMap<u64, CancelFlag>>,
}

impl InFlight {
    fn flags(&self) -> std::sync::MutexGuard<'_, HashMap<u64, CancelFlag>> {
        // Flags are inserted and removed whole: a poisoned map is still consistent.
        self.flags.lock().unwrap_or_else(|p| p.into_inner())
    }

    /// Tracks `flag` until the guard is dropped.
    pub fn register(&self, flag: &CancelFlag) -> InFlightGuard<'_> {
        let id = self.next_id.fetch_add(1, Ordering::Relaxed);
        self.flags().insert(id, flag.clone());
        InFlightGuard(self, id)
    }

    /// Raises every tracked flag; returns how many there were.
    pub fn cancel_all(&self) -> usize {
        let flags = self.flags();
        for flag in flags.values() {
            flag.cancel();
        }
        flags.len()
    }
}

/// Stops tracking a flag of [`InFlight`] when dropped.
pub struct InFlightGuard<'a>(&'a InFlight, u64);

impl Drop for InFlightGuard<'_> {
    fn drop(&mut self) {
        self.0.flags().remove(&self.1);
    }
}

impl AppState {
    /// Whether SIGTERM / Ctrl-C arrived: workers stop and put their job back.
    pub fn is_shutting_down(&self) -> bool {
        self.shutting_down.load(Ordering::SeqCst)
    }

    /// The shutdown signal's work: refuse new work and work waiting for a slot, stop renders
    /// in flight, wake workers
    /// (they stop and put their job back), and log what it stopped: the work cancelled, and
    /// the jobs this process was running, if any.
    fn begin_shutdown(&self) {
        self.shutting_down.store(true, Ordering::SeqCst);
        // Renders waiting for a slot are refused (503) now rather than when a slot frees:
        // the slot's holder may not stop within the shutdown grace.
        self.render_slots.close();
        self.long_work.close();
        self.raster_work.close();
        let cancelled = self.renders.cancel_all();
        self.job_added.notify_waiters();
        let mut jobs: Vec<String> =
            self.running.lock().unwrap_or_else(|p| p.into_inner()).iter().cloned().collect();
        jobs.sort();
        let training = match jobs.as_slice() {
            [] if self.config.role.trains() => "no training job running".to_string(),
            [] => "this replica trains nothing".to_string(),
            [one] => format!("training job {one} stopping: it goes back to the queue"),
            many => {
                format!("training jobs {} stopping: they go back to the queue", many.join(", "))
            }
        };
        let work = match cancelled {
            0 => String::new(),
            1 => "; the work of 1 request in flight cancelled (it answers 503)".to_string(),
            n => format!("; the work of {n} requests in flight cancelled (they answer 503)"),
        };
        tracing::info!(
            cancelled,
            running_jobs = jobs.len(),
            "shutting down: no new connections{work}; {training}"
        );
    }
}

/// Opens the store; a database that does not answer (it is restarting too) is tried again
/// every second for `wait`.
async fn open_store(
    url: &str,
    shown_url: &str,
    options: &store::OpenOptions,
    wait: Duration,
) -> Result<store::Store, StartError> {
    let deadline = std::time::Instant::now() + wait;
    loop {
        match store::Store::open(url, options).await {
            Ok(store) => return Ok(store),
            Err(StoreOpenError::Db(e))
                if store::is_unavailable(&e) && std::time::Instant::now() < deadline =>
            {
                tracing::warn!(database = shown_url, error = %e, "the database does not answer yet; trying again");
                tokio::time::sleep(Duration::from_secs(1)).await;
            }
            Err(e) => {
                let url = shown_url.to_string();
                return Err(match e {
                    StoreOpenError::Scheme(_) => StartError::Config(e.to_string()),
                    StoreOpenError::Db(source) => StartError::Database { url, source },
                    StoreOpenError::Migrate(source) => StartError::Migrate { url, source },
                });
            }
        }
    }
}

/// What a piece of long work (a camera fit on a mesh of a few thousand faces) takes before
/// the server has measured its own.
const LONG_WORK_TYPICAL: Duration = Duration::from_secs(3);

/// What vectorizing a raster sketch (a scan of a few megapixels) takes before the server has
/// measured its own.
const RASTER_WORK_TYPICAL: Duration = Duration::from_secs(1);

/// Starts the server and runs until SIGTERM or Ctrl-C. Prints the address it listens on
/// (and where its API description is) on stdout once it accepts connections.
pub async fn serve(config: ServiceConfig) -> Result<(), StartError> {
    config.check().map_err(|e| StartError::Config(e.to_string()))?;
    std::fs::create_dir_all(&config.data_dir).map_err(|source| StartError::DataDir {
        path: config.data_dir.display().to_string(),
        source,
    })?;
    let url = config
        .database
        .clone()
        .unwrap_or_else(|| format!("sqlite://{}", config.data_dir.join("hp.db").display()));
    let shown_url = store::redacted_url(&url);
    let options = store::OpenOptions { max_connections: config.database_max_connections };
    let store = open_store(&url, &shown_url, &options, config.database_wait).await?;
    if config.torch_threads > 0 {
        // This thread's count; training and render threads set their own (OpenMP's is
        // per thread).
        tch::set_num_threads(config.torch_threads as i32);
    }
    let fd_limit = connections::fd_limit();
    let limits = connections::Limits {
        max_connections: connections::connection_cap(config.max_connections, fd_limit),
        header_read_timeout: config.header_read_timeout,
    };
    if limits.max_connections < config.max_connections {
        tracing::warn!(
            max_connections = limits.max_connections,
            fd_limit,
            "--max-connections lowered to fit the open-files limit"
        );
    }
    let listener = tokio::net::TcpListener::bind(&config.listen)
        .await
        .map_err(|source| StartError::Listen { addr: config.listen.clone(), source })?;
    let addr: SocketAddr = listener
        .local_addr()
        .map_err(|source| StartError::Listen { addr: config.listen.clone(), source })?;
    let state = Arc::new(AppState {
        cache: cache::RenderCache::new(cache::CacheBounds {
            models: config.model_cache,
            model_bytes: config.model_cache_bytes,
            meshes: config.mesh_cache,
            mesh_bytes: config.mesh_cache_bytes,
            output_bytes: config.output_cache_bytes,
        }),
        render_slots: Arc::new(Semaphore::new(config.render_concurrency)),
        metrics: metrics::Metrics::new()?,
        job_added: Notify::new(),
        shutting_down: AtomicBool::new(false),
        running: std::sync::Mutex::new(std::collections::HashSet::new()),
        renders: InFlight::default(),
        worker_health: worker::WorkerHealth::default(),
        event_streams: events::StreamSlots::for_connections(limits.max_connections),
        long_work: share::WorkShare::new(config.long_work_concurrency, LONG_WORK_TYPICAL),
        raster_work: share::RasterShare::new(
            config.raster_concurrency,
            config.raster_memory_bytes,
            RASTER_WORK_TYPICAL,
        ),
        store,
        replica: worker::ReplicaName::of_this_process(),
        config,
    });
    let role = state.config.role;
    let workers: Vec<_> = if role.trains() {
        worker::take_over_dead_local_replicas(&state).await;
        (0..state.config.workers).map(|k| tokio::spawn(worker::run(state.clone(), k))).collect()
    } else {
        Vec::new()
    };
    tokio::spawn(worker::sweep(state.clone()));
    let app = routes::router(state.clone())?;
    let workers_count = workers.len();
    let studio = studio_url_for(addr, role);
    tracing::info!(
        %addr, database = %shown_url, role = role.as_str(), replica = %state.replica,
        workers = workers_count, studio = studio.as_deref().unwrap_or(""), "listening"
    );
    println!("{}", start_line(addr, studio.as_deref(), &shown_url, role, &state.replica));
    use std::io::Write as _;
    let _ = std::io::stdout().flush();
    let shutdown_state = state.clone();
    let signalled = Arc::new(std::sync::OnceLock::new());
    let signalled_at = signalled.clone();
    connections::serve_connections(listener, app, limits, async move {
        shutdown_signal().await;
        let _ = signalled_at.set(std::time::Instant::now());
        shutdown_state.begin_shutdown();
    })
    .await;
    for w in workers {
        // A worker re-queues its job within half a second (its process killed if need be);
        // don't hang forever.
        let _ = tokio::time::timeout(Duration::from_secs(60), w).await;
    }
    state.store.close().await;
    if let Some(at) = signalled.get() {
        tracing::info!(seconds = at.elapsed().as_secs_f64(), "stopped");
    }
    Ok(())
}

/// Where a browser finds the studio of a server listening on `addr` (a wildcard address is
/// reached on loopback): `None` for a role without it ([`Role::serves_api`]).
fn studio_url_for(addr: SocketAddr, role: Role) -> Option<String> {
    role.serves_api().then(|| {
        let mut reachable = addr;
        if addr.ip().is_unspecified() {
            reachable.set_ip(match addr {
                SocketAddr::V4(_) => std::net::Ipv4Addr::LOCALHOST.into(),
                SocketAddr::V6(_) => std::net::Ipv6Addr::LOCALHOST.into(),
            });
        }
        format!("http://{reachable}/")
    })
}

/// The line `serve` prints on stdout once it accepts connections: the address, the studio's
/// URL and the API description when this role serves them, the database, role and replica.
fn start_line(
    addr: SocketAddr,
    studio: Option<&str>,
    database: &str,
    role: Role,
    replica: &worker::ReplicaName,
) -> String {
    let serves = match studio {
        Some(studio) => {
            format!(" — the studio at {studio} (API description: http://{addr}/openapi.yaml;")
        }
        None => " (probes and metrics only: /healthz, /readyz, /metrics;".to_string(),
    };
    format!(
        "human-perspective: listening on http://{addr}{serves} database {database}; role {}, \
         replica {replica})",
        role.as_str()
    )
}

/// Why the store could not be opened (re-exported for [`serve`]'s callers).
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

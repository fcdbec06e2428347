//! Training workers. Each takes the oldest queued job from SQLite, trains on a dedicated OS
//! thread (never on the async runtime nor the blocking pool renders use), publishes
//! progress at most 4 times a second, and ends the job in one write: the model row and the
//! job's success in one transaction, or failed / cancelled / back to the queue.
//!
//! A job runs in two halves joined by `JobOutcome`: `execute` decides how the training ended
//! (today on a thread of this process), `settle` records it, whatever ran it.

use std::ops::ControlFlow;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use tokio::sync::oneshot;

use crate::api::{self, ApiError};
use crate::geometry::surface::{Surface, SurfaceParams};
use crate::io::camera::Camera;
use crate::io::mesh::parse_obj;
use crate::io::sketch::parse_sketch_sniffed;
use crate::learning::model_file::ModelMetadata;
use crate::learning::pipeline::TrainConfig;

use super::AppState;
use super::store::{self, ClaimedJob, JobEnd, NewModel};

/// How often running jobs' progress is written to the database.
const PROGRESS_INTERVAL: Duration = Duration::from_millis(250);

/// How long a worker waits after putting a job back because the store failed, so a broken
/// database does not spin it.
const STORE_RETRY_PAUSE: Duration = Duration::from_secs(1);

#[derive(Clone, Default)]
struct Snapshot {
    stage: String,
    fraction: f64,
    loss: f64,
    version: u64,
}

/// What a training run produced, as the store keeps it (plain data: no live tensors cross
/// this boundary).
struct Trained {
    /// The `.hpm` model file.
    hpm: Vec<u8>,
    /// The model's metadata, the store's queryable columns.
    metadata: ModelMetadata,
    /// The training sketch as stroke JSON in the training camera's image, for renders'
    /// sketch layer.
    sketch: Vec<u8>,
}

/// How a job's run ended — the boundary between running the training and recording it.
enum JobOutcome {
    /// Trained: store the model and mark the job succeeded.
    Trained(Box<Trained>),
    /// Stopped at a `DELETE`'s request.
    Cancelled,
    /// Stopped by a shutdown, or unable to start for a passing reason (the store failed):
    /// back to the queue, this start not counted.
    Interrupted,
    /// Cannot succeed (bad stored input, a training error, a panic); the reason is shown to
    /// the client.
    Failed(String),
}

/// Takes jobs until the server shuts down; `index` names the worker in logs.
pub async fn run(state: Arc<AppState>, index: usize) {
    tracing::info!(worker = index, "training worker started");
    while !state.is_shutting_down() {
        match store::claim_job(&state.db).await {
            Ok(Some(job)) => run_job(&state, job).await,
            Ok(None) => {
                tokio::select! {
                    _ = state.job_added.notified() => {}
                    _ = tokio::time::sleep(Duration::from_secs(2)) => {}
                }
            }
            Err(e) => {
                tracing::error!(worker = index, error = %e, "cannot read the job queue");
                tokio::time::sleep(Duration::from_secs(1)).await;
            }
        }
    }
    tracing::info!(worker = index, "training worker stopped");
}

async fn run_job(state: &Arc<AppState>, job: ClaimedJob) {
    let id = job.id.clone();
    tracing::info!(job = %id, attempt = job.attempts, "training job started");
    let (outcome, seconds) = execute(state, job).await;
    let retry_later = matches!(outcome, JobOutcome::Interrupted) && !state.is_shutting_down();
    settle(state, &id, outcome, seconds).await;
    if retry_later {
        tokio::time::sleep(STORE_RETRY_PAUSE).await;
    }
}

/// Runs a claimed job's training and says how it ended, with the seconds it trained (0 when
/// it never started).
async fn execute(state: &Arc<AppState>, job: ClaimedJob) -> (JobOutcome, f64) {
    let id = job.id.clone();
    let mesh_obj = match store::mesh_obj(&state.db, &job.mesh_id).await {
        Ok(Some(obj)) => obj,
        Ok(None) => {
            let reason = format!("mesh `{}` no longer exists", job.mesh_id);
            return (JobOutcome::Failed(reason), 0.0);
        }
        Err(e) => {
            tracing::error!(job = %id, error = %e, "cannot load the job's mesh; back to the queue");
            return (JobOutcome::Interrupted, 0.0);
        }
    };
    // A DELETE that came before this point left its flag here already.
    let cancel = match state.running.lock() {
        Ok(mut running) => running.entry(id.clone()).or_default().clone(),
        Err(_) => Arc::new(AtomicBool::new(false)),
    };
    let snapshot = Arc::new(Mutex::new(Snapshot::default()));
    let started = Instant::now();
    let report = spawn_training(state, job, mesh_obj, &cancel, &snapshot);
    let report = follow_progress(state, &id, &snapshot, report).await;
    let seconds = started.elapsed().as_secs_f64();
    if let Ok(mut running) = state.running.lock() {
        running.remove(&id);
    }
    (outcome(report, cancel.load(Ordering::SeqCst)), seconds)
}

/// The training's result, or its panic.
type TrainResult = std::thread::Result<Result<Trained, ApiError>>;

/// Starts the training on its own OS thread; the receiver gets its result (or nothing, if the
/// thread could not start).
fn spawn_training(
    state: &Arc<AppState>,
    job: ClaimedJob,
    mesh_obj: Vec<u8>,
    cancel: &Arc<AtomicBool>,
    snapshot: &Arc<Mutex<Snapshot>>,
) -> oneshot::Receiver<TrainResult> {
    let (tx, rx) = oneshot::channel();
    let (state, cancel, snapshot) = (state.clone(), cancel.clone(), snapshot.clone());
    let id = job.id.clone();
    let spawned = std::thread::Builder::new().name(format!("train-{id}")).spawn(move || {
        let result = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
            train_blocking(&job, &mesh_obj, &state, &cancel, &snapshot)
        }));
        let _ = tx.send(result);
    });
    if let Err(e) = spawned {
        tracing::error!(job = %id, error = %e, "cannot start a training thread");
    }
    rx
}

/// Writes the training's progress to the store (when it changed) until it reports.
async fn follow_progress(
    state: &AppState,
    id: &str,
    snapshot: &Mutex<Snapshot>,
    mut report: oneshot::Receiver<TrainResult>,
) -> ThreadReport {
    let mut tick = tokio::time::interval(PROGRESS_INTERVAL);
    let mut written = 0u64;
    loop {
        tokio::select! {
            r = &mut report => return r.ok(),
            _ = tick.tick() => {
                let s = snapshot.lock().map(|s| s.clone()).unwrap_or_default();
                if s.version != written {
                    written = s.version;
                    let stored = store::update_progress(&state.db, id, &s.stage, s.fraction, s.loss);
                    if let Err(e) = stored.await {
                        tracing::warn!(job = %id, error = %e, "cannot store progress");
                    }
                }
            }
        }
    }
}

/// What the training thread reported: `None` when it ended without a word, else whether it
/// panicked, else the training's result.
type ThreadReport = Option<TrainResult>;

/// Decides a run's outcome from its thread's report and whether a `DELETE` asked it to stop
/// (a stop nobody asked for is a shutdown's).
fn outcome(report: ThreadReport, cancel_requested: bool) -> JobOutcome {
    match report {
        Some(Ok(Ok(trained))) => JobOutcome::Trained(Box::new(trained)),
        Some(Ok(Err(ApiError::Cancelled))) if cancel_requested => JobOutcome::Cancelled,
        Some(Ok(Err(ApiError::Cancelled))) => JobOutcome::Interrupted,
        Some(Ok(Err(e))) => JobOutcome::Failed(e.to_string()),
        Some(Err(_panic)) => JobOutcome::Failed("internal error: training panicked".into()),
        None => JobOutcome::Failed("internal error: the training thread did not report".into()),
    }
}

/// Records how a job ended: the model and the job's success in one transaction, or the
/// job's end.
async fn settle(state: &AppState, id: &str, outcome: JobOutcome, seconds: f64) {
    let end = match outcome {
        JobOutcome::Trained(trained) => return store_model(state, id, &trained, seconds).await,
        JobOutcome::Cancelled => JobEnd::Cancelled,
        JobOutcome::Interrupted => JobEnd::Requeued,
        JobOutcome::Failed(ref reason) => JobEnd::Failed(reason),
    };
    finish(state, id, end, seconds).await;
}

async fn store_model(state: &AppState, id: &str, trained: &Trained, seconds: f64) {
    let model_id = uuid::Uuid::new_v4().to_string();
    let row = NewModel {
        id: &model_id,
        hpm: &trained.hpm,
        metadata: &trained.metadata,
        sketch: Some(&trained.sketch),
        job_id: Some(id),
    };
    match store::complete_job(&state.db, id, &row, seconds).await {
        Ok(true) => tracing::info!(job = %id, model = %model_id, seconds, "training job succeeded"),
        Ok(false) => {
            tracing::warn!(job = %id, "job stopped running before its model was stored; model dropped")
        }
        Err(e) => {
            tracing::error!(job = %id, error = %e, "cannot store the model");
            let reason = format!("cannot store the model: {e}");
            finish(state, id, JobEnd::Failed(&reason), seconds).await;
        }
    }
}

async fn finish(state: &AppState, id: &str, how: JobEnd<'_>, seconds: f64) {
    let label = match &how {
        JobEnd::Failed(reason) => format!("failed: {reason}"),
        JobEnd::Cancelled => "cancelled".into(),
        JobEnd::Requeued => "re-queued".into(),
    };
    match store::finish_job(&state.db, id, how, seconds).await {
        Ok(()) => tracing::info!(job = %id, "training job {label}"),
        Err(e) => tracing::error!(job = %id, error = %e, "cannot record that the job {label}"),
    }
}

/// Total iterations of a configuration's stages, for the 0–1 progress.
fn total_iterations(config: &TrainConfig) -> usize {
    let mut total = config.initial.iterations;
    if config.augmentation.enabled {
        total += config.augmentation.rounds.iter().map(|r| r.optim.iterations).sum::<usize>();
    }
    total.max(1)
}

/// The training itself, on the worker's thread: parse the stored inputs (they were
/// validated when the job was posted), train, return the output.
fn train_blocking(
    job: &ClaimedJob,
    mesh_obj: &[u8],
    state: &AppState,
    cancel: &AtomicBool,
    snapshot: &Mutex<Snapshot>,
) -> Result<Trained, ApiError> {
    let mut config = api::parse_train_config(job.config.as_bytes())?;
    // The server owns libtorch's thread count; a job's config cannot change it. Training
    // sets it on its own thread (OpenMP's count is per thread).
    config.threads = state.config.torch_threads;
    let camera = Camera::from_json_str(&job.camera)?;
    let mesh = parse_obj(mesh_obj, &state.config.mesh_limits())?;
    let sketch = parse_sketch_sniffed(&job.sketch, &state.config.sketch_limits())?
        .fit_to_image(camera.image, job.rescale_sketch)?;
    let surface = Surface::new(mesh, SurfaceParams::default());
    let total = total_iterations(&config) as f64;
    let (mut offset, mut stage_name, mut stage_len) = (0usize, String::new(), 0usize);
    let output = api::train_model(mesh_obj, &surface, &camera, &sketch, &config, &mut |p| {
        if p.stage != stage_name {
            offset += stage_len;
            stage_name = p.stage.to_string();
        }
        stage_len = p.iterations;
        if let Ok(mut s) = snapshot.lock() {
            s.stage = p.stage.to_string();
            s.fraction = ((offset + p.iteration) as f64 / total).min(0.99);
            s.loss = p.loss.total;
            s.version += 1;
        }
        if cancel.load(Ordering::SeqCst) || state.is_shutting_down() {
            ControlFlow::Break(())
        } else {
            ControlFlow::Continue(())
        }
    })?;
    Ok(Trained {
        hpm: output.hpm,
        metadata: output.trained.metadata,
        sketch: sketch.to_json().to_string().into_bytes(),
    })
}

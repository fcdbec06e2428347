//! Training workers. Each claims a job from the queue the store keeps (shared by every
//! replica on PostgreSQL) and runs it in a worker process of its own (the same binary's
//! hidden `work-job` verb, [`child`]), supervised from a dedicated OS thread (never the async
//! runtime nor the blocking pool renders use). The job is held by a lease: every
//! `HEARTBEAT_INTERVAL` the worker renews it, writing the progress when it changed, and
//! learns whether a `DELETE` (sent to any replica) asked it to stop. A worker that cannot
//! renew in time, or finds that another replica took the job over, stops its run at the next
//! iteration and keeps nothing (`JobOutcome::LeaseLost`). The run ends in one write, fenced
//! by the lease: the model row and the job's success in one transaction, or failed /
//! cancelled / back to the queue.
//!
//! A worker process that aborts, is killed, or exceeds its memory (`--job-memory-limit-mb`)
//! or time (`--job-time-limit-secs`) limit fails its job with the reason, and the server
//! keeps serving: a child's crash is the job's failure, never retried. Only a *replica's*
//! death leaves a job `running`: its lease expires and any replica takes the job over
//! (`Store::claim_job`), until `--max-attempts` starts.
//!
//! A job runs in two halves joined by `JobOutcome`: `execute` decides how the run ended,
//! `settle` records it; the worker process itself is run and watched by `supervise`.
//! [`sweep`] deletes ended jobs past `--job-retention-days`.

pub mod child;
mod replica;
mod supervise;
mod sweep;

pub use replica::ReplicaName;
pub use sweep::sweep;

use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use tokio::sync::oneshot;

use self::supervise::{RunReport, spawn_supervisor};
use super::AppState;
use super::store::{self, ClaimedJob, JobEnd, Lease, LeaseCheck, NewModel, is_storage_full};
use crate::api::ModelMetadata;

/// How often a running job's lease is renewed (with its progress, when that changed).
const HEARTBEAT_INTERVAL: Duration = Duration::from_millis(250);

/// The longest a renewal goes without progress to write: the lease is renewed at least this
/// often, and a `DELETE` seen within it.
const RENEWAL_INTERVAL: Duration = Duration::from_secs(1);

/// How often an idle worker looks at the queue (a job queued on this replica wakes it at
/// once; one queued on another, or a lease expiring, is seen within this).
const QUEUE_POLL_INTERVAL: Duration = Duration::from_secs(1);

/// How long a worker waits after putting a job back because the store failed, so a broken
/// database does not spin it.
const STORE_RETRY_PAUSE: Duration = Duration::from_secs(1);

/// The latest progress the worker process reported, a count of its reports, and when the
/// last came.
#[derive(Clone, Default)]
struct Snapshot {
    progress: store::Progress,
    version: u64,
    heard: Option<Instant>,
}

impl Snapshot {
    /// How long the worker process has reported nothing: since its last report, or since
    /// `started` if it has made none.
    fn silent_for(&self, started: Instant) -> Duration {
        self.heard.unwrap_or(started).elapsed()
    }
}

/// Why a run must stop before it ends by itself, raised by the heartbeat.
#[derive(Default)]
struct StopFlags {
    /// A `DELETE` asked to.
    cancel: AtomicBool,
    /// The lease is lost: another replica took the job over, or it could not be renewed in
    /// time.
    lease_lost: AtomicBool,
}

impl StopFlags {
    fn raised(&self) -> bool {
        self.cancel.load(Ordering::SeqCst) || self.lease_lost.load(Ordering::SeqCst)
    }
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
    /// Stopped by a shutdown, or unable to start for a passing reason (the store or the
    /// disk failed): back to the queue, this start not counted.
    Interrupted,
    /// The lease was lost: whatever the run produced is dropped.
    LeaseLost,
    /// The worker process went silent and was killed: back to the queue, this start counted.
    Silent(String),
    /// Trained, but the disk had no room for the output: back to the queue, this start
    /// counted.
    NoSpace(String),
    /// Cannot succeed (bad stored input, a training error, the worker process crashed or
    /// exceeded a limit); the reason is shown to the client.
    Failed(String),
}

/// At a training replica's start: the running jobs of a replica that died on this machine (its
/// process is gone: the server this one restarts, killed) are taken over at once rather than
/// when their leases expire — a restart on one machine resumes its work right away.
pub async fn take_over_dead_local_replicas(state: &AppState) {
    let owners = match state.store.lease_owners().await {
        Ok(owners) => owners,
        Err(e) => {
            tracing::warn!(error = %e, "cannot read the running jobs' leases");
            return;
        }
    };
    let me = std::process::id();
    let dead = owners.into_iter().filter(|owner| {
        ReplicaName::parse(owner)
            .and_then(|owner| owner.local_pid(&state.replica))
            .is_some_and(|pid| pid != me && !Path::new("/proc").join(pid.to_string()).exists())
    });
    for owner in dead {
        match state.store.expire_leases_of(&owner).await {
            Ok(0) => {}
            Ok(jobs) => tracing::warn!(
                jobs, replica = %owner,
                "taking over the running jobs of a replica that died on this machine"
            ),
            Err(e) => tracing::warn!(error = %e, replica = %owner, "cannot expire a lease"),
        }
    }
}

/// Whether this process's training workers can take jobs, for `/readyz`: why they last could
/// not (the job queue unreadable, a job's inputs unwritable: a full disk), until they can
/// again (a claim finds the queue empty, or a job's inputs are written).
#[derive(Debug, Default)]
pub struct WorkerHealth {
    problem: Mutex<Option<String>>,
}

impl WorkerHealth {
    fn set(&self, problem: Option<String>) {
        // One value replaced whole: a poisoned lock still holds a consistent one.
        *self.problem.lock().unwrap_or_else(|p| p.into_inner()) = problem;
    }

    /// The workers cannot take jobs, for this reason.
    pub fn failing(&self, reason: String) {
        self.set(Some(reason));
    }

    /// The workers can take jobs.
    pub fn working(&self) {
        self.set(None);
    }

    /// Why the workers cannot take jobs, if they cannot.
    pub fn problem(&self) -> Option<String> {
        self.problem.lock().unwrap_or_else(|p| p.into_inner()).clone()
    }
}

/// Takes jobs until the server shuts down; `index` names the worker in logs.
pub async fn run(state: Arc<AppState>, index: usize) {
    tracing::info!(worker = index, replica = %state.replica, "training worker started");
    let lease_secs = state.config.job_lease.as_secs_f64();
    while !state.is_shutting_down() {
        let claimed = state
            .store
            .claim_job(state.replica.as_str(), lease_secs, state.config.max_attempts)
            .await;
        match claimed {
            Ok(Some(job)) => run_job(&state, job).await,
            Ok(None) => {
                state.worker_health.working();
                tokio::select! {
                    _ = state.job_added.notified() => {}
                    _ = tokio::time::sleep(QUEUE_POLL_INTERVAL) => {}
                }
            }
            Err(e) => {
                tracing::error!(worker = index, error = %e, "cannot read the job queue");
                state.worker_health.failing(format!("cannot read the job queue: {e}"));
                tokio::time::sleep(STORE_RETRY_PAUSE).await;
            }
        }
    }
    tracing::info!(worker = index, "training worker stopped");
}

/// A job registered in [`AppState::running`] from its claim until its run has ended (its run
/// directory removed): what a shutdown says it stops, and what the sweep leaves alone.
struct Running<'a>(&'a AppState, String);

impl<'a> Running<'a> {
    fn register(state: &'a AppState, id: &str) -> Self {
        state.running.lock().unwrap_or_else(|p| p.into_inner()).insert(id.to_string());
        Running(state, id.to_string())
    }
}

impl Drop for Running<'_> {
    fn drop(&mut self) {
        self.0.running.lock().unwrap_or_else(|p| p.into_inner()).remove(&self.1);
    }
}

async fn run_job(state: &Arc<AppState>, job: ClaimedJob) {
    let lease = job.lease(state.replica.as_str());
    tracing::info!(
        job = %lease.job_id, attempt = job.attempts, start = lease.start, "training job started"
    );
    let running = Running::register(state, &lease.job_id);
    let (outcome, seconds) = execute(state, &lease, job).await;
    drop(running);
    let retry_later = matches!(outcome, JobOutcome::Interrupted | JobOutcome::LeaseLost)
        && !state.is_shutting_down();
    settle(state, &lease, outcome, seconds).await;
    if retry_later {
        tokio::time::sleep(STORE_RETRY_PAUSE).await;
    }
}

/// Runs a claimed job's training and says how it ended, with the seconds it trained (0 when
/// it never started).
async fn execute(state: &Arc<AppState>, lease: &Lease, job: ClaimedJob) -> (JobOutcome, f64) {
    let id = job.id.clone();
    let mesh = match state.store.mesh_obj(&job.mesh_id).await {
        Ok(Some(mesh)) => mesh,
        Ok(None) => {
            let reason = format!("mesh `{}` no longer exists", job.mesh_id);
            return (JobOutcome::Failed(reason), 0.0);
        }
        Err(e) => {
            tracing::error!(job = %id, error = %e, "cannot load the job's mesh; back to the queue");
            return (JobOutcome::Interrupted, 0.0);
        }
    };
    let stop = Arc::new(StopFlags::default());
    let snapshot = Arc::new(Mutex::new(Snapshot::default()));
    let started = Instant::now();
    let report = spawn_supervisor(state, job, mesh, &stop, &snapshot);
    let report = heartbeat(state, lease, &snapshot, &stop, report).await;
    let seconds = started.elapsed().as_secs_f64();
    (outcome(report, &stop), seconds)
}

/// Renews the run's lease until the supervisor reports: every [`HEARTBEAT_INTERVAL`] when the
/// progress changed (written with it), else every [`RENEWAL_INTERVAL`]. Raises `stop.cancel`
/// when a `DELETE` asked, `stop.lease_lost` when another replica holds the job or the lease
/// went unrenewed for its whole length (the database did not answer: another replica may
/// take the job over from then on).
async fn heartbeat(
    state: &AppState,
    lease: &Lease,
    snapshot: &Mutex<Snapshot>,
    stop: &StopFlags,
    mut report: oneshot::Receiver<RunReport>,
) -> Option<RunReport> {
    let id = lease.job_id.as_str();
    let lease_length = state.config.job_lease;
    let mut tick = tokio::time::interval(HEARTBEAT_INTERVAL);
    let mut written = 0u64;
    // The claim renewed it last.
    let started = Instant::now();
    let mut renewed = started;
    loop {
        tokio::select! {
            r = &mut report => return r.ok(),
            _ = tick.tick() => {
                let s = snapshot.lock().map(|s| s.clone()).unwrap_or_default();
                let changed = s.version != written;
                // Renewed only while the worker process reports: a stopped or hung one loses
                // its lease, whatever its supervisor does.
                let silent = s.silent_for(started) > state.config.worker_silence;
                if silent || (!changed && renewed.elapsed() < RENEWAL_INTERVAL) {
                    continue;
                }
                let asked = Instant::now();
                let progress = changed.then_some(&s.progress);
                let renewal = state
                    .store
                    .renew_lease(lease, lease_length.as_secs_f64(), progress)
                    .await;
                match renewal {
                    Ok(LeaseCheck::Held { cancel_requested }) => {
                        renewed = asked;
                        written = s.version;
                        if cancel_requested && !stop.cancel.swap(true, Ordering::SeqCst) {
                            tracing::info!(job = %id, "cancellation requested; stopping");
                        }
                    }
                    Ok(LeaseCheck::Lost) => {
                        if !stop.lease_lost.swap(true, Ordering::SeqCst) {
                            tracing::warn!(
                                job = %id, start = lease.start,
                                "lost the job's lease (another replica holds it, or it ended); \
                                 stopping, the run's result will be dropped"
                            );
                        }
                    }
                    Err(e) => {
                        tracing::warn!(job = %id, error = %e, "cannot renew the job's lease");
                        if renewed.elapsed() >= lease_length
                            && !stop.lease_lost.swap(true, Ordering::SeqCst)
                        {
                            tracing::warn!(
                                job = %id,
                                "the lease went unrenewed for its whole length; stopping"
                            );
                        }
                    }
                }
            }
        }
    }
}

/// Decides a run's outcome from its supervisor's report and why the heartbeat stopped it (a
/// stop nobody asked for is a shutdown's). A lost lease drops even a trained result.
fn outcome(report: Option<RunReport>, stop: &StopFlags) -> JobOutcome {
    if stop.lease_lost.load(Ordering::SeqCst) {
        return JobOutcome::LeaseLost;
    }
    match report {
        Some(RunReport::Trained(trained)) => JobOutcome::Trained(trained),
        Some(RunReport::Stopped) if stop.cancel.load(Ordering::SeqCst) => JobOutcome::Cancelled,
        Some(RunReport::Stopped | RunReport::NotStarted) => JobOutcome::Interrupted,
        Some(RunReport::Failed(reason)) => JobOutcome::Failed(reason),
        Some(RunReport::Silent(reason)) => JobOutcome::Silent(reason),
        Some(RunReport::NoSpace(reason)) => JobOutcome::NoSpace(reason),
        None => JobOutcome::Failed("internal error: the job's supervisor did not report".into()),
    }
}

/// Records how a job ended: the model and the job's success in one transaction, or the
/// job's end — each fenced by the lease.
async fn settle(state: &AppState, lease: &Lease, outcome: JobOutcome, seconds: f64) {
    let end = match outcome {
        JobOutcome::Trained(trained) => return store_model(state, lease, &trained, seconds).await,
        JobOutcome::Cancelled => JobEnd::Cancelled,
        JobOutcome::Interrupted => JobEnd::Requeued,
        JobOutcome::LeaseLost => JobEnd::LeaseLost,
        JobOutcome::Failed(ref reason) => JobEnd::Failed(reason),
        JobOutcome::Silent(ref reason) => {
            JobEnd::Silent { reason, max_attempts: state.config.max_attempts }
        }
        JobOutcome::NoSpace(ref reason) => {
            JobEnd::StorageFull { reason, max_attempts: state.config.max_attempts }
        }
    };
    finish(state, lease, end, seconds).await;
}

async fn store_model(state: &AppState, lease: &Lease, trained: &Trained, seconds: f64) {
    let id = lease.job_id.as_str();
    let model_id = uuid::Uuid::new_v4().to_string();
    let row = NewModel {
        id: &model_id,
        hpm: &trained.hpm,
        metadata: &trained.metadata,
        sketch: Some(&trained.sketch),
        job_id: Some(id),
    };
    match state.store.complete_job(lease, &row, seconds).await {
        Ok(true) => tracing::info!(job = %id, model = %model_id, seconds, "training job succeeded"),
        Ok(false) => tracing::warn!(
            job = %id,
            "the job's lease no longer held (cancelled or taken over) before its model was \
             stored; model dropped"
        ),
        Err(e) => {
            tracing::error!(job = %id, error = %e, "cannot store the model");
            let reason = format!("cannot store the model: {e}");
            // A full database is the environment's fault, not the job's: it runs again.
            let end = if is_storage_full(&e) {
                JobEnd::StorageFull { reason: &reason, max_attempts: state.config.max_attempts }
            } else {
                JobEnd::Failed(&reason)
            };
            finish(state, lease, end, seconds).await;
        }
    }
}

async fn finish(state: &AppState, lease: &Lease, how: JobEnd<'_>, seconds: f64) {
    let id = lease.job_id.as_str();
    let label = match &how {
        JobEnd::Failed(reason) => format!("failed: {reason}"),
        JobEnd::Cancelled => "cancelled".into(),
        JobEnd::Requeued if state.is_shutting_down() => {
            "re-queued: the server is shutting down (this start not counted)".into()
        }
        JobEnd::Requeued => "re-queued".into(),
        JobEnd::LeaseLost => "re-queued after its lease went unrenewed".into(),
        JobEnd::Silent { reason, .. } | JobEnd::StorageFull { reason, .. } => {
            format!("re-queued (or failed, its attempts used up): {reason}")
        }
    };
    match state.store.finish_job(lease, how, seconds).await {
        Ok(true) => tracing::info!(job = %id, "training job {label}"),
        Ok(false) => {
            tracing::info!(job = %id, "the job's lease no longer held; its end not recorded")
        }
        Err(e) => tracing::error!(job = %id, error = %e, "cannot record that the job {label}"),
    }
}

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
//! `settle` records it. [`sweep`] deletes ended jobs past `--job-retention-days`.

pub mod child;
mod replica;

pub use replica::ReplicaName;

use std::io::{BufRead, BufReader, Write as _};
use std::os::unix::process::{CommandExt as _, ExitStatusExt as _};
use std::path::Path;
use std::process::{Command, ExitStatus, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use tokio::sync::oneshot;

use self::child::{Event, Settings};
use super::AppState;
use super::store::{self, ClaimedJob, JobEnd, Lease, LeaseCheck, NewModel};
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

/// How often the supervisor looks at its worker process (exit, stop requests, limits).
const SUPERVISE_INTERVAL: Duration = Duration::from_millis(100);

/// How long a worker process asked to stop (stdin closed) has before it is killed.
const STOP_GRACE: Duration = Duration::from_secs(2);

/// How long a worker process's death by a signal waits for the server's own shutdown flag:
/// a signal sent to the whole process group (a terminal's Ctrl-C, a service manager
/// stopping every process) is the server's stop, not the job's failure.
const SIGNAL_SHUTDOWN_WINDOW: Duration = Duration::from_secs(1);

/// Address space a worker process may reserve beyond its resident-memory limit: libtorch
/// and glibc reserve far more virtual memory than they touch (thread stacks, a malloc arena
/// per thread). Measured on spot with `--torch-threads 1`: 505 MiB of address space for
/// 161 MiB resident. So: a base, plus a share per libtorch thread.
const ADDRESS_SPACE_BASE_BYTES: u64 = 1 << 30;
/// See [`ADDRESS_SPACE_BASE_BYTES`]: per libtorch thread (stack and malloc arena: 64 MiB).
const ADDRESS_SPACE_PER_THREAD_BYTES: u64 = 128 << 20;

const MIB: u64 = 1 << 20;

/// The latest progress the worker process reported, and a count of its reports.
#[derive(Clone, Default)]
struct Snapshot {
    progress: store::Progress,
    version: u64,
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
                tokio::select! {
                    _ = state.job_added.notified() => {}
                    _ = tokio::time::sleep(QUEUE_POLL_INTERVAL) => {}
                }
            }
            Err(e) => {
                tracing::error!(worker = index, error = %e, "cannot read the job queue");
                tokio::time::sleep(STORE_RETRY_PAUSE).await;
            }
        }
    }
    tracing::info!(worker = index, "training worker stopped");
}

async fn run_job(state: &Arc<AppState>, job: ClaimedJob) {
    let lease = job.lease(state.replica.as_str());
    tracing::info!(
        job = %lease.job_id, attempt = job.attempts, start = lease.start, "training job started"
    );
    let (outcome, seconds) = execute(state, &lease, job).await;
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
    if let Ok(mut running) = state.running.lock() {
        running.insert(id.clone());
    }
    let stop = Arc::new(StopFlags::default());
    let snapshot = Arc::new(Mutex::new(Snapshot::default()));
    let started = Instant::now();
    let report = spawn_supervisor(state, job, mesh, &stop, &snapshot);
    let report = heartbeat(state, lease, &snapshot, &stop, report).await;
    let seconds = started.elapsed().as_secs_f64();
    if let Ok(mut running) = state.running.lock() {
        running.remove(&id);
    }
    (outcome(report, &stop), seconds)
}

/// How a worker process's run ended, as its supervisor saw it.
enum RunReport {
    /// Trained; the output read back.
    Trained(Box<Trained>),
    /// Stopped because the server asked (a `DELETE` or a shutdown).
    Stopped,
    /// The job failed, for this reason.
    Failed(String),
    /// The run could not be prepared for a passing reason (the disk); logged.
    NotStarted,
}

/// Starts the job's supervisor on its own OS thread; the receiver gets its report (or
/// nothing, if the thread could not start or panicked).
fn spawn_supervisor(
    state: &Arc<AppState>,
    job: ClaimedJob,
    mesh: (Vec<u8>, String),
    stop: &Arc<StopFlags>,
    snapshot: &Arc<Mutex<Snapshot>>,
) -> oneshot::Receiver<RunReport> {
    let (tx, rx) = oneshot::channel();
    let (state, stop, snapshot) = (state.clone(), stop.clone(), snapshot.clone());
    let id = job.id.clone();
    let spawned = std::thread::Builder::new().name(format!("job-{id}")).spawn(move || {
        let report = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
            supervise(&state, &job, &mesh, &stop, &snapshot)
        }));
        if let Ok(report) = report {
            let _ = tx.send(report);
        }
    });
    if let Err(e) = spawned {
        tracing::error!(job = %id, error = %e, "cannot start a supervisor thread");
    }
    rx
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
    let mut renewed = Instant::now();
    loop {
        tokio::select! {
            r = &mut report => return r.ok(),
            _ = tick.tick() => {
                let s = snapshot.lock().map(|s| s.clone()).unwrap_or_default();
                let changed = s.version != written;
                if !changed && renewed.elapsed() < RENEWAL_INTERVAL {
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
        None => JobOutcome::Failed("internal error: the job's supervisor did not report".into()),
    }
}

/// Writes a run's inputs into a fresh directory under `<data-dir>/work/` (removed when the
/// returned guard drops).
fn prepare(
    state: &AppState,
    job: &ClaimedJob,
    (mesh_obj, up_axis): &(Vec<u8>, String),
) -> std::io::Result<tempfile::TempDir> {
    let root = work_root(state);
    std::fs::create_dir_all(&root)?;
    let prefix = format!("{}.{}.", std::process::id(), job.id);
    let dir = tempfile::Builder::new().prefix(&prefix).tempdir_in(&root)?;
    let config = &state.config;
    let memory = config.job_memory_limit_mb.saturating_mul(MIB);
    // 0: libtorch's default, a thread per core.
    let threads = match config.torch_threads {
        0 => std::thread::available_parallelism().map_or(1, |n| n.get()),
        n => n,
    };
    let settings = Settings {
        rescale_sketch: job.rescale_sketch,
        torch_threads: config.torch_threads,
        max_mesh_bytes: config.max_mesh_bytes,
        max_mesh_faces: config.max_mesh_faces,
        max_sketch_bytes: config.max_sketch_bytes,
        address_space_bytes: if memory == 0 { 0 } else { address_space_limit(memory, threads) },
        up_axis: up_axis.clone(),
        other_views: job.other_views.len(),
    };
    let settings = serde_json::to_vec(&settings).map_err(std::io::Error::other)?;
    std::fs::write(dir.path().join(child::SETTINGS_FILE), settings)?;
    std::fs::write(dir.path().join(child::MESH_FILE), mesh_obj)?;
    std::fs::write(dir.path().join(child::SKETCH_FILE), &job.sketch)?;
    std::fs::write(dir.path().join(child::CAMERA_FILE), &job.camera)?;
    std::fs::write(dir.path().join(child::CONFIG_FILE), &job.config)?;
    for (i, view) in job.other_views.iter().enumerate() {
        let (sketch, camera) = child::other_view_files(i);
        std::fs::write(dir.path().join(sketch), &view.sketch)?;
        std::fs::write(dir.path().join(camera), &view.camera)?;
    }
    Ok(dir)
}

/// The `RLIMIT_AS` of a worker process allowed `memory` resident bytes with `threads`
/// libtorch threads.
fn address_space_limit(memory: u64, threads: usize) -> u64 {
    let per_thread = ADDRESS_SPACE_PER_THREAD_BYTES.saturating_mul(threads as u64);
    memory.saturating_add(ADDRESS_SPACE_BASE_BYTES).saturating_add(per_thread)
}

/// Where runs' directories live.
fn work_root(state: &AppState) -> std::path::PathBuf {
    state.config.data_dir.join("work")
}

/// What the supervisor saw of a worker process while it ran.
#[derive(Default)]
struct Watch {
    /// Why the supervisor killed it for a limit (the job's failure reason).
    limit_hit: Option<String>,
    /// When the server asked it to stop.
    stop_asked: Option<Instant>,
    /// The largest resident set seen, bytes.
    peak_rss: u64,
    /// The largest address space seen, bytes.
    peak_vm: u64,
}

/// Runs one job in a worker process and watches it until it exits: forwards its progress
/// to `snapshot`, stops it on a `DELETE`, a lost lease or a shutdown, kills it past its
/// limits.
fn supervise(
    state: &AppState,
    job: &ClaimedJob,
    mesh: &(Vec<u8>, String),
    stop: &StopFlags,
    snapshot: &Arc<Mutex<Snapshot>>,
) -> RunReport {
    let id = job.id.as_str();
    let dir = match prepare(state, job, mesh) {
        Ok(dir) => dir,
        Err(e) => {
            tracing::error!(job = %id, error = %e, "cannot write the job's inputs; back to the queue");
            return RunReport::NotStarted;
        }
    };
    let exe = match std::env::current_exe() {
        Ok(exe) => exe,
        Err(e) => return RunReport::Failed(format!("cannot find the worker program: {e}")),
    };
    let spawned = Command::new(exe)
        .arg("work-job")
        .arg(dir.path())
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        // Its own process group: a terminal's Ctrl-C reaches the server, which stops it.
        .process_group(0)
        .spawn();
    let mut process = match spawned {
        Ok(process) => process,
        Err(e) => return RunReport::Failed(format!("cannot start the worker process: {e}")),
    };
    let pid = process.id();
    tracing::info!(job = %id, pid, "worker process started");
    let events = process.stdout.take().and_then(|out| read_events(out, id, snapshot));
    let last_words = process.stderr.take().and_then(|err| forward_stderr(err, id.to_string(), pid));
    let mut stdin = process.stdin.take();
    let started = Instant::now();
    let limits =
        (state.config.job_memory_limit_mb.saturating_mul(MIB), state.config.job_time_limit);
    let mut watch = Watch::default();
    let status = loop {
        match process.try_wait() {
            Ok(Some(status)) => break Some(status),
            Ok(None) => {}
            Err(e) => {
                tracing::error!(job = %id, pid, error = %e, "cannot wait for the worker process");
                let _ = process.kill();
                break process.wait().ok();
            }
        }
        if watch.stop_asked.is_none() && (stop.raised() || state.is_shutting_down()) {
            // A line, then the end of the stream: the child stops at its next iteration.
            if let Some(mut pipe) = stdin.take() {
                let _ = writeln!(pipe, "stop");
            }
            watch.stop_asked = Some(Instant::now());
        }
        let overdue = watch.stop_asked.is_some_and(|t| t.elapsed() > STOP_GRACE);
        let (rss, vm) = memory_of(pid).unwrap_or_default();
        watch.peak_rss = watch.peak_rss.max(rss);
        watch.peak_vm = watch.peak_vm.max(vm);
        if watch.limit_hit.is_none() && watch.stop_asked.is_none() {
            watch.limit_hit = limit_hit(limits, started.elapsed(), rss);
        }
        if overdue || watch.limit_hit.is_some() {
            let _ = process.kill();
        }
        std::thread::sleep(SUPERVISE_INTERVAL);
    };
    drop(stdin);
    let event = events.and_then(|t| t.join().ok()).flatten();
    let last_words = last_words.and_then(|t| t.join().ok()).flatten();
    let seconds = started.elapsed().as_secs_f64();
    tracing::info!(
        job = %id, pid, seconds,
        peak_rss_mib = watch.peak_rss / MIB, peak_vm_mib = watch.peak_vm / MIB,
        status = %status.map(|s| s.to_string()).unwrap_or_default(),
        "worker process ended"
    );
    if watch.stop_asked.is_none()
        && status.is_some_and(|s| s.signal().is_some())
        && watch.limit_hit.is_none()
    {
        let until = Instant::now() + SIGNAL_SHUTDOWN_WINDOW;
        while !state.is_shutting_down() && Instant::now() < until {
            std::thread::sleep(SUPERVISE_INTERVAL);
        }
        if state.is_shutting_down() {
            watch.stop_asked = Some(Instant::now());
        }
    }
    match judge(status, &watch, event, last_words) {
        Verdict::Trained => read_output(dir.path()),
        Verdict::Stopped => RunReport::Stopped,
        Verdict::Failed(reason) => RunReport::Failed(reason),
    }
}

/// The reason to kill a worker process that went past a limit, if it did: `limits` are its
/// resident bytes and wall time (zero: none), `elapsed` and `rss` what it is at.
fn limit_hit(limits: (u64, Duration), elapsed: Duration, rss: u64) -> Option<String> {
    let (memory, time) = limits;
    if memory > 0 && rss > memory {
        return Some(format!(
            "worker process exceeded its memory limit of {} MiB ({} MiB resident)",
            memory / MIB,
            rss / MIB
        ));
    }
    if !time.is_zero() && elapsed > time {
        return Some(format!("worker process exceeded its time limit of {} s", time.as_secs()));
    }
    None
}

/// How a worker process's run ended, before its output is read.
#[derive(Debug, PartialEq)]
enum Verdict {
    Trained,
    Stopped,
    Failed(String),
}

/// Decides how a run ended from the process's exit, what the supervisor saw, the child's
/// last event and its last line on stderr.
fn judge(
    status: Option<ExitStatus>,
    watch: &Watch,
    event: Option<Event>,
    last_words: Option<String>,
) -> Verdict {
    if let Some(reason) = &watch.limit_hit {
        return Verdict::Failed(reason.clone());
    }
    if watch.stop_asked.is_some() {
        return Verdict::Stopped;
    }
    let exited_cleanly = status.is_some_and(|s| s.success());
    match event {
        Some(Event::Trained) if exited_cleanly => return Verdict::Trained,
        Some(Event::Failed { reason }) if exited_cleanly => return Verdict::Failed(reason),
        _ => {}
    }
    let mut reason = match status {
        Some(s) => match (s.signal(), s.code()) {
            (Some(signal), _) => {
                format!("worker process killed by signal {signal} ({})", signal_name(signal))
            }
            (None, Some(code)) => format!("worker process exited with code {code}"),
            (None, None) => format!("worker process ended: {s}"),
        },
        None => "worker process: its end is unknown".into(),
    };
    if let Some(words) = last_words {
        reason = format!("{reason}; its last words: {words}");
    }
    Verdict::Failed(reason)
}

/// The usual name of a signal that ends a process.
fn signal_name(signal: i32) -> &'static str {
    match signal {
        1 => "SIGHUP",
        2 => "SIGINT",
        4 => "SIGILL",
        6 => "SIGABRT",
        7 => "SIGBUS",
        8 => "SIGFPE",
        9 => "SIGKILL",
        11 => "SIGSEGV",
        13 => "SIGPIPE",
        15 => "SIGTERM",
        24 => "SIGXCPU",
        25 => "SIGXFSZ",
        _ => "signal",
    }
}

/// A process's resident set and address space, bytes, from `/proc/PID/status` (None where
/// there is no such file).
fn memory_of(pid: u32) -> Option<(u64, u64)> {
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?;
    let field = |name: &str| {
        status.lines().find_map(|line| {
            let kib = line.strip_prefix(name)?.trim().strip_suffix("kB")?.trim();
            kib.parse::<u64>().ok().map(|k| k * 1024)
        })
    };
    Some((field("VmRSS:")?, field("VmSize:").unwrap_or(0)))
}

/// Reads the child's events on a thread of their own: progress into `snapshot`; the thread
/// returns the child's last other event (None if the thread could not start).
fn read_events(
    out: std::process::ChildStdout,
    id: &str,
    snapshot: &Arc<Mutex<Snapshot>>,
) -> Option<std::thread::JoinHandle<Option<Event>>> {
    let (id, snapshot) = (id.to_string(), snapshot.clone());
    let reader = move || {
        let mut last = None;
        for line in BufReader::new(out).lines() {
            let Ok(line) = line else { break };
            match serde_json::from_str::<Event>(&line) {
                Ok(Event::Progress {
                    stage,
                    fraction,
                    loss,
                    iteration,
                    iterations,
                    loss_terms,
                }) => {
                    if let Ok(mut s) = snapshot.lock() {
                        s.progress = store::Progress {
                            stage,
                            fraction,
                            loss: loss.unwrap_or(f64::NAN),
                            iteration,
                            iterations,
                            loss_terms,
                        };
                        s.version += 1;
                    }
                }
                Ok(event) => last = Some(event),
                Err(_) => tracing::info!(job = %id, output = %line, "worker process said"),
            }
        }
        last
    };
    std::thread::Builder::new().name("job-events".into()).spawn(reader).ok()
}

/// Forwards the child's stderr to the log, line by line, on a thread of its own; the
/// thread returns the last non-empty line (a panic's or an abort's message).
fn forward_stderr(
    err: std::process::ChildStderr,
    id: String,
    pid: u32,
) -> Option<std::thread::JoinHandle<Option<String>>> {
    let reader = move || {
        let mut last = None;
        for line in BufReader::new(err).lines() {
            let Ok(line) = line else { break };
            if !line.trim().is_empty() {
                tracing::warn!(job = %id, pid, stderr = %line, "worker process");
                last = Some(line.trim().chars().take(500).collect());
            }
        }
        last
    };
    std::thread::Builder::new().name("job-stderr".into()).spawn(reader).ok()
}

/// A trained run's output files, read back from its directory.
fn read_output(dir: &Path) -> RunReport {
    let read = |name: &str| std::fs::read(dir.join(name));
    let output = (|| -> Result<Trained, String> {
        let hpm = read(child::MODEL_FILE).map_err(|e| e.to_string())?;
        let metadata = read(child::METADATA_FILE).map_err(|e| e.to_string())?;
        let metadata = serde_json::from_slice(&metadata).map_err(|e| e.to_string())?;
        let sketch = read(child::SKETCH_OUT_FILE).map_err(|e| e.to_string())?;
        Ok(Trained { hpm, metadata, sketch })
    })();
    match output {
        Ok(trained) => RunReport::Trained(Box::new(trained)),
        Err(e) => RunReport::Failed(format!("internal error: the worker process's output: {e}")),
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
            finish(state, lease, JobEnd::Failed(&reason), seconds).await;
        }
    }
}

async fn finish(state: &AppState, lease: &Lease, how: JobEnd<'_>, seconds: f64) {
    let id = lease.job_id.as_str();
    let label = match &how {
        JobEnd::Failed(reason) => format!("failed: {reason}"),
        JobEnd::Cancelled => "cancelled".into(),
        JobEnd::Requeued => "re-queued".into(),
        JobEnd::LeaseLost => "re-queued after its lease went unrenewed".into(),
    };
    match state.store.finish_job(lease, how, seconds).await {
        Ok(true) => tracing::info!(job = %id, "training job {label}"),
        Ok(false) => {
            tracing::info!(job = %id, "the job's lease no longer held; its end not recorded")
        }
        Err(e) => tracing::error!(job = %id, error = %e, "cannot record that the job {label}"),
    }
}

/// How often ended jobs past their retention are deleted and stale run directories removed.
const SWEEP_INTERVAL: Duration = Duration::from_secs(3600);

/// At start and then hourly: deletes ended jobs that ended more than `--job-retention-days`
/// ago (0: keeps them; their models stay) and removes run directories no running job owns
/// (left by a server that was killed).
pub async fn sweep(state: Arc<AppState>) {
    loop {
        let days = state.config.job_retention_days;
        if days > 0 {
            match state.store.delete_ended_jobs(days).await {
                Ok(0) => {}
                Ok(deleted) => tracing::info!(deleted, days, "deleted jobs past their retention"),
                Err(e) => tracing::warn!(error = %e, "cannot delete jobs past their retention"),
            }
        }
        remove_stale_work_dirs(&state);
        tokio::time::sleep(SWEEP_INTERVAL).await;
    }
}

/// Removes the run directories no live run owns. A directory is named `PID.JOB.random`: one
/// of another process that is gone (a replica that was killed) is stale; one of this process
/// is stale unless its job is registered in `state.running` (a run registers its job before
/// creating its directory and removes the directory before unregistering). Directories of
/// other live processes sharing the data directory are theirs.
fn remove_stale_work_dirs(state: &AppState) {
    let Ok(entries) = std::fs::read_dir(work_root(state)) else { return };
    let me = std::process::id().to_string();
    for entry in entries.flatten() {
        let name = entry.file_name().to_string_lossy().to_string();
        let mut parts = name.splitn(3, '.');
        let (Some(pid), Some(job)) = (parts.next(), parts.next()) else { continue };
        let stale = if pid == me {
            !state.running.lock().map(|r| r.contains(job)).unwrap_or(true)
        } else {
            pid.parse::<u32>().is_ok() && !Path::new("/proc").join(pid).exists()
        };
        if stale && std::fs::remove_dir_all(entry.path()).is_ok() {
            tracing::info!(dir = %entry.path().display(), "removed a stale run directory");
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn exited(code: i32) -> Option<ExitStatus> {
        Some(ExitStatus::from_raw(code << 8))
    }

    fn signalled(signal: i32) -> Option<ExitStatus> {
        Some(ExitStatus::from_raw(signal))
    }

    #[test]
    fn a_run_is_judged_by_its_exit_and_what_the_supervisor_saw() {
        let quiet = Watch::default();
        assert_eq!(judge(exited(0), &quiet, Some(Event::Trained), None), Verdict::Trained);
        let failed = Event::Failed { reason: "mesh: no faces".into() };
        assert_eq!(
            judge(exited(0), &quiet, Some(failed), None),
            Verdict::Failed("mesh: no faces".into())
        );
        // Trained, then crashed on its way out: no output to trust.
        assert_eq!(
            judge(signalled(6), &quiet, Some(Event::Trained), Some("double free".into())),
            Verdict::Failed(
                "worker process killed by signal 6 (SIGABRT); its last words: double free".into()
            )
        );
        assert_eq!(
            judge(exited(101), &quiet, None, None),
            Verdict::Failed("worker process exited with code 101".into())
        );
        // Asked to stop: whatever its end, it stopped.
        let stopping = Watch { stop_asked: Some(Instant::now()), ..Watch::default() };
        assert_eq!(judge(signalled(9), &stopping, None, None), Verdict::Stopped);
        // Killed for a limit: the limit is the reason.
        let over = Watch { limit_hit: Some("over".into()), ..Watch::default() };
        assert_eq!(judge(signalled(9), &over, None, None), Verdict::Failed("over".into()));
    }

    #[test]
    fn limits_name_what_was_exceeded() {
        let limits = (300 * MIB, Duration::from_secs(2));
        assert_eq!(limit_hit(limits, Duration::from_secs(1), 299 * MIB), None);
        assert_eq!(
            limit_hit(limits, Duration::from_secs(1), 301 * MIB).as_deref(),
            Some("worker process exceeded its memory limit of 300 MiB (301 MiB resident)")
        );
        assert_eq!(
            limit_hit(limits, Duration::from_millis(2001), 0).as_deref(),
            Some("worker process exceeded its time limit of 2 s")
        );
        assert_eq!(limit_hit((0, Duration::ZERO), Duration::MAX, u64::MAX), None);
    }
}

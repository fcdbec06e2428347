//! A job's worker process: its inputs written to a run directory, the process started with
//! its limits, watched from a dedicated OS thread (progress forwarded, stopped on request,
//! killed past a limit) and judged by how it exited; its output read back.

use std::io::{BufRead, BufReader, Write as _};
use std::os::unix::process::{CommandExt as _, ExitStatusExt as _};
use std::path::Path;
use std::process::{Command, ExitStatus, Stdio};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use tokio::sync::oneshot;

use super::child::{self, Event, Settings};
use super::{Snapshot, StopFlags, Trained};
use crate::service::AppState;
use crate::service::store::ClaimedJob;

/// How often the supervisor looks at its worker process (exit, stop requests, limits).
const SUPERVISE_INTERVAL: Duration = Duration::from_millis(100);

/// How long a worker process asked to stop by a `DELETE` or a lost lease (stdin closed) has
/// before it is killed.
const STOP_GRACE: Duration = Duration::from_secs(2);

/// The same at a shutdown, shorter: the run is put back in the queue whatever the process
/// does, and the server exits within a second (`connections::SHUTDOWN_GRACE` runs beside
/// it). A process stops by itself at its next iteration, within ~0.3 s; one still loading
/// libtorch or drawing its contours would hold the exit for all of [`STOP_GRACE`].
const SHUTDOWN_STOP_GRACE: Duration = Duration::from_millis(500);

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
/// How a worker process's run ended, as its supervisor saw it.
pub(super) enum RunReport {
    /// Trained; the output read back.
    Trained(Box<Trained>),
    /// Stopped because the server asked (a `DELETE` or a shutdown).
    Stopped,
    /// The job failed, for this reason.
    Failed(String),
    /// The run could not be prepared for a passing reason (the disk); logged.
    NotStarted,
    /// The worker process reported no progress for `worker_silence` (stopped, hung) and was
    /// killed; what the supervisor saw.
    Silent(String),
    /// Trained, but the disk had no room for the output; what the filesystem said.
    NoSpace(String),
}

/// Starts the job's supervisor on its own OS thread; the receiver gets its report (or
/// nothing, if the thread could not start or panicked).
pub(super) fn spawn_supervisor(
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
pub(super) fn work_root(state: &AppState) -> std::path::PathBuf {
    state.config.data_dir.join("work")
}

/// What the supervisor saw of a worker process while it ran.
#[derive(Default)]
struct Watch {
    /// Why the supervisor killed it for a limit (the job's failure reason).
    limit_hit: Option<String>,
    /// Why the supervisor killed it for its silence (it reported no progress for too long).
    silent: Option<String>,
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
            state.worker_health.failing(format!("cannot write a job's inputs: {e}"));
            return RunReport::NotStarted;
        }
    };
    state.worker_health.working();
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
        let grace = if state.is_shutting_down() { SHUTDOWN_STOP_GRACE } else { STOP_GRACE };
        let overdue = watch.stop_asked.is_some_and(|t| t.elapsed() > grace);
        let (rss, vm) = memory_of(pid).unwrap_or_default();
        watch.peak_rss = watch.peak_rss.max(rss);
        watch.peak_vm = watch.peak_vm.max(vm);
        if watch.limit_hit.is_none() && watch.stop_asked.is_none() {
            watch.limit_hit = limit_hit(limits, started.elapsed(), rss);
        }
        let silence = state.config.worker_silence;
        let quiet = snapshot.lock().map_or(Duration::ZERO, |s| s.silent_for(started));
        if watch.silent.is_none() && watch.stop_asked.is_none() && quiet > silence {
            let reason = format!(
                "worker process reported no progress for {} s (stopped or hung)",
                silence.as_secs()
            );
            tracing::warn!(job = %id, pid, "{reason}; killing it, the job goes back to the queue");
            watch.silent = Some(reason);
        }
        if overdue || watch.limit_hit.is_some() || watch.silent.is_some() {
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
        Verdict::Silent(reason) => RunReport::Silent(reason),
        Verdict::NoSpace(reason) => {
            state.worker_health.failing(format!("cannot write a job's output: {reason}"));
            RunReport::NoSpace(reason)
        }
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
    Silent(String),
    NoSpace(String),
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
    if let Some(reason) = &watch.silent {
        return Verdict::Silent(reason.clone());
    }
    if watch.stop_asked.is_some() {
        return Verdict::Stopped;
    }
    let exited_cleanly = status.is_some_and(|s| s.success());
    match event {
        Some(Event::Trained) if exited_cleanly => return Verdict::Trained,
        Some(Event::Failed { reason }) if exited_cleanly => return Verdict::Failed(reason),
        Some(Event::NoSpace { reason }) if exited_cleanly => return Verdict::NoSpace(reason),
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
                Ok(Event::Progress(progress)) => {
                    if let Ok(mut s) = snapshot.lock() {
                        s.progress = progress;
                        s.version += 1;
                        s.heard = Some(Instant::now());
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
        // Killed for its silence: back to the queue, with what was seen.
        let silent = Watch { silent: Some("quiet".into()), ..Watch::default() };
        assert_eq!(judge(signalled(9), &silent, None, None), Verdict::Silent("quiet".into()));
        // Trained with no room for the output: back to the queue with what the disk said.
        let full = Event::NoSpace { reason: "model.hpm: no space".into() };
        assert_eq!(
            judge(exited(0), &quiet, Some(full), None),
            Verdict::NoSpace("model.hpm: no space".into())
        );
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

//! Housekeeping: ended jobs past their retention deleted, stale run directories removed.

use std::path::Path;
use std::sync::Arc;
use std::time::Duration;

use super::supervise::work_root;
use crate::service::AppState;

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

//! Work that blocks (parsing, mesh preparation, fitting, drawing) off the async threads.

use crate::service::error::ServiceError;

/// Runs `work` on tokio's blocking pool. A task that panicked (or was dropped by a runtime
/// shutting down) is a 500 naming `what`; this is the one place that error is mapped.
pub async fn blocking<T, F>(what: &'static str, work: F) -> Result<T, ServiceError>
where
    T: Send + 'static,
    F: FnOnce() -> T + Send + 'static,
{
    tokio::task::spawn_blocking(work)
        .await
        .map_err(|e| ServiceError::Internal(format!("{what}: {e}")))
}

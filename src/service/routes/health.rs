//! Liveness, readiness, Prometheus metrics and this API's description.

use std::sync::Arc;

use axum::Json;
use axum::extract::{Extension, State};
use axum::http::header;
use axum::response::{IntoResponse, Response};

use super::openapi::{OpenApiText, Unauthorized, Unavailable};
use crate::service::AppState;
use crate::service::error::ServiceError;
use crate::service::metrics::{CacheSizes, WorkInProgress};
use crate::service::resources::StatusView;

/// How long readiness waits for the database's answer.
const READY_PING_TIMEOUT: std::time::Duration = std::time::Duration::from_secs(2);

/// Liveness (the process answers).
#[utoipa::path(get, path = "/healthz", operation_id = "healthz", security(()),
    responses((status = 200, description = "Alive.", body = StatusView)))]
pub async fn healthz() -> Json<StatusView> {
    Json(StatusView { status: "ok" })
}

/// Readiness: the database answers, the training workers (if this replica runs any) can take
/// jobs, and the server is not shutting down.
#[utoipa::path(get, path = "/readyz", operation_id = "readyz", security(()),
    responses(
        (status = 200, description = "Ready.", body = StatusView),
        (status = 503, response = Unavailable),
    ))]
pub async fn readyz(State(state): State<Arc<AppState>>) -> Result<Json<StatusView>, ServiceError> {
    if state.is_shutting_down() {
        return Err(ServiceError::Unavailable("the server is shutting down".into()));
    }
    match tokio::time::timeout(READY_PING_TIMEOUT, state.store.ping()).await {
        Ok(Ok(())) => {}
        Ok(Err(e)) => return Err(ServiceError::Unavailable(format!("database: {e}"))),
        Err(_) => {
            let secs = READY_PING_TIMEOUT.as_secs();
            return Err(ServiceError::Unavailable(format!("database: no answer within {secs} s")));
        }
    }
    if let Some(problem) = state.worker_health.problem() {
        return Err(ServiceError::Unavailable(format!("the training workers {problem}")));
    }
    Ok(Json(StatusView { status: "ready" }))
}

/// Prometheus metrics (request counts and latencies by route, queue depth, jobs by status,
/// training seconds, render slots in use). Requires `Authorization: Bearer` with the metrics
/// token (`HP_METRICS_TOKEN`) when set, else with the API token when there is one.
#[utoipa::path(get, path = "/metrics", operation_id = "metrics", security((), ("bearer" = [])),
    responses(
        (status = 200, description = "Prometheus text exposition format 0.0.4.",
            body = String, content_type = "text/plain"),
        (status = 401, response = Unauthorized),
    ))]
pub async fn metrics(State(state): State<Arc<AppState>>) -> Result<Response, ServiceError> {
    let jobs = state.store.job_counts().await?;
    let seconds = state.store.total_training_seconds().await?;
    let (models, meshes) = state.cache.sizes();
    let (model_bytes, mesh_bytes) = state.cache.byte_sizes();
    let (outputs, output_bytes) = state.cache.output_sizes();
    let cached = CacheSizes { models, meshes, model_bytes, mesh_bytes, outputs, output_bytes };
    let work = WorkInProgress {
        renders: state
            .config
            .render_concurrency
            .saturating_sub(state.render_slots.available_permits()),
        rasters: state.raster_work.in_use(),
        raster_reserved_bytes: state.raster_work.reserved_bytes(),
    };
    let text = state.metrics.render(&jobs, seconds, &cached, &work);
    Ok(([(header::CONTENT_TYPE, "text/plain; version=0.0.4; charset=utf-8")], text).into_response())
}

/// This document.
#[utoipa::path(get, path = "/openapi.yaml", operation_id = "openapi", security(()),
    responses((status = 200, description = "The OpenAPI description.", body = String,
        content_type = "application/yaml")))]
pub async fn openapi(Extension(doc): Extension<OpenApiText>) -> Response {
    ([(header::CONTENT_TYPE, "application/yaml")], doc.0).into_response()
}

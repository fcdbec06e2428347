//! Routes and handlers: parse the request, call the library or the store, shape the answer.

use std::collections::HashMap;
use std::sync::Arc;
use std::time::Instant;

use axum::body::Bytes;
use axum::extract::rejection::{JsonRejection, QueryRejection};
use axum::extract::{DefaultBodyLimit, MatchedPath, Multipart, Path, Query, Request, State};
use axum::http::{HeaderMap, HeaderValue, Method, StatusCode, header};
use axum::middleware::{self, Next};
use axum::response::{IntoResponse, Response};
use axum::routing::get;
use axum::{Json, Router};
use serde::Deserialize;
use tower_http::cors::{AllowOrigin, Any, CorsLayer};
use tower_http::request_id::{MakeRequestUuid, PropagateRequestIdLayer, SetRequestIdLayer};
use tower_http::trace::TraceLayer;

use crate::api::{self, ApiError, RenderFormat, ViewRequest};
use crate::geometry::surface::{Surface, SurfaceParams};
use crate::io::camera::Camera;
use crate::io::mesh::parse_obj;
use crate::io::sketch::{Sketch, parse_sketch_sniffed};
use crate::learning::model_file::{read_model, sha256_hex};

use super::cache::LoadedModel;
use super::error::{PROBLEM_JSON, ServiceError, problem};
use super::store::{self, JobRow, ModelRow, NewJob, NewModel, Page};
use super::{AppState, StartError};

/// The contract, served as is.
pub const OPENAPI_YAML: &str = include_str!("../../openapi.yaml");

type Shared = State<Arc<AppState>>;
type Result<T> = std::result::Result<T, ServiceError>;

pub fn router(state: Arc<AppState>) -> std::result::Result<Router, StartError> {
    let v1 = Router::new()
        .route("/meshes", get(list_meshes).post(create_mesh))
        .route("/meshes/{id}", get(get_mesh).delete(delete_mesh))
        .route("/training-jobs", get(list_jobs).post(create_job))
        .route("/training-jobs/{id}", get(get_job).delete(cancel_job))
        .route("/models", get(list_models).post(import_model))
        .route("/models/{id}", get(get_model).delete(delete_model))
        .route("/models/{id}/file", get(download_model))
        .route("/models/{id}/render", get(render_get).post(render_post))
        .route_layer(middleware::from_fn_with_state(state.clone(), require_token));
    let mut app = Router::new()
        .route("/healthz", get(healthz))
        .route("/readyz", get(readyz))
        .route("/metrics", get(metrics))
        .route("/openapi.yaml", get(openapi))
        .nest("/v1", v1)
        .fallback(not_found)
        .method_not_allowed_fallback(method_not_allowed)
        .layer(DefaultBodyLimit::max(state.config.max_body_bytes))
        .layer(middleware::from_fn_with_state(state.clone(), record_metrics));
    // Outermost first: time-out, problem-ify plain error responses, CORS, ids, tracing.
    app = app.layer(tower_http::timeout::TimeoutLayer::with_status_code(
        StatusCode::REQUEST_TIMEOUT,
        state.config.request_timeout,
    ));
    app = app.layer(middleware::map_response(problem_for_plain_errors));
    if let Some(cors) = cors_layer(&state.config.cors_origins)? {
        app = app.layer(cors);
    }
    let app = app
        .layer(
            TraceLayer::new_for_http()
                .make_span_with(|req: &Request| {
                    let id = req.headers().get("x-request-id").and_then(|v| v.to_str().ok()).unwrap_or("-");
                    tracing::info_span!("request", method = %req.method(), uri = %req.uri(), request_id = %id)
                })
                // One line per request (status, latency) in the request's span.
                .on_response(tower_http::trace::DefaultOnResponse::new().level(tracing::Level::INFO)),
        )
        .layer(PropagateRequestIdLayer::x_request_id())
        .layer(SetRequestIdLayer::x_request_id(MakeRequestUuid))
        .with_state(state);
    Ok(app)
}

fn cors_layer(origins: &[String]) -> std::result::Result<Option<CorsLayer>, StartError> {
    if origins.is_empty() {
        return Ok(None);
    }
    let base = CorsLayer::new()
        .allow_methods([Method::GET, Method::POST, Method::DELETE])
        .allow_headers([header::AUTHORIZATION, header::CONTENT_TYPE, header::IF_NONE_MATCH])
        .expose_headers([
            header::ETAG,
            header::LOCATION,
            header::HeaderName::from_static("x-request-id"),
        ]);
    if origins.iter().any(|o| o == "*") {
        return Ok(Some(base.allow_origin(Any)));
    }
    let values = origins
        .iter()
        .map(|o| {
            HeaderValue::from_str(o).map_err(|_| {
                StartError::Config(format!("CORS origin `{o}` is not a valid header value"))
            })
        })
        .collect::<std::result::Result<Vec<_>, _>>()?;
    Ok(Some(base.allow_origin(AllowOrigin::list(values))))
}

/// Error responses made below us (body limit, timeout, unknown method) come as plain text;
/// the contract says every error is problem+json. Mapped here, once.
async fn problem_for_plain_errors(response: Response) -> Response {
    let status = response.status();
    let is_problem = response
        .headers()
        .get(header::CONTENT_TYPE)
        .is_some_and(|v| v.as_bytes().starts_with(PROBLEM_JSON.as_bytes()));
    if !(status.is_client_error() || status.is_server_error()) || is_problem {
        return response;
    }
    let headers = response.headers().clone();
    let text = axum::body::to_bytes(response.into_body(), 64 * 1024)
        .await
        .map(|b| String::from_utf8_lossy(&b).trim().to_string())
        .unwrap_or_default();
    let detail = match status {
        StatusCode::PAYLOAD_TOO_LARGE => {
            format!("the request body is larger than the limit ({text})")
        }
        StatusCode::REQUEST_TIMEOUT => {
            "the request took longer than the server's timeout".to_string()
        }
        _ if text.is_empty() => status.canonical_reason().unwrap_or("error").to_string(),
        _ => text,
    };
    let mut out = problem(status, &detail);
    for name in [header::ALLOW, header::WWW_AUTHENTICATE] {
        if let Some(v) = headers.get(&name) {
            out.headers_mut().insert(name, v.clone());
        }
    }
    out
}

async fn record_metrics(State(state): Shared, req: Request, next: Next) -> Response {
    let method = req.method().to_string();
    let route = req
        .extensions()
        .get::<MatchedPath>()
        .map(|p| p.as_str().to_string())
        .unwrap_or_else(|| "unmatched".into());
    let started = Instant::now();
    let response = next.run(req).await;
    state.metrics.record(
        &method,
        &route,
        response.status().as_u16(),
        started.elapsed().as_secs_f64(),
    );
    response
}

async fn require_token(State(state): Shared, req: Request, next: Next) -> Response {
    if let Some(token) = &state.config.api_token {
        let given = req
            .headers()
            .get(header::AUTHORIZATION)
            .and_then(|v| v.to_str().ok())
            .and_then(|v| v.strip_prefix("Bearer "));
        if !given.is_some_and(|g| constant_time_eq(g.as_bytes(), token.as_bytes())) {
            return ServiceError::Unauthorized.into_response();
        }
    }
    next.run(req).await
}

fn constant_time_eq(a: &[u8], b: &[u8]) -> bool {
    a.len() == b.len() && a.iter().zip(b).fold(0u8, |acc, (x, y)| acc | (x ^ y)) == 0
}

async fn not_found() -> Response {
    problem(StatusCode::NOT_FOUND, "no route has this path (the routes are in /openapi.yaml)")
}

async fn method_not_allowed() -> Response {
    problem(StatusCode::METHOD_NOT_ALLOWED, "this route does not accept that method")
}

async fn healthz() -> Json<serde_json::Value> {
    Json(serde_json::json!({ "status": "ok" }))
}

async fn readyz(State(state): Shared) -> Result<Json<serde_json::Value>> {
    if state.is_shutting_down() {
        return Err(ServiceError::Unavailable("the server is shutting down".into()));
    }
    sqlx::query("SELECT 1")
        .execute(&state.db)
        .await
        .map_err(|e| ServiceError::Unavailable(format!("database: {e}")))?;
    Ok(Json(serde_json::json!({ "status": "ready" })))
}

async fn metrics(State(state): Shared) -> Result<Response> {
    let jobs = store::job_counts(&state.db).await?;
    let seconds = store::total_training_seconds(&state.db).await?;
    let (models, meshes) = state.cache.sizes();
    let text = state.metrics.render(&jobs, seconds, models, meshes);
    Ok(([(header::CONTENT_TYPE, "text/plain; version=0.0.4; charset=utf-8")], text).into_response())
}

async fn openapi() -> Response {
    ([(header::CONTENT_TYPE, "application/yaml")], OPENAPI_YAML).into_response()
}

// ---------------------------------------------------------------------------------------
// Ids and lists.

/// Mesh ids are SHA-256 hex; anything else (a path, a traversal) names nothing.
fn mesh_id(id: &str) -> Result<String> {
    if id.len() == 64 && id.bytes().all(|b| b.is_ascii_hexdigit()) {
        Ok(id.to_ascii_lowercase())
    } else {
        Err(ServiceError::NotFound { what: "mesh", id: id.to_string() })
    }
}

/// Job and model ids are UUIDs.
fn uuid_id(what: &'static str, id: &str) -> Result<String> {
    uuid::Uuid::parse_str(id)
        .map(|u| u.hyphenated().to_string())
        .map_err(|_| ServiceError::NotFound { what, id: id.to_string() })
}

const DEFAULT_LIMIT: i64 = 20;
const MAX_LIMIT: i64 = 100;

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct ListQuery {
    limit: Option<i64>,
    cursor: Option<String>,
    status: Option<String>,
}

fn query<T>(q: std::result::Result<Query<T>, QueryRejection>) -> Result<T> {
    q.map(|Query(v)| v).map_err(|e| ServiceError::BadRequest(format!("query: {}", e.body_text())))
}

/// (after, limit) from a list query.
fn paging(q: &ListQuery) -> Result<(i64, i64)> {
    let limit = q.limit.unwrap_or(DEFAULT_LIMIT);
    if !(1..=MAX_LIMIT).contains(&limit) {
        return Err(ServiceError::BadRequest(format!("limit {limit}: must be in 1..={MAX_LIMIT}")));
    }
    let after = match &q.cursor {
        None => 0,
        Some(c) => c.parse::<i64>().ok().filter(|&n| n >= 0).ok_or_else(|| {
            ServiceError::BadRequest(format!("cursor `{c}`: not a cursor this server returned"))
        })?,
    };
    Ok((after, limit))
}

fn page_json<T>(page: Page<T>, item: impl Fn(T) -> serde_json::Value) -> Json<serde_json::Value> {
    Json(serde_json::json!({
        "items": page.items.into_iter().map(item).collect::<Vec<_>>(),
        "next_cursor": page.next_cursor.map(|c| c.to_string()),
    }))
}

fn no_status_filter(q: &ListQuery) -> Result<()> {
    match q.status {
        Some(_) => Err(ServiceError::BadRequest(
            "status: only training jobs can be filtered by status".into(),
        )),
        None => Ok(()),
    }
}

// ---------------------------------------------------------------------------------------
// Multipart uploads.

/// Reads a multipart body's fields (each at most once, only those `allowed`).
async fn fields(
    multipart: std::result::Result<Multipart, axum::extract::multipart::MultipartRejection>,
    allowed: &[&str],
) -> Result<HashMap<String, Bytes>> {
    let mut multipart = multipart.map_err(|e| {
        ServiceError::UnsupportedMediaType(format!(
            "expected a multipart/form-data body: {}",
            e.body_text()
        ))
    })?;
    let mut out = HashMap::new();
    let mut refused = None;
    loop {
        let field = match multipart.next_field().await {
            Ok(Some(f)) => f,
            Ok(None) => break,
            Err(e) => return Err(multipart_error(e)),
        };
        let name = field.name().unwrap_or_default().to_string();
        let data = field.bytes().await.map_err(multipart_error)?;
        // A refused field still has its data read, so the client gets its answer after
        // sending the whole body, on a connection that stays usable.
        if refused.is_some() {
            continue;
        }
        if !allowed.contains(&name.as_str()) {
            refused = Some(ServiceError::BadRequest(format!(
                "unknown form field `{name}` (fields: {})",
                allowed.join(", ")
            )));
        } else if out.insert(name.clone(), data).is_some() {
            refused = Some(ServiceError::BadRequest(format!("form field `{name}` is given twice")));
        }
    }
    match refused {
        Some(e) => Err(e),
        None => Ok(out),
    }
}

fn multipart_error(e: axum::extract::multipart::MultipartError) -> ServiceError {
    if e.status() == StatusCode::PAYLOAD_TOO_LARGE {
        ServiceError::TooLarge(format!(
            "the request body is larger than the limit: {}",
            e.body_text()
        ))
    } else {
        ServiceError::BadRequest(format!("malformed multipart body: {}", e.body_text()))
    }
}

fn required<'a>(fields: &'a HashMap<String, Bytes>, name: &str) -> Result<&'a Bytes> {
    fields.get(name).ok_or_else(|| ServiceError::BadRequest(format!("missing form field `{name}`")))
}

fn text_field<'a>(fields: &'a HashMap<String, Bytes>, name: &str) -> Result<Option<&'a str>> {
    fields
        .get(name)
        .map(|b| {
            std::str::from_utf8(b).map_err(|_| {
                ServiceError::Invalid(format!("form field `{name}` is not UTF-8 text"))
            })
        })
        .transpose()
}

// ---------------------------------------------------------------------------------------
// Meshes.

fn mesh_json(m: store::MeshRow) -> serde_json::Value {
    serde_json::json!({ "id": m.id, "bytes": m.bytes, "vertices": m.vertices, "faces": m.faces, "created_at": m.created_at })
}

/// Parses an OBJ upload (on the blocking pool: a large mesh takes a while); its id and
/// its vertex and face counts.
async fn checked_mesh(state: &AppState, obj: Bytes) -> Result<(String, usize, usize)> {
    let limits = state.config.mesh_limits();
    let counted = tokio::task::spawn_blocking(move || {
        parse_obj(&obj, &limits).map(|m| (sha256_hex(&obj), m.positions.len(), m.triangles.len()))
    })
    .await
    .map_err(|e| ServiceError::Internal(format!("mesh parsing: {e}")))?;
    counted.map_err(|e| ServiceError::from(ApiError::Mesh(e)))
}

async fn create_mesh(
    State(state): Shared,
    multipart: std::result::Result<Multipart, axum::extract::multipart::MultipartRejection>,
) -> Result<Response> {
    let fields = fields(multipart, &["mesh"]).await?;
    let obj = required(&fields, "mesh")?.clone();
    let (id, vertices, faces) = checked_mesh(&state, obj.clone()).await?;
    let created = store::insert_mesh(&state.db, &id, &obj, vertices, faces).await?;
    let row = store::get_mesh(&state.db, &id)
        .await?
        .ok_or_else(|| ServiceError::Internal("mesh vanished after insert".into()))?;
    let status = if created { StatusCode::CREATED } else { StatusCode::OK };
    Ok((status, [(header::LOCATION, format!("/v1/meshes/{id}"))], Json(mesh_json(row)))
        .into_response())
}

async fn get_mesh(State(state): Shared, Path(id): Path<String>) -> Result<Json<serde_json::Value>> {
    let id = mesh_id(&id)?;
    let row = store::get_mesh(&state.db, &id)
        .await?
        .ok_or(ServiceError::NotFound { what: "mesh", id })?;
    Ok(Json(mesh_json(row)))
}

async fn list_meshes(
    State(state): Shared,
    q: std::result::Result<Query<ListQuery>, QueryRejection>,
) -> Result<Json<serde_json::Value>> {
    let q = query(q)?;
    no_status_filter(&q)?;
    let (after, limit) = paging(&q)?;
    Ok(page_json(store::list_meshes(&state.db, after, limit).await?, mesh_json))
}

async fn delete_mesh(State(state): Shared, Path(id): Path<String>) -> Result<StatusCode> {
    let id = mesh_id(&id)?;
    match store::delete_mesh(&state.db, &id).await? {
        None => Err(ServiceError::NotFound { what: "mesh", id }),
        Some(false) => Err(ServiceError::Conflict(format!(
            "mesh `{id}` is used by a queued or running training job"
        ))),
        Some(true) => {
            state.cache.forget_mesh(&id);
            Ok(StatusCode::NO_CONTENT)
        }
    }
}

// ---------------------------------------------------------------------------------------
// Training jobs.

fn job_json(j: JobRow) -> serde_json::Value {
    serde_json::json!({
        "id": j.id, "status": j.status, "mesh_id": j.mesh_id, "stage": j.stage, "progress": j.progress,
        "loss": j.loss, "attempts": j.attempts, "error": j.error, "model_id": j.model_id,
        "training_seconds": j.training_seconds, "created_at": j.created_at, "started_at": j.started_at,
        "finished_at": j.finished_at, "updated_at": j.updated_at,
    })
}

async fn create_job(
    State(state): Shared,
    multipart: std::result::Result<Multipart, axum::extract::multipart::MultipartRejection>,
) -> Result<Response> {
    let fields =
        fields(multipart, &["mesh", "mesh_id", "sketch", "camera", "config", "rescale_sketch"])
            .await?;
    let camera_text = text_field(&fields, "camera")?
        .ok_or_else(|| ServiceError::BadRequest("missing form field `camera`".into()))?
        .to_string();
    let camera = Camera::from_json_str(&camera_text).map_err(ApiError::Camera)?;
    let config_text = text_field(&fields, "config")?.unwrap_or("{}").to_string();
    api::parse_train_config(config_text.as_bytes())?;
    let rescale_sketch = match text_field(&fields, "rescale_sketch")? {
        None | Some("false") => false,
        Some("true") => true,
        Some(other) => {
            return Err(ServiceError::BadRequest(format!(
                "rescale_sketch `{other}`: must be true or false"
            )));
        }
    };
    let sketch = required(&fields, "sketch")?.clone();
    let limits = state.config.sketch_limits();
    let image = camera.image;
    let checked = {
        let sketch = sketch.clone();
        tokio::task::spawn_blocking(move || {
            parse_sketch_sniffed(&sketch, &limits)
                .and_then(|s| s.fit_to_image(image, rescale_sketch))
                .map(|_| ())
        })
        .await
        .map_err(|e| ServiceError::Internal(format!("sketch parsing: {e}")))?
    };
    checked.map_err(ApiError::Sketch)?;
    let (mesh_id, upload) = match (fields.get("mesh"), text_field(&fields, "mesh_id")?) {
        (Some(_), Some(_)) => {
            return Err(ServiceError::BadRequest(
                "give either `mesh` or `mesh_id`, not both".into(),
            ));
        }
        (None, None) => {
            return Err(ServiceError::BadRequest(
                "missing form field `mesh` (an OBJ file) or `mesh_id`".into(),
            ));
        }
        (Some(obj), None) => {
            let (id, vertices, faces) = checked_mesh(&state, obj.clone()).await?;
            (id, Some((obj.clone(), vertices, faces)))
        }
        (None, Some(given)) => {
            let id = mesh_id(given.trim())
                .map_err(|_| ServiceError::Invalid(format!("mesh_id `{given}`: no such mesh")))?;
            if store::get_mesh(&state.db, &id).await?.is_none() {
                return Err(ServiceError::Invalid(format!("mesh_id `{id}`: no such mesh")));
            }
            (id, None)
        }
    };
    let id = uuid::Uuid::new_v4().to_string();
    let job = NewJob {
        id: &id,
        mesh_id: &mesh_id,
        mesh: upload.as_ref().map(|(obj, v, f)| (obj.as_ref(), *v, *f)),
        sketch: &sketch,
        camera: &camera_text,
        config: &config_text,
        rescale_sketch,
    };
    let row = store::insert_job(&state.db, &job).await?;
    state.job_added.notify_one();
    Ok((
        StatusCode::ACCEPTED,
        [(header::LOCATION, format!("/v1/training-jobs/{id}"))],
        Json(job_json(row)),
    )
        .into_response())
}

async fn get_job(State(state): Shared, Path(id): Path<String>) -> Result<Json<serde_json::Value>> {
    let id = uuid_id("training job", &id)?;
    let row = store::get_job(&state.db, &id)
        .await?
        .ok_or(ServiceError::NotFound { what: "training job", id })?;
    Ok(Json(job_json(row)))
}

const STATUSES: [&str; 5] = ["queued", "running", "succeeded", "failed", "cancelled"];

async fn list_jobs(
    State(state): Shared,
    q: std::result::Result<Query<ListQuery>, QueryRejection>,
) -> Result<Json<serde_json::Value>> {
    let q = query(q)?;
    let (after, limit) = paging(&q)?;
    if let Some(s) = q.status.as_ref().filter(|s| !STATUSES.contains(&s.as_str())) {
        return Err(ServiceError::BadRequest(format!(
            "status `{s}`: one of {}",
            STATUSES.join(", ")
        )));
    }
    Ok(page_json(store::list_jobs(&state.db, q.status.as_deref(), after, limit).await?, job_json))
}

/// Queued: cancelled now (200). Running: asked to stop at its next iteration (202).
async fn cancel_job(State(state): Shared, Path(id): Path<String>) -> Result<Response> {
    let id = uuid_id("training job", &id)?;
    let status = store::cancel_queued(&state.db, &id)
        .await?
        .ok_or_else(|| ServiceError::NotFound { what: "training job", id: id.clone() })?;
    let code = match status.as_str() {
        "queued" => StatusCode::OK,
        "running" => {
            // The worker may not have registered the job yet: it adopts this flag then.
            if let Ok(mut running) = state.running.lock() {
                running
                    .entry(id.clone())
                    .or_default()
                    .store(true, std::sync::atomic::Ordering::SeqCst);
            }
            StatusCode::ACCEPTED
        }
        other => {
            return Err(ServiceError::Conflict(format!(
                "training job `{id}` has already ended ({other})"
            )));
        }
    };
    let row = store::get_job(&state.db, &id)
        .await?
        .ok_or(ServiceError::NotFound { what: "training job", id })?;
    Ok((code, Json(job_json(row))).into_response())
}

// ---------------------------------------------------------------------------------------
// Models.

fn json_text(text: &str) -> serde_json::Value {
    serde_json::from_str(text).unwrap_or(serde_json::Value::Null)
}

fn model_json(m: ModelRow) -> serde_json::Value {
    serde_json::json!({
        "id": m.id, "kind": m.kind, "mesh_id": m.mesh_id, "training_camera": json_text(&m.training_camera),
        "config": json_text(&m.config), "metrics": json_text(&m.metrics), "job_id": m.job_id,
        "has_sketch": m.has_sketch, "bytes": m.bytes, "created_at": m.created_at,
    })
}

async fn get_model(
    State(state): Shared,
    Path(id): Path<String>,
) -> Result<Json<serde_json::Value>> {
    let id = uuid_id("model", &id)?;
    let row = store::get_model(&state.db, &id)
        .await?
        .ok_or(ServiceError::NotFound { what: "model", id })?;
    Ok(Json(model_json(row)))
}

async fn list_models(
    State(state): Shared,
    q: std::result::Result<Query<ListQuery>, QueryRejection>,
) -> Result<Json<serde_json::Value>> {
    let q = query(q)?;
    no_status_filter(&q)?;
    let (after, limit) = paging(&q)?;
    Ok(page_json(store::list_models(&state.db, after, limit).await?, model_json))
}

async fn delete_model(State(state): Shared, Path(id): Path<String>) -> Result<StatusCode> {
    let id = uuid_id("model", &id)?;
    if !store::delete_model(&state.db, &id).await? {
        return Err(ServiceError::NotFound { what: "model", id });
    }
    state.cache.forget_model(&id);
    Ok(StatusCode::NO_CONTENT)
}

async fn download_model(State(state): Shared, Path(id): Path<String>) -> Result<Response> {
    let id = uuid_id("model", &id)?;
    let (hpm, _) = store::model_blobs(&state.db, &id)
        .await?
        .ok_or(ServiceError::NotFound { what: "model", id: id.clone() })?;
    Ok((
        [
            (header::CONTENT_TYPE, "application/octet-stream".to_string()),
            (header::CONTENT_DISPOSITION, format!("attachment; filename=\"{id}.hpm\"")),
        ],
        hpm,
    )
        .into_response())
}

async fn import_model(
    State(state): Shared,
    multipart: std::result::Result<Multipart, axum::extract::multipart::MultipartRejection>,
) -> Result<Response> {
    let fields = fields(multipart, &["model"]).await?;
    let hpm = required(&fields, "model")?.clone();
    let checked = {
        let hpm = hpm.clone();
        tokio::task::spawn_blocking(move || read_model(&hpm).map(|f| f.metadata))
            .await
            .map_err(|e| ServiceError::Internal(format!("model parsing: {e}")))?
    };
    let meta = checked.map_err(ApiError::Model)?;
    let id = uuid::Uuid::new_v4().to_string();
    store::insert_model(
        &state.db,
        &NewModel { id: &id, hpm: &hpm, metadata: &meta, sketch: None, job_id: None },
    )
    .await?;
    let row = store::get_model(&state.db, &id)
        .await?
        .ok_or_else(|| ServiceError::Internal("model vanished after insert".into()))?;
    Ok((
        StatusCode::CREATED,
        [(header::LOCATION, format!("/v1/models/{id}"))],
        Json(model_json(row)),
    )
        .into_response())
}

// ---------------------------------------------------------------------------------------
// Renders.

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RenderQuery {
    azimuth_deg: Option<f64>,
    elevation_deg: Option<f64>,
    mesh_id: Option<String>,
    layers: Option<String>,
    format: Option<String>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RenderBody {
    camera: Option<serde_json::Value>,
    azimuth_deg: Option<f64>,
    elevation_deg: Option<f64>,
    mesh_id: Option<String>,
    layers: Option<String>,
    format: Option<String>,
}

/// A render request, checked.
struct RenderSpec {
    camera: Option<Camera>,
    camera_key: String,
    azimuth_deg: f64,
    elevation_deg: f64,
    mesh_id: Option<String>,
    layers_text: String,
    format: RenderFormat,
}

impl RenderSpec {
    fn new(
        camera: Option<serde_json::Value>,
        azimuth: Option<f64>,
        elevation: Option<f64>,
        mesh: Option<String>,
        layers: Option<String>,
        format: Option<String>,
    ) -> Result<Self> {
        let bad = |e: ApiError| ServiceError::BadRequest(e.to_string());
        let azimuth_deg = api::check_angle("azimuth_deg", azimuth.unwrap_or(0.0)).map_err(bad)?;
        let elevation_deg =
            api::check_angle("elevation_deg", elevation.unwrap_or(0.0)).map_err(bad)?;
        let layers_text = layers.unwrap_or_else(|| "deviated".into());
        api::parse_layers(&layers_text).map_err(bad)?;
        let format = match format.as_deref().unwrap_or("svg") {
            "svg" => RenderFormat::Svg,
            "json" => RenderFormat::Json,
            other => {
                return Err(ServiceError::BadRequest(format!(
                    "format `{other}`: must be svg or json"
                )));
            }
        };
        let mesh_id = mesh
            .map(|m| {
                mesh_id(&m).map_err(|_| ServiceError::NotFound { what: "mesh", id: m.clone() })
            })
            .transpose()?;
        let camera_key = camera.as_ref().map(|c| c.to_string()).unwrap_or_default();
        let camera = camera
            .map(|c| {
                Camera::from_json(&c)
                    .map_err(|e| ServiceError::Invalid(ApiError::Camera(e).to_string()))
            })
            .transpose()?;
        Ok(Self { camera, camera_key, azimuth_deg, elevation_deg, mesh_id, layers_text, format })
    }

    fn etag(&self, model_id: &str) -> String {
        let key = format!(
            "{model_id}|{:?}|{}|{}|{}|{}|{:?}",
            self.mesh_id,
            self.camera_key,
            self.azimuth_deg,
            self.elevation_deg,
            self.layers_text,
            self.format
        );
        format!("\"{}\"", &sha256_hex(key.as_bytes())[..32])
    }
}

async fn render_get(
    State(state): Shared,
    Path(id): Path<String>,
    headers: HeaderMap,
    q: std::result::Result<Query<RenderQuery>, QueryRejection>,
) -> Result<Response> {
    let q = query(q)?;
    let spec =
        RenderSpec::new(None, q.azimuth_deg, q.elevation_deg, q.mesh_id, q.layers, q.format)?;
    render(&state, &id, &headers, spec).await
}

async fn render_post(
    State(state): Shared,
    Path(id): Path<String>,
    headers: HeaderMap,
    body: std::result::Result<Json<RenderBody>, JsonRejection>,
) -> Result<Response> {
    let Json(b) = body.map_err(|e| match e {
        JsonRejection::MissingJsonContentType(_) => ServiceError::UnsupportedMediaType(format!(
            "expected an application/json body: {}",
            e.body_text()
        )),
        JsonRejection::BytesRejection(_) if e.status() == StatusCode::PAYLOAD_TOO_LARGE => {
            ServiceError::TooLarge(e.body_text())
        }
        JsonRejection::JsonDataError(_) => ServiceError::Invalid(e.body_text()),
        _ => ServiceError::BadRequest(e.body_text()),
    })?;
    let camera = b
        .camera
        .ok_or_else(|| ServiceError::Invalid("missing field `camera` (camera JSON)".into()))?;
    let spec = RenderSpec::new(
        Some(camera),
        b.azimuth_deg,
        b.elevation_deg,
        b.mesh_id,
        b.layers,
        b.format,
    )?;
    render(&state, &id, &headers, spec).await
}

async fn render(
    state: &Arc<AppState>,
    id: &str,
    headers: &HeaderMap,
    spec: RenderSpec,
) -> Result<Response> {
    let id = uuid_id("model", id)?;
    let etag = spec.etag(&id);
    let model = loaded_model(state, &id).await?;
    let surface = match &spec.mesh_id {
        Some(mesh) => prepared_mesh(state, mesh).await?,
        None => model.surface.clone().ok_or_else(|| {
            ServiceError::Invalid(format!("model `{id}` carries no mesh: pass mesh_id"))
        })?,
    };
    if headers
        .get(header::IF_NONE_MATCH)
        .and_then(|v| v.to_str().ok())
        .is_some_and(|v| v.split(',').any(|t| t.trim() == etag || t.trim() == "*"))
    {
        return Ok((StatusCode::NOT_MODIFIED, [(header::ETAG, etag)]).into_response());
    }
    let _slot = state
        .render_slots
        .acquire()
        .await
        .map_err(|_| ServiceError::Unavailable("the server is shutting down".into()))?;
    let format = spec.format;
    let torch_threads = state.config.torch_threads;
    let rendered = tokio::task::spawn_blocking(move || {
        if torch_threads > 0 {
            // Per thread under OpenMP; the blocking pool's threads start with the default.
            tch::set_num_threads(torch_threads as i32);
        }
        let layers = api::parse_layers(&spec.layers_text)?;
        let camera = spec.camera.as_ref().unwrap_or(&model.training_camera);
        // The training sketch lives in the training camera's image: only drawn there.
        let sketch = model.sketch.as_ref().filter(|s| s.image == Some(camera.image));
        let view = ViewRequest {
            camera,
            azimuth_deg: spec.azimuth_deg,
            elevation_deg: spec.elevation_deg,
            layers,
            format,
            sketch,
        };
        // Only the network's forward pass holds the model's lock; contours and
        // regularization of concurrent renders of one model run in parallel.
        api::render_view_with(&surface, &view, |contours, camera, normalization| {
            model.model.lock().unwrap_or_else(|p| p.into_inner()).deviate(
                contours,
                camera,
                normalization,
            )
        })
    })
    .await
    .map_err(|e| ServiceError::Internal(format!("render: {e}")))?;
    let text = rendered.map_err(|e| match e {
        ApiError::NoSketch => ServiceError::Invalid(format!("layers: model `{id}` has no sketch for this view (only models trained here, in their training camera)")),
        other => ServiceError::from(other),
    })?;
    let content_type = match format {
        RenderFormat::Svg => "image/svg+xml",
        RenderFormat::Json => "application/json",
    };
    Ok((
        [
            (header::CONTENT_TYPE, content_type.to_string()),
            (header::ETAG, etag),
            (header::CACHE_CONTROL, "private, max-age=3600".to_string()),
        ],
        text,
    )
        .into_response())
}

/// The model from the cache, or loaded from the store (and cached).
async fn loaded_model(state: &Arc<AppState>, id: &str) -> Result<Arc<LoadedModel>> {
    if let Some(m) = state.cache.model(id) {
        return Ok(m);
    }
    let (hpm, sketch) = store::model_blobs(&state.db, id)
        .await?
        .ok_or_else(|| ServiceError::NotFound { what: "model", id: id.to_string() })?;
    let (mesh_limits, sketch_limits) = (state.config.mesh_limits(), state.config.sketch_limits());
    let id_owned = id.to_string();
    let loaded = tokio::task::spawn_blocking(move || -> Result<LoadedModel> {
        // Stored models were checked when written; a failure here is the store's fault.
        let internal = |what: &str, e: &dyn std::fmt::Display| {
            ServiceError::Internal(format!("stored model `{id_owned}`: {what}: {e}"))
        };
        let file = read_model(&hpm).map_err(|e| internal("file", &e))?;
        let training_camera = Camera::from_json(&file.metadata.training_camera)
            .map_err(|e| internal("training camera", &e))?;
        let surface = match &file.mesh_obj {
            Some(obj) => Some(Arc::new(Surface::new(
                parse_obj(obj, &mesh_limits).map_err(|e| internal("embedded mesh", &e))?,
                SurfaceParams::default(),
            ))),
            None => None,
        };
        let sketch: Option<Sketch> = match sketch {
            Some(bytes) => Some(
                parse_sketch_sniffed(&bytes, &sketch_limits).map_err(|e| internal("sketch", &e))?,
            ),
            None => None,
        };
        Ok(LoadedModel {
            model: std::sync::Mutex::new(file.model),
            metadata: file.metadata,
            training_camera,
            surface,
            sketch,
        })
    })
    .await
    .map_err(|e| ServiceError::Internal(format!("model loading: {e}")))??;
    let loaded = Arc::new(loaded);
    state.cache.put_model(id, loaded.clone());
    Ok(loaded)
}

async fn prepared_mesh(state: &Arc<AppState>, id: &str) -> Result<Arc<Surface>> {
    if let Some(s) = state.cache.mesh(id) {
        return Ok(s);
    }
    let obj = store::mesh_obj(&state.db, id)
        .await?
        .ok_or_else(|| ServiceError::NotFound { what: "mesh", id: id.to_string() })?;
    let limits = state.config.mesh_limits();
    let surface = tokio::task::spawn_blocking(move || {
        parse_obj(&obj, &limits).map(|m| Arc::new(Surface::new(m, SurfaceParams::default())))
    })
    .await
    .map_err(|e| ServiceError::Internal(format!("mesh preparation: {e}")))?
    .map_err(|e| ServiceError::Internal(format!("stored mesh `{id}`: {e}")))?;
    state.cache.put_mesh(id, surface.clone());
    Ok(surface)
}

//! `/v1/training-jobs`: the queue. Inputs are checked when a job is posted (4xx); the
//! workers train later.

use std::sync::Arc;
use std::time::Duration;

use axum::Json;
use axum::body::Bytes;
use axum::extract::State;
use axum::http::{HeaderValue, StatusCode, header};
use axum::response::{IntoResponse, Response};
use serde::Deserialize;
use utoipa::ToSchema;

use super::blocking::blocking;
use super::extract::{Fields, Form, FromFields, Id, ListOrder, MeshField, Query, paging};
use super::meshes::{check_mesh, check_stored_up, parse_up};
use super::openapi::{
    BadRequest, Conflict, Invalid, NotFound, TooLarge, TooManyRequests, UnsupportedMediaType,
};
use super::work::{SlotWork, parsed_sketch};
use crate::api::{self, ApiError, CameraFitRequest, JobCostInput, TrainingCamera};
use crate::cancel::CancelFlag;
use crate::io::camera::{Camera, ImageSize};
use crate::service::error::ServiceError;
use crate::service::resources::{
    JobAttemptsView, JobId, JobStatus, MeshId, Page, ResourceId, TrainingJobView, check_model_name,
};
use crate::service::store::NewJob;
use crate::service::{AppState, events};

/// The longest `wait`, seconds (and always under the request timeout).
pub const MAX_WAIT_SECS: u64 = 25;
/// How often a waiting request reads the job: as often as workers write progress.
const WAIT_POLL: Duration = Duration::from_millis(250);
/// When a job refused by a full queue may be submitted again, seconds: jobs start as often as
/// a worker finishes one, every few seconds to minutes.
const QUEUE_FULL_RETRY_AFTER_SECS: u64 = 30;

/// The form of a new job.
#[derive(ToSchema)]
pub struct TrainingJobForm {
    /// OBJ file (or give mesh_id); its part's `filename` is kept as the mesh's `file_name`.
    #[schema(value_type = Option<String>, format = Binary)]
    mesh: Option<Bytes>,
    /// The `mesh` part's file name, checked.
    #[schema(ignore)]
    mesh_file_name: Option<String>,
    /// Id of an uploaded mesh (or give mesh).
    mesh_id: Option<String>,
    /// SVG, stroke JSON, DifferSketching JSON, or a PNG or JPEG picture of the drawing
    /// (vectorized; its pixels are the image), in the camera's image; told by its content.
    /// Up to 4 times: sketches of the mesh from different views by the same artist, which
    /// determine the perspective better than one (the model's training view is the first).
    #[schema(value_type = Vec<String>, format = Binary, min_items = 1, max_items = 4)]
    sketch: Vec<Bytes>,
    /// Camera JSON (SPEC §3), or `auto` (the default when absent): the worker fits the
    /// camera to the sketch first (stage `fitting_camera`), as `POST /v1/camera-fits` does.
    /// With several sketches: once per sketch in the same order, or one `auto` for all; the
    /// automatic ones are fitted together with one field of view (a given perspective
    /// camera's when there is one).
    #[schema(value_type = Option<Vec<String>>)]
    camera: Vec<String>,
    /// With an automatic camera: the sketch's image, `WIDTHxHEIGHT` (default: the size
    /// the sketch gives; needed for DifferSketching JSON).
    image: Option<String>,
    /// With an automatic camera: `perspective` (default) or `orthographic`.
    projection: Option<String>,
    /// With an automatic camera: its vertical field of view in degrees when it is known,
    /// fixed instead of fitted (one sketch rarely tells it).
    #[schema(value_type = Option<f64>)]
    fov_y_deg: Option<String>,
    /// With an automatic camera: fail the job instead of training when the fit's confidence
    /// is below this (0–1).
    #[schema(value_type = Option<f64>)]
    min_fit_confidence: Option<String>,
    /// With `mesh`: which way is up in the file (`+y` default, `+z`, … or `x,y,z`), as
    /// `POST /v1/meshes` takes it; the model keeps it. A stored mesh (`mesh_id`) keeps its own.
    up: Option<String>,
    /// Training configuration JSON; every field optional.
    config: Option<String>,
    /// The job's label, shown in lists (1–120 characters, the rules of a model's name); the
    /// model it trains takes it.
    #[schema(min_length = 1, max_length = 120)]
    name: Option<String>,
    /// Scale a sketch drawn for another image size.
    #[schema(value_type = Option<bool>)]
    rescale_sketch: bool,
}

impl FromFields for TrainingJobForm {
    const FIELDS: &'static [&'static str] = &[
        "mesh",
        "mesh_id",
        "sketch",
        "camera",
        "image",
        "projection",
        "fov_y_deg",
        "min_fit_confidence",
        "up",
        "config",
        "rescale_sketch",
        "name",
    ];
    const REPEATABLE: &'static [(&'static str, usize)] =
        &[("sketch", api::MAX_TRAINING_SKETCHES), ("camera", api::MAX_TRAINING_SKETCHES)];
    fn from_fields(mut fields: Fields) -> Result<Self, ServiceError> {
        let sketch = fields.all("sketch");
        if sketch.is_empty() {
            return Err(ServiceError::BadRequest("missing form field `sketch`".into()));
        }
        let camera = fields
            .all("camera")
            .into_iter()
            .map(|b| {
                String::from_utf8(b.to_vec()).map_err(|_| {
                    ServiceError::Invalid("form field `camera` is not UTF-8 text".into())
                })
            })
            .collect::<Result<Vec<String>, _>>()?;
        let rescale_sketch = match fields.text("rescale_sketch")?.as_deref() {
            None | Some("false") => false,
            Some("true") => true,
            Some(other) => {
                return Err(ServiceError::BadRequest(format!(
                    "rescale_sketch `{other}`: must be true or false"
                )));
            }
        };
        let name = fields
            .text("name")?
            .map(|given| check_model_name(&given))
            .transpose()
            .map_err(ServiceError::Invalid)?;
        let mesh_file_name = fields.file_name("mesh")?;
        Ok(TrainingJobForm {
            name,
            mesh_file_name,
            camera,
            image: fields.text("image")?,
            projection: fields.text("projection")?,
            fov_y_deg: fields.text("fov_y_deg")?,
            min_fit_confidence: fields.text("min_fit_confidence")?,
            up: fields.text("up")?,
            rescale_sketch,
            config: fields.text("config")?,
            mesh_id: fields.text("mesh_id")?,
            sketch,
            mesh: fields.bytes("mesh"),
        })
    }
}

/// Queue a training job. Inputs are checked now (4xx), training happens later.
#[utoipa::path(post, path = "/training-jobs", operation_id = "createTrainingJob",
    request_body(content = TrainingJobForm, content_type = "multipart/form-data"),
    responses(
        (status = 202, description = "Queued.", body = TrainingJobView,
            headers(("Location" = String, description = "The new resource."))),
        (status = 400, response = BadRequest),
        (status = 413, response = TooLarge),
        (status = 415, response = UnsupportedMediaType),
        (status = 422, response = Invalid),
        (status = 429, response = TooManyRequests),
    ))]
pub async fn create_job(
    State(state): State<Arc<AppState>>,
    Form(form): Form<TrainingJobForm>,
) -> Result<Response, ServiceError> {
    let cameras = training_cameras(&form)?;
    let queued = state.store.queued_job_count().await?;
    if queued >= state.config.max_queued_jobs {
        return Err(ServiceError::TooManyRequests {
            detail: format!(
                "the queue holds {queued} jobs, its limit (--max-queued-jobs {}): submit again \
                 once some have started",
                state.config.max_queued_jobs
            ),
            retry_after_secs: QUEUE_FULL_RETRY_AFTER_SECS,
        });
    }
    let config = form.config.as_deref().unwrap_or("{}");
    let train_config = api::parse_train_config(config.as_bytes())?;
    let mut images = Vec::with_capacity(cameras.len());
    for (i, (sketch, camera)) in form.sketch.iter().zip(&cameras).enumerate() {
        let checked = check_sketch(&state, sketch.clone(), camera, form.rescale_sketch).await;
        images.push(checked.map_err(|e| match e {
            ServiceError::Invalid(why) if cameras.len() > 1 => {
                ServiceError::Invalid(format!("sketch {}: {why}", i + 1))
            }
            other => other,
        })?);
    }
    let (camera, image) = (cameras[0].clone(), images[0]);
    let up = form.up.as_deref().map(|t| parse_up(Some(t))).transpose()?;
    let (mesh_id, upload) = match MeshField::from_parts(form.mesh, form.mesh_id)? {
        MeshField::Upload(obj) => {
            let mesh = check_mesh(&state, obj.clone()).await?;
            check_stored_up(&state, &mesh.id, up).await?;
            (mesh.id, Some((obj, mesh.vertices, mesh.faces)))
        }
        MeshField::Stored(_) if up.is_some() => {
            return Err(ServiceError::BadRequest(
                "`up` goes with an uploaded `mesh`; a stored mesh (`mesh_id`) keeps the up axis \
                 of its upload"
                    .into(),
            ));
        }
        MeshField::Stored(given) => (existing_mesh(&state, &given).await?, None),
    };
    // The work this job will cause, against the server's budget (issue 11): a 422 with the
    // estimate. Preparing the mesh for it is render work: under a slot.
    let obj: Bytes = match &upload {
        Some((obj, _, _)) => obj.clone(),
        None => {
            state.store.mesh_obj(mesh_id.as_str()).await?.map(|m| Bytes::from(m.0)).ok_or_else(
                || ServiceError::Invalid(format!("mesh_id `{mesh_id}`: no such mesh")),
            )?
        }
    };
    let work = SlotWork::start_long(&state).await?;
    let (limits, budget) = (state.config.mesh_limits(), state.config.training_budget());
    let camera_given = match &camera {
        TrainingCamera::Given(c) => Some(c.as_ref().clone()),
        TrainingCamera::Fitted(_) => None,
    };
    let (views, fitted) =
        (cameras.len(), cameras.iter().any(|c| matches!(c, TrainingCamera::Fitted(_))));
    let cost = blocking("training cost", move || {
        let job = JobCostInput {
            mesh_obj: &obj,
            mesh_limits: &limits,
            camera: camera_given.as_ref(),
            image,
            views,
            fitted,
        };
        api::check_job_cost(&job, &train_config, &budget)
    })
    .await??;
    drop(work);
    tracing::info!(cost = %cost.summary(), "training job accepted");
    let id = JobId::new_random();
    let other_views: Vec<(&[u8], String)> = form
        .sketch
        .iter()
        .zip(&cameras)
        .skip(1)
        .map(|(s, c)| (s.as_ref(), c.to_stored()))
        .collect();
    let job = NewJob {
        id: &id,
        mesh_id: &mesh_id,
        mesh: upload.as_ref().map(|(obj, v, f)| (obj.as_ref(), *v, *f)),
        mesh_up_axis: &up.unwrap_or_default().name(),
        mesh_file_name: form.mesh_file_name.as_deref(),
        name: form.name.as_deref(),
        sketch: &form.sketch[0],
        camera: &camera.to_stored(),
        config,
        rescale_sketch: form.rescale_sketch,
        other_views: &other_views,
    };
    let view = state.store.insert_job(&job).await?;
    state.job_added.notify_one();
    Ok((StatusCode::ACCEPTED, [(header::LOCATION, format!("/v1/training-jobs/{id}"))], Json(view))
        .into_response())
}

/// The form's camera per sketch: camera JSON, or `auto`/absent for one fitted first (then
/// `image`, `projection`, `fov_y_deg` and `min_fit_confidence` say how, for every automatic
/// one; they are refused when no camera is automatic).
fn training_cameras(form: &TrainingJobForm) -> Result<Vec<TrainingCamera>, ServiceError> {
    let sketches = form.sketch.len();
    let texts: Vec<&str> = match form.camera.as_slice() {
        [] => vec!["auto"; sketches],
        [one] if one.trim() == "auto" => vec!["auto"; sketches],
        cameras if cameras.len() == sketches => cameras.iter().map(|c| c.trim()).collect(),
        cameras => {
            return Err(ServiceError::BadRequest(format!(
                "{sketches} `sketch` and {} `camera` fields: give one camera per sketch, in the \
                 same order, or one `auto` for all",
                cameras.len()
            )));
        }
    };
    let fitted = texts.contains(&"auto");
    if !fitted
        && (form.image.is_some()
            || form.projection.is_some()
            || form.fov_y_deg.is_some()
            || form.min_fit_confidence.is_some())
    {
        return Err(ServiceError::BadRequest(
            "`image`, `projection`, `fov_y_deg` and `min_fit_confidence` go with `camera` auto \
             (a fitted camera), not with a given one"
                .into(),
        ));
    }
    let request = if fitted { Some(fit_request(form)?) } else { None };
    texts
        .iter()
        .map(|text| match (*text, &request) {
            ("auto", Some(request)) => Ok(TrainingCamera::Fitted(request.clone())),
            (json, _) => {
                let camera = Camera::from_json_str(json).map_err(ApiError::Camera)?;
                Ok(TrainingCamera::Given(Box::new(camera)))
            }
        })
        .collect()
}

/// How the form's automatic cameras are fitted, checked now: a 4xx at submission, not a
/// failed job later.
fn fit_request(form: &TrainingJobForm) -> Result<CameraFitRequest, ServiceError> {
    let image = form.image.as_deref().map(api::parse_image_size).transpose()?;
    let projection = form.projection.as_deref().unwrap_or("perspective").trim();
    api::parse_projection("projection", projection)?;
    let number = |name: &str, text: &Option<String>| {
        text.as_deref().map(|t| parse_number(name, t)).transpose()
    };
    let request = CameraFitRequest {
        image,
        projection: projection.to_string(),
        seed: 0,
        fov_y_deg: number("fov_y_deg", &form.fov_y_deg)?,
        min_fit_confidence: number("min_fit_confidence", &form.min_fit_confidence)?,
    };
    request.params(1.0)?;
    Ok(request)
}

/// Parses the sketch and fits it to the camera's image, or, for a camera still to be fitted,
/// to the image the request or the sketch gives (on the blocking pool). Returns that image.
async fn check_sketch(
    state: &AppState,
    sketch: Bytes,
    camera: &TrainingCamera,
    rescale: bool,
) -> Result<ImageSize, ServiceError> {
    let (image, rescale) = match camera {
        TrainingCamera::Given(camera) => (Some(camera.image), rescale),
        TrainingCamera::Fitted(fit) => (fit.image, true),
    };
    // The request's end (a timeout, the client gone) stops a picture's vectorizing.
    let cancel = CancelFlag::new();
    let _stop = cancel.cancel_on_drop();
    let sketch = parsed_sketch(state, sketch, &cancel).await?;
    let checked =
        blocking("sketch check", move || api::sketch_in_image(sketch, image, rescale)).await?;
    Ok(checked.map(|(_, image)| image)?)
}

/// The `mesh_id` form field: a stored mesh, or 422.
pub(super) async fn existing_mesh(state: &AppState, given: &str) -> Result<MeshId, ServiceError> {
    let id = MeshId::parse(given.trim())
        .ok_or_else(|| ServiceError::Invalid(format!("mesh_id `{given}`: no such mesh")))?;
    if state.store.get_mesh(&id).await?.is_none() {
        return Err(ServiceError::Invalid(format!("mesh_id `{id}`: no such mesh")));
    }
    Ok(id)
}

/// `GET /v1/training-jobs/{id}`'s parameters.
#[derive(Deserialize, utoipa::IntoParams)]
#[serde(deny_unknown_fields)]
#[into_params(parameter_in = Query)]
pub struct JobQuery {
    /// Long-poll: answer as soon as the job has ended (succeeded, failed or cancelled), or
    /// after this many seconds with its current state, whichever comes first. At most 25
    /// and under the server's request timeout.
    #[param(value_type = Option<u64>, minimum = 0, maximum = 25, default = 0)]
    wait: Option<String>,
}

/// The job, with its progress while it runs; `wait` long-polls until it ends.
#[utoipa::path(get, path = "/training-jobs/{id}", operation_id = "getTrainingJob",
    params(("id" = String, Path, description = "The job's id (a UUID)."), JobQuery),
    responses(
        (status = 200, description = "The job, with its progress while it runs.",
            body = TrainingJobView),
        (status = 400, response = BadRequest),
        (status = 404, response = NotFound),
    ))]
pub async fn get_job(
    State(state): State<Arc<AppState>>,
    Id(id): Id<JobId>,
    Query(q): Query<JobQuery>,
) -> Result<Json<TrainingJobView>, ServiceError> {
    let wait = wait_bound(&state, q.wait.as_deref())?;
    let deadline = tokio::time::Instant::now() + wait;
    loop {
        let job = state
            .store
            .get_job(&id)
            .await?
            .ok_or_else(|| ServiceError::not_found::<JobId>(id.as_str()))?;
        let now = tokio::time::Instant::now();
        if job.status.has_ended() || now >= deadline || state.is_shutting_down() {
            return Ok(Json(job));
        }
        tokio::time::sleep(WAIT_POLL.min(deadline - now)).await;
    }
}

/// `wait` seconds as a duration: at most [`MAX_WAIT_SECS`], and a second under the request
/// timeout so the answer is the job rather than a 408.
fn wait_bound(state: &AppState, wait: Option<&str>) -> Result<Duration, ServiceError> {
    let timeout = state.config.request_timeout.as_secs();
    let max = MAX_WAIT_SECS.min(timeout.saturating_sub(1));
    let Some(text) = wait else { return Ok(Duration::ZERO) };
    match text.parse::<u64>() {
        Ok(seconds) if seconds <= max => Ok(Duration::from_secs(seconds)),
        _ => {
            let why = if max < MAX_WAIT_SECS {
                format!(" (the server's request timeout is {timeout} s)")
            } else {
                String::new()
            };
            Err(ServiceError::BadRequest(format!(
                "wait `{text}`: must be a whole number of seconds in 0..={max}{why}"
            )))
        }
    }
}

/// The job's live events (Server-Sent Events), until it ends.
///
/// `event: progress` (with an increasing `id:`; data: one line of `TrainingProgress` JSON)
/// at the start and whenever the job's status, stage, progress, iteration or loss changed
/// (the store is read every 250 ms); `event: end` (data: the whole `TrainingJob`) once it
/// succeeded, failed or was cancelled, and the stream closes; a job already ended gets one
/// `progress` and its `end` at once. A comment line every 15 s keeps an idle stream open.
/// The stream is bounded: after `HP_MAX_EVENT_STREAM_SECS` (or when the server stops) it sends
/// `event: timeout` and closes, and the client reconnects; `event: error` (a problem document)
/// if the job is deleted meanwhile. It is not subject to the request timeout.
#[utoipa::path(get, path = "/training-jobs/{id}/events", operation_id = "trainingJobEvents",
    params(("id" = String, Path, description = "The job's id (a UUID).")),
    responses(
        (status = 200, description = "The event stream: `progress` events (data: \
            `TrainingProgress`), then `end` (data: `TrainingJob`), or `timeout`.",
            body = String, content_type = "text/event-stream"),
        (status = 404, response = NotFound),
        (status = 429, response = TooManyRequests),
    ))]
pub async fn job_events(
    State(state): State<Arc<AppState>>,
    Id(id): Id<JobId>,
) -> Result<Response, ServiceError> {
    let job = state
        .store
        .get_job(&id)
        .await?
        .ok_or_else(|| ServiceError::not_found::<JobId>(id.as_str()))?;
    let slot = events::StreamSlot::take(&state, &id).map_err(|full| {
        let detail = match full {
            events::StreamsFull::Job => format!(
                "this job has {} event streams open already, its limit",
                events::MAX_STREAMS_PER_JOB
            ),
            events::StreamsFull::Server(total) => format!(
                "the server has {total} event streams open, its limit (half of \
                 --max-connections, so that the rest serve other requests)"
            ),
        };
        ServiceError::TooManyRequests {
            detail,
            retry_after_secs: events::STREAMS_FULL_RETRY_AFTER_SECS,
        }
    })?;
    let mut response = events::job_events(state, job, slot).into_response();
    // Proxies (nginx) would otherwise buffer the stream.
    response.headers_mut().insert("x-accel-buffering", HeaderValue::from_static("no"));
    Ok(response)
}

/// The job's attempts: every start, the replica that ran it, when, and how it ended. A job
/// whose replica died is taken over by another once the lease expires; its attempt then ends
/// `lease_expired` at the lease's end, before the next attempt starts.
#[utoipa::path(get, path = "/training-jobs/{id}/attempts", operation_id = "trainingJobAttempts",
    params(("id" = String, Path, description = "The job's id (a UUID).")),
    responses(
        (status = 200, description = "The attempts, oldest first.", body = JobAttemptsView),
        (status = 404, response = NotFound),
    ))]
pub async fn job_attempts(
    State(state): State<Arc<AppState>>,
    Id(id): Id<JobId>,
) -> Result<Json<JobAttemptsView>, ServiceError> {
    let items = state
        .store
        .job_attempts(&id)
        .await?
        .ok_or_else(|| ServiceError::not_found::<JobId>(id.as_str()))?;
    Ok(Json(JobAttemptsView { items }))
}

/// `GET /v1/training-jobs`'s parameters.
#[derive(Deserialize, utoipa::IntoParams)]
#[serde(deny_unknown_fields)]
#[into_params(parameter_in = Query)]
pub struct JobListQuery {
    /// Items per page.
    #[param(minimum = 1, maximum = 100, default = 20)]
    limit: Option<i64>,
    /// The `next_cursor` of the previous page (of the same `order`).
    cursor: Option<String>,
    /// `asc`: oldest first (the default); `desc`: newest first.
    #[param(value_type = Option<ListOrder>, default = "asc")]
    order: Option<String>,
    /// Only jobs with this status.
    #[param(value_type = Option<JobStatus>)]
    status: Option<String>,
}

/// Training jobs, oldest first (`order=desc`: newest first).
#[utoipa::path(get, path = "/training-jobs", operation_id = "listTrainingJobs",
    params(JobListQuery),
    responses(
        (status = 200, description = "A page of jobs.", body = Page<TrainingJobView>),
        (status = 400, response = BadRequest),
    ))]
pub async fn list_jobs(
    State(state): State<Arc<AppState>>,
    Query(q): Query<JobListQuery>,
) -> Result<Json<Page<TrainingJobView>>, ServiceError> {
    let spec = paging(q.limit, q.cursor.as_deref(), q.order.as_deref())?;
    let status = q
        .status
        .map(|s| {
            JobStatus::parse(&s).ok_or_else(|| {
                let all: Vec<_> = JobStatus::ALL.iter().map(|s| s.as_str()).collect();
                ServiceError::BadRequest(format!("status `{s}`: one of {}", all.join(", ")))
            })
        })
        .transpose()?;
    Ok(Json(state.store.list_jobs(status, spec).await?))
}

/// Cancel: a queued job is cancelled at once (200); a running one stops within a few
/// seconds (202), whichever replica trains it; an ended one (succeeded, failed, cancelled)
/// is returned as it is (200), so a retried cancel is harmless.
#[utoipa::path(post, path = "/training-jobs/{id}/cancel", operation_id = "cancelTrainingJob",
    params(("id" = String, Path, description = "The job's id (a UUID).")),
    responses(
        (status = 200, description = "Cancelled, or had ended already (its `status` says \
            how).", body = TrainingJobView),
        (status = 202, description = "Cancellation requested; the job becomes `cancelled` \
            within a few seconds.", body = TrainingJobView),
        (status = 404, response = NotFound),
    ))]
pub async fn cancel_job(
    State(state): State<Arc<AppState>>,
    Id(id): Id<JobId>,
) -> Result<Response, ServiceError> {
    let not_found = || ServiceError::not_found::<JobId>(id.as_str());
    state.store.cancel_job(&id).await?.ok_or_else(not_found)?;
    // A running job's replica (any replica) reads the request at its next lease renewal,
    // within a second; one whose lease had expired was cancelled at once.
    let view = state.store.get_job(&id).await?.ok_or_else(not_found)?;
    let code =
        if view.status == JobStatus::Running { StatusCode::ACCEPTED } else { StatusCode::OK };
    Ok((code, Json(view)).into_response())
}

/// Delete an ended job (succeeded, failed or cancelled; its model stays). A queued or running
/// job is not deleted (409): cancel it first, so that a retried cancel never erases history.
#[utoipa::path(delete, path = "/training-jobs/{id}", operation_id = "deleteTrainingJob",
    params(("id" = String, Path, description = "The job's id (a UUID).")),
    responses(
        (status = 204, description = "Deleted; its model, if any, stays."),
        (status = 404, response = NotFound),
        (status = 409, response = Conflict),
    ))]
pub async fn delete_job(
    State(state): State<Arc<AppState>>,
    Id(id): Id<JobId>,
) -> Result<StatusCode, ServiceError> {
    let status = state
        .store
        .delete_ended_job(&id)
        .await?
        .ok_or_else(|| ServiceError::not_found::<JobId>(id.as_str()))?;
    if status.has_ended() {
        return Ok(StatusCode::NO_CONTENT);
    }
    Err(ServiceError::Conflict(format!(
        "training job `{id}` is {status}: cancel it first (`POST \
         /v1/training-jobs/{id}/cancel`), then delete it once it has ended"
    )))
}

/// A form's number field: a finite decimal (422 naming the field).
pub(super) fn parse_number(name: &str, text: &str) -> Result<f64, ServiceError> {
    text.trim().parse::<f64>().ok().filter(|v| v.is_finite()).ok_or_else(|| {
        ServiceError::BadRequest(format!("{name} `{text}`: must be a finite number"))
    })
}

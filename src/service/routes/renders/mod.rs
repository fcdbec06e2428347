//! `/v1/models/{id}/render`: a model's deviation drawn on a mesh, in its training camera
//! (turned by view offsets) or in a camera the request gives.

mod request;

use std::sync::Arc;

use axum::extract::State;
use axum::http::{HeaderMap, StatusCode};
use axum::response::{IntoResponse, Response};
use headers::ETag;

use self::request::{RenderBody, RenderQuery, RenderSpec, TurntableQuery, Views};
use super::blocking::blocking;
use super::extract::{Id, Json, Query};
use super::format::{Format, animation, check_animation_size, picture};
use super::negotiation::{body_response, client_has, with_validator};
use super::openapi::{
    BadRequest, Invalid, NotFound, NotModified, TooLarge, UnsupportedMediaType, body,
};
use super::work::{Slot, SlotWork, loaded_model, prepared_mesh, still_stored};
use crate::api::{self, Surface, ViewRequest};
use crate::cancel::CancelFlag;
use crate::service::AppState;
use crate::service::cache::{RenderableModel, RenderedOutput};
use crate::service::error::ServiceError;
use crate::service::resources::{ModelId, TurntableFrame, TurntableView};

/// Draw a mesh (default the model's training mesh) with the model's deviation, in its
/// training camera, the object turned by the view offsets.
#[utoipa::path(get, path = "/models/{id}/render", operation_id = "renderModel",
    params(
        ("id" = String, Path, description = "The model's id (a UUID)."),
        RenderQuery,
        ("If-None-Match" = Option<String>, Header,
            description = "ETags of renders the client has (weak ones match too), or `*`."),
    ),
    responses(
        (status = 200, response = body::Rendered),
        (status = 304, response = NotModified),
        (status = 400, response = BadRequest),
        (status = 404, response = NotFound),
        (status = 422, response = Invalid),
    ))]
pub async fn render_get(
    State(state): State<Arc<AppState>>,
    Id(id): Id<ModelId>,
    headers: HeaderMap,
    Query(q): Query<RenderQuery>,
) -> Result<Response, ServiceError> {
    render(&state, id, &headers, RenderSpec::of_query(q)?).await
}

/// Draw with an explicit camera (the object turned by the view offsets in front of it).
#[utoipa::path(post, path = "/models/{id}/render", operation_id = "renderModelWithCamera",
    params(
        ("id" = String, Path, description = "The model's id (a UUID)."),
        ("If-None-Match" = Option<String>, Header,
            description = "ETags of renders the client has (weak ones match too), or `*`."),
    ),
    request_body = RenderBody,
    responses(
        (status = 200, response = body::Rendered),
        (status = 304, response = NotModified),
        (status = 400, response = BadRequest),
        (status = 404, response = NotFound),
        (status = 413, response = TooLarge),
        (status = 415, response = UnsupportedMediaType),
        (status = 422, response = Invalid),
    ))]
pub async fn render_post(
    State(state): State<Arc<AppState>>,
    Id(id): Id<ModelId>,
    headers: HeaderMap,
    Json(b): Json<RenderBody>,
) -> Result<Response, ServiceError> {
    render(&state, id, &headers, RenderSpec::of_body(b)?).await
}

/// Several views of one model side by side: the azimuths `azimuth_from_deg` to
/// `azimuth_to_deg` in steps of `azimuth_step_deg` (at most 361), each drawn as the single
/// render draws it (training camera, SVG), in one request: JSON of the views' SVGs, or
/// (`format=png`) an animated PNG of them.
#[utoipa::path(get, path = "/models/{id}/turntable", operation_id = "renderTurntable",
    params(
        ("id" = String, Path, description = "The model's id (a UUID)."),
        TurntableQuery,
        ("If-None-Match" = Option<String>, Header,
            description = "ETags of turntables the client has (weak ones match too), or `*`."),
    ),
    responses(
        (status = 200, description = "The views, in azimuth order: JSON, or an animated PNG \
            (`format=png`).",
            content((TurntableView = "application/json"), (Vec<u8> = "image/png")),
            headers(
                ("ETag" = String, description = "Strong validator from the model id and the \
                    view parameters."),
                ("Cache-Control" = String, description = "How long the client may reuse it."),
            )),
        (status = 304, response = NotModified),
        (status = 400, response = BadRequest),
        (status = 404, response = NotFound),
        (status = 422, response = Invalid),
    ))]
pub async fn render_turntable(
    State(state): State<Arc<AppState>>,
    Id(id): Id<ModelId>,
    headers: HeaderMap,
    Query(q): Query<TurntableQuery>,
) -> Result<Response, ServiceError> {
    render(&state, id, &headers, RenderSpec::of_turntable(q)?).await
}

/// Every render route's work: the response from the output cache when it holds it (the model
/// and mesh still stored), else the model and mesh under a render slot, the views drawn (one:
/// the drawing itself; a turntable: JSON of the views) and the response cached; with the
/// validator either way.
async fn render(
    state: &Arc<AppState>,
    id: ModelId,
    headers: &HeaderMap,
    spec: RenderSpec,
) -> Result<Response, ServiceError> {
    let tag = spec.etag(&id);
    let etag: ETag = tag
        .parse()
        .map_err(|_| ServiceError::Internal("render validator: not an entity tag".into()))?;
    if let Some(output) = state.cache.output(&tag) {
        if state.is_shutting_down() {
            return Err(ServiceError::Unavailable("the server is shutting down".into()));
        }
        // Outputs never change under their tag, but another replica may have deleted the
        // model or the mesh: then forget them, and answer as if nothing was cached (404).
        if still_stored(state, &output).await? {
            state.metrics.output_cache_hit();
            let response = if client_has(headers, &etag) {
                StatusCode::NOT_MODIFIED.into_response()
            } else {
                body_response(state, &tag, &output, headers)
            };
            return Ok(with_validator(response, etag));
        }
    }
    state.metrics.output_cache_miss();
    let work = SlotWork::start(state).await?;
    let (slot, cancel) = (&work.slot, &work.cancel);
    let model = loaded_model(state, &id, slot).await?;
    let surface = match &spec.mesh_id {
        Some(mesh) => prepared_mesh(state, mesh, slot, cancel).await?,
        None => model.surface.clone().ok_or_else(|| {
            ServiceError::Invalid(format!("model `{id}` carries no mesh: pass mesh_id"))
        })?,
    };
    if let Views::Turntable { azimuths, frame_ms: Some(_) } = &spec.views {
        let image = spec.camera.as_ref().unwrap_or(&model.training_camera).image;
        check_animation_size(image, spec.scale, azimuths.len())?;
    }
    let response = if client_has(headers, &etag) {
        StatusCode::NOT_MODIFIED.into_response()
    } else {
        let (format, views, elevation_deg) = (spec.format, spec.views.clone(), spec.elevation_deg);
        let spec_scale = spec.scale;
        let mesh = spec.mesh_id.clone();
        let drawn = draw(state, model, surface, spec, slot.clone(), cancel.clone()).await?;
        let (content_type, body) = match views {
            Views::One(_) => (format.content_type(), drawn.into_iter().next().unwrap_or_default()),
            Views::Turntable { frame_ms: Some(frame_ms), .. } => {
                let svgs: Vec<String> = drawn
                    .into_iter()
                    .map(|svg| String::from_utf8_lossy(&svg).into_owned())
                    .collect();
                let scale = spec_scale;
                let apng =
                    blocking("turntable animation", move || animation(&svgs, scale, frame_ms))
                        .await??;
                ("image/png", apng)
            }
            Views::Turntable { azimuths, frame_ms: None } => {
                let views = azimuths
                    .into_iter()
                    .zip(drawn)
                    .map(|(azimuth_deg, svg)| TurntableFrame {
                        azimuth_deg,
                        elevation_deg,
                        svg: String::from_utf8_lossy(&svg).into_owned(),
                    })
                    .collect();
                let json = serde_json::to_vec(&TurntableView { views })
                    .map_err(|e| ServiceError::Internal(format!("turntable: {e}")))?;
                ("application/json", json)
            }
        };
        let output = Arc::new(RenderedOutput::new(content_type, body.into(), id, mesh));
        state.cache.put_output(&tag, output.clone());
        body_response(state, &tag, &output, headers)
    };
    Ok(with_validator(response, etag))
}

/// Draws the views on the blocking pool, one after the other, holding the render slot until
/// the drawing stops: each view's body (SVG or JSON text, or a PNG picture of the SVG).
async fn draw(
    state: &AppState,
    model: Arc<RenderableModel>,
    surface: Arc<Surface>,
    spec: RenderSpec,
    slot: Slot,
    cancel: CancelFlag,
) -> Result<Vec<Vec<u8>>, ServiceError> {
    let torch_threads = state.config.torch_threads;
    blocking("render", move || {
        let _slot = slot;
        if torch_threads > 0 {
            // Per thread under OpenMP; the blocking pool's threads start with the default.
            tch::set_num_threads(torch_threads as i32);
        }
        let layers = api::parse_layers(&spec.layers_text)?;
        let camera = spec.camera.as_ref().unwrap_or(&model.training_camera);
        // The training sketch lives in the training camera's image: only drawn there.
        let sketch = model.sketch.as_ref().filter(|s| s.image == Some(camera.image));
        let mut bodies = Vec::with_capacity(spec.views.azimuths().len());
        for &azimuth_deg in spec.views.azimuths() {
            let view = ViewRequest {
                camera,
                azimuth_deg,
                elevation_deg: spec.elevation_deg,
                layers,
                format: spec.format.drawing(),
                sketch,
                placement: spec.placement,
                training: &model.training,
                training_up: model.training_up,
            };
            // Only the network's forward pass holds the model's lock; contours and
            // regularization of concurrent renders of one model run in parallel.
            let text = api::render_view_with(
                &surface,
                &view,
                &cancel,
                |contours, camera, normalization| {
                    model.model.lock().unwrap_or_else(|p| p.into_inner()).deviate_bounded(
                        contours,
                        camera,
                        normalization,
                    )
                },
            )?;
            bodies.push(match spec.format {
                Format::Png => picture(&text, spec.scale)?,
                Format::Svg | Format::Json => text.into_bytes(),
            });
        }
        Ok(bodies)
    })
    .await?
}

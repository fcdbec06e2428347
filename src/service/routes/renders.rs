//! `/v1/models/{id}/render`: a model's deviation drawn on a mesh, in its training camera
//! (turned by view offsets) or in a camera the request gives.

use std::sync::Arc;

use axum::extract::State;
use axum::http::{HeaderMap, HeaderValue, StatusCode, header};
use axum::response::{IntoResponse, Response};
use headers::{ETag, HeaderMapExt, IfNoneMatch};
use serde::Deserialize;
use utoipa::ToSchema;

use super::blocking::blocking;
use super::extract::{Id, Json, Query};
use super::openapi::{BadRequest, Invalid, NotFound, NotModified, TooLarge, UnsupportedMediaType};
use crate::api::{
    self, ApiError, Placement, RenderFormat, Surface, SurfaceParams, ViewRequest, sha256_hex,
};
use crate::cancel::{CancelFlag, CancelOnDrop};
use crate::io::camera::Camera;
use crate::io::mesh::{UpAxis, parse_obj};
use crate::io::picture::{PictureError, svg_to_png};
use crate::service::cache::{Coding, RenderableModel, RenderedOutput};
use crate::service::error::ServiceError;
use crate::service::resources::{MeshId, ModelId, ResourceId, TurntableFrame, TurntableView};
use crate::service::store::Stored;
use crate::service::{AppState, InFlightGuard};

/// How long a client may reuse a render: a model never changes under its id.
const CACHE_CONTROL: &str = "private, max-age=3600";

/// What a render is written as.
#[derive(Debug, Clone, Copy, PartialEq, ToSchema)]
#[schema(rename_all = "lowercase")]
pub enum Format {
    /// A drawing.
    Svg,
    /// The SPEC §4 curves with `analytic_points`.
    Json,
    /// The drawing as a picture (`scale` times the camera's image), on white.
    Png,
}

/// Where a render puts the drawn mesh (`placement`), for the OpenAPI document only:
/// `api::Placement::parse` reads the parameter.
#[allow(dead_code)]
#[derive(Clone, Copy, ToSchema)]
#[schema(rename_all = "lowercase")]
pub enum PlacementName {
    /// Where the training mesh was (normalized frame onto the training mesh's).
    Training,
    /// The file's own coordinates.
    File,
}

impl Format {
    /// The `format` parameter (default svg).
    pub(super) fn parse(text: Option<&str>) -> Result<Self, ServiceError> {
        match text.unwrap_or("svg") {
            "svg" => Ok(Format::Svg),
            "json" => Ok(Format::Json),
            "png" => Ok(Format::Png),
            other => {
                Err(ServiceError::BadRequest(format!("format `{other}`: must be svg, json or png")))
            }
        }
    }

    /// What the library draws: a picture is made of the SVG.
    pub(super) fn drawing(self) -> RenderFormat {
        match self {
            Format::Svg | Format::Png => RenderFormat::Svg,
            Format::Json => RenderFormat::Json,
        }
    }

    pub(super) fn content_type(self) -> &'static str {
        match self {
            Format::Svg => "image/svg+xml",
            Format::Json => "application/json",
            Format::Png => "image/png",
        }
    }
}

/// A PNG render's pixel size relative to the camera's image.
const SCALES: std::ops::RangeInclusive<f64> = 0.25..=4.0;
/// The largest PNG render, pixels (4096², 64 MiB of pixmap while it is drawn).
const MAX_PNG_PIXELS: u64 = 1 << 24;

/// The `scale` parameter (default 1).
fn parse_scale(scale: Option<f64>) -> Result<f32, ServiceError> {
    match scale.unwrap_or(1.0) {
        s if SCALES.contains(&s) => Ok(s as f32),
        s => Err(ServiceError::BadRequest(format!(
            "scale {s}: must be within {}–{} (the picture's size relative to the camera's image)",
            SCALES.start(),
            SCALES.end()
        ))),
    }
}

/// `GET`'s view parameters.
#[derive(Deserialize, utoipa::IntoParams)]
#[serde(deny_unknown_fields)]
#[into_params(parameter_in = Query)]
pub struct RenderQuery {
    /// Turn about the camera's up axis through the mesh's centre, degrees.
    #[param(minimum = -360, maximum = 360, default = 0)]
    azimuth_deg: Option<f64>,
    /// Turn about the camera's right axis, degrees.
    #[param(minimum = -360, maximum = 360, default = 0)]
    elevation_deg: Option<f64>,
    /// Draw this uploaded mesh instead of the training mesh (placed where it was, see
    /// `placement`).
    #[param(pattern = "^[0-9a-f]{64}$")]
    mesh_id: Option<String>,
    /// `training` (default): the mesh's normalized frame put where the training mesh's was
    /// (its bounding-box centre and largest half-extent), turned by `turn_deg`; `file`: the
    /// file's own coordinates.
    #[param(value_type = Option<PlacementName>, default = "training")]
    placement: Option<String>,
    /// With `placement=training`: turn the mesh by `yaw` (about y) or `yaw,pitch` (then
    /// about x) degrees, for a file that faces another way.
    #[param(example = "90")]
    turn_deg: Option<String>,
    /// Comma-separated subset of `deviated` (black), `analytic` (orange), `sketch` (grey;
    /// models trained here, training camera only).
    #[param(default = "deviated")]
    layers: Option<String>,
    /// svg, json or png.
    #[param(value_type = Option<Format>, default = "svg")]
    format: Option<String>,
    /// With `format=png`: the picture's size relative to the camera's image.
    #[param(minimum = 0.25, maximum = 4, default = 1)]
    scale: Option<f64>,
}

/// `POST`'s body: the view parameters and a camera.
#[derive(Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct RenderBody {
    /// Camera JSON (SPEC §3).
    #[schema(value_type = Object, required = true)]
    camera: Option<serde_json::Value>,
    /// Turn about the camera's up axis through the mesh's centre, degrees.
    #[schema(minimum = -360, maximum = 360, default = 0)]
    azimuth_deg: Option<f64>,
    /// Turn about the camera's right axis, degrees.
    #[schema(minimum = -360, maximum = 360, default = 0)]
    elevation_deg: Option<f64>,
    /// Draw this uploaded mesh instead of the training mesh.
    #[schema(pattern = "^[0-9a-f]{64}$")]
    mesh_id: Option<String>,
    /// `training` (default) or `file`, as in the GET.
    #[schema(value_type = Option<PlacementName>, default = "training")]
    placement: Option<String>,
    /// With `placement=training`: `yaw` or `yaw,pitch` degrees, as in the GET.
    turn_deg: Option<String>,
    /// Comma-separated subset of `deviated`, `analytic`, `sketch`.
    #[schema(default = "deviated")]
    layers: Option<String>,
    /// svg, json or png.
    #[schema(value_type = Option<Format>, default = "svg")]
    format: Option<String>,
    /// With `format=png`: the picture's size relative to the camera's image.
    #[schema(minimum = 0.25, maximum = 4, default = 1)]
    scale: Option<f64>,
}

/// The views a request draws: one, or a turntable's.
#[derive(Debug, Clone, PartialEq)]
enum Views {
    /// One view, turned by this azimuth.
    One(f64),
    /// A turntable: these azimuths, in order.
    Turntable(Vec<f64>),
}

impl Views {
    fn azimuths(&self) -> &[f64] {
        match self {
            Views::One(azimuth) => std::slice::from_ref(azimuth),
            Views::Turntable(azimuths) => azimuths,
        }
    }
}

/// A render request, checked: what every render route draws, one view or several.
struct RenderSpec {
    camera: Option<Camera>,
    camera_key: String,
    views: Views,
    elevation_deg: f64,
    mesh_id: Option<MeshId>,
    placement: Placement,
    layers_text: String,
    format: Format,
    scale: f32,
}

impl RenderSpec {
    fn new(q: RenderQuery, camera: Option<serde_json::Value>) -> Result<Self, ServiceError> {
        let bad = |e: ApiError| ServiceError::BadRequest(e.to_string());
        let azimuth_deg =
            api::check_angle("azimuth_deg", q.azimuth_deg.unwrap_or(0.0)).map_err(bad)?;
        let elevation_deg =
            api::check_angle("elevation_deg", q.elevation_deg.unwrap_or(0.0)).map_err(bad)?;
        let layers_text = q.layers.unwrap_or_else(|| "deviated".into());
        api::parse_layers(&layers_text).map_err(bad)?;
        let format = Format::parse(q.format.as_deref())?;
        let scale = parse_scale(q.scale)?;
        let mesh_id = q
            .mesh_id
            .map(|m| MeshId::parse(&m).ok_or_else(|| ServiceError::not_found::<MeshId>(m)))
            .transpose()?;
        let placement = Placement::parse(
            q.placement.as_deref(),
            q.turn_deg.as_deref(),
            ["placement", "turn_deg"],
        )
        .map_err(bad)?;
        let camera_key = camera.as_ref().map(|c| c.to_string()).unwrap_or_default();
        let camera = camera
            .map(|c| {
                Camera::from_json(&c)
                    .map_err(|e| ServiceError::Invalid(ApiError::Camera(e).to_string()))
            })
            .transpose()?;
        Ok(Self {
            camera,
            camera_key,
            views: Views::One(azimuth_deg),
            elevation_deg,
            mesh_id,
            placement,
            layers_text,
            format,
            scale,
        })
    }

    /// A strong validator from the model id and everything that shapes the response, quoted
    /// (`"…"`): the `ETag`, and the key of the response in the output cache.
    fn etag(&self, model_id: &ModelId) -> String {
        let key = format!(
            "{model_id}|{:?}|{:?}|{}|{:?}|{}|{}|{:?}|{}",
            self.mesh_id.as_ref().map(MeshId::as_str),
            self.placement,
            self.camera_key,
            self.views,
            self.elevation_deg,
            self.layers_text,
            self.format,
            self.scale
        );
        format!("\"{}\"", &sha256_hex(key.as_bytes())[..32])
    }
}

/// Draw a mesh (default the model's training mesh) with the model's deviation, in its
/// training camera rotated by the offsets.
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
    render(&state, id, &headers, RenderSpec::new(q, None)?).await
}

/// Draw with an explicit camera (offsets relative to it).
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
    let camera = b
        .camera
        .ok_or_else(|| ServiceError::Invalid("missing field `camera` (camera JSON)".into()))?;
    let q = RenderQuery {
        azimuth_deg: b.azimuth_deg,
        elevation_deg: b.elevation_deg,
        mesh_id: b.mesh_id,
        placement: b.placement,
        turn_deg: b.turn_deg,
        layers: b.layers,
        format: b.format,
        scale: b.scale,
    };
    render(&state, id, &headers, RenderSpec::new(q, Some(camera))?).await
}

/// The most views a turntable draws (5° steps all around).
pub const MAX_TURNTABLE_VIEWS: usize = 73;

/// `GET /v1/models/{id}/turntable`'s parameters: the azimuths, and the single render's view
/// parameters.
#[derive(Deserialize, utoipa::IntoParams)]
#[serde(deny_unknown_fields)]
#[into_params(parameter_in = Query)]
pub struct TurntableQuery {
    /// The first view's turn about the camera's up axis, degrees.
    #[param(minimum = -360, maximum = 360, default = -60)]
    azimuth_from_deg: Option<f64>,
    /// The last view's turn at most (drawn when the steps reach it), degrees; not below
    /// `azimuth_from_deg`.
    #[param(minimum = -360, maximum = 360, default = 60)]
    azimuth_to_deg: Option<f64>,
    /// Degrees between views; more than 0, and at most 73 views in all.
    #[param(exclusive_minimum = 0, default = 15)]
    azimuth_step_deg: Option<f64>,
    /// Every view's turn about the camera's right axis, degrees.
    #[param(minimum = -360, maximum = 360, default = 0)]
    elevation_deg: Option<f64>,
    /// As in the single render.
    #[param(pattern = "^[0-9a-f]{64}$")]
    mesh_id: Option<String>,
    /// As in the single render.
    #[param(value_type = Option<PlacementName>, default = "training")]
    placement: Option<String>,
    /// As in the single render.
    #[param(example = "90")]
    turn_deg: Option<String>,
    /// As in the single render.
    #[param(default = "deviated")]
    layers: Option<String>,
}

impl TurntableQuery {
    /// The azimuths `from, from + step, …` up to `to`, checked (400; more than
    /// [`MAX_TURNTABLE_VIEWS`]: 422 naming the count).
    fn azimuths(&self) -> Result<Vec<f64>, ServiceError> {
        let bad = |e: ApiError| ServiceError::BadRequest(e.to_string());
        let from = api::check_angle("azimuth_from_deg", self.azimuth_from_deg.unwrap_or(-60.0))
            .map_err(bad)?;
        let to =
            api::check_angle("azimuth_to_deg", self.azimuth_to_deg.unwrap_or(60.0)).map_err(bad)?;
        let step = self.azimuth_step_deg.unwrap_or(15.0);
        if !(step.is_finite() && step > 0.0) {
            return Err(ServiceError::BadRequest(format!(
                "azimuth_step_deg {step}: must be a positive number of degrees"
            )));
        }
        if from > to {
            return Err(ServiceError::BadRequest(format!(
                "azimuth_from_deg {from} is above azimuth_to_deg {to}"
            )));
        }
        // The last step may fall a rounding error short of `to`: it is drawn.
        let count = ((to - from) / step + 1e-9).floor() + 1.0;
        if count > MAX_TURNTABLE_VIEWS as f64 {
            return Err(ServiceError::Invalid(format!(
                "azimuth_step_deg {step} from {from} to {to} makes {count} views: at most \
                 {MAX_TURNTABLE_VIEWS}"
            )));
        }
        Ok((0..count as usize).map(|k| from + k as f64 * step).collect())
    }
}

/// Several views of one model side by side: the azimuths `azimuth_from_deg` to
/// `azimuth_to_deg` in steps of `azimuth_step_deg` (at most 73), each drawn as the single
/// render draws it (training camera, SVG), in one request.
#[utoipa::path(get, path = "/models/{id}/turntable", operation_id = "renderTurntable",
    params(
        ("id" = String, Path, description = "The model's id (a UUID)."),
        TurntableQuery,
        ("If-None-Match" = Option<String>, Header,
            description = "ETags of turntables the client has (weak ones match too), or `*`."),
    ),
    responses(
        (status = 200, description = "The views, in azimuth order.", body = TurntableView,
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
    let azimuths = q.azimuths()?;
    let view = RenderQuery {
        azimuth_deg: None,
        elevation_deg: q.elevation_deg,
        mesh_id: q.mesh_id,
        placement: q.placement,
        turn_deg: q.turn_deg,
        layers: q.layers,
        format: None,
        scale: None,
    };
    let spec = RenderSpec { views: Views::Turntable(azimuths), ..RenderSpec::new(view, None)? };
    render(&state, id, &headers, spec).await
}

/// A render slot ([`AppState::render_slots`]), shared by the request and each piece of
/// blocking work it starts: the permit returns when the last of them ends, so a request that
/// timed out keeps its slot until its work has actually stopped.
pub(super) type Slot = Arc<tokio::sync::OwnedSemaphorePermit>;

/// One request's work under a render slot: the slot, and a cancellation flag raised when
/// this is dropped (a request timeout, a client gone: the future holding it is dropped) or by
/// a shutdown, so the blocking work stops at its next check. Renders and camera fits start
/// their work this way.
pub(super) struct SlotWork<'a> {
    /// The slot, for each blocking task the request starts.
    pub slot: Slot,
    /// The work's cancellation flag.
    pub cancel: CancelFlag,
    _raise_on_drop: CancelOnDrop,
    _tracked: InFlightGuard<'a>,
}

impl<'a> SlotWork<'a> {
    /// Waits for a render slot; `503` when the server is shutting down.
    pub async fn start(state: &'a AppState) -> Result<Self, ServiceError> {
        let shutting_down = || ServiceError::Unavailable("the server is shutting down".into());
        let permit =
            state.render_slots.clone().acquire_owned().await.map_err(|_| shutting_down())?;
        let cancel = CancelFlag::new();
        let work = SlotWork {
            slot: Arc::new(permit),
            _raise_on_drop: cancel.cancel_on_drop(),
            _tracked: state.renders.register(&cancel),
            cancel,
        };
        if state.is_shutting_down() {
            return Err(shutting_down());
        }
        Ok(work)
    }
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
    let response = if client_has(headers, &etag) {
        StatusCode::NOT_MODIFIED.into_response()
    } else {
        let (format, views, elevation_deg) = (spec.format, spec.views.clone(), spec.elevation_deg);
        let mesh = spec.mesh_id.clone();
        let drawn = draw(state, &id, model, surface, spec, slot.clone(), cancel.clone()).await?;
        let (content_type, body) = match views {
            Views::One(_) => (format.content_type(), drawn.into_iter().next().unwrap_or_default()),
            Views::Turntable(azimuths) => {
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

/// Whether the model (and the uploaded mesh) a cached output drew are still stored; the
/// caches forget what is not.
async fn still_stored(state: &AppState, output: &RenderedOutput) -> Result<bool, ServiceError> {
    Ok(model_still_stored(state, &output.model).await?
        && match &output.mesh {
            Some(mesh) => mesh_still_stored(state, mesh).await?,
            None => true,
        })
}

/// Whether a cached model is still stored: models never change, but another replica may have
/// deleted this one; then every cache forgets it.
async fn model_still_stored(state: &AppState, id: &ModelId) -> Result<bool, ServiceError> {
    let stored = state.store.exists(Stored::Model, id.as_str()).await?;
    if !stored {
        state.cache.forget_model(id);
    }
    Ok(stored)
}

/// [`model_still_stored`] for an uploaded mesh.
async fn mesh_still_stored(state: &AppState, id: &MeshId) -> Result<bool, ServiceError> {
    let stored = state.store.exists(Stored::Mesh, id.as_str()).await?;
    if !stored {
        state.cache.forget_mesh(id);
    }
    Ok(stored)
}

/// Whether the client's `If-None-Match` names the render already: the weak comparison of
/// RFC 9110 §13.1.2 (`W/"…"` and `*` match too).
fn client_has(headers: &HeaderMap, etag: &ETag) -> bool {
    headers
        .typed_get::<IfNoneMatch>()
        .is_some_and(|client_has| !client_has.precondition_passes(etag))
}

/// Marks a response whose `Content-Encoding` its handler chose: the router's compression
/// layer leaves it alone.
#[derive(Clone, Copy)]
pub(super) struct Negotiated;

/// A rendered output as a `200`: its body (shared with the cache, not copied), in the coding
/// the client prefers when the compression layer would compress it; a coding is made once,
/// then kept with the output (and counted against the cache's bound).
fn body_response(
    state: &AppState,
    tag: &str,
    output: &Arc<RenderedOutput>,
    headers: &HeaderMap,
) -> Response {
    let compressible = output.content_type != "image/png"
        && output.body.len() >= usize::from(super::COMPRESS_FROM_BYTES);
    let coded = compressible
        .then(|| preferred_coding(headers))
        .flatten()
        .and_then(|coding| Some((coding, output.coded(coding)?)));
    let content_type = (header::CONTENT_TYPE, output.content_type);
    let mut response = match coded {
        Some((coding, (body, made))) => {
            if made > 0 {
                state.cache.grew(tag, output, made);
            }
            ([content_type, (header::CONTENT_ENCODING, coding.name())], body).into_response()
        }
        None => ([content_type], output.body.clone()).into_response(),
    };
    if compressible {
        response.headers_mut().insert(header::VARY, HeaderValue::from_static("accept-encoding"));
    }
    response.extensions_mut().insert(Negotiated);
    response
}

/// The coding of `Accept-Encoding` the compression layer would choose: the highest `q`
/// (above 0), on a tie brotli before gzip before identity; `None` for identity.
fn preferred_coding(headers: &HeaderMap) -> Option<Coding> {
    let offered = headers
        .get_all(header::ACCEPT_ENCODING)
        .iter()
        .filter_map(|value| value.to_str().ok())
        .flat_map(|value| value.split(','))
        .filter_map(|item| {
            let (name, q) = item.split_once(';').unwrap_or((item, "q=1"));
            let coding = match name.trim() {
                n if n.eq_ignore_ascii_case("br") => Some(Coding::Brotli),
                n if n.eq_ignore_ascii_case("gzip") || n.eq_ignore_ascii_case("x-gzip") => {
                    Some(Coding::Gzip)
                }
                n if n.eq_ignore_ascii_case("identity") => None,
                _ => return None,
            };
            let q = q.trim().strip_prefix(['q', 'Q'])?.strip_prefix('=')?.parse::<f32>().ok()?;
            let thousandths = (q.clamp(0.0, 1.0) * 1000.0).round() as u16;
            (thousandths > 0).then_some((thousandths, coding))
        });
    offered.max().and_then(|(_, coding)| coding)
}

/// A render's answer (`200` or `304`) with its validator and how long it may be reused.
fn with_validator(mut response: Response, etag: ETag) -> Response {
    response.headers_mut().typed_insert(etag);
    response.headers_mut().insert(header::CACHE_CONTROL, HeaderValue::from_static(CACHE_CONTROL));
    response
}

/// Draws the views on the blocking pool, one after the other, holding the render slot until
/// the drawing stops: each view's body (SVG or JSON text, or a PNG picture of the SVG).
async fn draw(
    state: &AppState,
    id: &ModelId,
    model: Arc<RenderableModel>,
    surface: Arc<Surface>,
    spec: RenderSpec,
    slot: Slot,
    cancel: CancelFlag,
) -> Result<Vec<Vec<u8>>, ServiceError> {
    let torch_threads = state.config.torch_threads;
    let id = id.clone();
    blocking("render", move || {
        let _slot = slot;
        if torch_threads > 0 {
            // Per thread under OpenMP; the blocking pool's threads start with the default.
            tch::set_num_threads(torch_threads as i32);
        }
        let layers = api::parse_layers(&spec.layers_text).map_err(|e| render_error(&id, e))?;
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
            )
            .map_err(|e| render_error(&id, e))?;
            bodies.push(match spec.format {
                Format::Png => picture(&text, spec.scale)?,
                Format::Svg | Format::Json => text.into_bytes(),
            });
        }
        Ok(bodies)
    })
    .await?
}

/// A drawing's SVG as a PNG picture, `scale` times its size.
fn picture(svg: &str, scale: f32) -> Result<Vec<u8>, ServiceError> {
    svg_to_png(svg, scale, MAX_PNG_PIXELS).map_err(|e| match e {
        PictureError::Size { .. } => ServiceError::Invalid(format!("scale {scale}: {e}")),
        other => ServiceError::Internal(format!("PNG render: {other}")),
    })
}

/// A render's library error as the service answers it.
fn render_error(id: &ModelId, e: ApiError) -> ServiceError {
    match e {
        ApiError::NoSketch => ServiceError::Invalid(format!(
            "layers: model `{id}` has no sketch for this view (only models trained here, in \
             their training camera)"
        )),
        ApiError::Cancelled => cancelled(),
        other => ServiceError::from(other),
    }
}

/// The answer of drawing work that stopped at its cancellation flag: only a shutdown gets
/// here (a timed-out request's future is gone, nobody reads its answer).
pub(super) fn cancelled() -> ServiceError {
    ServiceError::Unavailable("the render was cancelled: the server is shutting down".into())
}

/// The model from the cache, or loaded from the store (and cached) under the render slot.
async fn loaded_model(
    state: &AppState,
    id: &ModelId,
    slot: &Slot,
) -> Result<Arc<RenderableModel>, ServiceError> {
    if let Some(m) = state.cache.model(id)
        && model_still_stored(state, id).await?
    {
        return Ok(m);
    }
    let (hpm, sketch) = state
        .store
        .model_blobs(id)
        .await?
        .ok_or_else(|| ServiceError::not_found::<ModelId>(id.as_str()))?;
    let (mesh_limits, sketch_limits) = (state.config.mesh_limits(), state.config.sketch_limits());
    let slot = slot.clone();
    let loaded = blocking("model loading", move || {
        let _slot = slot;
        api::load_model_with_sketch(&hpm, sketch.as_deref(), &mesh_limits, &sketch_limits)
            .map(|(loaded, sketch)| RenderableModel::new(loaded, sketch))
    })
    .await?
    // Imports are checked by the same function; a file stored before it checked everything
    // (or under larger limits) is still the uploader's input: a 4xx naming what is wrong.
    .map_err(|e| match ServiceError::from(e) {
        ServiceError::Invalid(m) => ServiceError::Invalid(format!("stored model `{id}`: {m}")),
        other => other,
    })?;
    let loaded = Arc::new(loaded);
    state.cache.put_model(id, loaded.clone());
    Ok(loaded)
}

/// An uploaded mesh prepared for rendering (parsed, `Surface::new`), from the cache or the
/// store (and cached) under the render slot.
pub(super) async fn prepared_mesh(
    state: &AppState,
    id: &MeshId,
    slot: &Slot,
    cancel: &CancelFlag,
) -> Result<Arc<Surface>, ServiceError> {
    if let Some(s) = state.cache.mesh(id)
        && mesh_still_stored(state, id).await?
    {
        return Ok(s);
    }
    let (obj, up_axis) = state
        .store
        .mesh_obj(id.as_str())
        .await?
        .ok_or_else(|| ServiceError::not_found::<MeshId>(id.as_str()))?;
    let limits = state.config.mesh_limits();
    let (slot, cancel, name) = (slot.clone(), cancel.clone(), id.as_str().to_string());
    let surface = blocking("mesh preparation", move || {
        let _slot = slot;
        let up = UpAxis::parse(&up_axis)
            .map_err(|e| ServiceError::Internal(format!("stored mesh `{name}`'s up axis {e}")))?;
        let mesh = parse_obj(&obj, &limits)
            .map_err(|e| ServiceError::Internal(format!("stored mesh `{name}`: {e}")))?
            .with_up(up);
        // Cancelled: a timed-out request answers nobody; a shutdown answers 503, as `draw`.
        Surface::prepare(mesh, SurfaceParams::default(), &cancel)
            .map(Arc::new)
            .map_err(|_| cancelled())
    })
    .await??;
    state.cache.put_mesh(id, surface.clone());
    Ok(surface)
}

/// The shapes of a render's bodies, for the OpenAPI document only: the SVG is text and the
/// JSON is written by `render::drawing::deviated_json`.
#[allow(dead_code)]
pub mod body {
    use utoipa::{ToResponse, ToSchema};

    /// The drawing, `image/svg+xml`, `application/json` or `image/png`.
    #[derive(ToResponse)]
    #[response(
        description = "The drawing.",
        headers(
            ("ETag" = String, description = "Strong validator from the model id and the view parameters."),
            ("Cache-Control" = String, description = "How long the client may reuse it."),
        ),
    )]
    pub enum Rendered {
        /// A drawing.
        Svg(#[content("image/svg+xml")] String),
        /// SPEC §4 curves with the analytic points.
        Json(#[content("application/json")] RenderJson),
        /// The drawing as a picture on white (`format=png`).
        Png(#[content("image/png")] RenderPng),
    }

    /// A PNG picture's bytes.
    #[derive(ToSchema)]
    #[schema(value_type = String, format = Binary)]
    pub struct RenderPng(Vec<u8>);

    /// A render as JSON: the SPEC §4 schema plus `analytic_points`.
    #[derive(ToSchema)]
    pub struct RenderJson {
        image: RenderImage,
        /// Distance between samples along a curve, pixels.
        sample_spacing_px: f64,
        curves: Vec<RenderCurve>,
    }

    /// The image's size, pixels.
    #[derive(ToSchema)]
    pub struct RenderImage {
        width: u32,
        height: u32,
    }

    /// One curve: deviated image points, the surface points they depict, and their analytic
    /// projections.
    #[derive(ToSchema)]
    pub struct RenderCurve {
        /// `silhouette`, `crease` or `boundary`.
        kind: String,
        closed: bool,
        points: Vec<[f64; 2]>,
        points3d: Vec<[f64; 3]>,
        analytic_points: Vec<[f64; 2]>,
    }
}

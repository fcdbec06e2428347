//! `/v1/camera-fits`: the camera that aligns a mesh with a sketch of it (issue 12), fitted
//! within the request. A fit takes seconds (docs/camera-fitting.md), so it is synchronous: it
//! holds a render slot, its time budget is the request timeout less a margin (past it, the
//! best camera so far), and a request that times out or goes away stops its fit.

use std::sync::Arc;

use axum::Json;
use axum::body::Bytes;
use axum::extract::State;
use glam::DVec3;
use utoipa::ToSchema;

use super::blocking::blocking;
use super::extract::{Fields, Form, FromFields, MeshField};
use super::openapi::{
    BadRequest, Invalid, TooLarge, TooManyRequests, Unavailable, UnsupportedMediaType,
};
use super::training_jobs::existing_mesh;
use super::work::{SlotWork, parsed_sketch, prepared_mesh};
use crate::api::{self, ApiError, FitParams, InitialView, Surface, SurfaceParams};
use crate::io::camera::{Camera, ImageSize, ProjectionKind};
use crate::io::mesh::parse_obj;
use crate::service::AppState;
use crate::service::error::ServiceError;
use crate::service::resources::CameraFitView;

/// Seconds of the request timeout kept for everything but the search.
const MARGIN_SECS: f64 = 3.0;

/// The form of a camera fit.
#[derive(ToSchema)]
pub struct CameraFitForm {
    /// OBJ file (or give mesh_id).
    #[schema(value_type = Option<String>, format = Binary)]
    mesh: Option<Bytes>,
    /// Id of an uploaded mesh (or give mesh).
    mesh_id: Option<String>,
    /// SVG, stroke JSON, DifferSketching JSON, or a PNG or JPEG picture of the drawing
    /// (vectorized; its pixels are the image); told by its content.
    #[schema(value_type = String, format = Binary)]
    sketch: Bytes,
    /// The sketch's image, `WIDTHxHEIGHT` (default: the size the sketch gives; needed for
    /// DifferSketching JSON). A sketch of another size is scaled to it.
    #[schema(example = "1024x1024")]
    image: Option<String>,
    /// Camera JSON near the right one: the search stays within 35° of it.
    initial_camera: Option<String>,
    /// Roughly where the eye is, `x,y,z`: the direction from the object towards it (any
    /// roll); the search stays within 35° of it.
    #[schema(example = "0.6,0.4,1")]
    view_direction: Option<String>,
    /// `perspective` (default; the field of view is fitted too) or `orthographic`.
    projection: Option<String>,
    /// The vertical field of view in degrees when it is known: fixed instead of fitted (one
    /// sketch rarely tells it; the answer's `fov_interval_deg` says how well it does).
    #[schema(value_type = Option<f64>)]
    fov_y_deg: Option<String>,
    /// Seed of the search (the same seed gives the same camera); default 0.
    #[schema(value_type = Option<u64>)]
    seed: Option<String>,
}

impl FromFields for CameraFitForm {
    const FIELDS: &'static [&'static str] = &[
        "mesh",
        "mesh_id",
        "sketch",
        "image",
        "initial_camera",
        "view_direction",
        "projection",
        "fov_y_deg",
        "seed",
    ];
    fn from_fields(mut fields: Fields) -> Result<Self, ServiceError> {
        Ok(CameraFitForm {
            mesh: fields.bytes("mesh"),
            mesh_id: fields.text("mesh_id")?,
            sketch: fields.required("sketch")?,
            image: fields.text("image")?,
            initial_camera: fields.text("initial_camera")?,
            view_direction: fields.text("view_direction")?,
            projection: fields.text("projection")?,
            fov_y_deg: fields.text("fov_y_deg")?,
            seed: fields.text("seed")?,
        })
    }
}

impl CameraFitForm {
    /// The image size and the search parameters the form asks for (422 naming the field).
    fn params(&self, max_seconds: f64) -> Result<(Option<ImageSize>, FitParams), ServiceError> {
        let image = self.image.as_deref().map(api::parse_image_size).transpose()?;
        let projection = api::parse_projection(
            "projection",
            self.projection.as_deref().unwrap_or("perspective"),
        )?;
        let seed = match self.seed.as_deref().map(str::trim) {
            None => 0,
            Some(text) => text.parse::<u64>().map_err(|_| {
                ServiceError::BadRequest(format!("seed `{text}`: must be a non-negative integer"))
            })?,
        };
        let initial = match (&self.initial_camera, &self.view_direction) {
            (Some(_), Some(_)) => {
                return Err(ServiceError::BadRequest(
                    "give either `initial_camera` or `view_direction`, not both".into(),
                ));
            }
            (Some(json), None) => Some(InitialView::Camera(Box::new(
                Camera::from_json_str(json)
                    .map_err(|e| ServiceError::Invalid(format!("initial_camera: {e}")))?,
            ))),
            (None, Some(text)) => Some(InitialView::Direction(parse_direction(text)?)),
            (None, None) => None,
        };
        let params = FitParams { projection, seed, initial, max_seconds, ..FitParams::default() };
        let params = match self.fov_y_deg.as_deref() {
            None => params,
            Some(text) => {
                let fov = super::training_jobs::parse_number("fov_y_deg", text)?;
                if projection == ProjectionKind::Orthographic {
                    return Err(ServiceError::BadRequest(format!(
                        "fov_y_deg {fov}: an orthographic camera has no field of view"
                    )));
                }
                params.with_fixed_fov(api::check_fov("fov_y_deg", fov)?)
            }
        };
        params.check().map_err(ApiError::from)?;
        Ok((image, params))
    }
}

/// `x,y,z`, finite and not zero.
fn parse_direction(text: &str) -> Result<DVec3, ServiceError> {
    let bad = || {
        ServiceError::BadRequest(format!("view_direction `{text}`: must be x,y,z, not all zero"))
    };
    let parts: Vec<f64> = text
        .split(',')
        .map(|s| s.trim().parse::<f64>())
        .collect::<Result<_, _>>()
        .map_err(|_| bad())?;
    match parts.as_slice() {
        &[x, y, z] if DVec3::new(x, y, z).is_finite() && DVec3::new(x, y, z).length() > 1e-9 => {
            Ok(DVec3::new(x, y, z))
        }
        _ => Err(bad()),
    }
}

/// Fit the camera that aligns a mesh with a sketch of it: the camera (SPEC §3), its residual
/// (symmetric truncated chamfer / image diagonal), a confidence and up to 3 distinct views
/// that fit nearly as well. Synchronous: a few seconds, bounded by the request timeout.
#[utoipa::path(post, path = "/camera-fits", operation_id = "fitCamera",
    request_body(content = CameraFitForm, content_type = "multipart/form-data"),
    responses(
        (status = 200, description = "The fitted camera.", body = CameraFitView),
        (status = 400, response = BadRequest),
        (status = 413, response = TooLarge),
        (status = 415, response = UnsupportedMediaType),
        (status = 422, response = Invalid),
        (status = 429, response = TooManyRequests),
        (status = 503, response = Unavailable),
    ))]
pub async fn fit_camera(
    State(state): State<Arc<AppState>>,
    Form(form): Form<CameraFitForm>,
) -> Result<Json<CameraFitView>, ServiceError> {
    let arrived = std::time::Instant::now();
    let budget = (state.config.request_timeout.as_secs_f64() - MARGIN_SECS).max(1.0);
    let (image, mut params) = form.params(budget.min(FitParams::default().max_seconds))?;
    let work = SlotWork::start_long(&state).await?;
    // The search gets what the wait for the slot left of the request's time.
    params.max_seconds =
        params.max_seconds.min((budget - arrived.elapsed().as_secs_f64()).max(1.0));
    let (slot, cancel) = (work.slot.clone(), work.cancel.clone());
    let surface = match MeshField::from_parts(form.mesh, form.mesh_id)? {
        MeshField::Stored(given) => {
            let id = existing_mesh(&state, &given).await?;
            prepared_mesh(&state, &id, &slot, &cancel).await?
        }
        MeshField::Upload(obj) => {
            let limits = state.config.mesh_limits();
            let (slot, cancel) = (slot.clone(), cancel.clone());
            // An upload is prepared for this fit only (not cached: only stored meshes are).
            blocking("mesh preparation", move || {
                let _slot = slot;
                let mesh = parse_obj(&obj, &limits).map_err(ApiError::Mesh)?;
                Surface::prepare(mesh, SurfaceParams::default(), &cancel)
                    .map(Arc::new)
                    .map_err(ApiError::from)
            })
            .await??
        }
    };
    let sketch = parsed_sketch(&state, form.sketch, &cancel).await?;
    let flag = cancel.clone();
    let fitted = blocking("camera fit", move || {
        let _slot = slot;
        api::fit_camera(&surface, sketch, image, &params, &mut |_| {}, &flag).map(|(fit, _)| fit)
    })
    .await??;
    tracing::info!(residual = fitted.residual, seconds = fitted.seconds, "camera fitted");
    Ok(Json(CameraFitView::from(fitted.to_json())))
}

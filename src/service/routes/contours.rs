//! `/v1/contours`: the analytic drawing of a stored mesh in a camera — no model, no
//! deviation, what the CLI's `contours` draws. The mesh is prepared once into the render
//! cache (the renders' `Surface`s), so another view of it costs only the contour extraction:
//! fast enough to follow a camera being dragged.

use std::sync::Arc;

use axum::extract::State;
use axum::http::header;
use axum::response::{IntoResponse, Response};
use serde::Deserialize;
use utoipa::ToSchema;

use super::blocking::blocking;
use super::extract::Json;
use super::format::Format;
use super::openapi::{BadRequest, Invalid, NotFound, TooLarge, UnsupportedMediaType};
use super::work::{SlotWork, prepared_mesh};
use crate::api::{self, ApiError};
use crate::io::camera::Camera;
use crate::service::AppState;
use crate::service::error::ServiceError;
use crate::service::resources::{MeshId, ResourceId};

/// What the drawing is written as.
#[allow(dead_code)]
#[derive(ToSchema)]
#[schema(rename_all = "lowercase")]
pub enum ContoursFormat {
    /// A drawing, black on white (the CLI's `contours --out x.svg`).
    Svg,
    /// The SPEC §4 curves with their 3D points (`contours --out x.json`).
    Json,
}

/// A view of a stored mesh.
#[derive(Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct ContoursBody {
    /// The mesh's id (uploaded with `POST /v1/meshes`).
    #[schema(pattern = "^[0-9a-f]{64}$")]
    mesh_id: String,
    /// Camera JSON (SPEC §3).
    #[schema(value_type = Object)]
    camera: serde_json::Value,
    /// svg or json.
    #[schema(value_type = Option<ContoursFormat>, default = "svg")]
    format: Option<String>,
}

/// The analytic line drawing of a stored mesh in a camera (visible occluding contours,
/// creases and boundaries; no model): SVG, or the SPEC §4 JSON with 3D points.
#[utoipa::path(post, path = "/contours", operation_id = "drawContours",
    request_body = ContoursBody,
    responses(
        (status = 200, description = "The drawing.", content(
            (String = "image/svg+xml"),
            (ContoursJson = "application/json"),
        )),
        (status = 400, response = BadRequest),
        (status = 404, response = NotFound),
        (status = 413, response = TooLarge),
        (status = 415, response = UnsupportedMediaType),
        (status = 422, response = Invalid),
    ))]
pub async fn draw_contours(
    State(state): State<Arc<AppState>>,
    Json(body): Json<ContoursBody>,
) -> Result<Response, ServiceError> {
    // The renders' formats but the picture: a drawing to overlay is lines, not pixels.
    let format = match Format::parse(body.format.as_deref()) {
        Ok(Format::Png) | Err(_) => {
            let other = body.format.as_deref().unwrap_or_default();
            return Err(ServiceError::BadRequest(format!("format `{other}`: must be svg or json")));
        }
        Ok(format) => format,
    };
    let camera = Camera::from_json(&body.camera).map_err(ApiError::Camera)?;
    let id = MeshId::parse(body.mesh_id.trim())
        .ok_or_else(|| ServiceError::not_found::<MeshId>(body.mesh_id.clone()))?;
    let work = SlotWork::start(&state).await?;
    let surface = prepared_mesh(&state, &id, &work.slot, &work.cancel).await?;
    let (slot, cancel) = (work.slot.clone(), work.cancel.clone());
    let text = blocking("contours", move || {
        let _slot = slot;
        api::analytic_drawing(&surface, &camera, format.drawing(), &cancel)
    })
    .await??;
    Ok(([(header::CONTENT_TYPE, format.content_type())], text).into_response())
}

/// The JSON drawing's shape, for the OpenAPI document only (`render::drawing::contours_json`
/// writes it).
#[allow(dead_code)]
#[derive(ToSchema)]
pub struct ContoursJson {
    #[schema(inline)]
    image: super::openapi::body::RenderImage,
    /// Distance between samples along a curve, pixels.
    sample_spacing_px: f64,
    curves: Vec<ContourCurve>,
}

/// One curve of the analytic drawing: image points and the surface points they depict.
#[allow(dead_code)]
#[derive(ToSchema)]
pub struct ContourCurve {
    /// `silhouette`, `crease` or `boundary`.
    kind: String,
    closed: bool,
    points: Vec<[f64; 2]>,
    points3d: Vec<[f64; 3]>,
}

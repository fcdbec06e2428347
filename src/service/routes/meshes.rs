//! `/v1/meshes`: content-addressed OBJ uploads.

use std::sync::Arc;

use axum::Json;
use axum::body::Bytes;
use axum::extract::State;
use axum::http::{StatusCode, header};
use axum::response::{IntoResponse, Response};
use utoipa::ToSchema;

use super::blocking::blocking;
use super::extract::{Fields, Form, FromFields, Id, PageQuery, Query};
use super::openapi::{BadRequest, Conflict, Invalid, NotFound, TooLarge, UnsupportedMediaType};
use crate::api::ApiError;
use crate::io::mesh::{UpAxis, parse_obj};
use crate::service::AppState;
use crate::service::error::ServiceError;
use crate::service::resources::{MeshId, MeshView, Page};

/// The upload form.
#[derive(ToSchema)]
pub struct MeshUpload {
    /// OBJ file; its part's `filename` is kept as the mesh's `file_name`.
    #[schema(value_type = String, format = Binary, example = "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")]
    mesh: Bytes,
    /// The `mesh` part's file name, checked.
    #[schema(ignore)]
    file_name: Option<String>,
    /// Which way is up in the file: `+y` (default), `+z`, `-z`, … or a vector `x,y,z`.
    /// Views turn the object about it; it is kept from the first upload (the same bytes
    /// again with another `up` are a 409).
    #[schema(example = "+z")]
    up: Option<String>,
}

impl FromFields for MeshUpload {
    const FIELDS: &'static [&'static str] = &["mesh", "up"];
    fn from_fields(mut fields: Fields) -> Result<Self, ServiceError> {
        let file_name = fields.file_name("mesh")?;
        Ok(MeshUpload { up: fields.text("up")?, mesh: fields.required("mesh")?, file_name })
    }
}

/// A form's `up` field, parsed (422 naming it); `+y` when absent.
pub fn parse_up(text: Option<&str>) -> Result<UpAxis, ServiceError> {
    match text {
        None => Ok(UpAxis::default()),
        Some(t) => UpAxis::parse(t).map_err(|e| ServiceError::BadRequest(format!("up {e}"))),
    }
}

/// 409 when mesh `id` is stored with another up axis than the one a request gives: a mesh
/// keeps the up axis of its first upload (renders and models made of it rely on it).
pub async fn check_stored_up(
    state: &AppState,
    id: &MeshId,
    given: Option<UpAxis>,
) -> Result<(), ServiceError> {
    let Some(given) = given else { return Ok(()) };
    match state.store.get_mesh(id).await? {
        Some(stored) if UpAxis::parse(&stored.up_axis).ok() != Some(given) => {
            Err(ServiceError::Conflict(format!(
                "mesh `{id}` is stored with up axis {}, not {}: a mesh keeps the up axis of its \
                 first upload",
                stored.up_axis,
                given.name()
            )))
        }
        _ => Ok(()),
    }
}

/// A checked OBJ upload: its id and its vertex and face counts.
pub struct CheckedMesh {
    /// SHA-256 of the bytes.
    pub id: MeshId,
    /// Vertices after welding.
    pub vertices: usize,
    /// Triangles.
    pub faces: usize,
}

/// Parses an OBJ upload (on the blocking pool: a large mesh takes a while).
pub async fn check_mesh(state: &AppState, obj: Bytes) -> Result<CheckedMesh, ServiceError> {
    let limits = state.config.mesh_limits();
    let parsed = blocking("mesh parsing", move || {
        parse_obj(&obj, &limits).map(|m| CheckedMesh {
            id: MeshId::of_obj(&obj),
            vertices: m.positions.len(),
            faces: m.triangles.len(),
        })
    })
    .await?;
    parsed.map_err(|e| ServiceError::from(ApiError::Mesh(e)))
}

/// Meshes, oldest first (`order=desc`: newest first).
#[utoipa::path(get, path = "/meshes", operation_id = "listMeshes", params(PageQuery),
    responses(
        (status = 200, description = "A page of meshes.", body = Page<MeshView>),
        (status = 400, response = BadRequest),
    ))]
pub async fn list_meshes(
    State(state): State<Arc<AppState>>,
    Query(q): Query<PageQuery>,
) -> Result<Json<Page<MeshView>>, ServiceError> {
    Ok(Json(state.store.list_meshes(q.paging()?).await?))
}

/// Upload a mesh (OBJ). Content-addressed; uploading the same bytes again returns the
/// existing mesh.
#[utoipa::path(post, path = "/meshes", operation_id = "createMesh",
    request_body(content = MeshUpload, content_type = "multipart/form-data"),
    responses(
        (status = 201, description = "Stored.", body = MeshView,
            headers(("Location" = String, description = "The new resource."))),
        (status = 200, description = "These bytes were stored already.", body = MeshView,
            headers(("Location" = String, description = "The new resource."))),
        (status = 400, response = BadRequest),
        (status = 413, response = TooLarge),
        (status = 415, response = UnsupportedMediaType),
        (status = 422, response = Invalid),
    ))]
pub async fn create_mesh(
    State(state): State<Arc<AppState>>,
    Form(upload): Form<MeshUpload>,
) -> Result<Response, ServiceError> {
    let up = upload.up.as_deref().map(|t| parse_up(Some(t))).transpose()?;
    let mesh = check_mesh(&state, upload.mesh.clone()).await?;
    let up_name = up.unwrap_or_default().name();
    let created = state
        .store
        .insert_mesh(
            &mesh.id,
            &upload.mesh,
            mesh.vertices,
            mesh.faces,
            &up_name,
            upload.file_name.as_deref(),
        )
        .await?;
    if !created {
        check_stored_up(&state, &mesh.id, up).await?;
    }
    let view = state
        .store
        .get_mesh(&mesh.id)
        .await?
        .ok_or_else(|| ServiceError::Internal("mesh vanished after insert".into()))?;
    let status = if created { StatusCode::CREATED } else { StatusCode::OK };
    Ok((status, [(header::LOCATION, format!("/v1/meshes/{}", mesh.id))], Json(view))
        .into_response())
}

/// The mesh's metadata.
#[utoipa::path(get, path = "/meshes/{id}", operation_id = "getMesh",
    params(("id" = String, Path, description = "SHA-256 of the OBJ bytes, hex.")),
    responses(
        (status = 200, description = "The mesh's metadata.", body = MeshView),
        (status = 404, response = NotFound),
    ))]
pub async fn get_mesh(
    State(state): State<Arc<AppState>>,
    Id(id): Id<MeshId>,
) -> Result<Json<MeshView>, ServiceError> {
    let view = state.store.get_mesh(&id).await?;
    view.map(Json).ok_or_else(|| ServiceError::not_found::<MeshId>(id.as_str()))
}

/// Delete a mesh. Refused (409) while a queued or running job trains on it. Models trained on
/// it keep rendering (each embeds its training mesh); their `mesh_id` then names no stored
/// mesh, until the same OBJ is uploaded again (ids are content hashes).
#[utoipa::path(delete, path = "/meshes/{id}", operation_id = "deleteMesh",
    params(("id" = String, Path, description = "SHA-256 of the OBJ bytes, hex.")),
    responses(
        (status = 204, description = "Deleted."),
        (status = 404, response = NotFound),
        (status = 409, response = Conflict),
    ))]
pub async fn delete_mesh(
    State(state): State<Arc<AppState>>,
    Id(id): Id<MeshId>,
) -> Result<StatusCode, ServiceError> {
    match state.store.delete_mesh(&id).await? {
        None => Err(ServiceError::not_found::<MeshId>(id.as_str())),
        Some(false) => Err(ServiceError::Conflict(format!(
            "mesh `{id}` is used by a queued or running training job"
        ))),
        Some(true) => {
            state.cache.forget_mesh(&id);
            Ok(StatusCode::NO_CONTENT)
        }
    }
}

//! `/v1/models`: trained models (from jobs, or imported `.hpm` files), their files.

use std::sync::Arc;

use axum::Json;
use axum::body::Bytes;
use axum::extract::State;
use axum::http::{StatusCode, header};
use axum::response::{IntoResponse, Response};
use serde::Deserialize;
use utoipa::ToSchema;

use super::blocking::blocking;
use super::extract::{self, Fields, Form, FromFields, Id, PageQuery, Query};
use super::openapi::{
    BadRequest, Invalid, NotFound, TooLarge, TooManyRequests, UnsupportedMediaType,
};
use super::work::SlotWork;
use crate::api;
use crate::service::AppState;
use crate::service::cache::RenderableModel;
use crate::service::error::ServiceError;
use crate::service::resources::{ModelId, ModelSummaryView, ModelView, Page, check_model_name};
use crate::service::store::NewModel;

/// The import form.
#[derive(ToSchema)]
pub struct ModelUpload {
    /// The model file (.hpm).
    #[schema(value_type = String, format = Binary)]
    model: Bytes,
}

impl FromFields for ModelUpload {
    const FIELDS: &'static [&'static str] = &["model"];
    fn from_fields(mut fields: Fields) -> Result<Self, ServiceError> {
        Ok(ModelUpload { model: fields.required("model")? })
    }
}

/// The model's metadata and metrics.
#[utoipa::path(get, path = "/models/{id}", operation_id = "getModel",
    params(("id" = String, Path, description = "The model's id (a UUID).")),
    responses(
        (status = 200, description = "The model's metadata and metrics.", body = ModelView),
        (status = 404, response = NotFound),
    ))]
pub async fn get_model(
    State(state): State<Arc<AppState>>,
    Id(id): Id<ModelId>,
) -> Result<Json<ModelView>, ServiceError> {
    let view = state.store.get_model(&id).await?;
    view.map(Json).ok_or_else(|| ServiceError::not_found::<ModelId>(id.as_str()))
}

/// A change to a model (JSON merge patch: a field left out stays as it is).
#[derive(Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct ModelPatch {
    /// The model's label: 1–120 characters after trimming (stored trimmed), no control
    /// characters; null removes it.
    #[serde(default, deserialize_with = "given")]
    #[schema(value_type = Option<String>, min_length = 1, max_length = 120)]
    name: Option<Option<String>>,
}

/// A field that is present: `Some(None)` for null, so a left-out field (None) differs.
fn given<'de, D: serde::Deserializer<'de>>(d: D) -> Result<Option<Option<String>>, D::Error> {
    Option::<String>::deserialize(d).map(Some)
}

/// Change a model's label (`name`; null removes it); the model as it is now.
#[utoipa::path(patch, path = "/models/{id}", operation_id = "updateModel",
    params(("id" = String, Path, description = "The model's id (a UUID).")),
    request_body = ModelPatch,
    responses(
        (status = 200, description = "The model, changed.", body = ModelView),
        (status = 400, response = BadRequest),
        (status = 404, response = NotFound),
        (status = 413, response = TooLarge),
        (status = 415, response = UnsupportedMediaType),
        (status = 422, response = Invalid),
    ))]
pub async fn update_model(
    State(state): State<Arc<AppState>>,
    Id(id): Id<ModelId>,
    extract::Json(patch): extract::Json<ModelPatch>,
) -> Result<Json<ModelView>, ServiceError> {
    let not_found = || ServiceError::not_found::<ModelId>(id.as_str());
    if let Some(name) = patch.name {
        let name =
            name.as_deref().map(check_model_name).transpose().map_err(ServiceError::Invalid)?;
        if !state.store.set_model_name(&id, name.as_deref()).await? {
            return Err(not_found());
        }
    }
    state.store.get_model(&id).await?.map(Json).ok_or_else(not_found)
}

/// Models, oldest first (`order=desc`: newest first), without their training
/// configuration (the model's own `GET` has it).
#[utoipa::path(get, path = "/models", operation_id = "listModels", params(PageQuery),
    responses(
        (status = 200, description = "A page of models.", body = Page<ModelSummaryView>),
        (status = 400, response = BadRequest),
    ))]
pub async fn list_models(
    State(state): State<Arc<AppState>>,
    Query(q): Query<PageQuery>,
) -> Result<Json<Page<ModelSummaryView>>, ServiceError> {
    Ok(Json(state.store.list_models(q.paging()?).await?))
}

/// Delete a model.
#[utoipa::path(delete, path = "/models/{id}", operation_id = "deleteModel",
    params(("id" = String, Path, description = "The model's id (a UUID).")),
    responses((status = 204, description = "Deleted."), (status = 404, response = NotFound)))]
pub async fn delete_model(
    State(state): State<Arc<AppState>>,
    Id(id): Id<ModelId>,
) -> Result<StatusCode, ServiceError> {
    if !state.store.delete_model(&id).await? {
        return Err(ServiceError::not_found::<ModelId>(id.as_str()));
    }
    state.cache.forget_model(&id);
    Ok(StatusCode::NO_CONTENT)
}

/// The model file (.hpm; weights, metadata and training mesh).
#[utoipa::path(get, path = "/models/{id}/file", operation_id = "downloadModel",
    params(("id" = String, Path, description = "The model's id (a UUID).")),
    responses(
        (status = 200, description = "The file.", body = [u8],
            content_type = "application/octet-stream"),
        (status = 404, response = NotFound),
    ))]
pub async fn download_model(
    State(state): State<Arc<AppState>>,
    Id(id): Id<ModelId>,
) -> Result<Response, ServiceError> {
    let (hpm, _) = state
        .store
        .model_blobs(&id)
        .await?
        .ok_or_else(|| ServiceError::not_found::<ModelId>(id.as_str()))?;
    Ok((
        [
            (header::CONTENT_TYPE, "application/octet-stream".to_string()),
            (header::CONTENT_DISPOSITION, format!("attachment; filename=\"{id}.hpm\"")),
        ],
        hpm,
    )
        .into_response())
}

/// Import a model file (.hpm, as downloaded from /v1/models/{id}/file or written by the
/// CLI's train).
#[utoipa::path(post, path = "/models", operation_id = "importModel",
    request_body(content = ModelUpload, content_type = "multipart/form-data"),
    responses(
        (status = 201, description = "Imported under a new id.", body = ModelView,
            headers(("Location" = String, description = "The new resource."))),
        (status = 400, response = BadRequest),
        (status = 413, response = TooLarge),
        (status = 415, response = UnsupportedMediaType),
        (status = 422, response = Invalid),
        (status = 429, response = TooManyRequests),
    ))]
pub async fn import_model(
    State(state): State<Arc<AppState>>,
    Form(upload): Form<ModelUpload>,
) -> Result<Response, ServiceError> {
    let hpm = upload.model;
    // Everything a render reads is checked now (weights, training camera, embedded mesh
    // parsed and prepared), by the function renders load with: a file that imports renders.
    // Long work (a mesh prepared, a model loaded): under a slot of its own share.
    let work = SlotWork::start_long(&state).await?;
    let checked = {
        let (hpm, limits, slot) = (hpm.clone(), state.config.mesh_limits(), work.slot.clone());
        blocking("model checking", move || {
            let _slot = slot;
            api::load_model(&hpm, &limits)
        })
        .await?
    };
    drop(work);
    let loaded = checked?;
    let meta = loaded.metadata.clone();
    let id = ModelId::new_random();
    // The sketch a file carries (format 3) is stored beside it, as a trained model's is, so
    // an imported model draws its `sketch` layer too.
    let sketch_json = loaded.sketch.as_ref().map(|s| s.to_json().to_string().into_bytes());
    let row = NewModel {
        id: id.as_str(),
        hpm: &hpm,
        metadata: &meta,
        sketch: sketch_json.as_deref(),
        job_id: None,
    };
    state.store.insert_model(&row).await?;
    let sketch = loaded.sketch.clone();
    state.cache.put_model(&id, Arc::new(RenderableModel::new(loaded, sketch)));
    let view = state
        .store
        .get_model(&id)
        .await?
        .ok_or_else(|| ServiceError::Internal("model vanished after insert".into()))?;
    Ok((StatusCode::CREATED, [(header::LOCATION, format!("/v1/models/{id}"))], Json(view))
        .into_response())
}

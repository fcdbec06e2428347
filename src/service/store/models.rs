//! Models: the `.hpm` bytes and, from their metadata, the queryable columns.

use super::{PageSpec, Store, WithSeq, on_backend, page};
use crate::api::ModelMetadata;
use crate::service::resources::{ModelId, ModelSummaryView, ModelView, Page};

/// A model row: the `.hpm` bytes and, from their metadata, the queryable columns.
pub struct NewModel<'a> {
    /// The new model's id.
    pub id: &'a str,
    /// The model file.
    pub hpm: &'a [u8],
    /// The file's metadata (read from `hpm`).
    pub metadata: &'a ModelMetadata,
    /// The artist's sketch as stroke JSON in the training camera's image (models trained here).
    pub sketch: Option<&'a [u8]>,
    /// The job that trained it.
    pub job_id: Option<&'a str>,
}

impl NewModel<'_> {
    /// The MLP's kind as stored (`kind` column).
    pub(super) fn kind(&self) -> String {
        serde_json::to_value(self.metadata.mlp.kind)
            .ok()
            .and_then(|v| v.as_str().map(str::to_string))
            .unwrap_or_default()
    }
}

/// Inserts a [`NewModel`] (`insert_model_on!` binds it).
pub(super) const INSERT_MODEL_SQL: &str = concat!(
    "INSERT INTO models (id, hpm, bytes, kind, mesh_id, training_camera, config, metrics, ",
    "sketch, job_id, camera_fit, up_axis, warnings) ",
    "VALUES ($1, $2, $3, $4, $5, $6, $7, $8, $9, $10, $11, $12, $13)"
);

/// Binds a [`NewModel`] to [`INSERT_MODEL_SQL`] and runs it on `$executor`.
macro_rules! insert_model_on {
    ($executor:expr, $model:expr) => {{
        let m: &$crate::service::store::NewModel<'_> = $model;
        let meta = m.metadata;
        sqlx::query($crate::service::store::models::INSERT_MODEL_SQL)
            .bind(m.id)
            .bind(m.hpm)
            .bind(m.hpm.len() as i64)
            .bind(m.kind())
            .bind(&meta.mesh_id)
            .bind(meta.training_camera.to_string())
            .bind(meta.config.to_string())
            .bind(meta.metrics.to_string())
            .bind(m.sketch)
            .bind(m.job_id)
            .bind(meta.camera_fit.as_ref().map(|fit| fit.to_string()))
            .bind(meta.up_axis.name())
            .bind(serde_json::to_string(&meta.warnings).unwrap_or_else(|_| "[]".into()))
            .execute($executor)
            .await
            .map(|_| ())
    }};
}
pub(super) use insert_model_on;

/// The columns of a [`ModelSummaryView`] (a [`ModelView`] adds `config`).
const MODEL_COLUMNS: &str = concat!(
    "id, name, bytes, kind, mesh_id, up_axis, training_camera, camera_fit, warnings, ",
    "metrics, job_id, ",
    "sketch IS NOT NULL AS has_sketch, created_at"
);

impl Store {
    /// Stores an imported model.
    pub async fn insert_model(&self, model: &NewModel<'_>) -> Result<(), sqlx::Error> {
        on_backend!(self, |db, d| insert_model_on!(db, model))
    }

    /// A model's metadata.
    pub async fn get_model(&self, id: &ModelId) -> Result<Option<ModelView>, sqlx::Error> {
        let sql = format!("SELECT {MODEL_COLUMNS}, config FROM models WHERE id = $1");
        on_backend!(self, |db, d| sqlx::query_as(&sql).bind(id).fetch_optional(db).await)
    }

    /// A page of models.
    pub async fn list_models(&self, spec: PageSpec) -> Result<Page<ModelSummaryView>, sqlx::Error> {
        let (seq, order) = spec.clauses();
        let sql = format!("SELECT seq, {MODEL_COLUMNS} FROM models WHERE {seq} {order}");
        let rows: Vec<WithSeq<ModelSummaryView>> = on_backend!(self, |db, d| {
            sqlx::query_as(&sql).bind(spec.after()).bind(spec.limit + 1).fetch_all(db).await?
        });
        Ok(page(rows, spec.limit))
    }

    /// Sets (or with None removes) a model's name; false when there is no such model.
    pub async fn set_model_name(
        &self,
        id: &ModelId,
        name: Option<&str>,
    ) -> Result<bool, sqlx::Error> {
        const SQL: &str = "UPDATE models SET name = $1 WHERE id = $2";
        let done = on_backend!(self, |db, d| {
            sqlx::query(SQL).bind(name).bind(id).execute(db).await?.rows_affected()
        });
        Ok(done == 1)
    }

    /// The `.hpm` bytes and the training sketch of a model.
    pub async fn model_blobs(
        &self,
        id: &ModelId,
    ) -> Result<Option<(Vec<u8>, Option<Vec<u8>>)>, sqlx::Error> {
        const SQL: &str = "SELECT hpm, sketch FROM models WHERE id = $1";
        on_backend!(self, |db, d| sqlx::query_as(SQL).bind(id).fetch_optional(db).await)
    }

    /// Deletes a model; false when there was none.
    pub async fn delete_model(&self, id: &ModelId) -> Result<bool, sqlx::Error> {
        const SQL: &str = "DELETE FROM models WHERE id = $1";
        let done = on_backend!(self, |db, d| {
            sqlx::query(SQL).bind(id).execute(db).await?.rows_affected()
        });
        Ok(done == 1)
    }
}

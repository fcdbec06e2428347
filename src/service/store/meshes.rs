//! Meshes, content-addressed by the SHA-256 of their OBJ bytes.

use super::{PageSpec, Store, WithSeq, on_backend, page};
use crate::service::resources::{MeshId, MeshView, Page};

/// Inserts a mesh unless it exists (`insert_mesh_on!` binds it).
pub(super) const INSERT_MESH_SQL: &str = "INSERT INTO meshes (id, obj, bytes, vertices, faces, \
                                          up_axis, file_name) VALUES ($1, $2, $3, $4, $5, $6, $7) \
                                          ON CONFLICT (id) DO NOTHING";

/// A mesh to store with its counts.
pub(super) struct MeshRow<'a> {
    pub id: &'a MeshId,
    pub obj: &'a [u8],
    pub vertices: usize,
    pub faces: usize,
    /// [`crate::io::mesh::UpAxis::name`].
    pub up_axis: &'a str,
    /// The upload's file name, when it had one.
    pub file_name: Option<&'a str>,
}

/// Binds a [`MeshRow`] to [`INSERT_MESH`] and runs it on `$executor`; true when it was new.
macro_rules! insert_mesh_on {
    ($executor:expr, $mesh:expr) => {{
        let mesh = $mesh;
        sqlx::query($crate::service::store::meshes::INSERT_MESH_SQL)
            .bind(mesh.id)
            .bind(mesh.obj)
            .bind(mesh.obj.len() as i64)
            .bind(mesh.vertices as i64)
            .bind(mesh.faces as i64)
            .bind(mesh.up_axis)
            .bind(mesh.file_name)
            .execute($executor)
            .await
            .map(|done| done.rows_affected() == 1)
    }};
}
pub(super) use insert_mesh_on;

impl Store {
    /// Inserts a mesh unless it exists (content-addressed); true when it was new.
    pub async fn insert_mesh(
        &self,
        id: &MeshId,
        obj: &[u8],
        vertices: usize,
        faces: usize,
        up_axis: &str,
        file_name: Option<&str>,
    ) -> Result<bool, sqlx::Error> {
        let mesh = MeshRow { id, obj, vertices, faces, up_axis, file_name };
        on_backend!(self, |db, d| insert_mesh_on!(db, &mesh))
    }

    /// A mesh's metadata.
    pub async fn get_mesh(&self, id: &MeshId) -> Result<Option<MeshView>, sqlx::Error> {
        const SQL: &str = "SELECT id, bytes, vertices, faces, file_name, up_axis, created_at FROM meshes WHERE id = $1";
        on_backend!(self, |db, d| sqlx::query_as(SQL).bind(id).fetch_optional(db).await)
    }

    /// A mesh's OBJ bytes and up axis (the worker passes the id its job row names).
    pub async fn mesh_obj(&self, id: &str) -> Result<Option<(Vec<u8>, String)>, sqlx::Error> {
        const SQL: &str = "SELECT obj, up_axis FROM meshes WHERE id = $1";
        on_backend!(self, |db, d| sqlx::query_as(SQL).bind(id).fetch_optional(db).await)
    }

    /// A page of meshes.
    pub async fn list_meshes(&self, spec: PageSpec) -> Result<Page<MeshView>, sqlx::Error> {
        let (seq, order) = spec.clauses();
        let sql = format!(
            "SELECT seq, id, bytes, vertices, faces, file_name, up_axis, created_at FROM meshes \
             WHERE {seq} {order}"
        );
        let rows: Vec<WithSeq<MeshView>> = on_backend!(self, |db, d| {
            sqlx::query_as(&sql).bind(spec.after()).bind(spec.limit + 1).fetch_all(db).await?
        });
        Ok(page(rows, spec.limit))
    }

    /// Deletes a mesh unless an unfinished job needs it. `Ok(None)`: no such mesh;
    /// `Ok(Some(false))`: in use.
    pub async fn delete_mesh(&self, id: &MeshId) -> Result<Option<bool>, sqlx::Error> {
        on_backend!(self, |db, d| {
            let mut tx = db.begin_with(d.begin_write).await?;
            // Locked (PostgreSQL) until the delete: concurrent deletes of one mesh take turns.
            let exists: Option<i64> = sqlx::query_scalar(&format!(
                "SELECT seq FROM meshes WHERE id = $1{}",
                d.for_update
            ))
            .bind(id)
            .fetch_optional(&mut *tx)
            .await?;
            if exists.is_none() {
                return Ok(None);
            }
            let in_use: i64 = sqlx::query_scalar(
                "SELECT COUNT(*) FROM jobs WHERE mesh_id = $1 AND status IN ('queued', 'running')",
            )
            .bind(id)
            .fetch_one(&mut *tx)
            .await?;
            if in_use > 0 {
                return Ok(Some(false));
            }
            sqlx::query("DELETE FROM meshes WHERE id = $1").bind(id).execute(&mut *tx).await?;
            tx.commit().await?;
            Ok(Some(true))
        })
    }
}

//! SQLite storage (sqlx): meshes, the job queue and models. Every write that touches more
//! than one row runs in a transaction, so a crash leaves either all of it or none.

use std::str::FromStr;
use std::time::Duration;

use sqlx::sqlite::{SqliteConnectOptions, SqliteJournalMode, SqlitePoolOptions, SqliteSynchronous};
use sqlx::{FromRow, SqlitePool};

use super::resources::{
    JobId, JobStatus, LossTermsView, MeshId, MeshView, ModelId, ModelView, Page, TrainingJobView,
};
use crate::learning::model_file::ModelMetadata;

/// The SQLite expression for "now" in the stored timestamp format.
const NOW: &str = "strftime('%Y-%m-%dT%H:%M:%fZ', 'now')";

/// Why the database could not be opened.
#[derive(Debug, thiserror::Error)]
pub enum OpenError {
    /// Connecting (or creating the file) failed.
    #[error("{0}")]
    Db(#[from] sqlx::Error),
    /// The schema could not be brought up to date.
    #[error("{0}")]
    Migrate(#[from] sqlx::migrate::MigrateError),
}

/// Opens (creating if missing) the SQLite database at the sqlx `url` and runs the migrations:
/// WAL journal, foreign keys on, writers wait up to 10 s for each other.
pub async fn open(url: &str) -> Result<SqlitePool, OpenError> {
    let options = SqliteConnectOptions::from_str(url)?
        .create_if_missing(true)
        .journal_mode(SqliteJournalMode::Wal)
        .synchronous(SqliteSynchronous::Normal)
        .busy_timeout(Duration::from_secs(10))
        .foreign_keys(true);
    let pool = SqlitePoolOptions::new().max_connections(8).connect_with(options).await?;
    sqlx::migrate!("./migrations").run(&pool).await?;
    Ok(pool)
}

/// A transaction that reads and then writes: it takes the write lock at `BEGIN`
/// (`IMMEDIATE`), waiting the busy timeout for it. A deferred one would take it at its first
/// write, and under WAL fail at once ("database is locked", SQLITE_BUSY_SNAPSHOT) when another
/// connection wrote since its read: a 500 for two concurrent requests.
async fn begin_write(
    db: &SqlitePool,
) -> Result<sqlx::Transaction<'static, sqlx::Sqlite>, sqlx::Error> {
    db.begin_with("BEGIN IMMEDIATE").await
}

/// Inserts a mesh unless it exists (content-addressed); true when it was new.
pub async fn insert_mesh<'e, E: sqlx::SqliteExecutor<'e>>(
    db: E,
    id: &MeshId,
    obj: &[u8],
    vertices: usize,
    faces: usize,
) -> Result<bool, sqlx::Error> {
    let done = sqlx::query(concat!(
        "INSERT INTO meshes (id, obj, bytes, vertices, faces) VALUES (?, ?, ?, ?, ?) ",
        "ON CONFLICT (id) DO NOTHING"
    ))
    .bind(id)
    .bind(obj)
    .bind(obj.len() as i64)
    .bind(vertices as i64)
    .bind(faces as i64)
    .execute(db)
    .await?;
    Ok(done.rows_affected() == 1)
}

/// A mesh's metadata.
pub async fn get_mesh(db: &SqlitePool, id: &MeshId) -> Result<Option<MeshView>, sqlx::Error> {
    sqlx::query_as("SELECT id, bytes, vertices, faces, created_at FROM meshes WHERE id = ?")
        .bind(id)
        .fetch_optional(db)
        .await
}

/// A mesh's OBJ bytes (the worker passes the id its job row names).
pub async fn mesh_obj(db: &SqlitePool, id: &str) -> Result<Option<Vec<u8>>, sqlx::Error> {
    sqlx::query_scalar("SELECT obj FROM meshes WHERE id = ?").bind(id).fetch_optional(db).await
}

#[derive(FromRow)]
struct WithSeq<T> {
    seq: i64,
    #[sqlx(flatten)]
    row: T,
}

/// A page from the rows after a `seq` (`limit + 1` were read, so a further one tells that
/// there is a next page); its cursor is the last item's `seq`.
fn page<T>(rows: Vec<WithSeq<T>>, limit: i64) -> Page<T> {
    let next_cursor = if rows.len() as i64 > limit {
        rows.get(limit as usize - 1).map(|r| r.seq.to_string())
    } else {
        None
    };
    Page { items: rows.into_iter().take(limit as usize).map(|r| r.row).collect(), next_cursor }
}

/// Meshes after the cursor `after` (a `seq`; 0: from the start), at most `limit`.
pub async fn list_meshes(
    db: &SqlitePool,
    after: i64,
    limit: i64,
) -> Result<Page<MeshView>, sqlx::Error> {
    let rows = sqlx::query_as(concat!(
        "SELECT seq, id, bytes, vertices, faces, created_at FROM meshes ",
        "WHERE seq > ? ORDER BY seq LIMIT ?"
    ))
    .bind(after)
    .bind(limit + 1)
    .fetch_all(db)
    .await?;
    Ok(page(rows, limit))
}

/// Deletes a mesh unless an unfinished job needs it. `Ok(None)`: no such mesh;
/// `Ok(Some(false))`: in use.
pub async fn delete_mesh(db: &SqlitePool, id: &MeshId) -> Result<Option<bool>, sqlx::Error> {
    let mut tx = begin_write(db).await?;
    let exists: Option<i64> = sqlx::query_scalar("SELECT seq FROM meshes WHERE id = ?")
        .bind(id)
        .fetch_optional(&mut *tx)
        .await?;
    if exists.is_none() {
        return Ok(None);
    }
    let in_use: i64 = sqlx::query_scalar(
        "SELECT COUNT(*) FROM jobs WHERE mesh_id = ? AND status IN ('queued', 'running')",
    )
    .bind(id)
    .fetch_one(&mut *tx)
    .await?;
    if in_use > 0 {
        return Ok(Some(false));
    }
    sqlx::query("DELETE FROM meshes WHERE id = ?").bind(id).execute(&mut *tx).await?;
    tx.commit().await?;
    Ok(Some(true))
}

/// The columns of a [`TrainingJobView`].
const JOB_COLUMNS: &str = concat!(
    "id, status, mesh_id, stage, progress, loss, iteration, iterations, loss_terms, attempts, error, ",
    "model_id, training_seconds, created_at, started_at, finished_at, updated_at"
);

/// The assignments that forget a job's progress: a run starts from nothing.
const CLEAR_PROGRESS: &str = concat!(
    "stage = NULL, progress = 0, loss = NULL, ",
    "iteration = NULL, iterations = NULL, loss_terms = NULL"
);

/// A job to queue, its inputs checked.
pub struct NewJob<'a> {
    /// The new job's id.
    pub id: &'a JobId,
    /// The mesh it trains on.
    pub mesh_id: &'a MeshId,
    /// The mesh bytes when uploaded with the job (stored content-addressed in the same
    /// transaction as the job), with their vertex and face counts.
    pub mesh: Option<(&'a [u8], usize, usize)>,
    /// The sketch file as uploaded (SVG, stroke JSON or DifferSketching JSON).
    pub sketch: &'a [u8],
    /// Camera JSON.
    pub camera: &'a str,
    /// Training configuration JSON.
    pub config: &'a str,
    /// Whether a sketch drawn for another image size is scaled to the camera's.
    pub rescale_sketch: bool,
}

/// Queues a job (and stores its uploaded mesh) in one transaction; the job as stored.
pub async fn insert_job(db: &SqlitePool, job: &NewJob<'_>) -> Result<TrainingJobView, sqlx::Error> {
    let mut tx = db.begin().await?;
    if let Some((obj, vertices, faces)) = job.mesh {
        insert_mesh(&mut *tx, job.mesh_id, obj, vertices, faces).await?;
    }
    sqlx::query(concat!(
        "INSERT INTO jobs (id, status, mesh_id, sketch, camera, config, rescale_sketch) ",
        "VALUES (?, ?, ?, ?, ?, ?, ?)"
    ))
    .bind(job.id)
    .bind(JobStatus::Queued)
    .bind(job.mesh_id)
    .bind(job.sketch)
    .bind(job.camera)
    .bind(job.config)
    .bind(job.rescale_sketch)
    .execute(&mut *tx)
    .await?;
    let row = sqlx::query_as(&format!("SELECT {JOB_COLUMNS} FROM jobs WHERE id = ?"))
        .bind(job.id)
        .fetch_one(&mut *tx)
        .await?;
    tx.commit().await?;
    Ok(row)
}

/// A training job.
pub async fn get_job(db: &SqlitePool, id: &JobId) -> Result<Option<TrainingJobView>, sqlx::Error> {
    sqlx::query_as(&format!("SELECT {JOB_COLUMNS} FROM jobs WHERE id = ?"))
        .bind(id)
        .fetch_optional(db)
        .await
}

/// Jobs (with this status, if given) after the cursor `after`, at most `limit`.
pub async fn list_jobs(
    db: &SqlitePool,
    status: Option<JobStatus>,
    after: i64,
    limit: i64,
) -> Result<Page<TrainingJobView>, sqlx::Error> {
    let rows = sqlx::query_as(&format!(
        "SELECT seq, {JOB_COLUMNS} FROM jobs WHERE seq > ? AND (? IS NULL OR status = ?) \
         ORDER BY seq LIMIT ?"
    ))
    .bind(after)
    .bind(status)
    .bind(status)
    .bind(limit + 1)
    .fetch_all(db)
    .await?;
    Ok(page(rows, limit))
}

/// What a worker needs to run a job (the worker's functions take ids as the queue's rows
/// hold them).
#[derive(FromRow)]
pub struct ClaimedJob {
    /// The job's id.
    pub id: String,
    /// The mesh it trains on.
    pub mesh_id: String,
    /// The sketch file as uploaded.
    pub sketch: Vec<u8>,
    /// Camera JSON.
    pub camera: String,
    /// Training configuration JSON.
    pub config: String,
    /// Whether the sketch is scaled to the camera's image.
    pub rescale_sketch: bool,
    /// Times the job was started, this start included.
    pub attempts: i64,
}

/// Takes the oldest queued job and marks it running (one statement: two workers never
/// take the same job).
pub async fn claim_job(db: &SqlitePool) -> Result<Option<ClaimedJob>, sqlx::Error> {
    sqlx::query_as(&format!(
        "UPDATE jobs SET status = 'running', attempts = attempts + 1, started_at = {NOW}, \
         updated_at = {NOW}, {CLEAR_PROGRESS}
         WHERE id = (SELECT id FROM jobs WHERE status = 'queued' ORDER BY seq LIMIT 1)
         RETURNING id, mesh_id, sketch, camera, config, rescale_sketch, attempts"
    ))
    .fetch_optional(db)
    .await
}

/// Where a running job's training is, as its worker reports it.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Progress {
    /// The stage's name.
    pub stage: String,
    /// The whole job's progress, 0–1.
    pub fraction: f64,
    /// The total loss of the last iteration (not finite: stored as null).
    pub loss: f64,
    /// The stage's iteration, from 1 (None while the camera is fitted).
    pub iteration: Option<usize>,
    /// Iterations the stage has.
    pub iterations: Option<usize>,
    /// The iteration's loss terms.
    pub loss_terms: Option<LossTermsView>,
}

/// Writes a running job's progress.
pub async fn update_progress(db: &SqlitePool, id: &str, p: &Progress) -> Result<(), sqlx::Error> {
    let count = |n: Option<usize>| n.map(|n| i64::try_from(n).unwrap_or(i64::MAX));
    let terms = p.loss_terms.as_ref().and_then(|t| serde_json::to_string(t).ok());
    sqlx::query(&format!(
        "UPDATE jobs SET stage = ?, progress = ?, loss = ?, iteration = ?, iterations = ?, \
         loss_terms = ?, updated_at = {NOW} WHERE id = ? AND status = 'running'"
    ))
    .bind(&p.stage)
    .bind(p.fraction)
    .bind(if p.loss.is_finite() { Some(p.loss) } else { None })
    .bind(count(p.iteration))
    .bind(count(p.iterations))
    .bind(terms)
    .bind(id)
    .execute(db)
    .await?;
    Ok(())
}

/// How a job's run ended, other than success.
pub enum JobEnd<'a> {
    /// Failed, for this reason.
    Failed(&'a str),
    /// Stopped by a `DELETE`.
    Cancelled,
    /// Interrupted by a shutdown: back to the queue, this start not counted.
    Requeued,
}

/// Ends a job's run (other than success), adding `training_seconds` to its total.
pub async fn finish_job(
    db: &SqlitePool,
    id: &str,
    end: JobEnd<'_>,
    training_seconds: f64,
) -> Result<(), sqlx::Error> {
    let (sql, reason) = match end {
        JobEnd::Failed(reason) => (
            format!(
                "UPDATE jobs SET status = 'failed', error = ?, finished_at = {NOW}, \
                 updated_at = {NOW}, training_seconds = training_seconds + ? WHERE id = ?"
            ),
            Some(reason),
        ),
        JobEnd::Cancelled => (
            format!(
                "UPDATE jobs SET status = 'cancelled', finished_at = {NOW}, updated_at = {NOW}, \
                 training_seconds = training_seconds + ? WHERE id = ?"
            ),
            None,
        ),
        JobEnd::Requeued => (
            format!(
                "UPDATE jobs SET status = 'queued', attempts = MAX(attempts - 1, 0), \
                 {CLEAR_PROGRESS}, updated_at = {NOW}, training_seconds = training_seconds + ? \
                 WHERE id = ?"
            ),
            None,
        ),
    };
    let mut q = sqlx::query(&sql);
    if let Some(reason) = reason {
        q = q.bind(reason);
    }
    q.bind(training_seconds).bind(id).execute(db).await?;
    Ok(())
}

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

async fn insert_model_in<'e, E: sqlx::SqliteExecutor<'e>>(
    db: E,
    m: &NewModel<'_>,
) -> Result<(), sqlx::Error> {
    let meta = m.metadata;
    let kind = serde_json::to_value(meta.mlp.kind)
        .ok()
        .and_then(|v| v.as_str().map(str::to_string))
        .unwrap_or_default();
    sqlx::query(concat!(
        "INSERT INTO models (id, hpm, bytes, kind, mesh_id, training_camera, config, metrics, ",
        "sketch, job_id, camera_fit) VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?)"
    ))
    .bind(m.id)
    .bind(m.hpm)
    .bind(m.hpm.len() as i64)
    .bind(kind)
    .bind(&meta.mesh_id)
    .bind(meta.training_camera.to_string())
    .bind(meta.config.to_string())
    .bind(meta.metrics.to_string())
    .bind(m.sketch)
    .bind(m.job_id)
    .bind(meta.camera_fit.as_ref().map(|fit| fit.to_string()))
    .execute(db)
    .await?;
    Ok(())
}

/// Stores an imported model.
pub async fn insert_model(db: &SqlitePool, m: &NewModel<'_>) -> Result<(), sqlx::Error> {
    insert_model_in(db, m).await
}

/// The model row and the job's success in one transaction: a model is visible exactly when
/// its job says succeeded. False when the job was no longer running (cancelled meanwhile):
/// then nothing is written.
pub async fn complete_job(
    db: &SqlitePool,
    job_id: &str,
    m: &NewModel<'_>,
    training_seconds: f64,
) -> Result<bool, sqlx::Error> {
    let mut tx = db.begin().await?;
    let done = sqlx::query(&format!(
        "UPDATE jobs SET status = 'succeeded', model_id = ?, stage = 'done', progress = 1, \
         finished_at = {NOW}, updated_at = {NOW}, training_seconds = training_seconds + ? \
         WHERE id = ? AND status = 'running'"
    ))
    .bind(m.id)
    .bind(training_seconds)
    .bind(job_id)
    .execute(&mut *tx)
    .await?;
    if done.rows_affected() != 1 {
        return Ok(false);
    }
    insert_model_in(&mut *tx, m).await?;
    tx.commit().await?;
    Ok(true)
}

/// A `DELETE` of a job: a queued one is cancelled at once, an ended one (succeeded, failed,
/// cancelled) is deleted (its model stays), a running one is left to its worker. Returns
/// the status the job had (None: no such job).
pub async fn cancel_or_delete_job(
    db: &SqlitePool,
    id: &JobId,
) -> Result<Option<JobStatus>, sqlx::Error> {
    let mut tx = begin_write(db).await?;
    let status: Option<JobStatus> = sqlx::query_scalar("SELECT status FROM jobs WHERE id = ?")
        .bind(id)
        .fetch_optional(&mut *tx)
        .await?;
    match status {
        Some(JobStatus::Queued) => {
            sqlx::query(&format!(
                "UPDATE jobs SET status = 'cancelled', finished_at = {NOW}, updated_at = {NOW} \
                 WHERE id = ?"
            ))
            .bind(id)
            .execute(&mut *tx)
            .await?;
        }
        Some(s) if s.has_ended() => {
            sqlx::query("DELETE FROM jobs WHERE id = ?").bind(id).execute(&mut *tx).await?;
        }
        _ => {}
    }
    tx.commit().await?;
    Ok(status)
}

/// Retention: deletes the jobs that ended more than `days` days ago (their models stay).
/// Returns how many.
pub async fn delete_ended_jobs(db: &SqlitePool, days: u64) -> Result<u64, sqlx::Error> {
    let done = sqlx::query(
        "DELETE FROM jobs WHERE status IN ('succeeded', 'failed', 'cancelled') \
         AND finished_at < strftime('%Y-%m-%dT%H:%M:%fZ', 'now', ?)",
    )
    .bind(format!("-{days} days"))
    .execute(db)
    .await?;
    Ok(done.rows_affected())
}

/// Start-up recovery: jobs left `running` by a crash go back to the queue, or fail once
/// they have been started `max_attempts` times. Returns (re-queued, failed).
pub async fn recover_interrupted(
    db: &SqlitePool,
    max_attempts: i64,
) -> Result<(u64, u64), sqlx::Error> {
    let mut tx = db.begin().await?;
    let failed = sqlx::query(&format!(
        "UPDATE jobs SET status = 'failed', \
         error = 'interrupted ' || attempts || ' times (the server stopped while it trained); giving up', \
         finished_at = {NOW}, updated_at = {NOW}
         WHERE status = 'running' AND attempts >= ?"
    ))
    .bind(max_attempts)
    .execute(&mut *tx)
    .await?
    .rows_affected();
    let requeued = sqlx::query(&format!(
        "UPDATE jobs SET status = 'queued', {CLEAR_PROGRESS}, updated_at = {NOW} \
         WHERE status = 'running'"
    ))
    .execute(&mut *tx)
    .await?
    .rows_affected();
    tx.commit().await?;
    Ok((requeued, failed))
}

/// The columns of a [`ModelView`].
const MODEL_COLUMNS: &str = concat!(
    "id, name, bytes, kind, mesh_id, training_camera, camera_fit, config, metrics, job_id, ",
    "sketch IS NOT NULL AS has_sketch, created_at"
);

/// A model's metadata.
pub async fn get_model(db: &SqlitePool, id: &ModelId) -> Result<Option<ModelView>, sqlx::Error> {
    sqlx::query_as(&format!("SELECT {MODEL_COLUMNS} FROM models WHERE id = ?"))
        .bind(id)
        .fetch_optional(db)
        .await
}

/// Models after the cursor `after`, at most `limit`.
pub async fn list_models(
    db: &SqlitePool,
    after: i64,
    limit: i64,
) -> Result<Page<ModelView>, sqlx::Error> {
    let rows = sqlx::query_as(&format!(
        "SELECT seq, {MODEL_COLUMNS} FROM models WHERE seq > ? ORDER BY seq LIMIT ?"
    ))
    .bind(after)
    .bind(limit + 1)
    .fetch_all(db)
    .await?;
    Ok(page(rows, limit))
}

/// Sets (or with None removes) a model's name; false when there is no such model.
pub async fn set_model_name(
    db: &SqlitePool,
    id: &ModelId,
    name: Option<&str>,
) -> Result<bool, sqlx::Error> {
    let done = sqlx::query("UPDATE models SET name = ? WHERE id = ?")
        .bind(name)
        .bind(id)
        .execute(db)
        .await?;
    Ok(done.rows_affected() == 1)
}

/// The `.hpm` bytes and the training sketch of a model.
pub async fn model_blobs(
    db: &SqlitePool,
    id: &ModelId,
) -> Result<Option<(Vec<u8>, Option<Vec<u8>>)>, sqlx::Error> {
    sqlx::query_as("SELECT hpm, sketch FROM models WHERE id = ?").bind(id).fetch_optional(db).await
}

/// Deletes a model; false when there was none.
pub async fn delete_model(db: &SqlitePool, id: &ModelId) -> Result<bool, sqlx::Error> {
    Ok(sqlx::query("DELETE FROM models WHERE id = ?").bind(id).execute(db).await?.rows_affected()
        == 1)
}

/// Jobs per status, for `/metrics` and readiness.
pub async fn job_counts(db: &SqlitePool) -> Result<Vec<(String, i64)>, sqlx::Error> {
    sqlx::query_as("SELECT status, COUNT(*) FROM jobs GROUP BY status").fetch_all(db).await
}

/// Seconds spent training, over all jobs and attempts, deleted jobs' included.
pub async fn total_training_seconds(db: &SqlitePool) -> Result<f64, sqlx::Error> {
    sqlx::query_scalar(
        "SELECT COALESCE((SELECT SUM(training_seconds) FROM jobs), 0.0) \
         + COALESCE((SELECT training_seconds FROM deleted_jobs WHERE id = 1), 0.0)",
    )
    .fetch_one(db)
    .await
}

// Idempotency keys (`routes::idempotency`): a key's first request, its fingerprint and,
// once it succeeded, its response.

/// The clock idempotency expiries are kept in: whole seconds since 1970.
const UNIX_NOW: &str = "CAST(strftime('%s', 'now') AS INTEGER)";

/// A successful response kept for replay.
#[derive(Debug, Clone)]
pub struct StoredResponse {
    /// The HTTP status.
    pub status: u16,
    /// Its `Content-Type`.
    pub content_type: Option<String>,
    /// Its `Location`.
    pub location: Option<String>,
    /// Its body.
    pub body: Vec<u8>,
}

/// What a request with an idempotency key should do.
#[derive(Debug)]
pub enum IdempotencyClaim {
    /// The key is new (now claimed): run the request.
    New,
    /// The same request succeeded before: answer this again.
    Replay(StoredResponse),
    /// The same request is still running.
    InProgress,
    /// The key was used with another request.
    Mismatch,
}

/// Claims `key` on `route` for a request with this `fingerprint`, or tells what the key
/// already holds. Expired keys are swept first; a new key lives `ttl_secs`.
pub async fn claim_idempotency_key(
    db: &SqlitePool,
    route: &str,
    key: &str,
    fingerprint: &str,
    ttl_secs: i64,
) -> Result<IdempotencyClaim, sqlx::Error> {
    sqlx::query(&format!("DELETE FROM idempotency_keys WHERE expires_at <= {UNIX_NOW}"))
        .execute(db)
        .await?;
    let inserted = sqlx::query(&format!(
        "INSERT INTO idempotency_keys (route, key, fingerprint, expires_at) \
         VALUES (?, ?, ?, {UNIX_NOW} + ?) ON CONFLICT (route, key) DO NOTHING"
    ))
    .bind(route)
    .bind(key)
    .bind(fingerprint)
    .bind(ttl_secs)
    .execute(db)
    .await?;
    if inserted.rows_affected() == 1 {
        return Ok(IdempotencyClaim::New);
    }
    type Row = (String, Option<i64>, Option<String>, Option<String>, Option<Vec<u8>>);
    let row: Option<Row> = sqlx::query_as(
        "SELECT fingerprint, status, content_type, location, body FROM idempotency_keys \
         WHERE route = ? AND key = ?",
    )
    .bind(route)
    .bind(key)
    .fetch_optional(db)
    .await?;
    Ok(match row {
        // Released between the insert and this read: the client may retry at once.
        None => IdempotencyClaim::InProgress,
        Some((stored, _, _, _, _)) if stored != fingerprint => IdempotencyClaim::Mismatch,
        Some((_, Some(status), content_type, location, body)) => {
            IdempotencyClaim::Replay(StoredResponse {
                status: u16::try_from(status).unwrap_or(200),
                content_type,
                location,
                body: body.unwrap_or_default(),
            })
        }
        Some(_) => IdempotencyClaim::InProgress,
    })
}

/// Stores the response of a claimed key's request.
pub async fn complete_idempotency_key(
    db: &SqlitePool,
    route: &str,
    key: &str,
    response: &StoredResponse,
) -> Result<(), sqlx::Error> {
    sqlx::query(
        "UPDATE idempotency_keys SET status = ?, content_type = ?, location = ?, body = ? \
         WHERE route = ? AND key = ?",
    )
    .bind(i64::from(response.status))
    .bind(&response.content_type)
    .bind(&response.location)
    .bind(&response.body)
    .bind(route)
    .bind(key)
    .execute(db)
    .await?;
    Ok(())
}

/// Forgets a claimed key whose request stored no response (it failed or was cancelled).
pub async fn release_idempotency_key(
    db: &SqlitePool,
    route: &str,
    key: &str,
) -> Result<(), sqlx::Error> {
    sqlx::query("DELETE FROM idempotency_keys WHERE route = ? AND key = ? AND status IS NULL")
        .bind(route)
        .bind(key)
        .execute(db)
        .await?;
    Ok(())
}

/// Forgets a key whatever it holds (its replay would name a resource deleted since).
pub async fn forget_idempotency_key(
    db: &SqlitePool,
    route: &str,
    key: &str,
) -> Result<(), sqlx::Error> {
    sqlx::query("DELETE FROM idempotency_keys WHERE route = ? AND key = ?")
        .bind(route)
        .bind(key)
        .execute(db)
        .await?;
    Ok(())
}

/// Whether the resource an idempotent POST on `route` created (its id) still exists.
pub async fn created_resource_exists(
    db: &SqlitePool,
    route: &str,
    id: &str,
) -> Result<bool, sqlx::Error> {
    let sql = match route {
        "/v1/meshes" => "SELECT COUNT(*) FROM meshes WHERE id = ?",
        "/v1/training-jobs" => "SELECT COUNT(*) FROM jobs WHERE id = ?",
        "/v1/models" => "SELECT COUNT(*) FROM models WHERE id = ?",
        _ => return Ok(true),
    };
    let n: i64 = sqlx::query_scalar(sql).bind(id).fetch_one(db).await?;
    Ok(n > 0)
}

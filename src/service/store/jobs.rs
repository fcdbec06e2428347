//! Training jobs: the persistent queue every replica shares. A worker *claims* a job (the
//! oldest queued one, or a running one whose lease expired: its replica died) and holds it
//! by a *lease* it renews with each progress write. Every write a worker makes about its job
//! is fenced by the lease (the job id, which start of it, which replica): a replica whose
//! lease another one took over changes nothing, and learns so at its next renewal. Each start
//! is recorded in `job_attempts`.

use sqlx::FromRow;

use super::meshes::{MeshRow, insert_mesh_on};
use super::{PageSpec, Store, WithSeq, on_backend, page};
use crate::service::resources::{
    JobAttemptView, JobId, JobStatus, LossTermsView, MeshId, Page, TrainingJobView,
};

/// The columns of a [`TrainingJobView`].
const JOB_COLUMNS: &str = concat!(
    "id, name, status, mesh_id, stage, progress, loss, iteration, iterations, loss_terms, attempts, error, ",
    "model_id, training_seconds, created_at, started_at, finished_at, updated_at"
);

/// The assignments that forget a job's progress: a run starts from nothing.
const CLEAR_PROGRESS: &str = concat!(
    "stage = NULL, progress = 0, loss = NULL, ",
    "iteration = NULL, iterations = NULL, loss_terms = NULL"
);

/// The condition that a lease (`$1` job id, `$2` start, `$3` replica) still holds.
const LEASE_HELD: &str = "id = $1 AND starts = $2 AND lease_owner = $3 AND status = 'running'";

/// A job to queue, its inputs checked.
pub struct NewJob<'a> {
    /// The new job's id.
    pub id: &'a JobId,
    /// The mesh it trains on.
    pub mesh_id: &'a MeshId,
    /// The mesh bytes when uploaded with the job (stored content-addressed in the same
    /// transaction as the job), with their vertex and face counts.
    pub mesh: Option<(&'a [u8], usize, usize)>,
    /// The uploaded mesh's up axis ([`crate::io::mesh::UpAxis::name`]).
    pub mesh_up_axis: &'a str,
    /// The uploaded mesh's file name, when the part had one.
    pub mesh_file_name: Option<&'a str>,
    /// The job's label (its model takes it).
    pub name: Option<&'a str>,
    /// The sketch file as uploaded (SVG, stroke JSON or DifferSketching JSON).
    pub sketch: &'a [u8],
    /// Camera JSON.
    pub camera: &'a str,
    /// Training configuration JSON.
    pub config: &'a str,
    /// Whether a sketch drawn for another image size is scaled to the camera's.
    pub rescale_sketch: bool,
    /// Further sketches of the mesh (the same artist, other views) with their camera
    /// JSON, in order.
    pub other_views: &'a [(&'a [u8], String)],
}

/// A job's further sketch, as [`NewJob::other_views`] stored it.
#[derive(FromRow)]
pub struct StoredView {
    /// The sketch file as uploaded.
    pub sketch: Vec<u8>,
    /// Camera JSON.
    pub camera: String,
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
    /// Times the job was started and the start counted, this one included.
    pub attempts: i64,
    /// Times the job was claimed, this claim included (a shutdown's start too): the lease's
    /// fencing token.
    pub starts: i64,
    /// Its further sketches, in order (read with the claim).
    #[sqlx(skip)]
    pub other_views: Vec<StoredView>,
}

/// A replica's hold on a running job: which job, which start of it, whose. Every write
/// about the run names it, and changes nothing once another replica took the job over.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Lease {
    /// The job.
    pub job_id: String,
    /// Which claim of it (the job's `starts` when claimed).
    pub start: i64,
    /// The replica holding it.
    pub replica: String,
}

impl ClaimedJob {
    /// The lease `replica` holds on this job by claiming it.
    pub fn lease(&self, replica: &str) -> Lease {
        Lease { job_id: self.id.clone(), start: self.starts, replica: replica.to_string() }
    }
}

/// What renewing a lease found.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LeaseCheck {
    /// Still held (renewed); whether a `DELETE` asked the run to stop.
    Held {
        /// A `DELETE` asked to stop.
        cancel_requested: bool,
    },
    /// Another replica took the job over, or it ended: the run must stop and keep nothing.
    Lost,
}

/// Where a running job's training is, as its worker process reports it (a `progress` line
/// of its stdout, `worker::child::Event`), the lease renewal stores it and the job's view
/// reads it back: one shape from the training to the client.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Progress {
    /// The stage's name.
    pub stage: String,
    /// The whole job's progress, 0–1.
    pub fraction: f64,
    /// The total loss of the last iteration (None when it is not finite: stored as null).
    pub loss: Option<f64>,
    /// The stage's iteration, from 1 (None while the camera is fitted).
    #[serde(default)]
    pub iteration: Option<usize>,
    /// Iterations the stage has.
    #[serde(default)]
    pub iterations: Option<usize>,
    /// The iteration's loss terms, unweighted.
    #[serde(default)]
    pub loss_terms: Option<LossTermsView>,
}

/// How a job's run ended, other than success.
pub enum JobEnd<'a> {
    /// Failed, for this reason.
    Failed(&'a str),
    /// Stopped by a `DELETE`.
    Cancelled,
    /// Interrupted by a shutdown or a passing failure: back to the queue, this start not
    /// counted.
    Requeued,
    /// The lease could not be renewed in time (the database did not answer): the run
    /// stopped; if the lease still holds, the job goes back to the queue as `Requeued`.
    LeaseLost,
    /// The worker process went silent (stopped, hung) and was killed: back to the queue,
    /// this start counted; after `max_attempts` such starts the job fails with `reason`.
    Silent {
        /// What the supervisor saw (the failure's reason once the attempts are used up).
        reason: &'a str,
        /// Starts a job may take (`--max-attempts`).
        max_attempts: i64,
    },
    /// The run found no room for its output (a full disk or database): back to the queue as
    /// [`JobEnd::Silent`] is, this start counted.
    StorageFull {
        /// What the filesystem or the database said.
        reason: &'a str,
        /// Starts a job may take (`--max-attempts`).
        max_attempts: i64,
    },
}

impl JobEnd<'_> {
    /// The outcome recorded in the attempt's row.
    fn outcome(&self) -> &'static str {
        match self {
            JobEnd::Failed(_) => "failed",
            JobEnd::Cancelled => "cancelled",
            JobEnd::Requeued => "requeued",
            JobEnd::LeaseLost => "lease_lost",
            JobEnd::Silent { .. } => "silent",
            JobEnd::StorageFull { .. } => "storage_full",
        }
    }
}

/// Closes a lease's attempt row with `$outcome` (in the transaction `$tx`).
macro_rules! close_attempt {
    ($tx:expr, $d:expr, $lease:expr, $outcome:expr) => {
        sqlx::query(&format!(
            "UPDATE job_attempts SET ended_at = {}, outcome = $3 \
             WHERE job_id = $1 AND attempt = $2 AND ended_at IS NULL",
            $d.now
        ))
        .bind(&$lease.job_id)
        .bind($lease.start)
        .bind($outcome)
        .execute($tx)
        .await
    };
}

/// Closes the open attempt of job `$1`, whose replica stopped renewing: `lease_expired`, ended
/// when its lease expired (now, for a job that held none).
fn close_expired_attempt(d: &super::Dialect) -> String {
    format!(
        "UPDATE job_attempts SET outcome = 'lease_expired', \
         ended_at = COALESCE((SELECT lease_expires_at FROM jobs WHERE id = $1), {}) \
         WHERE job_id = $1 AND ended_at IS NULL",
        d.now
    )
}

/// A job's status, its row locked (PostgreSQL) until the transaction ends, so concurrent
/// cancels and deletes of one job take turns: `locked_status!(executor, dialect, id)`.
macro_rules! locked_status {
    ($executor:expr, $d:expr, $id:expr) => {
        sqlx::query_scalar::<_, JobStatus>(&format!(
            "SELECT status FROM jobs WHERE id = $1{}",
            $d.for_update
        ))
        .bind($id)
        .fetch_optional($executor)
        .await
    };
}

impl Store {
    /// Queues a job (and stores its uploaded mesh) in one transaction; the job as stored.
    pub async fn insert_job(&self, job: &NewJob<'_>) -> Result<TrainingJobView, sqlx::Error> {
        let sql = format!(
            "INSERT INTO jobs (id, status, mesh_id, sketch, camera, config, rescale_sketch, name) \
             VALUES ($1, $2, $3, $4, $5, $6, $7, $8) RETURNING {JOB_COLUMNS}"
        );
        on_backend!(self, |db, d| {
            let mut tx = db.begin().await?;
            if let Some((obj, vertices, faces)) = job.mesh {
                let (up_axis, file_name) = (job.mesh_up_axis, job.mesh_file_name);
                let mesh = MeshRow { id: job.mesh_id, obj, vertices, faces, up_axis, file_name };
                insert_mesh_on!(&mut *tx, &mesh)?;
            }
            let row = sqlx::query_as(&sql)
                .bind(job.id)
                .bind(JobStatus::Queued)
                .bind(job.mesh_id)
                .bind(job.sketch)
                .bind(job.camera)
                .bind(job.config)
                .bind(job.rescale_sketch)
                .bind(job.name)
                .fetch_one(&mut *tx)
                .await?;
            for (position, (sketch, camera)) in job.other_views.iter().enumerate() {
                sqlx::query(
                    "INSERT INTO job_views (job_id, position, sketch, camera) \
                     VALUES ($1, $2, $3, $4)",
                )
                .bind(job.id)
                .bind(position as i64)
                .bind(*sketch)
                .bind(camera)
                .execute(&mut *tx)
                .await?;
            }
            tx.commit().await?;
            Ok(row)
        })
    }

    /// A training job.
    pub async fn get_job(&self, id: &JobId) -> Result<Option<TrainingJobView>, sqlx::Error> {
        let sql = format!("SELECT {JOB_COLUMNS} FROM jobs WHERE id = $1");
        on_backend!(self, |db, d| sqlx::query_as(&sql).bind(id).fetch_optional(db).await)
    }

    /// A page of jobs (with this status, if given).
    pub async fn list_jobs(
        &self,
        status: Option<JobStatus>,
        spec: PageSpec,
    ) -> Result<Page<TrainingJobView>, sqlx::Error> {
        let (seq, order) = spec.clauses();
        let sql = format!(
            "SELECT seq, {JOB_COLUMNS} FROM jobs WHERE {seq} AND ($3 IS NULL OR status = $3) \
             {order}"
        );
        let rows: Vec<WithSeq<TrainingJobView>> = on_backend!(self, |db, d| {
            let query = sqlx::query_as(&sql).bind(spec.after()).bind(spec.limit + 1);
            query.bind(status).fetch_all(db).await?
        });
        Ok(page(rows, spec.limit))
    }

    /// A job's starts, oldest first (None: no such job).
    pub async fn job_attempts(
        &self,
        id: &JobId,
    ) -> Result<Option<Vec<JobAttemptView>>, sqlx::Error> {
        on_backend!(self, |db, d| {
            let exists: Option<i64> = sqlx::query_scalar("SELECT seq FROM jobs WHERE id = $1")
                .bind(id)
                .fetch_optional(db)
                .await?;
            if exists.is_none() {
                return Ok(None);
            }
            let attempts = sqlx::query_as(
                "SELECT attempt, replica, started_at, ended_at, outcome FROM job_attempts \
                 WHERE job_id = $1 ORDER BY attempt",
            )
            .bind(id)
            .fetch_all(db)
            .await?;
            Ok(Some(attempts))
        })
    }

    /// Takes a job for `replica`, holding it `lease_secs`: the oldest queued one, or a
    /// running one whose lease expired (its replica died; its open attempt is closed at the
    /// lease's end). First ends the expired jobs that must not run again: those a `DELETE`
    /// asked to stop (cancelled) and those started `max_attempts` times (failed). One
    /// transaction; on PostgreSQL the claimed row is locked `SKIP LOCKED`, so replicas
    /// claiming at once take different jobs.
    pub async fn claim_job(
        &self,
        replica: &str,
        lease_secs: f64,
        max_attempts: i64,
    ) -> Result<Option<ClaimedJob>, sqlx::Error> {
        on_backend!(self, |db, d| {
            let expired = format!("(lease_expires_at IS NULL OR lease_expires_at < {})", d.now);
            let mut tx = db.begin_with(d.begin_write).await?;
            // Expired jobs meeting `condition`, locked (PostgreSQL) past other claims' rows.
            let expired_rows = |condition: &str| {
                format!(
                    "SELECT id FROM jobs WHERE status = 'running' AND {expired} AND {condition}{}",
                    d.for_update_skip_locked
                )
            };
            let cancelled: Vec<String> = sqlx::query_scalar(&format!(
                "UPDATE jobs SET status = 'cancelled', finished_at = {now}, updated_at = {now} \
                 WHERE id IN ({}) RETURNING id",
                expired_rows("cancel_requested"),
                now = d.now
            ))
            .fetch_all(&mut *tx)
            .await?;
            let failed: Vec<String> = sqlx::query_scalar(&format!(
                "UPDATE jobs SET status = 'failed', \
                 error = 'interrupted ' || attempts || ' times (the replica training it stopped \
                 renewing its lease); giving up', finished_at = {now}, updated_at = {now} \
                 WHERE id IN ({}) RETURNING id",
                expired_rows("attempts >= $1"),
                now = d.now
            ))
            .bind(max_attempts)
            .fetch_all(&mut *tx)
            .await?;
            let close_expired = close_expired_attempt(d);
            for id in cancelled.iter().chain(&failed) {
                sqlx::query(&close_expired).bind(id).execute(&mut *tx).await?;
            }
            // The clock moves between statements: a lease that expired since the two ends above
            // were decided is not claimed unless they would have let it run again (it ends at
            // the next claim instead).
            let candidate: Option<String> = sqlx::query_scalar(&format!(
                "SELECT id FROM jobs WHERE status = 'queued' OR (status = 'running' AND {expired} \
                 AND attempts < $1 AND NOT cancel_requested) ORDER BY seq LIMIT 1{}",
                d.for_update_skip_locked
            ))
            .bind(max_attempts)
            .fetch_optional(&mut *tx)
            .await?;
            let Some(id) = candidate else {
                tx.commit().await?;
                return Ok(None);
            };
            sqlx::query(&close_expired).bind(&id).execute(&mut *tx).await?;
            let mut job: ClaimedJob = sqlx::query_as(&format!(
                "UPDATE jobs SET status = 'running', attempts = attempts + 1, starts = starts + 1, \
                 started_at = {now}, \
                 updated_at = {now}, lease_owner = $2, lease_expires_at = {until}, \
                 cancel_requested = FALSE, {CLEAR_PROGRESS} \
                 WHERE id = $1 \
                 RETURNING id, mesh_id, sketch, camera, config, rescale_sketch, attempts, starts",
                now = d.now,
                until = d.now_plus_secs("$3"),
            ))
            .bind(&id)
            .bind(replica)
            .bind(lease_secs)
            .fetch_one(&mut *tx)
            .await?;
            job.other_views = sqlx::query_as(
                "SELECT sketch, camera FROM job_views WHERE job_id = $1 ORDER BY position",
            )
            .bind(&id)
            .fetch_all(&mut *tx)
            .await?;
            sqlx::query(&format!(
                "INSERT INTO job_attempts (job_id, attempt, replica, started_at) \
                 VALUES ($1, $2, $3, {})",
                d.now
            ))
            .bind(&job.id)
            .bind(job.starts)
            .bind(replica)
            .execute(&mut *tx)
            .await?;
            tx.commit().await?;
            Ok(Some(job))
        })
    }

    /// The replicas holding running jobs' leases.
    pub async fn lease_owners(&self) -> Result<Vec<String>, sqlx::Error> {
        const SQL: &str = "SELECT DISTINCT lease_owner FROM jobs \
                           WHERE status = 'running' AND lease_owner IS NOT NULL";
        on_backend!(self, |db, d| sqlx::query_scalar(SQL).fetch_all(db).await)
    }

    /// Ends now the leases `replica` holds (it is known dead), so the next claim takes its
    /// jobs over; how many.
    pub async fn expire_leases_of(&self, replica: &str) -> Result<u64, sqlx::Error> {
        on_backend!(self, |db, d| {
            let sql = format!(
                "UPDATE jobs SET lease_expires_at = {} WHERE status = 'running' AND lease_owner = $1",
                d.now
            );
            Ok(sqlx::query(&sql).bind(replica).execute(db).await?.rows_affected())
        })
    }

    /// Renews a lease for `lease_secs` from now, writing the run's progress with it when
    /// given; says whether the lease still holds and whether a `DELETE` asked to stop.
    pub async fn renew_lease(
        &self,
        lease: &Lease,
        lease_secs: f64,
        progress: Option<&Progress>,
    ) -> Result<LeaseCheck, sqlx::Error> {
        let count = |n: Option<usize>| n.map(|n| i64::try_from(n).unwrap_or(i64::MAX));
        on_backend!(self, |db, d| {
            let until = d.now_plus_secs("$4");
            let held: Option<bool> = match progress {
                None => {
                    sqlx::query_scalar(&format!(
                        "UPDATE jobs SET lease_expires_at = {until} WHERE {LEASE_HELD} \
                         RETURNING cancel_requested"
                    ))
                    .bind(&lease.job_id)
                    .bind(lease.start)
                    .bind(&lease.replica)
                    .bind(lease_secs)
                    .fetch_optional(db)
                    .await?
                }
                Some(p) => {
                    let terms = p.loss_terms.as_ref().and_then(|t| serde_json::to_string(t).ok());
                    sqlx::query_scalar(&format!(
                        "UPDATE jobs SET lease_expires_at = {until}, stage = $5, progress = $6, \
                         loss = $7, iteration = $8, iterations = $9, loss_terms = $10, \
                         updated_at = {now} WHERE {LEASE_HELD} RETURNING cancel_requested",
                        now = d.now
                    ))
                    .bind(&lease.job_id)
                    .bind(lease.start)
                    .bind(&lease.replica)
                    .bind(lease_secs)
                    .bind(&p.stage)
                    .bind(p.fraction)
                    .bind(p.loss.filter(|loss| loss.is_finite()))
                    .bind(count(p.iteration))
                    .bind(count(p.iterations))
                    .bind(terms)
                    .fetch_optional(db)
                    .await?
                }
            };
            Ok(match held {
                Some(cancel_requested) => LeaseCheck::Held { cancel_requested },
                None => LeaseCheck::Lost,
            })
        })
    }

    /// Ends a run (other than success) if its lease still holds, adding `training_seconds`
    /// to the job's total and closing its attempt; false when the lease was lost (nothing
    /// is written then but the attempt's end, if still open).
    pub async fn finish_job(
        &self,
        lease: &Lease,
        end: JobEnd<'_>,
        training_seconds: f64,
    ) -> Result<bool, sqlx::Error> {
        let set = match end {
            JobEnd::Failed(_) => {
                "status = 'failed', error = $5, finished_at = {now}, updated_at = {now}".to_string()
            }
            JobEnd::Cancelled => {
                "status = 'cancelled', finished_at = {now}, updated_at = {now}".to_string()
            }
            JobEnd::Requeued | JobEnd::LeaseLost => format!(
                "status = 'queued', \
                 attempts = CASE WHEN attempts > 0 THEN attempts - 1 ELSE 0 END, \
                 lease_owner = NULL, lease_expires_at = NULL, {CLEAR_PROGRESS}, updated_at = {{now}}"
            ),
            JobEnd::Silent { .. } | JobEnd::StorageFull { .. } => format!(
                "status = CASE WHEN attempts >= $6 THEN 'failed' ELSE 'queued' END, \
                 error = CASE WHEN attempts >= $6 THEN $5 ELSE NULL END, \
                 finished_at = CASE WHEN attempts >= $6 THEN {{now}} ELSE NULL END, \
                 lease_owner = NULL, lease_expires_at = NULL, {CLEAR_PROGRESS}, updated_at = {{now}}"
            ),
        };
        on_backend!(self, |db, d| {
            let sql = format!(
                "UPDATE jobs SET {}, training_seconds = training_seconds + $4 WHERE {LEASE_HELD}",
                set.replace("{now}", d.now)
            );
            let mut tx = db.begin().await?;
            let mut q = sqlx::query(&sql)
                .bind(&lease.job_id)
                .bind(lease.start)
                .bind(&lease.replica)
                .bind(training_seconds);
            match end {
                JobEnd::Failed(reason) => q = q.bind(reason),
                JobEnd::Silent { reason, max_attempts }
                | JobEnd::StorageFull { reason, max_attempts } => {
                    let reason = format!("{reason}, {max_attempts} times; giving up");
                    q = q.bind(reason).bind(max_attempts);
                }
                _ => {}
            }
            let held = q.execute(&mut *tx).await?.rows_affected() == 1;
            close_attempt!(&mut *tx, d, lease, end.outcome())?;
            tx.commit().await?;
            Ok(held)
        })
    }

    /// The model row and the job's success in one transaction: a model is visible exactly
    /// when its job says succeeded. False when the lease no longer held (the job was
    /// cancelled meanwhile, or taken over): then nothing is written.
    pub async fn complete_job(
        &self,
        lease: &Lease,
        model: &super::NewModel<'_>,
        training_seconds: f64,
    ) -> Result<bool, sqlx::Error> {
        on_backend!(self, |db, d| {
            let mut tx = db.begin().await?;
            let done = sqlx::query(&format!(
                "UPDATE jobs SET status = 'succeeded', model_id = $4, stage = 'done', \
                 progress = 1, finished_at = {now}, updated_at = {now}, \
                 training_seconds = training_seconds + $5 WHERE {LEASE_HELD}",
                now = d.now
            ))
            .bind(&lease.job_id)
            .bind(lease.start)
            .bind(&lease.replica)
            .bind(model.id)
            .bind(training_seconds)
            .execute(&mut *tx)
            .await?;
            if done.rows_affected() != 1 {
                return Ok(false);
            }
            super::models::insert_model_on!(&mut *tx, model)?;
            // The model takes the job's name (given when the job was posted).
            sqlx::query(
                "UPDATE models SET name = (SELECT name FROM jobs WHERE id = $1) WHERE id = $2",
            )
            .bind(&lease.job_id)
            .bind(model.id)
            .execute(&mut *tx)
            .await?;
            close_attempt!(&mut *tx, d, lease, "succeeded")?;
            tx.commit().await?;
            Ok(true)
        })
    }

    /// Cancels a job: a queued one at once, a running one is asked to stop
    /// (`cancel_requested`, which its replica reads at its next lease renewal, whichever
    /// replica it is) — or cancelled at once when its lease expired (no replica holds it);
    /// an ended one is left as it is, so a repeated cancel changes nothing. Returns the
    /// status the job had (None: no such job).
    pub async fn cancel_job(&self, id: &JobId) -> Result<Option<JobStatus>, sqlx::Error> {
        on_backend!(self, |db, d| {
            let mut tx = db.begin_with(d.begin_write).await?;
            let status = locked_status!(&mut *tx, d, id)?;
            let cancel_now = format!(
                "UPDATE jobs SET status = 'cancelled', finished_at = {now}, updated_at = {now} \
                 WHERE id = $1",
                now = d.now
            );
            match status {
                Some(JobStatus::Queued) => {
                    sqlx::query(&cancel_now).bind(id).execute(&mut *tx).await?;
                }
                Some(JobStatus::Running) => {
                    let held: Option<Option<bool>> = sqlx::query_scalar(&format!(
                        "UPDATE jobs SET cancel_requested = TRUE WHERE id = $1 \
                         RETURNING lease_expires_at > {}",
                        d.now
                    ))
                    .bind(id)
                    .fetch_optional(&mut *tx)
                    .await?;
                    if held != Some(Some(true)) {
                        sqlx::query(&cancel_now).bind(id).execute(&mut *tx).await?;
                        sqlx::query(&close_expired_attempt(d)).bind(id).execute(&mut *tx).await?;
                    }
                }
                _ => {}
            }
            tx.commit().await?;
            Ok(status)
        })
    }

    /// Deletes an ended job (succeeded, failed, cancelled; its model stays). Returns the
    /// status the job had (None: no such job); a queued or running one is not deleted.
    pub async fn delete_ended_job(&self, id: &JobId) -> Result<Option<JobStatus>, sqlx::Error> {
        on_backend!(self, |db, d| {
            let mut tx = db.begin_with(d.begin_write).await?;
            let status = locked_status!(&mut *tx, d, id)?;
            if status.is_some_and(JobStatus::has_ended) {
                sqlx::query("DELETE FROM jobs WHERE id = $1").bind(id).execute(&mut *tx).await?;
            }
            tx.commit().await?;
            Ok(status)
        })
    }

    /// Retention: deletes the jobs that ended more than `days` days ago (their models stay).
    /// Returns how many.
    pub async fn delete_ended_jobs(&self, days: u64) -> Result<u64, sqlx::Error> {
        on_backend!(self, |db, d| {
            let done = sqlx::query(&format!(
                "DELETE FROM jobs WHERE status IN ('succeeded', 'failed', 'cancelled') \
                 AND finished_at < {}",
                d.now_minus_days("$1")
            ))
            .bind(days as f64)
            .execute(db)
            .await?;
            Ok(done.rows_affected())
        })
    }

    /// Jobs waiting in the queue (every replica's).
    pub async fn queued_job_count(&self) -> Result<i64, sqlx::Error> {
        const SQL: &str = "SELECT COUNT(*) FROM jobs WHERE status = 'queued'";
        on_backend!(self, |db, d| sqlx::query_scalar(SQL).fetch_one(db).await)
    }

    /// Jobs per status, for `/metrics` and readiness.
    pub async fn job_counts(&self) -> Result<Vec<(String, i64)>, sqlx::Error> {
        const SQL: &str = "SELECT status, COUNT(*) FROM jobs GROUP BY status";
        on_backend!(self, |db, d| sqlx::query_as(SQL).fetch_all(db).await)
    }

    /// Seconds spent training, over all jobs and attempts, deleted jobs' included.
    pub async fn total_training_seconds(&self) -> Result<f64, sqlx::Error> {
        const SQL: &str = "SELECT COALESCE((SELECT SUM(training_seconds) FROM jobs), 0.0) \
                           + COALESCE((SELECT training_seconds FROM deleted_jobs WHERE id = 1), 0.0)";
        on_backend!(self, |db, d| sqlx::query_scalar(SQL).fetch_one(db).await)
    }
}

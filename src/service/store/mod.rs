//! The service's storage (sqlx): meshes, the job queue and models, in SQLite (the embedded
//! default, one machine) or PostgreSQL (several replicas), chosen by the database URL. Routes
//! and workers hold a [`Store`] and never see which: each query is written once, with `$N`
//! placeholders both engines read, and the few expressions that differ (the clock, row locks,
//! how a write transaction begins) come from the backend's `Dialect`. Every write that
//! touches more than one row runs in a transaction, so a crash leaves either all of it or none.

mod idempotency;
mod jobs;
mod meshes;
mod models;

use std::str::FromStr;
use std::time::Duration;

use sqlx::pool::PoolConnectionMetadata;
use sqlx::postgres::{PgConnectOptions, PgPoolOptions, PgTransactionManager};
use sqlx::sqlite::{
    SqliteConnectOptions, SqliteJournalMode, SqlitePoolOptions, SqliteSynchronous,
    SqliteTransactionManager,
};
use sqlx::{Connection, FromRow, PgPool, SqlitePool, TransactionManager};

pub use idempotency::{IdempotencyClaim, StoredResponse};
pub use jobs::{ClaimedJob, JobEnd, Lease, LeaseCheck, NewJob, Progress};
pub use models::NewModel;

use super::resources::Page;

/// Why the database could not be opened.
#[derive(Debug, thiserror::Error)]
pub enum OpenError {
    /// The URL names neither SQLite nor PostgreSQL.
    #[error(
        "unsupported database URL scheme `{0}`: use sqlite://PATH (the default) or \
         postgres://USER@HOST:PORT/DATABASE"
    )]
    Scheme(String),
    /// Connecting (or creating the file) failed.
    #[error("{0}")]
    Db(#[from] sqlx::Error),
    /// The schema could not be brought up to date.
    #[error("{0}")]
    Migrate(#[from] sqlx::migrate::MigrateError),
}

/// Which engine a database URL names.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Engine {
    /// `sqlite:` — a file on this machine.
    Sqlite,
    /// `postgres:` / `postgresql:` — a server several replicas share.
    Postgres,
}

impl Engine {
    /// The engine of a sqlx database URL, by its scheme.
    fn of_url(url: &str) -> Result<Engine, OpenError> {
        let scheme = url.split(':').next().unwrap_or_default();
        match scheme {
            "sqlite" => Ok(Engine::Sqlite),
            "postgres" | "postgresql" => Ok(Engine::Postgres),
            _ => Err(OpenError::Scheme(scheme.chars().take(40).collect())),
        }
    }
}

/// A database URL as it may be logged: a password it holds replaced by `***`.
pub fn redacted_url(url: &str) -> String {
    let Some((scheme, rest)) = url.split_once("://") else { return url.to_string() };
    let Some((credentials, host)) = rest.rsplit_once('@') else { return url.to_string() };
    match credentials.split_once(':') {
        Some((user, _password)) => format!("{scheme}://{user}:***@{host}"),
        None => url.to_string(),
    }
}

/// The service's store: a connection pool to SQLite or PostgreSQL. Cheap to clone.
#[derive(Clone)]
pub struct Store {
    backend: Backend,
}

#[derive(Clone)]
enum Backend {
    Sqlite(SqlitePool),
    Postgres(PgPool),
}

/// What the two engines spell differently. Timestamps are text on SQLite
/// (`2026-12-17T11:44:41.123Z`, which orders as time does) and timestamptz on PostgreSQL.
struct Dialect {
    /// The current time, as a timestamp column holds it.
    now: &'static str,
    /// The statement that begins a transaction which reads, then writes.
    begin_write: &'static str,
    /// The clause that locks the rows a `SELECT` in such a transaction read (SQLite: the
    /// transaction holds the database's one write lock already).
    for_update: &'static str,
    /// The clause that locks the row a queue claim read, passing over rows other replicas'
    /// claims hold.
    for_update_skip_locked: &'static str,
    /// The current time in whole seconds since 1970.
    unix_now: &'static str,
    /// `{now} + $N seconds`, `$N` a float: a template whose `{}` is the parameter.
    now_plus_secs: &'static str,
    /// `{now} - $N days`, `$N` a float.
    now_minus_days: &'static str,
}

const SQLITE: Dialect = Dialect {
    now: "strftime('%Y-%m-%dT%H:%M:%fZ', 'now')",
    // Takes the write lock at BEGIN, waiting the busy timeout for it. A deferred transaction
    // would take it at its first write, and under WAL fail at once ("database is locked",
    // SQLITE_BUSY_SNAPSHOT) when another connection wrote since its read.
    begin_write: "BEGIN IMMEDIATE",
    for_update: "",
    for_update_skip_locked: "",
    unix_now: "CAST(strftime('%s', 'now') AS INTEGER)",
    now_plus_secs: "strftime('%Y-%m-%dT%H:%M:%fZ', 'now', '+' || {} || ' seconds')",
    now_minus_days: "strftime('%Y-%m-%dT%H:%M:%fZ', 'now', '-' || {} || ' days')",
};

const POSTGRES: Dialect = Dialect {
    now: "now()",
    begin_write: "BEGIN",
    for_update: " FOR UPDATE",
    for_update_skip_locked: " FOR UPDATE SKIP LOCKED",
    unix_now: "CAST(EXTRACT(EPOCH FROM now()) AS BIGINT)",
    now_plus_secs: "(now() + {} * INTERVAL '1 second')",
    now_minus_days: "(now() - {} * INTERVAL '1 day')",
};

impl Dialect {
    /// `now + param seconds`.
    fn now_plus_secs(&self, param: &str) -> String {
        self.now_plus_secs.replace("{}", param)
    }

    /// `now - param days`.
    fn now_minus_days(&self, param: &str) -> String {
        self.now_minus_days.replace("{}", param)
    }
}

/// Runs `$body` with `$db` bound to the store's pool and `$d` to its [`Dialect`]: the body is
/// written once and compiled for each engine (sqlx's types differ per engine).
macro_rules! on_backend {
    ($store:expr, |$db:ident, $d:ident| $body:expr) => {
        match &$store.backend {
            $crate::service::store::Backend::Sqlite($db) => {
                let $d = &$crate::service::store::SQLITE;
                let _ = $d;
                $body
            }
            $crate::service::store::Backend::Postgres($db) => {
                let $d = &$crate::service::store::POSTGRES;
                let _ = $d;
                $body
            }
        }
    };
}
use on_backend;

/// How long a request waits for a PostgreSQL connection: a database that does not answer in
/// that time is an outage, answered `503` at once rather than after the request timeout.
const ACQUIRE_TIMEOUT: Duration = Duration::from_secs(2);

/// How a store is opened.
#[derive(Debug, Clone)]
pub struct OpenOptions {
    /// Connections the pool keeps at most (PostgreSQL; SQLite's pool is fixed at 8, one
    /// writer at a time anyway).
    pub max_connections: u32,
}

impl Store {
    /// Opens the database at the sqlx `url` and brings its schema up to date
    /// (`migrations/sqlite`, `migrations/postgres`; PostgreSQL's migrator takes an advisory
    /// lock, so replicas starting together migrate once). SQLite: the file is created if
    /// missing; WAL journal, foreign keys on, writers wait up to 10 s for each other.
    pub async fn open(url: &str, options: &OpenOptions) -> Result<Store, OpenError> {
        let backend = match Engine::of_url(url)? {
            Engine::Sqlite => {
                let connect = SqliteConnectOptions::from_str(url)?
                    .create_if_missing(true)
                    .journal_mode(SqliteJournalMode::Wal)
                    .synchronous(SqliteSynchronous::Normal)
                    .busy_timeout(Duration::from_secs(10))
                    .foreign_keys(true);
                let pool = SqlitePoolOptions::new()
                    .max_connections(8)
                    .after_release(|conn, meta| {
                        Box::pin(keep_outside_transactions::<SqliteTransactionManager>(conn, meta))
                    })
                    .connect_with(connect)
                    .await?;
                sqlx::migrate!("./migrations/sqlite").run(&pool).await?;
                Backend::Sqlite(pool)
            }
            Engine::Postgres => {
                let connect = PgConnectOptions::from_str(url)?;
                let pool = PgPoolOptions::new()
                    .max_connections(options.max_connections.max(1))
                    .acquire_timeout(ACQUIRE_TIMEOUT)
                    .after_release(|conn, meta| {
                        Box::pin(keep_outside_transactions::<PgTransactionManager>(conn, meta))
                    })
                    .connect_with(connect)
                    .await?;
                sqlx::migrate!("./migrations/postgres").run(&pool).await?;
                Backend::Postgres(pool)
            }
        };
        Ok(Store { backend })
    }

    /// Whether the database answers (readiness).
    pub async fn ping(&self) -> Result<(), sqlx::Error> {
        on_backend!(self, |db, d| sqlx::query("SELECT 1").execute(db).await.map(|_| ()))
    }

    /// Closes every connection (at shutdown).
    pub async fn close(&self) {
        on_backend!(self, |db, d| db.close().await)
    }
}

/// Whether a connection handed back to the pool may be used again: not while the driver
/// still counts a transaction open on it. A write that finds the disk full makes SQLite roll
/// its transaction back by itself; the driver's own ROLLBACK (of the dropped transaction)
/// then fails, the driver still counts the transaction, and refuses every later `BEGIN` on
/// that connection for good ("attempted to call begin_with at non-zero transaction depth"):
/// the queue would stay stuck after space is freed. Such a connection is closed instead
/// (the pool opens a fresh one when it needs one).
async fn keep_outside_transactions<T: TransactionManager>(
    conn: &mut <T::Database as sqlx::Database>::Connection,
    _: PoolConnectionMetadata,
) -> Result<bool, sqlx::Error> {
    if T::get_transaction_depth(conn) == 0 {
        return Ok(true);
    }
    // A dropped transaction's rollback may still be queued on the connection: a ping runs
    // after it, and then the count is what the rollback left.
    conn.ping().await?;
    Ok(T::get_transaction_depth(conn) == 0)
}

/// Whether `e` says the database does not answer (it is down, restarting, or every
/// connection is taken): the pool timed out or is closed, the connection failed, or
/// PostgreSQL is shutting down or not accepting connections (classes 08 and 57P).
pub fn is_unavailable(e: &sqlx::Error) -> bool {
    match e {
        sqlx::Error::PoolTimedOut | sqlx::Error::PoolClosed => true,
        sqlx::Error::Io(io) => io.kind() != std::io::ErrorKind::StorageFull,
        sqlx::Error::Database(db) => {
            db.code().is_some_and(|c| c.starts_with("08") || c.starts_with("57P"))
        }
        _ => false,
    }
}

/// Whether `e` says the storage is full: SQLite's `SQLITE_FULL` (13: the disk, or the
/// database's page limit), PostgreSQL's `53100 disk_full`, or an I/O error of that kind.
pub fn is_storage_full(e: &sqlx::Error) -> bool {
    match e {
        sqlx::Error::Database(db) => matches!(db.code().as_deref(), Some("13" | "53100")),
        sqlx::Error::Io(io) => io.kind() == std::io::ErrorKind::StorageFull,
        _ => false,
    }
}

/// What kind of stored resource an id names.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Stored {
    /// A mesh (`meshes`).
    Mesh,
    /// A training job (`jobs`).
    Job,
    /// A model (`models`).
    Model,
}

impl Store {
    /// Whether the resource `id` of this kind is stored (now: another replica may have
    /// deleted what this one's caches hold).
    pub async fn exists(&self, kind: Stored, id: &str) -> Result<bool, sqlx::Error> {
        let sql = match kind {
            Stored::Mesh => "SELECT COUNT(*) FROM meshes WHERE id = $1",
            Stored::Job => "SELECT COUNT(*) FROM jobs WHERE id = $1",
            Stored::Model => "SELECT COUNT(*) FROM models WHERE id = $1",
        };
        let n: i64 =
            on_backend!(self, |db, d| sqlx::query_scalar(sql).bind(id).fetch_one(db).await?);
        Ok(n > 0)
    }
}

#[derive(FromRow)]
struct WithSeq<T> {
    seq: i64,
    #[sqlx(flatten)]
    row: T,
}

/// Which page of a list to read: the rows after the cursor (a `seq`) in the list's order, at
/// most `limit` of them.
#[derive(Debug, Clone, Copy)]
pub struct PageSpec {
    /// The last `seq` of the previous page; none for the first page.
    pub cursor: Option<i64>,
    /// Rows per page.
    pub limit: i64,
    /// Newest first (descending `seq`) rather than oldest first.
    pub newest_first: bool,
}

impl PageSpec {
    /// The condition on `seq` with the cursor as `$1`, and the `ORDER BY … LIMIT $2` after
    /// the rest of the `WHERE` (`{where}` and `{order}` in a query).
    fn clauses(&self) -> (&'static str, &'static str) {
        if self.newest_first {
            ("seq < $1", "ORDER BY seq DESC LIMIT $2")
        } else {
            ("seq > $1", "ORDER BY seq LIMIT $2")
        }
    }

    /// The cursor to bind as `$1`: the first page starts past either end.
    fn after(&self) -> i64 {
        self.cursor.unwrap_or(if self.newest_first { i64::MAX } else { 0 })
    }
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn urls_name_their_engine_and_lose_their_password_in_logs() {
        assert_eq!(Engine::of_url("sqlite://data/hp.db").ok(), Some(Engine::Sqlite));
        assert_eq!(Engine::of_url("postgres://hp@db:5432/hp").ok(), Some(Engine::Postgres));
        assert_eq!(Engine::of_url("postgresql://db/hp").ok(), Some(Engine::Postgres));
        let err = Engine::of_url("mysql://db/hp").err().map(|e| e.to_string());
        assert!(err.is_some_and(|e| e.contains("`mysql`")));
        assert_eq!(redacted_url("postgres://hp:s3cret@db:5432/hp"), "postgres://hp:***@db:5432/hp");
        assert_eq!(redacted_url("postgres://hp@db/hp"), "postgres://hp@db/hp");
        assert_eq!(redacted_url("sqlite://data/hp.db"), "sqlite://data/hp.db");
    }

    /// A write that finds the disk full makes SQLite end its transaction by itself; the driver
    /// is not told, its ROLLBACK of the dropped transaction fails, and it still counts the
    /// transaction open. Here SQLite is made to end it the same way (a `ROLLBACK` the driver
    /// does not see): every later transaction still begins, on a fresh connection.
    #[tokio::test]
    async fn a_connection_left_inside_a_transaction_is_not_reused() {
        let dir = tempfile::tempdir().unwrap();
        let url = format!("sqlite://{}/hp.db", dir.path().display());
        let store = Store::open(&url, &OpenOptions { max_connections: 1 }).await.unwrap();
        let Backend::Sqlite(pool) = &store.backend else { panic!("a SQLite store") };
        {
            let mut tx = pool.begin_with(SQLITE.begin_write).await.unwrap();
            sqlx::query("ROLLBACK").execute(&mut *tx).await.unwrap();
        }
        for attempt in 0..4 {
            let tx = pool.begin_with(SQLITE.begin_write).await;
            let tx = tx.unwrap_or_else(|e| panic!("transaction {attempt} after: {e}"));
            tx.commit().await.unwrap();
        }
        assert!(store.ping().await.is_ok());
    }

    #[test]
    fn dialects_fill_their_time_arithmetic() {
        assert_eq!(POSTGRES.now_plus_secs("$2"), "(now() + $2 * INTERVAL '1 second')");
        assert!(SQLITE.now_minus_days("$1").contains("'-' || $1 || ' days'"));
    }
}

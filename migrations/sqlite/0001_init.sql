-- The service's store (SPEC §11). Timestamps are RFC 3339 UTC text written by SQLite.

-- Meshes, content-addressed: id = SHA-256 of the OBJ bytes.
CREATE TABLE meshes (
    seq         INTEGER PRIMARY KEY AUTOINCREMENT,
    id          TEXT    NOT NULL UNIQUE,
    obj         BLOB    NOT NULL,
    bytes       INTEGER NOT NULL,
    vertices    INTEGER NOT NULL,
    faces       INTEGER NOT NULL,
    created_at  TEXT    NOT NULL DEFAULT (strftime('%Y-%m-%dT%H:%M:%fZ', 'now'))
);

-- Training jobs: the persistent queue. `attempts` counts starts; a job found `running` at
-- start-up was interrupted by a crash and is re-queued until `attempts` reaches the bound.
CREATE TABLE jobs (
    seq         INTEGER PRIMARY KEY AUTOINCREMENT,
    id          TEXT    NOT NULL UNIQUE,
    status      TEXT    NOT NULL CHECK (status IN ('queued', 'running', 'succeeded', 'failed', 'cancelled')),
    mesh_id     TEXT    NOT NULL,
    sketch      BLOB    NOT NULL,
    camera      TEXT    NOT NULL,
    config      TEXT    NOT NULL,
    rescale_sketch INTEGER NOT NULL DEFAULT 0,
    stage       TEXT,
    progress    REAL    NOT NULL DEFAULT 0,
    loss        REAL,
    attempts    INTEGER NOT NULL DEFAULT 0,
    error       TEXT,
    model_id    TEXT,
    training_seconds REAL NOT NULL DEFAULT 0,
    created_at  TEXT    NOT NULL DEFAULT (strftime('%Y-%m-%dT%H:%M:%fZ', 'now')),
    started_at  TEXT,
    finished_at TEXT,
    updated_at  TEXT    NOT NULL DEFAULT (strftime('%Y-%m-%dT%H:%M:%fZ', 'now'))
);
CREATE INDEX jobs_status ON jobs (status, seq);

-- Models: the `.hpm` bytes (weights, metadata, training mesh) plus queryable columns.
CREATE TABLE models (
    seq         INTEGER PRIMARY KEY AUTOINCREMENT,
    id          TEXT    NOT NULL UNIQUE,
    hpm         BLOB    NOT NULL,
    bytes       INTEGER NOT NULL,
    kind        TEXT    NOT NULL,
    source_mesh_sha256 TEXT NOT NULL,
    training_camera TEXT NOT NULL,
    train_config TEXT   NOT NULL,
    metrics     TEXT    NOT NULL,
    -- The artist's sketch (when trained here), for renders' `sketch` layer.
    sketch      BLOB,
    job_id      TEXT,
    created_at  TEXT    NOT NULL DEFAULT (strftime('%Y-%m-%dT%H:%M:%fZ', 'now'))
);

-- The service's store on PostgreSQL (issue 15): the same tables as migrations/sqlite/ after
-- all of its migrations, in PostgreSQL's types. Timestamps are timestamptz (the service
-- answers with RFC 3339 UTC text, as on SQLite); JSON documents stay text, byte for byte as
-- the service wrote them; blobs are bytea.

-- Meshes, content-addressed: id = SHA-256 of the OBJ bytes.
CREATE TABLE meshes (
    seq         BIGINT GENERATED ALWAYS AS IDENTITY PRIMARY KEY,
    id          TEXT        NOT NULL UNIQUE,
    obj         BYTEA       NOT NULL,
    bytes       BIGINT      NOT NULL,
    vertices    BIGINT      NOT NULL,
    faces       BIGINT      NOT NULL,
    created_at  TIMESTAMPTZ NOT NULL DEFAULT now()
);

-- Training jobs: the persistent queue, shared by every replica. `attempts` counts starts; a
-- running job is held by its replica's lease (`lease_owner`, `lease_expires_at`, renewed by a
-- heartbeat); once it expires any replica takes the job over, until `attempts` reaches the
-- bound. `cancel_requested`: a DELETE asked the running job's replica to stop.
CREATE TABLE jobs (
    seq         BIGINT GENERATED ALWAYS AS IDENTITY PRIMARY KEY,
    id          TEXT        NOT NULL UNIQUE,
    status      TEXT        NOT NULL CHECK (status IN ('queued', 'running', 'succeeded', 'failed', 'cancelled')),
    mesh_id     TEXT        NOT NULL,
    sketch      BYTEA       NOT NULL,
    camera      TEXT        NOT NULL,
    config      TEXT        NOT NULL,
    rescale_sketch BOOLEAN  NOT NULL DEFAULT false,
    stage       TEXT,
    progress    DOUBLE PRECISION NOT NULL DEFAULT 0,
    loss        DOUBLE PRECISION,
    iteration   BIGINT,
    iterations  BIGINT,
    loss_terms  TEXT,
    attempts    BIGINT      NOT NULL DEFAULT 0,
    error       TEXT,
    model_id    TEXT,
    training_seconds DOUBLE PRECISION NOT NULL DEFAULT 0,
    created_at  TIMESTAMPTZ NOT NULL DEFAULT now(),
    started_at  TIMESTAMPTZ,
    finished_at TIMESTAMPTZ,
    updated_at  TIMESTAMPTZ NOT NULL DEFAULT now(),
    lease_owner TEXT,
    lease_expires_at TIMESTAMPTZ,
    cancel_requested BOOLEAN NOT NULL DEFAULT false,
    -- Every claim, a shutdown's too (`attempts` counts those that used one up): the lease's
    -- fencing token and the attempt rows' number.
    starts      BIGINT      NOT NULL DEFAULT 0
);
CREATE INDEX jobs_status ON jobs (status, seq);
CREATE INDEX jobs_lease ON jobs (status, lease_expires_at);

-- Every start (claim) of a job, numbered by `starts` (see migrations/sqlite/0008_job_leases.sql).
CREATE TABLE job_attempts (
    job_id      TEXT        NOT NULL REFERENCES jobs (id) ON DELETE CASCADE,
    attempt     BIGINT      NOT NULL,
    replica     TEXT        NOT NULL,
    started_at  TIMESTAMPTZ NOT NULL,
    ended_at    TIMESTAMPTZ,
    outcome     TEXT,
    PRIMARY KEY (job_id, attempt)
);

-- Models: the `.hpm` bytes (weights, metadata, training mesh) plus queryable columns.
CREATE TABLE models (
    seq         BIGINT GENERATED ALWAYS AS IDENTITY PRIMARY KEY,
    id          TEXT        NOT NULL UNIQUE,
    name        TEXT,
    hpm         BYTEA       NOT NULL,
    bytes       BIGINT      NOT NULL,
    kind        TEXT        NOT NULL,
    mesh_id     TEXT        NOT NULL,
    training_camera TEXT    NOT NULL,
    camera_fit  TEXT,
    config      TEXT        NOT NULL,
    metrics     TEXT        NOT NULL,
    sketch      BYTEA,
    job_id      TEXT,
    created_at  TIMESTAMPTZ NOT NULL DEFAULT now()
);

-- Idempotency-Key: a key's first request and, once it succeeded, its response.
-- `expires_at` is in seconds since 1970.
CREATE TABLE idempotency_keys (
    route        TEXT        NOT NULL,
    key          TEXT        NOT NULL,
    fingerprint  TEXT        NOT NULL,
    status       BIGINT,
    content_type TEXT,
    location     TEXT,
    body         BYTEA,
    created_at   TIMESTAMPTZ NOT NULL DEFAULT now(),
    expires_at   BIGINT      NOT NULL,
    PRIMARY KEY (route, key)
);
CREATE INDEX idempotency_keys_expiry ON idempotency_keys (expires_at);

-- Deleted jobs' training seconds stay counted (hp_training_seconds_total never goes down).
CREATE TABLE deleted_jobs (
    id               INTEGER PRIMARY KEY CHECK (id = 1),
    training_seconds DOUBLE PRECISION NOT NULL DEFAULT 0
);
INSERT INTO deleted_jobs (id) VALUES (1);
CREATE FUNCTION jobs_keep_deleted_training_seconds() RETURNS trigger LANGUAGE plpgsql AS $$
BEGIN
    UPDATE deleted_jobs SET training_seconds = training_seconds + OLD.training_seconds
    WHERE id = 1;
    RETURN OLD;
END
$$;
CREATE TRIGGER jobs_keep_deleted_training_seconds AFTER DELETE ON jobs
    FOR EACH ROW EXECUTE FUNCTION jobs_keep_deleted_training_seconds();

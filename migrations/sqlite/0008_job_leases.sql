-- Scale-out (issue 15): a running job is held by a lease its replica renews; any replica
-- takes over a job whose lease expired. `lease_owner` names the replica (host:pid:nonce),
-- `lease_expires_at` is when the lease ends unless renewed, `cancel_requested` is a DELETE's
-- request to a running job's replica (whichever it is). Jobs left running by a server
-- stopped before this migration hold no lease: claimable at once.
ALTER TABLE jobs ADD COLUMN lease_owner TEXT;
ALTER TABLE jobs ADD COLUMN lease_expires_at TEXT;
ALTER TABLE jobs ADD COLUMN cancel_requested INTEGER NOT NULL DEFAULT 0;
-- Every claim of the job, a shutdown's too (`attempts` counts only those that used one up):
-- the lease's fencing token and the attempt rows' number.
ALTER TABLE jobs ADD COLUMN starts INTEGER NOT NULL DEFAULT 0;
CREATE INDEX jobs_lease ON jobs (status, lease_expires_at);

-- Every start (claim) of a job, numbered by `starts`: which replica ran it, from when to when, and how it ended
-- (`succeeded`, `failed`, `cancelled`, `requeued`, `lease_lost`, `lease_expired`; NULL while it
-- runs). An attempt whose replica died is closed by the replica that takes the job over,
-- ended at its lease's expiry.
CREATE TABLE job_attempts (
    job_id      TEXT    NOT NULL REFERENCES jobs (id) ON DELETE CASCADE,
    attempt     INTEGER NOT NULL,
    replica     TEXT    NOT NULL,
    started_at  TEXT    NOT NULL,
    ended_at    TEXT,
    outcome     TEXT,
    PRIMARY KEY (job_id, attempt)
);

-- Issue 25: a job's further sketches of its mesh (the same artist, other views), in the
-- order they were posted after the first (`jobs.sketch`, `jobs.camera`), each with its
-- camera JSON or the fit request of an automatic one. Deleted with the job.
CREATE TABLE job_views (
    job_id   TEXT    NOT NULL REFERENCES jobs (id) ON DELETE CASCADE,
    position INTEGER NOT NULL,
    sketch   BLOB    NOT NULL,
    camera   TEXT    NOT NULL,
    PRIMARY KEY (job_id, position)
);

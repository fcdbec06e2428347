-- Ended jobs can be deleted (DELETE of an ended job, the retention sweep). The seconds they
-- trained stay counted: hp_training_seconds_total is a counter and must never go down.
CREATE TABLE deleted_jobs (
    id               INTEGER PRIMARY KEY CHECK (id = 1),
    training_seconds REAL    NOT NULL DEFAULT 0
);
INSERT INTO deleted_jobs (id) VALUES (1);
CREATE TRIGGER jobs_keep_deleted_training_seconds AFTER DELETE ON jobs
BEGIN
    UPDATE deleted_jobs SET training_seconds = training_seconds + OLD.training_seconds
    WHERE id = 1;
END;

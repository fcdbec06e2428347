-- A running job's progress in detail, for live clients (the studio's loss chart, issue 14):
-- the current stage's iteration and its iteration count, and that iteration's unweighted loss
-- terms as JSON `{"data", "shape", "slope", "smoothness", "depth"}`. NULL before the first
-- iteration, while the camera is fitted, and on rows written before this migration.
ALTER TABLE jobs ADD COLUMN iteration INTEGER;
ALTER TABLE jobs ADD COLUMN iterations INTEGER;
ALTER TABLE jobs ADD COLUMN loss_terms TEXT;

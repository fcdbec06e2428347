-- Issue 28: a training job's name, given when it is posted (its model takes it when the job
-- succeeds), and a mesh's file name as first uploaded (content-addressed: the first
-- upload's name stays, like its up axis). Null when none was given.
ALTER TABLE jobs ADD COLUMN name TEXT;
ALTER TABLE meshes ADD COLUMN file_name TEXT;

-- Issue 25: a mesh's up axis (what views turn the object about; `+y` for every mesh stored
-- before, as they were drawn), and a model's up axis and warnings (JSON list of
-- {code, message}), copied from its `.hpm` metadata.
ALTER TABLE meshes ADD COLUMN up_axis TEXT NOT NULL DEFAULT '+y';
ALTER TABLE models ADD COLUMN up_axis TEXT NOT NULL DEFAULT '+y';
ALTER TABLE models ADD COLUMN warnings TEXT NOT NULL DEFAULT '[]';

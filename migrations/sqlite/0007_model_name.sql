-- A label people give a model (PATCH /v1/models/{id}; the studio's model list, issue 14):
-- 1–120 characters, no control characters, checked by the service. NULL: none (every model
-- stored before this migration, every import).
ALTER TABLE models ADD COLUMN name TEXT;

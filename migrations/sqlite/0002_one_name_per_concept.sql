-- One name per concept (code, API and database alike): a model's training mesh is its
-- `mesh_id`, its training configuration its `config`.
ALTER TABLE models RENAME COLUMN source_mesh_sha256 TO mesh_id;
ALTER TABLE models RENAME COLUMN train_config TO config;

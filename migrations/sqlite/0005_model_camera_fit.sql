-- A model whose training camera was fitted to its sketch (issue 12) keeps the fit: residual,
-- confidence, alternatives, seconds (the .hpm metadata's camera_fit). NULL: the camera was given.
ALTER TABLE models ADD COLUMN camera_fit TEXT;

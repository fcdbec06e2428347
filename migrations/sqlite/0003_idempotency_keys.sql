-- Idempotency-Key (draft-ietf-httpapi-idempotency-key-header) on the POSTs that create
-- work or data: a key's first request (its route and a fingerprint of the request) and, once
-- it succeeded, its response, replayed to retries. `status` is NULL while the first request
-- runs. `expires_at` is in seconds since 1970; expired rows are swept as keys arrive.
CREATE TABLE idempotency_keys (
    route        TEXT    NOT NULL,
    key          TEXT    NOT NULL,
    fingerprint  TEXT    NOT NULL,
    status       INTEGER,
    content_type TEXT,
    location     TEXT,
    body         BLOB,
    created_at   TEXT    NOT NULL DEFAULT (strftime('%Y-%m-%dT%H:%M:%fZ', 'now')),
    expires_at   INTEGER NOT NULL,
    PRIMARY KEY (route, key)
);
CREATE INDEX idempotency_keys_expiry ON idempotency_keys (expires_at);

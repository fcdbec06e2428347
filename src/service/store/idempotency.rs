//! Idempotency keys (`routes::idempotency`): a key's first request, its fingerprint and,
//! once it succeeded, its response. Expiries are whole seconds since 1970 on the database's
//! clock, so every replica agrees on them.

use super::{Store, Stored, on_backend};

/// A successful response kept for replay.
#[derive(Debug, Clone)]
pub struct StoredResponse {
    /// The HTTP status.
    pub status: u16,
    /// Its `Content-Type`.
    pub content_type: Option<String>,
    /// Its `Location`.
    pub location: Option<String>,
    /// Its body.
    pub body: Vec<u8>,
}

/// What a request with an idempotency key should do.
#[derive(Debug)]
pub enum IdempotencyClaim {
    /// The key is new (now claimed): run the request.
    New,
    /// The same request succeeded before: answer this again.
    Replay(StoredResponse),
    /// The same request is still running.
    InProgress,
    /// The key was used with another request.
    Mismatch,
}

impl Store {
    /// Claims `key` on `route` for a request with this `fingerprint`, or tells what the key
    /// already holds. Expired keys are swept first; a new key lives `ttl_secs`. A claim still
    /// without a response `abandoned_after_secs` after it was made belongs to a request that
    /// cannot be running any more (requests end at the request timeout; a server stopped
    /// or killed meanwhile never released its claims): it is taken over.
    pub async fn claim_idempotency_key(
        &self,
        route: &str,
        key: &str,
        fingerprint: &str,
        ttl_secs: i64,
        abandoned_after_secs: i64,
    ) -> Result<IdempotencyClaim, sqlx::Error> {
        // Twice at most: an abandoned claim is released once, then claimed like a new key
        // (another request may claim it first: then it is that request's).
        for _ in 0..2 {
            match self.claim_once(route, key, fingerprint, ttl_secs, abandoned_after_secs).await? {
                Some(claim) => return Ok(claim),
                None => self.release_idempotency_key(route, key).await?,
            }
        }
        Ok(IdempotencyClaim::InProgress)
    }

    /// One try of [`Store::claim_idempotency_key`]; `None`: the claim found was abandoned.
    async fn claim_once(
        &self,
        route: &str,
        key: &str,
        fingerprint: &str,
        ttl_secs: i64,
        abandoned_after_secs: i64,
    ) -> Result<Option<IdempotencyClaim>, sqlx::Error> {
        type Row = (String, Option<i64>, Option<String>, Option<String>, Option<Vec<u8>>, bool);
        let (inserted, row): (bool, Option<Row>) = on_backend!(self, |db, d| {
            sqlx::query(&format!(
                "DELETE FROM idempotency_keys WHERE expires_at <= {}",
                d.unix_now
            ))
            .execute(db)
            .await?;
            let inserted = sqlx::query(&format!(
                "INSERT INTO idempotency_keys (route, key, fingerprint, expires_at) \
                 VALUES ($1, $2, $3, {} + $4) ON CONFLICT (route, key) DO NOTHING",
                d.unix_now
            ))
            .bind(route)
            .bind(key)
            .bind(fingerprint)
            .bind(ttl_secs)
            .execute(db)
            .await?
            .rows_affected()
                == 1;
            if inserted {
                (true, None)
            } else {
                // Claimed at `expires_at - ttl`: abandoned once `abandoned_after` has passed.
                let row = sqlx::query_as(&format!(
                    "SELECT fingerprint, status, content_type, location, body, \
                     expires_at - $3 + $4 <= {} \
                     FROM idempotency_keys WHERE route = $1 AND key = $2",
                    d.unix_now
                ))
                .bind(route)
                .bind(key)
                .bind(ttl_secs)
                .bind(abandoned_after_secs)
                .fetch_optional(db)
                .await?;
                (false, row)
            }
        });
        if inserted {
            return Ok(Some(IdempotencyClaim::New));
        }
        Ok(Some(match row {
            // Released between the insert and this read: the client may retry at once.
            None => IdempotencyClaim::InProgress,
            // Nothing was stored under an abandoned claim: whatever the request, it is new.
            Some((_, None, _, _, _, true)) => return Ok(None),
            Some((stored, _, _, _, _, _)) if stored != fingerprint => IdempotencyClaim::Mismatch,
            Some((_, Some(status), content_type, location, body, _)) => {
                IdempotencyClaim::Replay(StoredResponse {
                    status: u16::try_from(status).unwrap_or(200),
                    content_type,
                    location,
                    body: body.unwrap_or_default(),
                })
            }
            Some(_) => IdempotencyClaim::InProgress,
        }))
    }

    /// Stores the response of a claimed key's request.
    pub async fn complete_idempotency_key(
        &self,
        route: &str,
        key: &str,
        response: &StoredResponse,
    ) -> Result<(), sqlx::Error> {
        const SQL: &str = "UPDATE idempotency_keys SET status = $1, content_type = $2, \
                           location = $3, body = $4 WHERE route = $5 AND key = $6";
        on_backend!(self, |db, d| {
            sqlx::query(SQL)
                .bind(i64::from(response.status))
                .bind(&response.content_type)
                .bind(&response.location)
                .bind(&response.body)
                .bind(route)
                .bind(key)
                .execute(db)
                .await
                .map(|_| ())
        })
    }

    /// Forgets a claimed key whose request stored no response (it failed or was cancelled).
    pub async fn release_idempotency_key(&self, route: &str, key: &str) -> Result<(), sqlx::Error> {
        const SQL: &str =
            "DELETE FROM idempotency_keys WHERE route = $1 AND key = $2 AND status IS NULL";
        on_backend!(self, |db, d| sqlx::query(SQL)
            .bind(route)
            .bind(key)
            .execute(db)
            .await
            .map(|_| ()))
    }

    /// Forgets a key whatever it holds (its replay would name a resource deleted since).
    pub async fn forget_idempotency_key(&self, route: &str, key: &str) -> Result<(), sqlx::Error> {
        const SQL: &str = "DELETE FROM idempotency_keys WHERE route = $1 AND key = $2";
        on_backend!(self, |db, d| sqlx::query(SQL)
            .bind(route)
            .bind(key)
            .execute(db)
            .await
            .map(|_| ()))
    }

    /// Whether the resource an idempotent POST on `route` created (its id) still exists.
    pub async fn created_resource_exists(
        &self,
        route: &str,
        id: &str,
    ) -> Result<bool, sqlx::Error> {
        let kind = match route {
            "/v1/meshes" => Stored::Mesh,
            "/v1/training-jobs" => Stored::Job,
            "/v1/models" => Stored::Model,
            _ => return Ok(true),
        };
        self.exists(kind, id).await
    }
}

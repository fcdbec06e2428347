//! `Idempotency-Key` on the POSTs that create work or data ([`ROUTES`]), one mechanism for
//! all of them (draft-ietf-httpapi-idempotency-key-header): the first request with a key
//! runs and, when it succeeds, its response (status, `Location`, body) is stored with the
//! key and a fingerprint of the request; a retry with the same key and the same request gets
//! that response again (with `Idempotent-Replayed: true`) instead of creating a second
//! resource. The same key with another request is a 422, a retry while the first still runs
//! a 409. Keys live `--idempotency-ttl-secs` (swept as new ones arrive). A failed first
//! request (4xx, 5xx, timeout) stores nothing: a retry runs again; so does one whose first
//! resource was deleted since (a replay never names a resource that is gone).

use std::sync::Arc;

use axum::body::{Body, Bytes};
use axum::extract::{FromRequest, MatchedPath, Multipart, Request, State};
use axum::http::{HeaderValue, Method, StatusCode, header};
use axum::middleware::Next;
use axum::response::{IntoResponse, Response};
use sha2::{Digest, Sha256};

use crate::service::AppState;
use crate::service::error::ServiceError;
use crate::service::store::{IdempotencyClaim, Store, StoredResponse};

/// The request header (lowercase, as `HeaderName` wants it).
pub const HEADER: &str = "idempotency-key";
/// The response header marking a replayed response.
pub const REPLAYED: &str = "idempotent-replayed";
/// The routes whose POST honours the header (route templates as matched).
pub const ROUTES: [&str; 3] = ["/v1/meshes", "/v1/training-jobs", "/v1/models"];
/// The longest key.
pub const MAX_KEY_CHARS: usize = 255;
/// What a key may contain (UUIDs, ULIDs, base64 and the like): the regular expression the
/// OpenAPI document states (checked without a regex engine).
pub const KEY_PATTERN: &str = "^[A-Za-z0-9_.:~+/=-]{1,255}$";
/// The largest response kept for replay (the views are a few KB).
const MAX_STORED_BYTES: usize = 1024 * 1024;

/// The key, if it is one: 1 to [`MAX_KEY_CHARS`] characters of [`KEY_PATTERN`].
fn check_key(value: &HeaderValue) -> Result<&str, ServiceError> {
    let bad = || {
        ServiceError::BadRequest(format!(
            "header `Idempotency-Key`: must be 1 to {MAX_KEY_CHARS} characters of letters, \
             digits and `_.:~+/=-`"
        ))
    };
    let key = value.to_str().map_err(|_| bad())?;
    let allowed = |c: char| c.is_ascii_alphanumeric() || "_.:~+/=-".contains(c);
    if key.is_empty() || key.len() > MAX_KEY_CHARS || !key.chars().all(allowed) {
        return Err(bad());
    }
    Ok(key)
}

/// The middleware (a route layer under `/v1`, inside the token check): does nothing for
/// other routes and methods, and for requests without the header.
pub async fn idempotent(State(state): State<Arc<AppState>>, req: Request, next: Next) -> Response {
    let route = req
        .extensions()
        .get::<MatchedPath>()
        .and_then(|p| ROUTES.iter().find(|r| **r == p.as_str()))
        .copied();
    let (Some(route), true) = (route, req.method() == Method::POST) else {
        return next.run(req).await;
    };
    let Some(value) = req.headers().get(HEADER).cloned() else {
        return next.run(req).await;
    };
    match run_once(&state, route, &value, req, next).await {
        Ok(response) | Err(response) => response,
    }
}

async fn run_once(
    state: &AppState,
    route: &'static str,
    value: &HeaderValue,
    req: Request,
    next: Next,
) -> Result<Response, Response> {
    let (parts, body) = req.into_parts();
    let bytes = axum::body::to_bytes(body, state.config.max_body_bytes).await.map_err(|e| {
        let limit = state.config.max_body_bytes;
        if std::error::Error::source(&e).is_some_and(|s| s.is::<http_body_util::LengthLimitError>())
        {
            ServiceError::TooLarge(format!(
                "the request body is larger than the limit ({limit} bytes)"
            ))
        } else {
            ServiceError::BadRequest(format!("the request body could not be read: {e}"))
        }
        .into_response()
    })?;
    // Checked once the body is read, so the client gets the answer on a usable connection.
    let key = check_key(value).map_err(IntoResponse::into_response)?;
    let fingerprint = fingerprint(route, &parts, &bytes).await;
    let ttl_secs = i64::try_from(state.config.idempotency_ttl.as_secs()).unwrap_or(i64::MAX);
    let claim = claim(state, route, key, &fingerprint, ttl_secs)
        .await
        .map_err(|e| ServiceError::from(e).into_response())?;
    match claim {
        IdempotencyClaim::Replay(stored) => return Ok(replay(stored)),
        IdempotencyClaim::InProgress => {
            return Err(ServiceError::Conflict(format!(
                "header `Idempotency-Key`: a request with key `{key}` is still being processed; \
                 retry later"
            ))
            .into_response());
        }
        IdempotencyClaim::Mismatch => {
            return Err(ServiceError::Invalid(format!(
                "header `Idempotency-Key`: key `{key}` was used on this route with another \
                 body; use a new key for a new request (keys are per route: the same key on \
                 another route is a request of its own)"
            ))
            .into_response());
        }
        IdempotencyClaim::New => {}
    }
    let mut claimed =
        Claimed { store: state.store.clone(), route, key: key.to_string(), done: false };
    let response = next.run(Request::from_parts(parts, Body::from(bytes))).await;
    if !response.status().is_success() {
        // Released before answering, so a corrected retry right after finds the key free.
        if let Err(e) = state.store.release_idempotency_key(route, key).await {
            tracing::error!(error = %e, "cannot release an idempotency key");
        }
        claimed.done = true;
        return Ok(response);
    }
    let (parts, body) = response.into_parts();
    let Ok(body) = axum::body::to_bytes(body, MAX_STORED_BYTES).await else {
        return Err(
            ServiceError::Internal("response too large to keep for replay".into()).into_response()
        );
    };
    let text = |name: header::HeaderName| {
        parts.headers.get(name).and_then(|v| v.to_str().ok()).map(str::to_string)
    };
    let stored = StoredResponse {
        status: parts.status.as_u16(),
        content_type: text(header::CONTENT_TYPE),
        location: text(header::LOCATION),
        body: body.to_vec(),
    };
    if let Err(e) = state.store.complete_idempotency_key(route, key, &stored).await {
        // The work is done; its answer still goes out, only a retry would redo it.
        tracing::error!(error = %e, "cannot store an idempotent response");
    } else {
        claimed.done = true;
    }
    Ok(Response::from_parts(parts, Body::from(body)))
}

/// Claims the key; a stored response whose resource was deleted since is forgotten and the
/// key claimed anew (a replay must not point at a resource that no longer exists).
async fn claim(
    state: &AppState,
    route: &str,
    key: &str,
    fingerprint: &str,
    ttl_secs: i64,
) -> Result<IdempotencyClaim, sqlx::Error> {
    // A request runs at most the request timeout; a few seconds more cover the shutdown
    // grace and clock steps between replicas.
    let abandoned_after = state.config.request_timeout.as_secs().saturating_add(10);
    let abandoned_after = i64::try_from(abandoned_after).unwrap_or(i64::MAX);
    let store = &state.store;
    let claim =
        store.claim_idempotency_key(route, key, fingerprint, ttl_secs, abandoned_after).await?;
    let IdempotencyClaim::Replay(stored) = &claim else { return Ok(claim) };
    let created = stored.location.as_deref().and_then(|l| l.rsplit('/').next()).unwrap_or("");
    if state.store.created_resource_exists(route, created).await? {
        return Ok(claim);
    }
    store.forget_idempotency_key(route, key).await?;
    store.claim_idempotency_key(route, key, fingerprint, ttl_secs, abandoned_after).await
}

/// A claimed key whose request has not stored its response: released when dropped (the
/// request failed or was cancelled by a timeout), so a retry runs again.
struct Claimed {
    store: Store,
    route: &'static str,
    key: String,
    done: bool,
}

impl Drop for Claimed {
    fn drop(&mut self) {
        if self.done {
            return;
        }
        let (store, route, key) = (self.store.clone(), self.route, std::mem::take(&mut self.key));
        if let Ok(runtime) = tokio::runtime::Handle::try_current() {
            runtime.spawn(async move {
                if let Err(e) = store.release_idempotency_key(route, &key).await {
                    tracing::error!(error = %e, "cannot release an idempotency key");
                }
            });
        }
    }
}

/// The stored response again.
fn replay(stored: StoredResponse) -> Response {
    let status = StatusCode::from_u16(stored.status).unwrap_or(StatusCode::OK);
    let mut response = (status, stored.body).into_response();
    let headers = response.headers_mut();
    for (name, value) in
        [(header::CONTENT_TYPE, stored.content_type), (header::LOCATION, stored.location)]
    {
        if let Some(value) = value.and_then(|v| HeaderValue::from_str(&v).ok()) {
            headers.insert(name, value);
        }
    }
    headers.insert(REPLAYED, HeaderValue::from_static("true"));
    response
}

/// What makes two requests the same: the route, the media type and, for a multipart form,
/// each field's name and bytes in order (not the boundary a client library picks anew for a
/// retry, nor file names); other bodies as sent.
async fn fingerprint(route: &str, parts: &axum::http::request::Parts, bytes: &Bytes) -> String {
    let mut hash = Sha256::new();
    let mut put = |part: &[u8]| {
        hash.update((part.len() as u64).to_le_bytes());
        hash.update(part);
    };
    put(route.as_bytes());
    let content_type = parts.headers.get(header::CONTENT_TYPE).map(HeaderValue::as_bytes);
    let media_type = content_type.unwrap_or_default().split(|b| *b == b';').next();
    put(media_type.unwrap_or_default().trim_ascii());
    match multipart_fields(parts, bytes).await {
        Some(fields) => {
            for (name, data) in &fields {
                put(name.as_bytes());
                put(data);
            }
        }
        None => put(bytes),
    }
    hash.finalize().iter().map(|b| format!("{b:02x}")).collect()
}

/// A multipart body's fields, if it is one that parses.
async fn multipart_fields(
    parts: &axum::http::request::Parts,
    bytes: &Bytes,
) -> Option<Vec<(String, Bytes)>> {
    let mut probe = Request::new(Body::from(bytes.clone()));
    *probe.headers_mut() = parts.headers.clone();
    // The body limit travels in the extensions.
    *probe.extensions_mut() = parts.extensions.clone();
    let mut multipart = Multipart::from_request(probe, &()).await.ok()?;
    let mut fields = Vec::new();
    while let Some(field) = multipart.next_field().await.ok()? {
        let name = field.name().unwrap_or_default().to_string();
        fields.push((name, field.bytes().await.ok()?));
    }
    Some(fields)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keys_are_bounded_in_length_and_characters() {
        let check = |text: &str| check_key(&HeaderValue::from_str(text).unwrap()).is_ok();
        assert!(check("5f0c7a1e-3b7d-4c1a-9e0f-2d6b8a4c1e93"));
        assert!(check("a"));
        assert!(check(&"k".repeat(MAX_KEY_CHARS)));
        assert!(!check(&"k".repeat(MAX_KEY_CHARS + 1)));
        assert!(!check(""));
        for bad in ["with space", "quote\"", "semi;colon", "back\\slash", "über"] {
            let value = HeaderValue::from_bytes(bad.as_bytes()).unwrap();
            assert!(check_key(&value).is_err(), "{bad}");
        }
    }
}

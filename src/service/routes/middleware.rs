//! Middleware: bearer-token auth, request metrics, CORS, per-request logs, and the one
//! place where plain error responses made below the handlers become problem+json.

use std::sync::Arc;
use std::time::{Duration, Instant};

use axum::extract::{MatchedPath, Request, State};
use axum::http::{HeaderMap, HeaderValue, Method, StatusCode, header};
use axum::middleware::Next;
use axum::response::{IntoResponse, Response};
use headers::authorization::Bearer;
use headers::{Authorization, HeaderMapExt};
use tower_http::cors::{AllowOrigin, Any, CorsLayer};
use tracing::Span;

use crate::service::error::{PROBLEM_JSON, ServiceError, problem};
use crate::service::{AppState, StartError};

/// Every `/v1` route requires `Authorization: Bearer <token>` when the server has a token.
pub async fn require_token(
    State(state): State<Arc<AppState>>,
    req: Request,
    next: Next,
) -> Response {
    if let Some(token) = &state.config.api_token
        && let Err(refused) = check_bearer(req.headers(), token)
    {
        return refused.into_response();
    }
    next.run(req).await
}

/// `/metrics` requires `--metrics-token` when set, else the API token when there is one.
pub async fn require_metrics_token(
    State(state): State<Arc<AppState>>,
    req: Request,
    next: Next,
) -> Response {
    let token = state.config.metrics_token.as_ref().or(state.config.api_token.as_ref());
    if let Some(token) = token
        && let Err(refused) = check_bearer(req.headers(), token)
    {
        return refused.into_response();
    }
    next.run(req).await
}

/// Whether the request brings `Authorization: Bearer <token>` (the scheme's name is
/// case-insensitive, RFC 7235 §2.1, as `headers` decodes it); the 401 tells a missing
/// token from a wrong one.
fn check_bearer(headers: &HeaderMap, token: &str) -> Result<(), ServiceError> {
    match headers.typed_get::<Authorization<Bearer>>() {
        Some(given) if constant_time_eq(given.token().as_bytes(), token.as_bytes()) => Ok(()),
        Some(_) => Err(ServiceError::Unauthorized { given: true }),
        None => Err(ServiceError::Unauthorized { given: false }),
    }
}

/// Compares without an early exit, so the time taken does not tell how much of a guess
/// was right.
fn constant_time_eq(a: &[u8], b: &[u8]) -> bool {
    a.len() == b.len() && a.iter().zip(b).fold(0u8, |acc, (x, y)| acc | (x ^ y)) == 0
}

/// The methods metrics name; any other is counted as `other`, so invented methods cannot
/// multiply the series.
const KNOWN_METHODS: [Method; 7] = [
    Method::GET,
    Method::HEAD,
    Method::POST,
    Method::PUT,
    Method::DELETE,
    Method::PATCH,
    Method::OPTIONS,
];

/// A request's `method` label: the method when it is a known one, else `other`.
fn method_label(method: &Method) -> &'static str {
    KNOWN_METHODS.iter().find(|m| *m == method).map_or("other", Method::as_str)
}

/// Counts each request and its latency by method, route template and status: labels come
/// only from the known methods and the routes' templates (`other` for the rest), never from
/// the raw request.
pub async fn record_metrics(
    State(state): State<Arc<AppState>>,
    req: Request,
    next: Next,
) -> Response {
    let method = method_label(req.method());
    let route = req
        .extensions()
        .get::<MatchedPath>()
        .map(|p| p.as_str().to_string())
        .unwrap_or_else(|| "other".into());
    let started = Instant::now();
    let response = next.run(req).await;
    state.metrics.record(
        method,
        &route,
        response.status().as_u16(),
        started.elapsed().as_secs_f64(),
    );
    response
}

/// Error responses made below us (body limit, timeout, unknown method) come as plain text;
/// the contract says every error is problem+json. Mapped here, once.
pub async fn problem_for_plain_errors(response: Response) -> Response {
    let status = response.status();
    let is_problem = response
        .headers()
        .get(header::CONTENT_TYPE)
        .is_some_and(|v| v.as_bytes().starts_with(PROBLEM_JSON.as_bytes()));
    if !(status.is_client_error() || status.is_server_error()) || is_problem {
        return response;
    }
    let headers = response.headers().clone();
    let text = axum::body::to_bytes(response.into_body(), 64 * 1024)
        .await
        .map(|b| String::from_utf8_lossy(&b).trim().to_string())
        .unwrap_or_default();
    let detail = match status {
        StatusCode::PAYLOAD_TOO_LARGE => {
            format!("the request body is larger than the limit ({text})")
        }
        StatusCode::REQUEST_TIMEOUT => {
            "the request took longer than the server's timeout".to_string()
        }
        _ if text.is_empty() => status.canonical_reason().unwrap_or("error").to_string(),
        _ => text,
    };
    let mut out = problem(status, &detail);
    for name in [header::ALLOW, header::WWW_AUTHENTICATE] {
        if let Some(v) = headers.get(&name) {
            out.headers_mut().insert(name, v.clone());
        }
    }
    out
}

/// Paths that name no route.
pub async fn not_found() -> Response {
    problem(StatusCode::NOT_FOUND, "no route has this path (the routes are in /openapi.yaml)")
}

/// A route that exists, asked with a method it does not have (axum adds `Allow`).
pub async fn method_not_allowed() -> Response {
    problem(StatusCode::METHOD_NOT_ALLOWED, "this route does not accept that method")
}

/// The span every request's log lines carry: method, URI and request id.
pub fn request_span(req: &Request) -> Span {
    let id = req.headers().get("x-request-id").and_then(|v| v.to_str().ok()).unwrap_or("-");
    tracing::info_span!("request", method = %req.method(), uri = %req.uri(), request_id = %id)
}

/// One line per request, with its status and its latency in milliseconds as a number (so
/// JSON logs can be aggregated without parsing "3 ms").
pub fn log_response(response: &Response, latency: Duration, _span: &Span) {
    tracing::info!(
        status = response.status().as_u16(),
        latency_ms = latency.as_secs_f64() * 1e3,
        "finished processing request"
    );
}

/// CORS for the configured origins (`*`: any); none configured: no CORS headers.
pub fn cors_layer(origins: &[String]) -> Result<Option<CorsLayer>, StartError> {
    if origins.is_empty() {
        return Ok(None);
    }
    let base = CorsLayer::new()
        .allow_methods([Method::GET, Method::POST, Method::PATCH, Method::DELETE])
        .allow_headers([
            header::AUTHORIZATION,
            header::CONTENT_TYPE,
            header::IF_NONE_MATCH,
            header::HeaderName::from_static(super::idempotency::HEADER),
        ])
        // What a page of another origin may read besides the safelisted headers: a 429's or
        // 503's `Retry-After` above all, which the JavaScript client waits for.
        .expose_headers([
            header::ETAG,
            header::LOCATION,
            header::RETRY_AFTER,
            header::HeaderName::from_static(super::idempotency::REPLAYED),
            header::HeaderName::from_static("x-request-id"),
        ]);
    if origins.iter().any(|o| o == "*") {
        return Ok(Some(base.allow_origin(Any)));
    }
    let values = origins
        .iter()
        .map(|o| {
            HeaderValue::from_str(o).map_err(|_| {
                StartError::Config(format!("CORS origin `{o}` is not a valid header value"))
            })
        })
        .collect::<Result<Vec<_>, _>>()?;
    Ok(Some(base.allow_origin(AllowOrigin::list(values))))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_bearer_scheme_is_case_insensitive_and_the_token_is_not() {
        let with = |value: &str| {
            let mut headers = HeaderMap::new();
            headers.insert(header::AUTHORIZATION, HeaderValue::from_str(value).unwrap());
            check_bearer(&headers, "s3cret")
        };
        for accepted in ["Bearer s3cret", "bearer s3cret", "BEARER s3cret", "bEaReR s3cret"] {
            assert!(with(accepted).is_ok(), "{accepted}");
        }
        // A bearer token that is not the server's is told apart from no bearer token.
        for (refused, given) in [
            ("Bearer S3CRET", true),
            ("Bearer s3cre", true),
            ("Basic s3cret", false),
            ("Bearers3cret", false),
            ("s3cret", false),
        ] {
            let refusal = with(refused).unwrap_err();
            assert!(
                matches!(refusal, ServiceError::Unauthorized { given: g } if g == given),
                "{refused}: {refusal:?}"
            );
        }
        let none = check_bearer(&HeaderMap::new(), "s3cret").unwrap_err();
        assert!(matches!(none, ServiceError::Unauthorized { given: false }));
    }

    #[test]
    fn unknown_methods_are_labelled_other() {
        assert_eq!(method_label(&Method::GET), "GET");
        assert_eq!(method_label(&Method::DELETE), "DELETE");
        let invented = Method::from_bytes(&[b'X'; 4096]).unwrap();
        assert_eq!(method_label(&invented), "other");
        assert_eq!(method_label(&Method::TRACE), "other");
    }
}

//! The service's errors and their one mapping to HTTP: RFC 9457 `application/problem+json`.

use axum::extract::multipart::{MultipartError, MultipartRejection};
use axum::extract::rejection::{JsonRejection, PathRejection, QueryRejection};
use axum::http::{HeaderValue, StatusCode, header};
use axum::response::{IntoResponse, Response};

use serde::Serialize;
use utoipa::ToSchema;

use super::resources::ResourceId;
use super::store::{is_storage_full, is_unavailable};
use crate::api::{ApiError, ErrorKind};

/// The media type of every error body.
pub const PROBLEM_JSON: &str = "application/problem+json";

/// Everything a request can fail with; [`ServiceError::status`] is its HTTP status and the
/// message its problem's `detail`.
#[derive(Debug, thiserror::Error)]
pub enum ServiceError {
    /// The request is malformed or a parameter is wrong: not JSON or not a form, an unknown
    /// or missing field, a parameter that does not parse or is out of range (400).
    #[error("{0}")]
    BadRequest(String),
    /// A document the request carries is invalid or cannot serve: a broken mesh, sketch,
    /// camera, config or model, no stroke that matches (422).
    #[error("{0}")]
    Invalid(String),
    /// No such resource (404); ids that do not parse name nothing either.
    #[error("{what} `{id}` does not exist")]
    NotFound {
        /// The resource kind (`mesh`, `training job`, `model`).
        what: &'static str,
        /// The id as given.
        id: String,
    },
    /// The resource's state forbids the operation (409).
    #[error("{0}")]
    Conflict(String),
    /// A body, mesh or sketch over its limit (413).
    #[error("{0}")]
    TooLarge(String),
    /// The body is not of the media type the route reads (415).
    #[error("{0}")]
    UnsupportedMediaType(String),
    /// The server has a token and the request did not bring it, or brought another (401).
    #[error("{}", unauthorized_detail(*.given))]
    Unauthorized {
        /// Whether the request had an `Authorization: Bearer` header (with the wrong token).
        given: bool,
    },
    /// Not ready: shutting down, or the database does not answer (503).
    #[error("{0}")]
    Unavailable(String),
    /// Too much work waiting (429, with `Retry-After`): the request may be repeated then.
    #[error("{detail}")]
    TooManyRequests {
        /// What is full.
        detail: String,
        /// When to try again, seconds.
        retry_after_secs: u64,
    },
    /// The store failed: 507 when its storage is full (nothing was stored; the request may
    /// be repeated once space is freed), else 500.
    #[error("{}", database_detail(.0))]
    Database(#[from] sqlx::Error),
    /// A fault of this program (500).
    #[error("{0}")]
    Internal(String),
}

/// When a `503` (a database outage, a shutdown) may be retried, seconds.
const UNAVAILABLE_RETRY_AFTER_SECS: u64 = 5;

/// What a store error says to the client.
fn database_detail(e: &sqlx::Error) -> String {
    if is_storage_full(e) {
        format!("the server's storage is full, nothing was stored; retry once space is freed ({e})")
    } else if is_unavailable(e) {
        format!("the database does not answer; retry in a few seconds ({e})")
    } else {
        format!("database: {e}")
    }
}

/// What a 401 says: a missing token and a wrong one call for different fixes.
fn unauthorized_detail(given: bool) -> &'static str {
    if given {
        "the bearer token is not this server's (`--api-token`): check the token sent in \
         `Authorization: Bearer <token>`"
    } else {
        "this route requires `Authorization: Bearer <token>` (the server's `--api-token`)"
    }
}

/// What a rejection says is wrong without the framework's phrase around it ("Failed to
/// deserialize query string: …"): its cause (serde's message, with the field's path for
/// JSON), else `text`, the rejection's own; in words for people rather than Rust's type
/// names ([`plain_words`]).
fn source_or_text(e: &dyn std::error::Error, text: String) -> String {
    plain_words(&e.source().map_or(text, |s| s.to_string()))
}

/// serde's and the standard library's parse messages with Rust's type names replaced:
/// `expected f64` is `expected a number`, `invalid digit found in string` is `not a whole
/// number`.
fn plain_words(message: &str) -> String {
    const WORDS: [(&str, &str); 12] = [
        ("invalid float literal", "not a number"),
        ("invalid digit found in string", "not a whole number"),
        ("cannot parse integer from empty string", "empty, not a whole number"),
        ("number too large to fit in target type", "too large a number"),
        ("number too small to fit in target type", "too small a number"),
        ("expected f64", "expected a number"),
        ("expected f32", "expected a number"),
        ("expected i64", "expected a whole number"),
        ("expected u64", "expected a whole number (0 or more)"),
        ("expected u32", "expected a whole number (0 or more)"),
        ("expected usize", "expected a whole number (0 or more)"),
        ("expected a borrowed string", "expected a string"),
    ];
    WORDS.iter().fold(message.to_string(), |text, (rust, plain)| text.replace(rust, plain))
}

impl From<JsonRejection> for ServiceError {
    fn from(e: JsonRejection) -> Self {
        match e {
            JsonRejection::MissingJsonContentType(_) => ServiceError::UnsupportedMediaType(
                "this route reads a JSON body: send it with `Content-Type: application/json`"
                    .into(),
            ),
            JsonRejection::BytesRejection(_) if e.status() == StatusCode::PAYLOAD_TOO_LARGE => {
                ServiceError::TooLarge(e.body_text())
            }
            // A field of the wrong type is a parameter that does not parse, as in a query
            // (400); a document the body carries (a camera) is checked by its parser (422).
            _ => ServiceError::BadRequest(format!(
                "JSON body: {}",
                source_or_text(&e, e.body_text())
            )),
        }
    }
}

impl From<QueryRejection> for ServiceError {
    fn from(e: QueryRejection) -> Self {
        ServiceError::BadRequest(format!("query: {}", source_or_text(&e, e.body_text())))
    }
}

/// A path parameter that is not text (bad percent-encoding, not UTF-8) is the client's
/// fault; a missing one would be the router's.
impl From<PathRejection> for ServiceError {
    fn from(e: PathRejection) -> Self {
        match e {
            PathRejection::FailedToDeserializePathParams(_) => {
                ServiceError::BadRequest(format!("path: {}", source_or_text(&e, e.body_text())))
            }
            _ => ServiceError::Internal(format!("path: {}", e.body_text())),
        }
    }
}

impl From<MultipartRejection> for ServiceError {
    fn from(_: MultipartRejection) -> Self {
        ServiceError::unsupported_form(None)
    }
}

impl From<MultipartError> for ServiceError {
    fn from(e: MultipartError) -> Self {
        if e.status() == StatusCode::PAYLOAD_TOO_LARGE {
            ServiceError::TooLarge(format!(
                "the request body is larger than the limit: {}",
                e.body_text()
            ))
        } else {
            ServiceError::BadRequest(format!(
                "malformed multipart/form-data body: {}",
                plain_words(&e.body_text())
            ))
        }
    }
}

/// The library's classification read once: [`ErrorKind`] is the status.
impl From<ApiError> for ServiceError {
    fn from(e: ApiError) -> Self {
        match e.kind() {
            ErrorKind::Request => ServiceError::BadRequest(e.to_string()),
            ErrorKind::Invalid => ServiceError::Invalid(e.to_string()),
            ErrorKind::TooLarge => ServiceError::TooLarge(e.to_string()),
            // Only a shutdown gets cancelled work answered: a timed-out request's future is
            // gone, and a cancelled job is not a request.
            ErrorKind::Cancelled => {
                ServiceError::Unavailable(format!("{e}: the server is shutting down"))
            }
            ErrorKind::Internal => ServiceError::Internal(e.to_string()),
        }
    }
}

impl ServiceError {
    /// No resource of `T`'s kind with the id `id`.
    pub fn not_found<T: ResourceId>(id: impl Into<String>) -> Self {
        ServiceError::NotFound { what: T::WHAT, id: id.into() }
    }

    /// A 415 for a route that reads a form: what it accepts, and what came (`content_type`,
    /// when the request named one).
    pub fn unsupported_form(content_type: Option<&str>) -> Self {
        // A header may be long or hostile: a few words of it say enough.
        let came = match content_type {
            Some(given) => {
                format!("; this request's is `{}`", given.chars().take(80).collect::<String>())
            }
            None => String::new(),
        };
        ServiceError::UnsupportedMediaType(format!(
            "this route reads a multipart/form-data body (`Content-Type: multipart/form-data; \
             boundary=…`, what `curl -F` and a browser's FormData send){came}"
        ))
    }

    /// The response's status.
    pub fn status(&self) -> StatusCode {
        match self {
            ServiceError::BadRequest(_) => StatusCode::BAD_REQUEST,
            ServiceError::Invalid(_) => StatusCode::UNPROCESSABLE_ENTITY,
            ServiceError::NotFound { .. } => StatusCode::NOT_FOUND,
            ServiceError::Conflict(_) => StatusCode::CONFLICT,
            ServiceError::TooLarge(_) => StatusCode::PAYLOAD_TOO_LARGE,
            ServiceError::UnsupportedMediaType(_) => StatusCode::UNSUPPORTED_MEDIA_TYPE,
            ServiceError::Unauthorized { .. } => StatusCode::UNAUTHORIZED,
            ServiceError::Unavailable(_) => StatusCode::SERVICE_UNAVAILABLE,
            ServiceError::TooManyRequests { .. } => StatusCode::TOO_MANY_REQUESTS,
            ServiceError::Database(e) if is_storage_full(e) => StatusCode::INSUFFICIENT_STORAGE,
            ServiceError::Database(e) if is_unavailable(e) => StatusCode::SERVICE_UNAVAILABLE,
            ServiceError::Database(_) | ServiceError::Internal(_) => {
                StatusCode::INTERNAL_SERVER_ERROR
            }
        }
    }
}

/// An RFC 9457 problem document: every error body.
#[derive(Debug, Serialize, ToSchema)]
pub struct Problem {
    /// Always `about:blank`: the status says what kind of problem it is.
    #[serde(rename = "type")]
    pub kind: &'static str,
    /// The status's reason phrase.
    pub title: &'static str,
    /// The HTTP status.
    pub status: u16,
    /// What is wrong, precisely (the field, the value, the limit).
    pub detail: String,
}

/// A problem document for `status` with `detail`.
pub fn problem(status: StatusCode, detail: &str) -> Response {
    let body = Problem {
        kind: "about:blank",
        title: status.canonical_reason().unwrap_or("Error"),
        status: status.as_u16(),
        detail: detail.to_string(),
    };
    let text = serde_json::to_string(&body).unwrap_or_default();
    let mut response = (status, text).into_response();
    response.headers_mut().insert(header::CONTENT_TYPE, HeaderValue::from_static(PROBLEM_JSON));
    response
}

impl IntoResponse for ServiceError {
    fn into_response(self) -> Response {
        let status = self.status();
        if status.is_server_error() {
            tracing::error!(error = %self, "request failed");
        }
        let mut response = problem(status, &self.to_string());
        if let ServiceError::TooManyRequests { retry_after_secs, .. } = &self {
            response
                .headers_mut()
                .insert(header::RETRY_AFTER, HeaderValue::from(*retry_after_secs));
        }
        if status == StatusCode::SERVICE_UNAVAILABLE {
            let after = HeaderValue::from(UNAVAILABLE_RETRY_AFTER_SECS);
            response.headers_mut().insert(header::RETRY_AFTER, after);
        }
        if let ServiceError::Unauthorized { given } = &self {
            // RFC 6750 §3: a token that was sent and refused is `invalid_token`.
            let challenge = if *given {
                "Bearer realm=\"human-perspective\", error=\"invalid_token\""
            } else {
                "Bearer realm=\"human-perspective\""
            };
            response
                .headers_mut()
                .insert(header::WWW_AUTHENTICATE, HeaderValue::from_static(challenge));
        }
        response
    }
}

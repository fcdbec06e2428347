//! The service's errors and their one mapping to HTTP: RFC 9457 `application/problem+json`.

use axum::http::{HeaderValue, StatusCode, header};
use axum::response::{IntoResponse, Response};

use crate::api::ApiError;

pub const PROBLEM_JSON: &str = "application/problem+json";

#[derive(Debug, thiserror::Error)]
pub enum ServiceError {
    /// The request is malformed: a missing field, an unparsable parameter (400).
    #[error("{0}")]
    BadRequest(String),
    /// Well-formed but invalid content: a broken mesh, sketch, camera or config (422).
    #[error("{0}")]
    Invalid(String),
    #[error("{what} `{id}` does not exist")]
    NotFound { what: &'static str, id: String },
    /// The resource's state forbids the operation (409).
    #[error("{0}")]
    Conflict(String),
    #[error("{0}")]
    TooLarge(String),
    #[error("{0}")]
    UnsupportedMediaType(String),
    #[error("this route requires `Authorization: Bearer <token>`")]
    Unauthorized,
    #[error("{0}")]
    Unavailable(String),
    #[error("database: {0}")]
    Database(#[from] sqlx::Error),
    #[error("{0}")]
    Internal(String),
}

impl From<ApiError> for ServiceError {
    fn from(e: ApiError) -> Self {
        use crate::io::mesh::MeshError;
        use crate::io::sketch::SketchError;
        if matches!(
            e,
            ApiError::Mesh(MeshError::TooLarge { .. })
                | ApiError::Sketch(SketchError::TooLarge { .. })
        ) {
            ServiceError::TooLarge(e.to_string())
        } else if e.is_bad_input() {
            ServiceError::Invalid(e.to_string())
        } else {
            ServiceError::Internal(e.to_string())
        }
    }
}

impl ServiceError {
    pub fn status(&self) -> StatusCode {
        match self {
            ServiceError::BadRequest(_) => StatusCode::BAD_REQUEST,
            ServiceError::Invalid(_) => StatusCode::UNPROCESSABLE_ENTITY,
            ServiceError::NotFound { .. } => StatusCode::NOT_FOUND,
            ServiceError::Conflict(_) => StatusCode::CONFLICT,
            ServiceError::TooLarge(_) => StatusCode::PAYLOAD_TOO_LARGE,
            ServiceError::UnsupportedMediaType(_) => StatusCode::UNSUPPORTED_MEDIA_TYPE,
            ServiceError::Unauthorized => StatusCode::UNAUTHORIZED,
            ServiceError::Unavailable(_) => StatusCode::SERVICE_UNAVAILABLE,
            ServiceError::Database(_) | ServiceError::Internal(_) => {
                StatusCode::INTERNAL_SERVER_ERROR
            }
        }
    }
}

/// A problem document for `status` with `detail`.
pub fn problem(status: StatusCode, detail: &str) -> Response {
    let body = serde_json::json!({
        "type": "about:blank",
        "title": status.canonical_reason().unwrap_or("Error"),
        "status": status.as_u16(),
        "detail": detail,
    });
    let mut response = (status, body.to_string()).into_response();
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
        if matches!(self, ServiceError::Unauthorized) {
            response.headers_mut().insert(
                header::WWW_AUTHENTICATE,
                HeaderValue::from_static("Bearer realm=\"human-perspective\""),
            );
        }
        response
    }
}

//! The parts of the OpenAPI document that are not a handler's own: the API's description,
//! the problem+json error responses handlers refer to, the bearer scheme, and the responses
//! every operation can give (405, 408; 401 under `/v1`).

use axum::body::Bytes;
use utoipa::ToResponse;
use utoipa::openapi::header::HeaderBuilder;
use utoipa::openapi::path::{Operation, ParameterBuilder, ParameterIn};
use utoipa::openapi::schema::{ObjectBuilder, Type};
use utoipa::openapi::security::{HttpAuthScheme, HttpBuilder, SecurityScheme};
use utoipa::openapi::{ContentBuilder, OpenApi, Ref, RefOr, Required, Response, ResponseBuilder};

use self::body::{RenderCurve, RenderImage, RenderJson, RenderPng, Rendered};
use super::extract::ListOrder;
use super::format::TurntableFormat;
use super::idempotency;
use crate::service::error::{PROBLEM_JSON, Problem};
use crate::service::resources::TrainingProgressView;

/// The generated document as served at `/openapi.yaml`.
#[derive(Clone)]
pub struct OpenApiText(pub Bytes);

/// The description, servers, security and shared components.
#[derive(utoipa::OpenApi)]
#[openapi(
    info(
        title = "human-perspective service",
        description = "Learns how an artist's freehand perspective deviates from analytic \
perspective and renders meshes with that deviation (SPEC §11). Every error is an RFC 9457 \
`application/problem+json` document with a precise `detail`. When the server has an API token \
(`HP_API_TOKEN`), every `/v1` route requires `Authorization: Bearer <token>` (the scheme's name \
in any case), and so does `/metrics` (with `HP_METRICS_TOKEN` instead when that is set)."
    ),
    servers((url = "http://127.0.0.1:8080")),
    security((), ("bearer" = [])),
    components(
        schemas(
            Problem, RenderJson, RenderImage, RenderCurve, RenderPng, TrainingProgressView,
            ListOrder, TurntableFormat
        ),
        responses(
            Rendered, NotModified, BadRequest, Unauthorized, NotFound, MethodNotAllowed, Timeout,
            Conflict, TooLarge, UnsupportedMediaType, Invalid, Unavailable, TooManyRequests
        )
    )
)]
pub struct ApiDoc;

/// The client's copy (If-None-Match) is current.
#[derive(ToResponse)]
#[response(headers(
    ("ETag" = String, description = "Strong validator from the model id and the view parameters."),
    ("Cache-Control" = String, description = "How long the client may reuse it."),
))]
pub struct NotModified;

/// Declares problem+json responses: a unit struct per response component, its description
/// and the headers it carries besides the body.
macro_rules! problem_responses {
    ($($(#[doc = $doc:literal])+ $name:ident $([$header:literal: $header_doc:literal])?;)+) => {$(
        $(#[doc = $doc])+
        pub struct $name;

        impl<'s> ToResponse<'s> for $name {
            fn response() -> (&'s str, RefOr<Response>) {
                let description = [$($doc.trim()),+].join(" ");
                let headers: &[(&str, &str)] = &[$(($header, $header_doc))?];
                (stringify!($name), problem_response(&description, headers))
            }
        }
    )+};
}

problem_responses! {
    /// Malformed request (a parameter, a missing or unknown field).
    BadRequest;
    /// Missing or wrong bearer token.
    Unauthorized ["WWW-Authenticate": "`Bearer realm=\"human-perspective\"`, with \
        `error=\"invalid_token\"` when a token was sent and is not the server's"];
    /// No such resource (ids that are not ids name nothing).
    NotFound;
    /// The path exists but not with this method.
    MethodNotAllowed ["Allow": "The methods the path accepts."];
    /// The request took longer than the server's timeout (`HP_REQUEST_TIMEOUT_SECS`).
    Timeout;
    /// The resource's state does not allow this.
    Conflict;
    /// The body is over the limit.
    TooLarge;
    /// The body is not of the expected type.
    UnsupportedMediaType;
    /// Well-formed but invalid content (mesh, sketch, camera, config, model file).
    Invalid;
    /// Not ready: shutting down, or the database does not answer.
    Unavailable ["Retry-After": "Seconds to wait before repeating the request."];
    /// Too much work waiting (the job queue is full): repeat the request after `Retry-After`.
    TooManyRequests ["Retry-After": "Seconds to wait before repeating the request."];
}

/// A response whose body is a [`Problem`], with these (name, description) headers.
fn problem_response(description: &str, headers: &[(&str, &str)]) -> RefOr<Response> {
    let content = ContentBuilder::new().schema(Some(Ref::from_schema_name("Problem"))).build();
    let mut response =
        ResponseBuilder::new().description(description).content(PROBLEM_JSON, content);
    for (name, about) in headers {
        let schema = ObjectBuilder::new().schema_type(Type::String);
        response = response
            .header(*name, HeaderBuilder::new().schema(schema).description(Some(*about)).build());
    }
    RefOr::T(response.build())
}

/// Completes the document assembled from the handlers: the bearer scheme, one-line
/// summaries, and on every operation the responses any request can get — 405 (with `Allow`)
/// and 408 — plus 401 under `/v1`, where the token is checked.
pub fn complete(doc: &mut OpenApi) {
    // Filled in from Cargo.toml, which names no license.
    doc.info.license = None;
    let bearer = SecurityScheme::Http(HttpBuilder::new().scheme(HttpAuthScheme::Bearer).build());
    doc.components.get_or_insert_with(Default::default).add_security_scheme("bearer", bearer);
    for (path, item) in doc.paths.paths.iter_mut() {
        let operations =
            [&mut item.get, &mut item.post, &mut item.patch, &mut item.delete, &mut item.put];
        for operation in operations.into_iter().flatten() {
            // A summary is one line; doc comments wrap theirs.
            if let Some(summary) = operation.summary.as_mut() {
                *summary = summary.replace('\n', " ");
            }
            if path.starts_with("/v1/") {
                add_response(operation, "401", "Unauthorized");
            }
            add_response(operation, "405", "MethodNotAllowed");
            add_response(operation, "408", "Timeout");
        }
        if let Some(post) =
            item.post.as_mut().filter(|_| idempotency::ROUTES.contains(&path.as_str()))
        {
            add_idempotency_key(post);
        }
    }
}

/// The `Idempotency-Key` header of the creating POSTs, and the answers it adds.
fn add_idempotency_key(operation: &mut Operation) {
    let schema = ObjectBuilder::new()
        .schema_type(Type::String)
        .min_length(Some(1))
        .max_length(Some(idempotency::MAX_KEY_CHARS))
        .pattern(Some(idempotency::KEY_PATTERN));
    let parameter = ParameterBuilder::new()
        .name("Idempotency-Key")
        .parameter_in(ParameterIn::Header)
        .required(Required::False)
        .schema(Some(schema))
        .description(Some(
            "Makes a retry safe: a request repeating an earlier successful one's key and \
             content gets that first response again (same status and id, header \
             `Idempotent-Replayed: true`) instead of creating anew. The same key with another \
             request is a 422; a retry while the first runs, a 409. Keys are kept \
             `HP_IDEMPOTENCY_TTL_SECS` (default 24 h).",
        ))
        .build();
    operation.parameters.get_or_insert_with(Vec::new).push(parameter);
    add_response(operation, "409", "Conflict");
    add_response(operation, "422", "Invalid");
}

fn add_response(operation: &mut Operation, status: &str, component: &str) {
    let reference = RefOr::Ref(Ref::from_response_name(component));
    operation.responses.responses.entry(status.to_string()).or_insert(reference);
}

/// The shapes of a render's bodies, for the OpenAPI document only: the SVG is text and the
/// JSON is written by `render::drawing::deviated_json`.
#[allow(dead_code)]
pub mod body {
    use utoipa::{ToResponse, ToSchema};

    /// The drawing, `image/svg+xml`, `application/json` or `image/png`.
    #[derive(ToResponse)]
    #[response(
        description = "The drawing.",
        headers(
            ("ETag" = String, description = "Strong validator from the model id and the view parameters."),
            ("Cache-Control" = String, description = "How long the client may reuse it."),
        ),
    )]
    pub enum Rendered {
        /// A drawing.
        Svg(#[content("image/svg+xml")] String),
        /// SPEC §4 curves with the analytic points.
        Json(#[content("application/json")] RenderJson),
        /// The drawing as a picture on white (`format=png`).
        Png(#[content("image/png")] RenderPng),
    }

    /// A PNG picture's bytes.
    #[derive(ToSchema)]
    #[schema(value_type = String, format = Binary)]
    pub struct RenderPng(Vec<u8>);

    /// A render as JSON: the SPEC §4 schema plus `analytic_points`.
    #[derive(ToSchema)]
    pub struct RenderJson {
        image: RenderImage,
        /// Distance between samples along a curve, pixels.
        sample_spacing_px: f64,
        curves: Vec<RenderCurve>,
    }

    /// The image's size, pixels.
    #[derive(ToSchema)]
    pub struct RenderImage {
        width: u32,
        height: u32,
    }

    /// One curve: deviated image points, the surface points they depict, and their analytic
    /// projections.
    #[derive(ToSchema)]
    pub struct RenderCurve {
        /// `silhouette`, `crease` or `boundary`.
        kind: String,
        closed: bool,
        points: Vec<[f64; 2]>,
        points3d: Vec<[f64; 3]>,
        analytic_points: Vec<[f64; 2]>,
    }
}

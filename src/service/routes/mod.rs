//! The HTTP layer, one module per resource in the style of axum's examples: handlers of a
//! few lines parse with the extractors of `extract`, call the store or the library, and
//! return a view ([`crate::service::resources`]). Each handler's `#[utoipa::path]`
//! describes it, and the router is assembled from those descriptions, so the served
//! OpenAPI document (`/openapi.yaml`, committed as `openapi.yaml`) cannot drift from the
//! routes.

mod blocking;
mod camera_fits;
mod contours;
mod extract;
mod format;
mod health;
pub mod idempotency;
mod meshes;
mod middleware;
mod models;
mod negotiation;
mod openapi;
mod renders;
mod training_jobs;
mod work;

use std::sync::Arc;

use axum::Router;
use axum::body::Bytes;
use axum::extract::{DefaultBodyLimit, Extension};
use axum::http::{Extensions, HeaderMap, HeaderValue, StatusCode, header};
use axum::middleware::{from_fn_with_state, map_response};
use axum::routing::get;
use tower_http::compression::CompressionLayer;
use tower_http::compression::predicate::{NotForContentType, Predicate, SizeAbove};
use tower_http::request_id::{MakeRequestUuid, PropagateRequestIdLayer, SetRequestIdLayer};
use tower_http::set_header::SetResponseHeaderLayer;
use tower_http::timeout::TimeoutLayer;
use tower_http::trace::TraceLayer;
use utoipa::OpenApi as _;
use utoipa_axum::router::OpenApiRouter;
use utoipa_axum::routes;

pub use training_jobs::MAX_WAIT_SECS;

use super::{AppState, StartError, studio};

type Routes = OpenApiRouter<Arc<AppState>>;

/// Responses from this size on are compressed when the client accepts it.
const COMPRESS_FROM_BYTES: u16 = 256;

/// The `/v1` routes (the resources).
fn v1_routes() -> Routes {
    OpenApiRouter::new()
        .routes(routes!(meshes::list_meshes, meshes::create_mesh))
        .routes(routes!(meshes::get_mesh, meshes::delete_mesh))
        .routes(routes!(training_jobs::list_jobs, training_jobs::create_job))
        .routes(routes!(training_jobs::get_job, training_jobs::delete_job))
        .routes(routes!(training_jobs::cancel_job))
        .routes(routes!(training_jobs::job_events))
        .routes(routes!(training_jobs::job_attempts))
        .routes(routes!(models::list_models, models::import_model))
        .routes(routes!(models::get_model, models::update_model, models::delete_model))
        .routes(routes!(models::download_model))
        .routes(routes!(renders::render_get, renders::render_post))
        .routes(routes!(renders::render_turntable))
        .routes(routes!(camera_fits::fit_camera))
        .routes(routes!(contours::draw_contours))
}

/// `/metrics`, apart: it has its own token.
fn metrics_routes() -> Routes {
    OpenApiRouter::new().routes(routes!(health::metrics))
}

/// Every route, `v1` and `metrics` (their layers applied by the caller), `v1` nested under
/// `/v1`.
fn all_routes(v1: Routes, metrics: Routes) -> Routes {
    OpenApiRouter::with_openapi(openapi::ApiDoc::openapi())
        .routes(routes!(health::healthz))
        .routes(routes!(health::readyz))
        .merge(metrics)
        .routes(routes!(health::openapi))
        // The JavaScript client: public, as the document is (the studio's page is not an
        // API resource and stays out of the document; the client is one for other programs).
        .routes(routes!(studio::client_module))
        .nest("/v1", v1)
}

/// The OpenAPI document of the routes.
pub fn openapi() -> utoipa::openapi::OpenApi {
    let mut doc = all_routes(v1_routes(), metrics_routes()).into_openapi();
    openapi::complete(&mut doc);
    doc
}

/// [`openapi`] as YAML, the form `/openapi.yaml` serves and `openapi.yaml` commits.
pub fn openapi_yaml() -> Result<String, StartError> {
    openapi().to_yaml().map_err(|e| StartError::Config(format!("OpenAPI document: {e}")))
}

/// The service: the routes and, outermost first, request ids, tracing, compression, CORS,
/// problem-ifying plain errors, the timeout, metrics and the body limit.
pub fn router(state: Arc<AppState>) -> Result<Router, StartError> {
    // The token is checked first (outermost), before an idempotency key touches the store.
    let v1 = v1_routes()
        .route_layer(from_fn_with_state(state.clone(), idempotency::idempotent))
        .route_layer(from_fn_with_state(state.clone(), middleware::require_token));
    let metrics = metrics_routes()
        .route_layer(from_fn_with_state(state.clone(), middleware::require_metrics_token));
    let mut app = if state.config.role.serves_api() {
        let (app, mut doc) = all_routes(v1, metrics).split_for_parts();
        openapi::complete(&mut doc);
        let yaml =
            doc.to_yaml().map_err(|e| StartError::Config(format!("OpenAPI document: {e}")))?;
        // The studio's page and files: public (no token; the page sends the one typed into
        // it), and not part of the API document.
        app.route("/", get(studio::index))
            .route("/studio/{*path}", get(studio::asset))
            .layer(Extension(openapi::OpenApiText(Bytes::from(yaml))))
    } else {
        // A worker replica: probes and metrics only (every other path is a 404 problem).
        let probes = OpenApiRouter::new()
            .routes(routes!(health::healthz))
            .routes(routes!(health::readyz))
            .merge(metrics);
        probes.split_for_parts().0
    };
    app = app
        .fallback(middleware::not_found)
        .method_not_allowed_fallback(middleware::method_not_allowed)
        .layer(DefaultBodyLimit::max(state.config.max_body_bytes))
        .layer(from_fn_with_state(state.clone(), middleware::record_metrics))
        .layer(TimeoutLayer::with_status_code(
            StatusCode::REQUEST_TIMEOUT,
            state.config.request_timeout,
        ))
        .layer(map_response(middleware::problem_for_plain_errors));
    if let Some(cors) = middleware::cors_layer(&state.config.cors_origins)? {
        app = app.layer(cors);
    }
    // JSON and SVG compress well; the .hpm download (mostly float weights) does not, and an
    // event stream must not wait for a compressor's block to fill. Renders come compressed
    // from the output cache already.
    let compressible = SizeAbove::new(COMPRESS_FROM_BYTES)
        .and(|_, _, _: &HeaderMap, extensions: &Extensions| {
            extensions.get::<negotiation::Negotiated>().is_none()
        })
        .and(NotForContentType::GRPC)
        .and(NotForContentType::IMAGES)
        .and(NotForContentType::SSE)
        .and(NotForContentType::const_new("application/octet-stream"));
    Ok(app
        .layer(CompressionLayer::new().compress_when(compressible))
        // Every response is what its Content-Type says: a browser never sniffs a render or
        // a problem document into something else.
        .layer(SetResponseHeaderLayer::if_not_present(
            header::X_CONTENT_TYPE_OPTIONS,
            HeaderValue::from_static("nosniff"),
        ))
        .layer(
            TraceLayer::new_for_http()
                .make_span_with(middleware::request_span)
                .on_response(middleware::log_response),
        )
        .layer(PropagateRequestIdLayer::x_request_id())
        .layer(SetRequestIdLayer::x_request_id(MakeRequestUuid))
        .with_state(state))
}

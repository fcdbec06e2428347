//! A render's answer negotiated with the client: the validator (`ETag`, `If-None-Match`),
//! how long it may be reused, and the `Accept-Encoding` coding of a cached output, made once
//! and kept with it.

use std::sync::Arc;

use axum::http::{HeaderMap, HeaderValue, header};
use axum::response::{IntoResponse, Response};
use headers::{ETag, HeaderMapExt, IfNoneMatch};

use crate::service::AppState;
use crate::service::cache::{Coding, RenderedOutput};

/// How long a client may reuse a render: a model never changes under its id.
const CACHE_CONTROL: &str = "private, max-age=3600";

/// Whether the client's `If-None-Match` names the render already: the weak comparison of
/// RFC 9110 §13.1.2 (`W/"…"` and `*` match too).
pub(super) fn client_has(headers: &HeaderMap, etag: &ETag) -> bool {
    headers
        .typed_get::<IfNoneMatch>()
        .is_some_and(|client_has| !client_has.precondition_passes(etag))
}

/// Marks a response whose `Content-Encoding` its handler chose: the router's compression
/// layer leaves it alone.
#[derive(Clone, Copy)]
pub(super) struct Negotiated;

/// A rendered output as a `200`: its body (shared with the cache, not copied), in the coding
/// the client prefers when the compression layer would compress it; a coding is made once,
/// then kept with the output (and counted against the cache's bound).
pub(super) fn body_response(
    state: &AppState,
    tag: &str,
    output: &Arc<RenderedOutput>,
    headers: &HeaderMap,
) -> Response {
    let compressible = output.content_type != "image/png"
        && output.body.len() >= usize::from(super::COMPRESS_FROM_BYTES);
    let coded = compressible
        .then(|| preferred_coding(headers))
        .flatten()
        .and_then(|coding| Some((coding, output.coded(coding)?)));
    let content_type = (header::CONTENT_TYPE, output.content_type);
    let mut response = match coded {
        Some((coding, (body, made))) => {
            if made > 0 {
                state.cache.grew(tag, output, made);
            }
            ([content_type, (header::CONTENT_ENCODING, coding.name())], body).into_response()
        }
        None => ([content_type], output.body.clone()).into_response(),
    };
    if compressible {
        response.headers_mut().insert(header::VARY, HeaderValue::from_static("accept-encoding"));
    }
    response.extensions_mut().insert(Negotiated);
    response
}

/// The coding of `Accept-Encoding` the compression layer would choose: the highest `q`
/// (above 0), on a tie brotli before gzip before identity; `None` for identity.
fn preferred_coding(headers: &HeaderMap) -> Option<Coding> {
    let offered = headers
        .get_all(header::ACCEPT_ENCODING)
        .iter()
        .filter_map(|value| value.to_str().ok())
        .flat_map(|value| value.split(','))
        .filter_map(|item| {
            let (name, q) = item.split_once(';').unwrap_or((item, "q=1"));
            let coding = match name.trim() {
                n if n.eq_ignore_ascii_case("br") => Some(Coding::Brotli),
                n if n.eq_ignore_ascii_case("gzip") || n.eq_ignore_ascii_case("x-gzip") => {
                    Some(Coding::Gzip)
                }
                n if n.eq_ignore_ascii_case("identity") => None,
                _ => return None,
            };
            let q = q.trim().strip_prefix(['q', 'Q'])?.strip_prefix('=')?.parse::<f32>().ok()?;
            let thousandths = (q.clamp(0.0, 1.0) * 1000.0).round() as u16;
            (thousandths > 0).then_some((thousandths, coding))
        });
    offered.max().and_then(|(_, coding)| coding)
}

/// A render's answer (`200` or `304`) with its validator and how long it may be reused.
pub(super) fn with_validator(mut response: Response, etag: ETag) -> Response {
    response.headers_mut().typed_insert(etag);
    response.headers_mut().insert(header::CACHE_CONTROL, HeaderValue::from_static(CACHE_CONTROL));
    response
}

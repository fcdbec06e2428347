//! The studio (issue 14): the web page at `/` where an artist trains and explores a model,
//! and the API's JavaScript client (issue 30), `api.js`, which the studio and other
//! frontends import from its stable URL [`CLIENT_PATH`]. The files are plain ES modules with
//! no build step, embedded in the binary (`ASSETS`), so the page needs no CDN and no network
//! at run time and always matches the server that serves it. The page calls only the public
//! `/v1` API; page and client are served without the token (they hold no data), and the
//! page sends the one the user types.
//!
//! Every asset is revalidated (`Cache-Control: no-cache` with an `ETag` of its content): a
//! new binary's page is never mixed with an old one's modules, and a reload costs a `304`.
//! Like every response, an asset carries CORS headers for the origins `--cors-origins`
//! allows, which a page of another origin needs to import the client as a module.

use std::sync::OnceLock;

use axum::extract::Path;
use axum::http::{HeaderMap, HeaderValue, StatusCode, header};
use axum::response::{IntoResponse, Response};
use headers::{ETag, HeaderMapExt, IfNoneMatch};

use crate::api::sha256_hex;
use crate::service::error::problem;

/// Where the JavaScript client is served for every frontend: versioned with the API it
/// speaks (`/v1`), so a later API's client can stand beside it, and apart from `/studio/`,
/// whose files may change with the page.
pub const CLIENT_PATH: &str = "/client/v1/api.js";

/// One embedded file: its URL path, media type and content.
struct Asset {
    path: &'static str,
    content_type: &'static str,
    bytes: &'static [u8],
}

macro_rules! asset {
    ($path:literal, $type:literal, $file:literal) => {
        Asset { path: $path, content_type: $type, bytes: include_bytes!($file) }
    };
}

/// Everything the page loads, and the client. The example is the README's scene and a
/// synthetic artist's sketch of it (`human-perspective synth --mesh examples/scene.obj
/// --camera examples/camera.json --out examples/sketch.svg`), so a first visit can train
/// without bringing files; the clients' examples train from the same files.
const ASSETS: &[Asset] = &[
    asset!("/studio/index.html", "text/html; charset=utf-8", "assets/index.html"),
    asset!("/studio/studio.js", "text/javascript; charset=utf-8", "assets/studio.js"),
    asset!("/client/v1/api.js", "text/javascript; charset=utf-8", "assets/api.js"),
    asset!("/studio/camera.js", "text/javascript; charset=utf-8", "assets/camera.js"),
    asset!("/studio/chart.js", "text/javascript; charset=utf-8", "assets/chart.js"),
    asset!("/studio/studio.css", "text/css; charset=utf-8", "assets/studio.css"),
    asset!("/studio/example/scene.obj", "text/plain; charset=utf-8", "../../../examples/scene.obj"),
    asset!("/studio/example/sketch.svg", "image/svg+xml", "../../../examples/sketch.svg"),
];

/// The page may load only its own files and talk only to its own server; the SVGs it shows
/// are `blob:` URLs of API answers.
const CONTENT_SECURITY_POLICY: &str = "default-src 'self'; img-src 'self' blob: data:; \
     style-src 'self'; script-src 'self'; connect-src 'self'; object-src 'none'; \
     base-uri 'none'; form-action 'none'; frame-ancestors 'none'";

/// The strong ETag of each asset, computed once.
fn etags() -> &'static [ETag] {
    static TAGS: OnceLock<Vec<ETag>> = OnceLock::new();
    TAGS.get_or_init(|| {
        ASSETS
            .iter()
            .map(|a| {
                let tag = format!("\"{}\"", &sha256_hex(a.bytes)[..32]);
                // Hex in quotes is always a valid entity tag.
                tag.parse().unwrap_or_else(|_| unreachable!("hex entity tag {tag}"))
            })
            .collect()
    })
}

/// `GET /`: the page.
pub async fn index(headers: HeaderMap) -> Response {
    serve("/studio/index.html", &headers)
}

/// `GET /studio/{*path}`: the page's files.
pub async fn asset(Path(path): Path<String>, headers: HeaderMap) -> Response {
    serve(&format!("/studio/{path}"), &headers)
}

/// The API's JavaScript client, an ES module: other frontends import it from here, and so
/// does the studio. Public (no token: it holds no data); revalidated with its `ETag`.
#[utoipa::path(get, path = "/client/v1/api.js", operation_id = "javascriptClient", security(()),
    params(("If-None-Match" = Option<String>, Header,
        description = "The ETag of the copy the client has.")),
    responses(
        (status = 200, description = "The module (docs/javascript-client.md describes it).",
            body = String, content_type = "text/javascript",
            headers(
                ("ETag" = String, description = "Strong validator of the module's content."),
                ("Cache-Control" = String, description = "`no-cache`: revalidate every use."),
            )),
        (status = 304, description = "The client's copy (If-None-Match) is current.",
            headers(("ETag" = String, description = "Strong validator of the module's content."))),
    ))]
pub async fn client_module(headers: HeaderMap) -> Response {
    serve(CLIENT_PATH, &headers)
}

fn serve(path: &str, request: &HeaderMap) -> Response {
    let Some(k) = ASSETS.iter().position(|a| a.path == path) else {
        return problem(StatusCode::NOT_FOUND, "the studio has no such file");
    };
    let (asset, etag) = (&ASSETS[k], &etags()[k]);
    let mut headers = HeaderMap::new();
    headers.typed_insert(etag.clone());
    headers.insert(header::CACHE_CONTROL, HeaderValue::from_static("no-cache"));
    headers.insert(header::X_CONTENT_TYPE_OPTIONS, HeaderValue::from_static("nosniff"));
    if asset.path.ends_with(".html") {
        headers.insert(
            header::CONTENT_SECURITY_POLICY,
            HeaderValue::from_static(CONTENT_SECURITY_POLICY),
        );
        // `frame-ancestors 'none'` for browsers that predate it: the page is never framed.
        headers.insert(header::X_FRAME_OPTIONS, HeaderValue::from_static("DENY"));
    }
    let fresh =
        request.typed_get::<IfNoneMatch>().is_some_and(|tags| !tags.precondition_passes(etag));
    if fresh {
        return (StatusCode::NOT_MODIFIED, headers).into_response();
    }
    headers.insert(header::CONTENT_TYPE, HeaderValue::from_static(asset.content_type));
    (headers, asset.bytes).into_response()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_module_the_page_imports_is_embedded() {
        let find = |p: &str| ASSETS.iter().find(|a| a.path == p);
        for page in ASSETS.iter().filter(|a| a.path.ends_with(".html") || a.path.ends_with(".js")) {
            let text = std::str::from_utf8(page.bytes).expect("text assets are UTF-8");
            // `src="/studio/x"`, `href="/studio/x"`, `from "/client/v1/x.js"` and (in the
            // studio) `from "./x.js"` name other assets.
            for piece in text.split(['"', '\'']) {
                let name = match piece.strip_prefix("./") {
                    Some(relative) => format!("/studio/{relative}"),
                    None => piece.to_string(),
                };
                let local = name.starts_with("/studio/") || name.starts_with("/client/");
                if local && (name.ends_with(".js") || name.ends_with(".css")) {
                    assert!(
                        find(&name).is_some(),
                        "{} loads {name}, which is not embedded",
                        page.path
                    );
                }
            }
        }
        assert_eq!(etags().len(), ASSETS.len());
        assert!(find(CLIENT_PATH).is_some(), "the client is embedded at {CLIENT_PATH}");
    }
}

//! The client side of `/healthz`: one plain-HTTP GET with a deadline, for the
//! `healthcheck` command a container's `HEALTHCHECK` runs (its image has no curl).

use std::net::{IpAddr, Ipv4Addr, Ipv6Addr, SocketAddr};
use std::time::Duration;

use axum::body::Bytes;
use axum::http::{StatusCode, Uri};
use http_body_util::Empty;
use hyper_util::client::legacy::Client;
use hyper_util::rt::TokioExecutor;

/// Why a server is not healthy, or the question could not be asked.
#[derive(Debug, thiserror::Error)]
pub enum HealthcheckError {
    /// The URL is not an `http://` URL (HTTPS needs TLS, which the probe does not carry).
    #[error("{url}: not an http:// URL: {reason}")]
    BadUrl {
        /// The URL given.
        url: String,
        /// What is wrong with it.
        reason: String,
    },
    /// No answer: refused, reset, not HTTP.
    #[error("{url}: no answer: {reason}")]
    Unreachable {
        /// The URL asked.
        url: String,
        /// The connection's error and its causes (e.g. "connection refused").
        reason: String,
    },
    /// No answer within the deadline.
    #[error("{url}: no answer within {seconds} s")]
    Timeout {
        /// The URL asked.
        url: String,
        /// The deadline, seconds.
        seconds: f64,
    },
    /// An answer other than `200`.
    #[error("{url}: answered {status}")]
    Status {
        /// The URL asked.
        url: String,
        /// The status it answered.
        status: StatusCode,
    },
}

/// The `/healthz` URL of a server listening on `listen` (`serve --listen`): a wildcard
/// address is reached on the loopback address of its family; a `host:port` is kept as is.
pub fn healthz_url(listen: &str) -> String {
    match listen.parse::<SocketAddr>() {
        Ok(addr) if addr.ip().is_unspecified() => {
            let loopback: IpAddr = match addr {
                SocketAddr::V4(_) => Ipv4Addr::LOCALHOST.into(),
                SocketAddr::V6(_) => Ipv6Addr::LOCALHOST.into(),
            };
            format!("http://{}/healthz", SocketAddr::new(loopback, addr.port()))
        }
        _ => format!("http://{listen}/healthz"),
    }
}

/// GETs `url` and succeeds when it answers `200 OK` within `timeout` (connecting included).
pub async fn check_health(url: &str, timeout: Duration) -> Result<(), HealthcheckError> {
    let uri: Uri =
        url.parse().map_err(|e: axum::http::uri::InvalidUri| bad_url(url, e.to_string()))?;
    if uri.scheme_str() != Some("http") {
        return Err(bad_url(url, "the scheme must be http".into()));
    }
    let client = Client::builder(TokioExecutor::new()).build_http::<Empty<Bytes>>();
    let answer = tokio::time::timeout(timeout, client.get(uri)).await.map_err(|_| {
        HealthcheckError::Timeout { url: url.to_string(), seconds: timeout.as_secs_f64() }
    })?;
    let response = answer
        .map_err(|e| HealthcheckError::Unreachable { url: url.to_string(), reason: causes(&e) })?;
    match response.status() {
        StatusCode::OK => Ok(()),
        status => Err(HealthcheckError::Status { url: url.to_string(), status }),
    }
}

/// An error and its sources, `: `-separated (hyper's own message is only "client error").
fn causes(error: &dyn std::error::Error) -> String {
    let mut text = error.to_string();
    let mut source = error.source();
    while let Some(cause) = source {
        text = format!("{text}: {cause}");
        source = cause.source();
    }
    text
}

fn bad_url(url: &str, reason: String) -> HealthcheckError {
    HealthcheckError::BadUrl { url: url.to_string(), reason }
}

#[cfg(test)]
mod tests {
    use super::healthz_url;

    #[test]
    fn wildcard_addresses_are_asked_on_loopback() {
        assert_eq!(healthz_url("0.0.0.0:8080"), "http://127.0.0.1:8080/healthz");
        assert_eq!(healthz_url("[::]:9000"), "http://[::1]:9000/healthz");
        assert_eq!(healthz_url("127.0.0.1:8080"), "http://127.0.0.1:8080/healthz");
        assert_eq!(healthz_url("localhost:8080"), "http://localhost:8080/healthz");
    }
}

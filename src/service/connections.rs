//! The accept loop (hyper's HTTP/1 server under the axum router), hardened against clients
//! that hold connections: a client has [`Limits::header_read_timeout`] to send each request's
//! headers (hyper's `header_read_timeout`, which also closes kept-alive connections left idle
//! that long), and at most [`Limits::max_connections`] connections are open, a number lowered
//! to fit the process's file-descriptor limit so `accept` never runs out of descriptors.
//! At the cap, the oldest connection that has not yet sent a whole request head is closed to
//! make room (a slowloris client's stalled connections go first; one that sends requests
//! keeps its place); when every connection is serving a request, the new one is answered 503
//! and closed. On shutdown, idle connections and those whose first request head is not whole
//! yet close at once; those serving a request finish it within [`SHUTDOWN_GRACE`], then are
//! dropped, their requests' work with them.

use std::collections::BTreeMap;
use std::future::Future;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;

use axum::Router;
use axum::body::Body;
use hyper::body::Incoming;
use hyper_util::rt::{TokioIo, TokioTimer};
use tokio::net::{TcpListener, TcpStream};
use tokio::sync::{Notify, OwnedSemaphorePermit, Semaphore, watch};
use tower::ServiceExt as _;

/// How long requests in flight get to finish once shutdown began; then their connections are
/// dropped. Renders, camera fits, long polls and event streams end at the signal by
/// themselves, so what this bounds is a request still arriving (an upload's body) or
/// uncancellable work (a large mesh parsed): kept short, so the server exits within a second
/// whatever its clients do (it was 5 s, and one slow upload held every shutdown that long).
pub const SHUTDOWN_GRACE: Duration = Duration::from_millis(500);

/// File descriptors kept for everything but client connections: the database's connections
/// (and their WAL files), stdio, training processes' pipes, `/proc` reads.
const RESERVED_FDS: usize = 64;

/// How long a new connection waits for the slot an evicted one frees.
const EVICTION_WAIT: Duration = Duration::from_millis(200);

/// The answer to a connection over the cap (written if the socket takes it at once).
const OVER_CAPACITY: &[u8] = b"HTTP/1.1 503 Service Unavailable\r\n\
content-type: application/problem+json\r\nconnection: close\r\ncontent-length: 102\r\n\r\n\
{\"type\":\"about:blank\",\"title\":\"Service Unavailable\",\"status\":503,\
\"detail\":\"too many open connections\"}";

/// The connection limits of [`serve_connections`].
#[derive(Debug, Clone, Copy)]
pub struct Limits {
    /// Connections open at once (already fitted to the descriptor limit: [`connection_cap`]).
    pub max_connections: usize,
    /// Time a client has to send a request's headers.
    pub header_read_timeout: Duration,
}

/// `configured` lowered so that the connections and 64 reserved descriptors fit in
/// `fd_limit` (the soft `RLIMIT_NOFILE`), keeping at least half of the limit for connections;
/// at least 1.
pub fn connection_cap(configured: usize, fd_limit: Option<u64>) -> usize {
    let Some(limit) = fd_limit else { return configured.max(1) };
    let limit = usize::try_from(limit).unwrap_or(usize::MAX);
    configured.min(limit.saturating_sub(RESERVED_FDS).max(limit / 2)).max(1)
}

/// The soft limit on open files, from `/proc/self/limits` (None: unlimited or unknown).
pub fn fd_limit() -> Option<u64> {
    let text = std::fs::read_to_string("/proc/self/limits").ok()?;
    let line = text.lines().find(|l| l.starts_with("Max open files"))?;
    line.split_whitespace().nth(3)?.parse().ok()
}

/// An open connection, as the eviction sees it.
struct Tracked {
    /// Set when the connection's first request head arrived.
    served: Arc<AtomicBool>,
    /// Closes the connection.
    evict: Arc<Notify>,
}

/// The open connections by age (ids increase).
#[derive(Default)]
struct Registry {
    next_id: AtomicU64,
    open: Mutex<BTreeMap<u64, Tracked>>,
}

impl Registry {
    fn open(&self) -> std::sync::MutexGuard<'_, BTreeMap<u64, Tracked>> {
        // Entries are inserted and removed whole: a poisoned map is still consistent.
        self.open.lock().unwrap_or_else(|p| p.into_inner())
    }

    fn add(&self, served: Arc<AtomicBool>, evict: Arc<Notify>) -> u64 {
        let id = self.next_id.fetch_add(1, Ordering::Relaxed);
        self.open().insert(id, Tracked { served, evict });
        id
    }

    /// Closes every connection that has not sent a whole request head (at shutdown: there
    /// is no request of theirs to finish).
    fn evict_unserved(&self) {
        let mut open = self.open();
        open.retain(|_, t| {
            let served = t.served.load(Ordering::SeqCst);
            if !served {
                t.evict.notify_one();
            }
            served
        });
    }

    /// Closes the oldest connection that has not sent a whole request head; false if none.
    fn evict_oldest_unserved(&self) -> bool {
        let mut open = self.open();
        let Some(id) = open.iter().find(|(_, t)| !t.served.load(Ordering::SeqCst)).map(|(k, _)| *k)
        else {
            return false;
        };
        if let Some(t) = open.remove(&id) {
            t.evict.notify_one();
        }
        true
    }
}

/// Removes a connection from the registry when its task ends, however it ends.
struct Unregister(Arc<Registry>, u64);

impl Drop for Unregister {
    fn drop(&mut self) {
        self.0.open().remove(&self.1);
    }
}

/// Serves `app` on `listener` until `shutdown` completes, then lets requests in flight finish
/// for up to [`SHUTDOWN_GRACE`] and drops the connections still open.
pub async fn serve_connections(
    listener: TcpListener,
    app: Router,
    limits: Limits,
    shutdown: impl Future<Output = ()>,
) {
    let slots = Arc::new(Semaphore::new(limits.max_connections));
    let registry = Arc::new(Registry::default());
    let (stop, stopped) = watch::channel(false);
    let mut builder = hyper::server::conn::http1::Builder::new();
    builder.timer(TokioTimer::new()).header_read_timeout(limits.header_read_timeout);
    let mut shutdown = std::pin::pin!(shutdown);
    // Every connection's task, so that those still open after the grace are dropped (their
    // requests' futures with them: a handler holding a database connection gives it back
    // before the store closes).
    let mut connections = tokio::task::JoinSet::new();
    loop {
        // Finished connections' tasks, reaped so the set holds only open ones.
        while connections.try_join_next().is_some() {}
        let stream = tokio::select! {
            biased;
            () = &mut shutdown => break,
            accepted = listener.accept() => match accepted {
                Ok((stream, _peer)) => stream,
                Err(e) => {
                    // Out of descriptors or a connection reset before it was taken: retry
                    // soon rather than spin.
                    tracing::warn!(error = %e, "accepting a connection failed");
                    tokio::time::sleep(Duration::from_millis(50)).await;
                    continue;
                }
            },
        };
        let Some(permit) = slot_for(&slots, &registry).await else {
            refuse(stream);
            continue;
        };
        connections.spawn(serve_one(
            stream,
            permit,
            app.clone(),
            builder.clone(),
            registry.clone(),
            stopped.clone(),
        ));
    }
    drop(listener);
    let _ = stop.send(true);
    // A connection whose first request head is not whole yet (a slow client mid-head) has
    // nothing to finish, and hyper's graceful shutdown would wait for that head until the
    // header-read timeout: it held every shutdown for the whole grace.
    registry.evict_unserved();
    let all = u32::try_from(limits.max_connections).unwrap_or(u32::MAX);
    if tokio::time::timeout(SHUTDOWN_GRACE, slots.acquire_many(all)).await.is_err() {
        tracing::warn!(
            connections = connections.len(),
            grace_ms = SHUTDOWN_GRACE.as_millis() as u64,
            "requests still running after the shutdown grace: dropping their connections"
        );
    }
    connections.shutdown().await;
}

/// A connection slot: a free one, or the one an evicted connection frees.
async fn slot_for(slots: &Arc<Semaphore>, registry: &Registry) -> Option<OwnedSemaphorePermit> {
    if let Ok(permit) = slots.clone().try_acquire_owned() {
        return Some(permit);
    }
    if !registry.evict_oldest_unserved() {
        return None;
    }
    tokio::time::timeout(EVICTION_WAIT, slots.clone().acquire_owned()).await.ok()?.ok()
}

/// Answers 503 if the socket takes it without waiting, and closes.
fn refuse(stream: TcpStream) {
    tracing::warn!("connection refused: every connection slot is serving a request");
    let _ = stream.try_write(OVER_CAPACITY);
}

async fn serve_one(
    stream: TcpStream,
    _permit: OwnedSemaphorePermit,
    app: Router,
    builder: hyper::server::conn::http1::Builder,
    registry: Arc<Registry>,
    mut stopped: watch::Receiver<bool>,
) {
    let served = Arc::new(AtomicBool::new(false));
    let evict = Arc::new(Notify::new());
    let id = registry.add(served.clone(), evict.clone());
    let _unregister = Unregister(registry, id);
    let service = hyper::service::service_fn(move |req: axum::http::Request<Incoming>| {
        served.store(true, Ordering::SeqCst);
        app.clone().oneshot(req.map(Body::new))
    });
    let mut conn = std::pin::pin!(builder.serve_connection(TokioIo::new(stream), service));
    tokio::select! {
        done = conn.as_mut() => {
            if let Err(e) = done {
                tracing::debug!(error = %e, "connection ended with an error");
            }
            return;
        }
        () = evict.notified() => {
            tracing::debug!("closed a connection that sent no request, to make room");
            return;
        }
        _ = stopped.wait_for(|s| *s) => {}
    }
    conn.as_mut().graceful_shutdown();
    tokio::select! {
        _ = conn.as_mut() => {}
        () = evict.notified() => {}
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_cap_fits_the_descriptor_limit() {
        assert_eq!(connection_cap(1024, None), 1024);
        assert_eq!(connection_cap(1024, Some(1_048_576)), 1024);
        assert_eq!(connection_cap(1024, Some(256)), 256 - RESERVED_FDS);
        assert_eq!(connection_cap(1024, Some(100)), 50);
        assert_eq!(connection_cap(0, Some(100)), 1);
    }

    #[test]
    fn the_over_capacity_answer_has_its_length() {
        let text = std::str::from_utf8(OVER_CAPACITY).unwrap();
        let (head, body) = text.split_once("\r\n\r\n").unwrap();
        assert!(head.contains(&format!("content-length: {}", body.len())), "{head}");
        let problem: serde_json::Value = serde_json::from_str(body).unwrap();
        assert_eq!(problem["status"], 503);
    }
}

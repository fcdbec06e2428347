//! A training job's live events (`GET /v1/training-jobs/{id}/events`) as Server-Sent Events.
//!
//! The stream follows the job by reading its row every [`POLL`], not through channels from
//! the worker: the database is the one place progress is written (at most 4 times a second,
//! `worker`), so a stream is right whichever server of several sharing the database trains
//! the job. It sends `progress` when any of [`TrainingProgressView`] changed (and once at the
//! start), then `end` with the whole job once it is terminal, and closes. It is bounded: after
//! `--max-event-stream-secs`, or when the server shuts down, it sends `timeout` and closes
//! (the client reconnects to follow on). Nothing outlives the client: the stream is polled
//! only while the connection takes its events, and dropped with the connection.
//!
//! The request timeout (`TimeoutLayer`) bounds the time to the response's head, which here
//! is the job's first read; the body it does not time, so a stream outlives
//! `--request-timeout-secs`, as it must. Compression is off for `text/event-stream` (it would
//! hold events back until a block fills: `routes::router`).

use std::convert::Infallible;
use std::sync::Arc;
use std::time::Duration;

use axum::response::sse::{Event, KeepAlive, Sse};
use futures_util::Stream;
use tokio::time::Instant;

use super::AppState;
use super::error::Problem;
use super::metrics::OpenGauge;
use super::resources::{JobId, TrainingJobView, TrainingProgressView};

/// How often the job's row is read: as often as workers write progress.
pub const POLL: Duration = Duration::from_millis(250);
/// A comment line this often keeps proxies and clients from closing an idle stream.
pub const KEEP_ALIVE: Duration = Duration::from_secs(15);

/// The event names a stream sends.
pub mod names {
    /// The job's progress changed (data: `TrainingProgress`).
    pub const PROGRESS: &str = "progress";
    /// The job is terminal (data: the whole `TrainingJob`); the stream closes.
    pub const END: &str = "end";
    /// The stream ended before the job did (its time bound, or the server stopping); the
    /// client reconnects to follow on.
    pub const TIMEOUT: &str = "timeout";
    /// The job no longer exists (deleted just after it ended; data: a problem document).
    pub const ERROR: &str = "error";
}

/// The event stream of the job `first` (already read, so an unknown job was a 404 before any
/// stream began).
pub fn job_events(
    state: Arc<AppState>,
    first: TrainingJobView,
) -> Sse<impl Stream<Item = Result<Event, Infallible>>> {
    let deadline = Instant::now() + state.config.max_event_stream;
    let follow = Follow {
        id: first.id.clone(),
        _open: state.metrics.event_stream_opened(),
        state,
        deadline,
        first: Some(first),
        last_progress: None,
        end: None,
        done: false,
        seq: 0,
    };
    let stream = futures_util::stream::unfold(follow, |mut follow| async move {
        let event = follow.next_event().await?;
        Some((Ok(event), follow))
    });
    Sse::new(stream).keep_alive(KeepAlive::new().interval(KEEP_ALIVE))
}

/// A stream's state between two events.
struct Follow {
    state: Arc<AppState>,
    id: JobId,
    /// When the stream gives up (`timeout`).
    deadline: Instant,
    /// The job as the handler read it: the first `progress`, without a poll.
    first: Option<TrainingJobView>,
    /// The last `progress` data sent, to send only changes.
    last_progress: Option<String>,
    /// The terminal job, to send as `end` right after its last `progress`.
    end: Option<TrainingJobView>,
    /// Nothing more to send.
    done: bool,
    /// The last event's id.
    seq: u64,
    /// Counts this stream in `/metrics` until it is dropped.
    _open: OpenGauge,
}

impl Follow {
    /// The next event, waiting for it; None once the stream is over.
    async fn next_event(&mut self) -> Option<Event> {
        loop {
            if self.done {
                return None;
            }
            if let Some(job) = self.end.take() {
                self.done = true;
                return Some(self.event(names::END, json_line(&job)));
            }
            let job = match self.first.take() {
                Some(job) => job,
                None => match self.poll().await {
                    Polled::Job(job) => *job,
                    Polled::Again => continue,
                    Polled::Over(event) => {
                        self.done = true;
                        return Some(event);
                    }
                },
            };
            let progress = json_line(&TrainingProgressView::from(&job));
            if job.status.has_ended() {
                self.end = Some(job);
            }
            if self.last_progress.as_ref() != Some(&progress) {
                self.last_progress = Some(progress.clone());
                return Some(self.event(names::PROGRESS, progress));
            }
        }
    }

    /// Waits one [`POLL`] (less near the deadline) and reads the job.
    async fn poll(&mut self) -> Polled {
        let now = Instant::now();
        if now >= self.deadline || self.state.is_shutting_down() {
            let why = if now >= self.deadline {
                format!(
                    "the stream's time bound ({} s) passed; reconnect to follow the job on",
                    self.state.config.max_event_stream.as_secs()
                )
            } else {
                "the server is shutting down; reconnect to follow the job on".to_string()
            };
            let detail = serde_json::json!({ "detail": why }).to_string();
            return Polled::Over(self.event(names::TIMEOUT, detail));
        }
        tokio::time::sleep(POLL.min(self.deadline - now)).await;
        match self.state.store.get_job(&self.id).await {
            Ok(Some(job)) => Polled::Job(Box::new(job)),
            Ok(None) => {
                let problem = Problem {
                    kind: "about:blank",
                    title: "Not Found",
                    status: 404,
                    detail: format!("training job `{}` does not exist any more", self.id),
                };
                Polled::Over(self.event(names::ERROR, json_line(&problem)))
            }
            Err(e) => {
                // A busy or briefly unavailable database: the next poll tries again, and the
                // deadline bounds how long.
                tracing::warn!(job = %self.id, error = %e, "event stream: cannot read the job");
                Polled::Again
            }
        }
    }

    /// An event named `name` with the next id.
    fn event(&mut self, name: &str, data: String) -> Event {
        self.seq += 1;
        Event::default().event(name).id(self.seq.to_string()).data(data)
    }
}

/// What one poll found.
enum Polled {
    /// The job as it is now.
    Job(Box<TrainingJobView>),
    /// Nothing this time (the database did not answer).
    Again,
    /// The stream's last event.
    Over(Event),
}

/// One line of JSON (an event's `data` must not hold a line break).
fn json_line<T: serde::Serialize>(value: &T) -> String {
    serde_json::to_string(value).unwrap_or_else(|_| "null".into())
}

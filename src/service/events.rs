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

use std::collections::HashMap;
use std::convert::Infallible;
use std::sync::{Arc, Mutex};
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

/// Streams one job may have open at once (a page and a few tabs or scripts following it).
pub const MAX_STREAMS_PER_JOB: usize = 8;

/// When a refused stream may be opened again, seconds.
pub const STREAMS_FULL_RETRY_AFTER_SECS: u64 = 5;

/// The event streams open, bounded in total and per job. Every stream holds a connection for
/// as long as it lasts, so the total stays at half the connection cap: the other half is
/// left to `/healthz` and ordinary requests, whoever holds streams.
pub struct StreamSlots {
    max_total: usize,
    open: Mutex<HashMap<JobId, usize>>,
}

/// A stream's place in [`StreamSlots`], given back when the stream is dropped.
pub struct StreamSlot {
    state: Arc<AppState>,
    job: JobId,
}

/// Why a stream could not open: what is full.
#[derive(Debug, PartialEq)]
pub enum StreamsFull {
    /// The job has [`MAX_STREAMS_PER_JOB`] already.
    Job,
    /// The server has its total already (the number).
    Server(usize),
}

impl StreamSlots {
    /// Slots for at most `max_total` streams (at least 1).
    pub fn new(max_total: usize) -> Self {
        Self { max_total: max_total.max(1), open: Mutex::new(HashMap::new()) }
    }

    /// The total for a connection cap of `max_connections`: half of it.
    pub fn for_connections(max_connections: usize) -> Self {
        Self::new(max_connections / 2)
    }

    fn open(&self) -> std::sync::MutexGuard<'_, HashMap<JobId, usize>> {
        // Counts change by one under the lock: a poisoned map is still consistent.
        self.open.lock().unwrap_or_else(|p| p.into_inner())
    }

    /// Takes a slot for a stream of `job`, if both the job and the server have one free.
    fn take(&self, job: &JobId) -> Result<(), StreamsFull> {
        let mut open = self.open();
        if open.values().sum::<usize>() >= self.max_total {
            return Err(StreamsFull::Server(self.max_total));
        }
        let count = open.entry(job.clone()).or_insert(0);
        if *count >= MAX_STREAMS_PER_JOB {
            return Err(StreamsFull::Job);
        }
        *count += 1;
        Ok(())
    }

    fn give_back(&self, job: &JobId) {
        let mut open = self.open();
        if let Some(count) = open.get_mut(job) {
            *count = count.saturating_sub(1);
            if *count == 0 {
                open.remove(job);
            }
        }
    }
}

impl StreamSlot {
    /// A slot for a stream of `job` from the server's [`StreamSlots`].
    pub fn take(state: &Arc<AppState>, job: &JobId) -> Result<StreamSlot, StreamsFull> {
        state.event_streams.take(job)?;
        Ok(StreamSlot { state: state.clone(), job: job.clone() })
    }
}

impl Drop for StreamSlot {
    fn drop(&mut self) {
        self.state.event_streams.give_back(&self.job);
    }
}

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
/// stream began), holding `slot` until it is dropped.
pub fn job_events(
    state: Arc<AppState>,
    first: TrainingJobView,
    slot: StreamSlot,
) -> Sse<impl Stream<Item = Result<Event, Infallible>>> {
    let deadline = Instant::now() + state.config.max_event_stream;
    let follow = Follow {
        _slot: slot,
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
    /// Its place among the open streams.
    _slot: StreamSlot,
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn streams_are_bounded_per_job_and_in_total() {
        let slots = StreamSlots::for_connections(20);
        let (a, b) = (JobId::new_random(), JobId::new_random());
        for _ in 0..MAX_STREAMS_PER_JOB {
            assert_eq!(slots.take(&a), Ok(()));
        }
        assert_eq!(slots.take(&a), Err(StreamsFull::Job));
        assert_eq!(slots.take(&b), Ok(()), "another job still has room");
        slots.give_back(&a);
        assert_eq!(slots.take(&a), Ok(()), "a closed stream frees its place");
        // 9 of 10 taken: one more, then the server is full whichever the job.
        let c = JobId::new_random();
        assert_eq!(slots.take(&c), Ok(()));
        assert_eq!(slots.take(&c), Err(StreamsFull::Server(10)));
        assert_eq!(StreamSlots::for_connections(1).max_total, 1);
    }
}

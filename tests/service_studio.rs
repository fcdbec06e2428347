//! The routes the web studio (issue 14) needs, for every client: a training job's live events
//! (Server-Sent Events), the analytic contours of a stored mesh, PNG renders, turntables and
//! model names — each against the real server over HTTP, failures included.

mod service_common;

use std::io::{BufRead, BufReader};
use std::time::{Duration, Instant};

use serde_json::Value;
use service_common::*;

/// One Server-Sent Event: its name, id and data.
#[derive(Debug, Clone)]
struct Sse {
    event: String,
    id: Option<u64>,
    data: String,
}

/// Reads a `text/event-stream` body event by event (comment lines skipped).
struct SseReader {
    lines: std::io::Lines<BufReader<reqwest::blocking::Response>>,
}

impl SseReader {
    fn new(response: reqwest::blocking::Response) -> Self {
        SseReader { lines: BufReader::new(response).lines() }
    }

    /// The next event; None at the end of the stream.
    fn next_event(&mut self) -> Option<Sse> {
        let (mut event, mut id, mut data) = (String::new(), None, Vec::new());
        loop {
            let line = match self.lines.next() {
                Some(Ok(line)) => line,
                _ => return None,
            };
            if line.is_empty() {
                if event.is_empty() && data.is_empty() {
                    continue; // a keep-alive comment's end
                }
                return Some(Sse { event, id, data: data.join("\n") });
            }
            if line.starts_with(':') {
                continue;
            }
            let (field, value) = line.split_once(':').unwrap_or((&line, ""));
            let value = value.strip_prefix(' ').unwrap_or(value);
            match field {
                "event" => event = value.to_string(),
                "id" => id = value.parse().ok(),
                "data" => data.push(value.to_string()),
                _ => {}
            }
        }
    }
}

/// Opens a job's event stream; asserts the response is one.
fn open_events(server: &Server, job_id: &str) -> SseReader {
    let response = client().get(server.url(&format!("/v1/training-jobs/{job_id}/events"))).send();
    let response = response.unwrap();
    assert_eq!(response.status(), 200);
    assert_eq!(response.headers()["content-type"], "text/event-stream");
    SseReader::new(response)
}

fn data_json(event: &Sse) -> Value {
    serde_json::from_str(&event.data)
        .unwrap_or_else(|e| panic!("{} event's data is not JSON ({e}): {}", event.event, event.data))
}

/// A job that runs a few seconds on spot (longer than the 2 s request timeout below).
const SECONDS_CONFIG: &str =
    r#"{"initial": {"iterations": 500}, "augmentation": {"enabled": false}}"#;

/// The stream of a real job, read to its end under a request timeout shorter than the
/// training: progress monotone, loss terms numbers, ids increasing, then `end` with the job.
#[test]
fn a_jobs_event_stream_follows_it_to_its_end() {
    let dir = temp_dir("studio-events");
    let server = Server::start(
        dir.path(),
        &["--request-timeout-secs", "2", "--header-read-timeout-secs", "1"],
    );
    let job = json(post_job(&server, &spot_inputs(), None, SECONDS_CONFIG));
    let job_id = job["id"].as_str().unwrap().to_string();
    let started = Instant::now();
    let mut stream = open_events(&server, &job_id);
    let mut progress = Vec::new();
    let mut last_id = 0;
    let end = loop {
        let event = stream.next_event().expect("the stream goes on until `end`");
        let id = event.id.expect("every event has an id");
        assert!(id > last_id, "ids increase: {id} after {last_id}");
        last_id = id;
        match event.event.as_str() {
            "progress" => progress.push(data_json(&event)),
            "end" => break data_json(&event),
            other => panic!("unexpected event `{other}`: {}", event.data),
        }
    };
    let lasted = started.elapsed();
    assert!(stream.next_event().is_none(), "the stream closes after `end`");
    assert!(
        lasted > Duration::from_secs(2),
        "the stream outlived the 2 s request timeout ({lasted:?})"
    );
    assert_eq!(end["status"], "succeeded", "{end}");
    assert_eq!(end["id"], job_id.as_str());
    assert!(end["model_id"].is_string(), "`end` is the whole job: {end}");

    assert!(progress.len() >= 3, "several progress events: {progress:?}");
    let first = &progress[0];
    assert!(first["status"] == "queued" || first["status"] == "running", "the job as it was: {first}");
    let mut fraction = 0.0;
    for p in &progress {
        let f = p["progress"].as_f64().unwrap();
        assert!((fraction..=1.0).contains(&f), "progress is monotone: {f} after {fraction}");
        fraction = f;
    }
    for pair in progress.windows(2) {
        assert_ne!(pair[0], pair[1], "only changes are sent");
    }
    let training: Vec<&Value> = progress.iter().filter(|p| p["status"] == "running").collect();
    assert!(training.len() >= 2, "progress while it trains: {progress:?}");
    for p in training.iter().filter(|p| p["iteration"].is_u64()) {
        let (i, n) = (p["iteration"].as_u64().unwrap(), p["iterations"].as_u64().unwrap());
        assert!(i >= 1 && i <= n && n == 500, "{p}");
        assert!(p["loss"].as_f64().is_some_and(f64::is_finite), "{p}");
        for term in ["data", "shape", "slope", "smoothness", "depth"] {
            let value = p["loss_terms"][term].as_f64();
            assert!(value.is_some_and(|v| v.is_finite() && v >= 0.0), "loss term {term}: {p}");
        }
    }
    assert!(
        training.iter().filter(|p| p["iteration"].is_u64()).count() >= 2,
        "iterations reported: {progress:?}"
    );
    assert_eq!(progress.last().unwrap()["status"], "succeeded", "the last progress is the end's");

    // The job's view carries the same detail; an ended job's stream is one progress and its
    // end, at once.
    let got = get_json(&server, &format!("/v1/training-jobs/{job_id}"));
    assert!(got["loss_terms"]["data"].is_f64() && got["iterations"] == 500, "{got}");
    let started = Instant::now();
    let response = client()
        .get(server.url(&format!("/v1/training-jobs/{job_id}/events")))
        .header("accept-encoding", "gzip, br")
        .send()
        .unwrap();
    assert!(response.headers().get("content-encoding").is_none(), "events are never compressed");
    let mut again = SseReader::new(response);
    let names: Vec<String> = std::iter::from_fn(|| again.next_event()).map(|e| e.event).collect();
    assert_eq!(names, ["progress", "end"]);
    assert!(started.elapsed() < Duration::from_secs(2), "{:?}", started.elapsed());

    for bad in ["00000000-0000-4000-8000-000000000000", "not-a-job", "..%2F..%2Fetc"] {
        let response =
            client().get(server.url(&format!("/v1/training-jobs/{bad}/events"))).send().unwrap();
        assert_problem(response, 404, bad);
    }
    server.assert_healthy("event streams");
}

/// `/metrics`' count of open event streams.
fn open_streams(server: &Server) -> i64 {
    let metrics = client().get(server.url("/metrics")).send().unwrap().text().unwrap();
    metrics
        .lines()
        .find_map(|l| l.strip_prefix("hp_event_streams_open "))
        .and_then(|v| v.parse().ok())
        .unwrap_or_else(|| panic!("no hp_event_streams_open in {metrics}"))
}

/// A stream is bounded (`timeout` after `--max-event-stream-secs`) and ends when its client
/// goes away; the token applies to it like any `/v1` route.
#[test]
fn event_streams_are_bounded_and_end_with_their_client() {
    let dir = temp_dir("studio-event-bounds");
    let server = Server::start(dir.path(), &["--max-event-stream-secs", "2"]);
    let job = json(post_job(&server, &spot_inputs(), None, LONG_CONFIG));
    let job_id = job["id"].as_str().unwrap().to_string();

    let started = Instant::now();
    let mut stream = open_events(&server, &job_id);
    let last = std::iter::from_fn(|| stream.next_event()).last().expect("events");
    let lasted = started.elapsed();
    assert_eq!(last.event, "timeout", "{last:?}");
    assert!(data_json(&last)["detail"].as_str().is_some_and(|d| d.contains("reconnect")));
    assert!(
        lasted >= Duration::from_millis(1900) && lasted < Duration::from_secs(6),
        "closed at its bound: {lasted:?}"
    );

    let mut stream = open_events(&server, &job_id);
    assert_eq!(stream.next_event().unwrap().event, "progress");
    assert_eq!(open_streams(&server), 1, "the stream is counted while open");
    drop(stream);
    let dropped = Instant::now();
    while open_streams(&server) != 0 {
        assert!(
            dropped.elapsed() < Duration::from_secs(5),
            "the stream of a client that went away ended"
        );
        std::thread::sleep(Duration::from_millis(100));
    }
    let _ = client().delete(server.url(&format!("/v1/training-jobs/{job_id}"))).send();
    server.assert_healthy("bounded event streams");
    drop(server);

    let dir = temp_dir("studio-event-auth");
    let server = Server::start(dir.path(), &["--api-token", "s3cret"]);
    let url = server.url("/v1/training-jobs/00000000-0000-4000-8000-000000000000/events");
    assert_problem(client().get(&url).send().unwrap(), 401, "no token");
    let with_token = client().get(&url).bearer_auth("s3cret").send().unwrap();
    assert_problem(with_token, 404, "with the token, an unknown job");
}

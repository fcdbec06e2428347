//! The service's runtime around the API: `/metrics` carries the process's own metrics and
//! the build; logs are plain text off a terminal (JSON when asked); `healthcheck` answers
//! 0 / 1 / 2; `serve --help` shows every default, and the book's configuration table (docs/configuration.md)
//! agrees with it.

use std::collections::HashMap;
use std::net::TcpListener;
use std::process::{Command, Output};
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use crate::common::*;
use human_perspective::service::ServiceConfig;

const BINARY: &str = env!("CARGO_BIN_EXE_human-perspective");

/// The unlabelled samples of a Prometheus text exposition, by name.
fn samples(text: &str) -> HashMap<String, f64> {
    text.lines()
        .filter(|l| !l.starts_with('#'))
        .filter_map(|l| l.split_once(' '))
        .filter_map(|(name, value)| Some((name.to_string(), value.trim().parse().ok()?)))
        .collect()
}

fn unix_now() -> f64 {
    SystemTime::now().duration_since(UNIX_EPOCH).unwrap().as_secs_f64()
}

#[test]
fn metrics_carry_the_process_and_the_build() {
    let before = unix_now();
    let dir = temp_dir("runtime-metrics");
    let server = Server::start(dir.path(), &[]);
    let http = client();
    assert_eq!(http.get(server.url("/healthz")).send().unwrap().status(), 200);
    let text = http.get(server.url("/metrics")).send().unwrap().text().unwrap();
    let after = unix_now();
    let values = samples(&text);
    let value =
        |name: &str| *values.get(name).unwrap_or_else(|| panic!("no sample `{name}` in:\n{text}"));

    // Prometheus' process conventions: names, types, plausible values.
    for (name, kind) in [
        ("process_cpu_seconds_total", "counter"),
        ("process_resident_memory_bytes", "gauge"),
        ("process_virtual_memory_bytes", "gauge"),
        ("process_open_fds", "gauge"),
        ("process_max_fds", "gauge"),
        ("process_start_time_seconds", "gauge"),
    ] {
        assert!(text.contains(&format!("# TYPE {name} {kind}\n")), "{name} is a {kind}:\n{text}");
    }
    let rss = value("process_resident_memory_bytes");
    assert!(rss > 0.0, "resident memory {rss}");
    assert!(value("process_virtual_memory_bytes") >= rss, "virtual memory holds the resident");
    let (open, max) = (value("process_open_fds"), value("process_max_fds"));
    assert!(open >= 3.0 && open <= max, "open fds {open}, max {max}");
    assert!(value("process_cpu_seconds_total") >= 0.0);
    // Whole seconds: the process started after `before` (truncated) and before the scrape.
    let started = value("process_start_time_seconds");
    assert!(
        started >= before.floor() - 1.0 && started <= after,
        "started at {started}, test ran {before}..{after}"
    );

    let build = text
        .lines()
        .find(|l| l.starts_with("human_perspective_build_info{"))
        .unwrap_or_else(|| panic!("no build info in:\n{text}"));
    assert!(
        build.contains(&format!("version=\"{}\"", env!("CARGO_PKG_VERSION")))
            && build.ends_with("} 1"),
        "{build}"
    );

    // The service's own metrics keep their names.
    for name in ["hp_queue_depth", "hp_training_seconds_total", "hp_cached_models"] {
        value(name);
    }
    assert!(text.contains("hp_jobs{status=\"queued\"} 0"), "{text}");
    assert!(
        text.contains("hp_http_requests_total{method=\"GET\",route=\"/healthz\",status=\"200\"} 1"),
        "{text}"
    );
}

#[test]
fn logs_are_plain_text_off_a_terminal_and_json_when_asked() {
    // Server::start sends stderr to a file: not a terminal.
    let dir = temp_dir("runtime-logs-text");
    let server = Server::start(dir.path(), &[]);
    assert_eq!(client().get(server.url("/healthz")).send().unwrap().status(), 200);
    let log = server.log();
    assert!(log.contains("listening") && log.contains("/healthz"), "{log}");
    assert!(!log.contains('\u{1b}'), "no ANSI escape codes in a log file:\n{log:?}");

    let dir = temp_dir("runtime-logs-json");
    let server = Server::start(dir.path(), &["--log-format", "json"]);
    assert_eq!(client().get(server.url("/healthz")).send().unwrap().status(), 200);
    let log = server.log();
    let events: Vec<serde_json::Value> = log
        .lines()
        .map(|l| serde_json::from_str(l).unwrap_or_else(|e| panic!("not JSON ({e}): {l}")))
        .collect();
    assert!(events.iter().any(|e| e["fields"]["message"] == "listening"), "{log}");
}

/// The line `serve` prints once it listens names the studio's URL, and the page is there;
/// an API replica names it too, a worker replica (which serves no page) does not.
#[test]
fn the_start_line_names_the_studio_and_the_page_answers_there() {
    let dir = temp_dir("runtime-start-line");
    for role in ["all", "api"] {
        let server = Server::start(&dir.path().join(role), &["--role", role]);
        let line = &server.start_line;
        let url = line
            .split("the studio at ")
            .nth(1)
            .and_then(|rest| rest.split_whitespace().next())
            .unwrap_or_else(|| panic!("no studio URL in `{line}`"));
        assert_eq!(url, format!("{}/", server.base), "{line}");
        let page = client().get(url).send().unwrap();
        assert_eq!(page.status(), 200, "{url}");
        assert!(page.text().unwrap().contains("<html"), "the studio's page at {url}");
    }
    let worker = Server::start(&dir.path().join("worker"), &["--role", "worker"]);
    assert!(!worker.start_line.contains("studio"), "{}", worker.start_line);
}

fn healthcheck(args: &[&str]) -> (Output, Duration) {
    healthcheck_listening_on(None, args)
}

/// `healthcheck ARGS` with `HP_LISTEN` set to `listen` (or unset).
fn healthcheck_listening_on(listen: Option<&str>, args: &[&str]) -> (Output, Duration) {
    let mut command = Command::new(BINARY);
    command.arg("healthcheck").args(args).env_remove("HP_LISTEN");
    if let Some(listen) = listen {
        command.env("HP_LISTEN", listen);
    }
    let started = Instant::now();
    let output = command.output().unwrap();
    (output, started.elapsed())
}

#[test]
fn healthcheck_exits_0_when_healthy_1_when_not_2_on_bad_input() {
    let dir = temp_dir("runtime-healthcheck");
    let server = Server::start(dir.path(), &[]);
    let healthz = server.url("/healthz");
    let (ok, _) = healthcheck(&["--url", &healthz]);
    assert_eq!(ok.status.code(), Some(0), "{ok:?}");
    // Without --url it asks /healthz where serve listens (HP_LISTEN, as in the container),
    // a wildcard address on loopback.
    let port = server.base.rsplit(':').next().unwrap();
    for listen in [format!("127.0.0.1:{port}"), format!("0.0.0.0:{port}")] {
        let (ok, _) = healthcheck_listening_on(Some(&listen), &[]);
        assert_eq!(ok.status.code(), Some(0), "HP_LISTEN={listen}: {ok:?}");
    }

    let (not_found, _) = healthcheck(&["--url", &server.url("/no-such-route")]);
    assert_eq!(not_found.status.code(), Some(1), "a 404 is not healthy: {not_found:?}");
    assert!(String::from_utf8_lossy(&not_found.stderr).contains("404"), "{not_found:?}");

    server.kill();
    let (down, _) = healthcheck(&["--url", &healthz]);
    assert_eq!(down.status.code(), Some(1), "{down:?}");
    assert!(String::from_utf8_lossy(&down.stderr).contains("refused"), "{down:?}");

    // A server that accepts the connection and never answers: the deadline holds.
    let silent = TcpListener::bind("127.0.0.1:0").unwrap();
    let url = format!("http://{}/healthz", silent.local_addr().unwrap());
    let (hung, took) = healthcheck(&["--url", &url, "--timeout-secs", "0.5"]);
    assert_eq!(hung.status.code(), Some(1), "{hung:?}");
    assert!(took < Duration::from_secs(10), "gave up after {took:?}");
    assert!(String::from_utf8_lossy(&hung.stderr).contains("within 0.5 s"), "{hung:?}");

    for bad in [["--url", "https://127.0.0.1/healthz"], ["--timeout-secs", "0"]] {
        let (refused, _) = healthcheck(&bad);
        assert_eq!(refused.status.code(), Some(2), "{bad:?}: {refused:?}");
    }
}

/// `serve --help`'s `[default: …]` of each flag (`None`: it shows none).
fn help_defaults() -> HashMap<String, Option<String>> {
    let help = Command::new(BINARY).args(["serve", "--help"]).output().unwrap();
    let help = String::from_utf8(help.stdout).unwrap();
    let mut defaults = HashMap::new();
    let mut flag: Option<String> = None;
    for line in help.lines().map(str::trim) {
        if let Some(rest) = line.strip_prefix("--") {
            let name = rest.split([' ', ',']).next().unwrap();
            flag = Some(format!("--{name}"));
            defaults.insert(format!("--{name}"), None);
        } else if let (Some(f), Some(value)) = (&flag, line.strip_prefix("[default: ")) {
            let value = value.trim_end_matches(']').trim_matches('"');
            defaults.insert(f.clone(), Some(value.to_string()).filter(|v| !v.is_empty()));
        }
    }
    defaults
}

#[test]
fn serve_help_shows_the_configs_defaults() {
    let help = help_defaults();
    let config = ServiceConfig::default();
    let shown =
        |flag: &str| help[flag].clone().unwrap_or_else(|| panic!("{flag} shows no default"));
    for (flag, value) in [
        ("--listen", config.listen.clone()),
        ("--data-dir", config.data_dir.display().to_string()),
        ("--workers", config.workers.to_string()),
        ("--torch-threads", config.torch_threads.to_string()),
        ("--max-body-bytes", config.max_body_bytes.to_string()),
        ("--max-mesh-bytes", config.max_mesh_bytes.to_string()),
        ("--max-mesh-faces", config.max_mesh_faces.to_string()),
        ("--max-sketch-bytes", config.max_sketch_bytes.to_string()),
        ("--request-timeout-secs", config.request_timeout.as_secs().to_string()),
        ("--render-concurrency", config.render_concurrency.to_string()),
        ("--model-cache", config.model_cache.to_string()),
        ("--mesh-cache", config.mesh_cache.to_string()),
        ("--output-cache-bytes", config.output_cache_bytes.to_string()),
        ("--max-attempts", config.max_attempts.to_string()),
    ] {
        assert_eq!(shown(flag), value, "{flag}");
    }
    for flag in ["--database", "--api-token", "--cors-origins"] {
        assert_eq!(help[flag], None, "{flag} is unset by default");
    }
}

/// A default in the book as `serve --help` prints it: `64 MiB` → bytes, `1 000 000` → digits,
/// `none` → nothing.
fn book_value(cell: &str) -> Option<String> {
    let cell = cell.trim().trim_matches('`');
    if cell == "none" {
        return None;
    }
    if let Some(mib) = cell.strip_suffix(" MiB") {
        return Some((mib.parse::<u64>().unwrap() * 1024 * 1024).to_string());
    }
    let digits = cell.replace(' ', "");
    Some(if digits.chars().all(|c| c.is_ascii_digit()) { digits } else { cell.to_string() })
}

#[test]
fn the_books_configuration_table_matches_serve_help() {
    let table =
        std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/docs/configuration.md"))
            .unwrap();
    let help = help_defaults();
    let help_text = Command::new(BINARY).args(["serve", "--help"]).output().unwrap().stdout;
    let help_text = String::from_utf8(help_text).unwrap();
    let mut rows = 0;
    for line in table.lines().skip_while(|l| !l.starts_with("| `--")) {
        if !line.starts_with('|') {
            break;
        }
        let cells: Vec<&str> = line.trim_matches('|').split('|').map(str::trim).collect();
        let [flags, envs, values, _meaning] = cells[..] else { panic!("a 4-column row: {line}") };
        let flags: Vec<&str> = flags.split(", ").map(|f| f.split(' ').next().unwrap()).collect();
        let envs: Vec<&str> = envs.split(", ").collect();
        let values: Vec<&str> =
            if flags.len() > 1 { values.split(", ").collect() } else { vec![values] };
        assert_eq!((flags.len(), envs.len()), (values.len(), values.len()), "{line}");
        for ((flag, env), value) in flags.iter().zip(&envs).zip(&values) {
            let flag = flag.trim_matches('`');
            let env = env.trim_matches('`');
            assert!(help.contains_key(flag), "the book's {flag} is a serve flag");
            assert!(help_text.contains(&format!("[env: {env}")), "{flag} reads {env}");
            let expected = book_value(value);
            if expected.as_deref().is_some_and(|v| v.contains('<')) {
                // A derived default (`sqlite://<data-dir>/hp.db`): the flag's help says it.
                assert!(help_text.contains(expected.as_deref().unwrap()), "{flag}: {value}");
            } else {
                assert_eq!(help[flag], expected, "the book's default of {flag}");
            }
            rows += 1;
        }
    }
    // `help_defaults` reads the `--flag` lines: every one but the global --quiet is a row.
    assert_eq!(rows, help.len() - 1, "every serve flag is in the table");
}

#[test]
fn serve_refuses_a_bad_database_or_lease_naming_it() {
    let dir = temp_dir("bad-serve-flags");
    let serve = |args: &[&str]| {
        let out = Command::new(BINARY)
            .args(["serve", "--listen", "127.0.0.1:0", "--data-dir"])
            .arg(dir.path())
            .args(args)
            .output()
            .unwrap();
        (out.status.code(), String::from_utf8_lossy(&out.stderr).to_string())
    };
    let (code, err) = serve(&["--database", "mysql://db/hp"]);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("unsupported database URL scheme `mysql`"), "{err}");
    let (code, err) = serve(&["--job-lease-secs", "1"]);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("--job-lease-secs 1: must be at least 2"), "{err}");
    // Nothing listens on port 1: after waiting for it, the server says which database, its
    // password hidden.
    let started = Instant::now();
    let (code, err) =
        serve(&["--database", "postgres://hp:s3cret@127.0.0.1:1/hp", "--database-wait-secs", "2"]);
    assert!(started.elapsed() >= Duration::from_secs(2), "it waited for the database");
    assert_eq!(code, Some(1), "{err}");
    assert!(err.contains("postgres://hp:***@127.0.0.1:1/hp"), "{err}");
    assert!(!err.contains("s3cret"), "the password leaked: {err}");
}

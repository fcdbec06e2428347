//! Helpers for the service tests: start the real server binary on a free loopback port,
//! talk HTTP to it, make training inputs from the real spot mesh and a synthetic sketch.
#![allow(dead_code)]

pub mod postgres;

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use glam::DVec3;
use human_perspective::geometry::contours::extract_default_contours;
use human_perspective::geometry::surface::{Surface, SurfaceParams};
use human_perspective::io::camera::{Camera, ImageSize};
use human_perspective::io::mesh::{MeshLimits, parse_obj};
use human_perspective::render::drawing::stroke_width_for;
use human_perspective::synth::{DeviationField, SynthParams, synthesize};
use reqwest::blocking::{Client, Response, multipart};
use serde_json::Value;

/// Training that finishes in a couple of seconds.
pub const QUICK_CONFIG: &str =
    r#"{"initial": {"iterations": 40}, "augmentation": {"enabled": false}}"#;
/// Training that runs long enough to be interrupted (several seconds on spot, since issue 16).
pub const LONG_CONFIG: &str =
    r#"{"initial": {"iterations": 3000}, "augmentation": {"enabled": false}}"#;

pub struct Server {
    pub child: Child,
    pub base: String,
    pub data_dir: PathBuf,
    /// The line it printed on stdout once it listened.
    pub start_line: String,
}

impl Server {
    /// Starts `human-perspective serve` on 127.0.0.1:0 with `data_dir`; waits until it
    /// prints the address it listens on.
    pub fn start(data_dir: &Path, extra: &[&str]) -> Server {
        Server::start_limited(data_dir, extra, None)
    }

    /// [`Server::start`] with the soft limit on open files lowered to `open_files` (the shell's
    /// `ulimit -n`, then `exec`: the child is the server itself).
    pub fn start_limited(data_dir: &Path, extra: &[&str], open_files: Option<u64>) -> Server {
        let shell = open_files.map(|n| format!("ulimit -n {n} &&"));
        Server::start_in(data_dir, extra, &[], shell.as_deref())
    }

    /// [`Server::start`] with its data directory a `size_mib` tmpfs of its own: the server
    /// runs in a private mount namespace (`unshare -m`, as root; `unshare -rm` otherwise),
    /// where the tmpfs is mounted over `data_dir`; the test reaches the files in it through
    /// `/proc/PID/root` ([`Server::own_path`]). The log stays beside, outside the tmpfs.
    pub fn start_on_small_disk(data_dir: &Path, extra: &[&str], size_mib: u32) -> Server {
        let unshare: &[&str] = if is_root() { &["unshare", "-m"] } else { &["unshare", "-rm"] };
        let probe = Command::new(unshare[0]).args(&unshare[1..]).arg("true").status();
        assert!(
            probe.is_ok_and(|s| s.success()),
            "the full-disk test mounts a small tmpfs in a private mount namespace: it needs \
             `unshare` (util-linux) and root or unprivileged user namespaces"
        );
        std::fs::create_dir_all(data_dir).unwrap();
        let dir = data_dir.display().to_string().replace('\'', "");
        let mount = format!("mount -t tmpfs -o size={size_mib}m hp-small-disk '{dir}' &&");
        Server::start_in(data_dir, extra, unshare, Some(&mount))
    }

    /// `path` (absolute) as the server sees it, in its own mount namespace.
    pub fn own_path(&self, path: &Path) -> PathBuf {
        let inside = path.strip_prefix("/").unwrap_or(path);
        PathBuf::from(format!("/proc/{}/root", self.child.id())).join(inside)
    }

    /// Starts the server through `wrapper` (a program and its arguments, which then run the
    /// rest) and, when `shell` is given, a shell running `shell` before it `exec`s the server.
    fn start_in(data_dir: &Path, extra: &[&str], wrapper: &[&str], shell: Option<&str>) -> Server {
        std::fs::create_dir_all(data_dir).unwrap();
        let log = std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(data_dir.join("server.log"))
            .unwrap();
        // Tests get the binary from cargo; the bench (an example) uses the release build.
        let binary = option_env!("CARGO_BIN_EXE_human-perspective")
            .unwrap_or(concat!(env!("CARGO_MANIFEST_DIR"), "/target/release/human-perspective"));
        let mut program: Vec<String> = wrapper.iter().map(|s| s.to_string()).collect();
        if let Some(shell) = shell {
            program.extend(["sh", "-c"].map(String::from));
            program.push(format!("{shell} exec \"$0\" \"$@\""));
        }
        program.push(binary.to_string());
        let mut command = Command::new(&program[0]);
        command.args(&program[1..]);
        command.args(["serve", "--listen", "127.0.0.1:0", "--data-dir"]).arg(data_dir);
        // A test that names its database (several replicas on one) keeps it.
        if let Some(url) =
            (!extra.contains(&"--database")).then(|| postgres_database(data_dir)).flatten()
        {
            command.arg("--database").arg(url);
        }
        let mut child = command
            .args(extra)
            .env_remove("HP_API_TOKEN")
            .stdout(Stdio::piped())
            .stderr(Stdio::from(log))
            .spawn()
            .expect("the server binary starts");
        let stdout = child.stdout.take().unwrap();
        let mut lines = BufReader::new(stdout).lines();
        let line = lines.next().and_then(|l| l.ok()).unwrap_or_else(|| {
            let log = std::fs::read_to_string(data_dir.join("server.log")).unwrap_or_default();
            panic!("the server printed nothing; log:\n{log}")
        });
        let addr = line
            .split("listening on http://")
            .nth(1)
            .and_then(|rest| rest.split_whitespace().next())
            .unwrap_or_else(|| panic!("no address in `{line}`"))
            .to_string();
        if extra.windows(2).any(|w| w == ["--role", "worker"]) {
            assert!(line.contains("probes and metrics only"), "a worker serves no API: {line}");
        } else {
            assert!(
                line.contains(&format!("the studio at http://{addr}/"))
                    && line.contains(&format!("http://{addr}/openapi.yaml")),
                "the start line says where the studio and the docs are: {line}"
            );
        }
        // Keep draining stdout so the server never blocks on a full pipe.
        std::thread::spawn(move || for _ in lines {});
        Server {
            child,
            base: format!("http://{addr}"),
            data_dir: data_dir.to_path_buf(),
            start_line: line,
        }
    }

    pub fn url(&self, path: &str) -> String {
        format!("{}{path}", self.base)
    }

    /// kill -9.
    pub fn kill(mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }

    /// SIGTERM, then wait for a clean exit.
    pub fn terminate(mut self) -> std::process::ExitStatus {
        let status =
            Command::new("kill").arg("-TERM").arg(self.child.id().to_string()).status().unwrap();
        assert!(status.success());
        let started = Instant::now();
        loop {
            if let Some(status) = self.child.try_wait().unwrap() {
                return status;
            }
            assert!(
                started.elapsed() < Duration::from_secs(60),
                "the server did not stop after SIGTERM"
            );
            std::thread::sleep(Duration::from_millis(50));
        }
    }

    pub fn log(&self) -> String {
        std::fs::read_to_string(self.data_dir.join("server.log")).unwrap_or_default()
    }

    /// The server's peak resident memory (VmHWM), MiB.
    pub fn peak_rss_mib(&self) -> f64 {
        let pid = self.child.id();
        let status = std::fs::read_to_string(format!("/proc/{pid}/status")).unwrap_or_default();
        status
            .lines()
            .find(|l| l.starts_with("VmHWM:"))
            .and_then(|l| l.split_whitespace().nth(1))
            .and_then(|kb| kb.parse::<f64>().ok())
            .map(|kb| kb / 1024.0)
            .unwrap_or_else(|| panic!("no VmHWM for the server ({pid})"))
    }

    /// `/healthz` answers `200` and the peak RSS is within issue 11's 1.5 GB, after `after`.
    pub fn assert_healthy(&self, after: &str) {
        let response = client().get(self.url("/healthz")).send();
        let ok = response.as_ref().is_ok_and(|r| r.status() == 200);
        assert!(ok, "/healthz after {after}: {response:?}\n{}", self.log());
        let peak = self.peak_rss_mib();
        assert!(peak < 1430.0, "peak RSS {peak:.0} MiB (over 1.5 GB) after {after}");
    }
}

impl Drop for Server {
    fn drop(&mut self) {
        if std::thread::panicking() {
            eprintln!("server log ({}):\n{}", self.base, self.log());
        }
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// Whether the tests run as root.
pub fn is_root() -> bool {
    let status = std::fs::read_to_string("/proc/self/status").unwrap_or_default();
    status.lines().any(|l| l.starts_with("Uid:") && l.split_whitespace().nth(1) == Some("0"))
}

pub fn client() -> Client {
    Client::builder().timeout(Duration::from_secs(60)).build().unwrap()
}

pub fn mesh_bytes(name: &str) -> Vec<u8> {
    std::fs::read(format!("{}/../shared/data/meshes/{name}.obj", env!("CARGO_MANIFEST_DIR")))
        .unwrap()
}

/// A camera framing `obj`, as camera JSON.
pub fn camera_for(obj: &[u8], image: ImageSize) -> Camera {
    let mesh = parse_obj(obj, &MeshLimits::default()).unwrap();
    let (center, radius) = mesh.bounding_sphere();
    Camera::framing(image, center, radius, DVec3::new(0.6, 0.4, 1.0), 35.0).unwrap()
}

/// Training inputs: the spot mesh, a camera framing it (512²), and a synthetic sketch
/// (SVG) of it with the `height-scale` deviation.
pub struct Inputs {
    pub obj: Vec<u8>,
    pub camera: String,
    pub sketch: String,
}

pub fn spot_inputs() -> Inputs {
    spot_inputs_at(512)
}

/// [`spot_inputs`] in a square image of `side` pixels.
pub fn spot_inputs_at(side: u32) -> Inputs {
    let obj = mesh_bytes("spot");
    let camera = camera_for(&obj, ImageSize { width: side, height: side });
    let surface =
        Surface::new(parse_obj(&obj, &MeshLimits::default()).unwrap(), SurfaceParams::default());
    let contours = extract_default_contours(&surface, &camera).unwrap();
    let field = DeviationField::preset("height-scale").unwrap();
    let synthetic = synthesize(
        &contours,
        &camera,
        &surface.mesh.normalization,
        &field,
        &SynthParams::default(),
        7,
    );
    Inputs {
        obj,
        camera: camera.to_json().to_string(),
        sketch: synthetic.sketch.to_svg("black", stroke_width_for(camera.image)),
    }
}

pub fn part(bytes: impl Into<Vec<u8>>, file_name: &str) -> multipart::Part {
    multipart::Part::bytes(bytes.into()).file_name(file_name.to_string())
}

/// Posts a training job; returns the response.
pub fn post_job(server: &Server, inputs: &Inputs, mesh_id: Option<&str>, config: &str) -> Response {
    let mut form = multipart::Form::new()
        .part("sketch", part(inputs.sketch.clone(), "sketch.svg"))
        .text("camera", inputs.camera.clone())
        .text("config", config.to_string());
    form = match mesh_id {
        Some(id) => form.text("mesh_id", id.to_string()),
        None => form.part("mesh", part(inputs.obj.clone(), "mesh.obj")),
    };
    client().post(server.url("/v1/training-jobs")).multipart(form).send().unwrap()
}

/// Trains a small model on spot; returns its id and the job.
pub fn trained_model(server: &Server) -> (String, Value) {
    let job = json(post_job(server, &spot_inputs(), None, QUICK_CONFIG));
    let job = wait_job(server, job["id"].as_str().unwrap(), Duration::from_secs(180), finished);
    assert_eq!(job["status"], "succeeded", "{job}");
    (job["model_id"].as_str().unwrap().to_string(), job)
}

pub fn json(response: Response) -> Value {
    let status = response.status();
    let text = response.text().unwrap();
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("{status}: not JSON ({e}): {text}"))
}

/// `/metrics`' value of an unlabelled sample.
pub fn metric(server: &Server, name: &str) -> f64 {
    let text = client().get(server.url("/metrics")).send().unwrap().text().unwrap();
    text.lines()
        .find_map(|l| l.strip_prefix(name)?.strip_prefix(' ')?.trim().parse().ok())
        .unwrap_or_else(|| panic!("no sample `{name}` in:\n{text}"))
}

pub fn get_json(server: &Server, path: &str) -> Value {
    let response = client().get(server.url(path)).send().unwrap();
    assert_eq!(response.status(), 200, "GET {path}");
    json(response)
}

/// Polls a job until `done(job)` holds; panics with the job after `timeout`.
pub fn wait_job(
    server: &Server,
    id: &str,
    timeout: Duration,
    done: impl Fn(&Value) -> bool,
) -> Value {
    let started = Instant::now();
    loop {
        let job = get_json(server, &format!("/v1/training-jobs/{id}"));
        if done(&job) {
            return job;
        }
        assert!(
            started.elapsed() < timeout,
            "job did not get there in {timeout:?}: {job}\nlog:\n{}",
            server.log()
        );
        std::thread::sleep(Duration::from_millis(100));
    }
}

pub fn finished(job: &Value) -> bool {
    matches!(job["status"].as_str(), Some("succeeded" | "failed" | "cancelled"))
}

/// Asserts a problem+json error with this status; returns its detail.
pub fn assert_problem(response: Response, status: u16, what: &str) -> String {
    let got = response.status().as_u16();
    let content_type = response
        .headers()
        .get("content-type")
        .and_then(|v| v.to_str().ok())
        .unwrap_or("")
        .to_string();
    let text = response.text().unwrap();
    assert_eq!(got, status, "{what}: status ({text})");
    assert_eq!(content_type, "application/problem+json", "{what}: content type ({text})");
    let problem: Value = serde_json::from_str(&text)
        .unwrap_or_else(|e| panic!("{what}: problem is not JSON ({e}): {text}"));
    assert_eq!(problem["status"].as_u64(), Some(status as u64), "{what}: {problem}");
    let detail = problem["detail"]
        .as_str()
        .unwrap_or_else(|| panic!("{what}: no detail: {problem}"))
        .to_string();
    assert!(!detail.is_empty(), "{what}: empty detail");
    // The framework's own phrasing never reaches a client: the detail says what is wrong.
    for phrase in ["Failed to deserialize", "Failed to parse the request body"] {
        assert!(!detail.contains(phrase), "{what}: framework text in the detail: {detail}");
    }
    detail
}

pub fn temp_dir(name: &str) -> tempfile::TempDir {
    tempfile::Builder::new().prefix(&format!("hp-{name}-")).tempdir().unwrap()
}

/// The backend the service tests run against: with `HP_TEST_POSTGRES_URL` set (a superuser
/// URL; `scripts/test.sh` runs the service suites a second time under `scripts/postgres.sh
/// run`), every server a test starts uses a PostgreSQL database of its own, named after its
/// data directory (so a restart on the same directory finds its data again) and created on
/// first use; else SQLite in the data directory.
pub fn postgres_database(data_dir: &Path) -> Option<String> {
    let admin = std::env::var("HP_TEST_POSTGRES_URL").ok().filter(|u| !u.trim().is_empty())?;
    let name = format!(
        "hp_{}",
        &human_perspective::learning::model_file::sha256_hex(data_dir.to_string_lossy().as_bytes())
            [..20]
    );
    let url = database_url(&admin, &name);
    block_on(async {
        use sqlx::Connection;
        let mut db =
            sqlx::PgConnection::connect(&admin).await.expect("the test PostgreSQL answers");
        let exists: Option<i32> =
            sqlx::query_scalar("SELECT 1 FROM pg_database WHERE datname = $1")
                .bind(&name)
                .fetch_optional(&mut db)
                .await
                .unwrap();
        if exists.is_none() {
            sqlx::query(&format!("CREATE DATABASE {name}")).execute(&mut db).await.unwrap();
        }
    });
    Some(url)
}

/// `admin` (a PostgreSQL URL) with its database replaced by `name`.
pub fn database_url(admin: &str, name: &str) -> String {
    let (base, query) = admin.split_once('?').unwrap_or((admin, ""));
    let authority = base.find("://").map_or(0, |i| i + 3);
    let server = base[authority..].find('/').map_or(base, |i| &base[..authority + i]);
    if query.is_empty() { format!("{server}/{name}") } else { format!("{server}/{name}?{query}") }
}

/// A new, empty database `name` on the PostgreSQL server of `admin` (a superuser URL; one
/// left by an earlier run is dropped first); its URL.
pub fn fresh_database(admin: &str, name: &str) -> String {
    block_on(async {
        use sqlx::Connection;
        let mut db = sqlx::PgConnection::connect(admin).await.unwrap();
        sqlx::query(&format!("DROP DATABASE IF EXISTS {name}")).execute(&mut db).await.unwrap();
        sqlx::query(&format!("CREATE DATABASE {name}")).execute(&mut db).await.unwrap();
    });
    database_url(admin, name)
}

fn block_on<F: Future>(future: F) -> F::Output {
    let runtime = tokio::runtime::Builder::new_current_thread().enable_all().build().unwrap();
    runtime.block_on(future)
}

/// The database a server started on `data_dir` uses (without `--database`): its PostgreSQL
/// database under `HP_TEST_POSTGRES_URL`, else the SQLite file in the directory. A second
/// replica passes it as `--database` to share the first one's data.
pub fn database_of(data_dir: &Path) -> String {
    postgres_database(data_dir)
        .unwrap_or_else(|| format!("sqlite://{}", data_dir.join("hp.db").display()))
}

/// Runs one SQL statement on a stopped (or running) server's database, whichever backend it
/// has: `sqlite_sql` on its SQLite file, `postgres_sql` on its PostgreSQL database, each with
/// the string parameters `binds`. Returns the rows it changed.
pub fn execute_sql(data_dir: &Path, sqlite_sql: &str, postgres_sql: &str, binds: &[&str]) -> u64 {
    use sqlx::Connection;
    match postgres_database(data_dir) {
        Some(url) => block_on(async {
            let mut db = sqlx::PgConnection::connect(&url).await.unwrap();
            let mut q = sqlx::query(postgres_sql);
            for b in binds {
                q = q.bind(*b);
            }
            q.execute(&mut db).await.unwrap().rows_affected()
        }),
        None => block_on(async {
            let mut db = sqlx::SqliteConnection::connect(&database_of(data_dir)).await.unwrap();
            let mut q = sqlx::query(sqlite_sql);
            for b in binds {
                q = q.bind(*b);
            }
            q.execute(&mut db).await.unwrap().rows_affected()
        }),
    }
}

/// Reads the stopped server's database directly: its integrity (SQLite: `PRAGMA
/// integrity_check`; PostgreSQL: `amcheck`'s `bt_index_check` of every index of the jobs
/// table) and a job's (status, attempts).
pub fn inspect_database(data_dir: &Path, job_id: &str) -> (String, String, i64) {
    use sqlx::Connection;
    const JOB: &str = "SELECT status, attempts FROM jobs WHERE id = $1";
    match postgres_database(data_dir) {
        Some(url) => block_on(async {
            let mut db = sqlx::PgConnection::connect(&url).await.unwrap();
            sqlx::query("CREATE EXTENSION IF NOT EXISTS amcheck").execute(&mut db).await.unwrap();
            let indexes: Vec<String> = sqlx::query_scalar(
                "SELECT indexrelid::regclass::text FROM pg_index \
                 WHERE indrelid = 'jobs'::regclass",
            )
            .fetch_all(&mut db)
            .await
            .unwrap();
            let mut integrity = "ok".to_string();
            for index in &indexes {
                let checked = sqlx::query("SELECT bt_index_check($1::regclass, true)")
                    .bind(index)
                    .execute(&mut db)
                    .await;
                if let Err(e) = checked {
                    integrity = format!("index {index}: {e}");
                }
            }
            let (status, attempts): (String, i64) =
                sqlx::query_as(JOB).bind(job_id).fetch_one(&mut db).await.unwrap();
            (integrity, status, attempts)
        }),
        None => block_on(async {
            let url = format!("sqlite://{}?mode=ro", data_dir.join("hp.db").display());
            let mut db = sqlx::SqliteConnection::connect(&url).await.unwrap();
            let integrity: String =
                sqlx::query_scalar("PRAGMA integrity_check").fetch_one(&mut db).await.unwrap();
            let (status, attempts): (String, i64) =
                sqlx::query_as(JOB).bind(job_id).fetch_one(&mut db).await.unwrap();
            (integrity, status, attempts)
        }),
    }
}

/// A pinned PyPI tool's executable, installed into its cached venv by
/// `scripts/pypi-tool.sh NAME` if need be. Panics (the test fails, it is not skipped) when
/// the tool cannot be installed.
pub fn pypi_tool(name: &str) -> String {
    let script = concat!(env!("CARGO_MANIFEST_DIR"), "/scripts/pypi-tool.sh");
    let installed = Command::new("bash").arg(script).arg(name).output().expect("bash runs");
    assert!(
        installed.status.success(),
        "scripts/pypi-tool.sh {name} could not install the tool:\n{}",
        String::from_utf8_lossy(&installed.stderr)
    );
    String::from_utf8_lossy(&installed.stdout).lines().last().unwrap_or_default().trim().to_string()
}

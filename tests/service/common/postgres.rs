//! A throw-away PostgreSQL cluster for the scale-out tests (`serve --database postgres://…`),
//! from `scripts/postgres.sh`: it installs Debian's server when it is missing, then starts a
//! cluster in a temporary directory on a free loopback port. A test that needs PostgreSQL
//! fails when neither works; it never skips.

use std::ffi::OsStr;
use std::path::Path;
use std::process::{Command, Stdio};
use std::sync::OnceLock;

/// The script, found from the sources rather than from the test's working directory.
const SCRIPT: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/scripts/postgres.sh");

/// A running cluster whose superuser `hp` needs no password; dropping it stops the server and
/// removes its directory.
pub struct PostgresCluster {
    /// `postgres://hp@127.0.0.1:PORT/postgres`.
    pub url: String,
    /// The script's `DIR`: the data, the unix socket and the server's log (`log`). As root the
    /// script hands it to the `postgres` user and `stop` removes it; the `TempDir`'s own
    /// removal afterwards ignores that it is gone.
    dir: tempfile::TempDir,
}

impl PostgresCluster {
    /// Installs PostgreSQL when it is missing (once per test process) and starts a new cluster;
    /// panics with the script's output (the server log's tail included) when either fails.
    pub fn start() -> PostgresCluster {
        install();
        let dir = tempfile::Builder::new()
            .prefix("hp-postgres-")
            .tempdir()
            .expect("a temporary directory for the PostgreSQL cluster");
        // Made before the start, so that a panic below still stops whatever did start.
        let mut cluster = PostgresCluster { url: String::new(), dir };
        let stdout = run_script(&[OsStr::new("start"), cluster.dir.path().as_os_str()])
            .unwrap_or_else(|e| panic!("the PostgreSQL test cluster did not start: {e}"));
        cluster.url = last_line(&stdout).to_string();
        assert!(
            cluster.url.starts_with("postgres://"),
            "`{SCRIPT} start` printed no URL on its last line:\n{stdout}"
        );
        cluster
    }

    /// The cluster's directory (its server log is `log` in it).
    pub fn dir(&self) -> &Path {
        self.dir.path()
    }

    /// Stops the server, keeping its data: a database outage, until [`PostgresCluster::resume`].
    pub fn pause(&self) {
        run_script(&[OsStr::new("pause"), self.dir.path().as_os_str()])
            .unwrap_or_else(|e| panic!("the PostgreSQL test cluster did not stop: {e}"));
    }

    /// Starts the paused server again, on the same port.
    pub fn resume(&self) {
        run_script(&[OsStr::new("resume"), self.dir.path().as_os_str()])
            .unwrap_or_else(|e| panic!("the PostgreSQL test cluster did not start again: {e}"));
    }
}

impl Drop for PostgresCluster {
    fn drop(&mut self) {
        // No panic here: the test may already be unwinding.
        if let Err(e) = run_script(&[OsStr::new("stop"), self.dir.path().as_os_str()]) {
            eprintln!("the PostgreSQL test cluster did not stop cleanly: {e}");
        }
    }
}

/// A superuser URL for the tests: `HP_TEST_POSTGRES_URL` when it is set (`scripts/postgres.sh
/// run -- …` sets it, or any server the caller provides), with no cluster; else the URL of a
/// new cluster, which runs until the returned value is dropped.
pub fn admin_url() -> (String, Option<PostgresCluster>) {
    match std::env::var("HP_TEST_POSTGRES_URL") {
        Ok(url) if !url.trim().is_empty() => (url.trim().to_string(), None),
        _ => {
            let cluster = PostgresCluster::start();
            (cluster.url.clone(), Some(cluster))
        }
    }
}

/// `postgres.sh install`, once per process (tests run in parallel threads); every caller
/// panics with the same message when it failed.
fn install() {
    static INSTALLED: OnceLock<Result<String, String>> = OnceLock::new();
    if let Err(e) = INSTALLED.get_or_init(|| run_script(&[OsStr::new("install")])) {
        panic!("PostgreSQL's server is missing and could not be installed: {e}");
    }
}

/// Runs `bash scripts/postgres.sh ARGS…`; its stdout, or a description of the failure with
/// its exit status, stderr and stdout.
fn run_script(args: &[&OsStr]) -> Result<String, String> {
    let shown = args.iter().map(|a| a.to_string_lossy()).collect::<Vec<_>>().join(" ");
    let output = Command::new("bash")
        .arg(SCRIPT)
        .args(args)
        .stdin(Stdio::null())
        .output()
        .map_err(|e| format!("`bash {SCRIPT} {shown}` could not run: {e}"))?;
    let stdout = String::from_utf8_lossy(&output.stdout).into_owned();
    if output.status.success() {
        Ok(stdout)
    } else {
        let stderr = String::from_utf8_lossy(&output.stderr);
        Err(format!("`bash {SCRIPT} {shown}` failed ({}):\n{stderr}{stdout}", output.status))
    }
}

/// The last line of `text` that is not blank, trimmed.
fn last_line(text: &str) -> &str {
    text.lines().rev().map(str::trim).find(|line| !line.is_empty()).unwrap_or("")
}

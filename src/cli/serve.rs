//! The service's verbs: `serve` (its flags are `service::ServeArgs`, beside the
//! configuration they convert into), `healthcheck`, and the hidden `work-job` the service
//! runs for each training job.

use std::path::PathBuf;

use clap::Args;

use super::error::CliError;
use crate::service::healthcheck::{HealthcheckError, check_health, healthz_url};
use crate::service::{LogFormat, ServeArgs, ServiceConfig, defaults};

/// `work-job`: the service starts it for each run of a training job (not for use by hand).
#[derive(Args, Debug)]
pub struct WorkJobArgs {
    /// The run's directory, holding the inputs the service wrote.
    pub dir: PathBuf,
}

/// `healthcheck`: for a container's `HEALTHCHECK` (exit 0 healthy, 1 not).
#[derive(Args, Debug)]
pub struct HealthcheckArgs {
    /// URL to GET; healthy when it answers 200 (default: /healthz on --listen's port).
    #[arg(long)]
    pub url: Option<String>,
    /// The server's listen address, as `serve` reads it; a wildcard address (`0.0.0.0`,
    /// `[::]`) is asked on loopback.
    #[arg(long, env = "HP_LISTEN", default_value = defaults::LISTEN)]
    pub listen: String,
    /// Seconds to wait for the answer, connecting included.
    #[arg(long, default_value_t = 3.0)]
    pub timeout_secs: f64,
}

pub(super) fn serve(args: ServeArgs, quiet: bool) -> Result<(), CliError> {
    let log_format = args.log_format;
    let config = ServiceConfig::try_from(args).map_err(CliError::bad_input)?;
    init_logs(log_format, quiet)?;
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()
        .map_err(|e| CliError::Internal(format!("cannot start the async runtime: {e}")))?;
    let served = runtime.block_on(crate::service::serve(config));
    // Blocking work still running (a mesh preparation between cancellation checks, a large
    // upload parsed) must not hold the exit: dropping a runtime would wait for it. Its
    // requests were answered or dropped already; the process's exit ends it.
    runtime.shutdown_timeout(std::time::Duration::from_millis(200));
    served.map_err(|e| match e {
        crate::service::StartError::Config(_)
        | crate::service::StartError::Listen { .. }
        | crate::service::StartError::DataDir { .. } => CliError::BadInput(e.to_string()),
        other => CliError::Internal(other.to_string()),
    })
}

/// Logs on stderr; text has colour codes only when stderr is a terminal (and `NO_COLOR` is
/// unset): a file or a log collector gets plain text.
fn init_logs(format: LogFormat, quiet: bool) -> Result<(), CliError> {
    use std::io::IsTerminal as _;
    let filter = tracing_subscriber::EnvFilter::try_from_default_env().unwrap_or_else(|_| {
        tracing_subscriber::EnvFilter::new(if quiet { "warn" } else { "info" })
    });
    let logs = tracing_subscriber::fmt().with_env_filter(filter).with_writer(std::io::stderr);
    let installed = match format {
        LogFormat::Json => logs.json().try_init(),
        LogFormat::Text if std::io::stderr().is_terminal() => logs.try_init(),
        LogFormat::Text => logs.with_ansi(false).try_init(),
    };
    installed.map_err(|e| CliError::Internal(format!("cannot set up logging: {e}")))
}

pub(super) fn healthcheck(args: HealthcheckArgs, quiet: bool) -> Result<(), CliError> {
    let timeout = std::time::Duration::try_from_secs_f64(args.timeout_secs)
        .ok()
        .filter(|t| !t.is_zero())
        .ok_or_else(|| {
            CliError::BadInput(format!("--timeout-secs {}: must be positive", args.timeout_secs))
        })?;
    let runtime = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .map_err(|e| CliError::Internal(format!("cannot start the async runtime: {e}")))?;
    let url = args.url.unwrap_or_else(|| healthz_url(&args.listen));
    match runtime.block_on(check_health(&url, timeout)) {
        Ok(()) => {
            if !quiet {
                println!("healthy: {url}");
            }
            Ok(())
        }
        Err(e @ HealthcheckError::BadUrl { .. }) => Err(CliError::BadInput(e.to_string())),
        Err(e) => Err(CliError::Internal(format!("unhealthy: {e}"))),
    }
}

/// The service's worker process: trains the job in `args.dir` and reports on stdout
/// ([`crate::service::worker::child`]).
pub(super) fn work_job(args: WorkJobArgs) -> Result<(), CliError> {
    crate::service::worker::child::work_job(&args.dir)
        .map_err(|e| CliError::BadInput(e.to_string()))
}

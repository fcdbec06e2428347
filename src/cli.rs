//! The command line (SPEC §10). Each verb parses its inputs, calls the same library
//! functions the service uses, and writes its output; errors are mapped to exit codes once,
//! in `error` ([`CliError`]): 2 for bad input, 1 for internal errors.

mod error;
mod fit;
mod progress;

use std::path::{Path, PathBuf};
use std::time::Instant;

use clap::{Args, Parser, Subcommand};

pub use self::error::{About, CliError};
use self::progress::TrainProgress;
use crate::api::{self, RenderFormat, ViewRequest, parse_train_config, render_view, train_model};
use crate::cancel::CancelFlag;
use crate::geometry::contours::{ContourParams, Contours, extract_contours};
use crate::geometry::fitting::CameraFit;
use crate::geometry::surface::{Surface, SurfaceParams};
use crate::io::camera::Camera;
use crate::io::mesh::{MeshLimits, UpAxis, load_obj, parse_obj};
use crate::io::sketch::{Sketch, SketchLimits, load_sketch, read_limited, vectorize_raster};
use crate::learning::cost::TrainingBudget;
use crate::learning::pipeline::{TrainConfig, cross_view_consistency};
use crate::matching::{MatchParams, match_contours};
use crate::render::drawing::{matching_json, matching_svg, stroke_width_for};
use crate::render::regularize::regularize_with_kept_ranges;
use crate::service::healthcheck::{HealthcheckError, check_health, healthz_url};
use crate::service::{Role, defaults};
use crate::synth::{DeviationField, SynthParams, synthesize};

/// The parsed command line: global flags and one verb.
#[derive(Parser, Debug)]
#[command(
    name = "human-perspective",
    version,
    about = "Learn and replay an artist's freehand perspective on line drawings"
)]
pub struct Cli {
    /// Print nothing on stderr but errors.
    #[arg(long, global = true)]
    pub quiet: bool,
    /// The verb to run.
    #[command(subcommand)]
    pub command: Command,
}

/// The verbs (SPEC §10).
#[derive(Subcommand, Debug)]
pub enum Command {
    /// Draw a mesh's visible contours (silhouettes, creases, boundaries) in a camera.
    Contours(ContoursArgs),
    /// Match a mesh's contours to the strokes of a sketch drawn in the same camera.
    Match(MatchArgs),
    /// Find the camera that aligns a mesh with a sketch of it (writes camera JSON).
    FitCamera(fit::FitCameraArgs),
    /// Draw a synthetic sketch with a known deviation field (test data with ground truth).
    Synth(SynthArgs),
    /// Learn an artist's deviation from a sketch of a mesh; writes a model file (.hpm).
    Train(TrainArgs),
    /// Draw a mesh with a trained model's deviation, from any view.
    Render(RenderArgs),
    /// Print a model's metrics as JSON (stored ones, and cross-view consistency).
    Eval(EvalArgs),
    /// Run the HTTP service (REST API, training job queue, SQLite model store, renders).
    Serve(ServeArgs),
    /// Vectorize a picture of a drawing (PNG or JPEG) into strokes, as every `--sketch` does,
    /// and write them (SVG to look at, or stroke JSON).
    Vectorize(VectorizeArgs),
    /// Ask a running service whether it is healthy: exit 0 if its /healthz answers 200, else 1.
    Healthcheck(HealthcheckArgs),
    /// Internal: the service's worker process for one run of a training job.
    #[command(hide = true)]
    WorkJob(WorkJobArgs),
}

/// `serve`: every flag also reads an `HP_*` environment variable; the defaults are
/// [`crate::service::defaults`].
#[derive(Args, Debug)]
pub struct ServeArgs {
    /// Address to listen on (port 0: any free port; the chosen address is printed).
    #[arg(long, alias = "addr", env = "HP_LISTEN", default_value = defaults::LISTEN)]
    pub listen: String,
    /// Directory of the SQLite database.
    #[arg(long, env = "HP_DATA_DIR", default_value = defaults::DATA_DIR)]
    pub data_dir: PathBuf,
    /// Database URL: `sqlite://PATH` (default: `sqlite://<data-dir>/hp.db`) or
    /// `postgres://USER:PASSWORD@HOST:PORT/DATABASE`, which several replicas share.
    #[arg(long, env = "HP_DATABASE")]
    pub database: Option<String>,
    /// Connections to PostgreSQL this process opens at most.
    #[arg(
        long,
        env = "HP_DATABASE_MAX_CONNECTIONS",
        default_value_t = defaults::DATABASE_MAX_CONNECTIONS
    )]
    pub database_max_connections: u32,
    /// What this process does: `all` (API and training), `api` (HTTP only), `worker`
    /// (training; HTTP serves /healthz, /readyz and /metrics).
    #[arg(long, env = "HP_ROLE", value_enum, default_value_t = Role::All)]
    pub role: Role,
    /// Seconds a running job's lease lasts unrenewed: after a replica dies, another takes
    /// its job over this long after its last renewal.
    #[arg(long, env = "HP_JOB_LEASE_SECS", default_value_t = defaults::JOB_LEASE.as_secs())]
    pub job_lease_secs: u64,
    /// Training workers (each trains one job at a time).
    #[arg(long, env = "HP_WORKERS", default_value_t = defaults::WORKERS)]
    pub workers: usize,
    /// libtorch intra-op threads (0: libtorch's default).
    #[arg(long, env = "HP_TORCH_THREADS", default_value_t = defaults::TORCH_THREADS)]
    pub torch_threads: usize,
    /// Bearer token every /v1 route requires (none: no auth).
    #[arg(long, env = "HP_API_TOKEN", hide_env_values = true)]
    pub api_token: Option<String>,
    /// Allowed CORS origins, comma-separated (`*`: any; empty: no CORS).
    #[arg(long, env = "HP_CORS_ORIGINS", value_delimiter = ',', default_value = "")]
    pub cors_origins: Vec<String>,
    /// Largest request body, bytes.
    #[arg(long, env = "HP_MAX_BODY_BYTES", default_value_t = defaults::MAX_BODY_BYTES)]
    pub max_body_bytes: usize,
    /// Largest mesh (OBJ), bytes.
    #[arg(long, env = "HP_MAX_MESH_BYTES", default_value_t = defaults::MAX_MESH_BYTES)]
    pub max_mesh_bytes: u64,
    /// Most triangles in a mesh.
    #[arg(long, env = "HP_MAX_MESH_FACES", default_value_t = defaults::MAX_MESH_FACES)]
    pub max_mesh_faces: usize,
    /// Largest sketch, bytes.
    #[arg(long, env = "HP_MAX_SKETCH_BYTES", default_value_t = defaults::MAX_SKETCH_BYTES)]
    pub max_sketch_bytes: u64,
    /// Per-request timeout, seconds.
    #[arg(
        long,
        env = "HP_REQUEST_TIMEOUT_SECS",
        default_value_t = defaults::REQUEST_TIMEOUT.as_secs()
    )]
    pub request_timeout_secs: u64,
    /// Renders computed at the same time (more wait).
    #[arg(long, env = "HP_RENDER_CONCURRENCY", default_value_t = defaults::RENDER_CONCURRENCY)]
    pub render_concurrency: usize,
    /// Loaded models kept for renders.
    #[arg(long, env = "HP_MODEL_CACHE", default_value_t = defaults::MODEL_CACHE)]
    pub model_cache: usize,
    /// Prepared meshes kept for renders.
    #[arg(long, env = "HP_MESH_CACHE", default_value_t = defaults::MESH_CACHE)]
    pub mesh_cache: usize,
    /// Bytes of rendered responses kept (LRU by ETag), so a repeated view is a lookup (0:
    /// none).
    #[arg(long, env = "HP_OUTPUT_CACHE_BYTES", default_value_t = defaults::OUTPUT_CACHE_BYTES)]
    pub output_cache_bytes: usize,
    /// Starts of a job before one interrupted by crashes is failed.
    #[arg(long, env = "HP_MAX_ATTEMPTS", default_value_t = defaults::MAX_ATTEMPTS)]
    pub max_attempts: i64,
    /// Log format on stderr (filter with RUST_LOG); text is coloured only on a terminal.
    #[arg(long, env = "HP_LOG_FORMAT", value_enum, default_value_t = LogFormat::Text)]
    pub log_format: LogFormat,

    // Training jobs' worker processes and lifecycle.
    /// MiB a job's worker process may keep resident; above it the job fails (0: no limit).
    #[arg(long, env = "HP_JOB_MEMORY_LIMIT_MB", default_value_t = defaults::JOB_MEMORY_LIMIT_MB)]
    pub job_memory_limit_mb: u64,
    /// Seconds one run of a job may take; past it the job fails (0: no limit).
    #[arg(
        long,
        env = "HP_JOB_TIME_LIMIT_SECS",
        default_value_t = defaults::JOB_TIME_LIMIT.as_secs()
    )]
    pub job_time_limit_secs: u64,
    /// Days ended jobs (succeeded, failed, cancelled) are kept; their models stay (0: forever).
    #[arg(long, env = "HP_JOB_RETENTION_DAYS", default_value_t = defaults::JOB_RETENTION_DAYS)]
    pub job_retention_days: u64,

    // Training jobs' estimated cost.
    /// Training jobs whose estimated work (one libtorch thread) is longer are refused with
    /// a 422, seconds.
    #[arg(long, env = "HP_MAX_TRAINING_SECONDS", default_value_t = defaults::MAX_TRAINING_SECONDS)]
    pub max_training_seconds: f64,
    /// Training jobs whose estimated peak memory is larger are refused with a 422, MiB.
    #[arg(
        long,
        env = "HP_MAX_TRAINING_MEMORY_MIB",
        default_value_t = defaults::MAX_TRAINING_MEMORY_MIB
    )]
    pub max_training_memory_mib: u64,

    // HTTP hardening (connections, metrics, retries).
    /// Connections open at once (lowered to fit the file-descriptor limit).
    #[arg(long, env = "HP_MAX_CONNECTIONS", default_value_t = defaults::MAX_CONNECTIONS)]
    pub max_connections: usize,
    /// Seconds a client has to send a request's headers.
    #[arg(
        long,
        env = "HP_HEADER_READ_TIMEOUT_SECS",
        default_value_t = defaults::HEADER_READ_TIMEOUT.as_secs()
    )]
    pub header_read_timeout_secs: u64,
    /// Bearer token /metrics requires (none: the API token, if any).
    #[arg(long, env = "HP_METRICS_TOKEN", hide_env_values = true)]
    pub metrics_token: Option<String>,
    /// Seconds an Idempotency-Key and its first response are remembered.
    #[arg(
        long,
        env = "HP_IDEMPOTENCY_TTL_SECS",
        default_value_t = defaults::IDEMPOTENCY_TTL.as_secs()
    )]
    pub idempotency_ttl_secs: u64,
    /// Seconds a training job's event stream stays open at most (then `event: timeout`).
    #[arg(
        long,
        env = "HP_MAX_EVENT_STREAM_SECS",
        default_value_t = defaults::MAX_EVENT_STREAM.as_secs()
    )]
    pub max_event_stream_secs: u64,
}

/// `work-job`: the service starts it for each run of a training job (not for use by hand).
#[derive(Args, Debug)]
pub struct WorkJobArgs {
    /// The run's directory, holding the inputs the service wrote.
    pub dir: PathBuf,
}

/// `serve --log-format`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum LogFormat {
    /// One human-readable line per event.
    Text,
    /// One JSON object per event.
    Json,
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

/// `eval`: a model file's metrics.
#[derive(Args, Debug)]
pub struct EvalArgs {
    /// Model file written by `train`.
    #[arg(long)]
    pub model: PathBuf,
    /// Also measure cross-view consistency at this azimuth, degrees (retrains a small model).
    #[arg(long, allow_negative_numbers = true)]
    pub consistency_deg: Option<f64>,
}

/// `train`: a mesh, a sketch of it and the camera aligning them → a model file.
#[derive(Args, Debug)]
pub struct TrainArgs {
    /// Mesh (OBJ).
    #[arg(long)]
    pub mesh: PathBuf,
    /// The mesh's up axis: `+y` (default), `+z`, `-z`, … or a vector `x,y,z`. The model
    /// keeps it: its views turn the object about it.
    #[arg(long, default_value = "+y", value_parser = parse_up, allow_hyphen_values = true)]
    pub up: UpAxis,
    /// The artist's sketch of it: `.svg`, `.json`, or a picture (`.png`, `.jpg`) vectorized.
    /// Repeat it for several sketches of the object from different views by the same hand:
    /// one model learns from all of them.
    #[arg(long, required = true)]
    pub sketch: Vec<PathBuf>,
    /// Camera JSON aligning the mesh with the sketch, or `auto`: fit it to the sketch first
    /// (as `fit-camera` does, with the options below; the fitted camera is printed and kept
    /// in the model file). One per `--sketch`, or one `auto` for all of them: fitted cameras
    /// share one field of view, a given perspective camera's when there is one.
    #[arg(long, required = true)]
    pub camera: Vec<PathBuf>,
    /// With `--camera auto`: how to search for it.
    #[command(flatten)]
    pub fit: fit::FitArgs,
    /// Training configuration JSON (every field optional; see the README).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Scale the sketch to the camera's image if their sizes differ.
    #[arg(long)]
    pub rescale_sketch: bool,
    /// Output model file (`.hpm`).
    #[arg(long)]
    pub out: PathBuf,
    /// Refuse (exit 2) a configuration whose estimated work is longer, seconds (the
    /// estimate is printed either way; the server refuses over its own budget).
    #[arg(long)]
    pub max_training_seconds: Option<f64>,
    /// Refuse (exit 2) a configuration whose estimated peak memory is larger, MiB.
    #[arg(long)]
    pub max_training_memory_mib: Option<u64>,
}

/// `render`: a model's deviation applied to a mesh in any view.
#[derive(Args, Debug)]
pub struct RenderArgs {
    /// Model file written by `train`.
    #[arg(long)]
    pub model: PathBuf,
    /// Mesh to draw (default: the model's training mesh), placed where the training mesh was
    /// (see --placement).
    #[arg(long)]
    pub mesh: Option<PathBuf>,
    /// `training` (default): the mesh's normalized frame put where the training mesh's was
    /// (bounding-box centre, largest half-extent), turned by --turn-deg; `file`: the file's
    /// own coordinates.
    #[arg(long)]
    pub placement: Option<String>,
    /// With `--placement training`: turn the mesh by `yaw` (about the up axis) or
    /// `yaw,pitch` (then tipped about the horizontal axis across the line of sight,
    /// positive: its front down) degrees, for a file that faces another way.
    #[arg(long, allow_hyphen_values = true)]
    pub turn_deg: Option<String>,
    /// The up axis of `--mesh` (default `+y`): it is stood upright on the training mesh's.
    #[arg(long, value_parser = parse_up, allow_hyphen_values = true)]
    pub up: Option<UpAxis>,
    /// Camera JSON (default: the model's training camera).
    #[arg(long)]
    pub camera: Option<PathBuf>,
    /// Turn the object about its up axis (a turntable), degrees.
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    pub azimuth: f64,
    /// Tip the object about the horizontal axis across the line of sight, degrees
    /// (positive: its front down, more of its top seen).
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    pub elevation: f64,
    /// SVG layers, comma-separated: `deviated` (black), `analytic` (orange), `sketch`
    /// (grey; needs `--sketch`).
    #[arg(long, default_value = "deviated")]
    pub layers: String,
    /// The artist's sketch, drawn as the `sketch` layer (the training view's, typically):
    /// `.svg`, `.json`, or a picture (`.png`, `.jpg`) vectorized.
    #[arg(long)]
    pub sketch: Option<PathBuf>,
    /// Output: `.svg` or `.json`.
    #[arg(long)]
    pub out: PathBuf,
}

/// Which mesh, seen by which camera.
#[derive(Args, Debug)]
pub struct ViewArgs {
    /// Mesh (OBJ).
    #[arg(long)]
    pub mesh: PathBuf,
    /// Camera JSON (SPEC §3).
    #[arg(long)]
    pub camera: PathBuf,
    /// Turn the object about its up axis (a turntable), degrees.
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    pub azimuth: f64,
    /// Tip the object about the horizontal axis across the line of sight, degrees
    /// (positive: its front down, more of its top seen).
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    pub elevation: f64,
    /// The mesh's up axis: `+y` (default), `+z`, `-z`, … or a vector `x,y,z`.
    #[arg(long, default_value = "+y", value_parser = parse_up, allow_hyphen_values = true)]
    pub up: UpAxis,
    /// Dihedral angle above which an edge is a crease, degrees.
    #[arg(long, default_value_t = SurfaceParams::default().sharp_angle_deg)]
    pub sharp_angle_deg: f64,
    /// The drawing without its cleanup: every edge over the angle a crease, no visibility
    /// hysteresis, no joining across gaps, no fragment dropped.
    #[arg(long)]
    pub no_cleanup: bool,
}

/// `contours`: the analytic drawing of a view.
#[derive(Args, Debug)]
pub struct ContoursArgs {
    /// The mesh and view.
    #[command(flatten)]
    pub view: ViewArgs,
    /// Output file: `.svg` (a drawing) or `.json` (polylines with 3D points).
    #[arg(long)]
    pub out: PathBuf,
}

/// `match`: contours to a sketch's strokes.
#[derive(Args, Debug)]
pub struct MatchArgs {
    /// The mesh and view.
    #[command(flatten)]
    pub view: ViewArgs,
    /// The artist's sketch: `.svg`, `.json` (strokes or DifferSketching), or a picture
    /// (`.png`, `.jpg`) vectorized.
    #[arg(long)]
    pub sketch: PathBuf,
    /// Scale the sketch to the camera's image if their sizes differ (else an error).
    #[arg(long)]
    pub rescale_sketch: bool,
    /// Output: `.svg` (contours orange, strokes grey, matches blue) or `.json`.
    #[arg(long)]
    pub out: PathBuf,
}

/// `vectorize`: a picture of a drawing to strokes.
#[derive(Args, Debug)]
pub struct VectorizeArgs {
    /// The picture: PNG or JPEG (told by its content).
    #[arg(long)]
    pub sketch: PathBuf,
    /// Output: `.svg` (black strokes on white, in the picture's size) or `.json` (stroke JSON).
    #[arg(long)]
    pub out: PathBuf,
    /// With an `.svg` output: the strokes' width, pixels (default: the drawing width for the
    /// picture's size).
    #[arg(long)]
    pub stroke_width_px: Option<f64>,
}

/// `synth`: a synthetic sketch with its ground truth.
#[derive(Args, Debug)]
pub struct SynthArgs {
    /// The mesh and view.
    #[command(flatten)]
    pub view: ViewArgs,
    /// The artist's deviation: a preset (identity, height-scale, foreshortening, twist,
    /// lean, mixed) or a JSON file with the field's terms.
    #[arg(long, default_value = "mixed")]
    pub field: String,
    /// Random seed: the same seed gives the same sketch.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Also write the ground truth (field, parameters, per stroke point its source contour
    /// sample) as JSON here.
    #[arg(long)]
    pub truth: Option<PathBuf>,
    /// Output sketch: `.svg`, `.json`, or `.png` (the SVG drawing as a grey picture, for
    /// trying raster input).
    #[arg(long)]
    pub out: PathBuf,
}

/// The format of a drawing (`--out`), by the file name's extension: `.svg` or `.json`.
fn out_format(path: &Path) -> Result<RenderFormat, CliError> {
    match path.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase).as_deref() {
        Some("svg") => Ok(RenderFormat::Svg),
        Some("json") => Ok(RenderFormat::Json),
        _ => Err(CliError::bad_input(format!(
            "--out {}: the file name must end in .svg or .json",
            path.display()
        ))),
    }
}

fn load_camera(path: &Path) -> Result<Camera, CliError> {
    let text = std::fs::read_to_string(path).map_err(|e| {
        CliError::bad_input(format!("cannot read camera file {}: {e}", path.display()))
    })?;
    Camera::from_json_str(&text).about(path.display())
}

/// Reads and prepares a mesh file.
fn load_surface(path: &Path) -> Result<Surface, CliError> {
    let mesh = load_obj(path, &MeshLimits::default()).about(path.display())?;
    Ok(Surface::new(mesh, SurfaceParams::default()))
}

/// Writes an output file (`flag` names the option that chose `path`), creating missing
/// parent folders: `--out out/sketch.svg` works in a fresh checkout.
fn write_output(flag: &str, path: &Path, contents: impl AsRef<[u8]>) -> Result<(), CliError> {
    use std::io::ErrorKind::*;
    let parent = path.parent().filter(|p| !p.as_os_str().is_empty());
    parent
        .map_or(Ok(()), std::fs::create_dir_all)
        .and_then(|()| std::fs::write(path, contents))
        .map_err(|e| {
            let message = format!("{flag} {}: cannot write: {e}", path.display());
            // A path that cannot name a writable file is the user's input (a file where a
            // folder should be: `AlreadyExists`); a failing disk is not.
            match e.kind() {
                NotFound | PermissionDenied | IsADirectory | NotADirectory | AlreadyExists
                | ReadOnlyFilesystem | InvalidFilename => CliError::BadInput(message),
                _ => CliError::Internal(message),
            }
        })
}

/// Runs one parsed command line.
pub fn run(cli: Cli) -> Result<(), CliError> {
    match cli.command {
        Command::Contours(args) => contours(args, cli.quiet),
        Command::Match(args) => match_sketch(args, cli.quiet),
        Command::FitCamera(args) => fit::fit_camera(args, cli.quiet),
        Command::Synth(args) => synth(args, cli.quiet),
        Command::Vectorize(args) => vectorize(args, cli.quiet),
        Command::Train(args) => train(args, cli.quiet),
        Command::Render(args) => render(args, cli.quiet),
        Command::Eval(args) => eval(args, cli.quiet),
        Command::Serve(args) => serve(args, cli.quiet),
        Command::Healthcheck(args) => healthcheck(args, cli.quiet),
        Command::WorkJob(args) => work_job(args),
    }
}

/// The analytic drawing of a view, and what it took.
struct AnalyticView {
    surface: Surface,
    camera: Camera,
    contours: Contours,
    prepare_ms: f64,
    extract_ms: f64,
}

fn analytic_view(view: &ViewArgs) -> Result<AnalyticView, CliError> {
    api::check_angle("--azimuth", view.azimuth)?;
    api::check_angle("--elevation", view.elevation)?;
    if !(view.sharp_angle_deg > 0.0 && view.sharp_angle_deg < 180.0) {
        return Err(CliError::bad_input(format!(
            "--sharp-angle-deg {}: must be in (0, 180)",
            view.sharp_angle_deg
        )));
    }
    let camera = load_camera(&view.camera)?;
    let mesh =
        load_obj(&view.mesh, &MeshLimits::default()).about(view.mesh.display())?.with_up(view.up);
    let started = Instant::now();
    let (mut surface_params, mut contour_params) =
        (SurfaceParams::default(), ContourParams::default());
    if view.no_cleanup {
        (surface_params, contour_params) =
            (surface_params.every_sharp_edge(), contour_params.without_cleanup());
    }
    let surface_params = SurfaceParams { sharp_angle_deg: view.sharp_angle_deg, ..surface_params };
    let surface = Surface::new(mesh, surface_params);
    let prepared = started.elapsed();
    let camera = camera.with_view_offset(
        view.azimuth,
        view.elevation,
        surface.mesh.normalization.center(),
        view.up.vector(),
    );
    let contours = extract_contours(&surface, &camera, &contour_params, &CancelFlag::never())
        .map_err(api::ApiError::from)?;
    let extract = started.elapsed() - prepared;
    Ok(AnalyticView {
        surface,
        camera,
        contours,
        prepare_ms: prepared.as_secs_f64() * 1e3,
        extract_ms: extract.as_secs_f64() * 1e3,
    })
}

fn to_json_text(value: &serde_json::Value) -> Result<String, CliError> {
    serde_json::to_string_pretty(value).map_err(CliError::internal)
}

fn contours(args: ContoursArgs, quiet: bool) -> Result<(), CliError> {
    let format = out_format(&args.out)?;
    let v = analytic_view(&args.view)?;
    write_output("--out", &args.out, api::contours_text(&v.contours, format)?)?;
    if !quiet {
        eprintln!(
            "contours: {} triangles prepared in {:.1} ms; {} curves, {} samples ({:.0} px) in {:.1} ms -> {}",
            v.surface.triangles.len(),
            v.prepare_ms,
            v.contours.curves.len(),
            v.contours.sample_count(),
            v.contours.total_length_px(),
            v.extract_ms,
            args.out.display()
        );
    }
    Ok(())
}

fn match_sketch(args: MatchArgs, quiet: bool) -> Result<(), CliError> {
    let format = out_format(&args.out)?;
    let v = analytic_view(&args.view)?;
    let sketch = load_sketch(&args.sketch, &SketchLimits::default())
        .and_then(|s| s.fit_to_image(v.camera.image, args.rescale_sketch))
        .about(args.sketch.display())?;
    let started = Instant::now();
    let matching = match_contours(&v.contours, &sketch, &MatchParams::default());
    let match_ms = started.elapsed().as_secs_f64() * 1e3;
    let text = match format {
        RenderFormat::Svg => matching_svg(&v.contours, &matching),
        RenderFormat::Json => to_json_text(&matching_json(&v.contours, &matching))?,
    };
    write_output("--out", &args.out, text)?;
    if !quiet {
        eprintln!(
            "match: {} of {} contour samples matched to {} strokes in {:.1} ms -> {}",
            matching.matched_count(),
            v.contours.sample_count(),
            sketch.strokes.len(),
            match_ms,
            args.out.display()
        );
    }
    Ok(())
}

fn vectorize(args: VectorizeArgs, quiet: bool) -> Result<(), CliError> {
    let format = out_format(&args.out)?;
    let limits = SketchLimits::default();
    let data = read_limited(&args.sketch, &limits).about(args.sketch.display())?;
    let started = Instant::now();
    let (sketch, found) = vectorize_raster(&data, &limits).about(args.sketch.display())?;
    let ms = started.elapsed().as_secs_f64() * 1e3;
    let text = match format {
        RenderFormat::Svg => {
            let width = args.stroke_width_px.unwrap_or_else(|| stroke_width_for(found.image));
            if !(width > 0.0 && width <= 100.0) {
                return Err(CliError::bad_input(format!(
                    "--stroke-width-px {width}: must be in (0, 100]"
                )));
            }
            sketch.to_svg("black", width)
        }
        RenderFormat::Json => to_json_text(&sketch.to_json())?,
    };
    write_output("--out", &args.out, text)?;
    if !quiet {
        let binarization = match found.binarization {
            crate::io::sketch::Binarization::Otsu => "Otsu",
            crate::io::sketch::Binarization::Adaptive => "adaptive (shaded paper)",
        };
        let polarity = match found.polarity {
            crate::io::sketch::Polarity::DarkOnLight => "dark on light",
            crate::io::sketch::Polarity::LightOnDark => "light on dark",
        };
        eprintln!(
            "vectorize: {} {}x{} px, {polarity}, {binarization} threshold {}, lines {:.1} px wide: \
             {} strokes, {} points in {ms:.0} ms -> {}",
            found.format,
            found.image.width,
            found.image.height,
            found.threshold,
            found.line_width_px,
            sketch.strokes.len(),
            sketch.point_count(),
            args.out.display()
        );
    }
    Ok(())
}

/// `synth --out`'s formats: a drawing's, and a picture.
fn synth_format(path: &Path) -> Result<Option<RenderFormat>, CliError> {
    let extension = path.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase);
    if extension.as_deref() == Some("png") {
        return Ok(None);
    }
    out_format(path).map(Some).map_err(|_| {
        CliError::bad_input(format!(
            "--out {}: the file name must end in .svg, .json or .png",
            path.display()
        ))
    })
}

fn synth(args: SynthArgs, quiet: bool) -> Result<(), CliError> {
    let format = synth_format(&args.out)?;
    let field = match DeviationField::preset(&args.field) {
        Some(field) => field,
        None => {
            let text = std::fs::read_to_string(&args.field).map_err(|e| {
                CliError::bad_input(format!(
                    "--field {}: not a preset ({}) and not a readable file: {e}",
                    args.field,
                    DeviationField::PRESETS.join(", ")
                ))
            })?;
            serde_json::from_str(&text)
                .map_err(|e| CliError::bad_input(format!("--field {}: {e}", args.field)))?
        }
    };
    let v = analytic_view(&args.view)?;
    let synthetic = synthesize(
        &v.contours,
        &v.camera,
        &v.surface.mesh.normalization,
        &field,
        &SynthParams::default(),
        args.seed,
    );
    let width_px = stroke_width_for(v.camera.image);
    let contents = match format {
        Some(RenderFormat::Svg) => synthetic.sketch.to_svg("black", width_px).into_bytes(),
        Some(RenderFormat::Json) => to_json_text(&synthetic.sketch.to_json())?.into_bytes(),
        None => synthetic.sketch.to_png(width_px).ok_or_else(|| {
            CliError::bad_input(format!(
                "--out {}: the camera's image is too large for a picture",
                args.out.display()
            ))
        })?,
    };
    write_output("--out", &args.out, contents)?;
    if let Some(path) = &args.truth {
        write_output("--truth", path, to_json_text(&synthetic.truth_json())?)?;
    }
    if !quiet {
        eprintln!(
            "synth: {} strokes from {} curves (seed {}) -> {}",
            synthetic.sketch.strokes.len(),
            v.contours.curves.len(),
            args.seed,
            args.out.display()
        );
    }
    Ok(())
}

fn read_input(path: &Path, what: &str) -> Result<Vec<u8>, CliError> {
    std::fs::read(path)
        .map_err(|e| CliError::bad_input(format!("cannot read {what} {}: {e}", path.display())))
}

fn train(args: TrainArgs, quiet: bool) -> Result<(), CliError> {
    let config: TrainConfig = match &args.config {
        Some(path) => parse_train_config(&read_input(path, "config")?).about(path.display())?,
        None => TrainConfig::default(),
    };
    let mesh_bytes = read_input(&args.mesh, "mesh")?;
    let mesh = parse_obj(&mesh_bytes, &MeshLimits::default()).about(args.mesh.display())?;
    let surface = Surface::new(mesh.with_up(args.up), SurfaceParams::default());
    let views = training_views(&args, &surface, quiet)?;
    let camera = &views[0].0;
    let fitted = views.iter().any(|(_, _, fit)| fit.is_some());
    let cost = api::training_cost(&surface, camera, views.len(), fitted, &config)?;
    if !quiet {
        eprintln!("train: {}", cost.summary());
    }
    let budget = TrainingBudget {
        max_seconds: args.max_training_seconds.unwrap_or(f64::INFINITY),
        max_memory_bytes: args
            .max_training_memory_mib
            .map_or(f64::INFINITY, |mib| mib as f64 * 1024.0 * 1024.0),
    };
    let config_name = args.config.as_ref().map_or("--config".into(), |p| p.display().to_string());
    api::check_training_cost(&config, &cost, &budget).about(config_name)?;
    let mut progress = TrainProgress::new(quiet);
    let training: Vec<api::TrainingView> = views
        .iter()
        .map(|(camera, sketch, fit)| api::TrainingView { camera, sketch, fit: fit.as_ref() })
        .collect();
    let output = train_model(&mesh_bytes, &surface, &training, &config, &mut |p| {
        progress.update(p);
        std::ops::ControlFlow::Continue(())
    });
    drop(progress);
    // The only bad input training finds is a sketch that matches nothing.
    let sketch_names =
        args.sketch.iter().map(|p| p.display().to_string()).collect::<Vec<_>>().join(", ");
    let output = output.about(sketch_names)?;
    write_output("--out", &args.out, &output.hpm)?;
    if !quiet {
        let m = &output.trained.metrics;
        eprintln!(
            "train: alignment ratio {:.3} (chamfer {:.5} -> {:.5}), smoothness ratio {:.2}, \
             {} of {} samples matched, {:.1} s -> {}",
            m.alignment_ratio,
            m.chamfer_analytic,
            m.chamfer_deviated,
            m.smoothness_ratio,
            m.matched_samples,
            m.contour_samples,
            m.training_seconds,
            args.out.display()
        );
        let refinements = output.trained.metadata.metrics["camera_refinement"].as_array();
        for (i, r) in refinements.into_iter().flatten().enumerate() {
            if let (Some(degrees), Some(fit)) = (r["rotation_deg"].as_f64(), &views[i].2) {
                let which = if views.len() > 1 { format!(" {}", i + 1) } else { String::new() };
                let lens = match (fit.camera.fov_y_deg(), r["fov_y_deg"].as_f64()) {
                    (Some(from), Some(to)) if (from - to).abs() > 0.05 => {
                        format!(" and its field of view from {from:.1}° to {to:.1}°")
                    }
                    _ => String::new(),
                };
                eprintln!(
                    "train: the training turned fitted camera{which} by {degrees:.2}°{lens} (the \
                     camera its regularized deviation explains best; the model keeps it)"
                );
            }
        }
        for w in &output.trained.metadata.warnings {
            eprintln!("train: warning ({}): {}", w.code, w.message);
        }
    }
    Ok(())
}

/// `train`'s sketches, each in its camera: given ones read, `auto` ones fitted together
/// (one field of view, a given perspective camera's when there is one), each sketch in its
/// camera's image. Returns (camera, sketch, the fit when fitted) per `--sketch`.
fn training_views(
    args: &TrainArgs,
    surface: &Surface,
    quiet: bool,
) -> Result<Vec<(Camera, Sketch, Option<CameraFit>)>, CliError> {
    let auto = |p: &PathBuf| p.as_path() == Path::new("auto");
    let cameras: Vec<&PathBuf> = match args.camera.as_slice() {
        [one] if auto(one) => vec![one; args.sketch.len()],
        cameras if cameras.len() == args.sketch.len() => cameras.iter().collect(),
        cameras => {
            return Err(CliError::bad_input(format!(
                "{} --sketch and {} --camera: give one --camera per --sketch, or one `auto` for \
                 all",
                args.sketch.len(),
                cameras.len()
            )));
        }
    };
    let mut views: Vec<(Sketch, Option<Camera>)> = Vec::new();
    for (path, camera) in args.sketch.iter().zip(&cameras) {
        let sketch = load_sketch(path, &SketchLimits::default()).about(path.display())?;
        if auto(camera) {
            views.push((sketch, None));
        } else {
            let camera = load_camera(camera)?;
            let sketch =
                sketch.fit_to_image(camera.image, args.rescale_sketch).about(path.display())?;
            views.push((sketch, Some(camera)));
        }
    }
    let names: Vec<String> = args
        .sketch
        .iter()
        .zip(&cameras)
        .filter(|(_, c)| auto(c))
        .map(|(p, _)| p.display().to_string())
        .collect();
    let views = api::assemble_views(views, |sketches, given_fov| {
        args.fit.fit(surface, sketches, given_fov, "train", quiet).about(names.join(", "))
    })?;
    if !quiet {
        for fit in views.iter().filter_map(|(_, _, fit)| fit.as_ref()) {
            let camera =
                serde_json::to_string(&fit.camera.to_json()).map_err(CliError::internal)?;
            eprintln!("train: fitted camera {camera}");
        }
    }
    Ok(views)
}

fn render(args: RenderArgs, quiet: bool) -> Result<(), CliError> {
    let format = out_format(&args.out)?;
    api::check_angle("--azimuth", args.azimuth)?;
    api::check_angle("--elevation", args.elevation)?;
    let layers = api::parse_layers(&args.layers)?;
    let placement = api::Placement::parse(
        args.placement.as_deref(),
        args.turn_deg.as_deref(),
        ["--placement", "--turn-deg"],
    )?;
    if layers.sketch && args.sketch.is_none() {
        return Err(CliError::bad_input("--layers sketch needs --sketch"));
    }
    if args.up.is_some() && args.mesh.is_none() {
        return Err(CliError::bad_input(
            "--up is the up axis of --mesh; the model's own mesh keeps the one it was trained with",
        ));
    }
    // Timed from the model's loading, which prepares its mesh.
    let started = Instant::now();
    let loaded = load_model_file(&args.model)?;
    let surface = match (&args.mesh, loaded.surface) {
        (Some(path), _) => Surface::new(
            load_obj(path, &MeshLimits::default())
                .about(path.display())?
                .with_up(args.up.unwrap_or_default()),
            SurfaceParams::default(),
        ),
        (None, Some(surface)) => surface,
        (None, None) => {
            return Err(CliError::BadInput(format!(
                "{} carries no mesh: pass --mesh",
                args.model.display()
            )));
        }
    };
    let camera = match &args.camera {
        Some(path) => load_camera(path)?,
        None => loaded.training_camera,
    };
    let sketch = match &args.sketch {
        Some(path) => Some(
            load_sketch(path, &SketchLimits::default())
                .and_then(|s| s.fit_to_image(camera.image, false))
                .about(path.display())?,
        ),
        None => None,
    };
    let view = ViewRequest {
        camera: &camera,
        azimuth_deg: args.azimuth,
        elevation_deg: args.elevation,
        layers,
        format,
        sketch: sketch.as_ref(),
        placement,
        training: &loaded.metadata.normalization,
        training_up: loaded.metadata.up_axis,
    };
    let text = render_view(&loaded.model, &surface, &view, &CancelFlag::never())?;
    write_output("--out", &args.out, text)?;
    if !quiet {
        eprintln!(
            "render: {:.1} ms -> {}",
            started.elapsed().as_secs_f64() * 1e3,
            args.out.display()
        );
    }
    Ok(())
}

/// A model file read with [`api::load_model`]; its errors name the file.
fn load_model_file(path: &Path) -> Result<api::LoadedModel, CliError> {
    api::load_model(&read_input(path, "model")?, &MeshLimits::default()).about(path.display())
}

fn eval(args: EvalArgs, quiet: bool) -> Result<(), CliError> {
    let loaded = load_model_file(&args.model)?;
    let mut report = serde_json::json!({
        "model": args.model.display().to_string(),
        "kind": loaded.metadata.mlp.kind,
        "mesh_id": loaded.metadata.mesh_id,
        "metrics": loaded.metadata.metrics,
    });
    if let Some(angle) = args.consistency_deg {
        api::check_angle("--consistency-deg", angle)?;
        let surface = loaded.surface.as_ref().ok_or_else(|| {
            CliError::BadInput(format!("{} carries no mesh to evaluate on", args.model.display()))
        })?;
        let config: TrainConfig =
            serde_json::from_value(loaded.metadata.config.clone()).unwrap_or_default();
        if !quiet {
            eprintln!("eval: relearning from the {angle}° render for cross-view consistency");
        }
        let value = cross_view_consistency(
            &loaded.model,
            surface,
            &loaded.training_camera,
            angle,
            &config,
            &regularize_with_kept_ranges,
        )
        // Relearning from the model's own render: a failure is not the input's fault.
        .map_err(CliError::internal)?;
        report["cross_view_consistency"] =
            serde_json::json!({ "angle_deg": angle, "chamfer": value });
    }
    println!("{}", to_json_text(&report)?);
    Ok(())
}

fn serve(args: ServeArgs, quiet: bool) -> Result<(), CliError> {
    if !(args.max_training_seconds > 0.0) {
        return Err(CliError::BadInput(format!(
            "--max-training-seconds {}: must be a positive number",
            args.max_training_seconds
        )));
    }
    if args.max_attempts < 1 {
        return Err(CliError::BadInput(format!(
            "--max-attempts {}: must be at least 1",
            args.max_attempts
        )));
    }
    init_logs(args.log_format, quiet)?;
    let config = crate::service::ServiceConfig {
        listen: args.listen,
        data_dir: args.data_dir,
        database: args.database,
        database_max_connections: args.database_max_connections,
        role: args.role,
        job_lease: std::time::Duration::from_secs(args.job_lease_secs),
        workers: args.workers,
        torch_threads: args.torch_threads,
        api_token: args.api_token.filter(|t| !t.is_empty()),
        cors_origins: args
            .cors_origins
            .into_iter()
            .map(|o| o.trim().to_string())
            .filter(|o| !o.is_empty())
            .collect(),
        max_body_bytes: args.max_body_bytes,
        max_mesh_bytes: args.max_mesh_bytes,
        max_mesh_faces: args.max_mesh_faces,
        max_sketch_bytes: args.max_sketch_bytes,
        request_timeout: std::time::Duration::from_secs(args.request_timeout_secs.max(1)),
        render_concurrency: args.render_concurrency,
        model_cache: args.model_cache,
        mesh_cache: args.mesh_cache,
        output_cache_bytes: args.output_cache_bytes,
        max_attempts: args.max_attempts,

        job_memory_limit_mb: args.job_memory_limit_mb,
        job_time_limit: std::time::Duration::from_secs(args.job_time_limit_secs),
        job_retention_days: args.job_retention_days,
        max_training_seconds: args.max_training_seconds,
        max_training_memory_mib: args.max_training_memory_mib,
        max_connections: args.max_connections,
        header_read_timeout: std::time::Duration::from_secs(args.header_read_timeout_secs.max(1)),
        metrics_token: args.metrics_token.filter(|t| !t.is_empty()),
        idempotency_ttl: std::time::Duration::from_secs(args.idempotency_ttl_secs.max(1)),
        max_event_stream: std::time::Duration::from_secs(args.max_event_stream_secs.max(1)),
    };
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()
        .map_err(|e| CliError::Internal(format!("cannot start the async runtime: {e}")))?;
    let served = runtime.block_on(crate::service::serve(config));
    // Blocking work still running (a mesh preparation between cancellation checks) must not
    // hold the exit: dropping a runtime would wait for it.
    runtime.shutdown_timeout(std::time::Duration::from_secs(1));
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

fn healthcheck(args: HealthcheckArgs, quiet: bool) -> Result<(), CliError> {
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
fn work_job(args: WorkJobArgs) -> Result<(), CliError> {
    crate::service::worker::child::work_job(&args.dir)
        .map_err(|e| CliError::BadInput(e.to_string()))
}

/// `--up`'s parser ([`UpAxis::parse`]); clap reports its error with exit code 2.
fn parse_up(text: &str) -> Result<UpAxis, String> {
    UpAxis::parse(text)
}

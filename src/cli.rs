//! The command line (SPEC §10). Each verb parses its inputs, calls the same library
//! functions the service uses, and writes its output; errors are mapped to exit codes once,
//! in `error` ([`CliError`]): 2 for bad input, 1 for internal errors.

mod drawing;
mod error;
mod fit;
mod model;
mod progress;
mod serve;

use std::path::Path;

use clap::{Parser, Subcommand};

use self::drawing::{
    ContoursArgs, MatchArgs, SynthArgs, VectorizeArgs, contours, match_sketch, synth, vectorize,
};
pub use self::error::{About, CliError};
use self::model::{EvalArgs, RenderArgs, TrainArgs, eval, render, train};
use self::serve::{HealthcheckArgs, WorkJobArgs, healthcheck, serve, work_job};
use crate::api::RenderFormat;
use crate::geometry::surface::{Surface, SurfaceParams};
use crate::io::camera::Camera;
use crate::io::mesh::{MeshLimits, UpAxis, load_obj};
use crate::service::ServeArgs;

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
    /// Match a mesh's contours to the strokes of a sketch drawn in the same camera (SVG, JSON,
    /// PNG or JPEG).
    Match(MatchArgs),
    /// Find the camera that aligns a mesh with a sketch of it (writes camera JSON).
    FitCamera(fit::FitCameraArgs),
    /// Draw a synthetic sketch with a known deviation field (test data with ground truth).
    Synth(SynthArgs),
    /// Learn an artist's deviation from a sketch of a mesh; writes a model file (.hpm).
    Train(TrainArgs),
    /// Draw a mesh with a trained model's deviation, from any view (SVG, JSON or PNG).
    Render(RenderArgs),
    /// Print a model's metrics as JSON (stored ones, and cross-view consistency).
    Eval(EvalArgs),
    /// Run the HTTP service: the studio (a web page at /), the REST API, the training job
    /// queue, the model store (SQLite or PostgreSQL) and renders.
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

fn to_json_text(value: &serde_json::Value) -> Result<String, CliError> {
    serde_json::to_string_pretty(value).map_err(CliError::internal)
}

/// `--up`'s parser ([`UpAxis::parse`]); clap reports its error with exit code 2.
fn parse_up(text: &str) -> Result<UpAxis, String> {
    UpAxis::parse(text)
}

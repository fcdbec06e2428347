//! The command line (SPEC §10). Each verb parses its inputs, calls the same library
//! functions the service uses, and writes its output; errors are mapped to exit codes once,
//! here: 2 for bad input, 1 for internal errors.

use std::path::{Path, PathBuf};
use std::time::Instant;

use clap::{Args, Parser, Subcommand};

use crate::geometry::contours::{ContourParams, extract_contours};
use crate::geometry::surface::{Surface, SurfaceParams};
use crate::io::camera::{Camera, CameraError};
use crate::io::mesh::{MeshError, MeshLimits, load_obj};
use crate::render::drawing::{contours_json, contours_svg};

#[derive(Parser, Debug)]
#[command(name = "human-perspective", version, about = "Learn and replay an artist's freehand perspective on line drawings")]
pub struct Cli {
    /// Print nothing on stderr but errors.
    #[arg(long, global = true)]
    pub quiet: bool,
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Subcommand, Debug)]
pub enum Command {
    /// Draw a mesh's visible contours (silhouettes, creases, boundaries) in a camera.
    Contours(ContoursArgs),
}

#[derive(Args, Debug)]
pub struct ContoursArgs {
    /// Mesh (OBJ).
    #[arg(long)]
    pub mesh: PathBuf,
    /// Camera JSON (SPEC §3).
    #[arg(long)]
    pub camera: PathBuf,
    /// Rotate the object about the camera's up axis, degrees.
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    pub azimuth: f64,
    /// Rotate the object about the camera's right axis, degrees.
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    pub elevation: f64,
    /// Dihedral angle above which an edge is a crease, degrees.
    #[arg(long, default_value_t = SurfaceParams::default().sharp_angle_deg)]
    pub sharp_angle_deg: f64,
    /// Output file: `.svg` (a drawing) or `.json` (polylines with 3D points).
    #[arg(long)]
    pub out: PathBuf,
}

/// An error with the exit code it maps to.
#[derive(Debug, thiserror::Error)]
pub enum CliError {
    #[error("{0}")]
    BadInput(String),
    #[error("{0}")]
    Internal(String),
}

impl CliError {
    pub fn exit_code(&self) -> i32 {
        match self {
            CliError::BadInput(_) => 2,
            CliError::Internal(_) => 1,
        }
    }
}

impl From<MeshError> for CliError {
    fn from(e: MeshError) -> Self {
        CliError::BadInput(format!("mesh: {e}"))
    }
}

impl From<CameraError> for CliError {
    fn from(e: CameraError) -> Self {
        CliError::BadInput(e.to_string())
    }
}

/// Output formats chosen by the `--out` extension.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum OutFormat {
    Svg,
    Json,
}

fn out_format(path: &Path) -> Result<OutFormat, CliError> {
    match path.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase).as_deref() {
        Some("svg") => Ok(OutFormat::Svg),
        Some("json") => Ok(OutFormat::Json),
        _ => Err(CliError::BadInput(format!("--out {}: the file name must end in .svg or .json", path.display()))),
    }
}

fn load_camera(path: &Path) -> Result<Camera, CliError> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| CliError::BadInput(format!("cannot read camera file {}: {e}", path.display())))?;
    Camera::from_json_str(&text).map_err(|e| CliError::BadInput(format!("{}: {e}", path.display())))
}

fn check_angle(name: &str, value: f64) -> Result<(), CliError> {
    if value.is_finite() && value.abs() <= 360.0 {
        Ok(())
    } else {
        Err(CliError::BadInput(format!("{name} {value}: must be a finite angle within ±360 degrees")))
    }
}

fn write_output(path: &Path, contents: &str) -> Result<(), CliError> {
    std::fs::write(path, contents).map_err(|e| CliError::Internal(format!("cannot write {}: {e}", path.display())))
}

pub fn run(cli: Cli) -> Result<(), CliError> {
    match cli.command {
        Command::Contours(args) => contours(args, cli.quiet),
    }
}

fn contours(args: ContoursArgs, quiet: bool) -> Result<(), CliError> {
    let format = out_format(&args.out)?;
    check_angle("--azimuth", args.azimuth)?;
    check_angle("--elevation", args.elevation)?;
    if !(args.sharp_angle_deg > 0.0 && args.sharp_angle_deg < 180.0) {
        return Err(CliError::BadInput(format!("--sharp-angle-deg {}: must be in (0, 180)", args.sharp_angle_deg)));
    }
    let camera = load_camera(&args.camera)?;
    let mesh = load_obj(&args.mesh, &MeshLimits::default())
        .map_err(|e| CliError::BadInput(format!("{}: {e}", args.mesh.display())))?;
    let started = Instant::now();
    let surface = Surface::new(mesh, SurfaceParams { sharp_angle_deg: args.sharp_angle_deg });
    let prepared = started.elapsed();
    let camera = camera.with_view_offset(args.azimuth, args.elevation, surface.mesh.normalization.center());
    let contours = extract_contours(&surface, &camera, &ContourParams::default());
    let extracted = started.elapsed() - prepared;
    let text = match format {
        OutFormat::Svg => contours_svg(&contours),
        OutFormat::Json => serde_json::to_string_pretty(&contours_json(&contours))
            .map_err(|e| CliError::Internal(e.to_string()))?,
    };
    write_output(&args.out, &text)?;
    if !quiet {
        eprintln!(
            "contours: {} triangles prepared in {:.1} ms; {} curves, {} samples ({:.0} px) in {:.1} ms -> {}",
            surface.triangles.len(),
            prepared.as_secs_f64() * 1e3,
            contours.curves.len(),
            contours.sample_count(),
            contours.total_length_px(),
            extracted.as_secs_f64() * 1e3,
            args.out.display()
        );
    }
    Ok(())
}

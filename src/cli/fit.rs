//! `fit-camera`, and `train --camera auto`: the camera that aligns a mesh with a sketch of it,
//! found by [`crate::api::fit_camera`].

use std::io::IsTerminal;
use std::path::PathBuf;

use clap::{Args, ValueEnum};
use glam::DVec3;
use indicatif::{ProgressBar, ProgressStyle};

use super::{About, CliError, load_camera, to_json_text, write_output};
use crate::api;
use crate::cancel::CancelFlag;
use crate::geometry::fitting::{CameraFit, FitParams, InitialView};
use crate::geometry::surface::Surface;
use crate::io::camera::{ImageSize, ProjectionKind};
use crate::io::sketch::Sketch;

/// `--projection`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum ProjectionArg {
    /// A pinhole camera; its field of view is fitted too (10°–80°).
    Perspective,
    /// Parallel projection.
    Orthographic,
}

impl From<ProjectionArg> for ProjectionKind {
    fn from(p: ProjectionArg) -> Self {
        match p {
            ProjectionArg::Perspective => ProjectionKind::Perspective,
            ProjectionArg::Orthographic => ProjectionKind::Orthographic,
        }
    }
}

/// How to search for a camera: `fit-camera`'s options, and `train`'s with `--camera auto`.
#[derive(Args, Debug, Clone)]
pub struct FitArgs {
    /// The sketch's image, `WIDTHxHEIGHT` (default: the size the sketch file gives; needed
    /// for DifferSketching JSON; a sketch of another size is scaled to it).
    #[arg(long)]
    pub image: Option<String>,
    /// A camera JSON near the right one: the search stays within 35° of it.
    #[arg(long)]
    pub initial: Option<PathBuf>,
    /// Roughly where the eye is: `x,y,z`, the direction from the object towards it (world
    /// coordinates of the mesh file); the search stays within 35° of it, any roll.
    #[arg(long, value_delimiter = ',', allow_negative_numbers = true)]
    pub direction: Option<Vec<f64>>,
    /// The projection to fit.
    #[arg(long, value_enum, default_value_t = ProjectionArg::Perspective)]
    pub projection: ProjectionArg,
    /// Seed of the search (the same seed gives the same camera).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Wall-time budget of the search, seconds (past it, the best camera so far).
    #[arg(long, default_value_t = FitParams::default().max_seconds)]
    pub max_fit_seconds: f64,
}

/// `fit-camera`: the camera that aligns a mesh with a sketch of it.
#[derive(Args, Debug)]
pub struct FitCameraArgs {
    /// Mesh (OBJ).
    #[arg(long)]
    pub mesh: PathBuf,
    /// The sketch: `.svg`, or `.json` (strokes or DifferSketching).
    #[arg(long)]
    pub sketch: PathBuf,
    /// How to search.
    #[command(flatten)]
    pub fit: FitArgs,
    /// Output: the fitted camera (SPEC §3 JSON).
    #[arg(long)]
    pub out: PathBuf,
    /// Also write the whole result here: `{camera, residual, confidence, alternatives,
    /// seconds}` (SPEC §14).
    #[arg(long)]
    pub report: Option<PathBuf>,
}

impl FitArgs {
    /// The image size and the search parameters these flags ask for.
    fn params(&self) -> Result<(Option<ImageSize>, FitParams), CliError> {
        let image = self.image.as_deref().map(ImageSize::parse).transpose().about("--image")?;
        let initial = match (&self.initial, &self.direction) {
            (Some(_), Some(_)) => {
                return Err(CliError::bad_input("give --initial or --direction, not both"));
            }
            (Some(path), None) => Some(InitialView::Camera(Box::new(load_camera(path)?))),
            (None, Some(d)) => match d.as_slice() {
                &[x, y, z] => Some(InitialView::Direction(DVec3::new(x, y, z))),
                _ => return Err(CliError::bad_input("--direction takes x,y,z")),
            },
            (None, None) => None,
        };
        let params = FitParams {
            projection: self.projection.into(),
            initial,
            seed: self.seed,
            max_seconds: self.max_fit_seconds,
            ..FitParams::default()
        };
        Ok((image, params))
    }

    /// Fits the camera for `sketch` of `surface`, with a progress bar on a terminal, and
    /// prints the result unless `quiet`. Returns the fit and the sketch in its image.
    pub fn fit(
        &self,
        surface: &Surface,
        sketch: Sketch,
        verb: &str,
        quiet: bool,
    ) -> Result<(CameraFit, Sketch), CliError> {
        let (image, params) = self.params()?;
        let bar = (!quiet && std::io::stderr().is_terminal()).then(|| {
            let style =
                ProgressStyle::with_template("{prefix}: fitting the camera [{bar:30}] {percent}%")
                    .map(|s| s.progress_chars("=> "))
                    .unwrap_or_else(|_| ProgressStyle::default_bar());
            ProgressBar::new(100).with_style(style).with_prefix(verb.to_string())
        });
        let result = api::fit_camera(
            surface,
            sketch,
            image,
            &params,
            &mut |fraction| {
                if let Some(bar) = &bar {
                    bar.set_position((fraction * 100.0).round() as u64);
                }
            },
            &CancelFlag::never(),
        );
        if let Some(bar) = bar {
            bar.finish_and_clear();
        }
        let (fit, sketch) = result?;
        if !quiet {
            eprintln!("{verb}: {}", summary(&fit));
        }
        Ok((fit, sketch))
    }
}

/// One paragraph about a fit: residual, confidence, time, and the alternatives.
fn summary(fit: &CameraFit) -> String {
    let mut text = format!(
        "camera fitted: residual {:.5} of the diagonal, confidence {:.2}, {:.1} s ({} contour \
         drawings)",
        fit.residual, fit.confidence, fit.seconds, fit.evaluations
    );
    if fit.alternatives.is_empty() {
        text.push_str("; no other view comes close");
    }
    for (i, a) in fit.alternatives.iter().enumerate() {
        text.push_str(&format!("\n  alternative {}: residual {:.5}", i + 1, a.residual));
        if let (Some(eye), Some(best)) = (eye_direction(&a.camera), eye_direction(&fit.camera)) {
            text.push_str(&format!(
                ", seen from {:.0}° away",
                best.angle_between(eye).to_degrees()
            ));
        }
    }
    text
}

/// The unit direction from the scene towards the camera.
fn eye_direction(camera: &crate::io::camera::Camera) -> Option<DVec3> {
    let (up, right) = camera.up_right();
    let d = right.cross(up);
    (d.length() > 1e-12).then(|| d.normalize())
}

/// `fit-camera`.
pub fn fit_camera(args: FitCameraArgs, quiet: bool) -> Result<(), CliError> {
    let surface = super::load_surface(&args.mesh)?;
    let sketch = crate::io::sketch::load_sketch(&args.sketch, &Default::default())
        .about(args.sketch.display())?;
    let (fit, _) =
        args.fit.fit(&surface, sketch, "fit-camera", quiet).about(args.sketch.display())?;
    write_output("--out", &args.out, to_json_text(&fit.camera.to_json())?)?;
    if let Some(report) = &args.report {
        let json = serde_json::to_value(fit.to_json()).map_err(CliError::internal)?;
        write_output("--report", report, to_json_text(&json)?)?;
    }
    if !quiet {
        eprintln!("fit-camera: wrote {}", args.out.display());
    }
    Ok(())
}

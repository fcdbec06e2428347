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
use crate::geometry::fitting::{CameraFit, FitParams, InitialView, JointFit};
use crate::geometry::surface::Surface;
use crate::io::camera::{ImageSize, ProjectionKind};
use crate::io::sketch::Sketch;
use crate::warning::Warning;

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
    /// Fix the vertical field of view, degrees, instead of fitting it (perspective). One
    /// sketch rarely tells it: parts drawn larger or smaller with their position look like
    /// a wider or narrower lens. Without it, the fit reports the range that fits as well.
    #[arg(long)]
    pub fov: Option<f64>,
    /// Refuse (exit 2) a fit whose confidence is below this, 0–1, instead of using it.
    #[arg(long)]
    pub min_fit_confidence: Option<f64>,
}

/// `fit-camera`: the camera that aligns a mesh with a sketch of it.
#[derive(Args, Debug)]
pub struct FitCameraArgs {
    /// Mesh (OBJ).
    #[arg(long)]
    pub mesh: PathBuf,
    /// The sketch: SVG, stroke JSON, DifferSketching JSON, or a PNG or JPEG picture
    /// (vectorized, as `vectorize` does), told by its content. Repeat it for several sketches
    /// of the object from different views by the same hand: their cameras are fitted
    /// together with one field of view, which several views determine where one does not.
    #[arg(long, required = true)]
    pub sketch: Vec<PathBuf>,
    /// How to search.
    #[command(flatten)]
    pub fit: FitArgs,
    /// Output: the fitted camera (SPEC §3 JSON); one per `--sketch`, in order.
    #[arg(long, required = true)]
    pub out: Vec<PathBuf>,
    /// Also write the whole result here: `{camera, residual, confidence, alternatives,
    /// seconds, fov_interval_deg, fov_profile, warnings}` (SPEC §14); with several
    /// sketches, `{fov_y_deg, fov_interval_deg, warnings, fits: [...]}`.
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
        let params = match self.fov {
            Some(fov) if self.projection == ProjectionArg::Orthographic => {
                return Err(CliError::bad_input(format!(
                    "--fov {fov}: an orthographic camera has no field of view"
                )));
            }
            Some(fov) => params.with_fixed_fov(api::check_fov("--fov", fov)?),
            None => params,
        };
        if let Some(c) = self.min_fit_confidence {
            api::check_min_confidence("--min-fit-confidence", c)?;
        }
        Ok((image, params))
    }

    /// Fits the cameras of `sketches` of `surface` (one: a plain fit; several: jointly, one
    /// field of view), with a progress bar on a terminal, and prints the result unless
    /// `quiet`. `fixed_fov` fixes the field of view when `--fov` does not (a given camera's
    /// beside fitted ones). Returns the fits and the sketches in their images.
    pub fn fit(
        &self,
        surface: &Surface,
        sketches: Vec<Sketch>,
        fixed_fov: Option<f64>,
        verb: &str,
        quiet: bool,
    ) -> Result<(JointFit, Vec<Sketch>), CliError> {
        let (image, mut params) = self.params()?;
        if let (None, Some(fov), ProjectionKind::Perspective) =
            (self.fov, fixed_fov, params.projection)
        {
            params = params.with_fixed_fov(fov);
        }
        let bar = (!quiet && std::io::stderr().is_terminal()).then(|| {
            let style =
                ProgressStyle::with_template("{prefix}: fitting the camera [{bar:30}] {percent}%")
                    .map(|s| s.progress_chars("=> "))
                    .unwrap_or_else(|_| ProgressStyle::default_bar());
            ProgressBar::new(100).with_style(style).with_prefix(verb.to_string())
        });
        let result = api::fit_cameras(
            surface,
            sketches,
            image,
            &params,
            None,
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
        let (joint, sketches) = result?;
        if !quiet {
            let several = joint.fits.len() > 1;
            for (i, fit) in joint.fits.iter().enumerate() {
                let which = if several { format!(" (sketch {})", i + 1) } else { String::new() };
                eprintln!("{verb}{which}: {}", summary(fit, !several));
            }
            if several {
                eprintln!("{verb}: {}", joint_summary(&joint));
            }
        }
        if let Some(minimum) = self.min_fit_confidence {
            api::check_fit_confidence(&joint.fits, minimum)?;
        }
        Ok((joint, sketches))
    }
}

/// One paragraph about a fit: residual, confidence, time, the field of view and how well
/// the sketch determines it, the alternatives, and the warnings (`own_fov`: the fit's own
/// field of view, not a shared one reported apart).
fn summary(fit: &CameraFit, own_fov: bool) -> String {
    let mut text = format!(
        "camera fitted: residual {:.5} of the diagonal, confidence {:.2} ({}), {:.1} s ({} \
         contour drawings)",
        fit.residual,
        fit.confidence,
        confidence_words(fit.confidence),
        fit.seconds,
        fit.evaluations
    );
    if let (Some(fov), true) = (fit.camera.fov_y_deg(), own_fov) {
        text.push_str(&format!("\n  field of view {fov:.1}°"));
        if let Some([lo, hi]) = fit.fov.as_ref().map(|f| f.interval_deg) {
            text.push_str(&format!(" (fits as well from {lo:.1}° to {hi:.1}°)"));
        }
    }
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
    for w in fit.warnings.iter().filter(|w| own_fov || w.code == Warning::LOW_FIT_CONFIDENCE) {
        text.push_str(&format!("\n  warning ({}): {}", w.code, w.message));
    }
    text
}

/// The shared field of view of a joint fit and its warnings.
fn joint_summary(joint: &JointFit) -> String {
    let mut text = match (joint.fov_y_deg, joint.fov.as_ref().map(|f| f.interval_deg)) {
        (Some(fov), Some([lo, hi])) => format!(
            "shared field of view {fov:.1}° (the sketches fit as well from {lo:.1}° to {hi:.1}°)"
        ),
        (Some(fov), None) => format!("field of view {fov:.1}°"),
        (None, _) => "orthographic".to_string(),
    };
    for w in &joint.warnings {
        text.push_str(&format!("\n  warning ({}): {}", w.code, w.message));
    }
    text
}

/// A confidence in words: what a person should make of it.
pub fn confidence_words(confidence: f64) -> &'static str {
    // Doubtful down to where the fit itself warns (`low_fit_confidence`), as the studio says.
    if confidence >= 0.7 {
        "good"
    } else if confidence >= FitParams::default().low_confidence {
        "doubtful"
    } else {
        "poor: the drawing may not match this mesh"
    }
}

/// The unit direction from the scene towards the camera.
fn eye_direction(camera: &crate::io::camera::Camera) -> Option<DVec3> {
    let (up, right) = camera.up_right();
    let d = right.cross(up);
    (d.length() > 1e-12).then(|| d.normalize())
}

/// `fit-camera`.
pub fn fit_camera(args: FitCameraArgs, quiet: bool) -> Result<(), CliError> {
    if args.out.len() != args.sketch.len() {
        return Err(CliError::bad_input(format!(
            "{} --sketch and {} --out: give one --out per --sketch",
            args.sketch.len(),
            args.out.len()
        )));
    }
    let surface = super::load_surface(&args.mesh)?;
    let sketches = args
        .sketch
        .iter()
        .map(|path| crate::io::sketch::load_sketch(path, &Default::default()).about(path.display()))
        .collect::<Result<Vec<_>, _>>()?;
    let sketch_names =
        args.sketch.iter().map(|p| p.display().to_string()).collect::<Vec<_>>().join(", ");
    let (joint, _) =
        args.fit.fit(&surface, sketches, None, "fit-camera", quiet).about(sketch_names)?;
    for (fit, out) in joint.fits.iter().zip(&args.out) {
        write_output("--out", out, to_json_text(&fit.camera.to_json())?)?;
    }
    if let Some(report) = &args.report {
        let json = match joint.fits.as_slice() {
            [one] => serde_json::to_value(one.to_json()),
            fits => serde_json::to_value(serde_json::json!({
                "fov_y_deg": joint.fov_y_deg,
                "fov_interval_deg": joint.fov.as_ref().map(|f| f.interval_deg),
                "fov_profile": joint.fov.as_ref().map(|f| f.profile.clone()),
                "warnings": joint.warnings,
                "fits": fits.iter().map(CameraFit::to_json).collect::<Vec<_>>(),
            })),
        }
        .map_err(CliError::internal)?;
        write_output("--report", report, to_json_text(&json)?)?;
    }
    if !quiet {
        let outs = args.out.iter().map(|p| p.display().to_string()).collect::<Vec<_>>();
        eprintln!("fit-camera: wrote {}", outs.join(", "));
    }
    Ok(())
}

//! The model's verbs: `train` (a mesh, its sketches and their cameras → a model file),
//! `render` (a model's deviation drawn on a mesh in any view) and `eval` (its metrics).

use std::path::{Path, PathBuf};
use std::time::Instant;

use clap::{Args, ValueEnum};

use super::error::{About, CliError};
use super::progress::TrainProgress;
use super::{load_camera, parse_up, to_json_text, write_output};
use crate::api::{self, RenderFormat, ViewRequest, parse_train_config, render_view, train_model};
use crate::cancel::CancelFlag;
use crate::geometry::fitting::CameraFit;
use crate::geometry::surface::{Surface, SurfaceParams};
use crate::io::camera::{Camera, ImageSize};
use crate::io::mesh::{MeshLimits, UpAxis, load_obj, parse_obj};
use crate::io::sketch::{Sketch, SketchLimits, load_sketch};
use crate::learning::cost::TrainingBudget;
use crate::learning::pipeline::{TrainConfig, cross_view_consistency};
use crate::render::regularize::regularize_with_kept_ranges;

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
    /// The artist's sketch of it: SVG, stroke JSON, DifferSketching JSON, or a PNG or JPEG
    /// picture (vectorized), told by its content. Repeat it for several sketches of the
    /// object from different views by the same hand: one model learns from all of them (the
    /// model file keeps the first, for renders' `sketch` layer).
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
    pub fit: super::fit::FitArgs,
    /// Training configuration JSON (every field optional; see docs/learning.md).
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
    /// Layers, comma-separated: `deviated` (black), `analytic` (orange), `sketch` (grey: the
    /// artist's training sketch the model file carries, or `--sketch`).
    #[arg(long, default_value = "deviated")]
    pub layers: String,
    /// A sketch to draw as the `sketch` layer instead of the one the model file carries
    /// (in the camera's image): SVG, stroke JSON, DifferSketching JSON, or a PNG or JPEG
    /// picture (vectorized), told by its content.
    #[arg(long)]
    pub sketch: Option<PathBuf>,
    /// Output format: `svg`, `json` (SPEC §8 curves) or `png` (the SVG drawing on white).
    /// Default: --out's extension (`.svg`, `.json`, `.png`); a --format that contradicts it
    /// is refused.
    #[arg(long, value_enum)]
    pub format: Option<RenderOutput>,
    /// With PNG: the picture's size relative to the camera's image, 0.25–4 (default 1; at
    /// most 4096² pixels), as the service's `scale`.
    #[arg(long)]
    pub scale: Option<f64>,
    /// Output file: `.svg`, `.json` or `.png`.
    #[arg(long)]
    pub out: PathBuf,
}

/// What `render` writes (`--format`, or --out's extension).
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum RenderOutput {
    /// An SVG drawing.
    Svg,
    /// The SPEC §8 JSON: curves with image, analytic and 3D points.
    Json,
    /// The SVG drawing as a PNG picture on white.
    Png,
}

impl RenderOutput {
    /// The name `--format` takes, and the file extension that goes with it.
    fn name(self) -> &'static str {
        match self {
            RenderOutput::Svg => "svg",
            RenderOutput::Json => "json",
            RenderOutput::Png => "png",
        }
    }

    /// What the library draws: a picture is made of the SVG.
    fn drawing(self) -> RenderFormat {
        match self {
            RenderOutput::Svg | RenderOutput::Png => RenderFormat::Svg,
            RenderOutput::Json => RenderFormat::Json,
        }
    }

    /// `--format` and `--out` together: the format given, or the one --out's extension
    /// names; refused when they disagree or neither says.
    fn choose(given: Option<Self>, out: &Path) -> Result<Self, CliError> {
        let extension = out.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase);
        let named = [RenderOutput::Svg, RenderOutput::Json, RenderOutput::Png]
            .into_iter()
            .find(|f| extension.as_deref() == Some(f.name()));
        match (given, named) {
            (Some(given), Some(named)) if given != named => Err(CliError::bad_input(format!(
                "--format {} and --out {}: the file name says {}; name the file .{} or leave \
                 --format out",
                given.name(),
                out.display(),
                named.name(),
                given.name()
            ))),
            (Some(format), _) | (None, Some(format)) => Ok(format),
            (None, None) => Err(CliError::bad_input(format!(
                "--out {}: the file name must end in .svg, .json or .png (or give --format)",
                out.display()
            ))),
        }
    }
}

fn read_input(path: &Path, what: &str) -> Result<Vec<u8>, CliError> {
    std::fs::read(path)
        .map_err(|e| CliError::bad_input(format!("cannot read {what} {}: {e}", path.display())))
}

pub(super) fn train(args: TrainArgs, quiet: bool) -> Result<(), CliError> {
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

pub(super) fn render(args: RenderArgs, quiet: bool) -> Result<(), CliError> {
    let output = RenderOutput::choose(args.format, &args.out)?;
    let scale = match (output, args.scale) {
        (RenderOutput::Png, scale) => Some(api::check_png_scale("--scale", scale.unwrap_or(1.0))?),
        (_, None) => None,
        (other, Some(_)) => {
            return Err(CliError::bad_input(format!(
                "--scale sizes a PNG picture; this render is {} (--format png, or --out x.png)",
                other.name()
            )));
        }
    };
    api::check_angle("--azimuth", args.azimuth)?;
    api::check_angle("--elevation", args.elevation)?;
    let layers = api::parse_layers(&args.layers)?;
    let placement = api::Placement::parse(
        args.placement.as_deref(),
        args.turn_deg.as_deref(),
        ["--placement", "--turn-deg"],
    )?;
    if args.up.is_some() && args.mesh.is_none() {
        return Err(CliError::bad_input(
            "--up is the up axis of --mesh; the model's own mesh keeps the one it was trained with",
        ));
    }
    // Timed from the model's loading, which prepares its mesh.
    let started = Instant::now();
    let loaded = load_model_file(&args.model)?;
    let other_mesh;
    let surface = match (&args.mesh, &loaded.surface) {
        (Some(path), _) => {
            other_mesh = Surface::new(
                load_obj(path, &MeshLimits::default())
                    .about(path.display())?
                    .with_up(args.up.unwrap_or_default()),
                SurfaceParams::default(),
            );
            &other_mesh
        }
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
        None => loaded.training_camera.clone(),
    };
    let given_sketch = match &args.sketch {
        Some(path) => Some(
            load_sketch(path, &SketchLimits::default())
                .and_then(|s| s.fit_to_image(camera.image, false))
                .about(path.display())?,
        ),
        None => None,
    };
    let sketch = match (&given_sketch, layers.sketch) {
        (Some(sketch), _) => Some(sketch),
        (None, true) => Some(carried_sketch(&loaded, &camera, &args.model)?),
        (None, false) => None,
    };
    let view = ViewRequest {
        camera: &camera,
        azimuth_deg: args.azimuth,
        elevation_deg: args.elevation,
        layers,
        format: output.drawing(),
        sketch,
        placement,
        training: &loaded.metadata.normalization,
        training_up: loaded.metadata.up_axis,
    };
    let text = render_view(&loaded.model, surface, &view, &CancelFlag::never())?;
    let contents = match scale {
        Some(scale) => api::render_png(&text, scale, "--scale")?,
        None => text.into_bytes(),
    };
    write_output("--out", &args.out, contents)?;
    if !quiet {
        eprintln!(
            "render: {:.1} ms -> {}",
            started.elapsed().as_secs_f64() * 1e3,
            args.out.display()
        );
    }
    Ok(())
}

/// The training sketch `model` (read from `path`) carries, for a `sketch` layer in `camera`;
/// bad input saying why when there is none to draw there.
fn carried_sketch<'a>(
    model: &'a api::LoadedModel,
    camera: &Camera,
    path: &Path,
) -> Result<&'a Sketch, CliError> {
    if let Some(sketch) = model.sketch_in(camera) {
        return Ok(sketch);
    }
    let image = |i: ImageSize| format!("{}×{}", i.width, i.height);
    Err(CliError::bad_input(match &model.sketch {
        None => format!(
            "--layers sketch: {} carries no training sketch (files written before model format \
             version 3 have none): pass --sketch",
            path.display()
        ),
        Some(_) => format!(
            "--layers sketch: the training sketch of {} is in its training camera's {} image, \
             and --camera's is {}: pass --sketch",
            path.display(),
            image(model.training_camera.image),
            image(camera.image)
        ),
    }))
}

/// A model file read with [`api::load_model`]; its errors name the file.
fn load_model_file(path: &Path) -> Result<api::LoadedModel, CliError> {
    api::load_model(&read_input(path, "model")?, &MeshLimits::default()).about(path.display())
}

pub(super) fn eval(args: EvalArgs, quiet: bool) -> Result<(), CliError> {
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

//! The verbs that draw without a model: `contours` (the analytic drawing of a view),
//! `match` (contours to a sketch's strokes), `vectorize` (a picture of a drawing to
//! strokes) and `synth` (a synthetic sketch with its ground truth).

use std::path::{Path, PathBuf};
use std::time::Instant;

use clap::Args;

use super::error::{About, CliError};
use super::{load_camera, out_format, parse_up, to_json_text, write_output};
use crate::api::{self, RenderFormat};
use crate::cancel::CancelFlag;
use crate::geometry::contours::{ContourParams, Contours, extract_contours};
use crate::geometry::surface::{Surface, SurfaceParams};
use crate::io::camera::Camera;
use crate::io::mesh::{MeshLimits, UpAxis, load_obj};
use crate::io::sketch::{SketchLimits, load_sketch, read_limited, vectorize_raster};
use crate::matching::{MatchParams, match_contours};
use crate::render::drawing::{matching_json, matching_svg, stroke_width_for};
use crate::synth::{DeviationField, SynthParams, synthesize};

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
    /// The artist's sketch: SVG, stroke JSON, DifferSketching JSON, or a PNG or JPEG picture
    /// (vectorized), told by its content.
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
    /// lean, mixed; bumps and mixed-bumps, with local features) or a JSON file with the
    /// field's terms.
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

pub(super) fn contours(args: ContoursArgs, quiet: bool) -> Result<(), CliError> {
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

pub(super) fn match_sketch(args: MatchArgs, quiet: bool) -> Result<(), CliError> {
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

pub(super) fn vectorize(args: VectorizeArgs, quiet: bool) -> Result<(), CliError> {
    let format = out_format(&args.out)?;
    let limits = SketchLimits::default();
    let data = read_limited(&args.sketch, &limits).about(args.sketch.display())?;
    let started = Instant::now();
    let (sketch, found) =
        vectorize_raster(&data, &limits, &CancelFlag::never()).about(args.sketch.display())?;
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

pub(super) fn synth(args: SynthArgs, quiet: bool) -> Result<(), CliError> {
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

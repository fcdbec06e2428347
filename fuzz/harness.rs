//! The body of every fuzz target, shared by the `cargo fuzz` targets (`fuzz/fuzz_targets/`)
//! and the stable replay of the regression corpus (`tests/integration/fuzz_regressions.rs`,
//! which includes this file with `#[path]`), so an input replays through exactly the code
//! that found it.
//!
//! Each function feeds untrusted bytes to one reader the way the service and the CLI do,
//! then does the first work a successful parse leads to (mesh preparation, a render), since
//! that is where small inputs have caused large work. Errors are fine; a panic, an abort, a
//! timeout or running out of memory is a finding.

use std::sync::OnceLock;

use glam::DVec3;
use human_perspective::api::{self, RenderFormat, ViewRequest};
use human_perspective::cancel::CancelFlag;
use human_perspective::geometry::contours::ContourParams;
use human_perspective::geometry::procedural::cuboid;
use human_perspective::geometry::resample::resample_polyline;
use human_perspective::geometry::surface::{Surface, SurfaceParams};
use human_perspective::io::camera::{Camera, ImageSize};
use human_perspective::io::mesh::{Mesh, MeshLimits, parse_obj};
use human_perspective::io::sketch::{
    SketchFormat, SketchLimits, parse_sketch, parse_sketch_sniffed,
};
use human_perspective::matching::MatchParams;

/// A fuzz target's body: runs one input, panicking only on a bug.
pub type TargetBody = fn(&[u8]);

/// Every target: its name (the `cargo fuzz` target and the corpus directory) and its body.
pub const TARGETS: &[(&str, TargetBody)] = &[
    ("obj", obj),
    ("sketch_svg", sketch_svg),
    ("sketch_strokes_json", sketch_strokes_json),
    ("sketch_differ_json", sketch_differ_json),
    ("sketch_raster", sketch_raster),
    ("camera_json", camera_json),
    ("train_config", train_config),
    ("hpm", hpm),
];

/// An OBJ upload: parsed with the default limits, then prepared for contour extraction.
pub fn obj(data: &[u8]) {
    if let Ok(mesh) = parse_obj(data, &MeshLimits::default()) {
        let _ = Surface::new(mesh, SurfaceParams::default());
    }
}

/// An SVG sketch, read as SVG and as an upload whose format is sniffed.
pub fn sketch_svg(data: &[u8]) {
    sketch(data, SketchFormat::Svg);
}

/// A stroke-JSON sketch, read as such and sniffed.
pub fn sketch_strokes_json(data: &[u8]) {
    sketch(data, SketchFormat::StrokesJson);
}

/// A DifferSketching sketch, read as such and sniffed.
pub fn sketch_differ_json(data: &[u8]) {
    sketch(data, SketchFormat::DifferSketching);
}

/// A PNG or JPEG sketch (a scan, a photo): decoded, binarized, thinned and traced, as PNG and
/// as JPEG (vectorizing is the same whether the format was named or sniffed: the named one
/// only checks the signature first). The header's size is checked before any pixel is
/// decoded, so a decompression bomb must be refused, not decoded.
///
/// Under a picture limit of 128² pixels (any shape) rather than 40 M: every stage runs the
/// same code at any size (the paper level's tiles are 16 px at least, so a picture this size has
/// 64), and a fuzzer's 16 KB input inflates to megapixels (a second each at the default
/// limits, which held the target at 290 executions a second; 30 ms at 512²).
pub fn sketch_raster(data: &[u8]) {
    let limits = SketchLimits {
        max_raster_pixels: 128 * 128,
        max_raster_decoded_bytes: 1 << 20,
        ..SketchLimits::default()
    };
    parsed(data, SketchFormat::Png, &limits);
    parsed(data, SketchFormat::Jpeg, &limits);
}

/// Reads `data` in `format` and sniffed (the service's uploads), under the default limits.
fn sketch(data: &[u8], format: SketchFormat) {
    let limits = SketchLimits::default();
    parsed(data, format, &limits);
    let _ = parse_sketch_sniffed(data, &limits, &CancelFlag::never());
}

/// Reads `data` in `format`; fits the sketch to its own image (or a 512 px square when it
/// names none), as a job does with its camera's image, and resamples its strokes at the
/// default configuration's stroke spacing, as matching does (`matching::match_contours`):
/// the length a sketch's strokes have decides that work.
fn parsed(data: &[u8], format: SketchFormat, limits: &SketchLimits) {
    if let Ok(sketch) = parse_sketch(data, format, limits) {
        let image = sketch.image.unwrap_or(ImageSize { width: 512, height: 512 });
        if let Ok(sketch) = sketch.fit_to_image(image, false) {
            let spacing_px = ContourParams::default().sample_spacing_norm
                * image.diag_px()
                * MatchParams::default().stroke_spacing_factor;
            for stroke in &sketch.strokes {
                let _ = resample_polyline(&stroke.points_px, spacing_px);
            }
        }
    }
}

/// A camera (an upload's or a render request's), then a render of a unit cube at the origin
/// in that camera: the camera decides how much contour a view takes.
pub fn camera_json(data: &[u8]) {
    let Ok(text) = std::str::from_utf8(data) else { return };
    let Ok(camera) = Camera::from_json_str(text) else { return };
    let Ok(layers) = api::parse_layers("deviated") else { return };
    let view = ViewRequest {
        camera: &camera,
        azimuth_deg: 0.0,
        elevation_deg: 0.0,
        layers,
        format: RenderFormat::Json,
        sketch: None,
        placement: api::Placement::default(),
        training: &cube().mesh.normalization,
        training_up: Default::default(),
    };
    // No model: the "deviation" is the analytic contour itself.
    let _ = api::render_view_with(cube(), &view, &CancelFlag::default(), |contours, _, _| {
        contours.curves.iter().map(|c| c.points_px.iter().copied().map(Some).collect()).collect()
    });
}

/// The unit cube every camera is tried on, prepared once.
fn cube() -> &'static Surface {
    static CUBE: OnceLock<Surface> = OnceLock::new();
    CUBE.get_or_init(|| {
        let box_mesh = cuboid(DVec3::ZERO, DVec3::ONE);
        let mesh =
            Mesh::from_triangles(box_mesh.positions, box_mesh.triangles, &MeshLimits::default())
                .unwrap_or_else(|e| panic!("the unit cube is a valid mesh: {e}"));
        Surface::new(mesh, SurfaceParams::default())
    })
}

/// A training configuration (a job submission's or the CLI's `--config`).
pub fn train_config(data: &[u8]) {
    let _ = api::parse_train_config(data);
}

/// A `.hpm` import: weights, metadata, training camera and embedded mesh (prepared), with
/// the default mesh limits.
pub fn hpm(data: &[u8]) {
    let _ = api::load_model(data, &MeshLimits::default());
}

//! Draws the README gallery from the real meshes in `../shared/data/meshes`:
//! `cargo run --release --example gallery` writes `docs/gallery/*.svg`: the analytic
//! drawings of three real meshes, and a matching of the example scene.

use glam::DVec3;
use human_perspective::geometry::contours::{ContourParams, extract_contours};
use human_perspective::geometry::surface::{Surface, SurfaceParams};
use human_perspective::io::camera::{Camera, ImageSize};
use human_perspective::io::mesh::{MeshLimits, load_obj};
use human_perspective::geometry::procedural::EXAMPLE_CAMERA_JSON;
use human_perspective::matching::{MatchParams, match_contours};
use human_perspective::render::drawing::{contours_svg, matching_svg};
use human_perspective::synth::{DeviationField, SynthParams, synthesize};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    std::fs::create_dir_all("docs/gallery")?;
    let views = [
        ("teapot", DVec3::new(0.6, 0.5, 1.0)),
        ("spot", DVec3::new(-1.0, 0.3, 0.4)),
        ("fandisk", DVec3::new(-0.6, 0.5, 1.0)),
    ];
    for (name, from) in views {
        let mesh = load_obj(format!("../shared/data/meshes/{name}.obj").as_ref(), &MeshLimits::default())?;
        let (center, radius) = mesh.bounding_sphere();
        let camera = Camera::framing(ImageSize { width: 640, height: 640 }, center, radius, from, 35.0)?;
        let surface = Surface::new(mesh, SurfaceParams::default());
        let contours = extract_contours(&surface, &camera, &ContourParams::default());
        std::fs::write(format!("docs/gallery/{name}.svg"), contours_svg(&contours))?;
        println!("docs/gallery/{name}.svg: {} curves", contours.curves.len());
    }
    // The example scene drawn by the synthetic artist, and how `match` reads it.
    let mesh = load_obj("examples/scene.obj".as_ref(), &MeshLimits::default())?;
    let camera = Camera::from_json_str(EXAMPLE_CAMERA_JSON)?;
    let surface = Surface::new(mesh, SurfaceParams::default());
    let contours = extract_contours(&surface, &camera, &ContourParams::default());
    let field = DeviationField::preset("mixed").ok_or("preset")?;
    let synthetic = synthesize(&contours, &camera, &surface.mesh.normalization, &field, &SynthParams::default(), 3);
    let matching = match_contours(&contours, &synthetic.sketch, &MatchParams::default());
    std::fs::write("docs/gallery/example-matching.svg", matching_svg(&contours, &matching))?;
    println!("docs/gallery/example-matching.svg: {} of {} samples matched", matching.matched_count(), contours.sample_count());
    Ok(())
}

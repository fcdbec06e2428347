//! Draws the book's gallery (docs/gallery.md) from the real meshes in `../shared/data/meshes`:
//! `cargo run --release --example gallery` writes `docs/gallery/*.svg`: the analytic
//! drawings of three real meshes, a matching of the example scene, and renders of a model
//! learned from a synthetic sketch of spot (training view, 30° around, on the cow).

use glam::DVec3;
use human_perspective::geometry::contours::extract_default_contours;
use human_perspective::geometry::procedural::EXAMPLE_CAMERA_JSON;
use human_perspective::geometry::surface::{Surface, SurfaceParams};
use human_perspective::io::camera::{Camera, ImageSize};
use human_perspective::io::mesh::{MeshLimits, load_obj};
use human_perspective::matching::{MatchParams, match_contours};
use std::ops::ControlFlow;

use glam::DVec2;
use human_perspective::learning::pipeline::{TrainConfig, train_from_sketch};
use human_perspective::render::drawing::{RenderLayers, contours_svg, deviated_svg, matching_svg};
use human_perspective::render::regularize::{
    curves_only, regularize_with_kept_ranges, render_deviated,
};
use human_perspective::synth::{DeviationField, SynthParams, synthesize};

#[path = "../tests/common/mod.rs"]
mod common;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    std::fs::create_dir_all("docs/gallery")?;
    let views = [
        ("teapot", DVec3::new(0.6, 0.5, 1.0)),
        ("spot", DVec3::new(-1.0, 0.3, 0.4)),
        ("fandisk", DVec3::new(-0.6, 0.5, 1.0)),
    ];
    for (name, from) in views {
        let mesh =
            load_obj(format!("../shared/data/meshes/{name}.obj").as_ref(), &MeshLimits::default())?;
        let (center, radius) = mesh.bounding_sphere();
        let camera =
            Camera::framing(ImageSize { width: 640, height: 640 }, center, radius, from, 35.0)?;
        let surface = Surface::new(mesh, SurfaceParams::default());
        let contours = extract_default_contours(&surface, &camera).unwrap();
        std::fs::write(format!("docs/gallery/{name}.svg"), contours_svg(&contours))?;
        println!("docs/gallery/{name}.svg: {} curves", contours.curves.len());
    }
    // The example scene drawn by the synthetic artist, and how `match` reads it.
    let mesh = load_obj("examples/scene.obj".as_ref(), &MeshLimits::default())?;
    let camera = Camera::from_json_str(EXAMPLE_CAMERA_JSON)?;
    let surface = Surface::new(mesh, SurfaceParams::default());
    let contours = extract_default_contours(&surface, &camera).unwrap();
    let field = DeviationField::preset("mixed").ok_or("preset")?;
    let synthetic = synthesize(
        &contours,
        &camera,
        &surface.mesh.normalization,
        &field,
        &SynthParams::default(),
        3,
    );
    let matching = match_contours(&contours, &synthetic.sketch, &MatchParams::default());
    std::fs::write("docs/gallery/example-matching.svg", matching_svg(&contours, &matching))?;
    println!(
        "docs/gallery/example-matching.svg: {} of {} samples matched",
        matching.matched_count(),
        contours.sample_count()
    );
    learned_gallery()
}

/// A model trained on a synthetic sketch of spot, drawn in its training view (with the
/// sketch), 30° around, and on the cow turned to face like spot (cross-shape).
fn learned_gallery() -> Result<(), Box<dyn std::error::Error>> {
    let image = ImageSize { width: 640, height: 640 };
    let from = DVec3::new(-1.0, 0.3, 0.4);
    let spot = Surface::new(
        load_obj("../shared/data/meshes/spot.obj".as_ref(), &MeshLimits::default())?,
        SurfaceParams::default(),
    );
    let (center, radius) = spot.mesh.bounding_sphere();
    let camera = Camera::framing(image, center, radius, from, 35.0)?;
    let contours = extract_default_contours(&spot, &camera).unwrap();
    let field = DeviationField::preset("mixed").ok_or("preset")?.calibrated(
        &contours,
        &camera,
        &spot.mesh.normalization,
        DeviationField::PAPER_DEVIATION_NORM,
    );
    let sketch = synthesize(
        &contours,
        &camera,
        &spot.mesh.normalization,
        &field,
        &SynthParams::default(),
        5,
    )
    .sketch;
    let trained = train_from_sketch(
        &spot,
        "gallery",
        &camera,
        &sketch,
        &TrainConfig::default(),
        &regularize_with_kept_ranges,
        &mut |_| ControlFlow::Continue(()),
    )?;
    println!("learned spot: alignment ratio {:.3}", trained.metrics.alignment_ratio);
    let strokes: Vec<Vec<DVec2>> = sketch.strokes.iter().map(|s| s.points_px.clone()).collect();
    let draw = |surface: &Surface,
                view: &Camera,
                with_sketch: Option<&[Vec<DVec2>]>,
                name: &str|
     -> std::io::Result<()> {
        let c = extract_default_contours(surface, view).unwrap();
        let deviated =
            curves_only(render_deviated(&trained.model, &c, view, &surface.mesh.normalization));
        let layers = RenderLayers { deviated: true, analytic: true, sketch: with_sketch.is_some() };
        std::fs::write(
            format!("docs/gallery/{name}.svg"),
            deviated_svg(&c, &deviated, with_sketch, &layers),
        )
    };
    draw(&spot, &camera, Some(&strokes), "learned-spot-training-view")?;
    draw(
        &spot,
        &camera.with_view_offset(
            30.0,
            0.0,
            spot.mesh.normalization.center(),
            spot.mesh.up.vector(),
        ),
        None,
        "learned-spot-azimuth-30",
    )?;
    let cow = Surface::new(
        common::turned_mesh("cow", common::COW_TO_SPOT_YAW_DEG),
        SurfaceParams::default(),
    );
    let (center, radius) = cow.mesh.bounding_sphere();
    draw(&cow, &Camera::framing(image, center, radius, from, 35.0)?, None, "learned-spot-on-cow")?;
    println!("docs/gallery/learned-*.svg");
    Ok(())
}

//! Draws the README gallery from the real meshes in `../shared/data/meshes`:
//! `cargo run --release --example gallery` writes `docs/gallery/*.svg`.

use glam::DVec3;
use human_perspective::geometry::contours::{ContourParams, extract_contours};
use human_perspective::geometry::surface::{Surface, SurfaceParams};
use human_perspective::io::camera::{Camera, ImageSize};
use human_perspective::io::mesh::{MeshLimits, load_obj};
use human_perspective::render::drawing::contours_svg;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    std::fs::create_dir_all("docs/gallery")?;
    let views = [
        ("teapot", DVec3::new(0.6, 0.5, 1.0)),
        ("spot", DVec3::new(-1.0, 0.3, 0.4)),
        ("fandisk", DVec3::new(-0.6, 0.5, 1.0)),
    ];
    for (name, from) in views {
        let mesh = load_obj(format!("../shared/data/meshes/{name}.obj").as_ref(), &MeshLimits::default())?;
        let (lo, hi) = mesh.bounds();
        let camera = Camera::framing(ImageSize { width: 640, height: 640 }, (lo + hi) * 0.5, (hi - lo).length() * 0.5, from, 35.0)?;
        let surface = Surface::new(mesh, SurfaceParams::default());
        let contours = extract_contours(&surface, &camera, &ContourParams::default());
        std::fs::write(format!("docs/gallery/{name}.svg"), contours_svg(&contours))?;
        println!("docs/gallery/{name}.svg: {} curves", contours.curves.len());
    }
    Ok(())
}

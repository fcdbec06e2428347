//! Regenerates the example inputs in `examples/` (scene, camera, a second shape):
//! `cargo run --release --example make_examples`. The sketch is `human-perspective synth`'s.
//! A test (`tests/integration/examples.rs`) checks that the committed files match this output.

use human_perspective::geometry::procedural::{EXAMPLE_CAMERA_JSON, example_scene, example_torus};
use human_perspective::io::mesh::write_obj;

fn main() -> std::io::Result<()> {
    let scene = example_scene();
    let mut obj = Vec::new();
    write_obj(&scene.positions, &scene.triangles, &mut obj)?;
    std::fs::write("examples/scene.obj", obj)?;
    let torus = example_torus();
    let mut obj = Vec::new();
    write_obj(&torus.positions, &torus.triangles, &mut obj)?;
    std::fs::write("examples/torus.obj", obj)?;
    std::fs::write("examples/camera.json", EXAMPLE_CAMERA_JSON)?;
    Ok(())
}

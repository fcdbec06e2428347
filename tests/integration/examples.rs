//! The example inputs (`examples/`) are made by the project: the committed files equal what
//! `cargo run --example make_examples` writes, and the example draws a sensible picture.

use human_perspective::geometry::contours::extract_default_contours;
use human_perspective::geometry::procedural::{EXAMPLE_CAMERA_JSON, example_scene, example_torus};
use human_perspective::geometry::surface::{Surface, SurfaceParams};
use human_perspective::io::camera::Camera;
use human_perspective::io::mesh::{MeshLimits, load_obj, write_obj};

#[test]
fn committed_example_inputs_match_the_generator() {
    let root = env!("CARGO_MANIFEST_DIR");
    let scene = example_scene();
    let mut obj = Vec::new();
    write_obj(&scene.positions, &scene.triangles, &mut obj).unwrap();
    let committed = std::fs::read(format!("{root}/examples/scene.obj")).unwrap();
    assert!(
        committed == obj,
        "examples/scene.obj is stale: run `cargo run --release --example make_examples`"
    );
    let torus = example_torus();
    let mut obj = Vec::new();
    write_obj(&torus.positions, &torus.triangles, &mut obj).unwrap();
    let committed = std::fs::read(format!("{root}/examples/torus.obj")).unwrap();
    assert!(
        committed == obj,
        "examples/torus.obj is stale: run `cargo run --release --example make_examples`"
    );
    let camera = std::fs::read_to_string(format!("{root}/examples/camera.json")).unwrap();
    assert_eq!(camera, EXAMPLE_CAMERA_JSON);
}

#[test]
fn example_scene_draws_torus_ball_and_box() {
    let root = env!("CARGO_MANIFEST_DIR");
    let mesh =
        load_obj(format!("{root}/examples/scene.obj").as_ref(), &MeshLimits::default()).unwrap();
    let camera = Camera::from_json_str(EXAMPLE_CAMERA_JSON).unwrap();
    let drawing =
        extract_default_contours(&Surface::new(mesh, SurfaceParams::default()), &camera).unwrap();
    use human_perspective::geometry::contours::CurveKind::*;
    let count = |k| drawing.curves.iter().filter(|c| c.kind == k).count();
    // Torus outer and inner outline, ball, the box's outline edges; three box creases at
    // its front corner; no boundaries on closed parts.
    assert!(count(Silhouette) >= 4, "{} silhouettes", count(Silhouette));
    assert_eq!(count(Crease), 3, "the box's front corner has three creases");
    assert_eq!(count(Boundary), 0);
}

/// `examples/sketch.svg` (the studio's and the clients' example sketch) is what the synthetic
/// artist draws of the example scene with its defaults, so it can be made again.
#[test]
fn committed_example_sketch_is_the_synthetic_artists() {
    let root = env!("CARGO_MANIFEST_DIR");
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("sketch.svg");
    let status = std::process::Command::new(env!("CARGO_BIN_EXE_human-perspective"))
        .args(["synth", "--quiet", "--mesh", &format!("{root}/examples/scene.obj")])
        .args(["--camera", &format!("{root}/examples/camera.json"), "--out"])
        .arg(&out)
        .status()
        .unwrap();
    assert!(status.success(), "synth ran");
    assert!(
        std::fs::read(&out).unwrap()
            == std::fs::read(format!("{root}/examples/sketch.svg")).unwrap(),
        "examples/sketch.svg is stale: human-perspective synth --mesh examples/scene.obj \
         --camera examples/camera.json --out examples/sketch.svg"
    );
}

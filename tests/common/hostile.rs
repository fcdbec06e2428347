//! Small hostile inputs of issue 11 (each a few hundred bytes to a few hundred KB that used
//! to make the library do unbounded work), shared by the CLI tests (`tests/integration/`)
//! and the server's (`tests/service/budgets.rs`, by `#[path]`).

#![allow(dead_code)]

use human_perspective::io::camera::Camera;
use human_perspective::io::mesh::{MeshLimits, parse_obj};
use human_perspective::learning::mlp::MlpConfig;
use human_perspective::learning::model::DeviationModel;
use human_perspective::learning::model_file::{
    FORMAT_VERSION, ModelMetadata, sha256_hex, write_model,
};
use serde_json::json;

/// 3 vertices and `copies` copies of `f 1 2 3` (the issue's 240 KB file at 30 000).
pub fn duplicate_faces_obj(copies: usize) -> String {
    let mut obj = String::from("v 0 0 0\nv 1 0 0\nv 0 1 0\n");
    obj.push_str(&"f 1 2 3\n".repeat(copies));
    obj
}

/// `count` distinct triangles sharing the edge (0,0,0)–(0,0,1): a non-manifold fan that
/// hashing does not remove.
pub fn fan_obj(count: usize) -> String {
    let mut obj = String::from("v 0 0 0\nv 0 0 1\n");
    for k in 0..count {
        let a = k as f64 * std::f64::consts::TAU / count as f64;
        obj.push_str(&format!("v {} {} 0.5\n", a.cos(), a.sin()));
    }
    for k in 0..count {
        obj.push_str(&format!("f 1 2 {}\n", k + 3));
    }
    obj
}

/// `count` distinct triangles with the same centroid (the origin) and the same bounding box
/// size: `(p, z − p, −z)` for `p` around a circle. A BVH builder that splits by centroid
/// cannot separate them.
pub fn same_centroid_obj(count: usize) -> String {
    let mut obj = String::from("v 0 0 -1\n");
    for k in 0..count {
        let a = k as f64 * std::f64::consts::TAU / count as f64;
        let (x, y) = (a.cos(), a.sin());
        obj.push_str(&format!("v {x} {y} 0\nv {} {} 1\n", -x, -y));
    }
    for k in 0..count {
        obj.push_str(&format!("f {} {} 1\n", 2 * k + 2, 2 * k + 3));
    }
    obj
}

/// `count` copies of one triangle, each with its own vertices moved by a tiny, growing offset
/// (above the weld distance): nearly identical, so hashing keeps them all.
pub fn near_duplicates_obj(count: usize) -> String {
    let mut obj = String::new();
    for k in 0..count {
        let e = k as f64 * 1e-5;
        obj.push_str(&format!("v {e} 0 0\nv {} {e} 0\nv 0 {} {e}\n", 1.0 + e, 1.0 + e));
    }
    for k in 0..count {
        obj.push_str(&format!("f {} {} {}\n", 3 * k + 1, 3 * k + 2, 3 * k + 3));
    }
    obj
}

/// One triangle with ±1e6 coordinates.
pub const HUGE_TRIANGLE_OBJ: &str = "v -1e6 -1e6 0\nv 1e6 -1e6 0\nv 0 1e6 1e6\nf 1 2 3\n";

/// SVG path `M 0 0` then `c 1e6 1e6 -1e6 -1e6 1 1` `repeats` times (the issue's 120 KB file
/// at 5 000), in a 512² image.
pub fn far_cubics_svg(repeats: usize) -> String {
    format!(
        concat!(
            r#"<svg xmlns="http://www.w3.org/2000/svg" width="512" height="512">"#,
            r#"<path d="M 0 0 {}" stroke="black" fill="none"/></svg>"#
        ),
        "c 1e6 1e6 -1e6 -1e6 1 1 ".repeat(repeats)
    )
}

/// The issue's 198-byte SVG: a quadratic with a control point at 9e6.
pub const FAR_QUAD_SVG: &str = concat!(
    r#"<svg xmlns="http://www.w3.org/2000/svg" width="512" height="512">"#,
    r#"<path d="M 0 0 Q 9e6 9e6 0 0 T 1 1 T 2 2" stroke="black" fill="none"/></svg>"#
);

/// Stroke JSON in a 512² image whose second stroke has a point far outside it.
pub fn far_points_json() -> String {
    json!({
        "image": { "width": 512, "height": 512 },
        "strokes": [
            { "points": [[10, 10], [20, 20]] },
            { "points": [[10, 10], [9e6, 9e6], [20, 20]] }
        ]
    })
    .to_string()
}

/// A small (2 × 16) model file of the mesh `obj` trained from `camera`, written with
/// `change` applied to its metadata and embedded mesh: the bad `.hpm` files of the issue.
pub fn model_file_bytes(
    obj: Vec<u8>,
    camera: &Camera,
    change: impl FnOnce(&mut ModelMetadata, &mut Option<Vec<u8>>),
) -> Vec<u8> {
    let mlp = MlpConfig { hidden_layers: 2, width: 16, ..MlpConfig::default() };
    let mesh = parse_obj(&obj, &MeshLimits::default()).unwrap();
    let mut metadata = ModelMetadata {
        format_version: FORMAT_VERSION,
        crate_version: "test".into(),
        mlp,
        normalization: mesh.normalization,
        up_axis: Default::default(),
        training_camera: camera.to_json(),
        mesh_id: sha256_hex(&obj),
        config: json!({}),
        metrics: json!({}),
        camera_fit: None,
        other_views: Vec::new(),
        warnings: Vec::new(),
    };
    let mut embedded = Some(obj);
    change(&mut metadata, &mut embedded);
    write_model(&DeviationModel::new(mlp, 1), &metadata, embedded.as_deref(), None).unwrap()
}

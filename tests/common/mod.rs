//! Helpers shared by the integration tests: real meshes, framed cameras, and an
//! independent brute-force ray caster (no BVH, f64) to check visibility against.
#![allow(dead_code)]

use glam::{DVec2, DVec3};
use human_perspective::geometry::contours::{Contours, CurveKind};
use human_perspective::geometry::metrics::chamfer;
use human_perspective::geometry::surface::{Surface, SurfaceParams};
use human_perspective::io::camera::{Camera, Eye, ImageSize};
use human_perspective::io::mesh::{Mesh, MeshLimits, Normalization, load_obj};
use human_perspective::learning::model::DeviationModel;
use human_perspective::render::drawing::contours_svg;
use human_perspective::render::regularize::{curves_only, render_deviated};
use human_perspective::synth::DeviationField;

pub const MESHES: [&str; 6] = ["spot", "teapot", "fandisk", "cow", "suzanne", "stanford-bunny"];

pub fn mesh_path(name: &str) -> String {
    format!("{}/../shared/data/meshes/{name}.obj", env!("CARGO_MANIFEST_DIR"))
}

pub fn load_mesh(name: &str) -> Mesh {
    load_obj(mesh_path(name).as_ref(), &MeshLimits::default())
        .unwrap_or_else(|e| panic!("{name}: {e}"))
}

pub fn surface(name: &str) -> Surface {
    Surface::new(load_mesh(name), SurfaceParams::default())
}

/// How close a model comes to the synthetic artist in one view (novel views, cross-shape):
/// chamfer(model's regularized render, true-field drawing) / chamfer(analytic, true-field
/// drawing), NaN if a drawing is empty; and the render, for further measures.
pub fn ratio_to_truth(
    model: &DeviationModel,
    field: &DeviationField,
    contours: &Contours,
    view: &Camera,
    norm: &Normalization,
) -> (f64, Vec<Vec<DVec2>>) {
    let (l, diag) = (contours.spacing_px, view.diag_px());
    let truth = field.drawing(contours, view, norm);
    let render = curves_only(render_deviated(model, contours, view, norm));
    let ratio = chamfer(&render, &truth, l, diag).unwrap_or(f64::NAN)
        / chamfer(&contours.polylines(), &truth, l, diag).unwrap_or(f64::NAN);
    (ratio, render)
}

/// A real mesh turned `yaw_deg` about the vertical axis (cleaned again).
pub fn turned_mesh(name: &str, yaw_deg: f64) -> Mesh {
    let mesh = load_mesh(name);
    let turn = glam::DQuat::from_rotation_y(yaw_deg.to_radians());
    Mesh::from_triangles(
        mesh.positions.iter().map(|p| turn * *p).collect(),
        mesh.triangles,
        &MeshLimits::default(),
    )
    .unwrap_or_else(|e| panic!("{name}: {e}"))
}

/// The cow's file faces +x where spot's faces +z: cross-shape renders turn it by this much
/// so both face the same way, as a user aligns the shapes they draw with one model.
pub const COW_TO_SPOT_YAW_DEG: f64 = 90.0;

pub const SQUARE_1024: ImageSize = ImageSize { width: 1024, height: 1024 };

/// A camera framing the mesh's bounding sphere from direction `from`.
pub fn framed(mesh: &Mesh, image: ImageSize, from: DVec3) -> Camera {
    let (center, radius) = mesh.bounding_sphere();
    Camera::framing(image, center, radius, from, 35.0).unwrap()
}

/// A handful of generic view directions around the object.
pub fn view_directions() -> Vec<DVec3> {
    vec![
        DVec3::new(0.6, 0.4, 1.0),
        DVec3::new(-1.0, 0.3, 0.4),
        DVec3::new(0.2, 0.9, -1.0),
        DVec3::new(1.0, -0.3, -0.5),
    ]
}

/// Writes an SVG for people to look at under `target/test-output/`.
pub fn write_svg(name: &str, contours: &Contours) {
    let dir = format!("{}/target/test-output", env!("CARGO_MANIFEST_DIR"));
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(format!("{dir}/{name}.svg"), contours_svg(contours)).unwrap();
}

/// Möller–Trumbore in f64; the ray parameter of the hit, if any.
pub fn ray_triangle(origin: DVec3, dir: DVec3, [a, b, c]: [DVec3; 3]) -> Option<f64> {
    let (e1, e2) = (b - a, c - a);
    let p = dir.cross(e2);
    let det = e1.dot(p);
    if det.abs() < 1e-15 {
        return None;
    }
    let inv = 1.0 / det;
    let s = origin - a;
    let u = s.dot(p) * inv;
    if !(0.0..=1.0).contains(&u) {
        return None;
    }
    let q = s.cross(e1);
    let v = dir.dot(q) * inv;
    if v < 0.0 || u + v > 1.0 {
        return None;
    }
    let t = e2.dot(q) * inv;
    (t > 0.0).then_some(t)
}

/// Distance from a point to a triangle.
pub fn point_triangle_distance(p: DVec3, [a, b, c]: [DVec3; 3]) -> f64 {
    let n = (b - a).cross(c - a);
    let n_len = n.length();
    if n_len > 0.0 {
        let n = n / n_len;
        let q = p - n * n.dot(p - a);
        // Inside test with barycentric signs.
        let inside =
            [(a, b), (b, c), (c, a)].iter().all(|&(u, v)| (v - u).cross(q - u).dot(n) >= -1e-15);
        if inside {
            return (p - q).length();
        }
    }
    let seg = |u: DVec3, v: DVec3| {
        let d = v - u;
        let t = if d.length_squared() > 0.0 {
            ((p - u).dot(d) / d.length_squared()).clamp(0.0, 1.0)
        } else {
            0.0
        };
        (u + d * t).distance(p)
    };
    seg(a, b).min(seg(b, c)).min(seg(c, a))
}

/// How far in front of `point` (world units) the nearest other surface crossing the line
/// of sight lies; 0 if none. Triangles the point lies on are skipped.
pub fn occluder_gap(mesh: &Mesh, eye: Eye, point: DVec3) -> f64 {
    let diag = mesh.bbox_diagonal();
    let (origin, dir, dist) = match eye {
        Eye::Point(e) => ((e), (point - e).normalize(), (point - e).length()),
        Eye::Direction(d) => (point - d * 10.0 * diag, d, 10.0 * diag),
    };
    let mut gap: f64 = 0.0;
    for t in &mesh.triangles {
        let tri = t.map(|i| mesh.positions[i as usize]);
        if point_triangle_distance(point, tri) < 1e-9 * diag {
            continue;
        }
        if let Some(hit) = ray_triangle(origin, dir, tri)
            && hit < dist
        {
            gap = gap.max(dist - hit);
        }
    }
    gap
}

/// The drawing's samples that have a surface clearly in front of them, by an independent
/// brute-force ray caster (f64, no BVH), each with its occluder gap over the mesh diagonal.
/// A polygonal mesh only approximates the smooth surface whose contours we draw: at a
/// contour the line of sight grazes the surface, and the polygons around the sample may
/// cross it within about a face of the sample. "Clearly" is therefore three times the
/// longest edge of the faces under the sample on silhouettes, and 1e-4 of the mesh size on
/// creases and boundaries, where the line of sight does not graze. Samples within half a
/// pixel of an occluder's outline are tolerated.
pub fn hidden_samples(mesh: &Mesh, camera: &Camera, drawing: &Contours) -> Vec<(f64, DVec3)> {
    let diag = mesh.bbox_diagonal();
    let eye = camera.eye();
    let mut hidden = Vec::new();
    for (kind, p) in drawing.curves.iter().flat_map(|c| c.points3d.iter().map(|p| (c.kind, p))) {
        let under: Vec<[DVec3; 3]> = mesh
            .triangles
            .iter()
            .map(|t| t.map(|i| mesh.positions[i as usize]))
            .filter(|&tri| point_triangle_distance(*p, tri) < 1e-9 * diag)
            .collect();
        let threshold = if kind == CurveKind::Silhouette {
            3.0 * under
                .iter()
                .map(|[a, b, c]| a.distance(*b).max(b.distance(*c)).max(c.distance(*a)))
                .fold(0.0, f64::max)
        } else {
            1e-4 * diag
        };
        let gap = occluder_gap(mesh, eye, *p);
        // Samples within half a pixel of the occluder's outline are at the end of a visible
        // run; they count as hidden only if a half-pixel shift keeps them so.
        if gap > threshold
            && half_pixel_shifts(camera, *p).iter().all(|&q| occluder_gap(mesh, eye, q) > threshold)
        {
            hidden.push((gap / diag, *p));
        }
    }
    hidden
}

/// Points at the same depth as `p` whose images are `p`'s shifted by half a pixel.
pub fn half_pixel_shifts(camera: &Camera, p: DVec3) -> Vec<DVec3> {
    let c = camera.matrix();
    let clip = c * p.extend(1.0);
    let ndc = clip.truncate() / clip.w;
    let (dx, dy) = (1.0 / camera.image.width as f64, 1.0 / camera.image.height as f64);
    let inverse = c.inverse();
    [(dx, 0.0), (-dx, 0.0), (0.0, dy), (0.0, -dy)]
        .iter()
        .map(|&(x, y)| {
            let w = inverse * (ndc + DVec3::new(x, y, 0.0)).extend(1.0);
            w.truncate() / w.w
        })
        .collect()
}

pub fn dist_point_segment(p: DVec2, a: DVec2, b: DVec2) -> f64 {
    let d = b - a;
    let t = if d.length_squared() > 0.0 {
        ((p - a).dot(d) / d.length_squared()).clamp(0.0, 1.0)
    } else {
        0.0
    };
    (a + d * t).distance(p)
}

/// Distance from `p` to the nearest polyline segment of any curve.
pub fn dist_to_drawing(p: DVec2, contours: &Contours) -> f64 {
    contours
        .curves
        .iter()
        .flat_map(|c| c.points_px.windows(2).map(|w| dist_point_segment(p, w[0], w[1])))
        .fold(f64::INFINITY, f64::min)
}

/// A report's comma-separated list argument (`--meshes spot,cow`), or `default`.
/// `patch` merged into `base`, object by object (a report's `--config`-style override: a
/// value in `patch`, `null` included, replaces the one in `base`).
pub fn merge_json(base: &mut serde_json::Value, patch: serde_json::Value) {
    match (base, patch) {
        (serde_json::Value::Object(b), serde_json::Value::Object(p)) => {
            for (k, v) in p {
                merge_json(b.entry(k).or_insert(serde_json::Value::Null), v);
            }
        }
        (b, p) => *b = p,
    }
}

pub fn list_arg(args: &[String], name: &str, default: &[&str]) -> Vec<String> {
    args.iter()
        .position(|a| a == name)
        .and_then(|i| args.get(i + 1))
        .map(|v| v.split(',').map(String::from).collect())
        .unwrap_or_else(|| default.iter().map(|s| s.to_string()).collect())
}

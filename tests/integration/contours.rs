//! Contour extraction on real and procedural meshes: visibility, analytic shapes,
//! 3D sample points, smoothness, spacing and plausibility (issue: foundation, item 6).

use crate::common;

use common::*;
use glam::{DVec2, DVec3};
use human_perspective::cancel::CancelFlag;
use human_perspective::geometry::contours::{
    ContourParams, Contours, CurveKind, extract_contours, extract_default_contours,
};
use human_perspective::geometry::metrics::{short_curve_share, silhouette_coverage};
use human_perspective::geometry::procedural::{TriangleMesh, cuboid, icosphere};
use human_perspective::geometry::resample::turning_angles;
use human_perspective::geometry::surface::EdgeClass;
use human_perspective::geometry::surface::{Surface, SurfaceParams};
use human_perspective::io::camera::{Camera, Eye, ImageSize};
use human_perspective::io::mesh::{Mesh, MeshLimits};
use serde_json::json;

fn surface_of(m: &TriangleMesh) -> Surface {
    Surface::new(
        Mesh::from_triangles(m.positions.clone(), m.triangles.clone(), &MeshLimits::default())
            .unwrap(),
        SurfaceParams::default(),
    )
}

fn contours(surface: &Surface, camera: &Camera) -> Contours {
    extract_default_contours(surface, camera).unwrap()
}

/// No output sample has a surface clearly in front of it, by the independent brute-force
/// check of [`hidden_samples`].
#[test]
fn no_hidden_sample_is_kept_on_real_meshes() {
    for name in ["spot", "teapot", "fandisk", "cow", "suzanne"] {
        let surface = surface(name);
        for (v, from) in view_directions().into_iter().enumerate() {
            let camera = framed(&surface.mesh, SQUARE_1024, from);
            let drawing = contours(&surface, &camera);
            write_svg(&format!("visibility-{name}-{v}"), &drawing);
            let hidden = hidden_samples(&surface.mesh, &camera, &drawing);
            assert!(
                hidden.is_empty(),
                "{name} view {v}: {} of {} samples hidden, e.g. {:?}",
                hidden.len(),
                drawing.sample_count(),
                &hidden[..hidden.len().min(3)]
            );
        }
    }
}

/// The drawing before cleanup (issue 13's "before"): every crease over the angle, no
/// visibility hysteresis, no joining, no fragment dropped.
fn uncleaned(name: &str) -> (Surface, ContourParams) {
    let surface = Surface::new(load_mesh(name), SurfaceParams::default().every_sharp_edge());
    (surface, ContourParams::default().without_cleanup())
}

/// Issue 13's measure of a clean drawing, in 4 views of every shipped mesh: at most 10%
/// fragments (curves shorter than 5·l), fandisk and teapot no more fragments than before, and
/// the outline of the surface drawn (suzanne's subdivided) covered (≥ 0.98); and issue 29's:
/// the outline of the mesh as loaded covered as well (≥ 0.98; suzanne's subdivided surface
/// lies on its facets, where Loop's alone left 0.77–0.88 of it).
#[test]
fn shipped_meshes_draw_clean_outlines_without_fragments() {
    for name in MESHES {
        let input = load_mesh(name);
        let cleaned = surface(name);
        let (raw, raw_params) = uncleaned(name);
        for (v, from) in view_directions().into_iter().enumerate() {
            let camera = framed(&cleaned.mesh, SQUARE_1024, from);
            let drawing = contours(&cleaned, &camera);
            let before =
                extract_contours(&raw, &camera, &raw_params, &CancelFlag::never()).unwrap();
            let (share, share_before) =
                (short_curve_share(&drawing, 5.0), short_curve_share(&before, 5.0));
            assert!(share <= 0.10, "{name} view {v}: {share:.3} (before {share_before:.3})");
            if ["fandisk", "teapot"].contains(&name) {
                let fragments =
                    |d: &Contours| (short_curve_share(d, 5.0) * d.curves.len() as f64).round();
                assert!(
                    fragments(&drawing) <= fragments(&before),
                    "{name} view {v}: more fragments"
                );
            }
            let coverage =
                silhouette_coverage(&cleaned.mesh, &camera, &drawing, drawing.spacing_px).unwrap();
            assert!(coverage >= 0.98, "{name} view {v}: silhouette coverage {coverage:.3}");
            let input_coverage =
                silhouette_coverage(&input, &camera, &drawing, drawing.spacing_px).unwrap();
            assert!(
                input_coverage >= 0.98,
                "{name} view {v}: the input mesh's outline covered {input_coverage:.3}"
            );
        }
    }
}

/// Fandisk keeps its creases: the crease test smooths the faceting of coarse smooth meshes,
/// not real folds.
#[test]
fn fandisk_keeps_every_crease_and_the_cow_loses_its_faceting() {
    let creases = |name: &str, params: SurfaceParams| {
        Surface::new(load_mesh(name), params)
            .edges
            .iter()
            .filter(|e| e.class == EdgeClass::Sharp)
            .count()
    };
    let all = SurfaceParams::default().every_sharp_edge();
    let (fandisk, fandisk_all) =
        (creases("fandisk", SurfaceParams::default()), creases("fandisk", all));
    assert!(
        fandisk as f64 >= 0.97 * fandisk_all as f64,
        "fandisk: {fandisk} of {fandisk_all} creases kept"
    );
    let (cow, cow_all) = (creases("cow", SurfaceParams::default()), creases("cow", all));
    assert!(
        (cow as f64) < 0.75 * cow_all as f64,
        "cow: {cow} of {cow_all} faceting edges kept as creases"
    );
}

/// Two spheres, the near one hiding part of the far one: the far sphere's contour keeps
/// exactly its samples outside the near sphere's image disk (T-junctions at the right place).
#[test]
fn sphere_hiding_part_of_another_sphere_cuts_its_contour_at_the_occluding_contour() {
    check_two_spheres(
        "sphere-occlusion",
        (DVec3::new(0.6, 0.3, 1.5), 0.7),
        (DVec3::new(-0.3, 0.0, -1.0), 1.2),
        5,
    );
}

fn check_two_spheres(
    name: &str,
    (near_c, near_r): (DVec3, f64),
    (far_c, far_r): (DVec3, f64),
    subdivisions: u32,
) {
    let mut scene = icosphere(near_c, near_r, subdivisions);
    scene.append(&icosphere(far_c, far_r, subdivisions));
    let surface = surface_of(&scene);
    let image = ImageSize { width: 800, height: 800 };
    let eye = DVec3::new(0.0, 0.0, 8.0);
    let camera = Camera::look_at(image, eye, DVec3::ZERO, DVec3::Y, 30.0).unwrap();
    let drawing = contours(&surface, &camera);
    write_svg(name, &drawing);
    // The near sphere's image is bounded by its drawn contour: a closed loop. Its inside
    // test uses the exact cone of tangent rays instead: a pixel ray is inside the disk iff
    // its angle to the sphere centre is below asin(R/d).
    let inside_near = |p: DVec3| -> f64 {
        let (to_p, to_c) = ((p - eye).normalize(), near_c - eye);
        let cone = (near_r / to_c.length()).asin();
        cone - to_p.angle_between(to_c.normalize())
    };
    let px_per_radian = 0.5 * image.height as f64 / (15f64.to_radians()).tan();
    let mut far_samples = 0;
    for c in &drawing.curves {
        for p in &c.points3d {
            if p.distance(far_c) < far_r * 1.01 {
                far_samples += 1;
                let inside_px = inside_near(*p) * px_per_radian;
                assert!(
                    inside_px < 0.5,
                    "{name}: far-sphere sample {p} is {inside_px:.2} px inside the near sphere's disk"
                );
            }
        }
    }
    // The far contour is cut into one open curve ending on the near sphere's outline.
    let far: Vec<_> =
        drawing.curves.iter().filter(|c| c.points3d[0].distance(far_c) < far_r * 1.01).collect();
    assert_eq!(far.len(), 1, "the far sphere's contour is one curve");
    assert!(!far[0].closed);
    for end in [far[0].points3d[0], *far[0].points3d.last().unwrap()] {
        let off_px = inside_near(end) * px_per_radian;
        assert!(off_px.abs() < 1.0, "curve end {off_px:.2} px from the occluding contour");
    }
    // And nothing visible was dropped: its arc outside the disk has the expected length.
    let length = human_perspective::geometry::resample::ArcLength::new(&far[0].points_px).total();
    assert!(
        far_samples > 100 && length > 0.5 * std::f64::consts::TAU * 100.0,
        "far contour too short: {length:.0} px"
    );
}

/// A small box in front of a large one: the large box's drawing loses exactly the part
/// behind the small box's projection, and its edges are split where they pass behind it.
#[test]
fn box_hiding_part_of_another_drops_exactly_the_hidden_part() {
    let back = cuboid(DVec3::new(0.0, 0.0, 0.0), DVec3::new(2.0, 2.0, 2.0));
    let front = cuboid(DVec3::new(0.9, 0.6, 3.0), DVec3::new(1.0, 1.0, 1.0));
    let mut scene = back.clone();
    scene.append(&front);
    let surface = surface_of(&scene);
    let camera = Camera::look_at(
        ImageSize { width: 800, height: 600 },
        DVec3::new(3.0, 2.5, 9.0),
        DVec3::ZERO,
        DVec3::Y,
        35.0,
    )
    .unwrap();
    let drawing = contours(&surface, &camera);
    write_svg("box-occlusion", &drawing);

    // The front box's silhouette in the image: convex hull of its projected corners.
    let hull = convex_hull(front.positions.iter().map(|&p| camera.project(p).unwrap()).collect());
    let signed_inside = |p: DVec2| -> f64 {
        // Positive inside the hull: min distance to its edges, negated outside.
        let n = hull.len();
        let mut inside = true;
        let mut d = f64::INFINITY;
        for i in 0..n {
            let (a, b) = (hull[i], hull[(i + 1) % n]);
            if (b - a).perp_dot(p - a) < 0.0 {
                inside = false;
            }
            d = d.min(dist_point_segment(p, a, b));
        }
        if inside { d } else { -d }
    };
    let on_back = |p: DVec3| p.z < 1.5;

    // 1. No sample of the back box lies inside the front box's projection.
    for c in &drawing.curves {
        for (p2, p3) in c.points_px.iter().zip(&c.points3d) {
            if on_back(*p3) {
                assert!(signed_inside(*p2) < 0.5, "back-box sample {p2:?} is behind the front box");
            }
        }
    }
    // 2. Every point of the back box's visible-in-isolation edges that lies clearly outside
    //    the front box's projection is drawn.
    let eye = match camera.eye() {
        Eye::Point(e) => e,
        Eye::Direction(_) => unreachable!(),
    };
    let mut checked = 0;
    for (a, b) in visible_box_edges(&back, eye) {
        for k in 0..=100 {
            let p = a.lerp(b, k as f64 / 100.0);
            let px = camera.project(p).unwrap();
            if signed_inside(px) < -2.0 {
                checked += 1;
                assert!(
                    dist_to_drawing(px, &drawing) < 0.5,
                    "visible point {px:?} of the back box was dropped"
                );
            }
        }
    }
    assert!(checked > 500, "the scene should leave most of the back box visible ({checked})");
    // 3. Curve ends of the back box either sit at a box corner or on the front box's outline.
    let corners: Vec<DVec2> = back.positions.iter().map(|&p| camera.project(p).unwrap()).collect();
    let mut cut_ends = 0;
    for c in drawing.curves.iter().filter(|c| on_back(c.points3d[0])) {
        for end in [c.points_px[0], *c.points_px.last().unwrap()] {
            let at_corner = corners.iter().any(|q| q.distance(end) < 0.5);
            let on_outline = signed_inside(end).abs() < 1.0;
            assert!(at_corner || on_outline, "back-box curve ends in the open at {end:?}");
            cut_ends += usize::from(on_outline && !at_corner);
        }
    }
    assert!(
        cut_ends >= 2,
        "edges passing behind the front box must be split there ({cut_ends} cut ends)"
    );
}

fn convex_hull(mut pts: Vec<DVec2>) -> Vec<DVec2> {
    pts.sort_by(|a, b| a.x.total_cmp(&b.x).then(a.y.total_cmp(&b.y)));
    let cross = |o: DVec2, a: DVec2, b: DVec2| (a - o).perp_dot(b - o);
    let mut lower: Vec<DVec2> = Vec::new();
    for &p in &pts {
        while lower.len() >= 2 && cross(lower[lower.len() - 2], lower[lower.len() - 1], p) <= 0.0 {
            lower.pop();
        }
        lower.push(p);
    }
    let mut upper: Vec<DVec2> = Vec::new();
    for &p in pts.iter().rev() {
        while upper.len() >= 2 && cross(upper[upper.len() - 2], upper[upper.len() - 1], p) <= 0.0 {
            upper.pop();
        }
        upper.push(p);
    }
    lower.pop();
    upper.pop();
    lower.extend(upper);
    lower
}

/// Edges of a convex box with at least one front-facing side: exactly its visible edges.
fn visible_box_edges(m: &TriangleMesh, eye: DVec3) -> Vec<(DVec3, DVec3)> {
    let center = m.positions.iter().copied().sum::<DVec3>() / m.positions.len() as f64;
    let mut out = Vec::new();
    for i in 0..8 {
        for j in (i + 1)..8 {
            let (a, b) = (m.positions[i], m.positions[j]);
            // Box edges differ in exactly one coordinate.
            let d = b - a;
            let axes = [d.x, d.y, d.z].iter().filter(|x| x.abs() > 1e-12).count();
            if axes != 1 {
                continue;
            }
            // The two side faces of the edge have outward normals along the other two axes.
            let mid = (a + b) * 0.5;
            let off = mid - center;
            let mut normals = Vec::new();
            for (axis, unit) in [DVec3::X, DVec3::Y, DVec3::Z].into_iter().enumerate() {
                if [d.x, d.y, d.z][axis].abs() < 1e-12 {
                    normals.push(unit * off.dot(unit).signum());
                }
            }
            let front = normals.iter().any(|n| n.dot(mid - eye) < 0.0);
            if front {
                out.push((a, b));
            }
        }
    }
    out
}

/// Perspective: a sphere centred on the optical axis has a circular contour whose radius
/// follows from the cone of tangent rays, `r = f·tan(asin(R/d))` with `f = (H/2)/tan(fov/2)`.
#[test]
fn sphere_contour_is_a_circle_of_the_predicted_radius_in_perspective() {
    let (radius, distance, fov_deg) = (1.0, 5.0, 40.0f64);
    let sphere = surface_of(&icosphere(DVec3::ZERO, radius, 5));
    let image = ImageSize { width: 900, height: 700 };
    let camera =
        Camera::look_at(image, DVec3::new(0.0, 0.0, distance), DVec3::ZERO, DVec3::Y, fov_deg)
            .unwrap();
    let drawing = contours(&sphere, &camera);
    write_svg("sphere-perspective", &drawing);
    let f = 0.5 * image.height as f64 / (0.5 * fov_deg.to_radians()).tan();
    let expected = f * (radius / distance).asin().tan();
    assert_circle(&drawing, DVec2::new(450.0, 350.0), expected);
}

/// Orthographic: the contour radius is `R / half_height · H/2`, independent of distance.
#[test]
fn sphere_contour_is_a_circle_of_the_predicted_radius_in_orthographic() {
    let radius = 0.8;
    let sphere = surface_of(&icosphere(DVec3::new(0.3, -0.2, 0.1), radius, 5));
    let image = ImageSize { width: 640, height: 640 };
    let camera = Camera::from_json(&json!({
        "image": {"width": 640, "height": 640},
        "view": {"eye": [0.3, 4.0, 3.1], "target": [0.3, -0.2, 0.1], "up": [0, 1, 0]},
        "projection": {"type": "orthographic", "half_height": 1.25, "near": 0.0, "far": 20.0}
    }))
    .unwrap();
    let drawing = contours(&sphere, &camera);
    write_svg("sphere-orthographic", &drawing);
    let expected = radius / 1.25 * image.height as f64 / 2.0;
    assert_circle(&drawing, DVec2::new(320.0, 320.0), expected);
}

fn assert_circle(drawing: &Contours, center: DVec2, expected_px: f64) {
    assert_eq!(drawing.curves.len(), 1, "a sphere's drawing is one curve");
    let curve = &drawing.curves[0];
    assert!(curve.closed, "the sphere's contour is a closed loop");
    assert_eq!(curve.kind, CurveKind::Silhouette);
    for p in &curve.points_px {
        let r = p.distance(center);
        // The mesh's faces lie inside the sphere by at most e²/8R (≈ 1.5e-4 R here).
        assert!(
            (r - expected_px).abs() < 0.003 * expected_px,
            "radius {r:.3} px, expected {expected_px:.3} px"
        );
    }
    let length = human_perspective::geometry::resample::ArcLength::new(&curve.points_px).total();
    let circumference = std::f64::consts::TAU * expected_px;
    assert!(
        (length - circumference).abs() < 0.005 * circumference,
        "length {length}, expected {circumference}"
    );
}

/// A cube shows exactly the edges with a front-facing side, each as its own curve.
#[test]
fn cube_drawing_has_the_visible_edges_of_each_view() {
    let cube = cuboid(DVec3::ZERO, DVec3::ONE);
    let surface = surface_of(&cube);
    let views = [
        (DVec3::new(3.0, 2.0, 4.0), 9),
        (DVec3::new(-3.0, 2.5, -2.0), 9),
        (DVec3::new(2.0, -3.0, 2.5), 9),
        (DVec3::new(5.0, 0.2, 3.0), 7),
        (DVec3::new(5.0, 0.2, 0.1), 4),
    ];
    for (v, (eye, edge_count)) in views.into_iter().enumerate() {
        let camera = Camera::look_at(
            ImageSize { width: 600, height: 600 },
            eye,
            DVec3::ZERO,
            DVec3::Y,
            30.0,
        )
        .unwrap();
        let drawing = contours(&surface, &camera);
        write_svg(&format!("cube-{v}"), &drawing);
        let visible = visible_box_edges(&cube, eye);
        assert_eq!(visible.len(), edge_count, "test setup: view {v}");
        assert_eq!(drawing.curves.len(), edge_count, "view {v}: one curve per visible edge");
        for (a, b) in &visible {
            let (pa, pb) = (camera.project(*a).unwrap(), camera.project(*b).unwrap());
            let matched = drawing.curves.iter().any(|c| {
                let (s, e) = (c.points_px[0], *c.points_px.last().unwrap());
                (s.distance(pa) < 0.5 && e.distance(pb) < 0.5)
                    || (s.distance(pb) < 0.5 && e.distance(pa) < 0.5)
            });
            assert!(matched, "view {v}: visible edge {a} – {b} not drawn end to end");
        }
        for c in &drawing.curves {
            let outline = c.kind == CurveKind::Silhouette;
            let (s, e) = (c.points3d[0], *c.points3d.last().unwrap());
            // Silhouette creases are the edges between a front and a back side.
            let between_front_and_back = visible.iter().any(|(a, b)| {
                ((*a - s).length() < 1e-9 && (*b - e).length() < 1e-9)
                    || ((*a - e).length() < 1e-9 && (*b - s).length() < 1e-9)
            });
            assert!(between_front_and_back, "view {v}: curve {s} – {e} is not a visible edge");
            let _ = outline;
        }
    }
}

/// Every sample's 3D point projects back onto its image point and lies on the surface.
#[test]
fn points3d_reproject_onto_points_and_lie_on_the_surface() {
    for name in ["spot", "teapot", "fandisk"] {
        let surface = surface(name);
        let diag = surface.mesh.bbox_diagonal();
        let camera = framed(&surface.mesh, SQUARE_1024, DVec3::new(0.6, 0.4, 1.0))
            .with_view_offset(20.0, -10.0, surface.mesh.normalization.center(), DVec3::Y);
        let drawing = contours(&surface, &camera);
        assert!(drawing.sample_count() > 200);
        for c in &drawing.curves {
            for (p2, p3) in c.points_px.iter().zip(&c.points3d) {
                let back = camera.project(*p3).unwrap();
                assert!(
                    back.distance(*p2) < 1e-6,
                    "{name}: {p3} projects to {back}, sample at {p2}"
                );
            }
        }
        // Surface distance by brute force on every 7th sample (enough, and keeps it quick).
        for p3 in drawing.curves.iter().flat_map(|c| &c.points3d).step_by(7) {
            let d = surface
                .mesh
                .triangles
                .iter()
                .map(|t| {
                    point_triangle_distance(*p3, t.map(|i| surface.mesh.positions[i as usize]))
                })
                .fold(f64::INFINITY, f64::min);
            assert!(d < 1e-9 * diag, "{name}: sample {p3} is {d:e} off the surface");
        }
    }
}

/// Median and 90th-percentile |turning angle| (degrees) of silhouette samples away from
/// curve ends, and the fraction of samples where the curve turns sharply one way and then
/// sharply the other (the signature of zig-zag).
fn turning_statistics(drawing: &Contours) -> (f64, f64, f64) {
    let mut angles = Vec::new();
    let mut zigzags = 0usize;
    for c in drawing.curves.iter().filter(|c| c.kind == CurveKind::Silhouette) {
        let t = turning_angles(&c.points_px);
        let n = t.len();
        // Ends of open curves are where they vanish behind something: skip 2 samples.
        let interior = if n > 4 { &t[2..n - 2] } else { &t[0..0] };
        angles.extend(interior.iter().map(|a| a.abs().to_degrees()));
        zigzags += interior
            .windows(2)
            .filter(|w| w[0] * w[1] < 0.0 && w[0].abs().min(w[1].abs()) > 20f64.to_radians())
            .count();
    }
    angles.sort_by(f64::total_cmp);
    let n = angles.len().max(1);
    (angles[n / 2], angles[n * 9 / 10], zigzags as f64 / n as f64)
}

/// Interpolated contours are smooth curves, not the zig-zag of mesh-edge silhouettes. (On
/// the cow, whose faceting is smoothed over instead of drawn as creases, the interpolated
/// contour turns by up to about 20° at the scale of its facets: the p90 bound is 22°; the
/// zig-zag share is the signature.)
#[test]
fn contours_of_smooth_meshes_do_not_zig_zag() {
    for name in ["spot", "cow"] {
        let surface = surface(name);
        for from in view_directions() {
            let camera = framed(&surface.mesh, SQUARE_1024, from);
            let (median, p90, zigzag) = turning_statistics(&contours(&surface, &camera));
            assert!(
                median < 4.0 && p90 < 22.0 && zigzag < 0.02,
                "{name} {from}: median {median:.1}°, p90 {p90:.1}°, zig-zag {:.1}%",
                zigzag * 100.0
            );
        }
    }
}

/// The statistics above do flag a zig-zag: a staircase-like silhouette, as mesh edges
/// would give, fails every bound.
#[test]
fn turning_statistics_flag_a_zig_zag_curve() {
    let points: Vec<DVec2> =
        (0..200).map(|i| DVec2::new(i as f64 * 4.0, if i % 2 == 0 { 0.0 } else { 2.5 })).collect();
    let drawing = Contours {
        image: SQUARE_1024,
        spacing_px: 4.0,
        curves: vec![human_perspective::geometry::contours::ContourCurve {
            kind: CurveKind::Silhouette,
            closed: false,
            points3d: vec![DVec3::ZERO; points.len()],
            points_px: points,
        }],
    };
    let (median, p90, zigzag) = turning_statistics(&drawing);
    assert!(
        median >= 4.0 && p90 >= 20.0 && zigzag >= 0.02,
        "median {median}, p90 {p90}, zig-zag {zigzag}"
    );
}

/// Samples are `l` apart along every curve (the last interval of a curve excepted, which
/// lies in [l/2, 3l/2)). Arc length between samples is exact by construction (property
/// tests in `resample.rs`); here the chords of the sampled curves (of the drawing before
/// cleanup: joining curves across gaps keeps each piece's samples, so chords stay below
/// 3l/2 there) are checked:
/// never longer than `l`, and within 1% of it on at least 97% of the locally straight
/// stretches (turning < 5° at
/// both samples, away from curve ends). The rest are hairpins narrower than one interval that
/// polygonal contours of noisy scans (the bunny) have, where the chord is legitimately
/// shorter than the arc.
#[test]
fn resampled_spacing_is_within_one_percent_of_l() {
    for name in ["spot", "teapot", "fandisk", "stanford-bunny"] {
        let surface = surface(name);
        let camera = framed(&surface.mesh, SQUARE_1024, DVec3::new(0.6, 0.4, 1.0));
        let joined = contours(&surface, &camera);
        let longest =
            joined.curves.iter().flat_map(|c| c.points_px.windows(2)).map(|w| w[0].distance(w[1]));
        let longest = longest.fold(0.0, f64::max);
        assert!(
            longest < 1.5 * joined.spacing_px + 1e-9,
            "{name}: joined curves have a chord of {longest}"
        );
        let (raw, raw_params) = uncleaned(name);
        let drawing = extract_contours(&raw, &camera, &raw_params, &CancelFlag::never()).unwrap();
        let l = drawing.spacing_px;
        assert!((l - 0.003 * (1024f64).hypot(1024.0)).abs() < 1e-9);
        let (mut straight, mut within) = (0, 0);
        for c in &drawing.curves {
            let n = c.points_px.len();
            let turning = turning_angles(&c.points_px);
            for i in 0..n - 1 {
                let chord = c.points_px[i].distance(c.points_px[i + 1]);
                if i + 2 == n {
                    assert!(chord < 1.5 * l + 1e-9, "{name}: last interval {chord} > 1.5 l");
                    continue;
                }
                assert!(chord <= l * (1.0 + 1e-9), "{name}: chord {chord} longer than l = {l}");
                if i > 0 && turning[i].abs().max(turning[i + 1].abs()) < 5f64.to_radians() {
                    straight += 1;
                    within += usize::from(chord >= 0.99 * l);
                }
            }
        }
        assert!(straight > 300, "{name}: only {straight} straight intervals checked");
        assert!(
            within as f64 >= 0.97 * straight as f64,
            "{name}: {within}/{straight} straight intervals within 1% of l"
        );
    }
}

/// Every shipped mesh draws plausibly in several views; the SVGs are kept for people to look at.
#[test]
fn every_shipped_mesh_draws_plausibly_in_several_views() {
    for name in MESHES {
        let surface = surface(name);
        for (v, from) in view_directions().into_iter().enumerate() {
            let camera = framed(&surface.mesh, SQUARE_1024, from);
            let drawing = contours(&surface, &camera);
            write_svg(&format!("{name}-{v}"), &drawing);
            let n = drawing.curves.len();
            let length = drawing.total_length_px();
            assert!((3..=600).contains(&n), "{name} view {v}: {n} curves");
            assert!(
                length > 1500.0 && length < 60_000.0,
                "{name} view {v}: total length {length:.0} px"
            );
            // The drawing spans most of the object's projected extent.
            let (mut lo, mut hi) = (DVec2::splat(f64::INFINITY), DVec2::splat(f64::NEG_INFINITY));
            for p in drawing.curves.iter().flat_map(|c| &c.points_px) {
                lo = lo.min(*p);
                hi = hi.max(*p);
            }
            let (mut olo, mut ohi) = (DVec2::splat(f64::INFINITY), DVec2::splat(f64::NEG_INFINITY));
            for p in &surface.mesh.positions {
                let q = camera.project(*p).unwrap();
                olo = olo.min(q);
                ohi = ohi.max(q);
            }
            let (span, object) = (hi - lo, ohi - olo);
            assert!(
                span.x > 0.9 * object.x && span.y > 0.9 * object.y,
                "{name} view {v}: drawing spans {span}, object {object}"
            );
        }
    }
}

/// Issue 25: a Z-up file with `up` +z is turned as the same object saved Y-up: spot stood on
/// +z (its file rotated so that +y becomes +z) and seen by the camera rotated with it draws
/// the same lines at every view offset as spot itself.
#[test]
fn a_z_up_mesh_turns_as_the_same_object_saved_y_up() {
    use human_perspective::io::mesh::UpAxis;
    let y_up = surface("spot");
    // +y → +z: a quarter turn about +x.
    let to_z = glam::DMat4::from_rotation_x(90f64.to_radians());
    let z_mesh = Mesh::from_triangles(
        y_up.mesh.positions.iter().map(|p| to_z.transform_point3(*p)).collect(),
        y_up.mesh.triangles.clone(),
        &MeshLimits::default(),
    )
    .unwrap()
    .with_up(UpAxis::parse("+z").unwrap());
    let z_up = Surface::new(z_mesh, SurfaceParams::default());
    let camera = framed(&y_up.mesh, SQUARE_1024, DVec3::new(0.5, 0.7, 1.0));
    // The same camera, seeing the rotated file: world → rotated back → camera.
    let z_camera = camera.with_model_transform(to_z.inverse());
    for (az, el) in [(0.0, 0.0), (35.0, 0.0), (-60.0, 15.0), (120.0, -20.0)] {
        let a = y_up.mesh.normalization.center();
        let b = z_up.mesh.normalization.center();
        let seen_y = contours(&y_up, &camera.with_view_offset(az, el, a, y_up.mesh.up.vector()));
        let seen_z = contours(&z_up, &z_camera.with_view_offset(az, el, b, z_up.mesh.up.vector()));
        assert_eq!(seen_y.sample_count(), seen_z.sample_count(), "({az}, {el})");
        for (p, q) in seen_y.curves.iter().zip(&seen_z.curves) {
            for (a, b) in p.points_px.iter().zip(&q.points_px) {
                assert!(a.distance(*b) < 1e-6, "({az}, {el}): {a} vs {b}");
            }
        }
    }
}

//! Integration tests for camera JSON (SPEC §3): every accepted form projects as the OpenGL
//! conventions say (pixels: origin top-left, y down), `eye()` recovers the centre of
//! projection, view offsets rotate the object as documented, and every rejected field is
//! named by its path in `CameraError::Field`.

use glam::{DMat4, DVec2, DVec3, DVec4};
use human_perspective::io::camera::{
    Camera, CameraError, Eye, ImageSize, MAX_IMAGE_SIDE_PX, ProjectionKind,
};
use serde_json::{Value, json};

const IMAGE: ImageSize = ImageSize { width: 1024, height: 768 };
const CENTRE: DVec2 = DVec2::new(512.0, 384.0);

fn spec_example() -> Value {
    json!({
        "image": { "width": 1024, "height": 768 },
        "view": { "eye": [3.0, 2.0, 4.0], "target": [0.0, 0.0, 0.0], "up": [0.0, 1.0, 0.0] },
        "projection": { "type": "perspective", "fov_y_deg": 35.0, "near": 0.01, "far": 100.0 }
    })
}

fn ortho_example() -> Value {
    json!({
        "image": { "width": 1024, "height": 768 },
        "view": { "eye": [3.0, 2.0, 4.0], "target": [0.0, 0.0, 0.0], "up": [0.0, 1.0, 0.0] },
        "projection": { "type": "orthographic", "half_height": 1.5, "near": 0.1, "far": 20.0 }
    })
}

fn parse(value: &Value) -> Camera {
    let camera =
        Camera::from_json(value).unwrap_or_else(|e| panic!("should parse: {e}\n{value:#}"));
    // The text path agrees with the value path (to rounding: serde_json's default float
    // parser is not exactly round-trip).
    let again = Camera::from_json_str(&value.to_string()).unwrap();
    assert_eq!((camera.image, camera.kind), (again.image, again.kind));
    let close = |a: &DMat4, b: &DMat4| {
        a.abs_diff_eq(*b, 1e-12 * a.abs().to_cols_array().iter().fold(1.0f64, |m, x| m.max(*x)))
    };
    assert!(
        close(&camera.view, &again.view) && close(&camera.projection, &again.projection),
        "{value}"
    );
    camera
}

fn rows(m: &DMat4) -> Value {
    json!((0..4).map(|r| m.row(r).to_array()).collect::<Vec<_>>())
}

fn px(camera: &Camera, p: DVec3) -> DVec2 {
    camera.project(p).unwrap_or_else(|| panic!("{p} is behind the camera"))
}

fn assert_px_near(a: DVec2, b: DVec2, tol: f64, what: &str) {
    assert!((a - b).abs().max_element() <= tol, "{what}: {a} vs {b}");
}

fn assert_vec_near(a: DVec3, b: DVec3, tol: f64, what: &str) {
    assert!((a - b).abs().max_element() <= tol, "{what}: {a} vs {b}");
}

fn eye_point(camera: &Camera) -> DVec3 {
    match camera.eye() {
        Eye::Point(p) => p,
        other => panic!("expected a perspective eye, got {other:?}"),
    }
}

fn eye_direction(camera: &Camera) -> DVec3 {
    match camera.eye() {
        Eye::Direction(d) => d,
        other => panic!("expected an orthographic direction, got {other:?}"),
    }
}

/// Camera-space depth (distance in front of the camera) of a world point.
fn depth(camera: &Camera, p: DVec3) -> f64 {
    -camera.view.transform_point3(p).z
}

/// Sample points around the origin, for comparing cameras that should be equal.
fn probes() -> Vec<DVec3> {
    let mut out = Vec::new();
    for x in [-1.0, 0.0, 0.7] {
        for y in [-0.8, 0.0, 1.1] {
            for z in [-0.9, 0.0, 0.6] {
                out.push(DVec3::new(x, y, z));
            }
        }
    }
    out
}

fn assert_same_projection(a: &Camera, b: &Camera, what: &str) {
    for p in probes() {
        assert_px_near(px(a, p), px(b, p), 1e-7, &format!("{what} at {p}"));
    }
}

// ---------------------------------------------------------------------------------------
// Valid cameras

#[test]
fn look_at_perspective_projects_target_to_image_centre() {
    let camera = parse(&spec_example());
    assert_eq!(camera.kind, ProjectionKind::Perspective);
    assert_eq!(camera.image, IMAGE);
    assert_px_near(px(&camera, DVec3::ZERO), CENTRE, 1e-9, "target");
    assert_eq!(camera.diag_px(), 1280.0);
}

#[test]
fn pixel_y_points_down_and_x_right() {
    for value in [spec_example(), ortho_example()] {
        let camera = parse(&value);
        let (up, right) = camera.up_right();
        let above = px(&camera, DVec3::new(0.0, 0.3, 0.0));
        assert!(
            above.y < CENTRE.y,
            "a point above the target must be higher in the image: {above}"
        );
        let below = px(&camera, DVec3::new(0.0, -0.3, 0.0));
        assert!(below.y > CENTRE.y, "{below}");
        let r = px(&camera, right * 0.3);
        assert!(r.x > CENTRE.x && (r.y - CENTRE.y).abs() < 1e-9, "{r}");
        let u = px(&camera, up * 0.3);
        assert!(u.y < CENTRE.y && (u.x - CENTRE.x).abs() < 1e-9, "{u}");
        // World +x is on the right seen from (3, 2, 4).
        assert!(px(&camera, DVec3::new(0.3, 0.0, 0.0)).x > CENTRE.x);
    }
}

#[test]
fn perspective_fov_is_vertical_and_aspect_stretches_x() {
    let camera = parse(&spec_example());
    let (up, right) = camera.up_right();
    let distance = DVec3::new(3.0, 2.0, 4.0).length();
    let half = (17.5f64).to_radians().tan() * distance;
    assert_px_near(px(&camera, up * half), DVec2::new(512.0, 0.0), 1e-7, "top edge");
    assert_px_near(px(&camera, -up * half), DVec2::new(512.0, 768.0), 1e-7, "bottom edge");
    assert_px_near(
        px(&camera, right * half * 1024.0 / 768.0),
        DVec2::new(1024.0, 384.0),
        1e-7,
        "right edge",
    );
}

#[test]
fn orthographic_half_height_spans_the_image() {
    let camera = parse(&ortho_example());
    assert_eq!(camera.kind, ProjectionKind::Orthographic);
    let (up, right) = camera.up_right();
    assert_px_near(px(&camera, DVec3::ZERO), CENTRE, 1e-9, "target");
    assert_px_near(px(&camera, up * 1.5), DVec2::new(512.0, 0.0), 1e-9, "top edge");
    assert_px_near(px(&camera, right * 2.0), DVec2::new(1024.0, 384.0), 1e-9, "right edge");
    // No perspective: moving along the viewing direction does not move the pixel.
    let d = eye_direction(&camera);
    assert_px_near(px(&camera, up * 0.5 + d * 3.0), px(&camera, up * 0.5), 1e-9, "depth");
}

#[test]
fn up_defaults_to_y() {
    let mut value = spec_example();
    value["view"].as_object_mut().unwrap().remove("up");
    let (default_up, y_up) = (parse(&value), parse(&spec_example()));
    assert_eq!(
        (default_up.view, default_up.projection, default_up.kind),
        (y_up.view, y_up.projection, y_up.kind)
    );
}

#[test]
fn non_y_up_is_honoured() {
    let camera = parse(&json!({
        "image": { "width": 640, "height": 480 },
        "view": { "eye": [0.0, -5.0, 1.0], "target": [0.0, 0.0, 0.0], "up": [0.0, 0.0, 1.0] },
        "projection": { "type": "perspective", "fov_y_deg": 50.0 }
    }));
    assert_px_near(px(&camera, DVec3::ZERO), DVec2::new(320.0, 240.0), 1e-9, "target");
    assert!(px(&camera, DVec3::new(0.0, 0.0, 0.5)).y < 240.0, "+z is up");
    assert!(px(&camera, DVec3::new(0.5, 0.0, 0.0)).x > 320.0, "+x is right seen from -y");
}

#[test]
fn view_matrix_form_matches_look_at() {
    // Camera at (0, 0, 5) looking at the origin: a translation.
    let look_at = parse(&json!({
        "image": { "width": 1024, "height": 768 },
        "view": { "eye": [0.0, 0.0, 5.0], "target": [0.0, 0.0, 0.0] },
        "projection": { "type": "perspective", "fov_y_deg": 40.0, "near": 0.5, "far": 50.0 }
    }));
    let matrix = parse(&json!({
        "image": { "width": 1024, "height": 768 },
        "view": { "matrix": [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, -5], [0, 0, 0, 1]] },
        "projection": { "type": "perspective", "fov_y_deg": 40.0, "near": 0.5, "far": 50.0 }
    }));
    assert_same_projection(&look_at, &matrix, "translation");
    // Camera at (5, 0, 0) looking at the origin: rows are right (0,0,-1), up (0,1,0) and
    // back (1,0,0), row-major, so a transposition mix-up cannot pass.
    let look_at = parse(&json!({
        "image": { "width": 1024, "height": 768 },
        "view": { "eye": [5.0, 0.0, 0.0], "target": [0.0, 0.0, 0.0], "up": [0.0, 1.0, 0.0] },
        "projection": { "type": "perspective", "fov_y_deg": 40.0, "near": 0.5, "far": 50.0 }
    }));
    let matrix = parse(&json!({
        "image": { "width": 1024, "height": 768 },
        "view": { "matrix": [[0, 0, -1, 0], [0, 1, 0, 0], [1, 0, 0, -5], [0, 0, 0, 1]] },
        "projection": { "type": "perspective", "fov_y_deg": 40.0, "near": 0.5, "far": 50.0 }
    }));
    assert_same_projection(&look_at, &matrix, "rotation");
    assert_vec_near(eye_point(&matrix), DVec3::new(5.0, 0.0, 0.0), 1e-12, "eye");
}

/// `gluPerspective`, row-major.
fn perspective_rows(fov_y_deg: f64, aspect: f64, near: f64, far: f64) -> Value {
    let f = 1.0 / (0.5 * fov_y_deg.to_radians()).tan();
    json!([
        [f / aspect, 0.0, 0.0, 0.0],
        [0.0, f, 0.0, 0.0],
        [0.0, 0.0, (far + near) / (near - far), 2.0 * far * near / (near - far)],
        [0.0, 0.0, -1.0, 0.0]
    ])
}

/// `glOrtho`, row-major.
fn ortho_rows(left: f64, right: f64, bottom: f64, top: f64, near: f64, far: f64) -> Value {
    json!([
        [2.0 / (right - left), 0.0, 0.0, -(right + left) / (right - left)],
        [0.0, 2.0 / (top - bottom), 0.0, -(top + bottom) / (top - bottom)],
        [0.0, 0.0, -2.0 / (far - near), -(far + near) / (far - near)],
        [0.0, 0.0, 0.0, 1.0]
    ])
}

/// `glFrustum`, row-major: an off-axis (off-centre) perspective projection.
fn frustum_rows(left: f64, right: f64, bottom: f64, top: f64, near: f64, far: f64) -> Value {
    json!([
        [2.0 * near / (right - left), 0.0, (right + left) / (right - left), 0.0],
        [0.0, 2.0 * near / (top - bottom), (top + bottom) / (top - bottom), 0.0],
        [0.0, 0.0, -(far + near) / (far - near), -2.0 * far * near / (far - near)],
        [0.0, 0.0, -1.0, 0.0]
    ])
}

#[test]
fn perspective_projection_matrix_matches_the_parametric_form() {
    let mut value = spec_example();
    value["projection"] = json!({ "matrix": perspective_rows(35.0, 1024.0 / 768.0, 0.01, 100.0) });
    let matrix = parse(&value);
    assert_eq!(matrix.kind, ProjectionKind::Perspective);
    let parametric = parse(&spec_example());
    assert_same_projection(&parametric, &matrix, "perspective matrix");
    assert_px_near(px(&matrix, DVec3::ZERO), CENTRE, 1e-9, "target");
    assert_vec_near(eye_point(&matrix), DVec3::new(3.0, 2.0, 4.0), 1e-9, "eye");
}

#[test]
fn orthographic_projection_matrix_matches_the_parametric_form() {
    let mut value = ortho_example();
    value["projection"] = json!({ "matrix": ortho_rows(-2.0, 2.0, -1.5, 1.5, 0.1, 20.0) });
    let matrix = parse(&value);
    assert_eq!(matrix.kind, ProjectionKind::Orthographic);
    let parametric = parse(&ortho_example());
    assert_same_projection(&parametric, &matrix, "orthographic matrix");
    assert_px_near(px(&matrix, DVec3::ZERO), CENTRE, 1e-9, "target");
}

#[test]
fn eye_of_look_at_cameras_is_the_json_eye() {
    for eye in [[3.0, 2.0, 4.0], [-7.5, 0.25, 1.0], [0.0, 10.0, 0.1], [100.0, -50.0, 20.0]] {
        let camera = parse(&json!({
            "image": { "width": 800, "height": 600 },
            "view": { "eye": eye, "target": [0.5, -0.5, 0.25] },
            "projection": { "type": "perspective", "fov_y_deg": 30.0, "near": 0.1, "far": 500.0 }
        }));
        let tol = 1e-9 * DVec3::from_array(eye).length();
        assert_vec_near(eye_point(&camera), DVec3::from_array(eye), tol, "eye");
    }
    let camera = parse(&ortho_example());
    assert_vec_near(
        eye_direction(&camera),
        -DVec3::new(3.0, 2.0, 4.0).normalize(),
        1e-12,
        "direction into the scene",
    );
}

/// A camera-to-world pose: rotated and placed at `eye`. The view matrix is its inverse.
fn pose(eye: DVec3) -> DMat4 {
    DMat4::from_translation(eye)
        * DMat4::from_rotation_y(0.6)
        * DMat4::from_rotation_x(-0.3)
        * DMat4::from_rotation_z(0.2)
}

#[test]
fn eye_of_an_off_centre_matrix_camera() {
    let eye = DVec3::new(1.0, 2.0, 3.0);
    let camera = parse(&json!({
        "image": { "width": 640, "height": 480 },
        "view": { "matrix": rows(&pose(eye).inverse()) },
        "projection": { "matrix": frustum_rows(-0.3, 0.5, -0.2, 0.4, 0.5, 50.0) }
    }));
    assert_eq!(camera.kind, ProjectionKind::Perspective);
    assert_vec_near(eye_point(&camera), eye, 1e-9, "off-centre eye");
    // Off-centre: the optical axis does not hit the image centre...
    let axis_point = pose(eye).transform_point3(DVec3::new(0.0, 0.0, -4.0));
    let axis_px = px(&camera, axis_point);
    assert!((axis_px - DVec2::new(320.0, 240.0)).length() > 10.0, "{axis_px}");
    // ...but it is where the frustum says: x at (0 - l) / (r - l) of the width.
    assert_px_near(axis_px, DVec2::new(640.0 * 0.3 / 0.8, 480.0 * 0.4 / 0.6), 1e-7, "axis");
}

#[test]
fn direction_of_an_off_centre_orthographic_matrix_camera() {
    let eye = DVec3::new(1.0, 2.0, 3.0);
    let camera = parse(&json!({
        "image": { "width": 640, "height": 480 },
        "view": { "matrix": rows(&pose(eye).inverse()) },
        "projection": { "matrix": ortho_rows(-1.0, 3.0, -0.5, 2.5, -1.0, 10.0) }
    }));
    assert_eq!(camera.kind, ProjectionKind::Orthographic);
    let into_scene = pose(eye).transform_vector3(-DVec3::Z);
    assert_vec_near(eye_direction(&camera), into_scene, 1e-12, "direction");
}

#[test]
fn points_behind_a_perspective_camera_do_not_project() {
    let camera = parse(&spec_example());
    assert_eq!(camera.project(DVec3::new(6.0, 4.0, 8.0)), None);
    assert_eq!(camera.project(DVec3::new(3.0, 2.0, 4.0)), None);
    assert!(camera.project(DVec3::new(2.9, 1.9, 3.9)).is_some());
}

#[test]
fn to_json_round_trips() {
    for value in [spec_example(), ortho_example()] {
        let camera = parse(&value);
        assert_eq!(camera.to_json(), value);
        assert_eq!(Camera::from_json(&camera.to_json()).unwrap(), camera);
    }
}

#[test]
fn image_sides_at_the_limit_are_accepted() {
    let mut value = spec_example();
    value["image"] = json!({ "width": 1, "height": MAX_IMAGE_SIDE_PX });
    assert_eq!(parse(&value).image, ImageSize { width: 1, height: MAX_IMAGE_SIDE_PX });
}

#[test]
fn look_at_and_framing_constructors_build_valid_cameras() {
    let camera =
        Camera::look_at(IMAGE, DVec3::new(3.0, 2.0, 4.0), DVec3::ZERO, DVec3::Y, 35.0).unwrap();
    assert_px_near(px(&camera, DVec3::ZERO), CENTRE, 1e-9, "look_at target");
    let centre = DVec3::new(1.0, -2.0, 0.5);
    let framed = Camera::framing(IMAGE, centre, 2.0, DVec3::new(0.6, 0.4, 1.0), 35.0).unwrap();
    assert_px_near(px(&framed, centre), CENTRE, 1e-9, "framing centre");
    // The sphere fits: its silhouette stays inside the smaller image side.
    let (up, right) = framed.up_right();
    for dir in [up, -up, right, -right] {
        let p = px(&framed, centre + dir * 2.0);
        assert!(p.x > 0.0 && p.x < 1024.0 && p.y > 0.0 && p.y < 768.0, "{p}");
    }
    // Looking straight down still works (up falls back off the viewing direction).
    assert!(Camera::framing(IMAGE, centre, 2.0, DVec3::Y, 35.0).is_ok());
}

// ---------------------------------------------------------------------------------------
// View offsets

fn front_camera() -> Camera {
    parse(&json!({
        "image": { "width": 800, "height": 600 },
        "view": { "eye": [0.0, 0.0, 5.0], "target": [0.0, 0.0, 0.0], "up": [0.0, 1.0, 0.0] },
        "projection": { "type": "perspective", "fov_y_deg": 40.0, "near": 0.1, "far": 100.0 }
    }))
}

#[test]
fn zero_view_offset_is_the_same_camera() {
    let camera = front_camera();
    assert_eq!(camera.with_view_offset(0.0, 0.0, DVec3::new(1.0, 2.0, 3.0), DVec3::Y), camera);
}

#[test]
fn azimuth_turns_the_object_counter_clockwise_seen_from_above() {
    let camera = front_camera();
    let centre = DVec2::new(400.0, 300.0);
    let pivot = DVec3::ZERO;
    let turned = camera.with_view_offset(30.0, 0.0, pivot, DVec3::Y);
    assert_px_near(px(&turned, pivot), centre, 1e-9, "pivot stays fixed");
    // Counter-clockwise seen from above (+y): the object's +x side swings back, away from
    // the camera, so it comes nearer the centre; its front (+z) swings to the right.
    let side = DVec3::new(0.5, 0.0, 0.0);
    let (before, after) = (px(&camera, side), px(&turned, side));
    assert!(after.x < before.x && after.x > centre.x, "+x side: {before} -> {after}");
    assert!(depth(&turned, side) > depth(&camera, side), "+x side moves away");
    let front = DVec3::new(0.0, 0.0, 0.5);
    assert!(px(&turned, front).x > centre.x, "front moves right: {}", px(&turned, front));
    assert!((px(&turned, front).y - centre.y).abs() < 1e-9, "azimuth keeps heights");
    // Exactly: the camera now sees the object as if its points were rotated about +y.
    let rotation = DMat4::from_rotation_y(30f64.to_radians());
    for p in probes() {
        assert_px_near(px(&turned, p), px(&camera, rotation.transform_point3(p)), 1e-7, "rotation");
    }
    // Negative azimuth turns the other way.
    let back = camera.with_view_offset(-30.0, 0.0, pivot, DVec3::Y);
    assert!(px(&back, front).x < centre.x);
    // 90°: the +x side is straight behind the pivot, the -x side faces the camera.
    let quarter = camera.with_view_offset(90.0, 0.0, pivot, DVec3::Y);
    assert_px_near(px(&quarter, side), centre, 1e-9, "+x side behind the pivot");
    assert!(depth(&quarter, -side) < depth(&quarter, side));
}

#[test]
fn azimuth_moves_the_eye_clockwise_in_object_coordinates() {
    // The object turning counter-clockwise is the camera circling it clockwise.
    let turned = front_camera().with_view_offset(30.0, 0.0, DVec3::ZERO, DVec3::Y);
    let a = 30f64.to_radians();
    assert_vec_near(
        eye_point(&turned),
        DVec3::new(-5.0 * a.sin(), 0.0, 5.0 * a.cos()),
        1e-9,
        "eye",
    );
}

#[test]
fn elevation_tips_the_front_down_and_shows_the_top() {
    let camera = front_camera();
    let centre = DVec2::new(400.0, 300.0);
    let tipped = camera.with_view_offset(0.0, 20.0, DVec3::ZERO, DVec3::Y);
    assert_px_near(px(&tipped, DVec3::ZERO), centre, 1e-9, "pivot stays fixed");
    let front = DVec3::new(0.0, 0.0, 0.5);
    assert!(px(&tipped, front).y > centre.y, "front goes down: {}", px(&tipped, front));
    let top = DVec3::new(0.0, 0.5, 0.0);
    assert!(depth(&tipped, top) < depth(&camera, top), "top comes toward the camera");
    let e = 20f64.to_radians();
    assert_vec_near(
        eye_point(&tipped),
        DVec3::new(0.0, 5.0 * e.sin(), 5.0 * e.cos()),
        1e-9,
        "eye rises",
    );
}

#[test]
fn azimuth_is_applied_before_elevation() {
    let both = front_camera().with_view_offset(90.0, 30.0, DVec3::ZERO, DVec3::Y);
    // Elevation about the camera's right axis lifts the eye to (0, 2.5, 4.33); azimuth about
    // up then carries it to -x. (The other order would leave it at (-5, 0, 0).)
    let e = 30f64.to_radians();
    assert_vec_near(eye_point(&both), DVec3::new(-5.0 * e.cos(), 5.0 * e.sin(), 0.0), 1e-9, "eye");
}

#[test]
fn view_offset_pivots_about_an_off_origin_point() {
    let pivot = DVec3::new(1.0, 0.5, -2.0);
    let camera = parse(&json!({
        "image": { "width": 800, "height": 600 },
        "view": { "eye": [4.0, 3.0, 6.0], "target": pivot.to_array(), "up": [0.0, 1.0, 0.0] },
        "projection": { "type": "perspective", "fov_y_deg": 40.0, "near": 0.1, "far": 100.0 }
    }));
    for (az, el) in [(25.0, 0.0), (0.0, -15.0), (-70.0, 40.0), (180.0, 10.0)] {
        let moved = camera.with_view_offset(az, el, pivot, DVec3::Y);
        assert_px_near(
            px(&moved, pivot),
            DVec2::new(400.0, 300.0),
            1e-8,
            &format!("pivot at ({az}, {el})"),
        );
        // The eye keeps its distance to the pivot: a rigid rotation.
        let d = (eye_point(&moved) - pivot).length();
        assert!((d - (DVec3::new(4.0, 3.0, 6.0) - pivot).length()).abs() < 1e-9, "{d}");
    }
}

#[test]
fn view_offset_camera_round_trips_through_json() {
    for value in [spec_example(), ortho_example()] {
        let moved =
            parse(&value).with_view_offset(35.0, -20.0, DVec3::new(0.1, 0.2, 0.3), DVec3::Y);
        let json = moved.to_json();
        assert!(json["view"]["matrix"].is_array(), "{json}");
        let back = Camera::from_json(&json).unwrap();
        assert_same_projection(&moved, &back, "round trip");
        assert_eq!(back.kind, moved.kind);
    }
}

#[test]
fn view_offset_of_an_orthographic_camera_rotates_its_direction() {
    let camera = parse(&ortho_example());
    let turned = camera.with_view_offset(90.0, 0.0, DVec3::ZERO, DVec3::Y);
    // Rotating the object by +90° about its up axis is looking along the original direction
    // rotated by -90° about that axis, in object coordinates.
    let expected = DMat4::from_axis_angle(DVec3::Y, -90f64.to_radians())
        .transform_vector3(eye_direction(&camera));
    assert_vec_near(eye_direction(&turned), expected, 1e-12, "direction");
}

/// A camera at `eye` looking at the origin with `up`, 40° (perspective).
fn looking_at_origin(eye: DVec3, up: DVec3) -> Camera {
    parse(&json!({
        "image": { "width": 800, "height": 600 },
        "view": { "eye": eye.to_array(), "target": [0.0, 0.0, 0.0], "up": up.to_array() },
        "projection": { "type": "perspective", "fov_y_deg": 40.0, "near": 0.1, "far": 100.0 }
    }))
}

/// Issue 25: a camera that looks down on a Y-up object sees it turn on a turntable. The
/// object's own vertical axis through the pivot stays where it is in the image for every
/// azimuth, and heights stay heights (each point turns in its horizontal plane).
#[test]
fn azimuth_turns_a_y_up_object_on_its_turntable_seen_from_above() {
    let camera = looking_at_origin(DVec3::new(0.0, 3.5, 4.0), DVec3::Y);
    let axis = [DVec3::new(0.0, 0.6, 0.0), DVec3::new(0.0, -0.4, 0.0)];
    for az in [15.0, 30.0, 90.0, -140.0] {
        let turned = camera.with_view_offset(az, 0.0, DVec3::ZERO, DVec3::Y);
        for p in axis {
            assert_px_near(px(&turned, p), px(&camera, p), 1e-8, &format!("axis point at {az}°"));
        }
        // Exactly a rotation of the object about its +y through the pivot.
        let rotation = DMat4::from_rotation_y(az.to_radians());
        for p in probes() {
            assert_px_near(px(&turned, p), px(&camera, rotation.transform_point3(p)), 1e-7, "y");
        }
    }
    // About the camera's tilted up axis (the old meaning) the vertical axis would swing.
    let (camera_up, _) = camera.up_right();
    let tilted = DMat4::from_axis_angle(camera_up, 30f64.to_radians());
    let swung = px(&camera, tilted.transform_point3(axis[0]));
    assert!(swung.distance(px(&camera, axis[0])) > 20.0, "the old turn moves the axis: {swung}");
}

/// The same for a Z-up object (CAD files, scans): `up` = +z turns it about +z.
#[test]
fn azimuth_turns_a_z_up_object_about_z() {
    let camera = looking_at_origin(DVec3::new(4.0, -3.0, 3.0), DVec3::Z);
    for az in [30.0, -75.0] {
        let turned = camera.with_view_offset(az, 0.0, DVec3::ZERO, DVec3::Z);
        let top = DVec3::new(0.0, 0.0, 0.7);
        assert_px_near(px(&turned, top), px(&camera, top), 1e-8, "z axis stays");
        let rotation = DMat4::from_rotation_z(az.to_radians());
        for p in probes() {
            assert_px_near(px(&turned, p), px(&camera, rotation.transform_point3(p)), 1e-7, "z");
        }
    }
}

/// Elevation tips the object about the horizontal axis across the line of sight: an axis
/// perpendicular to both the object's up and the sight line, so a point on the sight line's
/// vertical plane stays in it (its image x is the pivot's), and the front goes down.
#[test]
fn elevation_tips_about_the_horizontal_axis_across_the_line_of_sight() {
    let eye = DVec3::new(3.0, 2.5, 3.0);
    let camera = looking_at_origin(eye, DVec3::Y);
    let axis = camera.horizontal_axis(DVec3::ZERO, DVec3::Y);
    assert!(axis.dot(DVec3::Y).abs() < 1e-12, "horizontal: {axis}");
    assert!(axis.dot(eye.normalize()).abs() < 1e-12, "across the line of sight: {axis}");
    let tipped = camera.with_view_offset(0.0, 20.0, DVec3::ZERO, DVec3::Y);
    let rotation = DMat4::from_axis_angle(axis, 20f64.to_radians());
    for p in probes() {
        assert_px_near(px(&tipped, p), px(&camera, rotation.transform_point3(p)), 1e-7, "tip");
    }
    // Towards the camera and level: the front of the object, which goes down.
    let front = DVec3::new(eye.x, 0.0, eye.z).normalize() * 0.5;
    assert!(px(&tipped, front).y > px(&camera, front).y, "front goes down");
    // Straight down the up axis there is no horizontal direction: the camera's right.
    let above = looking_at_origin(DVec3::new(0.0, 5.0, 0.0), DVec3::Z);
    let right = above.horizontal_axis(DVec3::ZERO, DVec3::Y);
    assert_vec_near(right, above.up_right().1, 1e-12, "right axis");
}

// ---------------------------------------------------------------------------------------
// Rejected cameras

/// Parses `value` (from the value and from its text) expecting a field error; returns the
/// reason after checking the field is `field` and the message quotes it.
fn rejects(value: &Value, field: &str) -> String {
    let from_text = Camera::from_json_str(&value.to_string());
    let err = Camera::from_json(value).expect_err(&format!("should reject {field}:\n{value:#}"));
    assert_eq!(from_text.map_err(|e| e.to_string()).unwrap_err(), err.to_string());
    rejects_err(err, field)
}

fn rejects_text(text: &str, field: &str) -> String {
    rejects_err(
        Camera::from_json_str(text).expect_err(&format!("should reject {field}:\n{text}")),
        field,
    )
}

fn rejects_err(err: CameraError, expected: &str) -> String {
    let msg = err.to_string();
    match err {
        CameraError::Field { field, reason } => {
            assert_eq!(field, expected, "wrong field in: {msg}");
            assert!(
                msg.contains(&format!("`{expected}`")),
                "message does not name `{expected}`: {msg}"
            );
            assert!(!reason.is_empty());
            reason
        }
        other => panic!("expected a field error on {expected}, got {other:?} ({msg})"),
    }
}

/// `value` with the member at `pointer` set (replaced, or added to its parent object).
fn with(mut value: Value, pointer: &str, new: Value) -> Value {
    let (parent, key) = pointer.rsplit_once('/').expect("a JSON pointer");
    match value.pointer_mut(parent).unwrap_or_else(|| panic!("no {parent}")) {
        Value::Object(map) => {
            map.insert(key.to_string(), new);
        }
        Value::Array(items) => items[key.parse::<usize>().expect("an array index")] = new,
        other => panic!("{parent} is {other}"),
    }
    value
}

fn without(mut value: Value, parent: &str, key: &str) -> Value {
    value
        .pointer_mut(parent)
        .and_then(Value::as_object_mut)
        .unwrap()
        .remove(key)
        .expect("key present");
    value
}

#[test]
fn missing_sections_are_named() {
    for key in ["image", "view", "projection"] {
        let reason = rejects(&without(spec_example(), "", key), key);
        assert!(reason.contains("required"), "{reason}");
    }
    rejects(&without(spec_example(), "/image", "width"), "image.width");
    rejects(&without(spec_example(), "/image", "height"), "image.height");
    rejects(&without(spec_example(), "/view", "eye"), "view.eye");
    rejects(&without(spec_example(), "/view", "target"), "view.target");
    rejects(&without(spec_example(), "/projection", "type"), "projection.type");
    rejects(&without(spec_example(), "/projection", "fov_y_deg"), "projection.fov_y_deg");
    rejects(&without(ortho_example(), "/projection", "half_height"), "projection.half_height");
}

#[test]
fn sections_of_the_wrong_type_are_named() {
    rejects(&json!([1, 2, 3]), "camera");
    rejects(&json!("camera"), "camera");
    rejects(&with(spec_example(), "/image", json!([1024, 768])), "image");
    rejects(&with(spec_example(), "/view", json!("front")), "view");
    rejects(&with(spec_example(), "/projection", json!(null)), "projection");
}

#[test]
fn image_sizes_are_checked() {
    let reason = rejects(&with(spec_example(), "/image/width", json!(0)), "image.width");
    assert!(reason.contains("at least 1"), "{reason}");
    rejects(&with(spec_example(), "/image/height", json!(0)), "image.height");
    let reason = rejects(
        &with(spec_example(), "/image/height", json!(MAX_IMAGE_SIDE_PX + 1)),
        "image.height",
    );
    assert!(reason.contains(&MAX_IMAGE_SIDE_PX.to_string()), "{reason}");
    rejects(&with(spec_example(), "/image/width", json!(u64::MAX)), "image.width");
    for bad in [json!(640.5), json!(-640), json!("640"), json!(true), json!(null), json!([640])] {
        let reason = rejects(&with(spec_example(), "/image/width", bad.clone()), "image.width");
        assert!(reason.contains("integer"), "{bad}: {reason}");
    }
}

#[test]
fn eye_equal_to_target_is_rejected() {
    let value = with(spec_example(), "/view/target", json!([3.0, 2.0, 4.0]));
    let reason = rejects(&value, "view.target");
    assert!(reason.contains("view.eye"), "{reason}");
    // Far from the origin too.
    let value = with(
        with(spec_example(), "/view/eye", json!([1e6, 1e6, 1e6])),
        "/view/target",
        json!([1e6, 1e6, 1e6]),
    );
    rejects(&value, "view.target");
}

#[test]
fn up_parallel_to_the_view_direction_or_zero_is_rejected() {
    // Looking from (3,2,4) at the origin; up along (3,2,4) or its opposite is parallel.
    let reason = rejects(&with(spec_example(), "/view/up", json!([3.0, 2.0, 4.0])), "view.up");
    assert!(reason.contains("parallel"), "{reason}");
    rejects(&with(spec_example(), "/view/up", json!([-6.0, -4.0, -8.0])), "view.up");
    let reason = rejects(&with(spec_example(), "/view/up", json!([0.0, 0.0, 0.0])), "view.up");
    assert!(reason.contains("zero"), "{reason}");
    // Looking straight down with the default up (y) is parallel too.
    let value = without(with(spec_example(), "/view/eye", json!([0.0, 5.0, 0.0])), "/view", "up");
    rejects(&value, "view.up");
}

#[test]
fn vectors_must_be_three_numbers() {
    rejects(&with(spec_example(), "/view/eye", json!([1.0, 2.0])), "view.eye");
    rejects(&with(spec_example(), "/view/eye", json!([1.0, 2.0, 3.0, 4.0])), "view.eye");
    rejects(&with(spec_example(), "/view/eye", json!("3,2,4")), "view.eye");
    let reason =
        rejects(&with(spec_example(), "/view/target", json!([0.0, "x", 0.0])), "view.target[1]");
    assert!(reason.contains("number"), "{reason}");
    rejects(&with(spec_example(), "/view/up", json!([0.0, 1.0, null])), "view.up[2]");
}

#[test]
fn field_of_view_outside_1_180_is_rejected() {
    for fov in [
        json!(0),
        json!(0.0),
        json!(0.5),
        json!(180),
        json!(180.0),
        json!(-5),
        json!(1e308),
        json!(720),
    ] {
        let reason = rejects(
            &with(spec_example(), "/projection/fov_y_deg", fov.clone()),
            "projection.fov_y_deg",
        );
        assert!(reason.contains("[1, 180)"), "{fov}: {reason}");
    }
    let reason = rejects(
        &with(spec_example(), "/projection/fov_y_deg", json!("abc")),
        "projection.fov_y_deg",
    );
    assert!(reason.contains("number"), "{reason}");
    rejects(&with(spec_example(), "/projection/fov_y_deg", json!(null)), "projection.fov_y_deg");
    // Just inside is fine.
    parse(&with(spec_example(), "/projection/fov_y_deg", json!(1.0)));
    parse(&with(spec_example(), "/projection/fov_y_deg", json!(179.9)));
}

#[test]
fn perspective_near_must_be_positive() {
    for near in [json!(0), json!(0.0), json!(-0.5)] {
        let reason =
            rejects(&with(spec_example(), "/projection/near", near.clone()), "projection.near");
        assert!(reason.contains("positive"), "{near}: {reason}");
    }
    rejects(&with(spec_example(), "/projection/near", json!("0.1")), "projection.near");
    // Orthographic cameras may clip at or behind the eye.
    parse(&with(ortho_example(), "/projection/near", json!(-1.0)));
}

#[test]
fn far_must_exceed_near() {
    for (near, far) in [(1.0, 1.0), (1.0, 0.5), (0.01, -3.0)] {
        let value = with(
            with(spec_example(), "/projection/near", json!(near)),
            "/projection/far",
            json!(far),
        );
        let reason = rejects(&value, "projection.far");
        assert!(reason.contains("projection.near"), "{reason}");
        let value = with(
            with(ortho_example(), "/projection/near", json!(near)),
            "/projection/far",
            json!(far),
        );
        rejects(&value, "projection.far");
    }
    // The default far (100) against a near beyond it.
    rejects(
        &with(without(spec_example(), "/projection", "far"), "/projection/near", json!(200.0)),
        "projection.far",
    );
}

#[test]
fn orthographic_half_height_must_be_positive() {
    for h in [json!(0), json!(-1.5), json!("big")] {
        rejects(&with(ortho_example(), "/projection/half_height", h), "projection.half_height");
    }
}

#[test]
fn unknown_projection_type_is_rejected() {
    let reason =
        rejects(&with(spec_example(), "/projection/type", json!("fisheye")), "projection.type");
    assert!(
        reason.contains("fisheye")
            && reason.contains("perspective")
            && reason.contains("orthographic"),
        "{reason}"
    );
    rejects(&with(spec_example(), "/projection/type", json!("Perspective")), "projection.type");
    rejects(&with(spec_example(), "/projection/type", json!(1)), "projection.type");
}

#[test]
fn unknown_fields_are_rejected_by_path() {
    let reason = rejects(&with(spec_example(), "/lens", json!("wide")), "lens");
    assert!(reason.contains("unknown"), "{reason}");
    rejects(&with(spec_example(), "/image/depth", json!(3)), "image.depth");
    rejects(&with(spec_example(), "/view/roll", json!(3)), "view.roll");
    rejects(&with(spec_example(), "/projection/aperture", json!(2.8)), "projection.aperture");
    // Fields of the other projection type are unknown here.
    rejects(&with(spec_example(), "/projection/half_height", json!(1.5)), "projection.half_height");
    rejects(&with(ortho_example(), "/projection/fov_y_deg", json!(35.0)), "projection.fov_y_deg");
    // A matrix replaces the parametric fields, it does not sit beside them.
    let value = with(spec_example(), "/view/matrix", rows(&DMat4::IDENTITY));
    rejects(&value, "view.eye");
    let value =
        with(spec_example(), "/projection/matrix", perspective_rows(35.0, 4.0 / 3.0, 0.1, 10.0));
    // (`far` is the first of them in key order.)
    rejects(&value, "projection.far");
}

fn with_view_matrix(matrix: Value) -> Value {
    with(spec_example(), "/view", json!({ "matrix": matrix }))
}

fn with_projection_matrix(matrix: Value) -> Value {
    with(spec_example(), "/projection", json!({ "matrix": matrix }))
}

#[test]
fn view_matrix_shape_and_entries_are_checked() {
    let reason = rejects(
        &with_view_matrix(json!([[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, -5]])),
        "view.matrix",
    );
    assert!(reason.contains("4 rows"), "{reason}");
    rejects(
        &with_view_matrix(json!([1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, -5, 0, 0, 0, 1])),
        "view.matrix",
    );
    rejects(
        &with_view_matrix(json!([[1, 0, 0, 0], 0, [0, 0, 1, -5], [0, 0, 0, 1]])),
        "view.matrix[1]",
    );
    rejects(
        &with_view_matrix(json!([[1, 0, 0, 0], [0, 1, 0], [0, 0, 1, -5], [0, 0, 0, 1]])),
        "view.matrix[1]",
    );
    rejects(&with_view_matrix(json!("identity")), "view.matrix");
    let reason = rejects(
        &with_view_matrix(json!([[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, "x"], [0, 0, 0, 1]])),
        "view.matrix[2][3]",
    );
    assert!(reason.contains("number"), "{reason}");
}

#[test]
fn singular_or_projective_view_matrix_is_rejected() {
    let reason = rejects(
        &with_view_matrix(json!([[0, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, -5], [0, 0, 0, 1]])),
        "view.matrix",
    );
    assert!(reason.contains("singular"), "{reason}");
    rejects(
        &with_view_matrix(json!([[1, 2, 3, 0], [2, 4, 6, 0], [0, 0, 1, -5], [0, 0, 0, 1]])),
        "view.matrix",
    );
    let reason = rejects(
        &with_view_matrix(json!([[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, -5], [0, 0, 1, 1]])),
        "view.matrix",
    );
    assert!(reason.contains("last row"), "{reason}");
}

#[test]
fn projection_matrix_must_be_perspective_or_orthographic() {
    let good = perspective_rows(35.0, 4.0 / 3.0, 0.1, 10.0);
    for last in [
        json!([0, 0, 1, 0]),
        json!([0, 0, -1, 1]),
        json!([0, 1, 0, 0]),
        json!([0, 0, 0, -1]),
        json!([0, 0, 0, 0]),
    ] {
        let value = with_projection_matrix(good.clone());
        let value = with(value, "/projection/matrix/3", last.clone());
        let reason = rejects(&value, "projection.matrix");
        assert!(reason.contains("last row"), "{last}: {reason}");
    }
    // Right last row, but a zero row: singular.
    let value =
        with(with_projection_matrix(good.clone()), "/projection/matrix/1", json!([0, 0, 0, 0]));
    let reason = rejects(&value, "projection.matrix");
    assert!(reason.contains("singular"), "{reason}");
    rejects(
        &with(with_projection_matrix(good), "/projection/matrix/0/0", json!("f")),
        "projection.matrix[0][0]",
    );
}

#[test]
fn numbers_too_large_for_f64_name_their_field() {
    // serde_json cannot represent 1e999 (it would be +inf); the error must still say where.
    let text = spec_example().to_string();
    let cases = [
        ("\"fov_y_deg\":35.0", "\"fov_y_deg\":1e999", "projection.fov_y_deg"),
        ("\"near\":0.01", "\"near\":-1e999", "projection.near"),
        ("\"eye\":[3.0,2.0,4.0]", "\"eye\":[3.0,1E+999,4.0]", "view.eye[1]"),
        ("\"width\":1024", "\"width\":1e999", "image.width"),
        ("\"target\":[0.0,0.0,0.0]", "\"target\":[0.0,0.0,2e400]", "view.target[2]"),
    ];
    for (from, to, field) in cases {
        assert!(text.contains(from), "{text}");
        let reason = rejects_text(&text.replace(from, to), field);
        assert!(reason.contains("finite"), "{field}: {reason}");
    }
    // Pretty-printed, on a later line, inside a matrix.
    let mut value = spec_example();
    value["view"] =
        json!({ "matrix": [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 12345], [0, 0, 0, 1]] });
    let pretty = serde_json::to_string_pretty(&value).unwrap();
    let reason = rejects_text(&pretty.replace("12345", "-1.5e309"), "view.matrix[2][3]");
    assert!(reason.contains("-1.5e309"), "{reason}");
    // In an unknown field, and at the root.
    rejects_text(&text.replacen('{', "{\"zoom\": 1e999, ", 1), "zoom");
    rejects_text("1e999", "camera");
}

#[test]
fn non_finite_values_built_in_code_are_rejected() {
    // JSON text cannot hold NaN, but values built in code can try: serde_json turns them into
    // null, which must be rejected by name rather than read as 0.
    let value = with(spec_example(), "/projection/fov_y_deg", json!(f64::NAN));
    rejects(&value, "projection.fov_y_deg");
    let err =
        Camera::look_at(IMAGE, DVec3::new(f64::INFINITY, 0.0, 0.0), DVec3::ZERO, DVec3::Y, 35.0)
            .unwrap_err();
    rejects_err(err, "view.eye[0]");
    let err = Camera::look_at(IMAGE, DVec3::new(0.0, 0.0, 5.0), DVec3::ZERO, DVec3::Y, f64::NAN)
        .unwrap_err();
    rejects_err(err, "projection.fov_y_deg");
}

#[test]
fn invalid_json_text_is_a_json_error() {
    for text in ["", "{", "{\"image\": {\"width\": 10, \"height\": 10},}", "{'image': 1}", "nan"] {
        match Camera::from_json_str(text) {
            Err(CameraError::Json(e)) => assert!(e.to_string().contains("line"), "{e}"),
            other => panic!("{text:?}: expected a JSON error, got {other:?}"),
        }
    }
}

#[test]
fn clip_to_px_is_the_viewport_map() {
    let camera = parse(&spec_example());
    assert_eq!(camera.ndc_to_px(DVec2::new(-1.0, 1.0)), DVec2::ZERO);
    assert_eq!(camera.ndc_to_px(DVec2::new(1.0, -1.0)), DVec2::new(1024.0, 768.0));
    assert_eq!(camera.clip_to_px(DVec4::new(0.0, 0.0, 0.0, 2.0)), Some(CENTRE));
    assert_eq!(camera.clip_to_px(DVec4::new(0.0, 0.0, 0.0, 0.0)), None);
    assert_eq!(camera.clip_to_px(DVec4::new(0.0, 0.0, 0.0, -1.0)), None);
}

//! Sketch ingestion (SPEC §5): the real sketches against independent counts, every SVG path
//! command against analytic shapes, transforms and viewBox, hostile input, fitting to the
//! camera image, and round trips.

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use glam::{DAffine2, DVec2};
use human_perspective::io::camera::ImageSize;
use human_perspective::io::sketch::{
    FLATTEN_TOLERANCE_PX, Sketch, SketchError, SketchFormat, SketchLimits, Stroke, load_sketch,
    load_sketch_with_report, parse_sketch, parse_sketch_with_report,
};

fn sketches_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/data/sketches")
}

fn real(name: &str) -> PathBuf {
    sketches_dir().join(name)
}

const OPENSKETCH: [&str; 2] = ["opensketch-designer2-trash-bin.svg", "opensketch-prof5-bottle.svg"];
const DIFFERSKETCHING: [&str; 2] =
    ["differsketching-P004_0_0_GCN_Armor_cat.json", "differsketching-P021_8_1_SAH_210.json"];

fn limits() -> SketchLimits {
    SketchLimits::default()
}

fn svg_sketch(text: &str) -> Result<Sketch, SketchError> {
    parse_sketch(text.as_bytes(), SketchFormat::Svg, &limits())
}

/// A 200×200 px SVG around `body`.
fn svg(body: &str) -> String {
    format!(
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="200" height="200" viewBox="0 0 200 200">{body}</svg>"#
    )
}

fn strokes_of(body: &str) -> Vec<Vec<DVec2>> {
    match svg_sketch(&svg(body)) {
        Ok(sketch) => sketch.strokes.into_iter().map(|s| s.points_px).collect(),
        Err(e) => panic!("{body}: {e}"),
    }
}

fn single_stroke(body: &str) -> Vec<DVec2> {
    let strokes = strokes_of(body);
    assert_eq!(strokes.len(), 1, "{body}: {} strokes", strokes.len());
    strokes.into_iter().next().unwrap_or_default()
}

fn expect_err(result: Result<Sketch, SketchError>, what: &str) -> SketchError {
    match result {
        Ok(s) => panic!("{what}: expected an error, got a sketch of {} strokes", s.strokes.len()),
        Err(e) => e,
    }
}

fn v(x: f64, y: f64) -> DVec2 {
    DVec2::new(x, y)
}

/// Points agree to usvg's single precision (plus a little arithmetic).
fn assert_close(a: &[DVec2], b: &[DVec2], tol: f64, what: &str) {
    assert_eq!(a.len(), b.len(), "{what}: {} vs {} points\n{a:?}\n{b:?}", a.len(), b.len());
    for (i, (p, q)) in a.iter().zip(b).enumerate() {
        assert!(p.distance(*q) <= tol, "{what}: point {i}: {p} vs {q}");
    }
}

fn distance_to_polyline(p: DVec2, line: &[DVec2]) -> f64 {
    line.windows(2)
        .map(|w| {
            let (a, b) = (w[0], w[1]);
            let ab = b - a;
            let t = ((p - a).dot(ab) / ab.length_squared()).clamp(0.0, 1.0);
            p.distance(a + ab * t)
        })
        .fold(f64::INFINITY, f64::min)
}

fn cubic(p: [DVec2; 4], t: f64) -> DVec2 {
    let s = 1.0 - t;
    p[0] * (s * s * s) + p[1] * (3.0 * s * s * t) + p[2] * (3.0 * s * t * t) + p[3] * (t * t * t)
}

/// The flattened `points` of the Bézier `curve` (given as a function of t): they start and end
/// at its ends, every vertex lies on it, and every point of it is within the flattening
/// tolerance of the polyline.
fn assert_flattens(points: &[DVec2], curve: impl Fn(f64) -> DVec2, what: &str) {
    const N: usize = 20_000;
    let samples: Vec<DVec2> = (0..=N).map(|i| curve(i as f64 / N as f64)).collect();
    assert!(points[0].distance(samples[0]) < 1e-4, "{what}: starts at {}", points[0]);
    assert!(
        points[points.len() - 1].distance(samples[N]) < 1e-4,
        "{what}: ends at {}",
        points[points.len() - 1]
    );
    for (i, p) in points.iter().enumerate() {
        let d = samples.iter().map(|s| s.distance(*p)).fold(f64::INFINITY, f64::min);
        assert!(d < 0.03, "{what}: vertex {i} {p} is {d} px off the curve");
    }
    let worst = samples.iter().map(|s| distance_to_polyline(*s, points)).fold(0.0, f64::max);
    assert!(
        worst <= FLATTEN_TOLERANCE_PX + 1e-4,
        "{what}: the curve is {worst} px from the polyline"
    );
    assert!(points.len() > 4, "{what}: only {} points: the curve was not subdivided", points.len());
}

// ---------------------------------------------------------------------------------------
// The real sketches

/// Coordinates of one `d` attribute of the OpenSketch files, split into subpaths, read by a
/// plain scan (they use only absolute M and L with x y pairs).
fn raw_subpaths(d: &str) -> Vec<Vec<(f64, f64)>> {
    assert!(
        d.chars().filter(|c| c.is_ascii_alphabetic()).all(|c| c == 'M' || c == 'L'),
        "unexpected command in {d}"
    );
    let mut subpaths = Vec::new();
    for part in d.split('M').filter(|p| !p.trim().is_empty()) {
        let numbers: Vec<f64> = part
            .split(|c: char| c == 'L' || c == ',' || c.is_whitespace())
            .filter(|w| !w.is_empty())
            .map(|w| w.parse().unwrap_or_else(|e| panic!("{w}: {e}")))
            .collect();
        assert_eq!(numbers.len() % 2, 0, "odd coordinates in {part}");
        subpaths.push(numbers.chunks(2).map(|c| (c[0], c[1])).collect());
    }
    subpaths
}

fn d_attributes(text: &str) -> Vec<&str> {
    let mut out = Vec::new();
    let mut rest = text;
    while let Some(i) = rest.find(" d=\"") {
        rest = &rest[i + 4..];
        let end = rest.find('"').unwrap_or(rest.len());
        out.push(&rest[..end]);
        rest = &rest[end..];
    }
    out
}

/// Bounding box (min, max) of points read independently from a file.
fn raw_bounds(points: &[(f64, f64)]) -> (DVec2, DVec2) {
    let min = points.iter().fold(v(f64::INFINITY, f64::INFINITY), |m, p| m.min(v(p.0, p.1)));
    let max =
        points.iter().fold(v(f64::NEG_INFINITY, f64::NEG_INFINITY), |m, p| m.max(v(p.0, p.1)));
    (min, max)
}

fn distinct_points(points: &[(f64, f64)]) -> usize {
    let mut sorted: Vec<(f64, f64)> = points.to_vec();
    sorted.sort_by(|a, b| a.partial_cmp(b).unwrap_or(std::cmp::Ordering::Equal));
    sorted.dedup();
    sorted.len()
}

#[test]
fn opensketch_svgs_match_an_independent_reading_of_their_path_data() {
    for name in OPENSKETCH {
        let text = std::fs::read_to_string(real(name)).unwrap_or_else(|e| panic!("{name}: {e}"));
        // The comparison with raw numbers below is valid only without transforms, and with the
        // viewBox equal to the size.
        assert!(!text.contains("transform"), "{name} has transforms");
        assert!(
            text.contains(r#"height="512""#)
                && text.contains(r#"viewBox="0,0,512,512""#)
                && text.contains(r#"width="512""#)
        );
        let ds = d_attributes(&text);
        let m_commands: usize = ds.iter().map(|d| d.matches(['M', 'm']).count()).sum();
        let subpaths: Vec<Vec<(f64, f64)>> = ds.iter().flat_map(|d| raw_subpaths(d)).collect();
        assert_eq!(subpaths.len(), m_commands);
        let drawn: Vec<&Vec<(f64, f64)>> =
            subpaths.iter().filter(|s| distinct_points(s) >= 2).collect();
        let raw: Vec<(f64, f64)> = drawn.iter().flat_map(|s| s.iter().copied()).collect();
        let (min, max) = raw_bounds(&raw);

        let (sketch, report) = load_sketch_with_report(&real(name), &limits())
            .unwrap_or_else(|e| panic!("{name}: {e}"));
        assert_eq!(sketch.image, Some(ImageSize { width: 512, height: 512 }), "{name}");
        assert_eq!(report.input_strokes, m_commands, "{name}");
        assert_eq!(sketch.strokes.len(), drawn.len(), "{name}");
        assert_eq!(report.dropped_strokes, m_commands - drawn.len(), "{name}");
        let (lo, hi) = sketch.bounds().unwrap_or_else(|| panic!("{name}: no bounds"));
        // usvg keeps coordinates in f32: they equal the raw numbers rounded to f32.
        let f32_round = |p: DVec2| v(p.x as f32 as f64, p.y as f32 as f64);
        for (got, want) in [(lo, min), (hi, max)] {
            assert!(
                (got - f32_round(want)).abs().max_element() <= 1e-6,
                "{name}: extent {got} vs raw {want} (in f32)"
            );
            assert!((got - want).abs().max_element() <= 3e-5, "{name}: extent {got} vs raw {want}");
        }
        // Every output point is a raw point (the strokes are polylines: nothing to flatten).
        assert_eq!(sketch.point_count() + report.duplicate_points, raw.len(), "{name}");
        for s in &sketch.strokes {
            assert!(
                s.points_px.len() >= 2 && s.points_px.windows(2).all(|w| w[0] != w[1]),
                "{name}"
            );
        }
        println!(
            "{name}: {} strokes, {} points, bounds {lo} .. {hi}",
            sketch.strokes.len(),
            sketch.point_count()
        );
    }
}

#[test]
fn differsketching_jsons_match_an_independent_reading() {
    for name in DIFFERSKETCHING {
        let text = std::fs::read_to_string(real(name)).unwrap_or_else(|e| panic!("{name}: {e}"));
        let value: serde_json::Value =
            serde_json::from_str(&text).unwrap_or_else(|e| panic!("{name}: {e}"));
        let strokes = value["strokes"].as_array().unwrap_or_else(|| panic!("{name}: no strokes"));
        let paths: Vec<Vec<(f64, f64)>> = strokes
            .iter()
            .map(|s| {
                let path =
                    s["path"].as_array().unwrap_or_else(|| panic!("{name}: stroke without path"));
                path.iter()
                    .map(|p| (p[0].as_f64().unwrap_or(f64::NAN), p[1].as_f64().unwrap_or(f64::NAN)))
                    .collect()
            })
            .collect();
        let drawn: Vec<&Vec<(f64, f64)>> =
            paths.iter().filter(|p| distinct_points(p) >= 2).collect();
        let raw: Vec<(f64, f64)> = drawn.iter().flat_map(|s| s.iter().copied()).collect();
        let (min, max) = raw_bounds(&raw);

        let (sketch, report) = load_sketch_with_report(&real(name), &limits())
            .unwrap_or_else(|e| panic!("{name}: {e}"));
        assert_eq!(sketch.image, None, "{name}");
        assert_eq!(sketch.strokes.len(), drawn.len(), "{name}");
        assert_eq!(report.input_strokes, strokes.len(), "{name}");
        assert_eq!(report.dropped_strokes, strokes.len() - drawn.len(), "{name}");
        let (lo, hi) = sketch.bounds().unwrap_or_else(|| panic!("{name}: no bounds"));
        assert!(
            (lo - min).abs().max_element() <= 1e-6 && (hi - max).abs().max_element() <= 1e-6,
            "{name}: {lo} {hi} vs {min} {max}"
        );
        // Consecutive duplicates are gone, and nothing else.
        let consecutive_duplicates: usize =
            drawn.iter().map(|p| p.windows(2).filter(|w| w[0] == w[1]).count()).sum();
        assert_eq!(sketch.point_count(), raw.len() - consecutive_duplicates, "{name}");
        for s in &sketch.strokes {
            assert!(s.points_px.windows(2).all(|w| w[0] != w[1]), "{name}");
        }
        // The explicit format gives the same sketch as sniffing.
        let explicit = parse_sketch(text.as_bytes(), SketchFormat::DifferSketching, &limits())
            .unwrap_or_else(|e| panic!("{name}: {e}"));
        assert_eq!(explicit, sketch, "{name}");
        println!(
            "{name}: {} strokes, {} points, bounds {lo} .. {hi}",
            sketch.strokes.len(),
            sketch.point_count()
        );
    }
}

// ---------------------------------------------------------------------------------------
// Path commands

#[test]
fn lines_horizontal_vertical_absolute_and_relative() {
    let points = single_stroke(
        r#"<path d="M 10 10 H 50 V 50 h 20 v 20 L 100 100 l 10 -10" stroke="black" fill="none"/>"#,
    );
    let want = [
        v(10., 10.),
        v(50., 10.),
        v(50., 50.),
        v(70., 50.),
        v(70., 70.),
        v(100., 100.),
        v(110., 90.),
    ];
    assert_close(&points, &want, 1e-9, "H/V/h/v/L/l");
    // Coordinates after a moveto are implicit linetos; commas and signs without spaces.
    let points = single_stroke(r#"<path d="M10,10 20,10-5,15" stroke="black"/>"#);
    assert_close(&points, &[v(10., 10.), v(20., 10.), v(-5., 15.)], 1e-9, "implicit lineto");
}

#[test]
fn each_subpath_is_a_stroke_and_closepath_returns_to_its_start() {
    let strokes = strokes_of(
        r#"<path d="M 0 0 L 10 0 M 20 20 L 30 30 m 5 5 l 5 0 M 50 50 L 90 50 L 90 90 Z" stroke="black"/>"#,
    );
    assert_eq!(strokes.len(), 4);
    assert_close(&strokes[0], &[v(0., 0.), v(10., 0.)], 1e-9, "first");
    assert_close(&strokes[1], &[v(20., 20.), v(30., 30.)], 1e-9, "second");
    // A relative moveto is relative to the current point.
    assert_close(&strokes[2], &[v(35., 35.), v(40., 35.)], 1e-9, "relative moveto");
    assert_close(
        &strokes[3],
        &[v(50., 50.), v(90., 50.), v(90., 90.), v(50., 50.)],
        1e-9,
        "closed",
    );
    // After z the current point is the subpath's start (relative commands count from there).
    let strokes = strokes_of(r#"<path d="m 10 10 l 10 0 l 0 10 z m 5 0 l 0 5" stroke="black"/>"#);
    assert_eq!(strokes.len(), 2);
    assert_close(&strokes[0], &[v(10., 10.), v(20., 10.), v(20., 20.), v(10., 10.)], 1e-9, "z");
    assert_close(&strokes[1], &[v(15., 10.), v(15., 15.)], 1e-9, "after z");
}

#[test]
fn full_circle_of_two_arcs_stays_on_the_radius() {
    let (c, r) = (v(100., 100.), 50.0);
    for d in [
        "M 150 100 A 50 50 0 0 1 50 100 A 50 50 0 0 1 150 100 Z",
        "m 150 100 a 50 50 0 0 1 -100 0 a 50 50 0 1 1 100 0 z",
    ] {
        let points = single_stroke(&format!(r#"<path d="{d}" stroke="black" fill="none"/>"#));
        assert!(points.len() > 32, "{d}: {} points", points.len());
        assert!(points[0].distance(points[points.len() - 1]) < 1e-4, "{d}: not closed");
        for p in &points {
            assert!(
                (p.distance(c) - r).abs() <= 0.1,
                "{d}: {p} is {} from the centre",
                p.distance(c)
            );
        }
        // Flattening: the middle of every chord is within the tolerance of the circle.
        for w in points.windows(2) {
            let mid = (w[0] + w[1]) * 0.5;
            assert!(
                r - mid.distance(c) <= FLATTEN_TOLERANCE_PX + 0.01,
                "{d}: chord {w:?} is too long"
            );
        }
        // It goes all the way round: both half-planes are covered.
        assert!(points.iter().any(|p| p.y > 149.9) && points.iter().any(|p| p.y < 50.1), "{d}");
    }
}

#[test]
fn elliptical_arc_with_rotation_lies_on_its_ellipse() {
    // Half an ellipse, radii 60 and 30, rotated 30°, from one end of its major axis to the other.
    let (c, a, b, phi) = (v(100., 100.), 60.0, 30.0, 30f64.to_radians());
    let axis = v(phi.cos(), phi.sin());
    let (p0, p1) = (c + axis * a, c - axis * a);
    let points = single_stroke(&format!(
        r#"<path d="M {} {} A 60 30 30 0 1 {} {}" stroke="black" fill="none"/>"#,
        p0.x, p0.y, p1.x, p1.y
    ));
    for p in &points {
        let q = p - c;
        let (u, w) = (q.dot(axis), q.perp_dot(axis));
        let level = (u / a).powi(2) + (w / b).powi(2);
        assert!((level - 1.0).abs() < 0.01, "{p}: ellipse equation {level}");
    }
    assert!(points.len() > 16);
}

#[test]
fn cubic_and_its_relative_form_follow_the_bezier_formula() {
    let control = [v(10., 10.), v(10., 190.), v(190., 190.), v(190., 10.)];
    let absolute =
        single_stroke(r#"<path d="M 10 10 C 10 190 190 190 190 10" stroke="black" fill="none"/>"#);
    assert_flattens(&absolute, |t| cubic(control, t), "C");
    // Subdivision halves the parameter, so the midpoint B(1/2) is a vertex.
    let mid = cubic(control, 0.5);
    assert!(absolute.iter().any(|p| p.distance(mid) < 1e-4), "B(1/2) = {mid} is not a vertex");
    let relative =
        single_stroke(r#"<path d="m 10 10 c 0 180 180 180 180 0" stroke="black" fill="none"/>"#);
    assert_close(&relative, &absolute, 1e-4, "c");
}

#[test]
fn smooth_cubic_shorthand_reflects_the_previous_control_point() {
    let explicit = single_stroke(
        r#"<path d="M 10 100 C 30 20 70 20 90 100 C 110 180 150 180 170 100" stroke="black"/>"#,
    );
    let shorthand = single_stroke(
        r#"<path d="M 10 100 C 30 20 70 20 90 100 S 150 180 170 100" stroke="black"/>"#,
    );
    let relative =
        single_stroke(r#"<path d="M 10 100 c 20 -80 60 -80 80 0 s 60 80 80 0" stroke="black"/>"#);
    assert_close(&shorthand, &explicit, 1e-4, "S");
    assert_close(&relative, &explicit, 1e-4, "s");
    let second = [v(90., 100.), v(110., 180.), v(150., 180.), v(170., 100.)];
    let tail: Vec<DVec2> = explicit.iter().copied().skip_while(|p| p.x < 90.0 - 1e-9).collect();
    assert_flattens(&tail, |t| cubic(second, t), "S second half");
}

#[test]
fn quadratic_and_smooth_quadratic_shorthand() {
    let quad = |p: [DVec2; 3], t: f64| {
        p[0] * (1.0 - t).powi(2) + p[1] * (2.0 * (1.0 - t) * t) + p[2] * (t * t)
    };
    let control = [v(10., 10.), v(100., 190.), v(190., 10.)];
    let absolute = single_stroke(r#"<path d="M 10 10 Q 100 190 190 10" stroke="black"/>"#);
    assert_flattens(&absolute, |t| quad(control, t), "Q");
    assert!(absolute.iter().any(|p| p.distance(v(100., 100.)) < 1e-4), "Q midpoint");
    let relative = single_stroke(r#"<path d="m 10 10 q 90 180 180 0" stroke="black"/>"#);
    assert_close(&relative, &absolute, 1e-4, "q");

    let explicit =
        single_stroke(r#"<path d="M 10 100 Q 50 20 90 100 Q 130 180 170 100" stroke="black"/>"#);
    let shorthand =
        single_stroke(r#"<path d="M 10 100 Q 50 20 90 100 T 170 100" stroke="black"/>"#);
    let relative = single_stroke(r#"<path d="M 10 100 q 40 -80 80 0 t 80 0" stroke="black"/>"#);
    assert_close(&shorthand, &explicit, 1e-4, "T");
    assert_close(&relative, &explicit, 1e-4, "t");
}

#[test]
fn shapes_become_strokes() {
    let polyline =
        single_stroke(r#"<polyline points="10,10 50,10 50,50" stroke="black" fill="none"/>"#);
    assert_close(&polyline, &[v(10., 10.), v(50., 10.), v(50., 50.)], 1e-9, "polyline");
    let polygon = single_stroke(r#"<polygon points="10 10 50 10 50 50" stroke="black"/>"#);
    assert_close(
        &polygon,
        &[v(10., 10.), v(50., 10.), v(50., 50.), v(10., 10.)],
        1e-9,
        "polygon is closed",
    );
    let line = single_stroke(r#"<line x1="5" y1="6" x2="70" y2="80" stroke="black"/>"#);
    assert_close(&line, &[v(5., 6.), v(70., 80.)], 1e-9, "line");
    let rect =
        single_stroke(r#"<rect x="10" y="20" width="30" height="40" stroke="black" fill="none"/>"#);
    assert_close(
        &rect,
        &[v(10., 20.), v(40., 20.), v(40., 60.), v(10., 60.), v(10., 20.)],
        1e-9,
        "rect",
    );
    let circle = single_stroke(r#"<circle cx="100" cy="90" r="40" stroke="black" fill="none"/>"#);
    assert!(
        circle.iter().all(|p| (p.distance(v(100., 90.)) - 40.0).abs() <= 0.1) && circle.len() > 24,
        "circle"
    );
    let ellipse =
        single_stroke(r#"<ellipse cx="100" cy="90" rx="60" ry="20" stroke="black" fill="none"/>"#);
    assert!(
        ellipse.iter().all(|p| (((p.x - 100.) / 60.).powi(2) + ((p.y - 90.) / 20.).powi(2) - 1.0)
            .abs()
            < 0.01),
        "ellipse"
    );
    // A filled shape counts (it is not the background); an invisible one does not.
    assert_eq!(strokes_of(r#"<path d="M 10 10 L 60 10 L 30 50 Z" fill="black"/>"#).len(), 1);
    let e = expect_err(
        svg_sketch(&svg(r#"<path d="M 10 10 L 60 10" fill="none" stroke="none"/>"#)),
        "invisible",
    );
    assert!(matches!(e, SketchError::Empty { .. }), "{e}");
}

#[test]
fn nested_transforms_compose() {
    let points = single_stroke(
        r#"<g transform="translate(100 50)"><g transform="scale(2)"><g transform="rotate(90)">
             <path d="M 0 0 L 10 0 L 10 5" stroke="black"/></g></g></g>"#,
    );
    let m = DAffine2::from_translation(v(100., 50.))
        * DAffine2::from_scale(v(2., 2.))
        * DAffine2::from_angle(90f64.to_radians());
    let want: Vec<DVec2> =
        [v(0., 0.), v(10., 0.), v(10., 5.)].iter().map(|&p| m.transform_point2(p)).collect();
    assert_close(&points, &want, 1e-4, "translate·scale·rotate");
    // (10, 0) rotated by +90° in y-down SVG goes to (0, 10): clockwise on screen.
    assert!(points[1].distance(v(100., 70.)) < 1e-4, "{}", points[1]);

    let points = single_stroke(
        r#"<g transform="matrix(1 0.2 0.5 1 3 4)"><path transform="translate(10,20) rotate(30) scale(1.5,0.5)"
             d="M 0 0 L 10 10 L 20 0" stroke="black"/></g>"#,
    );
    let m = DAffine2::from_cols_array(&[1., 0.2, 0.5, 1., 3., 4.])
        * DAffine2::from_translation(v(10., 20.))
        * DAffine2::from_angle(30f64.to_radians())
        * DAffine2::from_scale(v(1.5, 0.5));
    let want: Vec<DVec2> =
        [v(0., 0.), v(10., 10.), v(20., 0.)].iter().map(|&p| m.transform_point2(p)).collect();
    assert_close(&points, &want, 1e-4, "matrix·(translate rotate scale)");

    // A scaled curve is flattened in pixels, after the transform.
    let points = single_stroke(
        r#"<g transform="scale(4)"><path d="M 0 0 Q 25 50 50 0" stroke="black"/></g>"#,
    );
    let quad = |t: f64| {
        (v(0., 0.) * (1.0 - t).powi(2) + v(25., 50.) * (2.0 * (1.0 - t) * t) + v(50., 0.) * (t * t))
            * 4.0
    };
    assert_flattens(&points, quad, "scaled Q");
}

#[test]
fn view_box_maps_onto_the_image() {
    let sketch = |root: &str| {
        svg_sketch(&format!(
            concat!(
                r#"<svg xmlns="http://www.w3.org/2000/svg" {root}>"#,
                r#"<path d="M 60 70 L 80 90" stroke="black"/></svg>"#
            ),
            root = root
        ))
        .unwrap_or_else(|e| panic!("{root}: {e}"))
    };
    let s = sketch(r#"width="500" height="500" viewBox="0 0 100 100""#);
    assert_eq!(s.image, Some(ImageSize { width: 500, height: 500 }));
    assert_close(&s.strokes[0].points_px, &[v(300., 350.), v(400., 450.)], 1e-3, "viewBox ×5");
    let s = sketch(r#"width="200px" height="200px" viewBox="50 50 100 100""#);
    assert_close(&s.strokes[0].points_px, &[v(20., 40.), v(60., 80.)], 1e-4, "viewBox offset");
    // Letterboxing (xMidYMid meet): a 100×100 viewBox in 400×200 is scaled by 2 and centred.
    let s = sketch(r#"width="400" height="200" viewBox="0 0 100 100""#);
    assert_close(&s.strokes[0].points_px, &[v(220., 140.), v(260., 180.)], 1e-4, "meet");
    let s = sketch(r#"width="400" height="200" viewBox="0 0 100 100" preserveAspectRatio="none""#);
    assert_close(&s.strokes[0].points_px, &[v(240., 140.), v(320., 180.)], 1e-4, "none");
    // Sizes in other units: the viewBox is the image, its user units the pixels.
    let s = sketch(r#"width="210mm" height="297mm" viewBox="0 0 210 297""#);
    assert_eq!(s.image, Some(ImageSize { width: 210, height: 297 }));
    assert_close(&s.strokes[0].points_px, &[v(60., 70.), v(80., 90.)], 1e-3, "mm");
    let s = sketch(r#"viewBox="10 20 300 200""#);
    assert_eq!(s.image, Some(ImageSize { width: 300, height: 200 }));
    assert_close(&s.strokes[0].points_px, &[v(50., 50.), v(70., 70.)], 1e-4, "viewBox only");
    // No size at all: user units are pixels, the camera's image will be used.
    let s = sketch("");
    assert_eq!(s.image, None);
    assert_close(&s.strokes[0].points_px, &[v(60., 70.), v(80., 90.)], 1e-9, "unsized");
    // A fractional size is rounded, and the points follow.
    let s = sketch(r#"width="99.6" height="99.6" viewBox="0 0 100 100""#);
    assert_eq!(s.image, Some(ImageSize { width: 100, height: 100 }));
    assert_close(&s.strokes[0].points_px, &[v(60., 70.), v(80., 90.)], 1e-3, "rounded");
    let s = sketch(r#"width="99.6" height="50.4" viewBox="0 0 100 50""#);
    assert_eq!(s.image, Some(ImageSize { width: 100, height: 50 }));
    let s = sketch(r#"width="2in" height="1in""#);
    assert_eq!(
        s.image,
        Some(ImageSize { width: 192, height: 96 }),
        "inches at 96 dpi without a viewBox"
    );
    for (root, needle) in [
        (r#"width="0" height="10""#, "`width` is 0 px"),
        (r#"width="10" height="-3""#, "`height` is -3 px"),
        (r#"width="100%" viewBox="0 0 100000 10""#, "viewBox width is 100000 px"),
        (r#"width="10""#, "only one of"),
    ] {
        let text = format!(
            r#"<svg xmlns="http://www.w3.org/2000/svg" {root}><path d="M 0 0 L 1 1" stroke="black"/></svg>"#
        );
        let e = expect_err(svg_sketch(&text), root);
        assert!(
            matches!(e, SketchError::ImageSize { .. }) && e.to_string().contains(needle),
            "{root}: {e}"
        );
    }
}

#[test]
fn css_and_use_are_applied() {
    // A class that hides an element, and a `use` of a definition (which is not drawn itself).
    let strokes = strokes_of(
        r##"<style>.gone { display: none }</style>
           <defs><path id="p" d="M 0 0 L 10 0" stroke="black"/></defs>
           <use href="#p" x="5" y="7"/>
           <path class="gone" d="M 50 50 L 60 60" stroke="black"/>"##,
    );
    assert_eq!(strokes.len(), 1);
    assert_close(&strokes[0], &[v(5., 7.), v(15., 7.)], 1e-4, "use");
}

// ---------------------------------------------------------------------------------------
// Hostile input

#[test]
fn external_entities_are_never_resolved() {
    let xxe = r#"<?xml version="1.0"?>
<!DOCTYPE svg [ <!ENTITY xxe SYSTEM "file:///etc/passwd"> ]>
<svg xmlns="http://www.w3.org/2000/svg" width="100" height="100"><desc>&xxe;</desc>
<path id="&xxe;" d="M 0 0 L 10 10" stroke="black"/></svg>"#;
    let e = expect_err(svg_sketch(xxe), "XXE");
    let message = e.to_string();
    assert!(matches!(e, SketchError::Entity { .. }), "{message}");
    assert!(message.contains("`xxe`") && message.contains("external"), "{message}");
    assert!(!message.contains("root:"), "file content leaked: {message}");
    // Declared but unused: harmless, ignored. So is a DTD reference, which is never fetched.
    let unused = r#"<!DOCTYPE svg [ <!ENTITY xxe SYSTEM "file:///etc/passwd"> ]>
<svg xmlns="http://www.w3.org/2000/svg" width="100" height="100">
<path id="a" d="M 0 0 L 10 10" stroke="black"/></svg>"#;
    assert_eq!(svg_sketch(unused).map(|s| s.strokes.len()).ok(), Some(1));
    let public = r#"<?xml version="1.0" standalone="no"?>
<!DOCTYPE svg PUBLIC "-//W3C//DTD SVG 1.1//EN" "http://www.w3.org/Graphics/SVG/1.1/DTD/svg11.dtd">
<svg xmlns="http://www.w3.org/2000/svg" width="100" height="100"><path d="M 0 0 L 10 10" stroke="black"/></svg>"#;
    assert_eq!(svg_sketch(public).map(|s| s.strokes.len()).ok(), Some(1));
    // Small internal entities, as Illustrator writes them, work.
    let illustrator = r#"<!DOCTYPE svg [ <!ENTITY ns_svg "http://www.w3.org/2000/svg"> <!ENTITY d "M 0 0 L 10 10"> ]>
<svg xmlns="&ns_svg;" width="100" height="100"><path d="&d;" stroke="black"/></svg>"#;
    let s = svg_sketch(illustrator).unwrap_or_else(|e| panic!("{e}"));
    assert_close(&s.strokes[0].points_px, &[v(0., 0.), v(10., 10.)], 1e-9, "entity in d");
}

#[test]
fn images_and_external_references_are_not_loaded() {
    let passwd = svg(r#"<image href="file:///etc/passwd" width="100" height="100"/>
        <image xmlns:xlink="http://www.w3.org/1999/xlink" xlink:href="/etc/passwd" width="10" height="10"/>
        <use href="http://example.com/strokes.svg#a"/><use href="other.svg#a"/>
        <path d="M 0 0 L 10 10" stroke="black"/>"#);
    let s = svg_sketch(&passwd).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(s.strokes.len(), 1, "only the path is a stroke");
    let only_image = svg(r#"<image href="file:///etc/passwd" width="100" height="100"/>"#);
    assert!(matches!(expect_err(svg_sketch(&only_image), "image only"), SketchError::Empty { .. }));
    // An SVG inside a data URL is not parsed either (its strokes would count otherwise).
    let inner = concat!(
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="10" height="10">"#,
        r#"<path d="M0 0 L9 9" stroke="black"/></svg>"#
    );
    let data_url = svg(&format!(
        r#"<image href="data:image/svg+xml;utf8,{}" width="100" height="100"/>"#,
        inner.replace('"', "'").replace('<', "%3C").replace('>', "%3E")
    ));
    assert!(matches!(
        expect_err(svg_sketch(&data_url), "data URL image"),
        SketchError::Empty { .. }
    ));
}

#[test]
fn entity_expansion_bombs_fail_fast() {
    let mut laughs = String::from("<!DOCTYPE svg [\n<!ENTITY lol \"lol\">\n");
    for i in 1..=9 {
        let prev = if i == 1 { "lol".to_string() } else { format!("lol{}", i - 1) };
        laughs.push_str(&format!("<!ENTITY lol{i} \"{}\">\n", format!("&{prev};").repeat(10)));
    }
    laughs.push_str(
        "]>\n<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"10\" height=\"10\">\
         <desc>&lol9;</desc><path d=\"M0 0 L1 1\" stroke=\"black\"/></svg>",
    );
    // Wide rather than deep: a 100 kB entity used 1000 times (roxmltree alone would build it).
    let wide = format!(
        "<!DOCTYPE svg [<!ENTITY big \"{}\">]>\n\
         <svg xmlns=\"http://www.w3.org/2000/svg\" width=\"10\" height=\"10\"><desc>{}</desc></svg>",
        "x".repeat(100_000),
        "&big;".repeat(1000)
    );
    let looped = "<!DOCTYPE svg [<!ENTITY a \"&b;\"><!ENTITY b \"&a;\">]>\
                  <svg xmlns=\"http://www.w3.org/2000/svg\"><desc>&a;</desc></svg>";
    for (name, text) in
        [("billion laughs", laughs.as_str()), ("wide", wide.as_str()), ("loop", looped)]
    {
        let start = Instant::now();
        let e = expect_err(svg_sketch(text), name);
        assert!(start.elapsed() < Duration::from_secs(2), "{name} took {:?}", start.elapsed());
        assert!(matches!(e, SketchError::Entity { .. }), "{name}: {e}");
        assert!(e.to_string().contains("entit"), "{name}: {e}");
    }
}

#[test]
fn use_and_marker_bombs_hit_the_limits_before_expanding() {
    // Ten levels of ten `use` each: 10^10 copies of one path.
    let mut defs = String::from(r#"<path id="l0" d="M 0 0 L 1 1" stroke="black"/>"#);
    for i in 1..=10 {
        let uses: String = (0..10).map(|_| format!(r##"<use href="#l{}"/>"##, i - 1)).collect();
        defs.push_str(&format!(r#"<g id="l{i}">{uses}</g>"#));
    }
    let bomb = svg(&format!(r##"<defs>{defs}</defs><use href="#l10"/>"##));
    let start = Instant::now();
    let e = expect_err(svg_sketch(&bomb), "use bomb");
    assert!(matches!(e, SketchError::TooManyStrokes { limit: 100_000 }), "{e}");
    assert!(start.elapsed() < Duration::from_secs(2), "took {:?}", start.elapsed());
    // A marker with content, drawn at every vertex of a long path.
    let vertices: String = (0..20_000).map(|i| format!(" L {} {}", i % 100, i / 100)).collect();
    let marker = svg(&format!(
        concat!(
            r#"<marker id="m"><path d="M0 0 L1 1 M2 2 L3 3 M4 4 L5 5 M6 6 L7 7 M8 8 L9 9" stroke="black"/>"#,
            r#"</marker><path d="M 0 0{vertices}" stroke="black" marker-mid="url(#m)"/>"#
        ),
        vertices = vertices
    ));
    let e = expect_err(svg_sketch(&marker), "marker bomb");
    assert!(matches!(e, SketchError::TooManyStrokes { .. }), "{e}");
    // Cycles of `use` are an error in SVG, direct or not.
    for cycle in [
        r##"<g id="a"><use id="u" href="#b"/><path d="M0 0 L5 5" stroke="black"/></g><g id="b"><use href="#a"/></g>"##,
        r##"<g id="a"><use id="u" href="#a"/><path d="M0 0 L5 5" stroke="black"/></g>"##,
    ] {
        let e = expect_err(svg_sketch(&svg(cycle)), cycle);
        assert!(
            matches!(e, SketchError::SvgElement { .. }) && e.to_string().contains("cycle"),
            "{cycle}: {e}"
        );
    }
}

#[test]
fn size_and_count_limits() {
    let small = SketchLimits { max_bytes: 100, ..SketchLimits::default() };
    let text = svg(r#"<path d="M 0 0 L 10 10" stroke="black"/>"#);
    let e = expect_err(parse_sketch(text.as_bytes(), SketchFormat::Svg, &small), "max_bytes");
    assert!(
        matches!(e, SketchError::TooLarge { bytes, limit: 100 } if bytes == text.len() as u64),
        "{e}"
    );
    assert!(e.to_string().contains("limit of 100 bytes"), "{e}");
    let dir = tempfile::tempdir().unwrap_or_else(|e| panic!("{e}"));
    let file = dir.path().join("big.svg");
    std::fs::write(&file, &text).unwrap_or_else(|e| panic!("{e}"));
    assert!(matches!(load_sketch(&file, &small), Err(SketchError::TooLarge { .. })));

    let few = SketchLimits { max_strokes: 10, max_points: 100, ..SketchLimits::default() };
    let paths: String =
        (0..11).map(|i| format!(r#"<path d="M 0 {i} L 10 {i}" stroke="black"/>"#)).collect();
    let e =
        expect_err(parse_sketch(svg(&paths).as_bytes(), SketchFormat::Svg, &few), "SVG strokes");
    assert!(matches!(e, SketchError::TooManyStrokes { limit: 10 }), "{e}");
    assert!(e.to_string().contains("more than 10 strokes"), "{e}");
    let ten: String =
        (0..10).map(|i| format!(r#"<path d="M 0 {i} L 10 {i}" stroke="black"/>"#)).collect();
    assert!(
        parse_sketch(svg(&ten).as_bytes(), SketchFormat::Svg, &few).is_ok(),
        "10 strokes are within the limit"
    );
    // Subpaths count as strokes.
    let subpaths: String = (0..11).map(|i| format!("M 0 {i} L 10 {i} ")).collect();
    let e = expect_err(
        parse_sketch(
            svg(&format!(r#"<path d="{subpaths}" stroke="black"/>"#)).as_bytes(),
            SketchFormat::Svg,
            &few,
        ),
        "subpaths",
    );
    assert!(matches!(e, SketchError::TooManyStrokes { .. }), "{e}");
    let strokes: Vec<String> =
        (0..11).map(|i| format!("{{\"points\": [[0, {i}], [1, {i}]]}}")).collect();
    let json = format!("{{\"strokes\": [{}]}}", strokes.join(","));
    let e =
        expect_err(parse_sketch(json.as_bytes(), SketchFormat::StrokesJson, &few), "JSON strokes");
    assert!(matches!(e, SketchError::TooManyStrokes { limit: 10 }), "{e}");
    // Points are counted after flattening: one long curve is too many.
    let e = expect_err(
        parse_sketch(
            svg(r#"<circle cx="100" cy="100" r="90" stroke="black"/>"#).as_bytes(),
            SketchFormat::Svg,
            &SketchLimits { max_points: 20, ..few },
        ),
        "points",
    );
    assert!(matches!(e, SketchError::TooManyPoints { limit: 20 }), "{e}");
    let points: Vec<String> = (0..101).map(|i| format!("[{i}, 0]")).collect();
    let json = format!("{{\"strokes\": [{{\"points\": [{}]}}]}}", points.join(","));
    let e =
        expect_err(parse_sketch(json.as_bytes(), SketchFormat::StrokesJson, &few), "JSON points");
    assert!(matches!(e, SketchError::TooManyPoints { limit: 100 }), "{e}");
}

#[test]
fn malformed_svg_files_are_rejected_with_the_reason() {
    let bottle = std::fs::read(real(OPENSKETCH[1])).unwrap_or_else(|e| panic!("{e}"));
    let e = expect_err(parse_sketch(&bottle[..5000], SketchFormat::Svg, &limits()), "truncated");
    assert!(matches!(e, SketchError::Xml(_)), "{e}");
    assert!(e.to_string().contains("XML"), "{e}");

    let e = expect_err(svg_sketch("<html><body><p>hi</p></body></html>"), "html");
    assert!(matches!(e, SketchError::NotSvg { .. }) && e.to_string().contains("<html>"), "{e}");
    let e = expect_err(
        svg_sketch(r#"<svg width="10" height="10"><path d="M0 0 L1 1"/></svg>"#),
        "no namespace",
    );
    assert!(matches!(e, SketchError::NotSvg { .. }) && e.to_string().contains("namespace"), "{e}");

    let garbage: Vec<u8> =
        (0..4096u32).map(|i| (i.wrapping_mul(2_654_435_761) >> 13) as u8).collect();
    let e = expect_err(parse_sketch(&garbage, SketchFormat::Svg, &limits()), "garbage SVG");
    assert!(matches!(e, SketchError::NotText { .. }), "{e}");
    let e =
        expect_err(parse_sketch(&garbage, SketchFormat::StrokesJson, &limits()), "garbage JSON");
    assert!(matches!(e, SketchError::Json(_)), "{e}");
    let e =
        expect_err(parse_sketch(&[0x1f, 0x8b, 8, 0, 0, 0], SketchFormat::Svg, &limits()), "svgz");
    assert!(matches!(e, SketchError::NotSvg { .. }) && e.to_string().contains("svgz"), "{e}");
    let e = expect_err(svg_sketch("  \n "), "blank");
    assert!(matches!(e, SketchError::Xml(_)), "{e}");
}

#[test]
fn bad_numbers_in_svg_name_the_element() {
    for (body, needle) in [
        (r#"<path id="bad" d="M 0 0 L NaN 5" stroke="black"/>"#, "path data"),
        (r#"<path id="bad" d="M 0 0 L 1e999 5" stroke="black"/>"#, "path data"),
        (r#"<path id="bad" d="M 0 0 L 1e300 5" stroke="black"/>"#, "too large"),
        (r#"<path id="bad" d="L 0 0 L 5 5" stroke="black"/>"#, "path data"),
        (r#"<path id="bad" d="M 0 0 L 5 5" transform="rotate(abc)" stroke="black"/>"#, "transform"),
        (r#"<polyline id="bad" points="0 0 5 5 7" stroke="black"/>"#, "points"),
        (r#"<polyline id="bad" points="0 0 5 inf" stroke="black"/>"#, "points"),
        (r#"<circle id="bad" cx="1" cy="1" r="NaN" stroke="black"/>"#, "`r`"),
        (r#"<path id="bad" d="M 0 0 L 1e9 5" stroke="black"/>"#, "max_outside_images"),
        (
            r#"<g transform="scale(1e30)"><path id="bad" d="M 0 0 L 1 1" stroke="black"/></g>"#,
            "max_outside_images",
        ),
    ] {
        let e = expect_err(svg_sketch(&svg(body)), body);
        let message = e.to_string();
        assert!(matches!(e, SketchError::SvgElement { .. }), "{body}: {message}");
        assert!(message.contains("bad") && message.contains(needle), "{body}: {message}");
    }
    // Line numbers are given for elements of the file.
    let e = expect_err(svg_sketch(&svg("\n\n<path d=\"M 0 0 L x\" stroke=\"black\"/>")), "line");
    assert!(e.to_string().contains("<path> at line 3"), "{e}");
}

#[test]
fn bad_json_names_stroke_and_point() {
    let parse = |text: &str, format| parse_sketch(text.as_bytes(), format, &limits());
    let e = expect_err(
        parse(
            r#"{"strokes": [{"points": [[0, 0], [1, 1]]}, {"points": [[0, 0], [1, 2], [3, 1e999]]}]}"#,
            SketchFormat::StrokesJson,
        ),
        "1e999",
    );
    assert!(
        matches!(&e, SketchError::NonFinite { stroke: 1, point: 2, value } if value == "1e999"),
        "{e:?}"
    );
    assert!(e.to_string().contains("stroke 1, point 2") && e.to_string().contains("1e999"), "{e}");
    let e = expect_err(
        parse(r#"{"strokes": [{"path": [[-1e999, 0], [1, 1]]}]}"#, SketchFormat::DifferSketching),
        "-1e999",
    );
    assert!(
        matches!(&e, SketchError::NonFinite { stroke: 0, point: 0, value } if value == "-1e999"),
        "{e:?}"
    );
    let e = expect_err(
        parse(r#"{"strokes": [{"points": [[0, 0], [1e300, 1]]}]}"#, SketchFormat::StrokesJson),
        "1e300",
    );
    assert!(matches!(e, SketchError::OutOfRange { stroke: 0, point: 1, .. }), "{e:?}");

    let e = expect_err(
        parse(r#"{"strokes": [{"points": [[1, 1]]}]}"#, SketchFormat::StrokesJson),
        "one point",
    );
    assert!(matches!(e, SketchError::Empty { input_strokes: 1, dropped: 1 }), "{e}");
    assert!(e.to_string().contains("no strokes with at least 2 distinct points"), "{e}");
    let text = r#"{"strokes": [{"points": [[1, 1]]}, {"points": [[2, 2], [2, 2], [2, 2]]},
        {"points": [[0, 0], [0, 0], [5, 5], [5, 5], [0, 0]]}]}"#;
    let (s, report) =
        parse_sketch_with_report(text.as_bytes(), SketchFormat::StrokesJson, &limits())
            .unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(s.strokes, vec![Stroke { points_px: vec![v(0., 0.), v(5., 5.), v(0., 0.)] }]);
    assert_eq!((report.input_strokes, report.dropped_strokes, report.duplicate_points), (3, 2, 4));

    for (text, field, needle) in [
        (r#"{"strokes": [{"points": "abc"}]}"#, "strokes[0].points", "invalid type"),
        (
            r#"{"strokes": [{"points": [[0, 0]]}, {"points": [[1, "x"]]}]}"#,
            "strokes[1].points[0]",
            "invalid type",
        ),
        (r#"{"strokes": [{"points": [[0, 0, 0]]}]}"#, "strokes[0].points[0]", "more than two"),
        (r#"{"strokes": [{"points": [[0]]}]}"#, "strokes[0].points[0]", "invalid length"),
        (r#"{"strokes": [[[0, 0], [1, 1]]]}"#, "strokes[0]", "stroke object"),
        (r#"{"strokes": 5}"#, "strokes", "array of strokes"),
        (r#"{"strokes": [{"pts": [[0, 0], [1, 1]]}]}"#, "strokes[0]", "no `points`"),
        (r#"{"image": {"width": 512}}"#, "strokes", "missing"),
        (
            r#"{"image": {"width": 0, "height": 10}, "strokes": [{"points": [[0, 0], [1, 1]]}]}"#,
            "image.width",
            "between 1",
        ),
        (
            r#"{"image": {"width": 10, "height": 10, "depth": 3}, "strokes": [{"points": [[0, 0], [1, 1]]}]}"#,
            "image.depth",
            "unknown",
        ),
        (r#"[1, 2]"#, "sketch", "object"),
    ] {
        let e = expect_err(parse(text, SketchFormat::StrokesJson), text);
        assert!(
            matches!(&e, SketchError::JsonField { field: f, .. } if f == field),
            "{text}: {e:?}"
        );
        assert!(e.to_string().contains(needle), "{text}: {e}");
    }
    let e = expect_err(
        parse(r#"{"strokes": [{"path": [[0, 0], [1, 1]]}]}"#, SketchFormat::StrokesJson),
        "path in StrokesJson",
    );
    assert!(e.to_string().contains("strokes[0]") && e.to_string().contains("`points`"), "{e}");
    let e = expect_err(
        parse(r#"{"strokes": [{"points": [[0, 0], [1, 1]]}"#, SketchFormat::StrokesJson),
        "truncated",
    );
    assert!(matches!(e, SketchError::Json(_)) && e.to_string().contains("line 1"), "{e}");
}

#[test]
fn files_are_sniffed_by_extension_and_content() {
    let dir = tempfile::tempdir().unwrap_or_else(|e| panic!("{e}"));
    let write = |name: &str, text: &str| {
        let path = dir.path().join(name);
        std::fs::write(&path, text).unwrap_or_else(|e| panic!("{e}"));
        path
    };
    let e = expect_err(load_sketch(&write("strokes.txt", "{}"), &limits()), ".txt");
    assert!(
        matches!(e, SketchError::UnknownFormat { .. })
            && e.to_string().contains(".txt")
            && e.to_string().contains("strokes.txt"),
        "{e}"
    );
    let e = expect_err(load_sketch(&write("noext", "{}"), &limits()), "no extension");
    assert!(matches!(e, SketchError::UnknownFormat { .. }), "{e}");
    let camera = r#"{"image": {"width": 10, "height": 10}, "view": {}, "projection": {}}"#;
    let e = expect_err(load_sketch(&write("camera.json", camera), &limits()), "camera JSON");
    assert!(
        matches!(e, SketchError::UnknownFormat { .. }) && e.to_string().contains("strokes"),
        "{e}"
    );
    let e =
        expect_err(load_sketch(&write("list.json", "[[0, 0], [1, 1]]"), &limits()), "array JSON");
    assert!(matches!(e, SketchError::UnknownFormat { .. }), "{e}");
    let e = expect_err(
        load_sketch(&write("other.json", r#"{"strokes": [{"xy": []}]}"#), &limits()),
        "neither key",
    );
    assert!(
        matches!(e, SketchError::UnknownFormat { .. }) && e.to_string().contains("`path`"),
        "{e}"
    );
    let e = expect_err(load_sketch(&dir.path().join("missing.svg"), &limits()), "missing");
    assert!(matches!(e, SketchError::Read { .. }) && e.to_string().contains("missing.svg"), "{e}");

    let own = write(
        "own.JSON",
        r#"{"image": {"width": 64, "height": 32}, "strokes": [{"points": [[0, 0], [1.5, 2]]}]}"#,
    );
    let s = load_sketch(&own, &limits()).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(s.image, Some(ImageSize { width: 64, height: 32 }));
    // DifferSketching files carry no image size; one written in is not theirs.
    let differ = write(
        "d.json",
        r#"{"image": {"width": 64, "height": 32},
            "strokes": [{"id": 1, "path": [[0, 0], [1, 2]], "pressure": [0.1, 0.2]}], "undo_count": 0}"#,
    );
    let s = load_sketch(&differ, &limits()).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!((s.image, s.strokes.len()), (None, 1));
    let svg_file = write("s.Svg", &svg(r#"<path d="M 0 0 L 10 10" stroke="black"/>"#));
    assert_eq!(load_sketch(&svg_file, &limits()).map(|s| s.strokes.len()).ok(), Some(1));
}

// ---------------------------------------------------------------------------------------
// Fitting to the camera's image, and the accessors

fn square_sketch(image: Option<ImageSize>) -> Sketch {
    Sketch {
        image,
        strokes: vec![Stroke { points_px: vec![v(10., 20.), v(400., 300.), v(512., 0.)] }],
    }
}

#[test]
fn fit_to_image_adopts_keeps_rescales_or_refuses() {
    let size = |width, height| ImageSize { width, height };
    let adopted =
        square_sketch(None).fit_to_image(size(800, 600), false).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(adopted, Sketch { image: Some(size(800, 600)), ..square_sketch(None) });
    let same = square_sketch(Some(size(512, 512)))
        .fit_to_image(size(512, 512), false)
        .unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(same, square_sketch(Some(size(512, 512))));
    let doubled = square_sketch(Some(size(512, 512)))
        .fit_to_image(size(1024, 1024), true)
        .unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(doubled.image, Some(size(1024, 1024)));
    assert_close(
        &doubled.strokes[0].points_px,
        &[v(20., 40.), v(800., 600.), v(1024., 0.)],
        1e-12,
        "×2",
    );
    // Within 1%: 512×512 → 1010×1000 scales x and y separately.
    let near = square_sketch(Some(size(512, 512)))
        .fit_to_image(size(1010, 1000), true)
        .unwrap_or_else(|e| panic!("{e}"));
    assert!(
        (near.strokes[0].points_px[1] - v(400. * 1010. / 512., 300. * 1000. / 512.)).length()
            < 1e-9
    );

    let e = square_sketch(Some(size(512, 512))).fit_to_image(size(1024, 768), false).err();
    let e = e.unwrap_or_else(|| panic!("mismatch accepted"));
    assert!(matches!(e, SketchError::ImageMismatch { .. }), "{e}");
    assert!(e.to_string().contains("512x512") && e.to_string().contains("1024x768"), "{e}");
    let e = square_sketch(Some(size(512, 512))).fit_to_image(size(1024, 768), true).err();
    assert!(matches!(e, Some(SketchError::AspectMismatch { .. })), "{e:?}");
    let e = square_sketch(Some(size(512, 512))).fit_to_image(size(1024, 1012), true).err();
    assert!(matches!(e, Some(SketchError::AspectMismatch { .. })), "1.2% off: {e:?}");
}

#[test]
fn bounds_and_point_count() {
    let s = square_sketch(None);
    assert_eq!(s.point_count(), 3);
    assert_eq!(s.bounds(), Some((v(10., 0.), v(512., 300.))));
    let empty = Sketch { image: None, strokes: vec![] };
    assert_eq!((empty.point_count(), empty.bounds()), (0, None));
}

// ---------------------------------------------------------------------------------------
// Round trips

#[test]
fn json_round_trip_is_exact() {
    for name in OPENSKETCH.iter().chain(&DIFFERSKETCHING) {
        let sketch = load_sketch(&real(name), &limits()).unwrap_or_else(|e| panic!("{name}: {e}"));
        let text = sketch.to_json().to_string();
        let back = parse_sketch(text.as_bytes(), SketchFormat::StrokesJson, &limits())
            .unwrap_or_else(|e| panic!("{name}: {e}"));
        assert_eq!(back, sketch, "{name}");
    }
    let fractional = Sketch {
        image: Some(ImageSize { width: 7000, height: 3100 }),
        strokes: vec![Stroke {
            points_px: vec![v(0.1, 1.0 / 3.0), v(-2.5e-7, 6.02e23 / 1e20), v(1e-300, 5.0)],
        }],
    };
    let text = fractional.to_json().to_string();
    assert_eq!(
        parse_sketch(text.as_bytes(), SketchFormat::StrokesJson, &limits()).ok(),
        Some(fractional)
    );
}

#[test]
fn svg_round_trip_keeps_the_points() {
    let mut sketches: Vec<(String, Sketch)> = OPENSKETCH
        .iter()
        .map(|name| {
            (
                name.to_string(),
                load_sketch(&real(name), &limits()).unwrap_or_else(|e| panic!("{name}: {e}")),
            )
        })
        .collect();
    for name in DIFFERSKETCHING {
        let s = load_sketch(&real(name), &limits()).unwrap_or_else(|e| panic!("{name}: {e}"));
        let fitted = s
            .fit_to_image(ImageSize { width: 800, height: 800 }, false)
            .unwrap_or_else(|e| panic!("{e}"));
        sketches.push((name.to_string(), fitted));
    }
    let out = Path::new(env!("CARGO_MANIFEST_DIR")).join("target/test-output");
    std::fs::create_dir_all(&out).unwrap_or_else(|e| panic!("{e}"));
    for (name, sketch) in sketches {
        let text = sketch.to_svg("#333", 1.5);
        std::fs::write(out.join(format!("sketch-roundtrip-{name}.svg")), &text)
            .unwrap_or_else(|e| panic!("{e}"));
        let (back, report) =
            parse_sketch_with_report(text.as_bytes(), SketchFormat::Svg, &limits())
                .unwrap_or_else(|e| panic!("{name}: {e}"));
        assert_eq!(report.background_paths, 1, "{name}: the white background is not a stroke");
        assert_eq!(back.image, sketch.image, "{name}");
        assert_eq!(back.strokes.len(), sketch.strokes.len(), "{name}");
        for (a, b) in back.strokes.iter().zip(&sketch.strokes) {
            assert_close(&a.points_px, &b.points_px, 1e-2, &name);
        }
    }
    // The colour is escaped: markup in it cannot break out of the attribute.
    let hostile = square_sketch(None).to_svg("red\"/><script>alert(1)</script>", 1.0);
    assert!(
        hostile.contains("stroke=\"red&quot;/&gt;&lt;script&gt;") && !hostile.contains("<script"),
        "{hostile}"
    );
    // Without an image, the viewBox is the padded bounds.
    let no_size = square_sketch(None).to_svg("black", 2.0);
    assert!(no_size.contains(r#"viewBox="8 -2 506 304""#), "{no_size}");
}

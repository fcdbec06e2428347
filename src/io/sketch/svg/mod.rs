//! SVG sketches: pre-checked with `roxmltree` (`entities`, `validate`), sized (`canvas`),
//! built into a tree by usvg, and every visible subpath flattened into one stroke in image
//! pixels.

mod canvas;
mod entities;
mod validate;

use glam::{DAffine2, DVec2};
use usvg::roxmltree;

use super::builder::Builder;
use super::{
    FLATTEN_TOLERANCE_PX, MAX_COORDINATE_PX, Sketch, SketchError, SketchLimits, SketchReport,
};
use crate::io::camera::ImageSize;
use canvas::Canvas;
use entities::check_entities;
use validate::{check_svg_cost, validate_svg};

/// Deepest element nesting accepted in an SVG, `use` references included (usvg's own limit).
const MAX_SVG_DEPTH: usize = 1024;

/// Most XML nodes (elements, text, comments) an SVG may have; usvg itself stops at 1 M
/// elements.
const MAX_XML_NODES: u32 = 4_000_000;

/// Deepest nesting of entity references computed through (roxmltree itself allows 10).
const MAX_ENTITY_DEPTH: usize = 16;

/// Halvings of one Bézier segment at most; 2^20 pieces is far beyond any drawing, and the
/// point limit stops a hostile file first.
const MAX_SUBDIVISION_DEPTH: u32 = 20;

pub(super) const SVG_NS: &str = "http://www.w3.org/2000/svg";
const XLINK_NS: &str = "http://www.w3.org/1999/xlink";

pub(super) fn parse_svg(
    data: &[u8],
    limits: &SketchLimits,
) -> Result<(Sketch, SketchReport), SketchError> {
    if data.starts_with(&[0x1f, 0x8b]) {
        return Err(SketchError::NotSvg {
            reason: "the file is gzip-compressed (svgz); decompress it first".into(),
        });
    }
    let text =
        std::str::from_utf8(data).map_err(|e| SketchError::NotText { offset: e.valid_up_to() })?;
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    check_entities(text, limits.max_bytes)?;
    let options = roxmltree::ParsingOptions {
        allow_dtd: true,
        nodes_limit: MAX_XML_NODES,
        entity_resolver: None,
    };
    let doc = roxmltree::Document::parse_with_options(text, options).map_err(SketchError::Xml)?;
    let root = doc.root_element();
    if root.tag_name().name() != "svg" {
        return Err(SketchError::NotSvg {
            reason: format!("the root element is <{}>, not <svg>", root.tag_name().name()),
        });
    }
    if root.tag_name().namespace() != Some(SVG_NS) {
        return Err(SketchError::NotSvg {
            reason: format!("<svg> is not in the SVG namespace (it needs xmlns=\"{SVG_NS}\")"),
        });
    }
    let own_costs = validate_svg(&doc)?;
    check_svg_cost(&doc, own_costs, limits)?;
    let canvas = Canvas::of_root(root)?;
    let tree = usvg::Tree::from_xmltree(&doc, &usvg_options()).map_err(SketchError::Svg)?;
    let (image, to_image) = canvas.placement(tree.size())?;

    let mut builder = Builder::new(limits);
    let mut paths = Vec::new();
    let mut stack = vec![tree.root().children().iter()];
    while let Some(top) = stack.last_mut() {
        let Some(node) = top.next() else {
            stack.pop();
            continue;
        };
        match node {
            usvg::Node::Group(group) => stack.push(group.children().iter()),
            usvg::Node::Path(path) if path.is_visible() => paths.push(path),
            _ => {}
        }
    }
    for (index, path) in paths.into_iter().enumerate() {
        add_svg_path(&mut builder, path, index, to_image, image)?;
    }
    builder.finish(image)
}

/// usvg options that load nothing: no image files, no images from data URLs (an SVG inside
/// one would be parsed too), no resources directory.
fn usvg_options() -> usvg::Options<'static> {
    usvg::Options {
        resources_dir: None,
        image_href_resolver: usvg::ImageHrefResolver {
            resolve_data: Box::new(|_, _, _| None),
            resolve_string: Box::new(|_, _| None),
        },
        ..usvg::Options::default()
    }
}

fn affine(t: usvg::Transform) -> DAffine2 {
    DAffine2::from_cols_array(&[t.sx, t.ky, t.kx, t.sy, t.tx, t.ty].map(f64::from))
}

fn point(p: usvg::tiny_skia_path::Point) -> DVec2 {
    DVec2::new(p.x as f64, p.y as f64)
}

/// Adds the subpaths of one usvg path as strokes, flattened in image pixels.
fn add_svg_path(
    builder: &mut Builder,
    path: &usvg::Path,
    index: usize,
    to_image: DAffine2,
    image: Option<ImageSize>,
) -> Result<(), SketchError> {
    use usvg::tiny_skia_path::PathSegment;
    let t = to_image * affine(path.abs_transform());
    if is_background(path, t, image) {
        builder.report.background_paths += 1;
        return Ok(());
    }
    let element = || {
        if path.id().is_empty() {
            format!("path #{index} (no id)")
        } else {
            format!("path `{}`", path.id())
        }
    };
    // Every point, control points included, is checked before use: flattening a curve with
    // absurd control points would take unbounded time. With an image, the bound is the
    // image's neighbourhood (`max_outside_images`), named here with the element.
    let outside = builder.limits().max_outside_images;
    let bounds = image.map(|image| {
        let size = DVec2::new(image.width as f64, image.height as f64);
        (-size * outside, size * (1.0 + outside))
    });
    let map = |b: &Builder, p: usvg::tiny_skia_path::Point| -> Result<DVec2, SketchError> {
        let q = t.transform_point2(point(p));
        if let (Some((lo, hi)), Some(image)) = (bounds, image)
            && !(q.cmpge(lo).all() && q.cmple(hi).all())
        {
            return Err(SketchError::SvgElement {
                element: element(),
                reason: format!(
                    "stroke {}: point ({}, {}) px is farther outside the {}x{} px image \
                     than {outside} times its size (max_outside_images)",
                    b.stroke_index(),
                    q.x,
                    q.y,
                    image.width,
                    image.height
                ),
            });
        }
        if !(q.x.abs() <= MAX_COORDINATE_PX && q.y.abs() <= MAX_COORDINATE_PX) {
            return Err(SketchError::SvgElement {
                element: element(),
                reason: format!(
                    "stroke {}: point ({}, {}) px is not finite or farther than \
                     {MAX_COORDINATE_PX:e} px from the origin",
                    b.stroke_index(),
                    q.x,
                    q.y
                ),
            });
        }
        Ok(q)
    };
    let (mut start, mut last, mut open) = (DVec2::ZERO, DVec2::ZERO, false);
    for segment in path.data().segments() {
        if !open && !matches!(segment, PathSegment::MoveTo(_)) {
            // tiny-skia paths always start subpaths with MoveTo; kept for safety.
            builder.begin_stroke()?;
            builder.push(last)?;
            start = last;
            open = true;
        }
        match segment {
            PathSegment::MoveTo(p) => {
                builder.begin_stroke()?;
                let p = map(builder, p)?;
                builder.push(p)?;
                (start, last, open) = (p, p, true);
            }
            PathSegment::LineTo(p) => {
                last = map(builder, p)?;
                builder.push(last)?;
            }
            PathSegment::QuadTo(c, p) => {
                let (c, p) = (map(builder, c)?, map(builder, p)?);
                // Degree elevation: the same curve as a cubic.
                let (c1, c2) = (last + (c - last) * (2.0 / 3.0), p + (c - p) * (2.0 / 3.0));
                flatten_cubic([last, c1, c2, p], FLATTEN_TOLERANCE_PX, |q| builder.push(q))?;
                last = p;
            }
            PathSegment::CubicTo(c1, c2, p) => {
                let (c1, c2, p) = (map(builder, c1)?, map(builder, c2)?, map(builder, p)?);
                flatten_cubic([last, c1, c2, p], FLATTEN_TOLERANCE_PX, |q| builder.push(q))?;
                last = p;
            }
            PathSegment::Close => {
                builder.push(start)?;
                last = start;
            }
        }
    }
    builder.end_stroke();
    Ok(())
}

/// A filled, unstroked path covering the whole image is the drawing's background (sketch
/// apps export one, and so does [`Sketch::to_svg`]), not a stroke.
fn is_background(path: &usvg::Path, t: DAffine2, image: Option<ImageSize>) -> bool {
    let Some(image) = image else { return false };
    if path.fill().is_none() || path.stroke().is_some() {
        return false;
    }
    let mut points = path.data().points().iter().map(|&p| t.transform_point2(point(p)));
    let Some(first) = points.next() else { return false };
    let (lo, hi) = points.fold((first, first), |(lo, hi), p| (lo.min(p), hi.max(p)));
    let size = DVec2::new(image.width as f64, image.height as f64);
    lo.cmple(DVec2::splat(0.5)).all() && hi.cmpge(size - 0.5).all()
}

/// Flattens a cubic Bézier by adaptive subdivision at t = 1/2 until each piece's control
/// points lie within `tolerance` of its chord; the curve lies in the control points' convex
/// hull, so it is then within `tolerance` of the polyline. Emits every vertex after the first,
/// all on the curve. An explicit stack keeps hostile input from recursing deeply.
fn flatten_cubic(
    curve: [DVec2; 4],
    tolerance: f64,
    mut emit: impl FnMut(DVec2) -> Result<(), SketchError>,
) -> Result<(), SketchError> {
    let mut stack = vec![(curve, 0u32)];
    while let Some(([a, b, c, d], depth)) = stack.pop() {
        let flat = distance_to_segment(b, a, d).max(distance_to_segment(c, a, d)) <= tolerance;
        if flat || depth >= MAX_SUBDIVISION_DEPTH {
            emit(d)?;
            continue;
        }
        let (ab, bc, cd) = ((a + b) * 0.5, (b + c) * 0.5, (c + d) * 0.5);
        let (abc, bcd) = ((ab + bc) * 0.5, (bc + cd) * 0.5);
        let m = (abc + bcd) * 0.5;
        // Last in, first out: the first half is emitted first.
        stack.push(([m, bcd, cd, d], depth + 1));
        stack.push(([a, ab, abc, m], depth + 1));
    }
    Ok(())
}

fn distance_to_segment(p: DVec2, a: DVec2, b: DVec2) -> f64 {
    let ab = b - a;
    let len2 = ab.length_squared();
    let t = if len2 > 0.0 { ((p - a).dot(ab) / len2).clamp(0.0, 1.0) } else { 0.0 };
    p.distance(a + ab * t)
}

fn shorten(text: &str) -> String {
    const MAX: usize = 60;
    match text.char_indices().nth(MAX) {
        Some((end, _)) => format!("{}...", &text[..end]),
        None => text.to_string(),
    }
}

/// `<path id="4"> at line 12`.
fn describe(node: roxmltree::Node) -> String {
    let line = node.document().text_pos_at(node.range().start).row;
    let tag = node.tag_name().name();
    match node.attribute("id") {
        Some(id) => format!("<{tag} id=\"{}\"> at line {line}", shorten(id)),
        None => format!("<{tag}> at line {line}"),
    }
}

fn element_error(node: roxmltree::Node, reason: String) -> SketchError {
    SketchError::SvgElement { element: describe(node), reason }
}

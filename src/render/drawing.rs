//! Drawing output formats: the SVG a person looks at and the JSON other tools read
//! (SPEC §4 schema: `points3d` are world coordinates).

use std::fmt::Write as _;

use serde::Serialize;

use crate::geometry::contours::{Contours, CurveKind};
use crate::io::camera::ImageSize;

/// Colour of analytic contours in every figure (SPEC §8).
pub const ANALYTIC_ORANGE: &str = "#f28c28";

/// One layer of polylines drawn with one style.
pub struct SvgLayer<'a> {
    /// The `<g>` element's id (`deviated`, `analytic`, `sketch`).
    pub id: &'a str,
    /// SVG stroke paint.
    pub stroke: &'a str,
    /// Stroke width, pixels.
    pub stroke_width_px: f64,
    /// The polylines, image pixels.
    pub curves: Vec<&'a [glam::DVec2]>,
}

/// Writes layers (first at the bottom) as an SVG document with one `<path>` per curve.
pub fn svg_document(image: ImageSize, layers: &[SvgLayer]) -> String {
    let (w, h) = (image.width, image.height);
    let mut out = String::new();
    let _ = writeln!(
        out,
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{w}" height="{h}" viewBox="0 0 {w} {h}">"#
    );
    let _ = writeln!(out, r#"<rect width="{w}" height="{h}" fill="white"/>"#);
    for layer in layers {
        let _ = writeln!(
            out,
            r#"<g id="{}" fill="none" stroke="{}" stroke-width="{}" stroke-linecap="round" stroke-linejoin="round">"#,
            layer.id, layer.stroke, layer.stroke_width_px
        );
        for curve in &layer.curves {
            if curve.len() < 2 {
                continue;
            }
            out.push_str("<path d=\"");
            for (i, p) in curve.iter().enumerate() {
                let _ = write!(out, "{}{:.2} {:.2}", if i == 0 { "M" } else { " L" }, p.x, p.y);
            }
            out.push_str("\"/>\n");
        }
        out.push_str("</g>\n");
    }
    out.push_str("</svg>\n");
    out
}

/// The analytic drawing alone, black on white.
pub fn contours_svg(contours: &Contours) -> String {
    let layer = SvgLayer {
        id: "contours",
        stroke: "black",
        stroke_width_px: stroke_width_for(contours.image),
        curves: contours.curves.iter().map(|c| c.points_px.as_slice()).collect(),
    };
    svg_document(contours.image, &[layer])
}

/// About 1.5 px at 1024², scaled with the image so thumbnails stay legible.
pub fn stroke_width_for(image: ImageSize) -> f64 {
    (image.diag_px() / 1000.0).clamp(0.5, 6.0)
}

#[derive(Serialize)]
struct CurveJson {
    kind: CurveKind,
    closed: bool,
    points: Vec<[f64; 2]>,
    points3d: Vec<[f64; 3]>,
}

#[derive(Serialize)]
struct ContoursJson {
    image: ImageSize,
    sample_spacing_px: f64,
    curves: Vec<CurveJson>,
}

/// The SPEC §4 JSON document.
pub fn contours_json(contours: &Contours) -> serde_json::Value {
    let doc = ContoursJson {
        image: contours.image,
        sample_spacing_px: contours.spacing_px,
        curves: contours
            .curves
            .iter()
            .map(|c| CurveJson {
                kind: c.kind,
                closed: c.closed,
                points: c.points_px.iter().map(|p| p.to_array()).collect(),
                points3d: c.points3d.iter().map(|p| p.to_array()).collect(),
            })
            .collect(),
    };
    // Serializing plain numbers and strings cannot fail.
    serde_json::to_value(doc).unwrap_or(serde_json::Value::Null)
}

/// Colour of sketch strokes in every figure (SPEC §8: grey).
pub const SKETCH_GREY: &str = "#9a9a9a";
/// Colour of match segments in matching figures.
pub const MATCH_BLUE: &str = "#2b6cd4";

/// A matching at a glance: strokes (grey, bottom), analytic contours (orange), and one
/// thin segment from each matched contour sample to its stroke sample (blue), drawn more
/// transparent the lower its confidence.
pub fn matching_svg(contours: &Contours, matching: &crate::matching::Matching) -> String {
    let width = stroke_width_for(contours.image);
    let strokes = SvgLayer {
        id: "strokes",
        stroke: SKETCH_GREY,
        stroke_width_px: width,
        curves: matching.strokes.iter().map(|s| s.as_slice()).collect(),
    };
    let analytic = SvgLayer {
        id: "contours",
        stroke: ANALYTIC_ORANGE,
        stroke_width_px: width,
        curves: contours.curves.iter().map(|c| c.points_px.as_slice()).collect(),
    };
    let mut out = svg_document(contours.image, &[strokes, analytic]);
    let mut links = String::new();
    let _ = writeln!(
        links,
        r#"<g id="matches" stroke="{MATCH_BLUE}" stroke-width="{:.2}">"#,
        0.5 * width
    );
    for (curve, matches) in contours.curves.iter().zip(&matching.curves) {
        for (p, m) in curve.points_px.iter().zip(matches) {
            if let Some(m) = m {
                let _ = writeln!(
                    links,
                    r#"<line x1="{:.2}" y1="{:.2}" x2="{:.2}" y2="{:.2}" stroke-opacity="{:.2}"/>"#,
                    p.x,
                    p.y,
                    m.point_px[0],
                    m.point_px[1],
                    0.25 + 0.75 * m.confidence
                );
            }
        }
    }
    links.push_str("</g>\n");
    // Insert before the closing tag.
    let close = out.len() - "</svg>\n".len();
    out.insert_str(close, &links);
    out
}

/// The matching as JSON: per contour curve its samples and their matches.
pub fn matching_json(
    contours: &Contours,
    matching: &crate::matching::Matching,
) -> serde_json::Value {
    serde_json::json!({
        "image": contours.image,
        "sample_spacing_px": contours.spacing_px,
        "matched_samples": matching.matched_count(),
        "contour_samples": contours.sample_count(),
        "curves": contours.curves.iter().zip(&matching.curves).map(|(c, m)| serde_json::json!({
            "kind": c.kind,
            "points": c.points_px.iter().map(|p| p.to_array()).collect::<Vec<_>>(),
            "matches": m,
        })).collect::<Vec<_>>(),
        "strokes": matching
            .strokes
            .iter()
            .map(|s| s.iter().map(|p| p.to_array()).collect::<Vec<_>>())
            .collect::<Vec<_>>(),
    })
}

/// Which layers a render draws (SPEC §8).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RenderLayers {
    /// The model's drawing, black.
    pub deviated: bool,
    /// The analytic drawing, orange.
    pub analytic: bool,
    /// The artist's strokes, grey.
    pub sketch: bool,
}

impl RenderLayers {
    /// Parses `deviated,analytic,sketch` (any non-empty subset).
    pub fn parse(text: &str) -> Result<Self, String> {
        let mut layers = Self { deviated: false, analytic: false, sketch: false };
        for name in text.split(',').map(str::trim) {
            match name {
                "deviated" => layers.deviated = true,
                "analytic" => layers.analytic = true,
                "sketch" => layers.sketch = true,
                other => {
                    return Err(format!(
                        "unknown layer `{other}` (layers: deviated, analytic, sketch)"
                    ));
                }
            }
        }
        Ok(layers)
    }
}

/// A render: the sketch (grey, when given and asked for), the analytic contours (orange)
/// and the deviated contours (black, on top).
pub fn deviated_svg(
    contours: &Contours,
    deviated: &[Vec<glam::DVec2>],
    sketch: Option<&[Vec<glam::DVec2>]>,
    layers: &RenderLayers,
) -> String {
    let width = stroke_width_for(contours.image);
    let mut out = Vec::new();
    if let (true, Some(strokes)) = (layers.sketch, sketch) {
        out.push(SvgLayer {
            id: "sketch",
            stroke: SKETCH_GREY,
            stroke_width_px: width,
            curves: strokes.iter().map(|s| s.as_slice()).collect(),
        });
    }
    if layers.analytic {
        out.push(SvgLayer {
            id: "analytic",
            stroke: ANALYTIC_ORANGE,
            stroke_width_px: width,
            curves: contours.curves.iter().map(|c| c.points_px.as_slice()).collect(),
        });
    }
    if layers.deviated {
        out.push(SvgLayer {
            id: "deviated",
            stroke: "black",
            stroke_width_px: width,
            curves: deviated.iter().map(|c| c.as_slice()).collect(),
        });
    }
    svg_document(contours.image, &out)
}

/// A render as JSON (SPEC §8): the §4 schema with `points` deviated, plus `analytic_points`.
/// `deviated` holds per curve the range of its samples that survived regularization and
/// their positions, so `points3d` and `analytic_points` stay aligned with `points`.
pub fn deviated_json(
    contours: &Contours,
    deviated: &[(std::ops::Range<usize>, Vec<glam::DVec2>)],
) -> serde_json::Value {
    serde_json::json!({
        "image": contours.image,
        "sample_spacing_px": contours.spacing_px,
        "curves": contours.curves.iter().zip(deviated).map(|(c, (kept, d))| {
            let kept = kept.start.min(c.points_px.len())..kept.end.min(c.points_px.len());
            serde_json::json!({
                "kind": c.kind,
                "closed": c.closed && kept.len() == c.points_px.len(),
                "points": d.iter().map(|p| p.to_array()).collect::<Vec<_>>(),
                "points3d": c.points3d[kept.clone()].iter().map(|p| p.to_array()).collect::<Vec<_>>(),
                "analytic_points": c.points_px[kept].iter().map(|p| p.to_array()).collect::<Vec<_>>(),
            })
        }).collect::<Vec<_>>(),
    })
}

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
    pub id: &'a str,
    pub stroke: &'a str,
    pub stroke_width_px: f64,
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

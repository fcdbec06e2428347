//! The forms a sketch is written in: StrokesJson (exact), SVG (a drawing that reads back as
//! the same strokes), and a grey picture of that drawing (PNG: what a scan of it would be,
//! for raster tests, reports and `synth --out *.png`; drawn by [`crate::io::picture`]).

use serde_json::{Map, Value, json};

use super::Sketch;
use super::svg::SVG_NS;
use crate::io::picture::{png_bytes, rasterize_svg};

impl Sketch {
    /// The StrokesJson form; `image` is left out when the sketch has none. Numbers are written
    /// exactly (shortest round trip), so parsing it back gives this sketch again, provided
    /// it is clean (finite points, no consecutive duplicates, strokes of 2+ points) as every
    /// parsed sketch is.
    pub fn to_json(&self) -> Value {
        let strokes = self
            .strokes
            .iter()
            .map(
                |s| json!({ "points": s.points_px.iter().map(|p| [p.x, p.y]).collect::<Vec<_>>() }),
            )
            .collect();
        let mut root = Map::new();
        if let Some(image) = self.image {
            root.insert("image".into(), json!({ "width": image.width, "height": image.height }));
        }
        root.insert("strokes".into(), Value::Array(strokes));
        Value::Object(root)
    }

    /// An SVG drawing: white background, one `<path>` per stroke in colour `stroke` (any SVG
    /// paint; it is escaped) and width `width_px`. The viewBox is the image (or, without one,
    /// the points' bounds padded by `width_px`), so parsing it back gives the same points;
    /// the background is recognised as such and not read as a stroke.
    pub fn to_svg(&self, stroke: &str, width_px: f64) -> String {
        let (x0, y0, w, h) = match (self.image, self.bounds()) {
            (Some(image), _) => (0.0, 0.0, image.width as f64, image.height as f64),
            (None, Some((lo, hi))) => {
                let pad = if width_px.is_finite() && width_px > 0.0 { width_px } else { 1.0 };
                (lo.x - pad, lo.y - pad, hi.x - lo.x + 2.0 * pad, hi.y - lo.y + 2.0 * pad)
            }
            (None, None) => (0.0, 0.0, 1.0, 1.0),
        };
        let mut svg = format!(
            "<svg xmlns=\"{SVG_NS}\" width=\"{w}\" height=\"{h}\" viewBox=\"{x0} {y0} {w} {h}\">\n\
             <rect x=\"{x0}\" y=\"{y0}\" width=\"{w}\" height=\"{h}\" fill=\"white\"/>\n\
             <g fill=\"none\" stroke=\"{}\" stroke-width=\"{width_px}\" \
             stroke-linecap=\"round\" stroke-linejoin=\"round\">\n",
            xml_escape(stroke)
        );
        for s in &self.strokes {
            svg.push_str("<path d=\"");
            for (i, p) in s.points_px.iter().enumerate() {
                svg.push_str(&format!("{}{} {}", if i == 0 { "M" } else { " L" }, p.x, p.y));
            }
            svg.push_str("\"/>\n");
        }
        svg.push_str("</g>\n</svg>\n");
        svg
    }

    /// The SVG drawing ([`Sketch::to_svg`], black strokes `width_px` wide on white)
    /// rendered to grey levels at the image's size (or, without one, the points' bounds).
    /// `None` when the drawing has no pixels or more than 2²⁶ of them.
    pub fn to_grey_image(&self, width_px: f64) -> Option<image::GrayImage> {
        let picture =
            rasterize_svg(&self.to_svg("black", width_px), 1.0, MAX_PICTURE_PIXELS).ok()?;
        // Black on white: every channel is the grey level.
        let grey = picture.pixels().map(|p| p.0[0]).collect();
        image::GrayImage::from_raw(picture.width(), picture.height(), grey)
    }

    /// [`Sketch::to_grey_image`] encoded as PNG.
    pub fn to_png(&self, width_px: f64) -> Option<Vec<u8>> {
        png_bytes(&self.to_grey_image(width_px)?).ok()
    }
}

/// The largest picture of a sketch, pixels.
const MAX_PICTURE_PIXELS: u64 = 1 << 26;

fn xml_escape(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    for c in text.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&apos;"),
            c => out.push(c),
        }
    }
    out
}

//! Sketches (SPEC §5): the artist's strokes as polylines in image pixels (origin top-left,
//! y down), read from SVG, from the project's stroke JSON, or from DifferSketching JSON.
//!
//! **SVG** goes through `usvg` (resvg's tree), which applies CSS, nested transforms, the
//! viewBox, `use`, and turns every shape, arc and relative or shorthand path command into
//! absolute Bézier paths. This module then flattens those into polylines by adaptive
//! subdivision to [`FLATTEN_TOLERANCE_PX`] in image pixels; each subpath is one stroke.
//! Before usvg sees a file, it is parsed here with `roxmltree` (the same parser usvg uses,
//! and the document is handed over, not parsed twice) to
//! - bound entity expansion (billion laughs) exactly, before anything is expanded;
//! - validate path data, point lists, lengths and transforms, so that a malformed file is an
//!   error naming the element, instead of SVG's rule of silently drawing up to the error;
//! - bound what `use` references and markers could multiply;
//! - read the root's `width`/`height` as written (usvg converts every unit to px, but the
//!   image size of a sketch in mm is its viewBox, see [`parse_sketch`]).
//!
//! usvg stores geometry in `f32`: SVG coordinates come out rounded to single precision
//! (1.5e-5 px at 512 px), far below any drawing's precision. JSON coordinates stay `f64`.
//!
//! **JSON** is read with a streaming serde visitor: strokes and points are counted against
//! [`SketchLimits`] while they are read, and every error names the stroke and point.
//!
//! Nothing here opens another file or touches the network: external entities are never
//! resolved (a reference to one is an error), and usvg's image loaders are replaced by ones
//! that load nothing, so `<image>` (a file, or an SVG in a data URL) contributes no strokes.
//! External `use` references are ignored, as usvg only follows `#id` links.

use std::cell::{Cell, RefCell};
use std::collections::{HashMap, HashSet};
use std::fmt;
use std::io::Read;
use std::path::Path;
use std::str::FromStr;

use glam::{DAffine2, DVec2};
use serde::de::{self, DeserializeSeed, Deserializer, IgnoredAny, MapAccess, SeqAccess, Visitor};
use serde_json::{Map, Value, json};
use usvg::roxmltree;

use crate::io::camera::{ImageSize, MAX_IMAGE_SIDE_PX};

/// Curves are flattened until no point of the curve is farther than this from the polyline.
pub const FLATTEN_TOLERANCE_PX: f64 = 0.1;

/// Coordinates farther than this from the image origin are rejected: no drawing has them
/// (600 times the largest image side), and they would make sums of squares overflow and
/// flattening produce unbounded work.
pub const MAX_COORDINATE_PX: f64 = 1e7;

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

const SVG_NS: &str = "http://www.w3.org/2000/svg";
const XLINK_NS: &str = "http://www.w3.org/1999/xlink";

/// Limits that keep a hostile or accidental upload from exhausting memory or time.
#[derive(Debug, Clone, Copy)]
pub struct SketchLimits {
    /// Largest accepted file, in bytes (for SVG, also the largest size after entity expansion).
    pub max_bytes: u64,
    /// Most strokes (SVG subpaths or JSON stroke entries, before dropping empty ones).
    pub max_strokes: usize,
    /// Most points in all strokes together, after flattening and removing duplicates.
    pub max_points: usize,
}

impl Default for SketchLimits {
    fn default() -> Self {
        Self { max_bytes: 32 * 1024 * 1024, max_strokes: 100_000, max_points: 5_000_000 }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SketchFormat {
    /// SVG paths and shapes.
    Svg,
    /// The project's own `{"image": {...}, "strokes": [{"points": [[x, y], ...]}]}`.
    StrokesJson,
    /// DifferSketching's `{"strokes": [{"path": [[x, y], ...]}]}`, with no image size.
    DifferSketching,
}

#[derive(Debug, thiserror::Error)]
pub enum SketchError {
    #[error("cannot read sketch file {path}: {source}")]
    Read { path: String, source: std::io::Error },
    #[error("sketch is {bytes} bytes, more than the limit of {limit} bytes")]
    TooLarge { bytes: u64, limit: u64 },
    /// `what` is the file (or "sketch" for data in memory).
    #[error("{what}: unknown sketch format: {reason}")]
    UnknownFormat { what: String, reason: String },
    /// The SVG is not UTF-8 text: `offset` is the first byte that is not.
    #[error("sketch is not SVG text: byte {offset} is not UTF-8 text (binary file?)")]
    NotText { offset: usize },
    /// Not JSON at all (syntax), with serde_json's line and column.
    #[error("sketch is not valid JSON: {0}")]
    Json(serde_json::Error),
    /// JSON whose shape is wrong; `field` is the path of the value (`strokes[3].points[5]`).
    #[error("sketch JSON field `{field}`: {reason}")]
    JsonField { field: String, reason: String },
    /// A JSON coordinate that is not a finite f64 (`1e999`); indices count from 0 in the file.
    #[error("stroke {stroke}, point {point}: coordinate {value} is not a finite number")]
    NonFinite { stroke: usize, point: usize, value: String },
    #[error(
        "stroke {stroke}, point {point}: coordinate {value} is farther than {MAX_COORDINATE_PX:e} px from the origin"
    )]
    OutOfRange { stroke: usize, point: usize, value: f64 },
    #[error("sketch has more than {limit} strokes")]
    TooManyStrokes { limit: usize },
    #[error("sketch has more than {limit} points")]
    TooManyPoints { limit: usize },
    /// Not well-formed XML (roxmltree's message has the line and column).
    #[error("SVG is not well-formed XML: {0}")]
    Xml(roxmltree::Error),
    #[error("not an SVG: {reason}")]
    NotSvg { reason: String },
    /// Entity declarations that would be loaded from elsewhere or expand without bound.
    #[error("SVG entities rejected: {reason}")]
    Entity { reason: String },
    /// A problem in one element; `element` names it (`<path id="4"> at line 12`).
    #[error("SVG {element}: {reason}")]
    SvgElement { element: String, reason: String },
    /// usvg could not build its tree.
    #[error("SVG cannot be read: {0}")]
    Svg(usvg::Error),
    #[error("sketch image size: {reason}")]
    ImageSize { reason: String },
    #[error("sketch has no strokes with at least 2 distinct points{}", if *.input_strokes > 0 { format!(" ({} of {} strokes collapsed to a single point or none)", .dropped, .input_strokes) } else { String::new() })]
    Empty { input_strokes: usize, dropped: usize },
    #[error("sketch image is {}x{} px but the camera image is {}x{} px (rescale explicitly to use it)", .sketch.width, .sketch.height, .image.width, .image.height)]
    ImageMismatch { sketch: ImageSize, image: ImageSize },
    #[error("cannot rescale the {}x{} px sketch to {}x{} px: the aspect ratios differ by more than 1%", .sketch.width, .sketch.height, .image.width, .image.height)]
    AspectMismatch { sketch: ImageSize, image: ImageSize },
}

/// One stroke: a polyline in image pixels with at least 2 points and no two consecutive
/// points equal.
#[derive(Debug, Clone, PartialEq)]
pub struct Stroke {
    pub points_px: Vec<DVec2>,
}

/// A parsed sketch: never empty; `image` is `None` when the file has no size (DifferSketching,
/// an SVG without width, height and viewBox) and the camera's image is to be used
/// ([`Sketch::fit_to_image`]).
#[derive(Debug, Clone, PartialEq)]
pub struct Sketch {
    pub image: Option<ImageSize>,
    pub strokes: Vec<Stroke>,
}

/// What cleanup did, for logs and tests.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize)]
pub struct SketchReport {
    /// Strokes in the input: SVG subpaths of visible paths, JSON stroke entries.
    pub input_strokes: usize,
    /// Strokes dropped because they have fewer than 2 distinct points.
    pub dropped_strokes: usize,
    /// Consecutive duplicate points removed.
    pub duplicate_points: usize,
    /// SVG filled, unstroked paths covering the whole image (a background, not a stroke).
    pub background_paths: usize,
}

/// Parses a sketch held in memory (uploads arrive this way).
///
/// SVG image size: `width` and `height` when both are in px (or unitless), the viewBox then
/// mapped onto them; otherwise (other units, percentages, missing) the viewBox size, the
/// viewBox's user units being the pixels; with neither, no size (user units are pixels).
/// A fractional size is rounded to whole pixels and the points scaled with it.
pub fn parse_sketch(
    data: &[u8],
    format: SketchFormat,
    limits: &SketchLimits,
) -> Result<Sketch, SketchError> {
    parse_sketch_with_report(data, format, limits).map(|(sketch, _)| sketch)
}

/// [`parse_sketch`], also saying what cleanup did.
pub fn parse_sketch_with_report(
    data: &[u8],
    format: SketchFormat,
    limits: &SketchLimits,
) -> Result<(Sketch, SketchReport), SketchError> {
    if data.len() as u64 > limits.max_bytes {
        return Err(SketchError::TooLarge { bytes: data.len() as u64, limit: limits.max_bytes });
    }
    match format {
        SketchFormat::Svg => parse_svg(data, limits),
        SketchFormat::StrokesJson => parse_json(data, Flavor::Strokes, limits),
        SketchFormat::DifferSketching => parse_json(data, Flavor::Differ, limits),
    }
}

/// Parses a sketch whose format is not named (an upload): JSON when its first non-blank
/// byte is `{` (stroke JSON or DifferSketching, by the first stroke's key), SVG otherwise.
pub fn parse_sketch_sniffed(data: &[u8], limits: &SketchLimits) -> Result<Sketch, SketchError> {
    if data.len() as u64 > limits.max_bytes {
        return Err(SketchError::TooLarge { bytes: data.len() as u64, limit: limits.max_bytes });
    }
    let json = data.iter().find(|b| !b.is_ascii_whitespace()) == Some(&b'{');
    let parsed =
        if json { parse_json(data, Flavor::Auto, limits) } else { parse_svg(data, limits) };
    parsed.map(|(sketch, _)| sketch)
}

/// Reads a sketch file. The format comes from the extension: `.svg` is SVG; `.json` is
/// StrokesJson when its strokes have `points`, DifferSketching when they have `path`.
pub fn load_sketch(path: &Path, limits: &SketchLimits) -> Result<Sketch, SketchError> {
    load_sketch_with_report(path, limits).map(|(sketch, _)| sketch)
}

/// [`load_sketch`], also saying what cleanup did.
pub fn load_sketch_with_report(
    path: &Path,
    limits: &SketchLimits,
) -> Result<(Sketch, SketchReport), SketchError> {
    let shown = || path.display().to_string();
    let extension = path.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase);
    let flavor = match extension.as_deref() {
        Some("svg") => None,
        Some("json") => Some(Flavor::Auto),
        other => {
            let found =
                other.map(|e| format!("extension `.{e}`")).unwrap_or_else(|| "no extension".into());
            return Err(SketchError::UnknownFormat {
                what: shown(),
                reason: format!(
                    "{found}; sketches are .svg or .json (stroke JSON or DifferSketching)"
                ),
            });
        }
    };
    let read_err = |source| SketchError::Read { path: shown(), source };
    let file = std::fs::File::open(path).map_err(read_err)?;
    let bytes = file.metadata().map_err(read_err)?.len();
    if bytes > limits.max_bytes {
        return Err(SketchError::TooLarge { bytes, limit: limits.max_bytes });
    }
    // Read at most one byte past the limit: the size on disk says nothing for special files.
    let mut data = Vec::new();
    file.take(limits.max_bytes.saturating_add(1)).read_to_end(&mut data).map_err(read_err)?;
    if data.len() as u64 > limits.max_bytes {
        return Err(SketchError::TooLarge { bytes: data.len() as u64, limit: limits.max_bytes });
    }
    let result = match flavor {
        None => parse_svg(&data, limits),
        Some(flavor) => parse_json(&data, flavor, limits),
    };
    result.map_err(|e| match e {
        SketchError::UnknownFormat { reason, .. } => {
            SketchError::UnknownFormat { what: shown(), reason }
        }
        other => other,
    })
}

impl Sketch {
    /// Makes the sketch live in `image`: if it has no size (DifferSketching), adopts `image`;
    /// if its size equals `image`, unchanged; otherwise, if `rescale` is true, scales the
    /// points (x by W'/W, y by H'/H; an error if the aspect ratios differ by more than 1%,
    /// since that would distort the drawing), else returns [`SketchError::ImageMismatch`]
    /// naming both sizes: a sketch drawn for another image must not be matched silently.
    pub fn fit_to_image(self, image: ImageSize, rescale: bool) -> Result<Sketch, SketchError> {
        let sketch = match self.image {
            None => return Ok(Sketch { image: Some(image), strokes: self.strokes }),
            Some(own) if own == image => return Ok(self),
            Some(own) => own,
        };
        if !rescale {
            return Err(SketchError::ImageMismatch { sketch, image });
        }
        let aspect = |s: ImageSize| s.width as f64 / s.height as f64;
        if !((aspect(sketch) / aspect(image) - 1.0).abs() <= 0.01) {
            return Err(SketchError::AspectMismatch { sketch, image });
        }
        let scale = DVec2::new(
            image.width as f64 / sketch.width as f64,
            image.height as f64 / sketch.height as f64,
        );
        let strokes = self
            .strokes
            .into_iter()
            .map(|s| Stroke { points_px: s.points_px.into_iter().map(|p| p * scale).collect() })
            .collect();
        Ok(Sketch { image: Some(image), strokes })
    }

    pub fn point_count(&self) -> usize {
        self.strokes.iter().map(|s| s.points_px.len()).sum()
    }

    /// Bounding box of all points (min, max), None if empty.
    pub fn bounds(&self) -> Option<(DVec2, DVec2)> {
        let mut points = self.strokes.iter().flat_map(|s| s.points_px.iter().copied());
        let first = points.next()?;
        Some(points.fold((first, first), |(lo, hi), p| (lo.min(p), hi.max(p))))
    }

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
             <g fill=\"none\" stroke=\"{}\" stroke-width=\"{width_px}\" stroke-linecap=\"round\" stroke-linejoin=\"round\">\n",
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
}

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

// ---------------------------------------------------------------------------------------
// Building strokes (shared by all formats)

/// Collects strokes, removing consecutive duplicates, dropping strokes that collapse, and
/// enforcing the limits as it goes.
struct Builder<'l> {
    limits: &'l SketchLimits,
    strokes: Vec<Stroke>,
    current: Vec<DVec2>,
    /// Whether a stroke has begun and not ended.
    open: bool,
    /// Points stored so far (finished strokes and the current one).
    points: usize,
    report: SketchReport,
}

impl<'l> Builder<'l> {
    fn new(limits: &'l SketchLimits) -> Self {
        let report = SketchReport::default();
        Self { limits, strokes: Vec::new(), current: Vec::new(), open: false, points: 0, report }
    }

    /// Ends the current stroke, if any, and starts the next.
    fn begin_stroke(&mut self) -> Result<(), SketchError> {
        self.end_stroke();
        if self.report.input_strokes >= self.limits.max_strokes {
            return Err(SketchError::TooManyStrokes { limit: self.limits.max_strokes });
        }
        self.report.input_strokes += 1;
        self.open = true;
        Ok(())
    }

    /// Input index of the stroke being built (the last begun).
    fn stroke_index(&self) -> usize {
        self.report.input_strokes.saturating_sub(1)
    }

    fn push(&mut self, p: DVec2) -> Result<(), SketchError> {
        if self.current.last() == Some(&p) {
            self.report.duplicate_points += 1;
            return Ok(());
        }
        if self.points >= self.limits.max_points {
            return Err(SketchError::TooManyPoints { limit: self.limits.max_points });
        }
        self.current.push(p);
        self.points += 1;
        Ok(())
    }

    fn end_stroke(&mut self) {
        if !std::mem::replace(&mut self.open, false) {
            return;
        }
        if self.current.len() >= 2 {
            self.strokes.push(Stroke { points_px: std::mem::take(&mut self.current) });
        } else {
            self.points -= self.current.len();
            self.current.clear();
            self.report.dropped_strokes += 1;
        }
    }

    fn finish(mut self, image: Option<ImageSize>) -> Result<(Sketch, SketchReport), SketchError> {
        self.end_stroke();
        if self.strokes.is_empty() {
            return Err(SketchError::Empty {
                input_strokes: self.report.input_strokes,
                dropped: self.report.dropped_strokes,
            });
        }
        Ok((Sketch { image, strokes: self.strokes }, self.report))
    }
}

fn check_image_side(value: f64, what: &str) -> Result<u32, SketchError> {
    let rounded = value.round();
    if !(rounded >= 1.0 && rounded <= MAX_IMAGE_SIDE_PX as f64) {
        return Err(SketchError::ImageSize {
            reason: format!(
                "{what} is {value} px; it must be between 1 and {MAX_IMAGE_SIDE_PX} px"
            ),
        });
    }
    Ok(rounded as u32)
}

// ---------------------------------------------------------------------------------------
// JSON

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Flavor {
    Strokes,
    Differ,
    /// Decided by the first stroke's key (`points` or `path`).
    Auto,
}

/// Where the reader is, to name the value an error is about.
#[derive(Debug, Clone, Copy)]
enum Where {
    Top,
    Image,
    Strokes,
    Stroke(usize),
    Points(usize),
    Point(usize, usize),
}

struct JsonReader<'l> {
    builder: RefCell<Builder<'l>>,
    flavor: Cell<Flavor>,
    at: Cell<Where>,
    image: RefCell<Option<Value>>,
    /// The error a visitor stopped on; serde only carries its message.
    failure: RefCell<Option<SketchError>>,
}

impl JsonReader<'_> {
    fn fail<E: de::Error>(&self, error: SketchError) -> E {
        let message = error.to_string();
        *self.failure.borrow_mut() = Some(error);
        E::custom(message)
    }

    fn field(&self, at: Where) -> String {
        let key = match self.flavor.get() {
            Flavor::Differ => "path",
            _ => "points",
        };
        match at {
            Where::Top => "sketch".into(),
            Where::Image => "image".into(),
            Where::Strokes => "strokes".into(),
            Where::Stroke(i) => format!("strokes[{i}]"),
            Where::Points(i) => format!("strokes[{i}].{key}"),
            Where::Point(i, j) => format!("strokes[{i}].{key}[{j}]"),
        }
    }

    fn not_a_sketch(&self, reason: &str) -> SketchError {
        SketchError::UnknownFormat { what: "sketch".into(), reason: reason.into() }
    }

    /// Turns serde_json's error into ours, with the stroke and point it happened at.
    fn error(&self, e: serde_json::Error, data: &[u8]) -> SketchError {
        if let Some(failure) = self.failure.borrow_mut().take() {
            return failure;
        }
        let at = self.at.get();
        if let Where::Point(stroke, point) = at {
            // serde_json rejects numbers beyond f64 (`1e999`) as a syntax error.
            if e.to_string().starts_with("number out of range") {
                let value =
                    literal_at(data, e.line(), e.column()).unwrap_or_else(|| "beyond f64".into());
                return SketchError::NonFinite { stroke, point, value };
            }
        }
        match e.classify() {
            serde_json::error::Category::Data => match (at, self.flavor.get()) {
                (Where::Top, Flavor::Auto) => {
                    self.not_a_sketch("the JSON is not an object with a `strokes` array")
                }
                _ => SketchError::JsonField { field: self.field(at), reason: e.to_string() },
            },
            _ => SketchError::Json(e),
        }
    }
}

/// The number literal that ends at (`line`, `column`), as serde_json reports positions (from
/// 1, columns in bytes, on the number's last byte).
fn literal_at(data: &[u8], line: usize, column: usize) -> Option<String> {
    let line_start: usize =
        data.split_inclusive(|&b| b == b'\n').take(line.saturating_sub(1)).map(<[u8]>::len).sum();
    let is_number_byte =
        |b: u8| b.is_ascii_digit() || matches!(b, b'+' | b'-' | b'.' | b'e' | b'E');
    let end = (line_start + column).min(data.len());
    let mut start = end;
    while start > line_start && is_number_byte(data[start - 1]) {
        start -= 1;
    }
    let literal = std::str::from_utf8(&data[start..end]).ok()?;
    (!literal.is_empty()).then(|| literal.to_string())
}

fn parse_json(
    data: &[u8],
    flavor: Flavor,
    limits: &SketchLimits,
) -> Result<(Sketch, SketchReport), SketchError> {
    let data = data.strip_prefix(b"\xef\xbb\xbf").unwrap_or(data);
    let reader = JsonReader {
        builder: RefCell::new(Builder::new(limits)),
        flavor: Cell::new(flavor),
        at: Cell::new(Where::Top),
        image: RefCell::new(None),
        failure: RefCell::new(None),
    };
    let mut de = serde_json::Deserializer::from_slice(data);
    RootSeed(&reader)
        .deserialize(&mut de)
        .and_then(|()| de.end())
        .map_err(|e| reader.error(e, data))?;
    // DifferSketching carries no image size; whatever `image` such a file has is not ours.
    let image = match reader.flavor.get() {
        Flavor::Differ => None,
        _ => reader.image.take().map(|v| json_image(&v)).transpose()?,
    };
    reader.builder.into_inner().finish(image)
}

fn json_image(value: &Value) -> Result<ImageSize, SketchError> {
    let field =
        |field: &str, reason: String| SketchError::JsonField { field: field.into(), reason };
    let obj = value.as_object().ok_or_else(|| {
        field("image", format!("{value} is not an object {{\"width\": W, \"height\": H}}"))
    })?;
    if let Some(key) = obj.keys().find(|k| !matches!(k.as_str(), "width" | "height")) {
        return Err(field(
            &format!("image.{key}"),
            "unknown field; expected `width` and `height`".into(),
        ));
    }
    let side = |name: &str| -> Result<u32, SketchError> {
        let path = format!("image.{name}");
        let v = obj.get(name).ok_or_else(|| field(&path, "missing".into()))?;
        v.as_u64()
            .filter(|&n| (1..=MAX_IMAGE_SIDE_PX as u64).contains(&n))
            .map(|n| n as u32)
            .ok_or_else(|| {
                field(
                    &path,
                    format!(
                        "{v} is not a whole number of pixels between 1 and {MAX_IMAGE_SIDE_PX}"
                    ),
                )
            })
    };
    Ok(ImageSize { width: side("width")?, height: side("height")? })
}

struct RootSeed<'r, 'l>(&'r JsonReader<'l>);

impl<'de> DeserializeSeed<'de> for RootSeed<'_, '_> {
    type Value = ();
    fn deserialize<D: Deserializer<'de>>(self, d: D) -> Result<(), D::Error> {
        d.deserialize_map(self)
    }
}

impl<'de> Visitor<'de> for RootSeed<'_, '_> {
    type Value = ();
    fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
        f.write_str("a sketch: an object with a `strokes` array")
    }
    fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<(), A::Error> {
        let r = self.0;
        let (mut strokes, mut image) = (false, false);
        while let Some(key) = map.next_key::<String>()? {
            match key.as_str() {
                "strokes" if strokes => return Err(de::Error::duplicate_field("strokes")),
                "strokes" => {
                    strokes = true;
                    r.at.set(Where::Strokes);
                    map.next_value_seed(StrokesSeed(r))?;
                }
                "image" if image => return Err(de::Error::duplicate_field("image")),
                "image" => {
                    image = true;
                    r.at.set(Where::Image);
                    *r.image.borrow_mut() = Some(map.next_value::<Value>()?);
                }
                _ => {
                    map.next_value::<IgnoredAny>()?;
                }
            }
            r.at.set(Where::Top);
        }
        if !strokes {
            return Err(r.fail(match r.flavor.get() {
                Flavor::Auto => r.not_a_sketch("the JSON object has no `strokes` array"),
                _ => SketchError::JsonField {
                    field: "strokes".into(),
                    reason: "missing: a sketch has a `strokes` array".into(),
                },
            }));
        }
        Ok(())
    }
}

struct StrokesSeed<'r, 'l>(&'r JsonReader<'l>);

impl<'de> DeserializeSeed<'de> for StrokesSeed<'_, '_> {
    type Value = ();
    fn deserialize<D: Deserializer<'de>>(self, d: D) -> Result<(), D::Error> {
        d.deserialize_seq(self)
    }
}

impl<'de> Visitor<'de> for StrokesSeed<'_, '_> {
    type Value = ();
    fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
        f.write_str("an array of strokes")
    }
    fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<(), A::Error> {
        for i in 0.. {
            self.0.at.set(Where::Stroke(i));
            if seq.next_element_seed(StrokeSeed(self.0, i))?.is_none() {
                break;
            }
        }
        Ok(())
    }
}

struct StrokeSeed<'r, 'l>(&'r JsonReader<'l>, usize);

impl<'de> DeserializeSeed<'de> for StrokeSeed<'_, '_> {
    type Value = ();
    fn deserialize<D: Deserializer<'de>>(self, d: D) -> Result<(), D::Error> {
        d.deserialize_map(self)
    }
}

impl<'de> Visitor<'de> for StrokeSeed<'_, '_> {
    type Value = ();
    fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
        match self.0.flavor.get() {
            Flavor::Strokes => f.write_str("a stroke object with `points`"),
            Flavor::Differ => f.write_str("a stroke object with `path`"),
            Flavor::Auto => f.write_str("a stroke object with `points` or `path`"),
        }
    }
    fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<(), A::Error> {
        let (r, i) = (self.0, self.1);
        r.builder.borrow_mut().begin_stroke().map_err(|e| r.fail(e))?;
        let mut seen = false;
        while let Some(key) = map.next_key::<String>()? {
            let ours = match (key.as_str(), r.flavor.get()) {
                ("points", Flavor::Strokes) | ("path", Flavor::Differ) => true,
                ("points", Flavor::Auto) => {
                    r.flavor.set(Flavor::Strokes);
                    true
                }
                ("path", Flavor::Auto) => {
                    r.flavor.set(Flavor::Differ);
                    true
                }
                _ => false,
            };
            if !ours {
                map.next_value::<IgnoredAny>()?;
                continue;
            }
            if seen {
                return Err(de::Error::custom(format_args!("duplicate field `{key}`")));
            }
            seen = true;
            r.at.set(Where::Points(i));
            map.next_value_seed(PointsSeed(r, i))?;
            r.at.set(Where::Stroke(i));
        }
        if !seen {
            return Err(r.fail(match r.flavor.get() {
                Flavor::Auto => r.not_a_sketch(&format!(
                    "stroke {i} has neither `points` (stroke JSON) nor `path` (DifferSketching)"
                )),
                flavor => SketchError::JsonField {
                    field: format!("strokes[{i}]"),
                    reason: format!(
                        "has no `{}` array",
                        if flavor == Flavor::Differ { "path" } else { "points" }
                    ),
                },
            }));
        }
        r.builder.borrow_mut().end_stroke();
        Ok(())
    }
}

struct PointsSeed<'r, 'l>(&'r JsonReader<'l>, usize);

impl<'de> DeserializeSeed<'de> for PointsSeed<'_, '_> {
    type Value = ();
    fn deserialize<D: Deserializer<'de>>(self, d: D) -> Result<(), D::Error> {
        d.deserialize_seq(self)
    }
}

impl<'de> Visitor<'de> for PointsSeed<'_, '_> {
    type Value = ();
    fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
        f.write_str("an array of [x, y] points")
    }
    fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<(), A::Error> {
        let (r, stroke) = (self.0, self.1);
        for point in 0.. {
            r.at.set(Where::Point(stroke, point));
            let Some(p) = seq.next_element_seed(PointSeed)? else { break };
            if !p.is_finite() {
                let value = format!("({}, {})", p.x, p.y);
                return Err(r.fail(SketchError::NonFinite { stroke, point, value }));
            }
            if let Some(&value) = p.to_array().iter().find(|v| !(v.abs() <= MAX_COORDINATE_PX)) {
                return Err(r.fail(SketchError::OutOfRange { stroke, point, value }));
            }
            r.builder.borrow_mut().push(p).map_err(|e| r.fail(e))?;
        }
        Ok(())
    }
}

struct PointSeed;

impl<'de> DeserializeSeed<'de> for PointSeed {
    type Value = DVec2;
    fn deserialize<D: Deserializer<'de>>(self, d: D) -> Result<DVec2, D::Error> {
        d.deserialize_seq(self)
    }
}

impl<'de> Visitor<'de> for PointSeed {
    type Value = DVec2;
    fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
        f.write_str("a point [x, y]")
    }
    fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<DVec2, A::Error> {
        let x: f64 = seq.next_element()?.ok_or_else(|| de::Error::invalid_length(0, &self))?;
        let y: f64 = seq.next_element()?.ok_or_else(|| de::Error::invalid_length(1, &self))?;
        if seq.next_element::<IgnoredAny>()?.is_some() {
            return Err(de::Error::custom(
                "a point has more than two coordinates; expected [x, y]",
            ));
        }
        Ok(DVec2::new(x, y))
    }
}

// ---------------------------------------------------------------------------------------
// SVG

fn parse_svg(data: &[u8], limits: &SketchLimits) -> Result<(Sketch, SketchReport), SketchError> {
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
    // absurd control points would take unbounded time.
    let map = |b: &Builder, p: usvg::tiny_skia_path::Point| -> Result<DVec2, SketchError> {
        let q = t.transform_point2(point(p));
        if !(q.x.abs() <= MAX_COORDINATE_PX && q.y.abs() <= MAX_COORDINATE_PX) {
            return Err(SketchError::SvgElement {
                element: element(),
                reason: format!(
                    "stroke {}: point ({}, {}) px is not finite or farther than {MAX_COORDINATE_PX:e} px from the origin",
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

/// What the root `<svg>` says about the image size, as written.
enum Canvas {
    /// `width` and `height` in px: usvg maps the viewBox onto them.
    Pixels { width: f64, height: f64 },
    /// Sizes in other units, percentages or missing, and a viewBox: its user units are pixels.
    ViewBox { view_box: svgtypes::ViewBox, aspect: svgtypes::AspectRatio },
    /// No size at all: user units are pixels, and the image size is unknown.
    Unsized,
    /// Absolute units (mm, in, ...) and no viewBox: usvg's conversion to px (96 dpi).
    Converted,
}

impl Canvas {
    fn of_root(root: roxmltree::Node) -> Result<Self, SketchError> {
        let bad = |name: &str, value: &str, e: &dyn fmt::Display| {
            element_error(
                root,
                format!("attribute `{name}`=\"{}\" is malformed: {e}", shorten(value)),
            )
        };
        let length = |name: &str| -> Result<Option<svgtypes::Length>, SketchError> {
            root.attribute(name)
                .map(|v| svgtypes::Length::from_str(v.trim()).map_err(|e| bad(name, v, &e)))
                .transpose()
        };
        let (width, height) = (length("width")?, length("height")?);
        let view_box = root
            .attribute("viewBox")
            .map(|v| svgtypes::ViewBox::from_str(v).map_err(|e| bad("viewBox", v, &e)))
            .transpose()?;
        if let Some(vb) = view_box
            && !(vb.w > 0.0 && vb.h > 0.0 && vb.x.is_finite() && vb.y.is_finite())
        {
            return Err(SketchError::ImageSize {
                reason: format!("the viewBox is {} x {}; it must be positive", vb.w, vb.h),
            });
        }
        let aspect = root
            .attribute("preserveAspectRatio")
            .map(|v| {
                svgtypes::AspectRatio::from_str(v).map_err(|e| bad("preserveAspectRatio", v, &e))
            })
            .transpose()?
            .unwrap_or_default();
        use svgtypes::LengthUnit::{None as Unitless, Percent, Px};
        let px = |l: Option<svgtypes::Length>| {
            l.filter(|l| matches!(l.unit, Unitless | Px)).map(|l| l.number)
        };
        let missing = |l: Option<svgtypes::Length>| l.is_none_or(|l| l.unit == Percent);
        // Sizes are checked here, before usvg, which would reject them without saying which.
        Ok(match (px(width), px(height), view_box) {
            (Some(width), Some(height), _) => {
                check_image_side(width, "`width`")?;
                check_image_side(height, "`height`")?;
                Canvas::Pixels { width, height }
            }
            (_, _, Some(view_box)) => {
                check_image_side(view_box.w, "the viewBox width")?;
                check_image_side(view_box.h, "the viewBox height")?;
                Canvas::ViewBox { view_box, aspect }
            }
            _ if missing(width) && missing(height) => Canvas::Unsized,
            _ if !missing(width) && !missing(height) => Canvas::Converted,
            _ => {
                return Err(SketchError::ImageSize {
                    reason: "the SVG gives only one of `width` and `height`, and no viewBox".into(),
                });
            }
        })
    }

    /// The image size and the map from usvg's coordinates (its `size`) to image pixels.
    fn placement(&self, size: usvg::Size) -> Result<(Option<ImageSize>, DAffine2), SketchError> {
        let (sw, sh) = (size.width() as f64, size.height() as f64);
        let sized = |w: f64, h: f64| -> Result<(ImageSize, DAffine2), SketchError> {
            let image = ImageSize {
                width: check_image_side(w, "width")?,
                height: check_image_side(h, "height")?,
            };
            let scale =
                DAffine2::from_scale(DVec2::new(image.width as f64 / w, image.height as f64 / h));
            Ok((image, scale))
        };
        Ok(match *self {
            Canvas::Pixels { width, height } => {
                let (image, scale) = sized(width, height)?;
                // usvg's size is `width`×`height` in f32; map that exactly onto the image.
                (Some(image), scale * DAffine2::from_scale(DVec2::new(width / sw, height / sh)))
            }
            Canvas::ViewBox { view_box: vb, aspect } => {
                let (image, scale) = sized(vb.w, vb.h)?;
                let root = view_box_transform(vb, aspect, sw, sh);
                (
                    Some(image),
                    scale * DAffine2::from_translation(DVec2::new(-vb.x, -vb.y)) * root.inverse(),
                )
            }
            Canvas::Unsized => (None, DAffine2::IDENTITY),
            Canvas::Converted => {
                let (image, scale) = sized(sw, sh)?;
                (Some(image), scale)
            }
        })
    }
}

/// The viewBox → viewport map of SVG (`preserveAspectRatio` included), as usvg applies it.
fn view_box_transform(
    vb: svgtypes::ViewBox,
    aspect: svgtypes::AspectRatio,
    width: f64,
    height: f64,
) -> DAffine2 {
    use svgtypes::Align;
    let (sx, sy) = (width / vb.w, height / vb.h);
    if aspect.align == Align::None {
        return DAffine2::from_scale(DVec2::new(sx, sy))
            * DAffine2::from_translation(DVec2::new(-vb.x, -vb.y));
    }
    let s = if aspect.slice { sx.max(sy) } else { sx.min(sy) };
    let (ax, ay) = match aspect.align {
        Align::XMinYMin => (0.0, 0.0),
        Align::XMidYMin => (0.5, 0.0),
        Align::XMaxYMin => (1.0, 0.0),
        Align::XMinYMid => (0.0, 0.5),
        Align::XMidYMid | Align::None => (0.5, 0.5),
        Align::XMaxYMid => (1.0, 0.5),
        Align::XMinYMax => (0.0, 1.0),
        Align::XMidYMax => (0.5, 1.0),
        Align::XMaxYMax => (1.0, 1.0),
    };
    let offset = DVec2::new((width - vb.w * s) * ax, (height - vb.h * s) * ay);
    DAffine2::from_translation(offset)
        * DAffine2::from_scale(DVec2::splat(s))
        * DAffine2::from_translation(DVec2::new(-vb.x, -vb.y))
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

/// Rejects entity declarations that would be loaded from elsewhere or expand the document
/// beyond `limit` bytes, computing the expanded size exactly (an upper bound) from the
/// declarations before anything is expanded. roxmltree bounds only the depth and the fan-out
/// of one reference, not how often a large entity is used.
fn check_entities(text: &str, limit: u64) -> Result<(), SketchError> {
    if !text.contains("<!ENTITY") {
        return Ok(());
    }
    enum Decl<'a> {
        Internal(&'a str),
        External(String),
    }
    let mut decls: HashMap<&str, Vec<Decl>> = HashMap::new();
    let mut body = text.len();
    for token in xmlparser::Tokenizer::from(text) {
        let token = token.map_err(|e| SketchError::Entity {
            reason: format!("the DOCTYPE cannot be read: {e}"),
        })?;
        match token {
            xmlparser::Token::EntityDeclaration { name, definition, .. } => {
                let decl = match definition {
                    xmlparser::EntityDefinition::EntityValue(value) => {
                        Decl::Internal(value.as_str())
                    }
                    xmlparser::EntityDefinition::ExternalId(xmlparser::ExternalId::System(uri))
                    | xmlparser::EntityDefinition::ExternalId(xmlparser::ExternalId::Public(
                        _,
                        uri,
                    )) => Decl::External(shorten(uri.as_str())),
                };
                decls.entry(name.as_str()).or_default().push(decl);
            }
            xmlparser::Token::DtdEnd { span } | xmlparser::Token::EmptyDtd { span, .. } => {
                body = span.end();
                break;
            }
            xmlparser::Token::ElementStart { span, .. } => {
                body = span.start();
                break;
            }
            _ => {}
        }
    }
    // `&name;` references in `text` (character references and unterminated ones skipped).
    fn references(text: &str) -> impl Iterator<Item = &str> {
        text.match_indices('&').filter_map(|(i, _)| {
            let rest = &text[i + 1..];
            let end = rest.find(|c: char| c == ';' || c == '&' || c == '<' || c.is_whitespace())?;
            (rest.as_bytes()[end] == b';' && end > 0 && !rest.starts_with('#'))
                .then(|| &rest[..end])
        })
    }
    fn size<'a>(
        name: &'a str,
        decls: &HashMap<&'a str, Vec<Decl<'a>>>,
        sizes: &mut HashMap<&'a str, u64>,
        depth: usize,
    ) -> Result<u64, SketchError> {
        if let Some(&s) = sizes.get(name) {
            return Ok(s);
        }
        // Undeclared (predefined like `&lt;`, or unknown: roxmltree rejects those).
        let Some(list) = decls.get(name) else { return Ok(0) };
        if depth > MAX_ENTITY_DEPTH {
            return Err(SketchError::Entity {
                reason: format!(
                    "entity references nest deeper than {MAX_ENTITY_DEPTH} levels at `{name}` (a loop?)"
                ),
            });
        }
        let mut largest = 0u64;
        for decl in list {
            match decl {
                Decl::External(uri) => {
                    return Err(SketchError::Entity {
                        reason: format!(
                            "the SVG uses the external entity `{name}` (\"{uri}\"); external entities are never loaded"
                        ),
                    });
                }
                Decl::Internal(value) => {
                    let mut s = value.len() as u64;
                    for r in references(value) {
                        s = s.saturating_add(size(r, decls, sizes, depth + 1)?);
                    }
                    largest = largest.max(s);
                }
            }
        }
        sizes.insert(name, largest);
        Ok(largest)
    }
    let mut sizes = HashMap::new();
    let mut total = text.len() as u64;
    for r in references(&text[body..]) {
        total = total.saturating_add(size(r, &decls, &mut sizes, 0)?);
        if total > limit {
            return Err(SketchError::Entity {
                reason: format!(
                    "entity references would expand the SVG beyond the limit of {limit} bytes"
                ),
            });
        }
    }
    Ok(())
}

/// What one element or subtree would add to the drawing, for the limits.
#[derive(Debug, Clone, Copy, Default)]
struct Cost {
    strokes: u64,
    vertices: u64,
}

impl std::ops::AddAssign for Cost {
    fn add_assign(&mut self, o: Cost) {
        self.strokes = self.strokes.saturating_add(o.strokes);
        self.vertices = self.vertices.saturating_add(o.vertices);
    }
}

fn svg_element<'a, 'i>(node: roxmltree::Node<'a, 'i>) -> Option<&'a str> {
    (node.is_element() && node.tag_name().namespace() == Some(SVG_NS))
        .then(|| node.tag_name().name())
}

/// Validates what usvg would otherwise skip silently (path data, point lists, shape lengths,
/// transforms) and returns each shape's own cost.
fn validate_svg(
    doc: &roxmltree::Document,
) -> Result<HashMap<roxmltree::NodeId, Cost>, SketchError> {
    use svgtypes::PathSegment as S;
    let mut costs = HashMap::new();
    for node in doc.descendants() {
        let Some(tag) = svg_element(node) else { continue };
        let bad = |name: &str, value: &str, e: &dyn fmt::Display| {
            element_error(
                node,
                format!("attribute `{name}`=\"{}\" is malformed: {e}", shorten(value)),
            )
        };
        if let Some(t) = node.attribute("transform") {
            svgtypes::Transform::from_str(t).map_err(|e| bad("transform", t, &e))?;
        }
        let lengths = |names: &[&str]| -> Result<(), SketchError> {
            for &name in names {
                if let Some(v) = node.attribute(name)
                    && !(v.trim() == "auto" && matches!(name, "rx" | "ry"))
                {
                    svgtypes::Length::from_str(v.trim()).map_err(|e| bad(name, v, &e))?;
                }
            }
            Ok(())
        };
        let cost = match tag {
            "path" => {
                let d = node.attribute("d").unwrap_or("");
                let mut cost = Cost::default();
                for segment in svgtypes::PathParser::from(d) {
                    let segment = segment.map_err(|e| {
                        element_error(node, format!("path data `d` is malformed: {e}"))
                    })?;
                    let numbers: &[f64] = match &segment {
                        S::MoveTo { x, y, .. }
                        | S::LineTo { x, y, .. }
                        | S::SmoothQuadratic { x, y, .. } => &[*x, *y],
                        S::HorizontalLineTo { x, .. } => &[*x],
                        S::VerticalLineTo { y, .. } => &[*y],
                        S::CurveTo { x1, y1, x2, y2, x, y, .. } => &[*x1, *y1, *x2, *y2, *x, *y],
                        S::SmoothCurveTo { x2, y2, x, y, .. } => &[*x2, *y2, *x, *y],
                        S::Quadratic { x1, y1, x, y, .. } => &[*x1, *y1, *x, *y],
                        S::EllipticalArc { rx, ry, x, y, .. } => &[*rx, *ry, *x, *y],
                        S::ClosePath { .. } => &[],
                    };
                    // usvg stores f32: larger values would silently become infinite.
                    if let Some(v) = numbers.iter().find(|v| !(v.abs() <= f32::MAX as f64)) {
                        return Err(element_error(
                            node,
                            format!("path data `d` has the coordinate {v}, too large for SVG"),
                        ));
                    }
                    match segment {
                        S::MoveTo { .. } => cost.strokes += 1,
                        S::ClosePath { .. } => continue,
                        _ => {}
                    }
                    cost.vertices += 1;
                }
                cost
            }
            "polyline" | "polygon" => {
                let points = node.attribute("points").unwrap_or("");
                let mut n = 0u64;
                if !points.trim().is_empty() {
                    for number in svgtypes::NumberListParser::from(points.trim()) {
                        let v = number.map_err(|e| bad("points", points, &e))?;
                        if !(v.abs() <= f32::MAX as f64) {
                            return Err(bad(
                                "points",
                                points,
                                &format_args!("the coordinate {v} is too large for SVG"),
                            ));
                        }
                        n += 1;
                    }
                }
                if n % 2 == 1 {
                    return Err(bad(
                        "points",
                        points,
                        &format_args!("it has {n} numbers, not x y pairs"),
                    ));
                }
                Cost { strokes: 1, vertices: n / 2 + 1 }
            }
            "line" => {
                lengths(&["x1", "y1", "x2", "y2"])?;
                Cost { strokes: 1, vertices: 2 }
            }
            "rect" => {
                lengths(&["x", "y", "width", "height", "rx", "ry"])?;
                Cost { strokes: 1, vertices: 9 }
            }
            "circle" | "ellipse" => {
                lengths(&["cx", "cy", "r", "rx", "ry"])?;
                Cost { strokes: 1, vertices: 5 }
            }
            _ => continue,
        };
        costs.insert(node.id(), cost);
    }
    Ok(costs)
}

/// Elements whose content is never drawn where it stands (only referenced, or not geometry).
const NOT_DRAWN: [&str; 17] = [
    "defs",
    "symbol",
    "clipPath",
    "mask",
    "pattern",
    "marker",
    "linearGradient",
    "radialGradient",
    "filter",
    "style",
    "script",
    "metadata",
    "title",
    "desc",
    "image",
    "text",
    "foreignObject",
];

struct CostWalk<'a, 'i> {
    own: HashMap<roxmltree::NodeId, Cost>,
    ids: HashMap<&'a str, roxmltree::Node<'a, 'i>>,
    memo: HashMap<roxmltree::NodeId, Cost>,
    active: HashSet<roxmltree::NodeId>,
}

impl<'a, 'i> CostWalk<'a, 'i> {
    /// What `node` draws where it stands, `use` references expanded as usvg does.
    fn drawn(&mut self, node: roxmltree::Node<'a, 'i>, depth: usize) -> Result<Cost, SketchError> {
        let Some(tag) = svg_element(node) else { return Ok(Cost::default()) };
        if depth > MAX_SVG_DEPTH {
            return Err(element_error(
                node,
                format!("elements (and `use` references) nest deeper than {MAX_SVG_DEPTH} levels"),
            ));
        }
        if let Some(&cost) = self.own.get(&node.id()) {
            return Ok(cost);
        }
        match tag {
            "use" => {
                let href = node.attribute((XLINK_NS, "href")).or_else(|| node.attribute("href"));
                let Some(target) =
                    href.and_then(|h| h.strip_prefix('#')).and_then(|id| self.ids.get(id).copied())
                else {
                    return Ok(Cost::default());
                };
                // A cycle is an error in SVG; usvg skips direct ones and fails on the others
                // with a message that does not say why.
                if self.active.contains(&target.id()) || node.ancestors().any(|a| a == target) {
                    let id = shorten(target.attribute("id").unwrap_or_default());
                    return Err(element_error(
                        node,
                        format!("refers to `#{id}`, which contains this reference (a cycle)"),
                    ));
                }
                if let Some(&cost) = self.memo.get(&target.id()) {
                    return Ok(cost);
                }
                self.active.insert(target.id());
                let cost = self.content(target, depth + 1);
                self.active.remove(&target.id());
                let cost = cost?;
                self.memo.insert(target.id(), cost);
                Ok(cost)
            }
            t if NOT_DRAWN.contains(&t) => Ok(Cost::default()),
            _ => self.children(node, depth),
        }
    }

    /// What `node` draws when referenced (a `symbol`'s or `marker`'s content, too).
    fn content(
        &mut self,
        node: roxmltree::Node<'a, 'i>,
        depth: usize,
    ) -> Result<Cost, SketchError> {
        match svg_element(node) {
            Some(t) if NOT_DRAWN.contains(&t) => self.children(node, depth),
            _ => self.drawn(node, depth),
        }
    }

    fn children(
        &mut self,
        node: roxmltree::Node<'a, 'i>,
        depth: usize,
    ) -> Result<Cost, SketchError> {
        let mut cost = Cost::default();
        for child in node.children() {
            cost += self.drawn(child, depth + 1)?;
        }
        Ok(cost)
    }
}

/// Bounds what the drawing can become before usvg builds it: `use` references and markers
/// copy content, so a small file can expand exponentially (usvg stops only at 1 M elements,
/// and each copy of a long path is the whole path again).
fn check_svg_cost(
    doc: &roxmltree::Document,
    own: HashMap<roxmltree::NodeId, Cost>,
    limits: &SketchLimits,
) -> Result<(), SketchError> {
    let mut ids = HashMap::new();
    for node in doc.descendants() {
        if let Some(id) = node.attribute("id") {
            ids.entry(id).or_insert(node);
        }
    }
    let mut walk = CostWalk { own, ids, memo: HashMap::new(), active: HashSet::new() };
    let mut total = walk.drawn(doc.root_element(), 0)?;
    // A marker is drawn at vertices of the paths that use it; assume all of them do.
    let mut marker = Cost::default();
    for node in doc.descendants().filter(|n| svg_element(*n) == Some("marker")) {
        marker += walk.content(node, 0)?;
    }
    if marker.strokes > 0 {
        total.strokes = total.strokes.saturating_add(total.vertices.saturating_mul(marker.strokes));
        total.vertices =
            total.vertices.saturating_add(total.vertices.saturating_mul(marker.vertices));
    }
    if total.strokes > limits.max_strokes as u64 {
        return Err(SketchError::TooManyStrokes { limit: limits.max_strokes });
    }
    if total.vertices > limits.max_points as u64 {
        return Err(SketchError::TooManyPoints { limit: limits.max_points });
    }
    Ok(())
}

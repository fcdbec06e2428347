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
//!
//! **PNG and JPEG** (a scan or a photo of a drawing) are vectorized: binarized, thinned to a
//! skeleton, traced into polylines split at junctions and smoothed, in the picture's pixels
//! (see `raster`). Their format is sniffed from the content, and the header's size is
//! checked against [`SketchLimits`] before any pixel is decoded.
//!
//! One file per concern: `svg` (with its pre-checks), `json` (stroke JSON and
//! DifferSketching, one streaming reader for both: they differ in one key), `raster` (the
//! vectorizer, one file per stage), `builder` (the cleanup every format shares), `write`
//! (the StrokesJson, SVG and raster forms of a [`Sketch`]).

mod builder;
mod json;
mod raster;
mod svg;
mod write;

use std::io::Read;
use std::path::Path;

use glam::DVec2;
use usvg::roxmltree;

use crate::cancel::{CancelFlag, Cancelled};
use crate::io::camera::ImageSize;
use json::{Flavor, parse_json};
pub use raster::{Binarization, Polarity, RasterReport, raster_work_bytes};
use raster::{RasterKind, parse_raster, sniff};
use svg::parse_svg;

/// Curves are flattened until no point of the curve is farther than this from the polyline.
pub const FLATTEN_TOLERANCE_PX: f64 = 0.1;

/// Coordinates farther than this from the image origin are rejected: no drawing has them
/// (600 times the largest image side), and they would make sums of squares overflow and
/// flattening produce unbounded work.
pub const MAX_COORDINATE_PX: f64 = 1e7;

/// Limits that keep a hostile or accidental upload from exhausting memory or time. The
/// last two bound the work of every later stage: matching resamples strokes at a fraction of
/// the image diagonal, so a bounded length in diagonals is a bounded number of samples.
#[derive(Debug, Clone, Copy)]
pub struct SketchLimits {
    /// Largest accepted file, in bytes (for SVG, also the largest size after entity expansion).
    pub max_bytes: u64,
    /// Most strokes (SVG subpaths or JSON stroke entries, before dropping empty ones).
    pub max_strokes: usize,
    /// Most points in all strokes together, after flattening and removing duplicates.
    pub max_points: usize,
    /// Most points in one stroke, after flattening and removing duplicates.
    pub max_stroke_points: usize,
    /// How far outside the image a point (an SVG control point too) may lie, in image sizes:
    /// 1 accepts `x` in `[−W, 2W]` and `y` in `[−H, 2H]`. A pen running past the edge stays
    /// far within it; a point beyond it is in the wrong coordinates, and is rejected (not
    /// clipped: clipping would change the drawing silently).
    pub max_outside_images: f64,
    /// Most stroke length in all strokes together, in image diagonals (the real sketches in
    /// `shared/data` are 3 to 21).
    pub max_length_diag: f64,
    /// Longest side of a PNG or JPEG, pixels (read from the header, before decoding).
    pub max_raster_side_px: u32,
    /// Most pixels in a PNG or JPEG (the vectorizer needs a few bytes a pixel).
    pub max_raster_pixels: u64,
    /// Most bytes the decoder may allocate for a PNG or JPEG (its pixels at their own depth
    /// and colour type, and its working buffers).
    pub max_raster_decoded_bytes: u64,
    /// Most memory vectorizing one PNG or JPEG may take, bytes, by [`raster_work_bytes`]'s
    /// bound, checked from the header before decoding.
    pub max_raster_work_bytes: u64,
}

impl Default for SketchLimits {
    fn default() -> Self {
        Self {
            max_bytes: 32 * 1024 * 1024,
            max_strokes: 100_000,
            max_points: 5_000_000,
            max_stroke_points: 200_000,
            max_outside_images: 1.0,
            max_length_diag: 250.0,
            max_raster_side_px: 8192,
            max_raster_pixels: 40_000_000,
            max_raster_decoded_bytes: 512 * 1024 * 1024,
            max_raster_work_bytes: 1024 * 1024 * 1024,
        }
    }
}

/// A sketch file's format (a file's extension, an upload's field, or sniffed).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SketchFormat {
    /// SVG paths and shapes.
    Svg,
    /// The project's own `{"image": {...}, "strokes": [{"points": [[x, y], ...]}]}`.
    StrokesJson,
    /// DifferSketching's `{"strokes": [{"path": [[x, y], ...]}]}`, with no image size.
    DifferSketching,
    /// A PNG picture of a drawing, vectorized.
    Png,
    /// A JPEG picture of a drawing, vectorized.
    Jpeg,
}

/// Why a sketch was rejected, naming the file, element, stroke or point at fault. Stroke and
/// point indices count from 0 in the input.
#[derive(Debug, thiserror::Error)]
pub enum SketchError {
    /// The file could not be opened or read.
    #[error("cannot read sketch file {path}: {source}")]
    Read {
        /// The file, as given.
        path: String,
        /// What the operating system said.
        source: std::io::Error,
    },
    /// The input is larger than [`SketchLimits::max_bytes`].
    #[error("sketch is {bytes} bytes, more than the limit of {limit} bytes")]
    TooLarge {
        /// The input's size (for SVG, possibly after entity expansion), bytes.
        bytes: u64,
        /// The limit, bytes.
        limit: u64,
    },
    /// Neither SVG nor a known JSON form.
    #[error("{what}: unknown sketch format: {reason}")]
    UnknownFormat {
        /// The file (or "sketch" for data in memory).
        what: String,
        /// What was found instead.
        reason: String,
    },
    /// The SVG is not UTF-8 text.
    #[error("sketch is not SVG text: byte {offset} is not UTF-8 text (binary file?)")]
    NotText {
        /// The first byte that is not UTF-8.
        offset: usize,
    },
    /// Not JSON at all (syntax), with serde_json's line and column.
    #[error("sketch is not valid JSON: {0}")]
    Json(serde_json::Error),
    /// JSON whose shape is wrong.
    #[error("sketch JSON field `{field}`: {reason}")]
    JsonField {
        /// The path of the value (`strokes[3].points[5]`).
        field: String,
        /// What is wrong with it.
        reason: String,
    },
    /// A JSON coordinate that is not a finite f64 (`1e999`).
    #[error("stroke {stroke}, point {point}: coordinate {value} is not a finite number")]
    NonFinite {
        /// The stroke's index.
        stroke: usize,
        /// The point's index in its stroke.
        point: usize,
        /// The number as written.
        value: String,
    },
    /// A coordinate beyond [`MAX_COORDINATE_PX`].
    #[error(
        "stroke {stroke}, point {point}: coordinate {value} is farther than \
         {MAX_COORDINATE_PX:e} px from the origin"
    )]
    OutOfRange {
        /// The stroke's index.
        stroke: usize,
        /// The point's index in its stroke.
        point: usize,
        /// The coordinate, pixels.
        value: f64,
    },
    /// More strokes than [`SketchLimits::max_strokes`].
    #[error("sketch has more than {limit} strokes")]
    TooManyStrokes {
        /// The limit.
        limit: usize,
    },
    /// More points than [`SketchLimits::max_points`].
    #[error("sketch has more than {limit} points")]
    TooManyPoints {
        /// The limit.
        limit: usize,
    },
    /// More points in one stroke than [`SketchLimits::max_stroke_points`].
    #[error("stroke {stroke} has more than {limit} points (max_stroke_points)")]
    TooManyStrokePoints {
        /// The stroke's index.
        stroke: usize,
        /// The limit.
        limit: usize,
    },
    /// A point farther outside the image than [`SketchLimits::max_outside_images`].
    #[error(
        "stroke {stroke}: point ({x}, {y}) px is farther outside the {}x{} px image than \
         {limit} times its size (max_outside_images)",
        .image.width, .image.height
    )]
    OutsideImage {
        /// The stroke's index.
        stroke: usize,
        /// The point, pixels.
        x: f64,
        /// The point, pixels.
        y: f64,
        /// The image.
        image: ImageSize,
        /// The limit, image sizes.
        limit: f64,
    },
    /// Strokes longer in all than [`SketchLimits::max_length_diag`].
    #[error(
        "the strokes are {length_diag:.1} image diagonals long in all, more than the limit of \
         {limit} (max_length_diag)"
    )]
    TooLong {
        /// The strokes' total length, image diagonals.
        length_diag: f64,
        /// The limit, image diagonals.
        limit: f64,
    },
    /// Not well-formed XML (roxmltree's message has the line and column).
    #[error("SVG is not well-formed XML: {0}")]
    Xml(roxmltree::Error),
    /// Well-formed XML, but not an SVG document (or a compressed one).
    #[error("not an SVG: {reason}")]
    NotSvg {
        /// What the document is instead.
        reason: String,
    },
    /// Entity declarations that would be loaded from elsewhere or expand without bound.
    #[error("SVG entities rejected: {reason}")]
    Entity {
        /// Which entity, and why.
        reason: String,
    },
    /// A problem in one element.
    #[error("SVG {element}: {reason}")]
    SvgElement {
        /// The element (`<path id="4"> at line 12`).
        element: String,
        /// What is wrong with it.
        reason: String,
    },
    /// usvg could not build its tree.
    #[error("SVG cannot be read: {0}")]
    Svg(usvg::Error),
    /// The declared image size is unusable (missing half, zero, too large).
    #[error("sketch image size: {reason}")]
    ImageSize {
        /// Which size, and why.
        reason: String,
    },
    /// A PNG or JPEG that cannot be decoded: truncated, corrupt, or not of its format.
    #[error("{format} cannot be decoded: {reason}")]
    RasterDecode {
        /// `PNG` or `JPEG`.
        format: &'static str,
        /// What the decoder found.
        reason: String,
    },
    /// A PNG or JPEG larger than [`SketchLimits::max_raster_side_px`],
    /// [`SketchLimits::max_raster_pixels`] or [`SketchLimits::max_raster_decoded_bytes`].
    #[error("{format} is too large: {reason}")]
    RasterTooLarge {
        /// `PNG` or `JPEG`.
        format: &'static str,
        /// Its size, and the limit.
        reason: String,
    },
    /// Vectorizing a PNG or JPEG was stopped (its request ended, the server shuts down).
    #[error("vectorizing the sketch was cancelled")]
    Cancelled(#[from] Cancelled),
    /// A PNG or JPEG in which no line could be found (blank, or only specks).
    #[error("no strokes found in the image: {reason}")]
    NoStrokes {
        /// What the image holds instead.
        reason: String,
    },
    /// No stroke survives cleanup.
    #[error(
        "sketch has no strokes with at least 2 distinct points{}",
        if *.input_strokes > 0 {
            format!(" ({} of {} strokes collapsed to a single point or none)", .dropped, .input_strokes)
        } else {
            String::new()
        }
    )]
    Empty {
        /// Strokes in the input.
        input_strokes: usize,
        /// Strokes dropped for having fewer than 2 distinct points.
        dropped: usize,
    },
    /// The sketch was drawn for another image size, and rescaling was not asked for.
    #[error(
        "sketch image is {}x{} px but the camera image is {}x{} px: to scale the sketch to it, \
         pass `rescale_sketch=true` (the API's form field) or `--rescale-sketch` (the CLI)",
        .sketch.width, .sketch.height, .image.width, .image.height
    )]
    ImageMismatch {
        /// The sketch's image.
        sketch: ImageSize,
        /// The camera's image.
        image: ImageSize,
    },
    /// Rescaling would distort the drawing.
    #[error(
        "cannot rescale the {}x{} px sketch to {}x{} px: the aspect ratios differ by more than 1%",
        .sketch.width, .sketch.height, .image.width, .image.height
    )]
    AspectMismatch {
        /// The sketch's image.
        sketch: ImageSize,
        /// The camera's image.
        image: ImageSize,
    },
}

/// One stroke: a polyline in image pixels with at least 2 points and no two consecutive
/// points equal.
#[derive(Debug, Clone, PartialEq)]
pub struct Stroke {
    /// The points, image pixels (origin top-left, y down).
    pub points_px: Vec<DVec2>,
}

/// A parsed sketch: never empty; `image` is `None` when the file has no size (DifferSketching,
/// an SVG without width, height and viewBox) and the camera's image is to be used
/// ([`Sketch::fit_to_image`]).
#[derive(Debug, Clone, PartialEq)]
pub struct Sketch {
    /// The image the strokes live in, if the file says.
    pub image: Option<ImageSize>,
    /// The strokes, in the file's order.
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
        SketchFormat::Png => raster_only(data, RasterKind::Png, limits),
        SketchFormat::Jpeg => raster_only(data, RasterKind::Jpeg, limits),
    }
}

/// A raster sketch of the named kind; content of another format is an error naming it.
fn raster_only(
    data: &[u8],
    kind: RasterKind,
    limits: &SketchLimits,
) -> Result<(Sketch, SketchReport), SketchError> {
    if sniff(data) != Some(kind) {
        return Err(SketchError::RasterDecode {
            format: kind.name(),
            reason: format!("the data does not start with the {} signature", kind.name()),
        });
    }
    parse_raster(data, kind, limits, &CancelFlag::never())
        .map(|(sketch, report, _)| (sketch, report))
}

/// Parses a sketch whose format is not named (an upload), by its content: PNG or JPEG by
/// their signatures, JSON when its first non-blank byte is `{` (stroke JSON or
/// DifferSketching, by the first stroke's key), SVG otherwise. A picture's vectorizing stops
/// with [`SketchError::Cancelled`] soon after `cancel` is raised.
pub fn parse_sketch_sniffed(
    data: &[u8],
    limits: &SketchLimits,
    cancel: &CancelFlag,
) -> Result<Sketch, SketchError> {
    if data.len() as u64 > limits.max_bytes {
        return Err(SketchError::TooLarge { bytes: data.len() as u64, limit: limits.max_bytes });
    }
    if let Some(kind) = sniff(data) {
        return parse_raster(data, kind, limits, cancel).map(|(sketch, _, _)| sketch);
    }
    let json = data.iter().find(|b| !b.is_ascii_whitespace()) == Some(&b'{');
    let parsed =
        if json { parse_json(data, Flavor::Auto, limits) } else { parse_svg(data, limits) };
    parsed.map(|(sketch, _)| sketch)
}

/// Vectorizes a PNG or JPEG held in memory (sniffed by content), also saying what the
/// vectorizer found: the `vectorize` verb. Stops with [`SketchError::Cancelled`] soon after
/// `cancel` is raised.
pub fn vectorize_raster(
    data: &[u8],
    limits: &SketchLimits,
    cancel: &CancelFlag,
) -> Result<(Sketch, RasterReport), SketchError> {
    if data.len() as u64 > limits.max_bytes {
        return Err(SketchError::TooLarge { bytes: data.len() as u64, limit: limits.max_bytes });
    }
    let kind = sniff(data).ok_or_else(|| SketchError::RasterDecode {
        format: "PNG or JPEG",
        reason: "the data starts with neither format's signature".into(),
    })?;
    parse_raster(data, kind, limits, cancel).map(|(sketch, _, raster)| (sketch, raster))
}

/// Reads a sketch file. The format comes from the extension: `.svg` is SVG; `.json` is
/// StrokesJson when its strokes have `points`, DifferSketching when they have `path`;
/// `.png`, `.jpg` and `.jpeg` are pictures, vectorized. A file whose content starts with the
/// PNG or JPEG signature is read as that picture whatever its extension (a JPEG saved as
/// `.png` is common).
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
    let named = match extension.as_deref() {
        Some("svg") => SketchFormat::Svg,
        Some("json") => SketchFormat::StrokesJson,
        Some("png") => SketchFormat::Png,
        Some("jpg" | "jpeg") => SketchFormat::Jpeg,
        other => {
            let found =
                other.map(|e| format!("extension `.{e}`")).unwrap_or_else(|| "no extension".into());
            return Err(SketchError::UnknownFormat {
                what: shown(),
                reason: format!(
                    "{found}; sketches are .svg, .json (stroke JSON or DifferSketching), \
                     .png, .jpg or .jpeg"
                ),
            });
        }
    };
    let data = read_limited(path, limits)?;
    let result = match (sniff(&data), named) {
        (Some(kind), _) => parse_raster(&data, kind, limits, &CancelFlag::never())
            .map(|(s, report, _)| (s, report)),
        (None, SketchFormat::Png) => raster_only(&data, RasterKind::Png, limits),
        (None, SketchFormat::Jpeg) => raster_only(&data, RasterKind::Jpeg, limits),
        (None, SketchFormat::Svg) => parse_svg(&data, limits),
        (None, _) => parse_json(&data, Flavor::Auto, limits),
    };
    result.map_err(|e| match e {
        SketchError::UnknownFormat { reason, .. } => {
            SketchError::UnknownFormat { what: shown(), reason }
        }
        other => other,
    })
}

/// Reads a file of at most [`SketchLimits::max_bytes`] (one byte past it is read, not more:
/// the size on disk says nothing for special files).
pub(crate) fn read_limited(path: &Path, limits: &SketchLimits) -> Result<Vec<u8>, SketchError> {
    let read_err = |source| SketchError::Read { path: path.display().to_string(), source };
    let file = std::fs::File::open(path).map_err(read_err)?;
    let bytes = file.metadata().map_err(read_err)?.len();
    if bytes > limits.max_bytes {
        return Err(SketchError::TooLarge { bytes, limit: limits.max_bytes });
    }
    let mut data = Vec::new();
    file.take(limits.max_bytes.saturating_add(1)).read_to_end(&mut data).map_err(read_err)?;
    if data.len() as u64 > limits.max_bytes {
        return Err(SketchError::TooLarge { bytes: data.len() as u64, limit: limits.max_bytes });
    }
    Ok(data)
}

/// Checks strokes against the image they are drawn in: every point within
/// [`SketchLimits::max_outside_images`] of it, the total length within
/// [`SketchLimits::max_length_diag`]. `input_index` maps a stroke to its index in the input.
pub(super) fn check_drawn_in(
    strokes: &[Stroke],
    input_index: impl Fn(usize) -> usize,
    image: ImageSize,
    limits: &SketchLimits,
) -> Result<(), SketchError> {
    let size = DVec2::new(image.width as f64, image.height as f64);
    let margin = size * limits.max_outside_images;
    let (lo, hi) = (-margin, size + margin);
    let mut length_px = 0.0;
    for (k, stroke) in strokes.iter().enumerate() {
        if let Some(p) = stroke.points_px.iter().find(|p| !(p.cmpge(lo).all() && p.cmple(hi).all()))
        {
            return Err(SketchError::OutsideImage {
                stroke: input_index(k),
                x: p.x,
                y: p.y,
                image,
                limit: limits.max_outside_images,
            });
        }
        length_px += stroke.points_px.windows(2).map(|w| w[0].distance(w[1])).sum::<f64>();
    }
    let length_diag = length_px / image.diag_px();
    if !(length_diag <= limits.max_length_diag) {
        return Err(SketchError::TooLong { length_diag, limit: limits.max_length_diag });
    }
    Ok(())
}

impl Sketch {
    /// Makes the sketch live in `image`: if it has no size (DifferSketching), adopts `image`;
    /// if its size equals `image`, unchanged; otherwise, if `rescale` is true, scales the
    /// points (x by W'/W, y by H'/H; an error if the aspect ratios differ by more than 1%,
    /// since that would distort the drawing), else returns [`SketchError::ImageMismatch`]
    /// naming both sizes: a sketch drawn for another image must not be matched silently.
    ///
    /// A sketch without a size is checked against `image` as it adopts it, with the default
    /// [`SketchLimits::max_outside_images`] and [`SketchLimits::max_length_diag`] (a sized
    /// one was checked against its own image when parsed; rescaling keeps both in bounds).
    pub fn fit_to_image(self, image: ImageSize, rescale: bool) -> Result<Sketch, SketchError> {
        let sketch = match self.image {
            None => {
                check_drawn_in(&self.strokes, |k| k, image, &SketchLimits::default())?;
                return Ok(Sketch { image: Some(image), strokes: self.strokes });
            }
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

    /// Points in all strokes together.
    pub fn point_count(&self) -> usize {
        self.strokes.iter().map(|s| s.points_px.len()).sum()
    }

    /// Bounding box of all points (min, max), None if empty.
    pub fn bounds(&self) -> Option<(DVec2, DVec2)> {
        let mut points = self.strokes.iter().flat_map(|s| s.points_px.iter().copied());
        let first = points.next()?;
        Some(points.fold((first, first), |(lo, hi), p| (lo.min(p), hi.max(p))))
    }
}

//! Raster sketches (PNG, JPEG): a scan or photo of a line drawing vectorized into strokes in
//! the picture's pixels, one stage a file:
//!
//! 1. `decode`: the format sniffed from the content, the header's size checked against
//!    [`SketchLimits`] before decoding, grey levels (alpha on white paper);
//! 2. `binarize`: denoise, polarity (dark on light or light on dark), the paper's level
//!    (global, or adaptive per tile when the paper is shaded), Otsu's threshold on the ink
//!    above the paper, specks and pinholes removed;
//! 3. `thin`: Guo–Hall thinning to a 1-pixel 8-connected skeleton;
//! 4. `trace`: the skeleton's graph, split at ends and junctions into branches, spurs
//!    shorter than the line width removed;
//! 5. `smooth`: the pixel staircase smoothed out along each branch, Ramer–Douglas–Peucker,
//!    short branches dropped.
//!
//! The strokes then go through the cleanup every format shares (`builder`), and the sketch's
//! image is the picture's size. Memory after decoding is a few bytes a pixel (the decoder
//! itself is capped by [`SketchLimits::max_raster_decoded_bytes`]); every loop is bounded by
//! the pixels or the skeleton, and a skeleton longer than [`SketchLimits::max_points`]
//! pixels is refused before it is traced.

mod binarize;
mod decode;
mod smooth;
mod thin;
mod trace;

pub use binarize::{Binarization, Polarity};
pub(crate) use decode::{RasterKind, sniff};

use super::builder::Builder;
use super::{Sketch, SketchError, SketchLimits, SketchReport};
use crate::cancel::{CancelFlag, Cancelled};
use crate::io::camera::ImageSize;

/// The 8 neighbours as (dx, dy), y down.
/// At a junction, a branch's direction is measured over this many line widths from it
/// (at least [`CONTINUE_REACH_MIN_PX`]): far enough that the blob thinning leaves at a
/// junction does not bend it. Chosen on seeds 1–4 of `examples/raster_report.rs` among 2, 3
/// and 5 (matching precision 0.049 below the vector sketch's without continuation, 0.033
/// with 2 or 3, 0.036 with 5, means over the variants); on seeds 101–104 it moves precision
/// by nothing (0.065 → 0.063 below) and chamfer by −5% (docs/raster-report.md).
const CONTINUE_REACH_WIDTHS: f64 = 2.0;
const CONTINUE_REACH_MIN_PX: f64 = 8.0;

const NEIGHBOURS: [(isize, isize); 8] =
    [(-1, -1), (0, -1), (1, -1), (-1, 0), (1, 0), (-1, 1), (0, 1), (1, 1)];

/// One byte per pixel, row-major: grey levels, ink strength or a 0/1 mask.
struct Plane {
    width: usize,
    height: usize,
    data: Vec<u8>,
}

/// A plane of `width × height` with `f(x, y)` at each pixel.
#[cfg(test)]
fn test_plane(width: usize, height: usize, f: impl Fn(usize, usize) -> u8) -> Plane {
    let mut data = Vec::with_capacity(width * height);
    for y in 0..height {
        for x in 0..width {
            data.push(f(x, y));
        }
    }
    Plane { width, height, data }
}

/// What the vectorizer found, for the `vectorize` verb and logs.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct RasterReport {
    /// `PNG` or `JPEG`.
    pub format: &'static str,
    /// The picture (and so the sketch's image).
    pub image: ImageSize,
    /// Which way round ink and paper were found to be.
    pub polarity: Polarity,
    /// How the paper's level was estimated.
    pub binarization: Binarization,
    /// Otsu's threshold, grey levels of ink above the paper.
    pub threshold: u8,
    /// Pixels found to be ink.
    pub ink_px: usize,
    /// Pixels of the skeleton.
    pub skeleton_px: usize,
    /// The lines' mean width, ink pixels over skeleton pixels.
    pub line_width_px: f64,
    /// Branches traced (before short ones were dropped).
    pub branches: usize,
}

/// Bytes the stages before tracing hold per pixel beyond the decoded picture: the grey,
/// blurred and ink planes, the components' marks and stack, thinning's queue and candidate
/// lists (`u32`). The worst measured is 6.7 (`examples/raster_budget.rs`, 2-pixel lines
/// 4 px apart at 40 M pixels); the bound leaves a margin over it.
const BYTES_PER_PX_BEFORE_TRACING: u64 = 9;

/// Bytes tracing holds per pixel of the picture (the skeleton plane, the walks' marks) and
/// per skeleton pixel (the pixel list, the nodes' map, the branches' points). The worst
/// measured is about 82 a skeleton pixel (1-bit noise at 40 M pixels: 3.4 M skeleton
/// pixels, 361 MB in all).
const BYTES_PER_PX_TRACING: u64 = 2;
const BYTES_PER_SKELETON_PX: u64 = 100;

/// A skeleton has at most this fraction of the picture's pixels, or it is refused before
/// tracing: the denoising blur erases lines closer than 3 px (1-pixel lines 3 px apart read
/// as a flat grey), so only lines 4 px apart or more survive, a quarter of the pixels at
/// most; a drawing's skeleton is about 1% of its pixels.
const MAX_SKELETON_FRACTION: f64 = 1.0 / 3.0;

/// The most memory vectorizing `data` can take, bytes: `None` for data that is not a PNG or
/// JPEG, or whose header cannot be read (its decoding fails before allocating).
///
/// A server reserves this from its raster budget before it vectorizes; a picture whose
/// bound is over [`SketchLimits::max_raster_work_bytes`] is refused before decoding. The
/// bound is the larger of the stages before tracing (the decoded picture, a grey copy of a
/// colour one, 9 bytes a pixel) and tracing (the largest skeleton allowed:
/// a third of the pixels, at most [`SketchLimits::max_points`]).
pub fn raster_work_bytes(data: &[u8], limits: &SketchLimits) -> Option<u64> {
    let kind = sniff(data)?;
    let header = decode::header(data, kind, limits)?;
    Some(work_bytes(&header, limits))
}

fn work_bytes(header: &decode::Header, limits: &SketchLimits) -> u64 {
    let pixels = header.width as u64 * header.height as u64;
    // A picture that is not 8-bit grey is converted to a grey copy (grey and alpha when it
    // has alpha) while it is held.
    let conversion = if header.grey8 { 0 } else { 2 * pixels };
    let before_tracing = header
        .decoded_bytes
        .saturating_add(conversion)
        .saturating_add(pixels.saturating_mul(BYTES_PER_PX_BEFORE_TRACING));
    let tracing = pixels
        .saturating_mul(BYTES_PER_PX_TRACING)
        .saturating_add(max_skeleton_px(pixels, limits).saturating_mul(BYTES_PER_SKELETON_PX));
    before_tracing.max(tracing)
}

/// The largest skeleton traced in a picture of `pixels`.
fn max_skeleton_px(pixels: u64, limits: &SketchLimits) -> u64 {
    ((pixels as f64 * MAX_SKELETON_FRACTION) as u64).min(limits.max_points as u64)
}

/// Vectorizes the PNG or JPEG in `data` into a sketch in its pixels; stops with
/// [`SketchError::Cancelled`] soon after `cancel` is raised.
pub(super) fn parse_raster(
    data: &[u8],
    kind: RasterKind,
    limits: &SketchLimits,
    cancel: &CancelFlag,
) -> Result<(Sketch, SketchReport, RasterReport), SketchError> {
    if let Some(header) = decode::header(data, kind, limits) {
        let needed = work_bytes(&header, limits);
        if needed > limits.max_raster_work_bytes {
            return Err(SketchError::RasterTooLarge {
                format: kind.name(),
                reason: format!(
                    "{}x{} px: vectorizing it needs up to {} MiB, more than {} MiB \
                     (max_raster_work_bytes)",
                    header.width,
                    header.height,
                    needed >> 20,
                    limits.max_raster_work_bytes >> 20
                ),
            });
        }
    }
    let grey = decode::decode_grey(data, kind, limits)?;
    cancel.check()?;
    let image = ImageSize { width: grey.width as u32, height: grey.height as u32 };
    let ink = binarize::binarize(&grey, cancel).map_err(|e| match e {
        binarize::NoInk::Blank(reason) => SketchError::NoStrokes { reason },
        binarize::NoInk::Cancelled => SketchError::Cancelled(Cancelled),
    })?;
    drop(grey);
    let ink_px = ink.mask.data.iter().filter(|&&v| v != 0).count();
    let mut skeleton = ink.mask;
    thin::thin(&mut skeleton, cancel)?;
    let skeleton_px = skeleton.data.iter().filter(|&&v| v != 0).count();
    if skeleton_px > limits.max_points {
        return Err(SketchError::TooManyPoints { limit: limits.max_points });
    }
    if skeleton_px as u64 > max_skeleton_px(skeleton.data.len() as u64, limits) {
        return Err(SketchError::NoStrokes {
            reason: format!(
                "the lines found cover {:.0}% of the picture, more than a drawing's: it looks \
                 like noise or a texture",
                100.0 * skeleton_px as f64 / skeleton.data.len().max(1) as f64
            ),
        });
    }
    let line_width_px = (ink_px as f64 / skeleton_px.max(1) as f64).max(1.0);
    let reach_px = (CONTINUE_REACH_WIDTHS * line_width_px).max(CONTINUE_REACH_MIN_PX);
    // A spur shorter than the line is wide is a bump of its outline; a branch shorter than
    // twice the width is a dot or a remainder of one.
    let branches = trace::trace(&skeleton, line_width_px.max(2.0), reach_px, cancel)?;
    let branch_count = branches.len();
    drop(skeleton);
    let min_length_px = (2.0 * line_width_px).max(4.0);
    let strokes = smooth::smooth(branches, min_length_px);
    cancel.check()?;
    if strokes.is_empty() {
        return Err(SketchError::NoStrokes {
            reason: format!(
                "{ink_px} ink pixels, but no line longer than {min_length_px:.0} px among them"
            ),
        });
    }
    let mut builder = Builder::new(limits);
    for stroke in strokes {
        builder.begin_stroke()?;
        for p in stroke {
            builder.push(p)?;
        }
    }
    let (sketch, report) = builder.finish(Some(image))?;
    let raster = RasterReport {
        format: kind.name(),
        image,
        polarity: ink.polarity,
        binarization: ink.binarization,
        threshold: ink.threshold,
        ink_px,
        skeleton_px,
        line_width_px,
        branches: branch_count,
    };
    Ok((sketch, report, raster))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A PNG of `plane`'s grey levels.
    fn png(plane: &Plane) -> Vec<u8> {
        let mut out = Vec::new();
        let encoder = image::codecs::png::PngEncoder::new(&mut out);
        image::ImageEncoder::write_image(
            encoder,
            &plane.data,
            plane.width as u32,
            plane.height as u32,
            image::ExtendedColorType::L8,
        )
        .unwrap();
        out
    }

    /// A square drawn in 3-px lines on white paper.
    fn square(side: usize) -> Plane {
        let (a, b) = (side / 4, 3 * side / 4);
        test_plane(side, side, |x, y| {
            let on = |v: usize| v.abs_diff(a) <= 1 || v.abs_diff(b) <= 1;
            let inside = |v: usize| (a - 1..=b + 1).contains(&v);
            if (on(x) && inside(y)) || (on(y) && inside(x)) { 0 } else { 255 }
        })
    }

    #[test]
    fn a_raised_flag_stops_vectorizing() {
        let data = png(&square(200));
        let limits = SketchLimits::default();
        let drawn = parse_raster(&data, RasterKind::Png, &limits, &CancelFlag::never());
        assert!(drawn.is_ok(), "the square is a drawing");
        let cancel = CancelFlag::new();
        cancel.cancel();
        let stopped = parse_raster(&data, RasterKind::Png, &limits, &cancel);
        assert!(matches!(stopped, Err(SketchError::Cancelled(_))), "{:?}", stopped.err());
    }

    #[test]
    fn a_picture_over_its_memory_bound_is_refused_before_decoding() {
        let limits = SketchLimits::default();
        let small = raster_work_bytes(&png(&square(200)), &limits).unwrap();
        let large = png(&square(1000));
        let bound = raster_work_bytes(&large, &limits).unwrap();
        assert!(bound > 25 * small, "the bound grows with the pixels: {small} → {bound}");
        assert!(bound >= 1_000_000, "at least the decoded picture: {bound}");
        assert_eq!(raster_work_bytes(b"<svg/>", &limits), None, "not a picture");
        // The header alone decides: the same header with its pixel data cut off is refused
        // for its size, not for the missing data.
        let header_only = &large[..64];
        let tight = SketchLimits { max_raster_work_bytes: bound - 1, ..limits };
        let refused = parse_raster(header_only, RasterKind::Png, &tight, &CancelFlag::never());
        let message = refused.err().map(|e| e.to_string()).unwrap_or_default();
        assert!(
            message.contains("1000x1000") && message.contains("max_raster_work_bytes"),
            "{message}"
        );
        let fits = SketchLimits { max_raster_work_bytes: bound, ..limits };
        assert!(parse_raster(&large, RasterKind::Png, &fits, &CancelFlag::never()).is_ok());
    }

    #[test]
    fn the_densest_lines_the_blur_keeps_are_within_the_skeleton_bound() {
        // 2-pixel lines 4 px apart: a quarter of the pixels survive thinning, within the
        // bound; 2-pixel lines 3 px apart would be over it, but the blur erases those.
        let stripes = test_plane(400, 400, |x, _| if x % 4 < 2 { 0 } else { 255 });
        let limits = SketchLimits { max_length_diag: 1e6, ..SketchLimits::default() };
        let (_, _, report) =
            parse_raster(&png(&stripes), RasterKind::Png, &limits, &CancelFlag::never()).unwrap();
        let fraction = report.skeleton_px as f64 / (400.0 * 400.0);
        assert!(fraction > 0.2 && fraction <= MAX_SKELETON_FRACTION, "{fraction}");
    }
}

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

/// Vectorizes the PNG or JPEG in `data` into a sketch in its pixels.
pub(super) fn parse_raster(
    data: &[u8],
    kind: RasterKind,
    limits: &SketchLimits,
) -> Result<(Sketch, SketchReport, RasterReport), SketchError> {
    let grey = decode::decode_grey(data, kind, limits)?;
    let image = ImageSize { width: grey.width as u32, height: grey.height as u32 };
    let ink = binarize::binarize(&grey).map_err(|e| SketchError::NoStrokes { reason: e.0 })?;
    drop(grey);
    let ink_px = ink.mask.data.iter().filter(|&&v| v != 0).count();
    let mut skeleton = ink.mask;
    thin::thin(&mut skeleton);
    let skeleton_px = skeleton.data.iter().filter(|&&v| v != 0).count();
    if skeleton_px > limits.max_points {
        return Err(SketchError::TooManyPoints { limit: limits.max_points });
    }
    let line_width_px = (ink_px as f64 / skeleton_px.max(1) as f64).max(1.0);
    let reach_px = (CONTINUE_REACH_WIDTHS * line_width_px).max(CONTINUE_REACH_MIN_PX);
    // A spur shorter than the line is wide is a bump of its outline; a branch shorter than
    // twice the width is a dot or a remainder of one.
    let branches = trace::trace(&skeleton, line_width_px.max(2.0), reach_px);
    let branch_count = branches.len();
    drop(skeleton);
    let min_length_px = (2.0 * line_width_px).max(4.0);
    let strokes = smooth::smooth(branches, min_length_px);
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

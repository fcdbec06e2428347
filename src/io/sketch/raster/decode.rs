//! Stage 1: the file to grey levels. The format is sniffed from the first bytes (never from a
//! name), the dimensions are read from the header and checked against [`SketchLimits`]
//! before any pixel is decoded (a 100-byte PNG can declare 100000×100000 pixels), and the
//! decoder runs under `image`'s own allocation limit as a second fence.

use std::io::Cursor;

use image::{DynamicImage, ImageDecoder, ImageFormat, ImageReader, Limits};

use super::Plane;
use crate::io::sketch::{SketchError, SketchLimits};

/// The raster formats accepted as sketches.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum RasterKind {
    /// PNG (any bit depth and colour type; alpha is composited on white).
    Png,
    /// JPEG (baseline or progressive, grey or colour).
    Jpeg,
}

impl RasterKind {
    /// The format's name in messages.
    pub(crate) fn name(self) -> &'static str {
        match self {
            RasterKind::Png => "PNG",
            RasterKind::Jpeg => "JPEG",
        }
    }

    fn image_format(self) -> ImageFormat {
        match self {
            RasterKind::Png => ImageFormat::Png,
            RasterKind::Jpeg => ImageFormat::Jpeg,
        }
    }
}

/// PNG's eight-byte signature.
const PNG_MAGIC: &[u8] = b"\x89PNG\r\n\x1a\n";
/// JPEG's start-of-image marker followed by the first marker's `FF`.
const JPEG_MAGIC: &[u8] = &[0xFF, 0xD8, 0xFF];

/// The raster format `data` starts with, if any.
pub(crate) fn sniff(data: &[u8]) -> Option<RasterKind> {
    if data.starts_with(PNG_MAGIC) {
        Some(RasterKind::Png)
    } else if data.starts_with(JPEG_MAGIC) {
        Some(RasterKind::Jpeg)
    } else {
        None
    }
}

/// Decodes `data` (of format `kind`) to one grey level per pixel, 0 black to 255 white,
/// alpha composited on white paper (a transparent background is paper, not ink).
pub(super) fn decode_grey(
    data: &[u8],
    kind: RasterKind,
    limits: &SketchLimits,
) -> Result<Plane, SketchError> {
    let format = kind.name();
    if kind == RasterKind::Jpeg && !jpeg_has_end(data) {
        // The decoder would fill the missing rows with grey and call it a picture.
        return Err(SketchError::RasterDecode {
            format,
            reason: "the file is truncated: no end-of-image marker after its last scan".into(),
        });
    }
    let decode_err = |e: image::ImageError| match e {
        image::ImageError::Limits(limit) => SketchError::RasterTooLarge {
            format,
            reason: format!("decoding needs more memory than allowed ({limit})"),
        },
        other => SketchError::RasterDecode { format, reason: other.to_string() },
    };
    let decoder = header_decoder(data, kind, limits).map_err(decode_err)?;
    let (width, height) = decoder.dimensions();
    check_dimensions(kind, width, height, decoder.total_bytes(), limits)?;
    let image = DynamicImage::from_decoder(decoder).map_err(decode_err)?;
    Ok(to_grey(image))
}

/// The decoder of `data` with its header read (nothing decoded yet), under the decoder's
/// own fence, memory (the sides are checked by [`check_dimensions`], naming the size).
fn header_decoder<'a>(
    data: &'a [u8],
    kind: RasterKind,
    limits: &SketchLimits,
) -> image::ImageResult<impl ImageDecoder + 'a> {
    let mut reader = ImageReader::with_format(Cursor::new(data), kind.image_format());
    let mut decoder_limits = Limits::default();
    decoder_limits.max_alloc = Some(limits.max_raster_decoded_bytes);
    reader.limits(decoder_limits);
    reader.into_decoder()
}

/// What a picture's header declares: its pixels and the bytes its decoding takes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Header {
    pub(super) width: u32,
    pub(super) height: u32,
    /// The decoded pixels at their own depth and colour type, bytes.
    pub(super) decoded_bytes: u64,
    /// Whether the decoded pixels are already one grey byte each (no conversion copy).
    pub(super) grey8: bool,
}

/// The header of `data`, read without decoding a pixel; `None` when it cannot be read (the
/// decoding then fails as fast).
pub(super) fn header(data: &[u8], kind: RasterKind, limits: &SketchLimits) -> Option<Header> {
    let decoder = header_decoder(data, kind, limits).ok()?;
    let (width, height) = decoder.dimensions();
    let grey8 = decoder.color_type() == image::ColorType::L8;
    Some(Header { width, height, decoded_bytes: decoder.total_bytes(), grey8 })
}

/// Whether a JPEG's end-of-image marker (`FF D9`) follows its last start of scan (`FF DA`):
/// entropy-coded data never holds `FF D9` (a data `FF` is followed by `00` or a restart
/// marker), so a file cut short in a scan has none.
fn jpeg_has_end(data: &[u8]) -> bool {
    let last_scan = data.windows(2).rposition(|w| w == [0xFF, 0xDA]);
    last_scan.is_some_and(|at| data[at..].windows(2).any(|w| w == [0xFF, 0xD9]))
}

/// Rejects an image with no pixels, a side over [`SketchLimits::max_raster_side_px`], more
/// pixels than [`SketchLimits::max_raster_pixels`] or a decoded size over
/// [`SketchLimits::max_raster_decoded_bytes`], naming its size.
fn check_dimensions(
    kind: RasterKind,
    width: u32,
    height: u32,
    decoded_bytes: u64,
    limits: &SketchLimits,
) -> Result<(), SketchError> {
    let format = kind.name();
    if width == 0 || height == 0 {
        return Err(SketchError::RasterDecode {
            format,
            reason: format!("the image is {width}x{height} px: it has no pixels"),
        });
    }
    let pixels = width as u64 * height as u64;
    let reason = if width.max(height) > limits.max_raster_side_px {
        format!("a side is longer than {} px (max_raster_side_px)", limits.max_raster_side_px)
    } else if pixels > limits.max_raster_pixels {
        format!("more than {} pixels (max_raster_pixels)", limits.max_raster_pixels)
    } else if pixels > u32::MAX as u64 {
        // The stages index pixels as u32 (whatever the limits say).
        format!("more than {} pixels", u32::MAX)
    } else if decoded_bytes > limits.max_raster_decoded_bytes {
        format!(
            "{decoded_bytes} bytes decoded, more than {} (max_raster_decoded_bytes)",
            limits.max_raster_decoded_bytes
        )
    } else {
        return Ok(());
    };
    Err(SketchError::RasterTooLarge { format, reason: format!("{width}x{height} px: {reason}") })
}

/// Grey levels of any decoded image: colour by luma, alpha composited on white.
fn to_grey(image: DynamicImage) -> Plane {
    let (width, height) = (image.width() as usize, image.height() as usize);
    let data = if image.color().has_alpha() {
        let grey_alpha = image.to_luma_alpha8();
        drop(image);
        grey_alpha
            .pixels()
            .map(|p| {
                let [g, a] = p.0;
                // g·a + 255·(1 − a), in integers rounded to nearest.
                ((g as u32 * a as u32 + 255 * (255 - a as u32) + 127) / 255) as u8
            })
            .collect()
    } else {
        image.into_luma8().into_raw()
    };
    Plane { width, height, data }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sniffs_png_and_jpeg_by_their_magic_bytes() {
        assert_eq!(sniff(b"\x89PNG\r\n\x1a\n\0\0"), Some(RasterKind::Png));
        assert_eq!(sniff(&[0xFF, 0xD8, 0xFF, 0xE0]), Some(RasterKind::Jpeg));
        assert_eq!(sniff(b"<svg"), None);
        assert_eq!(sniff(b"\x89PN"), None);
        assert_eq!(sniff(&[0xFF, 0xD8]), None);
    }

    #[test]
    fn transparent_pixels_are_white_paper() {
        let mut image = image::RgbaImage::new(2, 1);
        image.put_pixel(0, 0, image::Rgba([0, 0, 0, 0]));
        image.put_pixel(1, 0, image::Rgba([0, 0, 0, 255]));
        let grey = to_grey(DynamicImage::ImageRgba8(image));
        assert_eq!(grey.data, vec![255, 0]);
    }

    #[test]
    fn a_declared_size_over_the_limits_is_refused_before_decoding() {
        let limits = SketchLimits::default();
        let e = check_dimensions(RasterKind::Png, 100_000, 100_000, 1 << 34, &limits).unwrap_err();
        assert!(matches!(e, SketchError::RasterTooLarge { .. }), "{e}");
        assert!(e.to_string().contains("100000x100000"), "{e}");
        let e = check_dimensions(RasterKind::Png, 8000, 8000, 64_000_000, &limits).unwrap_err();
        assert!(e.to_string().contains("max_raster_pixels"), "{e}");
        assert!(check_dimensions(RasterKind::Png, 0, 10, 0, &limits).is_err());
        assert!(check_dimensions(RasterKind::Png, 1024, 1024, 1 << 20, &limits).is_ok());
    }
}

//! SVG documents as pictures: rasterized by resvg on white and encoded as PNG. The one way
//! the crate makes a picture of a drawing — a sketch's grey picture (`synth --out x.png`, the
//! raster tests and reports) and the service's PNG renders.

use image::{ImageBuffer, Pixel, RgbImage};
use resvg::tiny_skia::{Color, Pixmap, Transform};

/// Why an SVG document could not be made a picture.
#[derive(Debug, thiserror::Error)]
pub enum PictureError {
    /// The document does not parse (a program error: the crate writes the documents).
    #[error("the SVG document does not parse: {0}")]
    Svg(String),
    /// The picture would have more pixels than allowed (or none).
    #[error("a picture of {width}×{height} pixels: more than the limit of {max} pixels (or none)")]
    Size {
        /// Its width, pixels.
        width: u64,
        /// Its height, pixels.
        height: u64,
        /// The most pixels allowed.
        max: u64,
    },
    /// PNG encoding failed.
    #[error("PNG encoding: {0}")]
    Png(String),
}

/// `svg` drawn on white, its size (the document's `width` and `height`) times `scale`, at
/// most `max_pixels` pixels — counted before anything is allocated.
pub fn rasterize_svg(svg: &str, scale: f32, max_pixels: u64) -> Result<RgbImage, PictureError> {
    let tree = usvg::Tree::from_str(svg, &usvg::Options::default())
        .map_err(|e| PictureError::Svg(e.to_string()))?;
    let size = tree.size();
    // Whole pixels, as `usvg::Size::to_int_size` rounds them.
    let (width, height) =
        ((size.width() * scale).round().max(1.0), (size.height() * scale).round().max(1.0));
    let too_large =
        PictureError::Size { width: width as u64, height: height as u64, max: max_pixels };
    if !(scale > 0.0 && width.is_finite() && height.is_finite())
        || (width as f64) * (height as f64) > max_pixels as f64
    {
        return Err(too_large);
    }
    let mut pixmap = Pixmap::new(width as u32, height as u32).ok_or(too_large)?;
    pixmap.fill(Color::WHITE);
    // The canvas is rounded to whole pixels; the drawing keeps its exact scale.
    resvg::render(&tree, Transform::from_scale(scale, scale), &mut pixmap.as_mut());
    // On an opaque background every pixel is opaque: premultiplied is plain colour.
    let rgb = pixmap.pixels().iter().flat_map(|p| [p.red(), p.green(), p.blue()]).collect();
    RgbImage::from_raw(width as u32, height as u32, rgb)
        .ok_or_else(|| PictureError::Png("the pixmap's size".into()))
}

/// A picture (RGB or grey) as PNG bytes.
pub fn png_bytes<P>(picture: &ImageBuffer<P, Vec<u8>>) -> Result<Vec<u8>, PictureError>
where
    P: Pixel<Subpixel = u8> + image::PixelWithColorType,
{
    let mut png = Vec::new();
    picture
        .write_to(&mut std::io::Cursor::new(&mut png), image::ImageFormat::Png)
        .map_err(|e| PictureError::Png(e.to_string()))?;
    Ok(png)
}

/// [`rasterize_svg`] encoded as PNG.
pub fn svg_to_png(svg: &str, scale: f32, max_pixels: u64) -> Result<Vec<u8>, PictureError> {
    png_bytes(&rasterize_svg(svg, scale, max_pixels)?)
}

/// Several SVG documents of one size as an animated PNG (APNG: every browser plays it in an
/// `<img>`, and a viewer without APNG shows the first frame), each [`rasterize_svg`]'d in
/// turn — one frame in memory at a time — and shown `frame_ms` milliseconds, looping.
/// `max_pixels` bounds every frame's pixels together.
pub fn svgs_to_apng(
    svgs: &[String],
    scale: f32,
    max_pixels: u64,
    frame_ms: u16,
) -> Result<Vec<u8>, PictureError> {
    let png_error = |e: png::EncodingError| PictureError::Png(e.to_string());
    let frames = u32::try_from(svgs.len()).map_err(|_| PictureError::Png("frame count".into()))?;
    let Some(first) = svgs.first() else {
        return Err(PictureError::Png("an animation of no frames".into()));
    };
    // The first frame's size is every frame's (one camera's image); its pixels times the
    // frame count are checked against the bound before the rest are drawn.
    let first = rasterize_svg(first, scale, max_pixels)?;
    let (width, height) = first.dimensions();
    let total = u64::from(width) * u64::from(height) * u64::from(frames);
    if total > max_pixels {
        return Err(PictureError::Size {
            width: u64::from(width),
            height: u64::from(height) * u64::from(frames),
            max: max_pixels,
        });
    }
    let mut png = Vec::new();
    let mut encoder = png::Encoder::new(&mut png, width, height);
    encoder.set_color(png::ColorType::Rgb);
    encoder.set_depth(png::BitDepth::Eight);
    encoder.set_animated(frames, 0).map_err(png_error)?;
    encoder.set_frame_delay(frame_ms, 1000).map_err(png_error)?;
    let mut writer = encoder.write_header().map_err(png_error)?;
    writer.write_image_data(first.as_raw()).map_err(png_error)?;
    for svg in &svgs[1..] {
        let frame = rasterize_svg(svg, scale, max_pixels)?;
        if frame.dimensions() != (width, height) {
            return Err(PictureError::Png("frames of different sizes".into()));
        }
        writer.write_image_data(frame.as_raw()).map_err(png_error)?;
    }
    writer.finish().map_err(png_error)?;
    Ok(png)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn square(x: u32) -> String {
        format!(
            "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"40\" height=\"30\">\
             <rect x=\"{x}\" y=\"5\" width=\"10\" height=\"10\" fill=\"black\"/></svg>"
        )
    }

    #[test]
    fn an_animation_has_every_frame_in_order() {
        let svgs: Vec<String> = [0, 10, 20].map(square).into();
        let apng = svgs_to_apng(&svgs, 1.0, 1 << 20, 80).unwrap();
        let decoder = png::Decoder::new(std::io::Cursor::new(apng));
        let mut reader = decoder.read_info().unwrap();
        let control = reader.info().animation_control().unwrap();
        assert_eq!((control.num_frames, control.num_plays), (3, 0));
        let mut pixels = vec![0; reader.output_buffer_size().unwrap()];
        for x in [0, 10, 20] {
            let frame = reader.next_frame(&mut pixels).unwrap();
            assert_eq!((frame.width, frame.height), (40, 30));
            let delay = reader.info().frame_control().map(|f| (f.delay_num, f.delay_den));
            assert_eq!(delay, Some((80, 1000)));
            // The square is black where this frame drew it, white in the others' places.
            let at = |px: u32| pixels[((10 * 40 + px) * 3) as usize];
            assert_eq!(at(x + 5), 0, "frame {x}");
            for other in [0, 10, 20].iter().filter(|&&o| o != x) {
                assert_eq!(at(other + 5), 255, "frame {x} at {other}");
            }
        }
    }

    #[test]
    fn the_frames_together_are_bounded() {
        let svgs: Vec<String> = [0, 10, 20].map(square).into();
        let e = svgs_to_apng(&svgs, 1.0, 3000, 80).unwrap_err();
        assert!(matches!(e, PictureError::Size { max: 3000, .. }), "{e}");
        assert!(svgs_to_apng(&svgs, 1.0, 3600, 80).is_ok(), "40×30×3 pixels fit in 3600");
    }
}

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

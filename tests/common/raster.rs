//! Pictures of sketches as a scanner or a camera would deliver them, for the raster tests and
//! `examples/raster_report.rs`: the sketch's SVG drawing rendered (resvg, antialiased) at a
//! line width, then degraded — pencil texture, shaded paper, light on dark, blur, sensor
//! noise, a JPEG round trip — each seeded.
#![allow(dead_code)]

use human_perspective::io::sketch::Sketch;
use image::GrayImage;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// How a picture of a sketch is made.
#[derive(Debug, Clone, Copy)]
pub struct Degradation {
    /// The drawn lines' width, pixels.
    pub width_px: f64,
    /// Gaussian blur after drawing (focus, scanner optics), pixels; 0 for none.
    pub blur_sigma_px: f32,
    /// Additive Gaussian noise, grey levels (σ).
    pub noise_sigma: f64,
    /// JPEG quality of the round trip; `None` keeps the picture lossless (PNG).
    pub jpeg_quality: Option<u8>,
    /// Light lines on a dark ground.
    pub light_on_dark: bool,
    /// Pencil: the ink's strength varies along the lines, with gaps, and grain.
    pub pencil: bool,
    /// Paper shading: a smooth gradient and vignette darkening the paper by up to 45%.
    pub shading: bool,
}

impl Degradation {
    /// The report's standard: `width_px` lines, σ = 0.8 px blur, σ = 6 grey-level noise, JPEG
    /// quality 60.
    pub fn standard(width_px: f64) -> Self {
        Degradation {
            width_px,
            blur_sigma_px: 0.8,
            noise_sigma: 6.0,
            jpeg_quality: Some(60),
            light_on_dark: false,
            pencil: false,
            shading: false,
        }
    }
}

/// Smooth value noise in [0, 1] on a grid of `cell_px` cells (bilinear between random
/// values at the grid's corners).
fn value_noise(width: usize, height: usize, cell_px: f64, rng: &mut ChaCha8Rng) -> Vec<f64> {
    let (cols, rows) =
        ((width as f64 / cell_px) as usize + 2, (height as f64 / cell_px) as usize + 2);
    let grid: Vec<f64> = (0..cols * rows).map(|_| rng.random::<f64>()).collect();
    let mut out = Vec::with_capacity(width * height);
    for y in 0..height {
        let (gy, fy) = ((y as f64 / cell_px) as usize, (y as f64 / cell_px).fract());
        for x in 0..width {
            let (gx, fx) = ((x as f64 / cell_px) as usize, (x as f64 / cell_px).fract());
            let at = |i: usize, j: usize| grid[j * cols + i];
            let top = at(gx, gy) * (1.0 - fx) + at(gx + 1, gy) * fx;
            let bottom = at(gx, gy + 1) * (1.0 - fx) + at(gx + 1, gy + 1) * fx;
            out.push(top * (1.0 - fy) + bottom * fy);
        }
    }
    out
}

/// A standard normal sample (Box–Muller).
fn normal(rng: &mut ChaCha8Rng) -> f64 {
    let u: f64 = rng.random::<f64>().max(1e-12);
    let v: f64 = rng.random::<f64>();
    (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
}

/// The degraded picture of `sketch` (which must have an image size), grey levels.
pub fn degraded_picture(sketch: &Sketch, d: &Degradation, seed: u64) -> GrayImage {
    let drawn = sketch.to_grey_image(d.width_px).expect("the sketch renders");
    let (w, h) = (drawn.width() as usize, drawn.height() as usize);
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    // Ink coverage 0..1 from the antialiased drawing.
    let mut ink: Vec<f64> = drawn.pixels().map(|p| 1.0 - p.0[0] as f64 / 255.0).collect();
    if d.pencil {
        // Strength along the lines: value noise of ~6 px cells, dropping to near nothing in
        // its low fifth (gaps), and a per-pixel grain.
        let strength = value_noise(w, h, 6.0, &mut rng);
        for (v, s) in ink.iter_mut().zip(strength) {
            let along = if s < 0.2 { 0.1 } else { 0.35 + 0.65 * s };
            *v *= along * (0.6 + 0.4 * rng.random::<f64>());
        }
    }
    let mut grey: Vec<f64> = (0..w * h)
        .map(|i| {
            let (x, y) = ((i % w) as f64 / w as f64, (i / w) as f64 / h as f64);
            let paper = if d.shading {
                let gradient = 1.0 - 0.3 * (0.7 * x + 0.3 * y);
                let vignette = 1.0 - 0.15 * ((x - 0.5).powi(2) + (y - 0.5).powi(2)) * 4.0;
                245.0 * gradient * vignette
            } else {
                245.0
            };
            if d.light_on_dark { 25.0 + 210.0 * ink[i] } else { paper * (1.0 - 0.9 * ink[i]) }
        })
        .collect();
    if d.blur_sigma_px > 0.0 {
        let picture = to_image(w, h, &grey);
        let blurred = image::imageops::blur(&picture, d.blur_sigma_px);
        grey = blurred.pixels().map(|p| p.0[0] as f64).collect();
    }
    if d.noise_sigma > 0.0 {
        for g in &mut grey {
            *g += d.noise_sigma * normal(&mut rng);
        }
    }
    to_image(w, h, &grey)
}

fn to_image(w: usize, h: usize, grey: &[f64]) -> GrayImage {
    let data = grey.iter().map(|g| g.round().clamp(0.0, 255.0) as u8).collect();
    GrayImage::from_raw(w as u32, h as u32, data).expect("w·h grey levels")
}

/// The picture's file: JPEG at `d.jpeg_quality`, else PNG.
pub fn encode(picture: &GrayImage, d: &Degradation) -> Vec<u8> {
    let mut bytes = Vec::new();
    match d.jpeg_quality {
        Some(quality) => {
            image::codecs::jpeg::JpegEncoder::new_with_quality(&mut bytes, quality)
                .encode_image(picture)
                .expect("JPEG encodes");
        }
        None => {
            picture
                .write_to(&mut std::io::Cursor::new(&mut bytes), image::ImageFormat::Png)
                .expect("PNG encodes");
        }
    }
    bytes
}

/// [`degraded_picture`] then [`encode`]: the file a user would upload.
pub fn degraded_file(sketch: &Sketch, d: &Degradation, seed: u64) -> Vec<u8> {
    encode(&degraded_picture(sketch, d, seed), d)
}

/// A PNG of `width × height` grey pixels all `level`.
pub fn flat_png(width: u32, height: u32, level: u8) -> Vec<u8> {
    let picture = GrayImage::from_pixel(width, height, image::Luma([level]));
    encode(&picture, &Degradation { jpeg_quality: None, ..Degradation::standard(1.0) })
}

/// A decompression bomb: a valid 1×1 PNG whose header (CRC fixed) declares
/// `width × height` pixels.
pub fn png_declaring(width: u32, height: u32) -> Vec<u8> {
    let mut png = flat_png(1, 1, 255);
    // Signature (8), IHDR length (4), "IHDR" (4), width (4), height (4), …, CRC at 29.
    png[16..20].copy_from_slice(&width.to_be_bytes());
    png[20..24].copy_from_slice(&height.to_be_bytes());
    let mut crc = flate2::Crc::new();
    crc.update(&png[12..29]);
    png[29..33].copy_from_slice(&crc.sum().to_be_bytes());
    png
}

/// `jpeg`'s headers (everything up to its first start-of-scan marker) followed by
/// `garbage_bytes` seeded random bytes and, if `end`, the end-of-image marker.
pub fn jpeg_with_garbage_scan(jpeg: &[u8], garbage_bytes: usize, seed: u64, end: bool) -> Vec<u8> {
    let sos = jpeg.windows(2).position(|w| w == [0xFF, 0xDA]).expect("a JPEG has a scan");
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut out = jpeg[..sos].to_vec();
    out.extend((0..garbage_bytes).map(|_| rng.random::<u8>()));
    if end {
        out.extend_from_slice(&[0xFF, 0xD9]);
    }
    out
}

/// An adversarial picture for the raster budget (`examples/raster_budget.rs` lists the
/// cases) at `width × height`, as PNG (1-bit for the two-level cases): `noise1` is 1-bit
/// random noise, half of it ink.
pub fn adversarial_png(case: &str, width: u32, height: u32) -> Result<Vec<u8>, String> {
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let ink = |x: u32, y: u32, rng: &mut ChaCha8Rng| -> bool {
        match case {
            "noise1" => rng.random::<bool>(),
            "noise30" => rng.random::<f64>() < 0.3,
            "grid" => x.is_multiple_of(3) || y.is_multiple_of(3),
            "checker" => (x + y).is_multiple_of(2),
            "lines" => x % 4 < 2,
            "lines3" => x.is_multiple_of(3),
            "dots" => x % 4 < 2 && y % 4 < 2,
            _ => false,
        }
    };
    let mut png = Vec::new();
    let encoder = image::codecs::png::PngEncoder::new_with_quality(
        &mut png,
        image::codecs::png::CompressionType::Best,
        image::codecs::png::FilterType::Adaptive,
    );
    let eight_bit = |raw: &[u8], colour| {
        image::ImageEncoder::write_image(encoder, raw, width, height, colour)
            .map_err(|e| e.to_string())
    };
    if case == "noise8" {
        let img = GrayImage::from_fn(width, height, |_, _| image::Luma([rng.random::<u8>()]));
        eight_bit(img.as_raw(), image::ExtendedColorType::L8)?;
        return Ok(png);
    }
    if case == "noise-rgba" {
        let img = image::RgbaImage::from_fn(width, height, |_, _| {
            let v = rng.random::<u8>();
            image::Rgba([v, v, v, 255 - (rng.random::<u8>() >> 2)])
        });
        eight_bit(img.as_raw(), image::ExtendedColorType::Rgba8)?;
        return Ok(png);
    }
    if !["noise1", "noise30", "grid", "checker", "lines", "lines3", "dots"].contains(&case) {
        return Err(format!("unknown case {case}"));
    }
    // 1-bit rows, most significant bit first; 0 is black (ink).
    let row_bytes = width.div_ceil(8) as usize;
    let mut bits = vec![0xffu8; row_bytes * height as usize];
    for y in 0..height {
        for x in 0..width {
            if ink(x, y, &mut rng) {
                bits[y as usize * row_bytes + (x / 8) as usize] &= !(0x80 >> (x % 8));
            }
        }
    }
    let mut raw = png::Encoder::new(&mut png, width, height);
    raw.set_color(png::ColorType::Grayscale);
    raw.set_depth(png::BitDepth::One);
    raw.set_compression(png::Compression::High);
    let mut writer = raw.write_header().map_err(|e| e.to_string())?;
    writer.write_image_data(&bits).map_err(|e| e.to_string())?;
    writer.finish().map_err(|e| e.to_string())?;
    Ok(png)
}

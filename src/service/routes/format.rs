//! What a drawing is written as: the render routes' `format` (svg, json, png) and `scale`
//! parameters, and the PNG picture made of a drawing's SVG. The contours route shares it.

use utoipa::ToSchema;

use crate::api::{self, RenderFormat};
use crate::io::picture::svgs_to_apng;
use crate::service::error::ServiceError;

/// What a render is written as.
#[derive(Debug, Clone, Copy, PartialEq, ToSchema)]
#[schema(rename_all = "lowercase")]
pub enum Format {
    /// A drawing.
    Svg,
    /// The SPEC §4 curves with `analytic_points`.
    Json,
    /// The drawing as a picture (`scale` times the camera's image), on white.
    Png,
}

/// Where a render puts the drawn mesh (`placement`), for the OpenAPI document only:
/// `api::Placement::parse` reads the parameter.
#[allow(dead_code)]
#[derive(Clone, Copy, ToSchema)]
#[schema(rename_all = "lowercase")]
pub enum PlacementName {
    /// Where the training mesh was (normalized frame onto the training mesh's).
    Training,
    /// The file's own coordinates.
    File,
}

/// What a turntable is written as: JSON of its views' SVGs, or an animated PNG of them.
// For the OpenAPI document only: the turntable's request reads the parameter.
#[allow(dead_code)]
#[derive(Clone, Copy, ToSchema)]
#[schema(rename_all = "lowercase")]
pub enum TurntableFormat {
    /// `{"views": [{"azimuth_deg", "elevation_deg", "svg"}]}`.
    Json,
    /// An animated PNG.
    Png,
}

impl Format {
    /// The `format` parameter (default svg).
    pub(super) fn parse(text: Option<&str>) -> Result<Self, ServiceError> {
        match text.unwrap_or("svg") {
            "svg" => Ok(Format::Svg),
            "json" => Ok(Format::Json),
            "png" => Ok(Format::Png),
            other => {
                Err(ServiceError::BadRequest(format!("format `{other}`: must be svg, json or png")))
            }
        }
    }

    /// What the library draws: a picture is made of the SVG.
    pub(super) fn drawing(self) -> RenderFormat {
        match self {
            Format::Svg | Format::Png => RenderFormat::Svg,
            Format::Json => RenderFormat::Json,
        }
    }

    pub(super) fn content_type(self) -> &'static str {
        match self {
            Format::Svg => "image/svg+xml",
            Format::Json => "application/json",
            Format::Png => "image/png",
        }
    }
}

/// The `scale` parameter (default 1) of a render in `format`: only a picture has a pixel
/// size to scale, so with another format it is refused rather than silently ignored.
pub(super) fn parse_scale(format: Format, scale: Option<f64>) -> Result<f32, ServiceError> {
    if let (Some(s), Format::Svg | Format::Json) = (scale, format) {
        return Err(ServiceError::BadRequest(format!(
            "scale {s}: goes with format=png (an SVG is drawn at any size by its viewer, from \
             its viewBox; JSON has no pixels)"
        )));
    }
    Ok(api::check_png_scale("scale", scale.unwrap_or(1.0))?)
}

/// A drawing's SVG as a PNG picture, `scale` times its size (the CLI's `render --format png`).
pub(super) fn picture(svg: &str, scale: f32) -> Result<Vec<u8>, ServiceError> {
    Ok(api::render_png(svg, scale, "scale")?)
}

/// The most pixels of an animated turntable, all frames together (2^26: 85 frames of
/// 1024×768 at scale 1, 341 at 0.5); its PNG is a few kilobytes a frame.
const MAX_ANIMATION_PIXELS: u64 = 1 << 26;

/// A turntable's views (SVG) as an animated PNG, `scale` times their size, each shown
/// `frame_ms` milliseconds ([`check_animation_size`] bounded it before they were drawn).
pub(super) fn animation(
    svgs: &[String],
    scale: f32,
    frame_ms: u16,
) -> Result<Vec<u8>, ServiceError> {
    svgs_to_apng(svgs, scale, MAX_ANIMATION_PIXELS, frame_ms)
        .map_err(|e| ServiceError::Internal(format!("turntable animation: {e}")))
}

/// An animated turntable's pixels against [`MAX_ANIMATION_PIXELS`], from the camera's image,
/// before any view is drawn: 400 naming the parameters to change.
pub(super) fn check_animation_size(
    image: crate::io::camera::ImageSize,
    scale: f32,
    frames: usize,
) -> Result<(), ServiceError> {
    // Whole pixels, as the rasterizer rounds them.
    let side = |px: u32| (px as f32 * scale).round().max(1.0) as u64;
    let (width, height) = (side(image.width), side(image.height));
    let pixels = width * height * frames as u64;
    if pixels > MAX_ANIMATION_PIXELS {
        return Err(ServiceError::BadRequest(format!(
            "{frames} frames of {width}×{height} pixels (scale {scale}) are {pixels} pixels, more \
             than an animated turntable's {MAX_ANIMATION_PIXELS}: draw fewer views (a larger \
             azimuth_step_deg) or smaller ones (a smaller scale)"
        )));
    }
    Ok(())
}

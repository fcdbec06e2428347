//! The image size a root `<svg>` declares, and the map from usvg's coordinates to image
//! pixels (SPEC §5's sizing rules).

use std::fmt;
use std::str::FromStr;

use glam::{DAffine2, DVec2};
use usvg::roxmltree;

use super::{element_error, shorten};
use crate::io::camera::{ImageSize, MAX_IMAGE_SIDE_PX};
use crate::io::sketch::SketchError;

/// What the root `<svg>` says about the image size, as written.
pub(super) enum Canvas {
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
    pub(super) fn of_root(root: roxmltree::Node) -> Result<Self, SketchError> {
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
    pub(super) fn placement(
        &self,
        size: usvg::Size,
    ) -> Result<(Option<ImageSize>, DAffine2), SketchError> {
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

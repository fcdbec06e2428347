//! The pipeline of one view, in order: segments, chains, projection within the sample
//! budget, visibility, cleanup.

use super::chain::{chain_segments, split_outside_depth_range};
use super::cleanup::clean_curves;
use super::segments::emit_segments;
use super::types::{ContourError, ContourParams, Contours};
use super::view::ViewContext;
use crate::cancel::CancelFlag;
use crate::geometry::resample::sample_count;
use crate::geometry::surface::Surface;
use crate::io::camera::Camera;

/// [`extract_contours`] with the default [`ContourParams`] and no cancellation: the drawing the
/// CLI, the examples and the benches make of one view.
pub fn extract_default_contours(
    surface: &Surface,
    camera: &Camera,
) -> Result<Contours, ContourError> {
    extract_contours(surface, camera, &ContourParams::default(), &CancelFlag::never())
}

/// Extracts the visible contours of `surface` seen by `camera`.
///
/// The work is bounded before it is done: the chains are projected, their samples counted
/// ([`ContourError::TooManySamples`] over [`ContourParams::max_samples`]), and only then
/// sampled and ray cast. `cancel` is checked per chain and every few hundred samples.
pub fn extract_contours(
    surface: &Surface,
    camera: &Camera,
    params: &ContourParams,
    cancel: &CancelFlag,
) -> Result<Contours, ContourError> {
    let eye = camera.eye();
    let spacing_px = params.sample_spacing_norm * camera.diag_px();
    let segments = emit_segments(surface, eye);
    cancel.check()?;
    let chains = chain_segments(&segments, camera, params.corner_angle_deg.to_radians());
    cancel.check()?;
    let clip = camera.matrix();
    let view = ViewContext { surface, camera, clip, eye, params, spacing_px, cancel };
    let mut projected = Vec::new();
    let mut estimated = 0u64;
    for chain in chains {
        for piece in split_outside_depth_range(chain, clip) {
            let proj = view.project(piece);
            let total = proj.arc.total();
            if total < params.min_curve_intervals * spacing_px {
                continue; // never sampled
            }
            estimated = estimated.saturating_add(sample_count(total, spacing_px));
            if estimated > params.max_samples as u64 {
                return Err(ContourError::TooManySamples { estimated, budget: params.max_samples });
            }
            projected.push(proj);
        }
        cancel.check()?;
    }
    let mut visible = Vec::new();
    for proj in &projected {
        view.visible_curves(proj, &mut visible)?;
    }
    let curves = clean_curves(visible, params, spacing_px, |curve| view.on_outline(curve));
    Ok(Contours { image: camera.image, spacing_px, curves })
}

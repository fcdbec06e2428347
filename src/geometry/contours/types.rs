//! The types every stage of the analytic drawing shares: its parameters, its error, and the
//! curves it yields.

use glam::{DMat4, DVec2, DVec3};
use serde::{Deserialize, Serialize};

use crate::cancel::Cancelled;
use crate::geometry::resample::ArcLength;
use crate::io::camera::ImageSize;

/// Most contour samples one view may take (every chain's first, uniform sampling together,
/// hidden parts included), so that no camera can make a render unbounded: a typical view of
/// a real mesh takes a few thousand; a field of view of 0.01° on Spot would take 3.3 M.
pub const MAX_CONTOUR_SAMPLES: usize = 500_000;

/// Why the contours of a view could not be extracted.
#[derive(Debug, thiserror::Error)]
pub enum ContourError {
    /// The view's chains (visible or not) are longer, in samples, than the budget: the camera
    /// is zoomed in far (a tiny `projection.fov_y_deg` or `projection.half_height`), the object
    /// passes right in front of the eye, or the mesh has tens of thousands of feature lines.
    #[error(
        "the view needs about {estimated} contour samples, more than the budget of {budget} \
         (max_samples): the camera is zoomed in far (widen projection.fov_y_deg or \
         projection.half_height, or move it back), the object passes right in front of the \
         eye, or the mesh has that many feature lines"
    )]
    TooManySamples {
        /// Samples the view's chains would take (saturating; `u64::MAX` for an unbounded one).
        estimated: u64,
        /// The budget, [`ContourParams::max_samples`].
        budget: usize,
    },
    /// The extraction's [`CancelFlag`](crate::cancel::CancelFlag) was raised.
    #[error("the work was cancelled")]
    Cancelled(#[from] Cancelled),
}

/// Parameters of contour extraction and resampling.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ContourParams {
    /// Sample spacing `l` as a fraction of the image diagonal (SPEC §4: 0.003).
    pub sample_spacing_norm: f64,
    /// Curves shorter than this many sample intervals are dropped.
    pub min_curve_intervals: f64,
    /// Feature-edge chains are split where they turn by more than this, in 3D or in the image.
    pub corner_angle_deg: f64,
    /// Hits within this many face sizes in front of an interpolated-contour sample do not
    /// hide it: the line of sight grazes the surface there.
    pub visibility_tolerance_faces: f64,
    /// Runs of samples shorter than this many intervals whose visibility differs from both
    /// neighbouring runs are decided with them (visible dashes in a hidden stretch hidden,
    /// short hidden gaps in a visible curve visible): a coarse mesh's facets make the line of
    /// sight flicker in and out along a contour, which would chop it into dashes. 0 is off.
    pub visibility_hysteresis_intervals: f64,
    /// Curves whose ends lie closer than this many intervals and continue each other (see
    /// [`ContourParams::join_angle_deg`]) are joined into one. 0 is off.
    pub join_gap_intervals: f64,
    /// Most a joined curve may turn at the joint, degrees.
    pub join_angle_deg: f64,
    /// Curves shorter than this many intervals are dropped unless they end at a T-junction
    /// (an end where something starts hiding them lies within
    /// [`ContourParams::join_gap_intervals`], or one interval, of a longer curve: it shows an
    /// occlusion) or are a piece of the object's outline, and do not just run beside a
    /// longer curve (ends and middle within that distance of it: a doubled line). An
    /// isolated fragment depicts nothing. 0 is off.
    pub min_isolated_intervals: f64,
    /// The view's sample budget ([`MAX_CONTOUR_SAMPLES`]); not part of a configuration file,
    /// so an upload cannot raise it.
    #[serde(skip)]
    pub max_samples: usize,
}

impl Default for ContourParams {
    fn default() -> Self {
        Self {
            sample_spacing_norm: 0.003,
            min_curve_intervals: 3.0,
            corner_angle_deg: 45.0,
            visibility_tolerance_faces: 2.0,
            visibility_hysteresis_intervals: 3.0,
            join_gap_intervals: 1.0,
            join_angle_deg: 45.0,
            min_isolated_intervals: 5.0,
            max_samples: MAX_CONTOUR_SAMPLES,
        }
    }
}

impl ContourParams {
    /// These parameters with the drawing's cleanup off (no visibility hysteresis, no
    /// joining, no fragment dropped): the drawing as extracted before issue 13.
    pub fn without_cleanup(self) -> Self {
        Self {
            visibility_hysteresis_intervals: 0.0,
            join_gap_intervals: 0.0,
            min_isolated_intervals: 0.0,
            ..self
        }
    }
}

/// What a contour curve depicts (SPEC §4).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum CurveKind {
    /// Occluding contour: interpolated on smooth regions, or a sharp edge between a front-
    /// and a back-facing face (silhouette crease).
    Silhouette,
    /// Sharp edge between two faces facing the same way (or a non-manifold edge).
    Crease,
    /// Edge with a single incident face.
    Boundary,
}

/// One resampled visible curve.
#[derive(Debug, Clone, PartialEq)]
pub struct ContourCurve {
    /// What the curve depicts.
    pub kind: CurveKind,
    /// True for a closed loop; its last sample repeats the first.
    pub closed: bool,
    /// Image positions, pixels (origin top-left, y down).
    pub points_px: Vec<DVec2>,
    /// The surface point each sample came from, world coordinates of the mesh file.
    pub points3d: Vec<DVec3>,
}

/// A visible curve before cleanup, and which of its ends (first, last sample) are where
/// something in front starts hiding it.
#[derive(Debug, Clone)]
pub(super) struct VisibleCurve {
    pub(super) curve: ContourCurve,
    pub(super) occluded_ends: [bool; 2],
}

/// The analytic drawing of one view.
#[derive(Debug, Clone, PartialEq)]
pub struct Contours {
    /// The image the drawing lives in.
    pub image: ImageSize,
    /// The sample spacing `l`, pixels.
    pub spacing_px: f64,
    /// The visible curves, resampled at `spacing_px`.
    pub curves: Vec<ContourCurve>,
}

impl Contours {
    /// Samples in all curves together.
    pub fn sample_count(&self) -> usize {
        self.curves.iter().map(|c| c.points_px.len()).sum()
    }

    /// The curves' image polylines (the analytic drawing as plain points).
    pub fn polylines(&self) -> Vec<Vec<DVec2>> {
        self.curves.iter().map(|c| c.points_px.clone()).collect()
    }

    /// The same drawing with every `points3d` mapped by `model` (an affine map), e.g. from
    /// a mesh file's coordinates into the world it is placed in.
    pub fn transformed(&self, model: DMat4) -> Contours {
        let mut out = self.clone();
        if model != DMat4::IDENTITY {
            for curve in &mut out.curves {
                curve.points3d.iter_mut().for_each(|p| *p = model.transform_point3(*p));
            }
        }
        out
    }

    /// Total polyline length of all curves, pixels.
    pub fn total_length_px(&self) -> f64 {
        self.curves.iter().map(|c| ArcLength::new(&c.points_px).total()).sum()
    }
}

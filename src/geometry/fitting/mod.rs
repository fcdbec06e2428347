//! Camera fitting (paper §3: "we align the renderer camera parameters to best match the artist
//! sketches"; §5 names poor camera estimation as one of the method's two failure modes): the
//! analytic camera whose contour drawing of a mesh best matches a sketch's strokes.
//!
//! The objective is a robust chamfer between the two drawings, both ways and truncated
//! ([`FitParams::truncation_norm`]), so that strokes depicting nothing and contours the artist
//! left out cost a bounded amount. It is full of local minima (a mirrored view, the back view,
//! a rolled one draw similar outlines), so the search ([`fit_camera`]) is global first:
//!
//! 1. the contours are drawn once from each of a few hundred view directions; every roll of
//!    each drawing is placed on the sketch with the framing solved in closed form from 2D
//!    moments and scored against distance fields of both drawings (lookups, no re-render);
//! 2. the best framings get a cheap 2D refinement (roll, scale, position) on those fields;
//! 3. the best few distinct ones are refined by Nelder–Mead on the exact objective (contours
//!    re-extracted at every evaluation) over rotation, framing and field of view.
//!
//! The result is the best camera, its residual, a confidence, and the other distinct views
//! that come close (a symmetric object's mirror view), so a person can pick.

mod field;
pub mod pose;
mod proxy;
mod search;

use glam::DVec3;
use serde::{Deserialize, Serialize};

pub use self::field::DistanceField;
pub use self::search::{JointFit, fit_camera, fit_cameras_jointly, residual};
use crate::cancel::Cancelled;
use crate::io::camera::{Camera, ProjectionKind};
use crate::warning::Warning;

/// How the camera is searched for.
#[derive(Debug, Clone, PartialEq)]
pub struct FitParams {
    /// The projection to fit.
    pub projection: ProjectionKind,
    /// Range of the vertical field of view of a perspective fit, degrees.
    pub fov_range_deg: [f64; 2],
    /// Field of view the global search draws with (the refinement then fits it), degrees.
    pub initial_fov_deg: f64,
    /// A guess that restricts the search to views near it.
    pub initial: Option<InitialView>,
    /// How far from the guess the search looks, degrees of rotation.
    pub initial_cone_deg: f64,
    /// Seed of the search's random choices (the orientation of the direction set).
    pub seed: u64,
    /// View directions of the global search, over the whole sphere.
    pub directions: usize,
    /// Rolls tried per direction.
    pub rolls: usize,
    /// Distinct candidates refined on the exact objective.
    pub refined: usize,
    /// Most objective evaluations (contour extractions) of one candidate's refinement.
    pub max_evaluations: usize,
    /// Wall-time budget: past it, the refinement stops and the best camera so far is the
    /// result (the result is deterministic for a seed unless this is reached).
    pub max_seconds: f64,
    /// Per-point distances are capped at this fraction of the image diagonal.
    pub truncation_norm: f64,
    /// Contour sample spacing while fitting, fraction of the image diagonal (coarser than
    /// drawing's 0.003: the fit needs the outline's shape, not every sample).
    pub sample_spacing_norm: f64,
    /// Alternatives reported: distinct views whose residual is within this factor of the
    /// best one's.
    pub alternative_factor: f64,
    /// Threads the search uses (0: one per core, at most 4). The result does not depend on it.
    pub threads: usize,
    /// Fields of view sampled along the dolly-zoom family to measure how well the sketch
    /// determines it ([`FovDetermination`]; 0: not measured). Only for a perspective fit
    /// whose field of view is not fixed.
    pub fov_profile_points: usize,
    /// Objective evaluations re-fitting the pose at each of those fields of view.
    pub fov_profile_evaluations: usize,
    /// A field of view is as good as the fitted one when its re-fitted residual is within
    /// this fraction above the best.
    pub fov_tolerance: f64,
    /// Fit a low-order deviation with the cameras (a scale that grows along a direction of
    /// the object, shared by every sketch), so that the poses and a shared field of view do
    /// not absorb that part of the artist's style. Used when the field of view is fixed or
    /// shared by several sketches (one sketch cannot tell it from the field of view).
    pub fit_style: bool,
    /// A fit whose confidence is below this carries a [`Warning::LOW_FIT_CONFIDENCE`].
    pub low_confidence: f64,
    /// A fit whose field-of-view interval is wider than this fraction of the fitted field of
    /// view on either side carries a [`Warning::FOV_POORLY_DETERMINED`].
    pub fov_spread_warning: f64,
}

impl Default for FitParams {
    fn default() -> Self {
        Self {
            projection: ProjectionKind::Perspective,
            fov_range_deg: [10.0, 80.0],
            initial_fov_deg: 35.0,
            initial: None,
            initial_cone_deg: 35.0,
            seed: 0,
            directions: 300,
            rolls: 36,
            refined: 4,
            max_evaluations: 260,
            max_seconds: 60.0,
            truncation_norm: 0.04,
            sample_spacing_norm: 0.005,
            alternative_factor: 1.5,
            threads: 0,
            fov_profile_points: 7,
            fov_profile_evaluations: 40,
            fov_tolerance: 0.05,
            fit_style: false,
            low_confidence: 0.5,
            fov_spread_warning: 0.15,
        }
    }
}

/// A guess that narrows the search.
#[derive(Debug, Clone, PartialEq)]
pub enum InitialView {
    /// A camera near the right one: the search stays within
    /// [`FitParams::initial_cone_deg`] of its rotation and starts from its field of view.
    Camera(Box<Camera>),
    /// Roughly where the eye is: the unit direction from the object towards it, world
    /// coordinates (any roll).
    Direction(DVec3),
}

/// How well the sketch determines the field of view (issue 25): a sketch whose parts are
/// drawn larger or smaller with their position is explained nearly as well by a wider or
/// narrower camera, so the fit samples the dolly-zoom family (the field of view changed at
/// a fixed image size of the object, the pose re-fitted at each) and reports which fields of
/// view fit within [`FitParams::fov_tolerance`] of the best.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FovDetermination {
    /// The fields of view that fit as well, degrees: `[low, high]` (a bound of the searched
    /// range when the residual never rises above the tolerance before it).
    pub interval_deg: [f64; 2],
    /// The residual along the family: `[fov_y_deg, residual]` pairs, by field of view.
    pub profile: Vec<[f64; 2]>,
}

/// The fitted camera.
#[derive(Debug, Clone)]
pub struct CameraFit {
    /// The best camera (SPEC §3 JSON through [`Camera::to_json`]).
    pub camera: Camera,
    /// Its residual: symmetric truncated chamfer between contours and strokes / diagonal.
    pub residual: f64,
    /// 0–1: high when the residual is low and no distinct view comes close.
    pub confidence: f64,
    /// Up to 3 distinct other views whose residual is within
    /// [`FitParams::alternative_factor`] of the best, best first.
    pub alternatives: Vec<FitAlternative>,
    /// Wall time of the fit, seconds.
    pub seconds: f64,
    /// Contour extractions made.
    pub evaluations: usize,
    /// How well the sketch determines the field of view (perspective fits whose field of
    /// view was not fixed).
    pub fov: Option<FovDetermination>,
    /// What not to trust blindly about this fit.
    pub warnings: Vec<Warning>,
}

/// Another view that fits nearly as well.
#[derive(Debug, Clone)]
pub struct FitAlternative {
    /// The camera.
    pub camera: Camera,
    /// Its residual.
    pub residual: f64,
}

/// Why no camera could be fitted.
#[derive(Debug, thiserror::Error)]
pub enum FitError {
    /// A parameter is out of range.
    #[error("camera fit parameter {field}: {reason}")]
    Param {
        /// The parameter's name.
        field: &'static str,
        /// What is wrong.
        reason: String,
    },
    /// The mesh draws no contour from any searched view (it is flat seen edge-on, or empty).
    #[error("the mesh draws no contours from any view searched, so nothing can be matched")]
    NoContours,
    /// The fit's cancel flag was raised.
    #[error("the work was cancelled")]
    Cancelled(#[from] Cancelled),
}

/// Wire form of a fit, SPEC §14: `{camera, residual, confidence, alternatives, seconds}`.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct CameraFitJson {
    /// The fitted camera.
    pub camera: serde_json::Value,
    /// Symmetric truncated chamfer / image diagonal.
    pub residual: f64,
    /// 0–1.
    pub confidence: f64,
    /// Distinct views that come close.
    pub alternatives: Vec<FitAlternativeJson>,
    /// Wall time, seconds.
    pub seconds: f64,
    /// The fields of view that fit as well, degrees (perspective fits whose field of view
    /// was not given).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fov_interval_deg: Option<[f64; 2]>,
    /// The residual along the dolly-zoom family, `[fov_y_deg, residual]` pairs.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub fov_profile: Vec<[f64; 2]>,
    /// Codes and sentences of what not to trust blindly.
    #[serde(default)]
    pub warnings: Vec<Warning>,
}

/// Wire form of an alternative.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct FitAlternativeJson {
    /// The camera.
    pub camera: serde_json::Value,
    /// Its residual.
    pub residual: f64,
}

impl CameraFit {
    /// The wire form.
    pub fn to_json(&self) -> CameraFitJson {
        CameraFitJson {
            camera: self.camera.to_json(),
            residual: self.residual,
            confidence: self.confidence,
            alternatives: self
                .alternatives
                .iter()
                .map(|a| FitAlternativeJson { camera: a.camera.to_json(), residual: a.residual })
                .collect(),
            seconds: self.seconds,
            fov_interval_deg: self.fov.as_ref().map(|f| f.interval_deg),
            fov_profile: self.fov.as_ref().map_or_else(Vec::new, |f| f.profile.clone()),
            warnings: self.warnings.clone(),
        }
    }
}

impl FitParams {
    /// These parameters with the field of view fixed at `fov_y_deg` (a perspective fit).
    pub fn with_fixed_fov(self, fov_y_deg: f64) -> Self {
        Self {
            projection: ProjectionKind::Perspective,
            fov_range_deg: [fov_y_deg, fov_y_deg],
            initial_fov_deg: fov_y_deg,
            ..self
        }
    }

    /// Whether the field of view is fitted (a perspective fit over a range).
    pub fn fits_fov(&self) -> bool {
        self.projection == ProjectionKind::Perspective
            && self.fov_range_deg[0] < self.fov_range_deg[1]
    }

    /// The threads to search with.
    pub fn worker_threads(&self) -> usize {
        match self.threads {
            0 => std::thread::available_parallelism().map_or(1, |n| n.get().min(4)),
            n => n.min(64),
        }
    }

    /// Checks the ranges, naming the parameter that is out.
    pub fn check(&self) -> Result<(), FitError> {
        let bad = |field, reason: &str| Err(FitError::Param { field, reason: reason.into() });
        let [lo, hi] = self.fov_range_deg;
        if !(lo >= 1.0 && hi < 180.0 && lo <= hi) {
            return bad("fov_range_deg", "must be within [1, 180) degrees, low ≤ high");
        }
        if !(lo..=hi).contains(&self.initial_fov_deg) {
            return bad("initial_fov_deg", "must be within fov_range_deg");
        }
        if !(1..=20_000).contains(&self.directions) || !(1..=360).contains(&self.rolls) {
            return bad("directions", "directions must be 1–20 000 and rolls 1–360");
        }
        if !(1..=16).contains(&self.refined) || !(1..=10_000).contains(&self.max_evaluations) {
            return bad("refined", "refined must be 1–16 and max_evaluations 1–10 000");
        }
        if !(self.max_seconds > 0.0 && self.max_seconds <= 3600.0) {
            return bad("max_seconds", "must be in (0, 3600]");
        }
        if !(self.truncation_norm > 0.0 && self.truncation_norm <= 1.0) {
            return bad("truncation_norm", "must be in (0, 1]");
        }
        if !(self.sample_spacing_norm >= 0.001 && self.sample_spacing_norm <= 0.05) {
            return bad("sample_spacing_norm", "must be in [0.001, 0.05]");
        }
        if !(self.initial_cone_deg > 0.0 && self.initial_cone_deg <= 180.0) {
            return bad("initial_cone_deg", "must be in (0, 180]");
        }
        if !(self.alternative_factor >= 1.0) {
            return bad("alternative_factor", "must be at least 1");
        }
        if self.fov_profile_points > 64 || self.fov_profile_evaluations > 10_000 {
            return bad(
                "fov_profile_points",
                "must be at most 64, with at most 10 000 evaluations",
            );
        }
        if !(self.fov_tolerance > 0.0 && self.fov_tolerance <= 1.0) {
            return bad("fov_tolerance", "must be in (0, 1]");
        }
        if let Some(InitialView::Direction(d)) = &self.initial
            && !(d.is_finite() && d.length() > 1e-9)
        {
            return bad("initial", "the view direction must be a finite non-zero vector");
        }
        Ok(())
    }
}

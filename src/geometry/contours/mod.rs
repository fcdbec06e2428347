//! The analytic line drawing (SPEC §4, paper §4.1): interpolated occluding contours of
//! smooth regions, sharp creases, silhouette creases and boundaries, with visibility,
//! chained into maximal polylines and resampled uniformly in image space.
//!
//! Pipeline per view: classify corners and faces against the eye → emit segments (zero
//! crossings of `g(v) = n_v·(v − eye)` inside faces, feature edges) → chain them through
//! nodes of degree two → cast rays to find the visible arc-length intervals → resample
//! every visible interval at `l` with the 3D surface point of each sample.
//!
//! One stage per file: the shared types (`types`), segment emission (`segments`),
//! chaining (`chain`), visibility per view (`view`, with its flicker hysteresis in
//! `hysteresis`), cleanup of the visible curves (`cleanup`), and the pipeline that runs
//! them in order (`extract`).

mod chain;
mod cleanup;
mod extract;
mod hysteresis;
mod segments;
mod types;
mod view;

pub use extract::{extract_contours, extract_default_contours};
pub use types::{
    ContourCurve, ContourError, ContourParams, Contours, CurveKind, MAX_CONTOUR_SAMPLES,
};

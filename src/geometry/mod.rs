//! Mesh processing and the analytic line drawing: topology and split normals
//! ([`surface`]), visibility ([`visibility`]), contours ([`contours`]) and polyline
//! resampling ([`resample`]). Depends only on [`crate::io`].
pub mod cleanup;
pub mod contours;
pub mod fitting;
pub mod metrics;
pub mod procedural;
pub mod resample;
pub mod surface;
pub mod visibility;

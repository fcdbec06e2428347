//! Mesh processing and the analytic line drawing: topology and split normals
//! ([`surface`]), visibility ([`visibility`]), contours ([`contours`]) and polyline
//! resampling ([`resample`]); coarse meshes are Loop-subdivided first (`subdivide`). Depends only on [`crate::io`].
pub mod cleanup;
pub mod contours;
pub mod fitting;
pub mod metrics;
pub mod procedural;
pub mod resample;
mod subdivide;
pub mod surface;
pub mod visibility;

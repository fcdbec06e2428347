//! Mesh processing and the analytic line drawing: topology and split normals, coarse meshes
//! subdivided onto their facets first ([`surface`]), visibility ([`visibility`]), contours ([`contours`]),
//! polyline resampling ([`resample`]), camera fitting ([`fitting`]). Depends only on
//! [`crate::io`].
pub mod contours;
pub mod fitting;
pub mod metrics;
pub mod procedural;
pub mod resample;
pub mod surface;
pub mod visibility;

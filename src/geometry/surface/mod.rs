//! A mesh prepared for line drawing: consistent orientation, edge adjacency, sharp edges,
//! normals split at sharp edges, and a BVH for visibility. Built once per mesh and shared by
//! every view (the service caches it); nothing here depends on the camera.
//!
//! The shared types (`types`), the preparation of a [`Surface`] (`prepare`), the faces'
//! orientation and the edges' classes (`topology`), and the subdivision a coarse mesh is given
//! first (`subdivide`: Loop steps fitted onto the input's facets).

mod prepare;
mod subdivide;
mod topology;
mod types;

pub use prepare::Surface;
pub use types::{Edge, EdgeClass, MAX_SUBDIVIDED_FACES, MAX_SUBDIVISION_STEPS, SurfaceParams};

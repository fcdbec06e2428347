//! Parsing what users give us: meshes, cameras and sketches, and making pictures of SVG
//! drawings. The bottom layer: it imports nothing else from the crate.
pub mod camera;
pub mod mesh;
pub mod picture;
pub mod sketch;

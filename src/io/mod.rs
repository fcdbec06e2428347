//! Parsing what users give us: meshes, cameras (and, later, sketches). The bottom layer:
//! it imports nothing else from the crate.
pub mod camera;
pub mod mesh;

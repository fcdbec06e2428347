//! Parsing what users give us: meshes, cameras and sketches. The bottom layer: it imports
//! nothing else from the crate.
pub mod camera;
pub mod mesh;
pub mod sketch;

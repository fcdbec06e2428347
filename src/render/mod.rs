//! Output of drawings (SVG and the SPEC §4 JSON). Deviated rendering and regularization
//! arrive here with the learning layer.
pub mod drawing;

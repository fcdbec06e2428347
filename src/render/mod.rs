//! Output of drawings (SVG and the SPEC §4 JSON) and the regularization of deviated
//! drawings (SPEC §8). Deviated rendering arrives here with the learning layer.
pub mod bounds;
pub mod drawing;
pub mod regularize;

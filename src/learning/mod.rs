//! Learning the human perspective deviation `D(p̂)` with libtorch on the CPU (paper §3,
//! §4.3, §4.5; SPEC §7): the MLP and projection ([`mlp`]), the five losses ([`losses`]),
//! training data from matchings and self-augmentation ([`data`]), the optimisation
//! ([`train`]) of the trainable [`model`], the whole pipeline ([`pipeline`]) and the model
//! file ([`model_file`]); what a configuration will cost before it runs ([`cost`]); fitted
//! cameras refined by the training objective ([`camera_refinement`]).
pub mod camera_refinement;
pub mod cost;
pub mod data;
pub mod losses;
pub mod mlp;
pub mod model;
pub mod model_file;
pub mod pipeline;
pub mod train;

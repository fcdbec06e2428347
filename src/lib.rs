//! human-perspective: learn how an artist's freehand perspective deviates from analytic
//! perspective, and replay that deviation on new views and shapes.
//!
//! Layers follow the data's path; lower layers never import higher ones:
//! [`io`] → [`geometry`] → [`synth`] (test sketches) → [`matching`] → [`learning`] →
//! [`render`] → [`api`] (operations shared by the front ends) → [`service`].
//! The CLI ([`cli`]) and the HTTP service ([`service`]) are thin shells over these functions.
//! [`cancel`] sits below them all: any layer's loops can stop when the caller gives up;
//! [`warning`] too: any layer can say that a result is not to be trusted blindly.
//! See `ARCHITECTURE.md` for the map.

// `!(x > 0.0)` is used on purpose throughout: unlike `x <= 0.0` it also rejects NaN.
#![allow(clippy::neg_cmp_op_on_partial_ord)]
// Library code never unwraps: what comes from a user, a file or the network is a typed error.
#![cfg_attr(not(test), warn(clippy::unwrap_used, clippy::expect_used))]

pub mod api;
pub mod cancel;
pub mod cli;
pub mod geometry;
pub mod io;
pub mod learning;
pub mod matching;
pub mod render;
pub mod service;
pub mod synth;
pub mod warning;

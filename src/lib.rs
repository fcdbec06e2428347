//! human-perspective: learn how an artist's freehand perspective deviates from analytic
//! perspective, and replay that deviation on new views and shapes.
//!
//! Layers follow the data's path; lower layers never import higher ones:
//! [`io`] → [`geometry`] → (matching → learning) → [`render`] → (service).
//! The CLI ([`cli`]) and, later, the HTTP service are thin shells over these functions.
//! See `ARCHITECTURE.md` for the map.

pub mod cli;
pub mod geometry;
pub mod io;
pub mod render;

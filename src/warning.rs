//! Warnings: results that are delivered but not to be trusted blindly (issue 25). A camera
//! fit whose confidence is low or whose field of view the sketch does not determine, a model
//! that draws the sketch no better than plain perspective: each is a [`Warning`] with a
//! stable code a program can test and a sentence a person can read. Like [`crate::cancel`],
//! it sits below every layer, so fitting and learning both produce them and the CLI, the
//! service and the studio show them alike.

use serde::{Deserialize, Serialize};

/// One warning: a code (`snake_case`, stable) and a sentence.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Warning {
    /// What kind of warning: [`Warning::LOW_FIT_CONFIDENCE`], …
    pub code: String,
    /// What it means, for a person.
    pub message: String,
}

impl Warning {
    /// The camera fit's confidence is below the threshold: another view fits nearly as well,
    /// or nothing fits well (often a mesh that is not what was drawn).
    pub const LOW_FIT_CONFIDENCE: &'static str = "low_fit_confidence";
    /// The fitted field of view is at a bound of the searched range.
    pub const FOV_AT_BOUND: &'static str = "fov_at_bound";
    /// The sketch fits nearly as well over a wide range of fields of view.
    pub const FOV_POORLY_DETERMINED: &'static str = "fov_poorly_determined";
    /// The trained model draws the sketch no closer than the analytic drawing does.
    pub const NO_ALIGNMENT_GAIN: &'static str = "no_alignment_gain";

    /// A warning of `code`.
    pub fn new(code: &str, message: impl Into<String>) -> Self {
        Self { code: code.to_string(), message: message.into() }
    }
}

//! The command line's one error type and every conversion into it, so each verb uses `?`:
//! exit code 2 when the input is at fault (a file, a flag, a value), 1 when this program or
//! the machine is.

use std::fmt::Display;

use crate::api::ApiError;
use crate::io::camera::CameraError;
use crate::io::mesh::MeshError;
use crate::io::sketch::SketchError;
use crate::learning::model_file::ModelError;

/// An error with the exit code it maps to.
#[derive(Debug, thiserror::Error)]
pub enum CliError {
    /// The user's input is at fault: exit code 2.
    #[error("{0}")]
    BadInput(String),
    /// This program or the machine failed: exit code 1.
    #[error("{0}")]
    Internal(String),
}

impl CliError {
    /// The process exit code: 2 for bad input, 1 for internal errors.
    pub fn exit_code(&self) -> i32 {
        match self {
            CliError::BadInput(_) => 2,
            CliError::Internal(_) => 1,
        }
    }

    /// Bad input described by `message`.
    pub fn bad_input(message: impl Display) -> Self {
        CliError::BadInput(message.to_string())
    }

    /// An internal error described by `message`.
    pub fn internal(message: impl Display) -> Self {
        CliError::Internal(message.to_string())
    }

    /// Puts `what` (the file or flag at fault) in front of a bad-input message. Internal
    /// errors are not about the input and stay as they are.
    pub fn about(self, what: impl Display) -> Self {
        match self {
            CliError::BadInput(message) => CliError::BadInput(format!("{what}: {message}")),
            internal => internal,
        }
    }
}

/// [`CliError::about`] on a result whose error converts into a [`CliError`].
pub trait About<T> {
    /// Converts the error and names the input it is about (`sketch.svg: …`).
    fn about(self, what: impl Display) -> Result<T, CliError>;
}

impl<T, E: Into<CliError>> About<T> for Result<T, E> {
    fn about(self, what: impl Display) -> Result<T, CliError> {
        self.map_err(|e| e.into().about(what))
    }
}

impl From<ApiError> for CliError {
    fn from(e: ApiError) -> Self {
        if e.kind().is_bad_input() { CliError::bad_input(e) } else { CliError::internal(e) }
    }
}

/// The parsers' errors: whatever they reject is the input's fault.
macro_rules! bad_input_from {
    ($($error:ty),+) => {$(
        impl From<$error> for CliError {
            fn from(e: $error) -> Self {
                CliError::bad_input(e)
            }
        }
    )+};
}

bad_input_from!(MeshError, CameraError, SketchError, ModelError);

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn api_errors_keep_their_exit_codes() {
        let bad: CliError = ApiError::NoTargets.into();
        assert_eq!(bad.exit_code(), 2);
        let internal: CliError = ApiError::Cancelled.into();
        assert_eq!(internal.exit_code(), 1);
    }

    #[test]
    fn about_names_the_input_of_bad_input_only() {
        let bad = Err::<(), _>(ApiError::NoTargets).about("sketch.svg").unwrap_err();
        assert_eq!(bad.to_string(), format!("sketch.svg: {}", ApiError::NoTargets));
        let internal = CliError::internal("disk full").about("out.svg");
        assert_eq!(internal.to_string(), "disk full");
    }
}

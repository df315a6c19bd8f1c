//! Error types of the engine. Messages quote the offending values so a user can fix the input.

use thiserror::Error;

/// Errors in building or loading a model, or in the values handed to it.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum ModelError {
    /// A parameter file is not valid JSON for [`crate::params::Model`].
    #[error("cannot parse parameter file: {0}")]
    Parse(String),
    /// A file could not be read or written.
    #[error("i/o error: {0}")]
    Io(String),
    /// A value is non-finite or outside its documented range.
    #[error("parameter out of range: {0}")]
    OutOfRange(String),
    /// A parameter name does not exist.
    #[error("unknown parameter: {0}")]
    UnknownParameter(String),
    /// A vector or array has the wrong length.
    #[error("wrong shape: {0}")]
    Shape(String),
    /// A simulation option is invalid (step size, record interval, terrain, ...).
    #[error("invalid simulation option: {0}")]
    Options(String),
}

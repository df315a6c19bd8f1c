//! Rust errors → the Python exception tree of `vppwalker.errors` (one mapping, here), and the
//! panic guard every entry point runs under, so a Rust panic becomes `InternalError` instead of
//! unwinding into the interpreter.
//!
//! The exception classes are defined in Python (`vppwalker/errors.py`: each derives from
//! `VppWalkerError` *and* the matching builtin, e.g. `ConfigError(VppWalkerError, ValueError)`,
//! which `create_exception!`'s single base cannot express) and imported here as Rust types with
//! `import_exception!`. The engine's error enums become [`Error`] through `From`, so `?` maps
//! them inside [`guard`] without naming a class anywhere.

use std::panic::{catch_unwind, AssertUnwindSafe};

use env_core::env::SpecError;
use env_core::metrics::MetricsError;
use env_core::ModelError;
use pyo3::prelude::*;

/// The classes of `vppwalker.errors`, as Rust types (`exc::ConfigError::new_err(msg)`).
pub(crate) mod exc {
    pyo3::import_exception!(vppwalker.errors, ConfigError);
    pyo3::import_exception!(vppwalker.errors, ParameterError);
    pyo3::import_exception!(vppwalker.errors, ActionError);
    pyo3::import_exception!(vppwalker.errors, ActionTypeError);
    pyo3::import_exception!(vppwalker.errors, ProtocolError);
    pyo3::import_exception!(vppwalker.errors, MetricsError);
    pyo3::import_exception!(vppwalker.errors, InternalError);
}

/// An error on its way to Python: built from the engine's errors, PyO3's own and caught panics
/// (all through `From`, so `?` works on each inside [`guard`]).
pub(crate) struct Error(PyErr);

impl From<PyErr> for Error {
    fn from(e: PyErr) -> Self {
        Self(e)
    }
}

impl From<Error> for PyErr {
    fn from(e: Error) -> Self {
        e.0
    }
}

/// Model errors: options are configuration, the rest parameters.
impl From<ModelError> for Error {
    fn from(e: ModelError) -> Self {
        let msg = e.to_string();
        Self(match e {
            ModelError::Options(_) => exc::ConfigError::new_err(msg),
            _ => exc::ParameterError::new_err(msg),
        })
    }
}

impl From<SpecError> for Error {
    fn from(e: SpecError) -> Self {
        let msg = e.to_string();
        Self(match e {
            SpecError::Option(_) => exc::ConfigError::new_err(msg),
            SpecError::Model(m) => return m.into(),
            SpecError::ActionShape { .. }
            | SpecError::ActionNotFinite { .. }
            | SpecError::ActionOutOfBounds { .. } => exc::ActionError::new_err(msg),
            SpecError::Protocol(_) => exc::ProtocolError::new_err(msg),
        })
    }
}

impl From<MetricsError> for Error {
    fn from(e: MetricsError) -> Self {
        Self(exc::MetricsError::new_err(e.to_string()))
    }
}

impl From<serde_json::Error> for Error {
    /// Serialising our own values failed: a bug.
    fn from(e: serde_json::Error) -> Self {
        Self(exc::InternalError::new_err(e.to_string()))
    }
}

/// A panic caught by [`catch`] (its message), `InternalError` in Python.
pub(crate) struct Panic(String);

impl From<Panic> for Error {
    fn from(p: Panic) -> Self {
        Self(exc::InternalError::new_err(format!(
            "a Rust panic was caught (please report): {}",
            p.0
        )))
    }
}

/// Run `f`, turning its errors into Python exceptions and a panic into
/// `vppwalker.errors.InternalError`.
pub(crate) fn guard<T>(f: impl FnOnce() -> Result<T, Error>) -> PyResult<T> {
    Ok(catch(f).map_err(Error::from)??)
}

/// Catch a panic of `f`; for work done with the GIL released (the panic is caught on this side
/// of `detach`, and [`Panic`] crosses it).
pub(crate) fn catch<T>(f: impl FnOnce() -> T) -> Result<T, Panic> {
    catch_unwind(AssertUnwindSafe(f)).map_err(|payload| {
        Panic(
            payload
                .downcast_ref::<&str>()
                .map(|s| s.to_string())
                .or_else(|| payload.downcast_ref::<String>().cloned())
                .unwrap_or_else(|| "unknown panic payload".into()),
        )
    })
}

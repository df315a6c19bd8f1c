//! Rust errors → the Python exception tree of `vppwalker.errors` (one mapping, here), and the
//! panic guard every entry point runs under, so a Rust panic becomes `InternalError` instead of
//! unwinding into the interpreter.

use std::panic::{catch_unwind, AssertUnwindSafe};

use env_core::env::SpecError;
use env_core::metrics::MetricsError;
use env_core::ModelError;
use pyo3::exceptions::PyRuntimeError;
use pyo3::prelude::*;
use pyo3::types::PyType;

/// An exception of class `vppwalker.errors.<kind>` with `msg`.
pub(crate) fn py_err(kind: &str, msg: impl Into<String>) -> PyErr {
    let msg = msg.into();
    Python::attach(|py| {
        let cls = py
            .import("vppwalker.errors")
            .and_then(|m| m.getattr(kind))
            .and_then(|c| c.cast_into::<PyType>().map_err(PyErr::from));
        match cls {
            Ok(ty) => PyErr::from_type(ty, msg),
            Err(e) => PyRuntimeError::new_err(format!("{kind}: {msg} ({e})")),
        }
    })
}

/// Kind of a model error: options are configuration, the rest parameters.
pub(crate) fn model_err(e: &ModelError) -> PyErr {
    match e {
        ModelError::Options(_) => py_err("ConfigError", e.to_string()),
        _ => py_err("ParameterError", e.to_string()),
    }
}

pub(crate) fn spec_err(e: SpecError) -> PyErr {
    match &e {
        SpecError::Option(_) => py_err("ConfigError", e.to_string()),
        SpecError::Model(m) => model_err(m),
        SpecError::ActionShape { .. }
        | SpecError::ActionNotFinite { .. }
        | SpecError::ActionOutOfBounds { .. } => py_err("ActionError", e.to_string()),
        SpecError::Protocol(_) => py_err("ProtocolError", e.to_string()),
    }
}

pub(crate) fn metrics_err(e: MetricsError) -> PyErr {
    py_err("MetricsError", e.to_string())
}

/// Run `f`, turning a panic into `vppwalker.errors.InternalError`.
pub(crate) fn guard<T>(f: impl FnOnce() -> PyResult<T>) -> PyResult<T> {
    match catch_unwind(AssertUnwindSafe(f)) {
        Ok(r) => r,
        Err(payload) => Err(py_err(
            "InternalError",
            format!(
                "a Rust panic was caught (please report): {}",
                panic_message(&*payload)
            ),
        )),
    }
}

/// [`guard`] for work done with the GIL released: the panic is caught on this side of `detach`.
pub(crate) fn catch<T>(f: impl FnOnce() -> T) -> Result<T, String> {
    catch_unwind(AssertUnwindSafe(f)).map_err(|payload| panic_message(&*payload))
}

fn panic_message(payload: &(dyn std::any::Any + Send)) -> String {
    payload
        .downcast_ref::<&str>()
        .map(|s| s.to_string())
        .or_else(|| payload.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "unknown panic payload".into())
}

//! Mapping of core errors onto the Python exception classes of `grancd.errors`, so that Rust and
//! Python raise the same types.

use grancd_core::GrancdError;
use pyo3::exceptions::PyRuntimeError;
use pyo3::prelude::*;
use std::panic::{catch_unwind, AssertUnwindSafe};

fn exception(py: Python<'_>, class: &str, message: String) -> PyErr {
    let made = py
        .import("grancd.errors")
        .and_then(|m| m.getattr(class))
        .and_then(|cls| cls.call1((message.clone(),)));
    match made {
        Ok(obj) => PyErr::from_value(obj),
        // grancd.errors is part of the package; failing to import it is itself reported.
        Err(e) => PyRuntimeError::new_err(format!("{message} (and grancd.errors failed: {e})")),
    }
}

/// Convert a core error to `grancd.ConfigError` (input) or `grancd.SolverError` (computation).
pub fn to_py_err(py: Python<'_>, err: GrancdError) -> PyErr {
    let class = if err.is_input_error() {
        "ConfigError"
    } else {
        "SolverError"
    };
    exception(py, class, err.to_string())
}

/// Run `f` with the interpreter released; a core error becomes a grancd exception, and a panic
/// (a bug: the core never panics on input) becomes a `SolverError` instead of crossing into Python.
pub fn run_detached<T, F>(py: Python<'_>, f: F) -> PyResult<T>
where
    T: Send,
    F: FnOnce() -> grancd_core::Result<T> + Send,
{
    let outcome = py.detach(|| catch_unwind(AssertUnwindSafe(f)));
    to_py_result(py, outcome)
}

/// As [`run_detached`], holding the interpreter: for the quick calls into the core (reading
/// state, one particle's fields) that every binding makes through one of the two.
pub fn guarded<T, F>(py: Python<'_>, f: F) -> PyResult<T>
where
    F: FnOnce() -> grancd_core::Result<T>,
{
    to_py_result(py, catch_unwind(AssertUnwindSafe(f)))
}

fn to_py_result<T>(
    py: Python<'_>,
    outcome: std::thread::Result<grancd_core::Result<T>>,
) -> PyResult<T> {
    match outcome {
        Ok(Ok(v)) => Ok(v),
        Ok(Err(e)) => Err(to_py_err(py, e)),
        Err(panic) => {
            let what = panic
                .downcast_ref::<&str>()
                .map(|s| s.to_string())
                .or_else(|| panic.downcast_ref::<String>().cloned())
                .unwrap_or_else(|| "unknown panic".into());
            Err(exception(
                py,
                "SolverError",
                format!("internal error in the native core (please report): {what}"),
            ))
        }
    }
}

/// Shorthand for an input error raised from the binding layer itself (array shapes).
pub fn config_error(py: Python<'_>, message: impl Into<String>) -> PyErr {
    to_py_err(py, GrancdError::InvalidInput(message.into()))
}

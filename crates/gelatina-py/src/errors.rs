//! Engine errors as Python exceptions.

use pyo3::create_exception;
use pyo3::exceptions::PyValueError;
use pyo3::PyErr;

create_exception!(_core, GelatinaError, PyValueError, "An input or simulation error reported by the gelatina engine.");

/// Converts an engine error into `gelatina.GelatinaError` with the engine's message.
pub fn to_py(err: impl std::fmt::Display) -> PyErr {
    GelatinaError::new_err(err.to_string())
}

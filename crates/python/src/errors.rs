//! Rust errors as Python exceptions, with the messages the CLI prints.

use std::path::Path;

use pyo3::PyErr;
use pyo3::exceptions::{PyFileNotFoundError, PyValueError};

/// An error and its sources, joined by `: ` (how the CLI prints an error chain).
pub fn message(e: &(dyn std::error::Error + 'static)) -> String {
    let mut text = e.to_string();
    let mut source = e.source();
    while let Some(s) = source {
        let part = s.to_string();
        if !text.contains(&part) {
            text.push_str(": ");
            text.push_str(&part);
        }
        source = s.source();
    }
    text
}

/// `ValueError` with the error's message.
pub fn value_error(e: impl std::error::Error + 'static) -> PyErr {
    PyValueError::new_err(message(&e))
}

/// `FileNotFoundError` when `path` does not exist, `ValueError` otherwise; the message is the
/// error's either way.
pub fn path_error(path: &Path, e: impl std::error::Error + 'static) -> PyErr {
    if path.exists() { PyValueError::new_err(message(&e)) } else { PyFileNotFoundError::new_err(message(&e)) }
}

/// A lower-case enum value by its serde name (`sticks`, `random`, …), or a `ValueError` that
/// lists what `what` accepts.
pub fn parse_name<T: serde::de::DeserializeOwned>(what: &str, value: &str) -> Result<T, PyErr> {
    serde_json::from_value(serde_json::Value::String(value.to_string()))
        .map_err(|e| PyValueError::new_err(format!("{what}: {e}")))
}

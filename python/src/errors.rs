//! Library errors as Python exceptions: `fastrod.FastrodError` (a `ValueError`) with the
//! library's message, and the `OSError` subclasses (`FileNotFoundError`, `PermissionError`)
//! when the file system refused.

use std::error::Error;
use std::io::ErrorKind;

use pyo3::exceptions::{PyFileNotFoundError, PyOSError, PyPermissionError, PyValueError};
use pyo3::prelude::*;

pyo3::create_exception!(
    fastrod,
    FastrodError,
    PyValueError,
    "Bad input to fastrod, or a computation it cannot finish: a frame, an array, a file or a model that does not fit (the message names the field and the fix). A subclass of ValueError."
);

/// The message of `e` with its sources, as `a: b: c`, each source left out when the
/// message before it already says it (thiserror messages often embed their source).
fn message(e: &(dyn Error + 'static)) -> String {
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
    in_python_terms(&text)
}

/// The library's settings that its messages name, as a Python user passes them (the
/// command line has its own table, `fastrod::cmd::flags`).
const PYTHON_TERMS: &[(&str, &str)] = &[
    (
        "a trained network (`Inputs::guess`)",
        "a trained model (a `Model` or a `.fastrod` file)",
    ),
    (
        "a basis (`Inputs::basis`, or a network's through `Inputs::guess`)",
        "a basis (a `Basis`, or a `Model`, which carries one)",
    ),
    ("`Inputs::guess`", "a `Model`"),
    ("`Inputs::basis`", "a `Basis`"),
];

fn in_python_terms(message: &str) -> String {
    let mut out = message.to_string();
    for (setting, python) in PYTHON_TERMS {
        if out.contains(setting) {
            out = out.replace(setting, python);
        }
    }
    out
}

/// The Python exception for a library error: an `OSError` subclass when an I/O error of
/// the file system is in its chain, else [`FastrodError`].
pub fn to_py(e: &(dyn Error + 'static)) -> PyErr {
    let text = message(e);
    let mut cur: Option<&(dyn Error + 'static)> = Some(e);
    while let Some(err) = cur {
        if let Some(io) = err.downcast_ref::<std::io::Error>() {
            return match io.kind() {
                ErrorKind::NotFound => PyFileNotFoundError::new_err(text),
                ErrorKind::PermissionDenied => PyPermissionError::new_err(text),
                _ => PyOSError::new_err(text),
            };
        }
        cur = err.source();
    }
    FastrodError::new_err(text)
}

/// `Result<T, E>` → `PyResult<T>` through [`to_py`].
pub trait OrRaise<T> {
    /// The value, or the Python exception for the error.
    fn or_raise(self) -> PyResult<T>;
}

impl<T, E: Error + 'static> OrRaise<T> for Result<T, E> {
    fn or_raise(self) -> PyResult<T> {
        self.map_err(|e| to_py(&e))
    }
}

/// `Result<T, E>` → `PyResult<T>` for a call that read `path`: a `FileNotFoundError`
/// (with the library's message) when the file is not there, even when the library's error
/// keeps no I/O error in its chain; else as [`OrRaise`].
pub trait OrRaiseAt<T> {
    /// The value, or the Python exception for the error.
    fn or_raise_at(self, path: &std::path::Path) -> PyResult<T>;
}

impl<T, E: Error + 'static> OrRaiseAt<T> for Result<T, E> {
    fn or_raise_at(self, path: &std::path::Path) -> PyResult<T> {
        self.map_err(|e| {
            if matches!(path.try_exists(), Ok(false)) {
                PyFileNotFoundError::new_err(message(&e))
            } else {
                to_py(&e)
            }
        })
    }
}

/// The folder a file is written into (`.` for a bare name), for [`OrRaiseAt`] on writes:
/// a missing folder is a `FileNotFoundError`, as for Python's `open`.
pub fn folder_of(path: &std::path::Path) -> std::path::PathBuf {
    match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => ".".into(),
    }
}

/// A [`FastrodError`] with `text`.
pub fn invalid(text: impl Into<String>) -> PyErr {
    FastrodError::new_err(text.into())
}

//! The library's errors as Python exceptions: `lasermix.Error`, and under it `InputError` (a scan,
//! a file's contents or an argument that cannot be used) and `FileError` (a file that cannot be
//! read or written). The message is the library's, naming the file and the problem.

use pyo3::create_exception;
use pyo3::exceptions::PyException;
use pyo3::prelude::*;

create_exception!(
    lasermix,
    Error,
    PyException,
    "Any error of lasermix; its message names the file (or argument) and the problem."
);
create_exception!(
    lasermix,
    InputError,
    Error,
    "Input lasermix cannot use: a truncated or malformed file, a count mismatch, a NaN, an unknown label id, a bad argument."
);
create_exception!(
    lasermix,
    FileError,
    Error,
    "A file or folder that cannot be read or written (missing, not permitted, ...)."
);

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add("Error", py.get_type::<Error>())?;
    m.add("InputError", py.get_type::<InputError>())?;
    m.add("FileError", py.get_type::<FileError>())?;
    Ok(())
}

/// A library error as its exception.
pub fn to_py(e: lasermix::Error) -> PyErr {
    match e {
        lasermix::Error::Io { .. } => FileError::new_err(e.to_string()),
        _ => InputError::new_err(e.to_string()),
    }
}

/// An argument that cannot be used.
pub fn invalid(message: impl Into<String>) -> PyErr {
    InputError::new_err(message.into())
}

/// `Result<T, lasermix::Error>` into a Python result.
pub trait OrRaise<T> {
    fn or_raise(self) -> PyResult<T>;
}

impl<T> OrRaise<T> for lasermix::Result<T> {
    fn or_raise(self) -> PyResult<T> {
        self.map_err(to_py)
    }
}

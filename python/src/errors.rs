//! The library's errors as Python exceptions: `lasermix.Error`, and under it `InputError` (a scan,
//! a file's contents or an argument that cannot be used; also a `ValueError`) and `FileError` (a
//! file or folder that cannot be read or written; also an `OSError`). The message is the
//! library's, naming the file and the problem.

use pyo3::create_exception;
use pyo3::exceptions::{PyException, PyOSError, PyValueError};
use pyo3::prelude::*;
use pyo3::sync::PyOnceLock;
use pyo3::types::{PyDict, PyTuple, PyType};

create_exception!(
    lasermix,
    Error,
    PyException,
    "Any error of lasermix; its message names the file (or argument) and the problem."
);

static INPUT_ERROR: PyOnceLock<Py<PyType>> = PyOnceLock::new();
static FILE_ERROR: PyOnceLock<Py<PyType>> = PyOnceLock::new();

/// `class NAME(Error, BASE)`, made once.
fn subclass<'py>(
    py: Python<'py>,
    cell: &'static PyOnceLock<Py<PyType>>,
    name: &str,
    base: Bound<'py, PyType>,
    doc: &str,
) -> PyResult<Bound<'py, PyType>> {
    cell.get_or_try_init(py, || {
        let dict = PyDict::new(py);
        dict.set_item("__doc__", doc)?;
        dict.set_item("__module__", "lasermix")?;
        let bases = PyTuple::new(py, [py.get_type::<Error>(), base])?;
        let ty = py
            .get_type::<PyType>()
            .call1((name, bases, dict))?
            .cast_into::<PyType>()?;
        Ok::<_, PyErr>(ty.unbind())
    })
    .map(|t| t.bind(py).clone())
}

fn input_error(py: Python<'_>) -> PyResult<Bound<'_, PyType>> {
    subclass(
        py,
        &INPUT_ERROR,
        "InputError",
        py.get_type::<PyValueError>(),
        "Input lasermix cannot use: a truncated or malformed file, a count mismatch, a NaN, an \
         unknown label id, a bad argument. Also a ValueError.",
    )
}

fn file_error(py: Python<'_>) -> PyResult<Bound<'_, PyType>> {
    subclass(
        py,
        &FILE_ERROR,
        "FileError",
        py.get_type::<PyOSError>(),
        "A file or folder that cannot be read or written (missing, not permitted, ...). Also an \
         OSError.",
    )
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add("Error", py.get_type::<Error>())?;
    m.add("InputError", input_error(py)?)?;
    m.add("FileError", file_error(py)?)?;
    Ok(())
}

/// An exception of type `ty` (made by [`register`]) with `message`.
fn raise(ty: fn(Python<'_>) -> PyResult<Bound<'_, PyType>>, message: String) -> PyErr {
    Python::attach(|py| match ty(py) {
        Ok(t) => PyErr::from_type(t, message),
        Err(e) => e,
    })
}

/// A library error as its exception.
pub fn to_py(e: lasermix::Error) -> PyErr {
    match e {
        lasermix::Error::Io { .. } => raise(file_error, e.to_string()),
        _ => raise(input_error, e.to_string()),
    }
}

/// An argument that cannot be used.
pub fn invalid(message: impl Into<String>) -> PyErr {
    raise(input_error, message.into())
}

/// An `InputError` with `message` (for errors kept as text, e.g. a decision made once).
pub fn input(message: String) -> PyErr {
    raise(input_error, message)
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

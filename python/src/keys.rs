//! A scan looked up as `ds[key]` or `cache[key]`: by its number (negative from the end, an
//! `IndexError` out of range), by its id (a `KeyError` when unknown), and a `TypeError` for any
//! other key.

use pyo3::exceptions::{PyIndexError, PyKeyError, PyTypeError};
use pyo3::prelude::*;

/// The item of `items` that `key` names; `by_id` finds one by its id, `what` names the container.
pub fn scan_key<'a, T>(
    key: &Bound<'_, PyAny>,
    items: &'a [T],
    what: &str,
    by_id: impl Fn(&str) -> Option<&'a T>,
) -> PyResult<&'a T> {
    let n = items.len();
    if let Ok(i) = key.extract::<isize>() {
        let j = if i < 0 { i + n as isize } else { i };
        return usize::try_from(j)
            .ok()
            .and_then(|j| items.get(j))
            .ok_or_else(|| PyIndexError::new_err(format!("scan {i} of {n}")));
    }
    // an integer beyond isize (a huge int, numpy's uint64 past 2**63): out of range
    if key.is_instance_of::<pyo3::types::PyInt>() || key.hasattr("__index__").unwrap_or(false) {
        return Err(PyIndexError::new_err(format!("scan {key} of {n}")));
    }
    let id: String = key.extract().map_err(|_| {
        PyTypeError::new_err(format!("a {what} is indexed by a scan's number or its id"))
    })?;
    by_id(&id).ok_or_else(|| PyKeyError::new_err(id))
}

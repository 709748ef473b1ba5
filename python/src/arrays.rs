//! numpy arrays in and out: points as `N × C` float32 (C ≥ 3: x, y, z, then intensity and any other
//! column), integer arrays of any width (labels, rings, class indices), and the library's scan
//! made from them. Arrays that are not float32 (or not C-contiguous) are converted by numpy once.

use crate::errors::invalid;
use lasermix::Scan;
use numpy::{
    Element, IntoPyArray, PyArray1, PyArray2, PyArrayMethods, PyReadonlyArray1, PyReadonlyArray2,
    PyUntypedArrayMethods,
};
use pyo3::exceptions::PyTypeError;
use pyo3::prelude::*;
use pyo3::sync::PyOnceLock;

/// The `numpy` module, imported once.
pub fn numpy(py: Python<'_>) -> PyResult<&Bound<'_, PyModule>> {
    static NUMPY: PyOnceLock<Py<PyModule>> = PyOnceLock::new();
    NUMPY
        .get_or_try_init(py, || py.import("numpy").map(Bound::unbind))
        .map(|m| m.bind(py))
}

/// `numpy.ascontiguousarray(obj, dtype)`.
fn contiguous<'py>(obj: &Bound<'py, PyAny>, dtype: &str) -> PyResult<Bound<'py, PyAny>> {
    let py = obj.py();
    numpy(py)?.call_method1("ascontiguousarray", (obj, dtype))
}

/// Points: an `N × C` float32 array, C ≥ 3 (converted from any real array or sequence).
pub fn points<'py>(obj: &Bound<'py, PyAny>, what: &str) -> PyResult<PyReadonlyArray2<'py, f32>> {
    if let Ok(a) = obj.cast::<PyArray2<f32>>() {
        if a.is_c_contiguous() {
            return check_points(a.readonly(), what);
        }
    }
    let converted = contiguous(obj, "float32")
        .map_err(|e| invalid(format!("{what}: not an array of numbers ({e})")))?;
    match converted.cast::<PyArray2<f32>>() {
        Ok(a) => check_points(a.readonly(), what),
        Err(_) => {
            let shape: Vec<usize> = converted.getattr("shape")?.extract()?;
            Err(invalid(format!(
                "{what}: expected an N × C array (C ≥ 3: x, y, z, ...), found shape {shape:?}"
            )))
        }
    }
}

fn check_points<'py>(
    a: PyReadonlyArray2<'py, f32>,
    what: &str,
) -> PyResult<PyReadonlyArray2<'py, f32>> {
    let [_, c] = [a.shape()[0], a.shape()[1]];
    if c < 3 {
        return Err(invalid(format!(
            "{what}: expected an N × C array with C ≥ 3 (x, y, z, ...), found {} columns",
            c
        )));
    }
    Ok(a)
}

/// The library's scan of an `N × C` row-major array: x, y, z, and intensity from column 3 (0 where
/// there is none); an error names the first point that is not finite.
pub fn scan_of(rows: &[f32], c: usize, what: &str) -> PyResult<Scan> {
    let n = rows.len() / c;
    let (mut x, mut y, mut z) = (vec![0f32; n], vec![0f32; n], vec![0f32; n]);
    let mut intensity = vec![0f32; n];
    // one pass over the rows; x, y, z (and intensity) checked finite on the way, branch-free
    let mut finite = true;
    let columns = x
        .iter_mut()
        .zip(&mut y)
        .zip(z.iter_mut().zip(&mut intensity));
    for (r, ((x, y), (z, i))) in rows.chunks_exact(c).zip(columns) {
        (*x, *y, *z) = (r[0], r[1], r[2]);
        *i = if c > 3 { r[3] } else { 0.0 };
        finite &= x.is_finite() & y.is_finite() & z.is_finite() & i.is_finite();
    }
    let s = Scan {
        x,
        y,
        z,
        intensity,
        ring: None,
        time: None,
        labels: None,
    };
    if !finite {
        if let Some((i, column)) = s.first_non_finite() {
            return Err(invalid(format!(
                "{what}: point {i} has {} {column} that is not finite",
                if column.starts_with(['a', 'e', 'i', 'o', 'u']) {
                    "an"
                } else {
                    "a"
                }
            )));
        }
    }
    Ok(s)
}

/// Scans of A's and B's rows, made side by side on the pool when they are large.
pub fn scans_of(a: (&[f32], usize), b: (&[f32], usize)) -> PyResult<(Scan, Scan)> {
    const PARALLEL: usize = 1 << 16;
    if a.0.len() + b.0.len() < PARALLEL {
        return Ok((
            scan_of(a.0, a.1, "points_a")?,
            scan_of(b.0, b.1, "points_b")?,
        ));
    }
    let (sa, sb) = crate::pool::install(|| {
        rayon::join(
            || scan_of(a.0, a.1, "points_a"),
            || scan_of(b.0, b.1, "points_b"),
        )
    });
    Ok((sa?, sb?))
}

/// A one-dimensional integer array of any of numpy's integer types, borrowed.
pub enum Ints<'py> {
    U8(PyReadonlyArray1<'py, u8>),
    U16(PyReadonlyArray1<'py, u16>),
    U32(PyReadonlyArray1<'py, u32>),
    U64(PyReadonlyArray1<'py, u64>),
    I8(PyReadonlyArray1<'py, i8>),
    I16(PyReadonlyArray1<'py, i16>),
    I32(PyReadonlyArray1<'py, i32>),
    I64(PyReadonlyArray1<'py, i64>),
}

/// Runs `$body` with `$a` bound to the slice of whichever integer type `$ints` holds, and `$t`
/// naming that type.
macro_rules! with_ints {
    ($ints:expr, |$a:ident: $t:ident| $body:expr) => {
        match $ints {
            crate::arrays::Ints::U8(x) => {
                #[allow(dead_code)]
                type $t = u8;
                let $a = x.as_slice()?;
                $body
            }
            crate::arrays::Ints::U16(x) => {
                #[allow(dead_code)]
                type $t = u16;
                let $a = x.as_slice()?;
                $body
            }
            crate::arrays::Ints::U32(x) => {
                #[allow(dead_code)]
                type $t = u32;
                let $a = x.as_slice()?;
                $body
            }
            crate::arrays::Ints::U64(x) => {
                #[allow(dead_code)]
                type $t = u64;
                let $a = x.as_slice()?;
                $body
            }
            crate::arrays::Ints::I8(x) => {
                #[allow(dead_code)]
                type $t = i8;
                let $a = x.as_slice()?;
                $body
            }
            crate::arrays::Ints::I16(x) => {
                #[allow(dead_code)]
                type $t = i16;
                let $a = x.as_slice()?;
                $body
            }
            crate::arrays::Ints::I32(x) => {
                #[allow(dead_code)]
                type $t = i32;
                let $a = x.as_slice()?;
                $body
            }
            crate::arrays::Ints::I64(x) => {
                #[allow(dead_code)]
                type $t = i64;
                let $a = x.as_slice()?;
                $body
            }
        }
    };
}
pub(crate) use with_ints;

impl<'py> Ints<'py> {
    /// An integer array of `n` values (any numpy integer dtype; other objects through
    /// `numpy.ascontiguousarray`, which must give integers).
    pub fn of(obj: &Bound<'py, PyAny>, n: Option<usize>, what: &str) -> PyResult<Ints<'py>> {
        let ints = match Self::cast(obj) {
            Some(i) => i,
            None => {
                let np = numpy(obj.py())?;
                let mut arr = np
                    .call_method1("ascontiguousarray", (obj,))
                    .map_err(|e| invalid(format!("{what}: not an array ({e})")))?;
                // booleans as uint8, integers of the other byte order as native ones
                let dtype = arr.getattr("dtype")?;
                let kind: String = dtype.getattr("kind")?.extract()?;
                if kind == "b" {
                    arr = arr.call_method1("view", ("uint8",))?;
                } else if (kind == "i" || kind == "u")
                    && !dtype.getattr("isnative")?.extract::<bool>()?
                {
                    arr =
                        arr.call_method1("astype", (dtype.call_method1("newbyteorder", ("=",))?,))?;
                }
                Self::cast(&arr).ok_or_else(|| {
                    let dtype = arr
                        .getattr("dtype")
                        .map(|d| d.to_string())
                        .unwrap_or_default();
                    let ndim = arr.getattr("ndim").map(|d| d.to_string()).unwrap_or_default();
                    invalid(format!(
                        "{what}: expected a one-dimensional array of integers, found {ndim} dimension(s) of {dtype}"
                    ))
                })?
            }
        };
        if let Some(n) = n {
            if ints.len() != n {
                return Err(invalid(format!(
                    "{what}: {} values for {n} points",
                    ints.len()
                )));
            }
        }
        Ok(ints)
    }

    fn cast(obj: &Bound<'py, PyAny>) -> Option<Ints<'py>> {
        fn one<'py, T: Element>(obj: &Bound<'py, PyAny>) -> Option<PyReadonlyArray1<'py, T>> {
            obj.cast::<PyArray1<T>>()
                .ok()
                .filter(|a| a.is_c_contiguous())
                .map(|a| a.readonly())
        }
        Some(if let Some(a) = one::<u8>(obj) {
            Ints::U8(a)
        } else if let Some(a) = one::<u16>(obj) {
            Ints::U16(a)
        } else if let Some(a) = one::<u32>(obj) {
            Ints::U32(a)
        } else if let Some(a) = one::<u64>(obj) {
            Ints::U64(a)
        } else if let Some(a) = one::<i8>(obj) {
            Ints::I8(a)
        } else if let Some(a) = one::<i16>(obj) {
            Ints::I16(a)
        } else if let Some(a) = one::<i32>(obj) {
            Ints::I32(a)
        } else if let Some(a) = one::<i64>(obj) {
            Ints::I64(a)
        } else {
            return None;
        })
    }

    /// The number of values.
    pub fn len(&self) -> usize {
        match self {
            Ints::U8(a) => a.len(),
            Ints::U16(a) => a.len(),
            Ints::U32(a) => a.len(),
            Ints::U64(a) => a.len(),
            Ints::I8(a) => a.len(),
            Ints::I16(a) => a.len(),
            Ints::I32(a) => a.len(),
            Ints::I64(a) => a.len(),
        }
    }

    /// The array as a Python object (to convert another array to its dtype).
    pub fn object(&self) -> Bound<'py, PyAny> {
        match self {
            Ints::U8(a) => a.as_any().clone(),
            Ints::U16(a) => a.as_any().clone(),
            Ints::U32(a) => a.as_any().clone(),
            Ints::U64(a) => a.as_any().clone(),
            Ints::I8(a) => a.as_any().clone(),
            Ints::I16(a) => a.as_any().clone(),
            Ints::I32(a) => a.as_any().clone(),
            Ints::I64(a) => a.as_any().clone(),
        }
    }

    /// The values as i64 (u64 values above i64::MAX as i64::MAX).
    pub fn to_i64_saturating(&self) -> PyResult<Vec<i64>> {
        with_ints!(self, |a: T| Ok(a
            .iter()
            .map(|&v| i64::try_from(v).unwrap_or(i64::MAX))
            .collect()))
    }

    /// The values as u32 where they fit; others (negative, too large) as `u32::MAX`.
    pub fn to_u32_saturating(&self) -> PyResult<Vec<u32>> {
        with_ints!(self, |a: T| Ok(a
            .iter()
            .map(|&v| u32::try_from(v).unwrap_or(u32::MAX))
            .collect()))
    }

    /// The values as u8 class indices below `limit`, or an error naming the first that is not.
    pub fn to_classes(&self, limit: usize, what: &str) -> PyResult<Vec<u8>> {
        with_ints!(self, |a: T| {
            let mut out = Vec::with_capacity(a.len());
            for (i, &v) in a.iter().enumerate() {
                match u8::try_from(v).ok().filter(|&c| (c as usize) < limit) {
                    Some(c) => out.push(c),
                    None => {
                        return Err(invalid(format!(
                            "{what}: value {v} at {i} is not a class index 0..{}",
                            limit - 1
                        )))
                    }
                }
            }
            Ok(out)
        })
    }
}

/// `values` into a numpy array (its buffer moved, not copied).
pub fn vec1<T: Element>(py: Python<'_>, values: Vec<T>) -> Bound<'_, PyArray1<T>> {
    values.into_pyarray(py)
}

/// A row-major `rows × cols` buffer into a numpy array (moved, not copied).
pub fn vec2<T: Element>(py: Python<'_>, values: Vec<T>, cols: usize) -> Bound<'_, PyArray2<T>> {
    let rows = values.len().checked_div(cols).unwrap_or(0);
    ndarray::Array2::from_shape_vec((rows, cols), values)
        .expect("rows × cols values")
        .into_pyarray(py)
}

/// A non-negative integer argument (a size, a count, a seed). PyO3's own conversion of a negative
/// or too large value raises a bare `OverflowError`; this one raises a `TypeError`, which PyO3
/// prefixes with the argument's name (`argument 'height': expected an integer from 0 to ...`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Unsigned<T>(pub T);

macro_rules! unsigned {
    ($($t:ty),*) => {$(
        impl<'a, 'py> FromPyObject<'a, 'py> for Unsigned<$t> {
            type Error = PyErr;
            fn extract(obj: Borrowed<'a, 'py, PyAny>) -> PyResult<Self> {
                obj.extract::<$t>().map(Unsigned).map_err(|_| {
                    let shown = obj.repr().map(|r| r.to_string()).unwrap_or_default();
                    PyTypeError::new_err(format!(
                        "expected an integer from 0 to {}, not {shown}",
                        <$t>::MAX
                    ))
                })
            }
        }
    )*};
}
unsigned!(u8, u32, u64, usize);

/// The value of an optional [`Unsigned`] argument.
pub fn opt<T>(v: Option<Unsigned<T>>) -> Option<T> {
    v.map(|u| u.0)
}

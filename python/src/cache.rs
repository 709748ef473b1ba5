//! `lasermix.Cache`: convert's cache read from Python. The manifest is read and checked by the
//! library (`output::cache::reader`), a scan's folder is found through it (and must lie inside
//! the cache), and each `.npy` array comes back as a read-only numpy array over a map of its file:
//! no copy (`arr.flags.owndata` is False), the map kept alive by the array. A header whose dtype,
//! order or size is not the cache contract's is refused, naming the file.

use crate::errors::{invalid, OrRaise};
use lasermix::input::formats::npy;
use lasermix::output::cache::files;
use numpy::ndarray::{ArrayViewD, IxDyn};
use numpy::{Element, PyArray};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyTuple};
use std::path::{Path, PathBuf};

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyCache>()?;
    m.add_class::<Mapped>()?;
    Ok(())
}

/// A file's read-only map: the owner (numpy's `base`) of the arrays viewing it.
#[pyclass(name = "_Mapped", module = "lasermix", frozen)]
pub struct Mapped {
    map: memmap2::Mmap,
}

/// A cache written by `lasermix convert`: `len(cache)`, `cache.ids`, `cache[i]` or
/// `cache["00/000000"]` → a dict of its arrays (memory-mapped) with `id` and `meta`; a
/// map-style `torch.utils.data.Dataset` as it is.
#[pyclass(name = "Cache", module = "lasermix", frozen)]
pub struct PyCache {
    cache: lasermix::Cache,
}

/// The arrays of a scan folder: the file, the key it gets, its dtype and rank.
const ARRAYS: [(&str, &str, Dtype, usize); 8] = [
    (files::RANGE, "range", Dtype::F32, 3),
    (files::RANGE_INDEX, "range_index", Dtype::I32, 2),
    (files::POINT_PIXEL, "point_pixel", Dtype::I32, 2),
    (files::RANGE_LABEL, "range_label", Dtype::U8, 2),
    (files::POINT_LABEL, "point_label", Dtype::U8, 1),
    (files::VOXEL_COORD, "voxel_coord", Dtype::I32, 2),
    (files::VOXEL_CELLS, "voxel_cells", Dtype::I32, 2),
    (files::VOXEL_LABEL, "voxel_label", Dtype::U8, 1),
];

#[derive(Clone, Copy)]
enum Dtype {
    F32,
    I32,
    U8,
}

impl Dtype {
    fn descr(self) -> &'static str {
        match self {
            Dtype::F32 => "<f4",
            Dtype::I32 => "<i4",
            Dtype::U8 => "|u1",
        }
    }
    fn size(self) -> usize {
        match self {
            Dtype::F32 | Dtype::I32 => 4,
            Dtype::U8 => 1,
        }
    }
}

/// The array of one `.npy` file, viewing its map.
fn mapped_array<'py>(
    py: Python<'py>,
    path: &Path,
    dtype: Dtype,
    rank: usize,
) -> PyResult<Bound<'py, PyAny>> {
    let file = std::fs::File::open(path)
        .map_err(|e| crate::errors::to_py(lasermix::Error::io(path, e)))?;
    // SAFETY: a read-only map; the cache's files are replaced by rename, never rewritten in place
    let map = unsafe { memmap2::Mmap::map(&file) }
        .map_err(|e| crate::errors::to_py(lasermix::Error::io(path, e)))?;
    let head = npy::parse_header(path, &map).or_raise()?;
    let bad = |m: String| invalid(format!("{}: {m}", path.display()));
    if head.descr != dtype.descr() {
        return Err(bad(format!(
            "dtype {:?}, the cache's is {:?}",
            head.descr,
            dtype.descr()
        )));
    }
    if head.shape.len() != rank {
        return Err(bad(format!(
            "shape {:?}, the cache's has {rank} dimensions",
            head.shape
        )));
    }
    let header = String::from_utf8_lossy(&map[..head.data_offset.min(map.len())]);
    if header.contains("'fortran_order': True") {
        return Err(bad(
            "a Fortran-ordered array; the cache's are C-ordered".into()
        ));
    }
    let count = head.shape.iter().try_fold(1usize, |p, &d| p.checked_mul(d));
    let bytes = count.and_then(|c| c.checked_mul(dtype.size()));
    if bytes != Some(map.len().saturating_sub(head.data_offset)) || head.data_offset > map.len() {
        return Err(bad(format!(
            "shape {:?} does not match the file's {} bytes of data",
            head.shape,
            map.len().saturating_sub(head.data_offset)
        )));
    }
    if head.data_offset % dtype.size() != 0 {
        return Err(bad("data not aligned to its dtype".into()));
    }
    let (offset, shape) = (head.data_offset, head.shape);
    let owner = Bound::new(py, Mapped { map })?;
    let data = &owner.get().map[offset..];
    let arr = match dtype {
        Dtype::F32 => view::<f32>(py, data, &shape, &owner),
        Dtype::I32 => view::<i32>(py, data, &shape, &owner),
        Dtype::U8 => view::<u8>(py, data, &shape, &owner),
    }?;
    let kwargs = PyDict::new(py);
    kwargs.set_item("write", false)?;
    arr.call_method("setflags", (), Some(&kwargs))?;
    Ok(arr)
}

fn view<'py, T: Element>(
    py: Python<'py>,
    data: &[u8],
    shape: &[usize],
    owner: &Bound<'py, Mapped>,
) -> PyResult<Bound<'py, PyAny>> {
    let n = data.len() / std::mem::size_of::<T>();
    if data.as_ptr().align_offset(std::mem::align_of::<T>()) != 0 {
        return Err(invalid("an array's data are not aligned to its dtype"));
    }
    // SAFETY: aligned (checked), `n` whole elements inside the map, which `owner` keeps alive for
    // as long as the array (its base) lives; every bit pattern is a valid f32, i32 or u8
    let values = unsafe { std::slice::from_raw_parts(data.as_ptr().cast::<T>(), n) };
    let view = ArrayViewD::from_shape(IxDyn(shape), values)
        .map_err(|e| invalid(format!("an array's shape: {e}")))?;
    // SAFETY: the array views memory owned by `owner`, which becomes its base object
    let arr = unsafe { PyArray::<T, IxDyn>::borrow_from_array(&view, owner.clone().into_any()) };
    let _ = py;
    Ok(arr.into_any())
}

/// A serialisable value as a Python object, through `json`.
fn to_python<'py>(py: Python<'py>, value: &impl serde::Serialize) -> PyResult<Bound<'py, PyAny>> {
    let text = serde_json::to_string(value).map_err(|e| invalid(e.to_string()))?;
    py.import("json")?.call_method1("loads", (text,))
}

#[pymethods]
impl PyCache {
    #[new]
    fn new(py: Python<'_>, path: PathBuf) -> PyResult<Self> {
        lasermix::output::unfinished::check(&path).or_raise()?;
        let cache = py.detach(|| lasermix::Cache::open(&path)).or_raise()?;
        Ok(PyCache { cache })
    }

    fn __len__(&self) -> usize {
        self.cache.manifest().scans.len()
    }

    /// What the cache lacks, as text: each scan that failed when it was written, and each source
    /// file read in part or not at all (a damaged recording), whose lost scans have no id.
    #[getter]
    fn problems(&self) -> Vec<String> {
        let losses = self.cache.manifest().losses();
        losses.iter().map(ToString::to_string).collect()
    }

    /// The scans' ids, in the manifest's order.
    #[getter]
    fn ids(&self) -> Vec<String> {
        self.cache
            .manifest()
            .scans
            .iter()
            .map(|s| s.id.clone())
            .collect()
    }

    /// The parameters the cache was made with (the manifest's `params`).
    #[getter]
    fn params<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        to_python(py, self.cache.params())
    }

    /// The class index of ignore (and of empty pixels) in the label arrays.
    #[getter]
    fn ignore_index(&self) -> u8 {
        self.cache.ignore_index()
    }

    /// The cache folder.
    #[getter]
    fn root(&self) -> PathBuf {
        self.cache.root().to_path_buf()
    }

    fn __getitem__<'py>(
        &self,
        py: Python<'py>,
        key: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let scans = &self.cache.manifest().scans;
        let entry = crate::keys::scan_key(key, scans, "cache", |id| {
            self.cache.find(&lasermix::input::lists::parse_line(id))
        })?;
        let scan = self.cache.complete_scan(&entry.id).or_raise()?;
        let out = PyDict::new(py);
        for (name, key, dtype, rank) in ARRAYS {
            if std::fs::symlink_metadata(scan.dir.join(name)).is_err() {
                continue;
            }
            let path = scan.file(name).or_raise()?;
            out.set_item(key, mapped_array(py, &path, dtype, rank)?)?;
        }
        out.set_item("id", &entry.id)?;
        out.set_item("meta", to_python(py, entry)?)?;
        Ok(out)
    }

    /// Pickling (a DataLoader's `spawn` workers): the cache is opened again from its folder.
    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyTuple>> {
        let py = slf.py();
        // absolute: a script may change directory after opening, a worker start in another
        let root = crate::dataset::absolute(slf.get().cache.root());
        PyTuple::new(
            py,
            [
                slf.get_type().into_any(),
                PyTuple::new(py, [root])?.into_any(),
            ],
        )
    }

    fn __repr__(&self) -> String {
        format!(
            "Cache(root={:?}, scans={})",
            self.cache.root(),
            self.__len__()
        )
    }
}

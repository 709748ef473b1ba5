//! `lasermix.open`: a dataset (SemanticKITTI, ScribbleKITTI, nuScenes-lidarseg, MCAP) opened and
//! listed by the library, its scans loaded one at a time as numpy arrays. The sensor and the
//! range image it decides are the library's (`input::sensor::detect`), surveyed in parallel on
//! this process's pool for recordings.

use crate::arrays::{vec1, vec2};
use crate::errors::{invalid, OrRaise};
use lasermix::input::sensor::Decided;
use lasermix::{Dataset, LoadOptions, OpenOptions};
use numpy::{PyArray1, PyArray2};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyTuple};
use std::path::PathBuf;
use std::sync::{Arc, OnceLock};

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyDataset>()?;
    m.add_class::<PyScan>()?;
    m.add_function(wrap_pyfunction!(open, m)?)?;
    Ok(())
}

/// A dataset opened for reading: `len(ds)`, `ds.ids`, `ds[i]` or `ds["00/000000"]`.
#[pyclass(name = "Dataset", module = "lasermix", frozen)]
pub struct PyDataset {
    ds: Arc<Dataset>,
    load: LoadOptions,
    /// a scan by id, sample token or `.pcd.bin` name, as a list names it
    resolver: lasermix::input::lists::Resolver,
    sensor: Option<lasermix::input::sensor::Choice>,
    /// the keyword arguments it was opened with, to pickle it as `open(root, **options)`
    options: Vec<(&'static str, Option<String>)>,
    flags: (bool, bool),
    topics: Option<Vec<String>>,
    decided: OnceLock<Result<Decided, String>>,
}

/// One scan: `points` (N × 4 float32: x, y, z, intensity), `labels` (uint32 raw ids, or None),
/// `ring` (uint16, or None), `id`, and the `sensor` the dataset's range image is made for.
#[pyclass(name = "Scan", module = "lasermix", frozen)]
pub struct PyScan {
    /// N × 4 float32: x, y, z, intensity
    #[pyo3(get)]
    points: Py<PyArray2<f32>>,
    /// uint32 raw label ids (semantic in the low 16 bits, instance above), or None
    #[pyo3(get)]
    labels: Option<Py<PyArray1<u32>>>,
    /// uint16 beam index of every point, or None
    #[pyo3(get)]
    ring: Option<Py<PyArray1<u16>>>,
    /// the scan's id (`00/000000`, a nuScenes sample_data token, `topic/index`)
    #[pyo3(get)]
    id: String,
    /// the sensor preset's name (`os1-64`, …) or `measured`; None where the dataset's own preset applies
    #[pyo3(get)]
    sensor: Option<String>,
}

#[pymethods]
impl PyScan {
    fn __len__(&self, py: Python<'_>) -> usize {
        use numpy::PyUntypedArrayMethods;
        self.points.bind(py).shape()[0]
    }
    /// Pickling (a scan returned by a DataLoader worker).
    fn __reduce__<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyTuple>> {
        let restore = py.import("lasermix")?.getattr("_restore_scan")?;
        let state = (
            self.points.clone_ref(py),
            self.labels.as_ref().map(|l| l.clone_ref(py)),
            self.ring.as_ref().map(|r| r.clone_ref(py)),
            self.id.clone(),
            self.sensor.clone(),
        );
        PyTuple::new(py, [restore, state.into_pyobject(py)?.into_any()])
    }

    #[staticmethod]
    fn _from(
        points: Py<PyArray2<f32>>,
        labels: Option<Py<PyArray1<u32>>>,
        ring: Option<Py<PyArray1<u16>>>,
        id: String,
        sensor: Option<String>,
    ) -> PyScan {
        PyScan {
            points,
            labels,
            ring,
            id,
            sensor,
        }
    }

    fn __repr__(&self, py: Python<'_>) -> String {
        format!(
            "Scan(id={:?}, points={}, labeled={}, ring={})",
            self.id,
            self.__len__(py),
            self.labels.is_some(),
            self.ring.is_some()
        )
    }
}

fn kind_arg(kind: Option<&str>) -> PyResult<Option<lasermix::Kind>> {
    kind.map(crate::project::kind).transpose()
}

/// Opens a dataset: a SemanticKITTI or ScribbleKITTI root, a nuScenes dataroot, or an MCAP
/// recording (a file or a folder of them); the kind is detected unless given. `sensor` is as
/// `--sensor`: a preset's name, a sensor file, or `auto` (measured from the scans).
#[pyfunction]
#[pyo3(signature = (root, *, kind=None, label_dir=None, version=None, topics=None, label_config=None, drop_invalid=false, follow_symlinks=false, sensor=None))]
#[allow(clippy::too_many_arguments)]
fn open(
    py: Python<'_>,
    root: PathBuf,
    kind: Option<&str>,
    label_dir: Option<String>,
    version: Option<String>,
    topics: Option<Vec<String>>,
    label_config: Option<PathBuf>,
    drop_invalid: bool,
    follow_symlinks: bool,
    sensor: Option<&str>,
) -> PyResult<PyDataset> {
    let options = vec![
        ("kind", kind.map(str::to_string)),
        ("label_dir", label_dir.clone()),
        ("version", version.clone()),
        ("sensor", sensor.map(str::to_string)),
        // absolute, as the root is pickled: a worker may start in another directory
        (
            "label_config",
            label_config
                .as_ref()
                .map(|p| std::path::absolute(p).unwrap_or_else(|_| p.clone()))
                .map(|p| p.display().to_string()),
        ),
    ];
    let topics_given = topics.clone();
    let sensor = sensor
        .map(|s| lasermix::input::sensor::choice(s).map_err(|e| invalid(format!("sensor: {e}"))))
        .transpose()?;
    let opts = OpenOptions {
        kind: kind_arg(kind)?,
        label_dir,
        version,
        topics: topics.unwrap_or_default(),
        label_config,
        max_record_bytes: None,
        follow_symlinks,
    };
    // scans a mix or synth is writing, stopped writing or has not merged: refused, as the
    // command line refuses them
    lasermix::output::unfinished::check(&root).or_raise()?;
    let ds = py.detach(|| crate::pool::install(|| Dataset::open(&root, &opts)));
    // a convert cache is no dataset: lasermix.Cache reads it
    if let Err(lasermix::Error::NotADataset { .. }) = &ds {
        if lasermix::output::cache::describe::is_cache(&root) && root.join("scans").is_dir() {
            return Err(invalid(format!(
                "{}: a lasermix cache, not a dataset: read it with lasermix.Cache({:?}), or \
                 open the dataset it was converted from",
                root.display(),
                root.display().to_string()
            )));
        }
    }
    let ds = ds.or_raise()?;
    let resolver = lasermix::input::lists::Resolver::new(&ds);
    Ok(PyDataset {
        ds: Arc::new(ds),
        load: LoadOptions {
            drop_invalid,
            max_record_bytes: None,
        },
        resolver,
        sensor,
        options,
        topics: topics_given,
        flags: (drop_invalid, follow_symlinks),
        decided: OnceLock::new(),
    })
}

impl PyDataset {
    /// The sensor and range image, decided once (surveying a recording's scans in parallel).
    /// The survey runs without the GIL and outside the cell: a thread blocked in `get_or_init`
    /// while holding the GIL would wait forever for the one that surveys, which needs the GIL
    /// back (the hang of the trial of 2026-12-24). Threads that race survey alike; the first
    /// result is kept.
    fn decided(&self, py: Python<'_>) -> PyResult<&Decided> {
        let d = match self.decided.get() {
            Some(d) => d,
            None => {
                let fresh = py.detach(|| {
                    crate::pool::install(|| {
                        lasermix::input::sensor::detect(&self.ds, self.sensor.clone(), self.load, 4)
                            .map_err(|e| e.to_string())
                    })
                });
                // the closure only moves the value: no thread waits here on one that waits for
                // the GIL
                self.decided.get_or_init(|| fresh)
            }
        };
        d.as_ref().map_err(|e| crate::errors::input(e.clone()))
    }
}

#[pymethods]
impl PyDataset {
    fn __len__(&self) -> usize {
        self.ds.scans.len()
    }

    /// The scans' ids, in the dataset's order.
    #[getter]
    fn ids(&self) -> Vec<String> {
        self.ds.scans.iter().map(|s| s.id.clone()).collect()
    }

    /// The dataset kind: `semantickitti`, `scribblekitti`, `nuscenes` or `mcap`.
    #[getter]
    fn kind(&self) -> &'static str {
        self.ds.kind.name()
    }

    /// The root, as given.
    #[getter]
    fn root(&self) -> PathBuf {
        self.ds.root.clone()
    }

    /// How the range image was chosen (`the semantickitti preset`, `the sensor surveyed: …`).
    #[getter]
    fn sensor(&self, py: Python<'_>) -> PyResult<String> {
        Ok(self.decided(py)?.how.to_string())
    }

    /// LaserMix's pitch range (up, down) in degrees for this dataset, as `mix` takes it without
    /// `--pitch`: the sensor's FOV where a sensor decided the image, else the dataset's preset.
    /// Give it as `lasermix(..., pitch=ds.pitch)` for the bytes `mix` writes.
    #[getter]
    fn pitch(&self, py: Python<'_>) -> PyResult<(f64, f64)> {
        let (down, up) = self.decided(py)?.pitch(self.ds.source.scans);
        Ok((up, down))
    }

    /// The range image `convert` makes for this dataset: the keyword arguments of `range_image`.
    #[getter]
    fn range<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let r = self.decided(py)?.range;
        let d = PyDict::new(py);
        d.set_item("height", r.height)?;
        d.set_item("width", r.width)?;
        d.set_item("fov", (r.fov_up, r.fov_down))?;
        d.set_item(
            "rows",
            match r.rows {
                lasermix::Rows::Inclination => "inclination",
                lasermix::Rows::Ring => "ring",
            },
        )?;
        d.set_item("ring_order", r.ring_order.name())?;
        Ok(d)
    }

    /// The class indices of raw label ids (as `Scan.labels` holds them) under the dataset's label
    /// map: 0 = ignore and 1..C, or with `indexing="mmdet3d"` 0..C − 1 and ignore = C. An id the
    /// map does not know is an error naming it.
    #[pyo3(signature = (labels, *, indexing="ignore0"))]
    fn classes<'py>(
        &self,
        py: Python<'py>,
        labels: &Bound<'py, PyAny>,
        indexing: &str,
    ) -> PyResult<Bound<'py, PyArray1<u8>>> {
        use lasermix::input::labels::ClassIndexing;
        let indexing = match indexing {
            "ignore0" => ClassIndexing::Ignore0,
            "mmdet3d" => ClassIndexing::Mmdet3d,
            _ => {
                return Err(invalid(format!(
                    "indexing={indexing:?}: \"ignore0\" (0 = ignore) or \"mmdet3d\" (ignore = C)"
                )))
            }
        };
        let raw = crate::arrays::Ints::of(labels, None, "labels")?;
        let raw = crate::arrays::with_ints!(&raw, |a: T| a
            .iter()
            .map(|&v| u32::try_from(v)
                .map_err(|_| invalid(format!("labels: {v} is not a label id"))))
            .collect::<PyResult<Vec<u32>>>())?;
        let map = &self.ds.label_map;
        let root = self.ds.root.clone();
        let classes = py
            .detach(|| {
                map.map_labels(&raw, &root, ClassIndexing::Ignore0)
                    .map(|c| {
                        c.iter()
                            .map(|&c| map.index(c, indexing))
                            .collect::<Vec<u8>>()
                    })
            })
            .or_raise()?;
        Ok(vec1(py, classes))
    }

    /// The class names of the dataset's label map (index 0 is ignore).
    #[getter]
    fn class_names(&self) -> Vec<String> {
        self.ds.label_map.class_names.clone()
    }

    /// Problems found while listing (scans left out, files without a partner, recordings damaged
    /// past their data section, which lose no scan), as text.
    #[getter]
    fn problems(&self) -> Vec<String> {
        let mut p = self.ds.problems.clone();
        p.extend(self.ds.failed.iter().map(|f| f.to_string()));
        p.extend(self.ds.summary_damage.iter().cloned());
        p
    }

    fn __getitem__(&self, py: Python<'_>, key: &Bound<'_, PyAny>) -> PyResult<PyScan> {
        let scans = &self.ds.scans;
        let r = crate::keys::scan_key(key, scans, "dataset", |id| {
            let entry = lasermix::input::lists::parse_line(id);
            self.resolver.find(&entry).map(|i| &scans[i])
        })?;
        let sensor = self.decided(py)?.sensor.as_ref().map(|s| s.name.clone());
        let loaded = py.detach(|| self.ds.load(r, self.load)).or_raise()?;
        let s = loaded.scan;
        let n = s.len();
        let mut rows = Vec::with_capacity(4 * n);
        for k in 0..n {
            rows.extend_from_slice(&[s.x[k], s.y[k], s.z[k], s.intensity[k]]);
        }
        Ok(PyScan {
            points: vec2(py, rows, 4).unbind(),
            labels: s.labels.map(|l| vec1(py, l).unbind()),
            ring: s.ring.map(|r| vec1(py, r).unbind()),
            id: r.id.clone(),
            sensor,
        })
    }

    /// Pickling (a DataLoader's `spawn` workers): the dataset is opened again from its root with
    /// the same options, the paths made absolute (a script may change directory after opening,
    /// and a worker may start in another).
    fn __reduce__<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyTuple>> {
        let kwargs = PyDict::new(py);
        for (k, v) in &self.options {
            kwargs.set_item(k, v)?;
        }
        kwargs.set_item("topics", &self.topics)?;
        kwargs.set_item("drop_invalid", self.flags.0)?;
        kwargs.set_item("follow_symlinks", self.flags.1)?;
        let open = py.import("lasermix._native")?.getattr("open")?;
        let reopen = py
            .import("functools")?
            .getattr("partial")?
            .call((open,), Some(&kwargs))?;
        PyTuple::new(
            py,
            [
                reopen,
                PyTuple::new(py, [absolute(&self.ds.root)])?.into_any(),
            ],
        )
    }

    fn __repr__(&self) -> String {
        format!(
            "Dataset(kind={:?}, root={:?}, scans={})",
            self.ds.kind.name(),
            self.ds.root,
            self.ds.scans.len()
        )
    }
}

/// `path` made absolute against the current directory, as pickles record paths.
pub(crate) fn absolute(path: &std::path::Path) -> PathBuf {
    std::path::absolute(path).unwrap_or_else(|_| path.to_path_buf())
}

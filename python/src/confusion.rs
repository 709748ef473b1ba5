//! `lasermix.Confusion`: scoring inside a validation loop. Predictions and ground truth are added
//! as class indices as a model outputs them, matrices from workers or ranks are added together,
//! and `result()` is the object `lasermix eval --json` prints, computed by the library's
//! `eval::report` from the integer matrix: exact to the benchmark's reference as `eval` is.

use crate::arrays::{numpy, Ints, Unsigned};
use crate::errors::invalid;
use lasermix::eval::report::Record;
use lasermix::eval::run::Tally;
use lasermix::Protocol;
use pyo3::prelude::*;
use pyo3::types::PyTuple;
use std::sync::Mutex;

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyConfusion>()?;
    Ok(())
}

/// A confusion matrix under a benchmark's protocol. Threads may share one: a batch is counted
/// without the GIL into a matrix of its own, then added under the matrix's lock.
#[pyclass(name = "Confusion", module = "lasermix", frozen)]
pub struct PyConfusion {
    protocol: Protocol,
    names: Vec<String>,
    ignore_index: u32,
    tally: Mutex<Tally>,
}

fn protocol(name: &str) -> PyResult<Protocol> {
    [
        Protocol::SemanticKitti,
        Protocol::NuScenes,
        Protocol::Mmdet3d,
    ]
    .into_iter()
    .find(|p| p.name() == name)
    .ok_or_else(|| {
        invalid(format!(
            "protocol={name:?}: \"semantickitti\", \"nuscenes\" or \"mmdet3d\""
        ))
    })
}

impl PyConfusion {
    /// The counts so far (a copy, taken under the lock).
    fn snapshot(&self) -> Tally {
        self.tally.lock().unwrap_or_else(|e| e.into_inner()).clone()
    }

    /// A matrix of the same protocol and classes holding `tally`.
    fn with(&self, tally: Tally) -> PyConfusion {
        PyConfusion {
            protocol: self.protocol,
            names: self.names.clone(),
            ignore_index: self.ignore_index,
            tally: Mutex::new(tally),
        }
    }

    /// Adds `other`'s counts (a snapshot of them: a matrix may be added to itself).
    fn add_tally(&self, other: &PyConfusion) -> PyResult<()> {
        if other.protocol != self.protocol
            || other.names != self.names
            || other.ignore_index != self.ignore_index
        {
            return Err(invalid(
                "the matrices differ in protocol, classes or ignore index: they do not add",
            ));
        }
        let theirs = other.snapshot();
        let mut mine = self.tally.lock().unwrap_or_else(|e| e.into_inner());
        let mut sum = mine.clone();
        if !sum.all.try_merge(&theirs.all) {
            return Err(invalid("the counts overflow"));
        }
        sum.scans += theirs.scans;
        sum.points += theirs.points;
        *mine = sum;
        Ok(())
    }

    /// The values of one array as lasermix's classes (0 = ignore, 1..C).
    fn class_indices(
        &self,
        obj: &Bound<'_, PyAny>,
        n: Option<usize>,
        what: &str,
    ) -> PyResult<Vec<u8>> {
        let py = obj.py();
        let flat = numpy(py)?.call_method1("ravel", (obj,))?;
        let ints = Ints::of(&flat, n, what)?;
        let c = self.names.len() as u32;
        let ignore = self.ignore_index;
        crate::arrays::with_ints!(&ints, |a: T| {
            let mut out = Vec::with_capacity(a.len());
            for (i, &v) in a.iter().enumerate() {
                let v = i64::try_from(v).unwrap_or(i64::MAX);
                let class = if ignore == 0 {
                    (0..=c as i64).contains(&v).then_some(v as u8)
                } else if v == ignore as i64 {
                    Some(0)
                } else {
                    (0..c as i64).contains(&v).then_some(v as u8 + 1)
                };
                match class {
                    Some(k) => out.push(k),
                    None => {
                        let expected = if ignore == 0 {
                            format!("0..{c} (0 = ignore)")
                        } else {
                            format!("0..{} or the ignore index {ignore}", c - 1)
                        };
                        return Err(invalid(format!(
                            "{what}: value {v} at {i} is not a class index {expected}"
                        )));
                    }
                }
            }
            Ok(out)
        })
    }
}

#[pymethods]
impl PyConfusion {
    /// A matrix for `classes` classes (a count, or their names; default: the protocol's
    /// dataset, 19 SemanticKITTI or 16 nuScenes classes). Indices are 0 = ignore, 1..C under
    /// `semantickitti` and `nuscenes`; 0..C − 1 with ignore = C under `mmdet3d` (its
    /// `ignore_index`, which `ignore_index` changes).
    #[new]
    #[pyo3(signature = (protocol="semantickitti", classes=None, *, ignore_index=None))]
    fn new(
        protocol: &str,
        classes: Option<&Bound<'_, PyAny>>,
        ignore_index: Option<Unsigned<u32>>,
    ) -> PyResult<Self> {
        let ignore_index = crate::arrays::opt(ignore_index);
        let protocol = self::protocol(protocol)?;
        let builtin = match protocol {
            Protocol::NuScenes => lasermix::LabelMap::nuscenes(),
            _ => lasermix::LabelMap::semantickitti(),
        };
        let default_names = || builtin.class_names[1..].to_vec();
        let names: Vec<String> = match classes {
            None => default_names(),
            Some(c) => match c.extract::<usize>() {
                Ok(n) if n == builtin.num_classes() => default_names(),
                Ok(n) => (1..=n).map(|k| format!("class {k}")).collect(),
                Err(_) => c.extract().map_err(|_| {
                    invalid("classes: the number of classes, or their names (ignore not counted)")
                })?,
            },
        };
        if names.is_empty() || names.len() > 254 {
            return Err(invalid(format!(
                "classes: {} classes; 1 to 254 are scored",
                names.len()
            )));
        }
        let ignore_index = ignore_index.unwrap_or(match protocol {
            Protocol::Mmdet3d => names.len() as u32,
            _ => 0,
        });
        if ignore_index != 0 && ignore_index < names.len() as u32 {
            return Err(invalid(format!(
                "ignore_index={ignore_index}: 0 (classes 1..C) or at least C = {} (classes 0..C − 1)",
                names.len()
            )));
        }
        let tally = Mutex::new(Tally::new(names.len(), false));
        Ok(PyConfusion {
            protocol,
            names,
            ignore_index,
            tally,
        })
    }

    /// Adds one batch: `pred` and `gt` of the same number of points (any shape, any integer
    /// dtype, numpy arrays or anything `numpy.asarray` takes).
    fn add(&self, py: Python<'_>, pred: &Bound<'_, PyAny>, gt: &Bound<'_, PyAny>) -> PyResult<()> {
        let gt = self.class_indices(gt, None, "gt")?;
        let pred = self.class_indices(pred, Some(gt.len()), "pred")?;
        let size = self.names.len();
        let batch = py.detach(|| {
            let mut c = lasermix::Confusion::new(size);
            c.add(&gt, &pred);
            c
        });
        let mut t = self.tally.lock().unwrap_or_else(|e| e.into_inner());
        if !t.all.try_merge(&batch) {
            return Err(invalid("the counts overflow"));
        }
        t.scans += 1;
        t.points += gt.len() as u64;
        Ok(())
    }

    /// Adds another matrix of the same protocol and classes (from a worker or a rank).
    fn merge(&self, other: &Bound<'_, PyConfusion>) -> PyResult<()> {
        self.add_tally(other.get())
    }

    fn __add__(&self, other: &Bound<'_, PyConfusion>) -> PyResult<PyConfusion> {
        let sum = self.with(self.snapshot());
        sum.add_tally(other.get())?;
        Ok(sum)
    }

    fn __iadd__(&self, other: &Bound<'_, PyConfusion>) -> PyResult<()> {
        self.add_tally(other.get())
    }

    /// The scores: the object `lasermix eval --json` prints (`protocol`, `scans`, `points`,
    /// `scored_points`, `classes`, `iou`, `miou`, `accuracy`, `confusion`, and `fw_iou` or
    /// `class_accuracy`).
    fn result<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let record = Record {
            protocol: self.protocol,
            classes: self.names.clone(),
            tally: self.snapshot(),
            failed: Vec::new(),
            list_missing: 0,
            parameters: serde_json::Value::Null,
            shard: None,
        };
        let mut report = record.report();
        if let Some(o) = report.as_object_mut() {
            o.remove("failed");
        }
        let text = serde_json::to_string(&report).map_err(|e| invalid(e.to_string()))?;
        py.import("json")?.call_method1("loads", (text,))
    }

    /// The (C + 1) × (C + 1) matrix, ground truth × prediction, in lasermix's indexing (0 = ignore).
    #[getter]
    fn counts<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let c = self.snapshot().all;
        Ok(crate::arrays::vec2(py, c.counts, c.size).into_any())
    }

    /// The protocol's name.
    #[getter]
    fn protocol(&self) -> &'static str {
        self.protocol.name()
    }

    /// The class names (ignore not counted).
    #[getter]
    fn classes(&self) -> Vec<String> {
        self.names.clone()
    }

    /// Pickling (to send a matrix from a DataLoader worker or a rank).
    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyTuple>> {
        let py = slf.py();
        let me = slf.get();
        let t = me.snapshot();
        let state = (
            me.protocol.name(),
            me.names.clone(),
            me.ignore_index,
            t.all.counts,
            t.scans,
            t.points,
        );
        let restore = py.import("lasermix")?.getattr("_restore_confusion")?;
        PyTuple::new(py, [restore, state.into_pyobject(py)?.into_any()])
    }

    #[staticmethod]
    fn _from_state(
        py: Python<'_>,
        protocol: &str,
        names: Vec<String>,
        ignore_index: u32,
        counts: Vec<u64>,
        scans: usize,
        points: u64,
    ) -> PyResult<PyConfusion> {
        let names_obj = names.into_pyobject(py)?.into_any();
        let c = PyConfusion::new(protocol, Some(&names_obj), Some(Unsigned(ignore_index)))?;
        {
            let mut t = c.tally.lock().unwrap_or_else(|e| e.into_inner());
            if counts.len() != t.all.counts.len() {
                return Err(invalid("a pickled matrix of the wrong size"));
            }
            t.all.counts = counts;
            t.scans = scans;
            t.points = points;
        }
        Ok(c)
    }

    fn __repr__(&self) -> String {
        format!(
            "Confusion(protocol={:?}, classes={}, points={})",
            self.protocol.name(),
            self.names.len(),
            self.snapshot().points
        )
    }
}

//! `lasermix.Confusion`: scoring inside a validation loop. Predictions and ground truth are added
//! as class indices as a model outputs them, matrices from workers or ranks are added together,
//! and `result()` is the object `lasermix eval --json` prints, computed by the library's
//! `eval::report` from the integer matrix: exact to the benchmark's reference as `eval` is.

use crate::arrays::{numpy, Ints};
use crate::errors::invalid;
use lasermix::eval::report::Record;
use lasermix::eval::run::Tally;
use lasermix::Protocol;
use pyo3::prelude::*;
use pyo3::types::PyTuple;

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyConfusion>()?;
    Ok(())
}

/// A confusion matrix under a benchmark's protocol.
#[pyclass(name = "Confusion", module = "lasermix")]
#[derive(Clone)]
pub struct PyConfusion {
    protocol: Protocol,
    names: Vec<String>,
    ignore_index: u32,
    tally: Tally,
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
        ignore_index: Option<u32>,
    ) -> PyResult<Self> {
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
        let tally = Tally::new(names.len(), false);
        Ok(PyConfusion {
            protocol,
            names,
            ignore_index,
            tally,
        })
    }

    /// Adds one batch: `pred` and `gt` of the same number of points (any shape, any integer
    /// dtype, numpy arrays or anything `numpy.asarray` takes).
    fn add(
        &mut self,
        py: Python<'_>,
        pred: &Bound<'_, PyAny>,
        gt: &Bound<'_, PyAny>,
    ) -> PyResult<()> {
        let gt = self.class_indices(gt, None, "gt")?;
        let pred = self.class_indices(pred, Some(gt.len()), "pred")?;
        let all = &mut self.tally.all;
        py.detach(|| all.add(&gt, &pred));
        self.tally.scans += 1;
        self.tally.points += gt.len() as u64;
        Ok(())
    }

    /// Adds another matrix of the same protocol and classes (from a worker or a rank).
    fn merge(&mut self, other: &PyConfusion) -> PyResult<()> {
        if other.protocol != self.protocol
            || other.names != self.names
            || other.ignore_index != self.ignore_index
        {
            return Err(invalid(
                "the matrices differ in protocol, classes or ignore index: they do not add",
            ));
        }
        if !self.tally.all.try_merge(&other.tally.all) {
            return Err(invalid("the counts overflow"));
        }
        self.tally.scans += other.tally.scans;
        self.tally.points += other.tally.points;
        Ok(())
    }

    fn __add__(&self, other: &PyConfusion) -> PyResult<PyConfusion> {
        let mut sum = self.clone();
        sum.merge(other)?;
        Ok(sum)
    }

    fn __iadd__(&mut self, other: &PyConfusion) -> PyResult<()> {
        self.merge(other)
    }

    /// The scores: the object `lasermix eval --json` prints (`miou`, `iou`, `accuracy`, ...).
    fn result<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let record = Record {
            protocol: self.protocol,
            classes: self.names.clone(),
            tally: self.tally.clone(),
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
        let c = &self.tally.all;
        Ok(crate::arrays::vec2(py, c.counts.clone(), c.size).into_any())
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
        let me = slf.borrow();
        let state = (
            me.protocol.name(),
            me.names.clone(),
            me.ignore_index,
            me.tally.all.counts.clone(),
            me.tally.scans,
            me.tally.points,
        );
        let restore = py.import("lasermix")?.getattr("_restore_confusion")?;
        PyTuple::new(py, [restore, state.into_pyobject(py)?.into_any()])
    }

    #[staticmethod]
    fn _from_state(
        protocol: &str,
        names: Vec<String>,
        ignore_index: u32,
        counts: Vec<u64>,
        scans: usize,
        points: u64,
    ) -> PyResult<PyConfusion> {
        let names_obj = Python::attach(|py| {
            names
                .clone()
                .into_pyobject(py)
                .map(|o| o.into_any().unbind())
        })?;
        let mut c = Python::attach(|py| {
            PyConfusion::new(protocol, Some(names_obj.bind(py)), Some(ignore_index))
        })?;
        if counts.len() != c.tally.all.counts.len() {
            return Err(invalid("a pickled matrix of the wrong size"));
        }
        c.tally.all.counts = counts;
        c.tally.scans = scans;
        c.tally.points = points;
        Ok(c)
    }

    fn __repr__(&self) -> String {
        format!(
            "Confusion(protocol={:?}, classes={}, points={})",
            self.protocol.name(),
            self.names.len(),
            self.tally.points
        )
    }
}

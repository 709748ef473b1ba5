//! An evaluation's result as it is reported and recorded: the report (`eval --json`'s object,
//! every metric computed from the integer confusion matrices by [`super::score`]), the record
//! `eval.json` (the report without timings, plus the matrices in lasermix's class indexing, the
//! parameters and the shard), reading a record back, and merging the records of shards
//! (`eval.shard-I-of-N.json`) by adding their matrices — exact, the metrics recomputed from the
//! sum, never averaged.

use super::run::{Failure, Tally};
use super::score::{Confusion, Protocol, DISTANCE_BINS};
use crate::core::error::{Error, Result};
use crate::output::shard::Shard;
use serde_json::{json, Value};
use std::path::{Path, PathBuf};

/// What one evaluation (a whole run, a shard, or a merge of shards) found, and how it was run.
#[derive(Clone, Debug)]
pub struct Record {
    /// the protocol the metrics are computed under
    pub protocol: Protocol,
    /// the names of classes 1..C
    pub classes: Vec<String>,
    /// the confusion matrices and counts, in lasermix's class indexing
    pub tally: Tally,
    /// the scans that could not be scored, sorted by id
    pub failed: Vec<Failure>,
    /// entries of `--list` not in the dataset
    pub list_missing: usize,
    /// the options that decide the result (dataset, protocol, model or predictions, selection…),
    /// as the CLI records them; shards merge only when theirs are equal
    pub parameters: Value,
    /// the shard this record covers; None for a whole or merged run
    pub shard: Option<Shard>,
}

fn num(v: Option<f64>) -> Value {
    v.map_or(Value::Null, |v| json!(v))
}

fn rows(c: &Confusion) -> Vec<&[u64]> {
    c.counts.chunks(c.size.max(1)).collect()
}

impl Record {
    /// Sorts the failures by scan id: the order is that of the ids, whatever shard found them.
    pub fn sort_failures(&mut self) {
        self.failed
            .sort_by(|a, b| a.id.cmp(&b.id).then(a.error.cmp(&b.error)));
    }

    /// The report: the object `eval --json` prints (without `seconds`, which the CLI adds).
    pub fn report(&self) -> Value {
        let p = self.protocol;
        let s = self.tally.all.score(p);
        let mut j = json!({
            "protocol": p.name(),
            "scans": self.tally.scans,
            "points": self.tally.points,
            "scored_points": s.points,
            "classes": self.classes,
            "iou": s.iou.iter().map(|v| num(*v)).collect::<Vec<_>>(),
            "miou": num(s.miou),
            "accuracy": num(s.accuracy),
            "confusion": s.confusion,
            "failed": self.failed,
        });
        if self.tally.dropped > 0 {
            j["dropped_points"] = json!(self.tally.dropped);
        }
        if p == Protocol::NuScenes {
            j["fw_iou"] = num(s.fw_iou);
        }
        if p == Protocol::Mmdet3d {
            j["class_accuracy"] = num(s.class_accuracy);
        }
        if !self.tally.bins.is_empty() {
            let bins: Vec<Value> = self
                .tally
                .bins
                .iter()
                .zip(DISTANCE_BINS)
                .map(|(c, (lo, hi))| {
                    json!({
                        "min_m": lo,
                        "max_m": if hi.is_finite() { json!(hi) } else { Value::Null },
                        "miou": num(c.score(p).miou),
                        "points": c.total(),
                    })
                })
                .collect();
            j["by_distance"] = Value::Array(bins);
        }
        if let Some(sh) = self.shard {
            j["shard"] = json!({"index": sh.index, "count": sh.count});
        }
        j
    }

    /// The text of `eval.json` (or of a shard's `eval.shard-I-of-N.json`): the report, plus
    /// `matrix` (ground truth × prediction over classes 0..C, 0 = ignore: `all`, and `by_distance`
    /// per bin), `parameters` and `list_missing`. Nothing in it varies from run to run.
    pub fn to_json(&self) -> String {
        let mut j = self.report();
        let mut matrix = json!({ "all": rows(&self.tally.all) });
        if !self.tally.bins.is_empty() {
            matrix["by_distance"] =
                Value::Array(self.tally.bins.iter().map(|c| json!(rows(c))).collect());
        }
        j["matrix"] = matrix;
        j["parameters"] = self.parameters.clone();
        j["list_missing"] = json!(self.list_missing);
        let mut text = serde_json::to_string_pretty(&j).unwrap_or_default();
        text.push('\n');
        text
    }

    /// Writes `out/eval.json`, or the shard's `out/eval.shard-I-of-N.json`, atomically; the path.
    pub fn write(&self, out: &Path) -> Result<PathBuf> {
        let name = match self.shard {
            Some(s) => crate::output::shard::file_name("eval", s, "json"),
            None => "eval.json".into(),
        };
        let path = out.join(name);
        crate::core::atomic::write(&path, self.to_json().as_bytes())?;
        Ok(path)
    }
}

#[derive(serde::Deserialize)]
struct FailureIn {
    id: String,
    error: String,
}

#[derive(serde::Deserialize)]
struct ShardIn {
    index: usize,
    count: usize,
}

#[derive(serde::Deserialize)]
struct MatrixIn {
    all: Vec<Vec<u64>>,
    #[serde(default)]
    by_distance: Option<Vec<Vec<Vec<u64>>>>,
}

#[derive(serde::Deserialize)]
struct RecordIn {
    protocol: String,
    classes: Vec<String>,
    scans: usize,
    points: u64,
    #[serde(default)]
    dropped_points: u64,
    failed: Vec<FailureIn>,
    matrix: MatrixIn,
    parameters: Value,
    list_missing: usize,
    #[serde(default)]
    shard: Option<ShardIn>,
}

fn confusion(path: &Path, size: usize, m: Vec<Vec<u64>>, what: &str) -> Result<Confusion> {
    if m.len() != size || m.iter().any(|r| r.len() != size) {
        return Err(Error::invalid(
            path,
            format!(
                "{what} is not {size}x{size} (the {} classes and ignore)",
                size - 1
            ),
        ));
    }
    Ok(Confusion {
        size,
        counts: m.into_iter().flatten().collect(),
    })
}

/// Reads a record back (`eval.json` or a shard's), checking the matrices' shapes against the
/// class list and their sums against the point count.
pub fn read(path: &Path) -> Result<Record> {
    let bytes = crate::input::formats::read_regular(path, 1 << 30, "an eval record")?;
    let r: RecordIn = serde_json::from_slice(&bytes)
        .map_err(|e| Error::invalid(path, format!("not an eval record: {e}")))?;
    let Some(protocol) = [
        Protocol::SemanticKitti,
        Protocol::NuScenes,
        Protocol::Mmdet3d,
    ]
    .into_iter()
    .find(|p| p.name() == r.protocol) else {
        return Err(Error::invalid(
            path,
            format!("unknown protocol {:?}", r.protocol),
        ));
    };
    let size = r.classes.len() + 1;
    let all = confusion(path, size, r.matrix.all, "matrix.all")?;
    let bins = match r.matrix.by_distance {
        None => Vec::new(),
        Some(b) if b.len() == DISTANCE_BINS.len() => b
            .into_iter()
            .map(|m| confusion(path, size, m, "a matrix.by_distance bin"))
            .collect::<Result<_>>()?,
        Some(b) => {
            return Err(Error::invalid(
                path,
                format!(
                    "matrix.by_distance has {} bins, not {}",
                    b.len(),
                    DISTANCE_BINS.len()
                ),
            ))
        }
    };
    let total = |c: &Confusion| c.counts.iter().try_fold(0u64, |a, &b| a.checked_add(b));
    if total(&all) != Some(r.points) {
        return Err(Error::invalid(
            path,
            format!("matrix.all does not add up to its {} points", r.points),
        ));
    }
    if bins.iter().any(|b| total(b).is_none_or(|t| t > r.points)) {
        return Err(Error::invalid(
            path,
            format!(
                "a matrix.by_distance bin holds more than its {} points",
                r.points
            ),
        ));
    }
    let shard = match r.shard {
        None => None,
        Some(s) => Some(Shard::new(s.index, s.count).ok_or_else(|| {
            Error::invalid(
                path,
                format!("shard {}/{} is not a shard", s.index, s.count),
            )
        })?),
    };
    Ok(Record {
        protocol,
        classes: r.classes,
        tally: Tally {
            all,
            bins,
            scans: r.scans,
            points: r.points,
            dropped: r.dropped_points,
        },
        failed: r
            .failed
            .into_iter()
            .map(|f| Failure {
                id: f.id,
                error: f.error.into(),
            })
            .collect(),
        list_missing: r.list_missing,
        parameters: r.parameters,
        shard,
    })
}

/// Joins the shard records `eval.shard-I-of-N.json` in `dir`: all N must be there
/// ([`crate::output::merge::complete_set`] names the missing), each recording the shard its name says,
/// all of one protocol, class list, parameters and distance binning. The matrices and counts are
/// added; the failures joined and sorted by id. The result records no shard: its
/// [`Record::to_json`] is byte for byte that of one unsharded run.
pub fn merge_dir(dir: &Path) -> Result<Record> {
    use crate::output::merge::{differs, fold_set};
    let mut merged = fold_set(
        dir,
        "eval",
        "json",
        |_, path| read(path),
        |r| r.shard.map(crate::output::shard::ShardRecord::from),
        |acc, _, path, r| {
            let Some((mut a, first)) = acc else {
                return Ok(r);
            };
            let differ = |what: &str| differs(path, first, what, "eval");
            if r.protocol != a.protocol {
                return Err(differ("protocol"));
            }
            if r.classes != a.classes {
                return Err(differ("class list"));
            }
            if r.parameters != a.parameters {
                let at = crate::output::merge::differences(&a.parameters, &r.parameters);
                return Err(crate::output::merge::differs_at(
                    path,
                    first,
                    "parameters",
                    "eval",
                    at,
                ));
            }
            if r.tally.bins.len() != a.tally.bins.len() {
                return Err(differ("range bins"));
            }
            if r.list_missing != a.list_missing {
                return Err(differ("list entries not found"));
            }
            let sum = std::mem::replace(&mut a.tally, Tally::new(0, false)).try_merge(r.tally);
            let Some(sum) = sum else {
                return Err(Error::invalid(
                    path,
                    "its counts (scans, points or the confusion matrix) added to the other shards' pass 2^64 − 1: not the record of a real run",
                ));
            };
            a.tally = sum;
            a.failed.extend(r.failed);
            Ok(a)
        },
    )?;
    merged.shard = None;
    merged.sort_failures();
    Ok(merged)
}

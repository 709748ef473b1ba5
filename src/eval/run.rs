//! The evaluation driver: what an evaluation counts (one confusion matrix, one per range bin, the
//! scans and points) and returns (with the scans that failed), and its two ways of predicting —
//! prediction files, scored here (SemanticKITTI layouts through [`super::fastscore`] where it
//! applies, the general path otherwise), and a model run ([`super::pipeline`]).

use super::fastscore;
use super::predictions::PredictionDir;
use super::score::{distance_bin, Confusion, DISTANCE_BINS};
use crate::core::error::Reported;
use crate::core::error::{Error, Result};
use crate::core::scan::Scan;
use crate::input::dataset::{Dataset, LoadOptions, ScanRef};
use crate::input::labels::ClassIndexing;
use rayon::prelude::*;

/// The counts of an evaluation.
#[derive(Clone, Debug)]
pub struct Tally {
    /// the confusion matrix of all points counted (ignore ground truth included)
    pub all: Confusion,
    /// one per [`DISTANCE_BINS`] entry (empty unless asked)
    pub bins: Vec<Confusion>,
    /// the scans counted
    pub scans: usize,
    /// the points of those scans (ignore ground truth included)
    pub points: u64,
    /// points of those scans' files dropped on loading and so not scored: non-finite ones under
    /// `drop_invalid`, and returns at the origin
    pub dropped: u64,
}

impl Tally {
    /// An empty tally for C = `classes` classes (plus ignore), with the [`DISTANCE_BINS`]
    /// matrices when `by_distance`.
    pub fn new(classes: usize, by_distance: bool) -> Self {
        Tally {
            all: Confusion::new(classes),
            bins: if by_distance {
                vec![Confusion::new(classes); DISTANCE_BINS.len()]
            } else {
                Vec::new()
            },
            scans: 0,
            points: 0,
            dropped: 0,
        }
    }
    /// Counts one scan, loaded with `kept` ([`crate::input::dataset::Loaded::kept`]): the points
    /// its file held beyond `scan`'s are counted as dropped.
    pub fn add_loaded(
        &mut self,
        scan: &Scan,
        gt: &[u8],
        pred: &[u8],
        kept: Option<&(Vec<u32>, usize)>,
    ) {
        self.add(scan, gt, pred);
        if let Some((k, total)) = kept {
            self.dropped += total.saturating_sub(k.len()) as u64;
        }
    }
    /// Counts one scan.
    pub fn add(&mut self, scan: &Scan, gt: &[u8], pred: &[u8]) {
        self.all.add(gt, pred);
        if !self.bins.is_empty() {
            let n = self.all.size;
            for i in 0..gt.len() {
                let (x, y, z) = (scan.x[i], scan.y[i], scan.z[i]);
                let b = distance_bin((x * x + y * y + z * z).sqrt());
                self.bins[b].counts[gt[i] as usize * n + pred[i] as usize] += 1;
            }
        }
        self.scans += 1;
        self.points += gt.len() as u64;
    }
    /// The sum of `self` and `other` (of the same classes and bins).
    pub fn merge(mut self, other: Tally) -> Tally {
        self.all.merge(&other.all);
        for (a, b) in self.bins.iter_mut().zip(&other.bins) {
            a.merge(b);
        }
        self.scans += other.scans;
        self.points += other.points;
        self.dropped += other.dropped;
        self
    }
    /// [`Tally::merge`] of tallies read from files: None where a count would pass its type's
    /// maximum (a crafted record), never a wrapped sum.
    pub fn try_merge(mut self, other: Tally) -> Option<Tally> {
        if self.bins.len() != other.bins.len() || !self.all.try_merge(&other.all) {
            return None;
        }
        for (a, b) in self.bins.iter_mut().zip(&other.bins) {
            if !a.try_merge(b) {
                return None;
            }
        }
        self.scans = self.scans.checked_add(other.scans)?;
        self.points = self.points.checked_add(other.points)?;
        self.dropped = self.dropped.checked_add(other.dropped)?;
        Some(self)
    }
}

/// A scan that could not be scored.
#[derive(Clone, Debug, serde::Serialize)]
pub struct Failure {
    /// the scan's id
    pub id: String,
    /// why it could not be scored
    pub error: Reported,
}

/// The result of an evaluation.
#[derive(Debug)]
pub struct Evaluation {
    /// the counts of the scans scored
    pub tally: Tally,
    /// the scans that could not be scored
    pub failed: Vec<Failure>,
    /// a model's logits that were NaN or infinite (zero when scoring prediction files)
    pub nonfinite: NonFinite,
}

/// The positions (pixels or points) whose logits held a NaN or an infinity, and their scans: their
/// classes are numpy's argmax of those logits (a NaN wins, the lowest index among equal
/// infinities), most likely not what the model meant.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct NonFinite {
    /// the scans with at least one such position
    pub scans: usize,
    /// the pixels (range view) or points (point-wise models) whose logits held one
    pub positions: u64,
}

/// Loads a scan and maps its labels to classes (lasermix indexing).
pub(super) fn load_gt(ds: &Dataset, r: &ScanRef, load: LoadOptions) -> Result<Truth> {
    let loaded = ds.load(r, load)?;
    let (scan, kept) = (loaded.scan, loaded.kept);
    let Some(labels) = scan.labels.as_deref() else {
        return Err(Error::invalid(
            r.points_path(),
            format!("scan {} has no labels to score against", r.id),
        ));
    };
    let lp = r
        .labels
        .clone()
        .unwrap_or_else(|| r.points_path().to_path_buf());
    let gt = ds
        .label_map
        .map_labels(labels, &lp, ClassIndexing::Ignore0)?;
    Ok(Truth { scan, gt, kept })
}

/// A scan loaded for scoring: its points, their ground-truth classes, and where points were
/// dropped on loading, the file index of each point kept and the file's count
/// ([`crate::input::dataset::Loaded::kept`]).
pub(super) struct Truth {
    pub scan: Scan,
    pub gt: Vec<u8>,
    pub kept: Option<(Vec<u32>, usize)>,
}

/// Merges the parts of an evaluation: one tally, and the scans that failed.
pub(super) fn collect(
    ds: &Dataset,
    by_distance: bool,
    parts: Vec<std::result::Result<Tally, Failure>>,
) -> Evaluation {
    let mut tally = Tally::new(ds.label_map.num_classes(), by_distance);
    let mut failed = Vec::new();
    for p in parts {
        match p {
            Ok(t) => tally = tally.merge(t),
            Err(f) => failed.push(f),
        }
    }
    Evaluation {
        tally,
        failed,
        nonfinite: NonFinite::default(),
    }
}

/// Scores prediction files.
pub fn score_predictions(
    ds: &Dataset,
    scans: &[usize],
    dir: &PredictionDir,
    load: LoadOptions,
    by_distance: bool,
    tick: &(dyn Fn() + Sync),
) -> Evaluation {
    let classes = ds.label_map.num_classes();
    // the fast path counts what it can; the general path below decides the rest
    let table = (!by_distance).then(|| fastscore::Table::of(ds)).flatten();
    thread_local! {
        static BUFFERS: std::cell::RefCell<fastscore::Buffers> = Default::default();
    }
    let parts: Vec<_> = scans
        .par_iter()
        .map(|&i| {
            let r = &ds.scans[i];
            // a path the folder refuses is left to the general path, which reports it
            if let (Some(table), Ok(path)) = (&table, dir.path(r)) {
                let mut t = Tally::new(classes, false);
                let fast = BUFFERS.with_borrow_mut(|b| {
                    fastscore::score_scan(table, r, &path, load.drop_invalid, &mut t.all, b)
                });
                if let Some(n) = fast {
                    t.scans = 1;
                    t.points = n as u64;
                    tick();
                    return Ok(t);
                }
            }
            let out = (|| {
                let Truth { scan, gt, kept } = load_gt(ds, r, load)?;
                // a prediction file holds every point of the scan's file, dropped ones too
                let pred = match &kept {
                    None => dir.read(ds, r, scan.len())?,
                    Some((kept, total)) => {
                        super::predictions::gather(&dir.read(ds, r, *total)?, kept)
                    }
                };
                let mut t = Tally::new(classes, by_distance);
                t.add_loaded(&scan, &gt, &pred, kept.as_ref());
                Ok::<_, Error>(t)
            })()
            .map_err(|e| Failure {
                id: r.id.clone(),
                error: Reported::from(&e),
            });
            tick();
            out
        })
        .collect();
    collect(ds, by_distance, parts)
}

//! Scoring: one confusion matrix of ground truth × prediction in lasermix's class indexing
//! (0 = ignore, 1..C), and each benchmark's metrics computed from it exactly as its reference
//! computes them:
//!
//! - `semantickitti`: semantic-kitti-api `auxiliary/np_ioueval.py` (`iouEval`): pred × gt over
//!   C + 1 classes, the ignore GT column zeroed; IoU = tp / (tp + fp + fn + 1e-15), the mean over
//!   classes 1..C (an absent class counts 0); accuracy = Σtp / (Σtp + Σfp over 1..C + 1e-15).
//! - `nuscenes`: nuscenes-devkit `eval/lidarseg/utils.py` (`ConfusionMatrix`): gt × pred over 17
//!   classes, row and column 0 zeroed; IoU = tp / float32(gt + pred − tp), NaN where a class is
//!   absent, mIoU = nanmean; frequency-weighted IoU = nansum(gt count · IoU) / total.
//! - `mmdet3d`: mmdet3d `evaluation/functional/seg_eval.py` (`seg_eval`): gt × pred over classes
//!   0..C−1 plus ignore = C (its own column: a prediction of ignore is a miss), points of ignore
//!   GT dropped; IoU = tp / (gt + pred − tp), NaN for ignore and absent classes, mIoU = nanmean;
//!   accuracy = trace / total; class accuracy = nanmean(tp / gt count).
//!
//! Every mean and nansum adds in numpy's pairwise order ([`super::numpy_sum`]), as all three
//! references compute them with numpy.

use super::numpy_sum::{mean, nanmean, nansum};
use serde::Serialize;

/// A benchmark's scoring rules.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Protocol {
    /// semantic-kitti-api's `iouEval`: mIoU over classes 1..C, an absent class counting 0
    SemanticKitti,
    /// nuscenes-devkit's lidarseg `ConfusionMatrix`: NaN for an absent class, mIoU = nanmean
    NuScenes,
    /// mmdet3d's `seg_eval`: a prediction of ignore is a miss, mIoU = nanmean
    Mmdet3d,
}

impl Protocol {
    /// The protocol's name, as `--protocol` takes it and the report records it.
    pub fn name(self) -> &'static str {
        match self {
            Protocol::SemanticKitti => "semantickitti",
            Protocol::NuScenes => "nuscenes",
            Protocol::Mmdet3d => "mmdet3d",
        }
    }
    /// The protocol of a dataset kind: nuScenes for nuScenes, semantic-kitti-api for the rest.
    pub fn of(kind: crate::core::kind::Kind) -> Self {
        match kind {
            crate::core::kind::Kind::NuScenes => Protocol::NuScenes,
            _ => Protocol::SemanticKitti,
        }
    }
}

/// Counts of (ground truth, prediction) pairs over classes 0..=C, 0 being ignore.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Confusion {
    /// C + 1
    pub size: usize,
    /// row-major gt × pred
    pub counts: Vec<u64>,
}

impl Confusion {
    /// An empty matrix for C classes (plus ignore).
    pub fn new(classes: usize) -> Self {
        let size = classes + 1;
        Confusion {
            size,
            counts: vec![0; size * size],
        }
    }
    /// Adds one scan's points. Both slices hold classes 0..=C (checked by the callers).
    pub fn add(&mut self, gt: &[u8], pred: &[u8]) {
        let n = self.size;
        for (&g, &p) in gt.iter().zip(pred) {
            self.counts[g as usize * n + p as usize] += 1;
        }
    }
    /// Adds `other` (of the same size) into `self`.
    pub fn merge(&mut self, other: &Confusion) {
        for (a, b) in self.counts.iter_mut().zip(&other.counts) {
            *a += b;
        }
    }
    /// [`Confusion::merge`] of counts read from files: false where the sizes differ or a sum
    /// would pass u64::MAX (then `self` is part-added and is to be dropped).
    pub fn try_merge(&mut self, other: &Confusion) -> bool {
        if self.size != other.size {
            return false;
        }
        for (a, b) in self.counts.iter_mut().zip(&other.counts) {
            match a.checked_add(*b) {
                Some(v) => *a = v,
                None => return false,
            }
        }
        true
    }
    /// The points of ground-truth class `gt` predicted as class `pred`.
    #[inline]
    pub fn at(&self, gt: usize, pred: usize) -> u64 {
        self.counts[gt * self.size + pred]
    }
    /// Points counted (ignore included).
    pub fn total(&self) -> u64 {
        self.counts.iter().sum()
    }
}

/// A protocol's result.
#[derive(Clone, Debug, Serialize)]
pub struct Scores {
    /// IoU of classes 1..C; None where the protocol gives NaN
    pub iou: Vec<Option<f64>>,
    /// the mean IoU as the protocol averages it; None where the protocol gives NaN
    pub miou: Option<f64>,
    /// the point accuracy as the protocol computes it; None where the protocol gives NaN
    pub accuracy: Option<f64>,
    /// nuScenes' frequency-weighted IoU
    #[serde(skip_serializing_if = "Option::is_none")]
    pub fw_iou: Option<f64>,
    /// mmdet3d's mean class accuracy
    #[serde(skip_serializing_if = "Option::is_none")]
    pub class_accuracy: Option<f64>,
    /// points scored by the protocol (ignore GT left out)
    pub points: u64,
    /// the protocol's own matrix, in its own orientation and indexing
    pub confusion: Vec<Vec<u64>>,
}

fn finite(v: f64) -> Option<f64> {
    v.is_finite().then_some(v)
}

impl Confusion {
    /// Scores under `protocol`.
    pub fn score(&self, protocol: Protocol) -> Scores {
        match protocol {
            Protocol::SemanticKitti => self.semantickitti(),
            Protocol::NuScenes => self.nuscenes(),
            Protocol::Mmdet3d => self.mmdet3d(),
        }
    }

    /// semantic-kitti-api `iouEval` with `ignore = [0]`.
    fn semantickitti(&self) -> Scores {
        let n = self.size;
        // conf[pred][gt], the ignore GT column (gt = 0) zeroed
        let conf = |p: usize, g: usize| if g == 0 { 0 } else { self.at(g, p) };
        let mut tp = vec![0u64; n];
        let mut fp = vec![0u64; n];
        let mut fn_ = vec![0u64; n];
        for c in 0..n {
            tp[c] = conf(c, c);
            fp[c] = (0..n).map(|g| conf(c, g)).sum::<u64>() - tp[c];
            fn_[c] = (0..n).map(|p| conf(p, c)).sum::<u64>() - tp[c];
        }
        let iou: Vec<f64> = (0..n)
            .map(|c| tp[c] as f64 / ((tp[c] + fp[c] + fn_[c]) as f64 + 1e-15))
            .collect();
        let include = &iou[1..];
        let miou = mean(include);
        let total_tp: u64 = tp.iter().sum();
        let total = (tp[1..].iter().sum::<u64>() + fp[1..].iter().sum::<u64>()) as f64 + 1e-15;
        let points = (1..n)
            .map(|g| (0..n).map(|p| self.at(g, p)).sum::<u64>())
            .sum();
        Scores {
            iou: include.iter().map(|&v| Some(v)).collect(),
            miou: finite(miou),
            accuracy: finite(total_tp as f64 / total),
            fw_iou: None,
            class_accuracy: None,
            points,
            // get_confusion(): pred × gt as accumulated (before the column is zeroed)
            confusion: (0..n)
                .map(|p| (0..n).map(|g| self.at(g, p)).collect())
                .collect(),
        }
    }

    /// nuscenes-devkit `ConfusionMatrix(num_classes = C + 1, ignore_idx = 0)`.
    fn nuscenes(&self) -> Scores {
        let n = self.size;
        let conf = |g: usize, p: usize| if g == 0 || p == 0 { 0 } else { self.at(g, p) };
        let gt: Vec<u64> = (0..n).map(|g| (0..n).map(|p| conf(g, p)).sum()).collect();
        let pr: Vec<u64> = (0..n).map(|p| (0..n).map(|g| conf(g, p)).sum()).collect();
        // intersection / union.astype(np.float32): int64 / float32 is computed in float64
        let iou: Vec<f64> = (0..n)
            .map(|c| {
                let tp = conf(c, c);
                let union = (gt[c] + pr[c] - tp) as f32 as f64;
                tp as f64 / union
            })
            .collect();
        let total: u64 = gt.iter().sum();
        let weighted: Vec<f64> = (0..n).map(|c| gt[c] as f64 * iou[c]).collect();
        let fw = nansum(&weighted) / total as f64;
        Scores {
            iou: iou[1..].iter().map(|&v| finite(v)).collect(),
            miou: finite(nanmean(&iou)),
            accuracy: finite((1..n).map(|c| conf(c, c)).sum::<u64>() as f64 / total as f64),
            fw_iou: finite(fw),
            class_accuracy: None,
            points: total,
            confusion: (0..n)
                .map(|g| (0..n).map(|p| conf(g, p)).collect())
                .collect(),
        }
    }

    /// mmdet3d `seg_eval` with label2cat of C + 1 entries (the classes and `unlabeled`) and
    /// `ignore_index = C`.
    fn mmdet3d(&self) -> Scores {
        let n = self.size;
        let c_ign = n - 1;
        // lasermix class k (1..C) is mmdet3d's k − 1; ignore (0) is C
        let mm = |k: usize| if k == 0 { c_ign } else { k - 1 };
        let mut hist = vec![vec![0u64; n]; n];
        for g in 1..n {
            for p in 0..n {
                hist[mm(g)][mm(p)] += self.at(g, p);
            }
        }
        let row: Vec<u64> = hist.iter().map(|r| r.iter().sum()).collect();
        let col: Vec<u64> = (0..n).map(|p| hist.iter().map(|r| r[p]).sum()).collect();
        let mut iou: Vec<f64> = (0..n)
            .map(|c| hist[c][c] as f64 / (row[c] + col[c] - hist[c][c]) as f64)
            .collect();
        iou[c_ign] = f64::NAN;
        let total: u64 = row.iter().sum();
        let trace: u64 = (0..n).map(|c| hist[c][c]).sum();
        let acc_cls: Vec<f64> = (0..n).map(|c| hist[c][c] as f64 / row[c] as f64).collect();
        Scores {
            iou: iou[..c_ign].iter().map(|&v| finite(v)).collect(),
            miou: finite(nanmean(&iou)),
            accuracy: finite(trace as f64 / total as f64),
            fw_iou: None,
            class_accuracy: finite(nanmean(&acc_cls)),
            points: total,
            confusion: hist,
        }
    }
}

/// The range bins of `--by-distance`, in metres: [min, max), the last one open.
pub const DISTANCE_BINS: [(f64, f64); 6] = [
    (0.0, 10.0),
    (10.0, 20.0),
    (20.0, 30.0),
    (30.0, 40.0),
    (40.0, 50.0),
    (50.0, f64::INFINITY),
];

/// The bin of a point's range.
#[inline]
pub fn distance_bin(range: f32) -> usize {
    DISTANCE_BINS
        .iter()
        .position(|&(_, max)| (range as f64) < max)
        .unwrap_or(DISTANCE_BINS.len() - 1)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// mmdet3d's own unit test (tests/test_evaluation/test_functional/test_seg_eval.py,
    /// `test_indoor_eval`): classes car, bicycle, motorcycle, truck, ignore = 4; its asserted
    /// values are IoU 0.428571429, 0.428571429, 0.6666667, 0.5, mIoU 0.50595238, acc 0.65,
    /// acc_cls 0.65.
    #[test]
    fn mmdet3d_unit_test_vector() {
        let pred = [
            0, 0, 1, 0, 0, 2, 1, 3, 1, 2, 1, 0, 2, 2, 2, 2, 1, 3, 0, 3, 3, 4, 0u8,
        ];
        let gt = [
            0, 0, 0, 4, 0, 0, 1, 1, 1, 4, 1, 1, 2, 2, 2, 2, 2, 3, 3, 3, 3, 3, 4u8,
        ];
        // mmdet3d indices to lasermix's (0 = ignore, classes 1..C)
        let to_lm = |v: u8| if v == 4 { 0 } else { v + 1 };
        let mut c = Confusion::new(4);
        c.add(&gt.map(to_lm), &pred.map(to_lm));
        let s = c.score(Protocol::Mmdet3d);
        let want = [0.428571429, 0.428571429, 0.6666667, 0.5];
        for (got, want) in s.iou.iter().zip(want) {
            assert!((got.unwrap() - want).abs() < 1e-6, "{:?}", s.iou);
        }
        assert!((s.miou.unwrap() - 0.50595238).abs() < 1e-6);
        assert!((s.accuracy.unwrap() - 0.65).abs() < 1e-12);
        assert!((s.class_accuracy.unwrap() - 0.65).abs() < 1e-12);
        assert_eq!(s.points, 20);
    }

    /// semantic-kitti-api np_ioueval.py's own `__main__` check: two 2×2 squares on a 7×7 grid
    /// overlapping in one cell, 2 classes, no ignore. Here class 0 is ignore, so the same
    /// geometry is scored as classes 1 (background) and 2 (square) of a 2-class map with an
    /// empty ignore class: IoU(square) = 1 / 7, IoU(background) = 42 / 48 (tp 42, fp 3, fn 3).
    #[test]
    fn semantickitti_two_squares() {
        let mut gt = vec![1u8; 49];
        let mut pred = vec![1u8; 49];
        for r in 2..4 {
            for col in 2..4 {
                gt[r * 7 + col] = 2;
            }
        }
        for r in 3..5 {
            for col in 3..5 {
                pred[r * 7 + col] = 2;
            }
        }
        let mut c = Confusion::new(2);
        c.add(&gt, &pred);
        let s = c.score(Protocol::SemanticKitti);
        assert!((s.iou[0].unwrap() - 42.0 / 48.0).abs() < 1e-12);
        assert!((s.iou[1].unwrap() - 1.0 / 7.0).abs() < 1e-12);
        assert!((s.accuracy.unwrap() - 43.0 / 49.0).abs() < 1e-12);
    }

    /// The ignore rules: semantic-kitti-api zeroes the ignore GT column but counts a prediction
    /// of ignore as a false negative; the devkit zeroes row and column 0; an absent class is 0 in
    /// semantic-kitti-api's mean and NaN (left out) in the others.
    #[test]
    fn ignore_and_absent_classes() {
        // 3 classes; gt: 1 1 2 0, pred: 1 0 2 3
        let mut c = Confusion::new(3);
        c.add(&[1, 1, 2, 0], &[1, 0, 2, 3]);
        let k = c.score(Protocol::SemanticKitti);
        // class 1: tp 1, fn 1 (the ignore prediction) -> 1/2; class 3 absent: 0, in the mean
        assert!((k.iou[0].unwrap() - 0.5).abs() < 1e-12);
        assert_eq!(k.iou[2], Some(0.0));
        assert!((k.miou.unwrap() - 1.5 / 3.0).abs() < 1e-12);
        let n = c.score(Protocol::NuScenes);
        // row/column 0 zeroed: the (1, 0) point and the (0, 3) point vanish
        assert_eq!(n.iou, vec![Some(1.0), Some(1.0), None]);
        assert_eq!(n.miou, Some(1.0));
        assert_eq!(n.points, 2);
        let m = c.score(Protocol::Mmdet3d);
        // ignore GT dropped; the prediction of ignore is a miss of class 1
        assert_eq!(m.iou, vec![Some(0.5), Some(1.0), None]);
        assert!((m.accuracy.unwrap() - 2.0 / 3.0).abs() < 1e-12);
    }

    #[test]
    fn distance_bins() {
        assert_eq!(distance_bin(0.5), 0);
        assert_eq!(distance_bin(10.0), 1);
        assert_eq!(distance_bin(49.99), 4);
        assert_eq!(distance_bin(80.0), 5);
    }
}

//! `lasermix eval --predictions`: prediction files scored under each protocol equal the
//! benchmarks' own reference code, run here in Python: semantic-kitti-api's
//! `auxiliary/np_ioueval.py` (`iouEval`, ported to the test verbatim in its arithmetic), mmdet3d's
//! `evaluation/functional/seg_eval.py` (`seg_eval`), and the nuScenes devkit's
//! `eval/lidarseg/utils.py` `ConfusionMatrix` (imported when the devkit is installed, else its
//! numpy code ported here).

mod common;

use std::path::Path;

use common::predictions::{nuscenes_prediction, Mix};

fn has_numpy() -> bool {
    common::has_numpy()
}

/// semantic-kitti-api `auxiliary/np_ioueval.py` (iouEval: addBatch, getStats, getIoU, getacc)
/// and mmdet3d `seg_eval` (fast_hist, per_class_iou, get_acc, get_acc_cls), on the raw label and
/// prediction files remapped through the learning map as `evaluate_semantics.py` does.
const KITTI_REFERENCE: &str = r#"
import json, sys
import numpy as np
labels, preds, lmap = sys.argv[1], sys.argv[2], json.loads(sys.argv[3])
lut = np.zeros(max(int(k) for k in lmap) + 100, dtype=np.int64)
for k, v in lmap.items():
    lut[int(k)] = v
gt = lut[np.fromfile(labels, dtype=np.uint32) & 0xFFFF]
pr = lut[np.fromfile(preds, dtype=np.uint32) & 0xFFFF]
n = 20
# --- iouEval(n_classes=20, ignore=[0]) ---
ignore = np.array([0], dtype=np.int64)
include = np.array([c for c in range(n) if c not in ignore], dtype=np.int64)
conf = np.zeros((n, n), dtype=np.int64)
np.add.at(conf, tuple(np.stack((pr, gt), axis=0)), 1)
c = conf.copy()
c[:, ignore] = 0
tp = np.diag(c); fp = c.sum(axis=1) - tp; fn = c.sum(axis=0) - tp
union = tp + fp + fn + 1e-15
iou = tp / union
miou = (tp[include] / union[include]).mean()
acc = tp.sum() / (tp[include].sum() + fp[include].sum() + 1e-15)
# --- mmdet3d seg_eval(label2cat of 19 classes + unlabeled, ignore_index=19) ---
g = np.where(gt == 0, 19, gt - 1).astype(np.int64)
p = np.where(pr == 0, 19, pr - 1).astype(np.int64)
p[g == 19] = -1; g[g == 19] = -1
k = (g >= 0) & (g < n)
hist = np.bincount(n * g[k].astype(int) + p[k], minlength=n ** 2)[:n ** 2].reshape(n, n)
with np.errstate(divide='ignore', invalid='ignore'):
    miou_m = np.diag(hist) / (hist.sum(1) + hist.sum(0) - np.diag(hist))
    miou_m[19] = np.nan
    acc_cls = np.nanmean(np.diag(hist) / hist.sum(axis=1))
print(json.dumps({
    "iou": iou[1:].tolist(), "miou": float(miou), "accuracy": float(acc),
    "confusion": conf.tolist(),
    "mm_iou": [None if np.isnan(v) else float(v) for v in miou_m[:19]],
    "mm_miou": float(np.nanmean(miou_m)), "mm_acc": float(np.diag(hist).sum() / hist.sum()),
    "mm_acc_cls": float(acc_cls),
}))
"#;

/// The same number to the last bit (numpy's means are added in numpy's order: src/eval/numpy_sum.rs).
fn exact(got: &serde_json::Value, want: &serde_json::Value, what: &str) {
    match (got.as_f64(), want.as_f64()) {
        (Some(g), Some(w)) => assert_eq!(g.to_bits(), w.to_bits(), "{what}: {g} vs reference {w}"),
        _ => assert_eq!(got, want, "{what}"),
    }
}

/// The real scan's labels with a seeded fraction (30 %) of points changed to other raw ids,
/// written as `sequences/00/predictions/000000.label`.
fn kitti_predictions(root: &Path, out: &Path) -> std::path::PathBuf {
    let labels = root.join("sequences/00/labels/000000.label");
    let raw: Vec<u32> = std::fs::read(&labels)
        .unwrap()
        .chunks_exact(4)
        .map(|b| u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
        .collect();
    let ids: Vec<u32> = lasermix::input::labels::LabelMap::semantickitti()
        .learning_map
        .keys()
        .copied()
        .collect();
    let mut rng = Mix(2026);
    let pred: Vec<u32> = raw
        .iter()
        .map(|&r| {
            if rng.below(10) < 3 {
                ids[rng.below(ids.len() as u64) as usize]
            } else {
                r
            }
        })
        .collect();
    let p = out.join("sequences/00/predictions/000000.label");
    std::fs::create_dir_all(p.parent().unwrap()).unwrap();
    std::fs::write(
        &p,
        pred.iter()
            .flat_map(|v| v.to_le_bytes())
            .collect::<Vec<u8>>(),
    )
    .unwrap();
    p
}

#[test]
fn real_scan_predictions_equal_semantic_kitti_api_and_mmdet3d() {
    let root = shared_or_skip!("semantickitti");
    if !has_numpy() {
        common::skip(
            common::Need::Numpy,
            "numpy is not installed for the reference scoring (scripts/test installs it)",
        );
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let pred = kitti_predictions(&root, dir.path());
    let lmap: serde_json::Map<String, serde_json::Value> =
        lasermix::input::labels::LabelMap::semantickitti()
            .learning_map
            .iter()
            .map(|(k, v)| (k.to_string(), serde_json::json!(v)))
            .collect();
    let want = common::python_json(
        KITTI_REFERENCE,
        &[
            common::s(&root.join("sequences/00/labels/000000.label")),
            common::s(&pred),
            &serde_json::Value::Object(lmap).to_string(),
        ],
    );
    let r = common::s(&root);
    let p = common::s(dir.path());
    let got = common::json(&["eval", r, "--predictions", p, "--subset", "all", "--json"]);
    assert_eq!(got["protocol"], "semantickitti");
    assert_eq!(got["scans"], 1);
    assert_eq!(got["points"], 123389);
    assert_eq!(got["confusion"], want["confusion"], "pred x gt counts");
    for c in 0..19 {
        exact(
            &got["iou"][c],
            &want["iou"][c],
            &format!("IoU of class {}", c + 1),
        );
    }
    exact(&got["miou"], &want["miou"], "mIoU");
    exact(&got["accuracy"], &want["accuracy"], "accuracy");
    let mm = common::json(&[
        "eval",
        r,
        "--predictions",
        p,
        "--sequences",
        "00",
        "--protocol",
        "mmdet3d",
        "--json",
    ]);
    for c in 0..19 {
        exact(
            &mm["iou"][c],
            &want["mm_iou"][c],
            &format!("mmdet3d IoU of class {c}"),
        );
    }
    exact(&mm["miou"], &want["mm_miou"], "mmdet3d mIoU");
    exact(&mm["accuracy"], &want["mm_acc"], "mmdet3d acc");
    exact(
        &mm["class_accuracy"],
        &want["mm_acc_cls"],
        "mmdet3d acc_cls",
    );
}

/// nuScenes-devkit `ConfusionMatrix(17, ignore_idx=0)` over every scan (update per scan), and its
/// per-class, mean and frequency-weighted IoU: imported from the devkit when it is installed,
/// otherwise the same numpy code (python-sdk/nuscenes/eval/lidarseg/utils.py).
const NUSCENES_REFERENCE: &str = r#"
import json, sys
import numpy as np
try:
    from nuscenes.eval.lidarseg.utils import ConfusionMatrix
    source = "devkit"
except Exception:
    source = "port"
    class ConfusionMatrix:
        def __init__(self, num_classes, ignore_idx=None):
            self.num_classes = num_classes; self.ignore_idx = ignore_idx; self.global_cm = None
        def update(self, gt_array, pred_array):
            assert all((gt_array >= 0) & (gt_array < self.num_classes))
            assert all((pred_array > 0) & (pred_array < self.num_classes))
            label = self.num_classes * gt_array.astype('int') + pred_array
            cm = np.bincount(label, minlength=self.num_classes ** 2).reshape(self.num_classes, self.num_classes)
            if self.ignore_idx is not None:
                cm[self.ignore_idx, :] = 0; cm[:, self.ignore_idx] = 0
            self.global_cm = cm if self.global_cm is None else self.global_cm + cm
        def get_per_class_iou(self):
            conf = self.global_cm.copy(); inter = np.diagonal(conf)
            union = conf.sum(axis=1) + conf.sum(axis=0) - inter
            with np.errstate(divide='ignore', invalid='ignore'):
                return inter / (union.astype(np.float32))
        def get_mean_iou(self):
            return float(np.nanmean(self.get_per_class_iou()))
        def get_freqweighted_iou(self):
            conf = self.global_cm.copy()
            return float(np.nansum(conf.sum(axis=1) * self.get_per_class_iou()) / conf.sum())
pairs, fine2coarse = json.loads(sys.argv[1]), json.loads(sys.argv[2])
lut = np.array([fine2coarse[str(i)] for i in range(32)], dtype=np.int64)
cm = ConfusionMatrix(17, 0)
for gt_file, pred_file in pairs:
    gt = lut[np.fromfile(gt_file, dtype=np.uint8)]
    pred = np.fromfile(pred_file, dtype=np.uint8).astype(np.int64)
    cm.update(gt, pred)
iou = cm.get_per_class_iou()
print(json.dumps({"source": source, "iou": [None if np.isnan(v) else float(v) for v in iou[1:]],
    "miou": cm.get_mean_iou(), "fw_iou": cm.get_freqweighted_iou(), "confusion": cm.global_cm.tolist()}))
"#;

#[test]
fn synthetic_nuscenes_predictions_equal_the_devkit() {
    if !has_numpy() {
        common::skip(
            common::Need::Numpy,
            "numpy is not installed for the devkit's ConfusionMatrix (scripts/test installs it)",
        );
        return;
    }
    let data = common::synth(lasermix::core::kind::Kind::NuScenes, 2, 3, Some(256), 7);
    let ds = lasermix::input::dataset::Dataset::open(data.path(), &Default::default()).unwrap();
    let out = tempfile::tempdir().unwrap();
    let mut rng = Mix(13);
    let mut pairs = Vec::new();
    for s in &ds.scans {
        let gt = s.labels.clone().expect("synth labels every scan");
        let fine = std::fs::read(&gt).unwrap();
        let pred = nuscenes_prediction(&ds, &fine, &mut rng);
        // any split folder name is read
        let p = out
            .path()
            .join("lidarseg/some-split")
            .join(format!("{}_lidarseg.bin", s.id));
        std::fs::create_dir_all(p.parent().unwrap()).unwrap();
        std::fs::write(&p, &pred).unwrap();
        pairs.push(serde_json::json!([common::s(&gt), common::s(&p)]));
    }
    let f2c: serde_json::Map<String, serde_json::Value> = ds
        .label_map
        .learning_map
        .iter()
        .map(|(k, v)| (k.to_string(), serde_json::json!(v)))
        .collect();
    let want = common::python_json(
        &format!("{}{NUSCENES_REFERENCE}", common::DEVKIT_STUBS),
        &[
            &serde_json::Value::Array(pairs).to_string(),
            &serde_json::Value::Object(f2c).to_string(),
        ],
    );
    if want["source"] == "port" {
        common::skip(common::Need::Devkit, "nuscenes-devkit is not importable: compared with the numpy port of its ConfusionMatrix");
    }
    let got = common::json(&[
        "eval",
        common::s(data.path()),
        "--predictions",
        common::s(out.path()),
        "--subset",
        "all",
        "--json",
    ]);
    assert_eq!(got["protocol"], "nuscenes");
    assert_eq!(got["scans"], 6);
    assert_eq!(got["confusion"], want["confusion"]);
    for c in 0..16 {
        exact(
            &got["iou"][c],
            &want["iou"][c],
            &format!("IoU of class {}", c + 1),
        );
    }
    exact(&got["miou"], &want["miou"], "mIoU");
    exact(&got["fw_iou"], &want["fw_iou"], "fw IoU");
}

#[test]
fn missing_wrong_length_and_bad_files_fail_their_scan_naming_the_file() {
    let data = common::synth(lasermix::core::kind::Kind::SemanticKitti, 1, 3, Some(64), 5);
    let out = tempfile::tempdir().unwrap();
    let ds = lasermix::input::dataset::Dataset::open(data.path(), &Default::default()).unwrap();
    let dir = out.path().join("sequences/00/predictions");
    std::fs::create_dir_all(&dir).unwrap();
    // 000000: right; 000001: one label short; 000002: missing
    for (k, s) in ds.scans.iter().enumerate().take(2) {
        let mut b = std::fs::read(s.labels.as_ref().unwrap()).unwrap();
        if k == 1 {
            b.truncate(b.len() - 4);
        }
        std::fs::write(dir.join(format!("{:06}.label", k)), b).unwrap();
    }
    let args = [
        "eval",
        common::s(data.path()),
        "--predictions",
        common::s(out.path()),
        "--subset",
        "all",
        "--json",
    ];
    let (code, stdout, err) = common::run(&args);
    assert_eq!(code, 1, "{err}");
    assert!(
        err.contains("000001.label") && err.contains("labels but its scan has"),
        "{err}"
    );
    assert!(
        err.contains("000002.label") && err.contains("no prediction file"),
        "{err}"
    );
    // failures, not warnings: the run exits 1 for them, and --json lists them as every
    // command lists its failed items
    assert!(err.contains("error: scan 00/000002: "), "{err}");
    assert!(!err.contains("warning: scan"), "{err}");
    let j: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    assert_eq!(j["scans"], 1);
    assert_eq!(j["failed"].as_array().unwrap().len(), 2);
    assert_eq!(j["failures"].as_array().unwrap().len(), 2, "{j}");
    // the one file scored is its scan's own labels: every scored point is right
    assert!((j["accuracy"].as_f64().unwrap() - 1.0).abs() < 1e-12, "{j}");
}

/// A SemanticKITTI prediction folder given one, two or three levels too deep (`DIR/sequences`,
/// `DIR/sequences/SS`, `DIR/sequences/SS/predictions`) is refused naming the DIR meant, as a
/// nuScenes one is (trial of 2026-12-25: each scan failed with a doubled path,
/// `DIR/sequences/sequences/00/predictions/000000.label`, and no hint).
#[test]
fn a_kitti_prediction_folder_given_too_deep_names_the_dir_meant() {
    let data = common::synth(lasermix::core::kind::Kind::SemanticKitti, 1, 2, Some(64), 5);
    let out = tempfile::tempdir().unwrap();
    let seq = out.path().join("sequences/00");
    common::copy_tree(
        &data.path().join("sequences/00/labels"),
        &seq.join("predictions"),
    );
    let eval_of = |predictions: &Path| {
        let d = common::s(data.path());
        common::run(&[
            "eval",
            d,
            "--predictions",
            common::s(predictions),
            "--subset",
            "all",
        ])
    };
    let (code, _, err) = eval_of(out.path());
    assert_eq!(code, 0, "{err}");
    let canonical = std::fs::canonicalize(out.path()).unwrap();
    for deep in [
        out.path().join("sequences"),
        seq.clone(),
        seq.join("predictions"),
    ] {
        let (code, _, err) = eval_of(&deep);
        assert_eq!(code, 2, "{}: {err}", deep.display());
        assert!(
            err.contains("holds no sequences/ folder")
                && err.contains(&format!("here DIR is {}", canonical.display())),
            "{}: {err}",
            deep.display()
        );
    }
    // a folder of another layout: refused, with no DIR to name
    let other = tempfile::tempdir().unwrap();
    std::fs::create_dir_all(other.path().join("lidarseg/val")).unwrap();
    let (code, _, err) = eval_of(other.path());
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("holds no sequences/ folder") && !err.contains("here DIR is"),
        "{err}"
    );
}

#[test]
fn a_missing_nuscenes_prediction_is_named_in_the_split_folder_given() {
    // predictions written under lidarseg/val/ (the devkit's folder for its eval set) for scans
    // of every split: the missing one is looked for there, not under its own split's folder
    let data = common::synth(lasermix::core::kind::Kind::NuScenes, 1, 3, Some(64), 3);
    let ds = lasermix::input::dataset::Dataset::open(data.path(), &Default::default()).unwrap();
    let out = tempfile::tempdir().unwrap();
    let dir = out.path().join("lidarseg/val");
    std::fs::create_dir_all(&dir).unwrap();
    for s in &ds.scans[1..] {
        let n = std::fs::read(s.labels.as_ref().unwrap()).unwrap().len();
        std::fs::write(dir.join(format!("{}_lidarseg.bin", s.id)), vec![1u8; n]).unwrap();
    }
    let missing = &ds.scans[0];
    assert_ne!(
        missing.subset.name(),
        "val",
        "the scan's own split must differ"
    );
    let (code, _, err) = common::run(&[
        "eval",
        common::s(data.path()),
        "--predictions",
        common::s(out.path()),
        "--subset",
        "all",
    ]);
    assert_eq!(code, 1, "{err}");
    let want = dir.join(format!("{}_lidarseg.bin", missing.id));
    assert!(
        err.contains(&format!("{}: no prediction file", want.display())),
        "{err}"
    );
    // the split folder given as DIR: refused, naming the DIR meant
    let eval_of = |predictions: &std::path::Path| {
        common::run(&[
            "eval",
            common::s(data.path()),
            "--predictions",
            common::s(predictions),
            "--subset",
            "all",
        ])
    };
    let (code, _, err) = eval_of(&dir);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("holds no lidarseg/ folder")
            && err.contains(&format!("here DIR is {}", out.path().display())),
        "{err}"
    );
    // spelled as `..` from below the split folder: the same DIR (its links resolved)
    let below = dir.join("below");
    std::fs::create_dir(&below).unwrap();
    let up = below.join("..");
    let (code, _, err) = eval_of(&up);
    assert_eq!(code, 2, "{err}");
    let canonical = std::fs::canonicalize(out.path()).unwrap();
    assert!(
        err.contains(&format!("here DIR is {}", canonical.display())),
        "{err}"
    );
}

#[test]
fn nuscenes_prediction_of_ignore_is_an_error() {
    let data = common::synth(lasermix::core::kind::Kind::NuScenes, 1, 1, Some(64), 3);
    let ds = lasermix::input::dataset::Dataset::open(data.path(), &Default::default()).unwrap();
    let out = tempfile::tempdir().unwrap();
    let s = &ds.scans[0];
    let n = std::fs::read(s.labels.as_ref().unwrap()).unwrap().len();
    let p = out
        .path()
        .join("lidarseg/val")
        .join(format!("{}_lidarseg.bin", s.id));
    std::fs::create_dir_all(p.parent().unwrap()).unwrap();
    std::fs::write(&p, vec![0u8; n]).unwrap();
    let (code, _, err) = common::run(&[
        "eval",
        common::s(data.path()),
        "--predictions",
        common::s(out.path()),
        "--subset",
        "all",
    ]);
    assert_ne!(code, 0);
    assert!(
        err.contains(&format!("{}_lidarseg.bin", s.id)) && err.contains("classes 1 to 16"),
        "{err}"
    );
}

#[test]
fn bad_option_values_are_refused_before_any_scan() {
    let data = common::synth(lasermix::core::kind::Kind::SemanticKitti, 1, 1, Some(64), 6);
    let root = common::s(data.path());
    let preds = tempfile::tempdir().unwrap();
    let p = common::s(preds.path());
    let m = common::fixture("models/range_conv_k20.onnx");
    let m = common::s(&m);
    let sub = format!("{root}/sequences");
    let cases: &[(&[&str], &str)] = &[
        (
            &["--model", m, "--backproject", "knn", "--knn-search", "4"],
            "must be odd",
        ),
        (
            &["--model", m, "--backproject", "knn", "--knn-k", "30"],
            "more neighbours than the 5x5 window",
        ),
        (
            &["--model", m, "--backproject", "knn", "--knn-sigma", "0"],
            "--knn-sigma 0",
        ),
        (
            &["--model", m, "--backproject", "knn", "--knn-cutoff", "-1"],
            "--knn-cutoff -1",
        ),
        (
            &["--predictions", p, "--batch", "2"],
            "--batch is for --model runs",
        ),
        // found by the new-user trial: these were accepted and did nothing
        (
            &["--model", m, "--knn-k", "3"],
            "--knn-k is for --backproject knn",
        ),
        (
            &["--model", m, "--backproject", "nla", "--knn-search", "3"],
            "--knn-search is for --backproject knn",
        ),
        (
            &["--predictions", p, "--backproject", "knn"],
            "--backproject is for --model runs",
        ),
        (
            &["--predictions", p, "--knn-sigma", "2"],
            "--knn-sigma is for --model runs",
        ),
        (
            &["--model", m, "--channels", "x,y,range,x"],
            "x is named twice",
        ),
        (
            &["--model", m, "--write-predictions", &sub],
            "writing there would overwrite it; choose an output folder outside every input",
        ),
        (
            &["--predictions", p, "--channels", "x"],
            "--channels is for --model runs",
        ),
        (
            &["--predictions", p, "--write-predictions", p],
            "--write-predictions is for --model runs",
        ),
        (&["--model", m, "--predictions", p], "cannot be used with"),
        (
            &["--predictions", p, "--protocol", "kitti"],
            "invalid value 'kitti'",
        ),
        (&["--predictions", p, "--subset", "val"], "no scan of"),
        (&["--predictions", p, "--sequences", "07"], "no sequence 07"),
        (
            &[
                "--model",
                m,
                "--predict-ignore",
                "--protocol",
                "nuscenes",
                "--subset",
                "all",
            ],
            "--predict-ignore with --protocol nuscenes",
        ),
    ];
    for (extra, want) in cases {
        let mut args = vec!["eval", root];
        args.extend_from_slice(extra);
        let (code, _, err) = common::run(&args);
        assert_eq!(code, 2, "{extra:?}: {err}");
        assert!(err.contains(want), "{extra:?}: {err}");
    }
    // no source at all
    let (code, _, err) = common::run(&["eval", root]);
    assert_eq!(code, 2);
    assert!(
        err.contains("--model") && err.contains("--predictions"),
        "{err}"
    );
}

/// `--subset` defaults to val, which a dataset with no scan in a standard subset lacks (MCAP
/// recordings, single files, SemanticKITTI sequences past 21): there the default is every scan
/// (trial of 2026-12-25: "no scan … is selected (subset val …)" for every such dataset). A
/// dataset with a val set keeps the default val, and `--subset val` given is still refused.
#[test]
fn a_dataset_without_standard_subsets_is_scored_whole_by_default() {
    let data = common::synth(lasermix::core::kind::Kind::SemanticKitti, 1, 2, Some(64), 5);
    let seq = data.path().join("sequences");
    std::fs::rename(seq.join("00"), seq.join("99")).unwrap();
    let pred = tempfile::tempdir().unwrap();
    common::copy_tree(
        &seq.join("99/labels"),
        &pred.path().join("sequences/99/predictions"),
    );
    let eval = |extra: &[&str]| {
        let args = [
            "eval",
            common::s(data.path()),
            "--predictions",
            common::s(pred.path()),
        ];
        common::run(&[&args[..], extra].concat())
    };
    let (code, stdout, err) = eval(&["--json"]);
    assert_eq!(code, 0, "{err}");
    let j: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    assert_eq!(j["scans"], 2, "{j}");
    assert!((j["accuracy"].as_f64().unwrap() - 1.0).abs() < 1e-12, "{j}");
    let (code, _, err) = eval(&["--subset", "val"]);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("no scan of") && err.contains("subset val"),
        "{err}"
    );
    // with sequence 08 beside it, the dataset has a val set: the default is val again
    common::copy_tree(&seq.join("99"), &seq.join("08"));
    common::copy_tree(
        &seq.join("99/labels"),
        &pred.path().join("sequences/08/predictions"),
    );
    let (code, stdout, err) = eval(&["--json"]);
    assert_eq!(code, 0, "{err}");
    let j: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    // 2 of the 4 scans: sequence 08's alone
    assert_eq!(j["scans"], 2, "{j}");
}

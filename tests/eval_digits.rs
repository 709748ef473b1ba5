//! `lasermix eval --json` equals each benchmark's own scoring code to every printed digit (the
//! floats compared with `==`, which for shortest round-trip printing is the same as comparing the
//! digits), on 20 random prediction sets each:
//!
//! - semantic-kitti-api: `auxiliary/np_ioueval.py` (`iouEval`, from PyPI `semantic-kitti-api`
//!   0.1) driven as `evaluate_semantics.py --codalab` drives it (label & 0xFFFF, `remap_lut`,
//!   `addBatch` per scan, `getacc`, `getIoU`), its `scores.txt` written with `yaml.dump` and read
//!   back;
//! - mmdet3d: `mmdet3d/evaluation/functional/seg_eval.py` (`seg_eval`, from PyPI `mmdet3d` 1.4.0,
//!   loaded from the installed file without the package's `__init__`, which needs torch; its
//!   logging stood in);
//! - the nuScenes devkit: `LidarSegEval(nusc, results_folder, eval_set).evaluate()` on a
//!   synthetic dataroot, as `nuscenes/eval/lidarseg/evaluate.py` runs it.
//!
//! The means are where the digits used to differ: numpy adds them pairwise
//! (src/eval/numpy_sum.rs).

mod common;

use common::predictions::Mix;
use common::Need;
use lasermix::core::kind::Kind;
use lasermix::input::dataset::Dataset;
use std::path::{Path, PathBuf};

const SETS: u64 = 20;

/// The tests' Python imports every module of `modules`, else a SKIP naming `need`.
fn python_or_skip(modules: &[&str], need: Need) -> bool {
    if !common::numpy_or_skip("the reference scoring does not run") {
        return false;
    }
    for m in modules {
        if !common::python_imports(m) {
            common::skip(
                need,
                &format!("the Python module {m} is absent (scripts/test installs it); the reference scoring does not run"),
            );
            return false;
        }
    }
    true
}

/// A prediction set's rule: each point keeps its class with probability `keep`/100, else takes
/// one of `wrong` (a random subset of the classes, so that some classes are never predicted).
struct SetRule {
    keep: u64,
    wrong: Vec<u8>,
}

fn rule(rng: &mut Mix, classes: u8, first: u8) -> SetRule {
    let keep = 5 + rng.below(90);
    let mut wrong: Vec<u8> = (first..=classes).filter(|_| rng.below(3) > 0).collect();
    if wrong.is_empty() {
        wrong.push(first);
    }
    SetRule { keep, wrong }
}

fn f64s(v: &serde_json::Value) -> Vec<Option<f64>> {
    v.as_array()
        .unwrap_or_else(|| panic!("not an array: {v}"))
        .iter()
        .map(|x| x.as_f64())
        .collect()
}

/// `want` equals `got` bit for bit (None: NaN in the reference, null in lasermix's JSON).
fn same(got: &serde_json::Value, want: &serde_json::Value, what: &str) {
    let (g, w) = (got.as_f64(), want.as_f64());
    assert!(
        g.map(f64::to_bits) == w.map(f64::to_bits),
        "{what}: lasermix {got} vs reference {want}"
    );
}

/// semantic-kitti-api's `evaluate_semantics.py --codalab` and mmdet3d's `seg_eval` over each set
/// of prediction files.
const KITTI_REFERENCES: &str = r#"
import contextlib, importlib.util, io, json, sys, types
import numpy as np
import yaml
from auxiliary.np_ioueval import iouEval
mmengine, logging = types.ModuleType("mmengine"), types.ModuleType("mmengine.logging")
logging.print_log = lambda *args, **kwargs: None
sys.modules["mmengine"], sys.modules["mmengine.logging"] = mmengine, logging
where = importlib.util.find_spec("mmdet3d").submodule_search_locations[0]
spec = importlib.util.spec_from_file_location("seg_eval", where + "/evaluation/functional/seg_eval.py")
seg_eval = importlib.util.module_from_spec(spec)
spec.loader.exec_module(seg_eval)

DATA, sets = json.loads(sys.argv[1]), json.loads(sys.argv[2])
class_strings = {int(k): v for k, v in DATA["labels"].items()}
class_remap = {int(k): v for k, v in DATA["learning_map"].items()}
class_inv_remap = {int(k): v for k, v in DATA["learning_map_inv"].items()}
class_ignore = {int(k): v for k, v in DATA["learning_ignore"].items()}
nr_classes = len(class_inv_remap)
maxkey = max(class_remap.keys())
remap_lut = np.zeros((maxkey + 100), dtype=np.int32)
remap_lut[list(class_remap.keys())] = list(class_remap.values())
ignore = [int(cl) for cl, ign in class_ignore.items() if ign]
C = nr_classes - 1
label2cat = {i: class_strings[class_inv_remap[i + 1]] for i in range(C)}
label2cat[C] = "unlabeled"
out = []
for pairs in sets:
    with contextlib.redirect_stdout(io.StringIO()):
        evaluator = iouEval(nr_classes, ignore)
    gts, preds = [], []
    for label_file, pred_file in pairs:
        label = np.fromfile(label_file, dtype=np.int32).reshape((-1)) & 0xFFFF
        label = remap_lut[label]
        pred = np.fromfile(pred_file, dtype=np.int32).reshape((-1)) & 0xFFFF
        pred = remap_lut[pred]
        evaluator.addBatch(pred, label)
        gts.append(np.where(label == 0, C, label - 1))
        preds.append(np.where(pred == 0, C, pred - 1))
    m_accuracy = evaluator.getacc()
    m_jaccard, class_jaccard = evaluator.getIoU()
    results = {"accuracy_mean": float(m_accuracy), "iou_mean": float(m_jaccard)}
    for i, jacc in enumerate(class_jaccard):
        if i not in ignore:
            results["iou_" + class_strings[class_inv_remap[i]]] = float(jacc)
    scores = yaml.safe_load(yaml.dump(results, default_flow_style=False))
    ret = seg_eval.seg_eval(gts, preds, label2cat, C)
    nan = lambda v: None if v != v else v
    out.append({
        "accuracy_mean": scores["accuracy_mean"], "iou_mean": scores["iou_mean"],
        "iou": [scores["iou_" + class_strings[class_inv_remap[i]]] for i in range(1, nr_classes)],
        "mm_iou": [nan(ret[label2cat[i]]) for i in range(C)],
        "mm_miou": nan(ret["miou"]), "mm_acc": nan(ret["acc"]), "mm_acc_cls": nan(ret["acc_cls"]),
    })
print(json.dumps(out))
"#;

/// Writes one KITTI prediction set under `dir` (raw ids of the classes the rule picks): the
/// (label, prediction) file pairs.
fn kitti_set(ds: &Dataset, dir: &Path, r: &SetRule, rng: &mut Mix) -> Vec<[PathBuf; 2]> {
    let inv = &ds.label_map.learning_map_inv;
    let mut pairs = Vec::new();
    for s in &ds.scans {
        let gt = s.labels.clone().expect("synth labels every scan");
        let pred: Vec<u8> = std::fs::read(&gt)
            .unwrap()
            .chunks_exact(4)
            .flat_map(|b| {
                let raw = u32::from_le_bytes([b[0], b[1], b[2], b[3]]);
                let p = if rng.below(100) < r.keep {
                    raw & 0xFFFF
                } else {
                    inv[r.wrong[rng.below(r.wrong.len() as u64) as usize] as usize]
                };
                p.to_le_bytes()
            })
            .collect();
        let (seq, frame) = s.id.split_once('/').unwrap();
        let p = dir.join(format!("sequences/{seq}/predictions/{frame}.label"));
        std::fs::create_dir_all(p.parent().unwrap()).unwrap();
        std::fs::write(&p, pred).unwrap();
        pairs.push([gt, p]);
    }
    pairs
}

/// The label map as semantic-kitti.yaml spells it (labels, learning_map, learning_map_inv,
/// learning_ignore), from lasermix's built-in SemanticKITTI map.
fn kitti_yaml_data(ds: &Dataset) -> serde_json::Value {
    let m = &ds.label_map;
    let ignore: serde_json::Map<String, serde_json::Value> = (0..m.learning_map_inv.len())
        .map(|c| (c.to_string(), serde_json::json!(c == 0)))
        .collect();
    serde_json::json!({
        "labels": m.raw_names.iter().map(|(k, v)| (k.to_string(), serde_json::json!(v))).collect::<serde_json::Map<_, _>>(),
        "learning_map": m.learning_map.iter().map(|(k, v)| (k.to_string(), serde_json::json!(v))).collect::<serde_json::Map<_, _>>(),
        "learning_map_inv": m.learning_map_inv.iter().enumerate().map(|(c, v)| (c.to_string(), serde_json::json!(v))).collect::<serde_json::Map<_, _>>(),
        "learning_ignore": ignore,
    })
}

#[test]
fn kitti_scores_equal_evaluate_semantics_and_seg_eval_to_the_last_digit() {
    if !python_or_skip(&["yaml", "auxiliary.np_ioueval"], Need::SemanticKittiApi)
        || !python_or_skip(&["terminaltables"], Need::Mmdet3d)
    {
        return;
    }
    // mmdet3d's package __init__ needs torch and mmcv: only its file is looked for
    let finds = "import importlib.util, sys; sys.exit(importlib.util.find_spec('mmdet3d') is None)";
    if !common::python_imports(&format!("sys; exec({finds:?})")) {
        common::skip(
            Need::Mmdet3d,
            "mmdet3d's files are not installed (scripts/test installs them); seg_eval does not run",
        );
        return;
    }
    let data = common::synth(Kind::SemanticKitti, 2, 2, Some(256), 31);
    let ds = Dataset::open(data.path(), &Default::default()).unwrap();
    let out = tempfile::tempdir().unwrap();
    let mut rng = Mix(2026);
    let classes = (ds.label_map.learning_map_inv.len() - 1) as u8;
    let mut sets = Vec::new();
    for k in 0..SETS {
        let r = rule(&mut rng, classes, 0);
        let pairs = kitti_set(&ds, &out.path().join(format!("set{k}")), &r, &mut rng);
        sets.push(
            pairs
                .iter()
                .map(|[g, p]| serde_json::json!([common::s(g), common::s(p)]))
                .collect::<Vec<_>>(),
        );
    }
    let want = common::python_json(
        KITTI_REFERENCES,
        &[
            &kitti_yaml_data(&ds).to_string(),
            &serde_json::json!(sets).to_string(),
        ],
    );
    let root = common::s(data.path());
    let mut means = std::collections::BTreeSet::new();
    for k in 0..SETS as usize {
        let dir = out.path().join(format!("set{k}"));
        let w = &want[k];
        let got = common::json(&[
            "eval",
            root,
            "--predictions",
            common::s(&dir),
            "--subset",
            "all",
            "--json",
        ]);
        same(&got["miou"], &w["iou_mean"], &format!("set {k}: iou_mean"));
        same(
            &got["accuracy"],
            &w["accuracy_mean"],
            &format!("set {k}: accuracy_mean"),
        );
        for (c, (g, x)) in f64s(&got["iou"]).iter().zip(f64s(&w["iou"])).enumerate() {
            assert_eq!(
                g.map(f64::to_bits),
                x.map(f64::to_bits),
                "set {k}: iou of class {}",
                c + 1
            );
        }
        let mm = common::json(&[
            "eval",
            root,
            "--predictions",
            common::s(&dir),
            "--subset",
            "all",
            "--protocol",
            "mmdet3d",
            "--json",
        ]);
        same(
            &mm["miou"],
            &w["mm_miou"],
            &format!("set {k}: mmdet3d miou"),
        );
        same(
            &mm["accuracy"],
            &w["mm_acc"],
            &format!("set {k}: mmdet3d acc"),
        );
        same(
            &mm["class_accuracy"],
            &w["mm_acc_cls"],
            &format!("set {k}: mmdet3d acc_cls"),
        );
        for (c, (g, x)) in f64s(&mm["iou"]).iter().zip(f64s(&w["mm_iou"])).enumerate() {
            assert_eq!(
                g.map(f64::to_bits),
                x.map(f64::to_bits),
                "set {k}: mmdet3d iou of class {c}"
            );
        }
        means.insert(got["miou"].to_string());
    }
    // the sets differ: the comparison covered 20 different results
    assert_eq!(means.len(), SETS as usize, "{means:?}");
}

/// The devkit's `LidarSegEval` over each results folder, its dict as `evaluate.py` prints it
/// (json.dumps), NaN as null; its splits cut to the scenes of the synthetic dataroot.
const DEVKIT_REFERENCE: &str = r#"
import json, math, sys
from nuscenes import NuScenes
from nuscenes.eval.lidarseg.evaluate import LidarSegEval
version, dataroot, eval_set, folders = sys.argv[1], sys.argv[2], sys.argv[3], json.loads(sys.argv[4])
nusc = NuScenes(version=version, dataroot=dataroot, verbose=False)
# the official splits name 850 scenes; a synthetic dataroot has a few of them: each split is
# restricted to the scenes present (get_samples_in_eval_set looks every name up)
import nuscenes.eval.lidarseg.utils as lidarseg_utils
official = lidarseg_utils.create_splits_scenes
present = {scene["name"] for scene in nusc.scene}
lidarseg_utils.create_splits_scenes = lambda verbose=False: {
    split: [name for name in names if name in present] for split, names in official(verbose=verbose).items()}
nan = lambda v: None if math.isnan(v) else v
out = []
for folder in folders:
    r = json.loads(json.dumps(LidarSegEval(nusc, folder, eval_set, verbose=False).evaluate()))
    out.append({"iou": [nan(v) for v in list(r["iou_per_class"].values())[1:]],
                "miou": nan(r["miou"]), "fw_iou": nan(r["freq_weighted_iou"])})
print(json.dumps(out))
"#;

#[test]
fn nuscenes_scores_equal_the_devkits_lidarseg_eval_to_the_last_digit() {
    if !python_or_skip(&["pyquaternion"], Need::Devkit) {
        return;
    }
    let probe = format!(
        "{}from nuscenes.eval.lidarseg.evaluate import LidarSegEval",
        common::DEVKIT_STUBS
    );
    let ok = std::process::Command::new(common::python())
        .args(["-c", &probe])
        .output()
        .is_ok_and(|o| o.status.success());
    if !ok {
        common::skip(
            Need::Devkit,
            "the nuScenes devkit does not import (scripts/test installs it)",
        );
        return;
    }
    let data = common::synth(Kind::NuScenes, 2, 3, Some(256), 17);
    let ds = Dataset::open(data.path(), &Default::default()).unwrap();
    // the devkit scores one split: the one of the first scene
    let subset = ds.scans[0].subset;
    let scans: Vec<_> = ds.scans.iter().filter(|s| s.subset == subset).collect();
    let out = tempfile::tempdir().unwrap();
    let mut rng = Mix(77);
    let mut folders = Vec::new();
    for k in 0..SETS {
        let r = rule(&mut rng, 16, 1);
        let dir = out.path().join(format!("set{k}"));
        for s in &scans {
            let fine = std::fs::read(s.labels.as_ref().unwrap()).unwrap();
            let pred: Vec<u8> = fine
                .iter()
                .map(|&f| {
                    let c = ds.label_map.class_of(f as u32).unwrap();
                    if c > 0 && rng.below(100) < r.keep {
                        c
                    } else {
                        r.wrong[rng.below(r.wrong.len() as u64) as usize]
                    }
                })
                .collect();
            let p = dir
                .join("lidarseg")
                .join(subset.name())
                .join(format!("{}_lidarseg.bin", s.id));
            std::fs::create_dir_all(p.parent().unwrap()).unwrap();
            std::fs::write(&p, pred).unwrap();
        }
        folders.push(common::s(&dir).to_string());
    }
    let want = common::python_json(
        &format!("{}{DEVKIT_REFERENCE}", common::DEVKIT_STUBS),
        &[
            "v1.0-trainval",
            common::s(data.path()),
            subset.name(),
            &serde_json::json!(folders).to_string(),
        ],
    );
    let mut means = std::collections::BTreeSet::new();
    for (k, dir) in folders.iter().enumerate() {
        let w = &want[k];
        let got = common::json(&[
            "eval",
            common::s(data.path()),
            "--predictions",
            dir,
            "--subset",
            subset.name(),
            "--json",
        ]);
        assert_eq!(got["scans"], scans.len(), "set {k}");
        same(&got["miou"], &w["miou"], &format!("set {k}: miou"));
        same(
            &got["fw_iou"],
            &w["fw_iou"],
            &format!("set {k}: freq_weighted_iou"),
        );
        for (c, (g, x)) in f64s(&got["iou"]).iter().zip(f64s(&w["iou"])).enumerate() {
            assert_eq!(
                g.map(f64::to_bits),
                x.map(f64::to_bits),
                "set {k}: iou of class {}",
                c + 1
            );
        }
        means.insert(got["miou"].to_string());
    }
    assert_eq!(means.len(), SETS as usize, "{means:?}");
}

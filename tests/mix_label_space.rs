//! `mix --label-space` on nuScenes inputs (issue 11, case 18): the outputs' `.label` ids and the
//! `OUT/lasermix-labels.yaml` written beside them read back, through lasermix's own label-config
//! reader and through numpy with that YAML, as the classes of the input points, point for point.
//!
//! The pair is mixed with `mix3d` (output 1 = A's points then B's), so output point i is input
//! point i of A ++ B. The input classes come from the dataset read with lasermix's built-in
//! nuScenes map (the devkit's fine → challenge mapping); the SemanticKITTI classes expected under
//! `--label-space semantickitti` come from the table below, by class name (docs/mixing.md, "Label
//! space"; class names and ids of semantic-kitti-api's `config/semantic-kitti.yaml`).

mod common;
use common::{run, s};
use lasermix::core::kind::Kind;
use lasermix::input::dataset::{Dataset, OpenOptions};
use lasermix::input::labels::{ClassIndexing, LabelMap};
use std::path::{Path, PathBuf};

/// nuScenes challenge class → the SemanticKITTI class it is written as (docs/mixing.md).
fn kitti_class_of(nuscenes_class: &str) -> &'static str {
    match nuscenes_class {
        "car" => "car",
        "bicycle" => "bicycle",
        "motorcycle" => "motorcycle",
        "truck" => "truck",
        "bus" | "construction_vehicle" | "trailer" => "other-vehicle",
        "pedestrian" => "person",
        "driveable_surface" => "road",
        "other_flat" => "other-ground",
        "sidewalk" => "sidewalk",
        "terrain" => "terrain",
        "vegetation" => "vegetation",
        // barrier, traffic_cone, manmade and nuScenes' own ignore: no counterpart, ignored
        _ => "unlabeled",
    }
}

struct Mixed {
    _dir: tempfile::TempDir,
    _input: tempfile::TempDir,
    out: PathBuf,
    /// the nuScenes classes (0 = ignore, 1..16) of A's points then B's
    input_classes: Vec<u8>,
    code: i32,
    err: String,
}

fn mix(extra: &[&str]) -> Mixed {
    let input = common::synth(Kind::NuScenes, 1, 3, Some(256), 11);
    let ds = Dataset::open(input.path(), &Default::default()).unwrap();
    let map = LabelMap::nuscenes();
    let mut input_classes = Vec::new();
    for r in [&ds.scans[0], &ds.scans[2]] {
        let raw = ds.load(r, Default::default()).unwrap().scan.labels.unwrap();
        input_classes.extend(
            map.map_labels(&raw, Path::new("input"), ClassIndexing::Ignore0)
                .unwrap(),
        );
    }
    let d = tempfile::tempdir().unwrap();
    let pairs = d.path().join("pairs.txt");
    std::fs::write(&pairs, format!("{} {}\n", ds.scans[0].id, ds.scans[2].id)).unwrap();
    let out = d.path().join("out");
    let mut args = vec![
        "mix",
        s(input.path()),
        "--pairs",
        s(&pairs),
        "--out",
        s(&out),
        "--strategy",
        "mix3d",
        "--quiet",
    ];
    args.extend_from_slice(extra);
    let (code, _, err) = run(&args);
    Mixed {
        _dir: d,
        _input: input,
        out,
        input_classes,
        code,
        err,
    }
}

/// Output 1's classes read by lasermix with `--label-config OUT/lasermix-labels.yaml`, and the
/// class names of that map.
fn read_back(out: &Path) -> (Vec<u8>, Vec<String>) {
    let yaml = out.join("lasermix-labels.yaml");
    let opts = OpenOptions {
        label_config: Some(yaml.clone()),
        ..Default::default()
    };
    let ds = Dataset::open(out, &opts).unwrap();
    assert_eq!(
        ds.kind,
        Kind::SemanticKitti,
        "the outputs are a KITTI layout"
    );
    let r = ds.scans.iter().find(|r| r.id == "00/000000").unwrap();
    let raw = ds.load(r, Default::default()).unwrap().scan.labels.unwrap();
    let classes = ds
        .label_map
        .map_labels(&raw, &yaml, ClassIndexing::Ignore0)
        .unwrap();
    // the command line reads them with that YAML too
    let (code, _, err) = run(&["info", s(out), "--label-config", s(&yaml), "--json"]);
    assert_eq!(code, 0, "{err}");
    (classes, ds.label_map.class_names.clone())
}

/// numpy, with the YAML parsed by PyYAML when present, else by the few lines below (the file is
/// lasermix's own, one `key: value` per line): output 1's `label & 0xFFFF` through `learning_map`
/// must equal `expected.npy`; `content` must cover every id of `learning_map` and sum to 1.
const NUMPY_CHECK: &str = r##"
import sys, numpy as np
out, expected = sys.argv[1], np.load(sys.argv[2])
text = open(out + "/lasermix-labels.yaml").read()
try:
    import yaml
    cfg = yaml.safe_load(text)
except ImportError:
    cfg, sec = {}, None
    for line in text.splitlines():
        body = line.split(" #")[0].rstrip()
        if not body or body.startswith("#"):
            continue
        if not body.startswith(" "):
            sec = body.rstrip(":")
            cfg[sec] = {}
            continue
        if sec == "split":
            continue
        k, v = body.strip().split(":", 1)
        cfg[sec][int(k)] = v.strip()
    for sec in ("learning_map", "learning_map_inv"):
        cfg[sec] = {k: int(v) for k, v in cfg[sec].items()}
    cfg["content"] = {k: float(v) for k, v in cfg["content"].items()}
for sec in ("labels", "color_map", "learning_map", "learning_map_inv", "content"):
    assert sec in cfg, "no section " + sec
lut = np.zeros(max(cfg["learning_map"]) + 1, dtype=np.int64) - 1
for k, v in cfg["learning_map"].items():
    lut[k] = v
sem = np.fromfile(out + "/sequences/00/labels/000000.label", dtype=np.uint32) & 0xFFFF
assert sem.shape == expected.shape, (sem.shape, expected.shape)
got = lut[sem]
bad = np.nonzero(got != expected)[0]
assert bad.size == 0, "point %d: class %d, expected %d" % (bad[0], got[bad[0]], expected[bad[0]])
assert set(cfg["content"]) == set(cfg["learning_map"]), "content ids"
assert abs(sum(cfg["content"].values()) - 1.0) < 1e-9, sum(cfg["content"].values())
print("ok", sem.size)
"##;

fn numpy_check(out: &Path, expected: &[u8]) {
    if !common::numpy_or_skip("the numpy read-back does not run") {
        return;
    }
    let npy = out.parent().unwrap().join("expected.npy");
    lasermix::input::formats::npy::write(&npy, &[expected.len()], expected).unwrap();
    let o = std::process::Command::new(common::python())
        .args(["-c", NUMPY_CHECK, s(out), s(&npy)])
        .output()
        .unwrap();
    assert!(
        o.status.success(),
        "numpy: {}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
}

#[test]
fn nuscenes_space_reads_back_as_the_input_classes() {
    let m = mix(&["--label-space", "nuscenes"]);
    assert_eq!(m.code, 0, "{}", m.err);
    let (classes, names) = read_back(&m.out);
    assert_eq!(classes, m.input_classes, "lasermix with the written YAML");
    // lasermix reads the classes back under the devkit's 16 names (the YAML's `class_names`),
    // where semantic-kitti-api would name each after its raw id in `learning_map_inv`
    let nus = LabelMap::nuscenes();
    assert_eq!(names, nus.class_names);
    assert_eq!(names[3], "bus");
    let yaml = std::fs::read_to_string(m.out.join("lasermix-labels.yaml")).unwrap();
    assert!(
        yaml.contains("learning_map_inv:\n  0: 0\n  1: 9\n  2: 14\n  3: 15\n"),
        "{yaml}"
    );
    assert!(
        yaml.contains(
            "class_names: # lasermix's: class -> name\n  0: \"ignore\"\n  1: \"barrier\"\n"
        ),
        "{yaml}"
    );
    numpy_check(&m.out, &m.input_classes);
    // the default for nuScenes inputs is the same bytes
    let d = mix(&[]);
    assert_eq!(d.code, 0, "{}", d.err);
    assert_eq!(
        common::tree_bytes(&d.out),
        common::tree_bytes(&m.out),
        "--label-space nuscenes is the default"
    );
}

#[test]
fn semantickitti_space_writes_semantickitti_ids() {
    let m = mix(&["--label-space", "semantickitti"]);
    assert_eq!(m.code, 0, "{}", m.err);
    let nus = LabelMap::nuscenes();
    let kitti = LabelMap::semantickitti();
    let expected: Vec<u8> = m
        .input_classes
        .iter()
        .map(|&c| {
            let want = kitti_class_of(&nus.class_names[c as usize]);
            kitti.class_names.iter().position(|n| n == want).unwrap() as u8
        })
        .collect();
    // the synthetic scenes hold cars, road and vegetation, and barrier/manmade (ignored here)
    for c in ["car", "road", "vegetation", "unlabeled"] {
        let i = kitti.class_names.iter().position(|n| n == c).unwrap() as u8;
        assert!(expected.contains(&i), "no {c} point in the test data");
    }
    let (classes, names) = read_back(&m.out);
    assert_eq!(names, kitti.class_names, "the YAML is SemanticKITTI's map");
    assert_eq!(classes, expected, "lasermix with the written YAML");
    // a SemanticKITTI loader with its own built-in map (no YAML) reads the same classes
    let ds = Dataset::open(&m.out, &Default::default()).unwrap();
    let raw = ds
        .load(&ds.scans[0], Default::default())
        .unwrap()
        .scan
        .labels
        .unwrap();
    let builtin = kitti
        .map_labels(&raw, Path::new("out"), ClassIndexing::Ignore0)
        .unwrap();
    assert_eq!(builtin, expected);
    // reference ids of semantic-kitti.yaml: car 10, road 40, vegetation 70
    let sem: std::collections::BTreeSet<u32> = raw.iter().map(|r| r & 0xFFFF).collect();
    assert!(
        sem.contains(&10) && sem.contains(&40) && sem.contains(&70),
        "{sem:?}"
    );
    numpy_check(&m.out, &expected);
    // semantic-kitti-api's own config/semantic-kitti.yaml reads them as the same classes
    if let Some(cfg) = common::shared("config/semantic-kitti.yaml") {
        let opts = OpenOptions {
            label_config: Some(cfg.clone()),
            ..Default::default()
        };
        let ds = Dataset::open(&m.out, &opts).unwrap();
        let r = ds.scans.iter().find(|r| r.id == "00/000000").unwrap();
        let raw = ds.load(r, Default::default()).unwrap().scan.labels.unwrap();
        let classes = ds
            .label_map
            .map_labels(&raw, &cfg, ClassIndexing::Ignore0)
            .unwrap();
        assert_eq!(classes, expected, "with semantic-kitti-api's config");
    }
}

/// `OUT/lasermix-labels.yaml` read as semantic-kitti-api's `evaluate_semantics.py` reads its
/// `--data_cfg` (every key, in its order: `labels`, `learning_map`, `learning_map_inv`,
/// `learning_ignore`, then `split[--split]` for the sequences) and driven as it drives
/// `np_ioueval.iouEval` (the labels as their own predictions: every present class scores 1), then
/// as RangeNet++'s `parser.py` reads it (`split` train/valid/test, `color_map`, `content` through
/// `learning_map` into per-class frequencies).
const EVALUATE_SEMANTICS: &str = r##"
import os, sys, numpy as np, yaml, contextlib, io
from auxiliary.np_ioueval import iouEval
dataset, data_cfg = sys.argv[1], sys.argv[2]
DATA = yaml.safe_load(open(data_cfg, 'r'))
class_strings = DATA["labels"]
class_remap = DATA["learning_map"]
class_inv_remap = DATA["learning_map_inv"]
class_ignore = DATA["learning_ignore"]
nr_classes = len(class_inv_remap)
maxkey = max(class_remap.keys())
remap_lut = np.zeros((maxkey + 100), dtype=np.int32)
remap_lut[list(class_remap.keys())] = list(class_remap.values())
ignore = [cl for cl, ign in class_ignore.items() if ign]
assert ignore == [0], ignore
with contextlib.redirect_stdout(io.StringIO()):
    evaluator = iouEval(nr_classes, ignore)
    evaluator.reset()
test_sequences = DATA["split"]["train"]
label_names = []
for sequence in test_sequences:
    sequence = '{0:02d}'.format(int(sequence))
    label_paths = os.path.join(dataset, "sequences", sequence, "labels")
    label_names += [os.path.join(dp, f) for dp, dn, fn in os.walk(os.path.expanduser(label_paths)) for f in fn if ".label" in f]
label_names.sort()
assert label_names, "no label files in the train split"
present = set()
for label_file in label_names:
    label = np.fromfile(label_file, dtype=np.int32).reshape((-1)) & 0xFFFF
    label = remap_lut[label]
    present |= set(int(c) for c in np.unique(label))
    evaluator.addBatch(label, label)
m_accuracy = evaluator.getacc()
m_jaccard, class_jaccard = evaluator.getIoU()
assert m_accuracy == 1.0, m_accuracy
for i, jacc in enumerate(class_jaccard):
    if i not in ignore and i in present:
        assert jacc == 1.0, (class_strings[class_inv_remap[i]], jacc)
# RangeNet++'s parser.py and trainer.py
for part in ("train", "valid", "test"):
    assert isinstance(DATA["split"][part], list), part
color_map = DATA["color_map"]
assert all(len(color_map[k]) == 3 for k in class_remap), "a raw id without a colour"
content = np.zeros(nr_classes, dtype=np.float32)
for cl, freq in DATA["content"].items():
    content[class_remap[cl]] += freq
assert abs(content.sum() - 1.0) < 1e-6, content.sum()
print(len(label_names), "scans,", len(present), "classes")
"##;

#[test]
fn the_label_yaml_loads_in_evaluate_semantics_and_rangenet_loaders() {
    if !common::numpy_or_skip("evaluate_semantics.py's reading of the YAML does not run") {
        return;
    }
    if !common::python_imports("yaml") || !common::python_imports("auxiliary.np_ioueval") {
        common::skip(
            common::Need::SemanticKittiApi,
            "PyYAML or semantic-kitti-api's auxiliary.np_ioueval is absent (scripts/test installs them); evaluate_semantics.py's reading of the YAML does not run",
        );
        return;
    }
    for space in ["nuscenes", "semantickitti"] {
        let m = mix(&["--label-space", space]);
        assert_eq!(m.code, 0, "{}", m.err);
        let yaml = m.out.join("lasermix-labels.yaml");
        let o = std::process::Command::new(common::python())
            .args(["-c", EVALUATE_SEMANTICS, s(&m.out), s(&yaml)])
            .output()
            .unwrap();
        assert!(
            o.status.success(),
            "--label-space {space}: {}{}",
            String::from_utf8_lossy(&o.stdout),
            String::from_utf8_lossy(&o.stderr)
        );
        // lasermix reads it back too (learning_ignore and split are not in its way)
        read_back(&m.out);
    }
}

#[test]
fn label_space_is_refused_for_other_datasets() {
    let root = common::fixture("semantickitti-tiny");
    let d = tempfile::tempdir().unwrap();
    std::fs::write(d.path().join("pairs.txt"), "00/000000 00/000001\n").unwrap();
    for space in ["nuscenes", "semantickitti", "kitti"] {
        let (code, _, err) = run(&[
            "mix",
            s(&root),
            "--pairs",
            s(&d.path().join("pairs.txt")),
            "--out",
            s(&d.path().join("out")),
            "--label-space",
            space,
        ]);
        assert_eq!(code, 2, "{space}: {err}");
        assert!(err.contains("--label-space"), "{err}");
    }
    assert!(!d.path().join("out").exists());
    let (_, help, _) = run(&["mix", "--help"]);
    assert!(help.contains("--label-space") && help.contains("lasermix-labels.yaml"));
}

//! `lasermix eval --model`: ONNX models through ONNX Runtime. A model run on the real scan gives,
//! point for point, what Python onnxruntime gives on semantic-kitti-api's projection normalised as
//! docs/eval.md says (direct back-projection); every wrong model fails before the first scan,
//! naming the model and the mismatch; `--write-predictions` then `--predictions` reproduces the
//! report; the committed models are what scripts/make-models writes. Tests needing ONNX Runtime
//! (the `onnxruntime` Python package) print SKIP without it.

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;

fn model(name: &str) -> PathBuf {
    common::fixture("models").join(name)
}

use common::ort::{python_has, run as run_with, venv as ort_venv};

fn json_with(venv: &Path, args: &[&str]) -> serde_json::Value {
    let (code, out, err) = run_with(venv, args);
    assert_eq!(code, 0, "lasermix {args:?}: {err}");
    serde_json::from_str(&out).unwrap()
}

#[test]
fn committed_models_are_what_make_models_writes() {
    if !python_has("onnx") {
        common::skip(
            common::Need::Onnx,
            "the onnx Python package is not installed (scripts/test installs it)",
        );
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("scripts/make-models");
    let out = Command::new(common::python())
        .arg(&script)
        .arg(dir.path())
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let made = common::tree_bytes(dir.path());
    let committed = common::tree_bytes(&common::fixture("models"));
    assert_eq!(
        made.keys().collect::<Vec<_>>(),
        committed.keys().collect::<Vec<_>>()
    );
    for (name, bytes) in &made {
        assert!(
            committed[name] == *bytes,
            "fixtures/models/{name} differs from scripts/make-models' output"
        );
        assert!(bytes.len() < 16 * 1024, "{name} is small");
    }
}

#[test]
fn a_missing_runtime_says_how_to_install_it() {
    let data = common::synth(lasermix::core::kind::Kind::SemanticKitti, 1, 1, Some(64), 1);
    let m = model("range_conv_k20.onnx");
    let out = common::lasermix()
        .args([
            "eval",
            common::s(data.path()),
            "--model",
            common::s(&m),
            "--subset",
            "all",
        ])
        .env("ORT_DYLIB_PATH", "/nonexistent/libonnxruntime.so")
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.contains("pip install onnxruntime") && err.contains("/nonexistent/libonnxruntime.so"),
        "{err}"
    );
}

/// Issue 25, point 7: the project's own `.venv` (what scripts/test makes) in the current folder is
/// where ONNX Runtime is found, unactivated: no `VIRTUAL_ENV`, no python3 on the PATH.
#[test]
fn the_venv_of_the_current_folder_is_found_without_activating_it() {
    let Some(venv) = ort_venv() else { return };
    if venv.as_os_str().is_empty() {
        common::skip(
            common::Need::Onnxruntime,
            "onnxruntime is python3's, not a virtual environment's: no .venv to find",
        );
        return;
    }
    let data = common::synth(lasermix::core::kind::Kind::SemanticKitti, 1, 1, Some(64), 1);
    let work = tempfile::tempdir().unwrap();
    std::os::unix::fs::symlink(&venv, work.path().join(".venv")).unwrap();
    let m = model("range_conv_k20.onnx");
    let out = common::lasermix()
        .args([
            "eval",
            common::s(data.path()),
            "--model",
            common::s(&m),
            "--subset",
            "all",
            "--json",
        ])
        .current_dir(work.path())
        .env_remove("VIRTUAL_ENV")
        .env_remove("ORT_DYLIB_PATH")
        .env_remove("PYTHONPATH")
        .env("PATH", "/nonexistent")
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(0), "{err}");
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert!(v["miou"].is_number(), "{v}");
    // elsewhere, the message says where lasermix looks
    let out = common::lasermix()
        .args([
            "eval",
            common::s(data.path()),
            "--model",
            common::s(&m),
            "--subset",
            "all",
        ])
        .current_dir(data.path())
        .env_remove("VIRTUAL_ENV")
        .env_remove("ORT_DYLIB_PATH")
        .env("PATH", "/nonexistent")
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("./.venv"), "{err}");
}

#[test]
fn each_wrong_model_fails_before_the_first_scan() {
    let Some(venv) = ort_venv() else { return };
    // every scan of this dataset is unreadable: a model error (not a scan error) proves the model
    // was checked before any scan was read
    let data = common::synth(lasermix::core::kind::Kind::SemanticKitti, 1, 2, Some(64), 2);
    for f in ["000000.bin", "000001.bin"] {
        std::fs::write(data.path().join("sequences/00/velodyne").join(f), [0u8; 15]).unwrap();
    }
    let root = common::s(data.path());
    let cases = [
        ("wrong_rank.onnx", "rank 5"),
        (
            "wrong_channels.onnx",
            "C (axis 1) is 4, the configuration needs 5",
        ),
        ("wrong_k.onnx", "K = 7 logits"),
        (
            "wrong_height.onnx",
            "H (axis 2) is 32, the range image is 64x2048; give --range 32x2048 for this model; the image is the sensor's or the dataset's preset unless --range is given",
        ),
        ("wrong_dtype.onnx", "Float64, float32 is expected"),
        (
            "points_gemm_k19.onnx",
            "C (last axis) is 4, the configuration needs 3",
        ),
    ];
    for (name, mismatch) in cases {
        let m = model(name);
        let mut args = vec!["eval", root, "--model", common::s(&m), "--subset", "all"];
        if name.starts_with("points") {
            args.extend(["--channels", "x,y,z"]);
        }
        let (code, _, err) = run_with(&venv, &args);
        assert_eq!(code, 2, "{name}: {err}");
        assert!(
            err.contains(name) && err.contains(mismatch),
            "{name}: {err}"
        );
        assert!(!err.contains(".bin"), "{name}: a scan was read: {err}");
    }
    // K = 19 is right for SemanticKITTI but not for a --range other than the model's
    let m = model("range_conv_k20.onnx");
    let (code, _, err) = run_with(
        &venv,
        &[
            "eval",
            root,
            "--model",
            common::s(&m),
            "--subset",
            "all",
            "--range",
            "32x2048",
        ],
    );
    assert_eq!(code, 2);
    assert!(
        err.contains("H (axis 2) is 64, the range image is 32x2048")
            && err.contains("give --range 64x2048"),
        "{err}"
    );
    // a width other than the model's names --range and the one that fits (issue 25, point 6)
    let (code, _, err) = run_with(
        &venv,
        &[
            "eval",
            root,
            "--model",
            common::s(&m),
            "--subset",
            "all",
            "--range",
            "64x1024",
        ],
    );
    assert_eq!(code, 2);
    assert!(
        err.contains("W (axis 3) is 2048, the range image is 64x1024")
            && err.contains("give --range 64x2048 for this model"),
        "{err}"
    );
    // both sides wrong: the advice names the model's whole image at once, not one side a rerun
    let (code, _, err) = run_with(
        &venv,
        &[
            "eval",
            root,
            "--model",
            common::s(&m),
            "--subset",
            "all",
            "--range",
            "32x1024",
        ],
    );
    assert_eq!(code, 2);
    assert!(
        err.contains("H (axis 2) is 64, the range image is 32x1024")
            && err.contains("give --range 64x2048 for this model"),
        "{err}"
    );
    // the right model does read the scans, and they fail
    let (code, _, err) = run_with(
        &venv,
        &["eval", root, "--model", common::s(&m), "--subset", "all"],
    );
    assert_ne!(code, 0);
    assert!(err.contains("000000.bin"), "{err}");
}

/// semantic-kitti-api `LaserScan.do_range_projection` in numpy (the closest point owns its pixel,
/// the lowest index at equal depth; the filled mask is proj_idx >= 0: lasermix keeps point 0's
/// pixel, see src/geometry/range_image.rs), the channels (range, x, y, z, remission) normalised
/// as (v - mean) / std * mask in float32, onnxruntime's InferenceSession.run, the argmax over
/// logits 1..19 (K = C + 1) or 0..18 (K = C, class k + 1), direct back-projection (point-wise
/// models: per point), and the classes written as raw ids through learning_map_inv.
///
/// Run twice: with numpy's own float32 arctan2 and arcsin (the reference as it runs on this CPU;
/// not correctly rounded, see tests/convert.rs) and with the correctly rounded ones (float64,
/// rounded once). `explained` marks the points whose class may differ between the two: those the
/// rounding moves to another pixel, and those whose pixel lies within the model's receptive field
/// (3 × 3: one pixel) of a pixel whose contents the rounding changes.
const REFERENCE: &str = r#"
import json, sys
import numpy as np
import onnxruntime as ort
scan_path, model_path, mode, inv = sys.argv[1], sys.argv[2], sys.argv[3], json.loads(sys.argv[4])
scan = np.fromfile(scan_path, dtype=np.float32).reshape(-1, 4)
points, remissions = scan[:, 0:3], scan[:, 3]
sess = ort.InferenceSession(model_path, providers=["CPUExecutionProvider"])
H, W = 64, 2048
depth = np.linalg.norm(points, 2, axis=1)
angles = {
    "numpy": (np.arctan2(points[:, 1], points[:, 0]), np.arcsin(points[:, 2] / depth)),
    "rounded": (np.arctan2(points[:, 1].astype(np.float64), points[:, 0].astype(np.float64)).astype(np.float32),
                np.arcsin((points[:, 2] / depth).astype(np.float64)).astype(np.float32)),
}
def project(atan, asin):
    fov_up, fov_down = 3.0 / 180.0 * np.pi, -25.0 / 180.0 * np.pi
    fov = abs(fov_down) + abs(fov_up)
    yaw = -atan
    pitch = asin
    proj_x = 0.5 * (yaw / np.pi + 1.0) * W
    proj_y = (1.0 - (pitch + abs(fov_down)) / fov) * H
    proj_x = np.maximum(0, np.minimum(W - 1, np.floor(proj_x))).astype(np.int32)
    proj_y = np.maximum(0, np.minimum(H - 1, np.floor(proj_y))).astype(np.int32)
    indices = np.arange(depth.shape[0])
    order = np.lexsort((indices, depth))[::-1]
    proj_range = np.full((H, W), -1, dtype=np.float32)
    proj_xyz = np.full((H, W, 3), -1, dtype=np.float32)
    proj_rem = np.full((H, W), -1, dtype=np.float32)
    proj_idx = np.full((H, W), -1, dtype=np.int32)
    proj_range[proj_y[order], proj_x[order]] = depth[order]
    proj_xyz[proj_y[order], proj_x[order]] = points[order]
    proj_rem[proj_y[order], proj_x[order]] = remissions[order]
    proj_idx[proj_y[order], proj_x[order]] = indices[order]
    return proj_y, proj_x, proj_range, proj_xyz, proj_rem, proj_idx
def classes(proj):
    if mode == "points":
        logits = sess.run(None, {sess.get_inputs()[0].name: scan})[0]
        return np.argmax(logits, axis=1) + 1
    proj_y, proj_x, proj_range, proj_xyz, proj_rem, proj_idx = proj
    mask = (proj_idx >= 0).astype(np.float32)
    img = np.concatenate([proj_range[None], np.transpose(proj_xyz, (2, 0, 1)), proj_rem[None]])
    mean = np.array([12.12, 10.88, 0.23, -1.04, 0.21], dtype=np.float32)
    std = np.array([12.32, 11.47, 6.91, 0.86, 0.16], dtype=np.float32)
    img = (img - mean[:, None, None]) / std[:, None, None] * mask[None]
    feeds = {"input": img[None].astype(np.float32)}
    if any(i.name == "mask" for i in sess.get_inputs()):
        feeds["mask"] = mask[None]
    logits = sess.run(None, feeds)[0][0]
    pixel = np.argmax(logits[1:], axis=0) + 1
    return pixel[proj_y, proj_x]
pa, pb = project(*angles["numpy"]), project(*angles["rounded"])
ca, cb = classes(pa), classes(pb)
moved = (pa[0] != pb[0]) | (pa[1] != pb[1])
changed = pa[5] != pb[5]
near = np.zeros((H, W), dtype=bool)
for dy in (-1, 0, 1):
    for dx in (-1, 0, 1):
        near |= np.roll(np.roll(changed, dy, axis=0), dx, axis=1)
explained = moved | (near[pa[0], pa[1]] & (mode != "points"))
lut = np.array(inv, dtype=np.uint32)
print(json.dumps({"numpy": lut[ca].tolist(), "rounded": lut[cb].tolist(),
    "explained": np.flatnonzero(explained).tolist(),
    "arctan2_rounded_differently": int(np.sum(angles["numpy"][0] != angles["rounded"][0])),
    "arcsin_rounded_differently": int(np.sum(angles["numpy"][1] != angles["rounded"][1])),
    "moved": int(np.sum(moved))}))
"#;

#[test]
fn real_scan_model_runs_equal_python_onnxruntime_point_for_point() {
    let root = shared_or_skip!("semantickitti");
    let Some(venv) = ort_venv() else { return };
    let inv =
        serde_json::json!(lasermix::input::labels::LabelMap::semantickitti().learning_map_inv)
            .to_string();
    let bin = root.join("sequences/00/velodyne/000000.bin");
    for (name, mode) in [
        ("range_conv_k20.onnx", "range"),
        ("range_mask_k20.onnx", "range"),
        ("points_gemm_k19.onnx", "points"),
    ] {
        let out = tempfile::tempdir().unwrap();
        let m = model(name);
        let j = json_with(
            &venv,
            &[
                "eval",
                common::s(&root),
                "--model",
                common::s(&m),
                "--sequences",
                "00",
                "--threads",
                "1",
                "--write-predictions",
                common::s(out.path()),
                "--json",
            ],
        );
        assert_eq!(j["scans"], 1, "{name}");
        let got: Vec<u32> = std::fs::read(out.path().join("sequences/00/predictions/000000.label"))
            .unwrap()
            .chunks_exact(4)
            .map(|b| u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
            .collect();
        assert_eq!(got.len(), 123389);
        for (path, disable) in NUMPY_PATHS {
            let py = Command::new(common::python())
                .args(["-c", REFERENCE, common::s(&bin), common::s(&m), mode, &inv])
                .env("NPY_DISABLE_CPU_FEATURES", disable)
                .output()
                .unwrap();
            assert!(
                py.status.success(),
                "{}",
                String::from_utf8_lossy(&py.stderr)
            );
            let want: serde_json::Value = serde_json::from_slice(&py.stdout).unwrap();
            let raw = |k: &str| -> Vec<u32> {
                want[k]
                    .as_array()
                    .unwrap()
                    .iter()
                    .map(|v| v.as_u64().unwrap() as u32)
                    .collect()
            };
            let (numpy, rounded) = (raw("numpy"), raw("rounded"));
            let explained: std::collections::HashSet<usize> = want["explained"]
                .as_array()
                .unwrap()
                .iter()
                .map(|v| v.as_u64().unwrap() as usize)
                .collect();
            // the correctly rounded reference: every point
            let differ: Vec<usize> = (0..got.len()).filter(|&i| got[i] != rounded[i]).collect();
            assert!(
                differ.is_empty(),
                "{name} ({path}): {} of {} points differ from the correctly rounded reference, first {:?}",
                differ.len(),
                got.len(),
                &differ[..differ.len().min(5)]
            );
            // the reference as numpy runs it here: every point the rounding cannot reach
            let differ: Vec<usize> = (0..got.len()).filter(|&i| got[i] != numpy[i]).collect();
            let unexplained: Vec<usize> = differ
                .iter()
                .copied()
                .filter(|i| !explained.contains(i))
                .collect();
            assert!(
                unexplained.is_empty(),
                "{name} ({path}): {} points differ from numpy's run away from its rounding, first {:?}",
                unexplained.len(),
                &unexplained[..unexplained.len().min(5)]
            );
            if mode == "points" {
                assert!(
                    differ.is_empty(),
                    "{name}: a point-wise model has no angles"
                );
            }
            if mode == "points" {
                continue;
            }
            common::note(&format!(
                "{name} ({path}): numpy's float32 arctan2 rounds {} of 123389 points differently and \
                 arcsin {}; {} points move pixel and {} predictions differ from numpy's run \
                 (all within the 3 x 3 receptive field of a moved point); 0 differ from the \
                 correctly rounded reference",
                want["arctan2_rounded_differently"],
                want["arcsin_rounded_differently"],
                want["moved"],
                differ.len()
            ));
        }
        // the classes predicted are not all one
        let mut distinct = got.clone();
        distinct.sort();
        distinct.dedup();
        assert!(distinct.len() > 3, "{name}: {distinct:?}");
    }
}

/// numpy's kernels the model test compares with: as dispatched, and with AVX-512 off (the
/// path of every CPU without AVX-512; see tests/convert.rs).
const NUMPY_PATHS: [(&str, &str); 2] = [
    ("as dispatched", ""),
    ("AVX-512 off", "X86_V4 AVX512_ICL AVX512_SPR"),
];

fn same_report(a: &serde_json::Value, b: &serde_json::Value) {
    for key in [
        "protocol",
        "scans",
        "points",
        "iou",
        "miou",
        "accuracy",
        "confusion",
    ] {
        assert_eq!(a[key], b[key], "{key}");
    }
}

#[test]
fn write_predictions_then_predictions_gives_the_same_report() {
    let Some(venv) = ort_venv() else { return };
    // SemanticKITTI layout, range view with KNN back-projection and by-distance bins
    let data = common::synth(
        lasermix::core::kind::Kind::SemanticKitti,
        2,
        2,
        Some(512),
        4,
    );
    let out = tempfile::tempdir().unwrap();
    let root = common::s(data.path());
    let m = model("range_conv_k20.onnx");
    let a = json_with(
        &venv,
        &[
            "eval",
            root,
            "--model",
            common::s(&m),
            "--subset",
            "all",
            "--backproject",
            "knn",
            "--batch",
            "2",
            "--by-distance",
            "--write-predictions",
            common::s(out.path()),
            "--json",
        ],
    );
    let b = json_with(
        &venv,
        &[
            "eval",
            root,
            "--predictions",
            common::s(out.path()),
            "--subset",
            "all",
            "--by-distance",
            "--json",
        ],
    );
    assert_eq!(a["scans"], 4);
    same_report(&a, &b);
    assert_eq!(a["by_distance"], b["by_distance"]);
    // a second run into the same folder is refused without --overwrite (the trial found it
    // replaced the files silently), replaces them with it, and never removes a foreign file
    let again = |extra: &[&str]| {
        let mut args = vec![
            "eval",
            root,
            "--model",
            common::s(&m),
            "--subset",
            "all",
            "--backproject",
            "knn",
            "--batch",
            "2",
            "--write-predictions",
            common::s(out.path()),
            "--quiet",
        ];
        args.extend(extra);
        run_with(&venv, &args)
    };
    let (code, _, err) = again(&[]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("--overwrite"), "{err}");
    let (code, _, err) = again(&["--overwrite"]);
    assert_eq!(code, 0, "{err}");
    std::fs::write(out.path().join("notes.txt"), "mine").unwrap();
    let (code, _, err) = again(&["--overwrite"]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("notes.txt"), "{err}");
    assert!(out.path().join("notes.txt").is_file());
    let b2 = json_with(
        &venv,
        &[
            "eval",
            root,
            "--predictions",
            common::s(out.path()),
            "--subset",
            "all",
            "--json",
        ],
    );
    same_report(&a, &b2);
    // nuScenes layout, a point-wise model (K = 17 = ignore + 16), the devkit's files and meta
    let data = common::synth(lasermix::core::kind::Kind::NuScenes, 1, 2, Some(256), 4);
    let out = tempfile::tempdir().unwrap();
    let root = common::s(data.path());
    let m = model("points_gemm_k17.onnx");
    let a = json_with(
        &venv,
        &[
            "eval",
            root,
            "--model",
            common::s(&m),
            "--subset",
            "all",
            "--write-predictions",
            common::s(out.path()),
            "--json",
        ],
    );
    let b = json_with(
        &venv,
        &[
            "eval",
            root,
            "--predictions",
            common::s(out.path()),
            "--subset",
            "all",
            "--json",
        ],
    );
    assert_eq!(a["protocol"], "nuscenes");
    same_report(&a, &b);
    assert_eq!(a["fw_iou"], b["fw_iou"]);
    let meta: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.path().join("train/submission.json")).unwrap())
            .unwrap();
    assert_eq!(meta["meta"]["use_lidar"], true);
    let files = std::fs::read_dir(out.path().join("lidarseg/train"))
        .unwrap()
        .count();
    assert_eq!(files, 2);
}

#[test]
fn the_demo_model_scores_well_above_chance_on_held_out_scans() {
    let Some(venv) = ort_venv() else { return };
    // trained on `synth --seed 1` by scripts/train-demo-model; scored on seed 2
    let data = tempfile::tempdir().unwrap();
    let (code, _, err) = common::run(&[
        "synth",
        "--out",
        common::s(data.path()),
        "--sequences",
        "1",
        "--scans-per-sequence",
        "3",
        "--seed",
        "2",
        "--quiet",
    ]);
    assert_eq!(code, 0, "{err}");
    let m = common::fixture("demo-model/demo_mlp.onnx");
    let j = json_with(
        &venv,
        &[
            "eval",
            common::s(data.path()),
            "--model",
            common::s(&m),
            "--subset",
            "all",
            "--protocol",
            "mmdet3d",
            "--json",
        ],
    );
    // chance: a constant class scores at most 1/19 mIoU
    let miou = j["miou"].as_f64().unwrap();
    assert!(miou > 0.4, "mIoU {miou}");
    assert!(j["accuracy"].as_f64().unwrap() > 0.8, "{}", j["accuracy"]);
    // and the demo evaluates it
    let out = tempfile::tempdir().unwrap();
    let (code, stdout, err) = run_with(
        &venv,
        &[
            "demo",
            "--out",
            common::s(out.path()),
            "--scans-per-sequence",
            "5",
        ],
    );
    assert_eq!(code, 0, "{err}");
    assert!(stdout.contains("7. eval     the demo model"), "{stdout}");
}

#[test]
fn a_second_run_into_a_busy_prediction_folder_is_refused_naming_the_first() {
    let Some(venv) = ort_venv() else {
        return;
    };
    let data = common::synth(lasermix::core::kind::Kind::SemanticKitti, 1, 2, Some(64), 5);
    let t = tempfile::tempdir().unwrap();
    let dir = t.path().join("preds");
    std::fs::create_dir(&dir).unwrap();
    let m = common::fixture("demo-model/demo_mlp.onnx");
    let args = [
        "eval",
        common::s(data.path()),
        "--model",
        common::s(&m),
        "--subset",
        "all",
        "--write-predictions",
        common::s(&dir),
        "--quiet",
    ];
    // a run is writing DIR: a second one is refused with exit 2, naming the holder, before it
    // writes a file; the two would mix the prediction files of two models otherwise
    let held =
        lasermix::output::lock::lock_as(&dir, None, &lasermix::output::lock::PREDICTIONS).unwrap();
    let (code, _, err) = run_with(&venv, &args);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("another lasermix eval (prediction files)")
            && err.contains(&format!("pid {}@", std::process::id())),
        "the refusal names the holder: {err}"
    );
    assert!(!dir.join("sequences").exists(), "nothing written");
    drop(held);
    let (code, _, err) = run_with(&venv, &args);
    assert_eq!(code, 0, "{err}");
    assert!(dir.join("sequences/00/predictions/000000.label").is_file());
}

/// Crafted models (onnx): a fixed batch of 100000 range images, a symbolic input whose output
/// fixes a batch of 1000, a Loop whose condition stays true, and two whose shapes are small but
/// whose run asks for much: an Expand of the input to a batch of 100000 (262 GB), averaged back,
/// and a ConstantOfShape of 10^9 floats (4 GB) summed to one; and one whose logits are all NaN.
const CRAFTED_MODELS: &str = r#"
import sys
import numpy as np
import onnx
from onnx import TensorProto, helper, numpy_helper
out = sys.argv[1]
def save(name, nodes, inputs, outputs, inits):
    m = helper.make_model(helper.make_graph(nodes, name, inputs, outputs, inits),
                          opset_imports=[helper.make_opsetid("", 17)])
    m.ir_version = 8
    onnx.checker.check_model(m)
    onnx.save(m, out + "/" + name)
W = numpy_helper.from_array(np.zeros((20, 5, 1, 1), dtype=np.float32), "W")
def conv(name, bin, bout):
    x = helper.make_tensor_value_info("input", TensorProto.FLOAT, [bin, 5, 64, 2048])
    y = helper.make_tensor_value_info("logits", TensorProto.FLOAT, [bout, 20, 64, 2048])
    save(name, [helper.make_node("Conv", ["input", "W"], ["logits"])], [x], [y], [W])
conv("batch100000.onnx", 100000, 100000)
conv("symbolic_out1000.onnx", "batch", 1000)
# a Loop without a trip count whose condition stays true, carrying the logits
x = helper.make_tensor_value_info("input", TensorProto.FLOAT, [1, 5, 64, 2048])
y = helper.make_tensor_value_info("logits", TensorProto.FLOAT, [1, 20, 64, 2048])
body = helper.make_graph(
    [helper.make_node("Identity", ["cond_in"], ["cond_out"]), helper.make_node("Identity", ["v_in"], ["v_out"])],
    "body",
    [helper.make_tensor_value_info("i", TensorProto.INT64, []), helper.make_tensor_value_info("cond_in", TensorProto.BOOL, []),
     helper.make_tensor_value_info("v_in", TensorProto.FLOAT, None)],
    [helper.make_tensor_value_info("cond_out", TensorProto.BOOL, []), helper.make_tensor_value_info("v_out", TensorProto.FLOAT, None)])
axes = numpy_helper.from_array(np.array([0], dtype=np.int64), "axes")
big = numpy_helper.from_array(np.array([100000, 5, 64, 2048], dtype=np.int64), "big")
save("expand100000.onnx",
     [helper.make_node("Expand", ["input", "big"], ["e"]),
      helper.make_node("ReduceMean", ["e"], ["m"], axes=[0], keepdims=1),
      helper.make_node("Conv", ["m", "W"], ["logits"])], [x], [y], [W, big])
n = numpy_helper.from_array(np.array([1000000000], dtype=np.int64), "n")
one = numpy_helper.from_array(np.array([1.0], dtype=np.float32))
save("constant_of_shape.onnx",
     [helper.make_node("ConstantOfShape", ["n"], ["ones"], value=one),
      helper.make_node("ReduceSum", ["ones", "axes"], ["s"], keepdims=1),
      helper.make_node("Conv", ["input", "W"], ["c"]), helper.make_node("Add", ["c", "s"], ["logits"])],
     [x], [y], [W, n, axes])
# logits 0 / 0: NaN everywhere
save("nan_logits.onnx", [helper.make_node("Conv", ["input", "W"], ["c"]), helper.make_node("Div", ["c", "c"], ["logits"])],
     [x], [y], [W])
# a point-wise model of a fixed 1000 points: ONNX Runtime refuses a scan of another count
G = numpy_helper.from_array(np.zeros((4, 20), dtype=np.float32), "G")
save("points_fixed_n.onnx", [helper.make_node("MatMul", ["points", "G"], ["logits"])],
     [helper.make_tensor_value_info("points", TensorProto.FLOAT, [1000, 4])],
     [helper.make_tensor_value_info("logits", TensorProto.FLOAT, [1000, 20])], [G])
true = numpy_helper.from_array(np.array(True), "true")
save("loop_forever.onnx",
     [helper.make_node("Conv", ["input", "W"], ["c"]), helper.make_node("Loop", ["", "true", "c"], ["logits"], body=body)],
     [x], [y], [W, true])
"#;

#[test]
fn crafted_models_neither_choose_the_memory_nor_hang() {
    let Some(venv) = ort_venv() else { return };
    if !python_has("onnx") {
        common::skip(
            common::Need::Onnx,
            "the onnx Python package is not installed; the crafted models are not made",
        );
        return;
    }
    let d = tempfile::tempdir().unwrap();
    let py = Command::new(common::python())
        .args(["-c", CRAFTED_MODELS, common::s(d.path())])
        .output()
        .unwrap();
    assert!(
        py.status.success(),
        "{}",
        String::from_utf8_lossy(&py.stderr)
    );
    let data = common::synth(lasermix::core::kind::Kind::SemanticKitti, 1, 1, None, 3);
    let root = common::s(data.path());
    // a peak resident set and an exit code, measured from a Python parent's getrusage
    let measured = |args: &[&str]| -> (i32, u64, String, f64) {
        let script = "import resource, subprocess, sys, time\n\
                      t = time.monotonic()\n\
                      r = subprocess.run(sys.argv[1:], capture_output=True, text=True)\n\
                      print(r.returncode, resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss, time.monotonic() - t)\n\
                      print(r.stderr)";
        let bin = env!("CARGO_BIN_EXE_lasermix");
        let out = Command::new(common::python())
            .arg("-c")
            .arg(script)
            .arg(bin)
            .args(args)
            .env("VIRTUAL_ENV", &venv)
            .env_remove("ORT_DYLIB_PATH")
            .output()
            .unwrap();
        let text = String::from_utf8_lossy(&out.stdout).into_owned();
        let (head, err) = text.split_once('\n').unwrap();
        let v: Vec<&str> = head.split_whitespace().collect();
        (
            v[0].parse().unwrap(),
            v[1].parse().unwrap(),
            err.to_string(),
            v[2].parse().unwrap(),
        )
    };
    for (name, needle) in [
        ("batch100000.onnx", "batch of 100000"),
        ("symbolic_out1000.onnx", "batch of 1000"),
    ] {
        let m = d.path().join(name);
        // before: "memory allocation of 262144000000 bytes failed", SIGABRT
        let (code, kib, err, _) =
            measured(&["eval", root, "--model", common::s(&m), "--subset", "all"]);
        assert_eq!(code, 2, "{name}: {err}");
        assert!(
            err.contains(needle) && err.contains("--max-batch-bytes") && err.contains(name),
            "{name}: {err}"
        );
        assert!(kib < 1024 * 1024, "{name}: {kib} KiB");
    }
    // before: "memory allocation of 262144000000 bytes failed", SIGABRT; and 4.2 GB taken
    for (name, budget, op, asked) in [
        ("expand100000.onnx", None, "Expand", "262144000000"),
        (
            "constant_of_shape.onnx",
            Some("1G"),
            "ConstantOfShape",
            "4000000000",
        ),
    ] {
        let m = d.path().join(name);
        let mut args = vec!["eval", root, "--model", common::s(&m), "--subset", "all"];
        args.extend(budget.map(|b| ["--max-run-bytes", b]).iter().flatten());
        let (code, kib, err, _) = measured(&args);
        assert_eq!(code, 2, "{name}: {err}");
        assert!(
            err.contains(&format!(
                "its {op} operator asked ONNX Runtime for {asked} bytes"
            )) && err.contains("--max-run-bytes")
                && err.contains(name),
            "{name}: {err}"
        );
        assert!(kib < 1024 * 1024, "{name}: {kib} KiB");
    }
    // before: scored as class 1 everywhere, silently
    let m = d.path().join("nan_logits.onnx");
    let (code, _, err, _) = measured(&["eval", root, "--model", common::s(&m), "--subset", "all"]);
    assert_eq!(code, 0, "{err}");
    let pixels = 64 * 2048;
    assert!(
        err.contains(&format!(
            "warning: {}: {pixels} pixels of 1 scans had a NaN or infinite logit",
            m.display()
        )),
        "{err}"
    );
    // ONNX Runtime's own message, on one plain line (it came Debug-escaped: "\u{a}")
    let m = d.path().join("points_fixed_n.onnx");
    let (code, _, err, _) = measured(&["eval", root, "--model", common::s(&m), "--subset", "all"]);
    assert_ne!(code, 0, "{err}");
    assert!(
        err.contains("ONNX Runtime:") && err.contains("Expected: 1000") && !err.contains("\\u{"),
        "{err}"
    );
    // before: no output, forever
    let m = d.path().join("loop_forever.onnx");
    let (code, _, err, secs) = measured(&[
        "eval",
        root,
        "--model",
        common::s(&m),
        "--subset",
        "all",
        "--run-timeout",
        "5",
    ]);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("run timeout of 5 s") && err.contains("loop_forever.onnx"),
        "{err}"
    );
    assert!(secs < 60.0, "{secs} s");
}

/// `--drop-invalid` with `--write-predictions`: a prediction file holds one class per point of
/// the scan's file, as semantic-kitti-api's evaluate_semantics.py reads it (a label per point of
/// the .bin), the dropped points as 0 (unlabeled); `--predictions` then scores the same points
/// and gives the same report. Before, the file held one class per point kept (7,656 for a scan
/// of 7,658 points) and rescoring it failed.
#[test]
fn predictions_of_scans_with_dropped_points_hold_every_point() {
    let Some(venv) = ort_venv() else { return };
    let data = common::synth(
        lasermix::core::kind::Kind::SemanticKitti,
        1,
        2,
        Some(512),
        4,
    );
    let bin = data.path().join("sequences/00/velodyne/000001.bin");
    let mut bytes = std::fs::read(&bin).unwrap();
    let points = bytes.len() / 16;
    // point 5's x and point 9's intensity are not finite
    bytes[5 * 16..5 * 16 + 4].copy_from_slice(&f32::NAN.to_le_bytes());
    bytes[9 * 16 + 12..9 * 16 + 16].copy_from_slice(&f32::INFINITY.to_le_bytes());
    std::fs::write(&bin, &bytes).unwrap();
    let out = tempfile::tempdir().unwrap();
    let root = common::s(data.path());
    let m = model("range_conv_k20.onnx");
    let a = json_with(
        &venv,
        &[
            "eval",
            root,
            "--model",
            common::s(&m),
            "--subset",
            "all",
            "--drop-invalid",
            "--write-predictions",
            common::s(out.path()),
            "--json",
        ],
    );
    let pred = std::fs::read(out.path().join("sequences/00/predictions/000001.label")).unwrap();
    assert_eq!(pred.len(), 4 * points, "one label per point of the .bin");
    let label = |i: usize| u32::from_le_bytes(pred[4 * i..4 * i + 4].try_into().unwrap());
    assert_eq!(
        (label(5), label(9)),
        (0, 0),
        "the dropped points are unlabeled"
    );
    let b = json_with(
        &venv,
        &[
            "eval",
            root,
            "--predictions",
            common::s(out.path()),
            "--subset",
            "all",
            "--drop-invalid",
            "--json",
        ],
    );
    same_report(&a, &b);
}

/// What a new user tripped on (trial of 2026-12-24): `--model` naming a folder was "no such
/// model file"; scans whose every label is unlabeled scored mIoU 0 with nothing said.
#[test]
fn a_folder_for_a_model_and_scans_with_nothing_to_score_are_said_plainly() {
    let Some(venv) = ort_venv() else { return };
    let data = common::synth(
        lasermix::core::kind::Kind::SemanticKitti,
        1,
        2,
        Some(512),
        4,
    );
    let root = common::s(data.path());
    let (code, _, err) = run_with(&venv, &["eval", root, "--model", root, "--subset", "all"]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("is a folder, not an ONNX model file"), "{err}");
    for f in ["000000.label", "000001.label"] {
        let p = data.path().join("sequences/00/labels").join(f);
        let len = std::fs::metadata(&p).unwrap().len() as usize;
        std::fs::write(&p, vec![0u8; len]).unwrap();
    }
    let m = model("range_conv_k20.onnx");
    let (code, _, err) = run_with(
        &venv,
        &["eval", root, "--model", common::s(&m), "--subset", "all"],
    );
    assert_eq!(code, 0, "{err}");
    assert!(err.contains("warning: no point was scored"), "{err}");
}

/// Options that shape a range image are refused for a point-wise model, which never sees one:
/// each ran silently without effect (trial of 2026-12-24), where `mix` refuses options its
/// strategy does not use.
#[test]
fn range_options_are_refused_for_a_point_wise_model() {
    let Some(venv) = ort_venv() else { return };
    let data = common::synth(lasermix::core::kind::Kind::SemanticKitti, 1, 2, Some(64), 2);
    let root = common::s(data.path());
    let m = model("points_gemm_k19.onnx");
    for extra in [
        &["--backproject", "knn"][..],
        &["--range", "32x512"],
        &["--fov", "3,-25"],
        &["--sensor", "vlp16"],
    ] {
        let mut args = vec![
            "eval",
            root,
            "--model",
            common::s(&m),
            "--subset",
            "all",
            "--channels",
            "x,y,z",
        ];
        args.extend(extra);
        let (code, _, err) = run_with(&venv, &args);
        assert_eq!(code, 2, "{extra:?}: {err}");
        assert!(
            err.contains(&format!("{} is for range-view models", extra[0]))
                && err.contains("points_gemm_k19.onnx is point-wise"),
            "{extra:?}: {err}"
        );
    }
}

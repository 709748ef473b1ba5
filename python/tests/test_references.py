"""The package against the references users trust, on the real files of ../shared/data:
semantic-kitti-api's `LaserScan.open_scan` (auxiliary/laserscan.py), mmdet3d's LaserMix algorithm
and `lasermix mix` on the real scan paired with itself turned 90°, and semantic-kitti-api's
`iouEval` (auxiliary/np_ioueval.py) for `Confusion`."""

import json

import numpy as np
import pytest

import lasermix
from conftest import need, read_bin, rotated, run, shared, stood_in, write_kitti

SCAN = "semantickitti/sequences/00/velodyne/000000.bin"
LABEL = "semantickitti/sequences/00/labels/000000.label"


def semantic_kitti_api():
    try:
        from auxiliary.laserscan import LaserScan
        from auxiliary.np_ioueval import iouEval
    except ImportError:
        need("semantic-kitti-api", "semantic-kitti-api is not installed (scripts/test installs it)")
    return LaserScan, iouEval


def correctly_rounded_pixels(points):
    """LaserScan.do_range_projection with arctan2 and arcsin correctly rounded to float32."""
    x, y, z = points[:, 0], points[:, 1], points[:, 2]
    fov_up, fov_down = 3.0 / 180.0 * np.pi, -25.0 / 180.0 * np.pi
    fov = abs(fov_down) + abs(fov_up)
    depth = np.linalg.norm(points[:, :3], 2, axis=1)
    yaw = -np.arctan2(y.astype(np.float64), x.astype(np.float64)).astype(np.float32)
    pitch = np.arcsin((z / depth).astype(np.float64)).astype(np.float32)
    px = np.float32(0.5) * (yaw / np.float32(np.pi) + np.float32(1.0)) * np.float32(2048)
    py = (np.float32(1.0) - (pitch + np.float32(abs(fov_down))) / np.float32(fov)) * np.float32(64)
    col = np.maximum(0, np.minimum(2047, np.floor(px))).astype(np.int32)
    row = np.maximum(0, np.minimum(63, np.floor(py))).astype(np.int32)
    return row, col, yaw, pitch


def test_range_image_equals_laserscan_open_scan():
    LaserScan, _ = semantic_kitti_api()
    path = shared(SCAN)
    ref = LaserScan(project=True, H=64, W=2048, fov_up=3.0, fov_down=-25.0)
    ref.open_scan(str(path))
    points = read_bin(path)
    img = lasermix.range_image(points, height=64, width=2048, fov=(3.0, -25.0))
    row, col, yaw, pitch = correctly_rounded_pixels(points)
    # lasermix is semantic-kitti-api's projection with correctly rounded arctan2 and arcsin
    assert np.array_equal(img["point_pixel"][:, 0], row)
    assert np.array_equal(img["point_pixel"][:, 1], col)
    # LaserScan rounds with numpy's float32 kernels: its pixels differ only at points where
    # those kernels round differently from the correctly rounded value
    x, y, z = points[:, 0], points[:, 1], points[:, 2]
    depth = np.linalg.norm(points[:, :3], 2, axis=1)
    rounds_differently = (-np.arctan2(y, x) != yaw) | (np.arcsin(z / depth) != pitch)
    moved = (ref.proj_y != row) | (ref.proj_x != col)
    assert not (moved & ~rounds_differently).any()
    print(f"numpy's float32 kernels round {rounds_differently.sum()} of {len(points)} points "
          f"differently; {moved.sum()} land in another pixel")
    # the image: every pixel no moved point touches is LaserScan's, value for value
    touched = np.zeros((64, 2048), bool)
    touched[row[moved], col[moved]] = True
    touched[ref.proj_y[moved], ref.proj_x[moved]] = True
    keep = ~touched
    assert np.array_equal(img["range"][keep], ref.proj_range[keep])
    assert np.array_equal(img["xyz"][keep], ref.proj_xyz[keep])
    assert np.array_equal(img["remission"][keep], ref.proj_remission[keep])
    assert np.array_equal(img["index"][keep], ref.proj_idx[keep])
    # LaserScan's proj_mask is proj_idx > 0, which leaves out point 0's pixel (a known bug);
    # lasermix's mask is index >= 0
    assert np.array_equal(img["mask"], img["index"] >= 0)


def mmdet3d_lasermix(points, mask, mix_points, mix_mask, num_areas, pitch_angles):
    """mmdet3d's `LaserMix.laser_mix_transform`, in numpy, with torch's float32 arithmetic (atan2
    correctly rounded to float32; scalars compared in float32)."""
    down, up = pitch_angles[0] / 180 * np.pi, pitch_angles[1] / 180 * np.pi

    def pitch_of(p):
        rho = np.sqrt(p[:, 0] ** 2 + p[:, 1] ** 2)
        pitch = np.arctan2(p[:, 2].astype(np.float64), rho.astype(np.float64)).astype(np.float32)
        return np.clip(pitch, np.float32(down + 1e-5), np.float32(up - 1e-5))

    pitch, mix_pitch = pitch_of(points), pitch_of(mix_points)
    angles = np.linspace(up, down, num_areas + 1).astype(np.float32)
    out_points, out_mask = [], []
    for i in range(num_areas):
        start, end = angles[i + 1], angles[i]
        if i % 2 == 0:
            idx = (pitch > start) & (pitch <= end)
            out_points.append(points[idx])
            out_mask.append(mask[idx])
        else:
            idx = (mix_pitch > start) & (mix_pitch <= end)
            out_points.append(mix_points[idx])
            out_mask.append(mix_mask[idx])
    return np.concatenate(out_points), np.concatenate(out_mask)


def test_lasermix_on_the_real_scan_turned_90_degrees(cli, tmp_path):
    a = read_bin(shared(SCAN))
    la = np.fromfile(shared(LABEL), dtype=np.uint32)
    b, lb = rotated(a, 90.0), la.copy()
    (o1, l1), (o2, l2) = lasermix.lasermix(a, la, b, lb, areas=4, pitch=(3.0, -25.0))
    # mmdet3d's algorithm: output 1 is A mixed with B, output 2 B mixed with A
    r1, m1 = mmdet3d_lasermix(a, la, b, lb, 4, [-25, 3])
    r2, m2 = mmdet3d_lasermix(b, lb, a, la, 4, [-25, 3])
    assert o1.tobytes() == r1.tobytes() and l1.tobytes() == m1.tobytes()
    assert o2.tobytes() == r2.tobytes() and l2.tobytes() == m2.tobytes()
    assert len(o1) + len(o2) == 2 * len(a)
    # `lasermix mix` of the same pair with n = 4 writes the same bytes
    root = write_kitti(tmp_path / "pair", [(a, la), (b, lb)])
    (tmp_path / "pairs.txt").write_text("00/000000 00/000001 4\n")
    out = tmp_path / "mixed"
    run(cli, "mix", root, "--out", out, "--pairs", tmp_path / "pairs.txt", "--quiet")
    seq = out / "sequences" / "00"
    for k, (points, labels) in enumerate([(o1, l1), (o2, l2)]):
        assert points.tobytes() == (seq / "velodyne" / f"{k:06}.bin").read_bytes()
        assert labels.tobytes() == (seq / "labels" / f"{k:06}.label").read_bytes()
    rec = json.loads((out / "mix.jsonl").read_text().splitlines()[0])
    assert rec["n"] == 4


def test_lasermix_bounds_are_spaced_in_radians_as_mmdet3d_does(cli, tmp_path):
    # for 28 areas over +3°/-25°, bound 3 spaced in radians is -6.9e-18 rad in float32, not 0:
    # returns at z = 0 (the real scan plus a ring of them) are above it, in mmdet3d's area 2
    a = read_bin(shared(SCAN))
    la = np.fromfile(shared(LABEL), dtype=np.uint32)
    t = np.linspace(0, 2 * np.pi, 500, endpoint=False)
    flat = np.stack([20 * np.cos(t), 20 * np.sin(t), 0 * t, 0 * t + 0.5], 1).astype(np.float32)
    a = np.concatenate([a, flat])
    la = np.concatenate([la, np.full(len(flat), 40, np.uint32)])
    b, lb = rotated(a, 90.0), la.copy()
    (o1, l1), (o2, l2) = lasermix.lasermix(a, la, b, lb, areas=28, pitch=(3.0, -25.0))
    r1, m1 = mmdet3d_lasermix(a, la, b, lb, 28, [-25, 3])
    r2, m2 = mmdet3d_lasermix(b, lb, a, la, 28, [-25, 3])
    assert o1.tobytes() == r1.tobytes() and l1.tobytes() == m1.tobytes()
    assert o2.tobytes() == r2.tobytes() and l2.tobytes() == m2.tobytes()


def learning_map():
    import yaml

    cfg = yaml.safe_load(shared("config/semantic-kitti.yaml").read_text())
    lut = np.zeros(max(cfg["learning_map"]) + 1, np.int64)
    for raw, c in cfg["learning_map"].items():
        lut[raw] = c
    return lut


def test_confusion_equals_iou_eval_to_the_bit():
    _, iouEval = semantic_kitti_api()
    gt = learning_map()[np.fromfile(shared(LABEL), dtype=np.uint32) & 0xFFFF]
    rng = np.random.default_rng(7)
    ref = iouEval(20, ignore=[0])
    ours = lasermix.Confusion("semantickitti")
    halves = lasermix.Confusion("semantickitti"), lasermix.Confusion("semantickitti")
    for trial in range(3):
        pred = gt.copy()
        wrong = rng.random(len(gt)) < 0.1 * (trial + 1)
        pred[wrong] = rng.integers(1, 20, wrong.sum())
        ref.addBatch(pred, gt)
        ours.add(pred, gt)
        half = len(gt) // 2
        halves[0].add(pred[:half], gt[:half])
        halves[1].add(pred[half:], gt[half:])
    miou, iou = ref.getIoU()
    acc = ref.getacc()
    got = ours.result()
    assert got["miou"] == float(miou)
    assert got["iou"] == [float(v) for v in iou[1:]]
    assert got["accuracy"] == float(acc)
    # matrices from two workers add up to the same result
    merged = halves[0] + halves[1]
    assert merged.result()["miou"] == float(miou)
    assert np.array_equal(merged.counts, ours.counts)


def synthetic_predictions(classes, n, seed):
    """Ground truth over 0..classes (0 = ignore, one class left absent) and predictions of
    classes 1..classes, right about two points in three."""
    rng = np.random.default_rng(seed)
    gt = rng.integers(0, classes + 1, n)
    gt[gt == classes - 1] = 1
    pred = np.where(rng.random(n) < 0.67, gt, rng.integers(1, classes + 1, n))
    pred[pred == 0] = rng.integers(1, classes + 1, (pred == 0).sum())  # a model predicts a class
    return pred, gt


def test_confusion_nuscenes_equals_the_devkit():
    import importlib
    import sys
    import types

    for name in ("cv2", "sklearn", "sklearn.metrics"):  # the devkit's rendering imports
        try:
            importlib.import_module(name)
        except ImportError:
            sys.modules[name] = types.ModuleType(name)
    sys.modules["sklearn"].metrics = sys.modules["sklearn.metrics"]
    try:
        from nuscenes.eval.lidarseg.utils import ConfusionMatrix
    except ImportError:
        need("devkit", "the nuScenes devkit is not installed (scripts/test installs it)")
    ref, ours = ConfusionMatrix(17, 0), lasermix.Confusion("nuscenes")
    for seed in range(3):
        pred, gt = synthetic_predictions(16, 50_000, seed)
        ref.update(gt, pred)
        ours.add(pred, gt)
    got = ours.result()
    assert got["miou"] == float(ref.get_mean_iou())
    assert got["fw_iou"] == float(ref.get_freqweighted_iou())
    iou = ref.get_per_class_iou()
    assert got["iou"] == [None if v != v else float(v) for v in iou[1:]]


@pytest.mark.filterwarnings("ignore::RuntimeWarning")  # seg_eval divides 0 by 0 for absent classes
def test_confusion_mmdet3d_equals_seg_eval():
    import importlib.util
    import sys
    import types

    spec = importlib.util.find_spec("mmdet3d")
    if spec is None or not spec.submodule_search_locations:
        need("mmdet3d", "mmdet3d's files are not installed (scripts/test installs them)")
    mmengine, logging = types.ModuleType("mmengine"), types.ModuleType("mmengine.logging")
    logging.print_log = lambda *args, **kwargs: None
    with stood_in({"mmengine": mmengine, "mmengine.logging": logging}):
        path = spec.submodule_search_locations[0] + "/evaluation/functional/seg_eval.py"
        loader = importlib.util.spec_from_file_location("seg_eval", path)
        seg_eval = importlib.util.module_from_spec(loader)
        loader.loader.exec_module(seg_eval)
    C = 19
    label2cat = {i: f"class {i}" for i in range(C)}
    label2cat[C] = "unlabeled"
    gts, preds = [], []
    ours = lasermix.Confusion("mmdet3d")
    for seed in range(3):
        pred, gt = synthetic_predictions(C, 40_000, seed)
        # mmdet3d's indexing: classes 0..C-1, ignore = C
        gt, pred = np.where(gt == 0, C, gt - 1), np.where(pred == 0, C, pred - 1)
        gts.append(gt)
        preds.append(pred)
        ours.add(pred, gt)
    ret = seg_eval.seg_eval(gts, preds, label2cat, C)
    got = ours.result()
    nan = lambda v: None if v != v else float(v)  # noqa: E731
    assert got["miou"] == nan(ret["miou"])
    assert got["accuracy"] == nan(ret["acc"])
    assert got["class_accuracy"] == nan(ret["acc_cls"])
    assert got["iou"] == [nan(ret[label2cat[i]]) for i in range(C)]

"""lasermix.mmdet3d's LaserMix and PolarMix equal mmdet3d 1.4.0's own transforms point for point,
given the same np.random state.

The reference is mmdet3d's file `mmdet3d/datasets/transforms/transforms_3d.py` as PyPI's
mmdet3d 1.4.0 installs it (scripts/requirements-nodeps.txt, without its dependencies), loaded
with its imports stood in: the unrelated ones (cv2, mmcv, mmdet, mmengine, the registry, boxes)
by empty stand-ins, and torch, which the two transforms compute with, by a numpy stand-in with
torch's semantics for them: float32 tensors, a scalar compared in the tensor's dtype, `clamp`
with float32 bounds, `sqrt` and `atan2` correctly rounded to float32 (torch's own CPU kernels
are within an ulp of it; lasermix computes them correctly rounded). `BasePoints` is stood in by
a minimal class with mmdet3d's `coord`, indexing, `cat`, `clone`, `new_point` and `rotate`
(LiDARPoints: xyz @ [[c, s, 0], [-s, c, 0], [0, 0, 1]], sin and cos of the float32 angle).
"""

import importlib
import importlib.util
import types

import numpy as np
import pytest

import lasermix
import lasermix.mmdet3d as lm_mmdet3d
from conftest import FIXTURES, SHARED, need, rotated, stood_in


class Tensor(np.ndarray):
    """A float32 / bool array with the torch methods and comparison rules the transforms use."""

    def numpy(self):
        return np.asarray(self)

    def _compare(op):
        def compare(self, other):
            if np.isscalar(other) and self.dtype == np.float32:
                other = np.float32(other)
            return op(np.asarray(self), np.asarray(other)).view(Tensor)

        return compare

    __gt__ = _compare(np.greater)
    __ge__ = _compare(np.greater_equal)
    __lt__ = _compare(np.less)
    __le__ = _compare(np.less_equal)


def tensor(a):
    return np.asarray(a).view(Tensor)


def torch_stand_in():
    t = types.ModuleType("torch")
    t.Tensor = Tensor
    t.sqrt = lambda x: tensor(np.sqrt(np.asarray(x)))
    t.atan2 = lambda y, x: tensor(
        np.arctan2(np.asarray(y, np.float64), np.asarray(x, np.float64)).astype(np.float32)
    )
    t.clamp = lambda x, lo, hi: tensor(np.clip(np.asarray(x), np.float32(lo), np.float32(hi)))
    return t


class Points:
    """mmdet3d's BasePoints, as far as LaserMix and PolarMix use it."""

    def __init__(self, rows):
        self.tensor = tensor(np.ascontiguousarray(rows, np.float32))

    @property
    def coord(self):
        return self.tensor[:, :3]

    def __getitem__(self, idx):
        return Points(np.asarray(self.tensor)[np.asarray(idx)])

    def cat(self, points_list):
        return Points(np.concatenate([np.asarray(p.tensor) for p in points_list]))

    def clone(self):
        return Points(np.asarray(self.tensor).copy())

    def new_point(self, data):
        return Points(data)

    def rotate(self, angle):
        a = np.float32(angle)
        c, s = np.float32(np.cos(np.float64(a))), np.float32(np.sin(np.float64(a)))
        x, y, z = (np.asarray(self.tensor[:, k]) for k in range(3))
        rows = np.asarray(self.tensor).copy()
        rows[:, 0] = (x * c + y * -s) + z * np.float32(0)
        rows[:, 1] = (x * s + y * c) + z * np.float32(0)
        self.tensor = tensor(rows)


class Registry:
    def __init__(self):
        self.modules = {}

    def register_module(self, name=None, force=False, module=None):
        def add(cls):
            self.modules[name or cls.__name__] = cls
            return cls

        return add if module is None else add(module)

    def get(self, name):
        return self.modules.get(name)


def stand_ins():
    """The modules transforms_3d.py imports, stood in."""
    def module(name, **attrs):
        m = types.ModuleType(name)
        m.__dict__.update(attrs)
        return m

    class Base:
        def __call__(self, results):
            return self.transform(results)

    def placeholder(name):
        return type(name, (Base,), {})

    return {
        "cv2": module("cv2"),
        "mmcv": module("mmcv"),
        "mmcv.transforms": module(
            "mmcv.transforms", BaseTransform=Base, Compose=lm_mmdet3d.Compose,
            RandomResize=placeholder("RandomResize"), Resize=placeholder("Resize"),
        ),
        "mmdet": module("mmdet"),
        "mmdet.datasets": module("mmdet.datasets"),
        "mmdet.datasets.transforms": module(
            "mmdet.datasets.transforms", PhotoMetricDistortion=placeholder("P"),
            RandomCrop=placeholder("RandomCrop"), RandomFlip=placeholder("RandomFlip"),
        ),
        "mmengine": module(
            "mmengine",
            is_list_of=lambda seq, t: isinstance(seq, list) and all(isinstance(v, t) for v in seq),
            is_tuple_of=lambda seq, t: isinstance(seq, tuple) and all(isinstance(v, t) for v in seq),
        ),
        "torch": torch_stand_in(),
        "mmdet3d": module("mmdet3d", __path__=[]),
        "mmdet3d.models": module("mmdet3d.models", __path__=[]),
        "mmdet3d.models.task_modules": module("mmdet3d.models.task_modules", VoxelGenerator=object),
        "mmdet3d.registry": module("mmdet3d.registry", TRANSFORMS=Registry()),
        "mmdet3d.structures": module(
            "mmdet3d.structures", __path__=[], CameraInstance3DBoxes=object,
            DepthInstance3DBoxes=object, LiDARInstance3DBoxes=object,
        ),
        "mmdet3d.structures.ops": module("mmdet3d.structures.ops", box_np_ops=None),
        "mmdet3d.structures.points": module("mmdet3d.structures.points", BasePoints=Points),
        "mmdet3d.datasets": module("mmdet3d.datasets", __path__=[]),
        "mmdet3d.datasets.transforms": module("mmdet3d.datasets.transforms", __path__=[]),
        "mmdet3d.datasets.transforms.data_augment_utils": module(
            "mmdet3d.datasets.transforms.data_augment_utils", noise_per_object_v3_=None
        ),
    }


@pytest.fixture(scope="module")
def reference():
    spec = importlib.util.find_spec("mmdet3d")
    if spec is None or not spec.submodule_search_locations:
        need("mmdet3d", "mmdet3d's files are not installed (scripts/test installs them)")
    path = f"{spec.submodule_search_locations[0]}/datasets/transforms/transforms_3d.py"
    name = "mmdet3d.datasets.transforms.transforms_3d"
    with stood_in(stand_ins()):
        loader = importlib.util.spec_from_file_location(name, path)
        module = importlib.util.module_from_spec(loader)
        loader.loader.exec_module(module)
        yield module


class Scans:
    """A dataset of scans for the transforms' `dataset` (get_data_info gives fresh copies)."""

    def __init__(self, scans):
        self.scans = scans

    def __len__(self):
        return len(self.scans)

    def get_data_info(self, i):
        points, mask = self.scans[i]
        return {"points": Points(points), "pts_semantic_mask": mask.copy()}


def scans():
    """The fixture's scans, and the real scan with itself turned 90° where ../shared/data has it."""
    ds = lasermix.open(FIXTURES / "semantickitti-tiny")
    out = [(ds[i].points, (ds[i].labels & 0xFFFF).astype(np.int64) % 20) for i in range(len(ds))]
    real = SHARED / "semantickitti"
    if real.exists():
        s = lasermix.open(real)[0]
        mask = (s.labels & 0xFFFF).astype(np.int64) % 20
        out += [(s.points, mask), (rotated(s.points, 90.0), mask)]
    return out


def same(ref_out, our_out):
    assert np.asarray(ref_out["points"].tensor).tobytes() == np.asarray(our_out["points"].tensor).tobytes()
    assert ref_out["pts_semantic_mask"].dtype == our_out["pts_semantic_mask"].dtype
    assert np.array_equal(ref_out["pts_semantic_mask"], our_out["pts_semantic_mask"])


def run_both(ref_t, our_t, data, seed):
    outs = []
    for t in (ref_t, our_t):
        np.random.seed(seed)
        points, mask = data.scans[seed % len(data)]
        out = t({"points": Points(points), "pts_semantic_mask": mask.copy(), "dataset": data})
        outs.append((out, np.random.get_state()[1].copy(), np.random.get_state()[2]))
    (ref_out, ref_state, ref_pos), (our_out, our_state, our_pos) = outs
    same(ref_out, our_out)
    # the same number of draws: the next draw is the same
    assert ref_pos == our_pos and np.array_equal(ref_state, our_state)


def test_lasermix_equals_mmdet3d(reference):
    data = Scans(scans())
    args = dict(num_areas=[3, 4, 5, 6], pitch_angles=[-25, 3])
    ref_t, our_t = reference.LaserMix(**args), lm_mmdet3d.LaserMix(**args)
    for seed in range(12):
        run_both(ref_t, our_t, data, seed)
    # with a probability, the draws that skip the mix are the same too
    ref_t, our_t = reference.LaserMix(**args, prob=0.5), lm_mmdet3d.LaserMix(**args, prob=0.5)
    for seed in range(6):
        run_both(ref_t, our_t, data, seed)


def test_polarmix_equals_mmdet3d(reference):
    data = Scans(scans())
    args = dict(instance_classes=[0, 1, 2, 3, 4, 5, 6, 7])
    ref_t, our_t = reference.PolarMix(**args), lm_mmdet3d.PolarMix(**args)
    swapped = 0
    for seed in range(12):
        np.random.seed(seed)
        np.random.rand(), np.random.randint(0, len(data))
        swapped += np.random.random() < 0.5
        run_both(ref_t, our_t, data, seed)
    assert 0 < swapped < 12, "both branches of the swap are compared"
    ref_t = reference.PolarMix(**args, swap_ratio=1.0, rotate_paste_ratio=0.3, prob=0.8)
    our_t = lm_mmdet3d.PolarMix(**args, swap_ratio=1.0, rotate_paste_ratio=0.3, prob=0.8)
    for seed in range(8):
        run_both(ref_t, our_t, data, seed)


def test_registered_in_mmdet3d_transforms_when_importable():
    registry = Registry()
    mmdet3d = types.ModuleType("mmdet3d")
    mmdet3d.__path__ = []
    registry_module = types.ModuleType("mmdet3d.registry")
    registry_module.TRANSFORMS = registry
    try:
        with stood_in({"mmdet3d": mmdet3d, "mmdet3d.registry": registry_module}):
            module = importlib.reload(lm_mmdet3d)
            assert registry.get("LasermixLaserMix") is module.LaserMix
            assert registry.get("LasermixPolarMix") is module.PolarMix
    finally:
        importlib.reload(lm_mmdet3d)


def test_transform_arguments_checked_as_mmdet3d_does():
    with pytest.raises(AssertionError, match="num_areas"):
        lm_mmdet3d.LaserMix(num_areas=(3, 4), pitch_angles=[-25, 3])
    with pytest.raises(AssertionError, match="larger"):
        lm_mmdet3d.LaserMix(num_areas=[3], pitch_angles=[3, -25])
    with pytest.raises(AssertionError, match="instance_classes"):
        lm_mmdet3d.PolarMix(instance_classes=[1.5])
    with pytest.raises(AssertionError, match="dataset"):
        lm_mmdet3d.LaserMix(num_areas=[3], pitch_angles=[-25, 3])({"points": None})
    # plain numpy points work too, and keep every column
    rows = np.random.default_rng(0).normal(size=(500, 5)).astype(np.float32) * 10
    mask = np.arange(500) % 7
    t = lm_mmdet3d.LaserMix(num_areas=[4], pitch_angles=[-25, 3])
    out = t({"points": rows, "pts_semantic_mask": mask, "dataset": Scans([(rows[::-1].copy(), mask)])})
    assert out["points"].shape[1] == 5 and len(out["points"]) == len(out["pts_semantic_mask"])


def test_float64_points_keep_their_values_through_lasermix():
    rng = np.random.default_rng(5)
    rows = rng.normal(size=(800, 4)) * 10  # float64, values float32 cannot hold
    mix = rng.normal(size=(600, 4)) * 10
    mask, mix_mask = np.arange(800) % 5, np.arange(600) % 3
    class Arrays(Scans):  # a dataset of plain float64 arrays
        def get_data_info(self, i):
            return {"points": mix.copy(), "pts_semantic_mask": mix_mask.copy()}

    t = lm_mmdet3d.LaserMix(num_areas=[4], pitch_angles=[-25, 3])
    out = t({"points": rows, "pts_semantic_mask": mask, "dataset": Arrays([None])})
    points = out["points"]
    assert points.dtype == np.float64 and len(points) == len(out["pts_semantic_mask"])
    # every output row is an input row, bit for bit, with its own label
    index = {r.tobytes(): l for r, l in zip(np.concatenate([rows, mix]), np.concatenate([mask, mix_mask]))}
    assert all(index[r.tobytes()] == l for r, l in zip(points, out["pts_semantic_mask"]))
    # the same mix as of the float32 points
    same = lm_mmdet3d.LaserMix(num_areas=[4], pitch_angles=[-25, 3])
    out32 = same({"points": rows.astype(np.float32), "pts_semantic_mask": mask,
                  "dataset": Scans([(mix, mix_mask)])})  # Points: float32
    assert np.array_equal(out32["pts_semantic_mask"], out["pts_semantic_mask"])

"""What users hit in a training loop: forked DataLoader workers, the GIL, pickled matrices, and
errors that name the problem."""

import multiprocessing as mp
import pickle
import threading

import numpy as np
import pytest

import lasermix
from conftest import FIXTURES, write_kitti


def work(root, queue):
    """What a DataLoader worker does: open a dataset (its sensor surveyed from 4 scans in
    parallel, on lasermix's thread pool), load and mix scans."""
    ds = lasermix.open(root, sensor="auto")
    _ = ds.sensor
    a, b = ds[0], ds[len(ds) - 1]
    (p, l), _ = lasermix.lasermix(a.points, a.labels, b.points, b.labels, seed=1)
    queue.put(len(p))


def test_forked_workers_after_the_parent_used_the_library_finish():
    root = FIXTURES / "semantickitti-tiny"
    ctx = mp.get_context("fork")
    queue = ctx.Queue()
    # the parent uses the library (and its pool) before forking
    work(root, queue)
    want = queue.get(timeout=60)
    workers = [ctx.Process(target=work, args=(root, queue)) for _ in range(2)]
    for w in workers:
        w.start()
    for w in workers:
        w.join(timeout=60)
    alive = [w for w in workers if w.is_alive()]
    for w in alive:
        w.kill()
    assert not alive, "a forked worker deadlocked"
    assert [w.exitcode for w in workers] == [0, 0]
    assert [queue.get(timeout=10) for _ in workers] == [want, want]


def test_the_gil_is_released_while_lasermix_works():
    rng = np.random.default_rng(0)
    points = (rng.normal(size=(3_000_000, 4)) * 20).astype(np.float32)
    done = threading.Event()
    counts = []

    def call():
        for _ in range(3):
            lasermix.range_image(points, height=64, width=2048)
        done.set()

    t = threading.Thread(target=call)
    t.start()
    n = 0
    while not done.is_set():
        n += 1
    t.join()
    counts.append(n)
    # with the GIL held through each call this loop could only run between calls (a handful of
    # switch intervals); released, it runs all along
    assert n > 100_000, n


def test_confusion_pickles_and_merges():
    c = lasermix.Confusion("mmdet3d", 3)
    c.add(np.array([0, 1, 2, 2]), np.array([0, 1, 1, 3]))
    d = pickle.loads(pickle.dumps(c))
    assert np.array_equal(c.counts, d.counts) and d.result() == c.result()
    d += c
    assert d.counts.sum() == 2 * c.counts.sum()
    # mmdet3d's ignore (= C) ground truth is not scored; a prediction of ignore is a miss
    r = c.result()
    assert r["protocol"] == "mmdet3d" and r["scored_points"] == 3
    with pytest.raises(lasermix.InputError, match="differ"):
        c.merge(lasermix.Confusion("semantickitti"))
    with pytest.raises(lasermix.InputError, match="value 4 at 0"):
        c.add(np.array([4]), np.array([0]))
    with pytest.raises(lasermix.InputError, match="protocol"):
        lasermix.Confusion("kitti")


def test_errors_name_the_problem(tmp_path):
    good = np.zeros((10, 4), np.float32) + 1
    bad = good.copy()
    bad[3, 2] = np.nan
    with pytest.raises(lasermix.InputError, match="point 3 has a coordinate that is not finite"):
        lasermix.range_image(bad)
    with pytest.raises(lasermix.InputError, match="N × C"):
        lasermix.range_image(np.zeros(10, np.float32))
    with pytest.raises(lasermix.InputError, match="C ≥ 3"):
        lasermix.range_image(np.zeros((10, 2), np.float32))
    with pytest.raises(lasermix.InputError, match="9 values for 10 points"):
        lasermix.range_image(good, np.zeros(9, np.uint32))
    with pytest.raises(lasermix.InputError, match="height and width"):
        lasermix.range_image(good, height=0)
    with pytest.raises(lasermix.InputError, match="fov"):
        lasermix.range_image(good, fov=(-25.0, 3.0))
    with pytest.raises(lasermix.InputError, match="rows"):
        lasermix.range_image(good, rows="beams")
    with pytest.raises(lasermix.InputError, match="ring="):
        lasermix.range_image(good, rows="ring")
    with pytest.raises(lasermix.InputError, match="ring 70"):
        lasermix.range_image(good, rows="ring", ring=np.full(10, 70))
    with pytest.raises(lasermix.InputError, match="areas"):
        lasermix.lasermix(good, None, good, None, areas=0)
    with pytest.raises(lasermix.InputError, match="pitch"):
        lasermix.lasermix(good, None, good, None, pitch=(1.0, 2.0))
    with pytest.raises(lasermix.InputError, match="columns"):
        lasermix.lasermix(good, None, good[:, :3], None)
    with pytest.raises(lasermix.InputError, match="grid"):
        lasermix.voxelize(good, grid=(1, 1, 1))
    with pytest.raises(lasermix.InputError, match="labels"):
        lasermix.voxelize(good, np.full(10, 300))
    with pytest.raises(lasermix.Error, match="nowhere"):
        lasermix.open(tmp_path / "nowhere")
    # a truncated scan: the library's message, naming the file
    root = write_kitti(tmp_path / "ds", [(good, np.zeros(10, np.uint32))])
    bin_ = root / "sequences/00/velodyne/000000.bin"
    bin_.write_bytes(bin_.read_bytes()[:-3])
    ds = lasermix.open(root)
    with pytest.raises(lasermix.InputError, match="000000.bin"):
        ds[0]
    with pytest.raises(IndexError):
        ds[5]
    with pytest.raises(KeyError):
        ds["99/000000"]


def test_outputs_keep_every_column_and_dtype():
    rng = np.random.default_rng(1)
    a = (rng.normal(size=(2000, 6)) * 10).astype(np.float32)
    b = (rng.normal(size=(1500, 6)) * 10).astype(np.float32)
    la, lb = rng.integers(0, 20, 2000).astype(np.int64), rng.integers(0, 20, 1500).astype(np.int32)
    for f in (lasermix.lasermix, lasermix.mixup, lasermix.mix3d, lasermix.cutmix):
        (p1, l1), (p2, l2) = f(a, la, b, lb)
        assert p1.shape[1] == 6 and l1.dtype == np.int64 and len(p1) == len(l1)
        # every output row is a row of A or of B
        rows = {r.tobytes() for r in np.concatenate([a, b])}
        assert all(r.tobytes() in rows for r in p1)
    (p1, l1), _ = lasermix.lasermix(a, None, b, None)
    assert l1 is None
    (p1, l1), _ = lasermix.lasermix(a, la, b, None, areas=2)
    assert l1.dtype == np.int64


def test_every_name_is_typed_and_documented():
    import ast
    from pathlib import Path

    stub = ast.parse((Path(lasermix.__file__).parent / "_native.pyi").read_text())
    typed = {n.name for n in stub.body if isinstance(n, (ast.FunctionDef, ast.ClassDef))}
    for name in lasermix.__all__:
        if name == "__version__":
            continue
        assert name in typed, f"{name} has no stub in _native.pyi"
        assert (getattr(lasermix, name).__doc__ or "").strip(), f"{name} has no docstring"
    assert typed - set(lasermix.__all__) <= {"polarmix_one"}

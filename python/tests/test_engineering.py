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
    with pytest.raises(lasermix.InputError, match="-90 <= down < up <= 90"):
        lasermix.range_image(good, fov=(200.0, -200.0))  # the rule of the CLI's --fov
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
    # an inclination is within ±90°: a wider range put points in the wrong areas (the trial of
    # 2026-12-24); refused by the rule of the CLI's --pitch
    with pytest.raises(lasermix.InputError, match="-90 < down < up < 90"):
        lasermix.lasermix(good, None, good, None, pitch=(1000.0, -1000.0))
    image = {"range": np.zeros((5, 4, 8), np.float32)}
    for label, what in [(300, "value 300"), (-1, "value -1"), (1.7, "integers")]:
        # class indices of a cached image: a value beyond a byte wrapped, a fraction truncated
        with pytest.raises(lasermix.InputError, match=what):
            lasermix.mix_range_images(dict(image, range_label=np.full((4, 8), label)), image, areas=2, seed=1)
    with pytest.raises(lasermix.InputError, match="columns"):
        lasermix.lasermix(good, None, good[:, :3], None)
    with pytest.raises(lasermix.InputError, match="grid"):
        lasermix.voxelize(good, grid=(1, 1, 1))
    with pytest.raises(lasermix.InputError, match="2 to 65536 cells"):
        lasermix.voxelize(good, grid=(70000, 2, 2))  # the rule of the CLI's --voxel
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
    assert typed <= set(lasermix.__all__)


def first_scan_points(ds, queue):
    queue.put(ds[0].points.tobytes())


def test_datasets_caches_and_scans_pickle_for_spawned_workers(cli, tmp_path):
    from conftest import run

    root = FIXTURES / "semantickitti-tiny"
    ds = lasermix.open(root, drop_invalid=True, sensor="auto")
    again = pickle.loads(pickle.dumps(ds))
    assert again.ids == ds.ids and again.sensor == ds.sensor
    scan = pickle.loads(pickle.dumps(ds[2]))
    assert scan.id == ds[2].id and scan.points.tobytes() == ds[2].points.tobytes()
    assert scan.labels.tobytes() == ds[2].labels.tobytes()
    run(cli, "convert", root, "--out", tmp_path / "cache", "--quiet")
    cache = pickle.loads(pickle.dumps(lasermix.Cache(tmp_path / "cache")))
    assert cache.ids == ds.ids and cache[0]["range"].flags.owndata is False
    # a worker started by `spawn` (macOS's and Windows' default) gets the dataset by pickle
    ctx = mp.get_context("spawn")
    queue = ctx.Queue()
    worker = ctx.Process(target=first_scan_points, args=(ds, queue))
    worker.start()
    got = queue.get(timeout=120)
    worker.join(timeout=60)
    assert worker.exitcode == 0 and got == ds[0].points.tobytes()


def test_pickles_of_datasets_opened_by_relative_paths_survive_a_change_of_directory(
    cli, tmp_path, monkeypatch
):
    """A script that opens its data by a relative path, then changes into a run folder (as
    Hydra does), pickles the dataset and cache for its spawned workers: the pickles hold the
    absolute paths, so they open from anywhere."""
    import shutil
    from conftest import run

    shutil.copytree(FIXTURES / "semantickitti-tiny", tmp_path / "data")
    run(cli, "convert", tmp_path / "data", "--out", tmp_path / "cache", "--quiet")
    # a cache given to open is named, with the reader it needs
    with pytest.raises(lasermix.InputError, match=r"a lasermix cache, not a dataset: read it with lasermix\.Cache"):
        lasermix.open(tmp_path / "cache")
    monkeypatch.chdir(tmp_path)
    ds, cache = lasermix.open("data"), lasermix.Cache("cache")
    blobs = pickle.dumps(ds), pickle.dumps(cache)
    (tmp_path / "elsewhere").mkdir()
    monkeypatch.chdir(tmp_path / "elsewhere")
    again, cache_again = (pickle.loads(b) for b in blobs)
    assert again.ids == ds.ids and cache_again.ids == cache.ids


def test_a_confusion_shared_by_threads_counts_every_batch():
    shared = lasermix.Confusion("semantickitti")
    gt = np.arange(200_000) % 20
    errors = []

    def worker():
        try:
            for _ in range(10):
                shared.add(gt, gt)
                shared.result()
        except Exception as e:  # noqa: BLE001 - the test reports any
            errors.append(e)

    threads = [threading.Thread(target=worker) for _ in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert not errors, errors
    assert shared.counts.sum() == 40 * len(gt) and shared.result()["scans"] == 40
    shared += shared  # a matrix added to itself doubles
    assert shared.counts.sum() == 80 * len(gt)


def test_labels_of_two_dtypes_keep_their_values():
    rng = np.random.default_rng(3)
    a = (rng.normal(size=(3000, 4)) * 10).astype(np.float32)
    b = (rng.normal(size=(2000, 4)) * 10).astype(np.float32)
    la = np.full(3000, 4_000_000_000, np.uint32)
    lb = np.full(2000, -1, np.int64)
    (p1, l1), (p2, l2) = lasermix.lasermix(a, la, b, lb, areas=4)
    assert l1.dtype == np.int64
    got = set(np.concatenate([l1, l2]).tolist())
    assert got == {4_000_000_000, -1}
    with pytest.raises(lasermix.InputError, match="no integer dtype"):
        lasermix.mix3d(a, la.astype(np.uint64), b, lb)
    # big-endian and boolean labels are integers too
    (_, l1), _ = lasermix.mix3d(a, la.astype(">u4"), b, None)
    assert l1.dtype == np.uint32 and l1[0] == 4_000_000_000
    img = lasermix.range_image(a, np.ones(3000, bool))
    assert img["label"].dtype == np.uint8


def test_raw_labels_map_to_classes_for_polarmix_and_voxels():
    ds = lasermix.open(FIXTURES / "semantickitti-tiny")
    a, b = ds[0], ds[1]
    ca, cb = ds.classes(a.labels), ds.classes(b.labels)
    assert ca.dtype == np.uint8 and ca.max() <= 19 and ds.class_names[0] == "unlabeled"
    mm = ds.classes(a.labels, indexing="mmdet3d")
    assert np.array_equal(mm, np.where(ca == 0, 19, ca - 1))
    # vehicles and humans of B are pasted three times when the labels are classes
    pasted = lasermix.polarmix(a.points, ca, b.points, cb, swap_ratio=0.0, seed=1)[0][1]
    instances = np.isin(cb, range(1, 9)).sum()
    assert len(pasted) == len(a) + 3 * instances and instances > 0
    lasermix.voxelize(a.points, ca)
    with pytest.raises(lasermix.InputError, match="300 is not a class index"):
        lasermix.polarmix(a.points, ca, b.points, cb, instance_classes=[300])
    with pytest.raises(lasermix.InputError, match="indexing"):
        ds.classes(a.labels, indexing="kitti")
    with pytest.raises(lasermix.InputError, match="12345"):
        ds.classes(np.array([12345], np.uint32))


def test_exceptions_are_the_python_kinds_users_catch(tmp_path):
    assert issubclass(lasermix.InputError, ValueError) and issubclass(lasermix.InputError, lasermix.Error)
    assert issubclass(lasermix.FileError, OSError) and issubclass(lasermix.FileError, lasermix.Error)
    with pytest.raises(OSError):
        lasermix.Cache(tmp_path / "missing")
    with pytest.raises(lasermix.InputError, match="not a lasermix cache"):
        lasermix.Cache(FIXTURES / "semantickitti-tiny")
    ds = lasermix.open(FIXTURES / "semantickitti-tiny")
    with pytest.raises(IndexError):
        ds[10**30]
    with pytest.raises(IndexError):
        ds[np.uint64(2**63)]
    assert ds[np.uint8(1)].id == ds.ids[1]
    with pytest.raises(TypeError):
        ds[1.0]
    with pytest.raises(TypeError):
        ds[np.float64(1.0)]
    points = np.ones((4, 4), np.float32)
    with pytest.raises(lasermix.InputError, match="ring -1 of point 0"):
        lasermix.range_image(points, rows="ring", ring=np.full(4, -1))
    with pytest.raises(lasermix.InputError, match="os1-64"):
        lasermix.range_image(points, preset="kitti")
    img = lasermix.range_image(points, preset="os1-64", rows="inclination")
    assert img["index"].shape[0] == 64


def test_the_online_loop_example_runs_with_numpy_alone():
    import subprocess
    import sys

    from conftest import ROOT

    p = subprocess.run([sys.executable, str(ROOT / "examples/python/online_loop.py")],
                       capture_output=True, text=True, timeout=300, cwd="/")
    assert p.returncode == 0, p.stderr
    assert "LaserMix" in (ROOT / "examples/python/online_loop.py").read_text()
    last = p.stdout.strip().splitlines()[-1]
    assert last.startswith("validation on 2 labeled scans") and "mIoU" in last, p.stdout


def test_a_negative_or_huge_integer_argument_is_named():
    p = np.ones((4, 4), np.float32)
    with pytest.raises(TypeError, match="argument 'height': expected an integer from 0"):
        lasermix.range_image(p, height=-1)
    with pytest.raises(TypeError, match="argument 'seed'"):
        lasermix.lasermix(p, None, p, None, seed=2**64)
    with pytest.raises(TypeError, match="argument 'pair'"):
        lasermix.mixup(p, None, p, None, pair=-1)
    with pytest.raises(TypeError, match="argument 'ignore_index'"):
        lasermix.Confusion("mmdet3d", 3, ignore_index=-1)
    # the areas mix --areas takes, 1 to 64: a mix of 65 could not be made again by the CLI
    lasermix.lasermix(p, None, p, None, areas=64, seed=1)
    with pytest.raises(lasermix.InputError, match="1 to 64, as mix --areas takes"):
        lasermix.lasermix(p, None, p, None, areas=65, seed=1)


def fresh_draws(queue):
    """Six mixup draws with seed=None (a fresh seed each), as a forked worker makes them."""
    rng = np.random.default_rng(0)
    a = rng.normal(size=(5000, 4)).astype(np.float32)
    b = a[::-1].copy()
    queue.put([len(lasermix.mixup(a, None, b, None)[0][0]) for _ in range(6)])


def test_seed_none_draws_differ_in_forked_workers():
    # the fresh seed's random key is copied by fork: every worker drew what the parent drew
    # (trial of 2026-12-24)
    ctx = mp.get_context("fork")
    queue = ctx.Queue()
    fresh_draws(queue)
    parent = queue.get(timeout=60)
    workers = [ctx.Process(target=fresh_draws, args=(queue,)) for _ in range(3)]
    for w in workers:
        w.start()
    draws = [queue.get(timeout=60) for _ in workers]
    for w in workers:
        w.join(timeout=60)
    assert len({tuple(d) for d in draws + [parent]}) == 4, draws + [parent]


def test_threads_first_touching_a_dataset_do_not_hang():
    # the sensor was decided under a lock held with the GIL, by a survey that released it: a
    # second thread waited on the lock holding the GIL, and the process hung
    for _ in range(5):
        ds = lasermix.open(FIXTURES / "semantickitti-tiny")
        errors = []

        def touch():
            try:
                _ = ds[0]
                _ = ds.range
            except Exception as e:  # noqa: BLE001 - reported below
                errors.append(e)

        threads = [threading.Thread(target=touch, daemon=True) for _ in range(8)]
        for t in threads:
            t.start()
        for t in threads:
            t.join(timeout=60)
        assert not any(t.is_alive() for t in threads), "a thread hung"
        assert not errors, errors


def test_options_a_mix_would_ignore_and_origin_returns_are_handled_as_the_cli_does():
    """From the trial of 2026-12-24: options that did nothing were taken silently, and
    range_image projected a sensor's no-returns (points at the origin) into the image."""
    image = {"range": np.zeros((5, 4, 8), np.float32)}
    with pytest.raises(lasermix.InputError, match="azimuth_areas applies to \"lasermix-grid\""):
        lasermix.mix_range_images(image, image, strategy="lasermix", azimuth_areas=4, seed=1)
    with pytest.raises(lasermix.InputError, match="areas applies to"):
        lasermix.mix_range_images(image, image, strategy="cutmix", areas=2, seed=1)
    with pytest.raises(lasermix.InputError, match="more sectors than the image's 8 columns"):
        lasermix.mix_range_images(image, image, strategy="lasermix-grid", areas=2, azimuth_areas=9, seed=1)
    lasermix.mix_range_images(image, image, strategy="lasermix-grid", areas=2, azimuth_areas=4, seed=1)
    pts = np.array([[5, 0, 0, 0.5], [0, 0, 0, 0.0], [0, 5, 0.2, 0.5]], np.float32)
    for ratio in (1.5, -0.1):
        with pytest.raises(lasermix.InputError, match="a probability, from 0 to 1"):
            lasermix.polarmix(pts, np.ones(3, np.int64), pts, np.ones(3, np.int64), swap_ratio=ratio, seed=1)
    # the return at the origin has no pixel, and the others keep their own point indices
    img = lasermix.range_image(pts, np.array([1, 2, 3]))
    assert img["point_pixel"][1].tolist() == [-1, -1]
    assert sorted(img["index"][img["mask"]].tolist()) == [0, 2]
    assert sorted(img["label"][img["mask"]].tolist()) == [1, 3]
    assert (img["range"][img["mask"]] > 4).all()


def test_nuscenes_scans_are_found_by_the_sample_tokens_lasermix_lists_hold(cli, tmp_path):
    """LaserMix's nuScenes split lists name scans by sample token; a scan's id is its
    sample_data token. A training loop reading those lists indexes the dataset and the cache
    with them."""
    from conftest import run

    root = tmp_path / "nus"
    run(cli, "synth", "--dataset", "nuscenes", "--out", root, "--sequences", "1",
        "--scans-per-sequence", "3", "--quiet")
    run(cli, "split", "uniform", root, "--out", tmp_path / "splits", "--ratios", "50",
        "--subset", "all", "--format", "lasermix", "--quiet")
    run(cli, "convert", root, "--out", tmp_path / "cache", "--no-voxel", "--quiet")
    tokens = (tmp_path / "splits" / "nuscenes_50pct.txt").read_text().split()
    ds = lasermix.open(root)
    cache = lasermix.Cache(tmp_path / "cache")
    for token in tokens:
        assert token not in ds.ids
        scan = ds[token]
        assert scan.id in ds.ids
        item = cache[token]
        assert item["id"] == scan.id and item["meta"]["sample_token"] == token
    with pytest.raises(KeyError):
        ds["0" * 32]


def test_nuscenes_scans_are_found_by_the_pcd_bin_names_mmdet3d_infos_hold(cli, tmp_path):
    """mmdet3d's infos and the devkit's tables name a scan by its samples/LIDAR_TOP/….pcd.bin;
    the CLI's lists take that name, and so do `ds[key]` and `cache[key]`."""
    from conftest import run

    root = tmp_path / "nus"
    run(cli, "synth", "--dataset", "nuscenes", "--out", root, "--sequences", "1",
        "--scans-per-sequence", "2", "--quiet")
    run(cli, "convert", root, "--out", tmp_path / "cache", "--no-voxel", "--quiet")
    ds = lasermix.open(root)
    cache = lasermix.Cache(tmp_path / "cache")
    files = sorted((root / "samples" / "LIDAR_TOP").glob("*.pcd.bin"))
    assert len(files) == 2
    for f in files:
        for key in (f.name, f"samples/LIDAR_TOP/{f.name}"):
            scan = ds[key]
            assert scan.id in ds.ids and scan.points.shape[0] * 5 * 4 == f.stat().st_size
            assert cache[key]["id"] == scan.id
    with pytest.raises(KeyError):
        ds["missing.pcd.bin"]


def test_unfinished_mix_outputs_are_refused_as_the_command_line_refuses_them(cli, tmp_path):
    """A mix killed midway leaves its name in OUT/.lasermix.lock and no mix.jsonl, and the shards
    of a mix not yet merged have none either: read as datasets, a mix of a recording took
    SemanticKITTI's range image. ``open`` and ``Cache`` refuse them, as every command does."""
    from conftest import run

    rec = tmp_path / "rec"
    run(cli, "synth", "--dataset", "mcap", "--sensor", "os1-64", "--out", rec, "--sequences", "1",
        "--scans-per-sequence", "4", "--quiet")
    pairs = tmp_path / "pairs.txt"
    pairs.write_text("/ouster/points/0 /ouster/points/1\n/ouster/points/2 /ouster/points/3\n")
    out = tmp_path / "mixed"
    run(cli, "mix", rec, "--pairs", pairs, "--out", out, "--quiet")
    assert lasermix.open(out).range["rows"] == "ring"
    (out / ".lasermix.lock").write_text("lasermix mix: pid 4242@elsewhere since 2026-12-24T10:00:00Z\n")
    (out / "mix.jsonl").unlink()
    with pytest.raises(lasermix.InputError, match="stopped before it finished writing here"):
        lasermix.open(out)
    shards = tmp_path / "shards"
    for i in range(2):
        run(cli, "mix", rec, "--pairs", pairs, "--out", shards, "--shard", f"{i}/2", "--quiet")
    with pytest.raises(lasermix.InputError, match="not yet merged"):
        lasermix.open(shards)
    run(cli, "merge", shards, "--quiet")
    assert lasermix.open(shards).range["rows"] == "ring"
    # a mix --cache output stopped midway: Cache refuses it
    cache = tmp_path / "cache"
    run(cli, "convert", rec, "--out", cache, "--no-voxel", "--quiet")
    ranged = tmp_path / "ranged"
    run(cli, "mix", "--cache", cache, "--pairs", pairs, "--out", ranged, "--quiet")
    assert len(lasermix.Cache(ranged)) == 4
    (ranged / ".lasermix.lock").write_text("lasermix mix: pid 4242@elsewhere since 2026-12-24T10:00:00Z\n")
    with pytest.raises(lasermix.InputError, match="stopped before it finished writing here"):
        lasermix.Cache(ranged)


def test_a_recording_cut_past_its_data_keeps_every_scan_and_names_the_damage(cli, tmp_path):
    """A recording cut in its summary (past the Data End record that closes its data section)
    loses no message: ``open`` lists every scan, and ``problems`` names the damage, as every
    command warns of it; one cut inside its data keeps the messages before the cut."""
    from conftest import run

    rec = tmp_path / "rec"
    run(cli, "synth", "--dataset", "mcap", "--sensor", "vlp-16", "--out", rec, "--sequences", "1",
        "--scans-per-sequence", "4", "--quiet")
    (path,) = rec.glob("*.mcap")
    data = path.read_bytes()
    # the top-level records after the 8-byte magic: opcode, u64 length, body (the MCAP spec)
    pos, data_end, chunks = 8, None, []
    while pos + 9 <= len(data) - 8:
        length = int.from_bytes(data[pos + 1:pos + 9], "little")
        if data[pos] == 0x0F:
            data_end = pos + 9 + length
        if data[pos] == 0x06:
            chunks.append(pos)
        pos += 9 + length
    assert data_end is not None
    whole = len(lasermix.open(rec))
    assert whole == 4
    path.write_bytes(data[:data_end + 5])
    ds = lasermix.open(rec)
    assert len(ds) == whole
    assert any("every message is read" in p for p in ds.problems), ds.problems
    assert len(chunks) > 1, chunks
    path.write_bytes(data[:chunks[1] + 100])
    ds = lasermix.open(rec)
    assert 0 < len(ds) < whole
    assert any("complete PointCloud2 messages before the damage" in p for p in ds.problems), ds.problems
    # a cache of it lacks the scans after the damage, and says so, as info of it does
    cache = tmp_path / "cache"
    assert run(cli, "convert", rec, "--out", cache, "--quiet", ok=False).returncode == 1
    c = lasermix.Cache(cache)
    assert len(c) == len(ds)
    assert [p for p in c.problems if "not in the cache" in p and path.name in p], c.problems


def test_a_thread_count_that_cannot_be_is_refused_at_import():
    """``LASERMIX_NUM_THREADS`` is a whole number from 1 to 1024, as ``--jobs`` takes: ``abc`` and
    ``-1`` were taken for the default, and 100000 hung the first call starting its threads."""
    import os
    import subprocess
    import sys

    def imports(value):
        env = dict(os.environ, LASERMIX_NUM_THREADS=value)
        return subprocess.run([sys.executable, "-c", "import lasermix"], env=env,
                              capture_output=True, text=True, timeout=120)

    for bad in ["abc", "-1", "0", "100000"]:
        p = imports(bad)
        assert p.returncode != 0, bad
        assert "ValueError" in p.stderr and "from 1 to 1024" in p.stderr, p.stderr
    assert imports("2").returncode == 0

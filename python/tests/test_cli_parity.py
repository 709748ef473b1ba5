"""The package's outputs equal the CLI's files byte for byte, on the project's fixtures: the range
images and cylinder cells `convert` writes, the cache read back without copying, and every
mixing strategy `mix` writes for the same seed and pair."""

import json

import numpy as np
import pytest

import lasermix
from conftest import FIXTURES, read_bin, run

KITTI = FIXTURES / "semantickitti-tiny"
NUSCENES = FIXTURES / "nuscenes-tiny"


@pytest.fixture(scope="module")
def kitti_cache(cli, tmp_path_factory):
    out = tmp_path_factory.mktemp("cache")
    run(cli, "convert", KITTI, "--out", out, "--quiet")
    return out


def test_range_image_and_voxels_equal_convert(kitti_cache):
    ds = lasermix.open(KITTI)
    cache = lasermix.Cache(kitti_cache)
    assert len(cache) == len(ds) == 6
    for i, sid in enumerate(ds.ids):
        scan, cached = ds[sid], cache[sid]
        # a scan is also found by its path, as LaserMix's SemanticKITTI lists name it
        seq, frame = sid.split("/")
        path = f"sequences/{seq}/velodyne/{frame}.bin"
        assert ds[path].id == cache[path]["id"] == sid
        img = lasermix.range_image(scan.points, cached["point_label"], **ds.range)
        planes = np.stack(
            [img["range"], img["xyz"][..., 0], img["xyz"][..., 1], img["xyz"][..., 2], img["remission"]]
        )
        assert planes.tobytes() == np.asarray(cached["range"]).tobytes(), sid
        assert img["index"].tobytes() == np.asarray(cached["range_index"]).tobytes(), sid
        assert img["point_pixel"].tobytes() == np.asarray(cached["point_pixel"]).tobytes(), sid
        assert img["label"].tobytes() == np.asarray(cached["range_label"]).tobytes(), sid
        assert (img["mask"] == (img["index"] >= 0)).all()
        vox = lasermix.voxelize(scan.points, cached["point_label"])
        assert vox["point_cell"].tobytes() == np.asarray(cached["voxel_coord"]).tobytes(), sid
        assert vox["cells"].tobytes() == np.asarray(cached["voxel_cells"]).tobytes(), sid
        assert vox["label"].tobytes() == np.asarray(cached["voxel_label"]).tobytes(), sid


def test_nuscenes_rows_by_ring_equal_convert(cli, tmp_path):
    run(cli, "convert", NUSCENES, "--out", tmp_path, "--quiet")
    ds, cache = lasermix.open(NUSCENES), lasermix.Cache(tmp_path)
    assert ds.kind == "nuscenes" and ds.range["rows"] == "ring"
    for sid in ds.ids:
        scan = ds[sid]
        assert scan.ring is not None and scan.ring.dtype == np.uint16
        img = lasermix.range_image(scan.points, ring=scan.ring, **ds.range)
        assert img["index"].tobytes() == np.asarray(cache[sid]["range_index"]).tobytes(), sid
        assert img["point_pixel"].tobytes() == np.asarray(cache[sid]["point_pixel"]).tobytes()


def test_cache_arrays_are_maps_not_copies(kitti_cache):
    cache = lasermix.Cache(kitti_cache)
    item = cache[0]
    assert item["id"] == cache.ids[0] and item["meta"]["id"] == item["id"]
    for key in ("range", "range_index", "point_pixel", "range_label", "point_label",
                "voxel_coord", "voxel_cells", "voxel_label"):
        arr = item[key]
        assert arr.flags.owndata is False, key
        assert arr.flags.writeable is False, key
        want = np.load(kitti_cache / item["meta"]["dir"] / f"{key}.npy")
        assert arr.dtype == want.dtype and arr.shape == want.shape, key
        assert np.array_equal(arr, want), key
    # the arrays keep their map alive after the cache and the dict are gone
    arr = cache[1]["range"]
    want = np.load(kitti_cache / cache[1]["meta"]["dir"] / "range.npy")
    del cache, item
    assert np.array_equal(arr, want)
    with pytest.raises(ValueError):
        arr[0, 0, 0] = 1.0
    assert lasermix.Cache(kitti_cache).params["dataset"] == "semantickitti"


def test_cache_refuses_a_wrong_array(kitti_cache, tmp_path):
    import shutil

    copy = tmp_path / "cache"
    shutil.copytree(kitti_cache, copy)
    cache = lasermix.Cache(copy)
    folder = copy / cache[0]["meta"]["dir"]
    np.save(folder / "range.npy", np.zeros((5, 2, 2), np.float64))
    with pytest.raises(lasermix.InputError, match="range.npy is .* bytes, where meta.json records"):
        cache[0]
    (folder / "point_pixel.npy").write_bytes(b"\x93NUMPY\x01\x00")
    with pytest.raises(lasermix.InputError):
        cache[0]
    # an unfinished folder (no meta.json: the writer was stopped) is named, not read
    (folder / "meta.json").unlink()
    with pytest.raises(lasermix.InputError, match="no readable meta.json.*unfinished"):
        cache[0]
    with pytest.raises(lasermix.Error, match="manifest"):
        lasermix.Cache(tmp_path / "nothing-here")


def mixed_by_cli(cli, tmp_path, strategy, *extra):
    """`lasermix mix` of pairs (0, 1), (2, 3) and (4, 0) of the fixture; its records and folder."""
    ids = lasermix.open(KITTI).ids
    pairs = tmp_path / "pairs.txt"
    pairs.write_text(f"{ids[0]} {ids[1]}\n{ids[2]} {ids[3]}\n{ids[4]} {ids[0]}\n")
    out = tmp_path / strategy
    seed = [] if strategy == "mix3d" else ["--seed", "11"]
    run(cli, "mix", KITTI, "--out", out, "--pairs", pairs, "--strategy", strategy, "--quiet",
        *seed, *extra)
    records = [json.loads(l) for l in (out / "mix.jsonl").read_text().splitlines()]
    return records, out / "sequences" / "00"


def assert_output(seq, k, o, points, labels):
    bin_ = read_bin(seq / "velodyne" / f"{2 * k + o:06}.bin")
    assert points.dtype == np.float32 and points.shape == bin_.shape, (k, o)
    assert points.tobytes() == bin_.tobytes(), (k, o)
    label = np.fromfile(seq / "labels" / f"{2 * k + o:06}.label", dtype=np.uint32)
    assert labels.tobytes() == label.tobytes(), (k, o)


@pytest.mark.parametrize("strategy", ["lasermix", "cutmix", "cutout", "mixup", "mix3d"])
def test_mixing_equals_mix(cli, tmp_path, strategy):
    ds = lasermix.open(KITTI)
    records, seq = mixed_by_cli(cli, tmp_path, strategy)
    funcs = {"lasermix": lasermix.lasermix, "cutmix": lasermix.cutmix,
             "cutout": lasermix.cutout, "mixup": lasermix.mixup, "mix3d": lasermix.mix3d}
    for rec in records:
        k, o = rec["pair"], int(rec["output"]) - 2 * rec["pair"]
        a, b = ds[rec["a"]], ds[rec["b"]]
        kwargs = {} if strategy == "mix3d" else {"seed": 11, "pair": k}
        if strategy == "lasermix":
            kwargs["areas"] = [2, 3, 4, 5, 6]  # mix's default --areas
        outs = funcs[strategy](a.points, a.labels, b.points, b.labels, **kwargs)
        assert_output(seq, k, o, *outs[o])
        if strategy == "lasermix":
            # the number of areas drawn is the one recorded; fixing it gives the same outputs
            fixed = lasermix.lasermix(a.points, a.labels, b.points, b.labels, areas=rec["n"])
            assert_output(seq, k, o, *fixed[o])


def test_polarmix_equals_mix(cli, tmp_path):
    ds = lasermix.open(KITTI)
    records, seq = mixed_by_cli(cli, tmp_path, "polarmix")
    # mix decides the instance classes on class indices (SemanticKITTI 1-8): the same labels here
    yaml_map = learning_map()
    for rec in records:
        k, o = rec["pair"], int(rec["output"]) - 2 * rec["pair"]
        a, b = ds[rec["a"]], ds[rec["b"]]
        ca, cb = yaml_map[a.labels & 0xFFFF], yaml_map[b.labels & 0xFFFF]
        outs = lasermix.polarmix(a.points, ca, b.points, cb, seed=11, pair=k)
        points, classes = outs[o]
        assert points.tobytes() == read_bin(seq / "velodyne" / f"{2 * k + o:06}.bin").tobytes()
        raw = np.fromfile(seq / "labels" / f"{2 * k + o:06}.label", dtype=np.uint32)
        assert np.array_equal(classes, yaml_map[raw & 0xFFFF]), (k, o)
        assert rec["polarmix"]["instance_classes"] == list(range(1, 9))


def learning_map() -> np.ndarray:
    """SemanticKITTI's learning map as a lookup table (raw semantic id -> class, 0 = ignore)."""
    lut = np.zeros(1 << 16, np.int64)
    table = {0: 0, 1: 0, 10: 1, 11: 2, 13: 5, 15: 3, 16: 5, 18: 4, 20: 5, 30: 6, 31: 7, 32: 8,
             40: 9, 44: 10, 48: 11, 49: 12, 50: 13, 51: 14, 52: 0, 60: 9, 70: 15, 71: 16, 72: 17,
             80: 18, 81: 19, 99: 0, 252: 1, 253: 7, 254: 6, 255: 8, 256: 5, 257: 5, 258: 4, 259: 5}
    for raw, c in table.items():
        lut[raw] = c
    return lut


def test_same_seed_same_bytes():
    ds = lasermix.open(KITTI)
    a, b = ds[0], ds[1]
    one = lasermix.lasermix(a.points, a.labels, b.points, b.labels, seed=3)
    two = lasermix.lasermix(a.points, a.labels, b.points, b.labels, seed=3)
    for (p1, l1), (p2, l2) in zip(one, two):
        assert p1.tobytes() == p2.tobytes() and l1.tobytes() == l2.tobytes()
    # every point of A and B is in exactly one of the two outputs
    n = sum(len(p) for p, _ in one)
    assert n == len(a) + len(b)


@pytest.mark.parametrize("strategy", ["lasermix", "lasermix-grid", "cutmix", "cutout"])
def test_range_view_mixes_equal_mix_cache(cli, kitti_cache, tmp_path, strategy):
    cache = lasermix.Cache(kitti_cache)
    ids = cache.ids
    pairs = tmp_path / "pairs.txt"
    pairs.write_text(f"{ids[0]} {ids[1]}\n{ids[2]} {ids[3]}\n{ids[5]} {ids[0]} 3\n")
    out = tmp_path / "out"
    run(cli, "mix", "--cache", kitti_cache, "--out", out, "--pairs", pairs, "--strategy",
        strategy, "--seed", "5", "--quiet")
    written = lasermix.Cache(out)
    records = [json.loads(l) for l in (out / "mix.jsonl").read_text().splitlines()]
    assert len(records) == 6
    for rec in records:
        k, o = rec["pair"], int(rec["output"]) - 2 * rec["pair"]
        n = 3 if k == 2 else None
        kwargs = {"areas": n if n else [2, 3, 4, 5, 6]} if "lasermix" in strategy else {}
        outs = lasermix.mix_range_images(cache[rec["a"]], cache[rec["b"]], strategy=strategy,
                                         seed=5, pair=k, ignore=cache.ignore_index, **kwargs)
        got, want = outs[o], written[rec["output"]]
        for key in ("range", "range_label", "range_index", "point_pixel", "point_label"):
            assert got[key].tobytes() == np.asarray(want[key]).tobytes(), (strategy, k, o, key)
        for key, value in got["draw"].items():
            assert rec[key] == value, (strategy, key)


@pytest.mark.parametrize("strategy", ["cutmix", "cutout"])
def test_range_view_boxes_by_ring_equal_mix_on_nuscenes(cli, tmp_path, strategy):
    ds = lasermix.open(NUSCENES)
    ids = ds.ids
    pairs = tmp_path / "pairs.txt"
    pairs.write_text(f"{ids[0]} {ids[1]}\n{ids[1]} {ids[0]}\n")
    out = tmp_path / "out"
    run(cli, "mix", NUSCENES, "--out", out, "--pairs", pairs, "--strategy", strategy,
        "--seed", "9", "--label-space", "nuscenes", "--quiet")
    seq = out / "sequences" / "00"
    records = [json.loads(l) for l in (out / "mix.jsonl").read_text().splitlines()]
    assert ds.range["rows"] == "ring"
    for rec in records:
        k, o = rec["pair"], int(rec["output"]) - 2 * rec["pair"]
        a, b = ds[rec["a"]], ds[rec["b"]]
        f = lasermix.cutmix if strategy == "cutmix" else lasermix.cutout
        outs = f(a.points, a.labels, b.points, b.labels, preset="nuscenes", ring_a=a.ring,
                 ring_b=b.ring, seed=9, pair=k)
        assert_output(seq, k, o, *outs[o])
    with pytest.raises(lasermix.InputError, match="ring_a"):
        lasermix.cutmix(a.points, None, b.points, None, preset="nuscenes")


def test_a_lasermix_with_the_datasets_pitch_equals_mix_on_nuscenes_and_an_ouster(cli, tmp_path):
    """``Dataset.pitch`` is the pitch range ``mix`` takes without ``--pitch``: nuScenes'
    +10/-30 degrees, a sensor's FOV where one decided the image (an OS1-64 rev 6: its beams'
    span). With it, a lasermix is the bytes ``mix`` writes (trial of 2026-12-25: Python's default,
    SemanticKITTI's +3/-25, gave other points on nuScenes, and no attribute said which range
    mix used)."""
    rec = tmp_path / "rec"
    run(cli, "synth", "--dataset", "mcap", "--sensor", "os1-64", "--out", rec, "--sequences", "1",
        "--scans-per-sequence", "2", "--quiet")
    assert lasermix.open(KITTI).pitch == (3.0, -25.0)
    for root, want in [(FIXTURES / "nuscenes-tiny", (10.0, -30.0)), (rec, None)]:
        ds = lasermix.open(root)
        assert want is None or ds.pitch == want, ds.pitch
        if want is None:
            assert ds.pitch == tuple(ds.range["fov"]), (ds.pitch, ds.range)
        pairs = tmp_path / "pairs.txt"
        pairs.write_text(f"{ds.ids[0]} {ds.ids[1]}\n")
        out = tmp_path / f"mix-{root.name}"
        run(cli, "mix", root, "--out", out, "--pairs", pairs, "--seed", "7", "--quiet")
        a, b = ds[0], ds[1]
        outs = lasermix.lasermix(a.points, a.labels, b.points, b.labels, areas=[2, 3, 4, 5, 6],
                                 pitch=ds.pitch, seed=7, pair=0)
        seq = out / "sequences" / "00"
        for o in range(2):
            points = outs[o][0]
            assert points.tobytes() == read_bin(seq / "velodyne" / f"{o:06}.bin").tobytes(), (root, o)

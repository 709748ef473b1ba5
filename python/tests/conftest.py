"""Shared helpers of the Python package's tests: the repository's paths, the CLI built by cargo,
and the rule for what a missing need does (a skip, or under LASERMIX_REQUIRE a failure, as the
Rust tests do)."""

import contextlib
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]
FIXTURES = ROOT / "fixtures"
SHARED = ROOT.parent / "shared" / "data"


def need(what: str, why: str) -> None:
    """Skips the test for a missing `what`, or fails it where LASERMIX_REQUIRE lists it."""
    required = os.environ.get("LASERMIX_REQUIRE", "").split(",")
    message = f"SKIP [{what}]: {why}"
    if what in required:
        pytest.fail(message + f" (LASERMIX_REQUIRE lists {what})")
    pytest.skip(message)


def shared(rel: str) -> Path:
    """A file of ../shared/data, or a skip (a failure under LASERMIX_REQUIRE=data)."""
    path = SHARED / rel
    if not path.exists():
        need("data", f"{path} is not here")
    return path


@pytest.fixture(scope="session")
def cli() -> Path:
    """The lasermix binary of this checkout (built by cargo when missing)."""
    exe = ROOT / "target" / "release" / "lasermix"
    if not exe.exists():
        subprocess.run(
            ["cargo", "build", "--release", "--quiet", "--bin", "lasermix"], cwd=ROOT, check=True
        )
    return exe


def run(cli: Path, *args, ok: bool = True) -> subprocess.CompletedProcess:
    """Runs the CLI; with `ok`, asserts it exited 0."""
    p = subprocess.run([str(cli), *map(str, args)], capture_output=True, text=True)
    if ok:
        assert p.returncode == 0, f"lasermix {' '.join(map(str, args))}: {p.stderr}"
    return p


def read_bin(path: Path) -> np.ndarray:
    """A KITTI .bin as N x 4 float32."""
    return np.fromfile(path, dtype=np.float32).reshape(-1, 4)


def write_kitti(root: Path, scans) -> Path:
    """A SemanticKITTI dataset of (points N x 4 float32, labels uint32) in sequence 00."""
    seq = root / "sequences" / "00"
    (seq / "velodyne").mkdir(parents=True)
    (seq / "labels").mkdir()
    for i, (points, labels) in enumerate(scans):
        np.ascontiguousarray(points, np.float32).tofile(seq / "velodyne" / f"{i:06}.bin")
        np.ascontiguousarray(labels, np.uint32).tofile(seq / "labels" / f"{i:06}.label")
    return root


def rotated(points: np.ndarray, degrees: float) -> np.ndarray:
    """`points` turned about z (float32, in numpy's arithmetic)."""
    t = np.deg2rad(degrees)
    c, s = np.float32(np.cos(t)), np.float32(np.sin(t))
    out = points.copy()
    out[:, 0] = points[:, 0] * c - points[:, 1] * s
    out[:, 1] = points[:, 0] * s + points[:, 1] * c
    return out


@contextlib.contextmanager
def stood_in(modules: dict):
    """`sys.modules` with `modules` standing in for the imports they name, restored after."""
    saved = {k: sys.modules.get(k) for k in modules}
    sys.modules.update(modules)
    try:
        yield
    finally:
        for k, v in saved.items():
            if v is None:
                sys.modules.pop(k, None)
            else:
                sys.modules[k] = v

#!/usr/bin/env python3
"""The Python package against the Python users run today, on the same machine (issue 27):

1. `lasermix.lasermix` on the real SemanticKITTI scan paired with itself turned 90°, n = 4, both
   outputs, the Python call included, against the same algorithm in numpy (mmdet3d's
   `laser_mix_transform` written with numpy arrays, float32, run for both outputs);
2. reading and projecting the scan (`np.fromfile` + `lasermix.range_image`, 64 × 2048) against
   semantic-kitti-api's `LaserScan.open_scan`;
3. the fixed cost of one call: `lasermix.lasermix` on a 1,000-point scan, and `range_image` of
   1,000 points into a 16 × 128 image (the 64 × 2048 image's own cost is its 3 MB of output).

Each figure is the median of repeated calls after a warm-up. numpy's BLAS threads are held to one
(nothing here uses BLAS; its idle threads would only compete). Run it from the repository root
with the package installed into .venv (scripts/test installs it):

    OPENBLAS_NUM_THREADS=1 .venv/bin/python scripts/bench-python.py [--json]
"""

import json
import os
import sys
import time
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402

import lasermix  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT.parent / "shared" / "data" / "semantickitti" / "sequences" / "00"
SCAN = DATA / "velodyne" / "000000.bin"
LABEL = DATA / "labels" / "000000.label"


def numpy_lasermix(points, mask, mix_points, mix_mask, num_areas, pitch_angles):
    """mmdet3d's LaserMix.laser_mix_transform with numpy arrays in place of torch tensors."""
    down, up = pitch_angles[0] / 180 * np.pi, pitch_angles[1] / 180 * np.pi

    def pitch_of(p):
        rho = np.sqrt(p[:, 0] ** 2 + p[:, 1] ** 2)
        return np.clip(np.arctan2(p[:, 2], rho), down + 1e-5, up - 1e-5)

    pitch, mix_pitch = pitch_of(points), pitch_of(mix_points)
    angles = np.linspace(up, down, num_areas + 1)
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


def median_us(f, repeat):
    for _ in range(max(3, repeat // 10)):
        f()
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        f()
        times.append(time.perf_counter() - t)
    return float(np.median(times)) * 1e6


def rotated(points, degrees):
    t = np.deg2rad(degrees)
    c, s = np.float32(np.cos(t)), np.float32(np.sin(t))
    out = points.copy()
    out[:, 0] = points[:, 0] * c - points[:, 1] * s
    out[:, 1] = points[:, 0] * s + points[:, 1] * c
    return out


def main():
    if not SCAN.exists():
        sys.exit(f"bench-python: {SCAN} is not here (../shared/data)")
    from auxiliary.laserscan import LaserScan  # semantic-kitti-api, in .venv

    a = np.fromfile(SCAN, dtype=np.float32).reshape(-1, 4)
    la = np.fromfile(LABEL, dtype=np.uint32)
    b, lb = rotated(a, 90.0), la.copy()
    results = {"points": len(a), "cpus": os.cpu_count()}

    results["lasermix_us"] = median_us(lambda: lasermix.lasermix(a, la, b, lb, areas=4), 200)
    results["numpy_lasermix_us"] = median_us(
        lambda: (numpy_lasermix(a, la, b, lb, 4, [-25, 3]), numpy_lasermix(b, lb, a, la, 4, [-25, 3])),
        50,
    )
    results["range_image_us"] = median_us(
        lambda: lasermix.range_image(np.fromfile(SCAN, dtype=np.float32).reshape(-1, 4)), 100
    )
    scan = LaserScan(project=True, H=64, W=2048, fov_up=3.0, fov_down=-25.0)
    results["laserscan_open_scan_us"] = median_us(lambda: scan.open_scan(str(SCAN)), 30)

    small, small_labels = a[:1000].copy(), la[:1000].copy()
    results["lasermix_1000_points_us"] = median_us(
        lambda: lasermix.lasermix(small, small_labels, small, small_labels, areas=4), 5000
    )
    results["range_image_1000_points_16x128_us"] = median_us(
        lambda: lasermix.range_image(small, height=16, width=128), 5000
    )
    results["lasermix_speedup"] = results["numpy_lasermix_us"] / results["lasermix_us"]
    results["range_image_speedup"] = results["laserscan_open_scan_us"] / results["range_image_us"]

    if "--json" in sys.argv:
        print(json.dumps(results, indent=2))
        return
    print(f"real scan: {results['points']} points, {results['cpus']} CPUs")
    print(f"lasermix, both outputs, n = 4:   {results['lasermix_us']:9.0f} µs   numpy "
          f"{results['numpy_lasermix_us']:9.0f} µs   {results['lasermix_speedup']:5.1f}×")
    print(f"read + range image 64 × 2048:    {results['range_image_us']:9.0f} µs   LaserScan.open_scan "
          f"{results['laserscan_open_scan_us']:7.0f} µs   {results['range_image_speedup']:5.1f}×")
    print(f"one call, 1,000 points: lasermix {results['lasermix_1000_points_us']:.1f} µs, "
          f"range_image (16 × 128) {results['range_image_1000_points_16x128_us']:.1f} µs")


if __name__ == "__main__":
    main()

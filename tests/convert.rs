//! `lasermix convert`: conformance with semantic-kitti-api's range projection and Cylinder3D's
//! voxelisation on the real scan, the cache contract, and resumable, deterministic, sharded runs.

mod common;
use common::{run, s};
use lasermix::core::kind::Kind;
use std::path::Path;
use std::process::Command;

/// A 4-byte little-endian `.npy` array: its shape and values (the dtype is checked).
fn read_4<T>(path: &Path, descr: &str, from: fn([u8; 4]) -> T) -> (Vec<usize>, Vec<T>) {
    let (h, data) = common::npy_raw(path);
    assert_eq!(h.descr, descr, "{}", path.display());
    (
        h.shape,
        data.chunks_exact(4)
            .map(|b| from([b[0], b[1], b[2], b[3]]))
            .collect(),
    )
}
fn read_i32(path: &Path) -> (Vec<usize>, Vec<i32>) {
    read_4(path, "<i4", i32::from_le_bytes)
}
fn read_f32(path: &Path) -> (Vec<usize>, Vec<f32>) {
    read_4(path, "<f4", f32::from_le_bytes)
}

/// semantic-kitti-api `LaserScan.do_range_projection` (auxiliary/laserscan.py), written out again
/// here in numpy's f32 arithmetic: depth = norm, yaw = -arctan2(y, x), pitch = arcsin(z / depth),
/// proj_x = 0.5 * (yaw / pi + 1) * W, proj_y = (1 - (pitch + |fov_down|) / fov) * H, floor, clamp.
/// arctan2 and arcsin are taken correctly rounded to f32 (f64, rounded once), as lasermix computes
/// them; numpy's own float32 kernels differ at some points, which the numpy cross-check below
/// accounts for point by point.
#[allow(clippy::manual_clamp)] // spelled as numpy's np.minimum / np.maximum on purpose
fn reference_pixel(x: f32, y: f32, z: f32) -> (i32, i32, f32) {
    let fov_up = 3.0f64 / 180.0 * std::f64::consts::PI;
    let fov_down = -25.0f64 / 180.0 * std::f64::consts::PI;
    let fov = fov_down.abs() + fov_up.abs();
    let depth = (x * x + y * y + z * z).sqrt();
    let yaw = -((y as f64).atan2(x as f64) as f32);
    let pitch = ((z / depth) as f64).asin() as f32;
    let mut px = 0.5f32 * (yaw / std::f32::consts::PI + 1.0);
    let mut py = 1.0f32 - (pitch + fov_down.abs() as f32) / fov as f32;
    px *= 2048.0;
    py *= 64.0;
    let col = px.floor().min(2047.0).max(0.0) as i32;
    let row = py.floor().min(63.0).max(0.0) as i32;
    (row, col, depth)
}

fn python_with_numpy() -> bool {
    common::numpy_or_skip("the numpy cross-check does not run")
}

#[test]
fn real_scan_agrees_with_semantic_kitti_api_and_cylinder3d() {
    let root = shared_or_skip!("semantickitti");
    let bin = root.join("sequences/00/velodyne/000000.bin");
    let cache = tempfile::tempdir().unwrap();
    let (code, _, err) = run(&["convert", s(&root), "--out", s(cache.path()), "--quiet"]);
    assert_eq!(code, 0, "{err}");
    let dir = cache.path().join("scans/00/000000");
    let scan = lasermix::input::formats::kitti::read_bin(&bin).unwrap();
    let n = scan.len();
    let (shape, pp) = read_i32(&dir.join("point_pixel.npy"));
    assert_eq!(shape, vec![n, 2]);
    let mut owner_depth = vec![f32::INFINITY; 64 * 2048];
    for i in 0..n {
        let (row, col, depth) = reference_pixel(scan.x[i], scan.y[i], scan.z[i]);
        assert_eq!((pp[2 * i], pp[2 * i + 1]), (row, col), "point {i}");
        let slot = &mut owner_depth[row as usize * 2048 + col as usize];
        *slot = slot.min(depth);
    }
    // the range channel holds the closest point's depth; empty pixels -1
    let (shape, range) = read_f32(&dir.join("range.npy"));
    assert_eq!(shape, vec![5, 64, 2048]);
    for p in 0..64 * 2048 {
        let want = if owner_depth[p].is_finite() {
            owner_depth[p]
        } else {
            -1.0
        };
        assert_eq!(range[p], want, "pixel {p}");
    }
    let (_, index) = read_i32(&dir.join("range_index.npy"));
    for p in 0..64 * 2048 {
        if index[p] >= 0 {
            let i = index[p] as usize;
            assert_eq!(range[64 * 2048 + p], scan.x[i]);
            assert_eq!(range[4 * 64 * 2048 + p], scan.intensity[i]);
        }
    }
    // Cylinder3D: rho = sqrt(x**2 + y**2), phi = arctan2(y, x) in f32; clip and divide in f64
    let (shape, vc) = read_i32(&dir.join("voxel_coord.npy"));
    assert_eq!(shape, vec![n, 3]);
    let (min, max, grid) = (
        [0.0, -std::f64::consts::PI, -4.0],
        [50.0, std::f64::consts::PI, 2.0],
        [240.0, 180.0, 20.0],
    );
    for i in (0..n).step_by(7) {
        let pol = [
            (scan.x[i] * scan.x[i] + scan.y[i] * scan.y[i]).sqrt() as f64,
            (scan.y[i] as f64).atan2(scan.x[i] as f64) as f32 as f64,
            scan.z[i] as f64,
        ];
        for a in 0..3 {
            let interval = (max[a] - min[a]) / (grid[a] - 1.0);
            let want = ((pol[a].clamp(min[a], max[a]) - min[a]) / interval).floor() as i32;
            assert_eq!(vc[3 * i + a], want, "point {i} axis {a}");
        }
    }
    if !python_with_numpy() {
        return;
    }
    // The same formulas run by numpy itself on the same file, on each of numpy's arctan2 kernels
    // this CPU has: as dispatched (AVX-512 where the CPU has it) and with AVX-512 switched off
    // (glibc's atan2f and asinf).
    for (path, disable) in NUMPY_PATHS {
        let out = Command::new(common::python())
            .args(["-c", REFERENCE_PROJECTION, s(&bin), s(&dir)])
            .env("NPY_DISABLE_CPU_FEATURES", disable)
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{path}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        let r: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
        let count = |k: &str| r[k].as_u64().unwrap_or_else(|| panic!("{k}: {r}"));
        assert_eq!(count("points"), n as u64);
        assert_eq!(count("ambiguous"), 0, "{path}: a float64 value too close to a float32 midpoint to say which is correctly rounded: {r}");
        // lasermix is the correctly rounded projection at every point, pixel and cell ...
        for k in ["pixel_vs_rounded", "range_vs_rounded", "voxel_vs_rounded"] {
            assert_eq!(count(k), 0, "{path}: {k}: {r}");
        }
        // ... and the reference's own wherever the reference's float32 arctan2 and arcsin round
        // correctly (and, for the range image, at every pixel no such point is projected to)
        for k in [
            "pixel_vs_reference_elsewhere",
            "range_vs_reference_elsewhere",
            "voxel_vs_reference_elsewhere",
        ] {
            assert_eq!(count(k), 0, "{path}: {k}: {r}");
        }
        assert_eq!(r["dtypes"], "int32 float32 (5, 64, 2048) int32", "{path}");
        common::note(&format!(
            "numpy {} ({path}) on this CPU: its float32 arctan2 rounds {} of {n} points differently from the \
             correctly rounded value and arcsin {}; {} of them land in another pixel and {} in another \
             voxel cell; lasermix equals semantic-kitti-api's projection and Cylinder3D's cells at every \
             other point and the correctly rounded projection at all",
            r["numpy"].as_str().unwrap_or("?"),
            count("arctan2_rounded_differently"),
            count("arcsin_rounded_differently"),
            count("pixel_moved"),
            count("voxel_moved"),
        ));
    }
}

/// numpy's arctan2/arcsin kernels a test compares with: as numpy dispatches them on this CPU, and
/// with the AVX-512 kernels disabled (the path every CPU without AVX-512 takes: glibc's atan2f and
/// asinf). On a CPU without AVX-512 both are the glibc path.
const NUMPY_PATHS: [(&str, &str); 2] = [
    ("as dispatched", ""),
    ("AVX-512 off", "X86_V4 AVX512_ICL AVX512_SPR"),
];

/// semantic-kitti-api `do_range_projection` and Cylinder3D's `cart2polar` + clip + floor, in
/// numpy's float32 arithmetic, twice: with numpy's own float32 arctan2 and arcsin (the references
/// as they run on this machine) and with the correctly rounded ones (float64, rounded once to
/// float32). Numpy's float32 kernels are not correctly rounded (glibc's atan2f is an ulp off at
/// about one point in six of the real scan; the AVX-512 kernel elsewhere), so the references'
/// pixels depend on the CPU; lasermix's do not. Prints, as JSON, how many points each function
/// rounds differently, how many of those change pixel or cell, and how lasermix's cache differs
/// from each projection (everywhere, and away from the points rounded differently).
const REFERENCE_PROJECTION: &str = r#"
import json, sys, numpy as np
bin_path, cache = sys.argv[1], sys.argv[2]
scan = np.fromfile(bin_path, dtype=np.float32).reshape(-1, 4)
points = scan[:, 0:3]
scan_x, scan_y, scan_z = points[:, 0], points[:, 1], points[:, 2]
depth = np.linalg.norm(points, 2, axis=1)

def rounded(f, *args):
    # f in float64, rounded once to float32; `ambiguous` where the float64 value lies so close to
    # the midpoint of two float32s that its own error (under an ulp) could decide the rounding
    v = f(*(a.astype(np.float64) for a in args))
    r = v.astype(np.float32)
    side = np.where(v > r, np.float32(np.inf), np.float32(-np.inf))
    mid = (r.astype(np.float64) + np.nextafter(r, side).astype(np.float64)) / 2
    return r, np.abs(v - mid) <= np.abs(v) * 2.0 ** -50

atan_ref = np.arctan2(scan_y, scan_x)
atan_cr, amb_a = rounded(np.arctan2, scan_y, scan_x)
asin_ref = np.arcsin(scan_z / depth)
asin_cr, amb_s = rounded(np.arcsin, scan_z / depth)

def project(atan, asin):
    fov_up = 3.0 / 180.0 * np.pi; fov_down = -25.0 / 180.0 * np.pi; fov = abs(fov_down) + abs(fov_up)
    yaw = -atan; pitch = asin
    proj_x = 0.5 * (yaw / np.pi + 1.0); proj_y = 1.0 - (pitch + abs(fov_down)) / fov
    proj_x *= 2048; proj_y *= 64
    proj_x = np.maximum(0, np.minimum(2048 - 1, np.floor(proj_x))).astype(np.int32)
    proj_y = np.maximum(0, np.minimum(64 - 1, np.floor(proj_y))).astype(np.int32)
    order = np.argsort(depth)[::-1]
    proj_range = np.full((64, 2048), -1, dtype=np.float32)
    proj_range[proj_y[order], proj_x[order]] = depth[order]
    return proj_y, proj_x, proj_range

def voxelize(atan):
    xyz_pol = np.stack((np.sqrt(scan_x ** 2 + scan_y ** 2), atan, scan_z), axis=1)
    max_bound = np.asarray([50, np.pi, 2]); min_bound = np.asarray([0, -np.pi, -4]); grid = np.asarray([240, 180, 20])
    intervals = (max_bound - min_bound) / (grid - 1)
    return np.floor((np.clip(xyz_pol, min_bound, max_bound) - min_bound) / intervals).astype(int)

ref_y, ref_x, ref_range = project(atan_ref, asin_ref)
cr_y, cr_x, cr_range = project(atan_cr, asin_cr)
ref_vox, cr_vox = voxelize(atan_ref), voxelize(atan_cr)
pp = np.load(cache + "/point_pixel.npy", mmap_mode="r")
rng = np.load(cache + "/range.npy", mmap_mode="r")
vc = np.load(cache + "/voxel_coord.npy", mmap_mode="r")
differs = (atan_ref != atan_cr) | (asin_ref != asin_cr)
moved = (ref_y != cr_y) | (ref_x != cr_x)
touched = np.zeros((64, 2048), dtype=bool)
touched[ref_y[moved], ref_x[moved]] = True
touched[cr_y[moved], cr_x[moved]] = True
pixel_ref = (pp[:, 0] != ref_y) | (pp[:, 1] != ref_x)
vox_ref = np.any(vc != ref_vox, axis=1)
print(json.dumps({
    "numpy": np.__version__, "points": int(len(depth)),
    "ambiguous": int(np.sum(amb_a | amb_s)),
    "arctan2_rounded_differently": int(np.sum(atan_ref != atan_cr)),
    "arcsin_rounded_differently": int(np.sum(asin_ref != asin_cr)),
    "pixel_moved": int(np.sum(moved)),
    "voxel_moved": int(np.sum(np.any(ref_vox != cr_vox, axis=1))),
    "pixel_vs_rounded": int(np.sum((pp[:, 0] != cr_y) | (pp[:, 1] != cr_x))),
    "range_vs_rounded": int(np.sum(rng[0] != cr_range)),
    "voxel_vs_rounded": int(np.sum(np.any(vc != cr_vox, axis=1))),
    "pixel_vs_reference_elsewhere": int(np.sum(pixel_ref & ~differs)),
    "range_vs_reference_elsewhere": int(np.sum((rng[0] != ref_range) & ~touched)),
    "voxel_vs_reference_elsewhere": int(np.sum(vox_ref & ~differs)),
    "dtypes": "%s %s %s %s" % (pp.dtype, rng.dtype, rng.shape, vc.dtype),
}))
"#;

#[test]
fn golden_points_through_the_cli() {
    let d = tempfile::tempdir().unwrap();
    let scan = lasermix::core::scan::Scan {
        x: vec![10.0, 0.0, -10.0, 10.0, -10.0],
        y: vec![0.0, 10.0, -0.0, 10.0, 0.0],
        z: vec![0.0; 5],
        intensity: vec![0.5; 5],
        ..Default::default()
    };
    let bin = d.path().join("golden.bin");
    lasermix::input::formats::kitti::write_bin(&bin, &scan).unwrap();
    let cache = d.path().join("cache");
    let (code, _, err) = run(&["convert", s(&bin), "--out", s(&cache), "--quiet"]);
    assert_eq!(code, 0, "{err}");
    let dir = cache.join("scans/golden");
    let (_, pp) = read_i32(&dir.join("point_pixel.npy"));
    assert_eq!(&pp[0..2], &[6, 1024]);
    assert_eq!(pp[3], 512);
    assert_eq!(pp[5], 2047, "(-10, -0.0, 0) lands in the last column");
    assert_eq!(pp[9], 0, "(-10, +0.0, 0) lands in the first column");
    let (_, vc) = read_i32(&dir.join("voxel_coord.npy"));
    assert_eq!(&vc[9..12], &[67, 111, 12]);
    assert!(
        !dir.join("point_label.npy").exists(),
        "no labels, no label arrays"
    );
}

#[test]
fn cache_headers_are_what_numpy_expects() {
    let root = common::fixture("semantickitti-tiny");
    let cache = tempfile::tempdir().unwrap();
    let (code, _, err) = run(&["convert", s(&root), "--out", s(cache.path()), "--quiet"]);
    assert_eq!(code, 0, "{err}");
    let m: serde_json::Value =
        serde_json::from_slice(&std::fs::read(cache.path().join("manifest.json")).unwrap())
            .unwrap();
    assert_eq!(m["scans"].as_array().unwrap().len(), 6);
    let e = &m["scans"][0];
    let n = e["points"].as_u64().unwrap() as usize;
    let v = e["occupied_voxels"].as_u64().unwrap() as usize;
    let dir = cache.path().join(e["dir"].as_str().unwrap());
    let expect: [(&str, &str, Vec<usize>); 8] = [
        ("range.npy", "<f4", vec![5, 64, 2048]),
        ("range_index.npy", "<i4", vec![64, 2048]),
        ("point_pixel.npy", "<i4", vec![n, 2]),
        ("voxel_coord.npy", "<i4", vec![n, 3]),
        ("voxel_cells.npy", "<i4", vec![v, 3]),
        ("voxel_label.npy", "|u1", vec![v]),
        ("point_label.npy", "|u1", vec![n]),
        ("range_label.npy", "|u1", vec![64, 2048]),
    ];
    for (file, descr, shape) in &expect {
        let (h, data) = common::npy_raw(&dir.join(file));
        assert_eq!((&h.descr[..], &h.shape), (*descr, shape), "{file}");
        assert_eq!(h.data_offset % 64, 0);
        let item = if *descr == "|u1" { 1 } else { 4 };
        assert_eq!(data.len(), shape.iter().product::<usize>() * item, "{file}");
    }
    let (_, labels) = common::npy_raw(&dir.join("point_label.npy"));
    assert!(labels.iter().all(|&l| l <= 19));
    let (_, cells) = read_i32(&dir.join("voxel_cells.npy"));
    let cells: Vec<&[i32]> = cells.chunks(3).collect();
    assert!(
        cells.windows(2).all(|w| w[0] < w[1]),
        "cells sorted lexicographically and unique"
    );
    if python_with_numpy() {
        let script = "import sys, numpy as np\nfor f in sys.argv[2:]:\n    a = np.load(sys.argv[1] + '/' + f, mmap_mode='r')\n    print(f, a.dtype, a.shape)";
        let mut args = vec!["-c", script, s(&dir)];
        args.extend(expect.iter().map(|e| e.0));
        let out = Command::new(common::python()).args(&args).output().unwrap();
        let text = String::from_utf8_lossy(&out.stdout);
        assert!(text.contains("range.npy float32 (5, 64, 2048)"), "{text}");
        assert!(
            text.contains(&format!("voxel_label.npy uint8 ({v},)")),
            "{text}"
        );
        assert!(
            text.contains(&format!("point_pixel.npy int32 ({n}, 2)")),
            "{text}"
        );
    }
}

#[test]
fn jobs_1_and_2_give_identical_bytes_and_shards_merge_to_one_run() {
    let root = common::fixture("semantickitti-tiny");
    let d = tempfile::tempdir().unwrap();
    let (one, two, sharded) = (
        d.path().join("one"),
        d.path().join("two"),
        d.path().join("sharded"),
    );
    for (out, jobs) in [(&one, "1"), (&two, "2")] {
        let (code, _, err) = run(&[
            "convert",
            s(&root),
            "--out",
            s(out),
            "--jobs",
            jobs,
            "--quiet",
        ]);
        assert_eq!(code, 0, "{err}");
    }
    assert_eq!(common::tree_bytes(&one), common::tree_bytes(&two));
    for shard in ["0/2", "1/2"] {
        let (code, _, err) = run(&[
            "convert",
            s(&root),
            "--out",
            s(&sharded),
            "--shard",
            shard,
            "--quiet",
        ]);
        assert_eq!(code, 0, "{err}");
    }
    // --quiet before the subcommand, as every command that prints takes it
    let (code, out, err) = run(&["--quiet", "merge", s(&sharded)]);
    assert_eq!(code, 0, "{err}");
    assert!(out.is_empty(), "{out}");
    let mut merged = common::tree_bytes(&sharded);
    // the shard manifests, and the shards' lock files (empty once they ended)
    merged.retain(|k, _| !k.starts_with("manifest.shard-") && !k.starts_with(".lasermix.shard-"));
    assert_eq!(merged, common::tree_bytes(&one));
}

#[test]
fn a_killed_conversion_resumes_to_identical_bytes() {
    let data = common::synth(Kind::SemanticKitti, 1, 40, None, 21);
    let d = tempfile::tempdir().unwrap();
    let (whole, killed) = (d.path().join("whole"), d.path().join("killed"));
    let args = |out: &Path, last: &'static str| {
        vec![
            "convert".to_string(),
            s(data.path()).into(),
            "--out".into(),
            s(out).into(),
            "--jobs".into(),
            "1".into(),
            last.into(),
        ]
    };
    let (code, _, err) = run(&args(&whole, "--quiet")
        .iter()
        .map(String::as_str)
        .collect::<Vec<_>>());
    assert_eq!(code, 0, "{err}");
    let bin = assert_cmd::cargo::cargo_bin("lasermix");
    let mut child = Command::new(&bin)
        .args(args(&killed, "--quiet"))
        .spawn()
        .unwrap();
    let done = |dir: &Path| {
        (0..40)
            .filter(|f| dir.join(format!("scans/00/{f:06}/meta.json")).exists())
            .count()
    };
    let start = std::time::Instant::now();
    while done(&killed) < 5 && start.elapsed().as_secs() < 60 {
        std::thread::sleep(std::time::Duration::from_millis(2));
    }
    child.kill().unwrap();
    child.wait().unwrap();
    let before = done(&killed);
    assert!(before < 40, "the run finished before it could be killed");
    assert!(!killed.join("manifest.json").exists());
    let (code, out, err) = run(&args(&killed, "--json")
        .iter()
        .map(String::as_str)
        .collect::<Vec<_>>());
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(v["skipped"].as_u64().unwrap() as usize, before);
    assert_eq!(v["done"].as_u64().unwrap() as usize, 40 - before);
    assert_eq!(common::tree_bytes(&killed), common::tree_bytes(&whole));
}

#[test]
fn bad_scans_are_reported_and_skipped_with_a_non_zero_exit() {
    let d = tempfile::tempdir().unwrap();
    let root = d.path().join("data");
    common::copy_tree(&common::fixture("semantickitti-tiny"), &root);
    let bin = root.join("sequences/00/velodyne/000001.bin");
    let len = std::fs::metadata(&bin).unwrap().len();
    std::fs::OpenOptions::new()
        .write(true)
        .open(&bin)
        .unwrap()
        .set_len(len - 3)
        .unwrap();
    let label = root.join("sequences/01/labels/000000.label");
    let mut bytes = std::fs::read(&label).unwrap();
    bytes[0..4].copy_from_slice(&300u32.to_le_bytes());
    std::fs::write(&label, bytes).unwrap();
    let cache = d.path().join("cache");
    let (code, out, err) = run(&["convert", s(&root), "--out", s(&cache), "--json"]);
    assert_eq!(code, 1, "some scans failed: exit 1");
    assert!(
        err.contains("000001.bin") && err.contains("not a multiple"),
        "{err}"
    );
    assert!(
        err.contains("000000.label") && err.contains("unknown raw label id 300"),
        "{err}"
    );
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(
        (v["done"].as_u64(), v["failed"].as_u64()),
        (Some(4), Some(2))
    );
    assert!(!cache.join("scans/00/000001").exists());
    assert!(cache.join("scans/00/000002/meta.json").exists());
    let m: serde_json::Value =
        serde_json::from_slice(&std::fs::read(cache.join("manifest.json")).unwrap()).unwrap();
    assert_eq!(m["failed"].as_array().unwrap().len(), 2);
}

#[test]
fn nuscenes_rows_come_from_the_ring() {
    let root = common::fixture("nuscenes-tiny");
    let cache = tempfile::tempdir().unwrap();
    let (code, _, err) = run(&[
        "convert",
        s(&root),
        "--out",
        s(cache.path()),
        "--quiet",
        "--mmdet3d-labels",
    ]);
    assert_eq!(code, 0, "{err}");
    let ds = lasermix::input::dataset::Dataset::open(&root, &Default::default()).unwrap();
    let r = &ds.scans[0];
    let scan = ds.load(r, Default::default()).unwrap().scan;
    let dir = cache.path().join("scans").join(&r.id);
    let (shape, pp) = read_i32(&dir.join("point_pixel.npy"));
    assert_eq!(shape, vec![scan.len(), 2]);
    let n = scan.len();
    let ring = scan.ring.unwrap();
    assert!((0..n).all(|i| pp[2 * i] == 31 - ring[i] as i32));
    let (h, _) = common::npy_raw(&dir.join("range.npy"));
    assert_eq!(h.shape, vec![5, 32, 1920]);
    // mmdet3d indexing: classes 0..15, ignore = 16 (empty pixels too)
    let (_, rl) = common::npy_raw(&dir.join("range_label.npy"));
    assert!(rl.iter().all(|&l| l <= 16) && rl.contains(&16));
    let (_, pl) = common::npy_raw(&dir.join("point_label.npy"));
    let map = lasermix::input::labels::LabelMap::nuscenes();
    let labels = scan.labels.unwrap();
    assert!((0..labels.len()).all(|i| pl[i]
        == map.index(
            map.class_of(labels[i]).unwrap(),
            lasermix::input::labels::ClassIndexing::Mmdet3d
        )));
}

#[test]
fn vote_ignore_reproduces_cylinder3d() {
    let root = common::fixture("semantickitti-tiny");
    let d = tempfile::tempdir().unwrap();
    let (a, b) = (d.path().join("a"), d.path().join("b"));
    run(&["convert", s(&root), "--out", s(&a), "--no-range", "--quiet"]);
    run(&[
        "convert",
        s(&root),
        "--out",
        s(&b),
        "--no-range",
        "--vote-ignore",
        "--quiet",
    ]);
    let (_, la) = common::npy_raw(&a.join("scans/00/000000/voxel_label.npy"));
    let (_, lb) = common::npy_raw(&b.join("scans/00/000000/voxel_label.npy"));
    assert_eq!(la.len(), lb.len());
    // voting ignore can only turn cells to ignore, never to another class
    assert!(la.iter().zip(&lb).all(|(x, y)| x == y || *y == 0));
    assert!(!a.join("scans/00/000000/range.npy").exists());
}

#[test]
fn an_mcap_recording_converts_like_its_bin() {
    let mcap = shared_or_skip!("mcap/kitti-000000-ros2.mcap");
    let root = shared_or_skip!("semantickitti");
    let d = tempfile::tempdir().unwrap();
    let (a, b) = (d.path().join("mcap"), d.path().join("bin"));
    for (src, out) in [(&mcap, &a), (&root, &b)] {
        let (code, _, err) = run(&["convert", s(src), "--out", s(out), "--quiet"]);
        assert_eq!(code, 0, "{err}");
    }
    // the topic is one percent-encoded folder (docs/cache-format.md); the recording has no labels,
    // so no label arrays
    let dm = a.join("scans/%2Fkitti%2Fvelodyne_points/0");
    assert!(!dm.join("point_label.npy").exists());
    for f in [
        "range.npy",
        "range_index.npy",
        "point_pixel.npy",
        "voxel_coord.npy",
        "voxel_cells.npy",
    ] {
        assert_eq!(
            std::fs::read(dm.join(f)).unwrap(),
            std::fs::read(b.join("scans/00/000000").join(f)).unwrap(),
            "{f}"
        );
    }
}

#[test]
fn list_and_sequences_choose_the_scans() {
    let root = common::fixture("semantickitti-tiny");
    let d = tempfile::tempdir().unwrap();
    let list = d.path().join("list.txt");
    std::fs::write(&list, "/data_odometry_velodyne/dataset/sequences/train/01/velodyne/000002.bin\n00/000001\n99/000000\n").unwrap();
    let out = d.path().join("by-list");
    let (code, out_json, err) = run(&[
        "convert",
        s(&root),
        "--out",
        s(&out),
        "--list",
        s(&list),
        "--no-voxel",
        "--json",
    ]);
    // a list naming a scan that is not there: warned of, the rest converted, exit 1 (issue 11)
    assert_eq!(code, 1, "{err}");
    assert!(err.contains("99/000000 is not in"), "{err}");
    let v: serde_json::Value = serde_json::from_str(&out_json).unwrap();
    assert_eq!(v["done"], 2);
    assert!(
        out.join("scans/01/000002/range.npy").is_file()
            && out.join("scans/00/000001/range.npy").is_file()
    );
    let out = d.path().join("by-seq");
    let (code, out_json, _) = run(&[
        "convert",
        s(&root),
        "--out",
        s(&out),
        "--sequences",
        "01",
        "--no-range",
        "--json",
    ]);
    assert_eq!(code, 0);
    let v: serde_json::Value = serde_json::from_str(&out_json).unwrap();
    assert_eq!(v["done"], 3);
    assert!(!out.join("scans/00").exists());
}

/// Shards of other selections (or of the dataset before and after it changed) do not merge: each
/// shard records what its run dealt among the shards (count and ids hash), and merge refuses
/// shards that differ. Before, convert and stats shards of `--sequences 00` and of everything
/// merged into a set of 47 of 60 scans, exit 0 (split trial of 2026-12-24).
#[test]
fn shards_of_other_selections_do_not_merge() {
    let data = common::synth(Kind::SemanticKitti, 3, 4, Some(64), 3);
    let d = tempfile::tempdir().unwrap();
    for command in ["convert", "stats"] {
        let out = d.path().join(command);
        for (i, extra) in [(0, &["--sequences", "00"][..]), (1, &[]), (2, &[])] {
            let shard = format!("{i}/3");
            let mut args = vec![
                command,
                s(data.path()),
                "--out",
                s(&out),
                "--shard",
                &shard,
                "--quiet",
            ];
            args.extend(extra);
            let (code, _, err) = run(&args);
            assert_eq!(code, 0, "{command} {shard}: {err}");
        }
        let (code, _, err) = run(&["merge", s(&out)]);
        assert_eq!(code, 2, "{command}: {err}");
        assert!(
            err.contains("shard-1-of-3")
                && err.contains("dealt 12 scans")
                && err.contains("4 scans"),
            "{command}: {err}"
        );
        // the shards of one run still merge
        let good = d.path().join(format!("{command}-one-run"));
        for i in 0..3 {
            let shard = format!("{i}/3");
            let (code, _, err) = run(&[
                command,
                s(data.path()),
                "--out",
                s(&good),
                "--shard",
                &shard,
                "--quiet",
            ]);
            assert_eq!(code, 0, "{err}");
        }
        let (code, _, err) = run(&["merge", s(&good)]);
        assert_eq!(code, 0, "{command}: {err}");
    }
}

/// merge of a cache whose shards failed scans names each on stderr, as convert does, and exits 1
/// (it printed only "merged 58 scans (2 failed)").
#[test]
fn merge_names_the_scans_its_shards_failed() {
    let data = common::synth(Kind::SemanticKitti, 1, 4, Some(64), 3);
    let bin = data.path().join("sequences/00/velodyne/000001.bin");
    let bytes = std::fs::read(&bin).unwrap();
    std::fs::write(&bin, &bytes[..1001]).unwrap();
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("cache");
    for i in 0..2 {
        let shard = format!("{i}/2");
        let (code, _, err) = run(&[
            "convert",
            s(data.path()),
            "--out",
            s(&out),
            "--shard",
            &shard,
            "--quiet",
        ]);
        assert!(code == 0 || code == 1, "{err}");
    }
    let (code, _, err) = run(&["merge", s(&out)]);
    assert_eq!(code, 1, "{err}");
    assert!(
        err.contains("error: scan 00/000001") && err.contains("000001.bin"),
        "{err}"
    );
}

/// The ids a manifest lists, in its order.
fn manifest_ids(path: &Path) -> Vec<String> {
    let m: serde_json::Value = serde_json::from_slice(&std::fs::read(path).unwrap()).unwrap();
    m["scans"]
        .as_array()
        .unwrap()
        .iter()
        .map(|e| e["id"].as_str().unwrap().to_string())
        .collect()
}

/// A scan deleted from the dataset leaves the cache's manifest at the next run, with a warning.
/// In a sharded cache, each shard's rerun lists only what it is now dealt. Before, the deleted
/// scan stayed listed, and a scan the new deal moved to another shard was listed by two shards
/// (trial of 2026-12-24).
#[test]
fn a_scan_deleted_from_the_dataset_leaves_the_cache() {
    let data = common::synth(Kind::SemanticKitti, 1, 6, Some(64), 3);
    let d = tempfile::tempdir().unwrap();
    let (whole, sharded) = (d.path().join("whole"), d.path().join("sharded"));
    let convert = |out: &Path, shard: Option<&str>| {
        let mut args = vec!["convert", s(data.path()), "--out", s(out)];
        args.extend(shard.map(|sh| ["--shard", sh]).iter().flatten());
        let (code, _, err) = run(&args);
        assert_eq!(code, 0, "{err}");
        err
    };
    convert(&whole, None);
    convert(&sharded, Some("0/2"));
    convert(&sharded, Some("1/2"));
    let seq = data.path().join("sequences/00");
    std::fs::remove_file(seq.join("velodyne/000002.bin")).unwrap();
    std::fs::remove_file(seq.join("labels/000002.label")).unwrap();
    let want: Vec<String> = [0, 1, 3, 4, 5]
        .iter()
        .map(|f| format!("00/{f:06}"))
        .collect();

    let err = convert(&whole, None);
    assert!(
        err.contains("listed 1 scans that") && err.contains("(first: 00/000002)"),
        "{err}"
    );
    assert_eq!(manifest_ids(&whole.join("manifest.json")), want);

    // the deal of 5 scans: 0, 3, 5 to shard 0 and 1, 4 to shard 1 (it was 0, 2, 4 and 1, 3, 5)
    let err = convert(&sharded, Some("0/2"));
    assert!(err.contains("shard 0/2 is no longer dealt"), "{err}");
    convert(&sharded, Some("1/2"));
    let (code, _, err) = run(&["merge", s(&sharded)]);
    assert_eq!(code, 0, "{err}");
    assert_eq!(manifest_ids(&sharded.join("manifest.json")), want);
}

/// info on a sharded cache: before the merge (and after a shard wrote again) it says that
/// `lasermix merge` joins the shard manifests; after the merge it says the cache is merged, with
/// no warning (it used to suggest the merge again; trial of 2026-12-24).
#[test]
fn info_tells_a_merged_cache_from_one_to_merge() {
    let data = common::synth(Kind::SemanticKitti, 1, 4, Some(64), 3);
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("cache");
    let shard = |i: &str, extra: &[&str]| {
        let args = [
            "convert",
            s(data.path()),
            "--out",
            s(&out),
            "--shard",
            i,
            "--quiet",
        ];
        let (code, _, err) = run(&[&args[..], extra].concat());
        assert_eq!(code, 0, "{err}");
    };
    shard("0/2", &[]);
    shard("1/2", &[]);
    let (code, _, err) = run(&["merge", s(&out), "--quiet"]);
    assert_eq!(code, 0, "{err}");
    let (code, stdout, err) = run(&["info", s(&out)]);
    assert_eq!(code, 0, "{err}");
    assert!(
        stdout.contains("merged from the shard manifests"),
        "{stdout}"
    );
    assert!(!err.contains("merge"), "{err}");
    assert_eq!(common::json(&["info", s(&out), "--json"])["merged"], true);
    // shard 0 converts again, without voxels: manifest.json no longer joins the shards
    shard("0/2", &["--no-voxel", "--overwrite"]);
    // (exit 1: the folders manifest.json lists for shard 0 are no longer its parameters')
    let (code, _, err) = run(&["info", s(&out)]);
    assert_eq!(code, 1, "{err}");
    assert!(
        err.contains("which does not join them as they are now: `lasermix merge"),
        "{err}"
    );
    let (_, stdout, _) = run(&["info", s(&out), "--json"]);
    let v: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    assert_eq!(v["merged"], false, "{v}");
}

/// Three convert options that did something else than asked (trial of 2026-12-24):
/// - `--preview N` with `--shard` drew N per shard: now the first N scans selected, each by the
///   shard that converts it;
/// - `--preview` (and `--range`, `--fov`, `--rows`) with `--no-range` were ignored: now refused;
/// - `--rows ring` on scans without a ring column failed every scan (exit 1): now exit 2, once.
#[test]
fn previews_ring_rows_and_no_range_do_what_they_say() {
    let data = common::synth(Kind::SemanticKitti, 1, 6, Some(64), 3);
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("cache");
    for i in ["0/3", "1/3", "2/3"] {
        let (code, _, err) = run(&[
            "convert",
            s(data.path()),
            "--out",
            s(&out),
            "--shard",
            i,
            "--preview",
            "2",
            "--quiet",
        ]);
        assert_eq!(code, 0, "{err}");
    }
    let mut drawn: Vec<String> = std::fs::read_dir(out.join("preview"))
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with("_range.png"))
        .collect();
    drawn.sort();
    assert_eq!(drawn, ["00_000000_range.png", "00_000001_range.png"]);

    for extra in [
        &["--preview", "1"][..],
        &["--range", "32x1024"],
        &["--fov", "3,-25"],
        &["--rows", "ring"],
    ] {
        let other = d.path().join("no-range");
        let args = ["convert", s(data.path()), "--out", s(&other), "--no-range"];
        let (code, _, err) = run(&[&args[..], extra].concat());
        assert_eq!(code, 2, "{extra:?}: {err}");
        assert!(err.contains("and --no-range writes none"), "{err}");
        assert!(!other.exists());
    }

    let ring = d.path().join("ring");
    let (code, _, err) = run(&[
        "convert",
        s(data.path()),
        "--out",
        s(&ring),
        "--rows",
        "ring",
    ]);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("rows by ring need a ring column, and the first scan selected, 00/000000"),
        "{err}"
    );
    assert_eq!(err.matches("error").count(), 1, "{err}");
    assert!(!ring.exists());
}

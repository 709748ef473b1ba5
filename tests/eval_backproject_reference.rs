//! Conformance of `eval --backproject nla` and `--backproject knn` with numpy ports of their
//! references (tests/reference/backproject_reference.py, which names the repositories, paths and
//! commits): FIDNet's nearest label assignment (`semantic_inference.py`, `if_KNN == 2`) and
//! RangeNet++'s `postproc/KNN.py`. The scan is projected as lasermix does; the pixel classes are
//! the owners' labels with a seeded tenth of the pixels (and every empty pixel) given a random
//! class 0..=C; the port gets lasermix's proj_range / unproj_range / proj_argmax / px / py and
//! the classes of every point must agree, point for point.

mod common;

use lasermix::core::kind::Kind;
use lasermix::eval::backproject::{backproject, knn_weights, Knn, Rule};
use lasermix::geometry::range_image::{project, RangeImage};
use std::path::Path;
use std::process::Command;

const C: usize = 19;

/// The KNN settings checked: RangeNet++'s defaults, then others (a wider window, more
/// neighbours, a sigma that is not a short binary fraction, no cutoff: empty pixels vote).
const KNNS: [Knn; 3] = [
    Knn {
        k: 5,
        search: 5,
        sigma: 1.0,
        cutoff: 1.0,
    },
    Knn {
        k: 7,
        search: 7,
        sigma: 1.3,
        cutoff: 0.0,
    },
    Knn {
        k: 3,
        search: 5,
        sigma: 2.0,
        cutoff: 0.5,
    },
];

fn numpy_or_skip() -> bool {
    common::numpy_or_skip("the back-projection references are not run")
}

/// The pixel classes: the owner's class, a random one (0..=C) for every empty pixel and for a
/// seeded tenth of the others.
fn pixel_classes(img: &RangeImage, classes: &[u8], seed: u64) -> Vec<u8> {
    let mut rng = lasermix::core::rng::Rng::new(seed);
    img.index
        .iter()
        .map(|&o| {
            let random = rng.below(C as u64 + 1) as u8;
            if o < 0 || rng.chance(0.1) {
                random
            } else {
                classes[o as usize]
            }
        })
        .collect()
}

fn write(path: &Path, bytes: impl IntoIterator<Item = u8>) {
    std::fs::write(path, bytes.into_iter().collect::<Vec<u8>>()).unwrap();
}

/// The first points where `ours` and `theirs` differ, for the failure message.
fn mismatches(ours: &[u8], theirs: &[u8]) -> (usize, Vec<(usize, u8, u8)>) {
    let diff: Vec<_> = (0..ours.len())
        .filter(|&i| ours[i] != theirs[i])
        .map(|i| (i, ours[i], theirs[i]))
        .collect();
    (diff.len(), diff.into_iter().take(10).collect())
}

/// Projects `bin` (labels from `label`), runs both rules through lasermix and the port, and
/// asserts point-for-point equality; returns the port's summary.
fn check(bin: &Path, label: &Path, what: &str) -> serde_json::Value {
    let scan = lasermix::input::formats::kitti::read_bin(bin).unwrap();
    let raw = lasermix::input::formats::kitti::read_label(label, scan.len()).unwrap();
    let map = lasermix::input::labels::LabelMap::semantickitti();
    let classes: Vec<u8> = raw
        .iter()
        .map(|&r| map.class_of(lasermix::core::scan::semantic(r)).unwrap_or(0))
        .collect();
    let img = project(&scan, &lasermix::input::presets::range(Kind::SemanticKitti));
    let cls = pixel_classes(&img, &classes, 7);

    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let (h, w) = (img.height, img.width);
    std::fs::write(d.join("meta.json"), format!("{{\"H\": {h}, \"W\": {w}}}")).unwrap();
    let range = img.gather(&img.depth, -1.0);
    write(
        &d.join("proj_range.f32"),
        range.iter().flat_map(|v| v.to_le_bytes()),
    );
    write(
        &d.join("unproj_range.f32"),
        img.depth.iter().flat_map(|v| v.to_le_bytes()),
    );
    write(&d.join("proj_argmax.u8"), cls.iter().copied());
    write(
        &d.join("px.i32"),
        img.point_pixel.iter().flat_map(|p| p[1].to_le_bytes()),
    );
    write(
        &d.join("py.i32"),
        img.point_pixel.iter().flat_map(|p| p[0].to_le_bytes()),
    );

    let script =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/reference/backproject_reference.py");
    let mut cmd = Command::new(common::python());
    cmd.arg(&script).arg(d).args(["--classes", &C.to_string()]);
    for k in KNNS {
        cmd.arg("--knn")
            .arg(format!("{},{},{},{}", k.k, k.search, k.sigma, k.cutoff));
    }
    let o = cmd.output().expect("python runs");
    assert!(
        o.status.success(),
        "the reference port failed ({}):\n{}",
        o.status,
        String::from_utf8_lossy(&o.stderr)
    );
    let summary: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(summary["points"], scan.len());

    let nla = backproject(&img, &cls, C, Rule::Nla);
    let (n, first) = mismatches(&nla, &std::fs::read(d.join("nla.u8")).unwrap());
    assert_eq!(
        n, 0,
        "{what}: nla differs from FIDNet's at {n} points, first (point, ours, FIDNet's): {first:?}"
    );
    // FIDNet's later commit unfolds proj_range / 80 * 80 (float32): report how far that moves it
    let (n80, _) = mismatches(&nla, &std::fs::read(d.join("nla80.u8")).unwrap());
    eprintln!(
        "{what}: nla vs FIDNet 8ee6efcc (ranges / 80 * 80, {} pixels changed): {n80} of {} points differ",
        summary["nla80_changed_pixels"],
        scan.len()
    );
    // the direct rule would not pass: the test can tell the rules apart
    let direct = backproject(&img, &cls, C, Rule::Direct);
    assert_ne!(mismatches(&direct, &nla).0, 0, "{what}: nla = direct here");

    for (j, k) in KNNS.iter().enumerate() {
        let ours = backproject(&img, &cls, C, Rule::Knn(*k));
        let theirs = std::fs::read(d.join(format!("knn{j}.u8"))).unwrap();
        let (n, first) = mismatches(&ours, &theirs);
        assert_eq!(
            n, 0,
            "{what}: knn {k:?} differs from RangeNet++'s at {n} points, first (point, ours, \
             RangeNet++'s): {first:?}"
        );
        assert_ne!(
            mismatches(&ours, &direct).0,
            0,
            "{what}: knn {k:?} = direct here"
        );
        let info = &summary["knn"][j];
        eprintln!(
            "{what}: knn {k:?}: equal at all {} points; {} points have a vote-changing tie at the \
             k-th distance (broken to the lowest window index, as CUDA's topk does), {} of them \
             voted otherwise by the CPU's topk (std::nth_element); AVX-512 sum order changes {} \
             weights",
            scan.len(),
            info["vote_changing_ties"],
            info["cpu_topk_differs"],
            info["avx512_weights_differ"]
        );
    }
    summary
}

#[test]
fn nla_and_knn_equal_the_references_on_a_synthetic_scan() {
    if !numpy_or_skip() {
        return;
    }
    let ds = common::synth(Kind::SemanticKitti, 1, 1, None, 5);
    let seq = ds.path().join("sequences/00");
    check(
        &seq.join("velodyne/000000.bin"),
        &seq.join("labels/000000.label"),
        "synthetic",
    );
}

#[test]
fn nla_and_knn_equal_the_references_on_a_real_scan() {
    let seq = shared_or_skip!("semantickitti/sequences/00");
    if !numpy_or_skip() {
        return;
    }
    check(
        &seq.join("velodyne/000000.bin"),
        &seq.join("labels/000000.label"),
        "SemanticKITTI 00/000000",
    );
}

/// 1 − the Gaussian kernel, bit for bit as torch computes it (Python-float scalars, torch's CPU
/// summation order), for windows and sigmas where a plain f32 running sum or an f32 sigma would
/// move a last bit.
#[test]
fn knn_weights_equal_torchs_bit_for_bit() {
    if !numpy_or_skip() {
        return;
    }
    let grid: Vec<(usize, f64)> = [3usize, 5, 7, 9, 31]
        .iter()
        .flat_map(|&s| [0.5, 0.7, 1.0, 1.3, 2.0, 3.0].map(move |g| (s, g)))
        .collect();
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    // an empty 1×1 scan: only the weights are wanted
    std::fs::write(d.join("meta.json"), "{\"H\": 1, \"W\": 1}").unwrap();
    std::fs::write(d.join("proj_range.f32"), (-1f32).to_le_bytes()).unwrap();
    for f in ["unproj_range.f32", "px.i32", "py.i32"] {
        std::fs::write(d.join(f), b"").unwrap();
    }
    std::fs::write(d.join("proj_argmax.u8"), [0u8]).unwrap();
    let script =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/reference/backproject_reference.py");
    let mut cmd = Command::new(common::python());
    cmd.arg(&script).arg(d).args(["--classes", "19"]);
    for (s, g) in &grid {
        cmd.arg("--weights").arg(format!("{s},{g}"));
    }
    let o = cmd.output().expect("python runs");
    assert!(
        o.status.success(),
        "the reference port failed: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    let summary: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    for (j, (s, g)) in grid.iter().enumerate() {
        let theirs: Vec<u32> = summary["weights"][j]["bits"]
            .as_array()
            .unwrap()
            .iter()
            .map(|b| b.as_u64().unwrap() as u32)
            .collect();
        let ours: Vec<u32> = knn_weights(*s, *g).iter().map(|w| w.to_bits()).collect();
        assert_eq!(ours, theirs, "1 - get_gaussian_kernel({s}, {g})");
    }
}

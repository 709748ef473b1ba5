//! `lasermix stats` against direct computations written here: the real SemanticKITTI scan's
//! counts under mix's inclination rule and under semantic-kitti-api's projection rows grouped in
//! 8s, heatmap sums, H(Y|A) from the counts; on synthetic data, the order of the partitions'
//! entropies, the random control and M = 1.

mod common;

use common::{json, s};
use std::collections::BTreeMap;
use std::path::Path;

/// The learning map of semantic-kitti-api's `semantic-kitti.yaml` (the reference file in
/// ../shared/data/config), read here with a YAML parser, not through lasermix's label maps.
fn learning_map(yaml: &Path) -> BTreeMap<u32, usize> {
    let v: serde_norway::Value =
        serde_norway::from_str(&std::fs::read_to_string(yaml).unwrap()).unwrap();
    v["learning_map"]
        .as_mapping()
        .unwrap()
        .iter()
        .map(|(k, c)| (k.as_u64().unwrap() as u32, c.as_u64().unwrap() as usize))
        .collect()
}

fn read_f32(path: &Path) -> Vec<f32> {
    std::fs::read(path)
        .unwrap()
        .chunks_exact(4)
        .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
        .collect()
}

fn read_u32(path: &Path) -> Vec<u32> {
    std::fs::read(path)
        .unwrap()
        .chunks_exact(4)
        .map(|b| u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
        .collect()
}

/// The counts of stats.json as a table [class][area].
fn counts(v: &serde_json::Value) -> Vec<Vec<u64>> {
    v["counts"]
        .as_array()
        .unwrap()
        .iter()
        .map(|r| {
            r.as_array()
                .unwrap()
                .iter()
                .map(|x| x.as_u64().unwrap())
                .collect()
        })
        .collect()
}

/// H(Y|A) in bits over classes 1…C, written out from the definition.
fn h_y_given_a(t: &[Vec<u64>]) -> f64 {
    let areas = t[0].len();
    let n: u64 = t[1..].iter().flatten().sum();
    let mut h = 0.0;
    for a in 0..areas {
        let na: u64 = t[1..].iter().map(|r| r[a]).sum();
        for r in &t[1..] {
            if r[a] > 0 {
                let p = r[a] as f64 / na as f64;
                h -= (na as f64 / n as f64) * p * p.log2();
            }
        }
    }
    h
}

fn h_y(t: &[Vec<u64>]) -> f64 {
    let tot: Vec<u64> = t[1..].iter().map(|r| r.iter().sum()).collect();
    let n: u64 = tot.iter().sum();
    tot.iter()
        .filter(|&&c| c > 0)
        .map(|&c| {
            let p = c as f64 / n as f64;
            -p * p.log2()
        })
        .sum()
}

struct RealScan {
    x: Vec<f32>,
    y: Vec<f32>,
    z: Vec<f32>,
    class: Vec<usize>,
}

fn real_scan(root: &Path) -> RealScan {
    let pts = read_f32(&root.join("sequences/00/velodyne/000000.bin"));
    let raw = read_u32(&root.join("sequences/00/labels/000000.label"));
    let yaml = root.join("../config/semantic-kitti.yaml");
    let lm = learning_map(&yaml);
    let class = raw.iter().map(|l| lm[&(l & 0xFFFF)]).collect();
    RealScan {
        x: pts.iter().step_by(4).copied().collect(),
        y: pts.iter().skip(1).step_by(4).copied().collect(),
        z: pts.iter().skip(2).step_by(4).copied().collect(),
        class,
    }
}

fn run_stats(root: &Path, out: &Path, extra: &[&str]) -> serde_json::Value {
    let mut args = vec!["stats", s(root), "--out", s(out), "--json", "--quiet"];
    args.extend_from_slice(extra);
    json(&args)
}

#[test]
fn real_scan_inclination_counts_equal_mix_rule_point_by_point() {
    let root = shared_or_skip!("semantickitti");
    let scan = real_scan(&root);
    let tmp = tempfile::tempdir().unwrap();
    let v = run_stats(
        &root,
        &tmp.path().join("o"),
        &[
            "--partition",
            "inclination",
            "--areas",
            "8",
            "--pitch=3,-25",
        ],
    );
    // mix's LaserMix rule (docs/mixing.md; LaserMix's mmdet3d transform): bounds
    // linspace(3, -25, 9) in degrees, as f32 radians; pitch = atan2(z, sqrt(x²+y²)) in f32,
    // clamped into [down + 1e-5, up − 1e-5]; area = number of inner bounds b with pitch <= b
    let bounds: Vec<f32> = (0..=8)
        .map(|i| ((3.0 + i as f64 * (-28.0 / 8.0)) / 180.0 * std::f64::consts::PI) as f32)
        .collect();
    let (lo, hi) = (
        ((-25f64).to_radians() + 1e-5) as f32,
        (3f64.to_radians() - 1e-5) as f32,
    );
    let mut want = vec![vec![0u64; 8]; 20];
    for i in 0..scan.x.len() {
        let rho = (scan.x[i] * scan.x[i] + scan.y[i] * scan.y[i]).sqrt();
        let pitch = ((scan.z[i] as f64).atan2(rho as f64) as f32).clamp(lo, hi);
        let area = bounds[1..8].iter().filter(|&&b| pitch <= b).count();
        want[scan.class[i]][area] += 1;
    }
    let got = counts(&v);
    assert_eq!(got, want);
    assert_eq!(v["points"], 123389, "../shared/data/README: 123,389 points");
    // H(Y|A) from the counts, by the formula, to 1e-12
    let h = v["entropy"]["h_y_given_a"].as_f64().unwrap();
    assert!((h - h_y_given_a(&want)).abs() < 1e-12, "{h}");
    assert!((v["entropy"]["h_y"].as_f64().unwrap() - h_y(&want)).abs() < 1e-12);
    let mi = v["entropy"]["mutual_information"].as_f64().unwrap();
    assert!((mi - (h_y(&want) - h_y_given_a(&want))).abs() < 1e-12);
}

/// semantic-kitti-api's `do_range_projection` row, in f32: depth = ‖p‖, pitch = asin(z / depth),
/// row = floor((1 − (pitch + |down|) / fov) · H), clamped into 0…H−1.
fn api_row(x: f32, y: f32, z: f32) -> usize {
    let depth = (x * x + y * y + z * z).sqrt();
    let down = (25.0f64 / 180.0 * std::f64::consts::PI) as f32;
    let fov = ((25.0f64 + 3.0) / 180.0 * std::f64::consts::PI) as f32;
    let pitch = ((z / (depth + 1e-8f32)) as f64).asin() as f32;
    let row = ((1.0f32 - (pitch + down) / fov) * 64.0f32).floor();
    row.clamp(0.0, 63.0) as usize
}

fn api_col(x: f32, y: f32) -> usize {
    let yaw = -((y as f64).atan2(x as f64) as f32);
    let col = (0.5f32 * (yaw / std::f32::consts::PI + 1.0f32) * 2048.0f32).floor();
    col.clamp(0.0, 2047.0) as usize
}

#[test]
fn real_scan_beam_groups_are_the_projection_rows_in_eights_and_heatmaps_sum_to_the_classes() {
    let root = shared_or_skip!("semantickitti");
    let scan = real_scan(&root);
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("o");
    let v = run_stats(&root, &out, &["--partition", "beam", "--areas", "8"]);
    let mut want = vec![vec![0u64; 8]; 20];
    let mut heat = vec![0u32; 20 * 64 * 2048];
    for i in 0..scan.x.len() {
        let row = api_row(scan.x[i], scan.y[i], scan.z[i]);
        want[scan.class[i]][row / 8] += 1;
        heat[scan.class[i] * 64 * 2048 + row * 2048 + api_col(scan.x[i], scan.y[i])] += 1;
    }
    assert_eq!(counts(&v), want);
    let h = v["entropy"]["h_y_given_a"].as_f64().unwrap();
    assert!((h - h_y_given_a(&want)).abs() < 1e-12);
    assert!(v["partition"]["area_0"].as_str().unwrap().contains("top"));
    // heatmaps.npy: uint32 [20, 64, 2048], every class's plane sums to its points
    let got: ndarray::Array3<u32> =
        lasermix::output::cache::reader::read_array(&out.join("heatmaps.npy")).unwrap();
    assert_eq!(got.shape(), &[20, 64, 2048]);
    for (c, row) in want.iter().enumerate() {
        let sum: u64 = got
            .index_axis(ndarray::Axis(0), c)
            .iter()
            .map(|&x| x as u64)
            .sum();
        assert_eq!(sum, row.iter().sum::<u64>(), "class {c}");
    }
    assert_eq!(
        got.into_raw_vec_and_offset().0,
        heat,
        "per pixel, as the api projects"
    );
    // numpy opens it memory-mapped
    let py = common::python();
    let code = "import sys, numpy as np\na = np.load(sys.argv[1], mmap_mode='r')\nprint(a.dtype, a.shape, int(a.sum()))";
    match std::process::Command::new(&py)
        .args(["-c", code, s(&out.join("heatmaps.npy"))])
        .output()
    {
        Ok(o) if o.status.success() => {
            assert_eq!(
                String::from_utf8_lossy(&o.stdout).trim(),
                "uint32 (20, 64, 2048) 123389"
            )
        }
        _ => common::skip(
            common::Need::Numpy,
            "numpy is not available to open heatmaps.npy",
        ),
    }
}

fn sweep_entry<'a>(v: &'a serde_json::Value, kind: &str, m: u64) -> &'a serde_json::Value {
    v["sweep"]
        .as_array()
        .unwrap()
        .iter()
        .find(|e| {
            e["kind"] == kind && e["areas"] == m && (kind != "grid" || e["azimuth_areas"] == 1)
        })
        .unwrap_or_else(|| panic!("no sweep entry {kind} {m}"))
}

#[test]
fn synthetic_inclination_and_beam_beat_azimuth_random_is_no_prior_and_one_area_is_h_y() {
    let data = common::synth(
        lasermix::core::kind::Kind::SemanticKitti,
        3,
        2,
        Some(512),
        21,
    );
    let tmp = tempfile::tempdir().unwrap();
    let v = run_stats(data.path(), &tmp.path().join("o"), &["--sweep"]);
    let hy = v["entropy"]["h_y"].as_f64().unwrap();
    assert!(hy > 1.0, "a street scene has several classes: {hy}");
    let h = |kind: &str, m: u64| sweep_entry(&v, kind, m)["h_y_given_a"].as_f64().unwrap();
    for m in 2..=8 {
        assert!(h("inclination", m) < h("azimuth", m), "M = {m}");
        assert!(h("beam", m) < h("azimuth", m), "M = {m}");
        assert!(
            (h("random", m) - hy).abs() < 0.01,
            "random M = {m}: {} vs {hy}",
            h("random", m)
        );
        assert!(h("random", m) <= hy + 1e-12);
    }
    for kind in ["inclination", "beam", "azimuth", "grid", "radius", "random"] {
        assert_eq!(h(kind, 1), hy, "{kind} with one area is H(Y) exactly");
        assert_eq!(sweep_entry(&v, kind, 1)["mutual_information"], 0.0);
    }
    // each sweep entry's H(Y|A) is the formula on its own counts; the list is ranked
    let mut last = f64::MIN;
    for e in v["sweep"].as_array().unwrap() {
        let got = e["h_y_given_a"].as_f64().unwrap();
        assert!((got - h_y_given_a(&counts(e))).abs() < 1e-12);
        assert!(got >= last);
        last = got;
    }
    // the sweep's beam M = 8 is the main run's partition
    assert_eq!(counts(sweep_entry(&v, "beam", 8)), counts(&v));
    // the single runs agree with the sweep
    for kind in ["inclination", "azimuth", "radius", "random"] {
        let one = run_stats(
            data.path(),
            &tmp.path().join(kind),
            &["--partition", kind, "--areas", "5"],
        );
        assert_eq!(counts(&one), counts(sweep_entry(&v, kind, 5)), "{kind}");
    }
    let grid = run_stats(
        data.path(),
        &tmp.path().join("grid"),
        &[
            "--partition",
            "grid",
            "--areas",
            "3",
            "--azimuth-areas",
            "4",
        ],
    );
    let e = v["sweep"]
        .as_array()
        .unwrap()
        .iter()
        .find(|e| e["kind"] == "grid" && e["areas"] == 3 && e["azimuth_areas"] == 4)
        .unwrap();
    assert_eq!(counts(&grid), counts(e));
    assert_eq!(counts(&grid)[0].len(), 12);
}

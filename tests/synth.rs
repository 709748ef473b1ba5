//! The synthetic generator: layouts that `info` reads back with matching counts, realistic density,
//! the paper's spatial prior, and determinism for a seed.

mod common;
use common::s;
use lasermix::dataset::{Dataset, Kind, OpenOptions};
use lasermix::geometry::angles::inclination;
use lasermix::scan::semantic;
use std::collections::BTreeMap;

/// Per class (raw id): the share of its points on each quarter of the 64 beams, lowest quarter first.
fn beam_quarters(root: &std::path::Path) -> BTreeMap<u32, [f64; 4]> {
    let ds = Dataset::open(root, &OpenOptions::default()).unwrap();
    let mut counts: BTreeMap<u32, [u64; 4]> = BTreeMap::new();
    for r in &ds.scans {
        let scan = ds.load(r, Default::default()).unwrap().scan;
        let labels = scan.labels.as_ref().unwrap();
        for (i, &label) in labels.iter().enumerate() {
            let deg = inclination(scan.x[i], scan.y[i], scan.z[i]).to_degrees();
            let q = (((deg + 25.0) / 28.0 * 4.0).floor() as i64).clamp(0, 3) as usize;
            counts.entry(semantic(label)).or_default()[q] += 1;
        }
    }
    counts
        .into_iter()
        .map(|(k, c)| {
            let t = c.iter().sum::<u64>() as f64;
            (
                k,
                [
                    c[0] as f64 / t,
                    c[1] as f64 / t,
                    c[2] as f64 / t,
                    c[3] as f64 / t,
                ],
            )
        })
        .collect()
}

#[test]
fn full_scans_are_realistic_and_hold_the_spatial_prior() {
    let d = common::synth(Kind::SemanticKitti, 1, 4, None, 11);
    let v = common::json(&["info", s(d.path()), "--json"]);
    let median = v["points"]["median"].as_u64().unwrap();
    assert!(
        (100_000..=130_000).contains(&median),
        "median {median} points per 64-beam scan"
    );
    assert_eq!(v["beams"]["count"], 64);
    let q = beam_quarters(d.path());
    // road (40) and sidewalk (48) lie mostly on the lowest beams
    assert!(
        q[&40][0] + q[&40][1] > 0.75,
        "road on the lower half: {:?}",
        q[&40]
    );
    assert!(
        q[&40][0] > q[&40][1] && q[&40][1] > q[&40][2] && q[&40][2] > q[&40][3],
        "road thins out upwards: {:?}",
        q[&40]
    );
    assert!(
        q[&48][0] + q[&48][1] > 0.5,
        "sidewalk on the lower half: {:?}",
        q[&48]
    );
    // vegetation (70) and building (50) mostly on the upper half
    assert!(
        q[&70][2] + q[&70][3] > 0.5,
        "vegetation on the upper half: {:?}",
        q[&70]
    );
    assert!(
        q[&50][2] + q[&50][3] > 0.5,
        "building on the upper half: {:?}",
        q[&50]
    );
    // cars (10) in between: mostly on the middle two quarters
    assert!(
        q[&10][1] + q[&10][2] > 0.5,
        "cars in the middle: {:?}",
        q[&10]
    );
}

#[test]
fn info_reads_back_what_synth_wrote() {
    let d = common::synth(Kind::SemanticKitti, 2, 3, Some(256), 5);
    let ds = Dataset::open(d.path(), &OpenOptions::default()).unwrap();
    let mut points = 0u64;
    let mut labels: BTreeMap<String, u64> = BTreeMap::new();
    for r in &ds.scans {
        let scan = ds.load(r, Default::default()).unwrap().scan;
        points += scan.len() as u64;
        for &l in scan.labels.as_ref().unwrap() {
            *labels.entry(semantic(l).to_string()).or_default() += 1;
        }
        let bin = std::fs::metadata(r.points_path()).unwrap().len();
        assert_eq!(bin, 16 * scan.len() as u64);
    }
    let v = common::json(&["info", s(d.path()), "--json"]);
    assert_eq!(v["scans"], 6);
    assert_eq!(v["points"]["total"], points);
    let got: BTreeMap<String, u64> = v["labels"]
        .as_object()
        .unwrap()
        .iter()
        .map(|(k, v)| (k.clone(), v.as_u64().unwrap()))
        .collect();
    assert_eq!(got, labels);
    for seq in ["00", "01"] {
        let dir = d.path().join("sequences").join(seq);
        assert_eq!(
            std::fs::read_to_string(dir.join("poses.txt"))
                .unwrap()
                .lines()
                .count(),
            3
        );
        assert_eq!(
            std::fs::read_to_string(dir.join("times.txt"))
                .unwrap()
                .lines()
                .count(),
            3
        );
        assert!(std::fs::read_to_string(dir.join("calib.txt"))
            .unwrap()
            .contains("Tr:"));
    }
}

#[test]
fn nuscenes_layout_has_tables_rings_and_both_subsets() {
    let d = common::synth(Kind::NuScenes, 5, 3, None, 3);
    let v = common::json(&["info", s(d.path()), "--json"]);
    assert_eq!(v["kind"], "nuscenes");
    assert_eq!(v["scans"], 15);
    assert_eq!(v["subsets"]["train"], 12);
    assert_eq!(v["subsets"]["val"], 3);
    assert_eq!(v["beams"]["count"], 32);
    let median = v["points"]["median"].as_u64().unwrap();
    assert!(
        (30_000..=40_000).contains(&median),
        "median {median} points per 32-beam scan"
    );
    let ds = Dataset::open(d.path(), &OpenOptions::default()).unwrap();
    let first = &ds.scans[0];
    assert_eq!(first.id.len(), 32);
    assert_eq!(first.sample_token.as_ref().unwrap().len(), 32);
    assert_eq!((first.sequence.as_str(), first.frame), ("scene-0001", 0));
    assert_eq!(ds.scans[2].frame, 2);
    let scan = ds.load(first, Default::default()).unwrap().scan;
    assert!(scan.intensity.iter().all(|&i| (0.0..=255.0).contains(&i)));
    let ring = scan.ring.unwrap();
    assert_eq!(
        (*ring.iter().min().unwrap(), *ring.iter().max().unwrap()),
        (0, 31)
    );
    for t in [
        "scene",
        "sample",
        "sample_data",
        "lidarseg",
        "category",
        "ego_pose",
        "log",
        "sensor",
        "calibrated_sensor",
    ] {
        assert!(
            d.path()
                .join("v1.0-trainval")
                .join(format!("{t}.json"))
                .is_file(),
            "{t}.json"
        );
    }
    let cats: serde_json::Value = serde_json::from_slice(
        &std::fs::read(d.path().join("v1.0-trainval/category.json")).unwrap(),
    )
    .unwrap();
    assert_eq!(cats.as_array().unwrap().len(), 32);
}

#[test]
fn same_seed_same_bytes_other_seed_other_bytes() {
    let a = common::synth(Kind::SemanticKitti, 1, 2, Some(128), 42);
    let b = common::synth(Kind::SemanticKitti, 1, 2, Some(128), 42);
    let c = common::synth(Kind::SemanticKitti, 1, 2, Some(128), 43);
    assert_eq!(common::tree_bytes(a.path()), common::tree_bytes(b.path()));
    assert_ne!(common::tree_bytes(a.path()), common::tree_bytes(c.path()));
    let n1 = common::synth(Kind::NuScenes, 2, 2, Some(128), 42);
    let n2 = common::synth(Kind::NuScenes, 2, 2, Some(128), 42);
    assert_eq!(common::tree_bytes(n1.path()), common::tree_bytes(n2.path()));
}

#[test]
fn scribblekitti_layout_is_detected_with_sparse_labels() {
    let v = common::json(&["info", s(&common::fixture("scribblekitti-tiny")), "--json"]);
    assert_eq!(v["kind"], "scribblekitti");
    let labels = v["labels"].as_object().unwrap();
    let total: u64 = labels.values().map(|v| v.as_u64().unwrap()).sum();
    assert!(
        labels["0"].as_u64().unwrap() * 2 > total,
        "most points carry no scribble"
    );
}

#[test]
fn fixtures_are_what_the_script_makes() {
    // scripts/make-fixtures: semantickitti-tiny = 2 sequences × 3 scans, 128 columns, seed 7
    let d = common::synth(Kind::SemanticKitti, 2, 3, Some(128), 7);
    assert_eq!(
        common::tree_bytes(d.path()),
        common::tree_bytes(&common::fixture("semantickitti-tiny"))
    );
}

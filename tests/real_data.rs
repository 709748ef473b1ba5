//! Conformance with the real files in ../shared/data, against the measured facts of its README
//! (numpy reading of the same files). Each test skips with a message when the data are absent.

mod common;
use common::s;
use lasermix::core::kind::Kind;
use lasermix::input::dataset::{Dataset, OpenOptions};
use lasermix::input::formats::{kitti, nuscenes};

/// The one file of a sample-data folder.
fn first_file(dir: &std::path::Path) -> std::path::PathBuf {
    std::fs::read_dir(dir)
        .unwrap()
        .next()
        .unwrap()
        .unwrap()
        .path()
}

#[test]
fn semantickitti_scan_info_matches_the_readme() {
    let root = shared_or_skip!("semantickitti");
    let v = common::json(&["info", s(&root), "--json"]);
    assert_eq!(v["kind"], "semantickitti");
    assert_eq!(v["scans"], 1);
    assert_eq!(v["points"]["total"], 123389);
    assert_eq!(v["points"]["min"], 123389);
    assert_eq!(v["points"]["median"], 123389);
    assert_eq!(v["points"]["max"], 123389);
    // ../shared/data/README.md: semantic ids and counts
    let expected = [
        (0, 4458),
        (1, 5),
        (10, 544),
        (11, 20),
        (30, 23),
        (40, 20975),
        (44, 84),
        (48, 30092),
        (50, 2126),
        (51, 531),
        (52, 809),
        (70, 24514),
        (71, 3978),
        (72, 30925),
        (80, 413),
        (81, 1112),
        (99, 1652),
        (252, 990),
        (254, 138),
    ];
    let labels = v["labels"].as_object().unwrap();
    assert_eq!(labels.len(), expected.len());
    for (id, n) in expected {
        assert_eq!(labels[&id.to_string()], n, "label {id}");
    }
    // README: 12 distinct instance ids (0 among them)
    assert_eq!(v["instances"], 11);
    // README: inclination -24.837° to +4.424°
    assert_eq!(v["inclination"]["min_deg"], -24.837);
    assert_eq!(v["inclination"]["max_deg"], 4.424);
    assert_eq!(v["beams"]["count"], 64);
}

#[test]
fn mcap_copy_equals_the_bin_bit_for_bit() {
    let mcap = shared_or_skip!("mcap/kitti-000000-ros2.mcap");
    let bin = shared_or_skip!("semantickitti/sequences/00/velodyne/000000.bin");
    let v = common::json(&["info", s(&mcap), "--json"]);
    assert_eq!(v["kind"], "mcap");
    assert_eq!(v["scans"], 1);
    assert_eq!(v["points"]["total"], 123389);
    let ds = Dataset::open(&mcap, &OpenOptions::default()).unwrap();
    assert_eq!(ds.scans[0].id, "/kitti/velodyne_points/0");
    let from_mcap = ds.load(&ds.scans[0], Default::default()).unwrap().scan;
    let from_bin = kitti::read_bin(&bin).unwrap();
    assert_eq!(kitti::encode_bin(&from_mcap), std::fs::read(&bin).unwrap());
    for (a, b) in [
        (&from_mcap.x, &from_bin.x),
        (&from_mcap.y, &from_bin.y),
        (&from_mcap.z, &from_bin.z),
        (&from_mcap.intensity, &from_bin.intensity),
    ] {
        assert!(a
            .iter()
            .zip(b.iter())
            .all(|(p, q)| p.to_bits() == q.to_bits()));
    }
}

#[test]
fn nuscenes_keyframe_has_34688_points_and_rings_0_to_31() {
    let dir = shared_or_skip!("nuscenes/samples/LIDAR_TOP");
    let file = first_file(&dir);
    let scan = nuscenes::read_pcd_bin(&file).unwrap();
    assert_eq!(scan.len(), 34688);
    let ring = scan.ring.as_ref().unwrap();
    assert_eq!(*ring.iter().min().unwrap(), 0);
    assert_eq!(*ring.iter().max().unwrap(), 31);
    let v = common::json(&["info", s(&file), "--json"]);
    assert_eq!(v["kind"], "nuscenes");
    assert_eq!(v["points"]["total"], 34688);
    assert_eq!(v["beams"]["count"], 32);
    assert_eq!(v["beams"]["source"], "ring");
    // README: inclination -58.69° to +10.871°
    assert_eq!(v["inclination"]["max_deg"], 10.871);
}

#[test]
fn nuscenes_mini_lidarseg_labels_match_the_readme() {
    let seg = shared_or_skip!(
        "nuscenes-mini/lidarseg/v1.0-trainval/5f6c1e0a0c3b444b97e78d2aa3fa34d2_lidarseg.bin"
    );
    let dir = shared_or_skip!("nuscenes-mini/samples/LIDAR_TOP");
    let file = first_file(&dir);
    let scan = nuscenes::read_pcd_bin(&file).unwrap();
    assert_eq!(scan.len(), 40);
    let labels = nuscenes::read_lidarseg(&seg, scan.len()).unwrap();
    let mut counts = std::collections::BTreeMap::new();
    for l in labels {
        *counts.entry(l).or_insert(0) += 1;
    }
    assert_eq!(
        counts.into_iter().collect::<Vec<_>>(),
        vec![(17, 2), (24, 15), (27, 1), (28, 12), (30, 1), (31, 9)]
    );
    assert!(nuscenes::read_lidarseg(&seg, 41).is_err());
}

#[test]
fn semantickitti_mini_scan() {
    let root = shared_or_skip!("semantickitti-mini");
    let v = common::json(&["info", s(&root), "--json", "--dataset", "semantickitti"]);
    assert_eq!(v["points"]["total"], 50);
    let labels = v["labels"].as_object().unwrap();
    let got: Vec<(String, u64)> = labels
        .iter()
        .map(|(k, v)| (k.clone(), v.as_u64().unwrap()))
        .collect();
    let want: Vec<(String, u64)> = [(0, 2), (50, 25), (52, 1), (70, 17), (71, 3), (80, 2)]
        .iter()
        .map(|(k, v)| (k.to_string(), *v))
        .collect();
    assert_eq!(got, want);
    assert_eq!(v["inclination"]["min_deg"], 1.029);
    assert_eq!(v["inclination"]["max_deg"], 3.216);
}

#[test]
fn builtin_semantickitti_map_equals_semantic_kitti_yaml() {
    let yaml = shared_or_skip!("config/semantic-kitti.yaml");
    let from_yaml = lasermix::input::labels::LabelMap::from_yaml(&yaml).unwrap();
    let builtin = lasermix::input::labels::LabelMap::semantickitti();
    assert_eq!(from_yaml.learning_map, builtin.learning_map);
    assert_eq!(from_yaml.learning_map_inv, builtin.learning_map_inv);
    assert_eq!(from_yaml.raw_names, builtin.raw_names);
    assert_eq!(from_yaml.raw_colors, builtin.raw_colors);
    assert_eq!(from_yaml.class_names, builtin.class_names);
    // and a dataset opened with --label-config uses it
    let root = shared_or_skip!("semantickitti");
    let opts = OpenOptions {
        label_config: Some(yaml),
        kind: Some(Kind::SemanticKitti),
        ..Default::default()
    };
    let ds = Dataset::open(&root, &opts).unwrap();
    assert_eq!(ds.label_map.num_classes(), 19);
}

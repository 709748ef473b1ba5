//! A mix output keeps its source's defaults. `mix` writes every output in the SemanticKITTI
//! layout, and each line of its `mix.jsonl` records the source: the dataset the scans were
//! recorded in and the one whose ids the labels are in. Readers of the output then take the
//! source's defaults, not those of the layout (trial of 2026-12-24: a nuScenes mix was scored
//! under semantic-kitti-api's rules, voxelised over SemanticKITTI's heights and PolarMix-ed with
//! SemanticKITTI's instance classes).
//!
//! The references for the defaults:
//! - nuScenes' scoring: nuscenes-devkit `eval/lidarseg/utils.py`, `ConfusionMatrix`. A class
//!   absent from both the ground truth and the predictions has a NaN IoU, and the mIoU is the
//!   nanmean. semantic-kitti-api's `iouEval` counts such a class as 0 instead.
//! - nuScenes' voxel heights: Cylinder3D `config/nuScenes.yaml`, z from −5 to 3 m. Its
//!   `semantickitti.yaml` has −4 to 2 m.
//! - nuScenes' PolarMix instance classes: mmdet3d's nuScenes PolarMix, classes bicycle, bus, car,
//!   construction vehicle, motorcycle, pedestrian, trailer and truck (2, 3, 4, 5, 6, 7, 9 and 10
//!   in lasermix's 1-based indexing).

mod common;
use common::{run, s};
use lasermix::core::kind::Kind;
use lasermix::input::dataset::{Dataset, OpenOptions};
use std::path::Path;

/// `mix` of `root`'s first two scans with n = 2 into `out`, with `extra` options.
fn mix_first_two(root: &Path, out: &Path, extra: &[&str]) {
    let ds = Dataset::open(root, &OpenOptions::default()).unwrap();
    let pairs = out.with_extension("pairs.txt");
    std::fs::write(&pairs, format!("{} {} 2\n", ds.scans[0].id, ds.scans[1].id)).unwrap();
    let args = [
        "mix",
        s(root),
        "--pairs",
        s(&pairs),
        "--out",
        s(out),
        "--quiet",
    ];
    let (code, _, err) = run(&[&args[..], extra].concat());
    assert_eq!(code, 0, "{err}");
}

/// `eval --predictions` of the output's own labels, as JSON.
fn eval_own_labels(out: &Path) -> serde_json::Value {
    let pred = out.with_extension("pred");
    let dir = pred.join("sequences/00");
    std::fs::create_dir_all(&dir).unwrap();
    common::copy_tree(&out.join("sequences/00/labels"), &dir.join("predictions"));
    let args = ["eval", s(out), "--predictions", s(&pred), "--subset", "all"];
    common::json(&[&args[..], &["--json"]].concat())
}

fn info_source(out: &Path) -> serde_json::Value {
    common::json(&["info", s(out), "--json"])["mixed_from"].clone()
}

#[test]
fn a_nuscenes_mix_is_scored_voxelised_and_mixed_as_nuscenes() {
    let nus = common::synth(Kind::NuScenes, 1, 2, None, 5);
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("mix");
    mix_first_two(nus.path(), &out, &[]);
    assert_eq!(
        info_source(&out),
        serde_json::json!({"scans": "nuscenes", "labels": "nuscenes"})
    );

    // scored as the devkit scores: perfect predictions give mIoU 1 over the classes present, and
    // null (NaN) for the absent ones; semantic-kitti-api's rules would give present / 16
    let v = eval_own_labels(&out);
    assert_eq!(v["protocol"], "nuscenes", "{v}");
    let iou = v["iou"].as_array().unwrap();
    assert_eq!(iou.len(), 16);
    let present = iou.iter().filter(|x| !x.is_null()).count();
    assert!((1..16).contains(&present), "{iou:?}");
    assert_eq!(v["miou"].as_f64(), Some(1.0), "{v}");
    // under the devkit's class names (its lidarseg challenge classes), not the fine categories
    // that semantic-kitti.yaml's convention names a class after (`vehicle.bus.bendy`)
    let nus_names = lasermix::input::labels::LabelMap::nuscenes().class_names;
    assert_eq!(v["classes"], serde_json::json!(nus_names[1..]), "{v}");

    // voxelised over nuScenes' heights
    let cache = d.path().join("cache");
    let (code, _, err) = run(&["convert", s(&out), "--out", s(&cache), "--quiet"]);
    assert_eq!(code, 0, "{err}");
    let m: serde_json::Value =
        serde_json::from_slice(&std::fs::read(cache.join("manifest.json")).unwrap()).unwrap();
    let voxel = &m["params"]["voxel"];
    assert_eq!(
        (voxel["min"][2].as_f64(), voxel["max"][2].as_f64()),
        (Some(-5.0), Some(3.0)),
        "{voxel}"
    );
    // stats of the mix itself names the data for its scans, not for the layout
    let own = d.path().join("stats-of-mix");
    let (code, _, err) = run(&["stats", s(&out), "--out", s(&own), "--quiet"]);
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value =
        serde_json::from_slice(&std::fs::read(own.join("stats.json")).unwrap()).unwrap();
    assert_eq!(v["dataset"], "nuscenes", "{}", v["dataset"]);
    // the cache (SemanticKITTI's layout) keeps nuScenes' names, and stats colours them as
    // nuScenes' classes (not the grey of a name SemanticKITTI's map lacks)
    let st = d.path().join("stats");
    let (code, _, err) = run(&["stats", s(&cache), "--out", s(&st), "--quiet"]);
    assert_eq!(code, 0, "{err}");
    let stats: serde_json::Value =
        serde_json::from_slice(&std::fs::read(st.join("stats.json")).unwrap()).unwrap();
    // and names the data as stats of the mix does: the cache records what it was mixed from
    assert_eq!(stats["dataset"], "nuscenes", "{}", stats["dataset"]);
    let m: serde_json::Value =
        serde_json::from_slice(&std::fs::read(cache.join("manifest.json")).unwrap()).unwrap();
    assert_eq!(
        m["params"]["mixed_from"],
        serde_json::json!({"scans": "nuscenes", "labels": "nuscenes"}),
        "{}",
        m["params"]
    );
    let (code, text, err) = run(&["info", s(&cache)]);
    assert_eq!(code, 0, "{err}");
    assert!(
        text.contains(
            "mixed from nuscenes scans with nuscenes labels (as its manifest records them)"
        ),
        "{text}"
    );
    let nus = lasermix::input::labels::LabelMap::nuscenes();
    for c in stats["classes"].as_array().unwrap() {
        let i = c["index"].as_u64().unwrap() as u8;
        assert_eq!(c["name"], nus.class_names[i as usize].as_str(), "{c}");
        assert_eq!(c["color"], serde_json::json!(nus.class_color(i)), "{c}");
    }

    // a mix of the mix: PolarMix pastes nuScenes' instance classes, and the labels may still be
    // written in SemanticKITTI's ids (refused before: the output read as a SemanticKITTI dataset)
    let again = d.path().join("again");
    mix_first_two(&out, &again, &["--strategy", "polarmix"]);
    let line: serde_json::Value = serde_json::from_str(
        std::fs::read_to_string(again.join("mix.jsonl"))
            .unwrap()
            .lines()
            .next()
            .unwrap(),
    )
    .unwrap();
    assert_eq!(
        line["polarmix"]["instance_classes"],
        serde_json::json!([2, 3, 4, 5, 6, 7, 9, 10])
    );
    assert_eq!(line["source"]["scans"], "nuscenes");
    let kitti = d.path().join("kitti-ids");
    mix_first_two(&out, &kitti, &["--label-space", "semantickitti"]);
    assert_eq!(
        info_source(&kitti),
        serde_json::json!({"scans": "nuscenes", "labels": "semantickitti"})
    );
}

#[test]
fn a_mix_in_semantickittis_ids_is_scored_as_semantickitti() {
    let nus = common::synth(Kind::NuScenes, 1, 2, None, 5);
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("mix");
    mix_first_two(nus.path(), &out, &["--label-space", "semantickitti"]);
    assert_eq!(
        info_source(&out),
        serde_json::json!({"scans": "nuscenes", "labels": "semantickitti"})
    );
    // semantic-kitti-api's rules: 19 classes, an absent one counting 0, so the mIoU is below 1
    let v = eval_own_labels(&out);
    assert_eq!(v["protocol"], "semantickitti", "{v}");
    assert_eq!(v["iou"].as_array().unwrap().len(), 19);
    assert!(v["miou"].as_f64().unwrap() < 1.0, "{v}");
    // the scans are still nuScenes': its voxel heights
    let cache = d.path().join("cache");
    let (code, _, err) = run(&["convert", s(&out), "--out", s(&cache), "--quiet"]);
    assert_eq!(code, 0, "{err}");
    let m: serde_json::Value =
        serde_json::from_slice(&std::fs::read(cache.join("manifest.json")).unwrap()).unwrap();
    assert_eq!(m["params"]["voxel"]["min"][2].as_f64(), Some(-5.0));
    assert_eq!(m["params"]["mixed_from"]["labels"], "semantickitti");
}

#[test]
fn kitti_and_mcap_mixes_keep_semantickittis_defaults() {
    let kitti = common::synth(Kind::SemanticKitti, 1, 2, None, 5);
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("kitti-mix");
    mix_first_two(kitti.path(), &out, &[]);
    // a KITTI mix is its layout's own: no line, nothing recorded differently
    assert!(info_source(&out).is_null());
    let rec = d.path().join("rec");
    let (code, _, err) = run(&[
        "synth",
        "--dataset",
        "mcap",
        "--sensor",
        "vlp32",
        "--sequences",
        "1",
        "--scans-per-sequence",
        "2",
        "--out",
        s(&rec),
        "--quiet",
    ]);
    assert_eq!(code, 0, "{err}");
    let out = d.path().join("mcap-mix");
    mix_first_two(&rec, &out, &[]);
    assert_eq!(
        info_source(&out),
        serde_json::json!({"scans": "mcap", "labels": "semantickitti"})
    );
    let v = eval_own_labels(&out);
    assert_eq!(v["protocol"], "semantickitti", "{v}");
}

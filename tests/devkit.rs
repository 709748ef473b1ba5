//! The official nuScenes devkit (`nuscenes-devkit`, PyPI; scripts/requirements-nodeps.txt) opens
//! what `lasermix synth --dataset nuscenes` writes and reads the same scans, points and labels as
//! lasermix: `NuScenes(version, dataroot)` loads every table, `nusc.get('lidarseg',
//! sample_data_token)` finds each scan's labels, `LidarPointCloud.from_file` and `load_bin_file`
//! read them, the devkit's fine → challenge class mapping (`LidarsegClassMapper`) is lasermix's,
//! its splits (`create_splits_scenes`) put each scene where lasermix's `info` does, and the devkit's
//! sensor → ego → global transforms put the road and sidewalk points on the map's semantic prior.
//! Skips with a message where the devkit cannot be imported.

mod common;
use common::s;
use lasermix::core::kind::Kind;
use serde_json::Value;
use std::collections::BTreeMap;
use std::path::Path;
use std::process::Command;

/// The devkit's import, after [`common::DEVKIT_STUBS`] (opencv and scikit-learn stand-ins).
fn prelude() -> String {
    format!("{}from nuscenes import NuScenes\n", common::DEVKIT_STUBS)
}

/// Walks every scene's sample chain through the devkit and prints, as JSON, what it read.
const PROBE: &str = r#"
import json
import numpy as np
from nuscenes.eval.lidarseg.utils import LidarsegClassMapper
from nuscenes.utils.data_classes import LidarPointCloud
from nuscenes.utils.data_io import load_bin_file
from nuscenes.utils.splits import create_splits_scenes
from pyquaternion import Quaternion

version, dataroot = sys.argv[1], sys.argv[2]
nusc = NuScenes(version=version, dataroot=dataroot, verbose=False)
mapper = LidarsegClassMapper(nusc)
splits = create_splits_scenes()
out = {"tables": {t: len(getattr(nusc, t)) for t in nusc.table_names},
       "scans": 0, "points": 0, "labels": {}, "coarse": {}, "on_map": {}, "scenes": [],
       "idx2name": {str(k): v for k, v in nusc.lidarseg_idx2name_mapping.items()},
       "fine2coarse": {str(k): int(v) for k, v in mapper.fine_idx_2_coarse_idx_mapping.items()}}
def add(d, k, n):
    d[str(k)] = d.get(str(k), 0) + int(n)
for scene in nusc.scene:
    subset = [s for s in ("train", "val", "test") if scene["name"] in splits[s]]
    out["scenes"].append([scene["name"], subset[0] if subset else "other", scene["nbr_samples"]])
    log = nusc.get("log", scene["log_token"])
    mask = nusc.get("map", log["map_token"])["mask"]
    token = scene["first_sample_token"]
    while token:
        sample = nusc.get("sample", token)
        sd_token = sample["data"]["LIDAR_TOP"]
        sd = nusc.get("sample_data", sd_token)
        seg = nusc.get("lidarseg", sd_token)
        labels = load_bin_file(f"{nusc.dataroot}/{seg['filename']}")
        pc = LidarPointCloud.from_file(nusc.get_sample_data_path(sd_token))
        assert pc.points.shape[1] == len(labels), (sd_token, pc.points.shape, len(labels))
        out["scans"] += 1
        out["points"] += len(labels)
        for k, n in zip(*np.unique(labels, return_counts=True)):
            add(out["labels"], k, n)
        coarse = np.vectorize(mapper.fine_idx_2_coarse_idx_mapping.get)(labels)
        for k, n in zip(*np.unique(coarse, return_counts=True)):
            add(out["coarse"], k, n)
        # into the global frame as the devkit's renderers do: sensor -> ego -> global
        cs = nusc.get("calibrated_sensor", sd["calibrated_sensor_token"])
        pose = nusc.get("ego_pose", sd["ego_pose_token"])
        pc.rotate(Quaternion(cs["rotation"]).rotation_matrix)
        pc.translate(np.array(cs["translation"]))
        pc.rotate(Quaternion(pose["rotation"]).rotation_matrix)
        pc.translate(np.array(pose["translation"]))
        on = mask.is_on_mask(pc.points[0], pc.points[1])
        for k in np.unique(labels):
            a = out["on_map"].setdefault(nusc.lidarseg_idx2name_mapping[int(k)], [0, 0])
            a[0] += int(on[labels == k].sum())
            a[1] += int((labels == k).sum())
        token = sample["next"]
print(json.dumps(out))
"#;

/// True where the devkit imports; otherwise says why the test skips.
fn devkit() -> bool {
    match Command::new(common::python())
        .args(["-c", &prelude()])
        .output()
    {
        Ok(o) if o.status.success() => true,
        Ok(o) => {
            let err = String::from_utf8_lossy(&o.stderr);
            common::skip(
                common::Need::Devkit,
                &format!(
                    "the nuScenes devkit does not import with {} ({}); scripts/test installs it",
                    common::python().display(),
                    err.lines().last().unwrap_or("no message")
                ),
            );
            false
        }
        Err(e) => {
            common::skip(
                common::Need::Python,
                &format!("no python ({e}); the devkit test does not run"),
            );
            false
        }
    }
}

/// What the devkit reads from the dataset at `root`.
fn probe(root: &Path) -> Value {
    let out = Command::new(common::python())
        .args([
            "-c",
            &format!("{}{PROBE}", prelude()),
            "v1.0-trainval",
            s(root),
        ])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "the devkit failed on {}:\n{}",
        root.display(),
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).unwrap()
}

fn counts(v: &Value) -> BTreeMap<String, u64> {
    v.as_object()
        .unwrap()
        .iter()
        .map(|(k, n)| (k.clone(), n.as_u64().unwrap()))
        .collect()
}

#[test]
fn synthetic_nuscenes_opens_in_the_devkit_with_lasermixs_scans_and_labels() {
    if !devkit() {
        return;
    }
    let d = common::synth(Kind::NuScenes, 5, 3, Some(128), 11);
    let dk = probe(d.path());
    let info = common::json(&["info", s(d.path()), "--json"]);

    // every table the devkit loads, with our records
    let tables = counts(&dk["tables"]);
    for (t, n) in [
        ("category", 32),
        ("attribute", 0),
        ("visibility", 0),
        ("instance", 0),
        ("sample_annotation", 0),
        ("sensor", 1),
        ("calibrated_sensor", 1),
        ("log", 5),
        ("scene", 5),
        ("map", 1),
        ("sample", 15),
        ("sample_data", 15),
        ("ego_pose", 15),
        ("lidarseg", 15),
    ] {
        assert_eq!(tables.get(t), Some(&n), "{t}: {tables:?}");
    }

    // the same scans, points and labels as lasermix reads
    assert_eq!(dk["scans"], info["scans"]);
    assert_eq!(dk["points"], info["points"]["total"]);
    assert_eq!(counts(&dk["labels"]), counts(&info["labels"]));
    for (id, name) in info["label_names"].as_object().unwrap() {
        assert_eq!(&dk["idx2name"][id], name, "category.json index {id}");
    }

    // the devkit's fine → challenge class mapping is lasermix's, for every fine id
    let map = lasermix::input::labels::LabelMap::nuscenes();
    let fine2coarse = counts(&dk["fine2coarse"]);
    assert_eq!(
        fine2coarse.len(),
        lasermix::input::labels::NUSCENES_FINE.len()
    );
    let mut coarse: BTreeMap<String, u64> = BTreeMap::new();
    for (id, &c) in &fine2coarse {
        let raw: u32 = id.parse().unwrap();
        assert_eq!(map.class_of(raw).map(u64::from), Some(c), "fine id {raw}");
        if let Some(n) = info["labels"][id].as_u64() {
            *coarse.entry(c.to_string()).or_default() += n;
        }
    }
    assert_eq!(counts(&dk["coarse"]), coarse);

    // the devkit's splits see the scenes where lasermix does
    let mut subsets: BTreeMap<String, u64> = BTreeMap::new();
    for sc in dk["scenes"].as_array().unwrap() {
        *subsets.entry(sc[1].as_str().unwrap().into()).or_default() += sc[2].as_u64().unwrap();
    }
    assert_eq!(subsets, counts(&info["subsets"]));
    assert_eq!(
        subsets.get("val"),
        Some(&3),
        "scene-0003 is a devkit val scene"
    );

    // sensor → ego → global through the devkit puts the ground on the map's semantic prior
    // (driveable surface and sidewalks) and the terrain off it
    let on = |name: &str| {
        let a = &dk["on_map"][name];
        a[0].as_f64().unwrap() / a[1].as_f64().unwrap()
    };
    assert!(on("flat.driveable_surface") > 0.97, "{}", dk["on_map"]);
    assert!(on("flat.sidewalk") > 0.9, "{}", dk["on_map"]);
    assert!(on("flat.terrain") < 0.1, "{}", dk["on_map"]);
}

#[test]
fn more_scenes_than_the_devkits_850_keep_unique_names_outside_its_splits() {
    if !devkit() {
        return;
    }
    let d = common::synth(Kind::NuScenes, 900, 1, Some(8), 3);
    let dk = probe(d.path());
    let scenes = dk["scenes"].as_array().unwrap();
    let names: std::collections::BTreeSet<&str> =
        scenes.iter().map(|sc| sc[0].as_str().unwrap()).collect();
    assert_eq!(
        (scenes.len(), names.len()),
        (900, 900),
        "scene names repeat"
    );
    let mut subsets: BTreeMap<String, u64> = BTreeMap::new();
    for sc in scenes {
        let (name, split) = (sc[0].as_str().unwrap(), sc[1].as_str().unwrap());
        assert_eq!(
            lasermix::input::subsets::nuscenes_subset(name, false).name(),
            split,
            "{name}"
        );
        *subsets.entry(split.into()).or_default() += 1;
    }
    // the devkit has 700 train and 150 val scenes; the 50 more are in none of its splits
    let want: BTreeMap<String, u64> = [("train", 700), ("val", 150), ("other", 50)]
        .map(|(k, n)| (k.to_string(), n))
        .into();
    assert_eq!(subsets, want);
    let info = common::json(&["info", s(d.path()), "--json"]);
    assert_eq!(counts(&info["subsets"]), want);
}

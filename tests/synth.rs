//! The synthetic generator: layouts that `info` reads back with matching counts, realistic density,
//! the paper's spatial prior, and determinism for a seed.

mod common;
use common::{run, s};
use lasermix::core::kind::Kind;
use lasermix::core::scan::semantic;
use lasermix::geometry::angles::inclination;
use lasermix::input::dataset::{Dataset, OpenOptions};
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
        "map",
        "attribute",
        "visibility",
        "instance",
        "sample_annotation",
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
    let table = |t: &str| -> serde_json::Value {
        serde_json::from_slice(
            &std::fs::read(d.path().join(format!("v1.0-trainval/{t}.json"))).unwrap(),
        )
        .unwrap()
    };
    // nuScenes-lidarseg: a record's token is its sample_data token (nusc.get('lidarseg', sd_token))
    for l in table("lidarseg").as_array().unwrap() {
        assert_eq!(l["token"], l["sample_data_token"]);
    }
    let maps = table("map");
    assert_eq!(maps[0]["log_tokens"].as_array().unwrap().len(), 5);
    assert!(d
        .path()
        .join(maps[0]["filename"].as_str().unwrap())
        .is_file());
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
    // scripts/make-fixtures: sequences × scans, 128 columns, seed
    for (name, kind, sequences, scans, seed) in [
        ("semantickitti-tiny", Kind::SemanticKitti, 2, 3, 7),
        ("scribblekitti-tiny", Kind::ScribbleKitti, 1, 2, 8),
        ("nuscenes-tiny", Kind::NuScenes, 5, 2, 9),
    ] {
        let d = common::synth(kind, sequences, scans, Some(128), seed);
        assert!(
            common::tree_bytes(d.path()) == common::tree_bytes(&common::fixture(name)),
            "fixtures/{name} is not what scripts/make-fixtures makes: rerun it"
        );
    }
}

/// Scene names stay unique past the devkit's 850 trainval scenes (they were reused from the 851st
/// on), and keep the devkit's splits: 700 train, 150 val, and the rest in none (`other`).
#[test]
fn nuscenes_scene_names_stay_unique_past_the_devkits_850() {
    let d = tempfile::tempdir().unwrap();
    let (code, _, err) = common::run(&[
        "synth",
        "--quiet",
        "--out",
        s(d.path()),
        "--dataset",
        "nuscenes",
        "--columns",
        "8",
        "--scans-per-sequence",
        "1",
        "--sequences",
        "900",
    ]);
    assert_eq!(code, 0, "{err}");
    let v = common::json(&["info", s(d.path()), "--json"]);
    let scenes = v["sequences"].as_object().unwrap();
    assert_eq!(scenes.len(), 900, "scene names repeat");
    assert!(scenes.values().all(|n| n == 1));
    assert_eq!(v["subsets"]["train"], 700);
    assert_eq!(v["subsets"]["val"], 150);
    assert_eq!(v["subsets"]["other"], 50);
    let names = lasermix::synth::write::nuscenes_scene_names(2000);
    let unique: std::collections::BTreeSet<&String> = names.iter().collect();
    assert_eq!(unique.len(), 2000);
    assert_eq!(
        names[850], "scene-1111",
        "the first number above the devkit's scenes"
    );
}

/// `synth --help` offers exactly the layouts synth can write, and `--dataset` refuses the others.
#[test]
fn synth_help_offers_only_the_datasets_synth_writes() {
    // the values clap offers (in --help, and listed by a refusal of a value it does not know)
    let (code, _, out) = common::run(&["synth", "--out", "unused", "--dataset", "bogus"]);
    assert_eq!(code, 2, "{out}");
    let offered: Vec<&str> = out
        .split("[possible values: ")
        .nth(1)
        .and_then(|t| t.split(']').next())
        .expect("--dataset lists its values")
        .split(',')
        .map(str::trim)
        .collect();
    let t = tempfile::tempdir().unwrap();
    let writable: Vec<&str> = [
        Kind::SemanticKitti,
        Kind::ScribbleKitti,
        Kind::NuScenes,
        Kind::Mcap,
    ]
    .into_iter()
    .filter(|&kind| {
        let out = t.path().join(kind.name());
        let (code, _, _) = common::run(&[
            "synth",
            "--out",
            s(&out),
            "--dataset",
            kind.name(),
            "--sequences",
            "1",
            "--scans-per-sequence",
            "1",
            "--columns",
            "8",
            "--quiet",
        ]);
        // written: exit 0 and a dataset `info` reads back
        code == 0 && common::run(&["info", s(&out), "--quiet"]).0 == 0
    })
    .map(Kind::name)
    .collect();
    assert_eq!(offered, writable);
    for kind in [
        Kind::SemanticKitti,
        Kind::ScribbleKitti,
        Kind::NuScenes,
        Kind::Mcap,
    ] {
        if !writable.contains(&kind.name()) {
            let (code, _, err) =
                common::run(&["synth", "--out", s(t.path()), "--dataset", kind.name()]);
            assert_eq!(code, 2, "{err}");
            assert!(err.contains("invalid value"), "{err}");
        }
    }
}

/// `synth --overwrite` replaces a previous nuScenes output (its LIDAR_TOP files carry a `+` in
/// their names, as nuScenes' do, and were taken for foreign files).
#[test]
fn synth_overwrite_replaces_a_nuscenes_output() {
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("nus");
    for (sequences, extra) in [("2", None), ("1", Some("--overwrite"))] {
        let mut args = vec![
            "synth",
            "--quiet",
            "--out",
            s(&out),
            "--dataset",
            "nuscenes",
            "--columns",
            "8",
            "--scans-per-sequence",
            "2",
            "--sequences",
            sequences,
        ];
        args.extend(extra);
        let (code, _, err) = common::run(&args);
        assert_eq!(code, 0, "{args:?}: {err}");
    }
    let v = common::json(&["info", s(&out), "--json"]);
    assert_eq!(v["scans"], 2, "only the second run's scans");
    assert_eq!(
        std::fs::read_dir(out.join("samples/LIDAR_TOP"))
            .unwrap()
            .count(),
        2
    );
}

/// A recording named after a sensor file whose name needs encoding (`synth-%2E.%2F…-00.mcap`) is
/// synth's own output: a later `synth --overwrite` replaces it (before, it was refused as "not an
/// output of lasermix synth").
#[test]
fn synth_overwrites_its_recordings_of_encoded_sensor_names() {
    let d = tempfile::tempdir().unwrap();
    let def = d.path().join("odd.yaml");
    std::fs::write(
        &def,
        "name: \"../../etc/x\"\nbeams: 16\nfov_deg: [15, -15]\nwidth: 256\nring: bottom-first\n",
    )
    .unwrap();
    let out = d.path().join("out");
    let base = [
        "synth",
        "--dataset",
        "mcap",
        "--out",
        s(&out),
        "--sequences",
        "1",
    ];
    let (code, _, err) = run(&[
        &base[..],
        &["--scans-per-sequence", "1", "--sensor", s(&def)],
    ]
    .concat());
    assert_eq!(code, 0, "{err}");
    assert!(out.join("synth-%2E.%2F..%2Fetc%2Fx-00.mcap").is_file());
    let (code, _, err) = run(&[
        &base[..],
        &[
            "--scans-per-sequence",
            "1",
            "--sensor",
            "vlp16",
            "--overwrite",
        ],
    ]
    .concat());
    assert_eq!(code, 0, "{err}");
    let names: Vec<String> = std::fs::read_dir(&out)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| !n.starts_with('.'))
        .collect();
    assert_eq!(names, ["synth-vlp16-00.mcap"]);
}

//! `lasermix split`: exact counts, nesting, disjointness and coverage, contiguous sequential blocks,
//! the formats the training code reads, and the original LaserMix lists.

mod common;
use common::{json, run, s};
use std::collections::{BTreeMap, HashSet};
use std::path::Path;

/// SemanticKITTI's frame counts for sequences 00–10 (semantic-kitti-api / mmdet3d `total_num`).
const FRAMES: [usize; 11] = [
    4541, 1101, 4661, 801, 271, 2761, 1101, 1101, 4071, 1591, 1201,
];

/// A SemanticKITTI-layout tree of empty scan files: 19130 training scans plus 4071 in sequence 08.
fn kitti_layout() -> tempfile::TempDir {
    let d = tempfile::tempdir().unwrap();
    for (seq, &n) in FRAMES.iter().enumerate() {
        let dir = d.path().join(format!("sequences/{seq:02}/velodyne"));
        std::fs::create_dir_all(&dir).unwrap();
        for f in 0..n {
            std::fs::File::create(dir.join(format!("{f:06}.bin"))).unwrap();
        }
    }
    d
}

fn lines(path: &Path) -> Vec<String> {
    std::fs::read_to_string(path)
        .unwrap()
        .lines()
        .map(str::to_string)
        .collect()
}

#[test]
fn uniform_splits_have_the_lasermix_counts_and_nest() {
    let root = kitti_layout();
    let d = tempfile::tempdir().unwrap();
    let (a, b, c) = (d.path().join("a"), d.path().join("b"), d.path().join("c"));
    let v = json(&["split", "uniform", s(root.path()), "--out", s(&a), "--json"]);
    assert_eq!(v["scans_in_subset"], 19130);
    let mut previous: HashSet<String> = HashSet::new();
    for (p, want) in [("1", 191), ("10", 1913), ("20", 3826), ("50", 9565)] {
        let lab = lines(&a.join(format!("semantickitti_{p}pct.txt")));
        let unl = lines(&a.join(format!("semantickitti_{p}pct_unlabeled.txt")));
        assert_eq!(lab.len(), want, "{p}%");
        assert_eq!(unl.len(), 19130 - want);
        let (ls, us): (HashSet<String>, HashSet<String>) =
            (lab.iter().cloned().collect(), unl.iter().cloned().collect());
        assert_eq!(ls.len(), lab.len(), "no duplicates");
        assert!(ls.is_disjoint(&us));
        assert_eq!(ls.union(&us).count(), 19130);
        assert!(
            ls.union(&us).all(|id| !id.starts_with("08/")),
            "val sequence 08 stays out"
        );
        assert!(previous.is_subset(&ls), "{p}% contains the smaller ratio");
        previous = ls;
    }
    json(&["split", "uniform", s(root.path()), "--out", s(&b), "--json"]);
    json(&[
        "split",
        "uniform",
        s(root.path()),
        "--out",
        s(&c),
        "--seed",
        "7",
        "--json",
    ]);
    assert_eq!(
        common::tree_bytes(&a),
        common::tree_bytes(&b),
        "same seed, same bytes"
    );
    assert_ne!(
        lines(&a.join("semantickitti_10pct.txt")),
        lines(&c.join("semantickitti_10pct.txt"))
    );
    // split check passes, and fails once a list is tampered with
    let (code, out, _) = run(&["split", "check", s(root.path()), s(&a)]);
    assert_eq!(code, 0, "{out}");
    assert!(out.contains("all checks passed"));
    let f = a.join("semantickitti_20pct.txt");
    let mut l = lines(&f);
    let moved = l.pop().unwrap();
    std::fs::write(&f, l.join("\n") + "\n").unwrap();
    let (code, out, _) = run(&["split", "check", s(root.path()), s(&a), "--json"]);
    assert_eq!(code, 1);
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(v["ok"], false);
    let r20 = &v["ratios"][2];
    let text = r20["problems"].to_string();
    assert!(
        text.contains("3825 labeled scans, floor(N·p/100) = 3826"),
        "{text}"
    );
    assert!(text.contains("in neither list"), "{text}");
    assert!(
        v["ratios"][3]["problems"].to_string().is_empty()
            || !v["ratios"][3]["problems"].to_string().contains(&moved)
    );
    assert!(v["problems"].to_string().contains("sha256 differs"));
}

fn runs_per_sequence(ids: &[String]) -> BTreeMap<String, usize> {
    let mut frames: BTreeMap<String, Vec<usize>> = BTreeMap::new();
    for id in ids {
        let (seq, f) = id.split_once('/').unwrap();
        frames
            .entry(seq.to_string())
            .or_default()
            .push(f.parse().unwrap());
    }
    frames
        .into_iter()
        .map(|(k, mut v)| {
            v.sort_unstable();
            (k, 1 + v.windows(2).filter(|w| w[1] != w[0] + 1).count())
        })
        .collect()
}

#[test]
fn sequential_splits_are_contiguous_nested_and_exact() {
    let root = kitti_layout();
    let d = tempfile::tempdir().unwrap();
    for blocks in [1usize, 3] {
        let out = d.path().join(format!("b{blocks}"));
        let (code, _, err) = run(&[
            "split",
            "sequential",
            s(root.path()),
            "--out",
            s(&out),
            "--blocks",
            &blocks.to_string(),
        ]);
        assert_eq!(code, 0, "{err}");
        let mut previous: HashSet<String> = HashSet::new();
        for (p, want) in [("1", 191), ("10", 1913), ("20", 3826), ("50", 9565)] {
            let lab = lines(&out.join(format!("semantickitti_{p}pct.txt")));
            assert_eq!(lab.len(), want, "{p}% with {blocks} blocks");
            let runs = runs_per_sequence(&lab);
            assert_eq!(
                runs.len(),
                10,
                "every training sequence gets labels at {p}%"
            );
            assert!(runs.values().all(|&r| r <= blocks), "{p}%: {runs:?}");
            let ls: HashSet<String> = lab.into_iter().collect();
            assert!(previous.is_subset(&ls), "nested at {p}%");
            previous = ls;
        }
        // per-sequence counts are proportional to the sequence length, within one scan
        let v: serde_json::Value =
            serde_json::from_slice(&std::fs::read(out.join("split.json")).unwrap()).unwrap();
        for (p, total) in [("1", 191.0), ("10", 1913.0), ("20", 3826.0), ("50", 9565.0)] {
            let per = &v["counts"][p]["labeled_per_sequence"];
            for (seq, &n) in FRAMES.iter().enumerate().filter(|(s, _)| *s != 8) {
                let got = per[format!("{seq:02}")].as_u64().unwrap() as f64;
                let ideal = total * n as f64 / 19130.0;
                assert!(
                    (got - ideal).abs() <= 1.0,
                    "{p}% sequence {seq:02}: {got} vs {ideal:.2}"
                );
            }
        }
        let (code, out_text, _) = run(&["split", "check", s(root.path()), s(&out)]);
        assert_eq!(code, 0, "{out_text}");
    }
}

#[test]
fn lasermix_format_round_trips_through_import() {
    let root = kitti_layout();
    let d = tempfile::tempdir().unwrap();
    let (ids, lm, back) = (
        d.path().join("ids"),
        d.path().join("lm"),
        d.path().join("back"),
    );
    run(&["split", "uniform", s(root.path()), "--out", s(&ids)]);
    run(&[
        "split",
        "uniform",
        s(root.path()),
        "--out",
        s(&lm),
        "--format",
        "lasermix",
    ]);
    let first = lines(&lm.join("semantickitti_1pct.txt"));
    assert!(
        first[0].starts_with("/data_odometry_velodyne/dataset/sequences/train/")
            && first[0].ends_with(".bin"),
        "{}",
        first[0]
    );
    let files: Vec<String> = ["1", "10", "20", "50"]
        .iter()
        .map(|p| s(&lm.join(format!("semantickitti_{p}pct.txt"))).to_string())
        .collect();
    let mut args = vec!["split", "import", s(root.path())];
    args.extend(files.iter().map(String::as_str));
    args.extend(["--out", s(&back)]);
    let (code, _, err) = run(&args);
    assert_eq!(code, 0, "{err}");
    for p in ["1", "10", "20", "50"] {
        let name = format!("semantickitti_{p}pct.txt");
        assert_eq!(lines(&back.join(&name)), lines(&ids.join(&name)), "{name}");
    }
}

#[test]
fn the_original_lasermix_lists_import() {
    let list = shared_or_skip!("splits/semantickitti/semantickitti_10pct.txt");
    let root = kitti_layout();
    let out = tempfile::tempdir().unwrap();
    let v = json(&[
        "split",
        "import",
        s(root.path()),
        s(&list),
        "--out",
        s(out.path()),
        "--json",
    ]);
    assert_eq!(v[0]["scans"], 1913);
    assert_eq!(v[0]["missing"].as_array().unwrap().len(), 0);
    let ids = lines(&out.path().join("semantickitti_10pct.txt"));
    assert_eq!(ids.len(), 1913);
    let seqs: std::collections::BTreeSet<&str> = ids.iter().map(|i| &i[..2]).collect();
    assert_eq!(
        seqs.into_iter().collect::<Vec<_>>(),
        vec!["00", "01", "02", "03", "04", "05", "06", "07", "09", "10"]
    );
    // README: the published lists are only partly nested (50% misses 44 of the 10% scans)
    let all = tempfile::tempdir().unwrap();
    for p in ["10", "50"] {
        let f = shared_or_skip!(&format!("splits/semantickitti/semantickitti_{p}pct.txt"));
        std::fs::copy(&f, all.path().join(format!("semantickitti_{p}pct.txt"))).unwrap();
    }
    let (code, out, _) = run(&["split", "check", s(root.path()), s(all.path()), "--json"]);
    assert_eq!(code, 1);
    assert!(
        out.contains("not nested: 44 labeled scans of 10% are not labeled at 50%"),
        "{out}"
    );
}

#[test]
fn nuscenes_token_lists_parse_and_resolve() {
    for (p, want) in [("1", 281), ("10", 2813), ("20", 5626), ("50", 14065)] {
        let Some(list) = common::shared(&format!("splits/nuscenes/nuscenes_{p}pct.txt")) else {
            return;
        };
        let entries = lasermix::input::lists::read(&list).unwrap();
        assert_eq!(entries.len(), want);
        assert!(entries
            .iter()
            .all(|e| matches!(e, lasermix::input::lists::Entry::Token(t) if t.len() == 32)));
    }
    // against a synthetic nuScenes dataroot, sample tokens resolve to their LIDAR_TOP scans
    let root = common::fixture("nuscenes-tiny");
    let d = tempfile::tempdir().unwrap();
    let lm = d.path().join("lm");
    let v = json(&[
        "split",
        "uniform",
        s(&root),
        "--out",
        s(&lm),
        "--format",
        "lasermix",
        "--ratios",
        "50",
        "--json",
    ]);
    assert_eq!(
        v["scans_in_subset"], 8,
        "nuscenes-tiny: 4 train scenes × 2 key frames"
    );
    let tokens = lines(&lm.join("nuscenes_50pct.txt"));
    assert_eq!(tokens.len(), 4);
    let ds = lasermix::input::dataset::Dataset::open(&root, &Default::default()).unwrap();
    assert!(tokens.iter().all(|t| ds
        .scans
        .iter()
        .any(|r| r.sample_token.as_deref() == Some(t))));
    let back = d.path().join("back");
    let v = json(&[
        "split",
        "import",
        s(&root),
        s(&lm.join("nuscenes_50pct.txt")),
        "--out",
        s(&back),
        "--json",
    ]);
    assert_eq!(v[0]["scans"], 4);
    let ids = lines(&back.join("nuscenes_50pct.txt"));
    assert!(
        ids.iter().all(|id| ds.scans.iter().any(|r| r.id == *id)),
        "ids are sample_data tokens"
    );
    let (code, out, _) = run(&["split", "check", s(&root), s(&lm)]);
    assert_eq!(code, 0, "{out}");
}

#[test]
fn sequential_nuscenes_blocks_stay_inside_scenes() {
    let root = common::synth(lasermix::core::kind::Kind::NuScenes, 5, 10, Some(64), 2);
    let d = tempfile::tempdir().unwrap();
    let v = json(&[
        "split",
        "sequential",
        s(root.path()),
        "--out",
        s(d.path()),
        "--ratios",
        "10,50",
        "--json",
    ]);
    assert_eq!(v["scans_in_subset"], 40);
    let ds = lasermix::input::dataset::Dataset::open(root.path(), &Default::default()).unwrap();
    let by_id = ds.index_by_id();
    let lab = lines(&d.path().join("nuscenes_50pct.txt"));
    assert_eq!(lab.len(), 20);
    let mut frames: BTreeMap<String, Vec<usize>> = BTreeMap::new();
    for id in &lab {
        let r = &ds.scans[by_id[id.as_str()]];
        frames.entry(r.sequence.clone()).or_default().push(r.frame);
    }
    for (scene, mut f) in frames {
        f.sort_unstable();
        assert!(
            f.windows(2).all(|w| w[1] == w[0] + 1),
            "{scene}: {f:?} is one contiguous run"
        );
    }
}

#[test]
fn mmdet3d_pickles_load_in_python() {
    let root = kitti_layout();
    let d = tempfile::tempdir().unwrap();
    let (code, _, err) = run(&[
        "split",
        "uniform",
        s(root.path()),
        "--out",
        s(d.path()),
        "--format",
        "mmdet3d",
    ]);
    assert_eq!(code, 0, "{err}");
    let lab = d.path().join("semantickitti_infos_train.10.pkl");
    let unl = d.path().join("semantickitti_infos_train.10-unlabeled.pkl");
    assert!(lab.is_file() && unl.is_file());
    if std::process::Command::new(common::python())
        .arg("-V")
        .output()
        .is_err()
    {
        common::skip(
            common::Need::Python,
            "python3 is absent; the pickles are not loaded",
        );
        return;
    }
    let script = r#"
import pickle, sys
lab = pickle.load(open(sys.argv[1], 'rb')); unl = pickle.load(open(sys.argv[2], 'rb'))
assert set(lab) == {'metainfo', 'data_list'} and lab['metainfo'] == {'DATASET': 'SemanticKITTI'}, lab.keys()
e = lab['data_list'][0]
assert set(e) == {'lidar_points', 'pts_semantic_mask_path', 'sample_id'}, e
assert e['lidar_points']['num_pts_feats'] == 4
seq, frame = e['lidar_points']['lidar_path'].split('/')[1], e['lidar_points']['lidar_path'].split('/')[3][:6]
assert e['lidar_points']['lidar_path'] == 'sequences/%s/velodyne/%s.bin' % (seq, frame)
assert e['pts_semantic_mask_path'] == 'sequences/%s/labels/%s.label' % (seq, frame)
assert e['sample_id'] == str(int(seq)) + str(int(frame))
a = {x['sample_id'] for x in lab['data_list']}; b = {x['sample_id'] for x in unl['data_list']}
print(len(lab['data_list']), len(unl['data_list']), len(a & b))
"#;
    let out = std::process::Command::new(common::python())
        .args(["-c", script, s(&lab), s(&unl)])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    // sample ids like str(0)+str(11) and str(1)+str(1) collide by mmdet3d's own construction; the
    // lists themselves are disjoint, so the overlap of ids is only those collisions
    let text = String::from_utf8_lossy(&out.stdout);
    let nums: Vec<usize> = text
        .split_whitespace()
        .map(|t| t.parse().unwrap())
        .collect();
    assert_eq!((nums[0], nums[1]), (1913, 19130 - 1913));
}

#[test]
fn mmdet3d_pickles_read_back_through_check_and_import() {
    let kitti = kitti_layout();
    for (root, dataset, ratio) in [
        (kitti.path().to_path_buf(), "semantickitti", "10"),
        (common::fixture("nuscenes-tiny"), "nuscenes", "50"),
    ] {
        let d = tempfile::tempdir().unwrap();
        let (pkl, ids, back) = (
            d.path().join("pkl"),
            d.path().join("ids"),
            d.path().join("back"),
        );
        for (dir, format) in [(&pkl, "mmdet3d"), (&ids, "ids")] {
            let (code, _, err) = run(&[
                "split",
                "uniform",
                s(&root),
                "--out",
                s(dir),
                "--format",
                format,
                "--ratios",
                ratio,
            ]);
            assert_eq!(code, 0, "{err}");
        }
        // split check reads the pickles as it reads lists, with split.json and without it
        let (code, out, err) = run(&["split", "check", s(&root), s(&pkl)]);
        assert_eq!(code, 0, "{dataset}: {out}{err}");
        assert!(out.contains("all checks passed"), "{out}");
        std::fs::remove_file(pkl.join("split.json")).unwrap();
        let v = json(&["split", "check", s(&root), s(&pkl), "--json"]);
        assert_eq!(v["ok"], true, "{dataset}: {v}");
        assert_eq!(v["ratios"].as_array().unwrap().len(), 1, "{v}");
        // a pickle missing its last entries is caught like a short list
        let lab = pkl.join(format!("{dataset}_infos_train.{ratio}.pkl"));
        let unl = pkl.join(format!("{dataset}_infos_train.{ratio}-unlabeled.pkl"));
        std::fs::copy(&unl, d.path().join("unl.pkl")).unwrap();
        std::fs::copy(&lab, &unl).unwrap();
        let (code, out, _) = run(&["split", "check", s(&root), s(&pkl), "--json"]);
        assert_eq!(code, 1, "{out}");
        let v: serde_json::Value = serde_json::from_str(&out).unwrap();
        assert!(
            v["ratios"][0]["problems"]
                .to_string()
                .contains("both labeled and unlabeled"),
            "{v}"
        );
        std::fs::copy(d.path().join("unl.pkl"), &unl).unwrap();
        // split import turns the pickles into the same id lists, named as split names them
        let v = json(&[
            "split",
            "import",
            s(&root),
            s(&lab),
            s(&unl),
            "--out",
            s(&back),
            "--json",
        ]);
        assert_eq!(v[0]["missing"].as_array().unwrap().len(), 0, "{v}");
        let (l, u) = file_names_ids(dataset, ratio);
        assert_eq!(lines(&back.join(&l)), lines(&ids.join(&l)));
        assert_eq!(lines(&back.join(&u)), lines(&ids.join(&u)));
    }
}

fn file_names_ids(dataset: &str, ratio: &str) -> (String, String) {
    (
        format!("{dataset}_{ratio}pct.txt"),
        format!("{dataset}_{ratio}pct_unlabeled.txt"),
    )
}

/// The train scans of [`kitti_layout`] as ids, in dataset order (sequence, then frame).
fn kitti_train_ids() -> Vec<String> {
    FRAMES
        .iter()
        .enumerate()
        .filter(|(seq, _)| *seq != 8)
        .flat_map(|(seq, &n)| (0..n).map(move |f| format!("{seq:02}/{f:06}")))
        .collect()
}

/// LaserMix's published lists name only the labeled scans (README of the data); `split import
/// --complement` writes beside each the unlabeled list — every train scan of ROOT it does not name,
/// in dataset order — so that `split check` passes them.
#[test]
fn complement_completes_the_published_lists() {
    let Some(dir) = common::shared("splits/semantickitti") else {
        return;
    };
    let root = kitti_layout();
    let train = kitti_train_ids();
    assert_eq!(train.len(), 19130);
    let d = tempfile::tempdir().unwrap();
    for (p, want) in [("1", 191), ("10", 1913), ("20", 3826), ("50", 9565)] {
        let list = dir.join(format!("semantickitti_{p}pct.txt"));
        let out = d.path().join(p);
        let v = json(&[
            "split",
            "import",
            s(root.path()),
            s(&list),
            "--out",
            s(&out),
            "--complement",
            "--json",
        ]);
        assert_eq!(v[0]["scans"], want, "{v}");
        assert_eq!(v[0]["unlabeled"]["scans"], 19130 - want, "{v}");
        assert_eq!(
            v[0]["unlabeled"]["written"],
            format!("semantickitti_{p}pct_unlabeled.txt")
        );
        let labeled: HashSet<String> = lines(&out.join(format!("semantickitti_{p}pct.txt")))
            .into_iter()
            .collect();
        assert_eq!(labeled.len(), want);
        let expected: Vec<String> = train
            .iter()
            .filter(|id| !labeled.contains(*id))
            .cloned()
            .collect();
        assert_eq!(
            lines(&out.join(format!("semantickitti_{p}pct_unlabeled.txt"))),
            expected,
            "{p}%: the train scans the list does not name, in dataset order"
        );
        let (code, text, err) = run(&["split", "check", s(root.path()), s(&out)]);
        assert_eq!(code, 0, "{p}%: {text}{err}");
        assert!(text.contains("all checks passed"), "{text}");
    }
    // all four in one folder: the only findings are the published lists' own nesting (README:
    // their 50% misses 44 of the 10% scans)
    let all = d.path().join("all");
    let lists: Vec<String> = ["1", "10", "20", "50"]
        .iter()
        .map(|p| s(&dir.join(format!("semantickitti_{p}pct.txt"))).to_string())
        .collect();
    let mut args = vec!["split", "import", s(root.path())];
    args.extend(lists.iter().map(String::as_str));
    args.extend(["--out", s(&all), "--complement", "--format", "lasermix"]);
    let (code, _, err) = run(&args);
    assert_eq!(code, 0, "{err}");
    let (code, out, _) = run(&["split", "check", s(root.path()), s(&all), "--json"]);
    assert_eq!(code, 1, "{out}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    let problems: Vec<String> = v["ratios"]
        .as_array()
        .unwrap()
        .iter()
        .flat_map(|r| r["problems"].as_array().unwrap().clone())
        .map(|p| p.as_str().unwrap().to_string())
        .chain(
            v["problems"]
                .as_array()
                .unwrap()
                .iter()
                .map(|p| p.to_string()),
        )
        .collect();
    assert!(!problems.is_empty());
    assert!(
        problems.iter().all(|p| p.starts_with("not nested:")),
        "{problems:?}"
    );
}

/// On lists of any format and dataset, the complement rebuilds exactly the unlabeled lists a split
/// wrote; it refuses what it cannot complete, writing nothing.
#[test]
fn complement_rebuilds_the_unlabeled_lists_of_a_split() {
    use lasermix::core::kind::Kind;
    for (kind, name) in [
        (Kind::SemanticKitti, "semantickitti"),
        (Kind::NuScenes, "nuscenes"),
    ] {
        let root = common::synth(kind, 3, 8, Some(64), 5);
        for format in ["ids", "lasermix"] {
            let d = tempfile::tempdir().unwrap();
            let (made, back) = (d.path().join("made"), d.path().join("back"));
            let (code, _, err) = run(&[
                "split",
                "uniform",
                s(root.path()),
                "--out",
                s(&made),
                "--format",
                format,
                "--ratios",
                "10,50",
                "--subset",
                "all",
            ]);
            assert_eq!(code, 0, "{name} {format}: {err}");
            let labeled: Vec<String> = ["10", "50"]
                .iter()
                .map(|p| s(&made.join(format!("{name}_{p}pct.txt"))).to_string())
                .collect();
            let mut args = vec!["split", "import", s(root.path())];
            args.extend(labeled.iter().map(String::as_str));
            args.extend(["--out", s(&back), "--format", format, "--complement"]);
            args.extend(["--subset", "all"]);
            let (code, _, err) = run(&args);
            assert_eq!(code, 0, "{name} {format}: {err}");
            for p in ["10", "50"] {
                for f in [
                    format!("{name}_{p}pct.txt"),
                    format!("{name}_{p}pct_unlabeled.txt"),
                ] {
                    assert_eq!(
                        std::fs::read(back.join(&f)).unwrap(),
                        std::fs::read(made.join(&f)).unwrap(),
                        "{name} {format}: {f}"
                    );
                }
            }
            let (code, out, err) = run(&[
                "split",
                "check",
                s(root.path()),
                s(&back),
                "--subset",
                "all",
            ]);
            assert_eq!(code, 0, "{name} {format}: {out}{err}");
            // an unlabeled list is no labeled list to complete; nothing is written
            let none = d.path().join("none");
            let unl = made.join(format!("{name}_10pct_unlabeled.txt"));
            let (code, _, err) = run(&[
                "split",
                "import",
                s(root.path()),
                &labeled[0],
                s(&unl),
                "--out",
                s(&none),
                "--complement",
            ]);
            assert_eq!(code, 2, "{err}");
            assert!(err.contains("unlabeled list already"), "{err}");
            assert!(!none.exists(), "nothing written");
        }
    }
    // --subset applies to --complement only
    let root = common::synth(Kind::SemanticKitti, 1, 4, Some(64), 5);
    let list = tempfile::NamedTempFile::new().unwrap();
    std::fs::write(list.path(), "00/000000\n").unwrap();
    let d = tempfile::tempdir().unwrap();
    let (code, _, err) = run(&[
        "split",
        "import",
        s(root.path()),
        s(list.path()),
        "--out",
        s(d.path()),
        "--subset",
        "val",
    ]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("--complement"), "{err}");
}

/// An import that would write a list over one of its inputs is refused, before anything is written.
#[test]
fn import_never_replaces_its_inputs() {
    let root = common::synth(lasermix::core::kind::Kind::SemanticKitti, 1, 4, Some(64), 5);
    let d = tempfile::tempdir().unwrap();
    let list = d.path().join("semantickitti_50pct.txt");
    std::fs::write(&list, "00/000000\n00/000001\n").unwrap();
    let (code, _, err) = run(&[
        "split",
        "import",
        s(root.path()),
        s(&list),
        "--out",
        s(d.path()),
        "--format",
        "lasermix",
    ]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("replace"), "{err}");
    assert_eq!(
        std::fs::read_to_string(&list).unwrap(),
        "00/000000\n00/000001\n"
    );
}

/// `split import` into a folder that holds a list of the same name refuses, advising
/// `--overwrite` (before, it replaced the list silently and had no `--overwrite`); with it, the
/// list is replaced and the folder's other files stay.
#[test]
fn import_replaces_a_list_of_the_same_name_only_with_overwrite() {
    let root = common::synth(lasermix::core::kind::Kind::SemanticKitti, 1, 4, Some(64), 5);
    let d = tempfile::tempdir().unwrap();
    let list = d.path().join("semantickitti_50pct.txt");
    let out = d.path().join("out");
    std::fs::create_dir(&out).unwrap();
    std::fs::write(out.join("semantickitti_50pct.txt"), "old\n").unwrap();
    std::fs::write(out.join("notes.md"), "mine\n").unwrap();
    std::fs::write(&list, "00/000000\n00/000001\n").unwrap();
    let args = [
        "split",
        "import",
        s(root.path()),
        s(&list),
        "--out",
        s(&out),
    ];
    let (code, _, err) = run(&args);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("--overwrite"), "{err}");
    assert_eq!(
        std::fs::read_to_string(out.join("semantickitti_50pct.txt")).unwrap(),
        "old\n"
    );
    let (code, _, err) = run(&[&args[..], &["--overwrite"]].concat());
    assert_eq!(code, 0, "{err}");
    assert_eq!(
        lines(&out.join("semantickitti_50pct.txt")),
        ["00/000000", "00/000001"]
    );
    assert_eq!(
        std::fs::read_to_string(out.join("notes.md")).unwrap(),
        "mine\n"
    );
}

/// MCAP recordings have no mmdet3d dataset: `--format mmdet3d` is refused as `--format lasermix`
/// is, leaving no folder (before, it wrote SemanticKITTI pickles whose lidar_path was a whole
/// recording).
#[test]
fn mmdet3d_pickles_of_recordings_are_refused() {
    let d = tempfile::tempdir().unwrap();
    let rec = d.path().join("rec");
    let (code, _, err) = run(&[
        "synth",
        "--dataset",
        "mcap",
        "--out",
        s(&rec),
        "--sequences",
        "1",
        "--scans-per-sequence",
        "3",
        "--columns",
        "64",
        "--quiet",
    ]);
    assert_eq!(code, 0, "{err}");
    let out = d.path().join("out");
    for format in ["mmdet3d", "lasermix"] {
        let (code, _, err) = run(&[
            "split",
            "uniform",
            s(&rec),
            "--out",
            s(&out),
            "--subset",
            "all",
            "--format",
            format,
            "--ratios",
            "50",
        ]);
        assert_eq!(code, 2, "{format}: {err}");
        assert!(err.contains("not for mcap"), "{format}: {err}");
        assert!(!out.exists(), "{format}");
    }
}

/// A subset that `split check` does not know (a typo in a hand-edited split.json) is an error,
/// not the training set.
#[test]
fn check_refuses_an_unknown_subset() {
    let root = common::synth(
        lasermix::core::kind::Kind::SemanticKitti,
        2,
        10,
        Some(64),
        3,
    );
    let d = tempfile::tempdir().unwrap();
    let dir = d.path().join("split");
    let (code, _, err) = run(&[
        "split",
        "uniform",
        s(root.path()),
        "--out",
        s(&dir),
        "--ratios",
        "50",
    ]);
    assert_eq!(code, 0, "{err}");
    let json_path = dir.join("split.json");
    let text = std::fs::read_to_string(&json_path).unwrap();
    assert!(text.contains("\"subset\": \"train\""), "{text}");
    std::fs::write(
        &json_path,
        text.replace("\"subset\": \"train\"", "\"subset\": \"trian\""),
    )
    .unwrap();
    let (code, out, err) = run(&["split", "check", s(root.path()), s(&dir)]);
    assert_eq!(code, 2, "{out}{err}");
    assert!(
        err.contains("\"trian\"") && err.contains("not one of train, val, test, all"),
        "{err}"
    );
    // naming the subset checks the lists against it
    let (code, out, err) = run(&[
        "split",
        "check",
        s(root.path()),
        s(&dir),
        "--subset",
        "train",
    ]);
    assert_eq!(code, 0, "{out}{err}");
}

/// A second writer of a split folder (or of a synth folder) is told to wait or choose another
/// `--out`; neither command has the `--shard I/N` that the advice used to give.
#[test]
fn a_busy_split_or_synth_folder_advises_waiting_not_shards() {
    let root = common::synth(lasermix::core::kind::Kind::SemanticKitti, 1, 4, Some(64), 5);
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("out");
    for (writers, args) in [
        (
            &lasermix::output::lock::SPLIT,
            vec![
                "split",
                "uniform",
                s(root.path()),
                "--out",
                s(&out),
                "--ratios",
                "50",
            ],
        ),
        (
            &lasermix::output::lock::SYNTH,
            vec![
                "synth",
                "--out",
                s(&out),
                "--sequences",
                "1",
                "--scans-per-sequence",
                "1",
            ],
        ),
    ] {
        let held = lasermix::output::folder::lock_out(&out, None, writers).unwrap();
        let (code, _, err) = run(&args);
        assert_eq!(code, 2, "{err}");
        assert!(
            err.contains("wait for it to end, or choose another --out") && !err.contains("--shard"),
            "{err}"
        );
        drop(held);
        std::fs::remove_dir_all(&out).unwrap();
    }
}

/// `split check` reads what `split import --format mmdet3d --complement` writes
/// (`<name>_<p>pct.pkl` and `…pct-unlabeled.pkl`), takes `--subset test`, and finds a split.json
/// whose counts disagree with its lists (before: "no split lists found", an unknown `--subset`,
/// and "all checks passed").
#[test]
fn check_reads_imported_pickles_takes_test_and_compares_split_json_counts() {
    let root = common::synth(lasermix::core::kind::Kind::SemanticKitti, 2, 4, Some(64), 5);
    let d = tempfile::tempdir().unwrap();
    let (ids, pkl) = (d.path().join("ids"), d.path().join("pkl"));
    let (code, _, err) = run(&[
        "split",
        "uniform",
        s(root.path()),
        "--out",
        s(&ids),
        "--ratios",
        "50",
        "--subset",
        "all",
    ]);
    assert_eq!(code, 0, "{err}");
    let (code, _, err) = run(&[
        "split",
        "import",
        s(root.path()),
        s(&ids.join("semantickitti_50pct.txt")),
        "--out",
        s(&pkl),
        "--format",
        "mmdet3d",
        "--complement",
        "--subset",
        "all",
    ]);
    assert_eq!(code, 0, "{err}");
    assert!(pkl.join("semantickitti_50pct-unlabeled.pkl").is_file());
    let v = json(&[
        "split",
        "check",
        s(root.path()),
        s(&pkl),
        "--subset",
        "all",
        "--json",
    ]);
    assert_eq!(v["ok"], true, "{v}");
    assert_eq!(v["ratios"][0]["labeled"], 4, "{v}");
    // --subset test is a subset check knows (synth's sequences 00 and 01 are training ones)
    let (code, out, err) = run(&[
        "split",
        "check",
        s(root.path()),
        s(&ids),
        "--subset",
        "test",
    ]);
    assert_eq!(code, 1, "{out}{err}");
    assert!(out.contains("outside the test subset"), "{out}");
    // split.json's counts against its lists
    let path = ids.join("split.json");
    let mut sj: serde_json::Value = serde_json::from_slice(&std::fs::read(&path).unwrap()).unwrap();
    sj["counts"]["50"]["labeled"] = serde_json::json!(3);
    std::fs::write(&path, serde_json::to_vec(&sj).unwrap()).unwrap();
    let (code, out, _) = run(&["split", "check", s(root.path()), s(&ids), "--json"]);
    assert_eq!(code, 1, "{out}");
    assert!(
        out.contains("split.json counts 3 labeled and 4 unlabeled scans, the lists hold 4 and 4"),
        "{out}"
    );
}

/// `--subset all` splits every scan but the test set's: SemanticKITTI's sequences 11–21 have no
/// labels, so none of their scans may be a labeled one (trial of 2026-12-24: `--subset all` drew
/// test scans into the labeled lists). `split check --subset all` holds the lists to the same
/// scans, and a scan of the split without a label file is warned of.
#[test]
fn subset_all_leaves_out_the_unlabeled_test_set() {
    let root = tempfile::tempdir().unwrap();
    // sequences 00–11, as the real layout has them: the test sequence 11 without labels
    for seq in 0..12 {
        let dir = root.path().join(format!("sequences/{seq:02}"));
        std::fs::create_dir_all(dir.join("velodyne")).unwrap();
        std::fs::create_dir_all(dir.join("labels")).unwrap();
        for f in 0..10 {
            std::fs::File::create(dir.join(format!("velodyne/{f:06}.bin"))).unwrap();
            if seq != 11 {
                std::fs::File::create(dir.join(format!("labels/{f:06}.label"))).unwrap();
            }
        }
    }
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("splits");
    let args = [
        "split",
        "uniform",
        s(root.path()),
        "--out",
        s(&out),
        "--subset",
        "all",
    ];
    let (code, _, err) = run(&args);
    assert_eq!(code, 0, "{err}");
    assert!(!err.contains("no label file"), "{err}");
    let sj: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("split.json")).unwrap()).unwrap();
    assert_eq!(sj["scans_in_subset"], 110, "{sj}");
    for ratio in ["1", "10", "20", "50"] {
        let (lab, unl) = file_names_ids("semantickitti", ratio);
        let (lab, unl) = (lines(&out.join(lab)), lines(&out.join(unl)));
        assert_eq!(lab.len() + unl.len(), 110, "{ratio}%");
        assert!(
            lab.iter().chain(&unl).all(|id| !id.starts_with("11/")),
            "{ratio}%: a test scan is listed"
        );
    }
    let v = json(&["split", "check", s(root.path()), s(&out), "--json"]);
    assert_eq!(v["ok"], true, "{v}");
    // a training scan without its label file is named
    std::fs::remove_file(root.path().join("sequences/03/labels/000004.label")).unwrap();
    let (code, _, err) = run(&[&args[..], &["--overwrite"]].concat());
    assert_eq!(code, 0, "{err}");
    assert!(
        err.contains("1 of the 110 scans have no label file (first: 03/000004)"),
        "{err}"
    );
}

/// `split import` names each list so that `split check` pairs it in the new format: a pickle
/// split imported as ids becomes `<dataset>_<p>pct.txt` and `…pct_unlabeled.txt` (it kept its
/// `.pkl` name, a text file named as a pickle; trial of 2026-12-24), and a text split imported as
/// mmdet3d pickles becomes `…pct.pkl` and `…pct-unlabeled.pkl`.
#[test]
fn imported_lists_are_named_for_their_format() {
    let root = common::synth(
        lasermix::core::kind::Kind::SemanticKitti,
        2,
        10,
        Some(64),
        3,
    );
    let d = tempfile::tempdir().unwrap();
    let (pkl, ids, back) = (
        d.path().join("pkl"),
        d.path().join("ids"),
        d.path().join("back"),
    );
    let (code, _, err) = run(&[
        "split",
        "uniform",
        s(root.path()),
        "--out",
        s(&pkl),
        "--format",
        "mmdet3d",
        "--ratios",
        "10",
        "--quiet",
    ]);
    assert_eq!(code, 0, "{err}");
    let import = |out: &Path, format: &str, files: [std::path::PathBuf; 2]| {
        let args = [
            "split",
            "import",
            s(root.path()),
            "--out",
            s(out),
            "--format",
            format,
        ];
        let (code, _, err) = run(&[&args[..], &[s(&files[0]), s(&files[1])]].concat());
        assert_eq!(code, 0, "{err}");
        let v = json(&["split", "check", s(root.path()), s(out), "--json"]);
        assert_eq!(v["ok"], true, "{v}");
        assert_eq!(v["ratios"][0]["labeled"], 2, "{v}");
    };
    import(
        &ids,
        "ids",
        [
            pkl.join("semantickitti_infos_train.10.pkl"),
            pkl.join("semantickitti_infos_train.10-unlabeled.pkl"),
        ],
    );
    assert_eq!(lines(&ids.join("semantickitti_10pct.txt")).len(), 2);
    assert_eq!(
        lines(&ids.join("semantickitti_10pct_unlabeled.txt")).len(),
        18
    );
    import(
        &back,
        "mmdet3d",
        [
            ids.join("semantickitti_10pct.txt"),
            ids.join("semantickitti_10pct_unlabeled.txt"),
        ],
    );
    assert!(back.join("semantickitti_10pct.pkl").is_file());
    assert!(back.join("semantickitti_10pct-unlabeled.pkl").is_file());
}

/// Where no scan is in a standard subset (MCAP recordings; SemanticKITTI sequences past 21),
/// there is no training set: `split` without `--subset` splits every scan and records `all`
/// (trial of 2026-12-25: the default `train` refused every recording, "try --subset all").
/// `--subset train` given on such a dataset is still refused, and a dataset with standard
/// subsets keeps the default `train`.
#[test]
fn a_dataset_without_standard_subsets_is_split_whole_by_default() {
    let d = tempfile::tempdir().unwrap();
    let rec = d.path().join("rec");
    let args = [
        "synth",
        "--dataset",
        "mcap",
        "--sensor",
        "vlp-16",
        "--sequences",
        "2",
        "--scans-per-sequence",
        "5",
        "--out",
        s(&rec),
        "--quiet",
    ];
    let (code, _, err) = run(&args);
    assert_eq!(code, 0, "{err}");
    let out = d.path().join("splits");
    let v = json(&[
        "split",
        "uniform",
        s(&rec),
        "--out",
        s(&out),
        "--ratios",
        "20",
        "--json",
    ]);
    assert_eq!(v["subset"], "all", "{v}");
    assert_eq!(v["scans_in_subset"], 10, "{v}");
    let (lab, unl) = file_names_ids("mcap", "20");
    assert_eq!(
        lines(&out.join(&lab)).len() + lines(&out.join(unl)).len(),
        10
    );
    let v = json(&["split", "check", s(&rec), s(&out), "--json"]);
    assert_eq!(v["ok"], true, "{v}");
    // lists without a split.json (LaserMix's own, or imported) are checked against the same
    // default: every scan (the trial's `import --complement` output failed its own check)
    let imported = d.path().join("imported");
    let list = out.join(&lab);
    let args = ["split", "import", s(&rec), s(&list), "--out", s(&imported)];
    let (code, _, err) = run(&[&args[..], &["--complement"]].concat());
    assert_eq!(code, 0, "{err}");
    let v = json(&["split", "check", s(&rec), s(&imported), "--json"]);
    assert_eq!(
        (v["ok"].as_bool(), v["subset"].as_str()),
        (Some(true), Some("all")),
        "{v}"
    );
    let (code, _, err) = run(&[
        "split",
        "uniform",
        s(&rec),
        "--out",
        s(&d.path().join("t")),
        "--subset",
        "train",
    ]);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("no scans in the train subset (try --subset all)"),
        "{err}"
    );
    // a KITTI layout of sequences 08 and 99: 08 is the val set, so the default stays train
    let root = tempfile::tempdir().unwrap();
    for seq in ["08", "99"] {
        let dir = root.path().join(format!("sequences/{seq}/velodyne"));
        std::fs::create_dir_all(&dir).unwrap();
        for f in 0..4 {
            std::fs::File::create(dir.join(format!("{f:06}.bin"))).unwrap();
        }
    }
    let (code, _, err) = run(&[
        "split",
        "uniform",
        s(root.path()),
        "--out",
        s(&d.path().join("k")),
    ]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("no scans in the train subset"), "{err}");
    // without 08, sequence 99 is in no subset: every scan is split
    std::fs::remove_dir_all(root.path().join("sequences/08")).unwrap();
    let k = d.path().join("k2");
    let v = json(&[
        "split",
        "uniform",
        s(root.path()),
        "--out",
        s(&k),
        "--ratios",
        "50",
        "--json",
    ]);
    assert_eq!(
        (v["subset"].as_str(), v["scans_in_subset"].as_u64()),
        (Some("all"), Some(4)),
        "{v}"
    );
    // only test sequences: `all` leaves out the test set, so it cannot help; the error says why
    std::fs::rename(
        root.path().join("sequences/99"),
        root.path().join("sequences/15"),
    )
    .unwrap();
    let k3 = d.path().join("k3");
    let args = ["split", "uniform", s(root.path()), "--out", s(&k3)];
    for extra in [&["--subset", "all"][..], &[]] {
        let (code, _, err) = run(&[&args[..], extra].concat());
        assert_eq!(code, 2, "{extra:?}: {err}");
        assert!(
            err.contains("is in the test set") && !err.contains("try --subset all"),
            "{extra:?}: {err}"
        );
    }
}

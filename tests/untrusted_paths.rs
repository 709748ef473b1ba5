//! Untrusted datasets, paths (issue 15, cases 1–6 and the counts of case 11): what a dataset or a
//! cache names never leaves the output, and only lasermix's own files are deleted. Every dataset
//! here is crafted by the test from the fixtures; every run of the binary is under the memory and
//! time limits of `common::run_limited`.

mod common;
use common::{copy_tree, fixture, run_limited, s};
use std::path::{Path, PathBuf};

/// Every file under `dir` (relative path → bytes).
fn files(dir: &Path) -> std::collections::BTreeMap<String, Vec<u8>> {
    if dir.exists() {
        common::tree_bytes(dir)
    } else {
        Default::default()
    }
}

/// A folder with a file that must survive every run, beside the roots.
fn victim(base: &Path) -> PathBuf {
    let v = base.join("VICTIM");
    std::fs::create_dir_all(&v).unwrap();
    std::fs::write(v.join("thesis.tex"), b"years of work").unwrap();
    v
}

fn assert_untouched(v: &Path) {
    let f = files(v);
    assert_eq!(
        f.len(),
        1,
        "only the victim's own file is there: {:?}",
        f.keys()
    );
    assert_eq!(f["thesis.tex"], b"years of work");
}

/// Case 1: a nuScenes sample_data token `../../../../VICTIM` (here `out` is 4 levels below the
/// victim's parent, so that `OUT/scans/<token>` is the victim).
#[test]
fn a_nuscenes_token_cannot_write_or_delete_outside_the_cache() {
    let t = tempfile::tempdir().unwrap();
    let root = t.path().join("data");
    copy_tree(&fixture("nuscenes-tiny"), &root);
    let v = victim(t.path());
    let bad = "../../../../VICTIM";
    for table in ["sample_data.json", "lidarseg.json"] {
        let p = root.join("v1.0-trainval").join(table);
        let text = std::fs::read_to_string(&p).unwrap();
        // the first LIDAR_TOP key frame's token, wherever it is used
        let json: serde_json::Value = serde_json::from_str(
            &std::fs::read_to_string(root.join("v1.0-trainval/sample_data.json")).unwrap(),
        )
        .unwrap();
        let token = json[0]["token"].as_str().unwrap().to_string();
        std::fs::write(&p, text.replace(&token, bad)).unwrap();
    }
    let out = t.path().join("a/b/out");
    let before_root = files(&root);
    let first = run_limited(&["convert", s(&root), "--out", s(&out), "--quiet"]);
    assert_untouched(&v);
    // a rerun with other parameters redoes every scan: the old code deleted the victim's files here
    let second = run_limited(&[
        "convert",
        s(&root),
        "--out",
        s(&out),
        "--no-voxel",
        "--quiet",
    ]);
    assert_untouched(&v);
    assert_eq!(files(&root), before_root, "the dataset is only read");
    let outside: Vec<String> = files(t.path())
        .into_keys()
        .filter(|k| {
            !k.starts_with("a/b/out/") && !k.starts_with("data/") && !k.starts_with("VICTIM/")
        })
        .collect();
    assert!(outside.is_empty(), "written outside the cache: {outside:?}");
    for run in [&first, &second] {
        assert_eq!(run.code, Some(2), "{run:?}");
        assert!(
            run.stderr
                .contains(&format!("token \"{bad}\" is not a token")),
            "the bad token is reported: {run:?}"
        );
    }
    // and were such an id ever listed, its folder would stay inside scans/
    let rel = lasermix::input::paths::scan_dir(lasermix::core::kind::Kind::NuScenes, bad);
    assert_eq!(rel, "%2E.%2F..%2F..%2F..%2FVICTIM");
    assert_eq!(Path::new(&rel).components().count(), 1);
}

/// Case 2: `...bin` gives the scan id `00/..`; in a nuScenes dataroot without tables,
/// `...pcd.bin` gives `..`. Reruns with other parameters must delete neither `scans/` nor `--out`.
#[test]
fn dot_dot_file_stems_cannot_make_a_rerun_delete_the_cache_or_the_output() {
    let t = tempfile::tempdir().unwrap();
    let root = t.path().join("kitti");
    copy_tree(&fixture("semantickitti-tiny"), &root);
    let velo = root.join("sequences/00/velodyne");
    std::fs::copy(velo.join("000000.bin"), velo.join("...bin")).unwrap();
    let out = t.path().join("cache");
    std::fs::create_dir_all(&out).unwrap();
    std::fs::write(out.join("notes.txt"), b"mine").unwrap();
    let first = run_limited(&["convert", s(&root), "--out", s(&out), "--quiet"]);
    assert_eq!(first.code, Some(0), "{first:?}");
    let scans_before = files(&out.join("scans/01"));
    let second = run_limited(&[
        "convert",
        s(&root),
        "--out",
        s(&out),
        "--no-voxel",
        "--quiet",
        // other parameters: refused without it (issue 11), and it removes only lasermix's outputs
        "--overwrite",
    ]);
    assert_eq!(second.code, Some(0), "{second:?}");
    assert_eq!(std::fs::read(out.join("notes.txt")).unwrap(), b"mine");
    assert!(
        out.join("scans/00/%2E./range.npy").is_file(),
        "the scan `00/..` has a folder of its own"
    );
    assert_eq!(
        scans_before.len(),
        files(&out.join("scans/01")).len() + 9,
        "01's 3 scans were redone, not lost (3 voxel files fewer each)"
    );
    let m: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("manifest.json")).unwrap()).unwrap();
    assert_eq!(m["scans"].as_array().unwrap().len(), 7);

    // nuScenes samples without tables
    let nroot = t.path().join("nus");
    let lidar = nroot.join("samples/LIDAR_TOP");
    std::fs::create_dir_all(&lidar).unwrap();
    let src = std::fs::read_dir(fixture("nuscenes-tiny/samples/LIDAR_TOP"))
        .unwrap()
        .next()
        .unwrap()
        .unwrap()
        .path();
    std::fs::copy(&src, lidar.join("a.pcd.bin")).unwrap();
    std::fs::copy(&src, lidar.join("...pcd.bin")).unwrap();
    let nout = t.path().join("nout");
    std::fs::create_dir_all(&nout).unwrap();
    std::fs::write(nout.join("notes.txt"), b"mine").unwrap();
    for extra in [None, Some("--no-voxel"), Some("--no-range")] {
        // other parameters each time: refused without --overwrite (issue 11)
        let mut args = vec![
            "convert",
            s(&nroot),
            "--out",
            s(&nout),
            "--quiet",
            "--overwrite",
        ];
        args.extend(extra);
        let r = run_limited(&args);
        assert_eq!(r.code, Some(0), "{r:?}");
        assert_eq!(
            std::fs::read(nout.join("notes.txt")).unwrap(),
            b"mine",
            "after {extra:?}"
        );
    }
    assert!(nout.join("scans/a/meta.json").is_file());
    assert!(nout.join("scans/%2E./meta.json").is_file());
}

/// Writes an MCAP of one small PointCloud2 per topic.
fn mcap_with_topics(path: &Path, topics: &[&str]) {
    use lasermix::input::formats::pointcloud2::*;
    let field = |name: &str, offset| PointField {
        name: name.into(),
        offset,
        datatype: FLOAT32,
        count: 1,
    };
    let mut data = Vec::new();
    for i in 0..50 {
        for v in [5.0 + i as f32, 1.0, -1.0, 0.5] {
            data.extend_from_slice(&v.to_le_bytes());
        }
    }
    let msg = PointCloud2 {
        stamp_sec: 1,
        stamp_nsec: 0,
        frame_id: "lidar".into(),
        height: 1,
        width: 50,
        fields: vec![
            field("x", 0),
            field("y", 4),
            field("z", 8),
            field("intensity", 12),
        ],
        is_bigendian: false,
        point_step: 16,
        row_step: 800,
        data,
        is_dense: true,
    };
    let msgs: Vec<(String, u64, PointCloud2)> = topics
        .iter()
        .enumerate()
        .map(|(k, t)| (t.to_string(), k as u64, msg.clone()))
        .collect();
    lasermix::input::formats::mcap::write(path, Encoding::Cdr, &msgs).unwrap();
}

/// Case 3: topics `..`, `/../..`, `a/../../b`, and two topics that used to share a folder.
#[test]
fn mcap_topics_map_to_distinct_folders_inside_the_cache() {
    let t = tempfile::tempdir().unwrap();
    let rec = t.path().join("rec.mcap");
    let topics = [
        "..",
        "/../..",
        "a/../../b",
        "/lidar/top",
        "/lidar_top",
        "\u{1b}[2J",
    ];
    mcap_with_topics(&rec, &topics);
    let out = t.path().join("x/y/cache");
    let r = run_limited(&["convert", s(&rec), "--out", s(&out), "--no-voxel", "--json"]);
    assert_eq!(r.code, Some(0), "{r:?}");
    let all = files(t.path());
    let outside: Vec<&String> = all
        .keys()
        .filter(|k| {
            !k.starts_with("x/y/cache/scans/")
                && !k.starts_with("x/y/cache/manifest")
                && *k != "x/y/cache/.lasermix.lock"
                && *k != "rec.mcap"
        })
        .collect();
    assert!(outside.is_empty(), "written outside scans/: {outside:?}");
    let m: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("manifest.json")).unwrap()).unwrap();
    let dirs: std::collections::BTreeSet<&str> = m["scans"]
        .as_array()
        .unwrap()
        .iter()
        .map(|e| e["dir"].as_str().unwrap())
        .collect();
    assert_eq!(dirs.len(), topics.len(), "one folder per scan: {dirs:?}");
    let ids: std::collections::BTreeSet<&str> = m["scans"]
        .as_array()
        .unwrap()
        .iter()
        .map(|e| e["id"].as_str().unwrap())
        .collect();
    assert!(
        ids.contains("/lidar/top/0") && ids.contains("/lidar_top/0"),
        "{ids:?}"
    );
    for d in &dirs {
        assert!(out.join(d).join("range.npy").is_file(), "{d}");
    }
    // the escape sequence of the last topic reaches the terminal escaped
    let info = run_limited(&["info", s(&rec)]);
    assert!(
        !info.stdout.contains('\u{1b}') && !info.stderr.contains('\u{1b}'),
        "{info:?}"
    );
}

/// Converts the KITTI fixture into a cache under `t` and returns (root, cache).
fn kitti_cache(t: &Path) -> (PathBuf, PathBuf) {
    let root = t.join("kitti");
    copy_tree(&fixture("semantickitti-tiny"), &root);
    let cache = t.join("cache");
    let r = run_limited(&[
        "convert",
        s(&root),
        "--out",
        s(&cache),
        "--no-voxel",
        "--quiet",
    ]);
    assert_eq!(r.code, Some(0), "{r:?}");
    (root, cache)
}

fn edit_manifest(path: &Path, edit: impl FnOnce(&mut serde_json::Value)) {
    let mut m: serde_json::Value = serde_json::from_slice(&std::fs::read(path).unwrap()).unwrap();
    edit(&mut m);
    std::fs::write(path, serde_json::to_vec_pretty(&m).unwrap()).unwrap();
}

/// Case 4: `mix --cache` and `merge` trust no `dir` of a manifest.
#[test]
fn manifest_dirs_cannot_point_outside_the_cache() {
    let t = tempfile::tempdir().unwrap();
    let (_, cache) = kitti_cache(t.path());
    // a scan folder outside the cache, with real arrays in it
    let outside = t.path().join("outside");
    copy_tree(&cache.join("scans/00/000001"), &outside);
    let pairs = t.path().join("pairs.txt");
    std::fs::write(&pairs, "00/000000 00/000001 2\n").unwrap();
    for bad in [
        "../../outside",
        "../outside",
        s(&outside),
        "scans/../../outside",
    ] {
        let m = cache.join("manifest.json");
        edit_manifest(&m, |m| m["scans"][1]["dir"] = bad.into());
        let out = t.path().join("mixed");
        let r = run_limited(&[
            "mix",
            "--cache",
            s(&cache),
            "--out",
            s(&out),
            "--pairs",
            s(&pairs),
        ]);
        assert_eq!(r.code, Some(2), "{bad}: {r:?}");
        assert!(r.stderr.contains(bad), "the bad dir is named: {}", r.stderr);
        assert!(
            files(&out).keys().all(|k| !k.ends_with(".npy")),
            "nothing copied for {bad}"
        );
    }
    // a symlinked scan folder that leaves the cache
    edit_manifest(&cache.join("manifest.json"), |m| {
        m["scans"][1]["dir"] = "scans/00/000001".into()
    });
    std::fs::remove_dir_all(cache.join("scans/00/000001")).unwrap();
    std::os::unix::fs::symlink(&outside, cache.join("scans/00/000001")).unwrap();
    let out = t.path().join("mixed2");
    let r = run_limited(&[
        "mix",
        "--cache",
        s(&cache),
        "--out",
        s(&out),
        "--pairs",
        s(&pairs),
    ]);
    assert_eq!(r.code, Some(1), "{r:?}");
    assert!(r.stderr.contains("outside the cache"), "{}", r.stderr);
    assert!(files(&out).keys().all(|k| !k.ends_with(".npy")));

    // merge refuses shard manifests with such a dir
    let shards = t.path().join("shards");
    let root = t.path().join("kitti");
    for i in 0..2 {
        let shard = format!("{i}/2");
        let r = run_limited(&[
            "convert",
            s(&root),
            "--out",
            s(&shards),
            "--no-voxel",
            "--shard",
            &shard,
            "--quiet",
        ]);
        assert_eq!(r.code, Some(0), "{r:?}");
    }
    edit_manifest(&shards.join("manifest.shard-1-of-2.json"), |m| {
        m["scans"][0]["dir"] = "/etc".into()
    });
    let r = run_limited(&["merge", s(&shards)]);
    assert_eq!(r.code, Some(2), "{r:?}");
    assert!(r.stderr.contains("\"/etc\""), "{}", r.stderr);
    assert!(!shards.join("manifest.json").exists());
    // nor a set in which a scan is listed twice (one shard claiming another's scan)
    let m0: serde_json::Value =
        serde_json::from_slice(&std::fs::read(shards.join("manifest.shard-0-of-2.json")).unwrap())
            .unwrap();
    edit_manifest(&shards.join("manifest.shard-1-of-2.json"), |m| {
        m["scans"][0] = m0["scans"][0].clone()
    });
    let r = run_limited(&["merge", s(&shards)]);
    assert_eq!(r.code, Some(2), "{r:?}");
    assert!(r.stderr.contains("more than once"), "{}", r.stderr);
    assert!(!shards.join("manifest.json").exists());
}

/// Case 5: `split check` reads only the files of the split directory that split.json names by a
/// plain file name; MCAP ids (which start with `/`) do not make `--pseudo-labels` read absolute paths.
#[test]
fn split_check_and_pseudo_labels_read_only_inside_their_folders() {
    let t = tempfile::tempdir().unwrap();
    let root = t.path().join("kitti");
    copy_tree(&fixture("semantickitti-tiny"), &root);
    let split = t.path().join("split");
    let r = run_limited(&[
        "split",
        "uniform",
        s(&root),
        "--out",
        s(&split),
        "--ratios",
        "50",
        "--subset",
        "all",
    ]);
    assert_eq!(r.code, Some(0), "{r:?}");
    let secret = t.path().join("secret.txt");
    std::fs::write(&secret, b"00/000000\n").unwrap();
    edit_manifest(&split.join("split.json"), |j| {
        let files = j["files"].as_object_mut().unwrap();
        files.insert("/dev/zero".into(), "0".repeat(64).into());
        files.insert("../secret.txt".into(), "0".repeat(64).into());
        files.insert(s(&secret).into(), "0".repeat(64).into());
    });
    let r = run_limited(&["split", "check", s(&root), s(&split), "--json"]);
    assert_eq!(r.code, Some(1), "a check that finds problems: {r:?}");
    let report: serde_json::Value = serde_json::from_str(&r.stdout).unwrap();
    let problems: Vec<&str> = report["problems"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| p.as_str().unwrap())
        .collect();
    for bad in ["/dev/zero", "../secret.txt", s(&secret)] {
        assert!(
            problems
                .iter()
                .any(|p| p.contains(&format!("{bad:?}")) && p.contains("not read")),
            "{bad} reported: {problems:?}"
        );
    }
    assert!(
        !r.stdout.contains("sha256 differs"),
        "no named file was read: {}",
        r.stdout
    );

    // pseudo-labels: an MCAP whose topic is an absolute path of a planted label file
    let planted = t.path().join("planted");
    std::fs::create_dir_all(&planted).unwrap();
    std::fs::write(planted.join("0.label"), vec![0u8; 200]).unwrap();
    let rec = t.path().join("rec.mcap");
    let topic = s(&planted).to_string();
    mcap_with_topics(&rec, &[&topic, &topic]);
    let pseudo = t.path().join("pseudo");
    std::fs::create_dir_all(&pseudo).unwrap();
    let pairs = t.path().join("pairs.txt");
    std::fs::write(&pairs, format!("{topic}/1 {topic}/0 2\n")).unwrap();
    let lab = t.path().join("l.txt");
    let unl = t.path().join("u.txt");
    std::fs::write(&lab, format!("{topic}/1\n")).unwrap();
    std::fs::write(&unl, format!("{topic}/0\n")).unwrap();
    let out = t.path().join("mixed");
    let r = run_limited(&[
        "mix",
        s(&rec),
        "--out",
        s(&out),
        "--labeled",
        s(&lab),
        "--unlabeled",
        s(&unl),
        "--pseudo-labels",
        s(&pseudo),
    ]);
    // none inside: refused up front (exit 2), as a folder with none of the unlabeled scans' files
    assert_eq!(
        r.code,
        Some(2),
        "no pseudo-labels inside {}: {r:?}",
        pseudo.display()
    );
    assert!(
        r.stderr
            .contains("holds the pseudo-labels of none of the scans"),
        "{}",
        r.stderr
    );
    // placed where the documented encoding says, the same labels are found
    let rel =
        lasermix::input::paths::scan_dir(lasermix::core::kind::Kind::Mcap, &format!("{topic}/0"));
    let inside = pseudo.join(format!("{rel}.label"));
    std::fs::create_dir_all(inside.parent().unwrap()).unwrap();
    std::fs::write(&inside, vec![0u8; 200]).unwrap();
    let out = t.path().join("mixed2");
    let r = run_limited(&[
        "mix",
        s(&rec),
        "--out",
        s(&out),
        "--labeled",
        s(&lab),
        "--unlabeled",
        s(&unl),
        "--pseudo-labels",
        s(&pseudo),
    ]);
    assert_eq!(r.code, Some(0), "{r:?}");
}

/// Case 6: `convert` deletes only its own stale temporary files.
#[test]
fn convert_deletes_only_its_own_temporary_files() {
    let t = tempfile::tempdir().unwrap();
    let root = t.path().join("kitti");
    copy_tree(&fixture("semantickitti-tiny"), &root);
    let out = t.path().join("cache");
    std::fs::create_dir_all(out.join("preview")).unwrap();
    let theirs = [
        ".notes.tmp",
        ".manifest.json.4242.tmp",
        ".manifest.shard-1-of-2.json.Ab12Cd.lasermix.tmp",
    ];
    for f in theirs {
        std::fs::write(out.join(f), b"someone else's").unwrap();
    }
    std::fs::write(out.join("preview/.mine.tmp"), b"someone else's").unwrap();
    let stale = ".manifest.json.Zz9Yy8.lasermix.tmp";
    std::fs::write(out.join(stale), b"left by a killed run").unwrap();
    let r = run_limited(&[
        "convert",
        s(&root),
        "--out",
        s(&out),
        "--no-voxel",
        "--preview",
        "1",
        "--quiet",
    ]);
    assert_eq!(r.code, Some(0), "{r:?}");
    for f in theirs {
        assert!(out.join(f).is_file(), "{f} was deleted");
    }
    assert!(out.join("preview/.mine.tmp").is_file());
    assert!(
        !out.join(stale).exists(),
        "its own stale temporary is cleaned"
    );
}

/// Case 11, counts taken from names and headers: a shard count in a file name, `.npy` shapes whose
/// product wraps, `fortran_order: True`, and a pairs file's N.
#[test]
fn counts_from_names_and_headers_are_checked_before_allocation() {
    let t = tempfile::tempdir().unwrap();
    let (_, cache) = kitti_cache(t.path());
    for n in ["18446744073709551615", "1000000000"] {
        let shards = t.path().join(format!("shards-{n}"));
        std::fs::create_dir_all(&shards).unwrap();
        std::fs::copy(
            cache.join("manifest.json"),
            shards.join(format!("manifest.shard-0-of-{n}.json")),
        )
        .unwrap();
        let r = run_limited(&["merge", s(&shards)]);
        assert_eq!(r.code, Some(2), "{r:?}");
        assert!(
            r.stderr.contains(&format!("complete set of {n}")),
            "{}",
            r.stderr
        );
    }
    let pairs = t.path().join("pairs.txt");
    std::fs::write(&pairs, "00/000000 00/000001 2\n").unwrap();
    let npy = cache.join("scans/00/000001/range.npy");
    let good = std::fs::read(&npy).unwrap();
    let header = |dict: &str, data: &[u8]| {
        let mut h = format!("{{'descr': '<f4', 'fortran_order': {dict}, }}");
        while (10 + h.len() + 1) % 64 != 0 {
            h.push(' ');
        }
        h.push('\n');
        let mut b = b"\x93NUMPY\x01\x00".to_vec();
        b.extend_from_slice(&(h.len() as u16).to_le_bytes());
        b.extend_from_slice(h.as_bytes());
        b.extend_from_slice(data);
        b
    };
    let mix_cache = |out: &Path| {
        let _ = std::fs::remove_dir_all(out);
        run_limited(&[
            "mix",
            "--cache",
            s(&cache),
            "--out",
            s(out),
            "--pairs",
            s(&pairs),
        ])
    };
    for dict in [
        "False, 'shape': (5, 4294967296, 4294967296)",
        "False, 'shape': (5, 4611686018427387904, 1)",
        "False, 'shape': (5, 64, 4096)",
        "False, 'shape': (5, 64, 1024)",
    ] {
        std::fs::write(&npy, header(dict, &good[128..])).unwrap();
        let r = mix_cache(&t.path().join("mixed"));
        assert_eq!(r.code, Some(1), "{dict}: {r:?}");
        assert!(
            r.stderr
                .contains("range.npy: not a 3-dimensional array of f32"),
            "{dict}: {}",
            r.stderr
        );
    }
    // fortran_order is honoured: the same array stored column-major mixes to the same bytes
    let (c, h, w) = (5, 64, 2048);
    let mut fdata = vec![0u8; good.len() - 128];
    for ci in 0..c {
        for r in 0..h {
            for x in 0..w {
                let src = 128 + ((ci * h + r) * w + x) * 4;
                let dst = (ci + c * (r + h * x)) * 4;
                fdata[dst..dst + 4].copy_from_slice(&good[src..src + 4]);
            }
        }
    }
    std::fs::write(&npy, header("True, 'shape': (5, 64, 2048)", &fdata)).unwrap();
    let r = mix_cache(&t.path().join("mixed-f"));
    assert_eq!(r.code, Some(0), "{r:?}");
    std::fs::write(&npy, &good).unwrap();
    let r = mix_cache(&t.path().join("mixed-c"));
    assert_eq!(r.code, Some(0), "{r:?}");
    assert_eq!(
        files(&t.path().join("mixed-f")),
        files(&t.path().join("mixed-c")),
        "a Fortran-ordered range.npy is read in its logical order"
    );
    std::fs::write(&npy, &good).unwrap();
    for n in ["65", "200", "1000000000000"] {
        std::fs::write(&pairs, format!("00/000000 00/000001 {n}\n")).unwrap();
        let out = t.path().join(format!("mixed-{n}"));
        for args in [
            vec![
                "mix",
                "--cache",
                s(&cache),
                "--out",
                s(&out),
                "--pairs",
                s(&pairs),
            ],
            vec![
                "mix",
                s(&t.path().join("kitti")),
                "--out",
                s(&out),
                "--pairs",
                s(&pairs),
            ],
        ] {
            let r = run_limited(&args);
            assert_eq!(r.code, Some(2), "N = {n}: {r:?}");
            assert!(r.stderr.contains("from 1 to 64"), "{}", r.stderr);
        }
    }
}

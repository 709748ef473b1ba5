//! What `mix` does with inputs that would have mixed silently wrong (trial of 2026-12-24):
//! - a scan mixed as labeled without its label file: warned of, naming the first;
//! - an empty `--pairs` file: refused (exit 2), as an empty split list is;
//! - a pair's N under a strategy without areas: said to be unused;
//! - `--polarmix-classes` beyond the label map's classes: refused (nothing would be pasted);
//! - `--cache` with more areas than the images' rows: refused (the outputs would copy A and B);
//! - pseudo-labels hold one label per point of the file, origin returns included, and the labels
//!   of the points dropped on loading are left out with them.

mod common;
use common::{run, s};
use lasermix::input::formats::kitti;
use std::path::Path;

fn tiny() -> std::path::PathBuf {
    common::fixture("semantickitti-tiny")
}

fn mix(root: &Path, out: &Path, extra: &[&str]) -> (i32, String) {
    let args = ["mix", s(root), "--out", s(out), "--quiet"];
    let (code, _, err) = run(&[&args[..], extra].concat());
    (code, err)
}

#[test]
fn a_labeled_scan_without_labels_an_empty_pairs_file_and_an_unused_n_are_said() {
    let d = tempfile::tempdir().unwrap();
    let root = d.path().join("data");
    common::copy_tree(&tiny(), &root);
    std::fs::remove_file(root.join("sequences/00/labels/000001.label")).unwrap();
    let pairs = d.path().join("pairs.txt");
    std::fs::write(&pairs, "00/000000 00/000001 3\n00/000002 00/000001\n").unwrap();
    let (code, err) = mix(&root, &d.path().join("a"), &["--pairs", s(&pairs)]);
    assert_eq!(code, 0, "{err}");
    assert!(
        err.contains("1 scans of the pairs have no label file (first: 00/000001)"),
        "{err}"
    );
    let (code, err) = mix(
        &root,
        &d.path().join("b"),
        &["--pairs", s(&pairs), "--strategy", "mixup"],
    );
    assert_eq!(code, 0, "{err}");
    assert!(
        err.contains("the N of its 1 pairs that give one is unused: --strategy mixup"),
        "{err}"
    );
    let empty = d.path().join("empty.txt");
    std::fs::write(&empty, "# no pairs\n").unwrap();
    let (code, err) = mix(&root, &d.path().join("c"), &["--pairs", s(&empty)]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("lists no pairs"), "{err}");
    assert!(!d.path().join("c").exists());
}

#[test]
fn polarmix_classes_and_cache_areas_beyond_the_data_are_refused() {
    let d = tempfile::tempdir().unwrap();
    let pairs = d.path().join("pairs.txt");
    std::fs::write(&pairs, "00/000000 00/000001\n").unwrap();
    let args = ["--pairs", s(&pairs), "--strategy", "polarmix"];
    let (code, err) = mix(
        &tiny(),
        &d.path().join("p"),
        &[&args[..], &["--polarmix-classes", "1,99"]].concat(),
    );
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("--polarmix-classes 99: the classes of") && err.contains("are 1 to 19"),
        "{err}"
    );
    // refused before OUT is made (and locked): nothing is left behind
    assert!(!d.path().join("p").exists());
    let cache = d.path().join("cache");
    let (code, _, err) = run(&[
        "convert",
        s(&tiny()),
        "--out",
        s(&cache),
        "--range",
        "8x64",
        "--no-voxel",
        "--quiet",
    ]);
    assert_eq!(code, 0, "{err}");
    let out = d.path().join("m");
    let cache_mix = |extra: &[&str]| {
        let args = [
            "mix",
            "--cache",
            s(&cache),
            "--pairs",
            s(&pairs),
            "--out",
            s(&out),
        ];
        run(&[&args[..], extra].concat())
    };
    let (code, _, err) = cache_mix(&["--areas", "9"]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("9 areas do not fit the 8 rows"), "{err}");
    let (code, _, err) = cache_mix(&["--strategy", "lasermix-grid", "--azimuth-areas", "65"]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("more sectors than the 64 columns"), "{err}");
    let (code, _, err) = cache_mix(&["--areas", "8"]);
    assert_eq!(code, 0, "{err}");
}

/// B's point 0 is moved to the origin, where loading drops it: its pseudo-label file still holds
/// one label per point of the file (as `eval --write-predictions` writes one), and the label of
/// the dropped point (40) is left out with it, so every B point of the output carries 81. A file
/// of one label per point kept is refused, naming the file's count.
#[test]
fn pseudo_labels_hold_every_point_of_the_file() {
    let d = tempfile::tempdir().unwrap();
    let root = d.path().join("data");
    common::copy_tree(&tiny(), &root);
    let bin = root.join("sequences/00/velodyne/000001.bin");
    let mut bytes = std::fs::read(&bin).unwrap();
    bytes[..12].fill(0);
    std::fs::write(&bin, &bytes).unwrap();
    let in_file = bytes.len() / 16;
    let pseudo = d.path().join("pseudo");
    let path = pseudo.join("sequences/00/predictions/000001.label");
    let mut labels = vec![81u32; in_file];
    labels[0] = 40;
    kitti::write_label(&path, &labels).unwrap();
    std::fs::write(d.path().join("l.txt"), "00/000000\n").unwrap();
    std::fs::write(d.path().join("u.txt"), "00/000001\n").unwrap();
    let (l, u) = (d.path().join("l.txt"), d.path().join("u.txt"));
    let lists = [
        "--labeled",
        s(&l),
        "--unlabeled",
        s(&u),
        "--pseudo-labels",
        s(&pseudo),
        "--strategy",
        "mix3d",
    ];
    let out = d.path().join("out");
    let (code, err) = mix(&root, &out, &lists);
    assert_eq!(code, 0, "{err}");
    // mix3d: output 1 is A's points, then B's kept ones
    let a = kitti::read_bin(&root.join("sequences/00/velodyne/000000.bin")).unwrap();
    let o = kitti::read_label(
        &out.join("sequences/00/labels/000000.label"),
        a.len() + in_file - 1,
    )
    .unwrap();
    assert!(
        o[a.len()..].iter().all(|&l| l == 81),
        "the dropped point's 40 is left out"
    );
    kitti::write_label(&path, &labels[1..]).unwrap();
    let (code, err) = mix(&root, &d.path().join("out2"), &lists);
    assert_eq!(code, 1, "{err}");
    assert!(
        err.contains(&format!(
            "holds {} labels but its scan has {in_file} points",
            in_file - 1
        )),
        "{err}"
    );
}

/// The messages of the trial: a missing list names its option, an empty one is worded alike for
/// both lists, `--cache` of a folder that is no cache says so, and a scan that is not there shows
/// the ids the input has, in both modes.
#[test]
fn lists_caches_and_missing_scans_are_named() {
    let d = tempfile::tempdir().unwrap();
    let (l, u, empty) = (
        d.path().join("l.txt"),
        d.path().join("u.txt"),
        d.path().join("empty.txt"),
    );
    std::fs::write(&l, "00/000000\n").unwrap();
    std::fs::write(&u, "00/000001\n").unwrap();
    std::fs::write(&empty, "").unwrap();
    let out = d.path().join("out");
    let missing = d.path().join("none.txt");
    for (labeled, unlabeled, needle) in [
        (&missing, &u, "--labeled: "),
        (&l, &missing, "--unlabeled: "),
        (&empty, &u, "--labeled "),
        (&l, &empty, "--unlabeled "),
    ] {
        let lists = ["--labeled", s(labeled), "--unlabeled", s(unlabeled)];
        let (code, err) = mix(&tiny(), &out, &lists);
        assert_eq!(code, 2, "{err}");
        assert!(err.contains(needle), "{needle}: {err}");
    }
    let folder = d.path().join("not-a-cache");
    std::fs::create_dir(&folder).unwrap();
    let (code, _, err) = run(&[
        "mix",
        "--cache",
        s(&folder),
        "--pairs",
        s(&l),
        "--out",
        s(&out),
    ]);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("not a lasermix cache (no manifest.json"),
        "{err}"
    );
    // a pair naming a scan the input lacks: the same words in points and cache mode
    let pairs = d.path().join("pairs.txt");
    std::fs::write(&pairs, "00/000000 zz/1\n00/000000 00/000001\n").unwrap();
    let (code, err) = mix(&tiny(), &d.path().join("p"), &["--pairs", s(&pairs)]);
    assert_eq!(code, 1, "{err}");
    assert!(
        err.contains("pair 0 (00/000000 zz/1): scan zz/1 is not in")
            && err.contains("(its ids look like 00/000000)"),
        "{err}"
    );
    let (cache, c_out) = (d.path().join("cache"), d.path().join("c"));
    let (code, _, err) = run(&[
        "convert",
        s(&tiny()),
        "--out",
        s(&cache),
        "--no-voxel",
        "--quiet",
    ]);
    assert_eq!(code, 0, "{err}");
    let args = [
        "mix",
        "--cache",
        s(&cache),
        "--pairs",
        s(&pairs),
        "--out",
        s(&c_out),
    ];
    let (code, _, err) = run(&args);
    assert_eq!(code, 1, "{err}");
    assert!(
        err.contains("pair 0 (00/000000 zz/1): scan zz/1 is not in")
            && err.contains("(its ids look like 00/000000)"),
        "{err}"
    );
}

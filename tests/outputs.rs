//! Issue 11, "nothing lost, nothing silently wrong": where the writing commands may write. An
//! output that overlaps an input is refused before anything is written; a non-empty output is
//! refused unless `--overwrite`, which removes only lasermix's own previous outputs; a cache of
//! other parameters is refused; a missing `--pseudo-labels` and a read-only `--out` fail up front.

mod common;
use common::{copy_tree, fixture, run, s, tree_bytes};
use std::path::Path;

const KITTI: &str = "semantickitti-tiny";

fn dataset(t: &Path) -> std::path::PathBuf {
    let d = t.join("data");
    copy_tree(&fixture(KITTI), &d);
    d
}

fn pairs(t: &Path) -> std::path::PathBuf {
    let p = t.join("pairs.txt");
    std::fs::write(&p, "00/000000 01/000001\n").unwrap();
    p
}

fn refused(args: &[&str], needle: &str) {
    let (code, out, err) = run(args);
    assert_eq!(code, 2, "lasermix {args:?} was not refused: {out}{err}");
    assert!(
        err.contains(needle),
        "lasermix {args:?}: {err:?} does not say {needle:?}"
    );
}

#[test]
fn mix_into_its_own_input_is_refused_and_writes_nothing() {
    let t = tempfile::tempdir().unwrap();
    let d = dataset(t.path());
    let p = pairs(t.path());
    let before = tree_bytes(&d);
    std::os::unix::fs::symlink(&d, t.path().join("link")).unwrap();
    for out in [
        d.clone(),
        d.join("mixed"),
        t.path().to_path_buf(),
        t.path().join("link"),
        t.path().join("link/sequences/new"),
    ] {
        for extra in [None, Some("--overwrite")] {
            let mut args = vec!["mix", s(&d), "--out", s(&out), "--pairs", s(&p)];
            args.extend(extra);
            refused(&args, "input");
        }
        assert_eq!(
            tree_bytes(&d),
            before,
            "the input changed ({})",
            out.display()
        );
    }
    assert!(!d.join("mixed").exists() && !d.join("sequences/new").exists());
    assert!(!d.join("mix.jsonl").exists());
}

#[test]
fn convert_split_and_synth_do_not_write_over_an_input() {
    let t = tempfile::tempdir().unwrap();
    let d = dataset(t.path());
    let before = tree_bytes(&d);
    refused(
        &["convert", s(&d), "--out", s(&d.join("cache"))],
        "lies inside the input",
    );
    refused(&["split", "uniform", s(&d), "--out", s(&d)], "is the input");
    refused(
        &["split", "uniform", s(&d), "--out", s(t.path())],
        "contains the input",
    );
    // synth into a dataset (not its own earlier output) is refused, even with --overwrite
    refused(&["synth", "--out", s(&d)], "is not empty");
    std::fs::write(d.join("README"), b"mine").unwrap();
    refused(
        &["synth", "--out", s(&d), "--overwrite"],
        "README is not an output of lasermix synth",
    );
    std::fs::remove_file(d.join("README")).unwrap();
    assert_eq!(tree_bytes(&d), before);
}

#[test]
fn a_rerun_of_split_leaves_no_stale_lists() {
    let t = tempfile::tempdir().unwrap();
    let d = dataset(t.path());
    let out = t.path().join("splits");
    let args = |seed: &'static str, ratios: &'static str, more: &[&'static str]| {
        let mut v: Vec<String> = [
            "split",
            "uniform",
            s(&d),
            "--out",
            s(&out),
            "--subset",
            "all",
        ]
        .iter()
        .map(|x| x.to_string())
        .collect();
        v.extend(["--seed", seed, "--ratios", ratios].map(String::from));
        v.extend(more.iter().map(|x| x.to_string()));
        v
    };
    let call = |v: Vec<String>| run(&v.iter().map(String::as_str).collect::<Vec<_>>());
    assert_eq!(call(args("1205", "10,50", &[])).0, 0);
    let first = tree_bytes(&out);
    let (code, _, err) = call(args("7", "20", &[]));
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("--overwrite"), "{err}");
    assert_eq!(tree_bytes(&out), first, "a refused run changed the split");
    let (code, _, err) = call(args("7", "20", &["--overwrite"]));
    assert_eq!(code, 0, "{err}");
    let names: Vec<String> = tree_bytes(&out).into_keys().collect();
    assert!(
        names
            .iter()
            .all(|n| !n.contains("10pct") && !n.contains("50pct")),
        "stale lists: {names:?}"
    );
    assert!(names.iter().any(|n| n.contains("20pct")));
    // a file that is not the split's own is named and kept, and nothing is removed
    std::fs::write(out.join("notes.md"), b"mine").unwrap();
    let kept = tree_bytes(&out);
    refused(
        &args("7", "20", &["--overwrite"])
            .iter()
            .map(String::as_str)
            .collect::<Vec<_>>(),
        "notes.md is not an output",
    );
    assert_eq!(tree_bytes(&out), kept);
}

#[test]
fn a_rerun_of_mix_is_refused_unless_overwrite_which_leaves_no_stale_outputs() {
    let t = tempfile::tempdir().unwrap();
    let d = dataset(t.path());
    let out = t.path().join("mix");
    let two = t.path().join("two.txt");
    std::fs::write(&two, "00/000000 01/000001\n00/000002 01/000000\n").unwrap();
    let one = pairs(t.path());
    assert_eq!(
        run(&[
            "mix",
            s(&d),
            "--out",
            s(&out),
            "--pairs",
            s(&two),
            "--preview",
            "2"
        ])
        .0,
        0
    );
    let first = tree_bytes(&out);
    assert!(first.contains_key("sequences/00/velodyne/000003.bin"));
    refused(
        &["mix", s(&d), "--out", s(&out), "--pairs", s(&one)],
        "pass --overwrite",
    );
    assert_eq!(tree_bytes(&out), first);
    // an interrupted run (no mix.jsonl) is refused the same way, with the same advice
    std::fs::remove_file(out.join("mix.jsonl")).unwrap();
    refused(
        &["mix", s(&d), "--out", s(&out), "--pairs", s(&one)],
        "pass --overwrite",
    );
    let (code, _, err) = run(&[
        "mix",
        s(&d),
        "--out",
        s(&out),
        "--pairs",
        s(&one),
        "--overwrite",
    ]);
    assert_eq!(code, 0, "{err}");
    let now = tree_bytes(&out);
    assert!(
        !now.contains_key("sequences/00/velodyne/000003.bin"),
        "a stale output survived"
    );
    assert!(
        !now.keys().any(|k| k.starts_with("preview/")),
        "stale previews survived"
    );
    assert!(now.contains_key("sequences/00/velodyne/000001.bin"));
    assert_eq!(
        std::str::from_utf8(&now["mix.jsonl"])
            .unwrap()
            .lines()
            .count(),
        2
    );
}

#[test]
fn synth_reruns_need_overwrite_and_replace_the_layout() {
    let t = tempfile::tempdir().unwrap();
    let out = t.path().join("synth");
    let base = [
        "synth",
        "--out",
        s(&out),
        "--sequences",
        "2",
        "--scans-per-sequence",
        "2",
        "--columns",
        "16",
    ];
    assert_eq!(run(&base).0, 0);
    let first = tree_bytes(&out);
    let mut one = base.to_vec();
    one[4] = "1";
    refused(&one, "--overwrite");
    assert_eq!(tree_bytes(&out), first);
    one.push("--overwrite");
    assert_eq!(run(&one).0, 0);
    assert!(
        !out.join("sequences/01").exists(),
        "sequence 01 of the first run survived"
    );
}

#[test]
fn convert_resumes_its_own_cache_and_refuses_other_parameters() {
    let t = tempfile::tempdir().unwrap();
    let d = dataset(t.path());
    let cache = t.path().join("cache");
    let c = s(&cache);
    assert_eq!(run(&["convert", s(&d), "--out", c, "--no-voxel"]).0, 0);
    let (code, out, err) = run(&["convert", s(&d), "--out", c, "--no-voxel", "--json"]);
    assert_eq!(code, 0, "a rerun with the same parameters resumes: {err}");
    assert!(out.contains("\"done\": 0"), "{out}");
    let first = tree_bytes(&cache);
    refused(
        &[
            "convert",
            s(&d),
            "--out",
            c,
            "--range",
            "32x512",
            "--no-voxel",
        ],
        "other parameters",
    );
    assert_eq!(tree_bytes(&cache), first, "a refused run changed the cache");
    // shards of the same parameters share a cache
    assert_eq!(
        run(&["convert", s(&d), "--out", c, "--no-voxel", "--shard", "0/2"]).0,
        0
    );
    let (code, _, err) = run(&[
        "convert",
        s(&d),
        "--out",
        c,
        "--range",
        "32x512",
        "--no-voxel",
        "--overwrite",
    ]);
    assert_eq!(code, 0, "{err}");
    assert!(!cache.join("manifest.shard-0-of-2.json").exists());
    let m: serde_json::Value =
        serde_json::from_slice(&std::fs::read(cache.join("manifest.json")).unwrap()).unwrap();
    assert_eq!(m["params"]["range"]["height"], 32);
    // what is not the cache's is never removed: files beside it, unmarked folders under scans/
    std::fs::write(cache.join("notes.md"), b"mine").unwrap();
    std::fs::create_dir_all(cache.join("scans/mine")).unwrap();
    std::fs::write(cache.join("scans/mine/a.npy"), b"mine").unwrap();
    let (code, _, err) = run(&["convert", s(&d), "--out", c, "--no-voxel", "--overwrite"]);
    assert_eq!(code, 0, "{err}");
    assert!(cache.join("notes.md").is_file() && cache.join("scans/mine/a.npy").is_file());
    let m: serde_json::Value =
        serde_json::from_slice(&std::fs::read(cache.join("manifest.json")).unwrap()).unwrap();
    assert_eq!(m["params"]["range"]["height"], 64);
}

#[test]
fn missing_pseudo_labels_and_a_read_only_out_fail_up_front() {
    let t = tempfile::tempdir().unwrap();
    let d = dataset(t.path());
    let p = pairs(t.path());
    let out = t.path().join("mix");
    refused(
        &[
            "mix",
            s(&d),
            "--out",
            s(&out),
            "--pairs",
            s(&p),
            "--pseudo-labels",
            s(&t.path().join("nope")),
        ],
        "--pseudo-labels",
    );
    assert!(!out.exists(), "the refused run created its output");
    let ro = t.path().join("ro");
    std::fs::create_dir(&ro).unwrap();
    use std::os::unix::fs::PermissionsExt;
    std::fs::set_permissions(&ro, std::fs::Permissions::from_mode(0o555)).unwrap();
    // as root a read-only folder is writable; /proc refuses new folders to everyone
    let ro = if std::fs::write(ro.join("probe"), b"").is_ok() {
        Path::new("/proc/lasermix-read-only-out").to_path_buf()
    } else {
        ro
    };
    let (code, out_text, err) = run(&["mix", s(&d), "--out", s(&ro), "--pairs", s(&p)]);
    assert_eq!(code, 2, "{out_text}{err}");
    assert!(
        !err.contains("pair 0"),
        "failed per pair, not up front: {err}"
    );
    assert_eq!(err.lines().count(), 1, "{err}");
    let (code, _, err) = run(&["convert", s(&d), "--out", s(&ro.join("cache"))]);
    assert_eq!(code, 2);
    assert!(
        !err.contains("scan "),
        "failed per scan, not up front: {err}"
    );
}

#[test]
fn demo_runs_twice_into_its_own_folder() {
    let t = tempfile::tempdir().unwrap();
    let out = t.path().join("demo-out");
    for _ in 0..2 {
        let (code, _, err) = run(&["demo", "--out", s(&out), "--scans-per-sequence", "5"]);
        assert_eq!(code, 0, "{err}");
    }
    assert!(out.join("mix/mix.jsonl").is_file());
}

/// `mix --overwrite` into a folder holding a convert cache, or a manifest of one's own: refused,
/// naming the file, and nothing removed. Before, mix took the cache's manifest, marked scan
/// folders and previews for those of `mix --cache` and removed them (trial of 2026-12-24).
/// A `mix --cache` output, rerun with `--overwrite`, is still replaced.
#[test]
fn mix_overwrite_leaves_a_convert_cache_alone() {
    let t = tempfile::tempdir().unwrap();
    let data = dataset(t.path());
    let cache = t.path().join("cache");
    let (code, _, err) = run(&[
        "convert",
        s(&data),
        "--out",
        s(&cache),
        "--preview",
        "1",
        "--quiet",
    ]);
    assert_eq!(code, 0, "{err}");
    let before = tree_bytes(&cache);
    let p = pairs(t.path());
    let (code, _, err) = run(&[
        "mix",
        s(&data),
        "--pairs",
        s(&p),
        "--out",
        s(&cache),
        "--overwrite",
    ]);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("is not an output of lasermix mix; nothing was removed"),
        "{err}"
    );
    assert_eq!(tree_bytes(&cache), before, "the cache was touched");
    let mine = t.path().join("mine");
    std::fs::create_dir(&mine).unwrap();
    std::fs::write(mine.join("manifest.json"), b"{\"mine\": 1}").unwrap();
    let (code, _, err) = run(&[
        "mix",
        s(&data),
        "--pairs",
        s(&p),
        "--out",
        s(&mine),
        "--overwrite",
    ]);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("manifest.json is not an output of lasermix mix"),
        "{err}"
    );
    assert!(mine.join("manifest.json").is_file());
    // mix --cache's own output is replaced by its rerun
    let ids = lasermix::output::cache::reader::Cache::open(&cache).unwrap();
    let ids: Vec<String> = ids.manifest().scans.iter().map(|e| e.id.clone()).collect();
    std::fs::write(&p, format!("{} {}\n", ids[0], ids[1])).unwrap();
    let out = t.path().join("mixed");
    for extra in [&[][..], &["--overwrite"]] {
        let mut args = vec![
            "mix",
            "--cache",
            s(&cache),
            "--pairs",
            s(&p),
            "--out",
            s(&out),
            "--quiet",
        ];
        args.extend(extra);
        let (code, _, err) = run(&args);
        assert_eq!(code, 0, "{extra:?}: {err}");
    }
}

//! Issue 11, "nothing lost, nothing silently wrong", for the cache: one writer per cache (or per
//! shard), a scan counted done only when every array is there with its recorded size, changed
//! inputs redone, and a subset run keeping the other scans in the manifest.

mod common;
use common::{copy_tree, fixture, run, s};
use lasermix::core::kind::Kind;
use std::path::Path;
use std::process::Command;

fn convert_json(args: &[&str]) -> serde_json::Value {
    let mut all = vec!["convert"];
    all.extend_from_slice(args);
    all.push("--json");
    let (code, out, err) = run(&all);
    assert_eq!(code, 0, "lasermix {all:?}: {err}");
    serde_json::from_str(&out).unwrap_or_else(|e| panic!("not JSON ({e}): {out}"))
}

fn counts(v: &serde_json::Value) -> (u64, u64, u64) {
    (
        v["done"].as_u64().unwrap(),
        v["skipped"].as_u64().unwrap(),
        v["failed"].as_u64().unwrap(),
    )
}

/// A copy of the tiny SemanticKITTI fixture (two sequences of 3 scans) and a cache of it.
fn converted(verify: bool) -> (tempfile::TempDir, std::path::PathBuf, std::path::PathBuf) {
    let t = tempfile::tempdir().unwrap();
    let root = t.path().join("kitti");
    copy_tree(&fixture("semantickitti-tiny"), &root);
    let cache = t.path().join("cache");
    let mut args = vec![s(&root), "--out", s(&cache)];
    if verify {
        args.push("--verify");
    }
    let v = convert_json(&args);
    assert_eq!(counts(&v), (6, 0, 0));
    (t, root, cache)
}

#[test]
fn a_second_writer_is_refused_naming_the_holder() {
    let data = common::synth(Kind::SemanticKitti, 1, 300, Some(256), 5);
    let d = tempfile::tempdir().unwrap();
    let cache = d.path().join("cache");
    let bin = assert_cmd::cargo::cargo_bin("lasermix");
    let mut first = Command::new(&bin)
        .args(["convert", s(data.path()), "--out", s(&cache)])
        .args(["--jobs", "1", "--quiet"])
        .spawn()
        .unwrap();
    let lock = cache.join(".lasermix.lock");
    let holder = format!("pid {}@", first.id());
    let start = std::time::Instant::now();
    while !std::fs::read_to_string(&lock).is_ok_and(|t| t.contains(&holder))
        && start.elapsed().as_secs() < 60
    {
        std::thread::sleep(std::time::Duration::from_millis(2));
    }
    let second = run(&["convert", s(data.path()), "--out", s(&cache), "--quiet"]);
    let shard = run(&[
        "convert",
        s(data.path()),
        "--out",
        s(&cache),
        "--shard",
        "0/2",
        "--quiet",
    ]);
    let still_running = first.try_wait().unwrap().is_none();
    first.kill().unwrap();
    first.wait().unwrap();
    assert!(still_running, "the first run ended before the second began");
    assert_eq!(second.0, 2, "a second writer must be refused: {second:?}");
    assert!(
        second.2.contains(&holder) && second.2.contains("since"),
        "the refusal names the holder: {}",
        second.2
    );
    assert_eq!(shard.0, 2, "a shard must be refused too: {shard:?}");
    assert!(shard.2.contains(&holder), "{}", shard.2);
    // the lock died with its holder: a rerun goes on and finishes the cache
    let v = convert_json(&[s(data.path()), "--out", s(&cache), "--quiet"]);
    assert_eq!(v["failed"], 0);
    assert_eq!(
        v["done"].as_u64().unwrap() + v["skipped"].as_u64().unwrap(),
        300
    );
}

#[test]
fn shards_share_a_folder_and_keep_each_others_temporaries() {
    let root = fixture("semantickitti-tiny");
    let d = tempfile::tempdir().unwrap();
    let cache = d.path().join("cache");
    std::fs::create_dir_all(&cache).unwrap();
    let other_tmp = cache.join(".manifest.shard-1-of-2.json.AbC123.lasermix.tmp");
    std::fs::write(&other_tmp, b"shard 1 writing").unwrap();
    // shard 1/2 holds its lock (as a live run would) while shard 0/2 converts
    let held = lasermix::output::lock::lock(&cache, Some((1, 2))).unwrap();
    let v = convert_json(&[s(&root), "--out", s(&cache), "--shard", "0/2"]);
    assert_eq!(counts(&v), (3, 0, 0));
    assert!(other_tmp.exists(), "another shard's temporary was removed");
    let (code, _, err) = run(&["convert", s(&root), "--out", s(&cache), "--shard", "1/2"]);
    assert_eq!(code, 2, "the same shard twice is refused");
    assert!(err.contains("shard 1/2"), "{err}");
    drop(held);
    convert_json(&[s(&root), "--out", s(&cache), "--shard", "1/2"]);
    let (code, _, err) = run(&["merge", s(&cache)]);
    assert_eq!(code, 0, "{err}");
}

#[test]
fn missing_or_truncated_arrays_are_redone() {
    let (_t, root, cache) = converted(false);
    let range = cache.join("scans/00/000000/range.npy");
    let whole = std::fs::read(&range).unwrap();
    std::fs::OpenOptions::new()
        .write(true)
        .open(&range)
        .unwrap()
        .set_len(whole.len() as u64 / 2)
        .unwrap();
    std::fs::remove_file(cache.join("scans/01/000001/voxel_label.npy")).unwrap();
    let v = convert_json(&[s(&root), "--out", s(&cache)]);
    assert_eq!(counts(&v), (2, 4, 0), "{v}");
    assert_eq!(std::fs::read(&range).unwrap(), whole);
    assert!(cache.join("scans/01/000001/voxel_label.npy").is_file());
    let v = convert_json(&[s(&root), "--out", s(&cache)]);
    assert_eq!(counts(&v), (0, 6, 0));
}

#[test]
fn replaced_sources_are_redone() {
    let (_t, root, cache) = converted(false);
    let bin = root.join("sequences/00/velodyne/000001.bin");
    let range = cache.join("scans/00/000001/range.npy");
    let before = std::fs::read(&range).unwrap();
    let mut points = std::fs::read(&bin).unwrap();
    for b in points.iter_mut().step_by(16) {
        *b ^= 0x80; // a low bit of every x
    }
    std::fs::remove_file(&bin).unwrap();
    std::fs::write(&bin, &points).unwrap();
    // the same labels written again: a new modification time
    let label = root.join("sequences/01/labels/000000.label");
    std::fs::write(&label, std::fs::read(&label).unwrap()).unwrap();
    let v = convert_json(&[s(&root), "--out", s(&cache)]);
    assert_eq!(counts(&v), (2, 4, 0), "{v}");
    assert_ne!(
        std::fs::read(&range).unwrap(),
        before,
        "the new points are in"
    );
}

#[test]
fn verify_finds_changes_that_keep_size_and_mtime() {
    let (_t, root, cache) = converted(true);
    let bin = root.join("sequences/01/velodyne/000002.bin");
    let mtime = std::fs::metadata(&bin).unwrap().modified().unwrap();
    let mut bytes = std::fs::read(&bin).unwrap();
    bytes[5] ^= 0x40;
    std::fs::write(&bin, &bytes).unwrap();
    std::fs::File::options()
        .write(true)
        .open(&bin)
        .unwrap()
        .set_modified(mtime)
        .unwrap();
    let v = convert_json(&[s(&root), "--out", s(&cache)]);
    assert_eq!(counts(&v), (0, 6, 0), "size and mtime alone cannot see it");
    let v = convert_json(&[s(&root), "--out", s(&cache), "--verify"]);
    assert_eq!(counts(&v), (1, 5, 0), "{v}");
}

fn manifest_ids(cache: &Path) -> Vec<String> {
    let m = lasermix::output::cache::manifest::read_manifest(&cache.join("manifest.json")).unwrap();
    m.scans.into_iter().map(|e| e.id).collect()
}

#[test]
fn a_subset_run_keeps_the_other_scans_in_the_manifest() {
    let root = fixture("semantickitti-tiny");
    let d = tempfile::tempdir().unwrap();
    let (parts, whole) = (d.path().join("parts"), d.path().join("whole"));
    convert_json(&[s(&root), "--out", s(&parts), "--sequences", "00"]);
    assert_eq!(manifest_ids(&parts).len(), 3);
    // the same root spelled another way (a trailing slash, as a shell's completion writes it)
    let slash = format!("{}/", s(&root));
    convert_json(&[&slash, "--out", s(&parts), "--sequences", "01"]);
    assert_eq!(
        manifest_ids(&parts),
        [
            "00/000000",
            "00/000001",
            "00/000002",
            "01/000000",
            "01/000001",
            "01/000002"
        ]
    );
    convert_json(&[s(&root), "--out", s(&whole)]);
    assert_eq!(
        std::fs::read(parts.join("manifest.json")).unwrap(),
        std::fs::read(whole.join("manifest.json")).unwrap(),
        "two subset runs make the manifest of one run"
    );
    // a run from another root with the same parameters starts the manifest afresh, and says so
    let other = d.path().join("other");
    copy_tree(&root, &other);
    let (code, _, err) = run(&[
        "convert",
        s(&other),
        "--out",
        s(&parts),
        "--sequences",
        "01",
    ]);
    assert_eq!(code, 0, "{err}");
    assert!(
        err.contains("another dataset root") && err.contains("its 3 scans"),
        "{err}"
    );
    assert_eq!(manifest_ids(&parts).len(), 3);
    // other parameters are refused into this cache; with --overwrite they start the manifest
    // afresh: it lists only what they made
    let (code, _, err) = run(&["convert", s(&root), "--out", s(&parts), "--no-voxel"]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("other parameters"), "{err}");
    convert_json(&[
        s(&root),
        "--out",
        s(&parts),
        "--sequences",
        "01",
        "--no-voxel",
        "--overwrite",
    ]);
    assert_eq!(manifest_ids(&parts).len(), 3);
}

/// A dataset under a path that is not UTF-8 converts, and a rerun finds its scans done: the
/// sources are stamped by their paths, not by their text (before, every scan failed with "No such
/// file or directory" on the path's lossy text, though `info` and `stats` read it).
#[test]
fn a_dataset_under_a_non_utf8_path_converts_and_resumes() {
    use std::os::unix::ffi::OsStrExt;
    let d = tempfile::tempdir().unwrap();
    let root = d
        .path()
        .join(std::ffi::OsStr::from_bytes(b"bad\xff\xfename"));
    copy_tree(&fixture("semantickitti-tiny"), &root);
    let cache = d.path().join("cache");
    let out = common::lasermix()
        .arg("convert")
        .arg(&root)
        .args(["--out", s(&cache), "--json"])
        .output()
        .unwrap();
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(
        (v["done"].as_u64(), v["failed"].as_u64()),
        (Some(6), Some(0)),
        "{v}"
    );
    let again = common::lasermix()
        .arg("convert")
        .arg(&root)
        .args(["--out", s(&cache), "--json"])
        .output()
        .unwrap();
    let v: serde_json::Value = serde_json::from_slice(&again.stdout).unwrap();
    assert_eq!(v["skipped"].as_u64(), Some(6), "{v}");
}

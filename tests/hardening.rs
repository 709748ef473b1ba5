//! Issue 11, "nothing lost, nothing silently wrong": each test failed on the code before its fix.

mod common;

use common::{copy_tree, fails_limited, fixture, run, s};
use std::ffi::{OsStr, OsString};
use std::os::unix::ffi::OsStrExt;
use std::path::{Path, PathBuf};

fn kitti_copy() -> tempfile::TempDir {
    let dir = tempfile::tempdir().unwrap();
    copy_tree(&fixture("semantickitti-tiny"), dir.path());
    dir
}

/// Runs the binary with OS-string arguments; returns (exit code, stdout, stderr).
fn run_os(args: &[&OsStr]) -> (i32, String, String) {
    let out = common::lasermix().args(args).output().expect("runs");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

fn mix_records(out: &Path) -> Vec<serde_json::Value> {
    std::fs::read_to_string(out.join("mix.jsonl"))
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect()
}

/// Case 11: a pair whose scan is missing fails alone (exit 1, reported); every later pair keeps
/// its number, its output ids and its bytes.
#[test]
fn a_missing_scan_in_pairs_renumbers_nothing() {
    let root = fixture("semantickitti-tiny");
    let d = tempfile::tempdir().unwrap();
    let good = d.path().join("good.txt");
    let holey = d.path().join("holey.txt");
    std::fs::write(
        &good,
        "00/000000 00/000001\n00/000002 01/000000\n01/000001 01/000002\n",
    )
    .unwrap();
    std::fs::write(
        &holey,
        "00/000000 00/000001\n# a comment\n00/000002 99/999999\n01/000001 01/000002\n",
    )
    .unwrap();
    let (o_good, o_holey) = (d.path().join("good"), d.path().join("holey"));
    let (code, _, err) = run(&["mix", s(&root), "--pairs", s(&good), "--out", s(&o_good)]);
    assert_eq!(code, 0, "{err}");
    let (code, _, err) = run(&["mix", s(&root), "--pairs", s(&holey), "--out", s(&o_holey)]);
    assert_eq!(code, 1, "one pair failed: {err}");
    assert!(
        err.contains("pair 1 (00/000002 99/999999): scan 99/999999 is not in"),
        "{err}"
    );
    let seq = |o: &Path, f: &str| std::fs::read(o.join("sequences/00").join(f)).unwrap();
    for f in [
        "velodyne/000000.bin",
        "velodyne/000004.bin",
        "velodyne/000005.bin",
        "labels/000005.label",
    ] {
        assert_eq!(seq(&o_good, f), seq(&o_holey, f), "{f}");
    }
    assert!(!o_holey.join("sequences/00/velodyne/000002.bin").exists());
    let (rg, rh) = (mix_records(&o_good), mix_records(&o_holey));
    assert_eq!(rh.len(), 4);
    assert_eq!(rh[2], rg[4]);
    assert_eq!(rh[3], rg[5]);
    assert_eq!(rh[2]["pair"], 2);
    assert_eq!(rh[2]["output"], "000004");
}

/// UX: a UTF-8 byte-order mark at the start of a list file is not part of its first entry.
#[test]
fn a_bom_at_the_start_of_a_list_is_ignored() {
    let root = fixture("semantickitti-tiny");
    let d = tempfile::tempdir().unwrap();
    let pairs = d.path().join("pairs.txt");
    std::fs::write(&pairs, "\u{feff}00/000000 00/000001 3\n").unwrap();
    let out = d.path().join("out");
    let (code, _, err) = run(&["mix", s(&root), "--pairs", s(&pairs), "--out", s(&out)]);
    assert_eq!(code, 0, "{err}");
    assert_eq!(mix_records(&out)[0]["a"], "00/000000");
}

/// Case 16: a NaN intensity names the intensity, at the point's index in the file.
#[test]
fn nan_intensity_names_the_intensity_field() {
    let d = kitti_copy();
    let bin = d.path().join("sequences/00/velodyne/000000.bin");
    let mut bytes = std::fs::read(&bin).unwrap();
    bytes[16 * 5 + 12..16 * 5 + 16].copy_from_slice(&f32::NAN.to_le_bytes());
    std::fs::write(&bin, bytes).unwrap();
    let (code, _, err) = run(&["info", s(d.path())]);
    assert_ne!(code, 0);
    assert!(err.contains("point 5 has a non-finite intensity"), "{err}");
}

/// Case 8: a range image over the per-scan budget is refused before the dataset is opened,
/// naming the option and the limit; the budget can be raised.
#[test]
fn range_images_over_the_scan_budget_are_refused() {
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("cache");
    let missing = d.path().join("no-such-dataset");
    let l = fails_limited(
        &[
            "convert",
            s(&missing),
            "--out",
            s(&out),
            "--range",
            "100000x100000",
        ],
        2,
        "",
    );
    assert!(
        l.stderr.contains("--range") || l.stderr.contains("HxW"),
        "{l:?}"
    );
    let l = fails_limited(
        &[
            "convert",
            s(&missing),
            "--out",
            s(&out),
            "--range",
            "65536x65536",
        ],
        2,
        "over the budget of 1073741824 bytes",
    );
    assert!(l.stderr.contains("--max-scan-bytes"), "{l:?}");
    assert!(
        !l.stderr.contains("no-such-dataset"),
        "refused before opening: {l:?}"
    );
    fails_limited(
        &[
            "convert",
            s(&missing),
            "--out",
            s(&out),
            "--range",
            "64x2048",
            "--max-scan-bytes",
            "1M",
        ],
        2,
        "over the budget of 1048576 bytes",
    );
    // the preset fits the default, and a raised budget lets a large image through
    let root = fixture("semantickitti-tiny");
    let (code, _, err) = run(&[
        "convert",
        s(&root),
        "--out",
        s(&out),
        "--range",
        "64x2048",
        "--no-voxel",
    ]);
    assert_eq!(code, 0, "{err}");
    fails_limited(
        &[
            "convert",
            s(&root),
            "--out",
            s(&out),
            "--max-scan-bytes",
            "1x",
        ],
        2,
        "--max-scan-bytes",
    );
}

/// Case 9: a ratio with more than 6 decimals is refused with the rule.
#[test]
fn ratios_with_more_than_six_decimals_are_refused_with_the_rule() {
    let root = fixture("semantickitti-tiny");
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("splits");
    let (code, _, err) = run(&[
        "split",
        "uniform",
        s(&root),
        "--subset",
        "all",
        "--out",
        s(&out),
        "--ratios",
        "33.333333333333",
    ]);
    assert_eq!(code, 2);
    assert!(err.contains("at most 6 decimals"), "{err}");
    let v = common::json(&[
        "split",
        "uniform",
        s(&root),
        "--subset",
        "all",
        "--out",
        s(&out),
        "--ratios",
        "33.333333,50",
        "--json",
    ]);
    let text = v.to_string();
    // floor(6 · 33.333333 / 100) = 1, floor(6 · 50 / 100) = 3
    assert!(text.contains("33.333333"), "{text}");
    let l = std::fs::read_to_string(out.join("semantickitti_33.333333pct.txt")).unwrap();
    assert_eq!(l.lines().count(), 1);
}

/// Case 7: every command that writes under `--out` takes a path that is not UTF-8, and prints it.
#[test]
fn a_non_utf8_out_works_for_every_command() {
    let d = tempfile::tempdir().unwrap();
    let odd = |name: &[u8]| -> PathBuf {
        let mut v = d.path().as_os_str().as_bytes().to_vec();
        v.push(b'/');
        v.extend_from_slice(name);
        PathBuf::from(OsString::from(std::ffi::OsStr::from_bytes(&v)))
    };
    let root = fixture("semantickitti-tiny");
    let o = |p: &Path| p.as_os_str().to_owned();
    let a = |x: &str| OsString::from(x);
    let check = |args: Vec<OsString>, wrote: &Path| {
        for json in [false, true] {
            let mut args = args.clone();
            if json {
                args.push(a("--json"));
                // the second run writes into the first one's output: the commands that refuse a
                // non-empty output (all but demo) are told to replace it
                let cmd: Vec<&str> = args.iter().take(2).filter_map(|x| x.to_str()).collect();
                if !matches!(cmd[..], ["demo", ..]) {
                    args.push(a("--overwrite"));
                }
            }
            let refs: Vec<&OsStr> = args.iter().map(|x| x.as_os_str()).collect();
            let (code, out, err) = run_os(&refs);
            assert_eq!(code, 0, "{args:?}: {err}");
            if !json {
                assert!(out.contains("out-"), "{args:?} prints the path: {out}");
            }
            if json {
                serde_json::from_str::<serde_json::Value>(&out)
                    .unwrap_or_else(|e| panic!("{args:?}: {e}: {out}"));
            }
            assert!(wrote.exists(), "{args:?}: {}", wrote.display());
        }
    };
    let synth = odd(b"out-synth-\xff");
    check(
        vec![
            a("synth"),
            a("--out"),
            o(&synth),
            a("--scans-per-sequence"),
            a("2"),
            a("--columns"),
            a("64"),
        ],
        &synth.join("sequences"),
    );
    let cache = odd(b"out-cache-\xff");
    check(
        vec![a("convert"), o(&root), a("--out"), o(&cache)],
        &cache.join("manifest.json"),
    );
    let splits = odd(b"out-split-\xff");
    check(
        vec![
            a("split"),
            a("uniform"),
            o(&root),
            a("--subset"),
            a("all"),
            a("--out"),
            o(&splits),
            a("--ratios"),
            a("50"),
        ],
        &splits.join("split.json"),
    );
    let imported = odd(b"out-import-\xff");
    check(
        vec![
            a("split"),
            a("import"),
            o(&root),
            o(&splits.join("semantickitti_50pct.txt")),
            a("--out"),
            o(&imported),
        ],
        &imported,
    );
    let pairs = d.path().join("pairs.txt");
    std::fs::write(&pairs, "00/000000 00/000001 3\n").unwrap();
    let mixed = odd(b"out-mix-\xff");
    check(
        vec![
            a("mix"),
            o(&root),
            a("--pairs"),
            o(&pairs),
            a("--out"),
            o(&mixed),
        ],
        &mixed.join("mix.jsonl"),
    );
    let mixed_cache = odd(b"out-mixcache-\xff");
    check(
        vec![
            a("mix"),
            a("--cache"),
            o(&cache),
            a("--pairs"),
            o(&pairs),
            a("--out"),
            o(&mixed_cache),
        ],
        &mixed_cache.join("mix.jsonl"),
    );
    let demo = odd(b"out-demo-\xff");
    let (code, out, err) = run_os(&[
        OsStr::new("demo"),
        OsStr::new("--out"),
        demo.as_os_str(),
        OsStr::new("--scans-per-sequence"),
        OsStr::new("5"),
    ]);
    assert_eq!(code, 0, "{err}");
    assert!(out.contains("out-demo-"), "{out}");
}

/// Case 20: `mix` resolves every pair against maps of the dataset built once, not once per pair
/// (≈10⁹ inserts for a 1 % SemanticKITTI split). The maps are counted where they are built
/// (`lists::maps_built`, per thread); resolving 1 pair or 60 pairs builds them once. Before the
/// fix mix resolved each entry of each pair on its own (`lists::resolve` per entry): 2 builds
/// per pair, 120 for 60 pairs.
#[test]
fn pairs_are_resolved_against_maps_built_once() {
    use lasermix::input::lists::{maps_built, resolve_pairs, Entry};
    let root = fixture("semantickitti-tiny");
    let ds = lasermix::input::dataset::Dataset::open(&root, &Default::default()).unwrap();
    let ids: Vec<String> = ds.scans.iter().map(|s| s.id.clone()).collect();
    assert!(ids.len() >= 2, "the fixture has several scans");
    let pairs: Vec<(Entry, Entry)> = (0..60)
        .map(|k| {
            let a = &ids[k % ids.len()];
            let b = &ids[(k * 7 + 1) % ids.len()];
            // both spellings users write: lasermix ids and LaserMix's KITTI paths
            let (seq, frame) = b.split_once('/').unwrap();
            (
                Entry::Id(a.clone()),
                lasermix::input::lists::parse_line(&format!(
                    "/dataset/sequences/train/{seq}/velodyne/{frame}.bin"
                )),
            )
        })
        .chain(std::iter::once((
            Entry::Id("99/000000".into()),
            Entry::Id(ids[0].clone()),
        )))
        .collect();
    for n in [1, pairs.len()] {
        let before = maps_built();
        let found = resolve_pairs(&ds, pairs[..n].iter().map(|(a, b)| (a, b)));
        assert_eq!(maps_built() - before, 1, "{n} pairs built the maps once");
        assert_eq!(found.len(), n);
        for (k, f) in found.iter().enumerate() {
            if k == 60 {
                assert_eq!(
                    f.0, None,
                    "a pair with a scan not in the dataset resolves to none for that scan"
                );
                assert!(f.1.is_some(), "and to its index for the other");
            } else {
                let (ia, ib) = (f.0.expect("A is in the dataset"), f.1.expect("B is"));
                assert_eq!(ds.scans[ia].id, ids[k % ids.len()]);
                assert_eq!(ds.scans[ib].id, ids[(k * 7 + 1) % ids.len()]);
            }
        }
    }
}

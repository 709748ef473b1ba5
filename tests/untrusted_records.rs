//! lasermix's own records are untrusted input too: a cache's manifest and a stats shard's record
//! are checked against the command line's limits before anything is sized by them or removed,
//! merged sums never wrap, and merging stats shards keeps one shard in memory at a time.

mod common;
use common::{fails_limited, run, s};
use lasermix::core::kind::Kind;
use serde_json::Value;
use std::path::Path;

fn edit_json(path: &Path, f: impl FnOnce(&mut Value)) {
    let mut v: Value = serde_json::from_slice(&std::fs::read(path).unwrap()).unwrap();
    f(&mut v);
    std::fs::write(path, serde_json::to_vec_pretty(&v).unwrap()).unwrap();
}

#[test]
fn a_manifests_range_over_the_limits_is_refused_before_stats_allocates() {
    let data = common::synth(Kind::SemanticKitti, 1, 2, Some(64), 3);
    let d = tempfile::tempdir().unwrap();
    let cache = d.path().join("cache");
    let (code, _, err) = run(&["convert", s(data.path()), "--out", s(&cache), "--quiet"]);
    assert_eq!(code, 0, "{err}");
    for (h, w) in [(8192, 8192), (65536, 65536), (0, 2048)] {
        edit_json(&cache.join("manifest.json"), |v| {
            v["params"]["range"]["height"] = h.into();
            v["params"]["range"]["width"] = w.into();
        });
        let out = d.path().join(format!("stats-{h}"));
        // before: 8192 x 8192 aborted allocating 5 GB of heatmaps (65536: 343 GB)
        fails_limited(
            &["stats", s(&cache), "--out", s(&out), "--quiet"],
            2,
            "params.range",
        );
        assert!(!out.exists(), "a refused run leaves no folder");
    }
}

/// A synthetic dataset and its stats in 2 shards, merged once (the outputs a bad merge must keep).
fn merged_shards(d: &Path) -> (tempfile::TempDir, std::path::PathBuf) {
    let data = common::synth(Kind::SemanticKitti, 1, 4, Some(64), 6);
    let out = d.join("stats");
    for shard in ["0/2", "1/2"] {
        let (code, _, err) = run(&[
            "stats",
            s(data.path()),
            "--out",
            s(&out),
            "--shard",
            shard,
            "--quiet",
        ]);
        assert_eq!(code, 0, "{err}");
    }
    let (code, _, err) = run(&["merge", s(&out)]);
    assert_eq!(code, 0, "{err}");
    (data, out)
}

/// A change to a record, read as JSON.
type Edit = Box<dyn Fn(&mut Value)>;

/// The merged outputs (stats.json, the CSVs, the pictures): what a refused merge must leave.
fn merged_files(out: &Path) -> std::collections::BTreeMap<String, Vec<u8>> {
    let mut t = common::tree_bytes(out);
    t.retain(|k, _| !k.contains(".shard-") && !k.ends_with(".lock"));
    t
}

#[test]
fn a_shards_partition_over_the_limits_is_refused_and_the_previous_merge_kept() {
    let d = tempfile::tempdir().unwrap();
    let (_data, out) = merged_shards(d.path());
    let before = merged_files(&out);
    assert!(before.contains_key("stats.json"), "{:?}", before.keys());
    let record = out.join("stats.shard-0-of-2.json");
    let original = std::fs::read(&record).unwrap();
    let cases: [(&str, Edit); 4] = [
        // areas 0 with empty rows: a division by zero in the charts, after the previous
        // merge's files were removed
        (
            "0 areas",
            Box::new(|v| {
                v["partition"]["areas"] = 0.into();
                for row in v["counts"].as_array_mut().unwrap() {
                    *row = Value::Array(vec![]);
                }
            }),
        ),
        // 100000 areas: a 1.97 GB canvas
        (
            "100000 areas",
            Box::new(|v| v["partition"]["areas"] = 100000.into()),
        ),
        // a grid of 8 x 2^32 areas (2^32 x 2^32 wrapped to 0)
        (
            "azimuth areas",
            Box::new(|v| {
                v["partition"]["kind"] = "grid".into();
                v["partition"]["areas"] = 8.into();
                v["partition"]["azimuth_areas"] = 4294967296u64.into();
            }),
        ),
        (
            "partition.range",
            Box::new(|v| v["partition"]["range"]["height"] = 100000.into()),
        ),
    ];
    for (needle, edit) in cases {
        std::fs::write(&record, &original).unwrap();
        edit_json(&record, edit);
        let l = fails_limited(&["merge", s(&out)], 2, needle);
        assert!(l.stderr.contains("stats.shard-0-of-2.json"), "{}", l.stderr);
        assert_eq!(
            merged_files(&out),
            before,
            "{needle}: the previous merge's outputs"
        );
    }
}

#[test]
fn merged_sums_never_wrap() {
    let d = tempfile::tempdir().unwrap();
    let (_data, out) = merged_shards(d.path());
    let before = merged_files(&out);
    let records = [
        out.join("stats.shard-0-of-2.json"),
        out.join("stats.shard-1-of-2.json"),
    ];
    let originals: Vec<Vec<u8>> = records.iter().map(|r| std::fs::read(r).unwrap()).collect();
    // each shard's record is consistent in itself (its counts add up to its points), and the two
    // together pass 2^64 - 1: before, 6363 points, H(Y|A) = -1.66e15 bits, exit 0
    let big = u64::MAX - 10;
    for r in &records {
        edit_json(r, |v| {
            let counts = v["counts"].as_array_mut().unwrap();
            let sum: u64 = counts
                .iter()
                .flat_map(|row| row.as_array().unwrap().iter().map(|x| x.as_u64().unwrap()))
                .sum();
            let first = counts[0][0].as_u64().unwrap();
            counts[0][0] = (first + big - sum).into();
            v["points"] = big.into();
        });
    }
    let l = fails_limited(&["merge", s(&out)], 2, "passes 2^64");
    assert!(l.stderr.contains("stats.shard-1-of-2.json"), "{}", l.stderr);
    assert_eq!(merged_files(&out), before);
    // scans: 2^64 - 1 twice wrapped to 0
    for (r, o) in records.iter().zip(&originals) {
        std::fs::write(r, o).unwrap();
        edit_json(r, |v| {
            v["scans"] = u64::MAX.into();
            v["labeled_scans"] = 0.into();
        });
    }
    fails_limited(&["merge", s(&out)], 2, "scans");
    // a record whose counts do not add up to its points (labeled points > points)
    std::fs::write(&records[0], &originals[0]).unwrap();
    std::fs::write(&records[1], &originals[1]).unwrap();
    edit_json(&records[0], |v| v["points"] = 1.into());
    fails_limited(&["merge", s(&out)], 2, "add up to");
    assert_eq!(merged_files(&out), before);
}

#[test]
fn two_hundred_stats_shards_merge_in_little_memory() {
    let data = common::synth(Kind::SemanticKitti, 1, 4, Some(64), 8);
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("stats");
    // 32 x 1024 heatmaps of 20 classes: 2.6 MB a shard; holding all 200 at once took 525 MB
    for i in 0..200 {
        let shard = format!("{i}/200");
        let (code, _, err) = run(&[
            "stats",
            s(data.path()),
            "--out",
            s(&out),
            "--shard",
            &shard,
            "--range",
            "32x1024",
            "--quiet",
            "--jobs",
            "1",
        ]);
        assert_eq!(code, 0, "{shard}: {err}");
    }
    let Some(kib) = common::peak_rss_kib(&["merge", s(&out)]) else {
        common::skip(
            common::Need::Python,
            "no python3 to measure the merge's peak RSS with",
        );
        return;
    };
    assert!(kib < 256 * 1024, "merging 200 shards took {kib} KiB");
    let one = d.path().join("one");
    let (code, _, err) = run(&[
        "stats",
        s(data.path()),
        "--out",
        s(&one),
        "--range",
        "32x1024",
        "--quiet",
    ]);
    assert_eq!(code, 0, "{err}");
    assert_eq!(
        std::fs::read(out.join("stats.json")).unwrap(),
        std::fs::read(one.join("stats.json")).unwrap(),
        "200 shards merged are one run"
    );
}

#[test]
fn merged_mix_and_eval_counts_never_wrap_and_a_refused_mix_merge_writes_nothing() {
    let data = common::synth(Kind::SemanticKitti, 2, 2, Some(64), 9);
    let d = tempfile::tempdir().unwrap();
    let pairs = d.path().join("pairs.txt");
    std::fs::write(&pairs, "00/000000 01/000000\n00/000001 01/000001\n").unwrap();
    let mix = d.path().join("mix");
    for shard in ["0/2", "1/2"] {
        let (code, _, err) = run(&[
            "mix",
            s(data.path()),
            "--out",
            s(&mix),
            "--pairs",
            s(&pairs),
            "--shard",
            shard,
            "--quiet",
        ]);
        assert_eq!(code, 0, "{err}");
    }
    // car's count near 2^64 in both shards: before, its share became 0.0176, exit 0
    for i in 0..2 {
        edit_json(&mix.join(format!("mix.shard-{i}-of-2.json")), |v| {
            let counts = v["labels"]["counts"].as_object_mut().unwrap();
            counts.insert("10".into(), (u64::MAX - 10).into());
        });
    }
    fails_limited(&["merge", s(&mix)], 2, "add up past 2^64");
    assert!(
        !mix.join("mix.jsonl").exists(),
        "a refused merge wrote mix.jsonl"
    );
    // two label maps: before, mix.jsonl was written and then the merge failed
    edit_json(&mix.join("mix.shard-1-of-2.json"), |v| {
        v["labels"]["yaml"] = "name: other\n".into();
    });
    fails_limited(&["merge", s(&mix)], 2, "label maps differ");
    assert!(
        !mix.join("mix.jsonl").exists(),
        "a refused merge wrote mix.jsonl"
    );

    let preds = d.path().join("preds");
    common::predictions::predictions(data.path(), &preds);
    let ev = d.path().join("eval");
    for shard in ["0/2", "1/2"] {
        let (code, _, err) = run(&[
            "eval",
            s(data.path()),
            "--predictions",
            s(&preds),
            "--subset",
            "all",
            "--out",
            s(&ev),
            "--shard",
            shard,
            "--quiet",
        ]);
        assert_eq!(code, 0, "{err}");
    }
    // scans 2^64 - 1 twice: before, 0 after the merge
    for i in 0..2 {
        edit_json(&ev.join(format!("eval.shard-{i}-of-2.json")), |v| {
            v["scans"] = u64::MAX.into();
        });
    }
    fails_limited(&["merge", s(&ev)], 2, "pass 2^64");
    assert!(!ev.join("eval.json").exists());
}

#[test]
fn cache_shard_manifests_that_disagree_are_refused_before_the_merge_writes() {
    let data = common::synth(Kind::SemanticKitti, 2, 2, Some(64), 4);
    let d = tempfile::tempdir().unwrap();
    let cache = d.path().join("cache");
    for shard in ["0/2", "1/2"] {
        let (code, _, err) = run(&[
            "convert",
            s(data.path()),
            "--out",
            s(&cache),
            "--shard",
            shard,
            "--quiet",
        ]);
        assert_eq!(code, 0, "{err}");
    }
    let records = [
        cache.join("manifest.shard-0-of-2.json"),
        cache.join("manifest.shard-1-of-2.json"),
    ];
    let originals: Vec<Vec<u8>> = records.iter().map(|r| std::fs::read(r).unwrap()).collect();
    let restore = || {
        for (r, o) in records.iter().zip(&originals) {
            std::fs::write(r, o).unwrap();
        }
    };
    let cases: [(&str, Edit); 4] = [
        // before: each of these merged, exit 0
        (
            "its name says",
            Box::new(|v| v["shard"]["index"] = 0.into()),
        ),
        (
            "its label map differs",
            Box::new(|v| v["labels"]["name"] = "other".into()),
        ),
        // a scan of the other shard listed again, under another sequence's place in the order
        (
            "more than once",
            Box::new(|v| {
                let first = v["scans"][0].clone();
                let mut copy = first.clone();
                copy["sequence"] = "zz".into();
                v["scans"].as_array_mut().unwrap().push(copy);
            }),
        ),
        (
            "two scans in the folder",
            Box::new(|v| {
                let mut copy = v["scans"][0].clone();
                copy["id"] = "99/000000".into();
                v["scans"].as_array_mut().unwrap().push(copy);
            }),
        ),
    ];
    for (needle, edit) in cases {
        restore();
        edit_json(&records[1], edit);
        fails_limited(&["merge", s(&cache)], 2, needle);
        assert!(
            !cache.join("manifest.json").exists(),
            "{needle}: a refused merge wrote manifest.json"
        );
    }
    restore();
    let (code, _, err) = run(&["merge", s(&cache)]);
    assert_eq!(code, 0, "{err}");
}

/// A folder's files but its lock (which records each writer that held it).
fn unlocked(out: &Path) -> std::collections::BTreeMap<String, Vec<u8>> {
    let mut t = common::tree_bytes(out);
    t.retain(|k, _| !k.ends_with(".lock"));
    t
}

/// Two mix shards and their merge, then one crafted change at a time to the shards' files: each
/// merge is refused naming the problem (exit 2), and the previous merge's files stay as they were.
#[test]
fn mix_shard_lines_foreign_files_and_linked_shard_files_are_refused_before_the_merge_writes() {
    let data = common::synth(Kind::SemanticKitti, 2, 2, Some(64), 9);
    let d = tempfile::tempdir().unwrap();
    let pairs = d.path().join("pairs.txt");
    std::fs::write(&pairs, "00/000000 01/000000\n00/000001 01/000001\n").unwrap();
    let mix = d.path().join("mix");
    for shard in ["0/2", "1/2"] {
        let (code, _, err) = run(&[
            "mix",
            s(data.path()),
            "--out",
            s(&mix),
            "--pairs",
            s(&pairs),
            "--shard",
            shard,
            "--quiet",
        ]);
        assert_eq!(code, 0, "{err}");
    }
    let (code, _, err) = run(&["merge", s(&mix)]);
    assert_eq!(code, 0, "{err}");
    let before = unlocked(&mix);
    let lines_1 = mix.join("mix.shard-1-of-2.jsonl");
    let original = std::fs::read_to_string(&lines_1).unwrap();
    let first = original.lines().next().unwrap().to_string();
    let edits: Vec<(String, &str)> = vec![
        // before: each accepted, exit 0, a mix.jsonl listing one output twice or naming another
        (format!("{original}{first}\n"), "listed a second time"),
        (
            original.replacen("\"output\":\"000002\"", "\"output\":\"000000\"", 1),
            "not one of pair 1's",
        ),
        (
            original.replacen("\"output\":\"000002\"", "\"output\":\"../../x\"", 1),
            "no output number",
        ),
        (
            original.replacen("\"output\":\"000002\",", "", 1),
            "no output number",
        ),
    ];
    for (text, needle) in edits {
        std::fs::write(&lines_1, &text).unwrap();
        let err = fails_limited(&["merge", s(&mix)], 2, needle).stderr;
        assert!(err.contains("mix.shard-1-of-2.jsonl"), "{err}");
        std::fs::write(&lines_1, &original).unwrap();
        assert_eq!(unlocked(&mix), before, "after {needle:?}");
    }
    // a foreign file: before, merged around it
    std::fs::write(mix.join("notes.md"), b"mine").unwrap();
    fails_limited(
        &["merge", s(&mix)],
        2,
        "notes.md is not an output of lasermix mix",
    );
    std::fs::remove_file(mix.join("notes.md")).unwrap();
    // a shard file that is a link to a copy elsewhere: before, read through the link
    let elsewhere = d.path().join("elsewhere.jsonl");
    std::fs::write(&elsewhere, &original).unwrap();
    std::fs::remove_file(&lines_1).unwrap();
    std::os::unix::fs::symlink(&elsewhere, &lines_1).unwrap();
    fails_limited(&["merge", s(&mix)], 2, "not a regular file");
    std::fs::remove_file(&lines_1).unwrap();
    std::fs::write(&lines_1, &original).unwrap();
    assert_eq!(unlocked(&mix), before);
    let (code, _, err) = run(&["merge", s(&mix)]);
    assert_eq!(code, 0, "{err}");
    assert_eq!(unlocked(&mix), before, "the merge is the same again");
}

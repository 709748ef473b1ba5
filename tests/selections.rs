//! Selections and inputs that would give empty or unlabeled results with exit 0 are errors or
//! loud warnings (issue 11, cases 15 and 17).

mod common;
use common::{copy_tree, fails_limited, fixture, run, run_limited, s};
use lasermix::input::formats::mcap;
use lasermix::input::formats::pointcloud2::{from_scan_xyzi, Encoding};
use std::path::{Path, PathBuf};

fn kitti() -> PathBuf {
    fixture("semantickitti-tiny")
}

fn out(d: &tempfile::TempDir) -> String {
    s(&d.path().join("cache")).to_string()
}

fn scan(n: usize, z: f32) -> lasermix::core::scan::Scan {
    lasermix::core::scan::Scan {
        x: (0..n).map(|i| 1.0 + i as f32 * 0.01).collect(),
        y: vec![2.0; n],
        z: vec![z; n],
        intensity: vec![0.1; n],
        ..Default::default()
    }
}

/// An MCAP recording of `count` messages on `topic` (one chunk per message is not promised: the
/// writer's chunks hold several).
fn recording(path: &Path, topic: &str, count: usize) {
    let msgs: Vec<_> = (0..count)
        .map(|i| {
            (
                topic.to_string(),
                i as u64 + 1,
                from_scan_xyzi(&scan(200, 0.1 * i as f32), "v", i as i64 + 1),
            )
        })
        .collect();
    mcap::write(path, Encoding::Cdr, &msgs).unwrap();
}

#[test]
fn sequences_that_match_nothing_are_refused_naming_those_found() {
    let d = tempfile::tempdir().unwrap();
    let l = fails_limited(
        &[
            "convert",
            s(&kitti()),
            "--out",
            &out(&d),
            "--sequences",
            "05",
        ],
        2,
        "--sequences: no sequence 05",
    );
    assert!(l.stderr.contains("sequences found: 00, 01"), "{}", l.stderr);
    // some exist, some do not: still refused, naming those that do not
    fails_limited(
        &[
            "convert",
            s(&kitti()),
            "--out",
            &out(&d),
            "--sequences",
            "00,07",
        ],
        2,
        "--sequences: no sequence 07",
    );
    fails_limited(
        &[
            "convert",
            s(&kitti()),
            "--out",
            &out(&d),
            "--sequences",
            ",,",
        ],
        2,
        "--sequences names no sequence (sequences in",
    );
    // a good selection still works
    let l = run_limited(&[
        "convert",
        s(&kitti()),
        "--out",
        &out(&d),
        "--sequences",
        "01",
    ]);
    assert_eq!(l.code, Some(0), "{l:?}");
    assert!(l.stdout.contains("converted 3 scans"), "{}", l.stdout);
}

#[test]
fn a_list_naming_missing_scans_warns_each_and_exits_1() {
    let d = tempfile::tempdir().unwrap();
    let list = d.path().join("l.txt");
    std::fs::write(&list, "00/000001\n09/000000\n00/000999\n").unwrap();
    let l = run_limited(&[
        "convert",
        s(&kitti()),
        "--out",
        &out(&d),
        "--list",
        s(&list),
    ]);
    assert_eq!(l.code, Some(1), "{l:?}");
    assert!(l.stderr.contains("09/000000 is not in"), "{}", l.stderr);
    assert!(l.stderr.contains("00/000999 is not in"), "{}", l.stderr);
    assert!(
        l.stderr.contains("2 scans of --list are not in"),
        "{}",
        l.stderr
    );
    assert!(
        l.stdout.contains("converted 1 scans"),
        "the rest is converted: {}",
        l.stdout
    );
}

#[test]
fn a_list_that_selects_nothing_is_refused() {
    let d = tempfile::tempdir().unwrap();
    let empty = d.path().join("empty.txt");
    std::fs::write(&empty, "").unwrap();
    fails_limited(
        &[
            "convert",
            s(&kitti()),
            "--out",
            &out(&d),
            "--list",
            s(&empty),
        ],
        2,
        "the list names no scan",
    );
    let none = d.path().join("none.txt");
    std::fs::write(&none, "09/000000\n").unwrap();
    fails_limited(
        &[
            "convert",
            s(&kitti()),
            "--out",
            &out(&d),
            "--list",
            s(&none),
        ],
        2,
        "selects no scan of",
    );
}

#[test]
fn a_label_dir_no_sequence_has_is_refused() {
    let d = tempfile::tempdir().unwrap();
    for cmd in [
        vec![
            "convert",
            s(&kitti()),
            "--out",
            &out(&d),
            "--label-dir",
            "nope",
        ],
        vec!["info", s(&kitti()), "--label-dir", "nope"],
    ] {
        let l = fails_limited(
            &cmd,
            2,
            "label folder \"nope\": no sequence has a nope/ folder",
        );
        assert!(
            l.stderr.contains("label folders found: labels"),
            "{}",
            l.stderr
        );
    }
    // a folder that one sequence has is accepted (the others' scans are reported unlabeled)
    let root = tempfile::tempdir().unwrap();
    copy_tree(&kitti(), root.path());
    std::fs::rename(
        root.path().join("sequences/01/labels"),
        root.path().join("sequences/01/other"),
    )
    .unwrap();
    let l = run_limited(&["info", s(root.path()), "--label-dir", "other"]);
    assert_eq!(l.code, Some(0), "{l:?}");
}

#[test]
fn dataset_mcap_on_a_folder_without_recordings_is_refused() {
    fails_limited(
        &["info", s(&kitti()), "--dataset", "mcap"],
        2,
        "no .mcap files here (MCAP recordings were asked for)",
    );
    let d = tempfile::tempdir().unwrap();
    fails_limited(
        &[
            "convert",
            s(&kitti()),
            "--dataset",
            "mcap",
            "--out",
            &out(&d),
        ],
        2,
        "no .mcap files here",
    );
}

#[test]
fn a_topic_that_matches_nothing_is_refused_naming_the_topics() {
    let d = tempfile::tempdir().unwrap();
    let f = d.path().join("r.mcap");
    recording(&f, "/lidar", 2);
    let l = fails_limited(
        &["convert", s(&f), "--out", &out(&d), "--topic", "/nope"],
        2,
        "topic \"/nope\": no PointCloud2 messages on it",
    );
    assert!(
        l.stderr.contains("PointCloud2 topics found: /lidar"),
        "{}",
        l.stderr
    );
    let l = run_limited(&["convert", s(&f), "--out", &out(&d), "--topic", "/lidar"]);
    assert_eq!(l.code, Some(0), "{l:?}");
    assert!(l.stdout.contains("converted 2 scans"), "{}", l.stdout);
}

#[test]
fn a_ratio_giving_no_labeled_scan_warns() {
    let d = tempfile::tempdir().unwrap();
    let o = d.path().join("split");
    let (code, _, err) = run(&[
        "split",
        "uniform",
        s(&kitti()),
        "--out",
        s(&o),
        "--ratios",
        "1,50",
    ]);
    assert_eq!(code, 0, "{err}");
    assert!(
        err.contains("warning: ratio 1% of the 6 train scans gives 0 labeled scans"),
        "{err}"
    );
    assert!(!err.contains("ratio 50%"), "{err}");
}

#[test]
fn one_corrupt_recording_in_a_folder_fails_that_file_only() {
    let d = tempfile::tempdir().unwrap();
    let folder = d.path().join("rec");
    std::fs::create_dir(&folder).unwrap();
    recording(&folder.join("a.mcap"), "/lidar", 2);
    std::fs::write(folder.join("b.mcap"), b"not an mcap file at all").unwrap();
    recording(&folder.join("c.mcap"), "/lidar", 1);
    let l = run_limited(&["info", s(&folder), "--json"]);
    assert_eq!(l.code, Some(1), "{l:?}");
    assert!(l.stderr.contains("b.mcap: corrupt MCAP"), "{}", l.stderr);
    let v: serde_json::Value = serde_json::from_str(&l.stdout).unwrap();
    assert_eq!(v["scans"], 3, "{v}");
    let o = d.path().join("cache");
    let l = run_limited(&["convert", s(&folder), "--out", s(&o)]);
    assert_eq!(l.code, Some(1), "{l:?}");
    assert!(l.stderr.contains("b.mcap: corrupt MCAP"), "{}", l.stderr);
    assert!(l.stdout.contains("converted 3 scans"), "{}", l.stdout);
}

/// A folder none of whose recordings reads cannot run (exit 2), and each bad file is named, not
/// only the first: the user fixes them in one go.
#[test]
fn a_folder_of_unreadable_recordings_names_each() {
    let d = tempfile::tempdir().unwrap();
    let folder = d.path().join("rec");
    std::fs::create_dir(&folder).unwrap();
    std::fs::write(folder.join("a.mcap"), b"not an mcap file at all").unwrap();
    std::fs::write(folder.join("b.mcap"), b"").unwrap();
    for cmd in ["info", "convert"] {
        let o = d.path().join("cache");
        let args = if cmd == "info" {
            vec![cmd, s(&folder)]
        } else {
            vec![cmd, s(&folder), "--out", s(&o)]
        };
        let l = run_limited(&args);
        assert_eq!(l.code, Some(2), "{l:?}");
        assert!(
            l.stderr.contains("none of its 2 recordings could be read")
                && l.stderr.contains("a.mcap: ")
                && l.stderr.contains("b.mcap: "),
            "{}",
            l.stderr
        );
    }
}

/// A recording of 6 scans on `/lidar`, in uncompressed chunks of a small size: several chunks,
/// so that a cut leaves complete ones.
fn six_scan_recording(path: &Path) {
    let msgs: Vec<_> = (0..6)
        .map(|i| {
            let cloud = from_scan_xyzi(&scan(20_000, 0.1 * i as f32), "v", i as i64 + 1);
            ("/lidar".to_string(), i as u64 + 1, cloud)
        })
        .collect();
    mcap::write_compressed(path, Encoding::Cdr, None, &msgs).unwrap();
}

/// The top-level records of an MCAP file: (offset, opcode, end), after the leading magic and up
/// to the closing one (MCAP spec: a record is an opcode byte, a u64 length, the body).
fn top_level_records(bytes: &[u8]) -> Vec<(usize, u8, usize)> {
    let mut out = Vec::new();
    let mut pos = 8;
    while pos + 9 <= bytes.len() - 8 {
        let len = u64::from_le_bytes(bytes[pos + 1..pos + 9].try_into().unwrap()) as usize;
        out.push((pos, bytes[pos], pos + 9 + len));
        pos += 9 + len;
    }
    out
}

/// A recording cut exactly between two records of its data section reads as cut off there (the
/// parser's own words were "ended in the middle of a record", with no offset), and one cut past
/// its Data End record (0x0F: every message lies before it) loses no message: every command warns
/// of the damage and reads every scan, exit 0, and a cache of it records nothing lost (trial of
/// 2026-12-25: such a file counted as damaged, exit 1, "not converted: the scans after the
/// damage").
#[test]
fn a_recording_cut_between_records_or_past_its_data_says_what_it_lost() {
    let d = tempfile::tempdir().unwrap();
    let full = d.path().join("full.mcap");
    six_scan_recording(&full);
    let bytes = std::fs::read(&full).unwrap();
    let records = top_level_records(&bytes);
    let chunks: Vec<usize> = records
        .iter()
        .filter(|r| r.1 == 0x06)
        .map(|r| r.0)
        .collect();
    assert!(chunks.len() >= 2, "{records:?}");
    let (data_end_at, _, data_end) = *records.iter().find(|r| r.1 == 0x0F).unwrap();
    let cut = d.path().join("cut.mcap");
    // at the second chunk's first byte: the first chunk's messages are kept, the rest is lost
    std::fs::write(&cut, &bytes[..chunks[1]]).unwrap();
    let (kept, _) = mcap::list_partial(&cut, &[], None);
    assert!(!kept.is_empty() && kept.len() < 6, "kept {}", kept.len());
    let (code, _, err) = run(&["info", s(&cut)]);
    assert_eq!(code, 1, "{err}");
    assert!(
        err.contains(&format!(
            "the file ends at offset {}, where a record or the closing magic should follow (it \
             was cut off); listed the {} complete",
            chunks[1],
            kept.len()
        )),
        "{err}"
    );
    // shorter than the leading magic: its length is said
    std::fs::write(&cut, &bytes[..5]).unwrap();
    let (code, _, err) = run(&["info", s(&cut)]);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("the file has 5 bytes, fewer than the 8 of the MCAP magic"),
        "{err}"
    );
    // inside the closing magic: said so, and nothing lost
    std::fs::write(&cut, &bytes[..bytes.len() - 3]).unwrap();
    let (code, _, err) = run(&["info", s(&cut)]);
    assert_eq!(code, 0, "{err}");
    let magic_at = bytes.len() - 8;
    assert!(
        err.contains(&format!(
            "the closing magic at offset {magic_at} is cut off (5 of its 8 bytes)"
        )) && err.contains("every message is read"),
        "{err}"
    );
    // inside Data End, right after it, inside the summary, and before the closing magic: nothing
    // lost
    for at in [
        data_end_at + 3,
        data_end,
        data_end + (bytes.len() - data_end) / 2,
        bytes.len() - 8,
    ] {
        std::fs::write(&cut, &bytes[..at]).unwrap();
        let (kept, e) = mcap::list_partial(&cut, &[], None);
        assert_eq!(kept.len(), 6, "cut at {at}");
        assert!(e.unwrap().loses_no_message(), "cut at {at}");
        let (code, _, err) = run(&["info", s(&cut)]);
        assert_eq!(code, 0, "cut at {at}: {err}");
        assert!(
            err.contains("warning: ")
                && err.contains("cut.mcap: corrupt MCAP")
                && err.contains("past the end of its data section: every message is read"),
            "cut at {at}: {err}"
        );
        let cache = d.path().join(format!("cache-{at}"));
        let args = [
            "convert",
            s(&cut),
            "--out",
            s(&cache),
            "--no-voxel",
            "--json",
        ];
        let (code, out, err) = run(&args);
        assert_eq!(code, 0, "cut at {at}: {err}");
        let v: serde_json::Value = serde_json::from_str(&out).unwrap();
        assert_eq!(
            (v["done"].as_u64(), v["damaged_sources"].as_u64()),
            (Some(6), Some(0)),
            "cut at {at}: {v}"
        );
        let m: serde_json::Value =
            serde_json::from_slice(&std::fs::read(cache.join("manifest.json")).unwrap()).unwrap();
        assert!(m.get("lost_sources").is_none(), "cut at {at}: {m}");
        let (code, _, err) = run(&["info", s(&cache)]);
        assert_eq!(code, 0, "cut at {at}: {err}");
    }
}

#[test]
fn a_truncated_recording_keeps_its_complete_messages_and_fails() {
    let d = tempfile::tempdir().unwrap();
    let full = d.path().join("full.mcap");
    six_scan_recording(&full);
    let all = mcap::list(&full, &[]).unwrap().len();
    assert_eq!(all, 6);
    let bytes = std::fs::read(&full).unwrap();
    let cut = d.path().join("cut.mcap");
    std::fs::write(&cut, &bytes[..bytes.len() * 3 / 4]).unwrap();
    let (kept, err) = mcap::list_partial(&cut, &[], None);
    let err = err.expect("the damage is reported");
    assert!(!kept.is_empty() && kept.len() < 6, "kept {}", kept.len());
    assert!(err.to_string().contains("at offset"), "{err}");
    // the recording has lost scans: a failure (exit 1), its complete messages still read
    let l = run_limited(&["info", s(&cut), "--json"]);
    assert_eq!(l.code, Some(1), "{l:?}");
    assert!(l.stderr.contains("error: "), "{}", l.stderr);
    assert!(
        l.stderr
            .contains("cut.mcap: corrupt MCAP: record at offset"),
        "{}",
        l.stderr
    );
    assert!(
        l.stderr.contains(&format!(
            "listed the {} complete PointCloud2 messages",
            kept.len()
        )),
        "{}",
        l.stderr
    );
    let v: serde_json::Value = serde_json::from_str(&l.stdout).unwrap();
    assert_eq!(v["scans"], kept.len(), "{v}");
    assert_eq!(v["failed"], 0, "every kept message reads: {v}");
    // convert converts the kept scans, exits 1, and its summary says what it lost
    let cache = d.path().join("cache");
    let (code, out, err) = common::run(&["convert", s(&cut), "--out", s(&cache), "--no-voxel"]);
    assert_eq!(code, 1, "{err}");
    assert!(
        out.contains(&format!("converted {} scans", kept.len())),
        "{out}"
    );
    assert!(
        out.contains("not converted: the scans after the damage in 1 of the recordings"),
        "{out}"
    );
    let (code, out, _) = common::run(&[
        "convert",
        s(&cut),
        "--out",
        s(&cache),
        "--no-voxel",
        "--json",
    ]);
    assert_eq!(code, 1);
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(
        (v["skipped"].as_u64(), v["damaged_sources"].as_u64()),
        (Some(kept.len() as u64), Some(1)),
        "{v}"
    );
    // the cache records the loss: info of it fails, naming the recording
    let m: serde_json::Value =
        serde_json::from_slice(&std::fs::read(cache.join("manifest.json")).unwrap()).unwrap();
    let lost = m["lost_sources"].as_array().unwrap();
    assert_eq!(lost.len(), 1, "{m}");
    assert!(lost[0]["id"].as_str().unwrap().ends_with("cut.mcap"), "{m}");
    assert!(
        lost[0]["error"].as_str().unwrap().contains("at offset"),
        "{m}"
    );
    let (code, out, err) = common::run(&["info", s(&cache)]);
    assert_eq!(code, 1, "{out}{err}");
    assert!(
        out.contains("1 source file was damaged or unreadable when converted"),
        "{out}"
    );
    assert!(
        err.contains("cut.mcap: corrupt MCAP") && err.contains("not in the cache"),
        "{err}"
    );
    // so do stats and mix --cache of it: they read the scans there are and exit 1, naming it
    // (trial of 2026-12-25: stats of the cache exited 0, saying nothing of the lost scans)
    let stats = d.path().join("stats");
    let (code, out, err) = common::run(&["stats", s(&cache), "--out", s(&stats), "--json"]);
    assert_eq!(code, 1, "{out}{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(v["scans"], kept.len(), "{v}");
    assert!(
        err.contains("cut.mcap: corrupt MCAP") && err.contains("not in the cache"),
        "{err}"
    );
    // a pair naming a scan lost with the damage: said why it may be missing
    let lost_pair = d.path().join("lost-pair.txt");
    std::fs::write(&lost_pair, "/lidar/0 /lidar/5\n").unwrap();
    let m1 = d.path().join("m1");
    let args = ["mix", s(&cut), "--pairs", s(&lost_pair), "--out", s(&m1)];
    let (code, _, err) = common::run(&args);
    assert_eq!(code, 1, "{err}");
    assert!(
        err.contains("scan /lidar/5 is not in")
            && err.contains("1 of its source files was read in part or not at all"),
        "{err}"
    );
    // sharded, each shard records the loss in its stats.json, and the merge names it (exit 1)
    let sharded_stats = d.path().join("sharded-stats");
    for shard in ["0/2", "1/2"] {
        let args = [
            "stats",
            s(&cache),
            "--out",
            s(&sharded_stats),
            "--shard",
            shard,
        ];
        assert_eq!(common::run(&args).0, 1, "shard {shard}");
    }
    let (code, _, err) = common::run(&["merge", s(&sharded_stats)]);
    assert_eq!(code, 1, "{err}");
    assert_eq!(err.matches("cut.mcap: corrupt MCAP").count(), 1, "{err}");
    let v: serde_json::Value =
        serde_json::from_slice(&std::fs::read(sharded_stats.join("stats.json")).unwrap()).unwrap();
    assert_eq!(v["lost"].as_array().map(Vec::len), Some(1), "{v}");
    let pairs = d.path().join("pairs.txt");
    std::fs::write(&pairs, "/lidar/0 /lidar/1\n").unwrap();
    let mixed = d.path().join("mixed");
    let args = [
        "mix",
        "--cache",
        s(&cache),
        "--pairs",
        s(&pairs),
        "--out",
        s(&mixed),
    ];
    let (code, out, err) = common::run(&args);
    assert_eq!(code, 1, "{out}{err}");
    assert!(err.contains("not in the cache"), "{err}");
    assert!(mixed.join("mix.jsonl").is_file(), "the pair is mixed");
    // sharded: each shard records the recording, the merge names it once
    let sharded = d.path().join("sharded");
    for i in 0..2 {
        let shard = format!("{i}/2");
        let args = [
            "convert",
            s(&cut),
            "--out",
            s(&sharded),
            "--no-voxel",
            "--shard",
            &shard,
        ];
        assert_eq!(common::run(&args).0, 1);
    }
    // the merge fails for it (exit 1), as each shard did, naming the recording
    let (code, out, err) = common::run(&["merge", s(&sharded)]);
    assert_eq!(code, 1, "{out}{err}");
    assert!(
        out.contains("1 source file read in part or not at all")
            && err.contains("cut.mcap: corrupt MCAP"),
        "{out}{err}"
    );
    let m: serde_json::Value =
        serde_json::from_slice(&std::fs::read(sharded.join("manifest.json")).unwrap()).unwrap();
    assert_eq!(m["lost_sources"].as_array().unwrap().len(), 1, "{m}");
    // the whole recording again, into the same cache: nothing is lost any more
    std::fs::copy(&full, &cut).unwrap();
    let (code, out, err) = common::run(&["convert", s(&cut), "--out", s(&cache), "--no-voxel"]);
    assert_eq!(code, 0, "{out}{err}");
    let m: serde_json::Value =
        serde_json::from_slice(&std::fs::read(cache.join("manifest.json")).unwrap()).unwrap();
    assert!(m.get("lost_sources").is_none(), "{m}");
    assert_eq!(m["scans"].as_array().unwrap().len(), 6);
    let (code, out, err) = common::run(&["info", s(&cache)]);
    assert_eq!(code, 0, "{out}{err}");
}

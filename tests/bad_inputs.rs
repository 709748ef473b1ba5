//! Bad input gives a clear error naming the file and the problem, and a non-zero exit; never a panic.

mod common;
use common::{copy_tree, fixture, run, s};
use lasermix::input::formats::mcap;
use lasermix::input::formats::pointcloud2::{from_scan_xyzi, Encoding};
use proptest::prelude::*;
use std::path::Path;

fn kitti_copy() -> tempfile::TempDir {
    let dir = tempfile::tempdir().unwrap();
    copy_tree(&fixture("semantickitti-tiny"), dir.path());
    dir
}

fn assert_fails(args: &[&str], file: &str, cause: &str) {
    let (code, _, err) = run(args);
    assert_ne!(code, 0, "expected failure for {args:?}");
    assert!(err.contains(file), "error does not name {file}: {err}");
    assert!(err.contains(cause), "error does not say {cause:?}: {err}");
    assert!(!err.contains("panicked"), "panic: {err}");
}

#[test]
fn truncated_bin() {
    let d = kitti_copy();
    let bin = d.path().join("sequences/00/velodyne/000001.bin");
    let len = std::fs::metadata(&bin).unwrap().len();
    std::fs::OpenOptions::new()
        .write(true)
        .open(&bin)
        .unwrap()
        .set_len(len - 5)
        .unwrap();
    assert_fails(
        &["info", s(d.path())],
        "000001.bin",
        "not a multiple of the 16-byte point record",
    );
}

#[test]
fn label_count_mismatch() {
    let d = kitti_copy();
    let label = d.path().join("sequences/01/labels/000002.label");
    let len = std::fs::metadata(&label).unwrap().len();
    std::fs::OpenOptions::new()
        .write(true)
        .open(&label)
        .unwrap()
        .set_len(len - 8)
        .unwrap();
    assert_fails(
        &["info", s(d.path())],
        "000002.label",
        "labels but its scan has",
    );
}

#[test]
fn unknown_raw_label_id() {
    let d = kitti_copy();
    let label = d.path().join("sequences/00/labels/000000.label");
    let mut bytes = std::fs::read(&label).unwrap();
    bytes[40..44].copy_from_slice(&(7u32 | 3 << 16).to_le_bytes());
    std::fs::write(&label, bytes).unwrap();
    assert_fails(
        &["info", s(d.path())],
        "000000.label",
        "unknown raw label id 7",
    );
}

#[test]
fn non_finite_points_fail_or_are_dropped_with_the_flag() {
    let d = kitti_copy();
    let bin = d.path().join("sequences/00/velodyne/000000.bin");
    let mut bytes = std::fs::read(&bin).unwrap();
    bytes[16 * 3..16 * 3 + 4].copy_from_slice(&f32::NAN.to_le_bytes());
    std::fs::write(&bin, bytes).unwrap();
    assert_fails(
        &["info", s(d.path())],
        "000000.bin",
        "point 3 has a non-finite coordinate",
    );
    let v = common::json(&["info", s(d.path()), "--drop-invalid", "--json"]);
    assert_eq!(v["dropped_points"], 1);
}

#[test]
fn garbage_bytes_as_mcap() {
    let d = tempfile::tempdir().unwrap();
    let p = d.path().join("garbage.mcap");
    std::fs::write(&p, b"this is not an mcap file at all, just text bytes").unwrap();
    assert_fails(&["info", s(&p)], "garbage.mcap", "corrupt MCAP");
}

#[test]
fn truncated_mcap() {
    let shared = common::shared("mcap/kitti-000000-ros2.mcap");
    let bytes = match shared {
        Some(p) => std::fs::read(p).unwrap(),
        None => {
            let scan = lasermix::core::scan::Scan {
                x: vec![1.0; 5000],
                y: vec![2.0; 5000],
                z: vec![0.5; 5000],
                intensity: vec![0.1; 5000],
                ..Default::default()
            };
            let d = tempfile::tempdir().unwrap();
            let p = d.path().join("m.mcap");
            mcap::write(
                &p,
                Encoding::Cdr,
                &[("/p".into(), 1, from_scan_xyzi(&scan, "v", 1))],
            )
            .unwrap();
            std::fs::read(p).unwrap()
        }
    };
    let d = tempfile::tempdir().unwrap();
    let p = d.path().join("truncated.mcap");
    std::fs::write(&p, &bytes[..bytes.len() / 2]).unwrap();
    // cut inside its only chunk (the real recording) the file fails; cut after the chunk (the small
    // generated one, whose summary is the second half) its complete message is kept: a failure,
    // exit 1, or a warning, exit 0, where the cut is past the end of the data section and so
    // loses no message (tests/selections.rs pins these rules); each way the file and the damage
    // are named
    let (code, _, err) = run(&["info", s(&p)]);
    assert!(
        err.contains("truncated.mcap") && err.contains("corrupt MCAP"),
        "{err}"
    );
    assert!(!err.contains("panicked"), "panic: {err}");
    match code {
        0 => assert!(
            err.contains("warning: ")
                && err.contains("past the end of its data section: every message is read"),
            "{err}"
        ),
        1 => assert!(
            err.contains("complete PointCloud2 message") && err.contains("before the damage"),
            "{err}"
        ),
        _ => assert_eq!(code, 2, "{err}"),
    }
}

#[test]
fn missing_directory() {
    assert_fails(
        &["info", "/nonexistent/lasermix/dataset"],
        "/nonexistent/lasermix/dataset",
        "no such file or directory",
    );
}

#[test]
fn a_missing_split_list_is_named_once_with_its_cause() {
    let d = kitti_copy();
    let out = tempfile::tempdir().unwrap();
    let missing = d.path().join("no-such-list.txt");
    let (code, _, err) = run(&[
        "mix",
        s(d.path()),
        "--out",
        s(out.path()),
        "--labeled",
        s(&missing),
        "--unlabeled",
        s(&missing),
    ]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("no-such-list.txt"), "{err}");
    // the cause once: the library error already carries it, the report must not repeat it
    assert_eq!(err.matches("os error 2").count(), 1, "{err}");
}

#[test]
fn an_io_error_prints_its_cause_once_and_exposes_no_source() {
    let missing = std::path::Path::new("/nonexistent/lasermix/list.txt");
    let e = lasermix::core::error::Error::io(
        missing,
        std::io::Error::from(std::io::ErrorKind::NotFound),
    );
    assert!(
        e.to_string()
            .starts_with("/nonexistent/lasermix/list.txt: "),
        "{e}"
    );
    assert!(e.to_string().contains("not found"), "{e}");
    assert!(std::error::Error::source(&e).is_none());
}

#[test]
fn json_into_a_closed_pipe_ends_quietly() {
    // `lasermix … --json | head -1`: the reader is gone before the summary is written
    let d = kitti_copy();
    let out = tempfile::tempdir().unwrap();
    // the pipe is made by bash, so no other test's child can hold its read end open
    let done = std::process::Command::new("bash")
        .args(["-c", "set -o pipefail; \"$@\" | true", "lasermix"])
        .arg(env!("CARGO_BIN_EXE_lasermix"))
        .args(["split", "uniform", s(d.path()), "--subset", "all"])
        .args(["--out", s(out.path()), "--json"])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&done.stderr);
    assert!(!err.contains("panicked"), "panic: {err}");
    assert_eq!(done.status.code(), Some(0), "{err}");
    // the work itself was done and written whole
    assert!(out.path().join("split.json").is_file());
}

#[test]
fn not_a_dataset() {
    let d = tempfile::tempdir().unwrap();
    std::fs::write(d.path().join("readme.txt"), "hello").unwrap();
    assert_fails(
        &["info", s(d.path())],
        s(d.path()),
        "not a dataset lasermix reads",
    );
}

#[test]
fn corrupt_nuscenes_table() {
    let d = tempfile::tempdir().unwrap();
    copy_tree(&fixture("nuscenes-tiny"), d.path());
    std::fs::write(d.path().join("v1.0-trainval/sample.json"), "[{\"token\": 1").unwrap();
    assert_fails(
        &["info", s(d.path())],
        "sample.json",
        "expected a string at line 1",
    );
}

/// Reads every message the recording lists as a scan, under the default budget.
fn read_every_scan(p: &Path) {
    if let Ok(messages) = mcap::list(p, &[]) {
        for m in messages {
            let _ = mcap::read_scan(p, &m.topic, m.index);
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(400))]
    #[test]
    fn random_bytes_never_panic_the_mcap_reader(bytes in proptest::collection::vec(any::<u8>(), 0..2048)) {
        let d = tempfile::tempdir().unwrap();
        let p = d.path().join("fuzz.mcap");
        let mut data = b"\x89MCAP0\r\n".to_vec();
        data.extend_from_slice(&bytes);
        std::fs::write(&p, &data).unwrap();
        let _ = mcap::list(&p, &[]);
        std::fs::write(&p, &bytes).unwrap();
        read_every_scan(&p);
    }

    #[test]
    fn random_bytes_never_panic_the_pointcloud2_decoder(bytes in proptest::collection::vec(any::<u8>(), 0..512)) {
        for enc in [Encoding::Cdr, Encoding::Ros1, Encoding::FoxgloveProtobuf] {
            if let Ok(m) = mcap::decode_message(&bytes, enc) {
                let _ = m.to_scan();
            }
        }
    }

    #[test]
    fn mutated_valid_messages_never_panic(pos in 0usize..200, val in any::<u8>(), cut in 0usize..220) {
        let scan = lasermix::core::scan::Scan { x: vec![1.0; 3], y: vec![2.0; 3], z: vec![0.5; 3], intensity: vec![0.1; 3], ..Default::default() };
        for enc in [Encoding::Cdr, Encoding::Ros1, Encoding::FoxgloveProtobuf] {
            let mut b = mcap::encode_message(&from_scan_xyzi(&scan, "velodyne", 1), enc);
            if pos < b.len() { b[pos] = val; }
            b.truncate(cut.min(b.len()));
            if let Ok(m) = mcap::decode_message(&b, enc) {
                let _ = m.to_scan();
            }
        }
    }
}

/// A nuScenes ring that is not a whole laser index (2.5, 7.99) fails the scan, as -1, NaN and 1e9
/// do (docs/formats.md: "ring must be a non-negative integer value"); before, it was truncated.
#[test]
fn a_fractional_nuscenes_ring_fails_the_scan() {
    for bad in [2.5f32, 7.99] {
        let dir = tempfile::tempdir().unwrap();
        copy_tree(&fixture("nuscenes-tiny"), dir.path());
        let lidar = dir.path().join("samples/LIDAR_TOP");
        let mut files: Vec<_> = std::fs::read_dir(&lidar)
            .unwrap()
            .map(|e| e.unwrap().path())
            .collect();
        files.sort();
        let mut b = std::fs::read(&files[0]).unwrap();
        b[16..20].copy_from_slice(&bad.to_le_bytes());
        std::fs::write(&files[0], &b).unwrap();
        let name = files[0].file_name().unwrap().to_string_lossy().into_owned();
        assert_fails(
            &["info", s(dir.path())],
            &name,
            &format!("point 0 has ring {bad}, not a laser index"),
        );
    }
}

/// A scan file of 0 bytes (with its 0-byte label file) is a valid scan of no points, and most
/// often a failed download: `info` warns of it, naming the first such scan (before: nothing).
#[test]
fn empty_scan_files_are_warned_of() {
    let d = kitti_copy();
    std::fs::write(d.path().join("sequences/00/velodyne/000001.bin"), b"").unwrap();
    std::fs::write(d.path().join("sequences/00/labels/000001.label"), b"").unwrap();
    let (code, _, err) = run(&["info", s(d.path())]);
    assert_eq!(code, 0, "{err}");
    assert!(
        err.contains("warning: 1 scans hold no points (first: 00/000001")
            && err.contains("000001.bin"),
        "{err}"
    );
    let v = common::json(&["info", s(d.path()), "--json"]);
    assert!(v["warnings"].to_string().contains("hold no points"), "{v}");
}

//! Issue 11, case 19: converting an MCAP recording of M messages costs work linear in M. The
//! measure is the reader's own count of unpacked chunks and their bytes
//! ([`lasermix::input::formats::mcap::work`]), which does not depend on timing; the scans read by the
//! dataset's index must be the very scans the streaming reader ([`mcap::read_scan_within`])
//! returns, and a recording changed or cut after it was listed fails with an error naming it.

mod common;
use lasermix::convert::{self, ConvertSpec};
use lasermix::core::kind::Kind;
use lasermix::core::scan::Scan;
use lasermix::input::dataset::{Dataset, LoadOptions, Points};
use lasermix::input::formats::mcap::{self, Encoding};
use lasermix::input::formats::pointcloud2::{from_scan_xyzi, PointCloud2};
use lasermix::input::labels::ClassIndexing;
use std::path::{Path, PathBuf};
use std::sync::Mutex;

/// The work counters are process-wide: the tests of this file run one at a time.
static SERIAL: Mutex<()> = Mutex::new(());

fn serial() -> std::sync::MutexGuard<'static, ()> {
    SERIAL.lock().unwrap_or_else(|e| e.into_inner())
}

/// A cloud of `points` points on a ring of radius 10 + k/10 m (a different cloud per message).
fn cloud(k: usize, points: usize) -> PointCloud2 {
    let n = points;
    let a = |i: usize| i as f32 * std::f32::consts::TAU / n as f32;
    let r = 10.0 + k as f32 / 10.0;
    let scan = Scan {
        x: (0..n).map(|i| r * a(i).cos()).collect(),
        y: (0..n).map(|i| r * a(i).sin()).collect(),
        z: (0..n).map(|i| (i % 64) as f32 * 0.05 - 1.5).collect(),
        intensity: (0..n).map(|i| ((i + k) % 100) as f32 / 100.0).collect(),
        ..Default::default()
    };
    from_scan_xyzi(&scan, "velodyne", k as i64)
}

/// A zstd recording of `m` messages of 2000 points on `/points`, one message per chunk.
fn recording(dir: &Path, m: usize) -> PathBuf {
    let p = dir.join(format!("rec-{m}.mcap"));
    let msgs: Vec<_> = (0..m)
        .map(|k| ("/points".to_string(), k as u64 + 1, cloud(k, 2000)))
        .collect();
    mcap::write_chunked(
        &p,
        Encoding::Cdr,
        Some(::mcap::Compression::Zstd),
        Some(1),
        &msgs,
    )
    .unwrap();
    p
}

/// Converts the recording (range images, as `convert` does by default) and returns the reader's
/// work it took.
fn convert_work(path: &Path, messages: usize) -> mcap::Work {
    let before = mcap::work();
    let ds = Dataset::open(path, &Default::default()).unwrap();
    assert_eq!(ds.scans.len(), messages);
    let spec = ConvertSpec {
        range: Some(lasermix::input::presets::range(Kind::Mcap)),
        voxel: None,
        indexing: ClassIndexing::Ignore0,
        load: LoadOptions::default(),
        sensor: None,
    };
    let out = tempfile::tempdir().unwrap();
    let all: Vec<usize> = (0..ds.scans.len()).collect();
    let report = convert::run(&ds, &all, &spec, out.path(), &|_, _| {});
    assert_eq!((report.done, report.failed), (messages, 0));
    let after = mcap::work();
    mcap::Work {
        chunks_decompressed: after.chunks_decompressed - before.chunks_decompressed,
        bytes_decompressed: after.bytes_decompressed - before.bytes_decompressed,
    }
}

#[test]
fn converting_a_recording_is_linear_in_its_messages() {
    let _one = serial();
    let d = tempfile::tempdir().unwrap();
    let (small, large) = (recording(d.path(), 50), recording(d.path(), 200));
    let w50 = convert_work(&small, 50);
    let w200 = convert_work(&large, 200);
    eprintln!("work for 50 messages: {w50:?}; for 200: {w200:?}");
    let chunks = w200.chunks_decompressed as f64 / w50.chunks_decompressed as f64;
    let bytes = w200.bytes_decompressed as f64 / w50.bytes_decompressed as f64;
    // linear: 4× the messages, 4× the work (quadratic would be 16×)
    assert!(
        (3.5..=4.5).contains(&chunks),
        "chunks unpacked grew {chunks}×"
    );
    assert!((3.5..=4.5).contains(&bytes), "bytes unpacked grew {bytes}×");
    // and a small constant per message: listing checks and parses each chunk once (the first
    // chunk also holds the schema and channel), each scan unpacks its own chunk once
    assert!(
        w200.chunks_decompressed <= 3 * 201,
        "{} chunks unpacked for 200 messages",
        w200.chunks_decompressed
    );
}

/// Recordings in every encoding and compression, with two topics, several messages per chunk
/// and one unchunked.
fn varied_recordings(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    let msgs: Vec<_> = (0..12)
        .map(|k| {
            let topic = if k % 3 == 0 { "/b" } else { "/a" };
            (topic.to_string(), 100 + k as u64, cloud(k, 300 + 7 * k))
        })
        .collect();
    for (e, enc) in [Encoding::Cdr, Encoding::Ros1, Encoding::FoxgloveProtobuf]
        .into_iter()
        .enumerate()
    {
        for (c, comp) in [
            None,
            Some(::mcap::Compression::Zstd),
            Some(::mcap::Compression::Lz4),
        ]
        .into_iter()
        .enumerate()
        {
            // one message per chunk, and about four per chunk
            for (s, size) in [Some(1), Some(12_000)].into_iter().enumerate() {
                let p = dir.join(format!("v-{e}-{c}-{s}.mcap"));
                mcap::write_chunked(&p, enc, comp, size, &msgs).unwrap();
                out.push(p);
            }
        }
    }
    // no chunks: every message a top-level record
    let p = dir.join("unchunked.mcap");
    let mut buf = std::io::Cursor::new(Vec::new());
    {
        let mut w = ::mcap::WriteOptions::new()
            .use_chunks(false)
            .create(&mut buf)
            .unwrap();
        let schema = w
            .add_schema("sensor_msgs/msg/PointCloud2", "ros2msg", b"")
            .unwrap();
        let ch = w
            .add_channel(schema, "/a", "cdr", &Default::default())
            .unwrap();
        for (k, (_, t, m)) in msgs.iter().enumerate() {
            let header = ::mcap::records::MessageHeader {
                channel_id: ch,
                sequence: k as u32,
                log_time: *t,
                publish_time: *t,
            };
            w.write_to_known_channel(&header, &mcap::encode_message(m, Encoding::Cdr))
                .unwrap();
        }
        w.finish().unwrap();
    }
    std::fs::write(&p, buf.into_inner()).unwrap();
    out.push(p);
    out
}

#[test]
fn scans_read_by_the_index_are_the_streaming_readers_scans() {
    let _one = serial();
    let d = tempfile::tempdir().unwrap();
    for p in varied_recordings(d.path()) {
        let ds = Dataset::open(&p, &Default::default()).unwrap();
        assert!(ds.warnings.is_empty() && ds.failed.is_empty(), "{p:?}");
        assert_eq!(ds.scans.len(), 12, "{p:?}");
        for r in &ds.scans {
            let Points::Mcap {
                file,
                topic,
                index,
                at,
            } = &r.points
            else {
                panic!("not an MCAP scan")
            };
            assert!(at.is_some(), "{p:?}: {} was listed without its place", r.id);
            let loaded = ds.load(r, LoadOptions::default()).unwrap();
            let (streamed, skipped) = mcap::read_scan_within(file, topic, *index, None).unwrap();
            assert_eq!(loaded.scan, streamed, "{p:?}: {}", r.id);
            assert_eq!(loaded.skipped_nan, skipped);
        }
    }
}

/// Reads every scan of `ds` through the dataset (by its index): returns the chunks that unpacked,
/// after checking each scan against the streaming reader's.
fn load_all(ds: &Dataset) -> u64 {
    let before = mcap::work().chunks_decompressed;
    let loaded: Vec<_> = ds
        .scans
        .iter()
        .map(|r| ds.load(r, LoadOptions::default()).unwrap().scan)
        .collect();
    let unpacked = mcap::work().chunks_decompressed - before;
    for (r, scan) in ds.scans.iter().zip(loaded) {
        let Points::Mcap {
            file, topic, index, ..
        } = &r.points
        else {
            panic!("not an MCAP scan")
        };
        let streamed = mcap::read_scan_within(file, topic, *index, None).unwrap().0;
        assert_eq!(scan, streamed, "{}", r.id);
    }
    unpacked
}

#[test]
fn each_scan_unpacks_its_own_chunk_only() {
    let _one = serial();
    let d = tempfile::tempdir().unwrap();
    let p = recording(d.path(), 40);
    let ds = Dataset::open(&p, &Default::default()).unwrap();
    assert_eq!(load_all(&ds), 40);
    // several messages per chunk: still one chunk per scan
    let msgs: Vec<_> = (0..40)
        .map(|k| ("/points".to_string(), k as u64, cloud(k, 200)))
        .collect();
    let q = d.path().join("shared-chunks.mcap");
    mcap::write_chunked(&q, Encoding::Cdr, None, Some(20_000), &msgs).unwrap();
    let ds = Dataset::open(&q, &Default::default()).unwrap();
    assert_eq!(load_all(&ds), 40);
}

/// A recording cut inside a chunk keeps the messages of the complete chunks before it, with a
/// warning naming the file and the offset; each of them reads from its own chunk.
#[test]
fn a_truncated_recording_reads_its_complete_messages_from_their_chunks() {
    let _one = serial();
    let d = tempfile::tempdir().unwrap();
    let p = recording(d.path(), 30);
    let bytes = std::fs::read(&p).unwrap();
    let cut = d.path().join("cut.mcap");
    std::fs::write(&cut, &bytes[..bytes.len() * 3 / 5]).unwrap();
    let ds = Dataset::open(&cut, &Default::default()).unwrap();
    assert!(
        (1..30).contains(&ds.scans.len()),
        "{} scans",
        ds.scans.len()
    );
    assert_eq!(ds.warnings.len(), 1);
    let w = &ds.warnings[0];
    assert!(
        w.contains(&cut.display().to_string()) && w.contains("at offset"),
        "{w}"
    );
    assert_eq!(load_all(&ds), ds.scans.len() as u64);
}

/// A recording changed after it was listed: the scans read from where they were listed fail
/// with an error naming the file, the others still read.
#[test]
fn a_recording_changed_after_listing_fails_naming_it() {
    let _one = serial();
    let d = tempfile::tempdir().unwrap();
    let p = recording(d.path(), 10);
    let ds = Dataset::open(&p, &Default::default()).unwrap();
    let bytes = std::fs::read(&p).unwrap();
    // cut after the first half: the later chunks are gone
    std::fs::write(&p, &bytes[..bytes.len() / 2]).unwrap();
    let results: Vec<_> = ds
        .scans
        .iter()
        .map(|r| ds.load(r, LoadOptions::default()))
        .collect();
    assert!(results[0].is_ok());
    let err = results[9].as_ref().unwrap_err().to_string();
    assert!(
        err.starts_with(&format!("{}: corrupt MCAP", p.display())),
        "{err}"
    );
    // a different recording in its place: no scan is taken from a record that is not its own
    let other: Vec<_> = (0..10)
        .map(|k| ("/points".to_string(), 1000 + k as u64, cloud(k, 500)))
        .collect();
    mcap::write_chunked(&p, Encoding::Cdr, None, Some(1), &other).unwrap();
    for r in &ds.scans {
        let err = ds.load(r, LoadOptions::default()).unwrap_err().to_string();
        assert!(
            err.contains(&p.display().to_string()) && err.contains("corrupt MCAP"),
            "{err}"
        );
    }
}

proptest::proptest! {
    #![proptest_config(proptest::prelude::ProptestConfig::with_cases(
        common::proptest_cases(64)
    ))]

    /// A recording mutated after it was listed (bytes overwritten, a length written anywhere,
    /// the file cut): reading its scans from their listed places never panics, and what is read
    /// is checked like the listing (budget, chunk sizes, fields) before it is decoded.
    #[test]
    fn a_recording_mutated_after_listing_never_panics(
        edits in proptest::collection::vec((proptest::prelude::any::<usize>(), proptest::prelude::any::<u64>(), 0u8..3), 1..4),
        compression in 0usize..3,
    ) {
        let _one = serial();
        let d = tempfile::tempdir().unwrap();
        let p = d.path().join("m.mcap");
        let comp = [None, Some(::mcap::Compression::Zstd), Some(::mcap::Compression::Lz4)][compression];
        let msgs: Vec<_> = (0..6)
            .map(|k| ("/p".to_string(), k as u64, cloud(k, 50)))
            .collect();
        mcap::write_chunked(&p, Encoding::Cdr, comp, Some(2_000), &msgs).unwrap();
        let ds = Dataset::open(&p, &Default::default()).unwrap();
        let mut b = std::fs::read(&p).unwrap();
        for (pos, val, kind) in edits {
            let n = b.len();
            match kind {
                0 if n > 0 => b[pos % n] = val as u8,
                1 if n >= 8 => {
                    let at = pos % (n - 7);
                    b[at..at + 8].copy_from_slice(&val.to_le_bytes());
                }
                _ => b.truncate(pos % (n + 1)),
            }
        }
        std::fs::write(&p, &b).unwrap();
        let opts = LoadOptions { max_record_bytes: Some(1 << 20), ..Default::default() };
        for r in &ds.scans {
            if let Ok(l) = ds.load(r, opts) {
                // a decoded scan stays within the budget (16 bytes a point)
                proptest::prop_assert!(l.scan.len() * 16 <= 1 << 20);
            }
        }
    }
}

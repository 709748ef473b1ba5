//! Untrusted MCAP recordings (issue 15): no size or count inside a file chooses what lasermix
//! allocates or waits for. Each crafted file is written here, byte by byte where it lies, and the
//! binary must refuse it cleanly within 5 s and 512 MiB; a bounded fuzz mutates the same files.

mod common;
use common::{fails_limited, s};
use lasermix::input::formats::mcap;
use lasermix::input::formats::pointcloud2::{
    from_scan_xyzi, Encoding, PointCloud2, PointField, INT8,
};
use proptest::prelude::*;
use std::path::Path;

const MAGIC: &[u8] = b"\x89MCAP0\r\n";

fn record(out: &mut Vec<u8>, op: u8, body: &[u8]) {
    out.push(op);
    out.extend_from_slice(&(body.len() as u64).to_le_bytes());
    out.extend_from_slice(body);
}

fn string(out: &mut Vec<u8>, s: &str) {
    out.extend_from_slice(&(s.len() as u32).to_le_bytes());
    out.extend_from_slice(s.as_bytes());
}

/// A Chunk record body: times, the declared uncompressed size, CRC 0, the compression, the records.
fn chunk_body(uncompressed_size: u64, compression: &str, records: &[u8]) -> Vec<u8> {
    let mut b = Vec::new();
    b.extend_from_slice(&0u64.to_le_bytes());
    b.extend_from_slice(&0u64.to_le_bytes());
    b.extend_from_slice(&uncompressed_size.to_le_bytes());
    b.extend_from_slice(&0u32.to_le_bytes());
    string(&mut b, compression);
    b.extend_from_slice(&(records.len() as u64).to_le_bytes());
    b.extend_from_slice(records);
    b
}

/// Magic, a Header record, the given chunk, a DataEnd record, the end magic. The chunk is at offset 25.
fn recording_with_chunk(chunk: &[u8]) -> Vec<u8> {
    let mut f = MAGIC.to_vec();
    let mut header = Vec::new();
    string(&mut header, "");
    string(&mut header, "crafted");
    record(&mut f, 0x01, &header);
    record(&mut f, 0x06, chunk);
    record(&mut f, 0x0F, &0u32.to_le_bytes());
    f.extend_from_slice(MAGIC);
    f
}

const CHUNK_OFFSET: usize = 8 + 9 + 4 + 4 + 7;

/// Case 7: a zstd or lz4 chunk declaring 64 uncompressed bytes from 0 compressed bytes.
fn empty_compressed_chunk(compression: &str) -> Vec<u8> {
    recording_with_chunk(&chunk_body(64, compression, &[]))
}

/// Case 8: a chunk (uncompressed, or zstd) whose Message record claims `len` bytes.
fn record_length_bomb(len: u64, compression: &str) -> Vec<u8> {
    let mut records = vec![0x05];
    records.extend_from_slice(&len.to_le_bytes());
    records.extend_from_slice(&[1, 0, 0, 0, 0, 0]); // channel id, sequence
    records.extend_from_slice(&[0; 16]); // log and publish time
    let n = records.len() as u64;
    if compression == "zstd" {
        records = zstd_frame(&records, 0);
    }
    recording_with_chunk(&chunk_body(n, compression, &records))
}

/// A zstd frame (hand-written: a raw block, then RLE blocks of 128 KiB) whose content is
/// `prefix` followed by `zeros` zero bytes.
fn zstd_frame(prefix: &[u8], zeros: u64) -> Vec<u8> {
    let mut f = vec![0x28, 0xB5, 0x2F, 0xFD, 0x00, 0x38]; // magic, no content size, 2^17 window
    let block = |f: &mut Vec<u8>, kind: u32, size: u32, last: bool| {
        let h = (size << 3) | (kind << 1) | last as u32;
        f.extend_from_slice(&h.to_le_bytes()[..3]);
    };
    block(&mut f, 0, prefix.len() as u32, zeros == 0);
    f.extend_from_slice(prefix);
    let mut left = zeros;
    while left > 0 {
        let n = left.min(1 << 17);
        left -= n;
        block(&mut f, 1, n as u32, left == 0);
        f.push(0);
    }
    f
}

/// Case 8: a zstd chunk of zeros holding one Message record of `message_len` bytes, declaring
/// `declared` uncompressed bytes.
fn zstd_zero_bomb(message_len: u64, declared: u64) -> Vec<u8> {
    let mut head = vec![0x05];
    head.extend_from_slice(&message_len.to_le_bytes());
    head.extend_from_slice(&[1, 0, 0, 0, 0, 0]);
    head.extend_from_slice(&[0; 16]);
    let zeros = message_len - 22;
    recording_with_chunk(&chunk_body(declared, "zstd", &zstd_frame(&head, zeros)))
}

fn write(dir: &Path, name: &str, bytes: &[u8]) -> String {
    let p = dir.join(name);
    std::fs::write(&p, bytes).unwrap();
    s(&p).to_string()
}

fn int8_cloud(points: usize, point_step: u32, offsets: [u32; 3]) -> PointCloud2 {
    let fields = ["x", "y", "z"]
        .iter()
        .zip(offsets)
        .map(|(n, offset)| PointField {
            name: n.to_string(),
            offset,
            datatype: INT8,
            count: 1,
        })
        .collect();
    PointCloud2 {
        stamp_sec: 1,
        stamp_nsec: 0,
        frame_id: "v".into(),
        height: 1,
        width: points as u32,
        fields,
        is_bigendian: false,
        point_step,
        row_step: point_step * points as u32,
        data: vec![1; points * point_step as usize],
        is_dense: true,
    }
}

/// A recording of one cloud in an uncompressed chunk (a compressed one of such regular data would
/// pass the chunk's ratio bound).
fn cloud_recording(dir: &Path, name: &str, cloud: PointCloud2) -> String {
    let p = dir.join(name);
    mcap::write_compressed(&p, Encoding::Cdr, None, &[("/p".into(), 1, cloud)]).unwrap();
    s(&p).to_string()
}

#[test]
fn empty_compressed_chunks_are_refused_not_spun_on() {
    let d = tempfile::tempdir().unwrap();
    for comp in ["zstd", "lz4"] {
        let f = write(
            d.path(),
            &format!("{comp}.mcap"),
            &empty_compressed_chunk(comp),
        );
        let want = format!(
            "{f}: corrupt MCAP: chunk at offset {CHUNK_OFFSET} declares 64 uncompressed bytes from 0 compressed bytes"
        );
        fails_limited(&["info", &f], 2, &want);
        let out = d.path().join("out");
        fails_limited(&["convert", &f, "--out", s(&out)], 2, &want);
    }
    // one such file in a folder stops the folder's listing with the same error
    let folder = d.path().join("folder");
    std::fs::create_dir(&folder).unwrap();
    let f = write(&folder, "hang.mcap", &empty_compressed_chunk("zstd"));
    fails_limited(&["info", s(&folder)], 2, &format!("{f}: corrupt MCAP"));
}

#[test]
fn a_record_claiming_gigabytes_inside_a_chunk_is_refused() {
    let d = tempfile::tempdir().unwrap();
    for (len, comp) in [
        (3_000_000_000u64, "zstd"),
        (5_000_000_000, "zstd"),
        (3_000_000_000, ""),
    ] {
        let f = write(d.path(), "len.mcap", &record_length_bomb(len, comp));
        fails_limited(
            &["info", &f],
            2,
            &format!(
                "{f}: MCAP: a record (opcode 0x05) in the chunk at offset {CHUNK_OFFSET} claims {len} bytes, over the record budget of 536870912; --max-record-bytes raises the budget"
            ),
        );
    }
    // under the budget, a claim past the chunk's bytes is refused all the same
    let f = write(d.path(), "len.mcap", &record_length_bomb(400 << 20, ""));
    fails_limited(&["info", &f], 2, "more than the chunk holds");
}

#[test]
fn zstd_zero_bombs_are_refused_before_decompressing() {
    let d = tempfile::tempdir().unwrap();
    // an honest declaration of 2 GB: over the budget
    let f = write(
        d.path(),
        "bomb.mcap",
        &zstd_zero_bomb(2_000_000_000, 2_000_000_009),
    );
    assert!(std::fs::metadata(&f).unwrap().len() < 70_000);
    fails_limited(
        &["info", &f],
        2,
        &format!(
            "{f}: MCAP: chunk at offset {CHUNK_OFFSET} declares 2000000009 uncompressed bytes, over the record budget of 536870912; --max-record-bytes raises the budget"
        ),
    );
    // a lying declaration (64 KiB): the record's own claim is refused
    let f = write(
        d.path(),
        "liar.mcap",
        &zstd_zero_bomb(2_000_000_000, 64 << 10),
    );
    fails_limited(
        &["info", &f],
        2,
        "claims 2000000000 bytes, over the record budget",
    );
    // under the budget but past the ratio bound: 400 MiB from a few KiB
    let f = write(
        d.path(),
        "ratio.mcap",
        &zstd_zero_bomb(400 << 20, (400 << 20) + 9),
    );
    fails_limited(&["info", &f], 2, "(at most 1000× + 1048576 is accepted)");
    // and a smaller budget refuses a smaller message
    let f = write(
        d.path(),
        "small.mcap",
        &zstd_zero_bomb(4 << 20, (4 << 20) + 9),
    );
    fails_limited(
        &["info", &f, "--max-record-bytes", "1048576"],
        2,
        "declares 4194313 uncompressed bytes, over the record budget of 1048576; --max-record-bytes",
    );
}

/// A Channel record whose topic claims 4 GiB: the `mcap` crate allocates a field's declared
/// length before it compares it with the record, so a 100-byte file cost 4 GiB (abort).
fn channel_with_topic_bomb() -> Vec<u8> {
    let mut ch = vec![1, 0, 1, 0];
    ch.extend_from_slice(&0xFFFF_FFFFu32.to_le_bytes());
    ch.extend_from_slice(b"abc");
    let mut r = Vec::new();
    record(&mut r, 0x04, &ch);
    r
}

#[test]
fn length_prefixed_fields_cannot_claim_more_than_their_record() {
    let d = tempfile::tempdir().unwrap();
    // at the top level: a Header, a Schema, a Channel, Metadata, an Attachment
    let bomb = 0xFFFF_FFFFu32.to_le_bytes();
    let cases: Vec<(u8, Vec<u8>, &str)> = vec![
        (
            0x01,
            bomb.to_vec(),
            "(opcode 0x01): the profile of 4294967295 bytes",
        ),
        (
            0x03,
            [&[1, 0][..], &bomb, b"xyz"].concat(),
            "(opcode 0x03): the schema name of 4294967295 bytes",
        ),
        (
            0x0C,
            [&bomb[..], b"x"].concat(),
            "(opcode 0x0c): the metadata name of 4294967295 bytes",
        ),
        (
            0x09,
            [&[0; 16][..], &bomb].concat(),
            "(opcode 0x09): the attachment name of 4294967295 bytes",
        ),
    ];
    for (k, (op, body, says)) in cases.into_iter().enumerate() {
        let mut f = MAGIC.to_vec();
        record(&mut f, op, &body);
        f.extend_from_slice(MAGIC);
        let p = write(d.path(), &format!("field{k}.mcap"), &f);
        fails_limited(&["info", &p], 2, says);
    }
    let mut f = MAGIC.to_vec();
    f.extend_from_slice(&channel_with_topic_bomb());
    f.extend_from_slice(MAGIC);
    let p = write(d.path(), "topic.mcap", &f);
    fails_limited(
        &["info", &p],
        2,
        "(opcode 0x04): the topic of 4294967295 bytes",
    );
    // inside a chunk, plain and zstd-compressed
    let inner = channel_with_topic_bomb();
    for (name, comp, data) in [
        ("plain", "", inner.clone()),
        ("zstd", "zstd", zstd::bulk::compress(&inner, 3).unwrap()),
    ] {
        let f = recording_with_chunk(&chunk_body(inner.len() as u64, comp, &data));
        let p = write(d.path(), &format!("chunk-{name}.mcap"), &f);
        fails_limited(
            &[
                "convert",
                &p,
                "--out",
                &format!("{}/out-{name}", d.path().display()),
            ],
            2,
            "record at byte 0 of its records (opcode 0x04): the topic of 4294967295 bytes",
        );
    }
}

#[test]
fn top_level_records_must_fit_the_file() {
    let d = tempfile::tempdir().unwrap();
    let mut f = MAGIC.to_vec();
    f.push(0x01);
    f.extend_from_slice(&400_000_000u64.to_le_bytes());
    f.extend_from_slice(&[0; 40]);
    let p = write(d.path(), "top.mcap", &f);
    fails_limited(
        &["info", &p],
        2,
        "record at offset 8 (opcode 0x01) claims 400000000 bytes, but the file has 40 after it",
    );
}

#[test]
fn one_byte_points_cannot_blow_a_cloud_up() {
    let d = tempfile::tempdir().unwrap();
    // 16 M points of 1 byte, x, y and z all at offset 0: a 16 MB file decoding to 256 MB of
    // columns (and more in convert)
    let f = cloud_recording(d.path(), "step1.mcap", int8_cloud(16 << 20, 1, [0, 0, 0]));
    let out = d.path().join("out");
    fails_limited(
        &["convert", &f, "--out", s(&out)],
        1,
        "fields x (offset 0) and y (offset 0) overlap",
    );
}

#[test]
fn decoded_scans_are_bounded_by_the_budget() {
    let d = tempfile::tempdir().unwrap();
    // 1 M points of 3 bytes decode to 16 MB of columns: over a budget of 8 MiB
    let f = cloud_recording(d.path(), "step3.mcap", int8_cloud(1 << 20, 3, [0, 1, 2]));
    let out = d.path().join("out");
    fails_limited(
        &["convert", &f, "--out", s(&out), "--max-record-bytes", "8388608"],
        1,
        "1048576 points would decode to 16777216 bytes, over the record budget of 8388608; --max-record-bytes raises the budget",
    );
    let cloud = int8_cloud(1 << 20, 3, [0, 1, 2]);
    assert!(cloud.to_scan_within(8 << 20).is_err());
    assert_eq!(cloud.to_scan_within(16 << 20).unwrap().0.len(), 1 << 20);
}

#[test]
fn a_valid_recording_still_reads_under_a_tight_budget() {
    let d = tempfile::tempdir().unwrap();
    let scan = lasermix::core::scan::Scan {
        x: vec![1.0; 1000],
        y: vec![2.0; 1000],
        z: vec![0.5; 1000],
        intensity: vec![0.1; 1000],
        ..Default::default()
    };
    let p = d.path().join("ok.mcap");
    mcap::write(
        &p,
        Encoding::Cdr,
        &[("/p".into(), 1, from_scan_xyzi(&scan, "v", 1))],
    )
    .unwrap();
    assert_eq!(mcap::list_within(&p, &[], Some(64 << 10)).unwrap().len(), 1);
    assert_eq!(
        mcap::read_scan_within(&p, "/p", 0, Some(64 << 10))
            .unwrap()
            .0,
        scan
    );
    let err = mcap::read_scan_within(&p, "/p", 0, Some(8 << 10)).unwrap_err();
    assert!(
        err.to_string().contains("over the record budget of 8192"),
        "{err}"
    );
}

/// The seeds of the fuzz: the crafted files, a valid recording of each encoding and
/// compression, and the real sample recording when present.
fn seeds() -> Vec<Vec<u8>> {
    let mut v = vec![
        [MAGIC, &channel_with_topic_bomb()[..], MAGIC].concat(),
        empty_compressed_chunk("zstd"),
        empty_compressed_chunk("lz4"),
        record_length_bomb(3_000_000_000, ""),
        record_length_bomb(3_000_000_000, "zstd"),
        record_length_bomb(100, "zstd"),
        zstd_zero_bomb(2_000_000_000, 2_000_000_009),
        zstd_zero_bomb(4000, 4009),
        recording_with_chunk(&chunk_body(64, "zstd", &zstd_frame(&[5; 20], 100))),
    ];
    let d = tempfile::tempdir().unwrap();
    let scan = lasermix::core::scan::Scan {
        x: vec![1.0, 2.0, f32::NAN],
        y: vec![2.0; 3],
        z: vec![0.5; 3],
        intensity: vec![0.1; 3],
        ..Default::default()
    };
    let p = d.path().join("v.mcap");
    for enc in [Encoding::Cdr, Encoding::Ros1, Encoding::FoxgloveProtobuf] {
        for comp in [
            None,
            Some(::mcap::Compression::Zstd),
            Some(::mcap::Compression::Lz4),
        ] {
            let msgs = [
                ("/p".to_string(), 1, from_scan_xyzi(&scan, "v", 1)),
                ("/p".to_string(), 2, int8_cloud(4, 3, [0, 1, 2])),
            ];
            mcap::write_compressed(&p, enc, comp, &msgs).unwrap();
            v.push(std::fs::read(&p).unwrap());
        }
    }
    if let Some(real) = common::shared("mcap/kitti-000000-ros2.mcap") {
        v.push(std::fs::read(real).unwrap());
    }
    v
}

/// One mutation: overwrite a byte, write a u64 (a length) at a place, or cut the file.
#[derive(Clone, Debug)]
enum Edit {
    Byte(usize, u8),
    Length(usize, u64),
    Cut(usize),
}

fn edit() -> impl Strategy<Value = Edit> {
    prop_oneof![
        (any::<usize>(), any::<u8>()).prop_map(|(p, b)| Edit::Byte(p, b)),
        (
            any::<usize>(),
            prop_oneof![0u64..256, any::<u64>(), Just(u64::MAX), Just(3_000_000_000)]
        )
            .prop_map(|(p, v)| Edit::Length(p, v)),
        any::<usize>().prop_map(Edit::Cut),
    ]
}

/// Reads every message the recording lists as a scan, under the default budget.
fn read_every_scan(p: &Path) {
    if let Ok(messages) = mcap::list(p, &[]) {
        for m in messages {
            let _ = mcap::read_scan(p, &m.topic, m.index);
        }
    }
}

fn fuzz_one(bytes: &[u8]) {
    let d = tempfile::tempdir().unwrap();
    let p = d.path().join("fuzz.mcap");
    std::fs::write(&p, bytes).unwrap();
    let _ = mcap::list_within(&p, &[], Some(16 << 20));
    read_every_scan(&p);
    if let Ok(ds) = lasermix::input::dataset::Dataset::open(&p, &Default::default()) {
        let opts = lasermix::input::dataset::LoadOptions {
            max_record_bytes: Some(16 << 20),
            ..Default::default()
        };
        for r in ds.scans.iter().take(4) {
            let _ = ds.load(r, opts);
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(common::proptest_cases(300)))]

    /// Mutated crafted and valid recordings: never a panic (the limits of the binary tests keep
    /// hangs and blow-ups visible as slow or failing cases).
    #[test]
    fn mutated_recordings_never_panic(seed in any::<prop::sample::Index>(), edits in prop::collection::vec(edit(), 1..4)) {
        let seeds = seeds();
        let mut b = seeds[seed.index(seeds.len())].clone();
        for e in edits {
            match e {
                Edit::Byte(p, v) if !b.is_empty() => { let n = b.len(); b[p % n] = v },
                Edit::Length(p, v) if b.len() >= 8 => {
                    let at = p % (b.len() - 7);
                    b[at..at + 8].copy_from_slice(&v.to_le_bytes());
                }
                Edit::Cut(p) => { let n = b.len() + 1; b.truncate(p % n) },
                _ => {}
            }
        }
        fuzz_one(&b);
    }

    /// Mutated PointCloud2 and foxglove payloads: decoding never panics, and a decoded scan is
    /// never more than 22 bytes per 3 bytes of message data.
    #[test]
    fn mutated_payloads_never_panic_or_blow_up(pos in any::<usize>(), val in any::<u64>(), small in any::<bool>(), cut in any::<usize>()) {
        let scan = lasermix::core::scan::Scan { x: vec![1.0; 3], y: vec![2.0; 3], z: vec![0.5; 3], intensity: vec![0.1; 3], ..Default::default() };
        for base in [from_scan_xyzi(&scan, "velodyne", 1), int8_cloud(5, 3, [0, 1, 2])] {
            for enc in [Encoding::Cdr, Encoding::Ros1, Encoding::FoxgloveProtobuf] {
                let mut b = mcap::encode_message(&base, enc);
                let at = pos % b.len();
                if small {
                    b[at] = val as u8;
                } else if b.len() >= 4 {
                    let at = at.min(b.len() - 4);
                    b[at..at + 4].copy_from_slice(&(val as u32).to_le_bytes());
                }
                b.truncate(cut % (b.len() + 1));
                if let Ok(m) = mcap::decode_message(&b, enc) {
                    if let Ok((s, skipped)) = m.to_scan() {
                        prop_assert!((s.len() + skipped) * 3 <= m.data.len());
                    }
                }
            }
        }
    }
}

/// The file offset of the first Chunk record of an MCAP file (top-level records after the magic).
fn first_chunk(bytes: &[u8]) -> usize {
    let mut at = MAGIC.len();
    while at + 9 <= bytes.len() {
        let len = u64::from_le_bytes(bytes[at + 1..at + 9].try_into().unwrap()) as usize;
        if bytes[at] == 0x06 {
            return at;
        }
        at += 9 + len;
    }
    panic!("no chunk")
}

/// A chunk whose records are not those its `uncompressed_crc` was taken of (a damaged copy) is
/// refused, naming the chunk: flipped bits in the stored CRC of a zstd chunk, and in the records
/// of an uncompressed chunk whose CRC was kept. Before, both were read as good data (the trial's
/// convert of such a copy exited 0 with every array different).
#[test]
fn a_chunk_whose_crc_does_not_match_is_refused() {
    let d = tempfile::tempdir().unwrap();
    let scan = lasermix::core::scan::Scan {
        x: (0..1000).map(|i| 1.0 + i as f32 * 0.01).collect(),
        y: vec![2.0; 1000],
        z: vec![0.5; 1000],
        intensity: vec![0.1; 1000],
        ..Default::default()
    };
    let messages = [("/p".to_string(), 1, from_scan_xyzi(&scan, "v", 1))];
    for (name, compression) in [("zstd", Some(::mcap::Compression::Zstd)), ("none", None)] {
        let good = d.path().join(format!("{name}.mcap"));
        mcap::write_compressed(&good, Encoding::Cdr, compression, &messages).unwrap();
        let (code, _, err) = common::run(&["info", s(&good)]);
        assert_eq!(code, 0, "{err}");
        let mut bad = std::fs::read(&good).unwrap();
        let chunk = first_chunk(&bad);
        let crc_at = chunk + 9 + 24;
        let stored = u32::from_le_bytes(bad[crc_at..crc_at + 4].try_into().unwrap());
        assert_ne!(stored, 0, "the writer records a CRC");
        // zstd: the CRC itself; none: a byte of the records near the chunk's end
        let at = match compression {
            Some(_) => crc_at,
            None => {
                let len = u64::from_le_bytes(bad[chunk + 1..chunk + 9].try_into().unwrap());
                chunk + 9 + len as usize - 100
            }
        };
        bad[at] ^= 0x40;
        let path = d.path().join(format!("bad-{name}.mcap"));
        std::fs::write(&path, &bad).unwrap();
        let needle = format!("chunk at offset {chunk}: its records' CRC-32");
        // the one recording is unreadable: nothing to run on (exit 2)
        fails_limited(&["info", s(&path)], 2, &needle);
        fails_limited(
            &[
                "convert",
                s(&path),
                "--out",
                s(&d.path().join(format!("o-{name}"))),
            ],
            2,
            &needle,
        );
    }
}

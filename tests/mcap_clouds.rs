//! PointCloud2 MCAP recordings written by the tests themselves: ROS 1 flat and organised clouds,
//! NaN points, extra fields, a 48-byte point_step, big-endian data, every datatype, lz4 chunks.

mod common;
use lasermix::input::dataset::{Dataset, OpenOptions};
use lasermix::input::formats::mcap;
use lasermix::input::formats::pointcloud2::DecodeError;
use lasermix::input::formats::pointcloud2::*;

fn field(name: &str, offset: u32, datatype: u8) -> PointField {
    PointField {
        name: name.into(),
        offset,
        datatype,
        count: 1,
    }
}

fn cloud(
    height: u32,
    width: u32,
    point_step: u32,
    fields: Vec<PointField>,
    data: Vec<u8>,
    big: bool,
) -> PointCloud2 {
    PointCloud2 {
        stamp_sec: 1,
        stamp_nsec: 0,
        frame_id: "velodyne".into(),
        height,
        width,
        fields,
        is_bigendian: big,
        point_step,
        row_step: width * point_step,
        data,
        is_dense: false,
    }
}

#[test]
fn ros1_flat_cloud_decodes() {
    let n = 1000u32;
    let mut data = Vec::new();
    for i in 0..n {
        for v in [
            i as f32,
            -(i as f32),
            0.5 * i as f32,
            (i % 100) as f32 / 100.0,
        ] {
            data.extend_from_slice(&v.to_le_bytes());
        }
    }
    let fields = vec![
        field("x", 0, FLOAT32),
        field("y", 4, FLOAT32),
        field("z", 8, FLOAT32),
        field("intensity", 12, FLOAT32),
    ];
    let msg = cloud(1, n, 16, fields, data, false);
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("flat.mcap");
    mcap::write(
        &path,
        Encoding::Ros1,
        &[("/velodyne_points".into(), 5, msg)],
    )
    .unwrap();
    let ds = Dataset::open(&path, &OpenOptions::default()).unwrap();
    assert_eq!(ds.scans.len(), 1);
    assert_eq!(ds.scans[0].id, "/velodyne_points/0");
    assert_eq!(ds.scans[0].log_time, Some(5));
    let loaded = ds.load(&ds.scans[0], Default::default()).unwrap();
    // point 0 lies at the origin (a no-return point): dropped and counted (issue 11)
    assert_eq!(loaded.origin, 1);
    let scan = loaded.scan;
    assert_eq!(scan.len(), 999);
    assert_eq!(
        (scan.x[6], scan.y[6], scan.z[6], scan.intensity[6]),
        (7.0, -7.0, 3.5, 0.07)
    );
}

/// An organised 64×2048 cloud, 48-byte points: x, y, z (f32) at 0/4/8, padding, intensity f32 at 16,
/// ring u16 at 20, t u32 (ns) at 24, reflectivity u16 and an f64 `range` at 32 that lasermix ignores;
/// every 7th point NaN.
fn organised() -> (PointCloud2, Vec<[f32; 4]>, Vec<u16>) {
    let (h, w) = (64u32, 2048u32);
    let mut data = vec![0u8; (h * w * 48) as usize];
    let mut expect = Vec::new();
    let mut rings = Vec::new();
    for r in 0..h {
        for c in 0..w {
            let i = (r * w + c) as usize;
            let b = &mut data[i * 48..i * 48 + 48];
            let nan = i % 7 == 3;
            let p = [
                c as f32 * 0.01,
                r as f32,
                -1.5 + c as f32 * 1e-3,
                (c % 256) as f32,
            ];
            let xyz = if nan {
                [f32::NAN; 3]
            } else {
                [p[0], p[1], p[2]]
            };
            b[0..4].copy_from_slice(&xyz[0].to_le_bytes());
            b[4..8].copy_from_slice(&xyz[1].to_le_bytes());
            b[8..12].copy_from_slice(&xyz[2].to_le_bytes());
            b[16..20].copy_from_slice(&p[3].to_le_bytes());
            b[20..22].copy_from_slice(&(63 - r as u16).to_le_bytes());
            b[24..28].copy_from_slice(&(c * 48_828).to_le_bytes());
            b[28..30].copy_from_slice(&7u16.to_le_bytes());
            b[32..40].copy_from_slice(&123.0f64.to_le_bytes());
            if !nan {
                expect.push(p);
                rings.push(63 - r as u16);
            }
        }
    }
    let fields = vec![
        field("x", 0, FLOAT32),
        field("y", 4, FLOAT32),
        field("z", 8, FLOAT32),
        field("intensity", 16, FLOAT32),
        field("ring", 20, UINT16),
        field("t", 24, UINT32),
        field("reflectivity", 28, UINT16),
        field("range", 32, FLOAT64),
    ];
    (cloud(h, w, 48, fields, data, false), expect, rings)
}

#[test]
fn ros1_organised_cloud_with_nan_points_and_extra_fields_decodes() {
    let (msg, expect, rings) = organised();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("organised.mcap");
    mcap::write(
        &path,
        Encoding::Ros1,
        &[
            ("/os_cloud".into(), 1, msg.clone()),
            ("/os_cloud".into(), 2, msg),
        ],
    )
    .unwrap();
    let ds = Dataset::open(&path, &OpenOptions::default()).unwrap();
    assert_eq!(ds.scans.len(), 2);
    assert_eq!(ds.scans[1].id, "/os_cloud/1");
    let loaded = ds.load(&ds.scans[1], Default::default()).unwrap();
    let nan = 64 * 2048 - expect.len();
    assert_eq!(loaded.skipped_nan, nan);
    let scan = loaded.scan;
    assert_eq!(scan.len(), expect.len());
    for (i, p) in expect.iter().enumerate().step_by(997) {
        assert_eq!(
            [scan.x[i], scan.y[i], scan.z[i], scan.intensity[i]],
            *p,
            "point {i}"
        );
    }
    assert_eq!(scan.ring.as_ref().unwrap(), &rings);
    let t = scan.time.as_ref().unwrap();
    assert!(
        (t[1] - 48_828e-9).abs() < 1e-9,
        "t is nanoseconds, stored as seconds"
    );
    let v = common::json(&["info", path.to_str().unwrap(), "--json"]);
    assert_eq!(v["scans"], 2);
    assert_eq!(v["skipped_nan_points"], 2 * nan);
    assert_eq!(v["beams"]["count"], 64);
}

#[test]
fn big_endian_cdr_cloud_with_every_datatype_decodes() {
    // one point: x INT8, y UINT8, z INT16, intensity UINT16, ring INT32, time FLOAT64, all big-endian
    let mut b = vec![0u8; 24];
    b[0] = (-3i8) as u8;
    b[1] = 200;
    b[2..4].copy_from_slice(&(-1234i16).to_be_bytes());
    b[4..6].copy_from_slice(&60000u16.to_be_bytes());
    b[8..12].copy_from_slice(&17i32.to_be_bytes());
    b[16..24].copy_from_slice(&0.25f64.to_be_bytes());
    let fields = vec![
        field("x", 0, INT8),
        field("y", 1, UINT8),
        field("z", 2, INT16),
        field("intensity", 4, UINT16),
        field("ring", 8, INT32),
        field("time", 16, FLOAT64),
    ];
    let msg = cloud(1, 1, 24, fields, b, true);
    let back =
        mcap::decode_message(&mcap::encode_message(&msg, Encoding::Cdr), Encoding::Cdr).unwrap();
    let (scan, skipped) = back.to_scan().unwrap();
    assert_eq!(skipped, 0);
    assert_eq!(
        (scan.x[0], scan.y[0], scan.z[0], scan.intensity[0]),
        (-3.0, 200.0, -1234.0, 60000.0)
    );
    assert_eq!(scan.ring.unwrap()[0], 17);
    assert_eq!(scan.time.unwrap()[0], 0.25);
    // UINT32 and FLOAT32 big-endian too
    let mut b = vec![0u8; 12];
    b[0..4].copy_from_slice(&1.5f32.to_be_bytes());
    b[4..8].copy_from_slice(&7u32.to_be_bytes());
    b[8..12].copy_from_slice(&(-2.5f32).to_be_bytes());
    let msg = cloud(
        1,
        1,
        12,
        vec![
            field("x", 0, FLOAT32),
            field("y", 4, UINT32),
            field("z", 8, FLOAT32),
        ],
        b,
        true,
    );
    let (scan, _) = msg.to_scan().unwrap();
    assert_eq!((scan.x[0], scan.y[0], scan.z[0]), (1.5, 7.0, -2.5));
}

#[test]
fn layout_errors_name_the_problem() {
    let fields = vec![field("x", 0, FLOAT32), field("y", 4, FLOAT32)];
    let err = cloud(1, 1, 8, fields, vec![0; 8], false)
        .to_scan()
        .unwrap_err()
        .to_string();
    assert!(err.contains("no `z` field"), "{err}");
    let fields = vec![
        field("x", 0, FLOAT32),
        field("y", 4, FLOAT32),
        field("z", 8, FLOAT32),
    ];
    let err = cloud(2, 4, 12, fields.clone(), vec![0; 50], false)
        .to_scan()
        .unwrap_err()
        .to_string();
    assert!(err.contains("data holds 50 bytes"), "{err}");
    let err = cloud(1, 1, 10, fields, vec![0; 12], false)
        .to_scan()
        .unwrap_err()
        .to_string();
    assert!(err.contains("does not fit in point_step"), "{err}");
}

#[test]
fn layout_and_decode_errors_are_typed() {
    let fields = vec![
        field("x", 0, FLOAT32),
        field("y", 2, FLOAT32),
        field("z", 8, FLOAT32),
    ];
    let err = cloud(1, 1, 12, fields, vec![0; 12], false)
        .to_scan()
        .unwrap_err();
    assert_eq!(
        err,
        LayoutError::Overlap {
            a: "x",
            a_offset: 0,
            b: "y",
            b_offset: 2
        }
    );
    assert!(err.to_string().contains("overlap"), "{err}");
    let bytes = mcap::encode_message(
        &cloud(1, 1, 12, vec![field("x", 0, FLOAT32)], vec![0; 12], false),
        Encoding::Ros1,
    );
    let err = mcap::decode_message(&bytes[..10], Encoding::Ros1).unwrap_err();
    assert!(
        matches!(
            err,
            mcap::MessageError::PointCloud2(DecodeError::Truncated { offset: 8, .. })
        ),
        "{err:?}"
    );
}

#[test]
fn cdr_recording_with_two_topics_selects_by_topic() {
    let scan = lasermix::core::scan::Scan {
        x: vec![1.0; 10],
        y: vec![2.0; 10],
        z: vec![0.5; 10],
        intensity: vec![0.1; 10],
        ..Default::default()
    };
    let msg = from_scan_xyzi(&scan, "velo", 1);
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("two.mcap");
    mcap::write(
        &path,
        Encoding::Cdr,
        &[
            ("/a".into(), 1, msg.clone()),
            ("/b".into(), 2, msg.clone()),
            ("/a".into(), 3, msg),
        ],
    )
    .unwrap();
    assert_eq!(
        Dataset::open(&path, &OpenOptions::default())
            .unwrap()
            .scans
            .len(),
        3
    );
    let only_a = OpenOptions {
        topics: vec!["/a".into()],
        ..Default::default()
    };
    let ds = Dataset::open(&path, &only_a).unwrap();
    assert_eq!(
        ds.scans.iter().map(|s| s.id.as_str()).collect::<Vec<_>>(),
        vec!["/a/0", "/a/1"]
    );
}

#[test]
fn lz4_zstd_and_plain_chunks_read_alike() {
    let scan = lasermix::core::scan::Scan {
        x: vec![1.0, 2.0],
        y: vec![2.0, 3.0],
        z: vec![0.5, 0.0],
        intensity: vec![0.1, 0.2],
        ..Default::default()
    };
    let msg = from_scan_xyzi(&scan, "velo", 1);
    let dir = tempfile::tempdir().unwrap();
    for (name, c) in [
        ("lz4", Some(::mcap::Compression::Lz4)),
        ("zstd", Some(::mcap::Compression::Zstd)),
        ("plain", None),
    ] {
        let path = dir.path().join(format!("{name}.mcap"));
        mcap::write_compressed(&path, Encoding::Cdr, c, &[("/p".into(), 1, msg.clone())]).unwrap();
        let ds = Dataset::open(&path, &OpenOptions::default()).unwrap();
        assert_eq!(
            ds.load(&ds.scans[0], Default::default()).unwrap().scan,
            scan,
            "{name}"
        );
    }
}

#[test]
fn foxglove_point_cloud_messages_decode() {
    // x, y, z float32 at 0/4/8, intensity uint8 at 12, 16-byte stride
    let n = 500u32;
    let mut data = Vec::new();
    for i in 0..n {
        for v in [i as f32 * 0.1, 2.0, -1.0] {
            data.extend_from_slice(&v.to_le_bytes());
        }
        data.extend_from_slice(&[(i % 200) as u8, 0, 0, 0]);
    }
    let fields = vec![
        field("x", 0, FLOAT32),
        field("y", 4, FLOAT32),
        field("z", 8, FLOAT32),
        field("intensity", 12, UINT8),
    ];
    let msg = cloud(1, n, 16, fields, data, false);
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("foxglove.mcap");
    mcap::write(
        &path,
        Encoding::FoxgloveProtobuf,
        &[("/lidar".into(), 9, msg)],
    )
    .unwrap();
    let ds = Dataset::open(&path, &OpenOptions::default()).unwrap();
    assert_eq!(ds.scans.len(), 1);
    let scan = ds.load(&ds.scans[0], Default::default()).unwrap().scan;
    assert_eq!(scan.len(), 500);
    assert_eq!(
        (scan.x[10], scan.y[10], scan.z[10], scan.intensity[10]),
        (1.0, 2.0, -1.0, 10.0)
    );
    let v = common::json(&["info", path.to_str().unwrap(), "--json"]);
    assert_eq!(v["points"]["total"], 500);
}

/// Issue 11, case 16: a NaN intensity in a PointCloud2 names the intensity field and the point's
/// index in the message, counting the points before it that were skipped for NaN coordinates
/// (today's code named the index among the points kept: 4 here, not 7).
#[test]
fn a_nan_intensity_names_its_field_and_its_index_in_the_message() {
    let d = tempfile::tempdir().unwrap();
    for name in ["intensity", "reflectivity"] {
        let mut data = Vec::new();
        for i in 0..10 {
            let x = if [1, 2, 4].contains(&i) {
                f32::NAN
            } else {
                i as f32 + 1.0
            };
            let intensity = if i == 7 { f32::NAN } else { 0.5 };
            for v in [x, 2.0, 0.5, intensity] {
                data.extend_from_slice(&v.to_le_bytes());
            }
        }
        let fields = vec![
            field("x", 0, FLOAT32),
            field("y", 4, FLOAT32),
            field("z", 8, FLOAT32),
            field(name, 12, FLOAT32),
        ];
        let msg = cloud(1, 10, 16, fields, data, false);
        let path = d.path().join(format!("nan-{name}.mcap"));
        // the NaN cloud is message 1 of /p, after a clean one
        let clean = cloud(
            1,
            1,
            16,
            msg.fields.clone(),
            [1f32, 2.0, 3.0, 4.0]
                .iter()
                .flat_map(|v| v.to_le_bytes())
                .collect(),
            false,
        );
        mcap::write(
            &path,
            Encoding::Cdr,
            &[("/p".into(), 1, clean), ("/p".into(), 2, msg)],
        )
        .unwrap();
        let out = d.path().join(format!("out-{name}"));
        let (code, _, err) = common::run(&[
            "convert",
            path.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ]);
        assert_eq!(code, 1, "{err}");
        let want = format!(
            "{}: bad PointCloud2 message 1 on /p: point 7 has a non-finite intensity (field `{name}`); pass --drop-invalid to drop such points",
            path.display()
        );
        assert!(err.contains(&want), "want {want:?} in {err}");
        assert!(!err.contains("coordinate"), "{err}");
        // with --drop-invalid the point is dropped, after the three skipped
        let ds = Dataset::open(&path, &OpenOptions::default()).unwrap();
        let opts = lasermix::input::dataset::LoadOptions {
            drop_invalid: true,
            ..Default::default()
        };
        let l = ds.load(&ds.scans[1], opts).unwrap();
        assert_eq!((l.scan.len(), l.skipped_nan, l.dropped), (6, 3, 1));
        assert_eq!(l.scan.x, vec![1.0, 4.0, 6.0, 7.0, 9.0, 10.0]);
    }
}

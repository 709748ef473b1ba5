//! Sensors other than the HDL-64E (issue 11, case 10), `info`'s memory (case 21) and
//! `info --quiet`. The recordings are synthetic: `lasermix::synth::mcap` writes a sensor preset's
//! scans as its ROS driver publishes them (an OS1-64 as ouster-ros's organised 64×2048 cloud, ring
//! 0 the top beam, its missing returns at the origin; a VLP-16 as velodyne_pointcloud's flat cloud,
//! ring 0 the bottom beam). The numbers come from a real OS1-64 recording that is not in
//! `../shared/data`: 131,072 points per cloud, most of its no-return points at the origin.

mod common;
use common::{run, s};
use lasermix::input::formats::kitti;
use lasermix::input::formats::mcap;
use std::path::{Path, PathBuf};

fn preset(name: &str) -> &'static lasermix::input::presets::SensorPreset {
    lasermix::input::presets::sensor(name).unwrap()
}

/// A recording of `scans` clouds of `sensor` in `dir`.
fn recording(dir: &Path, sensor: &str, scans: usize, seed: u64) -> PathBuf {
    let path = dir.join(format!("{sensor}.mcap"));
    lasermix::synth::mcap::write_recording(&path, preset(sensor), scans, seed, None).unwrap();
    path
}

/// The clouds of a recording as they are stored (origin points included).
fn raw_scans(path: &Path, topic: &str, n: usize) -> Vec<lasermix::core::scan::Scan> {
    (0..n)
        .map(|i| mcap::read_scan(path, topic, i).unwrap().0)
        .collect()
}

fn at_origin(s: &lasermix::core::scan::Scan, i: usize) -> bool {
    s.x[i] == 0.0 && s.y[i] == 0.0 && s.z[i] == 0.0
}

fn read_npy_i32(path: &Path) -> (Vec<usize>, Vec<i32>) {
    let (h, data) = common::npy_raw(path);
    let v = data
        .chunks_exact(4)
        .map(|c| i32::from_le_bytes(c.try_into().unwrap()))
        .collect();
    (h.shape, v)
}

fn read_npy_f32(path: &Path) -> (Vec<usize>, Vec<f32>) {
    let (h, data) = common::npy_raw(path);
    let v = data
        .chunks_exact(4)
        .map(|c| f32::from_le_bytes(c.try_into().unwrap()))
        .collect();
    (h.shape, v)
}

#[test]
fn the_synthetic_ouster_recording_is_like_the_real_one() {
    let d = tempfile::tempdir().unwrap();
    let rec = recording(d.path(), "os1-64", 2, 11);
    let clouds = raw_scans(&rec, "/ouster/points", 2);
    for c in &clouds {
        // an organised 64×2048 cloud: every pixel is a point, the missing returns at the origin
        assert_eq!(c.len(), 64 * 2048);
        let origin = (0..c.len()).filter(|&i| at_origin(c, i)).count();
        assert!(origin > 10_000, "{origin} origin points");
        // ring 0 is the top row
        let ring = c.ring.as_ref().unwrap();
        assert_eq!((ring[0], ring[c.len() - 1]), (0, 63));
    }
}

#[test]
fn a_lasermix_pair_of_the_ouster_clouds_takes_30_to_70_percent_from_each() {
    let d = tempfile::tempdir().unwrap();
    let rec = recording(d.path(), "os1-64", 2, 11);
    let pairs = d.path().join("pairs.txt");
    std::fs::write(&pairs, "/ouster/points/0 /ouster/points/1 4\n").unwrap();
    let out = d.path().join("mix");
    let (code, stdout, err) = run(&["mix", s(&rec), "--pairs", s(&pairs), "--out", s(&out)]);
    assert_eq!(code, 0, "{err}");
    let clouds = raw_scans(&rec, "/ouster/points", 2);
    let origin: usize = clouds
        .iter()
        .map(|c| (0..c.len()).filter(|&i| at_origin(c, i)).count())
        .sum();
    let text = std::fs::read_to_string(out.join("mix.jsonl")).unwrap();
    let records: Vec<serde_json::Value> = text
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(records.len(), 2);
    let mut total = 0;
    for r in &records {
        let (a, points) = (r["from_a"].as_u64().unwrap(), r["points"].as_u64().unwrap());
        let share = a as f64 / points as f64;
        assert!(
            (0.3..=0.7).contains(&share),
            "output {} takes {a} of {points} points from A",
            r["output"]
        );
        total += points as usize;
        // no output point lies at the origin
        let id = r["output"].as_str().unwrap();
        let scan = kitti::read_bin(&out.join(format!("sequences/00/velodyne/{id}.bin"))).unwrap();
        assert!((0..scan.len()).all(|i| !at_origin(&scan, i)), "output {id}");
    }
    // the two outputs share out every returned point of A and B
    let all: usize = clouds.iter().map(|c| c.len()).sum();
    assert_eq!(total, all - origin);
    // the sensor used and the points dropped are printed and recorded
    assert!(
        stdout.contains("os1-64"),
        "the sensor used is printed: {stdout}"
    );
    assert!(
        stdout.contains(&format!("dropped {origin} returns at the origin")),
        "{stdout}"
    );
    for r in &records {
        assert_eq!(r["origin_points"], origin as u64);
        assert_eq!(r["sensor"]["name"], "os1-64");
        assert_eq!(r["sensor"]["ring_order"], "top-first");
    }
}

#[test]
fn converting_the_ouster_recording_uses_its_64_beams_and_projects_no_origin_point() {
    let d = tempfile::tempdir().unwrap();
    let rec = recording(d.path(), "os1-64", 1, 5);
    let cache = d.path().join("cache");
    let (code, _, err) = run(&[
        "convert",
        s(&rec),
        "--out",
        s(&cache),
        "--no-voxel",
        "--quiet",
    ]);
    assert_eq!(code, 0, "{err}");
    let raw = &raw_scans(&rec, "/ouster/points", 1)[0];
    let kept: Vec<usize> = (0..raw.len()).filter(|&i| !at_origin(raw, i)).collect();
    let dir = cache.join("scans/%2Fouster%2Fpoints/0");
    let (shape, pp) = read_npy_i32(&dir.join("point_pixel.npy"));
    assert_eq!(shape, vec![kept.len(), 2]);
    // every beam has its own row, in order: no point is clamped into row 0 (or 63) from outside
    // the FOV, and the top beam (ring 0) is row 0
    let ring = raw.ring.as_ref().unwrap();
    let mut rows_of_ring = vec![std::collections::BTreeSet::new(); 64];
    for (k, &i) in kept.iter().enumerate() {
        rows_of_ring[ring[i] as usize].insert(pp[2 * k]);
    }
    for (r, rows) in rows_of_ring.iter().enumerate() {
        assert_eq!(
            rows.iter().copied().collect::<Vec<_>>(),
            vec![r as i32],
            "ring {r}"
        );
    }
    // no pixel holds a range of 0 (the origin points are not projected)
    let (shape, range) = read_npy_f32(&dir.join("range.npy"));
    assert_eq!(shape, vec![5, 64, 2048]);
    assert!(range[..64 * 2048].iter().all(|&r| r != 0.0));
    // the sensor and the points dropped are recorded
    let m: serde_json::Value =
        serde_json::from_slice(&std::fs::read(cache.join("manifest.json")).unwrap()).unwrap();
    assert_eq!(m["params"]["sensor"]["name"], "os1-64");
    assert_eq!(m["params"]["range"]["height"], 64);
    assert_eq!(
        m["scans"][0]["origin_points"],
        (raw.len() - kept.len()) as u64
    );
}

/// convert says which image it writes: the sensor's, or the one `--range` and `--fov` make of it
/// (it used to print the sensor's 32×1800 image for a 32×1024 cache).
#[test]
fn convert_prints_the_range_image_it_writes() {
    let d = tempfile::tempdir().unwrap();
    let rec = recording(d.path(), "vlp32", 1, 5);
    for (extra, image) in [
        // the VLP-32C's beams, +15° / -25°, widened by half their mean spacing (40°/31/2)
        (vec![], "range image 32x1800, FOV +15.65° / -25.65°, rows by ring, for --sensor auto: vlp32"),
        (
            vec!["--range", "32x1024", "--fov", "20,-30", "--rows", "inclination"],
            "range image 32x1024, FOV +20.00° / -30.00°, rows by inclination, for --sensor auto: vlp32",
        ),
    ] {
        let cache = d.path().join(format!("cache{}", extra.len()));
        let mut args = vec!["convert", s(&rec), "--out", s(&cache), "--no-voxel"];
        args.extend(extra);
        let (code, out, err) = run(&args);
        assert_eq!(code, 0, "{err}");
        assert!(out.contains(image), "{out}");
    }
}

/// Converts `rec` with `--rows ring`, returning each kept point's (ring, row).
fn ring_rows(rec: &Path, topic: &str, extra: &[&str], out: &Path) -> Vec<(u16, i32)> {
    let mut args = vec![
        "convert",
        s(rec),
        "--out",
        s(out),
        "--rows",
        "ring",
        "--no-voxel",
    ];
    args.extend_from_slice(extra);
    args.push("--quiet");
    let (code, _, err) = run(&args);
    assert_eq!(code, 0, "{err}");
    let raw = &raw_scans(rec, topic, 1)[0];
    let kept: Vec<usize> = (0..raw.len()).filter(|&i| !at_origin(raw, i)).collect();
    let folder = format!("scans/{}/0", topic.replace('/', "%2F"));
    let (_, pp) = read_npy_i32(&out.join(folder).join("point_pixel.npy"));
    let ring = raw.ring.as_ref().unwrap();
    kept.iter()
        .enumerate()
        .map(|(k, &i)| (ring[i], pp[2 * k]))
        .collect()
}

#[test]
fn ring_rows_follow_each_sensors_ring_order() {
    let d = tempfile::tempdir().unwrap();
    // Ouster: ring 0 is the top beam, so row = ring
    let os = recording(d.path(), "os1-64", 1, 3);
    for (r, row) in ring_rows(&os, "/ouster/points", &[], &d.path().join("os")) {
        assert_eq!(row, r as i32);
    }
    // the same with the preset named
    let named = ring_rows(
        &os,
        "/ouster/points",
        &["--sensor", "os1-64"],
        &d.path().join("os-named"),
    );
    assert!(named.iter().all(|&(r, row)| row == r as i32));
    // Velodyne: ring 0 is the bottom beam, so row = 15 - ring
    let vlp = recording(d.path(), "vlp16", 1, 3);
    let rows = ring_rows(&vlp, "/velodyne_points", &[], &d.path().join("vlp"));
    assert!(rows.len() > 1000);
    for (r, row) in rows {
        assert_eq!(row, 15 - r as i32);
    }
}

fn walk(dir: &Path) -> Vec<PathBuf> {
    let mut files = Vec::new();
    for e in std::fs::read_dir(dir).into_iter().flatten().flatten() {
        let p = e.path();
        if p.is_dir() {
            files.extend(walk(&p));
        } else {
            files.push(p);
        }
    }
    files
}

/// `--rows ring` with fewer rows than the recording has beams fails the scan with the ring and
/// the rows named (exit 1), rather than clamping the rings beyond the image onto its bottom row
/// (before: 48 of the 64 Ouster beams stacked in row 15, exit 0).
#[test]
fn ring_rows_beyond_the_range_image_are_refused() {
    let d = tempfile::tempdir().unwrap();
    let os = recording(d.path(), "os1-64", 1, 3);
    let out = d.path().join("too-few-rows");
    let (code, _, err) = run(&[
        "convert",
        s(&os),
        "--out",
        s(&out),
        "--rows",
        "ring",
        "--sensor",
        "vlp16",
        "--no-voxel",
        "--quiet",
    ]);
    assert_eq!(code, 1, "{err}");
    assert!(
        err.contains("ring 63 does not fit a range image of 16 rows") && err.contains("64 rows"),
        "{err}"
    );
    let written: Vec<_> = walk(&out.join("scans"));
    assert!(
        written.is_empty(),
        "no array is written for a failed scan: {written:?}"
    );
}

#[test]
fn info_reports_each_sensor_of_a_folder_of_recordings() {
    let d = tempfile::tempdir().unwrap();
    let folder = d.path().join("recordings");
    std::fs::create_dir(&folder).unwrap();
    recording(&folder, "os1-64", 1, 1);
    recording(&folder, "vlp16", 2, 2);
    let v = common::json(&["info", s(&folder), "--json"]);
    let sensors = v["sensors"].as_array().expect("a list of sensors");
    assert_eq!(sensors.len(), 2, "{v}");
    let by_group = |g: &str| {
        sensors
            .iter()
            .find(|x| x["group"] == g)
            .unwrap_or_else(|| panic!("no group {g}: {v}"))
    };
    let os = by_group("os1-64/ouster/points");
    assert_eq!(
        (os["beams"].as_u64(), os["scans"].as_u64()),
        (Some(64), Some(1))
    );
    assert_eq!(os["preset"], "os1-64");
    assert_eq!(os["ring_order"], "top-first");
    assert!(
        (os["fov_up_deg"].as_f64().unwrap() - 22.5).abs() < 0.5,
        "{os}"
    );
    assert!(
        (os["fov_down_deg"].as_f64().unwrap() + 22.5).abs() < 0.5,
        "{os}"
    );
    let vlp = by_group("vlp16/velodyne_points");
    assert_eq!(
        (vlp["beams"].as_u64(), vlp["scans"].as_u64()),
        (Some(16), Some(2))
    );
    assert_eq!(vlp["preset"], "vlp16");
    assert_eq!(vlp["ring_order"], "bottom-first");
    assert!(
        (vlp["fov_up_deg"].as_f64().unwrap() - 15.0).abs() < 0.5,
        "{vlp}"
    );
    // no one range image fits both: info says so, and convert refuses until --sensor is given
    assert!(v["range_image"].is_null());
    let (code, stdout, _) = run(&["info", s(&folder)]);
    assert_eq!(code, 0);
    assert!(
        stdout.contains("os1-64/ouster/points") && stdout.contains("matches vlp16"),
        "{stdout}"
    );
    // the beams of the two sensors are not folded into one line beside the per-sensor list
    assert!(!stdout.lines().any(|l| l.starts_with("beams:")), "{stdout}");
    let (code, _, err) = run(&["convert", s(&folder), "--out", s(&d.path().join("c"))]);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("different sensors") && err.contains("--sensor"),
        "{err}"
    );
}

#[test]
fn kitti_and_nuscenes_datasets_keep_their_presets() {
    for (f, height) in [("semantickitti-tiny", 64), ("nuscenes-tiny", 32)] {
        let v = common::json(&["info", s(&common::fixture(f)), "--json"]);
        assert_eq!(v["range_image"]["height"], height, "{f}");
        assert!(v["range_image"]["sensor"].is_null(), "{f}: {v}");
    }
    // --sensor overrides a dataset's preset
    let v = common::json(&[
        "info",
        s(&common::fixture("semantickitti-tiny")),
        "--json",
        "--sensor",
        "vlp16",
    ]);
    assert_eq!(v["range_image"]["height"], 16);
    assert_eq!(v["range_image"]["sensor"]["name"], "vlp16");
    // a preset by its model's name, as a person writes it; recorded by the preset's own name
    for (spelling, name, height) in [
        ("VLP-32C", "vlp32", 32),
        ("Ouster OS1-64 gen 1", "os1-64-gen1", 64),
    ] {
        let v = common::json(&[
            "info",
            s(&common::fixture("semantickitti-tiny")),
            "--json",
            "--sensor",
            spelling,
        ]);
        assert_eq!(v["range_image"]["height"], height, "{spelling}");
        assert_eq!(v["range_image"]["sensor"]["name"], name, "{spelling}");
    }
    let (code, _, err) = run(&[
        "info",
        s(&common::fixture("semantickitti-tiny")),
        "--sensor",
        "os2",
    ]);
    assert_eq!(code, 2);
    assert!(err.contains("os1-64") && err.contains("auto"), "{err}");
    // a sensor file's name that is not there is said to be missing
    let (code, _, err) = run(&[
        "info",
        s(&common::fixture("semantickitti-tiny")),
        "--sensor",
        "no-such-sensor.yaml",
    ]);
    assert_eq!(code, 2);
    assert!(
        err.contains("no-such-sensor.yaml: no such sensor file"),
        "{err}"
    );
}

#[test]
fn info_quiet_prints_nothing_but_problems() {
    let root = common::fixture("semantickitti-tiny");
    let (code, stdout, stderr) = run(&["info", s(&root), "--quiet"]);
    assert_eq!((code, stdout.as_str(), stderr.as_str()), (0, "", ""));
    // with --json, the JSON only
    let (code, stdout, _) = run(&["info", s(&root), "--quiet", "--json"]);
    assert_eq!(code, 0);
    let v: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    assert_eq!(v["scans"], 6);
    // errors still show, and the exit code tells
    let (code, stdout, stderr) = run(&["info", "/nonexistent/lasermix-root", "--quiet"]);
    assert_eq!((code, stdout.as_str()), (2, ""));
    assert!(stderr.contains("/nonexistent/lasermix-root"), "{stderr}");
}

#[test]
fn info_memory_does_not_grow_with_the_number_of_scans() {
    use lasermix::core::kind::Kind;
    // tiny scans (64 beams × 8 columns): what grows with the scans is info's own bookkeeping.
    // Before issue 11 info kept a 72 KB histogram per scan until the end: 1,800 more scans cost
    // about 130 MB more.
    let small = common::synth(Kind::SemanticKitti, 2, 100, Some(8), 4);
    let large = common::synth(Kind::SemanticKitti, 10, 200, Some(8), 4);
    let rss = |d: &Path| common::peak_rss_kib(&["info", s(d), "--json", "--jobs", "2"]);
    let (Some(a), Some(b)) = (rss(small.path()), rss(large.path())) else {
        common::skip(
            common::Need::Python,
            "no python3 to measure the peak RSS of info with",
        );
        return;
    };
    // the bound: 16 MiB, far below the 130 MB of a histogram per scan, and above what the
    // listing of 1,800 more scans (their paths and ids) and the allocator's noise take
    assert!(
        b < a + 16 * 1024,
        "info's peak RSS: {a} KiB on 200 scans, {b} KiB on 2,000"
    );
}

#[test]
fn auto_takes_the_ouster_mode_of_the_recording() {
    let d = tempfile::tempdir().unwrap();
    for (columns, width) in [(1024, 1024), (2048, 2048), (512, 512)] {
        let path = d.path().join(format!("os-{columns}.mcap"));
        let p = preset("os1-64");
        lasermix::synth::mcap::write_recording(&path, p, 1, 9, Some(columns)).unwrap();
        let v = common::json(&["info", s(&path), "--json"]);
        assert_eq!(v["range_image"]["width"], width, "{columns} columns");
        assert_eq!(v["range_image"]["sensor"]["name"], "os1-64");
    }
}

/// `stats` takes the sensor as convert and mix do: on the Ouster recording (ring 0 the top beam,
/// ±22.5°), the 8 beam groups are the 8 inclination bands of its FOV, top first — with
/// SemanticKITTI's preset (the old behaviour) they came out bottom first and clamped at +3°.
#[test]
fn stats_beam_groups_of_the_ouster_recording_are_its_inclination_bands_top_first() {
    let d = tempfile::tempdir().unwrap();
    let rec = recording(d.path(), "os1-64", 2, 3);
    let areas = |partition: &str, out: &str| -> Vec<u64> {
        let v = common::json(&[
            "stats",
            common::s(&rec),
            "--out",
            common::s(&d.path().join(out)),
            "--partition",
            partition,
            "--json",
        ]);
        let counts = v["counts"].as_array().unwrap();
        (0..8)
            .map(|a| counts.iter().map(|row| row[a].as_u64().unwrap()).sum())
            .collect()
    };
    let beam = areas("beam", "beam");
    let bands = areas("inclination", "inclination");
    assert_eq!(beam, bands, "beam groups vs inclination bands");
    // no group is empty: the image spans the sensor's FOV, not SemanticKITTI's +3°/−25°
    assert!(beam.iter().all(|&n| n > 0), "{beam:?}");
}

/// The range image a sensor gives is held to the same budget as a `--range`: a sensor file
/// whose beams × width would need 2.2 GB a scan is refused when it is read, by every command, and
/// `convert --max-scan-bytes` holds a sensor's image to its budget. (Before, `convert` and
/// `stats` ran such a file and wrote gigabytes; `mix` recorded it, and its readers then refused
/// the output.)
#[test]
fn a_sensors_range_image_is_held_to_the_scan_budget() {
    let d = tempfile::tempdir().unwrap();
    let root = d.path().join("rec");
    std::fs::create_dir(&root).unwrap();
    recording(&root, "vlp16", 1, 1);
    let huge = d.path().join("huge.yaml");
    std::fs::write(
        &huge,
        "name: huge\nbeams: 1024\nfov_deg: [45, -45]\nwidth: 65536\nring: bottom-first\n",
    )
    .unwrap();
    let out = d.path().join("out");
    for cmd in ["convert", "stats", "mix", "info"] {
        let mut args = vec![cmd, s(&root), "--sensor", s(&huge)];
        if cmd != "info" {
            args.extend(["--out", s(&out)]);
        }
        let (code, _, err) = run(&args);
        assert_eq!(code, 2, "{cmd}: {err}");
        assert!(
            err.contains("huge.yaml") && err.contains("over the budget"),
            "{cmd}: {err}"
        );
        assert!(!out.exists(), "{cmd}");
    }
    // a VLP-16's 16x1800 image needs 950,400 bytes a scan
    let (code, _, err) = run(&[
        "convert",
        s(&root),
        "--out",
        s(&out),
        "--sensor",
        "vlp16",
        "--max-scan-bytes",
        "512K",
    ]);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("16x1800") && err.contains("--max-scan-bytes"),
        "{err}"
    );
    assert!(!out.exists());
}

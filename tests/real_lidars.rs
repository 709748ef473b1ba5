//! Any real LiDAR (issue 24): every sensor preset, recorded synthetically as its ROS driver
//! publishes it (`synth --dataset mcap --sensor S`), is detected as itself, a first-generation
//! OS1-64 (±16.6°) as such and not as a Pandar64, and a made-up 48-beam sensor gets its measured
//! geometry; rows by ring give each beam its own row and each point its own pixel; LaserMix's
//! two areas meet at the middle of the sensor's FOV.

mod common;
use common::{run, s};
use lasermix::input::dataset::{Dataset, LoadOptions, OpenOptions};
use lasermix::input::presets::SENSORS;
use std::path::Path;

/// `synth --dataset mcap --sensor SENSOR` of one recording of `scans` scans into `out`.
fn synth(sensor: &str, out: &Path, scans: usize, columns: Option<usize>) {
    let (scans, cols) = (scans.to_string(), columns.map(|c| c.to_string()));
    let mut args = vec![
        "synth",
        "--dataset",
        "mcap",
        "--sensor",
        sensor,
        "--out",
        s(out),
        "--sequences",
        "1",
        "--scans-per-sequence",
        &scans,
        "--quiet",
    ];
    if let Some(c) = &cols {
        args.extend(["--columns", c]);
    }
    let (code, _, err) = run(&args);
    assert_eq!(code, 0, "synth {sensor}: {err}");
}

fn info_json(root: &Path) -> serde_json::Value {
    let (code, stdout, err) = run(&["info", s(root), "--json"]);
    assert_eq!(code, 0, "{err}");
    serde_json::from_str(&stdout).unwrap()
}

#[test]
fn every_preset_is_detected_as_itself_and_a_made_up_sensor_as_measured() {
    let d = tempfile::tempdir().unwrap();
    for p in SENSORS {
        let out = d.path().join(p.name);
        synth(p.name, &out, 1, Some(256));
        let info = info_json(&out);
        let sensors = info["sensors"].as_array().unwrap();
        assert_eq!(sensors.len(), 1, "{}", p.name);
        // the beams measured: every ring, or all but a QT64's upward ones that met nothing
        let measured = sensors[0]["beams"].as_u64().unwrap() as usize;
        assert!(
            measured <= p.beams && measured * 8 >= p.beams * 7,
            "{}: {measured} beams",
            p.name
        );
        assert_eq!(info["range_image"]["height"], p.beams, "{}", p.name);
        assert_eq!(sensors[0]["preset"], p.name, "{}: {}", p.name, sensors[0]);
        assert_eq!(info["range_image"]["rows"], "ring", "{}", p.name);
        // the sensor given as itself: nothing to warn of
        let cache = d.path().join(format!("cache-{}", p.name));
        let (code, _, err) = run(&[
            "convert",
            s(&out),
            "--out",
            s(&cache),
            "--sensor",
            p.name,
            "--no-voxel",
            "--quiet",
        ]);
        assert_eq!(code, 0, "{}: {err}", p.name);
        assert!(!err.contains("--sensor:"), "{}: {err}", p.name);
    }
    // a sensor given that the scans contradict is warned of (before: silently upside down,
    // half empty, or clamped)
    for (rec, given, says) in [
        (
            "vlp16",
            "os1-16-gen1",
            "number their rings bottom-first, os1-16-gen1 top-first",
        ),
        ("os1-64-gen1", "os1-128", "show 64 beams, os1-128 has 128"),
        ("vlp32", "hdl32", "outside hdl32's +10.67° / -30.67°"),
    ] {
        let cache = d.path().join(format!("wrong-{rec}"));
        let (code, _, err) = run(&[
            "convert",
            s(&d.path().join(rec)),
            "--out",
            s(&cache),
            "--sensor",
            given,
            "--no-voxel",
            "--quiet",
        ]);
        assert_eq!(code, 0, "{rec}: {err}");
        assert!(
            err.contains("warning: --sensor: the scans in ") && err.contains(says),
            "{rec}: {err}"
        );
    }
    // the issue's Ouster: a first-generation OS1-64 (±16.6°, ring 0 at the top) was taken for a
    // Pandar64 (+15° / -25°), whose FOV does not hold its top beams
    let (code, stdout, err) = run(&["info", s(&d.path().join("os1-64-gen1"))]);
    assert_eq!(code, 0, "{err}");
    assert!(stdout.contains("matches os1-64-gen1"), "{stdout}");
    // one beam count
    assert_eq!(
        stdout.matches("64 beams").count(),
        2,
        "the sensor line and the range image's: {stdout}"
    );
    assert!(!stdout.lines().any(|l| l.starts_with("beams:")), "{stdout}");
    // a made-up sensor: 48 beams, +12° to -35°, from a sensor file
    let def = d.path().join("lab48.yaml");
    std::fs::write(
        &def,
        "name: lab48\nbeams: 48\nfov_deg: [12, -35]\nwidth: 1024\nring: bottom-first\n",
    )
    .unwrap();
    let out = d.path().join("lab48");
    synth(s(&def), &out, 1, None);
    let info = info_json(&out);
    let g = &info["sensors"][0];
    assert_eq!(
        (g["beams"].as_u64(), &g["preset"]),
        (Some(48), &serde_json::Value::Null),
        "{g}"
    );
    let r = &info["range_image"];
    assert_eq!(
        (r["height"].as_u64(), r["width"].as_u64()),
        (Some(48), Some(1024)),
        "{r}"
    );
    let (code, stdout, err) = run(&["info", s(&out)]);
    assert_eq!(code, 0, "{err}");
    assert!(
        stdout.contains("no preset matches: using the measured beams"),
        "{stdout}"
    );
}

#[test]
fn rows_by_ring_give_each_point_its_own_pixel_on_every_preset() {
    let d = tempfile::tempdir().unwrap();
    for p in SENSORS {
        let out = d.path().join(p.name);
        synth(p.name, &out, 1, None);
        let ds = Dataset::open(&out, &OpenOptions::default()).unwrap();
        let decided =
            lasermix::input::sensor::detect(&ds, None, LoadOptions::default(), 4).unwrap();
        let range = decided.range;
        assert_eq!(
            range.rows,
            lasermix::geometry::range_image::Rows::Ring,
            "{}",
            p.name
        );
        assert_eq!(
            (range.height, range.width),
            (p.beams, p.width),
            "{}",
            p.name
        );
        let scan = ds.load(&ds.scans[0], LoadOptions::default()).unwrap().scan;
        let pixels = lasermix::geometry::range_image::pixels(&scan, &range);
        let n = pixels.len() as f64;
        let row0 = pixels.iter().filter(|px| px[0] == 0).count() as f64 / n;
        let distinct: std::collections::HashSet<[i32; 2]> = pixels.iter().copied().collect();
        let own = distinct.len() as f64 / n;
        // row 0 holds the top beam alone: nothing clamps there. Its share is that beam's returns,
        // under 2 % from 64 beams up; one beam of 16 or 32 is 3 to 6 % of the points by itself
        let ring = scan.ring.as_ref().unwrap();
        let top = match p.ring {
            lasermix::geometry::range_image::RingOrder::TopFirst => 0,
            lasermix::geometry::range_image::RingOrder::BottomFirst => p.beams as u16 - 1,
        };
        assert!(
            pixels
                .iter()
                .zip(ring)
                .all(|(px, &r)| (px[0] == 0) == (r == top)),
            "{}: row 0 is the top beam's",
            p.name
        );
        assert!(
            row0 <= 0.02f64.max(1.5 / p.beams as f64),
            "{}: {:.2} % of the points in row 0",
            p.name,
            100.0 * row0
        );
        assert!(
            own >= 0.98,
            "{}: {:.2} % of the points in a pixel of their own",
            p.name,
            100.0 * own
        );
    }
}

#[test]
fn lasermix_of_two_areas_bounds_at_the_middle_of_the_sensors_fov() {
    let d = tempfile::tempdir().unwrap();
    let pairs = d.path().join("pairs.txt");
    for p in SENSORS {
        let rec = d.path().join(p.name);
        synth(p.name, &rec, 2, Some(256));
        let ds = Dataset::open(&rec, &OpenOptions::default()).unwrap();
        let (a, b) = (&ds.scans[0].id, &ds.scans[1].id);
        std::fs::write(&pairs, format!("{a} {b} 2\n")).unwrap();
        let out = d.path().join(format!("mix-{}", p.name));
        let (code, _, err) = run(&[
            "mix",
            s(&rec),
            "--pairs",
            s(&pairs),
            "--out",
            s(&out),
            "--quiet",
        ]);
        assert_eq!(code, 0, "{}: {err}", p.name);
        let line = std::fs::read_to_string(out.join("mix.jsonl")).unwrap();
        let r: serde_json::Value = serde_json::from_str(line.lines().next().unwrap()).unwrap();
        let bounds: Vec<f64> = r["bounds_deg"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_f64().unwrap())
            .collect();
        assert_eq!(bounds.len(), 3, "{}", p.name);
        // the middle of the FOV LaserMix's pitch follows: the range image's (the beams' widened
        // by half a spacing on both sides; the HDL-64E's is semantic-kitti-api's +3° / -25°)
        let (fov_up, fov_down) = p.fov();
        let middle = 0.5 * (fov_up + fov_down);
        let beam = (p.up - p.down) / (p.beams - 1) as f64;
        assert!(
            (bounds[1] - middle).abs() <= beam,
            "{}: the areas meet at {:.2}°, the FOV's middle is {middle:.2}° (one beam {beam:.2}°)",
            p.name,
            bounds[1]
        );
        assert_eq!(r["sensor"]["name"], p.name);
    }
}

/// A mix of `root`'s first two scans (with n = 2) into `out`.
fn mix_first_two(root: &Path, out: &Path, pairs: &Path, extra: &[&str]) {
    let ds = Dataset::open(root, &OpenOptions::default()).unwrap();
    std::fs::write(pairs, format!("{} {} 2\n", ds.scans[0].id, ds.scans[1].id)).unwrap();
    let args = [
        "mix",
        s(root),
        "--pairs",
        s(pairs),
        "--out",
        s(out),
        "--quiet",
    ];
    let (code, _, err) = run(&[&args[..], extra].concat());
    assert_eq!(code, 0, "{err}");
}

/// A nuScenes mix and an MCAP (Ouster gen 1) mix, written in the KITTI layout, read back by `info`,
/// `stats` and `eval` with their own sensor's range image (before: SemanticKITTI's 64×2048 at
/// +3° / -25°, which put 45.5 % of a nuScenes mix's road in one stats area).
#[test]
fn nuscenes_and_mcap_mixes_read_back_with_their_own_sensor() {
    let d = tempfile::tempdir().unwrap();
    let nus = common::synth(lasermix::core::kind::Kind::NuScenes, 1, 2, None, 5);
    let rec = d.path().join("ouster");
    synth("os1-64-gen1", &rec, 2, None);
    let venv = common::ort::venv();
    // (dataset, its image: height, width, fov up, fov down)
    let (gen1_up, gen1_down) = lasermix::input::presets::sensor("os1-64-gen1")
        .unwrap()
        .fov();
    // (the nuScenes mix in SemanticKITTI's ids, for the demo model's 19 classes)
    let nus_ids: &[&str] = &["--label-space", "semantickitti"];
    let cases = [
        (
            "nuscenes",
            nus.path().to_path_buf(),
            (32, 1920, 10.0, -30.0),
            nus_ids,
        ),
        ("ouster", rec, (64, 2048, gen1_up, gen1_down), &[]),
    ];
    for (name, root, (h, w, up, down), extra) in cases {
        let out = d.path().join(format!("mix-{name}"));
        mix_first_two(&root, &out, &d.path().join("pairs.txt"), extra);
        let info = info_json(&out);
        let r = &info["range_image"];
        assert_eq!(
            (
                r["height"].as_u64(),
                r["width"].as_u64(),
                r["fov_up_deg"].as_f64(),
                r["fov_down_deg"].as_f64()
            ),
            (Some(h), Some(w), Some(up), Some(down)),
            "info of the {name} mix: {r}"
        );
        let st = d.path().join(format!("stats-{name}"));
        let (code, _, err) = run(&["stats", s(&out), "--out", s(&st), "--quiet"]);
        assert_eq!(code, 0, "{err}");
        let v: serde_json::Value =
            serde_json::from_slice(&std::fs::read(st.join("stats.json")).unwrap()).unwrap();
        let pr = &v["partition"]["range"];
        assert_eq!(
            (
                pr["height"].as_u64(),
                pr["width"].as_u64(),
                pr["fov_up_deg"].as_f64(),
                pr["fov_down_deg"].as_f64()
            ),
            (Some(h), Some(w), Some(up), Some(down)),
            "stats of the {name} mix: {pr}"
        );
        let Some(venv) = &venv else { continue };
        let ev = d.path().join(format!("eval-{name}"));
        let m = common::fixture("demo-model/demo_mlp.onnx");
        let args = [
            "eval",
            s(&out),
            "--model",
            s(&m),
            "--subset",
            "all",
            "--out",
            s(&ev),
            "--quiet",
        ];
        // the demo model takes 64x2048 only: its refusal names the sensor's image
        if (h, w) != (64, 2048) {
            let (code, _, err) = common::ort::run(venv, &args);
            assert_eq!(code, 2, "eval of the {name} mix: {err}");
            assert!(
                err.contains(&format!("the range image is {h}x{w}")),
                "{err}"
            );
        }
        // the model's 64x2048 given: the sensor's FOV stays
        let (code, _, err) = common::ort::run(venv, &[&args[..], &["--range", "64x2048"]].concat());
        assert!(code == 0 || code == 1, "eval of the {name} mix: {err}");
        let v: serde_json::Value =
            serde_json::from_slice(&std::fs::read(ev.join("eval.json")).unwrap()).unwrap();
        let er = &v["parameters"]["source"]["range"];
        assert_eq!(
            (
                er["height"].as_u64(),
                er["width"].as_u64(),
                er["fov_up"].as_f64(),
                er["fov_down"].as_f64()
            ),
            (Some(64), Some(2048), Some(up), Some(down)),
            "eval of the {name} mix: {er}"
        );
    }
}

/// The real nuScenes keyframe of ../shared/data, where it is there.
fn real_keyframe() -> Option<std::path::PathBuf> {
    let dir = common::shared("nuscenes/samples/LIDAR_TOP")?;
    let first = std::fs::read_dir(&dir).unwrap().next()?;
    Some(first.unwrap().path())
}

/// The real nuScenes keyframe (HDL-32E): rows by ring give row 0 to ring 31, the top beam, and to
/// nothing else. nuScenes keeps every firing, so each of its 32 rings holds 1,084 of the 34,688
/// points (numpy: `np.bincount(ring)` of the `.pcd.bin`), and row 0 holds 3.125 % whatever the
/// projection: one beam of 32 is more than the 2 % issue 24 asks of row 0.
#[test]
fn rows_by_ring_on_the_real_nuscenes_keyframe_give_row_0_to_the_top_beam_alone() {
    let Some(file) = real_keyframe() else {
        return;
    };
    let ds = Dataset::open(&file, &OpenOptions::default()).unwrap();
    let decided = lasermix::input::sensor::detect(&ds, None, LoadOptions::default(), 4).unwrap();
    let range = decided.range;
    assert_eq!(range.rows, lasermix::geometry::range_image::Rows::Ring);
    assert_eq!(range.height, 32);
    let scan = ds.load(&ds.scans[0], LoadOptions::default()).unwrap().scan;
    let ring = scan.ring.as_ref().unwrap();
    let pixels = lasermix::geometry::range_image::pixels(&scan, &range);
    for r in 0..32u16 {
        assert_eq!(ring.iter().filter(|&&x| x == r).count(), 1084, "ring {r}");
    }
    // row r' = 31 - ring: ring 31 alone in row 0, each ring its own row
    assert!(pixels
        .iter()
        .zip(ring)
        .all(|(px, &r)| px[0] == 31 - r as i32));
}

/// The real nuScenes keyframe keeps its firings without a return about 0.45 m from the sensor:
/// 8,274 of its 34,688 points have |x| < 1 m and |y| < 1 m (numpy on the `.pcd.bin`; the devkit's
/// `remove_close(1.0)` rule), and they share pixels, so only 29,375 points (85 %) own one at
/// 32 × 1920 (numpy: the distinct (31 − ring, azimuth column) pairs), though 99 % of the others
/// do. convert does not take that for a narrow image (trial of 2026-12-25: it told every nuScenes
/// user to give a wider --range); it still warns of one, counting the near points apart.
#[test]
fn the_real_nuscenes_keyframes_near_points_are_not_taken_for_a_narrow_image() {
    let Some(file) = real_keyframe() else {
        return;
    };
    let d = tempfile::tempdir().unwrap();
    let convert = |out: &str, extra: &[&str]| {
        let out = d.path().join(out);
        let args = [
            "convert",
            s(&file),
            "--out",
            s(&out),
            "--no-voxel",
            "--quiet",
        ];
        let (code, _, err) = run(&[&args[..], extra].concat());
        assert_eq!(code, 0, "{err}");
        let m = lasermix::output::cache::manifest::read_manifest(&out.join("manifest.json"));
        (m.unwrap().scans.remove(0), err)
    };
    let (e, err) = convert("c", &[]);
    assert_eq!(
        (e.points, e.near_points, e.filled_pixels),
        (34688, 8274, Some(29375))
    );
    assert!(!err.contains("pixel of their own"), "{err}");
    let (e, err) = convert("narrow", &["--range", "32x512"]);
    assert_eq!(e.near_points, 8274);
    assert!(
        err.contains("have a range-image pixel of their own")
            && err.contains("of the 26414 returns converted (the points but the 8274 within 1 m")
            && err.contains("more columns than the image's 512"),
        "{err}"
    );
}

/// A mix of scans with a ring column (a VLP-32C recording, whose beams are unevenly spaced, and
/// nuScenes) keeps rows by ring: `mix` writes the rings beside the outputs (`ring/*.ring`), and
/// `info`, `convert` and a mix of the mix read them back. Before, the readers put the rows by
/// inclination: 15 of a VLP-32C mix's 32 rows came out empty and 46 % of its points shared a
/// pixel. A ring file of the wrong length fails its scan, naming the file.
#[test]
fn mixes_of_ring_scans_keep_rows_by_ring() {
    let d = tempfile::tempdir().unwrap();
    let nus = common::synth(lasermix::core::kind::Kind::NuScenes, 1, 2, None, 5);
    let rec = d.path().join("vlp32");
    synth("vlp32", &rec, 2, None);
    for (name, root) in [("vlp32", rec), ("nuscenes", nus.path().to_path_buf())] {
        let out = d.path().join(format!("mix-{name}"));
        mix_first_two(&root, &out, &d.path().join("pairs.txt"), &[]);
        assert_eq!(info_json(&out)["range_image"]["rows"], "ring", "{name}");
        let cache = d.path().join(format!("cache-{name}"));
        let (code, _, err) = run(&["convert", s(&out), "--out", s(&cache), "--quiet"]);
        assert_eq!(code, 0, "{name}: {err}");
        let m =
            lasermix::output::cache::manifest::read_manifest(&cache.join("manifest.json")).unwrap();
        assert_eq!(m.scans.len(), 2);
        for e in &m.scans {
            let own = e.filled_pixels.unwrap() as f64 / e.points as f64;
            assert!(
                own >= 0.98,
                "{name} {}: {:.1} % own pixels",
                e.id,
                100.0 * own
            );
        }
        // a mix of the mix keeps the rings
        let again = d.path().join(format!("mix2-{name}"));
        mix_first_two(&out, &again, &d.path().join("pairs.txt"), &[]);
        assert!(
            again.join("sequences/00/ring/000000.ring").is_file(),
            "{name}"
        );
        assert_eq!(info_json(&again)["range_image"]["rows"], "ring", "{name}");
    }
    // one ring too few
    let out = d.path().join("mix-vlp32");
    let ring = out.join("sequences/00/ring/000001.ring");
    let bytes = std::fs::read(&ring).unwrap();
    std::fs::write(&ring, &bytes[..bytes.len() - 2]).unwrap();
    let cache = d.path().join("cache-short");
    let (code, _, err) = run(&["convert", s(&out), "--out", s(&cache), "--quiet"]);
    assert_eq!(code, 1, "{err}");
    assert!(
        err.contains("000001.ring") && err.contains("rings but its scan has"),
        "{err}"
    );
}

/// The class × row × column counts `stats` writes (`heatmaps.npy`, uint32 or wider as its header
/// says), summed over the classes and the columns: the points per row.
fn points_per_row(stats: &Path) -> Vec<u64> {
    let (h, data) = common::npy_raw(&stats.join("heatmaps.npy"));
    let (rows, cols) = (h.shape[1], h.shape[2]);
    let width = data.len() / h.shape.iter().product::<usize>();
    let value = |k: usize| -> u64 {
        let b = &data[k * width..(k + 1) * width];
        match width {
            4 => u32::from_le_bytes(b.try_into().unwrap()).into(),
            8 => u64::from_le_bytes(b.try_into().unwrap()),
            w => panic!("{w}-byte counts"),
        }
    };
    let mut per_row = vec![0u64; rows];
    for k in 0..h.shape.iter().product::<usize>() {
        per_row[(k / cols) % rows] += value(k);
    }
    per_row
}

/// `stats` of a mix output counts its points in the rows its ring files give, as `convert` does.
/// Self pairs (A = B) give outputs equal to the scan, so the mix's counts are exactly twice the
/// recording's, row by row. Before, the KITTI-layout fast path ignored the ring files and took
/// the rows from the inclination: a Pandar64 mix had rows 1 to 5 empty (trial of 2026-12-24).
#[test]
fn stats_of_a_mix_output_count_the_rows_its_rings_give() {
    let d = tempfile::tempdir().unwrap();
    let nus = common::synth(lasermix::core::kind::Kind::NuScenes, 1, 2, None, 5);
    let rec = d.path().join("pandar64");
    synth("pandar64", &rec, 2, None);
    for (name, root) in [("pandar64", rec), ("nuscenes", nus.path().to_path_buf())] {
        let ds = Dataset::open(&root, &OpenOptions::default()).unwrap();
        let pairs = d.path().join(format!("self-{name}.txt"));
        let lines: String = ds
            .scans
            .iter()
            .map(|r| format!("{0} {0} 2\n", r.id))
            .collect();
        std::fs::write(&pairs, lines).unwrap();
        let out = d.path().join(format!("mix-{name}"));
        let (code, _, err) = run(&[
            "mix",
            s(&root),
            "--pairs",
            s(&pairs),
            "--out",
            s(&out),
            "--quiet",
        ]);
        assert_eq!(code, 0, "{err}");
        let (a, b) = (
            d.path().join(format!("st-{name}")),
            d.path().join(format!("st-mix-{name}")),
        );
        for (input, st) in [(&root, &a), (&out, &b)] {
            let (code, _, err) = run(&["stats", s(input), "--out", s(st), "--quiet"]);
            assert_eq!(code, 0, "{name}: {err}");
        }
        let (original, mixed) = (points_per_row(&a), points_per_row(&b));
        assert!(original.iter().all(|&n| n > 0), "{name}: {original:?}");
        let twice: Vec<u64> = original.iter().map(|n| 2 * n).collect();
        assert_eq!(mixed, twice, "{name}");
    }
}

/// A sensor of fewer rows than the scans' rings: `stats` and `eval` fail each scan, naming the
/// ring and the rows it needs, as `convert` does (eval, every scan failed, scores none: exit 2) — they used to stack rings 16 to 31 of a
/// nuScenes scan on row 0 of a VLP-16 image (exit 0).
#[test]
fn stats_and_eval_refuse_rings_beyond_the_sensors_rows() {
    let d = tempfile::tempdir().unwrap();
    let nus = common::synth(lasermix::core::kind::Kind::NuScenes, 1, 2, None, 5);
    let st = d.path().join("stats");
    let (code, _, err) = run(&[
        "stats",
        s(nus.path()),
        "--sensor",
        "vlp16",
        "--out",
        s(&st),
        "--quiet",
    ]);
    assert_eq!(code, 1, "{err}");
    assert!(
        err.contains("ring 31 does not fit a range image of 16 rows"),
        "{err}"
    );
    let Some(venv) = common::ort::venv() else {
        return;
    };
    if !common::ort::python_has("onnx") {
        return common::skip(
            common::Need::Onnx,
            "the onnx Python package is not installed",
        );
    }
    // a range-view model of any H and W, K = 17 (nuScenes' 16 classes and ignore)
    let m = d.path().join("any_size_k17.onnx");
    common::python_json(
        r#"
import json, sys
import numpy as np
import onnx
from onnx import TensorProto, helper, numpy_helper
W = numpy_helper.from_array(np.zeros((17, 5, 1, 1), dtype=np.float32), "W")
x = helper.make_tensor_value_info("input", TensorProto.FLOAT, [1, 5, "h", "w"])
y = helper.make_tensor_value_info("logits", TensorProto.FLOAT, [1, 17, "h", "w"])
g = helper.make_graph([helper.make_node("Conv", ["input", "W"], ["logits"])], "any", [x], [y], [W])
m = helper.make_model(g, opset_imports=[helper.make_opsetid("", 17)])
m.ir_version = 8
onnx.save(m, sys.argv[1])
print(json.dumps(True))
"#,
        &[s(&m)],
    );
    let (code, _, err) = common::ort::run(
        &venv,
        &[
            "eval",
            s(nus.path()),
            "--model",
            s(&m),
            "--subset",
            "all",
            "--sensor",
            "vlp16",
        ],
    );
    // every scan failed: no score (exit 2)
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("ring 31 does not fit a range image of 16 rows")
            && err.contains("give --range with at least 32 rows")
            && err.contains("no scan could be scored (2 failed)"),
        "{err}"
    );
    // the sensor of 32 rows scores every scan
    let (code, _, err) = common::ort::run(
        &venv,
        &[
            "eval",
            s(nus.path()),
            "--model",
            s(&m),
            "--subset",
            "all",
            "--sensor",
            "hdl32",
        ],
    );
    assert_eq!(code, 0, "{err}");
}

/// Rows by ring are one per beam, so an image of another height would leave rows empty (or fail
/// every scan) and a vertical FOV would change nothing: asked for either, convert, stats and
/// eval place rows by inclination over the FOV instead (and say so), and `--rows ring` with
/// either is refused. A sensor turning more columns than the image's width (a VLP-16 at 5 Hz:
/// 3600) gives half its points no pixel of their own: convert says so. Beam groups beyond the
/// rows would be empty: stats refuses them.
#[test]
fn ring_images_take_their_beams_height_and_say_when_points_share_pixels() {
    let d = tempfile::tempdir().unwrap();
    let (vlp, fast) = (d.path().join("vlp16"), d.path().join("vlp16-5hz"));
    synth("vlp16", &vlp, 1, None);
    synth("vlp16", &fast, 1, Some(3600));
    let out = d.path().join("out");
    for (cmd, extra, needle) in [
        (
            "convert",
            &["--rows", "ring", "--range", "32x1800"][..],
            "--rows ring: --range 32x1800 asks for 32 rows of the sensor's 16 beams",
        ),
        (
            "convert",
            &["--rows", "ring", "--fov", "15,-15"],
            "--rows ring: --fov places rows by a vertical FOV",
        ),
        (
            "stats",
            &["--areas", "17"],
            "--areas 17: more beam groups than the 16 rows",
        ),
    ] {
        let args = [&[cmd, s(&vlp), "--out", s(&out), "--quiet"][..], extra].concat();
        let (code, _, err) = run(&args);
        assert_eq!(code, 2, "{args:?}: {err}");
        assert!(err.contains(needle), "{args:?}: {err}");
        assert!(!out.exists(), "{args:?}");
    }
    // without --rows ring, another height or a FOV gives rows by inclination
    for (k, extra) in [&["--range", "32x1800"][..], &["--fov", "15,-15"]]
        .into_iter()
        .enumerate()
    {
        let c = d.path().join(format!("inc-{k}"));
        let (code, _, err) =
            run(&[&["convert", s(&vlp), "--out", s(&c), "--quiet"][..], extra].concat());
        assert_eq!(code, 0, "{extra:?}: {err}");
        let m: serde_json::Value =
            serde_json::from_slice(&std::fs::read(c.join("manifest.json")).unwrap()).unwrap();
        assert_eq!(m["params"]["range"]["rows"], "inclination", "{extra:?}");
        let st = d.path().join(format!("st-{k}"));
        let (code, stdout, err) = run(&[&["stats", s(&vlp), "--out", s(&st)][..], extra].concat());
        assert_eq!(code, 0, "{extra:?}: {err}");
        assert!(
            stdout.contains("rows by inclination: "),
            "{extra:?}: {stdout}"
        );
    }
    let (code, _, err) = run(&[
        "stats",
        s(&vlp),
        "--out",
        s(&d.path().join("st")),
        "--areas",
        "16",
        "--quiet",
    ]);
    assert_eq!(code, 0, "{err}");
    // 3600 columns per turn into the preset's 1800: about half the points share a pixel
    let (code, _, err) = run(&[
        "convert",
        s(&fast),
        "--out",
        s(&d.path().join("fast")),
        "--quiet",
    ]);
    assert_eq!(code, 0, "{err}");
    assert!(
        err.contains("have a range-image pixel of their own")
            && err.contains("more columns than the image's 1800"),
        "{err}"
    );
    let (code, _, err) = run(&[
        "convert",
        s(&fast),
        "--out",
        s(&d.path().join("fast-w")),
        "--range",
        "16x3600",
        "--quiet",
    ]);
    assert_eq!(code, 0, "{err}");
    assert!(!err.contains("pixel of their own"), "{err}");
}

/// info's sensor line says what the range image does with it: a sensor whose top beams saw only
/// sky (QT64: 61 of its 64 rings return points) matches its preset, and says how many beams
/// returned nothing; on a nuScenes dataroot, whose image is the nuscenes preset's whatever the
/// beams, no "using the measured beams" (the real nuScenes-mini scans hold rings 0–30 only,
/// ../shared/data/README.md).
#[test]
fn info_names_one_sensor_and_what_the_image_takes_from_it() {
    let d = tempfile::tempdir().unwrap();
    let qt = d.path().join("qt64");
    synth("qt64", &qt, 1, None);
    let (code, out, err) = run(&["info", s(&qt)]);
    assert_eq!(code, 0, "{err}");
    let line = out.lines().find(|l| l.starts_with("sensor: ")).unwrap();
    assert!(
        line.contains("; matches qt64, whose 64 beams include"),
        "{out}"
    );
    assert!(line.contains("that returned no point"), "{out}");
    let Some(mini) = common::shared("nuscenes-mini") else {
        return;
    };
    let (code, out, err) = run(&["info", s(&mini)]);
    assert!(code <= 1, "{err}");
    let line = out.lines().find(|l| l.starts_with("sensor: ")).unwrap();
    assert!(line.starts_with("sensor: 31 beams (from ring)"), "{out}");
    assert!(line.ends_with("; no preset matches"), "{out}");
    assert!(out.contains("rows by ring (the nuscenes preset)"), "{out}");
}

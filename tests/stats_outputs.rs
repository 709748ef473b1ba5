//! `lasermix stats` outputs: shards merged equal one run byte for byte, `--jobs` does not change
//! a byte, a convert cache gives the dataset's beam counts and heatmaps from its `point_pixel`,
//! the PNGs decode and carry the class names and the dataset's colours, unlabeled data says so,
//! and bad values are refused with exit 2.

mod common;

use common::{run, s, tree_bytes};
use std::path::Path;

fn stats(args: &[&str]) {
    let (code, _, err) = run(args);
    assert_eq!(code, 0, "lasermix {args:?}: {err}");
}

/// The files of an output folder, without the writers' lock files (they hold no output).
fn outputs(dir: &Path) -> std::collections::BTreeMap<String, Vec<u8>> {
    let mut t = tree_bytes(dir);
    t.retain(|k, _| !lasermix::output::lock::is_lock_file(k));
    t
}

fn synth() -> tempfile::TempDir {
    common::synth(
        lasermix::core::kind::Kind::SemanticKitti,
        3,
        3,
        Some(256),
        5,
    )
}

#[test]
fn shards_merged_equal_one_run_and_jobs_change_no_byte() {
    let data = synth();
    let t = tempfile::tempdir().unwrap();
    let d = s(data.path());
    let o = |n: &str| t.path().join(n).to_string_lossy().into_owned();
    stats(&[
        "stats",
        d,
        "--out",
        &o("one"),
        "--sweep",
        "--jobs",
        "1",
        "--quiet",
    ]);
    stats(&[
        "stats",
        d,
        "--out",
        &o("two"),
        "--sweep",
        "--jobs",
        "2",
        "--quiet",
    ]);
    assert_eq!(
        outputs(&t.path().join("one")),
        outputs(&t.path().join("two"))
    );
    // the 3 shards share one folder, each writing only its two shard files
    for i in 0..3 {
        let shard = format!("{i}/3");
        stats(&[
            "stats",
            d,
            "--out",
            &o("shards"),
            "--sweep",
            "--shard",
            &shard,
            "--quiet",
        ]);
    }
    let names: Vec<String> = outputs(&t.path().join("shards")).into_keys().collect();
    assert_eq!(
        names,
        [
            "heatmaps.shard-0-of-3.npy",
            "heatmaps.shard-1-of-3.npy",
            "heatmaps.shard-2-of-3.npy",
            "stats.shard-0-of-3.json",
            "stats.shard-1-of-3.json",
            "stats.shard-2-of-3.json"
        ]
    );
    let s0: serde_json::Value = serde_json::from_slice(
        &std::fs::read(t.path().join("shards/stats.shard-0-of-3.json")).unwrap(),
    )
    .unwrap();
    assert_eq!(s0["scans"], 3, "every third of 9 scans");
    let (code, _, err) = run(&["merge", &o("shards")]);
    assert_eq!(code, 0, "{err}");
    let one = outputs(&t.path().join("one"));
    let mut merged = outputs(&t.path().join("shards"));
    merged.retain(|k, _| !k.contains(".shard-"));
    assert_eq!(
        one.get("stats.json"),
        merged.get("stats.json"),
        "stats.json byte for byte"
    );
    assert_eq!(one, merged, "and every other file");
    // a second merge gives the same files again
    let (code, _, err) = run(&["merge", &o("shards")]);
    assert_eq!(code, 0, "{err}");
    let mut again = outputs(&t.path().join("shards"));
    again.retain(|k, _| !k.contains(".shard-"));
    assert_eq!(one, again);
    // a shard rerun with another partition replaces its own files; the set no longer merges
    stats(&[
        "stats",
        d,
        "--out",
        &o("shards"),
        "--partition",
        "azimuth",
        "--sweep",
        "--shard",
        "1/3",
        "--quiet",
    ]);
    let (code, _, err) = run(&["merge", &o("shards")]);
    assert_eq!(code, 2);
    assert!(err.contains("partition differs"), "{err}");
    // an output folder holding stats is refused without --overwrite, replaced with it
    let (code, _, err) = run(&["stats", d, "--out", &o("one"), "--quiet"]);
    assert_eq!(code, 2);
    assert!(err.contains("--overwrite"), "{err}");
    stats(&["stats", d, "--out", &o("one"), "--quiet", "--overwrite"]);
    assert!(
        !t.path().join("one/entropy.csv").exists(),
        "the old sweep's files are gone"
    );
}

#[test]
fn a_convert_cache_gives_the_beam_counts_and_heatmaps_of_its_dataset() {
    let data = synth();
    let t = tempfile::tempdir().unwrap();
    let cache = t.path().join("cache");
    stats(&[
        "convert",
        s(data.path()),
        "--out",
        s(&cache),
        "--no-voxel",
        "--quiet",
    ]);
    let (a, b) = (t.path().join("a"), t.path().join("b"));
    stats(&["stats", s(data.path()), "--out", s(&a), "--quiet"]);
    stats(&["stats", s(&cache), "--out", s(&b), "--quiet"]);
    let read = |p: &Path| -> serde_json::Value {
        serde_json::from_slice(&std::fs::read(p.join("stats.json")).unwrap()).unwrap()
    };
    let (va, vb) = (read(&a), read(&b));
    assert_eq!(va["counts"], vb["counts"]);
    assert_eq!(va["entropy"], vb["entropy"]);
    assert_eq!(
        std::fs::read(a.join("heatmaps.npy")).unwrap(),
        std::fs::read(b.join("heatmaps.npy")).unwrap()
    );
    // a cache keeps pixels, not points: a partition that needs coordinates is refused
    let (code, _, err) = run(&[
        "stats",
        s(&cache),
        "--out",
        s(&t.path().join("c")),
        "--partition",
        "inclination",
    ]);
    assert_eq!(code, 2);
    assert!(err.contains("needs the points"), "{err}");
}

/// The text chunks of a PNG (tEXt and iTXt), and its RGB pixels.
fn png(path: &Path) -> (Vec<(String, String)>, Vec<[u8; 3]>) {
    let dec = png::Decoder::new(std::fs::File::open(path).unwrap());
    let mut r = dec.read_info().unwrap();
    let mut buf = vec![0; r.output_buffer_size()];
    let info = r.next_frame(&mut buf).unwrap();
    assert_eq!(info.color_type, png::ColorType::Rgb);
    let mut texts: Vec<(String, String)> = r
        .info()
        .uncompressed_latin1_text
        .iter()
        .map(|t| (t.keyword.clone(), t.text.clone()))
        .collect();
    for t in &r.info().utf8_text {
        texts.push((t.keyword.clone(), t.get_text().unwrap()));
    }
    let px = buf[..info.buffer_size()]
        .chunks_exact(3)
        .map(|c| [c[0], c[1], c[2]])
        .collect();
    (texts, px)
}

/// Found by the trial: distribution.png's footer and stats.json read "a1 is the top group of
/// beams (range-image rows 0.., …", as if cut off. The rows are named in full.
#[test]
fn the_beam_partition_names_the_rows_of_a1_in_full() {
    let data = synth();
    let t = tempfile::tempdir().unwrap();
    for (areas, range, rows) in [
        ("8", "64x2048", "rows 0-7,"),
        ("3", "32x1920", "rows 0-10,"),
    ] {
        let out = t.path().join(areas);
        stats(&[
            "stats",
            s(data.path()),
            "--out",
            s(&out),
            "--areas",
            areas,
            "--range",
            range,
            "--quiet",
        ]);
        let v: serde_json::Value =
            serde_json::from_slice(&std::fs::read(out.join("stats.json")).unwrap()).unwrap();
        let a1 = v["partition"]["area_0"].as_str().unwrap();
        assert!(
            a1.contains(rows) && !a1.contains(".."),
            "{areas} areas: {a1}"
        );
        let md = std::fs::read_to_string(out.join("stats.md")).unwrap();
        assert!(md.contains(rows), "stats.md names the rows: {md}");
    }
}

#[test]
fn pngs_decode_and_carry_class_names_and_the_dataset_colours() {
    let data = synth();
    let t = tempfile::tempdir().unwrap();
    let out = t.path().join("o");
    stats(&[
        "stats",
        s(data.path()),
        "--out",
        s(&out),
        "--sweep",
        "--quiet",
    ]);
    // the colours of semantic-kitti-api's semantic-kitti.yaml (BGR there) of the classes with
    // points; names from its labels section
    let v: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("stats.json")).unwrap()).unwrap();
    let yaml =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/data/config/semantic-kitti.yaml");
    let reference: Option<serde_norway::Value> = std::fs::read_to_string(&yaml)
        .ok()
        .map(|t| serde_norway::from_str(&t).unwrap());
    let present: Vec<&serde_json::Value> = v["classes"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|c| c["points"].as_u64().unwrap() > 0)
        .collect();
    assert!(
        present.len() >= 5,
        "the synthetic street has several classes"
    );
    let (texts, px) = png(&out.join("distribution.png"));
    let names = &texts.iter().find(|(k, _)| k == "Classes").unwrap().1;
    let colours: std::collections::HashSet<[u8; 3]> = px.iter().copied().collect();
    for c in &present {
        let name = c["name"].as_str().unwrap();
        assert!(names.lines().any(|l| l == name), "{name} in {names}");
        let rgb: Vec<u8> = c["color"]
            .as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_u64().unwrap() as u8)
            .collect();
        if let Some(y) = &reference {
            // class -> raw id (learning_map_inv) -> color_map (BGR)
            let raw = y["learning_map_inv"][c["index"].as_u64().unwrap() as usize]
                .as_u64()
                .unwrap() as usize;
            let bgr: Vec<u8> = y["color_map"][raw]
                .as_sequence()
                .unwrap()
                .iter()
                .map(|x| x.as_u64().unwrap() as u8)
                .collect();
            assert_eq!(rgb, vec![bgr[2], bgr[1], bgr[0]], "{name}");
            assert_eq!(y["labels"][raw].as_str().unwrap(), name);
        }
        assert!(
            colours.contains(&[rgb[0], rgb[1], rgb[2]]),
            "{name}'s colour drawn"
        );
    }
    // the label column holds drawn glyphs: anti-aliased grey levels, not only flat fills
    let greys = colours
        .iter()
        .filter(|c| c[0] == c[1] && c[1] == c[2] && c[0] > 30 && c[0] < 220)
        .count();
    assert!(greys > 20, "text is rendered ({greys} grey levels)");
    let (texts, px) = png(&out.join("heatmaps.png"));
    let names = &texts.iter().find(|(k, _)| k == "Classes").unwrap().1;
    let colours: std::collections::HashSet<[u8; 3]> = px.iter().copied().collect();
    for c in &present {
        let name = c["name"].as_str().unwrap();
        assert!(names.lines().any(|l| l == name));
        let rgb: Vec<u8> = c["color"]
            .as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_u64().unwrap() as u8)
            .collect();
        assert!(
            colours.contains(&[rgb[0], rgb[1], rgb[2]]),
            "{name}'s swatch"
        );
        let (t1, _) = png(&out.join("heatmaps").join(format!("{name}.png")));
        assert!(t1.iter().any(|(k, t)| k == "Classes" && t == name));
    }
    let (texts, _) = png(&out.join("entropy.png"));
    let legend = &texts.iter().find(|(k, _)| k == "Legend").unwrap().1;
    for k in ["inclination", "beam", "azimuth", "radius", "random", "grid"] {
        assert!(legend.contains(k), "{legend}");
    }
    // on synthetic HDL-64E scans (evenly spaced beams in the synthetic sensor) the beam groups are
    // nearly the inclination bands: the beam line would hide the inclination line, so it is drawn
    // dashed and said to be (nearly) equal (found by the trial: the inclination line was hidden)
    assert!(
        legend
            .lines()
            .any(|l| l == "beam (≈ inclination)" || l == "beam (= inclination)"),
        "{legend}"
    );
}

#[test]
fn unlabeled_scans_get_point_density_and_say_so() {
    let root = shared_or_skip!("nuscenes");
    let t = tempfile::tempdir().unwrap();
    let (code, out, err) = run(&[
        "stats",
        s(&root),
        "--out",
        s(&t.path().join("o")),
        "--json",
        "--quiet",
    ]);
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(v["labeled_points"], 0);
    assert_eq!(v["points"], 34688, "../shared/data/README: 34,688 points");
    assert!(v["note"].as_str().unwrap().contains("no labeled points"));
    assert!(v["entropy"].is_null());
    let density: f64 = v["areas"]
        .as_array()
        .unwrap()
        .iter()
        .map(|a| a["density"].as_f64().unwrap())
        .sum();
    assert!((density - 1.0).abs() < 1e-12);
    // nuScenes: 32 rows from the ring column, 8 groups of 4 rings, group 0 the top rings 28–31
    assert_eq!(v["partition"]["range"]["height"], 32);
    assert!(std::fs::read_to_string(t.path().join("o/stats.md"))
        .unwrap()
        .contains("no labeled points"));
}

#[test]
fn bad_values_are_refused_before_anything_is_written() {
    let data = synth();
    let t = tempfile::tempdir().unwrap();
    let out = t.path().join("o");
    for (args, needle) in [
        (vec!["--areas", "0"], "--areas"),
        (vec!["--areas", "500"], "--areas"),
        (vec!["--partition", "rings"], "--partition"),
        (vec!["--azimuth-areas", "0"], "--azimuth-areas"),
        (vec!["--pitch=3,3"], "--pitch"),
        (vec!["--radius-max=-1"], "--radius-max"),
        (vec!["--radius-max", "nan"], "--radius-max"),
        (vec!["--shard", "3/3"], "--shard"),
        (vec!["--range", "0x10"], "--range"),
        (vec!["--jobs", "5000"], "--jobs"),
        (vec!["--sequences", "77"], "no sequence 77"),
        (vec!["--subset", "val"], "val subset"),
        // options the partition would ignore (trial of 2026-12-25: accepted without a word)
        (
            vec!["--pitch=3,-25"],
            "--pitch does not apply to --partition beam",
        ),
        (
            vec!["--partition", "random", "--radius-max", "10"],
            "--radius-max does not apply to --partition random",
        ),
    ] {
        let mut a = vec!["stats", s(data.path()), "--out", s(&out)];
        a.extend(args.iter().copied());
        let (code, _, err) = run(&a);
        assert_eq!(code, 2, "{args:?}: {err}");
        assert!(err.contains(needle), "{args:?}: {err}");
        assert!(!out.join("stats.json").exists());
    }
    let (code, _, err) = run(&["merge", s(&t.path().join("nothing"))]);
    assert_eq!(code, 2);
    assert!(err.contains("nothing"), "{err}");
    let (code, _, err) = run(&[
        "stats",
        s(data.path()),
        "--out",
        s(&data.path().join("sequences")),
    ]);
    assert_eq!(code, 2, "an output inside the input: {err}");
}

#[test]
fn demo_runs_stats_and_names_its_pictures() {
    let t = tempfile::tempdir().unwrap();
    let out = t.path().join("demo");
    let (code, stdout, err) = run(&["demo", "--out", s(&out), "--scans-per-sequence", "5"]);
    assert_eq!(code, 0, "{err}");
    let line = stdout
        .lines()
        .find(|l| l.starts_with("6. stats"))
        .unwrap_or_else(|| panic!("{stdout}"));
    for pic in ["distribution.png", "heatmaps.png", "entropy.png"] {
        assert!(line.contains(pic), "{line}");
        assert!(out.join("stats").join(pic).is_file(), "{pic}");
    }
    let v: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("stats/stats.json")).unwrap()).unwrap();
    assert_eq!(v["scans"], 10);
    assert_eq!(v["partition"]["kind"], "beam");
}

/// `lasermix merge` joins exactly the N stats shards of one run, in the folder they share: each
/// shard records `"shard": {"index", "count"}` in its stats.shard-I-of-N.json, a missing shard or
/// a file whose record is not the shard its name says is named, exit 2, and nothing is written.
/// The merged stats.json records no shard (byte for byte one run). The retired `stats merge`
/// points to `lasermix merge`.
#[test]
fn merge_takes_the_whole_set_of_stats_shards_each_once() {
    let data = synth();
    let t = tempfile::tempdir().unwrap();
    let dir = |n: &str| t.path().join(n);
    let shard = |out: &Path, i: usize| {
        let (code, _, err) = run(&[
            "stats",
            s(data.path()),
            "--out",
            s(out),
            "--shard",
            &format!("{i}/3"),
            "--quiet",
        ]);
        assert_eq!(code, 0, "{err}");
        let v: serde_json::Value = serde_json::from_slice(
            &std::fs::read(out.join(format!("stats.shard-{i}-of-3.json"))).unwrap(),
        )
        .unwrap();
        assert_eq!(
            (&v["shard"]["index"], &v["shard"]["count"]),
            (&serde_json::json!(i), &serde_json::json!(3))
        );
        assert_eq!(v["shard"]["dealt"]["items"], 9, "what the run dealt");
    };
    let sh = dir("sh");
    shard(&sh, 0);
    shard(&sh, 2);
    let (code, _, err) = run(&["merge", s(&sh)]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("missing: shard 1/3"), "{err}");
    assert!(!sh.join("stats.json").exists());
    let whole = dir("whole");
    let (code, _, err) = run(&["stats", s(data.path()), "--out", s(&whole), "--quiet"]);
    assert_eq!(code, 0, "{err}");
    // a whole run's stats.json under a shard's name is no shard
    std::fs::copy(whole.join("stats.json"), sh.join("stats.shard-1-of-3.json")).unwrap();
    std::fs::copy(
        whole.join("heatmaps.npy"),
        sh.join("heatmaps.shard-1-of-3.npy"),
    )
    .unwrap();
    let (code, _, err) = run(&["merge", s(&sh)]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("its name says 1/3"), "{err}");
    assert!(!sh.join("stats.json").exists());
    shard(&sh, 1);
    let (code, _, err) = run(&["merge", s(&sh)]);
    assert_eq!(code, 0, "{err}");
    assert_eq!(
        std::fs::read(sh.join("stats.json")).unwrap(),
        std::fs::read(whole.join("stats.json")).unwrap()
    );
    // a folder holding anything else is refused to a shard, naming it
    std::fs::write(sh.join("notes.txt"), "mine").unwrap();
    let (code, _, err) = run(&["stats", s(data.path()), "--out", s(&sh), "--shard", "0/3"]);
    assert_eq!(code, 2);
    assert!(err.contains("notes.txt"), "{err}");
    std::fs::remove_file(sh.join("notes.txt")).unwrap();
    // nor a shard of another count into a folder of shards of 3
    let (code, _, err) = run(&["stats", s(data.path()), "--out", s(&sh), "--shard", "0/2"]);
    assert_eq!(code, 2);
    assert!(err.contains("a run of 3 shards"), "{err}");
    assert!(!sh.join("stats.shard-0-of-2.json").exists());
    let (code, _, err) = run(&["stats", "merge", s(&sh), "--out", s(&dir("m"))]);
    assert_eq!(code, 2);
    assert!(err.contains("lasermix merge"), "{err}");
    assert!(!dir("m").exists());
}

/// `--sweep` on a recording without labels: every entropy is undefined, so the sweep's are null in
/// stats.json, empty in entropy.csv, said to be undefined, and entropy.png (lines of H(Y|A)) is
/// not drawn. Before: H(Y|A) = 0 for every partition, ranked as if perfect (found by the trial).
#[test]
fn the_sweep_of_unlabeled_scans_is_undefined_not_zero() {
    let t = tempfile::tempdir().unwrap();
    let rec = t.path().join("rec");
    let (code, _, err) = run(&[
        "synth",
        "--dataset",
        "mcap",
        "--out",
        s(&rec),
        "--sequences",
        "1",
        "--scans-per-sequence",
        "2",
        "--quiet",
    ]);
    assert_eq!(code, 0, "{err}");
    let file = std::fs::read_dir(&rec)
        .unwrap()
        .flatten()
        .map(|e| e.path())
        .find(|p| p.extension().is_some_and(|e| e == "mcap"))
        .expect("a recording");
    let o = t.path().join("o");
    let (code, out, err) = run(&["stats", s(&file), "--out", s(&o), "--sweep"]);
    assert_eq!(code, 0, "{err}");
    assert!(out.contains("sweep: undefined"), "{out}");
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(o.join("stats.json")).unwrap()).unwrap();
    assert_eq!(v["labeled_points"], 0);
    let sweep = v["sweep"].as_array().expect("the sweep's counts are kept");
    assert!(!sweep.is_empty());
    for e in sweep {
        assert!(
            e["h_y_given_a"].is_null() && e["mutual_information"].is_null(),
            "{e}"
        );
    }
    let csv = std::fs::read_to_string(o.join("entropy.csv")).unwrap();
    for line in csv.lines().skip(1) {
        assert!(
            line.ends_with(",,,"),
            "undefined entropies left empty: {line}"
        );
    }
    assert!(!o.join("entropy.png").exists());
    assert!(std::fs::read_to_string(o.join("stats.md"))
        .unwrap()
        .contains("Sweep: undefined"));
}

#[test]
fn a_second_stats_run_into_a_busy_folder_is_refused_naming_the_first() {
    let data = synth();
    let t = tempfile::tempdir().unwrap();
    let out = t.path().join("out");
    std::fs::create_dir(&out).unwrap();
    // a run is writing OUT (its lock held, as a live run holds it): a second run is refused with
    // exit 2, naming the holder, and writes nothing; the two would mix their files otherwise
    let held = lasermix::output::lock::lock_as(&out, None, &lasermix::output::lock::STATS).unwrap();
    let (code, _, err) = run(&["stats", s(data.path()), "--out", s(&out), "--quiet"]);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("another lasermix stats")
            && err.contains(&format!("pid {}@", std::process::id())),
        "the refusal names the holder: {err}"
    );
    assert!(!out.join("stats.json").exists());
    // a shard is refused too while the unsharded run holds OUT
    let (code, _, err) = run(&[
        "stats",
        s(data.path()),
        "--out",
        s(&out),
        "--shard",
        "0/2",
        "--quiet",
    ]);
    assert_eq!(code, 2, "{err}");
    drop(held);
    stats(&["stats", s(data.path()), "--out", s(&out), "--quiet"]);
    assert!(out.join("stats.json").exists());
}

/// A sweep measures every partition kind, with the pitch range, radius and seed given: its record
/// holds them, and shards of a sweep with other values are not merged (trial of 2026-12-25: the
/// record held none of them, so shards with and without `--pitch 2,-20` merged into numbers of
/// neither run).
#[test]
fn sweep_shards_of_other_pitch_or_radius_are_not_merged() {
    let data = synth();
    let t = tempfile::tempdir().unwrap();
    for (extra, what) in [
        (&["--pitch=2,-20"][..], "pitch"),
        (&["--radius-max", "20"][..], "radius"),
    ] {
        let out = t.path().join(what);
        let args = [
            "stats",
            s(data.path()),
            "--out",
            s(&out),
            "--sweep",
            "--quiet",
        ];
        stats(&[&args[..], &["--shard", "0/2"], extra].concat());
        stats(&[&args[..], &["--shard", "1/2"]].concat());
        let (code, _, err) = run(&["merge", s(&out)]);
        assert_eq!(code, 2, "{what}: {err}");
        assert!(err.contains("partition differs"), "{what}: {err}");
    }
    let out = t.path().join("one");
    let args = [
        "stats",
        s(data.path()),
        "--out",
        s(&out),
        "--sweep",
        "--quiet",
    ];
    stats(
        &[
            &args[..],
            &["--pitch=2,-20", "--radius-max", "20", "--seed", "7"],
        ]
        .concat(),
    );
    let v: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("stats.json")).unwrap()).unwrap();
    let p = &v["partition"];
    assert_eq!(
        (
            p["pitch_deg"].clone(),
            p["radius_max_m"].as_f64(),
            p["seed"].as_u64()
        ),
        (serde_json::json!([-20.0, 2.0]), Some(20.0), Some(7)),
        "{p}"
    );
}

//! The command line as a new user meets it: one angle order for `--fov` and `--pitch`, each error
//! printed once, no output folder left by a command refused up front, lists written by Windows
//! editors (a UTF-8 byte-order mark) read as they look.

mod common;
use common::{run, s};
use lasermix::core::kind::Kind;
use std::path::Path;

fn read(p: &Path) -> Vec<u8> {
    std::fs::read(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

/// `--pitch` takes UP,DOWN as `--fov` does; the old order DOWN,UP gives the same outputs with a
/// deprecation warning; the preset (3,-25 for SemanticKITTI) is the same range.
#[test]
fn pitch_takes_up_down_like_fov() {
    let root = common::synth(Kind::SemanticKitti, 1, 4, Some(64), 4);
    let d = tempfile::tempdir().unwrap();
    let pairs = d.path().join("pairs.txt");
    std::fs::write(&pairs, "00/000000 00/000001\n00/000002 00/000003 3\n").unwrap();
    let mix = |name: &str, pitch: Option<&str>| {
        let out = d.path().join(name);
        let mut args = vec![
            "mix".to_string(),
            s(root.path()).into(),
            "--out".into(),
            s(&out).into(),
            "--pairs".into(),
            s(&pairs).into(),
        ];
        if let Some(p) = pitch {
            args.push(format!("--pitch={p}"));
        }
        let args: Vec<&str> = args.iter().map(String::as_str).collect();
        let (code, _, err) = run(&args);
        (code, err, out)
    };
    let (code, err, new) = mix("new", Some("3,-25"));
    assert_eq!(code, 0, "UP,DOWN: {err}");
    assert!(!err.contains("deprecated"), "{err}");
    let rec: serde_json::Value = serde_json::from_str(
        std::str::from_utf8(&read(&new.join("mix.jsonl")))
            .unwrap()
            .lines()
            .next()
            .unwrap(),
    )
    .unwrap();
    let bounds = rec["bounds_deg"].as_array().unwrap();
    assert_eq!(bounds[0], 3.0, "{rec}");
    assert_eq!(bounds[bounds.len() - 1], -25.0, "{rec}");
    let (code, err, old) = mix("old", Some("-25,3"));
    assert_eq!(code, 0, "DOWN,UP: {err}");
    assert!(
        err.contains("warning: --pitch -25,3: DOWN,UP is the old order and is deprecated")
            && err.contains("--pitch 3,-25"),
        "{err}"
    );
    let (code, err, preset) = mix("preset", None);
    assert_eq!(code, 0, "{err}");
    assert_eq!(common::tree_bytes(&new), common::tree_bytes(&old));
    assert_eq!(common::tree_bytes(&new), common::tree_bytes(&preset));
    for bad in ["3,3", "nan,-25", "3,inf", "90,-25", "3"] {
        let (code, err, out) = mix("bad", Some(bad));
        assert_eq!(code, 2, "--pitch {bad}: {err}");
        assert!(err.contains("--pitch"), "{err}");
        assert!(!out.exists());
    }
    let (_, help, _) = run(&["mix", "--help"]);
    assert!(help.contains("--pitch <UP,DOWN>"), "{help}");
    let (_, help, _) = run(&["convert", "--help"]);
    assert!(help.contains("--fov <UP,DOWN>"), "{help}");
    // --fov kept its order: DOWN,UP is an error that says which comes first
    let (code, _, err) = run(&["convert", "x", "--out", "y", "--fov=-25,3"]);
    assert_eq!(code, 2);
    assert!(err.contains("UP comes first: 3,-25"), "{err}");
}

/// A scan whose conversion fails is reported once, not again for its preview.
#[test]
fn a_failed_scan_is_reported_once() {
    let root = common::synth(Kind::SemanticKitti, 1, 3, Some(64), 4);
    std::fs::write(
        root.path().join("sequences/00/velodyne/000001.bin"),
        [0u8; 10],
    )
    .unwrap();
    let d = tempfile::tempdir().unwrap();
    let (code, _, err) = run(&[
        "convert",
        s(root.path()),
        "--out",
        s(&d.path().join("cache")),
        "--preview",
        "3",
    ]);
    assert_eq!(code, 1, "{err}");
    assert_eq!(err.matches("000001.bin").count(), 1, "{err}");
    assert!(err.contains("error: scan 00/000001:"), "{err}");
    // the other scans' previews are there
    let previews = std::fs::read_dir(d.path().join("cache/preview"))
        .unwrap()
        .count();
    assert!(previews >= 2, "{previews} previews");
}

/// A command refused before its work (exit 2) leaves no output folder behind.
#[test]
fn a_refused_command_creates_no_output_folder() {
    let root = common::synth(Kind::SemanticKitti, 2, 3, Some(64), 4);
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("out");
    let list = d.path().join("list.txt");
    std::fs::write(&list, "07/000000\n").unwrap();
    let pairs = d.path().join("pairs.txt");
    std::fs::write(&pairs, "00/000000 00/000001 100\n").unwrap();
    let r = s(root.path());
    for args in [
        &["convert", r, "--out", s(&out), "--sequences", "05"][..],
        &["convert", r, "--out", s(&out), "--sequences", ","],
        &["convert", r, "--out", s(&out), "--list", s(&list)],
        &["mix", r, "--out", s(&out), "--pairs", s(&pairs)],
        &["split", "uniform", r, "--out", s(&out), "--subset", "val"],
        &["split", "import", r, s(&list), s(&list), "--out", s(&out)],
    ] {
        let (code, _, err) = run(args);
        assert_eq!(code, 2, "{args:?}: {err}");
        assert!(!out.exists(), "{args:?} left {} behind", out.display());
    }
    // a format the dataset cannot be written in is refused before OUT is made
    let Some(mcap) = common::shared("mcap/kitti-000000-ros2.mcap") else {
        return;
    };
    let (code, _, err) = run(&[
        "split",
        "uniform",
        s(&mcap),
        "--out",
        s(&out),
        "--subset",
        "all",
        "--format",
        "lasermix",
    ]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("LaserMix lists"), "{err}");
    assert!(!out.exists(), "split left {} behind", out.display());
}

/// A list or pairs file that starts with a UTF-8 byte-order mark (as Windows editors write)
/// names its first scan as written.
#[test]
fn a_byte_order_mark_is_not_part_of_the_first_line() {
    let root = common::synth(Kind::SemanticKitti, 1, 3, Some(64), 4);
    let d = tempfile::tempdir().unwrap();
    let list = d.path().join("list.txt");
    std::fs::write(&list, "\u{feff}00/000000\r\n00/000002\r\n").unwrap();
    let cache = d.path().join("cache");
    let v = common::json(&[
        "convert",
        s(root.path()),
        "--out",
        s(&cache),
        "--list",
        s(&list),
        "--no-voxel",
        "--json",
    ]);
    assert_eq!(v["done"], 2, "{v}");
    let pairs = d.path().join("pairs.txt");
    std::fs::write(&pairs, "\u{feff}00/000000 00/000001\n").unwrap();
    let (code, _, err) = run(&[
        "mix",
        s(root.path()),
        "--out",
        s(&d.path().join("mix")),
        "--pairs",
        s(&pairs),
    ]);
    assert_eq!(code, 0, "{err}");
    let out = d.path().join("split");
    let v = common::json(&[
        "split",
        "import",
        s(root.path()),
        s(&list),
        "--out",
        s(&out),
        "--json",
    ]);
    assert_eq!(v[0]["scans"], 2, "{v}");
    assert_eq!(
        std::fs::read_to_string(out.join("list.txt")).unwrap(),
        "00/000000\n00/000002\n"
    );
}

/// A negative value given after a space (`--swap-ratio -0.1`) reaches the option's own check and is
/// refused with its rule, not taken for an unknown flag `-0` (found by the new-user trial).
#[test]
fn negative_values_after_a_space_are_checked_by_the_option() {
    for (args, rule) in [
        (
            vec![
                "mix",
                "r",
                "--out",
                "o",
                "--pairs",
                "p",
                "--strategy",
                "polarmix",
                "--swap-ratio",
                "-0.1",
            ],
            "not a probability",
        ),
        (
            vec![
                "mix",
                "r",
                "--out",
                "o",
                "--pairs",
                "p",
                "--strategy",
                "polarmix",
                "--rotate-paste-ratio",
                "-1",
            ],
            "not a probability",
        ),
        (
            vec!["stats", "r", "--out", "o", "--radius-max", "-5"],
            "positive number of metres",
        ),
    ] {
        let (code, _, err) = common::run(&args);
        assert_eq!(code, 2, "{args:?}: {err}");
        assert!(
            err.contains(rule) && !err.contains("unexpected argument"),
            "{args:?}: {err}"
        );
    }
}

/// Issue 25, point 2: `info` and `stats` count labeled points alike (points of a class other
/// than ignore): a mix of an unlabeled recording has label files (all `unlabeled`), so 2 scans with
/// labels and 0 labeled points, in both.
#[test]
fn info_and_stats_count_labeled_points_alike() {
    let mcap = shared_or_skip!("mcap/kitti-000000-ros2.mcap");
    let d = tempfile::tempdir().unwrap();
    let pairs = d.path().join("pairs.txt");
    std::fs::write(
        &pairs,
        "/kitti/velodyne_points/0 /kitti/velodyne_points/0\n",
    )
    .unwrap();
    let out = d.path().join("mixed");
    let (code, _, err) = run(&[
        "mix",
        s(&mcap),
        "--out",
        s(&out),
        "--pairs",
        s(&pairs),
        "--quiet",
    ]);
    assert_eq!(code, 0, "{err}");
    let info = common::json(&["info", s(&out), "--json"]);
    assert_eq!(info["labeled_scans"], 2, "{info}");
    assert_eq!(info["labeled_points"], 0, "{info}");
    let (_, text, _) = run(&["info", s(&out)]);
    assert!(
        text.contains("(2 with labels)") && text.contains("(0 labeled)"),
        "{text}"
    );
    let st = d.path().join("stats");
    let (code, text, err) = run(&["stats", s(&out), "--out", s(&st)]);
    assert_eq!(code, 0, "{err}");
    assert!(
        text.contains("2 scans (2 with labels), 246778 points (0 labeled)"),
        "{text}"
    );
    // and on a labeled dataset the two agree on the count
    let root = common::synth(Kind::SemanticKitti, 1, 2, Some(64), 5);
    let info = common::json(&["info", s(root.path()), "--json"]);
    let st = d.path().join("stats-synth");
    let stats = common::json(&["stats", s(root.path()), "--out", s(&st), "--json"]);
    let stats_labeled: u64 = stats["classes"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| c["points"].as_u64().unwrap())
        .sum();
    assert!(stats_labeled > 0);
    assert_eq!(
        info["labeled_points"].as_u64(),
        Some(stats_labeled),
        "{info}"
    );
}

/// Issue 25, point 4: `info` describes lasermix's own folders — a `convert` cache and a
/// `mix --cache` output — from their manifests: scans, parameters, sensor, classes, and what is
/// finished or missing (a scan folder removed makes it incomplete, exit 1).
#[test]
fn info_describes_a_convert_cache_and_a_mix_cache() {
    let root = common::synth(Kind::SemanticKitti, 1, 4, Some(256), 6);
    let d = tempfile::tempdir().unwrap();
    let cache = d.path().join("cache");
    let (code, _, err) = run(&[
        "convert",
        s(root.path()),
        "--out",
        s(&cache),
        "--range",
        "64x256",
        "--quiet",
    ]);
    assert_eq!(code, 0, "{err}");
    let v = common::json(&["info", s(&cache), "--json"]);
    assert_eq!(v["kind"], "cache", "{v}");
    assert_eq!(v["scans"], 4, "{v}");
    assert_eq!(v["finished"], 4, "{v}");
    assert_eq!(v["complete"], true, "{v}");
    assert_eq!(v["dataset"], "semantickitti", "{v}");
    assert_eq!(v["params"]["range"]["width"], 256, "{v}");
    assert_eq!(v["labels"]["class_names"][1], "car", "{v}");
    assert_eq!(v["labeled_scans"], 4, "{v}");
    let (code, text, err) = run(&["info", s(&cache)]);
    assert_eq!(code, 0, "{err}");
    assert!(
        text.contains("convert cache at")
            && text.contains("range image 64x256")
            && text.contains("complete: 4 of 4 scans finished"),
        "{text}"
    );
    // --sensor applies to datasets, not to a cache made for one sensor
    let (code, _, err) = run(&["info", s(&cache), "--sensor", "hdl64"]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("--sensor does not apply to a cache"), "{err}");
    // a mix --cache output
    let pairs = d.path().join("pairs.txt");
    std::fs::write(&pairs, "00/000000 00/000001\n00/000002 00/000003\n").unwrap();
    let mixed = d.path().join("mixed");
    let (code, _, err) = run(&[
        "mix",
        "--cache",
        s(&cache),
        "--out",
        s(&mixed),
        "--pairs",
        s(&pairs),
        "--quiet",
    ]);
    assert_eq!(code, 0, "{err}");
    let v = common::json(&["info", s(&mixed), "--json"]);
    assert_eq!(v["kind"], "mix-cache", "{v}");
    assert_eq!(v["pairs"], 2, "{v}");
    assert_eq!(v["scans"], 4, "{v}");
    assert_eq!(v["complete"], true, "{v}");
    // a scan folder gone: incomplete, named, exit 1
    std::fs::remove_dir_all(cache.join("scans/00/000002")).unwrap();
    let (code, out, err) = run(&["info", s(&cache), "--json"]);
    assert_eq!(code, 1, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(v["finished"], 3, "{v}");
    assert_eq!(v["incomplete"][0], "00/000002", "{v}");
    assert!(err.contains("00/000002"), "{err}");
}

/// Issue 25, point 5: lists are read whole from pipes — a shell's `<(…)` (`/dev/fd/N`), a FIFO —
/// and from standard input as `-`, for `mix --pairs`, `--labeled`/`--unlabeled` and `--list`;
/// stdin serves one list; a dataset's files stay regular files only.
#[test]
fn lists_are_read_from_pipes_and_stdin() {
    let root = common::synth(Kind::SemanticKitti, 1, 4, Some(64), 7);
    let d = tempfile::tempdir().unwrap();
    let r = s(root.path());
    let pairs = "00/000000 00/000001\n";
    // `-`: standard input
    let out = d.path().join("from-stdin");
    let o = common::lasermix()
        .args(["mix", r, "--out", s(&out), "--pairs", "-", "--quiet"])
        .write_stdin(pairs)
        .output()
        .unwrap();
    assert_eq!(
        o.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    assert!(out.join("sequences/00/velodyne/000001.bin").is_file());
    // a shell's process substitution
    let out2 = d.path().join("from-fd");
    let bin = assert_cmd::cargo::cargo_bin("lasermix");
    let script = format!(
        "{:?} mix {r:?} --out {:?} --pairs <(printf '00/000000 00/000001\\n') --quiet && {:?} convert {r:?} --out {:?} --list <(echo 00/000003) --range 64x64 --quiet",
        bin, out2, bin, d.path().join("cache")
    );
    let o = std::process::Command::new("bash")
        .args(["-c", &script])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    for f in ["000000.bin", "000001.bin"] {
        assert_eq!(
            read(&out.join("sequences/00/velodyne").join(f)),
            read(&out2.join("sequences/00/velodyne").join(f)),
            "{f}: a pipe reads as the file"
        );
    }
    let v = common::json(&["info", s(&d.path().join("cache")), "--json"]);
    assert_eq!(v["scans"], 1, "{v}");
    // a named FIFO, with its writer
    let fifo = d.path().join("unlabeled.fifo");
    assert!(std::process::Command::new("mkfifo")
        .arg(&fifo)
        .status()
        .unwrap()
        .success());
    let labeled = d.path().join("labeled.txt");
    std::fs::write(&labeled, "00/000000\n").unwrap();
    let writer = {
        let fifo = fifo.clone();
        std::thread::spawn(move || std::fs::write(fifo, "00/000002\n00/000003\n").unwrap())
    };
    let out3 = d.path().join("from-fifo");
    let (code, _, err) = run(&[
        "mix",
        r,
        "--out",
        s(&out3),
        "--labeled",
        s(&labeled),
        "--unlabeled",
        s(&fifo),
        "--quiet",
    ]);
    writer.join().unwrap();
    assert_eq!(code, 0, "{err}");
    assert!(out3.join("sequences/00/velodyne/000003.bin").is_file());
    // stdin serves one list only
    let o = common::lasermix()
        .args([
            "mix",
            r,
            "--out",
            s(&d.path().join("twice")),
            "--labeled",
            "-",
            "--unlabeled",
            "-",
        ])
        .write_stdin("00/000000\n")
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("standard input was already read"), "{err}");
    // a device is still refused, and a dataset file that is a FIFO still fails as not regular
    let (code, _, err) = run(&[
        "mix",
        r,
        "--out",
        s(&d.path().join("dev")),
        "--pairs",
        "/dev/zero",
    ]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("not a regular file"), "{err}");
}

/// The advice a library error carries reaches every place the binary prints it: a scan `info`
/// cannot read, and the same scan failing `convert`.
#[test]
fn every_printed_error_carries_its_advice() {
    let d = tempfile::tempdir().unwrap();
    let bin = d.path().join("nan.bin");
    let mut bytes = Vec::new();
    for v in [1.0f32, 2.0, 3.0, 0.5, f32::NAN, 1.0, 1.0, 1.0] {
        bytes.extend_from_slice(&v.to_le_bytes());
    }
    std::fs::write(&bin, bytes).unwrap();
    let advice = "point 1 has a non-finite coordinate; pass --drop-invalid to drop such points";
    let (code, _, err) = common::run(&["info", common::s(&bin)]);
    assert_eq!(code, 1, "{err}");
    assert!(err.contains(advice), "info: {err}");
    let out = d.path().join("cache");
    let (code, _, err) = common::run(&["convert", common::s(&bin), "--out", common::s(&out)]);
    assert_eq!(code, 1, "{err}");
    assert!(err.contains(advice), "convert: {err}");
}

/// What the new-user trials of 2026-12-25 tripped on, each said plainly: a cache given to a
/// command that reads datasets (or an unfinished one), a folder given as --label-config, a
/// ratio given twice, a scan in both the labeled and the unlabeled list, and mmdet3d infos of a
/// nuScenes dataroot without tables (whose tokens would be empty).
#[test]
fn slips_of_a_new_user_are_named() {
    let d = tempfile::tempdir().unwrap();
    let tiny = common::fixture("semantickitti-tiny");
    let cache = d.path().join("cache");
    let (code, _, err) = run(&[
        "convert",
        s(&tiny),
        "--out",
        s(&cache),
        "--no-voxel",
        "--quiet",
    ]);
    assert_eq!(code, 0, "{err}");
    let (code, _, err) = run(&["eval", s(&cache), "--predictions", s(&tiny)]);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("a lasermix cache, not a dataset")
            && err.contains("give the dataset it was converted from"),
        "{err}"
    );
    let half = d.path().join("half");
    std::fs::create_dir_all(half.join("scans/00")).unwrap();
    let (code, _, err) = run(&["info", s(&half)]);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("whose conversion did not finish") && err.contains("rerun that convert"),
        "{err}"
    );

    let out = d.path().join("out");
    let (code, _, err) = run(&[
        "convert",
        s(&tiny),
        "--out",
        s(&out),
        "--label-config",
        s(d.path()),
    ]);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("--label-config") && err.contains("not a file"),
        "{err}"
    );
    assert!(!out.exists());

    let sp = d.path().join("split");
    let args = [
        "split",
        "uniform",
        s(&tiny),
        "--out",
        s(&sp),
        "--ratios",
        "50,50",
        "--subset",
        "all",
    ];
    let (code, _, err) = run(&args);
    assert_eq!(code, 0, "{err}");
    assert!(
        err.contains("--ratios: 1 of the 2 ratios given repeat an earlier one"),
        "{err}"
    );
    let list = sp.join("semantickitti_50pct.txt");
    let (code, _, err) = run(&[
        "mix",
        s(&tiny),
        "--labeled",
        s(&list),
        "--unlabeled",
        s(&list),
        "--out",
        s(&out),
        "--quiet",
    ]);
    assert_eq!(code, 0, "{err}");
    assert!(
        err.contains("both list") && err.contains("mixed as labeled scans and"),
        "{err}"
    );

    // a nuScenes dataroot of samples/LIDAR_TOP alone: no sample tokens to write
    let nus = common::synth(lasermix::core::kind::Kind::NuScenes, 1, 2, None, 5);
    let bare = d.path().join("bare");
    common::copy_tree(&nus.path().join("samples"), &bare.join("samples"));
    let infos = d.path().join("infos");
    for format in ["mmdet3d", "lasermix"] {
        let (code, _, err) = run(&[
            "split",
            "uniform",
            s(&bare),
            "--out",
            s(&infos),
            "--ratios",
            "50",
            "--subset",
            "all",
            "--format",
            format,
        ]);
        assert_eq!(code, 2, "{format}: {err}");
        assert!(
            err.contains("without a sample token (no tables?)"),
            "{format}: {err}"
        );
        assert!(!infos.exists(), "{format}");
    }
}

/// info of a cache some of whose scans failed when converted counts them in its summary line and
/// prints each as a failure (it exits 1), not as a warning.
#[test]
fn info_of_a_cache_prints_its_failed_scans_as_failures() {
    let d = tempfile::tempdir().unwrap();
    let root = d.path().join("data");
    common::copy_tree(&common::fixture("semantickitti-tiny"), &root);
    // a label file cut short fails its scan
    let label = root.join("sequences/00/labels/000000.label");
    let bytes = std::fs::read(&label).unwrap();
    std::fs::write(&label, &bytes[..bytes.len() - 4]).unwrap();
    let cache = d.path().join("cache");
    let (code, _, err) = run(&["convert", s(&root), "--out", s(&cache), "--quiet"]);
    assert_eq!(code, 1, "{err}");
    let (code, out, err) = run(&["info", s(&cache)]);
    assert_eq!(code, 1, "{out}{err}");
    assert!(out.contains("; 1 failed when converted"), "{out}");
    assert!(
        err.contains("error: scan 00/000000: failed when converted: "),
        "{err}"
    );
    assert!(!err.contains("warning: failed when written"), "{err}");
}

/// A single file's scan has no sequence: `info` of the file called its row "(single file)", and
/// `info` of its cache printed an empty name (trial of 2026-12-25); a nuScenes folder without its
/// tables was called a single file. Both say "(no sequence or scene)" now, and `--sequences`
/// says that there are none.
#[test]
fn info_of_a_single_files_cache_names_its_row() {
    let tiny = common::fixture("semantickitti-tiny/sequences/00/velodyne/000000.bin");
    let d = tempfile::tempdir().unwrap();
    let cache = d.path().join("cache");
    let (code, _, err) = run(&["convert", s(&tiny), "--out", s(&cache), "--quiet"]);
    assert_eq!(code, 0, "{err}");
    for root in [&tiny, &cache] {
        let (code, out, err) = run(&["info", s(root)]);
        assert_eq!(code, 0, "{err}");
        let row = out.lines().nth(2).unwrap_or_default();
        assert_eq!(
            row.split_whitespace().collect::<Vec<_>>(),
            ["(no", "sequence", "or", "scene)", "1"],
            "{out}"
        );
    }
    let c2 = d.path().join("c2");
    let args = ["convert", s(&tiny), "--out", s(&c2), "--sequences", "00"];
    let (code, _, err) = run(&args);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("(sequences found: none: its scans have no sequence or scene)"),
        "{err}"
    );
}

//! The command line's values are parsed by clap: a bad number, size, angle, grid, shard, ratio or
//! list fails with clap's usage error (exit 2, the option named) before any dataset is opened.
//! Every case gives a ROOT that does not exist and an output folder that does not exist yet: had
//! the command got as far as opening the dataset, the error would name the missing ROOT instead,
//! and had it written anything, the output folder would exist.

mod common;

use std::path::Path;

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// Runs `args` and asserts that clap refused `option` with exit 2, and that nothing was read or
/// written.
fn refused(args: &[&str], option: &str, out: &Path) {
    let (code, stdout, err) = common::run(args);
    assert_eq!(code, 2, "lasermix {args:?}: exit {code}\n{stdout}{err}");
    assert!(
        err.contains("invalid value") && err.contains(&format!("'{option}")),
        "lasermix {args:?}: not clap's error naming {option}:\n{err}"
    );
    assert!(
        !err.to_lowercase().contains("no such file"),
        "lasermix {args:?}: a file was opened before the value was checked:\n{err}"
    );
    assert!(
        !out.exists(),
        "lasermix {args:?}: wrote {} before refusing {option}",
        out.display()
    );
}

/// Each case: the option and its bad value, given to `command ROOT --out OUT [extra…]`.
fn refuse_all(command: &[&str], extra: &[&str], cases: &[(&str, &str)]) {
    let d = tempfile::tempdir().unwrap();
    let root = d.path().join("no-such-root");
    let out = d.path().join("out");
    for (option, value) in cases {
        // a value that starts with `-` is taken for an option unless joined with `=`
        if !value.starts_with('-') {
            let mut args: Vec<&str> = command.to_vec();
            args.extend([s(&root), "--out", s(&out)]);
            args.extend(extra);
            args.extend([option, value]);
            refused(&args, option, &out);
        }
        let joined = format!("{option}={value}");
        let mut args: Vec<&str> = command.to_vec();
        args.extend([s(&root), "--out", s(&out)]);
        args.extend(extra);
        args.push(&joined);
        refused(&args, option, &out);
    }
}

#[test]
fn convert_refuses_bad_values_before_opening_the_dataset() {
    refuse_all(
        &["convert"],
        &[],
        &[
            ("--range", "64.5x2048"),
            ("--range", "0x2048"),
            ("--range", "64"),
            ("--range", "64x2048x2"),
            ("--range", "64xnan"),
            ("--range", "99999999x2048"),
            ("--fov", "nan,3"),
            ("--fov", "3,nan"),
            ("--fov", "inf,-25"),
            ("--fov", "-25,3"),
            ("--fov", "3"),
            ("--fov", "120,-25"),
            ("--voxel", "1,180,20"),
            ("--voxel", "240.5,180,20"),
            ("--voxel", "240,180"),
            ("--voxel", "240,-180,20"),
            ("--voxel-bounds", "0,50,nan,3.14,-4,2"),
            ("--voxel-bounds", "0,50,-pi,pi,-4,inf"),
            ("--voxel-bounds", "50,0,-pi,pi,-4,2"),
            ("--voxel-bounds", "0,50,-pi,pi,-4"),
            ("--shard", "2/2"),
            ("--shard", "0/0"),
            ("--shard", "1"),
            ("--shard", "-1/2"),
            ("--jobs", "-1"),
            ("--jobs", "x"),
            ("--jobs", "100000"),
            ("--preview", "-1"),
            ("--preview", "many"),
            ("--rows", "diagonal"),
            ("--dataset", "kitti"),
            ("--max-record-bytes", "0"),
            ("--max-record-bytes", "1e9"),
        ],
    );
}

#[test]
fn mix_refuses_bad_values_before_opening_anything() {
    let d = tempfile::tempdir().unwrap();
    let pairs = d.path().join("no-such-pairs.txt");
    refuse_all(
        &["mix"],
        &["--pairs", s(&pairs)],
        &[
            ("--pitch", "nan,3"),
            ("--pitch", "-25,nan"),
            ("--pitch", "3,3"),
            ("--pitch", "-90,3"),
            ("--pitch", "-25"),
            ("--areas", "0"),
            ("--areas", "2,0"),
            ("--areas", "65"),
            ("--areas", ""),
            ("--areas", "2.5"),
            ("--azimuth-areas", "0"),
            ("--azimuth-areas", "x"),
            ("--azimuth-areas", "361"),
            ("--azimuth-areas", "18446744073709551615"),
            ("--seed", "-1"),
            ("--seed", "x"),
            ("--jobs", "x"),
            ("--preview", "-1"),
            ("--strategy", "lasermix-diagonal"),
            ("--polarmix-classes", "0"),
            ("--polarmix-classes", "1,256"),
        ],
    );
    // with --cache: no cache is opened either
    let cache = d.path().join("no-such-cache");
    let out = d.path().join("out");
    refused(
        &[
            "mix",
            "--cache",
            s(&cache),
            "--out",
            s(&out),
            "--pairs",
            s(&pairs),
            "--areas",
            "0",
        ],
        "--areas",
        &out,
    );
}

#[test]
fn split_refuses_bad_ratios_blocks_and_names() {
    let cases: &[(&str, &str)] = &[
        ("--ratios", "100.5"),
        ("--ratios", "150"),
        ("--ratios", "0"),
        ("--ratios", "10,x"),
        ("--ratios", "-10"),
        ("--ratios", "0.0000001"),
        ("--seed", "x"),
        ("--format", "csv"),
        ("--subset", "test"),
    ];
    refuse_all(&["split", "uniform"], &[], cases);
    refuse_all(
        &["split", "sequential"],
        &[],
        &[cases, &[("--blocks", "0"), ("--blocks", "x")]].concat(),
    );
    refuse_all(&["split", "import"], &["list.txt"], &[("--format", "csv")]);
}

#[test]
fn synth_demo_and_info_refuse_bad_values() {
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("out");
    for (option, value) in [
        ("--sequences", "0"),
        ("--sequences", "x"),
        ("--scans-per-sequence", "0"),
        ("--columns", "4"),
        ("--columns", "x"),
        ("--seed=-1", ""),
        ("--jobs", "x"),
        ("--dataset", "kitti"),
        ("--sensor", "os2"),
    ] {
        let args: Vec<&str> = ["synth", "--out", s(&out), option, value]
            .into_iter()
            .filter(|a| !a.is_empty())
            .collect();
        let option = option.split('=').next().unwrap();
        refused(&args, option, &out);
    }
    // `demo --scans-per-sequence 1` used to panic in rng.rs: 10% of 2 scans labels none
    for value in ["0", "1", "4", "x"] {
        refused(
            &["demo", "--out", s(&out), "--scans-per-sequence", value],
            "--scans-per-sequence",
            &out,
        );
    }
    let root = d.path().join("no-such-root");
    refused(&["info", s(&root), "--jobs", "x"], "--jobs", &out);
}

/// Good values pass clap: the command gets as far as the missing ROOT (exit 2, naming it).
#[test]
fn good_values_reach_the_dataset() {
    let d = tempfile::tempdir().unwrap();
    let root = d.path().join("no-such-root");
    let out = d.path().join("out");
    for extra in [
        &[
            "convert",
            "--range",
            "32x512",
            "--fov",
            "5,-20",
            "--voxel",
            "480,360,32",
            "--voxel-bounds",
            "0,50,-pi,pi,-4,2",
            "--shard",
            "1/2",
            "--rows",
            "ring",
            "--jobs",
            "2",
        ][..],
        &["convert", "--range", "64,2048", "--fov", "3x-25"],
        &[
            "split",
            "uniform",
            "--ratios",
            "0.5,10%,100",
            "--format",
            "mmdet3d",
        ],
        &["split", "sequential", "--blocks", "3", "--subset", "all"],
    ] {
        let mut args = vec![extra[0]];
        let mut rest = &extra[1..];
        if extra[0] == "split" {
            args.push(extra[1]);
            rest = &extra[2..];
        }
        args.extend([s(&root), "--out", s(&out)]);
        args.extend(rest);
        let (code, _, err) = common::run(&args);
        assert_eq!(code, 2, "{args:?}: {err}");
        assert!(
            !err.contains("invalid value") && err.contains("no-such-root"),
            "{args:?}: {err}"
        );
    }
    let pairs = d.path().join("pairs.txt");
    let (code, _, err) = common::run(&[
        "mix",
        s(&root),
        "--out",
        s(&out),
        "--pairs",
        s(&pairs),
        "--pitch",
        "3,-25",
        "--areas",
        "1,64",
        "--strategy",
        "lasermix-grid",
        "--azimuth-areas",
        "3",
    ]);
    assert_eq!(code, 2, "{err}");
    assert!(!err.contains("invalid value"), "{err}");
}

/// The enums' values are listed in `--help`, with their descriptions.
#[test]
fn help_lists_the_possible_values() {
    for (args, values) in [
        (
            &["convert", "--help"][..],
            &[
                "semantickitti",
                "scribblekitti",
                "nuscenes",
                "mcap",
                "inclination",
                "ring",
            ][..],
        ),
        (
            &["mix", "--help"],
            &[
                "lasermix",
                "lasermix-grid",
                "cutmix",
                "cutout",
                "mixup",
                "mix3d",
                "polarmix",
                "alternating inclination areas",
            ],
        ),
        (
            &["split", "uniform", "--help"],
            &["ids", "lasermix", "mmdet3d", "train", "val", "all"],
        ),
        (&["synth", "--help"], &["semantickitti", "nuscenes"]),
    ] {
        let (code, out, err) = common::run(args);
        assert_eq!(code, 0, "{err}");
        for v in values {
            assert!(out.contains(v), "{args:?} does not list {v}:\n{out}");
        }
    }
}

/// Ratios are percentages 0 < p ≤ 100: 100.5 floors to 100 scans of 100 but is not one.
#[test]
fn ratios_above_100_are_refused_by_the_library() {
    use lasermix::split::Ratio;
    for bad in ["100.5", "100.000001", "150", "0", "0.0", "x", "0.0000001"] {
        assert!(Ratio::parse(bad).is_err(), "{bad}");
        assert!(bad.parse::<Ratio>().is_err(), "{bad}");
    }
    for good in ["100", "100.0", "0.5", "0.000001", "10%"] {
        assert!(Ratio::parse(good).is_ok(), "{good}");
    }
    assert_eq!(
        Ratio::parse("100.5").unwrap_err().to_string(),
        "ratio \"100.5\" is not a percentage in (0, 100] with at most 6 decimals (e.g. 33.333333 for a third; the labeled count is floor(N·p/100))"
    );
}

/// The library has no command line: clap appears only in the binary's modules, and no library
/// error is a usage error.
#[test]
fn clap_lives_only_in_the_binary() {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let lib = std::fs::read_to_string(src.join("lib.rs")).unwrap();
    assert!(!lib.lines().any(|l| l.trim() == "pub mod cli;"));
    let main = std::fs::read_to_string(src.join("main.rs")).unwrap();
    assert!(main.lines().any(|l| l.trim() == "mod cli;"));
    fn walk(dir: &Path, found: &mut Vec<String>) {
        for e in std::fs::read_dir(dir).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                if p.file_name().unwrap() != "cli" {
                    walk(&p, found);
                }
            } else if p.extension().is_some_and(|x| x == "rs")
                && p.file_name().unwrap() != "main.rs"
            {
                let text = std::fs::read_to_string(&p).unwrap();
                for (n, line) in text.lines().enumerate() {
                    if line.contains("clap") || line.contains("Error::Usage") {
                        found.push(format!("{}:{}: {line}", p.display(), n + 1));
                    }
                }
            }
        }
    }
    let mut found = Vec::new();
    walk(&src, &mut found);
    assert!(found.is_empty(), "{}", found.join("\n"));
}

/// Issue 25, point 6: `--jobs -1` is refused by `--jobs` saying what it takes (not clap's tip to
/// pass `-1` after `--`, which would make it ROOT); every command takes `--quiet`, `split` too; a
/// usage line in an error is the one `--help` shows, not one listing the options given as if
/// they were required.
#[test]
fn flags_say_what_they_take_and_every_command_is_quiet() {
    use common::run;
    for args in [
        vec!["info", "r", "--jobs", "-1"],
        vec!["convert", "r", "--out", "o", "--jobs", "-1"],
        vec!["stats", "r", "--out", "o", "--jobs", "-2"],
    ] {
        let (code, _, err) = run(&args);
        assert_eq!(code, 2, "{args:?}: {err}");
        assert!(
            err.contains("--jobs takes a whole number from 0 to 1024 (0: one thread per core)")
                && !err.contains("-- -1")
                && !err.contains("tip:"),
            "{args:?}: {err}"
        );
    }
    let (code, _, err) = run(&["synth", "--out", "o", "--sequences", "-1"]);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("--sequences takes a whole number from 1 to 10000"),
        "{err}"
    );
    // counts past what the layouts number (sequences 00-99, frames 000000-999999) are refused
    // before anything is generated (before, 2^32 scans a sequence grew to gigabytes unwritten)
    for (flag, value, says) in [
        (
            "--sequences",
            "4294967296",
            "--sequences takes a whole number from 1 to 10000",
        ),
        ("--sequences", "101", "numbers its sequences 00 to 99"),
        (
            "--scans-per-sequence",
            "4294967296",
            "--scans-per-sequence takes a whole number from 1 to 1000000",
        ),
    ] {
        let (code, _, err) = run(&["synth", "--out", "o", flag, value]);
        assert_eq!(code, 2, "{err}");
        assert!(err.contains(says), "{err}");
    }
    // --quiet everywhere split goes
    let root = common::synth(lasermix::core::kind::Kind::SemanticKitti, 1, 4, Some(64), 8);
    let d = tempfile::tempdir().unwrap();
    let sp = d.path().join("sp");
    let (code, out, err) = run(&[
        "split",
        "uniform",
        s(root.path()),
        "--out",
        s(&sp),
        "--subset",
        "all",
        "--quiet",
    ]);
    assert_eq!(code, 0, "{err}");
    assert!(out.is_empty(), "{out}");
    let (code, out, err) = run(&["split", "check", s(root.path()), s(&sp), "--quiet"]);
    assert_eq!(code, 0, "{err}");
    assert!(out.is_empty(), "{out}");
    // the usage line of an error does not make --subset look required
    let (code, _, err) = run(&["split", "uniform", "r", "--subset", "val", "--bogus"]);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("Usage: lasermix split uniform [OPTIONS] --out <OUT> <ROOT>")
            && !err.contains("--subset <SUBSET> <ROOT>"),
        "{err}"
    );
}

/// A negative `--seed` says what a seed is (it said "invalid digit found in string"), in every
/// command that takes one; a byte count takes a fraction of its unit (`1.5G`, refused before).
#[test]
fn seeds_say_what_they_take_and_byte_counts_take_fractions() {
    let d = tempfile::tempdir().unwrap();
    let (root, out) = (d.path().join("no-such-root"), d.path().join("out"));
    for command in [&["mix"][..], &["split", "uniform"], &["stats"]] {
        let mut args: Vec<&str> = command.to_vec();
        args.extend([s(&root), "--out", s(&out), "--seed=-1"]);
        let (code, _, err) = common::run(&args);
        assert_eq!(code, 2, "{args:?}: {err}");
        assert!(
            err.contains("a seed is a whole number from 0 to 18446744073709551615"),
            "{args:?}: {err}"
        );
    }
    let (code, _, err) = common::run(&["synth", "--out", s(&out), "--seed=-1"]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("a seed is a whole number"), "{err}");
    // a count says what it takes too, not Rust's "invalid digit found in string"
    for command in ["convert", "mix"] {
        let args = [command, s(&root), "--out", s(&out), "--preview=-1"];
        let (code, _, err) = common::run(&args);
        assert_eq!(code, 2, "{args:?}: {err}");
        assert!(err.contains("--preview takes 0 or more"), "{args:?}: {err}");
        assert!(!err.contains("invalid digit"), "{args:?}: {err}");
    }
    // 1.5G passes the parser: the command goes on to the missing ROOT
    let (code, _, err) = common::run(&[
        "convert",
        s(&root),
        "--out",
        s(&out),
        "--max-scan-bytes",
        "1.5G",
    ]);
    assert_eq!(code, 2, "{err}");
    assert!(!err.contains("--max-scan-bytes"), "{err}");
    assert!(err.contains("no-such-root"), "{err}");
    assert!(!out.exists());
}

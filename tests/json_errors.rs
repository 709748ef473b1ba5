//! `--json` keeps its promise when things go wrong: a command that cannot run prints a JSON error
//! object on stdout (`{"error": ..., "exit": 2}`) besides the human message on stderr, and the
//! items that failed in a run that went on (scans, pairs) are listed in the JSON summary.

mod common;
use common::{run, s};
use lasermix::core::kind::Kind;

/// Runs `args`; asserts exit 2, one JSON error object on stdout, and the same message on stderr.
fn json_error(args: &[&str]) -> serde_json::Value {
    let (code, out, err) = run(args);
    assert_eq!(code, 2, "lasermix {args:?}: {out}{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap_or_else(|e| {
        panic!("lasermix {args:?}: stdout is not one JSON document ({e}): {out:?}")
    });
    assert_eq!(v["exit"], 2, "{v}");
    let msg = v["error"]
        .as_str()
        .unwrap_or_else(|| panic!("no error: {v}"));
    assert!(!msg.is_empty());
    assert!(
        err.contains(&format!("error: {msg}")),
        "lasermix {args:?}: the human message on stderr is not the JSON one:\n{err}\n{v}"
    );
    v
}

#[test]
fn every_command_that_cannot_run_prints_a_json_error() {
    let d = tempfile::tempdir().unwrap();
    let root = d.path().join("no-such-root");
    let out = d.path().join("out");
    let list = d.path().join("list.txt");
    std::fs::write(&list, "00/000000\n").unwrap();
    let file = d.path().join("a-file");
    std::fs::write(&file, "x").unwrap();
    let (r, o, l, f) = (s(&root), s(&out), s(&list), s(&file));
    for args in [
        &["info", r, "--json"][..],
        &["convert", r, "--out", o, "--json"],
        &["merge", r, "--json"],
        &["mix", r, "--out", o, "--pairs", l, "--json"],
        &["split", "uniform", r, "--out", o, "--json"],
        &["split", "sequential", r, "--out", o, "--json"],
        &["split", "check", r, o, "--json"],
        &["split", "import", r, l, "--out", o, "--json"],
        &["synth", "--out", f, "--json"],
    ] {
        let v = json_error(args);
        let msg = v["error"].as_str().unwrap();
        assert!(
            msg.contains("no-such-root") || msg.contains("a-file"),
            "{args:?}: the error names the path: {msg}"
        );
        assert!(!out.exists(), "{args:?} wrote {}", out.display());
    }
    // a value clap refuses is an error of the command too
    let v = json_error(&["convert", r, "--out", o, "--fov", "nan,3", "--json"]);
    assert!(v["error"].as_str().unwrap().contains("--fov"), "{v}");
    // without --json, stdout stays empty
    let (code, stdout, _) = run(&["info", r]);
    assert_eq!((code, stdout.as_str()), (2, ""));
    // --help is no failure
    let (code, stdout, _) = run(&["convert", "--help", "--json"]);
    assert_eq!(code, 0);
    assert!(stdout.contains("Usage"), "{stdout}");
}

#[test]
fn failed_scans_and_pairs_are_listed_in_the_json_summary() {
    let root = common::synth(Kind::SemanticKitti, 1, 4, Some(64), 9);
    let bad = root.path().join("sequences/00/velodyne/000001.bin");
    std::fs::write(&bad, [0u8; 10]).unwrap();
    let d = tempfile::tempdir().unwrap();
    let cache = d.path().join("cache");
    let (code, out, err) = run(&["convert", s(root.path()), "--out", s(&cache), "--json"]);
    assert_eq!(code, 1, "{out}{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(v["failed"], 1, "{v}");
    let failures = v["failures"].as_array().unwrap();
    assert_eq!(failures.len(), 1, "{v}");
    assert_eq!(failures[0]["item"], "scan 00/000001");
    assert!(
        failures[0]["error"]
            .as_str()
            .unwrap()
            .contains("000001.bin"),
        "{v}"
    );
    assert!(err.contains("error: scan 00/000001: "), "{err}");

    // merge lists the failures its shards recorded
    let shards = d.path().join("shards");
    for shard in ["0/2", "1/2"] {
        let (code, _, err) = run(&[
            "convert",
            s(root.path()),
            "--out",
            s(&shards),
            "--shard",
            shard,
            "--no-voxel",
        ]);
        assert!(code <= 1, "{err}");
    }
    // the merge exits as the unsharded run would: 1, a scan failed
    let (code, out, err) = run(&["merge", s(&shards), "--json"]);
    assert_eq!(code, 1, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(v["failed"], 1, "{v}");
    assert_eq!(v["failures"][0]["item"], "scan 00/000001", "{v}");

    // mix: a pair whose scan is missing and a pair whose scan cannot be read
    let pairs = d.path().join("pairs.txt");
    std::fs::write(
        &pairs,
        "00/000000 00/000002\n00/000000 00/000099\n00/000001 00/000002\n",
    )
    .unwrap();
    let mixed = d.path().join("mix");
    let (code, out, err) = run(&[
        "mix",
        s(root.path()),
        "--out",
        s(&mixed),
        "--pairs",
        s(&pairs),
        "--json",
    ]);
    assert_eq!(code, 1, "{out}{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(v["failed"], 2, "{v}");
    let items: Vec<&str> = v["failures"]
        .as_array()
        .unwrap()
        .iter()
        .map(|f| f["item"].as_str().unwrap())
        .collect();
    assert_eq!(items, ["pair 1 (00/000000 00/000099)", "pair 2"], "{v}");

    // stats lists its failed scans as convert does (before: a stderr warning, and no
    // `failures` or `warnings` in its JSON)
    let (code, out, err) = run(&[
        "stats",
        s(root.path()),
        "--out",
        s(&d.path().join("stats")),
        "--json",
    ]);
    assert_eq!(code, 1, "{out}{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(v["failures"][0]["item"], "scan 00/000001", "{v}");
    assert!(v["warnings"].is_array(), "{v}");
    assert!(err.contains("error: scan 00/000001: "), "{err}");

    // info's warnings are in its JSON (before: printed after the document, `warnings` empty)
    let (code, out, err) = run(&["info", s(root.path()), "--json"]);
    assert_eq!(code, 1, "{out}{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    let w = v["warnings"].to_string();
    assert!(w.contains("1 of 4 scans could not be read"), "{v}");
    assert!(
        err.contains("warning: 1 of 4 scans could not be read"),
        "{err}"
    );
}

/// A warning printed on stderr is in the JSON document as well.
#[test]
fn warnings_are_in_the_json_summary() {
    let root = common::synth(Kind::SemanticKitti, 1, 6, Some(64), 9);
    let d = tempfile::tempdir().unwrap();
    let (code, out, err) = run(&[
        "split",
        "uniform",
        s(root.path()),
        "--out",
        s(&d.path().join("split")),
        "--ratios",
        "1,50",
        "--json",
    ]);
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    let w = v["warnings"].to_string();
    assert!(w.contains("gives 0 labeled scans"), "{v}");
    assert!(err.contains("warning: ratio 1%"), "{err}");
}

/// Issue 25, point 3: a usage error under `--json` carries clap's whole message — what is wrong,
/// the option it is about, the usage line — not its first line; and `--json` before the
/// subcommand (`lasermix --json info ROOT`) is the subcommand's `--json`.
#[test]
fn usage_errors_carry_claps_whole_message_and_json_may_come_first() {
    let d = tempfile::tempdir().unwrap();
    let root = common::synth(Kind::SemanticKitti, 1, 1, Some(64), 3);
    let r = s(root.path());
    let v = json_error(&["convert", r, "--json"]);
    let msg = v["error"].as_str().unwrap();
    assert!(
        msg.contains("the following required arguments were not provided")
            && msg.contains("--out <OUT>")
            && msg.contains("Usage: lasermix convert"),
        "{msg}"
    );
    let v = json_error(&["--json", "convert", r]);
    assert!(v["error"].as_str().unwrap().contains("--out <OUT>"), "{v}");
    let v = json_error(&["info", r, "--jobs", "x", "--json"]);
    assert!(v["error"].as_str().unwrap().contains("--jobs"), "{v}");
    // --json (and --quiet) before the subcommand
    let (code, out, err) = run(&["--json", "info", r]);
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap_or_else(|e| panic!("{e}: {out}"));
    assert_eq!(v["scans"], 1, "{v}");
    let (code, out, err) = run(&[
        "--quiet",
        "split",
        "uniform",
        r,
        "--out",
        s(&d.path().join("sp")),
    ]);
    assert_eq!(code, 0, "{err}");
    assert!(out.is_empty(), "{out}");
}

/// Runs `lasermix ARGS` in bash once the reader of its output `streams` (`1`, or `2>&1` for both)
/// has gone: `true` ends at once and lasermix starts 0.3 s later, so every write meets a closed
/// pipe. Returns lasermix's own exit code (bash's PIPESTATUS).
fn with_reader_gone(args: &[&str], streams: &str) -> i32 {
    let bin = assert_cmd::cargo::cargo_bin("lasermix");
    let quoted: Vec<String> = args.iter().map(|a| format!("'{a}'")).collect();
    let script = format!(
        "(sleep 0.3; exec '{}' {} {streams}) | true; exit ${{PIPESTATUS[0]}}",
        bin.display(),
        quoted.join(" ")
    );
    std::process::Command::new("bash")
        .args(["-c", &script])
        .status()
        .expect("bash runs")
        .code()
        .unwrap_or(-1)
}

/// A reader that goes (`| head`) ends the command quietly, but not its exit code: a run whose
/// items failed still exits 1 and one that cannot run 2 (`set -o pipefail` sees them), and a
/// stderr that is gone is no panic (exit 101).
#[test]
fn a_reader_that_goes_keeps_the_exit_code() {
    let d = tempfile::tempdir().unwrap();
    let root = common::fixture("semantickitti-tiny");
    // a list naming 3000 missing scans: 3000 warnings on stderr, then exit 2 (nothing selected)
    let list = d.path().join("many.txt");
    let lines: Vec<String> = (0..3000).map(|i| format!("00/9{i:05}")).collect();
    std::fs::write(&list, lines.join("\n")).unwrap();
    let out = d.path().join("cache");
    let convert = ["convert", s(&root), "--out", s(&out), "--list", s(&list)];
    assert_eq!(common::run(&convert).0, 2);
    assert_eq!(with_reader_gone(&convert, "2>&1"), 2, "stderr gone");
    // a scan that fails (a point file cut short): exit 1, with stdout gone
    let bad = d.path().join("bad");
    let seq = bad.join("sequences/00/velodyne");
    std::fs::create_dir_all(&seq).unwrap();
    std::fs::copy(
        root.join("sequences/00/velodyne/000000.bin"),
        seq.join("000000.bin"),
    )
    .unwrap();
    std::fs::write(seq.join("000001.bin"), [0u8; 6]).unwrap();
    let info = ["info", s(&bad)];
    assert_eq!(common::run(&info).0, 1);
    assert_eq!(with_reader_gone(&info, "2>/dev/null"), 1, "stdout gone");
    // a command that cannot run, its JSON error unread: exit 2
    let missing = d.path().join("missing");
    let json = ["info", s(&missing), "--json"];
    assert_eq!(common::run(&json).0, 2);
    assert_eq!(with_reader_gone(&json, "2>/dev/null"), 2, "stdout gone");
    // and a healthy run whose reader goes: 0
    let fine = ["info", s(&root)];
    assert_eq!(with_reader_gone(&fine, "2>&1"), 0);
}

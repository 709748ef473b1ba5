//! One writer per folder, whatever the commands: every pair of the seven writing commands
//! (convert, mix, split, synth, stats, eval, merge) into one folder at once. The first is caught
//! while it holds the folder's lock (its name in `.lasermix.lock`) and has written part of its
//! outputs, and stopped there (SIGSTOP);
//! the second, given `--overwrite` where it takes one, must exit 2 naming the first's command and
//! pid; the first, let go (SIGCONT), must finish with exactly the outputs it writes alone.

mod common;
use common::s;
use lasermix::core::kind::Kind;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

const COMMANDS: [&str; 7] = ["convert", "mix", "split", "synth", "stats", "eval", "merge"];

/// The inputs every command reads: a synthetic SemanticKITTI, its prediction files, a pairs file.
struct Inputs {
    _dir: tempfile::TempDir,
    root: PathBuf,
    predictions: PathBuf,
    pairs: PathBuf,
}

fn inputs() -> Inputs {
    let dir = tempfile::tempdir().unwrap();
    let root = dir.path().join("data");
    let opts = lasermix::synth::SynthOptions {
        kind: Kind::SemanticKitti,
        sequences: 2,
        scans_per_sequence: 6,
        seed: 4,
        columns: Some(1024),
    };
    lasermix::synth::write::generate(&root, &opts, &|| {}).unwrap();
    let predictions = dir.path().join("predictions");
    common::predictions::predictions(&root, &predictions);
    let pairs = dir.path().join("pairs.txt");
    let lines: String = (0..6)
        .map(|f| format!("00/{f:06} 01/{:06}\n", 5 - f))
        .collect();
    std::fs::write(&pairs, lines).unwrap();
    Inputs {
        _dir: dir,
        root,
        predictions,
        pairs,
    }
}

/// The arguments of `command` writing into `out` (`--overwrite` where it takes one).
fn args(command: &str, i: &Inputs, out: &Path, overwrite: bool) -> Vec<String> {
    let (r, o) = (s(&i.root).to_string(), s(out).to_string());
    let mut v: Vec<String> = match command {
        "convert" => vec!["convert", &r, "--out", &o, "--jobs", "1", "--preview", "2"],
        "mix" => vec![
            "mix",
            &r,
            "--out",
            &o,
            "--pairs",
            s(&i.pairs),
            "--jobs",
            "1",
        ],
        "split" => vec!["split", "uniform", &r, "--out", &o, "--subset", "all"],
        "synth" => vec![
            "synth",
            "--out",
            &o,
            "--sequences",
            "1",
            "--scans-per-sequence",
            "3",
        ],
        "stats" => vec!["stats", &r, "--out", &o, "--jobs", "1"],
        "eval" => vec![
            "eval",
            &r,
            "--predictions",
            s(&i.predictions),
            "--subset",
            "all",
            "--out",
            &o,
        ],
        "merge" => vec!["merge", &o],
        _ => unreachable!(),
    }
    .into_iter()
    .map(String::from)
    .collect();
    if overwrite && command != "merge" {
        v.push("--overwrite".into());
    }
    if !matches!(command, "merge" | "split") {
        v.push("--quiet".into());
    }
    v
}

/// Readies `out` for the first command: merge joins two stats shards written there first.
fn setup(command: &str, i: &Inputs, out: &Path) {
    if command == "merge" {
        for shard in ["0/2", "1/2"] {
            let mut a = args("stats", i, out, false);
            a.extend(["--shard".into(), shard.into()]);
            let a: Vec<&str> = a.iter().map(String::as_str).collect();
            let (code, _, err) = common::run(&a);
            assert_eq!(code, 0, "stats --shard {shard}: {err}");
        }
    }
}

/// The folder's files and their bytes, without the lock files (which stay, emptied), the
/// folder's own path in them (a cache's manifest names it) written `OUT`.
fn outputs(out: &Path) -> std::collections::BTreeMap<String, Vec<u8>> {
    let mut t = common::tree_bytes(out);
    t.retain(|k, _| !lasermix::output::lock::is_lock_file(k.rsplit('/').next().unwrap()));
    let path = s(out).as_bytes();
    for v in t.values_mut() {
        let mut kept = Vec::with_capacity(v.len());
        let mut rest = &v[..];
        while let Some(at) = rest.windows(path.len()).position(|w| w == path) {
            kept.extend_from_slice(&rest[..at]);
            kept.extend_from_slice(b"OUT");
            rest = &rest[at + path.len()..];
        }
        kept.extend_from_slice(rest);
        *v = kept;
    }
    t
}

fn bin() -> PathBuf {
    PathBuf::from(env!("CARGO_BIN_EXE_lasermix"))
}

/// How many files and folders `dir` holds, lock files left out.
fn entries(dir: &Path) -> usize {
    let Ok(rd) = std::fs::read_dir(dir) else {
        return 0;
    };
    rd.flatten()
        .filter(|e| !lasermix::output::lock::is_lock_file(&e.file_name().to_string_lossy()))
        .map(|e| {
            1 + if e.path().is_dir() {
                entries(&e.path())
            } else {
                0
            }
        })
        .sum()
}

/// Starts `a` and stops it (SIGSTOP) in the middle of its work: once it holds `out`'s lock (its
/// name written there) and, with `written`, has written something there; None where it finished
/// before it was caught.
/// Waits until every thread of process `pid` is stopped (state `T` in /proc), or it has ended.
fn stopped(pid: u32) {
    let deadline = Instant::now() + Duration::from_secs(10);
    while Instant::now() < deadline {
        let Ok(tasks) = std::fs::read_dir(format!("/proc/{pid}/task")) else {
            return;
        };
        let all = tasks.flatten().all(|t| {
            std::fs::read_to_string(t.path().join("stat")).map_or(true, |s| {
                // the state follows the command name, which is in parentheses
                s.rsplit_once(") ").is_none_or(|(_, rest)| {
                    matches!(rest.as_bytes().first(), Some(b'T' | b't' | b'Z' | b'X'))
                })
            })
        });
        if all {
            return;
        }
        std::thread::sleep(Duration::from_millis(1));
    }
}

fn start_and_catch(a: &[String], out: &Path, written: bool) -> Option<std::process::Child> {
    let before = entries(out);
    let mut child = Command::new(bin())
        .args(a)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let lock = out.join(lasermix::output::lock::LOCK_FILE);
    let want = format!("pid {}@", child.id());
    let deadline = Instant::now() + Duration::from_secs(60);
    loop {
        let named = std::fs::read_to_string(&lock).is_ok_and(|t| t.contains(&want));
        if named && (!written || entries(out) > before) {
            // SAFETY: kill(2) on the pid of a child not yet waited for
            unsafe { libc::kill(child.id() as i32, libc::SIGSTOP) };
            // SIGSTOP is delivered asynchronously: every thread stopped first, so that the check
            // below cannot race a writer that empties its lock file as it ends
            stopped(child.id());
            // still named once stopped: it holds the lock (it empties the file before letting go)
            if std::fs::read_to_string(&lock).is_ok_and(|t| t.contains(&want)) {
                return Some(child);
            }
            unsafe { libc::kill(child.id() as i32, libc::SIGCONT) };
        }
        if child.try_wait().unwrap().is_some() || Instant::now() > deadline {
            let _ = child.wait();
            return None;
        }
    }
}

#[test]
fn every_pair_of_writing_commands_into_one_folder_excludes_the_second() {
    let i = inputs();
    let base = tempfile::tempdir().unwrap();
    // what each first command writes alone
    let mut alone = std::collections::BTreeMap::new();
    for first in COMMANDS {
        let out = base.path().join(format!("alone-{first}"));
        setup(first, &i, &out);
        let a = args(first, &i, &out, false);
        let a: Vec<&str> = a.iter().map(String::as_str).collect();
        let (code, _, err) = common::run(&a);
        assert_eq!(code, 0, "{first} alone: {err}");
        alone.insert(first, outputs(&out));
    }
    for first in COMMANDS {
        for second in COMMANDS {
            let mut caught = None;
            for attempt in 0..60 {
                let out = base.path().join(format!("{first}-{second}-{attempt}"));
                setup(first, &i, &out);
                // caught with part of its outputs written where the command writes them as it
                // goes (convert, mix, synth, stats); a command writing one file at its end (eval)
                // is caught holding the lock
                let written = attempt < 10;
                if let Some(child) = start_and_catch(&args(first, &i, &out, false), &out, written) {
                    caught = Some((child, out));
                    break;
                }
            }
            let (child, out) =
                caught.unwrap_or_else(|| panic!("{first} was never caught holding its lock"));
            let pid = child.id();
            let a = args(second, &i, &out, true);
            let a: Vec<&str> = a.iter().map(String::as_str).collect();
            let (code, _, err) = common::run(&a);
            // SAFETY: as above
            unsafe { libc::kill(pid as i32, libc::SIGCONT) };
            let done = child.wait_with_output().unwrap();
            assert_eq!(code, 2, "{second} during {first}: {err}");
            assert!(
                err.contains(&format!("another lasermix {first} is writing"))
                    && err.contains(&format!("pid {pid}@")),
                "{second} during {first} does not name it: {err}"
            );
            assert!(
                done.status.success(),
                "{first} with {second} refused beside it: {}",
                String::from_utf8_lossy(&done.stderr)
            );
            let got = outputs(&out);
            let want = &alone[first];
            let missing: Vec<_> = want.keys().filter(|k| !got.contains_key(*k)).collect();
            let extra: Vec<_> = got.keys().filter(|k| !want.contains_key(*k)).collect();
            assert!(
                missing.is_empty() && extra.is_empty(),
                "{first}'s files with {second} refused beside it: missing {missing:?}, extra {extra:?}"
            );
            for (k, v) in want {
                assert!(
                    &got[k] == v,
                    "{first}'s {k} differs with {second} refused beside it"
                );
            }
        }
    }
}

#[test]
fn an_interrupted_run_says_so_and_exits_as_the_signal_would() {
    let d = tempfile::tempdir().unwrap();
    for (sig, code) in [(libc::SIGINT, 130), (libc::SIGTERM, 143)] {
        let out = d.path().join(format!("synth-{sig}"));
        let child = Command::new(bin())
            .args([
                "synth",
                "--out",
                s(&out),
                "--sequences",
                "4",
                "--scans-per-sequence",
                "50",
            ])
            .args(["--quiet", "--jobs", "1"])
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        let deadline = Instant::now() + Duration::from_secs(60);
        while entries(&out) < 3 && Instant::now() < deadline {
            std::thread::sleep(Duration::from_millis(2));
        }
        // SAFETY: kill(2) on the pid of a child not yet waited for
        unsafe { libc::kill(child.id() as i32, sig) };
        let done = child.wait_with_output().unwrap();
        let err = String::from_utf8_lossy(&done.stderr);
        // before: killed by the signal, silently
        assert_eq!(done.status.code(), Some(code), "{err}");
        assert!(
            err.contains("interrupted") && err.contains("rerun"),
            "{err}"
        );
    }
}

#[test]
fn a_killed_converts_empty_temporary_scan_folder_is_removed_by_the_rerun() {
    let data = common::synth(Kind::SemanticKitti, 1, 2, Some(64), 3);
    let d = tempfile::tempdir().unwrap();
    let cache = d.path().join("cache");
    let convert = || common::run(&["convert", s(data.path()), "--out", s(&cache), "--quiet"]);
    let (code, _, err) = convert();
    assert_eq!(code, 0, "{err}");
    // what a run killed between making a scan's temporary folder and marking it leaves
    std::fs::remove_dir_all(cache.join("scans/00/000001")).unwrap();
    let stale = cache.join("scans/00/.000001.Ab3dE9.lasermix.tmp");
    std::fs::create_dir(&stale).unwrap();
    // and a folder of another program's that looks alike but is not empty: kept
    let other = cache.join("scans/00/.000001.Zz9.lasermix.tmp");
    std::fs::create_dir(&other).unwrap();
    std::fs::write(other.join("notes.txt"), b"mine").unwrap();
    let (code, _, err) = convert();
    assert_eq!(code, 0, "{err}");
    assert!(!stale.exists(), "the rerun left the stale temporary folder");
    assert!(other.join("notes.txt").exists());
    assert!(cache.join("scans/00/000001/meta.json").exists());
}

#[test]
fn a_scans_link_leading_elsewhere_creates_nothing_there() {
    let data = common::synth(Kind::SemanticKitti, 1, 1, Some(64), 3);
    let d = tempfile::tempdir().unwrap();
    let cache = d.path().join("cache");
    let elsewhere = d.path().join("elsewhere");
    std::fs::create_dir_all(&cache).unwrap();
    std::fs::create_dir_all(&elsewhere).unwrap();
    std::os::unix::fs::symlink(&elsewhere, cache.join("scans")).unwrap();
    let (code, _, err) = common::run(&["convert", s(data.path()), "--out", s(&cache), "--quiet"]);
    assert_ne!(code, 0, "{err}");
    // before: scans/00 was made inside `elsewhere` before the check refused it
    assert_eq!(
        std::fs::read_dir(&elsewhere).unwrap().count(),
        0,
        "convert created something outside its cache: {err}"
    );
}

/// `info` says where a writer stopped before it finished: a lock file that still names its
/// holder while no one holds it (a `mix` killed midway left outputs and no `mix.jsonl`, and
/// `info` read the folder as a whole dataset, exit 0). A writer that ended empties its lock file,
/// and one still running holds it: neither is reported.
#[test]
fn info_names_a_writer_that_stopped_before_it_finished() {
    let inp = inputs();
    let out = inp._dir.path().join("mixed");
    let (code, _, err) = common::run(&[
        "mix",
        s(&inp.root),
        "--pairs",
        s(&inp.pairs),
        "--out",
        s(&out),
        "--quiet",
    ]);
    assert_eq!(code, 0, "{err}");
    let stopped = |err: &str| err.contains("stopped before it finished writing here");
    let (code, _, err) = common::run(&["info", s(&out)]);
    assert_eq!(code, 0, "{err}");
    assert!(!stopped(&err), "a finished mix: {err}");
    // what a mix killed midway leaves: its name in the lock file, which no one holds
    let lock = out.join(lasermix::output::lock::LOCK_FILE);
    std::fs::write(
        &lock,
        "lasermix mix: pid 4242@elsewhere since 2026-12-24T10:00:00Z\n",
    )
    .unwrap();
    std::fs::remove_file(out.join("mix.jsonl")).unwrap();
    let (code, _, err) = common::run(&["info", s(&out)]);
    assert!(
        stopped(&err) && err.contains("lasermix mix, pid 4242@elsewhere"),
        "{err}"
    );
    // its scans are partial and have no record of their sensor: every reader refuses them
    // (exit 2), naming the writer once
    assert_eq!(code, 2, "{err}");
    assert_eq!(err.matches("pid 4242@elsewhere").count(), 1, "{err}");
    let elsewhere = inp._dir.path().join("elsewhere");
    for cmd in ["stats", "convert"] {
        let (code, _, err) = common::run(&[cmd, s(&out), "--out", s(&elsewhere)]);
        assert_eq!(code, 2, "{cmd}: {err}");
        assert!(
            stopped(&err) && err.contains("with --overwrite"),
            "{cmd}: {err}"
        );
        assert!(!elsewhere.exists(), "{cmd} wrote before refusing");
    }
    // a writer running now holds the lock: not reported as stopped, but refused while it writes
    let held = lasermix::output::lock::lock_as(&out, None, &lasermix::output::lock::MIX).unwrap();
    let (code, _, err) = common::run(&["info", s(&out)]);
    assert!(!stopped(&err), "a running mix: {err}");
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("is writing its scans here now"), "{err}");
    drop(held);
    // a writer that is not one of scans (another command's folder) is only reported
    std::fs::write(
        &lock,
        "lasermix stats: pid 4242@elsewhere since 2026-12-24T10:00:00Z\n",
    )
    .unwrap();
    let (code, _, err) = common::run(&["info", s(&out)]);
    assert_eq!(code, 0, "{err}");
    assert!(
        stopped(&err) && err.contains("lasermix stats, pid"),
        "{err}"
    );
}

/// The shards of a mix not yet merged have no mix.jsonl, the record of their sensor and
/// source: a mix of a recording was read with SemanticKITTI's range image. Every reader refuses
/// them, naming the merge; merged, they read with their own sensor.
#[test]
fn the_shards_of_a_mix_are_read_only_once_merged() {
    let d = tempfile::tempdir().unwrap();
    let rec = d.path().join("rec");
    let (code, _, err) = common::run(&[
        "synth",
        "--dataset",
        "mcap",
        "--sensor",
        "os1-64",
        "--out",
        s(&rec),
        "--sequences",
        "1",
        "--scans-per-sequence",
        "4",
        "--quiet",
    ]);
    assert_eq!(code, 0, "{err}");
    let pairs = d.path().join("pairs.txt");
    std::fs::write(
        &pairs,
        "/ouster/points/0 /ouster/points/1\n/ouster/points/2 /ouster/points/3\n",
    )
    .unwrap();
    let out = d.path().join("mixed");
    for i in 0..2 {
        let shard = format!("{i}/2");
        let args = [
            "mix",
            s(&rec),
            "--pairs",
            s(&pairs),
            "--out",
            s(&out),
            "--shard",
            &shard,
            "--quiet",
        ];
        let (code, _, err) = common::run(&args);
        assert_eq!(code, 0, "{err}");
    }
    let st = d.path().join("st");
    for args in [
        vec!["info", s(&out)],
        vec!["stats", s(&out), "--out", s(&st)],
    ] {
        let (code, _, err) = common::run(&args);
        assert_eq!(code, 2, "{args:?}: {err}");
        assert!(
            err.contains("not yet merged") && err.contains("lasermix merge"),
            "{args:?}: {err}"
        );
    }
    // a shard killed midway is named with its shard
    let shard_lock = out.join(lasermix::output::lock::shard_lock_file(1, 2));
    std::fs::write(
        &shard_lock,
        "lasermix mix: pid 4242@elsewhere since 2026-12-24T10:00:00Z\n",
    )
    .unwrap();
    let (code, _, err) = common::run(&["stats", s(&out), "--out", s(&st)]);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("pid 4242@elsewhere since 2026-12-24T10:00:00Z (shard 1/2) stopped before"),
        "{err}"
    );
    std::fs::write(&shard_lock, "").unwrap();
    assert_eq!(common::run(&["merge", s(&out)]).0, 0);
    let (code, stdout, err) = common::run(&["info", s(&out)]);
    assert_eq!(code, 0, "{err}");
    assert!(
        stdout.contains("rows by ring (the sensor mix.jsonl records: os1-64"),
        "{stdout}"
    );
}

/// A `mix --cache` output a mix stopped writing (its lock file names it; a kill can leave its
/// manifest.json before its mix.jsonl) is refused by the readers of caches too, `stats` and
/// `mix --cache`, naming the writer; they read it once a mix has finished it.
#[test]
fn a_stopped_mix_cache_output_is_refused_by_the_cache_readers() {
    let d = tempfile::tempdir().unwrap();
    let cache = d.path().join("cache");
    let root = common::fixture("semantickitti-tiny");
    let (code, _, err) = common::run(&[
        "convert",
        s(&root),
        "--out",
        s(&cache),
        "--no-voxel",
        "--quiet",
    ]);
    assert_eq!(code, 0, "{err}");
    let pairs = d.path().join("pairs.txt");
    std::fs::write(&pairs, "00/000000 00/000001\n").unwrap();
    let out = d.path().join("mixed");
    let mix = |input: &Path, to: &Path| {
        common::run(&[
            "mix",
            "--cache",
            s(input),
            "--pairs",
            s(&pairs),
            "--out",
            s(to),
            "--quiet",
        ])
    };
    assert_eq!(mix(&cache, &out).0, 0);
    let st = d.path().join("st");
    assert_eq!(
        common::run(&["stats", s(&out), "--out", s(&st), "--quiet"]).0,
        0
    );
    std::fs::write(
        out.join(lasermix::output::lock::LOCK_FILE),
        "lasermix mix: pid 4242@elsewhere since 2026-12-24T10:00:00Z\n",
    )
    .unwrap();
    std::fs::remove_file(out.join("mix.jsonl")).unwrap();
    let st2 = d.path().join("st2");
    let again = d.path().join("again");
    for (code, err) in [
        {
            let (c, _, e) = common::run(&["stats", s(&out), "--out", s(&st2)]);
            (c, e)
        },
        {
            let (c, _, e) = mix(&out, &again);
            (c, e)
        },
    ] {
        assert_eq!(code, 2, "{err}");
        assert!(
            err.contains("lasermix mix, pid 4242@elsewhere") && err.contains("stopped before"),
            "{err}"
        );
    }
    assert!(!st2.exists() && !again.exists());
}

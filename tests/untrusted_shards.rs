//! Shard records and manifests are untrusted input (issue 23): a property test mutates the files of
//! a sharded and merged output folder of each kind (cache, mix, stats, eval) — numbers, sizes, names,
//! links — and runs `merge` on it under `common::run_limited`. Whatever the mutation, the merge ends
//! by itself without a panic or a signal, touches nothing outside its folder, and either refuses
//! (exit 2) leaving every file as it was, or merges (exit 0, or 1 for failed scans) changing only
//! the merge's own outputs.

mod common;
use common::{run, run_limited, s};
use lasermix::core::kind::Kind;
use proptest::prelude::*;
use proptest::test_runner::{Config, TestCaseError, TestRunner};
use serde_json::{json, Value};
use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// One entry of a folder, read without following links.
#[derive(Clone, Debug, PartialEq)]
enum Entry {
    File(Vec<u8>),
    Link(PathBuf),
    Dir,
    Other,
}

/// Every entry under `dir`, by its path relative to `dir`; links are recorded, not followed.
fn listing(dir: &Path) -> BTreeMap<String, Entry> {
    fn walk(base: &Path, d: &Path, out: &mut BTreeMap<String, Entry>) {
        let Ok(rd) = std::fs::read_dir(d) else {
            return;
        };
        for e in rd {
            let p = e.unwrap().path();
            let rel = p.strip_prefix(base).unwrap().display().to_string();
            let t = std::fs::symlink_metadata(&p).unwrap().file_type();
            let entry = if t.is_symlink() {
                Entry::Link(std::fs::read_link(&p).unwrap())
            } else if t.is_dir() {
                walk(base, &p, out);
                Entry::Dir
            } else if t.is_file() {
                Entry::File(std::fs::read(&p).unwrap())
            } else {
                Entry::Other
            };
            out.insert(rel, entry);
        }
    }
    let mut out = BTreeMap::new();
    walk(dir, dir, &mut out);
    out
}

fn is_lock(rel: &str) -> bool {
    rel.starts_with(".lasermix.") && rel.ends_with(".lock")
}

/// A folder of each kind, each made by two shards and merged once; and the dataset they came from.
struct Templates {
    dir: tempfile::TempDir,
    _data: tempfile::TempDir,
}

impl Templates {
    fn new() -> Self {
        let data = common::synth(Kind::SemanticKitti, 2, 2, Some(64), 23);
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path();
        let pairs = d.join("pairs.txt");
        std::fs::write(&pairs, "00/000000 01/000000\n00/000001 01/000001\n").unwrap();
        let preds = d.join("preds");
        common::predictions::predictions(data.path(), &preds);
        let root = s(data.path());
        for shard in ["0/2", "1/2"] {
            let (cache, mix, stats, eval) = (
                d.join("cache"),
                d.join("mix"),
                d.join("stats"),
                d.join("eval"),
            );
            let runs: [Vec<&str>; 4] = [
                vec!["convert", root, "--out", s(&cache)],
                vec!["mix", root, "--out", s(&mix), "--pairs", s(&pairs)],
                vec!["stats", root, "--out", s(&stats)],
                vec![
                    "eval",
                    root,
                    "--predictions",
                    s(&preds),
                    "--subset",
                    "all",
                    "--out",
                    s(&eval),
                ],
            ];
            for mut args in runs {
                args.extend(["--shard", shard, "--quiet"]);
                let (code, _, err) = run(&args);
                assert_eq!(code, 0, "{args:?}: {err}");
            }
        }
        for kind in KINDS {
            let (code, _, err) = run(&["merge", s(&d.join(kind))]);
            assert_eq!(code, 0, "merge {kind}: {err}");
        }
        Templates { dir, _data: data }
    }
    fn folder(&self, kind: &str) -> PathBuf {
        self.dir.path().join(kind)
    }
}

const KINDS: [&str; 4] = ["cache", "mix", "stats", "eval"];

/// What a case does to one of the folder's top-level files (shard records, shard heatmaps, the
/// previous merge's outputs, the locks), chosen by index modulo their count.
#[derive(Clone, Debug)]
enum Mutation {
    /// a number anywhere in a JSON (or JSON-lines) file set to `value`
    Number {
        file: usize,
        at: usize,
        value: Value,
    },
    /// a string anywhere set to `value` (names, paths, ids, label maps)
    Text {
        file: usize,
        at: usize,
        value: Value,
    },
    /// an array element or an object's field removed
    Drop {
        file: usize,
        at: usize,
    },
    /// an array element listed twice
    Repeat {
        file: usize,
        at: usize,
    },
    /// an `.npy` header's shape replaced
    Shape {
        file: usize,
        dims: Vec<u64>,
    },
    Byte {
        file: usize,
        pos: usize,
        val: u8,
    },
    Cut {
        file: usize,
        keep: usize,
    },
    /// the file replaced by a link: to a copy of itself outside, to another of the folder's files,
    /// to a folder outside, to nothing, to itself
    Link {
        file: usize,
        to: u8,
        other: usize,
    },
    /// the shard part of the name replaced
    Rename {
        file: usize,
        name: u8,
    },
    Remove {
        file: usize,
    },
}

fn numbers() -> impl Strategy<Value = Value> {
    prop_oneof![
        Just(json!(0)),
        Just(json!(1)),
        Just(json!(-1)),
        Just(json!(2)),
        Just(json!(3)),
        Just(json!(65536)),
        Just(json!(100000)),
        Just(json!(4294967296u64)),
        Just(json!(9007199254740993u64)),
        Just(json!(u64::MAX)),
        Just(json!(u64::MAX - 1)),
        Just(json!(1e300)),
        Just(json!(0.5)),
        Just(json!("7")),
        Just(json!(null)),
        any::<u64>().prop_map(|v| json!(v)),
        any::<i32>().prop_map(|v| json!(v)),
    ]
}

fn texts() -> impl Strategy<Value = Value> {
    prop_oneof![
        Just(json!("")),
        Just(json!("..")),
        Just(json!("../outside/victim")),
        Just(json!("../../outside")),
        Just(json!("/etc/passwd")),
        Just(json!("00/000000")),
        Just(json!("01/000001")),
        Just(json!("000000")),
        Just(json!("manifest.json")),
        Just(json!("a/b")),
        Just(json!("nul\u{0}")),
        Just(json!("x".repeat(5000))),
        Just(json!(7)),
        Just(json!([])),
        "[ -~]{0,24}".prop_map(|v| json!(v)),
    ]
}

fn mutation() -> impl Strategy<Value = Mutation> {
    let f = || any::<usize>();
    prop_oneof![
        3 => (f(), f(), numbers()).prop_map(|(file, at, value)| Mutation::Number { file, at, value }),
        2 => (f(), f(), texts()).prop_map(|(file, at, value)| Mutation::Text { file, at, value }),
        1 => (f(), f()).prop_map(|(file, at)| Mutation::Drop { file, at }),
        1 => (f(), f()).prop_map(|(file, at)| Mutation::Repeat { file, at }),
        1 => (f(), proptest::collection::vec(
            prop_oneof![Just(0u64), Just(1), Just(20), Just(1 << 20), Just(1 << 32), Just(u64::MAX)],
            0..5,
        ))
            .prop_map(|(file, dims)| Mutation::Shape { file, dims }),
        1 => (f(), f(), any::<u8>()).prop_map(|(file, pos, val)| Mutation::Byte { file, pos, val }),
        1 => (f(), f()).prop_map(|(file, keep)| Mutation::Cut { file, keep }),
        2 => (f(), 0u8..5, f()).prop_map(|(file, to, other)| Mutation::Link { file, to, other }),
        1 => (f(), 0u8..6).prop_map(|(file, name)| Mutation::Rename { file, name }),
        1 => f().prop_map(|file| Mutation::Remove { file }),
    ]
}

/// A JSON file, or JSON lines, as documents.
fn documents(bytes: &[u8], lines: bool) -> Option<Vec<Value>> {
    if lines {
        let text = std::str::from_utf8(bytes).ok()?;
        text.lines().map(|l| serde_json::from_str(l).ok()).collect()
    } else {
        serde_json::from_slice(bytes).ok().map(|v| vec![v])
    }
}

fn write_documents(path: &Path, docs: &[Value], lines: bool) {
    let bytes = if lines {
        docs.iter()
            .map(|d| format!("{d}\n"))
            .collect::<String>()
            .into_bytes()
    } else {
        serde_json::to_vec_pretty(&docs[0]).unwrap()
    };
    std::fs::write(path, bytes).unwrap();
}

/// JSON pointers of every value below the top of `v` that `want` selects.
fn pointers(v: &Value, at: &str, want: &dyn Fn(&Value) -> bool, out: &mut Vec<String>) {
    let children: Vec<(String, &Value)> = match v {
        Value::Array(a) => a
            .iter()
            .enumerate()
            .map(|(i, c)| (i.to_string(), c))
            .collect(),
        Value::Object(o) => o
            .iter()
            .map(|(k, c)| (k.replace('~', "~0").replace('/', "~1"), c))
            .collect(),
        _ => return,
    };
    for (k, c) in children {
        let p = format!("{at}/{k}");
        if want(c) {
            out.push(p.clone());
        }
        pointers(c, &p, want, out);
    }
}

/// Applies `change` to the `at`-th value (modulo their count) that `want` selects across the
/// file's documents; false where the file is no JSON or has no such value.
fn edit_value(
    path: &Path,
    at: usize,
    want: &dyn Fn(&Value) -> bool,
    change: &dyn Fn(&mut Value, &str),
) -> bool {
    let lines = path.extension().is_some_and(|e| e == "jsonl");
    let Ok(bytes) = std::fs::read(path) else {
        return false;
    };
    let Some(mut docs) = documents(&bytes, lines) else {
        return false;
    };
    let mut all = Vec::new();
    for (i, d) in docs.iter().enumerate() {
        let mut ps = Vec::new();
        pointers(d, "", want, &mut ps);
        all.extend(ps.into_iter().map(|p| (i, p)));
    }
    if all.is_empty() {
        return false;
    }
    let (doc, ptr) = &all[at % all.len()];
    change(&mut docs[*doc], ptr);
    write_documents(path, &docs, lines);
    true
}

/// The parent's pointer and the last key of `ptr`.
fn split_pointer(ptr: &str) -> (&str, String) {
    let (parent, last) = ptr.rsplit_once('/').unwrap();
    (parent, last.replace("~1", "/").replace("~0", "~"))
}

fn set_shape(path: &Path, dims: &[u64]) {
    let Ok(mut bytes) = std::fs::read(path) else {
        return;
    };
    if bytes.len() < 10 || !bytes.starts_with(b"\x93NUMPY") {
        return;
    }
    let hlen = u16::from_le_bytes([bytes[8], bytes[9]]) as usize;
    let Some(header) = bytes
        .get(10..10 + hlen)
        .map(|h| String::from_utf8_lossy(h).into_owned())
    else {
        return;
    };
    let (Some(a), Some(b)) = (header.find("'shape': ("), header.find(')')) else {
        return;
    };
    let tuple = match dims {
        [d] => format!("{d},"),
        _ => dims
            .iter()
            .map(u64::to_string)
            .collect::<Vec<_>>()
            .join(", "),
    };
    let mut new = format!("{}'shape': ({tuple}{}", &header[..a], &header[b..]);
    // keep the header's length where the new one fits, so only the shape changes
    let body = new.trim_end().to_string();
    if body.len() < hlen {
        new = format!("{body:<width$}\n", width = hlen - 1);
    }
    let mut out = bytes[..8].to_vec();
    out.extend((new.len() as u16).to_le_bytes());
    out.extend(new.as_bytes());
    out.extend(bytes.drain(10 + hlen..));
    std::fs::write(path, out).unwrap();
}

/// A shard file's name with its shard part replaced.
fn renamed(name: &str, which: u8) -> String {
    let Some(start) = name.find(".shard-") else {
        return format!("{name}.shard-0-of-2");
    };
    let end = name[start + 1..]
        .find('.')
        .map_or(name.len(), |e| start + 1 + e);
    let part = [
        ".shard-0-of-3",
        ".shard-2-of-2",
        ".shard-00-of-2",
        ".shard-1-of-1",
        ".shard--1-of-2",
        ".shard-0-of-18446744073709551616",
    ][which as usize % 6];
    format!("{}{part}{}", &name[..start], &name[end..])
}

fn apply(folder: &Path, outside: &Path, m: &Mutation) {
    let mut files: Vec<String> = std::fs::read_dir(folder)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| folder.join(n).is_file())
        .collect();
    files.sort();
    if files.is_empty() {
        return;
    }
    let pick = |i: usize| folder.join(&files[i % files.len()]);
    let numbers = |v: &Value| v.is_number();
    let texts = |v: &Value| v.is_string();
    let any = |_: &Value| true;
    match m {
        Mutation::Number { file, at, value } | Mutation::Text { file, at, value } => {
            let want: &dyn Fn(&Value) -> bool = if matches!(m, Mutation::Number { .. }) {
                &numbers
            } else {
                &texts
            };
            edit_value(&pick(*file), *at, want, &|d, p| {
                *d.pointer_mut(p).unwrap() = value.clone();
            });
        }
        Mutation::Drop { file, at } => {
            edit_value(&pick(*file), *at, &any, &|d, p| {
                let (parent, key) = split_pointer(p);
                match d.pointer_mut(parent) {
                    Some(Value::Array(a)) => {
                        a.remove(key.parse::<usize>().unwrap());
                    }
                    Some(Value::Object(o)) => {
                        o.remove(&key);
                    }
                    _ => {}
                }
            });
        }
        Mutation::Repeat { file, at } => {
            edit_value(&pick(*file), *at, &any, &|d, p| {
                let (parent, key) = split_pointer(p);
                if let Some(Value::Array(a)) = d.pointer_mut(parent) {
                    let i = key.parse::<usize>().unwrap();
                    a.insert(i, a[i].clone());
                }
            });
        }
        Mutation::Shape { file, dims } => set_shape(&pick(*file), dims),
        Mutation::Byte { file, pos, val } => {
            let p = pick(*file);
            let mut b = std::fs::read(&p).unwrap();
            if !b.is_empty() {
                let n = b.len();
                b[pos % n] = *val;
                std::fs::write(&p, b).unwrap();
            }
        }
        Mutation::Cut { file, keep } => {
            let p = pick(*file);
            let mut b = std::fs::read(&p).unwrap();
            b.truncate(keep % (b.len() + 1));
            std::fs::write(&p, b).unwrap();
        }
        Mutation::Link { file, to, other } => {
            let p = pick(*file);
            let name = p.file_name().unwrap().to_owned();
            let target = match to {
                // a copy of the file itself, outside: valid content through a link
                0 => {
                    let copy = outside.join(&name);
                    std::fs::copy(&p, &copy).unwrap();
                    copy
                }
                1 => pick(*other),
                2 => outside.to_path_buf(),
                3 => outside.join("nothing-here"),
                _ => p.clone(),
            };
            std::fs::remove_file(&p).unwrap();
            std::os::unix::fs::symlink(target, &p).unwrap();
        }
        Mutation::Rename { file, name } => {
            let p = pick(*file);
            let to = folder.join(renamed(&p.file_name().unwrap().to_string_lossy(), *name));
            // a name the file system refuses (too long) is no case
            let _ = std::fs::rename(&p, to);
        }
        Mutation::Remove { file } => std::fs::remove_file(pick(*file)).unwrap(),
    }
}

/// The paths a merge of `kind` may write: the previous merge's top-level outputs (and, for stats,
/// the per-class pictures).
fn merge_outputs(template: &Path) -> BTreeSet<String> {
    std::fs::read_dir(template)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| !n.contains(".shard-") && !is_lock(n) && template.join(n).is_file())
        .collect()
}

fn may_write(outputs: &BTreeSet<String>, rel: &str) -> bool {
    outputs.contains(rel) || rel.starts_with("heatmaps/") || rel == "heatmaps"
}

fn one_case(t: &Templates, kind: &str, muts: &[Mutation]) -> Result<(), TestCaseError> {
    let case = tempfile::tempdir().unwrap();
    let folder = case.path().join(kind);
    let outside = case.path().join("outside");
    common::copy_tree(&t.folder(kind), &folder);
    std::fs::create_dir_all(&outside).unwrap();
    std::fs::write(outside.join("victim"), b"not lasermix's").unwrap();
    for m in muts {
        apply(&folder, &outside, m);
    }
    let outputs = merge_outputs(&t.folder(kind));
    let (before, before_outside) = (listing(&folder), listing(&outside));
    // run_limited: ends by itself within its time and memory, no panic
    let l = run_limited(&["merge", s(&folder)]);
    prop_assert!(
        matches!(l.code, Some(0..=2)),
        "exit {:?} (a signal?): {}",
        l.code,
        l.stderr
    );
    prop_assert_eq!(
        &listing(&outside),
        &before_outside,
        "written outside: {}",
        l.stderr
    );
    let after = listing(&folder);
    let paths: BTreeSet<&String> = before.keys().chain(after.keys()).collect();
    for p in paths {
        if is_lock(p) || l.code != Some(2) && may_write(&outputs, p) {
            continue;
        }
        prop_assert!(
            before.get(p) == after.get(p),
            "exit {:?} changed {p} ({}): {}",
            l.code,
            if after.contains_key(p) {
                "written"
            } else {
                "removed"
            },
            l.stderr
        );
    }
    if l.code == Some(2) {
        prop_assert!(!l.stderr.trim().is_empty(), "a refusal says why");
    }
    Ok(())
}

#[test]
fn mutated_shard_records_and_manifests_never_panic_touch_outside_or_lose_outputs() {
    let t = Templates::new();
    let mut runner = TestRunner::new(Config {
        cases: common::proptest_cases(96),
        failure_persistence: None,
        ..Config::default()
    });
    let strategy = (
        proptest::sample::select(KINDS.to_vec()),
        proptest::collection::vec(mutation(), 1..4),
    );
    let result = runner.run(&strategy, |(kind, muts)| one_case(&t, kind, &muts));
    if let Err(e) = result {
        panic!("{e}");
    }
}

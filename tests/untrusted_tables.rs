//! Untrusted datasets (issue 15, the nuScenes tables, label maps and special files): no token,
//! path, size or count inside a dataset's files may choose what lasermix reads, allocates or waits
//! for. Each test crafts its files in a tempdir from a copy of a tiny fixture and runs the binary
//! under `common::run_limited` (512 MiB of address space, 5 s).

mod common;
use common::{copy_tree, fails_limited, fixture, run_limited, s};
use lasermix::input::dataset::{Dataset, LoadOptions, OpenOptions};
use proptest::prelude::*;
use serde_json::{json, Value};
use std::path::{Path, PathBuf};

/// A tempdir holding `root/` (a copy of `fixture`), `outside/` (files no command may touch) and
/// the place for `out/`.
struct Crafted {
    dir: tempfile::TempDir,
}

impl Crafted {
    fn new(fixture_name: &str) -> Self {
        let dir = tempfile::tempdir().unwrap();
        copy_tree(&fixture(fixture_name), &dir.path().join("root"));
        std::fs::create_dir_all(dir.path().join("outside")).unwrap();
        Crafted { dir }
    }
    fn root(&self) -> PathBuf {
        self.dir.path().join("root")
    }
    fn path(&self, rel: &str) -> PathBuf {
        self.dir.path().join(rel)
    }
    fn table(&self, name: &str) -> PathBuf {
        self.root().join(format!("v1.0-trainval/{name}.json"))
    }
    fn read_table(&self, name: &str) -> Vec<Value> {
        serde_json::from_slice(&std::fs::read(self.table(name)).unwrap()).unwrap()
    }
    fn write_table(&self, name: &str, v: &[Value]) {
        std::fs::write(self.table(name), serde_json::to_vec_pretty(v).unwrap()).unwrap();
    }
    /// Every path under the tempdir outside `root/` and `out*/`, for "nothing written outside".
    fn outside_listing(&self) -> Vec<String> {
        fn walk(base: &Path, d: &Path, out: &mut Vec<String>) {
            for e in std::fs::read_dir(d).unwrap() {
                let p = e.unwrap().path();
                let rel = p.strip_prefix(base).unwrap().display().to_string();
                if rel == "root" || rel.starts_with("out") && rel != "outside" {
                    continue;
                }
                out.push(rel);
                if p.is_dir() && !p.is_symlink() {
                    walk(base, &p, out);
                }
            }
        }
        let mut v = Vec::new();
        walk(self.dir.path(), self.dir.path(), &mut v);
        v.sort();
        v
    }
    /// `info`, `convert --out` and `split uniform --out` all fail with `code` saying `needle`, and
    /// write nothing outside their roots.
    fn all_commands_fail(&self, code: i32, needle: &str) {
        let before = self.outside_listing();
        let root = self.root();
        let (out_c, out_s) = (self.path("out-convert"), self.path("out-split"));
        fails_limited(&["info", s(&root)], code, needle);
        fails_limited(&["convert", s(&root), "--out", s(&out_c)], code, needle);
        fails_limited(
            &["split", "uniform", s(&root), "--out", s(&out_s)],
            code,
            needle,
        );
        assert_eq!(
            self.outside_listing(),
            before,
            "something was written outside"
        );
    }
}

const VICTIM: &str = "../../../../VICTIM";

// ---- case 1: tokens are 32 lowercase hex digits --------------------------------------------

#[test]
fn a_token_that_is_not_32_hex_digits_is_refused_naming_the_table_and_value() {
    // (table, record index, field)
    let cases = [
        ("sample_data", 0, "token"),
        ("sample_data", 0, "sample_token"),
        ("sample", 0, "token"),
        ("sample", 0, "next"),
        ("sample", 0, "scene_token"),
        ("scene", 0, "first_sample_token"),
        ("scene", 0, "token"),
        ("lidarseg", 0, "sample_data_token"),
    ];
    for (table, i, field) in cases {
        let c = Crafted::new("nuscenes-tiny");
        let mut recs = c.read_table(table);
        recs[i][field] = json!(VICTIM);
        c.write_table(table, &recs);
        let needle = format!("{table}.json: {field} \"{VICTIM}\" is not a token");
        c.all_commands_fail(2, &needle);
        assert!(!c.path("VICTIM").exists() && !c.path("out-convert/VICTIM").exists());
    }
    // upper-case hex and 31 digits are not tokens either
    for bad in [
        "C169EB12922B15E5E45FBA2FBCFC1CBF",
        "c169eb12922b15e5e45fba2fbcfc1cb",
    ] {
        let c = Crafted::new("nuscenes-tiny");
        let mut recs = c.read_table("sample_data");
        recs[0]["token"] = json!(bad);
        c.write_table("sample_data", &recs);
        fails_limited(&["info", s(&c.root())], 2, &format!("token \"{bad}\""));
    }
}

// ---- case 5 (and issue 25, point 9): filenames stay inside the dataroot --------------------------------------------

/// The first LIDAR_TOP key frame's record index in sample_data.json, and its lidarseg record's.
fn first_lidar(c: &Crafted) -> (usize, usize) {
    let sd = c.read_table("sample_data");
    let i = sd
        .iter()
        .position(|r| {
            r["filename"]
                .as_str()
                .unwrap()
                .starts_with("samples/LIDAR_TOP/")
        })
        .unwrap();
    let seg = c.read_table("lidarseg");
    let j = seg
        .iter()
        .position(|r| r["sample_data_token"] == sd[i]["token"])
        .unwrap();
    (i, j)
}

#[test]
fn filenames_leading_outside_the_dataroot_are_refused() {
    let c0 = Crafted::new("nuscenes-tiny");
    let (i, j) = first_lidar(&c0);
    let pcd = c0.read_table("sample_data")[i]["filename"]
        .as_str()
        .unwrap()
        .to_string();
    let seg = c0.read_table("lidarseg")[j]["filename"]
        .as_str()
        .unwrap()
        .to_string();
    drop(c0);
    // (table, record, filename; given the tempdir) — each a readable victim outside the root
    type Make = fn(&Crafted, &str, &str) -> String;
    let cases: Vec<(&str, Make)> = vec![
        ("sample_data", |c, pcd, _| {
            std::fs::copy(c.root().join(pcd), c.path("outside/victim.pcd.bin")).unwrap();
            "samples/LIDAR_TOP/../../../outside/victim.pcd.bin".into()
        }),
        ("lidarseg", |c, _, seg| {
            std::fs::copy(c.root().join(seg), c.path("outside/victim.bin")).unwrap();
            "lidarseg/../../outside/victim.bin".into()
        }),
        ("lidarseg", |c, _, seg| {
            std::fs::copy(c.root().join(seg), c.path("outside/victim.bin")).unwrap();
            c.path("outside/victim.bin").display().to_string()
        }),
        ("lidarseg", |_, _, seg| seg.replacen('/', "//", 1)),
        ("lidarseg", |_, _, seg| format!("./{seg}")),
        ("sample_data", |_, pcd, _| {
            pcd.replacen("LIDAR_TOP/", "LIDAR_TOP/./", 1)
        }),
        // out of samples/LIDAR_TOP/ by its text: once listed as "no LIDAR_TOP key frame" (exit 0)
        ("sample_data", |c, pcd, _| {
            std::fs::copy(c.root().join(pcd), c.path("outside.pcd.bin")).unwrap();
            "../outside.pcd.bin".into()
        }),
        ("sample_data", |c, pcd, _| {
            std::fs::copy(c.root().join(pcd), c.path("outside/victim.pcd.bin")).unwrap();
            c.path("outside/victim.pcd.bin").display().to_string()
        }),
        // a symbolic link as the last component
        ("lidarseg", |c, _, seg| {
            std::fs::rename(c.root().join(seg), c.path("outside/victim.bin")).unwrap();
            std::os::unix::fs::symlink(c.path("outside/victim.bin"), c.root().join(seg)).unwrap();
            seg.into()
        }),
        // a symbolic link as a parent folder
        ("sample_data", |c, pcd, _| {
            let dir = c.root().join("samples/LIDAR_TOP");
            std::fs::rename(&dir, c.path("outside/LIDAR_TOP")).unwrap();
            std::os::unix::fs::symlink(c.path("outside/LIDAR_TOP"), &dir).unwrap();
            pcd.into()
        }),
    ];
    for (table, make) in cases {
        let c = Crafted::new("nuscenes-tiny");
        let value = make(&c, &pcd, &seg);
        let k = if table == "sample_data" { i } else { j };
        let mut recs = c.read_table(table);
        recs[k]["filename"] = json!(value);
        c.write_table(table, &recs);
        // the table, the record's token and the value
        let token = recs[k]["token"].as_str().unwrap().to_string();
        let needle = format!("{table}.json: record {token}: filename \"{value}\"");
        c.all_commands_fail(2, &needle);
    }
    // a dataroot assembled from symbolic links the user trusts opens with --follow-symlinks
    let c = Crafted::new("nuscenes-tiny");
    let dir = c.root().join("samples/LIDAR_TOP");
    std::fs::rename(&dir, c.path("outside/LIDAR_TOP")).unwrap();
    std::os::unix::fs::symlink(c.path("outside/LIDAR_TOP"), &dir).unwrap();
    let r = fails_limited(&["info", s(&c.root())], 2, "pass --follow-symlinks");
    assert!(r.stderr.contains("leads outside the dataroot"), "{r:?}");
    let r = run_limited(&["info", s(&c.root()), "--follow-symlinks", "--json"]);
    assert_eq!(r.code, Some(0), "{r:?}");
}

// ---- case 9: label-map bombs ---------------------------------------------------------------

#[test]
fn label_map_ids_above_16_bits_are_refused() {
    let base = lasermix::input::labels::LabelMap::semantickitti().to_yaml();
    let cases = [
        (
            base.replacen("learning_map:\n", "learning_map:\n  4294967295: 0\n", 1),
            "raw label id 4294967295 is above 65535",
        ),
        (
            base.replacen(
                "learning_map_inv:\n",
                "learning_map_inv:\n  100000000: 0\n",
                1,
            ),
            "class 100000000 is above 255",
        ),
        (
            base.replacen(
                "learning_map_inv:\n",
                "learning_map_inv:\n  3: 4000000000\n",
                1,
            ),
            "raw label id 4000000000 is above 65535",
        ),
        (
            base.replacen("labels:\n", "labels:\n  70000: \"big\"\n", 1),
            "raw label id 70000 is above 65535",
        ),
        (
            base.replacen(
                "color_map: # bgr\n",
                "color_map: # bgr\n  99999999: [1, 2, 3]\n",
                1,
            ),
            "raw label id 99999999 is above 65535",
        ),
        (
            base.replacen("learning_map:\n", "learning_map:\n  7: 300\n", 1),
            "class 300 is above 255",
        ),
    ];
    for (yaml, needle) in cases {
        let c = Crafted::new("semantickitti-tiny");
        std::fs::write(c.root().join("lasermix-labels.yaml"), yaml).unwrap();
        c.all_commands_fail(2, needle);
        let l = fails_limited(&["info", s(&c.root())], 2, needle);
        assert!(l.stderr.contains("lasermix-labels.yaml"), "{}", l.stderr);
    }
    // the largest 16-bit id is fine
    let c = Crafted::new("semantickitti-tiny");
    let yaml = base.replacen("learning_map:\n", "learning_map:\n  65535: 0\n", 1);
    std::fs::write(c.root().join("lasermix-labels.yaml"), yaml).unwrap();
    let l = run_limited(&["info", s(&c.root())]);
    assert_eq!(l.code, Some(0), "{l:?}");
}

// ---- case 10: scene chains -----------------------------------------------------------------

fn token(n: usize) -> String {
    format!("{n:032x}")
}

#[test]
fn many_scenes_sharing_one_long_chain_fail_at_once_naming_the_scene() {
    let c = Crafted::new("nuscenes-tiny");
    let scene_token = token(1 << 40);
    let n = 20_000;
    let samples: Vec<Value> = (0..n)
        .map(|i| {
            json!({"token": token(i + 1), "timestamp": i, "prev": if i == 0 { String::new() } else { token(i) },
                   "next": if i + 1 == n { String::new() } else { token(i + 2) }, "scene_token": scene_token})
        })
        .collect();
    let scenes: Vec<Value> = (0..2000)
        .map(|k| {
            json!({"token": if k == 0 { scene_token.clone() } else { token((1 << 41) + k) },
                   "log_token": token(7), "nbr_samples": n, "first_sample_token": token(1),
                   "last_sample_token": token(n), "name": format!("scene-{k:04}"), "description": ""})
        })
        .collect();
    c.write_table("sample", &samples);
    c.write_table("scene", &scenes);
    c.all_commands_fail(2, "sample.json: scene scene-0001");
    fails_limited(&["info", s(&c.root())], 2, "already in scene scene-0000");
}

#[test]
fn a_chain_crossing_into_another_scene_looping_or_dangling_is_an_error_naming_the_scene() {
    for (what, needle) in [
        ("cross", "whose scene_token is"),
        ("loop", "the sample chain loops"),
        // a dangling `next` used to end the scene there, with a warning and exit 0
        ("missing", "which is not in sample.json"),
    ] {
        let c = Crafted::new("nuscenes-tiny");
        let scenes = c.read_table("scene");
        let mut samples = c.read_table("sample");
        let (first, last) = (
            &scenes[0]["first_sample_token"],
            &scenes[0]["last_sample_token"],
        );
        let target = match what {
            "cross" => scenes[1]["first_sample_token"].clone(),
            "loop" => first.clone(),
            _ => json!(token(1 << 50)),
        };
        let k = samples.iter().position(|r| &r["token"] == last).unwrap();
        samples[k]["next"] = target;
        c.write_table("sample", &samples);
        let name = scenes[0]["name"].as_str().unwrap();
        c.all_commands_fail(2, needle);
        fails_limited(&["info", s(&c.root())], 2, &format!("scene {name}"));
    }
}

/// A record repeated with one field the same (a second lidarseg record for a scan, a second
/// sample_data under one token, a scene name twice) used to let the later one silently win: the
/// trial's second lidarseg record gave a scan another file's labels (5,428 "cars" instead of
/// 1,835). Each is refused, naming the table, the field and the value.
#[test]
fn a_record_twice_under_one_token_or_name_is_refused() {
    for (table, field) in [
        ("lidarseg", "sample_data_token"),
        ("sample_data", "token"),
        ("sample", "token"),
        ("scene", "token"),
        ("scene", "name"),
    ] {
        let c = Crafted::new("nuscenes-tiny");
        let mut recs = c.read_table(table);
        let k = recs.len() - 1;
        recs[k][field] = recs[0][field].clone();
        let value = recs[0][field].as_str().unwrap().to_string();
        c.write_table(table, &recs);
        let needle = format!("{table}.json: two records have the {field} \"{value}\"");
        c.all_commands_fail(2, &needle);
    }
}

// ---- case 12: special and oversized files --------------------------------------------------

fn mkfifo(p: &Path) {
    let st = std::process::Command::new("mkfifo")
        .arg(p)
        .status()
        .unwrap();
    assert!(st.success());
}

fn sparse(p: &Path, len: u64) {
    std::fs::OpenOptions::new()
        .write(true)
        .create(true)
        .truncate(false)
        .open(p)
        .unwrap()
        .set_len(len)
        .unwrap();
}

#[test]
fn a_fifo_as_a_point_file_fails_its_scan_without_waiting() {
    let c = Crafted::new("semantickitti-tiny");
    let fifo = c.root().join("sequences/00/velodyne/000009.bin");
    mkfifo(&fifo);
    let root = c.root();
    let out = c.path("out");
    for args in [
        vec!["info", s(&root)],
        vec!["convert", s(&root), "--out", s(&out)],
    ] {
        let l = fails_limited(&args, 1, "000009.bin: not a regular file");
        assert!(
            l.stderr.contains("FIFO") || l.stdout.contains("FIFO"),
            "{l:?}"
        );
    }
}

#[test]
fn a_fifo_as_a_label_file_fails_its_scan_instead_of_leaving_it_unlabeled() {
    let c = Crafted::new("semantickitti-tiny");
    let label = c.root().join("sequences/00/labels/000001.label");
    std::fs::remove_file(&label).unwrap();
    mkfifo(&label);
    let out = c.path("out");
    fails_limited(
        &["convert", s(&c.root()), "--out", s(&out)],
        1,
        "000001.label: not a regular file",
    );
    let m: Value =
        serde_json::from_slice(&std::fs::read(out.join("manifest.json")).unwrap()).unwrap();
    let ids: Vec<&str> = m["scans"]
        .as_array()
        .unwrap()
        .iter()
        .map(|e| e["id"].as_str().unwrap())
        .collect();
    assert!(
        !ids.contains(&"00/000001"),
        "not recorded as an unlabeled scan: {ids:?}"
    );
}

#[test]
fn a_nuscenes_version_that_is_not_there_is_an_error() {
    let c = Crafted::new("nuscenes-tiny");
    for v in ["v1.0-mini", "../x"] {
        let l = fails_limited(
            &["info", s(&c.root()), "--version", v],
            2,
            "nuScenes version",
        );
        assert!(l.stderr.contains("found: v1.0-trainval"), "{l:?}");
    }
}

#[test]
fn a_table_that_is_a_device_or_a_fifo_is_refused() {
    for special in ["zero", "fifo"] {
        let c = Crafted::new("nuscenes-tiny");
        let scene = c.table("scene");
        std::fs::remove_file(&scene).unwrap();
        if special == "zero" {
            std::os::unix::fs::symlink("/dev/zero", &scene).unwrap();
        } else {
            mkfifo(&scene);
        }
        c.all_commands_fail(2, "scene.json: not a regular file");
    }
}

#[test]
fn a_label_configuration_that_is_a_device_or_a_fifo_is_refused() {
    for special in ["zero", "fifo"] {
        let c = Crafted::new("semantickitti-tiny");
        let own = c.root().join("lasermix-labels.yaml");
        if special == "zero" {
            std::os::unix::fs::symlink("/dev/zero", &own).unwrap();
        } else {
            mkfifo(&own);
        }
        c.all_commands_fail(2, "lasermix-labels.yaml: not a regular file");
    }
}

#[test]
fn oversized_sparse_files_are_refused_from_their_size_before_reading() {
    // a 1.5 GB .label: its length is compared with the scan's from the metadata
    let c = Crafted::new("semantickitti-tiny");
    let label = c.root().join("sequences/00/labels/000000.label");
    sparse(&label, 1_500_000_000);
    let l = fails_limited(
        &["info", s(&c.root())],
        1,
        "000000.label: holds 375000000 labels but its scan has",
    );
    assert!(l.seconds < 2.0, "{l:?}");
    // a 600 MiB point file is above the point-file limit
    let bin = c.root().join("sequences/00/velodyne/000001.bin");
    sparse(&bin, 600 << 20);
    fails_limited(
        &["info", s(&c.root())],
        1,
        "000001.bin: 629145600 bytes, above the 536870912-byte limit for a point file",
    );
    // a 1.5 GB _lidarseg.bin
    let c = Crafted::new("nuscenes-tiny");
    let (_, j) = first_lidar(&c);
    let seg = c.read_table("lidarseg")[j]["filename"]
        .as_str()
        .unwrap()
        .to_string();
    sparse(&c.root().join(&seg), 1_500_000_000);
    fails_limited(
        &["info", s(&c.root())],
        1,
        "_lidarseg.bin: holds 1500000000 labels but its scan has",
    );
    // a 5 GiB JSON table
    sparse(&c.table("sample"), 5 << 30);
    c.all_commands_fail(
        2,
        "sample.json: 5368709120 bytes, above the 4294967296-byte limit for a JSON table",
    );
    // a 2 MiB label configuration
    let c = Crafted::new("semantickitti-tiny");
    let mut yaml = lasermix::input::labels::LabelMap::semantickitti().to_yaml();
    yaml.push_str(&format!("# {}\n", "x".repeat(2 << 20)));
    std::fs::write(c.root().join("lasermix-labels.yaml"), &yaml).unwrap();
    c.all_commands_fail(
        2,
        &format!(
            "lasermix-labels.yaml: {} bytes, above the 1048576-byte limit for a label configuration",
            yaml.len()
        ),
    );
}

// ---- kept as they were ---------------------------------------------------------------------

#[test]
fn json_nested_100k_deep_is_a_clean_error() {
    let c = Crafted::new("nuscenes-tiny");
    let deep = format!(
        "[{{\"x\": {}{}}}]",
        "[".repeat(100_000),
        "]".repeat(100_000)
    );
    std::fs::write(c.table("sample"), deep).unwrap();
    c.all_commands_fail(2, "sample.json: ");
}

#[test]
fn symlink_loops_under_sequences_end() {
    let c = Crafted::new("semantickitti-tiny");
    let seqs = c.root().join("sequences");
    std::os::unix::fs::symlink(&seqs, seqs.join("loop")).unwrap();
    std::os::unix::fs::symlink(seqs.join("00/velodyne"), seqs.join("00/velodyne/again")).unwrap();
    std::os::unix::fs::symlink("self", seqs.join("self")).unwrap();
    let l = run_limited(&["info", s(&c.root())]);
    assert!(l.code == Some(0) || l.code == Some(1), "{l:?}");
}

// ---- a bounded fuzz of the nuScenes table loader -------------------------------------------

/// One mutation of a table.
#[derive(Clone, Debug)]
enum Mutation {
    /// set byte `pos` (modulo the length) to `val`
    Byte { pos: usize, val: u8 },
    /// cut the table to `keep` (modulo the length) bytes
    Cut { keep: usize },
    /// set field `field` of record `rec` (modulo the count) to `value`
    Field {
        rec: usize,
        field: &'static str,
        value: Value,
    },
    /// point a link (`next` or `first_sample_token`) at another record's token
    Link { rec: usize, to: usize },
}

const TABLES: [&str; 4] = ["scene", "sample", "sample_data", "lidarseg"];
const FIELDS: [&str; 8] = [
    "token",
    "sample_token",
    "sample_data_token",
    "scene_token",
    "first_sample_token",
    "next",
    "filename",
    "is_key_frame",
];

fn values() -> impl Strategy<Value = Value> {
    prop_oneof![
        Just(json!(VICTIM)),
        Just(json!("/etc/passwd")),
        Just(json!("")),
        Just(json!("samples/LIDAR_TOP/../../../VICTIM.pcd.bin")),
        Just(json!("samples/LIDAR_TOP//x.pcd.bin")),
        Just(json!("lidarseg/v1.0-trainval")),
        Just(json!(token(0))),
        Just(json!(true)),
        Just(json!(u64::MAX)),
        Just(json!(null)),
        "[0-9a-f]{32}".prop_map(|s| json!(s)),
        "[ -~]{0,40}".prop_map(|s| json!(s)),
    ]
}

fn mutation() -> impl Strategy<Value = Mutation> {
    prop_oneof![
        (any::<usize>(), any::<u8>()).prop_map(|(pos, val)| Mutation::Byte { pos, val }),
        any::<usize>().prop_map(|keep| Mutation::Cut { keep }),
        (
            any::<usize>(),
            proptest::sample::select(FIELDS.to_vec()),
            values()
        )
            .prop_map(|(rec, field, value)| Mutation::Field { rec, field, value }),
        (any::<usize>(), any::<usize>()).prop_map(|(rec, to)| Mutation::Link { rec, to }),
    ]
}

fn apply(c: &Crafted, table: &str, m: &Mutation) {
    let path = c.table(table);
    let mut bytes = std::fs::read(&path).unwrap();
    match m {
        Mutation::Byte { .. } | Mutation::Cut { .. } if bytes.is_empty() => {}
        Mutation::Byte { pos, val } => {
            let n = bytes.len();
            bytes[pos % n] = *val;
            std::fs::write(&path, bytes).unwrap();
        }
        Mutation::Cut { keep } => {
            bytes.truncate(keep % bytes.len());
            std::fs::write(&path, bytes).unwrap();
        }
        Mutation::Field { .. } | Mutation::Link { .. } if !parses(&bytes) => {}
        Mutation::Field { rec, field, value } => {
            let mut recs = c.read_table(table);
            let n = recs.len();
            if n == 0 {
                return;
            }
            recs[rec % n][*field] = value.clone();
            c.write_table(table, &recs);
        }
        Mutation::Link { rec, to } => {
            let mut recs = c.read_table(table);
            let n = recs.len();
            if n == 0 {
                return;
            }
            let target = recs[to % n]["token"].clone();
            let field = if table == "scene" {
                "first_sample_token"
            } else {
                "next"
            };
            recs[rec % n][field] = target;
            c.write_table(table, &recs);
        }
    }
}

fn is_token(s: &str) -> bool {
    s.len() == 32 && s.bytes().all(|b| matches!(b, b'0'..=b'9' | b'a'..=b'f'))
}

fn parses(bytes: &[u8]) -> bool {
    serde_json::from_slice::<Vec<Value>>(bytes)
        .is_ok_and(|v| !v.is_empty() && v.iter().all(Value::is_object))
}

proptest! {
    #![proptest_config(ProptestConfig { cases: common::proptest_cases(64), ..ProptestConfig::default() })]
    #[test]
    fn mutated_nuscenes_tables_never_panic_and_stay_bounded(
        muts in proptest::collection::vec((proptest::sample::select(TABLES.to_vec()), mutation()), 1..4)
    ) {
        let c = Crafted::new("nuscenes-tiny");
        for (table, m) in &muts {
            apply(&c, table, m);
        }
        let start = std::time::Instant::now();
        let samples = 64; // the tiny dataroot has 20 samples; a mutation adds none
        if let Ok(ds) = Dataset::open(&c.root(), &OpenOptions::default()) {
            prop_assert!(ds.scans.len() <= samples, "{} scans", ds.scans.len());
            let canonical = std::fs::canonicalize(c.root()).unwrap();
            for r in &ds.scans {
                for p in std::iter::once(r.points_path()).chain(r.labels.as_deref()) {
                    if let Ok(cp) = std::fs::canonicalize(p) {
                        prop_assert!(cp.starts_with(&canonical), "{} is outside", cp.display());
                    }
                }
                prop_assert!(is_token(&r.id), "id {:?}", r.id);
                let _ = ds.load(r, LoadOptions::default());
            }
        }
        prop_assert!(start.elapsed().as_secs_f64() < 2.0);
    }
}

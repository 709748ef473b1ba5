//! `mix --shard I/N` (issue 14): pair k goes to shard k mod N and keeps its number, the shards
//! share OUT, and `lasermix merge OUT` joins them into the files of one unsharded run, byte for
//! byte (points mode and `--cache`); a missing shard is named; `--shard auto` under a Slurm job
//! array takes the pairs of I/N; shards run at the same time, the same shard twice does not.

mod common;
use common::s;
use lasermix::core::kind::Kind;
use std::collections::BTreeMap;
use std::path::Path;

/// `lasermix ARGS` with the scheduler's variables cleared and `env` set; (code, stdout, stderr).
fn run_env(args: &[&str], env: &[(&str, &str)]) -> (i32, String, String) {
    let mut cmd = common::lasermix();
    for v in lasermix::output::shard::SLURM_VARS
        .iter()
        .chain(lasermix::output::shard::K8S_VARS.iter())
        .chain(["SLURM_ARRAY_TASK_MAX"].iter())
    {
        cmd.env_remove(v);
    }
    cmd.envs(env.iter().copied());
    let o = cmd.args(args).output().unwrap();
    (
        o.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&o.stdout).into_owned(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
}

/// A synthetic SemanticKITTI (2 sequences of 4 scans) and a pairs file of 7 pairs, pair 4 naming
/// a scan that is not there (it fails alone, in shard 1 of 3).
fn data() -> (tempfile::TempDir, tempfile::TempDir) {
    let data = common::synth(Kind::SemanticKitti, 2, 4, Some(64), 5);
    let d = tempfile::tempdir().unwrap();
    std::fs::write(
        d.path().join("pairs.txt"),
        "00/000000 00/000001\n00/000002 01/000003\n01/000000 01/000001 3\n00/000003 01/000002\n\
         00/000001 99/000001\n01/000003 00/000000\n00/000002 00/000003\n",
    )
    .unwrap();
    (data, d)
}

fn strs(v: &[String]) -> Vec<&str> {
    v.iter().map(String::as_str).collect()
}

/// OUT's files without the shards' own files and the lock files.
fn merged_tree(out: &Path) -> BTreeMap<String, Vec<u8>> {
    let mut t = common::tree_bytes(out);
    t.retain(|k, _| !k.contains(".shard-") && !k.starts_with(".lasermix"));
    t
}

/// The whole run into `whole`, then shards 0, 1, 2 of 3 and the merge into `sharded`: the same
/// files, byte for byte; the failed pair is reported by the shard and by the merge.
fn three_shards_equal_one_run(
    args: &[&str],
    pairs: usize,
    whole: &Path,
    sharded: &Path,
    failed: Option<usize>,
) {
    let with = |out: &Path, extra: &[&str]| {
        let mut v = vec!["mix"];
        v.extend_from_slice(args);
        v.extend_from_slice(&["--out", s(out), "--quiet"]);
        v.extend_from_slice(extra);
        v.iter().map(|a| a.to_string()).collect::<Vec<String>>()
    };
    let want_code =
        |i: Option<usize>| i32::from(failed.is_some_and(|f| i.is_none_or(|i| f % 3 == i)));
    let a = with(whole, &[]);
    let (code, _, err) = run_env(&strs(&a), &[]);
    assert_eq!(code, want_code(None), "{err}");
    for i in 0..3 {
        let sh = format!("{i}/3");
        let a = with(sharded, &["--shard", &sh, "--json"]);
        let (code, out, err) = run_env(&strs(&a), &[]);
        assert_eq!(code, want_code(Some(i)), "shard {i}: {err}");
        let v: serde_json::Value = serde_json::from_str(&out).unwrap();
        assert_eq!(v["shard"], sh, "the summary names the shard");
        // pair k goes to shard k mod 3
        assert_eq!(v["pairs"], (0..pairs).filter(|k| k % 3 == i).count());
        let rec: serde_json::Value = serde_json::from_slice(
            &std::fs::read(sharded.join(format!("mix.shard-{i}-of-3.json"))).unwrap(),
        )
        .unwrap();
        assert_eq!(rec["shard"], serde_json::json!({"index": i, "count": 3}));
        assert_eq!(rec["finished"], true);
    }
    assert!(
        !sharded.join("mix.jsonl").exists(),
        "a shard wrote the whole set's mix.jsonl"
    );
    // the shards' lines are the lines of the pairs k mod 3 = i, in pair order
    let whole_lines = std::fs::read_to_string(whole.join("mix.jsonl")).unwrap();
    for i in 0..3 {
        let part =
            std::fs::read_to_string(sharded.join(format!("mix.shard-{i}-of-3.jsonl"))).unwrap();
        let want: String = whole_lines
            .lines()
            .filter(|l| {
                let v: serde_json::Value = serde_json::from_str(l).unwrap();
                v["pair"].as_u64().unwrap() % 3 == i
            })
            .map(|l| format!("{l}\n"))
            .collect();
        assert_eq!(part, want, "shard {i}'s lines");
    }
    // the merge exits as the whole run did: 1 when a pair failed
    let (code, out, err) = run_env(&["merge", s(sharded), "--json"], &[]);
    assert_eq!(code, want_code(None), "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(v["merged"], "mix");
    assert_eq!(v["failed"], u64::from(failed.is_some()));
    if let Some(k) = failed {
        assert_eq!(
            v["failures"][0]["item"].as_str().unwrap().split(' ').nth(1),
            Some(k.to_string().as_str()),
            "{v}"
        );
    }
    let (w, m) = (merged_tree(whole), merged_tree(sharded));
    assert_eq!(
        w.keys().collect::<Vec<_>>(),
        m.keys().collect::<Vec<_>>(),
        "the merged folder holds other files than the unsharded run's"
    );
    for (k, bytes) in &w {
        assert!(&m[k] == bytes, "{k} differs from the unsharded run's");
    }
}

#[test]
fn three_shards_merge_into_the_unsharded_run_byte_for_byte() {
    let (data, d) = data();
    let pairs = d.path().join("pairs.txt");
    let (whole, sharded) = (d.path().join("whole"), d.path().join("sharded"));
    three_shards_equal_one_run(
        &[s(data.path()), "--pairs", s(&pairs), "--preview", "4"],
        7,
        &whole,
        &sharded,
        Some(4),
    );
    // the label configuration's content counts every shard's points, not one shard's
    let yaml = std::fs::read_to_string(sharded.join("lasermix-labels.yaml")).unwrap();
    assert!(yaml.contains("content:"), "{yaml}");
    assert!(sharded.join("sequences/00/velodyne/000013.bin").is_file());
}

#[test]
fn three_cache_shards_merge_into_the_unsharded_run_byte_for_byte() {
    let (data, d) = data();
    let cache = d.path().join("cache");
    let (code, _, err) = run_env(
        &[
            "convert",
            s(data.path()),
            "--out",
            s(&cache),
            "--no-voxel",
            "--quiet",
        ],
        &[],
    );
    assert_eq!(code, 0, "{err}");
    // the seeded pairing of unlabeled scans with labeled ones: pair k is unlabeled scan k
    let (l, u) = (d.path().join("l.txt"), d.path().join("u.txt"));
    std::fs::write(&l, "00/000000\n00/000001\n01/000000\n").unwrap();
    std::fs::write(
        &u,
        "00/000002\n00/000003\n01/000001\n01/000002\n01/000003\n",
    )
    .unwrap();
    let (whole, sharded) = (d.path().join("whole"), d.path().join("sharded"));
    three_shards_equal_one_run(
        &[
            "--cache",
            s(&cache),
            "--labeled",
            s(&l),
            "--unlabeled",
            s(&u),
            "--preview",
            "2",
        ],
        5,
        &whole,
        &sharded,
        None,
    );
    assert!(sharded.join("manifest.json").is_file());
    assert!(sharded.join("scans/000009").is_dir());
}

#[test]
fn merge_names_a_missing_shard_and_refuses_mixed_runs() {
    let (data, d) = data();
    let pairs = d.path().join("pairs.txt");
    let out = d.path().join("out");
    let mix = |extra: &[&str]| {
        let mut v = vec![
            "mix",
            s(data.path()),
            "--pairs",
            s(&pairs),
            "--out",
            s(&out),
            "--quiet",
        ];
        v.extend_from_slice(extra);
        run_env(&v, &[])
    };
    assert_eq!(mix(&["--shard", "0/3"]).0, 0);
    assert_eq!(mix(&["--shard", "2/3"]).0, 0);
    let (code, _, err) = run_env(&["merge", s(&out)], &[]);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("missing: shard 1/3 (mix.shard-1-of-3.jsonl); rerun those shards"),
        "merge names the missing shard and its file: {err}"
    );
    assert!(!out.join("mix.jsonl").exists());
    // another N, other options, or no --shard into the shards' folder: refused, exit 2
    let (code, _, err) = mix(&["--shard", "1/4"]);
    assert_eq!(code, 2);
    assert!(err.contains("shard 1/4") && err.contains("same N"), "{err}");
    let (code, _, err) = mix(&["--shard", "1/3", "--seed", "7"]);
    assert_eq!(code, 2);
    assert!(err.contains("other inputs or options"), "{err}");
    let (code, _, err) = mix(&["--overwrite"]);
    assert_eq!(code, 2);
    assert!(err.contains("sharded lasermix mix"), "{err}");
    assert!(out.join("mix.shard-0-of-3.jsonl").is_file());
    // the same shard again needs --overwrite, which removes that shard's files only
    let (code, _, err) = mix(&["--shard", "0/3"]);
    assert_eq!(code, 2);
    assert!(err.contains("--overwrite"), "{err}");
    let other = std::fs::read(out.join("sequences/00/velodyne/000004.bin")).unwrap();
    std::fs::remove_file(out.join("sequences/00/velodyne/000001.bin")).unwrap();
    assert_eq!(mix(&["--shard", "0/3", "--overwrite"]).0, 0);
    assert!(out.join("sequences/00/velodyne/000001.bin").is_file());
    assert_eq!(
        std::fs::read(out.join("sequences/00/velodyne/000004.bin")).unwrap(),
        other
    );
    assert_eq!(mix(&["--shard", "1/3"]).0, 1, "pair 4 fails alone");
    assert_eq!(run_env(&["merge", s(&out)], &[]).0, 1, "pair 4 failed");
    // a shard into an unsharded run's folder: refused
    let whole = d.path().join("whole");
    let mut v = vec![
        "mix",
        s(data.path()),
        "--pairs",
        s(&pairs),
        "--out",
        s(&whole),
        "--quiet",
    ];
    assert_eq!(run_env(&v, &[]).0, 1);
    v.extend_from_slice(&["--shard", "0/3"]);
    let (code, _, err) = run_env(&v, &[]);
    assert_eq!(code, 2);
    assert!(err.contains("an unsharded lasermix mix run"), "{err}");
}

#[test]
fn shard_auto_under_a_slurm_array_takes_the_pairs_of_i_of_n() {
    let (data, d) = data();
    let pairs = d.path().join("pairs.txt");
    let (fixed, auto) = (d.path().join("fixed"), d.path().join("auto"));
    for i in 0..3usize {
        let args = |out: &Path, shard: &'static str| -> Vec<String> {
            [
                "mix",
                s(data.path()),
                "--pairs",
                s(&pairs),
                "--out",
                s(out),
                "--quiet",
                "--shard",
                shard,
            ]
            .iter()
            .map(|a| a.to_string())
            .collect()
        };
        let fixed_shard: &'static str = ["0/3", "1/3", "2/3"][i];
        let a = args(&fixed, fixed_shard);
        let f = run_env(&strs(&a), &[]);
        // a Slurm array --array=4-6: task 4 + i is shard i of 3
        let id = (4 + i).to_string();
        let env = [
            ("SLURM_ARRAY_TASK_ID", id.as_str()),
            ("SLURM_ARRAY_TASK_MIN", "4"),
            ("SLURM_ARRAY_TASK_MAX", "6"),
            ("SLURM_ARRAY_TASK_COUNT", "3"),
        ];
        let a = args(&auto, "auto");
        let g = run_env(&strs(&a), &env);
        assert_eq!(f.0, g.0, "{} | {}", f.2, g.2);
        assert!(
            auto.join(format!("mix.shard-{i}-of-3.jsonl")).is_file(),
            "{}",
            g.2
        );
    }
    let tree = |p: &Path| {
        let mut t = common::tree_bytes(p);
        t.retain(|k, _| !k.starts_with(".lasermix"));
        t
    };
    assert_eq!(tree(&fixed), tree(&auto));
}

#[test]
fn shards_run_at_the_same_time_and_the_same_shard_twice_is_refused() {
    let (data, d) = data();
    let pairs = d.path().join("pairs.txt");
    let out = d.path().join("out");
    let args = |shard: &str| -> Vec<String> {
        [
            "mix",
            s(data.path()),
            "--pairs",
            s(&pairs),
            "--out",
            s(&out),
            "--quiet",
            "--shard",
            shard,
        ]
        .iter()
        .map(|a| a.to_string())
        .collect()
    };
    // two shards started together into one OUT (that does not exist yet): both succeed
    let spawn = |shard: &str| {
        let mut cmd = std::process::Command::new(assert_cmd::cargo::cargo_bin("lasermix"));
        cmd.args(args(shard))
            .stderr(std::process::Stdio::piped())
            .spawn()
            .unwrap()
    };
    let (a, b) = (spawn("0/3"), spawn("2/3"));
    for (c, shard) in [(a, "0/3"), (b, "2/3")] {
        let o = c.wait_with_output().unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(0), "shard {shard}: {err}");
    }
    // shard 1/3 is running (its lock held, as a live run holds it): the same shard is refused,
    // naming the holder, and writes nothing
    let held =
        lasermix::output::lock::lock_as(&out, Some((1, 3)), &lasermix::output::lock::MIX).unwrap();
    let a = args("1/3");
    let (code, _, err) = run_env(&strs(&a), &[]);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("shard 1/3") && err.contains(&format!("pid {}@", std::process::id())),
        "the refusal names the holder: {err}"
    );
    assert!(!out.join("mix.shard-1-of-3.json").exists());
    drop(held);
    let (code, _, err) = run_env(&strs(&a), &[]);
    assert_eq!(code, 1, "pair 4 fails alone: {err}");
    assert_eq!(run_env(&["merge", s(&out)], &[]).0, 1, "pair 4 failed");
}

#[test]
fn a_bad_shard_is_refused_with_exit_2() {
    let (data, d) = data();
    let pairs = d.path().join("pairs.txt");
    let out = d.path().join("out");
    for bad in ["3/3", "1/0", "x", "1", "-1/2"] {
        let arg = format!("--shard={bad}");
        let (code, _, err) = run_env(
            &[
                "mix",
                s(data.path()),
                "--pairs",
                s(&pairs),
                "--out",
                s(&out),
                &arg,
            ],
            &[],
        );
        assert_eq!(code, 2, "{bad}: {err}");
        assert!(err.contains("expected I/N"), "{bad}: {err}");
    }
    let (code, _, err) = run_env(
        &[
            "mix",
            s(data.path()),
            "--pairs",
            s(&pairs),
            "--out",
            s(&out),
            "--shard",
            "auto",
        ],
        &[],
    );
    assert_eq!(code, 2);
    assert!(
        err.contains("SLURM_ARRAY_TASK_ID") && err.contains("JOB_COMPLETION_INDEX"),
        "{err}"
    );
    assert!(!out.exists(), "a refused run made its --out");
}

/// merge checks the output files its lines list: a missing `.bin` or a `.label` cut short (a shard
/// whose disk filled, a file deleted since) is named, with the shard to rerun, and nothing is
/// merged (exit 2). Before, merge wrote a mix.jsonl listing outputs that were not there (trial of
/// 2026-12-24).
#[test]
fn merge_names_an_output_file_missing_or_cut_short() {
    let (data, d) = data();
    let pairs = d.path().join("pairs.txt");
    let out = d.path().join("out");
    for shard in ["0/3", "1/3", "2/3"] {
        let (code, _, err) = run_env(
            &[
                "mix",
                s(data.path()),
                "--pairs",
                s(&pairs),
                "--out",
                s(&out),
                "--shard",
                shard,
                "--quiet",
            ],
            &[],
        );
        assert!(code == 0 || code == 1, "{err}");
    }
    let seq = out.join("sequences/00");
    // pair 2 is shard 2's (2 mod 3): its output 000005
    let bin = seq.join("velodyne/000005.bin");
    let bytes = std::fs::read(&bin).unwrap();
    std::fs::remove_file(&bin).unwrap();
    let (code, _, err) = run_env(&["merge", s(&out)], &[]);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("output 000005 is listed, but")
            && err.contains("000005.bin is missing (shard 2/3 wrote it); not merging")
            && err.contains("rerun it with --overwrite"),
        "{err}"
    );
    assert!(!out.join("mix.jsonl").exists());
    std::fs::write(&bin, &bytes).unwrap();
    let label = seq.join("labels/000001.label");
    let l = std::fs::read(&label).unwrap();
    std::fs::write(&label, &l[..l.len() - 4]).unwrap();
    let (code, _, err) = run_env(&["merge", s(&out)], &[]);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains(&format!(
            "000001.label holds {} bytes, not the {} points",
            l.len() - 4,
            l.len() / 4
        )),
        "{err}"
    );
    std::fs::write(&label, &l).unwrap();
    let (code, _, err) = run_env(&["merge", s(&out)], &[]);
    assert_eq!(code, 1, "pair 4 failed: {err}");
    assert!(out.join("mix.jsonl").is_file());
}

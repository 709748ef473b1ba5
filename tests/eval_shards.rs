//! `eval --out` and `eval --shard I/N|auto --out DIR`, joined by `lasermix merge DIR`: on
//! synthetic SemanticKITTI-like and nuScenes-like data with prediction files (no ONNX Runtime),
//! the merge of 3 shards writes the unsharded run's `eval.json` byte for byte (the confusion
//! matrices added, every metric computed from the sum), a missing shard is named, and
//! `--shard auto` under a Slurm array or a Kubernetes Indexed Job takes the shard `I/N` takes.

mod common;

use common::predictions::predictions;
use common::s;
use lasermix::core::kind::Kind;
use std::path::Path;

fn eval(args: &[&str], env: &[(&str, &str)]) -> (i32, String, String) {
    let mut c = common::lasermix();
    for v in lasermix::output::shard::SLURM_VARS
        .iter()
        .chain(&lasermix::output::shard::K8S_VARS)
        .chain(&["SLURM_ARRAY_TASK_MAX"])
    {
        c.env_remove(v);
    }
    for (k, v) in env {
        c.env(k, v);
    }
    let o = c.args(args).output().unwrap();
    (
        o.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&o.stdout).into_owned(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
}

fn json(path: &Path) -> serde_json::Value {
    serde_json::from_slice(&std::fs::read(path).unwrap()).unwrap()
}

/// The whole check for one dataset kind: one unsharded run, 3 shards, their merge.
fn three_shards_merge_into_one_run(kind: Kind, extra: &[&str]) {
    let data = common::synth(kind, 2, 5, Some(256), 11);
    let t = tempfile::tempdir().unwrap();
    let preds = t.path().join("preds");
    let ids = predictions(data.path(), &preds);
    // one scan without its prediction file: a failure the record keeps, and the merge too
    let dropped = if kind == Kind::NuScenes {
        preds.join(format!("lidarseg/val/{}_lidarseg.bin", ids[3]))
    } else {
        let (seq, frame) = ids[3].split_once('/').unwrap();
        preds.join(format!("sequences/{seq}/predictions/{frame}.label"))
    };
    std::fs::remove_file(&dropped).unwrap();
    let base = |out: &Path| -> Vec<String> {
        let mut v: Vec<String> = [
            "eval",
            s(data.path()),
            "--predictions",
            s(&preds),
            "--subset",
            "all",
            "--by-distance",
            "--out",
            s(out),
            "--quiet",
        ]
        .iter()
        .map(|x| x.to_string())
        .collect();
        v.extend(extra.iter().map(|x| x.to_string()));
        v
    };
    let one = t.path().join("one");
    let a = base(&one);
    let a: Vec<&str> = a.iter().map(String::as_str).collect();
    let (code, _, err) = eval(&a, &[]);
    assert_eq!(code, 1, "one scan has no prediction: {err}");
    let whole = json(&one.join("eval.json"));
    assert_eq!(whole["scans"], 9);
    assert_eq!(whole["failed"].as_array().unwrap().len(), 1);
    assert!(whole.get("seconds").is_none(), "no timing in eval.json");
    assert!(whole.get("shard").is_none());
    let matrix = &whole["matrix"]["all"];
    let total: u64 = matrix
        .as_array()
        .unwrap()
        .iter()
        .flat_map(|r| r.as_array().unwrap())
        .map(|v| v.as_u64().unwrap())
        .sum();
    assert_eq!(serde_json::json!(total), whole["points"]);
    assert_eq!(whole["matrix"]["by_distance"].as_array().unwrap().len(), 6);
    assert_eq!(
        whole["parameters"]["source"]["predictions"],
        s(&std::path::absolute(&preds).unwrap())
    );

    let shards = t.path().join("shards");
    let mut scans = 0;
    for i in 0..3 {
        let mut a = base(&shards);
        a.extend(["--shard".into(), format!("{i}/3")]);
        let a: Vec<&str> = a.iter().map(String::as_str).collect();
        let (code, _, err) = eval(&a, &[]);
        assert!(code == 0 || code == 1, "shard {i}: {err}");
        let v = json(&shards.join(format!("eval.shard-{i}-of-3.json")));
        assert_eq!(v["shard"], serde_json::json!({"index": i, "count": 3}));
        scans += v["scans"].as_u64().unwrap() + v["failed"].as_array().unwrap().len() as u64;
        // a shard's metrics are its own scans', not the whole run's
        assert_ne!(v["matrix"], whole["matrix"]);
    }
    assert_eq!(scans, 10, "the shards take every scan once");
    assert!(!shards.join("eval.json").exists());

    // one shard missing: named, nothing written
    let two = t.path().join("two");
    std::fs::create_dir(&two).unwrap();
    for i in [0, 2] {
        let name = format!("eval.shard-{i}-of-3.json");
        std::fs::copy(shards.join(&name), two.join(&name)).unwrap();
    }
    let (code, _, err) = common::run(&["merge", s(&two)]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("missing: shard 1/3"), "{err}");
    assert!(!two.join("eval.json").exists());

    let (code, stdout, err) = common::run(&["merge", s(&shards)]);
    assert_eq!(code, 1, "the merged run has the failed scan: {err}");
    assert!(err.contains(&ids[3]), "the failure is named: {err}");
    assert_eq!(
        std::fs::read(shards.join("eval.json")).unwrap(),
        std::fs::read(one.join("eval.json")).unwrap(),
        "eval.json byte for byte"
    );
    assert!(stdout.contains("mIoU"), "{stdout}");
    // the merge prints what eval prints: the same report, metric for metric
    let mut a = base(&t.path().join("again"));
    a.retain(|x| x != "--quiet");
    a.push("--json".into());
    let a: Vec<&str> = a.iter().map(String::as_str).collect();
    let (_, printed, _) = eval(&a, &[]);
    let printed: serde_json::Value = serde_json::from_str(&printed).unwrap();
    let (_, merged, _) = common::run(&["merge", s(&shards), "--json"]);
    let merged: serde_json::Value = serde_json::from_str(&merged).unwrap();
    for key in [
        "iou",
        "miou",
        "accuracy",
        "confusion",
        "by_distance",
        "scans",
        "points",
        "scored_points",
        "failed",
        "fw_iou",
        "class_accuracy",
    ] {
        assert_eq!(printed.get(key), merged.get(key), "{key}");
    }
    assert!(printed["miou"].as_f64().is_some());
    assert_eq!(merged["merged"]["shards"], 3);
}

#[test]
fn three_semantickitti_shards_merge_into_one_run() {
    three_shards_merge_into_one_run(Kind::SemanticKitti, &[]);
    three_shards_merge_into_one_run(Kind::SemanticKitti, &["--protocol", "mmdet3d"]);
}

#[test]
fn three_nuscenes_shards_merge_into_one_run() {
    three_shards_merge_into_one_run(Kind::NuScenes, &[]);
}

#[test]
fn shard_auto_under_slurm_and_kubernetes_takes_the_shard_of_i_of_n() {
    let data = common::synth(Kind::SemanticKitti, 2, 4, Some(256), 3);
    let t = tempfile::tempdir().unwrap();
    let preds = t.path().join("preds");
    predictions(data.path(), &preds);
    let run = |out: &Path, shard: &str, env: &[(&str, &str)]| {
        let (code, _, err) = eval(
            &[
                "eval",
                s(data.path()),
                "--predictions",
                s(&preds),
                "--subset",
                "all",
                "--out",
                s(out),
                "--shard",
                shard,
                "--quiet",
            ],
            env,
        );
        assert_eq!(code, 0, "{shard} {env:?}: {err}");
        std::fs::read(out.join("eval.shard-2-of-3.json")).unwrap()
    };
    let fixed = run(&t.path().join("fixed"), "2/3", &[]);
    let slurm = run(
        &t.path().join("slurm"),
        "auto",
        &[
            ("SLURM_ARRAY_TASK_ID", "7"),
            ("SLURM_ARRAY_TASK_MIN", "5"),
            ("SLURM_ARRAY_TASK_MAX", "7"),
            ("SLURM_ARRAY_TASK_COUNT", "3"),
        ],
    );
    let k8s = run(
        &t.path().join("k8s"),
        "auto",
        &[("JOB_COMPLETION_INDEX", "2"), ("LASERMIX_SHARDS", "3")],
    );
    assert_eq!(fixed, slurm, "Slurm task 7 of 5-7 is shard 2/3");
    assert_eq!(fixed, k8s, "Kubernetes index 2 of 3 is shard 2/3");
    // without a scheduler, auto names what it looked for
    let (code, _, err) = eval(
        &[
            "eval",
            s(data.path()),
            "--predictions",
            s(&preds),
            "--out",
            s(&t.path().join("none")),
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
}

#[test]
fn shard_options_are_checked_before_anything_is_written() {
    let data = common::synth(Kind::SemanticKitti, 1, 3, Some(256), 3);
    let t = tempfile::tempdir().unwrap();
    let preds = t.path().join("preds");
    predictions(data.path(), &preds);
    let out = t.path().join("o");
    for (extra, needle) in [
        (vec!["--shard", "0/2"], "--out"),
        (vec!["--shard", "2/2", "--out", s(&out)], "--shard"),
        (vec!["--out", s(data.path())], "input"),
        (vec!["--out", s(&preds)], "input"),
        (vec!["--overwrite"], "--overwrite"),
        (
            vec!["--shard", "0/2", "--out", s(&out), "--overwrite"],
            "--overwrite",
        ),
    ] {
        let mut a = vec![
            "eval",
            s(data.path()),
            "--predictions",
            s(&preds),
            "--subset",
            "all",
        ];
        a.extend(extra.iter().copied());
        let (code, _, err) = eval(&a, &[]);
        assert_eq!(code, 2, "{extra:?}: {err}");
        assert!(err.contains(needle), "{extra:?}: {err}");
        assert!(!out.exists(), "{extra:?}");
    }
    // a whole run's eval.json is replaced only with --overwrite
    let a = [
        "eval",
        s(data.path()),
        "--predictions",
        s(&preds),
        "--subset",
        "all",
        "--out",
        s(&out),
        "--quiet",
    ];
    assert_eq!(eval(&a, &[]).0, 0);
    let (code, _, err) = eval(&a, &[]);
    assert_eq!(code, 2);
    assert!(err.contains("--overwrite"), "{err}");
    let mut again = a.to_vec();
    again.push("--overwrite");
    assert_eq!(eval(&again, &[]).0, 0);
    // a shard reruns into the shared folder, replacing only its own file
    let sh = t.path().join("sh");
    let mut s0 = a.to_vec();
    s0[7] = s(&sh);
    s0.extend(["--shard", "0/2"]);
    assert_eq!(eval(&s0, &[]).0, 0);
    let mut s1 = s0.clone();
    s1[10] = "1/2";
    assert_eq!(eval(&s1, &[]).0, 0);
    let before = std::fs::read(sh.join("eval.shard-1-of-2.json")).unwrap();
    assert_eq!(eval(&s0, &[]).0, 0, "a rerun of shard 0");
    assert_eq!(
        std::fs::read(sh.join("eval.shard-1-of-2.json")).unwrap(),
        before
    );
    // a folder holding anything else is refused, naming it
    std::fs::write(sh.join("notes.txt"), "mine").unwrap();
    let (code, _, err) = eval(&s0, &[]);
    assert_eq!(code, 2);
    assert!(err.contains("notes.txt"), "{err}");
}

#[test]
fn a_second_eval_into_a_busy_out_is_refused_naming_the_first() {
    let data = common::synth(Kind::SemanticKitti, 1, 3, Some(64), 5);
    let t = tempfile::tempdir().unwrap();
    let preds = t.path().join("preds");
    predictions(data.path(), &preds);
    let out = t.path().join("out");
    std::fs::create_dir(&out).unwrap();
    let args = |extra: &[&'static str]| -> Vec<String> {
        let mut v: Vec<String> = ["eval", s(data.path()), "--predictions", s(&preds)]
            .iter()
            .map(|a| a.to_string())
            .collect();
        v.extend(["--subset", "all", "--out", s(&out), "--quiet"].map(String::from));
        v.extend(extra.iter().map(|a| a.to_string()));
        v
    };
    let run = |extra: &[&'static str]| {
        let a = args(extra);
        eval(&a.iter().map(String::as_str).collect::<Vec<_>>(), &[])
    };
    // a run is writing OUT (its lock held, as a live run holds it): a second run is refused with
    // exit 2, naming the holder, and writes nothing; it would replace the first one's record
    let held = lasermix::output::lock::lock_as(&out, None, &lasermix::output::lock::EVAL).unwrap();
    let (code, _, err) = run(&[]);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("another lasermix eval")
            && err.contains(&format!("pid {}@", std::process::id())),
        "the refusal names the holder: {err}"
    );
    assert!(!out.join("eval.json").exists());
    // a shard is refused too while the unsharded run holds OUT
    let (code, _, err) = run(&["--shard", "0/2"]);
    assert_eq!(code, 2, "{err}");
    assert!(!out.join("eval.shard-0-of-2.json").exists());
    drop(held);
    let (code, _, err) = run(&[]);
    assert_eq!(code, 0, "{err}");
    assert!(out.join("eval.json").exists());
}

/// Shards run on two states of a dataset (scans added between them) do not merge: each records
/// the count and the sha256 of the ids it dealt among the shards, and merge names the difference.
/// Before, the merge of shard 0 of 4 scans and shard 1 of 10 gave a record of 7 scans, exit 0.
#[test]
fn shards_of_two_states_of_a_dataset_do_not_merge() {
    let t = tempfile::tempdir().unwrap();
    let data = t.path().join("data");
    let synth = |scans: &str, overwrite: bool| {
        let mut args = vec![
            "synth",
            "--out",
            s(&data),
            "--sequences",
            "1",
            "--scans-per-sequence",
            scans,
            "--columns",
            "64",
            "--quiet",
        ];
        if overwrite {
            args.push("--overwrite");
        }
        let (code, _, err) = eval(&args, &[]);
        assert_eq!(code, 0, "{err}");
    };
    let out = t.path().join("shards");
    let preds = t.path().join("preds");
    for (k, scans) in [(0, "4"), (1, "10")] {
        synth(scans, k > 0);
        let _ = std::fs::remove_dir_all(&preds);
        predictions(&data, &preds);
        let shard = format!("{k}/2");
        let (code, _, err) = eval(
            &[
                "eval",
                s(&data),
                "--predictions",
                s(&preds),
                "--subset",
                "all",
                "--out",
                s(&out),
                "--shard",
                &shard,
                "--quiet",
            ],
            &[],
        );
        assert_eq!(code, 0, "{err}");
    }
    let (code, _, err) = eval(&["merge", s(&out)], &[]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("parameters"), "{err}");
    assert!(!out.join("eval.json").exists());
}

/// eval.json records the subset used, given or by default (trial of 2026-12-25: a defaulted
/// subset was recorded as null, so a shard run with `--subset val` and one without, which score
/// the same scans, could not be merged).
#[test]
fn shards_with_the_default_subset_and_the_same_given_merge() {
    let data = common::synth(Kind::SemanticKitti, 2, 3, Some(64), 5);
    let seq = data.path().join("sequences");
    std::fs::rename(seq.join("01"), seq.join("08")).unwrap();
    let t = tempfile::tempdir().unwrap();
    let preds = t.path().join("preds");
    predictions(data.path(), &preds);
    let out = t.path().join("out");
    for (shard, extra) in [("0/2", &[][..]), ("1/2", &["--subset", "val"][..])] {
        let args = [
            "eval",
            s(data.path()),
            "--predictions",
            s(&preds),
            "--out",
            s(&out),
        ];
        let (code, _, err) = eval(
            &[&args[..], &["--shard", shard, "--quiet"], extra].concat(),
            &[],
        );
        assert_eq!(code, 0, "shard {shard}: {err}");
    }
    let (code, _, err) = eval(&["merge", s(&out), "--quiet"], &[]);
    assert_eq!(code, 0, "{err}");
    let v = json(&out.join("eval.json"));
    assert_eq!(v["parameters"]["selection"]["subset"], "val", "{v}");
    assert_eq!(v["scans"], 3, "sequence 08's scans alone: {v}");
    // shards of other subsets: the merge names the field that differs
    let other = t.path().join("other");
    for (shard, subset) in [("0/2", "val"), ("1/2", "all")] {
        let args = [
            "eval",
            s(data.path()),
            "--predictions",
            s(&preds),
            "--out",
            s(&other),
        ];
        let extra = ["--shard", shard, "--subset", subset, "--quiet"];
        let (code, _, err) = eval(&[&args[..], &extra].concat(), &[]);
        assert_eq!(code, 0, "shard {shard}: {err}");
    }
    let (code, _, err) = eval(&["merge", s(&other)], &[]);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("its parameters differ from those of")
            && err.contains(r#"(selection.subset: "all" here, "val" there)"#),
        "{err}"
    );
}

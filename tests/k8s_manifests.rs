//! The Kubernetes manifests of docs/k8s, run as their pods run them. For each sharded command
//! (convert, mix, stats, eval), `<command>-indexed-job.yaml` is an Indexed Job whose pods run
//! `lasermix <command> … --shard auto` with `LASERMIX_SHARDS` equal to `completions`, and
//! `<command>-merge-job.yaml` runs `lasermix merge` on the folder they write, both mounting one
//! volume at the same place. Each pod's command is run here with the environment Kubernetes gives
//! it (`JOB_COMPLETION_INDEX` 0 … 15), `/data` standing for a folder holding a synthetic dataset,
//! its split lists and the demo model; then the merge Job's command. The merged folder must be
//! byte for byte one unsharded run's. The eval Job needs ONNX Runtime (SKIP without it).

mod common;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// A Job's container command, its environment, its volume mounts and the claims they name.
struct Pod {
    command: Vec<String>,
    env: BTreeMap<String, String>,
    /// mount path -> claim name
    mounts: BTreeMap<String, String>,
}

fn pod(file: &str) -> (serde_json::Value, Pod) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("docs/k8s")
        .join(file);
    let text = std::fs::read_to_string(&path).unwrap();
    let job: serde_json::Value = serde_norway::from_str(&text).expect("the manifest is YAML");
    assert_eq!(job["kind"], "Job", "{file}");
    let spec = &job["spec"]["template"]["spec"];
    let c = &spec["containers"][0];
    let strs = |v: &serde_json::Value| v.as_str().unwrap().to_string();
    let command = c["command"].as_array().unwrap().iter().map(strs).collect();
    let env = c["env"].as_array().map_or(BTreeMap::new(), |e| {
        e.iter()
            .map(|e| (strs(&e["name"]), strs(&e["value"])))
            .collect()
    });
    let claims: BTreeMap<String, String> = spec["volumes"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| {
            (
                strs(&v["name"]),
                strs(&v["persistentVolumeClaim"]["claimName"]),
            )
        })
        .collect();
    let mounts = c["volumeMounts"]
        .as_array()
        .unwrap()
        .iter()
        .map(|m| (strs(&m["mountPath"]), claims[&strs(&m["name"])].clone()))
        .collect();
    let p = Pod {
        command,
        env,
        mounts,
    };
    (job, p)
}

/// `args` with the volume's mount path `/data` standing for `data`.
fn on(args: &[String], data: &Path) -> Vec<String> {
    args.iter()
        .map(|a| match a.strip_prefix("/data") {
            Some(rest) => format!("{}{rest}", data.display()),
            None => a.clone(),
        })
        .collect()
}

fn run(args: &[String], env: &[(&str, String)], venv: Option<&Path>) -> (i32, String) {
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    let mut cmd = match venv {
        Some(v) => common::ort::command(v, &args),
        None => {
            let mut c = common::lasermix();
            c.args(&args);
            c
        }
    };
    for (k, v) in env {
        cmd.env(k, v);
    }
    let out = cmd.output().expect("runs");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// The folder's files but the shards' own files and the locks.
fn merged_tree(out: &Path) -> BTreeMap<String, Vec<u8>> {
    let mut t = common::tree_bytes(out);
    t.retain(|k, _| !k.contains(".shard-") && !k.starts_with(".lasermix"));
    t
}

/// The dataset the Jobs name (/data/semantickitti, with sequence 08 for eval's val subset), the
/// split lists mix reads (/data/splits, `lasermix split uniform --ratios 10`) and the model eval
/// runs (/data/models/student.onnx: the demo model).
fn data() -> tempfile::TempDir {
    let d = tempfile::tempdir().unwrap();
    let root = d.path().join("semantickitti");
    let opts = lasermix::synth::SynthOptions {
        kind: lasermix::core::kind::Kind::SemanticKitti,
        sequences: 9,
        scans_per_sequence: 2,
        columns: Some(64),
        seed: 3,
    };
    lasermix::synth::write::generate(&root, &opts, &|| {}).unwrap();
    let splits = d.path().join("splits");
    let args = [
        "split",
        "uniform",
        common::s(&root),
        "--out",
        common::s(&splits),
    ];
    let (code, _, err) = common::run(&[&args[..], &["--ratios", "10"]].concat());
    assert_eq!(code, 0, "{err}");
    std::fs::create_dir_all(d.path().join("models")).unwrap();
    std::fs::copy(
        common::fixture("demo-model/demo_mlp.onnx"),
        d.path().join("models/student.onnx"),
    )
    .unwrap();
    d
}

#[test]
fn each_indexed_job_runs_its_shards_and_its_merge_job_joins_them_into_one_run() {
    let d = data();
    for name in ["convert", "mix", "stats", "eval"] {
        let venv: Option<PathBuf> = match name {
            "eval" => match common::ort::venv() {
                Some(v) => Some(v),
                None => continue,
            },
            _ => None,
        };
        let (job, shards) = pod(&format!("{name}-indexed-job.yaml"));
        let (_, merge) = pod(&format!("{name}-merge-job.yaml"));
        assert_eq!(job["spec"]["completionMode"], "Indexed", "{name}");
        let n = job["spec"]["completions"].as_u64().unwrap() as usize;
        assert_eq!(
            job["spec"]["parallelism"].as_u64(),
            Some(n as u64),
            "{name}"
        );
        assert_eq!(shards.env["LASERMIX_SHARDS"], n.to_string(), "{name}");
        let cmd = &shards.command;
        assert_eq!(&cmd[..2], ["lasermix", name]);
        let at = |flag: &str| cmd.iter().position(|a| a == flag);
        let shard = at("--shard").expect("the pods pass --shard");
        assert_eq!(cmd[shard + 1], "auto", "{name}");
        let out = cmd[at("--out").expect("the pods name --out") + 1].clone();
        // the merge runs on the folder the shards write, on the same volume
        assert_eq!(merge.command, ["lasermix", "merge", out.as_str()], "{name}");
        assert_eq!(merge.mounts, shards.mounts, "{name}");
        assert_eq!(
            shards.mounts.keys().collect::<Vec<_>>(),
            ["/data"],
            "{name}: the paths below are on the volume"
        );
        for i in 0..n {
            let env = [
                ("JOB_COMPLETION_INDEX", i.to_string()),
                ("LASERMIX_SHARDS", n.to_string()),
            ];
            let (code, err) = run(&on(&cmd[1..], d.path()), &env, venv.as_deref());
            assert_eq!(code, 0, "{name} pod {i}: {err}");
        }
        let (code, err) = run(&on(&merge.command[1..], d.path()), &[], None);
        assert_eq!(code, 0, "{name} merge: {err}");
        // one unsharded run of the same command into another folder
        let whole_out = format!("{out}-whole");
        let mut whole: Vec<String> = cmd[1..].to_vec();
        whole[at("--out").unwrap()] = whole_out.clone();
        whole.drain(shard - 1..shard + 1);
        let (code, err) = run(&on(&whole, d.path()), &[], venv.as_deref());
        assert_eq!(code, 0, "{name} unsharded: {err}");
        let merged = merged_tree(&d.path().join(&out[6..]));
        let one = merged_tree(&d.path().join(&whole_out[6..]));
        assert!(!merged.is_empty(), "{name} wrote nothing");
        assert_eq!(
            merged.keys().collect::<Vec<_>>(),
            one.keys().collect::<Vec<_>>(),
            "{name}: the merged folder has one unsharded run's files"
        );
        for (file, bytes) in &merged {
            // the first line that differs, not two byte arrays
            let line = String::from_utf8_lossy(bytes)
                .lines()
                .zip(String::from_utf8_lossy(&one[file]).lines())
                .position(|(a, b)| a != b);
            assert!(
                bytes == &one[file],
                "{name}: merged {file} differs from one run's (line {line:?})"
            );
        }
    }
}

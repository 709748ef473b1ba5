//! Sharding the same everywhere (issue 14): `--shard auto` under a Slurm job array and under a
//! Kubernetes Indexed Job takes the same scans as `--shard I/N`; shards are dealt from sorted scan
//! ids, so any N of them merge into the unsharded run byte for byte; a missing shard is named.

mod common;
use common::{run, s};
use lasermix::core::kind::Kind;
use std::path::Path;

/// `convert --shard ARG` into `out` with extra environment variables; returns (code, stderr).
fn convert_shard(root: &Path, out: &Path, shard: &str, env: &[(&str, &str)]) -> (i32, String) {
    let mut cmd = common::lasermix();
    for v in lasermix::output::shard::SLURM_VARS
        .iter()
        .chain(lasermix::output::shard::K8S_VARS.iter())
        .chain(["SLURM_ARRAY_TASK_MAX"].iter())
    {
        cmd.env_remove(v);
    }
    cmd.envs(env.iter().copied());
    let o = cmd
        .args([
            "convert",
            s(root),
            "--out",
            s(out),
            "--shard",
            shard,
            "--quiet",
        ])
        .output()
        .unwrap();
    (
        o.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
}

fn scan_ids(manifest: &Path) -> Vec<String> {
    let m: serde_json::Value = serde_json::from_slice(&std::fs::read(manifest).unwrap()).unwrap();
    m["scans"]
        .as_array()
        .unwrap()
        .iter()
        .map(|e| e["id"].as_str().unwrap().to_string())
        .collect()
}

#[test]
fn auto_under_slurm_and_kubernetes_takes_the_scans_of_i_of_n() {
    let data = common::synth(Kind::SemanticKitti, 2, 3, Some(64), 5);
    let d = tempfile::tempdir().unwrap();
    for i in 0..3usize {
        let fixed = d.path().join(format!("fixed-{i}"));
        let (code, err) = convert_shard(data.path(), &fixed, &format!("{i}/3"), &[]);
        assert_eq!(code, 0, "{err}");
        let want = scan_ids(&fixed.join(format!("manifest.shard-{i}-of-3.json")));
        assert!(!want.is_empty());
        // a Slurm array --array=4-6: task 4 + i is shard i
        let id = (4 + i).to_string();
        let slurm = d.path().join(format!("slurm-{i}"));
        let env = [
            ("SLURM_ARRAY_TASK_ID", id.as_str()),
            ("SLURM_ARRAY_TASK_MIN", "4"),
            ("SLURM_ARRAY_TASK_MAX", "6"),
            ("SLURM_ARRAY_TASK_COUNT", "3"),
        ];
        let (code, err) = convert_shard(data.path(), &slurm, "auto", &env);
        assert_eq!(code, 0, "{err}");
        let manifest = slurm.join(format!("manifest.shard-{i}-of-3.json"));
        assert_eq!(scan_ids(&manifest), want, "Slurm task {id}");
        let k8s = d.path().join(format!("k8s-{i}"));
        let idx = i.to_string();
        let env = [
            ("JOB_COMPLETION_INDEX", idx.as_str()),
            ("LASERMIX_SHARDS", "3"),
        ];
        let (code, err) = convert_shard(data.path(), &k8s, "auto", &env);
        assert_eq!(code, 0, "{err}");
        let manifest = k8s.join(format!("manifest.shard-{i}-of-3.json"));
        assert_eq!(scan_ids(&manifest), want, "Indexed Job index {i}");
        // the manifest records the shard it covers
        let m: serde_json::Value =
            serde_json::from_slice(&std::fs::read(&manifest).unwrap()).unwrap();
        assert_eq!(
            (&m["shard"]["index"], &m["shard"]["count"]),
            (&serde_json::json!(i), &serde_json::json!(3))
        );
        // and what the run dealt among the shards: every scan of the dataset
        assert_eq!(m["shard"]["dealt"]["items"], 6);
    }
}

#[test]
fn auto_without_a_scheduler_or_with_half_of_one_is_a_clear_error() {
    let data = common::synth(Kind::SemanticKitti, 1, 2, Some(64), 5);
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("out");
    let (code, err) = convert_shard(data.path(), &out, "auto", &[]);
    assert_eq!(code, 2, "{err}");
    for v in [
        "SLURM_ARRAY_TASK_ID",
        "JOB_COMPLETION_INDEX",
        "LASERMIX_SHARDS",
    ] {
        assert!(err.contains(v), "the error names {v}: {err}");
    }
    let (code, err) = convert_shard(data.path(), &out, "auto", &[("JOB_COMPLETION_INDEX", "1")]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("LASERMIX_SHARDS"), "{err}");
    assert!(!out.exists(), "a refused run writes nothing");
}

#[test]
fn three_shards_of_nuscenes_merge_into_the_unsharded_cache_and_a_missing_one_is_named() {
    let data = common::synth(Kind::NuScenes, 2, 4, Some(64), 9);
    let d = tempfile::tempdir().unwrap();
    let (whole, sharded) = (d.path().join("whole"), d.path().join("sharded"));
    let (code, _, err) = run(&["convert", s(data.path()), "--out", s(&whole), "--quiet"]);
    assert_eq!(code, 0, "{err}");
    for i in [0, 2] {
        let (code, err) = convert_shard(data.path(), &sharded, &format!("{i}/3"), &[]);
        assert_eq!(code, 0, "{err}");
    }
    let (code, _, err) = run(&["merge", s(&sharded)]);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("missing: shard 1/3"),
        "merge names the missing shard: {err}"
    );
    let (code, err) = convert_shard(data.path(), &sharded, "1/3", &[]);
    assert_eq!(code, 0, "{err}");
    let (code, _, err) = run(&["merge", s(&sharded)]);
    assert_eq!(code, 0, "{err}");
    let mut merged = common::tree_bytes(&sharded);
    merged.retain(|k, _| !k.starts_with("manifest.shard-") && !k.starts_with(".lasermix.shard-"));
    assert_eq!(merged, common::tree_bytes(&whole));
}

/// Shard folders copied together that lost a scan folder are not merged as if whole: `merge`
/// names the folder (before, it merged and `stats` then failed on the missing arrays). A cache
/// manifest that lists one scan twice is refused when the cache is opened (before, `stats`
/// counted the scan twice).
#[test]
fn a_merge_with_a_scan_folder_missing_and_a_scan_listed_twice_are_refused() {
    let data = common::synth(Kind::SemanticKitti, 2, 3, Some(64), 4);
    let d = tempfile::tempdir().unwrap();
    let sharded = d.path().join("sharded");
    for i in 0..3 {
        let (code, err) = convert_shard(data.path(), &sharded, &format!("{i}/3"), &[]);
        assert_eq!(code, 0, "{err}");
    }
    let lost = sharded.join("scans/00/000001");
    let kept = d.path().join("kept");
    std::fs::rename(&lost, &kept).unwrap();
    let (code, _, err) = run(&["merge", s(&sharded)]);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("1 of the 6 scan folders") && err.contains("scans/00/000001"),
        "{err}"
    );
    assert!(!sharded.join("manifest.json").exists());
    std::fs::rename(&kept, &lost).unwrap();
    let (code, _, err) = run(&["merge", s(&sharded)]);
    assert_eq!(code, 0, "{err}");
    // one entry twice
    let path = sharded.join("manifest.json");
    let mut m: serde_json::Value = serde_json::from_slice(&std::fs::read(&path).unwrap()).unwrap();
    let first = m["scans"][0].clone();
    m["scans"].as_array_mut().unwrap().push(first);
    std::fs::write(&path, serde_json::to_vec(&m).unwrap()).unwrap();
    let out = d.path().join("stats");
    let (code, _, err) = run(&["stats", s(&sharded), "--out", s(&out), "--quiet"]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("more than once"), "{err}");
}

//! On a real Slurm (issue 14): a throwaway single-node cluster (`scripts/slurm/local-cluster`:
//! Debian's slurmctld, slurmd and munge, installed when absent) runs the project's own
//! `scripts/slurm/convert.sbatch` as a 4-task job array with `--shard auto`, then `merge.sbatch`
//! after it (`--dependency=afterok`); the merged cache equals an unsharded run byte for byte; and
//! `scripts/slurm/stats.sbatch` and `eval.sbatch` (prediction files) as 3-task arrays into one
//! folder each, whose `merge.sbatch` equals one run (stats' files, eval.json) byte for byte. Where
//! Slurm cannot be installed or started, the test prints `SKIP: …` and passes.

mod common;
use common::{run, s};
use lasermix::core::kind::Kind;
use std::path::{Path, PathBuf};
use std::process::Command;

fn script(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("scripts/slurm")
        .join(name)
}

/// A free TCP port on this machine (bound, then released for the daemon).
fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

/// Stops the cluster's processes (exactly those it started) however the test ends.
struct Cluster(PathBuf);
impl Drop for Cluster {
    fn drop(&mut self) {
        let _ = Command::new(script("local-cluster"))
            .args(["stop", s(&self.0)])
            .status();
    }
}

/// Runs a Slurm client command against the cluster, waiting at most `secs`.
fn slurm(conf: &Path, secs: u32, args: &[&str]) -> (i32, String, String) {
    let o = Command::new("timeout")
        .arg(secs.to_string())
        .args(args)
        .env("SLURM_CONF", conf)
        .env("LASERMIX", env!("CARGO_BIN_EXE_lasermix"))
        .output()
        .expect("timeout(1) runs");
    (
        o.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&o.stdout).into_owned(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
}

#[test]
fn a_slurm_job_array_converts_shards_that_merge_into_the_unsharded_cache() {
    let d = tempfile::tempdir().unwrap();
    let dir = d.path().join("cluster");
    let start = Command::new(script("local-cluster"))
        .args(["start", s(&dir)])
        .env("SLURMCTLD_PORT", free_port().to_string())
        .env("SLURMD_PORT", free_port().to_string())
        .output()
        .expect("bash runs the script");
    let err = String::from_utf8_lossy(&start.stderr);
    let _cluster = Cluster(dir.clone());
    match start.status.code() {
        Some(0) => {}
        Some(3) => {
            common::skip(
                common::Need::Slurm,
                &format!("no local Slurm here: {}", err.trim()),
            );
            return;
        }
        c => panic!("local-cluster start failed ({c:?}): {err}"),
    }
    let conf = dir.join("slurm.conf");
    assert!(String::from_utf8_lossy(&start.stdout).contains("SLURM_CONF="));

    let data = common::synth(Kind::SemanticKitti, 2, 4, Some(256), 14);
    let (whole, sharded, logs) = (
        d.path().join("whole"),
        d.path().join("sharded"),
        d.path().join("logs"),
    );
    std::fs::create_dir_all(&logs).unwrap();
    let (code, _, err) = run(&["convert", s(data.path()), "--out", s(&whole), "--quiet"]);
    assert_eq!(code, 0, "{err}");

    let out_pattern = format!("--output={}/convert-%A_%a.log", s(&logs));
    let (code, jid, err) = slurm(
        &conf,
        300,
        &[
            "sbatch",
            "--parsable",
            "--array=0-3",
            &out_pattern,
            s(&script("convert.sbatch")),
            s(data.path()),
            s(&sharded),
        ],
    );
    assert_eq!(code, 0, "sbatch of the array failed: {err}");
    let jid = jid.trim().split(';').next().unwrap().to_string();
    let merge_out = format!("--output={}/merge-%j.log", s(&logs));
    let dependency = format!("--dependency=afterok:{jid}");
    let (code, _, err) = slurm(
        &conf,
        300,
        &[
            "sbatch",
            "--wait",
            &dependency,
            &merge_out,
            s(&script("merge.sbatch")),
            s(&sharded),
        ],
    );
    let log_text = || {
        let mut t = String::new();
        for e in std::fs::read_dir(&logs).unwrap() {
            let p = e.unwrap().path();
            t += &format!(
                "== {}\n{}\n",
                p.display(),
                std::fs::read_to_string(&p).unwrap_or_default()
            );
        }
        t
    };
    assert_eq!(code, 0, "the merge job failed: {err}\n{}", log_text());

    // each task converted its own shard, named by --shard auto in its log
    let text = log_text();
    for i in 0..4 {
        assert!(
            text.contains(&format!("shard {i}/4")),
            "task {i} did not run shard {i}/4:\n{text}"
        );
        assert!(sharded
            .join(format!("manifest.shard-{i}-of-4.json"))
            .is_file());
    }
    let mut merged = common::tree_bytes(&sharded);
    merged.retain(|k, _| !k.starts_with("manifest.shard-") && !k.starts_with(".lasermix.shard-"));
    assert_eq!(
        merged.keys().collect::<Vec<_>>(),
        common::tree_bytes(&whole).keys().collect::<Vec<_>>()
    );
    assert!(
        merged == common::tree_bytes(&whole),
        "the merged cache differs from the unsharded run"
    );

    // stats and eval: a 3-task array into one folder, then merge.sbatch after it; the merge equals
    // one unsharded run byte for byte
    let preds = d.path().join("preds");
    common::predictions::predictions(data.path(), &preds);
    for (what, extra) in [
        ("stats", vec![]),
        ("eval", vec!["--predictions", s(&preds), "--subset", "all"]),
    ] {
        let (whole, out) = (d.path().join(format!("{what}-whole")), d.path().join(what));
        let mut args = vec![what, s(data.path()), "--out", s(&whole), "--quiet"];
        args.extend(extra.iter().copied());
        let (code, _, err) = run(&args);
        assert_eq!(code, 0, "{err}");
        let out_pattern = format!("--output={}/{what}-%A_%a.log", s(&logs));
        let sbatch = script(&format!("{what}.sbatch"));
        let mut args = vec![
            "sbatch",
            "--parsable",
            "--array=0-2",
            &out_pattern,
            s(&sbatch),
            s(data.path()),
            s(&out),
        ];
        args.extend(extra.iter().copied());
        let (code, jid, err) = slurm(&conf, 300, &args);
        assert_eq!(code, 0, "sbatch of the {what} array failed: {err}");
        let jid = jid.trim().split(';').next().unwrap().to_string();
        let dependency = format!("--dependency=afterok:{jid}");
        let (code, _, err) = slurm(
            &conf,
            300,
            &[
                "sbatch",
                "--wait",
                &dependency,
                &merge_out,
                s(&script("merge.sbatch")),
                s(&out),
            ],
        );
        assert_eq!(code, 0, "the {what} merge failed: {err}\n{}", log_text());
        let text = log_text();
        for i in 0..3 {
            assert!(
                text.contains(&format!("shard {i}/3")),
                "{what} task {i} did not run shard {i}/3:\n{text}"
            );
        }
        let mut a = common::tree_bytes(&out);
        a.retain(|k, _| !k.contains(".shard-"));
        let b = common::tree_bytes(&whole);
        assert_eq!(a.keys().collect::<Vec<_>>(), b.keys().collect::<Vec<_>>());
        assert!(a == b, "the merged {what} differs from the unsharded run");
    }
}

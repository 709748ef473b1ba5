//! Golden outputs: every file that `synth`, `convert`, `split` and `mix` write on the fixtures, by
//! sha256, against `tests/golden/outputs.sha256` (committed). A refactoring that changes no result
//! keeps every hash; a deliberate change of an output regenerates the file with
//! `LASERMIX_BLESS=1 cargo test --release --test golden` and says why in its commit.
//!
//! The commands run in a temporary folder on relative paths, so that no absolute path of the
//! machine enters an output.

mod common;
use common::{copy_tree, fixture, tree_bytes};
use std::collections::BTreeMap;
use std::path::Path;

fn sha256(b: &[u8]) -> String {
    use sha2::Digest;
    sha2::Sha256::digest(b)
        .iter()
        .map(|x| format!("{x:02x}"))
        .collect()
}

/// Runs the binary in `cwd`; the command must succeed.
fn run_in(cwd: &Path, args: &[&str]) {
    let out = common::lasermix()
        .current_dir(cwd)
        .args(args)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "lasermix {args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
}

/// Every output of the pipeline on the fixtures and on freshly generated data.
fn outputs() -> BTreeMap<String, String> {
    let t = tempfile::tempdir().unwrap();
    let d = t.path();
    for f in ["semantickitti-tiny", "scribblekitti-tiny", "nuscenes-tiny"] {
        copy_tree(&fixture(f), &d.join("in").join(f));
    }
    let mut cmds: Vec<Vec<&str>> = vec![
        // synth: both sensors, small
        vec![
            "synth",
            "--out",
            "out/synth-kitti",
            "--sequences",
            "1",
            "--scans-per-sequence",
            "2",
            "--columns",
            "256",
            "--seed",
            "7",
        ],
        vec![
            "synth",
            "--out",
            "out/synth-nus",
            "--dataset",
            "nuscenes",
            "--sequences",
            "1",
            "--scans-per-sequence",
            "2",
            "--columns",
            "256",
            "--seed",
            "7",
        ],
        vec![
            "synth",
            "--out",
            "out/synth-scribble",
            "--dataset",
            "scribblekitti",
            "--sequences",
            "1",
            "--scans-per-sequence",
            "2",
            "--columns",
            "256",
            "--seed",
            "7",
        ],
        // convert: presets of each kind, the options that change bytes, previews
        vec![
            "convert",
            "in/semantickitti-tiny",
            "--out",
            "out/cache-kitti",
            "--preview",
            "1",
            "--quiet",
        ],
        vec![
            "convert",
            "in/scribblekitti-tiny",
            "--out",
            "out/cache-scribble",
            "--quiet",
        ],
        vec![
            "convert",
            "in/nuscenes-tiny",
            "--out",
            "out/cache-nus",
            "--preview",
            "1",
            "--quiet",
        ],
        vec![
            "convert",
            "in/semantickitti-tiny",
            "--out",
            "out/cache-opts",
            "--range",
            "32x512",
            "--fov",
            "5,-20",
            "--voxel",
            "480,360,32",
            "--vote-ignore",
            "--mmdet3d-labels",
            "--quiet",
        ],
        vec![
            "convert",
            "in/semantickitti-tiny",
            "--out",
            "out/cache-shards",
            "--shard",
            "0/2",
            "--quiet",
        ],
        vec![
            "convert",
            "in/semantickitti-tiny",
            "--out",
            "out/cache-shards",
            "--shard",
            "1/2",
            "--quiet",
        ],
        vec!["merge", "out/cache-shards"],
        // split: both kinds, every format
        vec![
            "split",
            "uniform",
            "in/semantickitti-tiny",
            "--out",
            "out/split-ids",
            "--ratios",
            "10,50",
            "--subset",
            "all",
        ],
        vec![
            "split",
            "uniform",
            "in/semantickitti-tiny",
            "--out",
            "out/split-lasermix",
            "--ratios",
            "50",
            "--subset",
            "all",
            "--format",
            "lasermix",
        ],
        vec![
            "split",
            "uniform",
            "in/semantickitti-tiny",
            "--out",
            "out/split-mmdet3d",
            "--ratios",
            "50",
            "--subset",
            "all",
            "--format",
            "mmdet3d",
        ],
        vec![
            "split",
            "sequential",
            "in/nuscenes-tiny",
            "--out",
            "out/split-seq-nus",
            "--ratios",
            "50",
            "--subset",
            "all",
            "--blocks",
            "1",
        ],
        vec![
            "split",
            "uniform",
            "in/nuscenes-tiny",
            "--out",
            "out/split-nus-lasermix",
            "--ratios",
            "50",
            "--subset",
            "all",
            "--format",
            "lasermix",
        ],
        vec![
            "split",
            "uniform",
            "in/nuscenes-tiny",
            "--out",
            "out/split-nus",
            "--ratios",
            "50",
            "--subset",
            "all",
        ],
        // mix: --cache, every strategy on KITTI, labeled/unlabeled lists on nuScenes
        vec![
            "mix",
            "--cache",
            "out/cache-kitti",
            "--out",
            "out/mix-cache",
            "--pairs",
            "pairs.txt",
        ],
        vec![
            "mix",
            "in/nuscenes-tiny",
            "--out",
            "out/mix-nus",
            "--labeled",
            "out/split-nus/nuscenes_50pct.txt",
            "--unlabeled",
            "out/split-nus/nuscenes_50pct_unlabeled.txt",
        ],
    ];
    let strategies = [
        "lasermix",
        "lasermix-grid",
        "cutmix",
        "cutout",
        "mixup",
        "mix3d",
        "polarmix",
    ];
    let outs: Vec<String> = strategies.iter().map(|s| format!("out/mix-{s}")).collect();
    for (s, o) in strategies.iter().zip(&outs) {
        cmds.push(vec![
            "mix",
            "in/semantickitti-tiny",
            "--out",
            o,
            "--pairs",
            "pairs.txt",
            "--strategy",
            s,
            "--preview",
            "1",
        ]);
    }
    std::fs::write(
        d.join("pairs.txt"),
        "00/000000 01/000001\n00/000002 01/000000 3\n",
    )
    .unwrap();
    for c in &cmds {
        run_in(d, c);
    }
    tree_bytes(&d.join("out"))
        .into_iter()
        .filter(|(k, _)| !machine_local(k))
        .map(|(k, v)| (k, sha256(&v)))
        .collect()
}

/// The files of a cache that are no output: the writers' lock files and each scan's source stamps
/// (modification times, which differ on every fresh copy of the fixtures); docs/cache-format.md.
fn machine_local(rel: &str) -> bool {
    let name = rel.rsplit('/').next().unwrap_or(rel);
    lasermix::output::lock::is_lock_file(name) || name == lasermix::output::cache::files::SOURCES
}

#[test]
fn every_output_on_the_fixtures_keeps_its_bytes() {
    let got = outputs();
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/golden/outputs.sha256");
    let text: String = got.iter().map(|(k, v)| format!("{v}  {k}\n")).collect();
    if std::env::var_os("LASERMIX_BLESS").is_some() {
        std::fs::create_dir_all(path.parent().unwrap()).unwrap();
        std::fs::write(&path, &text).unwrap();
        return;
    }
    let want_text = std::fs::read_to_string(&path)
        .expect("tests/golden/outputs.sha256 (LASERMIX_BLESS=1 writes it)");
    let want: BTreeMap<String, String> = want_text
        .lines()
        .filter_map(|l| l.split_once("  "))
        .map(|(h, k)| (k.to_string(), h.to_string()))
        .collect();
    let changed: Vec<&String> = want
        .keys()
        .chain(got.keys())
        .filter(|k| want.get(*k) != got.get(*k))
        .collect();
    assert!(
        changed.is_empty(),
        "{} outputs differ from tests/golden/outputs.sha256 (first: {:?})",
        changed.len(),
        &changed[..changed.len().min(10)]
    );
    assert!(got.len() > 100, "the pipeline wrote {} files", got.len());
}

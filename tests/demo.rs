//! The README's first command: `lasermix demo` runs the pipeline on generated data.

mod common;

#[test]
fn demo_runs_the_pipeline_on_generated_data() {
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("demo");
    let (code, stdout, err) = common::run(&[
        "demo",
        "--out",
        out.to_str().unwrap(),
        "--scans-per-sequence",
        "5",
    ]);
    assert_eq!(code, 0, "{err}");
    for step in ["1. synth", "2. info", "3. convert", "4. split", "5. mix"] {
        assert!(stdout.contains(step), "{stdout}");
    }
    assert!(out.join("cache/manifest.json").is_file());
    assert!(out.join("cache/scans/00/000000/range.npy").is_file());
    assert!(out.join("cache/preview/00_000000_label.png").is_file());
    assert!(out.join("splits/semantickitti_10pct.txt").is_file());
    assert!(out.join("mix/preview/000000_source.png").is_file());
    let v = common::json(&["info", out.join("mix").to_str().unwrap(), "--json"]);
    assert_eq!(v["scans"], 16, "8 pairs × 2 outputs");
}

/// Two demos in one working directory would replace each other's data midway: the second is
/// refused (exit 2) while the first holds the directory, and nothing of the first is touched.
#[test]
fn a_second_demo_in_the_same_directory_waits_for_the_first() {
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("demo");
    let held =
        lasermix::output::folder::lock_out(&out, None, &lasermix::output::lock::DEMO).unwrap();
    let (code, stdout, err) = common::run(&[
        "demo",
        "--out",
        out.to_str().unwrap(),
        "--scans-per-sequence",
        "5",
    ]);
    assert_eq!(code, 2, "{stdout}{err}");
    assert!(
        err.contains("another lasermix demo") && err.contains("choose another --out"),
        "{err}"
    );
    assert!(
        !out.join("semantickitti").exists(),
        "the refused demo wrote data"
    );
    drop(held);
    let (code, _, err) = common::run(&[
        "demo",
        "--out",
        out.to_str().unwrap(),
        "--scans-per-sequence",
        "5",
    ]);
    assert_eq!(code, 0, "{err}");
}

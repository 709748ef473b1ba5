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

//! Reads never follow links out of the folder they were given: a prediction file or folder, and a
//! cache's arrays, that lead elsewhere are refused naming the link (a prediction file only until
//! `--follow-symlinks`, as a dataset's files), so that a crafted folder cannot read any file of
//! the machine into the outputs.

mod common;
use common::{run, s};
use lasermix::core::kind::Kind;

#[test]
fn a_prediction_file_linked_out_of_its_folder_is_refused_unless_followed() {
    let data = common::synth(Kind::SemanticKitti, 1, 2, Some(64), 5);
    let d = tempfile::tempdir().unwrap();
    let preds = d.path().join("preds");
    common::predictions::predictions(data.path(), &preds);
    // scan 00/000001's prediction file moved out of the folder, a link left in its place
    let inside = preds.join("sequences/00/predictions/000001.label");
    let outside = d.path().join("elsewhere.label");
    std::fs::rename(&inside, &outside).unwrap();
    std::os::unix::fs::symlink(&outside, &inside).unwrap();
    let args = [
        "eval",
        s(data.path()),
        "--predictions",
        s(&preds),
        "--subset",
        "all",
    ];
    let (code, _, err) = run(&args);
    // before: read through the link, exit 0
    assert_eq!(code, 1, "{err}");
    assert!(
        err.contains("000001.label") && err.contains("leads outside the prediction folder"),
        "{err}"
    );
    let mut followed = args.to_vec();
    followed.push("--follow-symlinks");
    let (code, _, err) = run(&followed);
    assert_eq!(code, 0, "{err}");
}

#[test]
fn a_cache_array_linked_out_of_the_cache_is_refused() {
    let data = common::synth(Kind::SemanticKitti, 1, 2, Some(64), 5);
    let d = tempfile::tempdir().unwrap();
    let cache = d.path().join("cache");
    let (code, _, err) = run(&["convert", s(data.path()), "--out", s(&cache), "--quiet"]);
    assert_eq!(code, 0, "{err}");
    let inside = cache.join("scans/00/000001/point_pixel.npy");
    let outside = d.path().join("elsewhere.npy");
    std::fs::rename(&inside, &outside).unwrap();
    std::os::unix::fs::symlink(&outside, &inside).unwrap();
    let out = d.path().join("stats");
    let (code, _, err) = run(&["stats", s(&cache), "--out", s(&out), "--quiet"]);
    // before: read through the link, exit 0
    assert_ne!(code, 0, "{err}");
    // refused as a link (the completeness check sees it first) or as lying outside the cache
    assert!(
        err.contains("point_pixel.npy")
            && (err.contains("lies outside the cache") || err.contains("is a symbolic link")),
        "{err}"
    );
}

#[test]
fn a_scan_folder_linked_out_of_the_cache_is_never_taken_as_complete() {
    let data = common::synth(Kind::SemanticKitti, 1, 2, Some(64), 5);
    let d = tempfile::tempdir().unwrap();
    let cache = d.path().join("cache");
    let convert = || run(&["convert", s(data.path()), "--out", s(&cache), "--quiet"]);
    let (code, _, err) = convert();
    assert_eq!(code, 0, "{err}");
    // scan 00/000001's complete folder moved elsewhere, a link left in its place
    let inside = cache.join("scans/00/000001");
    let outside = d.path().join("elsewhere");
    std::fs::rename(&inside, &outside).unwrap();
    std::os::unix::fs::symlink(&outside, &inside).unwrap();
    // before: skipped as complete, exit 0, the manifest pointing through the link
    let (code, _, err) = convert();
    assert_eq!(code, 1, "{err}");
    assert!(err.contains("000001"), "{err}");
    assert!(
        outside.join("meta.json").is_file(),
        "nothing outside the cache is touched"
    );
}

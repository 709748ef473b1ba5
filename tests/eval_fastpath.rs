//! `lasermix eval --predictions` on SemanticKITTI layouts counts most scans through a fast path
//! (src/eval/fastscore.rs) and leaves the rest to the general one; `--by-distance` takes every
//! scan through the general path. Both must give the same matrix, scores and failures, on good
//! scans and on each kind of bad one (an unknown predicted id, a short prediction file, an
//! unknown ground-truth id, a missing prediction file). The point values are not needed without
//! `--by-distance`, and not read, as semantic-kitti-api's evaluate_semantics.py never reads
//! them: a non-finite point fails its scan only where they are (`--by-distance`, or
//! `--drop-invalid`, which changes the count).

mod common;

fn eval(data: &std::path::Path, pred: &std::path::Path, by_distance: bool) -> serde_json::Value {
    eval_with(
        data,
        pred,
        if by_distance { &["--by-distance"] } else { &[] },
    )
}

fn eval_with(data: &std::path::Path, pred: &std::path::Path, more: &[&str]) -> serde_json::Value {
    let mut args = vec![
        "eval",
        common::s(data),
        "--predictions",
        common::s(pred),
        "--subset",
        "all",
        "--json",
        "--quiet",
    ];
    args.extend_from_slice(more);
    let (code, stdout, err) = common::run(&args);
    assert_eq!(code, 1, "some scans are bad: {err}");
    serde_json::from_str(&stdout).unwrap()
}

#[test]
fn fast_and_general_paths_agree_on_good_and_bad_scans() {
    let data = common::synth(lasermix::core::kind::Kind::SemanticKitti, 1, 8, Some(64), 9);
    let out = tempfile::tempdir().unwrap();
    let ds = lasermix::input::dataset::Dataset::open(data.path(), &Default::default()).unwrap();
    let dir = out.path().join("sequences/00/predictions");
    std::fs::create_dir_all(&dir).unwrap();
    let u32s = |b: &[u8]| -> Vec<u32> {
        b.chunks_exact(4)
            .map(|c| u32::from_le_bytes(c.try_into().unwrap()))
            .collect()
    };
    let bytes = |v: &[u32]| -> Vec<u8> { v.iter().flat_map(|x| x.to_le_bytes()).collect() };
    for (k, s) in ds.scans.iter().enumerate() {
        let lp = s.labels.as_ref().unwrap();
        let mut pred = u32s(&std::fs::read(lp).unwrap());
        // wrong predictions of known ids (car, road, vegetation), instance bits kept
        let ids = [10u32, 40, 70];
        for (i, p) in pred.iter_mut().enumerate() {
            if i % 5 == k % 5 {
                *p = (*p & !0xFFFF) | ids[(i + k) % 3];
            }
        }
        match k {
            // an id the learning map does not know
            1 => pred[17] = 7777,
            // one label short
            2 => {
                pred.pop();
            }
            // an unknown ground-truth id
            4 => {
                let mut gt = u32s(&std::fs::read(lp).unwrap());
                gt[3] = 7777;
                std::fs::write(lp, bytes(&gt)).unwrap();
            }
            _ => {}
        }
        // 000005 has no prediction file
        if k != 5 {
            std::fs::write(dir.join(format!("{k:06}.label")), bytes(&pred)).unwrap();
        }
    }
    let fast = eval(data.path(), out.path(), false);
    let general = eval(data.path(), out.path(), true);
    assert_eq!(fast["scans"], 4, "{fast}");
    for key in [
        "failed",
        "confusion",
        "iou",
        "miou",
        "accuracy",
        "points",
        "scans",
    ] {
        assert_eq!(fast[key], general[key], "{key}");
    }
    let failed: Vec<String> = fast["failed"]
        .as_array()
        .unwrap()
        .iter()
        .map(|f| f.to_string())
        .collect();
    assert_eq!(failed.len(), 4, "{failed:?}");
    for (id, what) in [
        ("00/000001", "7777"),
        ("00/000004", "7777"),
        ("00/000005", "no prediction file"),
    ] {
        assert!(
            failed.iter().any(|f| f.contains(id) && f.contains(what)),
            "{id} {what}: {failed:?}"
        );
    }
    // the wrong predictions count: accuracy is well below 1
    assert!(fast["accuracy"].as_f64().unwrap() < 0.95, "{fast}");
}

#[test]
fn a_non_finite_point_fails_its_scan_only_where_the_points_are_read() {
    let data = common::synth(lasermix::core::kind::Kind::SemanticKitti, 1, 3, Some(64), 9);
    let out = tempfile::tempdir().unwrap();
    let ds = lasermix::input::dataset::Dataset::open(data.path(), &Default::default()).unwrap();
    let dir = out.path().join("sequences/00/predictions");
    std::fs::create_dir_all(&dir).unwrap();
    for (k, s) in ds.scans.iter().enumerate() {
        // perfect predictions: the labels themselves
        std::fs::copy(
            s.labels.as_ref().unwrap(),
            dir.join(format!("{k:06}.label")),
        )
        .unwrap();
    }
    let bin = match &ds.scans[1].points {
        lasermix::input::dataset::Points::KittiBin(p) => p.clone(),
        _ => unreachable!(),
    };
    let mut b = std::fs::read(&bin).unwrap();
    b[16 * 3 + 4..16 * 3 + 8].copy_from_slice(&f32::NAN.to_le_bytes());
    std::fs::write(&bin, b).unwrap();
    // scoring alone: the labels and predictions of all 3 scans, as evaluate_semantics.py
    let (code, stdout, err) = common::run(&[
        "eval",
        common::s(data.path()),
        "--predictions",
        common::s(out.path()),
        "--subset",
        "all",
        "--json",
        "--quiet",
    ]);
    assert_eq!(code, 0, "{err}");
    let all: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    assert_eq!(all["scans"], 3, "{all}");
    assert_eq!(all["accuracy"], 1.0, "{all}");
    // the points are read: the scan with the NaN fails, naming its point file
    let some = eval_with(data.path(), out.path(), &["--by-distance"]);
    assert_eq!(some["scans"], 2, "{some}");
    let failed = some["failed"].to_string();
    assert!(
        failed.contains("00/000001") && failed.contains("000001.bin"),
        "{failed}"
    );
    // --drop-invalid: a prediction file holds every point of the .bin (as eval
    // --write-predictions writes it), and the points kept are scored: all 3 scans, one point
    // fewer than scoring alone, still perfect
    let (code, stdout, err) = common::run(&[
        "eval",
        common::s(data.path()),
        "--predictions",
        common::s(out.path()),
        "--subset",
        "all",
        "--json",
        "--quiet",
        "--drop-invalid",
    ]);
    assert_eq!(code, 0, "{err}");
    let dropped: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    assert_eq!(dropped["scans"], 3, "{dropped}");
    assert_eq!(
        dropped["points"].as_u64().unwrap() + 1,
        all["points"].as_u64().unwrap(),
        "{dropped}"
    );
    assert_eq!(dropped["accuracy"], 1.0, "{dropped}");
    // the point left out is counted and warned of (it was not: trial of 2026-12-24)
    assert_eq!(dropped["dropped_points"], 1, "{dropped}");
    assert!(
        err.contains("1 points of the scans' files were dropped on loading and are not scored"),
        "{err}"
    );
    assert!(all.get("dropped_points").is_none(), "{all}");
}

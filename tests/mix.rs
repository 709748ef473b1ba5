//! `lasermix mix`: LaserMix's defining properties on the real scan and a rotated copy, each
//! baseline's defining property, determinism across thread counts, and the range-view variant.

mod common;
use common::{run, s};
use lasermix::core::scan::Scan;
use lasermix::geometry::areas;
use lasermix::input::formats::kitti;
use lasermix::mix::{baselines, lasermix as lm};
use std::collections::HashMap;
use std::path::Path;

type Key = (u32, u32, u32, u32, u32);

fn key(s: &Scan, i: usize) -> Key {
    let l = s.labels.as_ref().map_or(0, |l| l[i]);
    (
        s.x[i].to_bits(),
        s.y[i].to_bits(),
        s.z[i].to_bits(),
        s.intensity[i].to_bits(),
        l,
    )
}

fn multiset(scans: &[&Scan]) -> HashMap<Key, usize> {
    let mut m = HashMap::new();
    for s in scans {
        for i in 0..s.len() {
            *m.entry(key(s, i)).or_insert(0) += 1;
        }
    }
    m
}

fn read(dir: &Path, id: &str) -> Scan {
    let mut s = kitti::read_bin(&dir.join(format!("sequences/00/velodyne/{id}.bin"))).unwrap();
    s.labels = Some(
        kitti::read_label(
            &dir.join(format!("sequences/00/labels/{id}.label")),
            s.len(),
        )
        .unwrap(),
    );
    s
}

/// The real scan as 00/000000 and the same scan turned 90° about z as 00/000001.
fn real_pair() -> Option<(tempfile::TempDir, Scan, Scan)> {
    let bin = common::shared("semantickitti/sequences/00/velodyne/000000.bin")?;
    let label = common::shared("semantickitti/sequences/00/labels/000000.label")?;
    let mut a = kitti::read_bin(&bin).unwrap();
    a.labels = Some(kitti::read_label(&label, a.len()).unwrap());
    let mut b = a.clone();
    b.x = a.y.iter().map(|v| -v).collect();
    b.y = a.x.clone();
    let d = tempfile::tempdir().unwrap();
    for (f, s) in [("000000", &a), ("000001", &b)] {
        kitti::write_bin(&d.path().join(format!("sequences/00/velodyne/{f}.bin")), s).unwrap();
        kitti::write_label(
            &d.path().join(format!("sequences/00/labels/{f}.label")),
            s.labels.as_ref().unwrap(),
        )
        .unwrap();
    }
    std::fs::write(d.path().join("pairs.txt"), "00/000000 00/000001 4\n").unwrap();
    Some((d, a, b))
}

/// The exact area rule of the reference: f32 pitch, clamped, area i = (b[i+1], b[i]].
fn exact_area(x: f32, y: f32, z: f32, bounds_deg: &[f64]) -> usize {
    let rad: Vec<f32> = bounds_deg
        .iter()
        .map(|b| (b / 180.0 * std::f64::consts::PI) as f32)
        .collect();
    let (lo, hi) = (
        (-25f64 / 180.0 * std::f64::consts::PI + 1e-5) as f32,
        (3f64 / 180.0 * std::f64::consts::PI - 1e-5) as f32,
    );
    let p = areas::pitch_f32(x, y, z, lo, hi);
    (0..bounds_deg.len() - 1)
        .find(|&i| p > rad[i + 1] && p <= rad[i])
        .expect("every point in an area")
}

#[test]
fn lasermix_on_the_real_scan_and_its_rotation() {
    let Some((d, a, b)) = real_pair() else { return };
    // the output lies outside the dataset root (one inside it is refused)
    let o = tempfile::tempdir().unwrap();
    let out = o.path().join("out");
    let (code, _, err) = run(&[
        "mix",
        s(d.path()),
        "--pairs",
        s(&d.path().join("pairs.txt")),
        "--out",
        s(&out),
    ]);
    assert_eq!(code, 0, "{err}");
    let rec: Vec<serde_json::Value> = std::fs::read_to_string(out.join("mix.jsonl"))
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(rec.len(), 2);
    let bounds: Vec<f64> = rec[0]["bounds_deg"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect();
    assert_eq!(bounds, vec![3.0, -4.0, -11.0, -18.0, -25.0]);
    assert_eq!(rec[0]["n"], 4);
    let (o1, o2) = (read(&out, "000000"), read(&out, "000001"));
    assert_eq!(o1.len() + o2.len(), a.len() + b.len());
    assert_eq!(
        multiset(&[&o1, &o2]),
        multiset(&[&a, &b]),
        "out1 ∪ out2 = A ∪ B"
    );
    // every output point lies in an area of the right source: output 1 even areas from A, odd from B
    for (out_scan, even_from_a) in [(&o1, true), (&o2, false)] {
        let (mut from_a, mut from_b) = (multiset(&[&a]), multiset(&[&b]));
        let mut last_area = 0;
        for i in 0..out_scan.len() {
            let area = exact_area(out_scan.x[i], out_scan.y[i], out_scan.z[i], &bounds);
            assert!(area >= last_area, "output is area after area");
            last_area = area;
            let src = if area.is_multiple_of(2) == even_from_a {
                &mut from_a
            } else {
                &mut from_b
            };
            let k = key(out_scan, i);
            let c = src
                .get_mut(&k)
                .unwrap_or_else(|| panic!("point {i} (area {area}) is not from the right source"));
            assert!(*c > 0);
            *c -= 1;
        }
    }
    assert_eq!(
        rec[0]["from_a"].as_u64().unwrap() + rec[0]["from_b"].as_u64().unwrap(),
        o1.len() as u64
    );
}

#[test]
fn a_point_at_minus_45_degrees_lands_in_the_bottom_area_from_b_in_output_1() {
    let mut a = Scan {
        x: vec![10.0, 5.0],
        y: vec![0.0, 0.0],
        z: vec![-10.0, 0.0],
        intensity: vec![0.1, 0.1],
        labels: Some(vec![40, 40]),
        ..Default::default()
    };
    let mut b = a.clone();
    b.intensity = vec![0.9, 0.9];
    b.labels = Some(vec![48, 48]);
    assert_eq!(
        areas::areas(&a, 4, areas::PitchRange::SEMANTICKITTI),
        vec![3, 0]
    );
    let (p1, p2) = lm::lasermix(&a, &b, 4, areas::PitchRange::SEMANTICKITTI);
    let o1 = p1.gather(&a, &b);
    let o2 = p2.gather(&a, &b);
    // output 1: area 0 from A (the (5, 0, 0) point), area 3 from B (the (10, 0, -10) point)
    assert_eq!(
        (o1.x.clone(), o1.intensity.clone()),
        (vec![5.0, 10.0], vec![0.1, 0.9])
    );
    assert_eq!(
        (o2.x.clone(), o2.intensity.clone()),
        (vec![5.0, 10.0], vec![0.9, 0.1])
    );
    a.z[0] = -1000.0;
    b.z[0] = 1000.0;
    assert_eq!(
        areas::areas(&a, 4, areas::PitchRange::SEMANTICKITTI)[0],
        3,
        "beyond the range: joins the bottom area"
    );
    assert_eq!(
        areas::areas(&b, 4, areas::PitchRange::SEMANTICKITTI)[0],
        0,
        "beyond the range: joins the top area"
    );
}

fn tiny_pair() -> (Scan, Scan) {
    let ds = lasermix::input::dataset::Dataset::open(
        &common::fixture("semantickitti-tiny"),
        &Default::default(),
    )
    .unwrap();
    let a = ds.load(&ds.scans[0], Default::default()).unwrap().scan;
    let b = ds.load(&ds.scans[4], Default::default()).unwrap().scan;
    (a, b)
}

#[test]
fn lasermix_grid_alternates_like_a_checkerboard() {
    let (a, b) = tiny_pair();
    let (n, sectors) = (3, 4);
    let (p1, p2) = lm::lasermix_grid(&a, &b, n, sectors, areas::PitchRange::SEMANTICKITTI);
    let (aa, ab) = (
        areas::areas(&a, n, areas::PitchRange::SEMANTICKITTI),
        areas::areas(&b, n, areas::PitchRange::SEMANTICKITTI),
    );
    let (sa, sb) = (areas::sectors(&a, sectors), areas::sectors(&b, sectors));
    for (p, first_from_a) in [(&p1, true), (&p2, false)] {
        for (from_b, i) in p.iter() {
            let (area, sector) = if from_b {
                (ab[i], sb[i])
            } else {
                (aa[i], sa[i])
            };
            let even = (area as usize + sector as usize).is_multiple_of(2);
            assert_eq!(!from_b, even == first_from_a, "cell ({sector}, {area})");
        }
    }
    assert_eq!(p1.len() + p2.len(), a.len() + b.len());
    let (a1, b1) = p1.counts();
    let (a2, b2) = p2.counts();
    assert_eq!((a1 + a2, b1 + b2), (a.len(), b.len()));
}

#[test]
fn cutmix_pastes_the_box_of_b_and_cutout_empties_it() {
    let (a, b) = tiny_pair();
    let spec = lasermix::input::presets::range(lasermix::core::kind::Kind::SemanticKitti);
    let bx = lasermix::mix::range::Rect {
        row0: 10,
        rows: 30,
        col0: 100,
        cols: 800,
    };
    let (ina, inb) = (
        baselines::in_box(&a, &spec, &bx),
        baselines::in_box(&b, &spec, &bx),
    );
    assert!(ina.iter().any(|&v| v) && ina.iter().any(|&v| !v));
    let (p1, p2) = baselines::cutmix(&a, &b, &spec, &bx);
    // output 1: inside the box only B's points, outside it only A's
    for (from_b, i) in p1.iter() {
        if from_b {
            assert!(inb[i], "B point {i} of output 1 lies outside the box");
        } else {
            assert!(!ina[i], "A point {i} of output 1 lies inside the box");
        }
    }
    assert_eq!(
        p1.counts(),
        (
            ina.iter().filter(|v| !**v).count(),
            inb.iter().filter(|v| **v).count()
        )
    );
    assert_eq!(p1.len() + p2.len(), a.len() + b.len());
    let (c1, c2) = baselines::cutout(&a, &b, &spec, &bx);
    assert_eq!(c1.len(), ina.iter().filter(|v| !**v).count());
    assert!(c1.iter().all(|(from_b, i)| !from_b && !ina[i]));
    assert!(c2.iter().all(|(from_b, i)| from_b && !inb[i]));
}

#[test]
fn mixup_partitions_every_point_with_probability_one_half() {
    let (a, b) = tiny_pair();
    let (p1, p2) = baselines::mixup(&a, &b, &mut lasermix::core::rng::Rng::new(9));
    let mut seen_a = vec![0; a.len()];
    let mut seen_b = vec![0; b.len()];
    for p in [&p1, &p2] {
        for (from_b, i) in p.iter() {
            if from_b {
                seen_b[i] += 1
            } else {
                seen_a[i] += 1
            }
        }
    }
    assert!(
        seen_a.iter().chain(&seen_b).all(|&c| c == 1),
        "each point in exactly one output"
    );
    let n = (a.len() + b.len()) as f64;
    let share = p1.len() as f64 / n;
    assert!(
        (share - 0.5).abs() < 4.0 * (0.25 / n).sqrt(),
        "share {share} far from 0.5"
    );
    let (q1, _) = baselines::mixup(&a, &b, &mut lasermix::core::rng::Rng::new(9));
    assert_eq!(p1, q1, "seeded");
}

#[test]
fn mix3d_is_the_union() {
    let (a, b) = tiny_pair();
    let (p1, _) = baselines::mix3d(&a, &b);
    let o = p1.gather(&a, &b);
    assert_eq!(o.len(), a.len() + b.len());
    assert_eq!(&o.x[..a.len()], &a.x[..]);
    assert_eq!(&o.x[a.len()..], &b.x[..]);
}

#[test]
fn jobs_1_and_2_give_identical_bytes() {
    let root = common::fixture("semantickitti-tiny");
    let d = tempfile::tempdir().unwrap();
    std::fs::write(d.path().join("l.txt"), "00/000000\n01/000001\n").unwrap();
    std::fs::write(
        d.path().join("u.txt"),
        "00/000001\n00/000002\n01/000000\n01/000002\n",
    )
    .unwrap();
    for strategy in ["lasermix", "mixup", "polarmix", "cutmix"] {
        let mut trees = Vec::new();
        for jobs in ["1", "2"] {
            let out = d.path().join(format!("{strategy}-{jobs}"));
            let (code, _, err) = run(&[
                "mix",
                s(&root),
                "--labeled",
                s(&d.path().join("l.txt")),
                "--unlabeled",
                s(&d.path().join("u.txt")),
                "--out",
                s(&out),
                "--strategy",
                strategy,
                "--jobs",
                jobs,
                "--preview",
                "1",
            ]);
            assert_eq!(code, 0, "{err}");
            trees.push(common::tree_bytes(&out));
        }
        assert_eq!(
            trees[0].len(),
            8 * 2 + 2 + 4 + 1,
            "{strategy}: 8 outputs × (bin, label), mix.jsonl, labels yaml, previews, the writers' lock"
        );
        assert_eq!(trees[0], trees[1], "{strategy}");
    }
    // unlabeled scans carry the ignore class unless pseudo-labels are given
    let out = d.path().join("lasermix-1");
    let rec: Vec<serde_json::Value> = std::fs::read_to_string(out.join("mix.jsonl"))
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(rec.len(), 8);
    assert_eq!(rec[0]["b"], "00/000001");
    let o1 = read(&out, "000000");
    let bounds: Vec<f64> = rec[0]["bounds_deg"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect();
    let labels = o1.labels.as_ref().unwrap();
    let mut from_b = 0;
    for (i, &label) in labels.iter().enumerate() {
        if exact_area(o1.x[i], o1.y[i], o1.z[i], &bounds) % 2 == 1 {
            from_b += 1;
            assert_eq!(label, 0, "point {i} comes from the unlabeled scan");
        }
    }
    assert_eq!(from_b, rec[0]["from_b"].as_u64().unwrap() as usize);
}

#[test]
fn pseudo_labels_replace_the_unlabeled_scans_labels() {
    let root = common::fixture("semantickitti-tiny");
    let d = tempfile::tempdir().unwrap();
    let pseudo = d.path().join("pseudo");
    let ds = lasermix::input::dataset::Dataset::open(&root, &Default::default()).unwrap();
    let b = ds.load(&ds.scans[1], Default::default()).unwrap().scan;
    kitti::write_label(
        &pseudo.join("sequences/00/predictions/000001.label"),
        &vec![81; b.len()],
    )
    .unwrap();
    std::fs::write(d.path().join("l.txt"), "00/000000\n").unwrap();
    std::fs::write(d.path().join("u.txt"), "00/000001\n").unwrap();
    let out = d.path().join("out");
    let (code, _, err) = run(&[
        "mix",
        s(&root),
        "--labeled",
        s(&d.path().join("l.txt")),
        "--unlabeled",
        s(&d.path().join("u.txt")),
        "--out",
        s(&out),
        "--pseudo-labels",
        s(&pseudo),
        "--strategy",
        "mix3d",
    ]);
    assert_eq!(code, 0, "{err}");
    let o = read(&out, "000000");
    let a_len = o.len() - b.len();
    assert!(o.labels.as_ref().unwrap()[a_len..].iter().all(|&l| l == 81));
    // one unlabeled scan's pseudo-labels missing: its pair fails, reported, non-zero exit
    std::fs::write(d.path().join("u2.txt"), "00/000001\n00/000002\n").unwrap();
    let mix_with = |unlabeled: &str, pseudo: &Path, out: &str| {
        run(&[
            "mix",
            s(&root),
            "--labeled",
            s(&d.path().join("l.txt")),
            "--unlabeled",
            s(&d.path().join(unlabeled)),
            "--out",
            s(&d.path().join(out)),
            "--pseudo-labels",
            s(pseudo),
        ])
    };
    let (code, _, err) = mix_with("u2.txt", &pseudo, "o2");
    assert_eq!(code, 1, "{err}");
    assert!(err.contains("no pseudo-labels for scan 00/000002"), "{err}");
    // a folder with none of them (given too deep: DIR/sequences, or DIR/sequences/00/predictions)
    // is refused up front, naming the DIR meant, as eval's --predictions is (trial of
    // 2026-12-25: every pair failed alike, and OUT was made with an empty mix.jsonl)
    let meant = std::fs::canonicalize(&pseudo).unwrap();
    for deep in ["sequences", "sequences/00/predictions"] {
        let (code, _, err) = mix_with("u.txt", &pseudo.join(deep), "o3");
        assert_eq!(code, 2, "{deep}: {err}");
        assert!(
            err.contains("holds the pseudo-labels of none of the scans")
                && err.contains(&format!("here DIR is {}", meant.display())),
            "{deep}: {err}"
        );
        assert!(!d.path().join("o3").exists(), "{deep}: OUT was made");
    }
}

/// nuScenes pseudo-labels are predictions as `eval --write-predictions` writes them (and the
/// lidarseg challenge holds them): one class byte per point, 1…16, under
/// `DIR/lidarseg/<split>/<token>_lidarseg.bin`. They are read as classes and written as each
/// class's raw id (trial of 2026-12-25: `mix` did not look in that layout, and a `_lidarseg.bin`
/// it did find was read as fine ids, so class 4, car, came out as fine id 4, a construction
/// worker: a pedestrian).
#[test]
fn nuscenes_pseudo_labels_are_read_as_evals_predictions() {
    let root = common::fixture("nuscenes-tiny");
    let ds = lasermix::input::dataset::Dataset::open(&root, &Default::default()).unwrap();
    let (a, b) = (&ds.scans[0], &ds.scans[1]);
    let n_b = ds.load(b, Default::default()).unwrap().scan.len();
    let d = tempfile::tempdir().unwrap();
    let pseudo = d.path().join("pseudo");
    let split = pseudo.join("lidarseg").join(b.subset.name());
    std::fs::create_dir_all(&split).unwrap();
    let file = split.join(format!("{}_lidarseg.bin", b.id));
    std::fs::write(&file, vec![4u8; n_b]).unwrap();
    std::fs::write(d.path().join("l.txt"), format!("{}\n", a.id)).unwrap();
    std::fs::write(d.path().join("u.txt"), format!("{}\n", b.id)).unwrap();
    let mix_into = |out: &str, dir: &Path| {
        run(&[
            "mix",
            s(&root),
            "--labeled",
            s(&d.path().join("l.txt")),
            "--unlabeled",
            s(&d.path().join("u.txt")),
            "--pseudo-labels",
            s(dir),
            "--strategy",
            "mix3d",
            "--out",
            s(&d.path().join(out)),
        ])
    };
    let (code, _, err) = mix_into("out", &pseudo);
    assert_eq!(code, 0, "{err}");
    let car = ds.label_map.learning_map_inv[4];
    assert_eq!((ds.label_map.class_names[4].as_str(), car), ("car", 17));
    let o = read(&d.path().join("out"), "000000");
    let labels = o.labels.unwrap();
    assert!(
        labels[labels.len() - n_b..].iter().all(|&l| l == car),
        "B's points are cars"
    );
    // DIR/lidarseg given: refused, naming the DIR meant
    let (code, _, err) = mix_into("out2", &pseudo.join("lidarseg"));
    assert_eq!(code, 2, "{err}");
    let meant = std::fs::canonicalize(&pseudo).unwrap();
    assert!(
        err.contains(&format!("here DIR is {}", meant.display())),
        "{err}"
    );
    // a 0 (no class) fails the pair, naming the file
    let mut bytes = vec![4u8; n_b];
    bytes[3] = 0;
    std::fs::write(&file, bytes).unwrap();
    let (code, _, err) = mix_into("out3", &pseudo);
    assert_eq!(code, 1, "{err}");
    assert!(err.contains("point 3 is predicted as 0"), "{err}");
}

#[test]
fn nuscenes_mixes_read_back_with_their_own_labels_and_rings() {
    let root = common::fixture("nuscenes-tiny");
    let ds = lasermix::input::dataset::Dataset::open(&root, &Default::default()).unwrap();
    let d = tempfile::tempdir().unwrap();
    std::fs::write(
        d.path().join("pairs.txt"),
        format!("{} {} 3\n", ds.scans[0].id, ds.scans[2].id),
    )
    .unwrap();
    let out = d.path().join("out");
    let (code, _, err) = run(&[
        "mix",
        s(&root),
        "--pairs",
        s(&d.path().join("pairs.txt")),
        "--out",
        s(&out),
    ]);
    assert_eq!(code, 0, "{err}");
    let rec: serde_json::Value = serde_json::from_str(
        std::fs::read_to_string(out.join("mix.jsonl"))
            .unwrap()
            .lines()
            .next()
            .unwrap(),
    )
    .unwrap();
    assert_eq!(rec["bounds_deg"][0], 10.0, "nuScenes preset pitch -30…10");
    let v = common::json(&["info", s(&out), "--json"]);
    assert_eq!(v["scans"], 2);
    assert!(
        v["label_names"]["24"]
            .as_str()
            .unwrap()
            .contains("driveable_surface"),
        "{}",
        v["label_names"]
    );
    let n = v["points"]["min"].as_u64().unwrap() as usize;
    let ring = std::fs::read(out.join("sequences/00/ring/000000.ring")).unwrap();
    assert!(ring.len() / 2 >= n && ring.len().is_multiple_of(2));
}

#[test]
fn range_view_lasermix_swaps_row_bands() {
    let root = common::fixture("semantickitti-tiny");
    let d = tempfile::tempdir().unwrap();
    let cache = d.path().join("cache");
    let (code, _, err) = run(&[
        "convert",
        s(&root),
        "--out",
        s(&cache),
        "--no-voxel",
        "--quiet",
    ]);
    assert_eq!(code, 0, "{err}");
    std::fs::write(d.path().join("pairs.txt"), "00/000000 01/000001 3\n").unwrap();
    let out = d.path().join("out");
    let (code, _, err) = run(&[
        "mix",
        "--cache",
        s(&cache),
        "--pairs",
        s(&d.path().join("pairs.txt")),
        "--out",
        s(&out),
    ]);
    assert_eq!(code, 0, "{err}");
    let a = lasermix::mix::range::read(&lasermix::output::cache::reader::CachedScan::at(
        cache.join("scans/00/000000"),
    ))
    .unwrap();
    let b = lasermix::mix::range::read(&lasermix::output::cache::reader::CachedScan::at(
        cache.join("scans/01/000001"),
    ))
    .unwrap();
    let o1 = lasermix::mix::range::read(&lasermix::output::cache::reader::CachedScan::at(
        out.join("scans/000000"),
    ))
    .unwrap();
    let o2 = lasermix::mix::range::read(&lasermix::output::cache::reader::CachedScan::at(
        out.join("scans/000001"),
    ))
    .unwrap();
    let (h, w) = (64, 2048);
    // bands [0, 21), [21, 42), [42, 64): the middle band from B in output 1
    for row in [0, 20, 21, 41, 42, 63] {
        let from_b = (21..42).contains(&row);
        let (src1, src2) = if from_b { (&b, &a) } else { (&a, &b) };
        for c in 0..5 {
            let s0 = c * h * w + row * w;
            assert_eq!(
                &o1.range[s0..s0 + w],
                &src1.range[s0..s0 + w],
                "row {row} channel {c}"
            );
            assert_eq!(&o2.range[s0..s0 + w], &src2.range[s0..s0 + w]);
        }
        assert_eq!(
            &o1.label.as_ref().unwrap()[row * w..row * w + w],
            &src1.label.as_ref().unwrap()[row * w..row * w + w]
        );
    }
}

//! PolarMix against its reference, mmdet3d's `PolarMix.polar_mix_transform`: every output of
//! `lasermix mix --strategy polarmix` recomputed bit for bit by a numpy port of that transform
//! (tests/polarmix_mmdet3d.py) from the same scans and the same draws, with the swap and the paste
//! happening and not; the transform's rules checked directly on a fixture pair; its options.

mod common;
use common::{run, s};
use lasermix::core::rng::{Rng, Stream};
use lasermix::core::scan::Scan;
use lasermix::mix::polarmix::{polarmix_one, PolarMixParams};
use std::path::Path;
use std::process::Command;

fn numpy_or_skip() -> bool {
    common::numpy_or_skip("the PolarMix port is not run")
}

fn mix(root: &Path, out: &Path, pairs: &Path, extra: &[&str]) {
    let mut args = vec![
        "mix",
        s(root),
        "--out",
        s(out),
        "--pairs",
        s(pairs),
        "--strategy",
        "polarmix",
        "--quiet",
    ];
    args.extend(extra);
    let (code, _, err) = run(&args);
    assert_eq!(code, 0, "lasermix {args:?}: {err}");
}

/// Runs the numpy port on a mix output made with these parameters; returns its summary.
fn port(root: &Path, out: &Path, params: [&str; 4]) -> serde_json::Value {
    let [swap, paste, classes, seed] = params;
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/polarmix_mmdet3d.py");
    let o = Command::new(common::python())
        .arg(&script)
        .args([s(root), s(out), "--swap-ratio", swap, "--seed", seed])
        .args(["--rotate-paste-ratio", paste, "--classes", classes])
        .output()
        .expect("python runs");
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(
        o.status.success(),
        "the mmdet3d port disagrees ({}):\n{stdout}\n{}",
        o.status,
        String::from_utf8_lossy(&o.stderr)
    );
    serde_json::from_str(&stdout).unwrap()
}

#[test]
fn every_output_is_mmdet3d_polarmix_bit_for_bit() {
    if !numpy_or_skip() {
        return;
    }
    let ds = common::synth(
        lasermix::core::kind::Kind::SemanticKitti,
        1,
        8,
        Some(256),
        11,
    );
    let root = ds.path();
    let d = tempfile::tempdir().unwrap();
    let pairs = d.path().join("pairs.txt");
    let lines: String = (0..8)
        .map(|k| format!("00/{:06} 00/{:06}\n", k, (k * 3 + 1) % 8))
        .collect();
    std::fs::write(&pairs, lines).unwrap();
    let kitti = "1,2,3,4,5,6,7,8";
    // the flags, and the parameters the port gets: mmdet3d's defaults (0.5, 1.0) unless given
    let cases: [(&[&str], [&str; 4]); 5] = [
        (&[], ["0.5", "1.0", kitti, "1205"]),
        (
            &["--swap-ratio", "1", "--rotate-paste-ratio", "0"],
            ["1", "0", kitti, "1205"],
        ),
        (
            &[
                "--swap-ratio",
                "0",
                "--rotate-paste-ratio",
                "0.5",
                "--polarmix-classes",
                "6,1,5",
            ],
            ["0", "0.5", "6,1,5", "1205"],
        ),
        (
            &["--swap-ratio", "0.5", "--rotate-paste-ratio", "0.5"],
            ["0.5", "0.5", kitti, "1205"],
        ),
        (&["--seed", "7", "--jobs", "1"], ["0.5", "1.0", kitti, "7"]),
    ];
    for (k, (flags, params)) in cases.iter().enumerate() {
        let out = d.path().join(format!("out{k}"));
        mix(root, &out, &pairs, flags);
        let sum = port(root, &out, *params);
        let n = |key: &str| sum[key].as_u64().unwrap();
        assert_eq!(n("outputs"), 16, "{flags:?}: {sum}");
        match k {
            0 | 4 => {
                assert!(n("swapped") > 0 && n("not_swapped") > 0, "{flags:?}: {sum}");
                assert_eq!(n("pasted"), 16, "{flags:?}: {sum}");
            }
            1 => assert!(n("swapped") == 16 && n("pasted") == 0, "{sum}"),
            2 => assert!(
                n("swapped") == 0 && n("pasted") > 0 && n("not_pasted") > 0,
                "{sum}"
            ),
            _ => assert!(
                n("swapped") > 0 && n("not_swapped") > 0 && n("pasted") > 0 && n("not_pasted") > 0,
                "{sum}"
            ),
        }
        if n("pasted") > 0 {
            // instance classes are present, so the pasted copies are really compared
            assert!(n("instance_points") > 0, "{flags:?}: {sum}");
        }
    }
}

fn fixture_pair() -> (Scan, Scan) {
    let ds = lasermix::input::dataset::Dataset::open(
        &common::fixture("semantickitti-tiny"),
        &Default::default(),
    )
    .unwrap();
    let a = ds.load(&ds.scans[0], Default::default()).unwrap().scan;
    let b = ds.load(&ds.scans[4], Default::default()).unwrap().scan;
    (a, b)
}

fn class_of(raw: u32) -> Option<u8> {
    lasermix::input::labels::LabelMap::semantickitti().class_of(lasermix::core::scan::semantic(raw))
}

fn yaw(s: &Scan, i: usize) -> f32 {
    -lasermix::geometry::angles::azimuth(s.x[i], s.y[i])
}

/// The rules without Python: the draws are the pair stream's numbers in mmdet3d's order (u only
/// when swapping, u₁ and u₂ only when pasting); A keeps yaw ≤ start or ≥ end, B gives the open
/// half plane between; B's instance points follow class by class in the order given, then two
/// copies rotated about z (same z, radius, label and intensity).
#[test]
fn the_rules_of_the_reference_on_a_fixture_pair() {
    let (a, b) = fixture_pair();
    let classes = vec![6, 1];
    for (swap, paste) in [(1.0, 1.0), (0.0, 0.0), (1.0, 0.0), (0.0, 1.0)] {
        let p = PolarMixParams {
            swap_ratio: swap,
            rotate_paste_ratio: paste,
            instance_classes: classes.clone(),
        };
        let mut rng = Rng::derive(3, Stream::MixPair, 0);
        let (out, picks, rec) = polarmix_one(&a, &b, &p, &class_of, &mut rng, true);
        let mut fresh = Rng::derive(3, Stream::MixPair, 0);
        let expect: Vec<f64> = (0..rec.draws.len()).map(|_| fresh.f64()).collect();
        assert_eq!(rec.draws, expect, "the pair's stream, in order");
        assert_eq!(
            rec.draws.len(),
            2 + swap as usize + 2 * paste as usize,
            "{rec:?}"
        );
        assert_eq!((rec.swapped, rec.pasted), (swap == 1.0, paste == 1.0));
        let kept: Vec<(bool, usize)> = picks.iter().collect();
        let mut k = 0;
        if rec.swapped {
            let u = rec.draws[1];
            assert_eq!(rec.u, Some(u));
            let start = (u - 1.0) * std::f64::consts::PI;
            let (s0, e0) = (start as f32, (start + std::f64::consts::PI) as f32);
            let keep_a: Vec<usize> = (0..a.len())
                .filter(|&i| yaw(&a, i) <= s0 || yaw(&a, i) >= e0)
                .collect();
            let from_b: Vec<usize> = (0..b.len())
                .filter(|&i| s0 < yaw(&b, i) && yaw(&b, i) < e0)
                .collect();
            assert!(!keep_a.is_empty() && !from_b.is_empty());
            let n = keep_a.len() + from_b.len();
            let expect: Vec<(bool, usize)> = keep_a
                .iter()
                .map(|&i| (false, i))
                .chain(from_b.iter().map(|&i| (true, i)))
                .collect();
            assert_eq!(&kept[..n], &expect[..]);
            k = n;
        } else {
            let expect: Vec<(bool, usize)> = (0..a.len()).map(|i| (false, i)).collect();
            assert_eq!(&kept[..a.len()], &expect[..], "A as it is");
            k += a.len();
        }
        let lb = b.labels.as_ref().unwrap();
        let inst: Vec<usize> = classes
            .iter()
            .flat_map(|&c| (0..b.len()).filter(move |&i| class_of(lb[i]) == Some(c)))
            .collect();
        if !rec.pasted {
            assert_eq!(out.len(), k, "nothing pasted");
            continue;
        }
        assert!(inst.len() > 2 && rec.instance_points == inst.len());
        // the class order: the class-6 points come before the class-1 points
        assert_eq!(class_of(lb[inst[0]]), Some(6));
        assert_eq!(out.len(), k + 3 * inst.len());
        let lo = out.labels.as_ref().unwrap();
        for copy in 0..3 {
            for (j, &i) in inst.iter().enumerate() {
                let o = k + copy * inst.len() + j;
                assert_eq!(kept[o], (true, i));
                assert_eq!(
                    (out.z[o], out.intensity[o], lo[o]),
                    (b.z[i], b.intensity[i], lb[i])
                );
                if copy == 0 {
                    assert_eq!((out.x[o], out.y[o]), (b.x[i], b.y[i]), "as it is");
                } else {
                    let (r0, r1) = (b.x[i].hypot(b.y[i]), out.x[o].hypot(out.y[o]));
                    assert!((r0 - r1).abs() <= 1e-5 * r0.max(1.0), "a rotation");
                    // turned counter-clockwise by the angle: u1·2π/3, then (u2 + 1)·2π/3
                    let want = rec.rotations_rad.unwrap()[copy - 1];
                    let turn = (out.y[o] as f64).atan2(out.x[o] as f64)
                        - (b.y[i] as f64).atan2(b.x[i] as f64);
                    let diff = (turn - want).rem_euclid(std::f64::consts::TAU);
                    assert!(
                        diff.min(std::f64::consts::TAU - diff) < 1e-3,
                        "turned {turn}, want {want}"
                    );
                }
            }
        }
        let [u1, u2] = [rec.u1.unwrap(), rec.u2.unwrap()];
        assert!(rec.rotations_rad.unwrap()[0] < std::f64::consts::TAU / 3.0);
        assert_eq!(
            rec.rotations_rad.unwrap(),
            [
                u1 * std::f64::consts::PI * 2.0 / 3.0,
                (u2 + 1.0) * std::f64::consts::PI * 2.0 / 3.0
            ]
        );
    }
}

/// With neither a swap nor a paste, each output is its input scan, byte for byte.
#[test]
fn no_swap_and_no_paste_gives_the_input_scans() {
    let ds = common::synth(lasermix::core::kind::Kind::SemanticKitti, 1, 2, Some(64), 3);
    let d = tempfile::tempdir().unwrap();
    let pairs = d.path().join("pairs.txt");
    std::fs::write(&pairs, "00/000000 00/000001\n").unwrap();
    let out = d.path().join("out");
    let flags = ["--swap-ratio", "0", "--rotate-paste-ratio", "0"];
    mix(ds.path(), &out, &pairs, &flags);
    let seq = |root: &Path, f: &str| std::fs::read(root.join("sequences/00").join(f)).unwrap();
    for (o, i) in [("000000", "000000"), ("000001", "000001")] {
        for dir in ["velodyne", "labels"] {
            let ext = if dir == "velodyne" { "bin" } else { "label" };
            assert!(
                seq(&out, &format!("{dir}/{o}.{ext}"))
                    == seq(ds.path(), &format!("{dir}/{i}.{ext}")),
                "output {o} {dir}"
            );
        }
    }
    let index = std::fs::read_to_string(out.join("mix.jsonl")).unwrap();
    for line in index.lines() {
        let r: serde_json::Value = serde_json::from_str(line).unwrap();
        let pm = &r["polarmix"];
        assert_eq!(pm["swapped"], false, "{line}");
        assert_eq!(pm["pasted"], false, "{line}");
        assert_eq!(pm["draws"].as_array().unwrap().len(), 2, "{line}");
        assert_eq!(pm["swap_ratio"], 0.0);
    }
}

#[test]
fn the_options_are_checked_and_belong_to_polarmix() {
    let d = tempfile::tempdir().unwrap();
    let root = d.path().join("no-such-root");
    let out = d.path().join("out");
    let pairs = d.path().join("pairs.txt");
    let base = [
        "mix",
        s(&root),
        "--out",
        s(&out),
        "--pairs",
        s(&pairs),
        "--strategy",
    ];
    for option in ["--swap-ratio", "--rotate-paste-ratio"] {
        for bad in ["nan", "inf", "-inf", "1.5", "-0.1", "x", "", "1e400"] {
            let joined = format!("{option}={bad}");
            let mut args = base.to_vec();
            args.extend(["polarmix", &joined]);
            let (code, _, err) = run(&args);
            assert_eq!(code, 2, "{joined}: {err}");
            assert!(
                err.contains("invalid value") && err.contains(&format!("'{option}")),
                "{joined}: {err}"
            );
            assert!(!err.contains("no-such-root"), "{joined}: {err}");
        }
    }
    for (option, value) in [
        ("--swap-ratio", "0.5"),
        ("--rotate-paste-ratio", "1"),
        ("--polarmix-classes", "1,2"),
    ] {
        for strategy in ["lasermix", "cutmix", "mix3d"] {
            let mut args = base.to_vec();
            args.extend([strategy, option, value]);
            let (code, _, err) = run(&args);
            assert_eq!(code, 2, "{args:?}: {err}");
            assert!(
                err.contains(option) && err.contains("polarmix"),
                "{args:?}: {err}"
            );
        }
        // with --cache
        let (code, _, err) = run(&[
            "mix",
            "--cache",
            s(&root),
            "--out",
            s(&out),
            "--pairs",
            s(&pairs),
            option,
            value,
        ]);
        assert_eq!(code, 2, "{option} --cache: {err}");
        assert!(err.contains("--cache") && err.contains(option), "{err}");
    }
    // the ends of the range are accepted (the run then fails on the missing ROOT)
    let mut args = base.to_vec();
    args.extend(["polarmix", "--swap-ratio", "0", "--rotate-paste-ratio", "1"]);
    args.extend(["--polarmix-classes", "1,255"]);
    let (code, _, err) = run(&args);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("no-such-root") && !err.contains("invalid value"),
        "{err}"
    );
    assert!(!out.exists());
}

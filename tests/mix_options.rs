//! `mix`: an option that the chosen strategy or mode ignores is an error (exit 2) naming the option
//! and the strategy or mode, before anything is read or written (issue 11, UX); the same option
//! where it applies is accepted.

mod common;
use common::{run, s};

struct Setup {
    d: tempfile::TempDir,
}

impl Setup {
    fn new() -> Setup {
        let d = tempfile::tempdir().unwrap();
        std::fs::write(d.path().join("pairs.txt"), "00/000000 00/000001\n").unwrap();
        std::fs::write(d.path().join("l.txt"), "00/000000\n").unwrap();
        std::fs::write(d.path().join("u.txt"), "00/000001\n").unwrap();
        Setup { d }
    }
    fn p(&self, f: &str) -> String {
        s(&self.d.path().join(f)).to_string()
    }
    /// `mix` on the KITTI fixture (or `--cache` of a missing cache) with `pairing` and `extra`.
    fn mix(&self, cache: bool, lists: bool, extra: &[&str]) -> (i32, String) {
        let out = self.p("out");
        let mut args: Vec<String> = vec!["mix".into()];
        if cache {
            args.extend(["--cache".into(), self.p("no-cache")]);
        } else {
            args.push(s(&common::fixture("semantickitti-tiny")).into());
        }
        if lists {
            args.extend([
                "--labeled".into(),
                self.p("l.txt"),
                "--unlabeled".into(),
                self.p("u.txt"),
            ]);
        } else {
            args.extend(["--pairs".into(), self.p("pairs.txt")]);
        }
        args.extend(["--out".into(), out, "--quiet".into()]);
        args.extend(extra.iter().map(|a| a.to_string()));
        let refs: Vec<&str> = args.iter().map(String::as_str).collect();
        let (code, _, err) = run(&refs);
        let _ = std::fs::remove_dir_all(self.d.path().join("out"));
        (code, err)
    }
}

/// (option and value, a strategy that ignores it, a strategy that uses it)
const BY_STRATEGY: &[(&[&str], &str, &str)] = &[
    (&["--areas", "3"], "mix3d", "lasermix"),
    (&["--areas", "3"], "cutmix", "lasermix-grid"),
    (&["--pitch", "-20,2"], "mixup", "lasermix"),
    (&["--azimuth-areas", "4"], "lasermix", "lasermix-grid"),
    (&["--polarmix-classes", "1,2"], "lasermix", "polarmix"),
    (&["--seed", "3"], "mix3d", "cutout"),
];

#[test]
fn an_option_the_strategy_ignores_is_an_error() {
    let t = Setup::new();
    for &(opt, ignoring, using) in BY_STRATEGY {
        let mut args = opt.to_vec();
        args.extend(["--strategy", ignoring]);
        let (code, err) = t.mix(false, false, &args);
        assert_eq!(code, 2, "{opt:?} with {ignoring}: {err}");
        assert!(
            err.contains(opt[0]) && err.contains(&format!("--strategy {ignoring}")),
            "{opt:?}: {err}"
        );
        assert!(err.contains(using), "names where it applies: {err}");
        let mut args = opt.to_vec();
        args.extend(["--strategy", using]);
        let (code, err) = t.mix(false, false, &args);
        assert_eq!(code, 0, "{opt:?} with {using}: {err}");
    }
}

#[test]
fn an_option_the_mode_ignores_is_an_error() {
    let t = Setup::new();
    // with --cache: the options of reading a dataset and of point mixing
    let root = t.p("");
    for opt in [
        vec!["--jobs", "2"],
        vec!["--label-space", "nuscenes"],
        vec!["--dataset", "nuscenes"],
        vec!["--label-dir", "labels"],
        vec!["--version", "v1.0-mini"],
        vec!["--topic", "/points"],
        vec!["--label-config", "x.yaml"],
        vec!["--drop-invalid"],
        vec!["--max-record-bytes", "1000"],
        vec!["--follow-symlinks"],
        vec!["--pitch", "-25,3"],
        vec!["--polarmix-classes", "1"],
        vec!["--pseudo-labels", &root],
    ] {
        let (code, err) = t.mix(true, true, &opt);
        assert_eq!(code, 2, "{opt:?}: {err}");
        assert!(
            err.contains(opt[0]) && err.contains("--cache"),
            "{opt:?}: {err}"
        );
    }
    // --seed seeds the pairing of --labeled/--unlabeled whatever the strategy
    let (code, err) = t.mix(false, true, &["--strategy", "mix3d", "--seed", "4"]);
    assert_eq!(code, 0, "{err}");
    // --pseudo-labels replaces the unlabeled scans' labels: not with --pairs
    let (code, err) = t.mix(false, false, &["--pseudo-labels", &root]);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("--pseudo-labels") && err.contains("--pairs"),
        "{err}"
    );
    // --jobs applies without --cache
    let (code, err) = t.mix(false, false, &["--jobs", "2"]);
    assert_eq!(code, 0, "{err}");
    // refused before anything is written
    assert!(!t.d.path().join("out").exists());
}

#[test]
fn defaults_still_apply_when_the_options_are_not_given() {
    // --areas 2..6, --azimuth-areas 2, --seed 1205: the same bytes as when given explicitly
    let t = Setup::new();
    let d = tempfile::tempdir().unwrap();
    let root = common::fixture("semantickitti-tiny");
    let mut trees = Vec::new();
    for explicit in [false, true] {
        let out = d.path().join(format!("out-{explicit}"));
        let mut args = vec![
            "mix".to_string(),
            s(&root).into(),
            "--pairs".into(),
            t.p("pairs.txt"),
            "--out".into(),
            s(&out).into(),
            "--strategy".into(),
            "lasermix-grid".into(),
        ];
        if explicit {
            for a in [
                "--areas",
                "2,3,4,5,6",
                "--azimuth-areas",
                "2",
                "--seed",
                "1205",
                "--jobs",
                "0",
            ] {
                args.push(a.into());
            }
        }
        let refs: Vec<&str> = args.iter().map(String::as_str).collect();
        let (code, _, err) = run(&refs);
        assert_eq!(code, 0, "{err}");
        trees.push(common::tree_bytes(&out));
    }
    assert_eq!(trees[0], trees[1]);
    let (_, help, _) = run(&["mix", "--help"]);
    for d in ["[default: 2,3,4,5,6]", "[default: 2]", "[default: 1205]"] {
        assert!(help.contains(d), "{d} in mix --help");
    }
}

/// `--labeled` / `--unlabeled` lists are checked against ROOT before pairing: a labeled list that
/// names no scan of ROOT (a nuScenes token list given for KITTI) or an unlabeled list that names
/// none is refused, leaving no OUT; a labeled list's unknown ids are left out of the draw, with a
/// warning, so that no pair fails for them. (Before, OUT was made, every pair drawn from the
/// unknown ids failed, and the command exited 1.)
#[test]
fn split_lists_naming_no_scan_are_refused_and_unknown_labeled_ids_not_drawn() {
    let root = common::synth(lasermix::core::kind::Kind::SemanticKitti, 1, 6, Some(64), 5);
    let d = tempfile::tempdir().unwrap();
    let (token, partly, unl) = (
        d.path().join("token.txt"),
        d.path().join("partly.txt"),
        d.path().join("unl.txt"),
    );
    std::fs::write(&token, "a60d523946261600fc1375b656067ac6\n").unwrap();
    std::fs::write(&partly, "00/000000\n07/000123\n").unwrap();
    std::fs::write(&unl, "00/000001\n00/000002\n00/000003\n00/000004\n").unwrap();
    let out = d.path().join("out");
    let mix = |l: &std::path::Path, u: &std::path::Path| {
        common::run(&[
            "mix",
            s(root.path()),
            "--labeled",
            s(l),
            "--unlabeled",
            s(u),
            "--out",
            s(&out),
            "--json",
        ])
    };
    for (l, u, says) in [
        (&token, &unl, "--labeled"),
        (&partly, &token, "--unlabeled"),
    ] {
        let (code, _, err) = mix(l, u);
        assert_eq!(code, 2, "{err}");
        assert!(
            err.contains(&format!("{says} ")) && err.contains("none of its"),
            "{err}"
        );
        assert!(!out.exists());
    }
    let (code, stdout, err) = mix(&partly, &unl);
    assert_eq!(code, 0, "{err}");
    assert!(err.contains("1 of its 2 scans are not in"), "{err}");
    let v: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    assert_eq!(v["failed"], 0, "{v}");
    let lines = std::fs::read_to_string(out.join("mix.jsonl")).unwrap();
    assert_eq!(lines.lines().count(), 8);
    assert!(
        lines.lines().all(|l| l.contains("\"a\":\"00/000000\"")),
        "{lines}"
    );
}

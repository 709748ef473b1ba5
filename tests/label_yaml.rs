//! Label configurations in YAML: the standard `semantic-kitti.yaml` (from ../shared/data), the same
//! map written with flow maps and quoted keys, `to_yaml`'s quoting, and numbers too large to be ids.

mod common;
use lasermix::input::labels::LabelMap;
use std::path::Path;

fn load(dir: &Path, name: &str, text: &str) -> lasermix::core::error::Result<LabelMap> {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    LabelMap::from_yaml(&p)
}

fn assert_same(a: &LabelMap, b: &LabelMap) {
    assert_eq!(a.learning_map, b.learning_map);
    assert_eq!(a.learning_map_inv, b.learning_map_inv);
    assert_eq!(a.class_names, b.class_names);
    assert_eq!(a.raw_names, b.raw_names);
    assert_eq!(a.raw_colors, b.raw_colors);
}

/// `m` with every section as a flow map, keys alternately plain, double- and single-quoted.
fn flow_yaml(m: &LabelMap) -> String {
    let key = |i: usize, k: u32| match i % 3 {
        0 => format!("{k}"),
        1 => format!("\"{k}\""),
        _ => format!("'{k}'"),
    };
    let labels: Vec<String> = m
        .raw_names
        .iter()
        .enumerate()
        .map(|(i, (k, n))| format!("{}: \"{n}\"", key(i, *k)))
        .collect();
    let colors: Vec<String> = m
        .raw_colors
        .iter()
        .enumerate()
        .map(|(i, (k, c))| format!("{}: [{}, {}, {}]", key(i + 1, *k), c[2], c[1], c[0]))
        .collect();
    let lm: Vec<String> = m
        .learning_map
        .iter()
        .enumerate()
        .map(|(i, (k, c))| format!("{}: {c}", key(i + 2, *k)))
        .collect();
    let inv: Vec<String> = m
        .learning_map_inv
        .iter()
        .enumerate()
        .map(|(c, r)| format!("{}: '{r}'", key(c, c as u32)))
        .collect();
    format!(
        "---\n\"labels\": {{{}}}\ncolor_map: {{\n  {}\n}}\nlearning_map: {{{}}}\n'learning_map_inv': {{{}}} # flow\nsplit: {{train: [0, 1], valid: [8]}}\n",
        labels.join(", "),
        colors.join(",\n  "),
        lm.join(", "),
        inv.join(", ")
    )
}

#[test]
fn the_standard_config_and_a_flow_map_variant_load_to_the_same_map() {
    let t = tempfile::tempdir().unwrap();
    let builtin = LabelMap::semantickitti();
    let flow = load(t.path(), "flow.yaml", &flow_yaml(&builtin)).unwrap();
    assert_same(&flow, &builtin);
    let Some(standard) = common::shared("config/semantic-kitti.yaml") else {
        return;
    };
    let standard = LabelMap::from_yaml(&standard).unwrap();
    assert_same(&standard, &builtin);
    assert_same(&standard, &flow);
    assert_eq!(standard.num_classes(), 19);
}

#[test]
fn to_yaml_quotes_names_that_need_it() {
    let t = tempfile::tempdir().unwrap();
    let mut m = LabelMap::nuscenes();
    let odd = [
        (17, "say \"car\""),
        (24, "back\\slash"),
        (26, "a: b # not a comment"),
        (27, "tab\tand\nnewline"),
        (30, "'single'"),
    ];
    for (id, name) in odd {
        m.raw_names.insert(id, name.into());
    }
    let back = load(t.path(), "odd.yaml", &m.to_yaml()).unwrap();
    assert_eq!(back.raw_names, m.raw_names);
    assert_eq!(back.learning_map, m.learning_map);
    // plain names are written as before
    assert!(LabelMap::semantickitti()
        .to_yaml()
        .contains("\n  10: \"car\"\n"));
}

#[test]
fn numbers_beyond_any_id_are_refused_without_allocating() {
    let t = tempfile::tempdir().unwrap();
    let base = LabelMap::semantickitti().to_yaml();
    for (extra, needle) in [
        (
            "  18446744073709551615: 0\n",
            "raw label id 18446744073709551615 is above 65535",
        ),
        (
            "  \"4294967296\": 0\n",
            "raw label id 4294967296 is above 65535",
        ),
        // beyond u64: the YAML reader itself refuses it
        (
            "  99999999999999999999999999999: 0\n",
            "integer `99999999999999999999999999999`",
        ),
        ("  -1: 0\n", "not a number"),
        ("  1.5: 0\n", "not a number"),
        ("  7: 1e300\n", "not a number"),
    ] {
        let yaml = base.replacen("learning_map:\n", &format!("learning_map:\n{extra}"), 1);
        let err = load(t.path(), "big.yaml", &yaml).unwrap_err().to_string();
        assert!(err.contains(needle), "{extra:?}: {err}");
    }
    let err = load(t.path(), "list.yaml", "- 1\n- 2\n")
        .unwrap_err()
        .to_string();
    assert!(err.contains("invalid type: sequence"), "{err}");
    let err = load(t.path(), "none.yaml", "labels: {0: x}\n")
        .unwrap_err()
        .to_string();
    assert!(err.contains("no `learning_map` section"), "{err}");
}

/// A learning_map that sends a raw id past the classes learning_map_inv names (the trial's
/// semantic-kitti.yaml with car's class edited from 1 to 25) is refused when the config is read,
/// by every command, instead of the scores' and counts' tables being indexed past their end
/// (stats and eval panicked; convert wrote class 25 into a cache of 20 classes).
#[test]
fn a_class_beyond_learning_map_inv_is_refused_by_every_command() {
    let t = tempfile::tempdir().unwrap();
    let base = LabelMap::semantickitti().to_yaml();
    let at = base.find("learning_map:\n").unwrap();
    let bad = format!(
        "{}{}",
        &base[..at],
        base[at..].replacen("\n  10: 1\n", "\n  10: 25\n", 1)
    );
    assert_ne!(bad, base);
    let err = load(t.path(), "gap.yaml", &bad).unwrap_err().to_string();
    assert!(
        err.contains("maps raw id 10 to class 25")
            && err.contains("classes 0 to 19 only")
            && err.contains("gap.yaml"),
        "{err}"
    );
    let cfg = t.path().join("gap.yaml");
    let root = common::fixture("semantickitti-tiny");
    let (r, c) = (common::s(&root), common::s(&cfg));
    let out = t.path().join("out");
    let o = common::s(&out);
    for args in [
        &["stats", r, "--label-config", c, "--out", o][..],
        &["convert", r, "--label-config", c, "--out", o],
        &["info", r, "--label-config", c],
        &["eval", r, "--predictions", r, "--label-config", c],
    ] {
        let (code, _, err) = common::run(args);
        assert_eq!(code, 2, "{args:?}: {err}");
        assert!(err.contains("to class 25"), "{args:?}: {err}");
        assert!(!out.exists(), "{args:?}");
    }
}

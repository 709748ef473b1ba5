//! What each command's output folder may hold: a [`Layout`] per command (`mix`, `split`, `synth`,
//! `eval --write-predictions`, `stats`, `eval`, and `convert`'s cache), the top-level names it owns
//! and a test of every file below, and the name tests the guards share (a temporary name of
//! [`crate::core::atomic`] by the name it becomes, a top-level name a layout owns, the hidden files that
//! stay in place).

/// What a command writes into its output folder: the top-level names it owns, and a test of every
/// file below (a path relative to the output, `/`-separated).
pub struct Layout {
    /// the command, for messages (`mix`, `split`, `synth`, `convert`)
    pub command: &'static str,
    /// the entries of the output folder the command writes
    pub(super) tops: &'static [&'static str],
    /// whether a file (relative path, temporary names of [`crate::core::atomic`] already stripped) is
    /// one the command writes; top-level entries ending in `*` match by prefix and suffix in `file`
    pub(super) file: fn(&[&str]) -> bool,
}

fn digits(s: &str, ext: &[&str]) -> bool {
    ext.iter().any(|e| {
        s.strip_suffix(e)
            .is_some_and(|d| !d.is_empty() && d.bytes().all(|b| b.is_ascii_digit()))
    })
}

fn plain(s: &str) -> bool {
    crate::input::paths::is_plain(s)
}

/// `mix`: `sequences/00/{velodyne,labels,ring}/NNNNNN.*`, `scans/NNNNNN/*.npy` (with `--cache`),
/// its `manifest.json` and scan folders' `meta.json`, marker and stamps, `preview/*.png`,
/// `mix.jsonl` and the label configuration it copies; a shard's `mix.shard-I-of-N.jsonl`, its
/// record `mix.shard-I-of-N.json` and (with `--cache`) `manifest.shard-I-of-N.json`.
pub const MIX: Layout = Layout {
    command: "mix",
    tops: &[
        "sequences",
        "scans",
        "preview",
        "mix.jsonl",
        crate::output::cache::files::MANIFEST,
        crate::input::labels::OWN_CONFIG,
        "mix.shard-*",
        "manifest.shard-*",
    ],
    file: |p| match p {
        ["mix.jsonl" | crate::output::cache::files::MANIFEST] => true,
        [n] if n.starts_with("mix.shard-") => n.ends_with(".json") || n.ends_with(".jsonl"),
        [n] if n.starts_with("manifest.shard-") => n.ends_with(".json"),
        [n] => *n == crate::input::labels::OWN_CONFIG,
        ["preview", n] => n.ends_with(".png"),
        ["sequences", "00", "velodyne", n] => digits(n, &[".bin"]),
        ["sequences", "00", "labels", n] => digits(n, &[".label"]),
        ["sequences", "00", "ring", n] => digits(n, &[".ring"]),
        ["scans", d, n] => {
            digits(d, &[""])
                && (n.ends_with(".npy")
                    || matches!(
                        *n,
                        crate::output::cache::files::META
                            | crate::input::paths::MARKER
                            | crate::output::cache::files::SOURCES
                    ))
        }
        _ => false,
    },
};

/// `split uniform|sequential`: the lists of each ratio (`*pct.txt`, `*pct_unlabeled.txt`, or
/// mmdet3d's `*_infos_train.*.pkl`) and `split.json`.
pub const SPLIT: Layout = Layout {
    command: "split",
    tops: &["*"],
    file: |p| match p {
        [n] => {
            *n == "split.json"
                || (plain(n) && (n.ends_with("pct.txt") || n.ends_with("pct_unlabeled.txt")))
                || (plain(n) && n.contains("_infos_train.") && n.ends_with(".pkl"))
        }
        _ => false,
    },
};

/// `synth`: the KITTI layout (`sequences/SS/{velodyne,labels,scribbles}/FFFFFF.*`, `poses.txt`,
/// `times.txt`, `calib.txt`), the nuScenes one (`samples/`, `lidarseg/`, `v1.0-trainval/`,
/// `maps/`), or MCAP recordings (`synth-<sensor>-SS.mcap`).
pub const SYNTH: Layout = Layout {
    command: "synth",
    tops: &[
        "sequences",
        "samples",
        "lidarseg",
        "v1.0-trainval",
        "maps",
        "synth-*",
    ],
    file: |p| match p {
        // the sensor's name as `paths::component` writes it: plain, or `%`-encoded
        [n] if n.starts_with("synth-") => plain(&n.replace('%', "")) && n.ends_with(".mcap"),
        ["sequences", s, rest @ ..] if digits(s, &[""]) => match rest {
            ["velodyne", n] => digits(n, &[".bin"]),
            ["labels" | "scribbles", n] => digits(n, &[".label"]),
            [n] => matches!(*n, "poses.txt" | "times.txt" | "calib.txt"),
            _ => false,
        },
        // named as nuScenes' own: `n015-2018-08-01-17-16-37+0800__LIDAR_TOP__<µs>.pcd.bin`
        ["samples", "LIDAR_TOP", n] => plain(&n.replacen('+', "", 1)) && n.ends_with(".pcd.bin"),
        ["lidarseg", "v1.0-trainval", n] => plain(n) && n.ends_with("_lidarseg.bin"),
        ["v1.0-trainval", n] => plain(n) && n.ends_with(".json"),
        ["maps", n] => plain(n) && n.ends_with(".png"),
        _ => false,
    },
};

/// `eval --write-predictions`: SemanticKITTI's `sequences/SS/predictions/*.label`, nuScenes'
/// `lidarseg/<split>/*_lidarseg.bin` and `<split>/submission.json`.
pub const PREDICTIONS: Layout = Layout {
    command: "eval (prediction files)",
    tops: &["sequences", "lidarseg", "train", "val", "test", "other"],
    file: |p| match p {
        ["sequences", s, "predictions", n] => plain(s) && plain(n) && n.ends_with(".label"),
        ["lidarseg", split, n] => plain(split) && plain(n) && n.ends_with("_lidarseg.bin"),
        [split, "submission.json"] => matches!(*split, "train" | "val" | "test" | "other"),
        _ => false,
    },
};

/// `stats` (and `merge` of its shards): its tables, text and pictures, `heatmaps/*.png`
/// included, and the shard files of `stats --shard I/N` (`stats.shard-I-of-N.json`,
/// `heatmaps.shard-I-of-N.npy`).
pub const STATS: Layout = Layout {
    command: "stats",
    tops: &[
        "stats.shard-*",
        "heatmaps.shard-*",
        "stats.json",
        "classes.csv",
        "entropy.csv",
        "heatmaps.npy",
        "stats.md",
        "distribution.png",
        "heatmaps.png",
        "entropy.png",
        "heatmaps",
    ],
    file: |p| match p {
        [n] => {
            matches!(
                *n,
                "stats.json"
                    | "classes.csv"
                    | "entropy.csv"
                    | "heatmaps.npy"
                    | "stats.md"
                    | "distribution.png"
                    | "heatmaps.png"
                    | "entropy.png"
            ) || shard_file(n, "stats", "json")
                || shard_file(n, "heatmaps", "npy")
        }
        ["heatmaps", n] => plain(n) && n.ends_with(".png"),
        _ => false,
    },
};

/// `eval --out`: `eval.json` and the shard files of `eval --shard I/N` (`eval.shard-I-of-N.json`).
pub const EVAL: Layout = Layout {
    command: "eval",
    tops: &["eval.json", "eval.shard-*"],
    file: |p| match p {
        [n] => *n == "eval.json" || shard_file(n, "eval", "json"),
        _ => false,
    },
};

/// Whether `name` is a shard file `STEM.shard-I-of-N.EXT` ([`crate::output::shard::file_name`]).
fn shard_file(name: &str, stem: &str, ext: &str) -> bool {
    name.strip_prefix(stem)
        .and_then(|r| r.strip_prefix(".shard-"))
        .and_then(|r| r.strip_suffix(ext))
        .and_then(|r| r.strip_suffix('.'))
        .and_then(|r| r.split_once("-of-"))
        .is_some_and(|(i, n)| digits(i, &[""]) && digits(n, &[""]))
}

/// `convert`'s manifests (`manifest.json`, the shard manifests) and `preview/*.png`; its scan
/// folders are those under `scans/` that carry [`crate::input::paths::MARKER`].
pub(super) const CONVERT: Layout = Layout {
    command: "convert",
    tops: &[
        crate::output::cache::files::MANIFEST,
        "manifest.shard-*",
        "scans",
        "preview",
    ],
    file: |p| match p {
        [crate::output::cache::files::MANIFEST] => true,
        [n] => n.starts_with("manifest.shard-") && n.ends_with(".json"),
        ["preview", n] => n.ends_with(".png"),
        _ => false,
    },
};

/// `name` with the temporary-file decoration of [`crate::core::atomic`] (`.NAME.XXXXXX.lasermix.tmp`)
/// removed.
pub(super) fn untemp(name: &str) -> &str {
    name.strip_prefix('.')
        .and_then(|n| n.strip_suffix(crate::core::atomic::TEMP_SUFFIX))
        .and_then(|n| n.rsplit_once('.'))
        .filter(|(n, _)| crate::core::atomic::is_temp_for(name, n))
        .map_or(name, |(n, _)| n)
}

pub(super) fn top_owned(layout: &Layout, name: &str) -> bool {
    layout.tops.iter().any(|t| match t.strip_suffix('*') {
        Some(prefix) => name.starts_with(prefix),
        None => *t == name,
    })
}

/// The write probe, and the writers' lock files ([`crate::output::lock`]), which stay in place.
pub(super) fn hidden_own(_layout: &Layout, name: &str) -> bool {
    name == ".lasermix-write-test" || crate::output::lock::is_lock_file(name)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn layouts_know_their_files() {
        assert!((MIX.file)(&["sequences", "00", "velodyne", "000001.bin"]));
        assert!(!(MIX.file)(&["sequences", "01", "velodyne", "000001.bin"]));
        assert!((SPLIT.file)(&["semantickitti_10pct_unlabeled.txt"]));
        assert!(!(SPLIT.file)(&["notes.txt"]));
        assert!((SYNTH.file)(&["sequences", "03", "calib.txt"]));
        assert_eq!(untemp(".mix.jsonl.AbC123.lasermix.tmp"), "mix.jsonl");
        assert_eq!(untemp(".hidden"), ".hidden");
        assert!((STATS.file)(&["stats.shard-3-of-16.json"]));
        assert!((STATS.file)(&["heatmaps.shard-0-of-1.npy"]));
        assert!(!(STATS.file)(&["stats.shard-x-of-16.json"]));
        assert!(!(STATS.file)(&["stats.shard-3-of-16.npy"]));
        assert!((EVAL.file)(&["eval.shard-2-of-3.json"]));
        assert!(!(EVAL.file)(&["eval.shard-2-of-3.json.bak"]));
    }
}

//! Where a command writes: the output guard every writing command calls before it writes anything.
//!
//! [`check_disjoint`] refuses an output folder that equals, contains or lies inside one of the
//! command's inputs (symlinks resolved), so that no input is overwritten. [`prepare`] refuses a
//! non-empty output unless `overwrite` is given; with it, it removes lasermix's own previous
//! outputs there — as [`Layout`] defines them for each command — and refuses to remove anything
//! else, naming it. An empty or missing output is created, and checked once to be writable.
//! [`prepare_shard`] is the same for one shard of a run whose shards share the output: the other
//! shards' outputs are accepted, and `overwrite` removes only this shard's.
//! [`check_cache`] is `convert`'s variant: a cache of the same parameters is resumed, one of other
//! parameters is refused unless `overwrite`; it only checks, and [`ready_cache`] writes. Every
//! command checks everything it can before it calls [`prepare`] or [`ready_cache`], so a command
//! refused up front (exit 2) creates no output folder.

use crate::error::{Error, Result};
use std::path::{Component, Path, PathBuf};

/// What a command writes into its output folder: the top-level names it owns, and a test of every
/// file below (a path relative to the output, `/`-separated).
pub struct Layout {
    /// the command, for messages (`mix`, `split`, `synth`, `convert`)
    pub command: &'static str,
    /// the entries of the output folder the command writes
    tops: &'static [&'static str],
    /// whether a file (relative path, temporary names of [`crate::atomic`] already stripped) is
    /// one the command writes; top-level entries ending in `*` match by prefix and suffix in `file`
    file: fn(&[&str]) -> bool,
}

fn digits(s: &str, ext: &[&str]) -> bool {
    ext.iter().any(|e| {
        s.strip_suffix(e)
            .is_some_and(|d| !d.is_empty() && d.bytes().all(|b| b.is_ascii_digit()))
    })
}

fn plain(s: &str) -> bool {
    crate::paths::is_plain(s)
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
        "manifest.json",
        crate::labels::OWN_CONFIG,
        "mix.shard-*",
        "manifest.shard-*",
    ],
    file: |p| match p {
        ["mix.jsonl" | "manifest.json"] => true,
        [n] if n.starts_with("mix.shard-") => n.ends_with(".json") || n.ends_with(".jsonl"),
        [n] if n.starts_with("manifest.shard-") => n.ends_with(".json"),
        [n] => *n == crate::labels::OWN_CONFIG,
        ["preview", n] => n.ends_with(".png"),
        ["sequences", "00", "velodyne", n] => digits(n, &[".bin"]),
        ["sequences", "00", "labels", n] => digits(n, &[".label"]),
        ["sequences", "00", "ring", n] => digits(n, &[".ring"]),
        ["scans", d, n] => {
            digits(d, &[""])
                && (n.ends_with(".npy")
                    || matches!(
                        *n,
                        "meta.json" | crate::paths::MARKER | crate::cache::sources::SOURCES_FILE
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
        [n] if n.starts_with("synth-") => plain(n) && n.ends_with(".mcap"),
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
    command: "eval --write-predictions",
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

/// Whether `name` is a shard file `STEM.shard-I-of-N.EXT` ([`crate::shard::file_name`]).
fn shard_file(name: &str, stem: &str, ext: &str) -> bool {
    name.strip_prefix(stem)
        .and_then(|r| r.strip_prefix(".shard-"))
        .and_then(|r| r.strip_suffix(ext))
        .and_then(|r| r.strip_suffix('.'))
        .and_then(|r| r.split_once("-of-"))
        .is_some_and(|(i, n)| digits(i, &[""]) && digits(n, &[""]))
}

/// `convert`'s manifests (`manifest.json`, the shard manifests) and `preview/*.png`; its scan
/// folders are those under `scans/` that carry [`crate::paths::MARKER`].
const CONVERT: Layout = Layout {
    command: "convert",
    tops: &["manifest.json", "manifest.shard-*", "scans", "preview"],
    file: |p| match p {
        ["manifest.json"] => true,
        [n] => n.starts_with("manifest.shard-") && n.ends_with(".json"),
        ["preview", n] => n.ends_with(".png"),
        _ => false,
    },
};

/// `path` with symlinks resolved: its deepest existing ancestor canonicalised, the rest appended
/// (`.` dropped, `..` taken lexically).
pub fn resolve(path: &Path) -> Result<PathBuf> {
    let abs = if path.is_absolute() {
        path.to_path_buf()
    } else {
        std::env::current_dir()
            .map_err(|e| Error::io(path, e))?
            .join(path)
    };
    let mut probe = abs.as_path();
    let mut rest = Vec::new();
    let mut base = loop {
        match probe.canonicalize() {
            Ok(c) => break c,
            Err(_) => match (probe.parent(), probe.components().next_back()) {
                (Some(parent), Some(last)) => {
                    rest.push(last.as_os_str().to_owned());
                    probe = parent;
                }
                _ => return Err(Error::invalid(path, "cannot resolve this path")),
            },
        }
    };
    for part in rest.iter().rev() {
        match Path::new(part).components().next() {
            Some(Component::ParentDir) => {
                base.pop();
            }
            Some(Component::CurDir) | None => {}
            _ => base.push(part),
        }
    }
    Ok(base)
}

/// Refuses an output `out` that equals, contains or lies inside one of `inputs` (symlinks
/// resolved); the message names both paths.
pub fn check_disjoint(out: &Path, inputs: &[&Path]) -> Result<()> {
    check_disjoint_for("--out", out, inputs)
}

/// [`check_disjoint`] for an output given by another option than `--out` (named in the message).
pub fn check_disjoint_for(option: &str, out: &Path, inputs: &[&Path]) -> Result<()> {
    let o = resolve(out)?;
    for input in inputs {
        let i = resolve(input)?;
        let how = if o == i {
            "is"
        } else if o.starts_with(&i) {
            "lies inside"
        } else if i.starts_with(&o) {
            "contains"
        } else {
            continue;
        };
        return Err(Error::invalid(
            out,
            format!(
                "the output {how} the input {}; writing there would overwrite it (choose an {option} outside every input)",
                input.display()
            ),
        ));
    }
    Ok(())
}

/// `name` with the temporary-file decoration of [`crate::atomic`] (`.NAME.XXXXXX.lasermix.tmp`)
/// removed.
fn untemp(name: &str) -> &str {
    name.strip_prefix('.')
        .and_then(|n| n.strip_suffix(crate::atomic::TEMP_SUFFIX))
        .and_then(|n| n.rsplit_once('.'))
        .filter(|(n, _)| crate::atomic::is_temp_for(name, n))
        .map_or(name, |(n, _)| n)
}

fn top_owned(layout: &Layout, name: &str) -> bool {
    layout.tops.iter().any(|t| match t.strip_suffix('*') {
        Some(prefix) => name.starts_with(prefix),
        None => *t == name,
    })
}

/// The write probe, and the writers' lock files ([`crate::cache::lock`]), which stay in place.
fn hidden_own(_layout: &Layout, name: &str) -> bool {
    name == ".lasermix-write-test" || crate::cache::lock::is_lock_file(name)
}

/// Every file under `dir` (relative parts), symlinks counted as files.
fn files(dir: &Path, rel: &mut Vec<String>, out: &mut Vec<(Vec<String>, bool)>) -> Result<()> {
    let entries = match std::fs::read_dir(dir) {
        // a folder below that another writer (a shard sharing the output) renamed away meanwhile
        Err(e) if e.kind() == std::io::ErrorKind::NotFound && !rel.is_empty() => return Ok(()),
        r => r.map_err(|e| Error::io(dir, e))?,
    };
    for e in entries {
        let e = e.map_err(|e| Error::io(dir, e))?;
        let name = e.file_name().to_string_lossy().into_owned();
        let ty = e.file_type().map_err(|er| Error::io(e.path(), er))?;
        rel.push(name);
        if ty.is_dir() {
            let marked = std::fs::symlink_metadata(e.path().join(crate::paths::MARKER))
                .is_ok_and(|m| m.is_file());
            if marked {
                out.push((rel.clone(), true));
            } else {
                files(&e.path(), rel, out)?;
            }
        } else {
            out.push((rel.clone(), ty.is_symlink()));
        }
        rel.pop();
    }
    Ok(())
}

/// Whether `out` holds any file (an empty folder tree counts as empty).
fn has_files(layout: &Layout, out: &Path) -> Result<bool> {
    let mut all = Vec::new();
    files(out, &mut Vec::new(), &mut all)?;
    Ok(all
        .iter()
        .any(|(p, _)| !(p.len() == 1 && hidden_own(layout, &p[0]))))
}

/// The first file under `out` that is not one of `layout`'s outputs.
fn foreign(layout: &Layout, out: &Path) -> Result<Option<String>> {
    let mut all = Vec::new();
    files(out, &mut Vec::new(), &mut all)?;
    for (parts, special) in &all {
        if parts.len() == 1 && hidden_own(layout, &parts[0]) {
            continue;
        }
        // convert's scan folders, and those of `mix --cache`
        let marked_scans = matches!(layout.command, "convert" | "mix");
        let owned = if marked_scans && parts[0] == "scans" && parts.len() > 1 {
            // a folder carrying lasermix's scan marker (`special` for folders)
            *special
                && std::fs::symlink_metadata(out.join(parts.join("/"))).is_ok_and(|m| m.is_dir())
        } else {
            let mut v: Vec<&str> = parts.iter().map(String::as_str).collect();
            let last = v.len() - 1;
            v[last] = untemp(v[last]);
            // a top-level temporary (another writer's file being written) by the name it becomes
            !special && top_owned(layout, v[0]) && (layout.file)(&v)
        };
        if !owned {
            return Ok(Some(parts.join("/")));
        }
    }
    // empty folders at the top that are not the command's
    for e in std::fs::read_dir(out)
        .map_err(|e| Error::io(out, e))?
        .flatten()
    {
        let name = e.file_name().to_string_lossy().into_owned();
        if !top_owned(layout, untemp(&name)) && !hidden_own(layout, &name) {
            return Ok(Some(name));
        }
    }
    Ok(None)
}

/// Removes `layout`'s outputs from `out` after [`foreign`] found nothing else there.
fn remove_own(layout: &Layout, out: &Path) -> Result<()> {
    for e in std::fs::read_dir(out).map_err(|e| Error::io(out, e))? {
        let e = e.map_err(|e| Error::io(out, e))?;
        let name = e.file_name().to_string_lossy().into_owned();
        if hidden_own(layout, &name) {
            continue;
        }
        let p = e.path();
        let ty = e.file_type().map_err(|er| Error::io(&p, er))?;
        if ty.is_dir() {
            std::fs::remove_dir_all(&p).map_err(|er| Error::io(&p, er))?;
        } else {
            std::fs::remove_file(&p).map_err(|er| Error::io(&p, er))?;
        }
    }
    Ok(())
}

/// Makes `out` (when missing) and checks once that a file can be written in it.
fn create_writable(out: &Path) -> Result<()> {
    std::fs::create_dir_all(out).map_err(|e| Error::io(out, e))?;
    let probe = out.join(".lasermix-write-test");
    std::fs::write(&probe, b"").map_err(|e| Error::io(out, e))?;
    let _ = std::fs::remove_file(&probe);
    Ok(())
}

/// Readies `out` for `layout`'s command: a missing or empty folder is created and checked to be
/// writable; a folder holding files is refused unless `overwrite`, and with it lasermix's previous
/// outputs of that command are removed — anything else there is refused, named, and left alone.
pub fn prepare(out: &Path, overwrite: bool, layout: &Layout) -> Result<()> {
    if check(out, overwrite, layout)? {
        remove_own(layout, out)?;
    }
    create_writable(out)
}

/// [`prepare`]'s refusals, without writing anything: Ok(true) when `overwrite` will remove
/// lasermix's previous outputs there. A command that locks `out` before it writes calls this
/// first, then creates the folder, locks it, and calls [`prepare`].
pub fn check(out: &Path, overwrite: bool, layout: &Layout) -> Result<bool> {
    match std::fs::symlink_metadata(out) {
        Ok(m) if !m.is_dir() && !out.is_dir() => {
            Err(Error::invalid(out, "exists and is not a folder"))
        }
        Ok(_) if has_files(layout, out)? => {
            if !overwrite {
                return Err(Error::invalid(
                    out,
                    format!(
                        "is not empty; pass --overwrite to replace the previous outputs of lasermix {} there, or choose an empty --out",
                        layout.command
                    ),
                ));
            }
            if let Some(f) = foreign(layout, out)? {
                return Err(Error::invalid(
                    out,
                    format!(
                        "--overwrite: {f} is not an output of lasermix {}; nothing was removed (move it away or choose another --out)",
                        layout.command
                    ),
                ));
            }
            Ok(true)
        }
        _ => Ok(false),
    }
}

/// [`prepare`] for one shard of a run whose shards share `out` (on one host or many): the other
/// shards' outputs may be there. `mine` tells the files of this shard (relative parts, temporary
/// names stripped; a marked scan folder by its folder's parts). A file that is not one of
/// `layout`'s outputs is refused, named; files of this shard are refused unless `overwrite`, and
/// with it exactly those are removed — never another shard's.
pub fn prepare_shard(
    out: &Path,
    overwrite: bool,
    layout: &Layout,
    mine: &dyn Fn(&[&str]) -> bool,
) -> Result<()> {
    for (parts, marked) in check_shard(out, overwrite, layout, mine)? {
        let path = out.join(parts.join("/"));
        if marked {
            crate::paths::remove_scan_dir(out, &path)?;
        } else {
            match std::fs::remove_file(&path) {
                // another shard, rerun at the same time, removed a file of the whole set first
                Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
                r => r.map_err(|e| Error::io(&path, e))?,
            }
        }
    }
    create_writable(out)
}

/// [`prepare_shard`]'s refusals, without writing anything: the files of this shard that
/// `overwrite` will remove (and whether each is a marked scan folder).
pub fn check_shard(
    out: &Path,
    overwrite: bool,
    layout: &Layout,
    mine: &dyn Fn(&[&str]) -> bool,
) -> Result<Vec<(Vec<String>, bool)>> {
    match std::fs::symlink_metadata(out) {
        Ok(m) if !m.is_dir() && !out.is_dir() => {
            return Err(Error::invalid(out, "exists and is not a folder"))
        }
        Ok(_) => {}
        Err(_) => return Ok(Vec::new()),
    }
    if let Some(f) = foreign(layout, out)? {
        return Err(Error::invalid(
            out,
            format!(
                "{f} is not an output of lasermix {}: shards share their --out only with the other shards of their run (move it away or choose another --out)",
                layout.command
            ),
        ));
    }
    let mut all = Vec::new();
    files(out, &mut Vec::new(), &mut all)?;
    let own: Vec<(Vec<String>, bool)> = all
        .into_iter()
        .filter(|(parts, _)| {
            let mut v: Vec<&str> = parts.iter().map(String::as_str).collect();
            let last = v.len() - 1;
            v[last] = untemp(v[last]);
            !(v.len() == 1 && hidden_own(layout, v[0])) && mine(&v)
        })
        .collect();
    if let (Some((first, _)), false) = (own.first(), overwrite) {
        return Err(Error::invalid(
            out,
            format!(
                "holds outputs of this shard from an earlier run ({}); pass --overwrite to replace them (only this shard's), or choose another --out",
                first.join("/")
            ),
        ));
    }
    Ok(own)
}

/// Readies `out` for one shard of a command whose shards write only their own shard files,
/// replaced atomically on a rerun (`stats`, `eval`; `mix` shards, which also write per-pair
/// outputs, use [`prepare_shard`]), in a folder the N shards share (on one host or many): a missing folder is created; a folder holding only `layout`'s outputs (other
/// shards' files, a previous merge) is accepted as it is — the shard writes and replaces only its
/// own files; anything else there is refused, named. Nothing is removed.
pub fn prepare_shard_files(out: &Path, layout: &Layout, shard: crate::shard::Shard) -> Result<()> {
    if let Ok(rd) = std::fs::read_dir(out) {
        for e in rd.flatten() {
            let name = e.file_name().to_string_lossy().into_owned();
            let of = name
                .split_once(".shard-")
                .and_then(|(_, r)| r.split_once("-of-"))
                .and_then(|(_, r)| r.split_once('.'))
                .and_then(|(n, _)| n.parse::<usize>().ok());
            if of.is_some_and(|n| n != shard.count) && (layout.file)(&[untemp(&name)]) {
                return Err(Error::invalid(
                    out,
                    format!(
                        "holds {name}, a shard of a run of {} shards, and this is shard {shard}: the shards of one run share a folder (choose another --out, or remove the other run's shard files)",
                        of.unwrap_or(0)
                    ),
                ));
            }
        }
    }
    match std::fs::symlink_metadata(out) {
        Ok(m) if !m.is_dir() && !out.is_dir() => {
            return Err(Error::invalid(out, "exists and is not a folder"));
        }
        Ok(_) => {
            if let Some(f) = foreign(layout, out)? {
                return Err(Error::invalid(
                    out,
                    format!(
                        "{f} is not an output of lasermix {}: the shards of a run share a folder of their own (choose another --out)",
                        layout.command
                    ),
                ));
            }
        }
        Err(_) => {}
    }
    create_writable(out)
}

/// Readies the folder of a finished set of shards for their merge: anything that is not one of
/// `layout`'s outputs is refused, named; a previous merge's outputs are removed (the shard files
/// are kept), so that the merge leaves exactly what one unsharded run writes beside them.
pub fn prepare_merge(out: &Path, layout: &Layout) -> Result<()> {
    if let Some(f) = foreign(layout, out)? {
        return Err(Error::invalid(
            out,
            format!(
                "{f} is not an output of lasermix {}; nothing was merged (move it away)",
                layout.command
            ),
        ));
    }
    for e in std::fs::read_dir(out).map_err(|e| Error::io(out, e))? {
        let e = e.map_err(|e| Error::io(out, e))?;
        let name = e.file_name().to_string_lossy().into_owned();
        if hidden_own(layout, &name) || name.contains(".shard-") {
            continue;
        }
        let p = e.path();
        let ty = e.file_type().map_err(|er| Error::io(&p, er))?;
        if ty.is_dir() {
            std::fs::remove_dir_all(&p).map_err(|er| Error::io(&p, er))?;
        } else {
            std::fs::remove_file(&p).map_err(|er| Error::io(&p, er))?;
        }
    }
    create_writable(out)
}

/// The fingerprints of the manifests in `cache` (`manifest.json` and the shard manifests), or,
/// without any, of the finished scan folders an interrupted run left.
fn cache_fingerprints(cache: &Path) -> Vec<(String, String)> {
    let mut fps = Vec::new();
    let Ok(rd) = std::fs::read_dir(cache) else {
        return fps;
    };
    for e in rd.flatten() {
        let name = e.file_name().to_string_lossy().into_owned();
        if name == "manifest.json"
            || (name.starts_with("manifest.shard-") && name.ends_with(".json"))
        {
            if let Ok(m) = crate::cache::manifest::read_manifest(&e.path()) {
                fps.push((name, m.fingerprint));
            }
        }
    }
    if fps.is_empty() {
        let mut all = Vec::new();
        let _ = files(&cache.join("scans"), &mut Vec::new(), &mut all);
        for (parts, _) in all.iter().filter(|(_, marked)| *marked) {
            let meta = cache.join("scans").join(parts.join("/")).join("meta.json");
            let fp = std::fs::read(&meta)
                .ok()
                .and_then(|b| serde_json::from_slice::<serde_json::Value>(&b).ok())
                .and_then(|v| v.get("fingerprint")?.as_str().map(str::to_owned));
            if let Some(fp) = fp {
                fps.push((format!("scans/{}/meta.json", parts.join("/")), fp));
                break;
            }
        }
    }
    fps
}

/// `convert`'s guard for `cache`, whose run has parameter fingerprint `fingerprint`: a cache of
/// the same parameters (shards included) is resumed as it is; one of other parameters is refused
/// unless `overwrite`. Other files may share the folder. Nothing is written or created here:
/// [`ready_cache`] does that once the command has checked everything else, so that a refused run
/// leaves no folder behind.
pub fn check_cache(cache: &Path, fingerprint: &str, overwrite: bool) -> Result<()> {
    let other = cache_fingerprints(cache)
        .into_iter()
        .find(|(_, fp)| fp != fingerprint);
    if let (Some((file, _)), false) = (&other, overwrite) {
        return Err(Error::invalid(
            cache,
            format!(
                "holds a cache made with other parameters ({file}); pass --overwrite to replace it, or choose another --out"
            ),
        ));
    }
    Ok(())
}

/// Readies a cache that [`check_cache`] accepted: with `overwrite`, lasermix's previous cache
/// outputs are removed first (marked scan folders, manifests, previews; everything else is kept);
/// a missing folder is created, and checked once to be writable.
pub fn ready_cache(cache: &Path, overwrite: bool) -> Result<()> {
    if overwrite && cache.is_dir() {
        remove_cache(cache)?;
    }
    create_writable(cache)
}

/// Removes a cache's own outputs: manifests, `preview/*.png`, and the scan folders under `scans/`
/// that carry lasermix's marker ([`crate::paths::remove_scan_dir`]); everything else is kept.
fn remove_cache(cache: &Path) -> Result<()> {
    let rm = |p: &Path| std::fs::remove_file(p).map_err(|e| Error::io(p, e));
    for e in std::fs::read_dir(cache)
        .map_err(|e| Error::io(cache, e))?
        .flatten()
    {
        let name = e.file_name().to_string_lossy().into_owned();
        let is_file = e.file_type().is_ok_and(|t| t.is_file());
        if is_file && (CONVERT.file)(&[name.as_str()]) {
            rm(&e.path())?;
        }
    }
    let preview = cache.join("preview");
    if std::fs::symlink_metadata(&preview).is_ok_and(|m| m.is_dir()) {
        for e in std::fs::read_dir(&preview)
            .map_err(|e| Error::io(&preview, e))?
            .flatten()
        {
            let name = e.file_name().to_string_lossy().into_owned();
            if e.file_type().is_ok_and(|t| t.is_file()) && name.ends_with(".png") {
                rm(&e.path())?;
            }
        }
    }
    let scans = cache.join("scans");
    if std::fs::symlink_metadata(&scans).is_ok_and(|m| m.is_dir()) {
        let mut all = Vec::new();
        files(&scans, &mut Vec::new(), &mut all)?;
        for (parts, _) in all.iter().filter(|(_, marked)| *marked) {
            let dir = scans.join(parts.join("/"));
            if std::fs::symlink_metadata(&dir).is_ok_and(|m| m.is_dir()) {
                crate::paths::remove_scan_dir(cache, &dir)?;
            }
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A shard starting while another shard writes its record at the top of the shared folder
    /// sees that file by its temporary name: it is that shard's, not a foreign file (found by a
    /// CI run: `mix --shard 2/3` refused `.mix.shard-0-of-3.json.cJSoZE.lasermix.tmp`).
    #[test]
    fn another_shards_top_level_temporary_is_not_foreign() {
        let d = tempfile::tempdir().unwrap();
        let out = d.path();
        std::fs::write(out.join(".mix.shard-0-of-3.json.cJSoZE.lasermix.tmp"), b"{").unwrap();
        std::fs::write(out.join(".stats.shard-0-of-3.json.Ab12.lasermix.tmp"), b"{").unwrap();
        assert_eq!(
            foreign(&MIX, out).unwrap(),
            Some(".stats.shard-0-of-3.json.Ab12.lasermix.tmp".into())
        );
        std::fs::remove_file(out.join(".stats.shard-0-of-3.json.Ab12.lasermix.tmp")).unwrap();
        assert_eq!(foreign(&MIX, out).unwrap(), None);
        let shard = crate::shard::Shard::new(2, 3).unwrap();
        check_shard(out, false, &MIX, &|p: &[&str]| {
            p.first()
                .is_some_and(|n| n.starts_with(&crate::shard::file_name("mix", shard, "")))
        })
        .unwrap();
        let s = tempfile::tempdir().unwrap();
        std::fs::write(
            s.path().join(".stats.shard-0-of-3.json.Ab12.lasermix.tmp"),
            b"{",
        )
        .unwrap();
        prepare_shard_files(s.path(), &STATS, shard).unwrap();
    }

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

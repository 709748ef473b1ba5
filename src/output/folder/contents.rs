//! What an output folder holds, read against a [`Layout`]: every file in it (a marked scan folder
//! as one entry), whether it holds any file at all, and the first file or top-level entry that is
//! not one of the layout's outputs ([`foreign`]), which every guard refuses, named.

use super::layout::{hidden_own, top_owned, untemp, Layout};
use crate::core::error::{Advice, Error, Result};
use std::path::Path;

/// Every file under `dir` (relative parts), symlinks counted as files.
pub(super) fn files(
    dir: &Path,
    rel: &mut Vec<String>,
    out: &mut Vec<(Vec<String>, bool)>,
) -> Result<()> {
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
            let marked = std::fs::symlink_metadata(e.path().join(crate::input::paths::MARKER))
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
pub(super) fn has_files(layout: &Layout, out: &Path) -> Result<bool> {
    let mut all = Vec::new();
    files(out, &mut Vec::new(), &mut all)?;
    Ok(all
        .iter()
        .any(|(p, _)| !(p.len() == 1 && hidden_own(layout, &p[0]))))
}

/// Refuses `out` when it holds a file that is not one of `layout`'s outputs ([`foreign`]), naming
/// it: "`before`FILE is not an output of lasermix COMMAND`after`".
pub(super) fn refuse_foreign(
    layout: &Layout,
    out: &Path,
    after: &str,
    advice: Option<Advice>,
) -> Result<()> {
    match foreign(layout, out)? {
        Some(f) => Err(Error::Invalid {
            path: out.to_path_buf(),
            message: format!("{f} is not an output of lasermix {}{after}", layout.command),
            advice,
        }),
        None => Ok(()),
    }
}

/// The first file under `out` that is not one of `layout`'s outputs.
pub(super) fn foreign(layout: &Layout, out: &Path) -> Result<Option<String>> {
    let mut all = Vec::new();
    files(out, &mut Vec::new(), &mut all)?;
    let mix = layout.command == "mix";
    // a convert cache is no mix output: a mix's manifests come with its mix.jsonl (or its shards'
    // records), and `mix --cache` names its scan folders by output number, `scans/NNNNNN`
    // (`mix --overwrite` removed a convert cache, manifest, scans and previews, as its own)
    let mix_index = mix
        && all
            .iter()
            .any(|(p, _)| p.len() == 1 && (p[0] == "mix.jsonl" || p[0].starts_with("mix.shard-")));
    for (parts, special) in &all {
        if parts.len() == 1 && hidden_own(layout, &parts[0]) {
            continue;
        }
        // convert's scan folders, and those of `mix --cache`
        let marked_scans = matches!(layout.command, "convert" | "mix");
        let owned = if mix
            && parts.len() == 1
            && (parts[0] == crate::output::cache::files::MANIFEST
                || parts[0].starts_with("manifest.shard-"))
            && !mix_index
        {
            false
        } else if marked_scans && parts[0] == "scans" && parts.len() > 1 {
            // a folder carrying lasermix's scan marker (`special` for folders)
            let numbered = parts.len() == 2 && parts[1].bytes().all(|b| b.is_ascii_digit());
            *special
                && (!mix || numbered)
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

//! `split import`: existing lists (lasermix ids, LaserMix's lists, nuScenes tokens, mmdet3d
//! pickles) rewritten in another format and, with a complement, completed by the unlabeled lists
//! that LaserMix's published (labeled-only) lists lack.

use super::files::{file_name, list_bytes, read_any, Format};
use crate::core::error::{Advice, Error, Result};
use crate::input::dataset::Dataset;
use crate::input::lists;
use serde::Serialize;
use std::collections::{BTreeMap, HashSet};
use std::path::{Path, PathBuf};

/// What `import` did with one file.
#[derive(Clone, Debug, Serialize)]
pub struct Imported {
    /// the list read, as given
    pub file: String,
    /// the file name it was written under in the output folder
    pub written: String,
    /// the scans written: the list's entries found in the dataset
    pub scans: usize,
    /// the entries that name no scan of the dataset (left out): ids, tokens or `SS/FFFFFF`
    pub missing: Vec<String>,
    /// with a complement: the unlabeled list written beside it
    #[serde(skip_serializing_if = "Option::is_none")]
    pub unlabeled: Option<Complement>,
}

/// The unlabeled list `import` wrote for a labeled one: every scan of the subset it does not name.
#[derive(Clone, Debug, Serialize)]
pub struct Complement {
    /// the file name it was written under in the output folder
    pub written: String,
    /// the scans it lists
    pub scans: usize,
}

/// The name `import` writes a list `name` under in `format`, so that `split check` pairs it as
/// it pairs the lists `split` writes:
/// - mmdet3d: the stem with `.pkl`, an unlabeled text list's `_unlabeled` as `-unlabeled`
///   (`X_10pct.txt` → `X_10pct.pkl`, `X_10pct_unlabeled.txt` → `X_10pct-unlabeled.pkl`);
/// - ids and LaserMix lists from a pickle: `.txt`, mmdet3d's `<dataset>_infos_train.<p>` as the
///   text split's `<dataset>_<p>pct`, and `-unlabeled` as `_unlabeled`
///   (`X_infos_train.10-unlabeled.pkl` → `X_10pct_unlabeled.txt`);
/// - a text list into a text format keeps its name.
fn imported_name(name: &str, format: Format) -> String {
    if format == Format::Mmdet3d {
        let stem = name.trim_end_matches(".txt").trim_end_matches(".pkl");
        return match stem.strip_suffix("_unlabeled") {
            Some(s) => format!("{s}-unlabeled.pkl"),
            None => format!("{stem}.pkl"),
        };
    }
    let Some(stem) = name.strip_suffix(".pkl") else {
        return name.to_string();
    };
    let (stem, unlabeled) = match stem.strip_suffix("-unlabeled") {
        Some(s) => (s, "_unlabeled"),
        None => (stem, ""),
    };
    let stem = match stem.rsplit_once("_infos_train.") {
        Some((prefix, p)) if crate::split::Ratio::parse(p).is_ok() => format!("{prefix}_{p}pct"),
        _ => stem.to_string(),
    };
    format!("{stem}{unlabeled}.txt")
}

/// The name of the unlabeled list beside the imported labeled list `written`:
/// `X_10pct.txt` → `X_10pct_unlabeled.txt` (the name `split check` pairs it with),
/// `X.pkl` → `X-unlabeled.pkl` (as mmdet3d's `…infos_train.10.pkl` / `…10-unlabeled.pkl`).
fn complement_name(written: &str) -> String {
    match written.strip_suffix(".pkl") {
        Some(stem) => format!("{stem}-unlabeled.pkl"),
        None => format!("{}_unlabeled.txt", written.trim_end_matches(".txt")),
    }
}

/// Rewrites existing lists (any format) as `out/<same name>` in `format`, in their order. With
/// `complement` (the dataset indices of a subset), each list is taken as a labeled list and the
/// scans of the subset it does not name are written beside it as its unlabeled list, in dataset
/// order (`complement_name`): what LaserMix's published lists, which name only the labeled scans,
/// lack for `split check`. Every list is read and every name checked before anything is written:
/// two outputs of one name, an output that would replace an input list, or (with `complement`) an
/// input that is itself an unlabeled list are refused. A list of the same name already in `out`
/// is replaced only with `overwrite` (the folder's other files are left as they are).
pub fn import(
    ds: &Dataset,
    files: &[PathBuf],
    out: &Path,
    format: Format,
    complement: Option<&[usize]>,
    overwrite: bool,
) -> Result<Vec<Imported>> {
    let mut report = Vec::new();
    let mut writes: Vec<(String, Vec<u8>, &PathBuf)> = Vec::new();
    for f in files {
        if lists::is_stream(f) {
            return Err(Error::invalid(
                f,
                "split import writes each list under its own file name: give the list as a file, not a pipe or `-`",
            ));
        }
        let resolved = lists::resolve(ds, &read_any(f)?);
        let name = imported_name(&file_name(f), format);
        writes.push((name.clone(), list_bytes(ds, &resolved.indices, format)?, f));
        let unlabeled = match complement {
            None => None,
            Some(universe) => {
                if name.ends_with("_unlabeled.txt") || name.ends_with("-unlabeled.pkl") {
                    return Err(Error::invalid(
                        f,
                        "is an unlabeled list already; the complement is taken of labeled lists",
                    ));
                }
                let named: HashSet<usize> = resolved.indices.iter().copied().collect();
                let rest: Vec<usize> = universe
                    .iter()
                    .copied()
                    .filter(|i| !named.contains(i))
                    .collect();
                let cname = complement_name(&name);
                writes.push((cname.clone(), list_bytes(ds, &rest, format)?, f));
                Some(Complement {
                    written: cname,
                    scans: rest.len(),
                })
            }
        };
        report.push(Imported {
            file: f.display().to_string(),
            written: name,
            scans: resolved.indices.len(),
            missing: resolved.missing,
            unlabeled,
        });
    }
    let inputs: Vec<PathBuf> = files
        .iter()
        .map(|f| crate::output::folder::resolve(f))
        .collect::<Result<_>>()?;
    let mut names: BTreeMap<&str, &PathBuf> = BTreeMap::new();
    for (name, _, from) in &writes {
        if let Some(other) = names.insert(name, from) {
            return Err(Error::invalid(
                out.join(name),
                format!(
                    "would be written for both {} and {}; import them into different folders",
                    other.display(),
                    from.display()
                ),
            ));
        }
        if inputs.contains(&crate::output::folder::resolve(&out.join(name))?) {
            return Err(Error::advised(
                out.join(name),
                "is one of the lists being imported; writing it would replace it",
                Advice::Elsewhere,
            ));
        }
    }
    // everything is checked: the folder is created and held under its writers' lock (as every
    // command that writes a folder holds it) from the first list to the last
    let _lock = crate::output::folder::lock_out(out, None, &crate::output::lock::SPLIT)?;
    // a list of the same name already there is replaced only when asked (other files stay)
    if let Some((name, _, _)) = writes
        .iter()
        .find(|(name, _, _)| !overwrite && std::fs::symlink_metadata(out.join(name)).is_ok())
    {
        return Err(Error::advised(
            out.join(name),
            "exists; split import replaces a list of the same name only when told to",
            Advice::OverwriteOrElsewhere,
        ));
    }
    for (name, bytes, _) in &writes {
        crate::core::atomic::write(&out.join(name), bytes)?;
    }
    Ok(report)
}

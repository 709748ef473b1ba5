//! The one way shard files become one set: every merge (a cache's manifests, mix's records,
//! stats and eval records) finds the files `STEM.shard-I-of-N.EXT` of a folder
//! ([`complete_set`]), reads each, checks that it records the shard its name says
//! ([`check_recorded`]) and that it agrees with the first shard ([`differs`] names what does
//! not), one shard in memory at a time beside the sum ([`fold_set`]). Shards given as records
//! rather than by file names (stats folders named one by one) are checked by [`check_records`].

use super::shard::{Dealt, Shard, ShardRecord};
use crate::core::error::{Error, Result};
use std::path::{Path, PathBuf};

/// The shard files `STEM.shard-I-of-N.EXT` in `dir`, checked to make one complete set of N
/// (each of 0…N−1 exactly once, one N, each a regular file, not a link), in shard order. An incomplete set is an error naming
/// the shards found and, at most 20 of them, those missing.
pub fn complete_set(dir: &Path, stem: &str, ext: &str) -> Result<Vec<(Shard, PathBuf)>> {
    let prefix = format!("{stem}.shard-");
    let suffix = format!(".{ext}");
    let mut found: Vec<(usize, usize, PathBuf)> = Vec::new();
    for e in std::fs::read_dir(dir).map_err(|e| Error::io(dir, e))? {
        let p = e.map_err(|e| Error::io(dir, e))?.path();
        let name = p
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        let Some(rest) = name
            .strip_prefix(&prefix)
            .and_then(|r| r.strip_suffix(&suffix))
        else {
            continue;
        };
        if let Some((i, n)) = rest.split_once("-of-") {
            if let (Ok(i), Ok(n)) = (i.parse(), n.parse()) {
                // a shard's files are written by lasermix in place, never links: a link could
                // bring another folder's (or anyone's) file into the set
                let meta = std::fs::symlink_metadata(&p).map_err(|e| Error::io(&p, e))?;
                if !meta.is_file() {
                    return Err(Error::invalid(
                        &p,
                        "is not a regular file (a link, or a folder); the files of a shard are written in place by lasermix: not merging",
                    ));
                }
                found.push((i, n, p));
            }
        }
    }
    if found.is_empty() {
        return Err(Error::invalid(
            dir,
            format!("no {stem}.shard-I-of-N.{ext} files to merge"),
        ));
    }
    found.sort();
    // N comes from file names: compared with the files found, never allocated from
    let n = found[0].1;
    let complete = found.len() == n && found.iter().enumerate().all(|(k, s)| s.0 == k && s.1 == n);
    if !complete {
        let listed: Vec<String> = found.iter().map(|s| format!("{}/{}", s.0, s.1)).collect();
        let missing: Vec<String> = if found.iter().all(|s| s.1 == n) {
            let mut v: Vec<String> = (0..n)
                .filter(|k| !found.iter().any(|s| s.0 == *k))
                .take(21)
                .map(|k| match crate::output::shard::Shard::new(k, n) {
                    Some(s) => format!(
                        "{k}/{n} ({})",
                        crate::output::shard::file_name(stem, s, ext)
                    ),
                    None => format!("{k}/{n}"),
                })
                .collect();
            if v.len() > 20 {
                v[20] = "…".into();
            }
            v
        } else {
            Vec::new()
        };
        let missing = if missing.is_empty() {
            String::new()
        } else {
            format!(
                "; missing: shard {}; rerun those shards",
                missing.join(", ")
            )
        };
        return Err(Error::invalid(
            dir,
            format!(
                "the {stem}.shard-I-of-N.{ext} files do not make one complete set of {n} (found shard {}){missing}",
                listed.join(", ")
            ),
        ));
    }
    Ok(found
        .into_iter()
        .map(|(index, count, p)| (Shard { index, count }, p))
        .collect())
}

/// The file `path`, named as shard `named`, must record that shard.
pub fn check_recorded(path: &Path, named: Shard, recorded: Option<Shard>) -> Result<()> {
    if recorded == Some(named) {
        return Ok(());
    }
    Err(Error::invalid(
        path,
        format!(
            "records shard {}, but its name says {named}; not merging",
            recorded.map_or("none".into(), |s| s.to_string())
        ),
    ))
}

/// Every shard of a set must have dealt what the first did (`seen` holds the first's): a shard
/// run on another selection, or on the dataset after it changed, deals other scans.
pub fn check_dealt(
    path: &Path,
    first: &Path,
    seen: &mut Option<Option<Dealt>>,
    dealt: Option<Dealt>,
) -> Result<()> {
    match seen {
        None => {
            *seen = Some(dealt);
            Ok(())
        }
        Some(d) if *d == dealt => Ok(()),
        Some(d) => {
            let scans = |d: Option<Dealt>| {
                d.map_or("scans it did not record".into(), |d| {
                    format!("{} scans (ids hash {:016x})", d.items, d.ids_hash)
                })
            };
            Err(Error::invalid(
                path,
                format!(
                    "its run dealt {} among its shards, and that of {} {}: the shards ran on \
                     other selections, or on the dataset before and after it changed; only the \
                     shards of one run merge",
                    scans(dealt),
                    first.display(),
                    scans(*d),
                ),
            ))
        }
    }
}

/// A shard's record whose `what` differs from that of the first shard's (`first`): only the
/// shards of one run of `command` merge.
pub fn differs(path: &Path, first: &Path, what: &str, command: &str) -> Error {
    differs_at(path, first, what, command, None)
}

/// [`differs`], saying where (`detail`: the fields that differ, as
/// [`differences`] gives it).
pub fn differs_at(
    path: &Path,
    first: &Path,
    what: &str,
    command: &str,
    detail: Option<String>,
) -> Error {
    let (verb, that) = if what.ends_with('s') {
        ("differ", "those")
    } else {
        ("differs", "that")
    };
    Error::invalid(
        path,
        format!(
            "its {what} {verb} from {that} of {}{}: only the shards of one {command} run merge",
            first.display(),
            detail.map_or(String::new(), |d| format!(" ({d})"))
        ),
    )
}

/// The fields in which two JSON records differ, as `a.b.c: X here, Y there` (`here`: `b`, the
/// shard that differs; `there`: `a`, the first shard), the first 3 joined by `; `, or None where
/// they are equal. A `dealt` stamp (what the shards deal, [`crate::output::shard::Dealt`]) is
/// named only where nothing else differs: another selection changes it too.
pub fn differences(a: &serde_json::Value, b: &serde_json::Value) -> Option<String> {
    use serde_json::Value;
    fn walk(a: &Value, b: &Value, at: &mut Vec<String>, out: &mut Vec<(bool, String)>) {
        match (a, b) {
            (Value::Object(x), Value::Object(y)) => {
                let keys: std::collections::BTreeSet<&String> = x.keys().chain(y.keys()).collect();
                for k in keys {
                    let null = Value::Null;
                    let (u, v) = (x.get(k).unwrap_or(&null), y.get(k).unwrap_or(&null));
                    at.push(k.clone());
                    walk(u, v, at, out);
                    at.pop();
                }
            }
            _ if a == b => {}
            _ => out.push((
                at.iter().any(|k| k == "dealt"),
                format!("{}: {b} here, {a} there", at.join(".")),
            )),
        }
    }
    let mut all = Vec::new();
    walk(a, b, &mut Vec::new(), &mut all);
    let chosen: Vec<&str> = match all.iter().any(|(dealt, _)| !dealt) {
        true => all
            .iter()
            .filter(|(d, _)| !d)
            .map(|(_, s)| s.as_str())
            .collect(),
        false => all.iter().map(|(_, s)| s.as_str()).collect(),
    };
    (!chosen.is_empty()).then(|| {
        let more = chosen.len().saturating_sub(3);
        let mut text = chosen[..chosen.len().min(3)].join("; ");
        if more > 0 {
            text.push_str(&format!("; and {more} more"));
        }
        text
    })
}

/// Reads the complete set `STEM.shard-I-of-N.EXT` of `dir` in shard order, each file by `read`,
/// checks that each records the shard its name says (`recorded`), and folds them into one value:
/// `fold(None, …)` for shard 0, `fold(Some(acc), …)` for the others, with the first shard's path
/// for [`differs`]. One record is in memory at a time beside the fold.
pub fn fold_set<R, A>(
    dir: &Path,
    stem: &str,
    ext: &str,
    mut read: impl FnMut(Shard, &Path) -> Result<R>,
    recorded: impl Fn(&R) -> Option<ShardRecord>,
    mut fold: impl FnMut(Option<(A, &Path)>, Shard, &Path, R) -> Result<A>,
) -> Result<A> {
    let set = complete_set(dir, stem, ext)?;
    let mut acc: Option<A> = None;
    let mut dealt = None;
    for (shard, path) in &set {
        let r = read(*shard, path)?;
        let rec = recorded(&r);
        check_recorded(path, *shard, rec.map(ShardRecord::shard))?;
        let first = set[0].1.as_path();
        check_dealt(path, first, &mut dealt, rec.and_then(|r| r.dealt))?;
        acc = Some(fold(acc.map(|a| (a, first)), *shard, path, r)?);
    }
    // complete_set returns at least one shard
    acc.ok_or_else(|| Error::invalid(dir, format!("no {stem}.shard-I-of-N.{ext} files to merge")))
}

/// Shards given as records (`path` and the shard it records): each must record one, all of one
/// N, each of 0…N−1 exactly once. Missing and repeated shards are named.
pub fn check_records(parts: &[(PathBuf, Option<Shard>)]) -> Result<()> {
    let Some(first) = parts.first() else {
        return Ok(());
    };
    let mut n = None;
    let mut seen: std::collections::BTreeMap<usize, &Path> = Default::default();
    for (path, shard) in parts {
        let Some(sh) = *shard else {
            return Err(Error::invalid(
                path,
                "is not a shard (it records no shard): only the shards of one run merge",
            ));
        };
        if *n.get_or_insert(sh.count) != sh.count {
            return Err(Error::invalid(
                path,
                format!(
                    "is shard {sh}, but {} is a shard of {}: only the shards of one run merge",
                    first.0.display(),
                    n.unwrap_or(0)
                ),
            ));
        }
        if let Some(other) = seen.insert(sh.index, path) {
            return Err(Error::invalid(
                path,
                format!(
                    "is shard {sh}, as {} is: each shard merges once",
                    other.display()
                ),
            ));
        }
    }
    let n = n.unwrap_or(0);
    if seen.len() != n {
        let missing: Vec<String> = (0..n)
            .filter(|k| !seen.contains_key(k))
            .take(20)
            .map(|k| format!("{k}/{n}"))
            .collect();
        return Err(Error::invalid(
            &first.0,
            format!(
                "the shards do not make one complete set of {n}; missing: shard {}",
                missing.join(", ")
            ),
        ));
    }
    Ok(())
}

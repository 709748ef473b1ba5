//! Paths built from untrusted data. A dataset's contents choose names — scan ids, tokens, topics,
//! file stems, manifest entries — but never where lasermix writes, reads or deletes: every name
//! taken from a dataset becomes a path component through [`component`], an injective
//! percent-encoding whose output is always one plain, non-hidden file name; paths read back from
//! lasermix's own files (a cache manifest) are checked by [`relative`]; and [`inside`] checks,
//! after resolving symlinks, that a path lies under its root. Scan folders carry a marker file
//! ([`MARKER`]), and [`remove_scan_dir`] deletes nothing without it. [`printable`] escapes names for
//! the terminal.

use crate::core::error::{Error, Result};
use crate::core::kind::Kind;
use std::borrow::Cow;
use std::path::{Component, Path, PathBuf};

/// `path` as a manifest records it: as typed, less `.` components and a trailing `/` (`data/`
/// and `./data` are `data`), so that the same command gives the same bytes wherever it runs.
pub fn tidy(path: &Path) -> String {
    let p: PathBuf = path
        .components()
        .filter(|c| *c != Component::CurDir)
        .collect();
    if p.as_os_str().is_empty() {
        ".".into()
    } else {
        p.display().to_string()
    }
}

/// Whether two recorded roots name one place: the same text, or the same folder once symlinks
/// and relative paths are resolved from here (`data` and `$PWD/data`).
pub fn same_root(a: &str, b: &str) -> bool {
    let resolved = |s: &str| Path::new(s).canonicalize().ok();
    a == b || resolved(a).is_some_and(|r| Some(r) == resolved(b))
}

/// The file that marks a folder as a scan folder lasermix made (and may therefore delete).
pub const MARKER: &str = ".lasermix-scan";

/// Whether `s` may be used as a path component as it is: non-empty, not `.` or `..`, not hidden
/// (no leading `.`), and made only of ASCII letters, digits, `.`, `_` and `-`.
pub fn is_plain(s: &str) -> bool {
    !s.is_empty()
        && !s.starts_with('.')
        && s.bytes()
            .all(|b| b.is_ascii_alphanumeric() || matches!(b, b'.' | b'_' | b'-'))
}

/// `s` as one safe path component. Plain names ([`is_plain`]) are kept as they are; in any other
/// name every byte outside `[A-Za-z0-9._-]`, `%` itself, and a leading `.` are written `%XX` (upper
/// hex), and the empty name is written `%`. The encoding is injective (decoding `%XX` gives the
/// name back), so two different names never share a folder, and its output is never empty, `.`,
/// `..`, hidden, or holds a separator, NUL or control character.
pub fn component(s: &str) -> Cow<'_, str> {
    if is_plain(s) {
        return Cow::Borrowed(s);
    }
    if s.is_empty() {
        return Cow::Borrowed("%");
    }
    let mut out = String::with_capacity(s.len() * 3);
    for (i, b) in s.bytes().enumerate() {
        let keep = b.is_ascii_alphanumeric() || matches!(b, b'_' | b'-') || (b == b'.' && i > 0);
        if keep {
            out.push(b as char);
        } else {
            out.push_str(&format!("%{b:02X}"));
        }
    }
    Cow::Owned(out)
}

/// The folder of a scan under `scans/`, each part of its id made a safe path component by
/// [`component`]: `SS/FFFFFF` (KITTI) → `SS/FFFFFF`, a nuScenes token → itself, an
/// MCAP `<topic>/<index>` → `<encoded topic>/<index>` (`/kitti/velodyne_points/3` →
/// `%2Fkitti%2Fvelodyne_points/3`). Injective: two scans of one dataset never share a folder.
pub fn scan_dir(kind: Kind, id: &str) -> String {
    let split = match kind {
        Kind::Mcap => id.rsplit_once('/'),
        Kind::NuScenes => None,
        Kind::SemanticKitti | Kind::ScribbleKitti => id.split_once('/'),
    };
    match split {
        Some((a, b)) => format!("{}/{}", component(a), component(b)),
        None => component(id).into_owned(),
    }
}

/// A relative path read from lasermix's own files (a manifest's `dir`): accepted only when it is
/// made of plain components ([`is_plain`], or `%`-encoded ones as [`component`] writes them), with
/// no root, `.` or `..`.
pub fn relative(path: &Path, value: &str) -> Result<PathBuf> {
    let bad = |why: &str| {
        Error::invalid(
            path,
            format!("{value:?} is not a safe relative path: {why}"),
        )
    };
    if value.is_empty() {
        return Err(bad("empty"));
    }
    let mut out = PathBuf::new();
    for part in value.split('/') {
        let encoded_ok = !part.is_empty()
            && !part.starts_with('.')
            && part
                .bytes()
                .all(|b| b.is_ascii_alphanumeric() || matches!(b, b'.' | b'_' | b'-' | b'%'));
        if !encoded_ok {
            return Err(bad("each part must be a plain file name"));
        }
        out.push(part);
    }
    Ok(out)
}

/// The folder meant where `dir` was given one to `depth` levels too deep into a layout whose
/// top folder is `top` (`DIR/sequences/00` for `DIR`, however spelled: `.`, `..`, a link): the
/// parent of the first of `dir` and its `depth - 1` ancestors named `top`, once resolved.
pub fn folder_meant(dir: &Path, top: &str, depth: usize) -> Option<PathBuf> {
    let resolved = std::fs::canonicalize(dir).unwrap_or_else(|_| dir.to_path_buf());
    resolved
        .ancestors()
        .take(depth)
        .find(|a| a.file_name().is_some_and(|n| n == top))
        .and_then(Path::parent)
        .map(Path::to_path_buf)
}

/// Checks that `path` lies under `root` once symlinks are resolved: its deepest existing ancestor
/// (the path itself where it exists) is canonicalised and compared with the canonical root.
/// Returns `path` unchanged. `what` names the root in the error (e.g. "the cache").
pub fn inside(root: &Path, path: &Path, what: &str) -> Result<PathBuf> {
    let croot = root.canonicalize().map_err(|e| Error::io(root, e))?;
    let mut probe = path;
    let mut rest = Vec::new();
    let resolved = loop {
        match probe.canonicalize() {
            Ok(c) => break c,
            Err(_) => match (probe.parent(), probe.file_name()) {
                (Some(parent), Some(name)) => {
                    rest.push(name.to_owned());
                    probe = parent;
                }
                _ => return Err(Error::invalid(path, format!("not inside {what}"))),
            },
        }
    };
    let lexical_ok = rest
        .iter()
        .all(|n| !matches!(Path::new(n).components().next(), Some(Component::ParentDir)));
    if !lexical_ok || !resolved.starts_with(&croot) {
        return Err(Error::invalid(
            path,
            format!("lies outside {what} ({})", root.display()),
        ));
    }
    Ok(path.to_path_buf())
}

/// Makes a scan folder `dir` under `root` (checked with [`inside`]) and marks it as lasermix's.
/// The folder appears with its marker already in it: it is made under a temporary name beside
/// `dir`, marked, and renamed into place, so that a run killed at any moment leaves either no
/// folder or a marked one (which a rerun may delete), never an unmarked one.
pub fn create_scan_dir(root: &Path, dir: &Path) -> Result<()> {
    let parent = dir
        .parent()
        .ok_or_else(|| Error::invalid(dir, "a scan folder needs a parent"))?;
    // nothing below `root` is created before the nearest folder that exists is known to lie
    // inside it (a `scans` link leading elsewhere is refused without a folder made there)
    std::fs::create_dir_all(root).map_err(|e| Error::io(root, e))?;
    let mut existing = parent;
    while std::fs::symlink_metadata(existing).is_err() {
        existing = existing.parent().unwrap_or(root);
    }
    inside(root, existing, "the output")?;
    std::fs::create_dir_all(parent).map_err(|e| Error::io(parent, e))?;
    inside(root, parent, "the output")?;
    let name = dir
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    remove_stale_temps(parent, &name);
    let tmp = tempfile::Builder::new()
        .prefix(&format!(".{name}."))
        .suffix(crate::core::atomic::TEMP_SUFFIX)
        .tempdir_in(parent)
        .map_err(|e| Error::io(parent, e))?;
    let marker = tmp.path().join(MARKER);
    std::fs::write(&marker, b"a scan folder written by lasermix\n")
        .map_err(|e| Error::io(&marker, e))?;
    std::fs::rename(tmp.path(), dir).map_err(|e| Error::io(dir, e))?;
    // renamed away: nothing left for the guard to remove
    let _ = tmp.keep();
    Ok(())
}

/// Removes the temporary folders that a killed run left for scan folder `name` in `parent`:
/// lasermix's own temporary names for it ([`crate::core::atomic::is_temp_for`]) that carry its marker
/// or are still empty, nothing else. (One writer holds the cache, and shards never share a scan, so no live writer
/// owns them.)
fn remove_stale_temps(parent: &Path, name: &str) {
    let Ok(rd) = std::fs::read_dir(parent) else {
        return;
    };
    for e in rd.flatten() {
        let entry = e.file_name().to_string_lossy().into_owned();
        let is_dir = e.file_type().is_ok_and(|t| t.is_dir());
        let marked = std::fs::symlink_metadata(e.path().join(MARKER)).is_ok_and(|m| m.is_file());
        if !is_dir || !crate::core::atomic::is_temp_for(&entry, name) {
            continue;
        }
        // marked, or still empty (killed before its marker was written); anything else stays
        let _ = if marked {
            std::fs::remove_dir_all(e.path())
        } else {
            std::fs::remove_dir(e.path())
        };
    }
}

/// Removes the scan folder `dir` (and all it holds) when it exists: only a real directory (not a
/// symlink) under `root` that carries lasermix's [`MARKER`]. Anything else at `dir` is an error and
/// is left alone.
pub fn remove_scan_dir(root: &Path, dir: &Path) -> Result<()> {
    let meta = match std::fs::symlink_metadata(dir) {
        Ok(m) => m,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(()),
        Err(e) => return Err(Error::io(dir, e)),
    };
    if !meta.is_dir() {
        return Err(Error::invalid(
            dir,
            "exists and is not a folder lasermix made (a file or a symlink); not deleting it",
        ));
    }
    inside(root, dir, "the output")?;
    let marker = dir.join(MARKER);
    if !std::fs::symlink_metadata(&marker).is_ok_and(|m| m.is_file()) {
        return Err(Error::invalid(
            dir,
            format!("exists without lasermix's {MARKER} marker, so it is not lasermix's to delete"),
        ));
    }
    std::fs::remove_dir_all(dir).map_err(|e| Error::io(dir, e))
}

/// `s` with every control character (terminal escape sequences included) written as `\u{..}`, for
/// printing names taken from a dataset; newlines are kept when `keep_newlines`.
pub fn printable(s: &str, keep_newlines: bool) -> Cow<'_, str> {
    let bad = |c: char| c.is_control() && !(keep_newlines && c == '\n');
    if !s.chars().any(bad) {
        return Cow::Borrowed(s);
    }
    Cow::Owned(
        s.chars()
            .map(|c| {
                if bad(c) {
                    c.escape_unicode().to_string()
                } else {
                    c.to_string()
                }
            })
            .collect(),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    fn decode(s: &str) -> String {
        if s == "%" {
            return String::new();
        }
        let b = s.as_bytes();
        let mut out = Vec::new();
        let mut i = 0;
        while i < b.len() {
            if b[i] == b'%' {
                out.push(u8::from_str_radix(&s[i + 1..i + 3], 16).unwrap());
                i += 3;
            } else {
                out.push(b[i]);
                i += 1;
            }
        }
        String::from_utf8(out).unwrap()
    }

    #[test]
    fn plain_names_are_kept_and_others_encoded() {
        assert_eq!(component("000000"), "000000");
        assert_eq!(component("a.b-c_d"), "a.b-c_d");
        assert_eq!(component(".."), "%2E.");
        assert_eq!(component("."), "%2E");
        assert_eq!(component(""), "%");
        assert_eq!(component("/lidar/top"), "%2Flidar%2Ftop");
        assert_eq!(component("/lidar_top"), "%2Flidar_top");
        assert_eq!(component("../../VICTIM"), "%2E.%2F..%2FVICTIM");
        assert_eq!(component("50%"), "50%25");
        assert_eq!(component("a\u{1b}[2J"), "a%1B%5B2J");
    }

    proptest::proptest! {
        #[test]
        fn the_encoding_is_safe_and_decodes_back(s in "\\PC{0,12}|[./%a\\x00-\\x1f]{0,8}") {
            let c = component(&s);
            proptest::prop_assert_eq!(decode(&c), s.clone());
            proptest::prop_assert!(!c.is_empty() && c != "." && c != ".." && !c.starts_with('.'));
            proptest::prop_assert!(c.bytes().all(|b| b.is_ascii_graphic() && b != b'/' && b != b'\\'));
            proptest::prop_assert!(relative(Path::new("m"), &c).is_ok());
        }
    }

    #[test]
    fn relative_paths_from_manifests_are_checked() {
        let m = Path::new("manifest.json");
        assert!(relative(m, "scans/00/000000").is_ok());
        assert!(relative(m, "scans/%2Flidar/0").is_ok());
        for bad in [
            "../../outside",
            "/etc",
            "scans/../x",
            "scans//x",
            "",
            "scans/.",
            "a\\b",
        ] {
            assert!(relative(m, bad).is_err(), "{bad:?}");
        }
    }

    #[test]
    fn only_marked_real_folders_inside_the_root_are_removed() {
        let t = tempfile::tempdir().unwrap();
        let root = t.path().join("out");
        let outside = t.path().join("victim");
        std::fs::create_dir_all(&outside).unwrap();
        std::fs::write(outside.join("keep.txt"), b"x").unwrap();
        std::fs::write(outside.join(MARKER), b"x").unwrap();
        std::fs::create_dir_all(root.join("scans")).unwrap();
        // unmarked folder: refused
        let plain = root.join("scans/a");
        std::fs::create_dir_all(&plain).unwrap();
        assert!(remove_scan_dir(&root, &plain).is_err());
        assert!(plain.is_dir());
        // a symlink to a marked folder outside: refused, target kept
        let link = root.join("scans/b");
        std::os::unix::fs::symlink(&outside, &link).unwrap();
        assert!(remove_scan_dir(&root, &link).is_err());
        assert!(outside.join("keep.txt").is_file());
        // a marked folder reached through a symlinked parent that leaves the root: refused
        let via = root.join("scans/c");
        std::os::unix::fs::symlink(t.path(), &via).unwrap();
        assert!(remove_scan_dir(&root, &via.join("victim")).is_err());
        assert!(outside.join("keep.txt").is_file());
        // lasermix's own folder: removed
        let own = root.join("scans/d");
        create_scan_dir(&root, &own).unwrap();
        remove_scan_dir(&root, &own).unwrap();
        assert!(!own.exists());
        // nothing there: fine
        remove_scan_dir(&root, &own).unwrap();
    }

    #[test]
    fn escapes_reach_the_terminal_escaped() {
        assert_eq!(printable("topic\u{1b}[2J", false), "topic\\u{1b}[2J");
        assert_eq!(printable("a\nb", true), "a\nb");
        assert_eq!(printable("a\nb", false), "a\\u{a}b");
    }
}

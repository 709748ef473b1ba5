//! Atomic file writes: every output goes to a temporary file beside its destination and is renamed
//! into place, so an interrupted (killed) run never leaves a half-written file under the final name.
//! Temporary names are unique (`.NAME.XXXXXX.lasermix.tmp`, made by `tempfile`), so concurrent
//! writers never share one, and a failed write removes its own. Files are not fsynced: the
//! guarantee covers interruption, not power loss.

use crate::core::error::{Error, Result};
use std::io::Write;
use std::path::Path;

/// The ending of lasermix's temporary files.
pub const TEMP_SUFFIX: &str = ".lasermix.tmp";

/// Whether `file_name` is a temporary file lasermix made for the destination `target`.
pub fn is_temp_for(file_name: &str, target: &str) -> bool {
    file_name
        .strip_prefix('.')
        .and_then(|r| r.strip_prefix(target))
        .and_then(|r| r.strip_prefix('.'))
        .and_then(|r| r.strip_suffix(TEMP_SUFFIX))
        .is_some_and(|rand| !rand.is_empty() && rand.bytes().all(|b| b.is_ascii_alphanumeric()))
}

/// Writes `bytes` to `path` atomically, creating parent directories.
pub fn write(path: &Path, bytes: &[u8]) -> Result<()> {
    write_with(path, |w| w.write_all(bytes))
}

/// Writes through `fill` into a temporary file, then renames it to `path`.
pub fn write_with(
    path: &Path,
    fill: impl FnOnce(&mut dyn Write) -> std::io::Result<()>,
) -> Result<()> {
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let result = (|| {
        use std::os::unix::fs::PermissionsExt;
        // the mode of File::create (0666 less the umask), not tempfile's private 0600
        let tmp = tempfile::Builder::new()
            .prefix(&format!(".{name}."))
            .suffix(TEMP_SUFFIX)
            .permissions(std::fs::Permissions::from_mode(0o666))
            .tempfile_in(dir)?;
        let mut w = std::io::BufWriter::with_capacity(1 << 20, tmp);
        fill(&mut w)?;
        w.flush()?;
        let tmp = w.into_inner().map_err(|e| e.into_error())?;
        tmp.persist(path).map_err(|e| e.error)?;
        Ok(())
    })();
    result.map_err(|e| Error::io(path, e))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn writes_replace_atomically_and_leave_no_temporary() {
        let t = tempfile::tempdir().unwrap();
        let p = t.path().join("sub/manifest.json");
        write(&p, b"one").unwrap();
        write(&p, b"two").unwrap();
        assert_eq!(std::fs::read(&p).unwrap(), b"two");
        let names: Vec<_> = std::fs::read_dir(p.parent().unwrap()).unwrap().collect();
        assert_eq!(names.len(), 1, "only the file itself");
        use std::os::unix::fs::PermissionsExt;
        let mode = std::fs::metadata(&p).unwrap().permissions().mode();
        assert_ne!(
            mode & 0o044,
            0,
            "readable by others as File::create makes it: {mode:o}"
        );
    }

    #[test]
    fn temporary_names_are_recognised_only_for_their_target() {
        assert!(is_temp_for(
            ".manifest.json.Ab12Cd.lasermix.tmp",
            "manifest.json"
        ));
        assert!(!is_temp_for(
            ".manifest.json.Ab12Cd.lasermix.tmp",
            "manifest.shard-0-of-2.json"
        ));
        assert!(!is_temp_for(".manifest.json.123.tmp", "manifest.json"));
        assert!(!is_temp_for(".notes.tmp", "notes"));
    }
}

//! `mix.jsonl`'s first line, read back. A mix output records in every line what it was made
//! from (its source's [`Source`]) and for (the sensor, [`crate::input::sensor`]), and a reader of
//! the output (`info`, `stats`, `eval`, `convert`, `mix`) takes both from line 1, so that a mix of
//! nuScenes keeps nuScenes' presets and protocol instead of taking SemanticKITTI's from its
//! layout. The line is untrusted: at most 1 MiB of a regular file is read.

use crate::core::error::{Error, Result};
use crate::core::kind::Source;
use std::io::{BufRead, Read};
use std::path::{Path, PathBuf};

/// The file a mix output records its pairs (with its source and sensor) in.
pub const MIX_RECORD: &str = "mix.jsonl";
/// The most of its first line read: 1 MiB (a line is about 1 KB).
const MAX_LINE_BYTES: u64 = 1 << 20;

/// `root/mix.jsonl`'s first line as JSON, with the file's path; None where `root` holds no
/// `mix.jsonl` as a regular file (a link, FIFO or device is not read), or an empty one.
pub fn first_line(root: &Path) -> Result<Option<(PathBuf, serde_json::Value)>> {
    let path = root.join(MIX_RECORD);
    match std::fs::symlink_metadata(&path) {
        Ok(m) if m.file_type().is_file() => {}
        _ => return Ok(None),
    }
    let file = std::fs::File::open(&path).map_err(|e| Error::io(&path, e))?;
    let mut line = String::new();
    std::io::BufReader::new(file.take(MAX_LINE_BYTES))
        .read_line(&mut line)
        .map_err(|e| Error::io(&path, e))?;
    if line.trim().is_empty() {
        return Ok(None);
    }
    match serde_json::from_str(&line) {
        Ok(v) => Ok(Some((path, v))),
        Err(e) => Err(Error::invalid(
            &path,
            format!("line 1 is not JSON (or longer than 1 MiB): {e}"),
        )),
    }
}

/// The source `root/mix.jsonl`'s line 1 records; None where `root` is no mix output, or one
/// written before lasermix recorded sources (its readers then take the layout's defaults).
pub fn source(root: &Path) -> Result<Option<Source>> {
    let Some((path, v)) = first_line(root)? else {
        return Ok(None);
    };
    let Some(o) = v.get("source").filter(|o| !o.is_null()) else {
        return Ok(None);
    };
    serde_json::from_value(o.clone())
        .map(Some)
        .map_err(|e| Error::invalid(&path, format!("line 1's source: {e}")))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::core::kind::Kind;
    #[test]
    fn a_mix_records_source_is_read_and_checked() {
        let d = tempfile::tempdir().unwrap();
        assert_eq!(source(d.path()).unwrap(), None, "no mix.jsonl");
        let p = d.path().join(MIX_RECORD);
        std::fs::write(&p, "").unwrap();
        assert_eq!(source(d.path()).unwrap(), None, "empty");
        std::fs::write(&p, "{\"output\":\"000000\"}\n").unwrap();
        assert_eq!(source(d.path()).unwrap(), None, "written before sources");
        let line = |o: &str| format!("{{\"output\":\"000000\",\"source\":{o}}}\n{{}}\n");
        std::fs::write(&p, line(r#"{"scans":"nuscenes","labels":"semantickitti"}"#)).unwrap();
        let want = Source {
            scans: Kind::NuScenes,
            labels: Kind::SemanticKitti,
        };
        assert_eq!(source(d.path()).unwrap(), Some(want));
        for bad in [
            r#"{"scans":"waymo","labels":"nuscenes"}"#,
            r#"{"scans":"mcap"}"#,
            "3",
        ] {
            std::fs::write(&p, line(bad)).unwrap();
            let e = source(d.path()).unwrap_err().to_string();
            assert!(e.contains("source") && e.contains("mix.jsonl"), "{e}");
        }
        std::fs::write(&p, "not json\n").unwrap();
        let e = source(d.path()).unwrap_err().to_string();
        assert!(e.contains("line 1 is not JSON"), "{e}");
    }
}

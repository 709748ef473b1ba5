//! Change detection: the stamps of a scan's source files (size, modification time, and with
//! `--verify` the sha256), kept in `CACHE/scans/<scan_dir>/.lasermix-sources.json` — beside the
//! outputs, not in `meta.json`, because a copy of the same data has other modification times, and
//! the outputs must stay the same bytes for the same input.

use crate::core::error::{Error, Result};
use serde::{Deserialize, Serialize};
use std::collections::HashMap;
use std::io::Read;
use std::path::{Path, PathBuf};
use std::sync::Mutex;

/// One source file as it was when its scan was converted.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct SourceStamp {
    /// the file's path, as the scan's manifest entry lists it in `sources`
    pub path: String,
    /// size in bytes
    pub size: u64,
    /// modification time, nanoseconds since the Unix epoch
    pub mtime_ns: i64,
    /// with `--verify`
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sha256: Option<String>,
}

/// Takes stamps, and with `verify` hashes each source once per run (an MCAP file holds many scans).
pub struct Stamper {
    /// whether each source's sha256 is recorded and compared too (`--verify`)
    pub verify: bool,
    memo: Mutex<HashMap<PathBuf, String>>,
}

fn size_mtime(path: &Path) -> Result<(u64, i64)> {
    use std::os::unix::fs::MetadataExt;
    let m = std::fs::metadata(path).map_err(|e| Error::io(path, e))?;
    let ns = m
        .mtime()
        .saturating_mul(1_000_000_000)
        .saturating_add(m.mtime_nsec());
    Ok((m.len(), ns))
}

fn sha256_file(path: &Path) -> Result<String> {
    use sha2::Digest;
    let mut f = std::fs::File::open(path).map_err(|e| Error::io(path, e))?;
    let mut h = sha2::Sha256::new();
    let mut buf = vec![0u8; 1 << 20];
    loop {
        let n = f.read(&mut buf).map_err(|e| Error::io(path, e))?;
        if n == 0 {
            break;
        }
        h.update(&buf[..n]);
    }
    Ok(h.finalize().iter().map(|b| format!("{b:02x}")).collect())
}

impl Stamper {
    /// A stamper; with `verify`, stamps record each source's sha256 and checks compare it.
    pub fn new(verify: bool) -> Stamper {
        Stamper {
            verify,
            memo: Mutex::new(HashMap::new()),
        }
    }

    fn sha256(&self, path: &Path) -> Result<String> {
        if let Some(h) = self
            .memo
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .get(path)
        {
            return Ok(h.clone());
        }
        let h = sha256_file(path)?;
        self.memo
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .insert(path.to_path_buf(), h.clone());
        Ok(h)
    }

    /// The stamps of `sources` now (taken before a conversion reads them). The files are found
    /// by their paths as they are (not as text: a path that is not UTF-8 is still the file).
    pub fn stamp(&self, sources: &[&Path]) -> Result<Vec<SourceStamp>> {
        sources
            .iter()
            .map(|&p| {
                let (size, mtime_ns) = size_mtime(p)?;
                Ok(SourceStamp {
                    path: p.display().to_string(),
                    size,
                    mtime_ns,
                    sha256: if self.verify {
                        Some(self.sha256(p)?)
                    } else {
                        None
                    },
                })
            })
            .collect()
    }

    /// Whether `sources` are what `recorded` says (by position: the points file, then the labels):
    /// same count, size and modification time, and with `verify` a recorded, equal sha256.
    pub fn unchanged(&self, recorded: &[SourceStamp], sources: &[&Path]) -> bool {
        recorded.len() == sources.len()
            && recorded.iter().zip(sources).all(|(r, &p)| {
                size_mtime(p).is_ok_and(|now| now == (r.size, r.mtime_ns))
                    && (!self.verify
                        || r.sha256
                            .as_ref()
                            .is_some_and(|h| self.sha256(p).is_ok_and(|now| &now == h)))
            })
    }
}

/// Writes the stamps of a scan folder.
pub fn write(dir: &Path, stamps: &[SourceStamp]) -> Result<()> {
    let mut bytes =
        serde_json::to_vec_pretty(stamps).map_err(|e| Error::invalid(dir, e.to_string()))?;
    bytes.push(b'\n');
    crate::core::atomic::write(&dir.join(super::files::SOURCES), &bytes)
}

/// Reads the stamps of a scan folder (None when absent or unreadable).
pub fn read(dir: &Path) -> Option<Vec<SourceStamp>> {
    let bytes = crate::input::formats::read_regular(
        &dir.join(super::files::SOURCES),
        1 << 20,
        "source stamps",
    )
    .ok()?;
    serde_json::from_slice(&bytes).ok()
}

//! Spec-exact readers and writers, one module per on-disk format. Each decodes bytes into a
//! [`Scan`](crate::scan::Scan) or raw records and validates sizes; dataset layout lives in `dataset`.

pub mod foxglove;
pub mod kitti;
pub mod mcap;
pub mod nuscenes;
pub mod pointcloud2;

use crate::error::{Error, Result};
use std::path::Path;

/// Maps a file read-only (empty files give an empty slice).
pub(crate) fn map_file(path: &Path) -> Result<Mapped> {
    let file = std::fs::File::open(path).map_err(|e| Error::io(path, e))?;
    let len = file.metadata().map_err(|e| Error::io(path, e))?.len();
    if len == 0 {
        return Ok(Mapped::Empty);
    }
    // SAFETY: the map is read-only; datasets are not modified while lasermix reads them.
    let map = unsafe { memmap2::Mmap::map(&file) }.map_err(|e| Error::io(path, e))?;
    Ok(Mapped::Map(map))
}

pub(crate) enum Mapped {
    Empty,
    Map(memmap2::Mmap),
}

impl std::ops::Deref for Mapped {
    type Target = [u8];
    fn deref(&self) -> &[u8] {
        match self {
            Mapped::Empty => &[],
            Mapped::Map(m) => m,
        }
    }
}

/// Decodes little-endian f32 records of `fields` floats into columns; `size` is validated first.
pub(crate) fn read_f32_records(path: &Path, fields: usize) -> Result<Vec<Vec<f32>>> {
    // one read() beats page-faulting a map for files of a few MB
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    let record = fields * 4;
    if bytes.len() % record != 0 {
        return Err(Error::BadSize {
            path: path.to_path_buf(),
            size: bytes.len() as u64,
            record,
        });
    }
    let n = bytes.len() / record;
    let mut cols = vec![Vec::with_capacity(n); fields];
    for rec in bytes.chunks_exact(record) {
        for (f, col) in cols.iter_mut().enumerate() {
            let b = &rec[f * 4..f * 4 + 4];
            col.push(f32::from_le_bytes([b[0], b[1], b[2], b[3]]));
        }
    }
    Ok(cols)
}

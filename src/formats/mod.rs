//! Spec-exact readers and writers, one module per on-disk format. Each decodes bytes into a
//! [`Scan`](crate::scan::Scan) or raw records and validates sizes; dataset layout lives in `dataset`.

pub mod foxglove;
pub mod kitti;
pub mod mcap;
pub mod nuscenes;
pub mod pointcloud2;

use crate::error::{Error, Result};
use std::path::Path;

/// Maps a file read-only (empty files give an empty slice). Pages are faulted in as they are read:
/// right for recordings of many gigabytes, of which a reader may want one topic.
pub(crate) fn map_file(path: &Path) -> Result<Mapped> {
    map(path, false)
}

/// Maps a small file (a scan's points or labels) read-only with every page faulted in at once:
/// faulting a few MB in 4 KiB at a time costs more than reading them.
pub(crate) fn map_whole_file(path: &Path) -> Result<Mapped> {
    map(path, true)
}

fn map(path: &Path, populate: bool) -> Result<Mapped> {
    let file = std::fs::File::open(path).map_err(|e| Error::io(path, e))?;
    let len = file.metadata().map_err(|e| Error::io(path, e))?.len();
    if len == 0 {
        return Ok(Mapped::Empty);
    }
    let mut options = memmap2::MmapOptions::new();
    if populate {
        options.populate();
    }
    // SAFETY: the map is read-only; datasets are not modified while lasermix reads them.
    let map = unsafe { options.map(&file) }.map_err(|e| Error::io(path, e))?;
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

/// Decodes little-endian records of `F` f32 into `F` columns, in one pass; the size is validated
/// first.
pub(crate) fn read_f32_records<const F: usize>(path: &Path) -> Result<[Vec<f32>; F]> {
    let bytes = map_whole_file(path)?;
    let record = F * 4;
    if bytes.len() % record != 0 {
        return Err(Error::BadSize {
            path: path.to_path_buf(),
            size: bytes.len() as u64,
            record,
        });
    }
    let n = bytes.len() / record;
    Ok(crate::fastmath::vectorised(|| deinterleave::<F>(&bytes, n)))
}

/// Splits `n` records of `F` little-endian f32 into `F` columns in one pass.
#[inline(always)]
fn deinterleave<const F: usize>(bytes: &[u8], n: usize) -> [Vec<f32>; F] {
    // written once, not zeroed first: the columns are filled through their spare capacity
    let mut cols: [Vec<f32>; F] = std::array::from_fn(|_| Vec::with_capacity(n));
    let mut outs = cols.each_mut().map(|c| &mut c.spare_capacity_mut()[..n]);
    for (i, rec) in bytes[..n * F * 4].chunks_exact(F * 4).enumerate() {
        for (f, out) in outs.iter_mut().enumerate() {
            out[i].write(f32::from_le_bytes(
                rec[f * 4..f * 4 + 4].try_into().unwrap(),
            ));
        }
    }
    for col in &mut cols {
        // SAFETY: the loop wrote elements 0..n of every column (n records, F fields each)
        unsafe { col.set_len(n) };
    }
    cols
}

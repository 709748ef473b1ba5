//! Spec-exact readers and writers, one module per on-disk format. Each decodes bytes into a
//! [`Scan`](crate::core::scan::Scan) or raw records and validates sizes; dataset layout lives in `dataset`.
//! Every file lasermix reads is opened here: only regular files, never blocking on a FIFO, and
//! never more bytes than the limit of its kind (the `MAX_*` constants below, the one place they are
//! stated).

pub mod fields;
pub mod foxglove;
pub mod kitti;
mod mapped;
pub mod mcap;
pub mod mix_record;
pub mod npy;
pub mod nuscenes;
pub mod pointcloud2;

use crate::core::error::{Advice, Error, Result};
pub(crate) use mapped::Mapped;
use std::path::Path;

/// The largest JSON table (`v1.0-*/*.json`) read: 4 GiB. Real nuScenes v1.0-trainval tables are
/// well below it: its largest table lasermix reads, `sample_data.json`, holds some 2.6 million
/// records of about 500 bytes each (an estimate from the schema, not a measurement).
pub const MAX_TABLE_BYTES: u64 = 4 << 30;
/// The largest label configuration (`semantic-kitti.yaml`, `lasermix-labels.yaml`) read: 1 MiB.
/// semantic-kitti.yaml is about 6 KB.
pub const MAX_LABEL_CONFIG_BYTES: u64 = 1 << 20;
/// The largest point file (`.bin`, `.pcd.bin`) read: 512 MiB. A full HDL-64E scan is about 2 MB
/// (123,389 points of 16 bytes), a nuScenes keyframe about 0.7 MB.
pub const MAX_POINT_FILE_BYTES: u64 = 512 << 20;
/// The default record budget (`--max-record-bytes`): 512 MiB. No record of a recording (a
/// message, a chunk's compressed or uncompressed bytes) and no scan decoded from a message (its
/// points × the bytes per decoded point) may be larger; a file that declares more is refused with
/// an error naming the file and the offset. The largest real LiDAR messages (a 128-beam Ouster
/// at 2048 columns with every field) are under 20 MiB. Also `mcap::DEFAULT_MAX_RECORD_BYTES`.
pub const DEFAULT_MAX_RECORD_BYTES: u64 = 512 << 20;

fn not_regular(path: &Path, ft: std::fs::FileType) -> Error {
    let what = if ft.is_dir() {
        "a directory"
    } else if ft.is_symlink() {
        "a symbolic link"
    } else {
        "a FIFO, socket or device"
    };
    Error::invalid(
        path,
        format!("not a regular file ({what}); refusing to read it"),
    )
}

/// Opens a regular file for reading and returns it with its length. Anything else (a FIFO, a
/// device such as `/dev/zero`, a directory) is refused from its metadata before it is opened, and
/// the opened file's metadata is checked again; the open itself never blocks.
pub(crate) fn open_regular(path: &Path) -> Result<(std::fs::File, u64)> {
    let meta = std::fs::metadata(path).map_err(|e| Error::io(path, e))?;
    if !meta.is_file() {
        return Err(not_regular(path, meta.file_type()));
    }
    #[cfg(unix)]
    let file = {
        use std::os::unix::fs::OpenOptionsExt;
        std::fs::OpenOptions::new()
            .read(true)
            // opening a FIFO for reading then returns at once instead of waiting for a writer
            .custom_flags(libc::O_NONBLOCK)
            .open(path)
    };
    #[cfg(not(unix))]
    let file = std::fs::File::open(path);
    let file = file.map_err(|e| Error::io(path, e))?;
    let meta = file.metadata().map_err(|e| Error::io(path, e))?;
    if !meta.is_file() {
        return Err(not_regular(path, meta.file_type()));
    }
    Ok((file, meta.len()))
}

/// The error for a file above its kind's limit.
pub(crate) fn too_large(path: &Path, len: u64, kind: &str, max: u64) -> Error {
    Error::invalid(
        path,
        format!("{len} bytes, above the {max}-byte limit for {kind}; refusing to read it"),
    )
}

/// Reads a whole regular file of at most `max` bytes (`kind` names it in the error): JSON tables,
/// label configurations. A file that grows while it is read still yields at most `max` bytes.
pub(crate) fn read_regular(path: &Path, max: u64, kind: &str) -> Result<Vec<u8>> {
    use std::io::Read;
    let (file, len) = open_regular(path)?;
    if len > max {
        return Err(too_large(path, len, kind, max));
    }
    let mut bytes = Vec::new();
    bytes
        .try_reserve_exact(len as usize)
        .map_err(|_| Error::invalid(path, format!("{len} bytes: no memory to read it")))?;
    file.take(max + 1)
        .read_to_end(&mut bytes)
        .map_err(|e| Error::io(path, e))?;
    if bytes.len() as u64 > max {
        return Err(too_large(path, bytes.len() as u64, kind, max));
    }
    Ok(bytes)
}

/// Maps a regular file read-only (empty files give an empty slice). Pages are faulted in as they
/// are read: right for recordings of many gigabytes, of which a reader may want one topic.
pub(crate) fn map_file(path: &Path) -> Result<Mapped> {
    let (file, len) = open_regular(path)?;
    map(path, &file, len, false)
}

/// Maps a small file (a scan's points or labels), already opened with [`open_regular`] and its
/// length checked by the caller, read-only with every page faulted in at once: faulting a few MB
/// in 4 KiB at a time costs more than reading them.
pub(crate) fn map_whole_file(path: &Path, file: &std::fs::File, len: u64) -> Result<Mapped> {
    map(path, file, len, true)
}

/// Maps a file already opened with [`open_regular`] (its length checked by the caller) to be read
/// once from start to end: its pages are faulted in as they are read, the kernel mapping up to
/// 16 pages of the page cache a fault, which costs less than copying them (eval's scoring of
/// label files, tests/eval_fastpath.rs; timed in docs/performance.md).
pub(crate) fn map_streamed(path: &Path, file: &std::fs::File, len: u64) -> Result<Mapped> {
    map(path, file, len, false)
}

fn map(path: &Path, file: &std::fs::File, len: u64, populate: bool) -> Result<Mapped> {
    mapped::map(path, file, len, populate)
}

/// Checks a path field of a table record (`token`): a relative path of plain components, which
/// cannot leave the dataroot by its text (`../outside.pcd.bin`, `/etc/x`, `a//b` and `a/./b` are
/// refused). The error names the table, the record's token, the field and the value.
pub(crate) fn check_relative(table: &Path, token: &str, field: &str, rel: &str) -> Result<()> {
    if rel
        .split('/')
        .any(|c| c.is_empty() || c == "." || c == ".." || c.contains('\0'))
    {
        return Err(Error::invalid(
            table,
            format!(
                "record {token}: {field} {} leaves the dataroot or is not a plain relative path in it (names joined by single `/`, none of them `.` or `..`)",
                nuscenes::quoted(rel)
            ),
        ));
    }
    Ok(())
}

/// Resolves paths taken from a dataset's own files (nuScenes `filename` fields) against its root,
/// refusing any that could lead outside it: the path must be relative, of normal components only
/// (no `..`, no root, no empty or `.` components), and, with its parent directories resolved
/// (symbolic links followed) and a final symbolic link resolved, still inside the canonical root.
pub(crate) struct InsideRoot {
    root: std::path::PathBuf,
    canonical: std::path::PathBuf,
    /// canonical parent directories already resolved (most files share a few folders)
    parents: std::collections::HashMap<std::path::PathBuf, Option<std::path::PathBuf>>,
    /// symbolic links leading out of the root are followed (`--follow-symlinks`)
    follow_symlinks: bool,
}

impl InsideRoot {
    pub(crate) fn new(root: &Path, follow_symlinks: bool) -> Result<Self> {
        let canonical = std::fs::canonicalize(root).map_err(|e| Error::io(root, e))?;
        Ok(InsideRoot {
            root: root.to_path_buf(),
            canonical,
            parents: Default::default(),
            follow_symlinks,
        })
    }

    /// `root/rel`, or an error naming `table`, the record's `token`, its `field` and the value. A
    /// path whose folder does not exist is returned as is: reading it fails as a missing file.
    pub(crate) fn resolve(
        &mut self,
        table: &Path,
        token: &str,
        field: &str,
        rel: &str,
    ) -> Result<std::path::PathBuf> {
        check_relative(table, token, field, rel)?;
        let bad = |why: String| {
            Error::advised(
                table,
                format!("record {token}: {field} {} {why}", nuscenes::quoted(rel)),
                Advice::FollowSymlinks,
            )
        };
        let full = self.root.join(rel);
        if self.follow_symlinks {
            return Ok(full);
        }
        let parent = full.parent().unwrap_or(&self.root).to_path_buf();
        let canonical_parent = self
            .parents
            .entry(parent.clone())
            .or_insert_with(|| std::fs::canonicalize(&parent).ok())
            .clone();
        let outside = |p: &Path| !p.starts_with(&self.canonical);
        if let Some(cp) = canonical_parent {
            if outside(&cp) {
                return Err(bad(format!(
                    "leads outside the dataroot {} (its folder is {})",
                    self.canonical.display(),
                    cp.display()
                )));
            }
        }
        let is_link = std::fs::symlink_metadata(&full).is_ok_and(|m| m.file_type().is_symlink());
        if is_link {
            if let Ok(target) = std::fs::canonicalize(&full) {
                if outside(&target) {
                    return Err(bad(format!(
                        "leads outside the dataroot {} (a symbolic link to {})",
                        self.canonical.display(),
                        target.display()
                    )));
                }
            }
        }
        Ok(full)
    }
}

/// Decodes little-endian records of `F` f32 into `F` columns, in one pass; the size (at most
/// [`MAX_POINT_FILE_BYTES`], a whole number of records) is validated from the metadata first.
pub(crate) fn read_f32_records<const F: usize>(path: &Path) -> Result<[Vec<f32>; F]> {
    let (file, len) = open_regular(path)?;
    let record = F * 4;
    if len > MAX_POINT_FILE_BYTES {
        return Err(too_large(path, len, "a point file", MAX_POINT_FILE_BYTES));
    }
    if len % record as u64 != 0 {
        return Err(Error::BadSize {
            path: path.to_path_buf(),
            size: len,
            record,
        });
    }
    let bytes = map_whole_file(path, &file, len)?;
    let n = bytes.len() / record;
    let cols = crate::geometry::fastmath::vectorised(|| deinterleave::<F>(&bytes, n));
    bytes.intact(path)?;
    Ok(cols)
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

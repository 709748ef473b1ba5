//! The fast path of scoring SemanticKITTI-layout prediction files: only what scoring needs is
//! read — the label and prediction files, and of the point file only its size (the number of
//! points), as semantic-kitti-api's `evaluate_semantics.py`, which never opens it — raw ids are
//! mapped through one 65 536-entry table, and the pairs are counted straight into the confusion
//! matrix. It gives the counts of the general path (load the scan, map its labels, read the
//! predictions) or declines: any file or value that path would refuse sends the scan back to it,
//! so that its errors stay the only ones. The one difference: the point values are not read, so
//! a non-finite point (which the general path refuses) does not fail the scan; with
//! `drop_invalid` (which drops such points, and so changes the count) the points are read and
//! checked, and a scan with one is left to the general path.

use super::score::Confusion;
use crate::dataset::{Dataset, Kind, Points, ScanRef};
use crate::formats::{map_whole_file, open_regular, MAX_POINT_FILE_BYTES};
use crate::geometry::fastmath::vectorised;
use std::io::Read;
use std::path::Path;

/// A raw id the map does not know.
const UNKNOWN: u8 = u8::MAX;

/// Raw semantic id (low 16 bits of a stored label) → class in lasermix indexing, [`UNKNOWN`]
/// where the map has none.
pub struct Table(Vec<u8>);

impl Table {
    /// The table of `ds`'s map, when the fast path applies to `ds` (SemanticKITTI layouts, fewer
    /// than 255 classes).
    pub fn of(ds: &Dataset) -> Option<Table> {
        if !matches!(ds.kind, Kind::SemanticKitti | Kind::ScribbleKitti)
            || ds.label_map.num_classes() >= UNKNOWN as usize
        {
            return None;
        }
        Some(Table(
            (0..=u16::MAX as u32)
                .map(|id| ds.label_map.class_of(id).unwrap_or(UNKNOWN))
                .collect(),
        ))
    }
    #[inline(always)]
    fn get(&self, raw: u32) -> u8 {
        self.0[(raw & 0xFFFF) as usize]
    }
}

/// The bytes of a regular file of `len` bytes (as its metadata says) into `buf`.
fn read_into(path: &Path, buf: &mut Vec<u8>) -> Option<u64> {
    let (mut file, len) = open_regular(path).ok()?;
    buf.clear();
    buf.reserve(len as usize);
    file.read_to_end(buf).ok()?;
    (buf.len() as u64 == len).then_some(len)
}

/// Whether every f32 of `bytes` is finite (no exponent of all ones).
#[inline(always)]
fn all_finite(bytes: &[u8]) -> bool {
    bytes.chunks_exact(64).all(|c| {
        c.chunks_exact(4).fold(0u32, |bad, b| {
            let v = u32::from_le_bytes([b[0], b[1], b[2], b[3]]);
            bad | ((v & 0x7F80_0000 == 0x7F80_0000) as u32)
        }) == 0
    }) && bytes.chunks_exact(64).remainder().chunks_exact(4).all(|b| {
        let v = u32::from_le_bytes([b[0], b[1], b[2], b[3]]);
        v & 0x7F80_0000 != 0x7F80_0000
    })
}

/// The interleaved confusion matrices of one scan.
const LANES: usize = 4;

/// Per-thread buffers: the label file, the prediction file, the scan's counts.
#[derive(Default)]
pub struct Buffers {
    file: Vec<u8>,
    gt: Vec<u8>,
    counts: Vec<u32>,
}

/// Counts one scan into `conf`, or None (nothing counted) where the general path must decide;
/// `check_points`: read the points and decline a scan with a non-finite one.
pub fn score_scan(
    table: &Table,
    r: &ScanRef,
    pred_path: &Path,
    check_points: bool,
    conf: &mut Confusion,
    buf: &mut Buffers,
) -> Option<usize> {
    let (Points::KittiBin(bin), Some(lp)) = (&r.points, &r.labels) else {
        return None;
    };
    let (file, len) = open_regular(bin).ok()?;
    if len > MAX_POINT_FILE_BYTES || len % 16 != 0 {
        return None;
    }
    if check_points {
        // mapped, not copied: only the finiteness check reads the points
        let points = map_whole_file(bin, &file, len).ok()?;
        if points.len() as u64 != len || !vectorised(|| all_finite(&points)) {
            return None;
        }
    }
    drop(file);
    let n = (len / 16) as usize;
    if read_into(lp, &mut buf.gt)? != n as u64 * 4 {
        return None;
    }
    if std::fs::symlink_metadata(pred_path).is_err()
        || read_into(pred_path, &mut buf.file)? != n as u64 * 4
    {
        return None;
    }
    let size = conf.size;
    let cells = size * size;
    // four matrices, point i counted into matrix i % 4: runs of one (gt, pred) pair, the common
    // case, do not wait on one counter
    buf.counts.clear();
    buf.counts.resize(LANES * cells, 0);
    let mut unknown = false;
    let pairs = buf.gt.chunks_exact(4).zip(buf.file.chunks_exact(4));
    for (i, (g, p)) in pairs.enumerate() {
        let g = table.get(u32::from_le_bytes([g[0], g[1], g[2], g[3]]));
        let p = table.get(u32::from_le_bytes([p[0], p[1], p[2], p[3]]));
        unknown |= (g == UNKNOWN) | (p == UNKNOWN);
        // an unknown id is counted nowhere that matters: the index is clamped and the scan
        // declined
        let cell = (g as usize).min(size - 1) * size + (p as usize).min(size - 1);
        buf.counts[(i % LANES) * cells + cell] += 1;
    }
    if unknown {
        return None;
    }
    for (c, a) in conf.counts.iter_mut().enumerate() {
        *a += (0..LANES)
            .map(|l| buf.counts[l * cells + c] as u64)
            .sum::<u64>();
    }
    Some(n)
}

//! The fast path of scoring SemanticKITTI-layout prediction files: only what scoring needs is
//! read — the label and prediction files, and of the point file only its size (the number of
//! points), as semantic-kitti-api's `evaluate_semantics.py`, which never opens it. The two files
//! are mapped and read once, raw ids are mapped to the matrix through two tables made once, and
//! the pairs are counted straight into it, a run of equal pairs at once (`super::fastcount`).
//! It gives the counts of the general path (load the scan, map its labels, read the
//! predictions) or declines: any file or value that path would refuse sends the scan back to it,
//! so that its errors stay the only ones. The one difference: the point values are not read, so
//! a non-finite point (which the general path refuses) does not fail the scan; with
//! `drop_invalid` (which drops such points, and so changes the count) the points are read and
//! checked, and a scan with one is left to the general path.

use super::fastcount::{count, Lookup, Simd, LANES};
use super::score::Confusion;
use crate::core::kind::Kind;
use crate::geometry::fastmath::vectorised;
use crate::input::dataset::{Dataset, Points, ScanRef};
use crate::input::formats::{map_streamed, map_whole_file, open_regular, MAX_POINT_FILE_BYTES};
use std::path::Path;

/// Where a pair of raw semantic ids (low 16 bits of a stored label) is counted in the matrix
/// of a scan, as two tables made once and shared by the threads: raw id → row offset (g · size)
/// and → column (p), an unknown id → an offset past the matrix, so that a pair with one lands in
/// the spill area after it and no per-point test is needed. The tables end at the largest known
/// id and one entry more, of the spill area, that every id past them reads (`at`).
pub struct Table {
    /// the confusion matrix's side: the classes and the ignore class
    size: usize,
    /// raw id → row offset and → column
    lookup: Lookup,
}

impl Table {
    /// The tables of `ds`'s map, when the fast path applies to `ds` (SemanticKITTI layouts, fewer
    /// than 255 classes, a little-endian machine: the stored labels are read as its u32s).
    pub fn of(ds: &Dataset) -> Option<Table> {
        if cfg!(target_endian = "big")
            || !matches!(ds.kind, Kind::SemanticKitti | Kind::ScribbleKitti)
            || ds.label_map.num_classes() >= u8::MAX as usize
        {
            return None;
        }
        let size = Confusion::new(ds.label_map.num_classes()).size;
        let spill = (size * size + size) as u32;
        let map = &ds.label_map.learning_map;
        let known = map.keys().copied().filter(|&id| id <= u16::MAX as u32);
        let len = known.max().map_or(0, |m| m as usize + 1) + 1;
        let (mut rows, mut cols) = (vec![spill; len], vec![spill; len]);
        for id in 0..len - 1 {
            if let Some(c) = ds
                .label_map
                .class_of(id as u32)
                .filter(|&c| (c as usize) < size)
            {
                rows[id] = c as u32 * size as u32;
                cols[id] = c as u32;
            }
        }
        Some(Table {
            size,
            lookup: Lookup::new(rows, cols)?,
        })
    }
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

/// Per-thread buffers: the scan's counts.
#[derive(Default)]
pub struct Buffers {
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
    let len = if check_points {
        let (file, len) = open_regular(bin).ok()?;
        // mapped, not copied: only the finiteness check reads the points
        let points = map_whole_file(bin, &file, len).ok()?;
        if len > MAX_POINT_FILE_BYTES || points.len() as u64 != len {
            return None;
        }
        if !vectorised(|| all_finite(&points)) || points.intact(bin).is_err() {
            return None;
        }
        len
    } else {
        // the size alone: the file itself is opened only where the general path takes the scan
        let meta = std::fs::metadata(bin).ok()?;
        if !meta.is_file() {
            return None;
        }
        meta.len()
    };
    if len > MAX_POINT_FILE_BYTES || len % 16 != 0 {
        return None;
    }
    let n = (len / 16) as usize;
    let (gt_file, gt_len) = open_regular(lp).ok()?;
    if gt_len != n as u64 * 4 {
        return None;
    }
    let (pred_file, pred_len) = open_regular(pred_path).ok()?;
    if pred_len != gt_len {
        return None;
    }
    let size = conf.size;
    if size != table.size {
        return None;
    }
    let cells = size * size;
    // room for the largest spill index: (cells + size) + (cells + size)
    let stride = 2 * (cells + size) + 1;
    // eight matrices, point i counted into matrix i % 8: runs of one (gt, pred) pair, the common
    // case, do not wait on one counter
    buf.counts.clear();
    buf.counts.resize(LANES * stride, 0);
    let counts = &mut buf.counts[..];
    // both files mapped (page-aligned, so that their bytes are u32s), read once by the count
    let gt_map = map_streamed(lp, &gt_file, gt_len).ok()?;
    let pr_map = map_streamed(pred_path, &pred_file, pred_len).ok()?;
    let (Ok(gt), Ok(pr)) = (
        bytemuck::try_cast_slice::<u8, u32>(&gt_map),
        bytemuck::try_cast_slice::<u8, u32>(&pr_map),
    ) else {
        return None;
    };
    if gt.len() != n || pr.len() != n {
        return None;
    }
    count(Simd::detect(), &table.lookup, stride, gt, pr, counts);
    // a file that shrank while counted: the general path reads it again and names it
    if gt_map.intact(lp).is_err() || pr_map.intact(pred_path).is_err() {
        return None;
    }
    // a pair with an unknown id went past the matrix: the general path decides that scan
    if (0..LANES).any(|l| {
        counts[l * stride + cells..(l + 1) * stride]
            .iter()
            .any(|&c| c != 0)
    }) {
        return None;
    }
    for (c, a) in conf.counts.iter_mut().enumerate() {
        *a += (0..LANES)
            .map(|l| counts[l * stride + c] as u64)
            .sum::<u64>();
    }
    Some(n)
}

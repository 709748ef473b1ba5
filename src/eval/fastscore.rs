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
    /// the matrix size `rows` and `cols` were made for (0: not yet)
    size: usize,
    rows: Vec<u32>,
    cols: Vec<u32>,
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
    // the two tables of this matrix size, made once per thread: raw id → row offset (g · size) and
    // → column (p); an unknown id → an offset past the matrix, so that a pair with one lands in
    // the spill area after it and no per-point test is needed
    if buf.size != size {
        let spill = cells + size;
        buf.rows = table
            .0
            .iter()
            .map(|&g| {
                if g == UNKNOWN || g as usize >= size {
                    spill as u32
                } else {
                    (g as usize * size) as u32
                }
            })
            .collect();
        buf.cols = table
            .0
            .iter()
            .map(|&p| {
                if p == UNKNOWN || p as usize >= size {
                    spill as u32
                } else {
                    p as u32
                }
            })
            .collect();
        buf.size = size;
    }
    // room for the largest spill index: (cells + size) + (cells + size)
    let stride = 2 * (cells + size) + 1;
    // four matrices, point i counted into matrix i % 4: runs of one (gt, pred) pair, the common
    // case, do not wait on one counter
    buf.counts.clear();
    buf.counts.resize(LANES * stride, 0);
    let (rows, cols) = (&buf.rows[..], &buf.cols[..]);
    let id = |b: &[u8]| (u32::from_le_bytes([b[0], b[1], b[2], b[3]]) & 0xFFFF) as usize;
    let (gt, pr) = (&buf.gt[..n * 4], &buf.file[..n * 4]);
    let mut g4 = gt.chunks_exact(4 * LANES);
    let mut p4 = pr.chunks_exact(4 * LANES);
    let counts = &mut buf.counts[..];
    for (g, p) in (&mut g4).zip(&mut p4) {
        for l in 0..LANES {
            let cell = rows[id(&g[4 * l..])] + cols[id(&p[4 * l..])];
            counts[l * stride + cell as usize] += 1;
        }
    }
    for (g, p) in g4
        .remainder()
        .chunks_exact(4)
        .zip(p4.remainder().chunks_exact(4))
    {
        counts[(rows[id(g)] + cols[id(p)]) as usize] += 1;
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

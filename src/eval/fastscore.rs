//! The fast path of scoring SemanticKITTI-layout prediction files: only what scoring needs is
//! read — the label and prediction files, and of the point file only its size (the number of
//! points), as semantic-kitti-api's `evaluate_semantics.py`, which never opens it. The two files
//! are mapped and read once, raw ids are mapped to the matrix through two 65 536-entry tables
//! made once, and the pairs are counted straight into it; with AVX2, a group of eight equal pairs
//! (labels come in runs) is counted at once. It gives the counts of the general path (load the
//! scan, map its labels, read the predictions) or declines: any file or value that path would
//! refuse sends the scan back to it, so that its errors stay the only ones. The one difference:
//! the point values are not read, so a non-finite point (which the general path refuses) does not
//! fail the scan; with `drop_invalid` (which drops such points, and so changes the count) the
//! points are read and checked, and a scan with one is left to the general path.

use super::score::Confusion;
use crate::dataset::{Dataset, Kind, Points, ScanRef};
use crate::formats::{map_streamed, map_whole_file, open_regular, MAX_POINT_FILE_BYTES};
use crate::geometry::fastmath::vectorised;
use std::path::Path;

/// Where a pair of raw semantic ids (low 16 bits of a stored label) is counted in the matrix
/// of a scan, as two tables made once and shared by the threads: raw id → row offset (g · size)
/// and → column (p), an unknown id → an offset past the matrix, so that a pair with one lands in
/// the spill area after it and no per-point test is needed.
pub struct Table {
    /// the confusion matrix's side: the classes and the ignore class
    size: usize,
    rows: Vec<u32>,
    cols: Vec<u32>,
    /// the largest entry of `rows` and `cols`
    max: u32,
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
        let class = |id| ds.label_map.class_of(id).filter(|&c| (c as usize) < size);
        let (mut rows, mut cols) = (Vec::with_capacity(1 << 16), Vec::with_capacity(1 << 16));
        for id in 0..=u16::MAX as u32 {
            let c = class(id);
            rows.push(c.map_or(spill, |c| c as u32 * size as u32));
            cols.push(c.map_or(spill, |c| c as u32));
        }
        let max = rows.iter().chain(&cols).copied().max().unwrap_or(0);
        Some(Table {
            size,
            rows,
            cols,
            max,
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

/// The interleaved confusion matrices of one scan.
const LANES: usize = 8;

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
        if !vectorised(|| all_finite(&points)) {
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
    let (rows, cols, counts) = (&table.rows[..], &table.cols[..], &mut buf.counts[..]);
    let max = table.max as usize;
    // both files mapped (page-aligned, so that their bytes are u32s), read once by the count
    let gt = map_streamed(lp, &gt_file, gt_len).ok()?;
    let pr = map_streamed(pred_path, &pred_file, pred_len).ok()?;
    let (Ok(gt), Ok(pr)) = (
        bytemuck::try_cast_slice::<u8, u32>(&gt),
        bytemuck::try_cast_slice::<u8, u32>(&pr),
    ) else {
        return None;
    };
    if gt.len() != n || pr.len() != n {
        return None;
    }
    count(rows, cols, max, stride, gt, pr, counts);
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

/// Counts the (gt, pred) pairs of one chunk (u32 labels, raw id in the low 16 bits) into
/// the `LANES` matrices of `counts`, `stride` apart; `max`: the largest entry of the tables.
#[inline(always)]
fn count(
    rows: &[u32],
    cols: &[u32],
    max: usize,
    stride: usize,
    gt: &[u32],
    pr: &[u32],
    counts: &mut [u32],
) {
    // the tables have an entry for every u16, each at most `max`, so that a cell is at most
    // 2 max < stride and lane l's index l · stride + cell is inside `counts`
    assert!(rows.len() == 1 << 16 && cols.len() == 1 << 16 && gt.len() == pr.len());
    assert!(2 * max < stride && counts.len() == LANES * stride);
    let whole = gt.len() / LANES * LANES;
    #[cfg(target_arch = "x86_64")]
    let done = if crate::geometry::fastmath::wide() {
        // SAFETY: the CPU has AVX2; the bounds are asserted above
        unsafe { count_runs_avx2(rows, cols, stride, &gt[..whole], &pr[..whole], counts) };
        whole
    } else {
        0
    };
    #[cfg(not(target_arch = "x86_64"))]
    let done = 0;
    let (gt, pr) = (&gt[done..], &pr[done..]);
    let mut g8 = gt.chunks_exact(LANES);
    let mut p8 = pr.chunks_exact(LANES);
    for (g, p) in (&mut g8).zip(&mut p8) {
        for l in 0..LANES {
            // SAFETY: id() < 2^16 = the tables' length, and the cell's bound is asserted above
            unsafe { bump(rows, cols, l * stride, g[l], p[l], counts) };
        }
    }
    for (&g, &p) in g8.remainder().iter().zip(p8.remainder()) {
        counts[(rows[id(g)] + cols[id(p)]) as usize] += 1;
    }
}

/// The raw semantic id of a stored label.
#[inline(always)]
fn id(v: u32) -> usize {
    (v & 0xFFFF) as usize
}

/// Counts one pair into the matrix at `lane` (an offset into `counts`).
///
/// # Safety
/// `lane` + the pair's cell must be inside `counts` (the tables are 2^16 long).
#[inline(always)]
unsafe fn bump(rows: &[u32], cols: &[u32], lane: usize, g: u32, p: u32, counts: &mut [u32]) {
    let cell = *rows.get_unchecked(id(g)) + *cols.get_unchecked(id(p));
    *counts.get_unchecked_mut(lane + cell as usize) += 1;
}

/// [`count`] of whole groups of eight pairs, with AVX2: labels come in runs (a ring crosses
/// one object after another), so that most groups hold one (gt, pred) pair eight times, and
/// mostly the pair of the group before; such a group is compared in a few instructions and
/// counted into a running total, and only a mixed group is counted pair by pair.
///
/// # Safety
/// The CPU has AVX2, `gt` and `pr` are as long and a multiple of eight, and the bounds of
/// [`count`] hold.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn count_runs_avx2(
    rows: &[u32],
    cols: &[u32],
    stride: usize,
    gt: &[u32],
    pr: &[u32],
    counts: &mut [u32],
) {
    use std::arch::x86_64::*;
    let low = _mm256_set1_epi32(0xFFFF);
    // the current run of uniform groups: its pair (gt id low, pred id high), its cell (into
    // matrix 0) and its count so far; first, the pair of the first point, none counted
    let (Some(&g0), Some(&p0)) = (gt.first(), pr.first()) else {
        return;
    };
    let mut key = _mm256_set1_epi32((id(g0) | id(p0) << 16) as i32);
    // SAFETY: the tables are 2^16 long; every cell's bound is asserted by `count`
    let mut cell = unsafe { (*rows.get_unchecked(id(g0)) + *cols.get_unchecked(id(p0))) as usize };
    let mut run = 0u32;
    for (g, p) in gt.chunks_exact(LANES).zip(pr.chunks_exact(LANES)) {
        // SAFETY: each chunk holds eight u32s
        let (vg, vp) = unsafe {
            (
                _mm256_loadu_si256(g.as_ptr().cast()),
                _mm256_loadu_si256(p.as_ptr().cast()),
            )
        };
        // the two raw ids of each pair in one u32: gt low, pred high
        let pairs = _mm256_or_si256(_mm256_and_si256(vg, low), _mm256_slli_epi32(vp, 16));
        if _mm256_movemask_epi8(_mm256_cmpeq_epi32(pairs, key)) == -1 {
            run += LANES as u32;
            continue;
        }
        let first = _mm256_broadcastd_epi32(_mm256_castsi256_si128(pairs));
        if _mm256_movemask_epi8(_mm256_cmpeq_epi32(pairs, first)) == -1 {
            // a new run: the last one is counted
            // SAFETY: as above
            unsafe {
                *counts.get_unchecked_mut(cell) += run;
                cell = (*rows.get_unchecked(id(g[0])) + *cols.get_unchecked(id(p[0]))) as usize;
            }
            (key, run) = (first, LANES as u32);
        } else {
            for l in 0..LANES {
                // SAFETY: as in `count`
                unsafe { bump(rows, cols, l * stride, g[l], p[l], counts) };
            }
        }
    }
    // SAFETY: as above
    unsafe { *counts.get_unchecked_mut(cell) += run };
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::fastmath::with_baseline;

    /// Labels in runs of one pair with mixed stretches between them, some ids unknown (the
    /// spill area), instance bits set, a length that is not a multiple of eight.
    fn labels(seed: u64, n: usize) -> (Vec<u32>, Vec<u32>) {
        let mut s = seed;
        let mut next = move || {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (s >> 33) as u32
        };
        let (mut gt, mut pr) = (Vec::new(), Vec::new());
        while gt.len() < n {
            let (g, p) = (next() % 24, next() % 24);
            let len = [1, 3, 8, 17, 64][next() as usize % 5];
            for _ in 0..len {
                let mixed = next() % 4 == 0;
                gt.push(next() << 16 | g);
                pr.push(next() << 16 | if mixed { next() % 24 } else { p });
            }
        }
        gt.truncate(n);
        pr.truncate(n);
        (gt, pr)
    }

    #[test]
    fn counting_in_runs_equals_counting_each_pair() {
        // a 20 × 20 matrix; ids 20..24 unknown
        let size = 20;
        let spill = (size * size + size) as u32;
        let rows: Vec<u32> = (0..=u16::MAX as u32)
            .map(|id| if id < 20 { id * 20 } else { spill })
            .collect();
        let cols: Vec<u32> = (0..=u16::MAX as u32)
            .map(|id| if id < 20 { id } else { spill })
            .collect();
        let stride = 2 * (size * size + size) + 1;
        for (seed, n) in [(1, 0), (2, 5), (3, 8), (4, 1001), (5, 40_003)] {
            let (gt, pr) = labels(seed, n);
            // each pair by hand: the cell, or the spill area
            let mut want = vec![0u64; size * size + 1];
            for (&g, &p) in gt.iter().zip(&pr) {
                let (g, p) = ((g & 0xFFFF) as usize, (p & 0xFFFF) as usize);
                want[if g < size && p < size {
                    g * size + p
                } else {
                    size * size
                }] += 1;
            }
            for baseline in [false, true] {
                let mut counts = vec![0u32; LANES * stride];
                let mut run = || count(&rows, &cols, spill as usize, stride, &gt, &pr, &mut counts);
                if baseline {
                    with_baseline(run)
                } else {
                    run()
                }
                let mut got = vec![0u64; size * size + 1];
                for l in 0..LANES {
                    for (c, &v) in counts[l * stride..(l + 1) * stride].iter().enumerate() {
                        got[c.min(size * size)] += v as u64;
                    }
                }
                assert_eq!(got, want, "seed {seed}, n {n}, baseline {baseline}");
            }
        }
    }
}

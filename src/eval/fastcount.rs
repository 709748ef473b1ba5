//! Counting the (gt, prediction) pairs of one scan into interleaved confusion matrices, as fast
//! as the machine allows: the raw ids of a pair (the low 16 bits of a stored label) are looked up
//! in the two tables of [`super::fastscore::Table`]. Labels come in runs along a ring, so that
//! with AVX-512 or AVX2 each pair is compared with the one before it, sixteen or eight at a time
//! and without a branch; where they differ (a run starts) the pair and its place are stored, and
//! each run is then counted at once, its length the distance to the next start. Without either,
//! pair by pair. All give the same counts (`counting_in_runs_equals_counting_each_pair`).
//!
//! The module is private to `eval`, and what its unchecked accesses rely on is in its types: a
//! [`Simd`] is made only by detection, and a [`Lookup`] measures its largest entry itself.

/// The interleaved confusion matrices of one scan.
pub(super) const LANES: usize = 8;

/// The entry of raw id `id` in a table of a [`Lookup`]: past its end, the last (the spill area).
#[inline(always)]
fn at(table: &[u32], id: usize) -> u32 {
    // SAFETY: a Lookup's tables are not empty (`Lookup::new`); the index is clamped below len
    unsafe { *table.get_unchecked(id.min(table.len() - 1)) }
}

/// The two tables [`count`] reads (raw id → row offset, raw id → column) and their largest
/// entry, measured when they are made, so that `count` can bound every cell it writes.
pub(super) struct Lookup {
    rows: Vec<u32>,
    cols: Vec<u32>,
    max: u32,
}

impl Lookup {
    /// The tables, when neither is empty.
    pub(super) fn new(rows: Vec<u32>, cols: Vec<u32>) -> Option<Lookup> {
        let max = rows.iter().chain(&cols).copied().max()?;
        (!rows.is_empty() && !cols.is_empty()).then_some(Lookup { rows, cols, max })
    }
    /// The largest entry of either table.
    pub(super) fn max(&self) -> usize {
        self.max as usize
    }
}

/// The instructions [`count`] uses. Only [`Simd::detect`] makes one, so a value names
/// instructions the CPU has.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct Simd(Isa);

#[derive(Clone, Copy, Debug, PartialEq)]
enum Isa {
    /// run starts found sixteen pairs at a time
    Avx512,
    /// run starts found eight pairs at a time
    Avx2,
    /// pair by pair
    Baseline,
}

impl Simd {
    /// The widest instructions this CPU has (pair by pair where the fast maths is off).
    pub(super) fn detect() -> Simd {
        #[cfg(target_arch = "x86_64")]
        if crate::geometry::fastmath::wide() {
            if std::is_x86_feature_detected!("avx512f") {
                return Simd(Isa::Avx512);
            }
            return Simd(Isa::Avx2);
        }
        Simd(Isa::Baseline)
    }
}

/// Counts the (gt, pred) pairs of one scan (u32 labels, raw id in the low 16 bits) into
/// the `LANES` matrices of `counts`, `stride` apart, through `lookup`.
#[inline(always)]
pub(super) fn count(
    simd: Simd,
    lookup: &Lookup,
    stride: usize,
    gt: &[u32],
    pr: &[u32],
    counts: &mut [u32],
) {
    let (rows, cols) = (&lookup.rows[..], &lookup.cols[..]);
    // every id has an entry (`at`), each at most `max`, so that a cell is at most 2 max <
    // stride and lane l's index l · stride + cell is inside `counts`
    assert!(gt.len() == pr.len());
    assert!(2 * lookup.max() < stride && counts.len() == LANES * stride);
    #[cfg(target_arch = "x86_64")]
    let done = match simd.0 {
        Isa::Avx512 => {
            let whole = gt.len() / 16 * 16;
            // SAFETY: the CPU has AVX-512F (`detect`); the bounds are asserted above
            unsafe { count_runs_avx512(rows, cols, stride, &gt[..whole], &pr[..whole], counts) };
            whole
        }
        Isa::Avx2 => {
            let whole = gt.len() / LANES * LANES;
            // SAFETY: the CPU has AVX2; the bounds are asserted above
            unsafe { count_runs_avx2(rows, cols, stride, &gt[..whole], &pr[..whole], counts) };
            whole
        }
        Isa::Baseline => 0,
    };
    #[cfg(not(target_arch = "x86_64"))]
    let done = {
        let _ = simd;
        0
    };
    let (gt, pr) = (&gt[done..], &pr[done..]);
    let mut g8 = gt.chunks_exact(LANES);
    let mut p8 = pr.chunks_exact(LANES);
    for (g, p) in (&mut g8).zip(&mut p8) {
        for l in 0..LANES {
            // SAFETY: the cell's bound is asserted above
            unsafe { bump(rows, cols, l * stride, g[l], p[l], counts) };
        }
    }
    for (&g, &p) in g8.remainder().iter().zip(p8.remainder()) {
        counts[(at(rows, id(g)) + at(cols, id(p))) as usize] += 1;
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
/// `lane` + the pair's cell must be inside `counts` (`count`'s assertions).
#[inline(always)]
unsafe fn bump(rows: &[u32], cols: &[u32], lane: usize, g: u32, p: u32, counts: &mut [u32]) {
    let cell = at(rows, id(g)) + at(cols, id(p));
    *counts.get_unchecked_mut(lane + cell as usize) += 1;
}

/// The pairs whose run starts are gathered before they are counted.
const BLOCK: usize = 4096;

/// How far ahead the labels are asked for, in u32s: one page, since the hardware's prefetch stops
/// at the end of a page (measured against none, half a page, two and four pages in
/// docs/performance.md).
const AHEAD: usize = 1024;

/// [`count`] of whole chunks of `W` pairs by their run starts. `starts(g, p, at, keys, places)`
/// is given chunk `g`, `p` whose first pair is at `at`: it stores, first to last, the pair (gt id
/// low, pred id high) and the place of each pair that differs from the one before it (the first
/// pair of all differs), and says how many. After each block, `front(keys, places, counts)` may
/// count the first runs itself and says how many; the others but the last are counted here, and
/// the last goes on into the next block.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn count_by_starts<const W: usize>(
    rows: &[u32],
    cols: &[u32],
    stride: usize,
    gt: &[u32],
    pr: &[u32],
    counts: &mut [u32],
    mut starts: impl FnMut(&[u32], &[u32], u32, &mut [u32], &mut [u32]) -> usize,
    mut front: impl FnMut(&[u32], &[u32], &mut [u32]) -> usize,
) {
    // room for the open run carried in, a start at every pair, and a whole chunk's stores
    let mut keys = [0u32; BLOCK + 32];
    let mut places = [0u32; BLOCK + 32];
    let mut open = 0;
    for (b, (gb, pb)) in gt.chunks(BLOCK).zip(pr.chunks(BLOCK)).enumerate() {
        for (c, (g, p)) in gb.chunks_exact(W).zip(pb.chunks_exact(W)).enumerate() {
            #[cfg(target_arch = "x86_64")]
            {
                use std::arch::x86_64::{_mm_prefetch, _MM_HINT_T0};
                // SAFETY: a prefetch reads nothing and faults on no address
                unsafe {
                    _mm_prefetch::<_MM_HINT_T0>(g.as_ptr().wrapping_add(AHEAD).cast());
                    _mm_prefetch::<_MM_HINT_T0>(p.as_ptr().wrapping_add(AHEAD).cast());
                }
            }
            let at = (b * BLOCK + c * W) as u32;
            let (k, s) = (&mut keys[open..open + W], &mut places[open..open + W]);
            open += starts(g, p, at, k, s);
        }
        let done = front(&keys[..open], &places[..open], counts);
        for (i, (k, s)) in keys[done..open]
            .windows(2)
            .zip(places[done..open].windows(2))
            .enumerate()
        {
            let cell = at(rows, id(k[0])) + at(cols, (k[0] >> 16) as usize);
            // SAFETY: the cell's bound is asserted by `count`
            unsafe {
                *counts.get_unchecked_mut((i % LANES) * stride + cell as usize) += s[1] - s[0]
            };
        }
        (keys[0], places[0], open) = (keys[open - 1], places[open - 1], 1);
    }
    if open == 1 {
        let cell = at(rows, id(keys[0])) + at(cols, (keys[0] >> 16) as usize);
        // SAFETY: as above
        unsafe { *counts.get_unchecked_mut(cell as usize) += gt.len() as u32 - places[0] };
    }
}

/// The pair before the first of `gt`, `pr`: any other (so that the first starts a run).
#[inline(always)]
fn before_first(gt: &[u32], pr: &[u32]) -> i32 {
    let (g, p) = (
        gt.first().map_or(0, |&g| id(g)),
        pr.first().map_or(0, |&p| id(p)),
    );
    !((g | p << 16) as u32) as i32
}

/// [`count`] of whole chunks of sixteen pairs with AVX-512 ([`count_by_starts`]: the starts
/// compressed; the cells of sixteen runs at a time gathered).
///
/// # Safety
/// The CPU has AVX-512F, `gt` and `pr` are as long and a multiple of sixteen, and the bounds
/// of [`count`] hold.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,popcnt")]
unsafe fn count_runs_avx512(
    rows: &[u32],
    cols: &[u32],
    stride: usize,
    gt: &[u32],
    pr: &[u32],
    counts: &mut [u32],
) {
    use std::arch::x86_64::*;
    let low = _mm512_set1_epi32(0xFFFF);
    let iota = _mm512_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15);
    let mut before = _mm512_set1_epi32(before_first(gt, pr));
    let starts = |g: &[u32], p: &[u32], at: u32, keys: &mut [u32], places: &mut [u32]| {
        assert!(g.len() == 16 && p.len() == 16 && keys.len() == 16 && places.len() == 16);
        // SAFETY: sixteen u32s each (asserted)
        let (vg, vp) = unsafe {
            (
                _mm512_loadu_si512(g.as_ptr().cast()),
                _mm512_loadu_si512(p.as_ptr().cast()),
            )
        };
        let pairs = _mm512_or_si512(_mm512_and_si512(vg, low), _mm512_slli_epi32(vp, 16));
        // lane i: pair i - 1 (lane 0: the last pair of the chunk before)
        let new = _mm512_cmpneq_epi32_mask(pairs, _mm512_alignr_epi32(pairs, before, 15));
        before = pairs;
        let places_of = _mm512_add_epi32(iota, _mm512_set1_epi32(at as i32));
        // SAFETY: as above
        unsafe {
            _mm512_storeu_si512(
                keys.as_mut_ptr().cast(),
                _mm512_maskz_compress_epi32(new, pairs),
            );
            _mm512_storeu_si512(
                places.as_mut_ptr().cast(),
                _mm512_maskz_compress_epi32(new, places_of),
            );
        }
        new.count_ones() as usize
    };
    let last = _mm512_set1_epi32(rows.len().min(cols.len()) as i32 - 1);
    let front = |keys: &[u32], places: &[u32], counts: &mut [u32]| {
        let mut done = 0;
        while done + 16 < keys.len() {
            // sixteen keys and seventeen places
            let (k, s) = (&keys[done..done + 16], &places[done..done + 17]);
            // SAFETY: as long as read (sliced above)
            let (k, s0, s1) = unsafe {
                (
                    _mm512_loadu_si512(k.as_ptr().cast()),
                    _mm512_loadu_si512(s.as_ptr().cast()),
                    _mm512_loadu_si512(s[1..].as_ptr().cast()),
                )
            };
            let g = _mm512_min_epu32(_mm512_and_si512(k, low), last);
            let p = _mm512_min_epu32(_mm512_srli_epi32(k, 16), last);
            // SAFETY: the ids are clamped below the tables' lengths
            let cell = unsafe {
                _mm512_add_epi32(
                    _mm512_i32gather_epi32::<4>(g, rows.as_ptr().cast()),
                    _mm512_i32gather_epi32::<4>(p, cols.as_ptr().cast()),
                )
            };
            let (mut cells, mut lens) = ([0u32; 16], [0u32; 16]);
            // SAFETY: sixteen u32s each
            unsafe {
                _mm512_storeu_si512(cells.as_mut_ptr().cast(), cell);
                _mm512_storeu_si512(lens.as_mut_ptr().cast(), _mm512_sub_epi32(s1, s0));
            }
            for l in 0..16 {
                // SAFETY: the cell's bound is asserted by `count`
                unsafe {
                    *counts.get_unchecked_mut((l % LANES) * stride + cells[l] as usize) += lens[l]
                };
            }
            done += 16;
        }
        done
    };
    count_by_starts::<16>(rows, cols, stride, gt, pr, counts, starts, front);
}

/// For each mask of eight lanes, the lanes set, first to last (then zeros): the permutation that
/// packs them to the front of a vector, which AVX2 cannot compress.
const PACK: [[u32; 8]; 256] = {
    let mut t = [[0u32; 8]; 256];
    let mut m = 0;
    while m < 256 {
        let (mut l, mut k) = (0, 0);
        while l < 8 {
            if m >> l & 1 == 1 {
                t[m][k] = l as u32;
                k += 1;
            }
            l += 1;
        }
        m += 1;
    }
    t
};

/// [`count`] of whole chunks of eight pairs with AVX2 ([`count_by_starts`]: the starts packed
/// by [`PACK`]).
///
/// # Safety
/// The CPU has AVX2, `gt` and `pr` are as long and a multiple of eight, and the bounds of
/// [`count`] hold.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,popcnt")]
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
    let iota = _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7);
    let rotate = _mm256_setr_epi32(7, 0, 1, 2, 3, 4, 5, 6);
    // lane 0: the pair before the chunk's first
    let mut before = _mm256_set1_epi32(before_first(gt, pr));
    let starts = |g: &[u32], p: &[u32], at: u32, keys: &mut [u32], places: &mut [u32]| {
        assert!(g.len() == 8 && p.len() == 8 && keys.len() == 8 && places.len() == 8);
        // SAFETY: eight u32s each (asserted)
        let (vg, vp) = unsafe {
            (
                _mm256_loadu_si256(g.as_ptr().cast()),
                _mm256_loadu_si256(p.as_ptr().cast()),
            )
        };
        let pairs = _mm256_or_si256(_mm256_and_si256(vg, low), _mm256_slli_epi32(vp, 16));
        // lane i: pair i - 1; lane 0: the last pair of the chunk before
        let rotated = _mm256_permutevar8x32_epi32(pairs, rotate);
        let previous = _mm256_blend_epi32::<1>(rotated, before);
        before = rotated;
        let same = _mm256_movemask_ps(_mm256_castsi256_ps(_mm256_cmpeq_epi32(pairs, previous)));
        let new = !same as usize & 0xFF;
        let places_of = _mm256_add_epi32(iota, _mm256_set1_epi32(at as i32));
        let pack = PACK[new];
        // SAFETY: eight u32s each (asserted)
        unsafe {
            let pack = _mm256_loadu_si256(pack.as_ptr().cast());
            _mm256_storeu_si256(
                keys.as_mut_ptr().cast(),
                _mm256_permutevar8x32_epi32(pairs, pack),
            );
            _mm256_storeu_si256(
                places.as_mut_ptr().cast(),
                _mm256_permutevar8x32_epi32(places_of, pack),
            );
        }
        new.count_ones() as usize
    };
    count_by_starts::<8>(rows, cols, stride, gt, pr, counts, starts, |_, _, _| 0);
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::fastmath::with_baseline;

    /// The instructions this CPU can run, the widest first; a CI machine without them says so.
    fn available() -> Vec<Simd> {
        let mut all = vec![Simd(Isa::Baseline)];
        #[cfg(target_arch = "x86_64")]
        {
            if std::is_x86_feature_detected!("avx2") {
                all.insert(0, Simd(Isa::Avx2));
            }
            if std::is_x86_feature_detected!("avx512f") {
                all.insert(0, Simd(Isa::Avx512));
            }
        }
        if all.len() < 3 {
            // the real stderr, which libtest does not capture, so that scripts/test counts it
            use std::io::Write;
            let _ = writeln!(
                std::io::stderr(),
                "SKIP [cpu]: this CPU lacks some of AVX-512F and AVX2; {all:?} tested"
            );
        }
        assert_eq!(with_baseline(Simd::detect), Simd(Isa::Baseline));
        all
    }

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
        // a 20 × 20 matrix; ids 20.. unknown, read from the tables' last entry
        let size = 20;
        let spill = (size * size + size) as u32;
        let rows: Vec<u32> = (0..21)
            .map(|id| if id < 20 { id * 20 } else { spill })
            .collect();
        let cols: Vec<u32> = (0..21).map(|id| if id < 20 { id } else { spill }).collect();
        let stride = 2 * (size * size + size) + 1;
        let lookup = Lookup::new(rows, cols).unwrap();
        assert_eq!(lookup.max(), spill as usize);
        // and one run over three blocks and more (of 4096 pairs), an unknown id at its end
        let n = 3 * BLOCK + 21;
        let long = |v: u32| (0..n).map(move |i| v | (i as u32) << 16);
        let one_run = (
            long(7).collect(),
            long(3).take(n - 1).chain([0xFFFF]).collect(),
        );
        let cases = [(1, 0), (2, 5), (3, 8), (4, 1001), (5, 40_003)];
        let cases = cases
            .iter()
            .map(|&(seed, n)| labels(seed, n))
            .chain([one_run]);
        for (gt, pr) in cases {
            let n: usize = gt.len();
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
            for simd in available() {
                let mut counts = vec![0u32; LANES * stride];
                count(simd, &lookup, stride, &gt, &pr, &mut counts);
                let mut got = vec![0u64; size * size + 1];
                for l in 0..LANES {
                    for (c, &v) in counts[l * stride..(l + 1) * stride].iter().enumerate() {
                        got[c.min(size * size)] += v as u64;
                    }
                }
                assert_eq!(got, want, "n {n}, {simd:?}");
            }
        }
    }
}

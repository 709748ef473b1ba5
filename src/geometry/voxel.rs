//! Cylindrical voxelisation as Cylinder3D does it: rho = hypot(x, y), phi = atan2(y, x) and z in f32;
//! clipped into the bounds and divided by (max − min)/(grid − 1) in f64 (numpy promotes to the
//! f64 bounds), floored. Each occupied cell takes the majority class of its points, ties to the
//! lowest class; by default the ignore class only wins a cell none of whose points is labeled.

use super::fastmath::{any_flagged, fast_atan2, floor_near, floor_nonneg_f64, ATAN2_MAX_ERR};

/// Grid size and bounds.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct VoxelSpec {
    /// cells along rho, phi, z
    pub grid: [usize; 3],
    /// [rho_min, phi_min, z_min]
    pub min: [f64; 3],
    /// [rho_max, phi_max, z_max]
    pub max: [f64; 3],
    /// Cylinder3D's vote: ignore (0) votes like a class and wins its ties
    pub vote_ignore: bool,
}

/// The cell of every point, and the occupied cells with their labels.
#[derive(Clone, Debug, PartialEq)]
pub struct Voxels {
    /// the (rho, phi, z) cell of every point, in point order
    pub point_cell: Vec<[i32; 3]>,
    /// occupied cells, sorted lexicographically
    pub cells: Vec<[i32; 3]>,
    /// the class each of `cells` wins (0 = ignore; all 0 for an unlabeled scan)
    pub labels: Vec<u8>,
}

/// Per-spec constants of [`cell`]: the intervals (max − min)/(grid − 1) and the phi margin.
#[derive(Clone, Copy, Debug)]
pub struct CellConsts {
    interval: [f64; 3],
    phi_interval: f32,
    phi_margin: f32,
}

impl CellConsts {
    /// The constants of `spec`: each axis's interval in f64, phi's also in f32, and its margin.
    pub fn new(spec: &VoxelSpec) -> Self {
        let interval = [0, 1, 2].map(|a| (spec.max[a] - spec.min[a]) / (spec.grid[a] as f64 - 1.0));
        let phi_interval = interval[1] as f32;
        CellConsts {
            interval,
            phi_interval,
            phi_margin: ATAN2_MAX_ERR / phi_interval + 8.0 * f32::EPSILON * spec.grid[1] as f32,
        }
    }
    /// Cylinder3D's cell along axis `a` of the value `v`, clipped into the bounds and divided in f64
    /// (the quotient is >= 0; NaN gives 0, as `floor(NaN) as i32` does).
    #[inline(always)]
    fn index(&self, spec: &VoxelSpec, a: usize, v: f64) -> i32 {
        floor_nonneg_f64((v.clamp(spec.min[a], spec.max[a]) - spec.min[a]) / self.interval[a])
    }
    /// The phi cell before the floor, estimated: within `phi_margin` of the exact value.
    #[inline(always)]
    fn phi_estimate(&self, spec: &VoxelSpec, x: f32, y: f32) -> f32 {
        let (pmin, pmax) = (spec.min[1] as f32, spec.max[1] as f32);
        (fast_atan2(y, x).clamp(pmin, pmax) - pmin) / self.phi_interval
    }
    /// The phi cell as numpy computes it: atan2 in f32, the rest in f64.
    #[inline(always)]
    fn phi_exact(&self, spec: &VoxelSpec, x: f32, y: f32) -> i32 {
        self.index(spec, 1, super::angles::atan2_f32(y, x) as f64)
    }
}

/// The (rho, phi, z) cell of a point: phi by the fast estimate unless it falls near a cell
/// boundary, then exactly.
#[inline]
pub fn cell(x: f32, y: f32, z: f32, spec: &VoxelSpec, k: &CellConsts) -> [i32; 3] {
    let rho = (x * x + y * y).sqrt();
    let (phi, near) = floor_near(k.phi_estimate(spec, x, y), k.phi_margin);
    let phi = if near { k.phi_exact(spec, x, y) } else { phi };
    [
        k.index(spec, 0, rho as f64),
        phi,
        k.index(spec, 2, z as f64),
    ]
}

/// The cell of every point: a branch-free pass with the phi estimate, then the exact evaluation
/// for the few points whose estimate lies near a phi cell boundary.
pub fn cells(x: &[f32], y: &[f32], z: &[f32], spec: &VoxelSpec) -> Vec<[i32; 3]> {
    super::fastmath::vectorised(
        #[inline(always)]
        || cells_impl(x, y, z, spec),
    )
}

#[inline(always)]
fn cells_impl(x: &[f32], y: &[f32], z: &[f32], spec: &VoxelSpec) -> Vec<[i32; 3]> {
    const BLOCK: usize = 256;
    let k = CellConsts::new(spec);
    let n = x.len();
    // filled block by block, never zeroed
    let mut out: Vec<[i32; 3]> = Vec::with_capacity(n);
    let (mut rc, mut pc, mut zc, mut near) =
        ([0i32; BLOCK], [0i32; BLOCK], [0i32; BLOCK], [0i32; BLOCK]);
    for base in (0..n).step_by(BLOCK) {
        let m = BLOCK.min(n - base);
        // branch-free, one plain array per value: rho and z cells in f64 as numpy, the phi cell
        // from the estimate, and a flag where the estimate lies near a phi cell boundary
        let phi = pc.iter_mut().zip(&mut near);
        for ((x, y), (p, nr)) in x[base..base + m].iter().zip(&y[base..base + m]).zip(phi) {
            let (phi, close) = floor_near(k.phi_estimate(spec, *x, *y), k.phi_margin);
            (*p, *nr) = (phi, close as i32);
        }
        for ((x, y), r) in x[base..base + m]
            .iter()
            .zip(&y[base..base + m])
            .zip(&mut rc)
        {
            *r = k.index(spec, 0, (x * x + y * y).sqrt() as f64);
        }
        for (z, zv) in z[base..base + m].iter().zip(&mut zc) {
            *zv = k.index(spec, 2, *z as f64);
        }
        // the exact phi for the flagged points, as in the projection
        if any_flagged(&near[..m], 1) {
            for j in (0..m).filter(|&j| near[j] != 0) {
                pc[j] = k.phi_exact(spec, x[base + j], y[base + j]);
            }
        }
        out.extend((0..m).map(|j| [rc[j], pc[j], zc[j]]));
    }
    out
}

/// A packed (cell key << 8 | label) value: u32 when the grid's keys fit in 24 bits (the LaserMix
/// and Cylinder3D grids), else u64. Half the bytes to sort where it fits.
trait Packed: Copy + Default {
    fn pack(key: u64, label: u8) -> Self;
    fn bits(self) -> u64;
    fn key(self) -> u64 {
        self.bits() >> 8
    }
    fn label(self) -> u8 {
        self.bits() as u8
    }
}
impl Packed for u32 {
    fn pack(key: u64, label: u8) -> Self {
        (key as u32) << 8 | label as u32
    }
    fn bits(self) -> u64 {
        self as u64
    }
}
impl Packed for u64 {
    fn pack(key: u64, label: u8) -> Self {
        key << 8 | label as u64
    }
    fn bits(self) -> u64 {
        self
    }
}

/// LSD radix sort of packed values by their keys of `key_bits` bits, by 11-bit digits (two passes
/// for the LaserMix grid's 20-bit keys), all histograms counted in one pass first.
fn radix_sort<T: Packed>(v: &mut Vec<T>, key_bits: u32) {
    const DIGIT: u32 = 11;
    const RADIX: usize = 1 << DIGIT;
    let passes = key_bits.div_ceil(DIGIT).max(1) as usize;
    let digit = |x: T, p: usize| ((x.bits() >> (8 + DIGIT as usize * p)) as usize) & (RADIX - 1);
    let mut counts = vec![[0usize; RADIX]; passes];
    for &x in v.iter() {
        for (p, c) in counts.iter_mut().enumerate() {
            c[digit(x, p)] += 1;
        }
    }
    let mut tmp = vec![T::default(); v.len()];
    for (p, count) in counts.iter_mut().enumerate() {
        // exclusive prefix sums: where each digit's values start
        let mut sum = 0;
        for c in count.iter_mut() {
            (*c, sum) = (sum, sum + *c);
        }
        for &x in v.iter() {
            let d = digit(x, p);
            tmp[count[d]] = x;
            count[d] += 1;
        }
        std::mem::swap(v, &mut tmp);
    }
}

/// Voxelises a scan; `labels` are class indices (0 = ignore) or None for unlabeled scans.
pub fn voxelize(
    x: &[f32],
    y: &[f32],
    z: &[f32],
    labels: Option<&[u8]>,
    spec: &VoxelSpec,
) -> Voxels {
    let point_cell = cells(x, y, z, spec);
    let cells_total = spec.grid.iter().map(|&g| g as u64).product::<u64>().max(2);
    let key_bits = 64 - (cells_total - 1).leading_zeros();
    let (cells, labels) = if key_bits <= 24 {
        occupied::<u32>(&point_cell, labels, spec, key_bits)
    } else {
        occupied::<u64>(&point_cell, labels, spec, key_bits)
    };
    Voxels {
        point_cell,
        cells,
        labels,
    }
}

/// The occupied cells, sorted, and the label each one wins.
fn occupied<T: Packed>(
    point_cell: &[[i32; 3]],
    labels: Option<&[u8]>,
    spec: &VoxelSpec,
    key_bits: u32,
) -> (Vec<[i32; 3]>, Vec<u8>) {
    let [_, ga, gz] = spec.grid.map(|g| g as u64);
    let key = |c: &[i32; 3]| (c[0] as u64 * ga + c[1] as u64) * gz + c[2] as u64;
    let mut packed: Vec<T> = match labels {
        Some(l) => point_cell
            .iter()
            .zip(l)
            .map(|(c, &l)| T::pack(key(c), l))
            .collect(),
        None => point_cell.iter().map(|c| T::pack(key(c), 0)).collect(),
    };
    radix_sort(&mut packed, key_bits);
    let mut cells = Vec::new();
    let mut out_labels = Vec::new();
    let mut counts = [0u32; 256];
    let mut i = 0;
    while i < packed.len() {
        let k = packed[i].key();
        let run = packed[i..].iter().position(|p| p.key() != k);
        let j = run.map_or(packed.len(), |r| i + r);
        let cell = &packed[i..j];
        let first = cell[0].label();
        // one label (the common case) wins its cell, whatever it is
        let best = if cell.iter().all(|p| p.label() == first) {
            first
        } else {
            // majority among the labels present; ties to the lowest class; ignore (0) votes
            // only under vote_ignore, and otherwise wins only an all-ignore cell
            for p in cell {
                counts[p.label() as usize] += 1;
            }
            let mut best = 0u8;
            let mut best_n = 0;
            for p in cell {
                let (c, cnt) = (p.label(), counts[p.label() as usize]);
                if (c != 0 || spec.vote_ignore) && (cnt > best_n || (cnt == best_n && c < best)) {
                    best_n = cnt;
                    best = c;
                }
            }
            for p in cell {
                counts[p.label() as usize] = 0;
            }
            best
        };
        let zc = (k % gz) as i32;
        let ac = ((k / gz) % ga) as i32;
        let rc = (k / gz / ga) as i32;
        cells.push([rc, ac, zc]);
        out_labels.push(best);
        i = j;
    }
    (cells, out_labels)
}

#[cfg(test)]
mod tests {
    use super::*;
    fn spec(vote_ignore: bool) -> VoxelSpec {
        VoxelSpec {
            grid: [240, 180, 20],
            min: [0.0, -std::f64::consts::PI, -4.0],
            max: [50.0, std::f64::consts::PI, 2.0],
            vote_ignore,
        }
    }
    #[test]
    fn golden_cell_and_border_cells() {
        // issue #3: (10, 10, 0) -> (67, 111, 12) on [240, 180, 20]
        assert_eq!(
            cell(
                10.0,
                10.0,
                0.0,
                &spec(false),
                &CellConsts::new(&spec(false))
            ),
            [67, 111, 12]
        );
        // outside the bounds: clipped into the border cells
        assert_eq!(
            cell(
                100.0,
                0.0,
                9.0,
                &spec(false),
                &CellConsts::new(&spec(false))
            ),
            [239, 89, 19]
        );
        assert_eq!(
            cell(0.0, 0.0, -9.0, &spec(false), &CellConsts::new(&spec(false)))[2],
            0
        );
    }
    #[test]
    fn majority_vote_with_and_without_ignore() {
        let x = [10.0f32; 5];
        let y = [10.0f32; 5];
        let z = [0.0f32; 5];
        // three ignore votes, two for class 4
        let labels = [0u8, 0, 0, 4, 4];
        assert_eq!(
            voxelize(&x, &y, &z, Some(&labels), &spec(false)).labels,
            vec![4]
        );
        assert_eq!(
            voxelize(&x, &y, &z, Some(&labels), &spec(true)).labels,
            vec![0]
        );
        // tie between 3 and 5: lowest class wins; tie between ignore and 2 under vote_ignore: ignore
        assert_eq!(
            voxelize(&x[..4], &y[..4], &z[..4], Some(&[5, 3, 5, 3]), &spec(false)).labels,
            vec![3]
        );
        assert_eq!(
            voxelize(&x[..2], &y[..2], &z[..2], Some(&[0, 2]), &spec(true)).labels,
            vec![0]
        );
        assert_eq!(
            voxelize(&x[..2], &y[..2], &z[..2], Some(&[0, 0]), &spec(false)).labels,
            vec![0]
        );
    }
    #[test]
    fn votes_equal_a_naive_count_on_random_points() {
        // the LaserMix grid (keys packed in u32) and a finer one of 2^25 cells (u64), each with
        // points in a region of few cells, so that most cells get several points and mixed labels
        let fine = VoxelSpec {
            grid: [1024, 1024, 32],
            ..spec(false)
        };
        let mut rng = crate::core::rng::Rng::new(11);
        for (grid, size) in [(spec(false), 2.0), (fine, 0.2)] {
            let n = 50_000;
            let mut pts = [vec![], vec![], vec![]];
            let mut labels = vec![];
            for _ in 0..n {
                pts[0].push(rng.range(2.0, 2.0 + size) as f32);
                pts[1].push(rng.range(2.0, 2.0 + size) as f32);
                pts[2].push(rng.range(0.0, size) as f32);
                labels.push((rng.range(0.0, 4.0) as u8).min(3));
            }
            for vote_ignore in [false, true] {
                let spec = VoxelSpec {
                    vote_ignore,
                    ..grid
                };
                let v = voxelize(&pts[0], &pts[1], &pts[2], Some(&labels), &spec);
                let mut naive = std::collections::BTreeMap::<[i32; 3], [u32; 4]>::new();
                for (c, &l) in v.point_cell.iter().zip(&labels) {
                    naive.entry(*c).or_default()[l as usize] += 1;
                }
                assert_eq!(v.cells, naive.keys().copied().collect::<Vec<_>>());
                let want: Vec<u8> = naive
                    .values()
                    .map(|counts| {
                        let voters = if vote_ignore { 0 } else { 1 };
                        // the lowest class among the most voted, else ignore
                        (voters..4)
                            .filter(|&c| counts[c] > 0)
                            .max_by_key(|&c| (counts[c], std::cmp::Reverse(c)))
                            .unwrap_or(0) as u8
                    })
                    .collect();
                assert_eq!(v.labels, want, "{spec:?}");
                let cells = v.cells.len();
                assert!(cells > 20 && cells < n / 20, "{cells} cells");
            }
        }
    }
    #[test]
    fn cells_are_sorted_and_unique() {
        let x = [30.0f32, 1.0, 30.0, -5.0];
        let y = [1.0f32, 1.0, 1.0, 2.0];
        let z = [0.0f32, 1.0, 0.0, -1.0];
        let v = voxelize(&x, &y, &z, None, &spec(false));
        assert_eq!(v.cells.len(), 3);
        assert!(v.cells.windows(2).all(|w| w[0] < w[1]));
    }
}

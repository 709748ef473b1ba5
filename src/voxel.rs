//! Cylindrical voxelisation as Cylinder3D does it: rho = hypot(x, y), phi = atan2(y, x) and z in f32;
//! clipped into the bounds and divided by (max − min)/(grid − 1) in f64 (numpy promotes to the
//! f64 bounds), floored. Each occupied cell takes the majority class of its points, ties to the
//! lowest class; by default the ignore class only wins a cell none of whose points is labeled.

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
    pub point_cell: Vec<[i32; 3]>,
    /// occupied cells, sorted lexicographically
    pub cells: Vec<[i32; 3]>,
    pub labels: Vec<u8>,
}

/// The (rho, phi, z) cell of a point.
#[inline]
pub fn cell(x: f32, y: f32, z: f32, spec: &VoxelSpec) -> [i32; 3] {
    let rho = (x * x + y * y).sqrt();
    let phi = crate::project::atan2_f32(y, x);
    let pol = [rho as f64, phi as f64, z as f64];
    let mut out = [0i32; 3];
    for a in 0..3 {
        let interval = (spec.max[a] - spec.min[a]) / (spec.grid[a] as f64 - 1.0);
        let v = ((pol[a].clamp(spec.min[a], spec.max[a]) - spec.min[a]) / interval).floor();
        out[a] = v as i32;
    }
    out
}

/// Voxelises a scan; `labels` are class indices (0 = ignore) or None for unlabeled scans.
pub fn voxelize(
    x: &[f32],
    y: &[f32],
    z: &[f32],
    labels: Option<&[u8]>,
    spec: &VoxelSpec,
) -> Voxels {
    let n = x.len();
    let point_cell: Vec<[i32; 3]> = (0..n).map(|i| cell(x[i], y[i], z[i], spec)).collect();
    let [_, ga, gz] = spec.grid.map(|g| g as u64);
    let key = |c: &[i32; 3]| (c[0] as u64 * ga + c[1] as u64) * gz + c[2] as u64;
    let mut keyed: Vec<(u64, u8)> = point_cell
        .iter()
        .enumerate()
        .map(|(i, c)| (key(c), labels.map_or(0, |l| l[i])))
        .collect();
    keyed.sort_unstable();
    let mut cells = Vec::new();
    let mut out_labels = Vec::new();
    let mut counts = [0u32; 256];
    let mut i = 0;
    while i < keyed.len() {
        let k = keyed[i].0;
        let mut j = i;
        while j < keyed.len() && keyed[j].0 == k {
            counts[keyed[j].1 as usize] += 1;
            j += 1;
        }
        let first = if spec.vote_ignore { 0 } else { 1 };
        let mut best = 0u8;
        let mut best_n = 0;
        for (c, &cnt) in counts.iter().enumerate().skip(first) {
            if cnt > best_n {
                best_n = cnt;
                best = c as u8;
            }
        }
        for e in &keyed[i..j] {
            counts[e.1 as usize] = 0;
        }
        let zc = (k % gz) as i32;
        let ac = ((k / gz) % ga) as i32;
        let rc = (k / gz / ga) as i32;
        cells.push([rc, ac, zc]);
        out_labels.push(best);
        i = j;
    }
    Voxels {
        point_cell,
        cells,
        labels: out_labels,
    }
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
        assert_eq!(cell(10.0, 10.0, 0.0, &spec(false)), [67, 111, 12]);
        // outside the bounds: clipped into the border cells
        assert_eq!(cell(100.0, 0.0, 9.0, &spec(false)), [239, 89, 19]);
        assert_eq!(cell(0.0, 0.0, -9.0, &spec(false))[2], 0);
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
    fn cells_are_sorted_and_unique() {
        let x = [30.0f32, 1.0, 30.0, -5.0];
        let y = [1.0f32, 1.0, 1.0, 2.0];
        let z = [0.0f32, 1.0, 0.0, -1.0];
        let v = voxelize(&x, &y, &z, None, &spec(false));
        assert_eq!(v.cells.len(), 3);
        assert!(v.cells.windows(2).all(|w| w[0] < w[1]));
    }
}

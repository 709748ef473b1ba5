//! LaserMix as the paper and mmdet3d's transform define it, on the areas of
//! [`crate::geometry::areas`]: output 1 takes the even areas from A and the odd ones from B,
//! output 2 the complement; points keep their order inside an area. The grid variant alternates
//! azimuth × inclination cells like a checkerboard.

use super::Picks;
use crate::core::scan::Scan;
use crate::geometry::areas::{areas, sectors, PitchRange};

/// The end of the run of equal groups that starts at `start`: whole 16-group chunks are compared
/// branch-free (the compiler vectorises it), the last one group by group.
fn run_end<G: Copy + PartialEq>(groups: &[G], start: usize) -> usize {
    let g = groups[start];
    let mut i = start + 1;
    for chunk in groups[i..].chunks_exact(16) {
        if chunk.iter().fold(false, |any, &v| any | (v != g)) {
            break;
        }
        i += 16;
    }
    while i < groups.len() && groups[i] == g {
        i += 1;
    }
    i
}

/// The points of each of `k` groups as segments of consecutive indices, in input order.
pub fn group_runs<G: Copy + PartialEq + Into<u32>>(
    groups: &[G],
    k: usize,
    from_b: bool,
) -> Vec<Picks> {
    let mut out = vec![Picks::default(); k];
    let mut start = 0;
    while start < groups.len() {
        let end = run_end(groups, start);
        out[groups[start].into() as usize].push_run(from_b, start, end - start);
        start = end;
    }
    out
}

/// LaserMix of A and B with `n` areas: the picks of output 1 and output 2.
pub fn lasermix(a: &Scan, b: &Scan, n: usize, pitch: PitchRange) -> (Picks, Picks) {
    let ga = group_runs(&areas(a, n, pitch), n, false);
    let gb = group_runs(&areas(b, n, pitch), n, true);
    let mut out1 = Picks::default();
    let mut out2 = Picks::default();
    for area in 0..n {
        if area % 2 == 0 {
            out1.append(&ga[area]);
            out2.append(&gb[area]);
        } else {
            out1.append(&gb[area]);
            out2.append(&ga[area]);
        }
    }
    (out1, out2)
}

/// LaserMix on a grid of `sectors` azimuth × `n` inclination cells, alternating like a
/// checkerboard: cell (i, j) of output 1 comes from A when i + j is even. Cells in order of
/// inclination area, then sector.
pub fn lasermix_grid(
    a: &Scan,
    b: &Scan,
    n: usize,
    sector_count: usize,
    pitch: PitchRange,
) -> (Picks, Picks) {
    let cells = |s: &Scan| -> Vec<u32> {
        let ar = areas(s, n, pitch);
        let se = sectors(s, sector_count);
        ar.iter()
            .zip(&se)
            .map(|(&a, &s)| a as u32 * sector_count as u32 + s as u32)
            .collect()
    };
    let total = n * sector_count;
    let ga = group_runs(&cells(a), total, false);
    let gb = group_runs(&cells(b), total, true);
    let mut out1 = Picks::default();
    let mut out2 = Picks::default();
    for cell in 0..total {
        let (j, i) = (cell / sector_count, cell % sector_count);
        if (i + j) % 2 == 0 {
            out1.append(&ga[cell]);
            out2.append(&gb[cell]);
        } else {
            out1.append(&gb[cell]);
            out2.append(&ga[cell]);
        }
    }
    (out1, out2)
}

//! The fused pass of the paper's table: a scan of KITTI files (`.bin`, and `.label` where it has
//! one) under the beam partition without the sweep is mapped into memory (cheaper than copying
//! it with `read`, by about three times here), and each block of points is decoded, its labels mapped once through a table, projected
//! ([`crate::geometry::range_image::block_pixels`], the projection's own block) and counted —
//! class × row, and the heatmap cell — into tables kept from scan to scan. It counts exactly what the
//! general path ([`super::source`] and [`super::accumulate`]) counts. A scan the general path
//! refuses or treats with care (a file of the wrong size, a non-finite value, an unknown label) is
//! left to the general path untouched, which reads it again and reports it as it always did.

use super::source::Source;
use super::StatsSpec;
use crate::dataset::{Dataset, Kind, Points};
use crate::geometry::fastmath::any_flagged;
use crate::geometry::partition::{beam_group, PartitionKind};
use crate::geometry::range_image::{block_pixels, Consts, Rows, BLOCK};
use std::path::Path;

/// The table's mark of a raw label id the label map does not know.
const UNKNOWN: u8 = u8::MAX;

/// Interleaved copies of the per-scan class × row table: neighbouring points mostly share their
/// class and row, and with the copies taking turns an increment need not wait for the one before.
const COPIES: usize = 4;

/// What a scan added.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Added {
    pub points: u64,
    pub labeled: bool,
}

/// The state of the fused pass on one thread.
pub struct Fused<'a> {
    ds: &'a Dataset,
    consts: Consts,
    classes: usize,
    /// the class (0 = ignore) of every raw semantic id 0…65535, [`UNKNOWN`] where none
    lut: Box<[u8; 1 << 16]>,
    /// the heatmap cell and class × row of every point kept, the scan's class × row counts
    cells: Vec<u32>,
    point_rows: Vec<u32>,
    rows: Vec<u32>,
    /// the run's class × row counts [classes × H], folded into beam groups by [`Fused::finish`]
    hist: Vec<u64>,
}

impl<'a> Fused<'a> {
    /// The fused pass for `spec` over `source` with `classes` classes (ignore included), where it
    /// applies: a dataset (not a cache), the beam partition, no sweep, and tables that fit.
    pub fn new(source: &Source<'a>, spec: &StatsSpec, classes: usize) -> Option<Fused<'a>> {
        let Source::Dataset { ds, .. } = source else {
            return None;
        };
        let (h, w) = (spec.range.height, spec.range.width);
        let cells = classes.checked_mul(h)?.checked_mul(w)?;
        let fits = cells <= u32::MAX as usize && classes < UNKNOWN as usize;
        if spec.partition.kind != PartitionKind::Beam || spec.sweep || !fits || h == 0 || w == 0 {
            return None;
        }
        let lut = (0..=u16::MAX as u32)
            .map(|raw| match ds.label_map.class_of(raw) {
                Some(c) if (c as usize) < classes => c,
                _ => UNKNOWN,
            })
            .collect::<Box<[u8]>>()
            .try_into()
            .ok()?;
        // a KITTI scan has no ring column: its rows come from the inclination
        let mut range = spec.range;
        range.rows = Rows::Inclination;
        Some(Fused {
            ds,
            consts: Consts::new(&range),
            classes,
            lut,
            cells: Vec::new(),
            point_rows: Vec::new(),
            rows: vec![0; COPIES * classes * h],
            hist: vec![0; classes * h],
        })
    }

    /// Counts scan `i` into `heat` ([classes, H, W]) and this pass's class × row table; None
    /// (nothing counted) when the scan is not of KITTI files or anything in it is not plain: then
    /// the general path must take it.
    pub fn add(&mut self, heat: &mut [u32], i: usize) -> Option<Added> {
        if heat.len() != self.classes * self.consts.height * self.consts.width {
            return None;
        }
        let r = &self.ds.scans[i];
        let Points::KittiBin(bin_path) = &r.points else {
            return None;
        };
        let label_path = match (&r.labels, self.ds.kind) {
            (None, _) => None,
            (Some(_), Kind::NuScenes) => return None,
            (Some(p), _) => Some(p.as_path()),
        };
        let bin = map(bin_path, crate::formats::MAX_POINT_FILE_BYTES)?;
        if bin.len() % 16 != 0 {
            return None;
        }
        let n = bin.len() / 16;
        let label = match label_path {
            Some(lp) => Some(map(lp, 4 * n as u64)?).filter(|l| l.len() == 4 * n),
            None => None,
        };
        if label_path.is_some() && label.is_none() {
            return None;
        }
        if self.cells.len() < n {
            self.cells.resize(n, 0);
            self.point_rows.resize(n, 0);
        }
        let kept = crate::geometry::fastmath::vectorised(
            #[inline(always)]
            || self.count_scan(&bin, label.as_deref()),
        )?;
        // the heatmap cells, and class × row in copies that take turns (added up below)
        let len = self.hist.len();
        let tables = &mut self.rows;
        let points = self.cells[..kept].iter().zip(&self.point_rows[..kept]);
        for (k, (&cell, &row)) in points.enumerate() {
            if let Some(v) = heat.get_mut(cell as usize) {
                *v = v.saturating_add(1);
            }
            if let Some(v) = tables.get_mut((k % COPIES) * len + row as usize) {
                *v += 1;
            }
        }
        for (k, total) in self.hist.iter_mut().enumerate() {
            for copy in 0..COPIES {
                *total += u64::from(std::mem::take(&mut tables[copy * len + k]));
            }
        }
        Some(Added {
            points: kept as u64,
            labeled: label_path.is_some(),
        })
    }

    /// The heatmap cells and class × rows of the scan's `n` points (those at the origin left out,
    /// as loading drops them) into `cells` and `point_rows`; the number kept, or None where a
    /// value is non-finite or a label unknown.
    #[inline(always)]
    fn count_scan(&mut self, bin: &[u8], label: Option<&[u8]>) -> Option<usize> {
        let n = bin.len() / 16;
        let (h, w) = (self.consts.height, self.consts.width);
        let (mut x, mut y, mut z) = ([0f32; BLOCK], [0f32; BLOCK], [0f32; BLOCK]);
        let mut cls = [0u8; BLOCK];
        let mut d = [0f32; BLOCK];
        let (mut prow, mut pcol) = ([0i32; BLOCK], [0i32; BLOCK]);
        let mut kept = 0usize;
        let mut bad = false;
        for base in (0..n).step_by(BLOCK) {
            let m = BLOCK.min(n - base);
            let finite = crate::formats::kitti::decode_xyz(
                &bin[16 * base..16 * (base + m)],
                &mut x[..m],
                &mut y[..m],
                &mut z[..m],
            );
            if let Some(label) = label {
                let (labels, _) = label[4 * base..4 * (base + m)].as_chunks::<4>();
                for (c, l) in cls.iter_mut().zip(labels) {
                    *c = self.lut[u16::from_le_bytes([l[0], l[1]]) as usize];
                }
                bad |= cls[..m]
                    .iter()
                    .fold(0, |any, &c| any | u8::from(c == UNKNOWN))
                    != 0;
            }
            bad |= !finite;
            if bad {
                break;
            }
            block_pixels::<false>(
                &self.consts,
                false,
                (&x[..m], &y[..m], &z[..m]),
                &mut d,
                &mut prow,
                &mut pcol,
            );
            // each point's heatmap cell and class × row, in whole blocks (the loop vectorises)
            let (mut cell, mut row, mut origin) = ([0u32; BLOCK], [0u32; BLOCK], [0u8; BLOCK]);
            for j in 0..BLOCK {
                let r = cls[j] as u32 * h as u32 + prow[j] as u32;
                row[j] = r;
                cell[j] = r * w as u32 + pcol[j] as u32;
                // a point at the origin has no direction: loading drops it
                origin[j] = u8::from(x[j] == 0.0 && y[j] == 0.0 && z[j] == 0.0);
            }
            let (cells, rows) = (&mut self.cells[kept..], &mut self.point_rows[kept..]);
            if !any_flagged(&origin[..m], 1) {
                cells[..m].copy_from_slice(&cell[..m]);
                rows[..m].copy_from_slice(&row[..m]);
                kept += m;
            } else {
                let mut k = 0;
                for j in (0..m).filter(|&j| origin[j] == 0) {
                    (cells[k], rows[k]) = (cell[j], row[j]);
                    k += 1;
                }
                kept += k;
            }
        }
        (!bad).then_some(kept)
    }

    /// Adds this pass's class × row counts, as the `m` beam groups of the rows, into `counts`.
    pub fn finish(self, counts: &mut super::counts::Counts, m: usize) {
        let h = self.consts.height;
        for (k, &v) in self.hist.iter().enumerate() {
            if v > 0 {
                counts.add(k / h, beam_group((k % h) as i32, h, m) as usize, v);
            }
        }
    }
}

/// The whole regular file `path` mapped, its pages read in at once (at most `max` bytes by its
/// metadata); None where anything fails.
fn map(path: &Path, max: u64) -> Option<crate::formats::Mapped> {
    let (file, len) = crate::formats::open_regular(path).ok()?;
    if len > max {
        return None;
    }
    crate::formats::map_whole_file(path, &file, len).ok()
}

#[cfg(test)]
mod tests {
    use super::super::{accumulate, class_meta, StatsSpec, Summary};
    use super::*;
    use crate::formats::kitti;
    use crate::geometry::partition::Partition;

    fn spec(sweep: bool) -> StatsSpec {
        StatsSpec {
            partition: Partition {
                kind: PartitionKind::Beam,
                areas: 8,
                azimuth_areas: 2,
                pitch_down: -25.0,
                pitch_up: 3.0,
                radius_max: 50.0,
                seed: 1,
            },
            range: crate::presets::range(Kind::SemanticKitti),
            sweep,
        }
    }

    fn run(ds: &Dataset, load: crate::dataset::LoadOptions, sweep: bool) -> (Summary, Vec<String>) {
        let source = Source::Dataset { ds, load };
        let idx: Vec<usize> = (0..ds.scans.len()).collect();
        let (s, failed) = accumulate::run(
            &source,
            &idx,
            &spec(sweep),
            "semantickitti",
            class_meta(&ds.label_map),
            &|| {},
        );
        (s, failed.into_iter().map(|f| f.1).collect())
    }

    /// The fused pass against the general one (which the sweep takes) on synthetic scans made
    /// awkward: points at the origin, a scan without labels, a non-finite value, an unknown label,
    /// a label file of the wrong length.
    #[test]
    fn fused_pass_counts_what_the_general_pass_counts() {
        let t = tempfile::tempdir().unwrap();
        let opts = crate::synth::SynthOptions {
            kind: Kind::SemanticKitti,
            sequences: 1,
            scans_per_sequence: 6,
            seed: 5,
            columns: Some(512),
        };
        crate::synth::write::generate(t.path(), &opts, &|| {}).unwrap();
        let dir = t.path().join("sequences/00");
        let files = |f: usize| {
            (
                dir.join(format!("velodyne/{f:06}.bin")),
                dir.join(format!("labels/{f:06}.label")),
            )
        };
        let edit = |f: usize, change: &dyn Fn(&mut crate::scan::Scan)| {
            let mut scan = kitti::read_bin(&files(f).0).unwrap();
            scan.labels = Some(kitti::read_label(&files(f).1, scan.len()).unwrap());
            change(&mut scan);
            kitti::write_bin(&files(f).0, &scan).unwrap();
            kitti::write_label(&files(f).1, scan.labels.as_deref().unwrap()).unwrap();
        };
        // scan 0: points at the origin, among them the first and the last of a block
        edit(0, &|s| {
            for i in [0, 7, 255, 256, 1000, s.len() - 1] {
                (s.x[i], s.y[i], s.z[i]) = (0.0, 0.0, 0.0);
            }
        });
        // scan 1: no labels
        std::fs::remove_file(files(1).1).unwrap();
        // scan 2: a NaN intensity (refused, or dropped with drop_invalid)
        edit(2, &|s| s.intensity[300] = f32::NAN);
        // scan 3: an unknown label id (refused)
        edit(3, &|s| s.labels.as_mut().unwrap()[77] = 4242);
        // scan 4: one label too few (refused)
        let mut short = std::fs::read(files(4).1).unwrap();
        short.truncate(short.len() - 4);
        std::fs::write(files(4).1, short).unwrap();
        let ds = Dataset::open(t.path(), &Default::default()).unwrap();
        for drop_invalid in [false, true] {
            let load = crate::dataset::LoadOptions {
                drop_invalid,
                ..Default::default()
            };
            let (fused, fused_failed) = run(&ds, load, false);
            let (general, general_failed) = run(&ds, load, true);
            assert_eq!(fused.counts, general.counts, "drop_invalid {drop_invalid}");
            assert!(fused.heat == general.heat, "drop_invalid {drop_invalid}");
            assert_eq!(
                (fused.scans, fused.labeled_scans, fused.points),
                (general.scans, general.labeled_scans, general.points)
            );
            assert_eq!(fused.failed, general.failed);
            assert_eq!(fused_failed, general_failed);
            assert_eq!(fused.failed.len(), if drop_invalid { 2 } else { 3 });
            assert!(fused.counts.data.iter().sum::<u64>() == fused.points && fused.points > 0);
        }
    }

    #[test]
    fn records_decode_alike_wide_and_baseline_and_flag_non_finite_values() {
        let mut rng = crate::rng::Rng::new(9);
        for n in [0usize, 1, 7, 8, 9, 64, 255, 256] {
            for bad in [None, Some(0usize), Some(3), Some(n.saturating_sub(1))] {
                let bad = bad.filter(|&b| b < n);
                let mut v: Vec<f32> = (0..4 * n).map(|_| rng.range(-80.0, 80.0) as f32).collect();
                if let Some(b) = bad {
                    v[4 * b + (b % 4)] = [f32::NAN, f32::INFINITY, f32::NEG_INFINITY][b % 3];
                }
                let bytes: Vec<u8> = v.iter().flat_map(|f| f.to_le_bytes()).collect();
                let decode = || {
                    let (mut x, mut y, mut z) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
                    let ok = kitti::decode_xyz(&bytes, &mut x, &mut y, &mut z);
                    (ok, x, y, z)
                };
                let wide = decode();
                let base = crate::geometry::fastmath::with_baseline(decode);
                let bits = |c: &[f32]| c.iter().map(|f| f.to_bits()).collect::<Vec<_>>();
                let col = |k: usize| (0..n).map(|i| v[4 * i + k]).collect::<Vec<f32>>();
                for got in [&wide, &base] {
                    assert_eq!(got.0, bad.is_none(), "n {n} bad {bad:?}");
                    assert_eq!(bits(&got.1), bits(&col(0)));
                    assert_eq!(bits(&got.2), bits(&col(1)));
                    assert_eq!(bits(&got.3), bits(&col(2)));
                }
            }
        }
    }
}

//! The fused pass: a scan of KITTI files (`.bin`, and `.label` where it has one) under any
//! partition without the sweep is mapped into memory (cheaper than copying it with `read`, by
//! about three times here), and each block of points is decoded, its labels mapped once through a
//! table, projected ([`crate::geometry::range_image::block_pixels`], the projection's own block),
//! given its areas by the partition's own rules (the beam group of its row; LaserMix's bands,
//! [`crate::geometry::areas::Bands`]; the sectors, [`crate::geometry::areas::Sectors`]; the rings,
//! [`crate::geometry::partition::ring_of`]; the seeded draws of `random`) and counted — class ×
//! row or class × area, and the heatmap cell — into tables kept from scan to scan. It counts
//! exactly what the general path ([`super::source`] and [`super::accumulate`]) counts. A scan the general path
//! refuses or treats with care (a file of the wrong size, a non-finite value, an unknown label) is
//! left to the general path untouched, which reads it again and reports it as it always did.

use super::source::Source;
use super::StatsSpec;
use crate::core::kind::Kind;
use crate::geometry::angles::rho;
use crate::geometry::areas::{Bands, Sectors};
use crate::geometry::fastmath::any_flagged;
use crate::geometry::partition::{beam_group, ring_of, Partition, PartitionKind};
use crate::geometry::range_image::{block_pixels, Consts, Rows, BLOCK};
use crate::input::dataset::{Dataset, Points};
use std::path::Path;

/// The table's mark of a raw label id the label map does not know.
const UNKNOWN: u8 = u8::MAX;

/// Interleaved copies of the per-scan class × row table: neighbouring points mostly share their
/// class and row, and with the copies taking turns an increment need not wait for the one before.
const COPIES: usize = 4;

/// What a scan added.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Added {
    /// the points counted (those at the origin left out, as loading drops them)
    pub points: u64,
    /// whether the scan has a label file
    pub labeled: bool,
}

/// The rule of the partition, prepared.
enum Rule {
    /// the point's range-image row (the rows are folded into beam groups at the end)
    Beam,
    Inclination(Bands),
    Azimuth(Sectors),
    /// sectors × bands
    Grid(Sectors, Bands),
    Radius,
    Random,
}

/// The state of the fused pass on one thread.
pub struct Fused<'a> {
    ds: &'a Dataset,
    consts: Consts,
    classes: usize,
    partition: Partition,
    rule: Rule,
    /// the areas of a point's table: the H rows for beam, the partition's areas otherwise
    keys: usize,
    /// the class (0 = ignore) of every raw semantic id 0…65535, [`UNKNOWN`] where none
    lut: Box<[u8; 1 << 16]>,
    /// the heatmap cell and class × key of every point kept, the scan's class × key counts
    cells: Vec<u32>,
    point_keys: Vec<u32>,
    rows: Vec<u32>,
    /// the run's class × key counts [classes × keys] (beam: folded into groups by [`Fused::finish`])
    hist: Vec<u64>,
}

impl<'a> Fused<'a> {
    /// The fused pass for `spec` over `source` with `classes` classes (ignore included), where it
    /// applies: a dataset (not a cache), no sweep, and tables that fit.
    pub fn new(source: &Source<'a>, spec: &StatsSpec, classes: usize) -> Option<Fused<'a>> {
        let Source::Dataset { ds, .. } = source else {
            return None;
        };
        let p = spec.partition;
        let (h, w) = (spec.range.height, spec.range.width);
        let (rule, keys) = match p.kind {
            PartitionKind::Beam => (Rule::Beam, h),
            PartitionKind::Inclination => {
                (Rule::Inclination(Bands::new(p.areas, p.pitch)), p.count())
            }
            PartitionKind::Azimuth => (Rule::Azimuth(Sectors::new(p.areas)), p.count()),
            PartitionKind::Grid => (
                Rule::Grid(Sectors::new(p.azimuth_areas), Bands::new(p.areas, p.pitch)),
                p.count(),
            ),
            PartitionKind::Radius => (Rule::Radius, p.count()),
            PartitionKind::Random => (Rule::Random, p.count()),
        };
        let cells = classes.checked_mul(h)?.checked_mul(w)?;
        let tables = classes.checked_mul(keys)?;
        let fits = cells <= u32::MAX as usize
            && tables <= u32::MAX as usize
            && keys <= u16::MAX as usize
            && classes < UNKNOWN as usize;
        if spec.sweep || !fits || h == 0 || w == 0 || keys == 0 {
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
        // a KITTI scan without a ring file (`add` leaves those to the general path): its rows
        // come from the inclination
        let mut range = spec.range;
        range.rows = Rows::Inclination;
        Some(Fused {
            ds,
            consts: Consts::new(&range),
            classes,
            partition: p,
            rule,
            keys,
            lut,
            cells: Vec::new(),
            point_keys: Vec::new(),
            rows: vec![0; COPIES * tables],
            hist: vec![0; tables],
        })
    }

    /// Counts scan `i` into `heat` ([classes, H, W]) and this pass's class × key table; None
    /// (nothing counted) when the scan is not of KITTI files or anything in it is not plain: then
    /// the general path must take it.
    pub fn add(&mut self, heat: &mut [u32], i: usize) -> Option<Added> {
        if heat.len() != self.classes * self.consts.height * self.consts.width {
            return None;
        }
        let r = &self.ds.scans[i];
        // a scan with a ring file (a mix output's) takes its rows from the ring: the general path
        let (Points::KittiBin(bin_path), None) = (&r.points, &r.ring) else {
            return None;
        };
        let label_path = match (&r.labels, self.ds.kind) {
            (None, _) => None,
            (Some(_), Kind::NuScenes) => return None,
            (Some(p), _) => Some(p.as_path()),
        };
        let bin = map(bin_path, crate::input::formats::MAX_POINT_FILE_BYTES)?;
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
            self.point_keys.resize(n, 0);
        }
        let kept = crate::geometry::fastmath::vectorised(
            #[inline(always)]
            || self.count_scan(&bin, label.as_deref(), i as u64),
        )?;
        // a file that shrank while counted: the general path reads it again and names it
        if bin.intact(bin_path).is_err()
            || label_path
                .zip(label.as_ref())
                .is_some_and(|(p, l)| l.intact(p).is_err())
        {
            return None;
        }
        // the heatmap cells, and class × key in copies that take turns (added up below)
        let len = self.hist.len();
        let tables = &mut self.rows;
        let points = self.cells[..kept].iter().zip(&self.point_keys[..kept]);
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

    /// The heatmap cells and class × keys of the scan's `n` points (those at the origin left out,
    /// as loading drops them) into `cells` and `point_keys`; the number kept, or None where a
    /// value is non-finite or a label unknown. `item` is the scan's index (`random`'s stream).
    #[inline(always)]
    fn count_scan(&mut self, bin: &[u8], label: Option<&[u8]>, item: u64) -> Option<usize> {
        let n = bin.len() / 16;
        let (h, w) = (self.consts.height, self.consts.width);
        let (keys, m_areas) = (self.keys as u32, self.partition.areas as u32);
        let mut draw = matches!(self.rule, Rule::Random).then(|| self.partition.random_draws(item));
        let (mut area, mut bands, mut sectors) = ([0u32; BLOCK], [0u8; BLOCK], [0u16; BLOCK]);
        let mut origin = [0u8; BLOCK];
        let (mut x, mut y, mut z) = ([0f32; BLOCK], [0f32; BLOCK], [0f32; BLOCK]);
        let mut cls = [0u8; BLOCK];
        let mut d = [0f32; BLOCK];
        let (mut prow, mut pcol) = ([0i32; BLOCK], [0i32; BLOCK]);
        let mut kept = 0usize;
        let mut bad = false;
        for base in (0..n).step_by(BLOCK) {
            let m = BLOCK.min(n - base);
            let finite = crate::input::formats::kitti::decode_xyz(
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
            // a point at the origin has no direction: loading drops it
            for j in 0..BLOCK {
                origin[j] = u8::from(x[j] == 0.0 && y[j] == 0.0 && z[j] == 0.0);
            }
            // each point's area (beam: its row), by the partition's own rule
            let xyz = (&x[..m], &y[..m], &z[..m]);
            match &self.rule {
                Rule::Beam => {
                    for j in 0..BLOCK {
                        area[j] = prow[j] as u32;
                    }
                }
                Rule::Inclination(b) => {
                    b.block(xyz, &mut bands[..m]);
                    for j in 0..BLOCK {
                        area[j] = bands[j] as u32;
                    }
                }
                Rule::Azimuth(s) => {
                    s.block((xyz.0, xyz.1), &mut sectors[..m]);
                    for j in 0..BLOCK {
                        area[j] = sectors[j] as u32;
                    }
                }
                Rule::Grid(s, b) => {
                    s.block((xyz.0, xyz.1), &mut sectors[..m]);
                    b.block(xyz, &mut bands[..m]);
                    for j in 0..BLOCK {
                        area[j] = sectors[j] as u32 * m_areas + bands[j] as u32;
                    }
                }
                Rule::Radius => {
                    let (r, m_areas) = (self.partition.radius_max, self.partition.areas);
                    for j in 0..m {
                        area[j] = ring_of(rho(x[j], y[j]), r, m_areas) as u32;
                    }
                }
                Rule::Random => {
                    // one draw per point kept, in order, as the general path draws
                    if let Some(draw) = draw.as_mut() {
                        for j in (0..m).filter(|&j| origin[j] == 0) {
                            area[j] = draw() as u32;
                        }
                    }
                }
            }
            // each point's heatmap cell and class × key, in whole blocks (the loop vectorises)
            let (mut cell, mut row) = ([0u32; BLOCK], [0u32; BLOCK]);
            for j in 0..BLOCK {
                let c = cls[j] as u32;
                row[j] = c * keys + area[j];
                cell[j] = (c * h as u32 + prow[j] as u32) * w as u32 + pcol[j] as u32;
            }
            let (cells, rows) = (&mut self.cells[kept..], &mut self.point_keys[kept..]);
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

    /// Adds this pass's class × key counts into `counts` (beam: the rows as their beam groups).
    pub fn finish(self, counts: &mut super::counts::Counts) {
        let (h, keys, m) = (self.consts.height, self.keys, self.partition.areas);
        for (k, &v) in self.hist.iter().enumerate() {
            if v > 0 {
                let key = k % keys;
                let area = match self.rule {
                    Rule::Beam => beam_group(key as i32, h, m) as usize,
                    _ => key,
                };
                counts.add(k / keys, area, v);
            }
        }
    }
}

/// The whole regular file `path` mapped, its pages read in at once (at most `max` bytes by its
/// metadata); None where anything fails.
fn map(path: &Path, max: u64) -> Option<crate::input::formats::Mapped> {
    let (file, len) = crate::input::formats::open_regular(path).ok()?;
    if len > max {
        return None;
    }
    crate::input::formats::map_whole_file(path, &file, len).ok()
}

#[cfg(test)]
mod tests {
    use super::super::{accumulate, class_meta, StatsSpec, Summary};
    use super::*;
    use crate::geometry::partition::Partition;
    use crate::input::formats::kitti;

    fn spec(kind: PartitionKind, areas: usize, sweep: bool) -> StatsSpec {
        StatsSpec {
            partition: Partition {
                kind,
                areas,
                azimuth_areas: 3,
                pitch: crate::geometry::areas::PitchRange::SEMANTICKITTI,
                radius_max: 50.0,
                seed: 1,
            },
            range: crate::input::presets::range(Kind::SemanticKitti),
            sweep,
        }
    }

    fn run(
        ds: &Dataset,
        load: crate::input::dataset::LoadOptions,
        spec: &StatsSpec,
    ) -> (Summary, Vec<String>) {
        let source = Source::Dataset { ds, load };
        let idx: Vec<usize> = (0..ds.scans.len()).collect();
        let meta = class_meta(&ds.label_map);
        let (s, failed) = accumulate::run(&source, &idx, spec, "semantickitti", meta, &|| {});
        (s, failed.into_iter().map(|f| f.1.message).collect())
    }

    /// Points on and within a few ulps of every bound of the partitions the test runs: LaserMix's
    /// inclination bounds for 5 and 8 areas (and the clamp's), the sector boundaries of 3, 5 and
    /// 8 sectors (±π among them), the rings' radii of 5 and 8 rings of 50 m, and beyond.
    fn boundary_points() -> Vec<[f32; 3]> {
        use std::f64::consts::PI;
        let ulps = |v: f32| {
            let mut out = vec![v];
            let (mut up, mut down) = (v, v);
            for _ in 0..4 {
                (up, down) = (up.next_up(), down.next_down());
                out.extend([up, down]);
            }
            out
        };
        let mut p = Vec::new();
        for n in [5usize, 8] {
            let bounds = crate::geometry::areas::bounds_rad(
                n,
                crate::geometry::areas::PitchRange::SEMANTICKITTI,
            );
            let mut rad: Vec<f64> = bounds.iter().map(|&b| b as f64).collect();
            rad.extend([-25f64.to_radians() + 1e-5, 3f64.to_radians() - 1e-5]);
            for r in rad {
                for (k, rho) in [3.0f64, 17.5, 42.0].into_iter().enumerate() {
                    let a = 0.3 + k as f64;
                    let (x, y) = ((rho * a.cos()) as f32, (rho * a.sin()) as f32);
                    let z = (crate::geometry::angles::rho(x, y) as f64 * r.tan()) as f32;
                    p.extend(ulps(z).into_iter().map(|z| [x, y, z]));
                }
            }
        }
        for m in [3usize, 5, 8] {
            for k in 0..=m {
                let a = -PI + k as f64 * std::f64::consts::TAU / m as f64;
                for rho in [4.0f64, 30.0] {
                    let (x, y) = ((rho * a.cos()) as f32, (rho * a.sin()) as f32);
                    p.extend(ulps(y).into_iter().map(|y| [x, y, -1.5]));
                }
            }
        }
        p.extend([
            [-7.0, 0.0, -1.0],
            [-7.0, -0.0, -1.0],
            [0.0, 5.0, -1.0],
            [0.0, -5.0, 1.0],
        ]);
        for m in [5usize, 8] {
            for k in 0..=m + 1 {
                let r = (k as f64 * 50.0 / m as f64) as f32;
                p.extend(
                    ulps(r)
                        .into_iter()
                        .filter(|&r| r > 0.0)
                        .map(|r| [r, 0.0, -1.0]),
                );
                p.extend(
                    ulps(r)
                        .into_iter()
                        .filter(|&r| r > 0.0)
                        .map(|r| [0.6 * r, 0.8 * r, 0.5]),
                );
            }
        }
        p
    }

    /// The fused pass against the general one (which the sweep takes) under every partition kind
    /// (1, 5 and 8 areas; the grid's 3 sectors) on synthetic scans made awkward: points at the
    /// origin, points on every bound of the partitions, a scan without labels, a non-finite
    /// value, an unknown label, a label file of the wrong length.
    #[test]
    fn fused_pass_counts_what_the_general_pass_counts() {
        let t = tempfile::tempdir().unwrap();
        let opts = crate::synth::SynthOptions {
            kind: Kind::SemanticKitti,
            sequences: 1,
            scans_per_sequence: 7,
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
        let edit = |f: usize, change: &dyn Fn(&mut crate::core::scan::Scan)| {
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
        // scan 6: points on the bounds, in the first blocks, and two at the origin among them
        let bounds = boundary_points();
        edit(6, &|s| {
            assert!(s.len() > bounds.len() + 600);
            for (i, b) in bounds.iter().enumerate() {
                (s.x[i + 3], s.y[i + 3], s.z[i + 3]) = (b[0], b[1], b[2]);
            }
            for i in [1, bounds.len() / 2] {
                (s.x[i], s.y[i], s.z[i]) = (0.0, 0.0, 0.0);
            }
        });
        let ds = Dataset::open(t.path(), &Default::default()).unwrap();
        let mut wrong = Vec::new();
        for kind in PartitionKind::ALL {
            for areas in [1, 5, 8] {
                for drop_invalid in [false, true] {
                    let load = crate::input::dataset::LoadOptions {
                        drop_invalid,
                        ..Default::default()
                    };
                    let what = format!("{} M = {areas}, drop_invalid {drop_invalid}", kind.name());
                    let classes = class_meta(&ds.label_map).len();
                    let source = Source::Dataset { ds: &ds, load };
                    let fusable = Fused::new(&source, &spec(kind, areas, false), classes);
                    assert!(fusable.is_some(), "{what}: the fused pass does not take it");
                    let (fused, fused_failed) = run(&ds, load, &spec(kind, areas, false));
                    let (general, general_failed) = run(&ds, load, &spec(kind, areas, true));
                    if fused.counts != general.counts {
                        let off: u64 = (fused.counts.data.iter().zip(&general.counts.data))
                            .map(|(a, b)| a.abs_diff(*b))
                            .sum();
                        wrong.push(format!("{what}: counts differ ({off} off)"));
                    }
                    assert!(fused.heat == general.heat, "{what}");
                    assert_eq!(
                        (fused.scans, fused.labeled_scans, fused.points),
                        (general.scans, general.labeled_scans, general.points)
                    );
                    assert_eq!(fused.failed, general.failed);
                    assert_eq!(fused_failed, general_failed);
                    assert_eq!(fused.failed.len(), if drop_invalid { 2 } else { 3 });
                    assert!(fused.counts.data.iter().sum::<u64>() == fused.points);
                    assert!(fused.points > 0);
                    let used = fused.counts.data.chunks(fused.counts.areas).fold(
                        vec![0u64; fused.counts.areas],
                        |mut t, row| {
                            t.iter_mut().zip(row).for_each(|(t, v)| *t += v);
                            t
                        },
                    );
                    assert!(used.iter().all(|&v| v > 0), "{what}: an empty area");
                }
            }
        }
        assert!(wrong.is_empty(), "{wrong:#?}");
    }

    #[test]
    fn records_decode_alike_wide_and_baseline_and_flag_non_finite_values() {
        let mut rng = crate::core::rng::Rng::new(9);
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

//! The streaming pass: every scan is read once, its points are given their areas under the chosen
//! partition (and every sweep partition) and their pixels, and integer tables are summed. Threads
//! sum their own tables and add them up at the end; integers make the result independent of the
//! thread count and of the order. Memory is a few tables per thread, whatever the scan count.

use super::counts::{merge_heat, Counts};
use super::source::Source;
use super::{ClassMeta, PartitionRecord, StatsSpec, Summary, SweepCounts};
use crate::core::error::Reported;
use crate::geometry::partition::{Partition, PartitionInput};
use rayon::prelude::*;

/// The tables of some scans.
struct Acc {
    scans: u64,
    labeled_scans: u64,
    points: u64,
    failed: Vec<Failure>,
    counts: Counts,
    sweep: Vec<SweepCounts>,
    heat: Vec<u32>,
}

impl Acc {
    fn new(classes: usize, main: &Partition, sweep: &[Partition], hw: usize) -> Self {
        Acc {
            scans: 0,
            labeled_scans: 0,
            points: 0,
            failed: Vec::new(),
            counts: Counts::new(classes, main.count()),
            sweep: super::sweep::empty(sweep, classes),
            heat: vec![0; classes * hw],
        }
    }
    fn merge(mut self, other: Acc) -> Acc {
        self.scans += other.scans;
        self.labeled_scans += other.labeled_scans;
        self.points += other.points;
        self.failed.extend(other.failed);
        self.counts.merge(&other.counts);
        for (a, b) in self.sweep.iter_mut().zip(&other.sweep) {
            a.counts.merge(&b.counts);
        }
        merge_heat(&mut self.heat, &other.heat);
        self
    }
}

/// A scan that failed: its index and the error.
pub type Failure = (usize, Reported);

/// Measures the scans `indices` of `source` under `spec`: the summary, and the scans that could
/// not be read (in index order). `progress` is called once per scan.
pub fn run(
    source: &Source,
    indices: &[usize],
    spec: &StatsSpec,
    dataset: &str,
    classes: Vec<ClassMeta>,
    progress: &(dyn Fn() + Sync),
) -> (Summary, Vec<Failure>) {
    let c = classes.len();
    let (h, w) = (spec.range.height, spec.range.width);
    let sweep_parts = if spec.sweep {
        super::sweep::partitions(&spec.partition, source.has_points())
    } else {
        Vec::new()
    };
    let new = || Acc::new(c, &spec.partition, &sweep_parts, h * w);
    // one set of tables per thread (each is ~10 MB with the heatmaps): the scans in as many
    // contiguous runs as there are threads, each summed into its own tables, then added up
    let runs = indices
        .len()
        .div_ceil(rayon::current_num_threads().max(1))
        .max(1);
    let acc = indices
        .par_chunks(runs)
        .map(|run| {
            let mut acc = new();
            // the paper's table of KITTI files: the fused pass, else (or for a scan it leaves)
            // the general one
            let mut fused = super::fused::Fused::new(source, spec, c);
            for &i in run {
                match fused.as_mut().and_then(|f| f.add(&mut acc.heat, i)) {
                    Some(added) => {
                        acc.scans += 1;
                        acc.labeled_scans += u64::from(added.labeled);
                        acc.points += added.points;
                    }
                    None => {
                        if let Err(e) = add_scan(&mut acc, source, i, spec, &sweep_parts) {
                            acc.failed.push((i, Reported::from(&e)));
                        }
                    }
                }
                progress();
            }
            if let Some(f) = fused {
                f.finish(&mut acc.counts);
            }
            acc
        })
        .reduce_with(Acc::merge)
        .unwrap_or_else(new);
    let mut failed = acc.failed;
    failed.sort();
    let mut ids: Vec<String> = failed
        .iter()
        .map(|(i, _)| source.id(*i).to_string())
        .collect();
    ids.sort();
    let summary = Summary {
        dataset: dataset.to_string(),
        classes,
        partition: PartitionRecord::new(&spec.partition, &spec.range, spec.sweep),
        scans: acc.scans,
        labeled_scans: acc.labeled_scans,
        points: acc.points,
        failed: ids,
        lost: Vec::new(),
        counts: acc.counts,
        sweep: acc.sweep,
        heat: acc.heat,
        height: h,
        width: w,
        shard: None,
    };
    (summary, failed)
}

fn add_scan(
    acc: &mut Acc,
    source: &Source,
    i: usize,
    spec: &StatsSpec,
    sweep: &[Partition],
) -> crate::Result<()> {
    let c = acc.counts.classes;
    let data = source.read(i, &spec.range, c)?;
    let (h, w) = (spec.range.height, spec.range.width);
    let cls = data.classes.as_deref();
    let input = PartitionInput::new(data.scan.as_ref(), &data.pixels, h, i as u64);
    acc.counts.add_points(&spec.partition.assign(&input), cls);
    for (p, s) in sweep.iter().zip(acc.sweep.iter_mut()) {
        s.counts.add_points(&p.assign(&input), cls);
    }
    let hw = h * w;
    match cls {
        Some(cls) => {
            for (px, &k) in data.pixels.iter().zip(cls) {
                let at = k as usize * hw + px[0] as usize * w + px[1] as usize;
                acc.heat[at] = acc.heat[at].saturating_add(1);
            }
        }
        None => {
            for px in &data.pixels {
                let at = px[0] as usize * w + px[1] as usize;
                acc.heat[at] = acc.heat[at].saturating_add(1);
            }
        }
    }
    acc.scans += 1;
    acc.labeled_scans += u64::from(cls.is_some());
    acc.points += data.pixels.len() as u64;
    Ok(())
}

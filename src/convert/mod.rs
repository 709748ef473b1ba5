//! `convert`: each scan projected ([`crate::geometry::range_image`]) and voxelised
//! ([`crate::geometry::voxel`]) once, and written to the cache ([`crate::output::cache`]) as `.npy` arrays
//! that numpy memory-maps. Reruns skip the scans whose folder is complete for the current
//! parameters and redo the rest; shards write their own manifests, which
//! [`crate::output::cache::writer::merge`] joins into one.

pub mod preview;
use crate::core::error::Result;
use crate::core::kind::{Kind, Source};
use crate::geometry::range_image::{project, RangeSpec, Rows};
use crate::geometry::voxel::{voxelize, VoxelSpec};
use crate::input::dataset::{Dataset, LoadOptions, ScanRef};
use crate::input::labels::ClassIndexing;
use crate::output::cache::files;
use crate::output::cache::manifest::{
    fingerprint, Failure, LabelRecord, Manifest, Params, RangeSpecJson, ScanEntry, VoxelSpecJson,
};
use crate::output::cache::sources::Stamper;
use crate::output::cache::writer::{complete_folder, completed, discard, ScanWriter};
use rayon::prelude::*;
use serde::Serialize;
use std::path::Path;

/// What to compute for each scan.
#[derive(Clone, Debug)]
pub struct ConvertSpec {
    /// the range image; None: no range arrays (`--no-range`)
    pub range: Option<RangeSpec>,
    /// the voxel grid; None: no voxel arrays (`--no-voxel`)
    pub voxel: Option<VoxelSpec>,
    /// how classes are numbered in the label arrays
    pub indexing: ClassIndexing,
    /// how each scan is loaded
    pub load: LoadOptions,
    /// the sensor the range image is made for (None: the dataset's preset)
    pub sensor: Option<crate::input::sensor::SensorRecord>,
}

impl ConvertSpec {
    /// The manifest's parameters for a dataset of `kind` whose scans come from `source` (a mix
    /// output's, recorded where it is not the layout's own; the sensor kept only with a range
    /// image).
    pub fn params(&self, kind: Kind, source: Source) -> Params {
        Params {
            dataset: kind.name().into(),
            mixed_from: (source != Source::of(kind)).then_some(source),
            range: self.range.map(|r| RangeSpecJson {
                height: r.height,
                width: r.width,
                fov_up_deg: r.fov_up,
                fov_down_deg: r.fov_down,
                rows: if r.rows == Rows::Ring {
                    "ring".into()
                } else {
                    "inclination".into()
                },
            }),
            voxel: self.voxel.map(|v| VoxelSpecJson {
                grid: v.grid,
                min: v.min,
                max: v.max,
                vote_ignore: v.vote_ignore,
            }),
            class_indexing: match self.indexing {
                ClassIndexing::Ignore0 => "ignore0".into(),
                ClassIndexing::Mmdet3d => "mmdet3d".into(),
            },
            drop_invalid: self.load.drop_invalid,
            sensor: self.sensor.clone().filter(|_| self.range.is_some()),
        }
    }
}

/// Converts one scan into its cache folder (all files atomic, `meta.json` last).
pub fn convert_scan(
    ds: &Dataset,
    r: &ScanRef,
    spec: &ConvertSpec,
    cache: &Path,
    fp: &str,
    stamper: &Stamper,
) -> Result<ScanEntry> {
    // stamped before reading: a source replaced while it is read is redone by the next run
    let stamps = stamper.stamp(&r.source_paths())?;
    let loaded = ds.load(r, spec.load)?;
    let mut folder = ScanWriter::begin(cache, ds.kind, &r.id)?;
    let scan = &loaded.scan;
    let n = scan.len();
    let classes = match (&scan.labels, &r.labels) {
        (Some(l), Some(path)) => Some(ds.label_map.map_labels(l, path, ClassIndexing::Ignore0)?),
        _ => None,
    };
    let out_index = |c: u8| ds.label_map.index(c, spec.indexing);
    let mut entry = ScanEntry {
        id: r.id.clone(),
        sequence: r.sequence.clone(),
        frame: r.frame,
        dir: folder.rel.clone(),
        sources: r.sources(),
        points: n,
        filled_pixels: None,
        occupied_voxels: None,
        labeled: classes.is_some(),
        dropped_points: loaded.dropped,
        origin_points: loaded.origin,
        near_points: 0,
        sample_token: r.sample_token.clone(),
    };
    if let Some(rs) = &spec.range {
        crate::geometry::range_image::check_rings(scan, rs, r.points_path())?;
        let img = project(scan, rs);
        let (h, w) = (rs.height, rs.width);
        folder.array(files::RANGE, &[5, h, w], &img.channels(scan))?;
        folder.array(files::RANGE_INDEX, &[h, w], &img.index)?;
        folder.array(files::POINT_PIXEL, &[n, 2], img.point_pixel.as_flattened())?;
        if let Some(c) = &classes {
            let out: Vec<u8> = c.iter().map(|&c| out_index(c)).collect();
            folder.array(files::RANGE_LABEL, &[h, w], &img.gather(&out, out_index(0)))?;
        }
        entry.filled_pixels = Some(img.filled());
        entry.near_points = crate::geometry::range_image::near_sensor(scan);
    }
    if let Some(vs) = &spec.voxel {
        let vox = voxelize(&scan.x, &scan.y, &scan.z, classes.as_deref(), vs);
        let coord = vox.point_cell.as_flattened();
        folder.array(files::VOXEL_COORD, &[n, 3], coord)?;
        let cells = vox.cells.as_flattened();
        folder.array(files::VOXEL_CELLS, &[vox.cells.len(), 3], cells)?;
        if classes.is_some() {
            let labels: Vec<u8> = vox.labels.iter().map(|&c| out_index(c)).collect();
            folder.array(files::VOXEL_LABEL, &[labels.len()], &labels)?;
        }
        entry.occupied_voxels = Some(vox.cells.len());
    }
    if let Some(c) = &classes {
        let out: Vec<u8> = c.iter().map(|&c| out_index(c)).collect();
        folder.array(files::POINT_LABEL, &[n], &out)?;
    }
    folder.finish(fp, &entry, &stamps)?;
    Ok(entry)
}

/// The outcome of a run.
#[derive(Clone, Debug, Default, Serialize)]
pub struct Report {
    /// scans converted in this run
    pub done: usize,
    /// scans already complete with unchanged sources, left as they were
    pub skipped: usize,
    /// scans that failed
    pub failed: usize,
    /// the manifest entries of the scans converted or skipped, in the order of `indices`
    #[serde(skip)]
    pub entries: Vec<ScanEntry>,
    /// the scans that failed, each with its error, in the order of `indices`
    #[serde(skip)]
    pub failures: Vec<Failure>,
}

/// Converts the scans `indices` of `ds` into `cache`, skipping complete ones whose sources are
/// unchanged by size and modification time; `on_scan` is called after each scan (for progress and
/// per-scan error reporting).
pub fn run(
    ds: &Dataset,
    indices: &[usize],
    spec: &ConvertSpec,
    cache: &Path,
    on_scan: &(dyn Fn(&ScanRef, &Result<ScanEntry>) + Sync),
) -> Report {
    run_with(ds, indices, spec, cache, false, on_scan)
}

/// [`run`]; with `verify`, the sources of complete scans are checked by sha256 too, and every
/// scan converted records the sha256 of its sources.
pub fn run_with(
    ds: &Dataset,
    indices: &[usize],
    spec: &ConvertSpec,
    cache: &Path,
    verify: bool,
    on_scan: &(dyn Fn(&ScanRef, &Result<ScanEntry>) + Sync),
) -> Report {
    let params = spec.params(ds.kind, ds.source);
    let fp = fingerprint(&params);
    let stamper = Stamper::new(verify);
    let results: Vec<(bool, Result<ScanEntry>)> = indices
        .par_iter()
        .map(|&i| {
            let r = &ds.scans[i];
            if let Some(mut e) = completed(cache, ds.kind, r, &params, &fp, &stamper) {
                // the dataset's tables are the authority (a folder of an older lasermix lacks it)
                e.sample_token = r.sample_token.clone();
                let res = Ok(e);
                on_scan(r, &res);
                return (true, res);
            }
            let res = convert_scan(ds, r, spec, cache, &fp, &stamper);
            if res.is_err() {
                // only a folder marked as lasermix's; anything else stays
                discard(cache, ds.kind, &r.id);
            }
            on_scan(r, &res);
            (false, res)
        })
        .collect();
    let mut report = Report::default();
    for (&i, (skipped, res)) in indices.iter().zip(results) {
        match res {
            Ok(e) => {
                if skipped {
                    report.skipped += 1;
                } else {
                    report.done += 1;
                }
                report.entries.push(e);
            }
            Err(e) => {
                report.failed += 1;
                report.failures.push(Failure {
                    id: ds.scans[i].id.clone(),
                    error: e.to_string(),
                });
            }
        }
    }
    report
}

/// The source files of `ds` read in part (its warnings: a damaged recording) or not at all (its
/// failures), as `FILE: what was wrong` splits.
fn lost_sources(ds: &Dataset) -> Vec<Failure> {
    let failed = ds.failed.iter().map(|r| r.message.as_str());
    ds.warnings
        .iter()
        .map(String::as_str)
        .chain(failed)
        .map(|text| {
            let (file, what) = text.split_once(": ").unwrap_or((text, "cannot be read"));
            Failure {
                id: file.to_string(),
                error: what.to_string(),
            }
        })
        .collect()
}

/// The manifest of a run.
pub fn manifest(ds: &Dataset, spec: &ConvertSpec, report: &Report) -> Manifest {
    let params = spec.params(ds.kind, ds.source);
    let mut m = Manifest {
        tool: "lasermix".into(),
        version: env!("CARGO_PKG_VERSION").into(),
        root: crate::input::paths::tidy(&ds.root),
        fingerprint: fingerprint(&params),
        params,
        scans: report.entries.clone(),
        failed: report.failures.clone(),
        lost_sources: lost_sources(ds),
        labels: Some(LabelRecord {
            name: ds.label_map.name.clone(),
            class_names: ds.label_map.class_names.clone(),
            learning_map: ds.label_map.learning_map.clone(),
            ignore_index: crate::input::presets::ignore_index(
                spec.indexing,
                ds.label_map.num_classes(),
            ),
        }),
        shard: None,
    };
    crate::output::cache::manifest::sort(&mut m);
    m
}

/// What [`keep_previous`] did with the previous manifest.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Previous {
    /// none, or one of other parameters or classes: the manifest starts afresh
    Afresh,
    /// its entries for `kept` other scans were kept, and those of `dropped` scans were not: the
    /// scans the dataset no longer lists (deleted or moved since), and in a shard's manifest those
    /// it is no longer dealt (`first`: the first such id)
    Kept {
        /// entries kept
        kept: usize,
        /// entries dropped
        dropped: usize,
        /// the first id dropped
        first: Option<String>,
    },
    /// it was made from another dataset root, `root`, and listed `scans` scans this run did not
    /// convert: they are not kept (the command says so)
    OtherRoot {
        /// the root the previous manifest records
        root: String,
        /// its scans that this run left out
        scans: usize,
    },
}

/// Keeps in `m` what the previous manifest at `previous` listed of the scans this run did not
/// touch (`ran`: the ids of this run), so that a subset run (`--sequences 00` on a cache holding
/// more) loses none: when it was made from the same root (however spelled: `data`, `data/`,
/// `$PWD/data`) with the same parameters and classes, its entries for other scans whose folders
/// are still complete stay, and so do its failures of other scans, if `may_keep` the scan: a
/// scan the dataset still lists (a scan deleted since is not listed again). A shard keeps none:
/// its manifest lists what it was dealt, and a scan the deal now gives another shard would be
/// listed twice. The folders of scans not kept stay on disk, unlisted.
pub fn keep_previous(
    m: &mut Manifest,
    previous: &Path,
    cache: &Path,
    kind: Kind,
    ran: &std::collections::HashSet<&str>,
    may_keep: &dyn Fn(&str) -> bool,
) -> Previous {
    let Ok(old) = crate::output::cache::manifest::read_manifest(previous) else {
        return Previous::Afresh;
    };
    if old.fingerprint != m.fingerprint || old.params != m.params || old.labels != m.labels {
        return Previous::Afresh;
    }
    if !crate::input::paths::same_root(&old.root, &m.root) {
        let scans = old
            .scans
            .iter()
            .filter(|e| !ran.contains(e.id.as_str()))
            .count();
        return if scans == 0 {
            Previous::Afresh
        } else {
            Previous::OtherRoot {
                root: old.root,
                scans,
            }
        };
    }
    let (mut kept, mut dropped, mut first) = (0, 0, None);
    let mut have: std::collections::HashSet<String> =
        m.scans.iter().map(|e| e.id.clone()).collect();
    for e in old.scans {
        if ran.contains(e.id.as_str()) || have.contains(&e.id) {
            continue;
        }
        if !may_keep(&e.id) {
            dropped += 1;
            first.get_or_insert(e.id);
            continue;
        }
        if let Some((_, entry)) = complete_folder(cache, kind, &e.id, &m.params, &m.fingerprint) {
            have.insert(entry.id.clone());
            m.scans.push(entry);
            kept += 1;
        }
    }
    let failed: std::collections::HashSet<String> = m.failed.iter().map(|f| f.id.clone()).collect();
    for f in old.failed {
        let other = !ran.contains(f.id.as_str()) && !have.contains(&f.id);
        if other && !failed.contains(&f.id) && may_keep(&f.id) {
            m.failed.push(f);
        }
    }
    crate::output::cache::manifest::sort(m);
    Previous::Kept {
        kept,
        dropped,
        first,
    }
}

//! `mix`: materialised LaserMix pairs and the baselines, written as a SemanticKITTI-layout dataset
//! (`sequences/00/velodyne/{2k:06}.bin` + `labels/`, output 2 at 2k + 1) with one `mix.jsonl` line
//! per output. Every pair draws its randomness from (seed, pair index), so bytes do not depend on
//! the thread count.

pub mod baselines;
pub mod lasermix;
mod picks;
pub mod polarmix;
pub mod range;
pub mod shards;

pub use picks::Picks;

use crate::core::error::{Error, Result};
use crate::core::kind::{Kind, Source};
use crate::core::rng::{Rng, Stream};
use crate::core::scan::Scan;
use crate::geometry::areas::PitchRange;
use crate::geometry::range_image::{project, RangeSpec, Rows};
use crate::input::dataset::{Dataset, LoadOptions};
use crate::input::formats::kitti;
use crate::input::labels::LabelMap;
use rayon::prelude::*;
use serde::Serialize;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// How the two scans of a pair are mixed (`--strategy`; docs/mixing.md describes each).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Strategy {
    /// alternating inclination areas of A and B
    Lasermix,
    /// azimuth × inclination cells, alternating like a checkerboard
    LasermixGrid,
    /// a random range-view box of B pasted into A
    Cutmix,
    /// that box emptied in A
    Cutout,
    /// every point to output 1 or 2 with p = 0.5
    Mixup,
    /// the union of both scans
    Mix3d,
    /// an azimuth sector swap plus rotate-pasted instances
    Polarmix,
}

impl Strategy {
    /// The name `--strategy` takes and `mix.jsonl` records (kebab case, e.g. `lasermix-grid`).
    pub fn name(self) -> &'static str {
        match self {
            Strategy::Lasermix => "lasermix",
            Strategy::LasermixGrid => "lasermix-grid",
            Strategy::Cutmix => "cutmix",
            Strategy::Cutout => "cutout",
            Strategy::Mixup => "mixup",
            Strategy::Mix3d => "mix3d",
            Strategy::Polarmix => "polarmix",
        }
    }
    /// Whether the strategy draws a number of inclination areas.
    pub fn uses_areas(self) -> bool {
        matches!(self, Strategy::Lasermix | Strategy::LasermixGrid)
    }
}

/// Everything that decides a mix, resolved from the command line.
#[derive(Clone, Debug)]
pub struct MixSpec {
    /// how each pair is mixed
    pub strategy: Strategy,
    /// the numbers of areas to draw from (none: 2, LaserMix's fewest)
    pub areas: Vec<usize>,
    /// LaserMix's inclination range
    pub pitch: PitchRange,
    /// LaserMix-grid's number of equal azimuth sectors (`--azimuth-areas`)
    pub azimuth_areas: usize,
    /// range view used by CutMix/Cutout boxes and previews
    pub range: RangeSpec,
    /// PolarMix: mmdet3d's swap_ratio, rotate_paste_ratio and instance classes
    pub polarmix: polarmix::PolarMixParams,
    /// the run's seed: pair k draws from (seed, k)
    pub seed: u64,
    /// the sensor `range` and the pitch range were taken from (None: the dataset's preset)
    pub sensor: Option<crate::input::sensor::SensorRecord>,
}

/// One pair of scans (dataset indices) and an optional fixed number of areas.
#[derive(Clone, Debug, PartialEq)]
pub struct Pair {
    /// A's index in the dataset's scans
    pub a: usize,
    /// B's index in the dataset's scans
    pub b: usize,
    /// the number of areas fixed for this pair (None: drawn from [`MixSpec::areas`])
    pub n: Option<usize>,
    /// B's labels come from pseudo-labels (or are ignore) rather than its own
    pub b_unlabeled: bool,
}

/// What one mix did, for `mix.jsonl`.
#[derive(Clone, Debug, Serialize)]
pub struct MixRecord {
    /// the output's id, six digits: 2k for output 1 of pair k, 2k + 1 for output 2
    pub output: String,
    /// the pair number k
    pub pair: usize,
    /// A's scan id
    pub a: String,
    /// B's scan id
    pub b: String,
    /// the strategy's name ([`Strategy::name`])
    pub strategy: String,
    /// the number of inclination areas (LaserMix and LaserMix-grid only)
    #[serde(skip_serializing_if = "Option::is_none")]
    pub n: Option<usize>,
    /// the n + 1 area bounds in degrees, from the top (up) to the bottom (down)
    #[serde(skip_serializing_if = "Option::is_none")]
    pub bounds_deg: Option<Vec<f64>>,
    /// LaserMix-grid's number of azimuth sectors (LaserMix-grid only)
    #[serde(skip_serializing_if = "Option::is_none")]
    pub azimuth_areas: Option<usize>,
    /// CutMix and Cutout: the range-view box, recorded as `box` as the range-view variant's is
    #[serde(rename = "box", skip_serializing_if = "Option::is_none")]
    pub range_box: Option<range::Rect>,
    /// PolarMix: what this output drew and did
    #[serde(skip_serializing_if = "Option::is_none")]
    pub polarmix: Option<polarmix::PolarRecord>,
    /// the output's point count
    pub points: usize,
    /// the output's points taken from A
    pub from_a: usize,
    /// the output's points taken from B
    pub from_b: usize,
    /// the run's seed (the pair drew from (seed, pair))
    pub seed: u64,
    /// points per raw semantic id written (for the label configuration's `content`)
    #[serde(skip)]
    pub label_counts: BTreeMap<u32, u64>,
    /// returns at the origin dropped from A and B when they were loaded
    #[serde(skip_serializing_if = "is_zero")]
    pub origin_points: usize,
    /// the datasets whose defaults the outputs take: the source's scans, and the dataset whose
    /// ids the labels are written in ([`LabelSpace::source`])
    pub source: Source,
    /// the sensor whose FOV gave the areas (absent: the dataset's preset)
    #[serde(skip_serializing_if = "Option::is_none")]
    pub sensor: Option<crate::input::sensor::SensorRecord>,
}

fn is_zero(v: &usize) -> bool {
    *v == 0
}

/// The two outputs of a pair, with their provenance.
pub struct Mixed {
    /// output 1 and output 2, each scan with its provenance
    pub outputs: Vec<(Scan, Picks)>,
    /// the number of inclination areas (None: a strategy without areas)
    pub n: Option<usize>,
    /// the n + 1 area bounds in degrees, top first (None: a strategy without areas)
    pub bounds_deg: Option<Vec<f64>>,
    /// CutMix and Cutout: the range-view box (None otherwise)
    pub range_box: Option<range::Rect>,
    /// PolarMix: what each output drew
    pub polarmix: Vec<polarmix::PolarRecord>,
}

/// Mixes A and B under `spec`; `n` fixes the number of areas, else it is drawn from `spec.areas`.
/// `class_of` maps a raw label to its class index (PolarMix's instance classes).
pub fn mix_scans(
    a: &Scan,
    b: &Scan,
    spec: &MixSpec,
    n: Option<usize>,
    rng: &mut Rng,
    class_of: &dyn Fn(u32) -> Option<u8>,
) -> Mixed {
    let n = spec
        .strategy
        .uses_areas()
        .then(|| n.unwrap_or_else(|| draw_areas(&spec.areas, rng)));
    let mut m = Mixed {
        outputs: Vec::new(),
        n,
        bounds_deg: n.map(|n| crate::geometry::areas::bounds_deg(n, spec.pitch)),
        range_box: None,
        polarmix: Vec::new(),
    };
    let pair = match spec.strategy {
        Strategy::Lasermix => lasermix::lasermix(a, b, n.unwrap_or(2), spec.pitch),
        Strategy::LasermixGrid => {
            lasermix::lasermix_grid(a, b, n.unwrap_or(2), spec.azimuth_areas, spec.pitch)
        }
        Strategy::Cutmix | Strategy::Cutout => {
            let bx = baselines::random_box(&spec.range, rng);
            m.range_box = Some(bx);
            if spec.strategy == Strategy::Cutmix {
                baselines::cutmix(a, b, &spec.range, &bx)
            } else {
                baselines::cutout(a, b, &spec.range, &bx)
            }
        }
        Strategy::Mixup => baselines::mixup(a, b, rng),
        Strategy::Mix3d => baselines::mix3d(a, b),
        Strategy::Polarmix => {
            // output 1: A is mmdet3d's input and B its mix scan; output 2 the other way round,
            // drawing after output 1 from the pair's stream
            let p = &spec.polarmix;
            let (s1, p1, r1) = polarmix::polarmix_one(a, b, p, class_of, rng, true);
            let (s2, p2, r2) = polarmix::polarmix_one(b, a, p, class_of, rng, false);
            m.polarmix = vec![r1, r2];
            m.outputs = vec![(s1, p1), (s2, p2)];
            return m;
        }
    };
    m.outputs = vec![(pair.0.gather(a, b), pair.0), (pair.1.gather(a, b), pair.1)];
    m
}

/// The most areas a pair may be split into (`mix --areas`, a pairs file's N, Python's `areas=`).
pub const MAX_AREAS: usize = 64;

/// The number of areas of a pair, drawn uniformly from `areas` (none given: 2, LaserMix's fewest):
/// the first draw of the pair's stream, as `mix` makes it.
pub fn draw_areas(areas: &[usize], rng: &mut Rng) -> usize {
    let k = rng.below(areas.len() as u64) as usize;
    areas.get(k).copied().unwrap_or(2)
}

/// Where a scan's pseudo-labels are: `DIR/sequences/SS/predictions/FFFFFF.label` (semantic-kitti-api's
/// layout), `DIR/<folder>.label`, `DIR/<folder>_lidarseg.bin`, or `DIR/lidarseg/<split>/<folder>_lidarseg.bin`
/// (the layout `eval --write-predictions` writes nuScenes predictions in), where `<folder>` is the
/// scan's cache folder ([`crate::input::paths::scan_dir`]: the id with each part made a safe path
/// component). The file found must lie inside DIR once symlinks are resolved.
pub fn pseudo_label_path(dir: &Path, kind: Kind, id: &str) -> Result<Option<PathBuf>> {
    let rel = crate::input::paths::scan_dir(kind, id);
    let mut candidates = vec![
        dir.join(format!("{rel}.label")),
        dir.join(format!("{rel}_lidarseg.bin")),
    ];
    if let Some((seq, frame)) = rel.split_once('/') {
        candidates.insert(
            0,
            dir.join("sequences")
                .join(seq)
                .join("predictions")
                .join(format!("{frame}.label")),
        );
    }
    if kind == Kind::NuScenes {
        let splits = std::fs::read_dir(dir.join("lidarseg"))
            .into_iter()
            .flatten();
        let mut in_splits: Vec<PathBuf> = splits
            .flatten()
            .map(|e| e.path().join(format!("{rel}_lidarseg.bin")))
            .collect();
        in_splits.sort();
        candidates.extend(in_splits);
    }
    match candidates.into_iter().find(|p| p.is_file()) {
        Some(p) => Ok(Some(crate::input::paths::inside(
            dir,
            &p,
            "the pseudo-label folder",
        )?)),
        None => Ok(None),
    }
}

/// Refuses a pseudo-label folder that holds the pseudo-labels of none of the scans `ids` (of a
/// dataset of `kind`), which would fail every pair: given one to three levels too deep
/// (`DIR/sequences/SS/predictions`), the error names the DIR meant.
pub fn check_pseudo_label_dir<'a>(
    dir: &Path,
    kind: Kind,
    mut ids: impl Iterator<Item = &'a str>,
) -> Result<()> {
    let mut first = None;
    for id in ids.by_ref() {
        first.get_or_insert(id);
        if pseudo_label_path(dir, kind, id)?.is_some() {
            return Ok(());
        }
    }
    let Some(first) = first else {
        return Ok(());
    };
    let meant = match kind {
        Kind::NuScenes => crate::input::paths::folder_meant(dir, "lidarseg", 2),
        _ => crate::input::paths::folder_meant(dir, "sequences", 3),
    };
    Err(Error::invalid(
        dir,
        format!(
            "holds the pseudo-labels of none of the scans to pseudo-label (the first is {first}): \
             they are read from DIR/sequences/SS/predictions/FFFFFF.label, DIR/<scan>.label, \
             DIR/<scan>_lidarseg.bin or DIR/lidarseg/<split>/<scan>_lidarseg.bin{}",
            meant.map_or(String::new(), |d| format!("; here DIR is {}", d.display()))
        ),
    ))
}

/// The label ids written into the outputs' `.label` files.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum LabelSpace {
    /// the dataset's own raw ids (nuScenes fine ids for nuScenes), described by
    /// `OUT/lasermix-labels.yaml`, the dataset's label map
    #[default]
    Source,
    /// nuScenes fine ids written as SemanticKITTI raw ids
    /// ([`crate::input::labels::NUSCENES_TO_SEMANTICKITTI`]), `OUT/lasermix-labels.yaml` SemanticKITTI's map
    SemanticKitti,
}

impl LabelSpace {
    /// The label map that describes the outputs.
    pub fn map(self, ds: &Dataset) -> LabelMap {
        match self {
            LabelSpace::Source => ds.label_map.clone(),
            LabelSpace::SemanticKitti => LabelMap::semantickitti(),
        }
    }

    /// The source of outputs mixed from `ds` with labels in this space: `ds`'s scans, and labels
    /// of `ds`'s own source or of SemanticKITTI.
    pub fn source(self, ds: &Dataset) -> Source {
        Source {
            scans: ds.source.scans,
            labels: match self {
                LabelSpace::Source => ds.source.labels,
                LabelSpace::SemanticKitti => Kind::SemanticKitti,
            },
        }
    }

    /// The raw labels of an output in this space (`path` names the output in an error).
    pub fn convert(self, raw: &[u32], path: &Path) -> Result<Vec<u32>> {
        match self {
            LabelSpace::Source => Ok(raw.to_vec()),
            LabelSpace::SemanticKitti => raw
                .iter()
                .map(|&r| {
                    let id = crate::core::scan::semantic(r);
                    crate::input::labels::nuscenes_to_semantickitti(id)
                        .map(|k| k | (r & 0xFFFF_0000))
                        .ok_or_else(|| {
                            Error::invalid(
                                path,
                                format!("raw label id {id} is not a nuScenes-lidarseg class (0–31), so it has no SemanticKITTI id"),
                            )
                        })
                })
                .collect(),
        }
    }
}

/// Options of a mixing run.
pub struct RunOptions<'a> {
    /// the output folder OUT
    pub out: &'a Path,
    /// how the dataset's scans are loaded
    pub load: LoadOptions,
    /// the pseudo-label folder of unlabeled B scans (None: their labels are raw 0, ignored)
    pub pseudo_labels: Option<&'a Path>,
    /// write output 1 of each pair only (`--first-only`)
    pub first_only: bool,
    /// preview PNGs for the outputs of pairs 0..preview (0: none)
    pub preview: usize,
    /// the label ids written into the `.label` files
    pub label_space: LabelSpace,
}

/// Loads a scan of a pair (with its pseudo-labels when `unlabeled`), and how many returns at the
/// origin were dropped.
fn load_pair_scan(
    ds: &Dataset,
    i: usize,
    unlabeled: bool,
    opts: &RunOptions,
) -> Result<(Scan, usize)> {
    let r = &ds.scans[i];
    let loaded = ds.load(r, opts.load)?;
    let (mut scan, origin) = (loaded.scan, loaded.origin);
    if unlabeled {
        scan.labels = Some(match opts.pseudo_labels {
            Some(dir) => {
                let path = pseudo_label_path(dir, ds.kind, &r.id)?.ok_or_else(|| {
                    Error::invalid(dir, format!("no pseudo-labels for scan {}", r.id))
                })?;
                // one label per point of the scan's file, as `eval --write-predictions` writes
                // them: those of the points dropped on loading are left out
                let in_file = loaded.kept.as_ref().map_or(scan.len(), |k| k.1);
                // a `.label` holds raw ids, a `_lidarseg.bin` the devkit's prediction bytes (classes
                // 1…C), as eval writes each: the classes are written as their raw ids
                let labels = if path.to_string_lossy().ends_with("_lidarseg.bin") {
                    let map = &ds.label_map;
                    let classes = crate::input::formats::nuscenes::read_predictions(
                        &path,
                        in_file,
                        map.num_classes(),
                    )?;
                    let raw = |c: u8| map.learning_map_inv.get(c as usize).copied().unwrap_or(0);
                    classes.into_iter().map(raw).collect()
                } else {
                    kitti::read_label(&path, in_file)?
                };
                ds.label_map.check(&labels, &path)?;
                match &loaded.kept {
                    Some((kept, _)) => kept.iter().map(|&i| labels[i as usize]).collect(),
                    None => labels,
                }
            }
            None => vec![0; scan.len()],
        });
    }
    Ok((scan, origin))
}

/// Mixes every pair and writes the outputs; returns the records (in order) and per-pair errors.
/// Pair k is `pairs[k]`: its outputs are 2k and 2k + 1 and its randomness is (seed, k).
pub fn run(
    ds: &Dataset,
    pairs: &[Pair],
    spec: &MixSpec,
    opts: &RunOptions,
    progress: &(dyn Fn() + Sync),
) -> (Vec<MixRecord>, Vec<(usize, Error)>) {
    let numbered: Vec<(usize, Pair)> = pairs.iter().cloned().enumerate().collect();
    run_numbered(ds, &numbered, spec, opts, progress)
}

/// [`run`] where each pair carries its own number k (outputs 2k and 2k + 1, randomness
/// (seed, k)): a pair that could not be made is left out without renumbering the others.
pub fn run_numbered(
    ds: &Dataset,
    pairs: &[(usize, Pair)],
    spec: &MixSpec,
    opts: &RunOptions,
    progress: &(dyn Fn() + Sync),
) -> (Vec<MixRecord>, Vec<(usize, Error)>) {
    let seq = opts.out.join("sequences").join("00");
    let out_map = opts.label_space.map(ds);
    let map = ds.label_map.clone();
    let class_of = move |raw: u32| map.class_of(crate::core::scan::semantic(raw));
    let results: Vec<Result<Vec<MixRecord>>> = pairs
        .par_iter()
        .map(|&(k, ref p)| {
            let res = (|| {
                let (a, origin_a) = load_pair_scan(ds, p.a, false, opts)?;
                let (b, origin_b) = load_pair_scan(ds, p.b, p.b_unlabeled, opts)?;
                let mut rng = Rng::derive(spec.seed, Stream::MixPair, k as u64);
                let mixed = mix_scans(&a, &b, spec, p.n, &mut rng, &class_of);
                let mut records = Vec::new();
                for (o, (scan, picks)) in mixed
                    .outputs
                    .iter()
                    .enumerate()
                    .take(if opts.first_only { 1 } else { 2 })
                {
                    let id = format!("{:06}", 2 * k + o);
                    kitti::write_bin(&seq.join("velodyne").join(format!("{id}.bin")), scan)?;
                    let label_path = seq.join("labels").join(format!("{id}.label"));
                    let labels = opts.label_space.convert(
                        scan.labels.as_deref().unwrap_or(&vec![0; scan.len()]),
                        &label_path,
                    )?;
                    kitti::write_label(&label_path, &labels)?;
                    let mut label_counts = BTreeMap::new();
                    for &l in &labels {
                        *label_counts
                            .entry(crate::core::scan::semantic(l))
                            .or_insert(0) += 1;
                    }
                    if let Some(ring) = &scan.ring {
                        let dir = seq.join(crate::input::dataset::RING_DIR);
                        kitti::write_ring(&dir.join(format!("{id}.ring")), ring)?;
                    }
                    if k < opts.preview {
                        let labeled = scan.labels.is_some().then_some(&labels[..]);
                        let dir = opts.out.join("preview");
                        write_preview(&out_map, &dir, &id, scan, labeled, picks, spec)?;
                    }
                    let (from_a, from_b) = picks.counts();
                    records.push(MixRecord {
                        output: id,
                        pair: k,
                        a: ds.scans[p.a].id.clone(),
                        b: ds.scans[p.b].id.clone(),
                        strategy: spec.strategy.name().into(),
                        n: mixed.n,
                        bounds_deg: mixed.bounds_deg.clone(),
                        azimuth_areas: (spec.strategy == Strategy::LasermixGrid)
                            .then_some(spec.azimuth_areas),
                        range_box: mixed.range_box,
                        polarmix: mixed.polarmix.get(o).cloned(),
                        points: scan.len(),
                        from_a,
                        from_b,
                        seed: spec.seed,
                        label_counts,
                        origin_points: origin_a + origin_b,
                        source: opts.label_space.source(ds),
                        sensor: spec.sensor.clone(),
                    });
                }
                Ok(records)
            })();
            progress();
            res
        })
        .collect();
    let mut records = Vec::new();
    let mut errors = Vec::new();
    for (&(k, _), r) in pairs.iter().zip(results) {
        match r {
            Ok(v) => records.extend(v),
            Err(e) => errors.push((k, e)),
        }
    }
    (records, errors)
}

/// Writes `mix.jsonl` and the label configuration of the source dataset: [`write_index_as`] in
/// the dataset's own label space.
pub fn write_index(ds: &Dataset, out: &Path, records: &[MixRecord]) -> Result<()> {
    write_index_as(ds, out, records, LabelSpace::Source)
}

/// `OUT/lasermix-labels.yaml` but its `content`: `map` as [`LabelMap::to_yaml`] writes it and the
/// `split` section a SemanticKITTI loader reads to find the sequences (the outputs' one sequence,
/// `00`, is training data; the validation and test scans are the source dataset's).
pub fn labels_yaml(map: &LabelMap) -> String {
    map.to_yaml()
        + "split: # the sequences of this folder: every output is training data\n  train: [0]\n  valid: []\n  test: []\n"
}

/// Writes `mix.jsonl` and `OUT/lasermix-labels.yaml`, the label configuration of the outputs'
/// ids in `space` in the format of `semantic-kitti.yaml` (`labels`, `color_map`, `learning_map`,
/// `learning_map_inv`, `learning_ignore`, `split` — [`labels_yaml`] — and `content`, the share of
/// each raw id in the labels written), which lasermix's KITTI reader picks up and
/// semantic-kitti-api's `evaluate_semantics.py` or a RangeNet++-style loader given it reads.
pub fn write_index_as(
    ds: &Dataset,
    out: &Path,
    records: &[MixRecord],
    space: LabelSpace,
) -> Result<()> {
    crate::core::atomic::write(&out.join("mix.jsonl"), index_text(out, records)?.as_bytes())?;
    let map = space.map(ds);
    crate::core::atomic::write(
        &out.join(crate::input::labels::OWN_CONFIG),
        (labels_yaml(&map)
            + &crate::input::labels::content_yaml(
                map.learning_map.keys().copied(),
                &label_counts(records),
            ))
            .as_bytes(),
    )
}

/// The `mix.jsonl` lines of `records`, in their order (`out` names the file in an error).
pub fn index_text(out: &Path, records: &[MixRecord]) -> Result<String> {
    let mut text = String::new();
    for r in records {
        text.push_str(&serde_json::to_string(r).map_err(|e| Error::invalid(out, e.to_string()))?);
        text.push('\n');
    }
    Ok(text)
}

/// The points per raw semantic id written by `records` (the label configuration's `content`).
pub fn label_counts(records: &[MixRecord]) -> BTreeMap<u32, u64> {
    let mut counts = BTreeMap::new();
    for r in records {
        for (&id, &n) in &r.label_counts {
            *counts.entry(id).or_insert(0u64) += n;
        }
    }
    counts
}

/// PNGs of an output's range view: coloured by source (A orange, B blue) and by label.
fn write_preview(
    map: &LabelMap,
    dir: &Path,
    id: &str,
    scan: &Scan,
    labels: Option<&[u32]>,
    picks: &Picks,
    spec: &MixSpec,
) -> Result<()> {
    use crate::render::range_view::{write_classes, write_per_point};
    use crate::render::{source_legend, SOURCE_A, SOURCE_B};
    let mut rs = spec.range;
    if rs.rows == Rows::Ring && scan.ring.is_none() {
        rs.rows = Rows::Inclination;
    }
    let img = project(scan, &rs);
    let from_b: Vec<u8> = picks.iter().map(|(b, _)| b as u8).collect();
    let colour = |v: u8| if v == 1 { SOURCE_B } else { SOURCE_A };
    let path = dir.join(format!("{id}_source.png"));
    write_per_point(&path, &img, &from_b, colour, &source_legend())?;
    if let Some(l) = labels {
        let classes: Vec<u8> = l
            .iter()
            .map(|&r| map.class_of(crate::core::scan::semantic(r)).unwrap_or(0))
            .collect();
        write_classes(&dir.join(format!("{id}_label.png")), &img, &classes, map)?;
    }
    Ok(())
}

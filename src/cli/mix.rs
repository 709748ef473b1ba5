//! `lasermix mix`: materialise LaserMix pairs and the baselines, from scans or from a convert cache.

use super::args::DatasetOpts;
use super::values::{count, jobs, probability, shard, Pitch, StrategyArg};
use super::{Outcome, Printer};
use anyhow::{bail, Context};
use lasermix::core::rng::Rng;
use lasermix::input::lists::{self, Entry};
use lasermix::input::sensor::Decided;
use lasermix::mix::polarmix::PolarMixParams;
use lasermix::mix::{self, MixSpec, Pair};
use std::path::{Path, PathBuf};

mod applies;
mod sharded;

#[derive(clap::Args, Debug)]
pub struct MixArgs {
    /// Dataset root (not given with --cache)
    #[arg(required_unless_present = "cache", conflicts_with = "cache")]
    pub root: Option<PathBuf>,
    #[command(flatten)]
    pub dataset: DatasetOpts,
    #[command(flatten)]
    pub sensor: super::args::SensorOpts,
    /// Mix cached range images (a `lasermix convert` cache) by row bands instead of points
    #[arg(long)]
    pub cache: Option<PathBuf>,
    /// Output directory (SemanticKITTI layout, or a cache layout with --cache)
    #[arg(long)]
    pub out: PathBuf,
    /// Pairs, one per line: `A_ID B_ID [N]` (N fixes the number of areas)
    #[arg(long, conflicts_with_all = ["labeled", "unlabeled"])]
    pub pairs: Option<PathBuf>,
    /// Labeled split list; each unlabeled scan is paired with a seeded random labeled one
    #[arg(long, requires = "unlabeled")]
    pub labeled: Option<PathBuf>,
    /// Unlabeled split list; each of its scans gives one pair
    #[arg(long, requires = "labeled")]
    pub unlabeled: Option<PathBuf>,
    /// How the two scans of a pair are mixed (docs/mixing.md)
    #[arg(long, value_enum, default_value = "lasermix")]
    pub strategy: StrategyArg,
    /// Numbers of inclination areas to draw from (the paper's main text: 2–6; configs use 3–6 or
    /// 4–8) [default: 2,3,4,5,6]; lasermix and lasermix-grid only
    #[arg(
        long,
        value_delimiter = ',',
        value_parser = count(1..=MAX_AREAS as u64)
    )]
    pub areas: Option<Vec<usize>>,
    /// Inclination range UP,DOWN in degrees, as --fov (preset: 3,-25; nuScenes 10,-30; a sensor's
    /// range image FOV); the old order DOWN,UP is still read, with a deprecation warning
    #[arg(
        long,
        value_name = "UP,DOWN",
        allow_hyphen_values = true,
        conflicts_with = "cache"
    )]
    pub pitch: Option<Pitch>,
    /// Azimuth sectors of lasermix-grid (1 to 360) [default: 2]
    #[arg(long, value_parser = count(1..=360))]
    pub azimuth_areas: Option<usize>,
    /// PolarMix: class indices (1..C) that are rotate-pasted (default: the vehicle and human classes)
    #[arg(
        long,
        value_delimiter = ',',
        value_parser = clap::value_parser!(u8).range(1..),
        conflicts_with = "cache"
    )]
    pub polarmix_classes: Vec<u8>,
    /// PolarMix: probability of swapping the half plane of azimuth (mmdet3d's swap_ratio) [default: 0.5]
    #[arg(long, value_name = "P", value_parser = probability, conflicts_with = "cache", allow_hyphen_values = true)]
    pub swap_ratio: Option<f64>,
    /// PolarMix: probability of rotate-pasting the instances (mmdet3d's rotate_paste_ratio) [default: 1]
    #[arg(long, value_name = "P", value_parser = probability, conflicts_with = "cache", allow_hyphen_values = true)]
    pub rotate_paste_ratio: Option<f64>,
    /// Seed of the pairing, the numbers of areas and the random baselines (same seed, same bytes)
    /// [default: 1205]
    #[arg(long, value_parser = super::values::seed_value)]
    pub seed: Option<u64>,
    /// Labels of the unlabeled scans (prediction .label files); without it they are the ignore class
    #[arg(long, conflicts_with = "cache")]
    pub pseudo_labels: Option<PathBuf>,
    /// Write output 1 of each pair only
    #[arg(long)]
    pub first_only: bool,
    /// Worker threads (0 = one per core) [default: 0]; not with --cache (pairs are mixed one
    /// after another)
    #[arg(long, value_parser = jobs())]
    pub jobs: Option<usize>,
    /// PNGs of the first N pairs (range view by source and by label)
    #[arg(long, value_name = "N", default_value_t = 0, value_parser = super::values::count(0..))]
    pub preview: usize,
    /// No progress bar and no text summary
    #[arg(long)]
    pub quiet: bool,
    /// Print a JSON summary (pairs done, failed, outputs, seconds)
    #[arg(long)]
    pub json: bool,
    /// Replace lasermix's previous outputs in OUT (only those; anything else there is refused)
    #[arg(long)]
    pub overwrite: bool,
    /// nuScenes inputs only: the label ids of the output `.label` files. `nuscenes` (default): the
    /// lidarseg fine ids as stored; `semantickitti`: SemanticKITTI's raw ids (car 10, road 40, …;
    /// classes without a SemanticKITTI counterpart — barrier, traffic cone, manmade — become ignored
    /// ids; docs/mixing.md). Either way OUT/lasermix-labels.yaml, in the format of semantic-kitti.yaml
    /// (labels, color_map, learning_map, learning_map_inv, learning_ignore, split, content), says what the ids mean: give it
    /// to a SemanticKITTI loader as its config
    #[arg(long, value_enum, value_name = "SPACE")]
    pub label_space: Option<LabelSpaceArg>,
    /// Mix shard I of N only (0-based; pair k goes to shard k mod N and keeps its number k), or
    /// `auto` to take I and N from a Slurm job array or a Kubernetes Indexed Job; the shards share
    /// OUT, each writes its lines to OUT/mix.shard-I-of-N.jsonl, and `lasermix merge OUT` joins
    /// them into mix.jsonl (docs/mixing.md)
    #[arg(long, value_name = "I/N|auto", value_parser = shard)]
    pub shard: Option<lasermix::output::shard::Shard>,
}

/// `--label-space`: the label ids written for nuScenes inputs.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum LabelSpaceArg {
    /// SemanticKITTI raw ids (nuScenes classes mapped, docs/mixing.md)
    Semantickitti,
    /// nuScenes-lidarseg fine ids, as stored
    Nuscenes,
}

/// The default of `--areas`.
const DEFAULT_AREAS: [usize; 5] = lasermix::input::presets::AREAS;
/// The default of `--azimuth-areas`.
const DEFAULT_AZIMUTH_AREAS: usize = 2;

/// The default of `--seed`.
const DEFAULT_SEED: u64 = 1205;

fn seed(a: &MixArgs) -> u64 {
    a.seed.unwrap_or(DEFAULT_SEED)
}

fn areas(a: &MixArgs) -> Vec<usize> {
    a.areas.clone().unwrap_or_else(|| DEFAULT_AREAS.to_vec())
}

fn azimuth_areas(a: &MixArgs) -> usize {
    a.azimuth_areas.unwrap_or(DEFAULT_AZIMUTH_AREAS)
}

fn strategy_name(s: StrategyArg) -> String {
    use clap::ValueEnum;
    s.to_possible_value()
        .map_or_else(|| format!("{s:?}"), |v| v.get_name().to_string())
}

fn entry_id(e: &Entry) -> String {
    match e {
        Entry::Id(s) | Entry::Token(s) => s.clone(),
        Entry::KittiPath { sequence, frame } => format!("{sequence}/{frame}"),
    }
}

/// A pair as written: scan A, scan B, a fixed number of areas, and whether B is an unlabeled scan.
type PairEntry = (Entry, Entry, Option<usize>, bool);

/// Pairs as scan ids: from a pairs file, or from labeled/unlabeled lists.
/// The most areas a pair may be split into, by `--areas` or a pairs file's N.
const MAX_AREAS: usize = mix::MAX_AREAS;

/// `known`: whether each entry names a scan of the input (ROOT, or the cache); a `--labeled`
/// list's entries that name none are left out of the draw (with a warning), and lists that name
/// no scan at all are refused before anything is written.
fn pair_ids(
    a: &MixArgs,
    p: &Printer,
    known: &dyn Fn(&[Entry]) -> Vec<bool>,
) -> anyhow::Result<Vec<PairEntry>> {
    if let Some(path) = &a.pairs {
        let text = lists::read_text(path).context("--pairs")?;
        let mut out = Vec::new();
        for (n, line) in text.lines().enumerate() {
            let t: Vec<&str> = line.split_whitespace().collect();
            if t.is_empty() || t[0].starts_with('#') {
                continue;
            }
            let areas = match t.len() {
                2 => None,
                3 => Some(
                    t[2].parse::<usize>()
                        .ok()
                        .filter(|v| (1..=MAX_AREAS).contains(v))
                        .with_context(|| {
                            format!(
                                "{}:{}: N = {:?}: the number of areas must be from 1 to {MAX_AREAS}",
                                path.display(),
                                n + 1,
                                t[2]
                            )
                        })?,
                ),
                _ => bail!("{}:{}: expected `A_ID B_ID [N]`", path.display(), n + 1),
            };

            out.push((
                lists::parse_line(t[0]),
                lists::parse_line(t[1]),
                areas,
                false,
            ));
        }
        if out.is_empty() {
            bail!("--pairs {}: lists no pairs", path.display());
        }
        // one pairs file serves every strategy compared: an N the strategy draws no areas for is
        // said to be unused (where --areas, given for that strategy alone, is refused)
        let strategy: mix::Strategy = a.strategy.into();
        let with_n = out.iter().filter(|e| e.2.is_some()).count();
        if with_n > 0 && !strategy.uses_areas() {
            p.warn(format!(
                "--pairs {}: the N of its {with_n} pairs that give one is unused: --strategy {} draws no areas",
                path.display(),
                strategy.name()
            ));
        }
        return Ok(out);
    }
    let (Some(l), Some(u)) = (&a.labeled, &a.unlabeled) else {
        bail!("give --pairs FILE or --labeled L.txt --unlabeled U.txt")
    };
    let listed = lasermix::split::files::read_given(l).context("--labeled")?;
    let unlabeled = lasermix::split::files::read_given(u).context("--unlabeled")?;
    for (option, path, list) in [("--labeled", l, &listed), ("--unlabeled", u, &unlabeled)] {
        if list.is_empty() {
            bail!("{option} {}: lists no scans", path.display());
        }
    }
    // a scan in both lists is mixed as labeled and as unlabeled: a slip (the same list twice,
    // a labeled list given for the unlabeled one) that is said, not refused
    let labeled_ids: std::collections::HashSet<String> = listed.iter().map(entry_id).collect();
    let both: Vec<String> = unlabeled
        .iter()
        .map(entry_id)
        .filter(|id| labeled_ids.contains(id))
        .collect();
    if let Some(first) = both.first() {
        p.warn(format!(
            "--labeled {} and --unlabeled {} both list {} scans (first: {}): they are mixed as labeled scans and, with their labels dropped, as unlabeled ones",
            l.display(),
            u.display(),
            both.len(),
            lasermix::input::paths::printable(first, false)
        ));
    }
    let is_known = known(&listed);
    let labeled: Vec<Entry> = listed
        .iter()
        .zip(&is_known)
        .filter(|(_, &k)| k)
        .map(|(e, _)| e.clone())
        .collect();
    let input = a
        .cache
        .as_ref()
        .or(a.root.as_ref())
        .map(|r| r.display().to_string());
    let input = input.unwrap_or_default();
    if labeled.is_empty() {
        bail!(
            "--labeled {}: none of its {} scans is in {input} (first: {})",
            l.display(),
            listed.len(),
            entry_id(&listed[0])
        );
    }
    if labeled.len() < listed.len() {
        let first = listed
            .iter()
            .zip(&is_known)
            .find(|(_, &k)| !k)
            .map(|(e, _)| entry_id(e))
            .unwrap_or_default();
        p.warn(format!(
            "--labeled {}: {} of its {} scans are not in {input} (first: {first}); the others are drawn from",
            l.display(),
            listed.len() - labeled.len(),
            listed.len()
        ));
    }
    if !known(&unlabeled).contains(&true) {
        bail!(
            "--unlabeled {}: none of its {} scans is in {input}",
            u.display(),
            unlabeled.len()
        );
    }
    Ok(unlabeled
        .into_iter()
        .enumerate()
        .map(|(k, b)| {
            let pick = Rng::derive(seed(a), lasermix::core::rng::Stream::MixPick, k as u64)
                .below(labeled.len() as u64) as usize;
            (labeled[pick].clone(), b, None, true)
        })
        .collect())
}

/// `--pitch`, or the sensor's range image FOV, or the dataset's preset.
fn pitch(a: &MixArgs, kind: lasermix::core::kind::Kind, sensor: &Decided) -> (f64, f64) {
    a.pitch.map_or(sensor.pitch(kind), |p| (p.down, p.up))
}

/// The strategies that have a range-view form (`mix --cache`).
const CACHE_STRATEGIES: [StrategyArg; 4] = [
    StrategyArg::Lasermix,
    StrategyArg::LasermixGrid,
    StrategyArg::Cutmix,
    StrategyArg::Cutout,
];

pub fn run(a: MixArgs) -> anyhow::Result<Outcome> {
    applies::check(&a)?;
    if a.cache.is_some() && !CACHE_STRATEGIES.contains(&a.strategy) {
        bail!(
            "--strategy {} has no range-view form: --cache supports lasermix, lasermix-grid, cutmix and cutout",
            strategy_name(a.strategy)
        );
    }
    guard(&a)?;
    match &a.cache {
        Some(cache) => run_cache(&a, cache),
        None => run_points(&a),
    }
}

/// `option`'s PATH must be a folder: what it is instead, named.
fn need_folder(option: &str, path: &Path) -> anyhow::Result<()> {
    if !path.is_dir() {
        let what = if path.exists() {
            "not a folder"
        } else {
            "no such folder"
        };
        bail!("{option} {}: {what}", path.display());
    }
    Ok(())
}

/// Why a pair naming a scan that `input` lacks fails, in points and cache mode alike, with the
/// input's first id as the form ids take.
/// The failure of a pair whose scans `missing` (A's, B's, or both, as written) are not in
/// `input`.
fn not_in(input: &Path, missing: &[String], first_id: Option<&str>, lost: usize) -> String {
    let names = match missing {
        [one] => format!("scan {one} is"),
        many => format!("scans {} are", many.join(" and ")),
    };
    // the scans of a source file read in part or not at all have no id: the pair may name one
    let lost = match lost {
        0 => String::new(),
        1 => "; 1 of its source files was read in part or not at all (named above), and the scans \
              lost with it have no id"
            .into(),
        n => format!(
            "; {n} of its source files were read in part or not at all (named above), and the \
             scans lost with them have no id"
        ),
    };
    format!(
        "{names} not in {} (its ids look like {}){lost}",
        input.display(),
        first_id.unwrap_or("")
    )
}

/// The entries of a pair that were not found, as written.
fn missing_of(pair: [(&Entry, bool); 2]) -> Vec<String> {
    pair.iter()
        .filter(|(_, found)| !found)
        .map(|(e, _)| entry_id(e))
        .collect()
}

/// The checks that come before anything is read or written: the pseudo-label folder exists, and
/// OUT is outside every input (ROOT, --cache, --pseudo-labels).
fn guard(a: &MixArgs) -> anyhow::Result<()> {
    if let Some(dir) = &a.pseudo_labels {
        need_folder("--pseudo-labels", dir)?;
    }
    let inputs: Vec<&Path> = [&a.root, &a.cache, &a.pseudo_labels]
        .into_iter()
        .flatten()
        .map(PathBuf::as_path)
        .collect();
    Ok(lasermix::output::folder::check_disjoint(&a.out, &inputs)?)
}

fn run_points(a: &MixArgs) -> anyhow::Result<Outcome> {
    let p = Printer {
        json: a.json,
        quiet: a.quiet,
    };
    let root = a
        .root
        .as_ref()
        .context("ROOT is required without --cache")?;
    let ds = a.dataset.open(root)?;
    let label_space = label_space(a, &ds)?;
    let ids = pair_ids(a, &p, &|entries| lists::found(&ds, entries))?;
    // every refusal comes before OUT is made (and locked)
    // the sensor (`--sensor`, or `auto` on up to 4 scans per recording topic) gives the areas'
    // pitch range and the range view of the boxes and previews
    let sensor =
        lasermix::input::sensor::detect(&ds, a.sensor.sensor.clone(), a.dataset.load_options(), 4)?;
    super::advice::warn_sensor(&p, &sensor);
    if sensor.sensor.is_some() {
        p.line(format!(
            "range view for {}",
            super::advice::how(&sensor.how)
        ));
    }
    let (down, up) = pitch(a, ds.source.scans, &sensor);
    let classes = if a.polarmix_classes.is_empty() {
        lasermix::input::presets::polarmix_classes(ds.source.labels)
    } else {
        a.polarmix_classes.clone()
    };
    let c = ds.label_map.num_classes();
    let polar = a.strategy == StrategyArg::Polarmix;
    if let Some(bad) = classes
        .iter()
        .find(|&&k| polar && (k == 0 || k as usize > c))
    {
        bail!(
            "--polarmix-classes {bad}: the classes of {} are 1 to {c} ({} map)",
            ds.root.display(),
            ds.label_map.name
        );
    }
    // the maps are built once for all pairs (`lists::resolve_pairs`); pair k is always the k-th
    // pair written, so a pair whose scan is missing fails alone and every other pair keeps its
    // number and bytes
    let found = lists::resolve_pairs(&ds, ids.iter().map(|(ea, eb, _, _)| (ea, eb)));
    // a pseudo-label folder with none of the unlabeled scans' files would fail every pair
    if let Some(dir) = &a.pseudo_labels {
        let unlabeled = ids.iter().zip(&found).filter(|(e, _)| e.3);
        let b = unlabeled.filter_map(|(_, (_, ib))| ib.map(|i| ds.scans[i].id.as_str()));
        mix::check_pseudo_label_dir(dir, ds.kind, b)?;
    }
    let mut ready = sharded::ready(a, &ids)?;
    let taken = sharded::shard_line(&p, a, ids.len());
    let mut pairs = Vec::new();
    let mut failures = sharded::Failures::default();
    for (k, ((ea, eb, n, unl), f)) in ids.iter().zip(found).enumerate() {
        if !sharded::takes(a, k) {
            continue;
        }
        match f {
            (Some(ia), Some(ib)) => pairs.push((
                k,
                Pair {
                    a: ia,
                    b: ib,
                    n: *n,
                    b_unlabeled: *unl,
                },
            )),
            (fa, fb) => failures.add(
                &p,
                k,
                format!("pair {k} ({} {})", entry_id(ea), entry_id(eb)),
                not_in(
                    root,
                    &missing_of([(ea, fa.is_some()), (eb, fb.is_some())]),
                    ds.scans.first().map(|r| r.id.as_str()),
                    ds.warnings.len() + ds.failed.len(),
                ),
            ),
        }
    }
    // a scan mixed as labeled without a label file gives its points the ignore label: said, as
    // info says it of the dataset (an unlabeled B, or B with pseudo-labels, is not meant to have one)
    let mut no_labels: Vec<&str> = pairs
        .iter()
        .flat_map(|(_, q)| [Some(q.a), (!q.b_unlabeled).then_some(q.b)])
        .flatten()
        .filter(|&i| ds.scans[i].labels.is_none())
        .map(|i| ds.scans[i].id.as_str())
        .collect();
    no_labels.sort_unstable();
    no_labels.dedup();
    if let Some(first) = no_labels.first() {
        p.warn(format!(
            "{} scans of the pairs have no label file (first: {}): their points are written with label 0 (unlabeled)",
            no_labels.len(),
            lasermix::input::paths::printable(first, false)
        ));
    }
    let spec = MixSpec {
        strategy: a.strategy.into(),
        areas: areas(a),
        pitch: lasermix::geometry::areas::PitchRange { up, down },
        azimuth_areas: azimuth_areas(a),
        range: sensor.range,
        polarmix: PolarMixParams {
            swap_ratio: a.swap_ratio.unwrap_or(PolarMixParams::SWAP_RATIO),
            rotate_paste_ratio: a
                .rotate_paste_ratio
                .unwrap_or(PolarMixParams::ROTATE_PASTE_RATIO),
            instance_classes: classes,
        },
        seed: seed(a),
        // recorded in mix.jsonl, for the readers of OUT (a nuScenes mix keeps nuScenes' image)
        sensor: sensor
            .sensor
            .clone()
            .or_else(|| lasermix::input::sensor::dataset_record(ds.source.scans)),
    };
    let opts = mix::RunOptions {
        out: &a.out,
        load: a.dataset.load_options(),
        pseudo_labels: a.pseudo_labels.as_deref(),
        first_only: a.first_only,
        preview: a.preview,
        label_space,
    };
    let start = std::time::Instant::now();
    let pb = p.progress(pairs.len(), "mix");
    let (records, errors) = super::pool(a.jobs.unwrap_or(0))?
        .install(|| mix::run_numbered(&ds, &pairs, &spec, &opts, &|| pb.inc(1)));
    pb.finish_and_clear();
    for (k, e) in errors {
        failures.add(&p, k, format!("pair {k}"), super::advice::explain(&e));
    }
    match ready.record.as_mut() {
        None => mix::write_index_as(&ds, &a.out, &records, label_space)?,
        Some(r) => {
            // the label configuration depends on every shard's counts: `merge` writes it
            let map = label_space.map(&ds);
            r.labels = Some(mix::shards::LabelsRecord {
                yaml: mix::labels_yaml(&map),
                ids: map.learning_map.keys().copied().collect(),
                counts: mix::label_counts(&records),
            });
            let s = a.shard.context("a shard record without --shard")?;
            let text = mix::index_text(&a.out, &records)?;
            lasermix::core::atomic::write(&mix::shards::lines_path(&a.out, s), text.as_bytes())?;
            sharded::finish_record(&a.out, r, records.len(), &failures)?;
        }
    }
    let origin: std::collections::BTreeMap<usize, usize> =
        records.iter().map(|r| (r.pair, r.origin_points)).collect();
    let origin: usize = origin.values().sum();
    if origin > 0 {
        p.line(format!(
            "dropped {origin} returns at the origin (x = y = z = 0, no return) from the pairs' scans"
        ));
    }
    finish(&p, a, records.len(), taken, failures.0.len(), start)
}

/// `--label-space` resolved for the dataset: nuScenes inputs default to their own ids; the option
/// is refused for other datasets, whose labels are written as they are stored.
fn label_space(
    a: &MixArgs,
    ds: &lasermix::input::dataset::Dataset,
) -> anyhow::Result<mix::LabelSpace> {
    use lasermix::core::kind::Kind;
    match (a.label_space, ds.source.labels) {
        (Some(LabelSpaceArg::Semantickitti), Kind::NuScenes) => Ok(mix::LabelSpace::SemanticKitti),
        (Some(LabelSpaceArg::Nuscenes) | None, Kind::NuScenes) | (None, _) => {
            Ok(mix::LabelSpace::Source)
        }
        (Some(_), labels) => bail!(
            "--label-space applies to nuScenes labels only: {} is a {} dataset{}, whose labels are written as they are stored",
            ds.root.display(),
            ds.kind.name(),
            if labels == ds.kind {
                String::new()
            } else {
                format!(" with {} labels", labels.name())
            }
        ),
    }
}

fn finish(
    p: &Printer,
    a: &MixArgs,
    outputs: usize,
    pairs: usize,
    failed: usize,
    start: std::time::Instant,
) -> anyhow::Result<Outcome> {
    let out = &a.out;
    let secs = start.elapsed().as_secs_f64();
    let shard = a.shard.map(|s| s.to_string());
    p.emit_json(&serde_json::json!({"pairs": pairs, "outputs": outputs, "failed": failed, "seconds": secs, "out": out.display().to_string(), "shard": shard}))?;
    let of = shard.map_or(String::new(), |s| format!(" (shard {s})"));
    p.line(format!(
        "{outputs} outputs from {pairs} pairs{of} ({failed} failed) in {secs:.2} s -> {}",
        out.display()
    ));
    Ok(if failed > 0 {
        Outcome::Partial
    } else {
        Outcome::Ok
    })
}

fn run_cache(a: &MixArgs, cache: &Path) -> anyhow::Result<Outcome> {
    use lasermix::output::cache::manifest as mf;
    use mix::range as rv;
    let p = Printer {
        json: a.json,
        quiet: a.quiet,
    };
    if a.sensor.sensor.is_some() {
        bail!("--sensor does not apply to --cache: the cache's range images are already made");
    }
    need_folder("--cache", cache)?;
    if !lasermix::output::cache::describe::is_cache(cache) {
        bail!(
            "--cache {}: not a lasermix cache (no manifest.json; `lasermix convert` writes one, and `lasermix merge` joins a sharded one)",
            cache.display()
        );
    }
    // a mix --cache output a mix is writing, stopped writing or has not merged: refused, naming it
    super::args::refuse_unfinished(cache)?;
    let cache_r = lasermix::output::cache::reader::Cache::open(cache)?;
    if cache_r.params().range.is_none() {
        bail!(
            "{} holds no range images (converted with --no-range)",
            cache.display()
        );
    }
    let ignore = cache_r.ignore_index();
    // a nuScenes cache of an older lasermix lists its scans by sample_data token alone
    let old_nuscenes = cache_r.params().dataset == lasermix::core::kind::Kind::NuScenes.name()
        && !cache_r.has_sample_tokens();
    let tokens_hint = |e: anyhow::Error| {
        if old_nuscenes {
            anyhow::anyhow!(
                "{e:#}; {} records no nuScenes sample tokens, the ids of LaserMix's nuScenes lists (it was made by an older lasermix): run `lasermix convert` again into it to record them",
                cache.display()
            )
        } else {
            e
        }
    };
    let ids = pair_ids(a, &p, &|entries| {
        entries.iter().map(|e| cache_r.find(e).is_some()).collect()
    })
    .map_err(tokens_hint)?;
    // a band is at least one row and a sector one column: more would leave bands empty, and an
    // image of B's rows only (the mix would not mix)
    if let Some(r) = &cache_r.params().range {
        let strategy: mix::Strategy = a.strategy.into();
        let most = ids.iter().filter_map(|e| e.2).chain(areas(a)).max();
        if let Some(n) = most.filter(|&n| strategy.uses_areas() && n > r.height) {
            bail!(
                "{n} areas do not fit the {} rows of the range images of {}: give --areas (and pair N) of at most {}",
                r.height,
                cache.display(),
                r.height
            );
        }
        let sectors = azimuth_areas(a);
        if a.strategy == StrategyArg::LasermixGrid && sectors > r.width {
            bail!(
                "--azimuth-areas {sectors}: more sectors than the {} columns of the range images of {}",
                r.width,
                cache.display()
            );
        }
    }
    let mut ready = sharded::ready(a, &ids)?;
    let taken = sharded::shard_line(&p, a, ids.len());
    // the scans the cache lacks are failures (exit 1), as a dataset's lost sources are
    super::args::cache_losses(&p, &cache_r.manifest().losses());
    // the output is a cache of range images only: the input's parameters without the voxels
    let mut params = cache_r.params().clone();
    params.voxel = None;
    let fp = mf::fingerprint(&params);
    let name = strategy_name(a.strategy);
    let start = std::time::Instant::now();
    let mut records = Vec::new();
    let mut entries = Vec::new();
    let mut failures = sharded::Failures::default();
    for (k, (ea, eb, n, unl)) in ids.iter().enumerate() {
        if !sharded::takes(a, k) {
            continue;
        }
        // scans by id or sample token, as points mode finds them; a missing one worded alike
        let (ia, ib) = match (cache_r.find(ea), cache_r.find(eb)) {
            (Some(ea), Some(eb)) => (ea.id.clone(), eb.id.clone()),
            (fa, fb) => {
                let mut why = not_in(
                    cache,
                    &missing_of([(ea, fa.is_some()), (eb, fb.is_some())]),
                    cache_r.manifest().scans.first().map(|e| e.id.as_str()),
                    cache_r.manifest().lost_sources.len(),
                );
                if old_nuscenes {
                    why.push_str(
                        "; the cache records no sample tokens: `lasermix convert` again into it records them",
                    );
                }
                failures.add(
                    &p,
                    k,
                    format!("pair {k} ({} {})", entry_id(ea), entry_id(eb)),
                    why,
                );
                continue;
            }
        };
        let res = (|| -> anyhow::Result<()> {
            let ra = rv::read_in(&cache_r, &ia)?;
            let mut rb = rv::read_in(&cache_r, &ib)?;
            if *unl {
                rb.label = None;
            }
            let mut rng = Rng::derive(seed(a), lasermix::core::rng::Stream::MixPair, k as u64);
            let strategy = rv::RangeStrategy::of(a.strategy.into())
                .ok_or_else(|| anyhow::anyhow!("--strategy {name} has no range-view form"))?;
            let (o1, o2, draw) = rv::mix_images(
                &ra,
                &rb,
                strategy,
                &areas(a),
                *n,
                azimuth_areas(a),
                ignore,
                &mut rng,
            )?;
            let extra = serde_json::to_value(&draw)?;
            for (o, img) in [o1, o2]
                .iter()
                .enumerate()
                .take(if a.first_only { 1 } else { 2 })
            {
                let index = 2 * k + o;
                let id = format!("{index:06}");
                let entry = write_scan(&a.out, &id, index, img, &fp)?;
                if k < a.preview {
                    write_cache_preview(&a.out, &id, img, &ra)?;
                }
                entries.push(entry);
                let mut r = serde_json::json!({
                    "output": id, "pair": k, "a": ia, "b": ib,
                    "strategy": format!("{name}-range"), "seed": seed(a),
                });
                if let (Some(r), Some(e)) = (r.as_object_mut(), extra.as_object()) {
                    r.extend(e.clone());
                }
                records.push(r);
            }
            Ok(())
        })();
        if let Err(e) = res {
            failures.add(&p, k, format!("pair {k}"), super::report(&e));
        }
    }
    let manifest = mf::Manifest {
        tool: "lasermix".into(),
        version: env!("CARGO_PKG_VERSION").into(),
        root: cache.display().to_string(),
        params,
        fingerprint: fp,
        scans: entries,
        failed: Vec::new(),
        lost_sources: Vec::new(),
        labels: cache_r.manifest().labels.clone(),
        shard: a.shard.map(lasermix::output::shard::ShardRecord::from),
    };
    let shard = a.shard.map(|s| (s.index, s.count));
    mf::write_manifest(&mf::manifest_path(&a.out, shard), &manifest)?;
    let text: String = records.iter().map(|r| format!("{r}\n")).collect();
    let lines = match a.shard {
        Some(s) => mix::shards::lines_path(&a.out, s),
        None => a.out.join("mix.jsonl"),
    };
    lasermix::core::atomic::write(&lines, text.as_bytes())?;
    if let Some(r) = ready.record.as_mut() {
        sharded::finish_record(&a.out, r, records.len(), &failures)?;
    }
    finish(&p, a, records.len(), taken, failures.0.len(), start)
}

/// Writes output `id` as a cache scan folder `OUT/scans/<id>` (marked, `meta.json` last).
fn write_scan(
    out: &Path,
    id: &str,
    index: usize,
    img: &mix::range::CachedRange,
    fp: &str,
) -> anyhow::Result<lasermix::output::cache::manifest::ScanEntry> {
    use lasermix::output::cache::{files, writer::ScanWriter};
    // a one-part id: its folder is `scans/<id>` (the nuScenes rule of `paths::scan_dir`)
    let mut w = ScanWriter::begin(out, lasermix::core::kind::Kind::NuScenes, id)?;
    let (h, wd) = (img.height, img.width);
    w.array(files::RANGE, &[5, h, wd], &img.range)?;
    // convert's layout: the point list is the filled pixels (docs/cache-format.md)
    let pts = mix::range::PointArrays::of(img);
    w.array(files::RANGE_INDEX, &[h, wd], &pts.range_index)?;
    w.array(files::POINT_PIXEL, &[pts.len(), 2], &pts.point_pixel)?;
    if let (Some(l), Some(pl)) = (&img.label, &pts.point_label) {
        w.array(files::RANGE_LABEL, &[h, wd], l)?;
        w.array(files::POINT_LABEL, &[pts.len()], pl)?;
    }
    let filled = mix::range::filled_pixels(img);
    let entry = lasermix::output::cache::manifest::ScanEntry {
        id: id.to_string(),
        sequence: "00".into(),
        frame: index,
        dir: w.rel.clone(),
        sources: Vec::new(),
        points: filled,
        filled_pixels: Some(filled),
        occupied_voxels: None,
        labeled: img.label.is_some(),
        dropped_points: 0,
        origin_points: 0,
        near_points: 0,
        sample_token: None,
    };
    w.finish(fp, &entry, &[])?;
    Ok(entry)
}

/// The previews of a range-view output: `OUT/preview/<id>_source.png` (pixels equal to A's
/// orange, the others blue, empty white) and `<id>_range.png` (depth, as convert draws it), each
/// with its legend.
fn write_cache_preview(
    out: &Path,
    id: &str,
    img: &mix::range::CachedRange,
    a: &mix::range::CachedRange,
) -> anyhow::Result<()> {
    use lasermix::render::{
        legend::RangeScale, source_legend, write_range_view, EMPTY, SOURCE_A, SOURCE_B,
    };
    let (h, w) = (img.height, img.width);
    let dir = out.join("preview");
    std::fs::create_dir_all(&dir).with_context(|| dir.display().to_string())?;
    let source: Vec<u8> = (0..h * w)
        .flat_map(|p| {
            let same = (0..5).all(|c| img.range[c * h * w + p] == a.range[c * h * w + p]);
            if img.range[p] < 0.0 {
                EMPTY
            } else if same {
                SOURCE_A
            } else {
                SOURCE_B
            }
        })
        .collect();
    write_range_view(
        &dir.join(format!("{id}_source.png")),
        w,
        h,
        &source,
        &source_legend(),
    )?;
    let range = &img.range[..h * w];
    let scale = RangeScale::of(range, 50.0);
    let path = dir.join(format!("{id}_range.png"));
    write_range_view(&path, w, h, &scale.rgb(range), &scale.legend())?;
    Ok(())
}

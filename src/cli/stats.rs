//! `lasermix stats`: the per-area class distribution and the spatial prior of a partition, of a
//! dataset, a `mix` output or a `convert` cache; with `--shard`, one shard's files in the folder
//! the shards share (joined by `lasermix merge`, src/cli/merge.rs). `stats merge` is retired and
//! says so.

use super::args::DatasetOpts;
use super::select::SelectArgs;
use super::values::{count, jobs, shard, Fov, Pitch, RangeSize};
use super::{Outcome, Printer};
use anyhow::bail;
use lasermix::core::kind::Kind;
use lasermix::geometry::partition::{Partition, PartitionKind, MAX_AREAS};
use lasermix::geometry::range_image::RangeSpec;
use lasermix::stats::source::Source;
use lasermix::stats::StatsSpec;
use std::path::{Path, PathBuf};

#[derive(clap::Args, Debug)]
#[command(args_conflicts_with_subcommands = true, subcommand_negates_reqs = true)]
pub struct StatsArgs {
    #[command(subcommand)]
    pub command: Option<StatsCommand>,
    /// Dataset root (any layout `info` reads, a `mix` output), or a `convert` cache
    #[arg(required = true)]
    pub root: Option<PathBuf>,
    #[command(flatten)]
    pub dataset: DatasetOpts,
    #[command(flatten)]
    pub sensor: super::args::SensorOpts,
    /// Output directory (stats.json, classes.csv, heatmaps.npy, stats.md, PNGs)
    #[arg(long, required = true)]
    pub out: Option<PathBuf>,
    /// How scans are cut into areas (docs/stats.md)
    #[arg(long, value_enum, default_value = "beam")]
    pub partition: PartitionArg,
    /// M: bands, beam groups, sectors, rings or random areas (the paper's table: beam, 8)
    #[arg(long, default_value_t = 8, value_parser = count(1..=MAX_AREAS as u64))]
    pub areas: usize,
    /// I: azimuth sectors of --partition grid (1 to 360)
    #[arg(long, default_value_t = 2, value_parser = count(1..=360))]
    pub azimuth_areas: usize,
    /// Inclination range UP,DOWN in degrees of inclination and grid, as --fov (preset: 3,-25;
    /// nuScenes 10,-30); the old order DOWN,UP is still read, with a deprecation warning
    #[arg(long, value_name = "UP,DOWN", allow_hyphen_values = true)]
    pub pitch: Option<Pitch>,
    /// Range image size HxW of the beams and heatmaps (preset: 64x2048, nuScenes 32x1920)
    #[arg(long, value_name = "HxW")]
    pub range: Option<RangeSize>,
    /// Vertical field of view UP,DOWN in degrees of the range image's rows by inclination (preset:
    /// 3,-25); given where rows would be by ring (nuScenes, ring columns), they are by inclination
    #[arg(long, value_name = "UP,DOWN", allow_hyphen_values = true)]
    pub fov: Option<Fov>,
    /// R: the outer radius in metres of --partition radius (preset: the voxel grid's 50)
    #[arg(long, value_name = "R", value_parser = positive, allow_hyphen_values = true)]
    pub radius_max: Option<f64>,
    /// Seed of --partition random
    #[arg(long, default_value_t = 1205, value_parser = super::values::seed_value)]
    pub seed: u64,
    /// Also measure every partition kind with M = 1..8 and the grid with I, M = 1..6 (entropy.csv, entropy.png)
    #[arg(long)]
    pub sweep: bool,
    /// Which scans are counted (train, val, test, other; default: all)
    #[arg(long, value_enum, default_value = "all")]
    pub subset: SubsetChoice,
    #[command(flatten)]
    pub select: SelectArgs,
    /// Worker threads (0 = one per core); the outputs are the same for every value
    #[arg(long, default_value_t = 0, value_parser = jobs())]
    pub jobs: usize,
    /// Measure shard I of N (0-based; scans sorted by id, dealt round robin, as convert deals
    /// them), or `auto` (Slurm job array, Kubernetes Indexed Job): writes only
    /// stats.shard-I-of-N.json and heatmaps.shard-I-of-N.npy into OUT, which all N shards share;
    /// join them with `lasermix merge OUT`
    #[arg(long, value_name = "I/N|auto", value_parser = shard)]
    pub shard: Option<lasermix::output::shard::Shard>,
    /// No progress bar and no text summary
    #[arg(long)]
    pub quiet: bool,
    /// Print stats.json to stdout as well
    #[arg(long)]
    pub json: bool,
    /// Replace lasermix's previous stats outputs in OUT (only those; anything else there is
    /// refused). Not with --shard: a shard replaces its own files, and never another's
    #[arg(long, conflicts_with = "shard")]
    pub overwrite: bool,
}

#[derive(clap::Subcommand, Debug)]
pub enum StatsCommand {
    /// Retired: shards share one folder (`stats ROOT --shard I/N --out DIR`), joined by
    /// `lasermix merge DIR`
    #[command(hide = true)]
    Merge(StatsMergeArgs),
}

/// Whatever the old `stats merge DIR... --out DIR` was given: it is refused with a pointer.
#[derive(clap::Args, Debug)]
pub struct StatsMergeArgs {
    #[arg(num_args = 0.., allow_hyphen_values = true, trailing_var_arg = true)]
    pub rest: Vec<String>,
}

#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum PartitionArg {
    Inclination,
    Beam,
    Azimuth,
    Grid,
    Radius,
    Random,
}

impl From<PartitionArg> for PartitionKind {
    fn from(p: PartitionArg) -> Self {
        match p {
            PartitionArg::Inclination => PartitionKind::Inclination,
            PartitionArg::Beam => PartitionKind::Beam,
            PartitionArg::Azimuth => PartitionKind::Azimuth,
            PartitionArg::Grid => PartitionKind::Grid,
            PartitionArg::Radius => PartitionKind::Radius,
            PartitionArg::Random => PartitionKind::Random,
        }
    }
}

#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum SubsetChoice {
    Train,
    Val,
    Test,
    Other,
    All,
}

impl SubsetChoice {
    fn resolve(self) -> Option<lasermix::input::subsets::Subset> {
        use lasermix::input::subsets::Subset;
        match self {
            SubsetChoice::Train => Some(Subset::Train),
            SubsetChoice::Val => Some(Subset::Val),
            SubsetChoice::Test => Some(Subset::Test),
            SubsetChoice::Other => Some(Subset::Other),
            SubsetChoice::All => None,
        }
    }
}

fn positive(s: &str) -> Result<f64, String> {
    match s.trim().parse::<f64>() {
        Ok(v) if v.is_finite() && v > 0.0 => Ok(v),
        _ => Err(format!("{s:?}: expected a positive number of metres")),
    }
}

/// The presets of a dataset kind: its range image, pitch range and ring radius.
fn presets(kind: Kind) -> (RangeSpec, (f64, f64), f64) {
    (
        lasermix::input::presets::range(kind),
        lasermix::input::presets::pitch(kind),
        lasermix::input::presets::voxel(kind).max[0],
    )
}

pub fn run(a: StatsArgs) -> anyhow::Result<Outcome> {
    match a.command {
        Some(StatsCommand::Merge(m)) => run_merge(m),
        None => run_stats(a),
    }
}

fn partition(a: &StatsArgs, pitch: (f64, f64), radius: f64) -> Partition {
    let (down, up) = a.pitch.map_or(pitch, |p| (p.down, p.up));
    Partition {
        kind: a.partition.into(),
        areas: a.areas,
        azimuth_areas: a.azimuth_areas,
        pitch: lasermix::geometry::areas::PitchRange { up, down },
        radius_max: a.radius_max.unwrap_or(radius),
        seed: a.seed,
    }
}

fn run_stats(a: StatsArgs) -> anyhow::Result<Outcome> {
    let p = Printer {
        json: a.json,
        quiet: a.quiet,
    };
    let (Some(root), Some(out)) = (a.root.clone(), a.out.clone()) else {
        bail!("give ROOT and --out DIR");
    };
    lasermix::output::folder::check_disjoint(&out, &[&root])?;
    refuse_unused(&a)?;
    let is_cache = root
        .join(lasermix::output::cache::files::MANIFEST)
        .is_file();
    if is_cache {
        run_cache(&a, &p, &root, &out)
    } else {
        run_dataset(&a, &p, &root, &out)
    }
}

/// Refuses `--pitch` and `--radius-max` where the partition does not use them (and no `--sweep`
/// measures every partition), as mix refuses an option its strategy would ignore.
fn refuse_unused(a: &StatsArgs) -> anyhow::Result<()> {
    let uses = |k: &[PartitionArg]| a.sweep || k.contains(&a.partition);
    for (given, name, by, used) in [
        (
            a.pitch.is_some(),
            "--pitch",
            "--partition inclination or grid",
            uses(&[PartitionArg::Inclination, PartitionArg::Grid]),
        ),
        (
            a.radius_max.is_some(),
            "--radius-max",
            "--partition radius",
            uses(&[PartitionArg::Radius]),
        ),
    ] {
        if given && !used {
            bail!(
                "{name} does not apply to --partition {}: it is used by {by} (and by --sweep)",
                PartitionKind::from(a.partition).name()
            );
        }
    }
    Ok(())
}

fn run_dataset(a: &StatsArgs, p: &Printer, root: &Path, out: &Path) -> anyhow::Result<Outcome> {
    let ds = a.dataset.open(root)?;
    let (_, _, radius) = presets(ds.source.scans);
    // the sensor (`--sensor`, or `auto` on up to 4 scans per recording topic, as convert and mix
    // choose it) gives the range image, its ring order, and the inclination range
    let sensor =
        lasermix::input::sensor::detect(&ds, a.sensor.sensor.clone(), a.dataset.load_options(), 4)?;
    super::advice::warn_sensor(p, &sensor);
    if sensor.sensor.is_some() {
        p.line(format!(
            "range view for {}",
            super::advice::how(&sensor.how)
        ));
    }
    let pitch = sensor.pitch(ds.source.scans);
    let mut range = sensor.range;
    super::args::rows_for_image(p, &mut range, a.range, a.fov.is_some())?;
    if let Some(r) = a.range {
        super::values::check_range_budget(r.height, r.width, 1 << 30)
            .map_err(anyhow::Error::msg)?;
        (range.height, range.width) = (r.height, r.width);
    }
    if let Some(f) = a.fov {
        (range.fov_up, range.fov_down) = (f.up, f.down);
    }
    let spec = StatsSpec {
        partition: partition(a, pitch, radius),
        range,
        sweep: a.sweep,
    };
    let mut indices: Vec<usize> = (0..ds.scans.len()).collect();
    if let Some(s) = a.subset.resolve() {
        indices.retain(|&i| ds.scans[i].subset == s);
        if indices.is_empty() {
            bail!(
                "{} has no scans in the {} subset (try --subset all)",
                ds.root.display(),
                s.name()
            );
        }
    }
    let list_missing = a.select.apply(p, &ds, &mut indices)?;
    if indices.is_empty() {
        bail!(
            "the selection holds no scan of {} ({} scans; sequences: {})",
            ds.root.display(),
            ds.scans.len(),
            super::select::found_sequences(&ds)
        );
    }
    let classes = lasermix::stats::class_meta(&ds.label_map);
    let source = Source::Dataset {
        ds: &ds,
        load: a.dataset.load_options(),
    };
    // named for the scans measured: a mix output of nuScenes scans (SemanticKITTI's layout) is
    // nuScenes data
    let dataset = ds.source.scans.name();
    // the source files read in part or not at all (reported when the dataset was opened)
    let failed = ds.failed.iter().map(ToString::to_string);
    let lost = ds.warnings.iter().cloned().chain(failed).collect();
    let outcome = measure(a, p, &source, indices, &spec, dataset, classes, lost, out)?;
    Ok(if list_missing > 0 {
        Outcome::Partial
    } else {
        outcome
    })
}

fn run_cache(a: &StatsArgs, p: &Printer, root: &Path, out: &Path) -> anyhow::Result<Outcome> {
    super::args::refuse_unfinished(root)?;
    let cache = lasermix::output::cache::reader::Cache::open(root)?;
    let Some(r) = cache.params().range.clone() else {
        bail!(
            "{} holds no range images (converted with --no-range): stats reads a cache's point_pixel",
            root.display()
        );
    };
    for (given, name) in [
        (a.range.is_some(), "--range"),
        (a.fov.is_some(), "--fov"),
        (a.pitch.is_some(), "--pitch"),
        (a.sensor.sensor.is_some(), "--sensor"),
        (a.select.list.is_some(), "--list"),
        (!a.select.sequences.is_empty(), "--sequences"),
        (a.subset != SubsetChoice::All, "--subset"),
    ] {
        if given {
            bail!(
                "{name} does not apply to a cache ({}): its pixels were fixed by convert; run stats on the dataset instead",
                root.display()
            );
        }
    }
    let kind: PartitionKind = a.partition.into();
    if kind.needs_points() {
        bail!(
            "--partition {} needs the points' coordinates, and a cache ({}) keeps only their pixels: use --partition beam or random, or run stats on the dataset",
            kind.name(),
            root.display()
        );
    }
    // a cache of a mix output takes the defaults of the scans it was mixed from
    let dkind = match cache.params().mixed_from {
        Some(m) => m.scans,
        None => match cache.params().dataset.as_str() {
            "nuscenes" => Kind::NuScenes,
            "mcap" => Kind::Mcap,
            "scribblekitti" => Kind::ScribbleKitti,
            _ => Kind::SemanticKitti,
        },
    };
    let (mut range, pitch, radius) = presets(dkind);
    (range.height, range.width, range.fov_up, range.fov_down) =
        (r.height, r.width, r.fov_up_deg, r.fov_down_deg);
    let spec = StatsSpec {
        partition: partition(a, pitch, radius),
        range,
        sweep: a.sweep,
    };
    let classes = lasermix::stats::cache_class_meta(&cache);
    let indices: Vec<usize> = (0..cache.manifest().scans.len()).collect();
    if indices.is_empty() {
        bail!(
            "{} lists no scans",
            root.join(lasermix::output::cache::files::MANIFEST)
                .display()
        );
    }
    let dataset = dkind.name().to_string();
    // the scans the cache lacks are failures (exit 1), as a dataset's lost sources are
    let losses = cache.manifest().losses();
    super::args::cache_losses(p, &losses);
    let lost = losses.iter().map(ToString::to_string).collect();
    let source = Source::Cache(&cache);
    measure(a, p, &source, indices, &spec, &dataset, classes, lost, out)
}

#[allow(clippy::too_many_arguments)]
fn measure(
    a: &StatsArgs,
    p: &Printer,
    source: &Source,
    mut indices: Vec<usize>,
    spec: &StatsSpec,
    dataset: &str,
    classes: Vec<lasermix::stats::ClassMeta>,
    mut lost: Vec<String>,
    out: &Path,
) -> anyhow::Result<Outcome> {
    // a beam group is at least one row: more groups than rows leave groups empty
    let (m, h) = (spec.partition.areas, spec.range.height);
    if spec.partition.kind == lasermix::geometry::partition::PartitionKind::Beam && m > h {
        bail!(
            "--areas {m}: more beam groups than the {h} rows (beams) of the range image; give --areas {h} or fewer"
        );
    }
    // what all shards of the run deal, recorded by each so that merge can tell them apart
    let mut dealt = None;
    if let Some(s) = a.shard {
        let ids: Vec<String> = indices.iter().map(|&i| source.id(i).to_string()).collect();
        dealt = Some(lasermix::output::shard::Dealt::of(&ids));
        indices = s.deal(&ids).into_iter().map(|k| indices[k]).collect();
        p.line(format!(
            "shard {s}: {} of the selected scans",
            indices.len()
        ));
    }
    let _lock = lasermix::output::folder::ready_locked(
        out,
        a.overwrite,
        &lasermix::output::folder::STATS,
        a.shard,
        &lasermix::output::lock::STATS,
    )?;
    let start = std::time::Instant::now();
    let pb = p.progress(indices.len(), "stats");
    let (mut summary, failed) = super::pool(a.jobs)?.install(|| {
        lasermix::stats::accumulate::run(source, &indices, spec, dataset, classes, &|| pb.inc(1))
    });
    lost.sort();
    summary.lost = lost;
    summary.shard = a
        .shard
        .zip(dealt)
        .map(|(s, d)| lasermix::output::shard::ShardRecord::dealing(s, d));
    pb.finish_and_clear();
    for (i, e) in &failed {
        p.fail(
            format!("scan {}", source.id(*i)),
            super::advice::explain_reported(e),
        );
    }
    match a.shard {
        Some(s) => super::stats_out::finish_shard(p, out, &summary, s, start)?,
        None => super::stats_out::finish(p, out, &summary, start)?,
    }
    Ok(if failed.is_empty() {
        Outcome::Ok
    } else {
        Outcome::Partial
    })
}

fn run_merge(_: StatsMergeArgs) -> anyhow::Result<Outcome> {
    bail!(
        "`lasermix stats merge` is retired: the shards of a run share one folder (`lasermix stats ROOT --shard I/N --out DIR` for each I) and `lasermix merge DIR` joins them there"
    )
}

//! `lasermix split uniform|sequential|check|import`: semi-supervised splits.

use super::values::{count, FormatArg};
use super::{DatasetArgs, Outcome, Printer};
use lasermix::input::subsets::Subset;
use lasermix::split::files;
use lasermix::split::{self, Ratio, Track};
use std::path::PathBuf;

#[derive(clap::Subcommand, Debug)]
pub enum SplitCommand {
    /// Uniform splits: one seeded permutation, nested ratios
    Uniform(MakeArgs),
    /// Sequential splits: contiguous blocks in every sequence or scene, nested ratios
    Sequential(SequentialArgs),
    /// Verify a split directory against a dataset
    Check(CheckArgs),
    /// Rewrite existing lists (ids, LaserMix lists, nuScenes tokens) in another format
    Import(ImportArgs),
}

#[derive(clap::ValueEnum, Clone, Copy, Debug)]
pub enum SubsetArg {
    /// the training set
    Train,
    /// the validation set
    Val,
    /// every scan but the test set's, which has no labels
    All,
}

/// `split check --subset`: the subsets a split may cover, and `test`, which a split.json may
/// record (the split commands make no split of the unlabeled test set).
#[derive(clap::ValueEnum, Clone, Copy, Debug)]
pub enum CheckSubsetArg {
    Train,
    Val,
    Test,
    All,
}

impl CheckSubsetArg {
    fn name(self) -> &'static str {
        match self {
            CheckSubsetArg::Train => "train",
            CheckSubsetArg::Val => "val",
            CheckSubsetArg::Test => "test",
            CheckSubsetArg::All => "all",
        }
    }
}

impl SubsetArg {
    fn resolve(self) -> Option<Subset> {
        match self {
            SubsetArg::Train => Some(Subset::Train),
            SubsetArg::Val => Some(Subset::Val),
            SubsetArg::All => None,
        }
    }
    fn name(self) -> &'static str {
        match self {
            SubsetArg::Train => "train",
            SubsetArg::Val => "val",
            SubsetArg::All => "all",
        }
    }
}

#[derive(clap::Args, Debug)]
pub struct MakeArgs {
    #[command(flatten)]
    pub dataset: DatasetArgs,
    /// Directory for the split lists and split.json
    #[arg(long)]
    pub out: PathBuf,
    /// Labeled percentages
    #[arg(long, value_delimiter = ',', default_value = "1,10,20,50")]
    pub ratios: Vec<Ratio>,
    /// Seed of the permutation (uniform) or of the block anchors (sequential)
    #[arg(long, default_value_t = 1205, value_parser = super::values::seed_value)]
    pub seed: u64,
    /// Which scans are split [default: train; all where no scan is in a standard subset, as in
    /// recordings and single files]
    #[arg(long, value_enum)]
    pub subset: Option<SubsetArg>,
    /// Format of the written lists
    #[arg(long, value_enum, default_value = "ids")]
    pub format: FormatArg,
    /// Print a JSON summary
    #[arg(long)]
    pub json: bool,
    /// Print nothing but warnings and errors (the exit code still tells); with --json, the JSON only
    #[arg(long)]
    pub quiet: bool,
    /// Replace lasermix's previous outputs in OUT (only those; anything else there is refused)
    #[arg(long)]
    pub overwrite: bool,
}

#[derive(clap::Args, Debug)]
pub struct SequentialArgs {
    #[command(flatten)]
    pub make: MakeArgs,
    /// Contiguous labeled blocks per sequence or scene
    #[arg(long, default_value_t = 1, value_parser = count(1..))]
    pub blocks: usize,
}

#[derive(clap::Args, Debug)]
pub struct CheckArgs {
    #[command(flatten)]
    pub dataset: DatasetArgs,
    /// The split directory
    pub dir: PathBuf,
    /// Override the subset recorded in split.json
    #[arg(long, value_enum)]
    pub subset: Option<CheckSubsetArg>,
    /// Print the findings as JSON
    #[arg(long)]
    pub json: bool,
    /// Print nothing but warnings and errors (the exit code still tells); with --json, the JSON only
    #[arg(long)]
    pub quiet: bool,
}

#[derive(clap::Args, Debug)]
pub struct ImportArgs {
    #[command(flatten)]
    pub dataset: DatasetArgs,
    /// The lists to import
    #[arg(required = true, num_args = 1..)]
    pub files: Vec<PathBuf>,
    /// Directory for the rewritten lists
    #[arg(long)]
    pub out: PathBuf,
    /// Format of the written lists
    #[arg(long, value_enum, default_value = "ids")]
    pub format: FormatArg,
    /// Take each list as a labeled list and also write its unlabeled list: every scan of ROOT's
    /// subset (--subset, default as for `split uniform`) it does not name, as `<name>_unlabeled.txt`
    /// (`<name>-unlabeled.pkl` for mmdet3d) — what LaserMix's published lists lack for `split check`
    #[arg(long)]
    pub complement: bool,
    /// The subset the unlabeled lists of --complement cover
    #[arg(long, value_enum, requires = "complement")]
    pub subset: Option<SubsetArg>,
    /// Replace lists of the same names already in OUT (the folder's other files stay)
    #[arg(long)]
    pub overwrite: bool,
    /// Print a JSON summary
    #[arg(long)]
    pub json: bool,
    /// Print nothing but warnings and errors (the exit code still tells); with --json, the JSON only
    #[arg(long)]
    pub quiet: bool,
}

impl SplitCommand {
    /// Whether the command was asked for JSON on stdout.
    pub fn json(&self) -> bool {
        match self {
            SplitCommand::Uniform(a) => a.json,
            SplitCommand::Sequential(a) => a.make.json,
            SplitCommand::Check(a) => a.json,
            SplitCommand::Import(a) => a.json,
        }
    }
}

/// `--subset`'s default ([`split::default_subset`]): the training set, or every scan where none
/// is in a standard subset.
fn default_subset(ds: &lasermix::input::dataset::Dataset) -> SubsetArg {
    match split::default_subset(ds) {
        Some(_) => SubsetArg::Train,
        None => SubsetArg::All,
    }
}

/// `N train scans`, `N val scans`, or for `all` (every scan but the test set's) `N scans`.
fn scans_of(n: usize, subset: SubsetArg) -> String {
    match subset {
        SubsetArg::All => format!("{n} scans"),
        s => format!("{n} {} scans", s.name()),
    }
}

/// The error for a subset without scans: `all` is empty only where every scan is in the test set
/// ([`split::covers`]), which `--subset all` cannot help with, so it is suggested only where it
/// holds scans.
fn empty_subset(
    ds: &lasermix::input::dataset::Dataset,
    subset: SubsetArg,
    what: &str,
) -> anyhow::Error {
    // `all` cannot help where it is empty too: every scan is in the test set
    let all_empty = subset_indices(ds, SubsetArg::All).is_empty();
    match subset {
        _ if all_empty => anyhow::anyhow!(
            "{what}every scan of {} is in the test set (SemanticKITTI sequences 11-21, the \
             nuScenes test scenes), which has no labels and which no split covers",
            ds.root.display()
        ),
        _ => anyhow::anyhow!(
            "{what}{} has no scans in the {} subset (try --subset all)",
            ds.root.display(),
            subset.name()
        ),
    }
}

/// The dataset indices of `subset` (for `all`, every scan but the test subset's:
/// [`split::covers`]), in dataset order.
fn subset_indices(ds: &lasermix::input::dataset::Dataset, subset: SubsetArg) -> Vec<usize> {
    (0..ds.scans.len())
        .filter(|&i| split::covers(subset.resolve(), ds.scans[i].subset))
        .collect()
}

pub fn run(cmd: SplitCommand) -> anyhow::Result<Outcome> {
    match cmd {
        SplitCommand::Uniform(a) => make(a, Track::Uniform, 1),
        SplitCommand::Sequential(a) => make(a.make, Track::Sequential, a.blocks),
        SplitCommand::Check(a) => check(a),
        SplitCommand::Import(a) => import(a),
    }
}

fn make(a: MakeArgs, track: Track, blocks: usize) -> anyhow::Result<Outcome> {
    let p = Printer {
        json: a.json,
        quiet: a.quiet,
    };
    let ds = a.dataset.open()?;
    let mut ratios = a.ratios.clone();
    ratios.sort();
    ratios.dedup();
    if ratios.len() < a.ratios.len() {
        p.warn(format!(
            "--ratios: {} of the {} ratios given repeat an earlier one; each list is written once",
            a.ratios.len() - ratios.len(),
            a.ratios.len()
        ));
    }
    let chosen = a.subset.unwrap_or_else(|| default_subset(&ds));
    let subset = subset_indices(&ds, chosen);
    if subset.is_empty() {
        return Err(empty_subset(&ds, chosen, ""));
    }
    lasermix::output::folder::check_disjoint(&a.out, &[&a.dataset.root])?;
    let splits = match track {
        Track::Uniform => split::uniform(&subset, &ratios, a.seed),
        Track::Sequential => split::sequential(&ds, &subset, &ratios, a.seed, blocks),
    };
    // every list is made before OUT is touched: a format the dataset cannot be written in is
    // refused with no folder left behind
    for s in &splits {
        for idx in [&s.labeled, &s.unlabeled] {
            files::list_bytes(&ds, idx, a.format.into())?;
        }
    }
    // one writer per folder, from before the first deletion to the last list
    let _lock = lasermix::output::folder::ready_locked(
        &a.out,
        a.overwrite,
        &lasermix::output::folder::SPLIT,
        None,
        &lasermix::output::lock::SPLIT,
    )?;
    let blocks = (track == Track::Sequential).then_some(blocks);
    let json = files::write(
        &ds,
        &splits,
        &a.out,
        a.format.into(),
        chosen.name(),
        subset.len(),
        track,
        a.seed,
        blocks,
    )?;
    p.line(format!(
        "{:?} split of {} (seed {}) -> {}",
        track,
        scans_of(subset.len(), chosen),
        a.seed,
        a.out.display()
    ));
    for s in &splits {
        p.line(format!(
            "  {:>5}%  labeled {:>7}  unlabeled {:>7}",
            s.ratio.label(),
            s.labeled.len(),
            s.unlabeled.len()
        ));
    }
    let no_labels: Vec<&str> = subset
        .iter()
        .filter(|&&i| ds.scans[i].labels.is_none())
        .map(|&i| ds.scans[i].id.as_str())
        .collect();
    if let Some(first) = no_labels.first() {
        p.warn(format!(
            "{} of the {} have no label file (first: {}), yet the labeled lists may name them",
            no_labels.len(),
            scans_of(subset.len(), chosen),
            lasermix::input::paths::printable(first, false)
        ));
    }
    for s in splits.iter().filter(|s| s.labeled.is_empty()) {
        p.warn(format!(
            "ratio {}% of the {} gives 0 labeled scans (floor({} x {} / 100)); use a larger ratio or a larger subset",
            s.ratio.label(),
            scans_of(subset.len(), chosen),
            subset.len(),
            s.ratio.label()
        ));
    }
    p.emit_json(&json)?;
    Ok(Outcome::Ok)
}

fn check(a: CheckArgs) -> anyhow::Result<Outcome> {
    let p = Printer {
        json: a.json,
        quiet: a.quiet,
    };
    let ds = a.dataset.open()?;
    let report = files::check(&ds, &a.dir, a.subset.map(|s| s.name()))?;
    p.emit_json(&report)?;
    p.line(format!(
        "{} ({} scans in the {} subset)",
        a.dir.display(),
        report.scans_in_subset,
        report.subset
    ));
    for r in &report.ratios {
        let status = if r.problems.is_empty() { "ok" } else { "FAIL" };
        p.line(format!(
            "  {:>5}%  labeled {:>7} (expected {})  unlabeled {:>7}  {status}",
            r.ratio, r.labeled, r.expected_labeled, r.unlabeled
        ));
        for prob in &r.problems {
            p.line(format!("          {prob}"));
        }
    }
    for prob in &report.problems {
        p.line(format!("  {prob}"));
    }
    p.line(if report.ok {
        "all checks passed"
    } else {
        "checks FAILED"
    });
    Ok(if report.ok {
        Outcome::Ok
    } else {
        Outcome::Partial
    })
}

fn import(a: ImportArgs) -> anyhow::Result<Outcome> {
    let p = Printer {
        json: a.json,
        quiet: a.quiet,
    };
    let ds = a.dataset.open()?;
    lasermix::output::folder::check_disjoint(&a.out, &[&a.dataset.root])?;
    let subset = a.subset.unwrap_or_else(|| default_subset(&ds));
    let universe = a.complement.then(|| subset_indices(&ds, subset));
    if universe.as_ref().is_some_and(Vec::is_empty) {
        return Err(empty_subset(&ds, subset, "--complement: "));
    }
    let report = lasermix::split::import::import(
        &ds,
        &a.files,
        &a.out,
        a.format.into(),
        universe.as_deref(),
        a.overwrite,
    )?;
    let mut missing = 0;
    for r in &report {
        p.line(format!(
            "{} -> {} ({} scans)",
            r.file,
            a.out.join(&r.written).display(),
            r.scans
        ));
        if let Some(u) = &r.unlabeled {
            p.line(format!(
                "{:>w$} -> {} ({} unlabeled)",
                "",
                a.out.join(&u.written).display(),
                scans_of(u.scans, subset),
                w = r.file.len()
            ));
        }
        if !r.missing.is_empty() {
            missing += r.missing.len();
            p.warn(format!(
                "{}: {} scans are not in {} (first: {})",
                r.file,
                r.missing.len(),
                ds.root.display(),
                r.missing[0]
            ));
        }
    }
    p.emit_json(&report)?;
    Ok(if missing > 0 {
        Outcome::Partial
    } else {
        Outcome::Ok
    })
}
